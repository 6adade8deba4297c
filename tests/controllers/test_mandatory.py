"""The mandatory change where the ego's lane ends (:mod:`sumo_lc.controllers.mandatory`):
urgency, relaxed gap acceptance, and the stop before the end, closed forms and properties;
and the closed-loop controller that uses them."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sumo_lc.controllers.bezier import BezierVariable
from sumo_lc.controllers.decision import GapThresholds
from sumo_lc.controllers.interface import (
    EgoBody,
    Neighbour,
    Observation,
    Phase,
    RunSetup,
    Surroundings,
)
from sumo_lc.controllers.mandatory import LaneEnd
from sumo_lc.controllers.quintic import QuinticLaneChange

END = LaneEnd(1000.0)
NOMINAL = GapThresholds(1.0, 1.0, 4.0)
STOPPED_MPS = 1e-3
"""The references brake at the constant deceleration that stops at the margin, recomputed
each period: the speed falls geometrically at the end; below this the ego stands."""


@settings(max_examples=30)
@given(st.floats(0.0, 40.0), st.floats(0.0, 1200.0), st.floats(0.0, 1200.0))
def test_urgency_grows_as_the_end_nears_from_0_to_1(speed: float, a: float, b: float) -> None:
    near, far = max(a, b), min(a, b)  # front positions: nearer the end is further along
    u_near, u_far = END.urgency(near, speed), END.urgency(far, speed)
    assert 0.0 <= u_far <= u_near <= 1.0


def test_urgency_closed_form_and_no_end_no_urgency() -> None:
    v = 25.0
    need = v * 4.0 + v * v / 6.0 + 5.0  # lateral move, comfortable stop, margin
    assert END.needed_m(v) == pytest.approx(need)
    assert END.urgency(1000.0 - need, v) == pytest.approx(1.0)
    assert END.urgency(1000.0 - need - 100.0, v) == pytest.approx(0.5)
    assert END.urgency(1000.0 - need - 200.0, v) == pytest.approx(0.0)
    assert LaneEnd(math.inf).urgency(0.0, v) == 0.0


@settings(max_examples=30)
@given(st.floats(0.0, 1.0))
def test_gap_acceptance_relaxes_linearly_to_half(u: float) -> None:
    relaxed = END.thresholds(NOMINAL, u)
    assert relaxed.min_time_gap_lead_s == pytest.approx(1.0 - 0.5 * u)
    assert relaxed.min_ttc_s == pytest.approx(4.0 * (1.0 - 0.5 * u))
    assert END.thresholds(NOMINAL, 0.0) == NOMINAL


@settings(max_examples=30)
@given(st.floats(1.0, 40.0), st.floats(0.0, 1.5))
def test_the_ego_stops_before_the_end_never_past_it(speed: float, accel: float) -> None:
    """The ego keeps wanting to accelerate (``accel``), the cap brakes it; integrated at the
    control period it stops within the margin's last few centimetres, never past the end."""
    start = END.end_x_m - END.stop_margin_m - speed * speed / (2.0 * 5.5)  # room for 5.5 m/s^2
    x, v, dt = start, speed, 0.02
    for _ in range(int(60.0 / dt)):
        a = END.keep_lane_accel_mps2(x, v, accel)
        assert a >= -END.max_decel_mps2 - 1e-9
        v_next = max(v + a * dt, 0.0)
        x += 0.5 * (v + v_next) * dt
        v = v_next
        if v == 0.0:
            break
    assert v == 0.0
    assert x <= END.end_x_m - END.stop_margin_m + 0.05
    assert x < END.end_x_m


def test_braking_starts_at_the_onset_and_a_late_change_is_not_started() -> None:
    v = 20.0
    onset_room = v * v / (2.0 * END.brake_onset_mps2)
    far = END.end_x_m - END.stop_margin_m - onset_room - 1.0
    assert END.keep_lane_accel_mps2(far, v, 0.7) == 0.7
    near = far + 2.0
    assert END.keep_lane_accel_mps2(near, v, 0.7) == pytest.approx(
        -v * v / (2.0 * (END.end_x_m - END.stop_margin_m - near)))
    assert END.too_late(END.end_x_m - END.stop_margin_m - v * 4.0 + 1.0, v)
    assert not END.too_late(END.end_x_m - END.stop_margin_m - v * 4.0 - 1.0, v)
    assert not LaneEnd(math.inf).too_late(0.0, v)


def _setup(load_case, lane_end_x_m: float) -> RunSetup:
    scenario = load_case("case1_72kmh", "planner.replan_period=0.2")
    return RunSetup(scenario=scenario, step_s=0.02, start_time_s=0.0, end_time_s=60.0,
                    lane_width_m=3.5, speed_limit_mps=36.0, lane_end_x_m=lane_end_x_m)


def _drive(controller, end: float, seconds: float, blocked: bool = False):
    """The controller's references tracked exactly from x = 100 m at 20 m/s, until a change
    starts or the ego stops; the last action and the ego's (x, v)."""
    x, v, dt, t = 100.0, 20.0, 0.02, 0.0
    for step in range(int(seconds / dt)):
        ego = EgoBody(x, 0.0, 0.0, v, 4.6, 1.8, 2.1)
        if blocked:  # a car alongside in the target lane the whole way
            beside = Neighbour("beside", -1.0, v, ego.front_x_m, False, x, 3.5, 0.0, 4.6, 1.8)
            sur = Surroundings(None, beside, None, None, (beside,))
        else:
            sur = Surroundings(None, None, None, None)
        action = controller.step(Observation(step, t, ego, sur))
        if action.phase is Phase.LANE_CHANGE or v < STOPPED_MPS:
            break
        ref = action.reference  # tracked exactly: the speed it asks a period later
        v_next = max(float(np.interp(t + dt, ref.time_s, ref.speed_mps)), 0.0)
        x, t, v = x + 0.5 * (v + v_next) * dt, t + dt, v_next
    return action, x, v


@pytest.mark.parametrize("controller", [
    QuinticLaneChange, pytest.param(BezierVariable, marks=pytest.mark.slow)])  # 1 s
def test_a_lane_end_ahead_never_lets_the_closed_loop_drive_off_it(load_case, controller) -> None:
    """Nobody leads and the target lane is free: the change is wished from the start, the
    lane's end is the obstacle planned past, and the change starts with its lateral move over
    before the end (the quintic baseline at once; the paper's planner, which clears an
    obstacle by its safety circle and finishes its move beyond it, plans around the end
    brought nearer until its footprint has left the lane by the stop point)."""
    end = 400.0
    driver = controller()
    driver.reset(_setup(load_case, lane_end_x_m=end))
    action, _, _ = _drive(driver, end, 40.0)
    assert action.phase is Phase.LANE_CHANGE
    ref = action.reference
    settled = np.flatnonzero(np.abs(ref.y_m - 3.5) < 0.01)
    assert settled.size and float(ref.x_m[settled[0]]) + 2.1 < end
    assert not driver.lane_end.refusal(ref.x_m, ref.y_m, 3.5, 1.8, 2.1)


@pytest.mark.slow  # 2500 controller steps: a second
def test_with_the_target_lane_blocked_the_closed_loop_stops_before_the_lane_end(load_case) -> None:
    """A car alongside in the target lane the whole way: no change may start, and the ego
    driven by its keep-lane references stops before the end."""
    end = 400.0
    controller = BezierVariable()
    controller.reset(_setup(load_case, lane_end_x_m=end))
    action, x, v = _drive(controller, end, 50.0, blocked=True)
    assert action.phase is Phase.KEEP_LANE
    assert v < STOPPED_MPS
    assert x + 2.1 < end  # the front bumper (CoM + 2.1 m) stops before the end
