"""Planar piecewise cubics and polylines: the numerics under
:class:`~sumo_lc.geometry.polyline.PolylineLane`.

* :class:`PiecewiseCubic`: C(u) and its derivatives by Horner's rule from one index search;
* :func:`arc_length`, :func:`curvature` of such a curve;
* :class:`SegmentIndex`: the exact nearest segment of a long polyline for many points at once.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from scipy.interpolate import PPoly

GAUSS_NODES, GAUSS_WEIGHTS = np.polynomial.legendre.leggauss(6)
"""Gauss-Legendre nodes and weights on [-1, 1] for :func:`arc_length`."""


def point_segment(p: np.ndarray, a: np.ndarray, ab: np.ndarray, ab2: np.ndarray
                  ) -> tuple[np.ndarray, np.ndarray]:
    """Squared distance of points ``p`` (..., 2) to segments a -> a + ab (broadcast), and
    the foot's fraction along each segment."""
    t = np.clip(np.sum((p - a) * ab, -1) / ab2, 0.0, 1.0)
    return np.sum((a + t[..., None] * ab - p) ** 2, -1), t


@dataclasses.dataclass(frozen=True, eq=False)
class SegmentIndex:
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
    def of(cls, vertices: np.ndarray) -> SegmentIndex:
        a, ab = vertices[:-1], np.diff(vertices, axis=0)
        ends = np.append(np.arange(0, len(a), cls.GROUP), len(a))
        coarse_a, coarse_ab = vertices[ends[:-1]], vertices[ends[1:]] - vertices[ends[:-1]]
        group = np.minimum(np.arange(len(vertices)) // cls.GROUP, len(ends) - 2)
        dist2, _ = point_segment(vertices, coarse_a[group], coarse_ab[group],
                                  np.maximum(np.sum(coarse_ab[group] ** 2, -1), 1e-300))
        deviation = np.zeros(len(ends) - 1)
        np.maximum.at(deviation, group, np.sqrt(dist2))
        # the last vertex of a group is the first of the next: it counts for both
        np.maximum.at(deviation, np.maximum(group[ends[1:-1]] - 1, 0), np.sqrt(dist2[ends[1:-1]]))
        return cls(a, ab, np.maximum(np.sum(ab * ab, -1), 1e-300), coarse_a, coarse_ab,
                   np.maximum(np.sum(coarse_ab**2, -1), 1e-300), deviation)

    def nearest(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Index of each point's nearest segment and the foot's fraction along it."""
        dist2, _ = point_segment(xy[:, None, :], self.coarse_a, self.coarse_ab,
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
        seg2, frac = point_segment(xy[:, None, :], self.a[idx], self.ab[idx], self.ab2[idx])
        pick = np.argmin(seg2, axis=1)
        rows = np.arange(len(xy))
        best, t = idx[rows, pick], frac[rows, pick]
        for i in np.flatnonzero(ambiguous):  # rare: compare with every segment
            seg2_all, frac_all = point_segment(xy[i], self.a, self.ab, self.ab2)
            j = int(np.argmin(seg2_all))
            best[i], t[i] = j, frac_all[j]
        return best, t


@dataclasses.dataclass(frozen=True, eq=False)
class PiecewiseCubic:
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
    def from_ppolys(cls, x: PPoly, y: PPoly) -> PiecewiseCubic:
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


def arc_length(curve: PiecewiseCubic, u0: np.ndarray, u1: np.ndarray) -> np.ndarray:
    """Arc length of ``curve`` from u0 to u1 (Gauss-Legendre, 6 nodes) [m]."""
    u0, u1 = np.asarray(u0, dtype=float), np.asarray(u1, dtype=float)
    half, mid = 0.5 * (u1 - u0), 0.5 * (u1 + u0)
    nodes = mid[..., None] + half[..., None] * GAUSS_NODES
    d1 = curve(nodes, 1)
    return half * np.sum(GAUSS_WEIGHTS * np.hypot(d1[..., 0], d1[..., 1]), -1)


def curvature(curve: PiecewiseCubic, u: np.ndarray) -> np.ndarray:
    """Signed curvature of ``curve`` at u (positive turning left) [1/m]."""
    _, d1, d2 = curve.jet(u)
    cross = d1[..., 0] * d2[..., 1] - d1[..., 1] * d2[..., 0]
    return cross / np.hypot(d1[..., 0], d1[..., 1]) ** 3
