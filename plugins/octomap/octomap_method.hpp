// Octomap, Octomap w G and Octomap w GF (seed paper, Section III.C) on the real octomap library.
//
// Per scan (already in the world frame), rays are cast from the VIEWPOINT origin: the voxels a
// ray passes are updated as free, its end voxel as occupied (a voxel that is both gets the miss,
// then the hit, as the published benchmark applies its two key sets). After the last scan a point
// is kept when its voxel is occupied.
// w G: PCL's RANSAC plane per scan is the ground; its points only clear space (no hit) and are
// always kept. w GF: statistical outlier removal first (with the published build's swapped
// parameters); the dropped points are neither cast nor kept.
//
// Speed: the map is sharded over the threads (voxel columns of 6.4 m, checkerboard-like), each
// shard an ordinary octomap::OcTree, so the tree updates run in parallel; the key rays are
// computed in parallel into flat per-thread hash sets. Results are identical to one tree.
#pragma once

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <memory>
#include <optional>
#include <vector>

#include <octomap/OcTree.h>

#include "dynbench/method_outputs.hpp"
#include "dynbench/params.hpp"
#include "dynbench/point_cloud.hpp"
#include "batch_update.hpp"
#include "dynbench/run_main.hpp"
#include "flat_key_set.hpp"
#include "ground_plane.hpp"
#include "outlier_filter.hpp"

namespace dynbench::octomap_method {

enum class Variant { plain, ground, ground_filter };

struct Settings {
  // The octomap sensor model (seed benchmark defaults).
  double resolution = 0.1;
  double prob_hit = 0.7;
  double prob_miss = 0.4;
  double clamping_min = 0.12;
  double clamping_max = 0.97;
  UpdateRule update_rule = UpdateRule::miss_then_hit;
  // w G
  bool estimate_ground = false;
  GroundSettings ground;
  std::optional<double> mount_height;  // nullopt: measured on the first scan's ground plane
  // w GF
  bool filter_noise = false;
  OutlierSettings outliers;        // as configured
  bool swap_outlier_parameters = true;  // run the filter as the published build does (swapped)
  // Not tunable: how, not what.
  int threads = 0;         // 0: every core OpenMP may use
  int prune_interval = 5;  // prune the trees every n scans (memory only; results are identical)
};

// The settings of `variant` from the params file (absent keys take the defaults above). Throws
// FileError naming the params file for a value out of its range.
Settings read_settings(const Params& params, Variant variant);

// What happened to each point of a scan.
enum PointRole : std::uint8_t {
  kCast = 0,     // ray-cast: kept when its voxel is occupied at the end
  kGround = 1,   // ground (w G, w GF): cleared space only, always kept
  kNoise = 2,    // dropped by the outlier filter (w GF): removed
  kInvalid = 3,  // not finite, or outside the octree's key range (not ground): removed
};

// Where a scan's time went (seconds), and how much work it was.
struct FrameProfile {
  double filter_s = 0, ground_s = 0, raycast_s = 0, update_s = 0, prune_s = 0;
  double cpu_s = 0;  // CPU time of all threads over the scan (robust to load from other processes)
  std::size_t points = 0, noise = 0, ground = 0, free_cells = 0, occupied_cells = 0;
  std::size_t tree_bytes = 0;  // the octrees' memory after this scan
};

class OctomapRemover {
 public:
  explicit OctomapRemover(const Settings& settings);

  // Integrates one scan (points in the world frame, `origin` the sensor position) and returns
  // the role of each of its points. An origin outside the octree's range skips the scan, as the
  // published build does (every point kInvalid; `skipped`, when given, is set).
  std::vector<std::uint8_t> integrate(const std::vector<Eigen::Vector3f>& points,
                                      const Eigen::Vector3d& origin, FrameProfile* profile = nullptr,
                                      bool* skipped = nullptr);

  // After the scans: whether `point`'s voxel is occupied (unknown and free voxels are not).
  bool occupied(const Eigen::Vector3f& point) const;

  const Settings& settings() const noexcept { return settings_; }
  std::optional<double> mount_height() const noexcept { return mount_height_; }
  std::size_t shard_count() const noexcept { return trees_.size(); }
  std::size_t memory_usage() const;  // bytes held by the octrees

  // Frees the per-scan working memory (the key sets): the map is final and only queried now.
  void release_scan_memory();

 private:
  std::size_t shard_of(PackedKey key) const;

  Settings settings_;
  int threads_ = 1;
  std::optional<double> mount_height_;
  std::size_t frames_ = 0;
  std::vector<std::unique_ptr<octomap::OcTree>> trees_;  // one per shard
  // free_[t * shards + s]: keys thread t found for shard s in the current scan.
  std::vector<FlatKeySet> free_, occupied_;
};

// The per-point outcome of a whole sequence, in the order of the concatenated scans.
bool is_kept(std::uint8_t role, bool voxel_occupied);

// Reads SEQ_DIR scan by scan, writes cleaned_map.pcd, labels.bin, timings.csv (and profile.csv
// when `profile = true`) into OUT_DIR.
void run_method(const RunArgs& args, const Params& params, Variant variant);

}  // namespace dynbench::octomap_method
