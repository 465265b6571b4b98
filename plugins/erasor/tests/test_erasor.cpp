// Known-answer tests of ERASOR's pieces as the published build computes them: polar binning,
// PCL's VoxelGrid, the scan ratio test, R-GPF.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>

#include "erasor.hpp"

using dynbench::erasor::BinDecision;
using dynbench::erasor::Config;
using dynbench::erasor::kBenchmarkPi;
using dynbench::erasor::PolarGrid;

TEST(PolarGrid, RingsAndSectorsOfKnownPoints) {
  const PolarGrid grid(80.0, 20, 108);  // 4 m rings, 3.333 deg sectors
  EXPECT_EQ(grid.size(), 2160);
  EXPECT_EQ(grid.bin(1.0, 0.0), 0);                 // ring 0, sector 0
  EXPECT_EQ(grid.ring_of(grid.bin(10.0, 0.0)), 2);  // 10 m / 4 m
  EXPECT_EQ(grid.sector_of(grid.bin(0.0, 5.0)), 27);   // 90 deg / 3.333
  EXPECT_EQ(grid.sector_of(grid.bin(-5.0, 0.0)), 54);  // 180 deg
  // 270 deg: theta = 2 pi(benchmark) - pi/2 lies just below the boundary of sector 81 that the
  // truncated pi puts there, so the -y axis is in sector 80.
  EXPECT_EQ(grid.sector_of(grid.bin(0.0, -5.0)), 80);
  EXPECT_EQ(grid.sector_of(grid.bin(1e-6, -5.0)), 81);
  EXPECT_EQ(grid.sector_of(grid.bin(5.0, -1e-9)), 107);
  EXPECT_EQ(grid.ring_of(grid.bin(80.0, 0.0)), 19);  // the edge is clamped into the last ring
  EXPECT_EQ(grid.bin(80.01, 0.0), -1);
  const double a = 100.0 * M_PI / 180.0;
  EXPECT_EQ(grid.bin(30.0 * std::cos(a), 30.0 * std::sin(a)), 7 * 108 + 30);
}

// The benchmark's bin with its exact atan2 and its truncated pi: bin() takes a fast angle and
// falls back to this near sector boundaries, so the two must never differ.
int exact_bin(double max_range, int rings, int sectors, double x, double y) {
  const double r = std::sqrt(x * x + y * y);
  if (!(r <= max_range)) return -1;
  const double theta = y >= 0 ? std::atan2(y, x) : 2 * kBenchmarkPi + std::atan2(y, x);
  const int ring = std::min(static_cast<int>(r / (max_range / rings)), rings - 1);
  const int sector = std::min(static_cast<int>(theta / (2 * kBenchmarkPi / sectors)), sectors - 1);
  return ring * sectors + sector;
}

TEST(PolarGrid, FastBinningIsTheBenchmarksExactBinning) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> coordinate(-85.0, 85.0);
  std::uniform_real_distribution<double> jitter(-1e-6, 1e-6);
  for (const auto& [rings, sectors] : {std::pair{20, 108}, std::pair{30, 60}, std::pair{4, 7}}) {
    const PolarGrid grid(80.0, rings, sectors);
    for (int i = 0; i < 200000; ++i) {
      const double x = coordinate(rng);
      const double y = coordinate(rng);
      ASSERT_EQ(grid.bin(x, y), exact_bin(80.0, rings, sectors, x, y)) << x << " " << y;
    }
    // On and next to every sector boundary (of the benchmark's pi and of the true one).
    for (int s = 0; s <= sectors; ++s) {
      for (double pi : {kBenchmarkPi, M_PI}) {
        const double a = 2.0 * pi * s / sectors;
        for (double r : {0.5, 7.0, 79.9}) {
          for (int k = 0; k < 20; ++k) {
            const double b = a + (k == 0 ? 0.0 : jitter(rng) * (k % 2 ? 1.0 : 1e-8));
            const double x = r * std::cos(b);
            const double y = r * std::sin(b);
            ASSERT_EQ(grid.bin(x, y), exact_bin(80.0, rings, sectors, x, y)) << x << " " << y;
          }
        }
      }
    }
    EXPECT_EQ(grid.bin(0.0, 0.0), exact_bin(80.0, rings, sectors, 0.0, 0.0));
    EXPECT_EQ(grid.bin(-3.0, 0.0), exact_bin(80.0, rings, sectors, -3.0, 0.0));
    EXPECT_EQ(grid.bin(std::nan(""), 1.0), -1);
  }
}

TEST(PclVoxelGrid, CentroidsInLinearIndexOrder) {
  using dynbench::erasor::pcl_voxel_grid;
  // Leaves of 1 m; min_b = floor(min) per axis, x varies fastest in the output order.
  const std::vector<Eigen::Vector3f> points = {
      {1.5F, 0.5F, 0.5F}, {0.25F, 0.5F, 0.5F}, {0.75F, 0.5F, 0.5F}, {0.5F, 1.5F, 0.5F}, {0.5F, 0.5F, 1.5F},
      {std::nanf(""), 0.0F, 0.0F}};
  std::vector<std::int32_t> leaf;
  const std::vector<Eigen::Vector3f> out = pcl_voxel_grid(points, 1.0, &leaf);
  ASSERT_EQ(out.size(), 4U);
  EXPECT_EQ(out[0], Eigen::Vector3f(0.5F, 0.5F, 0.5F));  // the centroid of two points
  EXPECT_EQ(out[1], Eigen::Vector3f(1.5F, 0.5F, 0.5F));  // +x
  EXPECT_EQ(out[2], Eigen::Vector3f(0.5F, 1.5F, 0.5F));  // +y
  EXPECT_EQ(out[3], Eigen::Vector3f(0.5F, 0.5F, 1.5F));  // +z
  EXPECT_EQ(leaf, (std::vector<std::int32_t>{1, 0, 0, 2, 3, -1}));
}

TEST(PclVoxelGrid, LeafIndexIsComputedInFloat) {
  using dynbench::erasor::pcl_voxel_grid;
  // 0.7f * (1 / 0.1f) is exactly 7 in float, so 0.7f shares leaf 7 with 0.75f; in double
  // (0.699999988 * 10) it would fall into leaf 6.
  ASSERT_EQ(std::floor(0.7F * (1.0F / 0.1F)), 7.0F);
  ASSERT_EQ(std::floor(static_cast<double>(0.7F) * 10.0), 6.0);
  EXPECT_EQ(pcl_voxel_grid({{0.7F, 0.0F, 0.0F}, {0.75F, 0.0F, 0.0F}}, 0.1).size(), 1U);
  // Negative coordinates: floor, not truncation, with the min_b offset.
  EXPECT_EQ(pcl_voxel_grid({{-0.05F, 0.0F, 0.0F}, {0.05F, 0.0F, 0.0F}}, 0.1).size(), 2U);
  EXPECT_EQ(pcl_voxel_grid({{-0.05F, 0.0F, 0.0F}, {-0.01F, 0.0F, 0.0F}}, 0.1).size(), 1U);
}

TEST(PclVoxelGrid, OverflowAndTinyLeavesReturnTheInput) {
  using dynbench::erasor::pcl_voxel_grid;
  // 2000 x 2000 x 1000 leaves of 0.1 m: more than 2^31 - 1, PCL warns and copies its input.
  const std::vector<Eigen::Vector3f> points = {{0.0F, 0.0F, 0.0F}, {0.01F, 0.0F, 0.0F}, {200.0F, 200.0F, 100.0F}};
  std::vector<std::int32_t> leaf;
  EXPECT_EQ(pcl_voxel_grid(points, 0.1, &leaf), points);
  EXPECT_EQ(leaf, (std::vector<std::int32_t>{0, 1, 2}));
  EXPECT_EQ(pcl_voxel_grid(points, 1.0).size(), 2U);      // a coarser grid fits
  EXPECT_EQ(pcl_voxel_grid(points, 0.001), points);       // the build skips such leaves
  EXPECT_TRUE(pcl_voxel_grid({}, 0.1).empty());
}

TEST(ScanRatio, DisappearedObjectIsReplacedAppearedIsKept) {
  const Config c;
  using dynbench::erasor::decide_bin;
  // The map had a 1.5 m tall object over the ground; the scan sees only ground (span 0.05 m).
  EXPECT_EQ(decide_bin(20, 0.05, 50, 1.5, c), BinDecision::replace);
  // The reverse (the object is in the scan, not in the map) keeps the map bin.
  EXPECT_EQ(decide_bin(50, 1.5, 20, 0.05, c), BinDecision::keep);
  // Ratio 0.25 >= 0.2: the same bin.
  EXPECT_EQ(decide_bin(20, 0.4, 50, 1.6, c), BinDecision::keep);
  // Too few scan points to decide.
  EXPECT_EQ(decide_bin(5, 0.05, 50, 1.5, c), BinDecision::keep);
  // A map bin spanning 0.5 m or less is left alone (the build's hard-coded 0.5).
  EXPECT_EQ(decide_bin(20, 0.05, 50, 0.5, c), BinDecision::keep);
  EXPECT_EQ(decide_bin(20, 0.0, 0, 0.0, c), BinDecision::keep);
  // The build divides by zero: a flat scan bin under a tall map bin has ratio 0 and is replaced,
  // two flat bins give NaN, which fails the test and keeps the map.
  EXPECT_EQ(decide_bin(20, 0.0, 50, 1.5, c), BinDecision::replace);
  EXPECT_EQ(decide_bin(20, 0.0, 50, 0.0, c), BinDecision::keep);
}

namespace {

// The body frame is the sensor's position lowered by sensor_height: a centre at (0, 0,
// sensor_height) leaves the points where they are.
Eigen::Vector3d origin_centre() { return {0.0, 0.0, Config{}.sensor_height}; }

std::size_t count(const std::vector<std::uint8_t>& flags) {
  return static_cast<std::size_t>(std::count(flags.begin(), flags.end(), std::uint8_t{1}));
}

}  // namespace

TEST(Rgpf, TiltedGroundUnderACarIsFoundExactly) {
  // Ground z = 0.1 x + 0.02 y (a 6 deg slope) on a 4 x 4 m patch with +-1 cm noise, and a car
  // body 0.4 - 1.5 m above it: R-GPF must return every ground point and no car point.
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> xy(0.0F, 4.0F);
  std::uniform_real_distribution<float> noise(-0.01F, 0.01F);
  std::uniform_real_distribution<float> height(0.4F, 1.5F);
  std::vector<Eigen::Vector3f> points;
  for (int i = 0; i < 400; ++i) {
    const float x = xy(rng), y = xy(rng);
    points.emplace_back(x, y, 0.1F * x + 0.02F * y + noise(rng));
  }
  for (int i = 0; i < 300; ++i) {
    const float x = xy(rng), y = xy(rng);
    points.emplace_back(x, y, 0.1F * x + 0.02F * y + height(rng));
  }
  std::shuffle(points.begin(), points.end(), rng);
  const std::vector<std::uint8_t> ground = dynbench::erasor::fit_ground(points, origin_centre(), Config{});
  ASSERT_EQ(ground.size(), points.size());
  std::size_t true_ground = 0;
  for (std::size_t i = 0; i < points.size(); ++i) {
    const Eigen::Vector3f& p = points[i];
    if (ground[i] && std::abs(p.z() - 0.1F * p.x() - 0.02F * p.y()) < 0.02F) ++true_ground;
  }
  EXPECT_EQ(count(ground), 400U);
  EXPECT_EQ(true_ground, 400U);
}

TEST(Rgpf, TheFitRunsInTheBodyFrame) {
  // The same flat ground 40 m up the world, seen from a sensor 1.73 m above it: identical.
  std::vector<Eigen::Vector3f> flat;
  std::vector<Eigen::Vector3f> raised;
  for (int i = 0; i < 60; ++i) {
    const float x = 0.1F * static_cast<float>(i % 10);
    const float y = 0.1F * static_cast<float>(i / 10);
    const float z = i % 3 == 0 ? 1.0F : 0.0F;
    flat.emplace_back(x, y, z);
    raised.emplace_back(x + 100.0F, y - 50.0F, z + 40.0F);
  }
  const Config c;
  EXPECT_EQ(dynbench::erasor::fit_ground(flat, origin_centre(), c),
            dynbench::erasor::fit_ground(raised, {100.0, -50.0, 40.0 + c.sensor_height}, c));
  EXPECT_EQ(count(dynbench::erasor::fit_ground(flat, origin_centre(), c)), 40U);
}

TEST(Rgpf, NoiseBelowTheGroundIsSkippedByNumLowestPts) {
  std::vector<Eigen::Vector3f> points;
  for (int i = 0; i < 50; ++i) points.emplace_back(0.1F * i, 0.05F * (i % 7), 0.0F);
  for (int i = 0; i < 20; ++i) points.emplace_back(0.1F * i, 0.0F, 1.0F);  // an object
  points.emplace_back(1.0F, 1.0F, -0.9F);  // one point far below the ground
  Config c;
  c.gf_num_lpr = 5;
  c.gf_th_seeds_height = 0.3;
  c.num_lowest_pts = 1;
  const std::vector<std::uint8_t> ground = dynbench::erasor::fit_ground(points, origin_centre(), c);
  // 50 ground points plus the noise point (below the plane counts as ground, as in R-GPF).
  EXPECT_EQ(count(ground), 51U);
  for (std::size_t i = 0; i < points.size(); ++i) EXPECT_FALSE(ground[i] && points[i].z() > 0.5F);
}

TEST(Rgpf, TooFewPointsForTheLprSeedBelowHalfAMetre) {
  // With no more points than num_lowest_pts (5) the LPR is 0: seeds are the points below
  // 0.5 m body height. None here, so nothing is ground (PCL's plane of no points is undefined).
  const std::vector<Eigen::Vector3f> high = {{0, 0, 1.0F}, {1, 0, 1.2F}, {0, 1, 1.4F}, {1, 1, 1.6F}};
  EXPECT_EQ(count(dynbench::erasor::fit_ground(high, origin_centre(), Config{})), 0U);
  const std::vector<Eigen::Vector3f> low = {{0, 0, 0.1F}, {1, 0, 0.1F}, {0, 1, 0.1F}, {1, 1, 1.6F}};
  EXPECT_EQ(dynbench::erasor::fit_ground(low, origin_centre(), Config{}),
            (std::vector<std::uint8_t>{1, 1, 1, 0}));
}

TEST(Rgpf, EmptyBinHasNoGround) {
  EXPECT_TRUE(dynbench::erasor::fit_ground({}, origin_centre(), Config{}).empty());
}

namespace {

dynbench::Scan scan_at(std::vector<Eigen::Vector3f> points) {
  dynbench::Scan scan;
  scan.cloud.points = std::move(points);
  scan.viewpoint.translation = {0.0, 0.0, Config{}.sensor_height};
  return scan;
}

}  // namespace

TEST(Run, TheWorkingMapIsAssembledAsTheBuildDoes) {
  // In one bin at 10-11.5 m (ring 2, sector 0): 45 map ground points at z 0 and a column from
  // 0.65 to 1.65 m (a parked car the last scan no longer sees; above the seeds, LPR + 0.5 m);
  // one point 100 m away (outskirts), one above max_h (complement). One point per voxel.
  std::vector<Eigen::Vector3f> ground;
  for (int i = 0; i < 45; ++i) {
    ground.emplace_back(10.05F + 0.1F * static_cast<float>(i % 15), 0.05F + 0.2F * static_cast<float>(i / 15), 0.0F);
  }
  std::vector<Eigen::Vector3f> car;
  for (int i = 0; i < 6; ++i) car.emplace_back(10.45F, 0.25F, 0.65F + 0.2F * static_cast<float>(i));
  const Eigen::Vector3f outskirts(100.05F, 0.05F, 0.05F);
  const Eigen::Vector3f complement(10.45F, 0.45F, 3.55F);
  std::vector<Eigen::Vector3f> prior = ground;
  prior.insert(prior.end(), car.begin(), car.end());
  prior.push_back(outskirts);
  prior.push_back(complement);
  // The compared (4th) scan sees flat ground there, one point of it new to the map.
  std::vector<Eigen::Vector3f> seen(ground.begin(), ground.begin() + 7);
  seen.emplace_back(10.65F, 0.55F, 0.0F);
  dynbench::Sequence sequence;
  for (int i = 0; i < 3; ++i) sequence.scans.push_back(scan_at(prior));
  sequence.scans.push_back(scan_at(seen));

  const dynbench::erasor::Result result = dynbench::erasor::run(prior, sequence, Config{});
  ASSERT_EQ(result.timings.size(), 1U);
  EXPECT_EQ(result.timings[0].frame, 3U);
  // First the bin, now the scan's 8 points; then the map's ground, reverted (the car is gone);
  // then the outskirts and the complement.
  ASSERT_EQ(result.map.size(), 8U + 45U + 2U);
  for (std::size_t i = 0; i < 8; ++i) {
    EXPECT_EQ(result.map[i].voxel, -1);
    EXPECT_EQ(result.map[i].p, seen[i]);
  }
  for (std::size_t i = 8; i < 53; ++i) {
    EXPECT_GE(result.map[i].voxel, 0);
    EXPECT_TRUE(result.map[i].p.isApprox(ground[i - 8], 1e-6F)) << i;  // through float and back
  }
  EXPECT_EQ(result.map[53].p, outskirts);
  EXPECT_EQ(result.map[54].p, complement);
}
