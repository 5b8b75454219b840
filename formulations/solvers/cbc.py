"""CBC through the binary that PuLP bundles, driven directly (no PuLP model).

The model is written as a free-format MPS file with neutral names (``C<j>`` columns, ``R<i>`` rows),
CBC is run on it as a subprocess in a temporary directory that is always removed, and the answer is
read back from CBC's solution file (values) and its log (status, best bound, node count).

Why not ``pulp.PULP_CBC_CMD``: PuLP exposes neither CBC's best bound nor its node count, after a time
limit its ``value(objective)`` can be a meaningless number with status "Not Solved", it needs a PuLP
model built variable by variable, and ``PULP_CBC_CMD`` is deprecated (to be removed in PuLP 4.0).
Only the binary's location is taken from PuLP.

CBC options used: ``-sec`` with ``-timeMode elapsed`` (wall-clock, not CPU, seconds), ``-ratio``
(relative gap), ``-allow`` (absolute gap), ``-mips`` (MIP start, a solution file), and ``-threads N``
only for N >= 2: ``-threads 1`` runs CBC's parallel tree search with one worker thread (another
search: 1313 nodes and 3.2 s against 3458 nodes and 2.6 s serial on the K = 8 reference flow model),
while without the option CBC's serial code runs.

Bounds: CBC prints a ``Lower bound`` line (3 decimals) only when it stops early (time limit, gap);
after a completed search it prints none, so the bound then is the objective (the search proved it, up
to the ratio/absolute gap and CBC's cutoff increment on integral objectives).

Values: CBC's solution file has 8 significant digits. Integer variables are rounded, implied-integer
ones too when within 1e-6 of an integer; the objective is recomputed from the point (plus the
constant), so on the routing models it is exact. Other continuous values carry about 1e-8 relative.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from uavbench.formulations.model import LinearModel, Separator
from uavbench.formulations.solvers.base import (
    Capability,
    SolveOptions,
    SolverAdapter,
    SolverResult,
    Status,
    round_integers,
    stopwatch,
)

#: extra wall-clock seconds granted to the subprocess beyond CBC's own time limit before it is killed
_KILL_GRACE_S = 30.0
#: a point from CBC is accepted as a solution only if it violates no row or bound by more than this
_FEAS_TOL = 1e-6


def _num(v: float) -> str:
    """A float in the shortest text that reads back to the same double."""
    return repr(float(v))


def cbc_binary() -> str:
    """Path of the CBC executable shipped in PuLP's solverdir (raises if missing or not executable)."""
    from pulp.apis import coin_api

    path = getattr(coin_api.PULP_CBC_CMD, "pulp_cbc_path", None) or coin_api.pulp_cbc_path
    path = os.path.normpath(path)
    if not os.path.isfile(path):
        raise FileNotFoundError(f"PuLP's bundled CBC binary not found at {path}")
    if not os.access(path, os.X_OK):
        raise PermissionError(f"PuLP's bundled CBC binary is not executable: {path}")
    return path


def write_mps(model: LinearModel, path: str | Path) -> None:
    """Write the model as free MPS: columns ``C<j>``, rows ``R<i>``, objective row ``OBJ``.

    The objective constant is not written (the adapter adds it); rows free on both sides are
    dropped; every column gets explicit bounds (MPS readers differ on defaults for integer columns).
    """
    title = re.sub(r"\s+", "_", model.name) or "model"
    lines: list[str] = [f"NAME {title}", "ROWS", " N OBJ"]
    rhs: list[str] = []
    ranges: list[str] = []
    row_label: dict[int, list[str]] = {}  # model row -> MPS row names it feeds
    for i, (lo, up) in enumerate(zip(model.row_lower, model.row_upper, strict=True)):
        name = f"R{i}"
        lo_f, up_f = np.isfinite(lo), np.isfinite(up)
        if not lo_f and not up_f:
            continue
        if lo_f and up_f and lo == up:
            lines.append(f" E {name}")
            rhs.append(f"    RHS {name} {_num(lo)}")
            row_label[i] = [name]
        elif lo_f and up_f and lo < up:
            lines.append(f" G {name}")
            rhs.append(f"    RHS {name} {_num(lo)}")
            ranges.append(f"    RNG {name} {_num(up - lo)}")
            row_label[i] = [name]
        elif lo_f and up_f:  # lo > up: infeasible row, kept as two rows so CBC proves it
            lines.append(f" G {name}")
            lines.append(f" L {name}u")
            rhs.append(f"    RHS {name} {_num(lo)}")
            rhs.append(f"    RHS {name}u {_num(up)}")
            row_label[i] = [name, f"{name}u"]
        elif lo_f:
            lines.append(f" G {name}")
            rhs.append(f"    RHS {name} {_num(lo)}")
            row_label[i] = [name]
        else:
            lines.append(f" L {name}")
            rhs.append(f"    RHS {name} {_num(up)}")
            row_label[i] = [name]
    lines.append("COLUMNS")
    csc = model.matrix.tocsc()
    csc.sort_indices()
    in_int = False
    for j in range(model.num_vars):
        is_int = bool(model.is_integer[j])
        if is_int and not in_int:
            lines.append("    MARKER 'MARKER' 'INTORG'")
            in_int = True
        elif not is_int and in_int:
            lines.append("    MARKER 'MARKER' 'INTEND'")
            in_int = False
        col = f"C{j}"
        lines.append(f"    {col} OBJ {_num(model.objective[j])}")  # also declares empty columns
        for k in range(csc.indptr[j], csc.indptr[j + 1]):
            val = csc.data[k]
            if val == 0:
                continue
            for label in row_label.get(int(csc.indices[k]), ()):
                lines.append(f"    {col} {label} {_num(val)}")
    if in_int:
        lines.append("    MARKER 'MARKER' 'INTEND'")
    lines.append("RHS")
    lines.extend(rhs)
    if ranges:
        lines.append("RANGES")
        lines.extend(ranges)
    lines.append("BOUNDS")
    for j, (lo, up) in enumerate(zip(model.lb, model.ub, strict=True)):
        col = f"C{j}"
        lo_f, up_f = np.isfinite(lo), np.isfinite(up)
        if lo_f and up_f and lo == up:
            lines.append(f" FX BND {col} {_num(lo)}")
        elif not lo_f and not up_f:
            lines.append(f" FR BND {col}")
        elif not lo_f:
            lines.append(f" MI BND {col}")
            lines.append(f" UP BND {col} {_num(up)}")
        else:  # LO before UP: some readers drop the lower bound to -inf on a negative UP seen first
            lines.append(f" LO BND {col} {_num(lo)}")
            lines.append(f" UP BND {col} {_num(up)}" if up_f else f" PL BND {col}")
    lines.append("ENDATA")
    Path(path).write_text("\n".join(lines) + "\n")


def write_start(model: LinearModel, start: np.ndarray, path: str | Path) -> None:
    """A CBC solution file (the format ``-mips`` reads): a header line, then ``index name value``."""
    values = np.asarray(start, dtype=float)
    if values.shape != (model.num_vars,):
        raise ValueError(f"mip_start has shape {values.shape}, the model has {model.num_vars} variables")
    lines = ["Stopped on time - objective value 0"]
    lines += [f"{j} C{j} {_num(v)} 0" for j, v in enumerate(values)]
    Path(path).write_text("\n".join(lines) + "\n")


def read_solution(model: LinearModel, path: str | Path) -> tuple[str, np.ndarray]:
    """CBC's solution file: its first (status) line, and the column values (zero when not listed)."""
    text = Path(path).read_text().splitlines()
    if not text:
        raise ValueError("CBC wrote an empty solution file")
    x = np.zeros(model.num_vars)
    for line in text[1:]:
        parts = line.split()
        if parts and parts[0] == "**":  # CBC flags infeasible rows/columns with a leading **
            parts = parts[1:]
        if len(parts) < 3 or not parts[1].startswith("C"):
            continue
        try:
            x[int(parts[1][1:])] = float(parts[2])
        except ValueError:
            continue
    return text[0].strip(), x


_FLOAT = r"([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?|[-+]?inf(?:inity)?)"


def parse_log(log: str) -> dict[str, object]:
    """The facts CBC's log gives: result line, objective, lower bound, nodes, version."""
    facts: dict[str, object] = {}
    if m := re.search(r"^Result - (.+?)\s*$", log, re.M):
        facts["result"] = m.group(1)
    if m := re.search(r"^Objective value:\s+" + _FLOAT, log, re.M):
        facts["objective"] = float(m.group(1))
    if m := re.search(r"^Lower bound:\s+" + _FLOAT, log, re.M):
        facts["lower_bound"] = float(m.group(1))
    if m := re.search(r"^Enumerated nodes:\s+(\d+)", log, re.M):
        facts["nodes"] = int(m.group(1))
    if m := re.search(r"^Total iterations:\s+(\d+)", log, re.M):
        facts["iterations"] = int(m.group(1))
    if m := re.search(r"^Version:\s*(\S+)", log, re.M):
        facts["cbc_version"] = m.group(1)
    # the last "best possible" of the branch-and-bound progress lines, a bound when none is printed
    best_possible = re.findall(r"best possible " + _FLOAT, log)
    if best_possible:
        facts["best_possible"] = float(best_possible[-1])
    facts["search_completed"] = "Search completed" in log
    return facts


def _tidy(model: LinearModel, values: np.ndarray) -> np.ndarray:
    """Integer variables rounded; implied-integer ones too when within 1e-6 of an integer.

    CBC's solution file has 8 significant digits, so a flow of 13 may read 12.999999985; the model
    guarantees such variables are integral at every feasible point with integral integers.
    """
    x = round_integers(model, values)
    near = model.implied_integer & (np.abs(x - np.round(x)) <= 1e-6)
    x[near] = np.round(x[near])
    return x


class CbcAdapter(SolverAdapter):
    name = "cbc"
    package = "pulp"
    description = "CBC MIP (PuLP's bundled binary on an MPS file; bound and nodes from CBC's log)"
    capabilities = frozenset(
        {
            Capability.MIP,
            Capability.CONTINUOUS,
            Capability.FRACTIONAL_ROWS,
            Capability.MIP_START,
            Capability.THREADS,
            Capability.TIME_LIMIT,
            Capability.GAP_TOLERANCE,
        }
    )
    lazy_refusal = "the binary takes no callbacks"

    def _import(self) -> object:
        import pulp

        cbc_binary()
        return pulp

    def _solve(self, model: LinearModel, options: SolveOptions, separator: Separator | None) -> SolverResult:
        binary = cbc_binary()
        tmp = tempfile.mkdtemp(prefix="uavbench-cbc-")
        try:
            with stopwatch() as build:
                mps = os.path.join(tmp, "model.mps")
                sol = os.path.join(tmp, "model.sol")
                write_mps(model, mps)
                args = [binary, mps]
                if options.time_limit_s is not None:
                    args += ["-sec", _num(max(float(options.time_limit_s), 0.0)), "-timeMode", "elapsed"]
                if int(options.threads) > 1:
                    # "-threads 1" would run CBC's parallel tree search with one worker thread (a
                    # different, here slower, search); without the option CBC's serial code runs
                    args += ["-threads", str(int(options.threads))]
                args += ["-ratio", _num(options.mip_rel_gap), "-allow", _num(options.mip_abs_gap)]
                if options.mip_start is not None:
                    start = os.path.join(tmp, "start.sol")
                    write_start(model, options.mip_start, start)
                    args += ["-mips", start]
                args += ["-solve" if model.is_integer.any() else "-initialSolve", "-solution", sol]
            timeout = None if options.time_limit_s is None else float(options.time_limit_s) + _KILL_GRACE_S
            with stopwatch() as run:
                proc = subprocess.run(
                    args, cwd=tmp, stdin=subprocess.DEVNULL, capture_output=True, text=True, timeout=timeout
                )
            log = proc.stdout + proc.stderr
            if options.verbose:
                print(log, file=sys.stderr)
            return self._result(model, log, proc.returncode, sol, build[0], run[0])
        finally:
            shutil.rmtree(tmp, ignore_errors=True)

    def _result(
        self,
        model: LinearModel,
        log: str,
        returncode: int,
        sol: str,
        build_s: float,
        run_s: float,
    ) -> SolverResult:
        facts = parse_log(log)
        extra: dict[str, object] = {k: v for k, v in facts.items() if k in ("cbc_version", "iterations", "result")}
        base: dict[str, Any] = {"solve_time_s": run_s, "build_time_s": build_s, "extra": extra}
        result = str(facts.get("result", ""))
        if returncode != 0 or not os.path.exists(sol):
            why = result or next(
                (ln.strip() for ln in log.splitlines() if "not valid" in ln or "rror" in ln), "no solution file"
            )
            return SolverResult(Status.ERROR, message=f"CBC exit code {returncode}: {why}", **base)
        head, values = read_solution(model, sol)
        word = head.split()[0] if head else ""
        is_mip = bool(model.is_integer.any())
        parsed_nodes = facts.get("nodes")
        nodes = (parsed_nodes if isinstance(parsed_nodes, int) else None) if is_mip else 0
        message = result or head

        if word in ("Infeasible", "Integer") or "infeasible" in result.lower():
            return SolverResult(Status.INFEASIBLE, nodes=nodes, message=message, **base)
        if word == "Unbounded" or "unbounded" in result.lower():
            return SolverResult(Status.UNBOUNDED, nodes=nodes, message=message, **base)

        # Does the solution file hold a point? After a time limit without an incumbent CBC writes
        # "Stopped on time (no integer solution - continuous used)" and the LP point: no solution.
        x: np.ndarray | None = _tidy(model, values)
        if word != "Optimal" and ("no integer solution" in head or "No feasible solution" in log):
            x = None
        if x is not None:
            violation = model.max_violation(x)
            extra["max_violation"] = violation
            if word != "Optimal" and violation > _FEAS_TOL:
                x = None  # never hand out an infeasible point as a solution
        objective = model.objective_value(x) if x is not None else None

        if word == "Optimal":
            status = Status.OPTIMAL
        elif word == "Stopped" and ("time" in head.lower() or "time" in result.lower()):
            status = Status.TIME_LIMIT
        else:
            return SolverResult(Status.ERROR, message=f"unexpected CBC outcome: {head} / {result}", **base)

        bound = self._bound(facts, objective, model.objective_constant, status)
        return SolverResult(status=status, x=x, objective=objective, bound=bound, nodes=nodes, message=message, **base)

    @staticmethod
    def _bound(facts: dict[str, object], objective: float | None, constant: float, status: Status) -> float | None:
        """CBC's best bound plus the objective constant, or None if its log gives none.

        CBC prints "Lower bound" (3 decimals) when it stops early or on the gap; after a completed
        search it prints none and the incumbent is proven optimal, so the bound is the objective.
        """
        bound: float | None = None
        lower = facts.get("lower_bound")
        best = facts.get("best_possible")
        if isinstance(lower, float) and np.isfinite(lower) and abs(lower) < 1e50:
            bound = lower + constant
        elif status == Status.OPTIMAL and objective is not None:
            return objective
        elif isinstance(best, float) and np.isfinite(best) and abs(best) < 1e50:
            bound = best + constant
        if bound is not None and objective is not None:
            bound = min(bound, objective)  # the printed bound is rounded; it never exceeds the incumbent
        return bound
