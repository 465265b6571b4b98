"""BeautyMap (native) end to end: a crafted scene with a known answer, the presets, thread-count
independence, bad input. Fidelity to the published build is tests/test_fidelity.py."""

from __future__ import annotations

import subprocess
from dataclasses import replace

import numpy as np
import pytest

from dynbench.adapters.run import run_method
from dynbench.datasets.io import write_sequence
from dynbench.harness.native import native_bin_dir
from dynbench.harness.registry import get_registry
from test_erasor import crafted_sequence


@pytest.fixture(scope="module")
def beautymap():
    return get_registry().methods["beautymap"]


def test_beautymap_declares_the_published_defaults(beautymap):
    """main.py's command-line defaults and lib/bee_tree.py's constants (MKJia/BeautyMap 98bce4a)."""
    defaults = {p.name: p.default for p in beautymap.parameters}
    assert sum(p.tunable for p in beautymap.parameters) == 3
    assert (defaults["dis_range"], defaults["xy_resolution"], defaults["h_res"]) == (40.0, 1.0, 0.5)
    assert defaults["max_height"] == 32 and defaults["min_z_res"] == 0.1
    assert defaults["ground_ratio"] == 0.85 and defaults["range_of_sight"] == 15.0
    assert defaults["blind_range"] == 2.0
    assert (defaults["median_window"], defaults["median_valid_share"], defaults["mad_factor"]) == (5, 0.6, 3.0)
    assert beautymap.offline and beautymap.output == "cleaned_map"
    assert beautymap.presets["semi_indoor"] == {"dis_range": 10.0, "xy_resolution": 0.5, "h_res": 0.2}


def _labels(out):
    return np.fromfile(out / "labels.bin", dtype=np.uint8).astype(bool)


def test_removes_the_car_the_last_scan_sees_the_ground_under(beautymap, tmp_path):
    """The car (sides and roof, 0.7-1.8 m up, 8.5-11.5 m ahead, y -1..1) is in frames 1-3, gone
    in frame 4: there its bins are empty over seen ground, below the line of sight and not
    occluded, so they are triggered; ground (the lowest bin) and wall (in every scan) stay.
    Except the roof over the two cells that hold no side (x 9..11, y 0..1): bins 1 and 2 are
    empty there, and two empty bins end a map column, so the roof is in no bin (the published
    build's rule) and stays."""
    seq, masks = crafted_sequence()
    write_sequence(seq, tmp_path / "seq", encoding="pcd")
    run = run_method(beautymap, tmp_path / "seq", tmp_path / "out")
    assert run.ok, run.log_tail
    labels = _labels(tmp_path / "out")
    assert labels.size == seq.num_points
    assert not labels[masks["wall"]].any()
    assert not labels[masks["ground"]].any()
    xyz = np.concatenate([np.stack([f["x"], f["y"], f["z"]], 1) for f in seq.frames])
    # cells as the build finds them: float32 offsets from the map's lowest x / y (-20 m)
    cell_x, cell_y = ((xyz[:, :2] - np.float32(-20.0)).astype(np.float64) // 1.0).T
    z = xyz[:, 2]
    roof_over_bare_ground = masks["car"] & (z > 1.79) & np.isin(cell_x, (29, 30)) & (cell_y == 20)
    assert roof_over_bare_ground.sum() > 0
    assert np.array_equal(masks["car"] & ~labels, roof_over_bare_ground)
    rows = (tmp_path / "out" / "timings.csv").read_text().splitlines()[1:]
    assert [r.split(",")[0] for r in rows] == ["0", "1", "2", "3"]


def test_a_car_present_in_every_scan_stays(beautymap, tmp_path):
    five, _ = crafted_sequence(frames=5)  # the car is in the first four
    n = sum(len(f) for f in five.frames[:4])
    seq = replace(five, frames=five.frames[:4], poses=five.poses[:4], stems=five.stems[:4], labels=five.labels[:n])
    write_sequence(seq, tmp_path / "seq", encoding="pcd")
    run = run_method(beautymap, tmp_path / "seq", tmp_path / "out")
    assert run.ok, run.log_tail
    assert not _labels(tmp_path / "out").any()


def test_result_does_not_depend_on_the_thread_count(beautymap, tmp_path):
    seq, _ = crafted_sequence(frames=6)
    write_sequence(seq, tmp_path / "seq", encoding="pcd")
    outputs = []
    for threads in (1, 2, 3):
        out = tmp_path / f"out{threads}"
        run = run_method(beautymap, tmp_path / "seq", out, threads=threads, preset="semi_indoor")
        assert run.ok, run.log_tail
        outputs.append(((out / "labels.bin").read_bytes(), (out / "cleaned_map.pcd").read_bytes()))
    assert outputs[0] == outputs[1] == outputs[2]


def test_h_res_at_the_sub_bin_floor_exits_non_zero(tmp_path):
    """The published build needs a sub-bin level below the bins: h_res must exceed min_z_res."""
    seq, _ = crafted_sequence()
    write_sequence(seq, tmp_path / "seq", encoding="pcd")
    params = tmp_path / "params.toml"
    params.write_text("h_res = 0.1\n")
    proc = subprocess.run([str(native_bin_dir() / "dynbench_beautymap"), str(tmp_path / "seq"), str(params),
                           str(tmp_path / "out")], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 1 and "h_res" in proc.stderr.splitlines()[-1]
