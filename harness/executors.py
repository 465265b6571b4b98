"""Where runs execute: a local process pool (the default) or a Dask distributed cluster.

Both run the same picklable :class:`RunTask` through :func:`execute_task`, which runs the method
(:func:`dynbench.adapters.run.run_method`), scores its output and returns plain data: the metrics,
the method's own runtime and memory, the predicted label of every ground-truth point (packed bits,
for the leaderboard's maps) and, when the run folder stays on the worker, the method's log. The
submitting process turns that into a record in its store; a worker never writes to the store.

A task raises only for a harness failure (the worker cannot import dynbench, the sequence is not
there); a failing method is a result with ``status`` ``"failed"`` or ``"timeout"``.
"""

from __future__ import annotations

import atexit
import dataclasses
import datetime as dt
import io
import os
import platform
import shutil
import signal
import socket
import sys
import tempfile
import threading
import time
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any, Iterator

from dynbench.harness.methods import MethodSpec
from dynbench.harness.results.keys import RunKey
from dynbench.harness.status import RunState

#: The most of a method's log a distributed run sends back (its end; the rest stays on the worker).
LOG_RETURN_BYTES = 1 << 20


@dataclass(frozen=True)
class RunTask:
    key: RunKey
    method: dict[str, Any]  # MethodSpec fields (see spec_to_dict): tasks must pickle
    parameters: dict[str, Any]
    dataset: str
    seq_dir: str
    #: A folder the task may keep (the local pool: inside the store); ``None``: a temporary folder
    #: on the worker, removed after the log and labels are read into the result.
    work_dir: str | None = None
    timeout_s: float | None = None
    threads: int | None = None


def spec_to_dict(spec: MethodSpec) -> dict[str, Any]:
    data = {f.name: getattr(spec, f.name) for f in dataclasses.fields(spec)}
    data["env"] = dict(spec.env)
    data["presets"] = {k: dict(v) for k, v in spec.presets.items()}
    return data


def spec_from_dict(data: dict[str, Any]) -> MethodSpec:
    return MethodSpec(**data)


def now_iso() -> str:
    return dt.datetime.now(dt.timezone.utc).isoformat(timespec="microseconds")


@lru_cache(maxsize=1)
def machine_info() -> dict[str, Any]:
    """The machine a run's time and memory were measured on."""
    cpu_model = platform.processor() or ""
    memory = None
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu_model = line.split(":", 1)[1].strip()
                break
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemTotal:"):
                memory = int(line.split()[1]) * 1024
                break
    except OSError:
        pass
    return {
        "hostname": socket.gethostname(),
        "os": f"{platform.system()} {platform.release()}",
        "arch": platform.machine(),
        "cpu_model": cpu_model,
        "cpu_count": os.cpu_count(),
        "memory_bytes": memory,
        "python": platform.python_version(),
    }


def _score(seq_dir: Path, output_path: Path):
    """The metrics, and the predicted labels from the same loaded inputs (one load, not two)."""
    from dynbench.harness.evaluation import EvalInputs, evaluate_inputs, outcome_arrays
    from dynbench.harness.transfer import TRANSFER_DISTANCE_M

    inputs = EvalInputs.load(seq_dir, output_path)
    metrics = evaluate_inputs(inputs)
    # The stored per-point outcome is the scoring contract's, whatever the metrics' own settings.
    return metrics, outcome_arrays(inputs, inputs.predicted_dynamic(TRANSFER_DISTANCE_M))


def _packed(arrays) -> bytes:
    import numpy as np

    buffer = io.BytesIO()
    np.savez_compressed(buffer, **arrays)
    return buffer.getvalue()


def _log_bytes(path: Path) -> bytes:
    try:
        with open(path, "rb") as handle:
            size = path.stat().st_size
            handle.seek(max(0, size - LOG_RETURN_BYTES))
            return handle.read()
    except OSError:
        return b""


def execute_task(task: RunTask) -> dict[str, Any]:
    """Run one task where it lands (pool worker or Dask worker); return its result as plain data."""
    from dynbench.adapters.run import LOG_FILE, run_method
    from dynbench.harness.errors import DynbenchError

    import dynbench

    started_at, t0 = now_iso(), time.perf_counter()
    seq_dir = Path(task.seq_dir)
    if not seq_dir.is_dir():
        raise FileNotFoundError(
            f"{socket.gethostname()}: sequence folder {seq_dir} not found; workers must see the datasets "
            "on the same path as the submitting machine"
        )
    keep = task.work_dir is not None
    work = Path(task.work_dir) if keep else Path(tempfile.mkdtemp(prefix="dynbench-task-"))
    try:
        spec = spec_from_dict(task.method)
        run = run_method(spec, seq_dir, work, overrides=task.parameters, timeout_s=task.timeout_s,
                         threads=task.threads)
        method_s = time.perf_counter() - t0
        result: dict[str, Any] = {
            "key_id": task.key.id,
            "status": RunState(run.status).value,  # records hold plain strings
            "reason": run.reason,
            "log_tail": run.log_tail,
            "parameters": run.parameters,
            "runtime": run.runtime_summary(),
            "metrics": None,
            "predicted": None,
            "eval_s": 0.0,
        }
        if run.ok:
            t_eval = time.perf_counter()
            try:
                metrics, predicted = _score(seq_dir, run.output_path)
                result["metrics"] = metrics
                result["predicted"] = _packed(predicted)
            except DynbenchError as err:
                result["status"], result["reason"] = RunState.FAILED.value, f"output could not be scored: {err}"
                result["log_tail"] = run.process.log_tail() if run.process else ""
            result["eval_s"] = time.perf_counter() - t_eval
        result["output"] = None if run.output_path is None else os.path.relpath(run.output_path, work)
        result["log"] = None if keep else _log_bytes(work / LOG_FILE)
        result["work_dir"] = str(work) if keep else None
        result["worker"] = {
            "host": socket.gethostname(),
            "pid": os.getpid(),
            "dynbench_version": dynbench.__version__,
            "machine": machine_info(),
        }
        result["started_at"], result["finished_at"] = started_at, now_iso()
        result["task_s"] = time.perf_counter() - t0
        result["method_task_s"] = method_s
        return result
    finally:
        if not keep:
            shutil.rmtree(work, ignore_errors=True)


# -- the local pool -------------------------------------------------------------------------------
def _child_pids(pid: int) -> list[int]:
    children = []
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            stat = Path(f"/proc/{entry}/stat").read_text()
        except OSError:
            continue
        fields = stat.rsplit(")", 1)[1].split()
        if int(fields[1]) == pid:
            children.append(int(entry))
    return children


def _kill_children() -> None:
    """Kill the method process groups this worker started (each runs in its own session)."""
    for child in _child_pids(os.getpid()):
        for kill in (os.killpg, os.kill):
            try:
                kill(child, signal.SIGKILL)
            except (ProcessLookupError, PermissionError):
                pass


def _pool_worker_init(parent_pid: int) -> None:
    # Ctrl-C reaches the whole foreground group; only the batch decides what an interrupt means.
    signal.signal(signal.SIGINT, signal.SIG_IGN)

    def on_term(signum, frame):  # the batch is stopping: take the running method down too
        _kill_children()
        os._exit(128 + signum)

    signal.signal(signal.SIGTERM, on_term)

    def watch_parent():  # the batch was killed (SIGKILL): no one will read our result
        while True:
            time.sleep(0.5)
            if os.getppid() != parent_pid:
                _kill_children()
                os._exit(1)

    threading.Thread(target=watch_parent, name="dynbench-parent-watch", daemon=True).start()
    atexit.register(_exit_without_teardown)
    warm_up()


def _exit_without_teardown() -> None:
    """The worker's last act, once the pool has shut it down (its results went back long ago):
    end the process here instead of tearing down scipy, numpy and pyarrow module by module, a
    tenth of a second the batch would wait for. Registered last, so it runs first at exit."""
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(0)


def warm_up() -> None:
    """Import the staging and scoring paths and load the plugins once per worker, not inside the
    first run (which would otherwise take a quarter of a second longer than the others)."""
    try:
        import dynbench.adapters.run  # noqa: F401
        import dynbench.datasets.io  # noqa: F401 - reading and staging sequences: PCD, Parquet
        import dynbench.harness.evaluation  # noqa: F401
        import dynbench.harness.transfer  # noqa: F401
        import pykdtree.kdtree  # noqa: F401 - the transfer's k-d tree, imported by it on first use
        from dynbench.harness.registry import get_registry

        get_registry()
    except Exception:  # noqa: BLE001 - the run itself will report what is broken
        pass


class LocalExecutor:
    """``jobs`` runs at once in worker processes of this machine.

    An executor is used as a context manager; :meth:`start` may come earlier (entering a started
    executor is a no-op; leaving it shuts it down), so its workers start up while the caller is
    still planning. :meth:`finish` lets them exit while the caller does its last work.
    """

    kind = "local"
    keeps_work_dirs = True

    def __init__(self, jobs: int = 1) -> None:
        self.jobs = max(1, int(jobs))
        self._pool = None
        self._futures: dict[Any, RunTask] = {}
        self._exiting: list | None = None  # the worker processes told to exit (finish)
        self._manager = None  # the pool's thread that reaps them

    @property
    def slots(self) -> int:
        return self.jobs

    def describe(self) -> str:
        return f"local pool, {self.jobs} worker{'s' if self.jobs > 1 else ''}"

    def start(self) -> "LocalExecutor":
        """Start every worker now: each takes about a second to import and load the plugins."""
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor

        if self._pool is not None:
            return self
        self._pool = ProcessPoolExecutor(
            max_workers=self.jobs,
            mp_context=multiprocessing.get_context("spawn"),
            initializer=_pool_worker_init,
            initargs=(os.getpid(),),
        )
        # The pool starts a worker for a task that finds none idle: one no-op each starts them all.
        for _ in range(self.jobs):
            self._pool.submit(os.getpid)
        return self

    def __enter__(self) -> "LocalExecutor":
        return self.start()

    def submit(self, task: RunTask) -> None:
        self._futures[self._pool.submit(execute_task, task)] = task

    def results(self) -> Iterator[tuple[RunTask, dict[str, Any] | None, str | None]]:
        from concurrent.futures import FIRST_COMPLETED, wait

        pending = set(self._futures)
        while pending:
            done, pending = wait(pending, timeout=1.0, return_when=FIRST_COMPLETED)
            for future in done:
                task = self._futures.pop(future)
                try:
                    yield task, future.result(), None
                except Exception as err:  # noqa: BLE001 - any harness failure is reported, not raised
                    yield task, None, f"{type(err).__name__}: {err}"

    def abort(self) -> None:
        """Stop now: cancel what has not started, kill the workers and the methods they run."""
        if self._pool is None:
            return
        processes = list(getattr(self._pool, "_processes", {}).values())
        self._pool.shutdown(wait=False, cancel_futures=True)
        for process in processes:
            try:
                process.terminate()
            except (OSError, ValueError):
                pass
        for process in processes:
            process.join(timeout=5)
        self._pool = None

    def finish(self) -> None:
        """No more tasks: the workers exit once theirs are done; :meth:`__exit__` waits for them."""
        if self._pool is not None and self._exiting is None:
            self._exiting = list(getattr(self._pool, "_processes", {}).values())
            # The pool's manager thread reaps the workers; __exit__ waits for it before joining
            # them itself, or both would wait for the same process and the loser see no exit code.
            self._manager = getattr(self._pool, "_executor_manager_thread", None)
            self._pool.shutdown(wait=False)

    def __exit__(self, *exc) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True)
            if self._manager is not None:  # shutdown() after finish() no longer waits for it
                self._manager.join()
            for process in self._exiting or ():
                process.join()
            self._pool = None
        self._exiting = None
        self._manager = None


# -- Dask distributed ------------------------------------------------------------------------------
class DaskExecutor:
    """Runs as tasks on a Dask cluster; results come back to this process, which owns the store.

    A task whose worker dies is rescheduled by the scheduler on another worker (up to its
    ``allowed-failures``); a task that raises is retried ``retries`` times, then reported failed.
    """

    kind = "dask"
    keeps_work_dirs = False

    def __init__(self, address: str, retries: int = 1, connect_timeout_s: float = 30.0) -> None:
        self.address = address
        self.retries = retries
        self.connect_timeout_s = connect_timeout_s
        self.client = None
        self._futures: dict[Any, RunTask] = {}

    @property
    def slots(self) -> int:
        try:
            return max(1, sum(self.client.nthreads().values()))
        except Exception:  # noqa: BLE001
            return 1

    def describe(self) -> str:
        workers = len(self.client.nthreads()) if self.client else 0
        return f"dask scheduler {self.address}, {workers} workers, {self.slots} threads"

    def start(self) -> "DaskExecutor":
        """Connect to the scheduler now (entering a started executor is a no-op)."""
        from distributed import Client

        if self.client is None:
            self.client = Client(self.address, timeout=self.connect_timeout_s, set_as_default=False)
        return self

    def __enter__(self) -> "DaskExecutor":
        return self.start()

    def finish(self) -> None:
        """No more tasks (the client is closed on exit)."""

    def submit(self, task: RunTask) -> None:
        import uuid

        future = self.client.submit(
            execute_task, task, key=f"dynbench-run-{task.key.id}-{uuid.uuid4().hex[:8]}",
            pure=False, retries=self.retries,
        )
        self._futures[future] = task

    def results(self) -> Iterator[tuple[RunTask, dict[str, Any] | None, str | None]]:
        from distributed import as_completed

        for future in as_completed(list(self._futures), loop=self.client.loop):
            task = self._futures.pop(future)
            try:
                yield task, future.result(), None
            except Exception as err:  # noqa: BLE001 - KilledWorker, a task error: reported, not raised
                yield task, None, f"{type(err).__name__}: {err}"
            finally:
                future.release()

    def abort(self) -> None:
        if self.client is not None:
            try:
                self.client.cancel(list(self._futures), force=True)
            finally:
                self.client.close()
                self.client = None

    def __exit__(self, *exc) -> None:
        if self.client is not None:
            self.client.close()
            self.client = None


def make_executor(jobs: int = 1, scheduler: str | None = None):
    return DaskExecutor(scheduler) if scheduler else LocalExecutor(jobs)


__all__ = ["DaskExecutor", "LocalExecutor", "RunTask", "execute_task", "machine_info", "make_executor"]
