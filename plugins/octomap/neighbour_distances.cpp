#include "neighbour_distances.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <map>

#include "float_kernels.hpp"

namespace dynbench::octomap_method {

namespace {

// Leaf size: leaves hold 17-32 points (median splits). On 126 k-point scans, leaves of 9-16
// were 10 % slower and leaves of 33-64 as fast.
constexpr std::size_t kLeafSize = 32;
// Tree levels built as separate OpenMP tasks (2^4 subtrees: enough to keep both cores busy).
constexpr int kTaskDepth = 4;
constexpr float kInfinity = std::numeric_limits<float>::infinity();

using float_kernels::squared_distance;

// A kd-tree node in preorder, with its points' exact bounding box (pruning by the box, not by
// the split planes, skips more of the far side). A leaf holds positions [begin, end) of the
// leaf-ordered arrays (end > 0); an internal node has end == 0, its left child is the next node
// and `begin` holds its right child's index.
struct Node {
  float lo[3];
  float hi[3];
  std::uint32_t begin;
  std::uint32_t end;

  bool leaf() const { return end != 0; }
  std::uint32_t right() const { return begin; }
};

// Squared distance from a query to a node's box (0 inside it).
inline float box_distance(const Node& node, const float q[3]) {
  float r = 0.0f;
  for (int d = 0; d < 3; ++d) {
    const float gap = std::max(std::max(node.lo[d] - q[d], q[d] - node.hi[d]), 0.0f);
    r += gap * gap;
  }
  return r;
}

// Whether every point outside the box is at least sqrt(bound) from q, as squared_distance()
// computes it: float subtraction and squaring are monotonic, so a point beyond a face is no
// nearer than the face.
inline bool ball_inside(const Node& node, const float q[3], float bound) {
  for (int d = 0; d < 3; ++d) {
    const float below = q[d] - node.lo[d], above = node.hi[d] - q[d];
    if (!(below >= 0.0f && above >= 0.0f && below * below >= bound && above * above >= bound)) return false;
  }
  return true;
}

// The squared distances to one query's candidate neighbours.
struct Candidates {
  std::vector<float> distance;
  std::vector<float> scratch;
  std::size_t size = 0;

  explicit Candidates(std::size_t capacity) { reserve(capacity); }

  // Room for `capacity` candidates, and the slack the kernels write past them.
  void reserve(std::size_t capacity) {
    if (distance.size() >= capacity + float_kernels::kOutSlack) return;
    distance.resize(capacity + float_kernels::kOutSlack);
    scratch.resize(capacity + float_kernels::kOutSlack);
  }

  // The rank-th smallest (1-based, rank <= size).
  float nth_smallest(std::size_t rank) {
    float* copy = scratch.data();
    std::copy(distance.begin(), distance.begin() + static_cast<std::ptrdiff_t>(size), copy);
    std::nth_element(copy, copy + (rank - 1), copy + size);
    return copy[rank - 1];
  }

  // The rank-th smallest, where the previous query's (`hint`) says where to look: one counting
  // pass over a ladder of thresholds around it (the answer is usually within 30 % of it) finds
  // the step it is in, and only the few candidates in that step are selected among.
  float nth_smallest_near(std::size_t rank, float hint, const float_kernels::Kernels& kernels) {
    constexpr float kSteps[8] = {0.6f, 0.7f, 0.8f, 0.9f, 1.0f, 1.1f, 1.2f, 1.3f};
    float limits[8];
    for (std::size_t s = 0; s < 8; ++s) limits[s] = kSteps[s] * hint;
    std::uint32_t below[8];
    kernels.count_below_each(distance.data(), size, limits, below);
    std::size_t step = 0;
    while (step < 8 && below[step] < rank) ++step;
    const float lower = step == 0 ? -kInfinity : limits[step - 1];
    const float upper = step == 8 ? kInfinity : limits[step];
    const std::size_t skipped = step == 0 ? 0 : below[step - 1];
    float* band = scratch.data();
    const std::size_t in_band = kernels.append_in_range(distance.data(), size, lower, upper, band);
    const std::size_t rank_in_band = rank - skipped;
    std::nth_element(band, band + (rank_in_band - 1), band + in_band);
    return band[rank_in_band - 1];
  }

  // Keeps the `keep` smallest; returns the largest of them.
  float keep_smallest(std::size_t keep) {
    float* d = distance.data();
    std::nth_element(d, d + (keep - 1), d + size);
    size = keep;
    return d[keep - 1];
  }
};

// Leaves near one leaf, for its queries: their boxes as coordinate arrays (one vector pass
// tests them all against a query) and their point ranges.
struct LeafList {
  std::vector<float> lo[3], hi[3];
  std::vector<std::uint32_t> begin, end;
  std::vector<float> reach;  // per query: squared distance to each box
  float radius = -1.0f;      // squared: holds every leaf within sqrt(radius) of the leaf's box

  std::size_t size() const { return begin.size(); }
  void clear() {
    for (int d = 0; d < 3; ++d) lo[d].clear(), hi[d].clear();
    begin.clear();
    end.clear();
    radius = -1.0f;
  }
  void add(const Node& node) {
    for (int d = 0; d < 3; ++d) lo[d].push_back(node.lo[d]), hi[d].push_back(node.hi[d]);
    begin.push_back(node.begin);
    end.push_back(node.end);
  }
  float_kernels::BoxArrays boxes() const {
    return {{lo[0].data(), lo[1].data(), lo[2].data()}, {hi[0].data(), hi[1].data(), hi[2].data()}};
  }
};

class Tree {
 public:
  explicit Tree(const std::vector<Eigen::Vector3f>& points) {
    const std::size_t n = points.size();
    struct Entry {
      float xyz[3];
      std::uint32_t id;
    };
    std::vector<Entry> entries(n);
    for (std::size_t i = 0; i < n; ++i) {
      entries[i] = {{points[i].x(), points[i].y(), points[i].z()}, static_cast<std::uint32_t>(i)};
    }
    count_nodes(n);
    nodes_.resize(node_counts_.at(n));
    parent_.resize(nodes_.size());
    const auto build = [this, &entries](auto& self, std::uint32_t begin, std::uint32_t end, std::size_t index,
                                        int depth) -> void {
      Node& node = nodes_[index];
      std::fill(node.lo, node.lo + 3, kInfinity);
      std::fill(node.hi, node.hi + 3, -kInfinity);
      for (std::uint32_t i = begin; i < end; ++i) {
        for (int d = 0; d < 3; ++d) {
          node.lo[d] = std::min(node.lo[d], entries[i].xyz[d]);
          node.hi[d] = std::max(node.hi[d], entries[i].xyz[d]);
        }
      }
      const std::uint32_t count = end - begin;
      if (count <= kLeafSize) {
        node.begin = begin;
        node.end = end;
        return;
      }
      int axis = 0;
      for (int d = 1; d < 3; ++d) {
        if (node.hi[d] - node.lo[d] > node.hi[axis] - node.lo[axis]) axis = d;
      }
      const std::uint32_t middle = begin + count / 2;
      std::nth_element(entries.begin() + begin, entries.begin() + middle, entries.begin() + end,
                       [axis](const Entry& a, const Entry& b) { return a.xyz[axis] < b.xyz[axis]; });
      const std::size_t left = index + 1;
      const std::size_t right = left + node_counts_.at(count / 2);
      node.begin = static_cast<std::uint32_t>(right);
      node.end = 0;
      parent_[left] = parent_[right] = static_cast<std::uint32_t>(index);
      if (depth < kTaskDepth) {
#pragma omp task
        self(self, begin, middle, left, depth + 1);
        self(self, middle, end, right, depth + 1);
#pragma omp taskwait
      } else {
        self(self, begin, middle, left, depth + 1);
        self(self, middle, end, right, depth + 1);
      }
    };
#pragma omp parallel
#pragma omp single
    build(build, 0, static_cast<std::uint32_t>(n), 0, 0);

    x_.resize(n);
    y_.resize(n);
    z_.resize(n);
    original_.resize(n);
    for (std::size_t i = 0; i < n; ++i) {
      x_[i] = entries[i].xyz[0];
      y_[i] = entries[i].xyz[1];
      z_[i] = entries[i].xyz[2];
      original_[i] = entries[i].id;
    }
    for (std::size_t i = 0; i < nodes_.size(); ++i) {
      if (nodes_[i].leaf()) leaves_.push_back(static_cast<std::uint32_t>(i));
    }
  }

  const float* x() const { return x_.data(); }
  const float* y() const { return y_.data(); }
  const float* z() const { return z_.data(); }
  std::uint32_t original(std::size_t position) const { return original_[position]; }
  // The leaves in position order (node indices), and a node's point range.
  const std::vector<std::uint32_t>& leaves() const { return leaves_; }
  const Node& node(std::size_t index) const { return nodes_[index]; }

  // Fills `list` with every leaf whose box comes within sqrt(radius) of the box of `leaf`: for
  // each point of `leaf` (inside that box), every leaf within sqrt(radius) of the point.
  void leaves_near(std::uint32_t leaf, float radius, LeafList& list) const {
    list.clear();
    list.radius = radius;
    const Node& box = nodes_[leaf];
    std::uint32_t stack[2 * 64];
    std::size_t depth = 0;
    stack[depth++] = 0;
    while (depth > 0) {
      const Node& node = nodes_[stack[--depth]];
      float r = 0.0f;
      for (int d = 0; d < 3; ++d) {
        const float gap = std::max(std::max(node.lo[d] - box.hi[d], box.lo[d] - node.hi[d]), 0.0f);
        r += gap * gap;
      }
      if (!(r < radius)) continue;
      if (node.leaf()) {
        list.add(node);
      } else {
        stack[depth++] = node.right();
        stack[depth++] = static_cast<std::uint32_t>(&node - nodes_.data()) + 1;
      }
    }
    list.reach.resize(list.size());
  }

  // As collect(), over the leaves of `list` (made for q's leaf with a radius >= bound).
  void collect_listed(const float q[3], float bound, std::size_t keep, std::size_t limit,
                      const float_kernels::Kernels& kernels, LeafList& list, Candidates& found) const {
    found.size = 0;
    kernels.box_distances(list.boxes(), list.size(), q, list.reach.data());
    for (std::size_t i = 0; i < list.size(); ++i) {
      if (!(list.reach[i] < bound)) continue;
      found.size += kernels.append_distances_below(x_.data() + list.begin[i], y_.data() + list.begin[i],
                                                   z_.data() + list.begin[i], list.end[i] - list.begin[i], q,
                                                   bound, found.distance.data() + found.size);
      if (found.size > limit) bound = found.keep_smallest(keep);
    }
  }

  // The squared distances to q below `bound`. While more than `limit` are held, only the `keep`
  // smallest are kept and the bound drops to the largest of those (later points must beat it):
  // the `keep` smallest survive either way.
  // `leaf` is q's own leaf: the search starts at its lowest ancestor that holds the whole ball.
  void collect(const float q[3], std::uint32_t leaf, float bound, std::size_t keep, std::size_t limit,
               const float_kernels::Kernels& kernels, Candidates& found) const {
    found.size = 0;
    std::uint32_t start = leaf;
    while (start != 0 && !ball_inside(nodes_[start], q, bound)) start = parent_[start];
    // Depth-first, nearer child on top: at most one pending sibling per level (64 levels: more
    // than 2^32 points would need).
    std::pair<std::uint32_t, float> stack[2 * 64];
    std::size_t depth = 0;
    stack[depth++] = {start, 0.0f};
    while (depth > 0) {
      const auto [index, reach] = stack[--depth];
      if (!(reach < bound)) continue;
      const Node& node = nodes_[index];
      if (!node.leaf()) {
        const std::uint32_t right = node.right();
        const float left_reach = box_distance(nodes_[index + 1], q);
        const float right_reach = box_distance(nodes_[right], q);
        // The nearer child is searched first: it lowers the bound for the other.
        if (left_reach <= right_reach) {
          if (right_reach < bound) stack[depth++] = {right, right_reach};
          if (left_reach < bound) stack[depth++] = {index + 1, left_reach};
        } else {
          if (left_reach < bound) stack[depth++] = {index + 1, left_reach};
          if (right_reach < bound) stack[depth++] = {right, right_reach};
        }
        continue;
      }
      found.size += kernels.append_distances_below(x_.data() + node.begin, y_.data() + node.begin,
                                                   z_.data() + node.begin, node.end - node.begin, q, bound,
                                                   found.distance.data() + found.size);
      if (found.size > limit) bound = found.keep_smallest(keep);
    }
  }

 private:
  // Node counts of the subtrees over each size that occurs (two per level): where a right
  // subtree starts is known before its left sibling is built, so subtrees build in parallel.
  std::size_t count_nodes(std::size_t points) {
    const auto known = node_counts_.find(points);
    if (known != node_counts_.end()) return known->second;
    const std::size_t nodes = points <= kLeafSize ? 1 : 1 + count_nodes(points / 2) + count_nodes(points - points / 2);
    node_counts_[points] = nodes;
    return nodes;
  }

  std::map<std::size_t, std::size_t> node_counts_;
  std::vector<Node> nodes_;
  std::vector<std::uint32_t> parent_;
  std::vector<std::uint32_t> leaves_;
  std::vector<float> x_, y_, z_;         // the points in leaf order
  std::vector<std::uint32_t> original_;  // leaf position -> input index
};

}  // namespace

std::vector<double> mean_neighbour_distances(const std::vector<Eigen::Vector3f>& points, std::size_t k,
                                             const float_kernels::Kernels& kernels) {
  const std::size_t n = points.size();
  std::vector<double> mean_distance(n, 0.0);
  if (k == 0 || n <= k) return mean_distance;
  const Tree tree(points);
  const float* xs = tree.x();
  const float* ys = tree.y();
  const float* zs = tree.z();
  const std::size_t want = k + 1;  // the nearest is the query itself (or a duplicate), at 0
  const std::size_t limit = 4 * want;
  const std::vector<std::uint32_t>& leaves = tree.leaves();
  const std::int64_t leaf_count = static_cast<std::int64_t>(leaves.size());

  // Each search takes the points below a bound on the query's (k + 1)-th nearest squared
  // distance; when fewer than k + 1 are below it, the bound was too low and the search is
  // repeated with a larger one. What is found is exact either way: every point below a bound
  // that at least k + 1 points are below. The bounds, tightest first:
  // - the previous query's (k + 1)-th distance grown by 40 % (the previous point in leaf order
  //   is usually centimetres away): too low for ~6 % of queries;
  // - the triangle inequality: the previous query's k + 1 nearest lie within its (k + 1)-th
  //   distance plus the step between the two (with a margin for float rounding);
  // - for a chunk's first query, the farthest of its distances to the k + 1 points around it in
  //   leaf order;
  // - infinity (only when squared distances overflow).
  constexpr float kGuessGrowth = 1.4f;
  // A leaf's queries search a list of the leaves near it, made once per leaf for squared bounds
  // up to this much above the guess before it (larger ones walk the tree); 1.3-3 were as fast
  // (on a build before the AVX2 box kernel).
  constexpr float kListMargin = 2.0f;
  constexpr std::int64_t kLeavesPerChunk = 16;  // queries go in chunks of whole leaves
#pragma omp parallel
  {
    Candidates found(limit + kLeafSize);
    LeafList near;
    const auto window_bound = [&](const float query[3], std::size_t q) {
      const std::size_t window = std::min(q - std::min(q, k / 2), n - want);
      float bound = 0.0f;
      for (std::size_t j = window; j < window + want; ++j) bound = std::max(bound, squared_distance(query, xs[j], ys[j], zs[j]));
      return std::nextafter(bound, kInfinity);  // the search takes points strictly below
    };
#pragma omp for schedule(dynamic, 1)
    for (std::int64_t chunk = 0; chunk < leaf_count; chunk += kLeavesPerChunk) {
      float previous_threshold = -1.0f;  // none yet
      std::uint32_t previous = 0;
      near.clear();
      for (std::int64_t l = chunk; l < std::min(leaf_count, chunk + kLeavesPerChunk); ++l) {
        const std::uint32_t leaf = leaves[static_cast<std::size_t>(l)];
        if (previous_threshold >= 0.0f) tree.leaves_near(leaf, previous_threshold * kGuessGrowth * kListMargin, near);
        for (std::uint32_t q = tree.node(leaf).begin; q < tree.node(leaf).end; ++q) {
          const float query[3] = {xs[q], ys[q], zs[q]};
          if (previous_threshold < 0.0f) {
            tree.collect(query, leaf, window_bound(query, q), want, limit, kernels, found);
          } else {
            // Nudged up: a query among duplicates (threshold 0) must still take those at 0.
            const float guess = std::nextafter(previous_threshold * kGuessGrowth, kInfinity);
            if (guess <= near.radius) {
              tree.collect_listed(query, guess, want, limit, kernels, near, found);
            } else {
              tree.collect(query, leaf, guess, want, limit, kernels, found);
            }
            if (found.size < want) {
              const double step = std::sqrt(static_cast<double>(squared_distance(query, xs[previous], ys[previous], zs[previous])));
              const double reach = (std::sqrt(static_cast<double>(previous_threshold)) + step) * (1.0 + 1e-5);
              tree.collect(query, leaf, std::nextafter(static_cast<float>(reach * reach), kInfinity), want, limit,
                           kernels, found);
            }
          }
          if (found.size < want) {
            found.reserve(n);
            for (std::size_t j = 0; j < n; ++j) found.distance[j] = squared_distance(query, xs[j], ys[j], zs[j]);
            found.size = n;
          }
          const float threshold =
              previous_threshold < 0.0f ? found.nth_smallest(want) : found.nth_smallest_near(want, previous_threshold, kernels);
          // The sum over the k + 1 nearest: those below the threshold, and as many at it as
          // make up k + 1.
          const float* nearest = found.scratch.data();
          const std::size_t below =
              kernels.append_in_range(found.distance.data(), found.size, -kInfinity, threshold, found.scratch.data());
          // Two running sums: the square roots overlap (a fixed order all the same).
          double sums[2] = {0.0, 0.0};
          for (std::size_t i = 0; i < below; ++i) sums[i & 1] += std::sqrt(static_cast<double>(nearest[i]));
          const double sum = sums[0] + sums[1] + static_cast<double>(want - below) * std::sqrt(static_cast<double>(threshold));
          mean_distance[tree.original(q)] = sum / static_cast<double>(k);
          previous_threshold = threshold;
          previous = q;
        }
      }
    }
  }
  return mean_distance;
}

}  // namespace dynbench::octomap_method
