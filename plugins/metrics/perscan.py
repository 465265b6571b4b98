"""Per-scan moving-object segmentation scores, and how much of a cleaned map's SA loss is resolution.

- ``per_scan_iou``: the MOS protocol (LiDAR-MOS / 4DMOS, Dynablox): moving is the positive class,
  IoU = TP / (TP + FP + FN), precision = TP / (TP + FP), recall = TP / (TP + FN), over the points of
  each scan within a range window of that scan's sensor. Needs per-point labels.
- ``resolution_loss``: splits the static points a cleaned map lost (the FP of the point-wise
  transfer) into those with an output point within the output's own resolution (lost to its
  voxelization) and real false removals.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from dynbench.harness.evaluation import EvalInputs, NotApplicable
from dynbench.plugins.metrics.voxel import _distances


def _ratio(part: int, whole: int) -> float | None:
    return None if whole == 0 else 100.0 * part / whole


def iou_scores(tp: int, fp: int, fn: int) -> dict[str, float | None]:
    return {"IoU": _ratio(tp, tp + fp + fn), "precision": _ratio(tp, tp + fp), "recall": _ratio(tp, tp + fn)}


def evaluate_per_scan_iou(inputs: EvalInputs, min_range_m: float, max_range_m: float) -> dict[str, Any]:
    if inputs.output.kind != "labels":
        raise NotApplicable(f"{inputs.output.path.name} has no per-point labels (per-scan scores need them)")
    frames = inputs.frames()
    if frames is None:
        raise NotApplicable("the ground truth is not the concatenation of the scans")
    offsets, origins = frames
    counts = np.diff(offsets)
    origin_of_point = np.repeat(origins, counts, axis=0)
    diff = inputs.gt_xyz.astype(np.float64) - origin_of_point
    reach = np.sqrt(diff[:, 0] * diff[:, 0] + diff[:, 1] * diff[:, 1] + diff[:, 2] * diff[:, 2])
    window = (reach >= min_range_m) & (reach <= max_range_m)
    truth, predicted = inputs.gt_dynamic, inputs.predicted_dynamic()
    scan = np.repeat(np.arange(len(counts)), counts)

    def per_scan(mask: np.ndarray) -> np.ndarray:
        return np.bincount(scan[mask & window], minlength=len(counts))

    tp, fp, fn = per_scan(truth & predicted), per_scan(~truth & predicted), per_scan(truth & ~predicted)
    union = tp + fp + fn
    scored = union > 0  # a scan with nothing moving, predicted or true, has no IoU to average
    per_scan_iou = 100.0 * tp[scored] / union[scored]
    totals = int(tp.sum()), int(fp.sum()), int(fn.sum())
    return {
        **iou_scores(*totals),
        "mean_scan_IoU": float(per_scan_iou.mean()) if scored.any() else None,
        "TP": totals[0], "FP": totals[1], "FN": totals[2],
        "points_in_window": int(np.count_nonzero(window)),
        "scans": len(counts),
        "scans_scored": int(np.count_nonzero(scored)),
    }


#: The resolution is looked for among output points this close to the sampled ones.
RESOLUTION_SEARCH_M = 2.0


def _near_tree(output_xyz: np.ndarray, queries: np.ndarray, radius: float):
    """A k-d tree over the output points that may lie within ``radius`` of a query, and those
    points (a tree over the whole map would cost seconds on a 17 M-point one)."""
    from dynbench.harness.transfer import near_candidates, output_kdtree

    points = np.take(output_xyz, near_candidates(output_xyz, queries, radius), axis=0)
    return (output_kdtree(points) if len(points) else None), points


def output_resolution(output_xyz: np.ndarray, sample: int) -> float:
    """The median distance from an output point to its nearest other output point, over an evenly
    strided sample: a voxel-centre output's voxel size (farther than 2 m counts as 2 m)."""
    if len(output_xyz) < 2:
        return 0.0
    rows = np.unique(np.linspace(0, len(output_xyz) - 1, min(sample, len(output_xyz))).round().astype(np.int64))
    queries = np.take(output_xyz, rows, axis=0)
    tree, _ = _near_tree(output_xyz, queries, RESOLUTION_SEARCH_M)
    distances, _ = tree.query(queries.astype(np.float64), k=2, distance_upper_bound=RESOLUTION_SEARCH_M)
    return float(np.median(np.minimum(distances.reshape(len(rows), 2)[:, 1], RESOLUTION_SEARCH_M)))


def share_of_ground_truth_points(inputs: EvalInputs, output_xyz: np.ndarray, sample: int) -> float:
    """The share of an evenly strided sample of output points that are ground-truth points
    exactly (at float32 distance 0 from one: all three coordinates equal, up to differences whose
    square underflows, < 1e-22 m): 1 for a method that keeps raw points."""
    if len(output_xyz) == 0 or len(inputs.gt_xyz) == 0:
        return 0.0
    from dynbench.harness.transfer import removed_by_cleaned_map

    rows = np.unique(np.linspace(0, len(output_xyz) - 1, min(sample, len(output_xyz))).round().astype(np.int64))
    points = np.take(output_xyz, rows, axis=0)
    return float(np.count_nonzero(~removed_by_cleaned_map(points, inputs.gt_xyz, 0.0))) / len(points)


def evaluate_resolution_loss(inputs: EvalInputs, transfer_distance_m: float, resolution_m: float | None,
                             resolution_sample: int) -> dict[str, Any]:
    if inputs.output.kind != "cleaned_map":
        raise NotApplicable(f"{inputs.output.path.name} is per-point labels: no resolution to lose")
    output = inputs.output.points
    static = ~inputs.gt_dynamic
    lost = np.flatnonzero(static & inputs.predicted_dynamic(transfer_distance_m))
    raw_share = share_of_ground_truth_points(inputs, output, resolution_sample)
    if resolution_m is None:
        # A method that keeps raw points has no voxelization of its own to lose points to.
        raw = raw_share >= 0.5
        resolution_m = 0.0 if raw or len(output) == 0 else output_resolution(output, resolution_sample)
    resolution_lost = 0
    if len(lost) and len(output) and resolution_m > transfer_distance_m:
        queries = np.take(inputs.gt_xyz, lost, axis=0)
        tree, near = _near_tree(output, queries, resolution_m)
        if tree is not None:
            distances, nearest = tree.query(queries.astype(np.float64), k=1, distance_upper_bound=resolution_m + 1e-6)
            found = np.isfinite(distances)
            # Decided on the documented formula, not the tree's rounding (a point on the radius counts).
            exact = _distances(queries[found], np.take(near, nearest[found], axis=0))
            resolution_lost = int(np.count_nonzero(exact <= resolution_m))
    static_total = int(np.count_nonzero(static))
    kept_static = static_total - len(lost)
    return {
        "resolution_m": resolution_m,
        "raw_point_share": raw_share,
        "static_lost": len(lost),
        "resolution_lost": resolution_lost,
        "false_removals": len(lost) - resolution_lost,
        "SA": _ratio(kept_static, static_total),
        "SA_without_resolution_loss": _ratio(kept_static + resolution_lost, static_total),
        "point_ratio": None if len(inputs.gt_xyz) == 0 else len(output) / len(inputs.gt_xyz),
    }
