"""The digital filters the KPIs need: a Butterworth low-pass in second-order sections.

UN R79 measures lateral acceleration through a 4th-order Butterworth low-pass at 0.5 Hz. The
design is the textbook one (Oppenheim & Schafer, *Discrete-Time Signal Processing*, Sec. 7.1:
analog prototype poles on a circle, cut-off pre-warped, bilinear transform), as
``scipy.signal.butter(order, cutoff, fs=fs, output="sos")`` computes it; written here because
importing ``scipy.signal`` costs about a second per process, more than every run's KPIs.
A test checks both against SciPy.
"""

from __future__ import annotations

import math

import numpy as np


def butter_lowpass_sos(order: int, cutoff_hz: float, fs_hz: float) -> np.ndarray:
    """Second-order sections (rows ``b0 b1 b2 1 a1 a2``) of a digital Butterworth low-pass.

    ``order`` must be even (pairs of complex-conjugate poles); ``cutoff_hz`` below Nyquist.
    """
    if order < 2 or order % 2:
        raise ValueError(f"order must be even and >= 2, got {order}")
    if not 0.0 < cutoff_hz < fs_hz / 2.0:
        raise ValueError(f"cutoff {cutoff_hz} Hz must lie in (0, {fs_hz / 2.0}) Hz")
    warped = 2.0 * fs_hz * math.tan(math.pi * cutoff_hz / fs_hz)
    two_fs = 2.0 * fs_hz
    sections = []
    for k in range(order // 2):
        # the analog pole of the upper half plane of pair k, and its bilinear image
        angle = math.pi * (2 * k + order + 1) / (2 * order)
        p = warped * complex(math.cos(angle), math.sin(angle))
        z = (two_fs + p) / (two_fs - p)
        gain = (warped * warped) / abs(two_fs - p) ** 2
        sections.append([gain, 2.0 * gain, gain, 1.0, -2.0 * z.real, abs(z) ** 2])
    return np.array(sections)


def sosfilt_from_rest(sos: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Filter ``x`` through the sections in cascade, every state starting at zero (direct
    form II transposed, as ``scipy.signal.sosfilt`` with ``zi = 0``)."""
    y = np.asarray(x, dtype=float).tolist()
    for b0, b1, b2, _, a1, a2 in sos.tolist():
        s1 = s2 = 0.0
        for n, xn in enumerate(y):
            yn = b0 * xn + s1
            s1 = b1 * xn - a1 * yn + s2
            s2 = b2 * xn - a2 * yn
            y[n] = yn
    return np.array(y)
