"""SUMO's console messages: sent to the run's log, and its emergency brakings read back."""

import os

from sumo_lc.cosim.sumo.messages import emergency_brakings, messages_to


def test_standard_error_goes_to_the_log_and_comes_back(tmp_path, capfd):
    log = tmp_path / "sumo.log"
    with messages_to(log):
        os.write(2, b"Warning: Vehicle 'bg.1' performs emergency braking on lane 'road_1' with "
                    b"decel=9.00, wished=4.50, severity=1.00, time=12.34.\n")
    os.write(2, b"after\n")
    assert capfd.readouterr().err == "after\n"
    (event,) = emergency_brakings(log)
    assert (event.veh_id, event.decel_mps2, event.time_s) == ("bg.1", 9.0, 12.34)
    assert emergency_brakings(tmp_path / "missing.log") == ()


def test_an_emergency_braking_the_ego_caused_is_counted(run_case):
    """closing_follower_seeded seed 4: a car closing in the target lane brakes hard behind
    the changing Bezier ego (and then hits it)."""
    k = run_case("closing_follower_seeded", "simulation.seed=4", "simulation.fcd=false",
                 controller="bezier-variable").kpis
    assert k.emergency_brakings_ego >= 1 and k.emergency_brakings_all >= k.emergency_brakings_ego
