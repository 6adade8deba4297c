"""Settings of the Bezier planner: the ``[planner]`` table of a scenario file.

The paper gives no values for its weights, normalising maxima and bounds (they come "from a
mature driver model and actual lane-change data"); the defaults below are ours, chosen so that
every case of the paper's Section 4.2 is feasible and behaves as the paper describes
(variable speed slows down at 72 km/h and speeds up at 36 km/h, lowering the peak lateral
acceleration in the first and shortening the lane change in the second). The curvature weight
w11 dominates J1 so that the 72 km/h lane change keeps its lateral acceleration near 2 m/s^2;
the small weights on longitudinal acceleration (w23, w33) let the speed move by 1-2 m/s.

``v_max`` defaults to the road's speed limit (-1, filled in by :meth:`PlannerConfig.resolved`
from the network's lane speed); the paper's scenario files pin its 25 m/s. With these
defaults the variable-speed plan is feasible from 60 to 130 km/h behind a leader 10-60 km/h
slower 1.5-3 s ahead (tests/planning/test_highway_speeds.py).
"""

from __future__ import annotations

import dataclasses

from sumo_lc.config.fields import choice, quantity, validate
from sumo_lc.errors import ParameterError
from sumo_lc.units import GRAVITY_MPS2

ROAD_SPEED_LIMIT = -1.0
"""``planner.v_max`` meaning "the road's speed limit", filled in by
:meth:`PlannerConfig.resolved`."""


@dataclasses.dataclass(frozen=True)
class PlannerConfig:
    """Parameters of the collision-avoidance and lane-change planner (Eq. 9-41)."""

    safety_radius: float = quantity(
        0.5, unit="m", gt=0.0, le=3.0,
        doc="r: radius of the safety circle around (D + la - d, w/2) (Eq. 15); paper 0.5-1 m.")
    danger_coefficient: float | str = dataclasses.field(
        default="auto",
        metadata={"sumo_lc_doc": "kd of Eq. 14 in [0, 1], or 'auto' for the rule "
                                 "kd = danger_coefficient_max * (v0 - vf) / v0."})
    danger_coefficient_max: float = quantity(
        0.15, unit="-", ge=0.0, le=1.0,
        doc="Largest kd of the 'auto' rule, reached when the leader stands still.")
    min_reserved_distance: float = quantity(
        1.5, unit="m", ge=0.0, le=50.0,
        doc="d0: minimum reserved distance to the leader (Eq. 14).")
    velocity_mode: str = choice(
        "variable", ("variable", "constant"),
        doc="'variable': z12, z13, z23 by SQP (Eq. 34-41); 'constant': every z = v0.")
    v_max: float = quantity(
        ROAD_SPEED_LIMIT, unit="m/s", ge=ROAD_SPEED_LIMIT, le=70.0,
        doc="vmax: speed limit of the plan (Eq. 33), at most the road's; -1: the road's speed "
            "limit (the network's lane speed).")
    v_min: float = quantity(
        1.0, unit="m/s", gt=0.0, le=70.0,
        doc="Lowest speed the plan may reach; keeps the time map d tau = |P'| dt / Z finite.")
    ay_max: float = quantity(
        4.0, unit="m/s^2", gt=0.0, le=15.0,
        doc="ay_max: largest lateral acceleration (Eq. 30).")
    ax_max: float = quantity(
        2.0, unit="m/s^2", gt=0.0, le=15.0,
        doc="ax_max: largest |longitudinal acceleration| (Eq. 32), braking included.")
    friction: float = quantity(
        0.85, unit="-", gt=0.0, le=2.0, doc="mu: tyre-road friction coefficient (Eq. 31).")
    w11: float = quantity(30.0, unit="-", ge=0.0, doc="J1 weight of the curvature term (Eq. 20).")
    w12: float = quantity(1.0, unit="-", ge=0.0, doc="J1 weight of the time term (Eq. 20).")
    w13: float = quantity(1.0, unit="-", ge=0.0, doc="J1 weight of the length term (Eq. 20).")
    w21: float = quantity(1.0, unit="-", ge=0.0, doc="J2 weight of the speed term (Eq. 34).")
    w22: float = quantity(
        3.0, unit="-", ge=0.0, doc="J2 weight of the lateral-acceleration term (Eq. 34).")
    w23: float = quantity(
        0.2, unit="-", ge=0.0, doc="J2 weight of the longitudinal-acceleration term (Eq. 34).")
    w31: float = quantity(1.0, unit="-", ge=0.0, doc="J3 weight of the speed term (Eq. 40).")
    w32: float = quantity(
        3.0, unit="-", ge=0.0, doc="J3 weight of the lateral-acceleration term (Eq. 40).")
    w33: float = quantity(
        0.2, unit="-", ge=0.0, doc="J3 weight of the longitudinal-acceleration term (Eq. 40).")
    curvature_max: float = quantity(
        0.05, unit="1/m", gt=0.0, le=1.0,
        doc="Km: curvature bound of the lane-change path and J1's normaliser (Eq. 20, 23).")
    time_scale: float = quantity(5.0, unit="s", gt=0.0, doc="Tm: J1's time normaliser (Eq. 20).")
    length_scale: float = quantity(
        100.0, unit="m", gt=0.0, doc="Sm: J1's path-length normaliser (Eq. 20).")
    time_min: float = quantity(1.0, unit="s", gt=0.0, doc="Tmin of Eq. 23.")
    time_max: float = quantity(10.0, unit="s", gt=0.0, doc="Tmax of Eq. 23.")
    length_min: float = quantity(5.0, unit="m", gt=0.0, doc="Smin of Eq. 23.")
    length_max: float = quantity(300.0, unit="m", gt=0.0, doc="Smax of Eq. 23.")
    replan_period: float = quantity(
        0.0, unit="s", ge=0.0, le=10.0,
        doc="Closed loop: while a change is in progress, re-plan from the current reference "
            "state this often (and when the situation departs from the plan's assumptions), "
            "with the safety monitor ([monitor]) on; 0: plan once and follow (the paper). A "
            "positive period is at least simulation.step_length. A scenario file's period is "
            "the Bezier controllers' closed loop (the controllers that do not re-plan run on "
            "the scenario as they are, so one sweep compares them); given with --set or "
            "--grid for such a controller it is refused.")
    ga_population: int = quantity(
        40, unit="-", ge=4, le=10000, integer=True, doc="Genetic algorithm population size.")
    ga_generations: int = quantity(
        20, unit="-", ge=1, le=10000, integer=True,
        doc="Genetic algorithm generations (J1 stops improving after ~15 on the paper's cases).")
    ga_mutation: float = quantity(
        0.1, unit="-", ge=0.0, le=1.0,
        doc="Mutation step as a fraction of each gene's range (Gaussian).")
    ga_seed: int = quantity(
        0, unit="-", ge=0, integer=True, doc="Seed of the GA's random generator.")
    constraint_samples: int = quantity(
        33, unit="-", ge=5, le=2001, integer=True,
        doc="Points per curve at which the constraints of Eq. 23, 35 and 41 are imposed.")

    def __post_init__(self) -> None:
        validate(self)
        kd = self.danger_coefficient
        if kd != "auto":
            if isinstance(kd, bool) or not isinstance(kd, int | float) or not 0.0 <= kd <= 1.0:
                raise ParameterError(
                    "danger_coefficient", kd, "a number in [0, 1] or 'auto'")
            object.__setattr__(self, "danger_coefficient", float(kd))
        if self.v_max != ROAD_SPEED_LIMIT and not self.v_max > 0.0:
            raise ParameterError(
                "v_max", self.v_max, "-1 (the road's speed limit) or a number in (0, 70] m/s")
        pairs = (("time_min", "time_max"), ("length_min", "length_max"))
        for lo, hi in (("v_min", "v_max"), *pairs) if self.is_resolved else pairs:
            if getattr(self, lo) >= getattr(self, hi):
                raise ParameterError(
                    lo, getattr(self, lo), f"less than {hi} = {getattr(self, hi)!r}")

    @property
    def is_resolved(self) -> bool:
        """True once ``v_max`` is a speed, not :data:`ROAD_SPEED_LIMIT` (see :meth:`resolved`)."""
        return self.v_max != ROAD_SPEED_LIMIT

    def resolved(self, speed_limit_mps: float) -> PlannerConfig:
        """This configuration on a road limited to ``speed_limit_mps`` [m/s]: what plans.

        ``v_max = -1`` becomes the road's limit; an explicit ``v_max`` above the limit is
        refused (:class:`ParameterError` naming both), as is a ``v_min`` not below it. Every
        caller that plans (controllers, ``sumo-lc plan``, figures) goes through here.
        """
        if not speed_limit_mps > 0.0:
            raise ValueError(f"speed_limit_mps must be positive, got {speed_limit_mps!r}")
        if not self.is_resolved:
            if not self.v_min < speed_limit_mps:
                raise ParameterError(
                    "planner.v_min", self.v_min,
                    f"less than the road's speed limit {speed_limit_mps:g} m/s (planner.v_max "
                    "= -1 takes that limit)")
            return dataclasses.replace(self, v_max=float(speed_limit_mps))
        if self.v_max > speed_limit_mps:
            raise ParameterError(
                "planner.v_max", self.v_max,
                f"at most the road's speed limit {speed_limit_mps:g} m/s (the network's lane "
                "speed), or -1 for that limit")
        return self

    @property
    def lateral_accel_limit_mps2(self) -> float:
        """min(mu g, ay_max) of Eq. 30 [m/s^2]."""
        return min(self.friction * GRAVITY_MPS2, self.ay_max)

    @property
    def friction_accel_mps2(self) -> float:
        """mu g: radius of the friction circle of Eq. 31 [m/s^2]."""
        return self.friction * GRAVITY_MPS2

    def danger_coefficient_for(self, ego_speed_mps: float, leader_speed_mps: float) -> float:
        """kd of Eq. 14: the configured number, or the 'auto' rule that grows with v0 - vf.

        The paper only says kd in [0, 1] grows with the speed difference; our rule is
        kd = kd_max * clip((v0 - vf) / v0, 0, 1): zero when both drive equally fast, kd_max
        when the leader stands still.
        """
        if self.danger_coefficient != "auto":
            return float(self.danger_coefficient)
        closing = (ego_speed_mps - leader_speed_mps) / ego_speed_mps
        return self.danger_coefficient_max * min(max(closing, 0.0), 1.0)
