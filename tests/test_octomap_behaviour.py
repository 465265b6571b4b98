"""The seed paper's Octomap relations on simulator sequences, through the harness (run_method +
evaluate), as ordering relations rather than exact numbers.

Default scale: ground estimation raises SA; w GF with its filter as configured (k = 50, 1.0 sigma,
preset sor_as_configured) casts fewer rays' worth of free space than w G (why it is faster: the
dropped noise points are the sparse far returns with the longest rays); the published w GF, whose
filter gets its parameters swapped (k = 1, 50 sigma), is w G to within a few points. The relation "plain Octomap removes most dynamic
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


def _scores(seq_dir: Path, tmp_path: Path, method: str, name: str | None = None, **overrides) -> dict:
    spec = get_registry().methods[method]
    out = tmp_path / (name or method)
    run = run_method(spec, seq_dir, out, overrides={"profile": True, **overrides})
    assert run.ok, run.log_tail
    scores = dict(evaluate(seq_dir, run.output_path)["pointwise"])
    profile = np.genfromtxt(out / "profile.csv", delimiter=",", names=True)
    scores["free_cells"] = float(profile["free_cells"].sum())
    return scores


@pytest.fixture(scope="module")
def kitti_urban(tmp_path_factory) -> Path:
    # The 12 thinned sweeps these relations were measured on (the default suite has 6 real ones).
    return _sequence(tmp_path_factory, "kitti-urban", "quick", None)


@pytest.fixture(scope="module")
def kitti_urban_results(kitti_urban, tmp_path_factory) -> dict[str, dict]:
    out = tmp_path_factory.mktemp("octomap-runs")
    results = {m: _scores(kitti_urban, out, m) for m in ("octomap", "octomap_g", "octomap_gf")}
    results["gf_as_configured"] = _scores(kitti_urban, out, "octomap_gf", "gf_as_configured", sor_parameters="as_configured")
    return results


def test_ground_estimation_raises_sa(kitti_urban_results):
    plain, g, gf = (kitti_urban_results[m] for m in ("octomap", "octomap_g", "gf_as_configured"))
    assert g["SA"] > plain["SA"] + 1.0
    # Not the paper's w GF > w G: the outlier filter as configured (k = 50, 1.0 sigma) drops the
    # sparse far static returns too, and they count as removed (see docs/methods/octomap.md).
    assert gf["SA"] < g["SA"]
    # The published w GF's filter (k = 1, 50 sigma) drops next to nothing: w G's scores.
    published = kitti_urban_results["octomap_gf"]
    assert abs(published["SA"] - g["SA"]) < 0.5 and abs(published["DA"] - g["DA"]) < 0.5


def test_every_variant_removes_dynamic_points(kitti_urban_results):
    # Only a third at this density (12 sweeps over 14 s, every 5th azimuth column): a voxel an
    # object left needs three later rays through it. The full-scale test below reaches ~90 %.
    # w GF removes fewer: the far returns it drops were the rays that crossed those voxels.
    for method, scores in kitti_urban_results.items():
        assert scores["DA"] > (10.0 if method == "gf_as_configured" else 25.0), method
        assert scores["SA"] > 90.0, method
    assert kitti_urban_results["gf_as_configured"]["DA"] < kitti_urban_results["octomap_g"]["DA"]


def test_noise_filter_cuts_the_ray_casting_work(kitti_urban_results):
    g, gf = kitti_urban_results["octomap_g"], kitti_urban_results["gf_as_configured"]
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
    gf = _scores(seq, tmp_path, "octomap_gf", sor_parameters="as_configured")
    assert plain["SA"] < gf["SA"] < g["SA"]  # 94.3 measured
