#pragma once
/// @file types.hpp
/// Fixed-size Eigen aliases and physical constants shared by the whole core.
///
/// Core headers (everything directly in include/mfm/) depend on Eigen and the C++ standard library
/// only, are templated on the scalar type, and contain no file, stream, thread or exception code.

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <new>
#include <utility>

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

/// A matrix that is mostly zeros (the filter's transition Phi = I + F dt and noise input G), kept as
/// the nonzero entries of each row, found once at construction, to multiply with. Its products sum
/// only those entries, in the order of mul (k ascending, the first term a product, then one add per
/// term). Skipping a term 0 * b(k, j) leaves the sum's value unchanged, so for finite operands the
/// products are mul's bit for bit (up to the sign of an exact zero), with the work proportional to
/// the nonzeros instead of the size.
template <class Scalar, int R, int K>
struct SparseRows {
  static_assert(R != Eigen::Dynamic && K != Eigen::Dynamic, "fixed sizes only");
  int count[R];
  int col[R][K];
  Scalar value[R][K];

  explicit SparseRows(const Eigen::Matrix<Scalar, R, K>& a) {
    for (int i = 0; i < R; ++i) {  // without branches: every entry is written, zeros overwritten
      int n = 0;
      for (int k = 0; k < K; ++k) {
        col[i][n] = k;
        value[i][n] = a(i, k);
        n += a(i, k) != Scalar(0);
      }
      count[i] = n;
    }
  }

  /// Entries of a at the places of `pattern`, which must hold every nonzero of a (more is fine: a
  /// zero term leaves the sums as they are). For matrices of a fixed structure, such as the
  /// transition, the pattern is found once and each new matrix only gathers its values.
  SparseRows(const SparseRows& pattern, const Eigen::Matrix<Scalar, R, K>& a) {
    for (int i = 0; i < R; ++i) {
      count[i] = pattern.count[i];
      for (int t = 0; t < count[i]; ++t) {
        col[i][t] = pattern.col[i][t];
        value[i][t] = a(i, col[i][t]);
      }
    }
  }

  /// a b. Rows of b are read whole, from a row-major copy, so each row of the result is a few
  /// vector multiply-adds.
  template <class B>
  Eigen::Matrix<Scalar, R, B::ColsAtCompileTime> times(const Eigen::MatrixBase<B>& b) const {
    constexpr int C = B::ColsAtCompileTime;
    static_assert(C != Eigen::Dynamic && int(B::RowsAtCompileTime) == K, "a b needs b with K fixed rows");
    constexpr int kRowMajor = C == 1 ? Eigen::ColMajor : Eigen::RowMajor;
    const Eigen::Matrix<Scalar, K, C, kRowMajor> br = b;
    Eigen::Matrix<Scalar, R, C, kRowMajor> res;
    for (int i = 0; i < R; ++i) {
      if (count[i] == 0) {
        res.row(i).setZero();
        continue;
      }
      res.row(i) = br.row(col[i][0]) * value[i][0];
      for (int t = 1; t < count[i]; ++t) res.row(i) += br.row(col[i][t]) * value[i][t];
    }
    return res;
  }

  /// m a^T, one column of the result at a time over row j's nonzeros.
  template <class M>
  Eigen::Matrix<Scalar, M::RowsAtCompileTime, R> times_transpose_of(const Eigen::MatrixBase<M>& m) const {
    static_assert(M::RowsAtCompileTime != Eigen::Dynamic && int(M::ColsAtCompileTime) == K,
                  "m a^T needs m with K fixed columns");
    Eigen::Matrix<Scalar, M::RowsAtCompileTime, R> res;
    for (int j = 0; j < R; ++j) {
      if (count[j] == 0) {
        res.col(j).setZero();
        continue;
      }
      res.col(j) = m.col(col[j][0]) * value[j][0];
      for (int t = 1; t < count[j]; ++t) res.col(j) += m.col(col[j][t]) * value[j][t];
    }
    return res;
  }
};

/// An optional T whose storage is not touched until a value is made: std::optional's default
/// constructor zero-fills its storage here (GCC 12), which for an array of large objects (a bank's
/// hypotheses, 24 x 650 kB) touches all their memory up front. emplace(), reset(), has_value(),
/// * and ->; not copyable.
template <class T>
class LazyOptional {
 public:
  LazyOptional() noexcept {}
  LazyOptional(const LazyOptional&) = delete;
  LazyOptional& operator=(const LazyOptional&) = delete;
  ~LazyOptional() { reset(); }
  /// Destroys the value held, if any, then makes one from `args` (which must not refer to it).
  template <class... Args>
  T& emplace(Args&&... args) {
    reset();
    T* p = ::new (static_cast<void*>(bytes_)) T(std::forward<Args>(args)...);
    engaged_ = true;
    return *p;
  }
  void reset() noexcept {
    if (engaged_) {
      get()->~T();
      engaged_ = false;
    }
  }
  bool has_value() const noexcept { return engaged_; }
  explicit operator bool() const noexcept { return engaged_; }
  T& operator*() noexcept { return *get(); }
  const T& operator*() const noexcept { return *get(); }
  T* operator->() noexcept { return get(); }
  const T* operator->() const noexcept { return get(); }

 private:
  T* get() noexcept { return std::launder(reinterpret_cast<T*>(bytes_)); }
  const T* get() const noexcept { return std::launder(reinterpret_cast<const T*>(bytes_)); }
  alignas(T) unsigned char bytes_[sizeof(T)];
  bool engaged_ = false;
};

/// Physical limits of a sensor sample: beyond them a value is not a measurement (a glitch, a wrong
/// unit). The Locator's push API refuses such samples (SamplePush::OutOfRange) and the library's
/// readers refuse such values naming file, line and field (io/csv.hpp physical_limit).
namespace sensor_limits {
inline constexpr double kTime_s = 1e10;              ///< |t| [s] (317 years)
inline constexpr double kAcceleration_mps2 = 2000;  ///< |component| [m/s^2] (about 200 g)
inline constexpr double kAngularRate_radps = 100;   ///< |component| [rad/s]
inline constexpr double kMagneticField_uT = 1e4;    ///< |component| [uT] (Earth's field is 25-65)
}  // namespace sensor_limits

/// Mathematical and physical constants, as templates so that float code stays float.
template <class Scalar> inline constexpr Scalar kPi = Scalar(3.141592653589793238462643383279502884L);
template <class Scalar> inline constexpr Scalar kDegToRad = kPi<Scalar> / Scalar(180);
template <class Scalar> inline constexpr Scalar kRadToDeg = Scalar(180) / kPi<Scalar>;
/// Standard gravity [m/s^2] (the conventional value; local gravity differs by < 0.3 %).
template <class Scalar> inline constexpr Scalar kStandardGravity_mps2 = Scalar(9.80665);

}  // namespace mfm
