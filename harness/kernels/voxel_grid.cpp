#include "voxel_grid.hpp"

#include <cmath>
#include <limits>
#include <stdexcept>

#include "sorting.hpp"

namespace dynbench::kernels {
namespace {

// A point as the sort carries it, with everything the centroids need, so that they are computed
// from memory read in order.
template <class Key>
struct VoxelRecord {
  Key key;
  std::int32_t row;
  float xyz[3];
  std::uint8_t label;
};

// The mean of a voxel's points (float64 sum in the given order, / count, to float32) and the label
// of the point nearest to it (float64 squared distance, x + y then + z; the first on a tie).
// `point(j)` gives the j-th point's coordinates, `label(j)` its label.
template <class Point, class Label>
void centroid_and_label(std::size_t count, Point point, Label label, float* centroid, std::uint8_t* out_label) {
  double sum[3] = {0.0, 0.0, 0.0};
  for (std::size_t j = 0; j < count; ++j) {
    const float* p = point(j);
    for (int axis = 0; axis < 3; ++axis) sum[axis] += double(p[axis]);
  }
  for (int axis = 0; axis < 3; ++axis) centroid[axis] = static_cast<float>(sum[axis] / double(count));
  double best = std::numeric_limits<double>::infinity();
  std::size_t best_j = 0;
  for (std::size_t j = 0; j < count; ++j) {
    const float* p = point(j);
    double d2 = 0.0;
    for (int axis = 0; axis < 3; ++axis) {
      const double d = double(p[axis]) - double(centroid[axis]);
      d2 += d * d;
    }
    if (d2 < best) {
      best = d2;
      best_j = j;
    }
  }
  *out_label = label(best_j);
}

template <class Key>
PclVoxelGrid build(PointsView cloud, const std::uint8_t* labels, float voxel_m, const std::array<std::int64_t, 3>& low,
                   const std::array<int, 3>& bits, unsigned threads) {
  const float inverse = 1.0f / voxel_m;
  const std::array<int, 3> shift = {bits[1] + bits[2], bits[2], 0};
  Buffer<VoxelRecord<Key>> records(cloud.size);
  parallel_for(cloud.size, threads, [&](std::size_t begin, std::size_t end) {
    for (std::size_t i = begin; i < end; ++i) {
      VoxelRecord<Key>& record = records[i];
      Key key = 0;
      for (int axis = 0; axis < 3; ++axis) {
        const float value = cloud.xyz[3 * i + axis];
        const float product = value * inverse;
        const std::int64_t index = floor_to_int(product) - low[axis];
        key |= static_cast<Key>(index) << shift[axis];
        record.xyz[axis] = value;
      }
      record.key = key;
      record.row = static_cast<std::int32_t>(i);
      record.label = labels[i];
    }
  });
  radix_sort(records, bits[0] + bits[1] + bits[2], threads);

  PclVoxelGrid grid;
  grid.order.resize(cloud.size);
  grid.starts.reserve(cloud.size);  // untouched capacity costs address space, not memory
  grid.keys.reserve(cloud.size);
  for (std::size_t i = 0; i < records.size(); ++i) {
    grid.order[i] = records[i].row;
    if (i == 0 || records[i].key != records[i - 1].key) {
      grid.starts.push_back(static_cast<std::int32_t>(i));
      grid.keys.push_back(static_cast<std::int64_t>(records[i].key));
    }
  }
  const std::size_t voxels = grid.starts.size();
  grid.centroids.resize(3 * voxels);
  grid.labels.resize(voxels);
  parallel_for(voxels, threads, [&](std::size_t begin, std::size_t end) {
    for (std::size_t v = begin; v < end; ++v) {
      const std::size_t first = std::size_t(grid.starts[v]);
      const std::size_t last = v + 1 < voxels ? std::size_t(grid.starts[v + 1]) : records.size();
      centroid_and_label(
          last - first, [&](std::size_t j) { return records[first + j].xyz; },
          [&](std::size_t j) { return records[first + j].label; }, &grid.centroids[3 * v], &grid.labels[v]);
    }
  });
  return grid;
}

}  // namespace

PclVoxelGrid pcl_voxel_grid(PointsView cloud, const std::uint8_t* labels, float voxel_m,
                            const std::array<std::int64_t, 3>& low, const std::array<int, 3>& bits, unsigned threads) {
  if (cloud.size > std::size_t{std::numeric_limits<std::int32_t>::max()}) {
    throw std::length_error("more than 2^31 - 1 points in one cloud");
  }
  const int total = bits[0] + bits[1] + bits[2];
  if (total > 63) throw std::invalid_argument("the cloud spans more voxels than one int64 key holds");
  if (total <= 32) return build<std::uint32_t>(cloud, labels, voxel_m, low, bits, threads);
  return build<std::uint64_t>(cloud, labels, voxel_m, low, bits, threads);
}

void centroids_and_labels(PointsView cloud, const std::uint8_t* labels, const std::int32_t* rows,
                          const std::int64_t* starts, std::size_t runs, float* centroids, std::uint8_t* run_labels,
                          unsigned threads) {
  parallel_for(runs, threads, [&](std::size_t begin, std::size_t end) {
    for (std::size_t v = begin; v < end; ++v) {
      const std::int32_t* run = rows + starts[v];
      centroid_and_label(
          std::size_t(starts[v + 1] - starts[v]), [&](std::size_t j) { return cloud.xyz + 3 * std::size_t(run[j]); },
          [&](std::size_t j) { return labels[run[j]]; }, centroids + 3 * v, run_labels + v);
    }
  });
}

VoxelMatchCounts voxel_prpr_match(PointsView cloud, const std::uint8_t* labels, const PclVoxelGridView& grid,
                                  const std::array<int, 3>& bits, const std::array<std::int64_t, 3>& dims,
                                  const std::uint8_t* kept, double match_distance, unsigned threads) {
  const std::size_t voxels = grid.voxels;
  auto run_end = [&](std::size_t v) { return v + 1 < voxels ? std::size_t(grid.starts[v + 1]) : grid.points; };
  // The estimate, voxel by voxel.
  // Every entry is written before it is read (estimate only for voxels that lost points; the others
  // read the grid's own centroid), so none is zeroed first.
  Buffer<std::uint8_t> untouched(voxels), present(voxels), estimate_labels(voxels);
  Buffer<float> estimate(3 * voxels);
  // The voxels read their points' flags in voxel order, at random rows: one bit per point keeps
  // the flags cache-resident (2 MiB for 17 M points, against 17 MiB of bytes).
  std::vector<std::uint64_t> kept_bits((grid.points + 63) / 64);
  for (std::size_t row = 0; row < grid.points; ++row) {
    kept_bits[row >> 6] |= std::uint64_t{kept[row] != 0} << (row & 63);
  }
  auto is_kept = [&](std::int32_t row) { return (kept_bits[std::size_t(row) >> 6] >> (row & 63)) & 1; };
  parallel_for(voxels, threads, [&](std::size_t begin, std::size_t end) {
    std::vector<std::int32_t> kept_rows;
    for (std::size_t v = begin; v < end; ++v) {
      kept_rows.clear();
      for (std::size_t j = std::size_t(grid.starts[v]); j < run_end(v); ++j) {
        if (is_kept(grid.order[j])) kept_rows.push_back(grid.order[j]);
      }
      untouched[v] = kept_rows.size() == run_end(v) - std::size_t(grid.starts[v]);
      present[v] = !kept_rows.empty();
      if (untouched[v]) {
        estimate_labels[v] = grid.labels[v];
      } else if (present[v]) {
        centroid_and_label(
            kept_rows.size(), [&](std::size_t j) { return cloud.xyz + 3 * std::size_t(kept_rows[j]); },
            [&](std::size_t j) { return labels[kept_rows[j]]; }, &estimate[3 * v], &estimate_labels[v]);
      }
    }
  });

  // The 27 neighbours of a voxel: the offset of each in packed keys, and its step per axis.
  const std::array<int, 3> shift = {bits[1] + bits[2], bits[2], 0};
  std::array<std::array<int, 3>, 27> steps{};
  std::array<std::int64_t, 27> key_offset{};
  for (int n = 0; n < 27; ++n) {
    steps[n] = {n / 9 - 1, (n / 3) % 3 - 1, n % 3 - 1};
    key_offset[n] = 0;
    for (int axis = 0; axis < 3; ++axis) key_offset[n] += std::int64_t{steps[n][axis]} * (std::int64_t{1} << shift[axis]);
  }
  auto estimate_of = [&](std::size_t u) { return untouched[u] ? &grid.centroids[3 * u] : &estimate[3 * u]; };
  Buffer<std::uint8_t> preserved(voxels);
  parallel_for(voxels, threads, [&](std::size_t begin, std::size_t end) {
    // Voxels come in key order, so each neighbour's key grows with v: one forward cursor each.
    std::array<std::size_t, 27> cursor{};
    for (int n = 0; n < 27; ++n) {
      cursor[n] = std::lower_bound(grid.keys, grid.keys + voxels, grid.keys[begin] + key_offset[n]) - grid.keys;
    }
    for (std::size_t v = begin; v < end; ++v) {
      if (untouched[v]) {
        preserved[v] = 1;
        continue;
      }
      const std::int64_t key = grid.keys[v];
      std::int64_t index[3];
      for (int axis = 0; axis < 3; ++axis) index[axis] = (key >> shift[axis]) & ((std::int64_t{1} << bits[axis]) - 1);
      double best = std::numeric_limits<double>::infinity();
      std::size_t partner = voxels;
      for (int n = 0; n < 27; ++n) {
        bool inside = true;
        for (int axis = 0; axis < 3; ++axis) {
          const std::int64_t moved = index[axis] + steps[n][axis];
          inside = inside && moved >= 0 && moved < dims[axis];
        }
        if (!inside) continue;
        const std::int64_t wanted = key + key_offset[n];
        std::size_t& u = cursor[n];
        u = advance_to(grid.keys, voxels, u, wanted);
        if (u == voxels || grid.keys[u] != wanted || !present[u]) continue;
        const float* other = estimate_of(u);
        double d2 = 0.0;
        for (int axis = 0; axis < 3; ++axis) {
          const double d = double(grid.centroids[3 * v + axis]) - double(other[axis]);
          d2 += d * d;
        }
        const double distance = std::sqrt(d2);
        if (distance < best || (distance == best && u < partner)) {
          best = distance;
          partner = u;
        }
      }
      preserved[v] = partner < voxels && best < match_distance && estimate_labels[partner] == grid.labels[v];
    }
  });
  VoxelMatchCounts counts;
  for (std::size_t v = 0; v < voxels; ++v) {
    counts.estimate_voxels += present[v];
    if (!preserved[v]) continue;
    if (grid.labels[v] == 1) {
      ++counts.dynamic_preserved;
    } else {
      ++counts.static_preserved;
    }
  }
  return counts;
}

void mark_freedom_voxels(PointsView cloud, double inverse_voxel, const std::array<std::int64_t, 3>& low,
                         const std::array<std::int64_t, 3>& dims, const std::uint8_t* labels, bool want_dynamic,
                         std::uint8_t* occupied) {
  // One thread: the marks of different points may fall on the same byte.
  for (std::size_t i = 0; i < cloud.size; ++i) {
    if (labels != nullptr && (labels[i] != 0) != want_dynamic) continue;
    std::int64_t cell = 0;
    bool inside = true;
    for (int axis = 0; axis < 3; ++axis) {
      const double scaled = double(cloud.xyz[3 * i + axis]) * inverse_voxel;
      // floor(scaled) is in [low, low + dims) exactly when scaled is (the bounds are integers);
      // compared as doubles first, a NaN or a far point never reaches the integer conversion.
      if (!(scaled >= double(low[axis]) && scaled < double(low[axis] + dims[axis]))) {
        inside = false;
        break;
      }
      cell = cell * dims[axis] + (floor_to_int(scaled) - low[axis]);
    }
    if (inside) occupied[cell] = 1;
  }
}

}  // namespace dynbench::kernels
