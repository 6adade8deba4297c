"""The Butterworth low-pass of the R79 KPIs against SciPy's design and filter (the oracle)."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.signal import butter, sosfilt, sosfreqz

from sumo_lc.kpi.filters import butter_lowpass_sos, sosfilt_from_rest


@settings(max_examples=30, deadline=None)
@given(order=st.sampled_from([2, 4, 6]), cutoff=st.floats(0.1, 10.0),
       fs=st.sampled_from([50.0, 100.0]), seed=st.integers(0, 1000))
def test_same_output_as_scipy(order, cutoff, fs, seed):
    ours = butter_lowpass_sos(order, cutoff, fs)
    x = np.random.default_rng(seed).normal(size=500)
    np.testing.assert_allclose(sosfilt_from_rest(ours, x),
                               sosfilt(butter(order, cutoff, fs=fs, output="sos"), x),
                               atol=1e-9)


def test_r79_filter_is_minus_3_db_at_its_cutoff_and_passes_dc():
    sos = butter_lowpass_sos(4, 0.5, 50.0)
    _, response = sosfreqz(sos, worN=[0.0, 0.5], fs=50.0)
    assert abs(response[0]) == pytest.approx(1.0, abs=1e-12)
    assert abs(response[1]) == pytest.approx(1 / np.sqrt(2), abs=1e-9)


@pytest.mark.parametrize("order, cutoff", [(3, 0.5), (4, 25.0), (4, 0.0)])
def test_bad_designs_are_refused(order, cutoff):
    with pytest.raises(ValueError):
        butter_lowpass_sos(order, cutoff, 50.0)
