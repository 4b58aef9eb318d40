// Map comparison (Table I) on hand-made maps with known differences.
#include <gtest/gtest.h>

#include <cmath>
#include <stdexcept>
#include <vector>

#include "mfm/eval/map_diff.hpp"
#include "mfm/eval/stats.hpp"

namespace {

using mfm::map::MagneticMap;

mfm::GridGeometryd grid(double x0, double y0, double cell, int nx, int ny) {
  mfm::GridGeometryd g;
  g.x0_m = x0;
  g.y0_m = y0;
  g.cell_m = cell;
  g.nx = nx;
  g.ny = ny;
  return g;
}

/// A field that is bilinear in (x, y) (east, north, up) [uT]: reproduced exactly by Eq. 20.
Eigen::Vector3d bilinear_field(const Eigen::Vector2d& p) {
  return Eigen::Vector3d(5.0 + 0.8 * p.x() - 0.3 * p.y() + 0.05 * p.x() * p.y(),
                         22.0 - 0.4 * p.x() + 0.6 * p.y() - 0.02 * p.x() * p.y(),
                         -41.0 + 0.2 * p.x() + 0.1 * p.y() + 0.03 * p.x() * p.y());
}

const Eigen::Vector3d kOffset_n_uT(1.0, 2.0, 3.0);  // east, north, up

TEST(MapDiff, ConstantOffsetOnTheSameGrid) {
  const auto g = grid(-2.0, 1.0, 0.3, 6, 5);
  MagneticMap a = mfm::map::sample_map_from_field(g, bilinear_field);
  const MagneticMap b =
      mfm::map::sample_map_from_field(g, [](const Eigen::Vector2d& p) -> Eigen::Vector3d { return bilinear_field(p) + kOffset_n_uT; });
  a.clear_cell(0, 0);
  a.clear_cell(4, 3);
  const auto d = mfm::eval::compare_maps(a, b);
  EXPECT_EQ(d.reference_valid_cells, 28u);
  EXPECT_EQ(d.common_cells, 28u);
  ASSERT_EQ(d.d_east_uT.size(), 28u);
  ASSERT_EQ(d.p_xy_m.size(), 28u);
  EXPECT_EQ(d.p_xy_m.front(), g.cell_centre_m(1, 0));  // A's order, skipping its invalid cell
  EXPECT_NEAR(d.east.rms, 1.0, 1e-12);
  EXPECT_NEAR(d.north.rms, 2.0, 1e-12);
  EXPECT_NEAR(d.up.rms, 3.0, 1e-12);
  EXPECT_NEAR(d.north.mean, 2.0, 1e-12);  // B - A, not A - B
  EXPECT_NEAR(d.up.p95, 3.0, 1e-12);
  EXPECT_EQ(d.north.n, 28u);
  // Magnitude: |B_a + offset| - |B_a| per common cell.
  std::vector<double> expected_magnitude;
  for (int iy = 0; iy < g.ny; ++iy)
    for (int ix = 0; ix < g.nx; ++ix)
      if (a.valid(ix, iy)) {
        const Eigen::Vector3d Ba = bilinear_field(g.cell_centre_m(ix, iy));
        expected_magnitude.push_back((Ba + kOffset_n_uT).norm() - Ba.norm());
      }
  ASSERT_EQ(d.d_magnitude_uT.size(), expected_magnitude.size());
  for (std::size_t i = 0; i < expected_magnitude.size(); ++i)
    EXPECT_NEAR(d.d_magnitude_uT[i], expected_magnitude[i], 1e-12);
  const auto m = mfm::eval::error_stats(expected_magnitude);
  EXPECT_NEAR(d.magnitude.rms, m.rms, 1e-12);
  EXPECT_NEAR(d.magnitude.p68, m.p68, 1e-12);
  // The magnitude changes by about the offset projected on the field: (1, 2, 3) against a field
  // pointing mostly down, so it shrinks.
  EXPECT_LT(d.magnitude.mean, 0.0);
}

TEST(MapDiff, KnownPerCellDifferencesGiveTheirStatistics) {
  // A 5 x 2 grid; B's north component differs by +-1 .. +-10 uT cell by cell (as in ErrorStats'
  // hand-made case: RMS sqrt(38.5), p68 7.12, p95 9.55), the others agree.
  const auto g = grid(0, 0, 1.0, 5, 2);
  MagneticMap a(g), b(g);
  for (int i = 0; i < 10; ++i) {
    const int ix = i % 5, iy = i / 5;
    const double dn = (i + 1) % 2 ? (i + 1) : -(i + 1);
    a.set_cell(ix, iy, Eigen::Vector3d(0, 20, -40));
    b.set_cell(ix, iy, Eigen::Vector3d(0, 20 + dn, -40));
  }
  const auto d = mfm::eval::compare_maps(a, b);
  EXPECT_EQ(d.common_cells, 10u);
  EXPECT_NEAR(d.north.rms, std::sqrt(38.5), 1e-12);
  EXPECT_NEAR(d.north.p68, 7.12, 1e-12);
  EXPECT_NEAR(d.north.p95, 9.55, 1e-12);
  EXPECT_NEAR(d.north.max, 10.0, 1e-12);
  EXPECT_EQ(d.east.rms, 0.0);
  EXPECT_EQ(d.up.max, 0.0);
}

// Cells of B that hold survey samples and cells that Eq. 6 filled are scored apart.
TEST(MapDiff, MeasuredAndInterpolatedCellsOfBAreScoredApart) {
  const auto g = grid(0, 0, 1.0, 5, 2);
  MagneticMap a(g), b(g);
  for (int i = 0; i < 10; ++i) {
    const int ix = i % 5, iy = i / 5;
    a.set_cell(ix, iy, Eigen::Vector3d(0, 20, -40));
    const bool measured = ix < 2;  // 4 measured cells off by 1 uT north, 6 interpolated off by 3 uT
    b.set_cell(ix, iy, Eigen::Vector3d(0, 20 + (measured ? 1.0 : 3.0), -40), measured ? 5 : 0, measured ? 0.5 : 0.0);
  }
  const auto d = mfm::eval::compare_maps(a, b);
  ASSERT_EQ(d.b_measured.size(), 10u);
  EXPECT_EQ(d.measured.cells, 4u);
  EXPECT_EQ(d.interpolated.cells, 6u);
  EXPECT_NEAR(d.measured.north.rms, 1.0, 1e-12);
  EXPECT_NEAR(d.interpolated.north.rms, 3.0, 1e-12);
  EXPECT_NEAR(d.north.rms, std::sqrt((4 * 1.0 + 6 * 9.0) / 10), 1e-12);
  for (std::size_t i = 0; i < d.p_xy_m.size(); ++i) EXPECT_EQ(d.b_measured[i] != 0, d.p_xy_m[i].x() < 1.5);
  // A bare view has no sample counts: no split.
  const auto dv = mfm::eval::compare_maps(a.view(), b.view());
  EXPECT_TRUE(dv.b_measured.empty());
  EXPECT_EQ(dv.measured.cells + dv.interpolated.cells, 0u);
}

TEST(MapDiff, DifferentGridsCompareAtTheReferenceCellCentresInsideB) {
  // A: centres x 0..4, y 0..3 (1 m cells). B: finer and shifted, centres x 0.5..3.5, y -0.25..3.25,
  // so A's centres inside B's hull are x in {1, 2, 3}, y in {0, 1, 2, 3}: 12 cells. B's field is
  // bilinear + offset, which its bilinear lookup reproduces exactly between its own centres.
  const auto ga = grid(0, 0, 1.0, 5, 4);
  const auto gb = grid(0.5, -0.25, 0.25, 13, 15);
  const MagneticMap a = mfm::map::sample_map_from_field(ga, bilinear_field);
  const MagneticMap b =
      mfm::map::sample_map_from_field(gb, [](const Eigen::Vector2d& p) -> Eigen::Vector3d { return bilinear_field(p) + kOffset_n_uT; });
  const auto d = mfm::eval::compare_maps(a, b);
  EXPECT_EQ(d.reference_valid_cells, 20u);
  EXPECT_EQ(d.common_cells, 12u);
  for (const auto& p : d.p_xy_m) {
    EXPECT_GE(p.x(), 1.0);
    EXPECT_LE(p.x(), 3.0);
  }
  EXPECT_NEAR(d.east.rms, 1.0, 1e-12);
  EXPECT_NEAR(d.north.rms, 2.0, 1e-12);
  EXPECT_NEAR(d.up.rms, 3.0, 1e-12);
  EXPECT_NEAR(d.east.max, 1.0, 1e-12);
}

TEST(MapDiff, InvalidCellsOfBAreNotCommon) {
  // On the same grid B's lookup at A's centre reads only that cell, so an invalid cell of B removes
  // exactly one common cell.
  const auto g = grid(0, 0, 0.5, 4, 4);
  const MagneticMap a = mfm::map::sample_map_from_field(g, bilinear_field);
  MagneticMap b = a;
  b.clear_cell(2, 1);
  b.clear_cell(3, 3);
  const auto d = mfm::eval::compare_maps(a, b);
  EXPECT_EQ(d.reference_valid_cells, 16u);
  EXPECT_EQ(d.common_cells, 14u);
  EXPECT_EQ(d.north.rms, 0.0);
  EXPECT_EQ(d.magnitude.max, 0.0);
}

TEST(MapDiff, DisjointMapsHaveNoCommonCells) {
  const MagneticMap a = mfm::map::sample_map_from_field(grid(0, 0, 0.3, 5, 5), bilinear_field);
  const MagneticMap b = mfm::map::sample_map_from_field(grid(10, 0, 0.3, 5, 5), bilinear_field);
  const auto d = mfm::eval::compare_maps(a, b);
  EXPECT_EQ(d.reference_valid_cells, 25u);
  EXPECT_EQ(d.common_cells, 0u);
  EXPECT_TRUE(d.d_north_uT.empty());
  EXPECT_EQ(d.north.n, 0u);
  EXPECT_EQ(d.magnitude.rms, 0.0);
}

TEST(MapDiff, MapsOfDifferentFloorsOrFramesAreRefused) {
  const auto g = grid(0, 0, 0.3, 3, 3);
  MagneticMap a = mfm::map::sample_map_from_field(g, bilinear_field);
  MagneticMap b = a;
  b.meta.floor = 1;
  EXPECT_THROW(mfm::eval::compare_maps(a, b), std::invalid_argument);
  b.meta.floor = a.meta.floor;
  a.meta.origin = mfm::io::GeodeticOrigin{49.46, 11.11, 300};
  b.meta.origin = mfm::io::GeodeticOrigin{49.46, 11.12, 300};
  EXPECT_THROW(mfm::eval::compare_maps(a, b), std::invalid_argument);
  b.meta.origin = a.meta.origin;
  EXPECT_EQ(mfm::eval::compare_maps(a, b).common_cells, 9u);
  b.meta.origin.reset();  // one of them not geo-referenced: taken to be in the same frame
  EXPECT_EQ(mfm::eval::compare_maps(a, b).common_cells, 9u);
}

TEST(MapDiff, MapAgainstTheTrueFieldIsMapMinusTruth) {
  const auto g = grid(-1.0, -1.0, 0.3, 8, 6);
  MagneticMap built =
      mfm::map::sample_map_from_field(g, [](const Eigen::Vector2d& p) -> Eigen::Vector3d { return bilinear_field(p) + kOffset_n_uT; });
  built.clear_cell(3, 3);  // an unsurveyed cell
  built.meta.floor = 2;
  const auto d = mfm::eval::compare_map_to_field(built, bilinear_field);
  EXPECT_EQ(d.reference_valid_cells, 48u);  // the truth is known everywhere
  EXPECT_EQ(d.common_cells, 47u);           // the map where it has a value
  EXPECT_NEAR(d.east.mean, 1.0, 1e-12);
  EXPECT_NEAR(d.north.mean, 2.0, 1e-12);
  EXPECT_NEAR(d.up.mean, 3.0, 1e-12);
  EXPECT_NEAR(d.up.rms, 3.0, 1e-12);
}

}  // namespace
