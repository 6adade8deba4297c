"""The tracker's filter steps give the same floats, bit for bit, as their plain numpy forms
(Q built as one nested array, S^-1 by stacking, NaN measurements zeroed; the oracle written
out here), and :func:`with_fields` copies a neighbour as ``dataclasses.replace`` does."""

from __future__ import annotations

import dataclasses

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from sumo_lc.controllers.interface import Neighbour
from sumo_lc.cosim.tracking import GATE_CHI2, TrackerSettings, _fused, _predicted, with_fields


def _predicted_oracle(long, long_cov, lat, lat_cov, dt_s, s: TrackerSettings):
    dt = dt_s[:, None, None]
    f = np.zeros((len(dt_s), 3, 3))
    f[:, 0, 0] = f[:, 1, 1] = f[:, 2, 2] = 1.0
    f[:, 0, 1] = f[:, 1, 2] = dt_s
    f[:, 0, 2] = 0.5 * dt_s * dt_s
    q = s.jerk_psd_m2ps5 * np.array([[dt**5 / 20, dt**4 / 8, dt**3 / 6],
                                     [dt**4 / 8, dt**3 / 3, dt**2 / 2],
                                     [dt**3 / 6, dt**2 / 2, dt]])[..., 0, 0]
    long = np.einsum("kij,kj->ki", f, long)
    long_cov = f @ long_cov @ f.transpose(0, 2, 1) + q.transpose(2, 0, 1)
    g = np.zeros((len(dt_s), 2, 2))
    g[:, 0, 0] = g[:, 1, 1] = 1.0
    g[:, 0, 1] = dt_s
    q_lat = s.lateral_accel_psd_m2ps3 * np.array([[dt**3 / 3, dt**2 / 2],
                                                  [dt**2 / 2, dt]])[..., 0, 0]
    lat = np.einsum("kij,kj->ki", g, lat)
    lat_cov = g @ lat_cov @ g.transpose(0, 2, 1) + q_lat.transpose(2, 0, 1)
    return long, long_cov, lat, lat_cov


def _fused_oracle(long, long_cov, lat, lat_cov, x_m, v_mps, y_m, s: TrackerSettings):
    r = np.array([s.position_sigma_m**2, s.speed_sigma_mps**2])
    innovation = np.column_stack([x_m, v_mps]) - long[:, :2]
    sm = long_cov[:, :2, :2] + np.diag(r)
    det = sm[:, 0, 0] * sm[:, 1, 1] - sm[:, 0, 1] * sm[:, 1, 0]
    s_inv = np.stack([np.stack([sm[:, 1, 1], -sm[:, 0, 1]], -1),
                      np.stack([-sm[:, 1, 0], sm[:, 0, 0]], -1)], 1) / det[:, None, None]
    inside = np.einsum("ki,kij,kj->k", innovation, s_inv, innovation) <= GATE_CHI2
    gain = long_cov[:, :, :2] @ s_inv
    long = np.where(inside[:, None], long + np.einsum("kij,kj->ki", gain, innovation), long)
    long_cov = np.where(inside[:, None, None], long_cov - gain @ long_cov[:, :2, :], long_cov)
    measured = inside & np.isfinite(y_m)
    s_lat = lat_cov[:, 0, 0] + s.position_sigma_m**2
    k_lat = lat_cov[:, :, 0] / s_lat[:, None]
    lat = np.where(measured[:, None],
                   lat + k_lat * (np.nan_to_num(y_m) - lat[:, 0])[:, None], lat)
    lat_cov = np.where(measured[:, None, None],
                       lat_cov - k_lat[:, :, None] * lat_cov[:, None, 0, :], lat_cov)
    return long, long_cov, lat, lat_cov, inside


def _spd(rng: np.random.Generator, k: int, n: int) -> np.ndarray:
    a = rng.normal(size=(k, n, n))
    return a @ a.transpose(0, 2, 1) + 0.1 * np.eye(n)


@settings(max_examples=25)
@given(seed=st.integers(0, 100_000), k=st.integers(1, 12), noisy=st.booleans())
def test_predict_and_fuse_are_their_numpy_forms_bit_for_bit(seed: int, k: int,
                                                            noisy: bool) -> None:
    rng = np.random.default_rng(seed)
    s = TrackerSettings(0.1, 0.2, passthrough=False) if noisy else TrackerSettings()
    long, lat = rng.normal(size=(k, 3)) * 10.0, rng.normal(size=(k, 2))
    long_cov, lat_cov = _spd(rng, k, 3), _spd(rng, k, 2)
    dt = 0.02 + 1e-15 * rng.integers(-8, 8, size=k) + rng.choice([0.0, 0.02, 0.3], size=k)
    got = _predicted(long, long_cov, lat, lat_cov, dt, s)
    want = _predicted_oracle(long, long_cov, lat, lat_cov, dt, s)
    for g, w in zip(got, want, strict=True):
        assert g.tobytes() == w.tobytes()
    x = long[:, 0] + rng.normal(size=k) * rng.choice([0.01, 10.0], size=k)
    v = long[:, 1] + rng.normal(size=k)
    y = np.where(rng.random(k) < 0.3, np.nan, lat[:, 0] + rng.normal(size=k))
    got = _fused(*want, x, v, y, s)
    want = _fused_oracle(*want, x, v, y, s)
    for g, w in zip(got, want, strict=True):
        assert g.tobytes() == w.tobytes()


def test_with_fields_is_dataclasses_replace() -> None:
    n = Neighbour("car", 12.5, 20.0, 100.0, False, 97.5, 3.5, 0.01, 4.5, 1.8, True,
                  decel_mps2=4.5, emergency_decel_mps2=9.0)
    changes = {"accel_mps2": -1.25, "lateral_speed_mps": 0.5, "front_x_m": 100.5,
               "gap_m": 13.0}
    assert n.lanes(3.5) == range(1, 2)  # cached in n: not copied
    copy = with_fields(n, **changes)
    assert copy == dataclasses.replace(n, **changes)
    assert copy is not n and n.accel_mps2 != n.accel_mps2  # n itself unchanged (NaN)
    assert vars(copy).keys() == {f.name for f in dataclasses.fields(Neighbour)}


def test_the_lanes_cache_answers_for_its_lane_width_and_its_neighbour_only() -> None:
    n = Neighbour("car", 5.0, 20.0, 100.0, True, 97.5, 1.6, 0.0, 4.5, 1.8)
    assert n.lanes(3.5) == range(0, 2)  # reaches over the line at 1.75 m
    assert n.lanes(3.5) is n.lanes(3.5)
    assert n.lanes(6.0) == range(0, 1)  # another width: computed again
    moved = dataclasses.replace(n, y_m=3.5)
    assert moved.lanes(3.5) == range(1, 2) and n.lanes(3.5) == range(0, 2)
    assert moved == dataclasses.replace(n, y_m=3.5)  # the cache is no field
