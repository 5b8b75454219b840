"""Closing-note figures of the matrix-limits part of issue 13 (the runner's own costs, no solver):

* planning 100,000 cells: parse the config, count the cells (the cap check), make the instance,
  plan every cell (keys included) and look them up in a fresh store, in this process; for a
  lambda range of 100,001 values on one instance with route ``dp`` (the issue's shape), and for a
  billion-cell config, which must be counted and refused without being expanded;
* ``uavbench check`` on a matrix-only instance file of K = 1000 sensors (the triangle-inequality
  check is O(K^2) memory): wall time and peak RSS from ``/usr/bin/time -v``.

Not a test: ``nice python bench/benchmarks/matrix_limits.py [--k 1000] [--cells 100000]``. The
probe (which solvers are installed) is taken from a real probe once, outside the timing.
"""

from __future__ import annotations

import argparse
import json
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

LAMBDA_CONFIG = """
name = "plan-{cells}"
lambdas = {{start = 0, stop = 1, step = {step}}}
routes = ["dp"]

[[instances]]
name = "one"
sensors = 4
seeds = [1]
"""
HUGE_CONFIG = """
name = "huge"
repeats = 1000000000
lambdas = {start = 0, stop = 1, step = 1e-9}
routes = ["dp"]

[[instances]]
name = "many"
sensors = 4
seeds = "0..999999"
"""


def plan_figures(cells: int, folder: Path) -> dict[str, float]:
    from uavbench.errors import UserError
    from uavbench.matrix.cellcount import check_cap, count_cells
    from uavbench.matrix.config import parse_config
    from uavbench.matrix.planning import expand_instances, plan_cells, resolve_routes
    from uavbench.matrix.store import Store
    from uavbench.matrix.tasks import ProbeTask
    from uavbench.matrix.worker import probe

    answer = probe(ProbeTask())
    out: dict[str, float] = {}
    t0, c0 = time.perf_counter(), time.process_time()
    cfg = parse_config(LAMBDA_CONFIG.format(cells=cells, step=1.0 / (cells - 1)), "plan.toml", folder)
    routes, _ = resolve_routes(cfg, answer)
    counted = count_cells(cfg, routes)
    check_cap(cfg, counted, cells)
    t1 = time.perf_counter()
    instances = expand_instances(cfg)
    plan, _ = plan_cells(cfg, answer, instances, "bench", routes)
    t2 = time.perf_counter()
    store = Store(folder / "plan.db")
    store.stored_statuses([c.key for c in plan])
    t3, c3 = time.perf_counter(), time.process_time()
    store.close()
    assert len(plan) == counted == cells, (len(plan), counted)
    out.update(
        cells=len(plan),
        parse_and_count_s=t1 - t0,
        expand_and_plan_s=t2 - t1,
        store_lookup_s=t3 - t2,
        total_s=t3 - t0,
        total_cpu_s=c3 - c0,
    )
    t0 = time.perf_counter()
    huge = parse_config(HUGE_CONFIG, "huge.toml", folder)
    huge_count = count_cells(huge, resolve_routes(huge, answer)[0])
    try:
        check_cap(huge, huge_count, None)
        raise AssertionError("the billion-cell config was not refused")
    except UserError:
        pass
    out.update(huge_cells=float(huge_count), huge_refusal_s=time.perf_counter() - t0)
    return out


def check_figures(k: int, folder: Path) -> dict[str, float]:
    """A K-sensor matrix-only file (Euclidean times and energies: no violation, the worst case for
    the check, which cannot stop early), then ``uavbench check`` under /usr/bin/time -v."""
    rng = np.random.default_rng(2026)
    xy = rng.random((k + 1, 2)) * 1000.0
    dist = np.sqrt(((xy[:, None, :] - xy[None, :, :]) ** 2).sum(-1))
    data = {
        "format": "uavbench-instance",
        "version": 1,
        "name": f"matrix-only-k{k}",
        "time_s": (dist / 10.0).round(6).tolist(),
        "energy_j": (dist * 25.0).round(6).tolist(),
    }
    path = folder / f"k{k}.json"
    path.write_text(json.dumps(data))
    t0 = time.perf_counter()
    trips = ",".join(str(i) for i in range(1, k + 1))  # one trip through every sensor
    proc = subprocess.run(
        ["/usr/bin/time", "-v", sys.executable, "-m", "uavbench", "check", str(path), "--trips", trips],
        capture_output=True,
        text=True,
        timeout=600,
    )
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        raise SystemExit(f"uavbench check failed: {proc.stderr[-2000:]}")
    peak_kb = int(re.search(r"Maximum resident set size \(kbytes\): (\d+)", proc.stderr).group(1))
    cpu = sum(
        float(re.search(rf"{what} time \(seconds\): ([0-9.]+)", proc.stderr).group(1)) for what in ("User", "System")
    )
    return {
        "k": k,
        "file_mb": path.stat().st_size / 1e6,
        "wall_s": wall,
        "cpu_s": cpu,
        "peak_rss_mb": peak_kb / 1024.0,
        "warned": float("triangle" in proc.stderr),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--k", type=int, default=1000)
    ap.add_argument("--cells", type=int, default=100_000)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory(prefix="uavbench-limits-") as tmp:
        folder = Path(tmp)
        plan = plan_figures(args.cells, folder)
        print(
            f"planning {plan['cells']:.0f} cells: {plan['total_s']:.2f} s wall, {plan['total_cpu_s']:.2f} s CPU "
            f"(parse + count {plan['parse_and_count_s']:.2f}, expand + plan {plan['expand_and_plan_s']:.2f}, "
            f"store lookup {plan['store_lookup_s']:.2f}); "
            f"{plan['huge_cells']:.3g}-cell config refused in {plan['huge_refusal_s']:.3f} s"
        )
        check = check_figures(args.k, folder)
        print(
            f"uavbench check, K = {check['k']} matrix-only ({check['file_mb']:.0f} MB file): "
            f"{check['wall_s']:.2f} s wall ({check['cpu_s']:.2f} s CPU), peak RSS {check['peak_rss_mb']:.0f} MB "
            f"(/usr/bin/time -v)"
        )


if __name__ == "__main__":
    main()
