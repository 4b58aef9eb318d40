#pragma once
/// @file io/time_series.hpp
/// Lookups by time in a time-ordered series: a std::vector of samples with a member `t_s` [s]
/// (io::Vec3Sample, io::PoseSample, pdr::FootTrackEpoch, ...), of pointers to such samples, or of
/// plain times [s]. The series must be sorted by time (non-decreasing); nothing checks it.

#include <algorithm>
#include <cstddef>
#include <vector>

namespace mfm::io {

/// Time [s] of an element of a series: the time itself, a sample's t_s, a pointed-to sample's t_s.
inline double time_of(double t_s) { return t_s; }
template <class Sample>
auto time_of(const Sample& s) -> decltype(s.t_s) {
  return s.t_s;
}
template <class Sample>
auto time_of(const Sample* s) -> decltype(s->t_s) {
  return s->t_s;
}

/// Index of the first element at or after t (time >= t), s.size() if none (std::lower_bound).
template <class T>
std::size_t first_at_or_after(const std::vector<T>& s, double t) {
  const auto it = std::lower_bound(s.begin(), s.end(), t, [](const T& a, double x) { return time_of(a) < x; });
  return static_cast<std::size_t>(it - s.begin());
}

/// Index of the first element after t (time > t), s.size() if none (std::upper_bound).
template <class T>
std::size_t first_after(const std::vector<T>& s, double t) {
  const auto it = std::upper_bound(s.begin(), s.end(), t, [](double x, const T& a) { return x < time_of(a); });
  return static_cast<std::size_t>(it - s.begin());
}

/// Index of the element nearest to t: of the two around t the earlier on a tie; 0 before the first
/// element, s.size() - 1 after the last. s must not be empty.
template <class T>
std::size_t nearest_index(const std::vector<T>& s, double t) {
  const std::size_t i = first_at_or_after(s, t);
  if (i == 0) return 0;
  if (i == s.size()) return s.size() - 1;
  return (t - time_of(s[i - 1])) <= (time_of(s[i]) - t) ? i - 1 : i;
}

}  // namespace mfm::io
