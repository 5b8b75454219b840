"""The convex subproblem of one SCA iteration, DPP-parametrised so that one compiled problem serves
every iteration of every pass with the same discretisation, radius, V_max, rotor and solver."""

from __future__ import annotations

import time
import warnings

import cvxpy as cp
import numpy as np

from uavbench.formulations.refinement.conic import SOLVER_OPTIONS
from uavbench.formulations.refinement.discretisation import Discretisation
from uavbench.formulations.refinement.errors import RefinementError
from uavbench.formulations.refinement.physics import MBIT, Rate, induced_factor, phi_of_speed
from uavbench.instances.physics import RotorcraftPower
from uavbench.instances.trajectory import (
    PassSpec,
)

SCHEMES = ("zeng", "tight")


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

    def set_point(self, spec: PassSpec, rate: Rate, full: np.ndarray, durations: np.ndarray, scale: float) -> None:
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
            z = t * induced_factor(lengths / t, v0)
            a = np.sqrt(t * value)
            self.zr.value = z
            self.dqr.value = dq
            self.cl.value = -(z**2) - np.sum(dq**2, axis=1) / v0**2
            self.r1.value = slope * r2
            self.ar.value = a
            self.ca.value = spec.data_bits / MBIT + float(np.sum(a**2))
            return
        speed = lengths / t
        phi, dphi = phi_of_speed(speed, v0)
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
