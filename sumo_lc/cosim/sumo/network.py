"""The road network: building it with netconvert, reading its geometry, mapping the ego frame.

The network is kept as netconvert plain-XML sources (``networks/two_lane.nod.xml`` and
``networks/two_lane.edg.xml``) beside the built ``networks/two_lane.net.xml``. By default lane 0
(right) is the ego's lane, lane 1 (left) the target lane; SUMO drives on the right, so the ego
changes to the left, which is +y in the ego frame of docs/METHOD.md. A scenario may start the
ego in any lane (``road.ego_lane``) and change to either side: :func:`ego_frame_at` with
``side`` = -1 mirrors the frame for a change to the right, so that the target lane is at +y.

Geometry is always read from the ``.net.xml`` with sumolib, never hard-coded. On a straight
one-edge road the ego frame (origin on the ego lane's centre line, x along the lane, y to the
left) is a rigid transform of network coordinates taken from the lane's direction
(:func:`ego_frame_at`); on a road of several edges or with bends it is the ego lane's (s, d)
frame along the route (:mod:`sumo_lc.cosim.ego_road`).

Rebuild the network with ``python -m sumo_lc.cosim.sumo.network build``
(see ``networks/README.md``).
"""

from __future__ import annotations

import argparse
import dataclasses
import itertools
import math
import os
import shutil
import subprocess
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any, cast

import numpy as np

from sumo_lc.config.resources import installed_data_dir, networks_dir
from sumo_lc.errors import ScenarioError, SumoStartError
from sumo_lc.geometry.frames import RoadEdges, RoadFrame
from sumo_lc.geometry.lanes import StraightLane
from sumo_lc.geometry.polyline import SMOOTHING_M, PolylineLane

NETWORK_NAME = "two_lane"
"""Stem of the project's network files: ``two_lane.nod.xml``, ``.edg.xml``, ``.net.xml``."""


def default_network() -> Path:
    """The built two-lane network shipped with sumo_lc (in the shipped ``networks/`` folder)."""
    return networks_dir() / f"{NETWORK_NAME}.net.xml"


def __getattr__(name: str) -> Path:
    """``NETWORKS_DIR`` and ``DEFAULT_NETWORK``, resolved when first read (PEP 562).

    ``NETWORKS_DIR`` is the shipped ``networks/`` folder (the repository's in a checkout or
    editable install, the package's copy in a wheel install; see
    :func:`sumo_lc.config.resources.networks_dir`), ``DEFAULT_NETWORK`` its built network.
    Resolved on access so that importing this module never fails on a broken install.
    """
    if name == "NETWORKS_DIR":
        return networks_dir()
    if name == "DEFAULT_NETWORK":
        return default_network()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")

NETCONVERT_OPTIONS = (
    "--no-turnarounds", "true",
    "--no-internal-links", "true",
    "--offset.disable-normalization", "true",
)
"""Options passed to netconvert besides the input and output files (reproducible output)."""

EGO_LANE_INDEX = 0
TARGET_LANE_INDEX = 1


@dataclasses.dataclass(frozen=True)
class LaneGeometry:
    """One lane as read from the network.

    Attributes:
        lane_id: SUMO lane id, e.g. ``"road_0"``.
        index: lane index on its edge (0 = rightmost).
        width_m: lane width [m].
        length_m: lane length [m].
        speed_limit_mps: lane speed limit [m/s].
        shape_m: centre-line polyline in network coordinates, shape (n, 2) [m], read-only.
    """

    lane_id: str
    index: int
    width_m: float
    length_m: float
    speed_limit_mps: float
    shape_m: np.ndarray

    def __post_init__(self) -> None:
        shape = np.array(self.shape_m, dtype=float).reshape(-1, 2)
        shape.setflags(write=False)
        object.__setattr__(self, "shape_m", shape)

    def heading_at(self, lane_pos_m: float) -> float:
        """Direction of the centre line at ``lane_pos_m`` [rad, CCW from network +x]."""
        i = self._segment(lane_pos_m)
        d = self.shape_m[i + 1] - self.shape_m[i]
        return math.atan2(d[1], d[0])

    def point_at(self, lane_pos_m: float) -> np.ndarray:
        """Centre-line point at distance ``lane_pos_m`` from the lane start, shape (2,) [m]."""
        i = self._segment(lane_pos_m)
        cum = self._cumulative()
        a, b = self.shape_m[i], self.shape_m[i + 1]
        seg = cum[i + 1] - cum[i]
        frac = 0.0 if seg == 0 else (lane_pos_m - cum[i]) / seg
        return a + frac * (b - a)

    def _cumulative(self) -> np.ndarray:
        return np.concatenate(([0.0], np.cumsum(np.hypot(*np.diff(self.shape_m, axis=0).T))))

    def _segment(self, lane_pos_m: float) -> int:
        cum = self._cumulative()
        i = int(np.searchsorted(cum, lane_pos_m, side="right")) - 1
        return min(max(i, 0), len(self.shape_m) - 2)


@dataclasses.dataclass(frozen=True)
class RoadGeometry:
    """The multi-lane road the manoeuvre happens on, as read from a ``.net.xml``: one edge,
    or several joined into one road (:attr:`route`).

    Attributes:
        net_path: the network file it was read from.
        edge_id: the SUMO edge carrying the lanes (the route's first, or on a route that
            starts on fewer lanes, such as an on-ramp's, its first of two or more).
        length_m: length of the road, the sum of its edges' SUMO lengths [m].
        lanes: lanes by index of ``edge_id``, rightmost (index 0, the ego's lane) first.
    """

    net_path: Path
    edge_id: str
    length_m: float
    lanes: tuple[LaneGeometry, ...]
    route: tuple[str, ...] = ()
    """The edges every vehicle drives, in order (empty: ``edge_id`` alone)."""
    edge_lengths_m: tuple[float, ...] = ()
    """SUMO's length of each edge of :attr:`route` [m] (empty: ``length_m``)."""

    @property
    def route_edges(self) -> tuple[str, ...]:
        """The edges of the vehicles' route, in driving order (the first is ``edge_id``)."""
        return self.route or (self.edge_id,)

    @property
    def straight(self) -> bool:
        """Whether the road is one straight edge: every lane's shape one segment (the ego
        frame is then the rigid :class:`~sumo_lc.geometry.frames.RoadFrame`)."""
        return len(self.route_edges) == 1 and all(len(ln.shape_m) == 2 for ln in self.lanes)

    def locate(self, route_pos_m: float) -> tuple[int, float]:
        """(index in :attr:`route_edges`, position on that edge [m]) of a position along the
        route counted in SUMO's edge lengths from the first edge's start: what SUMO's
        ``departEdge`` and ``departPos`` take. A position on the boundary of two edges is on
        the earlier one."""
        lengths = self.edge_lengths_m or (self.length_m,)
        pos = route_pos_m
        for index, length in enumerate(lengths):
            if pos <= length or index == len(lengths) - 1:
                return index, pos
            pos -= length
        raise AssertionError("unreachable")

    @property
    def ego_lane(self) -> LaneGeometry:
        """Lane 0: the ego's (and leader's) lane."""
        return self.lanes[EGO_LANE_INDEX]

    @property
    def target_lane(self) -> LaneGeometry:
        """Lane 1: the target lane, left of the ego's lane."""
        return self.lanes[TARGET_LANE_INDEX]

    @property
    def speed_limit_mps(self) -> float:
        """Speed limit of the ego's lane [m/s]."""
        return self.ego_lane.speed_limit_mps

    @property
    def edges(self) -> RoadEdges:
        """The road's outer edge lines in the road frame (y = 0 on the ego lane's centre; the
        lanes side by side, rightmost first)."""
        right = -0.5 * self.ego_lane.width_m
        return RoadEdges(right, right + sum(lane.width_m for lane in self.lanes))

    def edges_from(self, origin: int, side: int = 1) -> RoadEdges:
        """The road's outer edge lines in the road frame of a change from lane ``origin``
        (y = 0 on its centre line, y to the left for ``side`` = 1, to the right for -1)."""
        if origin == EGO_LANE_INDEX and side == 1:
            return self.edges
        below = 0.5 * self.lanes[origin].width_m + sum(ln.width_m for ln in self.lanes[:origin])
        above = 0.5 * self.lanes[origin].width_m + sum(
            ln.width_m for ln in self.lanes[origin + 1:])
        return RoadEdges(-below, above) if side == 1 else RoadEdges(-above, below)

    @property
    def lane_centre_spacing_m(self) -> float:
        """Distance between the ego lane's and the target lane's centre lines [m] (W)."""
        return 0.5 * (self.ego_lane.width_m + self.target_lane.width_m)

    def spacing_m(self, origin: int, target: int) -> float:
        """Distance between the centre lines of lanes ``origin`` and ``target`` (neighbours)
        [m]: W of a change between them."""
        return 0.5 * (self.lanes[origin].width_m + self.lanes[target].width_m)

    def lane_index_of(self, index: int) -> LaneGeometry:
        """Lane ``index`` (SUMO's, 0 = rightmost); :class:`ScenarioError` naming the network
        and its lanes when there is no such lane."""
        if not 0 <= index < len(self.lanes):
            raise ScenarioError(f"network {self.net_path.name}: edge {self.edge_id!r} has "
                                f"lanes 0 to {len(self.lanes) - 1}, no lane {index}")
        return self.lanes[index]


def ego_frame_at(road: RoadGeometry, lane_pos_m: float, lane_index: int = EGO_LANE_INDEX,
                 lateral_offset_m: float = 0.0, side: int = 1) -> RoadFrame:
    """The ego frame with its origin ``lane_pos_m`` along lane ``lane_index``'s centre line.

    ``lateral_offset_m`` shifts the origin to the left of the centre line [m] (0 for the
    paper's start state). x points along the lane, y to its left (``side`` = 1, a change to
    the left) or to its right (``side`` = -1, a change to the right: the mirrored frame).
    """
    lane = road.lanes[lane_index]
    heading = lane.heading_at(lane_pos_m)
    p = lane.point_at(lane_pos_m)
    return RoadFrame(
        origin_x_m=float(p[0] - math.sin(heading) * lateral_offset_m),
        origin_y_m=float(p[1] + math.cos(heading) * lateral_offset_m),
        heading_rad=heading, side=side,
    )


def load_road(net_path: Path | str | None = None, edge_id: str | None = None,
              route: Sequence[str] | None = None) -> RoadGeometry:
    """Read the road geometry from a ``.net.xml`` with sumolib (default: the shipped network).

    ``edge_id`` may be omitted when the network has one normal edge, or several that form
    one road without a choice (each leading to one next edge, as the shipped curve's): then
    :attr:`RoadGeometry.route` lists them and ``lanes`` are the first edge's. On a network
    that forks (the on-ramp) ``route`` gives the ego's route (edge ids, each leading to the
    next): :attr:`RoadGeometry.route` is it, and ``lanes`` (with ``edge_id``) are those of
    its first edge of two or more lanes, where the change can happen (the on-ramp's
    ``merge_lane`` for the route ``ramp merge_lane main_out``). Raises
    :class:`SumoStartError` naming the path when the file is missing or unreadable, a route
    edge is missing or does not lead to the next, or the edge has fewer than two lanes.
    """
    path = default_network() if net_path is None else Path(net_path)
    net = _read_net(path)
    edges = [e for e in net.getEdges() if e.getFunction() != "internal"]
    chain: tuple[Any, ...] = ()
    if route is not None and len(route) > 1:
        chain = _given_route(net, path, route)
        edge = next((e for e in chain if e.getLaneNumber() >= 2), chain[0])
    elif route is not None or edge_id is not None:
        edge_id = route[0] if route is not None else edge_id
        if not net.hasEdge(edge_id):
            raise SumoStartError(f"network {path} has no edge {edge_id!r}")
        edge = net.getEdge(edge_id)
    else:
        if len(edges) != 1:
            chain = _through_route(path, edges)
        edge = chain[0] if chain else edges[0]
    lanes = tuple(
        LaneGeometry(
            lane_id=lane.getID(),
            index=lane.getIndex(),
            width_m=float(lane.getWidth()),
            length_m=float(lane.getLength()),
            speed_limit_mps=float(lane.getSpeed()),
            shape_m=np.array(lane.getShape(), dtype=float),
        )
        for lane in sorted(edge.getLanes(), key=lambda ln: ln.getIndex())
    )
    if len(lanes) < 2:
        raise SumoStartError(
            f"network {path}: edge {edge.getID()!r} has {len(lanes)} lane(s), need 2"
        )
    if not chain:
        return RoadGeometry(
            net_path=path, edge_id=edge.getID(), length_m=float(edge.getLength()), lanes=lanes
        )
    lengths = tuple(float(e.getLength()) for e in chain)
    return RoadGeometry(net_path=path, edge_id=edge.getID(), length_m=sum(lengths),
                        lanes=lanes, route=tuple(e.getID() for e in chain),
                        edge_lengths_m=lengths)


def _given_route(net: Any, path: Path, route: Sequence[str]) -> tuple[Any, ...]:
    """The sumolib edges of ``route``; :class:`SumoStartError` naming a missing edge or two
    consecutive edges the network does not connect."""
    for edge_id in route:
        if not net.hasEdge(edge_id):
            raise SumoStartError(f"network {path} has no edge {edge_id!r}")
    edges = tuple(net.getEdge(e) for e in route)
    for a, b in itertools.pairwise(edges):
        if b not in a.getOutgoing():
            raise SumoStartError(f"network {path}: edge {a.getID()!r} does not lead to edge "
                                 f"{b.getID()!r}")
    return edges


def _through_route(path: Path, edges: list[Any]) -> tuple[Any, ...]:
    """The one route through every normal edge of a network of several: from the one edge
    nobody drives onto, each edge leading to exactly one next edge. :class:`SumoStartError`
    naming the edges when the network is not such a chain (a junction with a choice, an
    on-ramp, two roads)."""
    ids = {e.getID() for e in edges}

    def following(edge: Any) -> list[Any]:
        return sorted({e for e in edge.getOutgoing() if e.getID() in ids},
                      key=lambda e: e.getID())

    entered = {n.getID() for e in edges for n in following(e)}
    starts = sorted(e.getID() for e in edges if e.getID() not in entered)
    if len(starts) != 1:
        names = ", ".join(starts) or "none (a loop)"
        raise SumoStartError(f"network {path}: the edges do not form one road without a "
                             f"choice (roads start at {names}); sumo_lc runs on one road "
                             f"(one edge, or edges each leading to one next edge)")
    by_id = {e.getID(): e for e in edges}
    route = [by_id[starts[0]]]
    while nxt := following(route[-1]):
        if len(nxt) != 1 or len(route) > len(edges):
            names = ", ".join(e.getID() for e in nxt)
            raise SumoStartError(f"network {path}: edge {route[-1].getID()!r} leads to "
                                 f"{names}: the edges do not form one road without a choice")
        route.append(nxt[0])
    if len(route) != len(edges):
        raise SumoStartError(f"network {path}: edges off the road from {starts[0]!r}: "
                             f"the edges do not form one road without a choice")
    return tuple(route)


def read_net(path: Path) -> Any:
    """The sumolib network of ``path`` (:class:`SumoStartError` naming it when missing or
    unreadable)."""
    return _read_net(path)


def _read_net(path: Path) -> Any:
    """The sumolib network of ``path``; :class:`SumoStartError` naming it when missing or
    unreadable."""
    if not path.is_file():
        raise SumoStartError(f"network file not found: {path}")
    import sumolib  # local: sumolib's import is slow and only needed here

    try:
        return sumolib.net.readNet(str(path))
    except Exception as err:  # sumolib raises sax / value errors of several kinds
        raise SumoStartError(f"cannot read network {path}: {_one_line(err)}") from None


def lane_from_shape(shape_m: np.ndarray, width_m: float, lane_id: str = "",
                    smoothing_m: float = SMOOTHING_M) -> StraightLane | PolylineLane:
    """One SUMO lane as a :class:`~sumo_lc.geometry.lanes.Lane`: a straight lane (s = 0 at
    its first point) when its shape is one segment, else a smoothed polyline lane."""
    shape = np.asarray(shape_m, dtype=float).reshape(-1, 2)
    if len(shape) == 2:
        return StraightLane.from_points(shape[0], shape[1], width_m)
    return PolylineLane.from_shape(shape, width_m, lane_id, smoothing_m)


def load_lane(net_path: Path | str, lane_id: str,
              smoothing_m: float = SMOOTHING_M) -> StraightLane | PolylineLane:
    """Lane ``lane_id`` of a ``.net.xml`` (read with sumolib) as a lane of
    :mod:`sumo_lc.geometry.lanes`. :class:`SumoStartError` names a missing lane."""
    path = Path(net_path)
    net = _read_net(path)
    lane = _sumo_lane(net, path, lane_id)
    return lane_from_shape(np.array(lane.getShape(), dtype=float), float(lane.getWidth()),
                           lane_id, smoothing_m)


def load_lane_sequence(net_path: Path | str, lane_ids: Sequence[str],
                       smoothing_m: float = SMOOTHING_M) -> PolylineLane:
    """Lanes ``lane_ids`` of a ``.net.xml``, each connected to the next, joined into one
    :class:`~sumo_lc.geometry.lanes.PolylineLane` (s from the first lane's start; the gaps
    SUMO leaves at junctions bridged by the smoothing). :class:`SumoStartError` names a
    missing lane or two consecutive lanes without a connection."""
    path = Path(net_path)
    if not lane_ids:
        raise SumoStartError(f"network {path}: an empty lane sequence")
    net = _read_net(path)
    lanes = [_sumo_lane(net, path, lane_id) for lane_id in lane_ids]
    for a, b in itertools.pairwise(lanes):
        if b.getID() not in {c.getToLane().getID() for c in a.getOutgoing()}:
            raise SumoStartError(f"network {path}: lane {a.getID()!r} does not connect to "
                                 f"lane {b.getID()!r}")
    return PolylineLane.from_shapes([np.array(ln.getShape(), dtype=float) for ln in lanes],
                                    [float(ln.getWidth()) for ln in lanes], tuple(lane_ids),
                                    smoothing_m)


def route_lane_ids(net_path: Path | str, edge_ids: Sequence[str], lane_index: int) -> tuple[
        str, ...]:
    """The ids of lane ``lane_index`` of each edge of a route (``<edge>_<index>``, checked
    against the network): the argument :func:`load_lane_sequence` takes."""
    path = Path(net_path)
    net = _read_net(path)
    ids = []
    for edge_id in edge_ids:
        if not net.hasEdge(edge_id):
            raise SumoStartError(f"network {path} has no edge {edge_id!r}")
        lanes = net.getEdge(edge_id).getLanes()
        if not 0 <= lane_index < len(lanes):
            raise SumoStartError(f"network {path}: edge {edge_id!r} has {len(lanes)} lane(s), "
                                 f"no lane index {lane_index}")
        ids.append(lanes[lane_index].getID())
    return tuple(ids)


@dataclasses.dataclass(frozen=True)
class LaneChain:
    """Lanes of consecutive edges of a route, each connected to the next, as one lane.

    Attributes:
        lane_ids: the SUMO lanes, in driving order.
        first_edge: index (in the route) of the edge of the first lane.
        ends: whether the chain stops before the route's last edge: its last lane has no
            connection onto the route's next edge (an acceleration lane, a lane drop).
        lane: the chain as a lane of :mod:`sumo_lc.geometry.lanes` (a
            :class:`~sumo_lc.geometry.lanes.StraightLane` for one one-segment lane).
    """

    lane_ids: tuple[str, ...]
    first_edge: int
    ends: bool
    lane: StraightLane | PolylineLane


def route_lane_chains(net_path: Path | str, edge_ids: Sequence[str],
                      smoothing_m: float = SMOOTHING_M) -> tuple[LaneChain, ...]:
    """Every lane along a route, followed through the network's connections into chains.

    Edge by edge, each lane of the next edge continues the chain of a lane that connects
    to it (a straight-on connection first; each chain continues into one lane), else it
    starts a chain; a chain whose last lane has no connection onto the next edge ends
    there. Chains are ordered by their first edge, then by lane index. Raises
    :class:`SumoStartError` naming a missing edge or two consecutive edges without a
    connection.
    """
    path = Path(net_path)
    return _route_lane_chains(_read_net(path), path, edge_ids, smoothing_m)


def _route_lane_chains(net: Any, path: Path, edge_ids: Sequence[str],
                       smoothing_m: float) -> tuple[LaneChain, ...]:
    if not edge_ids:
        raise SumoStartError(f"network {path}: an empty route")
    for edge_id in edge_ids:
        if not net.hasEdge(edge_id):
            raise SumoStartError(f"network {path} has no edge {edge_id!r}")
    edges = [net.getEdge(e) for e in edge_ids]
    chains: list[list[Any]] = [[lane] for lane in edges[0].getLanes()]
    firsts = [0] * len(chains)
    open_chains = list(range(len(chains)))
    for i, (edge, following) in enumerate(itertools.pairwise(edges), start=1):
        links = [(c.getDirection() != "s", k, c.getToLane().getID())
                 for k in open_chains for c in chains[k][-1].getOutgoing()
                 if c.getToLane().getEdge().getID() == following.getID()]
        if not links:
            raise SumoStartError(f"network {path}: edge {edge.getID()!r} does not lead to "
                                 f"edge {following.getID()!r}")
        continued: dict[str, int] = {}
        for _, k, to_id in sorted(links):
            if to_id not in continued and k not in continued.values():
                continued[to_id] = k
        open_chains = []
        for lane in following.getLanes():
            found = continued.get(lane.getID())
            if found is None:
                chains.append([lane])
                firsts.append(i)
                k = len(chains) - 1
            else:
                k = found
                chains[k].append(lane)
            open_chains.append(k)
    last = len(edges) - 1
    out = []
    for k, lanes in enumerate(chains):
        ids = tuple(lane.getID() for lane in lanes)
        shapes = [np.array(lane.getShape(), dtype=float) for lane in lanes]
        widths = [float(lane.getWidth()) for lane in lanes]
        if len(lanes) == 1:
            lane = lane_from_shape(shapes[0], widths[0], ids[0], smoothing_m)
        else:
            lane = PolylineLane.from_shapes(shapes, widths, ids, smoothing_m)
        out.append(LaneChain(ids, firsts[k], firsts[k] + len(lanes) - 1 < last, lane))
    return tuple(sorted(out, key=lambda c: (c.first_edge, _lane_index(c.lane_ids[0]))))


@dataclasses.dataclass(frozen=True)
class EgoLaneAlongRoute:
    """The lane the ego's road frame follows along its route, and where the ego's own lane
    ends on it.

    Attributes:
        chain: the ego's lane chain (:class:`LaneChain`).
        lane: the frame's lane: the chain's lane where the chain runs to the route's end;
            where it ends (an acceleration lane), the chain's shapes followed by those of
            the lanes of its left neighbour's chain beyond the edge where it ends, shifted
            to the right by the distance between the two lanes' centre lines (the ending
            lane's centre line continued beside the lane it merges into, so that the target
            lane stays at d = W there).
        end_s_m: arc length on :attr:`lane` where the ego's lane ends: the foot of its last
            shape point (inf where it does not end).
        chains: every lane chain along the route (:func:`route_lane_chains`).
        start_s_m: arc length on :attr:`lane` where the chain reaches the lane it was asked
            for (its first point's foot; 0 when that is the chain's first lane): on an
            on-ramp, where the acceleration lane and its neighbours begin.
    """

    chain: LaneChain
    lane: StraightLane | PolylineLane
    end_s_m: float
    chains: tuple[LaneChain, ...] = ()
    start_s_m: float = 0.0

    def beside(self, edge_id: str) -> tuple[StraightLane | PolylineLane, ...]:
        """The lanes side by side on edge ``edge_id``, rightmost first: the chains through
        its lanes, the ego's as :attr:`lane`."""
        on_edge = sorted(((_lane_index(i), c) for c in self.chains for i in c.lane_ids
                          if i.rpartition("_")[0] == edge_id), key=lambda pair: pair[0])
        return tuple(self.lane if c is self.chain else c.lane for _, c in on_edge)


def ego_lane_along_route(net_path: Path | str, edge_ids: Sequence[str], lane_id: str,
                         smoothing_m: float = SMOOTHING_M, side: int = 1) -> EgoLaneAlongRoute:
    """The lane chain of :func:`route_lane_chains` through lane ``lane_id`` of the route,
    continued past its end beside its left neighbour where it ends (see
    :class:`EgoLaneAlongRoute`; beside its right neighbour, shifted to its left, for
    ``side`` = -1: the lane a change to the right from an ending lane merges into).
    :class:`SumoStartError` when no chain holds ``lane_id``."""
    path = Path(net_path)
    net = _read_net(path)
    chains = _route_lane_chains(net, path, edge_ids, smoothing_m)
    chain = next((c for c in chains if lane_id in c.lane_ids), None)
    if chain is None:
        raise SumoStartError(f"network {path}: lane {lane_id!r} is not on the route "
                             f"{' '.join(edge_ids)}")
    piece = chain.lane_ids.index(lane_id)
    if not chain.ends:
        return EgoLaneAlongRoute(chain, chain.lane, math.inf, chains,
                                 _piece_start_m(chain.lane, piece))
    last = chain.lane_ids[-1]
    edge, _, index = last.rpartition("_")
    neighbour = f"{edge}_{int(index) + side}"
    beside = (next((c for c in chains if neighbour in c.lane_ids), None)
              if int(index) + side >= 0 else None)
    lanes = [net.getLane(i) for i in chain.lane_ids]
    end_point = np.array(lanes[-1].getShape()[-1], dtype=float)
    if beside is None:  # no lane to merge into on that side: the frame ends with the lane
        return EgoLaneAlongRoute(chain, chain.lane, float(
            chain.lane.local_coordinates(end_point)[0]), chains,
            _piece_start_m(chain.lane, piece))
    spacing = 0.5 * (float(lanes[-1].getWidth()) + float(net.getLane(neighbour).getWidth()))
    after = [net.getLane(i) for i in beside.lane_ids[beside.lane_ids.index(neighbour) + 1:]]
    shapes = [np.array(ln.getShape(), dtype=float) for ln in lanes]
    shapes += [offset_polyline(np.array(ln.getShape(), dtype=float), -side * spacing)
               for ln in after]
    widths = [float(ln.getWidth()) for ln in (*lanes, *after)]
    ids = (*chain.lane_ids, *("" for _ in after))
    lane = PolylineLane.from_shapes(shapes, widths, ids, smoothing_m)
    return EgoLaneAlongRoute(chain, lane, float(lane.local_coordinates(end_point)[0]), chains,
                             _piece_start_m(lane, piece))


def _piece_start_m(lane: StraightLane | PolylineLane, piece: int) -> float:
    """Arc length where piece ``piece`` of a lane sequence begins (0 for the first)."""
    return 0.0 if piece == 0 else float(cast(PolylineLane, lane).piece_starts_m[piece])


def offset_polyline(shape_m: np.ndarray, offset_m: float) -> np.ndarray:
    """A polyline moved ``offset_m`` to its left (negative: to its right), shape (n, 2): each
    point along the mean of its segments' left normals, scaled so that straight stretches
    keep their distance exactly."""
    pts = np.asarray(shape_m, dtype=float).reshape(-1, 2)
    seg = np.diff(pts, axis=0)
    unit = seg / np.hypot(seg[:, 0], seg[:, 1])[:, None]
    normals = np.column_stack((-unit[:, 1], unit[:, 0]))
    at = np.vstack((normals[:1], normals[:-1] + normals[1:], normals[-1:]))
    at /= np.hypot(at[:, 0], at[:, 1])[:, None]
    first = np.vstack((normals[:1], normals))  # the segment before each point (or after)
    scale = 1.0 / np.maximum(np.einsum("ij,ij->i", at, first), 0.5)
    return pts + offset_m * at * scale[:, None]


def _lane_index(lane_id: str) -> int:
    return int(lane_id.rpartition("_")[2])


def _sumo_lane(net: Any, path: Path, lane_id: str) -> Any:
    edge_id, _, index = lane_id.rpartition("_")
    if net.hasEdge(edge_id) and index.isdigit():
        lanes = net.getEdge(edge_id).getLanes()
        if int(index) < len(lanes):
            return lanes[int(index)]
    raise SumoStartError(f"network {path} has no lane {lane_id!r}")


def check_lane_width(road: RoadGeometry, lane_width_m: float, tol_m: float = 1e-6,
                     lanes: Sequence[int] = (EGO_LANE_INDEX, TARGET_LANE_INDEX)) -> None:
    """Raise :class:`ScenarioError` unless lanes ``lanes`` (default: 0 and 1; SUMO's indices)
    are ``lane_width_m`` wide."""
    for lane in (road.lane_index_of(k) for k in lanes):
        if abs(lane.width_m - lane_width_m) > tol_m:
            raise ScenarioError(
                f"scenario lane width {lane_width_m:g} m disagrees with network "
                f"{road.net_path.name}: lane {lane.lane_id} is {lane.width_m:g} m wide"
            )


def netconvert_binary() -> Path:
    """The netconvert executable of the eclipse-sumo package (else the one on PATH)."""
    exe = "netconvert.exe" if os.name == "nt" else "netconvert"
    try:
        import sumo

        candidate = Path(sumo.SUMO_HOME) / "bin" / exe
        if candidate.is_file():
            return candidate
    except ImportError:
        pass
    found = shutil.which("netconvert")
    if found is None:
        raise SumoStartError("netconvert not found: install eclipse-sumo")
    return Path(found)


def build_network(sources_dir: Path | str | None = None, output_dir: Path | str | None = None,
                  name: str = NETWORK_NAME) -> Path:
    """Run netconvert on ``<name>.nod.xml`` and ``<name>.edg.xml`` in ``sources_dir``
    (and on ``<name>.con.xml``, the lane-to-lane connections, where there is one).

    ``sources_dir`` defaults to the shipped ``networks/`` folder: the repository's in a
    checkout or editable install. Writes ``<name>.net.xml`` into ``output_dir`` (default:
    ``sources_dir``) and returns its path. netconvert runs in ``sources_dir`` with relative
    input names, so the output differs between builds only in the date and version of its
    header comment. Refuses (:class:`SumoStartError`) to write into an installed wheel's copy
    of the networks, which belongs to the installer: pass ``output_dir`` there.
    """
    src = (networks_dir() if sources_dir is None else Path(sources_dir)).resolve()
    out_dir = src if output_dir is None else Path(output_dir).resolve()
    nod, edg, con = (src / f"{name}.{kind}.xml" for kind in ("nod", "edg", "con"))
    for f in (nod, edg):
        if not f.is_file():
            raise SumoStartError(f"network source not found: {f}")
    installed = installed_data_dir("networks")
    if installed is not None and out_dir.is_relative_to(installed.resolve()):
        raise SumoStartError(
            f"not writing into the installed package's networks ({out_dir}): that copy "
            f"belongs to pip; pass --output DIR, or rebuild in a source checkout "
            f"(pip install -e .)")
    out_dir.mkdir(parents=True, exist_ok=True)
    out = out_dir / f"{name}.net.xml"
    out_arg = out.name if out_dir == src else str(out)
    cmd = [str(netconvert_binary()), "--node-files", nod.name, "--edge-files", edg.name,
           *(("--connection-files", con.name) if con.is_file() else ()),
           "--output-file", out_arg, *NETCONVERT_OPTIONS]
    proc = subprocess.run(cmd, cwd=src, capture_output=True, text=True, check=False)
    if proc.returncode != 0:
        msg = (proc.stderr or proc.stdout).strip().splitlines()
        raise SumoStartError(f"netconvert failed on {src}: {msg[-1] if msg else proc.returncode}")
    return out


def _one_line(err: BaseException) -> str:
    text = str(err).strip().splitlines()
    return text[0] if text else type(err).__name__


def main(argv: list[str] | None = None) -> int:
    """``python -m sumo_lc.cosim.sumo.network build [--name NAME] [--sources DIR]
    [--output DIR]``."""
    parser = argparse.ArgumentParser(prog="python -m sumo_lc.cosim.sumo.network",
                                     description="Rebuild the SUMO network from its sources.")
    sub = parser.add_subparsers(dest="command", required=True)
    build = sub.add_parser("build", help="run netconvert on the plain-XML sources")
    build.add_argument("--sources", type=Path, default=None,
                       help="folder of the .nod.xml/.edg.xml sources (default: the shipped "
                            "networks/, the repository's in a checkout or editable install)")
    build.add_argument("--name", default=NETWORK_NAME,
                       help=f"stem of the sources, <name>.nod.xml etc. (default: {NETWORK_NAME})")
    build.add_argument("--output", type=Path, default=None,
                       help="folder to write the .net.xml into (default: the sources' folder; "
                            "required when sumo-lc is installed non-editable)")
    args = parser.parse_args(argv)
    try:
        out = build_network(args.sources, args.output, args.name)
    except SumoStartError as err:
        print(f"error: {err}", file=sys.stderr)
        return err.exit_code
    print(out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
