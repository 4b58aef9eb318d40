#include "mfm/pdr/pdr_run.hpp"

#include <GeographicLib/LocalCartesian.hpp>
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
#include "mfm/io/text_file.hpp"

namespace mfm::pdr {
namespace {

/// Index of the sample nearest to t in a time-ordered stream (streams are non-empty).
template <class Sample>
std::size_t nearest(const std::vector<Sample>& s, double t) {
  const auto it = std::lower_bound(s.begin(), s.end(), t, [](const Sample& a, double x) { return a.t_s < x; });
  if (it == s.begin()) return 0;
  if (it == s.end()) return s.size() - 1;
  const std::size_t i = static_cast<std::size_t>(it - s.begin());
  return (t - s[i - 1].t_s) <= (s[i].t_s - t) ? i - 1 : i;
}

/// The phone's own device heading at sample time t from the source asked for, or false.
bool phone_heading_at(const io::Recording& rec, const Eigen::Matrix3d& C_b_n_pdr, double t, bool use_orientation,
                      const PdrRunOptions& o, double* psi) {
  if (use_orientation) {
    const auto& q = rec.orientation[nearest(rec.orientation, t)];
    return std::abs(q.t_s - t) <= 0.1 && heading_from_orientation(q.q_b_n, o.declination_rad, psi);
  }
  const auto& m = rec.mag_uT[nearest(rec.mag_uT, t)];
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
double phone_heading(const io::Recording& rec, const std::vector<HeadingHistory>& history, const PdrRunOptions& o,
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

PdrTrackEpoch snapshot(const Pdrd& pdr, double t, PdrMotion motion, const EpochNote& note) {
  PdrTrackEpoch e;
  e.t_s = t;
  e.p_n_m = pdr.position_n_m();
  e.p_n_m.head<2>() += note.offset_xy_m;
  e.note = note;
  double psi = std::numeric_limits<double>::quiet_NaN(), sig = std::numeric_limits<double>::quiet_NaN();
  pdr.heading_rad(&psi);
  pdr.heading_sigma_rad(&sig);
  e.heading_rad = psi;
  e.heading_sigma_rad = sig;
  e.P_xy_m2 = pdr.position_covariance_xy_m2();
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> es(e.P_xy_m2, Eigen::EigenvaluesOnly);
  e.sigma_m = std::sqrt(std::max(0.0, es.eigenvalues().maxCoeff()));
  e.step_scale = pdr.step_scale();
  e.C_b_n = pdr.filter().nominal.ins.C_b_n;
  e.motion = motion;
  return e;
}

}  // namespace

const char* motion_name(PdrMotion m) {
  switch (m) {
    case PdrMotion::Aligning: return "aligning";
    case PdrMotion::Still: return "still";
    case PdrMotion::Walking: return "walking";
    case PdrMotion::Moving: return "moving";
  }
  return "unknown";
}

PdrTrack run_pdr(const io::Recording& rec, const PdrRunOptions& o, const EpochHook& hook) {
  if (rec.acc_mps2.empty() || rec.gyro_radps.empty())
    throw std::invalid_argument("the recording needs accelerometer and gyroscope samples");
  if (!(o.output_rate_hz > 0) || !std::isfinite(o.output_rate_hz))
    throw std::invalid_argument("output rate must be positive");
  const double t_first = std::max(rec.acc_mps2.front().t_s, rec.gyro_radps.front().t_s);
  const double t_last = std::min(rec.acc_mps2.back().t_s, rec.gyro_radps.back().t_s);
  if (o.start_time_s && (*o.start_time_s < t_first || *o.start_time_s > t_last)) {
    std::ostringstream m;
    m << "start time " << *o.start_time_s << " s is outside the IMU data (" << t_first << " .. " << t_last << " s)";
    throw std::invalid_argument(m.str());
  }

  Pdrd pdr(o.params);
  pdr.set_start(Eigen::Vector3d(o.start_xy_m.x(), o.start_xy_m.y(), 0.0), o.start_heading_rad.value_or(0.0),
                o.start_heading_rad ? o.start_heading_sigma_rad : kPi<double>);
  ImuSynchronizer<double> sync(o.params.max_gap_s);
  PdrTrack track;
  bool started = false;
  double next_output_t = 0;
  const double output_dt = 1.0 / o.output_rate_hz;

  EpochNote note;                       // the hook's latest
  std::optional<EpochNote> held;        // an event note waiting for the next output epoch
  std::vector<HeadingHistory> history;  // epochs of the last heading_prior_window_s before the start
  std::size_t history_begin = 0;
  std::size_t im = 0;  // magnetometer samples go to the PDR up to each epoch's time (gyro bias at rest)
  auto on_epoch = [&](const ImuEpoch<double>& e) {
    for (; im < rec.mag_uT.size() && rec.mag_uT[im].t_s <= e.t_s; ++im) pdr.push_magnetometer(rec.mag_uT[im].t_s, rec.mag_uT[im].v);
    const auto r = pdr.push(e);
    if (r.status == PdrStatus::Aligning || r.status == PdrStatus::InvalidInput || !pdr.aligned()) return;
    if (!started) {
      if (track.aligned_at_s == 0) track.aligned_at_s = e.t_s;
      if (!o.start_heading_rad) {
        double psi = 0;
        if (pdr.heading_rad(&psi)) history.push_back({e.t_s, psi, pdr.filter().nominal.ins.C_b_n});
        while (history_begin < history.size() && history[history_begin].t_s < e.t_s - o.heading_prior_window_s)
          ++history_begin;
        if (history_begin > 4096) {  // keep the buffer short
          history.erase(history.begin(), history.begin() + static_cast<std::ptrdiff_t>(history_begin));
          history_begin = 0;
        }
      }
      if (o.start_time_s && e.t_s < *o.start_time_s) return;
      // The start: position, heading.
      pdr.set_position_xy(o.start_xy_m, o.start_sigma_m);
      if (o.start_heading_rad) {
        pdr.set_heading(*o.start_heading_rad, o.start_heading_sigma_rad);
        track.heading_source = "caller";
        track.start_heading_rad = *o.start_heading_rad;
      } else {
        if (history.empty())
          throw std::invalid_argument("the device heading is undefined at the start (phone facing down?)");
        const std::vector<HeadingHistory> window(history.begin() + static_cast<std::ptrdiff_t>(history_begin), history.end());
        const double psi = phone_heading(rec, window, o, &track.heading_source);
        pdr.set_heading(psi, o.heading_prior_sigma_rad);
        track.start_heading_rad = psi;
      }
      started = true;
      track.start_time_s = e.t_s;
      next_output_t = e.t_s;
    }
    if (hook) {
      note.event = false;
      hook(pdr, e.t_s, r.motion, &note);
      if (note.event) held = note;
    }
    if (e.t_s + 1e-9 >= next_output_t) {
      EpochNote out = note;
      if (held) {  // the event's state and score, with the current offset
        out.match = held->match;
        out.match_score = held->match_score;
        held.reset();
      }
      track.epochs.push_back(snapshot(pdr, e.t_s, r.motion, out));
      while (next_output_t <= e.t_s + 1e-9) next_output_t += output_dt;
    }
  };

  // Merge the two streams in time order into the synchroniser, taking epochs as they become ready.
  std::size_t ia = 0, ig = 0;
  ImuEpoch<double> epoch;
  while (ia < rec.acc_mps2.size() || ig < rec.gyro_radps.size()) {
    const bool take_acc = ig >= rec.gyro_radps.size() ||
                          (ia < rec.acc_mps2.size() && rec.acc_mps2[ia].t_s <= rec.gyro_radps[ig].t_s);
    if (take_acc) {
      sync.push_acc(rec.acc_mps2[ia].t_s, rec.acc_mps2[ia].v);
      ++ia;
    } else {
      sync.push_gyro(rec.gyro_radps[ig].t_s, rec.gyro_radps[ig].v);
      ++ig;
    }
    while (sync.pop(&epoch)) on_epoch(epoch);
  }
  if (!pdr.aligned()) throw std::invalid_argument("the phone never aligned (no near-still period and too little data)");
  if (!started) throw std::invalid_argument("no IMU epoch at or after the start time");
  track.counters = pdr.counters();
  track.sync = sync.counters();
  return track;
}

void write_track_csv(const PdrTrack& track, const std::filesystem::path& path, const std::string& mode_name,
                     const std::optional<io::GeodeticOrigin>& origin, bool overwrite) {
  if (std::filesystem::exists(path) && !overwrite)
    throw std::runtime_error(path.string() + ": already exists (use --force to replace it)");
  std::ostringstream out;
  out << std::setprecision(10);
  out << "t_s,x_m,y_m,";
  if (origin) out << "lat_deg,lon_deg,";
  out << "heading_deg,heading_sigma_deg,sigma_m,step_scale,mode,motion,match,match_score\n";
  std::optional<GeographicLib::LocalCartesian> enu;
  if (origin) enu.emplace(origin->lat_deg, origin->lon_deg, origin->height_m);
  for (const auto& e : track.epochs) {
    out << e.t_s << ',' << e.p_n_m.x() << ',' << e.p_n_m.y() << ',';
    if (enu) {
      double lat = 0, lon = 0, h = 0;
      enu->Reverse(e.p_n_m.x(), e.p_n_m.y(), 0.0, lat, lon, h);
      out << std::setprecision(12) << lat << ',' << lon << ',' << std::setprecision(10);
    }
    out << compass_from_enu_yaw(e.heading_rad) * kRadToDeg<double> << ',' << e.heading_sigma_rad * kRadToDeg<double>
        << ',' << e.sigma_m << ',' << e.step_scale << ',' << mode_name << ',' << motion_name(e.motion) << ','
        << e.note.match << ',';
    if (std::isfinite(e.note.match_score)) out << e.note.match_score;
    out << '\n';
  }
  io::write_file_atomic(path, out.str());
}

}  // namespace mfm::pdr
