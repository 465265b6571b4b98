#include "erasor.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <limits>
#include <string>

#include <Eigen/SVD>

#include "dynbench/pcd_io.hpp"
#include "dynbench/pcl_mean_covariance.hpp"
#include "dynbench/prior_map.hpp"
#include "dynbench/threads.hpp"
#include "dynbench/timer.hpp"

namespace dynbench::erasor {

namespace {

double positive(const Params& params, const std::string& key, double fallback) {
  const double value = params.get_double(key, fallback);
  if (!(value > 0.0)) params.reject(key, "must be > 0");
  return value;
}

int at_least(const Params& params, const std::string& key, int fallback, int minimum) {
  const std::int64_t value = params.get_int(key, fallback);
  if (value < minimum || value > 1000000) {
    params.reject(key, "must be an integer in [" + std::to_string(minimum) + ", 1000000]");
  }
  return static_cast<int>(value);
}

}  // namespace

Config config_from(const Params& params) {
  const Config d;
  Config c;
  c.max_range = positive(params, "max_range", d.max_range);
  c.num_rings = at_least(params, "num_rings", d.num_rings, 1);
  c.num_sectors = at_least(params, "num_sectors", d.num_sectors, 1);
  c.min_h = params.get_double("min_h", d.min_h);
  c.max_h = params.get_double("max_h", d.max_h);
  if (!(c.min_h < c.max_h)) params.reject("min_h", "must be below max_h");
  c.scan_ratio_threshold = params.get_double("scan_ratio_threshold", d.scan_ratio_threshold);
  if (!(c.scan_ratio_threshold >= 0.0 && c.scan_ratio_threshold <= 1.0)) {
    params.reject("scan_ratio_threshold", "must be in [0, 1]");
  }
  c.minimum_num_pts = at_least(params, "minimum_num_pts", d.minimum_num_pts, 0);
  c.min_revert_span = params.get_double("min_revert_span", d.min_revert_span);
  if (!(c.min_revert_span >= 0.0)) params.reject("min_revert_span", "must be >= 0");
  c.gf_dist_thr = params.get_double("gf_dist_thr", d.gf_dist_thr);
  c.gf_iter = at_least(params, "gf_iter", d.gf_iter, 1);
  c.gf_num_lpr = at_least(params, "gf_num_lpr", d.gf_num_lpr, 1);
  c.gf_th_seeds_height = params.get_double("gf_th_seeds_height", d.gf_th_seeds_height);
  c.num_lowest_pts = at_least(params, "num_lowest_pts", d.num_lowest_pts, 0);
  c.query_voxel_size = params.get_double("query_voxel_size", d.query_voxel_size);
  c.map_voxel_size = params.get_double("map_voxel_size", d.map_voxel_size);
  if (c.query_voxel_size < 0.0) params.reject("query_voxel_size", "must be >= 0 (0: none)");
  if (c.map_voxel_size < 0.0) params.reject("map_voxel_size", "must be >= 0 (0: none)");
  c.voxelization_interval = at_least(params, "voxelization_interval", d.voxelization_interval, 1);
  c.removal_interval = at_least(params, "removal_interval", d.removal_interval, 1);
  c.sensor_height = params.get_double("sensor_height", d.sensor_height);
  const std::string output = params.get_string("output", "working_map");
  if (output == "working_map") {
    c.output = Output::working_map;
  } else if (output == "prior_map_points") {
    c.output = Output::prior_map_points;
  } else {
    params.reject("output", "must be working_map or prior_map_points");
  }
  return c;
}

PolarGrid::PolarGrid(double max_range, int num_rings, int num_sectors)
    : max_range_(max_range),
      rings_(num_rings),
      sectors_(num_sectors),
      ring_size_(max_range / num_rings),
      sector_size_(2 * kBenchmarkPi / num_sectors) {}

namespace {

constexpr double kPi = 3.141592653589793;
constexpr double kHalfPi = 1.5707963267948966;
constexpr double kTwoPi = 6.283185307179586;

// atan2(y, x) mapped to [0, 2 pi), within kFastAngleError of it (for (x, y) != 0): atan on
// [0, 1] by an odd polynomial (max error 1.7e-6 rad), then the octant. Five times cheaper than
// std::atan2; the benchmark's theta differs from it by 2 (pi - kBenchmarkPi) < 2e-10 below the
// x axis, far inside the guard.
constexpr double kFastAngleError = 1e-5;

double fast_angle(double y, double x) {
  const double ax = std::abs(x);
  const double ay = std::abs(y);
  const double a = std::min(ax, ay) / std::max(ax, ay);
  const double s = a * a;
  double t = (((((-0.01172120 * s + 0.05265332) * s - 0.11643287) * s + 0.19354346) * s - 0.33262347) * s +
              0.99997726) * a;
  if (ay > ax) t = kHalfPi - t;
  if (x < 0.0) t = kPi - t;
  if (y < 0.0) t = kTwoPi - t;
  return t;
}

}  // namespace

int PolarGrid::bin(double dx, double dy) const {
  const double r = std::sqrt(dx * dx + dy * dy);
  if (!(r <= max_range_)) return -1;
  const int ring = std::min(static_cast<int>(r / ring_size_), rings_ - 1);
  if (r > 0.0) {
    // The fast angle decides the sector unless it lies within its error bound of a boundary:
    // the result is always the sector of the benchmark's exact theta below.
    const double q = fast_angle(dy, dx) / sector_size_;
    const double sector = std::floor(q);
    const double guard = kFastAngleError / sector_size_;
    if (q - sector > guard && sector + 1.0 - q > guard && sector < sectors_) {
      return ring * sectors_ + static_cast<int>(sector);
    }
  }
  const double theta = dy >= 0 ? std::atan2(dy, dx) : 2 * kBenchmarkPi + std::atan2(dy, dx);
  const int sector = std::min(static_cast<int>(theta / sector_size_), sectors_ - 1);
  return ring * sectors_ + sector;
}

namespace {

// Stable LSD radix sort of (key, value) by the 32-bit key.
void radix_sort_by_key(std::vector<std::uint64_t>& keyed) {
  std::vector<std::uint64_t> buffer(keyed.size());
  std::vector<std::size_t> count(1U << 16);
  for (int shift = 32; shift < 64; shift += 16) {
    std::fill(count.begin(), count.end(), 0);
    for (std::uint64_t v : keyed) ++count[(v >> shift) & 0xFFFFU];
    std::size_t sum = 0;
    for (std::size_t& c : count) {
      const std::size_t n = c;
      c = sum;
      sum += n;
    }
    for (std::uint64_t v : keyed) buffer[count[(v >> shift) & 0xFFFFU]++] = v;
    keyed.swap(buffer);
  }
}

}  // namespace

std::vector<Eigen::Vector3f> pcl_voxel_grid(const std::vector<Eigen::Vector3f>& points, double size,
                                            std::vector<std::int32_t>* leaf_of_point) {
  const auto unchanged = [&]() {
    if (leaf_of_point) {
      leaf_of_point->resize(points.size());
      for (std::size_t i = 0; i < points.size(); ++i) (*leaf_of_point)[i] = static_cast<std::int32_t>(i);
    }
    return points;
  };
  // The build's VoxelPointCloud() skips the filter for leaves this small.
  if (size <= 0.001) return unchanged();
  const auto leaf = static_cast<float>(size);
  const float inverse = 1.0F / leaf;  // PCL: Array4f::Ones() / leaf_size_
  Eigen::Array3f lo = Eigen::Array3f::Constant(std::numeric_limits<float>::max());
  Eigen::Array3f hi = Eigen::Array3f::Constant(std::numeric_limits<float>::lowest());
  std::size_t finite = 0;
  for (const Eigen::Vector3f& p : points) {
    if (!p.allFinite()) continue;
    lo = lo.min(p.array());
    hi = hi.max(p.array());
    ++finite;
  }
  if (leaf_of_point) leaf_of_point->assign(points.size(), -1);
  if (finite == 0) return {};
  // PCL's overflow guard: the extent in leaves, in float, against the int32 range.
  std::int64_t extent = 1;
  for (int a = 0; a < 3; ++a) extent *= static_cast<std::int64_t>((hi[a] - lo[a]) * inverse) + 1;
  if (extent > static_cast<std::int64_t>(std::numeric_limits<std::int32_t>::max())) return unchanged();

  std::array<int, 3> min_b{};
  std::array<int, 3> div_b{};
  for (int a = 0; a < 3; ++a) {
    min_b[a] = static_cast<int>(std::floor(lo[a] * inverse));
    div_b[a] = static_cast<int>(std::floor(hi[a] * inverse)) - min_b[a] + 1;
  }
  const std::int64_t mul_y = div_b[0];
  const std::int64_t mul_z = static_cast<std::int64_t>(div_b[0]) * div_b[1];
  std::vector<std::uint64_t> keyed;
  keyed.reserve(finite);
  for (std::size_t i = 0; i < points.size(); ++i) {
    const Eigen::Vector3f& p = points[i];
    if (!p.allFinite()) continue;
    const auto ijk = [&](int a) {
      return static_cast<int>(std::floor(p[a] * inverse) - static_cast<float>(min_b[a]));
    };
    // PCL computes the index in int and stores it as unsigned: wrap as it does.
    const auto idx = static_cast<std::uint32_t>(ijk(0) + ijk(1) * mul_y + ijk(2) * mul_z);
    keyed.push_back((static_cast<std::uint64_t>(idx) << 32) | i);
  }
  // PCL sorts with boost's unstable spreadsort; ties only reorder a leaf's float sum.
  radix_sort_by_key(keyed);
  std::vector<Eigen::Vector3f> out;
  for (std::size_t b = 0, e = 0; b < keyed.size(); b = e) {
    Eigen::Vector3f sum = Eigen::Vector3f::Zero();
    const std::uint64_t key = keyed[b] >> 32;
    for (e = b; e < keyed.size() && (keyed[e] >> 32) == key; ++e) {
      const std::size_t i = keyed[e] & 0xFFFFFFFFU;
      sum += points[i];
      if (leaf_of_point) (*leaf_of_point)[i] = static_cast<std::int32_t>(out.size());
    }
    out.push_back(sum / static_cast<float>(e - b));
  }
  return out;
}

namespace {

// The build's copy_PointCloud2World(): each coordinate plus a double offset, rounded to float.
Eigen::Vector3f shifted(const Eigen::Vector3f& p, const Eigen::Vector3d& offset) {
  return {static_cast<float>(p.x() + offset.x()), static_cast<float>(p.y() + offset.y()),
          static_cast<float>(p.z() + offset.z())};
}

}  // namespace

std::vector<std::uint8_t> fit_ground(const std::vector<Eigen::Vector3f>& points, const Eigen::Vector3d& centre,
                                     const Config& config) {
  const double tf_z = config.sensor_height;
  // The build moves the bin into the body frame in place (lidar2body x, y are 0 in every config).
  const Eigen::Vector3d to_body(0.0 - centre.x(), 0.0 - centre.y(), tf_z - centre.z());
  std::vector<Eigen::Vector3f> body(points.size());
  for (std::size_t i = 0; i < points.size(); ++i) body[i] = shifted(points[i], to_body);
  std::vector<Eigen::Vector3f> sorted = body;
  // std::sort as the build (unstable, but the same input order gives the same permutation).
  std::sort(sorted.begin(), sorted.end(),
            [](const Eigen::Vector3f& a, const Eigen::Vector3f& b) { return a.z() < b.z(); });
  std::size_t first = 0;
  while (first < sorted.size() && sorted[first].z() < config.min_h) ++first;
  // The seeds compare body z shifted once more (z - sensor z + tf_z) on both sides, as the build.
  const auto again = [&](float z) { return static_cast<double>(z) - centre.z() + tf_z; };
  double sum = 0.0;
  int count = 0;
  for (std::size_t i = first + static_cast<std::size_t>(config.num_lowest_pts);
       i < sorted.size() && count < config.gf_num_lpr; ++i, ++count) {
    sum += again(sorted[i].z());
  }
  const double lpr = count != 0 ? sum / count : 0.0;
  std::vector<Eigen::Vector3f> ground;
  for (std::size_t i = first; i < sorted.size(); ++i) {
    if (again(sorted[i].z()) < lpr + config.gf_th_seeds_height) ground.push_back(sorted[i]);
  }

  std::vector<std::uint8_t> is_ground(points.size(), 0);
  for (int iteration = 0; iteration < config.gf_iter; ++iteration) {
    Eigen::Matrix3f cov;
    Eigen::Vector3f mean;
    // No seeds: PCL leaves the plane undefined; taken here as no ground at all.
    if (ground.empty()) {
      std::fill(is_ground.begin(), is_ground.end(), 0);
      break;
    }
    pcl_mean_and_covariance(ground.size(), [&](std::size_t i) { return ground[i]; }, cov, mean);
    const Eigen::JacobiSVD<Eigen::MatrixXf> svd(Eigen::MatrixXf(cov), Eigen::ComputeFullU);
    const Eigen::Vector3f normal = svd.matrixU().col(2);
    const float d_float = -((normal.x() * mean.x() + normal.y() * mean.y()) + normal.z() * mean.z());
    const double threshold = config.gf_dist_thr - static_cast<double>(d_float);
    ground.clear();
    for (std::size_t i = 0; i < body.size(); ++i) {
      const Eigen::Vector3f& p = body[i];
      const float distance = (p.x() * normal.x() + p.y() * normal.y()) + p.z() * normal.z();
      is_ground[i] = static_cast<double>(distance) < threshold;
      if (is_ground[i]) ground.push_back(p);
    }
  }
  return is_ground;
}

BinDecision decide_bin(std::size_t query_count, double query_span, std::size_t map_count, double map_span,
                       const Config& config) {
  if (map_count == 0) return BinDecision::keep;
  if (query_count < static_cast<std::size_t>(config.minimum_num_pts)) return BinDecision::keep;
  if (query_count == 0) return BinDecision::keep;  // an empty scan bin is not occupied
  // As the build, with its divisions by zero: a flat scan bin under a tall map bin has ratio 0.
  const double ratio = std::min(map_span / query_span, query_span / map_span);
  // Only "occupied in the map, free now" replaces; "appears now" (CURR_IS_HIGHER) keeps the map.
  if (ratio < config.scan_ratio_threshold && map_span >= query_span && map_span > config.min_revert_span) {
    return BinDecision::replace;
  }
  return BinDecision::keep;
}

namespace {

struct BinStats {
  std::uint32_t count = 0;
  double min_z = 1e13;  // the build's INF
  double max_z = -1e13;

  void add(double z) {
    ++count;
    if (z >= max_z) max_z = z;
    if (z <= min_z) min_z = z;
  }
  double span() const { return max_z - min_z; }
};

// Where a working-map point goes in one comparison.
constexpr std::int32_t kOutskirts = -1;   // outside the horizontal radius
constexpr std::int32_t kComplement = -2;  // inside it, outside the height band

}  // namespace

// One comparison, as MapUpdater::run() + ERASOR of the build: the query is the scan voxelized,
// both clouds are cut to the horizontal radius around the sensor (world axes, no rotation), binned
// by body-frame height (z - sensor z + sensor_height), and the new working map is, in this order:
// the points of every bin (sector-major, ring-minor; a replaced bin holds the scan's points),
// the ground R-GPF reverts in replaced bins (round-tripped through the body frame), the points
// outside the radius, and those inside it but outside the height band.
Result run(const std::vector<Eigen::Vector3f>& prior, const Sequence& sequence, const Config& config) {
  Result result;
  result.voxels = pcl_voxel_grid(prior, config.map_voxel_size, &result.prior_leaf);
  const std::vector<Eigen::Vector3f>& voxels = result.voxels;
  std::vector<MapPoint> map(voxels.size());
  for (std::size_t i = 0; i < voxels.size(); ++i) map[i] = {voxels[i], static_cast<std::int32_t>(i)};

  const PolarGrid polar(config.max_range, config.num_rings, config.num_sectors);
  const auto bins = static_cast<std::size_t>(polar.size());
  const double max_dist_square = config.max_range * config.max_range;
  const double tf_z = config.sensor_height;
  // Bin number in output order: sector-major, ring-minor.
  const auto ordered = [&](int b) {
    return static_cast<std::int32_t>(polar.sector_of(b) * polar.rings() + polar.ring_of(b));
  };

  std::vector<std::int32_t> where;
  for (std::size_t frame = 0; frame < sequence.scans.size(); ++frame) {
    // The build counts scans from 1 and compares every removal_interval-th one.
    if ((frame + 1) % static_cast<std::size_t>(config.removal_interval) != 0) continue;
    const Timer timer;
    const Scan& scan = sequence.scans[frame];
    // PCL holds the VIEWPOINT in float.
    const Eigen::Vector3d centre = scan.viewpoint.translation.cast<float>().cast<double>();
    const auto locate = [&](const Eigen::Vector3f& p) -> std::int32_t {
      const double dx = static_cast<double>(p.x()) - centre.x();
      const double dy = static_cast<double>(p.y()) - centre.y();
      if (!(dx * dx + dy * dy < max_dist_square)) return kOutskirts;
      const double z = static_cast<double>(p.z()) - centre.z() + tf_z;
      if (!(z < config.max_h && z > config.min_h)) return kComplement;
      const int b = polar.bin(dx, dy);
      return b < 0 ? kComplement : ordered(b);
    };
    const auto body_z = [&](const Eigen::Vector3f& p) { return static_cast<double>(p.z()) - centre.z() + tf_z; };

    const std::vector<Eigen::Vector3f> query = pcl_voxel_grid(scan.cloud.points, config.query_voxel_size);
    std::vector<BinStats> query_stats(bins);
    std::vector<std::int32_t> query_bin(query.size());
    for (std::size_t i = 0; i < query.size(); ++i) {
      query_bin[i] = locate(query[i]);
      if (query_bin[i] >= 0) query_stats[static_cast<std::size_t>(query_bin[i])].add(body_z(query[i]));
    }

    where.resize(map.size());
    std::vector<BinStats> map_stats(bins);
#pragma omp parallel for schedule(static)
    for (std::ptrdiff_t k = 0; k < static_cast<std::ptrdiff_t>(map.size()); ++k) {
      where[static_cast<std::size_t>(k)] = locate(map[static_cast<std::size_t>(k)].p);
    }
    for (std::size_t i = 0; i < map.size(); ++i) {
      if (where[i] >= 0) map_stats[static_cast<std::size_t>(where[i])].add(body_z(map[i].p));
    }

    // Members of every bin in map order (a counting sort), and the decision per bin.
    std::vector<std::size_t> begin(bins + 1, 0);
    for (std::int32_t w : where) {
      if (w >= 0) ++begin[static_cast<std::size_t>(w) + 1];
    }
    for (std::size_t b = 0; b < bins; ++b) begin[b + 1] += begin[b];
    std::vector<std::uint32_t> members(begin[bins]);
    {
      std::vector<std::size_t> next(begin.begin(), begin.end() - 1);
      for (std::size_t i = 0; i < map.size(); ++i) {
        if (where[i] >= 0) members[next[static_cast<std::size_t>(where[i])]++] = static_cast<std::uint32_t>(i);
      }
    }
    std::vector<std::uint8_t> replace(bins, 0);
    std::vector<std::size_t> replaced;
    for (std::size_t b = 0; b < bins; ++b) {
      if (decide_bin(query_stats[b].count, query_stats[b].span(), map_stats[b].count, map_stats[b].span(),
                     config) == BinDecision::replace) {
        replace[b] = 1;
        replaced.push_back(b);
      }
    }
    // R-GPF per replaced bin, on both threads; results are put together in bin order.
    std::vector<std::vector<MapPoint>> reverted(replaced.size());
    const Eigen::Vector3d from_body(centre.x() - 0.0, centre.y() - 0.0, centre.z() - tf_z);
    const Eigen::Vector3d to_body(0.0 - centre.x(), 0.0 - centre.y(), tf_z - centre.z());
#pragma omp parallel for schedule(dynamic, 4)
    for (std::ptrdiff_t m = 0; m < static_cast<std::ptrdiff_t>(replaced.size()); ++m) {
      const std::size_t b = replaced[static_cast<std::size_t>(m)];
      std::vector<Eigen::Vector3f> points;
      for (std::size_t k = begin[b]; k < begin[b + 1]; ++k) points.push_back(map[members[k]].p);
      const std::vector<std::uint8_t> ground = fit_ground(points, centre, config);
      std::vector<MapPoint>& out = reverted[static_cast<std::size_t>(m)];
      for (std::size_t k = 0; k < points.size(); ++k) {
        if (!ground[k]) continue;
        // Back to the world frame through float again, as the build's copy_PointCloud2World.
        out.push_back({shifted(shifted(points[k], to_body), from_body), map[members[begin[b] + k]].voxel});
      }
    }

    // Scan points of the replaced bins, per bin in query order.
    std::vector<std::vector<std::uint32_t>> scan_in(replaced.size());
    if (!replaced.empty()) {
      std::vector<std::int32_t> slot(bins, -1);
      for (std::size_t m = 0; m < replaced.size(); ++m) slot[replaced[m]] = static_cast<std::int32_t>(m);
      for (std::size_t i = 0; i < query.size(); ++i) {
        if (query_bin[i] >= 0 && slot[static_cast<std::size_t>(query_bin[i])] >= 0) {
          scan_in[static_cast<std::size_t>(slot[static_cast<std::size_t>(query_bin[i])])].push_back(
              static_cast<std::uint32_t>(i));
        }
      }
    }

    std::vector<MapPoint> next;
    next.reserve(map.size() + query.size());
    for (std::size_t b = 0, m = 0; b < bins; ++b) {
      if (replace[b]) {
        for (std::uint32_t i : scan_in[m++]) next.push_back({query[i], -1});
      } else {
        for (std::size_t k = begin[b]; k < begin[b + 1]; ++k) next.push_back(map[members[k]]);
      }
    }
    for (const std::vector<MapPoint>& g : reverted) next.insert(next.end(), g.begin(), g.end());
    for (std::size_t i = 0; i < map.size(); ++i) {
      if (where[i] == kOutskirts) next.push_back(map[i]);
    }
    for (std::size_t i = 0; i < map.size(); ++i) {
      if (where[i] == kComplement) next.push_back(map[i]);
    }
    map = std::move(next);
    result.timings.push_back({frame, timer.seconds()});
  }
  result.map = std::move(map);
  return result;
}

namespace {

// Per input point: dynamic when the cleaned map has no point within the benchmark's 0.05 m
// (float32 sqrt(d2) > 0.05, its rule). The map's points are bucketed in cells a little wider than
// twice the radius, found through an open-addressing table: a point's neighbours lie in its own
// cell or, per axis, the one adjacent cell on the side it is near (at most 8 cells).
// `near_own` (empty, or one per input point) holds a cleaned-map point already known to be the
// input point's candidate (its voxel's centroid, when that is still in the map): when it is
// within the radius no search is needed.
std::vector<std::uint8_t> labels_by_distance(const std::vector<Eigen::Vector3f>& cleaned, const Sequence& sequence,
                                             const std::vector<const Eigen::Vector3f*>& near_own) {
  constexpr double kCell = 0.1002;
  constexpr double kInverseCell = 1.0 / kCell;
  constexpr std::int64_t kOffset = std::int64_t{1} << 20;
  const auto cell_of = [](const Eigen::Vector3f& p, int a) {
    return static_cast<std::int64_t>(std::floor(static_cast<double>(p[a]) * kInverseCell));
  };
  const auto pack = [](std::int64_t x, std::int64_t y, std::int64_t z) {
    const auto field = [](std::int64_t v) { return static_cast<std::uint64_t>(v + kOffset) & 0x1FFFFFU; };
    return (field(x) << 42) | (field(y) << 21) | field(z);
  };
  std::vector<std::pair<std::uint64_t, std::uint32_t>> keyed;
  keyed.reserve(cleaned.size());
  for (std::size_t i = 0; i < cleaned.size(); ++i) {
    if (!cleaned[i].allFinite()) continue;
    keyed.emplace_back(pack(cell_of(cleaned[i], 0), cell_of(cleaned[i], 1), cell_of(cleaned[i], 2)),
                       static_cast<std::uint32_t>(i));
  }
  std::sort(keyed.begin(), keyed.end());
  std::vector<Eigen::Vector3f> sorted(keyed.size());
  for (std::size_t k = 0; k < keyed.size(); ++k) sorted[k] = cleaned[keyed[k].second];
  // Table of cells: key -> [begin, end) in `sorted`.
  std::size_t slots = 16;
  while (slots < 2 * keyed.size()) slots *= 2;
  constexpr std::uint64_t kEmpty = ~std::uint64_t{0};
  struct Slot {
    std::uint64_t key = kEmpty;
    std::uint32_t begin = 0;
    std::uint32_t end = 0;
  };
  std::vector<Slot> table(slots);
  const auto slot_of = [&](std::uint64_t key) {
    return static_cast<std::size_t>((key * 0x9E3779B97F4A7C15ULL) >> 32) & (slots - 1);
  };
  for (std::size_t b = 0, e = 0; b < keyed.size(); b = e) {
    for (e = b; e < keyed.size() && keyed[e].first == keyed[b].first; ++e) {
    }
    std::size_t s = slot_of(keyed[b].first);
    while (table[s].key != kEmpty) s = (s + 1) & (slots - 1);
    table[s] = {keyed[b].first, static_cast<std::uint32_t>(b), static_cast<std::uint32_t>(e)};
  }
  const float radius = offline::kLabelTransferRadius;
  const auto within = [&](const Eigen::Vector3f& a, const Eigen::Vector3f& b) {
    const Eigen::Vector3f d = a - b;
    return !(std::sqrt(d.x() * d.x() + d.y() * d.y() + d.z() * d.z()) > radius);
  };
  const auto near_any = [&](const Eigen::Vector3f& p, std::uint64_t key) {
    std::size_t s = slot_of(key);
    while (table[s].key != kEmpty && table[s].key != key) s = (s + 1) & (slots - 1);
    if (table[s].key == kEmpty) return false;
    for (std::uint32_t k = table[s].begin; k < table[s].end; ++k) {
      if (within(sorted[k], p)) return true;
    }
    return false;
  };

  std::vector<const Eigen::Vector3f*> inputs;
  inputs.reserve(sequence.point_count());
  for (const Scan& scan : sequence.scans) {
    for (const Eigen::Vector3f& p : scan.cloud.points) inputs.push_back(&p);
  }
  std::vector<std::uint8_t> labels(inputs.size(), kStatic);
#pragma omp parallel for schedule(static, 4096)
  for (std::ptrdiff_t k = 0; k < static_cast<std::ptrdiff_t>(inputs.size()); ++k) {
    const Eigen::Vector3f& p = *inputs[static_cast<std::size_t>(k)];
    if (!p.allFinite()) continue;  // never in a map: static, as the shared transfer has it
    const Eigen::Vector3f* own = near_own.empty() ? nullptr : near_own[static_cast<std::size_t>(k)];
    if (own && within(*own, p)) continue;
    std::int64_t c[3];
    std::int64_t side[3];
    for (int a = 0; a < 3; ++a) {
      const double scaled = static_cast<double>(p[a]) * kInverseCell;
      c[a] = static_cast<std::int64_t>(std::floor(scaled));
      // The margin covers rounding; near the middle of a cell no neighbour is in reach.
      const double offset = (scaled - std::floor(scaled)) * kCell;
      side[a] = offset < 0.0501 ? -1 : (offset > kCell - 0.0501 ? 1 : 0);
    }
    bool found = false;
    for (int mask = 0; mask < 8 && !found; ++mask) {
      std::int64_t q[3];
      bool skip = false;
      for (int a = 0; a < 3; ++a) {
        const bool shifted_axis = ((mask >> a) & 1) != 0;
        if (shifted_axis && side[a] == 0) skip = true;
        q[a] = c[a] + (shifted_axis ? side[a] : 0);
      }
      if (!skip) found = near_any(p, pack(q[0], q[1], q[2]));
    }
    if (!found) labels[static_cast<std::size_t>(k)] = kDynamic;
  }
  return labels;
}

}  // namespace

void run_method(const RunArgs& args, const Params& params) {
  const Config config = config_from(params);
  const Sequence sequence = read_sequence(args.sequence_dir);
  const offline::PriorMap prior = offline::load_prior_map(sequence);
  const Result result = run(prior.cloud.points, sequence, config);
  if (config.output == Output::prior_map_points) {
    // A prior-map point stays when its voxel's centroid is still in the working map.
    const std::vector<std::int32_t>& leaf = result.prior_leaf;
    std::vector<std::uint8_t> alive(result.voxels.size(), 0);
    for (const MapPoint& m : result.map) {
      if (m.voxel >= 0) alive[static_cast<std::size_t>(m.voxel)] = 1;
    }
    std::vector<std::uint8_t> removed(prior.cloud.size(), 1);
    for (std::size_t i = 0; i < removed.size(); ++i) {
      if (leaf[i] >= 0 && alive[static_cast<std::size_t>(leaf[i])]) removed[i] = 0;
    }
    offline::write_outputs(args, "erasor", prior, sequence, removed, result.timings);
    return;
  }
  PointCloud cleaned;
  cleaned.points.reserve(result.map.size());
  for (const MapPoint& m : result.map) cleaned.points.push_back(m.p);
  write_pcd(args.output(kCleanedMapFile), cleaned);
  // When input point i is prior-map point i, the centroid of its voxel, if still in the map
  // unmoved, is a neighbour found without a search (most static points).
  std::vector<const Eigen::Vector3f*> near_own;
  if (prior.is_concatenation) {
    std::vector<std::uint8_t> unmoved(result.voxels.size(), 0);
    for (const MapPoint& m : result.map) {
      if (m.voxel >= 0 && m.p == result.voxels[static_cast<std::size_t>(m.voxel)]) {
        unmoved[static_cast<std::size_t>(m.voxel)] = 1;
      }
    }
    near_own.assign(prior.cloud.size(), nullptr);
    for (std::size_t i = 0; i < near_own.size(); ++i) {
      const std::int32_t v = result.prior_leaf[i];
      if (v >= 0 && unmoved[static_cast<std::size_t>(v)]) near_own[i] = &result.voxels[static_cast<std::size_t>(v)];
    }
  }
  const std::vector<std::uint8_t> labels = labels_by_distance(cleaned.points, sequence, near_own);
  write_labels(args.output(kLabelsFile), labels);
  write_frame_timings(args.output(kTimingsFile), result.timings);
  std::printf("erasor: %zu map points from %zu prior-map points (%zu voxels), %zu scans compared\n",
              cleaned.size(), prior.cloud.size(), result.voxels.size(), result.timings.size());
}

}  // namespace dynbench::erasor
