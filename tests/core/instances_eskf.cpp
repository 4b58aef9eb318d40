// The test program's one instance of the filter's functions and the foot INS (instances.hpp).
#include "core/instances.hpp"
#include "mfm/eskf.hpp"
#include "mfm/foot_ins.hpp"

namespace mfm {
#define MFM_INSTANCE(S) MFM_ESKF_INSTANCES(, S) template class FootIns<S>;
MFM_TEST_INSTANCES(MFM_INSTANCE)
}  // namespace mfm
