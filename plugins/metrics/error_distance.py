"""Where the errors are (seed paper, Fig. 5): distances from mislabelled points to the nearest
correctly removed dynamic point.

For every false negative (dynamic, kept) the Euclidean distance, in metres, from its ground-truth
position to the nearest true positive (dynamic, removed); the same for false positives (static,
removed), also to the nearest true positive, since the paper defines the plot as "the distance from
mislabeled points to their nearest correct dynamic points". With no true positive at all the
distances are undefined: counts are reported, the distribution is ``None``.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from dynbench.harness.evaluation import EvalInputs


def distances_to_nearest(points: np.ndarray, targets: np.ndarray) -> np.ndarray:
    if len(points) == 0 or len(targets) == 0:
        return np.empty(0, dtype=np.float64)
    from pykdtree.kdtree import KDTree

    distances, _ = KDTree(np.ascontiguousarray(targets, dtype=np.float64)).query(
        np.ascontiguousarray(points, dtype=np.float64), k=1
    )
    return distances


def distribution(distances: np.ndarray, count: int, bin_edges: list[float], percentiles: list[float]) -> dict[str, Any]:
    """Histogram on fixed edges (left-closed bins, the last one closed) plus overflow, and percentiles."""
    summary: dict[str, Any] = {"count": count}
    if count and len(distances) == 0:  # errors exist but there is no true positive to measure to
        summary.update(histogram=None, percentiles=None, mean_m=None, max_m=None)
        return summary
    counts, _ = np.histogram(distances, bins=bin_edges)
    summary["histogram"] = {
        "bin_edges_m": list(bin_edges),
        "counts": counts.tolist(),
        "overflow": int(np.count_nonzero(distances > bin_edges[-1])),
    }
    # Linear interpolation between order statistics (numpy's default).
    summary["percentiles"] = (
        {f"p{p:g}": float(v) for p, v in zip(percentiles, np.percentile(distances, percentiles))}
        if len(distances) else {f"p{p:g}": None for p in percentiles}
    )
    summary["mean_m"] = float(distances.mean()) if len(distances) else None
    summary["max_m"] = float(distances.max()) if len(distances) else None
    return summary


def evaluate_error_distance(
    inputs: EvalInputs, transfer_distance_m: float, bin_edges_m: list[float], percentiles: list[float]
) -> dict[str, Any]:
    gt_dynamic = inputs.gt_dynamic
    predicted = inputs.predicted_dynamic(transfer_distance_m)
    true_positives = inputs.gt_xyz[gt_dynamic & predicted]
    false_negatives = inputs.gt_xyz[gt_dynamic & ~predicted]
    false_positives = inputs.gt_xyz[~gt_dynamic & predicted]
    return {
        "TP": len(true_positives),
        "fn_to_tp": distribution(
            distances_to_nearest(false_negatives, true_positives), len(false_negatives), bin_edges_m, percentiles
        ),
        "fp_to_tp": distribution(
            distances_to_nearest(false_positives, true_positives), len(false_positives), bin_edges_m, percentiles
        ),
    }
