"""Vehicle footprints as oriented rectangles and their overlap test (separating axis theorem).

Pure numpy, vectorised: every field of :class:`OrientedBox` may be a scalar or an array, and
:func:`boxes_overlap` broadcasts, so one ego box is tested against many others in one call.
SUMO side collisions are not a collision type of their own, so the co-simulation keeps this
test as its own collision check.

Conventions: network (or any right-handed planar) coordinates in metres, yaw in radians
counter-clockwise from +x, ``length_m`` along the heading, ``width_m`` across it. SUMO reports a
vehicle's *front bumper* centre; its footprint centre is ``length/2`` behind that along the
heading (:meth:`OrientedBox.from_front`).
"""

from __future__ import annotations

import dataclasses

import numpy as np

ArrayLike = np.ndarray | float


@dataclasses.dataclass(frozen=True)
class OrientedBox:
    """A rectangle (or an array of rectangles) in the plane.

    Attributes (scalars or broadcastable arrays):
        centre_x_m, centre_y_m: centre of the rectangle [m].
        yaw_rad: direction of the length axis, CCW from +x [rad].
        length_m: extent along the heading [m].
        width_m: extent across the heading [m].
    """

    centre_x_m: ArrayLike
    centre_y_m: ArrayLike
    yaw_rad: ArrayLike
    length_m: ArrayLike
    width_m: ArrayLike

    @classmethod
    def from_front(cls, front_x_m: ArrayLike, front_y_m: ArrayLike, yaw_rad: ArrayLike,
                   length_m: ArrayLike, width_m: ArrayLike) -> OrientedBox:
        """The footprint of a vehicle whose front-bumper centre is given (SUMO's position)."""
        return cls.from_reference(front_x_m, front_y_m, yaw_rad, length_m, width_m,
                                  ref_to_front_m=0.0)

    @classmethod
    def from_reference(cls, x_m: ArrayLike, y_m: ArrayLike, yaw_rad: ArrayLike,
                       length_m: ArrayLike, width_m: ArrayLike,
                       ref_to_front_m: ArrayLike) -> OrientedBox:
        """The footprint of a vehicle given a point on its axis ``ref_to_front_m`` behind the
        front bumper (e.g. the CoM with ``ref_to_front_m`` = la, CoM to front bumper)."""
        yaw = np.asarray(yaw_rad, dtype=float)
        shift = np.asarray(ref_to_front_m, dtype=float) - 0.5 * np.asarray(length_m, dtype=float)
        return cls(
            centre_x_m=np.asarray(x_m, dtype=float) + shift * np.cos(yaw),
            centre_y_m=np.asarray(y_m, dtype=float) + shift * np.sin(yaw),
            yaw_rad=yaw,
            length_m=np.asarray(length_m, dtype=float),
            width_m=np.asarray(width_m, dtype=float),
        )

    def front_m(self) -> np.ndarray:
        """Front-bumper centre, shape (..., 2) [m]."""
        yaw = np.asarray(self.yaw_rad, dtype=float)
        half = 0.5 * np.asarray(self.length_m, dtype=float)
        return np.stack(np.broadcast_arrays(self.centre_x_m + half * np.cos(yaw),
                                            self.centre_y_m + half * np.sin(yaw)), -1)

    def corners_m(self) -> np.ndarray:
        """Corners, counter-clockwise from the front-left one, shape (..., 4, 2) [m].

        Order: front-left, rear-left, rear-right, front-right.
        """
        yaw = np.asarray(self.yaw_rad, dtype=float)
        c, s = np.cos(yaw), np.sin(yaw)
        hl = 0.5 * np.asarray(self.length_m, dtype=float)
        hw = 0.5 * np.asarray(self.width_m, dtype=float)
        cx = np.asarray(self.centre_x_m, dtype=float)
        cy = np.asarray(self.centre_y_m, dtype=float)
        signs = ((1.0, 1.0), (-1.0, 1.0), (-1.0, -1.0), (1.0, -1.0))
        pts = [
            np.stack(np.broadcast_arrays(cx + sl * hl * c - sw * hw * s,
                                         cy + sl * hl * s + sw * hw * c), -1)
            for sl, sw in signs
        ]
        return np.stack(pts, axis=-2)


def boxes_overlap(a: OrientedBox, b: OrientedBox, margin_m: float = 0.0) -> np.ndarray:
    """Whether rectangles ``a`` and ``b`` overlap (broadcast element-wise), as a bool array.

    Separating axis theorem: two convex polygons are disjoint iff their projections onto some
    edge normal are disjoint; for rectangles the candidates are the two axes of each. Touching
    counts as overlap. ``margin_m`` >= 0 inflates both rectangles by that much on every side.
    """
    ax, ay = np.asarray(a.centre_x_m, dtype=float), np.asarray(a.centre_y_m, dtype=float)
    bx, by = np.asarray(b.centre_x_m, dtype=float), np.asarray(b.centre_y_m, dtype=float)
    ya, yb = np.asarray(a.yaw_rad, dtype=float), np.asarray(b.yaw_rad, dtype=float)
    ahl = 0.5 * np.asarray(a.length_m, dtype=float) + margin_m
    ahw = 0.5 * np.asarray(a.width_m, dtype=float) + margin_m
    bhl = 0.5 * np.asarray(b.length_m, dtype=float) + margin_m
    bhw = 0.5 * np.asarray(b.width_m, dtype=float) + margin_m
    dx, dy = bx - ax, by - ay
    ca, sa, cb, sb = np.cos(ya), np.sin(ya), np.cos(yb), np.sin(yb)
    # |cos| and |sin| of the relative angle: projections of b's axes on a's and vice versa.
    cr = np.abs(ca * cb + sa * sb)
    sr = np.abs(sa * cb - ca * sb)
    separated = (
        (np.abs(dx * ca + dy * sa) > ahl + bhl * cr + bhw * sr)  # a's length axis
        | (np.abs(-dx * sa + dy * ca) > ahw + bhl * sr + bhw * cr)  # a's width axis
        | (np.abs(dx * cb + dy * sb) > bhl + ahl * cr + ahw * sr)  # b's length axis
        | (np.abs(-dx * sb + dy * cb) > bhw + ahl * sr + ahw * cr)  # b's width axis
    )
    return ~separated
