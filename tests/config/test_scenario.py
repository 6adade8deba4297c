"""Scenario files: loading by name and path, validation messages, overrides, round trip."""

import dataclasses
import tomllib

import pytest

import sumo_lc
from sumo_lc.config.scenario import SECTIONS, available_scenarios, load_scenario, parse_assignment
from sumo_lc.errors import ScenarioError

PAPER_CASES = ["case1_72kmh", "case2_36kmh", "case3_gap25", "case3_gap30", "case3_gap35",
               "case3_leader30kmh", "case3_leader40kmh", "case3_leader50kmh"]


def write(tmp_path, text, name="s.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


@pytest.mark.parametrize("name", PAPER_CASES)
def test_paper_cases_ship_load_and_plan(name):
    scenario = load_scenario(name)
    plan = sumo_lc.plan(scenario)
    assert plan.lane_change.control_points.shape == (4, 3)
    assert plan.collision_avoidance.control_points.shape == (4, 3)


def test_every_shipped_scenario_loads():
    for name, path in available_scenarios().items():
        assert load_scenario(path).name == name


def test_paper_case_values():
    s = load_scenario("case2_36kmh")
    assert (s.ego.speed, s.leader.gap, s.leader.speed) == (10.0, 30.0, 8.333)
    assert load_scenario("case3_leader50kmh").leader.speed == pytest.approx(50 / 3.6, abs=1e-3)


def test_unknown_scenario_lists_the_available_ones():
    with pytest.raises(ScenarioError) as err:
        load_scenario("case1_72kmhh")
    assert "Did you mean 'case1_72kmh'" in str(err.value)
    assert "case2_36kmh" in str(err.value)


def test_unknown_key_names_the_file_and_suggests(tmp_path):
    path = write(tmp_path, "[leader]\ngapp = 30\n")
    with pytest.raises(ScenarioError) as err:
        load_scenario(path)
    msg = str(err.value)
    assert str(path) in msg and "leader.gapp" in msg and "Did you mean 'gap'" in msg


def test_unknown_section_is_refused(tmp_path):
    with pytest.raises(ScenarioError, match=r"unknown section or key 'planer'.*'planner'"):
        load_scenario(write(tmp_path, "[planer]\nv_max = 30\n"))


@pytest.mark.parametrize("text, key, allowed", [
    ("[ego]\nwidth = -1.8\n", "ego.width", "(0.5, 3] m"),
    ("[planner]\nfriction = 2.5\n", "planner.friction", "(0, 2]"),
    ("[leader]\ngap = 0\n", "leader.gap", "(0, 500] m"),
    ("[ego]\nspeed = \"fast\"\n", "ego.speed", "a number"),
    ("[planner]\nvelocity_mode = \"fast\"\n", "planner.velocity_mode", "'variable', 'constant'"),
    ("[planner]\nga_population = 2.5\n", "planner.ga_population", "an integer"),
    ("[planner]\ndanger_coefficient = 1.5\n", "planner.danger_coefficient", "'auto'"),
    ("[simulation]\ngap_acceptance = 1\n", "simulation.gap_acceptance", "true or false"),
])
def test_bad_values_name_file_key_value_and_what_is_allowed(tmp_path, text, key, allowed):
    path = write(tmp_path, text)
    with pytest.raises(ScenarioError) as err:
        load_scenario(path)
    msg = str(err.value)
    assert str(path) in msg and key in msg and allowed in msg
    assert "\n" not in msg


def test_bad_toml_is_one_clear_error(tmp_path):
    with pytest.raises(ScenarioError, match="not valid TOML"):
        load_scenario(write(tmp_path, "[ego\nspeed = 3\n"))


def test_defaults_fill_what_a_scenario_leaves_out(tmp_path):
    s = load_scenario(write(tmp_path, "[ego]\nspeed = 15\n"))
    assert s.ego.speed == 15.0 and isinstance(s.ego.speed, float)
    assert s.planner == SECTIONS["planner"]()


def test_overrides_as_strings_and_as_mapping():
    a = load_scenario("case1_72kmh", ["leader.gap=35", "planner.velocity_mode=constant"])
    b = load_scenario("case1_72kmh", {"leader.gap": 35, "planner.velocity_mode": "constant"})
    assert a == b and a.leader.gap == 35.0 and a.planner.velocity_mode == "constant"


@pytest.mark.parametrize("assignment, message", [
    ("leader.gapp=3", "Did you mean 'gap'"),
    ("leadr.gap=3", "Did you mean 'leader'"),
    ("gap", "expected KEY=VALUE"),
    ("leader.gap=-3", "leader.gap = -3"),
])
def test_bad_overrides_are_refused(assignment, message):
    with pytest.raises(ScenarioError, match=message):
        load_scenario("case1_72kmh", [assignment])


def test_parse_assignment_reads_toml_values():
    assert parse_assignment("a.b=3") == ("a.b", 3)
    assert parse_assignment("a.b = 0.5") == ("a.b", 0.5)
    assert parse_assignment("a.b=true") == ("a.b", True)
    assert parse_assignment("a.b=auto") == ("a.b", "auto")
    assert parse_assignment('a.b="x y"') == ("a.b", "x y")


def test_resolved_toml_loads_back_to_the_same_scenario(tmp_path):
    original = load_scenario("case2_36kmh", ["planner.danger_coefficient=0.1"])
    path = write(tmp_path, original.to_toml(), "case2_36kmh.toml")
    again = load_scenario(path)
    for section in SECTIONS:
        assert getattr(again, section) == getattr(original, section)
    assert again.description == original.description


@pytest.mark.parametrize("name", ["onramp", "user_road", "user_takeover"])
def test_resolved_toml_without_a_scripted_leader_loads_back(tmp_path, name):
    """A trigger other than the scripted leader refuses the [leader] keys (and lane_end the
    trigger gap, a vehicle taken over the keys of an inserted ego): the written scenario
    leaves them out and loads back to the same one."""
    original = load_scenario(name)
    text = original.to_toml()
    assert "[leader]" not in text
    assert ("trigger_gap" in text) == (original.road.trigger != "lane_end")
    written = tomllib.loads(text)
    for section, key in (("simulation", "warmup"), ("simulation", "ego_start"),
                         ("road", "ego_lane"), ("ego", "speed")):
        assert (key in written[section]) != bool(original.road.ego_vehicle), key
    assert ("cut_in" in written) != bool(original.road.ego_vehicle)  # placed by an inserted ego
    again = load_scenario(write(tmp_path, text, f"{name}.toml"))
    for section in SECTIONS:
        assert getattr(again, section) == getattr(original, section)


def test_scenario_is_frozen():
    s = load_scenario("case1_72kmh")
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.ego = None  # type: ignore[misc]


def test_scenarios_readme_documents_every_key():
    from sumo_lc.config.scenario import REPO_ROOT, scenarios_readme

    text = (REPO_ROOT / "scenarios" / "README.md").read_text()
    assert text == scenarios_readme(), "regenerate: sumo-lc keys > scenarios/README.md"
    for cls in SECTIONS.values():
        for f in dataclasses.fields(cls):
            assert f"`{f.name}`" in text


def test_docs_scenarios_page_is_the_generated_page():
    from sumo_lc.config.scenario import REPO_ROOT, scenarios_page

    text = (REPO_ROOT / "docs" / "scenarios.md").read_text()
    assert text == scenarios_page(), "regenerate: sumo-lc keys --page > docs/scenarios.md"
    for path in (REPO_ROOT / "scenarios").glob("*.toml"):
        assert f"| `{path.stem}` |" in text
    for cls in SECTIONS.values():
        for f in dataclasses.fields(cls):
            assert f"`{f.name}`" in text
