// The inner loops of the all-points k-NN (neighbour_distances.cpp) over float arrays, in two
// builds: portable C++, and AVX2 (x86-64, picked at run time where the CPU has it). Both give
// the same results to the bit: the same float operations in the same order (no FMA), and
// appends that keep the input order.
#pragma once

#include <cstddef>
#include <cstdint>

namespace dynbench::octomap_method::float_kernels {

// The squared distance from q to (x, y, z) as every kernel computes it, ((dx*dx + dy*dy) + dz*dz)
// in float: the order nanoflann's L2_Simple_Adaptor and PCL's FLANN sum it in.
inline float squared_distance(const float q[3], float x, float y, float z) {
  const float dx = q[0] - x, dy = q[1] - y, dz = q[2] - z;
  float r = dx * dx;
  r += dy * dy;
  r += dz * dz;
  return r;
}

// Extra floats past its end that an appending kernel may write into `out` (and leave garbage).
constexpr std::size_t kOutSlack = 8;

// Appends to `out` the squared distances from q to points [0, count) of the coordinate arrays
// that are below `bound`; returns how many.
using AppendDistancesBelow = std::size_t (*)(const float* xs, const float* ys, const float* zs,
                                             std::size_t count, const float q[3], float bound, float* out);
// Appends to `out` the values of in[0, count) that are >= lower and < upper; returns how many.
using AppendInRange = std::size_t (*)(const float* in, std::size_t count, float lower, float upper, float* out);
// counts[s] = how many of in[0, count) are below limits[s], for s < 8.
using CountBelowEach = void (*)(const float* in, std::size_t count, const float limits[8], std::uint32_t counts[8]);

// Boxes as coordinate arrays: lo[d][i], hi[d][i] bound box i along axis d.
struct BoxArrays {
  const float* lo[3];
  const float* hi[3];
};
// out[i] = squared distance from q to box i (0 inside it), for i < count, as the gaps
// max(lo - q, q - hi, 0) squared and summed x, y, z in float.
using BoxDistances = void (*)(const BoxArrays& boxes, std::size_t count, const float q[3], float* out);

struct Kernels {
  AppendDistancesBelow append_distances_below;
  AppendInRange append_in_range;
  CountBelowEach count_below_each;
  BoxDistances box_distances;
};

// The portable build.
const Kernels& portable();
// The AVX2 build, or nullptr where the CPU (or the compiler) has none.
const Kernels* avx2();
// The fastest this CPU runs.
const Kernels& best();

}  // namespace dynbench::octomap_method::float_kernels
