"""The MPC's settings: the ``[controller]`` table of a scenario (no solver imported here)."""

from __future__ import annotations

import dataclasses

from sumo_lc.config.fields import choice, flag, quantity, validate
from sumo_lc.errors import ParameterError

MIN_PREDICTION_HORIZON = 4
"""Smallest prediction horizon Np [steps] the controller works with. Measured in SUMO
(``sumo-lc run``, Nc = 1): Np = 1 and 2 lose the ego ("left the simulation"), Np = 3 completes
case 1 only after a 16 s oscillating lane change (1.1 m lateral error, |a_y| 7.6 m/s^2);
Np = 4 tracks case 1, case 2 and case 3 (D = 25 m) within 0.2 m."""
MAX_PREDICTION_HORIZON = 50
"""Largest prediction horizon Np [steps]. The cold build (``benchmarks/bench_mpc_build.py``,
no solver cache) grows with Np x Nc: 1.1 s at the paper's Np 20 x Nc 5, 8 s and 300 MB at
Np 50 x Nc 10 (the largest allowed) on a 2-core machine; Np 80 x Nc 20 took 42 s and 1.1 GB,
and Np 200 x Nc 50 did not finish in 4 minutes at 11 GB."""
MAX_CONTROL_HORIZON = 10
"""Largest control horizon Nc [steps] (see :data:`MAX_PREDICTION_HORIZON`)."""


@dataclasses.dataclass(frozen=True)
class MpcConfig:
    """MPC settings: the ``[controller]`` table of a scenario file.

    Horizons and period are the paper's (Np = 20, Nc = 5, 0.02 s, Sec. 4). Weights are in the
    inverse squared unit of the error they weigh (per prediction step); bounds are the
    controller's, inside the actuator limits of :class:`~sumo_lc.vehicle.plant.VehicleParams`.
    """

    sample_time: float = quantity(
        0.02, unit="s", gt=0.0, le=0.5, doc="Control period and prediction step (paper: 0.02)."
    )
    prediction_horizon: int = quantity(
        20, unit="-", ge=MIN_PREDICTION_HORIZON, le=MAX_PREDICTION_HORIZON, integer=True,
        doc="Prediction horizon Np [steps]. Below 4 the tracking oscillates or the ego leaves "
        "the road; the build time grows with Np x Nc (5-8 s at 50 x 10, quiet or loaded "
        "machine).",
    )
    control_horizon: int = quantity(
        5, unit="-", ge=1, le=MAX_CONTROL_HORIZON, integer=True,
        doc="Control horizon Nc [steps] (<= Np). The build time grows with Np x Nc (5-8 s at "
        "50 x 10).",
    )
    weight_lateral: float = quantity(
        100.0, unit="1/m^2", ge=0.0, doc="Weight of the cross-track error e_lat."
    )
    weight_longitudinal: float = quantity(
        5.0, unit="1/m^2", ge=0.0, doc="Weight of the along-track error e_lon (timing)."
    )
    weight_heading: float = quantity(
        5000.0,
        unit="1/rad^2",
        ge=0.0,
        doc="Weight of the course-angle error e_head at heading_weight_speed; it scales with "
        "(v_ref / heading_weight_speed)^2, i.e. weighs the lateral-velocity error v_ref e_head.",
    )
    heading_weight_speed: float = quantity(
        20.0, unit="m/s", gt=0.0, doc="Reference speed at which weight_heading applies as is."
    )
    weight_speed: float = quantity(
        50.0, unit="s^2/m^2", ge=0.0, doc="Weight of the speed error e_v."
    )
    weight_steering_increment: float = quantity(
        1.0e3, unit="1/rad^2", gt=0.0, doc="Weight of a steering-command increment (R)."
    )
    weight_accel_increment: float = quantity(
        10.0, unit="s^4/m^2", gt=0.0, doc="Weight of an acceleration-command increment (R)."
    )
    slack_weight: float = quantity(
        1.0e7, unit="1/rad^2", gt=0.0, doc="Weight rho of the squared slack eps (Eq. 43)."
    )
    max_steering_angle: float = quantity(
        0.5, unit="rad", gt=0.0, doc="Bound on the road-wheel steering command."
    )
    max_steering_rate: float = quantity(
        0.5, unit="rad/s", gt=0.0, doc="Bound on the steering-command rate (increment / dt)."
    )
    min_accel: float = quantity(
        -6.0, unit="m/s^2", lt=0.0, doc="Lower bound on the acceleration command."
    )
    max_accel: float = quantity(
        2.5, unit="m/s^2", gt=0.0, doc="Upper bound on the acceleration command."
    )
    max_jerk: float = quantity(
        10.0, unit="m/s^3", gt=0.0, doc="Bound on the acceleration-command rate."
    )
    max_slip_angle: float = quantity(
        0.04, unit="rad", gt=0.0, doc="Soft bound on the model's tyre slip angles."
    )
    min_model_speed: float = quantity(
        3.0,
        unit="m/s",
        gt=0.0,
        doc="Floor on vx in the model's slip angles and sideslip; keeps the RK4 step of the "
        "stiff low-speed tyre dynamics stable (eigenvalue x dt > -1.6 at 3 m/s).",
    )
    safe_stop_decel: float = quantity(
        3.0, unit="m/s^2", gt=0.0,
        doc="Deceleration the follow-curvature fallback ramps to (no QP solution left)."
    )
    model_actuator_lag: bool = flag(
        True, doc="Include the actuators' first-order lags in the internal model."
    )
    offset_free: bool = flag(
        True,
        doc="Offset-free tracking: the internal model carries a lateral and a yaw "
        "disturbance acceleration that an observer estimates from the measured vy and yaw "
        "rate (sumo_lc.control.disturbance); false: the plain model (a model error is not "
        "learnt).",
    )
    disturbance_time_constant: float = quantity(
        0.1, unit="s", ge=0.02, le=5.0,
        doc="Time constant of the disturbance observer (offset_free): shorter follows a "
        "lane change's changing model error more closely, longer averages more noise; at "
        "least one sample_time.",
    )
    friction_source: str = choice(
        "model",
        ("model", "road"),
        doc="The friction the MPC's braking, driving and slip limits follow: 'model' the "
        "[vehicle] friction (what the MPC believes), 'road' the plant's plant.friction (the "
        "study says the controller knows the road; refused when plant.friction is nominal).",
    )
    qp_solver: str = choice(
        "daqp",
        ("daqp", "qpoases", "qrqp", "osqp"),
        doc="casadi.conic QP solver plugin (daqp: as fast as qpOASES, prints no banner).",
    )
    common_subexpressions: bool = flag(
        True,
        doc="Let CasADi eliminate common subexpressions in the QP data (~98k -> ~60k SX "
        "instructions: 0.29 -> 0.17 ms a step) at ~0.6 s more build time, paid once per "
        "process: the controller is built once and reused (ControllerCache).",
    )
    # compare=False: the MPC does not read it (it acts on the state it is given), so settings
    # that differ only here are one controller (ControllerCache keys on MpcConfig; the solver
    # cache leaves it out: mpc.NOT_QP_FIELDS)
    latency_compensation: bool = dataclasses.field(default=True, compare=False, metadata=flag(
        True,
        doc="Predict the sensors' late plant state (perception.latency_steps periods old) "
        "forward to now before the MPC acts on it: the commands applied since, replayed on "
        "the nominal vehicle model (a Smith predictor). false with latency_steps = 0 (no "
        "effect) is refused.",
    ).metadata)

    state_filter: bool = dataclasses.field(default=True, compare=False, metadata=flag(
        True,
        doc="With [perception] noise, the MPC acts on a Kalman filter's estimate of the "
        "ego's state (sumo_lc.control.estimation), not on the noisy measurement; latency "
        "compensation predicts that estimate forward. false with no noise (no effect) is "
        "refused.",
    ).metadata)

    def __post_init__(self) -> None:
        validate(self)
        if self.disturbance_time_constant < self.sample_time:
            raise ParameterError("disturbance_time_constant", self.disturbance_time_constant,
                                 f"at least sample_time = {self.sample_time:g} s")
        if self.control_horizon > self.prediction_horizon:
            raise ParameterError(
                "control_horizon", self.control_horizon, "at most prediction_horizon"
            )

    @property
    def max_steering_increment_rad(self) -> float:
        """Largest steering-command change per period [rad]."""
        return self.max_steering_rate * self.sample_time

    @property
    def max_accel_increment_mps2(self) -> float:
        """Largest acceleration-command change per period [m/s^2]."""
        return self.max_jerk * self.sample_time
