"""Benchmark: MPC solve time per step in closed loop, the plant step, and baselines.

Run: ``python benchmarks/bench_mpc.py`` (about 30 s). Prints a markdown table:

* the real-time-iteration QP (the controller as shipped, daqp) over closed-loop lane
  changes at 20 and 10 m/s (quintic 3.5 m lane changes, variable speed), the QP function call
  alone (``solve_time_s``) and the whole ``MpcController.step`` (with reference sampling);
* the same QP with the other casadi.conic plugins (qpOASES, qrqp, OSQP);
* the plant's RK4 step;
* baselines measured in the same run on the states of the 20 m/s loop: the same nonlinear
  MPC problem solved to convergence by IPOPT and by sqpmethod (warm-started, built once), and
  rebuilding the controller every step (a few steps).
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import casadi as ca
import numpy as np

from sumo_lc.control.config import MpcConfig
from sumo_lc.control.mpc import MpcController, symbolic_problem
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

    def cells(self) -> str:
        ms = 1e3 * self.times_s
        return (
            f"| {self.method} | {self.case} | {np.median(ms):.3f} | "
            f"{np.percentile(ms, 99):.3f} | {ms.max():.3f} | {ms.size} |"
        )


@dataclasses.dataclass(frozen=True)
class LoopLog:
    solve: np.ndarray
    step: np.ndarray
    plant: np.ndarray
    states: list[VehicleState]
    u_prevs: list[np.ndarray]
    times: list[float]


def closed_loop(cfg: MpcConfig, veh: VehicleParams, ref: Trajectory) -> LoopLog:
    ctrl = MpcController(cfg, veh)
    plant = VehiclePlant(veh, initial_state_on(ref), dt_s=cfg.sample_time)
    solve, step, plant_t, states, u_prevs, times = [], [], [], [], [], []
    u_prev = np.zeros(2)
    n = round(ref.duration_s / cfg.sample_time)
    for k in range(n):
        t = k * cfg.sample_time
        state = plant.state
        states.append(state)
        u_prevs.append(u_prev)
        times.append(t)
        t0 = time.perf_counter()
        out = ctrl.step(state, ref, t)
        step.append(time.perf_counter() - t0)
        solve.append(out.solve_time_s)
        t0 = time.perf_counter()
        plant.step(out.steering_rad, out.accel_mps2)
        plant_t.append(time.perf_counter() - t0)
        u_prev = np.array([out.steering_rad, out.accel_mps2])
    return LoopLog(np.array(solve), np.array(step), np.array(plant_t), states, u_prevs, times)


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
        pk = np.concatenate([state.to_array()[: pb.x0.numel()], log.u_prevs[k], r])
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
        MpcController(cfg, veh).step(log.states[k], ref, log.times[k])
        out.append(time.perf_counter() - t0)
    return np.array(out)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--baseline-steps", type=int, default=100)
    parser.add_argument("--rebuild-steps", type=int, default=5)
    args = parser.parse_args(argv)
    veh, cfg = VehicleParams(), MpcConfig()
    cases = {"20 m/s": lane_change(20.0, 4.0), "10 m/s": lane_change(10.0, 3.0)}
    rows: list[Row] = []
    logs = {}
    for name, ref in cases.items():
        closed_loop(cfg, veh, ref)  # warm-up (first-call allocations)
        log = closed_loop(cfg, veh, ref)
        logs[name] = log
        rows.append(Row("RTI QP, daqp (default): QP call", name, log.solve))
        rows.append(Row("RTI QP, daqp (default): whole step()", name, log.step))
    for solver in ("qpoases", "qrqp", "osqp"):
        log = closed_loop(dataclasses.replace(cfg, qp_solver=solver), veh, cases["20 m/s"])
        rows.append(Row(f"RTI QP, {solver}: QP call", "20 m/s", log.solve))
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
    print("| method | case | median [ms] | p99 [ms] | max [ms] | steps |")
    print("|---|---|---|---|---|---|")
    for row in rows:
        print(row.cells())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
