"""`sumo-lc list`, `plan` and `plot-family` through the real entry point."""

import json
import subprocess
import sys

from sumo_lc.cli.main import main


def test_list_shows_every_scenario_on_one_line(capsys):
    assert main(["list"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert any(line.startswith("case1_72kmh ") for line in lines)
    assert all(line.strip() for line in lines)


def test_plan_json_has_the_documented_keys(capsys):
    assert main(["plan", "--scenario", "case1_72kmh", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    for key in ("lane_change_time", "x23", "max_lateral_accel", "max_longitudinal_accel",
                "max_curvature"):
        assert isinstance(data[key], float)
    for curve in ("collision_avoidance", "lane_change"):
        pts = data[curve]["control_points"]
        assert len(pts) == 4 and all(len(p) == 3 for p in pts)
    assert data["collision_avoidance"]["control_points"][0] == [0.0, 0.0, 20.0]
    assert data["lane_change"]["control_points"][3][1] == 3.5


def test_plan_summary_and_plot(tmp_path, capsys):
    out = tmp_path / "plan.png"
    assert main(["plan", "--scenario", "case2_36kmh", "--set", "planner.velocity_mode=constant",
                 "--plot", str(out)]) == 0
    text = capsys.readouterr().out
    assert "constant speed" in text and "lane-change time" in text
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_plot_family_writes_a_png(tmp_path):
    out = tmp_path / "family.png"
    assert main(["plot-family", "--scenario", "case1_72kmh", "--out", str(out)]) == 0
    assert out.stat().st_size > 10_000


def test_infeasible_plan_is_one_line_and_non_zero(capsys):
    code = main(["plan", "--scenario", "case1_72kmh", "--set", "leader.gap=12"])
    err = capsys.readouterr().err
    assert code != 0
    assert err.count("\n") == 1 and "infeasible plan" in err and "Eq. 13" in err


def test_unknown_scenario_and_key_are_one_line_errors(capsys):
    assert main(["plan", "--scenario", "nope"]) != 0
    assert "Available:" in capsys.readouterr().err
    assert main(["plan", "--scenario", "case1_72kmh", "--set", "ego.sped=3"]) != 0
    assert "Did you mean 'speed'" in capsys.readouterr().err


def test_console_script_runs_without_traceback():
    result = subprocess.run([sys.executable, "-m", "sumo_lc.cli.main", "plan", "--scenario",
                             "nope"],
                            capture_output=True, text=True, check=False)
    assert result.returncode == 2
    assert "Traceback" not in result.stderr and result.stderr.startswith("sumo-lc: error:")


def test_track_refuses_a_speed_mode_it_would_ignore(capsys):
    assert main(["track", "--scenario", "case1_72kmh", "--set",
                 "planner.velocity_mode=constant"]) == 2
    assert "tracks both speed modes" in capsys.readouterr().err


def test_plan_at_highway_speed_takes_the_road_limit(capsys):
    """highway_120kmh: planner.v_max = -1 takes highway.net.xml's 36.11 m/s (130 km/h)."""
    assert main(["plan", "--scenario", "highway_120kmh"]) == 0
    assert "v0 = 33.333 m/s, leader 25 m/s at D = 67 m, variable speed, v_max = 36.11 m/s" in (
        capsys.readouterr().out)
    # the case: v0 within 1 % of v_max = 25 m/s plans (it was an SLSQP failure)
    assert main(["plan", "--scenario", "case1_72kmh", "--set", "ego.speed=24.8", "--set",
                 "leader.gap=40", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    speeds = [p[2] for c in ("collision_avoidance", "lane_change")
              for p in data[c]["control_points"]]
    assert speeds[:2] == [24.8, 24.8] and max(speeds) <= 25.0 + 1e-9
