"""The harness's own overhead as a share of a batch's time.

Run: ``.venv/bin/pytest tests/bench/test_bench_batch.py --benchmark-only -m slow -s``

A real batch through the CLI (``dynbench bench -j 1``, a fresh store, the five native methods on
three default-scale simulator sequences): everything that is not a method process running is the
harness's: the CLI's start-up and plugin loading, hashing the inputs, starting the pool, staging
each run, scoring it, writing its record and the Parquet tables. Printed: the batch's wall time,
the methods' own wall time, the harness's share and its parts. Target: under 5 % (see the assertion for what it is now).
"""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

import pytest

DYNBENCH = Path(sys.executable).with_name("dynbench")
METHODS = "removert,erasor,octomap,octomap_g,octomap_gf"
DATASETS = "synthetic/kitti-urban,synthetic/av2-city,synthetic/semi-indoor"


def measure(store: Path) -> dict:
    started = time.perf_counter()
    proc = subprocess.run([str(DYNBENCH), "bench", "--methods", METHODS, "--datasets", DATASETS, "-j", "1",
                           "--results", str(store), "--json", "--quiet"], capture_output=True, text=True)
    outer = time.perf_counter() - started
    assert proc.returncode == 0, proc.stderr
    summary = json.loads(proc.stdout)
    records = [json.loads(p.read_text()) for p in sorted((store / "records").glob("*.json"))]
    method_s = sum(r["runtime"]["wall_s"] for r in records)
    task_s = sum(r["harness"]["task_s"] for r in records)
    eval_s = sum(r["harness"]["eval_s"] for r in records)
    return {
        "runs": len(records),
        "batch_wall_s": outer,
        "method_wall_s": method_s,
        "overhead_share": 1.0 - method_s / outer,
        "scoring_s": eval_s,
        "per_run_other_s": task_s - method_s - eval_s,  # staging, parameters, packing the labels
        "fixed_s": outer - task_s,  # start-up, hashing, pool, records, compaction
        "internal_overhead_share": summary["overhead"]["overhead_share"],
    }


@pytest.mark.slow
def test_harness_overhead_of_a_batch(benchmark, tmp_path):
    result = benchmark.pedantic(measure, args=(tmp_path / "results",), rounds=1, iterations=1)
    print(
        f"\n{result['runs']} runs: batch {result['batch_wall_s']:.1f} s, methods {result['method_wall_s']:.1f} s; "
        f"harness {100 * result['overhead_share']:.1f} % (target < 5 %): scoring {result['scoring_s']:.2f} s, "
        f"staging etc. {result['per_run_other_s']:.2f} s, fixed (start-up, hashing, pool, store) "
        f"{result['fixed_s']:.2f} s"
    )
    assert result["runs"] == 15
    # Measured on the 2-core dev machine, nothing else running, 2026-12-15, nine runs after the
    # native launcher and the dense cube bitmap: 4.5, 5.3, 4.6, 4.9, 5.1, 4.5, 4.6, 4.8, 4.6 %
    # (median 4.6 %) of a 32-44 s batch (harness 1.5-2.2 s: scoring 0.70-0.94 s, staging etc.
    # 0.33-0.48 s, start-up, pool and store 0.47-0.76 s; the machine's speed drifts by 20 %). The launcher's start-up counts as harness time (it was hidden in the methods'
    # wall time before 2026-12-15). From 7.3 s of harness (9.4 % of a 77 s batch) the evening
    # before; the Octomap builds got faster meanwhile, so the share fell less than the seconds.
    assert result["overhead_share"] < 0.10
