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

The start of each curve is not the SQP's to choose: z0 and z1 are fixed (z10 = z11 = v0 by
Eq. 29; z20 = z13 and z21 by Eq. 38-39), and so are the speed, a_x and a_y at t = 0. The start
is checked against the exact limits first (an infeasible plan names that condition and value),
and the margin never asks for less than the start already has: each constraint's bound on the
grid is the larger of the margin and the start's own value (z0, z1 for the speed), never
above the limit, so a start between 99 % and 100 % of a limit (v0 = 24.8 m/s under v_max =
25 m/s) plans. The SQP of P1 also keeps the z21 it implies (Eq. 39) within [v_min, v_max], so
that P2 starts with a speed polygon inside the limits. When SLSQP stops without converging,
its point is kept if it meets every limit on the dense grid, else the limit it breaks is named
with where; a solver message never reaches the user.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from scipy.optimize import minimize

from sumo_lc.errors import InfeasiblePlanError, ParameterError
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
        """The limits of a resolved configuration (``v_max`` a speed, see
        :meth:`PlannerConfig.resolved`); an unresolved one is refused."""
        if not config.is_resolved:
            raise ParameterError(
                "planner.v_max", config.v_max,
                "the road's speed limit, unknown to the planner alone: plan with "
                "PlannerConfig.resolved(speed_limit_mps)")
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


def _limit_measures(
    speed: FloatArray, ax: FloatArray, ay: FloatArray, limits: SpeedLimits
) -> tuple[tuple[str, FloatArray, float, str], ...]:
    """Each limit of Eq. 30-33 as (condition, measure, bound, unit): broken where the measure
    exceeds the bound (the lower speed limit as -speed against -v_min)."""
    return (
        ("Eq. 33 speed <= v_max", speed, limits.v_max_mps, "m/s"),
        ("speed >= v_min", -speed, -limits.v_min_mps, "m/s"),
        ("Eq. 30 |a_y| <= min(mu g, ay_max)", np.abs(ay), limits.ay_max_mps2, "m/s^2"),
        ("Eq. 32 |a_x| <= ax_max", np.abs(ax), limits.ax_max_mps2, "m/s^2"),
        ("Eq. 31 friction circle", np.hypot(ax, ay), limits.friction_accel_mps2, "m/s^2"),
    )


def _first_excess(
    speed: FloatArray, ax: FloatArray, ay: FloatArray, limits: SpeedLimits
) -> tuple[str, int, float, float, str] | None:
    """The first limit broken beyond the tolerance: (condition, index of its worst sample,
    value, limit, unit), signs restored; None when every limit holds."""
    tol = 1.0 + _TOLERANCE
    for name, measure, bound, unit in _limit_measures(speed, ax, ay, limits):
        i = int(np.argmax(measure))
        if measure[i] > (bound * tol if bound > 0 else bound / tol):
            value = float(measure[i])
            return (name, i, *((-value, -bound) if bound < 0 else (value, bound)), unit)
    return None


def check_start_speed(speed_mps: float, limits: SpeedLimits) -> None:
    """Raise :class:`InfeasiblePlanError` if v0, which the plan starts at (Eq. 29), is outside
    [v_min, v_max] (Eq. 33): no speed profile can then meet the limits."""
    tol = 1.0 + _TOLERANCE
    if speed_mps > limits.v_max_mps * tol:
        raise InfeasiblePlanError(
            "Eq. 33 speed <= v_max", f"v0 = {speed_mps:.3f} m/s above planner.v_max = "
                                     f"{limits.v_max_mps:.3f} m/s")
    if speed_mps < limits.v_min_mps / tol:
        raise InfeasiblePlanError(
            "speed >= v_min", f"v0 = {speed_mps:.3f} m/s below planner.v_min = "
                              f"{limits.v_min_mps:.3f} m/s")


def check_start(xy_points: FloatArray, z: FloatArray, limits: SpeedLimits, curve: str) -> None:
    """Raise :class:`InfeasiblePlanError` if the curve's start breaks a limit.

    Speed, a_x and a_y at t = 0 depend on z0 and z1 alone, which are fixed before the curve's
    SQP (Eq. 29, 38-39): a start over a limit cannot be mended by the free z's.
    """
    s = _CurveSamples.at(xy_points, bezier.ParameterGrid.of(0.0))
    speed = s.basis @ z
    ax, ay = speed * (s.slope @ z) / s.path_speed, s.curvature * speed**2
    excess = _first_excess(speed, ax, ay, limits)
    if excess is not None:
        name, _, value, limit, unit = excess
        raise InfeasiblePlanError(
            name, f"the {curve} curve starts at {value:.3f} {unit} (speed {speed[0]:.3f} m/s, "
                  f"curvature {s.curvature[0]:.5f} 1/m, fixed before its SQP) against a limit "
                  f"of {limit:.3f} {unit}")


def check_limits(xy_points: FloatArray, z: FloatArray, limits: SpeedLimits, curve: str) -> None:
    """Raise :class:`InfeasiblePlanError` if the profile breaks a limit anywhere on the curve,
    naming the limit, the value reached and where."""
    grid = bezier.uniform_grid(_CHECK_SAMPLES)
    s = _CurveSamples.at(xy_points, grid)
    speed = s.basis @ z
    ax, ay = speed * (s.slope @ z) / s.path_speed, s.curvature * speed**2
    excess = _first_excess(speed, ax, ay, limits)
    if excess is not None:
        name, i, value, limit, unit = excess
        x = float(grid.evaluate(xy_points)[i, 0])
        raise InfeasiblePlanError(
            name, f"the {curve} speed profile reaches {value:.3f} {unit} at x = {x:.2f} m "
                  f"(t = {grid.t[i]:.3f}) against a limit of {limit:.3f} {unit}")


def optimise(
    xy_points: FloatArray,
    z_fixed: FloatArray,
    z_map: FloatArray,
    guess: FloatArray,
    weights: SpeedWeights,
    limits: SpeedLimits,
    constraint_samples: int,
    curve: str,
    linked: FloatArray | None = None,
) -> SpeedProfile:
    """Minimise J over the free z's, ``z = z_fixed + z_map @ p``, by SLSQP.

    Serves both Eq. 35 (p = [z12, z13]) and Eq. 41 (p = [z23], with z22 = z23); in both the
    first two rows of ``z_map`` are zero (z0, z1 fixed). ``linked`` (k, 4) maps z to speed
    control points of the next curve that this one fixes (z21 of Eq. 39), kept within
    [v_min, v_max] so that the next curve's speed polygon starts inside the limits (Eq. 33
    then holds on it whatever its own SQP chooses). Raises :class:`InfeasiblePlanError`
    naming the limit when the fixed start breaks one, or when the result does.
    """
    check_start(xy_points, z_fixed, limits, curve)
    _, qw = bezier.gauss_legendre(_QUADRATURE_NODES)
    q = _CurveSamples.at(xy_points, bezier.gauss_grid(_QUADRATURE_NODES))
    g = _CurveSamples.at(xy_points, bezier.uniform_grid(constraint_samples))
    vmax, vmin = limits.v_max_mps, limits.v_min_mps
    aymax, axmax, mug = limits.ay_max_mps2, limits.ax_max_mps2, limits.friction_accel_mps2
    # no bound asks for less than the fixed start has (its speed polygon z0, z1 and the
    # accelerations at t = 0, the grid's first sample) nor allows more than the limit
    fixed = z_fixed[:2]
    speed_cap = min(max(_MARGIN, float(fixed.max()) / vmax), 1.0)
    speed_floor = max(min(1.0 / _MARGIN, float(fixed.min()) / vmin), 1.0)
    v0 = float(g.basis[0] @ z_fixed)
    ax0 = v0 * float(g.slope[0] @ z_fixed) / float(g.path_speed[0])
    ay0 = float(g.curvature[0]) * v0**2
    lateral_cap = max(_MARGIN, (ay0 / aymax) ** 2)
    longitudinal_cap = max(_MARGIN, (ax0 / axmax) ** 2)
    friction_cap = max(_MARGIN, (ax0**2 + ay0**2) / mug**2)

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

    links = np.zeros((0, 4)) if linked is None else np.asarray(linked, dtype=float)

    def constraints(p: FloatArray) -> FloatArray:  # >= 0 where feasible, normalised
        speed, _, ax, _, ay, _ = kinematics(g, p)
        later = links @ (z_fixed + z_map @ p)
        return np.concatenate([
            speed_cap - speed / vmax,
            speed / vmin - speed_floor,
            lateral_cap - (ay / aymax) ** 2,
            longitudinal_cap - (ax / axmax) ** 2,
            friction_cap - (ax**2 + ay**2) / mug**2,
            1.0 - later / vmax,
            later / vmin - 1.0,
        ])

    def constraints_jac(p: FloatArray) -> FloatArray:
        _, d_speed, ax, d_ax, ay, d_ay = kinematics(g, p)
        d_later = links @ z_map
        return np.concatenate([
            -d_speed / vmax,
            d_speed / vmin,
            -2.0 * (ay / aymax**2)[:, None] * d_ay,
            -2.0 * (ax / axmax**2)[:, None] * d_ax,
            -(2.0 * ax[:, None] * d_ax + 2.0 * ay[:, None] * d_ay) / mug**2,
            -d_later / vmax,
            d_later / vmin,
        ])

    # scipy-stubs' overloads do not cover SLSQP's options (ftol) with a (cost, gradient) pair
    result = minimize(  # type: ignore[call-overload]
        cost, np.asarray(guess, dtype=float), jac=True, method="SLSQP",
        constraints=[{"type": "ineq", "fun": constraints, "jac": constraints_jac}],
        options={"maxiter": 100, "ftol": 1e-9})
    # kept when it meets every limit however SLSQP stopped (iteration limit, a line search
    # that cannot improve); else check_limits names the limit broken and where
    finite = bool(np.all(np.isfinite(result.x)))
    p = result.x if finite else np.asarray(guess, dtype=float)
    z = z_fixed + z_map @ p
    check_limits(xy_points, z, limits, curve)
    return SpeedProfile(z=z, cost=float(result.fun) if finite else cost(p)[0],
                        iterations=int(result.nit))
