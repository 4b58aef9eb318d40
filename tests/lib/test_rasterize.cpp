// Map generation from field samples: Eq. 5 along poses, per-cell means / counts / spreads (Eq. 7),
// the grid's origin, and Eq. 6's interpolation of empty cells, on cases with known answers.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <map>
#include <stdexcept>
#include <utility>
#include <vector>

#include "mfm/map/rasterize.hpp"
#include "mfm/sim/rng.hpp"

namespace {

using mfm::io::FieldSample;
using mfm::map::MagneticMap;
using mfm::map::RasterOptions;

FieldSample sample(double x, double y, const Eigen::Vector3d& B, double t = 0) {
  FieldSample s;
  s.t_s = t;
  s.p_xy_m = Eigen::Vector2d(x, y);
  s.B_n_uT = B;
  return s;
}

RasterOptions no_interpolation(double cell) {
  RasterOptions o;
  o.cell_m = cell;
  o.interpolation_radius_m = 0;
  return o;
}

void expect_near(const Eigen::Vector3d& a, const Eigen::Vector3d& b, double tol, const std::string& what = "") {
  EXPECT_LE((a - b).cwiseAbs().maxCoeff(), tol) << what << ": " << a.transpose() << " vs " << b.transpose();
}

// A linear field B(p) = B0 + G p: a cell's mean is the field at the mean of its samples' positions,
// and its spread the RMS of |G (p_i - p_mean)|.
TEST(Rasterize, LinearFieldCellsEqualFieldAtSampleMean) {
  const Eigen::Vector3d B0(5, 20, -40);
  Eigen::Matrix<double, 3, 2> G;
  G << 2.0, -1.0, 0.5, 3.0, -4.0, 1.5;
  auto field = [&](const Eigen::Vector2d& p) -> Eigen::Vector3d { return B0 + G * p; };
  mfm::sim::Rng rng(42);
  std::vector<FieldSample> samples;
  for (int i = 0; i < 20000; ++i) {
    const Eigen::Vector2d p(rng.uniform(-1.0, 2.0), rng.uniform(0.2, 1.7));
    samples.push_back(sample(p.x(), p.y(), field(p), i));
  }
  // Plus a dense line of samples north of the block.
  for (int i = 0; i <= 300; ++i) samples.push_back(sample(-1.0 + 0.01 * i, 2.6, field(Eigen::Vector2d(-1.0 + 0.01 * i, 2.6))));
  mfm::map::RasterStats st;
  const MagneticMap m = mfm::map::rasterize(samples, no_interpolation(0.25), &st);
  const auto& g = m.geometry();

  // Group the samples by the map's own cell_of(): the rasteriser must agree with the geometry.
  std::map<int, std::vector<Eigen::Vector2d>> by_cell;
  for (const auto& s : samples) {
    int ix = -1, iy = -1;
    ASSERT_TRUE(g.cell_of(s.p_xy_m, &ix, &iy)) << s.p_xy_m.transpose();
    by_cell[g.linear_index(ix, iy)].push_back(s.p_xy_m);
  }
  EXPECT_EQ(st.measured_cells, static_cast<int>(by_cell.size()));
  EXPECT_EQ(st.interpolated_cells, 0);
  EXPECT_EQ(st.total_cells, g.cell_count());
  EXPECT_EQ(m.valid_cell_count(), static_cast<int>(by_cell.size()));
  for (const auto& [c, ps] : by_cell) {
    const int ix = c % g.nx, iy = c / g.nx;
    Eigen::Vector2d mean = Eigen::Vector2d::Zero();
    for (const auto& p : ps) mean += p;
    mean /= static_cast<double>(ps.size());
    double sq = 0;
    for (const auto& p : ps) sq += (G * (p - mean)).squaredNorm();
    ASSERT_TRUE(m.valid(ix, iy));
    EXPECT_EQ(m.sample_count(ix, iy), static_cast<int>(ps.size()));
    expect_near(m.field_n_uT(ix, iy), field(mean), 1e-9, "cell " + std::to_string(c));
    ASSERT_TRUE(m.spread_uT(ix, iy).has_value());
    EXPECT_NEAR(*m.spread_uT(ix, iy), std::sqrt(sq / static_cast<double>(ps.size())), 1e-9);
  }
  // The gap rows between the block (y <= 1.7) and the line (y = 2.6) hold nothing.
  int ix = 0, iy = 0;
  ASSERT_TRUE(g.cell_of(Eigen::Vector2d(0.5, 2.1), &ix, &iy));
  EXPECT_FALSE(m.valid(ix, iy));
}

TEST(Rasterize, GridOriginIsOnTheAnchorLattice) {
  const Eigen::Vector3d B(1, 2, 3);
  std::vector<FieldSample> s{sample(0.3, -0.2, B), sample(1.2, 0.6, B)};
  MagneticMap m = mfm::map::rasterize(s, no_interpolation(0.5));
  EXPECT_EQ(m.geometry().x0_m, 0.5);
  EXPECT_EQ(m.geometry().y0_m, 0.0);
  EXPECT_EQ(m.geometry().nx, 2);
  EXPECT_EQ(m.geometry().ny, 2);
  EXPECT_EQ(m.geometry().cell_m, 0.5);
  EXPECT_TRUE(m.valid(0, 0));
  EXPECT_TRUE(m.valid(1, 1));
  EXPECT_FALSE(m.valid(1, 0));

  RasterOptions o = no_interpolation(0.5);
  o.grid_anchor_m = Eigen::Vector2d(0.1, 0.1);
  m = mfm::map::rasterize(s, o);
  EXPECT_NEAR(m.geometry().x0_m, 0.1, 1e-15);
  EXPECT_NEAR(m.geometry().y0_m, -0.4, 1e-15);
  EXPECT_EQ(m.geometry().nx, 3);
  EXPECT_EQ(m.geometry().ny, 3);

  // A point on a shared edge goes to the east / north cell, as GridGeometry::cell_of.
  s = {sample(-0.25, 0, B), sample(0.25, 0.25, B)};
  m = mfm::map::rasterize(s, no_interpolation(0.5));
  EXPECT_EQ(m.geometry().x0_m, 0.0);
  EXPECT_EQ(m.geometry().y0_m, 0.0);
  EXPECT_EQ(m.geometry().nx, 2);
  EXPECT_EQ(m.geometry().ny, 2);
  EXPECT_TRUE(m.valid(0, 0));
  EXPECT_TRUE(m.valid(1, 1));

  // One sample: a 1 x 1 map; metadata.
  o = no_interpolation(0.3);
  o.floor = -2;
  m = mfm::map::rasterize({sample(10, 10, B)}, o);
  EXPECT_EQ(m.cell_count(), 1);
  EXPECT_EQ(m.meta.floor, -2);
  EXPECT_EQ(m.meta.creation.interpolation_radius_m, 0.0);
  EXPECT_TRUE(m.meta.biases.empty());
}

TEST(Rasterize, CountAndSpread) {
  // Cell (0, 0): (1,0,0), (3,0,0): mean (2,0,0), spread 1.
  // Cell (1, 0): (0,0,0) twice and (0,3,0): mean (0,1,0), deviations 1, 1, 2: spread sqrt(2).
  // Cell (0, 1): one sample: spread 0.
  std::vector<FieldSample> s{sample(0.0, 0.0, {1, 0, 0}), sample(0.1, -0.1, {3, 0, 0}),
                             sample(1.0, 0.0, {0, 0, 0}), sample(1.1, 0.1, {0, 0, 0}),
                             sample(0.9, 0.0, {0, 3, 0}), sample(0.0, 1.0, {7, 8, 9})};
  const MagneticMap m = mfm::map::rasterize(s, no_interpolation(1.0));
  ASSERT_EQ(m.geometry().nx, 2);
  ASSERT_EQ(m.geometry().ny, 2);
  EXPECT_EQ(m.sample_count(0, 0), 2);
  expect_near(m.field_n_uT(0, 0), {2, 0, 0}, 1e-15);
  EXPECT_NEAR(*m.spread_uT(0, 0), 1.0, 1e-15);
  EXPECT_EQ(m.sample_count(1, 0), 3);
  expect_near(m.field_n_uT(1, 0), {0, 1, 0}, 1e-15);
  EXPECT_NEAR(*m.spread_uT(1, 0), std::sqrt(2.0), 1e-15);
  EXPECT_EQ(m.sample_count(0, 1), 1);
  EXPECT_EQ(*m.spread_uT(0, 1), 0.0);
  EXPECT_FALSE(m.valid(1, 1));
  EXPECT_EQ(m.sample_count(1, 1), 0);
  EXPECT_FALSE(m.spread_uT(1, 1).has_value());
}

MagneticMap empty_map(int nx, int ny, double cell) {
  mfm::GridGeometryd g;
  g.cell_m = cell;
  g.nx = nx;
  g.ny = ny;
  return MagneticMap(g);
}

// Eq. 6 along one line: one pair per cell, inverse-distance weights, and the radius as a hard limit
// (a neighbour at exactly the radius counts, within rounding: 3 * 0.1 > 0.3 in doubles).
TEST(InterpolateEmptyCells, OnePairAndRadius) {
  const Eigen::Vector3d A(0, 0, 0), B(3, 6, -9), C(9, 0, 3);
  MagneticMap m = empty_map(10, 1, 0.1);
  m.set_cell(0, 0, A, 4, 0.5);
  m.set_cell(3, 0, B, 4, 0.5);
  m.set_cell(9, 0, C, 4, 0.5);
  MagneticMap tight = m;
  EXPECT_EQ(mfm::map::interpolate_empty_cells(m, 0.3), 3);
  EXPECT_EQ(m.meta.creation.interpolation_radius_m, 0.3);
  expect_near(m.field_n_uT(1, 0), (B + 2 * A) / 3, 1e-12, "cell 1");  // d_W = 0.1, d_E = 0.2
  expect_near(m.field_n_uT(2, 0), (2 * B + A) / 3, 1e-12, "cell 2");
  expect_near(m.field_n_uT(6, 0), (B + C) / 2, 1e-12, "cell 6");      // both at the radius
  for (int ix : {4, 5, 7, 8}) EXPECT_FALSE(m.valid(ix, 0)) << ix;      // one side beyond 0.3 m
  EXPECT_EQ(m.sample_count(1, 0), 0);
  EXPECT_FALSE(m.spread_uT(1, 0).has_value());
  EXPECT_EQ(m.sample_count(3, 0), 4);  // measured cells untouched
  expect_near(m.field_n_uT(3, 0), B, 0);

  EXPECT_EQ(mfm::map::interpolate_empty_cells(tight, 0.29), 2);  // cell 6 is now out of reach
  EXPECT_FALSE(tight.valid(6, 0));
  MagneticMap none = empty_map(10, 1, 0.1);
  none.set_cell(0, 0, A);
  EXPECT_EQ(mfm::map::interpolate_empty_cells(none, 0.0), 0);
  EXPECT_EQ(none.valid_cell_count(), 1);
}

// Eq. 6 with three pairs (as the paper's figure): E-W at unequal distances, N-S and NE-SW at equal
// ones; NW-SE has only one side within the radius. Cell (1, 2), W of the centre, is filled earlier
// in the same pass and must not be used.
TEST(InterpolateEmptyCells, ThreePairs) {
  MagneticMap m = empty_map(5, 5, 1.0);
  const Eigen::Vector3d a(6, 0, 0), b(0, 9, 0), c(0, 0, 4), d(2, 2, 2), e(10, 0, 0), f(0, 0, 10),
      g(100, 100, 100), h(-50, 0, 0);
  m.set_cell(3, 2, a, 1);  // E, d = 1
  m.set_cell(0, 2, b, 1);  // W, d = 2 ((1, 2) is empty)
  m.set_cell(2, 3, c, 1);  // N, d = 1
  m.set_cell(2, 1, d, 1);  // S, d = 1
  m.set_cell(3, 3, e, 1);  // NE, d = sqrt 2
  m.set_cell(1, 1, f, 1);  // SW, d = sqrt 2
  m.set_cell(1, 3, g, 1);  // NW, d = sqrt 2
  m.set_cell(4, 0, h, 1);  // SE, d = 2 sqrt 2 > 2 ((3, 1) is empty)
  mfm::map::interpolate_empty_cells(m, 2.0);
  const Eigen::Vector3d ew = (1 * b + 2 * a) / 3;  // (4, 3, 0)
  const Eigen::Vector3d ns = (c + d) / 2;          // (1, 1, 3)
  const Eigen::Vector3d diag = (e + f) / 2;        // (5, 0, 5)
  ASSERT_TRUE(m.valid(2, 2));
  expect_near(m.field_n_uT(2, 2), (ew + ns + diag) / 3, 1e-12, "centre");
  expect_near(m.field_n_uT(2, 2), Eigen::Vector3d(10.0 / 3, 4.0 / 3, 8.0 / 3), 1e-12, "centre (numbers)");
  EXPECT_EQ(m.sample_count(2, 2), 0);
}

// Only measured cells feed the interpolation: (1, 0) is filled from its E-W pair; (1, 1) would get
// a N-S pair from (1, 2) and the freshly filled (1, 0), but (1, 0) was not measured.
TEST(InterpolateEmptyCells, UsesMeasuredCellsOnly) {
  MagneticMap m = empty_map(3, 3, 1.0);
  const Eigen::Vector3d p(2, 0, 0), q(4, 0, 0), r(0, 0, 8);
  m.set_cell(0, 0, p, 2, 0.1);
  m.set_cell(2, 0, q, 2, 0.1);
  m.set_cell(1, 2, r, 2, 0.1);
  EXPECT_EQ(mfm::map::interpolate_empty_cells(m, 2.0), 1);
  expect_near(m.field_n_uT(1, 0), (p + q) / 2, 1e-15);
  EXPECT_FALSE(m.valid(1, 1));
  EXPECT_EQ(m.valid_cell_count(), 4);
}

TEST(Rasterize, InterpolatesWithRadius) {
  // Samples at the centres of cells 0 and 2 of a row: cell 1 is filled (radius 1 m), and counted.
  std::vector<FieldSample> s{sample(0, 0, {0, 0, 0}), sample(0.6, 0, {3, 3, 3})};
  RasterOptions o;  // 0.3 m cells, 1 m radius
  mfm::map::RasterStats st;
  const MagneticMap m = mfm::map::rasterize(s, o, &st);
  ASSERT_EQ(m.geometry().nx, 3);
  EXPECT_EQ(st.measured_cells, 2);
  EXPECT_EQ(st.interpolated_cells, 1);
  EXPECT_EQ(st.total_cells, 3);
  expect_near(m.field_n_uT(1, 0), {1.5, 1.5, 1.5}, 1e-12);
  EXPECT_EQ(m.meta.creation.interpolation_radius_m, 1.0);
}

TEST(Rasterize, BadInput) {
  const Eigen::Vector3d B(1, 2, 3);
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double inf = std::numeric_limits<double>::infinity();
  RasterOptions o;
  EXPECT_THROW(mfm::map::rasterize({}, o), std::invalid_argument);
  EXPECT_THROW(mfm::map::rasterize({sample(nan, 0, B)}, o), std::invalid_argument);
  EXPECT_THROW(mfm::map::rasterize({sample(0, inf, B)}, o), std::invalid_argument);
  EXPECT_THROW(mfm::map::rasterize({sample(0, 0, {1, nan, 3})}, o), std::invalid_argument);
  EXPECT_THROW(mfm::map::rasterize({sample(0, 0, B, nan)}, o), std::invalid_argument);
  for (double cell : {0.0, -0.3, nan, inf}) {
    o.cell_m = cell;
    EXPECT_THROW(mfm::map::rasterize({sample(0, 0, B)}, o), std::invalid_argument) << cell;
  }
  o = RasterOptions{};
  for (double r : {-1.0, nan, inf}) {
    o.interpolation_radius_m = r;
    EXPECT_THROW(mfm::map::rasterize({sample(0, 0, B)}, o), std::invalid_argument) << r;
  }
  o = RasterOptions{};
  o.grid_anchor_m.x() = nan;
  EXPECT_THROW(mfm::map::rasterize({sample(0, 0, B)}, o), std::invalid_argument);
  o = RasterOptions{};
  // 1 km x 1 km at 1 cm: 1e10 cells.
  o.cell_m = 0.01;
  EXPECT_THROW(mfm::map::rasterize({sample(0, 0, B), sample(1000, 1000, B)}, o), std::invalid_argument);
  MagneticMap m = empty_map(2, 2, 1);
  EXPECT_THROW(mfm::map::interpolate_empty_cells(m, -0.5), std::invalid_argument);
  EXPECT_THROW(mfm::map::interpolate_empty_cells(m, nan), std::invalid_argument);
}

// Eq. 5 along poses: the pose slerped at each magnetometer time, gaps and the span respected.
TEST(FieldSamplesFromPoses, InterpolatesPosesAndSkipsGaps) {
  // Poses at t = 0, 1, 2 moving east at 1 m/s and turning about up at 90 deg/s (slerp is exact for
  // one axis), then a 2 s gap to t = 4.
  auto yaw = [](double deg) { return Eigen::Quaterniond(Eigen::AngleAxisd(deg * M_PI / 180, Eigen::Vector3d::UnitZ())); };
  std::vector<mfm::io::PoseSample> poses;
  for (double t : {0.0, 1.0, 2.0, 4.0}) {
    mfm::io::PoseSample p;
    p.t_s = t;
    p.p_n_m = Eigen::Vector3d(t, 2 * t, 1.3);
    p.q_b_n = yaw(t <= 2 ? 90 * t : 10);
    poses.push_back(p);
  }
  const Eigen::Vector3d B_n(3, 20, -40), bias(10, -20, 30);
  auto measure = [&](double t, const Eigen::Quaterniond& q) {
    return mfm::io::Vec3Sample{t, q.toRotationMatrix().transpose() * B_n + bias};
  };
  std::vector<mfm::io::Vec3Sample> mag{measure(-0.5, yaw(0)),  measure(0.5, yaw(45)), measure(1.25, yaw(112.5)),
                                       measure(3.0, yaw(0)),   measure(4.0, yaw(10)), measure(4.5, yaw(0)),
                                       measure(0.0, yaw(0))};
  const auto fs = mfm::map::field_samples_from_poses(poses, mag, bias, 1.5);
  EXPECT_EQ(fs.skipped_outside_span, 2u);  // t = -0.5, 4.5
  EXPECT_EQ(fs.skipped_in_gap, 1u);        // t = 3 (2 s between poses)
  EXPECT_EQ(fs.skipped(), 3u);
  ASSERT_EQ(fs.samples.size(), 4u);
  const double t_expect[] = {0.5, 1.25, 4.0, 0.0};  // input order kept (the stream need not be sorted)
  for (std::size_t i = 0; i < fs.samples.size(); ++i) {
    const double t = t_expect[i];
    EXPECT_EQ(fs.samples[i].t_s, t);
    EXPECT_NEAR((fs.samples[i].p_xy_m - Eigen::Vector2d(t, 2 * t)).norm(), 0, 1e-12) << t;
    expect_near(fs.samples[i].B_n_uT, B_n, 1e-9, "t " + std::to_string(t));
  }
  // A wrong bias shows up rotated into n.
  const auto off = mfm::map::field_samples_from_poses(poses, {measure(0.5, yaw(45))}, bias + Eigen::Vector3d(1, 0, 0), 1.5);
  expect_near(off.samples[0].B_n_uT, B_n - yaw(45).toRotationMatrix() * Eigen::Vector3d(1, 0, 0), 1e-9);
  // The gap is allowed with a larger limit.
  EXPECT_EQ(mfm::map::field_samples_from_poses(poses, mag, bias, 2.5).skipped_in_gap, 0u);

  // Bad input.
  EXPECT_THROW(mfm::map::field_samples_from_poses({poses[0]}, mag, bias, 1.5), std::invalid_argument);
  EXPECT_THROW(mfm::map::field_samples_from_poses(poses, mag, bias, 0), std::invalid_argument);
  EXPECT_THROW(mfm::map::field_samples_from_poses(poses, mag, Eigen::Vector3d(0, NAN, 0), 1), std::invalid_argument);
  auto bad = poses;
  bad[2].t_s = 1.0;  // repeated time
  EXPECT_THROW(mfm::map::field_samples_from_poses(bad, mag, bias, 1.5), std::invalid_argument);
  bad = poses;
  bad[1].p_n_m.x() = NAN;
  EXPECT_THROW(mfm::map::field_samples_from_poses(bad, mag, bias, 1.5), std::invalid_argument);
  auto bad_mag = mag;
  bad_mag[1].v.y() = INFINITY;
  EXPECT_THROW(mfm::map::field_samples_from_poses(poses, bad_mag, bias, 1.5), std::invalid_argument);
}

}  // namespace
