"""How a refinement fails."""

from __future__ import annotations


class RefinementError(RuntimeError):
    """A refinement that failed: the solver gave up, or the result does not pass the checker."""


class DiscretisationTooShort(RefinementError):
    """The grid's length cap N * delta_max cannot even reach from the entry to the exit."""
