// The published map's voxel convention (UFOMap, dufomap fork, branch style/core: octree.hpp
// toKey/toCoord), reproduced bit for bit because it decides which voxel a point or ray is in.
//
// A coordinate c (float) lies in voxel i = floor(double(c) / resolution) on each axis; the
// division is done in double, with the resolution as the double the config holds (0.1 is
// 0.1000000000000000055...). UFOMap adds 2^(levels-2) to i to make an unsigned key; that offset
// changes nothing geometric, so keys here are the signed i. A voxel's centre is computed in
// float: (float(i) + 0.5f) * float(resolution). With levels = 20 the map spans
// [-2^18, 2^18) voxels per axis; coordinates outside it are not representable (in_range()).
#pragma once

#include <cmath>
#include <cstdint>

namespace dynbench::dufomap {

struct VoxelKey {
  std::int32_t x = 0, y = 0, z = 0;

  std::int32_t& operator[](int axis) { return axis == 0 ? x : (axis == 1 ? y : z); }
  std::int32_t operator[](int axis) const { return axis == 0 ? x : (axis == 1 ? y : z); }
  friend bool operator==(const VoxelKey& a, const VoxelKey& b) {
    return a.x == b.x && a.y == b.y && a.z == b.z;
  }
  friend bool operator!=(const VoxelKey& a, const VoxelKey& b) { return !(a == b); }
};

// A point or direction in the published code's float arithmetic.
struct Vec3 {
  float x = 0.0f, y = 0.0f, z = 0.0f;

  float operator[](int axis) const { return axis == 0 ? x : (axis == 1 ? y : z); }
};

inline Vec3 operator-(const Vec3& a, const Vec3& b) { return {a.x - b.x, a.y - b.y, a.z - b.z}; }
inline Vec3 operator*(const Vec3& a, float s) { return {a.x * s, a.y * s, a.z * s}; }
inline Vec3 operator/(const Vec3& a, float s) { return {a.x / s, a.y / s, a.z / s}; }
// (x*x + y*y) + z*z, then a float square root: the published Vector3::norm().
inline float norm(const Vec3& v) { return std::sqrt(v.x * v.x + v.y * v.y + v.z * v.z); }

// The published octree: 20 levels (assets/config.toml [map] levels).
inline constexpr int kMapLevels = 20;
inline constexpr std::int32_t kHalfKeyRange = std::int32_t{1} << (kMapLevels - 2);

class VoxelGeometry {
 public:
  explicit VoxelGeometry(double resolution)
      : resolution_(resolution),
        resolution_f_(static_cast<float>(resolution)),
        half_extent_(std::ldexp(resolution, kMapLevels - 2)) {}

  double resolution() const noexcept { return resolution_; }
  // The voxel edge in the float the published ray caster receives (grid_size).
  float edge() const noexcept { return resolution_f_; }

  std::int32_t index(float c) const {
    return static_cast<std::int32_t>(std::floor(static_cast<double>(c) / resolution_));
  }
  VoxelKey key(const Vec3& p) const { return {index(p.x), index(p.y), index(p.z)}; }

  float centre(std::int32_t i) const { return (static_cast<float>(i) + 0.5f) * resolution_f_; }
  Vec3 centre(const VoxelKey& k) const { return {centre(k.x), centre(k.y), centre(k.z)}; }

  // Inside the published octree: -size < c < size per axis with size = 2^18 voxels (the root's
  // half extent). Non-finite coordinates are outside.
  bool in_range(const Vec3& p) const {
    const auto inside = [this](float c) { return -half_extent_ <= c && c < half_extent_; };
    return inside(p.x) && inside(p.y) && inside(p.z);
  }

 private:
  double resolution_;
  float resolution_f_;
  double half_extent_;
};

}  // namespace dynbench::dufomap
