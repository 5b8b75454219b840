"""The SCA loop over one pass: start, iterate the convex subproblem until the relative change of its
optimum is below ``tol``, check the answer independently."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from uavbench.formulations.refinement.conic import conic_solver_info
from uavbench.formulations.refinement.discretisation import Discretisation, resample_trajectory
from uavbench.formulations.refinement.errors import DiscretisationTooShort, RefinementError
from uavbench.formulations.refinement.initial import INITIALS, initial_fly_hover, initial_straight, initial_tuned
from uavbench.formulations.refinement.pass_model import SCHEMES, PassModel, get_model
from uavbench.formulations.refinement.physics import Rate, true_objective
from uavbench.instances.trajectory import (
    PassCheck,
    PassSpec,
    fly_hover_pass,
    verify_pass,
)


@dataclass(frozen=True)
class SCAOptions:
    scheme: str = "tight"  # "zeng" (the paper's slacks) or "tight" (see PassModel)
    tol: float = 1e-6
    max_iterations: int = 200
    loose_tol: float = 0.1  # the authors' MATLAB rule, only recorded
    #: "fly-hover": fly straight to the sensor at initial_speed, hover the rest, fly to the exit;
    #: "fly-hover-tuned": the fly-hover path (with or without a loop that fills the length cap) on N
    #: equal segments, the leg speed that minimises the pass objective, the hover on the segment
    #: nearest the sensor (:func:`initial_tuned`);
    #: "straight": the chord from entry to exit at initial_speed (the authors' script)
    initial: str = "fly-hover-tuned"
    initial_speed_mps: float = 18.0
    #: coarse-to-fine: first solve this many segments (same path-length cap), 0 = off
    coarse_segments: int = 0
    coarse_tol: float = 1e-4
    data_rtol: float = 1e-5  # checker's tolerance on the exact data integral

    def __post_init__(self) -> None:
        if not (0 < self.tol < 1):
            raise ValueError(f"tol must lie in (0, 1), got {self.tol}")
        if self.max_iterations < 1:
            raise ValueError("max_iterations must be >= 1")
        if self.initial not in INITIALS:
            raise ValueError(f"initial must be one of {', '.join(INITIALS)}, got {self.initial!r}")
        if self.scheme not in SCHEMES:
            raise ValueError(f"scheme must be one of {', '.join(SCHEMES)}, got {self.scheme!r}")
        if not self.initial_speed_mps > 0:
            raise ValueError("initial_speed_mps must be positive")


@dataclass
class SCAIteration:
    iteration: int
    stage: str  # "coarse" or "fine"
    subproblem_objective: float  # the subproblem's optimum (an upper bound on the true objective)
    true_objective: float  # exact objective of the new iterate
    relative_change: float | None
    compile_s: float
    solve_s: float
    status: str


@dataclass
class PassResult:
    solver: str
    status: str  # "converged" or "iteration_limit"
    discretisation: Discretisation
    waypoints: np.ndarray
    durations_s: np.ndarray
    objective: float
    energy_j: float
    time_s: float
    iterations: int
    wall_time_s: float
    compile_time_s: float
    solve_time_s: float
    check: PassCheck
    history: list[SCAIteration]
    initial: str
    initial_objective: float
    fly_hover: dict[str, float]
    loose_stop: dict[str, object] | None
    coarse: dict[str, object] | None = None
    sensor: int | None = None
    time_weight: float = 0.0
    energy_weight: float = 0.0
    extra: dict[str, Any] = field(default_factory=dict)

    def to_dict(self, include_history: bool = True) -> dict[str, object]:
        data: dict[str, object] = {
            "sensor": self.sensor,
            "solver": self.solver,
            "status": self.status,
            "discretisation": self.discretisation.to_dict(),
            "waypoints": self.waypoints.tolist(),
            "durations_s": self.durations_s.tolist(),
            "objective": self.objective,
            "energy_j": self.energy_j,
            "time_s": self.time_s,
            "weights": {"time": self.time_weight, "energy": self.energy_weight},
            "iterations": self.iterations,
            "wall_time_s": self.wall_time_s,
            "compile_time_s": self.compile_time_s,
            "solve_time_s": self.solve_time_s,
            "initial": self.initial,
            "initial_objective": self.initial_objective,
            "fly_hover": self.fly_hover,
            "loose_stop": self.loose_stop,
            "coarse": self.coarse,
            "check": self.check.to_dict(),
        }
        if include_history:
            data["history"] = [dict(h.__dict__) for h in self.history]
        return data


def _run_sca(
    model: PassModel,
    spec: PassSpec,
    full: np.ndarray,
    durations: np.ndarray,
    tol: float,
    max_iterations: int,
    loose_tol: float,
    scale: float,
    stage: str,
    history: list[SCAIteration],
) -> tuple[np.ndarray, np.ndarray, bool, dict[str, object] | None, float, float]:
    rate = Rate(spec)
    w = np.asarray(spec.sensor_xy)
    previous: float | None = None
    loose: dict[str, object] | None = None
    compile_total = solve_total = 0.0
    converged = False
    for k in range(1, max_iterations + 1):
        model.set_point(spec, rate, full, durations, scale)
        q_int, t_new, value, c_s, s_s, status = model.solve()
        compile_total += c_s
        solve_total += s_s
        full = np.vstack([full[:1], q_int + w, full[-1:]])
        durations = np.maximum(t_new, 0.0)
        value *= scale
        change = None if previous is None else abs(value - previous) / max(abs(value), 1e-300)
        history.append(
            SCAIteration(
                len(history) + 1, stage, value, true_objective(spec, full, durations), change, c_s, s_s, status
            )
        )
        if change is not None and loose is None and change < loose_tol:
            loose = {"iteration": k, "objective": history[-1].true_objective, "relative_change": change}
        previous = value
        if change is not None and change < tol:
            converged = True
            break
    return full, durations, converged, loose, compile_total, solve_total


def _start_point(
    spec: PassSpec, disc: Discretisation, opts: SCAOptions, details: dict[str, object]
) -> tuple[np.ndarray, np.ndarray]:
    """The initial trajectory ``opts.initial`` names (how the tuned one was chosen goes to ``details``)."""
    if opts.initial == "straight":
        return initial_straight(spec, disc, opts.initial_speed_mps)
    if opts.initial == "fly-hover-tuned":
        full, durations, how = initial_tuned(spec, disc)
        details.update(how)
        return full, durations
    return initial_fly_hover(spec, disc, opts.initial_speed_mps)


def _check_reach(spec: PassSpec, disc: Discretisation) -> None:
    chord = math.dist(spec.entry_xy, spec.exit_xy)
    if chord > disc.max_length_m:
        raise DiscretisationTooShort(
            f"{disc.segments} segments of at most {disc.delta_max_m:g} m cannot reach from the entry to the exit "
            f"({chord:.6g} m apart)"
        )


@dataclass
class _Stages:
    """What the stages of one pass's SCA have added up to."""

    history: list[SCAIteration] = field(default_factory=list)
    compile_s: float = 0.0
    solve_s: float = 0.0
    initial_details: dict[str, object] = field(default_factory=dict)


def _coarse_stage(
    spec: PassSpec, disc: Discretisation, opts: SCAOptions, solver: str, scale: float, cache: bool, stages: _Stages
) -> tuple[np.ndarray, np.ndarray, dict[str, object]]:
    """Coarse-to-fine: solve on ``opts.coarse_segments`` segments (same length cap), then resample
    onto the fine grid; the fine start and what the coarse stage did."""
    cdisc = Discretisation(opts.coarse_segments, disc.max_length_m / opts.coarse_segments)
    cmodel = get_model(cdisc, spec.params.rotor, spec.radius_m, spec.v_max_mps, solver, opts.scheme, cache)
    full, durations = _start_point(spec, cdisc, opts, stages.initial_details)
    t0 = time.perf_counter()
    full, durations, c_conv, _, c_c, c_s = _run_sca(
        cmodel, spec, full, durations, opts.coarse_tol, opts.max_iterations, 0.0, scale, "coarse", stages.history
    )
    stages.compile_s += c_c
    stages.solve_s += c_s
    coarse_info: dict[str, object] = {
        "discretisation": cdisc.to_dict(),
        "iterations": len(stages.history),
        "converged": c_conv,
        "tol": opts.coarse_tol,
        "objective": true_objective(spec, full, durations),
        "wall_time_s": time.perf_counter() - t0,
    }
    full, durations = resample_trajectory(full, durations, disc.segments)
    return full, durations, coarse_info


def refine_pass(
    spec: PassSpec,
    solver: str = "clarabel",
    disc: Discretisation | None = None,
    options: SCAOptions | None = None,
    *,
    fly_hover_speed_mps: float | None = None,
    fly_hover_power_w: float | None = None,
    cache: bool = True,
) -> PassResult:
    """Refine one pass by SCA and check the answer with :func:`verify_pass` (failure raises)."""
    start = time.perf_counter()
    opts = options or SCAOptions()
    disc = disc or Discretisation.paper(spec.radius_m)
    info = conic_solver_info(solver)
    if not info.available:
        raise RefinementError(f"conic solver {solver!r}: {info.reason}")
    _check_reach(spec, disc)
    fh_speed = fly_hover_speed_mps or opts.initial_speed_mps
    fh_time, fh_energy = fly_hover_pass(spec, fh_speed, fly_hover_power_w)
    fh_obj = spec.objective(fh_time, fh_energy)
    scale = fh_obj if fh_obj > 0 else 1.0
    stages = _Stages()
    coarse_info: dict[str, object] | None = None
    if opts.coarse_segments and opts.coarse_segments < disc.segments:
        full, durations, coarse_info = _coarse_stage(spec, disc, opts, info.cvxpy_name, scale, cache, stages)
        initial_name = f"coarse-to-fine ({opts.coarse_segments} segments from {opts.initial})"
    else:
        full, durations = _start_point(spec, disc, opts, stages.initial_details)
        initial_name = opts.initial
    initial_obj = true_objective(spec, full, durations)
    model = get_model(disc, spec.params.rotor, spec.radius_m, spec.v_max_mps, info.cvxpy_name, opts.scheme, cache)
    n_before = len(stages.history)
    full, durations, converged, loose, f_c, f_s = _run_sca(
        model, spec, full, durations, opts.tol, opts.max_iterations, opts.loose_tol, scale, "fine", stages.history
    )
    stages.compile_s += f_c
    stages.solve_s += f_s
    if loose is not None and coarse_info is not None:
        loose["iteration"] = int(loose["iteration"]) + n_before  # type: ignore[call-overload]
    check = verify_pass(spec, full, durations, data_rtol=opts.data_rtol, max_segment_m=disc.delta_max_m)
    wall = time.perf_counter() - start
    if not check.ok:
        raise RefinementError(f"{solver}: the refined pass fails the checker: {'; '.join(check.failures)}")
    return PassResult(
        solver=info.name,
        status="converged" if converged else "iteration_limit",
        discretisation=disc,
        waypoints=full,
        durations_s=durations,
        objective=check.objective,
        energy_j=check.energy_j,
        time_s=check.time_s,
        iterations=len(stages.history),
        wall_time_s=wall,
        compile_time_s=stages.compile_s,
        solve_time_s=stages.solve_s,
        check=check,
        history=stages.history,
        initial=initial_name,
        initial_objective=initial_obj,
        fly_hover={"speed_mps": fh_speed, "time_s": fh_time, "energy_j": fh_energy, "objective": fh_obj},
        loose_stop=loose,
        coarse=coarse_info,
        time_weight=spec.time_weight,
        energy_weight=spec.energy_weight,
        extra={"initial_details": stages.initial_details, "scheme": opts.scheme},
    )
