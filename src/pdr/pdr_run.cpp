#include "mfm/pdr/pdr_run.hpp"

#include "mfm/match/mfm_run.hpp"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <limits>
#include <sstream>
#include <stdexcept>

#include "mfm/frames.hpp"
#include "mfm/heading_prior.hpp"
#include "mfm/imu_sync.hpp"
#include "mfm/io/time_series.hpp"

namespace mfm::pdr {
namespace {

/// The phone's own device heading at sample time t from the source asked for, or false.
bool phone_heading_at(const io::Recording& rec, const Eigen::Matrix3d& C_b_n_pdr, double t, bool use_orientation,
                      const StartOptions& o, double* psi) {
  if (use_orientation) {
    const auto& q = rec.orientation[io::nearest_index(rec.orientation, t)];
    return std::abs(q.t_s - t) <= 0.1 && heading_from_orientation(q.q_b_n, o.declination_rad, psi);
  }
  const auto& m = rec.mag_uT[io::nearest_index(rec.mag_uT, t)];
  return std::abs(m.t_s - t) <= 0.1 &&
         heading_from_magnetometer<double>(C_b_n_pdr, m.v, o.declination_rad, psi);
}

/// The PDR's device heading and attitude at one epoch before the start.
struct HeadingHistory {
  double t_s;
  double psi_pdr;
  Eigen::Matrix3d C_b_n;
};

/// The phone's own heading at the start time t0: the PDR heading at t0 plus the circular mean of
/// (phone heading - PDR heading) over the history (the epochs of the last heading_prior_window_s,
/// the last one being t0). Sets `source_name`.
double phone_heading(const io::Recording& rec, const std::vector<HeadingHistory>& history, const StartOptions& o,
                     std::string* source_name) {
  const bool use_orientation =
      o.heading_source == HeadingSource::Orientation || (o.heading_source == HeadingSource::Auto && !rec.orientation.empty());
  if (use_orientation && rec.orientation.empty())
    throw std::invalid_argument("the recording has no orientation stream for the initial heading (give a heading)");
  if (!use_orientation && rec.mag_uT.empty())
    throw std::invalid_argument("the recording has no magnetometer stream for the initial heading");
  *source_name = use_orientation ? "orientation" : "magnetometer";
  double s = 0, c = 0;
  int n = 0;
  for (const auto& h : history) {
    double psi = 0;
    if (!phone_heading_at(rec, h.C_b_n, h.t_s, use_orientation, o, &psi)) continue;
    const double d = wrap_pi(psi - h.psi_pdr);
    s += std::sin(d);
    c += std::cos(d);
    ++n;
  }
  if (n == 0 || std::hypot(s, c) < 1e-9 * n)
    throw std::invalid_argument("no usable " + *source_name + " sample near t = " + std::to_string(history.back().t_s) +
                                " s for the initial heading");
  return wrap_pi(history.back().psi_pdr + std::atan2(s, c));
}

}  // namespace

LocatorStart<double> locator_start(const io::Recording& rec, const PdrParams<double>& params, const StartOptions& o,
                                   std::string* source) {
  if (rec.acc_mps2.empty() || rec.gyro_radps.empty())
    throw std::invalid_argument("the recording needs accelerometer and gyroscope samples");
  const double t_first = std::max(rec.acc_mps2.front().t_s, rec.gyro_radps.front().t_s);
  const double t_last = std::min(rec.acc_mps2.back().t_s, rec.gyro_radps.back().t_s);
  if (o.start_time_s && (*o.start_time_s < t_first || *o.start_time_s > t_last)) {
    std::ostringstream m;
    m << "start time " << *o.start_time_s << " s is outside the IMU data (" << t_first << " .. " << t_last << " s)";
    throw std::invalid_argument(m.str());
  }
  LocatorStart<double> start;
  if (o.start_time_s) start.t_s = *o.start_time_s;
  start.p_xy_m = o.start_xy_m;
  start.sigma_m = o.start_sigma_m;
  if (o.start_heading_rad) {
    start.heading_rad = *o.start_heading_rad;
    start.heading_sigma_rad = o.start_heading_sigma_rad;
    start.heading_at_alignment = true;
    *source = "caller";
    return start;
  }
  if (o.heading_source == HeadingSource::None) {
    start.heading_rad = 0.0;
    start.heading_sigma_rad = kPi<double>;
    start.heading_at_alignment = false;
    *source = "none";
    return start;
  }
  // The phone's own heading: the PDR up to the start, as the Locator runs it (the magnetometer
  // up to each epoch feeds the rest gyro bias before the epoch), with the heading history of the
  // last heading_prior_window_s.
  Pdrd pdr(params);
  pdr.set_start(Eigen::Vector3d(o.start_xy_m.x(), o.start_xy_m.y(), 0.0), 0.0, kPi<double>);
  ImuSynchronizer<double> sync(params.max_gap_s);
  std::vector<HeadingHistory> history;  // epochs of the last heading_prior_window_s before the start
  std::size_t history_begin = 0;
  std::size_t im = 0;
  bool started = false;
  auto on_epoch = [&](const ImuEpoch<double>& e) {
    for (; im < rec.mag_uT.size() && rec.mag_uT[im].t_s <= e.t_s; ++im) pdr.push_magnetometer(rec.mag_uT[im].t_s, rec.mag_uT[im].v);
    const auto r = pdr.push(e);
    if (r.status == PdrStatus::Aligning || r.status == PdrStatus::InvalidInput || !pdr.aligned()) return;
    double psi = 0;
    if (pdr.heading_rad(&psi)) history.push_back({e.t_s, psi, pdr.filter().nominal.ins.C_b_n});
    while (history_begin < history.size() && history[history_begin].t_s < e.t_s - o.heading_prior_window_s)
      ++history_begin;
    if (history_begin > 4096) {  // keep the buffer short
      history.erase(history.begin(), history.begin() + static_cast<std::ptrdiff_t>(history_begin));
      history_begin = 0;
    }
    if (o.start_time_s && e.t_s < *o.start_time_s) return;
    if (history.empty()) throw std::invalid_argument("the device heading is undefined at the start (phone facing down?)");
    const std::vector<HeadingHistory> window(history.begin() + static_cast<std::ptrdiff_t>(history_begin), history.end());
    start.heading_rad = phone_heading(rec, window, o, source);
    start.heading_sigma_rad = o.heading_prior_sigma_rad;
    start.heading_at_alignment = false;
    start.t_s = e.t_s;
    started = true;
  };
  std::size_t ia = 0, ig = 0;
  ImuEpoch<double> epoch;
  while (!started && (ia < rec.acc_mps2.size() || ig < rec.gyro_radps.size())) {
    const bool take_acc = ig >= rec.gyro_radps.size() ||
                          (ia < rec.acc_mps2.size() && rec.acc_mps2[ia].t_s <= rec.gyro_radps[ig].t_s);
    if (take_acc) {
      sync.push_acc(rec.acc_mps2[ia].t_s, rec.acc_mps2[ia].v);
      ++ia;
    } else {
      sync.push_gyro(rec.gyro_radps[ig].t_s, rec.gyro_radps[ig].v);
      ++ig;
    }
    while (!started && sync.pop(&epoch)) on_epoch(epoch);
  }
  if (!pdr.aligned()) throw std::invalid_argument("the phone never aligned (no near-still period and too little data)");
  if (!started) throw std::invalid_argument("no IMU epoch at or after the start time");
  return start;
}

PdrTrack run_pdr(const io::Recording& rec, const PdrRunOptions& o) {
  match::MfmRunOptions mo;
  mo.locator.pdr = o.params;
  mo.locator.mode = LocateMode::kPdr;
  mo.locator.output_rate_hz = o.output_rate_hz;
  mo.start = o;
  return match::run_mfm(rec, nullptr, mo).track;
}

}  // namespace mfm::pdr
