// The Gaussian-process field model (map/field_gp.hpp): its likelihood against the dense formula of
// the same kernel, its analytic gradient against central differences, a fit on a known field, and
// the map file's predictive standard deviation layer.
#include <gtest/gtest.h>

#include <Eigen/Cholesky>
#include <cmath>
#include <cstdio>
#include <tuple>
#include <string>
#include <vector>

#include "mfm/io/error.hpp"
#include "mfm/map/field_gp.hpp"
#include "mfm/map/rasterize.hpp"
#include "mfm/sim/rng.hpp"

namespace {

constexpr double kPi = 3.14159265358979323846;

TEST(FieldGp, LikelihoodGradientMatchesCentralDifferences) {
  mfm::sim::Rng rng(11);
  std::vector<Eigen::Vector2d> p;
  Eigen::VectorXd y(50);
  for (int i = 0; i < 50; ++i) {
    p.emplace_back(rng.uniform(0, 4), rng.uniform(0, 3));
    y[i] = 3 * std::sin(p.back().x()) + rng.normal(0, 0.5);
  }
  for (const auto& [ell, sf, sn] : {std::tuple{0.9, 2.5, 0.6}, {2.2, 4.0, 1.5}, {0.3, 1.0, 0.2}}) {
    Eigen::Vector3d g;
    const double v = mfm::map::detail::gp_neg_log_ml(p, y, ell, sf, sn, &g);
    ASSERT_TRUE(std::isfinite(v));
    const double h = 1e-5;
    auto f = [&](double le, double lsf, double lsn) {
      return mfm::map::detail::gp_neg_log_ml(p, y, std::exp(le), std::exp(lsf), std::exp(lsn));
    };
    const double le = std::log(ell), lf = std::log(sf), ln = std::log(sn);
    const double d0 = (f(le + h, lf, ln) - f(le - h, lf, ln)) / (2 * h);
    const double d1 = (f(le, lf + h, ln) - f(le, lf - h, ln)) / (2 * h);
    const double d2 = (f(le, lf, ln + h) - f(le, lf, ln - h)) / (2 * h);
    EXPECT_NEAR(g[0], d0, 1e-5 * (1 + std::abs(d0)));
    EXPECT_NEAR(g[1], d1, 1e-5 * (1 + std::abs(d1)));
    EXPECT_NEAR(g[2], d2, 1e-5 * (1 + std::abs(d2)));
  }
  // The likelihood itself: one point, K = sf^2 + sn^2.
  const double k = 2.0 * 2.0 + 0.5 * 0.5;
  EXPECT_NEAR(mfm::map::detail::gp_neg_log_ml({Eigen::Vector2d(1, 1)}, Eigen::VectorXd::Constant(1, 3.0), 1.0, 2.0, 0.5),
              0.5 * (9.0 / k + std::log(k) + std::log(2 * kPi)), 1e-12);
}

// A smooth field with ~1.5 m structure, sampled along dense lines with 1 uT noise.
Eigen::Vector3d known_field(const Eigen::Vector2d& p) {
  return {-20 + 4 * std::sin(p.x() / 1.5) * std::cos(p.y() / 1.8), 5 + 3 * std::cos(p.x() / 2.0 + p.y() / 1.4),
          -40 + 5 * std::sin((p.x() + p.y()) / 1.6)};
}

TEST(FieldGp, FitOnAKnownFieldBeatsTheCellMeansAndFindsTheNoise) {
  mfm::sim::Rng rng(3);
  std::vector<mfm::io::FieldSample> samples;
  const double noise = 1.0;
  int lane = 0;
  for (double y = 0; y <= 10.0; y += 0.5, ++lane)  // lanes 0.5 m apart, a sample every 0.1 m, two sources
    for (double x = 0; x <= 10.0; x += 0.1) {
      mfm::io::FieldSample s;
      s.source = lane % 2;
      s.p_xy_m = {x + 0.02 * rng.normal(), y + 0.02 * rng.normal()};
      s.B_n_uT = known_field(s.p_xy_m) + rng.normal3(noise);
      samples.push_back(s);
    }
  mfm::map::RasterOptions ro;  // 0.3 m cells, Eq. 6 within 1 m
  mfm::map::MagneticMap cell_mean = mfm::map::rasterize(samples, ro);
  mfm::map::MagneticMap gp = cell_mean;
  mfm::map::FieldGpOptions go;
  go.bin_candidates_m = {0.3, 0.05, 1.0};  // 0.05: one sample per bin; 1 m: too coarse for the field
  const mfm::map::FieldGpReport rep = mfm::map::fit_field_gp(samples, gp, go);
  EXPECT_EQ(rep.sources, 2);
  ASSERT_EQ(rep.cv_rms_uT.size(), 3u);
  for (std::size_t c = 0; c < 3; ++c) {
    // The chosen side is the one of least cross-source error, and white noise does not need the coarse bins.
    for (const auto& cv : rep.cv_rms_uT) EXPECT_LE(rep.hyper[c].cv_rms_uT, cv[c]);
    EXPECT_LT(rep.hyper[c].bin_m, 1.0);
  }
  EXPECT_EQ(gp.meta.creation.field_model, mfm::map::kFieldModelGp);
  EXPECT_EQ(rep.cells_predicted, gp.valid_cell_count());
  for (const auto& h : rep.hyper) {
    // The noise of a bin's mean: sigma / sqrt(samples in the bin) (1 at 0.05 m, 3 samples at 0.3 m),
    // plus the field's variation across the bin (up to ~0.4 uT here at 0.3 m).
    const double per_bin = h.bin_m < 0.1 ? noise : noise / std::sqrt(h.bin_m / 0.1);
    EXPECT_GT(h.sigma_n_uT, 0.8 * per_bin) << h.bin_m;
    EXPECT_LT(h.sigma_n_uT, 1.35 * per_bin) << h.bin_m;
    EXPECT_GT(h.lengthscale_m, 0.8);
    EXPECT_LT(h.lengthscale_m, 3.0);
  }
  double se_mean = 0, se_gp = 0, sd_sum = 0;
  int n = 0;
  const auto& g = gp.geometry();
  for (int iy = 0; iy < g.ny; ++iy)
    for (int ix = 0; ix < g.nx; ++ix) {
      if (!gp.valid(ix, iy)) continue;
      const Eigen::Vector3d truth = known_field(g.cell_centre_m(ix, iy));
      se_mean += (cell_mean.field_n_uT(ix, iy) - truth).squaredNorm() / 3;
      se_gp += (gp.field_n_uT(ix, iy) - truth).squaredNorm() / 3;
      ASSERT_TRUE(gp.field_sd_uT(ix, iy).has_value());
      sd_sum += *gp.field_sd_uT(ix, iy) * *gp.field_sd_uT(ix, iy);
      ++n;
    }
  const double rms_mean = std::sqrt(se_mean / n), rms_gp = std::sqrt(se_gp / n), sd_rms = std::sqrt(sd_sum / n);
  EXPECT_LT(rms_gp, 0.6 * rms_mean) << "cell means " << rms_mean << " uT, GP " << rms_gp << " uT";
  // The predictive sd describes the GP's own error (within a factor of two on this field).
  EXPECT_GT(sd_rms, 0.5 * rms_gp);
  EXPECT_LT(sd_rms, 2.0 * rms_gp);
}

// The tiled reduced-rank posterior against the exact GP with the same hyperparameters: samples one
// per bin (so the bins are the samples), the map's cells against the dense prediction.
TEST(FieldGp, TiledPosteriorIsTheExactGpsWithinOnePercent) {
  mfm::sim::Rng rng(5);
  std::vector<mfm::io::FieldSample> samples;
  for (int i = 0; i < 24; ++i)
    for (int j = 0; j < 20; ++j) {
      mfm::io::FieldSample s;
      s.p_xy_m = {0.2 * i + 0.013, 0.2 * j + 0.017};
      s.B_n_uT = known_field(s.p_xy_m) + rng.normal3(0.7);
      samples.push_back(s);
    }
  mfm::map::RasterOptions ro;
  mfm::map::MagneticMap map = mfm::map::rasterize(samples, ro);
  mfm::map::FieldGpOptions go;
  go.bin_candidates_m = {0.1};  // one sample per bin
  const mfm::map::FieldGpReport rep = mfm::map::fit_field_gp(samples, map, go);
  for (const std::size_t b : rep.bins) ASSERT_EQ(b, samples.size());
  const auto n = static_cast<Eigen::Index>(samples.size());
  const auto& g = map.geometry();
  double worst_mean = 0, worst_sd = 0;
  std::vector<double> var_sum(static_cast<std::size_t>(g.cell_count()), 0.0);
  for (int c = 0; c < 3; ++c) {
    const auto& h = rep.hyper[static_cast<std::size_t>(c)];
    auto k = [&](const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
      return h.sigma_f_uT * h.sigma_f_uT * std::exp(-0.5 * (a - b).squaredNorm() / (h.lengthscale_m * h.lengthscale_m));
    };
    Eigen::MatrixXd K(n, n);
    Eigen::VectorXd y(n);
    for (Eigen::Index i = 0; i < n; ++i) {
      y[i] = samples[static_cast<std::size_t>(i)].B_n_uT[c] - h.mean_uT;
      for (Eigen::Index j = 0; j < n; ++j) K(i, j) = k(samples[static_cast<std::size_t>(i)].p_xy_m, samples[static_cast<std::size_t>(j)].p_xy_m);
    }
    K.diagonal().array() += h.sigma_n_uT * h.sigma_n_uT;
    const Eigen::LLT<Eigen::MatrixXd> llt(K);
    const Eigen::VectorXd alpha = llt.solve(y);
    for (int iy = 0; iy < g.ny; ++iy)
      for (int ix = 0; ix < g.nx; ++ix) {
        if (!map.valid(ix, iy)) continue;
        Eigen::VectorXd ks(n);
        for (Eigen::Index i = 0; i < n; ++i) ks[i] = k(g.cell_centre_m(ix, iy), samples[static_cast<std::size_t>(i)].p_xy_m);
        const double mean = h.mean_uT + ks.dot(alpha);
        worst_mean = std::max(worst_mean, std::abs(map.field_n_uT(ix, iy)[c] - mean) / h.sigma_f_uT);
        var_sum[static_cast<std::size_t>(g.linear_index(ix, iy))] +=
            h.sigma_f_uT * h.sigma_f_uT - ks.dot(llt.solve(ks));
      }
  }
  for (int iy = 0; iy < g.ny; ++iy)
    for (int ix = 0; ix < g.nx; ++ix)
      if (map.valid(ix, iy)) {
        const double sd = std::sqrt(var_sum[static_cast<std::size_t>(g.linear_index(ix, iy))] / 3);
        worst_sd = std::max(worst_sd, std::abs(*map.field_sd_uT(ix, iy) - sd) / sd);
      }
  EXPECT_LT(worst_mean, 0.01) << "largest difference of the mean, in sigma_f";
  EXPECT_LT(worst_sd, 0.05) << "largest relative difference of the predictive sd";
  std::printf("tiled vs exact GP: mean within %.4f sigma_f, sd within %.1f %%\n", worst_mean, 100 * worst_sd);
}

TEST(FieldGp, RefusesBadInput) {
  mfm::map::MagneticMap map(mfm::GridGeometry<double>{0, 0, 0.3, 4, 4});
  EXPECT_THROW(mfm::map::fit_field_gp({}, map), std::invalid_argument);
  mfm::io::FieldSample s;
  s.B_n_uT.x() = std::nan("");
  EXPECT_THROW(mfm::map::fit_field_gp({s}, map), std::invalid_argument);
  mfm::map::FieldGpOptions o;
  o.max_lengthscale_m = o.min_lengthscale_m;
  EXPECT_THROW(mfm::map::fit_field_gp({mfm::io::FieldSample{}}, map, o), std::invalid_argument);
}

TEST(FieldGp, PredictiveSdRoundTripsThroughTheMapFile) {
  mfm::map::MagneticMap map(mfm::GridGeometry<double>{0, 0, 0.3, 3, 2});
  map.set_cell(0, 0, {1, 2, 3}, 4, 0.5);
  map.set_cell(1, 0, {4, 5, 6});
  map.set_field_sd(0, 0, 0.25);
  map.meta.creation.field_model = mfm::map::kFieldModelGp;
  EXPECT_THROW(map.set_field_sd(2, 1, 1.0), std::logic_error);  // invalid cell
  EXPECT_THROW(map.set_field_sd(0, 0, -1.0), std::invalid_argument);
  const std::string text = mfm::map::format_map(map);
  const mfm::map::MagneticMap back = mfm::map::parse_map(text, "m.json");
  EXPECT_EQ(back.meta.creation.field_model, mfm::map::kFieldModelGp);
  ASSERT_TRUE(back.field_sd_uT(0, 0).has_value());
  EXPECT_EQ(*back.field_sd_uT(0, 0), 0.25);
  EXPECT_FALSE(back.field_sd_uT(1, 0).has_value());
  EXPECT_TRUE(back.has_field_sd());
  // A new value drops the sd; a map without any writes no layer (the paper's maps stay as they were).
  mfm::map::MagneticMap plain = back;
  plain.set_cell(0, 0, {1, 2, 3});
  EXPECT_FALSE(plain.has_field_sd());
  plain.meta.creation.field_model = mfm::map::kFieldModelCellMean;
  EXPECT_EQ(mfm::map::format_map(plain).find("field_sd_uT"), std::string::npos);
  EXPECT_EQ(mfm::map::format_map(plain).find("field_model"), std::string::npos);
  // A negative sd and one in an invalid cell are errors naming the layer's entry.
  std::string bad = text;
  bad.replace(bad.find("0.25"), 4, "-0.2");
  try {
    mfm::map::parse_map(bad, "m.json");
    FAIL() << "a negative sd was accepted";
  } catch (const mfm::io::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("layers.field_sd_uT[0]"), std::string::npos) << e.what();
  }
}

}  // namespace
