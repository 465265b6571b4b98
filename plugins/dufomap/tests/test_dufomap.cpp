// DUFOMap's parts with known answers: the key convention, the hit band, the free ray's stop and
// compensation, the traversal against a brute-force voxel/segment intersection, the erosion
// against a brute-force cube test, and the map on a small scene (offline and online answers,
// the same for any thread count).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>
#include <set>
#include <tuple>
#include <vector>

#include "dufomap.hpp"
#include "free_ray_tracer.hpp"
#include "ray_cast.hpp"
#include "void_extraction.hpp"
#include "voxel_bits.hpp"
#include "voxel_key.hpp"

namespace dynbench::dufomap {
namespace {

using Keys = std::vector<VoxelKey>;
using KeySet = std::set<std::tuple<int, int, int>>;

std::tuple<int, int, int> t(const VoxelKey& k) { return {k.x, k.y, k.z}; }

KeySet as_set(const Keys& keys) {
  KeySet s;
  for (const VoxelKey& k : keys) s.insert(t(k));
  return s;
}

Keys free_ray(const VoxelGeometry& g, const Vec3& sensor, const Vec3& goal, int compensation, bool passthrough,
              const KeySet& hits, float max_distance = std::numeric_limits<float>::max()) {
  Keys visited;
  const VoxelKey origin = g.key(sensor);
  cast_free_ray(g, sensor, origin, g.centre(origin) - sensor, goal, max_distance, compensation, passthrough,
                [&hits](const VoxelKey& k) { return hits.count(t(k)) != 0; },
                [&visited](const VoxelKey& k) { visited.push_back(k); });
  return visited;
}

Keys hit_band(const VoxelGeometry& g, const Vec3& sensor, const Vec3& goal, float band, float min_range = 0.2f) {
  Keys visited;
  cast_hit_band(g, sensor, goal, band, min_range, [&visited](const VoxelKey& k) { visited.push_back(k); });
  return visited;
}

TEST(KeyConvention, FloorOfTheDoubleQuotientOfTheFloatCoordinate) {
  const VoxelGeometry g(0.1);
  EXPECT_EQ(g.index(0.0f), 0);
  EXPECT_EQ(g.index(0.05f), 0);
  EXPECT_EQ(g.index(-0.05f), -1);
  EXPECT_EQ(g.index(0.1f), 1);    // 0.1f = 0.10000000149 > 0.1
  EXPECT_EQ(g.index(-0.1f), -2);  // and so -0.1f is just below -0.1
  EXPECT_EQ(g.index(0.7f), 6);    // 0.7f = 0.69999998808 < 0.7
  EXPECT_EQ(g.index(0.3f), 3);    // 0.3f = 0.30000001192 > 0.3
  EXPECT_EQ(g.index(-1234.56f), -12346);
}

TEST(KeyConvention, CentresAreComputedInFloat) {
  const VoxelGeometry g(0.1);
  EXPECT_EQ(g.centre(0), 0.5f * 0.1f);
  EXPECT_EQ(g.centre(6), 6.5f * 0.1f);
  EXPECT_EQ(g.centre(-1), -0.5f * 0.1f);
  EXPECT_EQ(g.centre(1000), 1000.5f * 0.1f);
  // Every centre lies in its own voxel.
  for (int i = -5000; i <= 5000; i += 7) EXPECT_EQ(g.index(g.centre(i)), i) << i;
  EXPECT_EQ(g.edge(), 0.1f);
}

TEST(KeyConvention, TheMapSpans2To18VoxelsEachWay) {
  const VoxelGeometry g(0.1);
  EXPECT_TRUE(g.in_range({26214.0f, -26214.0f, 0.0f}));
  EXPECT_FALSE(g.in_range({26215.0f, 0.0f, 0.0f}));
  EXPECT_FALSE(g.in_range({0.0f, -26215.0f, 0.0f}));
  EXPECT_FALSE(g.in_range({std::nanf(""), 0.0f, 0.0f}));
  EXPECT_FALSE(g.in_range({0.0f, 0.0f, INFINITY}));
}

TEST(HitBand, CoversTheDistanceInFrontOfTheGoalAlongItsRay) {
  const VoxelGeometry g(0.1);
  const Vec3 sensor{0.05f, 0.05f, 0.05f};
  const Vec3 goal = g.centre(VoxelKey{10, 0, 0});
  // 1.05 - 0.2 = 0.85: voxel 8, then 9 and the goal's 10.
  EXPECT_EQ(as_set(hit_band(g, sensor, goal, 0.2f)), (KeySet{{8, 0, 0}, {9, 0, 0}, {10, 0, 0}}));
  EXPECT_EQ(as_set(hit_band(g, sensor, goal, 0.0f)), (KeySet{{10, 0, 0}}));
  EXPECT_EQ(as_set(hit_band(g, sensor, goal, 0.5f)).size(), 6u);  // 0.55 m: voxels 5..10
  // Goals nearer than min_range get no band.
  EXPECT_TRUE(hit_band(g, sensor, goal, 0.2f, 2.0f).empty());
}

TEST(HitBand, ADiagonalBandStepsXBeforeYOnATie) {
  const VoxelGeometry g(0.1);
  const Vec3 sensor{0.05f, 0.05f, 0.05f};
  const Vec3 goal = g.centre(VoxelKey{10, 10, 0});
  // goal - 0.2 * (1, 1, 0) / sqrt(2) = (0.909, 0.909): voxel (9, 9); equal t on x and y.
  const Keys band = hit_band(g, sensor, goal, 0.2f);
  ASSERT_EQ(band.size(), 3u);
  EXPECT_EQ(t(band[0]), std::make_tuple(9, 9, 0));
  EXPECT_EQ(t(band[1]), std::make_tuple(10, 9, 0));
  EXPECT_EQ(t(band[2]), std::make_tuple(10, 10, 0));
}

TEST(FreeRay, StopsInTheFirstBandVoxelThenCompensates) {
  const VoxelGeometry g(0.1);
  const Vec3 sensor{0.05f, 0.05f, 0.05f};
  const Vec3 goal = g.centre(VoxelKey{10, 0, 0});
  const KeySet hits{{5, 0, 0}};
  const auto xs = [](const Keys& keys) {
    std::vector<int> v;
    for (const VoxelKey& k : keys) {
      EXPECT_EQ(k.y, 0);
      EXPECT_EQ(k.z, 0);
      v.push_back(k.x);
    }
    return v;
  };
  EXPECT_EQ(xs(free_ray(g, sensor, goal, 0, false, hits)), (std::vector<int>{0, 1, 2, 3, 4, 5}));
  EXPECT_EQ(xs(free_ray(g, sensor, goal, 1, false, hits)), (std::vector<int>{0, 1, 2, 3, 4, 5, 6}));
  EXPECT_EQ(xs(free_ray(g, sensor, goal, 2, false, hits)), (std::vector<int>{0, 1, 2, 3, 4, 5, 6, 7}));
  // Through the band to the goal, and on past it.
  EXPECT_EQ(xs(free_ray(g, sensor, goal, 1, true, hits)), (std::vector<int>{0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11}));
  // The sensor's own voxel is passed even when it is in a band.
  EXPECT_EQ(xs(free_ray(g, sensor, goal, 0, false, KeySet{{0, 0, 0}})), (std::vector<int>{0}));
  // max_range cuts the ray (then compensation goes on from the cut).
  EXPECT_EQ(xs(free_ray(g, sensor, goal, 1, false, KeySet{}, 0.42f)), (std::vector<int>{0, 1, 2, 3, 4, 5}));
}

TEST(FreeRay, CompensationCountsTheAxisJustStepped) {
  // On a 45 degree ray the steps alternate x, y; compensation d_p stops once the axis just
  // stepped is d_p voxels from the stop: 1 more voxel for d_p = 1, 3 more for d_p = 2.
  const VoxelGeometry g(0.1);
  const Vec3 sensor{0.05f, 0.05f, 0.05f};
  const Vec3 goal = g.centre(VoxelKey{10, 10, 0});
  const KeySet hits{{3, 3, 0}};
  const Keys plain = free_ray(g, sensor, goal, 0, false, hits);
  const Keys path{{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {2, 1, 0}, {2, 2, 0}, {3, 2, 0}, {3, 3, 0}};
  EXPECT_EQ(plain, path);
  Keys one = path;
  one.push_back({4, 3, 0});
  EXPECT_EQ(free_ray(g, sensor, goal, 1, false, hits), one);
  Keys two = one;
  two.push_back({4, 4, 0});
  two.push_back({5, 4, 0});
  EXPECT_EQ(free_ray(g, sensor, goal, 2, false, hits), two);
}

// The length of the segment a-b inside the box [lo, hi] (slab method, in double).
double inside_length(const double a[3], const double b[3], const double lo[3], const double hi[3]) {
  double t0 = 0.0, t1 = 1.0;
  for (int i = 0; i < 3; ++i) {
    const double d = b[i] - a[i];
    if (d == 0.0) {
      if (a[i] < lo[i] || a[i] > hi[i]) return 0.0;
      continue;
    }
    double ta = (lo[i] - a[i]) / d, tb = (hi[i] - a[i]) / d;
    if (ta > tb) std::swap(ta, tb);
    t0 = std::max(t0, ta);
    t1 = std::min(t1, tb);
    if (t0 > t1) return -1.0;
  }
  const double len = std::sqrt((b[0] - a[0]) * (b[0] - a[0]) + (b[1] - a[1]) * (b[1] - a[1]) + (b[2] - a[2]) * (b[2] - a[2]));
  return (t1 - t0) * len;
}

// Voxels the segment certainly passes (more than `margin` inside) and the ones it may touch.
std::pair<KeySet, KeySet> brute_force(const VoxelGeometry& g, const Vec3& from, const Vec3& to, double margin) {
  const double a[3] = {from.x, from.y, from.z}, b[3] = {to.x, to.y, to.z};
  const double res = g.resolution();
  KeySet certain, possible;
  int lo[3], hi[3];
  for (int i = 0; i < 3; ++i) {
    lo[i] = static_cast<int>(std::floor(std::min(a[i], b[i]) / res)) - 1;
    hi[i] = static_cast<int>(std::floor(std::max(a[i], b[i]) / res)) + 1;
  }
  for (int x = lo[0]; x <= hi[0]; ++x) {
    for (int y = lo[1]; y <= hi[1]; ++y) {
      for (int z = lo[2]; z <= hi[2]; ++z) {
        const double blo[3] = {x * res, y * res, z * res}, bhi[3] = {(x + 1) * res, (y + 1) * res, (z + 1) * res};
        const double len = inside_length(a, b, blo, bhi);
        if (len > margin) certain.insert({x, y, z});
        if (len >= -margin) possible.insert({x, y, z});
      }
    }
  }
  return {certain, possible};
}

TEST(Traversal, VisitsTheVoxelsTheSegmentPassesAsABruteForceTestFinds) {
  const VoxelGeometry g(0.1);
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> pos(-8.0f, 8.0f);
  int rays = 0;
  for (int n = 0; n < 400; ++n) {
    const Vec3 sensor{pos(rng), pos(rng), pos(rng) * 0.2f};
    const Vec3 goal{pos(rng), pos(rng), pos(rng) * 0.2f};
    const Keys visited = free_ray(g, sensor, goal, 0, true, {});
    const auto [certain, possible] = brute_force(g, sensor, goal, 1e-4);
    const KeySet got = as_set(visited);
    ASSERT_EQ(got.size(), visited.size()) << "a voxel visited twice, ray " << n;
    for (const auto& k : certain) ASSERT_TRUE(got.count(k)) << "missed a voxel the segment passes, ray " << n;
    for (const auto& k : got) ASSERT_TRUE(possible.count(k)) << "visited a voxel off the segment, ray " << n;
    EXPECT_EQ(visited.front(), g.key(sensor));
    EXPECT_EQ(visited.back(), g.key(goal)) << n;
    for (std::size_t i = 1; i < visited.size(); ++i) {  // face neighbours, one axis at a time
      const int d = std::abs(visited[i].x - visited[i - 1].x) + std::abs(visited[i].y - visited[i - 1].y) +
                    std::abs(visited[i].z - visited[i - 1].z);
      ASSERT_EQ(d, 1) << n;
    }
    ++rays;
  }
  EXPECT_EQ(rays, 400);
}

TEST(Traversal, TheHitBandIsTheSegmentInFrontOfTheGoal) {
  const VoxelGeometry g(0.1);
  std::mt19937 rng(11);
  std::uniform_real_distribution<float> pos(-30.0f, 30.0f);
  for (int n = 0; n < 300; ++n) {
    const Vec3 sensor{pos(rng), pos(rng), 1.7f};
    const Vec3 goal = g.centre(g.key({pos(rng), pos(rng), pos(rng) * 0.1f}));
    Vec3 dir = goal - sensor;
    dir = dir / norm(dir);
    const Vec3 start = goal - dir * 0.2f;
    const Keys band = hit_band(g, sensor, goal, 0.2f, 0.0f);
    const auto [certain, possible] = brute_force(g, start, goal, 1e-4);
    const KeySet got = as_set(band);
    for (const auto& k : certain) ASSERT_TRUE(got.count(k)) << n;
    for (const auto& k : got) ASSERT_TRUE(possible.count(k)) << n;
    EXPECT_EQ(band.back(), g.key(goal));
  }
}

VoxelBits bits_of(const KeySet& keys);
KeySet keys_of(const VoxelBits& bits);

TEST(FreeRayTracer, VisitsWhatTheReferenceTraversalVisits) {
  // The specialised tracer against cast_free_ray, on long rays through random hit voxels
  // (crossing many blocks, both signs of every axis), for each compensation and passthrough.
  const VoxelGeometry g(0.1);
  std::mt19937 rng(5);
  std::uniform_real_distribution<float> pos(-40.0f, 40.0f);
  std::uniform_int_distribution<int> cell(-400, 400), low(-30, 30);
  KeySet hit_keys;
  for (int i = 0; i < 200000; ++i) hit_keys.insert({cell(rng), cell(rng), low(rng)});
  const VoxelBits hits = bits_of(hit_keys);
  for (bool passthrough : {false, true}) {
    for (int compensation : {0, 1, 2, 4}) {
      const Vec3 sensor{pos(rng), pos(rng), 1.73f};
      const FreeRayTracer tracer(g, sensor, 35.0f, compensation, passthrough);
      VoxelBits fast;
      KeySet reference;
      for (int n = 0; n < 300; ++n) {
        const Vec3 goal{pos(rng), pos(rng), pos(rng) * 0.05f};
        tracer.trace(goal, hits, fast);
        for (const VoxelKey& k : free_ray(g, sensor, goal, compensation, passthrough, hit_keys, 35.0f)) reference.insert(t(k));
      }
      EXPECT_EQ(keys_of(fast), reference) << "compensation " << compensation << " passthrough " << passthrough;
      EXPECT_GT(reference.size(), 3000u);
    }
  }
}

VoxelBits bits_of(const KeySet& keys) {
  VoxelBits bits;
  for (const auto& [x, y, z] : keys) bits.set({x, y, z});
  return bits;
}

KeySet keys_of(const VoxelBits& bits) {
  KeySet keys;
  for_each_voxel(bits, [&keys](const VoxelKey& k) { keys.insert(t(k)); });
  return keys;
}

KeySet cube(int x0, int y0, int z0, int side) {
  KeySet keys;
  for (int x = x0; x < x0 + side; ++x)
    for (int y = y0; y < y0 + side; ++y)
      for (int z = z0; z < z0 + side; ++z) keys.insert({x, y, z});
  return keys;
}

KeySet extract(const KeySet& misses, const KeySet& hits, int radius, int threads = 1) {
  VoidExtractor extractor;
  VoxelBits out;
  extractor.extract(bits_of(misses), bits_of(hits), radius, out, threads);
  return keys_of(out);
}

TEST(Erosion, AFreeCubeLosesItsSurfaceLayerPerVoxelOfDp) {
  // 7^3 free voxels straddling brick and block borders on all three axes (x 29..35, y 62..68,
  // z -3..3).
  const KeySet free_space = cube(29, 62, -3, 7);
  EXPECT_EQ(extract(free_space, {}, 0), free_space);
  EXPECT_EQ(extract(free_space, {}, 1), cube(30, 63, -2, 5));
  EXPECT_EQ(extract(free_space, {}, 2), cube(31, 64, -1, 3));
  EXPECT_EQ(extract(free_space, {}, 3), cube(32, 65, 0, 1));
  EXPECT_TRUE(extract(free_space, {}, 4).empty());
  // A hit-band voxel is never void, but still counts as free for its neighbours.
  KeySet inner = cube(30, 63, -2, 5);
  inner.erase({32, 65, 0});
  EXPECT_EQ(extract(free_space, {{32, 65, 0}}, 1), inner);
  // Hits outside the free space change nothing.
  EXPECT_EQ(extract(free_space, {{0, 0, 0}, {28, 62, -3}}, 1), cube(30, 63, -2, 5));
  // A 9^3 cube loses 4 layers at d_p = 4.
  EXPECT_EQ(extract(cube(-5, -5, -5, 9), {}, 4), cube(-1, -1, -1, 1));
}

TEST(Erosion, MatchesABruteForceCubeTest) {
  std::mt19937 rng(3);
  std::uniform_int_distribution<int> coord(-20, 20);
  std::bernoulli_distribution hit(0.05);
  KeySet misses, hits;
  // Dense blobs (so that erosion leaves something) around random centres, some voxels hit.
  for (int blob = 0; blob < 30; ++blob) {
    const int cx = coord(rng) * 4, cy = coord(rng), cz = coord(rng);
    for (const auto& k : cube(cx, cy, cz, 9)) {
      misses.insert(k);
      if (hit(rng)) hits.insert(k);
    }
  }
  for (int radius = 0; radius <= 5; ++radius) {
    const int r = std::min(radius, kMaxErosion);  // the published code stops at 4
    KeySet expected;
    for (const auto& k : misses) {
      if (hits.count(k)) continue;
      bool all = true;
      for (int dx = -r; dx <= r && all; ++dx)
        for (int dy = -r; dy <= r && all; ++dy)
          for (int dz = -r; dz <= r && all; ++dz)
            all = misses.count({std::get<0>(k) + dx, std::get<1>(k) + dy, std::get<2>(k) + dz}) != 0;
      if (all) expected.insert(k);
    }
    EXPECT_EQ(extract(misses, hits, radius), expected) << "radius " << radius;
    EXPECT_EQ(extract(misses, hits, radius, 3), expected) << "radius " << radius << ", 3 threads";
    if (radius <= 2) {
      EXPECT_FALSE(expected.empty());
    }
  }
}

// A wall at x = 10 seen from the origin, and a box standing at x = 5 in one scan only.
std::vector<Eigen::Vector3f> wall(bool with_box) {
  std::vector<Eigen::Vector3f> points;
  for (float y = -3.0f; y <= 3.0f; y += 0.03f)
    for (float z = -1.5f; z <= 1.5f; z += 0.03f) points.emplace_back(10.0f, y, z);
  if (with_box) {
    for (float y = -0.3f; y <= 0.3f; y += 0.03f)
      for (float z = -0.3f; z <= 0.3f; z += 0.03f) points.emplace_back(5.0f, y, z);
  }
  return points;
}

TEST(DufoMap, ABoxSeenThroughInAnotherScanIsSeenFreeTheWallIsNot) {
  Settings settings;
  settings.threads = 1;
  DufoMap map(settings);
  const Eigen::Vector3d origin(0.0, 0.05, 0.05);
  map.integrate(wall(true), origin);
  const Eigen::Vector3f box(5.0f, 0.01f, 0.01f), wall_point(10.0f, 0.01f, 0.01f);
  // After its own scan the box is static (DUFOMap*: nothing seen through it yet) ...
  EXPECT_FALSE(map.seen_free(box));
  map.integrate(wall(false), origin);
  // ... and once the sensor sees the wall behind it, its voxel is void for good.
  EXPECT_TRUE(map.seen_free(box));
  EXPECT_FALSE(map.seen_free(wall_point));
  map.integrate(wall(true), origin);  // sticky: the box coming back changes nothing
  EXPECT_TRUE(map.seen_free(box));
  // The free space in front of the wall is void, the voxels next to the wall are not (hit band
  // d_s = 0.2 m, then one voxel of erosion).
  EXPECT_TRUE(map.seen_free(Eigen::Vector3f(8.0f, 0.5f, 0.5f)));
  EXPECT_FALSE(map.seen_free(Eigen::Vector3f(9.85f, 0.01f, 0.01f)));
  EXPECT_TRUE(map.accepted(box, origin));
  EXPECT_FALSE(map.accepted(Eigen::Vector3f(0.1f, 0.05f, 0.05f), origin));  // within min_range
  EXPECT_FALSE(map.accepted(Eigen::Vector3f(NAN, 0.0f, 0.0f), origin));
}

TEST(DufoMap, TheMapIsTheSameForAnyThreadCount) {
  std::vector<VoxelBits> results;
  for (int threads : {1, 2, 3}) {
    Settings settings;
    settings.threads = threads;
    DufoMap map(settings);
    map.integrate(wall(true), Eigen::Vector3d(0.0, 0.05, 0.05));
    map.integrate(wall(false), Eigen::Vector3d(0.5, -0.3, 0.1));
    std::size_t seen = 0;
    for (float x = 0.0f; x < 10.5f; x += 0.1f)
      for (float y = -3.0f; y < 3.0f; y += 0.1f) seen += map.seen_free(Eigen::Vector3f(x, y, 0.02f));
    EXPECT_GT(seen, 1000u);
    static std::size_t first_count = 0, first_seen = 0;
    if (threads == 1) {
      first_count = map.seen_free_count();
      first_seen = seen;
    } else {
      EXPECT_EQ(map.seen_free_count(), first_count) << threads;
      EXPECT_EQ(seen, first_seen) << threads;
    }
  }
}

}  // namespace
}  // namespace dynbench::dufomap
