"""What the ego's sensors report: the true observation with seeded noise, some periods late.

The ``[perception]`` section of a scenario (:class:`~sumo_lc.config.sections.PerceptionConfig`)
makes the sensors imperfect. Every control period :meth:`Sensors.sense` takes the truth (the
ego as the controller sees it, the :class:`~sumo_lc.controllers.interface.Surroundings` of
:func:`~sumo_lc.cosim.perception.perceive` and the plant state the MPC measures) and returns
what the sensors report:

* Gaussian noise, zero mean, one sigma per quantity: ``position_noise`` on the road x and y of
  the ego and of each neighbour, ``heading_noise`` on their yaw, ``speed_noise`` on their
  speed (and on the plant's body-frame vx; a speed, a magnitude, is clipped at 0, vx is not). A
  neighbour's gap and front bumper move with its noisy x and the ego's (a heading error moves
  a bumper along x by second order only, which is neglected). The plant's vy, yaw rate,
  steering angle and acceleration stay exact: an IMU and the actuators' encoders measure them
  far better than the ego's position is known.
* the whole report (ego, surroundings, plant state) ``latency_steps`` periods old: the report
  of period k is handed out at period k + latency_steps; before that many periods exist, the
  oldest report there is.

Which vehicle is the leader, which are in the target lane and whether one overlaps the ego
laterally is perceive's verdict on the truth (the tracker associates correctly); a target-lane
vehicle alongside the ego (perceive's non-positive gap) keeps its gap. The collision check and
every recorded quantity use the truth, never this report.

The noise comes from the sensors' own generator, seeded by ``simulation.seed``: the same seed
gives the same draws. Each period draws the same number of values (ego and three neighbour
slots, present or not), so the ego's noise does not depend on the traffic. Every vehicle in
range (``Surroundings.vehicles``) gets the noise of its slot when it is in one, else its own
draw from a second stream of the same seed. With every setting
at 0 the sensors are perfect: :meth:`Sensors.sense` hands back the very objects it was given,
draws nothing and keeps nothing.
"""

from __future__ import annotations

import collections
import dataclasses
from typing import overload

import numpy as np

from sumo_lc.config.sections import PerceptionConfig
from sumo_lc.controllers.interface import EgoBody, Neighbour, Surroundings
from sumo_lc.vehicle.params import VehicleState

SENSOR_STREAM = 0x53454E534F52
"""First entropy word of the sensors' generator ("SENSOR" in ASCII), the seed the second:
above any ``simulation.seed`` (< 2^31), so the sensors never share a stream with the traffic
generator's ``[seed, lane]``."""


@dataclasses.dataclass(frozen=True)
class SensorReport:
    """What the sensors report at one period: when it was measured (simulation clock [s]; a
    late report's own time, exactly as it was given), the ego (road frame), its surroundings
    and the plant state the MPC measures (None when SUMO drives the ego)."""

    time_s: float
    ego: EgoBody
    surroundings: Surroundings
    plant: VehicleState | None = None


class Sensors:
    """The ego's sensors of one run: noise from a seeded generator, latency by a FIFO.

    Build one per run (it remembers the last ``latency_steps`` reports) and call
    :meth:`sense` once per control period, in order.
    """

    def __init__(self, config: PerceptionConfig, seed: int, step_s: float) -> None:
        """``seed``: the run's ``simulation.seed``; ``step_s``: the control period [s]."""
        self.config = config
        self.step_s = step_s
        self._sigma = np.array([config.position_noise, config.position_noise,
                                config.heading_noise, config.speed_noise])
        noisy = bool(self._sigma.any())
        self._rng = np.random.default_rng([SENSOR_STREAM, seed]) if noisy else None
        self._rng_others = np.random.default_rng([SENSOR_STREAM, seed, 1]) if noisy else None
        self._fifo: collections.deque[SensorReport] | None = (
            collections.deque(maxlen=config.latency_steps + 1) if config.latency_steps else None)

    @property
    def perfect(self) -> bool:
        """True when the sensors report the truth, instantly."""
        return self._rng is None and self._fifo is None

    @property
    def latency_s(self) -> float:
        """Age of every report [s]."""
        return self.config.latency_steps * self.step_s

    def sense(self, ego: EgoBody, surroundings: Surroundings,
              plant: VehicleState | None = None, *, time_s: float) -> SensorReport:
        """The report for this period, given the truth of this period measured at ``time_s``
        [s]: a late report carries its own measurement time, never one recomputed from the
        latency (``now - k dt`` can fall a round-off before the previous report's time)."""
        report = SensorReport(time_s, ego, surroundings, plant)
        if self._rng is not None:
            report = self._noisy(report)
        if self._fifo is None:
            return report
        self._fifo.append(report)
        return self._fifo[0]

    def _noisy(self, truth: SensorReport) -> SensorReport:
        assert self._rng is not None  # only a noisy sensor adds noise
        (dx, dy, dyaw, dv), *slots = (self._rng.standard_normal((4, 4)) * self._sigma).tolist()
        ego, sur, plant = truth.ego, truth.surroundings, truth.plant
        target_leader = sur.target_leader
        alongside = target_leader is not None and target_leader.gap_m <= 0
        in_slot = {n.veh_id: noise for n, noise in zip(
            (sur.leader, target_leader, sur.target_follower), slots, strict=False)
            if n is not None}
        assert self._rng_others is not None
        others = (self._rng_others.standard_normal((len(sur.vehicles), 4)) * self._sigma
                  ).tolist()
        vehicles = tuple(
            _noisy_neighbour(n, in_slot.get(n.veh_id, own), dx,
                             0.0 if n.gap_m <= 0 else 1.0 if n.ahead else -1.0)
            for n, own in zip(sur.vehicles, others, strict=True))
        sensed_sur = Surroundings(
            leader=_noisy_neighbour(sur.leader, slots[0], dx, 1.0),
            target_leader=_noisy_neighbour(target_leader, slots[1], dx,
                                           0.0 if alongside else 1.0),
            target_follower=_noisy_neighbour(sur.target_follower, slots[2], dx, -1.0),
            collision_partner=sur.collision_partner, vehicles=vehicles)
        sensed_ego = dataclasses.replace(ego, x_m=ego.x_m + dx, y_m=ego.y_m + dy,
                                         yaw_rad=ego.yaw_rad + dyaw,
                                         speed_mps=max(0.0, ego.speed_mps + dv))
        sensed_plant = None if plant is None else dataclasses.replace(
            plant, x_m=plant.x_m + dx, y_m=plant.y_m + dy, yaw_rad=plant.yaw_rad + dyaw,
            vx_mps=plant.vx_mps + dv)
        return SensorReport(truth.time_s, sensed_ego, sensed_sur, sensed_plant)


@overload
def _noisy_neighbour(n: Neighbour, noise: list[float], ego_dx_m: float,
                     ahead: float) -> Neighbour: ...


@overload
def _noisy_neighbour(n: None, noise: list[float], ego_dx_m: float, ahead: float) -> None: ...


def _noisy_neighbour(n: Neighbour | None, noise: list[float], ego_dx_m: float,
                     ahead: float) -> Neighbour | None:
    """``n`` with ``noise`` (dx, dy, dyaw, dv) on its pose and speed; its gap moves by the
    difference of its x error and the ego's, with sign ``ahead`` (+1 ahead of the ego, -1
    behind, 0 alongside: kept)."""
    if n is None:
        return None
    dx, dy, dyaw, dv = noise
    return dataclasses.replace(n, gap_m=n.gap_m + ahead * (dx - ego_dx_m),
                               speed_mps=max(0.0, n.speed_mps + dv),
                               front_x_m=n.front_x_m + dx, x_m=n.x_m + dx, y_m=n.y_m + dy,
                               yaw_rad=n.yaw_rad + dyaw)
