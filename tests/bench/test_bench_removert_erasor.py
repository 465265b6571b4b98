"""Removert and ERASOR on a full-scale 64-beam simulator sequence (kitti-urban, --scale full,
30 consecutive sweeps at 10 Hz of an HDL-64E-like sensor; reference_workload.py), through the harness as a
user runs them.

Run: ``.venv/bin/pytest tests/bench/test_bench_removert_erasor.py --benchmark-only -m slow -s``
Prints runtime per compared frame (mean +- std, from the method's timings.csv), wall time of the
whole process, peak memory of the method process, and SA/DA. Reference (the published builds on
this 2-core machine, 30-frame 64-beam sequence of ~112 k points per frame): Removert 0.46 s/frame,
ERASOR 0.044 s/frame, 0.3-0.5 GB peak memory.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from dynbench.adapters.run import run_method
from dynbench.harness.evaluation import evaluate
from dynbench.harness.registry import get_registry

from reference_workload import full_scale  # noqa: F401  (the fixture)


@pytest.mark.slow
@pytest.mark.parametrize("method", ["removert", "erasor"])
def test_bench_method(benchmark, full_scale, tmp_path, method):
    spec = get_registry().methods[method]
    runs = []

    def once():
        out = tmp_path / f"out{len(runs)}"
        run = run_method(spec, full_scale, out)
        assert run.ok, run.log_tail
        runs.append((run, out))

    benchmark.pedantic(once, rounds=1, iterations=1)
    run, out = runs[-1]
    rows = (out / "timings.csv").read_text().splitlines()[1:]
    seconds = np.array([float(r.split(",")[1]) for r in rows])
    scores = evaluate(full_scale, out / "cleaned_map.pcd")["pointwise"]
    print(
        f"\n{method}: runtime/frame {seconds.mean():.3f} +- {seconds.std():.3f} s over {seconds.size} frames; "
        f"process wall {run.process.wall_s:.1f} s; peak memory {run.process.max_rss_bytes / 2**20:.0f} MiB; "
        f"SA {scores['SA']:.2f} DA {scores['DA']:.2f}"
    )
    assert seconds.size > 0
