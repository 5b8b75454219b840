"""Build the comparison report of a results store: tables (CSV and Markdown), figures (PNG and SVG)
and one self-contained HTML page, in one directory::

    DIR/report.html      the page (figures embedded; opens offline)
    DIR/report.md        the same tables in Markdown, with links to the figures
    DIR/tables/*.csv|md  every table
    DIR/figures/*.png|svg every figure

Sections, in order: the state of the store; correctness (every mismatch, cross-route
disagreement and failure, first); timing; gaps and bounds; Pareto quality; SCA refinement; the
runs (system information and the config text that produced them).
"""

from __future__ import annotations

import platform
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import pandas as pd

from uavbench.errors import UserError
from uavbench.reports import figures as F
from uavbench.reports import tables as T
from uavbench.reports.document import (
    Notice,
    Pre,
    Section,
    TableFile,
    Text,
    md_fence,
    md_text,
    slug,
    to_markdown,
    write_table,
)
from uavbench.reports.html import render
from uavbench.reports.profiles import Profile, performance_profile
from uavbench.reports.store_data import FAILURE_STATUSES, StoreData, completeness, read_store

TITLE = "uavbench comparison report"
#: times under this are counted as this in the performance profiles (ratios of zero times are undefined)
PROFILE_TIME_FLOOR_S = 1e-3


@dataclass
class ReportResult:
    html: Path
    markdown: Path
    state: str  # "empty", "partial" or "complete"
    cells: int
    tables: list[TableFile] = field(default_factory=list)
    figures: list[F.FigureFile] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    seconds: float = 0.0


class _Builder:
    def __init__(self, data: StoreData, out: Path, progress: Callable[[str], None] | None) -> None:
        self.data = data
        self.out = out
        self.tables_dir = out / "tables"
        self.figures_dir = out / "figures"
        self.progress = progress
        self.tables: list[TableFile] = []
        self.figures: list[F.FigureFile] = []

    def say(self, text: str) -> None:
        if self.progress:
            self.progress(text)

    def table(self, frame: pd.DataFrame, name: str, title: str, note: str = "", fold: bool = False) -> TableFile:
        t = write_table(frame, self.tables_dir, name, title, note, fold)
        self.tables.append(t)
        return t

    def figure(self, fig: object, name: str, title: str, caption: str) -> F.FigureFile:
        f = F.save(fig, self.figures_dir, name, title, caption)
        self.figures.append(f)
        return f


# --------------------------------------------------------------------------- sections


def _summary(b: _Builder, state: str, lines: list[str]) -> Section:
    s = Section("store", "The store")
    level = {"complete": "ok", "partial": "warning", "empty": "warning"}[state]
    s.add(Notice(tuple(lines), level))
    if not b.data.empty:
        s.add(
            b.table(
                T.status_table(b.data.cells),
                "cells-by-status",
                "Cells by class and final status",
                "Final status after the independent checker and the cross-route check; not_applicable cells "
                "never ran (the store keeps the reason with each).",
            )
        )
    return s


def _correctness(b: _Builder) -> Section:
    s = Section("correctness", "Correctness")
    cells = b.data.cells
    mism = T.mismatch_table(cells)
    dis = T.disagreement_table(b.data.disagreements, cells)
    fail = T.failure_table(cells, FAILURE_STATUSES)
    if mism.empty and dis.empty:
        checked = int(cells["status"].isin(T.CHECKED).sum()) if not cells.empty else 0
        groups = int(cells["group_key"].dropna().nunique()) if not cells.empty else 0
        s.add(
            Notice(
                (
                    f"No mismatch and no cross-route disagreement: {checked} cells with a checked answer, "
                    f"compared within {groups} same-problem groups.",
                ),
                "ok",
            )
        )
    else:
        s.add(
            Notice(
                (
                    f"{len(mism)} cell(s) are a mismatch and {len(dis)} cross-route disagreement(s) are recorded: "
                    "each is listed below.",
                ),
                "error",
            )
        )
    s.add(
        b.table(
            mism,
            "mismatches",
            "Mismatches",
            "Cells whose claim the independent checker or another route contradicts (final status mismatch).",
        )
    )
    s.add(
        b.table(
            dis,
            "disagreements",
            "Cross-route disagreements",
            "worse_than_other: a route claims optimal, but another found a cheaper checked solution; "
            "bound_above_solution: a route's proven bound exceeds another's checked solution.",
        )
    )
    s.add(
        b.table(
            fail,
            "failures",
            "Failed cells",
            f"Cells that ended {', '.join(FAILURE_STATUSES)}, with the first line of their message.",
        )
    )
    return s


def _timing(b: _Builder, sc: pd.DataFrame, rp: pd.DataFrame) -> Section:
    s = Section("timing", "Timing")
    if rp.empty:
        return s.add(Text("No routing cell is stored, so there is no timing to report."))
    timing = T.timing_table(rp)
    s.add(
        b.table(
            timing,
            "timing",
            "Solve time per route (shifted geometric mean, shift 10 s)",
            "Per class of problems: sgm_solve_s is the shifted geometric mean of the solve time over all the "
            "class's problems, a problem the route did not solve (or did not run, or could not take) counted at "
            "its time limit; scaled divides it by the best route's; sgm_solve_ran_s and sgm_build_s are the same "
            "means of solve time and of model-build time over the problems the route ran. The virtual best "
            "takes, per problem, the fastest route that solved it. Routes that answer without proving "
            f"optimality (the star, the heuristic) form the classes '..., {T.ANSWERS_WITHOUT_PROOF}': there "
            "solved counts the problems they answered (a checked answer), at the time they took, proven how "
            "many of those answers were proven optimal; they are not failures and are not compared with the "
            "exact routes (no scaled time, no virtual best).",
        )
    )
    idle = T.idle_routes(rp)
    if idle:
        s.add(
            Text(
                "Left out of the table, as they could take no problem of the class (not applicable): "
                + "; ".join(f"{cls}: {', '.join(routes)}" for cls, routes in idle.items())
                + "."
            )
        )
    panels = []
    for cls in sorted(rp["cls"].unique()):
        costs = T.time_matrix(rp, cls)
        costs = costs[[c for c in costs.columns if c not in idle.get(cls, [])]]
        if costs.shape[1] < 2:
            continue
        prof = performance_profile(costs, floor=PROFILE_TIME_FLOOR_S)
        ranked = timing[(timing["class"] == cls) & (timing["route"] != T.VIRTUAL_BEST) & (timing["solved"] > 0)]
        routes = list(ranked["route"])[: F.MAX_PROFILE_CURVES]
        note = f" ({len(routes)} fastest of {costs.shape[1]})" if len(ranked) > len(routes) else ""
        panels.append((f"{cls}: {len(costs)} problems{note}", prof, routes))
        long = prof.ratios.stack().rename("ratio").reset_index()
        long.columns = ["problem", "route", "ratio"]
        long.insert(0, "class", cls)
        b.table(long, f"performance-ratios-time-{slug(cls)}", f"Performance ratios of time, {cls}")
    if panels:
        s.add(
            b.figure(
                F.profile_figure(
                    panels, "log2 τ  (time within a factor τ of the best route)", "Performance profiles of solve time"
                ),
                "profile-time",
                "Performance profiles of solve time (Dolan-Moré)",
                f"Share of problems each route solved within a factor τ of the fastest route; unsolved "
                f"problems never count. Times below {PROFILE_TIME_FLOOR_S * 1e3:g} ms are counted as "
                f"{PROFILE_TIME_FLOOR_S * 1e3:g} ms. At most {F.MAX_PROFILE_CURVES} routes per panel (the "
                "fastest by shifted geometric mean); the ratios of every route are in the performance-ratios "
                "CSVs.",
            )
        )
    node_panels = _node_profiles(rp)
    if node_panels:
        s.add(
            b.figure(
                F.profile_figure(
                    node_panels,
                    "log2 τ  (nodes within a factor τ of the fewest)",
                    "Performance profiles of branch-and-bound nodes",
                    ncols=3,
                    size=(4.4, 3.2),
                ),
                "profile-nodes",
                "Performance profiles of nodes (same solver, MILP formulations)",
                "Node counts are compared only where they mean the same thing: MILP formulations of one class "
                "under one solver. Node counts of 0 (solved at the root) are counted as 1.",
            )
        )
    else:
        s.add(
            Text(
                "No performance profile of nodes: no class has two MILP formulations with node counts under one solver."
            )
        )
    for cls in sorted(rp["cls"].unique()):
        if rp.loc[rp["cls"] == cls, "num_sensors"].nunique() < 1:
            continue
        s.add(
            b.figure(
                F.time_vs_k_figure(rp, cls),
                f"time-vs-k-{slug(cls)}",
                f"Solve time versus K, {cls}",
                "Median over the problems of each K of the solve time (a problem not solved counted at the time "
                "limit, drawn dashed); log scale.",
            )
        )
    return s


def _node_profiles(rp: pd.DataFrame) -> list[tuple[str, Profile, list[str]]]:
    panels: list[tuple[str, Profile, list[str]]] = []
    milp = rp[rp["formulation_kind"] == "milp"]
    for (cls, solver), g in milp.groupby(["cls", "solver"]):
        with_nodes = g[g["solved"] & g["nodes"].notna()]
        if with_nodes["formulation"].nunique() < 2:
            continue
        costs = T.solved_matrix(g, "nodes").clip(lower=1.0)
        prof = performance_profile(costs)
        panels.append((f"{cls}, {solver}: {len(costs)} problems", prof, list(costs.columns)))
    return panels


def _gaps(b: _Builder, sc: pd.DataFrame) -> Section:
    s = Section("gaps", "Gaps and bounds")
    if sc.empty:
        return s.add(Text("No routing cell is stored, so there are no gaps to report."))
    summary = T.gap_summary(sc)
    s.add(
        b.table(
            summary,
            "gap-summary",
            "Final gap per route",
            "Relative gap between the route's answer and its own bound at the end of the solve "
            "(as the solver or decomposition reports it); open counts gaps above 1e-6.",
        )
    )
    if summary["with_root_gap"].sum() == 0:
        s.add(
            Text(
                "Root gap: no stored cell records one (none of the solver adapters stores the root node's bound), "
                "so the root-gap columns are empty."
            )
        )
    s.add(
        b.table(
            T.best_bound_table(sc),
            "best-bound",
            "Best bound versus best known value, per problem",
            "best_known: the least checked cost any route found; best_bound: the greatest bound any route "
            "proved; both in the cost the routes minimise (without the normalisation constant, as the "
            "cross-check compares); gap = (best_known - best_bound) / |best_known|.",
        )
    )
    s.add(b.table(T.gap_cells(sc), "gap-cells", "Objective, bound and gap of every routing cell that ran", fold=True))
    iters = T.benders_iterations(sc)
    if iters.empty:
        s.add(
            Text(
                "No cell stores Benders iterations (the classic Benders routes keep their lower and upper bound "
                "per iteration in the cell's trace; none ran)."
            )
        )
        return s
    s.add(
        b.table(
            T.benders_table(iters, sc),
            "benders",
            "Benders decomposition: bounds per cell",
            "Routes that store per-iteration bounds in their trace (the classic Benders loop); branch-and-cut "
            "Benders variants add their cuts inside one search and store none.",
            fold=True,
        )
    )
    b.table(iters, "benders-iterations", "Benders lower and upper bound per iteration")
    s.add(
        b.figure(
            F.benders_figure(iters),
            "benders-convergence",
            "Benders convergence",
            "Lower bound (solid) and best upper bound (dashed) per iteration, in the cost the route minimises; "
            "every iteration is in benders-iterations.csv.",
        )
    )
    return s


def _pareto(b: _Builder, sc: pd.DataFrame, compute: bool) -> Section:
    s = Section("pareto", "Pareto quality")
    if not compute:
        return s.add(
            Text(
                "The store holds no Pareto fronts: the matrix stores single solves. Run the report with "
                "--fronts to compute the exact front of each instance with the bi-objective dynamic program "
                "and judge the weighted-sum and epsilon-constraint fronts and each route's own points "
                "against it."
            )
        )
    if sc.empty:
        return s.add(Text("No routing cell is stored, so there is no instance to compute fronts of."))
    from uavbench.reports.recompute import compute_fronts

    result = compute_fronts(sc, progress=b.say)
    for note in result.notes:
        s.add(Text(note))
    s.add(
        Notice(
            (
                "Computed by this report on request (--fronts), not read from the store; the exact front is the "
                "reference of every indicator.",
            ),
            "warning",
        )
    )
    q = result.quality
    stored = q["origin"].str.startswith("stored")
    s.add(
        b.table(
            q[~stored].reset_index(drop=True),
            "pareto-quality",
            "Pareto quality per instance and method",
            "share_of_exact: share of the exact front's points found; hypervolume_ratio, IGD+ and the additive "
            "epsilon are in objectives normalised by the exact front's extremes (moocore); time_s is the "
            "method's wall time here.",
        )
    )
    s.add(
        b.table(
            q[stored].reset_index(drop=True),
            "pareto-quality-matrix",
            "Pareto quality of each route's stored solves",
            "The points of one route's stored solves at the matrix's lambdas, judged as a front against the "
            "exact one; time_s is their summed solve time.",
            fold=True,
        )
    )
    for mode in ("multi", "single"):
        panels = [p for p in result.panels if p.mode == mode]
        if panels:
            s.add(
                b.figure(
                    F.fronts_figure(panels, mode),
                    f"fronts-{mode}",
                    f"Energy-AoI fronts, {mode} mode",
                    "Exact front (black dots), weighted-sum front over the dynamic program with lambda step "
                    "0.01 (open red circles), and the matrix's stored solves (green crosses).",
                )
            )
    return s


def _stored_fronts(b: _Builder, fronts: list) -> Section:
    """Fronts stored by [[fronts]] cells: quality, figures and anytime curves, read from the store."""
    from uavbench.reports import stored_fronts as SF

    s = Section("fronts", "Pareto fronts (stored)")
    q = SF.quality_table(fronts)
    s.add(
        b.table(
            q,
            "fronts-quality",
            "Stored fronts and their quality",
            "Read from the store, nothing recomputed. Reference per instance: a complete (proven exact) "
            "stored front, else the union of the stored fronts (column reference). share_of_exact, "
            "hypervolume_ratio, IGD+ and additive epsilon (moocore) in objectives normalised by the "
            "reference's extremes; hv_gap: the relative hypervolume gap of a certified front, or of an exact "
            "front cut short by its time limit, to its lower bound set (0: a complete exact front).",
        )
    )
    s.add(
        b.figure(
            SF.fronts_figure(fronts),
            "fronts-stored",
            "Stored fronts",
            "Each stored front's points (large dots: proven complete) and, for certified fronts, the "
            "lower bound set (line): the exact front lies between.",
        )
    )
    any_t = SF.anytime_table(fronts)
    if not any_t.empty:
        b.table(any_t, "fronts-anytime", "Hypervolume against time per method")
        s.add(
            b.figure(
                SF.anytime_figure(any_t),
                "fronts-anytime",
                "Anytime curves",
                "Hypervolume of the points found by each time, relative to the reference front's, per "
                "method (from each point's stored found_s).",
            )
        )
    return s


def _refinement(b: _Builder, cells: pd.DataFrame, compute: bool) -> Section:
    s = Section("refinement", "SCA refinement")
    rc = T.refinement_cells(cells)
    if rc.empty:
        return s.add(Text("The store holds no SCA refinement cell (the matrix config has no [refine] section)."))
    s.add(
        b.table(
            T.refinement_table(rc),
            "refinement",
            "SCA refinement of a base route",
            "Energy and average AoI of the base route's fly-hover trajectory and after refining every pass "
            "(the refined route is checked independently).",
        )
    )
    hist = T.sca_history(rc)
    if not hist.empty:
        b.table(hist, "sca-history", "SCA iterations of every pass")
        s.add(
            b.figure(
                F.sca_convergence_figure(hist),
                "sca-convergence",
                "SCA convergence per pass",
                "Relative change of each pass's true objective from one SCA iteration to the next (what the "
                "stopping rule tests), from the stored iteration history.",
            )
        )
    if not compute:
        return s.add(
            Text(
                "Refined trajectories: the store keeps no waypoints of the refined passes (a cell keeps "
                "each pass's iteration history only), so no trajectory is drawn. Run the report with "
                "--trajectories to recompute them from the stored trips and weights."
            )
        )
    from uavbench.reports.recompute import compute_trajectories

    trajectories, notes = compute_trajectories(rc, progress=b.say)
    for note in notes:
        s.add(Text(note))
    for fig in F.trajectory_figures(trajectories, b.figures_dir):
        b.figures.append(fig)
        s.add(fig)
    return s


def _runs(b: _Builder) -> Section:
    s = Section("runs", "Runs and system")
    runs = b.data.runs
    if runs.empty:
        s.add(Text("The store records no run."))
    else:
        s.add(b.table(T.runs_table(runs), "runs", "Runs", "Each invocation of the runner, and the machine it ran on."))
    if not b.data.cells.empty:
        s.add(
            b.table(
                T.machines_table(b.data.cells),
                "machines",
                "Where the cells ran",
                "As each worker reported its machine.",
            )
        )
    if not runs.empty:
        s.add(b.table(T.packages_table(runs), "packages", "Package versions per run"))
        seen: dict[str, list[str]] = {}
        for _, r in runs.sort_values("started_at").iterrows():
            text = r.get("config_text")
            if isinstance(text, str):
                seen.setdefault(text, []).append(f"{r.get('run_id')} ({r.get('config_source')})")
        for text, ids in seen.items():
            s.add(Pre(f"Config of run{'s' if len(ids) > 1 else ''} {', '.join(ids)}", text))
    return s


# --------------------------------------------------------------------------- the whole


def _markdown(title: str, meta: list[str], sections: list[Section], base: Path) -> str:
    """report.md: every piece of text escaped (names and solver messages are data, not markup)."""
    import os

    def e(text: object) -> str:
        return md_text(text, one_line=False)

    def link_text(text: object) -> str:
        return md_text(text).replace("[", "\\[").replace("]", "\\]")

    out = [f"# {e(title)}", "", *[f"{e(m)}  " for m in meta], ""]
    for s in sections:
        out += [f"## {md_text(s.title)}", ""]
        for block in s.blocks:
            if isinstance(block, Text):
                out += [e(block.text), ""]
            elif isinstance(block, Notice):
                out += [*[f"> {md_text(line)}" for line in block.lines], ""]
            elif isinstance(block, TableFile):
                rel = Path(os.path.relpath(block.csv, base)).as_posix()
                out += [f"### {md_text(block.title)}", ""]
                if block.note:
                    out += [e(block.note), ""]
                out += [f"[CSV]({rel}), {len(block.frame)} rows", ""]
                if not block.frame.empty:
                    out += [to_markdown(block.frame)]
            elif isinstance(block, F.FigureFile):
                rel = Path(os.path.relpath(block.png, base)).as_posix()
                svg = Path(os.path.relpath(block.svg, base)).as_posix()
                out += [
                    f"### {md_text(block.title)}",
                    "",
                    f"![{link_text(block.title)}]({rel})",
                    "",
                    f"{e(block.caption)} ([SVG]({svg}))",
                    "",
                ]
            elif isinstance(block, Pre):
                fence = md_fence(block.text)
                out += [f"### {md_text(block.title)}", "", f"{fence}toml", block.text.rstrip(), fence, ""]
    return "\n".join(out) + "\n"


def build_report(
    db: str | Path,
    out_dir: str | Path,
    *,
    fronts: bool = False,
    trajectories: bool = False,
    revision: str | None = None,
    progress: Callable[[str], None] | None = None,
) -> ReportResult:
    """Read the store ``db`` and write the report into ``out_dir`` (made if missing)."""
    start = time.perf_counter()
    data = read_store(db, revision)
    comp = completeness(data)
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise UserError(f"output {str(out)!r} exists and is not a directory")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UserError(f"cannot make the output directory {str(out)!r}: {exc.strerror or exc}") from None
    b = _Builder(data, out, progress)
    sections = [_summary(b, comp.state, comp.lines)]
    from uavbench.reports.stored_fronts import read_fronts

    stored_fronts = read_fronts(db)
    if stored_fronts:
        b.say("stored fronts")
        sections.append(_stored_fronts(b, stored_fronts))
    if not data.empty:
        b.say("tables")
        sc = T.solve_cells(data.cells)
        rp = T.route_problem(sc)
        sections.append(_correctness(b))
        b.say("timing")
        sections.append(_timing(b, sc, rp))
        b.say("gaps")
        sections.append(_gaps(b, sc))
        if fronts or not stored_fronts:  # --fronts recomputes: the fallback for stores without front cells
            sections.append(_pareto(b, sc, fronts))
        sections.append(_refinement(b, data.cells, trajectories))
    sections.append(_runs(b))
    meta = [
        f"Store: {Path(db).resolve()} · {len(data.cells)} cells · state: {comp.state}",
        f"Made {time.strftime('%Y-%m-%d %H:%M:%S %Z')} on {platform.node()} with Python {platform.python_version()}",
    ]
    if not data.empty:
        revs = sorted(set(data.cells["code_revision"].dropna()))
        meta.append(f"Code revision: {', '.join(revs)}")
    page = render(TITLE, meta, sections, out)
    html_path = out / "report.html"
    html_path.write_text(page, encoding="utf-8")
    md_path = out / "report.md"
    md_path.write_text(_markdown(TITLE, meta, sections, out), encoding="utf-8")
    return ReportResult(
        html=html_path,
        markdown=md_path,
        state=comp.state,
        cells=len(data.cells),
        tables=b.tables,
        figures=b.figures,
        notes=comp.lines,
        seconds=time.perf_counter() - start,
    )
