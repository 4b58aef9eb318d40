// Frame conventions with worked geometric examples, for float and double.
#include <gtest/gtest.h>

#include <cmath>
#include <type_traits>

#include "core/scalars.hpp"

#include "mfm/frames.hpp"

namespace {

template <class T>
class Frames : public ::testing::Test {
 protected:
  static T tol() { return std::is_same<T, float>::value ? T(2e-6) : T(1e-12); }
};
using Scalars = mfm_test::Scalars;
TYPED_TEST_SUITE(Frames, Scalars);

TYPED_TEST(Frames, SkewIsCrossProduct) {
  using T = TypeParam;
  const mfm::Vec3<T> a(T(0.3), T(-1.2), T(2.0)), b(T(-0.7), T(0.4), T(1.1));
  EXPECT_LT((mfm::skew(a) * b - a.cross(b)).norm(), 10 * this->tol());
  EXPECT_LT((mfm::skew(a) + mfm::skew(a).transpose()).norm(), this->tol());
}

TYPED_TEST(Frames, So3ExpMatchesAngleAxisAtRandomNearIdentityAndIdentity) {
  using T = TypeParam;
  const mfm::Vec3<T> cases[] = {mfm::Vec3<T>(T(0.3), T(-1.2), T(2.0)), mfm::Vec3<T>(T(1e-5), T(-2e-5), T(3e-6)),
                                mfm::Vec3<T>::Zero(), mfm::Vec3<T>(T(3.1), T(0), T(0))};
  for (const auto& phi : cases) {
    const mfm::Mat3<T> R = mfm::so3_exp(phi);
    const T angle = phi.norm();
    const mfm::Mat3<T> R_ref =
        angle > T(0) ? Eigen::AngleAxis<T>(angle, phi / angle).toRotationMatrix() : mfm::Mat3<T>::Identity();
    EXPECT_LT((R - R_ref).norm(), 10 * this->tol()) << phi.transpose();
    EXPECT_LT((R.transpose() * R - mfm::Mat3<T>::Identity()).norm(), 10 * this->tol());
    EXPECT_NEAR(R.determinant(), T(1), 10 * this->tol());
  }
}

// mfm::mul (types.hpp), the core's product for dimensions >= 8, is the matrix product (against a
// plain triple loop, not Eigen's `*`, which would pull in the kernels mul avoids) and may write
// onto one of its operands.
TYPED_TEST(Frames, MulIsTheMatrixProductAndSafeInPlace) {
  using T = TypeParam;
  using M16 = Eigen::Matrix<T, 16, 16>;
  using M3x16 = Eigen::Matrix<T, 3, 16>;
  M16 A, B;
  M3x16 H;
  for (int i = 0; i < 16; ++i)
    for (int j = 0; j < 16; ++j) {
      A(i, j) = T(std::sin(0.37 * i + 1.3 * j));
      B(i, j) = T(std::cos(0.91 * i - 0.23 * j));
      if (i < 3) H(i, j) = T(0.1 * (i + 1) * (j - 7));
    }
  auto reference = [](const auto& a, const auto& b) {
    Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic> c(a.rows(), b.cols());
    for (int i = 0; i < a.rows(); ++i)
      for (int j = 0; j < b.cols(); ++j) {
        double s = 0;
        for (int k = 0; k < a.cols(); ++k) s += double(a(i, k)) * double(b(k, j));
        c(i, j) = s;
      }
    return c;
  };
  const double tol = std::is_same<T, float>::value ? 1e-5 : 1e-13;
  const M16 AB = mfm::mul(A, B);
  EXPECT_LT((AB.template cast<double>() - reference(A, B)).cwiseAbs().maxCoeff(), tol);
  const M3x16 HA = mfm::mul(H, A);
  EXPECT_LT((HA.template cast<double>() - reference(H, A)).cwiseAbs().maxCoeff(), tol);
  const Eigen::Matrix<T, 3, 3> HAHt = mfm::mul(HA, H.transpose());
  EXPECT_LT((HAHt.template cast<double>() - reference(HA, H.transpose())).cwiseAbs().maxCoeff(), 100 * tol);
  M16 P = A;
  P = mfm::mul(P, B);  // in place: the same bits as into a new matrix
  EXPECT_EQ(P, AB);
  P = A;
  P = mfm::mul(B, P);
  EXPECT_EQ(P, mfm::mul(B, A));
}

// SparseRows' products skip a's zeros: mul's bits exactly (the ESKF's
// prediction relies on it to keep its results), for a with empty rows, one-entry rows and full rows.
TYPED_TEST(Frames, SparseProductsAreMulBitForBit) {
  using T = TypeParam;
  using M16 = Eigen::Matrix<T, 16, 16>;
  using M16x13 = Eigen::Matrix<T, 16, 13>;
  M16 S, B;
  M16x13 G, D;
  for (int i = 0; i < 16; ++i) {
    for (int j = 0; j < 16; ++j) {
      const bool zero = (i == 4) || ((i * 7 + j * 3) % 5 != 0 && i != 9 && i != j);
      S(i, j) = zero ? T(0) : T(std::sin(0.61 * i - 0.17 * j) * std::pow(10.0, (i + j) % 7 - 3));
      B(i, j) = T(std::cos(0.91 * i - 0.23 * j) * std::pow(10.0, (3 * i + j) % 9 - 4));
    }
    for (int j = 0; j < 13; ++j) {
      G(i, j) = (i == 2 || (i + j) % 4 != 0) ? T(0) : T(0.3 * (j - 6) + 0.01 * i);
      D(i, j) = T(std::sin(1.7 * i + 0.29 * j));
    }
  }
  const mfm::SparseRows<T, 16, 16> s(S);
  const mfm::SparseRows<T, 16, 13> g(G);
  EXPECT_EQ(s.times(B), mfm::mul(S, B));
  EXPECT_EQ(s.times_transpose_of(B), mfm::mul(B, S.transpose()));
  EXPECT_EQ(s.times_transpose_of(s.times(B)), mfm::mul(mfm::mul(S, B), S.transpose()));
  EXPECT_EQ(g.times_transpose_of(D), mfm::mul(D, G.transpose()));
  EXPECT_EQ(g.times(D.transpose()), mfm::mul(G, D.transpose()));
  const Eigen::Matrix<T, 16, 1> v = B.col(3);
  EXPECT_EQ(s.times(v), mfm::mul(S, v));
  EXPECT_TRUE(s.times(B).row(4).isZero(0));  // the empty row
  EXPECT_NE(s.times(B), mfm::mul(B, S));      // and it is a product, not a copy
}

TYPED_TEST(Frames, WrapPi) {
  using T = TypeParam;
  const T pi = mfm::kPi<T>;
  EXPECT_NEAR(mfm::wrap_pi(T(3) * pi / T(2)), -pi / T(2), 10 * this->tol());
  EXPECT_NEAR(mfm::wrap_pi(-T(3) * pi / T(2)), pi / T(2), 10 * this->tol());
  EXPECT_NEAR(mfm::wrap_pi(T(0.25)), T(0.25), this->tol());
  EXPECT_NEAR(mfm::wrap_pi(pi), pi, 10 * this->tol());  // (-pi, pi]: +pi stays
  EXPECT_GT(mfm::wrap_pi(-pi), T(0));
}

TYPED_TEST(Frames, CompassHeadingOfEnuYaw) {
  using T = TypeParam;
  const T d = mfm::kDegToRad<T>;
  // Facing east: ENU yaw 0, compass 90 deg. Facing north: yaw 90, compass 0. West: yaw 180, compass -90.
  EXPECT_NEAR(mfm::compass_from_enu_yaw(T(0)), T(90) * d, 10 * this->tol());
  EXPECT_NEAR(mfm::compass_from_enu_yaw(T(90) * d), T(0), 10 * this->tol());
  EXPECT_NEAR(mfm::compass_from_enu_yaw(T(180) * d), T(-90) * d, 10 * this->tol());
  EXPECT_NEAR(mfm::compass_from_enu_yaw(mfm::compass_from_enu_yaw(T(0.7))), T(0.7), 10 * this->tol());
}

// Android: a phone lying flat, screen up, top edge pointing north has the identity rotation
// vector; device y (top edge) is north, x (right edge) east, z (out of the screen) up.
TYPED_TEST(Frames, AndroidFlatNorthIsIdentity) {
  using T = TypeParam;
  const mfm::Quat<T> q = mfm::q_b_n_from_android_rotation_vector(T(0), T(0), T(0));
  EXPECT_LT((q.toRotationMatrix() - mfm::Mat3<T>::Identity()).norm(), this->tol());
}

// Top edge pointing east: the device is turned clockwise (seen from above) by 90 deg, i.e. a
// rotation of -90 deg about up; the rotation vector's z = sin(-45 deg).
TYPED_TEST(Frames, AndroidFlatEastMapsTopEdgeToEast) {
  using T = TypeParam;
  const T s = std::sin(T(-45) * mfm::kDegToRad<T>);
  const mfm::Mat3<T> C_b_n = mfm::q_b_n_from_android_rotation_vector(T(0), T(0), s).toRotationMatrix();
  EXPECT_LT((C_b_n * mfm::Vec3<T>::UnitY() - mfm::Vec3<T>::UnitX()).norm(), 10 * this->tol());  // top -> east
  EXPECT_LT((C_b_n * mfm::Vec3<T>::UnitX() + mfm::Vec3<T>::UnitY()).norm(), 10 * this->tol());  // right -> south
}

// Reading pose, as in the IPIN logs: facing north, screen tilted up by 50 deg about the device
// x axis. GetSensorData's first AHRS record of trial 01 reads pitch 49.98 deg and Quat(2) = 0.429
// = sin(25.4 deg). The top edge then points north and 50 deg up.
TYPED_TEST(Frames, AndroidReadingPosePitchesTopEdgeUp) {
  using T = TypeParam;
  const T half = T(25) * mfm::kDegToRad<T>;
  const mfm::Mat3<T> C_b_n = mfm::q_b_n_from_android_rotation_vector(std::sin(half), T(0), T(0)).toRotationMatrix();
  const mfm::Vec3<T> top_n = C_b_n * mfm::Vec3<T>::UnitY();
  const T c50 = std::cos(T(50) * mfm::kDegToRad<T>), s50 = std::sin(T(50) * mfm::kDegToRad<T>);
  EXPECT_LT((top_n - mfm::Vec3<T>(T(0), c50, s50)).norm(), 10 * this->tol());
  // Gravity reaction measured by the accelerometer at rest, f_b = C_n_b * [0, 0, g]: mostly +y and +z.
  const mfm::Vec3<T> f_b = C_b_n.transpose() * mfm::Vec3<T>(T(0), T(0), mfm::kStandardGravity_mps2<T>);
  EXPECT_GT(f_b.y(), T(7));
  EXPECT_GT(f_b.z(), T(6));
}

}  // namespace
