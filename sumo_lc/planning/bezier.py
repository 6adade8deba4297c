"""Cubic Bezier curves (Eq. 1-4, 10 of Chen et al. 2019), vectorised with numpy.

Control points are arrays of shape ``(..., 4, d)``: any leading batch shape (the genetic
algorithm evaluates a whole population at once), four control points, ``d`` coordinates
(2 for a path, 3 for the path-and-speed curve). Parameters ``t`` are 1-D arrays in [0, 1];
results have shape ``(..., len(t), d)``.

The maths is that of the Bernstein basis:
    P(t)   = sum_i P_i B_i,3(t),  B_i,3(t) = C(3, i) t^i (1 - t)^(3 - i)         (Eq. 1-2)
    P'(t)  = 3 sum_i (P_{i+1} - P_i) B_i,2(t)                                   (hodograph)
    P''(t) = 6 sum_i (P_{i+2} - 2 P_{i+1} + P_i) B_i,1(t)
    P'''   = 6 (P_3 - 3 P_2 + 3 P_1 - P_0)
"""

from __future__ import annotations

import dataclasses
from functools import cache

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]

_BINOMIAL = {0: (1.0,), 1: (1.0, 1.0), 2: (1.0, 2.0, 1.0), 3: (1.0, 3.0, 3.0, 1.0)}


def bernstein(t: ArrayLike, degree: int = 3) -> FloatArray:
    """Bernstein basis B_i,n(t) (Eq. 2) as a ``(len(t), degree + 1)`` matrix."""
    t = np.atleast_1d(np.asarray(t, dtype=float))[:, None]
    i = np.arange(degree + 1)
    return np.asarray(_BINOMIAL[degree]) * t**i * (1.0 - t) ** (degree - i)


def hodograph(control_points: ArrayLike, order: int = 1) -> FloatArray:
    """Control points of the ``order``-th derivative curve (degree ``3 - order``)."""
    p = np.asarray(control_points, dtype=float)
    for k in range(order):
        p = (3 - k) * np.diff(p, axis=-2)
    return p


@dataclasses.dataclass(frozen=True, eq=False)
class ParameterGrid:
    """Parameters t with their Bernstein bases of degree 3, 2, 1 and 0, computed once.

    Curves are evaluated on the same few grids many times over (the GA evaluates a whole
    population each generation): keeping the bases turns every evaluation into one matmul.
    """

    t: FloatArray
    bases: tuple[FloatArray, ...]

    @classmethod
    def of(cls, t: ArrayLike) -> ParameterGrid:
        t = np.atleast_1d(np.asarray(t, dtype=float))
        return cls(t=t, bases=tuple(bernstein(t, 3 - k) for k in range(4)))

    def evaluate(self, control_points: ArrayLike, order: int = 0) -> FloatArray:
        """The curve or its ``order``-th derivative in t on this grid: ``(..., len(t), d)``."""
        if not 0 <= order <= 3:
            raise ValueError(f"derivative order must be 0..3, got {order}")
        return np.matmul(self.bases[order], hodograph(control_points, order))

    def curvature(self, control_points: ArrayLike) -> FloatArray:
        """Signed curvature of the XY projection (Eq. 10) on this grid [1/m]."""
        p = np.asarray(control_points, dtype=float)[..., :2]
        d1, d2 = self.evaluate(p, 1), self.evaluate(p, 2)
        cross = d1[..., 0] * d2[..., 1] - d2[..., 0] * d1[..., 1]
        return cross / (d1[..., 0] ** 2 + d1[..., 1] ** 2) ** 1.5


@cache
def uniform_grid(n: int) -> ParameterGrid:
    """``n`` evenly spaced parameters on [0, 1], ends included (cached)."""
    return ParameterGrid.of(np.linspace(0.0, 1.0, n))


@cache
def gauss_grid(n: int) -> ParameterGrid:
    """The ``n`` Gauss-Legendre nodes on [0, 1] (cached); weights from :func:`gauss_legendre`."""
    return ParameterGrid.of(gauss_legendre(n)[0])


def evaluate(control_points: ArrayLike, t: ArrayLike, order: int = 0) -> FloatArray:
    """The curve (``order`` 0) or its ``order``-th derivative in t, at every ``t``.

    Returns shape ``(..., len(t), d)``.
    """
    return ParameterGrid.of(t).evaluate(control_points, order)


def curvature(control_points: ArrayLike, t: ArrayLike) -> FloatArray:
    """Signed curvature of the XY projection, Eq. 10, in 1/m (positive turning left).

    K = (X' Y'' - X'' Y') / (X'^2 + Y'^2)^(3/2); parameter-invariant, so it is the geometric
    curvature of the path although the derivatives are taken in t.
    """
    return ParameterGrid.of(t).curvature(control_points)


def heading(control_points: ArrayLike, t: ArrayLike) -> FloatArray:
    """Tangent direction of the XY projection (Eq. 17), rad, counter-clockwise from +x."""
    d1 = evaluate(control_points, t, 1)
    return np.arctan2(d1[..., 1], d1[..., 0])


@cache
def gauss_legendre(n: int) -> tuple[FloatArray, FloatArray]:
    """Gauss-Legendre nodes and weights on [0, 1] (``n`` points, exact to degree 2n - 1)."""
    x, w = np.polynomial.legendre.leggauss(n)
    nodes, weights = 0.5 * (x + 1.0), 0.5 * w
    nodes.setflags(write=False)
    weights.setflags(write=False)
    return nodes, weights


def arc_length(control_points: ArrayLike, n_nodes: int = 24) -> FloatArray:
    """Length of the XY projection, S = int_0^1 |P'(t)| dt, by Gauss-Legendre quadrature.

    Returns the batch shape of ``control_points`` (a float for a single curve).
    """
    nodes, weights = gauss_legendre(n_nodes)
    d1 = evaluate(np.asarray(control_points, dtype=float)[..., :2], nodes, 1)
    return np.hypot(d1[..., 0], d1[..., 1]) @ weights


@dataclasses.dataclass(frozen=True, eq=False)
class CubicBezier:
    """A cubic Bezier curve, a thin object over the functions of this module.

    ``control_points`` is a ``(4, d)`` array: rows P0..P3; for the paper's 3-D curve the columns
    are x [m], y [m] and z, the planned speed [m/s].
    """

    control_points: FloatArray

    def __post_init__(self) -> None:
        p = np.array(self.control_points, dtype=float)
        if p.ndim != 2 or p.shape[0] != 4:
            raise ValueError(f"a cubic Bezier needs 4 control points, got shape {p.shape}")
        p.setflags(write=False)
        object.__setattr__(self, "control_points", p)

    def __call__(self, t: ArrayLike) -> FloatArray:
        return evaluate(self.control_points, t)

    def derivative(self, t: ArrayLike, order: int = 1) -> FloatArray:
        """``order``-th derivative in the Bezier parameter t."""
        return evaluate(self.control_points, t, order)

    def curvature(self, t: ArrayLike) -> FloatArray:
        """Signed curvature of the XY path (Eq. 10) [1/m]."""
        return curvature(self.control_points[:, :2], t)

    def heading(self, t: ArrayLike) -> FloatArray:
        """Heading of the XY path [rad]."""
        return heading(self.control_points[:, :2], t)

    def arc_length(self) -> float:
        """Length of the XY path [m]."""
        return float(arc_length(self.control_points))
