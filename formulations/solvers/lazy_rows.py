"""Solver-independent bookkeeping of the lazy-constraint path, shared by the adapters whose solver
rejects incumbents through a callback (SCIP's constraint handler, MathOpt's MIP_SOLUTION callback).

A :class:`LazyRowBook` judges every candidate point with the separator, keeps the rows the solver
still has to receive, counts how often a row came back, and stores the first error (an exception
must never cross into the solver's native code).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from uavbench.formulations.model import Cut, LinearModel, Separator
from uavbench.formulations.solvers.helpers import one_line, round_integers

#: a candidate whose integer variables are further than this from integral is not shown to the separator
_INTEGRALITY_TOL = 1e-5
#: a separator row counts as violated when it is violated by more than this, relative to max(1, |side|)
_VIOLATION_TOL = 1e-6
#: how often one row may be re-added while SCIP keeps presenting points that violate it
_MAX_REPEATS = 20


def cut_key(cut: Cut) -> tuple[object, ...]:
    """A hashable identity of a row (so a re-returned row is recognised)."""
    return (tuple(int(i) for i in cut.index), tuple(float(c) for c in cut.coefs), float(cut.lower), float(cut.upper))


def cut_violation(cut: Cut, x: np.ndarray) -> float:
    """Violation of a row at x, relative to max(1, |violated side|)."""
    act = cut.activity(x)
    if act < cut.lower:
        return (cut.lower - act) / max(1.0, abs(cut.lower))
    if act > cut.upper:
        return (act - cut.upper) / max(1.0, abs(cut.upper))
    return 0.0


def validate_cut(cut: object, num_vars: int) -> Cut:
    if not isinstance(cut, Cut):
        raise TypeError(f"separator returned {type(cut).__name__}, not a Cut")
    if len(cut.index) != len(cut.coefs):
        raise ValueError("separator returned a Cut whose index and coefs differ in length")
    if any(not 0 <= int(i) < num_vars for i in cut.index):
        raise ValueError("separator returned a Cut with a variable index out of range")
    if math.isnan(cut.lower) or math.isnan(cut.upper) or cut.lower > cut.upper:
        raise ValueError(f"separator returned a Cut with bounds [{cut.lower}, {cut.upper}]")
    return cut


class _RepeatedRow(RuntimeError):
    pass


class LazyRowBook:
    """Solver-independent bookkeeping of the lazy path: which rows were given to the solver, which
    ones the solver still has to receive, how often each came back, and the first error."""

    def __init__(self, model: LinearModel, separator: Separator) -> None:
        self.model = model
        self.separator = separator
        self.added: dict[tuple[object, ...], Cut] = {}
        self.pending: dict[tuple[object, ...], Cut] = {}
        self.repeats: dict[tuple[object, ...], int] = {}
        self.calls = 0
        self.rejected = 0
        self.rows_given = 0  # rows handed to the solver (a row re-added after trouble counts again)
        self.error: str | None = None

    def judge(self, x: np.ndarray) -> bool:
        """True if the candidate is accepted. If it is rejected, the separator's rows become pending
        (at least one of them is violated). Raises nothing: an exception (in the separator or here)
        is stored in ``self.error`` and rejects the point."""
        if self.error is not None:
            return False
        try:
            model = self.model
            xr = round_integers(model, x)
            ints = model.is_integer
            if ints.any() and float(np.max(np.abs(x[ints] - xr[ints]))) > _INTEGRALITY_TOL:
                return False  # fractional: not an incumbent, the integrality handler rejects it too
            for cut in self.pending.values():
                if cut_violation(cut, xr) > _VIOLATION_TOL:
                    self.rejected += 1
                    return False
            self.calls += 1
            cuts: Sequence[Cut] = self.separator(xr)
            violated = False
            fresh: dict[tuple[object, ...], Cut] = {}
            for raw in cuts or ():
                cut = validate_cut(raw, model.num_vars)
                key = cut_key(cut)
                rounded_bad = cut_violation(cut, xr) > _VIOLATION_TOL
                if key in self.added:
                    # already a solver row: the point satisfies it up to the solver's tolerance unless
                    # the raw values violate it too
                    if rounded_bad and cut_violation(cut, x) > _VIOLATION_TOL:
                        violated = True
                        self.repeats[key] = self.repeats.get(key, 0) + 1
                        if self.repeats[key] > _MAX_REPEATS:
                            raise _RepeatedRow(
                                f"a lazy row was violated again after being added {_MAX_REPEATS} times "
                                "(numerical trouble)"
                            )
                        fresh[key] = cut
                    continue
                fresh.setdefault(key, cut)
                violated = violated or rounded_bad
            if violated:
                # only a rejection hands rows on (a row the point satisfies may not be addable now)
                self.pending.update(fresh)
                self.rejected += 1
            return not violated
        except _RepeatedRow as exc:
            self.error = str(exc)
            return False
        except Exception as exc:  # the separator is user code: any failure ends the solve as ERROR
            self.error = f"separator failed: {one_line(exc)}"
            return False

    def take_pending(self) -> list[Cut]:
        """The pending rows, now counted as given to the solver."""
        cuts = list(self.pending.values())
        self.added.update(self.pending)
        self.pending.clear()
        self.rows_given += len(cuts)
        return cuts
