// A sparse set of voxels as bits: blocks of 32^3 voxels (4 KiB), found through an
// open-addressing hash of the block coordinates. Inside a block, each 64-bit word is a brick of
// 4 x 4 x 4 voxels (bit x + 4 y + 16 z) and the 8^3 bricks are in Morton order, so a cache line
// holds an 8^3 cube: a ray walking in any direction touches a new line every ~8 steps, not every
// step (the published UFOMap grid has the same layout, at 64^3 per block).
//
// What a set holds never depends on the order of insertion. Blocks are kept in creation order
// (which, for the union of several threads' sets, depends on which thread got which rays); no
// output depends on that order, only on which voxels are set.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <vector>

#include "voxel_key.hpp"

namespace dynbench::dufomap {

inline constexpr int kBlockBits = 5;                  // 32 voxels per block edge
inline constexpr std::int32_t kBlockEdge = 1 << kBlockBits;
inline constexpr int kBrickEdge = 4;                  // 4 voxels per brick edge: 64 bits
inline constexpr int kBricksPerEdge = kBlockEdge / kBrickEdge;  // 8
inline constexpr std::size_t kBlockWords = std::size_t{kBricksPerEdge} * kBricksPerEdge * kBricksPerEdge;

// Block coordinates packed into one word (21 bits per axis, offset so they are non-negative).
using BlockId = std::uint64_t;

inline BlockId block_id_of(std::int32_t bx, std::int32_t by, std::int32_t bz) {
  constexpr std::int64_t kOffset = std::int64_t{1} << 20;
  return (static_cast<std::uint64_t>(bx + kOffset) << 42) | (static_cast<std::uint64_t>(by + kOffset) << 21) |
         static_cast<std::uint64_t>(bz + kOffset);
}
inline BlockId block_id_of(const VoxelKey& k) {
  return block_id_of(k.x >> kBlockBits, k.y >> kBlockBits, k.z >> kBlockBits);
}
inline std::int32_t block_axis(BlockId id, int axis) {
  constexpr std::int64_t kOffset = std::int64_t{1} << 20;
  const int shift = axis == 0 ? 42 : (axis == 1 ? 21 : 0);
  return static_cast<std::int32_t>(static_cast<std::int64_t>((id >> shift) & 0x1fffff) - kOffset);
}

namespace detail {
// The Morton bits of a brick coordinate (0..7) on one axis: x at bits 0, 3, 6; y at 1, 4, 7;
// z at 2, 5, 8.
constexpr std::array<std::uint16_t, kBricksPerEdge> morton_axis(int axis) {
  std::array<std::uint16_t, kBricksPerEdge> spread{};
  for (int i = 0; i < kBricksPerEdge; ++i) {
    int bits = 0;
    for (int b = 0; b < 3; ++b) bits |= ((i >> b) & 1) << (3 * b + axis);
    spread[static_cast<std::size_t>(i)] = static_cast<std::uint16_t>(bits);
  }
  return spread;
}
inline constexpr std::array<std::uint16_t, kBricksPerEdge> kMorton[3] = {morton_axis(0), morton_axis(1), morton_axis(2)};
}  // namespace detail

// A voxel by its coordinates inside its block (0..31): its word and its bit in that word.
inline std::size_t word_of_local(std::int32_t lx, std::int32_t ly, std::int32_t lz) {
  return static_cast<std::size_t>(detail::kMorton[0][static_cast<std::size_t>(lx >> 2)] |
                                  detail::kMorton[1][static_cast<std::size_t>(ly >> 2)] |
                                  detail::kMorton[2][static_cast<std::size_t>(lz >> 2)]);
}
inline std::uint64_t bit_of_local(std::int32_t lx, std::int32_t ly, std::int32_t lz) {
  return std::uint64_t{1} << ((lx & 3) | ((ly & 3) << 2) | ((lz & 3) << 4));
}
inline std::size_t word_of(const VoxelKey& k) {
  constexpr std::int32_t m = kBlockEdge - 1;
  return word_of_local(k.x & m, k.y & m, k.z & m);
}
inline std::uint64_t bit_of(const VoxelKey& k) { return bit_of_local(k.x, k.y, k.z); }

// The brick coordinate (0..7) on `axis` of word `word` of a block.
inline std::int32_t brick_of_word(std::size_t word, int axis) {
  std::int32_t c = 0;
  for (int b = 0; b < 3; ++b) c |= static_cast<std::int32_t>((word >> (3 * b + axis)) & 1) << b;
  return c;
}

// Calls f(key) for every voxel of the set, block by block in creation order.
template <class Set, class F>
void for_each_voxel(const Set& set, F&& f) {
  for (std::size_t b = 0; b < set.block_count(); ++b) {
    const BlockId id = set.block_id(b);
    const std::int32_t x0 = block_axis(id, 0) * kBlockEdge, y0 = block_axis(id, 1) * kBlockEdge,
                       z0 = block_axis(id, 2) * kBlockEdge;
    const std::uint64_t* words = set.block(b);
    for (std::size_t w = 0; w < kBlockWords; ++w) {
      if (words[w] == 0) continue;
      const std::int32_t bx = x0 + 4 * brick_of_word(w, 0), by = y0 + 4 * brick_of_word(w, 1),
                         bz = z0 + 4 * brick_of_word(w, 2);
      for (std::uint64_t bits = words[w]; bits != 0; bits &= bits - 1) {
        const int i = __builtin_ctzll(bits);
        f(VoxelKey{bx + (i & 3), by + ((i >> 2) & 3), bz + (i >> 4)});
      }
    }
  }
}

class VoxelBits {
 public:
  VoxelBits();

  // Empties the set; the memory is kept for the next use.
  void clear();

  // The words of a block, or nullptr when the set holds nothing there.
  const std::uint64_t* find(BlockId id) const;
  std::uint64_t* find(BlockId id);
  // The words of a block, created (all zero) when missing. Pointers stay valid until clear().
  std::uint64_t* get(BlockId id);

  bool test(const VoxelKey& k) const {
    const std::uint64_t* words = find(block_id_of(k));
    return words != nullptr && (words[word_of(k)] & bit_of(k)) != 0;
  }
  void set(const VoxelKey& k) { get(block_id_of(k))[word_of(k)] |= bit_of(k); }

  // Adds every voxel of `other`.
  void merge(const VoxelBits& other);

  // Blocks in creation order.
  std::size_t block_count() const noexcept { return ids_.size(); }
  BlockId block_id(std::size_t i) const { return ids_[i]; }
  const std::uint64_t* block(std::size_t i) const { return words_of(i); }
  std::uint64_t* block(std::size_t i) { return words_of(i); }
  // The index of a block in creation order, or -1.
  std::ptrdiff_t index_of(BlockId id) const;

  std::size_t count() const;  // voxels in the set

 private:
  static constexpr std::size_t kChunkBlocks = 16;  // blocks are allocated in chunks: stable pointers

  std::uint64_t* words_of(std::size_t i) const {
    return chunks_[i / kChunkBlocks].get() + (i % kChunkBlocks) * kBlockWords;
  }
  std::size_t slot_of(BlockId id) const;
  void grow();

  std::vector<BlockId> table_keys_;        // kEmptySlot or a block id
  std::vector<std::uint32_t> table_index_;  // its index in ids_
  std::size_t mask_ = 0;
  std::vector<BlockId> ids_;
  std::vector<std::unique_ptr<std::uint64_t[]>> chunks_;
};

// Caches the block of the last voxel visited: a ray stays in one block for many steps.
class VoxelWriter {
 public:
  explicit VoxelWriter(VoxelBits& bits) : bits_(bits) {}
  void set(const VoxelKey& k) {
    const BlockId id = block_id_of(k);
    if (id != id_ || words_ == nullptr) {
      words_ = bits_.get(id);
      id_ = id;
    }
    words_[word_of(k)] |= bit_of(k);
  }

 private:
  VoxelBits& bits_;
  BlockId id_ = 0;
  std::uint64_t* words_ = nullptr;
};

}  // namespace dynbench::dufomap
