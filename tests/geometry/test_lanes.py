"""The lane protocol: the straight lane is today's road frame, bit for bit; the circular lane
against closed forms; the polyline lane against the circular one as an oracle."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from sumo_lc.geometry.frames import RoadFrame
from sumo_lc.geometry.lanes import CircularLane, Lane, LaneDomainError, StraightLane
from sumo_lc.geometry.polyline import PolylineLane

R_M = 400.0


def _arc(radius_m: float = R_M, length_m: float = 600.0) -> CircularLane:
    start = -math.pi / 2 if radius_m > 0 else math.pi / 2
    return CircularLane(100.0, -50.0, radius_m, start, length_m, 3.5)


def _arc_points(arc: CircularLane, spacing_m: float) -> np.ndarray:
    return arc.position(np.linspace(0.0, arc.length_m, round(arc.length_m / spacing_m) + 1),
                        0.0)


def test_every_lane_type_is_a_lane() -> None:
    frame = RoadFrame(0.0, 0.0, 0.0)
    lanes = (StraightLane(frame, 3.5), _arc(),
             PolylineLane.from_shape(np.array([[0.0, 0.0], [10.0, 0.0], [20.0, 1.0]]), 3.5))
    assert all(isinstance(lane, Lane) for lane in lanes)


# ------------------------------------------------------------------ straight = RoadFrame


@given(ox=st.floats(-1e4, 1e4), oy=st.floats(-1e4, 1e4), heading=st.floats(-math.pi, math.pi),
       xs=st.lists(st.floats(-3e3, 3e3), min_size=1, max_size=8),
       y=st.floats(-20.0, 20.0))
def test_straight_lane_is_the_road_frame_bit_for_bit(ox: float, oy: float, heading: float,
                                                    xs: list[float], y: float) -> None:
    frame = RoadFrame(ox, oy, heading)
    lane = StraightLane(frame, 3.5)
    s = np.array(xs)
    d = np.full_like(s, y)
    np.testing.assert_array_equal(lane.position(s, d), frame.to_network(s, d))
    net = frame.to_network(s, d)
    np.testing.assert_array_equal(lane.local_coordinates(net), frame.to_road(net[:, 0],
                                                                             net[:, 1]))
    assert np.all(lane.heading_at(s) == heading) and np.all(lane.curvature_at(s) == 0.0)
    # one point as plain floats (the per-step case) too
    np.testing.assert_array_equal(lane.position(xs[0], y), frame.to_network(xs[0], y))
    one = frame.to_network(xs[0], y)
    np.testing.assert_array_equal(lane.local_coordinates(one), frame.to_road(one[0], one[1]))


def test_straight_lane_from_a_sumo_segment_and_its_ends() -> None:
    lane = StraightLane.from_points((0.0, -5.25), (2000.0, -5.25), 3.5)
    assert lane.length_m == 2000.0 and lane.start_s_m == 0.0
    np.testing.assert_allclose(lane.local_coordinates(np.array([150.0, -1.75])), (150.0, 3.5))
    with pytest.raises(LaneDomainError, match=r"s = 2001 m is outside .*\[0, 2000\] m"):
        lane.position(2001.0, 0.0)
    with pytest.raises(LaneDomainError):
        lane.local_coordinates(np.array([[10.0, 0.0], [-5.0, 0.0]]))
    assert lane.covers(np.array([[10.0, 0.0], [-5.0, 0.0]])).tolist() == [True, False]


# ------------------------------------------------------------------ circular: closed forms


@pytest.mark.parametrize("radius", [R_M, -R_M])
def test_points_on_a_known_arc_have_exact_s_and_d(radius: float) -> None:
    """A point at polar angle phi and distance rho from the centre: s = |R| (phi - phi0)
    (along the direction of travel) and d = |R| - rho towards the centre (left in a left
    bend) -- computed here from polar coordinates, not through the lane."""
    arc = _arc(radius)
    phi_step = np.linspace(0.0, 1.2, 13)  # radians travelled, < length / |R| = 1.5
    rho = abs(radius) + np.linspace(-4.0, 4.0, 13)
    sign = math.copysign(1.0, radius)
    phi = arc.start_angle_rad + sign * phi_step
    xy = np.stack((arc.centre_x_m + rho * np.cos(phi), arc.centre_y_m + rho * np.sin(phi)), -1)
    sd = arc.local_coordinates(xy)
    np.testing.assert_allclose(sd[:, 0], abs(radius) * phi_step, atol=1e-6, rtol=0)
    np.testing.assert_allclose(sd[:, 1], sign * (abs(radius) - rho), atol=1e-6, rtol=0)
    assert np.all(arc.curvature_at(sd[:, 0]) == 1.0 / radius)
    heading = arc.heading_at(sd[:, 0])
    np.testing.assert_allclose(np.cos(heading), -sign * np.sin(phi), atol=1e-12)


def test_arc_domain() -> None:
    arc = _arc()
    with pytest.raises(LaneDomainError, match="centre of curvature"):
        arc.local_coordinates(np.array([arc.centre_x_m, arc.centre_y_m]))
    with pytest.raises(LaneDomainError, match="beyond the lane's ends"):
        arc.local_coordinates(arc.position(0.0, 0.0) + np.array([-5.0, 0.0]))
    with pytest.raises(ValueError, match="2 pi"):
        CircularLane(0.0, 0.0, 10.0, 0.0, 70.0, 3.5)


# ------------------------------------------------------------------ polyline vs the arc


@pytest.mark.parametrize("radius", [R_M, -R_M, 300.0])
def test_polyline_through_an_arc_matches_the_arc(radius: float) -> None:
    """Interpolating (no smoothing) through points 4 m apart on the arc: s and d of points
    near the lane, positions, headings and curvature as the exact arc has them."""
    arc = _arc(radius)
    lane = PolylineLane.from_shape(_arc_points(arc, 4.0), 3.5, smoothing_m=0.0)
    assert lane.length_m == pytest.approx(arc.length_m, abs=1e-6)
    rng = np.random.default_rng(1)
    sd = np.stack((rng.uniform(0.0, arc.length_m, 400), rng.uniform(-5.0, 5.0, 400)), -1)
    xy = arc.position(sd[:, 0], sd[:, 1])
    np.testing.assert_allclose(lane.local_coordinates(xy), sd, atol=1e-6, rtol=0)
    np.testing.assert_allclose(lane.position(sd[:, 0], sd[:, 1]), xy, atol=1e-6, rtol=0)
    np.testing.assert_allclose(lane.heading_at(sd[:, 0]), arc.heading_at(sd[:, 0]), atol=1e-6)
    inner = sd[(sd[:, 0] > 20.0) & (sd[:, 0] < arc.length_m - 20.0), 0]
    np.testing.assert_allclose(lane.curvature_at(inner) * radius, 1.0, atol=1e-3)


@given(s=st.floats(0.0, 600.0), d=st.floats(-6.0, 6.0))
def test_polyline_round_trip(s: float, d: float) -> None:
    lane = _SMOOTHED
    xy = lane.position(s, d)
    back = lane.local_coordinates(xy)
    assert back[0] == pytest.approx(s, abs=1e-6) and back[1] == pytest.approx(d, abs=1e-6)


_SMOOTHED = PolylineLane.from_shape(_arc_points(_arc(), 7.0).round(2), 3.5)
"""An arc as SUMO writes it (a point every 7 m, coordinates to 0.01 m), smoothed (default)."""


def test_smoothing_brings_rounded_sumo_coordinates_to_the_arc() -> None:
    """Away from the shape's ends (where the smoothing spline's curvature goes to 0 over a
    few smoothing lengths: a lane sequence extends past the part that matters)."""
    arc = _arc()
    s = np.linspace(60.0, 540.0, 300)
    k_smooth = _SMOOTHED.curvature_at(s) * R_M
    rough = PolylineLane.from_shape(_arc_points(arc, 7.0).round(2), 3.5, smoothing_m=0.0)
    k_rough = rough.curvature_at(s) * R_M
    assert np.abs(k_rough - 1.0).max() > 0.1  # interpolating the rounding: tens of per cent
    assert np.abs(k_smooth - 1.0).max() < 0.02
    assert np.mean(k_smooth) == pytest.approx(1.0, abs=1e-3)
    # and the smoothed line stays within a centimetre of the arc
    assert np.abs(arc.local_coordinates(_SMOOTHED.position(s, 0.0))[:, 1]).max() < 0.01


def test_a_kink_is_rounded() -> None:
    """Two 100 m segments meeting at 20 degrees: the smoothed centre line turns through the
    same angle over about the smoothing length, with bounded curvature."""
    turn = math.radians(20.0)
    pts = np.array([[0.0, 0.0], [100.0, 0.0],
                    [100.0 + 100.0 * math.cos(turn), 100.0 * math.sin(turn)]])
    lane = PolylineLane.from_shape(pts, 3.5)
    s = np.linspace(0.0, lane.length_m, 2001)
    kappa = lane.curvature_at(s)
    assert np.all(np.isfinite(kappa)) and kappa.max() < 0.05
    assert np.trapezoid(kappa, s) == pytest.approx(turn, rel=0.02)
    assert lane.heading_at(lane.length_m) == pytest.approx(turn, abs=2e-3)
    assert np.abs(lane.local_coordinates(pts)[:, 1]).max() < 0.8


def test_projection_picks_the_nearest_branch_of_a_hairpin() -> None:
    """A U-turn: the two straights are 20 m apart; a point beside the return straight
    projects onto it (the last segment with a non-negative projection would be wrong)."""
    out = np.stack((np.linspace(0.0, 200.0, 21), np.zeros(21)), -1)
    turn = CircularLane(200.0, 10.0, 10.0, -math.pi / 2, math.pi * 10.0, 3.5)
    back = np.stack((np.linspace(200.0, 0.0, 21), np.full(21, 20.0)), -1)
    shape = np.concatenate((out, turn.position(np.linspace(0, math.pi * 10.0, 16), 0.0)[1:-1],
                            back))
    lane = PolylineLane.from_shape(shape, 3.5, smoothing_m=0.0)
    sd = lane.local_coordinates(np.array([[50.0, 19.0], [50.0, 1.0]]))
    assert sd[0, 0] > lane.length_m / 2 and sd[0, 1] == pytest.approx(1.0, abs=1e-3)
    assert sd[1, 0] < lane.length_m / 2 and sd[1, 1] == pytest.approx(1.0, abs=1e-3)


def test_polyline_domain_errors_and_shapes() -> None:
    lane = _SMOOTHED
    start = lane.position(0.0, 0.0)
    before = start - 3.0 * np.array([math.cos(lane.heading_at(0.0)),
                                     math.sin(lane.heading_at(0.0))])
    with pytest.raises(LaneDomainError, match="outside the lane's projection domain"):
        lane.local_coordinates(before)
    with pytest.raises(LaneDomainError, match="outside"):
        lane.position(lane.length_m + 1.0, 0.0)
    centre = np.array([100.0, -50.0 + R_M])  # the arc's centre of curvature
    assert lane.covers(np.stack((before, centre, start))).tolist() == [False, False, True]
    grid = lane.position(np.full((3, 4), 50.0), np.zeros((3, 4)))
    assert grid.shape == (3, 4, 2) and lane.local_coordinates(grid).shape == (3, 4, 2)
    with pytest.raises(ValueError, match="two distinct points"):
        PolylineLane.from_shape(np.array([[1.0, 1.0], [1.0, 1.0]]), 3.5)
    with pytest.raises(ValueError, match="widths must be positive"):
        PolylineLane.from_shape(np.array([[0.0, 0.0], [1.0, 1.0]]), 0.0)


def test_lane_sequence_pieces() -> None:
    """Two lanes joined with a 0.3 m junction gap: one s across both, the second's start,
    ids and widths by piece."""
    first = np.array([[0.0, 0.0], [100.0, 0.0]])
    second = np.array([[100.3, 0.0], [200.0, 0.0], [300.0, 0.0]])
    lane = PolylineLane.from_shapes([first, second], [3.5, 3.25], ["a_0", "b_0"])
    assert lane.length_m == pytest.approx(300.0)
    assert lane.piece_starts_m[1] == pytest.approx(100.3)
    assert lane.lane_id_at(np.array([50.0, 150.0])).tolist() == ["a_0", "b_0"]
    assert lane.width_at(np.array([50.0, 150.0])).tolist() == [3.5, 3.25]
    np.testing.assert_allclose(lane.curvature_at(np.linspace(0, 300, 31)), 0.0, atol=1e-9)


def test_the_two_level_segment_search_finds_the_nearest_segment() -> None:
    """Against every segment, for points near and far from a lane that winds back on
    itself (an S and a hairpin), including ones that need the fallback."""
    u = np.linspace(0.0, 3 * math.pi, 400)
    shape = np.stack((60.0 * np.sin(u), 25.0 * u), -1)  # swings of +-60 m, 235 m long
    lane = PolylineLane.from_shape(shape, 3.5, smoothing_m=0.0)
    index = lane._segments
    rng = np.random.default_rng(7)
    xy = np.concatenate((rng.uniform([-90.0, -30.0], [90.0, 270.0], (500, 2)),
                         rng.uniform([-1e3, -1e3], [1e3, 1e3], (50, 2))))
    best, frac = index.nearest(xy)
    d_all = np.stack([np.sum((index.a + np.clip(np.sum((p - index.a) * index.ab, -1)
                                                 / index.ab2, 0, 1)[:, None] * index.ab - p)
                              ** 2, -1) for p in xy])
    got = d_all[np.arange(len(xy)), best]
    np.testing.assert_allclose(got, d_all.min(axis=1), rtol=1e-12, atol=1e-12)
    assert np.all((frac >= 0.0) & (frac <= 1.0))


@pytest.mark.parametrize("lane", [StraightLane(RoadFrame(5.0, -2.0, 0.7), 3.5, 0.0, 600.0),
                                  _arc(), _arc(-R_M), _SMOOTHED], ids=["straight", "left",
                                                                      "right", "polyline"])
def test_centre_line_at_is_the_single_queries_at_once(lane: Lane) -> None:
    s = np.linspace(0.0, 599.0, 37)
    ref = lane.centre_line_at(s)
    np.testing.assert_allclose(np.stack((ref.x_m, ref.y_m), -1), lane.position(s, 0.0),
                               atol=1e-9)
    np.testing.assert_allclose(ref.heading_rad, lane.heading_at(s), atol=1e-12)
    np.testing.assert_allclose(ref.curvature_1pm, lane.curvature_at(s), atol=1e-15)
    np.testing.assert_allclose(ref.curvature_rate_1pm2, lane.curvature_rate_at(s), atol=1e-15)
