"""Which lane to change into: the closed loop's lane-choice rule, a pure function.

Lanes are numbered as SUMO numbers them, 0 the rightmost; a change to the left goes to the
origin lane's index + 1, to the right to index - 1. The rule (:func:`choose_target_lane`)
looks at what the sensors see ahead in each lane at the decision (:class:`LaneAhead`: the
slowest vehicle within :data:`LOOKAHEAD_M` ahead, or nobody) and, in this order:

1. **Mandatory**: where the origin lane ends ahead (``origin_ends``: an acceleration lane, a
   lane drop), the neighbour lane that continues, the left one first (a lane that ends is
   joined by the lane on its left on a right-hand-traffic road); the change is mandatory
   (:mod:`sumo_lc.controllers.mandatory`).
2. **Overtake on the left**: the lane on the left when its achievable speed is more than
   :data:`SPEED_GAIN_MPS` above the origin lane's.
3. **Keep right**: the lane on the right when its achievable speed is more than
   :data:`SPEED_GAIN_MPS` above the origin lane's (the ego is held up and the right lane is
   faster: on the leftmost lane behind a slower car, or with the left lane no faster), or,
   when the origin lane is not holding the ego up (its achievable speed is the ego's desired
   speed), when the right lane lets the ego keep its desired speed too.
4. Otherwise (no neighbour faster) the lane on the left if there is one, else the one on the
   right: the change is wished as an overtake and gap acceptance decides when it may start.

A lane's achievable speed is the slowest speed ahead in it within the lookahead, the ego's
desired speed with nobody there (and never above it). On a two-lane road with the ego in
lane 0 the rule always answers lane 1, the change of the paper.
"""

from __future__ import annotations

import dataclasses
import enum
import math
from collections.abc import Mapping, Sequence

LOOKAHEAD_M = 150.0
"""How far ahead of the ego a lane's vehicles bound its achievable speed [m]."""
SPEED_GAIN_MPS = 1.0
"""How much faster a neighbour lane must be than the origin lane to be called faster [m/s]."""


class Direction(enum.Enum):
    """Which side the change goes to."""

    LEFT = "left"
    RIGHT = "right"

    @property
    def side(self) -> int:
        """+1 for the left, -1 for the right: the road frame's
        :attr:`~sumo_lc.geometry.frames.RoadFrame.side`."""
        return 1 if self is Direction.LEFT else -1


class Reason(enum.Enum):
    """Which rule of :func:`choose_target_lane` chose the lane."""

    FIXED = "fixed"
    MANDATORY = "mandatory"
    OVERTAKE_LEFT = "overtake_left"
    KEEP_RIGHT = "keep_right"
    ONLY_CHOICE = "only_choice"


@dataclasses.dataclass(frozen=True)
class LaneAhead:
    """What the sensors see ahead in one lane.

    Attributes:
        index: SUMO lane index (0 = rightmost).
        slowest_mps: the slowest speed of the vehicles ahead of the ego in this lane within
            :data:`LOOKAHEAD_M` [m/s]; None with nobody there.
    """

    index: int
    slowest_mps: float | None = None

    def achievable_mps(self, desired_mps: float) -> float:
        """The speed the ego can keep in this lane: the slowest ahead, at most
        ``desired_mps`` (``desired_mps`` itself with nobody ahead) [m/s]."""
        return desired_mps if self.slowest_mps is None else min(self.slowest_mps, desired_mps)


@dataclasses.dataclass(frozen=True)
class LaneChoice:
    """The lane change to make: from ``origin`` to ``target`` (SUMO lane indices).

    Attributes:
        origin, target: SUMO lane indices, ``|target - origin| = 1``.
        reason: the rule that chose it.
        mandatory: whether the origin lane ends (the change must happen before its end).
    """

    origin: int
    target: int
    reason: Reason
    mandatory: bool = False

    def __post_init__(self) -> None:
        if abs(self.target - self.origin) != 1 or min(self.origin, self.target) < 0:
            raise ValueError(f"LaneChoice {self.origin} -> {self.target}: expected "
                             "neighbouring lanes of non-negative index")

    @property
    def direction(self) -> Direction:
        return Direction.LEFT if self.target > self.origin else Direction.RIGHT

    def describe(self) -> str:
        return (f"lane {self.origin} -> {self.target} ({self.direction.value}, "
                f"{self.reason.value})")


def neighbours(origin: int, lane_count: int) -> tuple[int | None, int | None]:
    """The (right, left) neighbour lane indices of ``origin`` on a road of ``lane_count``
    lanes (None where there is none)."""
    if not 0 <= origin < lane_count:
        raise ValueError(f"lane {origin} not on a road of {lane_count} lane(s)")
    return (origin - 1 if origin > 0 else None,
            origin + 1 if origin + 1 < lane_count else None)


def fixed_choice(origin: int, target: int, lane_count: int, mandatory: bool = False) -> LaneChoice:
    """The change to a given ``target`` lane (a scenario's ``road.target_lane``); ValueError
    unless it neighbours ``origin`` on the road."""
    if target not in neighbours(origin, lane_count):
        raise ValueError(f"target lane {target} does not neighbour lane {origin} on a road "
                         f"of {lane_count} lane(s)")
    return LaneChoice(origin, target, Reason.FIXED, mandatory)


def choose_target_lane(origin: int, lanes: Sequence[LaneAhead] | Mapping[int, LaneAhead],
                       lane_count: int, desired_mps: float, *, origin_ends: bool = False,
                       continuing: frozenset[int] | None = None) -> LaneChoice:
    """The target lane by the rules of the module docstring.

    ``lanes``: what is seen ahead in each lane (lanes left out: nobody seen);
    ``desired_mps``: the ego's desired speed (the road's limit, or ``ego.desired_speed``);
    ``origin_ends``: whether the origin lane ends ahead; ``continuing``: the lanes that go on
    (default: every lane but the origin when it ends). Raises ValueError on a road of one lane
    or when the origin lane ends and no neighbour continues.
    """
    if lane_count < 2:
        raise ValueError(f"a lane change needs two or more lanes, the road has {lane_count}")
    right, left = neighbours(origin, lane_count)
    seen = {a.index: a for a in (lanes.values() if isinstance(lanes, Mapping) else lanes)}

    def speed(index: int) -> float:
        return seen.get(index, LaneAhead(index)).achievable_mps(desired_mps)

    if origin_ends:
        going_on = (continuing if continuing is not None
                    else frozenset(range(lane_count)) - {origin})
        for lane in (left, right):
            if lane is not None and lane in going_on:
                return LaneChoice(origin, lane, Reason.MANDATORY, mandatory=True)
        raise ValueError(f"lane {origin} ends and no neighbour lane continues")
    here = speed(origin)
    if left is not None and speed(left) > here + SPEED_GAIN_MPS:
        return LaneChoice(origin, left, Reason.OVERTAKE_LEFT)
    if right is not None:
        held_up = here < desired_mps - SPEED_GAIN_MPS
        if (speed(right) > here + SPEED_GAIN_MPS
                or (not held_up and speed(right) >= desired_mps - SPEED_GAIN_MPS)):
            return LaneChoice(origin, right, Reason.KEEP_RIGHT)
    if left is not None:
        return LaneChoice(origin, left, Reason.ONLY_CHOICE)
    assert right is not None  # lane_count >= 2
    return LaneChoice(origin, right, Reason.ONLY_CHOICE)


def lanes_ahead(ego_x_m: float, others: Sequence[tuple[int, float, float]],
                lookahead_m: float = LOOKAHEAD_M) -> tuple[LaneAhead, ...]:
    """:class:`LaneAhead` per lane from other vehicles given as (SUMO lane index, rear-bumper
    position along the road [m], speed [m/s]): the slowest of those whose rear is ahead of
    ``ego_x_m`` (the ego's front) by at most ``lookahead_m``. Lanes nobody is seen in are
    left out."""
    slowest: dict[int, float] = {}
    for lane, rear_x, speed in others:
        if 0.0 <= rear_x - ego_x_m <= lookahead_m:
            slowest[lane] = min(slowest.get(lane, math.inf), speed)
    return tuple(LaneAhead(k, v) for k, v in sorted(slowest.items()))
