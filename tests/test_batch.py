"""Batches on the local pool: the matrix, skipping finished keys, failures, interrupts and kills."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import duckdb
import pytest

from test_batch_support import batch_script, shell_method_spec, test_method_spec, write_tiny_sequence

from dynbench.harness.batch import plan_batch, run_batch
from dynbench.harness.evaluation import evaluate
from dynbench.harness.executors import LocalExecutor
from dynbench.harness.registry import get_registry
from dynbench.harness.results import ResultsStore

pytestmark = pytest.mark.timeout(120)


@pytest.fixture(scope="module")
def sequences(tmp_path_factory) -> list[str]:
    root = tmp_path_factory.mktemp("seqs")
    return [str(write_tiny_sequence(root / f"tiny{i}", seed=i)) for i in range(2)]


def _specs():
    registry = get_registry()
    return [registry.methods["keep_all"], registry.methods["oracle"], test_method_spec()]


def test_a_small_batch_writes_records_and_tables_and_skips_them_next_time(tmp_path, sequences):
    store = ResultsStore(tmp_path / "results")
    specs = [get_registry().methods["keep_all"], shell_method_spec()]
    summary = run_batch(plan_batch(get_registry(), store, specs, sequences[:1]), store, LocalExecutor(1))
    assert summary.ok and summary.count("ok") == 2 and len(store.key_ids()) == 2
    assert {r.state for r in plan_batch(get_registry(), store, specs, sequences[:1])} == {"skipped"}
    assert duckdb.connect().execute(
        f"select count(*) from read_parquet('{store.root}/runs.parquet') where status = 'ok'").fetchone() == (2,)


@pytest.mark.slow
def test_batch_runs_the_matrix_scores_each_run_and_skips_finished_keys(tmp_path, sequences):
    store = ResultsStore(tmp_path / "results")
    runs = plan_batch(get_registry(), store, _specs(), sequences)
    assert [(r.spec.name, r.dataset) for r in runs] == [
        (m, f"tiny{i}") for i in range(2) for m in ("keep_all", "oracle", "pytest_method")
    ]
    summary = run_batch(runs, store, LocalExecutor(2))
    assert summary.ok and summary.count("ok") == 6
    records = {(r["key"]["method"], r["key"]["dataset"]): r for r in store.records()}
    assert len(records) == 6
    for i, seq in enumerate(sequences):
        keep_all = records[("keep_all", f"tiny{i}")]["metrics"]["pointwise"]
        oracle = records[("oracle", f"tiny{i}")]["metrics"]["pointwise"]
        assert (keep_all["SA"], keep_all["DA"], keep_all["TP"]) == (100.0, 0.0, 0)
        assert (oracle["SA"], oracle["DA"], oracle["FP"] + oracle["FN"]) == (100.0, 100.0, 0)
        # The stored scores are exactly what scoring the stored output again gives.
        mine = records[("pytest_method", f"tiny{i}")]
        run_dir = store.root / Path(mine["log_path"]).parent
        again = evaluate(seq, run_dir / "labels.parquet")["pointwise"]
        assert mine["metrics"]["pointwise"] == again
        assert 0 < again["TP"] and 0 < again["FP"]
        assert mine["runtime"]["wall_s"] >= 0.0 and mine["runtime"]["max_rss_bytes"] > 0
        assert mine["parameters"] == {"sleep_s": 0.0, "fail": False}
        assert mine["inputs"]["files"] >= 4 and len(mine["inputs"]["scans_sha256"]) == 64
        assert mine["schema"] == "dynbench.run" and mine["schema_version"] == 1
        assert (store.root / mine["log_path"]).read_text().startswith("labelled")

    again = plan_batch(get_registry(), store, _specs(), sequences)
    assert {r.state for r in again} == {"skipped"}
    forced = plan_batch(get_registry(), store, _specs()[:1], sequences[:1], rerun=True)
    assert run_batch(forced, store, LocalExecutor(1), rerun=True).count("ok") == 1
    assert len(store.key_ids()) == 6

    con = duckdb.connect()
    rows = con.execute(
        f"select method, dataset, status, SA, DA, TP from read_parquet('{store.root}/runs.parquet') "
        "order by dataset, method").fetchall()
    assert len(rows) == 6 and rows[0][:3] == ("keep_all", "tiny0", "ok") and rows[0][3] == 100.0
    value = con.execute(
        f"select value from read_parquet('{store.root}/metrics.parquet') "
        "where method = 'oracle' and dataset = 'tiny1' and metric = 'pointwise' and name = 'DA'").fetchone()
    assert value == (100.0,)


def test_a_changed_parameter_or_input_is_a_new_key(tmp_path, sequences):
    store = ResultsStore(tmp_path / "results")
    base = plan_batch(get_registry(), store, [test_method_spec()], sequences[:1])[0].key
    slow = plan_batch(get_registry(), store, [test_method_spec(sleep_s=0.1)], sequences[:1])[0].key
    newer = plan_batch(get_registry(), store, [test_method_spec(version="2")], sequences[:1])[0].key
    other = write_tiny_sequence(tmp_path / "tiny0", seed=5)  # same folder name, other content
    moved = plan_batch(get_registry(), store, [test_method_spec()], [str(other)])[0].key
    assert base.dataset == moved.dataset == "tiny0"
    assert len({base.id, slow.id, newer.id, moved.id}) == 4
    assert base.params_hash != slow.params_hash and base.input_hash != moved.input_hash


def test_a_failing_method_is_a_failed_record_with_its_log(tmp_path, sequences):
    store = ResultsStore(tmp_path / "results")
    runs = plan_batch(get_registry(), store, [test_method_spec(fail=True)], sequences[:1])
    summary = run_batch(runs, store, LocalExecutor(1))
    assert not summary.ok and summary.count("failed") == 1
    (record,) = store.records()
    assert record["status"] == "failed" and "status 3" in record["reason"]
    assert "failing on purpose" in record["log_tail"] and record["metrics"] is None
    assert plan_batch(get_registry(), store, [test_method_spec(fail=True)], sequences[:1])[0].state == "skipped"


def _wait_for_records(store: Path, count: int, proc: subprocess.Popen, timeout_s: float = 60) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if len(list((store / "records").glob("*.json"))) >= count:
            return
        assert proc.poll() is None, proc.stderr.read()
        time.sleep(0.05)
    raise AssertionError("the batch wrote no records in time")


def _methods_alive(marker: str) -> list[int]:
    alive = []
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                cmdline = Path(f"/proc/{entry}/cmdline").read_bytes().replace(b"\0", b" ").decode()
            except OSError:
                continue
            if marker in cmdline:
                alive.append(int(entry))
    return alive


@pytest.mark.slow
@pytest.mark.parametrize("how", [signal.SIGINT, signal.SIGKILL], ids=["sigint", "sigkill"])
def test_a_killed_batch_resumes_with_exactly_one_record_per_key(tmp_path, sequences, how):
    store_dir = tmp_path / "results"
    sleep = 0.61 if how == signal.SIGINT else 0.62  # tells this test's method processes apart
    script = batch_script(tmp_path / "batch.py", store_dir, sequences, methods=3, sleep=sleep)
    proc = subprocess.Popen([sys.executable, str(script)], stderr=subprocess.PIPE, text=True)
    try:
        _wait_for_records(store_dir, 2, proc)
        proc.send_signal(how)
        code = proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert code == (130 if how == signal.SIGINT else -signal.SIGKILL)
    time.sleep(1.2)  # the orphaned pool worker notices its parent is gone within 0.5 s
    assert _methods_alive(f"sleep {sleep} &&") == []

    store = ResultsStore(store_dir)
    finished = store.key_ids()
    assert 2 <= len(finished) < 6
    for path in (store_dir / "records").iterdir():  # no partial or temporary record
        assert path.suffix == ".json" and not path.name.startswith(".")
        assert json.loads(path.read_text())["status"] == "ok"

    runs = plan_batch(get_registry(), store, [shell_method_spec(f"m{i}", sleep_s=sleep) for i in range(3)], sequences)
    assert sum(r.state == "skipped" for r in runs) == len(finished)
    summary = run_batch(runs, store, LocalExecutor(2))
    assert summary.ok and summary.count("ok") == 6 - len(finished)
    keys = [r.key.id for r in runs]
    assert sorted(store.key_ids()) == sorted(keys) and len(set(keys)) == 6
    assert list((store_dir / "tmp").iterdir()) == []
    table = duckdb.connect().execute(
        f"select count(*), count(distinct key_id) from read_parquet('{store_dir}/runs.parquet')").fetchone()
    assert table == (6, 6)


def _short_labels_spec():
    """A method that exits 0 but writes one label fewer than there are input points."""
    from dynbench.harness.methods import MethodSpec

    script = ('n=$(cat "$0"/pcd/*.pcd | grep -a "^POINTS" | awk \'{s += $2} END {print s - 1}\'); '
              'head -c "$n" /dev/zero > "$2"/labels.bin')
    return MethodSpec(name="pytest_short_labels", version="1", description="test method: one label short",
                      command=("sh", "-c", script, "{seq}", "{params}", "{out}"), output="labels", timeout_s=60)


def test_an_invalid_output_fails_the_batch_and_its_summary(tmp_path, sequences):
    store = ResultsStore(tmp_path / "results")
    specs = [_short_labels_spec(), get_registry().methods["keep_all"]]
    summary = run_batch(plan_batch(get_registry(), store, specs, sequences[:1]), store, LocalExecutor(1))
    bad = next(r for r in summary.runs if r.spec.name == "pytest_short_labels")
    assert bad.state == "invalid" and "179 bytes (labels) for 180 input points" in bad.reason, bad.reason
    assert not summary.ok and summary.problems == [bad]
    assert summary.as_dict()["counts"]["invalid"] == 1 and summary.as_dict()["counts"]["ok"] == 1
    # Next time the run is skipped, but its stored result still fails the batch.
    again = run_batch(plan_batch(get_registry(), store, specs, sequences[:1]), store, LocalExecutor(1))
    assert {r.state for r in again.runs} == {"skipped"} and not again.ok
    assert [r.outcome for r in again.problems] == ["invalid"]


#: A method valid on `dynbench register`'s trial sequence (~40 k points) that writes one label short
#: on the small test sequences: garbage that only some inputs bring out.
SHORT_ON_SMALL_INPUTS = """
import sys
from pathlib import Path
import pyarrow.parquet as pq
seq, out = Path(sys.argv[1]), Path(sys.argv[3])
n = pq.read_metadata(seq / "frames.parquet").num_rows
(out / "labels.bin").write_bytes(bytes(n - 1 if n < 1000 else n))
"""


def test_bench_exits_1_and_names_the_invalid_run(tmp_path, sequences):
    (tmp_path / "short.py").write_text(SHORT_ON_SMALL_INPUTS)
    manifest = tmp_path / "short.toml"
    manifest.write_text('name = "shortlabels"\nversion = "1"\nmode = "online"\noutput = "labels"\ninput = "parquet"\n'
                        'command = ["{python}", "{here}/short.py", "{seq}", "{params}", "{out}"]\n')
    env = {**os.environ, "DYNBENCH_HOME": str(tmp_path / "home"), "DYNBENCH_DISABLE_PLUGIN_AUTOLOAD": "1"}
    cli = str(Path(sys.executable).with_name("dynbench"))
    reg = subprocess.run([cli, "register", str(manifest)], env=env, capture_output=True, text=True, timeout=300)
    assert reg.returncode == 0, reg.stdout + reg.stderr
    done = subprocess.run([cli, "bench", "--methods", "shortlabels,keep_all", "--datasets", sequences[0],
                           "--results", str(tmp_path / "results"), "--quiet"],
                          env=env, capture_output=True, text=True, timeout=120)
    assert done.returncode == 1, done.stdout + done.stderr
    assert "1 invalid" in done.stdout and "invalid: shortlabels on" in done.stdout, done.stdout
    assert "1 of 2 runs did not end ok" in done.stdout


@pytest.mark.parametrize("option", ["--methods", "--datasets"])
def test_a_names_option_that_names_nothing_is_refused_not_taken_as_all(tmp_path, option):
    cli = str(Path(sys.executable).with_name("dynbench"))
    done = subprocess.run([cli, "bench", option, ",", "--results", str(tmp_path / "results")],
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 1 and f"{option} ',' names nothing" in done.stderr, done.stderr
    assert not (tmp_path / "results" / "records").exists() or not any((tmp_path / "results" / "records").iterdir())


def test_a_record_names_the_commit_the_package_was_built_from(tmp_path, sequences):
    from dynbench.harness.batch import build_info

    root = Path(__file__).resolve().parents[1]
    if not (root / ".git").exists():
        pytest.skip("not a git checkout")
    store = ResultsStore(tmp_path / "results")
    run_batch(plan_batch(get_registry(), store, [get_registry().methods["keep_all"]], sequences[:1]), store,
              LocalExecutor(1))
    [record] = store.records()
    commit = record["environment"]["dynbench_commit"]
    assert commit == build_info()["commit"] and len(commit) == 40, record["environment"]
    assert isinstance(record["environment"]["dynbench_commit_dirty"], bool)
    known = subprocess.run(["git", "cat-file", "-e", f"{commit}^{{commit}}"], cwd=root, capture_output=True)
    assert known.returncode == 0, f"{commit} is not a commit of this checkout"
