// The ground truth grouped by PCL VoxelGrid voxel, for ERASOR's voxel-wise protocol (voxel_prpr;
// dynbench/plugins/metrics/voxel.py documents the rule).
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <vector>

#include "transfer.hpp"

namespace dynbench::kernels {

// The cloud grouped by PCL voxel. PCL's voxel index along an axis is floor(p * (1 / leaf)), the
// leaf, its inverse and the product in float32; less `low`, packed x, y, z with x highest, `bits`
// bits each. Voxel v is the rows order[starts[v], starts[v + 1]) (ascending), its key keys[v]
// (keys ascending), its centroid and label as centroids_and_labels makes them.
struct PclVoxelGrid {
  std::vector<std::int32_t> order;
  std::vector<std::int32_t> starts;  // one per voxel (the end of the last is order.size())
  std::vector<std::int64_t> keys;
  std::vector<float> centroids;      // 3 per voxel
  std::vector<std::uint8_t> labels;
};

PclVoxelGrid pcl_voxel_grid(PointsView cloud, const std::uint8_t* labels, float voxel_m,
                            const std::array<std::int64_t, 3>& low, const std::array<int, 3>& bits, unsigned threads);

// For each run rows[starts[v], starts[v + 1]) (starts[runs] = number of rows): the mean of its
// points, summed in float64 in run order, divided by the count and rounded to float32; and the
// label of its point nearest to that float32 mean (float64 squared distance, x + y then + z), the
// first in run order on a tie.
void centroids_and_labels(PointsView cloud, const std::uint8_t* labels, const std::int32_t* rows,
                          const std::int64_t* starts, std::size_t runs, float* centroids, std::uint8_t* run_labels,
                          unsigned threads);

// A grid as pcl_voxel_grid makes it, held elsewhere (the Python harness keeps it between runs).
struct PclVoxelGridView {
  const std::int32_t* order = nullptr;  // one per point
  std::size_t points = 0;
  const std::int32_t* starts = nullptr;  // one per voxel
  const std::int64_t* keys = nullptr;
  const float* centroids = nullptr;
  const std::uint8_t* labels = nullptr;
  std::size_t voxels = 0;
};

// ERASOR's voxel-wise matching (voxel_prpr) on a grid made by pcl_voxel_grid, for a match radius
// below the voxel size. Per voxel, the estimate is the centroid and label (as centroids_and_labels
// makes them) of its points the method kept (kept[row] != 0): the ground truth's own where it kept
// them all. A voxel is preserved when it kept them all, or when the estimate centroid nearest to
// its own centroid (among the 27 voxels around it; float64 distance of the float32 values, x + y
// then + z, the lowest voxel on a tie) is closer than `match_distance` and has its label.
struct VoxelMatchCounts {
  std::int64_t static_preserved = 0;   // preserved voxels whose label is not 1
  std::int64_t dynamic_preserved = 0;  // preserved voxels labelled 1
  std::int64_t estimate_voxels = 0;    // voxels with a kept point
};

VoxelMatchCounts voxel_prpr_match(PointsView cloud, const std::uint8_t* labels, const PclVoxelGridView& grid,
                                  const std::array<int, 3>& bits, const std::array<std::int64_t, 3>& dims,
                                  const std::uint8_t* kept, double match_distance, unsigned threads);

// FreeDOM's voxel index along an axis, floor(double(p) * inverse_voxel) (inverse_voxel = 1.0 /
// voxel, in float64), less `low`; for each point with one inside the box of `dims` cells (and, with
// `labels`, whose label is 0 for `want_dynamic` false, nonzero for true), sets occupied[cell] = 1,
// cell = (x * dims[1] + y) * dims[2] + z.
void mark_freedom_voxels(PointsView cloud, double inverse_voxel, const std::array<std::int64_t, 3>& low,
                         const std::array<std::int64_t, 3>& dims, const std::uint8_t* labels, bool want_dynamic,
                         std::uint8_t* occupied);

}  // namespace dynbench::kernels
