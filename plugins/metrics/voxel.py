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


# -- PCL VoxelGrid voxels (the index rule is the kernel's: harness/kernels/voxel_grid.hpp) ---------
@dataclass(frozen=True)
class VoxelGrid:
    """The ground truth grouped by PCL voxel. ``order`` lists the points sorted by voxel key and,
    within a voxel, by their ground-truth row (so any subset keeps its points' relative order);
    voxel ``j`` is ``order[starts[j]: starts[j] + counts[j]]``, its key ``keys[j]`` (ascending)."""

    order: np.ndarray
    starts: np.ndarray
    counts: np.ndarray
    keys: np.ndarray
    bits: tuple[int, int, int]
    centroids: np.ndarray  # (V, 3) float32
    labels: np.ndarray  # (V,) uint8
    dims: tuple[int, int, int] = (0, 0, 0)


def _centroids_and_labels(xyz: np.ndarray, labels: np.ndarray, rows: np.ndarray,
                          starts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per run ``rows[starts[j]: starts[j + 1]]`` of ground-truth rows (a voxel): the mean of its
    points (summed in float64 in run order) rounded to float32 (PCL writes float32 centroids), and
    the label of the point nearest to it (squared float64 distance of the float32 values; the
    first on a tie). Compiled: ``harness/kernels/voxel_grid.cpp``."""
    from dynbench.harness import kernels

    return kernels.centroids_and_labels(xyz, labels, rows, starts)


def pcl_voxel_grid(xyz: np.ndarray, labels: np.ndarray, voxel_m: float) -> VoxelGrid:
    n = len(xyz)
    inverse = np.float32(1.0) / np.float32(voxel_m)
    # The index is monotonic in the coordinate: the box's corners come from the extreme points.
    low, dims = [], []
    for axis in range(3):
        column = np.asarray(xyz[:, axis], dtype=np.float32)
        lo = int(np.floor(column.min() * inverse)) if n else 0
        hi = int(np.floor(column.max() * inverse)) if n else 0
        low.append(lo)
        dims.append(hi - lo + 1)
    bits = tuple(max(1, (d - 1).bit_length()) for d in dims)
    if sum(bits) > 63:
        raise ValueError("the cloud spans more voxels than one int64 key holds")
    from dynbench.harness import kernels

    order, starts, voxel_keys, centroids, voxel_labels = kernels.pcl_voxel_grid(
        xyz, labels, np.float32(voxel_m), np.array(low, np.int64), bits)
    counts = np.diff(np.append(starts, n)).astype(np.int32)
    return VoxelGrid(order, starts, counts, voxel_keys, bits, centroids, voxel_labels, (dims[0], dims[1], dims[2]))


# Row gathers use np.take(axis=0): numpy's fancy indexing of an (N, 3) array is 2-3x slower.
def _distances(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise Euclidean distance of float32 points, in float64, squares summed x, y, z."""
    diff = np.asarray(a, np.float64) - np.asarray(b, np.float64)
    return np.sqrt(diff[:, 0] * diff[:, 0] + diff[:, 1] * diff[:, 1] + diff[:, 2] * diff[:, 2])


@dataclass(frozen=True)
class Estimate:
    """The estimate's centroids and labels: the ground truth's own for voxels the method left
    untouched, ``centroids`` / ``labels`` for the (sorted) ``changed`` voxels."""

    grid: VoxelGrid
    present: np.ndarray
    changed: np.ndarray
    centroids: np.ndarray
    labels: np.ndarray

    def _slots(self, voxels: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        slot = np.minimum(np.searchsorted(self.changed, voxels), max(len(self.changed) - 1, 0))
        is_changed = (self.changed[slot] == voxels) if len(self.changed) else np.zeros(len(voxels), bool)
        return slot, is_changed

    def centroids_of(self, voxels: np.ndarray) -> np.ndarray:
        out = np.take(self.grid.centroids, voxels, axis=0)
        slot, is_changed = self._slots(voxels)
        out[is_changed] = np.take(self.centroids, slot[is_changed], axis=0)
        return out

    def labels_of(self, voxels: np.ndarray) -> np.ndarray:
        out = self.grid.labels[voxels]
        slot, is_changed = self._slots(voxels)
        out[is_changed] = self.labels[slot[is_changed]]
        return out


def _nearest(targets: np.ndarray, queries: np.ndarray, reach: float) -> tuple[np.ndarray, np.ndarray]:
    """For each query, (distance, index) of its nearest target by :func:`_distances`, the lowest
    index among equally near ones; ``inf, -1`` beyond ``reach``. (A k-d tree: for match radii of a
    voxel or more, where the neighbourhood search does not apply.)"""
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
    if match_distance_m < voxel_m:
        # A nearer estimate centroid than a voxel lies in one of the 27 voxels around (it is in the
        # closed cube of its own): the compiled neighbourhood match.
        from dynbench.harness import kernels

        static_preserved, dynamic_preserved, estimate_voxels = kernels.voxel_prpr_match(
            inputs.gt_xyz, gt_labels, grid.order, grid.starts, grid.keys, grid.centroids, grid.labels, grid.bits,
            grid.dims, inputs.kept(transfer_distance_m), match_distance_m)
    else:
        static_preserved, dynamic_preserved, estimate_voxels = _match_by_tree(
            inputs, grid, match_distance_m, transfer_distance_m)
    return {
        **percent_scores(static_preserved, static_total, dynamic_preserved, dynamic_total),
        "static_voxels": static_total,
        "dynamic_voxels": dynamic_total,
        "static_preserved": static_preserved,
        "dynamic_preserved": dynamic_preserved,
        "estimate_voxels": estimate_voxels,
    }


def _match_by_tree(inputs: EvalInputs, grid: VoxelGrid, match_distance_m: float,
                   transfer_distance_m: float) -> tuple[int, int, int]:
    """The same match as the compiled one, for a match radius of a voxel or more (a k-d tree)."""
    gt_labels = inputs.gt_labels
    kept_sorted = inputs.kept(transfer_distance_m)[grid.order]
    kept_counts = np.add.reduceat(kept_sorted, grid.starts, dtype=np.int64) if len(grid.starts) else np.zeros(0, np.int64)
    untouched = kept_counts == grid.counts
    present = kept_counts > 0

    # The estimate: one centroid per voxel with a kept point; an untouched voxel's is the ground
    # truth's own (same points, same order, same sums), the others are computed from their kept points.
    touched_present = np.flatnonzero(~untouched & present)
    centroids, labels = np.zeros((0, 3), np.float32), np.zeros(0, np.uint8)
    if len(touched_present):
        positions = np.flatnonzero(kept_sorted & np.repeat(~untouched & present, grid.counts))
        runs = kept_counts[touched_present]  # each such voxel's kept points, in voxel order
        sub_starts = np.concatenate([[0], np.cumsum(runs)[:-1]])
        centroids, labels = _centroids_and_labels(inputs.gt_xyz, gt_labels, grid.order[positions], sub_starts)
    del kept_sorted
    estimate = Estimate(grid, present, touched_present, centroids, labels)

    # Untouched voxels match themselves at distance 0; the rest look for their nearest estimate.
    same_class = untouched.copy()
    pending = np.flatnonzero(~untouched)
    est_index = np.flatnonzero(present)
    distance, nearest = _nearest(estimate.centroids_of(est_index), np.take(grid.centroids, pending, axis=0),
                                 match_distance_m + 1e-6)
    partner = np.where(nearest >= 0, est_index[np.maximum(nearest, 0)], -1)
    matched = distance < match_distance_m
    same_class[pending[matched]] = estimate.labels_of(partner[matched]) == grid.labels[pending[matched]]
    gt_dynamic_voxel = grid.labels == 1
    return (int(np.count_nonzero(same_class & ~gt_dynamic_voxel)), int(np.count_nonzero(same_class & gt_dynamic_voxel)),
            int(np.count_nonzero(present)))


# -- FreeDOM's strict voxel sets ---------------------------------------------------------------------
def _freedom_axis(column: np.ndarray, voxel_m: float, product: np.ndarray, out: np.ndarray) -> np.ndarray:
    """FreeDOM's voxel index along one axis: ``floor(double(p) * (1.0 / voxel))``; ``product`` is
    float64 scratch, ``out`` int64."""
    np.multiply(column, 1.0 / float(voxel_m), out=product, dtype=np.float64)
    np.floor(product, out=product)
    out[...] = product
    return out


@dataclass(frozen=True)
class VoxelSets:
    """The ground truth's occupied voxels: any static point makes a voxel static; a voxel with
    dynamic points only is dynamic. ``static`` and ``dynamic`` are bools per cell of the ground
    truth's box (``dense``) or sorted cell numbers."""

    low: np.ndarray
    dims: np.ndarray
    static: np.ndarray
    dynamic: np.ndarray
    dense: bool

    def flat(self, xyz: np.ndarray, voxel_m: float) -> np.ndarray:
        """The cell numbers of the points of ``xyz`` inside the ground truth's box (FreeDOM's
        voxel index, one axis at a time, in place: no (N, 3) temporaries)."""
        flat = np.zeros(len(xyz), dtype=np.int64)
        inside = np.ones(len(xyz), dtype=bool)
        column = np.empty(len(xyz), dtype=np.float64)
        index = np.empty(len(xyz), dtype=np.int64)
        for axis in range(3):
            _freedom_axis(xyz[:, axis], voxel_m, column, index)
            index -= self.low[axis]
            inside &= (index >= 0) & (index < self.dims[axis])
            if self.dense:
                flat *= self.dims[axis]
                flat += index
            else:
                index <<= _AXIS_BITS * (2 - axis)
                flat |= index
        return flat if inside.all() else flat[inside]


def strict_voxel_sets(xyz: np.ndarray, labels: np.ndarray, voxel_m: float) -> VoxelSets:
    if len(xyz):
        low = np.array([np.floor(np.float64(xyz[:, a].min()) * (1.0 / voxel_m)) for a in range(3)], np.int64)
        high = np.array([np.floor(np.float64(xyz[:, a].max()) * (1.0 / voxel_m)) for a in range(3)], np.int64)
    else:
        low, high = np.zeros(3, np.int64), np.zeros(3, np.int64)
    dims = high - low + 1
    dense = int(np.prod(dims)) <= _DENSE_CELLS
    if not dense and np.any(dims > 2**_AXIS_BITS):
        raise ValueError("the ground truth spans more voxels than the packed keys hold (2^21 per axis)")
    empty = VoxelSets(low, dims, np.zeros(0), np.zeros(0), dense)
    if dense:
        from dynbench.harness import kernels

        static = np.zeros(int(np.prod(dims)), dtype=bool)
        dynamic = np.zeros(int(np.prod(dims)), dtype=bool)
        kernels.mark_freedom_voxels(xyz, voxel_m, low, dims, static, labels, want_dynamic=False)
        kernels.mark_freedom_voxels(xyz, voxel_m, low, dims, dynamic, labels, want_dynamic=True)
        dynamic &= ~static
    else:
        flat = empty.flat(xyz, voxel_m)
        is_static = labels == 0
        static = np.unique(flat[is_static])
        dynamic = np.setdiff1d(np.unique(flat[~is_static]), static, assume_unique=True)
    return VoxelSets(low, dims, static, dynamic, dense)


def evaluate_strict_voxel(inputs: EvalInputs, voxel_m: float) -> dict[str, Any]:
    sets = inputs.derive(("strict_voxel_sets", float(voxel_m)),
                         lambda: strict_voxel_sets(inputs.gt_xyz, inputs.gt_labels, voxel_m))
    points = inputs.output_points()
    if sets.dense:
        from dynbench.harness import kernels

        occupied = np.zeros(len(sets.static), dtype=bool)
        kernels.mark_freedom_voxels(points, voxel_m, sets.low, sets.dims, occupied)
        static_total, dynamic_total = int(np.count_nonzero(sets.static)), int(np.count_nonzero(sets.dynamic))
        static_preserved = int(np.count_nonzero(occupied & sets.static))
        dynamic_preserved = int(np.count_nonzero(occupied & sets.dynamic))
        output_voxels = int(np.count_nonzero(occupied))
    else:
        occupied = np.unique(sets.flat(points, voxel_m))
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
