"""One task, one process: run a worker with a wall-clock kill, a memory cap and crash detection.

:func:`run_isolated` is what every executor calls, in the runner's own threads or inside a Dask
worker, so isolation is the same wherever a cell runs. The outcome says how the process ended:

* ``ok``: the worker wrote its answer (which may itself say ``error`` or ``memory``);
* ``killed``: still running at the hard deadline (time limit + grace), so its process group was
  sent SIGKILL;
* ``memory``: its process tree grew past the cap (sampled), or it died of an allocation failure;
* ``crashed``: it died (a signal or an exit code) without an answer;
* ``interrupted``: the run was stopped (Ctrl-C) while it ran; such a cell is not stored.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import signal
import socket
import sys
import tempfile
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

try:
    import psutil
except ImportError:  # the sampled memory check is skipped without it; the address-space cap stays
    psutil = None

#: the worker's stderr mentions one of these when an allocation failed in native code
_MEMORY_WORDS = re.compile(r"bad_alloc|MemoryError|out of memory|Cannot allocate memory|memory exhausted", re.I)
LOG_TAIL_CHARS = 3000


@dataclass(frozen=True)
class Limits:
    """The solver's own time limit, the grace after which the process is killed, the memory cap."""

    time_limit_s: float
    grace_s: float = 10.0
    memory_mb: int | None = 4096

    @property
    def hard_limit_s(self) -> float:
        return self.time_limit_s + self.grace_s

    def to_dict(self) -> dict[str, Any]:
        return {"time_limit_s": self.time_limit_s, "grace_s": self.grace_s, "memory_mb": self.memory_mb}


class LiveProcesses:
    """The process groups an executor has running, so that a stop can end them all at once."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._pids: set[int] = set()
        self.stopping = threading.Event()

    def add(self, pid: int) -> None:
        with self._lock:
            self._pids.add(pid)

    def discard(self, pid: int) -> None:
        with self._lock:
            self._pids.discard(pid)

    def kill_all(self) -> None:
        self.stopping.set()
        with self._lock:
            pids = list(self._pids)
        for pid in pids:
            _kill_group(pid)


def _kill_group(pid: int) -> None:
    """SIGKILL the worker's process group (the worker leads it: it is started in a new session)."""
    try:
        os.killpg(pid, signal.SIGKILL)
    except (ProcessLookupError, PermissionError):
        pass


def _tree_rss_bytes(proc: Any) -> int:
    try:
        total = proc.memory_info().rss
        for child in proc.children(recursive=True):
            try:
                total += child.memory_info().rss
            except (psutil.NoSuchProcess, psutil.AccessDenied):
                pass
        return int(total)
    except (psutil.NoSuchProcess, psutil.AccessDenied):
        return 0


def _tail(path: str) -> str:
    try:
        with open(path, "rb") as fh:
            fh.seek(0, os.SEEK_END)
            size = fh.tell()
            fh.seek(max(0, size - LOG_TAIL_CHARS))
            return fh.read().decode("utf-8", "replace")
    except OSError:
        return ""


def _child_env(threads: int) -> dict[str, str]:
    env = dict(os.environ)
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMEXPR_NUM_THREADS"):
        env[var] = str(threads)
    env["MALLOC_ARENA_MAX"] = "2"  # fewer glibc arenas: less address space under the cap
    env["PYTHONFAULTHANDLER"] = "1"  # a native crash leaves a Python traceback in the log
    env.pop("PYTHONSTARTUP", None)
    return env


def run_isolated(
    task: dict[str, Any],
    limits: Limits,
    live: LiveProcesses | None = None,
    stop_check: Callable[[], bool] | None = None,
) -> dict[str, Any]:
    """Run one task in a fresh worker process and report how it ended (never raises for the task's
    own failures)."""
    workdir = tempfile.mkdtemp(prefix="uavbench-task-")
    task_path = os.path.join(workdir, "task.json")
    result_path = os.path.join(workdir, "result.json")
    log_path = os.path.join(workdir, "log.txt")
    threads = int(task.get("threads", 1))
    full = dict(task, parent_pid=os.getpid(), hard_limit_s=limits.hard_limit_s, memory_mb=limits.memory_mb)
    with open(task_path, "w") as fh:
        json.dump(full, fh)
    outcome = "ok"
    peak_sampled = 0
    start = time.monotonic()
    import subprocess

    with open(log_path, "wb") as log:
        proc = subprocess.Popen(
            [sys.executable, "-m", "uavbench.matrix.worker", task_path, result_path],
            stdin=subprocess.DEVNULL, stdout=log, stderr=subprocess.STDOUT, cwd=workdir,
            env=_child_env(threads), start_new_session=True,
        )
    if live is not None:
        live.add(proc.pid)
    ps = None
    if psutil is not None:
        try:
            ps = psutil.Process(proc.pid)
        except psutil.NoSuchProcess:
            ps = None
    cap = None if not limits.memory_mb else limits.memory_mb * 1024 * 1024
    status = 0
    rusage = None
    delay = 0.002
    next_sample = 0.0
    next_stop_check = 0.0
    try:
        while True:
            pid, status, rusage = os.wait4(proc.pid, os.WNOHANG)
            if pid:
                break
            now = time.monotonic()
            elapsed = now - start
            if elapsed > limits.hard_limit_s:
                outcome = "killed"
                _kill_group(proc.pid)
                break
            if (live is not None and live.stopping.is_set()) or (
                stop_check is not None and now >= next_stop_check and stop_check()
            ):
                outcome = "interrupted"
                _kill_group(proc.pid)
                break
            if stop_check is not None and now >= next_stop_check:
                next_stop_check = now + 1.0
            if ps is not None and now >= next_sample:
                rss = _tree_rss_bytes(ps)
                peak_sampled = max(peak_sampled, rss)
                if cap is not None and rss > cap:
                    outcome = "memory"
                    _kill_group(proc.pid)
                    break
                next_sample = now + 0.1
            time.sleep(delay)
            delay = min(delay * 1.5, 0.05)
        if outcome != "ok":
            _, status, rusage = os.wait4(proc.pid, 0)
        else:
            _kill_group(proc.pid)  # whatever the worker left behind in its group
    finally:
        proc.returncode = 0  # reaped above; keep Popen from waiting again
        if live is not None:
            live.discard(proc.pid)
    wall = time.monotonic() - start
    exit_code = os.WEXITSTATUS(status) if os.WIFEXITED(status) else None
    sig = os.WTERMSIG(status) if os.WIFSIGNALED(status) else None
    payload = None
    if os.path.exists(result_path):
        try:
            with open(result_path) as fh:
                payload = json.load(fh)
        except (OSError, ValueError):
            payload = None
    log_tail = _tail(log_path)
    if payload is not None and outcome in ("killed", "memory"):
        outcome = "ok"  # the answer was complete before the kill landed
    if payload is None and outcome == "ok":
        outcome = "memory" if _MEMORY_WORDS.search(log_tail) else "crashed"
    if payload is not None and payload.get("status") == "memory":
        outcome = "memory"
    peak_child = (rusage.ru_maxrss / 1024.0) if rusage is not None else 0.0  # KiB on Linux
    shutil.rmtree(workdir, ignore_errors=True)
    return {
        "outcome": outcome,
        "payload": payload,
        "exit_code": exit_code,
        "signal": sig,
        "wall_time_s": wall,
        "peak_rss_mb": max(peak_child, peak_sampled / (1024.0 * 1024.0)),
        "log_tail": log_tail,
        "host": socket.gethostname(),
        "worker_pid": proc.pid,
        "limits": limits.to_dict(),
    }
