"""An ordinary stop (Ctrl-C to the process group, SIGTERM to the runner) at several moments of a real
``uavbench run``, on the local pool and on a Dask LocalCluster: the stop stores no invented
``crashed`` or ``killed`` row for a cell the runner killed itself, and a resume then stores every
cell exactly once."""

from __future__ import annotations

import os
import signal
import sqlite3
import subprocess
import time
from pathlib import Path

import pytest

from tests.bench.cli_argv import run_argv

FAULTY = Path(__file__).with_name("faulty_solvers.py")
STOP_CONFIG = f"""
name = "stop"
time_limit_s = 30
grace_s = 5
lambdas = [0.25, 0.75]
routes = ["dp", "flow-strong/highs", "flow-strong/slow", "dp-tsp"]

[[instances]]
name = "tiny"
sensors = 4
seeds = [1, 2]

[extra_solvers]
slow = "{FAULTY}:SlowAdapter"
"""
CELLS = 2 * 2 * 4
#: what a cell of this matrix may honestly end as (no route here can fail)
HONEST = {"optimal", "feasible", "not_applicable"}


def _query(db: Path, sql: str) -> list[tuple]:
    if not db.exists():
        return []
    con = sqlite3.connect(f"file:{db}?mode=ro", uri=True, timeout=30)
    try:
        return con.execute(sql).fetchall()
    except sqlite3.OperationalError:  # no table yet
        return []
    finally:
        con.close()


def _start(config: Path, db: Path, mark: Path, *extra: str) -> subprocess.Popen[str]:
    env = dict(os.environ, UAVBENCH_TEST_SLOW_MARK=str(mark))
    return subprocess.Popen(
        run_argv(config, db, "--jobs", "2", "-q", "--revision", "stop-test", *extra),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
        start_new_session=True,
    )


def _wait(proc: subprocess.Popen[str], ready, timeout: float = 120) -> None:  # type: ignore[no-untyped-def]
    end = time.monotonic() + timeout
    while not ready():
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() < end, "the moment to stop at never came"
        time.sleep(0.05)


def _send(proc: subprocess.Popen[str], sig: int) -> None:
    if sig == signal.SIGINT:
        os.killpg(proc.pid, sig)  # Ctrl-C in a terminal: the whole foreground process group
    else:
        proc.send_signal(sig)  # kill PID / a service manager: the runner alone


CASES = [
    ("local", signal.SIGTERM, "planning"),
    ("local", signal.SIGINT, "first-row"),
    ("local", signal.SIGTERM, "in-flight"),
    ("local", signal.SIGINT, "in-flight-twice"),
    pytest.param("dask", signal.SIGINT, "in-flight", marks=pytest.mark.slow),
    pytest.param("dask", signal.SIGTERM, "in-flight-twice", marks=pytest.mark.slow),
]


@pytest.mark.parametrize(("executor", "sig", "moment"), CASES)
def test_a_stop_invents_no_failure_and_resume_stores_each_cell_once(tmp_path, executor, sig, moment):
    if executor == "dask":
        pytest.importorskip("distributed")
    config = tmp_path / "stop.toml"
    config.write_text(STOP_CONFIG)
    db, mark = tmp_path / "stop.sqlite", tmp_path / "marks"
    mark.mkdir()
    extra = ("--dask",) if executor == "dask" else ()
    proc = _start(config, db, mark, *extra)
    if moment == "planning":
        _wait(proc, lambda: db.exists())
        time.sleep(0.3)
    elif moment == "first-row":
        _wait(proc, lambda: _query(db, "SELECT count(*) FROM cells WHERE wall_time_s > 0") not in ([], [(0,)]))
    else:
        _wait(proc, lambda: any(mark.iterdir()))
    _send(proc, sig)
    if moment.endswith("twice"):
        time.sleep(0.3)
        _send(proc, sig)
    _, err = proc.communicate(timeout=90)
    assert proc.returncode == 130, err
    assert "Traceback" not in err and "internal error" not in err, err
    first = dict(_query(db, "SELECT cell_key, status FROM cells"))
    invented = {k: s for k, s in first.items() if s not in HONEST}
    assert not invented, _query(
        db,
        "SELECT formulation, solver, status, message FROM cells "
        "WHERE status NOT IN ('optimal', 'feasible', 'not_applicable')",
    )
    assert len(first) < CELLS
    if moment != "planning":
        assert _query(db, "SELECT state FROM runs") == [("interrupted",)]
    runs_first = dict(_query(db, "SELECT cell_key, run_id FROM cells"))
    done = _start(config, db, mark, *extra)
    out, err = done.communicate(timeout=180)
    assert done.returncode == 0, err
    final = _query(db, "SELECT cell_key, status, run_id FROM cells")
    assert len(final) == CELLS and len({k for k, _, _ in final}) == CELLS
    assert {s for _, s, _ in final} <= HONEST
    assert all(runs_first[k] == run for k, _, run in final if k in runs_first)  # kept, not run again
    assert f"{CELLS - len(first)} cells stored this run, {len(first)} already stored" in out
