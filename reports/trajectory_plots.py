"""Figures of refined trajectories: one pass over a sensor, and a whole route (like the paper's Fig. 2).

Plain arrays in, a PNG/PDF/SVG file out (matplotlib, Agg backend). Nothing here imports a solver or
the refinement code: a pass is its waypoints and durations, a route its depot, sensors, trips and
the refined waypoints of each pass (as printed by ``uavbench refine --json``).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.collections import LineCollection  # noqa: E402
from matplotlib.patches import Circle  # noqa: E402
from numpy.typing import ArrayLike  # noqa: E402

FLY_HOVER_COLOUR = "tab:blue"
REFINED_COLOUR = "tab:red"


def _speeds(waypoints: np.ndarray, durations: np.ndarray) -> np.ndarray:
    lengths = np.linalg.norm(np.diff(waypoints, axis=0), axis=1)
    return np.divide(lengths, durations, out=np.zeros_like(lengths), where=durations > 0)


def plot_pass(
    waypoints: Sequence[Sequence[float]],
    durations_s: Sequence[float],
    sensor_xy: Sequence[float],
    radius_m: float,
    path: str | Path,
    *,
    title: str | None = None,
    info: str | None = None,
) -> Path:
    """The refined pass coloured by speed over the coverage disc, with the fly-hover path
    (entry -> sensor -> exit) for comparison, and the speed profile against time."""
    q = np.asarray(waypoints, dtype=float)
    t = np.asarray(durations_s, dtype=float)
    w = np.asarray(sensor_xy, dtype=float)
    v = _speeds(q, t)
    fig, (ax, ax2) = plt.subplots(1, 2, figsize=(11, 4.8), gridspec_kw={"width_ratios": [1.1, 1]})
    ax.add_patch(Circle(tuple(w), radius_m, fill=False, ls="--", color="0.5", label=f"coverage disc ({radius_m:g} m)"))
    ax.plot(
        [q[0, 0], w[0], q[-1, 0]], [q[0, 1], w[1], q[-1, 1]], color=FLY_HOVER_COLOUR, lw=1.2, label="fly-hover path"
    )
    segs = np.stack([q[:-1], q[1:]], axis=1)
    lc = LineCollection(list(segs), cmap="plasma", linewidths=2.2)
    lc.set_array(v)
    ax.add_collection(lc)
    fig.colorbar(lc, ax=ax, label="speed (m/s)", fraction=0.046, pad=0.04)
    ax.plot(*w, marker="^", color="k", ms=9, ls="none", label="sensor")
    ax.plot(*q[0], marker="o", color="tab:green", ls="none", label="entry")
    ax.plot(*q[-1], marker="s", color="tab:orange", ls="none", label="exit")
    ax.set_xlim(w[0] - 1.15 * radius_m, w[0] + 1.15 * radius_m)
    ax.set_ylim(w[1] - 1.15 * radius_m, w[1] + 1.15 * radius_m)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.legend(loc="lower left", fontsize=7)
    ax.set_title(title or "refined pass")
    times = np.concatenate([[0.0], np.cumsum(t)])
    ax2.step(times[:-1], v, where="post", color=REFINED_COLOUR)
    ax2.set_xlabel("time (s)")
    ax2.set_ylabel("speed (m/s)")
    ax2.set_title("speed profile")
    ax2.grid(alpha=0.3)
    if info:
        ax2.text(0.02, 0.98, info, transform=ax2.transAxes, va="top", fontsize=8, family="monospace")
    fig.tight_layout()
    out = Path(path)
    fig.savefig(out, dpi=130)
    plt.close(fig)
    return out


def plot_route(
    depot_xy: ArrayLike,
    sensors_xy: ArrayLike,
    trips: Sequence[Sequence[int]],
    passes: Mapping[int | None, ArrayLike],
    radius_m: float,
    path: str | Path,
    *,
    title: str | None = None,
    info: str | None = None,
) -> Path:
    """The fly-hover route (blue, through every sensor) and the refined trajectory (red: straight
    legs between the passes, and each pass's waypoints), with the coverage discs."""
    depot = np.asarray(depot_xy, dtype=float)
    sensors = np.asarray(sensors_xy, dtype=float)
    fig, ax = plt.subplots(figsize=(7.5, 7.5))
    for k, s in enumerate(sensors, start=1):
        ax.add_patch(Circle(tuple(s), radius_m, fill=False, ls=":", color="0.6"))
        ax.annotate(str(k), s, xytext=(4, 4), textcoords="offset points", fontsize=8)
    first = True
    for trip in trips:
        stops = np.vstack([depot, *(sensors[s - 1] for s in trip), depot])
        ax.plot(
            stops[:, 0],
            stops[:, 1],
            color=FLY_HOVER_COLOUR,
            lw=1.0,
            alpha=0.8,
            label="fly-hover route" if first else None,
        )
        refined = [depot]
        for s in trip:
            if int(s) in passes:
                refined.extend(np.asarray(passes[int(s)], dtype=float))
            else:
                refined.append(sensors[s - 1])
        refined.append(depot)
        r = np.vstack(refined)
        ax.plot(r[:, 0], r[:, 1], color=REFINED_COLOUR, lw=1.3, label="refined trajectory" if first else None)
        first = False
    ax.plot(sensors[:, 0], sensors[:, 1], "k^", ms=7, label="sensors")
    ax.plot(*depot, marker="*", color="k", ms=14, ls="none", label="depot")
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.legend(loc="best", fontsize=8)
    ax.set_title(title or "refined route")
    if info:
        ax.text(
            0.01,
            0.01,
            info,
            transform=ax.transAxes,
            va="bottom",
            fontsize=8,
            family="monospace",
            bbox={"facecolor": "white", "alpha": 0.8, "edgecolor": "0.8"},
        )
    fig.tight_layout()
    out = Path(path)
    fig.savefig(out, dpi=130)
    plt.close(fig)
    return out
