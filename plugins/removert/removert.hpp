// Removert (Kim and Kim, IROS 2020), as the DynamicMap benchmark's build runs it
// (Kin-Zhang/removert eb10a37): multi-resolution range images of each scan and of the whole prior
// map around the scan's origin; a map point whose range differs from the scan's in its pixel by
// more than 5 % of the scan's range is removed. The original's revert stage is an option, off by
// default as in the benchmark. docs/methods/removert.md has the details.
#pragma once

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "dynbench/method_outputs.hpp"
#include "dynbench/params.hpp"
#include "dynbench/point_cloud.hpp"
#include "dynbench/run_main.hpp"
#include "dynbench/sequence.hpp"

namespace dynbench::removert {

// Defaults: what the published build does with config/params_kitti.yaml. That build reads only
// the FOVs and the resolution list from the file, so the file's downsample_voxel_size (0.01) and
// keyframe_gap (5) are not applied: no downsampling, every scan.
struct Config {
  double vfov_deg = 50.0;                              // sequence_vfov: [-vfov/2, vfov/2]
  double hfov_deg = 360.0;                             // sequence_hfov
  std::vector<double> remove_resolutions{2.5, 2.2, 2.0};  // pixels per degree ("magnifier ratio")
  double downsample_voxel_size = 0.0;                  // [m] of the prior map (0: none)
  double dynamic_threshold_ratio = 0.05;               // removed when the ranges differ by > ratio x range
  int keyframe_gap = 1;                                // every this-th scan is compared
  bool pose_rotation = false;                          // rotate into the sensor frame (the build: no)
  bool signed_difference = false;                      // only map points nearer than the scan (the build: |diff|)
  bool revert = false;                                 // the original paper's revert stage
  std::vector<double> revert_resolutions{1.0, 0.9};
};

Config config_from(const Params& params);

// Differences of this size or more [m] are ignored (the build's kValidDiffUpperBound).
constexpr float kValidDifferenceBound = 200.0F;

// One range image: per pixel the nearest range and which point it came from. The pixel
// arithmetic is the build's, in float, so that points on a pixel border land where it put them.
class RangeImage {
 public:
  static constexpr float kEmpty = 1e30F;
  static constexpr std::uint32_t kNoPoint = 0xFFFFFFFFU;

  RangeImage(double vfov_deg, double hfov_deg, double resolution);

  int rows() const { return rows_; }
  int cols() const { return cols_; }
  // The pixel of a point at elevation/azimuth [deg]; out-of-FOV elevations are clamped to the
  // first/last row, as the build does. Float throughout, in the build's order of operations
  // (scan2RangeImg / map2RangeImg): a double version moves points that lie within a rounding
  // error of a pixel border.
  int pixel(float elevation_deg, float azimuth_deg) const {
    const float row = static_cast<float>(rows_) * (1.0F - (elevation_deg + vfov_ / 2.0F) / vfov_);
    const float col = static_cast<float>(cols_) * ((azimuth_deg + hfov_ / 2.0F) / hfov_);
    return round_clamped(row, rows_ - 1) * cols_ + round_clamped(col, cols_ - 1);
  }
  void clear();
  // Strictly nearer replaces: of equal ranges the first added stays.
  void add(int pixel, float range, std::uint32_t index) {
    if (range < range_[static_cast<std::size_t>(pixel)]) {
      range_[static_cast<std::size_t>(pixel)] = range;
      index_[static_cast<std::size_t>(pixel)] = index;
    }
  }
  // Keeps, per pixel, the nearer of this image and `other` (same shape; ties keep this one's).
  void merge(const RangeImage& other);
  float range(int pixel) const { return range_[static_cast<std::size_t>(pixel)]; }
  std::uint32_t index(int pixel) const { return index_[static_cast<std::size_t>(pixel)]; }
  int size() const { return rows_ * cols_; }

 private:
  // min(max(std::round(v), 0), last) for a finite v, without the libm call: round is monotone
  // and the bounds are integers, so clamping first changes nothing, and on [0, last] rounding
  // half away from zero is the truncation plus one when the (exact) fraction is >= 0.5.
  static int round_clamped(float v, int last) {
    v = std::min(std::max(v, 0.0F), static_cast<float>(last));
    const int i = static_cast<int>(v);
    return v - static_cast<float>(i) >= 0.5F ? i + 1 : i;
  }

  float vfov_;
  float hfov_;
  int rows_;
  int cols_;
  std::vector<float> range_;
  std::vector<std::uint32_t> index_;
};

// Range [m], elevation and azimuth [deg] of a point relative to the sensor origin.
struct Spherical {
  float range;
  float elevation_deg;
  float azimuth_deg;
};
Spherical to_spherical(const Eigen::Vector3f& p);

struct Result {
  std::vector<std::uint8_t> removed;   // per prior-map point
  std::vector<FrameTiming> timings;    // per compared scan
};

Result run(const PointCloud& map, const Sequence& sequence, const Config& config);

void run_method(const RunArgs& args, const Params& params);

}  // namespace dynbench::removert
