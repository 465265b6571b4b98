#include "voxel_bits.hpp"

#include <algorithm>
#include <bitset>
#include <cstring>
#include <limits>

namespace dynbench::dufomap {

namespace {

constexpr BlockId kEmptySlot = std::numeric_limits<BlockId>::max();  // no block id has all bits set
constexpr std::size_t kInitialSlots = 1024;

std::size_t mix(BlockId id) {
  id ^= id >> 33;
  id *= 0xff51afd7ed558ccdULL;
  id ^= id >> 33;
  id *= 0xc4ceb9fe1a85ec53ULL;
  id ^= id >> 33;
  return static_cast<std::size_t>(id);
}

}  // namespace

VoxelBits::VoxelBits() : table_keys_(kInitialSlots, kEmptySlot), table_index_(kInitialSlots, 0), mask_(kInitialSlots - 1) {}

void VoxelBits::clear() {
  std::fill(table_keys_.begin(), table_keys_.end(), kEmptySlot);
  ids_.clear();
}

std::size_t VoxelBits::slot_of(BlockId id) const {
  std::size_t slot = mix(id) & mask_;
  while (table_keys_[slot] != kEmptySlot && table_keys_[slot] != id) slot = (slot + 1) & mask_;
  return slot;
}

const std::uint64_t* VoxelBits::find(BlockId id) const {
  const std::size_t slot = slot_of(id);
  return table_keys_[slot] == kEmptySlot ? nullptr : words_of(table_index_[slot]);
}

std::uint64_t* VoxelBits::find(BlockId id) {
  const std::size_t slot = slot_of(id);
  return table_keys_[slot] == kEmptySlot ? nullptr : words_of(table_index_[slot]);
}

std::ptrdiff_t VoxelBits::index_of(BlockId id) const {
  const std::size_t slot = slot_of(id);
  return table_keys_[slot] == kEmptySlot ? -1 : static_cast<std::ptrdiff_t>(table_index_[slot]);
}

void VoxelBits::grow() {
  const std::size_t slots = table_keys_.size() * 2;
  table_keys_.assign(slots, kEmptySlot);
  table_index_.assign(slots, 0);
  mask_ = slots - 1;
  for (std::size_t i = 0; i < ids_.size(); ++i) {
    const std::size_t slot = slot_of(ids_[i]);
    table_keys_[slot] = ids_[i];
    table_index_[slot] = static_cast<std::uint32_t>(i);
  }
}

std::uint64_t* VoxelBits::get(BlockId id) {
  std::size_t slot = slot_of(id);
  if (table_keys_[slot] != kEmptySlot) return words_of(table_index_[slot]);
  // At most half full: short probes.
  if (2 * (ids_.size() + 1) > table_keys_.size()) {
    grow();
    slot = slot_of(id);
  }
  const std::size_t index = ids_.size();
  if (index / kChunkBlocks >= chunks_.size()) {
    chunks_.push_back(std::make_unique<std::uint64_t[]>(kChunkBlocks * kBlockWords));
  }
  ids_.push_back(id);
  table_keys_[slot] = id;
  table_index_[slot] = static_cast<std::uint32_t>(index);
  std::uint64_t* words = words_of(index);
  std::memset(words, 0, kBlockWords * sizeof(std::uint64_t));
  return words;
}

void VoxelBits::merge(const VoxelBits& other) {
  for (std::size_t i = 0; i < other.block_count(); ++i) {
    const std::uint64_t* from = other.block(i);
    std::uint64_t* to = get(other.block_id(i));
    for (std::size_t w = 0; w < kBlockWords; ++w) to[w] |= from[w];
  }
}

std::size_t VoxelBits::count() const {
  std::size_t n = 0;
  for (std::size_t i = 0; i < ids_.size(); ++i) {
    const std::uint64_t* words = words_of(i);
    for (std::size_t w = 0; w < kBlockWords; ++w) n += std::bitset<64>(words[w]).count();
  }
  return n;
}

}  // namespace dynbench::dufomap
