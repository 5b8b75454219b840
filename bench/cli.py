"""The ``uavbench`` command line. Each subcommand parses, calls the library, prints, and exits.

Exit codes: 0 success; 1 a solver error or infeasible answer; 2 bad input or an impossible request
(one line on stderr, never a traceback); 3 a time limit reached (the best result is still printed);
4 a mismatch between a solver's claim and the independent checker.
"""

from __future__ import annotations

import argparse
import os
import sys
import warnings
from collections.abc import Sequence
from typing import Any, NoReturn

from uavbench.errors import UserError
from uavbench.status import PROVEN, Status
from uavbench.user_input import MAX_WEIGHT, check_output_path, check_seed, check_threads, check_weights

EXIT_OK, EXIT_SOLVER, EXIT_INPUT, EXIT_TIME_LIMIT, EXIT_MISMATCH = 0, 1, 2, 3, 4
#: ``solve``'s time limit when none is given (the heuristic keeps its own budget, HEURISTIC_BUDGET_S)
DEFAULT_TIME_LIMIT_S = 300.0
HEURISTIC_BUDGET_S = 10.0
#: ``demo``'s time limit per route
DEMO_TIME_LIMIT_S = 60.0


class HelpFormatter(argparse.ArgumentDefaultsHelpFormatter):
    """Adds "(default: X)" to an option's help ("none" for None) unless the help already names its
    default or there is none to name (a flag, a required option)."""

    def _get_help_string(self, action: argparse.Action) -> str | None:
        text = action.help or ""
        takes_value = action.nargs != 0
        if "default" in text or not takes_value or action.required or action.default is argparse.SUPPRESS:
            return text
        if action.default is None or action.default == []:
            return f"{text} (default: none)" if action.option_strings or action.nargs == "?" else text
        return super()._get_help_string(action)


class OneLineParser(argparse.ArgumentParser):
    """A usage error is one line on stderr and exit 2, like every other bad input."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        kwargs.setdefault("formatter_class", HelpFormatter)
        super().__init__(*args, **kwargs)

    def error(self, message: str) -> NoReturn:
        self.exit(EXIT_INPUT, f"{self.prog}: error: {message} (see '{self.prog} --help')\n")


def _user_check(check: Any, *args: Any) -> Any:
    try:
        return check(*args)
    except UserError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def _weights_arg(text: str) -> tuple[float, float]:
    parts = text.split(",")
    if len(parts) != 2:
        raise argparse.ArgumentTypeError(f"expected A,B (two numbers), got {text!r}")
    try:
        a, b = float(parts[0]), float(parts[1])
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected A,B (two numbers), got {text!r}") from None
    return _user_check(check_weights, a, b, "weights")


def _threads_arg(text: str) -> int:
    return _user_check(check_threads, _positive_int(text), "thread count")


def _seed_arg(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
    return _user_check(check_seed, value, "seed")


def _time_limit_arg(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number of seconds, got {text!r}") from None
    if not (value > 0 and value < float("inf")):
        raise argparse.ArgumentTypeError(f"expected a positive number of seconds, got {text!r}")
    return value


def _data_arg(text: str) -> float | tuple[float, float]:
    try:
        if ":" in text:
            low, high = text.split(":", 1)
            return float(low), float(high)
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected MBIT or LOW:HIGH, got {text!r}") from None


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a number >= 1, got {value}")
    return value


def _lambda_arg(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number in [0, 1], got {text!r}") from None
    if not 0.0 <= value <= 1.0:
        raise argparse.ArgumentTypeError(f"lambda must lie in [0, 1], got {text}")
    return value


def _add_objective(p: argparse.ArgumentParser) -> None:
    group = p.add_mutually_exclusive_group(required=True)
    group.add_argument(
        "--lambda",
        dest="lam",
        type=_lambda_arg,
        metavar="L",
        help="the paper's P2 scalarisation weight in [0, 1] (normalised by the exact extremes); "
        "no default: give --lambda or --weights",
    )
    group.add_argument(
        "--weights",
        type=_weights_arg,
        metavar="A,B",
        help=f"raw weights: A * energy + B * sum of AoI, each in [0, {MAX_WEIGHT:g}], not both 0; "
        "no default: give --weights or --lambda",
    )


def _formulation_help(extra: str = "") -> str:
    from uavbench.formulations import formulation_names

    return f"one of: {', '.join(formulation_names())}{extra} (what each is: uavbench formulations)"


def _solver_help(what: str) -> str:
    from uavbench.formulations.solvers import solver_names

    return f"{what}: one of {', '.join(solver_names())} (which are installed: uavbench solvers)"


def _load_instance(path: str) -> Any:
    from uavbench.instances.fileformat import load

    return load(path)


def _print_json(data: object) -> None:
    from uavbench.result import json_text

    print(json_text(data))


def cmd_generate(args: argparse.Namespace) -> int:
    from uavbench.instances.fileformat import save
    from uavbench.instances.generate import generate, paper_instance

    check_output_path(args.output, "instance file")
    if args.preset == "paper":
        if args.layout != "uniform" or args.side != 1000.0 or args.data_mbit != 500.0:
            raise UserError("--preset paper fixes the layout, side, depot and data size: give only --speed and --seed")
        instance = paper_instance(args.sensors, seed=args.seed, speed=args.speed, hover_power_source=args.hover_power)
    else:
        instance = generate(
            args.sensors,
            seed=args.seed,
            layout=args.layout,
            side_m=args.side,
            depot=args.depot,
            speed=args.speed,
            data_mbit=args.data_mbit,
            hover_power_source=args.hover_power,
        )
    save(instance, args.output)
    print(f"wrote {args.output}: {instance.name}, K = {instance.num_sensors}, hash {instance.content_hash()[:12]}")
    return EXIT_OK


def cmd_import_dat(args: argparse.Namespace) -> int:
    from uavbench.instances.fileformat import import_coefficients, save

    check_output_path(args.output, "instance file")
    instance = import_coefficients(args.t_coef, args.e_coef, name=args.name)
    save(instance, args.output)
    print(
        f"wrote {args.output}: {instance.name}, K = {instance.num_sensors} "
        "(use --weights 1,1 for the authors' objective)"
    )
    return EXIT_OK


def _result_exit(result: Any) -> int:
    status = result.status
    if status in (Status.OPTIMAL, Status.FEASIBLE):
        return EXIT_OK
    if status == Status.TIME_LIMIT:
        gap = (
            "no solution"
            if result.trips is None
            else (f"gap {result.gap:.3%}" if result.gap is not None else "gap unknown")
        )
        print(f"uavbench: time limit of {result.time_limit_s:g} s reached ({gap})", file=sys.stderr)
        return EXIT_TIME_LIMIT
    if status == Status.NOT_APPLICABLE:
        print(f"uavbench: error: not applicable: {result.message}", file=sys.stderr)
        return EXIT_INPUT
    if status == Status.MISMATCH:
        print(f"uavbench: mismatch: {result.message}", file=sys.stderr)
        return EXIT_MISMATCH
    print(f"uavbench: solver ended '{status}': {result.message}", file=sys.stderr)
    return EXIT_SOLVER


def _format_result(r: Any) -> str:
    lines = [f"{r.formulation} / {r.solver} on {r.instance} (K = {r.num_sensors}): {r.status}"]
    if r.objective is not None:
        bound = "n/a" if r.bound is None else f"{r.bound:.10g}"
        gap = "n/a" if r.gap is None else f"{r.gap:.2e}"
        lines.append(f"  objective {r.objective:.10g}   bound {bound}   gap {gap}")
        lines.append(f"  energy {r.energy_j:.6g} J   average AoI {r.avg_aoi_s:.6g} s   trips {len(r.trips)}")
        lines.append("  trips: " + "  ".join("0-" + "-".join(map(str, t)) + "-0" for t in r.trips))
    lines.append(f"  build {r.build_time_s:.3f} s   solve {r.solve_time_s:.3f} s   nodes {r.nodes}")
    if r.normalisation:
        n = r.normalisation
        lines.append(
            f"  normalisation ({'' if n.get('exact', True) else 'APPROXIMATE, '}{n['method']}): "
            f"E in [{n['e_min']:.6g}, {n['e_max']:.6g}] J, "
            f"avg AoI in [{n['a_min']:.6g}, {n['a_max']:.6g}] s"
        )
    if r.message and r.status not in PROVEN:
        lines.append(f"  note: {r.message}")
    return "\n".join(lines)


def solve_time_limit(formulation: str, given: float | None) -> float:
    """The time limit ``solve`` uses: the one given, else the heuristic's budget or the default."""
    if given is not None:
        return given
    return HEURISTIC_BUDGET_S if formulation == "heuristic" else DEFAULT_TIME_LIMIT_S


def cmd_solve(args: argparse.Namespace) -> int:
    from uavbench.formulations.solvers.base import native_stdout_to_stderr
    from uavbench.solve import run_solve

    instance = _load_instance(args.instance)
    with native_stdout_to_stderr():  # keep stdout for the result alone
        result = run_solve(
            instance,
            args.formulation,
            args.solver,
            weights=args.weights,
            lam=args.lam,
            time_limit_s=solve_time_limit(args.formulation, args.time_limit),
            threads=args.threads,
            verbose=args.verbose,
            subproblem_solver=args.subproblem_solver,
            iterations=args.iterations,
            seed=args.seed,
            normalisation_method=args.normalisation,
        )
    if args.json:
        _print_json(result.to_dict())
    else:
        print(_format_result(result))
    return _result_exit(result)


def cmd_solvers(args: argparse.Namespace) -> int:
    from uavbench.formulations.solvers import get_solver, solver_names

    rows: list[dict[str, Any]] = []
    for name in solver_names():
        adapter = get_solver(name)
        probe = adapter.probe()
        rows.append(
            {
                "name": name,
                "available": probe.available,
                "version": probe.version,
                "capabilities": sorted(c.value for c in adapter.capabilities),
                "reason": probe.reason,
                "description": adapter.description,
            }
        )
    if args.json:
        _print_json(rows)
        return EXIT_OK
    for row in rows:
        state = f"{row['version']}" if row["available"] else f"unavailable ({row['reason']})"
        print(f"{row['name']:<13} {state}")
        print(f"{'':<13} {', '.join(row['capabilities'])}")
    return EXIT_OK


def cmd_formulations(args: argparse.Namespace) -> int:
    from uavbench.formulations import FormulationError, formulation_names, get_formulation

    for name in formulation_names():
        try:
            info = get_formulation(name).info
        except FormulationError as exc:  # a plugin that fails to load is listed with its reason
            print(f"{name:<15} unavailable ({exc})")
            continue
        print(f"{name:<15} {info.kind:<13} {info.mode:<7} {info.description}")
    return EXIT_OK


def cmd_export_mps(args: argparse.Namespace) -> int:
    from uavbench.formulations import MilpFormulation
    from uavbench.formulations.base import optimised_weights
    from uavbench.formulations.solvers import SolveOptions
    from uavbench.formulations.solvers.highs import HighsAdapter
    from uavbench.instances.evaluation import Weights
    from uavbench.normalisation import compute_normalisation
    from uavbench.solve import resolve_formulation, resolve_solver

    check_output_path(args.output, "MPS file")
    instance = _load_instance(args.instance)
    form = resolve_formulation(args.formulation)
    if not isinstance(form, MilpFormulation):
        raise UserError(f"formulation {args.formulation!r} builds no MILP model to export")
    if args.lam is not None:
        adapter = resolve_solver(args.solver)
        weights = compute_normalisation(instance, form, adapter, SolveOptions()).weights(args.lam, instance.num_sensors)
    else:
        weights = Weights(*args.weights)
    built = form.build(instance, optimised_weights(form.info, weights))
    if built.separator is not None:
        print("uavbench: warning: this model relies on lazy rows, which an MPS file cannot hold", file=sys.stderr)
    HighsAdapter().write_mps(built.model, args.output)
    m = built.model
    print(f"wrote {args.output}: {m.num_vars} variables ({m.num_integer} integer), {m.num_rows} rows")
    return EXIT_OK


def cmd_check(args: argparse.Namespace) -> int:
    from uavbench.instances.evaluation import evaluate

    instance = _load_instance(args.instance)
    try:
        trips = [[int(s) for s in part.split(",") if s.strip()] for part in args.trips.split(";")]
    except ValueError:
        raise UserError(f"--trips must look like '1,2;3,4', got {args.trips!r}") from None
    ev = evaluate(instance, trips)
    _print_json({"trips": ev.trips, "energy_j": ev.energy_j, "avg_aoi_s": ev.avg_aoi_s, "aoi_sum_s": ev.aoi_sum_s})
    return EXIT_OK


def cmd_demo(args: argparse.Namespace) -> int:
    from uavbench.demo import run_demo

    return run_demo(args.sensors, args.seed, args.lam, solver=args.solver, time_limit_s=args.time_limit)


#: subcommands that live in modules of their own: name -> (module, help)
COMMAND_MODULES: dict[str, tuple[str, str]] = {
    "refine": ("uavbench.refine_command", "refine passes over sensors by successive convex approximation"),
    "front": ("uavbench.front_command", "build the energy-AoI Pareto front of an instance"),
    "run": ("uavbench.run_command", "run a benchmark matrix into a results store"),
    "report": ("uavbench.report_command", "turn a results store into tables, figures and an HTML report"),
}


def _module_commands() -> list[tuple[str, str, object]]:
    """(name, help, module) for each command module that is present; each exposes
    ``add_arguments(parser)`` and ``run(args) -> int``."""
    import importlib

    found: list[tuple[str, str, object]] = []
    for name, (module_name, help_text) in COMMAND_MODULES.items():
        try:
            module = importlib.import_module(module_name)
        except ModuleNotFoundError as exc:
            if exc.name == module_name:
                continue
            raise
        found.append((name, help_text, module))
    return found


def build_parser() -> argparse.ArgumentParser:
    from uavbench import __version__
    from uavbench.instances.generate import DEPOT_POSITIONS, LAYOUTS

    parser = OneLineParser(prog="uavbench", description="UAV energy/AoI routing benchmark suite")
    parser.add_argument("--version", action="version", version=f"uavbench {__version__}")
    parser.add_argument(
        "--verbose",
        dest="verbose_all",
        action="store_true",
        help="show what the solvers print (banners, warnings; their logs under solve), on stderr",
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    def command(name: str, help_text: str) -> argparse.ArgumentParser:
        return sub.add_parser(name, help=help_text, description=help_text, formatter_class=HelpFormatter)

    p = command("demo", "generate a small instance, solve it every way, and compare (the default job)")
    p.add_argument("--sensors", type=_positive_int, default=8, metavar="K", help="number of sensors K")
    p.add_argument("--seed", type=_seed_arg, default=1, help="generator seed (>= 0)")
    p.add_argument(
        "--lambda",
        dest="lam",
        type=_lambda_arg,
        default=0.5,
        metavar="L",
        help="the paper's P2 scalarisation weight in [0, 1]",
    )
    p.add_argument(
        "--solver",
        "-s",
        default=None,
        help=_solver_help("MILP solver of every MILP route and of the normalisation above K = 14")
        + "; default: HiGHS, plus flow-strong and benders-bc-strong with every installed MILP solver",
    )
    p.add_argument(
        "--time-limit",
        type=_time_limit_arg,
        default=DEMO_TIME_LIMIT_S,
        metavar="SEC",
        help="time limit of each route (a route that reaches it is listed, exit 3)",
    )
    p.set_defaults(func=cmd_demo)

    p = command("generate", "write a seeded random instance")
    p.add_argument("--sensors", "-K", type=_positive_int, required=True, metavar="K", help="number of sensors K")
    p.add_argument("--seed", type=_seed_arg, default=0, help="generator seed (>= 0); same seed, same file")
    p.add_argument("--layout", choices=LAYOUTS, default="uniform", help="sensor positions")
    p.add_argument("--depot", choices=DEPOT_POSITIONS, default="centre", help="depot position")
    p.add_argument("--side", type=float, default=1000.0, metavar="M", help="side of the square area in metres")
    p.add_argument(
        "--speed",
        default="MR",
        help="flying speed: ME (10.2 m/s, minimum energy per metre), MR (18.3 m/s, maximum range), "
        "MAX (30 m/s) or a speed in m/s",
    )
    p.add_argument(
        "--data-mbit",
        type=_data_arg,
        default=500.0,
        metavar="MBIT|LOW:HIGH",
        help="data per sensor: MBIT for all, or uniform in LOW:HIGH",
    )
    p.add_argument(
        "--preset",
        choices=["paper"],
        default=None,
        help="paper: uniform, 1000 m square, depot at a corner (reproduces the paper's Fig. 4 ratios); default: none",
    )
    p.add_argument(
        "--hover-power",
        choices=["table", "model"],
        default="table",
        help="table: 165 W (Table I); model: P(0) = 168.5 W",
    )
    p.add_argument("-o", "--output", required=True, metavar="FILE", help="instance file to write (JSON)")
    p.set_defaults(func=cmd_generate)

    p = command("import-dat", "import the authors' T_coef.dat and E_coef.dat")
    p.add_argument("t_coef", help="the authors' T_coef.dat (C^T, nested list of numbers)")
    p.add_argument("e_coef", help="the authors' E_coef.dat (C^E, nested list of numbers)")
    p.add_argument("--name", default="reference-K8", help="instance name stored in the file")
    p.add_argument("-o", "--output", required=True, metavar="FILE", help="instance file to write (JSON)")
    p.set_defaults(func=cmd_import_dat)

    p = command("solve", "solve one instance with one formulation and solver")
    p.add_argument("instance", help="instance file (JSON)")
    p.add_argument("--formulation", "-f", required=True, metavar="NAME", help=_formulation_help())
    p.add_argument(
        "--solver",
        "-s",
        default=None,
        help=_solver_help("MILP solver") + "; default: none, needed by MILP and decomposition "
        "formulations (auto: highs; dp, dp-*, star, heuristic need none)",
    )
    _add_objective(p)
    p.add_argument(
        "--normalisation",
        choices=["exact", "approx"],
        default="exact",
        help="how --lambda finds the P2 extremes: exact (dp, or branch-and-cut at larger K; default) or approx "
        "(heuristic energy end, reported as approximate)",
    )
    p.add_argument(
        "--time-limit",
        type=_time_limit_arg,
        default=None,
        metavar="SEC",
        help=f"stop after SEC seconds with the best answer so far (exit 3); default "
        f"{DEFAULT_TIME_LIMIT_S:g} s, for the heuristic its budget of {HEURISTIC_BUDGET_S:g} s",
    )
    p.add_argument(
        "--threads", type=_threads_arg, default=1, metavar="N", help="solver threads, at most the machine's cores"
    )
    p.add_argument("--json", action="store_true", help="print one JSON object instead of text")
    p.add_argument("--verbose", action="store_true", help="show the solver's own log and output (on stderr)")
    p.add_argument(
        "--subproblem-solver",
        default=None,
        metavar="NAME",
        help="Benders routes: LP adapter for the subproblem (highs, clarabel, osqp, ...); default closed-form",
    )
    p.add_argument(
        "--iterations",
        type=_positive_int,
        default=None,
        metavar="N",
        help="heuristic: search budget in iterations; the answer is then the same under any load (the clock "
        "does not stop the search)",
    )
    p.add_argument("--seed", type=_seed_arg, default=None, help="heuristic: random seed (>= 0; default 0)")
    p.set_defaults(func=cmd_solve)

    p = command("check", "recompute energy and AoI of given trips (the independent checker)")
    p.add_argument("instance", help="instance file (JSON)")
    p.add_argument("--trips", required=True, help="e.g. '1,2;3' for 0-1-2-0 then 0-3-0")
    p.add_argument("--json", action="store_true", help="the output is one JSON object with or without it")
    p.set_defaults(func=cmd_check)

    p = command("solvers", "list solvers, versions, availability and capabilities")
    p.add_argument("--json", action="store_true", help="print a JSON list instead of text")
    p.set_defaults(func=cmd_solvers)

    p = command("formulations", "list formulations")
    p.set_defaults(func=cmd_formulations)

    p = command("export-mps", "write a formulation's model as MPS for any external solver")
    p.add_argument("instance", help="instance file (JSON)")
    p.add_argument(
        "--formulation", "-f", required=True, metavar="NAME", help=_formulation_help() + "; MILP formulations only"
    )
    p.add_argument("--solver", "-s", default="highs", help=_solver_help("solver used to normalise for --lambda"))
    _add_objective(p)
    p.add_argument("-o", "--output", required=True, metavar="FILE", help="MPS file to write")
    p.set_defaults(func=cmd_export_mps)

    for name, help_text, module in _module_commands():
        p = command(name, help_text)
        module.add_arguments(p)  # type: ignore[attr-defined]
        p.set_defaults(func=module.run)  # type: ignore[attr-defined]
    return parser


def _one_line_warnings() -> None:
    def show(message: Warning | str, category: type[Warning], *args: object, **kwargs: object) -> None:
        print(f"uavbench: warning: {message}", file=sys.stderr)

    warnings.showwarning = show


def main(argv: Sequence[str] | None = None) -> int:
    from uavbench.formulations import FormulationError
    from uavbench.instances.evaluation import SolutionError
    from uavbench.instances.instance import InstanceError

    _one_line_warnings()
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.verbose_all or getattr(args, "verbose", False):
        from uavbench.formulations.solvers.native_output import set_mode

        set_mode("stderr")  # otherwise the adapters capture what solvers print from C (native_output)
        if hasattr(args, "verbose"):
            args.verbose = True
    try:
        code: int = args.func(args)
        return code
    except (UserError, InstanceError, FormulationError, SolutionError) as exc:
        print(f"uavbench: error: {exc}", file=sys.stderr)
        return EXIT_INPUT
    except KeyboardInterrupt:
        print("uavbench: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        return EXIT_OK
    except Exception as exc:  # the last line of defence: one line, traceback only on request
        if os.environ.get("UAVBENCH_DEBUG"):
            raise
        first = str(exc).splitlines()[0] if str(exc) else ""
        print(
            f"uavbench: internal error: {type(exc).__name__}: {first} (set UAVBENCH_DEBUG=1 for details)",
            file=sys.stderr,
        )
        return EXIT_SOLVER


if __name__ == "__main__":
    sys.exit(main())
