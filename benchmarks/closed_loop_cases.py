"""The closed loop on the braking-leader grid and on noisy sensors: docs/results tables.

Runs ``leader_brakes`` with ``planner.replan_period=0.2`` over the grid of gaps 15-40 m (every
5 m), leader decelerations 3, 6 and 9 m/s^2 and brake times 0, 1, 2 and 3.5 s at ego speeds
20 and 30 m/s (the leader 11.7 m/s slower; 144 runs), and
the leader-never-brakes case on noisy sensors (0.2 m/s, 0.1 m; latency 0 and 3 periods) over
six seeds, one process, and writes ``docs/results/closed_loop_leader_brakes.md`` and
``docs/results/closed_loop_noise.md``::

    python benchmarks/closed_loop_cases.py

The stopping columns are a kinematic bound, not a simulation: the ego's stopping distance is
its travel from the leader's braking to rest at the ego's own limits (:func:`response_s`: one
control step, the command's ramp at ``controller.max_jerk`` and the plant's acceleration lag,
0.52 s with the defaults, then 6 m/s^2, the MPC's limit); it stops in its lane behind the
leader (at its start speed until the leader brakes) when gap + the leader's travel to rest >=
the ego's (the margin).
"""

from __future__ import annotations

import itertools
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from doc_table import write_table

from sumo_lc.config.scenario import Scenario, load_scenario
from sumo_lc.cosim.run import ControllerCache, run_scenario

CLOSED = ("planner.replan_period=0.2", "simulation.fcd=false")
BRAKE_MPS2 = 6.0
"""The ego's strongest braking: the MPC's ``controller.min_accel`` [m/s^2]."""
SPEEDS = (20.0, 30.0)
GAPS = (15.0, 20.0, 25.0, 30.0, 35.0, 40.0)
DECELS = (3.0, 6.0, 9.0)
BRAKE_TIMES = (0.0, 1.0, 2.0, 3.5)


def response_s(scenario: Scenario) -> float:
    """The ego's equivalent dead time before full braking [s]: one control step to see the
    leader brake, half the command's ramp to ``BRAKE_MPS2`` at ``controller.max_jerk`` (the
    ramp's speed loss is that of a step at its middle) and the plant's acceleration lag
    ``vehicle.accel_time_constant`` (0.02 + 0.3 + 0.2 = 0.52 s with the defaults)."""
    return (scenario.simulation.step_length + 0.5 * BRAKE_MPS2 / scenario.controller.max_jerk
            + scenario.vehicle.accel_time_constant)


def stopping_distance_m(ego_mps: float, response: float) -> float:
    """The ego's travel from the leader's braking to rest [m]: ``response`` [s] at its speed,
    then ``BRAKE_MPS2``."""
    return ego_mps * response + ego_mps**2 / (2.0 * BRAKE_MPS2)


def stopping_margin_m(gap_m: float, ego_mps: float, leader_mps: float, decel_mps2: float,
                      brake_time_s: float, response: float) -> float:
    """gap + leader's travel to rest - ego's travel to rest [m] (>= 0: an in-lane stop), the
    ego at its start speed until the leader brakes."""
    leader = leader_mps * brake_time_s + leader_mps**2 / (2.0 * decel_mps2)
    ego = ego_mps * brake_time_s + stopping_distance_m(ego_mps, response)
    return gap_m + leader - ego


def leader_grid(cache: ControllerCache) -> list[list[object]]:
    rows = []
    for ego, gap, decel, brake in itertools.product(SPEEDS, GAPS, DECELS, BRAKE_TIMES):
        leader = ego - 11.667
        scenario = load_scenario("leader_brakes", [
            *CLOSED, f"ego.speed={ego}", f"leader.speed={leader}", f"leader.gap={gap}",
            f"leader.brake_decel={decel}", f"leader.brake_time={brake}",
            "simulation.duration=20"])
        k = run_scenario(scenario, cache=cache).kpis
        response = response_s(scenario)
        margin = stopping_margin_m(gap, ego, leader, decel, brake, response)
        rows.append([f"{ego:g}", f"{gap:g}", f"{decel:g}", f"{brake:g}",
                     f"{stopping_distance_m(ego, response):.1f}", f"{margin:+.1f}",
                     "yes" if margin >= 0 else "no", k.outcome, f"{k.simulated_time_s:.1f}",
                     f"{k.min_gap_m:.1f}", k.planning_failures, k.monitor_emergency_brakes])
    return rows


def noise_runs(cache: ControllerCache) -> list[list[object]]:
    rows = []
    for latency, seed in itertools.product((0, 3), range(6)):
        scenario = load_scenario("leader_brakes", [
            *CLOSED, "leader.brake_time=-1", "leader.gap=25", "perception.speed_noise=0.2",
            "perception.position_noise=0.1", f"perception.latency_steps={latency}",
            f"simulation.seed={seed}", "simulation.duration=12"])
        k = run_scenario(scenario, cache=cache).kpis
        rows.append([latency, seed, k.outcome, k.monitor_emergency_brakes,
                     f"{k.max_decel_before_crossing_mps2:.2f}"])
    return rows


def main() -> None:
    cache = ControllerCache()
    write_table(
        "closed_loop_leader_brakes",
        ["ego speed [m/s]", "gap [m]", "leader decel [m/s^2]", "brake time [s]",
         "ego's stopping distance [m]", "in-lane stopping margin [m]",
         "in-lane stop possible", "outcome",
         "simulated [s]", "min gap [m]", "planning failures", "monitor emergency brakes"],
        leader_grid(cache),
        notes="`leader_brakes`, closed loop (`planner.replan_period=0.2`), 20 s runs; the "
              "leader 11.7 m/s slower than the ego. Stopping distance and margin: see the "
              "script's docstring (0.52 s equivalent response: a control step, the command's "
              "ramp at 10 m/s^3, the plant's 0.2 s lag; then 6 m/s^2).")
    write_table(
        "closed_loop_noise",
        ["latency [periods]", "seed", "outcome", "monitor emergency brakes",
         "ego's max braking before the crossing [m/s^2]"],
        noise_runs(cache),
        notes="`leader_brakes` with `leader.brake_time=-1` (the leader never brakes), "
              "`leader.gap=25`, speed noise 0.2 m/s, position noise 0.1 m, closed loop, 12 s.")


if __name__ == "__main__":
    main()
