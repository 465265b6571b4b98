#include <gtest/gtest.h>

#include <algorithm>
#include <random>
#include <utility>

#include "batch_update.hpp"

namespace dynbench::octomap_method {
namespace {

TEST(MortonCode, RoundTripsAndFollowsOctomapsChildOrder) {
  std::mt19937_64 rng(1);
  for (int i = 0; i < 1000; ++i) {
    const octomap::OcTreeKey key(rng() & 0xffff, rng() & 0xffff, rng() & 0xffff);
    const std::uint64_t code = morton_code(pack(key));
    EXPECT_EQ(key_of_morton(code), pack(key));
    for (unsigned level = 0; level < 16; ++level) {
      ASSERT_EQ((code >> (3 * (15 - level))) & 7, octomap::computeChildIdx(key, 15 - level));
    }
  }
}

TEST(RadixSort, SortsLikeStdSort) {
  std::mt19937_64 rng(2);
  std::vector<std::uint64_t> values(100000), scratch(values.size());
  for (auto& v : values) v = rng() >> 15;
  auto expected = values;
  std::sort(expected.begin(), expected.end());
  const std::uint64_t* sorted = radix_sort(values.data(), scratch.data(), values.size());
  EXPECT_EQ(std::vector<std::uint64_t>(sorted, sorted + values.size()), expected);
}

// A key set sorts its own keys where it holds them, using its spare table entries as scratch.
TEST(RadixSort, SortsAKeySetsKeysInItsOwnTable) {
  std::mt19937_64 rng(3);
  for (const std::size_t n : {std::size_t{0}, std::size_t{1}, std::size_t{5000}, std::size_t{200000}}) {
    FlatKeySet set;
    std::vector<std::uint64_t> expected;
    for (std::size_t i = 0; i < n; ++i) {
      const PackedKey key = rng() & 0xffffffffffffull;
      if (set.insert(key)) expected.push_back((morton_code(key) << 1) | 1);
    }
    std::sort(expected.begin(), expected.end());
    const std::size_t count = set.compact([](PackedKey key) { return (morton_code(key) << 1) | 1; });
    ASSERT_EQ(count, expected.size());
    const std::uint64_t* sorted = radix_sort(set.table(), set.table() + count, count);
    EXPECT_EQ(std::vector<std::uint64_t>(sorted, sorted + count), expected) << n;
    set.clear();
    EXPECT_EQ(set.size(), 0u);
    EXPECT_TRUE(set.insert(42));
    EXPECT_TRUE(set.contains(42));
  }
}

// The batched update leaves exactly the voxels octomap's own updateNode() leaves, over scans
// that clamp, prune and expand voxels again. The reference for miss_then_hit is the published
// benchmark's loop verbatim in kind: every free key with updateNode(key, false) (lazy_eval off),
// then every occupied key with updateNode(key, true), pruned after every scan; the batched trees
// are pruned every third scan only (pruning changes no voxel's value).
void expect_same_voxels_as_update_node(UpdateRule rule) {
  octomap::OcTree reference(0.1), batched(0.1), merged(0.1);
  std::mt19937 rng(4);
  std::uniform_int_distribution<int> coordinate(32768 - 12, 32768 + 12);
  std::bernoulli_distribution hit(0.3);
  std::size_t both_total = 0;
  for (int scan = 0; scan < 30; ++scan) {
    octomap::KeySet free_cells, occupied_cells;
    for (int i = 0; i < 3000; ++i) {
      const octomap::OcTreeKey key(coordinate(rng), coordinate(rng), coordinate(rng));
      (hit(rng) ? occupied_cells : free_cells).insert(key);
    }
    // Whole blocks of free voxels, so that they clamp and get pruned.
    for (int x = 32768; x < 32776; ++x)
      for (int y = 32768; y < 32776; ++y)
        for (int z = 32768; z < 32772; ++z) free_cells.insert(octomap::OcTreeKey(x, y, z));
    if (scan % 7 == 6) occupied_cells.insert(octomap::OcTreeKey(32770, 32770, 32770));

    std::vector<std::uint64_t> updates, scratch;
    std::size_t in_both_sets = 0;
    for (const auto& key : free_cells) {
      updates.push_back(morton_code(pack(key)) << 1);
      in_both_sets += occupied_cells.count(key);
    }
    for (const auto& key : occupied_cells) updates.push_back((morton_code(pack(key)) << 1) | 1);
    both_total += in_both_sets;
    if (rule == UpdateRule::miss_then_hit) {
      for (const auto& key : free_cells) reference.updateNode(key, false);
      for (const auto& key : occupied_cells) reference.updateNode(key, true);
    } else {
      for (const auto& key : free_cells) {
        if (!occupied_cells.count(key)) reference.updateNode(key, false, true);
      }
      for (const auto& key : occupied_cells) reference.updateNode(key, true, true);
    }
    scratch.resize(updates.size());
    const std::uint64_t* sorted_updates = radix_sort(updates.data(), scratch.data(), updates.size());
    const UpdateCounts counts =
        apply_sorted_updates(batched, {{sorted_updates, sorted_updates + updates.size()}}, rule);

    // The same updates as the octomap method makes them: free keys spread over two threads'
    // sets (some in both), occupied keys in a third, each sorted where it is, merged in the pass.
    FlatKeySet free_a, free_b, occupied;
    std::bernoulli_distribution in_both(0.2), first(0.5);
    for (const auto& key : free_cells) {
      if (in_both(rng)) {
        free_a.insert(pack(key));
        free_b.insert(pack(key));
      } else {
        (first(rng) ? free_a : free_b).insert(pack(key));
      }
    }
    for (const auto& key : occupied_cells) occupied.insert(pack(key));
    std::vector<SortedRun> runs;
    for (auto [set, flag] : {std::pair{&free_a, 0ull}, std::pair{&free_b, 0ull}, std::pair{&occupied, 1ull}}) {
      const std::size_t n = set->compact([flag = flag](PackedKey key) { return (morton_code(key) << 1) | flag; });
      const std::uint64_t* sorted = radix_sort(set->table(), set->table() + n, n);
      runs.push_back({sorted, sorted + n});
    }
    const UpdateCounts merged_counts = apply_sorted_updates(merged, runs, rule);
    EXPECT_EQ(merged_counts.free, counts.free);
    EXPECT_EQ(merged_counts.occupied, counts.occupied);
    const std::size_t expected_free =
        rule == UpdateRule::miss_then_hit ? free_cells.size() : free_cells.size() - in_both_sets;
    EXPECT_EQ(counts.free, expected_free);
    EXPECT_EQ(counts.occupied, occupied_cells.size());
    if (rule == UpdateRule::miss_then_hit) reference.prune();
    if (scan % 3 == 2) {
      if (rule == UpdateRule::hit_wins) reference.prune();
      batched.prune();
      merged.prune();
    }
  }
  EXPECT_GT(both_total, 1000u);  // the rules differ on these
  if (rule == UpdateRule::hit_wins) {
    EXPECT_EQ(reference.size(), batched.size());
    EXPECT_EQ(reference.size(), merged.size());
  }
  std::size_t compared = 0;
  for (int x = 32768 - 13; x <= 32768 + 13; ++x)
    for (int y = 32768 - 13; y <= 32768 + 13; ++y)
      for (int z = 32768 - 13; z <= 32768 + 13; ++z) {
        const octomap::OcTreeKey key(x, y, z);
        const octomap::OcTreeNode* a = reference.search(key);
        const octomap::OcTreeNode* b = batched.search(key);
        const octomap::OcTreeNode* m = merged.search(key);
        ASSERT_EQ(a == nullptr, b == nullptr);
        ASSERT_EQ(a == nullptr, m == nullptr);
        if (a) {
          ASSERT_EQ(a->getLogOdds(), b->getLogOdds());
          ASSERT_EQ(a->getLogOdds(), m->getLogOdds());
          ++compared;
        }
      }
  EXPECT_GT(compared, 10000u);
}

TEST(ApplySortedUpdates, MissThenHitIsThePublishedLoop) { expect_same_voxels_as_update_node(UpdateRule::miss_then_hit); }

TEST(ApplySortedUpdates, HitWinsIsOctomapsComputeUpdate) { expect_same_voxels_as_update_node(UpdateRule::hit_wins); }

// A voxel on a ray and at a ray's end in its first scan: a miss then a hit leaves log(0.4/0.6) +
// log(0.7/0.3) (occupied); the hit alone leaves log(0.7/0.3).
TEST(ApplySortedUpdates, RulesDifferOnAVoxelInBothSets) {
  for (const UpdateRule rule : {UpdateRule::miss_then_hit, UpdateRule::hit_wins}) {
    octomap::OcTree tree(0.1);
    const PackedKey key = pack(octomap::OcTreeKey(32768, 32768, 32768));
    std::vector<std::uint64_t> updates{morton_code(key) << 1, (morton_code(key) << 1) | 1};
    apply_sorted_updates(tree, {{updates.data(), updates.data() + 2}}, rule);
    const float expected = rule == UpdateRule::miss_then_hit ? tree.getProbMissLog() + tree.getProbHitLog()
                                                              : tree.getProbHitLog();
    EXPECT_EQ(tree.search(unpack(key))->getLogOdds(), expected);
  }
}

}  // namespace
}  // namespace dynbench::octomap_method
