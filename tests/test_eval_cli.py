"""``dynbench eval`` end to end: the table, the JSON, and one-line errors instead of tracebacks."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from dynbench.harness.cli import build_cli
from test_metrics import grid_points, write_cloud, write_labelled_sequence, write_labels

DYNBENCH = Path(sys.executable).with_name("dynbench")


@pytest.fixture
def case(tmp_path):
    """40 points, 10 dynamic; the cleaned map drops 4 dynamic and 2 static ones."""
    xyz = grid_points(40)
    labels = np.zeros(40, np.uint8)
    labels[:10] = 1
    removed = np.zeros(40, bool)
    removed[[0, 1, 2, 3, 20, 30]] = True
    seq_dir = write_labelled_sequence(tmp_path / "seq", xyz, labels)
    cleaned = write_cloud(tmp_path / "cleaned_map.pcd", xyz[~removed])
    return seq_dir, cleaned, removed


def run_cli(*args: str):
    return CliRunner().invoke(build_cli(), ["eval", *args], catch_exceptions=False)


def test_table_shows_accuracies_and_counts(case):
    seq_dir, cleaned, _ = case
    result = run_cli(str(seq_dir), str(cleaned))
    assert result.exit_code == 0, result.output
    assert "SA  93.33  DA  40.00  AA  61.10  HA  56.00  F1  50.00   [%]" in result.output
    assert "TP 4  FP 2  TN 28  FN 6   (static 30, dynamic 10)" in result.output
    assert "not applicable: cleaned_map.pcd has no per-point 'score' column" in result.output
    assert "FN to nearest TP: 6 points" in result.output


def test_the_voxel_protocols_are_shown_and_chosen_by_name(case):
    seq_dir, cleaned, _ = case
    result = run_cli(str(seq_dir), str(cleaned))
    assert result.exit_code == 0, result.output
    # 1 m apart: every point its own voxel, so the voxel protocols count what the points do.
    assert result.output.count("PR  93.33  RR  40.00  F1  56.00   [%]") == 2
    assert "voxels: static 30 (28 preserved), dynamic 10 (6 preserved)" in result.output
    assert "not applicable: cleaned_map.pcd has no per-point labels" in result.output
    assert "static lost 2: 0 to the output's resolution" in result.output
    chosen = run_cli(str(seq_dir), str(cleaned), "--json", "--metric", "voxel_prpr", "--metric", "strict_voxel")
    payload = json.loads(chosen.output)["metrics"]
    assert list(payload) == ["voxel_prpr", "strict_voxel"]
    assert payload["voxel_prpr"]["config_id"].startswith("voxel_prpr@1:")
    refused = run_cli(str(seq_dir), str(cleaned), "--metric", "per_scan_iou")
    assert refused.exit_code == 1 and "does not apply" in refused.output


def test_json_for_scripts_with_one_metric(case):
    seq_dir, cleaned, _ = case
    result = run_cli(str(seq_dir), str(cleaned), "--json", "--metric", "pointwise")
    assert result.exit_code == 0, result.output
    payload = json.loads(result.output)
    assert list(payload["metrics"]) == ["pointwise"]
    pointwise = payload["metrics"]["pointwise"]
    assert pointwise["SA"] == pytest.approx(100 * 28 / 30, abs=1e-9) and pointwise["DA"] == pytest.approx(40.0, abs=1e-9)
    assert (pointwise["TP"], pointwise["FP"], pointwise["TN"], pointwise["FN"]) == (4, 2, 28, 6)


@pytest.mark.parametrize(
    "make_output, message",
    [
        (lambda d: write_labels(d / "labels.parquet", np.zeros(39, np.uint8)), "has 39 labels but the ground truth"),
        (lambda d: d / "nowhere.pcd", "method output does not exist"),
    ],
)
def test_bad_input_is_one_error_line_and_exit_1(case, tmp_path, make_output, message):
    seq_dir, _, _ = case
    result = CliRunner().invoke(build_cli(), ["eval", str(seq_dir), str(make_output(tmp_path))])
    assert result.exit_code == 1
    assert result.output.startswith("error: ") and message in result.output
    assert "Traceback" not in result.output and isinstance(result.exception, SystemExit)


def test_unknown_metric_and_missing_sequence_are_clear_errors(case, tmp_path):
    seq_dir, cleaned, _ = case
    result = CliRunner().invoke(build_cli(), ["eval", str(seq_dir), str(cleaned), "--metric", "nope"])
    assert result.exit_code == 1 and "unknown metric 'nope'" in result.output
    result = CliRunner().invoke(build_cli(), ["eval", str(tmp_path / "no-seq"), str(cleaned)])
    assert result.exit_code == 1 and "sequence folder does not exist" in result.output


def test_real_subprocess(case, tmp_path):
    seq_dir, cleaned, removed = case
    ok = subprocess.run([str(DYNBENCH), "eval", str(seq_dir), str(cleaned), "--json"],
                        capture_output=True, text=True, timeout=120)
    assert ok.returncode == 0, ok.stderr
    assert json.loads(ok.stdout)["metrics"]["pointwise"]["DA"] == pytest.approx(40.0, abs=1e-9)
    bad = write_cloud(tmp_path / "bad" / "cleaned_map.pcd", np.full((3, 3), np.nan, np.float32))
    failed = subprocess.run([str(DYNBENCH), "eval", str(seq_dir), str(bad)], capture_output=True, text=True, timeout=120)
    assert failed.returncode == 1
    assert failed.stderr.strip() == f"error: {bad}: has 3 points with NaN or infinite coordinates"
    assert "Traceback" not in failed.stderr
