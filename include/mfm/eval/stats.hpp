#pragma once
/// @file eval/stats.hpp
/// Summary statistics of error samples, as the paper's tables report them (RMS, 68 %, 95 %).

#include <cstddef>
#include <utility>
#include <vector>

namespace mfm::eval {

/// Statistics of a set of errors. Percentiles are of the absolute values, interpolated linearly
/// between order statistics (the "type 7" definition, numpy's default): p68 is the value that 68 %
/// of the absolute errors do not exceed.
struct ErrorStats {
  std::size_t n = 0;
  double mean = 0;  ///< mean of the signed values
  double rms = 0;
  double p68 = 0;
  double p95 = 0;
  double max = 0;   ///< largest absolute value
};

/// Statistics of `errors` (signed or not). An empty input gives n = 0 and zeros.
ErrorStats error_stats(const std::vector<double>& errors);

/// The p-quantile (0 <= p <= 1) of `values` by linear interpolation between order statistics.
/// Precondition: values is not empty.
double quantile(std::vector<double> values, double p);

/// Empirical CDF of the absolute errors: pairs (error, fraction of errors <= error), sorted.
std::vector<std::pair<double, double>> empirical_cdf(const std::vector<double>& errors);

}  // namespace mfm::eval
