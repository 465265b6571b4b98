#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>

#include "outlier_filter.hpp"
#include "indices.hpp"

namespace dynbench::octomap_method {
namespace {

// PCL's definition (its float / double types), by brute force.
std::vector<std::uint8_t> reference(const std::vector<Eigen::Vector3f>& points, int k, double multiplier) {
  const std::size_t n = points.size();
  std::vector<float> mean(n);
  for (std::size_t i = 0; i < n; ++i) {
    std::vector<double> d;
    for (std::size_t j = 0; j < n; ++j) {
      if (j != i) d.push_back((points[i] - points[j]).cast<double>().norm());
    }
    std::partial_sort(d.begin(), d.begin() + k, d.end());
    double sum = 0;
    for (int j = 0; j < k; ++j) sum += d[j];
    mean[i] = static_cast<float>(sum / k);
  }
  double s = 0, sq = 0;
  for (const float m : mean) s += m, sq += m * m;
  const double mu = s / n, sigma = std::sqrt((sq - s * s / n) / (n - 1.0));
  std::vector<std::uint8_t> keep(n);
  for (std::size_t i = 0; i < n; ++i) keep[i] = mean[i] <= mu + multiplier * sigma;
  return keep;
}

TEST(StatisticalOutlierRemoval, DropsIsolatedPointsKeepsTheCluster) {
  std::vector<Eigen::Vector3f> points;
  for (int x = 0; x < 10; ++x)
    for (int y = 0; y < 10; ++y)
      for (int z = 0; z < 10; ++z) points.emplace_back(0.1f * x, 0.1f * y, 0.1f * z);
  const Eigen::Vector3f lonely[] = {{5, 0, 0}, {0, -6, 0}, {0, 0, 7}, {-5, -5, -5}, {9, 9, 9}};
  for (const auto& p : lonely) points.push_back(p);

  std::vector<std::uint8_t> keep(points.size(), 7);
  const std::size_t dropped = remove_statistical_outliers(points, all_indices(points.size()), {}, keep);
  EXPECT_EQ(dropped, 5u);
  for (std::size_t i = 0; i < 1000; ++i) ASSERT_EQ(keep[i], 1) << i;
  for (std::size_t i = 1000; i < points.size(); ++i) EXPECT_EQ(keep[i], 0) << i;
}

TEST(StatisticalOutlierRemoval, MatchesTheDefinitionOnRandomData) {
  std::mt19937 rng(2);
  std::normal_distribution<float> g(0, 1);
  std::vector<Eigen::Vector3f> points;
  for (int i = 0; i < 600; ++i) points.emplace_back(g(rng), g(rng), 0.3f * g(rng));
  for (const auto& [k, multiplier] : {std::pair{50, 1.0}, std::pair{8, 0.5}, std::pair{20, 2.0}, std::pair{1, 3.0}}) {
    std::vector<std::uint8_t> keep(points.size(), 0);
    const std::size_t dropped = remove_statistical_outliers(points, all_indices(points.size()), {k, multiplier}, keep);
    const auto expected = reference(points, k, multiplier);
    EXPECT_EQ(keep, expected) << "k " << k;
    EXPECT_EQ(dropped, static_cast<std::size_t>(std::count(expected.begin(), expected.end(), 0)));
    EXPECT_GT(dropped, 0u);
  }
}

TEST(StatisticalOutlierRemoval, OnlyTouchesTheCandidatesAndKeepsSmallClouds) {
  std::vector<Eigen::Vector3f> points = {{0, 0, 0}, {100, 0, 0}, {0.1f, 0, 0}};
  std::vector<std::uint8_t> keep(3, 9);
  EXPECT_EQ(remove_statistical_outliers(points, {0, 2}, {}, keep), 0u);  // 2 <= k: kept whole
  EXPECT_EQ(keep, (std::vector<std::uint8_t>{1, 9, 1}));
}

// The published w GF's settings: its 50 / 1.0 become k = 1 and 50 sigma. One far point among n
// is at most about sqrt(n) sigma out, so only a scan of thousands of points loses any: here the
// farthest, while a point 4 m off the cluster stays.
TEST(StatisticalOutlierRemoval, SwappedParametersAreThePublishedOnes) {
  const OutlierSettings published = swapped(OutlierSettings{50, 1.0});
  EXPECT_EQ(published.mean_k, 1);
  EXPECT_EQ(published.std_multiplier, 50.0);
  EXPECT_EQ(swapped(OutlierSettings{50, 0.5}).mean_k, 1);  // k is at least 1
  std::vector<Eigen::Vector3f> points;
  for (int x = 0; x < 20; ++x)
    for (int y = 0; y < 20; ++y)
      for (int z = 0; z < 10; ++z) points.emplace_back(0.1f * x, 0.1f * y, 0.1f * z);
  points.emplace_back(500.0f, 0.0f, 0.0f);  // 500 m from anything: beyond mean + 50 sigma
  points.emplace_back(6.0f, 0.0f, 0.0f);    // 4 m from the cluster: within it
  std::vector<std::uint8_t> keep(points.size(), 7);
  EXPECT_EQ(remove_statistical_outliers(points, all_indices(points.size()), published, keep), 1u);
  EXPECT_EQ(keep[4000], 0);
  EXPECT_EQ(keep[4001], 1);
  EXPECT_EQ(keep, reference(points, 1, 50.0));
}

}  // namespace
}  // namespace dynbench::octomap_method
