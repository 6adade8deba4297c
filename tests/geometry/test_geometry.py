"""Oriented-rectangle overlap (separating axis theorem): properties and oracles."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from sumo_lc.geometry.boxes import OrientedBox, boxes_overlap
from sumo_lc.geometry.frames import RoadFrame

coord = st.floats(-100.0, 100.0)
angle = st.floats(-math.pi, math.pi)
length = st.floats(0.5, 20.0)
width = st.floats(0.5, 4.0)
boxes = st.builds(OrientedBox, coord, coord, angle, length, width)
EPS = 1e-6


def _overlap(a: OrientedBox, b: OrientedBox, margin_m: float = 0.0) -> bool:
    return bool(boxes_overlap(a, b, margin_m))


def _clear_case(a: OrientedBox, b: OrientedBox) -> bool:
    """Not within EPS of touching (where rounding may decide either way)."""
    return _overlap(a, b, EPS) == _overlap(a, b, -EPS)


def _moved(box: OrientedBox, theta: float, tx: float, ty: float) -> OrientedBox:
    c, s = math.cos(theta), math.sin(theta)
    x, y = box.centre_x_m, box.centre_y_m
    return OrientedBox(c * x - s * y + tx, s * x + c * y + ty, box.yaw_rad + theta,
                       box.length_m, box.width_m)


def _segments_cross(p: np.ndarray, q: np.ndarray, r: np.ndarray, s: np.ndarray) -> bool:
    def orient(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> float:
        return float((b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]))

    return (orient(p, q, r) * orient(p, q, s) < 0) and (orient(r, s, p) * orient(r, s, q) < 0)


def _inside(point: np.ndarray, corners: np.ndarray) -> bool:
    """Point in a convex counter-clockwise polygon."""
    for i in range(4):
        a, b = corners[i], corners[(i + 1) % 4]
        if (b[0] - a[0]) * (point[1] - a[1]) - (b[1] - a[1]) * (point[0] - a[0]) < 0:
            return False
    return True


def _oracle(a: OrientedBox, b: OrientedBox) -> bool:
    """Polygon intersection by edge crossings and containment (independent of SAT)."""
    ca, cb = a.corners_m(), b.corners_m()
    if any(_inside(p, cb) for p in ca) or any(_inside(p, ca) for p in cb):
        return True
    return any(_segments_cross(ca[i], ca[(i + 1) % 4], cb[j], cb[(j + 1) % 4])
               for i in range(4) for j in range(4))


@given(boxes, boxes)
def test_symmetric(a: OrientedBox, b: OrientedBox) -> None:
    assert _overlap(a, b) == _overlap(b, a)


@given(boxes, boxes, angle, coord, coord)
def test_invariant_under_common_rigid_motion(a: OrientedBox, b: OrientedBox, theta: float,
                                             tx: float, ty: float) -> None:
    assume(_clear_case(a, b))
    assert _overlap(a, b) == _overlap(_moved(a, theta, tx, ty), _moved(b, theta, tx, ty))


@given(boxes)
def test_overlaps_itself(a: OrientedBox) -> None:
    assert _overlap(a, a)


@given(boxes, angle, length, width, angle, st.floats(0.01, 50.0))
def test_separated_rectangles_do_not_overlap(a: OrientedBox, yaw_b: float, len_b: float,
                                             wid_b: float, direction: float,
                                             extra_m: float) -> None:
    radius_a = 0.5 * math.hypot(a.length_m, a.width_m)
    radius_b = 0.5 * math.hypot(len_b, wid_b)
    d = radius_a + radius_b + extra_m
    b = OrientedBox(a.centre_x_m + d * math.cos(direction), a.centre_y_m + d * math.sin(direction),
                    yaw_b, len_b, wid_b)
    assert not _overlap(a, b)


@given(coord, coord, length, width, coord, coord, length, width, st.integers(0, 3),
       st.integers(0, 3))
def test_axis_aligned_closed_form(ax: float, ay: float, al: float, aw: float, bx: float,
                                  by: float, bl: float, bw: float, qa: int, qb: int) -> None:
    a = OrientedBox(ax, ay, qa * math.pi / 2, al, aw)
    b = OrientedBox(bx, by, qb * math.pi / 2, bl, bw)
    ext_a = (al, aw) if qa % 2 == 0 else (aw, al)  # (x extent, y extent)
    ext_b = (bl, bw) if qb % 2 == 0 else (bw, bl)
    gap_x = abs(bx - ax) - 0.5 * (ext_a[0] + ext_b[0])
    gap_y = abs(by - ay) - 0.5 * (ext_a[1] + ext_b[1])
    assume(abs(gap_x) > EPS and abs(gap_y) > EPS)
    assert _overlap(a, b) == (gap_x < 0 and gap_y < 0)


@given(boxes, boxes)
def test_agrees_with_polygon_oracle(a: OrientedBox, b: OrientedBox) -> None:
    assume(_clear_case(a, b))
    assert _overlap(a, b) == _oracle(a, b)


@given(boxes, st.lists(boxes, min_size=1, max_size=20))
def test_vectorised_over_many(a: OrientedBox, others: list[OrientedBox]) -> None:
    many = OrientedBox(*(np.array([getattr(o, f) for o in others])
                         for f in ("centre_x_m", "centre_y_m", "yaw_rad", "length_m", "width_m")))
    result = boxes_overlap(a, many)
    assert result.shape == (len(others),)
    assert list(result) == [_overlap(a, o) for o in others]


def test_footprint_from_sumo_front_bumper() -> None:
    box = OrientedBox.from_front(10.0, 2.0, math.pi / 2, 4.0, 1.8)
    assert (box.centre_x_m, box.centre_y_m) == pytest.approx((10.0, 0.0))
    np.testing.assert_allclose(box.front_m(), (10.0, 2.0), atol=1e-12)
    com = OrientedBox.from_reference(0.0, 0.0, 0.0, 4.5, 1.8, ref_to_front_m=1.2)
    assert float(com.centre_x_m) == pytest.approx(1.2 - 2.25)
    corners = OrientedBox(0.0, 0.0, 0.0, 4.0, 2.0).corners_m()
    np.testing.assert_allclose(corners, [[2, 1], [-2, 1], [-2, -1], [2, -1]])


def test_margin_inflates() -> None:
    a = OrientedBox(0.0, 0.0, 0.0, 4.0, 2.0)
    b = OrientedBox(5.0, 0.0, 0.0, 4.0, 2.0)  # 1 m apart
    assert not _overlap(a, b)
    assert not _overlap(a, b, 0.49)
    assert _overlap(a, b, 0.5)  # touching counts


@settings(max_examples=40)
@given(st.floats(-1e3, 1e3), st.floats(-1e3, 1e3), st.floats(-math.pi, math.pi),
       st.floats(-500.0, 500.0), st.floats(-20.0, 20.0), st.floats(-3.0, 3.0))
def test_the_mirrored_road_frame_is_the_reflection_of_the_frame_and_inverts(
        ox: float, oy: float, heading: float, x: float, y: float, yaw: float) -> None:
    """A change to the right works in the frame mirrored about the lane's centre line: road
    point (x, y) of the mirrored frame is (x, -y) of the unmirrored one, yaws flip, and each
    frame's two directions invert each other."""
    left, right = RoadFrame(ox, oy, heading), RoadFrame(ox, oy, heading, side=-1)
    assert np.allclose(right.to_network(x, y), left.to_network(x, -y), atol=1e-9)
    assert np.allclose(right.to_network(np.array([x]), np.array([y]))[0],
                       left.to_network(x, -y), atol=1e-9)
    net = right.pose_to_network(x, y, yaw)
    back = right.pose_to_road(*net)
    assert np.allclose(back[:2], (x, y), atol=1e-7)
    assert abs(math.remainder(back[2] - yaw, 2 * math.pi)) < 1e-9
    assert np.allclose(right.to_road(*right.to_network(x, y)), (x, y), atol=1e-7)
    assert np.allclose(right.to_road(np.array([net[0]]), np.array([net[1]]))[0], (x, y),
                       atol=1e-7)
    assert abs(math.remainder(float(right.yaw_to_road(right.yaw_to_network(yaw))) - yaw,
                              2 * math.pi)) < 1e-9
    assert abs(math.remainder(float(right.yaw_to_network(yaw)) - (heading - yaw),
                              2 * math.pi)) < 1e-9
    with pytest.raises(ValueError, match="side"):
        RoadFrame(ox, oy, heading, side=0)
