#include "float_kernels.hpp"

#include <algorithm>
#include <array>

#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__))
#define DYNBENCH_HAVE_AVX2_KERNELS 1
#include <immintrin.h>
#endif

namespace dynbench::octomap_method::float_kernels {

namespace {

std::size_t append_distances_below_portable(const float* xs, const float* ys, const float* zs, std::size_t count,
                                            const float q[3], float bound, float* out) {
  std::size_t size = 0;
  for (std::size_t i = 0; i < count; ++i) {
    const float r = squared_distance(q, xs[i], ys[i], zs[i]);
    out[size] = r;
    size += r < bound;
  }
  return size;
}

std::size_t append_in_range_portable(const float* in, std::size_t count, float lower, float upper, float* out) {
  std::size_t size = 0;
  for (std::size_t i = 0; i < count; ++i) {
    out[size] = in[i];
    size += (in[i] >= lower) & (in[i] < upper);
  }
  return size;
}

void count_below_each_portable(const float* in, std::size_t count, const float limits[8], std::uint32_t counts[8]) {
  std::uint32_t local[8] = {};
  for (std::size_t i = 0; i < count; ++i) {
    for (int s = 0; s < 8; ++s) local[s] += in[i] < limits[s];
  }
  for (int s = 0; s < 8; ++s) counts[s] = local[s];
}

void box_distances_portable(const BoxArrays& boxes, std::size_t count, const float q[3], float* out) {
  for (std::size_t i = 0; i < count; ++i) {
    float r = 0.0f;
    for (int d = 0; d < 3; ++d) {
      const float gap = std::max(std::max(boxes.lo[d][i] - q[d], q[d] - boxes.hi[d][i]), 0.0f);
      r += gap * gap;
    }
    out[i] = r;
  }
}

constexpr Kernels kPortable{append_distances_below_portable, append_in_range_portable, count_below_each_portable,
                            box_distances_portable};

#ifdef DYNBENCH_HAVE_AVX2_KERNELS

// For each 8-bit lane mask, the indices of its set lanes in order, 4 bits each: the
// permutation that packs those lanes to the front of a vector.
constexpr std::array<std::uint32_t, 256> make_pack_table() {
  std::array<std::uint32_t, 256> table{};
  for (unsigned mask = 0; mask < 256; ++mask) {
    std::uint32_t packed = 0;
    unsigned out = 0;
    for (unsigned lane = 0; lane < 8; ++lane) {
      if (mask & (1u << lane)) packed |= lane << (4 * out++);
    }
    table[mask] = packed;
  }
  return table;
}
constexpr std::array<std::uint32_t, 256> kPackTable = make_pack_table();

#define DYNBENCH_AVX2 __attribute__((target("avx2,popcnt")))

// Stores the lanes of `values` selected by `mask` to out[0, popcount(mask)), in lane order
// (writes all 8 lanes); returns how many.
DYNBENCH_AVX2 inline std::size_t store_packed(__m256 values, unsigned mask, float* out) {
  const __m256i packed = _mm256_set1_epi32(static_cast<int>(kPackTable[mask]));
  const __m256i lanes = _mm256_and_si256(_mm256_srlv_epi32(packed, _mm256_setr_epi32(0, 4, 8, 12, 16, 20, 24, 28)),
                                         _mm256_set1_epi32(7));
  _mm256_storeu_ps(out, _mm256_permutevar8x32_ps(values, lanes));
  return static_cast<std::size_t>(__builtin_popcount(mask));
}

// The first `count` (< 8) lanes on, as a maskload mask.
DYNBENCH_AVX2 inline __m256i first_lanes(std::size_t count) {
  return _mm256_cmpgt_epi32(_mm256_set1_epi32(static_cast<int>(count)), _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7));
}

DYNBENCH_AVX2 std::size_t append_distances_below_avx2(const float* xs, const float* ys, const float* zs,
                                                      std::size_t count, const float q[3], float bound, float* out) {
  const __m256 qx = _mm256_set1_ps(q[0]), qy = _mm256_set1_ps(q[1]), qz = _mm256_set1_ps(q[2]);
  const __m256 limit = _mm256_set1_ps(bound);
  std::size_t size = 0;
  for (std::size_t i = 0; i < count; i += 8) {
    __m256 x, y, z;
    unsigned valid = 0xff;
    if (count - i >= 8) {
      x = _mm256_loadu_ps(xs + i);
      y = _mm256_loadu_ps(ys + i);
      z = _mm256_loadu_ps(zs + i);
    } else {
      const __m256i lanes = first_lanes(count - i);
      x = _mm256_maskload_ps(xs + i, lanes);
      y = _mm256_maskload_ps(ys + i, lanes);
      z = _mm256_maskload_ps(zs + i, lanes);
      valid = (1u << (count - i)) - 1;
    }
    // squared_distance(), eight at a time.
    const __m256 dx = _mm256_sub_ps(qx, x), dy = _mm256_sub_ps(qy, y), dz = _mm256_sub_ps(qz, z);
    __m256 r = _mm256_mul_ps(dx, dx);
    r = _mm256_add_ps(r, _mm256_mul_ps(dy, dy));
    r = _mm256_add_ps(r, _mm256_mul_ps(dz, dz));
    const unsigned below = static_cast<unsigned>(_mm256_movemask_ps(_mm256_cmp_ps(r, limit, _CMP_LT_OQ))) & valid;
    size += store_packed(r, below, out + size);
  }
  return size;
}

DYNBENCH_AVX2 std::size_t append_in_range_avx2(const float* in, std::size_t count, float lower, float upper,
                                              float* out) {
  const __m256 lo = _mm256_set1_ps(lower), hi = _mm256_set1_ps(upper);
  std::size_t size = 0;
  for (std::size_t i = 0; i < count; i += 8) {
    __m256 v;
    unsigned valid = 0xff;
    if (count - i >= 8) {
      v = _mm256_loadu_ps(in + i);
    } else {
      v = _mm256_maskload_ps(in + i, first_lanes(count - i));
      valid = (1u << (count - i)) - 1;
    }
    const __m256 in_range = _mm256_and_ps(_mm256_cmp_ps(v, lo, _CMP_GE_OQ), _mm256_cmp_ps(v, hi, _CMP_LT_OQ));
    size += store_packed(v, static_cast<unsigned>(_mm256_movemask_ps(in_range)) & valid, out + size);
  }
  return size;
}

DYNBENCH_AVX2 void count_below_each_avx2(const float* in, std::size_t count, const float limits[8],
                                        std::uint32_t counts[8]) {
  __m256 limit[8];
  __m256i total[8];
  for (int s = 0; s < 8; ++s) {
    limit[s] = _mm256_set1_ps(limits[s]);
    total[s] = _mm256_setzero_si256();
  }
  for (std::size_t i = 0; i < count; i += 8) {
    __m256 v;
    __m256 valid;
    if (count - i >= 8) {
      v = _mm256_loadu_ps(in + i);
      valid = _mm256_castsi256_ps(_mm256_set1_epi32(-1));
    } else {
      const __m256i lanes = first_lanes(count - i);
      v = _mm256_maskload_ps(in + i, lanes);
      valid = _mm256_castsi256_ps(lanes);
    }
    // A true comparison is all ones, -1 as an integer: subtracting it counts one.
    for (int s = 0; s < 8; ++s) {
      const __m256 below = _mm256_and_ps(_mm256_cmp_ps(v, limit[s], _CMP_LT_OQ), valid);
      total[s] = _mm256_sub_epi32(total[s], _mm256_castps_si256(below));
    }
  }
  for (int s = 0; s < 8; ++s) {
    alignas(32) std::uint32_t lanes[8];
    _mm256_store_si256(reinterpret_cast<__m256i*>(lanes), total[s]);
    std::uint32_t sum = 0;
    for (const std::uint32_t lane : lanes) sum += lane;
    counts[s] = sum;
  }
}

DYNBENCH_AVX2 void box_distances_avx2(const BoxArrays& boxes, std::size_t count, const float q[3], float* out) {
  const __m256 zero = _mm256_setzero_ps();
  __m256 query[3];
  for (int d = 0; d < 3; ++d) query[d] = _mm256_set1_ps(q[d]);
  for (std::size_t i = 0; i < count; i += 8) {
    const bool whole = count - i >= 8;
    const __m256i lanes = whole ? _mm256_set1_epi32(-1) : first_lanes(count - i);
    __m256 r = zero;
    for (int d = 0; d < 3; ++d) {
      const __m256 lo = whole ? _mm256_loadu_ps(boxes.lo[d] + i) : _mm256_maskload_ps(boxes.lo[d] + i, lanes);
      const __m256 hi = whole ? _mm256_loadu_ps(boxes.hi[d] + i) : _mm256_maskload_ps(boxes.hi[d] + i, lanes);
      const __m256 gap = _mm256_max_ps(_mm256_max_ps(_mm256_sub_ps(lo, query[d]), _mm256_sub_ps(query[d], hi)), zero);
      r = _mm256_add_ps(r, _mm256_mul_ps(gap, gap));
    }
    if (whole) {
      _mm256_storeu_ps(out + i, r);
    } else {
      _mm256_maskstore_ps(out + i, lanes, r);
    }
  }
}

constexpr Kernels kAvx2{append_distances_below_avx2, append_in_range_avx2, count_below_each_avx2,
                        box_distances_avx2};

#endif  // DYNBENCH_HAVE_AVX2_KERNELS

}  // namespace

const Kernels& portable() { return kPortable; }

const Kernels* avx2() {
#ifdef DYNBENCH_HAVE_AVX2_KERNELS
  static const bool supported = __builtin_cpu_supports("avx2") && __builtin_cpu_supports("popcnt");
  return supported ? &kAvx2 : nullptr;
#else
  return nullptr;
#endif
}

const Kernels& best() {
  static const Kernels& chosen = avx2() ? *avx2() : portable();
  return chosen;
}

}  // namespace dynbench::octomap_method::float_kernels
