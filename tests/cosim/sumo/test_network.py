"""The committed network, its geometry and the ego-frame mapping."""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from sumo_lc.cosim.sumo.network import (
    DEFAULT_NETWORK,
    NETWORKS_DIR,
    build_network,
    check_lane_width,
    ego_frame_at,
    load_road,
    main,
)
from sumo_lc.errors import ScenarioError, SumoStartError
from sumo_lc.geometry.frames import RoadFrame


def _lanes_and_edges(net_path: Path) -> list[tuple[str, dict[str, str]]]:
    """Every edge and lane element with its attributes (the header comment is not compared)."""
    root = ET.parse(net_path).getroot()
    return [(el.tag, dict(el.attrib)) for el in root.iter() if el.tag in ("edge", "lane",
                                                                          "junction")]


def test_committed_network_matches_its_sources(tmp_path: Path) -> None:
    rebuilt = build_network(NETWORKS_DIR, tmp_path)
    assert rebuilt == tmp_path / "two_lane.net.xml"
    assert _lanes_and_edges(rebuilt) == _lanes_and_edges(DEFAULT_NETWORK)
    a, b = load_road(rebuilt), load_road(DEFAULT_NETWORK)
    assert a.length_m == b.length_m
    for la, lb in zip(a.lanes, b.lanes, strict=True):
        assert (la.lane_id, la.width_m, la.length_m) == (lb.lane_id, lb.width_m, lb.length_m)
        np.testing.assert_array_equal(la.shape_m, lb.shape_m)


def test_cli_build(tmp_path: Path) -> None:
    assert main(["build", "--output", str(tmp_path)]) == 0
    assert (tmp_path / "two_lane.net.xml").is_file()
    assert main(["build", "--sources", str(tmp_path / "nowhere")]) == SumoStartError.exit_code


def test_geometry_read_from_the_network() -> None:
    road = load_road()
    assert road.edge_id == "road"
    assert len(road.lanes) == 2
    assert [ln.index for ln in road.lanes] == [0, 1]
    assert road.ego_lane.width_m == 3.5 and road.target_lane.width_m == 3.5
    assert road.lane_centre_spacing_m == 3.5
    assert road.length_m >= 2000.0
    assert road.speed_limit_mps == pytest.approx(36.0)
    # the target lane is to the left of the ego lane (SUMO drives on the right)
    heading = road.ego_lane.heading_at(0.0)
    d = road.target_lane.shape_m[0] - road.ego_lane.shape_m[0]
    left = np.array((-math.sin(heading), math.cos(heading)))
    assert float(d @ left) == pytest.approx(3.5)


def test_ego_frame_at_lane_position() -> None:
    road = load_road()
    frame = ego_frame_at(road, 100.0)
    origin = frame.to_network(0.0, 0.0)
    np.testing.assert_allclose(origin, road.ego_lane.point_at(100.0))
    # ego-frame y = W lands on the target lane's centre line
    target = frame.to_network(50.0, road.lane_centre_spacing_m)
    np.testing.assert_allclose(target, road.target_lane.point_at(150.0), atol=1e-12)
    shifted = ego_frame_at(road, 100.0, lateral_offset_m=1.0)
    np.testing.assert_allclose(shifted.to_network(0.0, 0.0), frame.to_network(0.0, 1.0))


@given(
    ox=st.floats(-1e4, 1e4), oy=st.floats(-1e4, 1e4), heading=st.floats(-math.pi, math.pi),
    x=st.floats(-3e3, 3e3), y=st.floats(-50, 50), yaw=st.floats(-3.0, 3.0),
)
def test_frame_round_trip(ox: float, oy: float, heading: float, x: float, y: float,
                          yaw: float) -> None:
    frame = RoadFrame(ox, oy, heading)
    net = frame.to_network(x, y)
    np.testing.assert_allclose(frame.to_road(*net), (x, y), atol=1e-8)
    back = float(frame.yaw_to_road(frame.yaw_to_network(yaw)))
    assert math.isclose(math.remainder(back - yaw, 2 * math.pi), 0.0, abs_tol=1e-9)
    # rigid: distances are kept
    a, b = frame.to_network([x, 0.0], [y, 0.0])
    assert math.isclose(float(np.hypot(*(a - b))), math.hypot(x, y), rel_tol=1e-9,
                        abs_tol=1e-8)


def test_frame_is_vectorised() -> None:
    frame = RoadFrame(10.0, -5.25, 0.3)
    xs, ys = np.linspace(0, 100, 7), np.linspace(0, 3.5, 7)
    out = frame.to_network(xs, ys)
    assert out.shape == (7, 2)
    np.testing.assert_allclose(frame.to_road(out[:, 0], out[:, 1]), np.stack((xs, ys), -1),
                               atol=1e-12)


def test_lane_width_mismatch_names_both_numbers() -> None:
    road = load_road()
    check_lane_width(road, 3.5)
    with pytest.raises(ScenarioError, match=r"3\.75 m.*3\.5 m"):
        check_lane_width(road, 3.75)


def test_missing_or_broken_network(tmp_path: Path) -> None:
    with pytest.raises(SumoStartError, match=r"nope\.net\.xml"):
        load_road(tmp_path / "nope.net.xml")
    broken = tmp_path / "broken.net.xml"
    broken.write_text("<net><edge id='x'")
    with pytest.raises(SumoStartError, match=r"broken\.net\.xml"):
        load_road(broken)
    with pytest.raises(SumoStartError, match="no edge 'other'"):
        load_road(DEFAULT_NETWORK, edge_id="other")
    with pytest.raises(SumoStartError, match="network source not found"):
        build_network(tmp_path)


def test_the_curves_edges_are_joined_into_one_road_and_positions_located_on_them() -> None:
    road = load_road(NETWORKS_DIR / "curve.net.xml")
    assert road.route_edges == ("approach", "left_bend", "right_bend", "exit")
    assert road.edge_id == "approach" and not road.straight
    assert road.length_m == pytest.approx(sum(road.edge_lengths_m))
    first = road.edge_lengths_m[0]
    assert road.locate(100.0) == (0, 100.0)
    assert road.locate(first) == (0, first)  # a boundary is on the earlier edge
    index, pos = road.locate(first + 50.0)
    assert index == 1 and pos == pytest.approx(50.0)
    straight = load_road(DEFAULT_NETWORK)
    assert straight.straight and straight.route_edges == (straight.edge_id,)
    assert straight.locate(123.0) == (0, 123.0)


def test_a_network_that_forks_is_refused_naming_its_roads() -> None:
    with pytest.raises(SumoStartError, match="roads start at main_in, ramp"):
        load_road(NETWORKS_DIR / "on_ramp.net.xml")


def test_the_frames_of_every_change_on_the_three_lane_motorway() -> None:
    """From any lane, to the left or to the right: y = W of the change's frame lands on the
    target lane's centre line, and the road's edges lie where the lanes end, seen from it."""
    road = load_road(NETWORKS_DIR / "motorway3.net.xml")
    w = 3.5
    for origin, target in ((0, 1), (1, 2), (1, 0), (2, 1)):
        side = 1 if target > origin else -1
        frame = ego_frame_at(road, 100.0, origin, side=side)
        np.testing.assert_allclose(frame.to_network(50.0, road.spacing_m(origin, target)),
                                   road.lanes[target].point_at(150.0), atol=1e-9)
        edges = road.edges_from(origin, side)
        lanes_towards = (2 - origin) if side == 1 else origin  # lanes beyond, towards the target
        assert edges.left_y_m == pytest.approx(w / 2 + lanes_towards * w)
        assert edges.right_y_m == pytest.approx(-(w / 2 + (2 - lanes_towards) * w))
    assert road.edges_from(0, 1) == road.edges
    with pytest.raises(ScenarioError, match="no lane 3"):
        road.lane_index_of(3)
