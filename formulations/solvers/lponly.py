"""What the LP-only adapters (Clarabel, OSQP) share: they take continuous models only, and their
``solve`` is their ``solve_lp`` without the duals.

They lack :attr:`Capability.MIP`, so every MILP route reports them ``not_applicable`` (from
:meth:`SolverAdapter.can_solve`, before anything runs); their use in this suite is the LP subproblem
of the Benders routes (``--subproblem-solver``).
"""

from __future__ import annotations

from abc import abstractmethod

import numpy as np
import scipy.sparse as sp

from uavbench.formulations.model import LinearModel, Separator
from uavbench.formulations.solvers.base import LPResult, SolveOptions, SolverAdapter, SolverResult


class LpOnlyAdapter(SolverAdapter):
    """An adapter whose solver takes LPs (and more) but no integer variables."""

    def _solve(self, model: LinearModel, options: SolveOptions, separator: Separator | None) -> SolverResult:
        lp = self.solve_lp(model, options)
        return SolverResult(
            status=lp.status,
            x=lp.x,
            objective=lp.objective,
            bound=lp.objective,
            nodes=0,
            solve_time_s=lp.solve_time_s,
            build_time_s=lp.build_time_s,
            message=lp.message,
            extra={"iterations": lp.iterations, **lp.extra},
        )

    @abstractmethod
    def _solve_lp(self, model: LinearModel, options: SolveOptions) -> LPResult:
        """Solve a continuous model (the caller has checked that it is one)."""


class ConicRows:
    """The model as ``G x + s = h`` with s in {0}^p x R+^q (rows, then column bounds), and the map
    back from the multipliers of those rows to :class:`LPResult`'s row and column duals.

    Each finite side becomes one row: an equality (L = U) a zero-cone row ``a x = U``; an upper side
    ``a x <= U``; a lower side ``-a x <= -L``. A multiplier w of a row with sign s (+1 for ``a``, -1 for
    ``-a``) contributes ``-s w`` to the dual of its row or column, so that ``c = A^T y + z``.
    """

    def __init__(self, model: LinearModel, *, bounds_as_rows: bool = True) -> None:
        n = model.num_vars
        eye = sp.identity(n, format="csr")
        eq_parts, le_parts = [], []
        eq_rhs: list[np.ndarray] = []
        le_rhs: list[np.ndarray] = []
        # (origin: 0 row / 1 column, index, sign) for the zero-cone block, then the nonnegative block
        eq_map: list[np.ndarray] = []
        le_map: list[np.ndarray] = []
        sources = [(0, model.matrix.tocsr(), model.row_lower, model.row_upper)]
        if bounds_as_rows:
            sources.append((1, eye, model.lb, model.ub))
        for origin, mat, lo, up in sources:
            idx = np.arange(mat.shape[0])
            fin_lo, fin_up = np.isfinite(lo), np.isfinite(up)
            eq = fin_lo & fin_up & (lo == up)
            le = fin_up & ~eq
            ge = fin_lo & ~eq
            if eq.any():
                eq_parts.append(mat[eq])
                eq_rhs.append(up[eq])
                eq_map.append(np.column_stack([np.full(eq.sum(), origin), idx[eq], np.ones(eq.sum())]))
            if le.any():
                le_parts.append(mat[le])
                le_rhs.append(up[le])
                le_map.append(np.column_stack([np.full(le.sum(), origin), idx[le], np.ones(le.sum())]))
            if ge.any():
                le_parts.append(-mat[ge])
                le_rhs.append(-lo[ge])
                le_map.append(np.column_stack([np.full(ge.sum(), origin), idx[ge], -np.ones(ge.sum())]))
        blocks = eq_parts + le_parts
        self.num_eq = int(sum(b.shape[0] for b in eq_parts))
        self.num_le = int(sum(b.shape[0] for b in le_parts))
        self.G = sp.vstack(blocks, format="csc") if blocks else sp.csc_matrix((0, n))
        self.h = np.concatenate(eq_rhs + le_rhs) if blocks else np.zeros(0)
        maps = eq_map + le_map
        self.origin = np.concatenate(maps) if maps else np.zeros((0, 3))
        self.num_rows = model.num_rows
        self.num_vars = n

    def split(self, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Row and column duals (LPResult conventions) from the multipliers w of G x + s = h."""
        y = np.zeros(self.num_rows)
        z = np.zeros(self.num_vars)
        origin = self.origin[:, 0].astype(int)
        index = self.origin[:, 1].astype(int)
        contribution = -self.origin[:, 2] * np.asarray(w, dtype=float)
        np.add.at(y, index[origin == 0], contribution[origin == 0])
        np.add.at(z, index[origin == 1], contribution[origin == 1])
        return y, z
