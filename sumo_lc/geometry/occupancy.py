"""Which lanes a vehicle's footprint is in: one rule, from the lanes' own geometry.

A footprint (an :class:`~sumo_lc.geometry.boxes.OrientedBox`) is *in* a lane when any part of
it is: the offsets d of its four corners, in that lane's frame, span an interval that overlaps
the lane's open band (-w/2, w/2) (a vehicle moving in counts from its first centimetre over
the line). Its *centre lane* is the lane whose band (-w/2, w/2] holds the footprint's centre
(a centre exactly on a line belongs to the lane to its right, as
:func:`sumo_lc.kpi.phases.crossed` counts it). Corners whose projection lies outside a lane's
domain (past its end) do not count for that lane. On a curve the footprint's long sides bulge
past the corners' d by the sagitta l^2 / (8 R) (8 mm for a 5 m car at R = 400 m), which this
rule ignores.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import numpy as np

from sumo_lc.geometry.boxes import OrientedBox
from sumo_lc.geometry.lanes import Lane


@dataclasses.dataclass(frozen=True)
class LaneOccupancy:
    """The lanes a footprint is in.

    Attributes:
        lanes: indices (into the lanes given) of every lane any part of it is in, ascending.
        centre_lane: index of the lane holding its centre, or -1 when no lane does (off the
            road, or past every lane's end).
    """

    lanes: tuple[int, ...]
    centre_lane: int

    def occupies(self, index: int) -> bool:
        """Whether any part of the footprint is in lane ``index``."""
        return index in self.lanes


def lane_of(footprint: OrientedBox, lanes: Sequence[Lane]) -> LaneOccupancy:
    """The lanes (e.g. an edge's, rightmost first) that one footprint is in (module
    docstring). ``footprint``'s fields must be scalars."""
    corners = footprint.corners_m()
    if corners.shape != (4, 2):
        raise ValueError(f"lane_of takes one footprint, got corners of shape {corners.shape}")
    centre = np.array((float(footprint.centre_x_m), float(footprint.centre_y_m)))
    points = np.concatenate((corners, centre[None]))
    occupied: list[int] = []
    centre_lane = -1
    for index, lane in enumerate(lanes):
        inside = lane.covers(points)
        if not inside.any():
            continue
        sd = lane.local_coordinates(points[inside])
        half = 0.5 * lane.width_at(sd[:, 0])
        d, is_corner = sd[:, 1], np.flatnonzero(inside) < 4
        if is_corner.any():
            low, high = d[is_corner].min(), d[is_corner].max()
            if low < half[is_corner].max() and high > -half[is_corner].max():
                occupied.append(index)
        if inside[4] and centre_lane < 0 and -half[-1] < d[-1] <= half[-1]:
            centre_lane = index
    return LaneOccupancy(tuple(occupied), centre_lane)
