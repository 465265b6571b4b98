// ERASOR (Lim et al., RA-L 2021): egocentric ratio of pseudo-occupancy, as the DynamicMap
// benchmark's build runs it offline (Kin-Zhang/ERASOR ae5f624 with its PCD main).
// docs/methods/erasor.md describes the algorithm, every parameter and each quirk kept.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "dynbench/method_outputs.hpp"
#include "dynbench/params.hpp"
#include "dynbench/point_cloud.hpp"
#include "dynbench/run_main.hpp"
#include "dynbench/sequence.hpp"

namespace dynbench::erasor {

// What the cleaned map holds.
enum class Output {
  working_map,      // the published output: the voxelized working map itself (centroids, the
                    // scan points put into replaced bins, the reverted ground once more)
  prior_map_points  // the prior-map points whose voxel centroid survived, at full resolution
};

// Defaults: the benchmark's KITTI configuration (config/seq_00.yaml), with the build's own
// default where that file has no entry (num_lowest_pts).
struct Config {
  double max_range = 80.0;             // [m] radius of the egocentric region of interest
  int num_rings = 20;
  int num_sectors = 108;
  double min_h = -1.3;                 // [m] body frame: the region of interest in height
  double max_h = 3.0;
  double scan_ratio_threshold = 0.2;   // bins whose height-span ratio is below it are candidates
  int minimum_num_pts = 6;             // fewer query points in a bin: no decision, map kept
  double min_revert_span = 0.5;        // [m] a candidate map bin must span more than this
  double gf_dist_thr = 0.15;           // [m] R-GPF: distance to the plane of a ground point
  int gf_iter = 3;
  int gf_num_lpr = 20;                 // points averaged into the lowest-point representative
  double gf_th_seeds_height = 0.5;     // [m] seeds: lower than LPR + this
  int num_lowest_pts = 5;              // lowest points skipped before the LPR (build default)
  double query_voxel_size = 0.1;       // [m] (<= 0.001: none, as the build)
  double map_voxel_size = 0.1;         // [m]
  int voxelization_interval = 2;       // read by the build but never used there
  int removal_interval = 4;            // every this-th scan is compared with the map
  double sensor_height = 1.73;         // [m] lidar2body z: body z = z - sensor z + this
  Output output = Output::working_map;
};

// Reads the parameters, checking their ranges (FileError naming the key and the file).
Config config_from(const Params& params);

// The benchmark's pi (its macro, 3.1415926535): sector boundaries are multiples of 2 pi / sectors
// computed with it, and theta = atan2 + 2 pi of it below the x axis.
inline constexpr double kBenchmarkPi = 3.1415926535;

// The egocentric polar grid around a centre, world-aligned axes (the build never rotates into
// the sensor's heading): ring = floor(r / (max_range / rings)), sector = floor(theta / (2 pi /
// sectors)), both clamped to the last index; r <= max_range or no bin.
class PolarGrid {
 public:
  PolarGrid(double max_range, int num_rings, int num_sectors);
  // The bin of offset (dx, dy) from the centre, as ring * sectors + sector, or -1 beyond max_range.
  int bin(double dx, double dy) const;
  int ring_of(int bin) const { return bin / sectors_; }
  int sector_of(int bin) const { return bin % sectors_; }
  int size() const { return rings_ * sectors_; }
  int rings() const { return rings_; }
  int sectors() const { return sectors_; }

 private:
  double max_range_;
  int rings_;
  int sectors_;
  double ring_size_;
  double sector_size_;
};

// PCL 1.13 VoxelGrid<PointXYZI> (leaf `size` on all axes, default settings): float leaf indices
// floor(p * (1/leaf)) - min_b, the centroid of each occupied leaf, leaves in increasing
// linear index (x fastest). A cloud whose extent would overflow the 32-bit index comes back
// unchanged, as PCL does; so does any cloud for size <= 0.001 (the build skips the filter).
// Non-finite points are dropped.
std::vector<Eigen::Vector3f> pcl_voxel_grid(const std::vector<Eigen::Vector3f>& points, double size,
                                            std::vector<std::int32_t>* leaf_of_point = nullptr);

// R-GPF on the map points of one bin, as the build: `points` (world frame) in bin order and the
// sensor position `centre`; the fit runs in the body frame (world axes, origin sensor_height
// below the sensor, coordinates rounded to float as the build does). Returns, per point,
// whether it is ground.
std::vector<std::uint8_t> fit_ground(const std::vector<Eigen::Vector3f>& points, const Eigen::Vector3d& centre,
                                     const Config& config);

// The scan ratio test of one bin: replace the map's points by the scan's (and revert the
// ground) or keep them. Spans are max z - min z in the body frame (doubles, as the build).
enum class BinDecision { keep, replace };
BinDecision decide_bin(std::size_t query_count, double query_span, std::size_t map_count, double map_span,
                       const Config& config);

struct MapPoint {
  Eigen::Vector3f p;
  std::int32_t voxel;  // the prior-map voxel it stems from, or -1 for a scan point
};

struct Result {
  std::vector<MapPoint> map;             // the working map after the last compared scan
  std::vector<FrameTiming> timings;      // per compared scan
  std::vector<Eigen::Vector3f> voxels;   // the prior map voxelized (the initial working map)
  std::vector<std::int32_t> prior_leaf;  // per prior-map point: its voxel (pcl_voxel_grid)
};

// Cleans `prior` (world frame) with the scans of `sequence`.
Result run(const std::vector<Eigen::Vector3f>& prior, const Sequence& sequence, const Config& config);

// Reads SEQ_DIR, runs, writes cleaned_map.pcd, labels.bin and timings.csv into OUT_DIR.
void run_method(const RunArgs& args, const Params& params);

}  // namespace dynbench::erasor
