#include "dynbench/prior_map.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <stdexcept>

#include <nanoflann.hpp>

#include "dynbench/pcd_io.hpp"

namespace dynbench::offline {

namespace {

bool finite(const Eigen::Vector3f& p) { return p.allFinite(); }

bool same_bits(const Eigen::Vector3f& a, const Eigen::Vector3f& b) {
  return std::memcmp(a.data(), b.data(), 3 * sizeof(float)) == 0;
}

// nanoflann adaptor over a vector of points.
struct CloudAdaptor {
  const std::vector<Eigen::Vector3f>& points;
  std::size_t kdtree_get_point_count() const { return points.size(); }
  float kdtree_get_pt(std::size_t index, std::size_t dim) const { return points[index][dim]; }
  template <class Box>
  bool kdtree_get_bbox(Box& /*box*/) const {
    return false;
  }
};

using KdTree = nanoflann::KDTreeSingleIndexAdaptor<
    nanoflann::L2_Simple_Adaptor<float, CloudAdaptor, float, std::uint32_t>, CloudAdaptor, 3,
    std::uint32_t>;

// nanoflann renamed its search-parameter struct in 1.5.0.
#if NANOFLANN_VERSION >= 0x150
using KnnSearchParams = nanoflann::SearchParameters;
#else
using KnnSearchParams = nanoflann::SearchParams;
#endif

}  // namespace

PriorMap load_prior_map(const Sequence& sequence) {
  PriorMap map;
  std::optional<PointCloud> raw = read_raw_map(sequence.dir);
  if (raw) {
    map.cloud = std::move(*raw);
    map.cloud.intensity.clear();  // never used: in published data it encodes the labels
    if (map.cloud.size() == sequence.point_count()) {
      bool equal = true;
      std::size_t index = 0;
      for (const Scan& scan : sequence.scans) {
        for (const Eigen::Vector3f& p : scan.cloud.points) {
          if (!same_bits(p, map.cloud.points[index++])) {
            equal = false;
            break;
          }
        }
        if (!equal) break;
      }
      map.is_concatenation = equal;
    }
    return map;
  }
  map.cloud.points.reserve(sequence.point_count());
  for (const Scan& scan : sequence.scans) {
    map.cloud.points.insert(map.cloud.points.end(), scan.cloud.points.begin(),
                            scan.cloud.points.end());
  }
  map.is_concatenation = true;
  return map;
}

std::uint64_t voxel_key(const Eigen::Vector3f& p, double inverse_size) {
  constexpr std::int64_t kOffset = std::int64_t{1} << 20;
  constexpr std::uint64_t kMask = (std::uint64_t{1} << 21) - 1;
  const auto cell = [&](float v) {
    const double scaled = std::floor(static_cast<double>(v) * inverse_size);
    // Checked before the cast: a double beyond int64 is undefined behaviour to convert.
    if (!(scaled >= -static_cast<double>(kOffset) && scaled < static_cast<double>(kOffset))) {
      char what[160];
      std::snprintf(what, sizeof what,
                    "coordinate %.9g is beyond the +-%.9g m a %.9g m voxel grid can index", v,
                    static_cast<double>(kOffset) / inverse_size, 1.0 / inverse_size);
      throw std::out_of_range(what);
    }
    return static_cast<std::uint64_t>(static_cast<std::int64_t>(scaled) + kOffset) & kMask;
  };
  return (cell(p.x()) << 42) | (cell(p.y()) << 21) | cell(p.z());
}

namespace {

// The finite points grouped by voxel_key(), groups in key order, points of a group in index
// order: calls group(indices) once per voxel. The three 21-bit key fields are re-packed into a
// dense key over their bounding box (same order) and, with the point index in the low 32 bits,
// sorted by an LSD radix sort of the high bits: linear time, no more memory than the pairs
// std::sort would sort. Falls back to std::sort on (key, index) pairs when they do not fit.
template <class Group>
void for_each_voxel(const std::vector<Eigen::Vector3f>& points, double inverse, Group&& group) {
  constexpr std::uint64_t kField = (std::uint64_t{1} << 21) - 1;
  constexpr std::uint64_t kNotFinite = ~std::uint64_t{0};  // a key never has bit 63 set
  std::vector<std::uint64_t> keys(points.size());
  std::uint64_t lo[3] = {kField, kField, kField};
  std::uint64_t hi[3] = {0, 0, 0};
  for (std::size_t i = 0; i < points.size(); ++i) {
    if (!finite(points[i])) {
      keys[i] = kNotFinite;
      continue;
    }
    keys[i] = voxel_key(points[i], inverse);
    for (int a = 0; a < 3; ++a) {
      const std::uint64_t f = (keys[i] >> (42 - 21 * a)) & kField;
      lo[a] = std::min(lo[a], f);
      hi[a] = std::max(hi[a], f);
    }
  }
  std::vector<std::uint32_t> members;
  const std::uint64_t ny = hi[1] >= lo[1] ? hi[1] - lo[1] + 1 : 1;
  const std::uint64_t nz = hi[2] >= lo[2] ? hi[2] - lo[2] + 1 : 1;
  const long double span = static_cast<long double>(hi[0] >= lo[0] ? hi[0] - lo[0] + 1 : 1) * ny * nz;
  if (points.size() >= (std::uint64_t{1} << 32) || span > static_cast<long double>(std::uint64_t{1} << 32)) {
    std::vector<std::pair<std::uint64_t, std::uint32_t>> keyed;
    for (std::size_t i = 0; i < points.size(); ++i) {
      if (keys[i] != kNotFinite) keyed.emplace_back(keys[i], static_cast<std::uint32_t>(i));
    }
    std::sort(keyed.begin(), keyed.end());
    for (std::size_t b = 0, e = 0; b < keyed.size(); b = e) {
      members.clear();
      for (e = b; e < keyed.size() && keyed[e].first == keyed[b].first; ++e) members.push_back(keyed[e].second);
      group(members);
    }
    return;
  }
  // In place: keys[m] = dense key << 32 | point index, for the m-th finite point.
  std::size_t m = 0;
  std::uint64_t largest = 0;
  for (std::size_t i = 0; i < keys.size(); ++i) {
    const std::uint64_t key = keys[i];
    if (key == kNotFinite) continue;
    const std::uint64_t dense = (((key >> 42) - lo[0]) * ny + (((key >> 21) & kField) - lo[1])) * nz +
                                ((key & kField) - lo[2]);
    largest = std::max(largest, dense);
    keys[m++] = (dense << 32) | static_cast<std::uint64_t>(i);
  }
  keys.resize(m);
  constexpr int kBits = 11;
  constexpr std::size_t kBuckets = std::size_t{1} << kBits;
  std::vector<std::uint64_t> buffer(keys.size());
  std::vector<std::size_t> count(kBuckets);
  for (int shift = 32; shift == 32 || (largest >> (shift - 32)) != 0; shift += kBits) {
    std::fill(count.begin(), count.end(), 0);
    for (std::uint64_t v : keys) ++count[(v >> shift) & (kBuckets - 1)];
    std::size_t sum = 0;
    for (std::size_t& c : count) {
      const std::size_t n = c;
      c = sum;
      sum += n;
    }
    for (std::uint64_t v : keys) buffer[count[(v >> shift) & (kBuckets - 1)]++] = v;
    keys.swap(buffer);
  }
  for (std::size_t b = 0, e = 0; b < keys.size(); b = e) {
    members.clear();
    for (e = b; e < keys.size() && (keys[e] >> 32) == (keys[b] >> 32); ++e) {
      members.push_back(static_cast<std::uint32_t>(keys[e] & 0xFFFFFFFFU));
    }
    group(members);
  }
}

}  // namespace

VoxelGrid voxelize(const std::vector<Eigen::Vector3f>& points, double size) {
  VoxelGrid grid;
  grid.point_voxel.assign(points.size(), VoxelGrid::kNoVoxel);
  if (size <= 0.0) {
    for (std::size_t i = 0; i < points.size(); ++i) {
      if (!finite(points[i])) continue;
      grid.point_voxel[i] = static_cast<std::uint32_t>(grid.centroids.size());
      grid.centroids.push_back(points[i]);
    }
    return grid;
  }
  for_each_voxel(points, 1.0 / size, [&](const std::vector<std::uint32_t>& members) {
    Eigen::Vector3d sum = Eigen::Vector3d::Zero();
    const auto voxel = static_cast<std::uint32_t>(grid.centroids.size());
    for (std::uint32_t i : members) {
      sum += points[i].cast<double>();
      grid.point_voxel[i] = voxel;
    }
    grid.centroids.push_back((sum / static_cast<double>(members.size())).cast<float>());
  });
  return grid;
}

std::vector<std::uint8_t> transfer_labels(const PriorMap& map, const Sequence& sequence,
                                          const std::vector<std::uint8_t>& removed) {
  if (map.is_concatenation) {
    std::vector<std::uint8_t> labels(removed.size());
    for (std::size_t i = 0; i < removed.size(); ++i) labels[i] = removed[i] ? kDynamic : kStatic;
    return labels;
  }
  std::vector<std::uint8_t> labels;
  labels.reserve(sequence.point_count());
  // Non-finite map points are replaced by a far sentinel so they are never anyone's neighbour.
  std::vector<Eigen::Vector3f> points = map.cloud.points;
  for (Eigen::Vector3f& p : points) {
    if (!finite(p)) p.setConstant(1e30F);
  }
  const CloudAdaptor adaptor{points};
  KdTree tree(3, adaptor, nanoflann::KDTreeSingleIndexAdaptorParams(16));
  tree.buildIndex();
  const float radius2 = kLabelTransferRadius * kLabelTransferRadius;
  for (const Scan& scan : sequence.scans) {
    for (const Eigen::Vector3f& p : scan.cloud.points) {
      std::uint8_t label = kStatic;
      if (finite(p) && !points.empty()) {
        std::uint32_t index = 0;
        float distance2 = 0.0F;
        nanoflann::KNNResultSet<float, std::uint32_t> result(1);
        result.init(&index, &distance2);
        tree.findNeighbors(result, p.data(), KnnSearchParams());
        if (distance2 <= radius2 && removed[index]) label = kDynamic;
      }
      labels.push_back(label);
    }
  }
  return labels;
}

PointCloud kept_points(const PointCloud& map, const std::vector<std::uint8_t>& removed) {
  PointCloud kept;
  kept.points.reserve(map.size());
  for (std::size_t i = 0; i < map.size(); ++i) {
    if (!removed[i] && finite(map.points[i])) kept.points.push_back(map.points[i]);
  }
  return kept;
}

void write_outputs(const RunArgs& args, std::string_view method, const PriorMap& map,
                   const Sequence& sequence, const std::vector<std::uint8_t>& removed,
                   const std::vector<FrameTiming>& timings) {
  write_pcd(args.output(kCleanedMapFile), kept_points(map.cloud, removed));
  write_labels(args.output(kLabelsFile), transfer_labels(map, sequence, removed));
  write_frame_timings(args.output(kTimingsFile), timings);
  const auto count = static_cast<std::size_t>(std::count(removed.begin(), removed.end(), std::uint8_t{1}));
  std::printf("%.*s: removed %zu of %zu map points, %zu scans compared\n", static_cast<int>(method.size()),
              method.data(), count, map.cloud.size(), timings.size());
}

}  // namespace dynbench::offline
