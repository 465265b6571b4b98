// Statistical outlier removal (PCL's StatisticalOutlierRemoval, on neighbour_distances.hpp): a point
// is noise when the mean distance to its k nearest neighbours exceeds the mean of that quantity
// over the cloud by more than `std_multiplier` standard deviations (strictly), with PCL 1.13's
// float / double types.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <vector>

namespace dynbench::octomap_method {

struct OutlierSettings {
  int mean_k = 50;              // neighbours averaged (the point itself not counted)
  double std_multiplier = 1.0;  // threshold = mean + std_multiplier * stddev
};

// The published w GF's configuration reading puts StddevMulThresh into setMeanK and filterMeanK
// into setStddevMulThresh: with its 50 / 1.0 the filter runs with k = 1 and 50 sigma. `swapped`
// gives those settings (k the multiplier truncated, at least 1).
OutlierSettings swapped(const OutlierSettings& configured);

// For each index of `candidates` (indices into `points`), whether it is kept (1) or dropped as
// an outlier (0); `keep` is indexed like `points` and only written at the candidates. Returns the
// number dropped. A cloud with at most mean_k points is kept whole (PCL errors out instead).
std::size_t remove_statistical_outliers(const std::vector<Eigen::Vector3f>& points,
                                        const std::vector<std::uint32_t>& candidates,
                                        const OutlierSettings& settings,
                                        std::vector<std::uint8_t>& keep);

}  // namespace dynbench::octomap_method
