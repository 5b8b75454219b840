"""The benchmark matrix with real processes: isolation and fault statuses, the durable store under
SIGKILL and Ctrl-C, resume, the cross-route check, export, and the CLI's one-line errors."""

from __future__ import annotations

import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

from uavbench.matrix.config import parse_config
from uavbench.matrix.crosscheck import check_group
from uavbench.matrix.runner import RunOptions, run_matrix

FAULTY = Path(__file__).with_name("faulty_solvers.py")


def uavbench(*args: str, timeout: float = 180) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "uavbench", *args], capture_output=True, text=True, timeout=timeout)


def start(*args: str) -> subprocess.Popen[str]:
    return subprocess.Popen(
        [sys.executable, "-m", "uavbench", *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )


def rows(db: Path, sql: str = "SELECT cell_key, status, run_id, finished_at FROM cells") -> list[tuple]:
    con = sqlite3.connect(f"file:{db}?mode=ro", uri=True, timeout=30)
    try:
        return con.execute(sql).fetchall()
    finally:
        con.close()


def count(db: Path) -> int:
    if not db.exists():
        return 0
    try:
        return rows(db, "SELECT count(*) FROM cells")[0][0]
    except sqlite3.OperationalError:  # the table is not made yet
        return 0


def ran(db: Path) -> int:
    """Stored cells that a worker process actually ran (not the not_applicable ones)."""
    try:
        return rows(db, "SELECT count(*) FROM cells WHERE wall_time_s > 0")[0][0]
    except sqlite3.OperationalError:
        return 0


def wait_for_rows(db: Path, n: int, proc: subprocess.Popen[str], timeout: float = 90, executed: int = 1) -> int:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        have = count(db)
        if have >= n and ran(db) >= executed:
            return have
        assert proc.poll() is None, proc.communicate()
        time.sleep(0.2)
    raise AssertionError(f"fewer than {n} cells stored after {timeout} s")


def descendants(pid: int) -> list[int]:
    import psutil

    try:
        return [p.pid for p in psutil.Process(pid).children(recursive=True)]
    except psutil.NoSuchProcess:
        return []


def assert_gone(pids: list[int], timeout: float = 15) -> None:
    import psutil

    end = time.monotonic() + timeout
    alive = pids
    while time.monotonic() < end:
        alive = []
        for pid in pids:
            try:
                if psutil.Process(pid).status() != psutil.STATUS_ZOMBIE:
                    alive.append(pid)
            except psutil.NoSuchProcess:
                pass
        if not alive:
            return
        time.sleep(0.2)
    raise AssertionError(f"processes still running after the runner died: {alive}")


def planned(config: str, tmp_path: Path) -> int:
    proc = uavbench("run", config, "--db", str(tmp_path / "plan.sqlite"), "--dry-run", "-q")
    assert proc.returncode == 0, proc.stderr
    line = proc.stdout.strip().splitlines()[-1]
    return int(line.split(":")[1].split("cells")[0])


# --------------------------------------------------------------------------- configs (see also test_matrix_config.py)


def test_cli_bad_config_is_one_line(tmp_path):
    proc = uavbench("run", str(tmp_path / "missing.toml"), "--db", str(tmp_path / "x.sqlite"))
    assert proc.returncode == 2
    assert proc.stderr.strip().count("\n") == 0 and "not found" in proc.stderr and "Traceback" not in proc.stderr


# --------------------------------------------------------------------------- cross-route check


def test_cross_check_rules():
    def row(key, status, cost, bound=None, form="f"):
        return {
            "cell_key": key,
            "run_status": status,
            "optimised_cost": cost,
            "optimised_bound": bound,
            "formulation": form,
            "solver": key,
            "repeat": 0,
        }

    ok, found = check_group([row("a", "optimal", 1.0, 1.0), row("b", "optimal", 1.0 + 1e-9, 1.0)])
    assert not found and ok["a"]["status"] == ok["b"]["status"] == "optimal"
    # b claims optimality with a worse answer than a's checked one
    out, found = check_group(
        [row("a", "optimal", 1.0, 1.0), row("b", "optimal", 1.1, 1.1), row("c", "time_limit", 1.05, 0.5)]
    )
    assert out["b"]["status"] == "mismatch" and out["a"]["status"] == "optimal"
    assert out["c"]["status"] == "time_limit"
    # c proves a bound above a checked solution: c's bound is wrong
    out, found = check_group([row("a", "feasible", 1.0), row("c", "time_limit", 1.3, 1.2)])
    assert out["c"]["status"] == "mismatch" and out["a"]["status"] == "feasible"
    assert {d.kind for d in found} == {"bound_above_solution"}
    # failed cells are neither evidence nor judged
    out, _ = check_group([row("a", "crashed", None), row("b", "optimal", 2.0, 2.0)])
    assert out["a"]["status"] == "crashed" and out["b"]["status"] == "optimal"


# --------------------------------------------------------------------------- faults


FAULT_CONFIG = f"""
name = "faults"
time_limit_s = 1
grace_s = 4
memory_mb = 1200
lambdas = [0.5]
formulations = ["flow-strong", "dp"]
solvers = ["highs", "crashing", "hanging", "memory-hog", "lying"]

[[instances]]
name = "tiny"
sensors = 4
seeds = [1]

[extra_solvers]
crashing = "{FAULTY}:CrashingAdapter"
hanging = "{FAULTY}:HangingAdapter"
memory-hog = "{FAULTY}:MemoryHogAdapter"
lying = "{FAULTY}:LyingAdapter"
"""


def test_faulty_solvers_get_their_status_and_the_rest_finishes(tmp_path):
    db = tmp_path / "faults.sqlite"
    cfg = parse_config(FAULT_CONFIG, "faults.toml", tmp_path)
    t0 = time.monotonic()
    report = run_matrix(cfg, db, RunOptions(jobs=2, progress=False, revision="faults-test"))
    elapsed = time.monotonic() - t0
    by_route = {(r["formulation"], r["solver"]): r for r in report.rows}
    assert by_route[("dp", "none")]["status"] == "optimal"
    assert by_route[("flow-strong", "highs")]["status"] == "optimal"
    crashed = by_route[("flow-strong", "crashing")]
    assert crashed["status"] == "crashed" and "SIGABRT" in crashed["message"]
    assert "Fatal Python error" in (crashed["log_tail"] or "") or crashed["signal"] == signal.SIGABRT
    hung = by_route[("flow-strong", "hanging")]
    assert hung["status"] == "killed"
    # killed within the grace period: hard deadline = time limit + grace = 5 s
    assert 5.0 <= hung["wall_time_s"] <= 5.0 + 1.5, hung["wall_time_s"]
    assert "time limit 1 s + grace 4 s" in hung["message"]
    hog = by_route[("flow-strong", "memory-hog")]
    assert hog["status"] == "memory", hog["message"]
    # the liar's arithmetic checks out, but the exact routes contradict it: a mismatch, listed
    liar = by_route[("flow-strong", "lying")]
    assert liar["run_status"] == "optimal" and liar["status"] == "mismatch"
    assert not liar["cross_check"]["agrees"] and liar["cross_check"]["compared_with"] >= 2
    kinds = {(d["kind"], d["cell_key"]) for d in report.disagreements}
    assert ("worse_than_other", liar["cell_key"]) in kinds
    assert by_route[("flow-strong", "highs")]["cross_check"]["agrees"]
    assert report.mismatches == 1
    assert elapsed < 30
    # every row has its context
    for r in report.rows:
        assert r["instance_hash"] and r["code_revision"] == "faults-test" and r["cpu_model"]
        assert r["packages"]["numpy"] and r["threads"] == 1
    # resume with --rerun failed runs exactly the three failures again
    again = run_matrix(cfg, db, RunOptions(jobs=2, progress=False, revision="faults-test", rerun="failed"))
    assert again.to_run == 4 and again.stored == 4  # the three failures and the mismatch
    assert count(db) == len(report.rows)


# --------------------------------------------------------------------------- durability


def test_sigkill_mid_matrix_then_resume_stores_every_cell_once(tmp_path):
    db = tmp_path / "smoke.sqlite"
    total = planned("smoke", tmp_path)
    args = ("run", "smoke", "--db", str(db), "--jobs", "2", "--revision", "kill-test", "-q")
    proc = start(*args)
    wait_for_rows(db, 6, proc, executed=3)
    children = descendants(proc.pid)
    assert children, "the runner should have worker processes"
    proc.send_signal(signal.SIGKILL)
    proc.wait(10)
    assert_gone(children)  # no solver outlives the runner
    con = sqlite3.connect(db)
    assert con.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
    con.close()
    first = rows(db)
    assert 6 <= len(first) < total
    assert all(status and finished for _, status, _, finished in first)  # no half-written row
    done = uavbench(*args)
    assert done.returncode in (0, 4), done.stderr
    final = rows(db)
    keys = [k for k, *_ in final]
    assert len(keys) == total and len(set(keys)) == total
    before = {k: run for k, _, run, _ in first}
    assert all(before[k] == run for k, _, run, _ in final if k in before)  # stored cells were not run again
    # the cells a solver cannot take are stored as not_applicable with a reason, never run
    na = rows(db, "SELECT message, wall_time_s FROM cells WHERE status = 'not_applicable'")
    assert all(msg and wall == 0.0 for msg, wall in na if "lazy" in msg)
    third = uavbench(*args)
    assert "0 cells stored this run" in third.stdout and count(db) == total
    # export for sharing
    csv, parquet = tmp_path / "cells.csv", tmp_path / "cells.parquet"
    out = uavbench("run", "--db", str(db), "--export-only", "--export", str(csv), "--export", str(parquet))
    assert out.returncode == 0, out.stderr
    import pandas as pd

    assert len(pd.read_csv(csv)) == total and len(pd.read_parquet(parquet)) == total


def test_ctrl_c_stops_cleanly_after_storing_what_finished(tmp_path):
    db = tmp_path / "int.sqlite"
    proc = start("run", "smoke", "--db", str(db), "--jobs", "2", "--revision", "int-test", "-q")
    wait_for_rows(db, 4, proc)
    children = descendants(proc.pid)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == 130, err
    assert "interrupted" in err and "Traceback" not in err
    assert_gone(children)
    stored = rows(db)
    assert stored and all(status for _, status, _, _ in stored)
    state = rows(db, "SELECT state, cells_run FROM runs")
    assert state == [("interrupted", len(stored))]


def test_progress_line_and_summary():
    import io

    from uavbench.matrix.progress import Progress, summary_table

    out = io.StringIO()
    bar = Progress(4, stream=out, every_s=0.0)
    bar.started_work()
    bar.advance("optimal")
    bar.advance("crashed")
    assert "2/4 cells, 1 failed" in bar.line() and "left" in bar.line() and "~?" not in bar.line()
    table = summary_table(
        [
            {"formulation": "dp", "solver": "none", "status": "optimal", "solve_time_s": 0.5, "build_time_s": 0.0},
            {"formulation": "flow", "solver": "cbc", "status": "not_applicable"},
        ]
    )
    assert "dp" in table and "flow: with cbc" in table


def test_store_keeps_one_row_per_cell(tmp_path):
    from uavbench.matrix.store import Store

    store = Store(tmp_path / "s.db")
    assert store.db.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
    row = {
        "cell_key": "k1",
        "code_revision": "r",
        "status": "optimal",
        "run_status": "optimal",
        "formulation": "dp",
        "solver": "none",
        "group_key": "g",
        "optimised_cost": 1.0,
        "optimised_bound": 1.0,
    }
    assert store.put_cell(row) is True
    assert store.put_cell(dict(row, status="error", run_status="error")) is False  # another run got there first
    assert store.cells()[0]["status"] == "optimal"
    assert store.put_cell(dict(row, solver="x"), replace=True) is True  # --rerun replaces, never duplicates
    assert [c["solver"] for c in store.cells()] == ["x"]
