"""Taking over a vehicle of the user's route files as the ego (``road.ego_vehicle``).

SUMO runs the user's demand from t = 0; the vehicle named is taken over at the first step
at which it is in the network on a normal edge (not a junction's internal lane), the
simulation time is at least ``road.takeover_time`` and its front bumper is at least
``road.takeover_position`` along its route (-1: either condition dropped). sumo_lc's ego then
takes its place: the vehicle leaves and the ego enters in its lane, at its speed and where it
would have been one step on, on the rest of its route, with the ``[ego]`` body
(:meth:`~sumo_lc.cosim.sumo.facade.SumoSession.replace_vehicle`). Every controller on a seed
sees the same takeover: the demand before it does not depend on the ego.

What an inserted ego takes from the scenario (``ego.speed``, ``road.ego_lane``) the run takes
from the takeover instead (:func:`as_taken_over`); the scenario refuses those keys when
given (:data:`~sumo_lc.config.consistency.TAKEOVER_KEYS`).
"""

from __future__ import annotations

import dataclasses

from sumo_lc.config.scenario import Scenario
from sumo_lc.cosim.sumo.facade import RoutePlace, SumoSession
from sumo_lc.cosim.sumo.routes import EGO_ID, EGO_TYPE
from sumo_lc.errors import ScenarioError

MIN_TAKEOVER_SPEED_MPS = 0.1
"""A vehicle slower than this at the takeover is refused: the ego keeps the speed it takes
over (``ego.speed`` of an inserted ego), and a standing one has none to keep [m/s]."""


@dataclasses.dataclass(frozen=True)
class Takeover:
    """The takeover that happened: the vehicle, when (the state's time, SUMO's output clock)
    and where it was."""

    veh_id: str
    time_s: float
    place: RoutePlace

    def describe(self) -> str:
        return (f"took over {self.veh_id!r} at t = {self.time_s:g} s, "
                f"{self.place.along_route_m:.1f} m along its route (edge "
                f"{self.place.edge_id!r}, lane {self.place.lane_index}), at "
                f"{self.place.speed_mps:.2f} m/s")


def await_takeover(sumo: SumoSession, scenario: Scenario) -> Takeover:
    """Step SUMO until ``road.ego_vehicle`` reaches the takeover (module docstring).

    Raises :class:`~sumo_lc.errors.ScenarioError` naming the vehicle and the keys when it
    leaves the network, or the demand runs out, before that.
    """
    road = scenario.road
    veh_id = road.ego_vehicle
    while True:
        place = sumo.route_place(veh_id)
        if (place is not None and sumo.time_s >= road.takeover_time - 1e-9
                and place.along_route_m >= road.takeover_position):
            return Takeover(veh_id, sumo.time_s, place)
        if sumo.has_arrived(veh_id):
            raise ScenarioError(
                f"{scenario.name}: road.ego_vehicle = {veh_id!r} left the network at t = "
                f"{sumo.time_s:g} s before the takeover (road.takeover_time = "
                f"{road.takeover_time:g} s, road.takeover_position = "
                f"{road.takeover_position:g} m): expected a takeover it reaches")
        if not sumo.expects_more():
            raise ScenarioError(
                f"{scenario.name}: road.ego_vehicle = {veh_id!r} never entered the network "
                f"(SUMO ran out of vehicles at t = {sumo.time_s:g} s): its departure was "
                "refused or lies past the route files' demand (see sumo.log)")
        sumo.step()


def take_over(sumo: SumoSession, scenario: Scenario) -> Takeover:
    """Wait for the takeover (:func:`await_takeover`), check it can be driven and put the
    ego in the vehicle's place."""
    takeover = await_takeover(sumo, scenario)
    place = takeover.place
    if place.speed_mps < MIN_TAKEOVER_SPEED_MPS:
        raise ScenarioError(
            f"{scenario.name}: road.ego_vehicle = {takeover.veh_id!r} stands "
            f"({place.speed_mps:g} m/s) at the takeover (t = {takeover.time_s:g} s, "
            f"{place.along_route_m:.1f} m along its route): the ego keeps the speed it takes "
            "over; expected a later road.takeover_time or road.takeover_position")
    target = scenario.road.target_lane
    if target >= 0 and abs(target - place.lane_index) != 1:
        allowed = " or ".join(str(k) for k in (place.lane_index - 1, place.lane_index + 1)
                              if k >= 0)
        raise ScenarioError(
            f"{scenario.name}: road.target_lane = {target} is no neighbour of lane "
            f"{place.lane_index}, where {takeover.veh_id!r} is at the takeover (t = "
            f"{takeover.time_s:g} s): expected -1 (chosen) or {allowed}")
    sumo.replace_vehicle(takeover.veh_id, place, EGO_ID, EGO_TYPE)
    return takeover


def as_taken_over(scenario: Scenario, takeover: Takeover) -> Scenario:
    """The scenario the run drives after ``takeover``: the ego's start speed and lane are the
    vehicle's then (what ``ego.speed`` and ``road.ego_lane`` give an inserted ego)."""
    return dataclasses.replace(
        scenario,
        ego=dataclasses.replace(scenario.ego, speed=takeover.place.speed_mps),
        road=dataclasses.replace(scenario.road, ego_lane=takeover.place.lane_index))
