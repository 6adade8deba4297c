"""The MPC's model is not the plant: the paper's case 1 tracked by the MPC built on the nominal
vehicle, driving a plant with 30 % softer tyres and 20 % more mass (``sumo-lc track``'s path),
here without the disturbance observer (``controller.offset_free = false``: the paper's MPC,
which knows nothing of the mismatch; ``tests/control/test_offset_free.py`` has the observer).

Measured (this code, both speed modes): lateral error RMS 2.38 / 2.49 cm and max 4.10 /
4.25 cm (variable / constant speed), against 0.15 / 0.33 cm on the nominal plant; the bounds
below leave a margin of about 1.6x.
"""

from __future__ import annotations

from pathlib import Path

import pytest

import sumo_lc
from sumo_lc.cli.main import main
from sumo_lc.cli.track import track_on_plant
from sumo_lc.control.plan_tracking import VELOCITY_MODES, PlanTracking

MISMATCH = ("plant.tyre_stiffness_scale=0.7", "plant.mass_scale=1.2")
RMS_BOUND_M = 0.04
MAX_BOUND_M = 0.07


@pytest.fixture(scope="module")
def runs() -> dict[str, dict[str, PlanTracking]]:
    nominal = sumo_lc.load_scenario("case1_72kmh", ["controller.offset_free=false"])
    return {"nominal": track_on_plant(nominal),
            "mismatched": track_on_plant(nominal.with_overrides(MISMATCH))}


@pytest.mark.parametrize("mode", VELOCITY_MODES)
@pytest.mark.slow
def test_a_mismatched_plant_still_tracks_case_1_within_the_bound(
    runs: dict[str, dict[str, PlanTracking]], mode: str
) -> None:
    run = runs["mismatched"][mode]
    k = run.result.kpis
    assert k.rms_lateral_error_m < RMS_BOUND_M
    assert k.max_lateral_error_m < MAX_BOUND_M
    assert k.mpc_fallbacks == 0 and k.bound_violations == 0
    assert abs(run.final_lateral_offset_m) < 0.01  # settles in the target lane


@pytest.mark.parametrize("mode", VELOCITY_MODES)
@pytest.mark.slow
def test_the_mismatch_is_in_the_plant_not_in_the_model(
    runs: dict[str, dict[str, PlanTracking]], mode: str
) -> None:
    nominal, mismatched = runs["nominal"][mode], runs["mismatched"][mode]
    assert mismatched.scenario.vehicle == nominal.scenario.vehicle  # the MPC's model
    assert (mismatched.result.kpis.rms_lateral_error_m
            > 5.0 * nominal.result.kpis.rms_lateral_error_m)
    assert nominal.result.kpis.rms_lateral_error_m < 0.005


def test_track_command_refuses_an_implausible_plant_before_planning(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    code = main(["track", "--scenario", "case1_72kmh", "--set",
                 "plant.tyre_stiffness_scale=0.1", "--out", str(tmp_path / "x")])
    err = capsys.readouterr().err
    assert code == 2
    assert err.count("\n") == 1 and "plant.tyre_stiffness_scale = 0.1" in err
    assert not (tmp_path / "x").exists()
