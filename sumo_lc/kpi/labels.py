"""One table of names -> label and unit, for every figure and table that shows a quantity.

Names are those of the data: every :class:`~sumo_lc.kpi.run.RunKpis` field (the columns of
``kpis.csv`` and of a sweep's ``runs.csv``), every column of a run's ``timeseries.csv``, a few
derived quantities the figures draw (:data:`DERIVED`), and every scenario key
(``section.key``, e.g. ``traffic.flow_lane1_vph``), whose unit and meaning come from the
key's field declaration (:func:`sumo_lc.config.fields.spec_of`), not from this table.

Units are SI, written as the project writes them (``m/s^2``); ``-`` is dimensionless, ``""``
a text or categorical value. :func:`axis_label` is what a figure puts on an axis:
``"min TTC to the leader [s]"``. A name the table does not know (a column of an older runs
table) is shown as itself with the unit its suffix says (``_s``, ``_m``, ``_mps``, ...);
``tests/plots/test_labels.py`` checks that every ``RunKpis`` field and timeseries column is in
the table, so the table cannot drift from the data.
"""

from __future__ import annotations

import dataclasses
import functools

from sumo_lc.config.fields import spec_of
from sumo_lc.config.sections import SECTIONS


@dataclasses.dataclass(frozen=True)
class Quantity:
    """How a named quantity is shown: a short label, its unit, and (optionally) a longer
    explanation."""

    label: str
    unit: str
    doc: str = ""


_Q = Quantity

KPIS: dict[str, Quantity] = {
    "scenario": _Q("scenario", ""),
    "seed": _Q("traffic seed", "-"),
    "controller": _Q("controller", ""),
    "world": _Q("traffic world", "", "what SUMO's background drivers run with"),
    "outcome": _Q("outcome", ""),
    "collision_partner": _Q("collision partner", ""),
    "collision_check": _Q("collision check", "",
                          "which check fired: overlap (oriented rectangles), sumo or both"),
    "outcome_detail": _Q("why the run ended so", ""),
    "origin_lane": _Q("origin lane", "-", "SUMO's lane index, 0 = rightmost"),
    "target_lane": _Q("target lane", "-", "origin + 1: a change to the left, origin - 1: "
                      "to the right"),
    "lane_choice": _Q("why that target lane", "",
                      "fixed, overtake_left, keep_right, only_choice or mandatory"),
    "trigger_time_s": _Q("trigger time", "s", "when the controller committed to the change"),
    "lane_change_start_s": _Q("lane-change start", "s"),
    "lane_change_crossing_s": _Q("lane-change crossing", "s",
                                 "when the ego's centre crosses into the target lane"),
    "lane_change_end_s": _Q("lane-change end", "s"),
    "lane_change_duration_s": _Q("lane-change duration", "s"),
    "planned_manoeuvre_time_s": _Q("planned manoeuvre time", "s", "P1 + P2 of a Bezier plan"),
    "lane_change_distance_m": _Q("lane-change distance", "m"),
    "lane_end_clearance_m": _Q("least distance to the end of the ego's lane", "m",
                               "its footprint while in that lane; negative: past it"),
    "max_abs_ay_mps2": _Q("max |a_y|", "m/s^2", "from positions, unfiltered"),
    "max_abs_ax_mps2": _Q("max |a_x|", "m/s^2", "from positions, unfiltered"),
    "max_abs_ay_r79_mps2": _Q("max |a_y| (R79)", "m/s^2",
                              "4th-order Butterworth low-pass at 0.5 Hz, as UN R79"),
    "max_abs_lateral_jerk_mps3": _Q("max |lateral jerk|", "m/s^3"),
    "max_abs_longitudinal_jerk_mps3": _Q("max |longitudinal jerk|", "m/s^3"),
    "max_abs_lateral_jerk_r79_mps3": _Q("max |lateral jerk| (R79)", "m/s^3",
                                        "500 ms moving average, as UN R79"),
    "max_abs_manoeuvre_ay_mps2": _Q("max |manoeuvre a_y|", "m/s^2",
                                    "a_y less the road's part v^2 kappa_r / (1 - kappa_r d)"),
    "max_abs_manoeuvre_ay_r79_mps2": _Q("max |manoeuvre a_y| (R79)", "m/s^2",
                                        "the manoeuvre's part through the R79 low-pass"),
    "max_abs_plan_ay_mps2": _Q("max planned |a_y|", "m/s^2",
                               "the reference the MPC tracked, road curvature included"),
    "max_abs_plan_manoeuvre_ay_mps2": _Q("max planned |manoeuvre a_y|", "m/s^2",
                                         "the reference's a_y less the road's part"),
    "ax_excess_time_s": _Q("time |a_x| > ax_max", "s", "driven motion, from positions"),
    "ax_excess_max_mps2": _Q("max |a_x| above ax_max", "m/s^2", "driven motion, from positions"),
    "ay_excess_time_s": _Q("time |a_y| > min(mu g, ay_max)", "s",
                           "driven motion, from positions"),
    "ay_excess_max_mps2": _Q("max |a_y| above min(mu g, ay_max)", "m/s^2",
                             "driven motion, from positions"),
    "speed_excess_time_s": _Q("time speed > v_max", "s", "driven motion, from positions"),
    "speed_excess_max_mps": _Q("max speed above v_max", "m/s", "driven motion, from positions"),
    "plan_ax_excess_time_s": _Q("time planned |a_x| > ax_max", "s",
                                "the reference the MPC tracked"),
    "plan_ax_excess_max_mps2": _Q("max planned |a_x| above ax_max", "m/s^2",
                                  "the reference the MPC tracked"),
    "plan_ay_excess_time_s": _Q("time planned |a_y| > min(mu g, ay_max)", "s",
                                "the reference the MPC tracked"),
    "plan_ay_excess_max_mps2": _Q("max planned |a_y| above min(mu g, ay_max)", "m/s^2",
                                  "the reference the MPC tracked"),
    "plan_speed_excess_time_s": _Q("time planned speed > v_max", "s",
                                   "the reference the MPC tracked"),
    "plan_speed_excess_max_mps": _Q("max planned speed above v_max", "m/s",
                                    "the reference the MPC tracked"),
    "rms_lateral_error_m": _Q("RMS lateral error", "m"),
    "max_lateral_error_m": _Q("max lateral error", "m"),
    "rms_speed_error_mps": _Q("RMS speed error", "m/s"),
    "min_ttc_leader_s": _Q("min TTC to the leader", "s", "1-D, while overlapping laterally"),
    "min_ttc_2d_leader_s": _Q("min 2-D TTC to the leader", "s",
                              "oriented boxes at constant velocity"),
    "min_gap_m": _Q("min gap to the leader", "m"),
    "min_ttc_target_lane_s": _Q("min TTC in the target lane", "s"),
    "min_ttc_2d_target_lane_s": _Q("min 2-D TTC in the target lane", "s"),
    "min_time_gap_s": _Q("min time gap to the leader", "s", "bumper-to-bumper gap / speed"),
    "min_time_headway_s": _Q("min time headway", "s", "front-to-front distance / speed"),
    "max_drac_mps2": _Q("max DRAC", "m/s^2", "deceleration rate to avoid a crash"),
    "max_drac_target_follower_mps2": _Q("max DRAC of the target-lane follower", "m/s^2"),
    "max_decel_others_mps2": _Q("strongest deceleration of others", "m/s^2"),
    "pet_s": _Q("PET", "s", "post-encroachment time against the target-lane follower"),
    "pet_cut_off": _Q("PET cut off", "", "recording stopped before the follower arrived"),
    "ssm_min_ttc_s": _Q("SUMO SSM min TTC", "s"),
    "ssm_conflicts": _Q("SUMO SSM conflicts", "count"),
    "emergency_brakings_ego": _Q("emergency brakings involving the ego", "count"),
    "emergency_brakings_all": _Q("emergency brakings (all)", "count"),
    "max_pose_discrepancy_m": _Q("max |SUMO - plant| position", "m"),
    "mpc_solve_time_median_s": _Q("MPC solve time, median", "s"),
    "mpc_solve_time_p99_s": _Q("MPC solve time, p99", "s"),
    "mpc_solve_time_max_s": _Q("MPC solve time, max", "s"),
    "mpc_fallbacks": _Q("MPC fallbacks", "count"),
    "mpc_qp_failures": _Q("QP failures", "count", "steps the QP solver did not solve"),
    "plan_time_s": _Q("planning time", "s"),
    "v_max_mps": _Q("speed limit of the plan", "m/s", "planner.v_max resolved"),
    "max_decel_before_crossing_mps2": _Q("max deceleration before the crossing", "m/s^2",
                                         "what keeping the lane cost"),
    "replans": _Q("re-plans", "count"),
    "replan_time_median_s": _Q("re-plan time, median", "s"),
    "replan_time_p99_s": _Q("re-plan time, p99", "s"),
    "monitor_speed_replans": _Q("monitor: speed re-plans", "count"),
    "monitor_cancels": _Q("monitor: cancels", "count"),
    "monitor_aborts": _Q("monitor: aborts", "count"),
    "monitor_emergency_brakes": _Q("monitor: emergency brakes", "count"),
    "monitor_vetoes": _Q("monitor: changes not started", "count"),
    "wish_to_start_s": _Q("first wish to change to the start", "s"),
    "gaps_considered": _Q("gaps considered", "count"),
    "gap_rechoices": _Q("gaps re-chosen", "count"),
    "planning_failures": _Q("planning attempts without a plan", "count"),
    "simulated_time_s": _Q("simulated time", "s"),
    "loop_wall_time_s": _Q("control-loop wall time", "s"),
    "wall_time_s": _Q("run wall time", "s"),
    "real_time_factor": _Q("real-time factor", "-",
                           "simulated seconds per wall second of the control loop"),
}
"""Every :class:`~sumo_lc.kpi.run.RunKpis` field."""

TIMESERIES: dict[str, Quantity] = {
    "time": _Q("time", "s"),
    "phase": _Q("phase", ""),
    "note": _Q("controller's note", "", "what it does and why: its decisions"),
    "qp_status": _Q("QP status", "", "what the MPC's QP solver reported"),
    "ego_x": _Q("ego x", "m", "plant's CoM, network coordinates"),
    "ego_y": _Q("ego y", "m", "plant's CoM, network coordinates"),
    "ego_heading": _Q("ego heading", "rad"),
    "ego_speed": _Q("ego speed", "m/s"),
    "ego_vx": _Q("ego longitudinal velocity", "m/s", "body frame"),
    "ego_vy": _Q("ego lateral velocity", "m/s", "body frame"),
    "ego_yaw_rate": _Q("ego yaw rate", "rad/s"),
    "ego_ax": _Q("ego a_x", "m/s^2", "body frame, the plant's"),
    "ego_ay": _Q("ego a_y", "m/s^2", "body frame, the plant's"),
    "ego_steering": _Q("road-wheel angle", "rad"),
    "ego_accel": _Q("actuator acceleration", "m/s^2"),
    "ref_x": _Q("reference x", "m"),
    "ref_y": _Q("reference y", "m"),
    "ref_heading": _Q("reference heading", "rad"),
    "ref_speed": _Q("reference speed", "m/s"),
    "ref_ax": _Q("reference a_x", "m/s^2"),
    "ref_ay": _Q("reference a_y", "m/s^2"),
    "lateral_error": _Q("lateral error", "m", "ego minus reference, + towards the target lane"),
    "longitudinal_error": _Q("longitudinal error", "m", "ego minus reference, + ahead"),
    "heading_error": _Q("heading error", "rad"),
    "speed_error": _Q("speed error", "m/s"),
    "steering": _Q("steering command", "rad"),
    "accel_cmd": _Q("acceleration command", "m/s^2"),
    "solve_time_s": _Q("MPC solve time", "s"),
    "status": _Q("MPC status", ""),
    "fallback": _Q("MPC fallback", ""),
    "leader_x": _Q("leader x", "m"),
    "leader_y": _Q("leader y", "m"),
    "leader_speed": _Q("leader speed", "m/s"),
    "leader_road_x": _Q("leader X", "m", "footprint centre, road frame"),
    "leader_road_y": _Q("leader Y", "m", "footprint centre, road frame"),
    "leader_road_yaw": _Q("leader heading", "rad", "road frame"),
    "leader_length": _Q("leader length", "m"),
    "leader_width": _Q("leader width", "m"),
    "gap_to_leader": _Q("gap to the leader", "m", "bumper to bumper"),
    "ttc_leader": _Q("TTC to the leader", "s"),
    "time_gap_leader": _Q("time gap to the leader", "s", "bumper-to-bumper gap / speed"),
    "time_headway_leader": _Q("time headway to the leader", "s",
                              "front-to-front distance / speed"),
    "drac": _Q("DRAC", "m/s^2"),
    "lane_index": _Q("lane index", "-"),
    "sumo_ego_x": _Q("ego x in SUMO", "m"),
    "sumo_ego_y": _Q("ego y in SUMO", "m"),
    "pose_discrepancy": _Q("|SUMO - plant| position", "m"),
    "road_x": _Q("X along the road", "m"),
    "road_y": _Q("Y", "m", "0 = ego-lane centre, W = target-lane centre"),
    "road_yaw": _Q("ego heading", "rad", "road frame"),
    "ego_lane_offset": _Q("offset from the ego-lane centre", "m"),
    "target_lane_offset": _Q("offset from the target-lane centre", "m"),
    "lane_curvature": _Q("ego-lane curvature", "1/m",
                         "of the ego lane's centre line at the ego's foot point; "
                         "+ turning towards +Y (the target lane's side)"),
    "ref_manoeuvre_ay": _Q("reference manoeuvre a_y", "m/s^2",
                           "reference a_y less the road's part at the reference point"),
    "ego_rear_road_x": _Q("ego rear bumper X", "m"),
    "target_leader_id": _Q("target-lane leader", ""),
    "target_leader_gap": _Q("gap to the target-lane leader", "m"),
    "target_leader_road_x": _Q("target-lane leader X", "m", "footprint centre, road frame"),
    "target_leader_road_y": _Q("target-lane leader Y", "m", "footprint centre, road frame"),
    "target_leader_road_yaw": _Q("target-lane leader heading", "rad"),
    "target_leader_speed": _Q("target-lane leader speed", "m/s"),
    "target_leader_length": _Q("target-lane leader length", "m"),
    "target_leader_width": _Q("target-lane leader width", "m"),
    "ttc_target_leader": _Q("TTC to the target-lane leader", "s"),
    "target_follower_id": _Q("target-lane follower", ""),
    "target_follower_gap": _Q("gap of the target-lane follower", "m"),
    "target_follower_road_x": _Q("target-lane follower X", "m", "footprint centre, road frame"),
    "target_follower_road_y": _Q("target-lane follower Y", "m", "footprint centre, road frame"),
    "target_follower_road_yaw": _Q("target-lane follower heading", "rad"),
    "target_follower_speed": _Q("target-lane follower speed", "m/s"),
    "target_follower_length": _Q("target-lane follower length", "m"),
    "target_follower_width": _Q("target-lane follower width", "m"),
    "target_follower_front_road_x": _Q("target-lane follower front bumper X", "m"),
    "ttc_target_follower": _Q("TTC of the target-lane follower", "s"),
    "drac_target_follower": _Q("DRAC of the target-lane follower", "m/s^2"),
    "others_min_accel": _Q("lowest acceleration of others", "m/s^2",
                           "of every other vehicle within sensor range"),
    "others_min_accel_id": _Q("who had the lowest acceleration", ""),
}
"""Every column of a run's ``timeseries.csv``."""

DERIVED: dict[str, Quantity] = {
    "ay_from_positions": _Q("a_y", "m/s^2", "from SUMO's positions"),
    "ax_from_positions": _Q("a_x", "m/s^2", "from SUMO's positions"),
    "ay_r79": _Q("a_y (R79)", "m/s^2", "0.5 Hz 4th-order Butterworth, as UN R79"),
    "collision_rate": _Q("collision rate", "-"),
    "completion_rate": _Q("completion rate", "-"),
    "cdf": _Q("fraction of runs <= x", "-"),
}
"""Quantities the figures compute from the data."""

_SUFFIX_UNITS = (("_mps3", "m/s^3"), ("_mps2", "m/s^2"), ("_mps", "m/s"), ("_vph", "veh/h"),
                 ("_s", "s"), ("_m", "m"))


@functools.cache
def _scenario_keys() -> dict[str, Quantity]:
    keys: dict[str, Quantity] = {}
    for section, cls in SECTIONS.items():
        for f in dataclasses.fields(cls):
            spec = spec_of(f)
            name = f"{section}.{f.name}"
            if spec is None:
                keys[name] = Quantity(name, "", f.metadata.get("sumo_lc_doc", ""))
            else:
                keys[name] = Quantity(name, spec.unit, " ".join(spec.doc.split()))
    return keys


def quantity(name: str) -> Quantity:
    """The label, unit and explanation of ``name`` (a KPI, a timeseries column, a derived
    quantity or a scenario key ``section.key``); unknown names get their own name as the
    label and the unit their suffix says."""
    for table in (KPIS, TIMESERIES, DERIVED):
        if name in table:
            return table[name]
    keys = _scenario_keys()
    if name in keys:
        return keys[name]
    unit = next((u for suffix, u in _SUFFIX_UNITS if name.endswith(suffix)), "")
    return Quantity(name, unit)


def is_known(name: str) -> bool:
    """Whether the table (or a scenario key's declaration) knows ``name``."""
    return any(name in t for t in (KPIS, TIMESERIES, DERIVED, _scenario_keys()))


def label(name: str) -> str:
    """The short label of ``name`` (``"min TTC to the leader"``)."""
    return quantity(name).label


def unit(name: str) -> str:
    """The unit of ``name`` (``"s"``; ``"-"`` dimensionless; ``""`` text)."""
    return quantity(name).unit


def doc(name: str) -> str:
    """The longer explanation of ``name`` (empty when the label says it all)."""
    return quantity(name).doc


def axis_label(name: str, prefix: str = "") -> str:
    """``"<prefix><label> [<unit>]"``, the text of an axis (no brackets for text values)."""
    q = quantity(name)
    return f"{prefix}{q.label} [{q.unit}]" if q.unit else f"{prefix}{q.label}"


def columns_page() -> str:
    """Markdown tables of every ``kpis.csv`` and ``timeseries.csv`` column: name, label, unit
    and explanation (``docs/generated/columns.md``, included by ``docs/kpis.md``; a test keeps
    the file equal to this text)."""
    out = []
    for title, table in (("`kpis.csv` (and a sweep's `runs.csv`)", KPIS),
                         ("`timeseries.csv`", TIMESERIES)):
        out += [f"### Columns of {title}", "", "| column | label | unit | meaning |",
                "|---|---|---|---|"]
        for name, q in table.items():
            cells = [f"`{name}`", q.label, q.unit, q.doc]
            out.append("| " + " | ".join(c.replace("|", "\\|") for c in cells) + " |")
        out.append("")
    return "\n".join(out)
