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
:class:`~sumo_lc.geometry.polyline.PolylineLane` (in :mod:`sumo_lc.geometry.polyline`), a
SUMO lane shape (or several lanes' shapes along a route) as a cubic spline, smoothed, with
arc length and curvature tabulated once at construction.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from typing import Protocol, runtime_checkable

import numpy as np

from sumo_lc.geometry.frames import RoadFrame, wrap_angle

ArrayLike = np.ndarray | float

DOMAIN_TOL_M = 1e-6
"""How far past a lane's end a projection's foot may lie and still count as on it [m]."""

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


def check_s(lane: Lane, s_m: ArrayLike) -> np.ndarray:
    """``s_m`` as an array; :class:`LaneDomainError` naming the first value outside the
    lane's [start, end] (to :data:`DOMAIN_TOL_M`)."""
    s = np.asarray(s_m, dtype=float)
    bad = ~((s >= lane.start_s_m - DOMAIN_TOL_M) & (s <= lane.end_s_m + DOMAIN_TOL_M))
    if np.any(bad):
        first = float(s[bad].flat[0])
        raise LaneDomainError(f"s = {first:.6g} m is outside the lane's "
                              f"[{lane.start_s_m:.6g}, {lane.end_s_m:.6g}] m")
    return s


def points_of(xy_m: np.ndarray) -> np.ndarray:
    """``xy_m`` as a float array of shape (..., 2); ValueError for any other shape."""
    p = np.asarray(xy_m, dtype=float)
    if p.shape[-1:] != (2,):
        raise ValueError(f"points must have shape (..., 2), got {p.shape}")
    return p


def raise_outside(xy: np.ndarray, inside: np.ndarray, why: str) -> None:
    """:class:`LaneDomainError` naming the first point of ``xy`` not ``inside`` and ``why``."""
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
        check_s(self, s_m)
        return self.frame.to_network(s_m, d_m)

    def local_coordinates(self, xy_m: np.ndarray) -> np.ndarray:
        """(s, d) of network points, shape (..., 2) [m]."""
        xy = points_of(xy_m)
        out = self.frame.to_road(xy[..., 0], xy[..., 1])
        check_s(self, out[..., 0])
        return out

    def covers(self, xy_m: np.ndarray) -> np.ndarray:
        """Whether each point's foot is on the lane (between its ends)."""
        return self.project(xy_m).inside

    def project(self, xy_m: np.ndarray) -> Projection:
        """(s, d) of every point and whether its foot is between the lane's ends."""
        xy = points_of(xy_m)
        sd = self.frame.to_road(xy[..., 0], xy[..., 1])
        s = sd[..., 0]
        inside = (s >= self.start_s_m - DOMAIN_TOL_M) & (s <= self.end_s_m + DOMAIN_TOL_M)
        return Projection(s, sd[..., 1], inside)

    def heading_at(self, s_m: ArrayLike) -> np.ndarray:
        """The frame's heading [rad]."""
        return np.full(np.shape(check_s(self, s_m)), self.frame.heading_rad)

    def curvature_at(self, s_m: ArrayLike) -> np.ndarray:
        """0 [1/m]."""
        return np.zeros(np.shape(check_s(self, s_m)))

    def curvature_rate_at(self, s_m: ArrayLike) -> np.ndarray:
        """0 [1/m^2]."""
        return np.zeros(np.shape(check_s(self, s_m)))

    def width_at(self, s_m: ArrayLike) -> np.ndarray:
        """``width_m`` [m]."""
        return np.full(np.shape(check_s(self, s_m)), self.width_m)

    def centre_line_at(self, s_m: ArrayLike) -> CentreLinePoint:
        """Point, heading, curvature (0) and its rate (0) at s."""
        s = check_s(self, s_m)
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
        s, d = np.broadcast_arrays(check_s(self, s_m), np.asarray(d_m, dtype=float))
        phi, rho = self._angle(s), abs(self.radius_m) - math.copysign(1.0, self.radius_m) * d
        return np.stack((self.centre_x_m + rho * np.cos(phi),
                         self.centre_y_m + rho * np.sin(phi)), -1)

    def _project(self, xy_m: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        xy = points_of(xy_m)
        dx, dy = xy[..., 0] - self.centre_x_m, xy[..., 1] - self.centre_y_m
        rho = np.hypot(dx, dy)
        mid = self.start_angle_rad + 0.5 * self.end_s_m / self.radius_m
        s = (wrap_angle(np.arctan2(dy, dx) - mid) * self.radius_m + 0.5 * self.end_s_m)
        d = math.copysign(1.0, self.radius_m) * (abs(self.radius_m) - rho)
        return s, d, rho

    def local_coordinates(self, xy_m: np.ndarray) -> np.ndarray:
        """(s, d) of network points, shape (..., 2) [m]."""
        s, d, rho = self._project(xy_m)
        xy = points_of(xy_m)
        raise_outside(xy, rho > 0.0, "at the lane's centre of curvature")
        raise_outside(xy, (s >= -DOMAIN_TOL_M) & (s <= self.end_s_m + DOMAIN_TOL_M),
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
        return wrap_angle(self._angle(check_s(self, s_m))
                          + math.copysign(0.5 * math.pi, self.radius_m))

    def curvature_at(self, s_m: ArrayLike) -> np.ndarray:
        """1 / radius_m [1/m]."""
        return np.full(np.shape(check_s(self, s_m)), 1.0 / self.radius_m)

    def curvature_rate_at(self, s_m: ArrayLike) -> np.ndarray:
        """0 [1/m^2]."""
        return np.zeros(np.shape(check_s(self, s_m)))

    def width_at(self, s_m: ArrayLike) -> np.ndarray:
        """``width_m`` [m]."""
        return np.full(np.shape(check_s(self, s_m)), self.width_m)

    def centre_line_at(self, s_m: ArrayLike) -> CentreLinePoint:
        """Point, heading, curvature (1 / radius_m) and its rate (0) at s."""
        s = check_s(self, s_m)
        p = self.position(s, 0.0)
        return CentreLinePoint(p[..., 0], p[..., 1], self.heading_at(s),
                               np.full(s.shape, 1.0 / self.radius_m), np.zeros(s.shape))
