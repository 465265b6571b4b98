#include <gtest/gtest.h>

#include <algorithm>
#include <cstring>
#include <random>
#include <vector>

#include "float_kernels.hpp"

namespace dynbench::octomap_method::float_kernels {
namespace {

// Each build, by name: the portable one always, the AVX2 one where the CPU has it.
std::vector<std::pair<const char*, const Kernels*>> builds() {
  std::vector<std::pair<const char*, const Kernels*>> all = {{"portable", &portable()}};
  if (avx2()) all.emplace_back("avx2", avx2());
  return all;
}

bool same_bits(const std::vector<float>& a, const std::vector<float>& b) {
  return a.size() == b.size() && std::memcmp(a.data(), b.data(), a.size() * sizeof(float)) == 0;
}

// Lengths around the 8-lane width and a leaf's 32 points, and one long run.
const std::size_t kLengths[] = {0, 1, 3, 7, 8, 9, 15, 16, 17, 31, 32, 33, 200};

TEST(FloatKernels, AppendDistancesBelowKeepsOrderAndMatchesTheFormula) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> coordinate(-3.0f, 3.0f);
  for (const std::size_t n : kLengths) {
    std::vector<float> xs(n), ys(n), zs(n);
    for (std::size_t i = 0; i < n; ++i) xs[i] = coordinate(rng), ys[i] = coordinate(rng), zs[i] = coordinate(rng);
    const float q[3] = {0.25f, -0.5f, 1.0f};
    const float bound = 6.0f;
    std::vector<float> expected;
    for (std::size_t i = 0; i < n; ++i) {
      const float dx = q[0] - xs[i], dy = q[1] - ys[i], dz = q[2] - zs[i];
      float r = dx * dx;
      r += dy * dy;
      r += dz * dz;
      if (r < bound) expected.push_back(r);
    }
    if (n == 200) {
      ASSERT_GT(expected.size(), 20u);
    }
    for (const auto& [name, kernels] : builds()) {
      std::vector<float> out(n + kOutSlack, -1.0f);
      out.resize(kernels->append_distances_below(xs.data(), ys.data(), zs.data(), n, q, bound, out.data()));
      EXPECT_TRUE(same_bits(out, expected)) << name << ", n " << n;
    }
  }
}

TEST(FloatKernels, AppendInRangeAndCountBelowEach) {
  std::mt19937 rng(8);
  std::uniform_real_distribution<float> value(0.0f, 2.0f);
  const float limits[8] = {0.1f, 0.5f, 0.9f, 1.0f, 1.0f, 1.5f, 1.99f, 3.0f};
  for (const std::size_t n : kLengths) {
    std::vector<float> in(n);
    for (float& v : in) v = value(rng);
    if (n > 4) in[2] = in[3] = 1.0f;  // values at a limit: [lower, upper) takes the lower end only
    std::vector<float> in_range;
    for (const float v : in) {
      if (v >= 0.5f && v < 1.0f) in_range.push_back(v);
    }
    std::uint32_t expected_counts[8] = {};
    for (const float v : in) {
      for (int s = 0; s < 8; ++s) expected_counts[s] += v < limits[s];
    }
    for (const auto& [name, kernels] : builds()) {
      std::vector<float> out(n + kOutSlack);
      out.resize(kernels->append_in_range(in.data(), n, 0.5f, 1.0f, out.data()));
      EXPECT_TRUE(same_bits(out, in_range)) << name << ", n " << n;
      std::uint32_t counts[8];
      kernels->count_below_each(in.data(), n, limits, counts);
      for (int s = 0; s < 8; ++s) EXPECT_EQ(counts[s], expected_counts[s]) << name << ", n " << n << ", limit " << s;
    }
  }
}

TEST(FloatKernels, BoxDistances) {
  std::mt19937 rng(9);
  std::uniform_real_distribution<float> corner(-2.0f, 2.0f), size(0.0f, 1.0f);
  const float q[3] = {0.1f, 0.2f, -0.3f};
  for (const std::size_t n : kLengths) {
    std::vector<float> lo[3], hi[3];
    std::vector<float> expected(n);
    for (std::size_t i = 0; i < n; ++i) {
      float r = 0.0f;
      for (int d = 0; d < 3; ++d) {
        // Every third box holds the query along this axis (gap 0).
        const float low = i % 3 == 0 ? q[d] - size(rng) : corner(rng);
        lo[d].push_back(low);
        hi[d].push_back(low + size(rng));
        const float gap = std::max({lo[d][i] - q[d], q[d] - hi[d][i], 0.0f});
        r += gap * gap;
      }
      expected[i] = r;
    }
    const BoxArrays boxes{{lo[0].data(), lo[1].data(), lo[2].data()}, {hi[0].data(), hi[1].data(), hi[2].data()}};
    for (const auto& [name, kernels] : builds()) {
      std::vector<float> out(n + 1, -1.0f);
      kernels->box_distances(boxes, n, q, out.data());
      EXPECT_EQ(out[n], -1.0f) << name << ": wrote past the end";
      out.resize(n);
      EXPECT_TRUE(same_bits(out, expected)) << name << ", n " << n;
    }
  }
}

TEST(FloatKernels, TheBestBuildIsAvx2WhereTheCpuHasIt) {
  EXPECT_EQ(&best(), avx2() ? avx2() : &portable());
#if defined(__x86_64__)
  if (__builtin_cpu_supports("avx2") && __builtin_cpu_supports("popcnt")) {
    EXPECT_NE(avx2(), nullptr);
  }
#endif
}

}  // namespace
}  // namespace dynbench::octomap_method::float_kernels
