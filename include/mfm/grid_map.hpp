#pragma once
/// @file grid_map.hpp
/// The magnetic grid map of one floor as the per-sample path sees it: a regular grid of cells in
/// the local ENU navigation frame, each holding the 3-D field vector in n (Eq. 7), with bilinear
/// interpolation between cell centres (Eq. 20) and its analytic gradient (Eqs. 27-28).
///
/// Frames and axes: x is east, y is north (local ENU, metres). The paper writes positions as
/// (n, e) = (north, east); this code writes (x, y) = (e, n) everywhere, so the paper's d/de is our
/// d/dx and its d/dn our d/dy. Field vectors are (east, north, up) in uT.
///
/// Core header: Eigen and the standard library only, no allocation, exceptions, I/O or threads.
/// The view does not own its storage (the library's mfm::map::MagneticMap does).

#include <cstdint>
#include <limits>

#include <cmath>

#include "mfm/types.hpp"

namespace mfm {

/// Geometry of a regular grid in the ENU plane. Cell (ix, iy), 0 <= ix < nx, 0 <= iy < ny, is the
/// square of side `cell_m` centred at (x0_m + ix * cell_m, y0_m + iy * cell_m); storage of per-cell
/// data is row-major, linear index iy * nx + ix (rows run west to east, row 0 is the southernmost).
template <class Scalar_>
struct GridGeometry {
  using Scalar = Scalar_;
  using Vec2 = mfm::Vec2<Scalar>;

  Scalar x0_m = Scalar(0);    ///< east coordinate of the centre of cell (0, 0) [m]
  Scalar y0_m = Scalar(0);    ///< north coordinate of the centre of cell (0, 0) [m]
  Scalar cell_m = Scalar(1);  ///< side of a (square) cell [m], > 0
  int nx = 0;                 ///< number of cells along x (east)
  int ny = 0;                 ///< number of cells along y (north)

  /// True if the grid has at least one cell and a positive, finite cell size (and a finite origin).
  bool is_well_formed() const {
    using std::isfinite;
    return nx > 0 && ny > 0 && cell_m > Scalar(0) && isfinite(cell_m) && isfinite(x0_m) && isfinite(y0_m);
  }
  /// True if `o` is the same grid: the same cells at the same places.
  bool same_grid(const GridGeometry& o) const {
    return nx == o.nx && ny == o.ny && x0_m == o.x0_m && y0_m == o.y0_m && cell_m == o.cell_m;
  }
  /// Number of cells, nx * ny.
  int cell_count() const { return nx * ny; }
  /// True if (ix, iy) is a cell of the grid.
  bool contains_cell(int ix, int iy) const { return ix >= 0 && ix < nx && iy >= 0 && iy < ny; }
  /// Linear (row-major) storage index of cell (ix, iy). Precondition: contains_cell(ix, iy).
  int linear_index(int ix, int iy) const { return iy * nx + ix; }
  /// Centre of cell (ix, iy) [m, x east, y north].
  Vec2 cell_centre_m(int ix, int iy) const {
    return Vec2(x0_m + Scalar(ix) * cell_m, y0_m + Scalar(iy) * cell_m);
  }
  /// Centre of the cell of linear index `i`.
  Vec2 cell_centre_m(int i) const { return cell_centre_m(i % nx, i / nx); }

  /// The cell whose square contains p (half-open: a point on a shared edge belongs to the cell to
  /// its east / north). Returns false, leaving the outputs untouched, if p is outside every cell
  /// (or not finite).
  bool cell_of(const Vec2& p_xy_m, int* ix, int* iy) const {
    using std::floor;
    const Scalar u = (p_xy_m.x() - x0_m) / cell_m + Scalar(0.5);
    const Scalar v = (p_xy_m.y() - y0_m) / cell_m + Scalar(0.5);
    // Compared as Scalars first so that nothing far away (or NaN) is ever converted to int.
    if (!(u >= Scalar(0) && u < Scalar(nx) && v >= Scalar(0) && v < Scalar(ny))) return false;
    const int cx = static_cast<int>(floor(u));
    const int cy = static_cast<int>(floor(v));
    if (!contains_cell(cx, cy)) return false;  // u just below nx can round up to it
    *ix = cx;
    *iy = cy;
    return true;
  }
  /// True if p lies in the footprint of the grid (the union of its cells' squares).
  bool contains(const Vec2& p_xy_m) const {
    int ix = 0, iy = 0;
    return cell_of(p_xy_m, &ix, &iy);
  }

  /// The same geometry in another scalar type.
  template <class Other>
  GridGeometry<Other> cast() const {
    GridGeometry<Other> g;
    g.x0_m = static_cast<Other>(x0_m);
    g.y0_m = static_cast<Other>(y0_m);
    g.cell_m = static_cast<Other>(cell_m);
    g.nx = nx;
    g.ny = ny;
    return g;
  }
};

using GridGeometryd = GridGeometry<double>;
using GridGeometryf = GridGeometry<float>;

/// Result of a map lookup.
enum class MapLookupStatus {
  Ok,          ///< value (and gradient, if asked for) written
  OutsideMap,  ///< the point is outside the hull of the cell centres, not finite, or the grid is
               ///< smaller than 2 x 2 cells (its hull has no interior)
  InvalidCell  ///< the interpolation needs a cell that holds no field value
};

namespace detail {

/// Rounding tolerance of a grid coordinate, in ulps of the operands (see grid_coordinate()).
inline constexpr int kGridCoordinateToleranceUlps = 8;

/// The tolerance, in cells, within which a coordinate x [m] on an axis with origin x0 [m] counts as
/// on a cell centre line: kGridCoordinateToleranceUlps ulps of the operands of (x - x0) / cell.
/// The one definition for grid_coordinate() and the matcher's cell-aligned scoring.
template <class Scalar>
Scalar grid_coordinate_tolerance(Scalar x_m, Scalar x0_m, Scalar cell_m) {
  using std::abs;
  return Scalar(kGridCoordinateToleranceUlps) * std::numeric_limits<Scalar>::epsilon() *
         (Scalar(1) + (abs(x_m) + abs(x0_m)) / cell_m);
}

/// Splits a coordinate x [m] along one grid axis (cell centres at x0 + i * cell, i = 0..n-1, n >= 2)
/// into the index i0 of the interpolation interval [i0, i0 + 1] and the fraction f in [0, 1] within it.
/// A coordinate within rounding of a cell centre is snapped onto it, so that a lookup at a centre
/// computed as x0 + i * cell returns that cell's value exactly and the hull's edges stay inside.
/// The interval is [floor(u), floor(u) + 1] (u = (x - x0) / cell): a point on an interior centre
/// line belongs to the interval on its upper (east / north) side, except on the last centre line,
/// which belongs to the last interval (f = 1). Returns false for points outside [0, n - 1], NaN or Inf.
template <class Scalar>
bool grid_coordinate(Scalar x_m, Scalar x0_m, Scalar cell_m, int n, int* i0, Scalar* f) {
  using std::abs;
  using std::floor;
  using std::isfinite;
  const Scalar u = (x_m - x0_m) / cell_m;
  if (!isfinite(u)) return false;
  const Scalar last = Scalar(n - 1);
  const Scalar tol = grid_coordinate_tolerance(x_m, x0_m, cell_m);
  if (!(u >= -tol && u <= last + tol)) return false;
  const Scalar nearest = floor(u + Scalar(0.5));
  Scalar w = abs(u - nearest) <= tol ? nearest : u;
  if (w < Scalar(0)) w = Scalar(0);
  if (w > last) w = last;
  int i = static_cast<int>(floor(w));
  if (i > n - 2) i = n - 2;
  *i0 = i;
  *f = w - Scalar(i);
  return true;
}

}  // namespace detail

/// Corner planes: which cells can be the lower-left corner of a bilinear interpolation, as bits,
/// for the matcher's prefilter (MagMatcher, search()). Plane p = hx + 2 hy (0: the cell alone;
/// 1: it and its east neighbour; 2: it and its north neighbour; 3: all four) has one bit per cell,
/// set where a cell of that set is invalid or outside the grid. Row iy of plane p is
/// grid_corner_words_per_row(nx) 64-bit words at words[(p ny + iy) words_per_row], cell ix at bit
/// ix % 64 of word ix / 64; bits past the last cell of a row are set (outside). The storage is
/// the map owner's (grid_corner_bits_size() words): filled once by grid_corner_bits_fill() and
/// kept in step by grid_corner_bits_update() when a cell changes.
inline int grid_corner_words_per_row(int nx) { return nx / 64 + 1; }
inline std::size_t grid_corner_bits_size(int nx, int ny) {
  return nx > 0 && ny > 0 ? std::size_t(4) * std::size_t(ny) * std::size_t(grid_corner_words_per_row(nx)) : 0;
}

namespace detail {
inline void grid_corner_bits_set(int nx, int ny, const std::uint8_t* valid, std::uint64_t* words, int ix, int iy) {
  const int wpr = grid_corner_words_per_row(nx);
  const auto ok = [&](int x, int y) { return x < nx && y < ny && valid[static_cast<std::size_t>(y) * nx + x] != 0; };
  const bool c = ok(ix, iy), e = ok(ix + 1, iy), n = ok(ix, iy + 1), ne = ok(ix + 1, iy + 1);
  const bool bad[4] = {!c, !(c && e), !(c && n), !(c && e && n && ne)};
  const std::uint64_t bit = std::uint64_t(1) << (ix % 64);
  for (int p = 0; p < 4; ++p) {
    std::uint64_t& w = words[(static_cast<std::size_t>(p) * ny + iy) * wpr + ix / 64];
    w = bad[p] ? (w | bit) : (w & ~bit);
  }
}
}  // namespace detail

/// Fills the corner planes of an nx x ny grid from its validity bytes (nx * ny, row-major).
inline void grid_corner_bits_fill(int nx, int ny, const std::uint8_t* valid, std::uint64_t* words) {
  const std::size_t size = grid_corner_bits_size(nx, ny);
  for (std::size_t i = 0; i < size; ++i) words[i] = ~std::uint64_t(0);  // outside, and the padding
  for (int iy = 0; iy < ny; ++iy)
    for (int ix = 0; ix < nx; ++ix) detail::grid_corner_bits_set(nx, ny, valid, words, ix, iy);
}

/// Updates the corner planes after the validity of cell (ix, iy) changed (it is the corner of the
/// sets of itself and its west, south and south-west neighbours).
inline void grid_corner_bits_update(int nx, int ny, const std::uint8_t* valid, std::uint64_t* words, int ix, int iy) {
  for (int y = iy - 1; y <= iy; ++y)
    for (int x = ix - 1; x <= ix; ++x)
      if (x >= 0 && y >= 0 && x < nx && y < ny) detail::grid_corner_bits_set(nx, ny, valid, words, x, y);
}

/// Non-owning view over the cell storage of a grid map.
///
/// Storage: `field_n_uT` holds nx * ny * 3 Scalars, the field of each cell (east, north, up) [uT]
/// in the navigation frame, cells row-major (index iy * nx + ix); `valid` holds nx * ny bytes,
/// nonzero where the cell holds a field value. The field of an invalid cell is never read, so it
/// may hold anything (NaN included). The storage must outlive the view.
template <class Scalar_>
class GridMapView {
 public:
  using Scalar = Scalar_;
  using Vec2 = mfm::Vec2<Scalar>;
  using Vec3 = mfm::Vec3<Scalar>;
  /// Gradient of the field [uT/m]: column 0 is d/dx (east), column 1 d/dy (north).
  using Mat32 = Eigen::Matrix<Scalar, 3, 2>;

  /// An empty view: every lookup is OutsideMap.
  GridMapView() = default;
  /// `corner_bits` (optional): the grid's corner planes (grid_corner_bits_fill()), in step with
  /// `valid`; with them the matcher's prefilter tests a row of candidates a word at a time.
  GridMapView(const GridGeometry<Scalar>& geometry, const Scalar* field_n_uT, const std::uint8_t* valid,
              const std::uint64_t* corner_bits = nullptr)
      : geometry_(geometry), field_n_uT_(field_n_uT), valid_(valid), corner_bits_(corner_bits) {}

  const GridGeometry<Scalar>& geometry() const { return geometry_; }

  /// True if cell (ix, iy) exists and holds a field value.
  bool cell_valid(int ix, int iy) const {
    return valid_ != nullptr && geometry_.contains_cell(ix, iy) && valid_[geometry_.linear_index(ix, iy)] != 0;
  }
  /// The validity bytes (nx * ny, row-major, nonzero where a cell holds a value), or nullptr.
  const std::uint8_t* valid_data() const { return valid_; }
  /// The cell fields (nx * ny * 3, row-major, east north up) [uT], or nullptr.
  const Scalar* field_data() const { return field_n_uT_; }
  /// The corner planes (grid_corner_bits_fill()), or nullptr.
  const std::uint64_t* corner_bits() const { return corner_bits_; }
  /// Stored field of cell (ix, iy) (east, north, up) [uT]. Precondition: cell_valid(ix, iy).
  Vec3 cell_field_n_uT(int ix, int iy) const {
    return Eigen::Map<const Vec3>(field_n_uT_ + kFieldComponents * geometry_.linear_index(ix, iy));
  }

  /// Field at p [m, x east, y north] by bilinear interpolation between the four surrounding cell
  /// centres (Eq. 20), and optionally its gradient dB_dxy [uT/m] (Eqs. 27-28).
  ///
  /// Inside an interpolation interval the gradient is exactly the derivative of the bilinear
  /// interpolant. On a cell-centre line, where the interpolant has a kink, it is the one-sided
  /// derivative from the interval on the east (for d/dx) / north (for d/dy) side; on the hull's
  /// east and north edges, the derivative from the west / south side (see grid_coordinate()).
  ///
  /// A cell is touched if its interpolation weight is nonzero, or, when the gradient is asked for,
  /// if the gradient formula reads it. So a lookup exactly at a valid cell's centre returns that
  /// cell's value even if its neighbours are invalid, but its gradient needs the neighbours to its
  /// east and north (west / south on the hull's edges).
  ///
  /// Returns OutsideMap for a point outside the hull of the cell centres, InvalidCell if a
  /// touched cell is invalid; in both cases the outputs are left untouched. B_n_uT must not be
  /// null; dB_dxy is filled only when it is not null.
  MapLookupStatus lookup(const Vec2& p_xy_m, Vec3* B_n_uT, Mat32* dB_dxy = nullptr) const {
    const GridGeometry<Scalar>& g = geometry_;
    if (field_n_uT_ == nullptr || valid_ == nullptr || g.nx < 2 || g.ny < 2 || !(g.cell_m > Scalar(0)))
      return MapLookupStatus::OutsideMap;
    int ix0 = 0, iy0 = 0;
    Scalar fx = Scalar(0), fy = Scalar(0);
    if (!detail::grid_coordinate(p_xy_m.x(), g.x0_m, g.cell_m, g.nx, &ix0, &fx) ||
        !detail::grid_coordinate(p_xy_m.y(), g.y0_m, g.cell_m, g.ny, &iy0, &fy))
      return MapLookupStatus::OutsideMap;

    // Corners of the interval, indexed [cx][cy] with cx, cy in {kLo, kHi}: corner (ix0 + cx, iy0 + cy).
    // The paper's r00, r01, r10, r11 (indices (n, e)) are our [kLo][kLo], [kHi][kLo], [kLo][kHi], [kHi][kHi].
    // Eq. 20's weights: beta = wx[kLo] wy[kLo], alpha = wx[kHi] wy[kLo], chi = wx[kLo] wy[kHi],
    // gamma = wx[kHi] wy[kHi] (the printed chi's numerator (e1 - e0) is a typo for (e1 - e)).
    const Scalar wx[kCorners] = {Scalar(1) - fx, fx};
    const Scalar wy[kCorners] = {Scalar(1) - fy, fy};
    const bool want_gradient = dB_dxy != nullptr;
    // Value-initialised: GCC 12 at -O3 cannot see that every corner read was written (-Wmaybe-uninitialized).
    Vec3 corner[kCorners][kCorners] = {{Vec3::Zero(), Vec3::Zero()}, {Vec3::Zero(), Vec3::Zero()}};
    for (int cx = kLo; cx <= kHi; ++cx) {
      for (int cy = kLo; cy <= kHi; ++cy) {
        const bool in_value = wx[cx] != Scalar(0) && wy[cy] != Scalar(0);
        // d/dx reads both columns of every row with nonzero weight; d/dy both rows of every such column.
        const bool in_gradient = want_gradient && (wx[cx] != Scalar(0) || wy[cy] != Scalar(0));
        if (!in_value && !in_gradient) continue;
        if (!cell_valid(ix0 + cx, iy0 + cy)) return MapLookupStatus::InvalidCell;
        corner[cx][cy] = cell_field_n_uT(ix0 + cx, iy0 + cy);
      }
    }

    // Eq. 20. Corners of zero weight are skipped rather than multiplied by zero (they may be NaN).
    Vec3 B = Vec3::Zero();
    for (int cx = kLo; cx <= kHi; ++cx)
      for (int cy = kLo; cy <= kHi; ++cy)
        if (wx[cx] != Scalar(0) && wy[cy] != Scalar(0)) B += (wx[cx] * wy[cy]) * corner[cx][cy];

    if (want_gradient) {
      Mat32 J = Mat32::Zero();
      const Scalar inv_cell = Scalar(1) / g.cell_m;
      for (int c = kLo; c <= kHi; ++c) {
        // Eq. 28 (the paper's d/de): rows weighted by wy, difference across the columns.
        if (wy[c] != Scalar(0)) J.col(kDx) += (wy[c] * inv_cell) * (corner[kHi][c] - corner[kLo][c]);
        // Eq. 27 (the paper's d/dn): columns weighted by wx, difference across the rows.
        if (wx[c] != Scalar(0)) J.col(kDy) += (wx[c] * inv_cell) * (corner[c][kHi] - corner[c][kLo]);
      }
      *dB_dxy = J;
    }
    *B_n_uT = B;
    return MapLookupStatus::Ok;
  }

  /// Field components stored per cell (east, north, up).
  static constexpr int kFieldComponents = 3;

 private:
  static constexpr int kLo = 0, kHi = 1, kCorners = 2;  // corner offsets along an axis
  static constexpr int kDx = 0, kDy = 1;                // gradient columns

  GridGeometry<Scalar> geometry_{};
  const Scalar* field_n_uT_ = nullptr;
  const std::uint8_t* valid_ = nullptr;
  const std::uint64_t* corner_bits_ = nullptr;
};

using GridMapViewd = GridMapView<double>;
using GridMapViewf = GridMapView<float>;

}  // namespace mfm
