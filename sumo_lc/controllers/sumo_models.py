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
