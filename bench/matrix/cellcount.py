"""How many cells a matrix has, counted from its config without making a single cell or instance,
and the cap the runner enforces on it.

A matrix is a cross product (instances x routes x objectives x repeats, plus refinement cells), so
a config line like ``lambdas = {start = 0, stop = 1, step = 1e-9}`` or ``repeats = 1000000000``
asks for a billion cells. The runner counts first and refuses more than :data:`DEFAULT_MAX_CELLS`
cells unless ``--max-cells N`` allows them, before anything is expanded in memory.

The count follows the [[skip]] rules exactly for generated instances; for instance files, whose
sizes are not read here, rules on ``sensors_above``/``sensors_below`` are not applied, and
duplicate cells (the same instance listed twice) are counted twice: the count may then exceed
the planned cells, never fall short of them.
"""

from __future__ import annotations

from collections.abc import Sequence

from uavbench.errors import UserError
from uavbench.matrix.config_model import GeneratorGrid, InstanceSet, LambdaRange, MatrixConfig, SkipRule, sequence_size

#: cells one run may plan unless ``--max-cells`` says otherwise
DEFAULT_MAX_CELLS = 100_000
#: above this many distinct sizes, [[skip]] rules on sizes are not applied to the count
_SIZE_LOOP_LIMIT = 100_000

Route = tuple[str, str]


def _rule_applies(rule: SkipRule, formulation: str, solver: str, set_name: str, size: int | None) -> bool:
    """The rule's conditions other than 'lambda' hold (size None: unknown, so size bounds fail)."""
    if rule.formulations and formulation not in rule.formulations:
        return False
    if rule.solvers and solver not in rule.solvers:
        return False
    if rule.sets and set_name not in rule.sets:
        return False
    if rule.sensors_above is not None and not (size is not None and size > rule.sensors_above):
        return False
    if rule.sensors_below is not None and not (size is not None and size < rule.sensors_below):
        return False
    return True


def _lambdas_near(lambdas: Sequence[float], values: set[float]) -> int:
    """How many of ``lambdas`` a [[skip]] 'lambda' list removes (within 1e-12, as the rule matches)."""
    if not values:
        return 0
    if isinstance(lambdas, LambdaRange):
        hit: set[int] = set()
        for v in values:
            hit |= lambdas.indices_near(v)
        return len(hit)
    return sum(1 for lam in lambdas if any(abs(lam - v) < 1e-12 for v in values))


def _objectives_kept(
    config: MatrixConfig,
    route: Route,
    set_name: str,
    size: int | None,
    lambdas: Sequence[float],
    weights: Sequence[tuple[float, float]],
) -> int:
    rules = [r for r in config.skip if _rule_applies(r, route[0], route[1], set_name, size)]
    if any(not r.lambdas for r in rules):
        return 0  # a rule without 'lambda' removes every objective, weights included
    skipped = {v for r in rules for v in r.lambdas}
    return sequence_size(lambdas) - _lambdas_near(lambdas, skipped) + len(weights)


def _sizes(config: MatrixConfig, iset: InstanceSet) -> list[tuple[int | None, int]]:
    """(number of sensors or None when it does not matter or is unknown, instances of that size)."""
    by_size = any(r.sensors_above is not None or r.sensors_below is not None for r in config.skip)
    out: list[tuple[int | None, int]] = []
    grid = iset.generators
    if isinstance(grid, GeneratorGrid):
        if by_size and sequence_size(grid.sensors) <= _SIZE_LOOP_LIMIT:
            out += [(k, grid.per_size()) for k in grid.sensors]
        else:
            out.append((None, grid.size()))
    else:
        counts: dict[int | None, int] = {}
        for spec in grid:
            key = spec.sensors if by_size else None
            counts[key] = counts.get(key, 0) + 1
        out += list(counts.items())
    if iset.files:
        out.append((None, len(iset.files)))
    return [(k, n) for k, n in out if n]


def count_cells(config: MatrixConfig, routes_by_set: dict[str, list[Route]]) -> int:
    """The matrix's cells (see the module note on the rare cases where this is an upper bound);
    work proportional to sets x sizes x routes, never to the number of cells."""
    total = 0
    repeats = config.repeats
    for iset in config.instance_sets:
        lambdas, weights = config.objectives_of(iset)
        ref = config.refine
        refine_here = ref is not None and (ref.sets is None or iset.name in ref.sets)
        if refine_here and ref is not None:
            if ref.lambdas is None and ref.weights is None:
                r_lambdas, r_weights = lambdas, weights
            else:
                r_lambdas, r_weights = ref.lambdas or (), ref.weights or ()
        for size, instances in _sizes(config, iset):
            per_instance = sum(
                _objectives_kept(config, route, iset.name, size, lambdas, weights) for route in routes_by_set[iset.name]
            )
            if refine_here and ref is not None:
                per_instance += sum(
                    _objectives_kept(config, ("sca", conic), iset.name, size, r_lambdas, r_weights)
                    for conic in ref.solvers
                )
            total += instances * per_instance * repeats
    return total


def check_cap(config: MatrixConfig, cells: int, max_cells: int | None) -> None:
    """Refuse, in one line, a matrix of more cells than ``max_cells`` (None: the default cap)."""
    cap = DEFAULT_MAX_CELLS if max_cells is None else max_cells
    if cells > cap:
        raise UserError(
            f"matrix {config.name!r} has {cells:,} cells, more than the limit of {cap:,} for one run: narrow it "
            f"(fewer lambdas, seeds or repeats), or pass --max-cells {cells} to run it anyway"
        )
