"""The user's own network and route files: checked before SUMO starts, and driven end to end
(one straight edge with the user's route file; the on-ramp's route of three edges in
tests/cosim/test_on_ramp.py)."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from sumo_lc.config.scenario import load_scenario
from sumo_lc.config.sections import RoadConfig, SimulationConfig
from sumo_lc.cosim.sumo.network import NETWORKS_DIR, build_network
from sumo_lc.cosim.sumo.user_road import check_user_road, route_files
from sumo_lc.errors import ScenarioError

ROUTES = """<routes>
    <vType id="truck" length="12.0" maxSpeed="22.0" accel="1.0" decel="4.0" sigma="0"/>
    <vType id="car" length="4.5" maxSpeed="36.0" sigma="0.5"/>
    <route id="r" edges="main"/>
    <vehicle id="truck1" type="truck" route="r" depart="0" departLane="0" departPos="320"
             departSpeed="22"/>
    <flow id="cars" type="car" route="r" begin="0" end="600" vehsPerHour="600" departLane="1"
          departSpeed="max"/>
</routes>
"""


def user_network(folder: Path) -> Path:
    """A user's road as plain XML built with netconvert: one straight 3000 m edge 'main' of
    three lanes, 120 km/h; and the user's route file beside it."""
    (folder / "my.nod.xml").write_text('<nodes><node id="a" x="0" y="0"/>'
                                       '<node id="b" x="3000" y="0"/></nodes>')
    (folder / "my.edg.xml").write_text('<edges><edge id="main" from="a" to="b" numLanes="3" '
                                       'speed="33.33" width="3.5"/></edges>')
    (folder / "my.rou.xml").write_text(ROUTES)
    return build_network(folder, folder, "my")


@pytest.mark.slow  # netconvert: a second
def test_the_ego_route_and_demand_are_read_and_checked(tmp_path: Path) -> None:
    net = user_network(tmp_path)
    road = RoadConfig(network=str(net), routes="my.rou.xml", trigger="slower_vehicle")
    user = check_user_road(road, SimulationConfig(trigger_gap=60.0), net)
    assert user.route_files == (tmp_path / "my.rou.xml",)
    assert user.ego_route == ("main",) and user.route_length_m == pytest.approx(3000.0)
    assert user.demand is not None and set(user.demand.vehicles) == {"truck1", "cars"}
    taken = RoadConfig(network=str(net), routes="my.rou.xml", ego_vehicle="truck1",
                       takeover_position=500.0, trigger="slower_vehicle")
    user = check_user_road(taken, SimulationConfig(), net)
    assert user.ego_route == ("main",) and not user.lane_ends
    with pytest.raises(ScenarioError, match="no vehicle or trip of that id"):
        # a flow's vehicles have no fixed id
        check_user_road(RoadConfig(network=str(net), routes="my.rou.xml", ego_vehicle="cars",
                                   trigger="slower_vehicle"), SimulationConfig(), net)
    assert route_files(RoadConfig(routes=f"a.rou.xml, {tmp_path}/b.rou.xml"), net) == (
        tmp_path / "a.rou.xml", tmp_path / "b.rou.xml")


def test_the_on_ramp_s_lane_end_is_found_and_its_multi_edge_route_runs() -> None:
    net = NETWORKS_DIR / "on_ramp.net.xml"
    road = RoadConfig(network=str(net), ego_route="ramp merge_lane main_out", trigger="lane_end")
    user = check_user_road(road, SimulationConfig(ego_start=100.0), net)
    assert user.lane_ends
    assert user.ego_route == ("ramp", "merge_lane", "main_out")
    main = RoadConfig(network=str(net), ego_route="main_in merge_lane main_out",
                      trigger="lane_end")
    with pytest.raises(ScenarioError, match="'main_in_0' does not end along"):
        check_user_road(main, SimulationConfig(ego_start=100.0), net)


@pytest.mark.slow
@pytest.mark.parametrize("seed", [0, 1])
def test_the_user_s_network_and_traffic_run_end_to_end(tmp_path: Path, run_case,
                                                       seed: int) -> None:
    """sumo_lc inserts its ego behind the user's own slow truck; the truck (not a scripted
    leader) triggers the change, the user's flow is the target lane's traffic."""
    net = user_network(tmp_path)
    scenario = tmp_path / "user.toml"
    scenario.write_text(
        f'[road]\nnetwork = "{net}"\nroutes = "my.rou.xml"\ntrigger = "slower_vehicle"\n'
        '[ego]\nspeed = 30.0\n[planner]\nreplan_period = 0.2\n'
        '[simulation]\nego_start = 200.0\ntrigger_gap = 60.0\nduration = 40.0\nfcd = false\n',
        encoding="utf-8")
    load_scenario(scenario)  # loads
    result = run_case(scenario, f"simulation.seed={seed}")
    k, ts = result.kpis, result.timeseries
    assert k.outcome == "completed", k.outcome_detail
    assert (k.origin_lane, k.target_lane, k.lane_choice) == (0, 1, "overtake_left")
    assert k.max_lateral_error_m <= 0.05
    before = ts[ts["time"] < k.lane_change_start_s]
    assert before["gap_to_leader"].notna().all()  # the truck leads until the change
    assert before["leader_speed"].max() == pytest.approx(22.0, abs=0.01)
    neighbours = ts["target_leader_id"].astype(str) + ts["target_follower_id"].astype(str)
    assert neighbours.str.contains("cars.").any()  # the user's flow is the target lane's


@pytest.mark.slow
@pytest.mark.parametrize("controller", ["bezier-variable", "sumo-lc2013"])
def test_a_vehicle_of_the_route_files_is_taken_over_where_it_is(run_case,
                                                                controller: str) -> None:
    """user_takeover: the user's car1 (30 m/s at 100 m, accelerating to the 33.33 m/s limit)
    is taken over once its front is 150 m along its route; the ego takes its place, lane and
    speed one step on, closes on the user's truck and changes out of its way."""
    result = run_case("user_takeover", controller=controller)
    k, ts = result.kpis, result.timeseries
    assert k.outcome == "completed", k.outcome_detail
    assert (k.origin_lane, k.target_lane) == (0, 1)
    first = ts.iloc[0]
    assert 1.0 < first["time"] < 2.0  # car1 passes 150 m after 1.6 s
    assert first["ego_speed"] == pytest.approx(33.33, abs=1e-6)  # car1's speed, limit reached
    front = first["ego_x"] + 2.1  # the edge runs along network x from 0: x is along it
    assert 150.0 <= front <= 150.0 + 2 * 33.33 * 0.02 + 1e-6
    before = ts[ts["time"] < k.lane_change_start_s]
    assert before["leader_speed"].dropna().max() == pytest.approx(22.22, abs=0.01)  # truck1


@pytest.mark.slow  # netconvert: a second
def test_the_worked_example_s_network_is_its_sources_built(tmp_path: Path) -> None:
    def elements(path: Path) -> list[tuple[str, dict[str, str]]]:
        return [(el.tag, dict(el.attrib)) for el in ET.parse(path).getroot().iter()
                if el.tag in ("edge", "lane", "junction", "connection")]

    built = build_network(NETWORKS_DIR, tmp_path, "user_example")
    assert elements(built) == elements(NETWORKS_DIR / "user_example.net.xml")
