// BeautyMap (Jia et al., RA-L 2024), as its published build runs it (MKJia/BeautyMap 98bce4a,
// main.py + lib/bee_tree.py, NumPy): the prior map and each scan are encoded as matrices of
// x-y cells whose integer holds one bit per occupied height bin. A bin the map has and the scan
// does not (`~scan & map`) is a candidate; static restoration (range / visibility masks and a
// reverse virtual ray cast) protects what the scan could not see, and a fine ground split keeps
// the ground part of the bin an object stands on. Every prior-map point of a bin or sub-bin any
// scan triggered is removed. The arithmetic is the build's (float32 where NumPy held float32,
// truncation where it called astype(int)), so bins agree point for point.
// docs/methods/beautymap.md has the details.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "dynbench/method_outputs.hpp"
#include "dynbench/params.hpp"
#include "dynbench/point_cloud.hpp"
#include "dynbench/run_main.hpp"
#include "dynbench/sequence.hpp"

namespace dynbench::beautymap {

// Defaults: main.py's CLI defaults and bee_tree.py's constants.
struct Config {
  double dis_range = 40.0;         // [m] side of the square query window around the sensor
  double xy_resolution = 1.0;      // [m] cell edge
  double h_res = 0.5;              // [m] height bin
  int max_height = 32;             // MAX_HEIGHT: height bins per cell (the top one never set)
  double min_z_res = 0.1;          // MIN_Z_RES: [m] floor of the fine sub-bin height
  double ground_ratio = 0.85;      // GPNR: ground share of a bin's points, bottom up
  double range_of_sight = 15.0;    // RANGE_OF_SIGHT [m]: beyond, a cell without scan ground is kept
  double blind_range = 2.0;        // [m] half side of the protected square around the sensor
  int median_window = 5;           // coarse ground: window of lower-index cells (side)
  double median_valid_share = 0.6;  // share of the window that must hold map cells
  double mad_factor = 3.0;         // min z clamped to median +- this x MAD

  // The fine sub-bin height: max(min_z_res, h_res / (max_height - 1)).
  double sub_bin_height() const;
};

Config config_from(const Params& params);

// One column's bins as an integer: bit i set when bin i is occupied.
using Column = std::int64_t;

// Indices of the set bits of `column`, ascending (binTo3id).
std::vector<int> set_bits(Column column);
// The position of the highest set bit above bit 0, as floor(log2((c & -2) + 1)), 0 when none.
int highest_bit_above_ground(Column column);
// The bin below the lowest set bit, log2((c & -c) >> 1) truncated; negative when c has no bit
// above bit 0 (the build's log2(0) = -inf cast to int).
int ground_bin_below_lowest(Column column);

// The bins a list of bin indices registers, by the build's rules (BEENode.register_points): bins
// from 0 upwards; after the first occupied bin, two empty bins in a row end the column; indices
// >= max_height - 1 go, when the walk reaches max_height - 1, to bin max_height - 2, replacing
// the points that were there. slot[p] is the bin of value p (-1: none); count[b] its size.
struct Registration {
  std::vector<int> slot;
  std::vector<std::uint32_t> count;  // max_height entries
  std::uint64_t bins = 0;            // registered bins
  bool overheight = false;           // bin max_height - 2 is the over-height node
};
Registration register_bins(const std::vector<std::int64_t>& values, int max_height);

// The sub-bins a fine ground split triggers: walking the present sub-bins bottom up with the
// cumulative count, the first that reaches `ratio` of `total` stays, every later one is dynamic.
std::uint64_t ground_split(const std::vector<std::uint32_t>& sub_counts, std::uint32_t total, double ratio);

// The prior map encoded (BEETree of the map).
struct MapColumns {
  int order = 0;                      // matrix_order (cells per side)
  Eigen::Vector3f offset{0, 0, 0};    // coordinate_offset: min x, y, z of the map (float)
  std::vector<double> min_z;          // per cell (row-major, x then y); 0 for an empty cell
  std::vector<std::uint8_t> outlier;  // min z clamped up to median - 3 MAD
  std::vector<Column> bits;           // binary_matrix
  std::vector<std::uint8_t> occupied;  // the cell has map points
  // Per cell and bin: the sub-bins a ground split there would trigger (indexed by bin_index).
  std::vector<std::uint32_t> bin_begin;  // per cell: first entry in ground_bits, order*order + 1
  std::vector<std::uint64_t> ground_bits;
  // Per map point: its cell (kNone when not finite), bin and sub-bin (-1: in none).
  std::vector<std::uint32_t> point_cell;
  std::vector<std::int8_t> point_bin;
  std::vector<std::int8_t> point_sub;
  static constexpr std::uint32_t kNone = 0xFFFFFFFFU;

  std::size_t cell(int x, int y) const { return static_cast<std::size_t>(x) * static_cast<std::size_t>(order) + static_cast<std::size_t>(y); }
  // ground_bits of (cell, bin), the bin being set in bits[cell].
  std::uint64_t ground_bits_of(std::size_t cell, int bin) const;
};

// The coarse ground estimate of a cell: the median and MAD of the window's min z values
// (np.median: the mean of the two middle values for an even count). Empty when fewer than
// `needed` values.
struct MedianMad {
  double median = 0.0;
  double mad = 0.0;
};
MedianMad median_mad(std::vector<double> values);

// `viewpoint` is the map file's VIEWPOINT translation, added to the points (the build's hotfix).
MapColumns encode_map(const std::vector<Eigen::Vector3f>& points, const Eigen::Vector3d& viewpoint,
                      const Config& config);

// One scan's query window: the map's matrices cut around the sensor, the scan encoded on the
// map's min z.
struct QueryWindow {
  int order = 0;
  int start_x = 0;  // the window's first map cell
  int start_y = 0;
  double k = 0.0;            // line-of-sight slope [bins per cell]
  double viewpoint_z = 0.0;  // the sensor height above the centre cell's min z [bins] + 0.5
  std::vector<Column> map_bits;   // order * order, row-major
  std::vector<double> map_min_z;
  std::vector<std::uint8_t> map_outlier;
  std::vector<Column> scan_bits;
  std::size_t cell(int x, int y) const { return static_cast<std::size_t>(x) * static_cast<std::size_t>(order) + static_cast<std::size_t>(y); }
};

// False when no scan point falls into the window (the build skips the frame).
bool make_query(const MapColumns& map, const std::vector<Eigen::Vector3f>& scan_points,
                const Eigen::Vector3d& viewpoint, const Config& config, QueryWindow& query);

// Bits protected per window cell: the blind square, cells without scan ground beyond the range
// of sight, and everything above the scan's top bin or above the line of sight
// (generate_static_restoration_mask). Throws std::domain_error when k is not finite.
std::vector<Column> restoration_mask(const QueryWindow& query, const Config& config);

// Bits of `trigger` occluded by scan-occupied bins along a 2-D ray from the centre cell
// (reverse_virtual_ray_casting).
std::vector<Column> reverse_ray_cast(const QueryWindow& query, const std::vector<Column>& trigger);

// One scan's verdict: per window cell the triggered bins, and the bin whose ground split applies.
struct ScanTriggers {
  std::vector<Column> bins;  // order * order
  std::vector<int> ground_bin;
};
ScanTriggers scan_triggers(const QueryWindow& query, const Config& config);

struct Result {
  std::vector<std::uint8_t> removed;  // per prior-map point
  std::vector<FrameTiming> timings;   // per scan
  std::size_t skipped_frames = 0;     // no point in the map window
};

Result run(const std::vector<Eigen::Vector3f>& map_points, const Eigen::Vector3d& map_viewpoint,
           const Sequence& sequence, const Config& config);

void run_method(const RunArgs& args, const Params& params);

}  // namespace dynbench::beautymap
