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
from typing import Any

from uavbench.matrix.tasks import Launch, Limits, Task, TaskOutcome

try:
    import psutil
except ImportError:  # the sampled memory check is skipped without it; the address-space cap stays
    psutil = None

#: the worker's stderr mentions one of these when an allocation failed in native code
_MEMORY_WORDS = re.compile(r"bad_alloc|MemoryError|out of memory|Cannot allocate memory|memory exhausted", re.I)
LOG_TAIL_CHARS = 3000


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


def fork_available() -> bool:
    """Cells can be forked from the fork server here (POSIX with fork)."""
    return hasattr(os, "fork") and sys.platform != "darwin" and os.name == "posix"


class _Spawned:
    """A worker started as a fresh interpreter (``python -m uavbench.matrix.worker``), our child."""

    def __init__(self, task_path: str, result_path: str, log_path: str, workdir: str, threads: int) -> None:
        import subprocess

        with open(log_path, "wb") as log:
            self.proc = subprocess.Popen(
                [sys.executable, "-m", "uavbench.matrix.worker", task_path, result_path],
                stdin=subprocess.DEVNULL,
                stdout=log,
                stderr=subprocess.STDOUT,
                cwd=workdir,
                env=_child_env(threads),
                start_new_session=True,
            )
        self.pid = self.proc.pid
        self.status: int | None = None
        self.rusage: Any = None

    def wait(self, timeout: float) -> bool:
        """True once the worker has ended (and is reaped)."""
        end = time.monotonic() + timeout
        delay = 0.002
        while True:
            pid, status, rusage = os.wait4(self.pid, os.WNOHANG)
            if pid:
                self.status, self.rusage = status, rusage
                self.proc.returncode = 0  # reaped here; keep Popen from waiting again
                return True
            if time.monotonic() >= end:
                return False
            time.sleep(min(delay, max(0.0, end - time.monotonic())))
            delay = min(delay * 2, 0.02)

    def reap(self) -> None:
        if self.status is None:
            _, self.status, self.rusage = os.wait4(self.pid, 0)
            self.proc.returncode = 0

    def ending(self) -> tuple[int | None, int | None, float]:
        status = self.status or 0
        exit_code = os.WEXITSTATUS(status) if os.WIFEXITED(status) else None
        sig = os.WTERMSIG(status) if os.WIFSIGNALED(status) else None
        peak = self.rusage.ru_maxrss / 1024.0 if self.rusage is not None else 0.0  # KiB on Linux
        return exit_code, sig, peak


class _Forked:
    """A worker forked from the fork server (:mod:`uavbench.matrix.zygote`), which reports its end."""

    def __init__(self, task_path: str, result_path: str, log_path: str) -> None:
        from uavbench.matrix.zygote import Zygote

        self.waiter = Zygote.get().start(task_path, result_path, log_path)
        assert self.waiter.pid is not None
        self.pid = self.waiter.pid

    def wait(self, timeout: float) -> bool:
        return self.waiter.ended.wait(timeout)

    def reap(self) -> None:
        self.waiter.ended.wait(30)

    def ending(self) -> tuple[int | None, int | None, float]:
        w = self.waiter
        if w.lost or w.status is None:
            return None, None, 0.0
        exit_code = os.WEXITSTATUS(w.status) if os.WIFEXITED(w.status) else None
        sig = os.WTERMSIG(w.status) if os.WIFSIGNALED(w.status) else None
        return exit_code, sig, w.maxrss_kb / 1024.0


def _kill_worker(pid: int) -> None:
    """SIGKILL the worker's process group, or the worker alone if it has not made its group yet."""
    try:
        os.killpg(pid, signal.SIGKILL)
        return
    except (ProcessLookupError, PermissionError):
        pass
    try:
        os.kill(pid, signal.SIGKILL)
    except (ProcessLookupError, PermissionError):
        pass


def _stopped(live: LiveProcesses | None, stop_check: Callable[[], bool] | None) -> bool:
    """The run was stopped: a worker that died without an answer meanwhile was killed by the stop."""
    if live is not None and live.stopping.is_set():
        return True
    try:
        return bool(stop_check is not None and stop_check())
    except Exception:  # a stop flag that cannot be read says nothing
        return False


def run_isolated(
    task: Task,
    limits: Limits,
    live: LiveProcesses | None = None,
    stop_check: Callable[[], bool] | None = None,
    mode: str = "auto",
) -> TaskOutcome:
    """Run one task in a worker process of its own and report how it ended (never raises for the
    task's own failures). ``mode``: ``fork`` (from the fork server), ``spawn`` (a fresh interpreter)
    or ``auto`` (the environment variable UAVBENCH_ISOLATION if set, else fork where possible)."""
    if mode == "auto":
        mode = os.environ.get("UAVBENCH_ISOLATION", "auto")
    if mode not in ("fork", "spawn"):
        mode = "fork" if fork_available() else "spawn"
    workdir = tempfile.mkdtemp(prefix="uavbench-task-")
    task_path = os.path.join(workdir, "task.json")
    result_path = os.path.join(workdir, "result.json")
    log_path = os.path.join(workdir, "log.txt")
    threads = int(task.threads)
    _write_task(task_path, task, limits, mode)
    outcome = "ok"
    peak_sampled = 0
    start = time.monotonic()
    worker: _Spawned | _Forked
    if mode == "fork":
        from uavbench.matrix.zygote import ZygoteLost

        try:
            worker = _Forked(task_path, result_path, log_path)
        except ZygoteLost:
            mode = "spawn"
            _write_task(task_path, task, limits, mode)
    if mode == "spawn":
        worker = _Spawned(task_path, result_path, log_path, workdir, threads)
    if live is not None:
        live.add(worker.pid)
    ps = None
    if psutil is not None:
        try:
            ps = psutil.Process(worker.pid)
        except psutil.NoSuchProcess:
            ps = None
    cap = None if not limits.memory_mb else limits.memory_mb * 1024 * 1024
    next_stop_check = 0.0
    try:
        while True:
            now = time.monotonic()
            left = limits.hard_limit_s - (now - start)
            if worker.wait(max(0.0, min(0.1, left))):
                break
            now = time.monotonic()
            if now - start > limits.hard_limit_s:
                outcome = "killed"
                break
            if live is not None and live.stopping.is_set():
                outcome = "interrupted"
                break
            if stop_check is not None and now >= next_stop_check:
                next_stop_check = now + 1.0
                if stop_check():
                    outcome = "interrupted"
                    break
            if ps is not None:
                rss = _tree_rss_bytes(ps)
                peak_sampled = max(peak_sampled, rss)
                if cap is not None and rss > cap:
                    outcome = "memory"
                    break
        if outcome != "ok":
            _kill_worker(worker.pid)
            worker.reap()
        else:
            _kill_group(worker.pid)  # whatever the worker left behind in its group
    finally:
        if live is not None:
            live.discard(worker.pid)
    wall = time.monotonic() - start
    exit_code, sig, peak_child = worker.ending()
    payload = None
    if os.path.exists(result_path):
        try:
            with open(result_path) as fh:
                payload = json.load(fh)
        except (OSError, ValueError):
            payload = None
    log_tail = _tail(log_path)
    if payload is None and outcome == "ok" and _stopped(live, stop_check):
        outcome = "interrupted"  # ended by the run's own stop (its SIGKILL), not by a fault of its own
    if payload is not None and outcome in ("killed", "memory"):
        outcome = "ok"  # the answer was complete before the kill landed
    if payload is None and outcome == "ok":
        outcome = "memory" if _MEMORY_WORDS.search(log_tail) else "crashed"
    if payload is not None and payload.get("status") == "memory":
        outcome = "memory"
    if payload is not None:
        peak_child = max(peak_child, float((payload.get("worker_timing") or {}).get("max_rss_mb") or 0.0))
    shutil.rmtree(workdir, ignore_errors=True)
    return TaskOutcome(
        outcome=outcome,
        payload=payload,
        exit_code=exit_code,
        signal=sig,
        wall_time_s=wall,
        peak_rss_mb=max(peak_child, peak_sampled / (1024.0 * 1024.0)),
        log_tail=log_tail,
        host=socket.gethostname(),
        worker_pid=worker.pid,
        isolation=mode,
        limits=limits.to_dict(),
    )


def _write_task(path: str, task: Task, limits: Limits, mode: str) -> None:
    """The task file the worker reads: the task with how it is launched."""
    launch = Launch(
        hard_limit_s=limits.hard_limit_s,
        memory_mb=limits.memory_mb,
        isolation=mode,
        parent_pid=os.getpid() if mode == "spawn" else None,
    )
    with open(path, "w") as fh:
        json.dump(task.with_launch(launch).to_dict(), fh)
