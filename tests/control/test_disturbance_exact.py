"""The disturbance observer's buffered update gives the same estimates, bit for bit, as the
observer equation evaluated through CasADi's ordinary call (the oracle written out here)."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from sumo_lc.control.config import MpcConfig
from sumo_lc.control.disturbance import (
    MAX_LATERAL_DISTURBANCE_MPS2,
    MAX_YAW_DISTURBANCE_RADPS2,
    DisturbanceObserver,
)
from sumo_lc.control.friction import friction_limited
from sumo_lc.control.mpc import _linear_bicycle_rk4
from sumo_lc.vehicle.params import VehicleParams

VEHICLE = VehicleParams()
CONFIG = friction_limited(MpcConfig(offset_free=True), VEHICLE)
MODEL = _linear_bicycle_rk4(CONFIG, VEHICLE)[0]


def _oracle(states: list[np.ndarray], commands: list[tuple[float, float]],
            gain: float) -> list[np.ndarray]:
    """d(k) = clip(d(k-1) + (x(k) - F(x(k-1), u(k-1), d(k-1)))_[vy, r] gain) step by step."""
    bounds = np.array([MAX_LATERAL_DISTURBANCE_MPS2, MAX_YAW_DISTURBANCE_RADPS2])
    d, previous, out = np.zeros(2), None, []
    n = MODEL.nnz_in(0) - 2
    for x, u in zip(states, commands, strict=True):
        x = x[:n]
        if previous is not None:
            predicted = np.asarray(MODEL(np.concatenate([previous, d]),
                                         np.asarray(u, dtype=float))).ravel()
            error = np.array([x[0] - predicted[0], x[3] - predicted[3]])
            d = np.clip(d + gain * error, -bounds, bounds)
        previous = x.copy()
        out.append(d.copy())
    return out


@settings(max_examples=15)
@given(seed=st.integers(0, 10_000), scale=st.floats(0.01, 3.0))
def test_the_update_is_the_observer_equation_bit_for_bit(seed: int, scale: float) -> None:
    rng = np.random.default_rng(seed)
    n = MODEL.nnz_in(0) - 2
    states = [np.concatenate([[0.0, 20.0], np.zeros(n - 2)]) + scale * rng.normal(size=n)
              for _ in range(12)]
    commands = [(float(a), float(b)) for a, b in scale * rng.normal(size=(12, 2))]
    observer = DisturbanceObserver(MODEL, CONFIG.disturbance_time_constant,
                                   CONFIG.sample_time)
    expected = _oracle(states, [(0.0, 0.0), *commands[:-1]], 1.0 / CONFIG.disturbance_time_constant)
    got = [observer.update(x, u if k else None)
           for k, (x, u) in enumerate(zip(states, [(0.0, 0.0), *commands[:-1]], strict=True))]
    for want, have in zip(expected, got, strict=True):
        assert have.tolist() == want.tolist()
    assert observer.estimate == tuple(expected[-1].tolist())
