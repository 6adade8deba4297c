"""Sweep specs: parsing seeds and grids, planning jobs, validating everything up front."""

from __future__ import annotations

from pathlib import Path

import pytest

from sumo_lc.cli.main import main
from sumo_lc.sweep.spec import (
    GridAxis,
    GridPoint,
    SweepError,
    SweepSpec,
    grid_points,
    parse_grid_axis,
    parse_seeds,
    plan_sweep,
)


@pytest.mark.parametrize(("text", "seeds"), [
    ("0-4", (0, 1, 2, 3, 4)), ("1,5,9", (1, 5, 9)), ("0-2,20-21", (0, 1, 2, 20, 21)),
    ("7", (7,)), ("3,1,2-3", (1, 2, 3)), (" 0 - 1 ", (0, 1)),
])
def test_parse_seeds(text: str, seeds: tuple[int, ...]) -> None:
    assert parse_seeds(text) == seeds


@pytest.mark.parametrize("text", ["", "a", "5-2", "1,,2", "-1", "0-", f"0-{2**31}"])
def test_parse_seeds_rejects(text: str) -> None:
    with pytest.raises(SweepError, match="--seeds"):
        parse_seeds(text)


def test_grid_axes_parse_as_toml_values_and_multiply() -> None:
    flow = parse_grid_axis("traffic.flow_lane1_vph=0,600,1200")
    mode = parse_grid_axis("planner.velocity_mode=variable,constant")
    assert flow == GridAxis("traffic.flow_lane1_vph", (0, 600, 1200))
    assert mode.values == ("variable", "constant")
    points = grid_points([flow, mode])
    assert len(points) == 6
    assert points[1].grid_id == "traffic.flow_lane1_vph=0;planner.velocity_mode=constant"
    assert grid_points([]) == (GridPoint(),)
    assert GridPoint().grid_id == "base"
    for bad in ("leader.gap", "leader.gap=", "=1,2"):
        with pytest.raises(SweepError, match="--grid"):
            parse_grid_axis(bad)
    with pytest.raises(SweepError, match="--seeds"):
        parse_grid_axis("simulation.seed=1,2")
    with pytest.raises(SweepError, match="twice"):
        grid_points([flow, flow])


def test_plan_orders_jobs_seed_major_with_stable_distinct_ids() -> None:
    spec = SweepSpec(("case2_36kmh",), (0, 1), ("bezier-variable", "sumo-sl2015"),
                     (parse_grid_axis("leader.gap=25,30"),))
    plan = plan_sweep(spec)
    assert len(plan.jobs) == 8 and len(plan.cases) == 2
    assert [j.seed for j in plan.jobs] == [0] * 4 + [1] * 4
    assert len({j.job_id for j in plan.jobs}) == 8
    assert plan.cases[1].scenario.leader.gap == 30
    assert [j.job_id for j in plan_sweep(spec).jobs] == [j.job_id for j in plan.jobs]


def test_every_problem_is_reported_at_once_before_anything_runs(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "never"
    code = main(["sweep", "--scenario", "case2_36kmh", "--scenario", "no_such_case",
                 "--seeds", "0-1", "--controller", "bezier-magic",
                 "--grid", "leader.gap=30,-5", "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 2
    assert err.count("\n") == 1, err  # one message
    assert "no_such_case" in err and "bezier-magic" in err and "leader.gap" in err
    assert not out.exists()


def test_scheduler_needs_the_dask_executor(
    tmp_path: Path, sweep_cli, capsys: pytest.CaptureFixture[str]
) -> None:
    assert sweep_cli(tmp_path / "s", "--scheduler", "tcp://127.0.0.1:1") == 2
    assert "--executor dask" in capsys.readouterr().err
    assert not (tmp_path / "s").exists()


def test_every_shipped_scenario_compares_every_builtin_controller_in_one_sweep():
    """The closed-loop scenarios (cut_in sets planner.replan_period) plan with the baselines:
    the file's period is the Bezier controllers' closed loop; the command line's is refused
    for a controller that does not re-plan."""
    from sumo_lc.config.resources import scenarios_dir
    from sumo_lc.controllers.registry import BUILTIN_NAMES

    names = sorted(p.stem for p in scenarios_dir().glob("*.toml"))
    assert "cut_in" in names
    for name in names:
        plan = plan_sweep(SweepSpec(scenarios=(name,), seeds=(0,), controllers=BUILTIN_NAMES))
        assert {job.controller for job in plan.jobs} >= set(BUILTIN_NAMES)
    cut_in = plan_sweep(SweepSpec(scenarios=("cut_in",), seeds=(0,),
                                  controllers=("bezier-variable", "quintic")))
    assert cut_in.cases[0].scenario.planner.replan_period == 0.2
    with pytest.raises(SweepError, match="has no effect on the controller quintic"):
        plan_sweep(SweepSpec(scenarios=("cut_in",), seeds=(0,), controllers=("quintic",),
                             overrides=("planner.replan_period=0.3",)))


def test_grid_values_split_at_commas_outside_quotes():
    axis = parse_grid_axis('description="a,b",c')
    assert axis.values == ("a,b", "c")
    assert parse_grid_axis("leader.gap=25,30").values == (25, 30)
    with pytest.raises(SweepError, match="a quote"):
        parse_grid_axis('description="a,b')
