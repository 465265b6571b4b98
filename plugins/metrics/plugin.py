"""The built-in metric plugin: point-wise accuracies, the voxel protocols, per-scan IoU, resolution
loss, the score PR curve, the error distances."""

from __future__ import annotations

from functools import partial

from dynbench import hookimpl
from dynbench.harness.metrics import MetricSpec
from dynbench.plugins.metrics import config
from dynbench.plugins.metrics.error_distance import evaluate_error_distance
from dynbench.plugins.metrics.perscan import evaluate_per_scan_iou, evaluate_resolution_loss
from dynbench.plugins.metrics.pointwise import evaluate_pointwise
from dynbench.plugins.metrics.pr_curve import evaluate_pr_curve
from dynbench.plugins.metrics.voxel import evaluate_strict_voxel, evaluate_voxel_prpr


@hookimpl
def register_metrics(register) -> None:
    register(
        MetricSpec(
            name="pointwise",
            version=config.POINTWISE_VERSION,
            description="SA, DA, AA, HA, F1 [%] and TP/FP/TN/FN, point-wise on the full ground truth",
            evaluate=partial(evaluate_pointwise, **config.POINTWISE_CONFIG),
            config=config.POINTWISE_CONFIG,
            higher_is_better={"SA": True, "DA": True, "AA": True, "HA": True, "F1": True},
        )
    )
    register(
        MetricSpec(
            name="voxel_prpr",
            version=config.VOXEL_PRPR_VERSION,
            description="ERASOR's voxel-wise preservation / rejection rate and F1 [%] (0.2 m voxels)",
            evaluate=partial(evaluate_voxel_prpr, **config.VOXEL_PRPR_CONFIG),
            config=config.VOXEL_PRPR_CONFIG,
            higher_is_better={"PR": True, "RR": True, "F1": True},
        )
    )
    register(
        MetricSpec(
            name="strict_voxel",
            version=config.STRICT_VOXEL_VERSION,
            description="FreeDOM's PR / RR / F1 [%] on unique hashed voxels",
            evaluate=partial(evaluate_strict_voxel, **config.STRICT_VOXEL_CONFIG),
            config=config.STRICT_VOXEL_CONFIG,
            higher_is_better={"PR": True, "RR": True, "F1": True},
        )
    )
    register(
        MetricSpec(
            name="per_scan_iou",
            version=config.PER_SCAN_IOU_VERSION,
            description="moving-point IoU, precision, recall [%] per scan in a range window (labels outputs)",
            evaluate=partial(evaluate_per_scan_iou, **config.PER_SCAN_IOU_CONFIG),
            config=config.PER_SCAN_IOU_CONFIG,
            higher_is_better={"IoU": True, "precision": True, "recall": True, "mean_scan_IoU": True},
        )
    )
    register(
        MetricSpec(
            name="resolution_loss",
            version=config.RESOLUTION_LOSS_VERSION,
            description="static points lost to the output's own resolution vs real false removals",
            evaluate=partial(evaluate_resolution_loss, **config.RESOLUTION_LOSS_CONFIG),
            config=config.RESOLUTION_LOSS_CONFIG,
        )
    )
    register(
        MetricSpec(
            name="pr_curve",
            version=config.PR_CURVE_VERSION,
            description="precision/recall curve and average precision of the dynamic class from scores",
            evaluate=partial(evaluate_pr_curve, **config.PR_CURVE_CONFIG),
            config=config.PR_CURVE_CONFIG,
            higher_is_better={"average_precision": True},
        )
    )
    register(
        MetricSpec(
            name="error_distance",
            version=config.ERROR_DISTANCE_VERSION,
            description="distances from false negatives / false positives to the nearest true positive",
            evaluate=partial(evaluate_error_distance, **config.ERROR_DISTANCE_CONFIG),
            config=config.ERROR_DISTANCE_CONFIG,
        )
    )
