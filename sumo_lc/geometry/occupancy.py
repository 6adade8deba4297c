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
    if np.shape(footprint.corners_m()) != (4, 2):
        raise ValueError(f"lane_of takes one footprint, got corners of shape "
                         f"{np.shape(footprint.corners_m())}: use lanes_of")
    return lanes_of(footprint, lanes)[0]


def lanes_of(footprints: OrientedBox, lanes: Sequence[Lane]) -> tuple[LaneOccupancy, ...]:
    """:func:`lane_of` for many footprints at once (an :class:`OrientedBox` of 1-D arrays):
    one projection per lane of every corner and centre."""
    corners = footprints.corners_m().reshape(-1, 4, 2)
    n = len(corners)
    centres = np.stack(np.broadcast_arrays(np.asarray(footprints.centre_x_m, dtype=float),
                                           np.asarray(footprints.centre_y_m, dtype=float)),
                       -1).reshape(n, 2)
    points = np.concatenate((corners, centres[:, None, :]), axis=1)  # (n, 5, 2)
    occupied = np.zeros((len(lanes), n), dtype=bool)
    centre_in = np.zeros((len(lanes), n), dtype=bool)
    for index, lane in enumerate(lanes):
        proj = lane.project(points)
        s = np.clip(proj.s_m, lane.start_s_m, lane.end_s_m)
        half = 0.5 * lane.width_at(s)
        corner_in = proj.inside[:, :4]
        d = proj.d_m[:, :4]
        low = np.where(corner_in, d, np.inf).min(axis=1)
        high = np.where(corner_in, d, -np.inf).max(axis=1)
        reach = np.where(corner_in, half[:, :4], 0.0).max(axis=1)
        occupied[index] = corner_in.any(axis=1) & (low < reach) & (high > -reach)
        centre_in[index] = (proj.inside[:, 4] & (-half[:, 4] < proj.d_m[:, 4])
                            & (proj.d_m[:, 4] <= half[:, 4]))
    first = np.where(centre_in.any(axis=0), np.argmax(centre_in, axis=0), -1)
    return tuple(LaneOccupancy(tuple(int(k) for k in np.flatnonzero(occupied[:, i])),
                               int(first[i])) for i in range(n))
