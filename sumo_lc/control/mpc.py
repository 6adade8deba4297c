"""MPC tracking of the planned trajectory (the paper's Eq. 42-45).

Internal model: the dynamic bicycle of :mod:`sumo_lc.vehicle.plant` with LINEAR tyres (Fy = C alpha,
alpha with atan and vx floored), state xi = [vy, vx, psi, r, Y, X] (Eq. 42), optionally
augmented with the first-order steering and acceleration lags of the actuators (their outputs
are measured, ``VehicleState.steering_rad`` / ``accel_mps2``), and, with ``offset_free``, by
the lateral and yaw disturbance of :mod:`sumo_lc.control.disturbance` (estimated each step by
its observer, held over the horizon). The command, driving and slip bounds follow the
friction of the vehicle the MPC is given (:mod:`sumo_lc.control.friction`). Inputs: front
steering angle and longitudinal acceleration commands. Discretised by one RK4 step per sample
period.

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
inside ONE ``casadi.Function``; a step only passes parameters (state, previous command, warm
start, reference window), through a ``FunctionBuffer`` bound once to preallocated arrays
(CasADi's argument conversion cost more than the QP itself). The QP data (an SX function of
about 78k instructions) are generated as C and compiled once per machine and settings (gcc
-O1, about 15 s) into the disk cache of :mod:`sumo_lc.control.solver_cache`; a controller then
loads in about 10 ms instead of building in about 1.3 s, and evaluates the data 7x faster than
CasADi's SX virtual machine, with bit-identical results. Without a compiler the serialized
SX function is cached instead (loads in about 0.2 s). Closed-loop lane changes: about
0.12-0.2 ms median per QP call and 0.2-0.3 ms for the whole ``step`` (reference sampling
included; 0.35 / 0.45 ms with SX QP data), against 0.65 / 0.85 ms for the same QP called with
argument conversion on SX data, 3 ms for sqpmethod and 35 ms for IPOPT solving the same
nonlinear problem to convergence, and 1.3 s for rebuilding the problem each step. qpOASES is
as fast but prints a licence banner on stdout; qrqp and OSQP are slower. One Gauss-Newton
iteration per step suffices because the warm start, the previous solution, is only 0.02 s
old.

Every step checks the QP's own answer (:class:`QpStatus`): the step function also returns the
KKT residuals of the QP at the returned point (primal feasibility, stationarity,
complementarity; :func:`kkt_residuals`), computed in the same MX Function from the QP's data
and the conic's multipliers (about 0.01-0.02 ms a step), so the check holds for any
``casadi.conic`` plugin. Their own flags do not: through the FunctionBuffer, ``ret()`` is 0
whatever daqp and qrqp return (qpOASES sets it on NaN data, and on every QP after a failed
one), and ``FunctionBuffer.stats()["success"]`` (the conic's; about 12 us a call to read) is
true for daqp on NaN data and for qrqp on an infeasible QP (CasADi 3.8.2); daqp stopped at
its iteration limit answers du = 0, finite and within every bound. A step whose QP is not
solved never raises: the shifted previous solution is applied, then, once that runs out, the
steady-state steering of the reference's curvature (Rajamani Sec. 3.5,
:func:`steady_state_steering_rad`) with moderate braking, both within the increment bounds.
"""

from __future__ import annotations

import contextlib
import dataclasses
import enum
import inspect
import json
import math
import shutil
import subprocess
import sys
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any, TypeAlias

import casadi as ca
import numpy as np

from sumo_lc.control import disturbance as _disturbance
from sumo_lc.control.config import MpcConfig
from sumo_lc.control.disturbance import DISTURBANCE_SIZE, DisturbanceObserver, with_disturbance
from sumo_lc.control.friction import friction_limited
from sumo_lc.control.solver_cache import (
    FAILED_SUFFIX,
    CompileWhen,
    SolverCache,
    SolverKey,
    distribution_version,
    machine_tag,
    notice_background_compile,
    settings_fields,
    source_digest,
)
from sumo_lc.planning.trajectory import Trajectory
from sumo_lc.vehicle.params import VehicleParams, VehicleState

QP_DATA_NAME = "mpc_qp_data"
QP_STEP_NAME = "mpc_step"
QP_SOLVER_ONLY_FIELDS = ("qp_solver",)
"""MpcConfig fields that only :func:`qp_step_function` reads, not :func:`qp_data_function`."""
NOT_QP_FIELDS = ("latency_compensation", "state_filter", "friction_source",
                 "disturbance_time_constant")
"""MpcConfig fields that neither QP function reads (what the MPC is given, not how it solves):
left out of every cache key, so that they share one solver."""
_WINDOW_COLUMNS = ("x_m", "y_m", "heading_rad", "speed_mps")
"""The reference rows the QP tracks, in the order of its ``ref`` parameter."""
_N_KKT = 3
"""Entries of the step function's second output (:func:`kkt_residuals`)."""
_Matrix: TypeAlias = Any
"""A CasADi matrix: MX, SX or DM (the KKT residuals work on all three)."""


PRIMAL_TOLERANCE = 1e-6
"""Largest violation of a QP constraint or bound at a solved point [rad, m/s^2: the units of
the increments, commands and slip angles]; also the slack of the command-bound check."""
DUAL_TOLERANCE = 1e-6
"""Largest stationarity residual of a solved QP, relative to the size of its terms [-].
Measured on closed-loop lane changes (20 and 10 m/s): at most 1e-14 with daqp, qpOASES and
qrqp, 1e-7 with OSQP (its eps 1e-7)."""
COMPLEMENTARITY_TOLERANCE = 1e-6
"""Largest complementarity residual of a solved QP (per constraint, the smaller of its
multiplier, relative as in :data:`DUAL_TOLERANCE`, and its distance to the bound that
multiplier belongs to) [-]. Measured as :data:`DUAL_TOLERANCE`: at most 2e-7 (OSQP)."""


class SolveStatus(enum.Enum):
    """How a step's command was obtained."""

    OK = "ok"
    SHIFTED = "shifted"
    """The QP was not solved; the previous solution's next move was applied."""
    FOLLOW_CURVATURE = "follow_curvature"
    """The QP was not solved and no previous move was left: steer towards the steady-state
    steering of the reference's curvature (:func:`steady_state_steering_rad`) and brake."""


class QpStatus(enum.Enum):
    """What a step's QP returned, judged by its own KKT residuals (:func:`qp_step_function`)."""

    SOLVED = "solved"
    """Finite, within the command and increment bounds, every KKT residual within its
    tolerance (:data:`PRIMAL_TOLERANCE`, :data:`DUAL_TOLERANCE`,
    :data:`COMPLEMENTARITY_TOLERANCE`): the QP's optimum."""
    NOT_SOLVED = "not_solved"
    """A KKT residual above its tolerance, or the solver reported an error: not the optimum
    (e.g. daqp stopped at its iteration limit), however plausible the point looks."""
    NOT_FINITE = "not_finite"
    """The returned point or its residuals are NaN or infinite (e.g. NaN QP data)."""
    OUT_OF_BOUNDS = "out_of_bounds"
    """Finite, but outside the command or increment bounds."""
    NOT_RUN = "not_run"
    """The measured state or the time is not finite: no QP was set up."""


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
    qp_status: QpStatus
    """What this step's QP returned (SOLVED iff ``status`` is OK)."""
    fallback_count: int
    """Fallback steps (SHIFTED or FOLLOW_CURVATURE) since construction or :meth:`reset`."""

    @property
    def fallback(self) -> bool:
        """True if this command is not a fresh QP solution."""
        return self.status is not SolveStatus.OK


def steady_state_steering_rad(vehicle: VehicleParams, curvature_1pm: float,
                              speed_mps: float) -> float:
    """Front steering angle [rad] of steady cornering on a path of curvature ``curvature_1pm``
    [1/m] at ``speed_mps`` [m/s]: delta = (L + K v^2) kappa, L the wheelbase and K the
    understeer gradient (:attr:`VehicleParams.understeer_gradient_rad_per_mps2`) of the linear
    bicycle (Rajamani 2012, Sec. 3.5)."""
    return (vehicle.wheelbase_m
            + vehicle.understeer_gradient_rad_per_mps2 * speed_mps**2) * curvature_1pm


def model_state_size(cfg: MpcConfig) -> int:
    """Entries of the internal model's state: xi (6), the actuator lags (2, with
    ``model_actuator_lag``), the disturbance (2, with ``offset_free``)."""
    return (8 if cfg.model_actuator_lag else 6) + (DISTURBANCE_SIZE if cfg.offset_free else 0)


def _linear_bicycle_rk4(cfg: MpcConfig, veh: VehicleParams) -> tuple[ca.Function, int, bool]:
    """The discrete internal model x+ = F(x, u) (one RK4 step) and its state size."""
    lag = cfg.model_actuator_lag
    tau_d, tau_a = veh.steering_time_constant, veh.accel_time_constant
    nx = model_state_size(cfg)
    n_plain = 8 if lag else 6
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
        if cfg.offset_free:
            rhs = with_disturbance(rhs, xs[n_plain:])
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


def qp_data_function(problem: MpcProblem, cfg: MpcConfig) -> ca.Function:
    """The SX function of the Gauss-Newton (real-time iteration) QP data around ``du_guess``:
    (x0, u_prev, du_guess, vec(ref)) -> (H, g, A, lba, uba) of the QP in z = [du; eps]."""
    pb = problem
    nc = cfg.control_horizon
    n_u = 2 * nc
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
    return ca.Function(QP_DATA_NAME, params, [h, g, a, lba, uba],
                       {"cse": True} if cfg.common_subexpressions else {})


def kkt_residuals(h: _Matrix, g: _Matrix, a: _Matrix, lba: _Matrix, uba: _Matrix,
                  lbx: _Matrix, ubx: _Matrix, z: _Matrix, lam_a: _Matrix,
                  lam_x: _Matrix) -> _Matrix:
    """The KKT residuals of the convex QP min 1/2 z'Hz + g'z s.t. lba <= Az <= uba,
    lbx <= z <= ubx at the point ``z`` with multipliers ``lam_a``, ``lam_x`` (CasADi's
    convention: positive at an upper bound, negative at a lower one), as a 3-vector:

    * primal: the largest violation of a constraint or bound [their units];
    * stationarity: ``|Hz + g + A'lam_a + lam_x|_inf / s``, s = max(1, the largest entry of
      the four terms) [-];
    * complementarity: over constraints and bounds, the largest min(|lam| / s, distance to
      the bound on lam's side) [-]: a multiplier may be nonzero only at its own bound.

    All three are zero (to rounding) exactly at the QP's optimum. They are all NaN if a
    datum, the point or a multiplier is NaN or infinite, or a bound is NaN (CasADi's
    ``fmax``, ``mmax`` and ``norm_inf`` drop NaN operands, so this is checked explicitly);
    infinite bounds are fine (an inactive one contributes 0). Works on MX, SX and DM."""
    c = ca.vertcat(ca.mtimes(a, z), z)  # constraints and bounds stacked: lo <= c <= hi
    lo, hi, lam = ca.vertcat(lba, lbx), ca.vertcat(uba, ubx), ca.vertcat(lam_a, lam_x)
    hz, a_lam = ca.mtimes(h, z), ca.mtimes(lam_a.T, a).T  # lam' A: no transpose of A
    gradient = hz + g + a_lam + lam_x
    # NaN in any datum, z or lam reaches the gradient's sum; comparisons, which NaN fails,
    # are not simplified away by CasADi (0 * x and x != x are)
    finite = ca.logic_and(ca.fabs(ca.sum1(gradient)) < ca.inf,
                          ca.mmin(ca.vertcat(lo, hi) <= ca.inf))
    primal = ca.fmax(ca.mmax(ca.fmax(lo - c, c - hi)), 0)
    scale = ca.fmax(1.0, ca.mmax(ca.fabs(ca.vertcat(hz, g, a_lam, lam_x))))
    stationarity = ca.norm_inf(gradient) / scale
    complementarity = ca.mmax(ca.fmax(ca.fmin(ca.fmax(lam, 0) / scale, ca.fabs(hi - c)),
                                      ca.fmin(ca.fmax(-lam, 0) / scale, ca.fabs(c - lo))))
    return ca.if_else(finite, ca.vertcat(primal, stationarity, complementarity), math.nan)


def qp_step_function(data: ca.Function, cfg: MpcConfig, *,
                     solver_options: Mapping[str, object] | None = None) -> ca.Function:
    """The QP data function ``data`` (:func:`qp_data_function`, or the same compiled) and the
    ``cfg.qp_solver`` conic in one MX Function: (x0, u_prev, du_guess, vec(ref), z0) ->
    (z* = [du*; eps*], :func:`kkt_residuals` at z*). Cheap to build (milliseconds) once
    ``data`` exists. ``solver_options``: more options of the conic, over the defaults (e.g.
    ``{"daqp": {"iter_limit": 1}}``, a QP that fails on purpose)."""
    nc = cfg.control_horizon
    n_z = 2 * nc + 1
    # a failed or ill-posed QP (NaN data from an extreme vehicle) is a counted fallback:
    # never an exception, never CasADi's dump of the QP matrices on stderr
    opts: dict = {"error_on_fail": False, "inputs_check": False}
    if cfg.qp_solver == "qpoases":
        opts.update({"printLevel": "none", "sparse": False})
    elif cfg.qp_solver == "osqp":
        opts.update({"osqp": {"verbose": False, "eps_abs": 1e-7, "eps_rel": 1e-7}})
    elif cfg.qp_solver == "qrqp":
        opts.update({"print_iter": False, "print_header": False, "print_info": False})
    opts.update(solver_options or {})
    qp = ca.conic(
        "mpc_qp", cfg.qp_solver, {"h": ca.Sparsity.dense(n_z, n_z), "a": data.sparsity_out(2)},
        opts,
    )
    sym = [ca.MX.sym(f"p{k}", data.sparsity_in(k)) for k in range(data.n_in())]
    z0 = ca.MX.sym("z0", n_z)
    hm, gm, am, lbam, ubam = data(*sym)
    hm = ca.densify(hm)
    du_hi = np.tile([cfg.max_steering_increment_rad, cfg.max_accel_increment_mps2], nc)
    lbx = ca.DM(np.concatenate([-du_hi, [0.0]]))
    ubx = ca.DM(np.concatenate([du_hi, [np.inf]]))
    sol = qp(h=hm, g=gm, a=am, lba=lbam, uba=ubam, lbx=lbx, ubx=ubx, x0=z0)
    kkt = kkt_residuals(hm, gm, am, lbam, ubam, lbx, ubx, sol["x"], sol["lam_a"],
                        sol["lam_x"])
    return ca.Function(QP_STEP_NAME, [*sym, z0], [sol["x"], kkt])


def _build_qp_step(problem: MpcProblem, cfg: MpcConfig) -> ca.Function:
    """One Gauss-Newton (real-time iteration) QP around ``du_guess``, data and solver in one
    Function: (x0, u_prev, du_guess, vec(ref), z0) -> (z* = [du*; eps*], KKT residuals)."""
    return qp_step_function(qp_data_function(problem, cfg), cfg)


# ---------------------------------------------------------------------- building, cached
@dataclasses.dataclass(frozen=True)
class SolverSource:
    """Where a controller's QP function came from."""

    compiled: bool
    """The QP data are compiled C (a shared library), not CasADi's SX virtual machine."""
    cached: bool
    """Loaded from the disk cache; False: built (and compiled) in this process."""
    elapsed_s: float
    """Wall time to obtain the function (build or load, compile included) [s]."""

    def describe(self) -> str:
        """E.g. ``"compiled C, from the cache (0.004 s)"``."""
        kind = "compiled C" if self.compiled else "CasADi SX"
        where = "from the cache" if self.cached else "built"
        return f"{kind}, {where} ({self.elapsed_s:.3f} s)"


def solver_key(config: MpcConfig, vehicle: VehicleParams) -> SolverKey:
    """Everything that determines the QP step function: the settings' values, the CasADi and
    sumo-lc versions and the source of this module and of :mod:`sumo_lc.control.config`."""
    return _key(settings_fields(config), vehicle)


def data_key(config: MpcConfig, vehicle: VehicleParams) -> SolverKey:
    """Everything that determines the QP data function (:func:`qp_data_function`), i.e. its C
    source and library: :func:`solver_key` without the settings it does not read
    (:data:`QP_SOLVER_ONLY_FIELDS`), so that the QP solvers share one compiled library."""
    fields = settings_fields(config)
    for name in QP_SOLVER_ONLY_FIELDS:
        del fields[name]
    return _key(fields, vehicle)


def _key(config_fields: dict[str, str], vehicle: VehicleParams) -> SolverKey:
    sources = [Path(__file__), Path(inspect.getfile(MpcConfig)),
               Path(inspect.getfile(_disturbance))]
    return SolverKey.of({
        "config": {k: v for k, v in config_fields.items() if k not in NOT_QP_FIELDS},
        "vehicle": settings_fields(vehicle),
        "casadi": ca.__version__,
        "sumo_lc": distribution_version("sumo-lc"),
        "sources": source_digest(*sources),
    })


def load_qp_step(
    config: MpcConfig, vehicle: VehicleParams, cache: SolverCache | None
) -> tuple[ca.Function, SolverSource]:
    """The QP step function (:func:`qp_step_function`) for these settings, and its source.

    Without a cache: built in this process (CasADi SX virtual machine, about 1 s). With one,
    in order: the compiled QP data library of the cache (milliseconds); else, if
    ``cache.codegen`` and no other process is compiling it, the C source (cached, or
    generated) compiled now (about 15 s, once per machine and settings); else the serialized
    function of the cache (about 0.15 s); else built, and serialized into the cache. A
    damaged entry is rebuilt; every path gives the same numbers.
    """
    t0 = time.perf_counter()
    if cache is None:
        step = _build_qp_step(symbolic_problem(config, vehicle), config)
        return step, SolverSource(False, False, _since(t0))
    key = solver_key(config, vehicle)
    sx_data: ca.Function | None = None  # built for the C source, reused if compiling fails
    if cache.codegen:
        lib_name = library_entry_name(cache, data_key(config, vehicle))
        data = _external(cache, lib_name)
        if data is not None:
            return qp_step_function(data, config), SolverSource(True, True, _since(t0))
        # One compiler per entry: a process that finds the lock taken (or no writable
        # folder) does not wait; it uses the serialized function this time.
        with cache.exclusive(lib_name) as mine:
            data = _external(cache, lib_name) if mine else None  # compiled meanwhile?
            if mine and data is None:
                if cache.compile_when is CompileWhen.NOW:
                    data, sx_data = _compile(cache, lib_name, config, vehicle)
                elif compile_in_background(config, vehicle, cache) is not None:
                    notice_background_compile(cache.folder)
        if data is not None:
            return qp_step_function(data, config), SolverSource(True, False, _since(t0))
    step_name = key.file_name(QP_STEP_NAME, ".casadi")
    text = cache.read(step_name)
    if sx_data is None and text is not None:
        with contextlib.suppress(RuntimeError, UnicodeDecodeError):
            step = ca.Function.deserialize(text.decode("ascii"))
            if _has_step_signature(step, config):
                return step, SolverSource(False, True, _since(t0))
        text = None  # damaged: rewrite it
    if sx_data is None:
        sx_data = qp_data_function(symbolic_problem(config, vehicle), config)
    step = qp_step_function(sx_data, config)
    if text is None:
        cache.write(step_name, step.serialize().encode("ascii"))
    return step, SolverSource(False, False, _since(t0))


def compile_in_background(config: MpcConfig, vehicle: VehicleParams,
                          cache: SolverCache) -> subprocess.Popen | None:
    """Start a detached process that compiles the QP data of these settings into ``cache``
    (``python -m sumo_lc.control.compile_solver``); it outlives this one, holds the entry's
    lock while it compiles, and leaves the library for the next process to load."""
    if shutil.which(cache.compiler) is None or cache.read(
            library_entry_name(cache, data_key(config, vehicle)) + FAILED_SUFFIX) is not None:
        return None  # nothing to gain: no compiler, or compiling these settings failed before
    settings = {"config": dataclasses.asdict(config), "vehicle": dataclasses.asdict(vehicle),
                "folder": str(cache.folder), "compiler": cache.compiler,
                "flags": list(cache.compile_flags), "timeout_s": cache.compile_timeout_s}
    return subprocess.Popen(
        [sys.executable, "-m", "sumo_lc.control.compile_solver", json.dumps(settings)],
        stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
        start_new_session=True)


def library_entry_name(cache: SolverCache, key: SolverKey) -> str:
    """The cache entry of the compiled QP data for ``key`` (:func:`data_key`): the key plus
    what the library depends on besides its C source (machine, compiler, flags)."""
    lib_key = key.extended(machine=machine_tag(), compiler=Path(cache.compiler).name,
                           flags=list(cache.compile_flags))
    return lib_key.file_name(QP_DATA_NAME, ".so")


def _since(t0: float) -> float:
    return time.perf_counter() - t0


def _external(cache: SolverCache, lib_name: str) -> ca.Function | None:
    """The QP data function of the cache's library ``lib_name``, None if missing/damaged."""
    path = cache.verified_path(lib_name)
    if path is None:
        return None
    try:
        return ca.external(QP_DATA_NAME, str(path))
    except RuntimeError:
        return None


def _compile(
    cache: SolverCache, lib_name: str, config: MpcConfig, vehicle: VehicleParams
) -> tuple[ca.Function | None, ca.Function | None]:
    """Compile the QP data (C source from the cache, else generated and cached) into the
    cache's library ``lib_name`` and load it: (compiled data or None if the compiler is
    unusable, the SX data function if it had to be built for the C source)."""
    c_name = data_key(config, vehicle).file_name(QP_DATA_NAME, ".c")
    source = cache.read(c_name)
    sx_data = None
    if source is None:
        sx_data = qp_data_function(symbolic_problem(config, vehicle), config)
        generator = ca.CodeGenerator(f"{QP_DATA_NAME}.c", {"with_header": False})
        generator.add(sx_data)
        source = generator.dump().encode()
        cache.write(c_name, source)
    if cache.compile_entry(source, lib_name) is None:
        return None, sx_data
    return _external(cache, lib_name), sx_data


def _has_step_signature(step: ca.Function, config: MpcConfig) -> bool:
    """A sanity check of a deserialized (or injected) function: the inputs and outputs of a
    QP step (an entry of an older, single-output step function fails it)."""
    n_u = 2 * config.control_horizon
    nx = model_state_size(config)
    sizes = [nx, 2, n_u, 4 * config.prediction_horizon, n_u + 1]
    return (
        step.n_in() == len(sizes)
        and step.n_out() == 2
        and [step.nnz_in(k) for k in range(len(sizes))] == sizes
        and step.nnz_out(0) == n_u + 1
        and step.nnz_out(1) == _N_KKT
    )


class MpcController:
    """The tracking MPC: build once, then ``step(state, reference, time_s)`` each period.

    The QP function comes from the disk cache (:func:`load_qp_step`: milliseconds when warm,
    about 1 s to build when cold, plus about 15 s once per machine and settings to compile
    its QP data to C); ``cache=False`` builds it in this process without touching the disk.
    :meth:`step` samples the reference window, calls it once through preallocated buffers
    (no argument conversion), judges what the QP returned (:class:`QpStatus`, counted in
    :attr:`qp_status_counts`) and returns a :class:`ControlOutput`. The controller keeps the
    previous command (for the increment bounds) and the previous solution (warm start and
    fallback) between steps; :meth:`reset` forgets them.
    """

    def __init__(
        self,
        config: MpcConfig,
        vehicle_params: VehicleParams,
        *,
        cache: SolverCache | bool = True,
        qp_step: ca.Function | None = None,
    ) -> None:
        """``cache``: True for :meth:`SolverCache.from_environment`, False for none, or a
        :class:`~sumo_lc.control.solver_cache.SolverCache`. ``qp_step``: a QP step function
        to use instead of loading one (then ``cache`` is not used), with the inputs and
        outputs of :func:`qp_step_function` for these settings, e.g. a test double that
        fails on purpose; ValueError if its signature differs."""
        self.config = config
        self.vehicle_params = vehicle_params
        self.qp_config = cfg = friction_limited(config, vehicle_params)
        """The settings the QP is built with: ``config`` with its bounds within the
        vehicle's friction (:func:`~sumo_lc.control.friction.friction_limited`)."""
        if qp_step is not None:
            if not _has_step_signature(qp_step, cfg):
                raise ValueError("qp_step does not have the inputs and outputs of "
                                 "qp_step_function for this config")
            qp, self.solver_source = qp_step, SolverSource(False, False, 0.0)
        else:
            if cache is True:
                cache = SolverCache.from_environment()
            qp, self.solver_source = load_qp_step(cfg, vehicle_params, cache or None)
        self._qp = qp
        self._observer = (DisturbanceObserver(vehicle_params, cfg.disturbance_time_constant,
                                              cfg.sample_time)
                          if cfg.offset_free else None)
        nc, np_ = cfg.control_horizon, cfg.prediction_horizon
        self._nx = qp.nnz_in(0)
        self._n_plain = self._nx - (DISTURBANCE_SIZE if cfg.offset_free else 0)
        self._n_u = 2 * nc
        self._n_z = self._n_u + 1
        self._u_lo = (-cfg.max_steering_angle, cfg.min_accel)
        self._u_hi = (cfg.max_steering_angle, cfg.max_accel)
        self._du_max = (cfg.max_steering_increment_rad, cfg.max_accel_increment_mps2)
        tol = PRIMAL_TOLERANCE
        self._du_tol = tuple(d + tol for d in self._du_max)
        self._u_lo_tol = tuple(lo - tol for lo in self._u_lo)
        self._u_hi_tol = tuple(hi + tol for hi in self._u_hi)
        self._steps_ahead = cfg.sample_time * np.arange(1, np_ + 1)
        # The QP's arguments and results, bound once to a FunctionBuffer: a step writes them
        # in place and evaluates without CasADi's argument conversion (~0.2 ms a call).
        self._x0 = np.zeros(self._nx)
        self._u_arg = np.zeros(2)
        self._z0 = np.zeros(self._n_z)
        self._du_guess = self._z0[: self._n_u]  # a view: z0 = [du_guess; 0]
        self._ref = np.zeros(4 * np_)
        self._ref_rows = self._ref.reshape(np_, 4).T  # (4, Np) view of vec(ref)
        self._z = np.zeros(self._n_z)
        self._kkt = np.zeros(_N_KKT)
        self._buffer, self._evaluate = qp.buffer()
        for k, arg in enumerate((self._x0, self._u_arg, self._du_guess, self._ref, self._z0)):
            self._buffer.set_arg(k, arg.data)
        self._buffer.set_res(0, self._z.data)
        self._buffer.set_res(1, self._kkt.data)
        self._warm_up()
        self.reset()

    def _warm_up(self) -> None:
        """One throw-away solve (driving straight at 10 m/s), so that the first real step does
        not pay for the solver's memory allocation."""
        self._x0[:] = 0.0
        self._x0[: self._n_plain] = VehicleState.straight(10.0).to_array()[: self._n_plain]
        self._u_arg[:] = 0.0
        self._z0[:] = 0.0
        self._ref_rows[:] = 0.0
        self._ref_rows[0] = 10.0 * self._steps_ahead
        self._ref_rows[3] = 10.0
        self._evaluate()

    # ------------------------------------------------------------------ stepping
    def reset(self) -> None:
        """Forget the previous command and solution (next step starts from the state's
        actuator outputs) and zero the counts."""
        self._u_prev: tuple[float, float] | None = None
        self._du_prev = np.zeros(self._n_u)
        self._shift_left = 0
        self._fallbacks = 0
        self._qp_counts = dict.fromkeys(QpStatus, 0)
        self._disturbance: tuple[float, float] = (0.0, 0.0)
        if self._observer is not None:
            self._observer.reset()

    @property
    def qp_function(self) -> ca.Function:
        """The QP step function: (x0, u_prev, du_guess, vec(ref), z0) -> (z* = [du*; eps*],
        KKT residuals) (:func:`qp_step_function`), for benchmarks and diagnostics."""
        return self._qp

    @property
    def disturbance_estimate(self) -> tuple[float, float]:
        """The disturbance (d_vy [m/s^2], d_r [rad/s^2]) of the last step
        (:mod:`sumo_lc.control.disturbance`); (0, 0) without ``offset_free`` or before a
        step."""
        return self._disturbance

    @property
    def fallback_count(self) -> int:
        """Fallback steps since construction or :meth:`reset`."""
        return self._fallbacks

    @property
    def qp_status_counts(self) -> dict[QpStatus, int]:
        """Steps of each :class:`QpStatus` since construction or :meth:`reset` (every member
        is a key; a copy)."""
        return dict(self._qp_counts)

    @property
    def kkt_residuals(self) -> tuple[float, float, float]:
        """(primal, stationarity, complementarity) residuals of the last QP called
        (:func:`kkt_residuals`), for diagnostics."""
        primal, stationarity, complementarity = self._kkt.tolist()
        return primal, stationarity, complementarity

    def solver_stats(self) -> dict:
        """CasADi's statistics of the last QP call (the conic's own ``success``,
        ``return_status``...), for diagnostics; :meth:`step` does not read them (see the
        module docstring)."""
        return self._buffer.stats()

    def step(self, state: VehicleState, reference: Trajectory, time_s: float, *,
             disturbance: tuple[float, float] | None = None) -> ControlOutput:
        """The command to apply from ``time_s`` for the measured ``state``.

        ``reference`` is the whole planned trajectory (same frame as the state's X/Y); the
        window ``reference.at(time_s + i dt)``, i = 1..Np, is what the QP tracks.
        ``disturbance`` (d_vy [m/s^2], d_r [rad/s^2]), with ``offset_free``: an estimate
        made outside (the latency compensation's observer on the late reports,
        :mod:`sumo_lc.control.delay`) used instead of this controller's own observer, which
        then does not run.
        """
        cfg = self.qp_config
        applied = self._u_prev
        if self._u_prev is None:
            measured = np.nan_to_num([state.steering_rad, state.accel_mps2], nan=0.0)
            lo, hi = self._u_lo, self._u_hi
            self._u_prev = (min(max(float(measured[0]), lo[0]), hi[0]),
                            min(max(float(measured[1]), lo[1]), hi[1]))
        u_prev = self._u_prev
        x0 = (state.vy_mps, state.vx_mps, state.yaw_rad, state.yaw_rate_radps, state.y_m,
              state.x_m, state.steering_rad, state.accel_mps2)[: self._n_plain]
        if self._observer is not None:
            if disturbance is None:
                disturbance = self._observer.update(state, applied)
            self._disturbance = disturbance
            x0 = (*x0, *disturbance)
        n_u = self._n_u

        qp_status, solve_time = QpStatus.NOT_RUN, 0.0
        if all(map(math.isfinite, x0)) and math.isfinite(time_s):
            ref = self._ref_rows
            ref[:] = reference.columns_at(time_s + self._steps_ahead, _WINDOW_COLUMNS)
            turns = round((state.course_rad - ref[2, 0]) / (2 * math.pi))
            ref[2] += 2 * math.pi * turns
            self._x0[:] = x0
            self._u_arg[:] = u_prev
            self._du_guess[: n_u - 2] = self._du_prev[2:]
            self._du_guess[n_u - 2 :] = 0.0
            t0 = time.perf_counter()
            try:
                self._evaluate()
                z = self._z.tolist()
                qp_status = self._judge(z, u_prev)
            except RuntimeError:
                qp_status = QpStatus.NOT_SOLVED
            solve_time = time.perf_counter() - t0
        self._qp_counts[qp_status] += 1

        if qp_status is QpStatus.SOLVED:
            self._du_prev = self._z[:n_u].copy()
            self._shift_left = cfg.control_horizon - 1
            status = SolveStatus.OK
            steer, accel = u_prev[0] + z[0], u_prev[1] + z[1]
        else:
            self._fallbacks += 1
            if self._shift_left > 0:
                self._du_prev = np.concatenate([self._du_prev[2:], np.zeros(2)])
                self._shift_left -= 1
                steer = u_prev[0] + float(self._du_prev[0])
                accel = u_prev[1] + float(self._du_prev[1])
                status = SolveStatus.SHIFTED
            else:
                d_max = self._du_max
                target = (self._curvature_steering(state, reference, time_s),
                          max(-cfg.safe_stop_decel, cfg.min_accel))
                steer = u_prev[0] + min(max(target[0] - u_prev[0], -d_max[0]), d_max[0])
                accel = u_prev[1] + min(max(target[1] - u_prev[1], -d_max[1]), d_max[1])
                self._du_prev = np.zeros(n_u)
                status = SolveStatus.FOLLOW_CURVATURE
        lo, hi = self._u_lo, self._u_hi
        u = (min(max(steer, lo[0]), hi[0]), min(max(accel, lo[1]), hi[1]))
        self._u_prev = u
        return ControlOutput(
            steering_rad=u[0],
            accel_mps2=u[1],
            solve_time_s=solve_time,
            status=status,
            qp_status=qp_status,
            fallback_count=self._fallbacks,
        )

    def _judge(self, z: list[float], u_prev: tuple[float, float]) -> QpStatus:
        """What the QP returned: ``z`` and the KKT residuals in the result buffers."""
        kkt = self._kkt.tolist()
        if not (all(map(math.isfinite, z)) and all(map(math.isfinite, kkt))):
            return QpStatus.NOT_FINITE
        if not self._within_bounds(z, u_prev):
            return QpStatus.OUT_OF_BOUNDS
        primal, stationarity, complementarity = kkt
        if (self._buffer.ret() != 0 or primal > PRIMAL_TOLERANCE
                or stationarity > DUAL_TOLERANCE or complementarity > COMPLEMENTARITY_TOLERANCE):
            return QpStatus.NOT_SOLVED
        return QpStatus.SOLVED

    def _within_bounds(self, z: list[float], u_prev: tuple[float, float]) -> bool:
        """The increments of ``z`` and the commands they make are within their bounds
        (+ :data:`PRIMAL_TOLERANCE`)."""
        d_steer, d_accel = self._du_tol
        lo_steer, lo_accel = self._u_lo_tol
        hi_steer, hi_accel = self._u_hi_tol
        steer, accel = u_prev
        for k in range(0, self._n_u, 2):
            if abs(z[k]) > d_steer or abs(z[k + 1]) > d_accel:
                return False
            steer += z[k]
            accel += z[k + 1]
            if not (lo_steer <= steer <= hi_steer and lo_accel <= accel <= hi_accel):
                return False
        return True

    def _curvature_steering(self, state: VehicleState, reference: Trajectory,
                            time_s: float) -> float:
        """The fallback's steering target: :func:`steady_state_steering_rad` of the
        reference's curvature at ``time_s``, at the measured speed (the reference's if that
        is not finite); 0 if that is not finite either."""
        curvature, ref_speed = reference.columns_at(time_s, ("curvature_1pm", "speed_mps"))[:, 0]
        speed = state.speed_mps if math.isfinite(state.speed_mps) else float(ref_speed)
        target = steady_state_steering_rad(self.vehicle_params, float(curvature), speed)
        return target if math.isfinite(target) else 0.0
