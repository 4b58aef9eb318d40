#pragma once
/// @file sim/sensors.hpp
/// Error models of the simulated sensors: a phone's IMU and magnetometer, and a foot-mounted IMU.

#include <Eigen/Core>
#include <string>
#include <vector>

#include "mfm/sim/rng.hpp"

namespace mfm::sim {

/// Error characteristics of one inertial sensor triad.
struct ImuSpec {
  double rate_hz = 100;
  double gyro_noise_dps_rthz = 0.010;    ///< white noise density [deg/s/sqrt(Hz)]
  double gyro_bias_dps = 0.05;           ///< turn-on bias, 1 sigma per axis (after the OS's calibration)
  double gyro_bias_walk_dph_rths = 10;   ///< bias random walk [deg/h/sqrt(s)]
  double gyro_scale = 0.005;             ///< scale-factor and misalignment, 1 sigma
  double acc_noise_ug_rthz = 180;        ///< white noise density [ug/sqrt(Hz)]
  double acc_bias_mps2 = 0.05;           ///< turn-on bias, 1 sigma per axis
  double acc_bias_walk_mps2_rths = 2e-4; ///< bias random walk
  double acc_scale = 0.005;
  double time_jitter_s = 0.0005;         ///< timestamp jitter, 1 sigma
};

/// A phone model: its IMU, its magnetometer, and the range of its per-session hard-iron bias.
struct PhoneProfile {
  std::string name;          ///< short key, e.g. "pixel2"
  std::string manufacturer;
  std::string model;
  ImuSpec imu;
  double mag_rate_hz = 50;
  double mag_noise_uT = 0.4;        ///< white noise, 1 sigma per axis per sample
  double mag_quantum_uT = 0.06;     ///< output resolution
  double hard_iron_min_uT = 10;     ///< per-session hard-iron bias magnitude range
  double hard_iron_max_uT = 40;
  double soft_iron = 0.02;          ///< soft-iron / scale / misalignment, 1 sigma
};

/// The named phone profiles (at least the 8 of the paper's tests and the 2 of the IPIN logs).
const std::vector<PhoneProfile>& phone_profiles();
/// A profile by name; throws std::invalid_argument listing the known names.
const PhoneProfile& phone_profile(const std::string& name);
/// The foot-mounted IMU of the survey rig (ICM-20602 class, 200 Hz).
ImuSpec foot_imu_spec();

/// The errors of one triad in one session, drawn from an ImuSpec.
struct ImuErrors {
  Eigen::Vector3d gyro_bias_radps = Eigen::Vector3d::Zero();
  Eigen::Vector3d acc_bias_mps2 = Eigen::Vector3d::Zero();
  Eigen::Matrix3d gyro_M = Eigen::Matrix3d::Identity();  ///< measured = M * true + bias
  Eigen::Matrix3d acc_M = Eigen::Matrix3d::Identity();
};
ImuErrors draw_imu_errors(const ImuSpec& spec, Rng& rng);

/// The magnetometer errors of one session: m = S * B_b + hard_iron + noise.
struct MagErrors {
  Eigen::Vector3d hard_iron_uT = Eigen::Vector3d::Zero();
  Eigen::Matrix3d soft_iron = Eigen::Matrix3d::Identity();
};
MagErrors draw_mag_errors(const PhoneProfile& phone, Rng& rng);

}  // namespace mfm::sim
