"""DUFOMap (native): its spec against the published configuration, a crafted scene with a known
answer, a small simulated sequence through the harness (offline and online answers, any thread
count giving the same bytes), and bad parameters."""

from __future__ import annotations

import subprocess
from pathlib import Path

import numpy as np
import pytest

from dynbench.adapters.run import run_method
from dynbench.datasets.io import write_sequence
from dynbench.datasets.pcd import read_pcd_xyz
from dynbench.datasets.sequence import Sequence
from dynbench.datasets.simulator.generate import generate_sequence
from dynbench.harness.native import native_bin_dir
from dynbench.harness.registry import get_registry


@pytest.fixture(scope="module")
def dufomap():
    return get_registry().methods["dufomap"]


def test_defaults_are_the_published_config_toml(dufomap):
    """assets/config.toml of KTH-RPL/dufomap 4f1cdbf, as the benchmark's build reads it."""
    d = dufomap.defaults()
    assert d["resolution"] == 0.1 and d["inflate_unknown"] == 1 and d["inflate_hits_dist"] == 0.2
    assert d["inflate_unknown_compensation"] is True and d["ray_passthrough_hits"] is False
    assert d["down_sampling_method"] == "center"
    assert d["min_range"] == 0.2 and d["max_range"] == -1.0 and d["only_valid"] is False
    assert d["online"] is False
    assert dufomap.tunable_parameter_count == 3  # v, d_p, d_s
    assert not dufomap.offline and dufomap.output == "cleaned_map"
    assert dufomap.presets["online"] == {"online": True}
    assert dufomap.presets["python_main"] == {"inflate_unknown": 2, "max_range": 50.0, "only_valid": True}
    for p in dufomap.parameters:
        assert p.doc and (p.range is not None or p.choices is not None or p.type == "bool"), p.name


def _scan(points: np.ndarray) -> np.ndarray:
    out = np.zeros(len(points), dtype=[("x", "<f4"), ("y", "<f4"), ("z", "<f4")])
    out["x"], out["y"], out["z"] = np.asarray(points, np.float32).T
    return out


def _plane_x(x: float, half: float, step: float) -> np.ndarray:
    ys, zs = np.meshgrid(np.arange(-half, half, step), np.arange(-half / 2, half / 2, step))
    return np.stack([np.full(ys.size, x), ys.ravel(), zs.ravel()], axis=1)


def _binary() -> Path:
    path = native_bin_dir() / "dynbench_dufomap"
    if not path.is_file():
        pytest.fail(f"{path} is not installed; run `make install`")
    return path


def test_a_box_the_sensor_later_sees_through_is_removed_the_wall_behind_it_kept(dufomap, tmp_path):
    """Frame 0: a wall at 10 m and a box at 5 m in front of it; frame 1: the wall alone, so its rays
    pass where the box stood and those voxels become void. Offline every box point is removed
    and no wall point; online (DUFOMap*) frame 0 was answered before frame 1 cleared it."""
    wall, box = _plane_x(10.0, 3.0, 0.03), _plane_x(5.0, 0.5, 0.03)
    near = np.array([[0.1, 0.0, 0.05]])  # within min_range (0.2 m) of the sensor
    scans = [np.concatenate([wall, box, near]), wall]
    poses = np.array([[0.0, 0.05, 0.05, 1.0, 0.0, 0.0, 0.0]] * 2)
    seq = Sequence(frames=[_scan(s) for s in scans], poses=poses, stems=["000000", "000001"])
    write_sequence(seq, tmp_path / "seq", encoding="pcd")
    is_box = np.r_[np.zeros(len(wall)), np.ones(len(box)), 0, np.zeros(len(wall))].astype(bool)
    is_near = np.r_[np.zeros(len(wall) + len(box)), 1, np.zeros(len(wall))].astype(bool)

    offline = run_method(dufomap, tmp_path / "seq", tmp_path / "offline")
    assert offline.ok, offline.log_tail
    labels = np.fromfile(tmp_path / "offline" / "labels.bin", np.uint8).astype(bool)
    assert labels[is_box].all()
    assert labels[is_near].all()
    assert not labels[~is_box & ~is_near].any()

    online = run_method(dufomap, tmp_path / "seq", tmp_path / "online", preset="online")
    assert online.ok, online.log_tail
    labels = np.fromfile(tmp_path / "online" / "labels.bin", np.uint8).astype(bool)
    assert not labels[is_box].any()
    assert labels[is_near].all() and not labels[~is_box & ~is_near].any()
    rows = (tmp_path / "online" / "timings.csv").read_text().splitlines()
    assert rows[0] == "frame,seconds" and [r.split(",")[0] for r in rows[1:]] == ["0", "1"]


@pytest.fixture(scope="module")
def simulated(tmp_path_factory):
    """semi-indoor (16 beams), 6 frames: people walking through a room."""
    seq = generate_sequence("semi-indoor", seed=1, frames=6)
    seq_dir = write_sequence(seq, tmp_path_factory.mktemp("dufomap") / "semi-indoor", encoding="pcd")
    return seq, seq_dir


def _run(spec, seq_dir: Path, out: Path, **kwargs) -> np.ndarray:
    run = run_method(spec, seq_dir, out, **kwargs)
    assert run.ok, run.log_tail
    return np.fromfile(out / "labels.bin", np.uint8).astype(bool)


def test_on_a_simulated_sequence(dufomap, simulated, tmp_path):
    seq, seq_dir = simulated
    dynamic = seq.labels.astype(bool)
    removed = _run(dufomap, seq_dir, tmp_path / "default")
    assert removed.size == seq.num_points
    # Exact poses: DUFOMap removes no static point (SA 100 on every fidelity fixture), and the
    # walkers' voxels that some later sweep sees through.
    assert not removed[~dynamic].any()
    assert removed[dynamic].sum() > 50
    # The cleaned map is the input points labelled static, in input order.
    xyz = np.concatenate([np.stack([f["x"], f["y"], f["z"]], 1) for f in seq.frames]).astype(np.float32)
    np.testing.assert_array_equal(read_pcd_xyz(tmp_path / "default" / "cleaned_map.pcd"), xyz[~removed])
    rows = (tmp_path / "default" / "timings.csv").read_text().splitlines()[1:]
    assert len(rows) == seq.num_frames

    # Online, a point can only be cleared by the scans up to its own: a subset of the offline answer.
    online = _run(dufomap, seq_dir, tmp_path / "online", preset="online")
    assert not (online & ~removed).any()
    assert online.sum() < removed.sum()


def test_any_thread_count_gives_the_same_bytes(dufomap, simulated, tmp_path):
    _, seq_dir = simulated
    for threads in (1, 2):
        _run(dufomap, seq_dir, tmp_path / f"t{threads}", overrides={"threads": threads})
    for name in ("labels.bin", "cleaned_map.pcd"):
        assert (tmp_path / "t1" / name).read_bytes() == (tmp_path / "t2" / name).read_bytes(), name


def test_bad_parameters_name_the_params_file(tmp_path):
    seq = Sequence(frames=[_scan(_plane_x(5.0, 1.0, 0.1))], poses=np.array([[0.0, 0, 0, 1, 0, 0, 0]]), stems=["000000"])
    write_sequence(seq, tmp_path / "seq", encoding="pcd")
    params = tmp_path / "params.toml"
    for text, problem in (("inflate_unknown = 7\n", "inflate_unknown"),
                          ('down_sampling_method = "voxel"\n', "down_sampling_method"),
                          ("max_range = -3.0\n", "max_range")):
        params.write_text(text)
        result = subprocess.run([str(_binary()), str(tmp_path / "seq"), str(params), str(tmp_path / "out")],
                                capture_output=True, text=True, timeout=60)
        assert result.returncode == 1
        last = result.stderr.strip().splitlines()[-1]
        assert last.startswith(f"error: {params}") and problem in last, last
