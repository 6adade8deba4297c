"""The sections of a scenario file, declared once: one frozen dataclass per ``[table]``.

Each key is a field declared with its unit, range and meaning (:mod:`sumo_lc.config.fields`);
the scenario loader (:mod:`sumo_lc.config.scenario`) validates against these declarations,
``sumo-lc keys`` documents them, and plots and reports take labels and units from them. The
sections of other packages (planner, vehicle, controller, traffic) are declared there and
listed here. Pure data: no loading, no solver.
"""

from __future__ import annotations

import dataclasses

from sumo_lc.config.fields import choice, flag, quantity, text, validate
from sumo_lc.config.traffic import TrafficConfig
from sumo_lc.control.config import MpcConfig
from sumo_lc.errors import ParameterError
from sumo_lc.planning.config import PlannerConfig
from sumo_lc.vehicle.mismatch import PlantConfig
from sumo_lc.vehicle.params import VehicleParams


@dataclasses.dataclass(frozen=True)
class RoadConfig:
    """The road: ``[road]``."""

    lane_width: float = quantity(
        3.5, unit="m", gt=2.0, le=6.0,
        doc="W: lane width; must agree with the network's lanes.")
    network: str = text(
        "two_lane.net.xml",
        doc="SUMO network file, relative to networks/ (or absolute).")
    ego_lane: int = quantity(
        0, unit="-", ge=0, le=15, integer=True,
        doc="SUMO lane index (0 = rightmost) the ego and the leader start in.")
    target_lane: int = quantity(
        -1, unit="-", ge=-1, le=15, integer=True,
        doc="SUMO lane index the ego changes into, a neighbour of ego_lane (one to the left "
            "or to the right); -1: chosen at the takeover by the lane-choice rule (a faster "
            "lane on the left, else keeping right; docs/roads.md).")

    routes: str = text(
        "",
        doc="The user's demand: SUMO route files, comma-separated as SUMO's --route-files "
            "takes them, absolute or relative to the network's folder; SUMO runs their "
            "vehicles beside sumo_lc's own. Read and checked against the network before SUMO "
            "starts. Empty: none.")
    ego_route: str = text(
        "",
        doc="The ego's route: edge ids separated by spaces, as a SUMO route's edges (they "
            "must connect); the ego is inserted on its first edge at simulation.ego_start, at "
            "simulation.warmup. Empty: the network's one edge.")
    ego_vehicle: str = text(
        "",
        doc="A vehicle of road.routes to take over as the ego, instead of inserting one: at "
            "the takeover (road.takeover_time, road.takeover_position) sumo_lc's ego takes "
            "its place, lane and speed, with the [ego] body, on the rest of its route (not "
            "with road.ego_route; simulation.warmup, simulation.ego_start, road.ego_lane, "
            "ego.speed and the [cut_in] keys are then refused: the takeover decides them; "
            "road.trigger "
            "'slower_vehicle' or 'lane_end'). Empty: none.")
    takeover_time: float = quantity(
        -1.0, unit="s", ge=-1.0, le=86400.0,
        doc="With road.ego_vehicle: the earliest simulation time it is taken over; -1: when "
            "it departs.")
    takeover_position: float = quantity(
        -1.0, unit="m", ge=-1.0,
        doc="With road.ego_vehicle: the position along its route (from the route's start) "
            "at or after which it is taken over; -1: wherever it is at road.takeover_time. "
            "Must lie on the route.")
    trigger: str = choice(
        "leader", ("leader", "slower_vehicle", "lane_end"),
        doc="What makes the ego change lane: 'leader', the scripted slower [leader] ahead; "
            "'slower_vehicle', any slower vehicle ahead in its lane (the user's traffic; no "
            "scripted leader, [leader] keys refused, simulation.trigger_gap needed); "
            "'lane_end', its lane ending ahead (a mandatory change).")

    def __post_init__(self) -> None:
        validate(self)
        if self.ego_vehicle and self.ego_route:
            raise ParameterError("ego_route", self.ego_route,
                                 f"empty while road.ego_vehicle = {self.ego_vehicle!r} gives "
                                 "the ego's route (its route in the route files): give one")
        if self.ego_vehicle and not self.routes:
            raise ParameterError("ego_vehicle", self.ego_vehicle,
                                 "empty without road.routes (the route files it is in)")
        if self.ego_vehicle and self.trigger == "leader":
            raise ParameterError("trigger", self.trigger,
                                 f"'slower_vehicle' or 'lane_end' with road.ego_vehicle = "
                                 f"{self.ego_vehicle!r}: the scripted leader is inserted ahead "
                                 "of an ego sumo_lc inserts")
        for key in ("takeover_time", "takeover_position"):
            if not self.ego_vehicle and getattr(self, key) != -1.0:
                raise ParameterError(key, getattr(self, key),
                                     "-1 without road.ego_vehicle (sumo_lc inserts its ego "
                                     "at simulation.warmup and simulation.ego_start)")
        if (self.target_lane >= 0 and abs(self.target_lane - self.ego_lane) != 1
                and not self.ego_vehicle):  # a vehicle taken over: checked at the takeover
            raise ParameterError(
                "target_lane", self.target_lane,
                f"-1 (chosen) or a neighbour of ego_lane = {self.ego_lane}: "
                f"{' or '.join(str(k) for k in (self.ego_lane - 1, self.ego_lane + 1) if k >= 0)}")


@dataclasses.dataclass(frozen=True)
class EgoConfig:
    """The ego vehicle at the trigger: ``[ego]``."""

    speed: float = quantity(20.0, unit="m/s", gt=0.0, le=70.0, doc="v0: speed at the trigger.")
    length: float = quantity(4.6, unit="m", gt=1.0, le=20.0, doc="Body length.")
    width: float = quantity(1.8, unit="m", gt=0.5, le=3.0, doc="Body width.")
    cg_to_front: float = quantity(
        2.1, unit="m", gt=0.0, le=20.0, doc="la: centre of mass to front bumper.")
    desired_speed: float = quantity(
        -1.0, unit="m/s", ge=-1.0, le=70.0,
        doc="The ego's own desired speed after the lane change (the IDM's in the target "
            "lane, and the most it accelerates to while entering); -1: the target lane's flow "
            "(mean speed of the vehicles in it within sensor range) capped at the road's "
            "speed limit, the limit with nobody there.")

    def __post_init__(self) -> None:
        validate(self)
        if -1.0 < self.desired_speed <= 0.0:
            raise ParameterError("desired_speed", self.desired_speed,
                                 "-1 (the target lane's flow) or a number in (0, 70] m/s")
        if self.cg_to_front >= self.length:
            raise ParameterError(
                "cg_to_front", self.cg_to_front, f"less than length = {self.length!r} m")


@dataclasses.dataclass(frozen=True)
class LeaderConfig:
    """The slower vehicle ahead in the ego's lane: ``[leader]``."""

    gap: float = quantity(
        30.0, unit="m", gt=0.0, le=500.0,
        doc="D: ego front bumper to leader rear bumper at the trigger.")
    speed: float = quantity(8.333, unit="m/s", ge=0.0, le=70.0, doc="vf: leader speed.")
    length: float = quantity(4.6, unit="m", gt=1.0, le=20.0, doc="Body length.")
    width: float = quantity(1.8, unit="m", gt=0.5, le=3.0, doc="Body width.")
    brake_time: float = quantity(
        -1.0, unit="s", ge=-1.0, le=600.0,
        doc="Simulation time at which the leader starts braking; -1: never.")
    brake_decel: float = quantity(
        3.0, unit="m/s^2", gt=0.0, le=10.0, doc="Deceleration of the leader once it brakes.")

    def __post_init__(self) -> None:
        validate(self)


@dataclasses.dataclass(frozen=True)
class CutInConfig:
    """A scripted car that cuts into the target lane ahead of the ego: ``[cut_in]``.

    Default off (``time`` = -1: no such car). Otherwise a car enters with leader and ego in
    the ego's lane, ahead of the leader, holds its speed along the road as the leader does,
    and at ``time`` moves one lane width to the left, into the lane the ego changes into,
    along a minimum-jerk lateral profile (zero lateral speed and acceleration at both ends)
    lasting ``duration``; it then drives on in the target lane. It reacts to no one
    (:mod:`sumo_lc.cosim.cut_in`). With ``time`` = -1 the other keys must keep their defaults.
    """

    time: float = quantity(
        -1.0, unit="s", ge=-1.0, le=600.0,
        doc="Simulation time at which the cut-in car starts its lateral move (at least "
            "simulation.warmup, when it enters); -1: no cut-in car.")
    gap: float = quantity(
        40.0, unit="m", gt=0.0, le=500.0,
        doc="Its rear bumper ahead of the ego's front bumper at insertion, in the ego's lane "
            "(more than leader.gap + leader.length: it starts ahead of the leader).")
    speed: float = quantity(
        12.0, unit="m/s", gt=0.0, le=70.0, doc="Its speed along the road, held throughout.")
    duration: float = quantity(
        3.0, unit="s", ge=1.0, le=20.0,
        doc="Duration of its lateral move from the ego lane's centre to the target lane's.")
    length: float = quantity(4.6, unit="m", gt=1.0, le=20.0, doc="Body length.")
    width: float = quantity(1.8, unit="m", gt=0.5, le=3.0, doc="Body width.")

    def __post_init__(self) -> None:
        validate(self)
        if -1.0 < self.time < 0.0:
            raise ParameterError("time", self.time, "-1 (no cut-in) or a number in [0, 600] s")
        if self.enabled:
            return
        for f in dataclasses.fields(self):
            if f.name != "time" and getattr(self, f.name) != f.default:
                raise ParameterError(
                    f.name, getattr(self, f.name),
                    f"its default {f.default!r} while cut_in.time = -1 (no cut-in car): set "
                    "cut_in.time >= 0 to use it, or drop the key")

    @property
    def enabled(self) -> bool:
        """Whether there is a cut-in car."""
        return self.time >= 0.0


@dataclasses.dataclass(frozen=True)
class SimulationConfig:
    """The SUMO run: ``[simulation]``."""

    seed: int = quantity(0, unit="-", ge=0, le=2**31 - 1, integer=True,
                         doc="SUMO --seed and the traffic generator's seed.")
    step_length: float = quantity(
        0.02, unit="s", gt=0.0, le=0.1, doc="SUMO step = control period.")
    duration: float = quantity(
        40.0, unit="s", gt=0.0, le=3600.0, doc="Longest simulated time before 'timeout'.")
    ego_start: float = quantity(
        200.0, unit="m", ge=0.0,
        doc="Ego front bumper position along its lane at insertion, from the road's start "
            "(on a road of several edges, their SUMO lengths added up).")
    warmup: float = quantity(
        0.0, unit="s", ge=0.0, le=600.0,
        doc="Time the background traffic runs before ego and leader are inserted.")
    trigger_gap: float = quantity(
        -1.0, unit="m", ge=-1.0, le=500.0,
        doc="Gap to the leader at which the manoeuvre triggers; -1: the leader's gap.")
    lateral_resolution: float = quantity(
        0.25, unit="m", gt=0.0, le=3.5, doc="SUMO sublane resolution (--lateral-resolution).")
    gap_acceptance: bool = flag(
        True, doc="Check the target lane before committing to the lane change.")
    min_time_gap_lead: float = quantity(
        1.0, unit="s", ge=0.0, le=10.0,
        doc="Smallest time gap to the target-lane leader that accepts the change.")
    min_time_gap_follow: float = quantity(
        1.0, unit="s", ge=0.0, le=10.0,
        doc="Smallest time gap of the target-lane follower that accepts the change.")
    min_ttc: float = quantity(
        4.0, unit="s", ge=0.0, le=30.0,
        doc="Smallest TTC to a target-lane vehicle that accepts the change.")
    settle_time: float = quantity(
        1.0, unit="s", ge=0.0, le=30.0,
        doc="Time the ego must stay settled in the target lane for 'completed'.")
    pet_horizon: float = quantity(
        10.0, unit="s", ge=0.0, le=120.0,
        doc="After completion, keep recording until the target-lane follower has passed the "
            "point where the ego entered the lane (for PET), at most this long.")
    record_after: float = quantity(
        5.0, unit="s", ge=0.0, le=120.0,
        doc="After completion, keep recording at least this long (and until the PET is "
            "known, up to pet_horizon): long enough to see how the target-lane follower "
            "answered the change; the braking-of-others KPI covers the whole record from the "
            "change's start.")
    controller: str = text(
        "bezier-variable",
        doc="Who drives the ego: a built-in controller, package.module:ClassName or an entry "
            "point (see sumo-lc run --help); --controller gives it on the command line.")
    world: str = choice(
        "auto", ("auto", "sublane-sl2015", "lc2013-no-sublane"),
        doc="The traffic world: what SUMO's background drivers run with. 'sublane-sl2015': "
            "SL2015 under the sublane model; 'lc2013-no-sublane': LC2013 without it (the only "
            "world of sumo-lc2013, which SUMO refuses under the sublane model; sumo-sl2015 "
            "needs the sublane one); 'auto': lc2013-no-sublane for sumo-lc2013, else "
            "sublane-sl2015. A controller named NAME@WORLD runs in WORLD.")
    ssm: bool = flag(True, doc="Run SUMO's SSM device on the ego as a cross-check.")
    fcd: bool = flag(True, doc="Write SUMO's FCD output into the run folder so the run can be "
                               "replayed (runs without a folder, as in sweeps, skip it).")

    def __post_init__(self) -> None:
        validate(self)


@dataclasses.dataclass(frozen=True)
class PerceptionConfig:
    """What the ego's sensors get wrong: ``[perception]``. Default: perfect and instant, as
    in the paper.

    The noise is Gaussian, drawn from a generator seeded by ``simulation.seed`` (the same seed
    gives the same run) and applies to what the controller and the MPC see of the ego and of
    the other vehicles; the recorded motion, the KPIs and the collision check use the truth.
    """

    position_noise: float = quantity(
        0.0, unit="m", ge=0.0, le=5.0,
        doc="One standard deviation of the noise on each measured position coordinate.")
    speed_noise: float = quantity(
        0.0, unit="m/s", ge=0.0, le=5.0, doc="One standard deviation of the noise on speeds.")
    heading_noise: float = quantity(
        0.0, unit="rad", ge=0.0, le=0.5, doc="One standard deviation of the noise on headings.")
    latency_steps: int = quantity(
        0, unit="-", ge=0, le=50, integer=True,
        doc="Age of every measurement in control periods (simulation.step_length each): "
            "the controller and the MPC act on what was true that many periods ago.")

    def __post_init__(self) -> None:
        validate(self)


@dataclasses.dataclass(frozen=True)
class MonitorConfig:
    """The safety monitor of the closed-loop Bezier controllers: ``[monitor]``.

    It runs every control period while a lane change is in progress and
    ``planner.replan_period`` > 0, and checks the planned ego motion against the predicted
    leader and target-lane vehicles with the RSS longitudinal safe distance (Shalev-Shwartz,
    Shammah, Shashua 2017): d_min = v_r rho + a_accel rho^2 / 2 + (v_r + rho a_accel)^2 /
    (2 b_min) - v_f^2 / (2 b_max), for a rear vehicle r behind a front vehicle f.

    What the monitor is: the closed loop's one safety arbiter (no change starts, continues,
    is cancelled or aborted along a motion it finds RSS-unsafe), not a second gap acceptance.
    Whose parameters are whose:

    * rho = ``response_time`` 0.5 s: the rear vehicle's response. SUMO's background drivers
      decide every ``traffic.action_step_s`` (0.1 s) and the ego's MPC every period with an
      actuator lag of a few tenths; 0.5 s covers both (RSS's own examples use 0.5-1 s).
    * a_accel = ``max_accel`` 0.5 m/s^2: the rear vehicle's acceleration during rho; a
      follower closing in is already at its speed, a small margin covers its speed noise.
    * b_min = ``min_brake`` 6 m/s^2: the least braking of the rear vehicle after rho. The ego
      as the rear vehicle brakes at it (within the MPC's ``controller.min_accel`` = -6); a
      target-lane **follower**'s b_min is its own SUMO vType ``decel`` (4.5 m/s^2 for the
      background traffic, read from SUMO for each vehicle) whenever that is lower: a gap the
      monitor calls safe never asks a follower for more than its normal braking.
    * b_max = ``max_brake`` 6 m/s^2: the strongest braking of the front vehicle (the ego's
      own, the MPC's limit, when the ego is ahead of a follower), and the ego's braking in
      the emergency criterion.

    At equal speeds this is 22.3 m (1.1 s) behind the ego at 20 m/s and 41.7 m (1.4 s) at
    30 m/s for a follower of decel 4.5, and 10.9 m (0.55 s) for the ego behind a vehicle at
    20 m/s (``tests/controllers/test_monitor.py`` checks these closed forms). RSS's
    published worst-case calibration (rho 0.5 s, a_accel 3.5, b_min 4, b_max 8 m/s^2) asks
    2.2 s at 20 m/s; it assumes an unknown rear driver, where here the vTypes are known. Keys
    of this table take effect only with planner.replan_period > 0 (given otherwise, they are
    refused).
    """

    response_time: float = quantity(
        0.5, unit="s", ge=0.0, le=3.0,
        doc="rho: response time of the rear vehicle (RSS).")
    max_accel: float = quantity(
        0.5, unit="m/s^2", ge=0.0, le=10.0,
        doc="a_accel: worst-case acceleration of the rear vehicle during the response time.")
    min_brake: float = quantity(
        6.0, unit="m/s^2", gt=0.0, le=15.0,
        doc="b_min: the least braking the rear vehicle applies after responding (the ego's; "
            "a follower's is its vType decel when lower); at most mu g of vehicle.friction.")
    max_brake: float = quantity(
        6.0, unit="m/s^2", gt=0.0, le=15.0,
        doc="b_max: the strongest braking of the front vehicle; at least b_min, at most mu g "
            "of vehicle.friction.")
    horizon: float = quantity(
        8.0, unit="s", gt=0.0, le=30.0,
        doc="How far ahead the monitor predicts the others (constant acceleration) and checks "
            "the planned ego motion.")

    def __post_init__(self) -> None:
        validate(self)
        if self.max_brake < self.min_brake:
            raise ParameterError(
                "max_brake", self.max_brake, f"at least min_brake = {self.min_brake!r} m/s^2")


SECTIONS: dict[str, type] = {
    "road": RoadConfig,
    "ego": EgoConfig,
    "leader": LeaderConfig,
    "cut_in": CutInConfig,
    "planner": PlannerConfig,
    "vehicle": VehicleParams,
    "plant": PlantConfig,
    "controller": MpcConfig,
    "traffic": TrafficConfig,
    "perception": PerceptionConfig,
    "monitor": MonitorConfig,
    "simulation": SimulationConfig,
}
