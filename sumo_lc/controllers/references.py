"""References a controller hands to the MPC, in the road frame on the simulation clock.

Public helpers for writing controllers: a lane-keeping reference, and a planned manoeuvre
(made in its own frame, from t = 0 at the origin) placed where and when it starts.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from sumo_lc.planning.trajectory import COLUMNS, Trajectory

_KEEP_LANE_TAU = tuple(np.linspace(0.0, 1.0, 11).tolist())  # [s]: the MPC's 0.4 s horizon
_KEEP_LANE_STEP = tuple(np.diff(_KEEP_LANE_TAU).tolist())


def keep_lane_reference(time_s: float, x_m: float, speed_mps: float, accel_mps2: float,
                        speed_limit_mps: float, lane_y_m: float = 0.0) -> Trajectory:
    """Straight along a lane's centre (road frame y = ``lane_y_m``: 0 the ego lane, W the
    target lane), speed changing at ``accel``.

    Built every step while the ego keeps its lane, so straight into a row array from plain
    floats (eleven samples: fewer operations than numpy's): speed is linear in time (until
    clipped to [0, ``speed_limit_mps``]), which the MPC's linear interpolation follows
    exactly; x is the trapezoidal integral of the speed, a_x its slope. Covers one second
    from ``time_s``.
    """
    speed = [min(max(speed_mps + accel_mps2 * tau, 0.0), speed_limit_mps)
             for tau in _KEEP_LANE_TAU]
    travelled, x = 0.0, [x_m]
    for k, step in enumerate(_KEEP_LANE_STEP):
        travelled += 0.5 * (speed[k + 1] + speed[k]) * step
        x.append(x_m + travelled)
    accel = [(speed[k + 1] - speed[k]) / step for k, step in enumerate(_KEEP_LANE_STEP)]
    zeros = [0.0] * len(_KEEP_LANE_TAU)
    columns = {"time_s": [time_s + tau for tau in _KEEP_LANE_TAU], "x_m": x,
               "y_m": [lane_y_m] * len(_KEEP_LANE_TAU), "speed_mps": speed,
               "ax_mps2": [*accel, accel[-1]]}
    rows = np.array([columns.get(name, zeros) for name in COLUMNS])
    return Trajectory.from_rows(rows, level=True)  # heading row: zeros


def placed_at(trajectory: Trajectory, start_time_s: float, origin_x_m: float) -> Trajectory:
    """A manoeuvre planned from t = 0 at the origin, started at ``start_time_s`` from road x
    ``origin_x_m`` on the ego lane's centre line.

    Putting the origin on the centre line (not at the ego's small lateral offset) makes the
    manoeuvre end on the target lane's centre.
    """
    return dataclasses.replace(trajectory, time_s=trajectory.time_s + start_time_s,
                               x_m=trajectory.x_m + origin_x_m)


def retimed(reference: Trajectory, start_time_s: float, speed_cap_mps: float,
            decel_mps2: float) -> Trajectory:
    """The same path as ``reference`` from ``start_time_s`` on, driven with a new speed
    profile: from the reference's speed there, braking at ``decel_mps2`` [m/s^2] down to
    ``speed_cap_mps`` [m/s] and holding it (or holding the speed if already below the cap).

    Position, heading, curvature and speed are continuous at ``start_time_s``; the path is
    followed by arc length (x, y, heading and curvature interpolated at the distance driven),
    so the geometry of a lane change survives a slow-down. ``speed_cap_mps`` = 0 brings the
    ego to a stop on the path. Past the reference's last sample the path goes straight on.
    """
    return _driven_along(reference, start_time_s, start_time_s, None, speed_cap_mps,
                         decel_mps2)


def towards_speed(reference: Trajectory, from_time_s: float, target_speed_mps: float,
                  rate_mps2: float) -> Trajectory:
    """``reference`` unchanged until ``from_time_s``, then the same path driven with its
    speed changing at ``rate_mps2`` [m/s^2] (up or down) from the reference's speed there to
    ``target_speed_mps`` [m/s] and held: how a change enters a faster lane at its speed.

    Continuous in position, heading, curvature and speed at ``from_time_s`` (as
    :func:`retimed`); ``from_time_s`` before the reference's start changes it from its start.
    """
    start = max(from_time_s, float(reference.time_s[0]))
    tail = _driven_along(reference, start, start, None, target_speed_mps, rate_mps2,
                         both_ways=True)
    keep = reference.time_s < start - 1e-9
    return Trajectory(**{name: np.concatenate([getattr(reference, name)[keep],
                                               getattr(tail, name)])
                         for name in ("time_s", "x_m", "y_m", "heading_rad", "curvature_1pm",
                                      "speed_mps", "ax_mps2", "ay_mps2")})


def stop_on_path(reference: Trajectory, time_s: float, x_m: float, speed_mps: float,
                 decel_mps2: float) -> Trajectory:
    """A stop along ``reference``'s path from where the ego is: from the path's point at road
    x = ``x_m`` (the path advances in x), at time ``time_s`` [s] and the ego's
    ``speed_mps``, braking at ``decel_mps2`` [m/s^2] to rest.

    An emergency brake re-anchors its reference on the ego every period with this: braking
    at the MPC's own limit, the ego lags a reference that starts from the old reference's
    speed and position (actuator lag), the longitudinal error grows, and a tracking MPC
    with its braking saturated would steer to lose the distance it cannot brake away.
    An ``x_m`` outside the path is taken at its nearer end (beyond the last sample the path
    goes straight on, as in :func:`retimed`).
    """
    if speed_mps < 0.0:
        raise ValueError(f"speed_mps must be >= 0, got {speed_mps}")
    path_time_s = float(np.interp(x_m, reference.x_m, reference.time_s))
    return _driven_along(reference, path_time_s, time_s, speed_mps, 0.0, decel_mps2)


def _driven_along(reference: Trajectory, path_time_s: float, start_time_s: float,
                  speed_mps: float | None, speed_cap_mps: float,
                  decel_mps2: float, both_ways: bool = False) -> Trajectory:
    """``reference``'s path from its point at ``path_time_s``, driven from ``start_time_s``
    at ``speed_mps`` (None: the reference's speed there), braking at ``decel_mps2`` to
    ``speed_cap_mps`` (see :func:`retimed`); with ``both_ways`` accelerating at that rate
    when the target ``speed_cap_mps`` is above the speed (:func:`towards_speed`)."""
    if decel_mps2 <= 0.0 or speed_cap_mps < 0.0:
        raise ValueError("decel_mps2 must be > 0 and speed_cap_mps >= 0")
    times = reference.time_s
    # a sample within round-off of the start would make a step of ~0 s in the new profile
    keep = times > path_time_s + 1e-9
    head = reference.at(path_time_s)
    t_path = np.concatenate([[start_time_s], times[keep] + (start_time_s - path_time_s)])
    rows = {name: np.concatenate([getattr(head, name), getattr(reference, name)[keep]])
            for name in ("x_m", "y_m", "heading_rad", "curvature_1pm", "speed_mps")}
    ds = np.hypot(np.diff(rows["x_m"]), np.diff(rows["y_m"]))
    s_path = np.concatenate([[0.0], np.cumsum(ds)])
    v0 = float(rows["speed_mps"][0]) if speed_mps is None else float(speed_mps)
    final = speed_cap_mps if both_ways else min(speed_cap_mps, v0)
    rate = decel_mps2 if final <= v0 else -decel_mps2  # the speed falls at +rate
    brake_s = abs(v0 - final) / decel_mps2
    tau = t_path - start_time_s
    if both_ways and final > v0:  # accelerating: extend the path's time so it stays covered
        tau = np.concatenate([tau, tau[-1] + brake_s + np.array([1e-3])]) if (
            tau[-1] < brake_s) else tau
        t_path = start_time_s + tau
    speed = np.where(tau < brake_s, v0 - rate * tau, final)
    travelled = np.where(
        tau < brake_s, v0 * tau - 0.5 * rate * tau**2,
        v0 * brake_s - 0.5 * rate * brake_s**2 + final * (tau - brake_s))
    heading = np.unwrap(rows["heading_rad"])
    along = np.minimum(travelled, s_path[-1])
    beyond = travelled - along
    x = np.interp(along, s_path, rows["x_m"]) + beyond * np.cos(heading[-1])
    y = np.interp(along, s_path, rows["y_m"]) + beyond * np.sin(heading[-1])
    psi = np.interp(along, s_path, heading)
    kappa = np.where(beyond > 0, 0.0, np.interp(along, s_path, rows["curvature_1pm"]))
    ax = np.where(tau < brake_s, -rate, 0.0)
    return Trajectory(time_s=t_path, x_m=x, y_m=y, heading_rad=psi, curvature_1pm=kappa,
                      speed_mps=speed, ax_mps2=ax, ay_mps2=kappa * speed**2)
