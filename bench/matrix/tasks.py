"""What the runner sends a worker and what comes back: the matrix's typed, versioned task schema.

A task travels from the runner to a worker process through a JSON file (fork server, spawn) and,
on a Dask cluster, first as a pickle to the Dask worker; both ends may run different uavbench code.
Each task kind is a frozen dataclass; :meth:`Task.to_dict` writes it with its ``kind`` and schema
``version`` and :func:`task_from_dict` reads it back, refusing in one line a version or a field this
code does not know (so a mixed cluster fails loudly instead of running a cell half understood).

:class:`TaskOutcome` is how the isolated process ended (see :mod:`uavbench.matrix.isolation`); its
``payload`` is the worker's own JSON answer, whose shape depends on the task kind.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any, ClassVar

#: the schema version every task carries; raise it when a field changes meaning
TASK_VERSION = 1


class TaskSchemaError(ValueError):
    """A task this code cannot read: another schema version, an unknown kind or field."""


@dataclass(frozen=True)
class Limits:
    """The solver's own time limit, the grace after which the process is killed, the memory cap."""

    time_limit_s: float
    grace_s: float = 10.0
    memory_mb: int | None = 4096

    @property
    def hard_limit_s(self) -> float:
        return self.time_limit_s + self.grace_s

    def to_dict(self) -> dict[str, Any]:
        return {"time_limit_s": self.time_limit_s, "grace_s": self.grace_s, "memory_mb": self.memory_mb}


@dataclass(frozen=True)
class Launch:
    """How the isolation layer started the worker: set on the task just before it is written."""

    hard_limit_s: float
    memory_mb: int | None
    isolation: str  # "fork" or "spawn"
    parent_pid: int | None = None  # spawned workers watch their parent; forked ones the fork server


@dataclass(frozen=True, kw_only=True)
class Task:
    """Fields every task kind has."""

    kind: ClassVar[str] = "task"
    version: int = TASK_VERSION
    threads: int = 1
    #: test or user adapters known by name: "module:Class" or "/path/file.py:Class"
    extra_solvers: dict[str, str] = field(default_factory=dict)
    launch: Launch | None = None

    def with_launch(self, launch: Launch) -> Task:
        return dataclasses.replace(self, launch=launch)

    def to_dict(self) -> dict[str, Any]:
        """A JSON-able dict (tuples become lists) with the task's kind and schema version."""
        out: dict[str, Any] = {"kind": self.kind}
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if isinstance(value, Launch):
                value = dataclasses.asdict(value)
            elif isinstance(value, tuple):
                value = list(value)
            out[f.name] = value
        return out


@dataclass(frozen=True, kw_only=True)
class InstanceTask(Task):
    """A task about one instance, which travels as its file's JSON object."""

    instance: dict[str, Any]
    instance_hash: str
    instance_name: str = "instance"


@dataclass(frozen=True, kw_only=True)
class ProbeTask(Task):
    """Which solvers are installed, what each formulation is, which conic solvers SCA can use."""

    kind: ClassVar[str] = "probe"
    conic_solvers: tuple[str, ...] = ()


@dataclass(frozen=True, kw_only=True)
class PrepareTask(InstanceTask):
    """One instance's normalisation (if a lambda cell needs it) and which routes cannot take it."""

    kind: ClassVar[str] = "prepare"
    need_normalisation: bool = False
    normalisation_solver: str | None = None
    normalisation_method: str = "exact"
    time_limit_s: float | None = None
    #: formulation -> the solvers it is to be run with
    routes: dict[str, list[str]] = field(default_factory=dict)
    solvers: tuple[str, ...] = ()


@dataclass(frozen=True, kw_only=True)
class RefineRoute:
    """A refine cell's base route (formulation, its solver) and the conic solver of the SCA."""

    route: str
    route_solver: str | None
    solver: str

    def to_dict(self) -> dict[str, Any]:
        return {"route": self.route, "route_solver": self.route_solver, "solver": self.solver}


@dataclass(frozen=True, kw_only=True)
class CellTask(InstanceTask):
    """One solve (or one SCA refinement of a solved route)."""

    kind: ClassVar[str] = "cell"
    formulation: str
    solver: str
    lam: float | None = None
    weights_ab: tuple[float, float] | None = None
    normalisation: dict[str, Any] | None = None
    time_limit_s: float | None = None
    refine: RefineRoute | None = None

    def to_dict(self) -> dict[str, Any]:
        out = super().to_dict()
        out["refine"] = self.refine.to_dict() if self.refine is not None else None
        return out


@dataclass(frozen=True, kw_only=True)
class FrontTask(InstanceTask):
    """One Pareto front of one instance by one method."""

    kind: ClassVar[str] = "front"
    method: str
    route: str | None = None
    solver: str | None = None
    time_limit_s: float
    lambda_step: float = 0.01


TASK_KINDS: dict[str, type[Task]] = {k.kind: k for k in (ProbeTask, PrepareTask, CellTask, FrontTask)}
#: fields read back as tuples (JSON has only lists)
_TUPLES = ("conic_solvers", "solvers", "weights_ab")


def task_from_dict(data: dict[str, Any]) -> Task:
    """The typed task of :meth:`Task.to_dict`'s output; TaskSchemaError names what does not fit."""
    version = data.get("version")
    if version != TASK_VERSION:
        raise TaskSchemaError(
            f"matrix task of schema version {version!r}, but this uavbench reads version {TASK_VERSION}: "
            "the runner and this worker run different uavbench code"
        )
    kind = data.get("kind")
    cls = TASK_KINDS.get(str(kind))
    if cls is None:
        raise TaskSchemaError(f"unknown matrix task kind {kind!r}: choose from {', '.join(TASK_KINDS)}")
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - names - {"kind"})
    if unknown:
        raise TaskSchemaError(
            f"matrix task {kind!r} (schema version {version}) has unknown field(s): " + ", ".join(unknown)
        )
    kwargs = {k: v for k, v in data.items() if k != "kind"}
    for name in _TUPLES:
        if isinstance(kwargs.get(name), list):
            kwargs[name] = tuple(kwargs[name])
    if isinstance(kwargs.get("launch"), dict):
        kwargs["launch"] = Launch(**kwargs["launch"])
    if isinstance(kwargs.get("refine"), dict):
        kwargs["refine"] = RefineRoute(**kwargs["refine"])
    try:
        return cls(**kwargs)
    except TypeError as exc:  # a required field missing
        raise TaskSchemaError(f"matrix task {kind!r}: {exc}") from None


# --------------------------------------------------------------------------- outcome


@dataclass(frozen=True)
class TaskOutcome:
    """How one isolated task ended.

    ``outcome``: ``ok`` (the worker wrote its answer, which may itself say ``error`` or ``memory``),
    ``killed``, ``memory``, ``crashed`` or ``interrupted`` (see :mod:`uavbench.matrix.isolation`).
    ``payload``: the worker's JSON answer, or None. ``harness``: the executor itself failed (a
    cancelled or lost future), not the task."""

    outcome: str
    payload: dict[str, Any] | None = None
    exit_code: int | None = None
    signal: int | None = None
    wall_time_s: float = 0.0
    peak_rss_mb: float = 0.0
    log_tail: str = ""
    host: str = ""
    worker_pid: int | None = None
    isolation: str | None = None
    limits: dict[str, Any] | None = None
    harness: bool = False

    @classmethod
    def interrupted(cls) -> TaskOutcome:
        """A task the run's stop ended before it ran (or while it ran): never stored."""
        return cls("interrupted")

    @classmethod
    def harness_failure(cls, exc: BaseException, host: str = "") -> TaskOutcome:
        return cls("crashed", log_tail=f"{type(exc).__name__}: {exc}", host=host, harness=True)

    @property
    def answer(self) -> dict[str, Any]:
        """The worker's answer ({} if it wrote none)."""
        return self.payload or {}

    @property
    def answered_ok(self) -> bool:
        """The worker ran the task to its end and says so (``status`` ``ok``)."""
        return self.outcome == "ok" and self.answer.get("status") == "ok"
