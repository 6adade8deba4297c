"""The figures a reader trusts: circles drawn as circles (equal aspect), every axis labelled
with its unit, the run's panels spanning the run, target-lane vehicles shown, the R79 a_y
beside the raw one, the report's CDF from 0 and its legend in grid order, collision-rate
markers not clipped, both tracked paths visible."""

from __future__ import annotations

import math
from collections.abc import Iterator
from types import SimpleNamespace

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
import pytest
from matplotlib.patches import Circle

from sumo_lc.config.scenario import load_scenario
from sumo_lc.kpi.outcomes import Outcome, RowStatus
from sumo_lc.planning.planner import plan_manoeuvre
from sumo_lc.plots.planning import family_figure, plan_figure
from sumo_lc.plots.run import _apart, _segments_by_id, _take, run_figure
from sumo_lc.plots.tracking import tracking_figure
from sumo_lc.report import plots as report_plots
from sumo_lc.report.frames import main_kpis
from sumo_lc.report.tables import build_report

FLOW = "traffic.flow_lane1_vph"


@pytest.fixture
def figures() -> Iterator[list[plt.Figure]]:
    """Figures made by a test, closed after it."""
    made: list[plt.Figure] = []
    yield made
    for fig in made:
        plt.close(fig)


def _axis_labels(fig: plt.Figure) -> list[str]:
    """Every non-empty x and y axis label of the figure (twin axes included; 3-D z too)."""
    out = []
    for ax in fig.axes:
        out += [ax.get_xlabel(), ax.get_ylabel()]
        if hasattr(ax, "get_zlabel"):
            out.append(ax.get_zlabel())
    return [s for s in out if s]


def _assert_units(fig: plt.Figure) -> None:
    labels = _axis_labels(fig)
    assert labels
    bad = [s for s in labels if not s.rstrip().endswith("]")]
    assert not bad, f"axis labels without a [unit]: {bad}"


def _circle_axes(fig: plt.Figure) -> list[plt.Axes]:
    return [ax for ax in fig.axes if any(isinstance(p, Circle) for p in ax.patches)]


def test_the_plan_draws_its_safety_circle_as_a_circle(figures):
    scenario = load_scenario("case1_72kmh")
    plan = plan_manoeuvre(scenario.situation, scenario.planner)
    fig = plan_figure(plan, title="case 1")
    figures.append(fig)
    with_circle = _circle_axes(fig)
    assert len(with_circle) == 2  # Fig. 2 and its close-up
    for ax in with_circle:
        assert ax.get_aspect() == 1.0
    _assert_units(fig)


def test_the_family_marks_circles_in_the_legend_and_the_infeasible_member(figures):
    scenario = load_scenario("case1_72kmh")
    fig = family_figure(scenario.situation, scenario.planner)
    figures.append(fig)
    fig5, fig8, _ = fig.axes
    assert _circle_axes(fig) == [fig5] and fig5.get_aspect() == 1.0
    assert sum(isinstance(p, Circle) for p in fig5.patches) == 3
    legend = [t.get_text() for t in fig5.get_legend().get_texts()]
    assert any("safety circle" in t for t in legend)
    members = [t.get_text() for t in fig8.get_legend().get_texts()]
    infeasible = [t for t in members if "infeasible" in t]
    assert len(infeasible) == 1 and "x23 = 50.9 m" in infeasible[0] and "Km" in infeasible[0]
    assert any(line.get_marker() == "X" for line in fig8.lines)
    _assert_units(fig)


def test_the_run_figure(short_runs, figures):
    ts = pd.read_csv(short_runs["dense"] / "timeseries.csv")
    fig = run_figure(ts, title="dense")
    figures.append(fig)
    _assert_units(fig)
    t0, t1 = float(ts["time"].iloc[0]), float(ts["time"].iloc[-1])
    time_axes = [ax for ax in fig.axes if ax.get_xlabel() == "time [s]"]
    assert len(time_axes) == 6
    for ax in time_axes:  # every time panel spans the run, (f) too
        assert ax.get_xlim() == pytest.approx((t0, t1))
    titles = {ax.get_title().split(")")[0] + ")": ax for ax in fig.axes if ax.get_title()}
    f, g = titles["(f)"], titles["(g)"]
    twins = [ax for ax in fig.axes if ax is not f and ax.bbox.bounds == f.bbox.bounds]
    assert f.get_ylabel() == "gap [m]" and [a.get_ylabel() for a in twins] == ["TTC [s]"]
    names = [t.get_text() for t in g.get_legend().get_texts()]
    assert "gap, target-lane leader (ahead)" in names
    assert "gap, target-lane follower (behind)" in names
    drawn = [line for line in g.lines if np.isfinite(line.get_ydata()).any()]
    assert drawn, "no target-lane vehicle drawn"
    assert len(g.lines) == 2  # one line per role, broken between two vehicles
    seen = set(ts["target_leader_id"].dropna()) | set(ts["target_follower_id"].dropna())
    assert seen and {t.get_text() for t in g.texts} == seen  # each one's id, written once
    ay = [t.get_text() for t in titles["(c)"].get_legend().get_texts()]
    assert "ego, from positions (raw)" in ay and "ego, R79 filter (0.5 Hz)" in ay


def _runs() -> pd.DataFrame:
    rows = []
    for flow in (1200, 0, 600):  # out of order on purpose
        for controller, ttc in (("bezier-variable", 1.0), ("sumo-lc2013", 2.5)):
            for seed in range(4):
                outcome = Outcome.COLLISION if seed == 0 and flow == 1200 else Outcome.COMPLETED
                rows.append({
                    "job_id": f"{flow}-{controller}-{seed}", "scenario": "s",
                    "grid_id": f"{FLOW}={flow}", FLOW: flow, "controller": controller,
                    "seed": seed, "status": RowStatus.OK.value, "outcome": outcome.value,
                    "error": "", "world": "w", "min_ttc_leader_s": ttc + 0.1 * seed,
                    "max_abs_ay_mps2": 1.5, "lane_change_duration_s": 3.0 + 0.1 * seed,
                    "job_wall_time_s": 1.0})
    return pd.DataFrame(rows)


@pytest.fixture(scope="module")
def report():
    return build_report(_runs(), seed=1, n_resamples=100)


def test_report_figures_have_units(report, figures):
    kpis = main_kpis(report)
    for fig in (report_plots.kpi_boxplots_figure(report, kpis),
                report_plots.ttc_cdf_figure(report),
                report_plots.collision_rate_figure(report),
                report_plots.kpi_vs_grid_figure(report, FLOW, kpis)):
        figures.append(fig)
        _assert_units(fig)
        assert len(fig.legends) == 1  # one legend for the figure, none per panel
        assert all(ax.get_legend() is None for ax in fig.axes)
    assert figures[-1].axes[-1].get_xlabel() == f"{FLOW} [veh/h]"


def test_the_ttc_cdf_starts_at_zero_and_lists_grid_points_in_order(report, figures):
    fig = report_plots.ttc_cdf_figure(report)
    figures.append(fig)
    (ax,) = fig.axes
    assert ax.get_xlim()[0] == 0.0 and ax.get_ylim()[0] == 0.0
    curves = [line for line in ax.lines if line.get_drawstyle().startswith("steps")]
    assert len(curves) == 6
    for line in curves:
        x, y = line.get_data()
        assert (x[0], y[0]) == (0.0, 0.0)  # from 0, not from 1/n
        assert y[-1] == 1.0
    names = [t.get_text() for t in fig.legends[0].get_texts()]
    flows = [int(n.rsplit("=", 1)[1]) for n in names if "=" in n]
    assert flows == sorted(flows) == [0, 0, 600, 600, 1200, 1200]


def test_collision_rate_markers_are_not_clipped(report, figures):
    fig = report_plots.collision_rate_figure(report)
    figures.append(fig)
    (ax,) = fig.axes
    markers = [line for line in ax.lines if line.get_marker() == "o"]
    assert markers and all(not line.get_clip_on() for line in markers)
    assert ax.get_ylim()[0] < 0.0 < 1.0 < ax.get_ylim()[1]


def _tracking(speed: float, shift: float) -> SimpleNamespace:
    t = np.arange(0.0, 4.0 + 1e-9, 0.02)
    x = speed * t
    y = 3.5 / (1 + np.exp(-(x - 30.0 - shift) / 5.0))
    frame = pd.DataFrame({"time": t, "ego_x": x, "ego_y": y, "ref_x": x, "ref_y": y,
                          "ego_ay": 0 * t, "ref_ay": 0 * t, "ego_speed": speed + 0 * t,
                          "ref_speed": speed + 0 * t, "ego_ax": 0 * t, "ref_ax": 0 * t,
                          "lateral_error": 0 * t})
    return SimpleNamespace(timeseries=frame)


def test_the_track_plot_shows_both_paths(figures):
    fig = tracking_figure({"variable speed": _tracking(20.0, 0.0),
                           "constant speed": _tracking(19.0, 0.0)}, lane_width_m=3.5)
    figures.append(fig)
    ax_xy = fig.axes[0]
    marked = [line for line in ax_xy.lines if line.get_linestyle() == "None"]
    assert [line.get_marker() for line in marked] == ["o", "s"]  # one marker set each
    assert marked[1].get_zorder() > marked[0].get_zorder()  # the later one on top
    assert len(marked[0].get_xdata()) == 5 and not math.isclose(  # one a second, t = 0..4 s
        marked[0].get_xdata()[1], marked[1].get_xdata()[1])
    _assert_units(fig)


def _overlap(a, b) -> bool:
    return a.x0 < b.x1 and b.x0 < a.x1 and a.y0 < b.y1 and b.y0 < a.y1


def test_the_box_plots_title_clears_their_legend(report, figures):
    fig = report_plots.kpi_boxplots_figure(report, main_kpis(report))
    figures.append(fig)
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    title = fig._suptitle.get_window_extent(renderer)
    assert not _overlap(title, fig.legends[0].get_window_extent(renderer))


def test_kpi_vs_grid_with_one_run_a_point_draws_no_band_and_no_hidden_line(figures):
    """Two controllers with equal values, one seed per grid point: no band (one run says
    nothing of a spread; its Wilson interval spans 0-0.8), and both lines visible."""
    runs = _runs()
    runs = runs[runs["seed"] == 1].assign(min_ttc_leader_s=2.0)
    fig = report_plots.kpi_vs_grid_figure(build_report(runs, seed=1, n_resamples=10), FLOW,
                                          ("min_ttc_leader_s",))
    figures.append(fig)
    for ax in fig.axes:
        bands = [c for c in ax.collections if c.get_paths()]
        assert all(len(p.vertices) == 0 for c in bands for p in c.get_paths()), ax.get_ylabel()
        a, b = [line for line in ax.lines if line.get_label() in ("bezier-variable",
                                                                   "sumo-lc2013")]
        np.testing.assert_array_equal(a.get_ydata(), b.get_ydata())
        assert not np.array_equal(a.get_xdata(), b.get_xdata())  # shifted apart
        assert (a.get_marker(), a.get_linestyle()) != (b.get_marker(), b.get_linestyle())
    assert "none where a point has one run" in " ".join(
        t.get_text() for t in fig.legends[0].get_texts())


def test_the_animation_labels_its_overview_and_keeps_ids_inside(short_runs):
    from sumo_lc.plots.animation import VIEW_RANGE_M, build_figure, load_run

    data = load_run(short_runs["dense"])
    fig = build_figure(data, blit=False)
    try:
        view = fig.overview
        assert view.ax.get_xlabel() == "x relative to the ego [m]"
        view.labels.show(["traffic_lane1.12345"], np.array([[VIEW_RANGE_M - 1.0, 0.0]]))
        fig.fig.canvas.draw()
        offset = view.ax.transData.transform(view.labels.collection.get_offsets()[0])
        extent = view.labels.collection.get_paths()[0].get_extents()
        assert offset[0] + extent.x1 <= view.ax.bbox.x1 + 0.5
    finally:
        plt.close(fig.fig)


def test_a_role_line_is_broken_between_two_vehicles() -> None:
    ids = pd.Series(["a", "a", None, "b", "b", "c"])
    stretches = [rows for _, rows in _segments_by_id(ids)]
    rows = _apart(stretches)
    assert rows.tolist() == [0, 1, -1, 3, 4, -1, 5]
    y = _take(np.array([1.0, 2.0, 3.0, 4.0, 5.0, 6.0]), rows)
    assert np.array_equal(y, [1.0, 2.0, np.nan, 4.0, 5.0, np.nan, 6.0], equal_nan=True)
