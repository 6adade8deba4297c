"""Choosing the lane-change end point x23 and time T by a genetic algorithm (Eq. 20-23).

J1 = w11 int_0^1 (K2/Km)^2 dt + w12 (T/Tm)^2 + w13 (S/Sm)^2, subject to
    x23 - x20 < v0 T < (W - y20) + (x23 - x20)          (Eq. 22)
    |a_y| <= ay_max,  |K2| <= Km,  Smin <= S <= Smax,  Tmin <= T <= Tmax     (Eq. 23)

The paper leaves open which speed enters a_y while the speed is not yet planned. We take the
speed that covers P2 in the time T, S / T (Eq. 22 is Eq. 21 with S = v0 T, so this speed
brackets v0): a short T then costs lateral acceleration, which is what makes T and x23 a real
two-gene problem. |K2| and |a_y| are magnitudes: P2 bends right (K2 <= 0 in our left-positive
sign convention), the paper's 0 <= K2 reads as a magnitude.

Eq. 22 leaves v0 T a band only W - y20 wide (about 2 m) across x23 - x20 (tens of metres), a
sliver a GA on (T, x23) samples badly. The genes are therefore (x23, lam) with
    v0 T = (x23 - x20) + lam (W - y20),  0 < lam < 1,
which is Eq. 22 exactly, mapped onto a box; T follows from the genes one to one.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from sumo_lc.errors import InfeasiblePlanError
from sumo_lc.planning import bezier, ga
from sumo_lc.planning.bezier import FloatArray
from sumo_lc.planning.config import PlannerConfig
from sumo_lc.planning.path import Situation, lane_change_points, second_control_point

_QUADRATURE_NODES = 16
_MIN_STRAIGHT_M = 1.0  # keeps P21 != P22 (|P2'| > 0 everywhere)
_LAMBDA_MARGIN = 1e-3  # keeps Eq. 22's inequalities strict


@dataclasses.dataclass(frozen=True)
class LaneChangeChoice:
    """The GA's answer: end point x23 [m], time T [s], cost J1 and the curve's length S [m].

    ``lam`` places v0 T within Eq. 22's band (0: at x23 - x20, 1: at W - y20 + x23 - x20).
    """

    x23_m: float
    time_s: float
    lam: float
    cost: float
    length_m: float
    control_points: FloatArray


@dataclasses.dataclass(frozen=True)
class _Terms:
    cost: FloatArray
    violation: FloatArray
    length_m: FloatArray
    worst: list[tuple[str, FloatArray]]


def _terms(
    genes: FloatArray, p1: FloatArray, situation: Situation, config: PlannerConfig
) -> _Terms:
    """J1 and the normalised constraint violations of Eq. 22-23 for a population of genes."""
    x23 = genes[:, 0]
    time_s = lane_change_time(genes, p1, situation)
    pts = lane_change_points(p1, situation.lane_width_m, x23)
    _, weights = bezier.gauss_legendre(_QUADRATURE_NODES)
    nodes = bezier.gauss_grid(_QUADRATURE_NODES)
    d1 = nodes.evaluate(pts, 1)
    length = np.hypot(d1[..., 0], d1[..., 1]) @ weights
    k_nodes = nodes.curvature(pts)
    k_max = np.max(np.abs(bezier.uniform_grid(config.constraint_samples).curvature(pts)), axis=-1)

    cost = (
        config.w11 * ((k_nodes / config.curvature_max) ** 2 @ weights)
        + config.w12 * (time_s / config.time_scale) ** 2
        + config.w13 * (length / config.length_scale) ** 2
    )
    ay = k_max * (length / time_s) ** 2
    worst = [
        ("Eq. 23 T >= Tmin", np.maximum(config.time_min - time_s, 0.0) / config.time_min),
        ("Eq. 23 T <= Tmax", np.maximum(time_s - config.time_max, 0.0) / config.time_max),
        ("Eq. 23 |a_y| <= ay_max", np.maximum(ay - config.lateral_accel_limit_mps2, 0.0)
         / config.lateral_accel_limit_mps2),
        ("Eq. 23 |K2| <= Km", np.maximum(k_max - config.curvature_max, 0.0)
         / config.curvature_max),
        ("Eq. 23 S >= Smin", np.maximum(config.length_min - length, 0.0) / config.length_min),
        ("Eq. 23 S <= Smax", np.maximum(length - config.length_max, 0.0) / config.length_max),
    ]
    violation = sum(v for _, v in worst)
    return _Terms(cost=cost, violation=violation, length_m=length, worst=worst)


def lane_change_time(genes: FloatArray, p1: FloatArray, situation: Situation) -> FloatArray:
    """T [s] of genes (x23, lam): v0 T = (x23 - x20) + lam (W - y20), Eq. 22 by construction."""
    x20, y20 = p1[3]
    travel = (genes[:, 0] - x20) + genes[:, 1] * (situation.lane_width_m - y20)
    return travel / situation.ego_speed_mps


def choose_lane_change(
    p1: FloatArray,
    situation: Situation,
    config: PlannerConfig,
    previous: LaneChangeChoice | None = None,
) -> LaneChangeChoice:
    """Run the GA of Eq. 20-23 and return the best feasible (T, x23).

    Genes: x21 + 1 m <= x23 <= x20 + Smax (x23 > x21 keeps P2 monotone in x and regular) and
    lam in (0, 1) (see the module docstring); Tmin <= T <= Tmax is a constraint. ``previous``
    seeds the population when re-planning.
    Raises :class:`InfeasiblePlanError` naming the most violated constraint if no individual
    is feasible.
    """
    x20 = float(p1[3, 0])
    x21 = float(second_control_point(p1, situation.lane_width_m)[0])
    lower = np.array([x21 + _MIN_STRAIGHT_M, _LAMBDA_MARGIN])
    upper = np.array([max(x20 + config.length_max, x21 + 2 * _MIN_STRAIGHT_M),
                      1.0 - _LAMBDA_MARGIN])

    def objective(genes: FloatArray) -> tuple[FloatArray, FloatArray]:
        terms = _terms(genes, p1, situation, config)
        return terms.cost, terms.violation

    seeds = None if previous is None else np.array([[previous.x23_m, previous.lam]])
    result = ga.minimise(
        objective, lower, upper,
        population=config.ga_population, generations=config.ga_generations,
        mutation=config.ga_mutation, seed=config.ga_seed, seeds=seeds)
    if not result.feasible:
        terms = _terms(result.genes[None, :], p1, situation, config)
        name, amount = max(terms.worst, key=lambda item: float(item[1][0]))
        time_s = float(lane_change_time(result.genes[None, :], p1, situation)[0])
        raise InfeasiblePlanError(
            name, f"no lane-change end point meets it; the best, T = {time_s:.2f} s, "
                  f"x23 = {result.genes[0]:.2f} m, violates it by {float(amount[0]):.1%}")
    terms = _terms(result.genes[None, :], p1, situation, config)
    x23, lam = (float(g) for g in result.genes)
    return LaneChangeChoice(
        x23_m=x23, time_s=float(lane_change_time(result.genes[None, :], p1, situation)[0]),
        lam=lam, cost=result.cost, length_m=float(terms.length_m[0]),
        control_points=lane_change_points(p1, situation.lane_width_m, x23))
