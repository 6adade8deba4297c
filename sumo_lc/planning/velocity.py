"""Speed on the Z axis: z12, z13 (Eq. 26-35) and z23 (Eq. 36-41) by SQP (scipy's SLSQP).

Along a curve with XY control points fixed, the planned speed is Z(t) = sum_i z_i B_i,3(t),
linear in the free z's. Derivatives in the equations are in t; the physical quantities are
    a_x = Z Z' / |P'|   (tangential),   a_y = K Z^2   (lateral),
which is what costs and constraints use here (docs/METHOD.md, "Physical consistency"):
    J = w1 int (1 - Z/vmax)^2 dt + w2 int (a_y/ay_max)^2 dt + w3 int (a_x/ax_max)^2 dt
    s.t. v_min <= Z <= vmax,  |a_y| <= min(mu g, ay_max),  |a_x| <= ax_max,
         a_x^2 + a_y^2 <= (mu g)^2    (friction circle, Eq. 31)
The integrals use Gauss-Legendre quadrature; the constraints are imposed on a uniform grid of
``constraint_samples`` points with a 1 % margin, and every returned speed profile is checked on
a dense grid against the exact limits. Gradients are analytic (Z is linear in the unknowns).
"""

from __future__ import annotations

import dataclasses

import numpy as np
from scipy.optimize import minimize

from sumo_lc.errors import InfeasiblePlanError
from sumo_lc.planning import bezier
from sumo_lc.planning.bezier import FloatArray
from sumo_lc.planning.config import PlannerConfig

_QUADRATURE_NODES = 16
_MARGIN = 0.99
_CHECK_SAMPLES = 1001  # the dense profile of the returned Plan: checked where it is exposed
_TOLERANCE = 1e-6
# Z' = 3 sum_i (z_{i+1} - z_i) B_i,2(t) = B_2(t) @ _SLOPE @ z
_SLOPE = 3.0 * (np.eye(4, k=1) - np.eye(4))[:3]


@dataclasses.dataclass(frozen=True)
class _CurveSamples:
    """What a speed profile needs of an XY curve at a set of parameters t."""

    basis: FloatArray  # B_i,3(t), (n, 4): Z = basis @ z
    slope: FloatArray  # (n, 4): Z' = slope @ z (derivative in t)
    path_speed: FloatArray  # |P'(t)| [m per unit t]
    curvature: FloatArray  # K(t) [1/m]

    @classmethod
    def at(cls, xy_points: FloatArray, grid: bezier.ParameterGrid) -> _CurveSamples:
        d1 = grid.evaluate(xy_points, 1)
        return cls(
            basis=grid.bases[0],
            slope=grid.bases[1] @ _SLOPE,
            path_speed=np.hypot(d1[:, 0], d1[:, 1]),
            curvature=grid.curvature(xy_points),
        )


@dataclasses.dataclass(frozen=True)
class SpeedLimits:
    """Physical limits of a speed profile (Eq. 30-33)."""

    v_min_mps: float
    v_max_mps: float
    ay_max_mps2: float
    ax_max_mps2: float
    friction_accel_mps2: float

    @classmethod
    def from_config(cls, config: PlannerConfig) -> SpeedLimits:
        return cls(
            v_min_mps=config.v_min, v_max_mps=config.v_max,
            ay_max_mps2=config.lateral_accel_limit_mps2, ax_max_mps2=config.ax_max,
            friction_accel_mps2=config.friction_accel_mps2)


@dataclasses.dataclass(frozen=True)
class SpeedWeights:
    """w1, w2, w3 of J2 (Eq. 34) or J3 (Eq. 40)."""

    speed: float
    lateral: float
    longitudinal: float


@dataclasses.dataclass(frozen=True)
class SpeedProfile:
    """Z control points of one curve [m/s] and the cost they reach."""

    z: FloatArray
    cost: float
    iterations: int


def accelerations(
    xy_points: FloatArray, z: FloatArray, t: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Speed Z [m/s], a_x = Z Z'/|P'| and a_y = K Z^2 [m/s^2] along a 3-D curve at ``t``."""
    s = _CurveSamples.at(xy_points, bezier.ParameterGrid.of(t))
    speed = s.basis @ z
    return speed, speed * (s.slope @ z) / s.path_speed, s.curvature * speed**2


def check_limits(xy_points: FloatArray, z: FloatArray, limits: SpeedLimits, curve: str) -> None:
    """Raise :class:`InfeasiblePlanError` if the profile breaks a limit anywhere on the curve."""
    s = _CurveSamples.at(xy_points, bezier.uniform_grid(_CHECK_SAMPLES))
    speed = s.basis @ z
    ax, ay = speed * (s.slope @ z) / s.path_speed, s.curvature * speed**2
    tol = 1.0 + _TOLERANCE
    checks = (
        ("Eq. 33 speed <= v_max", float(speed.max()), limits.v_max_mps * tol, "m/s"),
        ("speed >= v_min", -float(speed.min()), -limits.v_min_mps / tol, "m/s"),
        ("Eq. 30 |a_y| <= min(mu g, ay_max)", float(np.abs(ay).max()),
         limits.ay_max_mps2 * tol, "m/s^2"),
        ("Eq. 32 |a_x| <= ax_max", float(np.abs(ax).max()), limits.ax_max_mps2 * tol, "m/s^2"),
        ("Eq. 31 friction circle", float(np.hypot(ax, ay).max()),
         limits.friction_accel_mps2 * tol, "m/s^2"),
    )
    for name, value, bound, unit in checks:
        if value > bound:
            shown, limit = (-value, -bound) if value < 0 else (value, bound)
            raise InfeasiblePlanError(
                name, f"the {curve} speed profile reaches {shown:.3f} {unit} "
                      f"against a limit of {limit:.3f} {unit}")


def optimise(
    xy_points: FloatArray,
    z_fixed: FloatArray,
    z_map: FloatArray,
    guess: FloatArray,
    weights: SpeedWeights,
    limits: SpeedLimits,
    constraint_samples: int,
    curve: str,
) -> SpeedProfile:
    """Minimise J over the free z's, ``z = z_fixed + z_map @ p``, by SLSQP.

    Serves both Eq. 35 (p = [z12, z13]) and Eq. 41 (p = [z23], with z22 = z23). Raises
    :class:`InfeasiblePlanError` if SLSQP fails or the result breaks a limit.
    """
    _, qw = bezier.gauss_legendre(_QUADRATURE_NODES)
    q = _CurveSamples.at(xy_points, bezier.gauss_grid(_QUADRATURE_NODES))
    g = _CurveSamples.at(xy_points, bezier.uniform_grid(constraint_samples))
    vmax, vmin = limits.v_max_mps, limits.v_min_mps
    aymax, axmax, mug = limits.ay_max_mps2, limits.ax_max_mps2, limits.friction_accel_mps2

    def kinematics(s: _CurveSamples, p: FloatArray):
        z = z_fixed + z_map @ p
        speed, slope = s.basis @ z, s.slope @ z
        d_speed, d_slope = s.basis @ z_map, s.slope @ z_map
        ax = speed * slope / s.path_speed
        d_ax = (d_speed * slope[:, None] + speed[:, None] * d_slope) / s.path_speed[:, None]
        ay = s.curvature * speed**2
        d_ay = (2.0 * s.curvature * speed)[:, None] * d_speed
        return speed, d_speed, ax, d_ax, ay, d_ay

    def cost(p: FloatArray) -> tuple[float, FloatArray]:
        speed, d_speed, ax, d_ax, ay, d_ay = kinematics(q, p)
        e1, e2, e3 = 1.0 - speed / vmax, ay / aymax, ax / axmax
        value = qw @ (weights.speed * e1**2 + weights.lateral * e2**2
                      + weights.longitudinal * e3**2)
        grad = qw @ (weights.speed * 2.0 * e1[:, None] * (-d_speed / vmax)
                     + weights.lateral * 2.0 * e2[:, None] * d_ay / aymax
                     + weights.longitudinal * 2.0 * e3[:, None] * d_ax / axmax)
        return float(value), grad

    def constraints(p: FloatArray) -> FloatArray:  # >= 0 where feasible, normalised
        speed, _, ax, _, ay, _ = kinematics(g, p)
        return np.concatenate([
            _MARGIN - speed / vmax,
            speed / vmin - 1.0 / _MARGIN,
            _MARGIN - (ay / aymax) ** 2,
            _MARGIN - (ax / axmax) ** 2,
            _MARGIN - (ax**2 + ay**2) / mug**2,
        ])

    def constraints_jac(p: FloatArray) -> FloatArray:
        _, d_speed, ax, d_ax, ay, d_ay = kinematics(g, p)
        return np.concatenate([
            -d_speed / vmax,
            d_speed / vmin,
            -2.0 * (ay / aymax**2)[:, None] * d_ay,
            -2.0 * (ax / axmax**2)[:, None] * d_ax,
            -(2.0 * ax[:, None] * d_ax + 2.0 * ay[:, None] * d_ay) / mug**2,
        ])

    result = minimize(
        cost, np.asarray(guess, dtype=float), jac=True, method="SLSQP",
        constraints=[{"type": "ineq", "fun": constraints, "jac": constraints_jac}],
        options={"maxiter": 100, "ftol": 1e-9})
    if not result.success and result.status != 9:  # 9: iteration limit, checked below
        raise InfeasiblePlanError(
            f"SQP on the {curve} speed", f"SLSQP stopped: {result.message}")
    z = z_fixed + z_map @ result.x
    check_limits(xy_points, z, limits, curve)
    return SpeedProfile(z=z, cost=float(result.fun), iterations=int(result.nit))
