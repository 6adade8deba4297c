"""Fixtures shared by the test folders (tests/ mirrors sumo_lc/: tests/planning, tests/sweep...).

Light on import: the fixtures that need SUMO or CasADi import them when first used, so a run
of the pure tests (planning, geometry, report...) never loads them.

* :func:`load_case`: a scenario by name or path, with ``KEY=VALUE`` overrides;
* :func:`results_dir`: the working directory moved to a temporary folder, so that the CLI's
  default ``results/...`` folders land there; returns that ``results`` folder;
* :func:`controller_cache`: one MPC solver cache for the whole session (solvers are slow to
  build and stateless between runs);
* :func:`run_case`: one co-simulation in real SUMO with that cache;
* :func:`road`: the committed network's geometry;
* :func:`sweep_cli`: ``sumo-lc sweep`` through the real entry point, without FCD files.

Ctrl-C is Python's KeyboardInterrupt here even where the suite was started with SIGINT
ignored (a background job of a non-interactive shell, ``nohup``): the signal tests send it to
this process and to the processes it starts, which inherit an ignored SIGINT but not a handler.

Hypothesis runs derandomised (profile ``deterministic``): the same examples on every machine,
so a verdict is reproducible. ``python -m pytest --hypothesis-profile=explore`` draws fresh
random examples (1000 per test that does not set its own number) to look for
counterexamples (pin each one found with ``@example``).
"""

from __future__ import annotations

import signal
from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol

import pytest
from hypothesis import settings

if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)

if TYPE_CHECKING:
    from sumo_lc.config.scenario import Scenario
    from sumo_lc.cosim.run import ControllerCache, RunResult
    from sumo_lc.cosim.sumo.network import RoadGeometry

settings.register_profile("deterministic", derandomize=True, database=None)
settings.register_profile("explore", max_examples=1000, database=None)
settings.load_profile("deterministic")

FAST_OVERRIDES = ("simulation.fcd=false",)
"""Overrides of every test sweep and run that replays nothing: no FCD files."""


class LoadCase(Protocol):
    def __call__(self, name: str | Path, *overrides: str) -> Scenario: ...


class RunCase(Protocol):
    def __call__(self, name: str | Path, *overrides: str, **kwargs: Any) -> RunResult: ...


class SweepCli(Protocol):
    def __call__(self, out: Path, *extra: str, scenario: str = ..., seeds: str = ...,
                 jobs: int = ...) -> int: ...


@pytest.fixture(scope="session", autouse=True)
def solver_cache_of_the_session(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Path]:
    """Every MPC of the session (subprocesses included) caches its solver in a fresh folder,
    not the user's ``~/.cache``, without the C compilation (15 s per setting; the same
    numbers: ``tests/control/test_solver_cache.py`` tests that path on its own)."""
    folder = tmp_path_factory.mktemp("solver_cache")
    with pytest.MonkeyPatch.context() as patch:
        patch.setenv("SUMO_LC_CACHE_DIR", str(folder))
        patch.setenv("SUMO_LC_MPC_CODEGEN", "0")
        yield folder


@pytest.fixture(scope="session")
def load_case() -> LoadCase:
    """``load_case(name_or_path, "leader.gap=35", ...)``: a validated scenario."""
    from sumo_lc.config.scenario import load_scenario

    def load(name: str | Path, *overrides: str) -> Scenario:
        return load_scenario(name, list(overrides))

    return load


@pytest.fixture
def results_dir(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """Run the test in ``tmp_path`` (the CLI writes to ``results/`` relative to the working
    directory); returns ``tmp_path / "results"`` (not created)."""
    monkeypatch.chdir(tmp_path)
    return tmp_path / "results"


@pytest.fixture(scope="session")
def controller_cache() -> ControllerCache:
    """One controller cache (MPC solvers built once) for every co-simulation of the session."""
    from sumo_lc.cosim.run import ControllerCache

    return ControllerCache()


@pytest.fixture(scope="session")
def run_case(load_case: LoadCase, controller_cache: ControllerCache) -> RunCase:
    """``run_case(name, *overrides, **run_scenario_kwargs)``: one run in real SUMO."""
    from sumo_lc.cosim.run import run_scenario

    def run(name: str | Path, *overrides: str, **kwargs: Any) -> RunResult:
        return run_scenario(load_case(name, *overrides), cache=controller_cache, **kwargs)

    return run


@pytest.fixture(scope="session")
def road() -> RoadGeometry:
    """The geometry of the committed network (``networks/two_lane.net.xml``)."""
    from sumo_lc.cosim.sumo.network import DEFAULT_NETWORK, load_road

    return load_road(DEFAULT_NETWORK)


@pytest.fixture(scope="session")
def sweep_cli() -> SweepCli:
    """``sweep_cli(out, *extra_args, scenario=, seeds=, jobs=)``: the exit code of
    ``sumo-lc sweep`` in this process, progress bar off, no FCD files."""
    from sumo_lc.cli.main import main

    def sweep(out: Path, *extra: str, scenario: str = "case2_36kmh", seeds: str = "0-3",
              jobs: int = 2) -> int:
        fast = [arg for o in FAST_OVERRIDES for arg in ("--set", o)]
        return main(["sweep", "--scenario", scenario, "--seeds", seeds, "--jobs", str(jobs),
                     "--out", str(out), "--progress", "off", *fast, *extra])

    return sweep

