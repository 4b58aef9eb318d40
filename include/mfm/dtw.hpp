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
#include <cstddef>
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

/// Storage of dtw_lanes(): per lane a pair of sequences (a, b) of one length n <= Capacity and
/// its band, interleaved (component c of a_j of lane l at a[(3 j + c) Lanes + l], j = 0..n-1, and
/// so b), and the lane-interleaved rows of costs and path lengths (held as Scalars, exact for
/// these small integers, so that every lane operation is on one register type). One per thread.
template <class Scalar, int Capacity, int Lanes>
struct DtwLanesWorkspace {
  static_assert(Capacity > 0, "DtwLanesWorkspace needs a positive capacity");
  static_assert(Lanes >= 1 && Lanes <= 32, "the lanes' answer is a 32-bit mask");
  static constexpr int kLanes = Lanes;
  std::array<Scalar, 3 * Capacity * Lanes> a{};
  std::array<Scalar, 3 * Capacity * Lanes> b{};
  std::array<int, Lanes> n{};     ///< length of both sequences of each lane (0: no pair)
  std::array<int, Lanes> band{};  ///< Sakoe-Chiba half-width of each lane (negative: 0)
  std::array<Scalar, (Capacity + 1) * Lanes> cost_prev{};
  std::array<Scalar, (Capacity + 1) * Lanes> cost_curr{};
  std::array<Scalar, (Capacity + 1) * Lanes> len_prev{};
  std::array<Scalar, (Capacity + 1) * Lanes> len_curr{};
  /// Lane `lane` compares a_seq[0..count-1] with b_seq[0..count-1] (count clamped to 0..Capacity).
  void set_lane(int lane, const Vec3<Scalar>* a_seq, const Vec3<Scalar>* b_seq, int count, int band_half_width) {
    count = std::min(std::max(count, 0), Capacity);
    n[static_cast<std::size_t>(lane)] = count;
    band[static_cast<std::size_t>(lane)] = band_half_width;
    for (int j = 0; j < count; ++j)
      for (int c = 0; c < 3; ++c) {
        const std::size_t at = static_cast<std::size_t>((3 * j + c) * Lanes + lane);
        a[at] = a_seq[j][c];
        b[at] = b_seq[j][c];
      }
  }
  /// Reads lane `lane`'s sequences back (n[lane] vectors each).
  void get_lane(int lane, Vec3<Scalar>* a_seq, Vec3<Scalar>* b_seq) const {
    for (int j = 0; j < n[static_cast<std::size_t>(lane)]; ++j)
      for (int c = 0; c < 3; ++c) {
        const std::size_t at = static_cast<std::size_t>((3 * j + c) * Lanes + lane);
        a_seq[j][c] = a[at];
        b_seq[j][c] = b[at];
      }
  }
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

/// Whether the target fuses multiply-adds in one instruction (aarch64, x86 with -mfma or
/// -march=native): compilers then contract `a * b + c` where they see fit (GCC by default), and
/// which product of dx^2 + dy^2 + dz^2 gets fused depends on the code around it, so the scalar
/// kernels and the vector lanes would round differently in the last bit. There the sum is written
/// with explicit fused operations, which nothing contracts further; elsewhere as plain products
/// (nothing to fuse: the same result as before on x86-64's baseline).
#if defined(__FP_FAST_FMA) && defined(__FP_FAST_FMAF)
inline constexpr bool kDtwFusedSquares = true;
#else
inline constexpr bool kDtwFusedSquares = false;
#endif

/// dx^2 + dy^2 + dz^2 in one rounding for every kernel (kDtwFusedSquares: fma(dz, dz, fma(dy, dy,
/// dx * dx)), else ((dx * dx + dy * dy) + dz * dz)).
template <class Scalar>
inline Scalar dtw_squared_norm(Scalar dx, Scalar dy, Scalar dz) {
  if constexpr (kDtwFusedSquares) {
    return std::fma(dz, dz, std::fma(dy, dy, dx * dx));
  } else {
    return dx * dx + dy * dy + dz * dz;
  }
}

/// The local cost c(i, j) = |a_i - b_j|^2 from components, one expression for every kernel (so
/// that the scalar kernels and the lanes of dtw_lanes() round alike, bit for bit).
template <class Scalar>
inline Scalar dtw_local_cost(Scalar ax, Scalar ay, Scalar az, Scalar bx, Scalar by, Scalar bz) {
  return dtw_squared_norm(ax - bx, ay - by, az - bz);
}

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
      const Vec3<Scalar>& bj = b[j - 1];
      const Scalar d = dtw_local_cost(ai[0], ai[1], ai[2], bj[0], bj[1], bj[2]) + best;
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
      const Vec3<Scalar>& bj = b[j - 1];
      const Scalar c = dtw_local_cost(ai[0], ai[1], ai[2], bj[0], bj[1], bj[2]);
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

namespace detail {

/// Whether dtw_lanes() runs its lanes as one GCC/Clang vector (`vector_size`, lowered by the
/// compiler to the target's SIMD: SSE2/AVX on x86, NEON on ARM, scalar code where there is none);
/// otherwise (and in the tests, as the reference) a plain loop over the lanes.
#if (defined(__clang__) && __clang_major__ >= 12) || (!defined(__clang__) && defined(__GNUC__) && __GNUC__ >= 8)
#define MFM_DTW_VECTOR_LANES 1
inline constexpr bool kDtwVectorLanes = true;
/// The build's vector register [bytes]: 32 where it has AVX, else 16 (SSE2, NEON).
#ifdef __AVX__
inline constexpr int kDtwPackBytes = 32;
#else
inline constexpr int kDtwPackBytes = 16;
#endif
/// One vector of Bytes bytes of Scalars, never wider than the lanes.
template <class Scalar, int Lanes, int Bytes>
struct DtwPack {
  static constexpr int kWidth = std::min<int>(Lanes, Bytes / static_cast<int>(sizeof(Scalar)));
  typedef Scalar V __attribute__((vector_size(sizeof(Scalar) * kWidth)));
  /// The same for loads and stores at any Scalar's address.
  typedef Scalar VU __attribute__((vector_size(sizeof(Scalar) * kWidth), aligned(alignof(Scalar)), may_alias));
};
#else
inline constexpr bool kDtwVectorLanes = false;
inline constexpr int kDtwPackBytes = 16;
#endif

/// On x86-64 builds without AVX2 (the distributions' default), dtw_lanes() runs an AVX2 copy of
/// the kernel where the CPU has it (chosen at run time): the same operations on 32-byte vectors
/// with one-instruction selects; no FMA, so every lane rounds as the scalar kernels do.
#if defined(MFM_DTW_VECTOR_LANES) && defined(__x86_64__) && !defined(__AVX2__)
#define MFM_DTW_AVX2_DISPATCH 1
inline bool dtw_cpu_has_avx2() { return __builtin_cpu_supports("avx2"); }
#endif

/// dtw_lanes() with the lanes as vectors of PackBytes (Vector, if kDtwVectorLanes) or as a loop.
template <bool Vector, int PackBytes = kDtwPackBytes, class Scalar, int Capacity, int Lanes>
#if defined(__GNUC__)
__attribute__((always_inline))  // into the AVX2 copy below, compiled for its target
#endif
inline unsigned dtw_lanes_impl(Scalar abandon_above, DtwLanesWorkspace<Scalar, Capacity, Lanes>& ws, DtwResult<Scalar>* out) {
  using std::isfinite;
  static_assert(!Vector || kDtwVectorLanes, "no vector extensions in this build");
  static_assert(!Vector || (Lanes & (Lanes - 1)) == 0, "vector lanes: a power of two");
  constexpr Scalar kInf = std::numeric_limits<Scalar>::infinity();
  constexpr unsigned kAll = Lanes == 32 ? ~0u : (1u << Lanes) - 1u;
  // Per lane: its length, band (dtw_effective_band() of two sequences of one length), the
  // accumulated-cost bound, and the cells of row i it owns, [lo, hi] (none once i > n).
  int n_max = 0, w_max = 0;
  Scalar bound[Lanes];
  unsigned finished = 0;  // lanes with a result (or no pair): nothing left to compute
  for (int l = 0; l < Lanes; ++l) {
    out[l] = DtwResult<Scalar>();
    const int n = ws.n[static_cast<std::size_t>(l)];
    if (n <= 0 || n > Capacity) {
      finished |= 1u << l;
      continue;
    }
    n_max = std::max(n_max, n);
    w_max = std::max(w_max, dtw_effective_band(n, n, ws.band[static_cast<std::size_t>(l)]));
    bound[l] = dtw_row_bound(abandon_above, n, n);  // +inf: never abandon
  }
  if (finished == kAll) return 0;
  const Scalar* a_lanes = ws.a.data();
  const Scalar* b_lanes = ws.b.data();
  Scalar* prev = ws.cost_prev.data();
  Scalar* curr = ws.cost_curr.data();
  Scalar* lprev = ws.len_prev.data();
  Scalar* lcurr = ws.len_curr.data();
  for (int x = 0; x < (n_max + 1) * Lanes; ++x) {
    prev[x] = x < Lanes ? Scalar(0) : kInf;
    lprev[x] = Scalar(0);
  }
  unsigned over = 0;
  Scalar row_min[Lanes], lo[Lanes], hi[Lanes];
  for (int i = 1; i <= n_max; ++i) {
    const int j_lo = std::max(1, i - w_max);
    const int j_hi = std::min(n_max, i + w_max);
    for (int l = 0; l < Lanes; ++l) {
      curr[(j_lo - 1) * Lanes + l] = kInf;
      lcurr[(j_lo - 1) * Lanes + l] = Scalar(0);
      const int n = ws.n[static_cast<std::size_t>(l)];
      const int w = dtw_effective_band(n, n, ws.band[static_cast<std::size_t>(l)]);
      const bool owns = ((finished | over) >> l & 1u) == 0 && i <= n;
      lo[l] = owns ? Scalar(std::max(1, i - w)) : kInf;
      hi[l] = owns ? Scalar(std::min(n, i + w)) : -kInf;
    }
    if (j_hi + 1 <= n_max)
      for (int l = 0; l < Lanes; ++l) {
        curr[(j_hi + 1) * Lanes + l] = kInf;
        lcurr[(j_hi + 1) * Lanes + l] = Scalar(0);
      }
    const Scalar* ai = a_lanes + 3 * (i - 1) * Lanes;
    if constexpr (Vector) {
#ifdef MFM_DTW_VECTOR_LANES
      // The loop below, the lanes as P vectors of the target's width; left, the previous up
      // (the next diagonal) and their lengths stay in registers. Loads and stores through an
      // unaligned, aliasing vector type (the rows are Scalar arrays); macros, not functions: a
      // function returning a 32-byte vector has an ABI that depends on the target (-Wpsabi).
      using Pack = DtwPack<Scalar, Lanes, PackBytes>;
      using V = typename Pack::V;
      using VU = typename Pack::VU;
      constexpr int W = Pack::kWidth, P = Lanes / W;
#define MFM_DTW_LOAD(x) (V(*reinterpret_cast<const VU*>(x)))
#define MFM_DTW_STORE(x, v) (*reinterpret_cast<VU*>(x) = (v))
      V inf, one, zero, jv;
      for (int t = 0; t < W; ++t) {
        inf[t] = kInf;
        one[t] = Scalar(1);
        zero[t] = Scalar(0);
        jv[t] = Scalar(j_lo);
      }
      V ax[P], ay[P], az[P], vlo[P], vhi[P], left[P], lleft[P], diag[P], ldiag[P], rmin[P];
      for (int q = 0; q < P; ++q) {
        ax[q] = MFM_DTW_LOAD(ai + q * W);
        ay[q] = MFM_DTW_LOAD(ai + Lanes + q * W);
        az[q] = MFM_DTW_LOAD(ai + 2 * Lanes + q * W);
        vlo[q] = MFM_DTW_LOAD(lo + q * W);
        vhi[q] = MFM_DTW_LOAD(hi + q * W);
        left[q] = MFM_DTW_LOAD(curr + (j_lo - 1) * Lanes + q * W);
        lleft[q] = MFM_DTW_LOAD(lcurr + (j_lo - 1) * Lanes + q * W);
        diag[q] = MFM_DTW_LOAD(prev + (j_lo - 1) * Lanes + q * W);
        ldiag[q] = MFM_DTW_LOAD(lprev + (j_lo - 1) * Lanes + q * W);
        rmin[q] = inf;
      }
      for (int j = j_lo; j <= j_hi; ++j) {
        const Scalar* bj = b_lanes + 3 * (j - 1) * Lanes;
        for (int q = 0; q < P; ++q) {
          const V up = MFM_DTW_LOAD(prev + j * Lanes + q * W), lup = MFM_DTW_LOAD(lprev + j * Lanes + q * W);
          V best = diag[q], blen = ldiag[q];
          const auto take_up = (up < best) | ((up == best) & (lup < blen));
          best = take_up ? up : best;
          blen = take_up ? lup : blen;
          const auto take_left = (left[q] < best) | ((left[q] == best) & (lleft[q] < blen));
          best = take_left ? left[q] : best;
          blen = take_left ? lleft[q] : blen;
          // dtw_local_cost(), lane by lane
          const V dx = ax[q] - MFM_DTW_LOAD(bj + q * W), dy = ay[q] - MFM_DTW_LOAD(bj + Lanes + q * W),
                  dz = az[q] - MFM_DTW_LOAD(bj + 2 * Lanes + q * W);
          V d;
          if constexpr (kDtwFusedSquares) {  // dtw_squared_norm() element by element
            for (int t = 0; t < W; ++t) d[t] = dtw_squared_norm<Scalar>(dx[t], dy[t], dz[t]);
          } else {
            d = dx * dx + dy * dy + dz * dz;
          }
          d = d + best;
          const auto in_band = (jv >= vlo[q]) & (jv <= vhi[q]);
          left[q] = in_band ? (d < inf ? d : inf) : inf;  // NaN stored as unreachable, as in dtw_full()
          lleft[q] = in_band ? blen + one : zero;
          MFM_DTW_STORE(curr + j * Lanes + q * W, left[q]);
          MFM_DTW_STORE(lcurr + j * Lanes + q * W, lleft[q]);
          rmin[q] = left[q] < rmin[q] ? left[q] : rmin[q];
          diag[q] = up;
          ldiag[q] = lup;
        }
        jv = jv + one;  // exact: small integers
      }
#undef MFM_DTW_LOAD
#undef MFM_DTW_STORE
      for (int q = 0; q < P; ++q)
        for (int t = 0; t < W; ++t) row_min[q * W + t] = rmin[q][t];
#endif
    } else {
      for (int l = 0; l < Lanes; ++l) row_min[l] = kInf;
      for (int j = j_lo; j <= j_hi; ++j) {
        const Scalar* bj = b_lanes + 3 * (j - 1) * Lanes;
        const Scalar *up = prev + j * Lanes, *diag = prev + (j - 1) * Lanes, *left = curr + (j - 1) * Lanes;
        const Scalar *lup = lprev + j * Lanes, *ldiag = lprev + (j - 1) * Lanes, *lleft = lcurr + (j - 1) * Lanes;
        Scalar* o = curr + j * Lanes;
        Scalar* lo_len = lcurr + j * Lanes;
        for (int l = 0; l < Lanes; ++l) {
          // dtw_full()'s choice: diagonal, then up, then left, each taken if cheaper or as cheap
          // on a shorter path. Outside the lane's band: unreachable, as dtw_full() leaves it.
          Scalar best = diag[l], blen = ldiag[l];
          const bool take_up = up[l] < best || (up[l] == best && lup[l] < blen);
          best = take_up ? up[l] : best;
          blen = take_up ? lup[l] : blen;
          const bool take_left = left[l] < best || (left[l] == best && lleft[l] < blen);
          best = take_left ? left[l] : best;
          blen = take_left ? lleft[l] : blen;
          const Scalar d = dtw_local_cost(ai[l], ai[Lanes + l], ai[2 * Lanes + l], bj[l], bj[Lanes + l], bj[2 * Lanes + l]) + best;
          const bool in_band = Scalar(j) >= lo[l] && Scalar(j) <= hi[l];
          const Scalar v = in_band && d < kInf ? d : kInf;  // NaN stored as unreachable, as in dtw_full()
          o[l] = v;
          lo_len[l] = in_band ? blen + Scalar(1) : Scalar(0);
          row_min[l] = v < row_min[l] ? v : row_min[l];
        }
      }
    }
    for (int l = 0; l < Lanes; ++l) {
      if ((finished | over) >> l & 1u) continue;
      const int n = ws.n[static_cast<std::size_t>(l)];
      if (row_min[l] > bound[l]) {  // dtw_full(): abandoned
        over |= 1u << l;
        out[l].abandoned = true;
        continue;
      }
      if (!(row_min[l] < kInf)) {  // nothing reachable any more: cost +inf
        finished |= 1u << l;
        continue;
      }
      if (i == n) {  // the lane's last row: its result
        finished |= 1u << l;
        const Scalar total = curr[n * Lanes + l];
        if (!(total < kInf) || !isfinite(total)) continue;
        out[l].total_cost = total;
        out[l].path_length = static_cast<int>(lcurr[n * Lanes + l]);
        out[l].cost = total / Scalar(out[l].path_length);
      }
    }
    if ((finished | over) == kAll) break;
    std::swap(prev, curr);
    std::swap(lprev, lcurr);
  }
  return over;
}

#ifdef MFM_DTW_AVX2_DISPATCH
template <class Scalar, int Capacity, int Lanes>
__attribute__((target("avx2"))) unsigned dtw_lanes_avx2(Scalar abandon_above, DtwLanesWorkspace<Scalar, Capacity, Lanes>& ws,
                                                        DtwResult<Scalar>* out) {
  return dtw_lanes_impl<true, 32>(abandon_above, ws, out);
}
#endif

}  // namespace detail

/// dtw() of Lanes pairs side by side, each of two sequences of one length with its own band,
/// given in ws (DtwLanesWorkspace::set_lane): out[l] is bit for bit dtw_full()'s (and so dtw()'s)
/// result for lane l with the same threshold (a lane without a pair: +inf). The lanes are
/// independent chains of the same operations, the path-length tie-break done with selects
/// instead of branches, and the cells outside a lane's band held unreachable as dtw_full() holds
/// them: several chains in flight, packed into the build's SIMD registers
/// (detail::kDtwVectorLanes; AVX2 chosen at run time where the build has less,
/// MFM_DTW_AVX2_DISPATCH). The rows stop when every lane is done or abandoned; a lane's row
/// minimum never decreases from one row to the next (D(i, j) = c + a cost of row i - 1 or of a
/// cell of row i left of j, c >= 0), so an abandoned lane stays abandoned. Returns the mask of
/// abandoned lanes.
template <class Scalar, int Capacity, int Lanes>
unsigned dtw_lanes(Scalar abandon_above, DtwLanesWorkspace<Scalar, Capacity, Lanes>& ws, DtwResult<Scalar>* out) {
  constexpr bool kVector = detail::kDtwVectorLanes && (Lanes & (Lanes - 1)) == 0;
#ifdef MFM_DTW_AVX2_DISPATCH
  if (kVector && detail::dtw_cpu_has_avx2()) return detail::dtw_lanes_avx2(abandon_above, ws, out);
#endif
  return detail::dtw_lanes_impl<kVector>(abandon_above, ws, out);
}

}  // namespace mfm
