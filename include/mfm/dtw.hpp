#pragma once
/// @file dtw.hpp
/// Dynamic time warping between two sequences of 3-D vectors: the similarity of the observed and
/// the reference magnetic profiles of the matching (Section V-B, the DTW step after Eq. 21).
///
/// Definitions (a = a_1..a_na, b = b_1..b_nb):
///   - local cost c(i, j) = |a_i - b_j|^2 (squared Euclidean distance, [unit^2]);
///   - a warping path runs from (1, 1) to (na, nb) by steps (1, 0), (0, 1) or (1, 1);
///   - Sakoe-Chiba band: only cells with |i - j| <= w are allowed, w = max(band, |na - nb|), so
///     that the end cell (na, nb) is always reachable;
///   - accumulated cost D(i, j) = c(i, j) + min(D(i-1, j), D(i, j-1), D(i-1, j-1)), D(0, 0) = 0;
///   - the result is D(na, nb) divided by the number of cells of the optimal path (its length L,
///     max(na, nb) <= L <= na + nb - 1). Among predecessors of equal cost the one with the shorter
///     path wins, so the result is exactly symmetric in (a, b).
///   The path minimises the total cost (the usual DTW); the normalisation is applied afterwards and
///   only makes scores of different path lengths comparable.
///
/// Early abandon: with a threshold `abandon_above` on the normalised cost, the computation stops
/// (result +inf, `abandoned` set) as soon as every allowed cell of a row exceeds
/// abandon_above * (na + nb - 1). Every path crosses every row and D only grows along a path, so
/// an abandoned pair's normalised cost is provably above the threshold; a pair that is not
/// abandoned gets bit-for-bit the result of the full computation.
///
/// Core header: fixed-size storage in a caller-provided workspace, no allocation, exceptions, I/O
/// or threads.

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <utility>

#include "mfm/types.hpp"

namespace mfm {

/// Scratch rows of the DTW recursion for sequences of up to Capacity samples. One per thread;
/// its contents between calls are meaningless.
template <class Scalar, int Capacity>
struct DtwWorkspace {
  static_assert(Capacity > 0, "DtwWorkspace needs a positive capacity");
  static constexpr int kCapacity = Capacity;
  /// Index 0 of a row is the virtual column j = 0; hence Capacity + 1 entries.
  static constexpr int kRowSize = Capacity + 1;
  std::array<Scalar, kRowSize> cost_prev{};  ///< D(i-1, .)
  std::array<Scalar, kRowSize> cost_curr{};  ///< D(i, .)
  std::array<int, kRowSize> len_prev{};      ///< path length of D(i-1, .)
  std::array<int, kRowSize> len_curr{};      ///< path length of D(i, .)
};

/// Result of dtw().
template <class Scalar>
struct DtwResult {
  /// D(na, nb) / L [unit^2 per path cell]; +inf if no path exists (empty or too long input,
  /// non-finite values) or the computation was abandoned.
  Scalar cost = std::numeric_limits<Scalar>::infinity();
  /// D(na, nb), the accumulated cost of the optimal path (+inf as above).
  Scalar total_cost = std::numeric_limits<Scalar>::infinity();
  int path_length = 0;     ///< L, the number of cells of the optimal path (0 when cost is +inf)
  bool abandoned = false;  ///< stopped early by the abandon threshold
};

/// The band half-width dtw() actually uses: max(band, |na - nb|) (a negative band counts as 0).
inline int dtw_effective_band(int na, int nb, int band) {
  const int diff = na > nb ? na - nb : nb - na;
  return std::max(std::max(band, 0), diff);
}

namespace detail {

/// Accumulated-cost bound of the abandon test for a normalised threshold, with a few ulps of
/// margin so that rounding of the final division can never turn an abandoned pair into one at or
/// below the threshold; +inf when the threshold is +inf or NaN (never abandon).
template <class Scalar>
Scalar dtw_row_bound(Scalar abandon_above, int na, int nb) {
  constexpr Scalar kInf = std::numeric_limits<Scalar>::infinity();
  if (!(abandon_above < kInf)) return kInf;
  return abandon_above * Scalar(na + nb - 1) * (Scalar(1) + Scalar(8) * std::numeric_limits<Scalar>::epsilon());
}

/// The accumulated costs alone, row by row, until a row's minimum exceeds `row_bound`: true if
/// it does (dtw() abandons the pair). The costs are those of dtw_full() exactly (the value of the
/// best predecessor does not depend on the path-length tie-break), so it abandons exactly where
/// dtw_full() would; without the path lengths the row is one short chain of min and add.
template <class Scalar, int Capacity>
bool dtw_abandons(const Vec3<Scalar>* a, int na, const Vec3<Scalar>* b, int nb, int w, Scalar row_bound,
                  DtwWorkspace<Scalar, Capacity>& ws) {
  constexpr Scalar kInf = std::numeric_limits<Scalar>::infinity();
  Scalar* prev = ws.cost_prev.data();
  Scalar* curr = ws.cost_curr.data();
  prev[0] = Scalar(0);
  for (int j = 1; j <= nb; ++j) prev[j] = kInf;
  for (int i = 1; i <= na; ++i) {
    const int j_lo = std::max(1, i - w);
    const int j_hi = std::min(nb, i + w);
    curr[j_lo - 1] = kInf;
    if (j_hi + 1 <= nb) curr[j_hi + 1] = kInf;
    const Vec3<Scalar>& ai = a[i - 1];
    Scalar left = kInf, row_min = kInf;
    for (int j = j_lo; j <= j_hi; ++j) {
      const Scalar up = prev[j], diag = prev[j - 1];
      Scalar best = up < diag ? up : diag;
      best = left < best ? left : best;
      const Scalar d = (ai - b[j - 1]).squaredNorm() + best;
      left = d < kInf ? d : kInf;  // NaN stored as unreachable, as in dtw_full()
      curr[j] = left;
      row_min = left < row_min ? left : row_min;
    }
    if (row_min > row_bound) return true;
    std::swap(prev, curr);
  }
  return false;
}

/// dtw() in one pass: costs and path lengths together (the lengths' tie-break makes each cell a
/// longer chain of compares and selects).
template <class Scalar, int Capacity>
DtwResult<Scalar> dtw_full(const Vec3<Scalar>* a, int na, const Vec3<Scalar>* b, int nb, int band,
                           DtwWorkspace<Scalar, Capacity>& ws,
                           Scalar abandon_above = std::numeric_limits<Scalar>::infinity()) {
  using std::isfinite;
  constexpr Scalar kInf = std::numeric_limits<Scalar>::infinity();
  DtwResult<Scalar> result;
  if (na <= 0 || nb <= 0 || na > Capacity || nb > Capacity || a == nullptr || b == nullptr) return result;

  const int w = dtw_effective_band(na, nb, band);
  const bool may_abandon = abandon_above < kInf;  // false for +inf and NaN
  const Scalar row_bound = dtw_row_bound(abandon_above, na, nb);

  // The rows are swapped by pointer. A row is written only inside the band and at the cell on
  // each side of it, which is all that the next row reads (the band moves by at most one cell).
  Scalar* prev = ws.cost_prev.data();
  Scalar* curr = ws.cost_curr.data();
  int* lprev = ws.len_prev.data();
  int* lcurr = ws.len_curr.data();
  // Row 0: only the virtual start cell D(0, 0) = 0 is reachable.
  prev[0] = Scalar(0);
  lprev[0] = 0;
  for (int j = 1; j <= nb; ++j) {
    prev[j] = kInf;
    lprev[j] = 0;
  }

  for (int i = 1; i <= na; ++i) {
    const int j_lo = std::max(1, i - w);
    const int j_hi = std::min(nb, i + w);
    // Cells just outside the band are read by this row (left) and the next (up, diagonal).
    curr[j_lo - 1] = kInf;
    lcurr[j_lo - 1] = 0;
    if (j_hi + 1 <= nb) {
      curr[j_hi + 1] = kInf;
      lcurr[j_hi + 1] = 0;
    }
    const Vec3<Scalar>& ai = a[i - 1];
    Scalar row_min = kInf;
    for (int j = j_lo; j <= j_hi; ++j) {
      // Predecessors: diagonal, up (i-1, j), left (i, j-1); smallest cost, then shortest path.
      Scalar best = prev[j - 1];
      int best_len = lprev[j - 1];
      if (prev[j] < best || (prev[j] == best && lprev[j] < best_len)) {
        best = prev[j];
        best_len = lprev[j];
      }
      if (curr[j - 1] < best || (curr[j - 1] == best && lcurr[j - 1] < best_len)) {
        best = curr[j - 1];
        best_len = lcurr[j - 1];
      }
      const Scalar c = (ai - b[j - 1]).squaredNorm();
      const Scalar d = c + best;
      // NaN (from non-finite input) is stored as unreachable, so it can never win a comparison.
      curr[j] = d < kInf ? d : kInf;
      lcurr[j] = best_len + 1;
      if (curr[j] < row_min) row_min = curr[j];
    }
    if (may_abandon && row_min > row_bound) {
      result.abandoned = true;
      return result;
    }
    if (!(row_min < kInf)) return result;  // nothing reachable any more
    std::swap(prev, curr);
    std::swap(lprev, lcurr);
  }

  const Scalar total = prev[nb];
  if (!(total < kInf) || !isfinite(total)) return result;
  result.total_cost = total;
  result.path_length = lprev[nb];
  result.cost = total / Scalar(result.path_length);
  return result;
}

}  // namespace detail

/// DTW of a[0..na-1] against b[0..nb-1] (see the file comment). `band` is the Sakoe-Chiba
/// half-width in samples (widened to |na - nb|); `abandon_above` is the early-abandon threshold on
/// the normalised cost (+inf: never abandon). Returns cost +inf if na or nb is 0 or above Capacity.
/// Preconditions: a and b point to at least na and nb vectors (they may be null when the count is
/// 0); the values should be finite (a non-finite value gives +inf, never NaN).
///
/// With a finite threshold the costs are first run alone (detail::dtw_abandons(), about twice as
/// fast), and only a pair that survives them is run again with its path lengths
/// (detail::dtw_full()); most pairs of a search are abandoned. The result is dtw_full()'s, bit for
/// bit, either way.
template <class Scalar, int Capacity>
DtwResult<Scalar> dtw(const Vec3<Scalar>* a, int na, const Vec3<Scalar>* b, int nb, int band,
                      DtwWorkspace<Scalar, Capacity>& ws,
                      Scalar abandon_above = std::numeric_limits<Scalar>::infinity()) {
  if (na <= 0 || nb <= 0 || na > Capacity || nb > Capacity || a == nullptr || b == nullptr) return DtwResult<Scalar>();
  const Scalar row_bound = detail::dtw_row_bound(abandon_above, na, nb);
  if (row_bound < std::numeric_limits<Scalar>::infinity() &&
      detail::dtw_abandons(a, na, b, nb, dtw_effective_band(na, nb, band), row_bound, ws)) {
    DtwResult<Scalar> abandoned;
    abandoned.abandoned = true;
    return abandoned;
  }
  return detail::dtw_full(a, na, b, nb, band, ws, abandon_above);
}

}  // namespace mfm
