"""``min_gap_m`` is the footprints' gap: negative only with contact, which the collision check
then reports (real SUMO, the leader braking hard in front of a re-planning ego)."""

from __future__ import annotations

import pytest


@pytest.mark.slow  # 12 s simulated, re-planning every 0.2 s (the geometry: test_perception)
def test_a_hard_stop_behind_a_braking_leader_has_a_gap_that_matches_the_collision_check(run_case):
    result = run_case("leader_brakes", "leader.brake_time=0", "leader.gap=40",
                      "leader.brake_decel=9", "simulation.duration=12",
                      "planner.replan_period=0.2", "simulation.fcd=false")
    kpis = result.kpis
    collided = kpis.outcome == "collision" and kpis.collision_partner == "leader"
    assert bool(kpis.min_gap_m <= 0.0) is collided
    gaps = result.timeseries["gap_to_leader"].dropna()
    assert bool(gaps.min() <= 0.0) is collided
