"""The harness's scoring contract: which ground-truth points did a cleaned map remove?

Every score of a cleaned map, and the validation of a run's output, rests on this one rule, so it
lives in the harness; metric plugins reach it through ``EvalInputs.predicted_dynamic``.

The published benchmark (KTH-RPL/DynamicMap_Benchmark, ``scripts/cpp/export_eval_pcd.cpp``) builds
a PCL ``KdTreeFLANN`` over the method's output and, for every ground-truth point, takes the nearest
output point. With ``d2`` the float32 squared distance FLANN returns, it marks the point dynamic
(removed) when ``std::sqrt(d2) > min_dis`` (``min_dis = std::stof("0.05")``), else static (kept).
So the rule is **kept iff sqrtf(d2) <= 0.05f**: the threshold itself is *inclusive* (kept), the
comparison is on the rooted distance, all in float32.

We reproduce that bit for bit without a k-d tree, in three steps, fastest first:

1. a cell test: two points in the same cube of side ``(t - 2 BORDER_M) / sqrt(3)`` are surely
   within ``t``, so every ground-truth point that shares a cell with an output point is kept. This
   settles almost all points of a real cleaned map (methods keep raw-map points or voxel centres)
   with a sort and a search;
2. the output points that may lie within reach of a point still undecided are picked out on a
   coarse grid (:func:`near_candidates`);
3. every (undecided point, candidate in reach) pair is decided with the published float32
   formula (:func:`_kept_by_pairs`): no tree rounding, and no band of doubt around the threshold.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from pykdtree.kdtree import KDTree

#: The margin kept against float32 rounding: float32 distances near 0.05 m are off by ~1e-8 m at
#: most (the coordinate differences of points that close are exact by Sterbenz's lemma), so the
#: cell test's cubes shrink by 1e-6 m and the candidate search reaches 1e-6 m farther.
BORDER_M = 1e-6

#: The contract's distance: half the 0.1 m voxel of the seed benchmark, the published tool's ``min_dis``.
TRANSFER_DISTANCE_M = 0.05


def output_kdtree(output_xyz: np.ndarray) -> KDTree:
    """A k-d tree over ``output_xyz``: pykdtree over the float64 points, leaves of 64 (faster to
    build than small ones; the metrics that search an output build it over candidates only)."""
    from pykdtree.kdtree import KDTree

    return KDTree(np.ascontiguousarray(output_xyz, dtype=np.float64), leafsize=64)


#: Cell keys pack three axis indices of this many bits into one int64.
_AXIS_BITS = 21


#: Up to this many sorted keys (512 KiB) are searched without sorting the needles first.
_CACHE_RESIDENT_KEYS = 1 << 16
#: A cloud whose grid has at most this many cubes (16 MiB of bools) also keeps them as a dense
#: bitmap, for a lookup instead of a search (validation's 0.6 m cubes over a street: ~3 M).
_DENSE_CUBES = 1 << 24


def _cell_keys(xyz: np.ndarray, origin: np.ndarray, cell_m: float, inside: np.ndarray | None = None) -> np.ndarray:
    """One int64 per point naming its cube; in-place float64 work, one column at a time.

    With ``inside`` (a bool array, all True on entry), points whose cube lies outside the packed
    range are marked False there; their keys are meaningless.
    """
    keys = np.zeros(len(xyz), dtype=np.int64)
    column = np.empty(len(xyz), dtype=np.float64)
    index = np.empty(len(xyz), dtype=np.int64)
    for axis in range(3):
        np.subtract(xyz[:, axis], origin[axis], out=column)
        column *= 1.0 / cell_m
        np.floor(column, out=column)
        if inside is not None:
            inside &= (column >= 0) & (column < 2**_AXIS_BITS)
            np.clip(column, 0, 2**_AXIS_BITS - 1, out=column)  # no overflow in the cast below
        index[...] = column
        index <<= _AXIS_BITS * (2 - axis)
        keys |= index
    return keys


def _column_bounds(xyz: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per-axis minimum and maximum as float64. One reduction per column: numpy's ``min(axis=0)``
    of an (N, 3) array walks it three values at a time and is about eight times slower."""
    low = np.array([xyz[:, axis].min() for axis in range(3)], dtype=np.float64)
    high = np.array([xyz[:, axis].max() for axis in range(3)], dtype=np.float64)
    return low, high


def transfer_cell_m(distance_m: float) -> float:
    """The side of the cubes whose points are surely within ``distance_m`` of each other (in
    float32 too): the diagonal is the float32 threshold less twice the rounding band."""
    return (float(np.float32(distance_m)) - 2 * BORDER_M) / np.sqrt(3.0)


class CellIndex:
    """The cubes of side ``cell_m`` one point cloud occupies, for the cell test against others.

    The grid starts at this cloud's own low corner, so the index depends on this cloud alone and
    is built once for a cloud that many others are tested against (a sequence's ground truth,
    the inputs of a method run). Another cloud's points outside the grid's range share no cube
    with this one. ``usable`` is False when the cloud is too large for packed keys (or the cube
    has no size): then nothing is decided by cubes and the tree decides everything.

    ``per_point=False`` keeps only the occupied cubes, not which point is in which (two int64
    per point less, 270 MB on a 17 M-point map): enough for :meth:`shared_by`, not for
    :meth:`occupied_by`.
    """

    def __init__(self, xyz: np.ndarray, cell_m: float, *, per_point: bool = True) -> None:
        self.cell_m = float(cell_m)
        self.size = len(xyz)
        self.usable = False
        self.per_point = per_point
        if self.cell_m <= 0 or self.size == 0:
            return
        low, high = _column_bounds(xyz)
        if np.any((high - low) / self.cell_m >= 2**_AXIS_BITS - 1):
            return
        self.origin = low
        keys = _cell_keys(xyz, low, self.cell_m)
        self._occupied_keys = None
        if per_point:
            self.order, self.sorted_keys = _sorted_with_rows(keys, np.floor((high - low) * (1.0 / self.cell_m)))
        else:
            self._occupied_keys = _distinct(np.sort(keys))
        self._dense = None
        # The largest cube index, by the same arithmetic as every point's (monotonic in x).
        dims = np.floor((high - low) * (1.0 / self.cell_m)).astype(np.int64) + 1
        if not per_point and int(np.prod(dims)) <= _DENSE_CUBES:
            self._dims = dims
            self._dense = np.zeros(int(np.prod(dims)), dtype=bool)
            self._dense[self._dense_index(xyz)[0]] = True
        self.usable = True

    def _dense_index(self, xyz: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Each point's position in the dense bitmap, and whether its cube is in the grid at all;
        the cube indices are computed exactly as :func:`_cell_keys` computes them."""
        flat = np.zeros(len(xyz), dtype=np.int64)
        inside = np.ones(len(xyz), dtype=bool)
        column = np.empty(len(xyz), dtype=np.float64)
        for axis in range(3):
            np.subtract(xyz[:, axis], self.origin[axis], out=column)
            column *= 1.0 / self.cell_m
            np.floor(column, out=column)
            inside &= (column >= 0) & (column < self._dims[axis])
            np.clip(column, 0, self._dims[axis] - 1, out=column)
            flat *= self._dims[axis]
            flat += column.astype(np.int64)
        return flat, inside

    @property
    def occupied_keys(self) -> np.ndarray:
        """Each occupied cube's key once, sorted (made on first use from a per-point index)."""
        if self._occupied_keys is None:
            self._occupied_keys = _distinct(self.sorted_keys)
        return self._occupied_keys

    def _keys_inside(self, xyz: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
        """The keys of the points of ``xyz`` inside the grid, and which points those are
        (``None``: all of them, the usual case)."""
        # A point's cube index grows with each coordinate: when the corners of xyz's box are in
        # the grid, every point is, and the per-point range test is left out.
        low, high = _column_bounds(xyz)
        scale = 1.0 / self.cell_m
        if np.all(np.floor((low - self.origin) * scale) >= 0) and np.all(
            np.floor((high - self.origin) * scale) < 2**_AXIS_BITS
        ):
            return _cell_keys(xyz, self.origin, self.cell_m), None
        inside = np.ones(len(xyz), dtype=bool)
        keys = _cell_keys(xyz, self.origin, self.cell_m, inside)
        return keys[inside], inside

    def occupied_by(self, other_xyz: np.ndarray) -> np.ndarray:
        """For each point of this cloud, whether a point of ``other_xyz`` shares its cube."""
        if not self.per_point:
            raise ValueError("this cell index was built without its points (per_point=False)")
        shares = np.zeros(self.size, dtype=bool)
        if not self.usable or len(other_xyz) == 0:
            return shares
        other_keys = np.sort(self._keys_inside(other_xyz)[0])
        if len(other_keys) == 0:
            return shares
        # Searching sorted needles walks the sorted haystack forward: cache friendly, ~10x faster.
        position = np.minimum(np.searchsorted(other_keys, self.sorted_keys), len(other_keys) - 1)
        shares[self.order] = other_keys[position] == self.sorted_keys
        return shares

    def shared_by(self, other_xyz: np.ndarray) -> np.ndarray:
        """For each point of ``other_xyz``, whether it shares a cube with a point of this cloud."""
        shares = np.zeros(len(other_xyz), dtype=bool)
        if not self.usable or len(other_xyz) == 0:
            return shares
        if self._dense is not None:
            flat, inside = self._dense_index(other_xyz)
            return inside & self._dense[flat]
        keys, inside = self._keys_inside(other_xyz)
        occupied = self.occupied_keys
        if len(occupied) <= _CACHE_RESIDENT_KEYS:
            # Few cubes (coarse ones): the haystack stays in cache, sorting the needles costs more.
            position = np.minimum(np.searchsorted(occupied, keys), len(occupied) - 1)
            shares[slice(None) if inside is None else inside] = occupied[position] == keys
            return shares
        rows = np.arange(len(other_xyz)) if inside is None else np.flatnonzero(inside)
        order = np.argsort(keys)
        sorted_keys = keys[order]
        position = np.minimum(np.searchsorted(occupied, sorted_keys), len(occupied) - 1)
        shares[rows[order]] = occupied[position] == sorted_keys
        return shares


def _sorted_with_rows(keys: np.ndarray, top: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(order, keys[order])`` for packed cell keys whose axis indices reach ``top`` at most.

    When the indices and the row numbers fit in 63 bits together, one sort of (compact key, row)
    pairs replaces the argsort, several times faster; ties are then in row order, which no user
    of the order depends on (a cube's points are tested together)."""
    n = len(keys)
    bits = [max(1, int(t).bit_length()) for t in top]
    row_bits = max(1, int(n).bit_length())
    if sum(bits) + row_bits > 63:
        order = np.argsort(keys)
        return order, keys[order]
    mask = (1 << _AXIS_BITS) - 1
    packed = np.zeros(n, dtype=np.int64)
    part = np.empty(n, dtype=np.int64)
    shifts = (bits[1] + bits[2], bits[2], 0)
    for axis in range(3):
        np.right_shift(keys, _AXIS_BITS * (2 - axis), out=part)
        part &= mask
        part <<= shifts[axis] + row_bits
        packed |= part
    packed |= np.arange(n, dtype=np.int64)
    packed.sort()
    order = packed & ((1 << row_bits) - 1)
    packed >>= row_bits
    sorted_keys = np.zeros(n, dtype=np.int64)  # back to the 21-bit layout the searches use
    for axis in range(3):
        np.right_shift(packed, shifts[axis], out=part)
        part &= (1 << bits[axis]) - 1
        part <<= _AXIS_BITS * (2 - axis)
        sorted_keys |= part
    return order, sorted_keys


#: The candidate grid's cells stay below this many (a bool each: 128 MiB at most).
_CANDIDATE_CELLS = 1 << 27
#: Points per piece when every output point is looked up in the candidate grid.
_CANDIDATE_CHUNK = 1 << 21


def near_candidates(points: np.ndarray, queries: np.ndarray, radius: float) -> np.ndarray:
    """Indices of the ``points`` that may lie within ``radius`` of some query: a superset of
    every such point, usually a small one (a k-d tree over them answers the queries exactly).

    On a grid of cells four times the radius or larger, a point within the radius of a query lies
    in the query's cell or in the neighbour across a face the query is within the radius of
    (``radius`` plus 1e-6 m, so no float rounding of the cell bounds can lose one). The
    queries mark those cells; the points in marked cells are the candidates."""
    if len(queries) == 0 or len(points) == 0:
        return np.zeros(0, dtype=np.int64)
    reach = float(radius) + 1e-6
    low_p, high_p = _column_bounds(points)
    low_q, high_q = _column_bounds(queries)
    low, high = np.minimum(low_p, low_q), np.maximum(high_p, high_q)
    cell = max(4.0 * reach, 1e-3)
    while True:
        dims = np.floor((high - low) / cell).astype(np.int64) + 2  # + a cell of slack at the top
        if int(np.prod(dims)) <= _CANDIDATE_CELLS:
            break
        cell *= 1.05 * (int(np.prod(dims)) / _CANDIDATE_CELLS) ** (1 / 3)
    marked = np.zeros(int(np.prod(dims)), dtype=bool)
    base, near_low, near_high = [], [], []
    for axis in range(3):
        x = queries[:, axis].astype(np.float64)
        b = np.floor((x - low[axis]) / cell)
        base.append(b.astype(np.int64))
        near_low.append(x - (low[axis] + b * cell) <= reach)
        near_high.append((low[axis] + (b + 1) * cell) - x <= reach)
    for dx in (-1, 0, 1):
        for dy in (-1, 0, 1):
            for dz in (-1, 0, 1):
                use = np.ones(len(queries), dtype=bool)
                flat = np.zeros(len(queries), dtype=np.int64)
                for axis, d in enumerate((dx, dy, dz)):
                    if d == -1:
                        use &= near_low[axis]
                    elif d == 1:
                        use &= near_high[axis]
                    index = base[axis] + d
                    use &= (index >= 0) & (index < dims[axis])
                    flat = flat * dims[axis] + np.clip(index, 0, dims[axis] - 1)
                marked[flat[use]] = True
    found = []
    for lo in range(0, len(points), _CANDIDATE_CHUNK):
        piece = points[lo: lo + _CANDIDATE_CHUNK]
        flat = np.zeros(len(piece), dtype=np.int64)
        for axis in range(3):
            index = np.floor((piece[:, axis].astype(np.float64) - low[axis]) / cell).astype(np.int64)
            flat *= dims[axis]
            flat += np.clip(index, 0, dims[axis] - 1)
        found.append(np.flatnonzero(marked[flat]) + lo)
    return np.concatenate(found)


def _distinct(sorted_keys: np.ndarray) -> np.ndarray:
    first = np.ones(len(sorted_keys), dtype=bool)
    np.not_equal(sorted_keys[1:], sorted_keys[:-1], out=first[1:])
    return sorted_keys[first]


def transfer_cell_index(xyz: np.ndarray, distance_m: float, *, per_point: bool = True) -> CellIndex:
    """The cell index of ``xyz`` that :func:`removed_by_cleaned_map` uses at ``distance_m``
    (``per_point=False``: only as ``output_cells``)."""
    return CellIndex(xyz, transfer_cell_m(distance_m), per_point=per_point)


def _checked_index(index: CellIndex, xyz: np.ndarray, distance_m: float, what: str) -> CellIndex:
    if index.size != len(xyz) or index.cell_m != transfer_cell_m(distance_m):
        raise ValueError(f"{what} was built for another cloud or distance")
    return index


def removed_by_cleaned_map(
    gt_xyz: np.ndarray,
    output_xyz: np.ndarray,
    distance_m: float,
    *,
    gt_cells: CellIndex | None = None,
    output_cells: CellIndex | None = None,
) -> np.ndarray:
    """For each ground-truth point, True where the cleaned map no longer has it (predicted dynamic).

    A point is kept when some output point lies within ``distance_m`` (inclusive, compared as the
    float32 ``sqrtf`` of the float32 squared distance, exactly as the published tool). An empty
    output keeps nothing: every point is removed. (The published tool leaves labels untouched when
    its search fails on an empty cloud; we treat "nothing kept" as what it means.)

    ``gt_cells`` or ``output_cells`` (from :func:`transfer_cell_index` at the same distance) is the
    cell index of a cloud that is tested again and again, built once; without either, one is
    built for the ground truth. The result is the same whichever is given.

    """
    num_gt = len(gt_xyz)
    if len(output_xyz) == 0:
        return np.ones(num_gt, dtype=bool)
    if num_gt == 0:
        return np.zeros(0, dtype=bool)
    threshold = np.float32(distance_m)
    threshold64 = float(threshold)

    removed = np.zeros(num_gt, dtype=bool)
    if output_cells is not None:
        shares = _checked_index(output_cells, output_xyz, distance_m, "output_cells").shared_by(gt_xyz)
    else:
        if gt_cells is None:
            gt_cells = transfer_cell_index(gt_xyz, distance_m)
        shares = _checked_index(gt_cells, gt_xyz, distance_m, "gt_cells").occupied_by(output_xyz)
    pending = np.flatnonzero(~shares)
    if len(pending) == 0:
        return removed
    reach = threshold64 + 2 * BORDER_M
    queries = np.take(gt_xyz, pending, axis=0)
    candidates = near_candidates(output_xyz, queries, reach)
    removed[pending] = ~_kept_by_pairs(queries, np.take(output_xyz, candidates, axis=0), threshold, reach)
    return removed


#: Undecided points handled at once: bounds the (point, candidate) pairs held in memory.
_PAIR_CHUNK = 1 << 18


def _kept_by_pairs(queries: np.ndarray, candidates: np.ndarray, threshold: np.float32, reach: float) -> np.ndarray:
    """For each query, whether some candidate is within ``threshold`` by the published float32
    formula, testing every candidate within ``reach`` of it: the candidates are grouped in cells
    of twice the reach, and a query meets those of its cell and of the neighbours across the
    faces it is within the reach of. No k-d tree, and no band of doubt: each pair is decided in
    float32 as the published tool decides it."""
    kept = np.zeros(len(queries), dtype=bool)
    if len(queries) == 0 or len(candidates) == 0:
        return kept
    margin = reach + 1e-6
    low = np.minimum(_column_bounds(queries)[0], _column_bounds(candidates)[0])
    high = np.maximum(_column_bounds(queries)[1], _column_bounds(candidates)[1])
    cell = 2.0 * margin
    while True:
        dims = np.floor((high - low) / cell).astype(np.int64) + 2
        if float(np.prod(dims.astype(np.float64))) < 2.0**62:
            break
        cell *= 2.0
    index = [np.floor((candidates[:, a].astype(np.float64) - low[a]) / cell).astype(np.int64) for a in range(3)]
    keys = (index[0] * dims[1] + index[1]) * dims[2] + index[2]
    order = np.argsort(keys, kind="stable")
    sorted_keys = keys[order]
    del index, keys
    # Queries in cell order: a neighbour's cell number is the query's plus a constant, so every
    # search below gets sorted needles (several times faster than scattered ones).
    query_keys = np.zeros(len(queries), dtype=np.int64)
    for axis in range(3):
        query_keys = query_keys * dims[axis] + np.floor((queries[:, axis].astype(np.float64) - low[axis]) / cell).astype(np.int64)
    query_order = np.argsort(query_keys, kind="stable")
    del query_keys
    for lo in range(0, len(queries), _PAIR_CHUNK):
        rows_here = query_order[lo: lo + _PAIR_CHUNK]
        chunk = np.take(queries, rows_here, axis=0)
        base, near_low, near_high = [], [], []
        for axis in range(3):
            x = chunk[:, axis].astype(np.float64)
            b = np.floor((x - low[axis]) / cell)
            base.append(b.astype(np.int64))
            near_low.append(x - (low[axis] + b * cell) <= margin)
            near_high.append((low[axis] + (b + 1) * cell) - x <= margin)
        chunk_kept = np.zeros(len(chunk), dtype=bool)
        for offset in [(dx, dy, dz) for dx in (-1, 0, 1) for dy in (-1, 0, 1) for dz in (-1, 0, 1)]:
            use = ~chunk_kept
            flat = np.zeros(len(chunk), dtype=np.int64)
            for axis, d in enumerate(offset):
                if d == -1:
                    use &= near_low[axis]
                elif d == 1:
                    use &= near_high[axis]
                flat = flat * dims[axis] + (base[axis] + d)
            rows = np.flatnonzero(use)
            if len(rows) == 0:
                continue
            wanted = flat[rows]
            first = np.searchsorted(sorted_keys, wanted, "left")
            count = np.searchsorted(sorted_keys, wanted, "right") - first
            total = int(count.sum())
            if total == 0:
                continue
            owner = np.repeat(rows, count)
            position = np.repeat(first - (np.cumsum(count) - count), count) + np.arange(total)
            other = np.take(candidates, order[position], axis=0)
            mine = np.take(chunk, owner, axis=0)
            diff = other.astype(np.float32) - mine.astype(np.float32)
            d2 = diff[:, 0] * diff[:, 0] + diff[:, 1] * diff[:, 1] + diff[:, 2] * diff[:, 2]
            chunk_kept[owner[np.sqrt(d2, dtype=np.float32) <= threshold]] = True
        kept[rows_here] = chunk_kept
    return kept
