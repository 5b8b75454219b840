"""The report's figures (matplotlib, Agg backend), each written as PNG and SVG.

Every function takes frames or arrays that :mod:`uavbench.reports.tables`,
:mod:`uavbench.reports.profiles` and :mod:`uavbench.reports.recompute` produce, and returns a
matplotlib figure; :func:`save` writes it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from uavbench.reports.pareto_plots import draw_fronts  # noqa: E402
from uavbench.reports.profiles import Profile  # noqa: E402
from uavbench.reports.route_problems import is_answer_class  # noqa: E402

#: at most this many routes are drawn in one performance-profile panel (the fastest ones)
MAX_PROFILE_CURVES = 12
DPI = 110
STYLES = ("-", "--", "-.", ":")


@dataclass(frozen=True)
class FigureFile:
    name: str
    title: str
    caption: str
    png: Path
    svg: Path


def save(fig: Any, directory: Path, name: str, title: str, caption: str) -> FigureFile:
    directory.mkdir(parents=True, exist_ok=True)
    png, svg = directory / f"{name}.png", directory / f"{name}.svg"
    fig.savefig(png, dpi=DPI)
    fig.savefig(svg)
    plt.close(fig)
    return FigureFile(name, title, caption, png, svg)


def _colour(i: int) -> Any:
    return plt.get_cmap("tab10")(i % 10)


def _style(i: int) -> str:
    return STYLES[(i // 10) % len(STYLES)]


def _grid(n: int, ncols: int, width: float = 4.2, height: float = 3.4) -> tuple[Any, np.ndarray]:
    ncols = max(1, min(ncols, n))
    nrows = math.ceil(n / ncols)
    fig, axes = plt.subplots(nrows, ncols, figsize=(width * ncols + 0.5, height * nrows + 0.6), squeeze=False)
    for ax in axes.flat[n:]:
        ax.set_visible(False)
    return fig, axes


def profile_figure(
    panels: Sequence[tuple[str, Profile, Sequence[str]]],
    xlabel: str,
    suptitle: str,
    ncols: int = 2,
    size: tuple[float, float] = (6.2, 4.2),
) -> Any:
    """Performance profiles, one panel per ``(title, profile, routes to draw)``: rho against log2 tau."""
    fig, axes = _grid(len(panels), ncols, width=size[0], height=size[1])
    for ax, (title, prof, routes) in zip(axes.flat, panels, strict=False):
        finite = prof.taus[np.isfinite(prof.taus)]
        top = float(finite.max()) if len(finite) else 2.0
        top = max(top * 1.15, 2.0)
        for i, route in enumerate(routes):
            taus = np.append(prof.taus, top)
            rho = np.append(prof.rho[route].to_numpy(), prof.rho[route].to_numpy()[-1])
            ax.step(np.log2(taus), rho, where="post", color=_colour(i), ls=_style(i), lw=1.4, label=route)
        ax.set_xlim(0, math.log2(top))
        ax.set_ylim(-0.02, 1.02)
        ax.set_xlabel(xlabel)
        ax.set_ylabel("share of problems  ρ(τ)")
        ax.set_title(title, fontsize=10)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="lower right", ncol=2 if len(routes) > 6 else 1)
    fig.suptitle(suptitle, fontsize=11)
    fig.tight_layout()
    return fig


def time_vs_k_figure(rp: pd.DataFrame, cls: str) -> Any:
    """Solve time against K for each route of one class: one panel per formulation, one line per
    solver; the median over the problems of each K of the counted time (a filled marker when every
    problem of that K was solved, an open one otherwise); the time limit drawn dashed."""
    part = rp[(rp["cls"] == cls) & rp["attempted"]]
    forms = sorted(part["formulation"].unique())
    fig, axes = _grid(len(forms), 4, width=3.9, height=3.3)
    limit = float(rp.loc[rp["cls"] == cls, "time_limit_s"].max())
    solvers = sorted(part["solver"].unique())
    low = max(float(part["counted_s"].min()) if len(part) else 1e-3, 1e-4)
    for ax, form in zip(axes.flat, forms, strict=False):
        mine = part[part["formulation"] == form]
        for solver, g in mine.groupby("solver"):
            i = solvers.index(solver)
            by_k = g.groupby("num_sensors").agg(t=("counted_s", "median"), all_solved=("solved", "all"))
            ks = by_k.index.to_numpy()
            t = np.maximum(by_k["t"].to_numpy(dtype=float), 1e-4)
            label = str(solver) if solver != "none" else form
            ax.plot(ks, t, color=_colour(i), ls=_style(i), lw=1.0, label=label)
            solved = by_k["all_solved"].to_numpy(dtype=bool)
            ax.plot(ks[solved], t[solved], "o", color=_colour(i), ms=5)
            ax.plot(ks[~solved], t[~solved], "o", mfc="white", mec=_colour(i), ms=6, mew=1.3)
        ax.axhline(limit, color="0.3", ls="--", lw=1.0, label=f"time limit {limit:g} s")
        ax.set_ylim(low / 2, limit * 2)
        ax.set_yscale("log")
        ax.set_title(form, fontsize=10)
        ax.set_xlabel("sensors K")
        ax.set_ylabel("solve time (s)")
        ax.set_xticks(sorted(mine["num_sensors"].unique()))
        ax.grid(alpha=0.3)
        ax.legend(fontsize=6.5, loc="best")
    done = "answered" if is_answer_class(cls) else "solved"
    fig.suptitle(
        f"Solve time versus K, {cls} (open marker: some problem of that K not {done}, counted at the time limit)",
        fontsize=10,
    )
    fig.tight_layout()
    return fig


def benders_figure(iterations: pd.DataFrame) -> Any:
    """Lower bound (solid) and best upper bound (dashed) per iteration of each Benders cell, one
    panel per problem, one colour per route (one legend for the whole figure)."""
    from matplotlib.lines import Line2D

    problems = list(dict.fromkeys(iterations.sort_values(["class", "problem"])["problem"]))
    routes = sorted(iterations["route"].unique())
    cmap = plt.get_cmap("tab20")
    colour = {r: cmap(i % 20) for i, r in enumerate(routes)}
    fig, axes = _grid(len(problems), 3, width=4.6, height=3.5)
    for ax, problem in zip(axes.flat, problems, strict=False):
        mine = iterations[iterations["problem"] == problem]
        lows, highs = [], []
        for _, g in mine.groupby("cell_key", sort=False):
            g = g.sort_values("iteration")
            route = g["route"].iloc[0]
            lb = pd.to_numeric(g["lower_bound"], errors="coerce").to_numpy(dtype=float)
            ub = pd.to_numeric(g["best_upper_bound"], errors="coerce").to_numpy(dtype=float)
            it = g["iteration"].to_numpy(dtype=float)
            ax.plot(it, lb, color=colour[route], ls="-", lw=1.2)
            ax.plot(it, ub, color=colour[route], ls="--", lw=1.2, marker=".", ms=3)
            lows.extend(lb[np.isfinite(lb)])
            if np.isfinite(ub).any():
                highs.append(ub[np.isfinite(ub)][-1])
        if lows and highs:
            lo, hi = min(lows), max(highs)
            ax.set_ylim(lo - 0.05 * (hi - lo + 1e-12), hi + 0.6 * (hi - lo + 1e-12))
        ax.set_title(problem, fontsize=9)
        ax.set_xlabel("iteration")
        ax.set_ylabel("optimised cost")
        ax.grid(alpha=0.3)
    handles = [Line2D([], [], color=colour[r], lw=2, label=r) for r in routes]
    handles += [
        Line2D([], [], color="0.3", ls="-", label="lower bound"),
        Line2D([], [], color="0.3", ls="--", label="best upper bound"),
    ]
    fig.legend(handles=handles, loc="lower center", ncol=min(6, len(handles)), fontsize=7.5, frameon=False)
    fig.suptitle("Benders convergence: lower bound (solid) and best upper bound (dashed) per iteration", fontsize=10)
    extra = 0.22 * math.ceil(len(handles) / min(6, len(handles))) + 0.15  # inches for the legend
    height = fig.get_figheight()
    fig.set_figheight(height + extra)
    fig.tight_layout(rect=(0, extra / (height + extra), 1, 1))
    return fig


def fronts_figure(panels: Sequence[Any], mode: str) -> Any:
    """The exact front (dots on a staircase), the weighted-sum front (open circles) and the points
    the matrix's own solves found (crosses), one panel per instance."""
    fig, axes = _grid(len(panels), 3, width=4.6, height=4.0)
    for ax, panel in zip(axes.flat, panels, strict=False):
        draw_fronts(ax, panel.exact, panel.weighted, f"{panel.instance} ({mode} mode)")
        if panel.matrix_points:
            pts = np.unique(np.vstack(list(panel.matrix_points.values())), axis=0)
            ax.plot(
                pts[:, 0] / 1e3,
                pts[:, 1],
                "x",
                color="tab:green",
                ms=7,
                mew=1.4,
                label=f"matrix solves ({len(pts)} points)",
            )
            ax.legend(fontsize=7)
    fig.suptitle(f"Energy-AoI fronts, {mode} mode", fontsize=11)
    fig.tight_layout()
    return fig


def sca_convergence_figure(history: pd.DataFrame) -> Any:
    """The relative change of the true pass objective from one SCA iteration to the next (what the
    stopping rule tests), one line per pass and one panel per refinement cell."""
    cells = list(dict.fromkeys(history["cell_key"]))
    fig, axes = _grid(len(cells), 3, width=4.4, height=3.4)
    for ax, key in zip(axes.flat, cells, strict=False):
        mine = history[history["cell_key"] == key]
        for i, (sensor, g) in enumerate(mine.groupby("sensor")):
            g = g.sort_values("iteration")
            change = pd.to_numeric(g["relative_change"], errors="coerce").abs().to_numpy(dtype=float)
            it = g["iteration"].to_numpy(dtype=float)
            keep = np.isfinite(change) & (change > 0)
            ax.semilogy(it[keep], change[keep], "o-", ms=3, color=_colour(i), label=f"sensor {sensor}")
        ax.set_title(f"{mine['problem'].iloc[0]}, sca/{mine['conic_solver'].iloc[0]}", fontsize=9)
        ax.set_xlabel("SCA iteration")
        ax.set_ylabel("relative objective change")
        ax.xaxis.get_major_locator().set_params(integer=True)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=6.5, ncol=2)
    fig.suptitle("SCA refinement: convergence of each pass (stored iteration history)", fontsize=10)
    fig.tight_layout()
    return fig


def trajectory_figures(trajectories: Sequence[Any], directory: Path, prefix: str = "trajectory") -> list[FigureFile]:
    """The recomputed refined trajectories over the sensor map, as in the paper's Fig. 2."""
    from uavbench.reports.trajectory_plots import plot_route

    directory.mkdir(parents=True, exist_ok=True)
    out = []
    for i, t in enumerate(trajectories, start=1):
        name = f"{prefix}-{i}"
        info = (
            f"energy {t.energy_before_j:.0f} -> {t.energy_after_j:.0f} J\n"
            f"avg AoI {t.avg_aoi_before_s:.2f} -> {t.avg_aoi_after_s:.2f} s"
        )
        title = f"{t.problem}: refined with {t.conic_solver}"
        for suffix in ("png", "svg"):
            plot_route(
                t.depot_xy,
                t.sensors_xy,
                t.trips,
                t.passes,
                t.radius_m,
                directory / f"{name}.{suffix}",
                title=title,
                info=info,
            )
        stored = "not stored" if t.stored_objective is None else f"{t.stored_objective:.10g}"
        caption = (
            f"Recomputed on request: objective {t.recomputed_objective:.10g} (stored cell: {stored}). "
            "Blue: the fly-hover route through every sensor; red: the refined trajectory."
        )
        out.append(FigureFile(name, title, caption, directory / f"{name}.png", directory / f"{name}.svg"))
    return out
