"""The one conversion between SUMO's network coordinates and the road frame.

The road frame is the paper's ego frame (docs/METHOD.md, "Frame and symbols") laid on the road:
origin on the ego lane's centre line, x along the lane, y towards the target lane (whose
centre is at y = W). For a change to the left y points to the lane's left and the frame is a
rigid transform of the network coordinates (on a straight road); for a change to the right
it is that transform mirrored (y to the lane's right, yaw clockwise), so that the planner,
perception, the monitor and the KPIs see every change as the paper's move to y = +W.
Angles are wrapped to (-pi, pi] in both directions.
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
    """The road frame (x along the ego lane's centre line, y towards the target lane) in
    network coordinates.

    Ego-frame point (x, y) maps to ``origin + R(heading) @ (x, side y)`` in the network; yaw
    angles map as ``heading + side yaw``. Both directions accept arrays (vectorised).

    Attributes:
        origin_x_m, origin_y_m: the ego-frame origin in network coordinates [m].
        heading_rad: direction of the ego-frame x axis, CCW from network +x [rad].
        side: +1 when y points to the lane's left (a change to the left: the rigid
            transform), -1 when it points to its right (a change to the right: mirrored).
    """

    origin_x_m: float
    origin_y_m: float
    heading_rad: float
    side: int = 1

    def __post_init__(self) -> None:
        if self.side not in (1, -1):
            raise ValueError(f"RoadFrame side {self.side!r}: expected 1 (left) or -1 (right)")

    @property
    def mirrored(self) -> bool:
        """Whether y points to the lane's right (a change to the right)."""
        return self.side == -1

    def to_network(self, x_m: np.ndarray | float, y_m: np.ndarray | float) -> np.ndarray:
        """Ego-frame points to network coordinates; returns shape (..., 2) [m]."""
        c, s = math.cos(self.heading_rad), math.sin(self.heading_rad)
        if self.side == -1:
            y_m = -np.asarray(y_m, dtype=float) if not isinstance(y_m, float | int) else -y_m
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
            if self.side == -1:
                return np.array((c * dx + s * dy, s * dx - c * dy))
            return np.array((c * dx + s * dy, -s * dx + c * dy))
        x, y = np.broadcast_arrays(np.asarray(x_m, dtype=float), np.asarray(y_m, dtype=float))
        dx, dy = x - self.origin_x_m, y - self.origin_y_m
        if self.side == -1:
            return np.stack((c * dx + s * dy, s * dx - c * dy), -1)
        return np.stack((c * dx + s * dy, -s * dx + c * dy), -1)

    def pose_to_road(self, x_m: float, y_m: float, yaw_rad: float) -> tuple[float, float, float]:
        """One network pose (a point and a heading) in the road frame: (x [m], y [m], yaw
        [rad] in (-pi, pi]). Plain floats: the per-step, per-vehicle case."""
        c, s = math.cos(self.heading_rad), math.sin(self.heading_rad)
        dx, dy = x_m - self.origin_x_m, y_m - self.origin_y_m
        if self.side == -1:
            return c * dx + s * dy, s * dx - c * dy, wrap_scalar(self.heading_rad - yaw_rad)
        return c * dx + s * dy, -s * dx + c * dy, wrap_scalar(yaw_rad - self.heading_rad)

    def pose_to_network(self, x_m: float, y_m: float,
                        yaw_rad: float) -> tuple[float, float, float]:
        """One road-frame pose in network coordinates (inverse of :meth:`pose_to_road`)."""
        c, s = math.cos(self.heading_rad), math.sin(self.heading_rad)
        if self.side == -1:
            return (self.origin_x_m + c * x_m + s * y_m, self.origin_y_m + s * x_m - c * y_m,
                    wrap_scalar(self.heading_rad - yaw_rad))
        return (self.origin_x_m + c * x_m - s * y_m, self.origin_y_m + s * x_m + c * y_m,
                wrap_scalar(yaw_rad + self.heading_rad))

    def yaw_to_network(self, yaw_rad: np.ndarray | float) -> np.ndarray:
        """Ego-frame yaw to network yaw [rad], wrapped to (-pi, pi]."""
        if self.side == -1:
            return wrap_angle(self.heading_rad - np.asarray(yaw_rad, dtype=float))
        return wrap_angle(np.asarray(yaw_rad, dtype=float) + self.heading_rad)

    def yaw_to_road(self, yaw_rad: np.ndarray | float) -> np.ndarray:
        """Network yaw to ego-frame yaw [rad], wrapped to (-pi, pi]."""
        if self.side == -1:
            return wrap_angle(self.heading_rad - np.asarray(yaw_rad, dtype=float))
        return wrap_angle(np.asarray(yaw_rad, dtype=float) - self.heading_rad)


def wrap_angle(angle_rad: np.ndarray | float) -> np.ndarray:
    """``angle_rad`` wrapped to (-pi, pi] [rad]."""
    return np.pi - np.mod(np.pi - np.asarray(angle_rad, dtype=float), 2.0 * np.pi)


def wrap_scalar(angle_rad: float) -> float:
    """``angle_rad`` wrapped to (-pi, pi] [rad]; an angle already there is returned as is."""
    if -math.pi < angle_rad <= math.pi:
        return angle_rad
    return math.pi - (math.pi - angle_rad) % (2.0 * math.pi)
