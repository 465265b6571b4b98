"""The seed paper's Octomap relations on simulator sequences, through the harness (run_method +
evaluate), as ordering relations rather than exact numbers.

Default scale: ground estimation raises SA; w GF casts fewer rays' worth of free space than w G
(why it is faster: the dropped noise points are the sparse far returns with the longest rays). The relation "plain Octomap removes most dynamic
points" needs the full-scale azimuth density (at default scale each voxel an object left is
crossed by too few later rays; see docs/methods/octomap.md), so it is a slow test.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from dynbench.adapters.run import run_method
from dynbench.datasets.io import write_sequence
from dynbench.harness.evaluation import evaluate
from dynbench.harness.registry import get_registry

simulator = pytest.importorskip("dynbench.datasets.simulator.generate")


def _sequence(tmp_path_factory, preset: str, scale: str, frames: int | None) -> Path:
    seq = simulator.generate_sequence(preset, seed=0, scale=scale, frames=frames)
    return write_sequence(seq, tmp_path_factory.mktemp(preset) / "seq")


def _scores(seq_dir: Path, tmp_path: Path, method: str, **overrides) -> dict:
    spec = get_registry().methods[method]
    run = run_method(spec, seq_dir, tmp_path / method, overrides={"profile": True, **overrides})
    assert run.ok, run.log_tail
    scores = dict(evaluate(seq_dir, run.output_path)["pointwise"])
    profile = np.genfromtxt(tmp_path / method / "profile.csv", delimiter=",", names=True)
    scores["free_cells"] = float(profile["free_cells"].sum())
    return scores


@pytest.fixture(scope="module")
def kitti_urban(tmp_path_factory) -> Path:
    # The 12 thinned sweeps these relations were measured on (the default suite has 6 real ones).
    return _sequence(tmp_path_factory, "kitti-urban", "quick", None)


@pytest.fixture(scope="module")
def kitti_urban_results(kitti_urban, tmp_path_factory) -> dict[str, dict]:
    out = tmp_path_factory.mktemp("octomap-runs")
    return {m: _scores(kitti_urban, out, m) for m in ("octomap", "octomap_g", "octomap_gf")}


def test_ground_estimation_raises_sa(kitti_urban_results):
    plain, g, gf = (kitti_urban_results[m] for m in ("octomap", "octomap_g", "octomap_gf"))
    assert g["SA"] > plain["SA"] + 1.0
    # Not the paper's w GF > w G: the outlier filter done right (k = 50, 1.0 sigma) drops the
    # sparse far static returns too, and they count as removed (see docs/methods/octomap.md).
    assert gf["SA"] < g["SA"]


def test_every_variant_removes_dynamic_points(kitti_urban_results):
    # Only a third at this density (12 sweeps over 14 s, every 5th azimuth column): a voxel an
    # object left needs three later rays through it. The full-scale test below reaches ~90 %.
    # w GF removes fewer: the far returns it drops were the rays that crossed those voxels.
    for method, scores in kitti_urban_results.items():
        assert scores["DA"] > (10.0 if method == "octomap_gf" else 25.0), method
        assert scores["SA"] > 90.0, method
    assert kitti_urban_results["octomap_gf"]["DA"] < kitti_urban_results["octomap_g"]["DA"]


def test_noise_filter_cuts_the_ray_casting_work(kitti_urban_results):
    g, gf = kitti_urban_results["octomap_g"], kitti_urban_results["octomap_gf"]
    assert gf["free_cells"] < 0.8 * g["free_cells"]


def test_sparse_sensor_relations(tmp_path_factory, tmp_path):
    """A VLP-16 on a slow cart in a hall (the paper's semi-indoor set): the sparse rings."""
    seq = _sequence(tmp_path_factory, "semi-indoor", "quick", 10)
    plain, g = (_scores(seq, tmp_path, m) for m in ("octomap", "octomap_g"))
    assert g["SA"] > plain["SA"]


@pytest.mark.slow
def test_full_scale_octomap_removes_most_dynamic_points_and_loses_ground(tmp_path_factory, tmp_path):
    seq = _sequence(tmp_path_factory, "kitti-urban", "full", 30)
    plain, g = (_scores(seq, tmp_path, m) for m in ("octomap", "octomap_g"))
    assert plain["DA"] > 85.0  # 89.8 measured
    assert plain["SA"] < 92.0  # 88.7 measured: grazing rays clear far ground
    assert g["SA"] > plain["SA"] + 5.0  # 97.4 measured
    assert g["DA"] > 85.0
    gf = _scores(seq, tmp_path, "octomap_gf")
    assert plain["SA"] < gf["SA"] < g["SA"]  # 94.3 measured
