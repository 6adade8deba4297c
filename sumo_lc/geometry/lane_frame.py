"""The road frame laid along a lane: the conversions the closed loop makes with
:class:`~sumo_lc.geometry.frames.RoadFrame`, in a lane's (s, d) frame instead.

Road-frame x is arc length along the lane from ``origin_s_m`` and y the offset from
``origin_d_m`` towards the target lane: to the lane's left for a change to the left
(``side`` = 1), to its right for a change to the right (``side`` = -1, the mirrored frame, as
:class:`~sumo_lc.geometry.frames.RoadFrame`'s: the target lane's centre is at y = +W either
way). A road-frame yaw is relative to the lane's heading at the point's foot, counter-clockwise
for ``side`` = 1, clockwise for -1; the centre line's curvature in the frame
(:meth:`LaneFrame.curvature_at`) is the lane's times ``side`` (positive turning towards +y).
On a :class:`~sumo_lc.geometry.lanes.StraightLane` whose frame is the ego frame (origin 0, 0,
``side`` 1) every method returns the same bits as the frame's own, so a closed loop written
against ``RoadFrame`` can take a ``LaneFrame`` and change nothing on a straight road
(tests/geometry/test_lane_frame.py).

What this frame is for: positions, gaps and lateral offsets of perception and the records.
It is not a Cartesian frame on a bent lane (arc length at offset d runs (1 - kappa d) times as
fast as s): a vehicle model integrated in it as if it were moves as if the road were straight.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from sumo_lc.geometry.frames import wrap_angle, wrap_scalar
from sumo_lc.geometry.lanes import Lane


@dataclasses.dataclass(frozen=True)
class LaneFrame:
    """The road frame along ``lane`` with its origin at (``origin_s_m``, ``origin_d_m``).

    Attributes:
        lane: the origin lane (its domain is the frame's: points outside raise
            :class:`~sumo_lc.geometry.lanes.LaneDomainError`).
        origin_s_m: arc length of the origin [m].
        origin_d_m: offset of the origin to the left of the centre line (the lane's own d,
            whatever ``side``) [m].
        side: +1 when y points to the lane's left (a change to the left), -1 when it points
            to its right (a change to the right: the mirrored frame).
    """

    lane: Lane
    origin_s_m: float = 0.0
    origin_d_m: float = 0.0
    side: int = 1

    def __post_init__(self) -> None:
        if self.side not in (1, -1):
            raise ValueError(f"LaneFrame side {self.side!r}: expected 1 (left) or -1 (right)")

    @property
    def mirrored(self) -> bool:
        """Whether y points to the lane's right (a change to the right)."""
        return self.side == -1

    def lane_d(self, y_m: np.ndarray | float) -> np.ndarray | float:
        """The lane's own offset d (to its left) of road-frame y [m]."""
        if self.side == -1:
            return self.origin_d_m - np.asarray(y_m, dtype=float)
        return np.asarray(y_m, dtype=float) + self.origin_d_m

    def road_y(self, d_m: np.ndarray | float) -> np.ndarray:
        """Road-frame y of the lane's own offset d (inverse of :meth:`lane_d`) [m]."""
        if self.side == -1:
            return self.origin_d_m - np.asarray(d_m, dtype=float)
        return np.asarray(d_m, dtype=float) - self.origin_d_m

    def curvature_at(self, x_m: np.ndarray | float) -> np.ndarray:
        """Curvature of the lane's centre line at road x ``x_m`` in the frame: positive
        turning towards +y (the lane's own curvature times ``side``) [1/m]."""
        kappa = self.lane.curvature_at(np.asarray(x_m, dtype=float) + self.origin_s_m)
        return -kappa if self.side == -1 else kappa

    def to_network(self, x_m: np.ndarray | float, y_m: np.ndarray | float) -> np.ndarray:
        """Road-frame points to network coordinates; shape (..., 2) [m]."""
        return self.lane.position(np.asarray(x_m, dtype=float) + self.origin_s_m,
                                  self.lane_d(y_m))

    def to_road(self, x_m: np.ndarray | float, y_m: np.ndarray | float) -> np.ndarray:
        """Network points to road-frame coordinates; shape (..., 2) [m]."""
        if isinstance(x_m, float | int) and isinstance(y_m, float | int):
            sd = self.lane.local_coordinates(np.array((x_m, y_m), dtype=float))
        else:
            x, y = np.broadcast_arrays(np.asarray(x_m, dtype=float),
                                       np.asarray(y_m, dtype=float))
            sd = self.lane.local_coordinates(np.stack((x, y), -1))
        return np.stack((sd[..., 0] - self.origin_s_m, self.road_y(sd[..., 1])), -1)

    def _yaw_to_road(self, yaw_rad: np.ndarray, heading_rad: np.ndarray) -> np.ndarray:
        if self.side == -1:
            return wrap_angle(heading_rad - yaw_rad)
        return wrap_angle(yaw_rad - heading_rad)

    def pose_to_road(self, x_m: float, y_m: float, yaw_rad: float) -> tuple[float, float, float]:
        """One network pose in the road frame: (x [m], y [m], yaw relative to the lane at the
        point's foot [rad] in (-pi, pi])."""
        s, d = self.lane.local_coordinates(np.array((x_m, y_m), dtype=float))
        heading = float(self.lane.heading_at(s))
        if self.side == -1:
            return (float(s - self.origin_s_m), float(self.origin_d_m - d),
                    wrap_scalar(heading - yaw_rad))
        return (float(s - self.origin_s_m), float(d - self.origin_d_m),
                wrap_scalar(yaw_rad - heading))

    def poses_to_road(self, x_m: np.ndarray, y_m: np.ndarray,
                      yaw_rad: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`pose_to_road` of many network poses at once (1-D arrays; one projection
        for all): road x, y [m] and yaw relative to the lane [rad] in (-pi, pi]."""
        sd = self.lane.local_coordinates(np.stack((np.asarray(x_m, dtype=float),
                                                   np.asarray(y_m, dtype=float)), -1))
        heading = np.asarray(self.lane.heading_at(sd[..., 0]), dtype=float)
        return (sd[..., 0] - self.origin_s_m, self.road_y(sd[..., 1]),
                self._yaw_to_road(np.asarray(yaw_rad, dtype=float), heading))

    def poses_in_domain(self, x_m: np.ndarray, y_m: np.ndarray, yaw_rad: np.ndarray
                        ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Network poses (1-D arrays) in the road frame where the lane's projection covers
        them, with one projection for all and without raising: (the indices of the poses
        inside the domain, their road x, y [m] and yaw relative to the lane [rad])."""
        proj = self.lane.project(np.stack((np.asarray(x_m, dtype=float),
                                           np.asarray(y_m, dtype=float)), -1))
        inside = np.flatnonzero(proj.inside)
        if inside.size == 0:
            empty = np.empty(0)
            return inside, empty, empty, empty
        s = proj.s_m[inside]
        heading = np.asarray(self.lane.heading_at(s), dtype=float)
        return (inside, s - self.origin_s_m, self.road_y(proj.d_m[inside]),
                self._yaw_to_road(np.asarray(yaw_rad, dtype=float)[inside], heading))

    def pose_to_network(self, x_m: float, y_m: float,
                        yaw_rad: float) -> tuple[float, float, float]:
        """One road-frame pose in network coordinates (inverse of :meth:`pose_to_road`)."""
        s = x_m + self.origin_s_m
        if self.side == -1:
            p = self.lane.position(s, self.origin_d_m - y_m)
            return float(p[0]), float(p[1]), wrap_scalar(float(self.lane.heading_at(s))
                                                         - yaw_rad)
        p = self.lane.position(s, y_m + self.origin_d_m)
        return float(p[0]), float(p[1]), wrap_scalar(yaw_rad + float(self.lane.heading_at(s)))
