"""DUFOMap on a full-scale 64-beam simulator sequence (kitti-urban, --scale full, 30 consecutive
sweeps at 10 Hz of an HDL-64E-like sensor; reference_workload.py), through the harness as a user
runs it, offline (the published build's answer) and online (DUFOMap*).

Run: ``.venv/bin/pytest tests/bench/test_bench_dufomap.py --benchmark-only -m slow -s``
Prints runtime per frame (mean +- std, from the method's timings.csv), wall time of the whole
process, peak memory of the method process, and SA/DA. docs/methods/dufomap.md has the figures
measured on the 2-core development machine.
"""

from __future__ import annotations

import pytest

from reference_workload import bench_method_run, full_scale  # noqa: F401  (the fixture)


@pytest.mark.slow
@pytest.mark.parametrize("preset", [None, "online"])
def test_bench_dufomap(benchmark, full_scale, tmp_path, preset):
    seconds = bench_method_run(benchmark, "dufomap", full_scale, tmp_path, preset=preset)
    assert seconds.size == 30
