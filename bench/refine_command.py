"""``uavbench refine``: refine passes over sensors by successive convex approximation (section IV).

Two uses::

    uavbench refine --reference-case DIR --solver S [--tol T] [--json]
    uavbench refine INSTANCE --formulation F --solver S (--lambda L | --weights A,B) --conic-solver C [--json]

The first runs the authors' one stored pass (their .mat files) with conic solver S; the second solves
the route (formulation F, MILP solver S), then refines the pass over every sensor with conic solver C
and reports the route's energy and average AoI before and after. Every refined pass is checked by the
independent trajectory checker; a pass that fails it is an error (exit 1).
"""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

from uavbench.errors import UserError
from uavbench.status import HAS_ANSWER

EXIT_OK, EXIT_SOLVER, EXIT_INPUT = 0, 1, 2


def _weights(text: str) -> tuple[float, float]:
    parts = text.split(",")
    try:
        if len(parts) != 2:
            raise ValueError
        return float(parts[0]), float(parts[1])
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected A,B (two numbers), got {text!r}") from None


def _threads(text: str) -> int:
    from uavbench.user_input import check_threads

    try:
        return check_threads(int(text), "thread count")
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
    except UserError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("instance", nargs="?", help="instance file (JSON with a physical layout); default: none")
    parser.add_argument("--reference-case", metavar="DIR", help="directory of the authors' .mat files (one pass)")
    parser.add_argument(
        "--formulation", "-f", metavar="NAME", help="routing formulation (route mode; names: uavbench formulations)"
    )
    parser.add_argument("--solver", "-s", help="route mode: the MILP solver; reference mode: the conic solver")
    parser.add_argument("--conic-solver", "-c", help="conic solver of the SCA: clarabel, ecos, scs, mosek, gurobi")
    group = parser.add_mutually_exclusive_group()
    group.add_argument("--lambda", dest="lam", type=float, help="the paper's P2 scalarisation weight in [0, 1]")
    group.add_argument("--weights", type=_weights, metavar="A,B", help="raw weights: A * energy + B * sum of AoIs")
    parser.add_argument("--tol", type=float, default=1e-6, help="stop at this relative objective change (1e-6)")
    parser.add_argument("--max-iterations", type=int, default=200, help="SCA iterations at most")
    parser.add_argument(
        "--scheme",
        choices=["tight", "zeng"],
        default="tight",
        help="convex approximation: tight (default) or zeng (the paper's slacks)",
    )
    parser.add_argument(
        "--initial",
        choices=["fly-hover-tuned", "fly-hover", "straight"],
        default="fly-hover-tuned",
        help="starting trajectory (straight: the authors' chord at 18 m/s)",
    )
    parser.add_argument("--delta-max", type=float, default=1.0, help="segment length cap in metres (1)")
    parser.add_argument(
        "--segments",
        type=int,
        default=None,
        help="segments per pass (default 2 d_th / delta_max + 1, the paper's M + 1)",
    )
    parser.add_argument("--coarse-segments", type=int, default=0, help="coarse-to-fine: solve this grid first")
    parser.add_argument(
        "--time-limit",
        type=float,
        default=None,
        metavar="SEC",
        help="routing solve time limit (default: 300 s, as for solve)",
    )
    parser.add_argument(
        "--threads", type=_threads, default=1, metavar="N", help="routing solver threads, at most the machine's cores"
    )
    parser.add_argument("--plot", metavar="FILE", help="write a figure of the refined pass or route")
    parser.add_argument("--history", action="store_true", help="include every SCA iteration in --json output")
    parser.add_argument("--list-conic-solvers", action="store_true", help="show which conic solvers can run the SCA")
    parser.add_argument("--json", action="store_true", help="print one JSON object instead of text")


def _options(args: argparse.Namespace, initial_speed: float | None = None) -> Any:
    from uavbench.formulations.refinement.loop import SCAOptions

    try:
        kwargs: dict[str, Any] = {
            "scheme": args.scheme,
            "tol": args.tol,
            "max_iterations": args.max_iterations,
            "initial": args.initial,
            "coarse_segments": args.coarse_segments,
        }
        if initial_speed is not None:
            kwargs["initial_speed_mps"] = initial_speed
        return SCAOptions(**kwargs)
    except ValueError as exc:
        raise UserError(f"bad refinement option: {exc}") from None


def _discretisation(args: argparse.Namespace, radius_m: float) -> Any:
    from uavbench.formulations.refinement.discretisation import Discretisation

    try:
        if args.segments is None:
            return Discretisation.paper(radius_m, args.delta_max)
        return Discretisation(args.segments, args.delta_max)
    except ValueError as exc:
        raise UserError(f"bad discretisation: {exc}") from None


def _conic(name: str | None, json_out: bool) -> tuple[str | None, int | None]:
    """Resolve the conic solver; (name, None) if usable, else (None, exit code) after reporting."""
    from uavbench.formulations.refinement.conic import CONIC_SOLVERS, conic_solver_info

    key = (name or "clarabel").strip().lower()
    if key not in CONIC_SOLVERS:
        raise UserError(f"unknown conic solver {name!r}: choose one of {', '.join(CONIC_SOLVERS)}")
    info = conic_solver_info(key)
    if info.available:
        return key, None
    status = "not_applicable" if not info.applicable else "unavailable"
    if json_out:
        print(json.dumps({"status": status, "conic_solver": key, "reason": info.reason}, indent=1))
    raise UserError(f"conic solver {key!r}: {info.reason}")


def _list_solvers(json_out: bool) -> int:
    from uavbench.formulations.refinement.conic import conic_solver_table

    rows = [i.to_dict() for i in conic_solver_table()]
    if json_out:
        print(json.dumps(rows, indent=1))
        return EXIT_OK
    for r in rows:
        state = "available" if r["available"] else r["reason"]
        print(f"{r['name']:<9} {state}")
    return EXIT_OK


def _pass_lines(p: Any, indent: str = "") -> list[str]:
    loose = p.loose_stop
    loose_txt = "never" if loose is None else f"iteration {loose['iteration']} (objective {loose['objective']:.9g})"
    d = p.discretisation
    return [
        f"{indent}{p.solver}: {p.status} after {p.iterations} iterations; {d.segments} segments of <= "
        f"{d.delta_max_m:g} m (path {p.check.length_m:.3f} m of at most {d.max_length_m:g} m)",
        f"{indent}  objective {p.objective:.10g}   energy {p.energy_j:.6g} J   time {p.time_s:.6g} s",
        f"{indent}  fly-hover objective {p.fly_hover['objective']:.10g} (energy {p.fly_hover['energy_j']:.6g} J, "
        f"time {p.fly_hover['time_s']:.6g} s at {p.fly_hover['speed_mps']:g} m/s)",
        f"{indent}  wall {p.wall_time_s:.3f} s = compile {p.compile_time_s:.3f} s + solve {p.solve_time_s:.3f} s "
        f"+ other {max(p.wall_time_s - p.compile_time_s - p.solve_time_s, 0.0):.3f} s; "
        f"10% rule would stop at {loose_txt}",
        f"{indent}  checker: data {p.check.data_bits:.9g} of {p.check.data_required_bits:.9g} bits, max speed "
        f"{p.check.max_speed_mps:.4g} m/s, max distance {p.check.max_distance_m:.6g} m",
    ]


def _run_reference(args: argparse.Namespace) -> int:
    from uavbench.formulations.refinement.errors import DiscretisationTooShort, RefinementError
    from uavbench.formulations.refinement.loop import refine_pass
    from uavbench.reference_case import load_reference_case

    if args.instance or args.formulation or args.lam is not None or args.weights is not None:
        raise UserError("--reference-case runs the stored pass: give no instance, --formulation, --lambda or --weights")
    if args.solver and args.conic_solver and args.solver.lower() != args.conic_solver.lower():
        raise UserError("with --reference-case, --solver is the conic solver: give it once")
    _check_plot(args)
    case = load_reference_case(args.reference_case)
    solver, _ = _conic(args.conic_solver or args.solver, args.json)
    disc = _discretisation(args, case.spec.radius_m)
    opts = _options(args, case.initial_speed_mps)
    try:
        result = refine_pass(case.spec, solver or "clarabel", disc, opts)
    except DiscretisationTooShort as exc:
        raise UserError(str(exc)) from None
    except RefinementError as exc:
        print(f"uavbench: refinement failed: {exc}", file=sys.stderr)
        return EXIT_SOLVER
    if args.plot:
        _plot_pass(result, case.spec, args.plot, "reference pass")
    if args.json:
        data = result.to_dict(include_history=args.history)
        data["reference_case"] = case.source
        print(json.dumps(data, indent=1, default=float))
    else:
        print(
            f"reference pass from {case.source}: sensor {case.spec.sensor_xy}, D = {case.spec.data_bits:.6g} bits, "
            f"weights time {case.spec.time_weight:.6g}, energy {case.spec.energy_weight:.6g}"
        )
        print("\n".join(_pass_lines(result)))
    return EXIT_OK


def _check_plot(args: argparse.Namespace) -> None:
    if args.plot:
        from uavbench.user_input import check_output_path

        check_output_path(args.plot, "figure")


def _plot_pass(result: Any, spec: Any, path: str, title: str) -> None:
    from uavbench.reports.trajectory_plots import plot_pass

    info = (
        f"objective {result.objective:.6g}\nenergy {result.energy_j:.1f} J\ntime {result.time_s:.3f} s\n"
        f"fly-hover {result.fly_hover['objective']:.6g}\n{result.discretisation.segments} segments"
    )
    plot_pass(result.waypoints, result.durations_s, spec.sensor_xy, spec.radius_m, path, title=title, info=info)


def _run_route(args: argparse.Namespace) -> int:
    from uavbench.cli import solve_time_limit
    from uavbench.formulations.refinement.errors import DiscretisationTooShort, RefinementError
    from uavbench.formulations.refinement.route import refine_route
    from uavbench.instances.fileformat import load
    from uavbench.solve import run_solve

    if not args.instance:
        raise UserError("give an INSTANCE file (or --reference-case DIR)")
    if not args.formulation:
        raise UserError("route mode needs --formulation")
    if args.lam is None and args.weights is None:
        raise UserError("give exactly one of --weights A,B and --lambda L")
    _check_plot(args)
    instance = load(args.instance)
    if instance.layout is None:
        raise UserError(f"{args.instance} holds only arc matrices: refinement needs sensor positions (a layout)")
    conic, _ = _conic(args.conic_solver, args.json)
    disc = _discretisation(args, 50.0)
    opts = _options(args)
    route = run_solve(
        instance,
        args.formulation,
        args.solver,
        weights=args.weights,
        lam=args.lam,
        time_limit_s=solve_time_limit(args.formulation, args.time_limit),
        threads=args.threads,
    )
    if route.status not in HAS_ANSWER or not route.trips:
        raise UserError(f"the route solve ended '{route.status}' without a route to refine: {route.message}")
    w = route.weights
    assert route.energy_j is not None and route.avg_aoi_s is not None  # set with the route's trips
    try:
        refined = refine_route(
            instance.layout,
            route.trips,
            float(w["energy"]),
            float(w["aoi_sum"]),
            energy_before_j=float(route.energy_j),
            avg_aoi_before_s=float(route.avg_aoi_s),
            objective_constant=float(w.get("constant", 0.0)),
            solver=conic or "clarabel",
            disc=disc,
            options=opts,
        )
    except DiscretisationTooShort as exc:
        raise UserError(str(exc)) from None
    except RefinementError as exc:
        print(f"uavbench: refinement failed: {exc}", file=sys.stderr)
        return EXIT_SOLVER
    if args.plot:
        from uavbench.reports.trajectory_plots import plot_route

        info = (
            f"energy {refined.energy_before_j:.0f} -> {refined.energy_after_j:.0f} J\n"
            f"avg AoI {refined.avg_aoi_before_s:.2f} -> {refined.avg_aoi_after_s:.2f} s"
        )
        plot_route(
            instance.layout.depot_xy,
            instance.layout.sensors_xy,
            refined.trips,
            {p.sensor: p.waypoints for p in refined.passes},
            refined.radius_m,
            args.plot,
            title=f"{instance.name}: {args.formulation}, refined passes",
            info=info,
        )
    if args.json:
        data = refined.to_dict(include_history=args.history)
        data["instance"] = instance.name
        data["route"] = route.to_dict()
        data["per_pass_weights"] = (
            "time weight of the pass over the k-th sensor of a trip = k * aoi_sum weight (it delays that "
            "sensor and the k-1 before it); energy weight = the route's energy weight"
        )
        print(json.dumps(data, indent=1, default=float))
        return EXIT_OK
    print(
        f"{instance.name}: route {route.formulation}/{route.solver} {route.status}, trips "
        + "  ".join("0-" + "-".join(map(str, t)) + "-0" for t in refined.trips)
    )
    ch_e = refined.energy_after_j / refined.energy_before_j - 1
    ch_a = refined.avg_aoi_after_s / refined.avg_aoi_before_s - 1
    print(f"  energy   {refined.energy_before_j:.6g} J -> {refined.energy_after_j:.6g} J ({ch_e:+.2%})")
    print(f"  avg AoI  {refined.avg_aoi_before_s:.6g} s -> {refined.avg_aoi_after_s:.6g} s ({ch_a:+.2%})")
    if refined.objective_before is not None:
        print(f"  objective {refined.objective_before:.8g} -> {refined.objective_after:.8g}")
    print(
        f"  refinement wall {refined.wall_time_s:.3f} s (compile {refined.compile_time_s:.3f} s, "
        f"solve {refined.solve_time_s:.3f} s) for {len(refined.passes)} passes"
    )
    for p in refined.passes:
        print(f"  sensor {p.sensor}:")
        print("\n".join(_pass_lines(p, "    ")))
    return EXIT_OK


def run(args: argparse.Namespace) -> int:
    if args.list_conic_solvers:
        return _list_solvers(args.json)
    if not (args.tol > 0 and args.tol < 1):
        raise UserError(f"--tol must lie in (0, 1), got {args.tol}")
    if args.max_iterations < 1:
        raise UserError(f"--max-iterations must be >= 1, got {args.max_iterations}")
    if args.reference_case:
        return _run_reference(args)
    return _run_route(args)
