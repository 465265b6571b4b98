// The PCL voxel grid against a direct computation of each point's voxel, mean and nearest label.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <map>
#include <random>
#include <tuple>
#include <vector>

#include "voxel_grid.hpp"

namespace dynbench::kernels {
namespace {

using Voxel = std::tuple<std::int64_t, std::int64_t, std::int64_t>;

Voxel pcl_index(const float* p, float leaf) {
  const float inverse = 1.0f / leaf;
  return {std::int64_t(std::floor(p[0] * inverse)), std::int64_t(std::floor(p[1] * inverse)),
          std::int64_t(std::floor(p[2] * inverse))};
}

TEST(PclVoxelGrid, GroupsSortsAndAveragesLikeADirectComputation) {
  std::mt19937 rng(9);
  std::uniform_real_distribution<float> unit(0.0f, 1.0f);
  std::vector<float> xyz;
  std::vector<std::uint8_t> labels;
  for (int i = 0; i < 20000; ++i) {
    xyz.insert(xyz.end(), {-3 + 6 * unit(rng), -1 + 2 * unit(rng), 0.4f * unit(rng)});
    labels.push_back(std::uint8_t(rng() % 2));
  }
  xyz.insert(xyz.end(), {0.2f, 0.4f, 0.0f, -0.2f, 0.2f, 0.2f});  // on voxel borders
  labels.insert(labels.end(), {1, 0});
  const float leaf = 0.2f;
  const std::size_t n = labels.size();
  std::map<Voxel, std::vector<std::size_t>> direct;  // ordered like the packed keys: x, then y, then z
  for (std::size_t i = 0; i < n; ++i) direct[pcl_index(&xyz[3 * i], leaf)].push_back(i);
  std::int64_t low[3] = {INT64_MAX, INT64_MAX, INT64_MAX};
  std::int64_t high[3] = {INT64_MIN, INT64_MIN, INT64_MIN};
  for (const auto& [voxel, rows] : direct) {
    const std::int64_t index[3] = {std::get<0>(voxel), std::get<1>(voxel), std::get<2>(voxel)};
    for (int axis = 0; axis < 3; ++axis) {
      low[axis] = std::min(low[axis], index[axis]);
      high[axis] = std::max(high[axis], index[axis]);
    }
  }
  std::array<int, 3> bits{};
  for (int axis = 0; axis < 3; ++axis) {
    bits[axis] = std::max(1, int(std::ceil(std::log2(double(high[axis] - low[axis] + 1)))));
  }
  const PclVoxelGrid grid = pcl_voxel_grid({xyz.data(), n}, labels.data(), leaf, {low[0], low[1], low[2]}, bits, 2);
  ASSERT_EQ(grid.starts.size(), direct.size());
  std::size_t v = 0;
  for (const auto& [voxel, rows] : direct) {
    const std::size_t first = grid.starts[v];
    for (std::size_t j = 0; j < rows.size(); ++j) ASSERT_EQ(std::size_t(grid.order[first + j]), rows[j]);
    double sum[3] = {0, 0, 0};
    for (std::size_t row : rows) {
      for (int axis = 0; axis < 3; ++axis) sum[axis] += xyz[3 * row + axis];
    }
    float mean[3];
    for (int axis = 0; axis < 3; ++axis) {
      mean[axis] = float(sum[axis] / double(rows.size()));
      ASSERT_EQ(grid.centroids[3 * v + axis], mean[axis]);
    }
    double best = INFINITY;
    std::uint8_t label = 0;
    for (std::size_t row : rows) {
      double d2 = 0;
      for (int axis = 0; axis < 3; ++axis) d2 += std::pow(double(xyz[3 * row + axis]) - double(mean[axis]), 2);
      if (d2 < best) {
        best = d2;
        label = labels[row];
      }
    }
    ASSERT_EQ(grid.labels[v], label);
    ++v;
  }
}

TEST(PclVoxelGrid, AnEmptyCloudHasNoVoxels) {
  const PclVoxelGrid grid = pcl_voxel_grid({nullptr, 0}, nullptr, 0.2f, {0, 0, 0}, {1, 1, 1}, 1);
  EXPECT_TRUE(grid.starts.empty());
  EXPECT_TRUE(grid.order.empty());
}

}  // namespace
}  // namespace dynbench::kernels
