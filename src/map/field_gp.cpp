#include "mfm/map/field_gp.hpp"

#include <ceres/gradient_problem.h>
#include <ceres/gradient_problem_solver.h>

#include <Eigen/Cholesky>
#include <algorithm>
#include <array>
#include <chrono>
#include <cstdint>
#include <cmath>
#include <future>
#include <map>
#include <stdexcept>
#include <string>
#include <utility>

#include "mfm/sim/rng.hpp"

namespace mfm::map {

namespace {

constexpr double kPi = 3.14159265358979323846;
/// The basis resolves angular frequencies up to kOmegaCut / min lengthscale, where the RBF's
/// spectral density has fallen to exp(-3.5^2 / 2) = 0.2 % of its peak.
constexpr double kOmegaCut = 3.5;
constexpr int kComponents = 3;
constexpr int kMaxBasisPerAxis = 64;

using Clock = std::chrono::steady_clock;
double seconds_since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

/// Samples pooled into one bin: one observation of its mean.
struct Bin {
  Eigen::Vector2d p_m = Eigen::Vector2d::Zero();  // mean position
  Eigen::Vector3d y = Eigen::Vector3d::Zero();    // mean of B - mu
  int source = 0;
};

/// Samples into bins of side `side`, one source per bin, in the order of (source, lattice key).
std::vector<Bin> make_bins(const std::vector<io::FieldSample>& samples, const Eigen::Vector3d& mu, double side) {
  std::vector<std::pair<std::array<long long, 3>, std::size_t>> keyed(samples.size());
  for (std::size_t i = 0; i < samples.size(); ++i) {
    const Eigen::Vector2d q = samples[i].p_xy_m / side;
    if (!(q.cwiseAbs().maxCoeff() < 1e15)) throw std::invalid_argument("fit_field_gp: a sample is too far from the origin");
    keyed[i] = {{samples[i].source, static_cast<long long>(std::floor(q.x())), static_cast<long long>(std::floor(q.y()))}, i};
  }
  std::sort(keyed.begin(), keyed.end());
  std::vector<Bin> bins;
  std::vector<double> count;
  for (std::size_t k = 0; k < keyed.size(); ++k) {
    if (k == 0 || keyed[k].first != keyed[k - 1].first) {
      bins.emplace_back();
      bins.back().source = samples[keyed[k].second].source;
      count.push_back(0);
    }
    const io::FieldSample& s = samples[keyed[k].second];
    bins.back().p_m += s.p_xy_m;
    bins.back().y += s.B_n_uT - mu;
    count.back() += 1;
  }
  for (std::size_t b = 0; b < bins.size(); ++b) {
    bins[b].p_m /= count[b];
    bins[b].y /= count[b];
  }
  return bins;
}

/// The first `cap` entries of `idx` made a seeded uniform subsample, the rest dropped.
void subsample(std::vector<int>* idx, std::size_t cap, std::uint64_t seed) {
  if (idx->size() <= cap) return;
  sim::Rng rng(seed);
  for (std::size_t k = 0; k < cap; ++k) {
    const std::size_t j = k + std::min(idx->size() - k - 1, static_cast<std::size_t>(rng.uniform() * static_cast<double>(idx->size() - k)));
    std::swap((*idx)[k], (*idx)[j]);
  }
  idx->resize(cap);
}

/// The RBF kernel between two points.
double rbf(const Eigen::Vector2d& a, const Eigen::Vector2d& b, double ell, double f2) {
  return f2 * std::exp(-0.5 * (a - b).squaredNorm() / (ell * ell));
}

/// The basis of one tile: the Dirichlet eigenfunctions of the square c +- L, J per axis.
struct TileBasis {
  double L = 1;
  int J = 1;
  int m() const { return J * J; }
  Eigen::VectorXd omega2() const {
    Eigen::VectorXd w(m());
    for (int jx = 0; jx < J; ++jx)
      for (int jy = 0; jy < J; ++jy) {
        const double ax = kPi * (jx + 1) / (2 * L), ay = kPi * (jy + 1) / (2 * L);
        w[jx * J + jy] = ax * ax + ay * ay;
      }
    return w;
  }
  /// phi(u) for u relative to the tile's centre, into `row` (m values).
  template <typename Row>
  void eval(const Eigen::Vector2d& u, Row&& row) const {
    double sx[kMaxBasisPerAxis], sy[kMaxBasisPerAxis];
    const double s = 1.0 / std::sqrt(L);
    const double ax = kPi * (u.x() + L) / (2 * L), ay = kPi * (u.y() + L) / (2 * L);
    for (int j = 0; j < J; ++j) {
      sx[j] = s * std::sin((j + 1) * ax);
      sy[j] = s * std::sin((j + 1) * ay);
    }
    for (int jx = 0; jx < J; ++jx)
      for (int jy = 0; jy < J; ++jy) row[jx * J + jy] = sx[jx] * sy[jy];
  }
};

/// Bins of squares of side `side` on the lattice anchored at `anchor`: for each square with bins,
/// the indices of the bins within `reach` of its centre (Chebyshev distance), and its centre.
struct Square {
  Eigen::Vector2d c_m = Eigen::Vector2d::Zero();
  std::vector<int> bins;
};
std::vector<Square> squares(const std::vector<Bin>& bins, const Eigen::Vector2d& anchor, double side, double reach) {
  Eigen::Vector2d lo = bins.front().p_m, hi = lo;
  for (const Bin& b : bins) {
    lo = lo.cwiseMin(b.p_m);
    hi = hi.cwiseMax(b.p_m);
  }
  const auto i_lo = [&](double v, double a) { return static_cast<long long>(std::floor((v - a) / side)) - 1; };
  const long long x0 = i_lo(lo.x(), anchor.x()), y0 = i_lo(lo.y(), anchor.y());
  const long long nx = i_lo(hi.x(), anchor.x()) - x0 + 3, ny = i_lo(hi.y(), anchor.y()) - y0 + 3;
  if (nx * ny > 50'000'000) throw std::invalid_argument("fit_field_gp: the survey needs too many tiles");
  std::vector<Square> sq(static_cast<std::size_t>(nx * ny));
  for (long long iy = 0; iy < ny; ++iy)
    for (long long ix = 0; ix < nx; ++ix)
      sq[static_cast<std::size_t>(iy * nx + ix)].c_m =
          anchor + side * Eigen::Vector2d(static_cast<double>(x0 + ix), static_cast<double>(y0 + iy));
  const double w = reach / side;
  for (std::size_t bi = 0; bi < bins.size(); ++bi) {
    const Eigen::Vector2d u = (bins[bi].p_m - anchor) / side - Eigen::Vector2d(static_cast<double>(x0), static_cast<double>(y0));
    const long long xa = std::max(0LL, static_cast<long long>(std::ceil(u.x() - w)));
    const long long xb = std::min(nx - 1, static_cast<long long>(std::floor(u.x() + w)));
    const long long ya = std::max(0LL, static_cast<long long>(std::ceil(u.y() - w)));
    const long long yb = std::min(ny - 1, static_cast<long long>(std::floor(u.y() + w)));
    for (long long iy = ya; iy <= yb; ++iy)
      for (long long ix = xa; ix <= xb; ++ix) sq[static_cast<std::size_t>(iy * nx + ix)].bins.push_back(static_cast<int>(bi));
  }
  sq.erase(std::remove_if(sq.begin(), sq.end(), [](const Square& s) { return s.bins.empty(); }), sq.end());
  return sq;
}

/// The lengthscale from Ceres' unbounded parameter, and its derivative.
struct Bounded {
  double lo, hi;
  double value(double t) const { return lo + (hi - lo) / (1 + std::exp(-t)); }
  double derivative(double ell) const { return (ell - lo) * (hi - ell) / (hi - lo); }
  double inverse(double ell) const {
    const double x = std::clamp((ell - lo) / (hi - lo), 1e-6, 1 - 1e-6);
    return std::log(x / (1 - x));
  }
};

/// sigma_f and sigma_n from Ceres' parameters: kMinSigma + e^q, so that a field without variation
/// (all samples equal) cannot drive them to 0 and the posterior to a singular matrix.
constexpr double kMinSigma = 1e-3;  // uT, below any magnetometer's noise
double sigma_of(double q) { return kMinSigma + std::exp(q); }

/// One patch's points and values of one component.
struct Patch {
  std::vector<Eigen::Vector2d> p;
  Eigen::VectorXd y;
};

/// The summed negative log marginal likelihood of one component over the fit patches.
class NegLogMl final : public ceres::FirstOrderFunction {
 public:
  NegLogMl(const std::vector<Patch>* patches, Bounded ell) : patches_(patches), ell_(ell) {}
  bool Evaluate(const double* q, double* cost, double* gradient) const override {
    const double ell = ell_.value(q[0]), sf = sigma_of(q[1]), sn = sigma_of(q[2]);
    double sum = 0;
    Eigen::Vector3d g = Eigen::Vector3d::Zero();
    for (const Patch& pt : *patches_) {
      Eigen::Vector3d gt;
      const double v = detail::gp_neg_log_ml(pt.p, pt.y, ell, sf, sn, gradient ? &gt : nullptr);
      if (!std::isfinite(v)) return false;
      sum += v;
      if (gradient) g += gt;
    }
    *cost = sum;
    if (gradient) {
      gradient[0] = g[0] / ell * ell_.derivative(ell);  // d/d log l -> d/d l -> d/d q0
      gradient[1] = g[1] * std::exp(q[1]) / sf;  // d/d log sf -> d/d q1
      gradient[2] = g[2] * std::exp(q[2]) / sn;
      for (int k = 0; k < 3; ++k)
        if (!std::isfinite(gradient[k])) return false;
    }
    return true;
  }
  int NumParameters() const override { return 3; }

 private:
  const std::vector<Patch>* patches_;
  Bounded ell_;
};

}  // namespace

namespace detail {

double gp_neg_log_ml(const std::vector<Eigen::Vector2d>& p, const Eigen::VectorXd& y, double ell, double sf,
                     double sn, Eigen::Vector3d* grad) {
  const auto n = static_cast<Eigen::Index>(p.size());
  Eigen::MatrixXd E(n, n), D2(n, n);  // exp(-d^2 / 2 l^2), d^2 / l^2
  for (Eigen::Index i = 0; i < n; ++i)
    for (Eigen::Index j = 0; j <= i; ++j) {
      const double d2 = (p[static_cast<std::size_t>(i)] - p[static_cast<std::size_t>(j)]).squaredNorm() / (ell * ell);
      D2(i, j) = D2(j, i) = d2;
      E(i, j) = E(j, i) = std::exp(-0.5 * d2);
    }
  const double s = sn * sn, f2 = sf * sf;
  Eigen::MatrixXd K = f2 * E;
  K.diagonal().array() += s;
  const Eigen::LLT<Eigen::MatrixXd> llt(K);
  if (llt.info() != Eigen::Success) return std::numeric_limits<double>::infinity();
  const Eigen::VectorXd alpha = llt.solve(y);
  const double logdet = 2 * llt.matrixLLT().diagonal().array().log().sum();
  const double nll = 0.5 * (y.dot(alpha) + logdet + static_cast<double>(n) * std::log(2 * kPi));
  if (grad) {
    // d nll = 1/2 tr((K^-1 - alpha alpha^T) dK).
    Eigen::MatrixXd W = llt.solve(Eigen::MatrixXd::Identity(n, n));
    W -= alpha * alpha.transpose();
    (*grad)[0] = 0.5 * f2 * (W.array() * E.array() * D2.array()).sum();  // dK/dlog l = f2 E o D2
    (*grad)[1] = 0.5 * 2 * f2 * (W.array() * E.array()).sum();           // dK/dlog sf = 2 f2 E
    (*grad)[2] = 0.5 * 2 * s * W.trace();                                 // dK/dlog sn = 2 s I
  }
  return nll;
}

}  // namespace detail

FieldGpReport fit_field_gp(const std::vector<io::FieldSample>& samples, MagneticMap& map, const FieldGpOptions& o) {

  if (o.bin_candidates_m.empty()) throw std::invalid_argument("fit_field_gp: no bin side to try");
  for (const double v : o.bin_candidates_m)
    if (!(v > 0) || !std::isfinite(v)) throw std::invalid_argument("fit_field_gp: bin sides must be positive and finite");
  if (!(o.cv_segment_s > 0)) throw std::invalid_argument("fit_field_gp: cv_segment_s must be positive");
  for (const double v : {o.patch_m, o.min_lengthscale_m, o.max_lengthscale_m, o.tile_lengthscales, o.min_tile_m})
    if (!(v > 0) || !std::isfinite(v)) throw std::invalid_argument("fit_field_gp: every length must be positive and finite");
  if (!(o.max_lengthscale_m > o.min_lengthscale_m))
    throw std::invalid_argument("fit_field_gp: max_lengthscale_m must exceed min_lengthscale_m");
  if (o.fit_patches < 1 || o.max_patch_bins < 2 || o.max_fit_iterations < 1)
    throw std::invalid_argument("fit_field_gp: fit_patches, max_patch_bins and max_fit_iterations too small");
  if (samples.empty()) throw std::invalid_argument("fit_field_gp: no field samples");
  const GridGeometry<double>& g = map.geometry();
  if (g.cell_count() == 0) throw std::invalid_argument("fit_field_gp: the map has no cells");

  FieldGpReport rep;
  rep.samples = samples.size();
  const auto t_fit = Clock::now();

  // Mean, and the pieces: each source cut into stretches of cv_segment_s from its first sample
  // (the bins' and the cross-validation's groups).
  Eigen::Vector3d mu = Eigen::Vector3d::Zero();
  std::map<int, double> t_first;
  for (std::size_t i = 0; i < samples.size(); ++i) {
    const io::FieldSample& s = samples[i];
    if (!s.p_xy_m.allFinite() || !s.B_n_uT.allFinite() || !std::isfinite(s.t_s))
      throw std::invalid_argument("fit_field_gp: field sample " + std::to_string(i) + " is not finite");
    mu += s.B_n_uT;
    const auto it = t_first.find(s.source);
    if (it == t_first.end()) t_first.emplace(s.source, s.t_s);
    else it->second = std::min(it->second, s.t_s);
  }
  mu /= static_cast<double>(samples.size());
  rep.sources = static_cast<int>(t_first.size());
  std::vector<io::FieldSample> pieces = samples;  // source := piece index
  {
    std::map<std::pair<int, long long>, int> piece_of;
    for (io::FieldSample& s : pieces) {
      const double k = std::floor((s.t_s - t_first[s.source]) / o.cv_segment_s);
      const auto key = std::make_pair(s.source, static_cast<long long>(std::min(k, 1e15)));
      s.source = piece_of.emplace(key, static_cast<int>(piece_of.size())).first->second;
    }
    rep.pieces = static_cast<int>(piece_of.size());
  }
  const Eigen::Vector2d anchor(g.x0_m, g.y0_m);

  // The fit patches: the squares holding the most 0.1 m bins; those bins are also the held-out
  // targets of the cross-validation.
  constexpr double kTargetBin = 0.1;
  const std::vector<Bin> fine = make_bins(pieces, mu, kTargetBin);
  std::vector<Square> patches = squares(fine, anchor, o.patch_m, 0.5 * o.patch_m);
  std::stable_sort(patches.begin(), patches.end(), [](const Square& a, const Square& b) { return a.bins.size() > b.bins.size(); });
  patches.resize(std::min(patches.size(), static_cast<std::size_t>(o.fit_patches)));
  const bool cross_validate = rep.pieces >= 2;
  rep.bin_candidates_m = cross_validate ? o.bin_candidates_m : std::vector<double>{o.bin_candidates_m.front()};

  const Bounded ell_bounds{o.min_lengthscale_m, o.max_lengthscale_m};
  struct Candidate {
    std::vector<Bin> bins;
    std::array<FieldGpHyper, kComponents> hyper;
    std::array<double, kComponents> cv_rms{};
  };
  std::vector<Candidate> cand(rep.bin_candidates_m.size());
  for (std::size_t ci = 0; ci < cand.size(); ++ci) {
    Candidate& cd = cand[ci];
    const double side = rep.bin_candidates_m[ci];
    cd.bins = make_bins(pieces, mu, side);
    // Per patch: its bins of this side (a seeded subsample), and the held-out targets.
    std::vector<std::vector<int>> patch_bins(patches.size());
    for (std::size_t k = 0; k < patches.size(); ++k) {
      for (std::size_t b = 0; b < cd.bins.size(); ++b)
        if ((cd.bins[b].p_m - patches[k].c_m).cwiseAbs().maxCoeff() <= 0.5 * o.patch_m) patch_bins[k].push_back(static_cast<int>(b));
      subsample(&patch_bins[k], static_cast<std::size_t>(o.max_patch_bins), 1000 + k);
    }
    auto fit_component = [&](int c) {
      std::vector<Patch> pts(patches.size());
      double yy = 0, n = 0;
      for (std::size_t k = 0; k < patches.size(); ++k) {
        pts[k].y.resize(static_cast<Eigen::Index>(patch_bins[k].size()));
        for (std::size_t i = 0; i < patch_bins[k].size(); ++i) {
          const Bin& b = cd.bins[static_cast<std::size_t>(patch_bins[k][i])];
          pts[k].p.push_back(b.p_m);
          pts[k].y[static_cast<Eigen::Index>(i)] = b.y[c];
        }
        yy += pts[k].y.squaredNorm();
        n += static_cast<double>(pts[k].y.size());
      }
      const double sd = std::max(std::sqrt(yy / std::max(n, 1.0)), 1e-3);
      double q[3] = {ell_bounds.inverse(std::clamp(1.0, o.min_lengthscale_m, o.max_lengthscale_m)), std::log(sd),
                     std::log(0.3 * sd)};
      ceres::GradientProblem problem(new NegLogMl(&pts, ell_bounds));
      ceres::GradientProblemSolver::Options opt;
      opt.max_num_iterations = o.max_fit_iterations;
      opt.logging_type = ceres::SILENT;
      ceres::GradientProblemSolver::Summary summary;
      ceres::Solve(opt, problem, q, &summary);
      if (!std::isfinite(summary.final_cost))
        throw std::runtime_error("fit_field_gp: the hyperparameter fit of component " + std::to_string(c) + " failed: " +
                                 summary.message);
      FieldGpHyper h;
      h.lengthscale_m = ell_bounds.value(q[0]);
      h.sigma_f_uT = sigma_of(q[1]);
      h.sigma_n_uT = sigma_of(q[2]);
      h.mean_uT = mu[c];
      h.bin_m = side;
      h.neg_log_ml = summary.final_cost;
      h.iterations = static_cast<int>(summary.iterations.size());
      h.converged = summary.termination_type == ceres::CONVERGENCE;
      if (!cross_validate) return h;
      // Each source of each patch predicted from the patch's other sources.
      double se = 0, count = 0;
      const double f2 = h.sigma_f_uT * h.sigma_f_uT, s2 = h.sigma_n_uT * h.sigma_n_uT;
      for (std::size_t k = 0; k < patches.size(); ++k) {
        std::vector<int> srcs;
        for (const int b : patch_bins[k]) srcs.push_back(cd.bins[static_cast<std::size_t>(b)].source);
        std::sort(srcs.begin(), srcs.end());
        srcs.erase(std::unique(srcs.begin(), srcs.end()), srcs.end());
        if (srcs.size() < 2) continue;
        for (const int src : srcs) {
          std::vector<int> train, target;
          for (const int b : patch_bins[k])
            if (cd.bins[static_cast<std::size_t>(b)].source != src) train.push_back(b);
          for (const int b : patches[k].bins)
            if (fine[static_cast<std::size_t>(b)].source == src) target.push_back(b);
          subsample(&target, static_cast<std::size_t>(o.max_cv_targets), 2000 + k * 1000 + static_cast<std::size_t>(src));
          const auto nt = static_cast<Eigen::Index>(train.size());
          Eigen::MatrixXd K(nt, nt);
          Eigen::VectorXd y(nt);
          for (Eigen::Index i = 0; i < nt; ++i) {
            const Bin& bi = cd.bins[static_cast<std::size_t>(train[static_cast<std::size_t>(i)])];
            y[i] = bi.y[c];
            for (Eigen::Index j = 0; j <= i; ++j)
              K(i, j) = K(j, i) = rbf(bi.p_m, cd.bins[static_cast<std::size_t>(train[static_cast<std::size_t>(j)])].p_m,
                                      h.lengthscale_m, f2);
          }
          K.diagonal().array() += s2;
          const Eigen::LLT<Eigen::MatrixXd> llt(K);
          if (llt.info() != Eigen::Success) continue;
          const Eigen::VectorXd alpha = llt.solve(y);
          for (const int t : target) {
            const Bin& bt = fine[static_cast<std::size_t>(t)];
            double m = 0;
            for (Eigen::Index i = 0; i < nt; ++i)
              m += alpha[i] * rbf(bt.p_m, cd.bins[static_cast<std::size_t>(train[static_cast<std::size_t>(i)])].p_m, h.lengthscale_m, f2);
            se += (bt.y[c] - m) * (bt.y[c] - m);
            count += 1;
          }
        }
      }
      h.cv_rms_uT = count > 0 ? std::sqrt(se / count) : 0;
      return h;
    };
    std::future<FieldGpHyper> f1 = std::async(std::launch::async, fit_component, 1);
    std::future<FieldGpHyper> f2 = std::async(std::launch::async, fit_component, 2);
    cd.hyper[0] = fit_component(0);
    cd.hyper[1] = f1.get();
    cd.hyper[2] = f2.get();
    for (int c = 0; c < kComponents; ++c) cd.cv_rms[static_cast<std::size_t>(c)] = cd.hyper[static_cast<std::size_t>(c)].cv_rms_uT;
    if (cross_validate) rep.cv_rms_uT.push_back(cd.cv_rms);
  }
  // Per component the candidate of least cross-validation error (the first if not cross-validated).
  std::array<const std::vector<Bin>*, kComponents> comp_bins{};
  for (std::size_t c = 0; c < kComponents; ++c) {
    std::size_t best = 0;
    for (std::size_t ci = 1; ci < cand.size(); ++ci)
      if (cand[ci].cv_rms[c] > 0 && (cand[best].cv_rms[c] <= 0 || cand[ci].cv_rms[c] < cand[best].cv_rms[c])) best = ci;
    rep.hyper[c] = cand[best].hyper[c];
    comp_bins[c] = &cand[best].bins;
    rep.bins[c] = cand[best].bins.size();
  }
  rep.fit_s = seconds_since(t_fit);

  // Prediction, per component: the tiles' posteriors at the valid cells within T of their centres,
  // blended by hat weight / variance.
  const auto t_pred = Clock::now();
  const auto n_cells = static_cast<std::size_t>(g.cell_count());
  struct Acc {
    std::vector<double> mean, var, w;
  };
  auto predict_component = [&](int c) {
    const FieldGpHyper& h = rep.hyper[static_cast<std::size_t>(c)];
    const double ell = h.lengthscale_m, T = std::max(o.tile_lengthscales * ell, o.min_tile_m);
    TileBasis basis;
    basis.L = T + 4 * ell;
    basis.J = std::max(1, static_cast<int>(std::ceil(kOmegaCut / ell * 2 * basis.L / kPi)));
    if (basis.J > kMaxBasisPerAxis) throw std::invalid_argument("fit_field_gp: too many basis functions per tile");
    const Eigen::VectorXd omega2 = basis.omega2();
    const double s = h.sigma_n_uT * h.sigma_n_uT;
    // s / S_j, capped at e^69 ~ 1e30: such a function is pinned to zero either way, and a larger
    // ratio would overflow the Cholesky factor's squares.
    Eigen::VectorXd r(omega2.size());
    const double log_c = std::log(h.sigma_f_uT * h.sigma_f_uT * 2 * kPi * ell * ell);
    for (Eigen::Index j = 0; j < r.size(); ++j) r[j] = std::exp(std::min(std::log(s) - (log_c - 0.5 * ell * ell * omega2[j]), 69.0));
    const std::vector<Bin>& bins = *comp_bins[static_cast<std::size_t>(c)];
    const std::vector<Square> tiles = squares(bins, anchor, T, T + 3 * ell);
    Acc acc{std::vector<double>(n_cells, 0.0), std::vector<double>(n_cells, 0.0), std::vector<double>(n_cells, 0.0)};
    std::vector<std::size_t> cells;
    std::vector<double> hat;
    for (const Square& t : tiles) {
      cells.clear();
      hat.clear();
      const int ix_lo = std::max(0, static_cast<int>(std::floor((t.c_m.x() - T - g.x0_m) / g.cell_m)));
      const int ix_hi = std::min(g.nx - 1, static_cast<int>(std::ceil((t.c_m.x() + T - g.x0_m) / g.cell_m)));
      const int iy_lo = std::max(0, static_cast<int>(std::floor((t.c_m.y() - T - g.y0_m) / g.cell_m)));
      const int iy_hi = std::min(g.ny - 1, static_cast<int>(std::ceil((t.c_m.y() + T - g.y0_m) / g.cell_m)));
      for (int iy = iy_lo; iy <= iy_hi; ++iy)
        for (int ix = ix_lo; ix <= ix_hi; ++ix) {
          if (!map.valid(ix, iy)) continue;
          const Eigen::Vector2d d = g.cell_centre_m(ix, iy) - t.c_m;
          const double w = std::max(0.0, 1 - std::abs(d.x()) / T) * std::max(0.0, 1 - std::abs(d.y()) / T);
          if (w <= 0) continue;
          cells.push_back(static_cast<std::size_t>(g.linear_index(ix, iy)));
          hat.push_back(w);
        }
      if (cells.empty()) continue;
      Eigen::MatrixXd Phi(static_cast<Eigen::Index>(t.bins.size()), basis.m());
      Eigen::VectorXd y(static_cast<Eigen::Index>(t.bins.size()));
      for (std::size_t k = 0; k < t.bins.size(); ++k) {
        const Bin& b = bins[static_cast<std::size_t>(t.bins[k])];
        basis.eval(b.p_m - t.c_m, Phi.row(static_cast<Eigen::Index>(k)));
        y[static_cast<Eigen::Index>(k)] = b.y[c];
      }
      Eigen::MatrixXd Z = Eigen::MatrixXd::Zero(basis.m(), basis.m());
      Z.selfadjointView<Eigen::Lower>().rankUpdate(Phi.transpose());
      Z.diagonal() += r;
      const Eigen::LLT<Eigen::MatrixXd> llt(Z.selfadjointView<Eigen::Lower>());
      if (llt.info() != Eigen::Success) throw std::runtime_error("fit_field_gp: a tile's posterior is not positive definite");
      const Eigen::VectorXd alpha = llt.solve(Phi.transpose() * y);
      Eigen::MatrixXd Phi_s(basis.m(), static_cast<Eigen::Index>(cells.size()));
      for (std::size_t k = 0; k < cells.size(); ++k) {
        const int ix = static_cast<int>(cells[k] % static_cast<std::size_t>(g.nx));
        const int iy = static_cast<int>(cells[k] / static_cast<std::size_t>(g.nx));
        basis.eval(g.cell_centre_m(ix, iy) - t.c_m, Phi_s.col(static_cast<Eigen::Index>(k)));
      }
      const Eigen::VectorXd mean = Phi_s.transpose() * alpha;
      const Eigen::VectorXd var = s * llt.matrixL().solve(Phi_s).colwise().squaredNorm().transpose();
      for (std::size_t k = 0; k < cells.size(); ++k) {
        const auto kk = static_cast<Eigen::Index>(k);
        const double w = hat[k] / std::max(var[kk], 1e-12);
        acc.mean[cells[k]] += w * mean[kk];
        acc.var[cells[k]] += w * var[kk];
        acc.w[cells[k]] += w;
      }
    }
    rep.tiles[static_cast<std::size_t>(c)] = static_cast<int>(tiles.size());
    rep.basis_per_tile[static_cast<std::size_t>(c)] = basis.m();
    return acc;
  };
  std::array<Acc, kComponents> acc;
  {
    std::future<Acc> a1 = std::async(std::launch::async, predict_component, 1);
    acc[0] = predict_component(0);
    acc[2] = predict_component(2);
    acc[1] = a1.get();
  }
  for (int iy = 0; iy < g.ny; ++iy)
    for (int ix = 0; ix < g.nx; ++ix) {
      if (!map.valid(ix, iy)) continue;
      const auto c = static_cast<std::size_t>(g.linear_index(ix, iy));
      if (!(acc[0].w[c] > 0 && acc[1].w[c] > 0 && acc[2].w[c] > 0)) continue;  // no tile reaches it: kept as it was
      Eigen::Vector3d B, var;
      for (int k = 0; k < kComponents; ++k) {
        B[k] = mu[k] + acc[static_cast<std::size_t>(k)].mean[c] / acc[static_cast<std::size_t>(k)].w[c];
        var[k] = acc[static_cast<std::size_t>(k)].var[c] / acc[static_cast<std::size_t>(k)].w[c];
      }
      const int count_c = map.sample_count(ix, iy);
      map.set_cell(ix, iy, B, count_c, count_c > 0 ? *map.spread_uT(ix, iy) : 0.0);
      map.set_field_sd(ix, iy, std::sqrt(var.sum() / kComponents));
      ++rep.cells_predicted;
    }
  map.meta.creation.field_model = kFieldModelGp;
  rep.predict_s = seconds_since(t_pred);
  return rep;
}

}  // namespace mfm::map
