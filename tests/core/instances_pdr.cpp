// The test program's one instance of the PDR (instances.hpp).
#include "core/instances.hpp"
#include "mfm/pdr.hpp"

namespace mfm {
#define MFM_INSTANCE(S) template class Pdr<S>;
MFM_TEST_INSTANCES(MFM_INSTANCE)
}  // namespace mfm
