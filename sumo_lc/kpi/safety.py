"""Per-step surrogate safety measures between a follower and a leader, and PET.

Pure numpy functions, vectorised (scalars or arrays broadcast). Conventions:

- ``gap_m`` is the bumper-to-bumper gap: the leader's rear bumper minus the follower's front
  bumper along the lane [m]; <= 0 means contact.
- ``closing speed`` = follower speed - leader speed [m/s]; positive when the gap shrinks.
- "Not closing" gives TTC = inf and DRAC = 0. Contact (gap <= 0) gives TTC = 0 and DRAC = inf
  when closing.

Definitions (thresholds: docs/kpis.md):

- TTC = gap / closing speed (constant speeds extrapolated).
- Time headway = gap / follower speed (inf when the follower stands).
- DRAC = closing_speed^2 / (2 gap): the constant deceleration the follower needs to match the
  leader's speed before contact.
- Footprint gap (:func:`footprint_shifts_m`): how far along the road one oriented footprint
  must move to touch another; the two overlap across the road exactly when some shift makes
  them touch, and they are in contact exactly when no shift is needed (the collision check's
  oriented-rectangle test, :func:`sumo_lc.geometry.boxes.boxes_overlap`).
- PET (post-encroachment time) = time from the first road user leaving a conflict area to
  the second one entering it; see :func:`pet_from_occupancy_s` and
  :func:`lane_change_pet_s`.
"""

from __future__ import annotations

import math

import numpy as np

ArrayLike = np.ndarray | float


def bumper_gap_m(leader_front_m: ArrayLike, leader_length_m: ArrayLike,
                 follower_front_m: ArrayLike) -> np.ndarray:
    """Leader rear bumper minus follower front bumper, along the lane [m]."""
    return (np.asarray(leader_front_m, dtype=float) - np.asarray(leader_length_m, dtype=float)
            - np.asarray(follower_front_m, dtype=float))


def time_to_collision_s(gap_m: ArrayLike, follower_speed_mps: ArrayLike,
                        leader_speed_mps: ArrayLike) -> np.ndarray:
    """TTC = gap / closing speed [s]; inf when not closing, 0 at or past contact."""
    gap = np.asarray(gap_m, dtype=float)
    closing = np.asarray(follower_speed_mps, dtype=float) - np.asarray(leader_speed_mps,
                                                                         dtype=float)
    gap, closing = np.broadcast_arrays(gap, closing)
    out = np.full(gap.shape, np.inf)
    closing_mask = closing > 0
    with np.errstate(over="ignore"):  # a closing speed near 0 gives inf: that is the TTC
        np.divide(np.maximum(gap, 0.0), closing, out=out, where=closing_mask)
    out[(gap <= 0) & closing_mask] = 0.0
    return out


def time_headway_s(gap_m: ArrayLike, follower_speed_mps: ArrayLike) -> np.ndarray:
    """Time headway = gap / follower speed [s]; inf when the follower stands, 0 at contact."""
    gap, speed = np.broadcast_arrays(np.asarray(gap_m, dtype=float),
                                     np.asarray(follower_speed_mps, dtype=float))
    out = np.full(gap.shape, np.inf)
    with np.errstate(over="ignore"):  # a speed near 0 gives inf: that is the headway
        np.divide(np.maximum(gap, 0.0), speed, out=out, where=speed > 0)
    return out


def drac_mps2(gap_m: ArrayLike, follower_speed_mps: ArrayLike,
              leader_speed_mps: ArrayLike) -> np.ndarray:
    """DRAC = closing_speed^2 / (2 gap) [m/s^2]; 0 when not closing, inf at contact."""
    gap = np.asarray(gap_m, dtype=float)
    closing = np.asarray(follower_speed_mps, dtype=float) - np.asarray(leader_speed_mps,
                                                                         dtype=float)
    gap, closing = np.broadcast_arrays(gap, closing)
    out = np.zeros(gap.shape)
    closing_mask = closing > 0
    with np.errstate(over="ignore"):  # a gap near 0 gives inf: that is the DRAC
        np.divide(closing**2, 2.0 * gap, out=out, where=closing_mask & (gap > 0))
    out[closing_mask & (gap <= 0)] = np.inf
    return out


def conflict_measures(gap_m: float, follower_speed_mps: float,
                      leader_speed_mps: float) -> tuple[float, float, float]:
    """(TTC [s], time headway [s], DRAC [m/s^2]) of one follower-leader pair, in plain Python.

    The per-step form of :func:`time_to_collision_s`, :func:`time_headway_s` and
    :func:`drac_mps2` (same definitions, tested against them): the co-simulation records a
    handful of pairs every 20 ms, where numpy's per-call overhead would dominate.
    """
    closing = follower_speed_mps - leader_speed_mps
    if gap_m <= 0:
        return (0.0 if closing > 0 else math.inf, 0.0 if follower_speed_mps > 0 else math.inf,
                math.inf if closing > 0 else 0.0)
    ttc = gap_m / closing if closing > 0 else math.inf
    headway = gap_m / follower_speed_mps if follower_speed_mps > 0 else math.inf
    drac = closing * closing / (2.0 * gap_m) if closing > 0 else 0.0
    return ttc, headway, drac


def pet_from_occupancy_s(time_s: np.ndarray, a_in_area: np.ndarray,
                         b_in_area: np.ndarray) -> float:
    """PET of two road users from sampled occupancy of one conflict area [s].

    ``a_in_area`` and ``b_in_area`` are boolean series on ``time_s``. The user that enters
    first is "first". PET = (first sample at which the second user is in the area) - (first
    sample, after its occupancy, at which the first user is out of it), so it is exact to one
    sample. Returns 0 when both occupy the area at a common sample (a conflict, possibly a
    collision), inf when either user never enters or the second never enters after the first.
    """
    t = np.asarray(time_s, dtype=float)
    a = np.asarray(a_in_area, dtype=bool)
    b = np.asarray(b_in_area, dtype=bool)
    if not (t.shape == a.shape == b.shape) or t.ndim != 1:
        raise ValueError("time_s, a_in_area and b_in_area must be 1-D of one length")
    if not a.any() or not b.any():
        return float("inf")
    if (a & b).any():
        return 0.0
    first, second = (a, b) if np.argmax(a) < np.argmax(b) else (b, a)
    enter_second = int(np.argmax(second))
    # last occupancy of the first user before the second enters; it has left by the next sample
    last_first = enter_second - 1 - int(np.argmax(first[:enter_second][::-1]))
    return float(t[enter_second] - t[last_first + 1])


def lane_change_pet_s(time_s: np.ndarray, ego_rear_m: np.ndarray, other_front_m: np.ndarray,
                      entry_index: int) -> float:
    """Lane-change PET against a follower in the target lane [s].

    The conflict point is where the ego's rear bumper is when the ego enters the target lane
    (sample ``entry_index``). PET = time at which the follower's front bumper reaches that
    longitudinal position (linear interpolation between samples) - time of entry. Positions
    are along the lane, same axis for both. Returns 0 when the follower's front is already at
    or past the point at entry (the two are side by side), inf when it never reaches it within
    the series.
    """
    t = np.asarray(time_s, dtype=float)
    rear = np.asarray(ego_rear_m, dtype=float)
    front = np.asarray(other_front_m, dtype=float)
    if not (t.shape == rear.shape == front.shape) or t.ndim != 1:
        raise ValueError("time_s, ego_rear_m and other_front_m must be 1-D of one length")
    if not 0 <= entry_index < t.size:
        raise ValueError(f"entry_index {entry_index} outside the series of {t.size} samples")
    point = rear[entry_index]
    if front[entry_index] >= point:
        return 0.0
    later = np.nonzero(front[entry_index:] >= point)[0]
    if later.size == 0:
        return float("inf")
    k = entry_index + int(later[0])
    f0, f1 = front[k - 1], front[k]
    if not np.isfinite(f0):  # not seen the sample before: no interpolation
        return float(t[k] - t[entry_index])
    frac = (point - f0) / (f1 - f0)
    return float(t[k - 1] + frac * (t[k] - t[k - 1]) - t[entry_index])


def ttc_2d_s(a_x_m: ArrayLike, a_y_m: ArrayLike, a_yaw_rad: ArrayLike, a_length_m: ArrayLike,
             a_width_m: ArrayLike, a_speed_mps: ArrayLike,
             b_x_m: ArrayLike, b_y_m: ArrayLike, b_yaw_rad: ArrayLike, b_length_m: ArrayLike,
             b_width_m: ArrayLike, b_speed_mps: ArrayLike,
             horizon_s: float = 10.0) -> np.ndarray:
    """2-D time to collision [s]: when the two oriented rectangles first touch if each keeps
    its velocity (speed along its heading) and heading; inf if not within ``horizon_s``.

    Rectangles are given by their centres (x, y) [m], heading [rad], length and width [m];
    arrays broadcast (one pair per element, e.g. one per recorded step). Exact, by the
    separating-axis theorem in the relative motion: on each of the four edge normals the
    projected centre distance moves linearly in time, so the pair overlaps on that axis over
    one interval of time; they touch on the intersection of the four intervals. 0 when the
    rectangles overlap now; NaN where an input is NaN (no such vehicle).
    """
    ax, ay, ayaw, al, aw, av = (np.asarray(v, dtype=float) for v in
                                (a_x_m, a_y_m, a_yaw_rad, a_length_m, a_width_m, a_speed_mps))
    bx, by, byaw, bl, bw, bv = (np.asarray(v, dtype=float) for v in
                                (b_x_m, b_y_m, b_yaw_rad, b_length_m, b_width_m, b_speed_mps))
    shape = np.broadcast(ax, ay, ayaw, al, aw, av, bx, by, byaw, bl, bw, bv).shape
    dx, dy = bx - ax, by - ay
    qx = bv * np.cos(byaw) - av * np.cos(ayaw)
    qy = bv * np.sin(byaw) - av * np.sin(ayaw)
    lo = np.zeros(shape)
    hi = np.full(shape, float(horizon_s))
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        for yaw in (ayaw, ayaw + np.pi / 2, byaw, byaw + np.pi / 2):
            nx, ny = np.cos(yaw), np.sin(yaw)
            reach = (0.5 * al * np.abs(np.cos(ayaw) * nx + np.sin(ayaw) * ny)
                     + 0.5 * aw * np.abs(-np.sin(ayaw) * nx + np.cos(ayaw) * ny)
                     + 0.5 * bl * np.abs(np.cos(byaw) * nx + np.sin(byaw) * ny)
                     + 0.5 * bw * np.abs(-np.sin(byaw) * nx + np.cos(byaw) * ny))
            p = dx * nx + dy * ny
            q = qx * nx + qy * ny
            moving = q != 0.0
            t1 = np.where(moving, (-reach - p) / q, -np.inf)
            t2 = np.where(moving, (reach - p) / q, np.inf)
            still_apart = ~moving & (np.abs(p) > reach)
            lo = np.maximum(lo, np.where(still_apart, np.inf, np.minimum(t1, t2)))
            hi = np.minimum(hi, np.where(still_apart, -np.inf, np.maximum(t1, t2)))
    ttc = np.where(lo <= hi, lo, np.inf)
    nan = np.isnan(dx) | np.isnan(dy) | np.isnan(qx) | np.isnan(qy)
    return np.where(nan, np.nan, ttc)


def footprint_shifts_m(a_x_m: float, a_y_m: float, a_yaw_rad: float, a_length_m: float,
                       a_width_m: float, b_x_m: float, b_y_m: float, b_yaw_rad: float,
                       b_length_m: float, b_width_m: float) -> tuple[float, float]:
    """The shifts s along the road's x axis [m] for which rectangle a moved by s touches
    rectangle b: the interval ``(lo, hi)``, ``(inf, -inf)`` when none does (the footprints do
    not overlap across the road, whatever their headings).

    Rectangles by centre (x, y) [m], heading [rad], length and width [m], in the road frame.
    Exact by the separating-axis theorem, as :func:`ttc_2d_s` (a moved at unit speed along
    x): on each of the four edge normals n the projected centre distance is d.n - s n_x, so a
    and b overlap on that axis for s in one interval; they touch on the intersection. ``lo``
    is the gap of b ahead of a (a's footprint must travel ``lo`` to reach it; <= 0: contact
    or b behind), ``-hi`` the gap of a ahead of b; ``lo <= 0 <= hi`` exactly when the two
    overlap now. Plain Python: perception calls it for every vehicle every step.
    """
    dx, dy = b_x_m - a_x_m, b_y_m - a_y_m
    ca, sa, cb, sb = math.cos(a_yaw_rad), math.sin(a_yaw_rad), math.cos(b_yaw_rad), \
        math.sin(b_yaw_rad)
    ahl, ahw, bhl, bhw = 0.5 * a_length_m, 0.5 * a_width_m, 0.5 * b_length_m, 0.5 * b_width_m
    lo, hi = -math.inf, math.inf
    for nx, ny in ((ca, sa), (-sa, ca), (cb, sb), (-sb, cb)):
        reach = (ahl * abs(ca * nx + sa * ny) + ahw * abs(-sa * nx + ca * ny)
                 + bhl * abs(cb * nx + sb * ny) + bhw * abs(-sb * nx + cb * ny))
        p = dx * nx + dy * ny
        if abs(nx) < 1e-12:  # an axis across the road: no shift along x changes it
            if abs(p) > reach:
                return math.inf, -math.inf
            continue
        s1, s2 = (p - reach) / nx, (p + reach) / nx
        lo, hi = max(lo, min(s1, s2)), min(hi, max(s1, s2))
    return (lo, hi) if lo <= hi else (math.inf, -math.inf)
