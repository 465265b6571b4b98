#include "void_extraction.hpp"

#include <algorithm>
#include <array>
#include <cstddef>
#include <cstring>

#include "parallel.hpp"

namespace dynbench::dufomap {

namespace {

// Bit p of a brick word is voxel (p & 3, (p >> 2) & 3, p >> 4): one voxel along axis a moves
// the bit by kStride[a].
constexpr int kStride[3] = {1, 4, 16};

struct Tables {
  // The word of the brick next to word w along an axis (+1, -1), wrapping inside the block, and
  // whether it is in the next block instead.
  std::array<std::array<std::uint16_t, kBlockWords>, 3> next, prev;
  std::array<std::array<bool, kBlockWords>, 3> next_crosses, prev_crosses;
  // Per axis and distance d (1..4): bits whose coordinate c has c + d inside the brick (c < 4 - d),
  // and bits whose c - d is inside (c >= d).
  std::array<std::array<std::uint64_t, 5>, 3> fits_up, fits_down;

  Tables() {
    for (std::size_t w = 0; w < kBlockWords; ++w) {
      std::int32_t c[3];
      for (int a = 0; a < 3; ++a) c[a] = brick_of_word(w, a);
      for (int a = 0; a < 3; ++a) {
        std::int32_t up[3] = {c[0], c[1], c[2]}, down[3] = {c[0], c[1], c[2]};
        up[a] = (c[a] + 1) % kBricksPerEdge;
        down[a] = (c[a] + kBricksPerEdge - 1) % kBricksPerEdge;
        next[a][w] = static_cast<std::uint16_t>(word_of_local(4 * up[0], 4 * up[1], 4 * up[2]));
        prev[a][w] = static_cast<std::uint16_t>(word_of_local(4 * down[0], 4 * down[1], 4 * down[2]));
        next_crosses[a][w] = c[a] == kBricksPerEdge - 1;
        prev_crosses[a][w] = c[a] == 0;
      }
    }
    for (int a = 0; a < 3; ++a) {
      for (int d = 0; d <= 4; ++d) {
        std::uint64_t up = 0, down = 0;
        for (int p = 0; p < 64; ++p) {
          const int coord = (p / kStride[a]) & 3;
          if (coord < 4 - d) up |= std::uint64_t{1} << p;
          if (coord >= d) down |= std::uint64_t{1} << p;
        }
        fits_up[a][static_cast<std::size_t>(d)] = up;
        fits_down[a][static_cast<std::size_t>(d)] = down;
      }
    }
  }
};

const Tables& tables() {
  static const Tables t;
  return t;
}

enum Side { kMinus = 0, kPlus = 1 };

// dst = src eroded by r voxels along `axis` (a voxel stays iff it and its r neighbours on either
// side along the axis are set). Blocks missing from the set read as empty.
void erode_axis(const std::vector<std::uint64_t>& src, std::vector<std::uint64_t>& dst,
                const std::vector<std::int64_t>& neighbours, std::int64_t blocks, int axis, int r, int threads) {
  const Tables& t = tables();
  const int s = kStride[axis];
  parallel_chunks(threads, static_cast<std::size_t>(blocks), 64, [&](int, std::size_t first, std::size_t last) {
  for (std::int64_t b = static_cast<std::int64_t>(first); b < static_cast<std::int64_t>(last); ++b) {
    const std::size_t base = static_cast<std::size_t>(b) * kBlockWords;
    const std::int64_t plus_block = neighbours[static_cast<std::size_t>(b) * 6 + 2 * axis + kPlus];
    const std::int64_t minus_block = neighbours[static_cast<std::size_t>(b) * 6 + 2 * axis + kMinus];
    for (std::size_t w = 0; w < kBlockWords; ++w) {
      const std::uint64_t v = src[base + w];
      if (v == 0) {
        dst[base + w] = 0;
        continue;
      }
      const std::size_t nw = t.next[axis][w], pw = t.prev[axis][w];
      const std::uint64_t up_word = !t.next_crosses[axis][w] ? src[base + nw]
                                    : plus_block < 0 ? 0
                                                     : src[static_cast<std::size_t>(plus_block) * kBlockWords + nw];
      const std::uint64_t down_word = !t.prev_crosses[axis][w] ? src[base + pw]
                                      : minus_block < 0 ? 0
                                                        : src[static_cast<std::size_t>(minus_block) * kBlockWords + pw];
      std::uint64_t e = v;
      for (int d = 1; d <= r; ++d) {
        const auto dd = static_cast<std::size_t>(d);
        const std::uint64_t up = (d < 4 ? (v >> (d * s)) & t.fits_up[axis][dd] : 0) |
                                 ((up_word << ((4 - d) * s)) & ~t.fits_up[axis][dd]);
        const std::uint64_t down = (d < 4 ? (v << (d * s)) & t.fits_down[axis][dd] : 0) |
                                   ((down_word >> ((4 - d) * s)) & ~t.fits_down[axis][dd]);
        e &= up & down;
      }
      dst[base + w] = e;
    }
  }
  });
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

  parallel_chunks(threads, static_cast<std::size_t>(blocks), 64, [&](int, std::size_t first, std::size_t last) {
  for (std::int64_t b = static_cast<std::int64_t>(first); b < static_cast<std::int64_t>(last); ++b) {
    const BlockId id = misses.block_id(static_cast<std::size_t>(b));
    const std::int32_t c[3] = {block_axis(id, 0), block_axis(id, 1), block_axis(id, 2)};
    std::int64_t* nb = &neighbours_[static_cast<std::size_t>(b) * 6];
    for (int a = 0; a < 3; ++a) {
      std::int32_t lo[3] = {c[0], c[1], c[2]}, hi[3] = {c[0], c[1], c[2]};
      --lo[a];
      ++hi[a];
      nb[2 * a + kMinus] = misses.index_of(block_id_of(lo[0], lo[1], lo[2]));
      nb[2 * a + kPlus] = misses.index_of(block_id_of(hi[0], hi[1], hi[2]));
    }
    std::memcpy(&first_[static_cast<std::size_t>(b) * kBlockWords], misses.block(static_cast<std::size_t>(b)),
                kBlockWords * sizeof(std::uint64_t));
  }
  });

  // The cube test is separable: eroding along x, then y, then z leaves exactly the voxels whose
  // whole (2r+1)^3 cube is set.
  if (r > 0) {
    erode_axis(first_, second_, neighbours_, blocks, 0, r, threads);
    erode_axis(second_, first_, neighbours_, blocks, 1, r, threads);
    erode_axis(first_, second_, neighbours_, blocks, 2, r, threads);
    first_.swap(second_);
  }

  // The voxel itself: passed by a free ray and in no hit band.
  for (std::int64_t b = 0; b < blocks; ++b) {
    const std::size_t base = static_cast<std::size_t>(b) * kBlockWords;
    const std::uint64_t* hit_words = hits.find(misses.block_id(static_cast<std::size_t>(b)));
    const std::uint64_t* miss_words = misses.block(static_cast<std::size_t>(b));
    bool any = false;
    for (std::size_t w = 0; w < kBlockWords; ++w) {
      std::uint64_t v = first_[base + w] & miss_words[w];
      if (hit_words) v &= ~hit_words[w];
      first_[base + w] = v;
      any = any || v != 0;
    }
    if (!any) continue;
    std::uint64_t* to = out.get(misses.block_id(static_cast<std::size_t>(b)));
    for (std::size_t w = 0; w < kBlockWords; ++w) to[w] |= first_[base + w];
  }
}

}  // namespace dynbench::dufomap
