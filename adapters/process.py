"""Run one command as its own process group, with a timeout, and measure what it used.

What the numbers mean (measured by :mod:`dynbench.adapters.launcher`, not by the harness):

- ``wall_s``: from forking the method to its exit, measured by the launcher (its own start-up is
  the harness's time); the outer time when the launcher was killed before it could report.
- ``user_s`` / ``sys_s``: CPU time of every process of the method's tree (children of children,
  and orphans re-parented to the launcher, included).
- ``max_rss_bytes``: peak resident memory of the tree: the larger of the peak of the *sum* of
  the tree's RSS, sampled every 20 ms, and the kernel's exact peak of its largest process. A
  spike shorter than a sample of a process that is not the largest can be missed; pages shared
  between processes (after a fork) count once per process, as ``ps`` and ``top`` count them.

The method's stdout and stderr go through a pipe to the log file, capped at ``log_limit`` bytes:
the first quarter and the last three quarters are kept, with one line in between saying how much
was dropped, so a method that floods its output fills neither the disk nor the harness's memory.
"""

from __future__ import annotations

import collections
import json
import os
import select
import signal
import subprocess
import sys
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Mapping, Sequence

LAUNCHER = Path(__file__).with_name("launcher.py")
#: The native launcher's name in the native bin folder (adapters/native/launcher.cpp).
NATIVE_LAUNCHER = "dynbench_launcher"
#: ``python``: use the Python launcher even where the native one is built (tests run both).
LAUNCHER_ENV = "DYNBENCH_LAUNCHER"


def launcher_command() -> list[str]:
    """The launcher to put before a method's argv: the native one where the build installed it
    (its start-up, harness time in every run, is ~1 ms against ~20 ms for an interpreter),
    else ``launcher.py`` on this interpreter. Both write the same numbers."""
    if os.environ.get(LAUNCHER_ENV) != "python":
        from dynbench.harness.native import native_bin_dir

        bin_dir = native_bin_dir()
        if bin_dir is not None and (bin_dir / NATIVE_LAUNCHER).is_file():
            return [str(bin_dir / NATIVE_LAUNCHER)]
    return [sys.executable, "-I", "-S", str(LAUNCHER)]

#: How much of the end of a method's log a failed run's record keeps.
LOG_TAIL_BYTES = 4000
#: The most bytes of a method's output the log file keeps (head and tail).
LOG_LIMIT_BYTES = 4 * 2**20
#: How long the launcher gets to kill and reap the tree after SIGTERM before the group is killed.
TERM_GRACE_S = 3.0


@dataclass(frozen=True)
class ProcessResult:
    returncode: int | None  # None when it was killed for running past the timeout
    timed_out: bool
    wall_s: float
    user_s: float
    sys_s: float
    #: Peak resident memory of the process tree (see the module docstring).
    max_rss_bytes: int
    log_path: Path
    #: The kernel's peak RSS of the largest single process of the tree.
    largest_process_rss_bytes: int = 0
    #: Peak of the sampled sum of the tree's RSS.
    tree_sampled_rss_bytes: int = 0
    #: Bytes the method wrote to stdout and stderr, and how many of them the log dropped.
    log_bytes: int = 0
    log_dropped_bytes: int = 0

    def log_tail(self, limit: int = LOG_TAIL_BYTES) -> str:
        try:
            with open(self.log_path, "rb") as handle:
                handle.seek(max(0, self.log_path.stat().st_size - limit))
                return handle.read().decode(errors="replace")
        except OSError:
            return ""


class CappedLog(threading.Thread):
    """Drain a pipe into a file, keeping its first ``head`` and last ``limit - head`` bytes."""

    def __init__(self, fd: int, path: Path, limit: int) -> None:
        super().__init__(daemon=True, name=f"log:{path.name}")
        self.fd, self.path = fd, path
        self.head_left = max(0, limit // 4)
        self.tail_limit = max(0, limit - self.head_left)
        self.tail: collections.deque[bytes] = collections.deque()
        self.tail_size = 0
        self.total = 0
        self.dropped = 0

    def run(self) -> None:
        with open(self.path, "wb") as log:
            while True:
                try:
                    chunk = os.read(self.fd, 1 << 16)
                except OSError:
                    break
                if not chunk:
                    break
                self.total += len(chunk)
                if self.head_left:
                    part = chunk[: self.head_left]
                    log.write(part)
                    log.flush()
                    self.head_left -= len(part)
                    chunk = chunk[len(part):]
                if chunk:
                    self._keep_tail(chunk)
            if self.dropped:
                log.write(f"\n[dynbench: {self.dropped} bytes of the method's output dropped here]\n".encode())
            log.writelines(self.tail)
        os.close(self.fd)

    def _keep_tail(self, chunk: bytes) -> None:
        self.tail.append(chunk)
        self.tail_size += len(chunk)
        while self.tail_size > self.tail_limit:
            excess = self.tail_size - self.tail_limit
            first = self.tail[0]
            if len(first) <= excess:
                self.tail.popleft()
                self.tail_size -= len(first)
                self.dropped += len(first)
            else:
                self.tail[0] = first[excess:]
                self.tail_size -= excess
                self.dropped += excess


def run_process(
    argv: Sequence[str],
    *,
    cwd: Path,
    log_path: Path,
    timeout_s: float,
    env: Mapping[str, str] | None = None,
    log_limit: int = LOG_LIMIT_BYTES,
) -> ProcessResult:
    """Run ``argv`` without a shell in a new session; on timeout kill the whole tree.

    stdout and stderr both go to ``log_path`` (capped at ``log_limit`` bytes). Time and memory
    are the method's own, measured by :mod:`dynbench.adapters.launcher`, not the harness's.
    """
    log_path.parent.mkdir(parents=True, exist_ok=True)
    # Absolute: the launcher runs in the method's working directory, not ours.
    usage_path = log_path.resolve().with_name(log_path.name + ".rusage.json")
    usage_path.unlink(missing_ok=True)
    started = time.perf_counter()
    read_fd, write_fd = os.pipe()
    try:
        proc = subprocess.Popen(
            [*launcher_command(), str(usage_path), *argv],
            cwd=cwd,
            env=dict(env) if env is not None else None,
            stdin=subprocess.DEVNULL,
            stdout=write_fd,
            stderr=subprocess.STDOUT,
            start_new_session=True,
        )
    except OSError as err:  # the launcher itself could not start, or cwd is gone
        os.close(read_fd)
        os.close(write_fd)
        log_path.write_bytes(f"could not start the launcher: {err}\n".encode())
        return ProcessResult(127, False, 0.0, 0.0, 0.0, 0, log_path)
    os.close(write_fd)
    log = CappedLog(read_fd, log_path, log_limit)
    log.start()
    timed_out = False
    deadline = started + timeout_s
    status = rusage = None
    try:  # readable the moment the launcher exits: no polling delay at the end of every run
        exited = os.pidfd_open(proc.pid)
    except (AttributeError, OSError):
        exited = None
    try:
        while True:
            pid, status, rusage = os.wait4(proc.pid, os.WNOHANG)
            if pid:
                break
            remaining = deadline - time.perf_counter()
            if remaining <= 0:
                timed_out = True
                status, rusage = _terminate(proc.pid)
                break
            if exited is not None:
                select.select([exited], [], [], min(remaining, 1.0))
            else:
                time.sleep(0.005)
    finally:
        if exited is not None:
            os.close(exited)
    proc.returncode = os.waitstatus_to_exitcode(status)  # keep Popen from waiting again
    # Anything left in the group (the launcher has killed its tree already) would outlive it.
    _kill_group(proc.pid)
    log.join(5.0)
    wall = time.perf_counter() - started
    try:
        usage = json.loads(usage_path.read_text())
        usage_path.unlink()
    except (OSError, ValueError):  # killed before the launcher could write it
        usage = {"user_s": rusage.ru_utime, "sys_s": rusage.ru_stime, "max_rss_kib": rusage.ru_maxrss}
    largest = int(usage["max_rss_kib"]) * 1024
    sampled = int(usage.get("tree_peak_rss_bytes", 0))
    return ProcessResult(
        returncode=None if timed_out else proc.returncode,
        timed_out=timed_out,
        # The launcher's start-up (a Python interpreter, ~30 ms) is the harness's time, not the
        # method's; without the launcher's numbers (killed first) the outer time is all there is.
        wall_s=float(usage.get("wall_s", wall)),
        user_s=float(usage["user_s"]),
        sys_s=float(usage["sys_s"]),
        max_rss_bytes=max(largest, sampled),
        log_path=log_path,
        largest_process_rss_bytes=largest,
        tree_sampled_rss_bytes=sampled,
        log_bytes=log.total,
        log_dropped_bytes=log.dropped,
    )


def _terminate(pid: int):
    """Ask the launcher to kill and reap its tree (so its numbers are written), then make sure."""
    try:
        os.kill(pid, signal.SIGTERM)
    except ProcessLookupError:
        pass
    end = time.perf_counter() + TERM_GRACE_S
    while time.perf_counter() < end:
        done, status, rusage = os.wait4(pid, os.WNOHANG)
        if done:
            return status, rusage
        time.sleep(0.01)
    _kill_group(pid)
    _, status, rusage = os.wait4(pid, 0)
    return status, rusage


def _kill_group(pgid: int) -> None:
    try:
        os.killpg(pgid, signal.SIGKILL)
    except (ProcessLookupError, PermissionError):
        pass
