#pragma once
// Allocation guard for every translation unit of mfm_core_tests (force-included by
// tests/CMakeLists.txt, before anything else, so that Eigen's inline functions expand the same way
// everywhere: one definition rule). With EIGEN_RUNTIME_NO_MALLOC Eigen reports each heap
// allocation through eigen_assert once Eigen::internal::set_is_malloc_allowed(false) is called;
// eigen_assert is compiled out under NDEBUG, so it is redefined here to count instead of abort.
// A test arms the guard, runs the per-sample path, and requires the count unchanged (and checks
// first, with a deliberate allocation, that the guard is live).
#define EIGEN_RUNTIME_NO_MALLOC
namespace mfm_test {
inline int eigen_assert_failures = 0;
}
#define eigen_assert(x) ((x) ? static_cast<void>(0) : static_cast<void>(++::mfm_test::eigen_assert_failures))

#include <Eigen/Core>

namespace mfm_test {

/// Number of Eigen heap allocations made by `f()` (run with allocation forbidden).
template <class F>
int eigen_allocations_in(F&& f) {
  const int before = eigen_assert_failures;
  Eigen::internal::set_is_malloc_allowed(false);
  f();
  Eigen::internal::set_is_malloc_allowed(true);
  return eigen_assert_failures - before;
}

/// Whether the guard is live in this build: a deliberate dynamic allocation must be counted.
inline bool eigen_allocation_guard_is_live() {
  return eigen_allocations_in([] {
           Eigen::MatrixXd probe(4, 4);
           probe.setZero();
         }) > 0;
}

}  // namespace mfm_test
