"""Removert (native) end to end: a crafted scene with a known answer, the revert option, bad input."""

from __future__ import annotations

import numpy as np
import pytest

from dynbench.adapters.run import run_method
from dynbench.datasets.io import write_sequence
from dynbench.harness.registry import get_registry
from test_erasor import crafted_sequence


@pytest.fixture(scope="module")
def removert():
    return get_registry().methods["removert"]


def test_removert_declares_the_benchmark_defaults(removert):
    """The defaults are what the published build runs with params_kitti.yaml: it reads the FOVs
    and the resolution list, not the file's downsample_voxel_size (0.01) or keyframe_gap (5)."""
    defaults = {p.name: p.default for p in removert.parameters}
    assert sum(p.tunable for p in removert.parameters) == 6  # Table II
    assert defaults["sequence_vfov"] == 50.0 and defaults["sequence_hfov"] == 360.0
    assert defaults["remove_resolution_list"] == (2.5, 2.2, 2.0)
    assert defaults["downsample_voxel_size"] == 0.0 and defaults["keyframe_gap"] == 1
    assert defaults["dynamic_threshold_ratio"] == 0.05
    assert defaults["pose_rotation"] is False and defaults["signed_difference"] is False
    assert defaults["revert"] is False
    assert removert.offline


def test_dataset_presets_are_the_yaml_files(removert):
    """params_kitti.yaml and params_av.yaml (Kin-Zhang/removert eb10a37), the keys the build
    reads (plus params_av's downsample_voxel_size, which it also writes as 0)."""
    assert removert.presets["kitti"] == {
        "sequence_vfov": 50.0, "sequence_hfov": 360.0, "remove_resolution_list": (2.5, 2.2, 2.0)}
    assert removert.presets["av2"] == {
        "sequence_vfov": 50.0, "sequence_hfov": 360.0, "remove_resolution_list": (2.5, 1.5),
        "downsample_voxel_size": 0.0}
    kitti = removert.resolve_parameters(None, "kitti")
    assert kitti == removert.resolve_parameters(None, None)


def test_correction_presets(removert):
    presets = removert.presets
    assert presets["full_pose"] == {"pose_rotation": True}
    assert presets["signed"] == {"signed_difference": True}
    assert presets["downsample"] == {"downsample_voxel_size": 0.01}
    assert presets["corrected"] == {"pose_rotation": True, "signed_difference": True}
    resolved = removert.resolve_parameters(None, "corrected")
    assert resolved["pose_rotation"] is True and resolved["signed_difference"] is True
    assert resolved["remove_resolution_list"] == (2.5, 2.2, 2.0)


def test_removes_the_car_surface_the_last_scan_sees_through(removert, tmp_path):
    """The car stands between the sensor and the wall in frames 1-3 and is gone in frame 4:
    there, each pixel's nearest map point on the car is nearer than the scan's wall, so it is
    removed; points behind it in the same pixel are hidden and stay (Removert's low DA)."""
    seq, masks = crafted_sequence()
    write_sequence(seq, tmp_path / "seq", encoding="pcd")
    run = run_method(removert, tmp_path / "seq", tmp_path / "out")
    assert run.ok, run.log_tail
    labels = np.fromfile(tmp_path / "out" / "labels.bin", dtype=np.uint8).astype(bool)
    assert labels.size == seq.num_points
    assert not labels[masks["wall"]].any()
    assert not labels[masks["ground"]].any()   # same pose every frame: ground ranges agree
    car_removed = labels[masks["car"]].mean()
    assert 0.02 < car_removed < 0.5
    xyz = np.concatenate([np.stack([f["x"], f["y"], f["z"]], 1) for f in seq.frames])
    # Removed car points are on the face turned to the sensor, not the far side.
    assert np.median(xyz[labels & masks["car"], 0]) < np.median(xyz[~labels & masks["car"], 0])
    rows = (tmp_path / "out" / "timings.csv").read_text().splitlines()[1:]
    assert [r.split(",")[0] for r in rows] == ["0", "1", "2", "3"]


def test_revert_never_removes_more(removert, tmp_path):
    seq, masks = crafted_sequence()
    write_sequence(seq, tmp_path / "seq", encoding="pcd")
    plain = run_method(removert, tmp_path / "seq", tmp_path / "plain")
    reverted = run_method(removert, tmp_path / "seq", tmp_path / "rev", preset="remove_then_revert")
    assert plain.ok and reverted.ok
    a = np.fromfile(tmp_path / "plain" / "labels.bin", dtype=np.uint8).astype(bool)
    b = np.fromfile(tmp_path / "rev" / "labels.bin", dtype=np.uint8).astype(bool)
    assert not (b & ~a).any()


def test_bad_resolution_list_exits_non_zero(removert, tmp_path):
    seq, _ = crafted_sequence()
    write_sequence(seq, tmp_path / "seq", encoding="pcd")
    params = tmp_path / "params.toml"
    params.write_text("remove_resolution_list = []\n")
    import subprocess
    from dynbench.harness.native import native_bin_dir

    proc = subprocess.run([str(native_bin_dir() / "dynbench_removert"), str(tmp_path / "seq"), str(params),
                           str(tmp_path / "out")], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 1 and "remove_resolution_list" in proc.stderr
