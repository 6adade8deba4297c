"""Benchmark: MPC construction and solve time per step in closed loop, the plant step, baselines.

Run: ``python benchmarks/bench_mpc.py`` (about 60 s, a quarter of it compiling the QP data to
C once in a temporary cache folder, so that the cold rows are cold). Writes a markdown table to
``docs/results/mpc.md`` (:func:`doc_table.write_table`):

* controller construction: built in the process (``cache=False``, today's path), and from a
  cold and a warm disk cache (:mod:`sumo_lc.control.solver_cache`) for the serialized CasADi
  function and for the QP data compiled to C; warm loads are timed in fresh processes;
* the levers of the step, cumulatively, on closed-loop lane changes at 20 and 10 m/s
  (quintic 3.5 m lane changes, variable speed), QP function call (``solve_time_s``) and the
  whole step: a plain step (CasADi call with argument conversion, ``Trajectory.at``
  window, numpy checks, SX virtual machine), then + QP data compiled to C, + FunctionBuffer
  call, + ``Trajectory.columns_at`` window into preallocated buffers, + scalar checks, and the
  shipped ``MpcController.step``; all of them give the same commands (checked); and the
  shipped step plus reading CasADi's solver statistics (``FunctionBuffer.stats()``) each step,
  which the step does not do (it judges the QP by the KKT residuals the QP function returns);
* the same QP with the other casadi.conic plugins (qpOASES, qrqp, OSQP; SX QP data);
* the plant's RK4 step;
* baselines measured in the same run on the states of the 20 m/s loop: the same nonlinear
  MPC problem solved to convergence by IPOPT and by sqpmethod (warm-started, built once), and
  rebuilding the controller every step (a few steps).
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import subprocess
import sys
import tempfile
import textwrap
import time
from collections.abc import Callable
from pathlib import Path

import casadi as ca
import numpy as np
from doc_table import options_note, write_table

from sumo_lc.control.config import MpcConfig
from sumo_lc.control.mpc import (
    ControlOutput,
    MpcController,
    QpStatus,
    SolveStatus,
    steady_state_steering_rad,
    symbolic_problem,
)
from sumo_lc.control.solver_cache import SolverCache
from sumo_lc.control.tracking import initial_state_on
from sumo_lc.planning.quintic import quintic_lane_change
from sumo_lc.planning.trajectory import Trajectory
from sumo_lc.vehicle.params import VehicleParams, VehicleState
from sumo_lc.vehicle.plant import VehiclePlant


def lane_change(speed: float, duration: float, dip: float = -2.0) -> Trajectory:
    """Quintic 3.5 m lane change with a sin^2 speed dip."""
    return quintic_lane_change(speed, duration, speed_change_mps=dip, dt_s=0.01, tail_s=1.0)


@dataclasses.dataclass(frozen=True)
class Row:
    method: str
    case: str
    times_s: np.ndarray

    def cells(self) -> list[str]:
        ms = 1e3 * self.times_s
        return [self.method, self.case, f"{np.median(ms):.3f}", f"{np.percentile(ms, 99):.3f}",
                f"{ms.max():.3f}", str(ms.size)]


@dataclasses.dataclass(frozen=True)
class LoopLog:
    solve: np.ndarray
    step: np.ndarray
    plant: np.ndarray
    states: list[VehicleState]
    u_prevs: list[np.ndarray]
    times: list[float]
    commands: list[tuple[float, float, SolveStatus]]


Stepper = Callable[[VehicleState, Trajectory, float], ControlOutput]


def closed_loop(
    cfg: MpcConfig, veh: VehicleParams, ref: Trajectory, ctrl: MpcController | Stepper
) -> LoopLog:
    if isinstance(ctrl, MpcController):
        ctrl.reset()
        step_fn: Stepper = ctrl.step
    else:
        step_fn = ctrl
    plant = VehiclePlant(veh, initial_state_on(ref), dt_s=cfg.sample_time)
    solve, step, plant_t, states, u_prevs, times = [], [], [], [], [], []
    commands: list[tuple[float, float, SolveStatus]] = []
    u_prev = np.zeros(2)
    n = round(ref.duration_s / cfg.sample_time)
    for k in range(n):
        t = k * cfg.sample_time
        state = plant.state
        states.append(state)
        u_prevs.append(u_prev)
        times.append(t)
        t0 = time.perf_counter()
        out = step_fn(state, ref, t)
        step.append(time.perf_counter() - t0)
        solve.append(out.solve_time_s)
        t0 = time.perf_counter()
        plant.step(out.steering_rad, out.accel_mps2)
        plant_t.append(time.perf_counter() - t0)
        u_prev = np.array([out.steering_rad, out.accel_mps2])
        commands.append((out.steering_rad, out.accel_mps2, out.status))
    return LoopLog(np.array(solve), np.array(step), np.array(plant_t), states, u_prevs, times,
                   commands)


def nlp_baseline(
    cfg: MpcConfig, veh: VehicleParams, ref: Trajectory, log: LoopLog, solver: str, n: int
) -> np.ndarray:
    """Solve the full nonlinear MPC problem at the logged states; return the solve times."""
    pb = symbolic_problem(cfg, veh)
    nc = cfg.control_horizon
    eps = ca.SX.sym("eps")
    w = ca.DM(pb.increment_weights)
    f = ca.sumsqr(pb.residuals) + ca.dot(pb.du, w * pb.du) + cfg.slack_weight * eps**2
    g = ca.vertcat(pb.inputs, pb.slips - eps, pb.slips + eps)
    p = ca.vertcat(pb.x0, pb.u_prev, ca.vec(pb.ref))
    nlp = {"x": ca.vertcat(pb.du, eps), "p": p, "f": f, "g": g}
    if solver == "ipopt":
        opts = {
            "print_time": False,
            "ipopt": {"print_level": 0, "sb": "yes", "warm_start_init_point": "yes"},
        }
    else:
        opts = {
            "print_time": False,
            "print_header": False,
            "print_iteration": False,
            "print_status": False,
            "qpsol": "qpoases",
            "qpsol_options": {"printLevel": "none", "error_on_fail": False},
            "hessian_approximation": "exact",
            "max_iter": 20,
        }
    solver_fn = ca.nlpsol("baseline", solver, nlp, opts)
    ns = pb.slips.numel()
    u_lo = np.tile([-cfg.max_steering_angle, cfg.min_accel], nc)
    u_hi = np.tile([cfg.max_steering_angle, cfg.max_accel], nc)
    du_hi = np.tile([cfg.max_steering_increment_rad, cfg.max_accel_increment_mps2], nc)
    lbg = np.concatenate([u_lo, np.full(ns, -np.inf), np.full(ns, -cfg.max_slip_angle)])
    ubg = np.concatenate([u_hi, np.full(ns, cfg.max_slip_angle), np.full(ns, np.inf)])
    lbx = np.concatenate([-du_hi, [0.0]])
    ubx = np.concatenate([du_hi, [np.inf]])
    ahead = cfg.sample_time * np.arange(1, cfg.prediction_horizon + 1)
    z = np.zeros(2 * nc + 1)
    out = []
    for k in range(min(n, len(log.states))):
        state, t = log.states[k], log.times[k]
        win = ref.at(t + ahead)
        r = np.vstack([win.x_m, win.y_m, win.heading_rad, win.speed_mps]).ravel(order="F")
        x0 = np.zeros(pb.x0.numel())  # a disturbance state (offset_free) at 0
        plain = min(x0.size, state.to_array().size)
        x0[:plain] = state.to_array()[:plain]
        pk = np.concatenate([x0, log.u_prevs[k], r])
        t0 = time.perf_counter()
        sol = solver_fn(x0=z, p=pk, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)
        out.append(time.perf_counter() - t0)
        z = np.concatenate([np.asarray(sol["x"]).ravel()[2 : 2 * nc], [0.0, 0.0, 0.0]])
    return np.array(out)


def rebuild_baseline(
    cfg: MpcConfig, veh: VehicleParams, ref: Trajectory, log: LoopLog, n: int
) -> np.ndarray:
    out = []
    for k in range(n):
        t0 = time.perf_counter()
        MpcController(cfg, veh, cache=False).step(log.states[k], ref, log.times[k])
        out.append(time.perf_counter() - t0)
    return np.array(out)


def _old_window(ref: Trajectory, t: np.ndarray) -> Trajectory:
    """The plain window: ``Trajectory.at`` (np.clip, all eight rows), against ``columns_at``."""
    times = ref.time_s
    table = ref._table
    hi = np.searchsorted(times, t, side="right")
    np.clip(hi, 1, times.size - 1, out=hi)
    lo = hi - 1
    w = (t - times[lo]) / (times[hi] - times[lo])
    np.clip(w, 0.0, 1.0, out=w)
    values = table[:, lo] * (1.0 - w) + table[:, hi] * w
    if t.max() > times[-1]:
        beyond = t > times[-1]
        dt = t[beyond] - times[-1]
        v, psi = ref.speed_mps[-1], ref.heading_rad[-1]
        values[1, beyond] = ref.x_m[-1] + v * np.cos(psi) * dt
        values[2, beyond] = ref.y_m[-1] + v * np.sin(psi) * dt
        for row in (4, 6, 7):
            values[row, beyond] = 0.0
    values[0] = t
    return Trajectory.from_rows(values)


class LeverStep:
    """A plain ``MpcController.step``, with the step's levers switchable one by one:

    * ``buffer``: call the QP function through a FunctionBuffer (else ``f(*args)``);
    * ``window``: ``Trajectory.columns_at`` into preallocated arrays (else ``at`` + vstack);
    * ``scalar``: feasibility check and clipping on Python floats (else numpy).
    """

    def __init__(self, cfg: MpcConfig, veh: VehicleParams, qp: ca.Function, *, buffer: bool,
                 window: bool, scalar: bool) -> None:
        self.cfg, self.veh, self.qp = cfg, veh, qp
        self.buffer, self.window, self.scalar = buffer, window, scalar
        nc, np_ = cfg.control_horizon, cfg.prediction_horizon
        self.nx, self.n_u = qp.nnz_in(0), 2 * nc
        self.u_lo = np.array([-cfg.max_steering_angle, cfg.min_accel])
        self.u_hi = np.array([cfg.max_steering_angle, cfg.max_accel])
        self.du_max = np.array([cfg.max_steering_increment_rad, cfg.max_accel_increment_mps2])
        self.ahead = cfg.sample_time * np.arange(1, np_ + 1)
        self.cum = np.kron(np.tril(np.ones((nc, nc))), np.eye(2))
        self.args = [np.zeros(self.nx), np.zeros(2), np.zeros(self.n_u), np.zeros(4 * np_),
                     np.zeros(self.n_u + 1)]
        self.ref_rows = self.args[3].reshape(np_, 4).T
        self.z = np.zeros(self.n_u + 1)
        self.fb, self.evaluate = qp.buffer()
        for k, a in enumerate(self.args):
            self.fb.set_arg(k, memoryview(a))
        self.fb.set_res(0, memoryview(self.z))
        self.u_prev: np.ndarray | None = None
        self.du_prev = np.zeros(self.n_u)
        self.shift_left = self.fallbacks = 0

    def __call__(self, state: VehicleState, reference: Trajectory, time_s: float) -> ControlOutput:
        cfg = self.cfg
        if self.u_prev is None:
            measured = np.nan_to_num([state.steering_rad, state.accel_mps2], nan=0.0)
            self.u_prev = np.clip(measured, self.u_lo, self.u_hi)
        u_prev = self.u_prev
        # the model's state; a disturbance state (offset_free) at 0: no observer here
        x0 = np.zeros(self.nx)
        plain = min(self.nx, 8)
        x0[:plain] = state.to_array()[:plain]
        du_guess = np.concatenate([self.du_prev[2:], np.zeros(2)])
        z_guess = np.concatenate([du_guess, [0.0]])
        z, ok, solve_time = None, False, 0.0
        if np.all(np.isfinite(x0)) and math.isfinite(time_s):
            if self.window:
                ref = self.ref_rows
                ref[:] = reference.columns_at(time_s + self.ahead,
                                              ("x_m", "y_m", "heading_rad", "speed_mps"))
                turns = round((state.course_rad - ref[2, 0]) / (2 * math.pi))
                ref[2] += 2 * math.pi * turns
                ref_vec = self.args[3]
            else:
                window = _old_window(reference, time_s + self.ahead)
                heading = np.asarray(window.heading_rad)
                turns = round((state.course_rad - heading[0]) / (2 * math.pi))
                ref_vec = np.vstack([window.x_m, window.y_m, heading + 2 * math.pi * turns,
                                     window.speed_mps]).ravel(order="F")
            t0 = time.perf_counter()
            if self.buffer:
                for k, a in enumerate((x0, u_prev, du_guess, ref_vec, z_guess)):
                    self.args[k][:] = a
                self.evaluate()
                z = self.z.copy()
            else:
                z = np.asarray(self.qp(x0, u_prev, du_guess, ref_vec, z_guess)[0]).ravel()
            ok = self._feasible(z, u_prev)
            solve_time = time.perf_counter() - t0
        if ok:
            du = z[: self.n_u]
            self.du_prev, self.shift_left, status = du, cfg.control_horizon - 1, SolveStatus.OK
            u = u_prev + du[:2]
            qp_status = QpStatus.SOLVED
        else:
            self.fallbacks += 1
            finite = z is not None and bool(np.all(np.isfinite(z)))
            qp_status = QpStatus.OUT_OF_BOUNDS if finite else QpStatus.NOT_FINITE
            if self.shift_left > 0:
                self.du_prev = np.concatenate([self.du_prev[2:], np.zeros(2)])
                self.shift_left -= 1
                u, status = u_prev + self.du_prev[:2], SolveStatus.SHIFTED
            else:
                kappa, v = reference.columns_at(time_s, ("curvature_1pm", "speed_mps"))[:, 0]
                target = np.array([steady_state_steering_rad(self.veh, kappa, v),
                                   max(-cfg.safe_stop_decel, cfg.min_accel)])
                u = u_prev + np.clip(target - u_prev, -self.du_max, self.du_max)
                self.du_prev, status = np.zeros(self.n_u), SolveStatus.FOLLOW_CURVATURE
        if self.scalar:
            u = np.array([min(max(float(u[k]), self.u_lo[k]), self.u_hi[k]) for k in (0, 1)])
        else:
            u = np.clip(u, self.u_lo, self.u_hi)
        self.u_prev = u
        return ControlOutput(float(u[0]), float(u[1]), solve_time, status, qp_status,
                             self.fallbacks)

    def _feasible(self, z: np.ndarray, u_prev: np.ndarray) -> bool:
        if self.scalar:
            zs, (s, a) = z.tolist(), u_prev.tolist()
            if not all(map(math.isfinite, zs)):
                return False
            for k in range(0, self.n_u, 2):
                if abs(zs[k]) > self.du_max[0] + 1e-6 or abs(zs[k + 1]) > self.du_max[1] + 1e-6:
                    return False
                s, a = s + zs[k], a + zs[k + 1]
                if not (self.u_lo[0] - 1e-6 <= s <= self.u_hi[0] + 1e-6
                        and self.u_lo[1] - 1e-6 <= a <= self.u_hi[1] + 1e-6):
                    return False
            return True
        if z.shape != (self.n_u + 1,) or not np.all(np.isfinite(z)):
            return False
        du = z[: self.n_u]
        if np.any(np.abs(du.reshape(-1, 2)) > self.du_max + 1e-6):
            return False
        u = u_prev + (self.cum @ du).reshape(-1, 2)
        return bool(np.all(u >= self.u_lo - 1e-6) and np.all(u <= self.u_hi + 1e-6))


def with_stats(ctrl: MpcController) -> Stepper:
    """``ctrl.step`` that also reads the conic's statistics (its own success flag) each step."""
    ctrl.reset()

    def step(state: VehicleState, reference: Trajectory, time_s: float) -> ControlOutput:
        out = ctrl.step(state, reference, time_s)
        ctrl.solver_stats()
        return out

    return step


_CONSTRUCT = textwrap.dedent("""
    import time
    t0 = time.perf_counter()
    from sumo_lc.control.config import MpcConfig
    from sumo_lc.control.mpc import MpcController
    from sumo_lc.control.solver_cache import SolverCache
    from sumo_lc.vehicle.params import VehicleParams
    from pathlib import Path
    t1 = time.perf_counter()
    MpcController(MpcConfig(), VehicleParams(), cache=SolverCache(Path({folder!r}),
                  codegen={codegen!r}))
    print(time.perf_counter() - t1)
""")


def construction_rows(cfg: MpcConfig, veh: VehicleParams, folder: Path, warm_runs: int,
                      ) -> tuple[list[Row], SolverCache, SolverCache]:
    """Controller construction: in-process build, cold caches, warm caches (fresh processes);
    returns the rows and the two (now warm) caches."""
    def timed(make: Callable[[], object]) -> float:
        t0 = time.perf_counter()
        make()
        return time.perf_counter() - t0

    def in_fresh_process(cache: SolverCache) -> float:
        code = _CONSTRUCT.format(folder=str(cache.folder), codegen=cache.codegen)
        done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                              check=True)
        return float(done.stdout.strip().splitlines()[-1])

    serialized = SolverCache(folder / "serialized", codegen=False)
    compiled = SolverCache(folder / "compiled", codegen=True)
    rows = [
        Row("construction: built in the process (cache=False)", "-",
            np.array([timed(lambda: MpcController(cfg, veh, cache=False))])),
        Row("construction: cold cache, serialized (build + save)", "-",
            np.array([timed(lambda: MpcController(cfg, veh, cache=serialized))])),
        Row("construction: warm cache, serialized (load, fresh process)", "-",
            np.array([in_fresh_process(serialized) for _ in range(warm_runs)])),
    ]
    ctrl_time = timed(lambda: MpcController(cfg, veh, cache=compiled))
    if not MpcController(cfg, veh, cache=compiled).solver_source.compiled:
        print("no C compiler: the compiled rows are the serialized path", file=sys.stderr)
    rows += [
        Row("construction: cold cache, compiled (build + C + gcc -O1)", "-",
            np.array([ctrl_time])),
        Row("construction: warm cache, compiled (load, fresh process)", "-",
            np.array([in_fresh_process(compiled) for _ in range(warm_runs)])),
    ]
    return rows, serialized, compiled



def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--baseline-steps", type=int, default=100)
    parser.add_argument("--rebuild-steps", type=int, default=5)
    parser.add_argument("--warm-runs", type=int, default=3,
                        help="fresh processes timing each warm-cache construction")
    args = parser.parse_args(argv)
    veh, cfg = VehicleParams(), MpcConfig()
    cases = {"20 m/s": lane_change(20.0, 4.0), "10 m/s": lane_change(10.0, 3.0)}
    with tempfile.TemporaryDirectory(prefix="bench-mpc-cache-") as tmp:
        rows, serialized, compiled = construction_rows(cfg, veh, Path(tmp), args.warm_runs)
        sx = MpcController(cfg, veh, cache=serialized)
        cc = MpcController(cfg, veh, cache=compiled)
        others = {s: MpcController(dataclasses.replace(cfg, qp_solver=s), veh, cache=serialized)
                  for s in ("qpoases", "qrqp", "osqp")}
    levers: list[tuple[str, Callable[[], MpcController | Stepper]]] = [
        ("plain step (baseline)",
         lambda: LeverStep(cfg, veh, sx.qp_function, buffer=False, window=False, scalar=False)),
        ("+ QP data compiled to C",
         lambda: LeverStep(cfg, veh, cc.qp_function, buffer=False, window=False, scalar=False)),
        ("+ FunctionBuffer call",
         lambda: LeverStep(cfg, veh, cc.qp_function, buffer=True, window=False, scalar=False)),
        ("+ columns_at window, in-place buffers",
         lambda: LeverStep(cfg, veh, cc.qp_function, buffer=True, window=True, scalar=False)),
        ("+ scalar checks and clipping",
         lambda: LeverStep(cfg, veh, cc.qp_function, buffer=True, window=True, scalar=True)),
        ("shipped MpcController.step, SX QP data (no C compiler)", lambda: sx),
        ("shipped MpcController.step (compiled, buffers)", lambda: cc),
        ("shipped step + FunctionBuffer.stats() (not shipped)", lambda: with_stats(cc)),
    ]
    logs = {}
    for name, ref in cases.items():
        # every lever gives the baseline's commands; the shipped steps, which also run the
        # disturbance observer (controller.offset_free, on by default), give each other's
        expected: dict[bool, list] = {}
        for label, make in levers:
            closed_loop(cfg, veh, ref, make())  # warm-up (first-call allocations)
            ctrl = make()
            log = closed_loop(cfg, veh, ref, ctrl)
            shipped = not isinstance(ctrl, LeverStep) and cfg.offset_free
            if not expected:
                logs[name] = log
            if shipped not in expected:
                expected[shipped] = log.commands
            elif log.commands != expected[shipped]:
                raise AssertionError(f"{label}: other commands than the "
                                     f"{'shipped SX step' if shipped else 'baseline'} ({name})")
            rows.append(Row(f"{label}: QP call", name, log.solve))
            rows.append(Row(f"{label}: whole step()", name, log.step))
    for solver, ctrl in others.items():
        log = closed_loop(ctrl.config, veh, cases["20 m/s"], ctrl)
        rows.append(Row(f"RTI QP, {solver} (SX QP data): QP call", "20 m/s", log.solve))
    rows.append(Row("plant step (RK4, 4 sub-steps)", "20 m/s", logs["20 m/s"].plant))
    ref, log = cases["20 m/s"], logs["20 m/s"]
    n = args.baseline_steps
    rows.append(
        Row("baseline: IPOPT, full NLP", "20 m/s", nlp_baseline(cfg, veh, ref, log, "ipopt", n))
    )
    rows.append(
        Row(
            "baseline: sqpmethod (exact Hessian)",
            "20 m/s",
            nlp_baseline(cfg, veh, ref, log, "sqpmethod", n),
        )
    )
    rows.append(
        Row(
            "baseline: rebuild controller each step",
            "20 m/s",
            rebuild_baseline(cfg, veh, ref, log, args.rebuild_steps),
        )
    )
    write_table("mpc", ("method", "case", "median [ms]", "p99 [ms]", "max [ms]", "steps"),
                [row.cells() for row in rows], notes=options_note(parser, args))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
