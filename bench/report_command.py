"""``uavbench report --db FILE -o DIR``: turn a results store into tables, figures and one HTML page.

::

    uavbench report --db results.sqlite -o report/ [--fronts] [--trajectories] [--revision REV]

Writes ``DIR/report.html`` (self-contained: figures embedded, opens offline), ``DIR/report.md``,
``DIR/tables/*.csv`` and ``*.md``, ``DIR/figures/*.png`` and ``*.svg``. ``--fronts`` computes the
exact Pareto front of each instance (the store holds none) and judges the other fronts against it;
``--trajectories`` re-runs the stored SCA refinements to draw their trajectories (the store keeps no
waypoints).

Exit codes: 0 the report was written (also for an empty or partial store, which the report and one
line on stderr say plainly); 2 the store is missing, is not an SQLite file or not a results store.
"""

from __future__ import annotations

import argparse
import sys

EXIT_OK, EXIT_INPUT = 0, 2


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--db", required=True, metavar="FILE", help="the results store (SQLite) that `uavbench run` wrote")
    p.add_argument("-o", "--output", required=True, metavar="DIR", help="directory to write the report into")
    p.add_argument(
        "--fronts",
        action="store_true",
        help="compute the exact Pareto front of each instance and judge the other fronts against it",
    )
    p.add_argument(
        "--trajectories", action="store_true", help="re-run the stored SCA refinements to draw the refined trajectories"
    )
    p.add_argument(
        "--revision",
        default=None,
        metavar="REV",
        help="report on the cells of this code revision (default: that of the latest run)",
    )
    p.add_argument("--quiet", "-q", action="store_true", help="print only the final line")


def run(args: argparse.Namespace) -> int:
    from uavbench.formulations.solvers.base import native_stdout_to_stderr
    from uavbench.reports.report import build_report

    def progress(text: str) -> None:
        if not args.quiet:
            print(f"uavbench: report: {text}", file=sys.stderr)

    with native_stdout_to_stderr():
        result = build_report(
            args.db,
            args.output,
            fronts=args.fronts,
            trajectories=args.trajectories,
            revision=args.revision,
            progress=progress,
        )
    if result.state != "complete":
        print(f"uavbench: warning: {result.notes[0]}", file=sys.stderr)
    size = result.html.stat().st_size
    print(
        f"wrote {result.html} ({size / 1024:.0f} KiB; {len(result.tables)} tables, {len(result.figures)} figures) "
        f"from {result.cells} cells, store {result.state}, in {result.seconds:.1f} s"
    )
    return EXIT_OK
