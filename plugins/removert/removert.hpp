// Removert (Kim and Kim, IROS 2020), as the DynamicMap benchmark's build runs it
// (Kin-Zhang/removert eb10a37): multi-resolution range images of each scan and of the whole prior
// map around the scan's origin; a map point whose range differs from the scan's in its pixel by
// more than 5 % of the scan's range is removed. The original's revert stage is an option, off by
// default as in the benchmark. docs/methods/removert.md has the details.
#pragma once

#include <algorithm>
#include <cstddef>
#include <cmath>
#include <cstdint>
#include <limits>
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
  // The row / column of a point at elevation / azimuth [deg]; out-of-FOV elevations are clamped
  // to the first / last row, as the build does. Float throughout, in the build's order of
  // operations (scan2RangeImg / map2RangeImg): a double version moves points that lie within a
  // rounding error of a pixel border.
  int row(float elevation_deg) const {
    return round_clamped(static_cast<float>(rows_) * (1.0F - (elevation_deg + vfov_ / 2.0F) / vfov_), rows_ - 1);
  }
  int col(float azimuth_deg) const {
    return round_clamped(static_cast<float>(cols_) * ((azimuth_deg + hfov_ / 2.0F) / hfov_), cols_ - 1);
  }
  int pixel(float elevation_deg, float azimuth_deg) const { return row(elevation_deg) * cols_ + col(azimuth_deg); }
  // The same row / column from fast_atan2 angles [rad], or -1 where the angle lies too near a
  // border to tell (within fast_atan2's error plus the float pipeline's rounding): the caller
  // then takes row() / col() of the build's angle.
  int fast_row(double elevation_rad) const {
    return fast_round(row_centre_ - elevation_rad * row_scale_, row_guard_, rows_ - 1);
  }
  int fast_col(double azimuth_rad) const {
    return fast_round(col_centre_ + azimuth_rad * col_scale_, col_guard_, cols_ - 1);
  }
  void clear();
  // Strictly nearer replaces: of equal ranges the first added stays.
  void add(int pixel, float range, std::uint32_t index) {
    Cell& cell = cells_[static_cast<std::size_t>(pixel)];
    if (range < cell.range) cell = {range, index};
  }
  // Keeps, per pixel, the nearer of this image and `other` (same shape; ties keep this one's).
  void merge(const RangeImage& other);
  float range(int pixel) const { return cells_[static_cast<std::size_t>(pixel)].range; }
  std::uint32_t index(int pixel) const { return cells_[static_cast<std::size_t>(pixel)].index; }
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
  // round(t) clamped to [0, last], or -1 when t is within `guard` of a half-integer (or NaN).
  static int fast_round(double t, double guard, int last) {
    if (!(std::abs(t) < 1e9)) return -1;  // NaN (a point at the origin): no int conversion
    int i = static_cast<int>(t);
    if (t < static_cast<double>(i)) --i;  // floor
    const double fraction = t - static_cast<double>(i);
    if (!(std::abs(fraction - 0.5) > guard)) return -1;
    if (fraction > 0.5) ++i;
    return std::min(std::max(i, 0), last);
  }

  float vfov_;
  float hfov_;
  int rows_;
  int cols_;
  // centre -/+ angle [rad] x scale is the row / column coordinate, in exact arithmetic, that
  // row() / col() round.
  double row_centre_;
  double row_scale_;
  double row_guard_;
  double col_centre_;
  double col_scale_;
  double col_guard_;
  // Range and index side by side: one cache line per add() (the map's adds are scattered).
  struct Cell {
    float range;
    std::uint32_t index;
  };
  std::vector<Cell> cells_;
};

// Range [m], elevation and azimuth [deg] of a point relative to the sensor origin: the build's
// cart2sph and rad2deg, the reference Projection bins by.
struct Spherical {
  float range;
  float elevation_deg;
  float azimuth_deg;
};
Spherical to_spherical(const Eigen::Vector3f& p);

// atan2(y, x) [rad] within kFastAngleError of std::atan2 (and so of the float atan2f the build
// calls); NaN when x = y = 0. Binning by it, with the exact angle near pixel borders only,
// avoids two atan2f calls per map point, scan and resolution, most of the method's time.
constexpr double kFastAngleError = 1e-5;
inline double fast_atan2(double y, double x) {
  constexpr double kPi = 3.14159265358979323846;
  constexpr double kHalfPi = kPi / 2.0;
  const double ax = std::abs(x);
  const double ay = std::abs(y);
  const double larger = std::max(ax, ay);
  if (!(larger > 0.0)) return std::numeric_limits<double>::quiet_NaN();
  // atan on [0, 1] by an odd minimax polynomial (error below 2e-6 rad), then the octant.
  const double a = std::min(ax, ay) / larger;
  const double s = a * a;
  double t = (((((-0.01172120 * s + 0.05265332) * s - 0.11643287) * s + 0.19354346) * s - 0.33262347) * s +
              0.99997726) * a;
  if (ay > ax) t = kHalfPi - t;
  if (x < 0.0) t = kPi - t;
  return std::signbit(y) ? -t : t;  // atan2(-0, x < 0) is -pi
}

// A point's range and pixels in several images: the pixels from fast_atan2 angles, the build's
// float angles (to_spherical) computed only where an image needs them. pixel() always equals
// image.pixel() of to_spherical(p).
class Projection {
 public:
  explicit Projection(const Eigen::Vector3f& p)
      : x_(p.x()),
        y_(p.y()),
        z_(p.z()),
        horizontal_(std::sqrt(x_ * x_ + y_ * y_)),
        range_(std::sqrt(x_ * x_ + y_ * y_ + z_ * z_)),
        elevation_(fast_atan2(z_, horizontal_)),
        azimuth_(fast_atan2(y_, x_)),
        elevation_deg_(0.0F),
        azimuth_deg_(0.0F) {}
  float range() const { return range_; }
  int pixel(const RangeImage& image) {
    int r = image.fast_row(elevation_);
    if (r < 0) r = image.row(exact_elevation_deg());
    int c = image.fast_col(azimuth_);
    if (c < 0) c = image.col(exact_azimuth_deg());
    return r * image.cols() + c;
  }

 private:
  float exact_elevation_deg();
  float exact_azimuth_deg();

  float x_;
  float y_;
  float z_;
  float horizontal_;
  float range_;
  double elevation_;
  double azimuth_;
  float elevation_deg_;
  float azimuth_deg_;
  bool have_elevation_deg_ = false;
  bool have_azimuth_deg_ = false;
};

struct Result {
  std::vector<std::uint8_t> removed;   // per prior-map point
  std::vector<FrameTiming> timings;    // per compared scan
};

Result run(const PointCloud& map, const Sequence& sequence, const Config& config);

void run_method(const RunArgs& args, const Params& params);

}  // namespace dynbench::removert
