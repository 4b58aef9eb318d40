#pragma once
// The scalars the typed core tests run on: float and double; double alone in a build configured
// with -DMFM_TEST_ONE_SCALAR=ON (the sanitizer stage of CI: every core test, half the compiling;
// the release stage builds and runs both).
#include <gtest/gtest.h>

namespace mfm_test {
#ifdef MFM_TEST_ONE_SCALAR
using Scalars = ::testing::Types<double>;
#else
using Scalars = ::testing::Types<float, double>;
#endif
}  // namespace mfm_test
