"""The harness's scoring contract: which ground-truth points did a cleaned map remove?

Every score of a cleaned map, and the validation of a run's output, rests on this one rule, so it
lives in the harness; metric plugins reach it through ``EvalInputs.predicted_dynamic``.

The published benchmark (KTH-RPL/DynamicMap_Benchmark, ``scripts/cpp/export_eval_pcd.cpp``) builds
a PCL ``KdTreeFLANN`` over the method's output and, for every ground-truth point, takes the nearest
output point. With ``d2`` the float32 squared distance FLANN returns, it marks the point dynamic
(removed) when ``std::sqrt(d2) > min_dis`` (``min_dis = std::stof("0.05")``), else static (kept).
So the rule is **kept iff sqrtf(d2) <= 0.05f**: the threshold itself is *inclusive* (kept), the
comparison is on the rooted distance, all in float32.

The rule is decided for every pair exactly as written, with no k-d tree rounding and no band of
doubt, by a compiled kernel (``harness/kernels/transfer.cpp``, called through
:mod:`dynbench.harness.kernels`): both clouds are sorted into cells of twice the distance, and each
ground-truth point is tested against the output points of its own cell first, then of the
neighbouring cells across the faces it is within reach of. Ground-truth points sorted the same way
walk the cells forward, so the whole transfer is two radix sorts and one merge, on every CPU the
process may use; the answer never depends on the thread count.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from pykdtree.kdtree import KDTree

#: The contract's distance: half the 0.1 m voxel of the seed benchmark, the published tool's ``min_dis``.
TRANSFER_DISTANCE_M = 0.05


def output_kdtree(output_xyz: np.ndarray) -> KDTree:
    """A k-d tree over ``output_xyz``: pykdtree over the float64 points, leaves of 64 (faster to
    build than small ones; the metrics that search an output build it over candidates only)."""
    from pykdtree.kdtree import KDTree

    return KDTree(np.ascontiguousarray(output_xyz, dtype=np.float64), leafsize=64)


def _column_bounds(xyz: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per-axis minimum and maximum as float64. One reduction per column: numpy's ``min(axis=0)``
    of an (N, 3) array walks it three values at a time and is about eight times slower."""
    low = np.array([xyz[:, axis].min() for axis in range(3)], dtype=np.float64)
    high = np.array([xyz[:, axis].max() for axis in range(3)], dtype=np.float64)
    return low, high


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


def removed_by_cleaned_map(gt_xyz: np.ndarray, output_xyz: np.ndarray, distance_m: float) -> np.ndarray:
    """For each ground-truth point, True where the cleaned map no longer has it (predicted dynamic).

    A point is kept when some output point lies within ``distance_m`` (inclusive, compared as the
    float32 ``sqrtf`` of the float32 squared distance, exactly as the published tool). An empty
    output keeps nothing: every point is removed. (The published tool leaves labels untouched when
    its search fails on an empty cloud; we treat "nothing kept" as what it means.) A point with a
    NaN or infinite coordinate is within reach of nothing.
    """
    from dynbench.harness import kernels

    return kernels.removed_by_cleaned_map(gt_xyz, output_xyz, np.float32(distance_m))
