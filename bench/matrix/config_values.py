"""The values a matrix config's keys take, each checked on reading: numbers, whole-number ranges,
lambdas, weights, names and routes. Every error is one :class:`UserError` line that names where in
the file the bad value stands."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

from uavbench.errors import UserError
from uavbench.matrix.config_model import LambdaRange
from uavbench.user_input import check_threads, check_weights


def config_error(where: str, message: str) -> UserError:
    return UserError(f"{where}: {message}")


def check_keys(where: str, table: dict[str, Any], allowed: set[str]) -> None:
    unknown = sorted(set(table) - allowed)
    if unknown:
        raise config_error(where, f"unknown key {unknown[0]!r} (known: {', '.join(sorted(allowed))})")


def checked_number(where: str, key: str, value: Any, *, positive: bool = False, integer: bool = False) -> Any:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise config_error(where, f"'{key}' must be a number, got {value!r}")
    if integer and not (isinstance(value, int) or float(value).is_integer()):
        raise config_error(where, f"'{key}' must be a whole number, got {value!r}")
    if not math.isfinite(value):
        raise config_error(where, f"'{key}' must be finite, got {value!r}")
    if positive and not value > 0:
        raise config_error(where, f"'{key}' must be positive, got {value!r}")
    return int(value) if integer else float(value)


def checked_threads(where: str, value: Any) -> int:
    threads = checked_number(where, "threads", value, positive=True, integer=True)
    try:
        return check_threads(threads, "'threads'")
    except UserError as exc:
        raise config_error(where, str(exc)) from None


def as_list(value: Any) -> list[Any]:
    return list(value) if isinstance(value, list) else [value]


def int_range(where: str, key: str, value: Any) -> Sequence[int]:
    """A whole number, a list of them, "A..B" (inclusive), or {start = A, stop = B} (inclusive); a
    range stays a lazy ``range`` (a million seeds cost nothing until the matrix is planned)."""
    if isinstance(value, str):
        parts = value.split("..")
        if len(parts) != 2:
            raise config_error(where, f"'{key}' as text must look like 'A..B', got {value!r}")
        try:
            low, high = int(parts[0]), int(parts[1])
        except ValueError:
            raise config_error(where, f"'{key}' as text must look like 'A..B', got {value!r}") from None
        if high < low:
            raise config_error(where, f"'{key}' range {value!r} is empty")
        return range(low, high + 1)
    if isinstance(value, dict):
        check_keys(f"{where} '{key}'", value, {"start", "stop"})
        if "start" not in value or "stop" not in value:
            raise config_error(where, f"'{key}' as a table needs 'start' and 'stop'")
        low = checked_number(where, key, value["start"], integer=True)
        high = checked_number(where, key, value["stop"], integer=True)
        if high < low:
            raise config_error(where, f"'{key}' range is empty")
        return range(low, high + 1)
    return [checked_number(where, key, v, integer=True) for v in as_list(value)]


#: a {start, stop, step} range of more lambdas than this stays lazy (a LambdaRange)
LAZY_LAMBDAS = 10_000
#: the finest lambda step (lambdas are kept to 12 decimals: finer steps would repeat values)
MIN_LAMBDA_STEP = 1e-11


def lambda_values(where: str, value: Any, lazy: bool = True) -> Sequence[float]:
    """A list of numbers in [0, 1], or {start, stop, step} (stop included)."""
    if isinstance(value, dict):
        check_keys(f"{where} 'lambdas'", value, {"start", "stop", "step"})
        try:
            start, stop, step = (float(value[k]) for k in ("start", "stop", "step"))
        except (KeyError, TypeError, ValueError):
            raise config_error(where, "'lambdas' as a table needs numbers 'start', 'stop' and 'step'") from None
        if not step > 0 or stop < start:
            raise config_error(where, "'lambdas' needs step > 0 and stop >= start")
        if not all(math.isfinite(v) for v in (start, stop, step)):
            raise config_error(where, "'lambdas' start, stop and step must be finite")
        if step < MIN_LAMBDA_STEP and stop > start:
            raise config_error(where, f"'lambdas' step must be at least {MIN_LAMBDA_STEP:g} (lambdas keep 12 decimals)")
        ratio = (stop - start) / step
        count = int(math.floor(ratio + 1e-9 * max(1.0, ratio))) + 1  # relative slack: stop stays in
        if count > LAZY_LAMBDAS:
            if not lazy:
                raise config_error(where, f"'lambdas' here may hold at most {LAZY_LAMBDAS} values, got {count}")
            values_range = LambdaRange(start, step, count)
            for v in (values_range[0], values_range[-1]):
                if not 0.0 <= v <= 1.0:
                    raise config_error(where, f"every lambda must lie in [0, 1], got {v}")
            return values_range
        values = [round(start + i * step, 12) for i in range(count)]
    else:
        values = [checked_number(where, "lambdas", v) for v in as_list(value)]
    if not values:
        raise config_error(where, "'lambdas' is empty: give at least one lambda in [0, 1] (or leave the key out)")
    for v in values:
        if not 0.0 <= v <= 1.0:
            raise config_error(where, f"every lambda must lie in [0, 1], got {v}")
    return tuple(dict.fromkeys(values))


def weight_pairs(where: str, value: Any) -> tuple[tuple[float, float], ...]:
    out = []
    pairs = as_list(value)
    if not pairs:
        raise config_error(where, "'weights' is empty: give at least one [a, b] pair (or leave the key out)")
    for pair in pairs:
        if not isinstance(pair, list) or len(pair) != 2:
            raise config_error(where, f"'weights' entries must be [a, b] pairs, got {pair!r}")
        a, b = (checked_number(where, "weights", v) for v in pair)
        try:
            check_weights(a, b, "'weights'")
        except UserError as exc:
            raise config_error(where, str(exc)) from None
        out.append((a, b))
    return tuple(dict.fromkeys(out))


def names_or_all(where: str, key: str, value: Any) -> tuple[str, ...] | None:
    if value == "*":
        return None
    names = as_list(value)
    if not names or not all(isinstance(n, str) and n for n in names):
        raise config_error(where, f"'{key}' must be \"*\" or a list of names, got {value!r}")
    return tuple(dict.fromkeys(names))


def string_list(where: str, key: str, value: Any) -> tuple[str, ...]:
    names = as_list(value)
    if not all(isinstance(n, str) for n in names):
        raise config_error(where, f"'{key}' must be a name or a list of names, got {value!r}")
    return tuple(names)


def route_list(where: str, value: Any) -> tuple[tuple[str, str | None], ...]:
    """["dp", "flow-strong/highs", ...]: a formulation alone (it needs no solver, or with every
    solver of the matrix) or formulation/solver."""
    out = []
    for item in as_list(value):
        if not isinstance(item, str) or not item or item.count("/") > 1:
            raise config_error(where, f'\'routes\' entries look like "dp" or "flow-strong/highs", got {item!r}')
        form, _, solver = item.partition("/")
        out.append((form, solver or None))
    return tuple(dict.fromkeys(out))
