// The test program's one instance of the Locator (instances.hpp).
#include "core/instances.hpp"
#include "mfm/hypothesis_bank.hpp"
#include "mfm/locator.hpp"

namespace mfm {
#define MFM_INSTANCE(S) template class Locator<S>; template class HypothesisBank<S>;
MFM_TEST_INSTANCES(MFM_INSTANCE)
}  // namespace mfm
