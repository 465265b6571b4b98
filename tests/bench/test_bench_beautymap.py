"""BeautyMap on a full-scale 64-beam simulator sequence (kitti-urban, --scale full, 30
consecutive sweeps at 10 Hz of an HDL-64E-like sensor; reference_workload.py), through the
harness as a user runs it.

Run: ``.venv/bin/pytest tests/bench/test_bench_beautymap.py --benchmark-only -m slow -s``
Prints runtime per frame (mean +- std, from the method's timings.csv; frames run in parallel,
one per thread), wall time of the whole process (map encoding, PCD reading and writing
included), peak memory of the method process, and SA/DA. The published Python build takes
3.4-5.5 s of wall time on the fidelity fixtures (2-core machine); docs/methods/beautymap.md has
the measured numbers.
"""

from __future__ import annotations

import numpy as np
import pytest

from dynbench.adapters.run import run_method
from dynbench.harness.evaluation import evaluate
from dynbench.harness.registry import get_registry

from reference_workload import full_scale  # noqa: F401  (the fixture)


@pytest.mark.slow
def test_bench_beautymap(benchmark, full_scale):  # noqa: F811
    spec = get_registry().methods["beautymap"]
    runs = []

    def once(tmp=full_scale.parent):
        out = tmp / f"beautymap-out{len(runs)}"
        run = run_method(spec, full_scale, out)
        assert run.ok, run.log_tail
        runs.append((run, out))

    benchmark.pedantic(once, rounds=1, iterations=1)
    run, out = runs[-1]
    rows = (out / "timings.csv").read_text().splitlines()[1:]
    seconds = np.array([float(r.split(",")[1]) for r in rows])
    scores = evaluate(full_scale, out / "cleaned_map.pcd")["pointwise"]
    print(
        f"\nbeautymap: runtime/frame {seconds.mean():.4f} +- {seconds.std():.4f} s over {seconds.size} frames; "
        f"process wall {run.process.wall_s:.2f} s; peak memory {run.process.max_rss_bytes / 2**20:.0f} MiB; "
        f"SA {scores['SA']:.2f} DA {scores['DA']:.2f}"
    )
    assert seconds.size == 30
