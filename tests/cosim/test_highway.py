"""The highway scenarios (100 and 120 km/h, target-lane traffic at 100-130 km/h) on their
5 km, 130 km/h network, in real SUMO."""

import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from sumo_lc.cosim.sumo.network import NETWORKS_DIR, build_network, load_road

HIGHWAY_LIMIT_MPS = 36.11
"""130 km/h as netconvert writes it (``highway.edg.xml``)."""


def _lanes_and_edges(net_path: Path) -> list[tuple[str, dict[str, str]]]:
    root = ET.parse(net_path).getroot()
    return [(el.tag, dict(el.attrib)) for el in root.iter() if el.tag in ("edge", "lane",
                                                                          "junction")]


def test_the_highway_network_matches_its_sources_and_is_a_130_kmh_road(tmp_path, load_case):
    committed = NETWORKS_DIR / "highway.net.xml"
    rebuilt = build_network(NETWORKS_DIR, tmp_path, name="highway")
    assert _lanes_and_edges(rebuilt) == _lanes_and_edges(committed)
    road = load_road(committed)
    assert road.length_m == 5000.0 and road.speed_limit_mps == HIGHWAY_LIMIT_MPS
    assert [lane.width_m for lane in road.lanes] == [3.5, 3.5]
    for name in ("highway_100kmh", "highway_120kmh"):
        scenario = load_case(name)
        assert scenario.network_path == committed
        assert scenario.planner.resolved(road.speed_limit_mps).v_max == HIGHWAY_LIMIT_MPS


@pytest.mark.slow
@pytest.mark.parametrize("name", ["highway_100kmh", "highway_120kmh"])
def test_highway_scenarios_plan_and_complete(run_case, name):
    result = run_case(name, "simulation.fcd=false")
    k = result.kpis
    assert k.outcome == "completed" and k.collision_partner == ""
    plan = result.summary.plan
    assert plan is not None and plan.dense.speed_mps.max() <= HIGHWAY_LIMIT_MPS * (1 + 1e-6)
    assert k.plan_speed_excess_time_s == 0.0
    assert k.mpc_fallbacks == 0
