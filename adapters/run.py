"""Run one method on one sequence: stage, write parameters, run, collect, validate.

A run never raises: whatever goes wrong (bad parameters, a sequence that cannot be staged, a
method that crashes, hangs, floods its log or writes garbage, even a bug in the harness) comes
back as a :class:`MethodRun` whose ``status`` says what happened and whose ``reason`` says why,
so a batch always goes on with the next run.
"""

from __future__ import annotations

import functools
import hashlib
import os
import shutil
import sys
import tempfile
import time
import traceback
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from dynbench.adapters.environment import build_argv, build_env, choose_device
from dynbench.adapters.outputs import OUTPUT_NAMES, collect_outputs
from dynbench.adapters.params import write_params_file
from dynbench.adapters.process import ProcessResult, run_process
from dynbench.adapters.staging import stage_inputs
from dynbench.adapters.validate_output import StagedInputs
from dynbench.harness.status import METHOD_STATES, RunState
from dynbench.harness.errors import DynbenchError, MethodError
from dynbench.harness.methods import MethodSpec
from dynbench.harness.native import native_bin_dir

PARAMS_FILE = "params.toml"
LOG_FILE = "method.log"

#: ``status`` values: ``ok``; ``failed`` (could not run, or exited non-zero); ``timeout``;
#: ``invalid`` (it exited 0 but its output fails validation).
STATUSES = METHOD_STATES


@dataclass
class MethodRun:
    method: str
    parameters: dict[str, Any]
    status: str  # one of STATUSES
    out_dir: Path
    process: ProcessResult | None
    output_path: Path | None = None
    frame_seconds: np.ndarray | None = None
    reason: str = ""
    log_tail: str = ""
    extra: dict[str, Any] = field(default_factory=dict)
    #: Every problem validation found (``reason`` holds the first ones).
    problems: list[str] = field(default_factory=list)
    #: Exact per-point labels when the method wrote them besides a cleaned map (``labels.bin``).
    labels_path: Path | None = None
    device: str = ""
    threads: int | None = None
    argv: tuple[str, ...] = ()
    #: The harness's own time, in seconds: ``staging`` (linking or converting the inputs),
    #: ``collect`` (moving outputs, converting labels), ``validation``, and ``overhead``, the
    #: whole run minus the method's process.
    harness_s: dict[str, float] = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return self.status == RunState.OK

    def runtime_summary(self) -> dict[str, Any] | None:
        """Per-frame time (mean, std) and the process's totals, as plain numbers; None if it never ran."""
        if self.process is None:
            return None
        frames = self.frame_seconds
        timed = frames is not None and len(frames) > 0
        proc = self.process
        return {
            "frames": 0 if frames is None else int(len(frames)),
            "frame_mean_s": float(frames.mean()) if timed else None,
            "frame_std_s": float(frames.std()) if timed else None,
            "wall_s": proc.wall_s,
            "cpu_s": proc.user_s + proc.sys_s,
            "user_s": proc.user_s,
            "sys_s": proc.sys_s,
            "max_rss_bytes": proc.max_rss_bytes,
        }


def expand_command(
    spec: MethodSpec, seq: Path, params: Path, out: Path, *, device: str = "cpu", threads: int | None = None
) -> list[str]:
    """The argument list of ``spec.command`` with every placeholder replaced (no shell)."""
    python = spec.environment.python or sys.executable
    values = {
        "{python}": python,
        "{seq}": str(seq),
        "{params}": str(params),
        "{out}": str(out),
        "{device}": device,
        "{threads}": str(threads or os.cpu_count() or 1),
    }
    argv = []
    for arg in spec.command:
        if "{bin}" in arg:
            bin_dir = native_bin_dir()
            if bin_dir is None:
                raise MethodError(f"method {spec.name!r} needs the native binaries, which are not built")
            arg = arg.replace("{bin}", str(bin_dir))
        for key, value in values.items():
            arg = arg.replace(key, value)
        argv.append(arg)
    return argv


def method_build_id(spec: MethodSpec) -> str:
    """10 hex digits of the files the command runs (native binaries, scripts), or "" if none.

    A method's declared version does not change when its binary is rebuilt from changed
    sources; results keyed by this id are never reused across such a rebuild.
    """
    placeholder = Path("/nonexistent")
    try:
        argv = expand_command(spec, placeholder, placeholder, placeholder)
    except MethodError:
        return ""
    interpreter = spec.environment.python or sys.executable
    files = [Path(a) for a in argv if a != interpreter and Path(a).is_file()]
    if not files:
        return ""
    digest = hashlib.sha256()
    for path in files:
        digest.update(_file_digest(path.resolve(), path.stat().st_size, path.stat().st_mtime_ns).encode())
    return digest.hexdigest()[:10]


@functools.lru_cache(maxsize=256)
def _file_digest(path: Path, size: int, mtime_ns: int) -> str:  # size, mtime: the cache key
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        while chunk := handle.read(1 << 20):
            digest.update(chunk)
    return digest.hexdigest()


def run_method(
    spec: MethodSpec,
    seq_dir: Path,
    out_dir: Path,
    *,
    overrides: Mapping[str, Any] | None = None,
    preset: str | None = None,
    timeout_s: float | None = None,
    threads: int | None = None,
    device: str | None = None,
) -> MethodRun:
    """Run ``spec`` on ``seq_dir``; its outputs and log end up in ``out_dir``.

    The method runs in a fresh staging folder; a failure is returned as a :class:`MethodRun`
    with ``status`` other than ``ok``, the reason and the log tail, never raised. ``device``
    (default ``$DYNBENCH_DEVICE``, else the method's first device) and ``threads`` (default the
    method's own) are handed to the method through its command and environment.
    """
    started = time.perf_counter()
    out_dir = Path(out_dir).resolve()  # the method runs elsewhere; relative paths would break
    run = MethodRun(spec.name, {}, RunState.FAILED, out_dir, None)
    work: Path | None = None
    try:
        run.parameters = spec.resolve_parameters(overrides, preset)
        run.threads = threads if threads is not None else spec.environment.threads
        run.device = choose_device(spec, device)
        out_dir.mkdir(parents=True, exist_ok=True)
        for stale in OUTPUT_NAMES + (f"{spec.name}_output.pcd",):  # a re-run must not score old files
            (out_dir / stale).unlink(missing_ok=True)
        work = Path(tempfile.mkdtemp(prefix=f"dynbench-{spec.name}-"))
        staged = stage_inputs(spec, Path(seq_dir), work / "input")
        inputs = StagedInputs.of(staged)
        run.harness_s["staging"] = time.perf_counter() - started
        method_out = work / "output"
        method_out.mkdir()
        params_path = work / PARAMS_FILE
        write_params_file(params_path, run.parameters)
        shutil.copy2(params_path, out_dir / PARAMS_FILE)
        run.argv = tuple(build_argv(spec, expand_command(spec, staged, params_path, method_out,
                                                         device=run.device, threads=run.threads)))
        limit = timeout_s or spec.timeout_s
        result = run_process(run.argv, cwd=work, log_path=out_dir / LOG_FILE, timeout_s=limit,
                             env=build_env(spec, threads=run.threads, device=run.device))
        run.process = result
        if result.timed_out:
            return _fail(run, RunState.TIMEOUT, f"timed out after {limit:g} s (its whole process tree was killed)")
        if result.returncode != 0:
            return _fail(run, RunState.FAILED, _exit_reason(result))
        collect_outputs(spec, method_out, out_dir, inputs, run)
        if run.problems:
            shown = "; ".join(run.problems[:3]) + (f" (and {len(run.problems) - 3} more)" if len(run.problems) > 3 else "")
            return _fail(run, RunState.INVALID, f"invalid output: {shown}")
        run.status = RunState.OK
        return run
    except DynbenchError as err:
        return _fail(run, RunState.FAILED, str(err))
    except Exception as err:  # a harness bug must not take the batch down either
        run.extra["traceback"] = traceback.format_exc()
        return _fail(run, RunState.FAILED, f"harness error: {type(err).__name__}: {err}")
    finally:
        if work is not None:
            shutil.rmtree(work, ignore_errors=True)
        total = time.perf_counter() - started
        run.harness_s["total"] = total
        run.harness_s["overhead"] = total - (run.process.wall_s if run.process is not None else 0.0)


def _fail(run: MethodRun, status: str, reason: str) -> MethodRun:
    run.status, run.reason = status, reason
    if run.process is not None:
        run.log_tail = run.process.log_tail()
    return run


def _exit_reason(result: ProcessResult) -> str:
    code = result.returncode
    if code == 127:
        lines = [ln for ln in result.log_tail(2000).splitlines() if ln.startswith("could not start")]
        if lines:
            return f"exited with status 127: {lines[-1]}"
    if code is not None and code > 128:
        import signal

        try:
            return f"exited with status {code} (killed by {signal.Signals(code - 128).name})"
        except ValueError:
            pass
    return f"exited with status {code}"
