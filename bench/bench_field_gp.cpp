// Map building with the Gaussian-process field model (map/field_gp.hpp) on synthetic square floors
// of 1 000 and 10 000 m2 surveyed in lanes 1.5 m apart (a sample every 5 cm, one walk of
// 30 s pieces): the time of rasterize() (the paper's Eq. 7 and Eq. 6) and of fit_field_gp() on the
// same samples, so their ratio is read within one run.
#include <benchmark/benchmark.h>

#include <cmath>
#include <vector>

#include "mfm/map/field_gp.hpp"
#include "mfm/map/rasterize.hpp"
#include "mfm/sim/rng.hpp"

namespace {

// A smooth field: 40 plane waves of 2-12 m wavelength per component about (0, 20, -40) uT.
struct Field {
  std::vector<Eigen::Vector2d> k;
  std::vector<Eigen::Vector3d> a;
  std::vector<double> phase;
  Field() {
    mfm::sim::Rng rng(7);
    for (int i = 0; i < 40; ++i) {
      const double lambda = rng.uniform(2, 12), dir = rng.uniform(0, 6.283185307179586);
      k.emplace_back(6.283185307179586 / lambda * std::cos(dir), 6.283185307179586 / lambda * std::sin(dir));
      a.push_back(rng.normal3(1.0));
      phase.push_back(rng.uniform(0, 6.283185307179586));
    }
  }
  Eigen::Vector3d at(const Eigen::Vector2d& p) const {
    Eigen::Vector3d B(0, 20, -40);
    for (std::size_t i = 0; i < k.size(); ++i) B += a[i] * std::sin(k[i].dot(p) + phase[i]);
    return B;
  }
};

std::vector<mfm::io::FieldSample> survey(double side_m) {
  const Field f;
  mfm::sim::Rng rng(3);
  std::vector<mfm::io::FieldSample> out;
  double t = 0;
  for (double y = 0; y <= side_m; y += 1.5)
    for (double x = 0; x <= side_m; x += 0.05, t += 0.05 / 1.3) {
      mfm::io::FieldSample s;
      s.t_s = t;
      s.p_xy_m = {x, y};
      s.B_n_uT = f.at(s.p_xy_m) + rng.normal3(0.5);
      out.push_back(s);
    }
  return out;
}

void BM_Rasterize(benchmark::State& state) {
  const auto samples = survey(std::sqrt(static_cast<double>(state.range(0))));
  for (auto _ : state) benchmark::DoNotOptimize(mfm::map::rasterize(samples, mfm::map::RasterOptions{}));
  state.counters["samples"] = static_cast<double>(samples.size());
}

void BM_FieldGp(benchmark::State& state) {
  const auto samples = survey(std::sqrt(static_cast<double>(state.range(0))));
  const mfm::map::MagneticMap raster = mfm::map::rasterize(samples, mfm::map::RasterOptions{});
  for (auto _ : state) {
    mfm::map::MagneticMap m = raster;
    benchmark::DoNotOptimize(mfm::map::fit_field_gp(samples, m));
  }
  state.counters["samples"] = static_cast<double>(samples.size());
  state.counters["cells"] = static_cast<double>(raster.valid_cell_count());
}

BENCHMARK(BM_Rasterize)->Arg(1000)->Arg(10000)->Unit(benchmark::kMillisecond)->Iterations(1);
BENCHMARK(BM_FieldGp)->Arg(1000)->Arg(10000)->Unit(benchmark::kMillisecond)->Iterations(1);

}  // namespace

BENCHMARK_MAIN();
