// Test helper shared by the octomap plugin's unit tests.
#pragma once

#include <cstdint>
#include <numeric>
#include <vector>

namespace dynbench::octomap_method {

// 0, 1, ..., n - 1: every point of a cloud as a candidate.
inline std::vector<std::uint32_t> all_indices(std::size_t n) {
  std::vector<std::uint32_t> indices(n);
  std::iota(indices.begin(), indices.end(), 0u);
  return indices;
}

}  // namespace dynbench::octomap_method
