// The two voxel traversals of the published DUFOMap (UFOMap dufomap fork, style/core,
// ray_caster.hpp computeRay), in its float arithmetic and operation order: which voxels a ray
// visits decides the void regions, so the rounding is part of the method.
//
// Both are Amanatides-Woo DDAs: from the start point's voxel, step into the neighbour whose
// boundary the ray crosses first (ties: x before y before z, as Vector3::minElementIndex). The
// number of steps is fixed up front from the count of voxel boundaries the segment crosses on
// each axis.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <limits>

#include "voxel_key.hpp"

namespace dynbench::dufomap {

inline int sign_of(float v) { return (0.0f < v) - (v < 0.0f); }

// A ray's traversal state: the current voxel and, per axis, the ray parameter of the next
// boundary (t_max) and the parameter length of one voxel (t_delta).
struct Traversal {
  std::int32_t k[3];
  int step[3] = {0, 0, 0};
  float t_max[3] = {0, 0, 0};
  float t_delta[3] = {0, 0, 0};

  // `border`: the start voxel's centre minus the start point; `dir`: unit direction.
  Traversal(const VoxelKey& start, const Vec3& border, const Vec3& dir, float edge) : k{start.x, start.y, start.z} {
    constexpr float kNever = std::numeric_limits<float>::max();
    for (int a = 0; a < 3; ++a) {
      step[a] = sign_of(dir[a]);
      t_max[a] = step[a] != 0 ? (border[a] + static_cast<float>(step[a]) * edge / 2.0f) / dir[a] : kNever;
      t_delta[a] = step[a] != 0 ? edge / std::abs(dir[a]) : kNever;
    }
  }

  VoxelKey key() const { return {k[0], k[1], k[2]}; }
  bool moves() const { return step[0] != 0 || step[1] != 0 || step[2] != 0; }

  int next_axis() const {
    return t_max[0] <= t_max[1] ? (t_max[0] <= t_max[2] ? 0 : 2) : (t_max[1] <= t_max[2] ? 1 : 2);
  }

  // Moves into the next voxel; returns the axis it moved along.
  int advance() {
    const int a = next_axis();
    k[a] += step[a];
    t_max[a] += t_delta[a];
    return a;
  }

  // Boundary crossings on axis `a` within `distance` of the start: ceil((distance - t_max) /
  // t_delta) as a float, 0 on an axis the ray does not move along.
  float crossings(int a, float distance) const {
    return step[a] != 0 ? std::ceil((distance - t_max[a]) / t_delta[a]) : 0.0f;
  }
};

// The published build converts the float step count to std::size_t; a negative count (only
// possible when the goal is less than a voxel away and sits on a boundary) becomes a huge
// unsigned number on x86-64, i.e. "until something stops the ray".
inline std::size_t to_step_count(float total) {
  if (!(total < 0.0f)) return static_cast<std::size_t>(total);
  return static_cast<std::size_t>(static_cast<std::int64_t>(total));
}

// The hit band of one goal (d_s = `band`): the voxels on the segment from goal - band * dir to
// the goal, dir the unit direction from the sensor to the goal. A goal nearer the sensor than
// `min_range` has none. Calls visit(key) for each voxel, in order.
template <class Visit>
void cast_hit_band(const VoxelGeometry& geometry, const Vec3& sensor, const Vec3& goal, float band,
                   float min_range, Visit&& visit) {
  Vec3 direction = goal - sensor;
  const float distance = norm(direction);
  if (min_range > distance) return;
  direction = direction / distance;
  const Vec3 origin = goal - direction * band;
  const VoxelKey start = geometry.key(origin);
  const Vec3 border = geometry.centre(start) - origin;
  const float length = norm(goal - origin);
  Traversal ray(start, border, direction, geometry.edge());
  float total = 0.0f;
  for (int a = 0; a < 3; ++a) total = total + std::max(0.0f, ray.crossings(a, length));
  std::size_t steps = static_cast<std::size_t>(total);
  visit(ray.key());
  while (steps--) {
    ray.advance();
    visit(ray.key());
  }
}

// The free ray from the sensor (`origin`, in voxel `origin_key`, `border` = that voxel's centre
// minus origin) towards `goal`, at most `max_distance` long. Unless `passthrough`, it stops in
// the first voxel for which is_hit(key) holds (that voxel is still visited); then it goes on for
// `compensation` more voxels along the same ray, counted as the published build does: until the
// axis it just stepped along is `compensation` voxels from where the ray stopped.
template <class IsHit, class Visit>
void cast_free_ray(const VoxelGeometry& geometry, const Vec3& origin, const VoxelKey& origin_key,
                   const Vec3& border, const Vec3& goal, float max_distance, int compensation,
                   bool passthrough, IsHit&& is_hit, Visit&& visit) {
  Vec3 dir = goal - origin;
  float distance = norm(dir);
  dir = dir / distance;
  distance = std::min(distance, max_distance);
  Traversal ray(origin_key, border, dir, geometry.edge());
  float total = 0.0f;
  for (int a = 0; a < 3; ++a) total = total + ray.crossings(a, distance);
  std::size_t steps = to_step_count(total);
  visit(ray.key());
  if (!ray.moves()) return;  // the goal is the sensor: no direction to walk
  if (passthrough) {
    // A negative count cannot mean "until a hit" here; the published loop would not end.
    if (total < 0.0f) steps = 0;
    while (steps--) {
      ray.advance();
      visit(ray.key());
    }
  } else {
    while (steps-- && !is_hit(ray.key())) {
      ray.advance();
      visit(ray.key());
    }
  }
  const std::int32_t stop[3] = {ray.k[0], ray.k[1], ray.k[2]};
  int axis = 0;
  while (std::abs(stop[axis] - ray.k[axis]) != compensation) {
    axis = ray.advance();
    visit(ray.key());
  }
}

}  // namespace dynbench::dufomap
