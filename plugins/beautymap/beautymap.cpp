#include "beautymap.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <limits>
#include <stdexcept>
#include <string>

#include "dynbench/file_error.hpp"
#include "dynbench/pcd_io.hpp"
#include "dynbench/prior_map.hpp"
#include "dynbench/threads.hpp"
#include "dynbench/timer.hpp"

namespace dynbench::beautymap {

namespace {

// NumPy's astype(int) of a float64 on x86-64: truncation towards zero, and INT64_MIN for NaN,
// infinities and values out of range (what cvttsd2si returns), e.g. log2(0) = -inf.
std::int64_t as_int(double v) {
  if (!(v > -9.2e18 && v < 9.2e18)) return std::numeric_limits<std::int64_t>::min();
  return static_cast<std::int64_t>(v);
}

// 2**max_height - 2**bit as the build computes it: Python ints for bit >= 0, a float (then cast
// to the int matrix by truncation) for a negative bit.
Column top_bits_from(int max_height, std::int64_t bit) {
  if (bit >= 0) return (Column{1} << max_height) - (Column{1} << bit);
  const double bit_value = bit < -1100 ? 0.0 : std::ldexp(1.0, static_cast<int>(bit));
  return static_cast<Column>(std::ldexp(1.0, max_height) - bit_value);
}

int popcount(std::uint64_t v) { return __builtin_popcountll(v); }

}  // namespace

double Config::sub_bin_height() const {
  return std::max(min_z_res, h_res / static_cast<double>(max_height - 1));
}

Config config_from(const Params& params) {
  const Config d;
  Config c;
  c.dis_range = params.get_double("dis_range", d.dis_range);
  c.xy_resolution = params.get_double("xy_resolution", d.xy_resolution);
  c.h_res = params.get_double("h_res", d.h_res);
  const std::int64_t max_height = params.get_int("max_height", d.max_height);
  c.min_z_res = params.get_double("min_z_res", d.min_z_res);
  c.ground_ratio = params.get_double("ground_ratio", d.ground_ratio);
  c.range_of_sight = params.get_double("range_of_sight", d.range_of_sight);
  c.blind_range = params.get_double("blind_range", d.blind_range);
  const std::int64_t window = params.get_int("median_window", d.median_window);
  c.median_valid_share = params.get_double("median_valid_share", d.median_valid_share);
  c.mad_factor = params.get_double("mad_factor", d.mad_factor);
  if (!(c.xy_resolution > 0.0)) params.reject("xy_resolution", "must be > 0");
  if (!(c.dis_range >= c.xy_resolution && c.dis_range / c.xy_resolution <= 100000.0)) {
    params.reject("dis_range", "must be at least one cell (>= xy_resolution) and at most 100000 cells");
  }
  if (!(c.min_z_res > 0.0)) params.reject("min_z_res", "must be > 0");
  if (!(c.h_res > c.min_z_res)) {
    params.reject("h_res", "must be > min_z_res (the published build needs a finer sub-bin level)");
  }
  if (max_height < 4 || max_height > 62) params.reject("max_height", "must be in [4, 62]");
  c.max_height = static_cast<int>(max_height);
  if (!(c.ground_ratio >= 0.0 && c.ground_ratio <= 1.0)) params.reject("ground_ratio", "must be in [0, 1]");
  if (!(c.range_of_sight >= 0.0)) params.reject("range_of_sight", "must be >= 0");
  if (!(c.blind_range >= 0.0)) params.reject("blind_range", "must be >= 0");
  if (window < 0 || window > 100) params.reject("median_window", "must be in [0, 100]");
  c.median_window = static_cast<int>(window);
  if (!(c.median_valid_share >= 0.0 && c.median_valid_share <= 1.0)) {
    params.reject("median_valid_share", "must be in [0, 1]");
  }
  if (!(c.mad_factor >= 0.0)) params.reject("mad_factor", "must be >= 0");
  return c;
}

std::vector<int> set_bits(Column column) {
  std::vector<int> bits;
  auto t = static_cast<std::uint64_t>(column);
  while (t != 0) {
    bits.push_back(__builtin_ctzll(t));
    t &= t - 1;
  }
  return bits;
}

int highest_bit_above_ground(Column column) {
  const Column no_ground = column & Column{-2};
  return static_cast<int>(as_int(std::log2(static_cast<double>(no_ground + 1))));
}

int ground_bin_below_lowest(Column column) {
  const std::uint64_t lowest = static_cast<std::uint64_t>(column) & (~static_cast<std::uint64_t>(column) + 1);
  const std::uint64_t below = lowest >> 1;
  if (below == 0) return -1;
  return __builtin_ctzll(below);
}

Registration register_bins(const std::vector<std::int64_t>& values, int max_height) {
  // present[i]: some value equals i (i <= max_height); over: some value >= max_height - 1.
  std::vector<std::uint8_t> present(static_cast<std::size_t>(max_height) + 1, 0);
  bool over = false;
  for (std::int64_t v : values) {
    if (v >= 0 && v <= max_height) present[static_cast<std::size_t>(v)] = 1;
    if (v >= max_height - 1) over = true;
  }
  Registration r;
  r.count.assign(static_cast<std::size_t>(max_height), 0);
  bool started = false;
  bool overheight = false;
  for (int i = 0; i < max_height; ++i) {
    if (i == max_height - 1 && over) {
      r.bins |= std::uint64_t{1} << (max_height - 2);
      overheight = true;
      r.overheight = true;
    } else if (!present[static_cast<std::size_t>(i)]) {
      if (started && !present[static_cast<std::size_t>(i) + 1]) break;
    } else {
      r.bins |= std::uint64_t{1} << i;
      started = true;
    }
  }
  r.slot.resize(values.size());
  for (std::size_t p = 0; p < values.size(); ++p) {
    const std::int64_t v = values[p];
    int slot = -1;
    if (overheight && v >= max_height - 1) {
      slot = max_height - 2;
    } else if (v >= 0 && v < max_height - 1 && ((r.bins >> v) & 1U) != 0 && !(overheight && v == max_height - 2)) {
      // (bin max_height - 2 was replaced by the over-height node: its own points are in none)
      slot = static_cast<int>(v);
    }
    r.slot[p] = slot;
    if (slot >= 0) ++r.count[static_cast<std::size_t>(slot)];
  }
  return r;
}

std::uint64_t ground_split(const std::vector<std::uint32_t>& sub_counts, std::uint32_t total, double ratio) {
  std::uint64_t triggered = 0;
  std::uint64_t cumulative = 0;
  bool reached = false;
  for (std::size_t k = 0; k < sub_counts.size(); ++k) {
    if (sub_counts[k] == 0) continue;
    cumulative += sub_counts[k];
    if (static_cast<double>(cumulative) * 1.0 / static_cast<double>(total) >= ratio) {
      if (reached) triggered |= std::uint64_t{1} << k;
      reached = true;
    }
  }
  return triggered;
}

MedianMad median_mad(std::vector<double> values) {
  const auto median = [](std::vector<double>& v) {
    const std::size_t n = v.size();
    const std::size_t mid = n / 2;
    std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(mid), v.end());
    const double upper = v[mid];
    if (n % 2 == 1) return upper;
    const double lower = *std::max_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(mid));
    return (lower + upper) / 2.0;
  };
  MedianMad m;
  m.median = median(values);
  for (double& v : values) v = std::abs(v - m.median);
  m.mad = median(values);
  return m;
}

std::uint64_t MapColumns::ground_bits_of(std::size_t cell, int bin) const {
  const std::uint64_t below = static_cast<std::uint64_t>(bits[cell]) & ((std::uint64_t{1} << bin) - 1);
  return ground_bits[bin_begin[cell] + static_cast<std::size_t>(popcount(below))];
}

MapColumns encode_map(const std::vector<Eigen::Vector3f>& points, const Eigen::Vector3d& viewpoint,
                      const Config& config) {
  const double ux = config.xy_resolution;
  const double uz = config.h_res;
  const int max_height = config.max_height;
  const std::size_t n = points.size();
  MapColumns map;
  map.point_cell.assign(n, MapColumns::kNone);
  map.point_bin.assign(n, -1);
  map.point_sub.assign(n, -1);

  // The hotfix: map points += VIEWPOINT translation (float64 sum stored in the float32 array).
  const auto shifted = [&](const Eigen::Vector3f& p) {
    Eigen::Vector3f s;
    for (int a = 0; a < 3; ++a) s[a] = static_cast<float>(static_cast<double>(p[a]) + viewpoint[a]);
    return s;
  };
  Eigen::Vector3f lo = Eigen::Vector3f::Constant(std::numeric_limits<float>::infinity());
  bool any = false;
  for (std::size_t i = 0; i < n; ++i) {
    if (!points[i].allFinite()) continue;
    lo = lo.cwiseMin(shifted(points[i]));
    any = true;
  }
  if (!any) return map;
  map.offset = lo;
  // Non-negative coordinates, float32 as the build's array.
  std::vector<Eigen::Vector3f> local(n);
  float max_x = 0.0F;
  float max_y = 0.0F;
  float min_x = std::numeric_limits<float>::infinity();
  float min_y = std::numeric_limits<float>::infinity();
  for (std::size_t i = 0; i < n; ++i) {
    if (!points[i].allFinite()) continue;
    local[i] = shifted(points[i]) - lo;
    max_x = std::max(max_x, local[i].x());
    max_y = std::max(max_y, local[i].y());
    min_x = std::min(min_x, local[i].x());
    min_y = std::min(min_y, local[i].y());
  }
  const double extent_x = static_cast<double>(max_x - min_x) / ux;
  const double extent_y = static_cast<double>(max_y - min_y) / config.xy_resolution;
  const std::int64_t order = as_int(extent_y > extent_x ? extent_y : extent_x) + 1;
  if (order < 1 || order > 200000) {
    throw std::runtime_error("the prior map spans " + std::to_string(order) + " cells per side at " +
                             std::to_string(ux) + " m; at most 200000 are supported");
  }
  map.order = static_cast<int>(order);
  const std::size_t cells = static_cast<std::size_t>(order) * static_cast<std::size_t>(order);
  map.min_z.assign(cells, 0.0);
  map.outlier.assign(cells, 0);
  map.bits.assign(cells, 0);
  map.occupied.assign(cells, 0);

  // Points by cell (x major, then y), then by their z index from the map bottom, then by index:
  // the build's np.lexsort order, which decides which points a mismatched over-height node gets.
  std::vector<std::int64_t> z_index(n, 0);
  std::vector<std::uint32_t> cell_count(cells + 1, 0);
  for (std::size_t i = 0; i < n; ++i) {
    if (!points[i].allFinite()) continue;
    const std::int64_t x = as_int(static_cast<double>(local[i].x()) / ux);
    const std::int64_t y = as_int(static_cast<double>(local[i].y()) / config.xy_resolution);
    if (x < 0 || y < 0 || x >= order || y >= order) continue;
    z_index[i] = as_int(static_cast<double>(local[i].z()) / uz);
    map.point_cell[i] = static_cast<std::uint32_t>(map.cell(static_cast<int>(x), static_cast<int>(y)));
    ++cell_count[map.point_cell[i] + 1];
  }
  for (std::size_t c = 0; c < cells; ++c) cell_count[c + 1] += cell_count[c];
  std::vector<std::uint32_t> sorted(cell_count[cells]);
  {
    std::vector<std::uint32_t> next(cell_count.begin(), cell_count.end() - 1);
    for (std::size_t i = 0; i < n; ++i) {
      if (map.point_cell[i] != MapColumns::kNone) sorted[next[map.point_cell[i]]++] = static_cast<std::uint32_t>(i);
    }
  }

  // Coarse ground, cell by cell in that order: the window holds cells already done, with their
  // clamped min z.
  const int window = config.median_window;
  const auto needed = static_cast<std::size_t>(as_int(static_cast<double>(window * window) * config.median_valid_share));
  std::vector<double> neighbours;
  std::vector<std::int64_t> bin_values;
  for (int x = 0; x < map.order; ++x) {
    for (int y = 0; y < map.order; ++y) {
      const std::size_t c = map.cell(x, y);
      const std::uint32_t b = cell_count[c];
      const std::uint32_t e = cell_count[c + 1];
      if (b == e) continue;
      double min_z = std::numeric_limits<double>::infinity();
      for (std::uint32_t s = b; s < e; ++s) min_z = std::min(min_z, static_cast<double>(local[sorted[s]].z()));
      neighbours.clear();
      for (int wx = std::max(0, x - window); wx < x; ++wx) {
        for (int wy = std::max(0, y - window); wy < y; ++wy) {
          const std::size_t w = map.cell(wx, wy);
          if (map.occupied[w]) neighbours.push_back(map.min_z[w]);
        }
      }
      if (!neighbours.empty() && neighbours.size() >= needed) {
        const MedianMad m = median_mad(neighbours);
        if (min_z < m.median - config.mad_factor * m.mad) {
          min_z = m.median - config.mad_factor * m.mad;
          map.outlier[c] = 1;
        } else if (min_z > m.median + config.mad_factor * m.mad) {
          min_z = m.median + config.mad_factor * m.mad;
        }
      }
      map.min_z[c] = min_z;
      map.occupied[c] = 1;
      // The cell's bins (their number sizes its entries of ground_bits below).
      bin_values.clear();
      for (std::uint32_t s = b; s < e; ++s) {
        bin_values.push_back(as_int((static_cast<double>(local[sorted[s]].z()) - min_z) / uz));
      }
      map.bits[c] = static_cast<Column>(register_bins(bin_values, max_height).bins);
    }
  }
  map.bin_begin.assign(cells + 1, 0);
  for (std::size_t c = 0; c < cells; ++c) {
    map.bin_begin[c + 1] = map.bin_begin[c] + static_cast<std::uint32_t>(popcount(static_cast<std::uint64_t>(map.bits[c])));
  }
  map.ground_bits.assign(map.bin_begin[cells], 0);

  // Bins and sub-bins of every cell (independent per cell).
  const double sub_height = config.sub_bin_height();
#pragma omp parallel for schedule(dynamic, 64)
  for (std::int64_t ci = 0; ci < static_cast<std::int64_t>(cells); ++ci) {
    const auto c = static_cast<std::size_t>(ci);
    const std::uint32_t b = cell_count[c];
    const std::uint32_t e = cell_count[c + 1];
    if (b == e) continue;
    std::stable_sort(sorted.begin() + b, sorted.begin() + e,
                     [&](std::uint32_t p, std::uint32_t q) { return z_index[p] < z_index[q]; });
    const double min_z = map.min_z[c];
    const std::uint32_t size = e - b;
    std::vector<double> z(size);
    std::vector<std::int64_t> bin_of(size);
    for (std::uint32_t s = b; s < e; ++s) {
      z[s - b] = static_cast<double>(local[sorted[s]].z());
      bin_of[s - b] = as_int((z[s - b] - min_z) / uz);
    }
    const Registration bins = register_bins(bin_of, max_height);
    for (std::uint32_t s = b; s < e; ++s) map.point_bin[sorted[s]] = static_cast<std::int8_t>(bins.slot[s - b]);
    // Positions by bin value, in cell order (a counting sort): bins 0 .. max_height - 2, then
    // every value >= max_height - 1 together.
    std::vector<std::uint32_t> bucket_begin(static_cast<std::size_t>(max_height) + 1, 0);
    const auto bucket = [&](std::int64_t v) { return v < 0 ? -1 : static_cast<int>(std::min<std::int64_t>(v, max_height - 1)); };
    for (std::int64_t v : bin_of) {
      const int k = bucket(v);
      if (k >= 0) ++bucket_begin[static_cast<std::size_t>(k) + 1];
    }
    for (int k = 0; k < max_height; ++k) bucket_begin[k + 1] += bucket_begin[k];
    std::vector<std::uint32_t> by_bin(bucket_begin[static_cast<std::size_t>(max_height)]);
    {
      std::vector<std::uint32_t> next(bucket_begin.begin(), bucket_begin.end() - 1);
      for (std::uint32_t p = 0; p < size; ++p) {
        const int k = bucket(bin_of[p]);
        if (k >= 0) by_bin[next[static_cast<std::size_t>(k)]++] = p;
      }
    }
    std::vector<std::int64_t> sub_of;  // the sub-bin values the node was given
    for (int bin : set_bits(static_cast<Column>(bins.bins))) {
      // The over-height node (bin max_height - 2, made at step max_height - 1) holds the points
      // of bins >= max_height - 1 but is given the sub-bins of bin max_height - 1 only.
      const bool over = bins.overheight && bin == max_height - 2;
      const int step = over ? max_height - 1 : bin;
      const double base = static_cast<double>(step) * uz;
      const std::uint32_t* members = by_bin.data() + bucket_begin[static_cast<std::size_t>(step)];
      const std::uint32_t count = bucket_begin[static_cast<std::size_t>(step) + 1] - bucket_begin[static_cast<std::size_t>(step)];
      sub_of.clear();
      for (std::uint32_t q = 0; q < count; ++q) {
        if (bin_of[members[q]] != step) continue;
        sub_of.push_back(as_int(((z[members[q]] - base) - min_z) / sub_height));
      }
      const Registration subs = register_bins(sub_of, max_height);
      for (std::uint32_t q = 0; q < count; ++q) {
        const int slot = q < subs.slot.size() ? subs.slot[q] : -1;
        map.point_sub[sorted[b + members[q]]] = static_cast<std::int8_t>(slot);
      }
      map.ground_bits[map.bin_begin[c] + static_cast<std::size_t>(popcount(bins.bins & ((std::uint64_t{1} << bin) - 1)))] =
          ground_split(subs.count, count, config.ground_ratio);
    }
  }
  return map;
}

bool make_query(const MapColumns& map, const std::vector<Eigen::Vector3f>& scan_points,
                const Eigen::Vector3d& viewpoint, const Config& config, QueryWindow& q) {
  const double ux = config.xy_resolution;
  const double uy = config.xy_resolution;
  const double uz = config.h_res;
  const int max_height = config.max_height;
  q.order = static_cast<int>(as_int(config.dis_range / ux));
  const Eigen::Vector3d offset = map.offset.cast<double>();
  const Eigen::Vector3d centre = viewpoint - offset;

  // The scan as the build holds it: += VIEWPOINT at reading, -= VIEWPOINT again (the hotfix's
  // round trip through float32), minus the map offset in float32.
  std::vector<Eigen::Vector3f> local;
  local.reserve(scan_points.size());
  bool have_slope = false;
  double slope = 0.0;
  for (const Eigen::Vector3f& p : scan_points) {
    if (!p.allFinite()) continue;
    Eigen::Vector3f s;
    for (int a = 0; a < 3; ++a) {
      const auto read = static_cast<float>(static_cast<double>(p[a]) + viewpoint[a]);
      const auto back = static_cast<float>(static_cast<double>(read) - viewpoint[a]);
      s[a] = back - map.offset[a];
    }
    local.push_back(s);
    // The largest elevation slope, with Python's max(): the first value, then strictly larger.
    const double dx = static_cast<double>(s.x()) - centre.x();
    const double dy = static_cast<double>(s.y()) - centre.y();
    const double dz = static_cast<double>(s.z()) - centre.z();
    const double value = dz / std::sqrt(dx * dx + dy * dy);
    if (!have_slope) {
      slope = value;
      have_slope = true;
    } else if (value > slope) {
      slope = value;
    }
  }
  q.k = slope * ux / uz;

  const double start_x = static_cast<double>(as_int(centre.x())) - q.order / 2.0 * ux;
  const double start_y = static_cast<double>(as_int(centre.y())) - q.order / 2.0 * uy;
  q.start_x = static_cast<int>(as_int(start_x / ux));
  q.start_y = static_cast<int>(as_int(start_y / uy));

  // The map's matrices cut to the window (cells outside the map are empty).
  const std::size_t cells = static_cast<std::size_t>(q.order) * static_cast<std::size_t>(q.order);
  q.map_bits.assign(cells, 0);
  q.map_min_z.assign(cells, 0.0);
  q.map_outlier.assign(cells, 0);
  q.scan_bits.assign(cells, 0);
  for (int i = 0; i < q.order; ++i) {
    const int x = q.start_x + i;
    if (x < 0 || x >= map.order) continue;
    for (int j = 0; j < q.order; ++j) {
      const int y = q.start_y + j;
      if (y < 0 || y >= map.order) continue;
      const std::size_t m = map.cell(x, y);
      q.map_bits[q.cell(i, j)] = map.bits[m];
      q.map_min_z[q.cell(i, j)] = map.min_z[m];
      q.map_outlier[q.cell(i, j)] = map.outlier[m];
    }
  }

  // The scan's columns on the map's min z: bins 0 .. max_height - 2; the top bin is set only
  // when two different bins above it are occupied (the build's searchsorted test).
  constexpr std::int64_t kNoValue = std::numeric_limits<std::int64_t>::min();
  std::vector<std::int64_t> first_over(cells, kNoValue);
  std::vector<std::uint8_t> two_over(cells, 0);
  const double width_x = q.order * ux;
  const double width_y = q.order * uy;
  bool any = false;
  for (const Eigen::Vector3f& s : local) {
    const double px = static_cast<double>(s.x()) - start_x;
    const double py = static_cast<double>(s.y()) - start_y;
    if (!(px >= 0.0 && py >= 0.0 && px < width_x && py < width_y)) continue;
    any = true;
    const std::int64_t i = as_int(px / ux);
    const std::int64_t j = as_int(py / uy);
    if (i >= q.order || j >= q.order) continue;  // px / ux rounded up to the border
    const std::size_t c = q.cell(static_cast<int>(i), static_cast<int>(j));
    const std::int64_t v = as_int((static_cast<double>(s.z()) - q.map_min_z[c]) / uz);
    if (v >= 0 && v <= max_height - 2) {
      q.scan_bits[c] |= Column{1} << v;
    } else if (v > max_height - 2) {
      if (first_over[c] == kNoValue) {
        first_over[c] = v;
      } else if (first_over[c] != v) {
        two_over[c] = 1;
      }
    }
  }
  if (!any) return false;
  for (std::size_t c = 0; c < cells; ++c) {
    if (two_over[c]) q.scan_bits[c] |= Column{1} << (max_height - 2);
  }
  const int middle = q.order / 2;
  q.viewpoint_z = (centre.z() - q.map_min_z[q.cell(middle, middle)]) / uz + 0.5;
  return true;
}

std::vector<Column> restoration_mask(const QueryWindow& q, const Config& config) {
  const int r = q.order;
  const int max_height = config.max_height;
  const double half = r / 2.0;
  const double sight = config.range_of_sight / config.xy_resolution;
  const double sight2 = sight * sight;
  const Column all_bins = (Column{1} << max_height) - 1;
  std::vector<Column> mask(static_cast<std::size_t>(r) * static_cast<std::size_t>(r), 0);
  for (int i = 0; i < r; ++i) {
    for (int j = 0; j < r; ++j) {
      const std::size_t c = q.cell(i, j);
      const Column scan = q.scan_bits[c];
      const int top = highest_bit_above_ground(scan);
      const double distance = std::sqrt((half - i) * (half - i) + (half - j) * (half - j));
      const double line = q.viewpoint_z + distance * q.k + 0.5;
      if (!std::isfinite(line)) {
        throw std::domain_error("the line-of-sight height is not finite (a scan point straight above or below the sensor)");
      }
      const std::int64_t sight_bit = line >= max_height - 1 ? max_height - 1 : std::max<std::int64_t>(as_int(line), -2000);
      if ((scan & 1) == 0 && (i - half) * (i - half) + (j - half) * (j - half) >= sight2) {
        mask[c] = all_bins;
      } else if (top > 0 && q.map_outlier[c] == 0) {
        mask[c] = top_bits_from(max_height, top);
      } else {
        mask[c] = top_bits_from(max_height, sight_bit);
      }
    }
  }
  // The blind square: range(-b, b) around int(r / 2), negative indices wrapping as in Python.
  const int blind = static_cast<int>(as_int(config.blind_range / config.xy_resolution)) + 1;
  const int middle = r / 2;
  for (int di = -blind; di < blind; ++di) {
    for (int dj = -blind; dj < blind; ++dj) {
      int x = middle + di;
      int y = middle + dj;
      if (x < 0) x += r;
      if (y < 0) y += r;
      if (x < 0 || y < 0 || x >= r || y >= r) {
        throw std::domain_error("the blind square (blind_range) does not fit the query window (dis_range)");
      }
      mask[q.cell(x, y)] = -1;
    }
  }
  return mask;
}

std::vector<Column> reverse_ray_cast(const QueryWindow& q, const std::vector<Column>& trigger) {
  const int r = q.order;
  std::vector<Column> blocked(trigger.size(), 0);
  const int origin = r / 2;
  const double origin_min_z = q.map_min_z[q.cell(origin, origin)];
  std::vector<int> targets;
  for (int i = 0; i < r; ++i) {
    for (int j = 0; j < r; ++j) {
      const Column t = trigger[q.cell(i, j)];
      if (t == 0) continue;
      const int dx = i - origin;
      const int dy = j - origin;
      double step_x = 0.0;
      double step_y = 0.0;
      if (dx == 0 && dy != 0) {
        step_y = dy > 0 ? 1.0 : -1.0;
      } else if (dy == 0 && dx != 0) {
        step_x = dx > 0 ? 1.0 : -1.0;
      } else if (dx != 0 && dy != 0) {
        const double sign_x = dx > 0 ? 1.0 : -1.0;
        const double sign_y = dy > 0 ? 1.0 : -1.0;
        if (std::abs(dx) > std::abs(dy)) {
          step_y = sign_y * std::abs(static_cast<double>(dy) / static_cast<double>(dx));
          step_x = sign_x;
        } else {
          step_x = sign_x * std::abs(static_cast<double>(dx) / static_cast<double>(dy));
          step_y = sign_y;
        }
      } else {
        continue;
      }
      targets = set_bits(t);
      double x = origin + step_x;
      double y = origin + step_y;
      const double ds = std::sqrt(step_x * step_x + step_y * step_y);
      const double s = std::sqrt(static_cast<double>(dx * dx + dy * dy));
      double step_z = ds;
      Column& out = blocked[q.cell(i, j)];
      while (0.0 < x && x < r && 0.0 < y && y < r) {
        if (as_int(std::abs(x - origin)) + as_int(std::abs(y - origin)) > 3) {
          const int cx = static_cast<int>(x);
          const int cy = static_cast<int>(y);
          const Column scan = q.scan_bits[q.cell(cx, cy)];
          if (scan != 0) {
            const double rise = q.map_min_z[q.cell(cx, cy)] - origin_min_z;
            for (int z : targets) {
              const std::int64_t height =
                  as_int(rise + (static_cast<double>(z) - q.viewpoint_z) * step_z / s + q.viewpoint_z + 0.5);
              if (height >= 0 && height < 63 && ((scan >> height) & 1) != 0) out |= Column{1} << z;
            }
          }
          if (std::abs(x - i) <= 1.0 && std::abs(y - j) <= 1.0) break;
        }
        step_z += ds;
        x += step_x;
        y += step_y;
      }
    }
  }
  return blocked;
}

ScanTriggers scan_triggers(const QueryWindow& q, const Config& config) {
  const std::size_t cells = q.map_bits.size();
  ScanTriggers t;
  t.bins.resize(cells);
  const std::vector<Column> mask = restoration_mask(q, config);
  for (std::size_t c = 0; c < cells; ++c) {
    const Column map = q.map_bits[c];
    Column x = ~q.scan_bits[c] & map;
    x &= ~mask[c];
    x &= ~(map & -map);  // the map's lowest bin: the fine ground split decides there
    t.bins[c] = x;
  }
  const std::vector<Column> blocked = reverse_ray_cast(q, t.bins);
  t.ground_bin.resize(cells);
  for (std::size_t c = 0; c < cells; ++c) {
    t.bins[c] &= ~blocked[c];
    t.ground_bin[c] = ground_bin_below_lowest(t.bins[c]);
  }
  return t;
}

Result run(const std::vector<Eigen::Vector3f>& map_points, const Eigen::Vector3d& map_viewpoint,
           const Sequence& sequence, const Config& config) {
  const MapColumns map = encode_map(map_points, map_viewpoint, config);
  Result result;
  result.removed.assign(map_points.size(), 0);
  const std::size_t frames = sequence.scans.size();
  result.timings.resize(frames);
  if (map.order == 0) return result;
  // Per frame, the map cells it triggers: (cell, bins, ground bin). Frames are independent; the
  // union below is taken in frame order (it is an OR, so the order does not matter either).
  struct Hit {
    std::size_t cell;
    Column bins;
    int ground_bin;
  };
  std::vector<std::vector<Hit>> hits(frames);
  std::vector<std::uint8_t> skipped(frames, 0);
  std::vector<std::string> errors(frames);
#pragma omp parallel for schedule(dynamic, 1)
  for (std::int64_t fi = 0; fi < static_cast<std::int64_t>(frames); ++fi) {
    const auto f = static_cast<std::size_t>(fi);
    Timer timer;
    const Scan& scan = sequence.scans[f];
    try {
      QueryWindow q;
      if (!make_query(map, scan.cloud.points, scan.viewpoint.translation, config, q)) {
        skipped[f] = 1;
      } else {
        const ScanTriggers t = scan_triggers(q, config);
        for (int i = 0; i < q.order; ++i) {
          for (int j = 0; j < q.order; ++j) {
            const std::size_t c = q.cell(i, j);
            if (t.bins[c] == 0) continue;
            hits[f].push_back({map.cell(q.start_x + i, q.start_y + j), t.bins[c], t.ground_bin[c]});
          }
        }
      }
    } catch (const std::exception& e) {
      errors[f] = e.what();
    }
    result.timings[f] = {f, timer.seconds()};
  }
  for (std::size_t f = 0; f < frames; ++f) {
    if (!errors[f].empty()) throw FileError(sequence.scans[f].file, errors[f]);
  }
  // Per map cell: the bins triggered, and the bins whose ground split applies (one array of
  // pairs: GCC 12 warns falsely on two parallel vectors here).
  struct Triggered {
    Column bins = 0;
    Column ground = 0;
  };
  std::vector<Triggered> cell_triggers(map.bits.size());
  for (std::size_t f = 0; f < frames; ++f) {
    result.skipped_frames += skipped[f];
    for (const Hit& h : hits[f]) {
      cell_triggers[h.cell].bins |= h.bins;
      if (h.ground_bin >= 0 && ((map.bits[h.cell] >> h.ground_bin) & 1) != 0) {
        cell_triggers[h.cell].ground |= Column{1} << h.ground_bin;
      }
    }
  }
  for (std::size_t p = 0; p < map_points.size(); ++p) {
    const std::uint32_t c = map.point_cell[p];
    const int bin = map.point_bin[p];
    if (c == MapColumns::kNone || bin < 0) continue;
    if (((cell_triggers[c].bins >> bin) & 1) != 0) {
      result.removed[p] = 1;
    } else if (((cell_triggers[c].ground >> bin) & 1) != 0) {
      const int sub = map.point_sub[p];
      if (sub >= 0 && ((map.ground_bits_of(c, bin) >> sub) & 1U) != 0) result.removed[p] = 1;
    }
  }
  return result;
}

void run_method(const RunArgs& args, const Params& params) {
  const Config config = config_from(params);
  const Sequence sequence = read_sequence(args.sequence_dir);
  const offline::PriorMap prior = offline::load_prior_map(sequence);
  // The build shifts the map by its file's VIEWPOINT translation (the concatenated scans: none).
  Eigen::Vector3d map_viewpoint = Eigen::Vector3d::Zero();
  const std::filesystem::path raw_map = args.sequence_dir / kRawMapFile;
  std::error_code error;
  if (std::filesystem::exists(raw_map, error)) map_viewpoint = read_pcd(raw_map).header.viewpoint.translation;
  const Result result = run(prior.cloud.points, map_viewpoint, sequence, config);
  if (result.skipped_frames > 0) {
    std::fprintf(stderr, "warning: %zu scans have no point in the map window and were skipped\n", result.skipped_frames);
  }
  offline::write_outputs(args, "beautymap", prior, sequence, result.removed, result.timings);
}

}  // namespace dynbench::beautymap
