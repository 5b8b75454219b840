"""Run owners and cell leases with real runner processes: a SIGKILLed run is recognised as dead
and marked interrupted (so a complete resume reports a complete store), two runners on one store
share the matrix without computing a cell twice, and a runner that stops answering (SIGSTOP) loses
its leases once they expire."""

from __future__ import annotations

import os
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

from tests.bench.test_matrix_stop import CELLS, HONEST, STOP_CONFIG

REPORT_COMPLETE = "store complete"


def _query(db: Path, sql: str) -> list[tuple]:
    con = sqlite3.connect(f"file:{db}?mode=ro", uri=True, timeout=30)
    try:
        return con.execute(sql).fetchall()
    except sqlite3.OperationalError:
        return []
    finally:
        con.close()


def _uavbench(*args: str, env: dict[str, str] | None = None) -> subprocess.Popen[str]:
    return subprocess.Popen(
        [sys.executable, "-m", "uavbench", *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env
    )


#: twice the slow cells of the stop matrix, so that two runners started together overlap for long
SHARED_CONFIG = STOP_CONFIG.replace("lambdas = [0.25, 0.75]", "lambdas = [0.2, 0.4, 0.6, 0.8]")
SHARED_CELLS = 2 * CELLS


def _setup(tmp_path: Path, text: str = STOP_CONFIG, **env: str) -> tuple[Path, Path, Path, dict[str, str]]:
    config = tmp_path / "stop.toml"
    config.write_text(text)
    marks = tmp_path / "marks"
    marks.mkdir()
    return config, tmp_path / "shared.sqlite", marks, dict(os.environ, UAVBENCH_TEST_SLOW_MARK=str(marks), **env)


def _run(config: Path, db: Path, env: dict[str, str]) -> subprocess.Popen[str]:
    return _uavbench("run", str(config), "--db", str(db), "--jobs", "2", "-q", "--revision", "owner-test", env=env)


def _until(proc: subprocess.Popen[str], ready, timeout: float = 120) -> None:  # type: ignore[no-untyped-def]
    end = time.monotonic() + timeout
    while not ready():
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() < end, "timed out"
        time.sleep(0.05)


def _stop_outside_a_transaction(proc: subprocess.Popen[str], db: Path, tries: int = 200) -> set[str]:
    """SIGSTOP ``proc`` at a moment it holds no write lock on ``db`` and holds some lease; the cells
    it holds then. A runner stopped inside one of its (millisecond) write transactions keeps
    SQLite's lock, which no lease can take back, and one stopped between two cells holds nothing
    to take over; neither is what the lease test is about, so such a stop is undone and tried
    again. (The leases are read at the stop: those read before it may have been stored since.)"""
    for _ in range(tries):
        proc.send_signal(signal.SIGSTOP)
        probe = sqlite3.connect(db, timeout=0.2, isolation_level=None)
        try:
            probe.execute("BEGIN IMMEDIATE")
            held = {k for (k,) in probe.execute("SELECT cell_key FROM leases")}
            probe.execute("ROLLBACK")
            if held:
                return held
        except sqlite3.OperationalError:
            pass
        finally:
            probe.close()
        proc.send_signal(signal.SIGCONT)
        time.sleep(0.05)
    raise AssertionError(f"the runner held the store's write lock, or no lease, at each of {tries} stops")


def _stored_once(db: Path, cells: int = CELLS) -> None:
    final = _query(db, "SELECT cell_key, status FROM cells")
    assert len(final) == cells and len({k for k, _ in final}) == cells
    assert {s for _, s in final} <= HONEST


def test_a_killed_run_is_marked_interrupted_and_a_complete_resume_reports_complete(tmp_path):
    config, db, marks, env = _setup(tmp_path)
    first = _run(config, db, env)
    _until(first, lambda: any(marks.iterdir()))
    first.send_signal(signal.SIGKILL)
    first.wait(10)
    assert _query(db, "SELECT state FROM runs") == [("running",)]  # what the killed runner left
    export = _uavbench("run", "--db", str(db), "--export-only", "--export", str(tmp_path / "cells.csv"))
    assert export.wait(120) == 0, export.communicate()
    ((state, cells_run),) = _query(db, "SELECT state, cells_run FROM runs")
    assert state == "interrupted" and cells_run == _query(db, "SELECT count(*) FROM cells")[0][0]
    resume = _run(config, db, env)
    out, err = resume.communicate(timeout=180)
    assert resume.returncode == 0, err
    _stored_once(db)
    report = _uavbench("report", "--db", str(db), "-o", str(tmp_path / "report"), "-q")
    out, err = report.communicate(timeout=300)
    assert report.returncode == 0, err
    assert REPORT_COMPLETE in out and "partial" not in out + err, out + err
    assert "another run of the same matrix and code completed it" in (tmp_path / "report" / "report.md").read_text()


def test_two_runners_on_one_store_share_the_matrix(tmp_path):
    config, db, marks, env = _setup(tmp_path, SHARED_CONFIG)
    a = _run(config, db, env)
    b = _run(config, db, env)
    out_a, err_a = a.communicate(timeout=240)
    out_b, err_b = b.communicate(timeout=240)
    assert a.returncode == 0 and b.returncode == 0, err_a + err_b
    _stored_once(db, SHARED_CELLS)
    assert len(list(marks.iterdir())) == 8  # each slow cell computed by one runner, once
    assert "stored meanwhile by another run" not in out_a + out_b  # no cell computed twice
    stored = [int(o.split(" cells stored this run")[0].rsplit(" ", 1)[-1]) for o in (out_a, out_b)]
    others = [
        int(o.split(" cells were run by another runner")[0].rsplit("\n", 1)[-1]) if "another runner" in o else 0
        for o in (out_a, out_b)
    ]
    before = [int(o.split(" already stored, ")[0].rsplit(" ", 1)[-1]) for o in (out_a, out_b)]  # at its start
    total = SHARED_CELLS
    assert sum(stored) == total, (out_a, out_b)
    assert all(stored[i] + others[i] + before[i] == total for i in (0, 1)), (out_a, out_b)
    assert min(stored) >= 1, stored  # shared: neither runner leased the whole matrix at once
    assert _query(db, "SELECT count(*) FROM leases") == [(0,)]
    assert {s for (s,) in _query(db, "SELECT state FROM runs")} == {"complete"}


def test_a_silent_runner_loses_its_leases_when_they_expire(tmp_path):
    config, db, marks, env = _setup(tmp_path, UAVBENCH_LEASE_S="3")
    stuck = _run(config, db, env)
    _until(stuck, lambda: any(marks.iterdir()))
    assert _query(db, "SELECT cell_key FROM leases")
    held = _stop_outside_a_transaction(stuck, db)  # alive, but no heartbeat: like a hung runner or a lost machine
    try:
        taker = _run(config, db, env)
        out, err = taker.communicate(timeout=240)
        assert taker.returncode == 0, err
        export = _uavbench("run", "--db", str(db), "--export-only", "--export", str(db.with_suffix(".csv")), env=env)
        assert export.wait(120) == 0, export.communicate()
        states = dict(_query(db, "SELECT state, count(*) FROM runs GROUP BY state"))
        assert states == {"interrupted": 1, "complete": 1}  # no heartbeat for 3 s: the stuck run is dead
        _stored_once(db)
        took = _query(
            db, "SELECT cell_key FROM cells WHERE run_id = (SELECT run_id FROM runs ORDER BY started_at DESC LIMIT 1)"
        )
        assert held <= {k for (k,) in took}  # the cells the stuck runner held were taken over
    finally:
        stuck.send_signal(signal.SIGKILL)
        stuck.wait(10)
