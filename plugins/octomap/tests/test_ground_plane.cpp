#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>

#include "ground_plane.hpp"
#include "indices.hpp"

namespace dynbench::octomap_method {
namespace {

// A square patch of `n` points on the plane through `center` tilted by `tilt` radians about x,
// each offset from the plane by up to `noise` metres.
void add_patch(std::vector<Eigen::Vector3f>& points, std::mt19937& rng, std::size_t n,
               const Eigen::Vector3f& center, float half_size, float tilt, float noise) {
  std::uniform_real_distribution<float> along(-half_size, half_size), off(-noise, noise);
  for (std::size_t i = 0; i < n; ++i) {
    const float x = along(rng), y = along(rng);
    points.emplace_back(center + Eigen::Vector3f(x, y * std::cos(tilt), y * std::sin(tilt) + off(rng)));
  }
}

TEST(FitHorizontalPlane, FindsTheGroundAmongWallsAndObjects) {
  std::mt19937 rng(3);
  std::vector<Eigen::Vector3f> points;
  add_patch(points, rng, 3000, {0, 0, -1.73f}, 20, 0, 0.01f);  // ground 1.73 m below the sensor
  std::uniform_real_distribution<float> u(-1, 1);
  for (int i = 0; i < 1500; ++i) points.emplace_back(8.0f, 5 * u(rng), -1.5f + 2.5f * (u(rng) + 1));  // wall
  for (int i = 0; i < 500; ++i) points.emplace_back(3 + u(rng), 2 + u(rng), -1.0f + 0.6f * u(rng));  // car

  const auto fit = fit_horizontal_plane(points, all_indices(points.size()), RansacSettings{});
  ASSERT_TRUE(fit.has_value());
  EXPECT_NEAR(fit->plane.normal.z(), 1.0, 1e-3);
  EXPECT_NEAR(fit->plane.height_at(0, 0), -1.73, 0.005);
  // Exactly the ground points: none of the wall's or the car's lie within 4 cm of it.
  ASSERT_EQ(fit->inliers.size(), 3000u);
  EXPECT_EQ(fit->inliers.front(), 0u);
  EXPECT_EQ(fit->inliers.back(), 2999u);
}

TEST(FitHorizontalPlane, AcceptsASlopeWithinTheAngleAndRejectsOneBeyond) {
  for (const auto& [tilt, found] : {std::pair{0.10f, true}, std::pair{0.25f, false}}) {
    std::mt19937 rng(5);
    std::vector<Eigen::Vector3f> points;
    add_patch(points, rng, 2000, {0, 0, 0}, 10, tilt, 0.005f);
    const auto fit = fit_horizontal_plane(points, all_indices(points.size()), RansacSettings{});
    ASSERT_EQ(fit.has_value(), found) << "tilt " << tilt;
    if (found) {
      EXPECT_NEAR(std::acos(fit->plane.normal.z()), tilt, 2e-3);
      EXPECT_EQ(fit->inliers.size(), 2000u);
    }
  }
}

TEST(FitHorizontalPlane, DistanceThresholdIsTheInlierBand) {
  // 2000 points on z = 0, 300 each at z = +-0.035 (inside the 4 cm band), 100 each at +-0.045
  // (outside it), all on distinct (x, y).
  std::vector<Eigen::Vector3f> points;
  const std::pair<float, int> levels[] = {{0.0f, 2000}, {0.035f, 300}, {-0.035f, 300}, {0.045f, 100}, {-0.045f, 100}};
  int cell = 0;
  for (const auto& [z, n] : levels) {
    for (int i = 0; i < n; ++i, ++cell) points.emplace_back(0.2f * (cell % 53), 0.2f * (cell / 53), z);
  }
  const auto fit = fit_horizontal_plane(points, all_indices(points.size()), RansacSettings{});
  ASSERT_TRUE(fit.has_value());
  // The least-squares refit (PCL's optimised coefficients) is pulled a little by the band points.
  EXPECT_NEAR(fit->plane.height_at(0, 0), 0.0, 0.005);
  EXPECT_EQ(fit->inliers.size(), 2600u);
  EXPECT_EQ(fit->inliers.back(), 2599u);
}

TEST(FitHorizontalPlane, TooFewOrNoHorizontalPoints) {
  std::vector<Eigen::Vector3f> two = {{0, 0, 0}, {1, 0, 0}};
  EXPECT_FALSE(fit_horizontal_plane(two, all_indices(2), RansacSettings{}).has_value());
  std::mt19937 rng(1);
  std::vector<Eigen::Vector3f> wall;
  std::uniform_real_distribution<float> u(-5, 5);
  for (int i = 0; i < 1000; ++i) wall.emplace_back(4.0f, u(rng), u(rng));
  EXPECT_FALSE(fit_horizontal_plane(wall, all_indices(wall.size()), RansacSettings{}).has_value());
}

TEST(SegmentGround, SkipsHorizontalPlanesAwayFromTheBase) {
  // A big platform 0.8 m above the ground (more points than the ground) and a ceiling above the
  // sensor; the ground is the plane 1.73 m below the sensor.
  std::mt19937 rng(11);
  std::vector<Eigen::Vector3f> points;
  add_patch(points, rng, 4000, {0, 0, 0.8f}, 15, 0, 0.005f);
  add_patch(points, rng, 2000, {0, 0, 0.0f}, 15, 0, 0.005f);
  add_patch(points, rng, 5000, {0, 0, 4.0f}, 15, 0, 0.005f);
  const Eigen::Vector3d sensor(0, 0, 1.73);

  GroundSettings settings;
  settings.method = GroundMethod::by_plane_distance;
  std::vector<std::uint8_t> ground(points.size(), 0);
  const auto plane = segment_ground(points, all_indices(points.size()), sensor, 1.73, settings, ground);
  ASSERT_TRUE(plane.has_value());
  EXPECT_NEAR(plane->height_at(0, 0), 0.0, 0.005);
  for (std::size_t i = 0; i < points.size(); ++i) {
    ASSERT_EQ(ground[i], (i >= 4000 && i < 6000) ? 1 : 0) << i;
  }

  // Mount height unknown: the first horizontal plane below the sensor (the platform) is taken,
  // never the ceiling.
  std::fill(ground.begin(), ground.end(), 0);
  const auto first = segment_ground(points, all_indices(points.size()), sensor, std::nullopt, settings, ground);
  ASSERT_TRUE(first.has_value());
  EXPECT_NEAR(first->height_at(0, 0), 0.8, 0.005);

  // No plane within the plane distance of the base: no ground at all.
  std::fill(ground.begin(), ground.end(), 0);
  EXPECT_FALSE(segment_ground(points, all_indices(points.size()), sensor, 1.2, settings, ground).has_value());
  EXPECT_EQ(std::count(ground.begin(), ground.end(), 1), 0);
}

// The published build's rule: PCL's one plane is the ground wherever it lies, here the ceiling
// (the most points), whatever the mount height says.
TEST(SegmentGround, LargestPlaneTakesPclsPlaneWhereverItIs) {
  std::mt19937 rng(11);
  std::vector<Eigen::Vector3f> points;
  add_patch(points, rng, 4000, {0, 0, 0.8f}, 15, 0, 0.005f);
  add_patch(points, rng, 2000, {0, 0, 0.0f}, 15, 0, 0.005f);
  add_patch(points, rng, 5000, {0, 0, 4.0f}, 15, 0, 0.005f);
  GroundSettings settings;  // largest_plane by default
  std::vector<std::uint8_t> ground(points.size(), 0);
  const auto plane = segment_ground(points, all_indices(points.size()), {0, 0, 1.73}, 1.73, settings, ground);
  ASSERT_TRUE(plane.has_value());
  EXPECT_NEAR(plane->height_at(0, 0), 4.0, 0.005);
  for (std::size_t i = 0; i < points.size(); ++i) ASSERT_EQ(ground[i], i >= 6000 ? 1 : 0) << i;

  // Fewer than 50 points: no segmentation at all.
  std::vector<std::uint8_t> none(points.size(), 0);
  EXPECT_FALSE(segment_ground(points, {0, 1, 2, 3, 4, 5}, {0, 0, 1.73}, 1.73, settings, none).has_value());
  EXPECT_EQ(std::count(none.begin(), none.end(), 1), 0);
}

// PCL's inlier test is strict, in float, on the refit plane: on the plane z = 0 with a pair of
// points at exactly +-threshold (in float) and a pair just inside (each pair at one x, y, so the
// refit stays exactly z = 0), only the pair inside are inliers.
TEST(PclPerpendicularPlane, StrictFloatThresholdOnTheRefitPlane) {
  std::vector<Eigen::Vector3f> points;
  for (int x = 0; x < 20; ++x)
    for (int y = 0; y < 20; ++y) points.emplace_back(0.5f * x, 0.5f * y, 0.0f);
  const float band = 0.04f, inside = std::nextafter(band, 0.0f);
  points.emplace_back(1.0f, 1.0f, band);
  points.emplace_back(1.0f, 1.0f, -band);
  points.emplace_back(1.5f, 1.0f, inside);
  points.emplace_back(1.5f, 1.0f, -inside);
  RansacSettings settings;
  settings.distance_threshold = static_cast<double>(band);
  Eigen::Vector4f c;
  const auto inliers = pcl_perpendicular_plane(points, all_indices(points.size()), settings, &c);
  EXPECT_EQ(std::abs(c[2]), 1.0f);
  EXPECT_EQ(c[3], 0.0f);
  ASSERT_EQ(inliers.size(), 402u);
  EXPECT_EQ(inliers[399], 399u);
  EXPECT_EQ(inliers[400], 402u);
  EXPECT_EQ(inliers[401], 403u);
}

// Repeatable (PCL's fixed seed, fresh per call), and the same whatever lies outside the cloud.
TEST(PclPerpendicularPlane, FixedSeedPerCallAndOnlyTheCandidates) {
  std::mt19937 rng(5);
  std::vector<Eigen::Vector3f> points;
  add_patch(points, rng, 3000, {0, 0, -1.7f}, 20, 0.05f, 0.02f);
  std::uniform_real_distribution<float> u(-10, 10);
  for (int i = 0; i < 3000; ++i) points.emplace_back(u(rng), u(rng), u(rng));
  std::vector<std::uint32_t> candidates = all_indices(points.size());
  Eigen::Vector4f a, b;
  const auto first = pcl_perpendicular_plane(points, candidates, RansacSettings{}, &a);
  const auto second = pcl_perpendicular_plane(points, candidates, RansacSettings{}, &b);
  EXPECT_EQ(first, second);
  EXPECT_EQ(a, b);
  EXPECT_GT(first.size(), 2900u);
  // The same cloud behind a different index list into a larger array: the same answer.
  std::vector<Eigen::Vector3f> padded(points.size() * 2, Eigen::Vector3f(1e3f, 1e3f, 1e3f));
  std::vector<std::uint32_t> spread;
  for (std::uint32_t i = 0; i < points.size(); ++i) {
    padded[2 * i + 1] = points[i];
    spread.push_back(2 * i + 1);
  }
  EXPECT_EQ(pcl_perpendicular_plane(padded, spread, RansacSettings{}), first);
  // A slope beyond the angle: PCL's isModelValid rejects every model, so no plane.
  std::vector<Eigen::Vector3f> steep;
  add_patch(steep, rng, 2000, {0, 0, 0}, 10, 0.4f, 0.01f);
  EXPECT_TRUE(pcl_perpendicular_plane(steep, all_indices(steep.size()), RansacSettings{}).empty());
}

// The published w GF hands non-finite points to the RANSAC: a draw holding one gives a NaN model
// that counts no inlier (PCL's checks all compare false on NaN); the plane is still found, and no
// non-finite point is ever an inlier.
TEST(PclPerpendicularPlane, NonFinitePointsTakePartInTheDrawsOnly) {
  std::mt19937 rng(8);
  std::vector<Eigen::Vector3f> points;
  add_patch(points, rng, 500, {0, 0, -1.7f}, 10, 0, 0.01f);
  for (int i = 0; i < 300; ++i) points.emplace_back(std::nanf(""), 0.0f, 0.0f);
  const auto inliers = pcl_perpendicular_plane(points, all_indices(points.size()), RansacSettings{});
  ASSERT_GT(inliers.size(), 450u);
  EXPECT_LT(inliers.back(), 500u);
}

}  // namespace
}  // namespace dynbench::octomap_method
