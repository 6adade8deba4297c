"""One clock for every output of a run: ``timeseries.csv`` stamps a state with the time SUMO's
``fcd.xml`` stamps it, found by matching the ego's position in both (no time arithmetic)."""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET

import numpy as np
import pytest


def _fcd_ego_com(path, cg_to_front_m: float) -> dict[float, tuple[float, float]]:
    """time -> the ego's centre of mass (SUMO's x, y are the front bumper; angle: navigation
    degrees, 0 north, clockwise)."""
    out = {}
    for step in ET.parse(path).getroot().iter("timestep"):
        for v in step.iter("vehicle"):
            if v.get("id") == "ego":
                yaw = math.radians(90.0 - float(v.get("angle")))
                out[round(float(step.get("time")), 6)] = (
                    float(v.get("x")) - cg_to_front_m * math.cos(yaw),
                    float(v.get("y")) - cg_to_front_m * math.sin(yaw))
    return out


@pytest.mark.parametrize("controller", ["bezier-variable", "sumo-sl2015"])
def test_timeseries_and_fcd_stamp_each_state_alike(run_case, load_case, tmp_path, controller):
    cg = load_case("case1_72kmh").ego.cg_to_front
    result = run_case("case1_72kmh", "simulation.duration=4", controller=controller,
                      out_dir=tmp_path)
    ts = result.timeseries
    fcd = _fcd_ego_com(tmp_path / "fcd.xml", cg)
    fcd_t = np.array(sorted(fcd))
    fcd_xy = np.array([fcd[t] for t in fcd_t])
    ts_xy = ts[["sumo_ego_x", "sumo_ego_y"]].to_numpy(float)
    # each recorded state's nearest FCD state (the ego moves ~0.4 m a step: unambiguous)
    dist = np.hypot(ts_xy[:, None, 0] - fcd_xy[None, :, 0], ts_xy[:, None, 1] - fcd_xy[None, :, 1])
    nearest = dist.argmin(axis=1)
    assert dist.min(axis=1).max() < 0.02  # fcd.xml rounds to 0.01 m
    np.testing.assert_allclose(fcd_t[nearest], ts["time"].to_numpy(float), atol=1e-6)
    assert ts["time"].iloc[0] == pytest.approx(0.0)
