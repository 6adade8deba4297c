"""One row per SUMO step: what the run records, in the columns of ``timeseries.csv``.

The tracking columns (:data:`sumo_lc.control.tracking.TIMESERIES_COLUMNS`, positions converted to
network coordinates) are followed by the traffic around the ego: the leader, gap, TTC,
headway, DRAC to it, the target-lane leader and follower, where SUMO has the ego and how far
that is from the plant's pose. A baseline run (SUMO drives the ego) has the same columns,
NaN where there is no reference or MPC.
"""

from __future__ import annotations

import math

import pandas as pd

from sumo_lc.config.sections import EgoConfig
from sumo_lc.control.tracking import TIMESERIES_COLUMNS, TrackingSample
from sumo_lc.controllers.interface import EgoBody, Neighbour, Surroundings
from sumo_lc.cosim.sumo.facade import SumoVehicle
from sumo_lc.geometry.frames import RoadFrame
from sumo_lc.geometry.lane_frame import LaneFrame
from sumo_lc.kpi import safety
from sumo_lc.vehicle.params import VehicleState as PlantState


class StepRecorder:
    """Per-step records; one dict per step, a DataFrame at the end."""

    def __init__(self, road: RoadFrame | LaneFrame, lane_width_m: float) -> None:
        self.road = road
        self.lane_width_m = lane_width_m
        self.rows: list[dict[str, object]] = []

    def record(self, time_s: float, phase: str, ego_sumo: EgoBody, ego_state: SumoVehicle,
               sur: Surroundings, leader: SumoVehicle | None, tracking: dict | None,
               plant: EgoBody | None, others: tuple[SumoVehicle, ...] = (),
               note: str = "", ref_manoeuvre_ay: float = math.nan) -> None:
        """One step: the ego where SUMO has it (``ego_sumo``), SUMO's record of it, what it
        perceives, SUMO's leader record, the tracking row (None when SUMO drives) and the
        plant's body; ``others``: every other vehicle within sensor range; ``note``: the
        controller's one line on what it does and why (its decisions); ``ref_manoeuvre_ay``:
        the manoeuvre's own part of the reference's a_y (NaN without a reference)."""
        net_x, net_y, net_yaw = self.road.pose_to_network(ego_sumo.x_m, ego_sumo.y_m,
                                                          ego_sumo.yaw_rad)
        lead = sur.leader
        ego_v = ego_sumo.speed_mps
        gap = lead.gap_m if lead else math.nan
        row: dict[str, object] = {"time": time_s, "phase": phase, "note": note}
        if tracking is not None and plant is not None:
            row.update(tracking)
        else:  # SUMO drives the ego: the same columns, no reference and no MPC
            row.update(dict.fromkeys(TIMESERIES_COLUMNS[1:], math.nan))
            row.update(ego_x=net_x, ego_y=net_y, ego_heading=net_yaw,
                       ego_speed=ego_v, ego_accel=ego_state.accel_mps2, status="sumo",
                       fallback=False)
        t_lead, t_follow = sur.target_leader, sur.target_follower
        ttc, time_gap, drac = (safety.conflict_measures(gap, ego_v, lead.speed_mps) if lead
                               else (math.inf, math.inf, 0.0))
        seen = (next((n for n in sur.vehicles if n.veh_id == leader.veh_id), None)
                if leader is not None and isinstance(self.road, LaneFrame) else None)
        if seen is not None:  # perception has its centre in the lane's frame: no projection
            lx, ly, lyaw = seen.x_m, seen.y_m, seen.yaw_rad
        elif leader is not None:
            lx, ly, lyaw = self.road.pose_to_road(leader.front_x_m, leader.front_y_m,
                                                  leader.yaw_rad)
            half = 0.5 * leader.length_m
            lx, ly = lx - half * math.cos(lyaw), ly - half * math.sin(lyaw)
        else:
            lx = ly = lyaw = math.nan
        slowest = min(others, key=lambda o: o.accel_mps2, default=None)
        row.update(
            leader_x=leader.centre_m[0] if leader else math.nan,
            leader_y=leader.centre_m[1] if leader else math.nan,
            leader_speed=leader.speed_mps if leader else math.nan,
            leader_road_x=lx, leader_road_y=ly, leader_road_yaw=lyaw,
            leader_length=leader.length_m if leader else math.nan,
            leader_width=leader.width_m if leader else math.nan,
            gap_to_leader=gap,
            ttc_leader=ttc,
            time_gap_leader=time_gap,
            time_headway_leader=((gap + lead.length_m) / ego_v if lead and ego_v > 0
                                 else math.inf),
            drac=drac,
            lane_index=ego_state.lane_index,
            sumo_ego_x=net_x, sumo_ego_y=net_y,
            pose_discrepancy=(math.hypot(plant.x_m - ego_sumo.x_m, plant.y_m - ego_sumo.y_m)
                              if plant is not None else 0.0),
            road_x=ego_sumo.x_m, road_y=ego_sumo.y_m, road_yaw=ego_sumo.yaw_rad,
            ego_lane_offset=ego_sumo.y_m, target_lane_offset=ego_sumo.y_m - self.lane_width_m,
            lane_curvature=self._curvature_at(ego_sumo.x_m),
            ref_manoeuvre_ay=ref_manoeuvre_ay,
            ego_rear_road_x=ego_sumo.rear_x_m,
            **_neighbour_columns("target_leader", t_lead),
            ttc_target_leader=safety.conflict_measures(t_lead.gap_m, ego_v, t_lead.speed_mps)[0]
            if t_lead and t_lead.overlaps_laterally else math.inf,
            **_neighbour_columns("target_follower", t_follow),
            target_follower_front_road_x=t_follow.front_x_m if t_follow else math.nan,
            ttc_target_follower=safety.conflict_measures(
                t_follow.gap_m, t_follow.speed_mps, ego_v)[0]
            if t_follow and t_follow.overlaps_laterally else math.inf,
            drac_target_follower=safety.conflict_measures(
                t_follow.gap_m, t_follow.speed_mps, ego_v)[2]
            if t_follow and t_follow.overlaps_laterally else 0.0,
            others_min_accel=slowest.accel_mps2 if slowest else math.nan,
            others_min_accel_id=slowest.veh_id if slowest else "",
        )
        self.rows.append(row)

    def frame(self) -> pd.DataFrame:
        return pd.DataFrame(self.rows)

    def _curvature_at(self, x_m: float) -> float:
        """Curvature of the ego lane's centre line at road x ``x_m`` in the road frame,
        positive turning towards +y (the target lane's side) [1/m] (0 when straight)."""
        if isinstance(self.road, LaneFrame):
            return float(self.road.curvature_at(x_m))
        return 0.0


def ego_body_from_sumo(state: SumoVehicle, road: RoadFrame | LaneFrame,
                       cg_to_front_m: float) -> EgoBody:
    """SUMO's ego (front bumper) as its CoM in the road frame (on a lane's frame the CoM is
    found in network coordinates, then projected)."""
    if isinstance(road, LaneFrame):
        x, y, yaw = road.pose_to_road(
            state.front_x_m - cg_to_front_m * math.cos(state.yaw_rad),
            state.front_y_m - cg_to_front_m * math.sin(state.yaw_rad), state.yaw_rad)
        return EgoBody(x_m=x, y_m=y, yaw_rad=yaw, speed_mps=state.speed_mps,
                       length_m=state.length_m, width_m=state.width_m,
                       cg_to_front_m=cg_to_front_m)
    fx, fy, yaw = road.pose_to_road(state.front_x_m, state.front_y_m, state.yaw_rad)
    return EgoBody(
        x_m=fx - cg_to_front_m * math.cos(yaw),
        y_m=fy - cg_to_front_m * math.sin(yaw),
        yaw_rad=yaw, speed_mps=state.speed_mps, length_m=state.length_m,
        width_m=state.width_m, cg_to_front_m=cg_to_front_m)


def plant_body(state: PlantState, ego: EgoConfig) -> EgoBody:
    """The plant's state as the ego's body in the road frame (the plant works in it)."""
    return EgoBody(state.x_m, state.y_m, state.yaw_rad, state.speed_mps, ego.length,
                   ego.width, ego.cg_to_front)


def tracking_columns(sample: TrackingSample, road: RoadFrame) -> dict[str, object]:
    """The tracking row (tracking.TIMESERIES_COLUMNS) with positions in network coordinates
    (``road``: the plant's frame)."""
    sampled = sample.to_row()
    row: dict[str, object] = dict(sampled)
    for prefix in ("ego", "ref"):
        x, y, yaw = road.pose_to_network(float(sampled[f"{prefix}_x"]),
                                         float(sampled[f"{prefix}_y"]),
                                         float(sampled[f"{prefix}_heading"]))
        row[f"{prefix}_x"], row[f"{prefix}_y"], row[f"{prefix}_heading"] = x, y, yaw
    row.pop("time")
    return row


def _neighbour_columns(prefix: str, n: Neighbour | None) -> dict[str, object]:
    """A neighbour's id, gap [m] and pose in the road frame (centre, heading, size, speed)."""
    if n is None:
        return {f"{prefix}_id": "", f"{prefix}_gap": math.nan,
                **dict.fromkeys([f"{prefix}_{k}" for k in _POSE_KEYS], math.nan)}
    return {f"{prefix}_id": n.veh_id, f"{prefix}_gap": n.gap_m, f"{prefix}_road_x": n.x_m,
            f"{prefix}_road_y": n.y_m, f"{prefix}_road_yaw": n.yaw_rad,
            f"{prefix}_speed": n.speed_mps, f"{prefix}_length": n.length_m,
            f"{prefix}_width": n.width_m}


_POSE_KEYS = ("road_x", "road_y", "road_yaw", "speed", "length", "width")
