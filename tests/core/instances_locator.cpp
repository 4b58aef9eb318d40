// The test program's one instance of the Locator (instances.hpp).
#include "core/instances.hpp"
#include "mfm/locator.hpp"

namespace mfm {
#define MFM_INSTANCE(S) template class Locator<S>;
MFM_TEST_INSTANCES(MFM_INSTANCE)
}  // namespace mfm
