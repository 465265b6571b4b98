"""The simulator is bit-reproducible: regenerating the default suite gives the committed sha256 of
every file (``datasets/simulator/suite_checksums.json``), whatever the thread count, numpy's SIMD
dispatch or OpenBLAS's kernel. Other CPUs were checked by hand (docs/simulator.md, Reproducibility);
here each generation runs in a fresh interpreter so the environment it is started with applies."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys

import numpy as np
import pytest

from dynbench.datasets.simulator import checksums, detmath
from dynbench.datasets.simulator.presets import PRESETS
from dynbench.datasets.simulator.version import GENERATOR_VERSION

FAST_PRESET = "semi-indoor"


def _generate_in_subprocess(preset: str, threads: int, plain_numpy: bool) -> dict[str, str]:
    env = dict(os.environ, DYNBENCH_SIM_THREADS=str(threads), OMP_NUM_THREADS=str(threads))
    if plain_numpy:
        # numpy's baseline kernels instead of its AVX2/AVX-512 ones, and OpenBLAS's oldest x86-64
        # kernel (no AVX, no FMA): the code paths another CPU would take.
        from numpy._core import _multiarray_umath as umath

        found = [f for f in umath.__cpu_dispatch__ if umath.__cpu_features__.get(f)]
        if found:
            env["NPY_DISABLE_CPU_FEATURES"] = " ".join(found)
        env["OPENBLAS_CORETYPE"] = "Prescott"
    code = ("import json, sys; from dynbench.datasets.simulator.checksums import sequence_checksums; "
            "json.dump(sequence_checksums(sys.argv[1]), sys.stdout)")
    cmd = [sys.executable, "-c", code, preset]
    if threads == 1 and shutil.which("taskset"):
        cmd = ["taskset", "-c", str(min(os.sched_getaffinity(0)))] + cmd  # Embree's builder too
    out = subprocess.run(cmd, env=env, capture_output=True, text=True, check=True)
    return json.loads(out.stdout)


def test_record_is_for_this_generator_version_and_covers_the_suite():
    record = checksums.load_record()
    assert record["generator_version"] == GENERATOR_VERSION, "bump GENERATOR_VERSION and rewrite the record together"
    assert (record["seed"], record["scale"]) == (0, "default")
    assert set(record["presets"]) == set(PRESETS)
    for files in record["presets"].values():
        assert "sequence.toml" in files and "gt_cloud.pcd" in files and any(f.startswith("pcd/") for f in files)


@pytest.mark.parametrize(("threads", "plain_numpy"), [(1, True), (2, False)])
def test_one_preset_matches_the_record(threads, plain_numpy):
    want = checksums.load_record()["presets"][FAST_PRESET]
    assert _generate_in_subprocess(FAST_PRESET, threads, plain_numpy) == want


@pytest.mark.slow
@pytest.mark.parametrize("threads", [1, 2])
@pytest.mark.parametrize("preset", list(PRESETS))
def test_suite_matches_the_record(preset, threads):
    want = checksums.load_record()["presets"][preset]
    assert _generate_in_subprocess(preset, threads, plain_numpy=threads == 1) == want


def test_a_changed_byte_is_caught(tmp_path):
    record = checksums.load_record()
    files = dict(record["presets"][FAST_PRESET])
    files["sequence.toml"] = "0" * 64
    bad = checksums.compare(FAST_PRESET, {**record, "presets": {FAST_PRESET: files}})
    assert bad == ["sequence.toml"]


# --- the arithmetic the generator is built from ------------------------------------------------

def test_sincos_and_atan2_are_within_a_few_ulp_of_libm():
    x = np.random.default_rng(0).uniform(-9000.0, 9000.0, 200_000)
    x = np.concatenate([x, [0.0, -0.0, np.pi / 4, np.pi / 2, np.pi, 1e-300]])
    s, c = detmath.sincos(x)
    tol = 4e-16 * np.maximum(1.0, np.abs(x) / 1e3)  # the reduction's error grows with |x|
    assert np.all(np.abs(s - np.sin(x)) <= tol) and np.all(np.abs(c - np.cos(x)) <= tol)
    y, z = np.random.default_rng(1).normal(size=(2, 200_000))
    np.testing.assert_allclose(detmath.atan2(y, z), np.arctan2(y, z), rtol=0, atol=1e-15)
    for a, b in [(0.0, 0.0), (0.0, -1.0), (1.0, 0.0), (-1.0, 0.0), (-1.0, -1.0), (1e-300, 1.0)]:
        assert detmath.atan2(a, b) == pytest.approx(np.arctan2(a, b), abs=1e-15)


def test_matmul_sums_in_order_without_fma():
    rng = np.random.default_rng(2)
    a, b = rng.normal(size=(500, 3)), rng.normal(size=(3, 3))
    want = ((a[:, 0:1] * b[0]) + (a[:, 1:2] * b[1])) + (a[:, 2:3] * b[2])
    assert np.array_equal(detmath.matmul(a, b), want)
    np.testing.assert_allclose(detmath.matmul(a, b), a @ b, rtol=1e-14, atol=1e-14)
