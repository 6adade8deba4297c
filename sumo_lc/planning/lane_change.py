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

Re-planning (``sumo_lc.planning.replan``) uses the same GA for the lane-change curve from a
state (:func:`choose_state_lane_change`) and starts it warm from an answer it has
(:class:`WarmStart`).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable

import numpy as np

from sumo_lc.errors import InfeasiblePlanError
from sumo_lc.planning import bezier, ga
from sumo_lc.planning.bezier import FloatArray
from sumo_lc.planning.config import PlannerConfig
from sumo_lc.planning.path import (
    MIN_STATE_STEP_M,
    SafetyCircle,
    Situation,
    StateCurves,
    lane_change_from_state,
    lane_change_points,
    second_control_point,
    straight_end_x23,
)

_QUADRATURE_NODES = 16
_MIN_STRAIGHT_M = 1.0  # keeps P21 != P22 (|P2'| > 0 everywhere)
_LAMBDA_MARGIN = 1e-3  # keeps Eq. 22's inequalities strict
_LOWER_BOUNDS = ("Eq. 23 T >= Tmin", "Eq. 23 S >= Smin")
WARM_GENERATIONS_FRACTION = 0.1
"""Share of ``planner.ga_generations`` a warm-started GA runs (at least one generation)."""
WARM_WINDOW = 0.1
"""Half-width of a warm GA's x23 range, as a share of the seed's x23 - x20."""
_SCREEN_SEEDS = 20  # screened end points whose J1 picks a seed when there is no warm start
_SCREEN_LAMBDAS = (_LAMBDA_MARGIN, 0.1, 0.5, 0.9)
_NEWTON_STEPS = 3
_REACH_SAMPLES = 151  # end points screened before the GA (geometric: 5 % apart)
END_CURVATURE_MAX_1PM = 1e-3
"""Largest |K(1)| of a lane-change curve from a state [1/m]. Eq. 25 ends P2 straight (K = 0);
the curve from a state ends with K(1) = (8/3) (y21 - Y) / (x23 - x21)^2, and the reference goes
straight on after it, so K(1) is a step in curvature: at most 0.4 m/s^2 of a_y at 20 m/s."""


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

    def shifted(self, dx_m: float) -> LaneChangeChoice:
        """The same choice in a frame whose origin lies ``dx_m`` further along x."""
        points = self.control_points.copy()
        points[..., 0] -= dx_m
        return dataclasses.replace(self, x23_m=self.x23_m - dx_m, control_points=points)


@dataclasses.dataclass(frozen=True)
class WarmStart:
    """How a re-plan starts the GA: near genes (x23 [m], lam) it already has, the previous
    choice moved into the new frame or the best end point the screening found.

    The population is drawn within ``window`` times the seed's x23 - x20 of its x23 (lam over
    its whole range) and runs ``generations`` (:meth:`near`: a share
    :data:`WARM_GENERATIONS_FRACTION` of ``planner.ga_generations``, window
    :data:`WARM_WINDOW`); if nothing there is feasible, the GA runs again cold (the whole
    box, ``planner.ga_generations``, the seed among the population).
    """

    genes: FloatArray
    generations: int
    window: float

    @classmethod
    def near(cls, x23_m: float, lam: float, config: PlannerConfig) -> WarmStart:
        return cls(np.array([x23_m, lam]),
                   max(1, round(WARM_GENERATIONS_FRACTION * config.ga_generations)), WARM_WINDOW)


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
    return _curve_terms(pts, time_s, config)


def _curve_terms(
    pts: FloatArray, time_s: FloatArray, config: PlannerConfig, lower_bounds: bool = True
) -> _Terms:
    """J1 and the normalised violations of Eq. 23 for curves ``pts`` taking times ``time_s``
    (without Tmin and Smin unless ``lower_bounds``)."""
    _, weights = bezier.gauss_legendre(_QUADRATURE_NODES)
    nodes = bezier.gauss_grid(_QUADRATURE_NODES)
    grid = bezier.uniform_grid(config.constraint_samples)
    # ParameterGrid.evaluate and .curvature, with each hodograph and P' on the nodes once
    h1, h2 = bezier.hodograph(pts, 1), bezier.hodograph(pts, 2)
    d1 = np.matmul(nodes.bases[1], h1)
    length = np.hypot(d1[..., 0], d1[..., 1]) @ weights
    k_nodes = _curvature(d1, np.matmul(nodes.bases[2], h2))
    k_max = np.max(np.abs(_curvature(np.matmul(grid.bases[1], h1),
                                     np.matmul(grid.bases[2], h2))), axis=-1)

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
    if not lower_bounds:
        worst = [item for item in worst if item[0] not in _LOWER_BOUNDS]
    violation = np.sum([v for _, v in worst], axis=0)
    return _Terms(cost=cost, violation=violation, length_m=length, worst=worst)


def clearance_m(points: FloatArray, centre: FloatArray, grid: bezier.ParameterGrid) -> FloatArray:
    """Least distance of each XY curve ``points`` (n, 4, 2) from ``centre`` [m]: the nearest
    sample of ``grid``, refined by Newton steps on (P(t) - C) . P'(t) = 0 (a coarse grid alone
    can overstate it by far: samples 2 m apart pass a point at 0.5 m seeming 1.1 m away)."""
    d2 = np.sum((grid.evaluate(points) - centre) ** 2, axis=-1)
    t = grid.t[np.argmin(d2, axis=-1)]
    h1, h2 = bezier.hodograph(points, 1), bezier.hodograph(points, 2)
    for _ in range(_NEWTON_STEPS):
        offset = np.einsum("nk,nkd->nd", bezier.bernstein(t, 3), points) - centre
        d1 = np.einsum("nk,nkd->nd", bezier.bernstein(t, 2), h1)
        slope = np.sum(d1 * d1, axis=-1) + np.sum(
            offset * np.einsum("nk,nkd->nd", bezier.bernstein(t, 1), h2), axis=-1)
        step = np.sum(offset * d1, axis=-1) / np.where(slope > 0.0, slope, np.inf)
        t = np.clip(t - step, 0.0, 1.0)
    offset = np.einsum("nk,nkd->nd", bezier.bernstein(t, 3), points) - centre
    return np.sqrt(np.minimum(d2.min(axis=-1), np.sum(offset**2, axis=-1)))


def _curvature(d1: FloatArray, d2: FloatArray) -> FloatArray:
    """Eq. 10 from P' and P'' on a grid, as :meth:`bezier.ParameterGrid.curvature`."""
    cross = d1[..., 0] * d2[..., 1] - d2[..., 0] * d1[..., 1]
    return cross / (d1[..., 0] ** 2 + d1[..., 1] ** 2) ** 1.5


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
    warm: WarmStart | None = None,
    x23_max_m: float = math.inf,
) -> LaneChangeChoice:
    """Run the GA of Eq. 20-23 and return the best feasible (T, x23).

    Genes: x21 + 1 m <= x23 <= min(x20 + Smax, ``x23_max_m``) (x23 > x21 keeps P2 monotone in x
    and regular; a re-plan ends no later than the plan it continues) and
    lam in (0, 1) (see the module docstring); Tmin <= T <= Tmax is a constraint. ``previous``
    (in this plan's frame) seeds the population when re-planning; ``warm`` instead starts a
    short GA near its choice (:class:`WarmStart`).
    Raises :class:`InfeasiblePlanError` naming the most violated constraint if no individual
    is feasible.
    """
    x20 = float(p1[3, 0])
    x21 = float(second_control_point(p1, situation.lane_width_m)[0])
    lower = np.array([x21 + _MIN_STRAIGHT_M, _LAMBDA_MARGIN])
    upper = np.array([min(max(x20 + config.length_max, x21 + 2 * _MIN_STRAIGHT_M), x23_max_m),
                      1.0 - _LAMBDA_MARGIN])
    if upper[0] <= lower[0]:
        raise InfeasiblePlanError(
            "end no later than the plan it continues",
            f"x23 <= {x23_max_m:.2f} m leaves no end point after x21 + {_MIN_STRAIGHT_M:g} = "
            f"{lower[0]:.2f} m")
    return _run_ga(
        lambda genes: _terms(genes, p1, situation, config),
        lambda genes: lane_change_time(genes, p1, situation),
        lambda x23: lane_change_points(p1, situation.lane_width_m, x23),
        lower, upper, x20, config, previous, warm)


def _run_ga(
    terms_of: Callable[[FloatArray], _Terms],
    time_of: Callable[[FloatArray], FloatArray],
    points_of: Callable[[float], FloatArray],
    lower: FloatArray,
    upper: FloatArray,
    x20: float,
    config: PlannerConfig,
    previous: LaneChangeChoice | None,
    warm: WarmStart | None,
) -> LaneChangeChoice:
    """The GA over genes (x23, lam) with Deb's rules on ``terms_of``; raises if infeasible."""

    def objective(genes: FloatArray) -> tuple[FloatArray, FloatArray]:
        terms = terms_of(genes)
        return terms.cost, terms.violation

    def run(lo: FloatArray, hi: FloatArray, generations: int,
            seed: FloatArray | None) -> ga.GaResult:
        return ga.minimise(
            objective, lo, hi, population=config.ga_population, generations=generations,
            mutation=config.ga_mutation, seed=config.ga_seed,
            seeds=None if seed is None else seed[None, :])

    result = None
    seed = None if previous is None else np.array([previous.x23_m, previous.lam])
    if warm is not None:
        x23 = min(max(float(warm.genes[0]), lower[0]), upper[0])
        reach = warm.window * (x23 - x20)
        lo = np.array([max(lower[0], x23 - reach), lower[1]])
        hi = np.array([min(upper[0], x23 + reach), upper[1]])
        seed = warm.genes
        result = run(lo, hi, warm.generations, seed)
    if result is None or not result.feasible:
        result = run(lower, upper, config.ga_generations, seed)
    if not result.feasible:
        terms = terms_of(result.genes[None, :])
        name, amount = max(terms.worst, key=lambda item: float(item[1][0]))
        time_s = float(time_of(result.genes[None, :])[0])
        raise InfeasiblePlanError(
            name, f"no lane-change end point meets it; the best, T = {time_s:.2f} s, "
                  f"x23 = {result.genes[0]:.2f} m, violates it by {float(amount[0]):.1%}")
    terms = terms_of(result.genes[None, :])
    x23, lam = (float(g) for g in result.genes)
    return LaneChangeChoice(
        x23_m=x23, time_s=float(time_of(result.genes[None, :])[0]),
        lam=lam, cost=result.cost, length_m=float(terms.length_m[0]),
        control_points=points_of(x23))


def state_lane_change_time(
    genes: FloatArray, p20: FloatArray, target_y_m: float, speed_mps: float
) -> FloatArray:
    """T [s] of genes (x23, lam) from a state: v0 T = (x23 - x20) + lam |Y - y20| (Eq. 22)."""
    travel = (genes[:, 0] - p20[0]) + genes[:, 1] * abs(target_y_m - p20[1])
    return travel / speed_mps


def choose_state_lane_change(
    p20: FloatArray,
    heading_rad: float,
    curvature_1pm: float,
    target_y_m: float,
    speed_mps: float,
    config: PlannerConfig,
    previous: LaneChangeChoice | None = None,
    warm: WarmStart | None = None,
    circle: SafetyCircle | None = None,
    x23_max_m: float = math.inf,
) -> LaneChangeChoice:
    """The GA of Eq. 20-23 for the lane-change curve from a state (``lane_change_from_state``).

    The same genes, cost J1 and constraints as :func:`choose_lane_change`, with W - y20 of
    Eq. 22 read as |Y - y20|, but without Tmin and Smin: they bound a whole lane change, and
    the curve from a state finishes or reverses one under way, with anything down to nothing
    left (|a_y| and |K| still bound how abrupt it is). Three more constraints, on the path
    alone, each a normalised violation: the curve starts with the state's curvature (the
    shortfall over Km), ends with |K(1)| <= :data:`END_CURVATURE_MAX_1PM`, and, given a
    ``circle``, stays outside it (Eq. 15's clearance, on the constraint grid).
    Genes: lam, and x23 from x20 + 0.2 m (the shortest L2 plus the shortest x23 - x21) to
    min(x20 + Smax, ``x23_max_m``) (a re-plan ends no later than the plan it continues),
    narrowed before the GA to where end points meet the three path constraints, screened at
    151 distances 5 % apart, at the seeds' and at the one whose curve ends straight
    (:func:`~sumo_lc.planning.path.straight_end_x23`: often a narrow window the grid misses).
    The GA then starts warm from the feasible individual of least J1 among up to 20 of the
    screened end points, the seeds among them, each with lam = 0.001, 0.1, 0.5, 0.9, and
    ``warm``'s own seed: the screening does the cold GA's job of finding the feasible region in
    a tenth of the evaluations, and keeps a chain of re-plans from clinging to an end point a
    fresh look would not choose. Where none is feasible the GA runs only from ``warm`` (a
    re-plan has to fit the control period; the caller falls back to P1 + P2 or keeps its
    plan). Raises :class:`InfeasiblePlanError` as :func:`choose_lane_change` does, and before
    the GA, naming the path constraint least violated, when no screened end point meets them.
    """
    x20 = float(p20[0])
    lower = np.array([x20 + 2.0 * MIN_STATE_STEP_M, _LAMBDA_MARGIN])
    upper = np.array([min(x20 + config.length_max, x23_max_m), 1.0 - _LAMBDA_MARGIN])
    if upper[0] <= lower[0]:
        raise InfeasiblePlanError(
            "end no later than the plan it continues",
            f"x23 <= {x23_max_m:.2f} m leaves no end point after x20 + "
            f"{2.0 * MIN_STATE_STEP_M:g} = {lower[0]:.2f} m")

    def curves(x23: FloatArray) -> StateCurves:
        return lane_change_from_state(p20, heading_rad, curvature_1pm, target_y_m, x23)

    def path_violations(found: StateCurves) -> list[tuple[str, FloatArray]]:
        out = [
            ("start curvature k0 within the curve's reach",
             found.curvature_gap_1pm / config.curvature_max),
            (f"Eq. 25 straight end |K(1)| <= {END_CURVATURE_MAX_1PM:g} 1/m",
             np.maximum(np.abs(found.end_curvature_1pm) - END_CURVATURE_MAX_1PM, 0.0)
             / END_CURVATURE_MAX_1PM)]
        if circle is not None:
            clearance = clearance_m(found.points, circle.centre,
                                    bezier.uniform_grid(config.constraint_samples))
            out.append(("Eq. 15 outside the safety circle",
                        np.maximum(circle.radius_m - clearance, 0.0) / circle.radius_m))
        return out

    grid = x20 + np.geomspace(lower[0] - x20, upper[0] - x20, _REACH_SAMPLES)
    seeds = np.clip([x for x in (None if previous is None else previous.x23_m,
                                 None if warm is None else float(warm.genes[0]),
                                 straight_end_x23(p20, heading_rad, curvature_1pm, target_y_m))
                     if x is not None], lower[0], upper[0])
    grid = np.unique(np.concatenate([grid, seeds]))
    screened = path_violations(curves(grid))
    total = np.sum([v for _, v in screened], axis=0)
    meets = np.nonzero(total == 0.0)[0]
    if meets.size == 0:
        # the start curvature first: without it no other condition matters
        reaching = screened[0][1] == 0.0
        if reaching.any():
            best = int(np.argmin(np.where(reaching, total, np.inf)))
            name, amount = max(((n, float(v[best])) for n, v in screened),
                               key=lambda item: item[1])
        else:
            best = int(np.argmin(screened[0][1]))
            name, amount = screened[0][0], float(screened[0][1][best])
        raise InfeasiblePlanError(
            name, f"no end point x23 in ({lower[0]:.1f}, {upper[0]:.1f}) m gives a curve to y = "
                  f"{target_y_m:.2f} m from the state (heading {heading_rad:.4f} rad, "
                  f"curvature {curvature_1pm:.5f} 1/m) that meets it; the best, x23 = "
                  f"{grid[best]:.1f} m, violates it by {amount:.1%}")
    lower[0] = grid[max(meets[0] - 1, 0)]
    upper[0] = grid[min(meets[-1] + 1, grid.size - 1)]

    def terms_of(genes: FloatArray) -> _Terms:
        found = curves(genes[:, 0])
        terms = _curve_terms(
            found.points, state_lane_change_time(genes, p20, target_y_m, speed_mps), config,
            lower_bounds=False)
        extra = path_violations(found)
        return dataclasses.replace(
            terms, violation=terms.violation + sum(v for _, v in extra),
            worst=[*terms.worst, *extra])

    # start near the individual of least J1 among screened ones and the warm start's seed
    spread = meets[np.linspace(0, meets.size - 1, min(meets.size, _SCREEN_SEEDS))
                   .round().astype(int)]
    picked = np.union1d(grid[spread], np.intersect1d(grid[meets], seeds))
    genes = np.array([(x23, lam) for lam in _SCREEN_LAMBDAS for x23 in picked]
                     + ([] if warm is None else [tuple(warm.genes)]))
    terms = terms_of(genes)
    feasible = terms.violation == 0.0
    if feasible.any():
        best = int(np.argmin(np.where(feasible, terms.cost, np.inf)))
        warm = WarmStart.near(float(genes[best, 0]), float(genes[best, 1]), config)
    elif warm is None:
        best = int(np.argmin(terms.violation))
        name, amounts = max(terms.worst, key=lambda item: float(item[1][best]))
        raise InfeasiblePlanError(
            name, f"no lane-change end point meets it; the best of {genes.shape[0]} "
                  f"screened, x23 = {genes[best, 0]:.2f} m with lam = {genes[best, 1]:.1f}, "
                  f"violates it by {float(amounts[best]):.1%}")

    return _run_ga(
        terms_of, lambda genes: state_lane_change_time(genes, p20, target_y_m, speed_mps),
        lambda x23: curves(np.array([x23])).points[0],
        lower, upper, x20, config, previous, warm)
