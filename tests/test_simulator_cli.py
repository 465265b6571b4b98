"""``dynbench datasets`` and the ``synthetic/<preset>`` datasets the plugin registers."""

from __future__ import annotations

import json
import multiprocessing
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from dynbench.datasets.io import read_sequence
from dynbench.datasets.simulator.cache import cache_path, ensure_cached
from dynbench.datasets.simulator.presets import PRESETS
from dynbench.harness.cli import build_cli
from dynbench.harness.registry import build_registry


@pytest.fixture(scope="module")
def cli():
    return build_cli()


def test_list_names_every_preset(cli):
    result = CliRunner().invoke(cli, ["datasets", "list", "--json"])
    assert result.exit_code == 0, result.output
    rows = json.loads(result.output)
    assert [r["name"] for r in rows] == list(PRESETS)
    av2 = next(r for r in rows if r["name"] == "av2-city")
    assert len(av2["sensors"]) == 2 and av2["frames_full"] == 282
    text = CliRunner().invoke(cli, ["datasets", "list"]).output
    assert "kitti-urban" in text and "Velodyne HDL-64E" in text


@pytest.mark.parametrize("fmt, marker", [("pcd", "pcd/000000.pcd"), ("parquet", "frames.parquet"),
                                          ("semantickitti", "velodyne/000001.bin"), ("av2", "annotations.feather")])
def test_make_writes_each_format(cli, tmp_path, fmt, marker):
    preset = "av2-city" if fmt == "av2" else "semi-indoor"
    out = tmp_path / fmt
    result = CliRunner().invoke(cli, ["datasets", "make", preset, "--out", str(out), "--frames", "2", "--seed", "5", "--format", fmt])
    assert result.exit_code == 0, result.output
    assert (out / marker).is_file()
    assert "% dynamic" in result.output
    if fmt in ("pcd", "parquet"):
        seq = read_sequence(out)
        assert seq.num_frames == 2 and seq.metadata["seed"] == 5 and seq.metadata["preset"] == preset
        assert set(seq.point_annotations) >= {"actor_id", "moving_now"}


def test_make_duration_takes_consecutive_sweeps(cli, tmp_path):
    """--frames 4 --duration 0.3: four sweeps 0.1 s apart, as a 10 Hz sensor takes them."""
    out = tmp_path / "excerpt"
    result = CliRunner().invoke(cli, ["datasets", "make", "semi-indoor", "--out", str(out), "--frames", "4",
                                      "--duration", "0.3", "--quiet"])
    assert result.exit_code == 0, result.output
    seq = read_sequence(out)
    assert np.allclose(np.diff(seq.timestamps), 0.1)
    assert seq.metadata["duration_s"] == pytest.approx(0.3)
    whole = CliRunner().invoke(cli, ["datasets", "make", "semi-indoor", "--out", str(tmp_path / "s"), "--frames", "4", "--quiet"])
    assert whole.exit_code == 0, whole.output
    spread = read_sequence(tmp_path / "s")  # the default: the preset's whole 14 s
    assert np.allclose(np.diff(spread.timestamps), 14.0 / 3) and "duration_s" not in spread.metadata
    too_long = CliRunner().invoke(cli, ["datasets", "make", "semi-indoor", "--out", str(tmp_path / "t"),
                                        "--frames", "2", "--duration", "20"])
    assert too_long.exit_code == 1 and "duration must be in [0, 14]" in too_long.output


def test_make_refuses_to_overwrite_and_names_unknown_presets(cli, tmp_path):
    out = tmp_path / "s"
    assert CliRunner().invoke(cli, ["datasets", "make", "semi-indoor", "--out", str(out), "--frames", "1", "--quiet"]).exit_code == 0
    again = CliRunner().invoke(cli, ["datasets", "make", "semi-indoor", "--out", str(out), "--frames", "1"])
    assert again.exit_code == 1 and "already exists" in again.output
    bad = CliRunner().invoke(cli, ["datasets", "make", "mars-rover", "--out", str(tmp_path / "m")])
    assert bad.exit_code == 1 and "unknown preset 'mars-rover'" in bad.output
    sk = CliRunner().invoke(cli, ["datasets", "make", "av2-city", "--out", str(tmp_path / "k"), "--format", "semantickitti", "--frames", "1"])
    assert sk.exit_code == 1 and "one LiDAR" in sk.output


def test_show_renders_a_birds_eye_png(cli, tmp_path):
    seq_dir = tmp_path / "urban"
    assert CliRunner().invoke(cli, ["datasets", "make", "kitti-urban", "--out", str(seq_dir), "--frames", "4", "--quiet"]).exit_code == 0
    png = tmp_path / "map.png"
    result = CliRunner().invoke(cli, ["datasets", "show", str(seq_dir), "--out", str(png)])
    assert result.exit_code == 0, result.output
    data = png.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 30_000
    import matplotlib.image

    img = matplotlib.image.imread(png)
    red = (img[..., 0] > 0.8) & (img[..., 1] < 0.3) & (img[..., 2] < 0.3)
    assert red.sum() > 50  # the dynamic points are drawn


def test_make_in_a_real_subprocess(tmp_path):
    exe = Path(sys.executable).with_name("dynbench")
    out = tmp_path / "sub"
    proc = subprocess.run([str(exe), "datasets", "make", "failure-open-sky", "--out", str(out), "--frames", "2", "--format", "parquet"],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert "simulating failure-open-sky" in proc.stderr and "wrote" in proc.stdout
    assert read_sequence(out).num_frames == 2


def test_plugin_registers_every_preset_and_generates_on_first_use(tmp_path):
    registry = build_registry()
    names = [s.name for s in registry.datasets if s.name.startswith("synthetic/")]
    assert names == sorted(f"synthetic/{p}" for p in PRESETS)
    spec = registry.datasets["synthetic/semi-indoor"]
    assert spec.source == "dynbench.datasets.plugin" and spec.labelled
    path = spec.locate(tmp_path)
    assert path == cache_path(tmp_path, "semi-indoor") and (path / "gt_cloud.pcd").is_file()
    stamp = (path / "gt_cloud.pcd").stat().st_mtime_ns
    assert spec.locate(tmp_path) == path and (path / "gt_cloud.pcd").stat().st_mtime_ns == stamp  # cached
    seq = read_sequence(path)
    assert seq.metadata["generator_version"] and 0.01 < float(np.mean(seq.labels)) < 0.035


def _locate_in(cache_dir: str) -> str:
    return str(ensure_cached(cache_dir, "failure-tree-pedestrians", 2))


def test_two_processes_share_one_cache_entry(tmp_path):
    ctx = multiprocessing.get_context("spawn")
    with ctx.Pool(2) as pool:
        a, b = pool.map(_locate_in, [str(tmp_path)] * 2)
    assert a == b
    entries = sorted(p.name for p in (tmp_path / "synthetic").iterdir() if not p.name.endswith(".lock"))
    assert entries == [Path(a).name]  # no temp folder left behind, one complete sequence
    assert read_sequence(a).num_frames == PRESETS["failure-tree-pedestrians"].default.frames
