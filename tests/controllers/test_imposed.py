"""The braking an option of the closed loop imposes on the vehicles behind the ego, and how the
options are ranked by it: the Krauss safe speed against its closed form, the prediction
against a hand-stepped Krauss follower, and the ranking's order of severities."""

from __future__ import annotations

import dataclasses
import math

import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from sumo_lc.config.sections import MonitorConfig
from sumo_lc.controllers import monitor
from sumo_lc.controllers.closed_loop import (
    EXCESS_TOLERANCE_MPS,
    Braking,
    ChangeOption,
    Imposed,
    Mode,
    Risk,
    choose_option,
    imposed_behind,
)
from sumo_lc.controllers.interface import EgoBody, Neighbour, Observation, Surroundings
from sumo_lc.controllers.references import keep_lane_reference
from sumo_lc.planning.trajectory import Trajectory

W = 3.5


@given(speed=st.floats(0.0, 50.0), leader=st.floats(0.0, 50.0), decel=st.floats(1.0, 9.0),
       tau=st.floats(0.1, 2.0))
@settings(max_examples=80, deadline=None)
def test_the_krauss_safe_speed_is_its_own_secure_gap_inverted(speed, leader, decel, tau):
    # v tau + v^2 / (2 b) = gap + v_l^2 / (2 b): the secure gap of a speed gives that speed back
    gap = speed * tau + (speed * speed - leader * leader) / (2.0 * decel)
    assume(gap >= 0.0)
    safe = monitor.krauss_safe_speed_mps(gap, leader, decel, tau)
    assert safe == pytest.approx(speed, abs=1e-6)
    assert monitor.krauss_safe_speed_mps(gap + 1.0, leader, decel, tau) > safe


def _ego_in_lane(lane_y_m: float, speed_mps: float) -> tuple[EgoBody, Trajectory]:
    ego = EgoBody(100.0, lane_y_m, 0.0, speed_mps, 4.6, 1.8, 2.1)
    return ego, keep_lane_reference(0.0, ego.x_m, speed_mps, 0.0, speed_mps, lane_y_m)


def _behind(ego: EgoBody, gap_m: float, speed_mps: float, y_m: float) -> Neighbour:
    front = ego.rear_x_m - gap_m
    return Neighbour("f", gap_m, speed_mps, front, True, front - 2.3, y_m, 0.0, 4.6, 1.8,
                     False, decel_mps2=4.5, emergency_decel_mps2=9.0)


def _stepped_krauss(gap_m: float, speed_mps: float, ego_speed_mps: float, horizon_s: float,
                    dt_s: float = 0.1) -> float:
    """A Krauss follower stepped by hand behind an ego at constant speed: its strongest
    braking, capped at 9 m/s^2 [m/s^2]."""
    v, gap, worst = speed_mps, gap_m, 0.0
    for _ in range(round(horizon_s / dt_s)):
        safe = -4.5 + math.sqrt(4.5 ** 2 + ego_speed_mps ** 2 + 9.0 * (gap - 2.5))
        nxt = max(min(v, safe), v - 9.0 * dt_s, 0.0)
        worst = max(worst, (v - nxt) / dt_s)
        gap += (ego_speed_mps - nxt) * dt_s
        v = nxt
    return worst


@pytest.mark.parametrize("gap_m, speed_mps", [(30.0, 20.0), (60.0, 30.0), (40.0, 30.0),
                                              (15.0, 20.0), (80.0, 35.0)])
def test_the_imposed_braking_is_a_krauss_follower_stepped_by_hand(gap_m, speed_mps):
    ego, ref = _ego_in_lane(W, 20.0)
    config = MonitorConfig()
    asked = monitor.imposed_braking(ref, 0.0, ego, _behind(ego, gap_m, speed_mps, W), W,
                                    config)
    expected = _stepped_krauss(gap_m, speed_mps, 20.0, config.horizon)
    assert asked.braking_mps2 == pytest.approx(expected, rel=1e-6, abs=1e-6)
    if expected <= 4.5:
        assert asked.excess_mps == 0.0


def test_a_follower_whose_lane_the_ego_never_enters_is_asked_nothing():
    ego, ref = _ego_in_lane(0.0, 20.0)
    asked = monitor.imposed_braking(ref, 0.0, ego, _behind(ego, 5.0, 40.0, W), W,
                                    MonitorConfig())
    assert asked == monitor.Imposition(0.0, 0.0)


def test_a_follower_that_cannot_stop_behind_the_ego_collides():
    ego, ref = _ego_in_lane(W, 10.0)
    asked = monitor.imposed_braking(ref, 0.0, ego, _behind(ego, 5.0, 40.0, W), W,
                                    MonitorConfig())
    assert asked.braking_mps2 == math.inf and asked.excess_mps == math.inf


def _option(name: str, margin: float, braking: Braking = Braking.NORMAL, excess: float = 0.0,
            ahead_gap: float = math.inf) -> ChangeOption:
    ref = keep_lane_reference(0.0, 0.0, 20.0, 0.0, 20.0)
    decel = {Braking.NORMAL: 2.0, Braking.EMERGENCY: 8.0, Braking.BEYOND: math.inf}[braking]
    return ChangeOption(name, Mode.CANCEL, ref, None, margin, True, "",
                        Imposed(decel, "f", braking, excess), ahead_gap)


def test_options_are_ranked_by_what_they_risk_then_by_margin_or_excess():
    # nobody braking beyond normal and the margin ahead kept: the first such, whatever else
    assert choose_option([_option("a", 0.2), _option("b", 9.0)]).name == "a"
    assert choose_option([_option("a", 9.0, Braking.EMERGENCY, 1.0),
                          _option("b", 0.5)]).name == "b"
    # beyond normal braking behind, the margin ahead kept: the least speed shed beyond it,
    # before any option that loses the margin ahead
    assert choose_option([_option("a", 9.0, Braking.EMERGENCY, 6.0),
                          _option("b", 1.0, Braking.EMERGENCY, 5.0),
                          _option("c", -0.6)]).name == "b"
    # the margin ahead lost everywhere, no collision: the largest margin (ties: the first)
    assert choose_option([_option("a", -3.0), _option("b", -1.0),
                          _option("c", -0.7)]).name == "b"
    # ... of those asking least of the vehicles behind
    assert choose_option([_option("a", -0.7, Braking.EMERGENCY, 10.0),
                          _option("b", -1.1)]).name == "b"
    assert _option("nan", math.nan).risk is Risk.MARGIN_LOST
    # a collision ahead or behind is the last resort; among them the least overlap ahead
    assert choose_option([_option("a", 9.0, ahead_gap=-0.1),
                          _option("b", -2.0, Braking.EMERGENCY, 5.0)]).name == "b"
    assert choose_option([_option("a", 9.0, ahead_gap=-3.0),
                          _option("b", -2.0, Braking.BEYOND, math.inf, ahead_gap=-1.0)]
                         ).name == "b"


_RISKY = st.builds(
    _option, st.sampled_from("abcd"), st.floats(-5.0, 5.0) | st.just(math.inf),
    st.sampled_from(list(Braking)), st.floats(0.0, 20.0),
    st.floats(-2.0, 5.0) | st.just(math.inf))


@given(options=st.lists(_RISKY, min_size=1, max_size=5), feasible=st.lists(st.booleans(),
                                                                            min_size=5,
                                                                            max_size=5))
@settings(max_examples=150, deadline=None)
def test_the_chosen_option_is_allowed_when_any_is_and_risks_least(options, feasible):
    options = [dataclasses.replace(o, feasible=f)
               for o, f in zip(options, feasible[:len(options)], strict=True)]
    chosen = choose_option(options)
    allowed = [o for o in options if o.feasible] or options
    assert chosen in allowed
    assert chosen.risk == min(o.risk for o in allowed)


@given(near=st.floats(3.0, 150.0), further=st.floats(0.0, 50.0), speed=st.floats(0.0, 45.0),
       faster=st.floats(0.0, 10.0))
@settings(max_examples=60, deadline=None)
def test_imposed_braking_falls_with_the_gap_and_rises_with_the_speed(near, further, speed,
                                                                     faster):
    ego, ref = _ego_in_lane(W, 20.0)
    config = MonitorConfig()

    def braking(gap_m: float, speed_mps: float) -> float:
        return monitor.imposed_braking(ref, 0.0, ego, _behind(ego, gap_m, speed_mps, W), W,
                                       config).braking_mps2

    # monotone up to the 0.1 s steps' rounding (a few mm/s^2 where the braking begins)
    step = 0.05
    here = braking(near, speed)
    assert here <= 9.0 + 1e-9 or here == math.inf  # its emergencyDecel, or a collision
    assert braking(near + further, speed) <= here + step
    assert braking(near, speed + faster) >= here - step


@pytest.mark.parametrize("lateral_speed_mps, asked", [(math.nan, False), (0.3, False),
                                                       (1.0, True)])
def test_a_vehicle_moving_in_behind_is_predicted_from_its_lateral_motion(lateral_speed_mps,
                                                                        asked):
    # the ego keeps the target lane at 20 m/s; a car 20 m behind in the lane beside it at
    # 30 m/s, moving towards the ego's lane at 1 m/s, is in it after 1.75 s and must brake
    ego, ref = _ego_in_lane(W, 20.0)
    car = dataclasses.replace(_behind(ego, 20.0, 30.0, 0.0), lateral_speed_mps=lateral_speed_mps)
    braking = monitor.imposed_braking(ref, 0.0, ego, car, W, MonitorConfig()).braking_mps2
    assert (braking > 0.0) is asked


@pytest.mark.parametrize("gap_m, braking", [(90.0, Braking.NORMAL), (80.0, Braking.NORMAL),
                                             (70.0, Braking.EMERGENCY), (5.0, Braking.BEYOND)])
def test_the_class_of_braking_asked_tolerates_a_blip_beyond_normal(gap_m, braking):
    # a 30 m/s follower behind the ego at 20 m/s in its lane: at 80 m its Krauss response
    # brakes one 0.1 s step at 9 m/s^2 (0.45 m/s beyond its decel: within the tolerance), at
    # 70 m three (1.35 m/s: emergency braking), at 5 m it cannot stop behind the ego
    ego, ref = _ego_in_lane(W, 20.0)
    follower = _behind(ego, gap_m, 30.0, W)
    obs = Observation(0, 0.0, ego, Surroundings(None, None, follower, None, (follower,)))
    imposed = imposed_behind(ref, obs, W, MonitorConfig())
    assert imposed.braking is braking
    assert (imposed.excess_mps < EXCESS_TOLERANCE_MPS) is (braking is Braking.NORMAL)
