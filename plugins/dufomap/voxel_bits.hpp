// A sparse set of voxels as bits: blocks of 64 x 16 x 16 voxels (2 KiB), each a 16 x 16 grid of
// 64-bit rows along x, found through an open-addressing hash of the block coordinates.
//
// Rows along x make the erosion separable into shifts and ANDs (void_extraction.cpp). What a set
// holds never depends on the order of insertion, and no result iterates the hash table: blocks
// are kept in creation order, which only the input order decides.
#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>
#include <vector>

#include "voxel_key.hpp"

namespace dynbench::dufomap {

inline constexpr int kBlockBitsX = 6;  // 64 voxels: one row word
inline constexpr int kBlockBitsY = 4;  // 16 rows
inline constexpr int kBlockBitsZ = 4;  // 16 rows
inline constexpr int kBlockRowsY = 1 << kBlockBitsY;
inline constexpr int kBlockRowsZ = 1 << kBlockBitsZ;
inline constexpr std::size_t kBlockWords = std::size_t{kBlockRowsY} * kBlockRowsZ;

// Block coordinates packed into one word (21 bits per axis, offset so they are non-negative).
using BlockId = std::uint64_t;

inline BlockId block_id_of(std::int32_t bx, std::int32_t by, std::int32_t bz) {
  constexpr std::int64_t kOffset = std::int64_t{1} << 20;
  return (static_cast<std::uint64_t>(bx + kOffset) << 42) | (static_cast<std::uint64_t>(by + kOffset) << 21) |
         static_cast<std::uint64_t>(bz + kOffset);
}
inline BlockId block_id_of(const VoxelKey& k) {
  return block_id_of(k.x >> kBlockBitsX, k.y >> kBlockBitsY, k.z >> kBlockBitsZ);
}
inline std::int32_t block_axis(BlockId id, int axis) {
  constexpr std::int64_t kOffset = std::int64_t{1} << 20;
  const int shift = axis == 0 ? 42 : (axis == 1 ? 21 : 0);
  return static_cast<std::int32_t>(static_cast<std::int64_t>((id >> shift) & 0x1fffff) - kOffset);
}
// The row of `k` inside its block, and its bit in that row.
inline std::size_t row_of(const VoxelKey& k) {
  return static_cast<std::size_t>(k.y & (kBlockRowsY - 1)) +
         kBlockRowsY * static_cast<std::size_t>(k.z & (kBlockRowsZ - 1));
}
inline std::uint64_t bit_of(const VoxelKey& k) { return std::uint64_t{1} << (k.x & 63); }

class VoxelBits {
 public:
  VoxelBits();

  // Empties the set; the memory is kept for the next use.
  void clear();

  // The rows of a block, or nullptr when the set holds nothing there.
  const std::uint64_t* find(BlockId id) const;
  std::uint64_t* find(BlockId id);
  // The rows of a block, created (all zero) when missing. Pointers stay valid until clear().
  std::uint64_t* get(BlockId id);

  bool test(const VoxelKey& k) const {
    const std::uint64_t* rows = find(block_id_of(k));
    return rows != nullptr && (rows[row_of(k)] & bit_of(k)) != 0;
  }
  void set(const VoxelKey& k) { get(block_id_of(k))[row_of(k)] |= bit_of(k); }

  // Adds every voxel of `other`.
  void merge(const VoxelBits& other);

  // Blocks in creation order.
  std::size_t block_count() const noexcept { return ids_.size(); }
  BlockId block_id(std::size_t i) const { return ids_[i]; }
  const std::uint64_t* block(std::size_t i) const { return rows_of(i); }
  std::uint64_t* block(std::size_t i) { return rows_of(i); }
  // The index of a block in creation order, or -1.
  std::ptrdiff_t index_of(BlockId id) const;

  std::size_t count() const;  // voxels in the set
  std::size_t memory_bytes() const noexcept;

 private:
  static constexpr std::size_t kChunkBlocks = 64;  // blocks are allocated in chunks: stable pointers

  std::uint64_t* rows_of(std::size_t i) const {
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
    if (id != id_ || rows_ == nullptr) {
      rows_ = bits_.get(id);
      id_ = id;
    }
    rows_[row_of(k)] |= bit_of(k);
  }

 private:
  VoxelBits& bits_;
  BlockId id_ = 0;
  std::uint64_t* rows_ = nullptr;
};

class VoxelReader {
 public:
  explicit VoxelReader(const VoxelBits& bits) : bits_(bits) {}
  bool test(const VoxelKey& k) {
    const BlockId id = block_id_of(k);
    if (id != id_ || !valid_) {
      rows_ = bits_.find(id);
      id_ = id;
      valid_ = true;
    }
    return rows_ != nullptr && (rows_[row_of(k)] & bit_of(k)) != 0;
  }

 private:
  const VoxelBits& bits_;
  BlockId id_ = 0;
  const std::uint64_t* rows_ = nullptr;
  bool valid_ = false;
};

}  // namespace dynbench::dufomap
