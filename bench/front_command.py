"""``uavbench front``: the energy-AoI Pareto front of an instance.

::

    uavbench front INSTANCE --method weighted-sum|epsilon|pareto-dp|exact|certified [--formulation F] [--solver S]
                   [--time-limit SEC] [--lambda-step 0.01] [--every-lambda] [--threads N]
                   [--plot FILE] [--json]

``weighted-sum`` is the paper's lambda sweep (supported points only, never ``complete``);
``epsilon`` is the exact epsilon-constraint method over any MILP formulation and solver, or over
the dynamic program; ``pareto-dp`` is the exact bi-objective dynamic program (no MILP solver,
K <= 16); ``exact`` picks the fastest exact method for K (the dynamic program up to K = 12, the
two-phase method over reduced position MILPs above, with ``--solver``, default HiGHS) and says
``complete: true`` only with its proof (the two-phase method also gives ``lower_bound_set`` and
``hv_gap``: exact where its proof closed, bounded where a time limit left boxes open; 0 when
complete); ``certified --time-limit SEC`` returns a heuristic upper
set (with exact points where a weighted branch-price-and-cut on ``--solver``, default HiGHS,
finishes) with a lower bound set (``lower_bound_set``, [energy_j, avg_aoi_s] vertices) and the relative
hypervolume gap ``hv_gap`` between them, within the time given. Without ``--formulation`` the
dynamic program is used where it fits (and no ``--solver``
was asked for), else ``flow-strong``; a MILP formulation without ``--solver`` uses HiGHS. The
whole front has a time limit of 600 s unless ``--time-limit`` says otherwise.

With ``--json`` one object is printed: ``method``, ``complete`` (true only when the method proved
the front exact), ``status``, ``time_s``, ``points`` (sorted by energy, each with ``energy_j``,
``avg_aoi_s``, ``aoi_sum_s``, ``trips`` and, for the weighted sum, the ``lambdas`` that gave it),
and details. Every point has been recomputed by the independent checker. Exit codes: 0 done,
1 solver failure, 2 bad input, 3 time limit reached (the partial front is printed first).
"""

from __future__ import annotations

import argparse
import sys
from typing import Any

from uavbench.errors import UserError
from uavbench.status import Status

EXIT_OK, EXIT_SOLVER, EXIT_INPUT, EXIT_TIME_LIMIT = 0, 1, 2, 3
DEFAULT_SOLVER = "highs"
#: the whole front's time limit when none is given
DEFAULT_TIME_LIMIT_S = 600.0


def _positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not value > 0:
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text!r}")
    return value


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a number >= 1, got {value}")
    return value


def _threads(text: str) -> int:
    from uavbench.user_input import check_threads

    try:
        return check_threads(_positive_int(text), "thread count")
    except UserError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from uavbench.formulations.pareto import METHODS

    parser.add_argument("instance", help="instance file (JSON)")
    parser.add_argument(
        "--method",
        "-m",
        choices=METHODS,
        default="epsilon",
        help="weighted-sum (the paper's sweep), epsilon (exact), pareto-dp (exact, DP only), "
        "exact (fastest exact method for K), certified (upper + lower bound sets, "
        "needs --time-limit)",
    )
    parser.add_argument(
        "--formulation",
        "-f",
        default=None,
        metavar="NAME",
        help="a multi-return MILP or DP formulation (names: uavbench formulations); "
        "default: dp where it fits, else flow-strong",
    )
    parser.add_argument(
        "--solver",
        "-s",
        default=None,
        help=f"MILP solver (names: uavbench solvers); default {DEFAULT_SOLVER} for MILPs",
    )
    parser.add_argument(
        "--time-limit",
        type=_positive_float,
        default=DEFAULT_TIME_LIMIT_S,
        metavar="SEC",
        help="for the whole front; on reaching it the partial front is printed (exit 3)",
    )
    parser.add_argument(
        "--lambda-step", type=_positive_float, default=0.01, help="weighted-sum grid step (default 0.01, the paper's)"
    )
    parser.add_argument(
        "--every-lambda",
        action="store_true",
        help="weighted-sum: solve every grid lambda (same points as the default bisection)",
    )
    parser.add_argument(
        "--threads", type=_threads, default=1, metavar="N", help="solver threads, at most the machine's cores"
    )
    parser.add_argument("--plot", metavar="FILE", help="also write a figure of the front (.png, .svg, .pdf)")
    parser.add_argument("--json", action="store_true", help="print one JSON object instead of text")


def _check_figure_format(path: str) -> None:
    """Fail before computing if matplotlib cannot write this file type."""
    from pathlib import Path

    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    suffix = Path(path).suffix.lstrip(".").lower()
    known = Figure().canvas.get_supported_filetypes()
    if suffix not in known:
        raise UserError(f"cannot write figure {path!r}: the suffix must be one of .{', .'.join(sorted(known))}")


def _format(front: Any) -> str:
    head = (
        f"{front.method} front over {front.formulation}/{front.solver} on {front.instance} "
        f"(K = {front.num_sensors}, {front.mode} mode): {len(front.points)} points, "
        f"{'complete' if front.complete else 'not proven complete'} ({front.status}), "
        f"{front.time_s:.2f} s, {front.solves} solves"
    )
    lines = [head, f"  {'energy J':>12} {'avg AoI s':>11}  trips"]
    for p in front.points:
        trips = "  ".join("0-" + "-".join(map(str, t)) + "-0" for t in p.trips)
        lines.append(f"  {p.energy_j:12.2f} {p.avg_aoi_s:11.4f}  {trips}")
    if front.hv_gap is not None:
        lines.append(
            f"  lower bound set: {len(front.lower_bound_set or [])} vertices; hypervolume gap {100 * front.hv_gap:.3f}%"
        )
    if front.message:
        lines.append(f"  note: {front.message}")
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    from uavbench.formulations.pareto import DP_FORMULATIONS, FrontSolveError, build_front, resolve_formulation_name
    from uavbench.formulations.solvers.base import native_stdout_to_stderr
    from uavbench.instances.fileformat import load
    from uavbench.solve import resolve_formulation, resolve_solver
    from uavbench.user_input import check_output_path

    if args.plot:
        check_output_path(args.plot, "figure")
        _check_figure_format(args.plot)
    instance = load(args.instance)
    if args.method in ("exact", "certified"):
        return _run_large(args, instance)
    name = resolve_formulation_name(instance, args.method, args.formulation, args.solver)
    form = resolve_formulation(name)
    adapter = None
    if form.required_solver is not None and name not in DP_FORMULATIONS:
        adapter = resolve_solver(args.solver or DEFAULT_SOLVER)
    elif args.solver is not None:
        raise UserError(f"formulation {name!r} needs no solver: drop --solver {args.solver}")
    try:
        with native_stdout_to_stderr():  # keep stdout for the result alone
            front = build_front(
                instance,
                args.method,
                form,
                adapter,
                time_limit_s=args.time_limit,
                threads=args.threads,
                lambda_step=args.lambda_step,
                every_lambda=args.every_lambda,
            )
    except FrontSolveError as exc:
        print(f"uavbench: solver failure: {exc}", file=sys.stderr)
        return EXIT_SOLVER
    return _finish(args, front)


def _run_large(args: argparse.Namespace, instance: Any) -> int:
    """``--method exact`` (route chosen by K) and ``--method certified``."""
    from uavbench.formulations.base import needs_mip
    from uavbench.formulations.pareto import build_front
    from uavbench.formulations.pareto_exact import ExactSolveError
    from uavbench.formulations.pareto_methods import exact_route
    from uavbench.formulations.solvers.base import native_stdout_to_stderr
    from uavbench.solve import resolve_solver

    if args.formulation is not None:
        raise UserError(f"method {args.method!r} chooses its own route: drop --formulation {args.formulation}")
    adapter = None
    if args.method == "certified" or exact_route(instance.num_sensors) != "pareto-dp":
        adapter = resolve_solver(args.solver or DEFAULT_SOLVER)
        reason = needs_mip(adapter)
        if reason is not None:
            raise UserError(f"method {args.method!r} solves integer programs: {reason}")
    elif args.solver is not None:
        raise UserError(f"the dynamic program at this K needs no solver: drop --solver {args.solver}")
    try:
        with native_stdout_to_stderr():
            front = build_front(
                instance, args.method, "dp", adapter, time_limit_s=args.time_limit, threads=args.threads
            )
    except ExactSolveError as exc:
        print(f"uavbench: solver failure: {exc}", file=sys.stderr)
        return EXIT_SOLVER
    return _finish(args, front)


def _finish(args: argparse.Namespace, front: Any) -> int:
    if args.plot:
        from uavbench.reports.pareto_plots import save_front_plot

        save_front_plot(front, args.plot)
    if args.json:
        from uavbench.result import json_text

        print(json_text(front.to_dict()))
    else:
        print(_format(front))
    if front.status == Status.TIME_LIMIT:
        print(f"uavbench: time limit of {args.time_limit:g} s reached: the front above is partial", file=sys.stderr)
        return EXIT_TIME_LIMIT
    return EXIT_OK
