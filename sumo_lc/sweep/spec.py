"""Batch sweeps: many co-simulations over seeds, grid points and controllers.

One *job* is one ``run_scenario`` call: a scenario, a point of the parameter grid, a controller
and a traffic seed (the override ``simulation.seed=N``). :func:`plan_sweep` expands a
:class:`SweepSpec` into jobs and validates every scenario x grid point up front;
:func:`run_sweep` runs the jobs that are not done yet on an :class:`Executor` and writes each
finished row durably to a :class:`~sumo_lc.sweep.store.SweepStore` as soon as it arrives.

Executors (both yield :class:`JobResult` in completion order):

* :class:`sumo_lc.sweep.local_executor.LocalExecutor`: worker processes on this machine, each
  running
  its jobs one after another (libsumo holds one simulation per process).
* :class:`sumo_lc.sweep.dask_executor.DaskExecutor`: the same jobs on a Dask distributed cluster.

A job that raises, or whose worker process dies, becomes a ``failed`` row with its error text;
the sweep goes on. A planner or solver failure is not a failed job: it is a row whose
``outcome`` says so (``infeasible_plan``, ``solver_failure``...).
"""

from __future__ import annotations

import dataclasses
import hashlib
import itertools
from collections.abc import Sequence
from typing import Any

from sumo_lc.config.scenario import Scenario, load_scenario, parse_assignment
from sumo_lc.controllers.registry import DEFAULT_CONTROLLER, ControllerRef
from sumo_lc.errors import SumoLcError

DEFAULT_CONTROLLERS = (DEFAULT_CONTROLLER,)
BASE_GRID_ID = "base"
SEED_KEY = "simulation.seed"
MAX_SEED = 2**31 - 1


class SweepError(SumoLcError):
    """A sweep that cannot start: bad seeds, grid, scenario, controller or output folder."""


# ---------------------------------------------------------------------------------- parsing


def parse_seeds(text: str) -> tuple[int, ...]:
    """Seeds from ``'0-999'``, ``'1,5,9'`` or ``'0-9,20-29'``: sorted, without duplicates."""
    seeds: set[int] = set()
    for part in text.replace(" ", "").split(","):
        if not part:
            raise SweepError(f"--seeds {text!r}: empty item (expected e.g. 0-999 or 1,5,9)")
        first, dash, last = part.partition("-")
        try:
            lo = int(first)
            hi = int(last) if dash else lo
        except ValueError:
            raise SweepError(
                f"--seeds {text!r}: '{part}' is not a seed or a range A-B of seeds") from None
        if lo > hi:
            raise SweepError(f"--seeds {text!r}: range '{part}' runs backwards")
        if hi > MAX_SEED:
            raise SweepError(f"--seeds {text!r}: seeds go up to {MAX_SEED}")
        seeds.update(range(lo, hi + 1))
    return tuple(sorted(seeds))


@dataclasses.dataclass(frozen=True)
class GridAxis:
    """One swept scenario key and its values, from ``--grid KEY=V1,V2,...``."""

    key: str
    values: tuple[Any, ...]

    def __post_init__(self) -> None:
        if not self.values:
            raise SweepError(f"--grid {self.key}: no values")
        if self.key == SEED_KEY:
            raise SweepError(f"--grid {SEED_KEY}: give seeds with --seeds")


def parse_grid_axis(text: str) -> GridAxis:
    """``'traffic.flow_lane1_vph=0,600,1200'`` -> a :class:`GridAxis`; values read as TOML."""
    key, sep, raw = text.partition("=")
    key = key.strip()
    if not sep or not key or not raw.strip():
        raise SweepError(f"--grid {text!r}: expected KEY=V1,V2,..., e.g. leader.gap=25,30,35")
    values = tuple(parse_assignment(f"{key}={v}")[1] for v in raw.split(","))
    return GridAxis(key, values)


@dataclasses.dataclass(frozen=True)
class GridPoint:
    """One combination of grid values: ``((key, value), ...)`` in axis order."""

    assignments: tuple[tuple[str, Any], ...] = ()

    @property
    def grid_id(self) -> str:
        """Readable, stable identity: ``'base'`` or ``'leader.gap=25;traffic.flow_lane1_vph=0'``."""
        if not self.assignments:
            return BASE_GRID_ID
        return ";".join(f"{k}={_text(v)}" for k, v in self.assignments)

    @property
    def overrides(self) -> dict[str, Any]:
        """The assignments as scenario overrides."""
        return dict(self.assignments)


def _text(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    return str(value)


def grid_points(axes: Sequence[GridAxis]) -> tuple[GridPoint, ...]:
    """The cartesian product of the axes (one empty point when there are none)."""
    keys = [a.key for a in axes]
    if len(set(keys)) != len(keys):
        raise SweepError(f"--grid: a key is given twice ({', '.join(keys)})")
    return tuple(GridPoint(tuple(zip(keys, combo, strict=True)))
                 for combo in itertools.product(*(a.values for a in axes)))


# ---------------------------------------------------------------------------------- jobs


@dataclasses.dataclass(frozen=True)
class Job:
    """One run: scenario x grid point x controller x seed.

    ``scenario`` is the resolved scenario of the grid point (seed not yet applied); it rides
    along to the worker so that workers need the network files but not the scenario files.
    """

    scenario_name: str
    grid: GridPoint
    controller: str
    seed: int
    scenario: Scenario = dataclasses.field(compare=False, repr=False)

    @property
    def job_id(self) -> str:
        """Stable identity of the job, the name of its row file."""
        key = "\x1f".join((self.scenario_name, self.grid.grid_id, self.controller, str(self.seed)))
        return hashlib.sha256(key.encode()).hexdigest()[:16]

    def key_row(self) -> dict[str, Any]:
        """The job's key columns for ``runs.csv``."""
        return {"job_id": self.job_id, "scenario": self.scenario_name,
                "grid_id": self.grid.grid_id, **self.grid.overrides,
                "controller": self.controller, "seed": self.seed}


# ---------------------------------------------------------------------------------- spec


@dataclasses.dataclass(frozen=True)
class SweepSpec:
    """What the user asked for (``sumo-lc sweep`` arguments), before validation.

    Attributes:
        scenarios: scenario names or TOML paths.
        seeds: traffic seeds.
        controllers: controllers run on the same seeds.
        grid: swept keys; their cartesian product is the grid.
        overrides: fixed ``KEY=VALUE`` overrides applied to every job (``--set``).
    """

    scenarios: tuple[str, ...]
    seeds: tuple[int, ...]
    controllers: tuple[str, ...] = DEFAULT_CONTROLLERS
    grid: tuple[GridAxis, ...] = ()
    overrides: tuple[str, ...] = ()

    def to_json(self) -> dict[str, Any]:
        """A JSON-ready description (for ``sweep.json``)."""
        return {"scenarios": list(self.scenarios), "seeds": _compress_seeds(self.seeds),
                "n_seeds": len(self.seeds), "controllers": list(self.controllers),
                "grid": {a.key: list(a.values) for a in self.grid},
                "overrides": list(self.overrides)}


def _compress_seeds(seeds: Sequence[int]) -> str:
    """(0, 1, 2, 5) -> '0-2,5'."""
    parts = []
    for _, group in itertools.groupby(enumerate(seeds), key=lambda t: t[1] - t[0]):
        run = [s for _, s in group]
        parts.append(f"{run[0]}-{run[-1]}" if len(run) > 1 else str(run[0]))
    return ",".join(parts)


@dataclasses.dataclass(frozen=True)
class GridCase:
    """A scenario at one grid point, resolved and validated."""

    scenario_name: str
    grid: GridPoint
    scenario: Scenario


@dataclasses.dataclass(frozen=True)
class SweepPlan:
    """A validated sweep: its resolved grid cases and every job, seed-major.

    Jobs are ordered seed by seed (all cases and controllers of seed 0, then seed 1, ...), so
    an interrupted sweep leaves a balanced, paired sample.
    """

    spec: SweepSpec
    cases: tuple[GridCase, ...]
    jobs: tuple[Job, ...]


def plan_sweep(spec: SweepSpec) -> SweepPlan:
    """Validate every scenario, grid point and controller; expand into jobs.

    Raises :class:`SweepError` listing every problem at once, before anything runs.
    """
    problems: list[str] = []
    if not spec.scenarios:
        problems.append("no --scenario given")
    if not spec.seeds:
        problems.append("no seeds")
    for name in spec.controllers:
        try:
            ControllerRef.parse(name).build()  # a user's controller fails here, not in a worker
        except SumoLcError as err:
            problems.append(str(err))
    if len(set(spec.controllers)) != len(spec.controllers):
        problems.append(f"a controller is given twice ({', '.join(spec.controllers)})")
    points = grid_points(spec.grid)
    cases: list[GridCase] = []
    names: dict[str, str] = {}
    for name_or_path in spec.scenarios:
        for point in points:
            try:
                base = load_scenario(name_or_path, list(spec.overrides))
                scenario = base.with_overrides(point.overrides) if point.assignments else base
                if spec.seeds:
                    scenario.with_overrides({SEED_KEY: spec.seeds[-1]})
            except SumoLcError as err:
                where = "" if not point.assignments else f" at grid point {point.grid_id}"
                problems.append(f"scenario {name_or_path}{where}: {err}")
                continue
            if names.setdefault(scenario.name, name_or_path) != name_or_path:
                problems.append(f"two scenarios are named '{scenario.name}' "
                                f"({names[scenario.name]}, {name_or_path})")
                continue
            cases.append(GridCase(scenario.name, point, scenario))
    if problems:
        unique = list(dict.fromkeys(problems))
        raise SweepError("the sweep cannot start: " + "; ".join(unique))
    jobs = tuple(Job(case.scenario_name, case.grid, controller, seed, case.scenario)
                 for seed in spec.seeds for case in cases for controller in spec.controllers)
    return SweepPlan(spec, tuple(cases), jobs)
