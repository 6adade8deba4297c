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
over N periods and the measurement's noise remain (the prediction is open loop: no
correction of past prediction errors). Before N periods have passed the sensors report the
first state, and exactly the commands applied since are replayed.
"""

from __future__ import annotations

import collections
from collections.abc import Iterable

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


class DelayCompensator:
    """The MPC's latency compensation for one run: remembers the last ``steps`` commands and
    predicts a measurement ``steps`` periods old forward to now (:func:`replay`).

    Call :meth:`predict` with each period's measurement before the MPC step and
    :meth:`record` with the command applied after it; :meth:`reset` starts a new run.
    """

    def __init__(self, vehicle: VehicleParams, dt_s: float, steps: int) -> None:
        """``vehicle``: the nominal vehicle (the MPC's model); ``dt_s``: the control period
        [s]; ``steps``: the sensors' latency in periods (0: :meth:`predict` is the
        identity)."""
        if dt_s <= 0.0 or steps < 0:
            raise ValueError("dt_s must be > 0 and steps >= 0")
        self.vehicle = vehicle
        self.dt_s = float(dt_s)
        self.steps = int(steps)
        self._commands: collections.deque[tuple[float, float]] = collections.deque(
            maxlen=self.steps)

    @property
    def latency_s(self) -> float:
        """The delay compensated [s]."""
        return self.steps * self.dt_s

    def reset(self) -> None:
        """Forget the commands (a new run: its first measurement is the state now)."""
        self._commands.clear()

    def record(self, steering_rad: float, accel_mps2: float) -> None:
        """The command applied from now to the next period (as given to the plant)."""
        self._commands.append((float(steering_rad), float(accel_mps2)))

    def predict(self, measured: VehicleState) -> VehicleState:
        """The state now, from the state the sensors report (``steps`` periods old, or as
        old as the run when it is younger): the recorded commands replayed on it."""
        return replay(self.vehicle, self.dt_s, measured, self._commands)
