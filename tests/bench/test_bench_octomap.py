"""Octomap, Octomap w G and Octomap w GF on a full-scale 64-beam simulator sequence (kitti-urban,
scale full, 30 consecutive sweeps at 10 Hz of an HDL-64E-like sensor, ~126 k points per frame;
reference_workload.py), through the harness.

Run: ``.venv/bin/pytest tests/bench/test_bench_octomap.py --benchmark-only -m slow -s``
Prints runtime per frame (mean +- std, from the method's timings.csv), user CPU time, peak memory
of the method process, SA/DA, and the w GF / w G ratio. Reference (the published builds on this
2-core machine, 30-frame 64-beam sequence of ~112 k points per frame): Octomap 2.1 s/frame,
Octomap w GF 2.0 s/frame, 0.3-0.5 GB peak memory; the targets are at most half of those times
and at most that memory.
The methods run in the order G, GF, G, GF so that load from other processes hits both alike.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from dynbench.adapters.run import run_method
from dynbench.harness.evaluation import evaluate
from dynbench.harness.registry import get_registry

from reference_workload import full_scale  # noqa: F401  (the fixture)

PUBLISHED_S_PER_FRAME = {"octomap": 2.1, "octomap_gf": 2.0}


def _run(spec, seq_dir: Path, out: Path) -> dict:
    run = run_method(spec, seq_dir, out)
    assert run.ok, run.log_tail
    rows = (out / "timings.csv").read_text().splitlines()[1:]
    seconds = np.array([float(r.split(",")[1]) for r in rows])
    return {"run": run, "seconds": seconds, "out": out}


def _report(method: str, result: dict, seq_dir: Path) -> None:
    run, seconds = result["run"], result["seconds"]
    scores = evaluate(seq_dir, result["out"] / "cleaned_map.pcd")["pointwise"]
    published = PUBLISHED_S_PER_FRAME.get(method)
    ratio = f"; {seconds.mean() / published:.2f} x published" if published else ""
    print(
        f"\n{method}: runtime/frame {seconds.mean():.3f} +- {seconds.std():.3f} s over {seconds.size} frames{ratio}; "
        f"process wall {run.process.wall_s:.1f} s, user {run.process.user_s:.1f} s; "
        f"peak memory {run.process.max_rss_bytes / 1e9:.2f} GB (published 0.3-0.5); SA {scores['SA']:.2f} DA {scores['DA']:.2f}"
    )


@pytest.mark.slow
def test_bench_octomap(benchmark, full_scale, tmp_path):
    spec = get_registry().methods["octomap"]
    results = []
    benchmark.pedantic(lambda: results.append(_run(spec, full_scale, tmp_path / "out")), rounds=1, iterations=1)
    _report("octomap", results[-1], full_scale)


@pytest.mark.slow
def test_bench_octomap_g_and_gf(benchmark, full_scale, tmp_path):
    methods = get_registry().methods
    results: dict[str, list[dict]] = {"octomap_g": [], "octomap_gf": []}

    def interleaved():
        for round_ in range(2):
            for name in results:
                results[name].append(_run(methods[name], full_scale, tmp_path / f"{name}{round_}"))

    benchmark.pedantic(interleaved, rounds=1, iterations=1)
    for name, runs in results.items():
        _report(name, min(runs, key=lambda r: r["seconds"].mean()), full_scale)
    g = min(r["seconds"].mean() for r in results["octomap_g"])
    gf = min(r["seconds"].mean() for r in results["octomap_gf"])
    print(f"\nw GF / w G runtime per frame: {gf / g:.2f} (best of 2 each; the paper: 0.70)")
