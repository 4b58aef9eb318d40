#pragma once
// The core test program's instances of the heavy templates, one unit per template family
// (tests/core/instances_*.cpp, compiled in parallel), for each scalar of mfm_test::Scalars; the
// test units see them as extern templates (MFM_EXTERN_TEMPLATES), so each is compiled once.
//   MFM_TEST_INSTANCES(X) expands X(float) X(double), or X(double) under MFM_TEST_ONE_SCALAR.
#ifdef MFM_TEST_ONE_SCALAR
#define MFM_TEST_INSTANCES(X) X(double)
#else
#define MFM_TEST_INSTANCES(X) X(float) X(double)
#endif
