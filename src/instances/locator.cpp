// The library's one instance of the matcher and the Locator (double); every other unit of the
// library, the tools and the tests sees them as extern templates (MFM_EXTERN_TEMPLATES).
#include "mfm/locator.hpp"
#include "mfm/matcher.hpp"

namespace mfm {
template class MagMatcher<double>;
template class Locator<double>;
}  // namespace mfm
