#pragma once
/// @file particle_filter.hpp
/// A particle filter over the start (wave 2, 3/6): where the walk began and how its PDR frame is
/// turned, found by the field along the walk. For a HypothesisBank's position seeding
/// (hypothesis_bank.hpp, `SeedAcquisition::Particles`): it replaces the one-shot search of the
/// scout's first profile by a sequential weighting of many poses, each following the scout's PDR,
/// so that a wrong place cannot snap to its own best local fit at every attempt (the limit of the
/// tile seeds, docs/matching.md).
///
/// A particle is (p, dpsi, s, b): the position of the walk now [m], the turn of the scout's PDR
/// (odometry) frame onto the navigation frame [rad], the step scale, and the body-frame offset b
/// between the raw field and the map's (the phone's hard iron that its calibration left, and the
/// map's offset for this phone) [uT]. Per profile point k of the scout (mag_profile.hpp: 0.3 m
/// bins of the raw body-frame field m_k with the PDR attitude C_b_n,k and the mean PDR position
/// q_k, Eq. 17):
///   move:     p += s R(dpsi) (q_k - q_{k-1}) + w_p,  dpsi += w_psi,  s += w_s   (w ~ sqrt(walked))
///   predict:  m^_k = C_b_n,k^T R3(dpsi)^T B_n(p)          (Eqs. 20-21: the map in the body frame)
///   weigh:    nu = m_k - m^_k - b,  log w += -1/2 min(|nu|^2 / S, chi2_cap),  S = P_b + sigma^2
///   offset:   b += (P_b / S) nu (robust: nu scaled to the cap),  P_b = P_b sigma^2 / S + q walked
/// b is the linear part of a Rao-Blackwellised filter: its Kalman gain and variance are the same
/// for every particle (H = I), so one P_b is kept. The offset makes the weighting bias-free as the
/// matcher's differential profile is (Eq. 19): nothing of the absolute field level is trusted, and
/// its random walk lets a slowly varying offset (a map of another phone) pass. A particle off the
/// map's valid cells costs off_map_chi2 per point (the walkable prior). Systematic resampling when
/// the effective sample size drops below resample_ess_fraction.
///
/// Start: particles on the valid cells within k_sigma of the start position (every cell of the map
/// for a start anywhere), evenly over the cells and over the circle of turns; the start's
/// Gaussian and the compass (dpsi about 0 with its sigma, its term capped at compass_chi2_cap: an
/// indoor compass is off by more than its sigma often enough) weigh them.
///
/// Converged: the weight within converged_radius_m of the weighted mean is at least
/// converged_weight, and the turns about their mean within converged_turn_rad hold as much.
///
/// Core header: fixed-size storage (large: allocate once), no allocation, exceptions, I/O or
/// threads; deterministic (its own generator: the same input gives the same output on any
/// compiler).

#include <Eigen/Core>
#include <array>
#include <cmath>
#include <cstdint>
#include <limits>

#include "mfm/frames.hpp"
#include "mfm/grid_map.hpp"
#include "mfm/types.hpp"

namespace mfm {

template <class Scalar_>
struct ParticleParams {
  using Scalar = Scalar_;
  int particles = 16384;                      ///< at most the filter's capacity
  /// Once tracking (set_tracking()), the particles are resampled down to this many.
  int tracking_particles = 4096;
  Scalar k_sigma = Scalar(3);                 ///< particles within this many sigma of the start
  Scalar field_sigma_uT = Scalar(1.5);        ///< a profile point's noise per component (map + sensor; chosen on fold rep 01)
  Scalar offset_sigma_uT = Scalar(50);        ///< prior of the body-frame offset b
  Scalar offset_walk_uT = Scalar(0.3);        ///< its random walk per sqrt(m) walked
  Scalar chi2_cap = Scalar(16);               ///< one point's chi-square at most (robust)
  Scalar off_map_chi2 = Scalar(9);            ///< a point off the valid cells counts as this
  Scalar position_walk_m = Scalar(0.1);       ///< position noise per sqrt(m) walked
  Scalar turn_walk_rad = Scalar(1) * kDegToRad<Scalar>;  ///< turn noise per sqrt(m) walked
  Scalar scale_sigma = Scalar(0.1);           ///< step scale prior about 1
  Scalar scale_walk = Scalar(0.005);          ///< its noise per sqrt(m) walked
  Scalar scale_min = Scalar(0.6), scale_max = Scalar(1.4);
  Scalar compass_chi2_cap = Scalar(9);        ///< the compass's term at most (robust)
  Scalar resample_ess_fraction = Scalar(0.5);
  Scalar converged_radius_m = Scalar(2);
  Scalar converged_turn_rad = Scalar(15) * kDegToRad<Scalar>;
  Scalar converged_weight = Scalar(0.9);
  /// Lost and found (augmented MCL): the mean likelihood of the points averaged fast and slow;
  /// when the fast average drops below the slow one, a share 1 - fast / slow (at most
  /// max_inject) of the particles is re-drawn at resampling within inject_radius_m of the mean
  /// on valid cells, turned within inject_turn_rad of the mean. fast_rate 0: never.
  Scalar slow_rate = Scalar(0.01);
  Scalar fast_rate = Scalar(0.1);
  Scalar max_inject = Scalar(0.1);
  Scalar inject_radius_m = Scalar(10);
  Scalar inject_turn_rad = Scalar(45) * kDegToRad<Scalar>;
  Scalar min_walk_m = Scalar(15);             ///< no convergence before this much walking (chosen on fold rep 01)
  std::uint64_t seed = 0x6d666d5f70666e31ULL;  ///< the generator's seed

  const char* invalid_reason() const {
    const auto pos = [](Scalar v) { return v > Scalar(0) && std::isfinite(v); };
    const auto nonneg = [](Scalar v) { return v >= Scalar(0) && std::isfinite(v); };
    if (particles < 16 || tracking_particles < 16 || tracking_particles > particles)
      return "particles must be >= 16, tracking_particles in [16, particles]";
    if (!pos(k_sigma) || !pos(field_sigma_uT) || !pos(offset_sigma_uT) || !pos(chi2_cap) || !pos(converged_radius_m) ||
        !pos(converged_turn_rad))
      return "particle sigmas, caps and convergence radii must be > 0";
    if (!nonneg(offset_walk_uT) || !nonneg(off_map_chi2) || !nonneg(position_walk_m) || !nonneg(turn_walk_rad) ||
        !nonneg(scale_sigma) || !nonneg(scale_walk) || !nonneg(compass_chi2_cap) || !nonneg(min_walk_m))
      return "particle noises and costs must be >= 0";
    if (!(scale_min > Scalar(0) && scale_min <= Scalar(1) && scale_max >= Scalar(1)) || !std::isfinite(scale_max))
      return "particle scale limits must hold 1";
    if (!(resample_ess_fraction > Scalar(0) && resample_ess_fraction <= Scalar(1)))
      return "resample_ess_fraction must be in (0, 1]";
    if (!(converged_weight > Scalar(0) && converged_weight <= Scalar(1))) return "converged_weight must be in (0, 1]";
    return nullptr;
  }
};

/// The filter's summary: weighted mean and spread of the particles.
template <class Scalar_>
struct ParticleEstimate {
  using Scalar = Scalar_;
  Vec2<Scalar> p_xy_m = Vec2<Scalar>::Zero();  ///< weighted mean position now [m]
  Eigen::Matrix<Scalar, 2, 2> P_xy_m2 = Eigen::Matrix<Scalar, 2, 2>::Zero();  ///< weighted spread
  Scalar turn_rad = Scalar(0);        ///< circular mean of the turns
  Scalar turn_sigma_rad = kPi<Scalar>;  ///< circular spread (sqrt(-2 ln R))
  Scalar scale = Scalar(1);           ///< weighted mean step scale
  Scalar ess = Scalar(0);             ///< effective sample size
  Scalar weight_near = Scalar(0);     ///< weight within converged_radius_m of the mean
  int clusters = 0;                   ///< groups of particles (3 m apart) holding >= 1 % of the weight
  bool converged = false;
};

template <class Scalar_, int MaxParticles = 16384>
class MagParticleFilter {
 public:
  using Scalar = Scalar_;
  using Vec2 = mfm::Vec2<Scalar>;
  using Vec3 = mfm::Vec3<Scalar>;
  using Mat2 = Eigen::Matrix<Scalar, 2, 2>;
  using Mat3 = mfm::Mat3<Scalar>;
  using Estimate = ParticleEstimate<Scalar>;
  static constexpr int kMaxParticles = MaxParticles;
  static constexpr int kMaxClusters = 16;
  static constexpr Scalar kClusterRadiusM = Scalar(3);

  /// Particles over the start: within params.k_sigma of `start_xy_m` (sigma_m) on the map's
  /// valid cells; turns over the circle, weighed by the compass (compass_sigma_rad about 0; pi or
  /// more: none). is_valid() false if the parameters are invalid or no valid cell is there.
  MagParticleFilter(const ParticleParams<Scalar>& params, const GridMapView<Scalar>& map, const Vec2& start_xy_m,
                    Scalar sigma_m, Scalar compass_sigma_rad)
      : pp_(params), map_(map), rng_(params.seed) {
    invalid_reason_ = params.invalid_reason();
    if (!invalid_reason_ && !(params.slow_rate > Scalar(0) && params.slow_rate <= Scalar(1) && params.fast_rate >= Scalar(0) &&
                              params.fast_rate <= Scalar(1) && params.max_inject >= Scalar(0) && params.max_inject <= Scalar(1) &&
                              params.inject_radius_m > Scalar(0) && params.inject_turn_rad >= Scalar(0)))
      invalid_reason_ = "particle lost-and-found rates must be in (0, 1], the radius > 0";
    if (!invalid_reason_ && params.particles > MaxParticles) invalid_reason_ = "more particles than the filter holds";
    if (!invalid_reason_ && (!start_xy_m.allFinite() || !(sigma_m > Scalar(0)) || !std::isfinite(sigma_m)))
      invalid_reason_ = "the start must be finite, its sigma > 0";
    if (invalid_reason_) return;
    const GridGeometry<Scalar>& g = map.geometry();
    const Scalar radius = params.k_sigma * sigma_m;
    // The area's cell range, clamped to the grid before the conversion (a huge sigma stays in range).
    const auto cell_index = [](Scalar u, int n) {
      return static_cast<int>(std::min(Scalar(n - 1), std::max(Scalar(0), u)));
    };
    const int ix_lo = cell_index(std::floor((start_xy_m.x() - radius - g.x0_m) / g.cell_m), g.nx);
    const int ix_hi = cell_index(std::ceil((start_xy_m.x() + radius - g.x0_m) / g.cell_m), g.nx);
    const int iy_lo = cell_index(std::floor((start_xy_m.y() - radius - g.y0_m) / g.cell_m), g.ny);
    const int iy_hi = cell_index(std::ceil((start_xy_m.y() + radius - g.y0_m) / g.cell_m), g.ny);
    const auto in_area = [&](int ix, int iy) {
      return map.cell_valid(ix, iy) && (g.cell_centre_m(ix, iy) - start_xy_m).norm() <= radius;
    };
    long cells = 0;
    for (int iy = iy_lo; iy <= iy_hi; ++iy)
      for (int ix = ix_lo; ix <= ix_hi; ++ix) cells += in_area(ix, iy) ? 1 : 0;
    if (cells == 0) {
      invalid_reason_ = "no valid map cell within the start's area";
      return;
    }
    n_ = params.particles;
    cells_ = cells;
    // Particle i goes to cell floor(i cells / n) (every cell, evenly, if there are fewer cells
    // than particles; a stride through them if more), its turn stratified over the circle among
    // the particles of its cell.
    const bool compass = compass_sigma_rad < kPi<Scalar>;
    long cell = -1;
    int i = 0;
    for (int iy = iy_lo; iy <= iy_hi && i < n_; ++iy)
      for (int ix = ix_lo; ix <= ix_hi && i < n_; ++ix) {
        if (!in_area(ix, iy)) continue;
        ++cell;
        const long first = (cell * n_ + cells - 1) / cells, end = ((cell + 1) * n_ + cells - 1) / cells;
        const long copies = end - first;
        for (long c = 0; c < copies && i < n_; ++c, ++i) {
          Particle& q = a_[static_cast<std::size_t>(i)];
          q.p = g.cell_centre_m(ix, iy) + Vec2(uniform() - Scalar(0.5), uniform() - Scalar(0.5)) * g.cell_m;
          q.turn = wrap_pi(Scalar(2) * kPi<Scalar> * (Scalar(c) + uniform()) / Scalar(copies));
          q.scale = clamp_scale(Scalar(1) + params.scale_sigma * normal());
          q.b.setZero();
          const Scalar dr = (q.p - start_xy_m).norm() / sigma_m;
          Scalar lw = Scalar(-0.5) * dr * dr;
          if (compass) lw -= Scalar(0.5) * std::min(params.compass_chi2_cap, (q.turn / compass_sigma_rad) * (q.turn / compass_sigma_rad));
          q.log_w = lw;
        }
      }
    n_ = i;
    P_b_ = params.offset_sigma_uT * params.offset_sigma_uT;
    normalise();
    summarise();
  }

  bool is_valid() const { return invalid_reason_ == nullptr; }
  const char* invalid_reason() const { return invalid_reason_; }
  int size() const { return n_; }
  /// Valid cells in the start's area.
  long cells() const { return cells_; }
  int points() const { return points_; }
  int resamples() const { return resamples_; }
  /// From the next resampling on, ParticleParams::tracking_particles particles (the acquisition
  /// has converged: fewer suffice to follow the walk; the lost-and-found keeps re-drawing).
  void set_tracking() { target_n_ = pp_.tracking_particles; }
  /// Particles re-drawn by the lost-and-found.
  long injected() const { return injected_; }
  Scalar walked_m() const { return walked_m_; }
  const Estimate& estimate() const { return est_; }

  /// One profile point: the PDR's (odometry frame) displacement since the previous point (the
  /// first: since the start), its attitude and the raw body-frame field. weigh false: the
  /// particles move only (a magnetometer held off). False (nothing done) if not finite.
  bool update(const Vec2& dq_m, const Mat3& C_b_n, const Vec3& m_b_uT, bool weigh = true) {
    if (!is_valid() || !dq_m.allFinite() || !C_b_n.allFinite() || !m_b_uT.allFinite()) return false;
    const Scalar d = dq_m.norm();
    const Scalar sqd = std::sqrt(d);
    const Scalar sp = pp_.position_walk_m * sqd, st = pp_.turn_walk_rad * sqd, ss = pp_.scale_walk * sqd;
    const Scalar r2 = pp_.field_sigma_uT * pp_.field_sigma_uT;
    const Scalar S = P_b_ + r2, K = P_b_ / S;
    const Mat3 Ct = C_b_n.transpose();
    Scalar top = -std::numeric_limits<Scalar>::infinity();
    for (int i = 0; i < n_; ++i) {
      Particle& q = a_[static_cast<std::size_t>(i)];
      const Scalar c = std::cos(q.turn), s = std::sin(q.turn);
      const Vec2 step(c * dq_m.x() - s * dq_m.y(), s * dq_m.x() + c * dq_m.y());
      q.p += q.scale * step + Vec2(normal(), normal()) * sp;
      q.turn = wrap_pi(q.turn + st * normal());
      q.scale = clamp_scale(q.scale + ss * normal());
      Vec3 B = Vec3::Zero();
      if (weigh && !lenient_lookup(q.p, &B)) {
        q.log_w -= Scalar(0.5) * pp_.off_map_chi2;
      } else if (weigh) {
        // R3(turn)^T B: the map's field in the PDR's frame, then in the body frame.
        const Scalar ct = std::cos(q.turn), st_ = std::sin(q.turn);
        const Vec3 B_odo(ct * B.x() + st_ * B.y(), -st_ * B.x() + ct * B.y(), B.z());
        Vec3 nu = m_b_uT - Ct * B_odo - q.b;
        const Scalar chi2 = nu.squaredNorm() / S;
        if (chi2 > pp_.chi2_cap) nu *= std::sqrt(pp_.chi2_cap / chi2);
        q.log_w -= Scalar(0.5) * std::min(chi2, pp_.chi2_cap);
        q.b += K * nu;
      }
      top = std::max(top, q.log_w);
    }
    if (weigh) P_b_ = P_b_ * r2 / S;
    P_b_ += pp_.offset_walk_uT * pp_.offset_walk_uT * d;
    walked_m_ += d;
    ++points_;
    if (!std::isfinite(top)) return false;
    // The point's mean likelihood: the weights' sum now over their sum before (same reference).
    Scalar sum_now = Scalar(0);
    for (int i = 0; i < n_; ++i) sum_now += std::exp(a_[static_cast<std::size_t>(i)].log_w);
    const Scalar mean_lik = sum_ > Scalar(0) ? sum_now / sum_ : Scalar(0);
    normalise();
    summarise();
    Scalar inject = Scalar(0);
    if (pp_.fast_rate > Scalar(0) && weigh && std::isfinite(mean_lik)) {
      if (points_ == 1) w_slow_ = w_fast_ = mean_lik;
      w_slow_ += pp_.slow_rate * (mean_lik - w_slow_);
      w_fast_ += pp_.fast_rate * (mean_lik - w_fast_);
      if (w_slow_ > Scalar(0)) inject = std::min(pp_.max_inject, std::max(Scalar(0), Scalar(1) - w_fast_ / w_slow_));
    }
    if (est_.ess < pp_.resample_ess_fraction * Scalar(n_) || inject >= Scalar(0.01)) resample(inject);
    return true;
  }

  /// A coarse absolute position now (a Wi-Fi fix) with its sigma: each particle weighed by its
  /// Gaussian likelihood, the Mahalanobis term capped at `chi2_cap` (one wild fix costs at most
  /// chi2_cap / 2). False (ignored) if not finite or sigma_m <= 0.
  bool observe_position(const Vec2& z_xy_m, Scalar sigma_m, Scalar chi2_cap) {
    if (!is_valid() || !z_xy_m.allFinite() || !(sigma_m > Scalar(0)) || !std::isfinite(sigma_m)) return false;
    const Scalar inv = Scalar(1) / (sigma_m * sigma_m);
    for (int i = 0; i < n_; ++i) {
      Particle& q = a_[static_cast<std::size_t>(i)];
      q.log_w -= Scalar(0.5) * std::min(chi2_cap, (q.p - z_xy_m).squaredNorm() * inv);
    }
    normalise();
    summarise();
    if (est_.ess < pp_.resample_ess_fraction * Scalar(n_)) resample();
    return true;
  }

 private:
  struct Particle {
    Vec2 p = Vec2::Zero();
    Scalar turn = Scalar(0);
    Scalar scale = Scalar(1);
    Vec3 b = Vec3::Zero();
    Scalar log_w = Scalar(0);
  };

  Scalar clamp_scale(Scalar s) const { return std::min(pp_.scale_max, std::max(pp_.scale_min, s)); }

  /// The map's field at p by bilinear interpolation over the valid corners only (their weights
  /// renormalised), if those hold at least half the weight; false (off the map) otherwise. The
  /// matcher's lookup (grid_map.hpp) needs all four corners; the maps of real routes are a few
  /// cells wide, and a particle on their edge is on them.
  bool lenient_lookup(const Vec2& p, Vec3* B) const {
    const GridGeometry<Scalar>& g = map_.geometry();
    int ix0 = 0, iy0 = 0;
    Scalar fx = 0, fy = 0;
    if (!detail::grid_coordinate(p.x(), g.x0_m, g.cell_m, g.nx, &ix0, &fx) ||
        !detail::grid_coordinate(p.y(), g.y0_m, g.cell_m, g.ny, &iy0, &fy))
      return false;
    const Scalar wx[2] = {Scalar(1) - fx, fx}, wy[2] = {Scalar(1) - fy, fy};
    Vec3 sum = Vec3::Zero();
    Scalar w = Scalar(0);
    for (int cx = 0; cx < 2; ++cx)
      for (int cy = 0; cy < 2; ++cy) {
        const Scalar wc = wx[cx] * wy[cy];
        if (wc == Scalar(0) || !map_.cell_valid(ix0 + cx, iy0 + cy)) continue;
        sum += wc * map_.cell_field_n_uT(ix0 + cx, iy0 + cy);
        w += wc;
      }
    if (!(w >= Scalar(0.5))) return false;
    *B = sum / w;
    return true;
  }

  /// Log weights relative to the heaviest (0), so that they stay in range.
  void normalise() {
    Scalar top = -std::numeric_limits<Scalar>::infinity();
    for (int i = 0; i < n_; ++i) top = std::max(top, a_[static_cast<std::size_t>(i)].log_w);
    for (int i = 0; i < n_; ++i) a_[static_cast<std::size_t>(i)].log_w -= top;
  }

  void summarise() {
    Estimate e;
    Scalar sum = 0, sum2 = 0, sc = 0, ss = 0, scale = 0;
    Vec2 mean = Vec2::Zero();
    for (int i = 0; i < n_; ++i) {
      const Particle& q = a_[static_cast<std::size_t>(i)];
      const Scalar w = std::exp(q.log_w);
      w_[static_cast<std::size_t>(i)] = w;
      sum += w;
      sum2 += w * w;
      mean += w * q.p;
      sc += w * std::cos(q.turn);
      ss += w * std::sin(q.turn);
      scale += w * q.scale;
    }
    sum_ = sum;
    mean /= sum;
    e.p_xy_m = mean;
    e.ess = sum * sum / sum2;
    e.scale = scale / sum;
    e.turn_rad = std::atan2(ss, sc);
    const Scalar R = std::sqrt(sc * sc + ss * ss) / sum;
    e.turn_sigma_rad = R > Scalar(0) ? std::min(kPi<Scalar>, std::sqrt(std::max(Scalar(0), Scalar(-2) * std::log(R)))) : kPi<Scalar>;
    Mat2 P = Mat2::Zero();
    Scalar near = 0, near_turn = 0;
    std::array<Vec2, kMaxClusters> centre{};
    std::array<Scalar, kMaxClusters> cw{};
    int nc = 0;
    for (int i = 0; i < n_; ++i) {
      const Particle& q = a_[static_cast<std::size_t>(i)];
      const Scalar w = w_[static_cast<std::size_t>(i)] / sum;
      const Vec2 d = q.p - mean;
      P += w * d * d.transpose();
      if (d.norm() <= pp_.converged_radius_m) {
        near += w;
        if (std::abs(wrap_pi(q.turn - e.turn_rad)) <= pp_.converged_turn_rad) near_turn += w;
      }
      if (w < Scalar(1e-6)) continue;
      int k = 0;
      while (k < nc && (centre[static_cast<std::size_t>(k)] - q.p).norm() > kClusterRadiusM) ++k;
      if (k == nc) {
        if (nc == kMaxClusters) continue;
        centre[static_cast<std::size_t>(nc++)] = q.p;
      }
      cw[static_cast<std::size_t>(k)] += w;
    }
    e.P_xy_m2 = P;
    e.weight_near = near;
    for (int k = 0; k < nc; ++k) e.clusters += cw[static_cast<std::size_t>(k)] >= Scalar(0.01) ? 1 : 0;
    e.converged = walked_m_ >= pp_.min_walk_m && near >= pp_.converged_weight && near_turn >= pp_.converged_weight;
    est_ = e;
  }

  /// Systematic resampling (w_ holds the weights of the last summarise()).
  void resample(Scalar inject = Scalar(0)) {
    Scalar sum = 0;
    for (int i = 0; i < n_; ++i) sum += w_[static_cast<std::size_t>(i)];
    const int m = target_n_ > 0 ? target_n_ : n_;  // the particles drawn
    const Scalar step = sum / Scalar(m);
    Scalar u = uniform() * step, c = w_[0];
    int j = 0;
    for (int i = 0; i < m; ++i) {
      while (u > c && j < n_ - 1) c += w_[static_cast<std::size_t>(++j)];
      b_[static_cast<std::size_t>(i)] = a_[static_cast<std::size_t>(j)];
      b_[static_cast<std::size_t>(i)].log_w = Scalar(0);
      u += step;
    }
    n_ = m;
    for (int i = 0; i < n_; ++i) a_[static_cast<std::size_t>(i)] = b_[static_cast<std::size_t>(i)];
    ++resamples_;
    if (inject > Scalar(0)) {
      // Lost and found: a share re-drawn about the mean (on a valid cell within the radius).
      const GridGeometry<Scalar>& g = map_.geometry();
      for (int i = 0; i < n_; ++i) {
        if (uniform() >= inject) continue;
        Particle& q = a_[static_cast<std::size_t>(i)];
        for (int tries = 0; tries < 8; ++tries) {
          const Scalar r = pp_.inject_radius_m * std::sqrt(uniform()), a = Scalar(2) * kPi<Scalar> * uniform();
          const Vec2 p = est_.p_xy_m + r * Vec2(std::cos(a), std::sin(a));
          int ix = 0, iy = 0;
          if (!g.cell_of(p, &ix, &iy) || !map_.cell_valid(ix, iy)) continue;
          q.p = p;
          q.turn = wrap_pi(est_.turn_rad + pp_.inject_turn_rad * (Scalar(2) * uniform() - Scalar(1)));
          q.scale = clamp_scale(est_.scale + Scalar(0.5) * pp_.scale_sigma * normal());
          ++injected_;
          break;
        }
      }
    }
    summarise();
  }

  /// splitmix64: the same sequence on every compiler and platform.
  std::uint64_t next() {
    std::uint64_t z = (rng_ += 0x9e3779b97f4a7c15ULL);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
    return z ^ (z >> 31);
  }
  /// Uniform in [0, 1).
  Scalar uniform() { return static_cast<Scalar>(static_cast<double>(next() >> 11) * 0x1.0p-53); }
  /// Standard normal (Box-Muller; the second of each pair is kept for the next call).
  Scalar normal() {
    if (have_spare_) {
      have_spare_ = false;
      return spare_;
    }
    const double u1 = (static_cast<double>(next() >> 11) + 1.0) * 0x1.0p-53, u2 = static_cast<double>(next() >> 11) * 0x1.0p-53;
    const double r = std::sqrt(-2.0 * std::log(u1)), a = 2.0 * 3.14159265358979323846 * u2;
    spare_ = static_cast<Scalar>(r * std::sin(a));
    have_spare_ = true;
    return static_cast<Scalar>(r * std::cos(a));
  }

  ParticleParams<Scalar> pp_;
  GridMapView<Scalar> map_;
  const char* invalid_reason_ = nullptr;
  std::uint64_t rng_ = 0;
  Scalar spare_ = Scalar(0);
  bool have_spare_ = false;
  int n_ = 0;
  int target_n_ = 0;  ///< set_tracking(): the particles of the next resamplings
  long cells_ = 0;
  int points_ = 0;
  int resamples_ = 0;
  Scalar walked_m_ = Scalar(0);
  Scalar P_b_ = Scalar(0);
  Scalar sum_ = Scalar(0);  ///< the weights' sum at the last summarise() (relative to the heaviest)
  Scalar w_slow_ = Scalar(0), w_fast_ = Scalar(0);
  long injected_ = 0;
  Estimate est_;
  std::array<Particle, MaxParticles> a_{}, b_{};
  std::array<Scalar, MaxParticles> w_{};  ///< the weights at the last summarise() (relative)
};

}  // namespace mfm
