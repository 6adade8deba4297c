"""The ego's road in a run: the frame the ego sees the road in, the frame its plant moves in,
and the mapping of a controller's reference from the one to the other.

Perception, the controller, the records and the run's ending work in the *road frame*: x
along the ego's lane from its start, y from its centre line towards the target lane (to the
left for a change to the left, to the right for one to the right: the mirrored frame), the
target lane's centre at y = W. The plant (and with it the MPC) works in a Cartesian frame,
since a vehicle model integrated in a curvilinear frame drives as if the road were straight
(:mod:`sumo_lc.geometry.lane_frame`).

- On a straight one-edge road both are one rigid
  :class:`~sumo_lc.geometry.frames.RoadFrame` (:func:`straight_road`): a controller's
  reference goes to the MPC as it is, and every number is what it is without this module.
- On a road of several edges or with bends (:func:`road_along_route`), the road frame is the
  (s, d) frame of the ego lane's chain along the route
  (:class:`~sumo_lc.geometry.lane_frame.LaneFrame` over the smoothed
  :class:`~sumo_lc.geometry.polyline.PolylineLane` of the route's lanes, mirrored for a change
  to the right), and the plant's frame is the rigid frame tangent to that lane at the ego's
  foot point at the takeover, with its x equal to the lane's s there (mirrored with it: the
  plant, the MPC and the records' a_y see a change to the right as one to +y, as on a
  straight road). A controller plans in the road frame as on a straight road;
  :meth:`EgoRoad.plant_reference` lays the reference along the lane
  (:func:`~sumo_lc.geometry.frenet.lay_along`: the plan's (x, y) become (s, d), its curvature
  adds to the road's) and hands the MPC that path, with the road's curvature, in the plant's
  frame.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from sumo_lc.config.sections import EgoConfig
from sumo_lc.controllers.interface import EgoBody
from sumo_lc.cosim.sumo.facade import SumoVehicle
from sumo_lc.cosim.sumo.network import (
    EgoLaneAlongRoute,
    RoadGeometry,
    ego_frame_at,
    ego_lane_along_route,
)
from sumo_lc.geometry.frames import RoadFrame
from sumo_lc.geometry.frenet import CartesianState, lay_along
from sumo_lc.geometry.lane_frame import LaneFrame
from sumo_lc.geometry.lanes import Lane, StraightLane
from sumo_lc.planning.trajectory import COLUMNS, Trajectory
from sumo_lc.vehicle.params import VehicleParams
from sumo_lc.vehicle.params import VehicleState as PlantState

EXTENSION_STEP_S = 0.1
"""Sample spacing of the straight continuation :meth:`EgoRoad.plant_reference` appends in
the road frame past a reference's end [s]."""


@dataclasses.dataclass(eq=False)
class EgoRoad:
    """The ego's road frame, its plant's frame and the lanes side by side.

    Attributes:
        frame: the road frame (a ``RoadFrame`` on a straight road, else a ``LaneFrame``).
        plant_frame: the plant's Cartesian frame in network coordinates.
        lanes: the lanes side by side along the ego's route, rightmost first, as lanes of
            :mod:`sumo_lc.geometry.lanes` (the argument of
            :func:`~sumo_lc.geometry.occupancy.lane_of`).
        extension_s: how long past its end a reference is continued straight in the road
            frame before it is laid along the lane [s] (at least the MPC's horizon).
        lane_end_x_m: road-frame x where the ego's lane ends along the route (an
            acceleration lane; inf where it goes on to the route's end): the
            controller's :attr:`~sumo_lc.controllers.interface.RunSetup.lane_end_x_m`.
        change_from_x_m: road-frame x where the lanes beside the ego's begin (the start of
            an on-ramp's acceleration lane; -inf where they run from the route's start):
            :attr:`~sumo_lc.controllers.interface.RunSetup.change_from_x_m`.
    """

    frame: RoadFrame | LaneFrame
    plant_frame: RoadFrame
    lanes: tuple[Lane, ...]
    extension_s: float = 1.0
    lane_end_x_m: float = math.inf
    change_from_x_m: float = -math.inf
    _mapped: tuple[Trajectory, Trajectory] | None = dataclasses.field(default=None,
                                                                       repr=False)

    @property
    def curved(self) -> bool:
        """Whether the road frame is a lane's (s, d) frame (else the plant's own frame)."""
        return isinstance(self.frame, LaneFrame)

    def lane_curvature_at(self, x_m: float) -> float:
        """Curvature of the ego lane's centre line at road x ``x_m`` in the road frame,
        positive turning towards +y (the target lane's side) [1/m] (0 when straight)."""
        if not isinstance(self.frame, LaneFrame):
            return 0.0
        return float(self.frame.curvature_at(x_m))

    def road_ay(self, speed_mps: float, x_m: float, y_m: float) -> float:
        """The road's part of a lateral acceleration at road-frame point (x, y) and speed
        ``speed_mps``: what keeping that offset takes, v^2 kappa_r / (1 - kappa_r d)
        [m/s^2] (:func:`~sumo_lc.geometry.frenet.lateral_accel_parts`; 0 when straight)."""
        if not isinstance(self.frame, LaneFrame):
            return 0.0
        kappa = self.lane_curvature_at(x_m)
        d = y_m + self.frame.origin_d_m if self.frame.side == 1 else y_m - self.frame.origin_d_m
        return speed_mps**2 * kappa / (1.0 - kappa * d)

    def reference_manoeuvre_ay(self, reference: Trajectory, tracked: Trajectory) -> float:
        """The manoeuvre's own part of the tracked reference point's a_y [m/s^2]: its a_y
        (``tracked``, the one-sample reference the MPC had, in the plant's frame) less the
        road's part where that point is in the road frame (``reference``, the controller's)."""
        ay = float(tracked.ay_mps2[0])
        if not self.curved:
            return ay
        x, y = reference.columns_at(float(tracked.time_s[0]), ("x_m", "y_m"))[:, 0]
        return ay - self.road_ay(float(tracked.speed_mps[0]), float(x), float(y))

    def body_from_plant(self, state: PlantState, ego: EgoConfig) -> EgoBody:
        """The plant's state as the ego's body in the road frame."""
        x, y, yaw = state.x_m, state.y_m, state.yaw_rad
        if self.curved:
            x, y, yaw = self.frame.pose_to_road(*self.plant_frame.pose_to_network(x, y, yaw))
        return EgoBody(x, y, yaw, state.speed_mps, ego.length, ego.width, ego.cg_to_front)

    def bodies(self, state: PlantState, in_sumo: SumoVehicle,
               ego: EgoConfig) -> tuple[EgoBody, EgoBody]:
        """The plant's body and SUMO's ego (its front bumper moved back to the CoM along its
        heading) in the road frame, projected together (the loop's per-step ego on a bent
        road)."""
        la = ego.cg_to_front
        px, py, pyaw = self.plant_frame.pose_to_network(state.x_m, state.y_m, state.yaw_rad)
        sx = in_sumo.front_x_m - la * math.cos(in_sumo.yaw_rad)
        sy = in_sumo.front_y_m - la * math.sin(in_sumo.yaw_rad)
        if isinstance(self.frame, LaneFrame):
            x, y, yaw = self.frame.poses_to_road(np.array((px, sx)), np.array((py, sy)),
                                                 np.array((pyaw, in_sumo.yaw_rad)))
        else:
            poses = (self.frame.pose_to_road(px, py, pyaw),
                     self.frame.pose_to_road(sx, sy, in_sumo.yaw_rad))
            x, y, yaw = (np.array(v) for v in zip(*poses, strict=True))
        plant = EgoBody(float(x[0]), float(y[0]), float(yaw[0]), state.speed_mps, ego.length,
                        ego.width, la)
        sumo = EgoBody(float(x[1]), float(y[1]), float(yaw[1]), in_sumo.speed_mps,
                       in_sumo.length_m, in_sumo.width_m, la)
        return plant, sumo

    def plant_reference(self, reference: Trajectory) -> Trajectory:
        """A controller's reference (road frame) as the path the MPC tracks (plant frame).

        On a straight road it is ``reference`` itself. Otherwise the reference, continued
        straight in the road frame for :attr:`extension_s` past its end and cut where the
        lane ends (:func:`within_lane`), is laid along the ego lane
        (:func:`~sumo_lc.geometry.frenet.lay_along`) and put in the plant's frame; a_y is
        v^2 kappa of the laid path. The last reference mapped is kept, so a plan handed
        over every period is mapped once."""
        if not isinstance(self.frame, LaneFrame):
            return reference
        if self._mapped is not None and self._mapped[0] is reference:
            return self._mapped[1]
        mapped = _laid_along(extended(reference, self.extension_s), self.frame,
                             self.plant_frame)
        self._mapped = (reference, mapped)
        return mapped


def extended(reference: Trajectory, duration_s: float,
             step_s: float = EXTENSION_STEP_S) -> Trajectory:
    """``reference`` with samples appended every ``step_s`` for ``duration_s`` past its end,
    on the straight line :meth:`~sumo_lc.planning.trajectory.Trajectory.at` extends it along
    (the last speed and heading, no curvature, no acceleration)."""
    n = max(1, math.ceil(duration_s / step_s))
    tau = step_s * np.arange(1, n + 1)
    v, psi = float(reference.speed_mps[-1]), float(reference.heading_rad[-1])
    tail = {
        "time_s": reference.time_s[-1] + tau,
        "x_m": reference.x_m[-1] + v * math.cos(psi) * tau,
        "y_m": reference.y_m[-1] + v * math.sin(psi) * tau,
        "heading_rad": np.full(n, psi), "curvature_1pm": np.zeros(n),
        "speed_mps": np.full(n, v), "ax_mps2": np.zeros(n), "ay_mps2": np.zeros(n),
    }
    return Trajectory(**{name: np.concatenate([getattr(reference, name), tail[name]])
                         for name in COLUMNS})


def within_lane(reference: Trajectory, frame: LaneFrame) -> Trajectory:
    """``reference`` up to its first sample past the end of the frame's lane (the road's
    end along the route; at least its first two samples): no lane to lay it along beyond."""
    beyond = np.flatnonzero(reference.x_m + frame.origin_s_m > frame.lane.end_s_m)
    if beyond.size == 0:
        return reference
    n = max(int(beyond[0]), 2)
    return Trajectory(**{name: getattr(reference, name)[:n] for name in COLUMNS})


def _laid_along(reference: Trajectory, frame: LaneFrame, plant_frame: RoadFrame) -> Trajectory:
    """``reference`` (road frame) laid along the frame's lane and put in the plant's frame
    (both mirrored alike for a change to the right: curvature and a_y positive towards +y)."""
    reference = within_lane(reference, frame)
    laid = lay_along(frame.lane, CartesianState(
        reference.x_m, reference.y_m, reference.heading_rad, reference.speed_mps,
        reference.ax_mps2, reference.curvature_1pm), frame.origin_s_m, frame.origin_d_m,
        frame.side)
    xy = plant_frame.to_road(np.asarray(laid.x_m), np.asarray(laid.y_m))
    heading = np.unwrap(plant_frame.yaw_to_road(laid.yaw_rad))
    speed, kappa = np.asarray(laid.speed_mps), np.asarray(laid.curvature_1pm)
    if plant_frame.side == -1:
        kappa = -kappa
    return Trajectory(time_s=reference.time_s, x_m=xy[:, 0], y_m=xy[:, 1],
                      heading_rad=heading, curvature_1pm=kappa, speed_mps=speed,
                      ax_mps2=np.asarray(laid.accel_mps2), ay_mps2=speed**2 * kappa)


def straight_road(road: RoadGeometry, origin_lane: int = 0, side: int = 1) -> EgoRoad:
    """The one rigid frame of a straight one-edge road: origin at the start of lane
    ``origin_lane``, y towards the change (``side`` 1: to the left, -1: to the right, the
    mirrored frame)."""
    frame = ego_frame_at(road, 0.0, origin_lane, side=side)
    lanes = tuple(StraightLane.from_points(lane.shape_m[0], lane.shape_m[-1], lane.width_m)
                  for lane in road.lanes)
    return EgoRoad(frame, frame, lanes)


def ego_lane_of(road: RoadGeometry, origin_lane: int, side: int = 1) -> EgoLaneAlongRoute:
    """The ego's lane along the road's route: the chain through lane ``origin_lane`` of
    :attr:`~sumo_lc.cosim.sumo.network.RoadGeometry.edge_id`, continued beside the lane it
    merges into where it ends, its neighbour on ``side`` (1: left, -1: right;
    :func:`~sumo_lc.cosim.sumo.network.ego_lane_along_route`)."""
    return ego_lane_along_route(road.net_path, road.route_edges,
                                f"{road.edge_id}_{origin_lane}", side=side)


def road_along_route(road: RoadGeometry, ego: SumoVehicle, cg_to_front_m: float,
                     extension_s: float, along: EgoLaneAlongRoute, side: int = 1) -> EgoRoad:
    """The road frame of the ego's lane along the road's route (``along``, from
    :func:`ego_lane_of`; where it ends, :attr:`EgoRoad.lane_end_x_m`), and the plant's frame
    tangent to that lane at the ego's CoM's foot point where SUMO has the ego at the
    takeover; y towards the change (``side`` 1: to the left, -1: to the right, both frames
    mirrored)."""
    lane = along.lane
    lanes = along.beside(road.edge_id)
    frame = LaneFrame(lane, 0.0, 0.0, side)
    cx = ego.front_x_m - cg_to_front_m * math.cos(ego.yaw_rad)
    cy = ego.front_y_m - cg_to_front_m * math.sin(ego.yaw_rad)
    s0 = float(lane.local_coordinates(np.array((cx, cy)))[0])
    heading = float(lane.heading_at(s0))
    p = lane.position(s0, 0.0)
    plant_frame = RoadFrame(float(p[0]) - s0 * math.cos(heading),
                            float(p[1]) - s0 * math.sin(heading), heading, side)
    return EgoRoad(frame, plant_frame, lanes, extension_s, along.end_s_m,
                   along.start_s_m if along.start_s_m > 0.0 else -math.inf)


def steady_cornering(params: VehicleParams, speed_mps: float, curvature_1pm: float,
                     x_m: float, y_m: float, yaw_rad: float) -> PlantState:
    """The plant (:mod:`sumo_lc.vehicle.plant`: single track, Fiala tyres) driving a circle
    of curvature ``curvature_1pm`` at ``speed_mps`` in steady state, at the given pose: yaw
    rate r = v kappa, the axles' lateral forces sharing m v r in the ratio that balances the
    yaw moment, each axle's slip the Fiala force's inverse (fixed-point iteration from the
    linear tyre). The state of a car that has been following a bend."""
    r = speed_mps * curvature_1pm
    lf, lr = params.cg_to_front_axle, params.cg_to_rear_axle
    force = params.mass * speed_mps * r
    fyf, fyr = force * lr / (lf + lr), force * lf / (lf + lr)
    slip_r = _fiala_slip(fyr, params.cornering_stiffness_rear,
                         params.friction * params.rear_axle_load_n)
    vy = lr * r - speed_mps * math.tan(slip_r)  # alpha_r = atan((lr r - vy) / vx)
    steering = 0.0
    for _ in range(5):  # the front force acts through cos(delta)
        slip_f = _fiala_slip(fyf / math.cos(steering), params.cornering_stiffness_front,
                             params.friction * params.front_axle_load_n)
        steering = slip_f + math.atan((vy + lf * r) / speed_mps)
    return PlantState(vy, speed_mps, yaw_rad, r, y_m, x_m, steering_rad=steering)


def _fiala_slip(force_n: float, stiffness: float, limit_n: float) -> float:
    """The slip angle [rad] at which the Fiala tyre gives ``force_n`` (below saturation):
    Fy = C z (1 - C |z| / (3 mu Fz) + C^2 z^2 / (27 mu^2 Fz^2)), z = tan(alpha)."""
    z = force_n / stiffness
    for _ in range(30):
        q = stiffness * abs(z) / limit_n
        z = force_n / (stiffness * (1.0 - q / 3.0 + q * q / 27.0))
    return math.atan(z)
