"""A small real-coded genetic algorithm, vectorised over the population.

Used for the lane-change end point (Eq. 20-23). The objective is evaluated for the whole
population in one call, which is what makes re-planning inside a 20 ms period possible.
Constraints follow Deb's feasibility rules: a feasible individual beats an infeasible one, two
infeasible ones compare by total violation, two feasible ones by cost. Seeded: the same seed
gives the same result.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import numpy as np

from sumo_lc.planning.bezier import FloatArray

# objective(population (n, genes)) -> (cost (n,), violation (n,) >= 0, 0 where feasible)
Objective = Callable[[FloatArray], tuple[FloatArray, FloatArray]]


@dataclasses.dataclass(frozen=True)
class GaResult:
    """Best individual found: its genes, cost, constraint violation (0 when feasible)."""

    genes: FloatArray
    cost: float
    violation: float
    evaluations: int

    @property
    def feasible(self) -> bool:
        return self.violation == 0.0


def _rank(cost: FloatArray, violation: FloatArray) -> np.ndarray:
    """Sort order under Deb's rules (best first)."""
    return np.lexsort((cost, violation))


def minimise(
    objective: Objective,
    lower: FloatArray,
    upper: FloatArray,
    *,
    population: int,
    generations: int,
    mutation: float,
    seed: int,
    elite: int = 2,
    seeds: FloatArray | None = None,
) -> GaResult:
    """Minimise ``objective`` over the box [lower, upper] with a genetic algorithm.

    Tournament selection (size 2), blend crossover (BLX-0.5), Gaussian mutation with a step of
    ``mutation`` times each gene's range shrinking linearly to a tenth over the run, and
    ``elite`` best individuals kept unchanged. ``seeds`` are individuals placed in the initial
    population (e.g. the previous plan's genes when re-planning).
    """
    lower = np.asarray(lower, dtype=float)
    upper = np.asarray(upper, dtype=float)
    span = upper - lower
    rng = np.random.default_rng(seed)
    pop = lower + rng.random((population, lower.size)) * span
    if seeds is not None:
        seeds = np.clip(np.atleast_2d(seeds), lower, upper)[:population]
        pop[: len(seeds)] = seeds
    cost, viol = objective(pop)
    evaluations = population
    for gen in range(generations):
        order = _rank(cost, viol)
        pop, cost, viol = pop[order], cost[order], viol[order]
        n_children = population - elite
        # tournament: the lower rank index wins, because the population is sorted
        a = rng.integers(0, population, (2, n_children))
        b = rng.integers(0, population, (2, n_children))
        mothers, fathers = pop[np.minimum(a[0], a[1])], pop[np.minimum(b[0], b[1])]
        lo, hi = np.minimum(mothers, fathers), np.maximum(mothers, fathers)
        reach = 0.5 * (hi - lo)
        children = lo - reach + rng.random(mothers.shape) * (hi - lo + 2.0 * reach)
        step = mutation * span * (1.0 - 0.9 * gen / max(generations - 1, 1))
        children += rng.normal(0.0, 1.0, children.shape) * step
        children = np.clip(children, lower, upper)
        child_cost, child_viol = objective(children)
        evaluations += n_children
        pop = np.concatenate([pop[:elite], children])
        cost = np.concatenate([cost[:elite], child_cost])
        viol = np.concatenate([viol[:elite], child_viol])
    best = _rank(cost, viol)[0]
    return GaResult(
        genes=pop[best].copy(), cost=float(cost[best]), violation=float(viol[best]),
        evaluations=evaluations)
