"""The only module that talks to SUMO: a small facade over libsumo (or traci for sumo-gui).

libsumo runs one simulation per process, held in global state; :class:`SumoSession` hides
that state. Sessions run one after another (start, close, start again); starting a second
while one is open raises :class:`SumoStartError`. Use it as a context manager::

    with SumoSession.start(SumoOptions(network=..., routes=..., seed=1)) as sim:
        sim.verify_insertion({"leader": leader_start, "ego": ego_start})
        sim.take_over("ego", cg_to_front_m=1.2)
        sim.hold_constant_speed("leader", 8.33)
        while ...:
            sim.set_pose("ego", x_m, y_m, yaw_rad, speed_mps)  # the pose at the next step
            sim.step()

Units are SI, angles radians CCW from network +x; positions are network coordinates. SUMO's
conventions are converted here and nowhere else: SUMO places a vehicle by its front bumper
and measures angles in navigational degrees (0 = north, clockwise), and its leader/follower
distances exclude the follower's minGap (the facade reports bumper-to-bumper gaps).

Every libsumo/traci error is turned into :class:`SumoStartError` with a one-line message.
"""

from __future__ import annotations

import dataclasses
import math
import os
import shutil
import xml.etree.ElementTree as ET
from collections.abc import Iterator, Mapping, Sequence
from contextlib import contextmanager, suppress
from pathlib import Path
from typing import Any

import libsumo
import numpy as np

from sumo_lc.cosim.sumo.network import RoadGeometry, load_road
from sumo_lc.cosim.sumo.routes import VehicleStart
from sumo_lc.errors import SumoStartError
from sumo_lc.geometry.boxes import OrientedBox

_ACTIVE: list[SumoSession] = []  # libsumo's one-simulation-per-process state, mirrored here
_C = libsumo.constants
_STATE_VARS = (_C.VAR_POSITION, _C.VAR_ANGLE, _C.VAR_SPEED, _C.VAR_ACCELERATION, _C.VAR_LENGTH,
               _C.VAR_WIDTH, _C.VAR_LANE_INDEX, _C.VAR_LANEPOSITION, _C.VAR_LANEPOSITION_LAT)
SPEED_MODE_ALL_CHECKS = 31
"""SUMO's default speed mode (all safety checks on)."""


@dataclasses.dataclass(frozen=True)
class SumoOptions:
    """How to start SUMO.

    Attributes:
        network, routes: the ``.net.xml`` and ``.rou.xml`` files.
        step_length_s: simulation step [s].
        seed: SUMO's random seed (``--seed``).
        lateral_resolution_m: sublane resolution [m] (``--lateral-resolution``); ``None`` =
            no sublane model (each vehicle on exactly one lane for SUMO's drivers).
        collision_output: ``--collision-output`` file, or ``None``.
        ssm_output: SSM device output file (TTC, DRAC, PET), or ``None`` for no device.
        ssm_vehicles: vehicles carrying the SSM device.
        fcd_output: ``--fcd-output`` file (every vehicle's position each step), or ``None``.
        gui: run sumo-gui through traci (needs a display) instead of libsumo.
        extra_args: further SUMO command-line arguments.
        extra_routes: further route files, loaded after ``routes`` (the user's demand).
        route: the ego's route (edge ids) on a network that forks, for the road's geometry
            (:func:`~sumo_lc.cosim.sumo.network.load_road`); empty: the network's one road.
    """

    network: Path
    routes: Path
    step_length_s: float = 0.02
    seed: int = 42
    lateral_resolution_m: float | None = 0.25
    collision_output: Path | None = None
    ssm_output: Path | None = None
    ssm_vehicles: tuple[str, ...] = ("ego",)
    fcd_output: Path | None = None
    gui: bool = False
    extra_args: tuple[str, ...] = ()
    extra_routes: tuple[Path, ...] = ()
    route: tuple[str, ...] = ()


def sumo_arguments(options: SumoOptions) -> list[str]:
    """SUMO's command-line arguments (without the binary) for ``options``."""
    args = [
        "--net-file", str(options.network),
        "--route-files", ",".join(str(r) for r in (options.routes, *options.extra_routes)),
        "--step-length", repr(float(options.step_length_s)), "--seed", str(int(options.seed)),
        "--collision.mingap-factor", "0", "--collision.action", "warn",
        "--no-step-log", "true", "--duration-log.disable", "true",
    ]
    if options.lateral_resolution_m is not None:
        args += ["--lateral-resolution", repr(float(options.lateral_resolution_m))]
    if options.collision_output is not None:
        args += ["--collision-output", str(options.collision_output)]
    if options.ssm_output is not None:
        args += ["--device.ssm.explicit", ",".join(options.ssm_vehicles),
                 "--device.ssm.measures", "TTC DRAC PET", "--device.ssm.trajectories", "false",
                 "--device.ssm.file", str(options.ssm_output)]
    if options.fcd_output is not None:
        args += ["--fcd-output", str(options.fcd_output)]
    if options.gui:
        args += ["--start", "true", "--quit-on-end", "true"]
    return args + list(options.extra_args)


@dataclasses.dataclass(frozen=True)
class VehiclePose:
    """A vehicle's pose as SUMO has it, at a reference point on its axis.

    Attributes:
        x_m, y_m: reference point (the CoM for a taken-over vehicle, else the centre) [m].
        yaw_rad: heading, CCW from network +x [rad].
        speed_mps, accel_mps2: SUMO's speed [m/s] and acceleration [m/s^2].
        lane_index: SUMO's lane of the vehicle (of its front bumper).
        lane_pos_m: SUMO lane position of the front bumper [m].
        lateral_offset_m: front bumper's offset left of its lane's centre line [m].
    """

    x_m: float
    y_m: float
    yaw_rad: float
    speed_mps: float
    accel_mps2: float
    lane_index: int
    lane_pos_m: float
    lateral_offset_m: float


@dataclasses.dataclass(frozen=True)
class RoutePlace:
    """Where a vehicle is along its route, on a normal (not internal) edge.

    Attributes:
        edge_id: the edge it is on.
        lane_index: its lane there (SUMO's, 0 = rightmost).
        lane_pos_m: its front bumper's position along that lane [m].
        speed_mps: its speed [m/s].
        rest_edges: its route from this edge on.
        along_route_m: its front bumper's position along the whole route, the lengths of the
            edges before this one summed (as :func:`~sumo_lc.cosim.sumo.demand.route_length_m`
            counts them) [m].
    """

    edge_id: str
    lane_index: int
    lane_pos_m: float
    speed_mps: float
    rest_edges: tuple[str, ...]
    along_route_m: float


@dataclasses.dataclass(frozen=True)
class SumoVehicle:
    """Any vehicle in the simulation as SUMO reports it (front bumper reference)."""

    veh_id: str
    front_x_m: float
    front_y_m: float
    yaw_rad: float
    speed_mps: float
    accel_mps2: float
    length_m: float
    width_m: float
    lane_index: int
    lane_pos_m: float
    lateral_offset_m: float

    @property
    def box(self) -> OrientedBox:
        """Footprint rectangle (centre = front - length/2 along the heading)."""
        return OrientedBox.from_front(self.front_x_m, self.front_y_m, self.yaw_rad,
                                      self.length_m, self.width_m)

    @property
    def centre_m(self) -> np.ndarray:
        """Footprint centre, shape (2,) [m]."""
        half = 0.5 * self.length_m
        return np.array((self.front_x_m - half * math.cos(self.yaw_rad),
                         self.front_y_m - half * math.sin(self.yaw_rad)))


@dataclasses.dataclass(frozen=True)
class BrakingLimits:
    """A vehicle's braking as its SUMO vType declares it [m/s^2]: ``decel``, what its driver
    brakes at normally, and ``emergencyDecel``, the most it brakes in an emergency."""

    decel_mps2: float
    emergency_decel_mps2: float


@dataclasses.dataclass(frozen=True)
class LaneNeighbour:
    """Another vehicle found by a leader/follower query and the bumper-to-bumper gap [m]."""

    veh_id: str
    gap_m: float


@dataclasses.dataclass(frozen=True)
class Collision:
    """A collision SUMO detected in the last step (``type``: collision, frontal, junction)."""

    collider: str
    victim: str
    type: str
    collider_speed_mps: float
    victim_speed_mps: float
    lane_id: str
    pos_m: float


def navigation_angle_deg(yaw_rad: float) -> float:
    """Yaw (rad CCW from +x) to SUMO's angle (deg, 0 = north, clockwise) in [0, 360)."""
    return (90.0 - math.degrees(yaw_rad)) % 360.0


def yaw_from_navigation(angle_deg: float) -> float:
    """SUMO's angle (deg, 0 = north, clockwise) to yaw (rad CCW from +x) in (-pi, pi]."""
    yaw = math.radians(90.0 - angle_deg)
    return math.pi - (math.pi - yaw) % (2.0 * math.pi)


class SumoSession:
    """An open SUMO simulation. Create with :meth:`start`; end with :meth:`close`."""

    def __init__(self, api: Any, options: SumoOptions, road: RoadGeometry) -> None:
        """Internal: use :meth:`start`."""
        self._api = api
        self.options = options
        self.road = road
        self._cg_to_front_m: dict[str, float] = {}
        self._open = True

    # -- lifecycle ---------------------------------------------------------------------------
    @classmethod
    def start(cls, options: SumoOptions) -> SumoSession:
        """Start SUMO; raises :class:`SumoStartError` on a missing/broken network or routes."""
        if _ACTIVE:
            raise SumoStartError("a SUMO session is already open in this process: close it")
        # validates: libsumo segfaults on a broken net
        road = load_road(options.network, route=options.route or None)
        routes = Path(options.routes)
        if not routes.is_file():
            raise SumoStartError(f"route file not found: {routes}")
        try:
            ET.parse(routes)
        except ET.ParseError as err:
            raise SumoStartError(f"cannot read routes {routes}: {err}") from None
        api = _gui_api() if options.gui else libsumo
        binary = _sumo_binary("sumo-gui" if options.gui else "sumo")
        try:
            api.start([binary, *sumo_arguments(options)])
        except _errors(api) as err:
            _close_quietly(api)
            raise SumoStartError(f"SUMO did not start ({options.network}, {routes}): "
                                 f"{_one_line(err)}") from None
        session = cls(api, options, road)
        _ACTIVE.append(session)
        return session

    def close(self) -> None:
        """End the simulation and flush output files. Idempotent."""
        if not self._open:
            return
        self._open = False
        _ACTIVE.remove(self)
        _close_quietly(self._api)

    def __enter__(self) -> SumoSession:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    @property
    def gui(self) -> bool:
        """Whether this session drives sumo-gui."""
        return self.options.gui

    # -- time ----------------------------------------------------------------------------------
    def step(self) -> None:
        """Advance one step (no per-vehicle subscriptions: the loop reads the vehicles near the
        ego through :meth:`watch_around`, so SUMO gathers nothing for the rest of the road)."""
        with self._calls("simulationStep"):
            self._api.simulationStep()

    @property
    def time_s(self) -> float:
        """The time of the state SUMO holds now [s], on the clock of SUMO's outputs.

        After a step SUMO's ``getTime()`` is one step past the state it has just computed:
        its ``fcd.xml`` (and its SSM, collision and warning outputs) stamp that state
        ``getTime() - step_length``, and so does this. Every time sumo_lc records
        (``timeseries.csv``, the KPIs) is on this one clock.
        """
        with self._calls("getTime"):
            return round(float(self._api.simulation.getTime()) - self.options.step_length_s, 9)

    def verify_insertion(self, starts: Mapping[str, VehicleStart], depart_s: float = 0.0,
                         tol_m: float = 1e-6, tol_mps: float = 1e-6) -> None:
        """Step past ``depart_s`` and check each vehicle is where and as fast as asked.

        Raises :class:`SumoStartError` naming the vehicle and where it is (or that it is
        missing): SUMO delays unsafe insertions silently.
        """
        while self.time_s < depart_s - 1e-9:
            self.step()
        present = set(self._api.vehicle.getIDList())
        for veh_id, want in starts.items():
            if veh_id not in present:
                raise SumoStartError(f"vehicle {veh_id!r} was not inserted by t = "
                                     f"{self.time_s:g} s (asked: lane {want.lane_index}, "
                                     f"{want.front_pos_m:g} m, {want.speed_mps:g} m/s)")
            with self._calls("verify_insertion"):
                lane = self._api.vehicle.getLaneIndex(veh_id)
                pos = self._api.vehicle.getLanePosition(veh_id)
                speed = self._api.vehicle.getSpeed(veh_id)
            want_pos = self.road.locate(want.front_pos_m)[1]  # on the edge it departs on
            if (lane != want.lane_index or abs(pos - want_pos) > tol_m
                    or abs(speed - want.speed_mps) > tol_mps):
                raise SumoStartError(
                    f"vehicle {veh_id!r} inserted at lane {lane}, {pos:g} m, {speed:g} m/s; "
                    f"asked lane {want.lane_index}, {want_pos:g} m, "
                    f"{want.speed_mps:g} m/s")

    def has_arrived(self, veh_id: str) -> bool:
        """Whether ``veh_id`` left the network in the last step."""
        with self._calls("getArrivedIDList"):
            return veh_id in self._api.simulation.getArrivedIDList()

    def expects_more(self) -> bool:
        """Whether any vehicle is still in the network or yet to depart."""
        with self._calls("getMinExpectedNumber"):
            return self._api.simulation.getMinExpectedNumber() > 0

    def route_place(self, veh_id: str) -> RoutePlace | None:
        """Where ``veh_id`` is along its route (:class:`RoutePlace`); None while it is not in
        the network or on a junction's internal lane."""
        v = self._api.vehicle
        with self._calls(f"route_place({veh_id})"):
            if veh_id not in v.getIDList():
                return None
            edge = v.getRoadID(veh_id)
            if not edge or edge.startswith(":"):
                return None
            route, index = tuple(v.getRoute(veh_id)), v.getRouteIndex(veh_id)
            before = sum(self._api.lane.getLength(f"{e}_0") for e in route[:index])
            pos = float(v.getLanePosition(veh_id))
            return RoutePlace(edge, int(v.getLaneIndex(veh_id)), pos, float(v.getSpeed(veh_id)),
                              route[index:], before + pos)

    def replace_vehicle(self, veh_id: str, place: RoutePlace, by_id: str, type_id: str,
                        tol_m: float = 1e-6, tol_mps: float = 1e-6) -> None:
        """Put vehicle ``by_id`` (of vType ``type_id``) in ``veh_id``'s place: ``veh_id``,
        at ``place`` after the last step, leaves; ``by_id`` enters on the rest of its route,
        in its lane and at its speed, where it would be one step on (SUMO inserts after the
        step's movements), and is checked there after the next step.

        Raises :class:`SumoStartError` naming both vehicles if SUMO does not insert it there
        (SUMO delays an unsafe insertion silently).
        """
        step = self.options.step_length_s
        length = place.lane_pos_m + place.speed_mps * step
        lane_length = self._api.lane.getLength(f"{place.edge_id}_{place.lane_index}")
        pos = length if length <= lane_length else place.lane_pos_m
        with self._calls(f"replace_vehicle({veh_id})"):
            self._api.route.add(f"{by_id}_route", list(place.rest_edges))
            self._api.vehicle.remove(veh_id)
            self._api.vehicle.add(by_id, f"{by_id}_route", typeID=type_id, depart="now",
                                  departLane=str(place.lane_index), departPos=repr(pos),
                                  departSpeed=repr(place.speed_mps))
        self.step()
        with self._calls("replace_vehicle"):
            present = by_id in self._api.vehicle.getIDList()
            got = ((self._api.vehicle.getLaneIndex(by_id),
                    self._api.vehicle.getLanePosition(by_id), self._api.vehicle.getSpeed(by_id))
                   if present else None)
        if (got is None or got[0] != place.lane_index or abs(got[1] - pos) > tol_m
                or abs(got[2] - place.speed_mps) > tol_mps):
            where = (f"inserted at lane {got[0]}, {got[1]:g} m, {got[2]:g} m/s" if got
                     else "not inserted")
            raise SumoStartError(
                f"taking over {veh_id!r}: {by_id!r} {where} at t = {self.time_s:g} s; asked "
                f"{place.edge_id} lane {place.lane_index}, {pos:g} m, {place.speed_mps:g} m/s")

    # -- control -------------------------------------------------------------------------------
    def take_over(self, veh_id: str, cg_to_front_m: float, speed_mode: int = 0) -> None:
        """Switch off SUMO's own driving of ``veh_id`` (speed mode 0, lane-change mode 0).

        ``cg_to_front_m`` (la, CoM to front bumper [m]) is remembered for :meth:`set_pose` and
        :meth:`get_pose`. Drive the vehicle with :meth:`set_pose` every step afterwards, or
        SUMO takes it back.
        """
        with self._calls(f"take_over({veh_id})"):
            length = self._api.vehicle.getLength(veh_id)
            if not 0.0 <= cg_to_front_m <= length:
                raise SumoStartError(f"{veh_id}: CoM-to-front {cg_to_front_m} m outside the "
                                     f"vehicle (length {length} m)")
            self._api.vehicle.setSpeedMode(veh_id, speed_mode)
            self._api.vehicle.setLaneChangeMode(veh_id, 0)
        self._cg_to_front_m[veh_id] = float(cg_to_front_m)

    def hold_constant_speed(self, veh_id: str, speed_mps: float) -> None:
        """Keep ``veh_id`` at ``speed_mps`` in its lane: no lane changes, no braking for
        anything (speed mode 0), as the paper's leader."""
        with self._calls(f"hold_constant_speed({veh_id})"):
            self._api.vehicle.setSpeedMode(veh_id, 0)
            self._api.vehicle.setLaneChangeMode(veh_id, 0)
            self._api.vehicle.setSpeed(veh_id, speed_mps)

    def release(self, veh_id: str) -> None:
        """Give ``veh_id`` back to SUMO's own driver models."""
        with self._calls(f"release({veh_id})"):
            self._api.vehicle.setSpeed(veh_id, -1)
            self._api.vehicle.setSpeedMode(veh_id, SPEED_MODE_ALL_CHECKS)
            self._api.vehicle.setLaneChangeMode(veh_id, 1621)
        self._cg_to_front_m.pop(veh_id, None)

    def set_pose(self, veh_id: str, x_m: float, y_m: float, yaw_rad: float,
                 speed_mps: float) -> None:
        """Place a taken-over vehicle's CoM at (x_m, y_m) with heading ``yaw_rad`` at the
        next :meth:`step`, moving at ``speed_mps``.

        moveToXY(keepRoute=2, laneIndex=-1) on the front bumper (CoM + la along the
        heading) with the navigational angle; setSpeed makes SUMO's speed (and from it its
        acceleration) the given one instead of one inferred from the displacement. SUMO
        applies the move during the next step, after the other vehicles have moved: they
        react to the new pose one step later. Call it every step. Negative speeds are
        clipped to 0 (setSpeed(-1) would hand the vehicle back to SUMO).
        """
        la = self._cg_to_front_m.get(veh_id)
        if la is None:
            raise SumoStartError(f"set_pose({veh_id}): call take_over first")
        fx = x_m + la * math.cos(yaw_rad)
        fy = y_m + la * math.sin(yaw_rad)
        with self._calls(f"set_pose({veh_id})"):
            self._api.vehicle.moveToXY(veh_id, "", -1, fx, fy, navigation_angle_deg(yaw_rad), 2)
            self._api.vehicle.setSpeed(veh_id, max(float(speed_mps), 0.0))

    def move_front_to(self, veh_id: str, front_x_m: float, front_y_m: float, yaw_rad: float,
                      speed_mps: float) -> None:
        """Place a scripted vehicle's front bumper at (front_x_m, front_y_m) with heading
        ``yaw_rad`` at the next :meth:`step`, its speed held at ``speed_mps``: a lateral move
        along a given path (the cut-in car of ``[cut_in]``).

        Call :meth:`hold_constant_speed` first (SUMO's checks off), then this every step of
        the move. moveToXY(keepRoute=2, laneIndex=-1) as in :meth:`set_pose`; SUMO puts the
        vehicle on the lane its front bumper is on. SUMO's own lane changes cannot be timed:
        changeLane and changeSublane under SL2015 move at the model's lateral speed
        (maxSpeedLat, 1 m/s, reached at lcAccelLat: about 4 s for a 3.5 m lane whatever
        duration is asked), LC2013 at ``--lanechange.duration``.
        """
        with self._calls(f"move_front_to({veh_id})"):
            self._api.vehicle.moveToXY(veh_id, "", -1, front_x_m, front_y_m,
                                       navigation_angle_deg(yaw_rad), 2)
            self._api.vehicle.setSpeed(veh_id, max(float(speed_mps), 0.0))

    def get_pose(self, veh_id: str) -> VehiclePose:
        """SUMO's pose of ``veh_id`` at its CoM (taken over) or footprint centre (others)."""
        with self._calls(f"get_pose({veh_id})"):
            v = self._api.vehicle
            fx, fy = v.getPosition(veh_id)
            yaw = yaw_from_navigation(v.getAngle(veh_id))
            la = self._cg_to_front_m.get(veh_id)
            if la is None:
                la = 0.5 * v.getLength(veh_id)
            return VehiclePose(
                x_m=fx - la * math.cos(yaw), y_m=fy - la * math.sin(yaw), yaw_rad=yaw,
                speed_mps=v.getSpeed(veh_id), accel_mps2=v.getAcceleration(veh_id),
                lane_index=v.getLaneIndex(veh_id), lane_pos_m=v.getLanePosition(veh_id),
                lateral_offset_m=v.getLateralLanePosition(veh_id))

    # -- perception ----------------------------------------------------------------------------
    def vehicle_ids(self) -> tuple[str, ...]:
        """Ids of the vehicles in the network."""
        with self._calls("getIDList"):
            return tuple(self._api.vehicle.getIDList())

    def vehicle_states(self) -> tuple[SumoVehicle, ...]:
        """Every vehicle's state after the last step, sorted by id (one query per vehicle and
        variable: for occasional use, not every step; see :meth:`states_around`)."""
        with self._calls("vehicle states"):
            return tuple(self._read_state(veh_id)
                         for veh_id in sorted(self._api.vehicle.getIDList()))

    def _read_state(self, veh_id: str) -> SumoVehicle:
        """One vehicle's state, read variable by variable."""
        v = self._api.vehicle
        getters = {_C.VAR_POSITION: v.getPosition, _C.VAR_ANGLE: v.getAngle,
                   _C.VAR_SPEED: v.getSpeed, _C.VAR_ACCELERATION: v.getAcceleration,
                   _C.VAR_LENGTH: v.getLength, _C.VAR_WIDTH: v.getWidth,
                   _C.VAR_LANE_INDEX: v.getLaneIndex, _C.VAR_LANEPOSITION: v.getLanePosition,
                   _C.VAR_LANEPOSITION_LAT: v.getLateralLanePosition}
        return _state(veh_id, {var: get(veh_id) for var, get in getters.items()})

    def watch_around(self, veh_id: str, range_m: float) -> None:
        """Subscribe to the vehicles within ``range_m`` of ``veh_id`` (a context subscription):
        :meth:`states_around` then costs per nearby vehicle, not per vehicle on the road."""
        with self._calls(f"subscribeContext({veh_id})"):
            self._api.vehicle.subscribeContext(
                veh_id, _C.CMD_GET_VEHICLE_VARIABLE, range_m, _STATE_VARS)

    def states_around(self, veh_id: str) -> tuple[SumoVehicle, ...]:
        """``veh_id`` and the vehicles within the range given to :meth:`watch_around`, sorted
        by id (empty if ``veh_id`` has left the simulation)."""
        with self._calls(f"getContextSubscriptionResults({veh_id})"):
            results = self._api.vehicle.getContextSubscriptionResults(veh_id)
            states = [_state(v, r) for v, r in sorted(results.items()) if r]
            if veh_id not in results and veh_id in self._api.vehicle.getIDList():
                # moved by moveToXY into a junction of a network without internal lanes,
                # the vehicle is on no lane for a step: the context leaves it out
                states = sorted([*states, self._read_state(veh_id)], key=lambda s: s.veh_id)
        return tuple(states)

    def braking_limits(self, veh_id: str) -> BrakingLimits:
        """``veh_id``'s braking from its vType (:class:`BrakingLimits`)."""
        with self._calls(f"getDecel({veh_id})"):
            v = self._api.vehicle
            return BrakingLimits(float(v.getDecel(veh_id)), float(v.getEmergencyDecel(veh_id)))

    def vehicles_near(self, x_m: float, y_m: float, radius_m: float,
                      exclude: Sequence[str] = ()) -> tuple[SumoVehicle, ...]:
        """Vehicles whose footprint centre is within ``radius_m`` of (x_m, y_m)."""
        states = [s for s in self.vehicle_states() if s.veh_id not in exclude]
        if not states:
            return ()
        centres = np.array([s.centre_m for s in states])
        near = np.hypot(centres[:, 0] - x_m, centres[:, 1] - y_m) <= radius_m
        return tuple(s for s, keep in zip(states, near, strict=True) if keep)

    def leader(self, veh_id: str, lookahead_m: float = 200.0) -> LaneNeighbour | None:
        """The vehicle ahead of ``veh_id`` in its lane (SUMO's getLeader), if any."""
        with self._calls(f"getLeader({veh_id})"):
            found = self._api.vehicle.getLeader(veh_id, lookahead_m)
            if not found or not found[0]:
                return None
            return LaneNeighbour(found[0], found[1] + self._api.vehicle.getMinGap(veh_id))

    def follower(self, veh_id: str, lookback_m: float = 200.0) -> LaneNeighbour | None:
        """The vehicle behind ``veh_id`` in its lane (SUMO's getFollower), if any."""
        with self._calls(f"getFollower({veh_id})"):
            found = self._api.vehicle.getFollower(veh_id, lookback_m)
            if not found or not found[0]:
                return None
            return LaneNeighbour(found[0], found[1] + self._api.vehicle.getMinGap(found[0]))

    def neighbours(self, veh_id: str, side: str, ahead: bool) -> tuple[LaneNeighbour, ...]:
        """Leaders (``ahead``) or followers on the ``side`` ('left'/'right') lane(s)."""
        if side not in ("left", "right"):
            raise ValueError(f"side must be 'left' or 'right', not {side!r}")
        mode = (1 if side == "right" else 0) | (2 if ahead else 0)
        with self._calls(f"getNeighbors({veh_id})"):
            found = self._api.vehicle.getNeighbors(veh_id, mode)
            follower_gap = self._api.vehicle.getMinGap
            return tuple(
                LaneNeighbour(other, gap + follower_gap(veh_id if ahead else other))
                for other, gap in found)

    def collisions(self) -> tuple[Collision, ...]:
        """Collisions SUMO detected in the last step."""
        with self._calls("getCollisions"):
            return tuple(
                Collision(c.collider, c.victim, c.type, c.colliderSpeed, c.victimSpeed,
                          c.lane, c.pos)
                for c in self._api.simulation.getCollisions())

    # -- drawing -------------------------------------------------------------------------------
    def draw_polygon(self, poly_id: str, points_m: Sequence[tuple[float, float]],
                     color: tuple[int, int, int, int] = (255, 160, 0, 255),
                     fill: bool = False, layer: int = 10, line_width_m: float = 0.2) -> None:
        """Draw (or redraw) a polygon/polyline in sumo-gui; does nothing without the GUI."""
        if not self.gui:
            return
        with self._calls(f"polygon({poly_id})"):
            shape = [(float(x), float(y)) for x, y in points_m]
            if poly_id in self._api.polygon.getIDList():
                self._api.polygon.setShape(poly_id, shape)
            else:
                self._api.polygon.add(poly_id, shape, color, fill, "sumo_lc", layer,
                                      line_width_m)

    # -- internals -----------------------------------------------------------------------------
    @contextmanager
    def _calls(self, what: str) -> Iterator[None]:
        if not self._open:
            raise SumoStartError(f"{what}: the SUMO session is closed")
        try:
            yield
        except _errors(self._api) as err:
            raise SumoStartError(f"SUMO error in {what} at t = "
                                 f"{_safe_time(self._api)}: {_one_line(err)}") from None


def _state(veh_id: str, r: Mapping[int, Any]) -> SumoVehicle:
    fx, fy = r[_C.VAR_POSITION]
    return SumoVehicle(
        veh_id=veh_id, front_x_m=fx, front_y_m=fy, yaw_rad=yaw_from_navigation(r[_C.VAR_ANGLE]),
        speed_mps=r[_C.VAR_SPEED], accel_mps2=r[_C.VAR_ACCELERATION], length_m=r[_C.VAR_LENGTH],
        width_m=r[_C.VAR_WIDTH], lane_index=r[_C.VAR_LANE_INDEX],
        lane_pos_m=r[_C.VAR_LANEPOSITION], lateral_offset_m=r[_C.VAR_LANEPOSITION_LAT])


# -- process-level helpers ---------------------------------------------------------------------
def _gui_api() -> Any:
    if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY") or os.name == "nt"):
        raise SumoStartError("gui requested but no display is available (DISPLAY unset)")
    import traci  # the GUI needs a separate sumo-gui process; libsumo cannot drive it

    return traci


def _sumo_binary(name: str) -> str:
    exe = name + (".exe" if os.name == "nt" else "")
    try:
        import sumo

        candidate = Path(sumo.SUMO_HOME) / "bin" / exe
        if candidate.is_file():
            return str(candidate)
    except ImportError:
        pass
    found = shutil.which(name)
    if found is None:
        raise SumoStartError(f"{name} binary not found: install eclipse-sumo")
    return found


def _errors(api: Any) -> tuple[type[BaseException], ...]:
    return (api.TraCIException, api.FatalTraCIError)


def _close_quietly(api: Any) -> None:
    with suppress(Exception):  # closing a simulation that failed to start may raise
        api.close()


def _safe_time(api: Any) -> str:
    try:
        return f"{api.simulation.getTime():g} s"
    except Exception:
        return "?"


def _one_line(err: BaseException) -> str:
    lines = [ln.strip() for ln in str(err).strip().splitlines() if ln.strip()]
    return "; ".join(lines[:2]) if lines else type(err).__name__
