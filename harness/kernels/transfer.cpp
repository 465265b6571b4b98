#include "transfer.hpp"

#include "sorting.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <type_traits>
#include <utility>
#include <vector>

namespace dynbench::kernels {
namespace {

// Float rounding of the cell bounds is ~1e-14 m; the neighbour-cell test reaches this much
// farther than the threshold, so it can never skip a cell holding a point within it.
constexpr double kBorderM = 1e-6;
constexpr int kMaxKeyBits = 62;

bool finite_point(const float* p) {
  return std::isfinite(p[0]) && std::isfinite(p[1]) && std::isfinite(p[2]);
}

int bit_length(std::uint64_t v) {
  int bits = 0;
  while (v) {
    ++bits;
    v >>= 1;
  }
  return bits;
}

// A regular grid over both clouds: a point's cell indices along x, y, z packed into one key,
// z in the low bits. Indices start at 1, so a neighbour at -1 is still a valid key.
struct Grid {
  std::array<double, 3> low{};
  double cell = 0.0;
  double inverse_cell = 0.0;  // a multiplication, not a division, per coordinate: both sides use it
  std::array<int, 3> shift{};  // x, y, z
  int bits = 0;

  std::uint64_t key(const float* p) const {
    std::uint64_t key = 0;
    for (int axis = 0; axis < 3; ++axis) {
      const auto index = static_cast<std::uint64_t>(floor_to_int((double(p[axis]) - low[axis]) * inverse_cell)) + 1;
      key |= index << shift[axis];
    }
    return key;
  }
};

Grid make_grid(PointsView a, PointsView b, double reach) {
  std::array<double, 3> low{}, high{};
  low.fill(std::numeric_limits<double>::infinity());
  high.fill(-std::numeric_limits<double>::infinity());
  for (const PointsView& cloud : {a, b}) {
    for (std::size_t i = 0; i < cloud.size; ++i) {
      const float* p = cloud.xyz + 3 * i;
      if (!finite_point(p)) continue;
      for (int axis = 0; axis < 3; ++axis) {
        low[axis] = std::min(low[axis], double(p[axis]));
        high[axis] = std::max(high[axis], double(p[axis]));
      }
    }
  }
  Grid grid;
  grid.low = low;
  // Twice the reach: a point is near at most one face per axis, so most points need a few cells.
  grid.cell = std::max(2.0 * reach, 1e-6);
  while (true) {
    std::array<int, 3> bits{};
    for (int axis = 0; axis < 3; ++axis) {
      // + 1 for the start at index 1, + 1 for the neighbour above the highest cell.
      const double top = std::floor((high[axis] - low[axis]) * (1.0 / grid.cell)) + 2.0;
      bits[axis] = bit_length(static_cast<std::uint64_t>(std::max(top, 1.0)));
    }
    if (bits[0] + bits[1] + bits[2] <= kMaxKeyBits) {
      grid.inverse_cell = 1.0 / grid.cell;
      grid.shift = {bits[1] + bits[2], bits[2], 0};
      grid.bits = bits[0] + bits[1] + bits[2];
      return grid;
    }
    grid.cell *= 2.0;  // coarser cells are still exact, only slower
  }
}

// A point as the sort carries it: its cell key, its coordinates and (for the ground truth) its
// row, so that everything after the sort reads memory in order. A key of 32 bits or fewer is
// kept as uint32 (the usual case: a 300 m x 300 m x 8 m map at 0.1 m cells needs 31).
template <class Key>
struct OutputRecord {
  Key key;
  float xyz[3];
};

template <class Key>
struct QueryRecord {
  Key key;
  float xyz[3];
  std::uint32_t row;
};

// A cloud's finite points sorted by cell, into `records` (`scratch` is the sort's other buffer).
// A point with a NaN or infinite coordinate gets the key 2^bits, above every real one, so it
// sorts last and is cut off.
template <class Record>
void sort_by_cell(PointsView cloud, const Grid& grid, unsigned threads, Buffer<Record>& records,
                  Buffer<Record>& scratch) {
  records.resize(cloud.size);
  const auto not_finite = static_cast<decltype(Record::key)>(std::uint64_t{1} << grid.bits);
  parallel_for(cloud.size, threads, [&](std::size_t begin, std::size_t end) {
    for (std::size_t i = begin; i < end; ++i) {
      const float* p = cloud.xyz + 3 * i;
      Record& record = records[i];
      record.key = finite_point(p) ? static_cast<decltype(Record::key)>(grid.key(p)) : not_finite;
      std::copy(p, p + 3, record.xyz);
      if constexpr (std::is_same_v<Record, QueryRecord<decltype(Record::key)>>) record.row = static_cast<std::uint32_t>(i);
    }
  });
  radix_sort(records, scratch, grid.bits + 1, threads);
  std::size_t finite = records.size();
  while (finite > 0 && records[finite - 1].key == not_finite) --finite;
  records.resize(finite);
}

// The output's occupied cells, ascending; cell v holds points[starts[v], starts[v + 1]).
template <class Key>
struct Cells {
  Buffer<OutputRecord<Key>> points;
  Buffer<Key> keys;
  Buffer<std::uint32_t> starts;
};

template <class Key>
Cells<Key> output_cells(PointsView output, const Grid& grid, unsigned threads) {
  Cells<Key> cells;
  {
    Buffer<OutputRecord<Key>> scratch;
    sort_by_cell(output, grid, threads, cells.points, scratch);
  }
  cells.keys.reserve(cells.points.size());
  cells.starts.reserve(cells.points.size() + 1);
  for (std::size_t i = 0; i < cells.points.size(); ++i) {
    if (i == 0 || cells.points[i].key != cells.points[i - 1].key) {
      cells.keys.push_back(cells.points[i].key);
      cells.starts.push_back(static_cast<std::uint32_t>(i));
    }
  }
  cells.starts.push_back(static_cast<std::uint32_t>(cells.points.size()));
  return cells;
}

// The 3 x 3 columns of cells around a point, its own first: a kept point usually has its output
// twin in its own cell, and the search stops at the first point within reach.
struct Columns {
  std::array<std::array<int, 2>, 9> step{};
  std::array<std::int64_t, 9> offset{};

  explicit Columns(const Grid& grid) {
    int c = 0;
    step[c++] = {0, 0};
    for (int dx = -1; dx <= 1; ++dx) {
      for (int dy = -1; dy <= 1; ++dy) {
        if (dx != 0 || dy != 0) step[c++] = {dx, dy};
      }
    }
    for (c = 0; c < 9; ++c) {
      offset[c] = std::int64_t{step[c][0]} * (std::int64_t{1} << grid.shift[0]) +
                  std::int64_t{step[c][1]} * (std::int64_t{1} << grid.shift[1]);
    }
  }
};

// Which faces of its cell a point is within reach of, along each axis.
struct Nearness {
  std::array<bool, 3> low{}, high{};

  Nearness(const float* xyz, const Grid& grid, double margin) {
    for (int axis = 0; axis < 3; ++axis) {
      const double t = (double(xyz[axis]) - grid.low[axis]) * grid.inverse_cell;
      const double inside = (t - static_cast<double>(floor_to_int(t))) * grid.cell;
      low[axis] = inside <= margin;
      high[axis] = grid.cell - inside <= margin;
    }
  }

  bool needs_column(const std::array<int, 2>& step) const {
    return !((step[0] < 0 && !low[0]) || (step[0] > 0 && !high[0]) || (step[1] < 0 && !low[1]) ||
             (step[1] > 0 && !high[1]));
  }
};

// Whether some output point of cells [v, end) within the point's z reach of `base` is within the
// threshold of `xyz`; the cells are those of one column, ascending.
template <class Key>
bool kept_by_column(const Cells<Key>& cells, std::size_t v, Key base, const Nearness& near, const float* xyz,
                    float threshold) {
  for (; v < cells.keys.size() && cells.keys[v] <= base + 1; ++v) {
    if ((cells.keys[v] < base && !near.low[2]) || (cells.keys[v] > base && !near.high[2])) continue;
    for (std::size_t j = cells.starts[v]; j < cells.starts[v + 1]; ++j) {
      if (within(xyz, cells.points[j].xyz, threshold)) return true;
    }
  }
  return false;
}

// Points sorted by cell walk the output's cells forward, one cursor per column. The points are
// sorted a slab of rows at a time: the join then walks the cells once per slab, and the sort's
// buffers stay a few hundred megabytes on a map of any size.
template <class Key>
void merge_join(PointsView gt, const Cells<Key>& cells, const Grid& grid, double margin, float threshold,
                std::uint8_t* removed, unsigned threads, std::size_t query_slab) {
  const Columns columns(grid);
  const std::size_t num_cells = cells.keys.size();
  // One pair of buffers for all slabs: fresh memory for each would be faulted in (and zeroed by
  // the kernel) again and again.
  Buffer<QueryRecord<Key>> queries, scratch;
  for (std::size_t slab = 0; slab < gt.size; slab += query_slab) {
    const PointsView part{gt.xyz + 3 * slab, std::min(query_slab, gt.size - slab)};
    std::uint8_t* part_removed = removed + slab;
    sort_by_cell(part, grid, threads, queries, scratch);
    if (queries.empty()) continue;
    parallel_for(queries.size(), threads, [&](std::size_t begin, std::size_t end) {
      // Each column's cursor: the first output cell at or above the column's lowest cell for
      // the current point. Points come in key order, so the cursors only move forward.
      // (Indices start at 1, so a neighbour's key never wraps below 0.)
      std::array<std::size_t, 9> cursor{};
      for (int c = 0; c < 9; ++c) {
        const Key lowest = static_cast<Key>(queries[begin].key + columns.offset[c] - 1);
        cursor[c] = std::lower_bound(cells.keys.begin(), cells.keys.end(), lowest) - cells.keys.begin();
      }
      for (std::size_t i = begin; i < end; ++i) {
        const QueryRecord<Key>& query = queries[i];
        const Nearness near(query.xyz, grid, margin);
        bool kept = false;
        for (int c = 0; c < 9 && !kept; ++c) {
          if (!near.needs_column(columns.step[c])) continue;
          const Key base = static_cast<Key>(query.key + columns.offset[c]);
          std::size_t& u = cursor[c];
          u = advance_to(cells.keys.data(), num_cells, u, static_cast<Key>(base - 1));
          kept = kept_by_column(cells, u, base, near, query.xyz, threshold);
        }
        if (kept) part_removed[query.row] = 0;
      }
    });
  }
}

// Few output cells against many points (a sample of points against a whole map): the points are
// not sorted; each looks its cells up, behind a bit filter that turns most points away at once.
template <class Key>
void lookup_join(PointsView gt, const Cells<Key>& cells, const Grid& grid, double margin, float threshold,
                 std::uint8_t* removed, unsigned threads) {
  int filter_bits = 16;
  while ((std::size_t{1} << filter_bits) < 16 * cells.keys.size()) ++filter_bits;
  auto slot = [filter_bits](std::uint64_t key) { return (key * 0x9E3779B97F4A7C15ull) >> (64 - filter_bits); };
  std::vector<std::uint64_t> filter((std::size_t{1} << filter_bits) / 64);
  for (Key key : cells.keys) filter[slot(key) >> 6] |= std::uint64_t{1} << (slot(key) & 63);
  const Columns columns(grid);
  parallel_for(gt.size, threads, [&](std::size_t begin, std::size_t end) {
    for (std::size_t i = begin; i < end; ++i) {
      const float* xyz = gt.xyz + 3 * i;
      if (!finite_point(xyz)) continue;
      const Key key = static_cast<Key>(grid.key(xyz));
      const Nearness near(xyz, grid, margin);
      bool kept = false;
      for (int c = 0; c < 9 && !kept; ++c) {
        if (!near.needs_column(columns.step[c])) continue;
        const Key base = static_cast<Key>(key + columns.offset[c]);
        bool any = false;
        for (Key k = base - 1; k <= base + 1 && !any; ++k) {
          any = (filter[slot(k) >> 6] >> (slot(k) & 63)) & 1;
        }
        if (!any) continue;
        const std::size_t v = std::lower_bound(cells.keys.begin(), cells.keys.end(), static_cast<Key>(base - 1)) -
                              cells.keys.begin();
        kept = kept_by_column(cells, v, base, near, xyz, threshold);
      }
      if (kept) removed[i] = 0;
    }
  });
}

template <class Key>
void transfer(PointsView gt, PointsView output, float threshold, const Grid& grid, double margin,
              std::uint8_t* removed, unsigned threads, std::size_t query_slab) {
  const Cells<Key> cells = output_cells<Key>(output, grid, threads);
  if (cells.keys.empty()) return;
  if (gt.size > 64 * cells.keys.size()) {
    lookup_join(gt, cells, grid, margin, threshold, removed, threads);
  } else {
    merge_join(gt, cells, grid, margin, threshold, removed, threads, query_slab);
  }
}

}  // namespace

namespace {

void transfer_any(PointsView gt, PointsView output, float threshold, std::uint8_t* removed, unsigned threads,
                  std::size_t query_slab) {
  const double reach = double(threshold) + 2 * kBorderM;
  const double margin = reach + kBorderM;
  const Grid grid = make_grid(gt, output, reach);
  if (!std::isfinite(grid.low[0])) return;  // no finite point at all
  if (grid.bits + 1 <= 32) {
    transfer<std::uint32_t>(gt, output, threshold, grid, margin, removed, threads, query_slab);
  } else {
    transfer<std::uint64_t>(gt, output, threshold, grid, margin, removed, threads, query_slab);
  }
}

}  // namespace

void removed_by_cleaned_map(PointsView gt, PointsView output, float threshold, std::uint8_t* removed,
                            unsigned threads, std::size_t query_slab) {
  query_slab = std::max<std::size_t>(query_slab, 1);
  if (gt.size >= std::numeric_limits<std::uint32_t>::max() || output.size >= std::numeric_limits<std::uint32_t>::max()) {
    throw std::length_error("more than 2^32 - 1 points in one cloud");
  }
  std::fill(removed, removed + gt.size, std::uint8_t{1});
  if (gt.size == 0 || output.size == 0 || !(threshold >= 0.0f)) return;
  if (output.size > 64 * gt.size) {
    // A few points against a whole map: sorting the map would cost the most. The relation is
    // symmetric (b - a is exactly -(a - b) in floating point), so first the map's points within
    // reach of some point are picked out, the other way round (the map's points look up the few
    // points' cells), and the few points are then tested against those alone.
    std::vector<std::uint8_t> far(output.size, 1);
    transfer_any(output, gt, threshold, far.data(), threads, query_slab);
    std::vector<float> near;
    for (std::size_t i = 0; i < output.size; ++i) {
      if (!far[i]) near.insert(near.end(), output.xyz + 3 * i, output.xyz + 3 * i + 3);
    }
    transfer_any(gt, {near.data(), near.size() / 3}, threshold, removed, threads, query_slab);
    return;
  }
  transfer_any(gt, output, threshold, removed, threads, query_slab);
}

}  // namespace dynbench::kernels
