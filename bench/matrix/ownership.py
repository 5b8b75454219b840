"""Who runs what on a results store: run owners with a heartbeat, and leases on cells.

Every run records its owner in the ``runs`` table: host name, a node identity (the kernel's boot id
and PID namespace, so two containers with one host name differ), process id, the process's start
time, and a heartbeat (Unix time) that a thread of the runner renews every :func:`heartbeat_s`
seconds through a connection of its own. A run still marked ``running`` is **dead** when

* it was started on this node and its process is gone (or the pid now names another process), or
* its heartbeat is older than :func:`stale_after_s` seconds (default 60; a runner on another machine
  that died, or one that hangs). Clocks of machines sharing a store must agree to well within that.

The next ``uavbench run``, ``report`` or ``export`` marks a dead run ``interrupted``.

Cells are claimed before they are submitted: a row in ``leases`` (cell, run, expiry). The heartbeat
renews the leases of its run; storing a cell releases its lease, and so does the end of the run. A
runner skips the cells leased by a live run and takes a lease over once it has expired or its run is
dead, so two runners on one store (one machine or several) share the matrix and compute no cell
twice while both live. ``UAVBENCH_LEASE_S`` sets the lease (and staleness) time, for slow networks
and for the tests.
"""

from __future__ import annotations

import os
import socket
import sqlite3
import threading
import time
from collections.abc import Iterable
from typing import Any

try:
    import psutil
except ImportError:  # without it a process is judged by its pid alone
    psutil = None

DEFAULT_LEASE_S = 60.0
#: columns the runs table gains for its owner
OWNER_COLUMNS = {
    "owner_host": "TEXT",
    "owner_node": "TEXT",
    "owner_pid": "INTEGER",
    "owner_started": "REAL",
    "heartbeat_at": "REAL",
}
LEASES_SCHEMA = "CREATE TABLE IF NOT EXISTS leases (cell_key TEXT PRIMARY KEY, run_id TEXT, expires_at REAL)"


def lease_s() -> float:
    """How long a claim on a cell lasts without renewal (also how old a heartbeat may get)."""
    try:
        value = float(os.environ.get("UAVBENCH_LEASE_S", DEFAULT_LEASE_S))
    except ValueError:
        return DEFAULT_LEASE_S
    return value if value > 0 else DEFAULT_LEASE_S


def stale_after_s() -> float:
    return lease_s()


def heartbeat_s() -> float:
    return min(5.0, lease_s() / 4.0)


def _read(path: str) -> str:
    try:
        with open(path) as fh:
            return fh.read().strip()
    except OSError:
        return ""


def node_id() -> str:
    """This machine's boot and PID namespace: pids compare only within one node."""
    try:
        ns = str(os.stat("/proc/self/ns/pid").st_ino)
    except OSError:
        ns = ""
    return f"{socket.gethostname()}|{_read('/proc/sys/kernel/random/boot_id')}|{ns}"


def process_started(pid: int) -> float | None:
    if psutil is None:
        return None
    try:
        return float(psutil.Process(pid).create_time())
    except (psutil.NoSuchProcess, psutil.AccessDenied):
        return None


def process_alive(pid: int, started: float | None) -> bool:
    """The process ``pid`` exists, is no zombie, and (if known) started at ``started``."""
    if psutil is None:
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            return False
        except PermissionError:
            return True
        return True
    try:
        proc = psutil.Process(pid)
        if proc.status() == psutil.STATUS_ZOMBIE:
            return False
        return started is None or abs(proc.create_time() - started) < 1.0
    except psutil.NoSuchProcess:
        return False
    except psutil.AccessDenied:
        return True


def owner() -> dict[str, Any]:
    """This process as the owner of a run."""
    pid = os.getpid()
    return {
        "owner_host": socket.gethostname(),
        "owner_node": node_id(),
        "owner_pid": pid,
        "owner_started": process_started(pid),
        "heartbeat_at": time.time(),
    }


def is_dead(run: dict[str, Any], now: float | None = None, here: str | None = None) -> bool:
    """A run marked running whose owner is gone (see the module's docstring). A run without an
    owner (written by an older uavbench) cannot be judged and counts as alive."""
    if run.get("state") != "running":
        return False
    now = time.time() if now is None else now
    beat = run.get("heartbeat_at")
    pid = run.get("owner_pid")
    if run.get("owner_node") == (here or node_id()) and pid is not None and not _isnan(pid):
        started = run.get("owner_started")
        if not process_alive(int(pid), None if started is None or _isnan(started) else float(started)):
            return True
    return beat is not None and not _isnan(beat) and now - float(beat) > stale_after_s()


def _isnan(value: Any) -> bool:
    return isinstance(value, float) and value != value


def dead_runs(runs: Iterable[dict[str, Any]]) -> list[str]:
    here, now = node_id(), time.time()
    return [str(r["run_id"]) for r in runs if is_dead(r, now, here)]


def mark_dead(db: sqlite3.Connection) -> list[str]:
    """Mark every dead run interrupted (with the cells it stored) and free its leases; in one write
    transaction on an autocommit connection. Returns their run ids."""
    db.execute("BEGIN IMMEDIATE")
    try:
        cols = [r[1] for r in db.execute("PRAGMA table_info(runs)")]
        rows = [dict(zip(cols, r, strict=True)) for r in db.execute("SELECT * FROM runs WHERE state = 'running'")]
        dead = dead_runs(rows)
        for run_id in dead:
            beat = next(r.get("heartbeat_at") for r in rows if r["run_id"] == run_id)
            finished = time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime(beat or time.time()))
            db.execute(
                "UPDATE runs SET state = 'interrupted', finished_at = ?, "
                "cells_run = (SELECT count(*) FROM cells WHERE run_id = ?) WHERE run_id = ? AND state = 'running'",
                (finished, run_id, run_id),
            )
            db.execute("DELETE FROM leases WHERE run_id = ?", (run_id,))
        db.execute("COMMIT")
    except BaseException:
        if db.in_transaction:
            db.execute("ROLLBACK")
        raise
    return dead


def claim(
    db: sqlite3.Connection,
    run_id: str,
    keys: list[str],
    expected: dict[str, str | None],
    limit: int | None = None,
    ttl: float | None = None,
) -> tuple[list[str], list[str], list[str]]:
    """Lease up to ``limit`` of the cells ``keys`` for ``run_id``, in their order. A cell is taken
    unless a live run holds an unexpired lease on it, or it has been stored since it was planned (its
    stored ``run_id`` differs from ``expected``, None meaning "not stored"). Returns (claimed, stored
    by someone else, leased by another live run); the rest were left for want of room."""
    ttl = lease_s() if ttl is None else ttl
    limit = len(keys) if limit is None else limit
    claimed: list[str] = []
    gone: list[str] = []
    taken_by_others: list[str] = []
    now = time.time()
    db.execute("BEGIN IMMEDIATE")
    try:
        for i in range(0, len(keys), 400):
            chunk = keys[i : i + 400]
            marks = ",".join("?" * len(chunk))
            held = {
                r[0]
                for r in db.execute(
                    f"SELECT l.cell_key FROM leases l JOIN runs r ON r.run_id = l.run_id WHERE l.cell_key IN ({marks}) "
                    "AND l.run_id != ? AND l.expires_at > ? AND r.state = 'running'",
                    (*chunk, run_id, now),
                )
            }
            stored = {
                r[0]: r[1] for r in db.execute(f"SELECT cell_key, run_id FROM cells WHERE cell_key IN ({marks})", chunk)
            }
            take: list[str] = []
            for key in chunk:
                if key in stored and stored[key] != expected.get(key):
                    gone.append(key)
                elif key in held:
                    taken_by_others.append(key)
                elif len(claimed) + len(take) < limit:
                    take.append(key)
            db.executemany("INSERT OR REPLACE INTO leases VALUES (?, ?, ?)", [(k, run_id, now + ttl) for k in take])
            claimed += take
        db.execute("COMMIT")
    except BaseException:
        if db.in_transaction:
            db.execute("ROLLBACK")
        raise
    return claimed, gone, taken_by_others


class Heartbeat:
    """A thread that renews the run's heartbeat and its leases every :func:`heartbeat_s` seconds,
    through a connection of its own (the main thread may be busy for minutes in a probe or a plan).
    A failed renewal (a locked or full store) is tried again at the next beat."""

    def __init__(self, path: str, run_id: str) -> None:
        self.path = path
        self.run_id = run_id
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._beat, name="uavbench-heartbeat", daemon=True)
        self._thread.start()

    def _beat(self) -> None:
        try:
            db = sqlite3.connect(self.path, timeout=5.0, isolation_level=None, check_same_thread=False)
        except sqlite3.Error:
            return
        try:
            while not self._stop.wait(heartbeat_s()):
                now = time.time()
                try:
                    db.execute("BEGIN IMMEDIATE")
                    db.execute("UPDATE runs SET heartbeat_at = ? WHERE run_id = ?", (now, self.run_id))
                    db.execute("UPDATE leases SET expires_at = ? WHERE run_id = ?", (now + lease_s(), self.run_id))
                    db.execute("COMMIT")
                except sqlite3.Error:
                    try:
                        if db.in_transaction:
                            db.execute("ROLLBACK")
                    except sqlite3.Error:
                        pass
        finally:
            db.close()

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(10)
