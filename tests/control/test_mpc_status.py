"""The MPC judges its QP by the QP's own KKT residuals, counts what it finds, and falls back on
the reference's curvature.

QP failures are forced honestly: NaN in the reference (non-finite QP data), the real QP data
with daqp stopped after one iteration (``solver_options``), or a constant answer, injected
through ``MpcController(..., qp_step=...)``. The plant is the real one (nonlinear tyres).
"""

from __future__ import annotations

import dataclasses
import math

import casadi as ca
import numpy as np
import pytest
from _references import LANE_WIDTH_M, case
from hypothesis import given, settings
from hypothesis import strategies as st

from sumo_lc.config.sections import EgoConfig
from sumo_lc.control.config import MpcConfig
from sumo_lc.control.mpc import (
    COMPLEMENTARITY_TOLERANCE,
    DUAL_TOLERANCE,
    PRIMAL_TOLERANCE,
    QP_DATA_NAME,
    MpcController,
    QpStatus,
    SolveStatus,
    kkt_residuals,
    model_state_size,
    qp_step_function,
)
from sumo_lc.control.tracking import initial_state_on, track
from sumo_lc.planning.trajectory import Trajectory
from sumo_lc.vehicle.params import VehicleParams, VehicleState
from sumo_lc.vehicle.plant import VehiclePlant

VEHICLE = VehicleParams()
CONFIG = MpcConfig()
DT = CONFIG.sample_time
LANE_MARGIN_M = 0.5 * (LANE_WIDTH_M - EgoConfig().width)
"""Offset of the CoM from the lane centre at which the body reaches the lane marking [m]."""
FOLLOW_BOUND_M = 0.1
"""Stated bound on the distance from the curve's centre line with a 1 s QP failure [m]."""


@pytest.fixture(scope="module")
def real_step() -> ca.Function:
    return MpcController(CONFIG, VEHICLE).qp_function


@pytest.fixture(scope="module")
def stopped_early(real_step: ca.Function) -> ca.Function:
    """The real QP data, with daqp stopped after one iteration: not the QP's optimum."""
    data = real_step.find_function(QP_DATA_NAME)
    return qp_step_function(data, CONFIG, solver_options={"daqp": {"iter_limit": 1}})


def failing_while(step: ca.Function, broken: ca.Function, x_lo_m: float,
                  x_hi_m: float) -> ca.Function:
    """A QP step function that answers as ``broken`` while the reference window starts at
    x_lo_m <= X < x_hi_m (the first entry of its ``vec(ref)`` input), as ``step`` elsewhere."""
    args = [ca.MX.sym(f"a{k}", step.sparsity_in(k)) for k in range(step.n_in())]
    x_first = args[3][0]
    failing = ca.logic_and(x_first >= x_lo_m, x_first < x_hi_m)
    outs = [ca.if_else(failing, b, s) for b, s in zip(broken(*args), step(*args), strict=True)]
    return ca.Function(step.name(), args, outs)


def constant_step(z: np.ndarray) -> ca.Function:
    """A QP step function that always answers ``z`` with zero KKT residuals."""
    shape = [model_state_size(CONFIG), 2, 2 * CONFIG.control_horizon,
             4 * CONFIG.prediction_horizon, z.size]
    args = [ca.MX.sym(f"a{k}", n) for k, n in enumerate(shape)]
    return ca.Function("mpc_step", args, [ca.DM(z) + 0 * args[4], ca.DM.zeros(3)])


def circle(radius_m: float, speed_mps: float, duration_s: float) -> Trajectory:
    """Constant speed on a left-hand circle of ``radius_m`` from the origin along +x."""
    t = np.arange(0.0, duration_s + 1.0, 0.01)
    s = speed_mps * t
    ones = np.ones_like(t)
    return Trajectory(t, radius_m * np.sin(s / radius_m), radius_m * (1 - np.cos(s / radius_m)),
                      s / radius_m, ones / radius_m, speed_mps * ones, 0 * t,
                      speed_mps**2 / radius_m * ones)


class SteeringToZero(MpcController):
    """The fallback as it was: once the shifted moves run out, steer to 0 (and brake)."""

    def _curvature_steering(self, state: VehicleState, reference: Trajectory,
                            time_s: float) -> float:
        return 0.0


# ------------------------------------------------------------------------------- residuals
@settings(max_examples=40, deadline=None)
@given(st.lists(st.floats(-3.0, 3.0), min_size=7, max_size=7),
       st.floats(0.05, 1.0), st.lists(st.floats(-1.0, 1.0), min_size=2, max_size=2))
def test_kkt_residuals_vanish_at_the_optimum_and_only_there(data: list[float], bound: float,
                                                             step: list[float]) -> None:
    """A convex QP in 2 variables with one constraint and bounds, solved by daqp: residuals
    within the tolerances at its answer; moved away (same multipliers), not."""
    m = np.array(data[:4]).reshape(2, 2)
    h = ca.DM(m @ m.T + 0.5 * np.eye(2))
    g, a = ca.DM(data[4:6]), ca.DM([[1.0, data[6]]])
    lba, uba, lbx, ubx = ca.DM(-bound), ca.DM(bound), ca.DM([-1.0, -ca.inf]), ca.DM([1.0, 2.0])
    qp = ca.conic("q", "daqp", {"h": h.sparsity(), "a": a.sparsity()})
    sol = qp(h=h, g=g, a=a, lba=lba, uba=uba, lbx=lbx, ubx=ubx)
    z, lam_a, lam_x = sol["x"], sol["lam_a"], sol["lam_x"]
    primal, stationarity, complementarity = np.asarray(
        kkt_residuals(h, g, a, lba, uba, lbx, ubx, z, lam_a, lam_x)).ravel()
    assert primal <= PRIMAL_TOLERANCE
    assert stationarity <= DUAL_TOLERANCE
    assert complementarity <= COMPLEMENTARITY_TOLERANCE
    dz = ca.DM(step)
    if float(ca.norm_inf(dz)) >= 0.1:
        moved = np.asarray(kkt_residuals(h, g, a, lba, uba, lbx, ubx, z + dz, lam_a,
                                         lam_x)).ravel()
        assert moved[1] > DUAL_TOLERANCE  # H dz != 0: no longer stationary


@pytest.mark.parametrize("which", range(10))
def test_a_nan_anywhere_makes_every_residual_nan(which: int) -> None:
    """CasADi's fmax / mmax / norm_inf drop NaN operands; the residuals must not (an infinite
    bound is legitimate, a NaN one is not), evaluated as DM and through an MX function."""
    inf = math.inf
    args = [ca.DM([[2.0, 0.5], [0.5, 1.0]]), ca.DM([0.1, -1.0]), ca.DM([[1.0, 1.0]]),
            ca.DM(-inf), ca.DM(1.0), ca.DM([-1.0, -1.0]), ca.DM([1.0, inf]), ca.DM([0.1, 0.2]),
            ca.DM(0.0), ca.DM([0.0, 0.0])]
    symbols = [ca.MX.sym(f"a{k}", x.sparsity()) for k, x in enumerate(args)]
    through_mx = ca.Function("kkt", symbols, [kkt_residuals(*symbols)])
    assert np.all(np.isfinite(np.asarray(through_mx(*args))))
    bad = ca.DM(args[which])
    bad[0] = math.nan
    args[which] = bad
    assert np.all(np.isnan(np.asarray(kkt_residuals(*args))))
    assert np.all(np.isnan(np.asarray(through_mx(*args))))


def test_the_solvers_answers_are_judged_solved() -> None:
    """OSQP, the least exact plugin (ADMM, eps 1e-7), passes the tolerances along a lane
    change (a short-horizon controller: it builds in 0.1 s)."""
    small = MpcConfig(prediction_horizon=4, control_horizon=1, qp_solver="osqp")
    ctrl = MpcController(small, VEHICLE)
    ref = case("20mps_variable")
    state = dataclasses.replace(initial_state_on(ref), y_m=0.3)
    outs = [ctrl.step(state, ref, 0.5 + DT * k) for k in range(10)]
    assert {o.qp_status for o in outs} == {QpStatus.SOLVED}
    assert ctrl.qp_status_counts[QpStatus.SOLVED] == 10
    assert all(0.0 <= r <= 1e-6 for r in ctrl.kkt_residuals)


# ------------------------------------------------------------------------------- counting
def test_a_qp_stopped_early_is_not_solved_and_counted(stopped_early: ca.Function) -> None:
    """daqp stopped after one iteration answers du = 0: finite and within every bound (what
    the finiteness-and-bounds check accepted as a solution) but not stationary."""
    ctrl = MpcController(CONFIG, VEHICLE, qp_step=stopped_early)
    ref = case("20mps_constant")
    state = dataclasses.replace(initial_state_on(ref), y_m=0.3)
    out = ctrl.step(state, ref, 0.5)
    assert out.qp_status is QpStatus.NOT_SOLVED and out.fallback
    assert ctrl.kkt_residuals[1] > DUAL_TOLERANCE
    for k in range(1, 30):
        out = ctrl.step(state, ref, 0.5 + DT * k)
        assert out.qp_status is not QpStatus.SOLVED
    counts = ctrl.qp_status_counts
    assert sum(counts.values()) == 30 and counts[QpStatus.SOLVED] == 0
    # which failure a repeated stopped-early QP reports after the first (not solved, out of
    # bounds, or NaN) depends on whether its data run compiled or in CasADi's VM (the
    # compiled library appears once the background build is done): never solved, always
    # counted, always a fallback
    assert out.fallback_count == 30
    ctrl.reset()
    assert set(ctrl.qp_status_counts.values()) == {0}


def test_non_finite_qp_data_and_out_of_bounds_answers_are_counted() -> None:
    ref = case("20mps_constant")
    t = ref.time_s
    poisoned = dataclasses.replace(ref, x_m=np.where((t > 1.0) & (t < 1.5), np.nan, ref.x_m))
    ctrl = MpcController(CONFIG, VEHICLE)
    statuses = [ctrl.step(initial_state_on(ref, DT * k), poisoned, DT * k).qp_status
                for k in range(100)]
    assert statuses[0] is QpStatus.SOLVED
    counts = ctrl.qp_status_counts
    assert counts[QpStatus.NOT_FINITE] > 0 and counts[QpStatus.SOLVED] > 0
    assert counts[QpStatus.NOT_FINITE] + counts[QpStatus.SOLVED] == 100
    too_far = np.full(2 * CONFIG.control_horizon + 1, 1.0)  # 1 rad, 1 m/s^2 a period
    wild = MpcController(CONFIG, VEHICLE, qp_step=constant_step(too_far))
    out = wild.step(initial_state_on(ref), ref, 0.0)
    assert out.qp_status is QpStatus.OUT_OF_BOUNDS
    assert wild.qp_status_counts[QpStatus.OUT_OF_BOUNDS] == 1
    with pytest.raises(ValueError, match="qp_step"):
        MpcController(CONFIG, VEHICLE, qp_step=constant_step(too_far[:-1]))


def test_the_qp_status_is_a_column_of_the_timeseries() -> None:
    ref = case("10mps_constant")
    ts = track(ref, VEHICLE, CONFIG, duration_s=0.2).timeseries
    assert list(ts["qp_status"]) == [QpStatus.SOLVED.value] * len(ts)


# ------------------------------------------------------------------------------- fallback
@pytest.mark.parametrize(("radius_m", "zero_steer_leaves_the_lane"), [(300.0, False),
                                                                       (200.0, True)])
def test_the_fallback_keeps_the_ego_in_its_lane_on_a_curve(
        real_step: ca.Function, stopped_early: ca.Function, radius_m: float,
        zero_steer_leaves_the_lane: bool) -> None:
    """20 m/s on a circle, the QP not solved for 1 s (t in [2, 3) s): following the
    reference's curvature stays within FOLLOW_BOUND_M of the centre line (5.6 and 8.3 cm,
    after the failure: the ego then lags the time-indexed reference); steering to 0, as the
    fallback did, strays 0.63 m (R 300 m) and 1.04 m (R 200 m: the body crosses the lane
    marking)."""
    speed, duration = 20.0, 6.0
    ref = circle(radius_m, speed, duration)
    x_at = lambda t: radius_m * math.sin(speed * t / radius_m)  # noqa: E731
    # the window starts one period ahead: failing for the steps t = 2.00 .. 2.98 s
    qp = failing_while(real_step, stopped_early, x_at(2.0 + 0.5 * DT), x_at(3.0 + 0.5 * DT))
    worst = {}
    for kind in (MpcController, SteeringToZero):
        ctrl = kind(CONFIG, VEHICLE, qp_step=qp)
        plant = VehiclePlant(VEHICLE, initial_state_on(ref), dt_s=DT)
        offsets, statuses = [], []
        for k in range(round(duration / DT)):
            s = plant.state
            offsets.append(abs(math.hypot(s.x_m, s.y_m - radius_m) - radius_m))
            out = ctrl.step(s, ref, DT * k)
            statuses.append(out.status)
            plant.step(out.steering_rad, out.accel_mps2)
        failing = range(round(2.0 / DT), round(3.0 / DT))
        assert [statuses[k] for k in failing] == (
            [SolveStatus.SHIFTED] * (CONFIG.control_horizon - 1)
            + [SolveStatus.FOLLOW_CURVATURE] * (len(failing) - CONFIG.control_horizon + 1))
        assert ctrl.fallback_count == len(failing)
        worst[kind] = max(offsets)
    assert worst[MpcController] < FOLLOW_BOUND_M
    assert worst[SteeringToZero] > 5 * FOLLOW_BOUND_M
    assert (worst[SteeringToZero] > LANE_MARGIN_M) is zero_steer_leaves_the_lane
