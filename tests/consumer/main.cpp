// Uses a core header (frames) and the compiled library (recording I/O) of an installed mfm.
#include <iostream>
#include <mfm/frames.hpp>
#include <mfm/io/recording.hpp>
#include <mfm/version.hpp>

int main(int argc, char** argv) {
  if (argc != 2) return 2;
  const mfm::Mat3<float> R = mfm::so3_exp(mfm::Vec3<float>(0.f, 0.f, 0.5f));
  mfm::io::Recording rec;
  rec.meta.device = {"acme", "consumer", 0};
  for (int i = 0; i < 3; ++i) {
    rec.acc_mps2.push_back({0.02 * i, {0, 0, 9.81}});
    rec.gyro_radps.push_back({0.02 * i, {0, 0, 0}});
    rec.mag_uT.push_back({0.02 * i, {20, 0, -40}});
  }
  mfm::io::write_recording(rec, argv[1], true);
  const auto back = mfm::io::read_recording(argv[1]);
  if (back.mag_uT.size() != 3 || R.determinant() < 0.99f) return 1;
  std::cout << "consumer ok: mfm " << mfm::kVersionString << ", " << back.mag_uT.size() << " mag samples\n";
  return 0;
}
