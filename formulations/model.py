"""A solver-neutral mixed-integer linear model: what every formulation builds and every adapter reads.

Variables have bounds and a type; rows are sparse ``row_lower <= A x <= row_upper``; the objective is
linear, minimised. ``implied_integer`` marks continuous variables that take integer values at every
feasible point with integral integer variables (the flow y of the paper, by its Lemma 2), which lets
an all-integer solver such as CP-SAT take the model without changing its meaning.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp

INF = float("inf")


@dataclass(frozen=True)
class Cut:
    """One linear row ``lower <= sum coefs[k] * x[index[k]] <= upper`` (a lazy constraint or a cut)."""

    index: tuple[int, ...]
    coefs: tuple[float, ...]
    lower: float = -INF
    upper: float = INF
    kind: str = "cut"

    def activity(self, x: np.ndarray) -> float:
        return float(np.dot(np.asarray(self.coefs), x[list(self.index)]))

    def violation(self, x: np.ndarray) -> float:
        act = self.activity(x)
        return max(self.lower - act, act - self.upper, 0.0)


#: An incumbent separator: integral values of all variables in, the rows it violates out (an
#: empty list accepts the incumbent). Adapters round integer variables before calling it.
Separator = Callable[[np.ndarray], Sequence[Cut]]


@dataclass
class LinearModel:
    """min c x + c0  s.t.  row_lower <= A x <= row_upper,  lb <= x <= ub,  x_j integer for j in J."""

    name: str
    var_names: list[str]
    lb: np.ndarray
    ub: np.ndarray
    is_integer: np.ndarray
    implied_integer: np.ndarray
    objective: np.ndarray
    objective_constant: float
    matrix: sp.csr_matrix
    row_lower: np.ndarray
    row_upper: np.ndarray
    row_names: list[str]
    #: free-form facts about the model (formulation name, K, ...), never read by adapters
    metadata: dict[str, object] = field(default_factory=dict)

    @property
    def num_vars(self) -> int:
        return len(self.var_names)

    @property
    def num_rows(self) -> int:
        return len(self.row_names)

    @property
    def num_integer(self) -> int:
        return int(self.is_integer.sum())

    def objective_value(self, x: np.ndarray) -> float:
        return float(self.objective @ x) + self.objective_constant

    def max_violation(self, x: np.ndarray) -> float:
        """Largest bound, row or integrality violation of a point (for adapters' self-checks)."""
        act = self.matrix @ x
        rows = np.maximum(self.row_lower - act, act - self.row_upper)
        bounds = np.maximum(self.lb - x, x - self.ub)
        frac = np.abs(x - np.round(x))[self.is_integer]
        parts = [rows.max(initial=0.0), bounds.max(initial=0.0), frac.max(initial=0.0)]
        return float(max(parts))

    def with_rows(self, cuts: Iterable[Cut]) -> LinearModel:
        """A copy with extra rows appended (for lexicographic or epsilon-constraint re-solves)."""
        cuts = list(cuts)
        if not cuts:
            return self
        data: list[float] = []
        rows: list[int] = []
        cols: list[int] = []
        for r, cut in enumerate(cuts):
            rows.extend([r] * len(cut.index))
            cols.extend(cut.index)
            data.extend(cut.coefs)
        extra = sp.csr_matrix((data, (rows, cols)), shape=(len(cuts), self.num_vars))
        return LinearModel(
            name=self.name,
            var_names=self.var_names,
            lb=self.lb,
            ub=self.ub,
            is_integer=self.is_integer,
            implied_integer=self.implied_integer,
            objective=self.objective,
            objective_constant=self.objective_constant,
            matrix=sp.vstack([self.matrix, extra], format="csr"),
            row_lower=np.concatenate([self.row_lower, [c.lower for c in cuts]]),
            row_upper=np.concatenate([self.row_upper, [c.upper for c in cuts]]),
            row_names=[*self.row_names, *(f"{c.kind}_{i}" for i, c in enumerate(cuts))],
            metadata=dict(self.metadata),
        )

    def with_objective(self, objective: np.ndarray, constant: float = 0.0) -> LinearModel:
        copy = LinearModel(**{**self.__dict__})
        copy.objective = np.asarray(objective, dtype=float)
        copy.objective_constant = constant
        return copy


class ModelBuilder:
    """Collects variables and rows by name, then freezes them into a :class:`LinearModel`."""

    def __init__(self, name: str) -> None:
        self.name = name
        self._names: list[str] = []
        self._lb: list[float] = []
        self._ub: list[float] = []
        self._int: list[bool] = []
        self._implied: list[bool] = []
        self._obj: list[float] = []
        self._rows: list[int] = []
        self._cols: list[int] = []
        self._vals: list[float] = []
        self._row_lower: list[float] = []
        self._row_upper: list[float] = []
        self._row_names: list[str] = []

    def add_var(
        self,
        name: str,
        lb: float = 0.0,
        ub: float = INF,
        integer: bool = False,
        cost: float = 0.0,
        implied_integer: bool = False,
    ) -> int:
        self._names.append(name)
        self._lb.append(lb)
        self._ub.append(ub)
        self._int.append(integer)
        self._implied.append(implied_integer and not integer)
        self._obj.append(cost)
        return len(self._names) - 1

    def add_row(
        self, terms: Iterable[tuple[int, float]], lower: float = -INF, upper: float = INF, name: str = ""
    ) -> int:
        r = len(self._row_names)
        for col, val in terms:
            self._rows.append(r)
            self._cols.append(col)
            self._vals.append(val)
        self._row_lower.append(lower)
        self._row_upper.append(upper)
        self._row_names.append(name or f"r{r}")
        return r

    def build(self, objective_constant: float = 0.0, **metadata: object) -> LinearModel:
        n, m = len(self._names), len(self._row_names)
        matrix = sp.csr_matrix((self._vals, (self._rows, self._cols)), shape=(m, n))
        matrix.sum_duplicates()
        return LinearModel(
            name=self.name,
            var_names=list(self._names),
            lb=np.array(self._lb, dtype=float),
            ub=np.array(self._ub, dtype=float),
            is_integer=np.array(self._int, dtype=bool),
            implied_integer=np.array(self._implied, dtype=bool),
            objective=np.array(self._obj, dtype=float),
            objective_constant=objective_constant,
            matrix=matrix,
            row_lower=np.array(self._row_lower, dtype=float),
            row_upper=np.array(self._row_upper, dtype=float),
            row_names=list(self._row_names),
            metadata=dict(metadata),
        )
