#include "neighbour_distances.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <map>

namespace dynbench::octomap_method {

namespace {

// Leaf size: leaves hold 17-32 points (median splits). Leaves of 9-16 were 10 % slower on
// 126 k-point scans; 33-64 the same.
constexpr std::size_t kLeafSize = 32;
// Tree levels built as separate OpenMP tasks (2^4 subtrees: enough to keep both cores busy).
constexpr int kTaskDepth = 4;
constexpr float kInfinity = std::numeric_limits<float>::infinity();

// The float squared distance, summed in the order other k-NN code (nanoflann's
// L2_Simple_Adaptor, PCL's FLANN) sums it.
inline float squared_distance(const float q[3], float x, float y, float z) {
  const float dx = q[0] - x, dy = q[1] - y, dz = q[2] - z;
  float r = dx * dx;
  r += dy * dy;
  r += dz * dz;
  return r;
}

// A kd-tree node in preorder: the left child is the next node, the right child's index is in
// Tree::right_ (0 for a leaf). Each node keeps its points' exact bounding box: pruning by the
// box, not by the split planes, skips more of the far side.
struct Node {
  float lo[3];
  float hi[3];
  std::uint32_t begin;  // the node's points, a range of the leaf-ordered arrays
  std::uint32_t end;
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

// Candidate neighbours of one query, as parallel arrays (the distance loops vectorize).
struct Candidates {
  std::vector<float> distance;          // squared
  std::vector<std::uint32_t> position;  // leaf position
  std::vector<float> scratch;
  std::size_t size = 0;

  explicit Candidates(std::size_t capacity) { reserve(capacity); }

  void reserve(std::size_t capacity) {
    if (distance.size() >= capacity) return;
    distance.resize(capacity);
    position.resize(capacity);
    scratch.resize(capacity);
  }

  // The rank-th smallest squared distance (1-based, rank <= size).
  float nth_smallest(std::size_t rank) {
    float* copy = scratch.data();
    std::copy(distance.begin(), distance.begin() + static_cast<std::ptrdiff_t>(size), copy);
    std::nth_element(copy, copy + (rank - 1), copy + size);
    return copy[rank - 1];
  }

  // The rank-th smallest, where the previous query's (`hint`) says where to look: one counting
  // pass over a ladder of thresholds around it (the answer is usually within 30 % of it) finds
  // the step it is in, and only the few candidates in that step are selected among.
  float nth_smallest_near(std::size_t rank, float hint) {
    constexpr float kSteps[] = {0.7f, 0.8f, 0.9f, 1.0f, 1.1f, 1.2f, 1.3f};
    constexpr std::size_t kStepCount = sizeof kSteps / sizeof kSteps[0];
    std::size_t below[kStepCount];
    for (std::size_t s = 0; s < kStepCount; ++s) {
      const float limit = kSteps[s] * hint;
      std::size_t count = 0;
      for (std::size_t i = 0; i < size; ++i) count += distance[i] < limit;
      below[s] = count;
    }
    std::size_t step = 0;
    while (step < kStepCount && below[step] < rank) ++step;
    const float lower = step == 0 ? -kInfinity : kSteps[step - 1] * hint;
    const float upper = step == kStepCount ? kInfinity : kSteps[step] * hint;
    const std::size_t skipped = step == 0 ? 0 : below[step - 1];
    float* band = scratch.data();
    std::size_t in_band = 0;
    for (std::size_t i = 0; i < size; ++i) {
      band[in_band] = distance[i];
      in_band += distance[i] >= lower && distance[i] < upper;
    }
    const std::size_t rank_in_band = rank - skipped;
    std::nth_element(band, band + (rank_in_band - 1), band + in_band);
    return band[rank_in_band - 1];
  }

  // Keeps the `keep` nearest (those below the keep-th smallest distance, then as many at it as
  // needed); returns that distance.
  float keep_nearest(std::size_t keep) {
    const float threshold = nth_smallest(keep);
    std::size_t below = 0;
    for (std::size_t i = 0; i < size; ++i) below += distance[i] < threshold;
    std::size_t ties = keep - below, out = 0;
    for (std::size_t i = 0; i < size; ++i) {
      const bool tie = distance[i] == threshold && ties > 0;
      ties -= tie;
      distance[out] = distance[i];
      position[out] = position[i];
      out += distance[i] < threshold || tie;
    }
    size = out;
    return threshold;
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
    right_.resize(nodes_.size());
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
      node.begin = begin;
      node.end = end;
      const std::uint32_t count = end - begin;
      if (count <= kLeafSize) {
        right_[index] = 0;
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
      right_[index] = static_cast<std::uint32_t>(right);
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
      if (right_[i] == 0) leaves_.push_back(static_cast<std::uint32_t>(i));
    }
  }

  std::size_t size() const { return x_.size(); }
  const float* x() const { return x_.data(); }
  const float* y() const { return y_.data(); }
  const float* z() const { return z_.data(); }
  std::uint32_t original(std::size_t position) const { return original_[position]; }
  // The leaves in position order (node indices), and a node's point range.
  const std::vector<std::uint32_t>& leaves() const { return leaves_; }
  const Node& node(std::size_t index) const { return nodes_[index]; }

  // Candidates: every point whose squared distance to q is below `bound`. While more than
  // `limit` are held, only the `keep` nearest are kept and the bound drops to the farthest of
  // those (later points must beat it): the `keep` smallest distances survive either way.
  // `leaf` is q's own leaf: the search starts at its lowest ancestor that holds the whole ball.
  void collect(const float q[3], std::uint32_t leaf, float bound, std::size_t keep, std::size_t limit,
               Candidates& found) const {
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
      const std::uint32_t right = right_[index];
      if (right != 0) {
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
      const Node& node = nodes_[index];
      const std::uint32_t count = node.end - node.begin;
      const float* xs = x_.data() + node.begin;
      const float* ys = y_.data() + node.begin;
      const float* zs = z_.data() + node.begin;
      float squared[kLeafSize];
      for (std::uint32_t j = 0; j < count; ++j) squared[j] = squared_distance(q, xs[j], ys[j], zs[j]);
      std::size_t size = found.size;
      float* distance = found.distance.data();
      std::uint32_t* position = found.position.data();
      for (std::uint32_t j = 0; j < count; ++j) {
        distance[size] = squared[j];
        position[size] = node.begin + j;
        size += squared[j] < bound;
      }
      found.size = size;
      if (size > limit) bound = found.keep_nearest(keep);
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
  std::vector<std::uint32_t> right_;
  std::vector<std::uint32_t> parent_;
  std::vector<std::uint32_t> leaves_;
  std::vector<float> x_, y_, z_;         // the points in leaf order
  std::vector<std::uint32_t> original_;  // leaf position -> input index
};

}  // namespace

std::vector<double> mean_neighbour_distances(const std::vector<Eigen::Vector3f>& points, std::size_t k) {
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

  // The search needs a bound on the query's (k + 1)-th nearest squared distance. Two are
  // exact: the farthest of its distances to any k + 1 distinct points, here the previous
  // query's k + 1 nearest (the previous point in leaf order, usually centimetres away) or the
  // k + 1 points around it in leaf order. Tighter, and usually right, is the previous query's
  // own (k + 1)-th distance grown by 40 %; when fewer than k + 1 points lie within that, the
  // search is repeated with the exact bound. Either way what is found is exact: every point
  // below a bound that at least k + 1 points are below.
  constexpr float kGuessGrowth = 1.4f;
  constexpr std::int64_t kLeavesPerChunk = 16;  // queries go in chunks of whole leaves
#pragma omp parallel
  {
    Candidates found(limit + kLeafSize);
    std::vector<std::uint32_t> previous;  // the previous query's k + 1 nearest (leaf positions)
    float previous_threshold = 0.0f;
    const auto exact_bound = [&](const float query[3], std::size_t q) {
      float bound = kInfinity;
      if (!previous.empty()) {
        bound = 0.0f;
        for (const std::uint32_t j : previous) bound = std::max(bound, squared_distance(query, xs[j], ys[j], zs[j]));
      }
      const std::size_t window = std::min(q - std::min(q, k / 2), n - want);
      float from_window = 0.0f;
      for (std::size_t j = window; j < window + want; ++j) {
        from_window = std::max(from_window, squared_distance(query, xs[j], ys[j], zs[j]));
      }
      // Nudged up one ulp: the search takes points strictly below its bound.
      return std::nextafter(std::min(bound, from_window), kInfinity);
    };
#pragma omp for schedule(dynamic, 1)
    for (std::int64_t chunk = 0; chunk < leaf_count; chunk += kLeavesPerChunk) {
      previous.clear();
      for (std::int64_t l = chunk; l < std::min(leaf_count, chunk + kLeavesPerChunk); ++l) {
        const std::uint32_t leaf = leaves[static_cast<std::size_t>(l)];
        for (std::uint32_t q = tree.node(leaf).begin; q < tree.node(leaf).end; ++q) {
          const float query[3] = {xs[q], ys[q], zs[q]};
          if (previous.empty()) {
            tree.collect(query, leaf, exact_bound(query, q), want, limit, found);
          } else {
            tree.collect(query, leaf, previous_threshold * kGuessGrowth, want, limit, found);
            if (found.size < want) tree.collect(query, leaf, exact_bound(query, q), want, limit, found);
          }
          if (found.size < want) {
            // Only when squared distances overflow to infinity: every point is a candidate.
            found.reserve(n);
            for (std::size_t j = 0; j < n; ++j) {
              found.distance[j] = squared_distance(query, xs[j], ys[j], zs[j]);
              found.position[j] = static_cast<std::uint32_t>(j);
            }
            found.size = n;
          }
          const std::size_t m = found.size;
          const float* d = found.distance.data();
          const float threshold = previous.empty() ? found.nth_smallest(want) : found.nth_smallest_near(want, previous_threshold);
          // The sum over the k + 1 nearest: those below the threshold, and as many at it as
          // make up k + 1. Every candidate at or below it bounds the next query.
          std::size_t below = 0, at_most = 0;
          float* nearest = found.scratch.data();
          previous.resize(m);
          for (std::size_t i = 0; i < m; ++i) {
            nearest[below] = d[i];
            below += d[i] < threshold;
            previous[at_most] = found.position[i];
            at_most += d[i] <= threshold;
          }
          previous.resize(at_most);
          // Two running sums: the square roots overlap (a fixed order all the same).
          double sums[2] = {0.0, 0.0};
          for (std::size_t i = 0; i < below; ++i) sums[i & 1] += std::sqrt(static_cast<double>(nearest[i]));
          const double sum = sums[0] + sums[1] + static_cast<double>(want - below) * std::sqrt(static_cast<double>(threshold));
          previous_threshold = threshold;
          mean_distance[tree.original(q)] = sum / static_cast<double>(k);
        }
      }
    }
  }
  return mean_distance;
}

}  // namespace dynbench::octomap_method
