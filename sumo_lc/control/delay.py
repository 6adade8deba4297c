"""Latency compensation: the late measurement of the plant predicted forward to now.

With ``perception.latency_steps = N`` the sensors (:mod:`sumo_lc.cosim.sensors`) report the
plant state of N control periods ago. The MPC starts its prediction from the state it is
given as the state now (x0 = xi(t), Eq. 42-43), so it answers a situation N periods old:
the loop gains a dead time of N dt, and on the paper's case 1 (20 m/s) the ego sways at
about 1.3 Hz in the target lane from N = 4 (80 ms) on and never settles.

The remedy is the state predictor of dead-time control (the Smith predictor, O. J. M. Smith,
"Closer control of loops with dead time", Chem. Eng. Prog. 53(5), 1957; for predictive
control with a delayed state, Normey-Rico & Camacho, "Control of Dead-time Processes",
Springer 2007): the controller knows the latency and the commands it applied since the
measurement was taken, and replays them on its own model,

    x_hat(k) = F(... F(F(x_meas(k - N), u(k - N)), u(k - N + 1)) ..., u(k - 1)),

with F one control period of the plant model (:class:`~sumo_lc.vehicle.plant.VehiclePlant`,
Fiala tyres, lagged actuators, RK4) on the NOMINAL vehicle (``[vehicle]``, what the MPC
believes; not the ``[plant]``-changed parameters of the simulated vehicle). When the model is
the plant and the measurement exact, x_hat(k) is the true state; otherwise the model's error
over N periods and the measurement's noise remain. Before N periods have passed the sensors
report the first state, and exactly the commands applied since are replayed.

With offset-free tracking (``controller.offset_free``) the compensator owns the disturbance
observer (:class:`~sumo_lc.control.disturbance.DisturbanceObserver`) and runs it on the late
reports themselves: each report is one period after the previous one, and the command
applied between them is the oldest the compensator remembers, so the observer sees the
plant's response to the commands that caused it (no prediction in its loop). Its estimate d
then acts in the replay (a side force m d_vy and a yaw moment Iz d_r on the nominal plant),
so the prediction over the latency carries the model error the observer has learnt, and the
MPC is given that d (:meth:`DelayCompensator.disturbance`) instead of running its own
observer on predicted states. A large d_vy (saturated tyres) fades out of the replay
(:func:`replay_share`).

The disturbance is predicted over the latency as the state is: the estimate is that of the
report, N periods old, and a lane change's model error changes within those N periods (it
follows the lateral acceleration, which ramps up and changes sign within 1-2 s). The
compensator extrapolates it with its rate, the change of the estimate from one report to
the next per period,

    d(k - N + i) = d_est + i dt (d_est - d_est_previous) / dt,    i = 1 .. N,

each replayed period j (i = j + 1, from the report to now) acting with the disturbance at
its end, and the MPC is given the disturbance predicted for now (i = N). Against a
disturbance that ramps at a constant rate the first-order observer lags it by its time
constant tau_d and the latency adds N dt; the extrapolation removes the latency's share, so
the MPC sees the disturbance of tau_d ago, as it does without latency
(:func:`extrapolated`). A constant disturbance has rate 0: nothing changes.
"""

from __future__ import annotations

import collections
from collections.abc import Iterable

from sumo_lc.control.disturbance import (
    MAX_LATERAL_DISTURBANCE_MPS2,
    MAX_YAW_DISTURBANCE_RADPS2,
    DisturbanceObserver,
)
from sumo_lc.vehicle.params import VehicleParams, VehicleState
from sumo_lc.vehicle.plant import VehiclePlant


def replay(vehicle: VehicleParams, dt_s: float, state: VehicleState,
           commands: Iterable[tuple[float, float]]) -> VehicleState:
    """``state`` advanced one period of ``dt_s`` [s] per command (steering [rad],
    acceleration [m/s^2], held over its period; oldest first) on the plant model of
    ``vehicle``; ``state`` itself when there is none."""
    model: VehiclePlant | None = None
    for steering_rad, accel_mps2 in commands:
        if model is None:
            model = VehiclePlant(vehicle, state, dt_s=dt_s)
        model.step(steering_rad, accel_mps2)
    return state if model is None else model.state


REPLAY_FADE_MPS2 = (2.0, 3.0)
"""|d_vy| [m/s^2] from which the replay's lateral disturbance fades out, and at which it is
gone (:func:`replay_share`)."""


def replay_share(d_vy_mps2: float) -> float:
    """Share of the observer's lateral disturbance ``d_vy_mps2`` the replay applies: 1 up
    to :data:`REPLAY_FADE_MPS2` [0], 0 from [1], linear between.

    A lateral acceleration of 2-3 m/s^2 that the nominal vehicle does not explain means the
    plant's tyres transmit far less than the model's: they are saturated (a road more
    slippery than the model believes). A saturated plant barely answers a change of
    steering, the nominal model with a constant side force answers it with the nominal
    cornering stiffness, and replaying that over the latency destabilises the loop
    (measured: case3_gap25 on the worst plant of the robustness sweep, mu 0.3, 5 periods of
    latency, leaves the road with the whole d_vy replayed; completes with the fade). The yaw
    disturbance is replayed whole."""
    lo, hi = REPLAY_FADE_MPS2
    return min(max((hi - abs(d_vy_mps2)) / (hi - lo), 0.0), 1.0)


def extrapolated(estimate: tuple[float, float], previous: tuple[float, float],
                 periods: int) -> tuple[float, float]:
    """The disturbance (d_vy [m/s^2], d_r [rad/s^2]) ``periods`` control periods after the
    observer's ``estimate``, extrapolated with the change from its ``previous`` estimate (one
    period before) and kept within the observer's bounds
    (:data:`~sumo_lc.control.disturbance.MAX_LATERAL_DISTURBANCE_MPS2`,
    :data:`~sumo_lc.control.disturbance.MAX_YAW_DISTURBANCE_RADPS2`)."""
    bounds = (MAX_LATERAL_DISTURBANCE_MPS2, MAX_YAW_DISTURBANCE_RADPS2)
    out = (min(max(d + periods * (d - d_prev), -b), b)
           for d, d_prev, b in zip(estimate, previous, bounds, strict=True))
    d_vy, d_r = out
    return d_vy, d_r


class DelayCompensator:
    """The MPC's latency compensation for one run: remembers the last ``steps`` commands and
    predicts a measurement ``steps`` periods old forward to now (:func:`replay`).

    Call :meth:`predict` with each period's measurement before the MPC step and
    :meth:`record` with the command applied after it; :meth:`reset` starts a new run.
    """

    def __init__(self, vehicle: VehicleParams, dt_s: float, steps: int,
                 observer: DisturbanceObserver | None = None) -> None:
        """``vehicle``: the nominal vehicle (the MPC's model); ``dt_s``: the control period
        [s]; ``steps``: the sensors' latency in periods (0: :meth:`predict` is the
        identity); ``observer``: the disturbance observer run on the reports (offset-free
        tracking; its vehicle and period must be these)."""
        if dt_s <= 0.0 or steps < 0:
            raise ValueError("dt_s must be > 0 and steps >= 0")
        if observer is not None and (observer.vehicle != vehicle or observer.dt_s != dt_s):
            raise ValueError("the observer must predict with this vehicle and period")
        self.vehicle = vehicle
        self.dt_s = float(dt_s)
        self.steps = int(steps)
        self.observer = observer
        # the last ``steps`` commands are replayed; the one before them is the command
        # applied between the previous report and this one (the observer's)
        self._commands: collections.deque[tuple[float, float]] = collections.deque(
            maxlen=self.steps + 1)
        self._disturbance_now = (0.0, 0.0)

    @property
    def latency_s(self) -> float:
        """The delay compensated [s]."""
        return self.steps * self.dt_s

    @property
    def disturbance(self) -> tuple[float, float] | None:
        """The disturbance (d_vy [m/s^2], d_r [rad/s^2]) predicted for now: the observer's
        estimate on the last report extrapolated over the latency (:func:`extrapolated`);
        None without an observer."""
        return None if self.observer is None else self._disturbance_now

    def reset(self) -> None:
        """Forget the commands and the observer's estimate (a new run: its first
        measurement is the state now)."""
        self._commands.clear()
        self._disturbance_now = (0.0, 0.0)
        if self.observer is not None:
            self.observer.reset()

    def record(self, steering_rad: float, accel_mps2: float) -> None:
        """The command applied from now to the next period (as given to the plant)."""
        self._commands.append((float(steering_rad), float(accel_mps2)))

    def predict(self, measured: VehicleState) -> VehicleState:
        """The state now, from the state the sensors report (``steps`` periods old, or as
        old as the run when it is younger): the recorded commands replayed on it, with the
        observer's disturbance when there is one (which first learns from ``measured``:
        call once per period, each report one period after the previous, the run's first
        reports, repeated while it is younger than the latency, excepted), extrapolated to
        each replayed period's end (:func:`extrapolated`; its lateral part by
        :func:`replay_share`)."""
        commands = list(self._commands)
        replayed = commands[1:] if len(commands) > self.steps else commands  # the last steps
        observer = self.observer
        if observer is None:
            return replay(self.vehicle, self.dt_s, measured, replayed)
        applied = commands[0] if len(commands) > self.steps else None
        previous = observer.estimate
        observer.update(measured, applied)
        estimate = observer.estimate
        state = measured
        self._disturbance_now = estimate
        for i, command in enumerate(replayed, start=1):
            d_vy, d_r = self._disturbance_now = extrapolated(estimate, previous, i)
            state = observer.predict(state, (command,), (replay_share(d_vy) * d_vy, d_r))
        return state
