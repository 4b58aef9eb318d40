#include "mfm/eval/stats.hpp"

#include <algorithm>
#include <cmath>

namespace mfm::eval {

double quantile(std::vector<double> v, double p) {
  std::sort(v.begin(), v.end());
  const double h = p * static_cast<double>(v.size() - 1);
  const auto lo = static_cast<std::size_t>(std::floor(h));
  const std::size_t hi = std::min(lo + 1, v.size() - 1);
  return v[lo] + (h - static_cast<double>(lo)) * (v[hi] - v[lo]);
}

ErrorStats error_stats(const std::vector<double>& errors) {
  ErrorStats s;
  s.n = errors.size();
  if (errors.empty()) return s;
  std::vector<double> a(errors.size());
  double sum = 0, sum2 = 0;
  for (std::size_t i = 0; i < errors.size(); ++i) {
    sum += errors[i];
    sum2 += errors[i] * errors[i];
    a[i] = std::abs(errors[i]);
  }
  const double n = static_cast<double>(errors.size());
  s.mean = sum / n;
  s.rms = std::sqrt(sum2 / n);
  s.max = *std::max_element(a.begin(), a.end());
  s.p68 = quantile(a, 0.68);
  s.p95 = quantile(a, 0.95);
  return s;
}

std::vector<std::pair<double, double>> empirical_cdf(const std::vector<double>& errors) {
  std::vector<double> a(errors.size());
  for (std::size_t i = 0; i < errors.size(); ++i) a[i] = std::abs(errors[i]);
  std::sort(a.begin(), a.end());
  std::vector<std::pair<double, double>> cdf(a.size());
  for (std::size_t i = 0; i < a.size(); ++i) cdf[i] = {a[i], static_cast<double>(i + 1) / static_cast<double>(a.size())};
  return cdf;
}

}  // namespace mfm::eval
