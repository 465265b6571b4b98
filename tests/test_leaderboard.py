"""The leaderboard page from a fixed small results store (golden markdown), its figures, and the CLI."""

from __future__ import annotations

import io
import sys
from pathlib import Path

import numpy as np

from test_batch_support import write_tiny_sequence

from dynbench.harness.results import ResultsStore, RunKey
from dynbench.leaderboard.report import render_markdown, write_leaderboard

DYNBENCH = Path(sys.executable).with_name("dynbench")

#: (method, offline, ranked, dataset, SA, DA, AA, frame mean, std, params, peak MiB, status)
FIXTURE = (
    ("alpha", True, True, "sim/a", 99.5, 40.25, 63.29, 0.132, 0.006, 6, 30, "ok"),
    ("alpha", True, True, "sim/b", 97.0, 60.0, 76.29, 0.2, 0.01, 6, 31, "ok"),
    ("beta", False, True, "sim/a", 90.0, 95.5, 92.71, 2.5, 0.9, 5, 400, "ok"),
    ("beta", False, True, "sim/b", 0.0, 0.0, 0.0, None, None, 5, None, "failed"),
    ("base", False, False, "sim/a", 100.0, 0.0, 0.0, 0.0001, 0.0, 0, 16, "ok"),
    ("base", False, False, "sim/b", 100.0, 0.0, 0.0, 0.0001, 0.0, 0, 16, "ok"),
)


def fixture_store(root: Path, seq_dir: Path | None = None) -> ResultsStore:
    store = ResultsStore(root)
    for i, (method, offline, ranked, dataset, sa, da, aa, mean, std, params, mib, status) in enumerate(FIXTURE):
        key = RunKey(method, "1", "p" * 12, dataset, dataset.split("/")[1], "0" * 16, ("pointwise@1:x",))
        ok = status == "ok"
        error = {"count": 10, "histogram": {"bin_edges_m": [0.0, 0.1, 0.2, 0.3], "counts": [2 + i, 5, 2], "overflow": 1},
                 "percentiles": {"p10": 0.05, "p50": 0.12, "p90": 0.25}}
        store.write_record({
            "schema": "dynbench.run", "schema_version": 1, "key_id": key.id, "key": key.as_dict(),
            "status": status, "reason": "" if ok else "exited with status 3",
            "method": {"name": method, "version": "1", "offline": offline, "ranked": ranked,
                       "tunable_parameters": params},
            "dataset": {"name": dataset, "sequence": key.sequence, "path": str(seq_dir or "/nonexistent")},
            "metrics": {"pointwise": {"SA": sa, "DA": da, "AA": aa}, "error_distance": {"fn_to_tp": error}}
            if ok else None,
            "runtime": {"frames": 3, "frame_mean_s": mean, "frame_std_s": std, "wall_s": 1.0, "cpu_s": 1.0,
                        "max_rss_bytes": None if mib is None else mib * 2**20},
            "machine": {"cpu_model": "Test CPU", "cpu_count": 2, "memory_bytes": 8 * 2**30, "os": "Linux"},
            "environment": {"dynbench_version": "0.1.0"},
            "finished_at": f"2026-01-01T00:00:{i:02d}+00:00",
        })
    return store


def test_the_page_of_a_fixed_store_is_the_golden_page(tmp_path):
    text = render_markdown(fixture_store(tmp_path / "store"), datasets=["sim/a", "sim/b"])
    assert text == GOLDEN_TEXT


def test_rerunning_a_pair_shows_the_newest_record(tmp_path):
    store = fixture_store(tmp_path / "store")
    key = RunKey("alpha", "2", "q" * 12, "sim/a", "a", "0" * 16, ("pointwise@1:x",))
    record = store.get(store.key_ids()[0])
    newer = {**store.records()[0], "key_id": key.id, "key": key.as_dict(), "finished_at": "2026-02-01T00:00:00+00:00",
             "metrics": {"pointwise": {"SA": 11.0, "DA": 22.0, "AA": 15.56}}}
    newer["method"] = {**newer["method"], "name": "alpha", "offline": True, "ranked": True}
    store.write_record(newer)
    assert record is not None
    assert "| alpha* | 11.00 | 22.00 | 15.56 |" in render_markdown(store, datasets=["sim/a"])


def test_the_figures_are_written_and_linked_from_the_store_alone(tmp_path):
    import shutil

    from dynbench.datasets.io import read_ground_truth
    from dynbench.harness.evaluation import EvalInputs, MethodOutput, outcome_arrays

    seq = write_tiny_sequence(tmp_path / "tiny", seed=3)
    store = fixture_store(tmp_path / "store", seq)
    xyz, labels = read_ground_truth(seq)
    inputs = EvalInputs(seq, seq / "gt_cloud.pcd", xyz, labels, MethodOutput(seq, "labels", labels=labels))
    for record in store.records():
        run_dir = store.run_dir(RunKey.from_dict(record["key"]))
        run_dir.mkdir(parents=True, exist_ok=True)
        buffer = io.BytesIO()
        predicted = labels.astype(bool) if record["key"]["method"] == "beta" else np.zeros(len(labels), bool)
        np.savez_compressed(buffer, **outcome_arrays(inputs, predicted))
        (run_dir / "predicted_dynamic.npz").write_bytes(buffer.getvalue())
    shutil.rmtree(seq)  # the maps come from what the runs stored, not from the ground truth
    out = tmp_path / "site" / "LEADERBOARD.md"
    text = write_leaderboard(store, out, datasets=["sim/a", "sim/b"])
    for name in ("error_distance_sim_a", "error_distance_sim_b", "bev_sim_a", "bev_sim_b"):
        png = out.parent / "plots" / f"{name}.png"
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 5000
        assert f"plots/{name}.png" in text
    assert out.read_text() == text


def test_the_stored_outcome_is_every_point_s_class_and_a_raster_of_them(tmp_path):
    from dynbench.harness.evaluation import EvalInputs, MethodOutput, outcome_arrays

    rng = np.random.default_rng(4)
    xyz = (rng.random((5000, 3)) * [60, 20, 3]).astype(np.float32)
    labels = (rng.random(5000) < 0.2).astype(np.uint8)
    predicted = rng.random(5000) < 0.3
    inputs = EvalInputs(tmp_path, tmp_path, xyz, labels, MethodOutput(tmp_path, "labels", labels=labels))
    arrays = outcome_arrays(inputs, predicted)
    n = int(arrays["n"])
    assert (np.unpackbits(arrays["packed"], count=n).astype(bool) == predicted).all()
    assert (np.unpackbits(arrays["truth_packed"], count=n) == labels).all()
    x0, y0, x1, y1 = arrays["raster_box"]
    inside = (xyz[:, 0] >= x0) & (xyz[:, 0] < x1) & (xyz[:, 1] >= y0) & (xyz[:, 1] < y1)
    dynamic = labels == 1
    for index, mask in enumerate((~dynamic & ~predicted, ~dynamic & predicted, dynamic & ~predicted, dynamic & predicted)):
        assert arrays["raster"][index].sum() == np.count_nonzero(mask & inside)
    assert max(arrays["raster"].shape[1:]) == 400 and 0.95 < inside.mean() < 0.99


def _cli(args: list[str]):
    from click.testing import CliRunner

    from dynbench.harness.cli import build_cli

    return CliRunner().invoke(build_cli(), args, catch_exceptions=False)


def test_the_cli_renders_a_store_and_prints_table_one(tmp_path):
    fixture_store(tmp_path / "store")
    out = tmp_path / "LB.md"
    result = _cli(["leaderboard", str(tmp_path / "store"), "--out", str(out), "--no-plots",
                   "--datasets", "sim/b,sim/a"])
    assert result.exit_code == 0, result.output
    lines = result.stdout.splitlines()
    assert lines[0] == "| Methods | sim/b SA ↑ | sim/b DA ↑ | sim/b AA ↑ | sim/a SA ↑ | sim/a DA ↑ | sim/a AA ↑ |"
    assert "| alpha* | **97.00** | **60.00** | **76.29** | **99.50** | 40.25 | 63.29 |" in lines
    assert (tmp_path / "store" / "runs.parquet").is_file() and out.is_file()


def _with_protocols(store: ResultsStore) -> ResultsStore:
    """The fixture's records, each finished run also scored in the voxel protocols."""
    for record in store.records():
        if record["status"] != "ok":
            continue
        sa = record["metrics"]["pointwise"]["SA"]
        record["metrics"]["pointwise"].update(HA=50.0, F1=25.0)
        record["metrics"]["voxel_prpr"] = {"PR": sa - 1, "RR": 70.0, "F1": 80.0}
        record["metrics"]["strict_voxel"] = {"PR": sa - 2, "RR": 71.0, "F1": 81.0}
        record["metrics"]["resolution_loss"] = {"SA_without_resolution_loss": sa + 0.25}
        store.write_record(record)  # replaces the key's record
    return store


def test_the_protocol_table_lists_the_reference_methods_in_every_protocol(tmp_path):
    plain = render_markdown(fixture_store(tmp_path / "plain"), datasets=["sim/a", "sim/b"])
    assert "Protocol comparison" not in plain  # records without the voxel protocols: the page as before
    page = render_markdown(_with_protocols(fixture_store(tmp_path / "store")), datasets=["sim/a", "sim/b"])
    assert page.index("## Table II") < page.index("## Protocol comparison") < page.index("## Figures")
    assert page.split("## Protocol comparison")[0] == plain.split("## Figures")[0]  # the tables above unchanged
    assert "| alpha* | sim/a | 99.50 | 40.25 | 63.29 | 50.00 | 25.00 | 98.50 | 70.00 | 80.00 | 97.50 | 71.00 | 81.00 | 99.75 |" in page
    protocol = page.split("## Protocol comparison")[1].split("## Figures")[0]
    assert "| beta | sim/a |" in protocol and "| beta | sim/b |" not in protocol  # the failed run has no row
    assert "| base |" not in protocol  # sanity baselines are not compared


def test_metric_chooses_what_table_one_shows(tmp_path):
    _with_protocols(fixture_store(tmp_path / "store"))
    out = tmp_path / "LB.md"
    result = _cli(["leaderboard", str(tmp_path / "store"), "--out", str(out), "--no-plots",
                   "--datasets", "sim/a", "--metric", "voxel_prpr", "--metric", "strict_voxel"])
    assert result.exit_code == 0, result.output
    lines = result.stdout.splitlines()
    assert lines[0] == "| Methods | sim/a PR ↑ | sim/a RR ↑ | sim/a F1 ↑ |"
    assert "| alpha* | **98.50** | **70.00** | **80.00** |" in lines and "| beta | 89.00 | **70.00** | **80.00** |" in lines
    page = out.read_text()
    assert "## Table I: SA / DA / AA per dataset" in page  # the point-wise Table I stays first
    assert "## Table I, voxel_prpr: PR / RR / F1 per dataset" in page
    assert "## Table I, strict_voxel: PR / RR / F1 per dataset" in page
    unknown = _cli(["leaderboard", str(tmp_path / "store"), "--out", str(out), "--metric", "nonsense"])
    assert unknown.exit_code == 1 and "unknown metric 'nonsense'" in unknown.output


def test_a_folder_that_is_not_a_store_is_an_error(tmp_path):
    result = _cli(["leaderboard", str(tmp_path)])
    assert result.exit_code == 1 and "STORE.json" in result.output


#: Reviewed by hand: bold = best ranked value per column, the failed run a dash and listed,
#: the baseline apart, the reported tables last and labelled.
GOLDEN_TEXT = """# dynbench leaderboard

Measured by dynbench 0.1.0: 6 runs, 3 methods x 2 datasets (the newest record of each pair in the results store). Point-wise scores in % ([docs/metrics.md](../docs/metrics.md)): SA static accuracy, DA dynamic accuracy, AA = sqrt(SA x DA); best of each column in **bold**; `*` marks offline methods (they need the whole raw map first). Sanity baselines are listed apart and never ranked.

## Table I: SA / DA / AA per dataset

| Methods | sim/a SA ↑ | sim/a DA ↑ | sim/a AA ↑ | sim/b SA ↑ | sim/b DA ↑ | sim/b AA ↑ |
|---|---:|---:|---:|---:|---:|---:|
| alpha* | **99.50** | 40.25 | 63.29 | **97.00** | **60.00** | **76.29** |
| beta | 90.00 | **95.50** | **92.71** | – | – | – |

### Sanity baselines (unranked)

| Methods | sim/a SA ↑ | sim/a DA ↑ | sim/a AA ↑ | sim/b SA ↑ | sim/b DA ↑ | sim/b AA ↑ |
|---|---:|---:|---:|---:|---:|---:|
| _base (sanity, unranked)_ | 100.00 | 0.00 | 0.00 | 100.00 | 0.00 | 0.00 |

## Table II: runtime on sim/a

Runtime per frame is the method's own (it reports each frame's time), mean ± std over the frames; # Parameters counts the tunable ones; peak memory is the method process's maximum resident set.

| Methods | Runtime/frame [s] | # Parameters | Peak memory [MiB] |
|---|---:|---:|---:|
| alpha* | **0.132 ± 0.006** | 6 | **30** |
| beta | 2.500 ± 0.900 | **5** | 400 |
| _base (sanity, unranked)_ | 0.000 ± 0.000 | 0 | 16 |

## Failed runs

| Method | Dataset | Status | Reason |
|---|---|---|---|
| beta | sim/b | failed | exited with status 3 |

## Figures

Where the missed dynamic points are (the seed paper's Fig. 5): the distance from each false negative to the nearest true positive, per method.

- [sim/a](plots/error_distance_sim_a.png)
- [sim/b](plots/error_distance_sim_b.png)

Bird's-eye views of each method's cleaned map: kept static grey, ghosts kept (FN) red, dynamic removed (TP) green, static removed (FP) blue.

![sim/a](plots/bev_sim_a.png)

![sim/b](plots/bev_sim_b.png)

## Reported in the seed paper (not measured by dynbench)

Copied from Zhang et al., *A Dynamic Points Removal Benchmark in Point Cloud Maps*, ITSC 2023, Tables I and II: the real KITTI, Argoverse 2.0 and semi-indoor sequences on the authors' machine. These figures are **reported, not reproduced**: they are not comparable with the simulated rows above and are never mixed with them.

| Methods | KITTI sequence 00 SA ↑ | KITTI sequence 00 DA ↑ | KITTI sequence 00 AA ↑ | KITTI sequence 05 SA ↑ | KITTI sequence 05 DA ↑ | KITTI sequence 05 AA ↑ | AV2.0 big city SA ↑ | AV2.0 big city DA ↑ | AV2.0 big city AA ↑ | Semi-indoor SA ↑ | Semi-indoor DA ↑ | Semi-indoor AA ↑ |
|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|
| Removert* | **99.44** | 41.53 | 64.26 | **99.42** | 22.28 | 47.06 | **98.97** | 31.16 | 55.53 | **99.96** | 12.15 | 34.85 |
| ERASOR* | 66.70 | 98.54 | 81.07 | 69.40 | 99.06 | 82.92 | 79.15 | **98.93** | **88.49** | 94.90 | 66.26 | 79.30 |
| Octomap | 68.05 | **99.69** | 82.37 | 66.28 | **99.24** | 81.10 | 69.04 | 97.50 | 82.04 | 88.97 | **82.18** | **85.51** |
| Octomap w G | 85.92 | 98.88 | 92.17 | 86.15 | 98.46 | 92.10 | 77.96 | 87.03 | 82.37 | 94.95 | 73.95 | 83.80 |
| Octomap w GF | 93.06 | 98.67 | **95.83** | 93.54 | 92.48 | **93.01** | 81.51 | 83.56 | 82.53 | 96.79 | 73.50 | 84.34 |

| Methods | Runtime/frame [s] (KITTI sequence 01) | # Parameters |
|---|---:|---:|
| Removert* | **0.132 ± 0.006** | 6 |
| ERASOR* | 0.718 ± 0.039 | 18 |
| Octomap | 2.985 ± 0.961 | **5** |
| Octomap w G | 3.054 ± 0.966 | 8 |
| Octomap w GF | 2.147 ± 0.468 | 10 |

## Machine

- Test CPU, 2 logical CPUs, 8 GiB, Linux
"""
