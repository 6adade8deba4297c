"""The Kalman tracker of other vehicles: noise rejection, response to braking, lateral speed,
gating and deletion, and no phantom emergency braking from sensor noise in real SUMO."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sumo_lc.config.sections import PerceptionConfig
from sumo_lc.controllers.interface import Neighbour, Surroundings
from sumo_lc.cosim.tracking import MEMORY_S, Tracker, TrackerSettings, process_noise, transition
from sumo_lc.kpi.outcomes import Outcome

DT = 0.02


def _drive(tracker: Tracker, accel_of, *, seconds: float, sp: float = 0.0, sv: float = 0.0,
           lateral_speed_mps: float = 0.0, seed: int = 1) -> np.ndarray:
    """Feed ``tracker`` a car at 20 m/s accelerating at ``accel_of(t)``; the estimates."""
    rng = np.random.default_rng(seed)
    x, v, y, out = 0.0, 20.0, 3.5, []
    for k in range(round(seconds / DT)):
        t = k * DT
        n = Neighbour("c", 10.0, v + sv * rng.standard_normal(), x + sp * rng.standard_normal(),
                      True, x - 2.3, y + sp * rng.standard_normal(), 0.0, 4.6, 1.8)
        tracked = tracker.tracked(Surroundings(None, None, None, None, (n,)), t)
        out.append((tracked.vehicles[0].accel_mps2, tracked.vehicles[0].lateral_speed_mps,
                    tracked.vehicles[0].speed_mps))
        a = accel_of(t)
        x += v * DT + 0.5 * a * DT * DT
        v += a * DT
        y += lateral_speed_mps * DT
    return np.array(out)


def _noisy() -> Tracker:
    return Tracker(TrackerSettings.of(PerceptionConfig(position_noise=0.1, speed_noise=0.2)))


def test_sensor_noise_makes_no_phantom_acceleration():
    # 0.2 m/s speed noise: a one-step difference would read 14 m/s^2 of noise; the 0.3 s
    # slope 0.54 m/s^2 (1 sigma); the filter about 0.27
    est = _drive(_noisy(), lambda t: 0.0, seconds=30.0, sp=0.1, sv=0.2)[50:]
    assert est[:, 0].std() < 0.35
    assert np.abs(est[:, 0]).max() < 1.5  # never anything like braking
    assert np.abs(est[:, 2] - 20.0).std() < 0.1  # the filtered speed: half the noise or less


@pytest.mark.parametrize("decel", [3.0, 9.0])
def test_a_car_that_brakes_is_seen_braking_within_a_few_tenths(decel):
    est = _drive(_noisy(), lambda t: -decel if t >= 2.0 else 0.0, seconds=3.0, sp=0.1, sv=0.2)
    t = np.arange(len(est)) * DT
    first = t[(t >= 2.0) & (est[:, 0] < -2.0 / 3.0 * decel)][0]
    assert first - 2.0 < 0.4
    perfect = _drive(Tracker(), lambda t: -decel if t >= 2.0 else 0.0, seconds=3.0)
    assert t[(t >= 2.0) & (perfect[:, 0] < -2.0 / 3.0 * decel)][0] - 2.0 < 0.15
    assert perfect[-1, 0] == pytest.approx(-decel, abs=0.05)


def test_perfect_sensors_are_handed_on_unchanged_but_estimated():
    tracker = Tracker(TrackerSettings.of(PerceptionConfig()))
    assert tracker.settings.passthrough
    est = _drive(tracker, lambda t: 0.0, seconds=1.0)
    assert np.all(est[:, 2] == 20.0)
    assert np.abs(est[:, 0]).max() < 1e-9


def test_a_car_moving_sideways_shows_lateral_speed_before_it_crosses_a_line():
    est = _drive(_noisy(), lambda t: 0.0, seconds=1.0, sp=0.1, sv=0.2, lateral_speed_mps=-1.0)
    assert est[-1, 1] == pytest.approx(-1.0, abs=0.3)  # after 1 s, 1 m: still in its lane


def test_a_prediction_is_made_on_a_copy_and_old_tracks_are_deleted():
    tracker = Tracker()
    car = Neighbour("c", 10.0, 20.0, 100.0, True, 97.7, 3.5, 0.0, 4.6, 1.8)
    tracker.update(Surroundings(None, None, None, None, (car,)), 0.0)
    x, v, _ = tracker.predicted("c", 1.0)
    assert x == pytest.approx(120.0) and v == pytest.approx(20.0)
    assert tracker.predicted("c", 0.0)[0] == pytest.approx(100.0)  # the track did not move
    nobody = Surroundings(None, None, None, None)
    tracker.update(nobody, MEMORY_S - 0.1)
    assert tracker.predicted("c", 1.0) is not None
    tracker.update(nobody, MEMORY_S + 0.1)
    assert tracker.predicted("c", 1.0) is None and tracker.acceleration_mps2("c") == 0.0


def test_a_jump_out_of_the_gate_restarts_the_track():
    tracker = Tracker(TrackerSettings(0.1, 0.2, passthrough=False))
    for k in range(10):
        car = Neighbour("c", 10.0, 20.0, 20.0 * k * DT, True, 0.0, 3.5, 0.0, 4.6, 1.8)
        tracker.update(Surroundings(None, None, None, None, (car,)), k * DT)
    for k in range(10, 13):  # another car under the same id, 50 m further
        car = Neighbour("c", 10.0, 25.0, 50.0 + 20.0 * k * DT, True, 0.0, 3.5, 0.0, 4.6, 1.8)
        tracked = tracker.tracked(Surroundings(None, None, None, None, (car,)), k * DT)
    assert tracked.vehicles[0].front_x_m == pytest.approx(car.front_x_m)
    assert tracked.vehicles[0].speed_mps == pytest.approx(25.0)


@given(dt=st.floats(1e-3, 1.0), q=st.floats(0.1, 100.0))
@settings(max_examples=40, deadline=None)
def test_the_model_matrices_are_the_wiener_acceleration_model(dt, q):
    f = transition(dt)
    np.testing.assert_allclose(f @ np.array([0.0, 1.0, 2.0]), [dt + dt * dt, 1.0 + 2 * dt, 2.0])
    noise = process_noise(dt, q)
    np.testing.assert_allclose(noise, noise.T)
    assert np.all(np.linalg.eigvalsh(noise) > -1e-12 * q)
    assert noise[2, 2] == pytest.approx(q * dt)


@pytest.mark.parametrize("latency", [0, 3])
def test_noise_makes_no_phantom_emergency_brake_behind_a_steady_leader(run_case, latency):
    # the leader never brakes; before the tracker, the 0.3 s slope read -2.7 m/s^2 at
    # t = 0.2 s and the monitor braked the ego from 72 km/h to a standstill
    result = run_case("leader_brakes", "leader.brake_time=-1", "leader.gap=25",
                      "perception.speed_noise=0.2", "perception.position_noise=0.1",
                      f"perception.latency_steps={latency}", "planner.replan_period=0.2",
                      "simulation.duration=10", "simulation.fcd=false")
    k = result.kpis
    assert k.monitor_emergency_brakes == 0
    assert k.outcome == Outcome.COMPLETED.value
    assert not (result.timeseries["phase"] == "emergency_brake").any()


def test_a_young_track_reports_no_acceleration_from_its_first_noisy_speeds():
    # seed 2 of the noise runs: 4 noisy speeds read -2 m/s^2 and braked the ego at t = 0.08 s
    for seed in range(20):
        est = _drive(_noisy(), lambda t: 0.0, seconds=0.5, sp=0.1, sv=0.2, seed=seed)
        assert np.abs(est[:, 0]).max() < 1.5  # far from braking
    assert np.all(_drive(_noisy(), lambda t: 0.0, seconds=0.1, sp=0.1, sv=0.2)[:, 0] == 0.0)


class _OneTrack:
    """The filter of the module docstring for one vehicle, written out with plain matrices:
    the oracle of the batched tracker (same model, same gate, same restarts)."""

    def __init__(self, n: Neighbour, t: float, s: TrackerSettings) -> None:
        self.s = s
        self.start(n, t)

    def start(self, n: Neighbour, t: float) -> None:
        sp, sv = self.s.position_sigma_m, self.s.speed_sigma_mps
        self.x = np.array([n.front_x_m, n.speed_mps, 0.0])
        self.p = np.diag([sp * sp, sv * sv, 9.0])
        self.y = np.array([n.y_m if np.isfinite(n.y_m) else 0.0, 0.0])
        self.py = np.diag([sp * sp, 1.0])
        self.t, self.gated = t, 0

    def update(self, n: Neighbour, t: float) -> None:
        if self.t >= t:
            return
        dt = t - self.t
        f = transition(dt)
        x, p = f @ self.x, f @ self.p @ f.T + process_noise(dt, self.s.jerk_psd_m2ps5)
        g = np.array([[1.0, dt], [0.0, 1.0]])
        y = g @ self.y
        py = g @ self.py @ g.T + self.s.lateral_accel_psd_m2ps3 * np.array(
            [[dt**3 / 3, dt**2 / 2], [dt**2 / 2, dt]])
        h = np.eye(3)[:2]
        innovation = np.array([n.front_x_m, n.speed_mps]) - h @ x
        s = h @ p @ h.T + np.diag([self.s.position_sigma_m**2, self.s.speed_sigma_mps**2])
        self.t = t
        if innovation @ np.linalg.solve(s, innovation) > 18.42:
            self.x, self.p, self.y, self.py = x, p, y, py
            self.gated += 1
            if self.gated >= 3:
                self.start(n, t)
            return
        k = p @ h.T @ np.linalg.inv(s)
        self.x, self.p = x + k @ innovation, (np.eye(3) - k @ h) @ p
        if np.isfinite(n.y_m):
            k_y = py[:, 0] / (py[0, 0] + self.s.position_sigma_m**2)
            y, py = y + k_y * (n.y_m - y[0]), py - np.outer(k_y, py[0, :])
        self.y, self.py, self.gated = y, py, 0

    def accel(self) -> float:
        return float(self.x[2]) if self.p[2, 2] <= 0.65**2 else 0.0


@given(seed=st.integers(0, 2**31 - 1), noisy=st.booleans())
@settings(max_examples=10, deadline=None)
def test_the_batched_tracker_is_one_filter_per_vehicle(seed, noisy):
    """Several vehicles appearing, jumping (a new car under an old id) and vanishing: the
    batched filter gives what one filter per vehicle gives."""
    s = (TrackerSettings.of(PerceptionConfig(position_noise=0.1, speed_noise=0.2)) if noisy
         else TrackerSettings())
    rng = np.random.default_rng(seed)
    tracker, oracles = Tracker(s), {}
    x = {f"c{i}": 20.0 * i for i in range(4)}
    for k in range(120):
        t = k * DT
        seen = []
        for veh_id in x:
            x[veh_id] += 0.4 + (50.0 if rng.random() < 0.01 else 0.0)
            if rng.random() < 0.9:
                seen.append(Neighbour(veh_id, 5.0, 20.0 + 0.2 * rng.standard_normal(),
                                      x[veh_id] + 0.1 * rng.standard_normal(), True, x[veh_id],
                                      3.5 + 0.1 * rng.standard_normal()))
        out = tracker.tracked(Surroundings(None, None, None, None, tuple(seen)), t)
        for n in seen:
            if n.veh_id not in oracles or oracles[n.veh_id].t < t - MEMORY_S - 1e-9:
                oracles[n.veh_id] = _OneTrack(n, t, s)
            else:
                oracles[n.veh_id].update(n, t)
        for n in out.vehicles:
            oracle = oracles[n.veh_id]
            assert n.accel_mps2 == pytest.approx(oracle.accel(), abs=1e-7)
            assert n.lateral_speed_mps == pytest.approx(oracle.y[1], abs=1e-7)
            assert tracker.acceleration_mps2(n.veh_id) == pytest.approx(oracle.accel(),
                                                                        abs=1e-7)
