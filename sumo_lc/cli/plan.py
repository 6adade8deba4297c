"""``sumo-lc plan`` and ``sumo-lc plot-family``: the planner alone, no simulation."""

from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
from pathlib import Path

from sumo_lc.config.scenario import TOP_LEVEL_KEYS, Scenario, load_scenario
from sumo_lc.cosim.sumo.network import load_road
from sumo_lc.errors import ScenarioError, SumoLcError
from sumo_lc.planning.config import PlannerConfig
from sumo_lc.planning.planner import plan_manoeuvre

PLAN_FIGURE_NAME = "plan.png"
FAMILY_FIGURE_NAME = "plan_family.png"
"""What ``plot-family --out`` writes by default (in the current folder, or in a folder given)."""
"""The file ``--plot DIR`` writes into an existing folder ``DIR``."""
DEFAULT_FIGURE_SUFFIX = ".png"
"""The format of ``--plot NAME`` given without an extension (matplotlib's default too)."""


_SITUATION_READS = frozenset({"road", "planner", "ego.speed", "ego.width", "ego.cg_to_front",
                              "leader.speed", "leader.width"})
PLAN_READS = _SITUATION_READS | {"name", "leader.gap"}
"""What ``sumo-lc plan`` reads: sections and keys (the name is printed, not in ``--json``)."""
PLAN_PLOT_READS = PLAN_READS | {"description", "leader.length"}
"""What ``sumo-lc plan --plot`` reads: the figure's title and the leader's box too."""
FAMILY_READS = _SITUATION_READS | {"leader.gap"}
"""What ``sumo-lc plot-family`` reads (Fig. 5 varies the gap D itself; Fig. 8 and 9 plan at
the scenario's)."""
NEVER_READ = frozenset({"planner.replan_period", "road.ego_lane", "road.target_lane",
                        "road.routes", "road.ego_route", "road.ego_vehicle",
                        "road.takeover_time", "road.takeover_position"})
"""Keys of those sections that neither reads: re-planning, lanes, routes and the takeover
happen only in a run (the plan is made in the frame of its change, whichever lanes)."""


class PlotPathError(SumoLcError):
    """A ``--plot`` file that cannot be written: unknown format, missing or unusable folder."""


def plot_target(path: Path, supported: dict[str, str], option: str = "--plot",
                default_name: str = PLAN_FIGURE_NAME) -> Path:
    """The file ``--plot PATH`` writes, checked before anything is planned.

    ``option`` names the option in the messages. An existing folder gets ``default_name``
    (:data:`PLAN_FIGURE_NAME`) inside it; a name without an extension
    gets :data:`DEFAULT_FIGURE_SUFFIX`. ``supported`` maps the extensions the figure backend
    writes (without the dot) to their descriptions (matplotlib's
    ``FigureCanvasBase.get_supported_filetypes()``). Raises :class:`PlotPathError` for another
    extension, or a folder that does not exist or is not a folder.
    """
    if path.is_dir():
        path = path / default_name
    elif not path.suffix:
        path = path.with_suffix(DEFAULT_FIGURE_SUFFIX)
    extension = path.suffix.lower().removeprefix(".")
    if extension not in supported:
        raise PlotPathError(f"{option} {path}: cannot write a '.{extension}' figure; allowed "
                            f"extensions: {', '.join(sorted(supported))}")
    parent = path.parent
    too_long = next((part for part in path.parts if len(os.fsencode(part)) > 255), None)
    if too_long is not None:
        raise PlotPathError(f"{option} {str(path)[:60]}...: the name {too_long[:30]}... is "
                            f"{len(os.fsencode(too_long))} bytes long; at most 255")
    if not parent.is_dir():
        what = "is not a folder" if parent.exists() else "does not exist"
        raise PlotPathError(f"{option} {path}: the folder {parent} {what}")
    if path.is_dir():
        raise PlotPathError(f"{option} {path}: is a folder, expected a file name")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise PlotPathError(f"{option} {path}: the folder {parent} is not writable")
    return path


def figure_formats() -> dict[str, str]:
    """The figure extensions this machine can write: matplotlib's, less ``pgf`` when its TeX
    system (``rcParams['pgf.texsystem']``, xelatex by default) is not installed."""
    import matplotlib  # only when drawing: not for --json alone
    from matplotlib.backend_bases import FigureCanvasBase

    formats = dict(FigureCanvasBase.get_supported_filetypes())
    if shutil.which(matplotlib.rcParams["pgf.texsystem"]) is None:
        formats.pop("pgf", None)
    return formats


def planning_scenario(args: argparse.Namespace, reads: frozenset[str]) -> Scenario:
    """The scenario of ``--scenario``/``--set``, refusing a ``--set`` of a known key outside
    ``reads`` (its sections and dotted keys) before any value is checked: a key the command
    ignores is the one error to fix. A scenario file's other sections describe its run and
    are left alone; unknown keys and bad values get :func:`load_scenario`'s own errors."""
    base = load_scenario(args.scenario)
    known = set(TOP_LEVEL_KEYS) | {f"{section}.{key}" for section, table in base.to_dict().items()
                                   if isinstance(table, dict) for key in table}
    for override in args.overrides:
        key = override.partition("=")[0].strip()
        if key in known and (key in NEVER_READ or (key not in reads
                                                  and key.partition(".")[0] not in reads)):
            raise ScenarioError(
                f"--set {key} has no effect on 'sumo-lc {args.command}', which reads only "
                f"{_described(reads)}: drop it, or use 'sumo-lc run'")
    scenario = base.with_overrides(args.overrides) if args.overrides else base
    if scenario.road.trigger != "leader":
        raise ScenarioError(
            f"road.trigger = {scenario.road.trigger!r}: 'sumo-lc {args.command}' plans behind "
            "the scripted [leader], and this scenario has none (the vehicle ahead comes from "
            "the traffic): use 'sumo-lc run'")
    return scenario


def _described(reads: frozenset[str]) -> str:
    sections = sorted(f"[{r}]" for r in reads if "." not in r and r not in TOP_LEVEL_KEYS)
    keys = sorted(r for r in reads if "." in r or r in TOP_LEVEL_KEYS)
    never = sorted(k for k in NEVER_READ if k.partition(".")[0] in reads)
    return ", ".join([*sections, *keys]) + (f" (not {', '.join(never)})" if never else "")


def road_planner(scenario: Scenario) -> PlannerConfig:
    """The scenario's ``[planner]`` resolved against its network's speed limit (``v_max = -1``
    takes the lane speed; an explicit one above it is refused), as the controllers resolve it
    in a run."""
    return scenario.planner.resolved(load_road(scenario.network_path).speed_limit_mps)


def cmd_plan(args: argparse.Namespace) -> int:
    """Plan the scenario's manoeuvre; print JSON or a summary; optionally plot Fig. 1-3."""
    plot_path = plot_target(args.plot, figure_formats()) if args.plot else None  # before planning
    reads = PLAN_PLOT_READS if args.plot else PLAN_READS
    scenario = planning_scenario(args, reads - {"name"} if args.json else reads)
    planner = road_planner(scenario)
    plan = plan_manoeuvre(scenario.situation, planner)
    if args.json:
        print(json.dumps(plan.to_dict(), indent=2))
    else:
        d = plan.to_dict()
        print(f"scenario {scenario.name}: v0 = {scenario.ego.speed:g} m/s, "
              f"leader {scenario.leader.speed:g} m/s at D = {scenario.leader.gap:g} m, "
              f"{plan.velocity_mode} speed, v_max = {planner.v_max:g} m/s")
        for label, key in (("P1 (collision avoidance)", "collision_avoidance"),
                           ("P2 (lane change)", "lane_change")):
            pts = "  ".join(f"({x:.2f}, {y:.2f}, {z:.2f})" for x, y, z in d[key]["control_points"])
            print(f"  {label:<25} {pts}   [x m, y m, speed m/s]")
        print(f"  kd = {plan.danger_coefficient:.3f}, reserved distance d = "
              f"{plan.circle.reserved_distance_m:.2f} m, x23 = {d['x23']:.2f} m")
        print(f"  lane-change time T = {d['lane_change_time']:.2f} s (P2), manoeuvre "
              f"{d['manoeuvre_time']:.2f} s, final speed {d['final_speed']:.2f} m/s")
        print(f"  max |a_y| = {d['max_lateral_accel']:.2f} m/s^2, max |a_x| = "
              f"{d['max_longitudinal_accel']:.2f} m/s^2, max curvature = "
              f"{d['max_curvature']:.4f} 1/m")
    if plot_path is not None:
        from sumo_lc.plots import planning as figures  # matplotlib only when drawing

        try:
            out = figures.plot_plan(plan, plot_path, leader_length_m=scenario.leader.length,
                                    leader_width_m=scenario.leader.width,
                                    title=f"{scenario.name}: {scenario.description}")
        except OSError as err:
            raise PlotPathError(f"--plot {plot_path}: cannot write: "
                                f"{err.strerror or err}") from None
        print(f"plot written to {out}", file=sys.stderr if args.json else sys.stdout)
    return 0


def cmd_plot_family(args: argparse.Namespace) -> int:
    """Fig. 5, 8 and 9: families of plans around the scenario."""
    from sumo_lc.plots import planning as figures  # the handler module stays light

    target = plot_target(args.out, figure_formats(), "--out", FAMILY_FIGURE_NAME)
    scenario = planning_scenario(args, FAMILY_READS)
    out = figures.plot_family(scenario.situation, road_planner(scenario), target)
    print(f"plot written to {out}")
    return 0
