"""The front methods users and scripts rely on past the dynamic program: ``exact`` and ``certified``.

``exact``
    The fastest exact method for the instance's K: the bi-objective dynamic program
    (``pareto-dp``) up to :data:`EXACT_DP_MAX_K`, else the two-phase method over reduced position
    MILPs (:mod:`uavbench.formulations.pareto_exact`) with the given MILP adapter. ``complete`` is
    true only with the proof (the DP ran to the end; every pair of the two-phase method closed,
    recorded in ``extra['proof']``).
``certified``
    Heuristic upper set, q-route lower bound set and their hypervolume gap within the time given
    (:mod:`uavbench.formulations.pareto_certified`); never ``complete``, status ``certified``.

Both return a :class:`uavbench.formulations.pareto.Front`; every point comes from the checker,
with the time it was found (``found_s``).
"""

from __future__ import annotations

from uavbench.formulations.pareto import EXACT_DP_MAX_K, LARGE_METHODS, certified, exact_front, exact_route

__all__ = ["EXACT_DP_MAX_K", "LARGE_METHODS", "certified", "exact_front", "exact_route"]
