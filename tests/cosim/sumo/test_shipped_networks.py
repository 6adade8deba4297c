"""The curve, the three-lane motorway and the on-ramp: built from their sources, read with
sumolib into lanes, and driven in real SUMO (libsumo) along their lanes."""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
import sumolib

from sumo_lc.cosim.sumo.network import (
    NETWORKS_DIR,
    build_network,
    lane_from_shape,
    load_lane,
    load_lane_sequence,
    main,
    route_lane_chains,
    route_lane_ids,
)
from sumo_lc.errors import SumoStartError
from sumo_lc.geometry.boxes import OrientedBox
from sumo_lc.geometry.lanes import StraightLane
from sumo_lc.geometry.occupancy import LaneOccupancy, lane_of
from sumo_lc.geometry.polyline import PolylineLane

pytestmark = pytest.mark.slow  # SUMO driving traffic on every shipped network: pytest -m slow

SHIPPED = ("curve", "motorway3", "on_ramp")
CURVE_EDGES = ("approach", "left_bend", "right_bend", "exit")
LEFT_R_M, RIGHT_R_M = 400.0, 600.0
"""The bends' reference-line radii (networks/curve.edg.xml); lanes lie to the line's right."""
W = 3.5


def _net(name: str) -> Path:
    return NETWORKS_DIR / f"{name}.net.xml"


def _elements(net_path: Path) -> list[tuple[str, dict[str, str]]]:
    root = ET.parse(net_path).getroot()
    return [(el.tag, dict(el.attrib)) for el in root.iter()
            if el.tag in ("edge", "lane", "junction", "connection")]


@pytest.mark.parametrize("name", SHIPPED)
def test_committed_network_matches_its_sources(name: str, tmp_path: Path) -> None:
    rebuilt = build_network(NETWORKS_DIR, tmp_path, name=name)
    assert _elements(rebuilt) == _elements(_net(name))


def test_cli_builds_a_named_network(tmp_path: Path) -> None:
    assert main(["build", "--name", "on_ramp", "--output", str(tmp_path)]) == 0
    assert _elements(tmp_path / "on_ramp.net.xml") == _elements(_net("on_ramp"))
    assert main(["build", "--name", "nothing", "--output", str(tmp_path)]) != 0


def test_sumolib_reads_the_three_roads() -> None:
    curve = sumolib.net.readNet(str(_net("curve")))
    assert sorted(e.getID() for e in curve.getEdges()) == sorted(CURVE_EDGES)
    assert all(e.getLaneNumber() == 2 for e in curve.getEdges())
    motorway = sumolib.net.readNet(str(_net("motorway3")))
    (road,) = motorway.getEdges()
    assert road.getLaneNumber() == 3 and road.getLength() == 5000.0
    assert [ln.getWidth() for ln in road.getLanes()] == [W, W, W]
    assert road.getSpeed() == pytest.approx(36.11)
    ramp = sumolib.net.readNet(str(_net("on_ramp")))
    merge = ramp.getEdge("merge_lane")
    assert merge.getLaneNumber() == 3 and merge.getLength() == 250.0
    assert ramp.getEdge("main_in").getLaneNumber() == 2
    acceleration = merge.getLanes()[0]
    assert acceleration.getOutgoing() == []  # the acceleration lane ends
    assert [c.getToLane().getID() for c in ramp.getLane("ramp_0").getOutgoing()] == [
        "merge_lane_0"]
    # the ramp arrives in line with the acceleration lane
    assert ramp.getLane("ramp_0").getShape()[-1][1] == pytest.approx(
        acceleration.getShape()[0][1], abs=0.05)


@pytest.mark.parametrize("index, offset_m", [(0, 5.25), (1, 1.75)])
def test_curve_lanes_have_the_curvature_they_were_built_with(index: int,
                                                             offset_m: float) -> None:
    """Lane k's centre line is concentric with its bend's reference line: radius R + offset
    in the left bend (the lanes lie outside it), R - offset in the right bend. Away from the
    bends' ends (where curvature steps and the smoothing rounds it over tens of metres)."""
    ids = route_lane_ids(_net("curve"), CURVE_EDGES, index)
    lane = load_lane_sequence(_net("curve"), ids)
    starts = lane.piece_starts_m
    assert lane.lane_id_at(np.array(starts) + 1.0).tolist() == list(ids)
    for piece, radius in ((1, LEFT_R_M + offset_m), (2, -(RIGHT_R_M - offset_m))):
        s = np.linspace(starts[piece] + 60.0, starts[piece + 1] - 60.0, 200)
        k = lane.curvature_at(s) * radius
        assert np.mean(k) == pytest.approx(1.0, abs=3e-3)
        assert np.abs(k - 1.0).max() < 0.08
    straight = np.concatenate((np.linspace(10.0, starts[1] - 60.0, 50),
                               np.linspace(starts[3] + 60.0, lane.length_m - 10.0, 50)))
    assert np.abs(lane.curvature_at(straight)).max() < 1e-4
    # the bend lanes' arc lengths: a quarter of pi times their radii
    assert starts[2] - starts[1] == pytest.approx(math.pi / 4 * (LEFT_R_M + offset_m), abs=0.5)


def test_loading_lanes_and_refusing_bad_ones() -> None:
    assert isinstance(load_lane(_net("motorway3"), "road_2"), StraightLane)
    bend = load_lane(_net("curve"), "left_bend_0")
    assert isinstance(bend, PolylineLane) and bend.width_at(10.0) == W
    with pytest.raises(SumoStartError, match="no lane 'road_3'"):
        load_lane(_net("motorway3"), "road_3")
    with pytest.raises(SumoStartError, match="'ramp_0' does not connect to lane 'main_out_0'"):
        load_lane_sequence(_net("on_ramp"), ["ramp_0", "main_out_0"])
    with pytest.raises(SumoStartError, match="no lane index 2"):
        route_lane_ids(_net("curve"), CURVE_EDGES, 2)
    with pytest.raises(SumoStartError, match="no edge 'nowhere'"):
        route_lane_ids(_net("curve"), ["approach", "nowhere"], 0)
    assert isinstance(lane_from_shape(np.array([[0.0, 0.0], [5.0, 0.0]]), W), StraightLane)


def test_lane_chains_along_routes() -> None:
    """Every lane along a route, followed through the connections: on the on-ramp the
    acceleration lane is a chain of its own that ends, the main lanes run through; on the
    curve the chains are the lane sequences by index; on the straight road, straight lanes."""
    ramp_net = _net("on_ramp")
    main = route_lane_chains(ramp_net, ["main_in", "merge_lane", "main_out"])
    assert [(c.lane_ids, c.first_edge, c.ends) for c in main] == [
        (("main_in_0", "merge_lane_1", "main_out_0"), 0, False),
        (("main_in_1", "merge_lane_2", "main_out_1"), 0, False),
        (("merge_lane_0",), 1, True)]
    from_ramp = route_lane_chains(ramp_net, ["ramp", "merge_lane", "main_out"])
    assert [(c.lane_ids, c.ends) for c in from_ramp] == [
        (("ramp_0", "merge_lane_0"), True), (("merge_lane_1", "main_out_0"), False),
        (("merge_lane_2", "main_out_1"), False)]
    # where the acceleration lane ends, in its chain's s: its lane's end
    acceleration = from_ramp[0].lane
    end = sumolib.net.readNet(str(ramp_net)).getLane("merge_lane_0").getShape()[-1]
    assert acceleration.local_coordinates(np.array(end))[0] == pytest.approx(
        acceleration.length_m, abs=1e-3)
    # a car on the acceleration lane moving over its left line is in both lanes
    s = acceleration.piece_starts_m[1] + 100.0
    p = acceleration.position(s, 1.2)
    car = OrientedBox(p[0], p[1], float(acceleration.heading_at(s)), 4.8, 1.9)
    assert lane_of(car, [c.lane for c in from_ramp]) == LaneOccupancy((0, 1), 0)
    curve = route_lane_chains(_net("curve"), CURVE_EDGES)
    assert [c.lane_ids for c in curve] == [route_lane_ids(_net("curve"), CURVE_EDGES, k)
                                           for k in (0, 1)]
    straight = route_lane_chains(NETWORKS_DIR / "two_lane.net.xml", ["road"])
    assert all(isinstance(c.lane, StraightLane) and not c.ends for c in straight)
    with pytest.raises(SumoStartError, match="'main_in' does not lead to edge 'main_out'"):
        route_lane_chains(ramp_net, ["main_in", "main_out"])
    with pytest.raises(SumoStartError, match="no edge 'x'"):
        route_lane_chains(ramp_net, ["main_in", "x"])


# ------------------------------------------------------------------------- real SUMO


def _routes(path: Path, routes: dict[str, tuple[str, ...]],
            vehicles: list[tuple[str, str, float, int]], arrival: str = "max") -> Path:
    """A route file: ``routes`` by id, ``vehicles`` as (id, route, depart [s], lane), written
    in order of departure (SUMO ignores a vehicle listed after a later one)."""
    lines = ['<routes>',
             '  <vType id="car" length="4.8" width="1.9" maxSpeed="36" lcKeepRight="0"/>']
    lines += [f'  <route id="{rid}" edges="{" ".join(edges)}"/>' for rid, edges in
              routes.items()]
    lines += [f'  <vehicle id="{vid}" type="car" route="{rid}" depart="{t:g}" '
              f'departLane="{lane}" departSpeed="max" arrivalPos="{arrival}"/>'
              for vid, rid, t, lane in sorted(vehicles, key=lambda v: v[2])]
    path.write_text("\n".join([*lines, "</routes>"]), encoding="utf-8")
    return path


def _drive(net: Path, routes: Path, max_s: float = 400.0) -> Iterator[dict[str, tuple]]:
    """Run SUMO (libsumo) until every vehicle has arrived; yields, each 0.1 s step, every
    vehicle's (x, y) of its front bumper, lane id and yaw [rad, CCW from +x]. Fails on a
    teleport or a collision."""
    import libsumo

    libsumo.start(["sumo", "--net-file", str(net), "--route-files", str(routes),
                   "--step-length", "0.1", "--no-step-log", "true", "--seed", "1",
                   "--time-to-teleport", "-1", "--collision.action", "warn"])
    try:
        while libsumo.simulation.getMinExpectedNumber() > 0:
            assert libsumo.simulation.getTime() < max_s, "vehicles did not arrive"
            libsumo.simulationStep()
            assert libsumo.simulation.getCollidingVehiclesNumber() == 0
            assert libsumo.simulation.getStartingTeleportNumber() == 0
            yield {v: (*libsumo.vehicle.getPosition(v), libsumo.vehicle.getLaneID(v),
                       math.radians(90.0 - libsumo.vehicle.getAngle(v)))
                   for v in libsumo.vehicle.getIDList()}
    finally:
        libsumo.close()


def test_sumo_drives_the_curve_on_its_lanes(tmp_path: Path) -> None:
    """Cars in both lanes along all four edges: every step every car's front bumper is
    within 4 cm of its lane's centre line as read into a lane sequence (SUMO places it on
    the raw shape; the default smoothing rounds the curvature steps where the bends begin
    and end, which moves the line by a few centimetres there), s only grows, and
    :func:`lane_of` puts its footprint in SUMO's lane and in no other."""
    net = _net("curve")
    seqs = {k: load_lane_sequence(net, route_lane_ids(net, CURVE_EDGES, k)) for k in (0, 1)}
    routes = _routes(tmp_path / "curve.rou.xml", {"r": CURVE_EDGES},
                     [(f"c{k}_{i}", "r", 3.0 * i, k) for k in (0, 1) for i in range(3)])
    last_s: dict[str, float] = {}
    steps = seen = 0
    for cars in _drive(net, routes):
        steps += 1
        for k, lane in seqs.items():  # the cars in lane k, all at once
            mine = [(vid, car) for vid, car in cars.items() if car[2].endswith(f"_{k}")]
            if not mine:
                continue
            sd = lane.local_coordinates(np.array([(car[0], car[1]) for _, car in mine]))
            assert np.abs(sd[:, 1]).max() < 0.04, (mine, sd)
            for (vid, (x, y, _, yaw)), (s, _) in zip(mine, sd, strict=True):
                assert s >= last_s.get(vid, -1.0) - 1e-6
                last_s[vid] = s
                seen += 1
                box = OrientedBox.from_front(x, y, yaw, 4.8, 1.9)
                if steps % 20 == 0 and box.corners_m()[:, 0].min() > 1.0:  # every 2 s,
                    # with the whole car past the road's start
                    assert lane_of(box, (seqs[0], seqs[1])) == LaneOccupancy((k,), k)
    assert len(last_s) == 6 and steps > 500 and seen > 3000
    assert min(last_s.values()) > seqs[0].length_m - 40.0  # all reached the exit's end


def test_sumo_drives_the_three_lane_motorway(tmp_path: Path) -> None:
    net = _net("motorway3")
    lanes = [load_lane(net, f"road_{k}") for k in range(3)]
    routes = _routes(tmp_path / "m.rou.xml", {"r": ("road",)},
                     [(f"c{k}", "r", 0.0, k) for k in range(3)], arrival="2000")
    arrived_near_end = set()
    for cars in _drive(net, routes):
        for vid, (x, y, lane_id, yaw) in cars.items():
            k = int(lane_id.rpartition("_")[2])
            s, d = lanes[k].local_coordinates(np.array([x, y]))
            assert abs(d) < 1e-6
            box = OrientedBox.from_front(x, y, yaw, 4.8, 1.9)
            if box.corners_m()[:, 0].min() > 0.0 and int(s) % 10 == 0:
                assert lane_of(box, lanes) == LaneOccupancy((k,), k)
            if s > 1900.0:
                arrived_near_end.add(vid)
    assert arrived_near_end == {"c0", "c1", "c2"}


def test_sumo_merges_from_the_on_ramp_before_the_acceleration_lane_ends(tmp_path: Path) -> None:
    """Ramp cars drive up the ramp onto the acceleration lane and change left before its
    end; main-road cars pass. No teleport, no collision, everybody arrives."""
    net = _net("on_ramp")
    ramp_lane = load_lane_sequence(net, ["ramp_0", "merge_lane_0"])
    routes = _routes(tmp_path / "r.rou.xml",
                     {"main": ("main_in", "merge_lane", "main_out"),
                      "ramp": ("ramp", "merge_lane", "main_out")},
                     [("m0", "main", 0.0, 0), ("m1", "main", 0.0, 1), ("r0", "ramp", 8.0, 0),
                      ("r1", "ramp", 11.0, 0)])
    lanes_of: dict[str, list[str]] = {}
    for cars in _drive(net, routes):
        for vid, (x, y, lane_id, _yaw) in cars.items():
            if lanes_of.setdefault(vid, [""])[-1] != lane_id:
                lanes_of[vid].append(lane_id)
            if lane_id in ("ramp_0", "merge_lane_0"):
                s, d = ramp_lane.local_coordinates(np.array([x, y]))
                assert abs(d) < 0.15 and s <= ramp_lane.length_m
    for vid in ("r0", "r1"):
        path = lanes_of[vid][1:]  # (it may enter and leave merge_lane_0 in one step)
        assert path[0] == "ramp_0" and "merge_lane_1" in path
        assert path[-1].startswith("main_out_")
    assert lanes_of["m0"][1:] == ["main_in_0", "merge_lane_1", "main_out_0"]
