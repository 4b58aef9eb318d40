// Magnetometer bias auto-calibration (Eqs. 1-5) on synthetic attitudes with known answers, and its
// observability test, for float and double.
#include <gtest/gtest.h>

#include "core/scalars.hpp"

#include <Eigen/Eigenvalues>
#include <cmath>
#include <type_traits>
#include <vector>

#include "mfm/frames.hpp"
#include "mfm/mag_calibration.hpp"

namespace {

template <class T>
class MagCalibration : public ::testing::Test {
 protected:
  static bool is_float() { return std::is_same<T, float>::value; }
  /// Tolerance on a recovered bias or field [uT] from noise-free data.
  static T tol_uT() { return is_float() ? T(2e-2) : T(1e-7); }
  static mfm::MagCalibrationOptions<T> opts() {
    mfm::MagCalibrationOptions<T> o;
    o.gamma_uT = is_float() ? T(1e-4) : T(1e-11);
    o.max_iterations = 10000;
    return o;
  }
};
using Scalars = mfm_test::Scalars;
TYPED_TEST_SUITE(MagCalibration, Scalars);

// A field like Nuremberg's (ENU: small east, ~20 north, ~-44 up) and a bias of tens of uT.
template <class T> mfm::Vec3<T> true_field() { return mfm::Vec3<T>(T(1.4), T(20.3), T(-44.5)); }
template <class T> mfm::Vec3<T> true_bias() { return mfm::Vec3<T>(T(35.0), T(-60.0), T(12.5)); }

/// Attitudes spread over all three axes (deterministic, no RNG).
template <class T> std::vector<mfm::Mat3<T>> all_axis_attitudes(int n) {
  std::vector<mfm::Mat3<T>> C;
  for (int i = 0; i < n; ++i) {
    const mfm::Vec3<T> phi(T(2.0 * std::sin(0.7 * i)), T(2.0 * std::cos(1.3 * i)), T(2.0 * std::sin(2.1 * i + 0.5)));
    C.push_back(mfm::so3_exp(phi));
  }
  return C;
}

/// A phone in the IPIN reading pose (pitched 50 deg about its x axis) turned about up only.
template <class T> mfm::Mat3<T> reading_pose(T yaw_rad) {
  const mfm::Mat3<T> pitch = mfm::so3_exp(mfm::Vec3<T>(T(50) * mfm::kDegToRad<T>, T(0), T(0)));
  return mfm::so3_exp(mfm::Vec3<T>(T(0), T(0), yaw_rad)) * pitch;
}

template <class T> std::vector<mfm::Vec3<T>> measure(const std::vector<mfm::Mat3<T>>& C) {
  std::vector<mfm::Vec3<T>> m;
  for (const auto& c : C) m.push_back(c.transpose() * true_field<T>() + true_bias<T>());  // Eq. 1 model
  return m;
}

TYPED_TEST(MagCalibration, RecoversBiasAndFieldFromAllAxisAttitudes) {
  using T = TypeParam;
  const auto C = all_axis_attitudes<T>(400);
  const auto m = measure(C);
  const auto r = mfm::calibrate_mag_bias<T>(
      C.size(), [&](std::size_t i) { return std::make_pair(C[i], m[i]); }, this->opts());
  EXPECT_TRUE(r.observable);
  EXPECT_TRUE(r.converged);
  EXPECT_GT(r.conditioning, T(0.5));
  EXPECT_LT(r.error_gain, T(1.5));
  EXPECT_LT((r.bias_b_uT - true_bias<T>()).norm(), this->tol_uT()) << r.bias_b_uT.transpose();
  EXPECT_LT((r.field_n_uT - true_field<T>()).norm(), this->tol_uT()) << r.field_n_uT.transpose();
  EXPECT_LT(r.residual_rms_uT, this->is_float() ? T(0.1) : T(1e-5));
  EXPECT_EQ(r.samples, C.size());
  // The pointer-range overload gives the same answer.
  const auto r2 = mfm::calibrate_mag_bias<T>(C.data(), m.data(), C.size(), this->opts());
  EXPECT_EQ(r2.bias_b_uT, r.bias_b_uT);
  EXPECT_EQ(r2.iterations, r.iterations);
}

// The iteration on the sums is the paper's iteration on the samples: run Eqs. 2, 3, 1, 3 sample by
// sample and compare after the same number of bias updates.
TYPED_TEST(MagCalibration, SumsIterationEqualsSampleBySampleIteration) {
  using T = TypeParam;
  const auto C = all_axis_attitudes<T>(50);
  auto m = measure(C);
  for (std::size_t i = 0; i < m.size(); ++i) {
    const double x = static_cast<double>(i);
    m[i] += mfm::Vec3<T>(T(std::sin(3.0 * x)), T(0), T(std::cos(5.0 * x)));
  }
  const std::size_t k = C.size();
  mfm::Vec3<T> M = mfm::Vec3<T>::Zero(), b = mfm::Vec3<T>::Zero();
  for (std::size_t i = 0; i < k; ++i) M += C[i] * m[i] / T(k);  // Eq. 2
  for (int it = 0; it < 3; ++it) {
    if (it > 0) {
      mfm::Vec3<T> M_next = mfm::Vec3<T>::Zero();
      for (std::size_t i = 0; i < k; ++i) M_next += C[i] * (m[i] - b) / T(k);  // Eq. 1
      M = M_next;
    }
    b.setZero();
    for (std::size_t i = 0; i < k; ++i) b += (m[i] - C[i].transpose() * M) / T(k);  // Eq. 3
  }
  auto o = this->opts();
  o.max_iterations = 3;
  const auto r = mfm::calibrate_mag_bias<T>(C.data(), m.data(), k, o);
  EXPECT_EQ(r.iterations, 3);
  EXPECT_LT((r.bias_b_uT - b).norm(), this->is_float() ? T(1e-3) : T(1e-10));
  EXPECT_LT((r.field_n_uT - M).norm(), this->is_float() ? T(1e-3) : T(1e-10));
}

// With noise the fixed point is the least-squares solution of m_i = C_n_b,i M + b.
TEST(MagCalibrationLs, FixedPointIsTheLeastSquaresSolution) {
  const auto C = all_axis_attitudes<double>(300);
  auto m = measure(C);
  for (std::size_t i = 0; i < m.size(); ++i) {
    const double x = static_cast<double>(i);
    m[i] += 3.0 * Eigen::Vector3d(std::sin(1.7 * x), std::cos(2.9 * x + 1), std::sin(0.37 * x * x));
  }
  Eigen::Matrix<double, 6, 6> N = Eigen::Matrix<double, 6, 6>::Zero();
  Eigen::Matrix<double, 6, 1> g = Eigen::Matrix<double, 6, 1>::Zero();
  for (std::size_t i = 0; i < C.size(); ++i) {
    Eigen::Matrix<double, 3, 6> A;
    A << C[i].transpose(), Eigen::Matrix3d::Identity();
    N += A.transpose() * A;
    g += A.transpose() * m[i];
  }
  const Eigen::Matrix<double, 6, 1> x = N.ldlt().solve(g);
  mfm::MagCalibrationOptions<double> o;
  o.gamma_uT = 1e-12;
  o.max_iterations = 100000;
  const auto r = mfm::calibrate_mag_bias<double>(C.data(), m.data(), C.size(), o);
  EXPECT_TRUE(r.converged);
  EXPECT_LT((r.field_n_uT - x.head<3>()).norm(), 1e-8);
  EXPECT_LT((r.bias_b_uT - x.tail<3>()).norm(), 1e-8);
  // conditioning is lambda_min of N / k.
  const Eigen::Matrix<double, 6, 6> Nk = N / static_cast<double>(C.size());
  const double lmin = Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, 6, 6>>(Nk).eigenvalues()(0);
  EXPECT_NEAR(r.conditioning, lmin, 1e-9);
  EXPECT_GT(r.residual_rms_uT, 1.0);
}

// Heading changes only, at a fixed reading pose (a full turn, and an out-and-back walk): the up part of
// M and the bias along the body's up direction trade off. Without a reference this is flagged; the
// known vertical component makes it observable and the bias comes out exactly.
TYPED_TEST(MagCalibration, HeadingOnlyIsUnobservableWithoutReferenceAndRecoveredWithVertical) {
  using T = TypeParam;
  std::vector<std::vector<mfm::Mat3<T>>> sets(2);
  for (int i = 0; i < 360; ++i) sets[0].push_back(reading_pose<T>(T(i) * mfm::kDegToRad<T>));
  for (int i = 0; i < 200; ++i) sets[1].push_back(reading_pose<T>(i < 100 ? T(0.3) : T(0.3) + mfm::kPi<T>));
  const mfm::Vec3<T> body_up = reading_pose<T>(T(0)).transpose() * mfm::Vec3<T>::UnitZ();
  for (const auto& C : sets) {
    const auto m = measure(C);
    const auto r = mfm::calibrate_mag_bias<T>(C.data(), m.data(), C.size(), this->opts());
    EXPECT_FALSE(r.observable);
    EXPECT_LT(r.conditioning, this->is_float() ? T(1e-5) : T(1e-12));
    EXPECT_GT(r.error_gain, T(100));
    EXPECT_GT(std::abs(r.weak_field_n.dot(mfm::Vec3<T>::UnitZ())), T(0.999));  // v = up
    EXPECT_GT(std::abs(r.weak_bias_b.dot(body_up)), T(0.999));                 // u = body up
    EXPECT_LT(r.residual_rms_uT, this->is_float() ? T(0.1) : T(1e-5));  // fits, but is not unique

    auto o = this->opts();
    o.reference = mfm::MagReference::kVertical;
    o.vertical_n_uT = true_field<T>().z();
    const auto rv = mfm::calibrate_mag_bias<T>(C.data(), m.data(), C.size(), o);
    EXPECT_TRUE(rv.observable);
    EXPECT_TRUE(rv.converged);
    EXPECT_GT(rv.conditioning, T(0.99));
    EXPECT_LT((rv.bias_b_uT - true_bias<T>()).norm(), this->tol_uT()) << rv.bias_b_uT.transpose();
    EXPECT_LT((rv.field_n_uT - true_field<T>()).norm(), this->tol_uT()) << rv.field_n_uT.transpose();
  }
}

// One attitude only (a straight walk without sway): even the vertical reference is not enough,
// a full reference is (b from Eq. 3 in one step).
TYPED_TEST(MagCalibration, SingleAttitudeNeedsAFullReference) {
  using T = TypeParam;
  const std::vector<mfm::Mat3<T>> C(100, reading_pose<T>(T(1.1)));
  const auto m = measure(C);
  auto o = this->opts();
  o.reference = mfm::MagReference::kVertical;
  o.vertical_n_uT = true_field<T>().z();
  EXPECT_FALSE(mfm::calibrate_mag_bias<T>(C.data(), m.data(), C.size(), o).observable);
  o.reference = mfm::MagReference::kFull;
  o.field_n_uT = true_field<T>();
  const auto r = mfm::calibrate_mag_bias<T>(C.data(), m.data(), C.size(), o);
  EXPECT_TRUE(r.observable);
  EXPECT_EQ(r.iterations, 1);
  EXPECT_EQ(r.conditioning, T(1));
  EXPECT_LT((r.bias_b_uT - true_bias<T>()).norm(), this->tol_uT());
  EXPECT_EQ(r.field_n_uT, true_field<T>());
}

TYPED_TEST(MagCalibration, EmptyInputIsNotObservable) {
  using T = TypeParam;
  const auto r = mfm::calibrate_mag_bias<T>(nullptr, nullptr, 0);
  EXPECT_FALSE(r.observable);
  EXPECT_FALSE(r.converged);
  EXPECT_EQ(r.samples, 0u);
  EXPECT_TRUE(std::isinf(r.error_gain));
}

// Streaming: the accumulator fed one sample at a time gives the same result.
TYPED_TEST(MagCalibration, AccumulatorMatchesBatch) {
  using T = TypeParam;
  const auto C = all_axis_attitudes<T>(60);
  const auto m = measure(C);
  mfm::MagCalibrationAccumulator<T> acc;
  for (std::size_t i = 0; i < C.size(); ++i) acc.add(C[i], m[i]);
  const auto a = mfm::calibrate_mag_bias(acc, this->opts());
  const auto b = mfm::calibrate_mag_bias<T>(C.data(), m.data(), C.size(), this->opts());
  EXPECT_EQ(a.bias_b_uT, b.bias_b_uT);
  EXPECT_EQ(a.field_n_uT, b.field_n_uT);
}

}  // namespace
