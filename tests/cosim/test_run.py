"""The co-simulation in real SUMO (libsumo): the paper's cases, collisions, gap acceptance,
determinism, the SSM cross-check, baselines and the run folder."""

import math
import subprocess
import xml.etree.ElementTree as ET

import numpy as np
import pandas as pd
import pytest
import sumo

import sumo_lc
from sumo_lc.controllers.registry import BUILTIN_NAMES
from sumo_lc.cosim.run import ControllerCache, run_scenario
from sumo_lc.cosim.sumo.ssm import parse_ssm
from sumo_lc.errors import ScenarioError, SumoStartError
from sumo_lc.kpi.limits import LimitExcess
from sumo_lc.kpi.run import WALL_CLOCK_FIELDS
from sumo_lc.plots.run import write_run_figures

CACHE = ControllerCache()
SLOW_DENSE_TARGET_LANE = [  # lane 1 full of slow cars, 16 m apart, when the ego arrives
    "traffic.flow_lane1_vph=1800", "traffic.arrivals=regular", "traffic.speed_basis=mps",
    "traffic.speed_mean=8.0", "traffic.speed_std=0.0", "traffic.speed_min=8.0",
    "traffic.speed_max=8.0", "traffic.sigma=0.0",
]


def run(name, overrides=(), **kwargs):
    return run_scenario(sumo_lc.load_scenario(name, list(overrides)), cache=CACHE, **kwargs)


@pytest.fixture(scope="module")
def case_runs():
    return {name: run(name) for name in ("case1_72kmh", "case2_36kmh")}


@pytest.mark.parametrize("name", ["case1_72kmh", "case2_36kmh"])
def test_paper_cases_complete_as_planned(case_runs, name):
    r = case_runs[name]
    k = r.kpis
    scenario = sumo_lc.load_scenario(name)
    assert k.outcome == "completed" and k.collision_partner == ""
    assert abs(k.lane_change_duration_s / k.planned_manoeuvre_time_s - 1) <= 0.25
    assert k.max_abs_ay_mps2 <= scenario.planner.ay_max
    assert k.rms_lateral_error_m < 0.05 and k.max_lateral_error_m < 0.15
    assert k.mpc_fallbacks == 0
    assert all(math.isfinite(v) and v >= 0.0 for prefix in ("", "plan_")  # driven and planned
               for v in LimitExcess.of_kpis(k, prefix).kpi_fields().values())
    ts = r.timeseries
    assert ts["lane_index"].iloc[-1] == 1 and ts["lane_index"].iloc[0] == 0
    assert abs(ts["road_y"].iloc[-1] - 3.5) < 0.1


@pytest.mark.parametrize("name", ["case1_72kmh", "case2_36kmh"])
def test_ego_in_sumo_is_where_the_plant_is_every_step(case_runs, name):
    ts = case_runs[name].timeseries
    assert ts["pose_discrepancy"].max() < 1e-9
    np.testing.assert_allclose(ts["sumo_ego_x"], ts["ego_x"], atol=1e-9)
    np.testing.assert_allclose(ts["sumo_ego_y"], ts["ego_y"], atol=1e-9)


def test_our_ttc_agrees_with_sumos_ssm_device(tmp_path):
    r = run("case1_72kmh", out_dir=tmp_path)
    ssm = parse_ssm(tmp_path / "ssm.xml")
    leader = [c for c in ssm.conflicts if c.foe == "leader"]
    assert leader, "SUMO's SSM device saw no conflict with the leader"
    c = leader[0]
    ours = np.interp(c.min_ttc_time_s, r.timeseries["time"], r.timeseries["ttc_leader"])
    assert ours == pytest.approx(c.min_ttc_s, abs=0.05)  # SSM writes 2 decimals
    assert r.kpis.ssm_min_ttc_s == c.min_ttc_s


def test_blocked_target_lane_without_gap_acceptance_collides_with_the_right_car():
    r = run("case1_72kmh", [*SLOW_DENSE_TARGET_LANE, "simulation.gap_acceptance=false",
                            "simulation.duration=10"])
    assert r.kpis.outcome == "collision"
    assert r.kpis.collision_partner.startswith(("pre_lane1", "bg_lane1"))  # a lane-1 car
    assert r.kpis.collision_check in ("overlap", "both")  # ours is the stricter check
    last = r.timeseries.iloc[-1]
    assert last["phase"] == "lane_change"
    assert last["target_leader_id"] == r.kpis.collision_partner or \
        last["target_follower_id"] == r.kpis.collision_partner


def test_blocked_target_lane_with_gap_acceptance_never_collides():
    r = run("case1_72kmh", [*SLOW_DENSE_TARGET_LANE, "simulation.duration=15"])
    assert r.kpis.outcome in ("no_gap", "completed")
    assert r.kpis.collision_partner == ""
    assert r.kpis.min_gap_m > 0
    if r.kpis.outcome == "no_gap":  # no manoeuvre: its KPIs are empty, not 0
        for name in ("max_abs_ay_mps2", "max_abs_lateral_jerk_r79_mps3",
                     "lane_change_duration_s", "max_decel_others_mps2", "pet_s"):
            assert math.isnan(getattr(r.kpis, name)), name
        assert "never crossed into the target lane" in r.kpis.outcome_detail


def test_recording_goes_on_until_the_follower_has_passed_the_entry_point():
    """traffic_dense seed 2: the target-lane follower is 87 m back at 27 m/s at the entry;
    the run keeps recording after completion until it has passed, so PET is measured."""
    k = run("traffic_dense", ["simulation.seed=2", "simulation.fcd=false"]).kpis
    assert k.outcome == "completed" and not k.pet_cut_off
    assert 2.5 < k.pet_s < 4.5
    assert k.simulated_time_s > k.lane_change_end_s + 1.0
    assert k.max_drac_target_follower_mps2 >= 0 and k.max_decel_others_mps2 >= 0


def test_every_controller_but_lc2013_shares_one_traffic_world(tmp_path):
    """On one seed the background vehicles are the same vehicles at the same places for
    every controller of the sublane world, until the ego can affect them (its first second,
    before anyone changes lane); LC2013's runs are marked as another world."""
    def background(controller):
        out = tmp_path / controller.replace(":", "-")
        r = run("traffic_dense", ["simulation.seed=5", "simulation.duration=1.0"],
                controller=controller, out_dir=out)
        trace = {}
        for step in ET.parse(out / "fcd.xml").getroot().iter("timestep"):
            for v in step.iter("vehicle"):
                if v.get("id").startswith(("pre_", "bg_")):
                    trace[(step.get("time"), v.get("id"))] = (v.get("x"), v.get("y"),
                                                               v.get("speed"))
        return r.kpis.world, trace

    worlds = {c: background(c) for c in ("bezier-variable", "quintic", "sumo-sl2015",
                                         "sumo-lc2013")}
    assert {w for w, _ in worlds.values()} == {"sublane-sl2015", "lc2013-no-sublane"}
    reference = worlds["bezier-variable"][1]
    assert len(reference) > 50
    for controller in ("quintic", "sumo-sl2015"):
        assert worlds[controller][0] == "sublane-sl2015"
        assert worlds[controller][1] == reference, controller
    assert worlds["sumo-lc2013"][0] == "lc2013-no-sublane"


def test_closing_follower_is_let_past_before_the_change():
    r = run("closing_follower")
    k = r.kpis
    assert k.outcome == "completed" and k.lane_change_start_s > 1.0
    assert k.min_ttc_target_lane_s > 1.5


def test_braking_leader_is_avoided():
    k = run("leader_brakes").kpis
    assert k.outcome == "completed" and k.min_gap_m > 0


def test_same_scenario_and_seed_give_identical_files(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    for out in (a, b):
        run("traffic_light", ["simulation.duration=8"], out_dir=out)
    for name, wall in (("timeseries.csv", ["solve_time_s"]), ("kpis.csv", WALL_CLOCK_FIELDS)):
        fa, fb = pd.read_csv(a / name), pd.read_csv(b / name)
        assert fa.drop(columns=list(wall)).to_csv() == fb.drop(columns=list(wall)).to_csv()
    assert (a / "fcd.xml").read_text().split("-->", 1)[1] == \
        (b / "fcd.xml").read_text().split("-->", 1)[1]


def test_another_seed_gives_other_traffic():
    over = ["simulation.duration=4"]
    a = run("traffic_dense", over).timeseries
    b = run("traffic_dense", [*over, "simulation.seed=7"]).timeseries
    assert not a["target_follower_gap"].equals(b["target_follower_gap"])


@pytest.mark.parametrize("controller", ["sumo-lc2013", "sumo-sl2015"])
def test_sumo_baselines_are_measured_by_the_same_code(case_runs, controller):
    r = run("case1_72kmh", controller=controller)
    k = r.kpis
    assert k.controller == controller and k.outcome in ("completed", "no_gap", "timeout")
    assert math.isnan(k.rms_lateral_error_m)  # no reference to track
    assert set(r.timeseries.columns) == set(case_runs["case1_72kmh"].timeseries.columns)
    assert controller in BUILTIN_NAMES


def test_run_folder_and_replay_config(tmp_path):
    r = run("case2_36kmh", out_dir=tmp_path)
    for name in ("timeseries.csv", "kpis.csv", "scenario.toml",
                 "fcd.xml", "ssm.xml", "replay.sumocfg", "vtypes.add.xml"):
        assert (tmp_path / name).is_file(), name
    assert not (tmp_path / "run.png").exists()  # figures come after the numbers, separately
    figures = write_run_figures(tmp_path, sumo_lc.load_scenario("case2_36kmh"), r.kpis,
                                r.timeseries, r.plan)
    assert [f.name for f in figures] == ["run.png", "plan.png"]
    assert all(f.stat().st_size > 10_000 for f in figures)
    ts = pd.read_csv(tmp_path / "timeseries.csv")
    for col in ("time", "ego_x", "ego_y", "ego_heading", "ego_speed", "ego_ax", "ego_ay",
                "ref_x", "ref_y", "ref_heading", "ref_speed", "lateral_error", "steering",
                "accel_cmd", "solve_time_s", "leader_x", "leader_y", "leader_speed",
                "gap_to_leader", "ttc_leader", "lane_index", "sumo_ego_x", "sumo_ego_y"):
        assert col in ts.columns, col
    kpis = pd.read_csv(tmp_path / "kpis.csv")
    assert len(kpis) == 1 and kpis["outcome"].iloc[0] == r.kpis.outcome
    # the resolved scenario repeats the run
    again = sumo_lc.load_scenario(tmp_path / "scenario.toml")
    original = sumo_lc.load_scenario("case2_36kmh")
    assert (again.leader, again.ego, again.simulation) == (
        original.leader, original.ego, original.simulation)
    # SUMO itself loads and plays the replay
    binary = f"{sumo.SUMO_HOME}/bin/sumo"
    done = subprocess.run([binary, "-c", str(tmp_path / "replay.sumocfg"), "--end", "2"],
                          capture_output=True, text=True, check=False, timeout=60)
    assert done.returncode == 0, done.stderr


def test_lane_width_that_disagrees_with_the_network_is_refused():
    with pytest.raises(ScenarioError, match=r"3\.7.*3\.5"):
        run("case1_72kmh", ["road.lane_width=3.7"])


def test_missing_and_broken_networks_fail_clearly(tmp_path):
    with pytest.raises(SumoStartError, match=r"nope\.net\.xml"):
        run("case1_72kmh", ["road.network=nope.net.xml"])
    broken = tmp_path / "broken.net.xml"
    broken.write_text("<net><edge id='x'>")
    with pytest.raises(SumoStartError, match=r"broken\.net\.xml"):
        run("case1_72kmh", [f'road.network="{broken}"'])


def test_prefilled_traffic_is_all_on_the_road_from_the_first_step(tmp_path):
    import xml.etree.ElementTree as ET

    run("traffic_dense", ["simulation.duration=0.1"], out_dir=tmp_path)
    routes = ET.parse(tmp_path / "routes.rou.xml").getroot()
    placed = {v.get("id"): float(v.get("departPos")) for v in routes.iter("vehicle")
              if v.get("id").startswith("pre_")}
    assert len(placed) > 3
    first = ET.parse(tmp_path / "fcd.xml").getroot().find("timestep")
    seen = {v.get("id"): float(v.get("pos")) for v in first.iter("vehicle")}
    for veh_id, pos in placed.items():
        assert seen.get(veh_id) == pytest.approx(pos, abs=0.01), veh_id


def test_a_leader_that_is_not_slower_is_refused_as_plan_refuses_it():
    with pytest.raises(sumo_lc.InfeasiblePlanError, match="ego not faster than leader"):
        run("case1_72kmh", ["leader.speed=30"])


def test_prefilled_traffic_starts_at_a_safe_distance_behind_the_ego():
    """Dense both-lane traffic with lane changes (issue 13: seeds 12 and 21 rear-ended the ego
    1.3-1.9 s in, before it did anything): no background car starts closer behind it in its
    lane than it needs to slow down to the ego's speed."""
    for seed in (12, 21):
        k = run("traffic_dense", [f"simulation.seed={seed}", "traffic.lane_changes=true",
                                  "traffic.flow_lane0_vph=1500", "traffic.flow_lane1_vph=2500",
                                  "simulation.duration=6", "simulation.fcd=false"]).kpis
        assert k.outcome != "collision", (seed, k.collision_partner)
