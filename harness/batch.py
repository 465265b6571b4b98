"""A batch: the matrix of methods x datasets, planned against a results store and executed.

:func:`plan_batch` resolves every (method, dataset) pair into a :class:`RunKey` (method version,
parameter hash, input content hash, metric configs) and marks the keys the store already holds.
:func:`run_batch` claims each remaining key (a file lock, so a concurrent batch on the same store
skips it), submits it to an executor, and writes each record as it comes back. An interrupt
(SIGINT) stops the workers and the methods they run; finished records are kept, the rest is run
by the next batch. Nothing is written for a run that did not finish.
"""

from __future__ import annotations

import platform
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterable, Sequence

import dynbench
from dynbench.adapters.run import LOG_FILE, method_build_id
from dynbench.harness.atomic import atomic_write_bytes
from dynbench.harness.errors import InputError
from dynbench.harness.executors import RunTask, now_iso, spec_to_dict
from dynbench.harness.methods import MethodSpec
from dynbench.harness.results.keys import RunKey, hash_inputs, params_hash
from dynbench.harness.results.store import PREDICTED_FILE, RECORD_SCHEMA, SCHEMA_VERSION, ResultsStore
from dynbench.harness.status import ALL_STATES, METHOD_STATES, PROBLEM_STATES, RunState

#: States in which this batch executed the run and wrote its record.
FINISHED_STATES = METHOD_STATES


@dataclass
class PlannedRun:
    key: RunKey
    spec: MethodSpec
    dataset: str
    seq_dir: Path
    parameters: dict[str, Any]
    preset: str | None
    inputs: dict[str, Any]
    state: RunState = RunState.PENDING
    reason: str = ""
    record: dict[str, Any] | None = None

    @property
    def label(self) -> str:
        return f"{self.spec.name} on {self.dataset}"

    @property
    def outcome(self) -> RunState:
        """How the run ended: its state, or for a skipped run the status of the stored record."""
        if self.state == RunState.SKIPPED and self.record is not None:
            return RunState(self.record.get("status", RunState.FAILED))
        return RunState(self.state)

    @property
    def is_problem(self) -> bool:
        """Not ok, and not left to another batch: what makes a batch fail."""
        return self.outcome in PROBLEM_STATES or self.outcome in (RunState.PENDING, RunState.CANCELLED)


@dataclass
class BatchSummary:
    runs: list[PlannedRun]
    wall_s: float
    executor: str
    interrupted: bool = False
    compact_s: float = 0.0
    counts: dict[str, int] = field(default_factory=dict)

    def count(self, *states: str) -> int:
        return sum(1 for r in self.runs if r.state in states)

    @property
    def problems(self) -> list[PlannedRun]:
        """Runs that did not end ok: failed, timed out, invalid, lost, cancelled, never run, or
        skipped because the store holds a record of one of those."""
        return [r for r in self.runs if r.is_problem]

    @property
    def ok(self) -> bool:
        return not self.interrupted and not self.problems

    def overhead(self) -> dict[str, float]:
        """The harness's own share of this batch: wall time not spent inside a method process.

        With N slots the methods could use N x wall; the harness's share is what of that the
        methods did not use, divided by it. ``eval_share`` is the scoring part of it.
        """
        executed = [r.record for r in self.runs if r.record is not None and r.state in FINISHED_STATES]
        method_s = sum((rec.get("runtime") or {}).get("wall_s") or 0.0 for rec in executed)
        eval_s = sum((rec.get("harness") or {}).get("eval_s") or 0.0 for rec in executed)
        slots = max(1, self.counts.get("slots", 1))
        capacity = self.wall_s * min(slots, max(1, len(executed)))
        return {
            "batch_wall_s": self.wall_s,
            "method_wall_s": method_s,
            "eval_s": eval_s,
            "overhead_share": 0.0 if capacity <= 0 else max(0.0, 1.0 - method_s / capacity),
            "eval_share": 0.0 if capacity <= 0 else eval_s / capacity,
        }

    def as_dict(self) -> dict[str, Any]:
        rows = []
        for run in self.runs:
            pointwise = ((run.record or {}).get("metrics") or {}).get("pointwise") or {}
            runtime = (run.record or {}).get("runtime") or {}
            rows.append({
                "method": run.spec.name, "dataset": run.dataset, "key_id": run.key.id, "state": run.state,
                "reason": run.reason, "SA": pointwise.get("SA"), "DA": pointwise.get("DA"),
                "AA": pointwise.get("AA"), "wall_s": runtime.get("wall_s"),
            })
        return {
            "executor": self.executor,
            "interrupted": self.interrupted,
            "wall_s": self.wall_s,
            "counts": {s.value: self.count(s) for s in ALL_STATES},
            "problems": len(self.problems),
            "overhead": self.overhead(),
            "runs": rows,
        }


def build_info() -> dict[str, Any]:
    """The commit the installed package was built from (``build_info.json``, written by the CMake
    build), ``{"commit": None, ...}`` when it was not built from a git checkout."""
    import json

    path = Path(dynbench.__file__).with_name("build_info.json")
    try:
        info = json.loads(path.read_text())
    except (OSError, ValueError):
        return {"commit": None, "dirty": None}
    return {"commit": info.get("commit") or None, "dirty": info.get("dirty") if info.get("commit") else None}


def environment() -> dict[str, Any]:
    from dynbench.harness.registry import get_registry

    plugins = [
        {"name": p.name, "version": p.version, "builtin": p.builtin, "distribution": p.distribution}
        for p in get_registry().host.plugins()
    ]
    build = build_info()
    return {
        "dynbench_version": dynbench.__version__,
        "dynbench_commit": build["commit"],
        "dynbench_commit_dirty": build["dirty"],
        "python": platform.python_version(),
        "platform": platform.platform(),
        "plugins": plugins,
        "argv": list(sys.argv),
    }


def split_names(values: Iterable[str] | None, option: str = "--methods") -> list[str]:
    """Comma-separated or repeated names, in order, each once. No values: ``[]`` (the caller's
    default, "all"); values that name nothing (``--methods ","``) are an error, never "all"."""
    values = list(values or ())
    names: list[str] = []
    for value in values:
        names.extend(n.strip() for n in value.split(",") if n.strip())
    if values and not names:
        raise InputError(f"{option} {' '.join(map(repr, values))} names nothing; leave it out to take all")
    return list(dict.fromkeys(names))


def plan_batch(
    registry,
    store: ResultsStore,
    methods: Iterable[str | MethodSpec] | None = None,
    datasets: Iterable[str] | None = None,
    *,
    preset: str | None = None,
    rerun: bool = False,
    on_dataset: Callable[[str, Path], None] | None = None,
) -> list[PlannedRun]:
    """Every (method, dataset) run of the matrix, in dataset-major order; defaults: all registered.

    A method without the named ``preset`` runs with its defaults (the key's parameter hash says
    which). Registered datasets are located (generated on first use) here, on this machine.
    """
    from dynbench.harness.sequences import resolve_sequence

    specs: list[MethodSpec] = []
    methods = None if methods is None else list(methods)
    names = split_names([m for m in methods or () if not isinstance(m, MethodSpec)], "--methods")
    for item in methods or ():
        if isinstance(item, MethodSpec):
            specs.append(item)
    specs.extend(registry.methods[name] for name in names)
    if not methods:
        specs = list(registry.methods)
    dataset_names = split_names(datasets, "--datasets") or [d.name for d in registry.datasets]
    metric_configs = tuple(sorted(m.config_id for m in registry.metrics))

    runs: list[PlannedRun] = []
    for dataset in dataset_names:
        name, seq_dir = resolve_sequence(registry, dataset)
        seq_dir = Path(seq_dir).resolve()
        if on_dataset is not None:
            on_dataset(name, seq_dir)
        inputs = hash_inputs(seq_dir)
        for spec in specs:
            used_preset = preset if preset is not None and preset in spec.presets else None
            parameters = spec.resolve_parameters(None, used_preset)
            key = RunKey(
                method=spec.name,
                method_version=_method_version(spec),
                params_hash=params_hash(parameters),
                dataset=name,
                sequence=seq_dir.name,
                input_hash=inputs["input_hash"],
                metric_configs=metric_configs,
            )
            run = PlannedRun(key, spec, name, seq_dir, parameters, used_preset, inputs)
            if not rerun and store.has(key):
                run.state, run.record = RunState.SKIPPED, store.get(key)
            runs.append(run)
    return runs


def _method_version(spec) -> str:
    """The declared version plus the build id of what the command runs, when there is one."""
    build = method_build_id(spec)
    return f"{spec.version}+{build}" if build else spec.version


def build_record(run: PlannedRun, result: dict[str, Any], executor_kind: str, env: dict[str, Any],
                 log_path: str) -> dict[str, Any]:
    spec = run.spec
    worker = result.get("worker") or {}
    return {
        "schema": RECORD_SCHEMA,
        "schema_version": SCHEMA_VERSION,
        "key_id": run.key.id,
        "key": run.key.as_dict(),
        "status": result["status"],
        "reason": result.get("reason", ""),
        "method": {
            "name": spec.name,
            "version": spec.version,
            "source": spec.source,
            "offline": spec.offline,
            "ranked": spec.ranked,
            "output": spec.output,
            "tunable_parameters": spec.tunable_parameter_count,
        },
        "parameters": result.get("parameters", run.parameters),
        "preset": run.preset,
        "dataset": {"name": run.dataset, "sequence": run.seq_dir.name, "path": str(run.seq_dir)},
        "inputs": run.inputs,
        "metrics": result.get("metrics"),
        "runtime": result.get("runtime"),
        "harness": {
            "eval_s": result.get("eval_s"),
            "task_s": result.get("task_s"),
        },
        "executor": {"kind": executor_kind, "worker": worker.get("host"), "pid": worker.get("pid")},
        "machine": worker.get("machine"),
        "environment": {**env, "worker_dynbench_version": worker.get("dynbench_version")},
        "log_path": log_path,
        "log_tail": result.get("log_tail", "") if result["status"] != RunState.OK else "",
        "started_at": result.get("started_at"),
        "finished_at": result.get("finished_at"),
    }


class Progress:
    """Runs done / running / failed, elapsed and ETA on stderr; one line per finished run."""

    def __init__(self, total: int, slots: int, stream=None, quiet: bool = False) -> None:
        self.total, self.slots = total, max(1, slots)
        self.stream = stream if stream is not None else sys.stderr
        self.quiet = quiet
        self.started = time.perf_counter()
        self.done = self.failed = 0
        self.tty = hasattr(self.stream, "isatty") and self.stream.isatty()

    @staticmethod
    def _clock(seconds: float) -> str:
        seconds = int(round(seconds))
        return f"{seconds // 3600}:{seconds // 60 % 60:02d}:{seconds % 60:02d}"

    def status(self) -> str:
        elapsed = time.perf_counter() - self.started
        finished = self.done + self.failed
        remaining = self.total - finished
        running = min(self.slots, remaining)
        eta = "--:--:--" if finished == 0 else self._clock(elapsed / finished * remaining)
        return (f"done {self.done}/{self.total} · running {running} · failed {self.failed} · "
                f"elapsed {self._clock(elapsed)} · ETA {eta}")

    def message(self, text: str) -> None:
        if not self.quiet:
            self._clear()
            print(text, file=self.stream, flush=True)

    def finished(self, run: PlannedRun) -> None:
        if run.state == RunState.OK:
            self.done += 1
        else:
            self.failed += 1
        if self.quiet:
            return
        pointwise = ((run.record or {}).get("metrics") or {}).get("pointwise") or {}
        wall = ((run.record or {}).get("runtime") or {}).get("wall_s")
        detail = run.reason if run.state != RunState.OK else " ".join(
            f"{k} {_num(pointwise.get(k))}" for k in ("SA", "DA", "AA"))
        timing = f" ({wall:.1f} s)" if isinstance(wall, (int, float)) else ""
        width = len(str(self.total))
        self._clear()
        print(f"[{self.done + self.failed:>{width}}/{self.total}] {run.state:<7} {run.label}: {detail}{timing}"
              + ("" if self.tty else f"  | {self.status()}"), file=self.stream, flush=True)
        if self.tty:
            print(self.status(), end="\r", file=self.stream, flush=True)

    def _clear(self) -> None:
        if self.tty:
            print("\x1b[2K", end="\r", file=self.stream, flush=True)


def _num(value) -> str:
    return "n/a" if value is None else f"{value:.2f}"


def _write_run_files(store: ResultsStore, run: PlannedRun, result: dict[str, Any]) -> Path:
    """The run folder, in place before the record: adopted from the pool, or written from the result."""

    if result.get("work_dir"):
        run_dir = store.adopt(Path(result["work_dir"]), run.key)
    else:
        import shutil

        run_dir = store.run_dir(run.key)
        if run_dir.exists():
            shutil.rmtree(run_dir)
        run_dir.mkdir(parents=True)
        atomic_write_bytes(run_dir / LOG_FILE, result.get("log") or b"")
    if result.get("predicted") is not None:
        atomic_write_bytes(run_dir / PREDICTED_FILE, result["predicted"])
    return run_dir


def run_batch(
    runs: Sequence[PlannedRun],
    store: ResultsStore,
    executor,
    *,
    progress: Progress | None = None,
    timeout_s: float | None = None,
    threads: int | None = None,
    rerun: bool = False,
    compact_every_s: float = 5.0,
) -> BatchSummary:
    """Execute the pending runs of ``runs``; every finished one is in the store before this returns.

    Raises nothing for a failed method or a lost worker (those runs end ``failed`` / ``error``);
    ``KeyboardInterrupt`` stops the workers, keeps what finished and returns ``interrupted=True``.
    """
    started = time.perf_counter()
    env = environment()
    store.sweep_tmp()
    claims: dict[str, Any] = {}
    by_id: dict[str, PlannedRun] = {}
    interrupted = False
    last_compact = time.perf_counter()
    with executor:
        slots = executor.slots
        described = executor.describe()
        if progress is None:
            progress = Progress(sum(1 for r in runs if r.state == RunState.PENDING), slots, quiet=True)
        progress.slots = max(1, slots)
        progress.message(f"{progress.total} runs on {described}; "
                         f"{sum(1 for r in runs if r.state == RunState.SKIPPED)} already in {store.root}")
        try:
            for run in runs:
                if run.state != RunState.PENDING:
                    continue
                claim = store.claim(run.key)
                if claim is None:
                    run.state, run.reason = RunState.BUSY, "another batch is running this key"
                    progress.total -= 1
                    continue
                if not rerun and store.has(run.key):  # another batch finished it since the plan
                    claim.release()
                    run.state, run.record = RunState.SKIPPED, store.get(run.key)
                    progress.total -= 1
                    continue
                claims[run.key.id] = claim
                by_id[run.key.id] = run
                work_dir = str(store.new_work_dir()) if executor.keeps_work_dirs else None
                executor.submit(RunTask(
                    key=run.key, method=spec_to_dict(run.spec), parameters=run.parameters,
                    dataset=run.dataset, seq_dir=str(run.seq_dir), work_dir=work_dir,
                    timeout_s=timeout_s, threads=threads,
                ))
            for task, result, error in executor.results():
                run = by_id[task.key.id]
                if error is not None:
                    run.state, run.reason = RunState.ERROR, error
                else:
                    run_dir = _write_run_files(store, run, result)
                    log_path = (run_dir / LOG_FILE).relative_to(store.root).as_posix()
                    record = build_record(run, result, executor.kind, env, log_path)
                    store.write_record(record)  # the commit point of this run
                    run.record, run.state, run.reason = record, RunState(record["status"]), record["reason"]
                claims.pop(task.key.id).release()
                progress.finished(run)
                if time.perf_counter() - last_compact > compact_every_s:
                    store.compact()
                    last_compact = time.perf_counter()
        except KeyboardInterrupt:
            interrupted = True
            progress.message("interrupted: stopping the workers; finished runs are kept")
            executor.abort()
        finally:
            for run in runs:
                if run.state == RunState.PENDING and run.key.id in by_id:
                    run.state, run.reason = RunState.CANCELLED, "the batch was interrupted before it finished"
            for claim in claims.values():
                claim.release()
            executor.finish()  # the workers exit while the tables are compacted
        t_compact = time.perf_counter()
        store.compact()
        compact_s = time.perf_counter() - t_compact
    summary = BatchSummary(list(runs), time.perf_counter() - started, described, interrupted, compact_s)
    summary.counts["slots"] = slots
    return summary
