"""The seed paper's relations for Removert and ERASOR on simulator scenes (ordering, not numbers).

Removert keeps almost all static points but removes few dynamic ones (highest SA, lowest DA);
ERASOR removes most dynamic points but is blind above max_h (a large truck keeps its top).
The SA side needs KITTI-like angular density: the quick scale these tests use thins the azimuth
step to 0.864 deg, coarser than Removert's 0.4 deg pixels, so far ground at grazing angles is "seen
through" within a pixel and Removert's SA falls to ~94 % (below ERASOR's; more sweeps make it
lower, not higher: docs/methods/removert.md); on the full-scale sequence it is 99 % as in
Table I (the slow test)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from dynbench.adapters.run import run_method
from dynbench.datasets.io import write_sequence
from dynbench.datasets.simulator.generate import generate_sequence
from dynbench.harness.evaluation import evaluate
from dynbench.harness.registry import get_registry

# The sampling these behaviours were measured on: 12 sweeps over 14 s. The default suite's 6
# real-geometry sweeps are 2.8 s apart, too few for ERASOR's scan-to-map comparison to see a
# passing truck (measured: 16 % of its body removed instead of 94 %).
SCALE = "quick"


def _scores(method: str, seq_dir: Path, out: Path) -> dict:
    run = run_method(get_registry().methods[method], seq_dir, out)
    assert run.ok, run.log_tail
    return evaluate(seq_dir, out / "cleaned_map.pcd")["pointwise"]


@pytest.fixture(scope="module")
def urban(tmp_path_factory) -> Path:
    seq_dir = tmp_path_factory.mktemp("urban") / "seq"
    write_sequence(generate_sequence("kitti-urban", scale=SCALE), seq_dir)
    return seq_dir


def test_removert_removes_fewer_dynamic_points_than_erasor(urban, tmp_path):
    removert = _scores("removert", urban, tmp_path / "removert")
    erasor = _scores("erasor", urban, tmp_path / "erasor")
    assert removert["DA"] < erasor["DA"]
    assert removert["SA"] > 90.0 and erasor["SA"] > 90.0


def test_erasor_keeps_truck_points_above_max_h(tmp_path):
    seq = generate_sequence("failure-large-truck", scale=SCALE)
    write_sequence(seq, tmp_path / "seq")
    run = run_method(get_registry().methods["erasor"], tmp_path / "seq", tmp_path / "out")
    assert run.ok, run.log_tail
    removed = np.fromfile(tmp_path / "out" / "labels.bin", dtype=np.uint8).astype(bool)
    frame = np.concatenate([np.full(len(f), i) for i, f in enumerate(seq.frames)])
    sensor_height = get_registry().methods["erasor"].resolve_parameters(None, None)["sensor_height"]
    height = np.concatenate([f["z"] for f in seq.frames]) - seq.poses[frame, 2] + sensor_height
    dynamic = seq.labels == 1
    above = dynamic & (height > 3.0)          # max_h
    body = dynamic & (height > 1.0) & (height < 2.0)
    assert above.sum() > 20
    assert removed[body].mean() > 0.8
    assert removed[above].mean() < 0.2


@pytest.mark.slow
def test_full_scale_removert_has_highest_sa_and_lowest_da(tmp_path):
    seq_dir = tmp_path / "seq"
    write_sequence(generate_sequence("kitti-urban", scale="full", frames=30), seq_dir)
    removert = _scores("removert", seq_dir, tmp_path / "removert")
    erasor = _scores("erasor", seq_dir, tmp_path / "erasor")
    assert removert["SA"] > 98.5
    assert removert["SA"] > erasor["SA"] and removert["DA"] < erasor["DA"]
