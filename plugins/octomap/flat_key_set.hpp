// A set of octree keys for one scan's update: open addressing on 64-bit packed keys. It replaces
// octomap::KeySet (a std::unordered_set of OcTreeKey), whose node allocations and pointer chasing
// were most of the time the published build spent before touching the tree.
#pragma once

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <vector>

#include <octomap/OcTreeKey.h>

namespace dynbench::octomap_method {

using PackedKey = std::uint64_t;

inline PackedKey pack(const octomap::OcTreeKey& key) {
  return static_cast<PackedKey>(key[0]) | (static_cast<PackedKey>(key[1]) << 16) |
         (static_cast<PackedKey>(key[2]) << 32);
}

inline octomap::OcTreeKey unpack(PackedKey packed) {
  return octomap::OcTreeKey(static_cast<octomap::key_type>(packed & 0xffff),
                            static_cast<octomap::key_type>((packed >> 16) & 0xffff),
                            static_cast<octomap::key_type>((packed >> 32) & 0xffff));
}

inline std::uint64_t mix(PackedKey packed) { return packed * 0x9E3779B97F4A7C15ull; }

class FlatKeySet {
 public:
  // Never a packed key: those use only the low 48 bits.
  static constexpr PackedKey kEmpty = ~PackedKey{0};

  explicit FlatKeySet(std::size_t capacity = 4096) { reset_table(capacity); }

  std::size_t size() const noexcept { return size_; }

  // Inserts `key`; true when it was not there yet.
  bool insert(PackedKey key) {
    if ((size_ + 1) * 2 > slots_.size()) grow();
    return insert_unchecked(key);
  }

  bool contains(PackedKey key) const {
    std::size_t i = slot_of(key);
    while (true) {
      const PackedKey here = slots_[i];
      if (here == key) return true;
      if (here == kEmpty) return false;
      i = next(i);
    }
  }

  // Empties the set, keeping its capacity (the next scan is about as large).
  void clear() {
    if (size_ == 0) return;
    std::fill(slots_.begin(), slots_.end(), kEmpty);
    size_ = 0;
  }

  // Moves transform(key) of every key to the front of the table and returns how many. The table
  // has at least as many spare entries after them (its load is at most 1/2), which a sort of
  // them may use as scratch memory. The set holds garbage until clear().
  template <class Transform>
  std::size_t compact(Transform&& transform) {
    std::size_t count = 0;
    for (std::size_t i = 0; i < slots_.size(); ++i) {
      if (slots_[i] != kEmpty) slots_[count++] = transform(slots_[i]);
    }
    return count;
  }
  PackedKey* table() noexcept { return slots_.data(); }

 private:
  // The hash scaled to the table's size (Lemire's multiply-shift), so that the size need not be a
  // power of two: a scan's sets are the biggest transient memory, and rounding up to a power of
  // two would cost up to twice the room the keys need.
  std::size_t slot_of(PackedKey key) const {
    return static_cast<std::size_t>((static_cast<unsigned __int128>(mix(key)) * slots_.size()) >> 64);
  }
  std::size_t next(std::size_t i) const { return i + 1 == slots_.size() ? 0 : i + 1; }

  bool insert_unchecked(PackedKey key) {
    std::size_t i = slot_of(key);
    while (true) {
      const PackedKey here = slots_[i];
      if (here == key) return false;
      if (here == kEmpty) {
        slots_[i] = key;
        ++size_;
        return true;
      }
      i = next(i);
    }
  }

  void reset_table(std::size_t capacity) {
    slots_.assign(capacity, kEmpty);
    size_ = 0;
  }

  // To 2.5 times the keys: a load of 0.4 after growing, at most 1/2 before the next growth (the
  // sets keep their size from scan to scan, so they grow in the first scans only).
  void grow() {
    std::vector<PackedKey> old;
    old.swap(slots_);
    reset_table(std::max<std::size_t>(5 * (size_ + 1) / 2, 4096));
    for (const PackedKey key : old) {
      if (key != kEmpty) insert_unchecked(key);
    }
  }

  std::vector<PackedKey> slots_;
  std::size_t size_ = 0;
};

}  // namespace dynbench::octomap_method
