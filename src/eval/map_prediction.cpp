#include "mfm/eval/map_prediction.hpp"

#include <stdexcept>

#include "mfm/map/survey_poses.hpp"

namespace mfm::eval {

namespace {

struct ErrorColumns {
  std::vector<double> x, y, z, magnitude;
  void add(const Eigen::Vector3d& predicted, const Eigen::Vector3d& measured) {
    const Eigen::Vector3d d = predicted - measured;
    x.push_back(d.x());
    y.push_back(d.y());
    z.push_back(d.z());
    magnitude.push_back(predicted.norm() - measured.norm());
  }
  FieldErrorStats stats() const { return {error_stats(x), error_stats(y), error_stats(z), error_stats(magnitude)}; }
};

}  // namespace

Eigen::Vector3d mean_field(const std::vector<io::FieldSample>& samples) {
  if (samples.empty()) throw std::invalid_argument("mean_field: no samples");
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  for (const io::FieldSample& s : samples) sum += s.B_n_uT;
  return sum / static_cast<double>(samples.size());
}

Eigen::Vector3d map_mean_field(const map::MagneticMap& map) {
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  long n = 0;
  const GridGeometry<double>& g = map.geometry();
  for (int iy = 0; iy < g.ny; ++iy)
    for (int ix = 0; ix < g.nx; ++ix)
      if (map.view().cell_valid(ix, iy)) {
        sum += map.view().cell_field_n_uT(ix, iy);
        ++n;
      }
  if (n == 0) throw std::invalid_argument("map_mean_field: the map has no valid cell");
  return sum / static_cast<double>(n);
}

std::vector<io::FieldSample> true_field_samples(const io::Recording& rec) {
  if (rec.truth.size() < 2 || rec.truth_field_n_uT.empty())
    throw std::invalid_argument("no truth.csv / truth_field.csv (the true field is known in simulated recordings only)");
  // The simulator writes truth densely (100 Hz) and without gaps; a gap of a second is not bridged.
  const map::PoseInterpolator truth(rec.truth, 1.0);
  std::vector<io::FieldSample> out;
  out.reserve(rec.truth_field_n_uT.size());
  for (const io::Vec3Sample& f : rec.truth_field_n_uT) {
    Eigen::Vector3d p;
    Eigen::Quaterniond q;
    if (truth.at(f.t_s, &p, &q) != map::PoseInterpolator::Status::kOk) continue;
    out.push_back({f.t_s, p.head<2>(), f.v});
  }
  return out;
}

FieldPredictionResult evaluate_field_prediction(const map::MagneticMap& map, const std::vector<io::FieldSample>& test,
                                                const Eigen::Vector3d& mean_field_uT) {
  const GridMapView<double> view = map.view();
  const GridGeometry<double>& g = map.geometry();
  ErrorColumns bilinear, nearest, mean, mean_all;
  FieldPredictionResult r;
  r.test_samples = test.size();
  for (const io::FieldSample& s : test) {
    mean_all.add(mean_field_uT, s.B_n_uT);
    Eigen::Vector3d B;
    if (view.lookup(s.p_xy_m, &B) != MapLookupStatus::Ok) continue;
    int ix = 0, iy = 0;
    // The nearest cell centre is a corner of the bilinear interval, which the lookup found valid
    // whenever its weight is nonzero; a zero weight (a point exactly on the far edge) cannot be nearest.
    if (!g.cell_of(s.p_xy_m, &ix, &iy) || !view.cell_valid(ix, iy)) continue;
    ++r.covered;
    bilinear.add(B, s.B_n_uT);
    nearest.add(view.cell_field_n_uT(ix, iy), s.B_n_uT);
    mean.add(mean_field_uT, s.B_n_uT);
  }
  r.bilinear = bilinear.stats();
  r.nearest = nearest.stats();
  r.mean_field = mean.stats();
  r.mean_field_all = mean_all.stats();
  return r;
}

}  // namespace mfm::eval
