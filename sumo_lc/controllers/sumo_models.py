"""SUMO's own lane-change models as controllers: the baselines.

SUMO drives the ego with its car following and lane-change model; the controller only watches.
The run loop sets SUMO up for the model (:class:`~sumo_lc.controllers.interface.EgoModel`).
"""

from __future__ import annotations

from typing import ClassVar

from sumo_lc.controllers.interface import (
    Action,
    ControllerSummary,
    EgoModel,
    Observation,
    RunSetup,
)
from sumo_lc.kpi.outcomes import World

AUTO_WORLD = "auto"
"""``simulation.world`` that lets the ego's model choose (:func:`traffic_world`)."""
ONLY_WORLD = {EgoModel.SUMO_LC2013: World.LC2013, EgoModel.SUMO_SL2015: World.SUBLANE}
"""The one world SUMO runs each of its own ego models in: LC2013 is refused under the sublane
model, SL2015 is a sublane model. An ego sumo_lc drives (``EgoModel.PLANT``) runs in either."""


def traffic_world(requested: str, ego_model: EgoModel) -> World | None:
    """The world a run with ``ego_model`` runs in when ``simulation.world`` is ``requested``
    (``auto``: the model's own, sublane-sl2015 for the plant); None when SUMO cannot run that
    model in that world."""
    own = ONLY_WORLD.get(ego_model)
    if requested == AUTO_WORLD:
        return own or World.SUBLANE
    world = World(requested)
    return world if own is None or own is world else None


class SumoModel:
    """A controller that lets SUMO's :attr:`ego_model` drive the ego."""

    ego_model: ClassVar[EgoModel]

    def reset(self, setup: RunSetup) -> None:
        pass

    def step(self, observation: Observation) -> Action:
        return Action.watch()

    def summary(self) -> ControllerSummary:
        return ControllerSummary()


class SumoLc2013(SumoModel):
    """``sumo-lc2013``: SUMO's car following and LC2013, a continuous 3 s lane change."""

    ego_model = EgoModel.SUMO_LC2013


class SumoSl2015(SumoModel):
    """``sumo-sl2015``: SUMO's sublane model SL2015 (continuous lateral motion)."""

    ego_model = EgoModel.SUMO_SL2015
