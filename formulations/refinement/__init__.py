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
