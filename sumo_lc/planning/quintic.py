"""Analytic reference manoeuvres, for testing and benchmarking a tracking controller alone.

A quintic-in-time lateral move y(t) = W (10 s^3 - 15 s^4 + 6 s^5), s = t / T (zero lateral
velocity and acceleration at both ends), over a forward motion x(t) whose speed dips (or
rises) smoothly: x'(t) = v0 + dv sin^2(pi t / T). Heading, curvature, speed, a_x and a_y are
the exact derivatives, sampled every ``dt_s``; a straight lead-out of ``tail_s`` follows.
"""

from __future__ import annotations

import math

import numpy as np

from sumo_lc.planning.trajectory import Trajectory

LANE_WIDTH_M = 3.5


def quintic_lane_change(
    speed_mps: float,
    duration_s: float,
    *,
    lateral_m: float = LANE_WIDTH_M,
    speed_change_mps: float = 0.0,
    dt_s: float = 0.01,
    tail_s: float = 1.0,
) -> Trajectory:
    """A lane change of ``lateral_m`` in ``duration_s`` starting at the origin along +x."""
    big_t = duration_s
    t = np.arange(0.0, big_t + tail_s + 0.5 * dt_s, dt_s)
    s = np.clip(t / big_t, 0.0, 1.0)
    inside = (t <= big_t).astype(float)
    w, v0, dv = lateral_m, speed_mps, speed_change_mps
    y = w * (10 * s**3 - 15 * s**4 + 6 * s**5)
    yd = w * (30 * s**2 - 60 * s**3 + 30 * s**4) / big_t * inside
    ydd = w * (60 * s - 180 * s**2 + 120 * s**3) / big_t**2 * inside
    tc = np.minimum(t, big_t)
    x = v0 * t + dv * (tc / 2 - big_t / (4 * math.pi) * np.sin(2 * math.pi * tc / big_t))
    xd = v0 + dv * np.sin(math.pi * tc / big_t) ** 2
    xdd = dv * math.pi / big_t * np.sin(2 * math.pi * tc / big_t) * inside
    speed = np.hypot(xd, yd)
    curvature = (xd * ydd - xdd * yd) / speed**3
    return Trajectory(
        time_s=t,
        x_m=x,
        y_m=y,
        heading_rad=np.arctan2(yd, xd),
        curvature_1pm=curvature,
        speed_mps=speed,
        ax_mps2=(xd * xdd + yd * ydd) / speed,
        ay_mps2=curvature * speed**2,
    )
