// Grid map core (include/mfm/grid_map.hpp): Eq. 20 bilinear lookup, Eqs. 27-28 gradient, cell
// validity, hull edges, geometry helpers and the allocation-free per-call path, for float and double.

// Allocation guard: tests/core/eigen_malloc_guard.hpp (force-included for this executable).

#include <gtest/gtest.h>

#include "core/scalars.hpp"

#include <Eigen/Core>
#include <cmath>
#include <cstdint>
#include <limits>
#include <random>
#include <string>
#include <utility>
#include <vector>

#include "core/numdiff.hpp"
#include "mfm/grid_map.hpp"

namespace {

using mfm::MapLookupStatus;

/// Owning storage for a test map, with its view.
template <class T>
struct TestMap {
  mfm::GridGeometry<T> g;
  std::vector<T> field;           // nx * ny * 3, (east, north, up) per cell
  std::vector<std::uint8_t> valid;  // nx * ny

  explicit TestMap(const mfm::GridGeometry<T>& geometry)
      : g(geometry), field(static_cast<std::size_t>(3 * geometry.cell_count()), T(0)),
        valid(static_cast<std::size_t>(geometry.cell_count()), 1) {}
  void set(int ix, int iy, const mfm::Vec3<T>& B) {
    const auto i = static_cast<std::size_t>(g.linear_index(ix, iy));
    for (int k = 0; k < 3; ++k) field[3 * i + static_cast<std::size_t>(k)] = B[k];
  }
  void invalidate(int ix, int iy) { valid[static_cast<std::size_t>(g.linear_index(ix, iy))] = 0; }
  mfm::GridMapView<T> view() const { return mfm::GridMapView<T>(g, field.data(), valid.data()); }
};

template <class T>
mfm::GridGeometry<T> test_geometry() {
  mfm::GridGeometry<T> g;
  g.x0_m = T(-1.2);
  g.y0_m = T(0.45);
  g.cell_m = T(0.3);
  g.nx = 7;
  g.ny = 5;
  return g;
}

/// A field that is bilinear in (x, y) per component: B = a + b x + c y + d x y [uT].
template <class T>
struct BilinearField {
  mfm::Vec3<T> a{T(20), T(-30), T(45)}, b{T(1.5), T(-0.7), T(2.0)}, c{T(-0.4), T(0.9), T(1.1)},
      d{T(0.25), T(-0.6), T(0.8)};
  mfm::Vec3<T> value(const mfm::Vec2<T>& p) const { return a + b * p.x() + c * p.y() + d * (p.x() * p.y()); }
  Eigen::Matrix<T, 3, 2> gradient(const mfm::Vec2<T>& p) const {
    Eigen::Matrix<T, 3, 2> J;
    J.col(0) = b + d * p.y();  // d/dx (east)
    J.col(1) = c + d * p.x();  // d/dy (north)
    return J;
  }
};

/// A map whose cells hold independent random field values in [-50, 50] uT (kinks on every line).
template <class T>
TestMap<T> random_map(unsigned seed) {
  TestMap<T> m(test_geometry<T>());
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-50, 50);
  for (int iy = 0; iy < m.g.ny; ++iy)
    for (int ix = 0; ix < m.g.nx; ++ix) m.set(ix, iy, mfm::Vec3<T>(T(u(rng)), T(u(rng)), T(u(rng))));
  return m;
}

/// The point at fractions (fx, fy) of the interpolation interval whose lower-left centre is (ix, iy).
template <class T>
mfm::Vec2<T> point_in_interval(const mfm::GridGeometry<T>& g, int ix, int iy, double fx, double fy) {
  return mfm::Vec2<T>(g.x0_m + (T(ix) + T(fx)) * g.cell_m, g.y0_m + (T(iy) + T(fy)) * g.cell_m);
}

template <class T>
class GridMap : public ::testing::Test {
 protected:
  /// Rounding tolerance relative to the field's magnitude (values of tens of uT).
  static T rel_tol() { return std::is_same<T, float>::value ? T(4e-6) : T(1e-13); }
  static constexpr T kFieldScale_uT = T(100);
};
using Scalars = mfm_test::Scalars;
TYPED_TEST_SUITE(GridMap, Scalars);

TYPED_TEST(GridMap, ReproducesABilinearFieldAndItsGradientEverywhereInside) {
  using T = TypeParam;
  TestMap<T> m(test_geometry<T>());
  const BilinearField<T> f;
  for (int iy = 0; iy < m.g.ny; ++iy)
    for (int ix = 0; ix < m.g.nx; ++ix) m.set(ix, iy, f.value(m.g.cell_centre_m(ix, iy)));
  const auto view = m.view();

  std::vector<mfm::Vec2<T>> points;
  // Hull corners, edge midpoints, points on interior centre lines, and random points.
  const T x_last = m.g.x0_m + T(m.g.nx - 1) * m.g.cell_m, y_last = m.g.y0_m + T(m.g.ny - 1) * m.g.cell_m;
  points.push_back({m.g.x0_m, m.g.y0_m});
  points.push_back({x_last, y_last});
  points.push_back({m.g.x0_m, y_last});
  points.push_back({x_last, m.g.y0_m});
  points.push_back({(m.g.x0_m + x_last) / T(2), y_last});
  points.push_back(point_in_interval(m.g, 3, 1, 0.0, 0.37));
  points.push_back(point_in_interval(m.g, 2, 2, 0.61, 0.0));
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> ux(0, 1);
  for (int i = 0; i < 500; ++i)
    points.push_back({m.g.x0_m + T(ux(rng)) * (x_last - m.g.x0_m), m.g.y0_m + T(ux(rng)) * (y_last - m.g.y0_m)});

  const T tol = this->rel_tol() * this->kFieldScale_uT;
  for (const auto& p : points) {
    mfm::Vec3<T> B;
    Eigen::Matrix<T, 3, 2> J;
    ASSERT_EQ(view.lookup(p, &B, &J), MapLookupStatus::Ok) << p.transpose();
    EXPECT_LT((B - f.value(p)).cwiseAbs().maxCoeff(), tol) << p.transpose();
    // Differences of field values over one cell: rounding of the values divided by the cell size.
    EXPECT_LT((J - f.gradient(p)).cwiseAbs().maxCoeff(), tol / m.g.cell_m) << p.transpose();
    // Without the gradient pointer the value is the same.
    mfm::Vec3<T> B_only;
    ASSERT_EQ(view.lookup(p, &B_only), MapLookupStatus::Ok);
    EXPECT_EQ(B_only, B);
  }
}

TYPED_TEST(GridMap, CellCentresReturnTheCellValueExactly) {
  using T = TypeParam;
  const TestMap<T> m = random_map<T>(11);
  const auto view = m.view();
  for (int iy = 0; iy < m.g.ny; ++iy) {
    for (int ix = 0; ix < m.g.nx; ++ix) {  // including the hull's edges
      mfm::Vec3<T> B;
      ASSERT_EQ(view.lookup(m.g.cell_centre_m(ix, iy), &B), MapLookupStatus::Ok) << ix << "," << iy;
      EXPECT_EQ(B, view.cell_field_n_uT(ix, iy)) << ix << "," << iy;
    }
  }
}

TYPED_TEST(GridMap, GradientMatchesCentralDifferencesAtRandomInteriorPoints) {
  using T = TypeParam;
  const TestMap<T> m = random_map<T>(23);
  const auto view = m.view();
  const auto field = [&](const mfm::Vec2<T>& p) -> mfm::Vec3<T> {
    mfm::Vec3<T> B = mfm::Vec3<T>::Constant(std::numeric_limits<T>::quiet_NaN());
    view.lookup(p, &B);
    return B;
  };
  std::mt19937 rng(5);
  std::uniform_int_distribution<int> cx(0, m.g.nx - 2), cy(0, m.g.ny - 2);
  std::uniform_real_distribution<double> frac(0.1, 0.9);  // away from the kinks on centre lines
  for (int i = 0; i < 200; ++i) {
    const mfm::Vec2<T> p = point_in_interval(m.g, cx(rng), cy(rng), frac(rng), frac(rng));
    mfm::Vec3<T> B;
    Eigen::Matrix<T, 3, 2> J;
    ASSERT_EQ(view.lookup(p, &B, &J), MapLookupStatus::Ok);
    EXPECT_TRUE(mfm::test::jacobian_matches(J, field, p));
  }
}

// On a centre line the interpolant has a kink; the gradient is the one-sided derivative from the
// east (north) side, and on the hull's east (north) edge the one from the west (south) side.
TYPED_TEST(GridMap, GradientOnCentreLinesIsTheDocumentedOneSidedDerivative) {
  using T = TypeParam;
  const TestMap<T> m = random_map<T>(31);
  const auto view = m.view();
  const T h = T(0.25) * m.g.cell_m;  // the interpolant is linear along x within one interval
  const T tol = T(4) * this->rel_tol() * this->kFieldScale_uT / h;
  const auto B_at = [&](const mfm::Vec2<T>& p) {
    mfm::Vec3<T> B;
    EXPECT_EQ(view.lookup(p, &B), MapLookupStatus::Ok) << p.transpose();
    return B;
  };
  const mfm::Vec2<T> dx(h, T(0)), dy(T(0), h);
  struct Case {
    mfm::Vec2<T> p;
    int column;
    T side;  // +1: forward difference, -1: backward
  };
  const T x_last = m.g.x0_m + T(m.g.nx - 1) * m.g.cell_m, y_last = m.g.y0_m + T(m.g.ny - 1) * m.g.cell_m;
  const Case cases[] = {
      {point_in_interval(m.g, 2, 1, 0.0, 0.4), 0, T(1)},   // interior x line: east side
      {point_in_interval(m.g, 1, 3, 0.7, 0.0), 1, T(1)},   // interior y line: north side
      {mfm::Vec2<T>(x_last, m.g.y0_m + T(1.3) * m.g.cell_m), 0, T(-1)},  // east edge: west side
      {mfm::Vec2<T>(m.g.x0_m + T(2.6) * m.g.cell_m, y_last), 1, T(-1)},  // north edge: south side
  };
  for (const auto& c : cases) {
    mfm::Vec3<T> B;
    Eigen::Matrix<T, 3, 2> J;
    ASSERT_EQ(view.lookup(c.p, &B, &J), MapLookupStatus::Ok);
    const mfm::Vec2<T> step = c.column == 0 ? dx : dy;
    const mfm::Vec3<T> one_sided = c.side * (B_at(c.p + c.side * step) - B) / h;
    EXPECT_LT((J.col(c.column) - one_sided).cwiseAbs().maxCoeff(), tol) << c.p.transpose();
    if (c.side > T(0)) {  // interior lines: the other side of the kink (random cells) differs
      const mfm::Vec3<T> other_side = (B - B_at(c.p - step)) / h;
      EXPECT_GT((J.col(c.column) - other_side).cwiseAbs().maxCoeff(), T(1)) << c.p.transpose();
    }
  }
}

TYPED_TEST(GridMap, LookupsTouchingAnInvalidCellReportItAndLeaveOutputsUntouched) {
  using T = TypeParam;
  TestMap<T> m = random_map<T>(41);
  const int bad_x = 3, bad_y = 2;
  m.invalidate(bad_x, bad_y);
  m.set(bad_x, bad_y, mfm::Vec3<T>::Constant(std::numeric_limits<T>::quiet_NaN()));  // never read
  const auto view = m.view();
  EXPECT_FALSE(view.cell_valid(bad_x, bad_y));
  EXPECT_TRUE(view.cell_valid(bad_x - 1, bad_y));

  const mfm::Vec3<T> sentinel = mfm::Vec3<T>::Constant(T(-999));
  const Eigen::Matrix<T, 3, 2> J_sentinel = Eigen::Matrix<T, 3, 2>::Constant(T(-777));
  const auto expect_status = [&](const mfm::Vec2<T>& p, bool with_gradient, MapLookupStatus expected) {
    mfm::Vec3<T> B = sentinel;
    Eigen::Matrix<T, 3, 2> J = J_sentinel;
    EXPECT_EQ(view.lookup(p, &B, with_gradient ? &J : nullptr), expected) << p.transpose();
    if (expected != MapLookupStatus::Ok) {
      EXPECT_EQ(B, sentinel);
      EXPECT_EQ(J, J_sentinel);
    } else {
      EXPECT_TRUE(B.allFinite());
    }
  };
  // The four intervals around the invalid cell centre, and its centre itself.
  for (const auto& [ix, iy] : {std::pair{bad_x - 1, bad_y - 1}, std::pair{bad_x, bad_y - 1},
                               std::pair{bad_x - 1, bad_y}, std::pair{bad_x, bad_y}}) {
    expect_status(point_in_interval(m.g, ix, iy, 0.5, 0.5), false, MapLookupStatus::InvalidCell);
    expect_status(point_in_interval(m.g, ix, iy, 0.5, 0.5), true, MapLookupStatus::InvalidCell);
  }
  expect_status(m.g.cell_centre_m(bad_x, bad_y), false, MapLookupStatus::InvalidCell);
  // An interval that does not include the invalid cell.
  expect_status(point_in_interval(m.g, 0, 0, 0.5, 0.5), true, MapLookupStatus::Ok);
  expect_status(point_in_interval(m.g, bad_x + 1, bad_y, 0.5, 0.5), true, MapLookupStatus::Ok);
  // The centre of the west neighbour: its value does not touch the invalid cell (weight zero),
  // but its gradient reads the east neighbour.
  const mfm::Vec2<T> west = m.g.cell_centre_m(bad_x - 1, bad_y);
  expect_status(west, false, MapLookupStatus::Ok);
  mfm::Vec3<T> B;
  ASSERT_EQ(view.lookup(west, &B), MapLookupStatus::Ok);
  EXPECT_EQ(B, view.cell_field_n_uT(bad_x - 1, bad_y));
  expect_status(west, true, MapLookupStatus::InvalidCell);
  // The centre of the east neighbour: its gradient reads its own east and north neighbours only.
  expect_status(m.g.cell_centre_m(bad_x + 1, bad_y), true, MapLookupStatus::Ok);
  // On the line between the invalid cell and its north neighbour, away from the centres.
  expect_status(point_in_interval(m.g, bad_x, bad_y, 0.3, 0.0), false, MapLookupStatus::InvalidCell);
}

TYPED_TEST(GridMap, OutsideTheHullOfCellCentresIsOutsideMap) {
  using T = TypeParam;
  const TestMap<T> m = random_map<T>(53);
  const auto view = m.view();
  const T eps = T(1e-3) * m.g.cell_m;
  const T x_last = m.g.x0_m + T(m.g.nx - 1) * m.g.cell_m, y_last = m.g.y0_m + T(m.g.ny - 1) * m.g.cell_m;
  const T y_mid = m.g.y0_m + T(1.5) * m.g.cell_m, x_mid = m.g.x0_m + T(2.5) * m.g.cell_m;
  const T nan = std::numeric_limits<T>::quiet_NaN(), inf = std::numeric_limits<T>::infinity();
  const mfm::Vec3<T> sentinel = mfm::Vec3<T>::Constant(T(-999));
  const mfm::Vec2<T> outside[] = {{m.g.x0_m - eps, y_mid}, {x_last + eps, y_mid}, {x_mid, m.g.y0_m - eps},
                                  {x_mid, y_last + eps},   {T(1e30), y_mid},      {x_mid, T(-1e30)},
                                  {nan, y_mid},            {x_mid, nan},          {inf, y_mid}};
  for (const auto& p : outside) {
    mfm::Vec3<T> B = sentinel;
    Eigen::Matrix<T, 3, 2> J = Eigen::Matrix<T, 3, 2>::Zero();
    EXPECT_EQ(view.lookup(p, &B, &J), MapLookupStatus::OutsideMap) << p.transpose();
    EXPECT_EQ(B, sentinel);
    EXPECT_EQ(J, (Eigen::Matrix<T, 3, 2>::Zero()));
  }
  // The hull's own edges are inside.
  mfm::Vec3<T> B;
  EXPECT_EQ(view.lookup(mfm::Vec2<T>(x_last, y_last), &B), MapLookupStatus::Ok);
  EXPECT_EQ(view.lookup(mfm::Vec2<T>(m.g.x0_m, y_mid), &B), MapLookupStatus::Ok);
  // A grid one cell wide has a hull without interior; an empty view has no map at all.
  mfm::GridGeometry<T> thin = m.g;
  thin.nx = 1;
  const mfm::GridMapView<T> thin_view(thin, m.field.data(), m.valid.data());
  EXPECT_EQ(thin_view.lookup(m.g.cell_centre_m(0, 1), &B), MapLookupStatus::OutsideMap);
  EXPECT_EQ(mfm::GridMapView<T>().lookup(mfm::Vec2<T>::Zero(), &B), MapLookupStatus::OutsideMap);
}

TYPED_TEST(GridMap, GeometryHelpers) {
  using T = TypeParam;
  const auto g = test_geometry<T>();  // x0 -1.2, y0 0.45, cell 0.3, 7 x 5
  EXPECT_TRUE(g.is_well_formed());
  EXPECT_EQ(g.cell_count(), 35);
  EXPECT_EQ(g.linear_index(2, 3), 3 * 7 + 2);
  EXPECT_NEAR(g.cell_centre_m(2, 3).x(), T(-0.6), T(1e-6));
  EXPECT_NEAR(g.cell_centre_m(2, 3).y(), T(1.35), T(1e-6));
  EXPECT_EQ(g.cell_centre_m(g.linear_index(2, 3)), g.cell_centre_m(2, 3));
  EXPECT_TRUE(g.contains_cell(6, 4));
  EXPECT_FALSE(g.contains_cell(7, 0));
  EXPECT_FALSE(g.contains_cell(0, -1));
  int ix = -1, iy = -1;
  ASSERT_TRUE(g.cell_of(mfm::Vec2<T>(T(-0.6) + T(0.14), T(1.35) - T(0.14)), &ix, &iy));
  EXPECT_EQ(ix, 2);
  EXPECT_EQ(iy, 3);
  // The cells' squares extend half a cell beyond the centre hull; outside them there is no cell.
  EXPECT_TRUE(g.contains(mfm::Vec2<T>(T(-1.2) - T(0.14), T(0.45) - T(0.14))));
  EXPECT_FALSE(g.contains(mfm::Vec2<T>(T(-1.2) - T(0.16), T(0.45))));
  EXPECT_FALSE(g.contains(mfm::Vec2<T>(T(-1.2) + T(6.6) * T(0.3), T(0.45))));
  EXPECT_FALSE(g.contains(mfm::Vec2<T>(std::numeric_limits<T>::quiet_NaN(), T(0.45))));
  mfm::GridGeometry<T> bad = g;
  bad.cell_m = T(0);
  EXPECT_FALSE(bad.is_well_formed());
  bad = g;
  bad.ny = 0;
  EXPECT_FALSE(bad.is_well_formed());
  const auto gd = g.template cast<double>();
  EXPECT_EQ(gd.nx, 7);
  EXPECT_EQ(gd.cell_m, static_cast<double>(g.cell_m));
}

TYPED_TEST(GridMap, NoHeapAllocationOnTheLookupPath) {
  using T = TypeParam;
  const TestMap<T> m = random_map<T>(61);
  const auto view = m.view();
  std::vector<mfm::Vec2<T>> points;
  for (int i = 0; i < 50; ++i) points.push_back(point_in_interval(m.g, i % 6, i % 4, 0.02 * i, 0.5));
  points.push_back(m.g.cell_centre_m(0, 0));
  points.push_back(mfm::Vec2<T>(T(100), T(100)));  // outside

  ASSERT_TRUE(mfm_test::eigen_allocation_guard_is_live()) << "allocation guard is not armed";

  T checksum = T(0);
  const int allocations = mfm_test::eigen_allocations_in([&] {
    for (const auto& p : points) {
      mfm::Vec3<T> B = mfm::Vec3<T>::Zero();
      Eigen::Matrix<T, 3, 2> J = Eigen::Matrix<T, 3, 2>::Zero();
      if (view.lookup(p, &B, &J) == MapLookupStatus::Ok) checksum += B.sum() + J.sum();
    }
  });
  EXPECT_EQ(allocations, 0) << "the lookup allocated";
  EXPECT_TRUE(std::isfinite(checksum));
}

// The Jacobian checker itself: it accepts a right Jacobian and rejects a slightly wrong one.
TYPED_TEST(GridMap, NumDiffCheckerRejectsAWrongJacobian) {
  using T = TypeParam;
  const auto f = [](const Eigen::Matrix<T, 2, 1>& x) -> Eigen::Matrix<T, 3, 1> {
    return Eigen::Matrix<T, 3, 1>(x[0] * x[1], std::sin(x[0]), x[1] * x[1] * x[1]);
  };
  const Eigen::Matrix<T, 2, 1> x(T(0.7), T(-1.3));
  Eigen::Matrix<T, 3, 2> J;
  J << x[1], x[0], std::cos(x[0]), T(0), T(0), T(3) * x[1] * x[1];
  EXPECT_TRUE(mfm::test::jacobian_matches(J, f, x));
  Eigen::Matrix<T, 3, 2> wrong = J;
  wrong(1, 0) *= T(1.05);
  EXPECT_FALSE(mfm::test::jacobian_matches(wrong, f, x));
  wrong = J;
  wrong.col(0).swap(wrong.col(1));
  EXPECT_FALSE(mfm::test::jacobian_matches(wrong, f, x));
}

}  // namespace

// The matcher's corner planes: each bit as defined (a cell of the corner set invalid or outside
// the grid, padding set) after a fill, and after cells change with grid_corner_bits_update(), on
// grids narrower and wider than a 64-bit word.
TEST(GridCornerBits, MatchTheirDefinitionAfterFillAndUpdates) {
  std::mt19937 rng(3);
  for (const auto& size : std::vector<std::pair<int, int>>{{7, 5}, {64, 3}, {130, 4}, {1, 1}}) {
    const int nx = size.first, ny = size.second;  // not a structured binding: lambdas below capture them (C++20)
    std::vector<std::uint8_t> valid(static_cast<std::size_t>(nx * ny));
    for (auto& v : valid) v = rng() % 5 != 0;
    std::vector<std::uint64_t> bits(mfm::grid_corner_bits_size(nx, ny));
    const int wpr = mfm::grid_corner_words_per_row(nx);
    ASSERT_GE(wpr * 64, nx);
    const auto check = [&](const std::string& when) {
      const auto ok = [&](int x, int y) { return x < nx && y < ny && valid[static_cast<std::size_t>(y * nx + x)] != 0; };
      for (int p = 0; p < 4; ++p)
        for (int iy = 0; iy < ny; ++iy)
          for (int ix = 0; ix < wpr * 64; ++ix) {
            const int hx = p & 1, hy = p >> 1;
            const bool good = ix < nx && ok(ix, iy) && (!hx || ok(ix + 1, iy)) && (!hy || ok(ix, iy + 1)) &&
                              (!(hx && hy) || ok(ix + 1, iy + 1));
            const std::uint64_t w = bits[static_cast<std::size_t>((p * ny + iy) * wpr + ix / 64)];
            ASSERT_EQ(((w >> (ix % 64)) & 1u) != 0, !good) << when << " " << nx << "x" << ny << " plane " << p << " cell " << ix << "," << iy;
          }
    };
    mfm::grid_corner_bits_fill(nx, ny, valid.data(), bits.data());
    check("fill");
    for (int k = 0; k < 40; ++k) {
      const int ix = static_cast<int>(rng() % nx), iy = static_cast<int>(rng() % ny);
      valid[static_cast<std::size_t>(iy * nx + ix)] ^= 1;
      mfm::grid_corner_bits_update(nx, ny, valid.data(), bits.data(), ix, iy);
    }
    check("updates");
  }
}
