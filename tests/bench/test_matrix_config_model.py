"""The parsed matrix: instance grids sized without being made, skip rules and per-set overrides."""

from __future__ import annotations

from uavbench.matrix.config_model import (
    GeneratorGrid,
    InstanceSet,
    MatrixConfig,
    Routes,
    SkipRule,
    sequence_size,
)


def test_a_grid_knows_its_size_and_makes_sensors_outermost_seeds_innermost() -> None:
    grid = GeneratorGrid((4, 5), ("uniform", "clustered"), ("centre",), ("MR",), range(2))
    assert len(grid) == 2 * 2 * 2 and grid.per_size() == 4
    made = [(g.sensors, g.layout, g.seed) for g in grid]
    assert made[:3] == [(4, "uniform", 0), (4, "uniform", 1), (4, "clustered", 0)] and made[-1] == (5, "clustered", 1)
    huge = GeneratorGrid(range(1, 10**6), ("uniform",), ("centre",), ("MR",), range(10**6))
    assert huge.size() == (10**6 - 1) * 10**6 and sequence_size(range(3, 10**20)) == 10**20 - 3


def test_skip_rules_match_every_condition_they_name() -> None:
    rule = SkipRule(formulations=("flow",), sensors_above=7, lambdas=(0.5,))
    assert rule.matches("flow", "highs", "a", 8, 0.5)
    assert not rule.matches("flow", "highs", "a", 7, 0.5)  # not above 7
    assert not rule.matches("dp", "none", "a", 8, 0.5)
    assert not rule.matches("flow", "highs", "a", 8, None)  # raw weights: no lambda to match


def test_an_instance_set_overrides_the_matrix_objectives_and_routes() -> None:
    plain, own = InstanceSet("plain"), InstanceSet("own", weights=((1.0, 30.0),), routes=Routes(routes=(("dp", None),)))
    cfg = MatrixConfig(
        "m", "m.toml", "", (plain, own), ("flow",), ("highs",), lambdas=(0.5,), skip=(SkipRule(sets=("own",)),)
    )
    assert cfg.objectives_of(plain) == ((0.5,), ())
    assert cfg.objectives_of(own) == ((), ((1.0, 30.0),))
    assert cfg.routes_of(plain) == Routes(None, ("flow",), ("highs",)) and cfg.routes_of(own).routes == (("dp", None),)
    assert cfg.skipped("dp", "none", "own", 4, None) and not cfg.skipped("dp", "none", "plain", 4, None)
