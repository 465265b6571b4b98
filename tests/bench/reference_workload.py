"""The reference workload of the native-method benchmarks, as a fixture the benchmark modules
import (not a conftest.py: the tests import helpers from tests/conftest.py by module name)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from dynbench.datasets.io import write_sequence
from dynbench.datasets.simulator.generate import generate_sequence

# The published figures the benchmarks compare with were taken on a 30-frame excerpt of a
# 64-beam drive: 30 consecutive sweeps at 10 Hz (2.9 s), ~112 k points per frame. The same
# number of sweeps spread over the preset's whole 14 s would be a 4.8 times longer drive per
# frame, with that much more new space for the octree in every scan.
REFERENCE_FRAMES = 30
REFERENCE_DURATION_S = 2.9


@pytest.fixture(scope="session")
def full_scale(tmp_path_factory) -> Path:
    """kitti-urban at full scale (HDL-64E-like, real azimuth step): 30 consecutive sweeps."""
    seq = generate_sequence("kitti-urban", scale="full", frames=REFERENCE_FRAMES, duration_s=REFERENCE_DURATION_S)
    seq_dir = tmp_path_factory.mktemp("bench") / "kitti-urban-full-30x10hz"
    write_sequence(seq, seq_dir)
    print(f"\nsequence: {seq.num_frames} consecutive frames at 10 Hz, "
          f"{seq.num_points / seq.num_frames / 1e3:.0f} k points/frame")
    return seq_dir


def bench_method_run(benchmark, method: str, seq_dir: Path, out_root: Path, preset: str | None = None,
                     digits: int = 3) -> np.ndarray:
    """Run ``method`` once on ``seq_dir`` through the harness under ``benchmark``, print its
    runtime per frame (mean +- std, from its timings.csv), the process's wall time and peak memory,
    and SA / DA; return the per-frame seconds."""
    from dynbench.adapters.run import run_method
    from dynbench.harness.evaluation import evaluate
    from dynbench.harness.registry import get_registry

    spec = get_registry().methods[method]
    runs = []

    def once():
        out = out_root / f"{method}-{preset or 'default'}-out{len(runs)}"
        run = run_method(spec, seq_dir, out, preset=preset)
        assert run.ok, run.log_tail
        runs.append((run, out))

    benchmark.pedantic(once, rounds=1, iterations=1)
    run, out = runs[-1]
    rows = (out / "timings.csv").read_text().splitlines()[1:]
    seconds = np.array([float(r.split(",")[1]) for r in rows])
    scores = evaluate(seq_dir, out / "cleaned_map.pcd")["pointwise"]
    print(
        f"\n{method} ({preset or 'default'}): runtime/frame {seconds.mean():.{digits}f} +- {seconds.std():.{digits}f} s "
        f"over {seconds.size} frames; process wall {run.process.wall_s:.2f} s; "
        f"peak memory {run.process.max_rss_bytes / 2**20:.0f} MiB; SA {scores['SA']:.2f} DA {scores['DA']:.2f}"
    )
    return seconds
