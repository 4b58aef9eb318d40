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

/// Mathematical and physical constants, as templates so that float code stays float.
template <class Scalar> inline constexpr Scalar kPi = Scalar(3.141592653589793238462643383279502884L);
template <class Scalar> inline constexpr Scalar kDegToRad = kPi<Scalar> / Scalar(180);
template <class Scalar> inline constexpr Scalar kRadToDeg = Scalar(180) / kPi<Scalar>;
/// Standard gravity [m/s^2] (the conventional value; local gravity differs by < 0.3 %).
template <class Scalar> inline constexpr Scalar kStandardGravity_mps2 = Scalar(9.80665);

}  // namespace mfm
