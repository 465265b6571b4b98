#include "outlier_filter.hpp"

#include <algorithm>
#include <cmath>

#include "neighbour_distances.hpp"

namespace dynbench::octomap_method {

OutlierSettings swapped(const OutlierSettings& configured) {
  OutlierSettings s;
  s.mean_k = std::max(1, static_cast<int>(configured.std_multiplier));
  s.std_multiplier = static_cast<double>(configured.mean_k);
  return s;
}

std::size_t remove_statistical_outliers(const std::vector<Eigen::Vector3f>& points,
                                        const std::vector<std::uint32_t>& candidates,
                                        const OutlierSettings& settings,
                                        std::vector<std::uint8_t>& keep) {
  const std::size_t n = candidates.size();
  const std::size_t k = settings.mean_k > 0 ? static_cast<std::size_t>(settings.mean_k) : 0;
  for (const std::uint32_t i : candidates) keep[i] = 1;
  if (k == 0 || n <= k) return 0;

  std::vector<Eigen::Vector3f> cloud;
  cloud.reserve(n);
  for (const std::uint32_t i : candidates) cloud.push_back(points[i]);
  const std::vector<double> mean_distance = mean_neighbour_distances(cloud, k);

  // PCL 1.13's StatisticalOutlierRemoval statistics, types included: each point's mean distance
  // kept as a float, its square taken in float, the sums in double, the variance not clamped.
  std::vector<float> distance(n);
  double sum = 0.0, sq_sum = 0.0;
  for (std::size_t i = 0; i < n; ++i) {
    distance[i] = static_cast<float>(mean_distance[i]);
    sum += distance[i];
    sq_sum += distance[i] * distance[i];
  }
  const double nd = static_cast<double>(n);
  const double mean = sum / nd;
  const double variance = (sq_sum - sum * sum / nd) / (nd - 1.0);
  const double threshold = mean + settings.std_multiplier * std::sqrt(variance);

  std::size_t dropped = 0;
  for (std::size_t i = 0; i < n; ++i) {
    if (distance[i] > threshold) {
      keep[candidates[i]] = 0;
      ++dropped;
    }
  }
  return dropped;
}

}  // namespace dynbench::octomap_method
