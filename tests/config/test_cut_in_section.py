"""The ``[cut_in]`` section: off by default, its keys refused while off, its values checked
against the leader, the warm-up and the road (:func:`sumo_lc.cosim.cut_in.check_cut_in`)."""

import pytest

from sumo_lc.config.scenario import load_scenario
from sumo_lc.config.sections import CutInConfig
from sumo_lc.cosim.cut_in import check_cut_in, cut_in_start
from sumo_lc.errors import ParameterError, ScenarioError

ROAD_M = 2000.0
"""The shipped two-lane network's length."""


def test_off_by_default_and_in_every_scenario_that_does_not_ask_for_it():
    assert not CutInConfig().enabled
    scenario = load_scenario("case1_72kmh")
    assert scenario.cut_in == CutInConfig() and cut_in_start(scenario) is None
    check_cut_in(scenario, ROAD_M)  # nothing to check


def test_the_shipped_cut_in_starts_ahead_of_the_leader():
    scenario = load_scenario("cut_in")
    start = cut_in_start(scenario)
    assert scenario.cut_in.enabled and start is not None
    leader_front = scenario.simulation.ego_start + scenario.leader.gap + scenario.leader.length
    assert start.front_pos_m - start.length_m > leader_front
    assert start.speed_mps == scenario.cut_in.speed and start.lane_index == 0
    check_cut_in(scenario, ROAD_M)
    # off again with one key: the file's other values are the defaults
    assert not load_scenario("cut_in", ["cut_in.time=-1"]).cut_in.enabled


@pytest.mark.parametrize("key, value, allowed", [
    ("gap", 50.0, "its default 40.0 while cut_in.time = -1 (no cut-in car)"),
    ("duration", 2.0, "its default 3.0 while cut_in.time = -1"),
])
def test_a_key_while_there_is_no_cut_in_is_refused(key, value, allowed):
    with pytest.raises(ParameterError) as err:
        CutInConfig(**{key: value})
    assert (err.value.key, err.value.value) == (key, value)
    assert allowed in err.value.allowed
    with pytest.raises(ScenarioError, match=rf"^--set: cut_in\.{key} = {value!r}: expected "):
        load_scenario("case1_72kmh", [f"cut_in.{key}={value}"])


@pytest.mark.parametrize("key, value, allowed", [
    ("time", -0.5, "-1 (no cut-in) or a number in [0, 600] s"),
    ("time", 601.0, "a number in [-1, 600] s"),
    ("duration", 0.5, "a number in [1, 20] s"),
    ("speed", 0.0, "a number in (0, 70] m/s"),
    ("gap", -1.0, "a number in (0, 500] m"),
])
def test_values_out_of_range_are_refused_in_one_line(key, value, allowed):
    with pytest.raises(ScenarioError) as err:
        load_scenario("cut_in", [f"cut_in.{key}={value}"])
    message = str(err.value)
    assert "\n" not in message
    assert message == f"--set: cut_in.{key} = {value!r}: expected {allowed}"


@pytest.mark.parametrize("overrides, fragment", [
    (["cut_in.gap=34.6"],
     "cut_in.gap = 34.6 m: expected more than leader.gap + leader.length = 34.6 m"),
    (["simulation.warmup=2"],
     "cut_in.time = 1.0 s is before the cut-in car enters at simulation.warmup = 2.0 s"),
    (["cut_in.speed=6", "cut_in.time=5"],
     "the leader (leader.speed = 8.333 m/s) reaches the cut-in car (cut_in.speed = 6.0 m/s, "
     "5.4 m ahead) at t = 2.31 s, before it has left the ego's lane at cut_in.time + "
     "cut_in.duration = 8 s"),
    (["cut_in.speed=70"], "the road (2000 m) is too short for the cut-in car"),
])
def test_a_cut_in_the_scenario_cannot_hold_is_refused(overrides, fragment):
    scenario = load_scenario("cut_in", overrides)
    with pytest.raises(ScenarioError) as err:
        check_cut_in(scenario, ROAD_M)
    assert fragment in str(err.value) and "\n" not in str(err.value)
    assert str(err.value).startswith("cut_in: ")


def test_a_slower_cut_in_car_is_fine_when_it_leaves_the_lane_in_time():
    check_cut_in(load_scenario("cut_in", ["cut_in.speed=7", "cut_in.time=0"]), ROAD_M)


def test_the_resolved_scenario_writes_the_section_and_loads_again(tmp_path):
    scenario = load_scenario("cut_in")
    text = scenario.to_toml()
    assert "[cut_in]\ntime = 1.0  # [s]\n" in text
    path = tmp_path / "cut_in.toml"
    path.write_text(text)
    assert load_scenario(path).cut_in == scenario.cut_in
