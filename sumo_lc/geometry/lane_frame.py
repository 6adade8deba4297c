"""The road frame laid along a lane: the conversions the closed loop makes with
:class:`~sumo_lc.geometry.frames.RoadFrame`, in a lane's (s, d) frame instead.

Road-frame x is arc length along the lane from ``origin_s_m`` and y the offset from
``origin_d_m`` (to the left); a road-frame yaw is relative to the lane's heading at the
point's foot. On a :class:`~sumo_lc.geometry.lanes.StraightLane` whose frame is the ego frame
(origin 0, 0) every method returns the same bits as the frame's own, so a closed loop written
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
        origin_d_m: offset of the origin to the left of the centre line [m].
    """

    lane: Lane
    origin_s_m: float = 0.0
    origin_d_m: float = 0.0

    def to_network(self, x_m: np.ndarray | float, y_m: np.ndarray | float) -> np.ndarray:
        """Road-frame points to network coordinates; shape (..., 2) [m]."""
        return self.lane.position(np.asarray(x_m, dtype=float) + self.origin_s_m,
                                  np.asarray(y_m, dtype=float) + self.origin_d_m)

    def to_road(self, x_m: np.ndarray | float, y_m: np.ndarray | float) -> np.ndarray:
        """Network points to road-frame coordinates; shape (..., 2) [m]."""
        if isinstance(x_m, float | int) and isinstance(y_m, float | int):
            sd = self.lane.local_coordinates(np.array((x_m, y_m), dtype=float))
        else:
            x, y = np.broadcast_arrays(np.asarray(x_m, dtype=float),
                                       np.asarray(y_m, dtype=float))
            sd = self.lane.local_coordinates(np.stack((x, y), -1))
        return np.stack((sd[..., 0] - self.origin_s_m, sd[..., 1] - self.origin_d_m), -1)

    def pose_to_road(self, x_m: float, y_m: float, yaw_rad: float) -> tuple[float, float, float]:
        """One network pose in the road frame: (x [m], y [m], yaw relative to the lane at the
        point's foot [rad] in (-pi, pi])."""
        s, d = self.lane.local_coordinates(np.array((x_m, y_m), dtype=float))
        heading = float(self.lane.heading_at(s))
        return (float(s - self.origin_s_m), float(d - self.origin_d_m),
                wrap_scalar(yaw_rad - heading))

    def poses_to_road(self, x_m: np.ndarray, y_m: np.ndarray,
                      yaw_rad: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`pose_to_road` of many network poses at once (1-D arrays; one projection
        for all): road x, y [m] and yaw relative to the lane [rad] in (-pi, pi]."""
        sd = self.lane.local_coordinates(np.stack((np.asarray(x_m, dtype=float),
                                                   np.asarray(y_m, dtype=float)), -1))
        heading = np.asarray(self.lane.heading_at(sd[..., 0]), dtype=float)
        return (sd[..., 0] - self.origin_s_m, sd[..., 1] - self.origin_d_m,
                wrap_angle(np.asarray(yaw_rad, dtype=float) - heading))

    def pose_to_network(self, x_m: float, y_m: float,
                        yaw_rad: float) -> tuple[float, float, float]:
        """One road-frame pose in network coordinates (inverse of :meth:`pose_to_road`)."""
        s = x_m + self.origin_s_m
        p = self.lane.position(s, y_m + self.origin_d_m)
        return float(p[0]), float(p[1]), wrap_scalar(yaw_rad + float(self.lane.heading_at(s)))
