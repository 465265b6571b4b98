"""DUFOMap on a full-scale 64-beam simulator sequence (kitti-urban, --scale full, 30 consecutive
sweeps at 10 Hz of an HDL-64E-like sensor; reference_workload.py), through the harness as a user
runs it, offline (the published build's answer) and online (DUFOMap*).

Run: ``.venv/bin/pytest tests/bench/test_bench_dufomap.py --benchmark-only -m slow -s``
Prints runtime per frame (mean +- std, from the method's timings.csv), wall time of the whole
process, peak memory of the method process, and SA/DA. docs/methods/dufomap.md has the figures
measured on the 2-core development machine.
"""

from __future__ import annotations

import numpy as np
import pytest

from dynbench.adapters.run import run_method
from dynbench.harness.evaluation import evaluate
from dynbench.harness.registry import get_registry

from reference_workload import full_scale  # noqa: F401  (the fixture)


@pytest.mark.slow
@pytest.mark.parametrize("preset", [None, "online"])
def test_bench_dufomap(benchmark, full_scale, tmp_path, preset):
    spec = get_registry().methods["dufomap"]
    runs = []

    def once():
        out = tmp_path / f"out{len(runs)}"
        run = run_method(spec, full_scale, out, preset=preset)
        assert run.ok, run.log_tail
        runs.append((run, out))

    benchmark.pedantic(once, rounds=1, iterations=1)
    run, out = runs[-1]
    rows = (out / "timings.csv").read_text().splitlines()[1:]
    seconds = np.array([float(r.split(",")[1]) for r in rows])
    scores = evaluate(full_scale, out / "cleaned_map.pcd")["pointwise"]
    print(
        f"\ndufomap ({preset or 'default'}): runtime/frame {seconds.mean():.3f} +- {seconds.std():.3f} s over "
        f"{seconds.size} frames; process wall {run.process.wall_s:.1f} s; "
        f"peak memory {run.process.max_rss_bytes / 2**20:.0f} MiB; SA {scores['SA']:.2f} DA {scores['DA']:.2f}"
    )
    assert seconds.size == 30
