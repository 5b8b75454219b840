"""Dolan-Moré performance profiles (Dolan and Moré, Math. Programming 91, 2002).

For problems p and solvers s with costs t[p, s] (time, nodes, ...; ``inf`` or NaN where s did not
solve p), the performance ratio is r[p, s] = t[p, s] / min_s t[p, s], and the profile of s is

    rho_s(tau) = |{p : r[p, s] <= tau}| / n_p,

the share of all n_p problems that s solved within a factor tau of the best. A problem no solver
solved has ratio inf for every solver and stays in n_p, so no curve reaches 1 on it. Costs of 0 (a
problem solved in no measurable time) would make ratios undefined: costs below ``floor`` are raised
to it first.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd


@dataclass(frozen=True)
class Profile:
    #: the breakpoints tau (ascending, starting at 1)
    taus: np.ndarray
    #: rho per solver at each tau, columns in the order of the input
    rho: pd.DataFrame
    #: the ratios themselves, problems x solvers (inf where not solved)
    ratios: pd.DataFrame

    def at(self, solver: str, tau: float) -> float:
        """rho_solver(tau)."""
        r = self.ratios[solver].to_numpy(dtype=float)
        return float(np.count_nonzero(r <= tau * (1 + 1e-12)) / len(r)) if len(r) else float("nan")


def performance_ratios(costs: pd.DataFrame, floor: float = 0.0) -> pd.DataFrame:
    """r[p, s] = t[p, s] / min_s t[p, s]; inf where s did not solve p or no solver did."""
    t = costs.astype(float).to_numpy(copy=True)
    t[np.isnan(t)] = np.inf
    if floor > 0:
        t = np.where(np.isfinite(t), np.maximum(t, floor), t)
    finite = t[np.isfinite(t)]
    if np.any(finite <= 0):
        raise ValueError("performance ratios need positive costs (give a floor for zero costs)")
    best = np.min(t, axis=1, keepdims=True) if t.size else np.zeros((t.shape[0], 1))
    with np.errstate(invalid="ignore"):
        r = np.where(np.isfinite(t) & np.isfinite(best), t / np.where(np.isfinite(best), best, 1.0), np.inf)
    return pd.DataFrame(r, index=costs.index, columns=costs.columns)


def performance_profile(costs: pd.DataFrame, floor: float = 0.0) -> Profile:
    """The profile of each column of ``costs`` (problems as rows)."""
    ratios = performance_ratios(costs, floor)
    values = ratios.to_numpy(dtype=float)
    finite = np.unique(values[np.isfinite(values)])
    taus = np.unique(np.concatenate([[1.0], finite]))
    n = len(ratios)
    rho = {}
    for solver in ratios.columns:
        r = np.sort(ratios[solver].to_numpy(dtype=float))
        rho[solver] = np.searchsorted(r, taus * (1 + 1e-12), side="right") / n if n else np.full(len(taus), np.nan)
    return Profile(taus=taus, rho=pd.DataFrame(rho, index=taus), ratios=ratios)
