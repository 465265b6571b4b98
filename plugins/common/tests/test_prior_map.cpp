#include <gtest/gtest.h>

#include <stdexcept>

#include "dynbench/prior_map.hpp"

namespace {

using dynbench::offline::voxel_key;

TEST(VoxelKey, NeighbouringCellsDifferAndACellHoldsItsPoints) {
  EXPECT_EQ(voxel_key({0.01f, 0.02f, 0.03f}, 10.0), voxel_key({0.09f, 0.08f, 0.07f}, 10.0));
  EXPECT_NE(voxel_key({0.01f, 0.0f, 0.0f}, 10.0), voxel_key({-0.01f, 0.0f, 0.0f}, 10.0));
  EXPECT_NE(voxel_key({0.0f, 0.0f, 0.05f}, 10.0), voxel_key({0.0f, 0.0f, 0.15f}, 10.0));
}

TEST(VoxelKey, CoordinatesBeyondTheKeyRangeAreRefusedNotWrapped) {
  // 2^20 cells of 0.1 m: 104857.6 m. Without the check the cells of x = 0 and x = 2^21 x 0.1 m
  // shared a key, and x = 1e30 was an undefined cast.
  EXPECT_NO_THROW(voxel_key({104857.5f, -104857.5f, 0.0f}, 10.0));
  EXPECT_THROW(voxel_key({209715.25f, 0.0f, 0.0f}, 10.0), std::out_of_range);
  EXPECT_THROW(voxel_key({0.0f, -1e30f, 0.0f}, 10.0), std::out_of_range);
  try {
    voxel_key({0.0f, 0.0f, 3e38f}, 10.0);
    FAIL();
  } catch (const std::out_of_range& error) {
    EXPECT_NE(std::string(error.what()).find("beyond the +-104857.6 m a 0.1 m voxel grid"), std::string::npos)
        << error.what();
  }
}

}  // namespace
