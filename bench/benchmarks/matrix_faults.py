"""Fault-injection figures of the matrix runner (issue 13): ordinary stops and kills of a real
``uavbench run smoke`` at random moments, on the local pool and on a Dask LocalCluster, then a
resume; and two runners sharing one store, one of them killed.

Each trial checks, against a clean reference run of the same matrix:

* invented: a stored row that calls a cell failed (crashed, killed, memory, error) although the
  reference solved it: a failure the stop made up;
* lost: after the resume, a cell missing, stored twice, or a cell stored before the fault run again
  (its row replaced);
* report: the report's reading of the resumed store (``reports.store_data.completeness``) must say
  "complete".

Faults: SIGINT to the process group (a terminal's Ctrl-C), SIGINT twice, SIGTERM to the runner,
SIGKILL of the runner; the same stops with ``--dask``; and, with two runners on one store, SIGKILL of
one while the other goes on (the survivor takes its cells over). Not a test: run

    nice python bench/benchmarks/matrix_faults.py --out DIR [--trials 3] [--dask-trials 2]

and read DIR/matrix_faults.md and DIR/matrix_faults.json.
"""

from __future__ import annotations

import argparse
import json
import os
import random
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

FAILED = ("crashed", "killed", "memory", "error")
REVISION = "fault-bench"


def _uavbench(args: list[str], session: bool = False) -> subprocess.Popen[str]:
    return subprocess.Popen(
        [sys.executable, "-m", "uavbench", *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=session,
    )


def _run_args(db: Path, dask: bool) -> list[str]:
    return ["run", "smoke", "--db", str(db), "--jobs", "2", "-q", "--revision", REVISION, *(["--dask"] if dask else [])]


def _rows(db: Path) -> dict[str, tuple[str, str]]:
    if not db.exists():
        return {}
    con = sqlite3.connect(f"file:{db}?mode=ro", uri=True, timeout=30)
    try:
        return {k: (s, r) for k, s, r in con.execute("SELECT cell_key, status, run_id FROM cells")}
    except sqlite3.OperationalError:
        return {}
    finally:
        con.close()


def _complete(db: Path, folder: Path) -> bool:
    """What ``uavbench report`` would say of the store (its own reading, without drawing figures)."""
    from uavbench.reports.store_data import completeness, read_store

    return completeness(read_store(db)).state == "complete"


def _trial(kind: str, dask: bool, delay: float, folder: Path, reference: dict[str, str]) -> dict[str, Any]:
    folder.mkdir(parents=True)
    db = folder / "store.sqlite"
    proc = _uavbench(_run_args(db, dask), session=True)
    time.sleep(delay)
    ended_before = proc.poll() is not None
    if kind == "sigint":
        os.killpg(proc.pid, signal.SIGINT)
    elif kind == "sigint-twice":
        os.killpg(proc.pid, signal.SIGINT)
        time.sleep(0.3)
        os.killpg(proc.pid, signal.SIGINT)
    elif kind == "sigterm":
        proc.send_signal(signal.SIGTERM)
    else:
        proc.send_signal(signal.SIGKILL)
    proc.communicate(timeout=120)
    first = _rows(db)
    invented = [k for k, (s, _) in first.items() if s in FAILED and reference.get(k) not in FAILED]
    resume = _uavbench(_run_args(db, dask))
    resume.communicate(timeout=900)
    final = _rows(db)
    lost = len(reference) - len(final) + sum(1 for k, (_, r) in first.items() if final.get(k, ("", ""))[1] != r)
    return {
        "fault": kind,
        "dask": dask,
        "delay_s": round(delay, 1),
        "stored_before": len(first),
        "ended_before_fault": ended_before,
        "invented": len(invented),
        "lost": lost,
        "resume_rc": resume.returncode,
        "report_complete": _complete(db, folder),
    }


def _two_runners(delay: float, folder: Path, reference: dict[str, str]) -> dict[str, Any]:
    folder.mkdir(parents=True)
    db = folder / "store.sqlite"
    a = _uavbench(_run_args(db, False))
    b = _uavbench(_run_args(db, False))
    time.sleep(delay)
    a.send_signal(signal.SIGKILL)
    a.communicate(timeout=60)
    out_b, _ = b.communicate(timeout=900)
    final = _rows(db)
    invented = [k for k, (s, _) in final.items() if s in FAILED and reference.get(k) not in FAILED]
    twice = "stored meanwhile by another run" in out_b
    return {
        "fault": "two runners, one SIGKILLed",
        "dask": False,
        "delay_s": round(delay, 1),
        "stored_before": None,
        "ended_before_fault": False,
        "invented": len(invented),
        "lost": len(reference) - len(final) + int(twice),
        "resume_rc": b.returncode,
        "report_complete": _complete(db, folder),
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", required=True, type=Path)
    ap.add_argument("--trials", type=int, default=3, help="trials per local fault")
    ap.add_argument("--dask-trials", type=int, default=2, help="trials per Dask fault")
    ap.add_argument("--seed", type=int, default=13)
    ap.add_argument(
        "--dask-delay",
        type=float,
        default=3.0,
        help="earliest fault on Dask, s (its cluster takes a while to start on a loaded machine)",
    )
    args = ap.parse_args()
    rng = random.Random(args.seed)
    args.out.mkdir(parents=True, exist_ok=True)
    t0 = time.monotonic()
    ref_db = args.out / "reference.sqlite"
    if ref_db.exists():
        ref_db.unlink()
    ref = _uavbench(_run_args(ref_db, False))
    ref.communicate(timeout=900)
    reference_wall = time.monotonic() - t0
    reference = {k: s for k, (s, _) in _rows(ref_db).items()}
    span = max(4.0, reference_wall * 0.8)
    trials: list[dict[str, Any]] = []
    n = 0
    for dask, count in ((False, args.trials), (True, args.dask_trials)):
        for kind in ("sigint", "sigint-twice", "sigterm", "sigkill"):
            for _ in range(count):
                n += 1
                low = args.dask_delay if dask else 3.0
                delay = rng.uniform(low, max(low + 1.0, span + (8.0 if dask else 0.0)))
                trials.append(_trial(kind, dask, delay, args.out / f"t{n:02d}", reference))
                print(json.dumps(trials[-1]), flush=True)
    for _ in range(args.trials):
        n += 1
        trials.append(_two_runners(rng.uniform(5.0, span), args.out / f"t{n:02d}", reference))
        print(json.dumps(trials[-1]), flush=True)
    survived = [
        t for t in trials if not t["invented"] and not t["lost"] and t["resume_rc"] in (0, 4) and t["report_complete"]
    ]
    load = os.getloadavg()
    summary = {
        "reference_cells": len(reference),
        "reference_wall_s": round(reference_wall, 1),
        "trials": len(trials),
        "survived": len(survived),
        "load_avg": [round(x, 2) for x in load],
        "cpus": os.cpu_count(),
        "wall_s": round(time.monotonic() - t0, 1),
    }
    (args.out / "matrix_faults.json").write_text(json.dumps({"summary": summary, "trials": trials}, indent=2))
    lines = [
        f"# Matrix fault injection ({len(survived)} of {len(trials)} faults survived, nothing lost or invented)",
        "",
        f"Matrix `smoke` ({len(reference)} cells, 2 jobs, reference run {reference_wall:.0f} s); machine "
        f"load average {load[0]:.1f} on {os.cpu_count()} cores (shared).",
        "",
        "| fault | executor | at s | stored before | invented | lost | resume exit | report complete |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for t in trials:
        lines.append(
            f"| {t['fault']} | {'dask' if t['dask'] else 'local'} | {t['delay_s']} | {t['stored_before']} | "
            f"{t['invented']} | {t['lost']} | {t['resume_rc']} | {t['report_complete']} |"
        )
    (args.out / "matrix_faults.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines[:3]))
    return 0 if len(survived) == len(trials) else 1


if __name__ == "__main__":
    sys.exit(main())
