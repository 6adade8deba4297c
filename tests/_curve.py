"""Checks shared by the runs on the shipped curve (``tests/cosim/test_curve.py``, changes to
the left; ``test_curve_right.py``, to the right): the footprint on the road and the
manoeuvre's own lateral acceleration against the straight road's."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from sumo_lc.config.scenario import Scenario
from sumo_lc.cosim.sumo.network import load_road, route_lane_chains
from sumo_lc.kpi.run import RunKpis


def footprint_corners(ts: pd.DataFrame, length_m: float, width_m: float,
                      cg_to_front_m: float) -> np.ndarray:
    """The four footprint corners of every step in network coordinates, (n, 4, 2)."""
    x, y = ts["sumo_ego_x"].to_numpy(), ts["sumo_ego_y"].to_numpy()
    yaw = ts["ego_heading"].to_numpy()
    c, s = np.cos(yaw)[:, None], np.sin(yaw)[:, None]
    along = np.array([cg_to_front_m, cg_to_front_m, cg_to_front_m - length_m,
                      cg_to_front_m - length_m])[None, :]
    across = 0.5 * width_m * np.array([1.0, -1.0, -1.0, 1.0])[None, :]
    return np.stack((x[:, None] + c * along - s * across, y[:, None] + s * along + c * across),
                    -1)


def assert_footprint_on_the_road(ts: pd.DataFrame, scenario: Scenario) -> None:
    """Every corner of every step lies between the road's edges: right of the left lane's
    left edge and left of the right lane's right edge (projected on the lanes' smoothed
    centre lines along the route)."""
    road = load_road(scenario.network_path)
    right, left = (c.lane for c in route_lane_chains(road.net_path, road.route_edges)
                   if c.first_edge == 0)
    corners = footprint_corners(ts, scenario.ego.length, scenario.ego.width,
                                scenario.ego.cg_to_front)
    assert right.local_coordinates(corners)[..., 1].min() > -0.5 * scenario.road.lane_width
    assert left.local_coordinates(corners)[..., 1].max() < 0.5 * scenario.road.lane_width


def assert_manoeuvre_a_y_is_the_straight_roads(curve: RunKpis, straight: RunKpis) -> None:
    """The plan is made in (s, d) as on the straight road: its own lateral acceleration (the
    road's part taken off), planned and driven, is the straight run's within 6 %; the
    vehicle's is not."""
    assert curve.max_abs_manoeuvre_ay_r79_mps2 == pytest.approx(straight.max_abs_ay_r79_mps2,
                                                                rel=0.06)
    assert curve.max_abs_plan_manoeuvre_ay_mps2 == pytest.approx(
        straight.max_abs_plan_ay_mps2, rel=0.06)
    assert abs(curve.max_abs_ay_r79_mps2 - straight.max_abs_ay_r79_mps2) > 0.1
