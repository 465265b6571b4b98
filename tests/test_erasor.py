"""ERASOR (native) end to end: a crafted scene with a known answer, bad input, and the failure
cases the seed paper names on simulator scenes (trees over pedestrians, a truck above max_h)."""

from __future__ import annotations

import numpy as np
import pytest

from dynbench.adapters.run import run_method
from dynbench.datasets.io import write_sequence
from dynbench.datasets.pcd import read_pcd
from dynbench.datasets.sequence import Sequence
from dynbench.datasets.simulator.generate import generate_sequence
from dynbench.harness.evaluation import evaluate
from dynbench.harness.registry import get_registry

SENSOR_HEIGHT = 1.73


def _grid(x0, x1, y0, y1, step, z=0.0):
    xs, ys = np.meshgrid(np.arange(x0, x1, step), np.arange(y0, y1, step))
    return np.stack([xs.ravel(), ys.ravel(), np.full(xs.size, z)], axis=1)


def _box_surface(x0, x1, y0, y1, z0, z1, step=0.1):
    """Points on the four sides and the top of a box."""
    pts = []
    for z in np.arange(z0, z1, step):
        xs = np.arange(x0, x1, step)
        ys = np.arange(y0, y1, step)
        pts += [np.stack([xs, np.full(xs.size, y), np.full(xs.size, z)], 1) for y in (y0, y1)]
        pts += [np.stack([np.full(ys.size, x), ys, np.full(ys.size, z)], 1) for x in (x0, x1)]
    pts.append(_grid(x0, x1, y0, y1, step, z1))
    return np.concatenate(pts)


def crafted_sequence(
    frames: int = 4, car_bottom: float = 0.7, dense_patch: bool = False
) -> tuple[Sequence, dict[str, np.ndarray]]:
    """A flat ground, a wall (static) and a car parked in front of the sensor in every frame
    but the last: ERASOR compares frame 4 (removal_interval 4) and must remove the car's earlier
    points and nothing else. The car body starts 0.7 m up, above R-GPF's seed band (LPR + 0.5 m);
    see test_low_car_body_is_partly_taken_for_ground. `dense_patch` adds ground sampled every
    2 cm around the sensor. Returns the sequence and per-point masks."""
    ground = _grid(-20, 20, -20, 20, 0.25)
    if dense_patch:
        ground = np.concatenate([ground, _grid(-3.01, 3, -3.01, 3, 0.02)])
    wall = _box_surface(15.0, 15.3, -5.0, 5.0, 0.0, 3.0)
    car = _box_surface(8.5, 11.5, -1.0, 1.0, car_bottom, 1.8)  # within ring 2 (8-12 m)
    dtype = np.dtype([("x", "<f4"), ("y", "<f4"), ("z", "<f4")])
    scans, parts = [], {"ground": [], "wall": [], "car": []}
    for i in range(frames):
        pieces = {"ground": ground, "wall": wall, "car": car if i < frames - 1 else np.empty((0, 3))}
        xyz = np.concatenate(list(pieces.values()))
        scan = np.zeros(len(xyz), dtype)
        scan["x"], scan["y"], scan["z"] = xyz.T
        scans.append(scan)
        for name, piece in pieces.items():
            for other in parts:
                parts[other].append(np.full(len(piece), other == name))
    masks = {k: np.concatenate(v) for k, v in parts.items()}
    poses = np.array([[0.0, 0.0, SENSOR_HEIGHT, 1.0, 0.0, 0.0, 0.0]] * frames)
    seq = Sequence(
        frames=scans,
        poses=poses,
        stems=[f"{i:06d}" for i in range(frames)],
        labels=masks["car"].astype(np.uint8),
        metadata={"name": "crafted", "sensor_model": "test", "source": "tests", "licence": "CC0-1.0"},
    )
    return seq, masks


@pytest.fixture(scope="module")
def erasor():
    return get_registry().methods["erasor"]


def test_erasor_declares_the_benchmark_defaults(erasor):
    defaults = {p.name: p.default for p in erasor.parameters}
    assert sum(p.tunable for p in erasor.parameters) == 18  # Table II
    assert defaults["max_range"] == 80.0 and defaults["num_rings"] == 20 and defaults["num_sectors"] == 108
    assert defaults["min_h"] == -1.3 and defaults["max_h"] == 3.0 and defaults["scan_ratio_threshold"] == 0.2
    assert defaults["gf_num_lpr"] == 20 and defaults["removal_interval"] == 4 and defaults["sensor_height"] == 1.73
    # seq_00.yaml has no num_lowest_pts: the build's default (5) applies.
    assert defaults["num_lowest_pts"] == 5 and defaults["output"] == "working_map"
    assert erasor.offline and "kitti_05" in erasor.presets


# Kin-Zhang/ERASOR ae5f624 config/*.yaml, key by key in our names (num_lowest_pts 5 where the
# file has none; th_bin_max_h, rejection_ratio and version are read by nothing in the build).
SEQ_00 = {
    "max_range": 80.0, "num_rings": 20, "num_sectors": 108, "min_h": -1.3, "max_h": 3.0,
    "scan_ratio_threshold": 0.2, "minimum_num_pts": 6, "gf_dist_thr": 0.15, "gf_iter": 3,
    "gf_num_lpr": 20, "gf_th_seeds_height": 0.5, "num_lowest_pts": 5, "query_voxel_size": 0.1,
    "map_voxel_size": 0.1, "voxelization_interval": 2, "removal_interval": 4, "sensor_height": 1.73,
}
SEQ_SEMINDOOR = dict(SEQ_00)
AV2 = dict(
    SEQ_00, min_h=-0.5, max_h=3.1, gf_dist_thr=0.125, gf_num_lpr=10, num_lowest_pts=1,
    voxelization_interval=10, removal_interval=5, sensor_height=1.97,
)


@pytest.mark.parametrize(
    "preset, config", [(None, SEQ_00), ("kitti", SEQ_00), ("semi_indoor", SEQ_SEMINDOOR), ("av2", AV2)]
)
def test_presets_are_the_published_config_files(erasor, preset, config):
    values = erasor.resolve_parameters(None, preset)
    assert {k: values[k] for k in config} == config
    assert values["min_revert_span"] == 0.5 and values["output"] == "working_map"


def test_default_output_is_the_voxelized_working_map(erasor, tmp_path):
    """The published build writes its working map: the 0.1 m voxel centroids of the prior map
    (plus, where a bin was replaced, the scan's points and the reverted ground). A static cloud
    denser than the voxels loses every point farther than 0.05 m from its centroid; the
    full_resolution_output preset keeps the prior map's own points."""
    seq, _ = crafted_sequence(dense_patch=True)
    write_sequence(seq, tmp_path / "dense", encoding="pcd")
    sizes, sa = {}, {}
    for preset in (None, "full_resolution_output"):
        out = tmp_path / f"out-{preset}"
        run = run_method(erasor, tmp_path / "dense", out, preset=preset)
        assert run.ok, run.log_tail
        cleaned = read_pcd(out / "cleaned_map.pcd").xyz()
        sizes[preset] = len(cleaned)
        sa[preset] = evaluate(tmp_path / "dense", out / "cleaned_map.pcd")["pointwise"]["SA"]
        labels = np.fromfile(out / "labels.bin", dtype=np.uint8)
        assert labels.size == seq.num_points
    assert sizes[None] < sizes["full_resolution_output"] < seq.num_points
    assert sa[None] < 90.0 and sa["full_resolution_output"] == pytest.approx(100.0)


def test_crafted_scene_removes_the_car_keeps_ground_and_wall(erasor, tmp_path):
    seq, masks = crafted_sequence()
    write_sequence(seq, tmp_path / "seq", encoding="pcd")
    run = run_method(erasor, tmp_path / "seq", tmp_path / "out")
    assert run.ok, run.log_tail
    labels = np.fromfile(tmp_path / "out" / "labels.bin", dtype=np.uint8)
    assert labels.size == seq.num_points
    assert labels[masks["car"]].all()            # every car point of frames 1-3 removed
    assert not labels[masks["wall"]].any()       # the wall spans the same in map and scan
    assert not labels[masks["ground"]].any()     # R-GPF restores the ground under the car
    timings = (tmp_path / "out" / "timings.csv").read_text().splitlines()
    assert timings[0] == "frame,seconds" and [r.split(",")[0] for r in timings[1:]] == ["3"]
    scores = evaluate(tmp_path / "seq", tmp_path / "out" / "cleaned_map.pcd")["pointwise"]
    assert scores["SA"] == pytest.approx(100.0) and scores["DA"] == pytest.approx(100.0)


def test_car_taller_than_max_h_keeps_its_top(erasor, tmp_path):
    """Points above max_h are never binned: with max_h = 1.2 m the car top (1.8 m) stays. The
    row exactly at 1.2 m is left out: a voxel centroid is a float mean (PCL's), and six copies
    of 1.2f average to just below 1.2, inside the band."""
    seq, masks = crafted_sequence()
    write_sequence(seq, tmp_path / "seq", encoding="pcd")
    run = run_method(erasor, tmp_path / "seq", tmp_path / "out", overrides={"max_h": 1.2})
    assert run.ok, run.log_tail
    labels = np.fromfile(tmp_path / "out" / "labels.bin", dtype=np.uint8).astype(bool)
    z = np.concatenate([f["z"] for f in seq.frames])
    above = masks["car"] & (z >= 1.25)
    below = masks["car"] & (z < 1.2)
    assert above.any() and not labels[above].any()
    assert labels[below].all()


def test_low_car_body_is_partly_taken_for_ground(erasor, tmp_path):
    """A body 0.3 m above the road falls in R-GPF's seeds (z < LPR + gf_th_seeds_height): the
    plane fitted through them tilts up the car's side and keeps part of it as "ground" (the
    false negatives next to true positives of the paper's Fig. 5). Lower seeds fix it."""
    seq, masks = crafted_sequence(car_bottom=0.3)
    write_sequence(seq, tmp_path / "seq", encoding="pcd")
    removed = {}
    for seeds in (0.5, 0.2):
        out = tmp_path / f"out{seeds}"
        assert run_method(erasor, tmp_path / "seq", out, overrides={"gf_th_seeds_height": seeds}).ok
        labels = np.fromfile(out / "labels.bin", dtype=np.uint8)
        removed[seeds] = labels[masks["car"]].mean()
        assert not labels[masks["wall"]].any()
    assert removed[0.5] < 0.9
    assert removed[0.2] == 1.0


def test_canopy_over_pedestrians_breaks_the_ratio_test(erasor, tmp_path):
    """Seed Fig. 3a on the simulator's failure-tree-pedestrians: canopies from 1.9 m over the
    pavement, pedestrians (1.75 m) walking under them. With max_h 3.0 the canopy is inside the
    height band, seen in the map and in the scan alike, so a pedestrian's bin keeps a tall span
    in both, passes the ratio test and keeps its ghost points; a cap below the canopy (1.8 m)
    ignores those highest points and the same pedestrians are removed as in the open (measured
    at seed 0: 35 % / 38 % removed below 1 m / at 1-2 m with max_h 3.0, 57 % / 63 % with 1.8;
    without the canopies both caps give 57 % / 63 %)."""
    seq = generate_sequence("failure-tree-pedestrians")
    write_sequence(seq, tmp_path / "seq")
    frame = np.concatenate([np.full(len(f), i) for i, f in enumerate(seq.frames)])
    height = np.concatenate([f["z"] for f in seq.frames]) - seq.poses[frame, 2] + SENSOR_HEIGHT
    dynamic = seq.labels == 1
    bands = {"legs": dynamic & (height < 1.0), "heads": dynamic & (height >= 1.0) & (height < 2.0)}
    removed = {}
    for max_h in (3.0, 1.8):
        out = tmp_path / f"out{max_h}"
        run = run_method(erasor, tmp_path / "seq", out, overrides={"max_h": max_h})
        assert run.ok, run.log_tail
        labels = np.fromfile(out / "labels.bin", dtype=np.uint8).astype(bool)
        removed[max_h] = {name: labels[mask].mean() for name, mask in bands.items()}
    for name, mask in bands.items():
        assert mask.sum() > 500
        assert removed[3.0][name] < removed[1.8][name] - 0.15, (name, removed)


def test_bad_parameters_exit_non_zero(erasor, tmp_path):
    seq, _ = crafted_sequence()
    write_sequence(seq, tmp_path / "seq", encoding="pcd")
    run = run_method(erasor, tmp_path / "seq", tmp_path / "out", overrides={"min_h": 4.0})
    assert not run.ok and "min_h" in run.log_tail
