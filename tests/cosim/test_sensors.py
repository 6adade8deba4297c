"""The sensor model (noise statistics, consistent gaps, exact latency, seeding, the perfect
path) and a noisy, late run in real SUMO that is the same run on the same seed."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sumo_lc.config.sections import PerceptionConfig
from sumo_lc.controllers.interface import EgoBody, Neighbour, Surroundings
from sumo_lc.cosim.sensors import Sensors
from sumo_lc.kpi.run import WALL_CLOCK_FIELDS
from sumo_lc.vehicle.params import VehicleState

STEP_S = 0.02
EGO = EgoBody(x_m=100.0, y_m=0.3, yaw_rad=0.02, speed_mps=20.0, length_m=4.8, width_m=1.9,
              cg_to_front_m=1.3)
LEADER = Neighbour("leader", gap_m=24.0, speed_mps=15.0, front_x_m=129.8, x_m=127.4, y_m=0.0,
                   yaw_rad=0.0, length_m=4.8, width_m=1.9)
TARGET_LEADER = Neighbour("a", gap_m=40.0, speed_mps=25.0, front_x_m=145.8,
                          overlaps_laterally=False, x_m=143.4, y_m=3.5, yaw_rad=0.0,
                          length_m=4.8, width_m=1.9)
TARGET_FOLLOWER = Neighbour("b", gap_m=30.0, speed_mps=27.0, front_x_m=66.5,
                            overlaps_laterally=False, x_m=64.1, y_m=3.5, yaw_rad=0.0,
                            length_m=4.8, width_m=1.9)
SURROUNDINGS = Surroundings(LEADER, TARGET_LEADER, TARGET_FOLLOWER, None)
PLANT = VehicleState(vy_mps=0.1, vx_mps=20.0, yaw_rad=0.02, yaw_rate_radps=0.05, y_m=0.3,
                     x_m=100.0, steering_rad=0.01, accel_mps2=-0.5)
NOISY = PerceptionConfig(position_noise=0.3, speed_noise=0.2, heading_noise=0.02)


def sensors(seed: int = 0, **config: float) -> Sensors:
    return Sensors(PerceptionConfig(**config), seed, STEP_S)


def errors(config: PerceptionConfig, seed: int, n: int) -> dict[str, np.ndarray]:
    """Sensed minus true of each reported quantity over ``n`` periods."""
    s = Sensors(config, seed, STEP_S)
    reports = [s.sense(EGO, SURROUNDINGS, PLANT, time_s=k * STEP_S) for k in range(n)]
    out = {}
    for who, true, pick in (("ego", EGO, lambda r: r.ego),
                            ("leader", LEADER, lambda r: r.surroundings.leader),
                            ("follower", TARGET_FOLLOWER,
                             lambda r: r.surroundings.target_follower)):
        for field in ("x_m", "y_m", "yaw_rad", "speed_mps"):
            out[f"{who}_{field}"] = np.array([getattr(pick(r), field) for r in reports]) \
                - getattr(true, field)
    return out


def test_perfect_sensors_hand_back_the_very_objects():
    s = sensors()
    assert s.perfect
    for k in range(3):
        r = s.sense(EGO, SURROUNDINGS, PLANT, time_s=k * STEP_S)
        assert r.ego is EGO and r.surroundings is SURROUNDINGS and r.plant is PLANT
        assert r.time_s == k * STEP_S
    assert s.sense(EGO, SURROUNDINGS, time_s=0.0).plant is None


def test_noise_has_the_configured_mean_and_sigma():
    n = 4000
    e = errors(NOISY, seed=3, n=n)
    sigma = {"x_m": NOISY.position_noise, "y_m": NOISY.position_noise,
             "yaw_rad": NOISY.heading_noise, "speed_mps": NOISY.speed_noise}
    for name, err in e.items():
        s = sigma[name.split("_", 1)[1]]
        assert abs(err.mean()) < 4 * s / math.sqrt(n), name
        assert err.std() == pytest.approx(s, rel=0.05), name
    assert abs(np.corrcoef(e["ego_x_m"], e["leader_x_m"])[0, 1]) < 0.1  # independent draws


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), position=st.floats(0.0, 5.0),
       heading=st.floats(0.0, 0.5))
def test_gaps_and_bumpers_move_with_the_noisy_positions(seed, position, heading):
    s = Sensors(PerceptionConfig(position_noise=position, heading_noise=heading), seed, STEP_S)
    alongside = dataclasses.replace(TARGET_LEADER, gap_m=-1.0)
    r = s.sense(EGO, Surroundings(LEADER, alongside, TARGET_FOLLOWER, None), time_s=0.0)
    ego_dx = r.ego.x_m - EGO.x_m
    lead, follow = r.surroundings.leader, r.surroundings.target_follower
    assert lead.front_x_m - LEADER.front_x_m == pytest.approx(lead.x_m - LEADER.x_m, abs=1e-9)
    assert lead.gap_m - LEADER.gap_m == pytest.approx(lead.x_m - LEADER.x_m - ego_dx, abs=1e-9)
    assert follow.gap_m - TARGET_FOLLOWER.gap_m == pytest.approx(
        ego_dx - (follow.x_m - TARGET_FOLLOWER.x_m), abs=1e-9)
    assert r.surroundings.target_leader.gap_m == -1.0  # alongside: still blocks the change
    assert r.surroundings.collision_partner is None
    assert (lead.veh_id, lead.overlaps_laterally) == (LEADER.veh_id, LEADER.overlaps_laterally)


def test_the_mpc_sees_the_egos_noise_and_exact_imu_and_actuators():
    r = Sensors(NOISY, 11, STEP_S).sense(EGO, SURROUNDINGS, PLANT, time_s=0.0)
    p = r.plant
    assert p.x_m - PLANT.x_m == r.ego.x_m - EGO.x_m != 0.0
    assert p.y_m - PLANT.y_m == r.ego.y_m - EGO.y_m != 0.0
    assert p.yaw_rad - PLANT.yaw_rad == pytest.approx(r.ego.yaw_rad - EGO.yaw_rad, abs=1e-15)
    assert p.vx_mps - PLANT.vx_mps == pytest.approx(r.ego.speed_mps - EGO.speed_mps)
    assert (p.vy_mps, p.yaw_rate_radps, p.steering_rad, p.accel_mps2) == (
        PLANT.vy_mps, PLANT.yaw_rate_radps, PLANT.steering_rad, PLANT.accel_mps2)


@settings(max_examples=40, deadline=None)
@given(latency=st.integers(0, 8), periods=st.integers(1, 20), noisy=st.booleans())
def test_a_report_is_handed_out_exactly_latency_periods_later(latency, periods, noisy):
    noise = {"position_noise": 0.5} if noisy else {}
    late, prompt = sensors(5, latency_steps=latency, **noise), sensors(5, **noise)
    bodies = [dataclasses.replace(EGO, x_m=EGO.x_m + k) for k in range(periods)]
    # the clock as the loop's: accumulated steps, whose k dt differ from now - latency dt
    clock = np.cumsum([0.0] + [STEP_S] * (periods - 1))
    got = [late.sense(b, SURROUNDINGS, time_s=t) for b, t in zip(bodies, clock, strict=True)]
    now = [prompt.sense(b, SURROUNDINGS, time_s=t) for b, t in zip(bodies, clock, strict=True)]
    for k, r in enumerate(got):
        old = max(0, k - latency)  # the oldest there is before latency periods exist
        assert r == now[old]
        assert r.time_s == clock[old]  # its own measurement time, exactly
        if not noisy:
            assert r.ego is bodies[old]
    assert late.latency_s == pytest.approx(latency * STEP_S)


def test_same_seed_same_draws_other_seed_other_draws():
    a, b, c = errors(NOISY, 7, 50), errors(NOISY, 7, 50), errors(NOISY, 8, 50)
    for name in a:
        np.testing.assert_array_equal(a[name], b[name])
        assert not np.array_equal(a[name], c[name]), name


def _noisy_run(run_case, seed: int, *overrides: str):
    return run_case("case1_72kmh", "perception.position_noise=0.1",
                    "perception.speed_noise=0.2", "perception.latency_steps=2",
                    f"simulation.seed={seed}", "simulation.fcd=false", *overrides)


def _kpis(run) -> pd.Series:
    return pd.Series(run.kpis.to_row()).drop(list(WALL_CLOCK_FIELDS))


@pytest.mark.slow
def test_a_noisy_late_run_is_the_same_run_on_the_same_seed(run_case):
    a, b = _noisy_run(run_case, 0), _noisy_run(run_case, 0)
    c = _noisy_run(run_case, 1, "simulation.duration=1")  # the noise differs from the start
    wall = ["solve_time_s"]
    assert a.timeseries.drop(columns=wall).equals(b.timeseries.drop(columns=wall))
    assert _kpis(a).equals(_kpis(b))
    assert a.kpis.outcome == "completed"
    assert not a.timeseries["steering"].head(len(c.timeseries)).equals(c.timeseries["steering"])
    assert a.timeseries["pose_discrepancy"].max() < 1e-9  # the records are the truth
