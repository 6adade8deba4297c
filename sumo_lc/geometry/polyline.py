"""A lane along a polyline: a SUMO lane's shape, or a route's lanes joined end to end.

:class:`PolylineLane` implements :class:`~sumo_lc.geometry.lanes.Lane` on a smoothed cubic
spline through the shape (see its docstring and docs/roads.md).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from functools import cached_property

import numpy as np
from scipy.interpolate import CubicSpline, PPoly, make_smoothing_spline

from sumo_lc.geometry.lanes import (
    DOMAIN_TOL_M,
    ArrayLike,
    CentreLinePoint,
    Projection,
    check_s,
    points_of,
    raise_outside,
)
from sumo_lc.geometry.splines import PiecewiseCubic, SegmentIndex, arc_length, curvature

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
    loop over segments: :class:`SegmentIndex`), then refines the foot point by Newton's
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
    _curve: PiecewiseCubic = dataclasses.field(repr=False)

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
            curve = PiecewiseCubic.from_ppolys(*(
                PPoly.from_spline(make_smoothing_spline(  # type: ignore[arg-type]  # stubs: tck only
                    u, pts[:, i], w=weights, lam=lam))
                for i in (0, 1)))
        else:
            spline = CubicSpline(u, pts, bc_type="not-a-knot")
            curve = PiecewiseCubic(spline.x, spline.c)
        n = max(1, math.ceil(u[-1] / TABLE_STEP_M))
        table_u = np.linspace(0.0, u[-1], n + 1)
        speed = arc_length(curve, table_u[:-1], table_u[1:])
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
        return self._s[k] + arc_length(self._curve, self._u[k], u)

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
        s, d = np.broadcast_arrays(check_s(self, s_m), np.asarray(d_m, dtype=float))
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
        kappa = curvature(self._curve, u)
        inside = (np.abs(along) <= DOMAIN_TOL_M * (1.0 + np.abs(d))) & (1.0 - kappa * d > 0.0)
        return u, d, inside

    def local_coordinates(self, xy_m: np.ndarray) -> np.ndarray:
        """(s, d) of network points, shape (..., 2) [m]. Raises :class:`LaneDomainError`
        when a point's foot would lie beyond an end or past the centre of curvature."""
        xy = points_of(xy_m)
        flat = xy.reshape(-1, 2)
        u, d, inside = self._project(flat)
        raise_outside(flat, inside, "outside the lane's projection domain (beyond an end "
                                     "or past the centre of curvature)")
        return np.stack((self._s_of_u(u), d), -1).reshape(xy.shape)

    def covers(self, xy_m: np.ndarray) -> np.ndarray:
        """Whether each point projects onto the lane (foot between the ends, the point on
        the near side of the centre of curvature)."""
        return self.project(xy_m).inside

    def project(self, xy_m: np.ndarray) -> Projection:
        """(s, d) of every point's nearest foot and whether it is in the lane's domain."""
        xy = points_of(xy_m)
        u, d, inside = self._project(xy.reshape(-1, 2))
        shape = xy.shape[:-1]
        return Projection(self._s_of_u(u).reshape(shape), d.reshape(shape),
                          inside.reshape(shape))

    def heading_at(self, s_m: ArrayLike) -> np.ndarray:
        """Tangent direction [rad], in (-pi, pi]."""
        d1 = self._curve(self._u_of_s(check_s(self, s_m)), 1)
        return np.arctan2(d1[..., 1], d1[..., 0])

    def curvature_at(self, s_m: ArrayLike) -> np.ndarray:
        """Signed curvature of the centre line (positive turning left) [1/m]."""
        return curvature(self._curve, self._u_of_s(check_s(self, s_m)))

    def curvature_rate_at(self, s_m: ArrayLike) -> np.ndarray:
        """dkappa/ds of the centre line [1/m^2]."""
        return self.centre_line_at(s_m).curvature_rate_1pm2

    def centre_line_at(self, s_m: ArrayLike) -> CentreLinePoint:
        """Point, heading, curvature and dkappa/ds at s, from one inversion s -> u."""
        u = self._u_of_s(check_s(self, s_m))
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
        s = check_s(self, s_m)
        k = np.clip(np.searchsorted(self.piece_starts_m, s, side="right") - 1, 0, None)
        return np.asarray(self.widths_m)[k]

    def lane_id_at(self, s_m: ArrayLike) -> np.ndarray:
        """Id of the lane piece at s (SUMO lane id of a route's lane)."""
        s = check_s(self, s_m)
        k = np.clip(np.searchsorted(self.piece_starts_m, s, side="right") - 1, 0, None)
        return np.asarray(self.lane_ids)[k]

    @cached_property
    def _segments(self) -> SegmentIndex:
        return SegmentIndex.of(self._xy)

    @cached_property
    def max_abs_curvature_1pm(self) -> float:
        """Largest |curvature| at the table points [1/m]."""
        return float(np.max(np.abs(curvature(self._curve, self._u))))
