"""The one conversion between SUMO's network coordinates and the road frame.

The road frame is the paper's ego frame (docs/METHOD.md, "Frame and symbols") laid on the road:
origin on the ego lane's centre line, x along the lane, y to its left (towards the target
lane, whose centre is at y = W). On a straight road it is a rigid transform of the network
coordinates. Angles are wrapped to (-pi, pi] in both directions.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np


@dataclasses.dataclass(frozen=True)
class RoadEdges:
    """A road's outer edge lines in the road frame: the y of the right edge (below the ego
    lane) and of the left edge (beyond the leftmost lane) [m]."""

    right_y_m: float
    left_y_m: float


@dataclasses.dataclass(frozen=True)
class RoadFrame:
    """The road frame (x along the ego lane's centre line, y to its left) in network coordinates.

    Ego-frame point (x, y) maps to ``origin + R(heading) @ (x, y)`` in the network; yaw angles
    differ by ``heading_rad``. Both directions accept arrays (vectorised).

    Attributes:
        origin_x_m, origin_y_m: the ego-frame origin in network coordinates [m].
        heading_rad: direction of the ego-frame x axis, CCW from network +x [rad].
    """

    origin_x_m: float
    origin_y_m: float
    heading_rad: float

    def to_network(self, x_m: np.ndarray | float, y_m: np.ndarray | float) -> np.ndarray:
        """Ego-frame points to network coordinates; returns shape (..., 2) [m]."""
        c, s = math.cos(self.heading_rad), math.sin(self.heading_rad)
        if isinstance(x_m, float | int) and isinstance(y_m, float | int):  # the per-step case
            return np.array((self.origin_x_m + c * x_m - s * y_m,
                             self.origin_y_m + s * x_m + c * y_m))
        x, y = np.broadcast_arrays(np.asarray(x_m, dtype=float), np.asarray(y_m, dtype=float))
        return np.stack((self.origin_x_m + c * x - s * y, self.origin_y_m + s * x + c * y), -1)

    def to_road(self, x_m: np.ndarray | float, y_m: np.ndarray | float) -> np.ndarray:
        """Network points to ego-frame coordinates; returns shape (..., 2) [m]."""
        c, s = math.cos(self.heading_rad), math.sin(self.heading_rad)
        if isinstance(x_m, float | int) and isinstance(y_m, float | int):  # the per-step case
            dx, dy = x_m - self.origin_x_m, y_m - self.origin_y_m
            return np.array((c * dx + s * dy, -s * dx + c * dy))
        x, y = np.broadcast_arrays(np.asarray(x_m, dtype=float), np.asarray(y_m, dtype=float))
        dx, dy = x - self.origin_x_m, y - self.origin_y_m
        return np.stack((c * dx + s * dy, -s * dx + c * dy), -1)

    def pose_to_road(self, x_m: float, y_m: float, yaw_rad: float) -> tuple[float, float, float]:
        """One network pose (a point and a heading) in the road frame: (x [m], y [m], yaw
        [rad] in (-pi, pi]). Plain floats: the per-step, per-vehicle case."""
        c, s = math.cos(self.heading_rad), math.sin(self.heading_rad)
        dx, dy = x_m - self.origin_x_m, y_m - self.origin_y_m
        return c * dx + s * dy, -s * dx + c * dy, wrap_scalar(yaw_rad - self.heading_rad)

    def pose_to_network(self, x_m: float, y_m: float,
                        yaw_rad: float) -> tuple[float, float, float]:
        """One road-frame pose in network coordinates (inverse of :meth:`pose_to_road`)."""
        c, s = math.cos(self.heading_rad), math.sin(self.heading_rad)
        return (self.origin_x_m + c * x_m - s * y_m, self.origin_y_m + s * x_m + c * y_m,
                wrap_scalar(yaw_rad + self.heading_rad))

    def yaw_to_network(self, yaw_rad: np.ndarray | float) -> np.ndarray:
        """Ego-frame yaw to network yaw [rad], wrapped to (-pi, pi]."""
        return wrap_angle(np.asarray(yaw_rad, dtype=float) + self.heading_rad)

    def yaw_to_road(self, yaw_rad: np.ndarray | float) -> np.ndarray:
        """Network yaw to ego-frame yaw [rad], wrapped to (-pi, pi]."""
        return wrap_angle(np.asarray(yaw_rad, dtype=float) - self.heading_rad)


def wrap_angle(angle_rad: np.ndarray | float) -> np.ndarray:
    """``angle_rad`` wrapped to (-pi, pi] [rad]."""
    return np.pi - np.mod(np.pi - np.asarray(angle_rad, dtype=float), 2.0 * np.pi)


def wrap_scalar(angle_rad: float) -> float:
    """``angle_rad`` wrapped to (-pi, pi] [rad]; an angle already there is returned as is."""
    if -math.pi < angle_rad <= math.pi:
        return angle_rad
    return math.pi - (math.pi - angle_rad) % (2.0 * math.pi)
