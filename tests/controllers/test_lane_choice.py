"""The lane-choice rule (:mod:`sumo_lc.controllers.lane_choice`): properties over any road."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sumo_lc.controllers.lane_choice import (
    SPEED_GAIN_MPS,
    Direction,
    LaneAhead,
    LaneChoice,
    Reason,
    choose_target_lane,
    fixed_choice,
    lanes_ahead,
    neighbours,
)

DESIRED = 30.0
speeds = st.one_of(st.none(), st.floats(0.0, 45.0))


@st.composite
def roads(draw: st.DrawFn) -> tuple[int, int, dict[int, LaneAhead]]:
    count = draw(st.integers(2, 6))
    origin = draw(st.integers(0, count - 1))
    seen = {k: LaneAhead(k, s) for k in range(count) if (s := draw(speeds)) is not None}
    return origin, count, seen


def _speed(seen: dict[int, LaneAhead], k: int) -> float:
    return seen.get(k, LaneAhead(k)).achievable_mps(DESIRED)


@settings(max_examples=30)
@given(roads())
def test_the_target_always_neighbours_the_origin_on_the_road(road: tuple) -> None:
    origin, count, seen = road
    choice = choose_target_lane(origin, seen, count, DESIRED)
    assert abs(choice.target - choice.origin) == 1 and 0 <= choice.target < count
    assert choice.origin == origin and not choice.mandatory
    assert choice.direction is (Direction.LEFT if choice.target > origin else Direction.RIGHT)


@settings(max_examples=30)
@given(roads())
def test_a_faster_left_lane_is_always_taken(road: tuple) -> None:
    origin, count, seen = road
    choice = choose_target_lane(origin, seen, count, DESIRED)
    left_faster = (origin + 1 < count
                   and _speed(seen, origin + 1) > _speed(seen, origin) + SPEED_GAIN_MPS)
    assert (choice.reason is Reason.OVERTAKE_LEFT) == left_faster
    if left_faster:
        assert choice.target == origin + 1


@settings(max_examples=30)
@given(roads())
def test_the_ego_goes_right_only_when_the_right_lane_is_faster_or_keeps_its_speed(
        road: tuple) -> None:
    origin, count, seen = road
    choice = choose_target_lane(origin, seen, count, DESIRED)
    if choice.direction is Direction.RIGHT:
        here, right = _speed(seen, origin), _speed(seen, origin - 1)
        assert (right > here + SPEED_GAIN_MPS
                or (here >= DESIRED - SPEED_GAIN_MPS and right >= DESIRED - SPEED_GAIN_MPS)
                or origin + 1 == count)  # the leftmost lane: right is the only choice
        if origin + 1 < count:  # there was a left lane and it was not faster
            assert _speed(seen, origin + 1) <= here + SPEED_GAIN_MPS


@settings(max_examples=30)
@given(st.integers(2, 6), st.data())
def test_no_neighbour_faster_the_change_is_to_the_left_where_there_is_a_left_lane(
        count: int, data: st.DataObject) -> None:
    origin = data.draw(st.integers(0, count - 2))
    slow = data.draw(st.floats(0.0, DESIRED - 2.0))
    seen = [LaneAhead(k, slow) for k in range(count)]  # every lane as slow as the origin
    choice = choose_target_lane(origin, seen, count, DESIRED)
    assert (choice.target, choice.reason) == (origin + 1, Reason.ONLY_CHOICE)


@settings(max_examples=30)
@given(st.one_of(st.none(), st.floats(0.0, 45.0)), st.one_of(st.none(), st.floats(0.0, 45.0)))
def test_two_lanes_from_lane_0_always_lane_1_the_paper_s_change(here: float | None,
                                                               there: float | None) -> None:
    seen = [LaneAhead(0, here), LaneAhead(1, there)]
    assert choose_target_lane(0, seen, 2, DESIRED).target == 1


@settings(max_examples=30)
@given(roads())
def test_a_lane_that_ends_makes_the_change_mandatory_to_a_lane_that_goes_on(road: tuple) -> None:
    origin, count, seen = road
    going_on = frozenset(k for k in range(count) if k != origin)
    choice = choose_target_lane(origin, seen, count, DESIRED, origin_ends=True,
                                continuing=going_on)
    assert choice.mandatory and choice.reason is Reason.MANDATORY
    assert choice.target == (origin + 1 if origin + 1 < count else origin - 1)


def test_a_lane_that_ends_with_no_lane_going_on_beside_it_is_refused() -> None:
    with pytest.raises(ValueError, match="no neighbour lane continues"):
        choose_target_lane(1, [], 3, DESIRED, origin_ends=True, continuing=frozenset({1}))


def test_on_the_middle_lane_held_up_the_left_is_preferred_then_the_right() -> None:
    held_up = {1: LaneAhead(1, 22.0)}
    assert choose_target_lane(1, held_up, 3, DESIRED).reason is Reason.OVERTAKE_LEFT
    left_slow = {**held_up, 2: LaneAhead(2, 21.0)}
    choice = choose_target_lane(1, left_slow, 3, DESIRED)
    assert (choice.target, choice.reason) == (0, Reason.KEEP_RIGHT)
    assert choice.describe() == "lane 1 -> 0 (right, keep_right)"


def test_not_held_up_the_ego_keeps_right_where_the_right_lane_lets_it_keep_its_speed() -> None:
    choice = choose_target_lane(2, {1: LaneAhead(1, 35.0)}, 3, DESIRED)
    assert (choice.target, choice.reason) == (1, Reason.KEEP_RIGHT)


def test_fixed_choices_must_neighbour_the_origin() -> None:
    assert fixed_choice(1, 0, 3) == LaneChoice(1, 0, Reason.FIXED)
    with pytest.raises(ValueError, match="does not neighbour"):
        fixed_choice(0, 2, 3)
    with pytest.raises(ValueError, match="does not neighbour"):
        fixed_choice(2, 3, 3)
    assert neighbours(0, 2) == (None, 1) and neighbours(2, 3) == (1, None)


def test_lanes_ahead_keeps_the_slowest_rear_within_the_lookahead() -> None:
    seen = lanes_ahead(100.0, [(1, 120.0, 25.0), (1, 200.0, 20.0), (1, 300.0, 5.0),
                               (2, 90.0, 1.0), (0, 150.0, 30.0)])
    assert seen == (LaneAhead(0, 30.0), LaneAhead(1, 20.0))
    assert math.isclose(LaneAhead(3).achievable_mps(DESIRED), DESIRED)
