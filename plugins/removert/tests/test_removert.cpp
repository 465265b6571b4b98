// Known-answer tests of Removert: the published build's range-image projection, bit for bit,
// and the decisions of run() that depend on its quirks (translation-only poses, |scan - map|,
// the 200 m bound, no map downsampling).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>
#include <vector>

#include <Eigen/Geometry>

#include "removert.hpp"

using dynbench::PointCloud;
using dynbench::Scan;
using dynbench::Sequence;
using dynbench::removert::Config;
using dynbench::removert::RangeImage;
using dynbench::removert::run;
using dynbench::removert::to_spherical;

namespace {

// The build's pixel formula (Removerter.cpp, scan2RangeImg), written as it is there, with libm
// rounding: the reference RangeImage::pixel must equal everywhere.
int build_row(float elevation_deg, float vfov, int rows) {
  return int(std::min(std::max(std::round(rows * (1 - (elevation_deg + (vfov / float(2.0))) / (vfov - float(0.0)))),
                               float(0)),
                      float(rows - 1)));
}
int build_col(float azimuth_deg, float hfov, int cols) {
  return int(std::min(std::max(std::round(cols * ((azimuth_deg + (hfov / float(2.0))) / (hfov - float(0.0)))),
                               float(0)),
                      float(cols - 1)));
}

Eigen::Vector3f at(double range, double elevation_deg, double azimuth_deg) {
  const double e = elevation_deg * M_PI / 180.0;
  const double a = azimuth_deg * M_PI / 180.0;
  return Eigen::Vector3d(range * std::cos(e) * std::cos(a), range * std::cos(e) * std::sin(a), range * std::sin(e))
      .cast<float>();
}

Scan scan_of(std::vector<Eigen::Vector3f> points, const Eigen::Quaterniond& rotation = Eigen::Quaterniond::Identity()) {
  Scan scan;
  scan.cloud.points = std::move(points);
  scan.viewpoint.rotation = rotation;
  return scan;
}

PointCloud cloud_of(std::vector<Eigen::Vector3f> points) {
  PointCloud cloud;
  cloud.points = std::move(points);
  return cloud;
}

}  // namespace

TEST(RangeImage, ShapeFollowsFovTimesResolution) {
  const RangeImage image(50.0, 360.0, 2.5);
  EXPECT_EQ(image.rows(), 125);
  EXPECT_EQ(image.cols(), 900);
  const RangeImage coarse(50.0, 360.0, 2.2);
  EXPECT_EQ(coarse.rows(), 110);
  EXPECT_EQ(coarse.cols(), 792);
  const RangeImage av2(50.0, 360.0, 1.5);
  EXPECT_EQ(av2.rows(), 75);
  EXPECT_EQ(av2.cols(), 540);
}

TEST(RangeImage, KnownPixels) {
  const RangeImage image(50.0, 360.0, 2.0);  // 100 x 720, 0.5 deg per pixel
  // Elevation 0, azimuth 0: the middle row, the middle column.
  EXPECT_EQ(image.pixel(0.0F, 0.0F), 50 * 720 + 360);
  // +25 deg is row 0, -25 deg row 100 clamped to 99; beyond the FOV also clamps.
  EXPECT_EQ(image.pixel(25.0F, 0.0F) / 720, 0);
  EXPECT_EQ(image.pixel(-25.0F, 0.0F) / 720, 99);
  EXPECT_EQ(image.pixel(-60.0F, 0.0F) / 720, 99);
  EXPECT_EQ(image.pixel(60.0F, 0.0F) / 720, 0);
  // Azimuth -180 is column 0, +90 is column 540, -10.2 deg rounds to 360 - 20.4 = 340;
  // +180 is column 720, clamped to 719 (no wrap-around, as in the build).
  EXPECT_EQ(image.pixel(0.0F, -180.0F) % 720, 0);
  EXPECT_EQ(image.pixel(0.0F, 90.0F) % 720, 540);
  EXPECT_EQ(image.pixel(0.0F, -10.2F) % 720, 340);
  EXPECT_EQ(image.pixel(0.0F, 180.0F) % 720, 719);
}

// Points whose row or column the build's float arithmetic puts on the other side of a pixel
// border than exact (double) arithmetic: 125 (1 - (24.4 + 25) / 50) is 1.4999956 in float,
// 1.5000010 in double; 900 (-157 + 180) / 360 is 57.500004 in float, 57.49999999999999 in double.
TEST(RangeImage, FloatArithmeticDecidesBorders) {
  const RangeImage image(50.0, 360.0, 2.5);
  EXPECT_EQ(image.pixel(24.4F, 0.0F) / 900, 1);
  EXPECT_EQ(image.pixel(0.0F, -157.0F) % 900, 58);
}

// Every float near every row and column border of the benchmark's resolutions: the inlined
// rounding equals the build's std::round, including the half-way cases.
TEST(RangeImage, EqualsTheBuildFormulaAtEveryBorder) {
  for (double resolution : {2.5, 2.2, 2.0, 1.5, 1.0, 0.9}) {
    const RangeImage image(50.0, 360.0, resolution);
    const int rows = image.rows();
    const int cols = image.cols();
    for (int k = -2; k <= rows + 2; ++k) {
      float e = static_cast<float>((1.0 - (k + 0.5) / rows) * 50.0 - 25.0);
      for (int step = 0; step < 20; ++step) e = std::nextafter(e, -1e9F);
      for (int step = 0; step < 40; ++step, e = std::nextafter(e, 1e9F)) {
        ASSERT_EQ(image.pixel(e, 0.0F) / cols, build_row(e, 50.0F, rows)) << "resolution " << resolution << " el " << e;
      }
    }
    for (int k = -2; k <= cols + 2; ++k) {
      float a = static_cast<float>((k + 0.5) / cols * 360.0 - 180.0);
      for (int step = 0; step < 20; ++step) a = std::nextafter(a, -1e9F);
      for (int step = 0; step < 40; ++step, a = std::nextafter(a, 1e9F)) {
        ASSERT_EQ(image.pixel(0.0F, a) % cols, build_col(a, 360.0F, cols)) << "resolution " << resolution << " az " << a;
      }
    }
  }
}

TEST(Spherical, OfKnownPoints) {
  const auto s = to_spherical(Eigen::Vector3f(3.0F, 0.0F, 4.0F));
  EXPECT_FLOAT_EQ(s.range, 5.0F);
  EXPECT_NEAR(s.elevation_deg, 53.130102F, 1e-4);
  EXPECT_NEAR(s.azimuth_deg, 0.0F, 1e-6);
  const auto t = to_spherical(Eigen::Vector3f(0.0F, -2.0F, 0.0F));
  EXPECT_NEAR(t.azimuth_deg, -90.0F, 1e-5);
  EXPECT_NEAR(t.elevation_deg, 0.0F, 1e-6);
}

// The build's cart2sph and rad2deg: float atan2 and sqrt, degrees through double. The first
// point's azimuth in degrees is one ulp off when converted by a float factor.
TEST(Spherical, BitForBitTheBuilds) {
  for (const Eigen::Vector3f& p : {Eigen::Vector3f(18.328691482543945F, 28.709693908691406F, 1.0F),
                                   Eigen::Vector3f(0.3F, 7.1F, -1.3F), Eigen::Vector3f(-12.25F, -0.01F, 2.5F),
                                   Eigen::Vector3f(41.7F, -33.3F, 0.77F)}) {
    const float x = p.x(), y = p.y(), z = p.z();
    const auto s = to_spherical(p);
    EXPECT_EQ(s.range, std::sqrt(x * x + y * y + z * z));
    EXPECT_EQ(s.azimuth_deg, static_cast<float>(std::atan2(y, x) * 180.0 / M_PI));
    EXPECT_EQ(s.elevation_deg, static_cast<float>(std::atan2(z, std::sqrt(x * x + y * y)) * 180.0 / M_PI));
  }
}

TEST(FastAtan2, WithinItsErrorBoundEverywhere) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  double worst = 0.0;
  for (int i = 0; i < 1000000; ++i) {
    const double scale = std::pow(10.0, 3.0 * u(rng));
    const double y = u(rng) * scale;
    const double x = u(rng) * scale;
    worst = std::max(worst, std::abs(dynbench::removert::fast_atan2(y, x) - std::atan2(y, x)));
  }
  for (double y : {0.0, -0.0, 1.0, -1.0}) {
    for (double x : {0.0, -0.0, 1.0, -1.0}) {
      if (x == 0.0 && y == 0.0) continue;
      worst = std::max(worst, std::abs(dynbench::removert::fast_atan2(y, x) - std::atan2(y, x)));
    }
  }
  // Half the bound the guards use, leaving the rest for atan2f's own error (~1e-7 rad).
  EXPECT_LT(worst, dynbench::removert::kFastAngleError / 2.0);
  EXPECT_EQ(dynbench::removert::fast_atan2(-0.0, -1.0), -M_PI);  // the -180 deg column, not +180
  EXPECT_TRUE(std::isnan(dynbench::removert::fast_atan2(0.0, 0.0)));
}

// Projection (fast angles, exact ones near borders) bins every point as the build's formula
// does, on random points and on points within 1e-5 deg of a row or column border.
TEST(Projection, EqualsTheBuildsPixelEverywhere) {
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  std::vector<RangeImage> images;
  for (double resolution : {2.5, 2.2, 2.0, 1.5}) images.emplace_back(50.0, 360.0, resolution);
  std::vector<Eigen::Vector3f> points{Eigen::Vector3f(0.0F, 0.0F, 0.0F), Eigen::Vector3f(0.0F, 0.0F, 3.0F),
                                      Eigen::Vector3f(-5.0F, -0.0F, 1.0F), Eigen::Vector3f(-5.0F, 0.0F, 1.0F)};
  for (int i = 0; i < 200000; ++i) {
    const double range = 0.5 + 100.0 * u(rng);
    points.push_back(at(range, -90.0 + 180.0 * u(rng), -180.0 + 360.0 * u(rng)));
    const RangeImage& image = images[static_cast<std::size_t>(i) % images.size()];
    const double row_border = (1.0 - (std::floor(u(rng) * image.rows()) + 0.5) / image.rows()) * 50.0 - 25.0;
    const double col_border = (std::floor(u(rng) * image.cols()) + 0.5) / image.cols() * 360.0 - 180.0;
    const double jitter = 2e-5 * (u(rng) - 0.5);
    points.push_back(at(range, row_border + jitter, -180.0 + 360.0 * u(rng)));
    points.push_back(at(range, -90.0 + 180.0 * u(rng), col_border + jitter));
  }
  for (const Eigen::Vector3f& p : points) {
    const auto s = to_spherical(p);
    dynbench::removert::Projection projection(p);
    ASSERT_EQ(projection.range(), s.range);
    for (const RangeImage& image : images) {
      ASSERT_EQ(projection.pixel(image), image.pixel(s.elevation_deg, s.azimuth_deg))
          << p.transpose() << " at " << image.rows() << " rows";
    }
  }
}

TEST(RangeImage, KeepsTheNearestPointPerPixel) {
  RangeImage image(50.0, 360.0, 1.0);
  const int px = image.pixel(0.0F, 0.0F);
  image.add(px, 10.0F, 1);
  image.add(px, 4.0F, 2);
  image.add(px, 7.0F, 3);
  image.add(px, 4.0F, 4);  // a tie keeps the first
  EXPECT_FLOAT_EQ(image.range(px), 4.0F);
  EXPECT_EQ(image.index(px), 2U);
  RangeImage other(50.0, 360.0, 1.0);
  other.add(px, 3.0F, 9);
  image.merge(other);
  EXPECT_EQ(image.index(px), 9U);
  EXPECT_EQ(image.index(px + 1), RangeImage::kNoPoint);
}

TEST(Config, DefaultsAreWhatTheBuildRuns) {
  const Config c = dynbench::removert::config_from(dynbench::Params::parse("", "params.toml"));
  EXPECT_EQ(c.remove_resolutions, (std::vector<double>{2.5, 2.2, 2.0}));
  EXPECT_EQ(c.downsample_voxel_size, 0.0);
  EXPECT_EQ(c.keyframe_gap, 1);
  EXPECT_FALSE(c.pose_rotation);
  EXPECT_FALSE(c.signed_difference);
  EXPECT_FALSE(c.revert);
}

// A sensor pitched 35 deg up. The build subtracts only the VIEWPOINT translation: in world
// elevation the map point (40 deg, 10 m) and the scan point (30 deg, 20 m) are both above the
// 25 deg FOV, clamped into row 0 of the same column, and the map point is "seen through". In the
// sensor frame (pose_rotation) they are at +5 and -5 deg, in different rows: nothing is removed.
TEST(Run, UsesOnlyThePoseTranslation) {
  const Eigen::Quaterniond pitch_up(Eigen::AngleAxisd(-35.0 * M_PI / 180.0, Eigen::Vector3d::UnitY()));
  ASSERT_GT((pitch_up * Eigen::Vector3d::UnitX()).z(), 0.5);
  Sequence sequence;
  sequence.scans.push_back(scan_of({at(20.0, 30.0, 0.0)}, pitch_up));
  const PointCloud map = cloud_of({at(10.0, 40.0, 0.0), at(20.0, 30.0, 0.0)});
  Config config;
  EXPECT_EQ(run(map, sequence, config).removed, (std::vector<std::uint8_t>{1, 0}));
  config.pose_rotation = true;
  EXPECT_EQ(run(map, sequence, config).removed, (std::vector<std::uint8_t>{0, 0}));
}

// The build compares |scan - map|: a map point behind the scan's point is removed too (it
// matters when the map is not the concatenated scans). signed_difference keeps it.
TEST(Run, RemovesMapPointsBehindTheScanUnlessSigned) {
  Sequence sequence;
  sequence.scans.push_back(scan_of({at(10.0, 0.0, 30.0)}));
  const PointCloud map = cloud_of({at(20.0, 0.0, 30.0), at(10.2, 0.0, 60.0)});
  Config config;
  EXPECT_EQ(run(map, sequence, config).removed, (std::vector<std::uint8_t>{1, 0}));
  config.signed_difference = true;
  EXPECT_EQ(run(map, sequence, config).removed, (std::vector<std::uint8_t>{0, 0}));
}

// Differences of 200 m or more are ignored (kValidDiffUpperBound); 5 % of the scan's range or
// less is static; only a pixel's nearest map point is tested.
TEST(Run, DifferenceBounds) {
  Sequence sequence;
  sequence.scans.push_back(scan_of({at(300.0, 0.0, 0.0), at(150.0, 0.0, 90.0), at(10.0, 0.0, -90.0)}));
  // 295 m nearer: ignored; 145 m: removed; 0.4 m of 10 m: static; 0.8 m behind, but hidden by
  // the static point in its pixel: kept.
  const PointCloud map = cloud_of({at(5.0, 0.0, 0.0), at(5.0, 0.0, 90.0), at(9.6, 0.0, -90.0), at(10.8, 0.0, -90.0)});
  const Config config;
  EXPECT_EQ(run(map, sequence, config).removed, (std::vector<std::uint8_t>{0, 1, 0, 0}));
}

// Without downsampling (the build) only a pixel's nearest map point is tested; the yaml's
// 0.01 m voxels (preset `downsample`) merge the two points 3 mm apart, and both go.
TEST(Run, NoMapDownsamplingByDefault) {
  Sequence sequence;
  sequence.scans.push_back(scan_of({Eigen::Vector3f(20.0F, 0.0F, 0.0F)}));
  const PointCloud map = cloud_of({Eigen::Vector3f(10.001F, 0.0F, 0.0F), Eigen::Vector3f(10.004F, 0.0F, 0.0F)});
  Config config;
  EXPECT_EQ(run(map, sequence, config).removed, (std::vector<std::uint8_t>{1, 0}));
  config.downsample_voxel_size = 0.01;
  EXPECT_EQ(run(map, sequence, config).removed, (std::vector<std::uint8_t>{1, 1}));
}

// Every scan is compared by default (the build ignores the yaml's keyframe_gap 5); the
// verdicts are the union.
TEST(Run, EveryScanByDefault) {
  Sequence sequence;
  for (int i = 0; i < 6; ++i) sequence.scans.push_back(scan_of({at(20.0, 0.0, 10.0 * i)}));
  std::vector<Eigen::Vector3f> ghosts;
  for (int i = 0; i < 6; ++i) ghosts.push_back(at(10.0, 0.0, 10.0 * i));
  const PointCloud map = cloud_of(ghosts);
  Config config;
  const auto all = run(map, sequence, config);
  EXPECT_EQ(all.removed, std::vector<std::uint8_t>(6, 1));
  EXPECT_EQ(all.timings.size(), 6U);
  config.keyframe_gap = 5;
  EXPECT_EQ(run(map, sequence, config).removed, (std::vector<std::uint8_t>{1, 0, 0, 0, 0, 1}));
}
