"""Fronts read from the store (``[[fronts]]`` cells): quality against the exact front, figures of
the fronts with their lower bound sets, and anytime curves -- nothing recomputed.

Reference per instance: a stored front that is ``complete`` (exact, with its proof), else the
non-dominated union of every stored front of that instance ("best known", said so in the table).
Indicators as in :mod:`uavbench.reports.pareto_quality` (moocore; units normalised by the
reference's extremes, reference point (1.1, 1.1)). The anytime curve of a front is the hypervolume
of the points found by time t, from each point's stored ``found_s``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from uavbench.matrix.front_store import has_fronts, load_fronts
from uavbench.reports.pareto_quality import Extremes, front_quality, hypervolume, nondominated


def read_fronts(db: str | Path) -> list[dict[str, Any]]:
    """The stored fronts, read as every report reads the store (read-only mounts included)."""
    from uavbench.matrix.store import open_for_reading

    con = open_for_reading(db)
    try:
        return load_fronts(con) if has_fronts(con) else []
    finally:
        con.close()


def _points(front: dict[str, Any]) -> np.ndarray:
    return np.array([(p["energy_j"], p["avg_aoi_s"]) for p in front["points"]], dtype=float).reshape(-1, 2)


def references(fronts: list[dict[str, Any]]) -> dict[str, tuple[np.ndarray, str]]:
    """instance hash -> (reference front, where it comes from)."""
    out: dict[str, tuple[np.ndarray, str]] = {}
    by_inst: dict[str, list[dict[str, Any]]] = {}
    for f in fronts:
        by_inst.setdefault(f["instance_hash"], []).append(f)
    for ihash, group in by_inst.items():
        exact = [f for f in group if f["complete"] and f["points"]]
        if exact:
            out[ihash] = (_points(exact[0]), f"exact ({exact[0]['method']})")
            continue
        pts = [_points(f) for f in group if f["points"]]
        if pts:
            out[ihash] = (nondominated(np.vstack(pts)), "best known (union of the stored fronts)")
    return out


def quality_table(fronts: list[dict[str, Any]]) -> pd.DataFrame:
    refs = references(fronts)
    rows = []
    for f in fronts:
        row: dict[str, Any] = {
            "instance": f["instance_name"],
            "K": f["num_sensors"],
            "method": f["method"],
            "route": f"{f['route']}/{f['solver']}" if f.get("solver") not in (None, "", "none") else f["route"],
            "status": f["status"],
            "complete": f["complete"],
            "points": len(f["points"]),
            "time_s": f["time_s"],
            "hv_gap": f.get("hv_gap"),
        }
        ref = refs.get(f["instance_hash"])
        if ref is not None and f["points"]:
            q = front_quality(_points(f), ref[0])
            row.update(
                reference=ref[1],
                share_of_exact=q.share_recovered,
                hypervolume_ratio=q.hypervolume_ratio,
                igd_plus=q.igd_plus,
                epsilon_additive=q.epsilon_additive,
            )
        rows.append(row)
    return pd.DataFrame(rows)


def anytime_table(fronts: list[dict[str, Any]]) -> pd.DataFrame:
    """Hypervolume (normalised by the reference) of the points found by each point's time."""
    refs = references(fronts)
    rows = []
    for f in fronts:
        ref = refs.get(f["instance_hash"])
        if ref is None or not f["points"]:
            continue
        ext = Extremes.of_front(ref[0])
        hv_ref = hypervolume(ref[0], ext)
        timed = sorted(f["points"], key=lambda p: p["found_s"] if p["found_s"] is not None else np.inf)
        for n in range(1, len(timed) + 1):
            pts = np.array([(p["energy_j"], p["avg_aoi_s"]) for p in timed[:n]])
            rows.append(
                {
                    "instance": f["instance_name"],
                    "method": f["method"],
                    "time_s": timed[n - 1]["found_s"],
                    "points": n,
                    "hypervolume_ratio": hypervolume(pts, ext) / hv_ref if hv_ref > 0 else np.nan,
                }
            )
    return pd.DataFrame(rows)


def fronts_figure(fronts: list[dict[str, Any]]) -> Any:
    from uavbench.reports.figures import _colour, _grid

    insts = list(dict.fromkeys(f["instance_name"] for f in fronts))
    fig, axes = _grid(len(insts), 3, width=4.6, height=4.0)
    for ax, name in zip(axes.flat, insts, strict=False):
        for i, f in enumerate(x for x in fronts if x["instance_name"] == name):
            pts = _points(f)
            if len(pts):
                ax.plot(
                    pts[:, 0] / 1e3,
                    pts[:, 1],
                    "o" if f["complete"] else ".",
                    ms=3,
                    color=_colour(i),
                    label=f"{f['method']} ({len(pts)} pts{', complete' if f['complete'] else ''})",
                )
            if f.get("lower_bound_set"):
                lb = np.array(f["lower_bound_set"])
                ax.plot(lb[:, 0] / 1e3, lb[:, 1], "-", lw=1, color=_colour(i), label=f"{f['method']} lower bound set")
        ax.set_title(name, fontsize=9)
        ax.set_xlabel("energy (kJ)")
        ax.set_ylabel("average AoI (s)")
        ax.legend(fontsize=6)
    fig.tight_layout()
    return fig


def anytime_figure(any_t: pd.DataFrame) -> Any:
    from uavbench.reports.figures import _colour, _grid

    insts = list(dict.fromkeys(any_t["instance"]))
    fig, axes = _grid(len(insts), 3, width=4.6, height=3.4)
    for ax, name in zip(axes.flat, insts, strict=False):
        mine = any_t[any_t["instance"] == name]
        for i, (method, g) in enumerate(mine.groupby("method", sort=True)):
            ax.step(g["time_s"], g["hypervolume_ratio"], where="post", color=_colour(i), label=method)
        ax.set_xscale("symlog", linthresh=1.0)
        ax.set_title(name, fontsize=9)
        ax.set_xlabel("time (s)")
        ax.set_ylabel("hypervolume / reference")
        ax.legend(fontsize=7)
    fig.tight_layout()
    return fig
