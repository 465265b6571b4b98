// The harness's scoring contract, compiled: which ground-truth points did a cleaned map remove?
//
// A ground-truth point is kept when some output point lies within the threshold by the published
// tool's float32 formula (DynamicMap_Benchmark export_eval_pcd.cpp: sqrtf of the float32 squared
// distance, compared inclusively), removed otherwise. dynbench/harness/transfer.py documents the
// rule; this is its implementation, exact for every pair (no k-d tree rounding, no band of doubt).
#pragma once

#include <cstddef>
#include <cstdint>

namespace dynbench::kernels {

// N points as x y z float32 triples, one after the other.
struct PointsView {
  const float* xyz = nullptr;
  std::size_t size = 0;
};

// removed[i] = 1 when no point of `output` is within `threshold` of gt point i, else 0. A point
// with a NaN or infinite coordinate is within nothing's reach (as the formula says: NaN <= t is
// false), so such a ground-truth point is removed and such an output point keeps nothing.
// The result does not depend on `threads` (each point's answer is decided on its own), nor on
// `query_slab`, how many ground-truth points are sorted at once (it bounds the memory).
inline constexpr std::size_t kDefaultQuerySlab = std::size_t{1} << 22;
void removed_by_cleaned_map(PointsView gt, PointsView output, float threshold, std::uint8_t* removed,
                            unsigned threads, std::size_t query_slab = kDefaultQuerySlab);

// The decision for one pair, exactly as the published tool and the Python reference make it.
inline bool within(const float* a, const float* b, float threshold);

}  // namespace dynbench::kernels

#include <cmath>

namespace dynbench::kernels {

inline bool within(const float* a, const float* b, float threshold) {
  const float dx = b[0] - a[0];
  const float dy = b[1] - a[1];
  const float dz = b[2] - a[2];
  float d2 = dx * dx + dy * dy;
  d2 = d2 + dz * dz;
  return std::sqrt(d2) <= threshold;
}

}  // namespace dynbench::kernels
