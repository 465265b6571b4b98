// What the offline methods (ERASOR, Removert) share: the prior map they clean, a voxel grid
// over it, the transfer of "removed" from prior-map points back to the input points, and the
// writing of their outputs.
//
// The harness stages `raw_map.pcd` for offline methods; when a sequence has none it is the
// concatenation of the scans. When the prior map *is* that concatenation (same size, same
// coordinates bit for bit) labels follow by index. When it is a different cloud, an input point
// gets the label of its nearest prior-map point within kLabelTransferRadius (the scoring distance
// of the benchmark), and is static when no prior-map point is that close: the method never saw it.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string_view>
#include <vector>

#include <Eigen/Core>

#include "dynbench/method_outputs.hpp"
#include "dynbench/point_cloud.hpp"
#include "dynbench/run_main.hpp"
#include "dynbench/sequence.hpp"

namespace dynbench::offline {

inline constexpr float kLabelTransferRadius = 0.05F;

struct PriorMap {
  PointCloud cloud;
  // True when `cloud` is the concatenation of the scans, so cloud index == input point index.
  bool is_concatenation = false;
};

// `raw_map.pcd` of the sequence when present, else the concatenation of its scans.
PriorMap load_prior_map(const Sequence& sequence);

// Points grouped by voxel of edge `size` (size <= 0: one voxel per point). Non-finite points
// belong to no voxel. Representatives are the centroids of their voxels (as PCL's VoxelGrid).
struct VoxelGrid {
  std::vector<Eigen::Vector3f> centroids;     // one per voxel
  std::vector<std::uint32_t> point_voxel;     // per input point: its voxel, or kNoVoxel
  static constexpr std::uint32_t kNoVoxel = 0xFFFFFFFFU;
};

VoxelGrid voxelize(const std::vector<Eigen::Vector3f>& points, double size);

// The integer cell of `p` (finite) in a grid of edge `size`, packed into 64 bits (21 bits per
// axis). Throws std::out_of_range for a coordinate whose cell does not fit 21 bits (beyond
// +-2^20 cells, +-104.8576 km at 0.1 m): such cells would wrap onto others.
std::uint64_t voxel_key(const Eigen::Vector3f& p, double inverse_size);

// Per input point (the concatenated scans): kDynamic when the prior map point it corresponds to
// was removed. `removed` has one flag per prior-map point.
std::vector<std::uint8_t> transfer_labels(const PriorMap& map, const Sequence& sequence,
                                          const std::vector<std::uint8_t>& removed);

// The prior-map points not removed (finite ones only): the cleaned map.
PointCloud kept_points(const PointCloud& map, const std::vector<std::uint8_t>& removed);

// Writes an offline method's outputs into OUT_DIR: cleaned_map.pcd (kept_points), labels.bin
// (transfer_labels) and timings.csv; then one summary line on stdout, "<method>: removed N of M
// map points, K scans compared".
void write_outputs(const RunArgs& args, std::string_view method, const PriorMap& map,
                   const Sequence& sequence, const std::vector<std::uint8_t>& removed,
                   const std::vector<FrameTiming>& timings);

}  // namespace dynbench::offline
