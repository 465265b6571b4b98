#include "dufomap.hpp"

#include <algorithm>
#include <cmath>
#include <iostream>
#include <limits>
#include <numeric>
#include <string>

#include "dynbench/file_error.hpp"
#include "dynbench/method_outputs.hpp"
#include "dynbench/pcd_io.hpp"
#include "dynbench/sequence.hpp"
#include "dynbench/threads.hpp"
#include "dynbench/timer.hpp"
#include "free_ray_tracer.hpp"
#include "parallel.hpp"
#include "ray_cast.hpp"

namespace dynbench::dufomap {

namespace {

double read_finite(const Params& params, const char* key, double fallback, double low, double high) {
  const double value = params.get_double(key, fallback);
  if (!std::isfinite(value) || value < low || value > high) {
    params.reject(key, "must be in [" + std::to_string(low) + ", " + std::to_string(high) + "], got " +
                           std::to_string(value));
  }
  return value;
}

DownSampling read_down_sampling(const Params& params) {
  const std::string method = params.get_string("down_sampling_method", "center");
  if (method == "none") return DownSampling::none;
  if (method == "center") return DownSampling::center;
  if (method == "centroid") return DownSampling::centroid;
  if (method == "uniform") return DownSampling::uniform;
  params.reject("down_sampling_method",
                "must be \"none\", \"center\", \"centroid\" or \"uniform\", got \"" + method + "\"");
}

Vec3 to_vec(const Eigen::Vector3f& p) { return {p.x(), p.y(), p.z()}; }

// (a - b)^2 summed in float, as the published Vector3::squaredDistance.
float squared_distance(const Vec3& a, const Vec3& b) {
  const float dx = a.x - b.x, dy = a.y - b.y, dz = a.z - b.z;
  return dx * dx + dy * dy + dz * dz;
}

// A counting sort on a 16-bit pseudo-angle around the sensor (stable: ties keep their order).
void sort_by_azimuth(std::vector<Vec3>& goals, const Vec3& sensor) {
  constexpr std::size_t kBuckets = 1 << 16;
  std::vector<std::uint16_t> bucket(goals.size());
  for (std::size_t i = 0; i < goals.size(); ++i) {
    const float dx = goals[i].x - sensor.x, dy = goals[i].y - sensor.y;
    const float p = dy / (std::abs(dx) + std::abs(dy) + 1e-30f);  // in [-1, 1], monotone per half plane
    const float angle = dx < 0.0f ? 2.0f - p : (dy < 0.0f ? 4.0f + p : p);  // in [0, 4)
    bucket[i] = static_cast<std::uint16_t>(std::clamp(angle * (kBuckets / 4.0f), 0.0f, kBuckets - 1.0f));
  }
  std::vector<std::uint32_t> start(kBuckets + 1, 0);
  for (const std::uint16_t b : bucket) ++start[b + 1u];
  std::partial_sum(start.begin(), start.end(), start.begin());
  std::vector<Vec3> sorted(goals.size());
  for (std::size_t i = 0; i < goals.size(); ++i) sorted[start[bucket[i]]++] = goals[i];
  goals.swap(sorted);
}

std::uint64_t sort_key(const VoxelKey& k) {
  constexpr std::int64_t kOffset = std::int64_t{1} << 20;
  return (static_cast<std::uint64_t>(k.x + kOffset) << 42) | (static_cast<std::uint64_t>(k.y + kOffset) << 21) |
         static_cast<std::uint64_t>(k.z + kOffset);
}

}  // namespace

Settings read_settings(const Params& params) {
  Settings s;
  s.resolution = read_finite(params, "resolution", s.resolution, 1e-3, 100.0);
  if (!(s.resolution > 0.0)) params.reject("resolution", "must be positive");
  const std::int64_t inflate = params.get_int("inflate_unknown", s.inflate_unknown);
  if (inflate < 0 || inflate > kMaxErosion) {
    params.reject("inflate_unknown", "must be in [0, " + std::to_string(kMaxErosion) + "] voxels");
  }
  s.inflate_unknown = static_cast<int>(inflate);
  s.inflate_hits_dist = static_cast<float>(read_finite(params, "inflate_hits_dist", s.inflate_hits_dist, 0.0, 100.0));
  s.inflate_unknown_compensation = params.get_bool("inflate_unknown_compensation", s.inflate_unknown_compensation);
  s.ray_passthrough_hits = params.get_bool("ray_passthrough_hits", s.ray_passthrough_hits);
  s.down_sampling = read_down_sampling(params);
  s.min_range = static_cast<float>(read_finite(params, "min_range", s.min_range, 0.0, 1e6));
  s.max_range = static_cast<float>(read_finite(params, "max_range", s.max_range, -1.0, 1e6));
  if (s.max_range < 0.0f && s.max_range != -1.0f) params.reject("max_range", "must be -1 (unlimited) or >= 0");
  s.only_valid = params.get_bool("only_valid", s.only_valid);
  s.online = params.get_bool("online", s.online);
  const std::int64_t threads = params.get_int("threads", s.threads);
  if (threads < 0 || threads > 256) params.reject("threads", "must be in [0, 256] (0: all cores)");
  s.threads = static_cast<int>(threads);
  return s;
}

DufoMap::DufoMap(const Settings& settings) : settings_(settings), geometry_(settings.resolution) {
  threads_ = std::max(1, settings.threads > 0 ? settings.threads : thread_count());
  thread_sets_.resize(static_cast<std::size_t>(threads_));
}

bool DufoMap::accepted(const Eigen::Vector3f& point, const Eigen::Vector3d& sensor) const {
  const Vec3 p = to_vec(point);
  if (!geometry_.in_range(p)) return false;  // also every non-finite point
  const Vec3 s{static_cast<float>(sensor.x()), static_cast<float>(sensor.y()), static_cast<float>(sensor.z())};
  return !(squared_distance(s, p) < settings_.min_range * settings_.min_range);
}

bool DufoMap::seen_free(const Eigen::Vector3f& point) const {
  const Vec3 p = to_vec(point);
  return geometry_.in_range(p) && seen_free_.test(geometry_.key(p));
}

std::vector<Vec3> DufoMap::ray_goals(const std::vector<Eigen::Vector3f>& points, const Vec3& sensor,
                                     ScanStats& stats) {
  const Eigen::Vector3d sensor_d(sensor.x, sensor.y, sensor.z);
  const bool limit = settings_.only_valid && settings_.max_range >= 0.0f;
  const float max_sq = settings_.max_range * settings_.max_range;
  std::vector<std::uint32_t> used;
  used.reserve(points.size());
  for (std::uint32_t i = 0; i < points.size(); ++i) {
    if (!accepted(points[i], sensor_d)) continue;
    if (limit && squared_distance(sensor, to_vec(points[i])) > max_sq) continue;
    used.push_back(i);
  }
  stats.integrated = used.size();

  std::vector<Vec3> goals;
  if (settings_.down_sampling == DownSampling::none) {
    goals.reserve(used.size());
    for (const std::uint32_t i : used) goals.push_back(to_vec(points[i]));
    return goals;
  }
  if (settings_.down_sampling == DownSampling::center) {
    // One goal per occupied voxel: its centre.
    occupied_.clear();
    VoxelWriter writer(occupied_);
    for (const std::uint32_t i : used) writer.set(geometry_.key(to_vec(points[i])));
    for_each_voxel(occupied_, [this, &goals](const VoxelKey& k) { goals.push_back(geometry_.centre(k)); });
    return goals;
  }
  // centroid / uniform: the points of each voxel together, in input order (the published build
  // sorts by voxel with an unstable parallel sort, so its order inside a voxel is arbitrary).
  std::vector<std::pair<std::uint64_t, std::uint32_t>> by_voxel;
  by_voxel.reserve(used.size());
  for (const std::uint32_t i : used) by_voxel.emplace_back(sort_key(geometry_.key(to_vec(points[i]))), i);
  std::stable_sort(by_voxel.begin(), by_voxel.end(),
                   [](const auto& a, const auto& b) { return a.first < b.first; });
  for (std::size_t first = 0; first < by_voxel.size();) {
    std::size_t last = first + 1;
    while (last < by_voxel.size() && by_voxel[last].first == by_voxel[first].first) ++last;
    if (settings_.down_sampling == DownSampling::centroid) {
      Vec3 sum;
      for (std::size_t j = first; j < last; ++j) {
        const Vec3 p = to_vec(points[by_voxel[j].second]);
        sum = {sum.x + p.x, sum.y + p.y, sum.z + p.z};
      }
      goals.push_back(sum / static_cast<float>(last - first));
    } else {
      const Vec3 centre = geometry_.centre(geometry_.key(to_vec(points[by_voxel[first].second])));
      Vec3 closest = to_vec(points[by_voxel[first].second]);
      float best = squared_distance(centre, closest);
      for (std::size_t j = first + 1; j < last; ++j) {
        const Vec3 p = to_vec(points[by_voxel[j].second]);
        const float d = squared_distance(centre, p);
        if (d < best) {
          best = d;
          closest = p;
        }
      }
      goals.push_back(closest);
    }
    first = last;
  }
  return goals;
}

void DufoMap::collect(VoxelBits& into) {
  if (thread_sets_.size() == 1) {
    std::swap(into, thread_sets_.front());  // the old set's memory is reused next time
    return;
  }
  into.clear();
  for (const VoxelBits& set : thread_sets_) into.merge(set);
}

ScanStats DufoMap::integrate(const std::vector<Eigen::Vector3f>& points, const Eigen::Vector3d& sensor_pose) {
  ScanStats stats;
  stats.points = points.size();
  const Vec3 sensor{static_cast<float>(sensor_pose.x()), static_cast<float>(sensor_pose.y()),
                    static_cast<float>(sensor_pose.z())};
  if (!geometry_.in_range(sensor)) {
    stats.origin_in_range = false;
    return stats;
  }
  std::vector<Vec3> goals = ray_goals(points, sensor, stats);
  stats.goals = goals.size();
  // Rays in azimuth order: neighbouring rays share most of their voxels (cache), and a thread's
  // chunk of goals is one sector. The sets built are the same in any order.
  sort_by_azimuth(goals, sensor);
  if (goals.empty()) return stats;
  const float band = settings_.inflate_hits_dist;
  const float min_range = settings_.min_range;

  // Every goal's hit band first: the free rays stop at any of them.
  for (VoxelBits& set : thread_sets_) set.clear();
  parallel_chunks(threads_, goals.size(), 2048, [&](int thread, std::size_t begin, std::size_t end) {
    VoxelWriter hit(thread_sets_[static_cast<std::size_t>(thread)]);
    for (std::size_t g = begin; g < end; ++g) {
      cast_hit_band(geometry_, sensor, goals[g], band, min_range, [&hit](const VoxelKey& k) { hit.set(k); });
    }
  });
  collect(hits_);

  const float max_distance = settings_.max_range < 0.0f ? std::numeric_limits<float>::max() : settings_.max_range;
  const int compensation = settings_.inflate_unknown_compensation ? settings_.inflate_unknown : 0;
  const FreeRayTracer tracer(geometry_, sensor, max_distance, compensation, settings_.ray_passthrough_hits);
  for (VoxelBits& set : thread_sets_) set.clear();
  parallel_chunks(threads_, goals.size(), 512, [&](int thread, std::size_t begin, std::size_t end) {
    VoxelBits& mine = thread_sets_[static_cast<std::size_t>(thread)];
    for (std::size_t g = begin; g < end; ++g) tracer.trace(goals[g], hits_, mine);
  });
  collect(misses_);

  void_.clear();
  extractor_.extract(misses_, hits_, settings_.inflate_unknown, void_, threads_);
  seen_free_.merge(void_);
  return stats;
}

void run_method(const RunArgs& args, const Params& params) {
  const Settings settings = read_settings(params);
  const std::vector<std::filesystem::path> files = list_scan_files(args.sequence_dir);

  DufoMap map(settings);
  std::vector<FrameTiming> timings;
  std::vector<std::vector<std::uint8_t>> online_labels;  // DUFOMap*: decided right after each scan
  std::size_t total_points = 0;
  for (std::size_t frame = 0; frame < files.size(); ++frame) {
    const Scan scan = read_scan(files[frame]);  // reading is not the method's time
    const Timer timer;
    const ScanStats stats = map.integrate(scan.cloud.points, scan.viewpoint.translation);
    if (settings.online) {
      std::vector<std::uint8_t> labels(scan.cloud.size());
      for (std::size_t i = 0; i < scan.cloud.size(); ++i) {
        const Eigen::Vector3f& p = scan.cloud.points[i];
        labels[i] = map.accepted(p, scan.viewpoint.translation) && !map.seen_free(p) ? kStatic : kDynamic;
      }
      online_labels.push_back(std::move(labels));
    }
    timings.push_back({frame, timer.seconds()});
    total_points += scan.cloud.size();
    if (!stats.origin_in_range) {
      std::cerr << "warning: " << scan.file.string() << ": sensor origin is outside the map's range (+-"
                << std::ldexp(settings.resolution, kMapLevels - 2) << " m at resolution " << settings.resolution
                << "); nothing cleared from this scan\n";
    }
  }

  // The map is final: a second pass over the scans labels every point and writes the ones kept
  // (re-reading costs less memory than holding the sequence).
  PointCloud cleaned;
  cleaned.points.reserve(total_points);
  std::vector<std::uint8_t> labels;
  labels.reserve(total_points);
  std::size_t unusable = 0;
  for (std::size_t frame = 0; frame < files.size(); ++frame) {
    const Scan scan = read_scan(files[frame]);
    if (settings.online && online_labels[frame].size() != scan.cloud.size()) {
      throw FileError(scan.file, "changed while the method was running");
    }
    for (std::size_t i = 0; i < scan.cloud.size(); ++i) {
      const Eigen::Vector3f& p = scan.cloud.points[i];
      const bool usable = map.accepted(p, scan.viewpoint.translation);
      if (!map.geometry().in_range(Vec3{p.x(), p.y(), p.z()})) ++unusable;
      const bool kept = settings.online ? online_labels[frame][i] == kStatic : usable && !map.seen_free(p);
      labels.push_back(kept ? kStatic : kDynamic);
      if (kept) cleaned.points.push_back(p);
    }
  }
  if (unusable > 0) {
    std::cerr << "warning: " << args.sequence_dir.string() << ": " << unusable
              << " points are not finite or outside the map's range; they are not in the cleaned map\n";
  }
  // Intensity is left out on purpose: in published sequences it encodes the ground truth.
  write_pcd(args.output(kCleanedMapFile), cleaned);
  write_labels(args.output(kLabelsFile), labels);
  write_frame_timings(args.output(kTimingsFile), timings);
}

}  // namespace dynbench::dufomap
