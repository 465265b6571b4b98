"""The examples under examples/, built the way their READMEs say, in throwaway environments.

Both tests are slow (they create virtualenvs and install packages; the ONNX one downloads
numpy, onnx and onnxruntime from PyPI).
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import sysconfig
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"
DYNBENCH = Path(sys.executable).with_name("dynbench")


def _run(*argv, **kwargs) -> subprocess.CompletedProcess:
    result = subprocess.run([str(a) for a in argv], capture_output=True, text=True, **kwargs)
    assert result.returncode == 0, f"{argv}\n{result.stdout}\n{result.stderr}"
    return result


def _layered_venv(path: Path) -> Path:
    """A fresh venv that also sees the dev venv's packages (dynbench, pip), like
    ``--system-site-packages`` does for a system interpreter. Returns its python."""
    _run(sys.executable, "-m", "venv", "--without-pip", path)
    python = path / "bin" / "python"
    site = Path(_run(python, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])").stdout.strip())
    (site / "_dynbench_dev.pth").write_text(f"import site; site.addsitedir({sysconfig.get_paths()['purelib']!r})\n")
    return python


@pytest.mark.slow
def test_a_pip_plugin_adds_a_method_that_runs(tmp_path):
    package = shutil.copytree(EXAMPLES / "pip-plugin", tmp_path / "pip-plugin")
    python = _layered_venv(tmp_path / "venv")
    cli = [python, "-c", "from dynbench.harness.cli import main; main()"]
    env = dict(os.environ, DYNBENCH_HOME=str(tmp_path / "home"))
    env.pop("DYNBENCH_DISABLE_PLUGIN_AUTOLOAD", None)
    before = json.loads(_run(*cli, "methods", "--json", env=env).stdout)
    assert "height_band" not in {m["name"] for m in before}

    _run(python, "-m", "pip", "install", "--no-deps", "--quiet", package, timeout=600)
    methods = {m["name"]: m for m in json.loads(_run(*cli, "methods", "--json", env=env).stdout)}
    band = methods["height_band"]
    assert (band["source"], band["source_kind"], band["version"], band["parameters"]) == (
        "height_band", "plugin", "0.1.0", 4)
    plugins = json.loads(_run(*cli, "plugins", "--json", env=env).stdout)
    assert "height_band" in json.dumps(plugins)

    seq = tmp_path / "seq"
    _run(DYNBENCH, "datasets", "make", "semi-indoor", "--frames", "4", "--out", seq, "--quiet")
    run = json.loads(_run(*cli, "run", "height_band", seq, "--out", tmp_path / "out", "--json", env=env).stdout)
    pointwise = run["metrics"]["pointwise"]
    assert 0 < pointwise["DA"] <= 100 and pointwise["SA"] > 50
    assert run["runtime"]["frames"] == 4
    # The dev venv itself never saw the package.
    dev = json.loads(_run(DYNBENCH, "methods", "--json", env=env).stdout)
    assert "height_band" not in {m["name"] for m in dev}


@pytest.mark.slow
def test_the_onnx_example_builds_registers_and_runs(tmp_path):
    """The README's commands on a copy of the example (as a fresh clone has it): its own venv from
    PyPI, training on simulator data, then ``dynbench register`` and ``dynbench run``."""
    ignore = shutil.ignore_patterns(".venv", "data", "model.onnx", "model.json", "runs", "__pycache__")
    example = shutil.copytree(EXAMPLES / "onnx-segmenter", tmp_path / "onnx-segmenter", ignore=ignore)
    env = dict(os.environ, DYNBENCH_HOME=str(tmp_path / "home"), DYNBENCH_CACHE_DIR=str(tmp_path / "cache"))
    # Two training presets instead of six keep the test to about a minute.
    _run("make", f"DYNBENCH={DYNBENCH}", "TRAIN_PRESETS=kitti-highway semi-indoor", cwd=example, env=env, timeout=1200)
    summary = json.loads((example / "model.json").read_text())
    assert summary["train_DA"] > 60 and summary["train_SA"] > 80
    # The model runs in the example's venv, which has no dynbench.
    probe = subprocess.run([example / ".venv/bin/python", "-c", "import dynbench"], capture_output=True)
    assert probe.returncode != 0

    registered = _run(DYNBENCH, "register", "method.toml", cwd=example, env=env, timeout=600)
    assert "registered onnx_segmenter 0.1.0 (offline, scores, 1 parameters)" in registered.stdout
    listed = {m["name"]: m for m in json.loads(_run(DYNBENCH, "methods", "--json", env=env).stdout)}
    assert listed["onnx_segmenter"]["devices"] == ["cpu", "cuda"]
    run = json.loads(_run(DYNBENCH, "run", "onnx_segmenter", "synthetic/kitti-urban", "--json", "--out",
                          tmp_path / "out", cwd=example, env=env, timeout=600).stdout)
    pointwise = run["metrics"]["pointwise"]
    assert pointwise["AA"] > 60, pointwise
    from dynbench.datasets.simulator.presets import PRESETS

    assert run["runtime"]["frames"] == PRESETS["kitti-urban"].default.frames and run["runtime"]["frame_mean_s"] > 0
    assert "not_applicable" not in run["metrics"]["pr_curve"]  # it wrote scores: a PR curve
