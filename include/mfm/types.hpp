#pragma once
/// @file types.hpp
/// Fixed-size Eigen aliases and physical constants shared by the whole core.
///
/// Core headers (everything directly in include/mfm/) depend on Eigen and the C++ standard library
/// only, are templated on the scalar type, and contain no file, stream, thread or exception code.

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace mfm {

template <class Scalar> using Vec2 = Eigen::Matrix<Scalar, 2, 1>;
template <class Scalar> using Vec3 = Eigen::Matrix<Scalar, 3, 1>;
template <class Scalar> using Mat3 = Eigen::Matrix<Scalar, 3, 3>;
template <class Scalar> using Quat = Eigen::Quaternion<Scalar>;

/// The product a b of two fixed-size matrices, evaluated coefficient by coefficient into a plain
/// matrix (so `P = mul(P, T)` is safe). Eigen sends every product with a dimension of 8 or more
/// (the filter's 16 x 16 and M x 16 products) through its cache-blocked GEMM / GEMV kernels, chosen
/// at run time even for fixed sizes: they bring nothing at these sizes, yet instantiating them is
/// most of the compile time and code size of each unit that uses the filter. Every product of the
/// core with a dimension >= 8 goes through mul (tests/core/test_frames.cpp checks it against `*`).
template <class A, class B>
Eigen::Matrix<typename A::Scalar, A::RowsAtCompileTime, B::ColsAtCompileTime> mul(const Eigen::MatrixBase<A>& a,
                                                                                 const Eigen::MatrixBase<B>& b) {
  static_assert(A::RowsAtCompileTime != Eigen::Dynamic && B::ColsAtCompileTime != Eigen::Dynamic &&
                    A::ColsAtCompileTime != Eigen::Dynamic,
                "mul is for fixed-size matrices");
  return a.lazyProduct(b);
}

/// Mathematical and physical constants, as templates so that float code stays float.
template <class Scalar> inline constexpr Scalar kPi = Scalar(3.141592653589793238462643383279502884L);
template <class Scalar> inline constexpr Scalar kDegToRad = kPi<Scalar> / Scalar(180);
template <class Scalar> inline constexpr Scalar kRadToDeg = Scalar(180) / kPi<Scalar>;
/// Standard gravity [m/s^2] (the conventional value; local gravity differs by < 0.3 %).
template <class Scalar> inline constexpr Scalar kStandardGravity_mps2 = Scalar(9.80665);

}  // namespace mfm
