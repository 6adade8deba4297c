"""A scenario's road and demand as the user gives them (``[road]``), checked before SUMO starts.

:func:`check_user_road` reads the network (``road.network``) and the route files
(``road.routes``, :mod:`sumo_lc.cosim.sumo.demand`), finds the ego's route (``road.ego_route``,
the route of ``road.ego_vehicle``, or the network's one edge) and refuses, with one line
each: a network or route file that does not parse or that SUMO would reject, an ego route
whose edges do not connect, a takeover point off the route, an unknown vehicle id, vehicle
ids that clash with sumo_lc's own (``ego``, ``leader``, ``cutin``), and ``road.trigger =
'lane_end'`` where the ego's lane does not end along its route.

The co-simulation drives what passes: the ego inserted by sumo_lc along any route, or a
vehicle of the route files taken over (:mod:`sumo_lc.cosim.takeover`): one straight edge in
the rigid frame of :mod:`sumo_lc.geometry.frames`; several edges, bends, a lane that ends in
the frame of the ego's lane along the route, :mod:`sumo_lc.cosim.ego_road`. What depends on
where a taken-over vehicle is at the takeover (its lane, whether that lane ends) is checked
there.
"""

from __future__ import annotations

import dataclasses
import xml.etree.ElementTree as ET
from pathlib import Path

from sumo_lc.config.sections import RoadConfig, SimulationConfig
from sumo_lc.cosim.sumo.demand import Demand, check_route, read_demand, route_length_m
from sumo_lc.cosim.sumo.network import load_road, read_net, route_lane_chains
from sumo_lc.errors import ScenarioError, SumoStartError

RESERVED_IDS = ("ego", "leader", "cutin")
"""The ids of sumo_lc's own vehicles (:mod:`sumo_lc.cosim.sumo.routes`): the user's demand
may not use them."""


@dataclasses.dataclass(frozen=True)
class UserRoad:
    """The checked road and demand of a scenario.

    Attributes:
        route_files: the user's route files, resolved (empty: none).
        demand: what they hold (None without route files).
        ego_route: the edges the ego drives.
        route_length_m: their length [m].
        lane_ends: whether the ego's lane ends along its route (``road.trigger = 'lane_end'``;
            for a vehicle taken over: whether a lane of its route does).
    """

    route_files: tuple[Path, ...]
    demand: Demand | None
    ego_route: tuple[str, ...]
    route_length_m: float
    lane_ends: bool


def route_files(road: RoadConfig, network: Path) -> tuple[Path, ...]:
    """``road.routes`` as paths: comma-separated, each absolute or relative to the network's
    folder."""
    out = []
    for part in road.routes.split(","):
        if part.strip():
            path = Path(part.strip())
            out.append(path if path.is_absolute() else network.parent / path)
    return tuple(out)


def check_user_road(road: RoadConfig, simulation: SimulationConfig,
                    network: Path) -> UserRoad:
    """Check ``[road]`` against its network and route files (see the module docstring);
    :class:`~sumo_lc.errors.ScenarioError` (or
    :class:`~sumo_lc.errors.SumoStartError` for a network that does not parse) on the first
    problem."""
    if network.is_file():
        try:
            root = ET.parse(network).getroot()
        except ET.ParseError as err:
            raise SumoStartError(f"road.network: {network}: not valid XML ({err})") from None
        if root.tag != "net":
            raise SumoStartError(f"road.network: {network}: the root element is <{root.tag}>, "
                                 "expected <net> (a SUMO network, as netconvert writes it)")
    net = read_net(network)
    files = route_files(road, network)
    demand = read_demand(files, net, network) if files else None
    if demand is not None:
        clash = sorted(set(RESERVED_IDS) & set(demand.vehicles) - {road.ego_vehicle})
        if clash:
            raise ScenarioError(f"road.routes: vehicle id {clash[0]!r} is one of sumo_lc's own "
                                f"({', '.join(RESERVED_IDS)}): rename it in "
                                f"{demand.vehicles[clash[0]].source}")
    normal = [e for e in net.getEdges() if e.getFunction() != "internal"]
    if road.ego_vehicle:
        assert demand is not None  # RoadConfig refuses ego_vehicle without routes
        vehicle = demand.vehicle(road.ego_vehicle, "road.ego_vehicle")
        if not vehicle.edges:
            raise ScenarioError(f"road.ego_vehicle = {road.ego_vehicle!r}: a trip SUMO routes "
                                "from its 'from'/'to' edges has no route to check the takeover "
                                "against: give it a route (edges) in the route file")
        edges = vehicle.edges
    elif road.ego_route:
        edges = tuple(road.ego_route.split())
        check_route(edges, net, network, f"road.ego_route = {road.ego_route!r}")
    elif len(normal) == 1:
        edges = (normal[0].getID(),)
    else:
        try:  # sumo_lc's own route along a road whose edges form one chain (curve.net.xml)
            edges = load_road(network).route_edges
        except SumoStartError:  # a network that forks: the route is the user's to give
            ids = ", ".join(sorted(e.getID() for e in normal)[:8])
            raise ScenarioError(f"network {network.name} has {len(normal)} edges ({ids}, ...): "
                                "give the ego's route, road.ego_route = 'EDGE EDGE ...', or "
                                "road.ego_vehicle") from None
    length = route_length_m(edges, net)
    first = net.getEdge(edges[0])
    if road.ego_vehicle and road.takeover_position > length:
        raise ScenarioError(f"road.takeover_position = {road.takeover_position!r} m is off the "
                            f"route of {road.ego_vehicle!r} ({length:.1f} m along "
                            f"{' '.join(edges)}): expected at most {length:.1f} m, or -1")
    own_route = not (files or road.ego_route or road.ego_vehicle)
    if own_route and len(edges) > 1:
        if simulation.ego_start > length:
            raise ScenarioError(f"simulation.ego_start = {simulation.ego_start!r} m is off the "
                                f"road ({length:.1f} m along {' '.join(edges)}): expected at "
                                "most that")
    elif not road.ego_vehicle and simulation.ego_start > first.getLength():
        raise ScenarioError(f"simulation.ego_start = {simulation.ego_start!r} m is off the "
                            f"ego's first edge {edges[0]!r} ({first.getLength():.1f} m), where "
                            "it is inserted: expected at most that")
    if road.ego_vehicle:
        return _taken_over(road, files, demand, edges, length, network)
    if road.ego_lane >= first.getLaneNumber():
        raise ScenarioError(f"road.ego_lane = {road.ego_lane}: edge {edges[0]!r} has lanes 0 "
                            f"to {first.getLaneNumber() - 1}")
    lane_ends = False
    if len(edges) > 1 or road.trigger == "lane_end":
        chains = route_lane_chains(network, edges)
        start = f"{edges[0]}_{road.ego_lane}"
        chain = next(c for c in chains if c.first_edge == 0 and c.lane_ids[0] == start)
        change = next((e for e in edges if net.getEdge(e).getLaneNumber() >= 2), edges[0])
        there = next((i for i in chain.lane_ids if i.rpartition("_")[0] == change), "")
        if there != f"{change}_{road.ego_lane}":
            what = f"continues as lane {there!r}" if there else "does not reach it"
            raise ScenarioError(f"road.ego_lane = {road.ego_lane}: the ego's lane {start!r} "
                                f"{what} on edge {change!r}, the route's first edge of two or "
                                "more lanes, where the change happens: expected a route on "
                                "which the ego's lane keeps its index up to there")
    if road.trigger == "lane_end":
        if not chain.ends:
            raise ScenarioError(f"road.trigger = 'lane_end': lane {start!r} does not end along "
                                f"the ego's route ({' '.join(edges)}): expected a route on "
                                "which the ego's lane ends (an acceleration lane, a lane drop)")
        lane_ends = True
    return UserRoad(files, demand, edges, length, lane_ends)


def _taken_over(road: RoadConfig, files: tuple[Path, ...], demand: Demand | None,
                edges: tuple[str, ...], length: float, network: Path) -> UserRoad:
    """The checks of a vehicle taken over that do not depend on where it is then: with
    ``road.trigger = 'lane_end'`` a lane of its route must end along it."""
    ends = any(c.ends for c in route_lane_chains(network, edges))
    if road.trigger == "lane_end" and not ends:
        raise ScenarioError(f"road.trigger = 'lane_end': no lane ends along the route of "
                            f"{road.ego_vehicle!r} ({' '.join(edges)}): expected a route on "
                            "which a lane ends (an acceleration lane, a lane drop)")
    return UserRoad(files, demand, edges, length, ends)
