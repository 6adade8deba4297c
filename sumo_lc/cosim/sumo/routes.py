"""Background traffic settings (the scenario's ``[traffic]`` table) and the SUMO route file.

:func:`routes_xml` is pure: it returns the ``.rou.xml`` text for the leader, the ego, the
background flows and their vehicle types; :func:`write_routes` writes it. Given the same
arguments the text is the same: all randomness (Poisson departures via ``period="exp(rate)"``,
speed factors drawn from ``normc(...)``, driver imperfection) is drawn by SUMO from its
``--seed`` (``SumoOptions.seed``; the scenario's ``[simulation] seed``). There is no
seed here, so one seed governs a run.

Departure positions are SUMO lane positions of the *front bumper* [m] from the start of the
road's route (its edges' SUMO lengths added up), written as SUMO's ``departPos`` on the edge
they fall on (with ``departEdge`` past the route's first edge).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np

from sumo_lc.config.traffic import TrafficConfig
from sumo_lc.cosim.sumo.network import EGO_LANE_INDEX, RoadGeometry

EGO_ID = "ego"
LEADER_ID = "leader"
CUT_IN_ID = "cutin"
EGO_TYPE = "ego_type"
LEADER_TYPE = "leader_type"
CUT_IN_TYPE = "cutin_type"
BACKGROUND_TYPE = "background"
ROUTE_ID = "road_route"


@dataclasses.dataclass(frozen=True)
class VehicleStart:
    """Where and how a controlled vehicle (leader, ego, cut-in car) enters the simulation.

    Attributes:
        front_pos_m: lane position of the front bumper at departure [m] (SUMO's departPos).
        speed_mps: speed at departure [m/s].
        length_m, width_m: vehicle dimensions [m].
        lane_index: departure lane (0 = the ego's lane).
        max_speed_mps: SUMO vType maxSpeed [m/s] (cap on what SUMO lets it drive).
    """

    front_pos_m: float
    speed_mps: float
    length_m: float
    width_m: float
    lane_index: int = EGO_LANE_INDEX
    max_speed_mps: float = 70.0

    def __post_init__(self) -> None:
        if self.length_m <= 0 or self.width_m <= 0:
            raise ValueError("VehicleStart needs a positive length and width")
        if self.speed_mps < 0 or self.speed_mps > self.max_speed_mps:
            raise ValueError(f"VehicleStart speed {self.speed_mps} m/s outside "
                             f"[0, {self.max_speed_mps}]")
        if self.front_pos_m < self.length_m:
            raise ValueError(f"VehicleStart front at {self.front_pos_m} m leaves the rear "
                             "before the road start")


def prefill_positions(traffic: TrafficConfig, road: RoadGeometry, lane: int, flow_vph: float,
                      seed: int, keep_clear: tuple[float, float] | None = None,
                      end_m: float | None = None) -> list[float]:
    """Front-bumper positions [m] of background vehicles already on ``lane`` at the start.

    The density of a stream of ``flow_vph`` at mean speed v is flow / v; spacings are that
    density's mean, drawn as a shifted exponential (Poisson arrivals) or constant (regular),
    never below a safe gap (length + minGap + v tau). ``keep_clear`` is a [from, to] stretch
    left free (where ego and leader enter). ``end_m`` (default: the road's end) stops the
    filling where vehicles can no longer matter. Seeded: the same seed, the same positions.
    """
    speed = traffic.mean_speed_mps(road.speed_limit_mps)
    mean_spacing = speed * 3600.0 / flow_vph
    safe = traffic.length_m + traffic.min_gap_m + speed * traffic.tau_s
    rng = np.random.default_rng([seed, lane])
    positions, pos = [], traffic.length_m + float(rng.uniform(0.0, mean_spacing))
    end = road.length_m - 1.0 if end_m is None else min(end_m, road.length_m - 1.0)
    while pos < end:
        if keep_clear is None or not keep_clear[0] <= pos <= keep_clear[1] + traffic.length_m:
            positions.append(round(pos, 3))
        extra = max(mean_spacing - safe, 0.0)
        pos += safe + (float(rng.exponential(extra)) if traffic.arrivals == "poisson"
                       else extra)
    return positions


def routes_xml(traffic: TrafficConfig, road: RoadGeometry, leader: VehicleStart | None,
               ego: VehicleStart, depart_s: float = 0.0,
               ego_lane_change_model: str | None = None, seed: int = 0,
               prefill_end_m: float | None = None,
               background_lane_change_model: str = "SL2015",
               cut_in: VehicleStart | None = None, insert_ego: bool = True) -> str:
    """The ``.rou.xml`` text: vehicle types, the route, leader, ego, the cut-in car (if any)
    and background flows.

    Leader, ego and the cut-in car (``cut_in``, the scripted car of ``[cut_in]``; None: no
    such car) depart at ``depart_s`` [s] exactly where and how fast their starts say, with
    ``insertionChecks="none"`` (SUMO would otherwise delay an unsafe insertion
    silently). Background flows enter lanes 0, 1 and 2 (where given) at the road start with
    their desired speed. Elements are written in departure order. ``ego_lane_change_model`` (e.g.
    ``"LC2013"``, ``"SL2015"``) sets the ego type's SUMO lane-change model, for baselines in
    which SUMO drives the ego. With ``traffic.prefill`` the road is already populated at
    ``depart_s`` (:func:`prefill_positions`, drawn with ``seed``) up to ``prefill_end_m``.
    The background type names its lane-change model (``background_lane_change_model``)
    rather than leaving SUMO to pick one by whether the sublane model is on. ``leader`` None:
    no scripted leader (``road.trigger = 'slower_vehicle'``: the user's traffic leads).
    ``insert_ego`` False: the ego's type only, no ego vehicle (it takes a vehicle of the
    user's route files over, :mod:`sumo_lc.cosim.takeover`).
    """
    for name, start in (("leader", leader), ("ego", ego), ("cut-in car", cut_in)):
        if start is None:
            continue
        if start.front_pos_m > road.length_m:
            raise ValueError(f"{name} front at {start.front_pos_m} m beyond the road "
                             f"({road.length_m} m)")
        if not 0 <= start.lane_index < len(road.lanes):
            raise ValueError(f"{name} lane {start.lane_index} not on edge {road.edge_id}")
    lines = [
        '<?xml version="1.0" encoding="UTF-8"?>',
        "<!-- written by sumo_lc.cosim.sumo.routes.routes_xml -->",
        "<routes>",
        _controlled_vtype(EGO_TYPE, ego, color="1,0,0", lane_change_model=ego_lane_change_model),
        *([_controlled_vtype(LEADER_TYPE, leader, color="0,0,1")] if leader else []),
        *([_controlled_vtype(CUT_IN_TYPE, cut_in, color="1,0.5,0")] if cut_in else []),
        "    " + _tag("vType", id=BACKGROUND_TYPE, vClass="passenger", length=traffic.length_m,
             width=traffic.width_m, accel=traffic.accel_mps2, decel=traffic.decel_mps2,
             sigma=traffic.sigma, tau=traffic.tau_s, minGap=traffic.min_gap_m,
             speedFactor=speed_factor_spec(traffic, road.speed_limit_mps),
             laneChangeModel=background_lane_change_model,
             **({"actionStepLength": traffic.action_step_s} if traffic.action_step_s else {}),
             **({} if traffic.lane_changes else {"lcKeepRight": 0, "lcSpeedGain": 0}),
             **({"lcOvertakeRight": 1} if traffic.overtake_right else {})),
        "    " + _tag("route", id=ROUTE_ID, edges=" ".join(road.route_edges)),
    ]
    # (depart, kind, order within kind, element): SUMO inserts in file order
    items: list[tuple[float, float, float, str]] = [
        *([(depart_s, 0, 0.0, _vehicle(LEADER_ID, LEADER_TYPE, leader, depart_s, road))]
          if leader else []),
        *([(depart_s, 1, 0.0, _vehicle(EGO_ID, EGO_TYPE, ego, depart_s, road))]
          if insert_ego else []),
    ]
    if cut_in is not None:
        items.append((depart_s, 0, -1.0, _vehicle(CUT_IN_ID, CUT_IN_TYPE, cut_in, depart_s, road)))
    clear = (ego.front_pos_m - ego.length_m - safe_distance_behind_m(traffic, road, ego),
             max(leader.front_pos_m if leader else ego.front_pos_m,
                 cut_in.front_pos_m if cut_in else 0.0) + 10.0)
    for lane, flow in enumerate(traffic.flows_vph):
        if flow <= 0:
            continue
        if lane >= len(road.lanes):
            raise ValueError(f"a background flow on lane {lane}, not on edge {road.edge_id}")
        if traffic.prefill:
            keep_clear = clear if lane == ego.lane_index else None
            # front to back, and only a collision check: the spacings are already safe for the
            # mean speed, and SUMO's speed check would refuse a car a faster one follows,
            # blocking every car after it in the lane
            positions = prefill_positions(traffic, road, lane, flow, seed, keep_clear,
                                          prefill_end_m)
            for k, pos in reversed(list(enumerate(positions))):
                items.append((depart_s, 2 + 0.5 * lane, -pos, _tag(
                    "vehicle", id=f"pre_lane{lane}.{k}", type=BACKGROUND_TYPE, route=ROUTE_ID,
                    depart=depart_s, departLane=lane, **_depart_at(road, pos),
                    departSpeed="desired",
                    insertionChecks="collision")))
        rate = (
            {"period": f"exp({_num(flow / 3600.0)})"}
            if traffic.arrivals == "poisson" else {"vehsPerHour": flow}
        )
        items.append((traffic.first_depart_s, 4 + lane, 0.0, _tag(
            "flow", id=f"bg_lane{lane}", type=BACKGROUND_TYPE, route=ROUTE_ID,
            begin=traffic.first_depart_s, end=traffic.end_s, departLane=lane, departPos="base",
            departSpeed="desired", **rate)))
    lines += ["    " + text for *_, text in sorted(items)]
    lines.append("</routes>")
    return "\n".join(lines) + "\n"


def write_routes(path: Path | str, traffic: TrafficConfig, road: RoadGeometry,
                 leader: VehicleStart | None, ego: VehicleStart, depart_s: float = 0.0,
                 ego_lane_change_model: str | None = None, seed: int = 0,
                 background_lane_change_model: str = "SL2015",
                 prefill_end_m: float | None = None,
                 cut_in: VehicleStart | None = None, insert_ego: bool = True) -> Path:
    """Write :func:`routes_xml` to ``path`` and return the path."""
    out = Path(path)
    out.write_text(routes_xml(traffic, road, leader, ego, depart_s, ego_lane_change_model,
                              seed, prefill_end_m, background_lane_change_model, cut_in,
                              insert_ego),
                   encoding="utf-8")
    return out


def _controlled_vtype(type_id: str, start: VehicleStart, color: str,
                      lane_change_model: str | None = None) -> str:
    # sigma 0 and speedFactor 1: the vehicle is driven by TraCI, SUMO must not perturb it.
    extra = {} if lane_change_model is None else {"laneChangeModel": lane_change_model}
    return "    " + _tag("vType", id=type_id, vClass="passenger", length=start.length_m,
                         width=start.width_m, maxSpeed=start.max_speed_mps, sigma=0,
                         speedFactor=1, color=color, **extra)


def _vehicle(veh_id: str, type_id: str, start: VehicleStart, depart_s: float,
             road: RoadGeometry) -> str:
    return _tag("vehicle", id=veh_id, type=type_id, route=ROUTE_ID, depart=depart_s,
                departLane=start.lane_index, **_depart_at(road, start.front_pos_m),
                departSpeed=start.speed_mps, insertionChecks="none")


def _depart_at(road: RoadGeometry, route_pos_m: float) -> dict[str, object]:
    """SUMO's ``departPos`` (and ``departEdge``, the index of the route's edge, past its
    first edge) of a front bumper ``route_pos_m`` along the route."""
    index, pos = road.locate(route_pos_m)
    return {"departPos": pos} if index == 0 else {"departEdge": index, "departPos": pos}


def _tag(name: str, **attrs: object) -> str:
    body = " ".join(f"{k}={quoteattr(_num(v) if isinstance(v, float | int) else str(v))}"
                    for k, v in attrs.items())
    return f"<{name} {body}/>"


def safe_distance_behind_m(traffic: TrafficConfig, road: RoadGeometry,
                           ego: VehicleStart) -> float:
    """How far behind the ego's rear no background car is prefilled in its lane [m]: what the
    fastest one (``speed_max``) needs to slow to the ego's speed at its comfortable
    deceleration after its reaction time, v tau + (v^2 - v_ego^2) / (2 b), plus its minGap and
    10 m, so that a rear-end before the ego does anything is impossible."""
    scale = road.speed_limit_mps if traffic.speed_basis == "limit_factor" else 1.0
    fastest = traffic.speed_max * scale
    slowing = max(fastest**2 - ego.speed_mps**2, 0.0) / (2.0 * traffic.decel_mps2)
    return fastest * traffic.tau_s + slowing + traffic.min_gap_m + 10.0


def speed_factor_spec(traffic: TrafficConfig, speed_limit_mps: float) -> str:
    """SUMO ``speedFactor`` distribution ``normc(mean,dev,min,max)`` (factors of the limit)."""
    divisor = 1.0 if traffic.speed_basis == "limit_factor" else speed_limit_mps
    vals = (traffic.speed_mean, traffic.speed_std, traffic.speed_min, traffic.speed_max)
    return "normc(" + ",".join(_num(v / divisor) for v in vals) + ")"


def _num(v: float | int) -> str:
    return repr(float(v)) if isinstance(v, float) else str(v)
