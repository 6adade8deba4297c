"""Closed-loop tracking without SUMO: the MPC drives the plant along a reference Trajectory.

:func:`advance` is one control period (controller step, then plant step) and is what the SUMO
co-simulation calls each step; :func:`track` loops it over a whole reference and returns a
:class:`TrackingResult` (a time series and its KPIs). The loop is deterministic: the same
inputs give the same numbers (only the measured solve times differ between runs).
"""

from __future__ import annotations

import dataclasses
import math
import time

import pandas as pd

from sumo_lc.control.config import MpcConfig
from sumo_lc.control.mpc import ControlOutput, MpcController
from sumo_lc.geometry.frames import wrap_angle
from sumo_lc.kpi.tracking import TrackingKpis, compute_kpis
from sumo_lc.planning.trajectory import Trajectory
from sumo_lc.vehicle.params import VehicleParams, VehicleState
from sumo_lc.vehicle.plant import VehiclePlant

TIMESERIES_COLUMNS = (
    "time",
    "ego_x",
    "ego_y",
    "ego_heading",
    "ego_speed",
    "ego_vx",
    "ego_vy",
    "ego_yaw_rate",
    "ego_ax",
    "ego_ay",
    "ego_steering",
    "ego_accel",
    "ref_x",
    "ref_y",
    "ref_heading",
    "ref_speed",
    "ref_ax",
    "ref_ay",
    "lateral_error",
    "longitudinal_error",
    "heading_error",
    "speed_error",
    "steering",
    "accel_cmd",
    "solve_time_s",
    "status",
    "qp_status",
    "fallback",
)
"""Columns of :attr:`TrackingResult.timeseries` (SI units: s, m, rad, m/s, m/s^2, rad/s).

``ego_heading`` is the yaw angle; ``ego_ax`` / ``ego_ay`` the body-frame CoM accelerations;
``ego_steering`` / ``ego_accel`` the actual road-wheel angle and actuator acceleration;
``steering`` / ``accel_cmd`` the MPC commands applied from that row's time on. Errors are ego
minus reference: ``lateral_error`` the cross-track offset from the reference point's tangent
(positive to its left), ``longitudinal_error`` the along-track offset (positive ahead).
``status`` is how the command was obtained (:class:`~sumo_lc.control.mpc.SolveStatus`),
``qp_status`` what that step's QP returned (:class:`~sumo_lc.control.mpc.QpStatus`)."""


@dataclasses.dataclass
class LoopTimings:
    """Wall time [s] a closed loop spent in each of its parts (accumulated over steps)."""

    sumo_s: float = 0.0
    perception_s: float = 0.0
    decision_s: float = 0.0
    mpc_s: float = 0.0
    plant_s: float = 0.0
    logging_s: float = 0.0
    steps: int = 0

    def per_step_ms(self) -> dict[str, float]:
        """Mean milliseconds per step of each part."""
        n = max(self.steps, 1)
        return {f.name.removesuffix("_s"): 1e3 * getattr(self, f.name) / n
                for f in dataclasses.fields(self) if f.name.endswith("_s")}


@dataclasses.dataclass(frozen=True)
class TrackingSample:
    """One control period: the measured state at ``time_s``, the reference there and the
    command applied from ``time_s`` to ``time_s + dt``."""

    time_s: float
    state: VehicleState
    ax_mps2: float
    ay_mps2: float
    reference: Trajectory
    """The reference at ``time_s`` (one sample)."""
    command: ControlOutput
    next_state: VehicleState
    """The plant state one period later."""

    def errors(self) -> tuple[float, float]:
        """(cross-track, along-track) error of the state w.r.t. the reference point [m]."""
        return reference_errors(self.state, self.reference)

    def to_row(self) -> dict[str, float | str | bool]:
        """The sample as one row of :data:`TIMESERIES_COLUMNS`."""
        s, r, c = self.state, self.reference, self.command
        lat, lon = self.errors()
        ref_heading = float(r.heading_rad[0])
        return {
            "time": self.time_s,
            "ego_x": s.x_m,
            "ego_y": s.y_m,
            "ego_heading": s.yaw_rad,
            "ego_speed": s.speed_mps,
            "ego_vx": s.vx_mps,
            "ego_vy": s.vy_mps,
            "ego_yaw_rate": s.yaw_rate_radps,
            "ego_ax": self.ax_mps2,
            "ego_ay": self.ay_mps2,
            "ego_steering": s.steering_rad,
            "ego_accel": s.accel_mps2,
            "ref_x": float(r.x_m[0]),
            "ref_y": float(r.y_m[0]),
            "ref_heading": ref_heading,
            "ref_speed": float(r.speed_mps[0]),
            "ref_ax": float(r.ax_mps2[0]),
            "ref_ay": float(r.ay_mps2[0]),
            "lateral_error": lat,
            "longitudinal_error": lon,
            "heading_error": float(wrap_angle(s.course_rad - ref_heading)),
            "speed_error": s.speed_mps - float(r.speed_mps[0]),
            "steering": c.steering_rad,
            "accel_cmd": c.accel_mps2,
            "solve_time_s": c.solve_time_s,
            "status": c.status.value,
            "qp_status": c.qp_status.value,
            "fallback": c.fallback,
        }


@dataclasses.dataclass(frozen=True, eq=False)
class TrackingResult:
    """A closed-loop run: the per-period ``timeseries`` (:data:`TIMESERIES_COLUMNS`) and its
    ``kpis``."""

    timeseries: pd.DataFrame
    kpis: TrackingKpis


def reference_errors(state: VehicleState, reference_point: Trajectory) -> tuple[float, float]:
    """(cross-track, along-track) offset of the CoM from the first sample of
    ``reference_point``, in that sample's tangent frame [m]."""
    dx = state.x_m - float(reference_point.x_m[0])
    dy = state.y_m - float(reference_point.y_m[0])
    psi = float(reference_point.heading_rad[0])
    c, s = math.cos(psi), math.sin(psi)
    return -dx * s + dy * c, dx * c + dy * s


def initial_state_on(reference: Trajectory, time_s: float | None = None) -> VehicleState:
    """A state exactly on the reference at ``time_s`` (default: its start), in steady motion:
    speed and heading of the reference, yaw rate = curvature x speed, no sideslip."""
    t = float(reference.time_s[0]) if time_s is None else time_s
    r = reference.at(t)
    v = float(r.speed_mps[0])
    return VehicleState(
        vy_mps=0.0,
        vx_mps=v,
        yaw_rad=float(r.heading_rad[0]),
        yaw_rate_radps=float(r.curvature_1pm[0]) * v,
        y_m=float(r.y_m[0]),
        x_m=float(r.x_m[0]),
    )


def advance(
    plant: VehiclePlant, controller: MpcController, reference: Trajectory, time_s: float,
    timings: LoopTimings | None = None, measured: VehicleState | None = None,
    disturbance: tuple[float, float] | None = None,
) -> TrackingSample:
    """One control period from ``time_s``: MPC step on the plant's state, then plant step.

    ``timings``, if given, accumulates the wall time spent in the controller and the plant.
    ``measured``, if given, is the state the MPC acts on instead of the plant's (what noisy or
    late sensors report, :mod:`sumo_lc.cosim.sensors`); the sample keeps the true state.
    ``disturbance``, if given, is the offset-free MPC's disturbance estimated outside it
    (:meth:`MpcController.step`).
    """
    state = plant.state
    ax, ay = plant.body_accelerations()
    t0 = time.perf_counter()
    command = controller.step(state if measured is None else measured, reference, time_s,
                              disturbance=disturbance)
    t1 = time.perf_counter()
    next_state = plant.step(command.steering_rad, command.accel_mps2)
    if timings is not None:
        timings.mpc_s += t1 - t0
        timings.plant_s += time.perf_counter() - t1
    return TrackingSample(
        time_s=time_s,
        state=state,
        ax_mps2=ax,
        ay_mps2=ay,
        reference=reference.at(time_s),
        command=command,
        next_state=next_state,
    )


def track(
    reference: Trajectory,
    vehicle: VehicleParams,
    controller: MpcConfig,
    initial_state: VehicleState | None = None,
    duration_s: float | None = None,
    *,
    start_time_s: float | None = None,
    mpc: MpcController | None = None,
    plant_substeps: int = 4,
    plant: VehicleParams | None = None,
    abs_brakes: bool = True,
) -> TrackingResult:
    """Drive the plant along ``reference`` with the MPC; return the time series and KPIs.

    Args:
        reference: the trajectory to track (the plant's frame); extrapolated straight past
            its end (:meth:`Trajectory.at`).
        vehicle: the MPC's internal model parameters (the nominal vehicle).
        controller: MPC settings; ``controller.sample_time`` is the loop period.
        initial_state: default :func:`initial_state_on` the reference at the start time.
        duration_s: simulated time [s], default the reference's remaining duration.
        start_time_s: reference time of the first step, default the reference's first time.
        mpc: an already built controller for these ``vehicle`` / ``controller`` settings,
            reused (and reset) to skip the build; default a new one.
        plant_substeps: RK4 sub-steps of the plant per control period.
        plant: the plant's parameters, default ``vehicle``; others make the model wrong on
            purpose (:func:`sumo_lc.vehicle.mismatch.plant_params`).
        abs_brakes: the plant's brakes have ABS (:class:`~sumo_lc.vehicle.plant.VehiclePlant`).
    """
    t0 = float(reference.time_s[0]) if start_time_s is None else float(start_time_s)
    state = initial_state_on(reference, t0) if initial_state is None else initial_state
    if duration_s is None:
        duration_s = float(reference.time_s[-1]) - t0
    dt = controller.sample_time
    n_steps = max(1, round(duration_s / dt))
    if mpc is None:
        mpc = MpcController(controller, vehicle)
    elif mpc.config != controller or mpc.vehicle_params != vehicle:
        raise ValueError("mpc was built for other settings than controller / vehicle")
    mpc.reset()
    vehicle_plant = VehiclePlant(vehicle if plant is None else plant, state, dt_s=dt,
                                 substeps=plant_substeps, abs_brakes=abs_brakes)
    rows = [advance(vehicle_plant, mpc, reference, t0 + k * dt).to_row()
            for k in range(n_steps)]
    frame = pd.DataFrame(rows, columns=list(TIMESERIES_COLUMNS))
    return TrackingResult(timeseries=frame, kpis=compute_kpis(frame, controller))
