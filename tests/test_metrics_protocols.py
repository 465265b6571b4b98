"""The voxel protocols, per-scan IoU and resolution loss against brute-force references written from
docs/metrics.md alone (Python loops and dicts), on random and crafted clouds: points on voxel
faces, distances at the match radius, ties."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from dynbench.harness.evaluation import EvalInputs, MethodOutput, NotApplicable
from dynbench.plugins.metrics import config
from dynbench.plugins.metrics.perscan import evaluate_per_scan_iou, evaluate_resolution_loss
from dynbench.plugins.metrics.pointwise import evaluate_pointwise
from dynbench.plugins.metrics.voxel import (
    erasor_match_distance,
    evaluate_strict_voxel,
    evaluate_voxel_prpr,
    pcl_voxel_grid,
    strict_voxel_sets,
)

V = 0.2
R = erasor_match_distance(V)


def inputs_for(gt_xyz, gt_labels, *, cleaned=None, labels=None, frames=None) -> EvalInputs:
    gt_xyz = np.asarray(gt_xyz, np.float32)
    if labels is not None:
        output = MethodOutput(Path("labels.parquet"), "labels", labels=np.asarray(labels, np.uint8))
    else:
        output = MethodOutput(Path("cleaned_map.pcd"), "cleaned_map", points=np.asarray(cleaned, np.float32))
    inputs = EvalInputs(Path("."), Path("gt_cloud.pcd"), gt_xyz, np.asarray(gt_labels, np.uint8), output)
    inputs._frames = frames
    return inputs


# -- references ---------------------------------------------------------------------------------
def ref_pcl_index(p) -> tuple[int, ...]:
    inverse = np.float32(1.0) / np.float32(V)
    return tuple(math.floor(float(np.float32(c) * inverse)) for c in p)


def ref_freedom_index(p, voxel=V) -> tuple[int, ...]:
    return tuple(math.floor(float(c) * (1.0 / voxel)) for c in p)


def ref_dist(a, b) -> float:
    d = [float(a[i]) - float(b[i]) for i in range(3)]
    return math.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])


def ref_voxelize(points, labels):
    """ERASOR's voxelize_preserving_labels: per voxel the mean (float64, summed in input order,
    stored as float32) labelled by its nearest point (first on a tie)."""
    groups: dict[tuple[int, ...], list[int]] = {}
    for i, p in enumerate(points):
        groups.setdefault(ref_pcl_index(p), []).append(i)
    voxels = []
    for key in sorted(groups):
        rows = groups[key]
        centre = []
        for axis in range(3):
            total = 0.0
            for r in rows:
                total += float(points[r][axis])
            centre.append(float(np.float32(total / len(rows))))
        best = min(rows, key=lambda r: (sum((float(points[r][a]) - centre[a]) ** 2 for a in range(3)), rows.index(r)))
        voxels.append((key, centre, int(labels[best])))
    return voxels


def ref_voxel_prpr(gt, labels, kept, match=R):
    gt_voxels = ref_voxelize(gt, labels)
    est_voxels = ref_voxelize([gt[i] for i in range(len(gt)) if kept[i]], [labels[i] for i in range(len(gt)) if kept[i]])
    counts = {"static_voxels": 0, "dynamic_voxels": 0, "static_preserved": 0, "dynamic_preserved": 0}
    for _, centre, label in gt_voxels:
        counts["dynamic_voxels" if label else "static_voxels"] += 1
        if not est_voxels:
            continue
        distances = [ref_dist(centre, e[1]) for e in est_voxels]
        j = int(np.argmin(distances))  # the first of the nearest
        if distances[j] < match and est_voxels[j][2] == label:
            counts["dynamic_preserved" if label else "static_preserved"] += 1
    return counts


def ref_strict(gt, labels, output, voxel=V):
    has_static, has_dynamic = set(), set()
    for p, label in zip(gt, labels):
        (has_dynamic if label else has_static).add(ref_freedom_index(p, voxel))
    dynamic = has_dynamic - has_static
    occupied = {ref_freedom_index(p, voxel) for p in output}
    return {"static_voxels": len(has_static), "dynamic_voxels": len(dynamic),
            "static_preserved": len(occupied & has_static), "dynamic_preserved": len(occupied & dynamic)}


def counts_of(result, keys=("static_voxels", "dynamic_voxels", "static_preserved", "dynamic_preserved")):
    return {k: result[k] for k in keys}


def random_case(seed: int, n: int = 300, extent: float = 1.0, on_faces: bool = False):
    rng = np.random.default_rng(seed)
    if on_faces:  # every coordinate a multiple of 0.1 m: half of them on a 0.2 m voxel face
        gt = (rng.integers(0, int(extent / 0.1) + 1, (n, 3)) * 0.1).astype(np.float32)
        gt += rng.choice([0, 1, -1], (n, 3)) * np.float32(1e-8)  # and one float step off it
    else:
        gt = rng.random((n, 3)).astype(np.float32) * np.float32(extent)
    labels = (rng.random(n) < 0.3).astype(np.uint8)
    kept = rng.random(n) < np.where(labels == 1, 0.3, 0.9)
    return gt, labels, kept


# -- voxel_prpr ---------------------------------------------------------------------------------
@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("on_faces", [False, True])
def test_voxel_prpr_matches_the_brute_force_reference(seed, on_faces):
    gt, labels, kept = random_case(seed, on_faces=on_faces)
    result = evaluate_voxel_prpr(inputs_for(gt, labels, labels=~kept), V, R, 0.05)
    assert counts_of(result) == ref_voxel_prpr(gt, labels, kept)


@pytest.mark.parametrize("seed", range(2))
def test_voxel_prpr_radius_beyond_a_voxel_uses_the_tree_and_agrees(seed):
    gt, labels, kept = random_case(seed, n=200)
    result = evaluate_voxel_prpr(inputs_for(gt, labels, labels=~kept), V, 0.27, 0.05)
    assert counts_of(result) == ref_voxel_prpr(gt, labels, kept, match=0.27)


def test_voxel_prpr_does_not_depend_on_the_kernel_thread_count(monkeypatch):
    """Over 65536 voxels, so the compiled match splits them between threads."""
    from dynbench.harness import kernels

    rng = np.random.default_rng(12)
    gt = (rng.random((300_000, 3)) * [60.0, 60.0, 2.0]).astype(np.float32)
    labels = (rng.random(len(gt)) < 0.1).astype(np.uint8)
    kept = rng.random(len(gt)) < 0.7
    results = []
    for threads in ("1", "2", "5"):
        monkeypatch.setenv(kernels.THREADS_ENV, threads)
        results.append(evaluate_voxel_prpr(inputs_for(gt, labels, labels=~kept), V, R, 0.05))
    assert results[0]["static_voxels"] + results[0]["dynamic_voxels"] > 1 << 16
    assert 0 < results[0]["static_preserved"] < results[0]["static_voxels"]
    assert results[1] == results[0] and results[2] == results[0]


def test_voxel_prpr_dense_voxels_and_a_cleaned_map():
    # Many points per voxel, a cleaned map that drops and jitters points: the transfer decides
    # what was kept, and the reference is fed the same.
    rng = np.random.default_rng(9)
    gt = (rng.random((1500, 3)) * 0.8).astype(np.float32)
    labels = (rng.random(1500) < 0.25).astype(np.uint8)
    keep = rng.random(1500) < np.where(labels == 1, 0.2, 0.95)
    cleaned = gt[keep] + rng.normal(0, 0.02, (int(keep.sum()), 3)).astype(np.float32)
    inputs = inputs_for(gt, labels, cleaned=cleaned)
    result = evaluate_voxel_prpr(inputs, V, R, 0.05)
    assert counts_of(result) == ref_voxel_prpr(gt, labels, inputs.kept(0.05))


def _face_points() -> np.ndarray:
    """Coordinates on multiples of the 0.2 m voxel and one float either side of them."""
    rng = np.random.default_rng(7)
    values = (rng.integers(-30, 30, 400) * 0.1).astype(np.float32)
    values = np.concatenate([values, np.nextafter(values, np.float32(np.inf)), np.nextafter(values, np.float32(-np.inf))])
    return np.stack([values, values[::-1], np.roll(values, 5)], axis=1)


def test_voxel_prpr_groups_points_by_pcl_float32_voxel_index():
    """The compiled grid puts two points in one voxel exactly when the float32 reference index
    agrees, points on faces included (floor: a face belongs to the voxel above it)."""
    xyz = np.vstack([_face_points(), np.float32([[0.2, 0.4, 0.0], [0.39, 0.59, 0.19], [0.19, 0.4, 0.0]])])
    grid = pcl_voxel_grid(xyz, np.zeros(len(xyz), np.uint8), V)
    voxel_of = np.repeat(np.arange(len(grid.starts)), grid.counts)[np.argsort(grid.order)]
    reference = [ref_pcl_index(p) for p in xyz]
    assert len(set(zip(voxel_of.tolist(), reference))) == len(set(reference)) == len(grid.starts)
    assert voxel_of[-3] == voxel_of[-2] != voxel_of[-1]  # (1, 2, 0) twice, then (0, 2, 0)
    # The data has points the two protocols' rules (float32 product or float64) put apart.
    assert reference != [ref_freedom_index(p) for p in xyz]


@pytest.mark.parametrize("dense", [True, False])
def test_strict_voxel_marks_the_freedom_float64_voxel_of_every_point(dense, monkeypatch):
    import dynbench.plugins.metrics.voxel as voxel

    if not dense:
        monkeypatch.setattr(voxel, "_DENSE_CELLS", 0)
    xyz = _face_points()
    sets = strict_voxel_sets(xyz, np.zeros(len(xyz), np.uint8), V)
    assert sets.dense == dense
    cells = np.array([ref_freedom_index(p) for p in xyz], np.int64) - sets.low
    if dense:
        expected = np.zeros(int(np.prod(sets.dims)), bool)
        expected[(cells[:, 0] * sets.dims[1] + cells[:, 1]) * sets.dims[2] + cells[:, 2]] = True
        np.testing.assert_array_equal(sets.static, expected)
    else:
        packed = (cells[:, 0] << 2 * voxel._AXIS_BITS) | (cells[:, 1] << voxel._AXIS_BITS) | cells[:, 2]
        np.testing.assert_array_equal(sets.static, np.unique(packed))
    assert not np.any(sets.dynamic)


def test_voxel_prpr_match_is_strictly_closer_than_the_radius():
    # One voxel, two static points and a dynamic one; removing the dynamic one moves the
    # estimate's centroid by ``gap``: preserved only for a radius beyond it.
    gt = np.float32([[0.01, 0.01, 0.01], [0.03, 0.01, 0.01], [0.14, 0.01, 0.01]])
    labels = np.uint8([0, 0, 1])
    inputs = inputs_for(gt, labels, labels=labels)
    full, kept = ref_voxelize(gt, labels)[0][1], ref_voxelize(gt[:2], labels[:2])[0][1]
    gap = ref_dist(full, kept)
    at = evaluate_voxel_prpr(inputs, V, gap, 0.05)
    beyond = evaluate_voxel_prpr(inputs, V, float(np.nextafter(gap, np.inf)), 0.05)
    assert (at["static_voxels"], at["static_preserved"]) == (1, 0)
    assert beyond["static_preserved"] == 1 and beyond["PR"] == 100.0
    assert counts_of(at) == ref_voxel_prpr(gt, labels, labels == 0, match=gap)


def test_voxel_prpr_nearest_estimate_ties_go_to_the_lowest_voxel():
    # A removed voxel's centroid is exactly as far from two estimate centroids of either class.
    # (Binary fractions: both distances are exactly 0.25 m.)
    gt = np.float32([[0.375, 0.1, 0.1], [0.625, 0.1, 0.1], [0.125, 0.1, 0.1]])
    labels = np.uint8([0, 1, 0])
    kept = np.array([False, True, True])
    result = evaluate_voxel_prpr(inputs_for(gt, labels, labels=~kept), V, 0.3, 0.05)
    assert counts_of(result) == ref_voxel_prpr(gt, labels, kept, match=0.3)
    assert result["static_preserved"] == 2  # the removed one matched the static voxel at x 0.125


# -- strict_voxel -------------------------------------------------------------------------------
@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("on_faces", [False, True])
def test_strict_voxel_matches_the_brute_force_reference(seed, on_faces):
    gt, labels, kept = random_case(seed, on_faces=on_faces)
    rng = np.random.default_rng(seed + 100)
    cleaned = gt[kept] + rng.normal(0, 0.03, (int(kept.sum()), 3)).astype(np.float32)
    result = evaluate_strict_voxel(inputs_for(gt, labels, cleaned=cleaned), V)
    assert counts_of(result) == ref_strict(gt, labels, cleaned)
    indoor = evaluate_strict_voxel(inputs_for(gt, labels, labels=~kept), 0.1)
    assert counts_of(indoor) == ref_strict(gt, labels, gt[kept], voxel=0.1)


def test_strict_voxel_sparse_keys_agree_with_the_dense_bitmap(monkeypatch):
    import dynbench.plugins.metrics.voxel as voxel

    gt, labels, kept = random_case(3, n=500, extent=40.0)
    dense = evaluate_strict_voxel(inputs_for(gt, labels, cleaned=gt[kept]), V)
    monkeypatch.setattr(voxel, "_DENSE_CELLS", 0)
    assert evaluate_strict_voxel(inputs_for(gt, labels, cleaned=gt[kept]), V) == dense
    assert counts_of(dense) == ref_strict(gt, labels, gt[kept])


# -- the known answers of the sanity baselines ------------------------------------------------------
@pytest.mark.parametrize("seed", range(3))
def test_keep_all_and_oracle_in_every_voxel_protocol(seed):
    gt, labels, _ = random_case(seed, n=2000, extent=3.0)
    keep_all = inputs_for(gt, labels, cleaned=gt)
    oracle = inputs_for(gt, labels, labels=labels)
    for evaluate in (lambda i: evaluate_voxel_prpr(i, V, R, 0.05), lambda i: evaluate_strict_voxel(i, V)):
        assert (evaluate(keep_all)["PR"], evaluate(keep_all)["RR"]) == (100.0, 0.0)
        assert (evaluate(oracle)["PR"], evaluate(oracle)["RR"]) == (100.0, 100.0)


def test_empty_classes_are_undefined_not_zero():
    gt = np.float32([[0.1, 0.1, 0.1], [1.1, 0.1, 0.1]])
    result = evaluate_strict_voxel(inputs_for(gt, [0, 0], cleaned=gt[:1]), V)
    assert (result["PR"], result["RR"], result["F1"]) == (50.0, None, None)
    prpr = evaluate_voxel_prpr(inputs_for(gt, [0, 0], cleaned=np.zeros((0, 3))), V, R, 0.05)
    assert (prpr["PR"], prpr["RR"], prpr["estimate_voxels"]) == (0.0, None, 0)


# -- per_scan_iou -------------------------------------------------------------------------------
def test_per_scan_iou_matches_the_brute_force_reference():
    rng = np.random.default_rng(5)
    counts = [40, 0, 75, 30]
    offsets = np.concatenate([[0], np.cumsum(counts)])
    origins = rng.random((len(counts), 3)) * 10
    gt = (rng.random((offsets[-1], 3)) * 80 - 40).astype(np.float32)
    labels = (rng.random(offsets[-1]) < 0.3).astype(np.uint8)
    predicted = (rng.random(offsets[-1]) < 0.3).astype(np.uint8)
    predicted[offsets[3]:] = 0  # a scan whose moving points are all missed
    labels[offsets[0]:offsets[1]] = predicted[offsets[0]:offsets[1]] = 0  # nothing moving at all
    gt[5] = origins[0] + np.float32([12.0, 0, 0])  # exactly on the window's inner edge: inside
    result = evaluate_per_scan_iou(inputs_for(gt, labels, labels=predicted, frames=(offsets, origins)), 12.0, 30.0)

    tp = fp = fn = 0
    ious = []
    for s in range(len(counts)):
        t = f = n = 0
        for i in range(offsets[s], offsets[s + 1]):
            if not 12.0 <= ref_dist(gt[i], origins[s]) <= 30.0:
                continue
            t += bool(labels[i] and predicted[i])
            f += bool(predicted[i] and not labels[i])
            n += bool(labels[i] and not predicted[i])
        tp, fp, fn = tp + t, fp + f, fn + n
        if t + f + n:
            ious.append(100.0 * t / (t + f + n))
    assert (result["TP"], result["FP"], result["FN"]) == (tp, fp, fn)
    assert result["IoU"] == pytest.approx(100.0 * tp / (tp + fp + fn))
    assert result["precision"] == pytest.approx(100.0 * tp / (tp + fp))
    assert result["mean_scan_IoU"] == pytest.approx(np.mean(ious))
    assert result["scans_scored"] == len(ious) < len(counts)


def test_per_scan_iou_needs_labels():
    with pytest.raises(NotApplicable):
        evaluate_per_scan_iou(inputs_for(np.zeros((1, 3)), [0], cleaned=np.zeros((1, 3))), 0.0, 50.0)


# -- resolution_loss ----------------------------------------------------------------------------
def test_resolution_loss_against_brute_force_and_the_radius():
    rng = np.random.default_rng(11)
    gt = (rng.random((1500, 3)) * 2).astype(np.float32)
    labels = (rng.random(1500) < 0.2).astype(np.uint8)
    # A 0.25 m voxel-centre output of the static points: most static points lose their own point.
    centres = (np.floor(gt[labels == 0] / 0.25) + 0.5) * 0.25
    cleaned = np.unique(centres.astype(np.float32), axis=0)
    inputs = inputs_for(gt, labels, cleaned=cleaned)
    result = evaluate_resolution_loss(inputs, 0.05, 0.25, 1000)
    removed = inputs.predicted_dynamic(0.05)
    lost = [i for i in range(len(gt)) if labels[i] == 0 and removed[i]]
    near = [i for i in lost if min(ref_dist(gt[i], c) for c in cleaned) <= 0.25]
    assert (result["static_lost"], result["resolution_lost"]) == (len(lost), len(near))
    assert result["false_removals"] == len(lost) - len(near)
    assert result["point_ratio"] == len(cleaned) / len(gt)
    assert result["SA"] == pytest.approx(evaluate_pointwise(inputs, 0.05)["SA"])
    estimated = evaluate_resolution_loss(inputs, 0.05, None, 1000)
    assert estimated["resolution_m"] == pytest.approx(0.25, abs=1e-6)  # the voxel-centre spacing
    assert estimated["raw_point_share"] == 0.0
    # Raw points kept (a sparse cloud: its spacing is no voxel size): nothing is resolution loss.
    raw = evaluate_resolution_loss(inputs_for(gt, labels, cleaned=gt[labels == 0][::2]), 0.05, None, 1000)
    assert (raw["raw_point_share"], raw["resolution_m"], raw["resolution_lost"]) == (1.0, 0.0, 0)
    assert raw["static_lost"] > 0 and raw["false_removals"] == raw["static_lost"]

    # A lost point exactly at the radius counts as resolution loss (inclusive); one float step out does not.
    gt = np.float32([[0, 0, 0], [10, 0, 0]])
    on = evaluate_resolution_loss(inputs_for(gt, [0, 0], cleaned=np.float32([[0.25, 0, 0], [10, 0, 0]])), 0.05, 0.25, 10)
    out = evaluate_resolution_loss(
        inputs_for(gt, [0, 0], cleaned=np.float32([[np.nextafter(np.float32(0.25), np.float32(1)), 0, 0], [10, 0, 0]])),
        0.05, 0.25, 10)
    assert (on["static_lost"], on["resolution_lost"]) == (1, 1)
    assert (out["static_lost"], out["resolution_lost"]) == (1, 0)


def test_pointwise_f1_is_the_dynamic_f_score():
    gt = np.float32([[0, 0, 0], [1, 0, 0], [2, 0, 0], [3, 0, 0]])
    result = evaluate_pointwise(inputs_for(gt, [1, 1, 0, 0], labels=[1, 0, 1, 0]), 0.05)
    assert (result["TP"], result["FP"], result["FN"]) == (1, 1, 1)
    assert result["F1"] == pytest.approx(50.0) and result["HA"] == pytest.approx(50.0)


def test_configs_are_versioned_and_named():
    from dynbench.harness.registry import get_registry

    metrics = get_registry().metrics
    for name in ("voxel_prpr", "strict_voxel", "per_scan_iou", "resolution_loss"):
        assert metrics[name].config_id.startswith(f"{name}@1:")
    assert metrics["voxel_prpr"].config["match_distance_m"] == pytest.approx(0.2 * math.sqrt(3) / 2)
    assert config.STRICT_VOXEL_CONFIG == {"voxel_m": 0.2}
