"""A fork server for cells: one clean interpreter that imports the common modules once and forks a
fresh worker process per task, so a trivial cell costs milliseconds instead of an interpreter start.

The server (``python -m uavbench.matrix.zygote``) is single-threaded and loads no solver library, so
forking it is safe and every cell still imports its own solver in its own process. It reads requests
on stdin and answers on stdout, one JSON object a line:

* request ``{"id": N, "task": PATH, "result": PATH, "log": PATH}`` -> ``{"id": N, "pid": PID}``;
* when a worker ends: ``{"exit": PID, "status": WAITSTATUS, "maxrss_kb": KB}``.

It ends, killing its workers, when stdin closes (the runner is gone); each worker also has the kernel
kill it when the server dies (PR_SET_PDEATHSIG) and a watchdog of its own.

The server starts in an empty private directory with neither that directory nor ``''`` on its
``sys.path``: whatever lies in the runner's working directory (a folder named ``uavbench``, say)
is never imported in place of the installed package.

:class:`Zygote` is the client side: one per process, started on first use, thread-safe.
"""

from __future__ import annotations

import itertools
import json
import os
import select
import signal
import subprocess
import sys
import tempfile
import threading
from typing import Any

#: run by ``python -c``: drop the working directory from sys.path before anything is imported
_BOOT = (
    "import os, sys; here = os.getcwd(); "
    "sys.path[:] = [p for p in sys.path if p not in ('', '.') and os.path.abspath(p) != here]; "
    "from uavbench.matrix.zygote import _serve; _serve(home=here)"
)


def _serve(home: str | None = None) -> None:
    """Serve until stdin closes; then kill the workers left and remove ``home`` (the private
    directory the server was started in, empty)."""
    import uavbench.matrix._preload  # noqa: F401  (the point of the server)
    from uavbench.matrix.worker import forked_entry

    wake_r, wake_w = os.pipe()
    os.set_blocking(wake_w, False)
    signal.set_wakeup_fd(wake_w)
    signal.signal(signal.SIGCHLD, lambda *_: None)
    out = os.fdopen(1, "w", buffering=1)
    children: set[int] = set()

    def reap() -> None:
        while children:
            try:
                pid, status, rusage = os.wait4(-1, os.WNOHANG)
            except ChildProcessError:
                return
            if pid == 0:
                return
            children.discard(pid)
            out.write(json.dumps({"exit": pid, "status": status, "maxrss_kb": rusage.ru_maxrss}) + "\n")

    try:
        _loop(out, children, reap, wake_r, wake_w, forked_entry)
    finally:
        for pid in list(children):
            try:
                os.killpg(pid, signal.SIGKILL)
            except (ProcessLookupError, PermissionError):
                pass
        if home is not None:
            try:
                os.rmdir(home)
            except OSError:
                pass


def _loop(out: Any, children: set[int], reap: Any, wake_r: int, wake_w: int, forked_entry: Any) -> None:
    pending = b""
    while True:
        ready, _, _ = select.select([0, wake_r], [], [], 1.0)
        if wake_r in ready:
            try:
                os.read(wake_r, 4096)
            except BlockingIOError:
                pass
        reap()
        if 0 not in ready:
            continue
        chunk = os.read(0, 65536)
        if not chunk:
            break
        pending += chunk
        while b"\n" in pending:
            line, pending = pending.split(b"\n", 1)
            req = json.loads(line)
            pid = os.fork()
            if pid == 0:  # the worker
                try:
                    signal.set_wakeup_fd(-1)
                    signal.signal(signal.SIGCHLD, signal.SIG_DFL)
                    for fd in (wake_r, wake_w, 0):
                        os.close(fd)
                    forked_entry(req["task"], req["result"], req["log"])
                finally:
                    os._exit(70)
            children.add(pid)
            out.write(json.dumps({"id": req["id"], "pid": pid}) + "\n")


class ZygoteLost(RuntimeError):
    """The fork server ended (or could not start)."""


class _Waiter:
    def __init__(self) -> None:
        self.started = threading.Event()
        self.ended = threading.Event()
        self.pid: int | None = None
        self.status: int | None = None
        self.maxrss_kb = 0
        self.lost = False


class Zygote:
    _instance: Zygote | None = None
    _instance_lock = threading.Lock()

    def __init__(self) -> None:
        env = dict(os.environ)
        for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMEXPR_NUM_THREADS"):
            env[var] = "1"  # the server must stay single-threaded to fork safely
        env["MALLOC_ARENA_MAX"] = "2"
        env.pop("PYTHONSTARTUP", None)
        self.home = tempfile.mkdtemp(prefix="uavbench-zygote-")  # neutral: empty, ours alone
        self.proc = subprocess.Popen(
            [sys.executable, "-c", _BOOT],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            cwd=self.home,
            stderr=subprocess.DEVNULL,
            env=env,
            text=True,
            bufsize=1,
            start_new_session=True,
        )
        self._lock = threading.Lock()
        self._ids = itertools.count(1)
        self._by_id: dict[int, _Waiter] = {}
        self._by_pid: dict[int, _Waiter] = {}
        self._early_exits: dict[int, tuple[int, int]] = {}
        self.alive = True
        threading.Thread(target=self._read, name="uavbench-zygote", daemon=True).start()

    @classmethod
    def get(cls) -> Zygote:
        with cls._instance_lock:
            if cls._instance is None or not cls._instance.alive:
                cls._instance = Zygote()
            return cls._instance

    def _read(self) -> None:
        assert self.proc.stdout is not None
        for line in self.proc.stdout:
            try:
                msg = json.loads(line)
            except ValueError:
                continue
            with self._lock:
                if "id" in msg:
                    w = self._by_id.pop(msg["id"], None)
                    if w is None:
                        continue
                    w.pid = int(msg["pid"])
                    self._by_pid[w.pid] = w
                    early = self._early_exits.pop(w.pid, None)
                    w.started.set()
                    if early is not None:
                        w.status, w.maxrss_kb = early
                        self._by_pid.pop(w.pid, None)
                        w.ended.set()
                elif "exit" in msg:
                    pid = int(msg["exit"])
                    w = self._by_pid.pop(pid, None)
                    if w is None:
                        self._early_exits[pid] = (int(msg["status"]), int(msg.get("maxrss_kb", 0)))
                        continue
                    w.status, w.maxrss_kb = int(msg["status"]), int(msg.get("maxrss_kb", 0))
                    w.ended.set()
        with self._lock:
            self.alive = False
            for w in list(self._by_id.values()) + list(self._by_pid.values()):
                w.lost = True
                w.started.set()
                w.ended.set()
            self._by_id.clear()
            self._by_pid.clear()

    def start(self, task_path: str, result_path: str, log_path: str, timeout: float = 60.0) -> _Waiter:
        w = _Waiter()
        with self._lock:
            if not self.alive:
                raise ZygoteLost("the fork server has ended")
            rid = next(self._ids)
            self._by_id[rid] = w
            assert self.proc.stdin is not None
            try:
                self.proc.stdin.write(
                    json.dumps({"id": rid, "task": task_path, "result": result_path, "log": log_path}) + "\n"
                )
                self.proc.stdin.flush()
            except (BrokenPipeError, OSError) as exc:
                self._by_id.pop(rid, None)
                self.alive = False
                raise ZygoteLost(f"the fork server is gone: {exc}") from None
        if not w.started.wait(timeout) or w.lost or w.pid is None:
            raise ZygoteLost("the fork server did not start the worker")
        return w

    def close(self) -> None:
        try:
            if self.proc.stdin is not None:
                self.proc.stdin.close()
            self.proc.wait(10)
        except (OSError, subprocess.TimeoutExpired):
            self.proc.kill()
        try:
            os.rmdir(self.home)
        except OSError:
            pass


if __name__ == "__main__":
    _serve()  # ends when stdin closes: the runner has finished or died (even by SIGKILL)
