"""MPC tracking of the planned trajectory (the paper's Eq. 42-45).

Internal model: the dynamic bicycle of :mod:`sumo_lc.vehicle.plant` with LINEAR tyres (Fy = C alpha,
alpha with atan and vx floored), state xi = [vy, vx, psi, r, Y, X] (Eq. 42), optionally
augmented with the first-order steering and acceleration lags of the actuators (their outputs
are measured, ``VehicleState.steering_rad`` / ``accel_mps2``). Inputs: front steering angle and
longitudinal acceleration commands. Discretised by one RK4 step per sample period.

Cost (Eq. 43), over the prediction horizon Np with inputs free for the first Nc moves and held
after::

    J = sum_{i=1..Np} ( w_lat e_lat,i^2 + w_lon e_lon,i^2 + w_head e_head,i^2 + w_v e_v,i^2 )
        + sum_{i=0..Nc-1} ( r_delta d_delta,i^2 + r_a d_a,i^2 ) + rho eps^2

e_lat / e_lon are the cross-track / along-track errors of the CoM in the frame of the
reference point at t + i dt (its tangent), e_head the course angle (yaw + sideslip) minus the
path heading, e_v the speed error. Constraints (Eq. 44-45): hard bounds on the commands and on
their increments (steering angle and rate, acceleration and jerk), and a SOFT bound on the
front and rear slip angles (where the linear tyre model holds), |alpha| <= alpha_max + eps,
eps >= 0, eps weighted by rho.

Form chosen, and why (measured by ``benchmarks/bench_mpc.py`` on this machine, 2 cores,
CasADi 3.8.2, Np 20, Nc 5): a real-time-iteration Gauss-Newton / LTV QP, condensed onto the
2 Nc input increments plus the slack. Each step linearises the predicted errors around the
shifted previous solution (exact Jacobians by CasADi AD of the RK4 single-shooting rollout),
builds the 11-variable dense QP and solves it with daqp (dual active set), QP data and solver
inside ONE ``casadi.Function`` built in the constructor; a step only passes parameters (state,
previous command, warm start, reference window). Closed-loop lane changes: about 0.35 ms
median and 0.7 ms p99 per QP call (0.5 ms for the whole ``step``, reference sampling
included), against 1.4 ms for sqpmethod and 15 ms for IPOPT solving the same nonlinear problem
to convergence, and 120-170 ms for rebuilding the problem each step. qpOASES is as fast but
prints a licence banner on stdout; qrqp takes 1.2 ms, OSQP 0.5 ms. One Gauss-Newton iteration
per step suffices because the warm start, the previous solution, is only 0.02 s old. Solver
failure never raises: the shifted previous solution is applied, then, once that runs out, a
safe stop (steering to 0, moderate braking, both within the increment bounds).
"""

from __future__ import annotations

import dataclasses
import enum
import math
import time

import casadi as ca
import numpy as np

from sumo_lc.control.config import MpcConfig
from sumo_lc.planning.trajectory import Trajectory
from sumo_lc.vehicle.params import VehicleParams, VehicleState


class SolveStatus(enum.Enum):
    """How a step's command was obtained."""

    OK = "ok"
    SHIFTED = "shifted"
    """The QP failed; the previous solution's next move was applied."""
    SAFE_STOP = "safe_stop"
    """The QP failed and no previous move was left: steer to 0 and brake."""


@dataclasses.dataclass(frozen=True)
class ControlOutput:
    """One step's command and how it was obtained."""

    steering_rad: float
    """Front road-wheel steering-angle command [rad]."""
    accel_mps2: float
    """Longitudinal-acceleration command [m/s^2]."""
    solve_time_s: float
    """Wall time of the QP function call (build of QP data + solve) [s]."""
    status: SolveStatus
    fallback_count: int
    """Fallback steps (SHIFTED or SAFE_STOP) since construction or :meth:`reset`."""

    @property
    def fallback(self) -> bool:
        """True if this command is not a fresh QP solution."""
        return self.status is not SolveStatus.OK


def _linear_bicycle_rk4(cfg: MpcConfig, veh: VehicleParams) -> tuple[ca.Function, int, bool]:
    """The discrete internal model x+ = F(x, u) (one RK4 step) and its state size."""
    lag = cfg.model_actuator_lag
    tau_d, tau_a = veh.steering_time_constant, veh.accel_time_constant
    nx = 8 if lag else 6
    x = ca.SX.sym("x", nx)
    u = ca.SX.sym("u", 2)
    m, iz = veh.mass, veh.yaw_inertia
    lf, lr = veh.cg_to_front_axle, veh.cg_to_rear_axle
    cf, cr = veh.cornering_stiffness_front, veh.cornering_stiffness_rear

    def f(xs: ca.SX) -> ca.SX:
        vy, vx, psi, r = xs[0], xs[1], xs[2], xs[3]
        delta = xs[6] if lag else u[0]
        acc = xs[7] if lag else u[1]
        vxf = ca.fmax(vx, cfg.min_model_speed)
        fyf = cf * (delta - ca.atan((vy + lf * r) / vxf))
        fyr = cr * (-ca.atan((vy - lr * r) / vxf))
        rhs = [
            (fyf * ca.cos(delta) + fyr) / m - vx * r,
            acc - fyf * ca.sin(delta) / m + vy * r,
            r,
            (lf * fyf * ca.cos(delta) - lr * fyr) / iz,
            vx * ca.sin(psi) + vy * ca.cos(psi),
            vx * ca.cos(psi) - vy * ca.sin(psi),
        ]
        if lag:
            rhs.append((u[0] - delta) / tau_d if tau_d > 1e-4 else 0.0 * delta)
            rhs.append((u[1] - acc) / tau_a if tau_a > 1e-4 else 0.0 * acc)
        return ca.vertcat(*rhs)

    h = cfg.sample_time
    k1 = f(x)
    k2 = f(x + 0.5 * h * k1)
    k3 = f(x + 0.5 * h * k2)
    k4 = f(x + h * k3)
    x_next = x + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
    if lag and tau_d <= 1e-4:
        x_next[6] = u[0]
    if lag and tau_a <= 1e-4:
        x_next[7] = u[1]
    return ca.Function("bicycle_rk4", [x, u], [x_next]), nx, lag


@dataclasses.dataclass(frozen=True, eq=False)
class MpcProblem:
    """The MPC problem (Eq. 43-45) as CasADi expressions of the increments ``du``.

    ``parameters`` = [x0, u_prev, ref] (ref: 4 x Np, rows X, Y, heading, speed at
    t + i dt, i = 1..Np, stored column-major); ``residuals`` r(du) such that the tracking part
    of J is ``sum(r^2)``; ``increment_weights`` the diagonal R of ``du' R du``; ``slips`` the
    model's front and rear slip angles at each stage (soft-bounded); ``inputs`` the absolute
    commands u_k = u_prev + sum_{j<=k} du_j, k < Nc (hard-bounded).
    """

    x0: ca.SX
    u_prev: ca.SX
    ref: ca.SX
    du: ca.SX
    residuals: ca.SX
    slips: ca.SX
    inputs: ca.SX
    increment_weights: np.ndarray


def symbolic_problem(config: MpcConfig, vehicle: VehicleParams) -> MpcProblem:
    """Roll the internal model out over Np steps (single shooting) and build the errors."""
    cfg = config
    model, nx, lag = _linear_bicycle_rk4(cfg, vehicle)
    np_, nc = cfg.prediction_horizon, cfg.control_horizon
    x0 = ca.SX.sym("x0", nx)
    u_prev = ca.SX.sym("u_prev", 2)
    ref = ca.SX.sym("ref", 4, np_)
    du = ca.SX.sym("du", 2 * nc)
    lf, lr = vehicle.cg_to_front_axle, vehicle.cg_to_rear_axle
    w_lat, w_lon, w_head, w_v = (
        math.sqrt(v)
        for v in (cfg.weight_lateral, cfg.weight_longitudinal, cfg.weight_heading, cfg.weight_speed)
    )
    u, x = u_prev, x0
    res, slips, inputs = [], [], []
    for i in range(np_):
        if i < nc:
            u = u + du[2 * i : 2 * i + 2]
            inputs.append(u)
        vxf = ca.fmax(x[1], cfg.min_model_speed)
        delta = x[6] if lag else u[0]
        slips.append(delta - ca.atan((x[0] + lf * x[3]) / vxf))
        slips.append(-ca.atan((x[0] - lr * x[3]) / vxf))
        x = model(x, u)
        dx, dy = x[5] - ref[0, i], x[4] - ref[1, i]
        c, s = ca.cos(ref[2, i]), ca.sin(ref[2, i])
        vxf = ca.fmax(x[1], cfg.min_model_speed)
        course_error = x[2] + ca.atan(x[0] / vxf) - ref[2, i]
        res += [
            w_lat * (-dx * s + dy * c),
            w_lon * (dx * c + dy * s),
            w_head * ref[3, i] / cfg.heading_weight_speed * course_error,
            w_v * (ca.sqrt(x[1] ** 2 + x[0] ** 2 + 1e-6) - ref[3, i]),  # smooth at rest
        ]
    weights = np.tile([cfg.weight_steering_increment, cfg.weight_accel_increment], nc)
    return MpcProblem(
        x0=x0,
        u_prev=u_prev,
        ref=ref,
        du=du,
        residuals=ca.vertcat(*res),
        slips=ca.vertcat(*slips),
        inputs=ca.vertcat(*inputs),
        increment_weights=weights,
    )


def _build_qp_step(problem: MpcProblem, cfg: MpcConfig) -> ca.Function:
    """One Gauss-Newton (real-time iteration) QP around ``du_guess``, data and solver in one
    Function: (x0, u_prev, du_guess, vec(ref), z0) -> z* = [du*; eps*]."""
    pb = problem
    nc = cfg.control_horizon
    n_u = 2 * nc
    n_z = n_u + 1
    du_guess = ca.SX.sym("du_guess", n_u)
    jr = ca.jacobian(pb.residuals, pb.du)
    js = ca.jacobian(pb.slips, pb.du)
    r0, jr0, s0, js0 = ca.substitute([pb.residuals, jr, pb.slips, js], [pb.du], [du_guess])
    r_lin0 = r0 - ca.mtimes(jr0, du_guess)  # r(du) ~ r_lin0 + jr0 du
    s_lin0 = s0 - ca.mtimes(js0, du_guess)
    h_uu = 2 * (ca.mtimes(jr0.T, jr0) + ca.diag(ca.DM(pb.increment_weights)))
    h = ca.blockcat([[h_uu, ca.SX(n_u, 1)], [ca.SX(1, n_u), 2 * cfg.slack_weight]])
    g = ca.vertcat(2 * ca.mtimes(jr0.T, r_lin0), 0)
    ns = pb.slips.numel()
    cum = ca.DM(np.kron(np.tril(np.ones((nc, nc))), np.eye(2)))
    a = ca.blockcat(
        [
            [cum, ca.DM.zeros(n_u, 1)],
            [js0, -ca.DM.ones(ns, 1)],
            [js0, ca.DM.ones(ns, 1)],
        ]
    )
    u_lo = ca.DM([-cfg.max_steering_angle, cfg.min_accel])
    u_hi = ca.DM([cfg.max_steering_angle, cfg.max_accel])
    big = ca.inf * ca.DM.ones(ns, 1)
    lba = ca.vertcat(ca.repmat(u_lo - pb.u_prev, nc, 1), -big, -cfg.max_slip_angle - s_lin0)
    uba = ca.vertcat(ca.repmat(u_hi - pb.u_prev, nc, 1), cfg.max_slip_angle - s_lin0, big)
    params = [pb.x0, pb.u_prev, du_guess, ca.vec(pb.ref)]
    data = ca.Function("mpc_qp_data", params, [h, g, a, lba, uba],
                       {"cse": True} if cfg.common_subexpressions else {})

    opts: dict = {"error_on_fail": False}
    if cfg.qp_solver == "qpoases":
        opts.update({"printLevel": "none", "sparse": False})
    elif cfg.qp_solver == "osqp":
        opts.update({"osqp": {"verbose": False, "eps_abs": 1e-7, "eps_rel": 1e-7}})
    elif cfg.qp_solver == "qrqp":
        opts.update({"print_iter": False, "print_header": False, "print_info": False})
    qp = ca.conic(
        "mpc_qp", cfg.qp_solver, {"h": ca.Sparsity.dense(n_z, n_z), "a": a.sparsity()}, opts
    )
    sym = [ca.MX.sym(f"p{k}", v.sparsity()) for k, v in enumerate(params)]
    z0 = ca.MX.sym("z0", n_z)
    hm, gm, am, lbam, ubam = data(*sym)
    du_hi = np.tile([cfg.max_steering_increment_rad, cfg.max_accel_increment_mps2], nc)
    lbx = ca.DM(np.concatenate([-du_hi, [0.0]]))
    ubx = ca.DM(np.concatenate([du_hi, [np.inf]]))
    sol = qp(h=ca.densify(hm), g=gm, a=am, lba=lbam, uba=ubam, lbx=lbx, ubx=ubx, x0=z0)
    return ca.Function("mpc_step", [*sym, z0], [sol["x"]])


class MpcController:
    """The tracking MPC: build once, then ``step(state, reference, time_s)`` each period.

    The QP function is built in the constructor (about 0.15 s); :meth:`step` samples the
    reference window, calls it once and returns a :class:`ControlOutput`. The controller keeps
    the previous command (for the increment bounds) and the previous solution (warm start and
    fallback) between steps; :meth:`reset` forgets them.
    """

    def __init__(self, config: MpcConfig, vehicle_params: VehicleParams) -> None:
        self.config = config
        self.vehicle_params = vehicle_params
        problem = symbolic_problem(config, vehicle_params)
        self._nx = problem.x0.numel()
        self._n_u = 2 * config.control_horizon
        self._n_z = self._n_u + 1
        self._qp = _build_qp_step(problem, config)
        cfg = config
        nc = cfg.control_horizon
        self._u_lo = np.array([-cfg.max_steering_angle, cfg.min_accel])
        self._u_hi = np.array([cfg.max_steering_angle, cfg.max_accel])
        self._du_max = np.array([cfg.max_steering_increment_rad, cfg.max_accel_increment_mps2])
        self._steps_ahead = cfg.sample_time * np.arange(1, cfg.prediction_horizon + 1)
        self._cum = np.kron(np.tril(np.ones((nc, nc))), np.eye(2))
        self._warm_up()
        self.reset()

    def _warm_up(self) -> None:
        """One throw-away solve (driving straight at 10 m/s), so that the first real step does
        not pay for the solver's memory allocation."""
        state = VehicleState.straight(10.0).to_array()[: self._nx]
        x_ref = 10.0 * self._steps_ahead
        zeros = np.zeros_like(x_ref)
        ref = np.vstack([x_ref, zeros, zeros, zeros + 10.0]).ravel(order="F")
        self._qp(state, np.zeros(2), np.zeros(self._n_u), ref, np.zeros(self._n_z))

    # ------------------------------------------------------------------ stepping
    def reset(self) -> None:
        """Forget the previous command and solution (next step starts from the state's
        actuator outputs)."""
        self._u_prev: np.ndarray | None = None
        self._du_prev = np.zeros(self._n_u)
        self._shift_left = 0
        self._fallbacks = 0

    @property
    def fallback_count(self) -> int:
        """Fallback steps since construction or :meth:`reset`."""
        return self._fallbacks

    def step(self, state: VehicleState, reference: Trajectory, time_s: float) -> ControlOutput:
        """The command to apply from ``time_s`` for the measured ``state``.

        ``reference`` is the whole planned trajectory (same frame as the state's X/Y); the
        window ``reference.at(time_s + i dt)``, i = 1..Np, is what the QP tracks.
        """
        cfg = self.config
        if self._u_prev is None:
            measured = np.nan_to_num([state.steering_rad, state.accel_mps2], nan=0.0)
            self._u_prev = np.clip(measured, self._u_lo, self._u_hi)
        u_prev = self._u_prev
        x0 = state.to_array()[: self._nx]
        du_guess = np.concatenate([self._du_prev[2:], np.zeros(2)])
        z_guess = np.concatenate([du_guess, [0.0]])

        z, ok, solve_time = None, False, 0.0
        if np.all(np.isfinite(x0)) and math.isfinite(time_s):
            window = reference.at(time_s + self._steps_ahead)
            heading = np.asarray(window.heading_rad)
            turns = round((state.course_rad - heading[0]) / (2 * math.pi))
            ref = np.vstack(
                [window.x_m, window.y_m, heading + 2 * math.pi * turns, window.speed_mps]
            )
            t0 = time.perf_counter()
            try:
                z = np.asarray(self._qp(x0, u_prev, du_guess, ref.ravel(order="F"), z_guess))
                ok = self._feasible(z.ravel(), u_prev)
            except RuntimeError:
                ok = False
            solve_time = time.perf_counter() - t0

        if ok:
            du = z.ravel()[: self._n_u]
            self._du_prev = du
            self._shift_left = cfg.control_horizon - 1
            status = SolveStatus.OK
            u = u_prev + du[:2]
        else:
            self._fallbacks += 1
            if self._shift_left > 0:
                self._du_prev = np.concatenate([self._du_prev[2:], np.zeros(2)])
                self._shift_left -= 1
                u = u_prev + self._du_prev[:2]
                status = SolveStatus.SHIFTED
            else:
                target = np.array([0.0, max(-cfg.safe_stop_decel, cfg.min_accel)])
                u = u_prev + np.clip(target - u_prev, -self._du_max, self._du_max)
                self._du_prev = np.zeros(self._n_u)
                status = SolveStatus.SAFE_STOP
        u = np.clip(u, self._u_lo, self._u_hi)
        self._u_prev = u
        return ControlOutput(
            steering_rad=float(u[0]),
            accel_mps2=float(u[1]),
            solve_time_s=solve_time,
            status=status,
            fallback_count=self._fallbacks,
        )

    def _feasible(self, z: np.ndarray, u_prev: np.ndarray) -> bool:
        if z.shape != (self._n_z,) or not np.all(np.isfinite(z)):
            return False
        du = z[: self._n_u]
        if np.any(np.abs(du.reshape(-1, 2)) > self._du_max + 1e-6):
            return False
        u = u_prev + (self._cum @ du).reshape(-1, 2)
        return bool(np.all(u >= self._u_lo - 1e-6) and np.all(u <= self._u_hi + 1e-6))
