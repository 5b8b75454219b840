"""Reproduce the paper's Fig. 3 (fronts at three speeds), Fig. 4 (serving modes over K) and its
K = 10 serving-mode numbers, and measure how much of the exact front the weighted sum finds.

::

    python -m uavbench.paper_figures --out DIR [--fig3-k 10] [--fig4-k 5:15] [--fig4-seeds 8]
                                     [--comparison-seeds 100] [--sensitivity]
                                     [--closing-note] [--closing-k 8,10] [--closing-seeds 5] [--milp]

Everything runs on the exact dynamic programs by default (a few minutes, one core); ``--milp``
adds the epsilon-constraint and weighted-sum fronts over the flow MILP with HiGHS to the closing
note (much slower). Fronts at K = 15 only on request (``--fig3-k 15``, ``--closing-k 15``).

Instance distribution (stated in every output): the ``paper`` preset unless told otherwise, i.e.
K sensors uniform in a 1000 m square, the depot at the corner (0, 0), Table I's parameters
(500 Mbit per sensor, 165 W hover), MR speed 18.3 m/s (161.6 W) unless a speed is named. The
paper gives neither its area nor its depot position; ``comparison`` measures both depot positions.

Serving modes (Fig. 4):
  ``tsp``          the minimum-energy single tour (AoI breaks ties, i.e. the better direction);
  ``hamiltonian``  Liu et al.'s age-optimal single tour (minimum average AoI, energy breaks ties);
  ``multi``        the multi-return mode at lambda = 0.5 of P2, normalised by the exact
                   lexicographic extremes of the multi-return front.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from uavbench.formulations.dp import solve_dp
from uavbench.formulations.pareto import _Found, build_front, p2_weights
from uavbench.instances.evaluation import Weights, evaluate
from uavbench.instances.generate import generate, paper_instance
from uavbench.instances.instance import Instance
from uavbench.instances.physics import NAMED_SPEEDS_MPS, UAVParams

ENERGY, AOI = Weights(1.0, 0.0), Weights(0.0, 1.0)
#: the paper's stated K = 10 figures (section V): Liu et al. vs TSP, multi-return vs Liu et al.
PAPER_NUMBERS = {
    "hamiltonian_vs_tsp_aoi_pct": -3.0,
    "hamiltonian_vs_tsp_energy_pct": 3.0,
    "multi_vs_hamiltonian_aoi_pct": -52.0,
    "multi_vs_hamiltonian_energy_pct": 29.0,
}


def make_instance(k: int, seed: int, depot: str = "corner", speed: str = "MR", side_m: float = 1000.0) -> Instance:
    if depot == "corner" and side_m == 1000.0:
        return paper_instance(k, seed=seed, speed=speed)
    return generate(k, seed=seed, depot=depot, speed=speed, side_m=side_m)


def distribution(depot: str = "corner", side_m: float = 1000.0, speed: str = "MR") -> str:
    power = UAVParams(speed_mps=NAMED_SPEEDS_MPS.get(speed, 18.3)).rotor.power_w(NAMED_SPEEDS_MPS.get(speed, 18.3))
    where = "the corner (0, 0)" if depot == "corner" else f"the centre ({side_m / 2:g}, {side_m / 2:g})"
    return (
        f"sensors uniform in a {side_m:g} m square, depot at {where}, 500 Mbit per sensor, hover 165 W, "
        f"{speed} speed {NAMED_SPEEDS_MPS.get(speed, 18.3):g} m/s ({power:.1f} W)"
    )


# --------------------------------------------------------------------------------------------
# serving modes


def serving_modes(instance: Instance, lam: float = 0.5) -> dict[str, dict[str, Any]]:
    """TSP tour, Liu et al.'s age-optimal tour and the multi-return mode at lambda, all exact (DP)."""
    k = instance.num_sensors
    out: dict[str, dict[str, Any]] = {}
    tsp = evaluate(instance, solve_dp(instance, ENERGY, AOI, "single"))
    ham = evaluate(instance, solve_dp(instance, AOI, ENERGY, "single"))
    lo = evaluate(instance, solve_dp(instance, ENERGY, AOI, "multi"))
    hi = evaluate(instance, solve_dp(instance, AOI, ENERGY, "multi"))
    w = p2_weights(lam, _Found(lo.energy_j, lo.aoi_sum_s, []), _Found(hi.energy_j, hi.aoi_sum_s, []), k)
    multi = evaluate(instance, solve_dp(instance, w, None, "multi"))
    for name, ev in (("tsp", tsp), ("hamiltonian", ham), ("multi", multi)):
        out[name] = {"energy_j": ev.energy_j, "avg_aoi_s": ev.avg_aoi_s, "trips": ev.trips}
    return out


def _pct(a: float, b: float) -> float:
    return 100.0 * (a / b - 1.0)


def mode_ratios(modes: dict[str, dict[str, Any]]) -> dict[str, float]:
    t, h, m = modes["tsp"], modes["hamiltonian"], modes["multi"]
    return {
        "hamiltonian_vs_tsp_aoi_pct": _pct(h["avg_aoi_s"], t["avg_aoi_s"]),
        "hamiltonian_vs_tsp_energy_pct": _pct(h["energy_j"], t["energy_j"]),
        "multi_vs_hamiltonian_aoi_pct": _pct(m["avg_aoi_s"], h["avg_aoi_s"]),
        "multi_vs_hamiltonian_energy_pct": _pct(m["energy_j"], h["energy_j"]),
    }


def comparison(
    k: int = 10,
    seeds: Sequence[int] = range(100),
    configs: Sequence[tuple[str, float]] = (("corner", 1000.0), ("centre", 1000.0)),
) -> list[dict[str, Any]]:
    """Per configuration: median, quartiles and mean of the per-seed percentage changes."""
    rows = []
    for depot, side in configs:
        per_seed = [mode_ratios(serving_modes(make_instance(k, s, depot, "MR", side))) for s in seeds]
        row: dict[str, Any] = {
            "depot": depot,
            "side_m": side,
            "K": k,
            "seeds": len(per_seed),
            "distribution": distribution(depot, side),
        }
        for key in PAPER_NUMBERS:
            vals = np.array([r[key] for r in per_seed])
            q1, q2, q3 = np.percentile(vals, [25, 50, 75])
            row[key] = {"median": float(q2), "q1": float(q1), "q3": float(q3), "mean": float(vals.mean())}
        rows.append(row)
    return rows


def comparison_markdown(rows: list[dict[str, Any]]) -> str:
    labels = {
        "hamiltonian_vs_tsp_aoi_pct": "single tour (Liu et al.) vs TSP: average AoI",
        "hamiltonian_vs_tsp_energy_pct": "single tour (Liu et al.) vs TSP: energy",
        "multi_vs_hamiltonian_aoi_pct": "multi-return (lambda 0.5) vs single tour: average AoI",
        "multi_vs_hamiltonian_energy_pct": "multi-return (lambda 0.5) vs single tour: energy",
    }
    head = (
        "| quantity (K = 10, MR speed) | paper | "
        + " | ".join(
            f"ours, depot {r['depot']}, {r['side_m']:g} m: median [IQR] (mean), {r['seeds']} seeds" for r in rows
        )
        + " |"
    )
    lines = [head, "|" + "---|" * (2 + len(rows))]
    for key, label in labels.items():
        cells = [
            f"{r[key]['median']:+.1f}% [{r[key]['q1']:+.1f}, {r[key]['q3']:+.1f}] ({r[key]['mean']:+.1f}%)"
            for r in rows
        ]
        lines.append(f"| {label} | {PAPER_NUMBERS[key]:+.0f}% | " + " | ".join(cells) + " |")
    lines.append("")
    for r in rows:
        lines.append(f"- depot {r['depot']}: {r['distribution']}")
    return "\n".join(lines)


def fig4_rows(ks: Sequence[int], seeds: Sequence[int], depot: str = "corner") -> list[dict[str, Any]]:
    rows = []
    for k in ks:
        for s in seeds:
            modes = serving_modes(make_instance(k, s, depot))
            for mode, vals in modes.items():
                rows.append(
                    {
                        "K": k,
                        "seed": s,
                        "mode": mode,
                        "energy_j": vals["energy_j"],
                        "avg_aoi_s": vals["avg_aoi_s"],
                        "trips": len(vals["trips"]),
                    }
                )
    return rows


def fig4_markdown(rows: list[dict[str, Any]]) -> str:
    ks = sorted({r["K"] for r in rows})
    lines = [
        "| K | seeds | TSP AoI s | Liu AoI s | multi AoI s | TSP E kJ | Liu E kJ | multi E kJ | multi trips |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for k in ks:

        def med(mode: str, key: str, kk: int = k) -> float:
            return statistics.median(r[key] for r in rows if r["K"] == kk and r["mode"] == mode)

        n = sum(1 for r in rows if r["K"] == k and r["mode"] == "tsp")
        lines.append(
            f"| {k} | {n} | {med('tsp', 'avg_aoi_s'):.1f} | {med('hamiltonian', 'avg_aoi_s'):.1f} | "
            f"{med('multi', 'avg_aoi_s'):.1f} | {med('tsp', 'energy_j') / 1e3:.2f} | "
            f"{med('hamiltonian', 'energy_j') / 1e3:.2f} | {med('multi', 'energy_j') / 1e3:.2f} | "
            f"{med('multi', 'trips'):.0f} |"
        )
    lines.append("\n(medians over seeds)")
    return "\n".join(lines)


# --------------------------------------------------------------------------------------------
# fronts


def fig3_panels(k: int = 10, seed: int = 0, depot: str = "corner", step: float = 0.01) -> list[dict[str, Any]]:
    """Exact front (bi-objective DP) and weighted-sum front at the ME, MR and MAX speeds, one
    sensor layout (the same seed gives the same positions at every speed)."""
    from uavbench.reports.pareto_quality import front_quality

    panels = []
    for speed in ("ME", "MR", "MAX"):
        inst = make_instance(k, seed, depot, speed)
        exact = build_front(inst, "pareto-dp", "dp")
        ws = build_front(inst, "weighted-sum", "dp", lambda_step=step)
        q = front_quality(ws.objective_array(), exact.objective_array())
        v = NAMED_SPEEDS_MPS[speed]
        panels.append(
            {
                "speed": speed,
                "title": f"{speed} speed {v:g} m/s ({UAVParams().rotor.power_w(v):.0f} W), K = {k}",
                "exact": exact.objective_array().tolist(),
                "weighted": ws.objective_array().tolist(),
                "exact_time_s": exact.time_s,
                "weighted_time_s": ws.time_s,
                "quality": q.to_dict(),
            }
        )
    return panels


def closing_note(
    ks: Sequence[int] = (8, 10), seeds: Sequence[int] = range(5), milp: bool = False, depot: str = "centre"
) -> list[dict[str, Any]]:
    """Exact front size, what the weighted sum finds, its hypervolume relative to the exact front,
    and the time of every method (one thread)."""
    from uavbench.formulations.solvers import get_solver
    from uavbench.reports.pareto_quality import front_quality

    rows = []
    for k in ks:
        for s in seeds:
            inst = generate(k, seed=s, depot=depot)
            runs = {
                "pareto-dp": build_front(inst, "pareto-dp", "dp"),
                "epsilon/dp": build_front(inst, "epsilon", "dp"),
                "weighted-sum/dp": build_front(inst, "weighted-sum", "dp"),
                "weighted-sum/dp every lambda": build_front(inst, "weighted-sum", "dp", every_lambda=True),
            }
            if milp:
                highs = get_solver("highs")
                runs["epsilon/flow-strong/highs"] = build_front(inst, "epsilon", "flow-strong", highs)
                runs["weighted-sum/flow-strong/highs"] = build_front(inst, "weighted-sum", "flow-strong", highs)
            exact = runs["pareto-dp"].objective_array()
            row: dict[str, Any] = {"K": k, "seed": s, "instance": inst.name, "exact_points": len(exact)}
            for name, front in runs.items():
                q = front_quality(front.objective_array(), exact)
                row[name] = {"time_s": front.time_s, "solves": front.solves, "complete": front.complete, **q.to_dict()}
            rows.append(row)
            print(
                f"closing note: K = {k} seed {s}: {len(exact)} exact points, "
                + ", ".join(f"{n} {f.time_s:.2f} s" for n, f in runs.items()),
                file=sys.stderr,
                flush=True,
            )
    return rows


def closing_markdown(rows: list[dict[str, Any]]) -> str:
    methods = [m for m in rows[0] if isinstance(rows[0][m], dict)]
    lines = [
        "| K | seed | exact points | weighted-sum points (share) | WS hypervolume / exact | WS IGD+ | WS eps+ | "
        + " | ".join(f"time {m} s" for m in methods)
        + " |",
        "|" + "---|" * (7 + len(methods)),
    ]

    def cells(n_exact: float, ws: dict[str, float], times: list[float]) -> str:
        return (
            f"{n_exact:.0f} | {ws['recovered']:.0f} ({ws['share_recovered']:.0%}) | "
            f"{ws['hypervolume_ratio']:.4f} | {ws['igd_plus']:.4f} | {ws['epsilon_additive']:.4f} | "
            + " | ".join(f"{t:.2f}" for t in times)
            + " |"
        )

    for r in rows:
        lines.append(
            f"| {r['K']} | {r['seed']} | "
            + cells(r["exact_points"], r["weighted-sum/dp"], [r[m]["time_s"] for m in methods])
        )
    for k in sorted({r["K"] for r in rows}):
        sub = [r for r in rows if r["K"] == k]
        ws_med = {
            key: statistics.median(r["weighted-sum/dp"][key] for r in sub)
            for key in ("recovered", "share_recovered", "hypervolume_ratio", "igd_plus", "epsilon_additive")
        }
        times = [statistics.median(r[m]["time_s"] for r in sub) for m in methods]
        lines.append(f"| {k} | median | " + cells(statistics.median(r["exact_points"] for r in sub), ws_med, times))
    other = [m for m in methods if m != "pareto-dp"]
    bad = [
        (r["K"], r["seed"], m)
        for r in rows
        for m in other
        if r[m]["complete"] and (r[m]["recovered"] != r["exact_points"] or r[m]["points"] != r["exact_points"])
    ]
    lines.append("")
    lines.append("every exact method found the same front" if not bad else f"exact methods disagree: {bad}")
    return "\n".join(lines)


# --------------------------------------------------------------------------------------------


def _k_range(text: str) -> list[int]:
    if ":" in text:
        lo, hi = text.split(":")
        return list(range(int(lo), int(hi) + 1))
    return [int(v) for v in text.split(",")]


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m uavbench.paper_figures", description=__doc__.split("\n\n")[0])
    p.add_argument("--out", required=True, help="output directory")
    p.add_argument("--fig3-k", type=int, default=10)
    p.add_argument("--fig3-seed", type=int, default=0)
    p.add_argument("--fig4-k", type=_k_range, default=list(range(5, 16)), help="LO:HI or a,b,c (default 5:15)")
    p.add_argument("--fig4-seeds", type=int, default=8)
    p.add_argument("--comparison-seeds", type=int, default=100)
    p.add_argument("--sensitivity", action="store_true", help="also the comparison at 500 m and 2000 m (corner)")
    p.add_argument("--closing-note", action="store_true", help="measure the closing-note table")
    p.add_argument("--closing-k", type=_k_range, default=[8, 10])
    p.add_argument("--closing-seeds", type=int, default=5)
    p.add_argument("--milp", action="store_true", help="closing note: also the MILP fronts (slow)")
    p.add_argument(
        "--only",
        choices=["fig3", "fig4", "comparison", "closing"],
        action="append",
        help="run only these parts (repeatable)",
    )
    args = p.parse_args(argv)
    from uavbench.reports.pareto_plots import fig3, fig4

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    parts = set(args.only or ["fig3", "fig4", "comparison"] + (["closing"] if args.closing_note else []))
    summary: list[str] = ["# Paper reproduction (uavbench.paper_figures)", ""]

    if "fig3" in parts:
        t = time.perf_counter()
        panels = fig3_panels(args.fig3_k, args.fig3_seed)
        fig3(
            panels,
            out / "fig3_fronts.png",
            suptitle=f"exact front (dots) vs weighted sum, lambda step 0.01 (circles); uniform sensors in a "
            f"1000 m square, depot at the corner, seed {args.fig3_seed}",
        )
        (out / "fig3_fronts.json").write_text(json.dumps(panels, indent=1))
        summary += [
            "## Fig. 3: fronts at three speeds",
            "",
            "| speed | exact points | weighted-sum points | WS hypervolume / exact | exact time s | WS time s |",
            "|---|---|---|---|---|---|",
        ]
        for pn in panels:
            q = pn["quality"]
            summary.append(
                f"| {pn['speed']} | {q['exact_points']} | {q['points']} | {q['hypervolume_ratio']:.4f} | "
                f"{pn['exact_time_s']:.2f} | {pn['weighted_time_s']:.2f} |"
            )
        summary += ["", f"({time.perf_counter() - t:.1f} s; figure fig3_fronts.png)", ""]
        print(f"fig3 done in {time.perf_counter() - t:.1f} s", file=sys.stderr, flush=True)

    if "fig4" in parts:
        t = time.perf_counter()
        rows = fig4_rows(args.fig4_k, range(args.fig4_seeds))
        fig4(
            rows,
            out / "fig4_modes.png",
            suptitle=f"serving modes over K ({distribution()}), {args.fig4_seeds} seeds per K, medians and IQR",
        )
        (out / "fig4_modes.json").write_text(json.dumps(rows, indent=1))
        table = fig4_markdown(rows)
        (out / "fig4_modes.md").write_text(table + "\n")
        summary += [
            "## Fig. 4: serving modes over K",
            "",
            f"Instances: {distribution()}.",
            "",
            table,
            "",
            f"({time.perf_counter() - t:.1f} s; figure fig4_modes.png)",
            "",
        ]
        print(f"fig4 done in {time.perf_counter() - t:.1f} s", file=sys.stderr, flush=True)

    if "comparison" in parts:
        t = time.perf_counter()
        configs: list[tuple[str, float]] = [("corner", 1000.0), ("centre", 1000.0)]
        if args.sensitivity:
            configs += [("corner", 500.0), ("corner", 2000.0), ("centre", 500.0), ("centre", 2000.0)]
        rows_c = comparison(10, range(args.comparison_seeds), configs)
        (out / "comparison.json").write_text(json.dumps(rows_c, indent=1))
        table = comparison_markdown(rows_c)
        (out / "comparison.md").write_text(table + "\n")
        summary += [
            "## The paper's K = 10 numbers beside ours",
            "",
            table,
            "",
            f"({time.perf_counter() - t:.1f} s)",
            "",
        ]
        print(f"comparison done in {time.perf_counter() - t:.1f} s", file=sys.stderr, flush=True)

    if "closing" in parts:
        t = time.perf_counter()
        rows_n = closing_note(args.closing_k, range(args.closing_seeds), milp=args.milp)
        (out / "closing_note.json").write_text(json.dumps(rows_n, indent=1))
        table = closing_markdown(rows_n)
        (out / "closing_note.md").write_text(table + "\n")
        summary += [
            "## Closing note: exact vs weighted-sum fronts",
            "",
            f"Instances: generate(K, seed) defaults: {distribution('centre')}; one thread.",
            "",
            table,
            "",
            f"({time.perf_counter() - t:.1f} s)",
            "",
        ]

    (out / "summary.md").write_text("\n".join(summary) + "\n")
    print("\n".join(summary))
    return 0


if __name__ == "__main__":
    sys.exit(main())
