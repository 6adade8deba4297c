"""Naming a controller: a built-in name, ``module:Class``, or an installed entry point.

``--controller`` (in ``run`` and ``sweep``) takes one of:

* a built-in name (:class:`BuiltinController`): ``bezier-variable``, ``bezier-constant``,
  ``quintic``, ``sumo-lc2013``, ``sumo-sl2015``;
* ``package.module:ClassName``: a class importable from ``sys.path`` that implements
  :class:`~sumo_lc.controllers.interface.Controller`;
* the name of an entry point in the group ``sumo_lc.controllers`` of an installed package
  (``[project.entry-points."sumo_lc.controllers"] my-planner = "mypkg.planner:MyPlanner"``).

Parsing a name imports nothing; :meth:`ControllerRef.build` imports and instantiates it.
"""

from __future__ import annotations

import dataclasses
import enum
import importlib
import importlib.metadata
import re
from collections.abc import Iterable
from typing import TYPE_CHECKING

from sumo_lc.controllers.interface import Controller, EgoModel
from sumo_lc.errors import ScenarioError, SumoLcError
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
        if name in BUILTIN_NAMES or _PATH.match(name) or name in _entry_points():
            return cls(name)
        raise ControllerError(
            f"unknown controller '{text}': one of {', '.join(BUILTIN_NAMES)}, "
            f"a class as package.module:ClassName, or an entry point of the group "
            f"'{ENTRY_POINT_GROUP}'")

    @property
    def builtin(self) -> BuiltinController | None:
        """The built-in controller of this name, if it is one."""
        try:
            return BuiltinController(self.name)
        except ValueError:
            return None

    @property
    def target(self) -> str:
        """``module:attribute`` to import."""
        builtin = self.builtin
        if builtin is not None:
            return _BUILTIN_CLASSES[builtin]
        if _PATH.match(self.name):
            return self.name
        return _entry_points()[self.name]

    def load(self) -> type:
        """The controller class; :class:`ControllerError` naming what is wrong."""
        module_name, _, attr = self.target.partition(":")
        try:
            module = importlib.import_module(module_name)
        except ImportError as err:
            raise ControllerError(f"controller '{self.name}': cannot import module "
                                  f"'{module_name}': {err}") from None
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
        except Exception as err:  # a user's class: say which one failed and why
            raise ControllerError(f"controller '{self.name}': {cls.__name__}() failed: "
                                  f"{type(err).__name__}: {err}") from None
        missing = [m for m in ("reset", "step", "summary") if not callable(
            getattr(controller, m, None))]
        if missing:
            raise ControllerError(f"controller '{self.name}': {cls.__name__} lacks "
                                  f"{', '.join(missing)}() (see sumo_lc.controllers.interface)")
        if not isinstance(getattr(controller, "ego_model", None), EgoModel):
            raise ControllerError(f"controller '{self.name}': {cls.__name__}.ego_model must be "
                                  f"an EgoModel (EgoModel.PLANT for a planner)")
        return controller

    def __str__(self) -> str:
        return self.name


_VELOCITY_MODE = {BuiltinController.BEZIER_VARIABLE: "variable",
                  BuiltinController.BEZIER_CONSTANT: "constant"}
CONTROLLER_KEY = "simulation.controller"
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
    ``bezier-constant``, or a positive ``planner.replan_period`` for a built-in that does not
    re-plan) is a :class:`ControllerError` naming both; turning the MPC's latency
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
    mode = _VELOCITY_MODE.get(ref.builtin) if ref.builtin else None
    if ref.builtin in _SUMO_DRIVEN:
        unused = scenario.non_default(("plant", "perception"))
        if unused:
            raise ControllerError(
                f"{unused[0]} has no effect on the controller {ref.name} (SUMO's own models "
                "drive the ego: no plant, no sensors): drop the key or choose a controller "
                "sumo_lc drives")
    if ref.builtin is not None and mode is None and scenario.planner.replan_period > 0:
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
    return ref, dataclasses.replace(resolved, given=given)


_SUMO_DRIVEN = (BuiltinController.SUMO_LC2013, BuiltinController.SUMO_SL2015)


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
    others after, sorted; each once."""
    names = set(names)
    known = [n for n in BUILTIN_NAMES if n in names]
    return known + sorted(n for n in names if n not in BUILTIN_NAMES)
