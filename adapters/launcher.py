"""A tiny launcher between the harness and a method: ``launcher.py USAGE_JSON ARGV...``.

It exists for honest resource numbers of the method's whole process tree:

- It is started with ``python -I -S`` and imports only the standard library, so the method it
  forks inherits a few MB at most (``ru_maxrss`` of a forked child starts from the RSS of the
  process it was forked from; the harness, with numpy and open3d loaded, is hundreds of MB).
- It makes itself a *child subreaper* (``PR_SET_CHILD_SUBREAPER``): a descendant whose parent
  exits (a daemonised helper, a worker pool left behind) is re-parented to the launcher instead of
  init, so the launcher reaps it and its CPU time is counted.
- While the method runs, the launcher sums the resident memory of every live process of the tree
  (found through ``/proc/PID/task/*/children``) every ``SAMPLE_INTERVAL_S``, and wakes the moment
  the method exits (a pidfd); the peak of that sum is the tree's peak memory. The kernel's exact per-process peak (``ru_maxrss`` of the largest descendant) is
  reported too; the harness reports the larger of the two.
- When the method exits, every descendant still running is killed and reaped, and the CPU time is
  ``getrusage(RUSAGE_CHILDREN)``: user and system time of every process of the tree. The wall
  time is from the fork to the method's exit: the launcher's own start-up is the harness's.
- SIGTERM (the harness's timeout) kills the tree the same way, then writes the numbers.

It writes the numbers to USAGE_JSON, then exits with the method's status. Its own start-up is
harness time in every run, so it imports only what it must (no ``json``, ``threading`` or ``enum``).
"""

import os
import resource
import select
import sys
import time

# The signal module's C core: the module itself only adds enums, and importing enum costs every
# run 6 ms.
import _signal as signal

SAMPLE_INTERVAL_S = 0.02
PR_SET_CHILD_SUBREAPER = 36
PAGE_SIZE = os.sysconf("SC_PAGE_SIZE")
SELF = os.getpid()


def _become_subreaper() -> bool:
    try:
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        return libc.prctl(PR_SET_CHILD_SUBREAPER, 1, 0, 0, 0) == 0
    except (OSError, AttributeError, ImportError):
        return False


def _children(pid: int) -> list[int]:
    found = []
    try:
        tasks = os.listdir(f"/proc/{pid}/task")
    except OSError:
        return found
    for tid in tasks:
        try:
            with open(f"/proc/{pid}/task/{tid}/children") as handle:
                found.extend(int(c) for c in handle.read().split())
        except (OSError, ValueError):
            continue
    return found


def descendants() -> list[int]:
    """Every live process below the launcher, breadth first."""
    out, frontier = [], [SELF]
    while frontier:
        nxt = []
        for pid in frontier:
            nxt.extend(_children(pid))
        out.extend(nxt)
        frontier = nxt
    return out


def _rss_bytes(pid: int) -> int:
    try:
        with open(f"/proc/{pid}/statm") as handle:
            return int(handle.read().split()[1]) * PAGE_SIZE
    except (OSError, ValueError, IndexError):
        return 0


class Sampler:
    """The tree's summed RSS, sampled; also notices when the harness above us has died."""

    def __init__(self) -> None:
        self.peak = 0
        self.samples = 0
        self.parent = os.getppid()

    def sample(self) -> None:
        # The method runs in its own session, so a killed harness (a SIGKILLed Dask worker, say)
        # would leave it running; polling our parent works where PR_SET_PDEATHSIG would not (it
        # fires when the parent *thread* ends, and the harness starts methods from worker threads).
        if os.getppid() != self.parent:
            kill_tree()
        total = sum(_rss_bytes(pid) for pid in descendants())
        self.peak = max(self.peak, total)
        self.samples += 1


def wait_sampling(pid: int, sampler: Sampler) -> int:
    """Sample every SAMPLE_INTERVAL_S until ``pid`` exits; its wait status."""
    try:
        exited = os.pidfd_open(pid)
    except (AttributeError, OSError):  # before Linux 5.3 / Python 3.9: poll
        exited = None
    while True:
        sampler.sample()
        if exited is not None:
            if select.select([exited], [], [], SAMPLE_INTERVAL_S)[0]:
                break
        else:
            done, status = os.waitpid(pid, os.WNOHANG)
            if done:
                return status
            time.sleep(SAMPLE_INTERVAL_S)
    os.close(exited)
    return os.waitpid(pid, 0)[1]


def to_json(record: dict) -> str:
    """A flat record of numbers and booleans as JSON (the json module costs every run 7 ms)."""
    def value(v):
        return ("true" if v else "false") if isinstance(v, bool) else repr(v)

    return "{" + ", ".join(f'"{key}": {value(v)}' for key, v in record.items()) + "}"


def kill_tree() -> None:
    for pid in descendants():
        try:
            os.kill(pid, signal.SIGKILL)
        except OSError:
            pass


def reap_all(deadline_s: float = 5.0) -> None:
    """Kill whatever is left below us and reap it, so its CPU time lands in RUSAGE_CHILDREN."""
    end = time.monotonic() + deadline_s
    while time.monotonic() < end:
        kill_tree()
        try:
            while True:
                pid, _ = os.waitpid(-1, os.WNOHANG)
                if pid == 0:
                    break
        except ChildProcessError:
            return
        time.sleep(0.005)


def main() -> int:
    usage_path, argv = sys.argv[1], sys.argv[2:]
    subreaper = _become_subreaper()
    terminated = []

    def on_term(signum, frame):
        terminated.append(signum)
        kill_tree()

    signal.signal(signal.SIGTERM, on_term)
    started = time.monotonic()
    pid = os.fork()
    if pid == 0:
        signal.signal(signal.SIGTERM, signal.SIG_DFL)
        try:
            os.execvp(argv[0], argv)
        except OSError as err:
            sys.stderr.write(f"could not start {argv[0]!r}: {err}\n")
            sys.stderr.flush()
            os._exit(127)
    sampler = Sampler()
    status = wait_sampling(pid, sampler)
    # The method's own wall time: from its fork to its exit, not this launcher's start-up.
    wall_s = time.monotonic() - started
    reap_all()
    children = resource.getrusage(resource.RUSAGE_CHILDREN)
    record = {
        "wall_s": wall_s,
        "user_s": children.ru_utime,
        "sys_s": children.ru_stime,
        "max_rss_kib": children.ru_maxrss,
        "tree_peak_rss_bytes": sampler.peak,
        "samples": sampler.samples,
        "subreaper": subreaper,
        "terminated": bool(terminated),
    }
    with open(usage_path + ".tmp", "w") as handle:
        handle.write(to_json(record))
    os.replace(usage_path + ".tmp", usage_path)
    code = os.waitstatus_to_exitcode(status)
    return code if code >= 0 else 128 - code


if __name__ == "__main__":
    sys.exit(main())
