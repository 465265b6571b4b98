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

import pytest

from reference_workload import bench_method_run, full_scale  # noqa: F401  (the fixture)


@pytest.mark.slow
@pytest.mark.parametrize("method", ["removert", "erasor"])
def test_bench_method(benchmark, full_scale, tmp_path, method):
    seconds = bench_method_run(benchmark, method, full_scale, tmp_path)
    assert seconds.size > 0
