#include "removert.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

#include "dynbench/prior_map.hpp"
#include "dynbench/threads.hpp"
#include "dynbench/timer.hpp"

namespace dynbench::removert {

namespace {

constexpr double kPi = 3.14159265358979323846;  // M_PI

// The build's rad2deg: a float argument, the product and quotient in double.
float degrees(float radians) { return static_cast<float>(static_cast<double>(radians) * 180.0 / kPi); }

std::vector<double> resolutions(const Params& params, const std::string& key,
                                const std::vector<double>& fallback) {
  std::vector<double> values = params.get_double_list(key, fallback);
  for (double v : values) {
    if (!(v > 0.0 && v <= 100.0)) params.reject(key, "resolutions must be in (0, 100] pixels/deg");
  }
  return values;
}

// [pixels] more than the float pipeline from an angle to row() / col() can be off the exact
// value: a few float roundings of numbers below 1000 (~1e-4), with a margin.
constexpr double kFloatSlack = 1e-3;

// The build's resetRimgSize: FOV and resolution as floats, their product rounded.
int pixels(double fov, double resolution) {
  const float n = std::round(static_cast<float>(fov) * static_cast<float>(resolution));
  return std::max(1, static_cast<int>(n));
}

}  // namespace

Config config_from(const Params& params) {
  const Config d;
  Config c;
  c.vfov_deg = params.get_double("sequence_vfov", d.vfov_deg);
  c.hfov_deg = params.get_double("sequence_hfov", d.hfov_deg);
  if (!(c.vfov_deg > 0.0 && c.vfov_deg <= 180.0)) params.reject("sequence_vfov", "must be in (0, 180]");
  if (!(c.hfov_deg > 0.0 && c.hfov_deg <= 360.0)) params.reject("sequence_hfov", "must be in (0, 360]");
  c.remove_resolutions = resolutions(params, "remove_resolution_list", d.remove_resolutions);
  if (c.remove_resolutions.empty()) params.reject("remove_resolution_list", "must not be empty");
  c.downsample_voxel_size = params.get_double("downsample_voxel_size", d.downsample_voxel_size);
  if (c.downsample_voxel_size < 0.0) params.reject("downsample_voxel_size", "must be >= 0 (0: none)");
  c.dynamic_threshold_ratio = params.get_double("dynamic_threshold_ratio", d.dynamic_threshold_ratio);
  if (!(c.dynamic_threshold_ratio >= 0.0)) params.reject("dynamic_threshold_ratio", "must be >= 0");
  const std::int64_t gap = params.get_int("keyframe_gap", d.keyframe_gap);
  if (gap < 1 || gap > 1000000) params.reject("keyframe_gap", "must be in [1, 1000000]");
  c.keyframe_gap = static_cast<int>(gap);
  c.pose_rotation = params.get_bool("pose_rotation", d.pose_rotation);
  c.signed_difference = params.get_bool("signed_difference", d.signed_difference);
  c.revert = params.get_bool("revert", d.revert);
  c.revert_resolutions = resolutions(params, "revert_resolution_list", d.revert_resolutions);
  return c;
}

RangeImage::RangeImage(double vfov_deg, double hfov_deg, double resolution)
    : vfov_(static_cast<float>(vfov_deg)),
      hfov_(static_cast<float>(hfov_deg)),
      rows_(pixels(vfov_deg, resolution)),
      cols_(pixels(hfov_deg, resolution)),
      row_centre_(rows_ * (1.0 - (static_cast<double>(vfov_) / 2.0) / vfov_)),
      row_scale_(180.0 / kPi * rows_ / vfov_),
      row_guard_(kFastAngleError * row_scale_ + kFloatSlack),
      col_centre_(cols_ * ((static_cast<double>(hfov_) / 2.0) / hfov_)),
      col_scale_(180.0 / kPi * cols_ / hfov_),
      col_guard_(kFastAngleError * col_scale_ + kFloatSlack),
      cells_(static_cast<std::size_t>(rows_) * static_cast<std::size_t>(cols_), Cell{kEmpty, kNoPoint}) {}

void RangeImage::clear() {
  std::fill(cells_.begin(), cells_.end(), Cell{kEmpty, kNoPoint});
}

void RangeImage::merge(const RangeImage& other) {
  for (std::size_t i = 0; i < cells_.size(); ++i) {
    if (other.cells_[i].range < cells_[i].range) cells_[i] = other.cells_[i];
  }
}

// The build's cart2sph, scalar (no SIMD reordering of the sums).
Spherical to_spherical(const Eigen::Vector3f& p) {
  const float x = p.x();
  const float y = p.y();
  const float z = p.z();
  const float azimuth = std::atan2(y, x);
  const float elevation = std::atan2(z, std::sqrt(x * x + y * y));
  const float range = std::sqrt(x * x + y * y + z * z);
  return {range, degrees(elevation), degrees(azimuth)};
}

// As to_spherical().
float Projection::exact_elevation_deg() {
  if (!have_elevation_deg_) {
    elevation_deg_ = degrees(std::atan2(z_, horizontal_));
    have_elevation_deg_ = true;
  }
  return elevation_deg_;
}

float Projection::exact_azimuth_deg() {
  if (!have_azimuth_deg_) {
    azimuth_deg_ = degrees(std::atan2(y_, x_));
    have_azimuth_deg_ = true;
  }
  return azimuth_deg_;
}

namespace {

// A world point relative to the scan's sensor. The build subtracts the VIEWPOINT translation
// (as floats) and ignores its rotation: the images are world-aligned around the sensor, so a
// pitched or rolled sensor's rows are not its beams. `rotate` (pose_rotation) uses the full pose.
struct SensorFrame {
  Eigen::Vector3f origin;
  Eigen::Matrix3f to_sensor;
  bool rotate;

  Projection operator()(const Eigen::Vector3f& world) const {
    const Eigen::Vector3f relative = world - origin;
    return Projection(rotate ? Eigen::Vector3f(to_sensor * relative) : relative);
  }
};

// Projects the `selected` map points (all when empty) into one image per resolution, in
// parallel: each thread fills its own images, merged afterwards in thread order, so that of
// equal ranges the lowest index stays, as in a serial loop.
void project_map(const std::vector<Eigen::Vector3f>& points, const std::vector<std::uint8_t>* selected,
                 const SensorFrame& frame, std::vector<std::vector<RangeImage>>& per_thread,
                 std::vector<RangeImage>& out) {
  const auto n = static_cast<std::ptrdiff_t>(points.size());
#pragma omp parallel
  {
    std::vector<RangeImage>& mine = per_thread[static_cast<std::size_t>(thread_id())];
    for (RangeImage& image : mine) image.clear();
#pragma omp for schedule(static)
    for (std::ptrdiff_t i = 0; i < n; ++i) {
      const auto k = static_cast<std::size_t>(i);
      if (selected != nullptr && !(*selected)[k]) continue;
      Projection projection = frame(points[k]);
      for (RangeImage& image : mine) {
        image.add(projection.pixel(image), projection.range(), static_cast<std::uint32_t>(k));
      }
    }
  }
  for (std::size_t r = 0; r < out.size(); ++r) {
    out[r] = per_thread[0][r];
    for (std::size_t t = 1; t < per_thread.size(); ++t) out[r].merge(per_thread[t][r]);
  }
}

std::vector<RangeImage> images_for(const Config& c, const std::vector<double>& resolutions) {
  std::vector<RangeImage> images;
  for (double r : resolutions) images.emplace_back(c.vfov_deg, c.hfov_deg, r);
  return images;
}

}  // namespace

Result run(const PointCloud& map, const Sequence& sequence, const Config& config) {
  const offline::VoxelGrid grid = offline::voxelize(map.points, config.downsample_voxel_size);
  const std::vector<Eigen::Vector3f>& points = grid.centroids;
  std::vector<std::uint8_t> dynamic(points.size(), 0);

  const auto threads = static_cast<std::size_t>(thread_count());
  const auto stage = [&](const std::vector<double>& resolutions, bool reverting, Result& result) {
    std::vector<std::vector<RangeImage>> per_thread(threads, images_for(config, resolutions));
    std::vector<RangeImage> map_images = images_for(config, resolutions);
    std::vector<RangeImage> scan_images = images_for(config, resolutions);
    const auto ratio = static_cast<float>(config.dynamic_threshold_ratio);
    for (std::size_t frame = 0; frame < sequence.scans.size(); ++frame) {
      if (frame % static_cast<std::size_t>(config.keyframe_gap) != 0) continue;
      const Timer timer;
      const Scan& scan = sequence.scans[frame];
      const Eigen::Isometry3d pose = scan.sensor_pose();
      const SensorFrame sensor{pose.translation().cast<float>(), pose.linear().transpose().cast<float>(),
                               config.pose_rotation};
      for (RangeImage& image : scan_images) image.clear();
      for (const Eigen::Vector3f& p : scan.cloud.points) {
        if (!p.allFinite()) continue;
        Projection projection = sensor(p);
        for (RangeImage& image : scan_images) image.add(projection.pixel(image), projection.range(), 0);
      }
      // Removing projects the whole map (the benchmark never shrinks it: a pixel's nearest
      // point hides the ones behind it); reverting projects only the points removed so far.
      project_map(points, reverting ? &dynamic : nullptr, sensor, per_thread, map_images);
      for (std::size_t r = 0; r < map_images.size(); ++r) {
        const RangeImage& scan_image = scan_images[r];
        const RangeImage& map_image = map_images[r];
        for (int px = 0; px < map_image.size(); ++px) {
          const float scan_range = scan_image.range(px);
          const std::uint32_t index = map_image.index(px);
          if (scan_range >= RangeImage::kEmpty || index == RangeImage::kNoPoint) continue;
          const float signed_difference = scan_range - map_image.range(px);
          const float difference = std::abs(signed_difference);
          if (reverting) {
            if (difference <= ratio * scan_range) dynamic[index] = 0;
            continue;
          }
          // The build takes |scan - map| (cv::absdiff), so a map point behind the scan's is
          // removed too; with the scan part of the map that needs a map that differs from
          // the concatenated scans. signed_difference keeps only the seen-through ones (eq. 1).
          const float tested = config.signed_difference ? signed_difference : difference;
          if (tested < kValidDifferenceBound && tested > ratio * scan_range) dynamic[index] = 1;
        }
      }
      if (!reverting) result.timings.push_back({frame, timer.seconds()});
    }
  };

  Result result;
  stage(config.remove_resolutions, false, result);
  if (config.revert) stage(config.revert_resolutions, true, result);

  result.removed.assign(map.size(), 0);
  for (std::size_t i = 0; i < map.size(); ++i) {
    const std::uint32_t v = grid.point_voxel[i];
    if (v != offline::VoxelGrid::kNoVoxel && dynamic[v]) result.removed[i] = 1;
  }
  return result;
}

void run_method(const RunArgs& args, const Params& params) {
  const Config config = config_from(params);
  const Sequence sequence = read_sequence(args.sequence_dir);
  const offline::PriorMap map = offline::load_prior_map(sequence);
  const Result result = run(map.cloud, sequence, config);
  offline::write_outputs(args, "removert", map, sequence, result.removed, result.timings);
}

}  // namespace dynbench::removert
