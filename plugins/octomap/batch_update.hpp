// One scan's update of an octomap::OcTree in one sorted pass.
//
// octomap's updateNode() walks from the root twice per voxel (search() for its early abort, then
// updateNodeRecurs), in whatever order the caller's KeySet iterates: random, cache-cold walks that
// were most of the published build's time. Here the scan's voxels are sorted in the tree's own
// depth-first (Morton) order and each walk starts from where it leaves the previous one, so a
// voxel costs about one level instead of 2 x 16. Each voxel gets exactly the update octomap's
// updateNode(key, log_odds, lazy_eval = true) gives it: the same early abort on clamped leaves
// and pruned nodes, the same expansion of pruned nodes, the same clamping.
#pragma once

#include <cstdint>
#include <vector>

#include <octomap/OcTree.h>

#include "flat_key_set.hpp"

namespace dynbench::octomap_method {

// The Morton code of a key: bit 3b + i is bit b of key[i], so that its 3-bit groups from the top
// are the child indices octomap's computeChildIdx() takes from the root down.
std::uint64_t morton_code(PackedKey key);
PackedKey key_of_morton(std::uint64_t code);

// Sorts the `count` values at `values` ascending (LSD radix sort on 16-bit digits), using the
// `count` values at `scratch` as working memory; returns where the sorted values are (`values`
// or `scratch`).
std::uint64_t* radix_sort(std::uint64_t* values, std::uint64_t* scratch, std::size_t count);

// A sorted range of updates, each (morton_code << 1) | occupied.
struct SortedRun {
  const std::uint64_t* begin;
  const std::uint64_t* end;
};

// What a voxel that is both on a ray and a ray's end in one scan gets.
enum class UpdateRule {
  // A miss, then a hit: the published benchmark applies its whole free KeySet with
  // updateNode(key, false), then its whole occupied KeySet with updateNode(key, true).
  miss_then_hit,
  // The hit only (octomap's computeUpdate drops such a voxel from the free set).
  hit_wins,
};

// Applies the updates of `runs`, merged, to `tree`: an entry that appears twice with the same
// flag (in one run or in several) counts once; a voxel with both flags is updated as `rule` says.
// Returns the number of distinct voxels updated as free and as occupied (a voxel updated both
// ways counts in both).
struct UpdateCounts {
  std::size_t free = 0, occupied = 0;
};
UpdateCounts apply_sorted_updates(octomap::OcTree& tree, std::vector<SortedRun> runs,
                                  UpdateRule rule = UpdateRule::miss_then_hit);

}  // namespace dynbench::octomap_method
