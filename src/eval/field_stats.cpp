#include "mfm/eval/field_stats.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

namespace mfm::eval {

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

struct MeanStd {
  double mean = 0, std = 0;
};

MeanStd mean_std(const std::vector<double>& x) {
  MeanStd r;
  if (x.empty()) return {kNaN, kNaN};
  for (double v : x) r.mean += v;
  r.mean /= static_cast<double>(x.size());
  double ss = 0;
  for (double v : x) ss += (v - r.mean) * (v - r.mean);
  r.std = std::sqrt(ss / static_cast<double>(x.size()));
  return r;
}

void check_profile(const FieldProfile& p) {
  if (p.s_m.size() != p.B_n_uT.size())
    throw std::invalid_argument("field profile: " + std::to_string(p.s_m.size()) + " distances but " +
                                std::to_string(p.B_n_uT.size()) + " field samples");
  if (p.s_m.size() < 2) throw std::invalid_argument("field profile: fewer than two samples");
  for (std::size_t i = 0; i < p.s_m.size(); ++i) {
    if (!std::isfinite(p.s_m[i]) || !p.B_n_uT[i].allFinite())
      throw std::invalid_argument("field profile: sample " + std::to_string(i) + " is not finite");
    if (i > 0 && p.s_m[i] < p.s_m[i - 1])
      throw std::invalid_argument("field profile: distance decreases at sample " + std::to_string(i));
  }
}

/// Linear interpolation of a sorted time series at t: index k with t_k <= t <= t_{k+1}, advanced
/// monotonically by the caller (queries in increasing t). Returns false outside [t_0, t_last].
template <class Sample>
bool bracket(const std::vector<Sample>& v, double t, std::size_t& k, double& w) {
  if (v.empty() || t < v.front().t_s || t > v.back().t_s) return false;
  while (k + 1 < v.size() && v[k + 1].t_s < t) ++k;
  if (k + 1 >= v.size()) {  // t == last time
    k = v.size() - 1;
    w = 0;
    return true;
  }
  const double dt = v[k + 1].t_s - v[k].t_s;
  w = dt > 0 ? (t - v[k].t_s) / dt : 0.0;
  return true;
}

/// The span and sample selection shared by calibrate_mag_over_landmarks and profile_from_landmarks.
/// Calls f(mag index, C_b_n, s_m) for each magnetometer sample used.
template <class F>
void for_each_landmark_sample(const io::Recording& rec, F&& f) {
  if (rec.landmarks.size() < 2) throw std::invalid_argument("recording: fewer than two landmarks");
  if (rec.orientation.size() < 2) throw std::invalid_argument("recording: no orientation stream");
  std::vector<io::Landmark> lm = rec.landmarks;
  std::stable_sort(lm.begin(), lm.end(), [](const io::Landmark& a, const io::Landmark& b) { return a.t_s < b.t_s; });
  std::vector<double> S(lm.size(), 0.0);  // distance at each landmark
  for (std::size_t k = 1; k < lm.size(); ++k) S[k] = S[k - 1] + (lm[k].p_n_m - lm[k - 1].p_n_m).norm();

  const double t0 = std::max(lm.front().t_s, rec.orientation.front().t_s);
  const double t1 = std::min(lm.back().t_s, rec.orientation.back().t_s);
  std::size_t kl = 0, ko = 0, used = 0;
  for (std::size_t i = 0; i < rec.mag_uT.size(); ++i) {
    const double t = rec.mag_uT[i].t_s;
    if (t < t0 || t > t1) continue;
    double wl = 0, wo = 0;
    if (!bracket(lm, t, kl, wl) || !bracket(rec.orientation, t, ko, wo)) continue;
    const double s = kl + 1 < lm.size() ? S[kl] + wl * (S[kl + 1] - S[kl]) : S[kl];
    const Eigen::Quaterniond& qa = rec.orientation[ko].q_b_n;
    const Eigen::Quaterniond q =
        ko + 1 < rec.orientation.size() ? qa.slerp(wo, rec.orientation[ko + 1].q_b_n) : qa;
    f(i, q.normalized().toRotationMatrix(), s);
    ++used;
  }
  if (used == 0) throw std::invalid_argument("recording: no magnetometer sample between the landmarks");
}

}  // namespace

FieldProfile resample_profile(const FieldProfile& p, double step_m) {
  check_profile(p);
  if (!(step_m > 0)) throw std::invalid_argument("field profile: resampling step must be positive");
  // Runs of equal s replaced by their mean field.
  std::vector<double> s;
  std::vector<Eigen::Vector3d> B;
  for (std::size_t i = 0; i < p.s_m.size();) {
    std::size_t j = i;
    Eigen::Vector3d sum = Eigen::Vector3d::Zero();
    while (j < p.s_m.size() && p.s_m[j] == p.s_m[i]) sum += p.B_n_uT[j++];
    s.push_back(p.s_m[i]);
    B.push_back(sum / static_cast<double>(j - i));
    i = j;
  }
  FieldProfile out;
  const double len = s.back() - s.front();
  const auto n = static_cast<std::size_t>(std::floor(len / step_m + 1e-9)) + 1;
  out.s_m.reserve(n);
  out.B_n_uT.reserve(n);
  std::size_t k = 0;
  for (std::size_t j = 0; j < n; ++j) {
    const double sj = s.front() + static_cast<double>(j) * step_m;
    while (k + 2 < s.size() && s[k + 1] < sj) ++k;
    if (s.size() == 1) {
      out.B_n_uT.push_back(B[0]);
    } else {
      const double w = std::clamp((sj - s[k]) / (s[k + 1] - s[k]), 0.0, 1.0);
      out.B_n_uT.push_back((1 - w) * B[k] + w * B[k + 1]);
    }
    out.s_m.push_back(sj);
  }
  return out;
}

double correlation_length(const std::vector<double>& x, double step_m) {
  if (x.size() < 2) return kNaN;
  const double mean = mean_std(x).mean;
  std::vector<double> d(x.size());
  double c0 = 0;
  for (std::size_t j = 0; j < x.size(); ++j) {
    d[j] = x[j] - mean;
    c0 += d[j] * d[j];
  }
  if (!(c0 > 0)) return kNaN;
  const double target = std::exp(-1.0);
  double r_prev = 1.0;
  for (std::size_t L = 1; L < x.size(); ++L) {
    double c = 0;
    for (std::size_t j = 0; j + L < x.size(); ++j) c += d[j] * d[j + L];
    const double r = c / c0;
    if (r < target) {
      const double frac = (r_prev - target) / (r_prev - r);
      return (static_cast<double>(L - 1) + frac) * step_m;
    }
    r_prev = r;
  }
  return kNaN;
}

FieldStats field_stats(const FieldProfile& profile, const FieldStatsOptions& options) {
  if (!(options.trend_window_m > 0)) throw std::invalid_argument("field stats: trend window must be positive");
  const FieldProfile p = resample_profile(profile, options.step_m);
  const std::size_t n = p.s_m.size();
  std::vector<double> mag(n), up(n), hor(n);
  for (std::size_t j = 0; j < n; ++j) {
    mag[j] = p.B_n_uT[j].norm();
    up[j] = p.B_n_uT[j].z();
    hor[j] = p.B_n_uT[j].head<2>().norm();
  }
  FieldStats st;
  st.samples = n;
  st.length_m = profile.s_m.back() - profile.s_m.front();
  const MeanStd m = mean_std(mag), u = mean_std(up), h = mean_std(hor);
  st.mean_magnitude_uT = m.mean;
  st.std_magnitude_uT = m.std;
  st.mean_vertical_uT = u.mean;
  st.std_vertical_uT = u.std;
  st.mean_horizontal_uT = h.mean;
  st.std_horizontal_uT = h.std;
  st.corr_length_m = correlation_length(mag, options.step_m);

  const auto half = static_cast<std::size_t>(std::lround(options.trend_window_m / (2 * options.step_m)));
  st.std_magnitude_detrended_uT = kNaN;
  st.corr_length_detrended_m = kNaN;
  if (n >= 2 * half + 2) {
    std::vector<double> prefix(n + 1, 0.0);
    for (std::size_t j = 0; j < n; ++j) prefix[j + 1] = prefix[j] + mag[j];
    std::vector<double> res;
    res.reserve(n - 2 * half);
    const double w = static_cast<double>(2 * half + 1);
    for (std::size_t j = half; j + half < n; ++j) res.push_back(mag[j] - (prefix[j + half + 1] - prefix[j - half]) / w);
    st.detrended_samples = res.size();
    st.std_magnitude_detrended_uT = mean_std(res).std;
    st.corr_length_detrended_m = correlation_length(res, options.step_m);
  }
  return st;
}

FieldProfile profile_from_truth(const io::Recording& rec) {
  if (rec.truth.size() < 2) throw std::invalid_argument("recording: no truth stream (needs two samples or more)");
  if (rec.truth_field_n_uT.empty()) throw std::invalid_argument("recording: no truth_field stream");
  std::vector<double> S(rec.truth.size(), 0.0);
  for (std::size_t k = 1; k < rec.truth.size(); ++k)
    S[k] = S[k - 1] + (rec.truth[k].p_n_m.head<2>() - rec.truth[k - 1].p_n_m.head<2>()).norm();
  FieldProfile out;
  std::size_t k = 0;
  for (const auto& f : rec.truth_field_n_uT) {
    double w = 0;
    if (!bracket(rec.truth, f.t_s, k, w)) continue;
    out.s_m.push_back(k + 1 < S.size() ? S[k] + w * (S[k + 1] - S[k]) : S[k]);
    out.B_n_uT.push_back(f.v);
  }
  if (out.s_m.size() < 2) throw std::invalid_argument("recording: fewer than two truth_field samples within truth");
  return out;
}

MagCalibrationResult<double> calibrate_mag_over_landmarks(const io::Recording& rec,
                                                          const MagCalibrationOptions<double>& options) {
  MagCalibrationAccumulator<double> acc;
  for_each_landmark_sample(rec, [&](std::size_t i, const Eigen::Matrix3d& C_b_n, double) {
    acc.add(C_b_n, rec.mag_uT[i].v);
  });
  return calibrate_mag_bias(acc, options);
}

FieldProfile profile_from_landmarks(const io::Recording& rec, const Eigen::Vector3d& bias_b_uT) {
  FieldProfile out;
  for_each_landmark_sample(rec, [&](std::size_t i, const Eigen::Matrix3d& C_b_n, double s) {
    out.s_m.push_back(s);
    out.B_n_uT.push_back(C_b_n * (rec.mag_uT[i].v - bias_b_uT));  // Eq. 5
  });
  return out;
}

}  // namespace mfm::eval
