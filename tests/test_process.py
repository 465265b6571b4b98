"""Running a method's process: exit codes, timeouts that kill the whole group, resource use."""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

import pytest

from dynbench.adapters.process import LAUNCHER_ENV, NATIVE_LAUNCHER, run_process
from dynbench.harness.native import native_bin_dir


@pytest.fixture(params=["native", "python"], autouse=True)
def launcher(request, monkeypatch):
    """Every test runs with both launchers: they must measure and behave alike."""
    if request.param == "native":
        bin_dir = native_bin_dir()
        if bin_dir is None or not (bin_dir / NATIVE_LAUNCHER).is_file():
            pytest.fail(f"{NATIVE_LAUNCHER} is not installed (bin dir: {bin_dir}); run `pip install -e .`")
        monkeypatch.delenv(LAUNCHER_ENV, raising=False)
    else:
        monkeypatch.setenv(LAUNCHER_ENV, "python")
    return request.param

PY = sys.executable


def test_exit_status_and_log_are_captured(tmp_path: Path):
    result = run_process([PY, "-c", "print('hello'); import sys; sys.exit(3)"], cwd=tmp_path,
                         log_path=tmp_path / "log.txt", timeout_s=30)
    assert result.returncode == 3 and not result.timed_out
    assert result.log_tail().strip() == "hello"


def test_missing_executable_is_reported_not_raised(tmp_path: Path):
    result = run_process(["/no/such/binary"], cwd=tmp_path, log_path=tmp_path / "log.txt", timeout_s=5)
    assert result.returncode == 127
    assert "could not start '/no/such/binary'" in result.log_tail()


def test_timeout_kills_the_child_and_its_children(tmp_path: Path):
    pid_file = tmp_path / "grandchild.pid"
    script = (
        "import subprocess, sys, time\n"
        f"p = subprocess.Popen([sys.executable, '-c', 'import time; time.sleep(60)'])\n"
        f"open({str(pid_file)!r}, 'w').write(str(p.pid))\n"
        "time.sleep(60)\n"
    )
    started = time.monotonic()
    result = run_process([PY, "-c", script], cwd=tmp_path, log_path=tmp_path / "log.txt", timeout_s=1.5)
    assert result.timed_out and result.returncode is None
    assert time.monotonic() - started < 20
    grandchild = int(pid_file.read_text())
    deadline = time.monotonic() + 5
    while time.monotonic() < deadline and _alive(grandchild):
        time.sleep(0.05)
    assert not _alive(grandchild)


def test_cpu_time_and_peak_memory_are_measured(tmp_path: Path):
    script = (
        "import time\n"
        "block = bytearray(300 * 1024 * 1024)\n"
        "for i in range(0, len(block), 4096): block[i] = 1\n"  # touch every page: resident
        "end = time.process_time() + 1.0\n"
        "while time.process_time() < end: pass\n"
    )
    ballast = bytearray(400 * 1024 * 1024)  # a big harness must not inflate the method's number
    for i in range(0, len(ballast), 4096):
        ballast[i] = 1
    result = run_process([PY, "-c", script], cwd=tmp_path, log_path=tmp_path / "log.txt", timeout_s=60)
    del ballast
    assert result.returncode == 0
    # Within 10 % of the 300 MiB block plus a bare interpreter, however big the test process is.
    assert 300 * 2**20 <= result.max_rss_bytes <= 1.10 * (300 + 12) * 2**20
    assert 0.95 <= result.user_s + result.sys_s <= 3.0
    assert result.wall_s >= 1.0


def test_wall_time_is_the_methods_own_not_the_launchers(tmp_path):
    """From the method's fork to its exit: the launcher's interpreter start-up stays out of it,
    so it is below what the harness sees around the launcher, and no shorter than the method."""
    started = time.perf_counter()
    result = run_process(["sleep", "0.3"], cwd=tmp_path, log_path=tmp_path / "log.txt", timeout_s=60)
    outer = time.perf_counter() - started
    assert result.returncode == 0
    assert 0.3 <= result.wall_s < outer


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    # A zombie still answers kill(0); it is dead for our purposes.
    stat = Path(f"/proc/{pid}/stat")
    return stat.exists() and stat.read_text().split()[2] != "Z"


def test_peak_memory_is_the_sum_over_the_process_tree(tmp_path: Path):
    # Two children each hold 150 MiB at the same time: the tree peaks at 300 MiB (plus three
    # bare interpreters), though no single process ever holds more than 150 MiB.
    child = (
        "import sys, time\n"
        "block = bytearray(150 * 1024 * 1024)\n"
        "for i in range(0, len(block), 4096): block[i] = 1\n"
        "print('ready', flush=True); time.sleep(1.0)\n"
    )
    script = (
        "import subprocess, sys\n"
        f"procs = [subprocess.Popen([sys.executable, '-c', {child!r}]) for _ in range(2)]\n"
        "for p in procs: p.wait()\n"
    )
    result = run_process([PY, "-c", script], cwd=tmp_path, log_path=tmp_path / "log.txt", timeout_s=60)
    assert result.returncode == 0, result.log_tail()
    assert 150 * 2**20 <= result.largest_process_rss_bytes <= 1.10 * (150 + 12) * 2**20
    assert 300 * 2**20 <= result.max_rss_bytes <= 1.10 * (300 + 3 * 12) * 2**20


def test_cpu_time_counts_children_and_orphans(tmp_path: Path):
    # The method forks a helper that daemonises (its parent exits at once, so it is re-parented)
    # and spins 0.8 s of CPU; the method itself spins 0.5 s. Both count.
    spin = "import time\nend = time.process_time() + {s}\nwhile time.process_time() < end: pass\n"
    helper = f"import subprocess, sys\nsubprocess.Popen([sys.executable, '-c', {spin.format(s=0.8)!r}])\n"
    script = (
        "import subprocess, sys, time\n"
        f"subprocess.Popen([sys.executable, '-c', {helper!r}]).wait()\n"
        + spin.format(s=0.5)
        + "time.sleep(1.0)\n"
    )
    result = run_process([PY, "-c", script], cwd=tmp_path, log_path=tmp_path / "log.txt", timeout_s=60)
    assert result.returncode == 0, result.log_tail()
    assert 1.25 <= result.user_s + result.sys_s <= 3.5


def test_a_flooding_method_keeps_head_and_tail_of_its_log(tmp_path: Path):
    # 64 MiB of output against a 1 MiB cap: the log keeps the first and the last lines.
    script = (
        "import sys\n"
        "out = sys.stdout.buffer\n"
        "out.write(b'FIRST LINE\\n')\n"
        "line = b'x' * 1023 + b'\\n'\n"
        "for _ in range(64 * 1024): out.write(line)\n"
        "out.write(b'LAST LINE\\n')\n"
    )
    result = run_process([PY, "-c", script], cwd=tmp_path, log_path=tmp_path / "log.txt", timeout_s=60,
                         log_limit=2**20)
    assert result.returncode == 0
    size = (tmp_path / "log.txt").stat().st_size
    assert 2**20 <= size <= 2**20 + 200
    text = (tmp_path / "log.txt").read_bytes()
    assert text.startswith(b"FIRST LINE\n") and text.endswith(b"LAST LINE\n")
    assert result.log_bytes == 11 + 64 * 2**20 + 10
    assert f"[dynbench: {result.log_dropped_bytes} bytes".encode() in text
    assert result.log_dropped_bytes == result.log_bytes - 2**20


def test_a_killed_harness_takes_its_method_down_with_it(tmp_path: Path):
    """A SIGKILLed harness (a Dask worker, say) must not leave its method running."""
    import signal
    import subprocess

    pid_file = tmp_path / "method.pid"
    method = f"import os, time; open({str(pid_file)!r}, 'w').write(str(os.getpid())); time.sleep(120)"
    harness = subprocess.Popen([PY, "-c", (
        "import sys, pathlib\n"
        "from dynbench.adapters.process import run_process\n"
        f"run_process([sys.executable, '-c', {method!r}], cwd=pathlib.Path({str(tmp_path)!r}),"
        f" log_path=pathlib.Path({str(tmp_path / 'log.txt')!r}), timeout_s=120)\n"
    )])
    deadline = time.monotonic() + 30
    while not pid_file.exists() or not pid_file.read_text():
        assert time.monotonic() < deadline, "the method never started"
        time.sleep(0.05)
    method_pid = int(pid_file.read_text())
    harness.send_signal(signal.SIGKILL)
    harness.wait()
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline and _alive(method_pid):
        time.sleep(0.05)
    assert not _alive(method_pid)
