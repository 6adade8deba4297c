"""Lanes as curves: the one mapping between network coordinates and a lane's (s, d) frame.

A lane is a centre line with arc length ``s`` along it and signed offset ``d`` to its left
(the lane's own Frenet frame); every lane type implements :class:`Lane`:

* ``position(s, d)``: the network point at (s, d) [m];
* ``local_coordinates(xy)``: (s, d) of network points, by projection onto the centre line;
* ``covers(xy)``: whether points are inside that projection's domain;
* ``project(xy)``: both at once, without raising (:class:`Projection`);
* ``heading_at(s)``, ``curvature_at(s)`` (positive turning left), ``curvature_rate_at(s)``
  (dkappa/ds), ``width_at(s)``; ``start_s_m``, ``end_s_m``, ``length_m``;
* ``centre_line_at(s)``: point, heading, curvature and its rate at once
  (:class:`CentreLinePoint`).

All methods are vectorised (arrays of any shape broadcast; points are ``(..., 2)``). A point
outside a lane's domain (its foot beyond either end, or beyond the centre of curvature, where
the projection is not unique) raises :class:`LaneDomainError`: no method returns None or a
clipped value silently.

Three lane types: :class:`StraightLane`, the road frame of :mod:`sumo_lc.geometry.frames`
(bit-identical to :class:`~sumo_lc.geometry.frames.RoadFrame`'s conversions);
:class:`CircularLane`, an exact arc (the closed-form reference of the tests); and
:class:`PolylineLane`, a SUMO lane shape (or several lanes' shapes along a route) as a cubic
spline, smoothed, with arc length and curvature tabulated once at construction.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from functools import cached_property
from typing import Protocol, runtime_checkable

import numpy as np
from scipy.interpolate import CubicSpline, PPoly, make_smoothing_spline

from sumo_lc.geometry.frames import RoadFrame, wrap_angle

ArrayLike = np.ndarray | float

DOMAIN_TOL_M = 1e-6
"""How far past a lane's end a projection's foot may lie and still count as on it [m]."""

_GAUSS_NODES, _GAUSS_WEIGHTS = np.polynomial.legendre.leggauss(6)


class LaneDomainError(ValueError):
    """A point or an arc length outside a lane's (s, d) domain."""


@dataclasses.dataclass(frozen=True)
class CentreLinePoint:
    """A lane's centre line at arc lengths s (arrays of s's shape): what the Frenet
    conversion needs from it, from one evaluation.

    Attributes:
        x_m, y_m: the point [m].
        heading_rad: its direction, CCW from network +x [rad].
        curvature_1pm: signed curvature, positive turning left [1/m].
        curvature_rate_1pm2: dkappa/ds [1/m^2].
    """

    x_m: np.ndarray
    y_m: np.ndarray
    heading_rad: np.ndarray
    curvature_1pm: np.ndarray
    curvature_rate_1pm2: np.ndarray


@dataclasses.dataclass(frozen=True)
class Projection:
    """Points projected onto a lane, inside its domain or not (arrays of the points' shape).

    Attributes:
        s_m, d_m: arc length of each point's foot and its offset to the left [m]; where
            ``inside`` is False they are the nearest foot's (a lane end's), not coordinates.
        inside: whether the point is in the lane's projection domain.
    """

    s_m: np.ndarray
    d_m: np.ndarray
    inside: np.ndarray


@runtime_checkable
class Lane(Protocol):
    """A lane's centre line and its (s, d) frame (see the module docstring)."""

    @property
    def start_s_m(self) -> float: ...

    @property
    def end_s_m(self) -> float: ...

    @property
    def length_m(self) -> float: ...

    def position(self, s_m: ArrayLike, d_m: ArrayLike) -> np.ndarray: ...

    def local_coordinates(self, xy_m: np.ndarray) -> np.ndarray: ...

    def covers(self, xy_m: np.ndarray) -> np.ndarray: ...

    def project(self, xy_m: np.ndarray) -> Projection: ...

    def heading_at(self, s_m: ArrayLike) -> np.ndarray: ...

    def curvature_at(self, s_m: ArrayLike) -> np.ndarray: ...

    def curvature_rate_at(self, s_m: ArrayLike) -> np.ndarray: ...

    def width_at(self, s_m: ArrayLike) -> np.ndarray: ...

    def centre_line_at(self, s_m: ArrayLike) -> CentreLinePoint: ...


def _check_s(lane: Lane, s_m: ArrayLike) -> np.ndarray:
    s = np.asarray(s_m, dtype=float)
    bad = ~((s >= lane.start_s_m - DOMAIN_TOL_M) & (s <= lane.end_s_m + DOMAIN_TOL_M))
    if np.any(bad):
        first = float(s[bad].flat[0])
        raise LaneDomainError(f"s = {first:.6g} m is outside the lane's "
                              f"[{lane.start_s_m:.6g}, {lane.end_s_m:.6g}] m")
    return s


def _points(xy_m: np.ndarray) -> np.ndarray:
    p = np.asarray(xy_m, dtype=float)
    if p.shape[-1:] != (2,):
        raise ValueError(f"points must have shape (..., 2), got {p.shape}")
    return p


def _raise_outside(xy: np.ndarray, inside: np.ndarray, why: str) -> None:
    if not np.all(inside):
        first = xy[~inside][0]
        raise LaneDomainError(f"point ({first[0]:.6g}, {first[1]:.6g}) m is {why}")


# ----------------------------------------------------------------------------- straight


@dataclasses.dataclass(frozen=True)
class StraightLane:
    """A straight lane: the road frame ``frame`` with s = its x and d = its y.

    ``position`` and ``local_coordinates`` are :meth:`RoadFrame.to_network` and
    :meth:`RoadFrame.to_road` (the same floating-point operations, so the same bits); the
    domain is ``start_s_m <= s <= end_s_m`` (unbounded by default).

    Attributes:
        frame: the road frame (origin on the centre line, x along it).
        width_m: lane width [m].
        start_s_m, end_s_m: the lane's ends in frame x [m].
    """

    frame: RoadFrame
    width_m: float
    start_s_m: float = -math.inf
    end_s_m: float = math.inf

    def __post_init__(self) -> None:
        if not self.end_s_m > self.start_s_m:
            raise ValueError(f"end_s_m {self.end_s_m} must exceed start_s_m {self.start_s_m}")
        if not self.width_m > 0.0:
            raise ValueError(f"width_m must be positive, got {self.width_m}")

    @classmethod
    def from_points(cls, start_m: Sequence[float], end_m: Sequence[float],
                    width_m: float) -> StraightLane:
        """The lane from ``start_m`` to ``end_m`` (network points), s = 0 at the start."""
        dx, dy = end_m[0] - start_m[0], end_m[1] - start_m[1]
        frame = RoadFrame(float(start_m[0]), float(start_m[1]), math.atan2(dy, dx))
        return cls(frame, width_m, 0.0, math.hypot(dx, dy))

    @property
    def length_m(self) -> float:
        """End minus start [m] (inf when unbounded)."""
        return self.end_s_m - self.start_s_m

    def position(self, s_m: ArrayLike, d_m: ArrayLike) -> np.ndarray:
        """Network points at (s, d), shape (..., 2) [m]."""
        _check_s(self, s_m)
        return self.frame.to_network(s_m, d_m)

    def local_coordinates(self, xy_m: np.ndarray) -> np.ndarray:
        """(s, d) of network points, shape (..., 2) [m]."""
        xy = _points(xy_m)
        out = self.frame.to_road(xy[..., 0], xy[..., 1])
        _check_s(self, out[..., 0])
        return out

    def covers(self, xy_m: np.ndarray) -> np.ndarray:
        """Whether each point's foot is on the lane (between its ends)."""
        return self.project(xy_m).inside

    def project(self, xy_m: np.ndarray) -> Projection:
        """(s, d) of every point and whether its foot is between the lane's ends."""
        xy = _points(xy_m)
        sd = self.frame.to_road(xy[..., 0], xy[..., 1])
        s = sd[..., 0]
        inside = (s >= self.start_s_m - DOMAIN_TOL_M) & (s <= self.end_s_m + DOMAIN_TOL_M)
        return Projection(s, sd[..., 1], inside)

    def heading_at(self, s_m: ArrayLike) -> np.ndarray:
        """The frame's heading [rad]."""
        return np.full(np.shape(_check_s(self, s_m)), self.frame.heading_rad)

    def curvature_at(self, s_m: ArrayLike) -> np.ndarray:
        """0 [1/m]."""
        return np.zeros(np.shape(_check_s(self, s_m)))

    def curvature_rate_at(self, s_m: ArrayLike) -> np.ndarray:
        """0 [1/m^2]."""
        return np.zeros(np.shape(_check_s(self, s_m)))

    def width_at(self, s_m: ArrayLike) -> np.ndarray:
        """``width_m`` [m]."""
        return np.full(np.shape(_check_s(self, s_m)), self.width_m)

    def centre_line_at(self, s_m: ArrayLike) -> CentreLinePoint:
        """Point, heading, curvature (0) and its rate (0) at s."""
        s = _check_s(self, s_m)
        p = self.frame.to_network(s, np.zeros_like(s))
        zero = np.zeros(s.shape)
        return CentreLinePoint(p[..., 0], p[..., 1], np.full(s.shape, self.frame.heading_rad),
                               zero, zero)


# ----------------------------------------------------------------------------- circular


@dataclasses.dataclass(frozen=True)
class CircularLane:
    """A lane whose centre line is an arc of a circle (exact; the tests' closed form).

    s runs from 0 at polar angle ``start_angle_rad`` (seen from ``centre``), counter-clockwise
    when ``radius_m`` > 0 (a left bend, curvature +1/R, d > 0 towards the centre) and clockwise
    when ``radius_m`` < 0 (a right bend, curvature -1/|R|).

    Attributes:
        centre_x_m, centre_y_m: centre of the circle [m].
        radius_m: signed radius of the centre line [m] (positive: left bend).
        start_angle_rad: polar angle of the lane's start [rad].
        end_s_m: the arc's length [m] (less than the full circle).
        width_m: lane width [m].
    """

    centre_x_m: float
    centre_y_m: float
    radius_m: float
    start_angle_rad: float
    end_s_m: float
    width_m: float

    start_s_m = 0.0

    def __post_init__(self) -> None:
        if self.radius_m == 0.0 or not 0.0 < self.end_s_m < 2.0 * math.pi * abs(self.radius_m):
            raise ValueError(f"need radius != 0 and 0 < length < 2 pi |R|, got R = "
                             f"{self.radius_m}, length {self.end_s_m}")

    @property
    def length_m(self) -> float:
        """Arc length [m]."""
        return self.end_s_m

    def _angle(self, s: np.ndarray) -> np.ndarray:
        return self.start_angle_rad + s / self.radius_m

    def position(self, s_m: ArrayLike, d_m: ArrayLike) -> np.ndarray:
        """Network points at (s, d), shape (..., 2) [m]."""
        s, d = np.broadcast_arrays(_check_s(self, s_m), np.asarray(d_m, dtype=float))
        phi, rho = self._angle(s), abs(self.radius_m) - math.copysign(1.0, self.radius_m) * d
        return np.stack((self.centre_x_m + rho * np.cos(phi),
                         self.centre_y_m + rho * np.sin(phi)), -1)

    def _project(self, xy_m: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        xy = _points(xy_m)
        dx, dy = xy[..., 0] - self.centre_x_m, xy[..., 1] - self.centre_y_m
        rho = np.hypot(dx, dy)
        mid = self.start_angle_rad + 0.5 * self.end_s_m / self.radius_m
        s = (wrap_angle(np.arctan2(dy, dx) - mid) * self.radius_m + 0.5 * self.end_s_m)
        d = math.copysign(1.0, self.radius_m) * (abs(self.radius_m) - rho)
        return s, d, rho

    def local_coordinates(self, xy_m: np.ndarray) -> np.ndarray:
        """(s, d) of network points, shape (..., 2) [m]."""
        s, d, rho = self._project(xy_m)
        xy = _points(xy_m)
        _raise_outside(xy, rho > 0.0, "at the lane's centre of curvature")
        _raise_outside(xy, (s >= -DOMAIN_TOL_M) & (s <= self.end_s_m + DOMAIN_TOL_M),
                       "beyond the lane's ends")
        return np.stack((s, d), -1)

    def covers(self, xy_m: np.ndarray) -> np.ndarray:
        """Whether each point's foot is on the arc (and the point is not its centre)."""
        return self.project(xy_m).inside

    def project(self, xy_m: np.ndarray) -> Projection:
        """(s, d) of every point and whether it is in the arc's domain."""
        s, d, rho = self._project(xy_m)
        return Projection(s, d, (rho > 0.0) & (s >= -DOMAIN_TOL_M)
                          & (s <= self.end_s_m + DOMAIN_TOL_M))

    def heading_at(self, s_m: ArrayLike) -> np.ndarray:
        """Tangent direction [rad], wrapped to (-pi, pi]."""
        return wrap_angle(self._angle(_check_s(self, s_m))
                          + math.copysign(0.5 * math.pi, self.radius_m))

    def curvature_at(self, s_m: ArrayLike) -> np.ndarray:
        """1 / radius_m [1/m]."""
        return np.full(np.shape(_check_s(self, s_m)), 1.0 / self.radius_m)

    def curvature_rate_at(self, s_m: ArrayLike) -> np.ndarray:
        """0 [1/m^2]."""
        return np.zeros(np.shape(_check_s(self, s_m)))

    def width_at(self, s_m: ArrayLike) -> np.ndarray:
        """``width_m`` [m]."""
        return np.full(np.shape(_check_s(self, s_m)), self.width_m)

    def centre_line_at(self, s_m: ArrayLike) -> CentreLinePoint:
        """Point, heading, curvature (1 / radius_m) and its rate (0) at s."""
        s = _check_s(self, s_m)
        p = self.position(s, 0.0)
        return CentreLinePoint(p[..., 0], p[..., 1], self.heading_at(s),
                               np.full(s.shape, 1.0 / self.radius_m), np.zeros(s.shape))


# ----------------------------------------------------------------------------- polyline

SMOOTHING_M = 7.0
"""Default smoothing of :class:`PolylineLane` built from SUMO shapes [m]: the bandwidth of the
kernel smoother that the smoothing spline is equivalent to. SUMO writes coordinates to 0.01 m,
which at a few metres between shape points makes the curvature of an interpolating spline
wrong by tens of per cent; 7 m brings it within several per cent (its mean over a bend
exact) while the centre line stays within a few centimetres of the shape where a bend's
curvature steps (docs/roads.md; tests/cosim/sumo/test_shipped_networks.py)."""

MAX_SPACING_M = 15.0
"""Longer polyline segments get points inserted (a long straight segment must stay straight
under smoothing) [m]."""

TABLE_STEP_M = 1.0
"""Spacing of the precomputed arc-length / curvature table and of the projection's
nearest-segment search [m]."""

_END_WEIGHT = 1e8
"""Weight of a shape's first and last point in the smoothing fit (pins the lane's ends)."""


def _dedupe(points: np.ndarray, min_step_m: float = 1e-3) -> np.ndarray:
    keep = np.concatenate(([True], np.hypot(*np.diff(points, axis=0).T) > min_step_m))
    return points[keep]


def _densify(points: np.ndarray, max_spacing_m: float) -> np.ndarray:
    seg = np.hypot(*np.diff(points, axis=0).T)
    pieces = np.maximum(1, np.ceil(seg / max_spacing_m).astype(int))
    if np.all(pieces == 1):
        return points
    starts = np.repeat(points[:-1], pieces, axis=0)
    steps = np.repeat(np.diff(points, axis=0) / pieces[:, None], pieces, axis=0)
    frac = np.concatenate([np.arange(n) for n in pieces])[:, None]
    return np.concatenate((starts + frac * steps, points[-1:]))


@dataclasses.dataclass(frozen=True, eq=False)
class PolylineLane:
    """A lane along a polyline (a SUMO lane shape, or a route's lanes joined end to end).

    The centre line is a parametric cubic spline ``C(u)`` through the shape (``u`` the chord
    length along it): interpolating when ``smoothing_m`` is 0, else a smoothing spline (the
    penalised least-squares fit of ``scipy.interpolate.make_smoothing_spline``, each
    coordinate, with penalty ``smoothing_m**4`` per metre of mean point spacing: it acts like a
    kernel smoother of bandwidth ``smoothing_m``), which rounds the shape's kinks (between
    edges, from coarse geometry) and its coordinate rounding. Segments longer than
    :data:`MAX_SPACING_M` get points inserted first. Arc length ``s`` (Gauss-Legendre
    quadrature of ``|C'(u)|``) and curvature are tabulated every :data:`TABLE_STEP_M` at
    construction; evaluation between table points uses the spline itself (a few Newton steps),
    so s and d are exact for the spline, not only at the table points.

    ``local_coordinates`` finds the nearest table segment of every point at once (numpy, no
    loop over segments: :class:`_SegmentIndex`), then refines the foot point by Newton's
    method on the spline.

    ``pieces`` names the lanes it was joined from, each with its start s and width;
    ``width_at(s)`` is the width of the piece at s.
    """

    points_m: np.ndarray
    widths_m: tuple[float, ...]
    piece_starts_m: tuple[float, ...]
    lane_ids: tuple[str, ...]
    smoothing_m: float
    _u: np.ndarray = dataclasses.field(repr=False)
    _s: np.ndarray = dataclasses.field(repr=False)
    _xy: np.ndarray = dataclasses.field(repr=False)
    _curve: _PiecewiseCubic = dataclasses.field(repr=False)

    start_s_m = 0.0

    @classmethod
    def from_shape(cls, shape_m: np.ndarray, width_m: float, lane_id: str = "",
                   smoothing_m: float = SMOOTHING_M) -> PolylineLane:
        """One lane from its centre-line shape (n >= 2 points, network coordinates [m])."""
        return cls.from_shapes([shape_m], [width_m], [lane_id], smoothing_m)

    @classmethod
    def from_shapes(cls, shapes_m: Sequence[np.ndarray], widths_m: Sequence[float],
                    lane_ids: Sequence[str] = (), smoothing_m: float = SMOOTHING_M
                    ) -> PolylineLane:
        """A lane sequence (e.g. a route's lanes): the shapes joined end to end in order.

        The gap or kink where two shapes meet (SUMO cuts lanes back at a junction) is bridged
        by the spline. Raises ValueError for fewer than two distinct points, mismatched
        lengths, a non-positive width or negative smoothing.
        """
        ids = tuple(lane_ids) or tuple("" for _ in shapes_m)
        if not (len(shapes_m) == len(widths_m) == len(ids)) or not shapes_m:
            raise ValueError(f"{len(shapes_m)} shapes, {len(widths_m)} widths, {len(ids)} ids")
        if any(not w > 0.0 for w in widths_m):
            raise ValueError(f"lane widths must be positive, got {list(widths_m)}")
        if not smoothing_m >= 0.0:
            raise ValueError(f"smoothing_m must be >= 0, got {smoothing_m}")
        parts = [np.asarray(p, dtype=float).reshape(-1, 2) for p in shapes_m]
        raw = _dedupe(np.concatenate(parts))
        if len(raw) < 2:
            raise ValueError("a lane shape needs two distinct points")
        pts = _densify(raw, MAX_SPACING_M)
        u = np.concatenate(([0.0], np.cumsum(np.hypot(*np.diff(pts, axis=0).T))))
        if smoothing_m > 0.0 and len(pts) >= 5:
            lam = smoothing_m**4 / (u[-1] / (len(pts) - 1))
            weights = np.ones(len(pts))
            weights[[0, -1]] = _END_WEIGHT  # the lane starts and ends where SUMO's does
            curve = _PiecewiseCubic.from_ppolys(*(
                PPoly.from_spline(make_smoothing_spline(u, pts[:, i], w=weights, lam=lam))
                for i in (0, 1)))
        else:
            spline = CubicSpline(u, pts, bc_type="not-a-knot")
            curve = _PiecewiseCubic(spline.x, spline.c)
        n = max(1, math.ceil(u[-1] / TABLE_STEP_M))
        table_u = np.linspace(0.0, u[-1], n + 1)
        speed = _speed(curve, table_u[:-1], table_u[1:])
        table_s = np.concatenate(([0.0], np.cumsum(speed)))
        lane = cls(raw, tuple(float(w) for w in widths_m), (0.0,), ids, float(smoothing_m),
                   table_u, table_s, np.asarray(curve(table_u)), curve)
        starts = [0.0]
        for part in parts[1:]:  # where each later lane begins: its first point's foot
            starts.append(float(lane.local_coordinates(part[0])[0]))
        object.__setattr__(lane, "piece_starts_m", tuple(starts))
        for arr in (lane.points_m, table_u, table_s, lane._xy):
            arr.setflags(write=False)
        return lane

    @property
    def end_s_m(self) -> float:
        """Arc length of the centre line [m]."""
        return float(self._s[-1])

    @property
    def length_m(self) -> float:
        """Arc length of the centre line [m]."""
        return self.end_s_m

    # -------------------------------------------------------------- s <-> u on the spline

    def _s_of_u(self, u: np.ndarray) -> np.ndarray:
        k = np.clip(np.searchsorted(self._u, u, side="right") - 1, 0, len(self._u) - 2)
        return self._s[k] + _speed(self._curve, self._u[k], u)

    @cached_property
    def _du_ds(self) -> np.ndarray:
        """du/ds = 1 / |C'(u)| at the table points."""
        d1 = self._curve(self._u, 1)
        return 1.0 / np.hypot(d1[:, 0], d1[:, 1])

    def _u_of_s(self, s: np.ndarray) -> np.ndarray:
        """u at arc lengths s: cubic Hermite interpolation of the table (u and du/ds at its
        points), then one Newton step on s(u) = s."""
        k = np.clip(np.searchsorted(self._s, s, side="right") - 1, 0, len(self._s) - 2)
        h = self._s[k + 1] - self._s[k]
        x = np.clip((s - self._s[k]) / h, 0.0, 1.0)
        x2, x3 = x * x, x * x * x
        u = ((2 * x3 - 3 * x2 + 1) * self._u[k] + (x3 - 2 * x2 + x) * h * self._du_ds[k]
             + (-2 * x3 + 3 * x2) * self._u[k + 1] + (x3 - x2) * h * self._du_ds[k + 1])
        d1 = self._curve(u, 1)
        u = u - (self._s_of_u(u) - s) / np.hypot(d1[..., 0], d1[..., 1])
        return np.clip(u, self._u[0], self._u[-1])

    def _frame_at_u(self, u: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Point, unit tangent and unit left normal of the centre line at u."""
        p, d1 = self._curve(u), self._curve(u, 1)
        t = d1 / np.hypot(d1[..., 0], d1[..., 1])[..., None]
        return p, t, np.stack((-t[..., 1], t[..., 0]), -1)

    # -------------------------------------------------------------- the protocol

    def position(self, s_m: ArrayLike, d_m: ArrayLike) -> np.ndarray:
        """Network points at (s, d), shape (..., 2) [m]."""
        s, d = np.broadcast_arrays(_check_s(self, s_m), np.asarray(d_m, dtype=float))
        p, _, n = self._frame_at_u(self._u_of_s(s))
        return p + d[..., None] * n

    def _project(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(u of the foot, s, d, whether inside the domain) of points ``xy`` (M, 2)."""
        best, frac = self._segments.nearest(xy)
        u = self._u[best] + frac * (self._u[best + 1] - self._u[best])
        for _ in range(3):  # Newton on (C(u) - p) . C'(u) = 0
            c, d1, d2 = self._curve.jet(u)
            r = c - xy
            g = np.sum(r * d1, -1)
            h = np.sum(d1 * d1, -1) + np.sum(r * d2, -1)
            step = np.where(h > 0.0, g / np.where(h > 0.0, h, 1.0), 0.0)
            u = np.clip(u - step, self._u[0], self._u[-1])
        p, t, n = self._frame_at_u(u)
        r = xy - p
        along, d = np.sum(r * t, -1), np.sum(r * n, -1)
        kappa = _curvature(self._curve, u)
        inside = (np.abs(along) <= DOMAIN_TOL_M * (1.0 + np.abs(d))) & (1.0 - kappa * d > 0.0)
        return u, d, inside

    def local_coordinates(self, xy_m: np.ndarray) -> np.ndarray:
        """(s, d) of network points, shape (..., 2) [m]. Raises :class:`LaneDomainError`
        when a point's foot would lie beyond an end or past the centre of curvature."""
        xy = _points(xy_m)
        flat = xy.reshape(-1, 2)
        u, d, inside = self._project(flat)
        _raise_outside(flat, inside, "outside the lane's projection domain (beyond an end "
                                     "or past the centre of curvature)")
        return np.stack((self._s_of_u(u), d), -1).reshape(xy.shape)

    def covers(self, xy_m: np.ndarray) -> np.ndarray:
        """Whether each point projects onto the lane (foot between the ends, the point on
        the near side of the centre of curvature)."""
        return self.project(xy_m).inside

    def project(self, xy_m: np.ndarray) -> Projection:
        """(s, d) of every point's nearest foot and whether it is in the lane's domain."""
        xy = _points(xy_m)
        u, d, inside = self._project(xy.reshape(-1, 2))
        shape = xy.shape[:-1]
        return Projection(self._s_of_u(u).reshape(shape), d.reshape(shape),
                          inside.reshape(shape))

    def heading_at(self, s_m: ArrayLike) -> np.ndarray:
        """Tangent direction [rad], in (-pi, pi]."""
        d1 = self._curve(self._u_of_s(_check_s(self, s_m)), 1)
        return np.arctan2(d1[..., 1], d1[..., 0])

    def curvature_at(self, s_m: ArrayLike) -> np.ndarray:
        """Signed curvature of the centre line (positive turning left) [1/m]."""
        return _curvature(self._curve, self._u_of_s(_check_s(self, s_m)))

    def curvature_rate_at(self, s_m: ArrayLike) -> np.ndarray:
        """dkappa/ds of the centre line [1/m^2]."""
        return self.centre_line_at(s_m).curvature_rate_1pm2

    def centre_line_at(self, s_m: ArrayLike) -> CentreLinePoint:
        """Point, heading, curvature and dkappa/ds at s, from one inversion s -> u."""
        u = self._u_of_s(_check_s(self, s_m))
        p, d1, d2 = self._curve.jet(u)
        d3 = self._curve(u, 3)
        v2 = np.sum(d1 * d1, -1)
        cross = d1[..., 0] * d2[..., 1] - d1[..., 1] * d2[..., 0]
        cross3 = d1[..., 0] * d3[..., 1] - d1[..., 1] * d3[..., 0]
        dk_du = (cross3 * v2 - 3.0 * cross * np.sum(d1 * d2, -1)) / v2**2.5
        return CentreLinePoint(p[..., 0], p[..., 1], np.arctan2(d1[..., 1], d1[..., 0]),
                               cross / v2**1.5, dk_du / np.sqrt(v2))

    def width_at(self, s_m: ArrayLike) -> np.ndarray:
        """Width of the lane piece at s [m]."""
        s = _check_s(self, s_m)
        k = np.clip(np.searchsorted(self.piece_starts_m, s, side="right") - 1, 0, None)
        return np.asarray(self.widths_m)[k]

    def lane_id_at(self, s_m: ArrayLike) -> np.ndarray:
        """Id of the lane piece at s (SUMO lane id of a route's lane)."""
        s = _check_s(self, s_m)
        k = np.clip(np.searchsorted(self.piece_starts_m, s, side="right") - 1, 0, None)
        return np.asarray(self.lane_ids)[k]

    @cached_property
    def _segments(self) -> _SegmentIndex:
        return _SegmentIndex.of(self._xy)

    @cached_property
    def max_abs_curvature_1pm(self) -> float:
        """Largest |curvature| at the table points [1/m]."""
        return float(np.max(np.abs(_curvature(self._curve, self._u))))


def _point_segment(p: np.ndarray, a: np.ndarray, ab: np.ndarray, ab2: np.ndarray
                   ) -> tuple[np.ndarray, np.ndarray]:
    """Squared distance of points ``p`` (..., 2) to segments a -> a + ab (broadcast), and
    the foot's fraction along each segment."""
    t = np.clip(np.sum((p - a) * ab, -1) / ab2, 0.0, 1.0)
    return np.sum((a + t[..., None] * ab - p) ** 2, -1), t


@dataclasses.dataclass(frozen=True, eq=False)
class _SegmentIndex:
    """The nearest segment of a long polyline for many points at once, exactly, without a
    loop over segments: every point against coarse chords over groups of :data:`GROUP`
    segments (each with the largest distance of its group's vertices from the chord, so
    that the chord's distance bounds the group's from below and above), then against the
    segments of the :data:`CANDIDATES` groups with the lowest bounds. A point for which
    more groups cannot be ruled out (as beside the middle of a hairpin) is compared with
    every segment."""

    GROUP = 32
    CANDIDATES = 3

    a: np.ndarray
    ab: np.ndarray
    ab2: np.ndarray
    coarse_a: np.ndarray
    coarse_ab: np.ndarray
    coarse_ab2: np.ndarray
    deviation: np.ndarray

    @classmethod
    def of(cls, vertices: np.ndarray) -> _SegmentIndex:
        a, ab = vertices[:-1], np.diff(vertices, axis=0)
        ends = np.append(np.arange(0, len(a), cls.GROUP), len(a))
        coarse_a, coarse_ab = vertices[ends[:-1]], vertices[ends[1:]] - vertices[ends[:-1]]
        group = np.minimum(np.arange(len(vertices)) // cls.GROUP, len(ends) - 2)
        dist2, _ = _point_segment(vertices, coarse_a[group], coarse_ab[group],
                                  np.maximum(np.sum(coarse_ab[group] ** 2, -1), 1e-300))
        deviation = np.zeros(len(ends) - 1)
        np.maximum.at(deviation, group, np.sqrt(dist2))
        # the last vertex of a group is the first of the next: it counts for both
        np.maximum.at(deviation, np.maximum(group[ends[1:-1]] - 1, 0), np.sqrt(dist2[ends[1:-1]]))
        return cls(a, ab, np.maximum(np.sum(ab * ab, -1), 1e-300), coarse_a, coarse_ab,
                   np.maximum(np.sum(coarse_ab**2, -1), 1e-300), deviation)

    def nearest(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Index of each point's nearest segment and the foot's fraction along it."""
        dist2, _ = _point_segment(xy[:, None, :], self.coarse_a, self.coarse_ab,
                                  self.coarse_ab2)
        dist = np.sqrt(dist2)
        low, high = dist - self.deviation, dist + self.deviation
        bound = high.min(axis=1, keepdims=True)
        n_groups = len(self.deviation)
        k = min(self.CANDIDATES, n_groups)
        groups = np.argsort(low, axis=1, kind="stable")[:, :k]
        ambiguous = np.sum(low <= bound, axis=1) > k
        idx = (groups[:, :, None] * self.GROUP + np.arange(self.GROUP)).reshape(len(xy), -1)
        idx = np.minimum(idx, len(self.a) - 1)
        seg2, frac = _point_segment(xy[:, None, :], self.a[idx], self.ab[idx], self.ab2[idx])
        pick = np.argmin(seg2, axis=1)
        rows = np.arange(len(xy))
        best, t = idx[rows, pick], frac[rows, pick]
        for i in np.flatnonzero(ambiguous):  # rare: compare with every segment
            seg2_all, frac_all = _point_segment(xy[i], self.a, self.ab, self.ab2)
            j = int(np.argmin(seg2_all))
            best[i], t[i] = j, frac_all[j]
        return best, t


@dataclasses.dataclass(frozen=True, eq=False)
class _PiecewiseCubic:
    """A planar piecewise cubic C(u), evaluated with its derivatives in plain numpy (one
    index search and Horner's rule, instead of one scipy call per coordinate and order).

    Attributes:
        breaks: increasing breakpoints, shape (m + 1,).
        coef: ``coef[j, k]`` multiplies ``(u - breaks[k])**(3 - j)`` on piece k, shape
            (4, m, 2) (scipy's ``PPoly`` convention).
    """

    breaks: np.ndarray
    coef: np.ndarray

    @classmethod
    def from_ppolys(cls, x: PPoly, y: PPoly) -> _PiecewiseCubic:
        """From one cubic ``PPoly`` per coordinate on the same breakpoints (zero-length
        pieces, from repeated knots, dropped)."""
        if not np.array_equal(x.x, y.x) or x.c.shape[0] != 4:
            raise ValueError("x(u) and y(u) must be cubics on the same breakpoints")
        keep = np.diff(x.x) > 0.0
        breaks = np.concatenate((x.x[:-1][keep], x.x[-1:]))
        return cls(breaks, np.stack((x.c[:, keep], y.c[:, keep]), -1))

    def _piece(self, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        u = np.asarray(u, dtype=float)
        k = np.clip(np.searchsorted(self.breaks, u, side="right") - 1, 0, len(self.breaks) - 2)
        return self.coef[:, k], (u - self.breaks[k])[..., None]

    def __call__(self, u: np.ndarray, nu: int = 0) -> np.ndarray:
        """C(u) or its ``nu``-th derivative (0-3), shape (..., 2)."""
        (a, b, c, d), t = self._piece(u)
        if nu == 0:
            return ((a * t + b) * t + c) * t + d
        if nu == 1:
            return (3.0 * a * t + 2.0 * b) * t + c
        if nu == 2:
            return 6.0 * a * t + 2.0 * b
        return 6.0 * a

    def jet(self, u: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """C(u), C'(u) and C''(u) at once."""
        (a, b, c, d), t = self._piece(u)
        return (((a * t + b) * t + c) * t + d, (3.0 * a * t + 2.0 * b) * t + c,
                6.0 * a * t + 2.0 * b)


def _speed(curve: _PiecewiseCubic, u0: np.ndarray, u1: np.ndarray) -> np.ndarray:
    """Arc length of ``curve`` from u0 to u1 (Gauss-Legendre, 6 nodes) [m]."""
    u0, u1 = np.asarray(u0, dtype=float), np.asarray(u1, dtype=float)
    half, mid = 0.5 * (u1 - u0), 0.5 * (u1 + u0)
    nodes = mid[..., None] + half[..., None] * _GAUSS_NODES
    d1 = curve(nodes, 1)
    return half * np.sum(_GAUSS_WEIGHTS * np.hypot(d1[..., 0], d1[..., 1]), -1)


def _curvature(curve: _PiecewiseCubic, u: np.ndarray) -> np.ndarray:
    _, d1, d2 = curve.jet(u)
    cross = d1[..., 0] * d2[..., 1] - d1[..., 1] * d2[..., 0]
    return cross / np.hypot(d1[..., 0], d1[..., 1]) ** 3
