"""What a CLI start and a pool worker's warm-up import: not open3d (only generating a simulated
sequence needs it), not scipy (the metrics' k-d tree is pykdtree, which imports in a millisecond
where scipy.spatial takes a third of a second) and, in the CLI, not the k-d tree nor the PCD
reader and pyarrow (only scoring and reading sequences need them). Each costs a batch a few tenths of a second of start-up before the
first run can begin, and every other command pays it too."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

HEAVY = ("open3d", "scipy")


def imported_after(code: str, env_cache: str) -> set[str]:
    probe = code + "\nimport json, sys\nprint(json.dumps(sorted(m.split('.')[0] for m in sys.modules)))\n"
    proc = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True,
                          env={"DYNBENCH_CACHE_DIR": env_cache, "PATH": "/usr/bin:/bin"})
    assert proc.returncode == 0, proc.stderr
    return set(json.loads(proc.stdout.splitlines()[-1]))


def test_the_cli_starts_without_open3d_scipy_or_the_pcd_reader(tmp_path):
    modules = imported_after("from dynbench.harness.cli import build_cli\nbuild_cli()", str(tmp_path))
    assert "dynbench" in modules
    assert not modules & {*HEAVY, "pykdtree", "pypcd4", "pyarrow"}


def test_a_cached_simulated_sequence_is_found_without_the_simulator(tmp_path):
    from dynbench.datasets.simulator.cache import cache_path

    cache_path(tmp_path / "datasets", "kitti-urban").mkdir(parents=True)  # "generated" already
    code = (
        "from dynbench.harness.registry import get_registry\n"
        "from dynbench.harness.sequences import resolve_sequence\n"
        "print(resolve_sequence(get_registry(), 'synthetic/kitti-urban')[1])"
    )
    modules = imported_after(code, str(tmp_path))
    assert "open3d" not in modules


def test_a_pool_worker_warms_up_without_open3d_scipy_or_pyarrow(tmp_path):
    modules = imported_after("from dynbench.harness.executors import warm_up\nwarm_up()", str(tmp_path))
    assert "pykdtree" in modules  # scoring needs it: imported before the first run, not during it
    assert "pypcd4" in modules  # and so does staging PCD scans (their headers)
    assert not modules & {*HEAVY, "pyarrow"}  # pyarrow: only Parquet sequences and label outputs


@pytest.mark.parametrize("name", ["simulate", "generate_sequence", "Simulation", "build_scene"])
def test_the_simulator_package_still_exports_the_generator(name):
    import dynbench.datasets.simulator as simulator

    assert callable(getattr(simulator, name))
    assert name in simulator.__all__
