"""``dynbench eval`` on a KITTI-00-sized case: 17.4 M ground-truth points, a 17 M-point cleaned map.

Run: ``.venv/bin/pytest tests/bench/test_bench_eval.py --benchmark-only -s``
Prints the seconds of reading both PCDs, of the cleaned-map transfer (the scoring contract every
metric shares) and of each registered metric after it, and the peak memory of the process that did
it (a fresh subprocess, so the test's own memory is not counted) after each step: the peak grows
only where a step needed more than all before it. Issue 15's target on 2 cores: all metrics in
10 s and 2 GiB.

The case is built to look like a real method output: the map is 17.4 M points in a
300 m x 300 m x 8 m block, 500 k of them dynamic; the cleaned map drops 400 k points (360 k
dynamic, 40 k static) and keeps the rest, 90 % as the very same raw-map points and 10 % moved by
about 1 cm (as voxel-centre outputs are), so every branch of the transfer is exercised.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from dynbench.datasets.pcd import write_pcd

GT_POINTS = 17_400_000
REMOVED_DYNAMIC, REMOVED_STATIC, DYNAMIC = 360_000, 40_000, 500_000

EVAL_IN_CHILD = r"""
import json, resource, sys, time
from dynbench.harness.evaluation import EvalInputs
from dynbench.harness.registry import get_registry
from dynbench.harness.transfer import TRANSFER_DISTANCE_M

def peak_gib():
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**20

steps = []
start = time.perf_counter()
t, c = time.perf_counter(), time.process_time()
inputs = EvalInputs.load(sys.argv[1], sys.argv[2])
steps.append(("read", time.perf_counter() - t, time.process_time() - c, peak_gib()))
t, c = time.perf_counter(), time.process_time()
inputs.predicted_dynamic(TRANSFER_DISTANCE_M)
steps.append(("transfer", time.perf_counter() - t, time.process_time() - c, peak_gib()))
results = {}
for spec in get_registry().metrics:
    t, c = time.perf_counter(), time.process_time()
    try:
        results[spec.name] = dict(spec.evaluate(inputs))
    except Exception as why:  # noqa: BLE001 - NotApplicable: reported, not timed as a metric
        results[spec.name] = {"not_applicable": str(why)}
    steps.append((spec.name, time.perf_counter() - t, time.process_time() - c, peak_gib()))
from dynbench.harness.kernels import kernel_threads
print(json.dumps({"steps": steps, "total_s": time.perf_counter() - start, "peak_rss_gib": peak_gib(),
                  "results": results, "threads": kernel_threads()}))
"""


def _cloud(xyz: np.ndarray, labels: np.ndarray | None = None) -> np.ndarray:
    fields = [("x", "<f4"), ("y", "<f4"), ("z", "<f4")] + ([("intensity", "<f4")] if labels is not None else [])
    points = np.empty(len(xyz), fields)
    for axis, name in enumerate("xyz"):
        points[name] = xyz[:, axis]
    if labels is not None:
        points["intensity"] = labels
    return points


@pytest.fixture(scope="module")
def kitti_sized_case(tmp_path_factory):
    root = tmp_path_factory.mktemp("kitti_sized")
    rng = np.random.default_rng(0)
    gt = rng.random((GT_POINTS, 3), dtype=np.float32) * np.array([300, 300, 8], np.float32)
    labels = np.zeros(GT_POINTS, np.float32)
    dynamic = rng.choice(GT_POINTS, DYNAMIC, replace=False)
    labels[dynamic] = 1
    removed = np.zeros(GT_POINTS, bool)
    removed[dynamic[:REMOVED_DYNAMIC]] = True
    removed[rng.choice(np.flatnonzero(labels == 0), REMOVED_STATIC, replace=False)] = True
    cleaned = gt[~removed]
    moved = rng.random(len(cleaned)) < 0.1
    cleaned[moved] += rng.normal(0, 0.006, (int(moved.sum()), 3)).astype(np.float32)
    seq = root / "seq"
    (seq / "pcd").mkdir(parents=True)
    write_pcd(seq / "pcd" / "000000.pcd", _cloud(gt[:1000]))
    write_pcd(seq / "gt_cloud.pcd", _cloud(gt, labels))
    write_pcd(root / "cleaned_map.pcd", _cloud(cleaned))
    return seq, root / "cleaned_map.pcd", len(cleaned)


@pytest.mark.slow
def test_eval_kitti_sized(benchmark, kitti_sized_case):
    seq, cleaned, num_cleaned = kitti_sized_case
    runs = []

    def evaluate_in_a_fresh_process():
        done = subprocess.run([sys.executable, "-c", EVAL_IN_CHILD, str(seq), str(cleaned)],
                              capture_output=True, text=True, check=True)
        runs.append(json.loads(done.stdout))

    benchmark.pedantic(evaluate_in_a_fresh_process, rounds=1, iterations=1)
    run = runs[-1]
    print(f"\neval of {GT_POINTS} gt points vs {num_cleaned} cleaned-map points, every metric: "
          f"total {run['total_s']:.1f} s, peak memory {run['peak_rss_gib']:.2f} GiB "
          f"({run['threads']} kernel threads; load average {os.getloadavg()[0]:.1f})")
    # CPU seconds too: on a machine shared with other work the wall time says less.
    for name, seconds, cpu, peak in run["steps"]:
        print(f"  {name:<16} {seconds:6.2f} s wall  {cpu:6.2f} s CPU   peak so far {peak:.2f} GiB")
    scores = run["results"]["pointwise"]
    # A removed point still counts as kept when another kept point happens to be within 0.05 m
    # (about 1 % at this density), so the counts are a little under the design.
    assert 0.97 * REMOVED_DYNAMIC <= scores["TP"] <= REMOVED_DYNAMIC
    assert 0.97 * REMOVED_STATIC <= scores["FP"] <= REMOVED_STATIC + 100
    for protocol in ("voxel_prpr", "strict_voxel"):
        assert run["results"][protocol]["PR"] > 99.0, protocol
