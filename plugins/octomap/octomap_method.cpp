#include "octomap_method.hpp"

#include <omp.h>
#include <time.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <fstream>
#include <iostream>
#include <sstream>
#include <stdexcept>
#include <string>

#include "batch_update.hpp"
#include "dynbench/atomic_file.hpp"
#include "dynbench/file_error.hpp"
#include "dynbench/pcd_io.hpp"
#include "dynbench/sequence.hpp"
#include "dynbench/timer.hpp"

namespace dynbench::octomap_method {

namespace {

double read_probability(const Params& params, const char* key, double fallback) {
  const double value = params.get_double(key, fallback);
  if (!(value > 0.0 && value < 1.0)) {
    params.reject(key, "must be in (0, 1), got " + std::to_string(value));
  }
  return value;
}

double read_positive(const Params& params, const char* key, double fallback) {
  const double value = params.get_double(key, fallback);
  if (!(value > 0.0) || !std::isfinite(value)) {
    params.reject(key, "must be positive, got " + std::to_string(value));
  }
  return value;
}

// Voxel columns of 2^6 = 64 voxels (6.4 m at 0.1 m) side, dealt to the shards diagonally, so
// that every shard gets about the same share of any street.
constexpr unsigned kShardColumnBits = 6;

}  // namespace

Settings read_settings(const Params& params, Variant variant) {
  Settings s;
  const std::string precision = params.get_string("parameter_precision", "float");
  if (precision != "float" && precision != "double") {
    params.reject("parameter_precision", "must be \"float\" or \"double\", got \"" + precision + "\"");
  }
  // The published build holds its configuration in floats: a resolution of 0.1 is the octree's
  // 0.100000001490116..., which moves the voxel boundaries (and decides a few points per
  // fixture); the other values round too.
  const bool as_float = precision == "float";
  const auto stored = [as_float](double value) {
    return as_float ? static_cast<double>(static_cast<float>(value)) : value;
  };
  s.resolution = stored(read_positive(params, "resolution", s.resolution));
  s.prob_hit = stored(read_probability(params, "prob_hit", s.prob_hit));
  s.prob_miss = stored(read_probability(params, "prob_miss", s.prob_miss));
  s.clamping_min = stored(read_probability(params, "clamping_min", s.clamping_min));
  s.clamping_max = stored(read_probability(params, "clamping_max", s.clamping_max));
  if (!(s.prob_hit > 0.5)) params.reject("prob_hit", "must be above 0.5 (a hit raises occupancy)");
  if (!(s.prob_miss < 0.5)) params.reject("prob_miss", "must be below 0.5 (a miss lowers occupancy)");
  if (!(s.clamping_min < 0.5 && s.clamping_max > 0.5)) {
    params.reject("clamping_min", "must be below 0.5 and clamping_max above it");
  }
  const std::string rule = params.get_string("update_rule", "miss_then_hit");
  if (rule == "miss_then_hit") {
    s.update_rule = UpdateRule::miss_then_hit;
  } else if (rule == "hit_wins") {
    s.update_rule = UpdateRule::hit_wins;
  } else {
    params.reject("update_rule", "must be \"miss_then_hit\" or \"hit_wins\", got \"" + rule + "\"");
  }
  const std::int64_t threads = params.get_int("threads", s.threads);
  if (threads < 0 || threads > 256) params.reject("threads", "must be in [0, 256] (0: all cores)");
  s.threads = static_cast<int>(threads);
  const std::int64_t prune = params.get_int("prune_interval", s.prune_interval);
  if (prune < 0) params.reject("prune_interval", "must be >= 0 (0: never prune)");
  s.prune_interval = static_cast<int>(prune);

  if (variant == Variant::ground || variant == Variant::ground_filter) {
    s.estimate_ground = true;
    const std::string method = params.get_string("ground_method", "largest_plane");
    if (method == "largest_plane") {
      s.ground.method = GroundMethod::largest_plane;
    } else if (method == "plane_distance") {
      s.ground.method = GroundMethod::by_plane_distance;
    } else {
      params.reject("ground_method", "must be \"largest_plane\" or \"plane_distance\", got \"" + method + "\"");
    }
    s.ground.ransac.distance_threshold =
        stored(read_positive(params, "ground_distance_threshold", s.ground.ransac.distance_threshold));
    s.ground.ransac.angle_threshold =
        stored(read_positive(params, "ground_angle_threshold", s.ground.ransac.angle_threshold));
    if (s.ground.ransac.angle_threshold >= M_PI / 2) {
      params.reject("ground_angle_threshold", "must be below pi/2");
    }
    s.ground.plane_distance = stored(read_positive(params, "ground_plane_distance", s.ground.plane_distance));
    const std::int64_t iterations = params.get_int("ransac_max_iterations", s.ground.ransac.max_iterations);
    if (iterations < 1 || iterations > 1000000) params.reject("ransac_max_iterations", "must be in [1, 1e6]");
    s.ground.ransac.max_iterations = static_cast<int>(iterations);
    const double height = params.get_double("sensor_height", -1.0);
    if (height >= 0) s.mount_height = height;
  }
  if (variant == Variant::ground_filter) {
    s.filter_noise = true;
    const std::int64_t k = params.get_int("sor_mean_k", s.outliers.mean_k);
    if (k < 1 || k > 10000) params.reject("sor_mean_k", "must be in [1, 10000]");
    s.outliers.mean_k = static_cast<int>(k);
    s.outliers.std_multiplier = stored(params.get_double("sor_std_multiplier", s.outliers.std_multiplier));
    if (!std::isfinite(s.outliers.std_multiplier)) params.reject("sor_std_multiplier", "must be finite");
    const std::string order = params.get_string("sor_parameters", "swapped");
    if (order == "swapped") {
      s.swap_outlier_parameters = true;
    } else if (order == "as_configured") {
      s.swap_outlier_parameters = false;
    } else {
      params.reject("sor_parameters", "must be \"swapped\" or \"as_configured\", got \"" + order + "\"");
    }
  }
  return s;
}

OctomapRemover::OctomapRemover(const Settings& settings)
    : settings_(settings), mount_height_(settings.mount_height) {
  threads_ = settings.threads > 0 ? settings.threads : omp_get_max_threads();
  threads_ = std::max(threads_, 1);
  const int shards = threads_;
  for (int s = 0; s < shards; ++s) {
    auto tree = std::make_unique<octomap::OcTree>(settings.resolution);
    tree->setProbHit(settings.prob_hit);
    tree->setProbMiss(settings.prob_miss);
    tree->setClampingThresMin(settings.clamping_min);
    tree->setClampingThresMax(settings.clamping_max);
    trees_.push_back(std::move(tree));
  }
  free_.resize(static_cast<std::size_t>(threads_ * shards));
  occupied_.resize(static_cast<std::size_t>(threads_ * shards));
}

std::size_t OctomapRemover::shard_of(PackedKey key) const {
  if (trees_.size() == 1) return 0;
  const std::size_t column_x = (key & 0xffff) >> kShardColumnBits;
  const std::size_t column_y = ((key >> 16) & 0xffff) >> kShardColumnBits;
  return (column_x + column_y) % trees_.size();
}

std::vector<std::uint8_t> OctomapRemover::integrate(const std::vector<Eigen::Vector3f>& points,
                                                    const Eigen::Vector3d& origin,
                                                    FrameProfile* profile, bool* skipped) {
  FrameProfile local;
  FrameProfile& prof = profile ? *profile : local;
  prof = FrameProfile{};
  prof.points = points.size();
  const octomap::OcTree& geometry = *trees_.front();
  const octomap::point3d sensor(static_cast<float>(origin.x()), static_cast<float>(origin.y()),
                                static_cast<float>(origin.z()));
  octomap::OcTreeKey origin_key;
  if (skipped) *skipped = false;
  if (!geometry.coordToKeyChecked(sensor, origin_key)) {
    if (skipped) *skipped = true;
    return std::vector<std::uint8_t>(points.size(), kInvalid);
  }

  std::vector<std::uint8_t> roles(points.size(), kCast);
  std::vector<std::uint32_t> valid;
  valid.reserve(points.size());
  for (std::uint32_t i = 0; i < points.size(); ++i) {
    if (points[i].allFinite()) {
      valid.push_back(i);
    } else {
      roles[i] = kInvalid;
    }
  }

  Timer timer;
  if (settings_.filter_noise) {
    std::vector<std::uint8_t> keep(points.size(), 0);
    const OutlierSettings filter =
        settings_.swap_outlier_parameters ? swapped(settings_.outliers) : settings_.outliers;
    prof.noise = remove_statistical_outliers(points, valid, filter, keep);
    std::vector<std::uint32_t> kept;
    kept.reserve(valid.size() - prof.noise);
    for (const std::uint32_t i : valid) {
      if (keep[i]) {
        kept.push_back(i);
      } else {
        roles[i] = kNoise;
      }
    }
    valid.swap(kept);
  }
  prof.filter_s = timer.seconds();

  timer.restart();
  if (settings_.estimate_ground) {
    std::vector<std::uint8_t> is_ground(points.size(), 0);
    // w GF, published: PCL's filter passes non-finite points on (their mean distance counts as
    // 0), so they are in the cloud the RANSAC draws from; a draw holding one makes a NaN model
    // with no inliers, which uses up an iteration. w G removes them first.
    std::vector<std::uint32_t> nan_too;
    if (settings_.filter_noise && settings_.ground.method == GroundMethod::largest_plane &&
        valid.size() + prof.noise < points.size()) {
      nan_too.reserve(points.size() - prof.noise);
      for (std::uint32_t i = 0; i < points.size(); ++i) {
        if (roles[i] != kNoise) nan_too.push_back(i);
      }
    }
    const std::vector<std::uint32_t>& candidates = nan_too.empty() ? valid : nan_too;
    const auto plane = segment_ground(points, candidates, origin, mount_height_, settings_.ground, is_ground);
    if (plane && !mount_height_) mount_height_ = origin.z() - plane->height_at(origin.x(), origin.y());
    for (const std::uint32_t i : valid) {
      if (is_ground[i]) {
        roles[i] = kGround;
        ++prof.ground;
      }
    }
  }
  prof.ground_s = timer.seconds();

  // Phase 1, in parallel over points: the key rays, into per-(thread, shard) sets.
  timer.restart();
  const std::size_t shards = trees_.size();
  for (auto& set : free_) set.clear();
  for (auto& set : occupied_) set.clear();
  const std::int64_t count = static_cast<std::int64_t>(valid.size());
#pragma omp parallel num_threads(threads_)
  {
    const std::size_t thread = static_cast<std::size_t>(omp_get_thread_num());
    FlatKeySet* free_sets = &free_[thread * shards];
    FlatKeySet* occupied_sets = &occupied_[thread * shards];
    octomap::KeyRay ray;
    // The voxels near the sensor are on almost every ray: a small direct-mapped memory of keys
    // this thread already inserted skips most of those repeats before they reach the hash set.
    constexpr std::size_t kRecent = 1u << 12;
    std::array<PackedKey, kRecent> recent;
    recent.fill(FlatKeySet::kEmpty);
#pragma omp for schedule(dynamic, 256)
    for (std::int64_t v = 0; v < count; ++v) {
      const std::uint32_t i = valid[static_cast<std::size_t>(v)];
      const Eigen::Vector3f& p = points[i];
      const octomap::point3d end(p.x(), p.y(), p.z());
      octomap::OcTreeKey end_key;
      if (!geometry.coordToKeyChecked(end, end_key)) {
        // No ray and no voxel; a ground point is output all the same (the published build adds
        // its ground cloud to the map whole).
        if (roles[i] == kCast) roles[i] = kInvalid;
        continue;
      }
      if (roles[i] == kCast) {
        const PackedKey packed = pack(end_key);
        occupied_sets[shard_of(packed)].insert(packed);
      }
      // The end voxel is not on the ray: a ground point clears space up to its voxel only.
      if (!geometry.computeRayKeys(sensor, end, ray)) continue;
      for (const octomap::OcTreeKey& key : ray) {
        const PackedKey packed = pack(key);
        PackedKey& slot = recent[(mix(packed) >> 52) & (kRecent - 1)];
        if (slot == packed) continue;
        slot = packed;
        free_sets[shard_of(packed)].insert(packed);
      }
    }
  }
  prof.raycast_s = timer.seconds();

  // Phase 2, in parallel over shards: each thread's keys sorted in Morton order where its set
  // held them (no copy: a scan's sets are as large as the tree's growth), then one merged,
  // sorted pass over that shard's tree (batch_update.hpp).
  timer.restart();
  std::vector<std::size_t> free_cells(shards, 0), occupied_cells(shards, 0);
  const std::int64_t shard_count = static_cast<std::int64_t>(shards);
#pragma omp parallel for num_threads(threads_) schedule(static, 1)
  for (std::int64_t s64 = 0; s64 < shard_count; ++s64) {
    const std::size_t s = static_cast<std::size_t>(s64);
    std::vector<SortedRun> runs;
    const auto add_run = [&runs](FlatKeySet& set, std::uint64_t occupied_flag) {
      const std::size_t count = set.compact([occupied_flag](PackedKey key) { return (morton_code(key) << 1) | occupied_flag; });
      const std::uint64_t* sorted = radix_sort(set.table(), set.table() + count, count);
      runs.push_back({sorted, sorted + count});
    };
    for (std::size_t t = 0; t < static_cast<std::size_t>(threads_); ++t) {
      add_run(free_[t * shards + s], 0);
      add_run(occupied_[t * shards + s], 1);
    }
    const UpdateCounts done = apply_sorted_updates(*trees_[s], std::move(runs), settings_.update_rule);
    occupied_cells[s] = done.occupied;
    free_cells[s] = done.free;
  }
  for (std::size_t s = 0; s < shards; ++s) {
    prof.free_cells += free_cells[s];
    prof.occupied_cells += occupied_cells[s];
  }
  prof.update_s = timer.seconds();

  timer.restart();
  ++frames_;
  if (settings_.prune_interval > 0 && frames_ % static_cast<std::size_t>(settings_.prune_interval) == 0) {
#pragma omp parallel for num_threads(threads_) schedule(static, 1)
    for (std::int64_t s = 0; s < shard_count; ++s) trees_[static_cast<std::size_t>(s)]->prune();
  }
  prof.prune_s = timer.seconds();
  return roles;
}

bool OctomapRemover::occupied(const Eigen::Vector3f& point) const {
  octomap::OcTreeKey key;
  if (!trees_.front()->coordToKeyChecked(octomap::point3d(point.x(), point.y(), point.z()), key)) {
    return false;
  }
  const octomap::OcTree& tree = *trees_[shard_of(pack(key))];
  const octomap::OcTreeNode* node = tree.search(key);
  return node != nullptr && tree.isNodeOccupied(node);
}

std::size_t OctomapRemover::memory_usage() const {
  std::size_t bytes = 0;
  for (const auto& tree : trees_) bytes += tree->memoryUsage();
  return bytes;
}

void OctomapRemover::release_scan_memory() {
  for (auto& set : free_) set = FlatKeySet();
  for (auto& set : occupied_) set = FlatKeySet();
}

bool is_kept(std::uint8_t role, bool voxel_occupied) {
  return role == kGround || (role == kCast && voxel_occupied);
}

namespace {

double process_cpu_seconds() {
  timespec now{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &now);
  return static_cast<double>(now.tv_sec) + 1e-9 * static_cast<double>(now.tv_nsec);
}

void write_profile(const std::filesystem::path& file, const std::vector<FrameProfile>& profiles) {
  std::ostringstream out;
  out << "frame,points,noise,ground,free_cells,occupied_cells,filter_s,ground_s,raycast_s,update_s,prune_s,tree_bytes,cpu_s\n";
  for (std::size_t f = 0; f < profiles.size(); ++f) {
    const FrameProfile& p = profiles[f];
    out << f << ',' << p.points << ',' << p.noise << ',' << p.ground << ',' << p.free_cells << ','
        << p.occupied_cells << ',' << p.filter_s << ',' << p.ground_s << ',' << p.raycast_s << ','
        << p.update_s << ',' << p.prune_s << ',' << p.tree_bytes << ',' << p.cpu_s << '\n';
  }
  write_file_atomically(file, out.str());
}

}  // namespace

void run_method(const RunArgs& args, const Params& params, Variant variant) {
  const Settings settings = read_settings(params, variant);
  const bool profile = params.get_bool("profile", false);
  const std::vector<std::filesystem::path> files = list_scan_files(args.sequence_dir);

  OctomapRemover remover(settings);
  std::vector<std::vector<std::uint8_t>> roles;
  roles.reserve(files.size());
  std::vector<FrameTiming> timings;
  std::vector<FrameProfile> profiles(files.size());
  for (std::size_t frame = 0; frame < files.size(); ++frame) {
    const Scan scan = read_scan(files[frame]);  // reading is not the method's time
    const Timer timer;
    const double cpu_start = process_cpu_seconds();
    bool skipped = false;
    roles.push_back(remover.integrate(scan.cloud.points, scan.viewpoint.translation, &profiles[frame], &skipped));
    profiles[frame].cpu_s = process_cpu_seconds() - cpu_start;
    if (skipped) {
      std::cerr << "warning: " << scan.file.string() << ": sensor origin (" << scan.viewpoint.translation.x()
                << ", " << scan.viewpoint.translation.y() << ", " << scan.viewpoint.translation.z()
                << ") is outside the octree's range at resolution " << settings.resolution
                << "; scan skipped, its points removed (as the published build does)\n";
    }
    timings.push_back({frame, timer.seconds()});
    // A walk over every node: outside the timed part, and only when asked for.
    if (profile) profiles[frame].tree_bytes = remover.memory_usage();
  }

  // The map is final: a second pass over the scans labels every point (re-reading is cheaper in
  // memory than holding the whole sequence, and the ray casting never needed the old scans).
  remover.release_scan_memory();
  std::size_t total_points = 0;
  for (const auto& frame_roles : roles) total_points += frame_roles.size();
  PointCloud cleaned;
  cleaned.points.reserve(total_points);  // at most all: no doubling on top of the final map
  std::vector<std::uint8_t> labels;
  labels.reserve(total_points);
  for (std::size_t frame = 0; frame < files.size(); ++frame) {
    const Scan scan = read_scan(files[frame]);
    const std::vector<std::uint8_t>& frame_roles = roles[frame];
    if (frame_roles.size() != scan.cloud.size()) {
      throw FileError(scan.file, "changed while the method was running");
    }
    for (std::size_t i = 0; i < scan.cloud.size(); ++i) {
      const Eigen::Vector3f& p = scan.cloud.points[i];
      const bool kept = is_kept(frame_roles[i], frame_roles[i] == kCast && remover.occupied(p));
      labels.push_back(kept ? kStatic : kDynamic);
      if (kept) cleaned.points.push_back(p);
    }
  }
  // Intensity is left out on purpose: in published sequences it encodes the ground truth.
  write_pcd(args.output(kCleanedMapFile), cleaned);
  write_labels(args.output(kLabelsFile), labels);
  write_frame_timings(args.output(kTimingsFile), timings);
  if (profile) write_profile(args.output("profile.csv"), profiles);
}

}  // namespace dynbench::octomap_method
