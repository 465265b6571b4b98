// Known answers for BeautyMap's pieces, worked out by hand from the published build's rules.
#include <gtest/gtest.h>

#include <cstdint>
#include <vector>

#include "beautymap.hpp"

namespace bm = dynbench::beautymap;

TEST(ColumnBits, SetBitsHighestAndGroundIndex) {
  EXPECT_EQ(bm::set_bits(0b1011), (std::vector<int>{0, 1, 3}));
  EXPECT_TRUE(bm::set_bits(0).empty());
  EXPECT_EQ(bm::highest_bit_above_ground(0b1011), 3);
  EXPECT_EQ(bm::highest_bit_above_ground(0b1), 0);  // only ground: log2(1) = 0
  EXPECT_EQ(bm::highest_bit_above_ground(0), 0);
  EXPECT_EQ(bm::highest_bit_above_ground(bm::Column{1} << 30), 30);
  EXPECT_EQ(bm::highest_bit_above_ground((bm::Column{1} << 31) - 2), 30);  // log2(2^31 - 1) < 31
  EXPECT_EQ(bm::ground_bin_below_lowest(0b1100), 1);
  EXPECT_EQ(bm::ground_bin_below_lowest(0b10), 0);
  EXPECT_LT(bm::ground_bin_below_lowest(0b1), 0);  // log2(0) = -inf
  EXPECT_LT(bm::ground_bin_below_lowest(0), 0);
}

TEST(RegisterBins, TwoEmptyBinsEndTheColumn) {
  const bm::Registration r = bm::register_bins({0, 0, 1, 3, 4, 9}, 32);
  EXPECT_EQ(r.bins, 0b11011U);  // bin 2 empty but 3 occupied: go on; 5 and 6 empty: stop
  EXPECT_EQ(r.slot, (std::vector<int>{0, 0, 1, 3, 4, -1}));
  EXPECT_EQ(r.count[0], 2U);
  EXPECT_FALSE(r.overheight);
  const bm::Registration gap = bm::register_bins({0, 3}, 32);
  EXPECT_EQ(gap.bins, 0b1U);
  EXPECT_EQ(gap.slot, (std::vector<int>{0, -1}));
}

TEST(RegisterBins, LeadingEmptyBinsAndNegativeValuesAreSkipped) {
  const bm::Registration r = bm::register_bins({2, 3, -1}, 32);
  EXPECT_EQ(r.bins, 0b1100U);
  EXPECT_EQ(r.slot, (std::vector<int>{2, 3, -1}));
}

TEST(RegisterBins, OverHeightNodeReplacesTheSecondHighestBin) {
  // max_height 8: values >= 7 go to bin 6, whose own points are dropped.
  const bm::Registration r = bm::register_bins({0, 1, 2, 3, 4, 5, 6, 7, 9}, 8);
  EXPECT_TRUE(r.overheight);
  EXPECT_EQ(r.bins, 0b1111111U);
  EXPECT_EQ(r.slot, (std::vector<int>{0, 1, 2, 3, 4, 5, -1, 6, 6}));
  EXPECT_EQ(r.count[6], 2U);
}

TEST(GroundSplit, SubBinsAboveTheEightyFivePercentOneAreDynamic) {
  // cumulative 10, 15, 18 (0.9: reached, stays), 20 -> only sub-bin 4 is dynamic
  EXPECT_EQ(bm::ground_split({0, 10, 5, 3, 2}, 20, 0.85), 0b10000U);
  // 17 / 20 == 0.85 in float64: reached at sub-bin 0, sub-bin 1 is dynamic
  EXPECT_EQ(bm::ground_split({17, 3}, 20, 0.85), 0b10U);
  // a total larger than the sub-bins hold (points past a gap) never reaches the ratio
  EXPECT_EQ(bm::ground_split({5, 5}, 20, 0.85), 0U);
}

TEST(CoarseGround, MedianAndMad) {
  const bm::MedianMad even = bm::median_mad({4.0, 1.0, 3.0, 2.0});
  EXPECT_DOUBLE_EQ(even.median, 2.5);
  EXPECT_DOUBLE_EQ(even.mad, 1.0);
  const bm::MedianMad odd = bm::median_mad({5.0, 1.0, 3.0});
  EXPECT_DOUBLE_EQ(odd.median, 3.0);
  EXPECT_DOUBLE_EQ(odd.mad, 2.0);
}

TEST(CoarseGround, ALowOutlierIsClampedToTheWindowMedian) {
  // 7 x 7 cells of 1 m, one point each at z = 1; cell (6, 6) also has a point 5 m lower. Its
  // window (cells 1..5 x 1..5, 25 valid) has median 5 (above the map bottom) and MAD 0.
  std::vector<Eigen::Vector3f> points;
  for (int x = 0; x < 7; ++x) {
    for (int y = 0; y < 7; ++y) points.emplace_back(x + 0.5F, y + 0.5F, 1.0F);
  }
  points.emplace_back(6.5F, 6.5F, -4.0F);
  const bm::Config config;
  const bm::MapColumns map = bm::encode_map(points, Eigen::Vector3d::Zero(), config);
  ASSERT_EQ(map.order, 7);
  EXPECT_FLOAT_EQ(map.offset.z(), -4.0F);
  const std::size_t c = map.cell(6, 6);
  EXPECT_EQ(map.outlier[c], 1);
  EXPECT_DOUBLE_EQ(map.min_z[c], 5.0);
  EXPECT_DOUBLE_EQ(map.min_z[map.cell(0, 0)], 5.0);
  EXPECT_EQ(map.outlier[map.cell(5, 5)], 0);
  EXPECT_EQ(map.point_bin[points.size() - 1], -1);  // 10 bins below the clamped bottom
  EXPECT_EQ(map.point_bin[points.size() - 2], 0);
  EXPECT_EQ(map.bits[c], 1);
}

TEST(FineGround, SubBinsOfABinAndTheirSplit) {
  // One cell: 17 points at z 0 (sub-bin 0) and 3 at z 0.15 (sub-bin 1) of bin 0; a point at
  // 1.2 m is bin 2 (bin 1 empty, so the column goes on).
  std::vector<Eigen::Vector3f> points(17, Eigen::Vector3f(0.5F, 0.5F, 0.0F));
  for (int i = 0; i < 3; ++i) points.emplace_back(0.5F, 0.5F, 0.15F);
  points.emplace_back(0.5F, 0.5F, 1.2F);
  const bm::MapColumns map = bm::encode_map(points, Eigen::Vector3d::Zero(), bm::Config{});
  ASSERT_EQ(map.order, 1);
  EXPECT_EQ(map.bits[0], 0b101);
  EXPECT_EQ(map.point_sub[0], 0);
  EXPECT_EQ(map.point_sub[17], 1);
  EXPECT_EQ(map.point_bin[20], 2);
  EXPECT_EQ(map.ground_bits_of(0, 0), 0b10U);  // 17/20 = 0.85 reached at sub-bin 0
  // Sub-bins follow the bins' rule: two empty sub-bins end the bin's sub-bins.
  points[17] = points[18] = points[19] = Eigen::Vector3f(0.5F, 0.5F, 0.35F);
  const bm::MapColumns gap = bm::encode_map(points, Eigen::Vector3d::Zero(), bm::Config{});
  EXPECT_EQ(gap.point_sub[17], -1);
  EXPECT_EQ(gap.ground_bits_of(0, 0), 0U);
}

namespace {

bm::QueryWindow flat_window(int order, double viewpoint_z) {
  bm::QueryWindow q;
  q.order = order;
  const std::size_t cells = static_cast<std::size_t>(order) * static_cast<std::size_t>(order);
  q.map_bits.assign(cells, 0);
  q.map_min_z.assign(cells, 0.0);
  q.map_outlier.assign(cells, 0);
  q.scan_bits.assign(cells, 0);
  q.viewpoint_z = viewpoint_z;
  return q;
}

}  // namespace

TEST(ReverseRayCast, AScanBinOnTheLineOfSightProtectsTheTarget) {
  // Target (30, 20), bin 2; sensor cell (20, 20) at 4.5 bins. At x = 24 the ray has gone 4 of 10
  // cells: height int((2 - 4.5) * 4 / 10 + 4.5 + 0.5) = 4.
  bm::QueryWindow q = flat_window(40, 4.5);
  std::vector<bm::Column> trigger(q.map_bits.size(), 0);
  trigger[q.cell(30, 20)] = 0b100;
  q.scan_bits[q.cell(24, 20)] = 0b1000;  // bin 3: below the line
  EXPECT_EQ(bm::reverse_ray_cast(q, trigger)[q.cell(30, 20)], 0);
  q.scan_bits[q.cell(24, 20)] = 0b10000;  // bin 4: on it
  EXPECT_EQ(bm::reverse_ray_cast(q, trigger)[q.cell(30, 20)], 0b100);
}

TEST(ReverseRayCast, CellsNearTheSensorAndBeyondTheTargetDoNotBlock) {
  bm::QueryWindow q = flat_window(40, 4.5);
  std::vector<bm::Column> trigger(q.map_bits.size(), 0);
  trigger[q.cell(30, 20)] = 0b100;
  q.scan_bits[q.cell(23, 20)] = -1;  // 3 cells out: not checked
  q.scan_bits[q.cell(31, 20)] = -1;  // past the target: the ray stops at x = 29
  EXPECT_EQ(bm::reverse_ray_cast(q, trigger)[q.cell(30, 20)], 0);
  q.scan_bits[q.cell(29, 20)] = 0b100;  // 9 of 10 cells: int(-2.5 * 0.9 + 5) = 2
  EXPECT_EQ(bm::reverse_ray_cast(q, trigger)[q.cell(30, 20)], 0b100);
}

TEST(RestorationMask, BlindSquareRangeOfSightAndTopBin) {
  bm::Config config;
  bm::QueryWindow q = flat_window(40, 4.5);
  q.k = 0.0;
  q.scan_bits[q.cell(20, 38)] = 0b0;     // 18 cells out, no scan ground: all protected
  q.scan_bits[q.cell(20, 30)] = 0b1001;  // scan's top bin 3: bins >= 3 protected
  q.scan_bits[q.cell(20, 28)] = 0b1;     // only ground: above the line of sight (int(5.0) = 5)
  const std::vector<bm::Column> mask = bm::restoration_mask(q, config);
  EXPECT_EQ(mask[q.cell(20, 20)], -1);
  EXPECT_EQ(mask[q.cell(17, 17)], -1);  // range(-3, 3)
  EXPECT_NE(mask[q.cell(23, 20)], -1);
  EXPECT_EQ(mask[q.cell(20, 38)], (bm::Column{1} << 32) - 1);
  EXPECT_EQ(mask[q.cell(20, 30)], (bm::Column{1} << 32) - (bm::Column{1} << 3));
  EXPECT_EQ(mask[q.cell(20, 28)], (bm::Column{1} << 32) - (bm::Column{1} << 5));
  q.map_outlier[q.cell(20, 30)] = 1;  // an outlier cell falls back to the line of sight
  EXPECT_EQ(bm::restoration_mask(q, config)[q.cell(20, 30)], (bm::Column{1} << 32) - (bm::Column{1} << 5));
}

TEST(RestorationMask, NegativeLineOfSightTruncatesLikeTheBuild) {
  // 2**32 - 2**-1 as a float, cast to int: 2**32 - 1 (all bins), as for bit 0.
  bm::QueryWindow q = flat_window(40, -3.0);
  q.k = 0.0;
  q.scan_bits[q.cell(20, 28)] = 0b1;
  EXPECT_EQ(bm::restoration_mask(q, bm::Config{})[q.cell(20, 28)], (bm::Column{1} << 32) - 1);
  q.viewpoint_z = -21.2;  // int(-20.7) = -20 -> 2**32 - 2**-20 -> 2**32 - 1
  EXPECT_EQ(bm::restoration_mask(q, bm::Config{})[q.cell(20, 28)], (bm::Column{1} << 32) - 1);
  q.viewpoint_z = -23.2;  // int(-22.7) = -22: 2**32 - 2**-22 rounds to 2**32, bits 0-31 unprotected
  EXPECT_EQ(bm::restoration_mask(q, bm::Config{})[q.cell(20, 28)], bm::Column{1} << 32);
  q.k = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THROW(bm::restoration_mask(q, bm::Config{}), std::domain_error);
}

TEST(Query, ScanColumnsOnTheMapsMinZ) {
  // A 1-cell map at z 0..1; scan points of the same cell at bins 0, 1 and, above the top bin
  // (30), at 31 once: no top bit; then a second, different over-height bin: bit 30.
  std::vector<Eigen::Vector3f> map_points{{0.5F, 0.5F, 0.0F}, {0.5F, 0.5F, 1.0F}, {40.0F, 40.0F, 0.0F}};
  bm::Config config;
  config.dis_range = 4.0;
  const bm::MapColumns map = bm::encode_map(map_points, Eigen::Vector3d::Zero(), config);
  std::vector<Eigen::Vector3f> scan{{0.5F, 0.5F, 0.1F}, {0.5F, 0.5F, 0.6F}, {0.5F, 0.5F, 15.6F}};
  bm::QueryWindow q;
  ASSERT_TRUE(bm::make_query(map, scan, Eigen::Vector3d(2.6, 2.6, 1.0), config, q));
  EXPECT_EQ(q.order, 4);
  EXPECT_EQ(q.start_x, 0);
  EXPECT_EQ(q.scan_bits[q.cell(0, 0)], 0b11);
  scan.emplace_back(0.5F, 0.5F, 16.1F);
  ASSERT_TRUE(bm::make_query(map, scan, Eigen::Vector3d(2.6, 2.6, 1.0), config, q));
  EXPECT_EQ(q.scan_bits[q.cell(0, 0)], 0b11 | (bm::Column{1} << 30));
  // k: the largest dz / dxy from the sensor, x xy_resolution / h_res
  EXPECT_NEAR(q.k, (16.1 - 1.0) / (2.1 * std::sqrt(2.0)) * 2.0, 1e-4);
}
