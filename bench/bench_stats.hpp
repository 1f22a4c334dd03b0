#pragma once
// What the benchmark programs share: seconds of a steady-clock duration, and the median, min and
// max of repeated measurements.
#include <algorithm>
#include <chrono>
#include <vector>

namespace cargotwin::bench {

using Clock = std::chrono::steady_clock;

inline double seconds(Clock::duration d) { return std::chrono::duration<double>(d).count(); }

struct Stats {
  double median = 0, min = 0, max = 0;
};

// of a non-empty list
inline Stats stats(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  return {n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]), v.front(), v.back()};
}

}  // namespace cargotwin::bench
