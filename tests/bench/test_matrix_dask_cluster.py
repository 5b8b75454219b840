"""A real Dask cluster of separate processes, the way users run one on several machines, here on
loopback: ``dask scheduler`` and two ``dask worker`` processes speaking TLS with certificates this
test makes, ``uavbench run --scheduler tls://...`` as a user types it, and one worker SIGKILLed
(with its nanny) while it runs a cell. Every cell must still be stored exactly once, with the status
its solve deserves (the lost cell reruns on the other worker), and the run must end cleanly."""

from __future__ import annotations

import json
import os
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tests.bench.cli_argv import run_argv
from tests.bench.tls_certificates import make_certificates

pytest.importorskip("distributed")
pytest.importorskip("cryptography")

CONFIG = """
name = "real-cluster"
time_limit_s = 60
grace_s = 10
lambdas = [0.5]
routes = ["dp", "flow-strong/highs", "tsp-mtz/highs", "dp-tsp"]

[[instances]]
name = "cluster"
sensors = [6, 7]
seeds = "1..3"
"""
CELLS = 2 * 3 * 4
DEADLINE_S = 240.0


def _dask(*args: str, log: Path) -> subprocess.Popen[bytes]:
    """``dask SUBCOMMAND ...`` (the dask command-line tool of this interpreter) in a process group of its
    own, so that the whole of it (a worker's nanny and worker) can be killed at once."""
    with open(log, "wb") as out:
        return subprocess.Popen(
            [sys.executable, "-m", "dask", *args],
            stdout=out,
            stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL,
            start_new_session=True,
        )


def _tls(paths: dict[str, Path], who: str) -> list[str]:
    return ["--tls-ca-file", str(paths["ca"]), "--tls-cert", str(paths[who]), "--tls-key", str(paths[f"{who}-key"])]


def _running_cell(pid: int) -> bool:
    """A cell (a child of the fork server) runs somewhere under the process ``pid``."""
    import psutil

    try:
        tree = psutil.Process(pid).children(recursive=True)
    except psutil.NoSuchProcess:
        return False
    for proc in tree:
        try:
            if "uavbench.matrix.zygote" in " ".join(proc.cmdline()) and proc.children():
                return True
        except psutil.NoSuchProcess:
            continue
    return False


def _stored(db: Path) -> int:
    if not db.exists():
        return 0
    try:
        con = sqlite3.connect(f"file:{db}?mode=ro", uri=True, timeout=10)
        try:
            return int(con.execute("SELECT count(*) FROM cells").fetchone()[0])
        finally:
            con.close()
    except sqlite3.OperationalError:
        return 0


def _end(proc: subprocess.Popen[bytes]) -> None:
    """Stop a process group this test started (SIGTERM, then SIGKILL)."""
    if proc.poll() is None:
        try:
            os.killpg(proc.pid, signal.SIGTERM)
            proc.wait(10)
        except (ProcessLookupError, subprocess.TimeoutExpired):
            pass
    try:
        os.killpg(proc.pid, signal.SIGKILL)
    except (ProcessLookupError, PermissionError):
        pass
    proc.wait(10)


@pytest.mark.slow
def test_real_tls_cluster_survives_a_killed_worker_and_stores_every_cell_once(tmp_path):
    from distributed import Client
    from distributed.security import Security

    started = time.monotonic()
    paths = make_certificates(tmp_path, ("node", "client"))
    scheduler_file = tmp_path / "scheduler.json"
    procs: list[subprocess.Popen[bytes]] = []
    try:
        procs.append(
            _dask(
                "scheduler",
                "--host",
                "127.0.0.1",
                "--port",
                "0",
                "--protocol",
                "tls",
                *_tls(paths, "node"),
                "--no-dashboard",
                "--dashboard-address",
                "127.0.0.1:0",
                "--scheduler-file",
                str(scheduler_file),
                log=tmp_path / "scheduler.log",
            )
        )
        while not scheduler_file.exists():
            assert procs[0].poll() is None, (tmp_path / "scheduler.log").read_text()
            assert time.monotonic() - started < 60, "the scheduler did not start"
            time.sleep(0.2)
        address = json.loads(scheduler_file.read_text())["address"]
        assert address.startswith("tls://127.0.0.1:")
        for name in ("w1", "w2"):
            procs.append(
                _dask(
                    "worker",
                    address,
                    "--name",
                    name,
                    "--nthreads",
                    "1",
                    "--nworkers",
                    "1",
                    "--host",
                    "127.0.0.1",
                    *_tls(paths, "node"),
                    "--no-dashboard",
                    "--memory-limit",
                    "0",
                    "--local-directory",
                    str(tmp_path / name),
                    log=tmp_path / f"{name}.log",
                )
            )
        security = Security(
            require_encryption=True,
            tls_ca_file=str(paths["ca"]),
            tls_client_cert=str(paths["client"]),
            tls_client_key=str(paths["client-key"]),
        )
        with Client(address, security=security, timeout=30) as client:
            client.wait_for_workers(2, timeout=90)
        victim = procs[1]
        config = tmp_path / "cluster.toml"
        config.write_text(CONFIG)
        db = tmp_path / "cluster.db"
        run_started = time.monotonic()
        runner = subprocess.Popen(
            run_argv(config, db, "--scheduler", address, *_tls(paths, "client"), "-q"),
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        try:
            # kill w1 (nanny and worker, SIGKILL) while it runs a cell, after a few cells are stored
            while not (_stored(db) >= 2 and _running_cell(victim.pid)):
                assert runner.poll() is None, runner.communicate()
                assert time.monotonic() - run_started < 120, "no moment with a cell running on w1"
                time.sleep(0.05)
            stored_at_kill = _stored(db)
            os.killpg(victim.pid, signal.SIGKILL)
            victim.wait(10)
            out, err = runner.communicate(timeout=DEADLINE_S)
        finally:
            if runner.poll() is None:
                runner.kill()
                runner.wait(10)
        elapsed = time.monotonic() - run_started
        assert runner.returncode == 0, err
        assert f"{CELLS} cells stored this run" in out and f"dask scheduler {address}, 2 workers" in out
        con = sqlite3.connect(db)
        try:
            rows = con.execute("SELECT cell_key, instance_name, mode, status, objective FROM cells").fetchall()
        finally:
            con.close()
        keys = [r[0] for r in rows]
        assert len(keys) == CELLS and len(set(keys)) == CELLS  # every cell once
        assert {r[3] for r in rows} == {"optimal"}, [r for r in rows if r[3] != "optimal"]  # none crashed
        by_problem: dict[tuple[str, str], list[float]] = {}
        for _, name, mode, _, objective in rows:
            by_problem.setdefault((name, mode), []).append(objective)
        assert len(by_problem) == 2 * 6  # multi-return (dp, flow-strong) and one tour (tsp-mtz, dp-tsp)
        for problem, values in by_problem.items():  # two exact routes per problem, one optimum
            assert len(values) == 2 and max(values) - min(values) <= 1e-6 * max(1.0, abs(min(values))), problem
        assert procs[2].poll() is None  # the other worker carried on
        print(
            f"\nreal cluster: {CELLS} cells, w1 SIGKILLed with {stored_at_kill} stored and a cell running; "
            f"all {CELLS} stored once, optimal; run {elapsed:.1f} s, test {time.monotonic() - started:.1f} s"
        )
    finally:
        for proc in reversed(procs):
            _end(proc)
