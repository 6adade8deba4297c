"""Naming a controller: a built-in name, ``module:Class``, or an installed entry point.

``--controller`` (in ``run`` and ``sweep``) takes one of:

* a built-in name (:class:`BuiltinController`): ``bezier-variable``, ``bezier-constant``,
  ``quintic``, ``sumo-lc2013``, ``sumo-sl2015``;
* ``package.module:ClassName``: a class importable from ``sys.path`` or the current folder
  that implements
  :class:`~sumo_lc.controllers.interface.Controller`;
* the name of an entry point in the group ``sumo_lc.controllers`` of an installed package
  (``[project.entry-points."sumo_lc.controllers"] my-planner = "mypkg.planner:MyPlanner"``).

Any of these may end in ``@WORLD``, a traffic world of
:class:`~sumo_lc.kpi.outcomes.World` (``bezier-variable@lc2013-no-sublane``): the controller then
runs in that world (``simulation.world``), and reports carry the whole name, so that a sweep
can pair it with the controllers of that world (``sumo-lc2013``'s).

Parsing a name imports nothing; :meth:`ControllerRef.build` imports and instantiates it.
"""

from __future__ import annotations

import dataclasses
import enum
import importlib
import importlib.metadata
import os
import re
import sys
from collections.abc import Iterable
from typing import TYPE_CHECKING, cast

from sumo_lc.controllers.interface import (
    Action,
    Controller,
    ControllerSummary,
    EgoModel,
    Observation,
    RunSetup,
)
from sumo_lc.controllers.sumo_models import ONLY_WORLD, traffic_world
from sumo_lc.errors import ScenarioError, SumoLcError
from sumo_lc.kpi.outcomes import World
from sumo_lc.vehicle.mismatch import NOMINAL

if TYPE_CHECKING:
    from sumo_lc.config.scenario import Scenario

ENTRY_POINT_GROUP = "sumo_lc.controllers"
_PATH = re.compile(r"^[A-Za-z_][\w.]*:[A-Za-z_][\w.]*$")


class ControllerError(SumoLcError):
    """A controller name that names nothing usable."""


class BuiltinController(enum.Enum):
    """The controllers that come with sumo_lc (values: their ``--controller`` names)."""

    BEZIER_VARIABLE = "bezier-variable"
    BEZIER_CONSTANT = "bezier-constant"
    QUINTIC = "quintic"
    SUMO_LC2013 = "sumo-lc2013"
    SUMO_SL2015 = "sumo-sl2015"


_BUILTIN_CLASSES = {
    BuiltinController.BEZIER_VARIABLE: "sumo_lc.controllers.bezier:BezierVariable",
    BuiltinController.BEZIER_CONSTANT: "sumo_lc.controllers.bezier:BezierConstant",
    BuiltinController.QUINTIC: "sumo_lc.controllers.quintic:QuinticLaneChange",
    BuiltinController.SUMO_LC2013: "sumo_lc.controllers.sumo_models:SumoLc2013",
    BuiltinController.SUMO_SL2015: "sumo_lc.controllers.sumo_models:SumoSl2015",
}
BUILTIN_NAMES = tuple(b.value for b in BuiltinController)
DEFAULT_CONTROLLER = BuiltinController.BEZIER_VARIABLE.value


@dataclasses.dataclass(frozen=True, order=True)
class ControllerRef:
    """A controller as named on the command line or in a sweep (``name``), not yet loaded."""

    name: str

    @classmethod
    def parse(cls, text: str) -> ControllerRef:
        """Check the form of a controller name; raise :class:`ControllerError` if it is none
        of the three (the error lists the built-in names)."""
        name = text.strip()
        base, at, world = name.rpartition("@") if "@" in name else (name, "", "")
        if at and world not in {w.value for w in World}:
            raise ControllerError(
                f"controller '{text}': '@{world}' is no traffic world: one of "
                f"{', '.join(w.value for w in World)}")
        if base in BUILTIN_NAMES or _PATH.match(base) or base in _entry_points():
            return cls(name)
        raise ControllerError(
            f"unknown controller '{text}': one of {', '.join(BUILTIN_NAMES)}, "
            f"a class as package.module:ClassName, or an entry point of the group "
            f"'{ENTRY_POINT_GROUP}'")

    @property
    def base(self) -> str:
        """The controller without its ``@WORLD``."""
        return self.name.rpartition("@")[0] if "@" in self.name else self.name

    @property
    def world(self) -> str | None:
        """The traffic world the name asks for (``@WORLD``), or None."""
        return self.name.rpartition("@")[2] if "@" in self.name else None

    @property
    def builtin(self) -> BuiltinController | None:
        """The built-in controller of this name, if it is one."""
        try:
            return BuiltinController(self.base)
        except ValueError:
            return None

    @property
    def target(self) -> str:
        """``module:attribute`` to import."""
        builtin = self.builtin
        if builtin is not None:
            return _BUILTIN_CLASSES[builtin]
        if _PATH.match(self.base):
            return self.base
        return _entry_points()[self.base]

    def load(self) -> type:
        """The controller class; :class:`ControllerError` naming what is wrong."""
        module_name, _, attr = self.target.partition(":")
        try:
            module = _import_here_or_on_path(module_name)
        except ImportError as err:
            raise ControllerError(f"controller '{self.name}': cannot import module "
                                  f"'{module_name}': {err}") from None
        except (Exception, SystemExit) as err:  # a user's module that fails as it imports
            raise ControllerError(f"controller '{self.name}': importing module "
                                  f"'{module_name}' raised {_what(err)}") from None
        obj: object = module
        for part in attr.split("."):
            if not hasattr(obj, part):
                raise ControllerError(
                    f"controller '{self.name}': module '{module_name}' has no '{attr}'")
            obj = getattr(obj, part)
        if not isinstance(obj, type):
            raise ControllerError(f"controller '{self.name}': '{attr}' is not a class")
        return obj

    def build(self) -> Controller:
        """An instance of the controller class (built without arguments), checked against
        the :class:`~sumo_lc.controllers.interface.Controller` protocol."""
        cls = self.load()
        try:
            controller = cls()
        except (Exception, SystemExit) as err:  # a user's class: say which one failed and why
            raise ControllerError(f"controller '{self.name}': {cls.__name__}() failed: "
                                  f"{_what(err)}") from None
        missing = [m for m in ("reset", "step", "summary") if not callable(
            getattr(controller, m, None))]
        if missing:
            raise ControllerError(f"controller '{self.name}': {cls.__name__} lacks "
                                  f"{', '.join(missing)}() (see sumo_lc.controllers.interface)")
        if not isinstance(getattr(controller, "ego_model", None), EgoModel):
            raise ControllerError(f"controller '{self.name}': {cls.__name__}.ego_model must be "
                                  f"an EgoModel (EgoModel.PLANT for a planner)")
        if self.builtin is not None:
            return controller
        # the guard holds the user's ego_model per instance, the protocol's is a class's
        return cast(Controller, GuardedController(self.name, controller))

    def __str__(self) -> str:
        return self.name


_VELOCITY_MODE = {BuiltinController.BEZIER_VARIABLE: "variable",
                  BuiltinController.BEZIER_CONSTANT: "constant"}
CONTROLLER_KEY = "simulation.controller"
WORLD_KEY = "simulation.world"
VELOCITY_MODE_KEY = "planner.velocity_mode"
REPLAN_KEY = "planner.replan_period"
COMPENSATION_KEY = "controller.latency_compensation"
LATENCY_KEY = "perception.latency_steps"
FILTER_KEY = "controller.state_filter"
FRICTION_KEY = "controller.friction_source"
DISTURBANCE_KEY = "controller.disturbance_time_constant"


def resolve(scenario: Scenario, requested: str | ControllerRef | None) -> tuple[
        ControllerRef, Scenario]:
    """The controller of a run and the scenario that says so: ``requested`` (``--controller``)
    or the scenario's ``simulation.controller``; the returned scenario records it (and, for
    the Bezier controllers, the speed mode they plan with), so that its written file repeats
    the run. A controller asked for that contradicts a key the scenario gives (its own
    ``simulation.controller``, or ``planner.velocity_mode`` against ``bezier-variable`` /
    ``bezier-constant``, or a positive ``planner.replan_period`` given on the command line for a
    built-in that does not re-plan; one from the scenario's file is the closed loop of the
    Bezier controllers, the baselines compared with them run as they are) is a
    :class:`ControllerError` naming both; turning the MPC's latency
    compensation off where there is no latency (no effect) a :class:`ScenarioError`."""
    given = scenario.given
    if (COMPENSATION_KEY in given and not scenario.controller.latency_compensation
            and scenario.perception.latency_steps == 0):
        raise ScenarioError(
            f"{COMPENSATION_KEY} = false has no effect with {LATENCY_KEY} = 0 (scenario "
            f"{scenario.name}: no latency to compensate): expected {LATENCY_KEY} > 0, or drop "
            "the key")
    _refuse_unused_tracking_keys(scenario)
    if requested is None:
        ref = ControllerRef.parse(scenario.simulation.controller)
    else:
        ref = requested if isinstance(requested, ControllerRef) else ControllerRef.parse(
            requested)
        if CONTROLLER_KEY in given and scenario.simulation.controller != ref.name:
            raise ControllerError(
                f"--controller {ref.name} contradicts {CONTROLLER_KEY} = "
                f"'{scenario.simulation.controller}' of scenario {scenario.name}: give one")
    overrides: dict[str, str] = {CONTROLLER_KEY: ref.name}
    if ref.world is not None:
        if WORLD_KEY in given and scenario.simulation.world != ref.world:
            raise ControllerError(
                f"--controller {ref.name} contradicts {WORLD_KEY} = "
                f"'{scenario.simulation.world}' of scenario {scenario.name}: give one")
        overrides[WORLD_KEY] = ref.world
    own_model = _SUMO_DRIVEN.get(ref.builtin) if ref.builtin else None
    world = ref.world or scenario.simulation.world
    if own_model is not None and traffic_world(world, own_model) is None:
        raise ControllerError(
            f"{WORLD_KEY} = '{world}' cannot host the controller {ref.name}: SUMO runs its "
            f"{own_model.value} ego only in {ONLY_WORLD[own_model].value} (LC2013 is refused "
            "under the sublane model, SL2015 is one): give that world, or auto")
    mode = _VELOCITY_MODE.get(ref.builtin) if ref.builtin else None
    if ref.builtin in _SUMO_DRIVEN:
        unused = scenario.non_default(("plant", "perception")) + [
            key for key in scenario.non_default(("controller", "ego"))
            if key in _PLANNED_EGO_ONLY]
        if unused:
            raise ControllerError(
                f"{unused[0]} has no effect on the controller {ref.name} (SUMO's own models "
                "drive the ego: no plant, sensors or MPC): drop the key or choose a controller "
                "sumo_lc drives")
    if (ref.builtin is not None and mode is None and scenario.planner.replan_period > 0
            and REPLAN_KEY in scenario.overridden):
        # a scenario file's closed loop is the Bezier controllers'; the baselines compared
        # with them on it run as they are, asked for one on the command line they refuse it
        raise ControllerError(
            f"{REPLAN_KEY} = {scenario.planner.replan_period!r} s has no effect on the "
            f"controller {ref.name} (only bezier-variable and bezier-constant re-plan): drop "
            "the key or choose a Bezier controller")
    if mode is not None:
        if VELOCITY_MODE_KEY in given and scenario.planner.velocity_mode != mode:
            raise ControllerError(
                f"{VELOCITY_MODE_KEY} = '{scenario.planner.velocity_mode}' contradicts the "
                f"controller {ref.name} (which plans with {mode} speed): use bezier-"
                f"{scenario.planner.velocity_mode}, or drop the key")
        overrides[VELOCITY_MODE_KEY] = mode
    resolved = scenario.with_overrides(overrides)
    return ref, dataclasses.replace(resolved, given=given, overridden=scenario.overridden)


_PLANNED_EGO_ONLY = frozenset({
    "controller.offset_free", "controller.disturbance_time_constant",
    "controller.friction_source", "controller.state_filter", "ego.desired_speed"})
"""Keys of the MPC's estimators and of the planned ego's speed after its change: SUMO's own
models read none of them (with the plant and sensors, refused for those controllers)."""

_SUMO_DRIVEN = {BuiltinController.SUMO_LC2013: EgoModel.SUMO_LC2013,
                BuiltinController.SUMO_SL2015: EgoModel.SUMO_SL2015}


def _what(err: BaseException) -> str:
    if isinstance(err, SystemExit):
        return f"SystemExit (sys.exit({err.code!r}))"
    if isinstance(err, RecursionError):
        return "RecursionError (infinite recursion)"
    text = " ".join(str(err).split())
    return f"{type(err).__name__}: {text[:200]}" if text else type(err).__name__


class GuardedController:
    """A user's controller as the run loop sees it: what it raises (``sys.exit`` and
    infinite recursion included) or returns of the wrong type becomes one
    :class:`ControllerError` naming the controller and the call, not a traceback or a silent
    exit (the sweep records such runs as failed rows)."""

    def __init__(self, name: str, inner: Controller) -> None:
        self.name = name
        self.inner = inner
        self.ego_model = inner.ego_model

    def __getattr__(self, attribute: str) -> object:
        return getattr(self.inner, attribute)

    def _call(self, method: str, *args: object) -> object:
        try:
            return getattr(self.inner, method)(*args)
        except (Exception, SystemExit) as err:
            raise ControllerError(f"controller '{self.name}': {method}() raised "
                                  f"{_what(err)}") from None

    def reset(self, setup: RunSetup) -> None:
        self._call("reset", setup)

    def step(self, observation: Observation) -> Action:
        action = self._call("step", observation)
        if not isinstance(action, Action):
            raise ControllerError(
                f"controller '{self.name}': step() returned {type(action).__name__} "
                f"({action!r:.40}), expected an Action (Action.track(...), Action.watch(), "
                "...: see sumo_lc.controllers.interface)")
        return action

    def summary(self) -> ControllerSummary:
        summary = self._call("summary")
        if not isinstance(summary, ControllerSummary):
            raise ControllerError(
                f"controller '{self.name}': summary() returned {type(summary).__name__}, "
                "expected a ControllerSummary (see sumo_lc.controllers.interface)")
        return summary


def _import_here_or_on_path(module_name: str) -> object:
    """Import ``module_name`` from ``sys.path`` or, failing that, from the current folder.

    ``python -m`` puts the current folder first on ``sys.path``, the ``sumo-lc`` console script
    does not: a user's ``mypkg/planner.py`` in the folder they run ``sumo-lc`` from would not
    import. When its top-level package is not found on ``sys.path`` but is in the current
    folder, the folder is appended to ``sys.path`` (for the rest of the process, so that the
    package's own later imports work; sweep workers start in the same folder and do the same).
    """
    try:
        return importlib.import_module(module_name)
    except ModuleNotFoundError as err:
        top = module_name.partition(".")[0]
        here = os.getcwd()
        if err.name != top or here in sys.path or not (
                os.path.isdir(os.path.join(here, top))
                or os.path.isfile(os.path.join(here, f"{top}.py"))):
            raise
        sys.path.append(here)
        importlib.invalidate_caches()
        return importlib.import_module(module_name)


def _refuse_unused_tracking_keys(scenario: Scenario) -> None:
    """A :class:`ScenarioError` for an MPC key given a value that has no effect:
    ``controller.state_filter = false`` without sensor noise, ``controller.friction_source =
    "road"`` on the nominal road (``plant.friction = -1``), ``controller.
    disturbance_time_constant`` with ``controller.offset_free = false``."""
    given, ctl, perception = scenario.given, scenario.controller, scenario.perception
    noisy = (perception.position_noise, perception.heading_noise, perception.speed_noise)
    if FILTER_KEY in given and not ctl.state_filter and not any(noisy):
        raise ScenarioError(
            f"{FILTER_KEY} = false has no effect without sensor noise (scenario "
            f"{scenario.name}: perception.position_noise, heading_noise and speed_noise are "
            "0): expected a perception noise > 0, or drop the key")
    if (FRICTION_KEY in given and ctl.friction_source == "road"
            and scenario.plant.friction == NOMINAL):
        raise ScenarioError(
            f"{FRICTION_KEY} = 'road' has no effect with plant.friction = -1 (scenario "
            f"{scenario.name}: the road is the nominal vehicle.friction the MPC already "
            "uses): expected a plant.friction, or drop the key")
    if DISTURBANCE_KEY in given and not ctl.offset_free:
        raise ScenarioError(
            f"{DISTURBANCE_KEY} has no effect with controller.offset_free = false (scenario "
            f"{scenario.name}: no disturbance observer): drop one of the keys")


def _entry_points() -> dict[str, str]:
    return {ep.name: ep.value
            for ep in importlib.metadata.entry_points(group=ENTRY_POINT_GROUP)}


def controller_order(names: Iterable[str]) -> list[str]:
    """Controllers in the project's order (built-ins first, in :data:`BUILTIN_NAMES` order),
    others after, sorted; each once; ``NAME@WORLD`` right after NAME."""
    def key(name: str) -> tuple[int, str, str]:
        base, _, world = name.partition("@") if "@" in name else (name, "", "")
        rank = BUILTIN_NAMES.index(base) if base in BUILTIN_NAMES else len(BUILTIN_NAMES)
        return rank, base, world

    return sorted(set(names), key=key)
