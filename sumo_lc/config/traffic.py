"""Background traffic settings: the ``[traffic]`` table of a scenario."""

from __future__ import annotations

import dataclasses

from sumo_lc.config.fields import choice, flag, quantity, validate
from sumo_lc.errors import ParameterError


@dataclasses.dataclass(frozen=True)
class TrafficConfig:
    """Background traffic on the two-lane road. The paper's setting is no traffic (flows 0)."""

    flow_lane0_vph: float = quantity(
        0.0, unit="veh/h", ge=0.0, le=4000.0,
        doc="background flow entering SUMO lane 0 (the rightmost; the ego's by default) at "
            "the road start; 0 = none")
    flow_lane1_vph: float = quantity(
        0.0, unit="veh/h", ge=0.0, le=4000.0,
        doc="background flow entering SUMO lane 1 (the target lane by default) at the road "
            "start; 0 = none")
    flow_lane2_vph: float = quantity(
        0.0, unit="veh/h", ge=0.0, le=4000.0,
        doc="background flow entering SUMO lane 2 at the road start (roads of three or more "
            "lanes); 0 = none")
    arrivals: str = choice(
        "poisson", ("poisson", "regular"),
        doc="departure process: 'poisson' = exponential headways (period=\"exp(rate)\"), "
            "'regular' = evenly spaced (vehsPerHour)")
    speed_basis: str = choice(
        "limit_factor", ("limit_factor", "mps"),
        doc="how speed_mean/std/min/max are given: as a factor of the speed limit or in m/s")
    speed_mean: float = quantity(
        1.0, unit="- or m/s", gt=0.0, doc="mean desired speed of background vehicles")
    speed_std: float = quantity(
        0.1, unit="- or m/s", ge=0.0, doc="standard deviation of the desired speed")
    speed_min: float = quantity(
        0.2, unit="- or m/s", ge=0.0, doc="lower cut of the desired-speed distribution")
    speed_max: float = quantity(
        2.0, unit="- or m/s", gt=0.0, doc="upper cut of the desired-speed distribution")
    sigma: float = quantity(
        0.5, unit="-", ge=0.0, le=1.0, doc="Krauss driver imperfection of background vehicles")
    length_m: float = quantity(4.5, unit="m", gt=0.0, le=20.0, doc="background vehicle length")
    width_m: float = quantity(1.8, unit="m", gt=0.0, le=3.5, doc="background vehicle width")
    accel_mps2: float = quantity(
        2.6, unit="m/s^2", gt=0.0, le=10.0, doc="background maximum acceleration")
    decel_mps2: float = quantity(
        4.5, unit="m/s^2", gt=0.0, le=10.0, doc="background comfortable deceleration")
    tau_s: float = quantity(1.0, unit="s", gt=0.0, le=5.0, doc="desired time headway (tau)")
    action_step_s: float = quantity(
        0.1, unit="s", ge=0.0, le=2.0,
        doc="how often background drivers decide (SUMO actionStepLength; a multiple of the "
            "step length, 0 = every step); 0.1 s is within human reaction times and makes "
            "dense traffic several times cheaper to simulate")
    min_gap_m: float = quantity(2.5, unit="m", ge=0.0, le=20.0, doc="standstill gap (minGap)")
    lane_changes: bool = flag(
        False, doc="let background vehicles change lanes (SUMO's keep-right and speed-gain "
                   "motives); false keeps each flow in the lane it entered, so a target-lane "
                   "stream stays in the target lane")
    overtake_right: bool = flag(
        False, doc="let background vehicles pass slower vehicles on their left (SUMO's "
                   "lcOvertakeRight = 1, as where keeping right is not the rule); false (SUMO's "
                   "default): a car never passes one in the lane to its left, it slows down "
                   "beside or behind it")
    prefill: bool = flag(
        True, doc="place background vehicles along the whole road when ego and leader enter "
                  "(spacings drawn for the flow's density and speed, seeded), so no warm-up "
                  "is needed; false: vehicles only enter at the road start")
    first_depart_s: float = quantity(
        0.0, unit="s", ge=0.0, doc="simulation time of the first background departure")
    end_s: float = quantity(
        3600.0, unit="s", gt=0.0, doc="simulation time after which no background vehicle departs")

    def __post_init__(self) -> None:
        validate(self)
        if not self.speed_min <= self.speed_mean <= self.speed_max:
            raise ParameterError(
                "speed_mean", self.speed_mean,
                f"between speed_min ({self.speed_min:g}) and speed_max ({self.speed_max:g})")
        if self.end_s <= self.first_depart_s:
            raise ParameterError(
                "end_s", self.end_s, f"after first_depart_s ({self.first_depart_s:g} s)")

    @property
    def flows_vph(self) -> tuple[float, float, float]:
        """The background flows by SUMO lane index (lanes 0, 1, 2) [veh/h]."""
        return (self.flow_lane0_vph, self.flow_lane1_vph, self.flow_lane2_vph)

    def mean_speed_mps(self, speed_limit_mps: float) -> float:
        """Mean desired speed of background vehicles [m/s]."""
        return self.speed_mean * (speed_limit_mps if self.speed_basis == "limit_factor" else 1.0)

    @property
    def random_elements(self) -> tuple[str, ...]:
        """What the seed draws in this traffic (empty: every seed gives the same run)."""
        if not any(f > 0 for f in self.flows_vph):
            return ()
        found = []
        if self.arrivals == "poisson":
            found.append("Poisson departures")
        if self.speed_std > 0 and self.speed_max > self.speed_min:
            found.append("desired speeds")
        if self.sigma > 0:
            found.append("driver imperfection (sigma)")
        if self.prefill:
            found.append("prefilled positions")
        if self.lane_changes:
            found.append("background lane changes")
        return tuple(found)
