#include "mfm/sim/sensors.hpp"

#include <stdexcept>

namespace mfm::sim {

namespace {

PhoneProfile make(const char* name, const char* manufacturer, const char* model, double imu_rate, double gyro_nd,
                  double gyro_bias, double acc_nd, double acc_bias, double mag_noise, double quantum, double hi_min,
                  double hi_max) {
  PhoneProfile p;
  p.name = name;
  p.manufacturer = manufacturer;
  p.model = model;
  p.imu.rate_hz = imu_rate;
  p.imu.gyro_noise_dps_rthz = gyro_nd;
  p.imu.gyro_bias_dps = gyro_bias;
  p.imu.acc_noise_ug_rthz = acc_nd;
  p.imu.acc_bias_mps2 = acc_bias;
  p.mag_noise_uT = mag_noise;
  p.mag_quantum_uT = quantum;
  p.hard_iron_min_uT = hi_min;
  p.hard_iron_max_uT = hi_max;
  return p;
}

}  // namespace

const std::vector<PhoneProfile>& phone_profiles() {
  // Orders of magnitude from the sensors' data sheets (BMI160, LSM6DS*, ICM-4x6xx; AK0991x, MMC5603)
  // and from the IPIN logs (SM-G930F: a hard-iron bias of about 60 uT on one axis).
  static const std::vector<PhoneProfile> profiles{
      make("pixel2", "Google", "Pixel 2", 100, 0.007, 0.05, 150, 0.04, 0.35, 0.06, 10, 35),
      make("pixel3", "Google", "Pixel 3", 100, 0.007, 0.04, 150, 0.04, 0.35, 0.06, 10, 35),
      make("mi8", "Xiaomi", "MI 8", 100, 0.010, 0.06, 180, 0.05, 0.45, 0.15, 15, 45),
      make("mate20", "HUAWEI", "LYA-L29", 100, 0.008, 0.05, 160, 0.05, 0.40, 0.06, 10, 40),
      make("oneplus6t", "OnePlus", "ONEPLUS A6013", 100, 0.010, 0.08, 200, 0.06, 0.50, 0.15, 15, 50),
      make("p10", "HUAWEI", "VTR-L29", 50, 0.012, 0.08, 200, 0.06, 0.50, 0.15, 15, 50),
      make("galaxy_s6", "samsung", "SM-G920F", 100, 0.012, 0.10, 220, 0.08, 0.60, 0.06, 20, 60),
      make("galaxy_s10", "samsung", "SM-G973F", 100, 0.007, 0.04, 140, 0.04, 0.35, 0.06, 10, 40),
      make("honor_v10", "HONOR", "BKL-L09", 100, 0.010, 0.07, 190, 0.06, 0.45, 0.15, 15, 45),
      make("sm_a520f", "samsung", "SM-A520F", 100, 0.012, 0.08, 200, 0.06, 0.50, 0.06, 10, 40),
      make("sm_g930f", "samsung", "SM-G930F", 50, 0.012, 0.08, 200, 0.06, 0.50, 0.06, 40, 70),
  };
  return profiles;
}

const PhoneProfile& phone_profile(const std::string& name) {
  std::string known;
  for (const auto& p : phone_profiles()) {
    if (p.name == name) return p;
    known += (known.empty() ? "" : ", ") + p.name;
  }
  throw std::invalid_argument("unknown phone profile '" + name + "' (known: " + known + ")");
}

ImuSpec foot_imu_spec() {
  ImuSpec s;
  s.rate_hz = 200;
  s.gyro_noise_dps_rthz = 0.004;
  s.gyro_bias_dps = 0.03;
  s.gyro_bias_walk_dph_rths = 3;  // ~60 deg/h bias instability class
  s.gyro_scale = 0.003;
  s.acc_noise_ug_rthz = 100;
  s.acc_bias_mps2 = 0.02;
  s.acc_bias_walk_mps2_rths = 5e-5;
  s.acc_scale = 0.003;
  s.time_jitter_s = 0.0001;
  return s;
}

namespace {
Eigen::Matrix3d perturbed_identity(double sigma, Rng& rng) {
  Eigen::Matrix3d M = Eigen::Matrix3d::Identity();
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) M(r, c) += sigma * (r == c ? 1.0 : 0.5) * rng.normal();
  return M;
}
}  // namespace

ImuErrors draw_imu_errors(const ImuSpec& spec, Rng& rng) {
  ImuErrors e;
  e.gyro_bias_radps = rng.normal3(spec.gyro_bias_dps * 3.141592653589793 / 180.0);
  e.acc_bias_mps2 = rng.normal3(spec.acc_bias_mps2);
  e.gyro_M = perturbed_identity(spec.gyro_scale, rng);
  e.acc_M = perturbed_identity(spec.acc_scale, rng);
  return e;
}

MagErrors draw_mag_errors(const PhoneProfile& phone, Rng& rng) {
  MagErrors e;
  const Eigen::Vector3d dir = rng.normal3();
  e.hard_iron_uT = rng.uniform(phone.hard_iron_min_uT, phone.hard_iron_max_uT) * dir.normalized();
  e.soft_iron = perturbed_identity(phone.soft_iron, rng);
  return e;
}

}  // namespace mfm::sim
