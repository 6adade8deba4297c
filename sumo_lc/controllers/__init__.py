"""Controllers: who drives the ego in a run, behind one interface.

The interface (:mod:`sumo_lc.controllers.interface`): :class:`Controller` with ``reset``,
``step`` and ``summary``, the data it sees (:class:`RunSetup`, :class:`Observation`,
:class:`EgoBody`, :class:`Surroundings`, :class:`Neighbour`) and what it answers
(:class:`Action`, :class:`ControllerSummary`). Naming one: :mod:`sumo_lc.controllers.registry`.
Built in: ``bezier`` (the paper), ``quintic`` (the polynomial baseline), ``sumo_models``
(SUMO's LC2013 / SL2015); helpers for writing one: ``lane_change`` (the triggered skeleton),
``references`` (lane keeping, placing a manoeuvre), ``decision`` (gap acceptance, the IDM).
"""

from sumo_lc.controllers.interface import (
    Action,
    Controller,
    ControllerSummary,
    EgoBody,
    EgoModel,
    Neighbour,
    Observation,
    Phase,
    RunSetup,
    Surroundings,
)

__all__ = [
    "Action",
    "Controller",
    "ControllerSummary",
    "EgoBody",
    "EgoModel",
    "Neighbour",
    "Observation",
    "Phase",
    "RunSetup",
    "Surroundings",
]
