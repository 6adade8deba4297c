"""Trajectory.at: interpolation against numpy's, straight extrapolation past the end."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from sumo_lc.planning.trajectory import COLUMNS, Trajectory


@st.composite
def trajectories(draw):
    n = draw(st.integers(2, 30))
    steps = draw(st.lists(st.floats(0.01, 1.0), min_size=n - 1, max_size=n - 1))
    t = np.concatenate([[0.0], np.cumsum(steps)])
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    cols = {name: rng.normal(size=n) for name in COLUMNS[1:]}
    cols["heading_rad"] = np.cumsum(rng.normal(scale=0.1, size=n))
    cols["speed_mps"] = np.abs(cols["speed_mps"]) + 1.0
    return Trajectory(time_s=t, **cols)


@settings(max_examples=60)
@given(trajectories(), st.lists(st.floats(0.0, 1.0), min_size=1, max_size=20))
def test_at_interpolates_every_column_like_numpy(traj, fractions):
    t = traj.time_s[0] + np.array(fractions) * traj.duration_s
    got = traj.at(t)
    for name in COLUMNS:
        np.testing.assert_allclose(getattr(got, name), np.interp(t, traj.time_s,
                                                                 getattr(traj, name)),
                                   rtol=1e-9, atol=1e-9)


@settings(max_examples=60)
@given(trajectories(), st.floats(0.01, 10.0))
def test_past_the_end_the_reference_goes_straight_on(traj, extra):
    got = traj.at(traj.time_s[-1] + extra)
    v, psi = traj.speed_mps[-1], traj.heading_rad[-1]
    np.testing.assert_allclose(got.x_m[0], traj.x_m[-1] + v * np.cos(psi) * extra)
    np.testing.assert_allclose(got.y_m[0], traj.y_m[-1] + v * np.sin(psi) * extra)
    assert got.curvature_1pm[0] == got.ax_mps2[0] == got.ay_mps2[0] == 0.0
    assert got.speed_mps[0] == v


def test_before_the_start_the_first_state_holds():
    traj = Trajectory(time_s=[1.0, 2.0], x_m=[0, 1], y_m=[0, 0], heading_rad=[0, 0],
                      curvature_1pm=[0, 0], speed_mps=[1, 1], ax_mps2=[0, 0], ay_mps2=[0, 0])
    assert traj.at(0.0).x_m[0] == 0.0
