"""Figures of energy-AoI fronts (the paper's Fig. 3) and of the serving modes over K (its Fig. 4).

Matplotlib with the Agg backend; the functions take plain arrays and records, never a solver.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import textwrap  # noqa: E402

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

MODE_STYLE = {
    "tsp": ("TSP tour (min energy)", "tab:orange", "s"),
    "hamiltonian": ("single tour, age-optimal (Liu et al.)", "tab:blue", "^"),
    "multi": ("multi-return, $\\lambda$ = 0.5", "tab:red", "o"),
}


def _points(front: Any) -> np.ndarray:
    if hasattr(front, "objective_array"):
        return np.asarray(front.objective_array())
    return np.asarray(front, dtype=float).reshape(-1, 2)


def draw_fronts(ax: Any, exact: Any, weighted: Any | None = None, title: str = "") -> None:
    """Exact front as small filled dots joined by a staircase; weighted-sum points as open circles."""
    x = _points(exact)
    if len(x):
        order = np.argsort(x[:, 0])
        xs = x[order]
        ax.step(xs[:, 0] / 1e3, xs[:, 1], where="post", color="0.75", lw=0.8, zorder=1)
        ax.plot(xs[:, 0] / 1e3, xs[:, 1], ".", color="k", ms=4, zorder=2, label=f"exact front ({len(x)} points)")
    if weighted is not None:
        w = _points(weighted)
        ax.plot(
            w[:, 0] / 1e3,
            w[:, 1],
            "o",
            mfc="none",
            mec="tab:red",
            ms=8,
            mew=1.3,
            zorder=3,
            label=f"weighted sum ({len(w)} points)",
        )
    ax.set_xlabel("energy E (kJ)")
    ax.set_ylabel("average AoI (s)")
    if title:
        ax.set_title(title, fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)


def save_front_plot(front: Any, path: str | Path) -> None:
    """One front (as returned by ``build_front``) to an image file."""
    fig, ax = plt.subplots(figsize=(5.5, 4.2))
    x = _points(front)
    ax.plot(x[:, 0] / 1e3, x[:, 1], "o-", ms=4, lw=0.8, color="tab:blue", label=f"{front.method} ({len(x)} points)")
    ax.set_xlabel("energy E (kJ)")
    ax.set_ylabel("average AoI (s)")
    ax.set_title(f"{front.instance}: {front.method} over {front.formulation}", fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=150)
    plt.close(fig)


def fig3(panels: Sequence[Mapping[str, Any]], path: str | Path, suptitle: str = "") -> None:
    """Side-by-side panels, each ``{"title", "exact", "weighted"}``; the paper's Fig. 3."""
    fig, axes = plt.subplots(1, len(panels), figsize=(4.6 * len(panels), 4.2), squeeze=False)
    for ax, panel in zip(axes[0], panels, strict=True):
        draw_fronts(ax, panel["exact"], panel.get("weighted"), panel.get("title", ""))
    if suptitle:
        fig.suptitle(textwrap.fill(suptitle, 150), fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=150)
    plt.close(fig)


def fig4(rows: Sequence[Mapping[str, Any]], path: str | Path, suptitle: str = "") -> None:
    """Average AoI and energy of the serving modes over K: rows of ``{"K", "mode", "avg_aoi_s",
    "energy_j"}`` (one per instance); medians with interquartile bars. The paper's Fig. 4."""
    ks = sorted({int(r["K"]) for r in rows})
    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    for mode, (label, color, marker) in MODE_STYLE.items():
        for ax, key, scale in ((axes[0], "avg_aoi_s", 1.0), (axes[1], "energy_j", 1e3)):
            med, lo, hi, kk = [], [], [], []
            for k in ks:
                vals = np.array([r[key] for r in rows if int(r["K"]) == k and r["mode"] == mode], dtype=float) / scale
                if len(vals) == 0:
                    continue
                q1, q2, q3 = np.percentile(vals, [25, 50, 75])
                kk.append(k)
                med.append(q2)
                lo.append(q2 - q1)
                hi.append(q3 - q2)
            if kk:
                ax.errorbar(kk, med, yerr=[lo, hi], color=color, marker=marker, ms=5, capsize=3, label=label)
    axes[0].set_ylabel("average AoI (s)")
    axes[1].set_ylabel("energy E (kJ)")
    for ax in axes:
        ax.set_xlabel("number of sensors K")
        ax.set_xticks(ks)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    if suptitle:
        fig.suptitle(textwrap.fill(suptitle, 110), fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=150)
    plt.close(fig)
