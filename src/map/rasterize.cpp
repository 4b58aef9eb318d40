#include "mfm/map/rasterize.hpp"

#include <cmath>
#include <cstdint>
#include <limits>
#include <stdexcept>
#include <string>

#include "mfm/map/survey_poses.hpp"

namespace mfm::map {

io::FieldSamples field_samples_from_poses(const std::vector<io::PoseSample>& poses,
                                          const std::vector<io::Vec3Sample>& mag_b_uT,
                                          const Eigen::Vector3d& bias_b_uT, double max_pose_gap_s,
                                          std::vector<Eigen::Matrix3d>* C_b_n) {
  if (!bias_b_uT.allFinite()) throw std::invalid_argument("field samples: the magnetometer bias is not finite");
  const PoseInterpolator track(poses, max_pose_gap_s);
  io::FieldSamples out;
  out.samples.reserve(mag_b_uT.size());
  if (C_b_n) C_b_n->clear();
  for (std::size_t i = 0; i < mag_b_uT.size(); ++i) {
    const io::Vec3Sample& m = mag_b_uT[i];
    if (!std::isfinite(m.t_s) || !m.v.allFinite())
      throw std::invalid_argument("field samples: magnetometer sample " + std::to_string(i) + " is not finite");
    Eigen::Vector3d p;
    Eigen::Quaterniond q;
    switch (track.at(m.t_s, &p, &q)) {
      case PoseInterpolator::Status::kOutsideSpan:
        ++out.skipped_outside_span;
        continue;
      case PoseInterpolator::Status::kInGap:
        ++out.skipped_in_gap;
        continue;
      case PoseInterpolator::Status::kOk:
        break;
    }
    io::FieldSample s;
    s.t_s = m.t_s;
    s.p_xy_m = p.head<2>();
    const Eigen::Matrix3d C = q.toRotationMatrix();
    s.B_n_uT = C * (m.v - bias_b_uT);  // Eq. 5
    out.samples.push_back(s);
    if (C_b_n) C_b_n->push_back(C);
  }
  return out;
}

namespace {

// Lattice index along one axis: the nearest lattice centre, ties to the upper one.
long long lattice_index(double x, double anchor, double cell) {
  const double u = std::floor((x - anchor) / cell + 0.5);
  if (!(std::abs(u) < 1e12)) throw std::invalid_argument("rasterize: a sample is too far from the grid anchor");
  return static_cast<long long>(u);
}

}  // namespace

MagneticMap rasterize(const std::vector<io::FieldSample>& samples, const RasterOptions& opt, RasterStats* stats) {
  if (!(opt.cell_m > 0) || !std::isfinite(opt.cell_m))
    throw std::invalid_argument("rasterize: cell size must be positive and finite");
  if (!(opt.interpolation_radius_m >= 0) || !std::isfinite(opt.interpolation_radius_m))
    throw std::invalid_argument("rasterize: interpolation radius must be >= 0 and finite");
  if (!opt.grid_anchor_m.allFinite()) throw std::invalid_argument("rasterize: grid anchor is not finite");
  if (samples.empty()) throw std::invalid_argument("rasterize: no field samples");

  // Lattice cell of every sample and the bounding rectangle of cells.
  std::vector<long long> kx(samples.size()), ky(samples.size());
  long long x_lo = std::numeric_limits<long long>::max(), x_hi = std::numeric_limits<long long>::min();
  long long y_lo = x_lo, y_hi = x_hi;
  for (std::size_t i = 0; i < samples.size(); ++i) {
    const io::FieldSample& s = samples[i];
    if (!std::isfinite(s.t_s) || !s.p_xy_m.allFinite() || !s.B_n_uT.allFinite())
      throw std::invalid_argument("rasterize: field sample " + std::to_string(i) + " is not finite");
    kx[i] = lattice_index(s.p_xy_m.x(), opt.grid_anchor_m.x(), opt.cell_m);
    ky[i] = lattice_index(s.p_xy_m.y(), opt.grid_anchor_m.y(), opt.cell_m);
    x_lo = std::min(x_lo, kx[i]);
    x_hi = std::max(x_hi, kx[i]);
    y_lo = std::min(y_lo, ky[i]);
    y_hi = std::max(y_hi, ky[i]);
  }
  const long long nx = x_hi - x_lo + 1, ny = y_hi - y_lo + 1;
  if (nx > kMaxRasterCells || ny > kMaxRasterCells || nx * ny > kMaxRasterCells)
    throw std::invalid_argument("rasterize: the samples span " + std::to_string(nx) + " x " + std::to_string(ny) +
                                " cells, more than " + std::to_string(kMaxRasterCells));

  GridGeometry<double> g;
  g.cell_m = opt.cell_m;
  g.x0_m = opt.grid_anchor_m.x() + opt.cell_m * static_cast<double>(x_lo);
  g.y0_m = opt.grid_anchor_m.y() + opt.cell_m * static_cast<double>(y_lo);
  g.nx = static_cast<int>(nx);
  g.ny = static_cast<int>(ny);

  // Per cell: count, mean (first pass), sum of squared deviations from the mean (second pass).
  const std::size_t n_cells = static_cast<std::size_t>(nx * ny);
  std::vector<std::size_t> cell(samples.size());
  std::vector<int> count(n_cells, 0);
  std::vector<Eigen::Vector3d> sum(n_cells, Eigen::Vector3d::Zero());
  for (std::size_t i = 0; i < samples.size(); ++i) {
    cell[i] = static_cast<std::size_t>((ky[i] - y_lo) * nx + (kx[i] - x_lo));
    ++count[cell[i]];
    sum[cell[i]] += samples[i].B_n_uT;
  }
  std::vector<Eigen::Vector3d> mean(n_cells, Eigen::Vector3d::Zero());
  for (std::size_t c = 0; c < n_cells; ++c)
    if (count[c] > 0) mean[c] = sum[c] / static_cast<double>(count[c]);
  std::vector<double> sq(n_cells, 0.0);
  for (std::size_t i = 0; i < samples.size(); ++i) sq[cell[i]] += (samples[i].B_n_uT - mean[cell[i]]).squaredNorm();

  MagneticMap map(g);
  RasterStats st;
  st.total_cells = g.cell_count();
  for (int iy = 0; iy < g.ny; ++iy)
    for (int ix = 0; ix < g.nx; ++ix) {
      const auto c = static_cast<std::size_t>(g.linear_index(ix, iy));
      if (count[c] == 0) continue;
      map.set_cell(ix, iy, mean[c], count[c], std::sqrt(sq[c] / static_cast<double>(count[c])));
      ++st.measured_cells;
    }
  map.meta.floor = opt.floor;
  map.meta.creation.interpolation_radius_m = 0;
  if (opt.interpolation_radius_m > 0) st.interpolated_cells = interpolate_empty_cells(map, opt.interpolation_radius_m);
  if (stats) *stats = st;
  return map;
}

int interpolate_empty_cells(MagneticMap& map, double radius_m) {
  if (!(radius_m >= 0) || !std::isfinite(radius_m))
    throw std::invalid_argument("interpolate_empty_cells: radius must be >= 0 and finite");
  map.meta.creation.interpolation_radius_m = radius_m;
  const GridGeometry<double>& g = map.geometry();
  if (radius_m == 0 || g.cell_count() == 0) return 0;

  // Snapshot of the measured cells: only they feed the interpolation.
  std::vector<std::uint8_t> measured(static_cast<std::size_t>(g.cell_count()), 0);
  std::vector<Eigen::Vector3d> field(static_cast<std::size_t>(g.cell_count()), Eigen::Vector3d::Zero());
  for (int iy = 0; iy < g.ny; ++iy)
    for (int ix = 0; ix < g.nx; ++ix)
      if (map.valid(ix, iy)) {
        const auto c = static_cast<std::size_t>(g.linear_index(ix, iy));
        measured[c] = 1;
        field[c] = map.field_n_uT(ix, iy);
      }

  // The 4 lines through a cell (one direction of each opposite pair; the other is its negative).
  struct Line {
    int dx, dy;
  };
  constexpr Line kLines[4] = {{1, 0}, {0, 1}, {1, 1}, {1, -1}};  // E-W, N-S, NE-SW, NW-SE
  const double tol = 1e-9 * g.cell_m;                             // "equal to the radius" within rounding

  // Nearest measured cell from (ix, iy) along (dx, dy) within the radius: its distance and field.
  auto search = [&](int ix, int iy, int dx, int dy, double* d, Eigen::Vector3d* M) {
    const double step = g.cell_m * std::sqrt(static_cast<double>(dx * dx + dy * dy));
    for (int k = 1;; ++k) {
      const double dist = static_cast<double>(k) * step;
      if (dist > radius_m + tol) return false;
      const int jx = ix + k * dx, jy = iy + k * dy;
      if (!g.contains_cell(jx, jy)) return false;
      const auto c = static_cast<std::size_t>(g.linear_index(jx, jy));
      if (measured[c]) {
        *d = dist;
        *M = field[c];
        return true;
      }
    }
  };

  int filled = 0;
  for (int iy = 0; iy < g.ny; ++iy)
    for (int ix = 0; ix < g.nx; ++ix) {
      if (measured[static_cast<std::size_t>(g.linear_index(ix, iy))]) continue;
      Eigen::Vector3d acc = Eigen::Vector3d::Zero();
      int pairs = 0;
      for (const Line& l : kLines) {
        double d_i = 0, d_j = 0;
        Eigen::Vector3d M_i, M_j;
        if (!search(ix, iy, l.dx, l.dy, &d_i, &M_i) || !search(ix, iy, -l.dx, -l.dy, &d_j, &M_j)) continue;
        acc += (d_i * M_j + d_j * M_i) / (d_i + d_j);  // Eq. 6
        ++pairs;
      }
      if (pairs == 0) continue;
      map.set_cell(ix, iy, acc / static_cast<double>(pairs), 0);
      ++filled;
    }
  return filled;
}

}  // namespace mfm::map
