#pragma once
/// @file io/recording.hpp
/// A recording: one walk's sensor streams at their native rates, with metadata (docs/formats.md).
///
/// On disk a recording is a directory of CSV streams and a `meta.json`. Required: acc.csv,
/// gyro.csv, mag.csv, meta.json. Optional: foot_imu.csv, orientation.csv, landmarks.csv,
/// reference_poses.csv, truth.csv, truth_field.csv, truth_foot.csv, wifi.csv. All times are seconds on one common clock; all positions are
/// local ENU metres about `meta.origin`; all quaternions are q_b_n (body to navigation).

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace mfm::io {

/// A 3-axis sample of the phone: accelerometer [m/s^2], gyroscope [rad/s] or magnetometer [uT],
/// in the phone body frame (Android device axes).
struct Vec3Sample {
  double t_s = 0;
  Eigen::Vector3d v = Eigen::Vector3d::Zero();
};

/// A foot-mounted IMU sample, in the foot IMU's own body frame.
struct ImuSample {
  double t_s = 0;
  Eigen::Vector3d acc_mps2 = Eigen::Vector3d::Zero();
  Eigen::Vector3d gyro_radps = Eigen::Vector3d::Zero();
};

/// The phone's own orientation estimate (Android rotation vector): kept for reference and for
/// rough priors only, never used as truth.
struct OrientationSample {
  double t_s = 0;
  Eigen::Quaterniond q_b_n = Eigen::Quaterniond::Identity();
};

/// A landmark or control point: the walker passed the known point p_n at time t.
struct Landmark {
  double t_s = 0;
  Eigen::Vector2d p_n_m = Eigen::Vector2d::Zero();  ///< x east, y north [m]
  int floor = 0;
};

/// A full pose of the phone: position of the body origin in n, and attitude q_b_n.
struct PoseSample {
  double t_s = 0;
  Eigen::Vector3d p_n_m = Eigen::Vector3d::Zero();
  Eigen::Quaterniond q_b_n = Eigen::Quaterniond::Identity();
};

/// One access point heard in a Wi-Fi scan: every reading of one scan has the scan's time.
struct WifiReading {
  double t_s = 0;
  std::uint64_t bssid = 0;  ///< the access point's MAC address (48 bits)
  double freq_MHz = 0;      ///< channel centre frequency
  double rss_dBm = 0;       ///< received signal strength
};

/// A BSSID as text: six lower-case hex pairs separated by ':' ("20:23:00:00:00:01").
std::string format_bssid(std::uint64_t bssid);
/// Parses a BSSID written as six hex pairs separated by ':' (either case); nothing if malformed.
std::optional<std::uint64_t> parse_bssid(std::string_view text);

struct GeodeticOrigin {
  double lat_deg = 0;   ///< WGS-84 latitude
  double lon_deg = 0;   ///< WGS-84 longitude
  double height_m = 0;  ///< ellipsoidal height of the local frame's origin
};
/// Same origin: same local frame (exact comparison: origins are copied, never recomputed).
inline bool operator==(const GeodeticOrigin& a, const GeodeticOrigin& b) {
  return a.lat_deg == b.lat_deg && a.lon_deg == b.lon_deg && a.height_m == b.height_m;
}
inline bool operator!=(const GeodeticOrigin& a, const GeodeticOrigin& b) { return !(a == b); }

struct DeviceInfo {
  std::string manufacturer;
  std::string model;
  int android_api = 0;  ///< 0 when unknown
};

struct RecordingMeta {
  DeviceInfo device;
  std::optional<GeodeticOrigin> origin;
  std::string building;             ///< free text, may be empty
  std::string provenance_json = "{}";  ///< free-form JSON object, kept verbatim
};

struct Recording {
  RecordingMeta meta;
  std::vector<Vec3Sample> acc_mps2;    ///< required
  std::vector<Vec3Sample> gyro_radps;  ///< required
  std::vector<Vec3Sample> mag_uT;      ///< required, raw (uncalibrated) magnetometer
  std::vector<ImuSample> foot_imu;                ///< optional
  std::vector<OrientationSample> orientation;     ///< optional, phone's own estimate
  std::vector<Landmark> landmarks;                ///< optional
  std::vector<PoseSample> reference_poses;        ///< optional, external pose source
  std::vector<PoseSample> truth;                  ///< optional, simulation ground truth
  std::vector<Vec3Sample> truth_field_n_uT;       ///< optional, true field in n at the phone (simulation)
  std::vector<PoseSample> truth_foot;             ///< optional, true pose of the foot IMU (simulation)
  std::vector<WifiReading> wifi;                  ///< optional, Wi-Fi scans (time non-decreasing)
};

/// Name of the navigation frame in every file's metadata (docs/formats.md, "Frames").
inline constexpr const char* kNavigationFrameName = "ENU";

/// Current version of the on-disk format written by write_recording().
inline constexpr int kRecordingFormatVersion = 1;

/// Reads and validates a recording directory. Throws InputError naming file, line and field.
Recording read_recording(const std::filesystem::path& dir);

/// Writes a recording directory atomically (nothing appears at `dir` unless all is written).
/// An existing `dir` is an error unless `overwrite`. Throws std::runtime_error, or InputError if
/// a required stream is empty or a stream's time does not increase strictly.
void write_recording(const Recording& rec, const std::filesystem::path& dir, bool overwrite);

/// Median sampling rate [Hz] of a stream's times (0 for fewer than two samples).
double median_rate_hz(const std::vector<double>& t_s);

/// The times [s] of a stream of samples (any of the sample types above).
template <class Sample>
std::vector<double> times_of(const std::vector<Sample>& samples) {
  std::vector<double> t(samples.size());
  for (std::size_t i = 0; i < samples.size(); ++i) t[i] = samples[i].t_s;
  return t;
}

}  // namespace mfm::io
