"""The built-in controllers through the one interface, in real SUMO: the quintic baseline, a
plug-in planner, and what the registry accepts and refuses."""

from __future__ import annotations

import math

import pandas as pd
import pytest

from sumo_lc.cli.main import main
from sumo_lc.controllers.interface import Action, Controller, EgoModel
from sumo_lc.controllers.quintic import PEAK_LATERAL_ACCEL_FACTOR, quintic_duration_s
from sumo_lc.controllers.registry import (
    BUILTIN_NAMES,
    BuiltinController,
    ControllerError,
    ControllerRef,
    controller_order,
)
from sumo_lc.kpi.outcomes import Outcome
from sumo_lc.planning.quintic import quintic_lane_change

PLUGIN = "tests.controllers.example_planner:ChangeAtOnce"


@pytest.mark.parametrize("name", BUILTIN_NAMES)
def test_every_builtin_is_a_controller(name):
    controller = ControllerRef.parse(name).build()
    assert isinstance(controller, Controller)
    assert isinstance(controller.ego_model, EgoModel)
    assert ControllerRef.parse(name).builtin is BuiltinController(name)


def test_parsing_imports_nothing_and_refuses_what_names_nothing():
    assert ControllerRef.parse(" quintic ").name == "quintic"
    assert ControllerRef.parse("pkg.mod:Cls").builtin is None
    with pytest.raises(ControllerError, match="one of bezier-variable"):
        ControllerRef.parse("nope")
    with pytest.raises(ControllerError, match="cannot import"):
        ControllerRef.parse("nope.nope:X").build()


def test_controller_order_puts_builtins_first():
    assert controller_order(["z:Z", "sumo-lc2013", "quintic", "bezier-variable"]) == [
        "bezier-variable", "quintic", "sumo-lc2013", "z:Z"]


@pytest.mark.parametrize("lane_width, ay_max", [(3.5, 4.0), (3.5, 1.0), (3.2, 2.5)])
def test_quintic_duration_meets_ay_max_exactly(lane_width, ay_max):
    duration = quintic_duration_s(lane_width, ay_max, time_min_s=0.5)
    move = quintic_lane_change(20.0, duration, lateral_m=lane_width, dt_s=0.001, tail_s=0.0)
    # the lateral part of the move peaks at ay_max (the closed form 10/sqrt(3) W/T^2)
    y = move.y_m
    ydd = (y[2:] - 2 * y[1:-1] + y[:-2]) / 0.001**2
    assert abs(ydd).max() == pytest.approx(ay_max, rel=1e-3)
    assert PEAK_LATERAL_ACCEL_FACTOR * lane_width / duration**2 == pytest.approx(ay_max)


def test_quintic_duration_respects_time_min():
    assert quintic_duration_s(3.5, 15.0, time_min_s=2.0) == 2.0


@pytest.mark.parametrize("name, seed", [("case1_72kmh", 0), ("traffic_dense", 3)])
def test_quintic_controller_completes_with_the_same_mpc(run_case, name, seed):
    r = run_case(name, f"simulation.seed={seed}", "simulation.fcd=false",
                 controller="quintic")
    k = r.kpis
    assert k.outcome == "completed" and k.controller == "quintic"
    assert k.rms_lateral_error_m < 0.05  # tracked by the MPC like the Bezier plans
    assert k.planned_manoeuvre_time_s == pytest.approx(
        quintic_duration_s(3.5, 4.0, 1.0))
    assert not math.isnan(k.lane_change_start_s)


def test_a_plugin_runs_through_the_same_loop(run_case):
    r = run_case("case1_72kmh", "simulation.fcd=false", controller=PLUGIN)
    assert r.kpis.outcome == "completed" and r.kpis.controller == PLUGIN
    assert r.kpis.max_pose_discrepancy_m < 1e-9


@pytest.mark.slow  # a real two-seed sweep with worker processes
def test_quintic_and_a_plugin_in_a_sweep_and_its_report(tmp_path, sweep_cli):
    """A user's planner runs in sweep workers (built once per worker) beside the built-ins,
    and the report lists every controller, built-ins first."""
    out = tmp_path / "sweep"
    assert sweep_cli(out, "--controller", PLUGIN, "--controller", "quintic",
                     "--controller", "bezier-variable", scenario="case1_72kmh",
                     seeds="0-1") == 0
    runs = pd.read_csv(out / "runs.csv")
    assert len(runs) == 6 and set(runs["outcome"]) == {"completed"}
    assert main(["report", str(out), "--no-plots", "--bootstrap-resamples", "50"]) == 0
    summary = pd.read_csv(out / "summary.csv")
    assert summary["controller"].tolist() == ["bezier-variable", "quintic", PLUGIN]


def test_a_controller_that_gives_up_ends_the_run_with_its_reason(run_case):
    k = run_case("case1_72kmh", "simulation.fcd=false",
                 controller="tests.controllers.example_planner:GivesUp").kpis
    assert k.outcome == "infeasible_plan" and k.outcome_detail == "no plan for this situation"


def test_a_controller_may_not_claim_an_outcome_of_the_motion():
    with pytest.raises(ValueError, match="the other outcomes come from the recorded motion"):
        Action.give_up(Outcome.COMPLETED, "done")


def test_any_controller_sumo_lc_drives_runs_in_either_world_sumo_models_in_their_own(load_case):
    from sumo_lc.controllers.interface import EgoModel
    from sumo_lc.controllers.registry import ControllerError, ControllerRef, resolve
    from sumo_lc.controllers.sumo_models import traffic_world
    from sumo_lc.kpi.outcomes import World

    assert traffic_world("auto", EgoModel.PLANT) is World.SUBLANE
    assert traffic_world("auto", EgoModel.SUMO_LC2013) is World.LC2013
    assert traffic_world("lc2013-no-sublane", EgoModel.PLANT) is World.LC2013
    assert traffic_world("sublane-sl2015", EgoModel.SUMO_LC2013) is None
    assert traffic_world("lc2013-no-sublane", EgoModel.SUMO_SL2015) is None
    ref = ControllerRef.parse("quintic@lc2013-no-sublane")
    assert (ref.base, ref.world, ref.builtin.value) == ("quintic", "lc2013-no-sublane", "quintic")
    _, scenario = resolve(load_case("case1_72kmh"), ref)
    assert scenario.simulation.world == "lc2013-no-sublane"
    with pytest.raises(ControllerError, match="'@moon' is no traffic world"):
        ControllerRef.parse("quintic@moon")
    with pytest.raises(ControllerError, match="SUMO runs its LC2013 ego only in lc2013"):
        resolve(load_case("case1_72kmh", "simulation.world=sublane-sl2015"), "sumo-lc2013")
    with pytest.raises(ControllerError, match=r"contradicts simulation\.world"):
        resolve(load_case("case1_72kmh", "simulation.world=sublane-sl2015"),
                "quintic@lc2013-no-sublane")
