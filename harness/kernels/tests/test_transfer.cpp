// The compiled transfer against an all-pairs reference of the same float32 rule.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <random>
#include <vector>

#include "transfer.hpp"

namespace dynbench::kernels {
namespace {

std::vector<std::uint8_t> all_pairs(const std::vector<float>& gt, const std::vector<float>& out, float threshold) {
  std::vector<std::uint8_t> removed(gt.size() / 3, 1);
  for (std::size_t i = 0; i < gt.size() / 3; ++i) {
    for (std::size_t j = 0; j < out.size() / 3; ++j) {
      if (within(&gt[3 * i], &out[3 * j], threshold)) {
        removed[i] = 0;
        break;
      }
    }
  }
  return removed;
}

std::vector<std::uint8_t> compiled(const std::vector<float>& gt, const std::vector<float>& out, float threshold,
                                   unsigned threads = 1, std::size_t query_slab = kDefaultQuerySlab) {
  std::vector<std::uint8_t> removed(gt.size() / 3, 7);
  removed_by_cleaned_map({gt.data(), gt.size() / 3}, {out.data(), out.size() / 3}, threshold, removed.data(), threads,
                         query_slab);
  return removed;
}

TEST(Transfer, ThresholdIsInclusiveAndTheNextFloatUpIsRemoved) {
  const float t = 0.05f;
  const float above = std::nextafter(t, 1.0f);
  const std::vector<float> gt = {0, 0, 0, 10, 0, 0, 20, 0, 0, 0, 20, 0};
  const std::vector<float> out = {t, 0, 0, 10, above, 0, 20, 0, -t, 0, 20, above};
  EXPECT_EQ(compiled(gt, out, t), (std::vector<std::uint8_t>{0, 1, 0, 1}));
}

TEST(Transfer, EmptyCloudsAndNonFinitePoints) {
  const float nan = std::nanf("");
  const float inf = INFINITY;
  const std::vector<float> gt = {0, 0, 0, nan, 0, 0, 1, 1, 1};
  EXPECT_EQ(compiled(gt, {}, 0.05f), (std::vector<std::uint8_t>{1, 1, 1}));
  EXPECT_TRUE(compiled({}, gt, 0.05f).empty());
  // A NaN or infinite output point keeps nothing; a NaN ground-truth point is never kept.
  const std::vector<float> out = {0, 0, 0, nan, 0, 0, 1, inf, 1};
  EXPECT_EQ(compiled(gt, out, 0.05f), (std::vector<std::uint8_t>{0, 1, 1}));
  EXPECT_EQ(compiled(gt, {nan, nan, nan}, 0.05f), (std::vector<std::uint8_t>{1, 1, 1}));
}

TEST(Transfer, PointsOnCellBordersAndFarApartAgreeWithAllPairs) {
  // Coordinates on multiples of the grid's cells and far apart (a coarse grid), and a zero
  // threshold (only equal points are kept).
  std::vector<float> gt, out;
  for (int i = 0; i < 40; ++i) {
    const float x = 0.1f * float(i);
    gt.insert(gt.end(), {x, 0.1f * float(i % 7), -0.1f * float(i % 3)});
    out.insert(out.end(), {x + 0.05f, 0.1f * float(i % 7), -0.1f * float(i % 3)});
    out.insert(out.end(), {x, 0.1f * float(i % 7) + 0.0500001f, -0.1f * float(i % 3)});
  }
  gt.insert(gt.end(), {1e6f, -1e6f, 3e5f});
  out.insert(out.end(), {1e6f, -1e6f, 3e5f});
  for (float t : {0.0f, 0.05f, 0.1f, 0.2f}) {
    EXPECT_EQ(compiled(gt, out, t), all_pairs(gt, out, t)) << "threshold " << t;
  }
}

TEST(Transfer, RandomCloudsWithPointsOnTheShellAgreeWithAllPairsOnAnyThreadCount) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<float> unit(0.0f, 1.0f);
  std::normal_distribution<float> normal(0.0f, 1.0f);
  std::vector<float> gt, out;
  for (int i = 0; i < 20000; ++i) gt.insert(gt.end(), {100 + 5 * unit(rng), -50 + 5 * unit(rng), 2 + 2 * unit(rng)});
  for (int i = 0; i < 20000; i += 2) {
    float v[3] = {normal(rng), normal(rng), normal(rng)};
    const float norm = std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
    const float radius = 0.05f + float(int(rng() % 7) - 3) * 3e-9f;
    for (int a = 0; a < 3; ++a) out.push_back(gt[3 * i + a] + v[a] / norm * radius);
  }
  const auto expected = all_pairs(gt, out, 0.05f);
  std::size_t removed = 0;
  for (auto r : expected) removed += r;
  ASSERT_GT(removed, 0u);
  ASSERT_LT(removed, expected.size());
  EXPECT_EQ(compiled(gt, out, 0.05f, 1), expected);
  EXPECT_EQ(compiled(gt, out, 0.05f, 2), expected);
  EXPECT_EQ(compiled(gt, out, 0.05f, 5), expected);
  // The ground truth sorted and joined a slab of rows at a time, slabs of any size.
  EXPECT_EQ(compiled(gt, out, 0.05f, 2, 4096), expected);
  EXPECT_EQ(compiled(gt, out, 0.05f, 1, 999), expected);
}

TEST(Transfer, ManyPointsAgainstFewOutputPointsAgreeWithAllPairs) {
  // More than 64 points per output cell: the points look their cells up instead of being sorted.
  std::mt19937 rng(5);
  std::uniform_real_distribution<float> unit(0.0f, 1.0f);
  std::vector<float> gt, out;
  for (int i = 0; i < 30000; ++i) gt.insert(gt.end(), {3 * unit(rng), 3 * unit(rng), unit(rng)});
  for (int i = 0; i < 300; i += 3) {
    out.insert(out.end(), {gt[3 * i], gt[3 * i + 1], gt[3 * i + 2]});              // an equal point
    out.insert(out.end(), {gt[3 * i + 3] + 0.05f, gt[3 * i + 4], gt[3 * i + 5]});  // one on the shell
  }
  for (float t : {0.0f, 0.05f, 0.3f}) {
    const auto expected = all_pairs(gt, out, t);
    EXPECT_EQ(compiled(gt, out, t, 1), expected) << "threshold " << t;
    EXPECT_EQ(compiled(gt, out, t, 3), expected) << "threshold " << t;
    // And the other way round: a few points against a whole map (the map is filtered first).
    const auto reverse = all_pairs(out, gt, t);
    EXPECT_EQ(compiled(out, gt, t, 1), reverse) << "threshold " << t;
    EXPECT_EQ(compiled(out, gt, t, 2), reverse) << "threshold " << t;
  }
}

}  // namespace
}  // namespace dynbench::kernels
