#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "octomap_method.hpp"

namespace dynbench::octomap_method {
namespace {

// A wall at x = 10 (y, z in [-1, 1]) seen from the origin: a grid of points on it.
std::vector<Eigen::Vector3f> wall(float x) {
  std::vector<Eigen::Vector3f> points;
  for (int i = -10; i <= 10; ++i)
    for (int j = -10; j <= 10; ++j) points.emplace_back(x, 0.1f * i + 0.05f, 0.1f * j + 0.05f);
  return points;
}

TEST(OctomapRemover, AnObjectSeenThroughLaterIsFreedTheWallStays) {
  for (const int threads : {1, 2, 3}) {
    Settings settings;
    settings.threads = threads;
    OctomapRemover remover(settings);
    // Frame 0: a box face at x = 5 hides the wall; frames 1..5: the box is gone.
    remover.integrate(wall(5.0f), Eigen::Vector3d::Zero());
    for (int f = 0; f < 5; ++f) remover.integrate(wall(10.0f), Eigen::Vector3d::Zero());
    EXPECT_FALSE(remover.occupied({5.0f, 0.05f, 0.05f})) << threads;
    EXPECT_TRUE(remover.occupied({10.0f, 0.05f, 0.05f})) << threads;
    EXPECT_FALSE(remover.occupied({7.0f, 0.05f, 0.05f})) << threads;  // free space
    EXPECT_FALSE(remover.occupied({-7.0f, 0.05f, 0.05f})) << threads;  // unknown
    EXPECT_EQ(remover.shard_count(), static_cast<std::size_t>(threads));
  }
}

TEST(OctomapRemover, OneHitOutweighsNothingAndRolesAreReported) {
  // The union of octomap's own key rays; the free updates are all of it (miss_then_hit) or it
  // less the hit voxels (hit_wins).
  octomap::OcTree reference(0.1);
  octomap::KeySet all;
  octomap::KeyRay ray;
  for (const auto& p : wall(10.0f)) {
    ASSERT_TRUE(reference.computeRayKeys({0, 0, 0}, {p.x(), p.y(), p.z()}, ray));
    all.insert(ray.begin(), ray.end());
  }
  octomap::KeySet less_hits = all;
  for (const auto& p : wall(10.0f)) less_hits.erase(reference.coordToKey(p.x(), p.y(), p.z()));
  for (const UpdateRule rule : {UpdateRule::miss_then_hit, UpdateRule::hit_wins}) {
    Settings settings;
    settings.threads = 2;
    settings.update_rule = rule;
    OctomapRemover remover(settings);
    std::vector<Eigen::Vector3f> points = wall(10.0f);
    points.emplace_back(std::nanf(""), 0.0f, 0.0f);
    FrameProfile profile;
    const auto roles = remover.integrate(points, Eigen::Vector3d::Zero(), &profile);
    EXPECT_EQ(roles.back(), kInvalid);
    EXPECT_EQ(std::count(roles.begin(), roles.end(), kCast), 441);
    EXPECT_EQ(profile.occupied_cells, 441u);
    EXPECT_EQ(profile.free_cells, (rule == UpdateRule::miss_then_hit ? all : less_hits).size());
    EXPECT_TRUE(remover.occupied({10.0f, 0.05f, 0.05f}));
  }
}

// The published build skips such a scan (its points never reach the map).
TEST(OctomapRemover, OriginOutsideTheMapSkipsTheScan) {
  OctomapRemover remover(Settings{});
  bool skipped = false;
  const auto roles = remover.integrate(wall(1.0f), Eigen::Vector3d(1e6, 0, 0), nullptr, &skipped);
  EXPECT_TRUE(skipped);
  EXPECT_EQ(static_cast<std::size_t>(std::count(roles.begin(), roles.end(), kInvalid)), roles.size());
  remover.integrate(wall(1.0f), Eigen::Vector3d::Zero(), nullptr, &skipped);
  EXPECT_FALSE(skipped);
}

}  // namespace
}  // namespace dynbench::octomap_method
