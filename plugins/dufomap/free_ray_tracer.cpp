#include "free_ray_tracer.hpp"

#include <algorithm>
#include <cstdlib>

#include "ray_cast.hpp"

namespace dynbench::dufomap {

FreeRayTracer::FreeRayTracer(const VoxelGeometry& geometry, const Vec3& sensor, float max_distance,
                             int compensation, bool passthrough)
    : geometry_(geometry),
      sensor_(sensor),
      origin_key_(geometry.key(sensor)),
      border_(geometry.centre(origin_key_) - sensor),
      max_distance_(max_distance),
      compensation_(compensation),
      passthrough_(passthrough) {}

namespace {

constexpr std::int32_t kLocalMask = kBlockEdge - 1;

// Traversal's walk with every piece of state in a scalar (so the compiler keeps it in
// registers) and the voxel's block and place inside it updated per step. The axis choice and
// the float additions are Traversal::advance()'s, written without indexing.
class Walker {
 public:
  Walker(const Traversal& ray, const VoxelBits& hits, VoxelBits& misses)
      : hits_(hits), misses_(misses),
        tx_(ray.t_max[0]), ty_(ray.t_max[1]), tz_(ray.t_max[2]),
        dx_(ray.t_delta[0]), dy_(ray.t_delta[1]), dz_(ray.t_delta[2]),
        sx_(ray.step[0]), sy_(ray.step[1]), sz_(ray.step[2]),
        kx_(ray.k[0]), ky_(ray.k[1]), kz_(ray.k[2]) {
    enter_block();
  }

  // Into the next voxel; returns the axis moved along (0, 1, 2).
  int advance() {
    const bool first = tx_ <= ty_;
    const bool x = first && tx_ <= tz_;
    const bool y = !first && ty_ <= tz_;
    const bool z = !x && !y;
    tx_ = x ? tx_ + dx_ : tx_;
    ty_ = y ? ty_ + dy_ : ty_;
    tz_ = z ? tz_ + dz_ : tz_;
    const std::int32_t mx = x ? sx_ : 0, my = y ? sy_ : 0, mz = z ? sz_ : 0;
    kx_ += mx;
    ky_ += my;
    kz_ += mz;
    lx_ += mx;
    ly_ += my;
    lz_ += mz;
    if (static_cast<std::uint32_t>(lx_ | ly_ | lz_) > static_cast<std::uint32_t>(kLocalMask)) enter_block();
    return x ? 0 : (y ? 1 : 2);
  }

  std::int32_t key(int axis) const { return axis == 0 ? kx_ : (axis == 1 ? ky_ : kz_); }
  void set() { miss_words_[word_of_local(lx_, ly_, lz_)] |= bit_of_local(lx_, ly_, lz_); }
  bool hit() const {
    return hit_words_ != nullptr && (hit_words_[word_of_local(lx_, ly_, lz_)] & bit_of_local(lx_, ly_, lz_)) != 0;
  }

 private:
  void enter_block() {
    const BlockId id = block_id_of(kx_ >> kBlockBits, ky_ >> kBlockBits, kz_ >> kBlockBits);
    miss_words_ = misses_.get(id);
    hit_words_ = hits_.find(id);
    lx_ = kx_ & kLocalMask;
    ly_ = ky_ & kLocalMask;
    lz_ = kz_ & kLocalMask;
  }

  const VoxelBits& hits_;
  VoxelBits& misses_;
  float tx_, ty_, tz_;
  const float dx_, dy_, dz_;
  const std::int32_t sx_, sy_, sz_;
  std::int32_t kx_, ky_, kz_;
  std::int32_t lx_ = 0, ly_ = 0, lz_ = 0;
  std::uint64_t* miss_words_ = nullptr;
  const std::uint64_t* hit_words_ = nullptr;
};

}  // namespace

void FreeRayTracer::trace(const Vec3& goal, const VoxelBits& hits, VoxelBits& misses) const {
  Vec3 dir = goal - sensor_;
  float distance = norm(dir);
  dir = dir / distance;
  distance = std::min(distance, max_distance_);
  const Traversal ray(origin_key_, border_, dir, geometry_.edge());
  float total = 0.0f;
  for (int a = 0; a < 3; ++a) total = total + ray.crossings(a, distance);
  std::size_t steps = to_step_count(total);

  Walker at(ray, hits, misses);
  at.set();
  if (!ray.moves()) return;
  if (passthrough_) {
    if (total < 0.0f) steps = 0;
    for (; steps > 0; --steps) {
      at.advance();
      at.set();
    }
  } else {
    bool stopped = at.hit();
    for (; steps > 0 && !stopped; --steps) {
      at.advance();
      at.set();
      stopped = at.hit();
    }
  }
  const std::int32_t stop[3] = {at.key(0), at.key(1), at.key(2)};
  int axis = 0;
  while (std::abs(stop[axis] - at.key(axis)) != compensation_) {
    axis = at.advance();
    at.set();
  }
}

}  // namespace dynbench::dufomap
