"""The user's own demand: SUMO route files read and checked against the network before SUMO
starts.

SUMO reads route files lazily (a broken vehicle far into the file fails the run minutes
in, or is dropped with a warning); :func:`read_demand` reads them whole first, as SUMO would
take them, and raises :class:`~sumo_lc.errors.ScenarioError` with one line naming the file
and what is wrong: not XML, not a ``<routes>`` file, a vehicle or flow without an id or a
route, a duplicate id, a route naming an edge the network does not have, or two consecutive
edges of a route that the network does not connect. ``<trip>`` and ``<flow>`` elements with
``from``/``to`` instead of a route are checked for their edges only (SUMO routes them).
:func:`check_route` checks an edge list (the ego's route) the same way; :func:`route_length_m`
is its length along the edges.
"""

from __future__ import annotations

import dataclasses
import itertools
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from sumo_lc.errors import ScenarioError

_VEHICLES = ("vehicle", "trip", "flow", "personFlow")


@dataclasses.dataclass(frozen=True)
class DemandVehicle:
    """One vehicle, trip or flow of a route file.

    Attributes:
        veh_id: its id (a flow's vehicles are ``<id>.<n>``).
        kind: ``vehicle``, ``trip`` or ``flow``.
        edges: its route's edges (empty for a trip or flow routed by SUMO from ``from``/``to``).
        depart_s: its departure time [s] (a flow's ``begin``; NaN when not a number, e.g.
            ``triggered``).
        source: the file it is in.
    """

    veh_id: str
    kind: str
    edges: tuple[str, ...]
    depart_s: float
    source: Path


@dataclasses.dataclass(frozen=True)
class Demand:
    """Every vehicle, trip and flow of the route files, by id."""

    vehicles: dict[str, DemandVehicle]

    def vehicle(self, veh_id: str, key: str) -> DemandVehicle:
        """Vehicle ``veh_id``; :class:`ScenarioError` naming ``key`` and the known ids when
        there is none (a flow's vehicles are not taken over: they have no fixed id in the
        files)."""
        found = self.vehicles.get(veh_id)
        if found is None or found.kind == "flow":
            known = sorted(v for v, d in self.vehicles.items() if d.kind != "flow")
            listing = ", ".join(known[:8]) + (", ..." if len(known) > 8 else "") or "none"
            raise ScenarioError(f"{key} = {veh_id!r}: no vehicle or trip of that id in the "
                                f"route files (vehicles: {listing})")
        return found


def _float(text: str | None) -> float:
    try:
        return float(text) if text is not None else 0.0
    except ValueError:
        return float("nan")


def read_demand(paths: Sequence[Path], net: Any, net_path: Path) -> Demand:
    """Read and check the route files ``paths`` against the sumolib network ``net``."""
    vehicles: dict[str, DemandVehicle] = {}
    for path in paths:
        if not path.is_file():
            raise ScenarioError(f"route file not found: {path}")
        try:
            root = ET.parse(path).getroot()
        except ET.ParseError as err:
            raise ScenarioError(f"route file {path}: not valid XML ({err})") from None
        if root.tag != "routes":
            raise ScenarioError(f"route file {path}: the root element is <{root.tag}>, "
                                "expected <routes> (a SUMO route file)")
        routes: dict[str, tuple[str, ...]] = {}
        for element in root.iter("route"):
            if element.get("id"):
                routes[element.get("id", "")] = tuple(element.get("edges", "").split())
        for element in root:
            if element.tag not in _VEHICLES:
                continue
            veh_id = element.get("id")
            if not veh_id:
                raise ScenarioError(f"route file {path}: a <{element.tag}> without an id")
            if veh_id in vehicles:
                raise ScenarioError(f"route file {path}: {element.tag} id {veh_id!r} given "
                                    f"twice (also in {vehicles[veh_id].source})")
            edges = _edges_of(element, routes, path)
            where = f"route file {path}: {element.tag} {veh_id!r}"
            if edges:
                check_route(edges, net, net_path, where)
            else:
                for end in ("from", "to"):
                    edge = element.get(end)
                    if edge is None:
                        raise ScenarioError(f"{where}: no route, no edges and no "
                                            f"'{end}' edge: SUMO cannot place it")
                    _check_edge(edge, net, net_path, where)
            kind = "flow" if element.tag in ("flow", "personFlow") else element.tag
            depart = element.get("begin") if kind == "flow" else element.get("depart")
            vehicles[veh_id] = DemandVehicle(veh_id, kind, edges, _float(depart), path)
    return Demand(vehicles)


def _edges_of(element: ET.Element, routes: dict[str, tuple[str, ...]],
              path: Path) -> tuple[str, ...]:
    route = element.get("route")
    if route is not None:
        if route not in routes:
            raise ScenarioError(f"route file {path}: {element.tag} {element.get('id')!r} "
                                f"names route {route!r}, which the file does not define")
        return routes[route]
    nested = element.find("route")
    if nested is not None:
        return tuple(nested.get("edges", "").split())
    return ()


def _check_edge(edge_id: str, net: Any, net_path: Path, where: str) -> None:
    if not net.hasEdge(edge_id):
        raise ScenarioError(f"{where}: edge {edge_id!r} is not in network {net_path.name}")


def check_route(edges: Sequence[str], net: Any, net_path: Path, where: str) -> None:
    """Refuse (:class:`ScenarioError`, one line starting with ``where``) an empty route, an
    edge the network lacks, or two consecutive edges the network does not connect."""
    if not edges:
        raise ScenarioError(f"{where}: an empty route")
    for edge in edges:
        _check_edge(edge, net, net_path, where)
    for a, b in itertools.pairwise(edges):
        if net.getEdge(b) not in net.getEdge(a).getOutgoing():
            raise ScenarioError(f"{where}: edge {a!r} does not lead to edge {b!r} in network "
                                f"{net_path.name}: the route does not connect")


def route_length_m(edges: Sequence[str], net: Any) -> float:
    """Length of a (checked) route along its edges [m]."""
    return float(sum(net.getEdge(e).getLength() for e in edges))
