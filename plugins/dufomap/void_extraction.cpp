#include "void_extraction.hpp"

#include <algorithm>
#include <cstddef>

namespace dynbench::dufomap {

namespace {

enum Side { kMinusX = 0, kPlusX, kMinusY, kPlusY, kMinusZ, kPlusZ };

// A row of block `block` of `rows` (kBlockWords per block), or 0 when there is no such block.
inline std::uint64_t row_or_zero(const std::uint64_t* rows, std::int64_t block, std::size_t row) {
  return block < 0 ? 0 : rows[static_cast<std::size_t>(block) * kBlockWords + row];
}

}  // namespace

void VoidExtractor::extract(const VoxelBits& misses, const VoxelBits& hits, int radius, VoxelBits& out,
                            int threads) {
  const int r = std::clamp(radius, 0, kMaxErosion);
  const std::int64_t blocks = static_cast<std::int64_t>(misses.block_count());
  const std::size_t words = static_cast<std::size_t>(blocks) * kBlockWords;
  first_.resize(words);
  second_.resize(words);
  neighbours_.resize(static_cast<std::size_t>(blocks) * 6);

  // The cube test is separable: eroding the rows along x, then along y, then along z gives
  // "all of the (2r+1)^3 cube is set". A block that `misses` lacks holds no set voxel, so it
  // reads as zero at every stage.
#pragma omp parallel num_threads(threads)
  {
#pragma omp for schedule(static)
    for (std::int64_t b = 0; b < blocks; ++b) {
      const BlockId id = misses.block_id(static_cast<std::size_t>(b));
      const std::int32_t bx = block_axis(id, 0), by = block_axis(id, 1), bz = block_axis(id, 2);
      std::int64_t* nb = &neighbours_[static_cast<std::size_t>(b) * 6];
      nb[kMinusX] = misses.index_of(block_id_of(bx - 1, by, bz));
      nb[kPlusX] = misses.index_of(block_id_of(bx + 1, by, bz));
      nb[kMinusY] = misses.index_of(block_id_of(bx, by - 1, bz));
      nb[kPlusY] = misses.index_of(block_id_of(bx, by + 1, bz));
      nb[kMinusZ] = misses.index_of(block_id_of(bx, by, bz - 1));
      nb[kPlusZ] = misses.index_of(block_id_of(bx, by, bz + 1));
    }

    // Along x: bit i is voxel x0 + i; x + d comes from the next block's low bits.
#pragma omp for schedule(static)
    for (std::int64_t b = 0; b < blocks; ++b) {
      const std::uint64_t* m = misses.block(static_cast<std::size_t>(b));
      const std::int64_t* nb = &neighbours_[static_cast<std::size_t>(b) * 6];
      const std::uint64_t* left = nb[kMinusX] < 0 ? nullptr : misses.block(static_cast<std::size_t>(nb[kMinusX]));
      const std::uint64_t* right = nb[kPlusX] < 0 ? nullptr : misses.block(static_cast<std::size_t>(nb[kPlusX]));
      std::uint64_t* x_eroded = &first_[static_cast<std::size_t>(b) * kBlockWords];
      for (std::size_t w = 0; w < kBlockWords; ++w) {
        const std::uint64_t row = m[w];
        const std::uint64_t lo = left ? left[w] : 0;
        const std::uint64_t hi = right ? right[w] : 0;
        std::uint64_t e = row;
        for (int d = 1; d <= r; ++d) {
          e &= (row >> d) | (hi << (64 - d));
          e &= (row << d) | (lo >> (64 - d));
        }
        x_eroded[w] = e;
      }
    }

    // Along y: row (y, z) of a block is word y + 16 z.
#pragma omp for schedule(static)
    for (std::int64_t b = 0; b < blocks; ++b) {
      const std::int64_t* nb = &neighbours_[static_cast<std::size_t>(b) * 6];
      const std::size_t base = static_cast<std::size_t>(b) * kBlockWords;
      for (int z = 0; z < kBlockRowsZ; ++z) {
        for (int y = 0; y < kBlockRowsY; ++y) {
          const std::size_t row = static_cast<std::size_t>(y + kBlockRowsY * z);
          std::uint64_t e = first_[base + row];
          for (int d = 1; d <= r && e != 0; ++d) {
            const int up = y + d, down = y - d;
            e &= up < kBlockRowsY ? first_[base + row + d]
                                  : row_or_zero(first_.data(), nb[kPlusY], static_cast<std::size_t>(up - kBlockRowsY + kBlockRowsY * z));
            e &= down >= 0 ? first_[base + row - d]
                           : row_or_zero(first_.data(), nb[kMinusY], static_cast<std::size_t>(down + kBlockRowsY + kBlockRowsY * z));
          }
          second_[base + row] = e;
        }
      }
    }

    // Along z, then the voxel itself: passed by a free ray and in no hit band.
#pragma omp for schedule(static)
    for (std::int64_t b = 0; b < blocks; ++b) {
      const std::int64_t* nb = &neighbours_[static_cast<std::size_t>(b) * 6];
      const std::size_t base = static_cast<std::size_t>(b) * kBlockWords;
      const std::uint64_t* hit_rows = hits.find(misses.block_id(static_cast<std::size_t>(b)));
      const std::uint64_t* miss_rows = misses.block(static_cast<std::size_t>(b));
      for (int z = 0; z < kBlockRowsZ; ++z) {
        for (int y = 0; y < kBlockRowsY; ++y) {
          const std::size_t row = static_cast<std::size_t>(y + kBlockRowsY * z);
          std::uint64_t e = second_[base + row];
          for (int d = 1; d <= r && e != 0; ++d) {
            const int up = z + d, down = z - d;
            e &= up < kBlockRowsZ ? second_[base + row + static_cast<std::size_t>(kBlockRowsY * d)]
                                  : row_or_zero(second_.data(), nb[kPlusZ], static_cast<std::size_t>(y + kBlockRowsY * (up - kBlockRowsZ)));
            e &= down >= 0 ? second_[base + row - static_cast<std::size_t>(kBlockRowsY * d)]
                           : row_or_zero(second_.data(), nb[kMinusZ], static_cast<std::size_t>(y + kBlockRowsY * (down + kBlockRowsZ)));
          }
          e &= miss_rows[row];
          if (hit_rows) e &= ~hit_rows[row];
          first_[base + row] = e;
        }
      }
    }
  }

  // Into `out`, in block order (out's blocks are created in an order fixed by the input).
  for (std::int64_t b = 0; b < blocks; ++b) {
    const std::uint64_t* v = &first_[static_cast<std::size_t>(b) * kBlockWords];
    if (std::none_of(v, v + kBlockWords, [](std::uint64_t w) { return w != 0; })) continue;
    std::uint64_t* to = out.get(misses.block_id(static_cast<std::size_t>(b)));
    for (std::size_t w = 0; w < kBlockWords; ++w) to[w] |= v[w];
  }
}

}  // namespace dynbench::dufomap
