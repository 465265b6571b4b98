#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>

#include "neighbour_distances.hpp"

namespace dynbench::octomap_method {
namespace {

// By brute force, with the same float squared distances: the k + 1 smallest, the first (the
// point itself) skipped, square roots summed in double.
std::vector<double> brute_force(const std::vector<Eigen::Vector3f>& points, std::size_t k) {
  std::vector<double> mean(points.size());
  std::vector<float> squared(points.size());
  for (std::size_t i = 0; i < points.size(); ++i) {
    for (std::size_t j = 0; j < points.size(); ++j) {
      const float dx = points[i].x() - points[j].x(), dy = points[i].y() - points[j].y(),
                  dz = points[i].z() - points[j].z();
      float r = dx * dx;
      r += dy * dy;
      r += dz * dz;
      squared[j] = r;
    }
    std::partial_sort(squared.begin(), squared.begin() + static_cast<std::ptrdiff_t>(k + 1), squared.end());
    double sum = 0.0;
    for (std::size_t j = 1; j <= k; ++j) sum += std::sqrt(static_cast<double>(squared[j]));
    mean[i] = sum / static_cast<double>(k);
  }
  return mean;
}

// The sums run in another order than the brute force's: equal to a few ulps. Both kernel
// builds (where the CPU has AVX2) give the same bits.
void expect_matches(const std::vector<Eigen::Vector3f>& points, std::size_t k) {
  const std::vector<double> expected = brute_force(points, k);
  const std::vector<double> got = mean_neighbour_distances(points, k, float_kernels::portable());
  ASSERT_EQ(got.size(), expected.size());
  for (std::size_t i = 0; i < points.size(); ++i) {
    ASSERT_NEAR(got[i], expected[i], 1e-12 * std::max(1.0, expected[i])) << "point " << i << ", k " << k;
  }
  if (const float_kernels::Kernels* avx2 = float_kernels::avx2()) {
    EXPECT_EQ(mean_neighbour_distances(points, k, *avx2), got) << "k " << k;
  }
}

// A 64-beam scan's shape: rings on the ground, dense near the sensor and sparse far away, plus
// walls and a few isolated returns.
std::vector<Eigen::Vector3f> lidar_like_scan(std::size_t columns, unsigned seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<float> noise(0.0f, 0.02f);
  std::uniform_real_distribution<float> uniform(-60.0f, 60.0f);
  std::vector<Eigen::Vector3f> points;
  for (int beam = 0; beam < 32; ++beam) {
    const float elevation = -0.43f + 0.0125f * static_cast<float>(beam);
    const float range = std::min(80.0f, 1.73f / std::tan(-elevation + 1e-3f));
    for (std::size_t c = 0; c < columns; ++c) {
      const float azimuth = 6.2831853f * static_cast<float>(c) / static_cast<float>(columns);
      const float r = azimuth < 1.0f ? std::min(range, 12.0f) : range;  // a wall in one sector
      points.emplace_back(r * std::cos(azimuth) + noise(rng), r * std::sin(azimuth) + noise(rng),
                          azimuth < 1.0f && r == 12.0f ? -1.73f + 0.05f * static_cast<float>(beam) : -1.73f + noise(rng));
    }
  }
  for (int i = 0; i < 40; ++i) points.emplace_back(uniform(rng), uniform(rng), 0.1f * uniform(rng));
  return points;
}

TEST(MeanNeighbourDistances, MatchesBruteForceOnALidarLikeScan) {
  const auto points = lidar_like_scan(180, 1);  // 5.8 k points: a few hundred leaves
  for (const std::size_t k : {50u, 8u, 1u}) expect_matches(points, k);
}

TEST(MeanNeighbourDistances, MatchesBruteForceOnRandomAndClusteredData) {
  std::mt19937 rng(4);
  std::normal_distribution<float> g(0.0f, 1.0f);
  std::vector<Eigen::Vector3f> points;
  for (int i = 0; i < 2000; ++i) points.emplace_back(g(rng), g(rng), 0.3f * g(rng));
  for (int i = 0; i < 1000; ++i) points.emplace_back(50.0f + 0.01f * g(rng), 0.01f * g(rng), 0.01f * g(rng));
  expect_matches(points, 50);
  expect_matches(points, 20);
}

TEST(MeanNeighbourDistances, HandlesTiesAndDuplicates) {
  // A lattice (every distance repeats) with each point three times over, and a pile of 200
  // copies of one point: the k + 1 nearest include ties at the k-th distance.
  std::vector<Eigen::Vector3f> points;
  for (int x = 0; x < 12; ++x)
    for (int y = 0; y < 12; ++y)
      for (int copy = 0; copy < 3; ++copy) points.emplace_back(0.5f * x, 0.5f * y, 0.0f);
  for (int i = 0; i < 200; ++i) points.emplace_back(20.0f, 20.0f, 1.0f);
  expect_matches(points, 50);
  expect_matches(points, 7);
  const auto got = mean_neighbour_distances(points, 50);
  EXPECT_EQ(got.back(), 0.0);  // 199 copies: its 50 nearest are all at 0
}

TEST(MeanNeighbourDistances, FarApartCoordinatesWhoseSquaresOverflow) {
  // Squared distances of 1e20 m overflow float to infinity: no finite bound exists, and every
  // point's neighbours are all at infinity.
  std::vector<Eigen::Vector3f> points;
  for (int i = 0; i < 60; ++i) points.emplace_back(1e20f * static_cast<float>(i % 2 ? 1 : -1) * static_cast<float>(i + 1), 0.0f, 0.0f);
  const auto got = mean_neighbour_distances(points, 50);
  for (const double d : got) EXPECT_TRUE(std::isinf(d));
}

TEST(MeanNeighbourDistances, SmallClouds) {
  EXPECT_EQ(mean_neighbour_distances({{0, 0, 0}, {1, 0, 0}}, 2), (std::vector<double>{0.0, 0.0}));
  const std::vector<Eigen::Vector3f> three = {{0, 0, 0}, {3, 0, 0}, {0, 4, 0}};
  const auto got = mean_neighbour_distances(three, 2);
  EXPECT_DOUBLE_EQ(got[0], 3.5);
  EXPECT_DOUBLE_EQ(got[1], 4.0);
  EXPECT_DOUBLE_EQ(got[2], 4.5);
  expect_matches(lidar_like_scan(2, 3), 50);  // 104 points: four leaves, k + 1 = 51 spans two
}

}  // namespace
}  // namespace dynbench::octomap_method
