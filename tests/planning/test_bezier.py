"""Properties of the cubic Bezier module, with closed forms where they exist."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from sumo_lc.planning import bezier

coords = st.floats(-100.0, 100.0, allow_nan=False, allow_infinity=False)
control_points = arrays(np.float64, (4, 3), elements=coords)
params = arrays(np.float64, st.integers(1, 20), elements=st.floats(0.0, 1.0))


@given(control_points)
def test_curve_starts_and_ends_at_its_end_control_points(p):
    ends = bezier.evaluate(p, [0.0, 1.0])
    np.testing.assert_allclose(ends[0], p[0], atol=1e-9)
    np.testing.assert_allclose(ends[1], p[3], atol=1e-9)


@given(control_points)
def test_end_tangents_point_along_the_control_polygon(p):
    d = bezier.evaluate(p, [0.0, 1.0], order=1)
    np.testing.assert_allclose(d[0], 3.0 * (p[1] - p[0]), atol=1e-9)
    np.testing.assert_allclose(d[1], 3.0 * (p[3] - p[2]), atol=1e-9)


@given(control_points, st.floats(0.01, 0.99))
def test_derivatives_match_central_differences(p, t):
    h = 1e-6
    for order in (1, 2, 3):
        lo, hi = bezier.evaluate(p, [t - h, t + h], order - 1)
        numeric = (hi - lo) / (2 * h)
        exact = bezier.evaluate(p, [t], order)[0]
        np.testing.assert_allclose(exact, numeric, rtol=1e-4, atol=1e-3)


@given(control_points, params)
def test_curve_lies_in_the_bounding_box_of_its_control_points(p, t):
    pts = bezier.evaluate(p, t)
    assert np.all(pts >= p.min(axis=0) - 1e-9)
    assert np.all(pts <= p.max(axis=0) + 1e-9)


@given(arrays(np.float64, (5, 4, 2), elements=coords), params)
def test_batch_evaluation_equals_one_curve_at_a_time(batch, t):
    together = bezier.evaluate(batch, t)
    for k in range(batch.shape[0]):
        np.testing.assert_allclose(together[k], bezier.evaluate(batch[k], t), atol=1e-9)


def _parabola(a: float, length: float) -> np.ndarray:
    """y = a x^2 on [0, L], the quadratic (0,0), (L/2,0), (L, a L^2) degree-elevated to cubic."""
    q0, q1, q2 = np.array([0.0, 0.0]), np.array([length / 2, 0.0]), np.array([length,
                                                                               a * length**2])
    return np.array([q0, q0 / 3 + 2 * q1 / 3, 2 * q1 / 3 + q2 / 3, q2])


@given(st.floats(-0.5, 0.5).filter(lambda a: abs(a) > 1e-3), st.floats(1.0, 50.0))
def test_curvature_and_length_of_a_parabola_match_the_closed_form(a, length):
    p = _parabola(a, length)
    t = np.linspace(0.0, 1.0, 11)
    x = length * t
    np.testing.assert_allclose(bezier.curvature(p, t), 2 * a / (1 + 4 * a**2 * x**2) ** 1.5,
                               rtol=1e-9)
    u = 2 * a * length
    exact = (u * np.sqrt(1 + u**2) + np.arcsinh(u)) / (4 * a)
    assert abs(bezier.arc_length(p, 64) - exact) < 1e-6 * exact


@given(st.floats(-50, 50), st.floats(-50, 50), st.floats(0.1, 100), st.floats(-np.pi, np.pi))
def test_straight_segment_has_zero_curvature_and_its_chord_as_length(x0, y0, length, angle):
    direction = np.array([np.cos(angle), np.sin(angle)])
    p = np.array([x0, y0]) + np.outer([0.0, 0.2, 0.7, 1.0], direction) * length
    assert np.allclose(bezier.curvature(p, np.linspace(0, 1, 7)), 0.0, atol=1e-9 / length)
    assert abs(bezier.arc_length(p) - length) < 1e-9 * length
    h = bezier.heading(p, [0.5])[0]  # compared on the circle: -pi and pi are one heading
    np.testing.assert_allclose([np.cos(h), np.sin(h)], direction, atol=1e-9)


@settings(max_examples=30)
@given(control_points)
def test_thin_curve_object_agrees_with_the_functions(p):
    curve = bezier.CubicBezier(p)
    t = np.linspace(0, 1, 5)
    np.testing.assert_array_equal(curve(t), bezier.evaluate(p, t))
    np.testing.assert_array_equal(curve.derivative(t, 2), bezier.evaluate(p, t, 2))
    assert curve.arc_length() == float(bezier.arc_length(p))
