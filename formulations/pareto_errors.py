"""How an exact front method stops early: shared by the two-phase method and its box routines."""

from __future__ import annotations


class ExactTimeLimit(Exception):
    """The time given ran out."""


class ExactSolveError(RuntimeError):
    """A MILP inside the method ended in error, or a point failed the checker."""
