"""When and how a run ends (:mod:`sumo_lc.cosim.ending`), step by step without SUMO.

:class:`RunEnding` is fed poses, surroundings, actions and MPC steps as the run loop feeds it:

* a collision overrules leaving the road and completion, and names the check that found it
  (``overlap``, ``sumo`` or ``both``);
* a footprint past the road's edge ends the run ``off_road``, a completed one too;
* a controller's give-up and a run of :data:`MAX_CONSECUTIVE_FALLBACKS` MPC fallbacks end a
  run not yet completed (the count restarts on a fresh solution or a step without the MPC),
  and are ignored once it has completed;
* completion: settled in the band for ``settle_time``, then recording on until the follower
  seen at the entry has reached the ego's rear at the entry (:class:`PetWatch`), or for
  ``pet_horizon`` at most;
* :class:`SettleWatch` restarts its clock whenever the ego leaves the settle band.

Times are multiples of a 0.1 s step; the road has two 3.5 m lanes, y = 0 on the ego lane's
centre.
"""

from __future__ import annotations

import math
import re

import numpy as np
import pandas as pd
import pytest
from hypothesis import example, given
from hypothesis import strategies as st

from sumo_lc.config.sections import EgoConfig, SimulationConfig
from sumo_lc.control.mpc import ControlOutput, QpStatus, SolveStatus
from sumo_lc.control.tracking import TrackingSample, initial_state_on
from sumo_lc.controllers.interface import (
    GIVE_UP_OUTCOMES,
    Action,
    EgoBody,
    Neighbour,
    Phase,
    Surroundings,
)
from sumo_lc.cosim.ending import (
    MAX_CONSECUTIVE_FALLBACKS,
    Ending,
    PetWatch,
    RunEnding,
    SettleWatch,
)
from sumo_lc.geometry.frames import RoadEdges
from sumo_lc.kpi.outcomes import CollisionCheck, Outcome
from sumo_lc.planning.trajectory import Trajectory

W = 3.5
"""Lane width = distance between the lane centres [m]."""
EDGES = RoadEdges(-0.5 * W, 1.5 * W)
EGO = EgoConfig()  # 4.6 m x 1.8 m, centre of mass 2.1 m behind the front bumper
HALF_WIDTH_M = 0.5 * EGO.width
STEP_S = 0.1
SIMULATION = SimulationConfig(settle_time=1.0, pet_horizon=3.0, record_after=0.0)
SPEED_MPS = 20.0

_T = np.linspace(0.0, 5.0, 51)
REFERENCE = Trajectory(time_s=_T, x_m=100.0 + SPEED_MPS * _T, y_m=np.zeros_like(_T),
                       heading_rad=np.zeros_like(_T), curvature_1pm=np.zeros_like(_T),
                       speed_mps=np.full_like(_T, SPEED_MPS), ax_mps2=np.zeros_like(_T),
                       ay_mps2=np.zeros_like(_T))
"""Straight on along the ego lane's centre at 20 m/s."""
TRACK = Action.track(REFERENCE, Phase.LANE_CHANGE)
NOBODY = Surroundings(None, None, None, None)
FALLBACKS = (SolveStatus.SHIFTED, SolveStatus.FOLLOW_CURVATURE)


def ego(y_m: float = 0.0, *, t_s: float = 0.0, yaw_rad: float = 0.0) -> EgoBody:
    """The ego at road y ``y_m``, moving on at 20 m/s from x = 100 m at t = 0."""
    return EgoBody(100.0 + SPEED_MPS * t_s, y_m, yaw_rad, SPEED_MPS, EGO.length, EGO.width,
                   EGO.cg_to_front)


def with_follower(body: EgoBody, front_x_m: float, veh_id: str = "f0") -> Surroundings:
    """The target-lane follower ``veh_id`` with its front bumper at road x ``front_x_m``."""
    follower = Neighbour(veh_id, gap_m=body.rear_x_m - front_x_m, speed_mps=25.0,
                         front_x_m=front_x_m)
    return Surroundings(None, None, follower, None)


def mpc_step(time_s: float, status: SolveStatus, fallbacks_so_far: int = 0) -> TrackingSample:
    """One MPC step on the reference, its command obtained as ``status`` says."""
    state = initial_state_on(REFERENCE, time_s)
    ok = status is SolveStatus.OK
    command = ControlOutput(steering_rad=0.0, accel_mps2=0.0 if ok else -2.0,
                            solve_time_s=1e-4, status=status,
                            qp_status=QpStatus.SOLVED if ok else QpStatus.NOT_SOLVED,
                            fallback_count=fallbacks_so_far + (not ok))
    return TrackingSample(time_s, state, 0.0, 0.0, REFERENCE.at(time_s), command, state)


class Drive:
    """Feeds a :class:`RunEnding` step by step as the run loop does, keeping the record
    (time and road pose) that :meth:`RunEnding.final` reads."""

    def __init__(self) -> None:
        self.ending = RunEnding(W, SIMULATION, EDGES)
        self.rows: list[dict[str, float]] = []
        self.action: Action | None = None

    def step(self, t_s: float, body: EgoBody, *, sur: Surroundings = NOBODY,
             sumo_partner: str = "", action: Action = TRACK,
             sample: TrackingSample | None = None) -> bool:
        self.rows.append({"time": t_s, "road_x": body.x_m, "road_y": body.y_m,
                          "road_yaw": body.yaw_rad})
        self.action = action
        return self.ending.stops(t_s, body, body, sur, sumo_partner, action, sample)

    def end(self) -> Ending:
        return self.ending.final(pd.DataFrame(self.rows), self.action)

    @property
    def outcome(self) -> Outcome:
        return self.ending.outcome


def completed_drive() -> tuple[Drive, float]:
    """A run settled on the target lane's centre from t = 0 (its entry, with a follower far
    behind): completed at t = 1 s and still recording for the PET. Returns it and that time."""
    drive = Drive()
    for i in range(11):
        t = i * STEP_S
        body = ego(W, t_s=t)
        stopped = drive.step(t, body, sur=with_follower(body, 0.0))
        assert not stopped
    assert drive.outcome is Outcome.COMPLETED
    return drive, 10 * STEP_S


# ------------------------------------------------------------------------ collision, off-road


def test_a_collision_overrules_leaving_the_road_at_the_same_step():
    drive = Drive()
    assert not drive.step(0.0, ego(0.0))
    off_road = ego(EDGES.left_y_m, t_s=STEP_S)  # half the body past the left edge
    both = Surroundings(None, None, None, "car3")
    assert drive.step(STEP_S, off_road, sur=both)
    assert drive.end() == Ending(Outcome.COLLISION, "car3", CollisionCheck.OVERLAP,
                                 "collision with car3 at t = 0.1 s")


@pytest.mark.parametrize(("ours", "sumos", "partner", "check"), [
    ("car3", "", "car3", CollisionCheck.OVERLAP),
    ("", "car3", "car3", CollisionCheck.SUMO),
    ("car3", "car3", "car3", CollisionCheck.BOTH),
    ("car3", "car7", "car3", CollisionCheck.BOTH),  # two names: our check's
])
def test_the_collision_names_its_partner_and_the_check_that_found_it(ours, sumos, partner,
                                                                     check):
    drive = Drive()
    assert drive.step(0.0, ego(0.0), sur=Surroundings(None, None, None, ours or None),
                      sumo_partner=sumos)
    end = drive.end()
    assert (end.outcome, end.collision_partner, end.collision_check) == (
        Outcome.COLLISION, partner, check)


@example(y_m=EDGES.left_y_m - HALF_WIDTH_M + 0.01)
@example(y_m=EDGES.right_y_m + HALF_WIDTH_M - 0.01)
@example(y_m=W)
@given(y_m=st.floats(-3.0, 7.0))
def test_a_straight_ego_ends_off_road_exactly_when_a_side_is_past_an_edge(y_m):
    past_m = max(EDGES.right_y_m - (y_m - HALF_WIDTH_M), (y_m + HALF_WIDTH_M) - EDGES.left_y_m)
    if abs(past_m) < 1e-9:
        return  # touching the edge line: either verdict is right
    drive = Drive()
    stopped = drive.step(2.5, ego(y_m, t_s=2.5))
    assert stopped == (past_m > 0.0)
    if stopped:
        end = drive.end()
        assert end.outcome is Outcome.OFF_ROAD and end.collision_check is CollisionCheck.NONE
        assert end.detail.startswith("left the road at t = 2.5 s: ")
        reported = re.search(r"the footprint (\d+\.\d\d) m past its edge", end.detail)
        assert reported is not None and float(reported[1]) == pytest.approx(past_m, abs=0.0051)
    else:
        assert drive.outcome is Outcome.TIMEOUT  # nothing decided yet


@pytest.mark.parametrize(("sur", "body", "outcome"), [
    (Surroundings(None, None, None, "car3"), ego(W), Outcome.COLLISION),
    (NOBODY, ego(EDGES.left_y_m), Outcome.OFF_ROAD),
])
def test_a_collision_or_leaving_the_road_ends_even_a_completed_run(sur, body, outcome):
    drive, completed_s = completed_drive()
    assert drive.step(completed_s + STEP_S, body, sur=sur)
    assert drive.end().outcome is outcome


# ------------------------------------------------------------------------ give-up, solver


@pytest.mark.parametrize("outcome", GIVE_UP_OUTCOMES)
def test_a_controller_giving_up_ends_the_run_with_its_outcome_and_note(outcome):
    drive = Drive()
    note = "no feasible plan at the trigger"
    assert not drive.step(0.0, ego(0.0))
    assert drive.step(STEP_S, ego(0.0, t_s=STEP_S), action=Action.give_up(outcome, note))
    assert drive.end() == Ending(outcome, "", CollisionCheck.NONE, note)


@pytest.mark.parametrize("status", FALLBACKS)
def test_a_run_of_fallbacks_ends_the_run_as_a_solver_failure(status):
    drive = Drive()
    for i in range(MAX_CONSECUTIVE_FALLBACKS):
        t = i * STEP_S
        stopped = drive.step(t, ego(0.0, t_s=t), sample=mpc_step(t, status, i))
        assert stopped == (i == MAX_CONSECUTIVE_FALLBACKS - 1), i
    end = drive.end()
    assert end.outcome is Outcome.SOLVER_FAILURE
    assert end.detail == (f"{MAX_CONSECUTIVE_FALLBACKS} MPC fallbacks in a row up to t = 2.4 s "
                          f"(last status {status.value})")


@given(streaks=st.lists(st.integers(0, MAX_CONSECUTIVE_FALLBACKS - 1), max_size=5),
       breaks=st.lists(st.booleans(), min_size=5, max_size=5),
       status=st.sampled_from(FALLBACKS))
def test_a_fresh_solution_or_a_step_without_the_mpc_restarts_the_fallback_count(
        streaks, breaks, status):
    drive = Drive()
    t, fallbacks = 0.0, 0

    def step(sample_status: SolveStatus | None) -> bool:
        nonlocal t, fallbacks
        sample = None if sample_status is None else mpc_step(t, sample_status, fallbacks)
        fallbacks += sample_status in FALLBACKS
        stopped = drive.step(t, ego(0.0, t_s=t), sample=sample)
        t += STEP_S
        return stopped

    for streak, fresh in zip(streaks, breaks, strict=False):
        assert not any(step(status) for _ in range(streak))
        assert not step(SolveStatus.OK if fresh else None)
    assert not any(step(status) for _ in range(MAX_CONSECUTIVE_FALLBACKS - 1))
    assert step(status)
    assert drive.outcome is Outcome.SOLVER_FAILURE


def test_a_give_up_or_a_failing_solver_after_completion_is_ignored():
    drive, completed_s = completed_drive()
    for i in range(1, MAX_CONSECUTIVE_FALLBACKS + 5):
        t = completed_s + i * STEP_S
        body = ego(W, t_s=t)
        assert not drive.step(t, body, sur=with_follower(body, 0.0),
                              sample=mpc_step(t, SolveStatus.SHIFTED, i - 1),
                              action=Action.give_up(Outcome.INFEASIBLE_PLAN, "no plan"))
    assert drive.outcome is Outcome.COMPLETED


# ------------------------------------------------------------------------ completion and PET


def test_a_settled_run_completes_and_records_on_until_the_follower_reaches_the_entry():
    drive = Drive()

    def follower_front_x(t: float) -> float:
        return 60.0 + 25.0 * t  # 25 m/s, 40 m behind the ego's centre at t = 0

    ys = {0: 1.6, 1: 2.0}  # SUMO has the ego's centre past the lane line at t = 0.1 s
    entry = ego(ys[1], t_s=STEP_S)
    stops = []
    for i in range(30):
        t = i * STEP_S
        body = ego(ys.get(i, W), t_s=t)  # settled from t = 0.2 s
        stopped = drive.step(t, body, sur=with_follower(body, follower_front_x(t)))
        stops.append((round(t, 9), stopped, drive.outcome))
        if stopped:
            break
    completed = [t for t, _, outcome in stops if outcome is Outcome.COMPLETED]
    assert completed[0] == pytest.approx(1.2)  # 1 s in the band
    last_t = stops[-1][0]
    assert [t for t, stopped, _ in stops if stopped] == [last_t]
    assert last_t == pytest.approx(1.6)  # its front at 100 m: past the entry's rear, 99.5 m
    assert follower_front_x(last_t - STEP_S) < entry.rear_x_m <= follower_front_x(last_t)
    assert follower_front_x(last_t) < ego(W, t_s=last_t).rear_x_m  # not where the rear is now
    assert drive.end() == Ending(Outcome.COMPLETED, "", CollisionCheck.NONE, "")


def test_a_completed_run_stops_after_the_pet_horizon_whoever_else_passes():
    drive, completed_s = completed_drive()
    stopped_at = None
    for i in range(1, 50):
        t = completed_s + i * STEP_S
        body = ego(W, t_s=t)
        # the follower seen at the entry has gone; another car is past the entry point
        if drive.step(t, body, sur=with_follower(body, body.rear_x_m - 1.0, veh_id="f1")):
            stopped_at = t
            break
    assert stopped_at == pytest.approx(completed_s + SIMULATION.pet_horizon)
    assert drive.end().outcome is Outcome.COMPLETED


def test_without_a_follower_at_the_entry_the_run_stops_on_completing():
    drive = Drive()
    stops = [drive.step(i * STEP_S, ego(W, t_s=i * STEP_S)) for i in range(11)]
    assert stops == [False] * 10 + [True]
    assert drive.end().outcome is Outcome.COMPLETED


# ------------------------------------------------------------------------ the settle watch


@st.composite
def poses(draw) -> tuple[bool, EgoBody]:
    """Whether a pose is in the settle band (0.1 m, 1 deg around the target lane's centre),
    and the pose, kept 0.01 m and 0.1 deg clear of the band's limits."""
    inside = draw(st.booleans())
    if inside:
        dy, yaw = draw(st.floats(-0.09, 0.09)), draw(st.floats(-0.9, 0.9))
    elif draw(st.booleans()):
        dy = draw(st.floats(0.11, 2.0)) * draw(st.sampled_from([-1.0, 1.0]))
        yaw = draw(st.floats(-0.9, 0.9))
    else:
        dy = draw(st.floats(-0.3, 0.3))
        yaw = draw(st.floats(1.1, 10.0)) * draw(st.sampled_from([-1.0, 1.0]))
    return inside, ego(W + dy, yaw_rad=math.radians(yaw))


@example(steps=[(True, ego(W))] * 4 + [(False, ego(W + 0.2))] + [(True, ego(W))] * 6)
@given(steps=st.lists(poses(), max_size=40))
def test_the_settle_watch_is_done_once_the_ego_has_held_the_band_since_it_last_entered(steps):
    hold_steps = 5
    watch = SettleWatch(W, settle_time_s=hold_steps * STEP_S)
    entered_at = None
    for i, (inside, body) in enumerate(steps):
        entered_at = (i if entered_at is None else entered_at) if inside else None
        expected = entered_at is not None and i - entered_at >= hold_steps
        assert watch.done(i * STEP_S, body) == expected, i


def test_the_pet_watch_is_not_done_while_the_run_has_not_completed():
    """A follower is watched since the entry; before completion the horizon has no start, so
    the watch keeps recording (it used to add the horizon to a missing completion time)."""
    watch = PetWatch(horizon_s=2.0, conflict_x_m=10.0, follower_id="f")
    assert not watch.done(5.0)
    watch.completed(5.0)
    assert not watch.done(6.0)
    assert watch.done(7.0)


# --------------------------------------------------------------------------- the lane's end


def test_driving_past_the_end_of_the_ego_s_lane_ends_the_run_off_lane_end():
    """The ego's lane ends at x = 150 m: still in it, the run ends once the front bumper is
    more than the tolerance past the end; in the target lane beside it, never."""
    drive = Drive()
    drive.ending = RunEnding(W, SIMULATION, EDGES, lane_end_x_m=150.0)
    front = EGO.cg_to_front
    assert not drive.step(0.0, ego(0.0, t_s=(150.0 - front - 100.0) / SPEED_MPS))
    assert drive.step(0.1, ego(0.0, t_s=(150.2 - front - 100.0) / SPEED_MPS))
    assert drive.outcome is Outcome.OFF_LANE_END
    assert drive.end().detail.startswith("drove off the end of its lane at t = 0.1 s")
    beside = Drive()
    beside.ending = RunEnding(W, SIMULATION, EDGES, lane_end_x_m=150.0)
    assert not beside.step(0.0, ego(W, t_s=3.0))
    assert beside.outcome is not Outcome.OFF_LANE_END
