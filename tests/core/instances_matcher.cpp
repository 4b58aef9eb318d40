// The test program's one instance of the matcher (instances.hpp).
#include "core/instances.hpp"
#include "mfm/matcher.hpp"

namespace mfm {
#define MFM_INSTANCE(S) template class MagMatcher<S>;
MFM_TEST_INSTANCES(MFM_INSTANCE)
}  // namespace mfm
