"""Perception's lanes: which vehicle is the target lane's, from its footprint."""

from __future__ import annotations

import pytest

from sumo_lc.controllers.interface import EgoBody
from sumo_lc.cosim.perception import perceive
from sumo_lc.cosim.sumo.facade import SumoVehicle
from sumo_lc.geometry.frames import RoadFrame

W = 3.5
ROAD = RoadFrame(0.0, 0.0, 0.0)  # network = road frame
EGO = EgoBody(100.0, 0.0, 0.0, 20.0, 4.6, 1.8, 2.1)


def car(veh_id: str, front_x: float, y: float) -> SumoVehicle:
    return SumoVehicle(veh_id, front_x, y, 0.0, 12.0, 0.0, 4.6, 1.8, 0, front_x, 0.0)


@pytest.mark.parametrize("y, in_target", [(0.0, False), (0.84, False), (0.86, True),
                                          (1.75, True), (3.5, True), (6.1, True),
                                          (6.16, False)])
def test_a_car_is_in_the_target_lane_from_the_first_centimetre_of_its_footprint(y, in_target):
    # 1.8 m wide: its left edge passes the lane line y = W / 2 at y = 0.85
    sur = perceive(EGO, [car("c", 150.0, y)], ROAD, W, leader_id="leader", ego_id="ego")
    assert (sur.target_leader is not None) is in_target
    if in_target:
        assert sur.target_leader.gap_m == pytest.approx(150.0 - 4.6 - EGO.front_x_m)
