"""``uavbench run [CONFIG] --db FILE``: run a benchmark matrix into a results store.

CONFIG is a TOML file or the name of a shipped matrix: ``default`` (every formulation and every
installed solver on small instances, minutes on a laptop), ``smoke`` (under a minute) or ``paper``
(the paper's experiments). Re-running the same command resumes: cells already stored for the same
code revision and parameters are skipped (``--rerun failed`` or ``--rerun all`` to run them again).

Exit codes: 0 the matrix ran (whatever each cell's status); 4 some cell is a mismatch; 2 bad input;
130 interrupted (every finished cell is stored).
"""

from __future__ import annotations

import argparse
import signal
import sys
from pathlib import Path

from uavbench.errors import UserError

DASHBOARD_ADDRESS = "127.0.0.1:8787"  # as uavbench.matrix.executors.DASHBOARD_ADDRESS (kept light to import)

DEFAULT_DB = "uavbench-results.db"
EXIT_OK, EXIT_INPUT, EXIT_MISMATCH, EXIT_INTERRUPTED = 0, 2, 4, 130


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a number >= 1, got {value}")
    return value


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "config", nargs="?", default="default", help="a matrix TOML file, or default | smoke | paper (default: default)"
    )
    p.add_argument("--db", default=DEFAULT_DB, metavar="FILE", help=f"results store (SQLite; default {DEFAULT_DB})")
    p.add_argument(
        "--jobs",
        "-j",
        type=_positive_int,
        default=None,
        metavar="N",
        help="cells at once (default: the config's 'jobs', else 1)",
    )
    p.add_argument(
        "--rerun",
        choices=["none", "failed", "all"],
        default="none",
        help="run stored cells again: none (resume, the default), failed (error, crashed, killed, "
        "memory, mismatch) or all",
    )
    dask = p.add_argument_group("Dask")
    dask.add_argument(
        "--dask",
        action="store_true",
        help="run the cells on a local Dask cluster of --jobs workers (loopback only, TLS with "
        "temporary credentials, no HTTP server)",
    )
    dask.add_argument(
        "--dask-dashboard",
        action="store_true",
        help=f"with --dask: also serve Dask's dashboard on {DASHBOARD_ADDRESS} (pages need bokeh)",
    )
    dask.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        default=None,
        help="run the cells on the Dask cluster at tls://HOST:PORT (see --tls-*)",
    )
    dask.add_argument(
        "--tls-ca-file",
        default=None,
        metavar="PEM",
        help="CA certificate that signed the cluster's certificates (tls:// scheduler)",
    )
    dask.add_argument("--tls-cert", default=None, metavar="PEM", help="this client's certificate (may hold the key)")
    dask.add_argument("--tls-key", default=None, metavar="PEM", help="this client's private key")
    dask.add_argument(
        "--insecure",
        action="store_true",
        help="accept a plain tcp:// scheduler: unencrypted and unauthenticated, so anyone who "
        "reaches it can run code as you; only on a network you trust",
    )
    p.add_argument(
        "--max-cells",
        type=_positive_int,
        default=None,
        metavar="N",
        help="run a matrix of up to N cells (default: refuse more than 100,000; counted before anything is expanded)",
    )
    p.add_argument(
        "--revision",
        default=None,
        metavar="TEXT",
        help="treat the code as this revision for resuming (default: a hash of the source)",
    )
    p.add_argument("--dry-run", action="store_true", help="plan the matrix and say what would run; run nothing")
    p.add_argument(
        "--export",
        action="append",
        default=[],
        metavar="PATH",
        help="afterwards, write the store's cells to PATH (.csv or .parquet); may repeat",
    )
    p.add_argument("--export-only", action="store_true", help="only export the store (see --export)")
    p.add_argument("--quiet", "-q", action="store_true", help="no progress bar")


def _export(args: argparse.Namespace) -> None:
    from uavbench.matrix.export import export

    for path in args.export:
        n = export(args.db, path)
        print(f"wrote {path}: {n} cells")


def _check_exports(paths: list[str]) -> None:
    """Every --export path must be writable and of a known format before the matrix runs."""
    from pathlib import Path

    from uavbench.matrix.export import FORMATS
    from uavbench.user_input import check_output_path

    for path in paths:
        check_output_path(path, "export file")
        if Path(path).suffix.lower() not in FORMATS:
            raise UserError(f"cannot export to {path!r}: the suffix must be one of {', '.join(sorted(FORMATS))}")


def run(args: argparse.Namespace) -> int:
    from uavbench.matrix.config import load_config
    from uavbench.matrix.executors import security_from
    from uavbench.matrix.runner import RunOptions, format_report, run_matrix

    _check_exports(args.export)
    if args.export_only:
        if not args.export:
            raise UserError("--export-only needs --export PATH")
        _export(args)
        return EXIT_OK
    from uavbench.user_input import check_output_path

    if not Path(args.db).is_file():  # an existing store: its own checks say why it cannot be written
        check_output_path(args.db, "results store")
    config = load_config(args.config)
    security = None
    if args.scheduler:
        if args.dask_dashboard:
            raise UserError("--dask-dashboard is for the local cluster (--dask); a --scheduler has its own")
        security = security_from(args.scheduler, args.tls_ca_file, args.tls_cert, args.tls_key, args.insecure)
        if args.insecure:
            print(
                f"uavbench: warning: --insecure: {args.scheduler} is neither encrypted nor authenticated; "
                "anyone who reaches it can run code on its workers and read or forge results",
                file=sys.stderr,
            )
    elif args.tls_ca_file or args.tls_cert or args.tls_key or args.insecure:
        raise UserError("--tls-* and --insecure need --scheduler ADDRESS")
    elif args.dask_dashboard and not args.dask:
        raise UserError("--dask-dashboard needs --dask")
    jobs = args.jobs or config.jobs or 1
    opts = RunOptions(
        jobs=jobs,
        rerun=args.rerun,
        revision=args.revision,
        dask=args.dask,
        scheduler=args.scheduler,
        security=security,
        progress=not args.quiet,
        argv=sys.argv[1:],
        dry_run=args.dry_run,
        max_cells=args.max_cells,
        dashboard=args.dask_dashboard,
    )
    report = run_matrix(config, args.db, opts)
    if report.interrupted:  # the stop is done: a further Ctrl-C must not cut the exit short
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, signal.SIG_IGN)
    if args.dry_run:
        print(
            f"matrix {config.name!r}: {report.planned} cells, {report.skipped_stored} already stored in "
            f"{args.db}, {report.to_run} would run"
        )
        return EXIT_OK
    print(format_report(report))
    if report.interrupted:
        return EXIT_INTERRUPTED
    _export(args)
    return EXIT_MISMATCH if report.mismatches else EXIT_OK
