"""Wilson intervals against closed forms and scipy; bootstrap determinism; properties."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy.stats import binomtest

from sumo_lc.report.stats import Interval, bootstrap_mean_interval, wilson_interval

Z95 = 1.959963984540054


@pytest.mark.parametrize(("k", "n", "low", "high"), [
    # Closed forms: k = 0 gives [0, z²/(n + z²)], k = n gives [n/(n + z²), 1].
    (0, 10, 0.0, Z95**2 / (10 + Z95**2)),
    (10, 10, 10 / (10 + Z95**2), 1.0),
    # Tabulated Wilson intervals (Newcombe 1998, Table I, method 3).
    (81, 263, 0.2553, 0.3662),
    (15, 148, 0.0624, 0.1605),
    (0, 20, 0.0, 0.1611),
    (1, 29, 0.0061, 0.1718),
])
def test_wilson_matches_reference_values(k: int, n: int, low: float, high: float) -> None:
    ci = wilson_interval(k, n)
    assert ci.estimate == pytest.approx(k / n)
    assert ci.low == pytest.approx(low, abs=5e-5)
    assert ci.high == pytest.approx(high, abs=5e-5)


@pytest.mark.parametrize("confidence", [0.8, 0.95, 0.99])
@pytest.mark.parametrize(("k", "n"), [(0, 1), (1, 1), (3, 7), (50, 100), (999, 1000), (2, 40)])
def test_wilson_matches_scipy(k: int, n: int, confidence: float) -> None:
    ref = binomtest(k, n).proportion_ci(confidence_level=confidence, method="wilson")
    ci = wilson_interval(k, n, confidence)
    assert ci.low == pytest.approx(ref.low, abs=1e-12)
    assert ci.high == pytest.approx(ref.high, abs=1e-12)


def test_wilson_without_trials_is_nan_and_bad_counts_raise() -> None:
    ci = wilson_interval(0, 0)
    assert math.isnan(ci.estimate) and math.isnan(ci.low) and math.isnan(ci.high)
    with pytest.raises(ValueError):
        wilson_interval(3, 2)
    with pytest.raises(ValueError):
        wilson_interval(-1, 2)
    with pytest.raises(ValueError):
        wilson_interval(1, 2, confidence=1.0)


@given(n=st.integers(1, 5000), frac=st.floats(0.0, 1.0),
       confidence=st.floats(0.5, 0.999))
def test_wilson_properties(n: int, frac: float, confidence: float) -> None:
    k = round(frac * n)
    ci = wilson_interval(k, n, confidence)
    assert 0.0 <= ci.low <= ci.estimate <= ci.high <= 1.0
    assert ci.contains(k / n)
    wider = wilson_interval(k, n, min(0.9999, confidence + 0.0005))
    assert wider.low <= ci.low + 1e-12 and wider.high >= ci.high - 1e-12


@given(n=st.integers(1, 500), frac=st.floats(0.0, 1.0))
def test_wilson_narrows_with_more_trials(n: int, frac: float) -> None:
    k = round(frac * n)
    assert wilson_interval(4 * k, 4 * n).half_width < wilson_interval(k, n).half_width


def test_bootstrap_is_deterministic_with_its_seed() -> None:
    x = np.random.default_rng(1).normal(0.3, 1.0, 50)
    a = bootstrap_mean_interval(x, seed=7)
    assert a == bootstrap_mean_interval(x, seed=7)
    assert a != bootstrap_mean_interval(x, seed=8)
    assert a.estimate == pytest.approx(x.mean())


def test_bootstrap_agrees_with_the_normal_interval_for_normal_data() -> None:
    x = np.random.default_rng(2).normal(1.0, 2.0, 400)
    ci = bootstrap_mean_interval(x, seed=3, n_resamples=4000)
    se = x.std(ddof=1) / math.sqrt(x.size)
    assert ci.low == pytest.approx(x.mean() - Z95 * se, abs=0.1 * se * Z95)
    assert ci.high == pytest.approx(x.mean() + Z95 * se, abs=0.1 * se * Z95)


def test_bootstrap_edge_cases() -> None:
    assert math.isnan(bootstrap_mean_interval([], seed=0).estimate)
    assert math.isnan(bootstrap_mean_interval([math.inf, math.nan], seed=0).estimate)
    assert bootstrap_mean_interval([2.5], seed=0) == Interval(2.5, 2.5, 2.5)
    assert bootstrap_mean_interval([1.0, 1.0, 1.0], seed=0) == Interval(1.0, 1.0, 1.0)
    assert bootstrap_mean_interval([1.0, math.inf, 3.0], seed=0).estimate == 2.0
    with pytest.raises(ValueError):
        bootstrap_mean_interval([1.0, 2.0], seed=0, n_resamples=0)


@given(st.lists(st.floats(-1e6, 1e6), min_size=2, max_size=60), st.integers(0, 2**32 - 1))
def test_bootstrap_interval_lies_within_the_data(values: list[float], seed: int) -> None:
    ci = bootstrap_mean_interval(values, seed=seed, n_resamples=200)
    lo, hi = min(values), max(values)
    tol = 1e-9 * max(1.0, abs(lo), abs(hi))
    assert lo - tol <= ci.low <= ci.high <= hi + tol
    assert lo - tol <= ci.estimate <= hi + tol
