#include "batch_update.hpp"

#include <algorithm>
#include <array>

namespace dynbench::octomap_method {

namespace {

constexpr unsigned kDepth = 16;  // octomap's tree depth: 16-bit keys

// Spreads the 16 bits of `v` to every third bit.
std::uint64_t spread3(std::uint64_t v) {
  v &= 0xffff;
  v = (v | (v << 32)) & 0x001f00000000ffffull;
  v = (v | (v << 16)) & 0x001f0000ff0000ffull;
  v = (v | (v << 8)) & 0x100f00f00f00f00full;
  v = (v | (v << 4)) & 0x10c30c30c30c30c3ull;
  v = (v | (v << 2)) & 0x1249249249249249ull;
  return v;
}

std::uint64_t compact3(std::uint64_t v) {
  v &= 0x1249249249249249ull;
  v = (v | (v >> 2)) & 0x10c30c30c30c30c3ull;
  v = (v | (v >> 4)) & 0x100f00f00f00f00full;
  v = (v | (v >> 8)) & 0x001f0000ff0000ffull;
  v = (v | (v >> 16)) & 0x001f00000000ffffull;
  v = (v | (v >> 32)) & 0xffff;
  return v;
}

// How many levels from the root two Morton codes share.
unsigned common_levels(std::uint64_t a, std::uint64_t b) {
  const std::uint64_t x = a ^ b;
  if (x == 0) return kDepth;
  const unsigned highest = 63u - static_cast<unsigned>(__builtin_clzll(x));
  return kDepth - 1 - highest / 3;
}

}  // namespace

std::uint64_t morton_code(PackedKey key) {
  return spread3(key & 0xffff) | (spread3((key >> 16) & 0xffff) << 1) |
         (spread3((key >> 32) & 0xffff) << 2);
}

PackedKey key_of_morton(std::uint64_t code) {
  return compact3(code) | (compact3(code >> 1) << 16) | (compact3(code >> 2) << 32);
}

std::uint64_t* radix_sort(std::uint64_t* values, std::uint64_t* scratch, std::size_t count) {
  if (count < 2) return values;
  std::uint64_t all_or = 0, all_and = ~std::uint64_t{0};
  for (std::size_t i = 0; i < count; ++i) {
    all_or |= values[i];
    all_and &= values[i];
  }
  const std::uint64_t varying = all_or ^ all_and;  // digits where every value agrees need no pass
  std::vector<std::size_t> counts(1u << 16);
  for (unsigned shift = 0; shift < 64; shift += 16) {
    if (((varying >> shift) & 0xffff) == 0) continue;
    std::fill(counts.begin(), counts.end(), 0);
    for (std::size_t i = 0; i < count; ++i) ++counts[(values[i] >> shift) & 0xffff];
    std::size_t total = 0;
    for (std::size_t& c : counts) {
      const std::size_t here = c;
      c = total;
      total += here;
    }
    for (std::size_t i = 0; i < count; ++i) scratch[counts[(values[i] >> shift) & 0xffff]++] = values[i];
    std::swap(values, scratch);
  }
  return values;
}

namespace {

// The ascending merge of a few sorted runs (one per thread and kind of update: a linear scan
// of their heads beats a heap at this size).
class MergedRuns {
 public:
  explicit MergedRuns(std::vector<SortedRun> runs) : runs_(std::move(runs)) {
    runs_.erase(std::remove_if(runs_.begin(), runs_.end(), [](const SortedRun& r) { return r.begin == r.end; }),
                runs_.end());
    find_smallest();
  }

  bool empty() const { return runs_.empty(); }
  std::uint64_t peek() const { return *runs_[smallest_].begin; }
  std::uint64_t pop() {
    SortedRun& run = runs_[smallest_];
    const std::uint64_t value = *run.begin++;
    if (run.begin == run.end) runs_.erase(runs_.begin() + static_cast<std::ptrdiff_t>(smallest_));
    find_smallest();
    return value;
  }

 private:
  void find_smallest() {
    smallest_ = 0;
    for (std::size_t i = 1; i < runs_.size(); ++i) {
      if (*runs_[i].begin < *runs_[smallest_].begin) smallest_ = i;
    }
  }

  std::vector<SortedRun> runs_;
  std::size_t smallest_ = 0;
};

}  // namespace

UpdateCounts apply_sorted_updates(octomap::OcTree& tree, std::vector<SortedRun> runs, UpdateRule rule) {
  MergedRuns updates(std::move(runs));
  UpdateCounts counts;
  const float hit = tree.getProbHitLog(), miss = tree.getProbMissLog();
  const float clamp_min = tree.getClampingThresMinLog(), clamp_max = tree.getClampingThresMaxLog();
  const auto clamped_toward = [&](const octomap::OcTreeNode* node, float update) {
    const float value = node->getLogOdds();
    return (update >= 0 && value >= clamp_max) || (update <= 0 && value <= clamp_min);
  };

  // path[l]: the node at level l of the previous walk, valid for l <= path_depth.
  std::array<octomap::OcTreeNode*, kDepth + 1> path{};
  unsigned path_depth = 0;
  std::uint64_t previous = 0;
  bool have_path = false;

  // One updateNode(key, update): a walk from where the previous one left the tree.
  const auto update_voxel = [&](std::uint64_t code, float update) {
    if (tree.getRoot() == nullptr) {  // octomap creates the root itself
      tree.updateNode(octomap::OcTreeKey(unpack(key_of_morton(code))), update, true);
      have_path = false;
      return;
    }
    unsigned level = 0;
    if (have_path) {
      level = common_levels(previous, code);
      if (level > path_depth) level = path_depth;
    }
    path[0] = tree.getRoot();
    octomap::OcTreeNode* node = path[level];
    bool created = false;
    bool aborted = false;
    for (unsigned l = level; l < kDepth; ++l) {
      const unsigned child = static_cast<unsigned>((code >> (3 * (kDepth - 1 - l))) & 7);
      if (!tree.nodeChildExists(node, child)) {
        if (!tree.nodeHasChildren(node) && !created) {
          // A pruned node: octomap's search() stops here, and aborts when it is clamped already.
          if (clamped_toward(node, update)) {
            path_depth = l;
            aborted = true;
            break;
          }
          tree.expandNode(node);
          created = false;
        } else {
          tree.createNodeChild(node, child);
          created = true;
        }
      } else {
        created = false;
      }
      node = tree.getNodeChild(node, child);
      path[l + 1] = node;
    }
    if (!aborted) {
      path_depth = kDepth;
      // Clamped already: octomap's early abort (updating would clamp to the same value anyway).
      if (created || !clamped_toward(node, update)) tree.updateNodeLogOdds(node, update);
    }
    previous = code;
    have_path = true;
  };

  while (!updates.empty()) {
    // One voxel: the run of equal codes, with the flags its entries carry.
    const std::uint64_t code = updates.peek() >> 1;
    bool as_free = false, as_occupied = false;
    while (!updates.empty() && (updates.peek() >> 1) == code) {
      ((updates.pop() & 1) != 0 ? as_occupied : as_free) = true;
    }
    if (as_occupied && rule == UpdateRule::hit_wins) as_free = false;
    // The published order: every miss of the scan before every hit, so a voxel's miss first.
    if (as_free) {
      ++counts.free;
      update_voxel(code, miss);
    }
    if (as_occupied) {
      ++counts.occupied;
      update_voxel(code, hit);
    }
  }
  return counts;
}

}  // namespace dynbench::octomap_method
