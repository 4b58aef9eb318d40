// The library's one instance of the filter, the PDR and the foot INS (double); every other unit
// of the library, the tools and the tests sees them as extern templates (MFM_EXTERN_TEMPLATES).
#include "mfm/eskf.hpp"
#include "mfm/foot_ins.hpp"
#include "mfm/pdr.hpp"

namespace mfm {
MFM_ESKF_INSTANCES(, double)
template class Pdr<double>;
template class FootIns<double>;
}  // namespace mfm
