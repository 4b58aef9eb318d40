#pragma once
// The body of the Locator fuzz target (fuzz_locator.cpp), compiled once per scalar
// (fuzz_locator_float.cpp, fuzz_locator_double.cpp) so that the two compile side by side.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <memory>

#include "core/matcher_test_world.hpp"
#include "mfm/locator.hpp"

namespace {

/// One record of the input: 10 bytes.
struct Record {
  std::uint8_t kind;    // % 3: acc, gyro, mag
  std::int16_t dt;      // time step [0.1 ms], may be negative
  std::int16_t v[3];    // value / scale
  std::uint8_t flags;   // bit 0: a NaN component, 1: inf, 2: 1e30, 3: a 100 s jump, 4: time NaN
};

template <class T>
void run(const std::uint8_t* data, std::size_t size) {
  static const TestMap<T> map;  // made once: the stream is what is fuzzed
  mfm::LocatorParams<T> params;
  params.mode = mfm::LocateMode::kAmfmPdr;
  // Searches bounded (3 m, 15 deg): on the synthetic map every candidate is on the map, and a
  // full-size window (about 360 000 candidates, each scored) takes some 10 s under the fuzzer's
  // instrumentation, which libFuzzer would report as a hang; the search's cost is measured in
  // bench/, the push API's robustness here.
  params.match.max_halfwidth_m = T(3);
  params.match.max_rotation_halfwidth_rad = T(15) * mfm::kDegToRad<T>;
  mfm::LocatorStart<T> start;
  start.t_s = 1.0;
  start.p_xy_m = mfm::Vec2<T>(T(15), T(15));
  start.sigma_m = T(1);
  start.heading_rad = T(0.3);
  start.heading_sigma_rad = T(0.2);
  auto loc = std::make_unique<mfm::Locator<T>>(params, map.view(), start);
  if (!loc->is_valid()) std::abort();
  double t = 0;
  typename mfm::Locator<T>::Epoch e;
  typename mfm::Locator<T>::Event ev;
  for (std::size_t off = 0; off + 10 <= size; off += 10) {
    Record r;
    r.kind = data[off];
    std::memcpy(&r.dt, data + off + 1, 2);
    std::memcpy(r.v, data + off + 3, 6);
    r.flags = data[off + 9];
    t += r.dt * 1e-4;
    if (r.flags & 8) t += 100.0;
    double ts = t;
    if ((r.flags & 0x30) == 0x30) ts = std::numeric_limits<double>::quiet_NaN();
    const int k = r.kind % 3;
    const double scale = k == 0 ? 1.0 / 256 : k == 1 ? 1.0 / 4096 : 1.0 / 128;
    const double base[3][3] = {{0, 0, 9.81}, {0, 0, 0}, {5, 20, -40}};
    mfm::Vec3<T> v;
    for (int c = 0; c < 3; ++c) v[c] = T(base[k][c] + r.v[c] * scale);
    if (r.flags & 1) v[r.flags % 3] = std::numeric_limits<T>::quiet_NaN();
    if (r.flags & 2) v[(r.flags >> 2) % 3] = std::numeric_limits<T>::infinity();
    if (r.flags & 4) v[(r.flags >> 4) % 3] = T(1e30);
    if (k == 0) loc->push_acc(ts, v);
    else if (k == 1) loc->push_gyro(ts, v);
    else loc->push_mag(ts, v);
    while (loc->pop_epoch(&e)) {
      if (!e.p_n_m.allFinite() || !std::isfinite(e.sigma_m) || !(e.sigma_m > T(0))) {
        std::fprintf(stderr, "epoch at %.6f s: p = (%g, %g, %g), sigma %g m, motion %d, match %d\n", e.t_s,
                     double(e.p_n_m.x()), double(e.p_n_m.y()), double(e.p_n_m.z()), double(e.sigma_m), int(e.motion),
                     int(e.match));
        std::abort();
      }
    }
    while (loc->pop_event(&ev)) {
    }
  }
}

}  // namespace
