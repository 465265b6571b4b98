// Exact k-nearest-neighbour distances of every point of a cloud to the others (the "all-kNN"
// problem the statistical outlier filter needs), on a kd-tree built for that one job.
#pragma once

#include <Eigen/Core>
#include <cstddef>
#include <vector>

#include "float_kernels.hpp"

namespace dynbench::octomap_method {

// For each point, the mean Euclidean distance to its k nearest other points: the k + 1 nearest
// squared distances (the nearest is the point itself, or a duplicate of it at 0) computed in
// float as ((dx*dx + dy*dy) + dz*dz), the first skipped, the square roots summed in double (in
// the search's order, not ascending: the same to a few ulps). A cloud of at most k points (or
// k = 0) gets all 0. Runs on all OpenMP threads, with the fastest kernels unless told otherwise
// (the results are the same to the bit).
std::vector<double> mean_neighbour_distances(const std::vector<Eigen::Vector3f>& points, std::size_t k,
                                             const float_kernels::Kernels& kernels = float_kernels::best());

}  // namespace dynbench::octomap_method
