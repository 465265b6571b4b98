// cast_free_ray (ray_cast.hpp) specialised to its one real use: the visited voxels go straight
// into a VoxelBits and the stop test reads the scan's hit bands. It walks the same traversal with
// the same floats; it only keeps the voxel's block and its place inside it up to date step by
// step instead of hashing every voxel. tests/test_dufomap.cpp checks it against cast_free_ray.
#pragma once

#include "voxel_bits.hpp"
#include "voxel_key.hpp"

namespace dynbench::dufomap {

class FreeRayTracer {
 public:
  FreeRayTracer(const VoxelGeometry& geometry, const Vec3& sensor, float max_distance, int compensation,
                bool passthrough);

  // Adds the voxels of the free ray towards `goal` to `misses`; `hits` stops it.
  void trace(const Vec3& goal, const VoxelBits& hits, VoxelBits& misses) const;

 private:
  const VoxelGeometry& geometry_;
  Vec3 sensor_;
  VoxelKey origin_key_;
  Vec3 border_;
  float max_distance_;
  int compensation_;
  bool passthrough_;
};

}  // namespace dynbench::dufomap
