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

import bisect
import dataclasses
import hashlib
import itertools
import math
from collections.abc import Iterator, Sequence
from typing import Any, overload

from sumo_lc.config.scenario import Scenario, load_scenario, parse_assignment
from sumo_lc.controllers.interface import EgoModel
from sumo_lc.controllers.registry import (
    DEFAULT_CONTROLLER,
    WORLD_KEY,
    BuiltinController,
    ControllerRef,
    resolve,
)
from sumo_lc.errors import SumoLcError
from sumo_lc.kpi.outcomes import World

DEFAULT_CONTROLLERS = (DEFAULT_CONTROLLER,)
BASE_GRID_ID = "base"
SEED_KEY = "simulation.seed"
MAX_SEED = 2**31 - 1
MAX_JOBS = 1_000_000
"""Largest sweep (scenarios x grid points x controllers x seeds) one folder takes: a million
runs is about two weeks of one core at 1 s a run and a million row files. Jobs are never held
in memory all at once (:class:`JobGrid` computes them from their index), so memory does not
grow with the sweep (``benchmarks/bench_sweep_memory.py``); the limit keeps the folder, the
merged ``runs.csv`` and the report (which load every row) within reach."""


class SweepError(SumoLcError):
    """A sweep that cannot start: bad seeds, grid, scenario, controller or output folder."""


# ---------------------------------------------------------------------------------- parsing


def _position(index: int, n: int, what: str) -> int:
    """A sequence index (negative from the end) as a position in [0, n)."""
    position = index + n if index < 0 else index
    if not 0 <= position < n:
        raise IndexError(f"{what} index {index} out of range")
    return position


@dataclasses.dataclass(frozen=True, eq=False)
class SeedSet(Sequence[int]):
    """Sorted distinct seeds held as disjoint ascending ranges (``0-999999999`` is one range,
    not a billion integers): length, indexing and iteration without expanding them.

    Equal to any sequence of the same seeds in the same order (``parse_seeds('0-2') ==
    (0, 1, 2)``); ``str`` gives the compact form (``'0-2,5'``).
    """

    ranges: tuple[range, ...]
    _ends: tuple[int, ...] = dataclasses.field(init=False, repr=False, default=())
    """Cumulative lengths of the ranges (for indexing)."""

    def __post_init__(self) -> None:
        merged: list[range] = []
        for r in sorted((r for r in self.ranges if len(r)), key=lambda r: r.start):
            if r.step != 1:
                raise ValueError(f"a SeedSet holds ranges of step 1, got {r!r}")
            if merged and r.start <= merged[-1].stop:
                last = merged.pop()
                r = range(last.start, max(last.stop, r.stop))
            merged.append(r)
        object.__setattr__(self, "ranges", tuple(merged))
        object.__setattr__(self, "_ends", tuple(itertools.accumulate(len(r) for r in merged)))

    def __len__(self) -> int:
        return self._ends[-1] if self._ends else 0

    @overload
    def __getitem__(self, index: int) -> int: ...
    @overload
    def __getitem__(self, index: slice) -> tuple[int, ...]: ...
    def __getitem__(self, index: int | slice) -> int | tuple[int, ...]:
        if isinstance(index, slice):
            return tuple(self[i] for i in range(*index.indices(len(self))))
        index = _position(index, len(self), "seed")
        ends = self._ends
        k = bisect.bisect_right(ends, index)
        start_index = ends[k - 1] if k else 0
        return self.ranges[k][index - start_index]

    def __iter__(self) -> Iterator[int]:
        return itertools.chain.from_iterable(self.ranges)

    def __contains__(self, seed: object) -> bool:
        return any(seed in r for r in self.ranges)

    def __eq__(self, other: object) -> bool:
        if isinstance(other, SeedSet):
            return self.ranges == other.ranges
        if isinstance(other, Sequence) and not isinstance(other, str | bytes):
            return len(other) == len(self) and all(
                a == b for a, b in zip(self, other, strict=True))
        return NotImplemented

    def __hash__(self) -> int:
        return hash(self.ranges)

    def __str__(self) -> str:
        return ",".join(f"{r.start}-{r.stop - 1}" if len(r) > 1 else str(r.start)
                        for r in self.ranges)

    def __repr__(self) -> str:
        return f"SeedSet({str(self)!r})"


def parse_seeds(text: str) -> SeedSet:
    """Seeds from ``'0-999'``, ``'1,5,9'`` or ``'0-9,20-29'``: sorted, without duplicates,
    as a :class:`SeedSet` (ranges, never expanded)."""
    seeds: list[range] = []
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
        seeds.append(range(lo, hi + 1))
    return SeedSet(tuple(seeds))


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
        for i, value in enumerate(self.values):
            for earlier in self.values[:i]:
                if _same_value(earlier, value):
                    same = (f"{_text(value)} is given twice" if _text(earlier) == _text(value)
                            else f"{_text(earlier)} and {_text(value)} are the same value")
                    raise SweepError(
                        f"--grid {self.key}={','.join(_text(v) for v in self.values)}: "
                        f"{same}; give each value once")


def _same_value(a: Any, b: Any) -> bool:
    """Grid values that make the same scenario: equal numbers (25 and 25.0), else equal
    values of the same type (``True`` is not the number 1)."""
    numbers = (int, float)
    if isinstance(a, bool) or isinstance(b, bool):
        return type(a) is type(b) and a == b
    if isinstance(a, numbers) and isinstance(b, numbers):
        return a == b
    return type(a) is type(b) and a == b


def parse_grid_axis(text: str) -> GridAxis:
    """``'traffic.flow_lane1_vph=0,600,1200'`` -> a :class:`GridAxis`; values read as TOML."""
    key, sep, raw = text.partition("=")
    key = key.strip()
    if not sep or not key or not raw.strip():
        raise SweepError(f"--grid {text!r}: expected KEY=V1,V2,..., e.g. leader.gap=25,30,35")
    values = tuple(parse_assignment(f"{key}={v}")[1] for v in _split_values(text, raw))
    return GridAxis(key, values)


def _split_values(text: str, raw: str) -> list[str]:
    """``V1,V2,...`` split at the commas outside TOML quotes (``"a,b",c`` is two values)."""
    parts, current, quote = [], [], ""
    for ch in raw:
        if quote:
            current.append(ch)
            if ch == quote:
                quote = ""
        elif ch in "\"'":
            quote = ch
            current.append(ch)
        elif ch == ",":
            parts.append("".join(current))
            current = []
        else:
            current.append(ch)
    if quote:
        raise SweepError(f"--grid {text!r}: a quote ({quote}) is not closed")
    parts.append("".join(current))
    return parts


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


def grid_size(axes: Sequence[GridAxis]) -> int:
    """How many points the axes' cartesian product has (without making them)."""
    return math.prod(len(a.values) for a in axes)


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
        seeds: traffic seeds: a :class:`SeedSet` (as :func:`parse_seeds` gives) or any
            sequence of distinct ints.
        controllers: controllers run on the same seeds.
        grid: swept keys; their cartesian product is the grid.
        overrides: fixed ``KEY=VALUE`` overrides applied to every job (``--set``).
    """

    scenarios: tuple[str, ...]
    seeds: Sequence[int]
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
    """(0, 1, 2, 5) -> '0-2,5' (a :class:`SeedSet` without expanding it)."""
    if isinstance(seeds, SeedSet):
        return str(seeds)
    parts = []
    first = last = None
    for seed in seeds:
        if last is not None and seed == last + 1:
            last = seed
            continue
        if first is not None:
            parts.append(f"{first}-{last}" if last != first else str(first))
        first = last = seed
    if first is not None:
        parts.append(f"{first}-{last}" if last != first else str(first))
    return ",".join(parts)


@dataclasses.dataclass(frozen=True)
class GridCase:
    """A scenario at one grid point, resolved and validated."""

    scenario_name: str
    grid: GridPoint
    scenario: Scenario


@dataclasses.dataclass(frozen=True, eq=False)
class JobGrid(Sequence[Job]):
    """Every job of seeds x cases x controllers, seed-major, computed from its index: a sweep
    of a million jobs holds three short tuples, not a million :class:`Job` objects.

    Job ``i`` is seed ``i // (cases x controllers)``, then case, then controller.
    """

    seeds: Sequence[int]
    cases: tuple[GridCase, ...]
    controllers: tuple[str, ...]

    def __len__(self) -> int:
        return len(self.seeds) * len(self.cases) * len(self.controllers)

    @overload
    def __getitem__(self, index: int) -> Job: ...
    @overload
    def __getitem__(self, index: slice) -> tuple[Job, ...]: ...
    def __getitem__(self, index: int | slice) -> Job | tuple[Job, ...]:
        if isinstance(index, slice):
            return tuple(self[i] for i in range(*index.indices(len(self))))
        index = _position(index, len(self), "job")
        per_seed = len(self.cases) * len(self.controllers)
        seed_index, rest = divmod(index, per_seed)
        case_index, controller_index = divmod(rest, len(self.controllers))
        case = self.cases[case_index]
        return Job(case.scenario_name, case.grid, self.controllers[controller_index],
                   self.seeds[seed_index], case.scenario)

    def __iter__(self) -> Iterator[Job]:
        for seed in self.seeds:
            for case in self.cases:
                for controller in self.controllers:
                    yield Job(case.scenario_name, case.grid, controller, seed, case.scenario)


@dataclasses.dataclass(frozen=True)
class SweepPlan:
    """A validated sweep: its resolved grid cases and every job, seed-major.

    Jobs are ordered seed by seed (all cases and controllers of seed 0, then seed 1, ...), so
    an interrupted sweep leaves a balanced, paired sample. ``jobs`` is a :class:`JobGrid`
    (computed on demand) when made by :func:`plan_sweep`; any sequence of jobs will do.
    """

    spec: SweepSpec
    cases: tuple[GridCase, ...]
    jobs: Sequence[Job]


def same_world_partners(spec: SweepSpec, models: dict[str, EgoModel]) -> tuple[str, ...]:
    """The controllers of a sweep, with a same-world partner for ``sumo-lc2013``.

    SUMO runs ``sumo-lc2013`` only in the ``lc2013-no-sublane`` world and every other
    controller by default in ``sublane-sl2015``: on a seed they meet different traffic and do
    not pair. When a sweep has ``sumo-lc2013`` and controllers sumo_lc drives (``models``:
    their ego models, ``EgoModel.PLANT``) and does not fix ``simulation.world`` itself, each
    of those also runs as ``NAME@lc2013-no-sublane``, right after itself: the report pairs
    that one with ``sumo-lc2013`` on every seed, the plain NAME with the sublane world's.
    """
    fixed = {parse_assignment(o)[0] for o in spec.overrides} | {a.key for a in spec.grid}
    lc2013 = BuiltinController.SUMO_LC2013.value
    if lc2013 not in spec.controllers or WORLD_KEY in fixed:
        return spec.controllers
    out: list[str] = []
    for name in spec.controllers:
        out.append(name)
        if models.get(name) is EgoModel.PLANT and "@" not in name:
            partner = f"{name}@{World.LC2013.value}"
            if partner not in spec.controllers:
                out.append(partner)
    return tuple(out)


def plan_sweep(spec: SweepSpec) -> SweepPlan:
    """Validate every scenario, grid point and controller; expand into jobs.

    Raises :class:`SweepError` listing every problem at once, before anything runs.
    """
    problems: list[str] = []
    if not spec.scenarios:
        problems.append("no --scenario given")
    if not spec.seeds:
        problems.append("no seeds")
    models: dict[str, EgoModel] = {}
    for name in spec.controllers:
        try:
            # a user's controller fails here, not in a worker
            models[name] = ControllerRef.parse(name).build().ego_model
        except SumoLcError as err:
            problems.append(str(err))
    spec = dataclasses.replace(spec, controllers=same_world_partners(spec, models))
    if len(set(spec.controllers)) != len(spec.controllers):
        problems.append(f"a controller is given twice ({', '.join(spec.controllers)})")
    fixed = {parse_assignment(o)[0] for o in spec.overrides}
    for axis in spec.grid:
        if axis.key in fixed:
            problems.append(f"{axis.key} is both --set and --grid: give one")
    if len(set(spec.scenarios)) != len(spec.scenarios):
        problems.append(f"a scenario is given twice ({', '.join(spec.scenarios)})")
    n_cases = len(spec.scenarios) * grid_size(spec.grid)
    n_jobs = len(spec.seeds) * n_cases * len(spec.controllers)
    if n_jobs > MAX_JOBS:
        problems.append(
            f"{n_jobs:,} jobs ({len(spec.seeds):,} seed(s) x {n_cases:,} scenario x grid "
            f"point(s) x {len(spec.controllers)} controller(s)) is more than the {MAX_JOBS:,} "
            "a sweep folder takes: split the seeds over several sweeps")
        raise SweepError("the sweep cannot start: " + "; ".join(problems))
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
                _ = scenario.situation  # a leader that is not slower: the verdict of plan/run
            except SumoLcError as err:
                where = "" if not point.assignments else f" at grid point {point.grid_id}"
                problems.append(f"scenario {name_or_path}{where}: {err}")
                continue
            if names.setdefault(scenario.name, name_or_path) != name_or_path:
                problems.append(f"two scenarios are named '{scenario.name}' "
                                f"({names[scenario.name]}, {name_or_path})")
                continue
            for controller in spec.controllers:  # the contradictions a run would refuse
                try:
                    resolve(scenario, controller)
                except SumoLcError as err:
                    where = "" if not point.assignments else f" at grid point {point.grid_id}"
                    problems.append(f"scenario {name_or_path}{where}: {err}")
            cases.append(GridCase(scenario.name, point, scenario))
    if problems:
        unique = list(dict.fromkeys(problems))
        raise SweepError("the sweep cannot start: " + "; ".join(unique))
    frozen_cases = tuple(cases)
    return SweepPlan(spec, frozen_cases,
                     JobGrid(spec.seeds, frozen_cases, spec.controllers))
