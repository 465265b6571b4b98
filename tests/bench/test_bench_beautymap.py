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

import pytest

from reference_workload import bench_method_run, full_scale  # noqa: F401  (the fixture)


@pytest.mark.slow
def test_bench_beautymap(benchmark, full_scale, tmp_path):  # noqa: F811
    seconds = bench_method_run(benchmark, "beautymap", full_scale, tmp_path, digits=4)
    assert seconds.size == 30
