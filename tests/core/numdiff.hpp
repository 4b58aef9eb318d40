#pragma once
/// @file numdiff.hpp
/// The one central-difference Jacobian checker of the test suite: every analytic Jacobian (map
/// gradients, transition matrices, observation Jacobians, Eq. 29) is compared against it.
///
/// Usage:
///   const auto f = [&](const Eigen::Matrix<T, 2, 1>& x) -> Eigen::Matrix<T, 3, 1> { ... };
///   EXPECT_TRUE(mfm::test::jacobian_matches(J_analytic, f, x0));
///
/// The step and the tolerance default per scalar (NumDiffTraits); pass them explicitly where a
/// function's scale asks for it. A function that is only piecewise smooth must be probed further
/// than one step from its kinks.

#include <gtest/gtest.h>

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <sstream>

namespace mfm::test {

/// Default central-difference step (relative to max(1, |x_i|)) and comparison tolerance (relative
/// to max(1, largest |J| entry)) per scalar. The step is about cbrt(epsilon), which balances the
/// O(h^2) truncation error of central differences against the O(epsilon / h) rounding error.
template <class Scalar>
struct NumDiffTraits;
template <>
struct NumDiffTraits<double> {
  static constexpr double kRelStep = 1e-5;
  static constexpr double kTolerance = 1e-6;
};
template <>
struct NumDiffTraits<float> {
  static constexpr float kRelStep = 5e-3f;
  static constexpr float kTolerance = 1e-3f;
};

/// Central-difference Jacobian df/dx (M x N) of f: R^N -> R^M at x. Step h_i = rel_step *
/// max(1, |x_i|); the divisor is the representable distance (x_i + h) - (x_i - h), not 2 h.
template <class Scalar, int M, int N, class F>
Eigen::Matrix<Scalar, M, N> central_difference_jacobian(const F& f, const Eigen::Matrix<Scalar, N, 1>& x,
                                                        Scalar rel_step = NumDiffTraits<Scalar>::kRelStep) {
  using std::abs;
  Eigen::Matrix<Scalar, M, N> J;
  for (int i = 0; i < N; ++i) {
    const Scalar h = rel_step * std::max(Scalar(1), abs(x[i]));
    Eigen::Matrix<Scalar, N, 1> xp = x, xm = x;
    xp[i] += h;
    xm[i] -= h;
    const Eigen::Matrix<Scalar, M, 1> fp = f(xp);
    const Eigen::Matrix<Scalar, M, 1> fm = f(xm);
    J.col(i) = (fp - fm) / (xp[i] - xm[i]);
  }
  return J;
}

/// Whether an analytic Jacobian matches central differences of f at x: every entry within
/// tolerance * max(1, max |J_numeric|). On failure the message shows both matrices.
template <class Scalar, int M, int N, class F>
::testing::AssertionResult jacobian_matches(const Eigen::Matrix<Scalar, M, N>& J_analytic, const F& f,
                                            const Eigen::Matrix<Scalar, N, 1>& x,
                                            Scalar tolerance = NumDiffTraits<Scalar>::kTolerance,
                                            Scalar rel_step = NumDiffTraits<Scalar>::kRelStep) {
  const Eigen::Matrix<Scalar, M, N> J_numeric = central_difference_jacobian<Scalar, M, N>(f, x, rel_step);
  const Scalar scale = std::max(Scalar(1), J_numeric.cwiseAbs().maxCoeff());
  const Scalar err = (J_analytic - J_numeric).cwiseAbs().maxCoeff();
  if (err <= tolerance * scale) return ::testing::AssertionSuccess();
  std::ostringstream msg;
  msg << "analytic Jacobian differs from central differences by " << err << " > " << tolerance * scale
      << " at x = " << x.transpose() << "\nanalytic:\n" << J_analytic << "\nnumeric:\n" << J_numeric;
  return ::testing::AssertionFailure() << msg.str();
}

}  // namespace mfm::test
