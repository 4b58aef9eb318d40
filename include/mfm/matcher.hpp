#pragma once
/// @file matcher.hpp
/// Magnetic field matching of an observed profile (mag_profile.hpp, Eq. 17) against the grid map
/// (grid_map.hpp): the candidate-trajectory search (Eqs. 18-21 and DTW, dtw.hpp), a Gauss-Newton
/// refinement of the best candidate, and the adaptive noise of the resulting position fix
/// (Eqs. 23-29) for the integration (Eq. 22).
///
/// Frames and signs. n is ENU; positions are (x east, y north) [m]; fields in uT. A candidate is
/// xi = [dx, dy, dtheta]: translation [m] and rotation [rad] about the vertical, positive
/// counter-clockwise seen from above (an ENU yaw increment, as rotation_about_up()). With
/// q_j = r_j - r_0 the PDR position of profile point j relative to the first point,
///   Eq. 18:  r'_j = R(dtheta) q_j + r_0 + [dx, dy],   R = the 2 x 2 block of rotation_about_up;
///   Eq. 19:  C'_b_n,j = R3(dtheta) C_b_n,j,            R3 = rotation_about_up(dtheta);
///   Eq. 20:  B_n,j = map.lookup(r'_j) (bilinear);
///   Eq. 21:  m_ref_b,j = C'_b_n,j^T B_n,j (reference field in each point's body frame).
/// The paper writes xi = [dn, de, dtheta] in (north, east) coordinates with the 2-D rotation
/// acting on (n, e); there a positive dtheta turns north towards east (clockwise from above), so
/// its dtheta is the negative of ours; Eq. 29 below is rederived for (x, y) = (east, north).
///
/// Differential profile. The observed profile holds raw body-frame samples m_b,j = C_n_b,j B_n,j
/// + b_b + noise with a bias b_b constant in the body frame; both the observed and the reference
/// profiles are made differential in the body frame (MagDifferentialMode) so that b_b cancels,
/// then compared by DTW (Sakoe-Chiba band, dtw.hpp). The candidate's score is the normalised DTW
/// cost [uT^2 per path cell]; the lower the better. The reference is the interpolant at each
/// point's mean position; the paper's "averaging" of the observed profile is the binning of
/// mag_profile.hpp, the reference is not smoothed further.
///
/// Search. Candidates form a regular grid: translations -nt..nt steps of translation_step_m in x
/// and y, rotations -nr..nr steps of rotation_step_rad, with the half-widths from the PDR position
/// covariance and heading sigma (MatchParams). Candidate index i = (itheta * n_t + iy) * n_t + ix
/// (n_t = 2 nt + 1). score_candidate() is const and uses only the caller's workspace, so index
/// ranges can be scored on several threads (one workspace each; threads live in the library, not
/// here). search() scores a range; merge_search_results() combines partial results so that the
/// outcome is the same for any split: the best is the lowest score, ties to the lowest index.
/// A candidate with too few points on valid map cells (min_valid_fraction) is skipped. Early
/// abandon (dtw.hpp) uses the range's running second-best score as the threshold (and, for the
/// pieces of one search on several threads, the lowest second-best of any piece so far:
/// SharedAbandonThreshold): an abandoned candidate is provably worse than two others, so best and
/// second-best do not depend on it.
/// The second-best score is the runner-up over all other candidates, neighbours of the best
/// included (a measure of the score's sharpness, not of a separate ambiguous match).
/// A best candidate on the border of the translation window (|ix - nt| or |iy - nt| = nt) is
/// flagged (MatchResult::at_translation_edge): the cost may fall further outside the window, so
/// the best is a bound of the window, not a located minimum. What to do with it is the caller's.
///
/// Cell-aligned scoring. When the translation step is a whole number m of map cells (the default:
/// one cell), the candidates of one rotation differ by whole cells: a profile point's
/// interpolation cell moves by (m ix, m iy) and its bilinear weights stay. search() then computes
/// per rotation, once, each point's cell, weights and body-frame rotation C_n_b,j R3^T, and per
/// candidate only indexes the four corners (Eqs. 20-21 without a division). A point's position
/// in cells is u = (R q_j + r_0 - o) / cell + m (ix - nt), split once into its cell and fraction
/// (snapped to a centre line within rounding, as lookup() does); the result is Eq. 20 at that u,
/// which differs from lookup() at the candidate's position r'_j only by rounding.
/// MatchParams::cell_aligned = false scores every candidate by lookup() instead (the reference).
/// Prefilter. Most candidates of a wide window leave the map. With the cell-aligned data, search()
/// counts per row of translations, for every candidate of the row, the points that fall off the
/// map or on an invalid corner (byte compares over the row), and skips the candidates with more
/// than allowed unscored: the same test the scoring makes, so the result, its evaluated and
/// skipped counts included, is the same with and without it (MatchParams::prefilter).
///
/// Scale. The refinement may fit a fourth parameter ds (MatchParams::refine_scale), a scale of the
/// profile about its first point: r'_j = (1 + ds) R(dtheta) q_j + r_0 + [dx, dy], with
/// dr'_j/dds = R q_j (the Eq. 29 rotation column gains the factor 1 + ds). It absorbs the PDR's
/// step-length error over the profile, which a rigid candidate cannot (a 13 m profile 10 % long
/// puts its end 1.3 m off). Candidates have ds = 0 (DTW tolerates the stretch in the search).
///
/// Refinement. Gauss-Newton on xi from the best candidate, minimising the sum over the profile of
/// |d_obs,j - d_ref,j(xi)|^2, the point-by-point squared difference of the differential profiles
/// (no DTW), with the analytic Jacobian: d m_ref_b,j / d xi = C_n_b,j (dR3^T/dtheta B_n e_3^T
/// + R3^T dB_n/dxy dr'_j/dxi), dB_n/dxy from GridMapView::lookup (Eqs. 27-28) and
///   Eq. 29 (ENU):  dr'_j/dxi = [1 0 -s qx - c qy; 0 1 c qx - s qy],  c, s = cos, sin(dtheta),
/// and with the scale (see Scale) the dtheta column times (1 + ds) and a fourth column R q_j.
/// The term dR3^T/dtheta B_n, the turn of the reference field into the rotated body frame, is not
/// in the paper's Jacobian (its Eq. 26 is in n); it is included here. The step stops when it is
/// small, when it would leave the valid map, or when it would raise the cost (keeping the previous
/// xi).
///
/// Noise (Eqs. 23-26). H stacks per profile point the n-frame block H_j = dB_n/dxy dr'_j/dxi
/// (Eq. 26, 3 x 4 with the scale; its first three columns without). sigma0 = sqrt(sum_j |e_j|^2 / k) over the k residual vectors e_j of the
/// refined differential profiles: the RMS form (NOTES.md; Eq. 24 as printed has no square),
/// taken on the bias-free differential profiles because the n-frame residual of Eq. 24 would hold
/// the magnetometer bias. For white sample noise a successive difference has twice the variance of
/// a sample; no correction is made, so sigma0 is conservative by up to sqrt(2). sigma0 is floored
/// at sigma0_floor_uT (the magnetometer's noise). The covariance of xi is (H^T H)^-1 sigma0^2
/// (Eq. 23 as printed has a transpose and sigma0 unsquared; NOTES.md). Directions of H^T H whose
/// eigenvalue is below min_information get the variance unobservable_variance instead and the
/// status is NotObservable: a flat field gives a huge, finite covariance, never a confident fix.
/// Without refine_scale the covariance is taken over [dx, dy, dtheta] and ds gets variance 0.
///
/// Core header: fixed-size Eigen and std::array storage, no allocation, exceptions, I/O or threads.

#include <algorithm>
#include <array>
#include <atomic>
#include <cmath>
#include <cstring>
#include <cstddef>
#include <cstdint>
#include <limits>

#include <Eigen/Core>
#include <Eigen/Eigenvalues>

#include "mfm/dtw.hpp"
#include "mfm/frames.hpp"
#include "mfm/grid_map.hpp"
#include "mfm/mag_profile.hpp"
#include "mfm/types.hpp"

namespace mfm {

namespace match {
/// Offsets of xi = [dx, dy, dtheta, ds]: the candidates' three, and the scale the refinement
/// may add (MatchParams::refine_scale).
constexpr int kDx = 0, kDy = 1, kDtheta = 2, kDs = 3, kXiDim = 4;
/// Fewest profile points a candidate must keep on the map (two differences at least).
constexpr int kMinUsablePoints = 3;
}  // namespace match

/// How the body-frame profiles are made differential before they are compared.
enum class MagDifferentialMode {
  Successive,   ///< d_j = m_j - m_{j-1}, j = 1..k-1 (k - 1 vectors)
  MeanRemoved,  ///< d_j = m_j - mean(m), j = 0..k-1 (k vectors)
  None          ///< d_j = m_j: the raw body-frame field, bias included (for comparison only)
};

template <class Scalar_>
struct MatchParams {
  using Scalar = Scalar_;
  /// Search half-widths: translation clamp(k_sigma sqrt(lambda_max(P_xy)), min, max), rotation
  /// clamp(k_sigma heading_sigma, min, max).
  Scalar k_sigma = Scalar(3);
  Scalar min_halfwidth_m = Scalar(1);
  Scalar max_halfwidth_m = Scalar(10);
  Scalar translation_step_m = Scalar(0.3);  ///< one map cell
  Scalar min_rotation_halfwidth_rad = Scalar(2) * kDegToRad<Scalar>;
  /// Largest rotation half-width: 2 sigma of a phone's own heading prior (docs/matching.md, tuning).
  Scalar max_rotation_halfwidth_rad = Scalar(40) * kDegToRad<Scalar>;
  Scalar rotation_step_rad = Scalar(1) * kDegToRad<Scalar>;
  /// Sakoe-Chiba half-width as a fraction of the compared sequences' length (rounded up).
  Scalar dtw_band_fraction = Scalar(0.15);
  MagDifferentialMode differential = MagDifferentialMode::Successive;
  /// Fraction of the profile points that must lie on valid map cells, else the candidate is
  /// skipped (1: every point). Points off the map are left out of both sequences.
  Scalar min_valid_fraction = Scalar(1);
  int min_points = 10;        ///< fewer profile points: ProfileTooShort
  bool early_abandon = true;  ///< abandon hopeless candidates in search() (never changes the result)
  /// With cell_aligned: search() runs the DTW of kMatchLanes candidates at once (dtw.hpp,
  /// dtw_lanes(); never changes the result; false: one at a time).
  bool batched_dtw = true;
  /// Score candidates by whole-cell shifts when the translation step is a whole number of map
  /// cells (the file comment; false: a map lookup per point and candidate, the reference).
  bool cell_aligned = true;
  /// With cell_aligned: count the off-map points of a row of candidates at once and skip those
  /// that leave the map before scoring them (never changes the result).
  bool prefilter = true;

  int gn_max_iterations = 5;                         ///< Gauss-Newton iterations at most (0: no refinement)
  /// The refinement also fits ds, a scale of the profile about its first point (r'_j = (1 + ds)
  /// R q_j + ...): the PDR's step-length error over the profile. Off: ds stays 0 and is not in
  /// P_xi's information (its variance is 0).
  bool refine_scale = true;
  Scalar max_scale_change = Scalar(0.3);             ///< |ds| the refinement may reach
  Scalar gn_step_tol_m = Scalar(1e-3);               ///< stop once |d(dx, dy)| is below this [m] ...
  Scalar gn_step_tol_rad = Scalar(1e-4);             ///< ... and |d dtheta| below this [rad]

  Scalar sigma0_floor_uT = Scalar(1);                ///< lower bound of sigma0 (magnetometer noise) [uT]
  /// Smallest eigenvalue of H^T H (Eq. 26's H) still taken as observable [uT^2/m^2; the
  /// rotation's direction mixes in uT^2/rad^2].
  Scalar min_information = Scalar(1);
  /// Variance given to unobservable directions of xi [m^2 (rad^2 along dtheta)].
  Scalar unobservable_variance = Scalar(1e4);

  /// True if every step, width, fraction and threshold is positive (or in range) and finite.
  bool is_valid() const {
    using std::isfinite;
    const auto pos = [](Scalar v) { return v > Scalar(0) && isfinite(v); };
    return pos(k_sigma) && pos(min_halfwidth_m) && pos(max_halfwidth_m) && min_halfwidth_m <= max_halfwidth_m &&
           pos(translation_step_m) && min_rotation_halfwidth_rad >= Scalar(0) &&
           isfinite(min_rotation_halfwidth_rad) && isfinite(max_rotation_halfwidth_rad) &&
           min_rotation_halfwidth_rad <= max_rotation_halfwidth_rad && pos(rotation_step_rad) &&
           dtw_band_fraction >= Scalar(0) && isfinite(dtw_band_fraction) && min_valid_fraction > Scalar(0) &&
           min_valid_fraction <= Scalar(1) && min_points >= match::kMinUsablePoints && gn_max_iterations >= 0 &&
           gn_step_tol_m >= Scalar(0) && gn_step_tol_rad >= Scalar(0) && pos(sigma0_floor_uT) &&
           pos(min_information) && pos(unobservable_variance) && pos(max_scale_change) &&
           max_scale_change < Scalar(1);
  }
};

enum class MatchStatus {
  Ok,
  ProfileTooShort,   ///< fewer than MatchParams::min_points profile points
  NoValidCandidate,  ///< every candidate left the valid map (or none was searched)
  NotObservable,     ///< a fix was found but H^T H is (nearly) singular: its covariance is inflated
  InvalidInput       ///< invalid parameters, non-finite profile values, or too many candidates
};

/// Outcome of score_candidate().
enum class CandidateStatus {
  Scored,     ///< score is the normalised DTW cost
  LeftMap,    ///< too few points on valid map cells: skipped, score +inf
  Abandoned,  ///< on the map but abandoned early (worse than the threshold), score +inf
  BadIndex    ///< index outside [0, candidate_count()), or the matcher is not prepared
};

template <class Scalar>
struct CandidateScore {
  CandidateStatus status = CandidateStatus::BadIndex;
  Scalar score = std::numeric_limits<Scalar>::infinity();
};

/// Partial result of a search over a range of candidates.
template <class Scalar>
struct MatchSearchResult {
  int best_index = -1;                                          ///< -1: none scored
  Scalar best_score = std::numeric_limits<Scalar>::infinity();
  Scalar second_score = std::numeric_limits<Scalar>::infinity();  ///< best score of all other candidates
  int evaluated = 0;  ///< candidates on the valid map (scored or abandoned)
  int skipped = 0;    ///< candidates that left the valid map
  /// Of the evaluated, those abandoned early. Informative only: unlike every other field it
  /// depends on how the range was split and batched (the threshold is each piece's running
  /// second-best, taken once per batch of DTW lanes) and, on several threads, on their timing
  /// (the pieces' shared threshold).
  int abandoned = 0;
};

/// An early-abandon threshold shared by the pieces of one search on several threads
/// (search_executor.hpp): the lowest second-best score any piece has found so far. That piece holds
/// two candidates at or below it, so the whole range's second-best is too, and a candidate
/// provably above it (dtw.hpp) is in neither the best nor the second-best of the range: abandoning
/// above it changes nothing of the result, only how much each piece computes. Without it a piece
/// abandons only against its own second-best, which starts at +inf. Kept as the bits of a float
/// rounded up (a 32-bit atomic is lock-free wherever the core runs; scores are >= 0, and the bits of
/// non-negative floats order as unsigned integers).
class SharedAbandonThreshold {
 public:
  template <class Scalar>
  Scalar load() const {
    const std::uint32_t b = bits_.load(std::memory_order_relaxed);
    float f;
    std::memcpy(&f, &b, sizeof f);
    return static_cast<Scalar>(f);
  }
  /// Lowers the threshold to `score` (rounded up to a float) if that is lower; NaN and negative
  /// scores are ignored.
  template <class Scalar>
  void lower_to(Scalar score) {
    if (!(score >= Scalar(0))) return;
    float f = static_cast<float>(score);
    if (static_cast<Scalar>(f) < score) f = std::nextafter(f, std::numeric_limits<float>::infinity());
    std::uint32_t b;
    std::memcpy(&b, &f, sizeof b);
    std::uint32_t cur = bits_.load(std::memory_order_relaxed);
    while (b < cur && !bits_.compare_exchange_weak(cur, b, std::memory_order_relaxed)) {
    }
  }

 private:
  std::atomic<std::uint32_t> bits_{0x7f800000u};  // +inf
};

namespace detail {
/// Strict order of (score, index): lower score first, then lower index; no candidate (-1) last.
template <class Scalar>
bool match_better(Scalar score_a, int index_a, Scalar score_b, int index_b) {
  if (index_b < 0) return index_a >= 0;
  if (index_a < 0) return false;
  if (score_a < score_b) return true;
  if (score_b < score_a) return false;
  return index_a < index_b;
}
}  // namespace detail

/// Combines the results of two disjoint candidate ranges. Associative and commutative (apart from
/// the informative `abandoned` count, which is summed): merging the pieces of any split of a range
/// in any order gives the result of searching the whole range at once.
template <class Scalar>
MatchSearchResult<Scalar> merge_search_results(const MatchSearchResult<Scalar>& a, const MatchSearchResult<Scalar>& b) {
  MatchSearchResult<Scalar> r;
  const bool a_wins = detail::match_better(a.best_score, a.best_index, b.best_score, b.best_index);
  const MatchSearchResult<Scalar>& win = a_wins ? a : b;
  const MatchSearchResult<Scalar>& lose = a_wins ? b : a;
  r.best_index = win.best_index;
  r.best_score = win.best_score;
  r.second_score = std::min(std::min(win.second_score, lose.second_score), lose.best_score);
  r.evaluated = a.evaluated + b.evaluated;
  r.skipped = a.skipped + b.skipped;
  r.abandoned = a.abandoned + b.abandoned;
  return r;
}

/// Adds one scored candidate to a partial result (scored candidates only; +inf scores count).
template <class Scalar>
void add_scored_candidate(MatchSearchResult<Scalar>& r, int index, Scalar score) {
  if (detail::match_better(score, index, r.best_score, r.best_index)) {
    if (r.best_index >= 0) r.second_score = std::min(r.second_score, r.best_score);
    r.best_index = index;
    r.best_score = score;
  } else {
    r.second_score = std::min(r.second_score, score);
  }
}

/// The matching's answer.
template <class Scalar>
struct MatchResult {
  using Mat2 = Eigen::Matrix<Scalar, 2, 2>;
  MatchStatus status = MatchStatus::InvalidInput;
  /// Matched position of the last profile point (the current position fix) and of the first
  /// [m, x east, y north]; t_last_s is the time of the last point's middle sample [s] (double
  /// whatever the Scalar, as the profile's times).
  Vec2<Scalar> p_last_xy_m = Vec2<Scalar>::Zero();
  Vec2<Scalar> p_first_xy_m = Vec2<Scalar>::Zero();
  double t_last_s = 0.0;
  Eigen::Matrix<Scalar, match::kXiDim, 1> xi = Eigen::Matrix<Scalar, match::kXiDim, 1>::Zero();  ///< refined [dx, dy] [m], dtheta [rad], ds [-]
  Eigen::Matrix<Scalar, match::kXiDim, 1> xi_grid = Eigen::Matrix<Scalar, match::kXiDim, 1>::Zero();  ///< best grid candidate (ds 0)
  int best_index = -1;
  Scalar best_score = std::numeric_limits<Scalar>::infinity();    ///< normalised DTW cost [uT^2]
  Scalar second_score = std::numeric_limits<Scalar>::infinity();
  int candidate_count = 0;
  int candidates_evaluated = 0;
  int candidates_skipped = 0;
  int candidates_abandoned = 0;  ///< informative (see MatchSearchResult::abandoned)
  Scalar translation_halfwidth_m = Scalar(0);
  Scalar rotation_halfwidth_rad = Scalar(0);
  /// The best grid candidate lies on the border of the translation window (see the file comment).
  bool at_translation_edge = false;
  int gn_iterations = 0;               ///< accepted Gauss-Newton steps
  Scalar rms_before_uT = Scalar(0);    ///< RMS differential residual at the grid candidate [uT]
  Scalar sigma0_raw_uT = Scalar(0);    ///< RMS differential residual at xi, before the floor [uT]
  Scalar sigma0_uT = Scalar(0);        ///< sigma0 used (floored) [uT]
  int residual_count = 0;              ///< k, residual vectors behind sigma0
  /// Eigenvalues of H^T H, ascending [uT^2/m^2, mixed with uT^2/rad^2].
  Eigen::Matrix<Scalar, match::kXiDim, 1> information_eigenvalues = Eigen::Matrix<Scalar, match::kXiDim, 1>::Zero();
  Scalar condition_number = std::numeric_limits<Scalar>::infinity();  ///< largest / smallest eigenvalue
  Eigen::Matrix<Scalar, match::kXiDim, match::kXiDim> P_xi =
      Eigen::Matrix<Scalar, match::kXiDim, match::kXiDim>::Zero();  ///< covariance of xi (Eq. 23)
  /// The 2 x 2 translation block of P_xi: the MFM position noise of Eq. 22 [m^2].
  Mat2 R_xy_m2 = Mat2::Zero();
  /// Covariance of p_last_xy_m itself, A P_xi A^T with A = dr'_last/dxi: also holds the rotation's
  /// lever arm over the profile [m^2].
  Mat2 R_last_xy_m2 = Mat2::Zero();
};

namespace detail {

/// Bits needed to count 0..n.
constexpr int bits_for_count(int n) { return n <= 0 ? 1 : 1 + (n > 1 ? bits_for_count(n / 2) : 0); }

/// Index of the lowest set bit of x != 0.
inline int lowest_set_bit(std::uint64_t x) {
#if defined(__GNUC__)
  return __builtin_ctzll(x);
#else
  int i = 0;
  while (!(x & 1u)) {
    x >>= 1;
    ++i;
  }
  return i;
#endif
}

/// Bits x0 .. x0 + 63 of a row of `words` 64-bit words (bit t of the result: bit x0 + t of the
/// row); bits outside the row read as set.
inline std::uint64_t row_bits(const std::uint64_t* row, int words, std::int64_t x0) {
  const std::int64_t w0 = x0 >= 0 ? x0 / 64 : -((-x0 + 63) / 64);
  const int shift = static_cast<int>(x0 - 64 * w0);
  const auto word = [&](std::int64_t w) { return w >= 0 && w < words ? row[w] : ~std::uint64_t(0); };
  const std::uint64_t lo = word(w0);
  return shift == 0 ? lo : (lo >> shift) | (word(w0 + 1) << (64 - shift));
}

}  // namespace detail

/// Widest translation row (2 nt + 1 candidates) the prefilter handles; wider windows are scored
/// without it.
inline constexpr int kPrefilterRowCapacity = 512;

/// Candidates whose DTW search() runs side by side (MatchParams::batched_dtw, dtw_lanes()).
inline constexpr int kMatchLanes = 8;

/// Scratch storage of one scoring thread.
template <class Scalar, int PointCapacity>
struct MatchWorkspace {
  static_assert(PointCapacity < 65536, "the prefilter counts points in 16 bits");
  DtwWorkspace<Scalar, PointCapacity> dtw;
  std::array<Vec3<Scalar>, PointCapacity> obs_points{};  ///< observed body fields of the used points
  std::array<Vec3<Scalar>, PointCapacity> ref_points{};  ///< reference body fields of the used points
  std::array<Vec3<Scalar>, PointCapacity> obs_seq{};     ///< differential observed sequence
  std::array<Vec3<Scalar>, PointCapacity> ref_seq{};     ///< differential reference sequence
  std::array<Eigen::Matrix<Scalar, 3, match::kXiDim>, PointCapacity> ref_jac{};  ///< d ref_points / d xi
  std::array<Eigen::Matrix<Scalar, 3, match::kXiDim>, PointCapacity> seq_jac{};  ///< d ref_seq / d xi
  std::array<int, PointCapacity> used{};                 ///< profile indices of the used points
  /// Cell-aligned scoring (MagMatcher, file comment), per profile point of one rotation: the cell
  /// of the lower-left interpolation corner at the first translation (ix = iy = 0), which of the
  /// upper corners have weight (bit 0: x + 1, bit 1: y + 1), the four corner weights in lookup()'s
  /// order (x lo y lo, x lo y hi, x hi y lo, x hi y hi), and C_n_b,j R3^T.
  std::array<std::int32_t, PointCapacity> al_cell_x{};
  std::array<std::int32_t, PointCapacity> al_cell_y{};
  std::array<std::uint8_t, PointCapacity> al_corners{};
  std::array<Eigen::Matrix<Scalar, 4, 1>, PointCapacity> al_weights{};
  std::array<Mat3<Scalar>, PointCapacity> al_C_n_b_R3t{};
  /// Prefilter: per translation of the current row, the points off the map or on an invalid
  /// corner (counted byte by byte, without the map's corner planes), and the translations to skip
  /// (more than the matcher's allowance), a bit each.
  std::array<std::uint16_t, kPrefilterRowCapacity> pf_invalid{};
  std::array<std::uint64_t, (kPrefilterRowCapacity + 63) / 64> pf_skip{};
  std::array<std::uint64_t, (kPrefilterRowCapacity + 63) / 64> pf_clean{};  ///< every point on the map
  /// Batched DTW: the differential observed and reference sequences of up to kMatchLanes pending
  /// candidates and their candidate indices.
  DtwLanesWorkspace<Scalar, PointCapacity, kMatchLanes> dtw_lanes;
  std::array<int, kMatchLanes> lane_index{};
  int lane_count = 0;
  int seq_length = 0;  ///< length of obs_seq / ref_seq as the last candidate left them
};

/// The matcher of one profile against one map. prepare() copies the profile and sets up the
/// candidate grid; afterwards every method is const (safe to call concurrently with separate
/// workspaces). The map's storage must outlive the matcher's use.
template <class Scalar_, int PointCapacity = 64>
class MagMatcher {
 public:
  using Scalar = Scalar_;
  using Vec2 = mfm::Vec2<Scalar>;
  using Vec3 = mfm::Vec3<Scalar>;
  using Mat3 = mfm::Mat3<Scalar>;
  using Mat2 = Eigen::Matrix<Scalar, 2, 2>;
  using XiVec = Eigen::Matrix<Scalar, match::kXiDim, 1>;
  using XiMat = Eigen::Matrix<Scalar, match::kXiDim, match::kXiDim>;
  using Mat2Xi = Eigen::Matrix<Scalar, 2, match::kXiDim>;  ///< dr'/dxi
  using Mat3Xi = Eigen::Matrix<Scalar, 3, match::kXiDim>;  ///< d field / dxi
  using Mat32 = Eigen::Matrix<Scalar, 3, 2>;
  using Workspace = MatchWorkspace<Scalar, PointCapacity>;
  using Point = MagProfilePoint<Scalar>;
  static_assert(PointCapacity >= match::kMinUsablePoints, "MagMatcher needs room for a few points");
  static constexpr int kPointCapacity = PointCapacity;
  /// Largest candidate grid accepted by prepare().
  static constexpr std::int64_t kMaxCandidates = std::int64_t(1) << 28;

  /// Sets up a match: `points[0..count-1]` (oldest first; if count exceeds PointCapacity, the
  /// newest PointCapacity are used), the map, the PDR position covariance P_xy_m2 [m^2] and heading
  /// sigma [rad] that set the search half-widths (non-finite values give the largest ones).
  /// Returns Ok, ProfileTooShort or InvalidInput.
  MatchStatus prepare(const GridMapView<Scalar>& map, const Point* points, int count, const Mat2& P_xy_m2,
                      Scalar heading_sigma_rad, const MatchParams<Scalar>& params);

  /// prepare() from any profile with point_count() and point(i) (oldest first), e.g.
  /// MagProfileBuffer. Copies the newest PointCapacity points at most.
  template <class Profile>
  MatchStatus prepare(const GridMapView<Scalar>& map, const Profile& profile, const Mat2& P_xy_m2,
                      Scalar heading_sigma_rad, const MatchParams<Scalar>& params) {
    const int n = profile.point_count();
    const int first = n > PointCapacity ? n - PointCapacity : 0;
    for (int i = first; i < n; ++i) staging_[static_cast<std::size_t>(i - first)] = profile.point(i);
    return prepare(map, staging_.data(), n - first, P_xy_m2, heading_sigma_rad, params);
  }

  MatchStatus prepared_status() const { return status_; }
  const MatchParams<Scalar>& params() const { return params_; }
  int point_count() const { return k_; }
  /// Number of candidates (0 unless prepare() returned Ok).
  int candidate_count() const { return count_; }
  Scalar translation_halfwidth_m() const { return translation_halfwidth_m_; }
  Scalar rotation_halfwidth_rad() const { return rotation_halfwidth_rad_; }
  /// Candidates per translation axis (2 nt + 1) and rotations (2 nr + 1).
  int translation_steps() const { return n_t_; }
  int rotation_steps() const { return n_r_; }
  /// Whether the candidates are scored cell-aligned (MatchParams::cell_aligned and a translation
  /// step of whole map cells), and whether search() prefilters them (MatchParams::prefilter, and
  /// a window row within kPrefilterRowCapacity).
  bool cell_aligned() const { return aligned_; }
  bool prefilter_active() const { return aligned_ && params_.prefilter && n_t_ <= kPrefilterRowCapacity; }

  /// Whether candidate `index` lies on the border of the translation window (false for a window
  /// of one translation, nt = 0, and for an index out of range).
  bool on_translation_edge(int index) const {
    if (index < 0 || index >= count_ || nt_half_ == 0) return false;
    const GridIndex g = grid_index(index);
    return g.ix == 0 || g.ix == n_t_ - 1 || g.iy == 0 || g.iy == n_t_ - 1;
  }

  /// xi = [dx, dy, dtheta, 0] of candidate `index` (see the file comment for the order).
  XiVec candidate_xi(int index) const {
    const auto [ix, iy, it] = grid_index(index);
    XiVec xi;
    xi << Scalar(ix - nt_half_) * params_.translation_step_m, Scalar(iy - nt_half_) * params_.translation_step_m,
        Scalar(it - nr_half_) * params_.rotation_step_rad, Scalar(0);
    return xi;
  }

  /// Eq. 18 with the scale: candidate position r'_j(xi) = (1 + ds) R(dtheta) q_j + r_0 + [dx, dy]
  /// of profile point j [m], and optionally Eq. 29 with the scale's column, dr'_j/dxi (2 x 4).
  /// Precondition: 0 <= j < point_count().
  Vec2 candidate_position_xy_m(const XiVec& xi, int j, Mat2Xi* dr_dxi = nullptr) const {
    return similarity(xi, q_[static_cast<std::size_t>(j)], r0_, dr_dxi);
  }

  /// The same transform applied to any point p_xy_m [m] carried rigidly with the profile, e.g. the
  /// current position past its last point (the position fix), and optionally dr'/dxi (2 x 4).
  Vec2 transformed_position_xy_m(const XiVec& xi, const Vec2& p_xy_m, Mat2Xi* dr_dxi = nullptr) const {
    return similarity(xi, Vec2(p_xy_m - r0_), r0_, dr_dxi);
  }

  /// Eqs. 19-21: reference field of profile point j in its candidate body frame,
  /// m_ref_b = (R3(dtheta) C_b_n,j)^T B_n(r'_j) [uT], and optionally its Jacobian d m_ref_b / d xi
  /// (3 x 4: map gradient through Eq. 29, plus the turn of the body frame with dtheta).
  MapLookupStatus reference_field_b(const XiVec& xi, int j, Vec3* m_ref_b_uT, Mat3Xi* dm_dxi = nullptr) const {
    const Mat3 R3 = rotation_about_up<Scalar>(xi[match::kDtheta]);
    return reference_field_b(R3, xi, j, m_ref_b_uT, dm_dxi, nullptr);
  }

  /// Eq. 26: the n-frame block H_j = dB_n/dxy(r'_j) dr'_j/dxi (3 x 4) of profile point j.
  MapLookupStatus eq26_block(const XiVec& xi, int j, Mat3Xi* H_j) const;

  /// Scores candidate `index`: its reference profile (Eqs. 18-21), both profiles differential,
  /// normalised DTW cost. `abandon_above`: early-abandon threshold on the score (+inf: none).
  CandidateScore<Scalar> score_candidate(int index, Workspace& ws,
                                         Scalar abandon_above = std::numeric_limits<Scalar>::infinity()) const;

  /// Scores candidates [begin, end) (clamped to the candidate range) on this thread. `shared`
  /// (may be null): the abandon threshold of the other pieces of the same search, read and lowered
  /// as this piece goes (the result does not depend on it, only the `abandoned` count).
  MatchSearchResult<Scalar> search(int begin, int end, Workspace& ws, SharedAbandonThreshold* shared = nullptr) const;

  /// Every candidate on this thread.
  MatchSearchResult<Scalar> search(Workspace& ws) const { return search(0, count_, ws); }

  /// Refines the search's best candidate (Gauss-Newton) and computes the fix's noise (Eqs. 23-29).
  MatchResult<Scalar> finish(const MatchSearchResult<Scalar>& s, Workspace& ws) const;

  /// Eq. 23 for D refined parameters: P = V diag(c) V^T with H^T H = V diag(lambda) V^T (ascending)
  /// and c_i = var0 / lambda_i, or the unobservable variance where lambda_i < min_information.
  /// Returns whether every direction is observable (and `usable`).
  template <int D>
  bool xi_covariance(const Eigen::Matrix<Scalar, D, D>& HtH, bool usable, Scalar var0, Eigen::Matrix<Scalar, D, D>* P,
                     Eigen::Matrix<Scalar, D, 1>* lambda) const;

  /// search() over every candidate, then finish().
  MatchResult<Scalar> match(Workspace& ws) const {
    if (status_ != MatchStatus::Ok) {
      MatchResult<Scalar> r;
      r.status = status_;
      return r;
    }
    return finish(search(ws), ws);
  }

  /// The refinement's objective at xi over the given profile points (indices into the profile, in
  /// order): cost = sum_j |d_obs,j - d_ref,j(xi)|^2 [uT^2], its Gauss-Newton normal matrix
  /// JtJ = sum J_j^T J_j and g = sum J_j^T e_j (J_j = d d_ref,j / d xi, e_j the residual), and the
  /// number of residual vectors. Returns false if a point's value or gradient cannot be looked up.
  bool gn_evaluate(const XiVec& xi, const int* points, int n_points, Workspace& ws, Scalar* cost, XiMat* JtJ, XiVec* g,
                   int* n_residuals) const;

  /// Applies a differential mode to in[0..n-1] (Vec3 values or 3 x 4 Jacobians), writing out[];
  /// returns the output length (n - 1 for Successive, else n).
  template <class T>
  static int differential(MagDifferentialMode mode, const T* in, int n, T* out);

 private:
  /// (1 + ds) R(dtheta) q + r0 + [dx, dy] and its Jacobian with respect to xi.
  static Vec2 similarity(const XiVec& xi, const Vec2& q, const Vec2& r0, Mat2Xi* dr_dxi);
  /// d R / d dtheta of the 2 x 2 rotation block, from R3 = rotation_about_up(dtheta).
  static Eigen::Matrix<Scalar, 2, 2> dR2_dtheta(const Mat3& R3) {
    const Scalar c = R3(0, 0), s = R3(1, 0);
    Eigen::Matrix<Scalar, 2, 2> D;
    D << -s, -c, c, -s;
    return D;
  }
  static Mat3 dR3_dtheta(const Mat3& R3) {
    Mat3 D = Mat3::Zero();
    D.template topLeftCorner<2, 2>() = dR2_dtheta(R3);
    return D;
  }

  MapLookupStatus reference_field_b(const Mat3& R3, const XiVec& xi, int j, Vec3* m_ref_b_uT, Mat3Xi* dm_dxi,
                                    const Mat3* dR3t_in) const;

  /// Cell-aligned scoring (file comment): the per-point data of rotation `it` into ws; the score
  /// of translation (ix, iy) from it; the prefilter's count for every candidate of row iy.
  void align_rotation(int it, Workspace& ws) const;
  CandidateScore<Scalar> score_aligned(int ix, int iy, Workspace& ws, Scalar abandon_above) const;
  /// score_aligned()'s first half: the reference fields of the points of translation (ix, iy) on
  /// the map into ws.ref_points (their profile indices into ws.used); false if more than
  /// max_invalid_ points leave it.
  /// With all_valid (the prefilter found every point on the map) the per-point test is skipped.
  bool gather_aligned(int ix, int iy, Workspace& ws, int* used, int* invalid, bool all_valid = false) const;
  /// Batched DTW: the pending candidates' DTW at once (a full batch) or one by one, into r.
  void flush_lanes(Workspace& ws, MatchSearchResult<Scalar>& r, const SharedAbandonThreshold* shared) const;
  /// The early-abandon threshold now: the range's running second-best, and the other pieces'
  /// bound if they share one (+inf without early abandon).
  Scalar abandon_threshold(const MatchSearchResult<Scalar>& r, const SharedAbandonThreshold* shared) const {
    if (!params_.early_abandon) return std::numeric_limits<Scalar>::infinity();
    return shared ? std::min(r.second_score, shared->template load<Scalar>()) : r.second_score;
  }
  void add_candidate(MatchSearchResult<Scalar>& r, int index, const CandidateScore<Scalar>& c) const;
  void prefilter_row(int iy, Workspace& ws) const;
  /// The differential profiles of the `used` points whose reference fields are in ws (into
  /// ws.ref_seq, ws.seq_length, and the DTW band; the observed one returned: the full one, or
  /// ws.obs_seq of the used points), then DTW.
  const Vec3* used_sequences(int used, int invalid, Workspace& ws, int* band) const;
  CandidateScore<Scalar> score_used(int used, int invalid, Workspace& ws, Scalar abandon_above) const;

  /// Gauss-Newton step delta = JtJ^-1 g (D parameters) by eigen-decomposition; false if JtJ is
  /// (numerically) singular or the step is not finite.
  template <int D>
  static bool solve_normal_equations(const Eigen::Matrix<Scalar, D, D>& JtJ, const Eigen::Matrix<Scalar, D, 1>& g,
                                     Eigen::Matrix<Scalar, D, 1>* delta);

  GridMapView<Scalar> map_{};
  MatchParams<Scalar> params_{};
  MatchStatus status_ = MatchStatus::InvalidInput;
  int k_ = 0;  ///< profile points
  Vec2 r0_ = Vec2::Zero();
  std::array<Vec2, PointCapacity> q_{};      ///< r_j - r_0 [m]
  std::array<Mat3, PointCapacity> C_n_b_{};  ///< (C_b_n,j)^T
  std::array<Vec3, PointCapacity> m_obs_{};  ///< observed body-frame field [uT]
  std::array<Vec3, PointCapacity> obs_full_{};  ///< differential observed sequence, all points
  int max_invalid_ = 0;  ///< points a candidate may lose to invalid cells
  double t_last_s_ = 0.0;
  Scalar translation_halfwidth_m_ = Scalar(0);
  Scalar rotation_halfwidth_rad_ = Scalar(0);
  struct GridIndex {
    int ix, iy, it;
  };
  /// Candidate `index` = (it * n_t + iy) * n_t + ix (the file comment's order).
  GridIndex grid_index(int index) const {
    const int per_theta = n_t_ * n_t_;
    const int it = index / per_theta;
    const int rem = index - it * per_theta;
    const int iy = rem / n_t_;
    return {rem - iy * n_t_, iy, it};
  }

  int nt_half_ = 0, nr_half_ = 0, n_t_ = 1, n_r_ = 1;
  int count_ = 0;
  bool aligned_ = false;    ///< cell-aligned scoring (file comment)
  int step_cells_ = 1;      ///< with it: the translation step in whole map cells
  std::array<Point, PointCapacity> staging_{};  ///< copy of a profile for the generic prepare()
};

// ---------------------------------------------------------------------------------------------
// MagMatcher's working members, defined out of the class body: not implicitly inline, so that the
// extern template declarations at the end of this header keep them out of every unit but one
// (docs/architecture.md, "Build").

template <class Scalar_, int PointCapacity>
auto MagMatcher<Scalar_, PointCapacity>::prepare(const GridMapView<Scalar>& map, const Point* points, int count,
                                                 const Mat2& P_xy_m2, Scalar heading_sigma_rad,
                                                 const MatchParams<Scalar>& params) -> MatchStatus {
  using std::ceil;
  using std::floor;
  using std::isfinite;
  using std::sqrt;
  map_ = map;
  params_ = params;
  k_ = 0;
  count_ = 0;
  status_ = MatchStatus::InvalidInput;
  if (!params.is_valid() || (count > 0 && points == nullptr)) return status_;
  if (count < params.min_points) return status_ = MatchStatus::ProfileTooShort;
  const int first = count > PointCapacity ? count - PointCapacity : 0;
  const int k = count - first;
  for (int j = 0; j < k; ++j) {
    const Point& pt = points[first + j];
    if (!pt.p_xy_m.allFinite() || !pt.C_b_n.allFinite() || !pt.m_b_uT.allFinite()) return status_;
  }
  r0_ = points[first].p_xy_m;
  for (int j = 0; j < k; ++j) {
    const Point& pt = points[first + j];
    q_[static_cast<std::size_t>(j)] = pt.p_xy_m - r0_;
    C_n_b_[static_cast<std::size_t>(j)] = pt.C_b_n.transpose();
    m_obs_[static_cast<std::size_t>(j)] = pt.m_b_uT;
  }
  t_last_s_ = points[count - 1].t_mid_s;
  k_ = k;
  differential(params_.differential, m_obs_.data(), k_, obs_full_.data());
  max_invalid_ = k_ - static_cast<int>(ceil(params_.min_valid_fraction * Scalar(k_) - Scalar(1e-6)));
  if (max_invalid_ < 0) max_invalid_ = 0;
  if (max_invalid_ > k_ - match::kMinUsablePoints) max_invalid_ = std::max(0, k_ - match::kMinUsablePoints);

  // Translation half-width from the largest eigenvalue of the position covariance.
  const Scalar a = P_xy_m2(0, 0), d = P_xy_m2(1, 1), b = Scalar(0.5) * (P_xy_m2(0, 1) + P_xy_m2(1, 0));
  const Scalar half_diff = Scalar(0.5) * (a - d);
  const Scalar lambda_max = Scalar(0.5) * (a + d) + sqrt(half_diff * half_diff + b * b);
  Scalar hw_t = params_.max_halfwidth_m;
  if (isfinite(lambda_max) && lambda_max >= Scalar(0)) hw_t = params_.k_sigma * sqrt(lambda_max);
  hw_t = std::min(std::max(hw_t, params_.min_halfwidth_m), params_.max_halfwidth_m);
  Scalar hw_r = params_.max_rotation_halfwidth_rad;
  if (isfinite(heading_sigma_rad) && heading_sigma_rad >= Scalar(0)) hw_r = params_.k_sigma * heading_sigma_rad;
  hw_r = std::min(std::max(hw_r, params_.min_rotation_halfwidth_rad), params_.max_rotation_halfwidth_rad);
  translation_halfwidth_m_ = hw_t;
  rotation_halfwidth_rad_ = hw_r;
  // Steps that fit in the half-width (a ratio within 1e-4 of an integer counts as that integer).
  const Scalar nt = floor(hw_t / params_.translation_step_m + Scalar(1e-4));
  const Scalar nr = floor(hw_r / params_.rotation_step_rad + Scalar(1e-4));
  if (!(nt < Scalar(1 << 14)) || !(nr < Scalar(1 << 14))) return status_;
  nt_half_ = static_cast<int>(nt);
  nr_half_ = static_cast<int>(nr);
  n_t_ = 2 * nt_half_ + 1;
  n_r_ = 2 * nr_half_ + 1;
  const std::int64_t total = std::int64_t(n_t_) * n_t_ * n_r_;
  if (total > kMaxCandidates) return status_;
  count_ = static_cast<int>(total);

  // Cell-aligned scoring (file comment): a step within 1e-3 cells of a whole number of cells over
  // the half-window, on a map whose lookups can succeed (2 x 2 cells at least).
  aligned_ = false;
  const GridGeometry<Scalar>& g = map_.geometry();
  if (params_.cell_aligned && map_.valid_data() != nullptr && map_.field_data() != nullptr && g.is_well_formed() &&
      g.nx >= 2 && g.ny >= 2) {
    const double ratio = static_cast<double>(params_.translation_step_m) / static_cast<double>(g.cell_m);
    const double m = std::round(ratio);
    if (m >= 1.0 && m <= 64.0 && std::abs(ratio - m) * (nt_half_ + 1) < 1e-3) {
      aligned_ = true;
      step_cells_ = static_cast<int>(m);
    }
  }
  return status_ = MatchStatus::Ok;
}

template <class Scalar_, int PointCapacity>
void MagMatcher<Scalar_, PointCapacity>::align_rotation(int it, Workspace& ws) const {
  using std::floor;
  using std::isfinite;
  // The rotation as candidate_xi() gives it; the first translation is -nt steps.
  const Mat3 R3 = rotation_about_up<Scalar>(Scalar(it - nr_half_) * params_.rotation_step_rad);
  const Mat3 R3t = R3.transpose();
  const Mat2 R2 = R3.template topLeftCorner<2, 2>();
  const GridGeometry<Scalar>& g = map_.geometry();
  const Scalar first = Scalar(nt_half_ * step_cells_);
  const Scalar origin[2] = {g.x0_m, g.y0_m};
  // Cells far off the map are clamped to a value still off it (nx, ny < 2^30 when both are >= 2).
  constexpr Scalar kFar = Scalar(1 << 30);
  for (int j = 0; j < k_; ++j) {
    const std::size_t sj = static_cast<std::size_t>(j);
    const Vec2 p = R2 * q_[sj] + r0_;
    std::int32_t cell[2];
    Scalar f[2];
    for (int a = 0; a < 2; ++a) {
      const Scalar u = (p[a] - origin[a]) / g.cell_m - first;
      Scalar c = floor(u), fr = u - c;
      // Within rounding of a centre line: on it (lookup()'s snapping, grid_coordinate()).
      const Scalar tol = detail::grid_coordinate_tolerance(p[a], origin[a], g.cell_m);
      if (fr <= tol) {
        fr = Scalar(0);
      } else if (fr >= Scalar(1) - tol) {
        c += Scalar(1);
        fr = Scalar(0);
      }
      if (!isfinite(u)) {
        c = -kFar;
        fr = Scalar(0);
      }
      cell[a] = static_cast<std::int32_t>(std::min(std::max(c, -kFar), kFar));
      f[a] = fr;
    }
    ws.al_cell_x[sj] = cell[0];
    ws.al_cell_y[sj] = cell[1];
    ws.al_corners[sj] = static_cast<std::uint8_t>((f[0] != Scalar(0) ? 1 : 0) | (f[1] != Scalar(0) ? 2 : 0));
    const Scalar wx0 = Scalar(1) - f[0], wx1 = f[0], wy0 = Scalar(1) - f[1], wy1 = f[1];
    ws.al_weights[sj] << wx0 * wy0, wx0 * wy1, wx1 * wy0, wx1 * wy1;
    ws.al_C_n_b_R3t[sj] = C_n_b_[sj] * R3t;
  }
}

template <class Scalar_, int PointCapacity>
auto MagMatcher<Scalar_, PointCapacity>::score_aligned(int ix, int iy, Workspace& ws,
                                                       Scalar abandon_above) const -> CandidateScore<Scalar> {
  int used = 0, invalid = 0;
  if (!gather_aligned(ix, iy, ws, &used, &invalid)) return {CandidateStatus::LeftMap, std::numeric_limits<Scalar>::infinity()};
  return score_used(used, invalid, ws, abandon_above);
}

template <class Scalar_, int PointCapacity>
bool MagMatcher<Scalar_, PointCapacity>::gather_aligned(int ix, int iy, Workspace& ws, int* used_out,
                                                        int* invalid_out, bool all_valid) const {
  const GridGeometry<Scalar>& g = map_.geometry();
  const std::uint8_t* valid = map_.valid_data();
  const Scalar* field = map_.field_data();
  const std::int32_t sx = ix * step_cells_, sy = iy * step_cells_;
  const std::ptrdiff_t nx = g.nx;
  int used = 0, invalid = 0;
  for (int j = 0; j < k_; ++j) {
    const std::size_t sj = static_cast<std::size_t>(j);
    const std::int32_t cx = ws.al_cell_x[sj] + sx, cy = ws.al_cell_y[sj] + sy;
    const int hx = ws.al_corners[sj] & 1, hy = ws.al_corners[sj] >> 1;
    const std::ptrdiff_t b = static_cast<std::ptrdiff_t>(cy) * nx + cx;
    const bool ok = all_valid || (cx >= 0 && cx + hx < g.nx && cy >= 0 && cy + hy < g.ny && valid[b] != 0 &&
                                  (!hx || valid[b + 1] != 0) && (!hy || valid[b + nx] != 0) &&
                                  (!(hx & hy) || valid[b + nx + 1] != 0));
    if (!ok) {
      if (++invalid > max_invalid_) return false;
      continue;
    }
    // Eq. 20 in lookup()'s order, corners of zero weight skipped (they may be NaN); Eq. 21.
    constexpr int kC = GridMapView<Scalar>::kFieldComponents;
    const Eigen::Matrix<Scalar, 4, 1>& w = ws.al_weights[sj];
    Vec3 B = w[0] * Eigen::Map<const Vec3>(field + kC * b);
    if (hy) B += w[1] * Eigen::Map<const Vec3>(field + kC * (b + nx));
    if (hx) B += w[2] * Eigen::Map<const Vec3>(field + kC * (b + 1));
    if (hx & hy) B += w[3] * Eigen::Map<const Vec3>(field + kC * (b + nx + 1));
    ws.ref_points[static_cast<std::size_t>(used)] = ws.al_C_n_b_R3t[sj] * B;
    ws.used[static_cast<std::size_t>(used)] = j;
    ++used;
  }
  *used_out = used;
  *invalid_out = invalid;
  return true;
}

template <class Scalar_, int PointCapacity>
void MagMatcher<Scalar_, PointCapacity>::prefilter_row(int iy, Workspace& ws) const {
  const GridGeometry<Scalar>& g = map_.geometry();
  const std::uint8_t* valid = map_.valid_data();
  const int n = n_t_, m = step_cells_;
  std::uint64_t* skip = ws.pf_skip.data();
  const int chunks = (n + 63) / 64;
  if (map_.corner_bits() != nullptr && m == 1) {
    // 64 translations at a time: per point, the bits of its corner plane over the chunk's cells
    // (one shifted word), added into bit-sliced counters; the skip mask is count > max_invalid_.
    constexpr int kB = detail::bits_for_count(PointCapacity);
    const int wpr = grid_corner_words_per_row(g.nx);
    const std::uint64_t* planes = map_.corner_bits();
    const auto over = [&](const std::uint64_t* c) {  // count > max_invalid_, bit-sliced
      std::uint64_t gt = 0, eq = ~std::uint64_t(0);
      for (int b = kB - 1; b >= 0; --b) {
        if ((max_invalid_ >> b) & 1) {
          eq &= c[b];
        } else {
          gt |= eq & c[b];
          eq &= ~c[b];
        }
      }
      return gt;
    };
    for (int q = 0; q < chunks; ++q) {
      // The chunk's translations: all of them over the allowance ends it (counts only grow).
      const int in_chunk = std::min(64, n - 64 * q);
      const std::uint64_t all = in_chunk == 64 ? ~std::uint64_t(0) : (std::uint64_t(1) << in_chunk) - 1;
      std::uint64_t c[kB] = {};
      bool done = false;
      for (int j = 0; j < k_ && !done; ++j) {
        const std::size_t sj = static_cast<std::size_t>(j);
        const std::int64_t cy = std::int64_t(ws.al_cell_y[sj]) + iy;
        std::uint64_t x = ~std::uint64_t(0);  // a row off the grid: every translation invalid here
        if (cy >= 0 && cy < g.ny) {
          const std::uint64_t* row = planes + (std::size_t(ws.al_corners[sj]) * std::size_t(g.ny) + std::size_t(cy)) * wpr;
          x = detail::row_bits(row, wpr, std::int64_t(ws.al_cell_x[sj]) + 64 * q);
        }
        for (int b = 0; b < kB; ++b) {  // every bit, without a branch: a zero carry adds nothing
          const std::uint64_t carry = c[b] & x;
          c[b] ^= x;
          x = carry;
        }
        if (j >= max_invalid_ && (j - max_invalid_) % 4 == 0) done = (over(c) & all) == all;
      }
      skip[q] = done ? ~std::uint64_t(0) : over(c);
      std::uint64_t any = 0;
      for (int b = 0; b < kB; ++b) any |= c[b];
      ws.pf_clean[static_cast<std::size_t>(q)] = done ? 0 : ~any;
    }
    return;
  }
  std::uint16_t* count = ws.pf_invalid.data();
  std::fill(count, count + n, std::uint16_t(0));
  for (int j = 0; j < k_; ++j) {
    const std::size_t sj = static_cast<std::size_t>(j);
    // score_aligned()'s test for every ix of the row: the corner cells cx = c0 + m ix (and
    // cx + 1 if it has weight) within the map, and valid.
    const int hx = ws.al_corners[sj] & 1, hy = ws.al_corners[sj] >> 1;
    const std::int64_t cy = std::int64_t(ws.al_cell_y[sj]) + std::int64_t(iy) * m;
    const std::int64_t c0 = ws.al_cell_x[sj];
    std::int64_t lo = c0 >= 0 ? 0 : (-c0 + m - 1) / m;                     // first ix with cx >= 0
    std::int64_t hi = c0 <= g.nx - 1 - hx ? (g.nx - 1 - hx - c0) / m : -1;  // last ix with cx + hx <= nx - 1
    if (cy < 0 || cy + hy > g.ny - 1) hi = -1;
    lo = std::min<std::int64_t>(lo, n);
    hi = std::min<std::int64_t>(hi, n - 1);
    if (hi < lo) {
      for (int ix = 0; ix < n; ++ix) ++count[ix];
      continue;
    }
    for (int ix = 0; ix < lo; ++ix) ++count[ix];
    for (int ix = static_cast<int>(hi) + 1; ix < n; ++ix) ++count[ix];
    const std::uint8_t* r0 = valid + cy * g.nx + c0;
    const std::uint8_t* r1 = r0 + g.nx;  // read only with hy (then row cy + 1 exists)
    const int l = static_cast<int>(lo), h = static_cast<int>(hi);
    const auto add = [&](auto invalid_at) {
      for (int ix = l; ix <= h; ++ix) count[ix] = static_cast<std::uint16_t>(count[ix] + invalid_at(std::int64_t(ix) * m));
    };
    if (hx && hy)
      add([&](std::int64_t c) { return (r0[c] == 0) | (r0[c + 1] == 0) | (r1[c] == 0) | (r1[c + 1] == 0); });
    else if (hx)
      add([&](std::int64_t c) { return (r0[c] == 0) | (r0[c + 1] == 0); });
    else if (hy)
      add([&](std::int64_t c) { return (r0[c] == 0) | (r1[c] == 0); });
    else
      add([&](std::int64_t c) { return int(r0[c] == 0); });
  }
  for (int q = 0; q < chunks; ++q) {
    std::uint64_t word = 0;
    std::uint64_t clean = 0;
    for (int t = 0; t < 64 && 64 * q + t < n; ++t) {
      word |= std::uint64_t(count[64 * q + t] > max_invalid_) << t;
      clean |= std::uint64_t(count[64 * q + t] == 0) << t;
    }
    skip[q] = word;
    ws.pf_clean[static_cast<std::size_t>(q)] = clean;
  }
}

template <class Scalar_, int PointCapacity>
auto MagMatcher<Scalar_, PointCapacity>::eq26_block(const XiVec& xi, int j, Mat3Xi* H_j) const -> MapLookupStatus {
  Mat2Xi dr_dxi;
  const Vec2 r = candidate_position_xy_m(xi, j, &dr_dxi);
  Vec3 B;
  Mat32 G;
  const MapLookupStatus s = map_.lookup(r, &B, &G);
  if (s == MapLookupStatus::Ok) *H_j = G * dr_dxi;
  return s;
}

template <class Scalar_, int PointCapacity>
auto MagMatcher<Scalar_, PointCapacity>::score_candidate(int index, Workspace& ws,
                                                         Scalar abandon_above) const -> CandidateScore<Scalar> {
  CandidateScore<Scalar> out;
  if (status_ != MatchStatus::Ok || index < 0 || index >= count_) return out;
  if (aligned_) {
    const GridIndex gi = grid_index(index);
    align_rotation(gi.it, ws);
    return score_aligned(gi.ix, gi.iy, ws, abandon_above);
  }
  // The reference: a map lookup at every point's candidate position (Eqs. 18-21).
  const XiVec xi = candidate_xi(index);  // ds = 0
  const Mat3 R3 = rotation_about_up<Scalar>(xi[match::kDtheta]);
  const Mat3 R3t = R3.transpose();
  const Eigen::Matrix<Scalar, 2, 2> R2 = R3.template topLeftCorner<2, 2>();
  const Vec2 offset = r0_ + xi.template head<2>();
  int used = 0, invalid = 0;
  for (int j = 0; j < k_; ++j) {
    const std::size_t sj = static_cast<std::size_t>(j);
    const Vec2 r = R2 * q_[sj] + offset;
    Vec3 B;
    if (map_.lookup(r, &B) != MapLookupStatus::Ok) {
      if (++invalid > max_invalid_) {
        out.status = CandidateStatus::LeftMap;
        return out;
      }
      continue;
    }
    ws.ref_points[static_cast<std::size_t>(used)] = C_n_b_[sj] * (R3t * B);
    ws.used[static_cast<std::size_t>(used)] = j;
    ++used;
  }
  return score_used(used, invalid, ws, abandon_above);
}

template <class Scalar_, int PointCapacity>
auto MagMatcher<Scalar_, PointCapacity>::used_sequences(int used, int invalid, Workspace& ws, int* band) const
    -> const Vec3* {
  using std::ceil;
  const Vec3* obs = obs_full_.data();
  if (invalid > 0) {  // the observed sequence of the points on the map only
    for (int u = 0; u < used; ++u)
      ws.obs_points[static_cast<std::size_t>(u)] = m_obs_[static_cast<std::size_t>(ws.used[static_cast<std::size_t>(u)])];
    differential(params_.differential, ws.obs_points.data(), used, ws.obs_seq.data());
    obs = ws.obs_seq.data();
  }
  ws.seq_length = differential(params_.differential, ws.ref_points.data(), used, ws.ref_seq.data());
  *band = static_cast<int>(ceil(params_.dtw_band_fraction * Scalar(ws.seq_length)));
  return obs;
}

template <class Scalar_, int PointCapacity>
auto MagMatcher<Scalar_, PointCapacity>::score_used(int used, int invalid, Workspace& ws,
                                                    Scalar abandon_above) const -> CandidateScore<Scalar> {
  CandidateScore<Scalar> out;
  if (used < match::kMinUsablePoints) {
    out.status = CandidateStatus::LeftMap;
    return out;
  }
  int band = 0;
  const Vec3* obs = used_sequences(used, invalid, ws, &band);
  const int n = ws.seq_length;
  const DtwResult<Scalar> d = dtw(obs, n, ws.ref_seq.data(), n, band, ws.dtw, abandon_above);
  out.status = d.abandoned ? CandidateStatus::Abandoned : CandidateStatus::Scored;
  out.score = d.cost;
  return out;
}

template <class Scalar_, int PointCapacity>
void MagMatcher<Scalar_, PointCapacity>::add_candidate(MatchSearchResult<Scalar>& r, int index,
                                                       const CandidateScore<Scalar>& c) const {
  switch (c.status) {
    case CandidateStatus::Scored:
      ++r.evaluated;
      add_scored_candidate(r, index, c.score);
      break;
    case CandidateStatus::Abandoned:
      ++r.evaluated;
      ++r.abandoned;
      break;
    case CandidateStatus::LeftMap:
      ++r.skipped;
      break;
    case CandidateStatus::BadIndex:
      break;
  }
}

template <class Scalar_, int PointCapacity>
void MagMatcher<Scalar_, PointCapacity>::flush_lanes(Workspace& ws, MatchSearchResult<Scalar>& r,
                                                    const SharedAbandonThreshold* shared) const {
  const int m = ws.lane_count;
  ws.lane_count = 0;
  if (m == 0) return;
  if (m == kMatchLanes) {
    // A full batch at once, against the running second-best before it.
    std::array<DtwResult<Scalar>, kMatchLanes> d;
    dtw_lanes(abandon_threshold(r, shared), ws.dtw_lanes, d.data());
    for (int l = 0; l < m; ++l)
      add_candidate(r, ws.lane_index[static_cast<std::size_t>(l)],
                    {d[static_cast<std::size_t>(l)].abandoned ? CandidateStatus::Abandoned : CandidateStatus::Scored,
                     d[static_cast<std::size_t>(l)].cost});
    return;
  }
  // A partial batch (the end of the range): one candidate at a time, as without batching.
  for (int l = 0; l < m; ++l) {
    ws.dtw_lanes.get_lane(l, ws.obs_seq.data(), ws.ref_seq.data());
    const int n = ws.dtw_lanes.n[static_cast<std::size_t>(l)];
    const DtwResult<Scalar> d = dtw(ws.obs_seq.data(), n, ws.ref_seq.data(), n, ws.dtw_lanes.band[static_cast<std::size_t>(l)],
                                    ws.dtw, abandon_threshold(r, shared));
    add_candidate(r, ws.lane_index[static_cast<std::size_t>(l)],
                  {d.abandoned ? CandidateStatus::Abandoned : CandidateStatus::Scored, d.cost});
  }
}

template <class Scalar_, int PointCapacity>
auto MagMatcher<Scalar_, PointCapacity>::search(int begin, int end, Workspace& ws,
                                                SharedAbandonThreshold* shared) const -> MatchSearchResult<Scalar> {
  MatchSearchResult<Scalar> r;
  Scalar published = std::numeric_limits<Scalar>::infinity();
  // This piece's second-best to the other pieces, when it has improved.
  const auto publish = [&] {
    if (shared && r.second_score < published) {
      published = r.second_score;
      shared->lower_to(published);
    }
  };
  if (status_ != MatchStatus::Ok) return r;
  begin = std::max(begin, 0);
  end = std::min(end, count_);
  const bool prefilter = prefilter_active();
  const bool batched = aligned_ && params_.batched_dtw;
  ws.lane_count = 0;
  int row = -1, theta = -1;  // the translation row (it * n_t + iy) and rotation whose data ws holds
  for (int i = begin; i < end; ++i) {
    const Scalar threshold = abandon_threshold(r, shared);
    CandidateScore<Scalar> c;
    if (aligned_) {
      const int row_i = i / n_t_, it = row_i / n_t_, iy = row_i - it * n_t_, ix = i - row_i * n_t_;
      if (it != theta) {
        align_rotation(it, ws);
        theta = it;
      }
      if (prefilter && row_i != row) {
        prefilter_row(iy, ws);
        row = row_i;
      }
      if (prefilter) {
        // Skipped by the prefilter: this translation and the ones after it in the row up to the
        // next that is not (at most to the end of the range).
        const std::uint64_t w = ws.pf_skip[static_cast<std::size_t>(ix >> 6)] >> (ix & 63);
        if (w & 1u) {
          const int run = (~w) != 0 ? detail::lowest_set_bit(~w) : 64 - (ix & 63);
          const int stop = std::min({ix + run, n_t_, ix + (end - i)});
          r.skipped += stop - ix;
          i += stop - ix - 1;
          continue;
        }
      }
      int used = 0, invalid = 0;
      const bool all_valid = prefilter && ((ws.pf_clean[static_cast<std::size_t>(ix >> 6)] >> (ix & 63)) & 1u) != 0;
      if (!gather_aligned(ix, iy, ws, &used, &invalid, all_valid)) {
        ++r.skipped;
        continue;
      }
      if (batched && used >= match::kMinUsablePoints) {
        // Pending: its pair of sequences joins the batch (the abandon order does not change the
        // result: an abandoned candidate is above the second-best at any time of the search).
        int band = 0;
        const Vec3* obs = used_sequences(used, invalid, ws, &band);
        ws.dtw_lanes.set_lane(ws.lane_count, obs, ws.ref_seq.data(), ws.seq_length, band);
        ws.lane_index[static_cast<std::size_t>(ws.lane_count++)] = i;
        if (ws.lane_count == kMatchLanes) {
          flush_lanes(ws, r, shared);
          publish();
        }
        continue;
      }
      c = score_used(used, invalid, ws, threshold);
    } else {
      c = score_candidate(i, ws, threshold);
    }
    add_candidate(r, i, c);
    publish();
  }
  flush_lanes(ws, r, shared);
  return r;
}

template <class Scalar_, int PointCapacity>
auto MagMatcher<Scalar_, PointCapacity>::finish(const MatchSearchResult<Scalar>& s,
                                                Workspace& ws) const -> MatchResult<Scalar> {
  using std::abs;
  using std::max;
  using std::sqrt;
  MatchResult<Scalar> res;
  res.status = status_;
  res.candidate_count = count_;
  res.translation_halfwidth_m = translation_halfwidth_m_;
  res.rotation_halfwidth_rad = rotation_halfwidth_rad_;
  res.candidates_evaluated = s.evaluated;
  res.candidates_skipped = s.skipped;
  res.candidates_abandoned = s.abandoned;
  res.best_index = s.best_index;
  res.best_score = s.best_score;
  res.second_score = s.second_score;
  if (status_ != MatchStatus::Ok) return res;
  if (s.best_index < 0 || s.best_index >= count_) {
    res.status = MatchStatus::NoValidCandidate;
    return res;
  }
  res.t_last_s = t_last_s_;
  XiVec xi = candidate_xi(s.best_index);
  res.xi_grid = xi;
  res.at_translation_edge = on_translation_edge(s.best_index);

  // Points of the refinement: those whose value and gradient can be looked up at the start.
  std::array<int, PointCapacity> used_points{};
  int n_used = 0;
  for (int j = 0; j < k_; ++j) {
    Vec3 m;
    Mat3Xi J;
    if (reference_field_b(xi, j, &m, &J) == MapLookupStatus::Ok) used_points[static_cast<std::size_t>(n_used++)] = j;
  }

  Scalar cost = Scalar(0);
  int n_res = 0;
  XiMat JtJ;
  XiVec g;
  bool have_problem = n_used >= match::kMinUsablePoints &&
                      gn_evaluate(xi, used_points.data(), n_used, ws, &cost, &JtJ, &g, &n_res);
  if (have_problem) {
    res.rms_before_uT = sqrt(cost / Scalar(n_res));
    for (int it = 0; it < params_.gn_max_iterations; ++it) {
      XiVec delta = XiVec::Zero();
      if (params_.refine_scale) {
        if (!solve_normal_equations<match::kXiDim>(JtJ, g, &delta)) break;
      } else {
        Vec3 d3;
        if (!solve_normal_equations<3>(JtJ.template topLeftCorner<3, 3>(), g.template head<3>(), &d3)) break;
        delta.template head<3>() = d3;
      }
      const XiVec xi_new = xi + delta;
      if (!(abs(xi_new[match::kDs]) <= params_.max_scale_change)) break;
      Scalar cost_new = Scalar(0);
      int n_new = 0;
      XiMat JtJ_new;
      XiVec g_new;
      if (!gn_evaluate(xi_new, used_points.data(), n_used, ws, &cost_new, &JtJ_new, &g_new, &n_new)) break;
      if (!(cost_new <= cost)) break;
      xi = xi_new;
      cost = cost_new;
      JtJ = JtJ_new;
      g = g_new;
      n_res = n_new;
      ++res.gn_iterations;
      if (delta.template head<2>().norm() < params_.gn_step_tol_m && abs(delta[match::kDtheta]) < params_.gn_step_tol_rad &&
          abs(delta[match::kDs]) < params_.gn_step_tol_rad)
        break;
    }
  }
  res.xi = xi;
  Mat2Xi A_last;
  res.p_last_xy_m = candidate_position_xy_m(xi, k_ - 1, &A_last);
  res.p_first_xy_m = candidate_position_xy_m(xi, 0);

  // Noise (Eqs. 23-26).
  XiMat HtH = XiMat::Zero();
  int n_h = 0;
  for (int u = 0; u < n_used; ++u) {
    Mat3Xi Hj;
    if (eq26_block(xi, used_points[static_cast<std::size_t>(u)], &Hj) != MapLookupStatus::Ok) continue;
    HtH.noalias() += Hj.transpose() * Hj;
    ++n_h;
  }
  res.residual_count = have_problem ? n_res : 0;
  res.sigma0_raw_uT = have_problem ? sqrt(cost / Scalar(n_res)) : Scalar(0);
  res.sigma0_uT = max(res.sigma0_raw_uT, params_.sigma0_floor_uT);
  const Scalar var0 = res.sigma0_uT * res.sigma0_uT;
  // Eq. 23 on the refined parameters: all four, or [dx, dy, dtheta] with ds known (variance 0).
  bool observable = false;
  res.information_eigenvalues.setZero();
  res.P_xi.setZero();
  if (params_.refine_scale) {
    observable = xi_covariance<match::kXiDim>(HtH, n_h > 0 && have_problem, var0, &res.P_xi,
                                              &res.information_eigenvalues);
  } else {
    Mat3 P3;
    Vec3 l3;
    observable = xi_covariance<3>(HtH.template topLeftCorner<3, 3>(), n_h > 0 && have_problem, var0, &P3, &l3);
    res.P_xi.template topLeftCorner<3, 3>() = P3;
    res.information_eigenvalues.template head<3>() = l3;
  }
  const int dim = params_.refine_scale ? match::kXiDim : 3;
  const Scalar l_min = res.information_eigenvalues[0], l_max = res.information_eigenvalues[dim - 1];
  res.condition_number = l_min > Scalar(0) ? l_max / l_min : std::numeric_limits<Scalar>::infinity();
  res.R_xy_m2 = res.P_xi.template topLeftCorner<2, 2>();
  res.R_last_xy_m2 = A_last * res.P_xi * A_last.transpose();
  res.R_last_xy_m2 = (Scalar(0.5) * (res.R_last_xy_m2 + res.R_last_xy_m2.transpose())).eval();
  res.status = observable ? MatchStatus::Ok : MatchStatus::NotObservable;
  return res;
}

template <class Scalar_, int PointCapacity>
template <int D>
bool MagMatcher<Scalar_, PointCapacity>::xi_covariance(const Eigen::Matrix<Scalar, D, D>& HtH, bool usable, Scalar var0,
                                                       Eigen::Matrix<Scalar, D, D>* P,
                                                       Eigen::Matrix<Scalar, D, 1>* lambda) const {
  using MatD = Eigen::Matrix<Scalar, D, D>;
  lambda->setZero();
  MatD V = MatD::Identity();
  bool observable = false;
  if (usable && HtH.allFinite()) {
    const Eigen::SelfAdjointEigenSolver<MatD> es(HtH);
    if (es.info() == Eigen::Success) {
      *lambda = es.eigenvalues();
      V = es.eigenvectors();
      observable = (*lambda)[0] >= params_.min_information;
    }
  }
  const Scalar unobservable = std::max(params_.unobservable_variance, var0 / params_.min_information);
  Eigen::Matrix<Scalar, D, 1> c;
  for (int i = 0; i < D; ++i) c[i] = (usable && (*lambda)[i] >= params_.min_information) ? var0 / (*lambda)[i] : unobservable;
  *P = V * c.asDiagonal() * V.transpose();
  *P = (Scalar(0.5) * (*P + P->transpose())).eval();
  return observable;
}

template <class Scalar_, int PointCapacity>
bool MagMatcher<Scalar_, PointCapacity>::gn_evaluate(const XiVec& xi, const int* points, int n_points, Workspace& ws,
                                                     Scalar* cost, XiMat* JtJ, XiVec* g, int* n_residuals) const {
  const Mat3 R3 = rotation_about_up<Scalar>(xi[match::kDtheta]);
  const Mat3 dR3t = dR3_dtheta(R3).transpose();
  for (int u = 0; u < n_points; ++u) {
    const int j = points[u];
    const std::size_t su = static_cast<std::size_t>(u);
    if (reference_field_b(R3, xi, j, &ws.ref_points[su], &ws.ref_jac[su], &dR3t) != MapLookupStatus::Ok) return false;
    ws.obs_points[su] = m_obs_[static_cast<std::size_t>(j)];
  }
  const int n = differential(params_.differential, ws.obs_points.data(), n_points, ws.obs_seq.data());
  differential(params_.differential, ws.ref_points.data(), n_points, ws.ref_seq.data());
  differential(params_.differential, ws.ref_jac.data(), n_points, ws.seq_jac.data());
  Scalar c = Scalar(0);
  XiMat A = XiMat::Zero();
  XiVec b = XiVec::Zero();
  for (int i = 0; i < n; ++i) {
    const std::size_t si = static_cast<std::size_t>(i);
    const Vec3 e = ws.obs_seq[si] - ws.ref_seq[si];
    const Mat3Xi& J = ws.seq_jac[si];
    c += e.squaredNorm();
    A.noalias() += J.transpose() * J;
    b.noalias() += J.transpose() * e;
  }
  *cost = c;
  *JtJ = A;
  *g = b;
  *n_residuals = n;
  return true;
}

template <class Scalar_, int PointCapacity>
template <class T>
int MagMatcher<Scalar_, PointCapacity>::differential(MagDifferentialMode mode, const T* in, int n, T* out) {
  switch (mode) {
    case MagDifferentialMode::Successive:
      for (int i = 1; i < n; ++i) out[i - 1] = in[i] - in[i - 1];
      return n > 0 ? n - 1 : 0;
    case MagDifferentialMode::MeanRemoved: {
      T mean = T::Zero();
      for (int i = 0; i < n; ++i) mean += in[i];
      if (n > 0) mean /= Scalar(n);
      for (int i = 0; i < n; ++i) out[i] = in[i] - mean;
      return n;
    }
    case MagDifferentialMode::None:
      break;
  }
  for (int i = 0; i < n; ++i) out[i] = in[i];
  return n;
}

template <class Scalar_, int PointCapacity>
auto MagMatcher<Scalar_, PointCapacity>::similarity(const XiVec& xi, const Vec2& q, const Vec2& r0,
                                                    Mat2Xi* dr_dxi) -> Vec2 {
  const Mat3 R3 = rotation_about_up<Scalar>(xi[match::kDtheta]);
  const Scalar k = Scalar(1) + xi[match::kDs];
  if (dr_dxi != nullptr) {
    dr_dxi->template leftCols<2>().setIdentity();
    dr_dxi->col(match::kDtheta) = k * (dR2_dtheta(R3) * q);
    dr_dxi->col(match::kDs) = R3.template topLeftCorner<2, 2>() * q;
  }
  return k * (R3.template topLeftCorner<2, 2>() * q) + r0 + xi.template head<2>();
}

template <class Scalar_, int PointCapacity>
auto MagMatcher<Scalar_, PointCapacity>::reference_field_b(const Mat3& R3, const XiVec& xi, int j, Vec3* m_ref_b_uT,
                                                           Mat3Xi* dm_dxi,
                                                           const Mat3* dR3t_in) const -> MapLookupStatus {
  const std::size_t sj = static_cast<std::size_t>(j);
  const Vec2& q = q_[sj];
  const Scalar k = Scalar(1) + xi[match::kDs];
  const Vec2 Rq = R3.template topLeftCorner<2, 2>() * q;
  const Vec2 r = k * Rq + r0_ + xi.template head<2>();
  const Mat3 R3t = R3.transpose();
  const Mat3& Cnb = C_n_b_[sj];
  Vec3 B;
  if (dm_dxi == nullptr) {
    const MapLookupStatus s = map_.lookup(r, &B);
    if (s == MapLookupStatus::Ok) *m_ref_b_uT = Cnb * (R3t * B);
    return s;
  }
  Mat32 G;
  const MapLookupStatus s = map_.lookup(r, &B, &G);
  if (s != MapLookupStatus::Ok) return s;
  const Mat3 dR3t = dR3t_in != nullptr ? *dR3t_in : Mat3(dR3_dtheta(R3).transpose());
  const Vec2 dr_dtheta = k * (dR2_dtheta(R3) * q);  // Eq. 29, third column (scaled)
  const Mat3 CR = Cnb * R3t;
  *m_ref_b_uT = CR * B;
  dm_dxi->template leftCols<2>() = CR * G;
  dm_dxi->col(match::kDtheta) = Cnb * (dR3t * B) + CR * (G * dr_dtheta);
  dm_dxi->col(match::kDs) = CR * (G * Rq);
  return MapLookupStatus::Ok;
}

template <class Scalar_, int PointCapacity>
template <int D>
bool MagMatcher<Scalar_, PointCapacity>::solve_normal_equations(
    const Eigen::Matrix<Scalar, D, D>& JtJ, const Eigen::Matrix<Scalar, D, 1>& g, Eigen::Matrix<Scalar, D, 1>* delta) {
  using VecD = Eigen::Matrix<Scalar, D, 1>;
  if (!JtJ.allFinite() || !g.allFinite()) return false;
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix<Scalar, D, D>> es(JtJ);
  if (es.info() != Eigen::Success) return false;
  const VecD lambda = es.eigenvalues();
  const Scalar tiny = Scalar(1e3) * std::numeric_limits<Scalar>::epsilon() * lambda[D - 1];
  if (!(lambda[D - 1] > Scalar(0)) || !(lambda[0] > tiny)) return false;
  const VecD v = es.eigenvectors().transpose() * g;
  *delta = es.eigenvectors() * v.cwiseQuotient(lambda);
  return delta->allFinite();
}

// Compiled once in this project's own build (docs/architecture.md, "Build").
#ifdef MFM_EXTERN_TEMPLATES
extern template class MagMatcher<float>;
extern template class MagMatcher<double>;
#endif

}  // namespace mfm
