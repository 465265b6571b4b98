// DUFOMap (Duberg, Zhang, Jia, Jensfelt, RA-L 2024) as the published build runs it:
// KTH-RPL/dufomap src/dufomap.cpp with assets/config.toml on the UFOMap dufomap fork
// (docs/methods/dufomap.md).
//
// Per scan: one ray goal per occupied voxel (its centre); every goal's hit band (the d_s in front
// of it along its ray); free rays from the sensor that stop at the first hit-band voxel and then
// go d_p voxels further (compensation); the scan's void voxels are the free ones outside every
// band whose whole (2 d_p + 1)^3 neighbourhood is free. A voxel once void is "seen free" for
// good. At the end a point is dynamic iff its voxel is seen free (DUFOMap* / `online`: iff it is
// seen free right after the point's own scan).
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "dynbench/params.hpp"
#include "dynbench/run_main.hpp"
#include "void_extraction.hpp"
#include "voxel_bits.hpp"
#include "voxel_key.hpp"

namespace dynbench::dufomap {

enum class DownSampling { none, center, centroid, uniform };

struct Settings {
  double resolution = 0.1;             // [important] resolution (v)
  int inflate_unknown = 1;             // d_p, voxels
  float inflate_hits_dist = 0.2f;      // d_s, metres (a float in the published parameters)
  bool inflate_unknown_compensation = true;
  bool ray_passthrough_hits = false;
  DownSampling down_sampling = DownSampling::center;
  float min_range = 0.2f;
  float max_range = -1.0f;             // negative: unlimited
  bool only_valid = false;             // true: points beyond max_range are not integrated at all
  bool online = false;                 // DUFOMap*: each scan's points answered right after it
  int threads = 0;                     // 0: OpenMP's default
};

// The settings in the params file (absent keys: the defaults above); FileError for bad values.
Settings read_settings(const Params& params);

// What one scan's integration did.
struct ScanStats {
  std::size_t points = 0, integrated = 0, goals = 0;
  bool origin_in_range = true;
};

class DufoMap {
 public:
  explicit DufoMap(const Settings& settings);

  // Integrates one scan: points in the world frame, `sensor` the scan's VIEWPOINT origin.
  ScanStats integrate(const std::vector<Eigen::Vector3f>& points, const Eigen::Vector3d& sensor);

  // Whether the published build writes `point` of a scan taken from `sensor` to its map at all:
  // finite, inside the octree, not within min_range of the sensor.
  bool accepted(const Eigen::Vector3f& point, const Eigen::Vector3d& sensor) const;
  // Whether the voxel of `point` has been void in some scan so far.
  bool seen_free(const Eigen::Vector3f& point) const;

  const Settings& settings() const noexcept { return settings_; }
  const VoxelGeometry& geometry() const noexcept { return geometry_; }
  std::size_t seen_free_count() const { return seen_free_.count(); }

 private:
  std::vector<Vec3> ray_goals(const std::vector<Eigen::Vector3f>& points, const Vec3& sensor, ScanStats& stats);
  // The union of the threads' sets.
  void collect(VoxelBits& into);

  Settings settings_;
  VoxelGeometry geometry_;
  int threads_ = 1;
  VoxelBits seen_free_;  // the map: sticky, across scans
  // Per-scan working sets, kept for their memory.
  VoxelBits occupied_, hits_, misses_, void_;
  std::vector<VoxelBits> thread_sets_;
  VoidExtractor extractor_;
};

// Reads SEQ_DIR scan by scan; writes cleaned_map.pcd (the points kept, as the published build's
// dufomap_output.pcd), labels.bin and timings.csv into OUT_DIR.
void run_method(const RunArgs& args, const Params& params);

}  // namespace dynbench::dufomap
