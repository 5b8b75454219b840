"""The front methods users and scripts rely on past the dynamic program: ``exact`` and ``certified``.

``exact``
    The fastest exact method for the instance's K: the bi-objective dynamic program
    (``pareto-dp``) up to :data:`EXACT_DP_MAX_K`, else the two-phase method over reduced position
    MILPs (:mod:`uavbench.formulations.pareto_exact`) with the given MILP adapter. ``complete`` is
    true only with the proof (the DP ran to the end; every pair of the two-phase method closed,
    recorded in ``extra['proof']``). The two-phase front also carries ``lower_bound_set`` and
    ``hv_gap`` (:mod:`uavbench.formulations.pareto_exact_bound`): 0 when complete, else how far a
    time limit left it from the exact front.
``certified``
    Upper set, lower bound set and their hypervolume gap within the time given, status
    ``certified``. Up to :data:`EXACT_FILL_MAX_K` (with a MILP adapter): the two-phase exact method
    for most of the budget, then a Pareto local search inside the boxes it left open
    (:mod:`uavbench.formulations.pareto_large`; ``complete`` if its proof closed). Above: heuristic
    upper set and q-route/bpc lower bound set (:mod:`uavbench.formulations.pareto_certified`), never ``complete``.

Both return a :class:`uavbench.formulations.pareto.Front`; every point comes from the checker,
with the time it was found (``found_s``).
"""

from __future__ import annotations

from uavbench.formulations.pareto import EXACT_DP_MAX_K, LARGE_METHODS, exact_front, exact_route
from uavbench.formulations.pareto_large import EXACT_FILL_MAX_K, certified

__all__ = ["EXACT_DP_MAX_K", "EXACT_FILL_MAX_K", "LARGE_METHODS", "certified", "exact_front", "exact_route"]
