// DUFOMap's void regions of one scan (UFOMap dufomap fork, integration/misses.hpp and the
// generator of misses/1.hpp): a voxel is void when a free ray passed it, it is not in any hit
// band, and every voxel of the (2r+1)^3 cube around it was passed by a free ray too (the erosion
// by d_p = r voxels that models localisation error). The published code unrolls r = 0..4 and
// uses 4 for anything larger; so does this.
#pragma once

#include <cstdint>
#include <vector>

#include "voxel_bits.hpp"

namespace dynbench::dufomap {

inline constexpr int kMaxErosion = 4;

class VoidExtractor {
 public:
  // Adds the void voxels of (misses, hits) to `out`. `threads` only splits the work.
  void extract(const VoxelBits& misses, const VoxelBits& hits, int radius, VoxelBits& out, int threads);

 private:
  // Scratch rows, one block of kBlockWords per block of `misses`, in its block order.
  std::vector<std::uint64_t> first_, second_;
  std::vector<std::int64_t> neighbours_;  // 6 per block: -x, +x, -y, +y, -z, +z (or -1)
};

}  // namespace dynbench::dufomap
