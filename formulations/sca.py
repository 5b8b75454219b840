"""Trajectory refinement of problem (P9) by path discretisation and successive convex approximation.

Section IV of the paper, after Zeng, Xu & Zhang (2019): once the visiting order is known, the pass
over each sensor is re-optimised so that the UAV collects while it flies through the coverage disc.

Discretisation. Waypoints q_0..q_N (q_0 the entry, q_N the exit, both fixed), N segments flown at
constant speed, durations T_m, lengths Delta_m <= min(delta_max, V_max T_m). The paper's choice is
M = 2 d_th / delta_max interior waypoints, i.e. N = M + 1 = 101 segments of at most 1 m, so a path
of at most 101 m; :class:`Discretisation` records N and delta_max with every result.

Segment energy (exact power (2) times T_m at speed Delta_m / T_m)::

    E_m = P0 (T_m + 3 Delta_m^2 / (U_tip^2 T_m)) + Pi z_m + 0.5 d0 rho s A Delta_m^3 / T_m^2

with z_m = T_m u(V), u(V) = (sqrt(1 + V^4/(4 v0^4)) - V^2/(2 v0^2))^{1/2}, so that
T_m^4 / z_m^2 = z_m^2 + Delta_m^2 / v0^2. Convex pieces common to both schemes (all second-order
cones): ``|q_{m+1} - q_m| <= Delta_m``; ``Delta_m^2 <= S_m T_m`` (S_m >= Delta_m^2 / T_m);
``S_m^2 <= Y_m Delta_m`` (so Y_m >= Delta_m^3 / T_m^2: the pair the authors' MATLAB meant, where
its two rotated_lorentz lines only forced Y_m >= Delta_m); every waypoint in the disc; the rate at
each segment's midpoint, ``|mid_m - w|^2 <= x_m`` (midpoint rule, second-order accurate; the checker
integrates exactly). R is convex and decreasing in x, so R(x^r) + R'(x^r)(x - x^r) is a lower bound.

The non-convex induced term and data constraint (see :class:`PassModel`):

* ``zeng`` (Zeng, Xu & Zhang; the authors' scheme): T^2 <= sigma z, sigma^2 <= L_m with L_m the
  tangent of z^2 + |dq|^2/v0^2 at the last iterate (one inner product 2 dq^r . dq per segment, where
  the MATLAB's outer product of two 1x2 rows made four constraints); data rho_m <= R^lin(x_m),
  a_m^2 <= T_m rho_m and the tangent sum 2 a^r a_m - (a^r)^2 >= D.
* ``tight`` (default, this suite's): the induced energy is exactly Pi T^2 / h(T, Delta) with h
  convex and 1-homogeneous, so its tangent plane at the last iterate bounds it from below globally;
  the data constraint uses T x <= (c T^2 + x^2/c)/2. Fewer variables, smaller curvature mismatch,
  fewer iterations, the same limit.

Both are inner approximations, tight to first order at the linearisation point, which is always
re-tightened from (q, T) alone: every iterate is feasible and the true objective never increases.
Every linearisation point is a cvxpy Parameter (DPP), so each iteration re-solves the compiled
problem without recompiling. Stopping: relative change of the subproblem optimum below ``tol``
(default 1e-6) or ``max_iterations``; where the authors' looser 10 % rule would have stopped is
recorded too.

Starting trajectories (:class:`SCAOptions`): ``straight`` (the authors' chord at 18 m/s, infeasible:
the first subproblem repairs it), ``fly-hover`` (the fly-hover protocol as a discretised trajectory)
and ``fly-hover-tuned`` (default: the fly-hover path on N equal segments, optionally with hexagon
laps at the sensor that fill the length cap, at the leg speed that minimises the pass objective).
Coarse-to-fine (solve a coarse grid with the same length cap first) is available but does not pay
here. One compiled problem serves every pass of a route (sensor at the origin; entry, exit, data and
weights are parameters).
"""

from __future__ import annotations

import contextlib
import math
import sys
import time
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import cache
from typing import Any

import cvxpy as cp
import numpy as np

from uavbench.instances.instance import PhysicalLayout
from uavbench.instances.physics import RotorcraftPower
from uavbench.instances.trajectory import (
    COVERAGE_RADIUS_M,
    MAX_SPEED_MPS,
    PassCheck,
    PassSpec,
    evaluate_refined_route,
    fly_hover_pass,
    pass_endpoints,
    snr_constant,
    trip_position_weights,
    verify_pass,
)

MBIT = 1e6  # internal unit of data (rates in Mbit/s keep the cones well scaled)


class RefinementError(RuntimeError):
    """A refinement that failed: the solver gave up, or the result does not pass the checker."""


class DiscretisationTooShort(RefinementError):
    """The grid's length cap N * delta_max cannot even reach from the entry to the exit."""


# --------------------------------------------------------------------------- conic solvers

#: user-facing name -> cvxpy solver name
CONIC_SOLVERS: dict[str, str] = {
    "clarabel": "CLARABEL",
    "ecos": "ECOS",
    "scs": "SCS",
    "mosek": "MOSEK",
    "gurobi": "GUROBI",
    "osqp": "OSQP",
}

#: accuracy settings per solver (SCS's defaults of 1e-4 are far too loose for a 1e-6 stopping rule)
SOLVER_OPTIONS: dict[str, dict[str, Any]] = {
    "CLARABEL": {},
    "ECOS": {"max_iters": 500},
    "SCS": {"eps_abs": 1e-9, "eps_rel": 1e-9, "max_iters": 200_000},
    "MOSEK": {},
    "GUROBI": {"BarConvTol": 1e-10, "BarQCPConvTol": 1e-10},
}


@dataclass(frozen=True)
class ConicSolverInfo:
    name: str
    cvxpy_name: str
    installed: bool
    applicable: bool  # takes second-order cones
    available: bool  # installed, applicable and (where that matters) licensed
    reason: str = ""

    def to_dict(self) -> dict[str, object]:
        return dict(self.__dict__)


def _takes_soc(cvxpy_name: str) -> tuple[bool, str]:
    """From cvxpy's own solver interfaces: does this solver accept SOC constraints?"""
    from cvxpy.constraints import SOC
    from cvxpy.reductions.solvers.defines import SOLVER_MAP_CONIC, SOLVER_MAP_QP

    if cvxpy_name in SOLVER_MAP_CONIC:
        if SOC in SOLVER_MAP_CONIC[cvxpy_name].SUPPORTED_CONSTRAINTS:
            return True, ""
        return False, f"{cvxpy_name} takes no second-order cones"
    if cvxpy_name in SOLVER_MAP_QP:
        return False, f"{cvxpy_name} is an LP/QP solver: it takes no second-order cones, which every SCA subproblem has"
    return False, f"{cvxpy_name} is not a cvxpy solver"


@cache
def _licence_probe(cvxpy_name: str) -> str:
    """Solve an SOC problem of the size of an SCA subproblem (3000 variables, beyond size-limited
    licences); '' if it works, else why not."""
    x = cp.Variable(3000)
    prob = cp.Problem(cp.Minimize(cp.sum(x)), [cp.SOC(cp.Constant(1.0), x)])
    try:
        # licence banners go to stderr, never into a --json stdout
        with warnings.catch_warnings(), contextlib.redirect_stdout(sys.stderr):
            warnings.simplefilter("ignore")
            prob.solve(solver=cvxpy_name)
    except Exception as exc:  # licence and import failures surface here
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        return (
            f"{cvxpy_name} is installed but cannot solve a 3000-variable cone problem "
            f"({first}; a size-limited licence?)"
        )
    if prob.status not in ("optimal", "optimal_inaccurate"):
        return f"{cvxpy_name} probe ended {prob.status}"
    return ""


def conic_solver_info(name: str) -> ConicSolverInfo:
    key = name.strip().lower()
    if key not in CONIC_SOLVERS:
        raise KeyError(f"unknown conic solver {name!r}: choose one of {', '.join(CONIC_SOLVERS)}")
    cv = CONIC_SOLVERS[key]
    installed = cv in cp.installed_solvers()
    applicable, reason = _takes_soc(cv)
    if not applicable:
        return ConicSolverInfo(key, cv, installed, False, False, f"not applicable: {reason}")
    if not installed:
        return ConicSolverInfo(key, cv, False, True, False, f"{cv} is not installed")
    if cv in ("MOSEK", "GUROBI"):
        why = _licence_probe(cv)
        if why:
            return ConicSolverInfo(key, cv, True, True, False, why)
    return ConicSolverInfo(key, cv, True, True, True, "")


def conic_solver_table() -> list[ConicSolverInfo]:
    return [conic_solver_info(n) for n in CONIC_SOLVERS]


# --------------------------------------------------------------------------- options and results


@dataclass(frozen=True)
class Discretisation:
    """N segments of at most delta_max metres (the path is at most N * delta_max long)."""

    segments: int
    delta_max_m: float

    def __post_init__(self) -> None:
        if self.segments < 2:
            raise ValueError(f"a pass needs at least 2 segments, got {self.segments}")
        if not self.delta_max_m > 0:
            raise ValueError(f"delta_max must be positive, got {self.delta_max_m}")

    @classmethod
    def paper(cls, radius_m: float = COVERAGE_RADIUS_M, delta_max_m: float = 1.0) -> Discretisation:
        """M = 2 d_th / delta_max interior waypoints, N = M + 1 segments."""
        return cls(int(round(2 * radius_m / delta_max_m)) + 1, delta_max_m)

    @property
    def max_length_m(self) -> float:
        return self.segments * self.delta_max_m

    def to_dict(self) -> dict[str, object]:
        return {
            "segments": self.segments,
            "interior_waypoints": self.segments - 1,
            "delta_max_m": self.delta_max_m,
            "max_path_length_m": self.max_length_m,
            "rate_rule": "midpoint",
        }


INITIALS = ("fly-hover-tuned", "fly-hover", "straight")
SCHEMES = ("zeng", "tight")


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


# --------------------------------------------------------------------------- the convex subproblem


class PassModel:
    """The DPP-parametrised convex subproblem for one discretisation, one UAV and one scheme.

    The sensor sits at the origin; the entry and exit points, the data size, the two weights and all
    linearisation points are Parameters, so one compiled problem serves every iteration of every
    pass with the same discretisation, radius, V_max, rotor and solver.

    Schemes (both are inner approximations, tight to first order at the linearisation point):

    * ``zeng`` -- Zeng, Xu & Zhang's slacks as in the authors' MATLAB, with its two slips fixed:
      induced term Pi z_m with T^2 <= sigma z, sigma^2 <= 2 z^r z - (z^r)^2 + (2 dq^r.dq - |dq^r|^2)/v0^2;
      data a_m^2 <= T_m rho_m, rho_m <= R(x^r) + R'(x^r)(x_m - x^r), sum 2 a^r a_m - (a^r)^2 >= D.
    * ``tight`` -- fewer variables and smaller curvature mismatch: the induced energy of a segment is
      exactly Pi T^2 / h(T, Delta) with h(T, Delta) = T phi(Delta/T), phi(V) = 1/u(V) convex, so h is
      convex and 1-homogeneous and its tangent plane h^r(T, l) = alpha T + beta l (through the origin)
      is a global lower bound; with l = e^r . dq <= |dq| this gives Pi zeta_m, T^2 <= zeta h^r.
      Data: T x <= (c T^2 + x^2 / c) / 2 (c = x^r / T^r) turns sum T_m (R(x^r) + R'(x^r)(x_m - x^r))
      >= D into one second-order cone.
    """

    def __init__(
        self,
        disc: Discretisation,
        rotor: RotorcraftPower,
        radius_m: float,
        v_max_mps: float,
        solver: str,
        scheme: str = "tight",
    ) -> None:
        if scheme not in SCHEMES:
            raise ValueError(f"unknown SCA scheme {scheme!r}: choose one of {', '.join(SCHEMES)}")
        self.disc = disc
        self.rotor = rotor
        self.radius_m = radius_m
        self.v_max_mps = v_max_mps
        self.solver = solver
        self.scheme = scheme
        self.solver_opts = dict(SOLVER_OPTIONS.get(solver, {}))
        t0 = time.perf_counter()
        self._build()
        self.build_s = time.perf_counter() - t0
        self.compiled = False

    # -- construction

    def _build(self) -> None:
        n = self.disc.segments
        r = self.rotor
        self.entry = cp.Parameter(2, name="entry")
        self.exit = cp.Parameter(2, name="exit")
        self.q = cp.Variable((n - 1, 2), name="q")
        # the endpoints are variables fixed to the parameters, so that dq stays parameter-free and
        # products such as dq_ref . dq stay DPP
        ends = cp.Variable((2, 2), name="ends")
        full = cp.vstack([ends[0:1, :], self.q, ends[1:2, :]])
        dq = full[1:, :] - full[:-1, :]
        mid = (0.5 / self.radius_m) * (full[1:, :] + full[:-1, :])  # in units of the radius
        self.T = cp.Variable(n, nonneg=True, name="T")
        delta = cp.Variable(n, nonneg=True, name="Delta")
        s_var = cp.Variable(n, nonneg=True, name="S")
        y_var = cp.Variable(n, nonneg=True, name="Y")
        x_var = cp.Variable(n, nonneg=True, name="x")  # |mid - w|^2 / radius^2
        self.w_time = cp.Parameter(nonneg=True, name="w_time")
        self.w_energy = cp.Parameter(nonneg=True, name="w_energy")
        self.r0 = cp.Parameter(n, name="rate_const")  # R(x^r) - R'(x^r) x^r, Mbit/s
        cons = [
            ends[0, :] == self.entry,
            ends[1, :] == self.exit,
            cp.SOC(delta, dq, axis=1),
            delta <= self.disc.delta_max_m,
            delta <= self.v_max_mps * self.T,
            cp.SOC(self.radius_m * np.ones(n - 1), self.q, axis=1),
            _rotated(delta, s_var, self.T),  # S >= Delta^2 / T
            _rotated(s_var, y_var, delta),  # Y >= S^2 / Delta >= Delta^3 / T^2
            cp.SOC(x_var + 1, cp.vstack([2 * mid[:, 0], 2 * mid[:, 1], x_var - 1]), axis=0),
        ]
        if self.scheme == "zeng":
            induced, more = self._zeng(n, dq, x_var)
        else:
            induced, more = self._tight(n, dq, x_var)
        cons += more
        blade = r.blade_profile_w
        energy = (
            blade * cp.sum(self.T)
            + (3 * blade / r.tip_speed_mps**2) * cp.sum(s_var)
            + r.induced_w * cp.sum(induced)
            + 0.5 * r.fuselage_drag_ratio * r.air_density * r.rotor_solidity * r.rotor_disc_area_m2 * cp.sum(y_var)
        )
        self.problem = cp.Problem(cp.Minimize(self.w_time * cp.sum(self.T) + self.w_energy * energy), cons)
        if not self.problem.is_dcp(dpp=True):  # type: ignore[call-arg]
            raise RefinementError("internal: the SCA subproblem is not DPP")

    def _zeng(self, n: int, dq: cp.Expression, x_var: cp.Variable) -> tuple[cp.Variable, list[cp.Constraint]]:
        v0 = self.rotor.mean_induced_velocity_mps
        z = cp.Variable(n, nonneg=True, name="z")
        sig = cp.Variable(n, nonneg=True, name="sigma")
        rho = cp.Variable(n, nonneg=True, name="rho")
        a = cp.Variable(n, nonneg=True, name="a")
        self.zr = cp.Parameter(n, nonneg=True, name="z_ref")
        self.dqr = cp.Parameter((n, 2), name="dq_ref")
        self.cl = cp.Parameter(n, name="L_const")
        self.r1 = cp.Parameter(n, nonneg=True, name="rate_slope")
        self.ar = cp.Parameter(n, nonneg=True, name="a_ref")
        self.ca = cp.Parameter(name="data_const")
        # one inner product dq_ref . dq per segment (the MATLAB's outer product made four rows)
        lin = 2 * cp.multiply(self.zr, z) + (2.0 / v0**2) * cp.sum(cp.multiply(self.dqr, dq), axis=1) + self.cl
        cons = [
            _rotated(self.T, sig, z),  # T^2 <= sigma z
            _rotated(sig, lin, np.ones(n)),  # sigma^2 <= L
            rho <= self.r0 - cp.multiply(self.r1, x_var),
            _rotated(a, self.T, rho),  # a^2 <= T rho
            2 * (self.ar @ a) >= self.ca,
        ]
        return z, cons

    def _tight(self, n: int, dq: cp.Expression, x_var: cp.Variable) -> tuple[cp.Variable, list[cp.Constraint]]:
        zeta = cp.Variable(n, nonneg=True, name="zeta")
        self.alpha = cp.Parameter(n, nonneg=True, name="h_T")
        self.bvec = cp.Parameter((n, 2), name="h_dq")  # beta_m * unit direction of dq^r_m
        self.ga = cp.Parameter(n, nonneg=True, name="data_T")
        self.gb = cp.Parameter(n, nonneg=True, name="data_x")
        self.dmbit = cp.Parameter(nonneg=True, name="data_mbit")
        h_lin = cp.multiply(self.alpha, self.T) + cp.sum(cp.multiply(self.bvec, dq), axis=1)
        cons = [
            _rotated(self.T, zeta, h_lin),  # zeta >= T^2 / h^r >= T^2 / h = induced energy / Pi
            cp.sum_squares(cp.multiply(self.ga, self.T)) + cp.sum_squares(cp.multiply(self.gb, x_var))
            <= self.r0 @ self.T - self.dmbit,
        ]
        return zeta, cons

    # -- linearisation

    def set_point(self, spec: PassSpec, rate: _Rate, full: np.ndarray, durations: np.ndarray, scale: float) -> None:
        """Linearise around (full, durations), every slack at its tight value."""
        w = np.asarray(spec.sensor_xy)
        v0 = self.rotor.mean_induced_velocity_mps
        dq = np.diff(full, axis=0)
        lengths = np.linalg.norm(dq, axis=1)
        t = np.maximum(durations, 1e-9)
        x = np.sum((0.5 * (full[1:] + full[:-1]) - w) ** 2, axis=1)
        slope = -rate.slope(x)  # > 0, per m^2
        value = rate.value(x)
        self.entry.value = full[0] - w
        self.exit.value = full[-1] - w
        self.r0.value = value + slope * x
        self.w_time.value = spec.time_weight / scale
        self.w_energy.value = spec.energy_weight / scale
        r2 = self.radius_m**2
        if self.scheme == "zeng":
            z = t * _induced_factor(lengths / t, v0)
            a = np.sqrt(t * value)
            self.zr.value = z
            self.dqr.value = dq
            self.cl.value = -(z**2) - np.sum(dq**2, axis=1) / v0**2
            self.r1.value = slope * r2
            self.ar.value = a
            self.ca.value = spec.data_bits / MBIT + float(np.sum(a**2))
            return
        speed = lengths / t
        phi, dphi = _phi(speed, v0)
        self.alpha.value = np.maximum(phi - speed * dphi, 0.0)
        unit = np.where(lengths[:, None] > 0, dq / np.where(lengths > 0, lengths, 1.0)[:, None], 0.0)
        self.bvec.value = dphi[:, None] * unit
        xs = x / r2
        c = np.maximum(xs, 1e-10) / t  # AM-GM weight, tight at (T^r, x^r)
        k = slope * r2  # slope per unit of x/radius^2
        self.ga.value = np.sqrt(0.5 * k * c)
        self.gb.value = np.sqrt(0.5 * k / c)
        self.dmbit.value = spec.data_bits / MBIT

    # -- solving

    def solve(self) -> tuple[np.ndarray, np.ndarray, float, float, float, str]:
        """Solve at the current parameters: (interior waypoints, durations, value, compile s, solve s, status)."""
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            try:
                self.problem.solve(solver=self.solver, **self.solver_opts)
            except cp.error.SolverError as exc:
                raise RefinementError(f"{self.solver} failed on an SCA subproblem: {exc}") from None
        compile_s = float(self.problem.compilation_time or 0.0)
        solve_s = float(self.problem._solve_time or 0.0)
        if not self.compiled:
            compile_s += self.build_s
            self.compiled = True
        status = self.problem.status
        if status not in ("optimal", "optimal_inaccurate") or self.q.value is None:
            raise RefinementError(f"{self.solver} ended '{status}' on an SCA subproblem")
        return np.array(self.q.value), np.array(self.T.value), float(self.problem.value), compile_s, solve_s, status


def _rotated(u: cp.Expression, v: cp.Expression, w: cp.Expression | np.ndarray) -> cp.Constraint:
    """u^2 <= v w (v, w >= 0), elementwise, as one vectorised second-order cone."""
    return cp.SOC(v + w, cp.vstack([2 * u, v - w]), axis=0)


# --------------------------------------------------------------------------- pass physics used by the SCA


def _induced_factor(speed: np.ndarray, v0: float) -> np.ndarray:
    """u(V) = (sqrt(1 + V^4/(4 v0^4)) - V^2/(2 v0^2))^{1/2}, in a cancellation-free form."""
    r = speed**2 / (2 * v0**2)
    return np.sqrt(1.0 / (np.sqrt(1.0 + r * r) + r))


def _phi(speed: np.ndarray, v0: float) -> tuple[np.ndarray, np.ndarray]:
    """phi(V) = 1 / u(V) = (sqrt(1 + r^2) + r)^{1/2}, r = V^2 / (2 v0^2), and its derivative.

    phi is convex (its inverse V = v0 (phi^2 - phi^-2)^{1/2} is concave for phi >= 1)."""
    r = speed**2 / (2 * v0**2)
    root = np.sqrt(1.0 + r * r)
    phi = np.sqrt(root + r)
    dphi = (r / root + 1.0) / (2 * phi) * (speed / v0**2)
    return phi, dphi


def _segment_energy(rotor: RotorcraftPower, lengths: np.ndarray, durations: np.ndarray) -> np.ndarray:
    t = np.maximum(durations, 1e-300)
    v = lengths / t
    c = 0.5 * rotor.fuselage_drag_ratio * rotor.air_density * rotor.rotor_solidity * rotor.rotor_disc_area_m2
    return t * (
        rotor.blade_profile_w * (1 + 3 * v**2 / rotor.tip_speed_mps**2)
        + rotor.induced_w * _induced_factor(v, rotor.mean_induced_velocity_mps)
        + c * v**3
    )


class _Rate:
    """R(x) in Mbit/s of the squared horizontal distance x, and its derivative."""

    def __init__(self, spec: PassSpec) -> None:
        p = spec.params
        self.b = p.bandwidth_hz / MBIT
        self.h2 = p.altitude_m**2
        self.gamma = snr_constant(p)

    def value(self, x: np.ndarray) -> np.ndarray:
        return self.b * np.log2(1.0 + self.gamma / (self.h2 + x))

    def slope(self, x: np.ndarray) -> np.ndarray:  # dR/dx < 0
        return -self.b / math.log(2.0) * self.gamma / ((self.h2 + x) * (self.h2 + x + self.gamma))


def _true_objective(spec: PassSpec, full: np.ndarray, durations: np.ndarray) -> float:
    lengths = np.linalg.norm(np.diff(full, axis=0), axis=1)
    energy = float(np.sum(_segment_energy(spec.params.rotor, lengths, durations)))
    return spec.objective(float(np.sum(durations)), energy)


# --------------------------------------------------------------------------- initial trajectories


def _polyline_resample(points: np.ndarray, segments: int) -> np.ndarray:
    """segments + 1 points equally spaced by arc length along a polyline."""
    seg = np.linalg.norm(np.diff(points, axis=0), axis=1)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    if cum[-1] == 0:
        return np.repeat(points[:1], segments + 1, axis=0)
    target = np.linspace(0.0, cum[-1], segments + 1)
    keep = np.concatenate([[True], seg > 0])
    xs, pts = cum[keep], points[keep]
    return np.column_stack([np.interp(target, xs, pts[:, 0]), np.interp(target, xs, pts[:, 1])])


def initial_straight(spec: PassSpec, disc: Discretisation, speed: float) -> tuple[np.ndarray, np.ndarray]:
    """The authors' start: the chord entry -> exit, equally spaced, flown at ``speed``."""
    e, x = np.asarray(spec.entry_xy), np.asarray(spec.exit_xy)
    full = e + np.linspace(0.0, 1.0, disc.segments + 1)[:, None] * (x - e)
    lengths = np.linalg.norm(np.diff(full, axis=0), axis=1)
    durations = np.maximum(lengths / speed, 1e-3)
    return full, durations


def initial_fly_hover(spec: PassSpec, disc: Discretisation, speed: float) -> tuple[np.ndarray, np.ndarray]:
    """Fly-hover as a discretised trajectory: entry -> sensor at ``speed`` on segments of at most
    delta_max, zero-length hover segments at the sensor for whatever data is still missing, then
    sensor -> exit. It is feasible whenever both legs fit (at most d_th each)."""
    e, w, x = (np.asarray(p, dtype=float) for p in (spec.entry_xy, spec.sensor_xy, spec.exit_xy))
    d_in, d_out = float(np.linalg.norm(w - e)), float(np.linalg.norm(x - w))
    n_in = max(1, math.ceil(d_in / disc.delta_max_m - 1e-9))
    n_out = max(1, math.ceil(d_out / disc.delta_max_m - 1e-9))
    n_hover = disc.segments - n_in - n_out
    if n_hover < 1:  # legs too long for the grid: fall back to the chord
        return initial_straight(spec, disc, speed)
    leg_in = e + np.linspace(0.0, 1.0, n_in + 1)[:, None] * (w - e)
    leg_out = w + np.linspace(0.0, 1.0, n_out + 1)[:, None] * (x - w)
    full = np.vstack([leg_in, np.repeat(w[None, :], n_hover, axis=0), leg_out[1:]])
    lengths = np.linalg.norm(np.diff(full, axis=0), axis=1)
    durations = lengths / speed
    rate = _Rate(spec)
    mid = 0.5 * (full[1:] + full[:-1]) - w
    flown = float(np.sum(durations * rate.value(np.sum(mid**2, axis=1)))) * MBIT
    hover_s = max(spec.data_bits - flown, 0.0) / (float(rate.value(np.array(0.0))) * MBIT)
    hover = lengths == 0
    durations[hover] = max(hover_s, 1e-3) / int(hover.sum())
    return full, durations


def _v_polyline(spec: PassSpec, disc: Discretisation, loop: bool) -> np.ndarray | None:
    """entry -> sensor -> exit; with ``loop``, laps of a small regular hexagon through the sensor
    (side between delta_max / 2 and delta_max) are inserted at the sensor so that the path uses the whole length cap
    N delta_max: a longer path lets the UAV fly nearer its most economical speed, and staying next
    to the sensor keeps the rate at its maximum. None when the path would not fit the cap."""
    e, w, x = (np.asarray(p, dtype=float) for p in (spec.entry_xy, spec.sensor_xy, spec.exit_xy))
    length = float(np.linalg.norm(w - e) + np.linalg.norm(x - w))
    cap = disc.max_length_m * (1 - 1e-6)
    if length > cap:
        return None
    if not loop:
        return np.vstack([e, w, x])
    extra = cap - length
    if extra < 6 * disc.delta_max_m:  # not one lap of sides >= delta_max / 2: the SCA grows the rest
        return None
    edges = 6 * math.ceil(extra / (6 * disc.delta_max_m))
    side = extra / edges  # in [delta_max / 2, delta_max]
    if side > spec.radius_m / 2:
        return None
    heading = w - e if np.linalg.norm(w - e) > 0 else x - w
    if np.linalg.norm(heading) == 0:
        heading = np.array([1.0, 0.0])
    heading = heading / np.linalg.norm(heading)
    angles = np.arange(1, edges + 1) * (math.pi / 3)
    # a hexagon of side `side` starting and ending at w, first edge along the heading
    steps = side * np.column_stack([np.cos(angles - math.pi / 3), np.sin(angles - math.pi / 3)])
    rot = np.array([[heading[0], -heading[1]], [heading[1], heading[0]]])
    ring = w + np.cumsum(steps @ rot.T, axis=0)
    return np.vstack([e, w, ring, x])


def initial_v_path(
    spec: PassSpec, disc: Discretisation, speed: float, loop: bool = False
) -> tuple[np.ndarray, np.ndarray]:
    """The fly-hover path entry -> sensor -> exit (optionally with a loop at the sensor, see
    :func:`_v_polyline`) resampled onto N equal segments, so that no segment has zero length (the
    linearisations could not grow it: P'(0) = 0), flown at ``speed``, with the time still needed for
    the data spent on the segment nearest the sensor."""
    poly = _v_polyline(spec, disc, loop)
    if poly is None:
        return initial_straight(spec, disc, speed)
    w = np.asarray(spec.sensor_xy, dtype=float)
    full = _polyline_resample(poly, disc.segments)
    lengths = np.linalg.norm(np.diff(full, axis=0), axis=1)
    durations = np.maximum(lengths / speed, 1e-6)
    rate = _Rate(spec)
    x2 = np.sum((0.5 * (full[1:] + full[:-1]) - w) ** 2, axis=1)
    r = rate.value(x2) * MBIT
    missing = spec.data_bits - float(np.sum(durations * r))
    near = int(np.argmin(x2))
    if missing > 0:
        durations[near] += missing / r[near]
    return full, durations


def initial_tuned(spec: PassSpec, disc: Discretisation) -> tuple[np.ndarray, np.ndarray, dict[str, object]]:
    """The better of the V path and the V path with a loop, each at the leg speed that minimises
    the true pass objective (a scalar search over the speed)."""
    from scipy.optimize import minimize_scalar

    best: tuple[float, np.ndarray, np.ndarray, dict[str, object]] | None = None
    for loop in (False, True):
        if _v_polyline(spec, disc, loop) is None:
            continue

        def cost(v: float, loop: bool = loop) -> float:
            full, durations = initial_v_path(spec, disc, v, loop)
            return _true_objective(spec, full, durations)

        found = minimize_scalar(cost, bounds=(0.5, spec.v_max_mps), method="bounded", options={"xatol": 1e-3})
        if best is None or found.fun < best[0]:
            full, durations = initial_v_path(spec, disc, float(found.x), loop)
            best = (float(found.fun), full, durations, {"loop": loop, "leg_speed_mps": float(found.x)})
    if best is None:
        full, durations = initial_straight(spec, disc, MAX_SPEED_MPS / 2)
        return full, durations, {"loop": False, "leg_speed_mps": None, "fallback": "straight"}
    return best[1], best[2], best[3]


def resample_trajectory(full: np.ndarray, durations: np.ndarray, segments: int) -> tuple[np.ndarray, np.ndarray]:
    """The same motion on ``segments`` segments of equal length: positions by arc length, durations
    from the time at which the original trajectory reaches each arc length (hover time on a
    zero-length segment is given to the new segment that contains its position)."""
    seg = np.linalg.norm(np.diff(full, axis=0), axis=1)
    cum_s = np.concatenate([[0.0], np.cumsum(seg)])
    new_full = _polyline_resample(full, segments)
    if cum_s[-1] == 0:
        return new_full, np.full(segments, float(np.sum(durations)) / segments)
    target = np.linspace(0.0, cum_s[-1], segments + 1)
    t_cum = np.zeros(segments + 1)
    # time at which arc length s is reached, counting the hovers before s
    start_t = np.concatenate([[0.0], np.cumsum(durations)])
    for j, s in enumerate(target):
        if j == 0:
            continue
        if j == segments:
            t_cum[j] = start_t[-1]
            continue
        m = int(np.searchsorted(cum_s, s, side="right") - 1)
        m = min(max(m, 0), len(seg) - 1)
        while m < len(seg) - 1 and seg[m] == 0:
            m += 1
        frac = 0.0 if seg[m] == 0 else (s - cum_s[m]) / seg[m]
        t_cum[j] = start_t[m] + min(max(frac, 0.0), 1.0) * durations[m]
    return new_full, np.maximum(np.diff(t_cum), 1e-6)


# --------------------------------------------------------------------------- the SCA loop

_MODEL_CACHE: dict[tuple[object, ...], PassModel] = {}


def get_model(
    disc: Discretisation,
    rotor: RotorcraftPower,
    radius_m: float,
    v_max_mps: float,
    solver: str,
    scheme: str = "tight",
    cache: bool = True,
) -> PassModel:
    """The compiled subproblem for this configuration (cached: compiled once per process)."""
    key = (disc, rotor, radius_m, v_max_mps, solver, scheme)
    if cache and key in _MODEL_CACHE:
        return _MODEL_CACHE[key]
    model = PassModel(disc, rotor, radius_m, v_max_mps, solver, scheme)
    if cache:
        _MODEL_CACHE[key] = model
    return model


def clear_model_cache() -> None:
    _MODEL_CACHE.clear()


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
    rate = _Rate(spec)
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
                len(history) + 1, stage, value, _true_objective(spec, full, durations), change, c_s, s_s, status
            )
        )
        if change is not None and loose is None and change < loose_tol:
            loose = {"iteration": k, "objective": history[-1].true_objective, "relative_change": change}
        previous = value
        if change is not None and change < tol:
            converged = True
            break
    return full, durations, converged, loose, compile_total, solve_total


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
    chord = math.dist(spec.entry_xy, spec.exit_xy)
    if chord > disc.max_length_m:
        raise DiscretisationTooShort(
            f"{disc.segments} segments of at most {disc.delta_max_m:g} m cannot reach from the entry to the exit "
            f"({chord:.6g} m apart)"
        )
    fh_speed = fly_hover_speed_mps or opts.initial_speed_mps
    fh_time, fh_energy = fly_hover_pass(spec, fh_speed, fly_hover_power_w)
    fh_obj = spec.objective(fh_time, fh_energy)
    scale = fh_obj if fh_obj > 0 else 1.0
    history: list[SCAIteration] = []
    coarse_info: dict[str, object] | None = None
    compile_total = solve_total = 0.0

    initial_details: dict[str, object] = {}

    def start_point(d: Discretisation) -> tuple[np.ndarray, np.ndarray]:
        if opts.initial == "straight":
            return initial_straight(spec, d, opts.initial_speed_mps)
        if opts.initial == "fly-hover-tuned":
            full, durations, how = initial_tuned(spec, d)
            initial_details.update(how)
            return full, durations
        return initial_fly_hover(spec, d, opts.initial_speed_mps)

    if opts.coarse_segments and opts.coarse_segments < disc.segments:
        cdisc = Discretisation(opts.coarse_segments, disc.max_length_m / opts.coarse_segments)
        cmodel = get_model(cdisc, spec.params.rotor, spec.radius_m, spec.v_max_mps, info.cvxpy_name, opts.scheme, cache)
        full, durations = start_point(cdisc)
        t0 = time.perf_counter()
        full, durations, c_conv, _, c_c, c_s = _run_sca(
            cmodel, spec, full, durations, opts.coarse_tol, opts.max_iterations, 0.0, scale, "coarse", history
        )
        compile_total += c_c
        solve_total += c_s
        coarse_info = {
            "discretisation": cdisc.to_dict(),
            "iterations": len(history),
            "converged": c_conv,
            "tol": opts.coarse_tol,
            "objective": _true_objective(spec, full, durations),
            "wall_time_s": time.perf_counter() - t0,
        }
        full, durations = resample_trajectory(full, durations, disc.segments)
        initial_obj = _true_objective(spec, full, durations)
        initial_name = f"coarse-to-fine ({opts.coarse_segments} segments from {opts.initial})"
    else:
        full, durations = start_point(disc)
        initial_obj = _true_objective(spec, full, durations)
        initial_name = opts.initial
    model = get_model(disc, spec.params.rotor, spec.radius_m, spec.v_max_mps, info.cvxpy_name, opts.scheme, cache)
    n_before = len(history)
    full, durations, converged, loose, f_c, f_s = _run_sca(
        model, spec, full, durations, opts.tol, opts.max_iterations, opts.loose_tol, scale, "fine", history
    )
    compile_total += f_c
    solve_total += f_s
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
        iterations=len(history),
        wall_time_s=wall,
        compile_time_s=compile_total,
        solve_time_s=solve_total,
        check=check,
        history=history,
        initial=initial_name,
        initial_objective=initial_obj,
        fly_hover={"speed_mps": fh_speed, "time_s": fh_time, "energy_j": fh_energy, "objective": fh_obj},
        loose_stop=loose,
        coarse=coarse_info,
        time_weight=spec.time_weight,
        energy_weight=spec.energy_weight,
        extra={"initial_details": initial_details, "scheme": opts.scheme},
    )


# --------------------------------------------------------------------------- routes


@dataclass
class RouteRefinement:
    trips: list[list[int]]
    passes: list[PassResult]
    energy_before_j: float
    avg_aoi_before_s: float
    energy_after_j: float
    avg_aoi_after_s: float
    objective_before: float | None
    objective_after: float | None
    wall_time_s: float
    compile_time_s: float
    solve_time_s: float
    radius_m: float
    v_max_mps: float
    extra: dict[str, Any] = field(default_factory=dict)

    def to_dict(self, include_history: bool = False) -> dict[str, object]:
        return {
            "trips": self.trips,
            "passes": [p.to_dict(include_history) for p in self.passes],
            "before": {"energy_j": self.energy_before_j, "avg_aoi_s": self.avg_aoi_before_s,
                       "objective": self.objective_before},
            "after": {"energy_j": self.energy_after_j, "avg_aoi_s": self.avg_aoi_after_s,
                      "objective": self.objective_after},
            "change": {
                "energy": self.energy_after_j / self.energy_before_j - 1 if self.energy_before_j else None,
                "avg_aoi": self.avg_aoi_after_s / self.avg_aoi_before_s - 1 if self.avg_aoi_before_s else None,
            },
            "wall_time_s": self.wall_time_s,
            "compile_time_s": self.compile_time_s,
            "solve_time_s": self.solve_time_s,
            "radius_m": self.radius_m,
            "v_max_mps": self.v_max_mps,
            **self.extra,
        }


def pass_specs(
    layout: PhysicalLayout,
    trips: Sequence[Sequence[int]],
    energy_weight: float,
    aoi_sum_weight: float,
    radius_m: float = COVERAGE_RADIUS_M,
    v_max_mps: float = MAX_SPEED_MPS,
) -> list[tuple[int, PassSpec]]:
    """One PassSpec per sensor of the route. The route objective is energy_weight * E + aoi_sum_weight
    * (sum of AoIs); the pass over the k-th sensor of a trip lies in the AoI of k sensors
    (:func:`trip_position_weights`), so its time weight is k * aoi_sum_weight."""
    out: list[tuple[int, PassSpec]] = []
    for trip in trips:
        ends = pass_endpoints(layout.depot_xy, layout.sensors_xy, trip, radius_m)
        for s, k, (entry, exit_) in zip(trip, trip_position_weights(trip), ends, strict=True):
            out.append(
                (
                    int(s),
                    PassSpec(
                        sensor_xy=tuple(layout.sensors_xy[s - 1]),
                        entry_xy=tuple(entry),
                        exit_xy=tuple(exit_),
                        data_bits=float(layout.data_bits[s - 1]),
                        params=layout.params,
                        radius_m=radius_m,
                        v_max_mps=v_max_mps,
                        time_weight=k * aoi_sum_weight,
                        energy_weight=energy_weight,
                    ),
                )
            )
    return out


def refine_route(
    layout: PhysicalLayout,
    trips: Sequence[Sequence[int]],
    energy_weight: float,
    aoi_sum_weight: float,
    *,
    energy_before_j: float,
    avg_aoi_before_s: float,
    objective_constant: float = 0.0,
    solver: str = "clarabel",
    disc: Discretisation | None = None,
    options: SCAOptions | None = None,
    radius_m: float = COVERAGE_RADIUS_M,
    v_max_mps: float = MAX_SPEED_MPS,
) -> RouteRefinement:
    """Refine every pass of a route and recompute the route's energy and AoI independently."""
    start = time.perf_counter()
    opts = options or SCAOptions()
    results: list[PassResult] = []
    trajectories: dict[int, tuple[np.ndarray, np.ndarray]] = {}
    for sensor, spec in pass_specs(layout, trips, energy_weight, aoi_sum_weight, radius_m, v_max_mps):
        res = refine_pass(
            spec,
            solver,
            disc,
            opts,
            fly_hover_speed_mps=layout.params.speed_mps,
            fly_hover_power_w=layout.params.hover_power_w,
        )
        res.sensor = sensor
        results.append(res)
        trajectories[sensor] = (res.waypoints, res.durations_s)
    ev = evaluate_refined_route(layout, trips, trajectories, radius_m=radius_m, v_max_mps=v_max_mps,
                                data_rtol=opts.data_rtol)
    if not ev.ok:
        raise RefinementError("the refined route fails the checker: " + "; ".join(ev.failures))
    k = len(layout.sensors_xy)
    before = objective_constant + energy_weight * energy_before_j + aoi_sum_weight * avg_aoi_before_s * k
    after = objective_constant + energy_weight * ev.energy_j + aoi_sum_weight * ev.aoi_sum_s
    return RouteRefinement(
        trips=[list(map(int, t)) for t in trips],
        passes=results,
        energy_before_j=energy_before_j,
        avg_aoi_before_s=avg_aoi_before_s,
        energy_after_j=ev.energy_j,
        avg_aoi_after_s=ev.avg_aoi_s,
        objective_before=before,
        objective_after=after,
        wall_time_s=time.perf_counter() - start,
        compile_time_s=sum(p.compile_time_s for p in results),
        solve_time_s=sum(p.solve_time_s for p in results),
        radius_m=radius_m,
        v_max_mps=v_max_mps,
        extra={
            "sensor_aoi_after_s": list(ev.sensor_aoi_s),
            "pass_energy_j": ev.pass_energy_j,
            "leg_energy_j": ev.leg_energy_j,
            "pass_time_s": ev.pass_time_s,
            "leg_time_s": ev.leg_time_s,
        },
    )
