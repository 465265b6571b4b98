"""Voxel-wise protocols: ERASOR's preservation / rejection rates and FreeDOM's strict voxel sets.

Both give PR (static preserved, %), RR (dynamic rejected, %) and F1 = 2 PR RR / (PR + RR), in
percent. docs/metrics.md states each rule, with the source it follows and which side is inclusive.

- ``voxel_prpr``: as ERASOR's ``scripts/analysis.py`` scores a map. The ground truth and the estimate
  are voxelized as ``erasor_utils::voxelize_preserving_labels`` does (PCL ``VoxelGrid`` centroids,
  each labelled by its nearest source point); every ground-truth centroid is matched to its nearest
  estimate centroid and counts as preserved when that is closer than ``voxel * sqrt(3) / 2`` and
  both are of the same class. The estimate is the ground-truth points the method kept, by the
  harness's scoring contract, with their labels: what ERASOR's label-carrying outputs are.
- ``strict_voxel``: as FreeDOM's ``static_map_evaluate.cpp``: hashed voxel indices of the ground
  truth and of the method's own output points; a ground-truth voxel is preserved when the output
  occupies it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from dynbench.harness.evaluation import EvalInputs

#: Cell keys pack three axis indices of this many bits into one int64.
_AXIS_BITS = 21
#: Grids of at most this many cells are kept as dense bitmaps (128 MiB of bools), else sorted keys.
_DENSE_CELLS = 1 << 27
#: Distances within this of the match radius are decided again by the documented float64 formula,
#: so the k-d tree's own rounding never decides a point on the radius.
_RADIUS_BAND_M = 1e-9


def percent_scores(static_preserved: int, static_total: int, dynamic_preserved: int,
                   dynamic_total: int) -> dict[str, float | None]:
    """PR, RR and F1 in percent; a ratio over an empty class is ``None``, and so is F1 then."""
    pr = None if static_total == 0 else 100.0 * static_preserved / static_total
    rr = None if dynamic_total == 0 else 100.0 - 100.0 * dynamic_preserved / dynamic_total
    if pr is None or rr is None:
        f1 = None
    else:
        f1 = 0.0 if pr + rr == 0 else 2.0 * pr * rr / (pr + rr)
    return {"PR": pr, "RR": rr, "F1": f1}


# -- PCL VoxelGrid voxel indices and ERASOR's label-preserving centroids ---------------------------
def pcl_voxel_indices(xyz: np.ndarray, voxel_m: float) -> np.ndarray:
    """(N, 3) int64: ``floor(p * (1 / leaf))`` per axis, all in float32, as PCL's VoxelGrid."""
    inverse = np.float32(1.0) / np.float32(voxel_m)
    out = np.empty((len(xyz), 3), dtype=np.int64)
    for axis in range(3):
        out[:, axis] = np.floor(np.asarray(xyz[:, axis], dtype=np.float32) * inverse)
    return out


def _pack(indices: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """One int64 key per row of ``indices`` (relative to their minimum), and that minimum."""
    low = indices.min(axis=0) if len(indices) else np.zeros(3, np.int64)
    span = (indices.max(axis=0) - low) if len(indices) else np.zeros(3, np.int64)
    if np.any(span >= 2**_AXIS_BITS):
        raise ValueError("the cloud spans more voxels than the packed keys hold (2^21 per axis)")
    keys = np.zeros(len(indices), dtype=np.int64)
    for axis in range(3):
        keys |= (indices[:, axis] - low[axis]) << (_AXIS_BITS * (2 - axis))
    return keys, low


@dataclass(frozen=True)
class VoxelGrid:
    """The ground truth grouped by voxel: ``order`` sorts the points by voxel key (stably, so a
    subset keeps the relative order of its points), ``starts`` marks each voxel's first row."""

    order: np.ndarray
    starts: np.ndarray
    counts: np.ndarray
    voxel_of_sorted: np.ndarray
    centroids: np.ndarray  # (V, 3) float32
    labels: np.ndarray  # (V,) uint8


def _segment_starts(sorted_keys: np.ndarray) -> np.ndarray:
    first = np.ones(len(sorted_keys), dtype=bool)
    np.not_equal(sorted_keys[1:], sorted_keys[:-1], out=first[1:])
    return np.flatnonzero(first)


def _centroids_and_labels(xyz_sorted: np.ndarray, labels_sorted: np.ndarray,
                          starts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per run of rows (voxel): the float64 mean of its points rounded to float32 (PCL writes
    float32 centroids), and the label of the point nearest to it (squared float64 distance of the
    float32 values; the first such point in order on a tie)."""
    counts = np.diff(np.append(starts, len(xyz_sorted)))
    centroids = np.empty((len(starts), 3), dtype=np.float32)
    d2 = np.zeros(len(xyz_sorted), dtype=np.float64)
    for axis in range(3):
        column = xyz_sorted[:, axis].astype(np.float64)
        centroids[:, axis] = np.add.reduceat(column, starts) / counts
        diff = column - np.repeat(centroids[:, axis].astype(np.float64), counts)
        d2 += diff * diff
    nearest = np.minimum.reduceat(d2, starts)
    rows = np.arange(len(d2))
    first_nearest = np.minimum.reduceat(np.where(d2 == np.repeat(nearest, counts), rows, len(d2)), starts)
    return centroids, labels_sorted[first_nearest]


def pcl_voxel_grid(xyz: np.ndarray, labels: np.ndarray, voxel_m: float) -> VoxelGrid:
    keys, _ = _pack(pcl_voxel_indices(xyz, voxel_m))
    order = np.argsort(keys, kind="stable")
    sorted_keys = keys[order]
    starts = _segment_starts(sorted_keys)
    counts = np.diff(np.append(starts, len(order)))
    voxel_of_sorted = np.repeat(np.arange(len(starts), dtype=np.int64), counts)
    centroids, voxel_labels = _centroids_and_labels(xyz[order], labels[order], starts)
    return VoxelGrid(order, starts, counts, voxel_of_sorted, centroids, voxel_labels)


def _distances(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise Euclidean distance of float32 points, in float64, squares summed x, y, z."""
    diff = np.asarray(a, np.float64) - np.asarray(b, np.float64)
    return np.sqrt(diff[:, 0] * diff[:, 0] + diff[:, 1] * diff[:, 1] + diff[:, 2] * diff[:, 2])


def _nearest(targets: np.ndarray, queries: np.ndarray, reach: float) -> tuple[np.ndarray, np.ndarray]:
    """For each query, (distance, index) of its nearest target by :func:`_distances`, the lowest
    index among equally near ones; ``inf, -1`` beyond ``reach``."""
    from pykdtree.kdtree import KDTree

    distance = np.full(len(queries), np.inf)
    index = np.full(len(queries), -1, dtype=np.int64)
    if len(targets) == 0 or len(queries) == 0:
        return distance, index
    targets64 = np.ascontiguousarray(targets, dtype=np.float64)
    tree = KDTree(targets64, leafsize=32)
    k = min(2, len(targets))
    d, i = tree.query(np.ascontiguousarray(queries, dtype=np.float64), k=k, distance_upper_bound=reach)
    d, i = d.reshape(len(queries), k), i.reshape(len(queries), k)
    found = np.isfinite(d[:, 0])
    index[found] = i[found, 0]
    distance[found] = _distances(queries[found], targets[index[found]])
    # Two candidates this close: the tree's order and rounding must not pick; decide by the formula.
    unsure = np.zeros(len(queries), bool)
    if k == 2:
        second = np.isfinite(d[:, 1])
        unsure[second] = d[second, 1] - d[second, 0] <= _RADIUS_BAND_M
    for row in np.flatnonzero(unsure):
        kk = 8
        while True:
            kk = min(kk, len(targets))
            dd, ii = tree.query(queries[row: row + 1].astype(np.float64), k=kk, distance_upper_bound=reach)
            dd, ii = np.atleast_1d(dd[0]), np.atleast_1d(ii[0])
            if kk == len(targets) or not np.isfinite(dd[-1]) or dd[-1] > dd[0] + 2 * _RADIUS_BAND_M:
                break
            kk *= 4
        candidates = ii[np.isfinite(dd)]
        exact = _distances(np.repeat(queries[row: row + 1], len(candidates), axis=0), targets[candidates])
        best = exact.min()
        index[row] = candidates[exact == best].min()
        distance[row] = best
    return distance, index


def evaluate_voxel_prpr(inputs: EvalInputs, voxel_m: float, match_distance_m: float,
                        transfer_distance_m: float) -> dict[str, Any]:
    gt_labels = inputs.gt_labels
    grid = inputs.derive(("voxel_prpr_grid", float(voxel_m)), lambda: pcl_voxel_grid(inputs.gt_xyz, gt_labels, voxel_m))
    gt_dynamic_voxel = grid.labels == 1
    static_total = int(np.count_nonzero(~gt_dynamic_voxel))
    dynamic_total = len(grid.labels) - static_total
    kept_sorted = inputs.kept(transfer_distance_m)[grid.order]
    kept_counts = np.add.reduceat(kept_sorted.astype(np.int64), grid.starts) if len(grid.starts) else np.zeros(0, np.int64)
    untouched = kept_counts == grid.counts
    touched_kept = ~untouched & (kept_counts > 0)

    # The estimate: one centroid per voxel with a kept point; an untouched voxel's is the ground
    # truth's own (same points, same order, same sums), the others are computed from their kept points.
    est_centroids = grid.centroids.copy()
    est_labels = grid.labels.copy()
    rows = np.flatnonzero(kept_sorted & touched_kept[grid.voxel_of_sorted])
    if len(rows):
        sub_starts = _segment_starts(grid.voxel_of_sorted[rows])
        centroids, labels = _centroids_and_labels(inputs.gt_xyz[grid.order[rows]], gt_labels[grid.order[rows]], sub_starts)
        voxels = grid.voxel_of_sorted[rows[sub_starts]]
        est_centroids[voxels] = centroids
        est_labels[voxels] = labels
    present = kept_counts > 0
    est_index = np.flatnonzero(present)

    # Untouched voxels match themselves at distance 0; the rest look for their nearest estimate.
    same_class = np.zeros(len(grid.labels), dtype=bool)
    same_class[untouched] = True
    pending = np.flatnonzero(~untouched)
    distance, nearest = _nearest(est_centroids[est_index], grid.centroids[pending], match_distance_m + 1e-6)
    matched = distance < match_distance_m
    partner = est_index[nearest[matched]]
    same_class[pending[matched]] = est_labels[partner] == grid.labels[pending[matched]]
    static_preserved = int(np.count_nonzero(same_class & ~gt_dynamic_voxel))
    dynamic_preserved = int(np.count_nonzero(same_class & gt_dynamic_voxel))
    return {
        **percent_scores(static_preserved, static_total, dynamic_preserved, dynamic_total),
        "static_voxels": static_total,
        "dynamic_voxels": dynamic_total,
        "static_preserved": static_preserved,
        "dynamic_preserved": dynamic_preserved,
        "estimate_voxels": len(est_index),
    }


# -- FreeDOM's strict voxel sets ---------------------------------------------------------------------
def freedom_voxel_indices(xyz: np.ndarray, voxel_m: float) -> np.ndarray:
    """(N, 3) int64: ``floor(double(p) * (1.0 / voxel))`` per axis, as FreeDOM's evaluator."""
    inverse = 1.0 / float(voxel_m)
    out = np.empty((len(xyz), 3), dtype=np.int64)
    for axis in range(3):
        out[:, axis] = np.floor(np.asarray(xyz[:, axis], dtype=np.float64) * inverse)
    return out


@dataclass(frozen=True)
class VoxelSets:
    """The ground truth's occupied voxels: any static point makes a voxel static; a voxel with
    dynamic points only is dynamic. ``lookup`` says, for other indices, which voxel they hit."""

    low: np.ndarray
    dims: np.ndarray
    static: np.ndarray  # dense: bool per cell; sparse: sorted keys
    dynamic: np.ndarray
    dense: bool

    def flat(self, indices: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Cell numbers of ``indices`` inside the ground truth's box, and which rows those are."""
        rel = indices - self.low
        inside = np.all((rel >= 0) & (rel < self.dims), axis=1)
        rel = rel[inside]
        if self.dense:
            flat = (rel[:, 0] * self.dims[1] + rel[:, 1]) * self.dims[2] + rel[:, 2]
        else:
            flat = (rel[:, 0] << (2 * _AXIS_BITS)) | (rel[:, 1] << _AXIS_BITS) | rel[:, 2]
        return flat, inside


def strict_voxel_sets(xyz: np.ndarray, labels: np.ndarray, voxel_m: float) -> VoxelSets:
    indices = freedom_voxel_indices(xyz, voxel_m)
    low = indices.min(axis=0) if len(indices) else np.zeros(3, np.int64)
    dims = (indices.max(axis=0) - low + 1) if len(indices) else np.ones(3, np.int64)
    dense = int(np.prod(dims)) <= _DENSE_CELLS
    if not dense and np.any(dims > 2**_AXIS_BITS):
        raise ValueError("the ground truth spans more voxels than the packed keys hold (2^21 per axis)")
    sets = VoxelSets(low, dims, np.zeros(0), np.zeros(0), dense)
    flat, _ = sets.flat(indices)
    is_static = labels == 0
    if dense:
        static = np.zeros(int(np.prod(dims)), dtype=bool)
        static[flat[is_static]] = True
        dynamic = np.zeros(int(np.prod(dims)), dtype=bool)
        dynamic[flat[~is_static]] = True
        dynamic &= ~static
    else:
        static = np.unique(flat[is_static])
        dynamic = np.setdiff1d(np.unique(flat[~is_static]), static, assume_unique=True)
    return VoxelSets(low, dims, static, dynamic, dense)


def evaluate_strict_voxel(inputs: EvalInputs, voxel_m: float) -> dict[str, Any]:
    sets = inputs.derive(("strict_voxel_sets", float(voxel_m)),
                         lambda: strict_voxel_sets(inputs.gt_xyz, inputs.gt_labels, voxel_m))
    flat, _ = sets.flat(freedom_voxel_indices(inputs.output_points(), voxel_m))
    if sets.dense:
        occupied = np.zeros(len(sets.static), dtype=bool)
        occupied[flat] = True
        static_total, dynamic_total = int(np.count_nonzero(sets.static)), int(np.count_nonzero(sets.dynamic))
        static_preserved = int(np.count_nonzero(occupied & sets.static))
        dynamic_preserved = int(np.count_nonzero(occupied & sets.dynamic))
        output_voxels = int(np.count_nonzero(occupied))
    else:
        occupied = np.unique(flat)
        static_total, dynamic_total = len(sets.static), len(sets.dynamic)
        static_preserved = len(np.intersect1d(occupied, sets.static, assume_unique=True))
        dynamic_preserved = len(np.intersect1d(occupied, sets.dynamic, assume_unique=True))
        output_voxels = len(occupied)
    return {
        **percent_scores(static_preserved, static_total, dynamic_preserved, dynamic_total),
        "static_voxels": static_total,
        "dynamic_voxels": dynamic_total,
        "static_preserved": static_preserved,
        "dynamic_preserved": dynamic_preserved,
        "output_voxels_on_gt": output_voxels,
    }


#: ERASOR's match radius: half a voxel's space diagonal.
def erasor_match_distance(voxel_m: float) -> float:
    return voxel_m * math.sqrt(3.0) / 2.0
