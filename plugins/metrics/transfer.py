"""Transfer a cleaned map onto the ground truth: which ground-truth points did the method remove?

The published benchmark (KTH-RPL/DynamicMap_Benchmark, ``scripts/cpp/export_eval_pcd.cpp``) builds
a PCL ``KdTreeFLANN`` over the method's output and, for every ground-truth point, takes the nearest
output point. With ``d2`` the float32 squared distance FLANN returns, it marks the point dynamic
(removed) when ``std::sqrt(d2) > min_dis`` (``min_dis = std::stof("0.05")``), else static (kept).
So the rule is **kept iff sqrtf(d2) <= 0.05f**: the threshold itself is *inclusive* (kept), the
comparison is on the rooted distance, all in float32.

We reproduce that bit for bit without a float32 k-d tree, in three steps, fastest first:

1. a cell test: two points in the same cube of side ``(t - 2 BORDER_M) / sqrt(3)`` are surely
   within ``t``, so every ground-truth point that shares a cell with an output point is kept. This
   settles almost all points of a real cleaned map (methods keep raw-map points or voxel centres)
   with a sort and a search, far faster than a tree query;
2. a float64 cKDTree query, with ``distance_upper_bound``, for the remaining points;
3. only points within ``BORDER_M`` of the threshold can come out differently in float32; those
   few are re-decided with the float32 formula over every output point nearby.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

#: Half-width of the band around the threshold where float32 rounding could flip a decision.
#: float32 distances near 0.05 m are off by ~1e-8 m at most (the coordinate differences of points
#: that close are exact by Sterbenz's lemma), so 1e-6 m leaves two orders of magnitude to spare.
BORDER_M = 1e-6


def float32_distance(gt_point: np.ndarray, candidates: np.ndarray) -> np.ndarray:
    """The distance PCL computes: float32 differences, squares summed x, y, z in order, sqrtf."""
    diff = candidates.astype(np.float32) - gt_point.astype(np.float32)
    d2 = diff[:, 0] * diff[:, 0] + diff[:, 1] * diff[:, 1] + diff[:, 2] * diff[:, 2]
    return np.sqrt(d2, dtype=np.float32)


#: Cell keys pack three axis indices of this many bits into one int64.
_AXIS_BITS = 21


def _cell_keys(xyz: np.ndarray, origin: np.ndarray, cell_m: float) -> np.ndarray:
    """One int64 per point naming its cube; in-place float64 work, one column at a time."""
    keys = np.zeros(len(xyz), dtype=np.int64)
    column = np.empty(len(xyz), dtype=np.float64)
    index = np.empty(len(xyz), dtype=np.int64)
    for axis in range(3):
        np.subtract(xyz[:, axis], origin[axis], out=column)
        column *= 1.0 / cell_m
        np.floor(column, out=column)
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


def _shares_cell_with_output(gt_xyz: np.ndarray, output_xyz: np.ndarray, within_m: float) -> np.ndarray:
    """True for ground-truth points that share a cube of diagonal ``within_m`` with an output point.

    Such a point is surely within ``within_m`` of the output. False means "not decided here".
    """
    cell_m = within_m / np.sqrt(3.0)
    if cell_m <= 0:
        return np.zeros(len(gt_xyz), dtype=bool)
    gt_low, gt_high = _column_bounds(gt_xyz)
    output_low, output_high = _column_bounds(output_xyz)
    origin = np.minimum(gt_low, output_low)
    extent = np.maximum(gt_high, output_high) - origin
    if np.any(extent / cell_m >= 2**_AXIS_BITS - 1):
        return np.zeros(len(gt_xyz), dtype=bool)  # too large for packed keys: let the tree decide
    output_keys = np.sort(_cell_keys(output_xyz, origin, cell_m))
    gt_keys = _cell_keys(gt_xyz, origin, cell_m)
    # Searching sorted needles walks the sorted output keys forward: cache friendly, ~10x faster.
    order = np.argsort(gt_keys)
    sorted_gt_keys = gt_keys[order]
    position = np.minimum(np.searchsorted(output_keys, sorted_gt_keys), len(output_keys) - 1)
    shares = np.empty(len(gt_xyz), dtype=bool)
    shares[order] = output_keys[position] == sorted_gt_keys
    return shares


def removed_by_cleaned_map(gt_xyz: np.ndarray, output_xyz: np.ndarray, distance_m: float) -> np.ndarray:
    """For each ground-truth point, True where the cleaned map no longer has it (predicted dynamic).

    A point is kept when some output point lies within ``distance_m`` (inclusive, compared as the
    float32 ``sqrtf`` of the float32 squared distance, exactly as the published tool). An empty
    output keeps nothing: every point is removed. (The published tool leaves labels untouched when
    its search fails on an empty cloud; we treat "nothing kept" as what it means.)
    """
    num_gt = len(gt_xyz)
    if len(output_xyz) == 0:
        return np.ones(num_gt, dtype=bool)
    if num_gt == 0:
        return np.zeros(0, dtype=bool)
    threshold = np.float32(distance_m)
    threshold64 = float(threshold)

    removed = np.zeros(num_gt, dtype=bool)
    pending = np.flatnonzero(~_shares_cell_with_output(gt_xyz, output_xyz, threshold64 - 2 * BORDER_M))
    if len(pending) == 0:
        return removed
    # Sliding-midpoint splits (balanced_tree=False) build much faster than median splits.
    tree = cKDTree(np.asarray(output_xyz, dtype=np.float64), balanced_tree=False, compact_nodes=False)
    nearest, _ = tree.query(
        np.asarray(gt_xyz[pending], dtype=np.float64),
        k=1,
        distance_upper_bound=threshold64 + 2 * BORDER_M,
        workers=-1,
    )
    removed[pending] = nearest > threshold64
    border = pending[np.abs(nearest - threshold64) <= BORDER_M]
    if len(border):
        gt_border = np.asarray(gt_xyz[border], dtype=np.float64)
        for row, neighbours in zip(border, tree.query_ball_point(gt_border, threshold64 + 2 * BORDER_M)):
            candidates = np.asarray(output_xyz[np.asarray(neighbours, dtype=np.intp)])
            removed[row] = not bool(np.any(float32_distance(gt_xyz[row], candidates) <= threshold))
    return removed
