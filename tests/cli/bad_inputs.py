"""Every bad input of the ``sumo-lc`` table, as data: command line, one-line message, exit code.

One place for the cases: ``tests/cli/test_bad_inputs.py`` runs each through
:func:`sumo_lc.cli.main.main` (in a fresh folder, after its :class:`Setup`) and checks that it
ends with exactly one ``sumo-lc:`` line holding :attr:`BadInput.message`, no traceback, and
:attr:`BadInput.exit_code`; ``docs/bad-input.md`` is this module's output, and a test fails
when the two differ::

    python -m tests.cli.bad_inputs > docs/bad-input.md

Cases run before any simulation (the refusal is up front), so the whole table takes seconds.
"""

from __future__ import annotations

import contextlib
import dataclasses
import enum
import os
import shlex
import shutil
import subprocess
import sys
import tempfile
from collections.abc import Iterator
from pathlib import Path

from sumo_lc.cli.main import main
from sumo_lc.cosim.sumo.network import build_network
from sumo_lc.kpi.outcomes import Outcome, RowStatus
from sumo_lc.sweep.runner import JobResult, failed_result
from sumo_lc.sweep.spec import SweepPlan, SweepSpec, parse_seeds, plan_sweep
from sumo_lc.sweep.store import SweepStore

BAD = 2
"""Exit code of bad input (:class:`sumo_lc.errors.SumoLcError`)."""
JOBS_FAILED = 1
"""Exit code of a sweep that leaves failed rows (or rows it could not write)."""
SWEEP = ("sweep", "--scenario", "case2_36kmh", "--seeds", "0-1", "--set",
         "simulation.fcd=false", "--progress", "off", "--jobs", "1")
"""A small sweep, completed by the ``--out`` of each case."""


class Setup(enum.Enum):
    """The world a case runs in (its working folder), and how to make it by hand."""

    NONE = ""
    NOT_UTF8 = "printf '\\xff\\xfe' > b.toml"
    A_FILE = "touch afile"
    READ_ONLY = "mkdir ro && mount -t tmpfs -o ro tmpfs ro"
    READ_ONLY_SWEEP = "a finished sweep in sweep/, then its file system remounted read-only"
    LOCKED = "another sweep running with --out ./sweep"
    FAILED_ROWS = "the same sweep ran before into ./sweep and one job failed"
    NO_DISPLAY = "no display: DISPLAY and WAYLAND_DISPLAY unset"
    TWO_SWEEPS = "two finished sweeps in a/ and b/"
    A_FOLDER = "mkdir adir"
    A_FIFO = "mkfifo fifo.toml"
    A_LINK_LOOP = "ln -s loop.toml loop.toml"
    RUN = "a 0.5 s run in run/ (sumo-lc run --scenario case2_36kmh --out run)"
    RUN_INCOMPLETE = "that run, its INCOMPLETE marker left in run/"
    RUN_CUT = "that run, the second half of run/timeseries.csv cut off"
    RUN_FOREIGN = "that run, its fcd.xml replaced by another run's (case1_72kmh)"
    PLUGINS = "plugins.py here, whose StepNone controller's step() returns None"
    ESCAPING_NAME = "printf 'name = \"../../../escaped\"\\n' > escape.toml"
    NUL_NAME = "printf 'name = \"a/b\\\\u0000c\"\\n' > nul.toml"
    USER_ROAD = ("a user's road in user/: my.net.xml (one straight three-lane edge 'main', "
                 "3000 m), good.rou.xml (vehicle truck1 on it), broken.rou.xml (not XML), "
                 "badedge.rou.xml (a route over edge 'nowhere'), parked.rou.xml (vehicle p1 "
                 "departing at 0 m/s), notnet.net.xml (not XML); "
                 "user.toml runs good.rou.xml on my.net.xml with road.trigger = "
                 "'slower_vehicle', notnet.toml names notnet.net.xml")


@dataclasses.dataclass(frozen=True)
class BadInput:
    """One refused input.

    Attributes:
        argv: the arguments after ``sumo-lc`` (paths relative to the case's folder).
        message: a fragment of the one line on stderr.
        exit_code: the process's exit code.
        setup: the world it runs in.
    """

    argv: tuple[str, ...]
    message: str
    exit_code: int = BAD
    setup: Setup = Setup.NONE

    @property
    def command(self) -> str:
        """The command line as a user types it."""
        return shlex.join(["sumo-lc", *self.argv])


CASES: tuple[BadInput, ...] = (
    # scenarios and keys
    BadInput(("run", "--scenario", "nope"), "unknown scenario 'nope'"),
    BadInput(("run", "--scenario", "case1_72kmh", "--seed", "3", "--set", "simulation.seed=4"),
             "--seed and --set simulation.seed both give the seed"),
    BadInput(("run", "--scenario", "case1_72kmh", "--set", "planner.velocity_mode=constant"),
             "contradicts the controller bezier-variable"),
    BadInput(("run", "--scenario", "case1_72kmh", "--set", "simulation.fcd=false", "--animate"),
             "--animate needs the run's FCD trace"),
    BadInput(("run", "--scenario", "case1_72kmh", "--set", "leader.speed=30"),
             "infeasible plan (ego not faster than leader)", 3),
    BadInput(("sweep", "--scenario", "case1_72kmh", "--seeds", "0", "--set", "leader.gap=30",
              "--grid", "leader.gap=25,35"), "leader.gap is both --set and --grid"),
    BadInput(("sweep", "--scenario", "case1_72kmh", "--scenario", "case1_72kmh", "--seeds",
              "0"), "a scenario is given twice"),
    BadInput(("run", "--scenario", "b.toml"), "b.toml: not UTF-8 text (byte 0xff at offset 0)",
             setup=Setup.NOT_UTF8),
    BadInput(("run", "--scenario", "case1_72kmh", "--set", "leader.gapp=3"),
             "Did you mean 'gap'"),
    BadInput(("run", "--scenario", "case1_72kmh", "--set", "leader.gap=25", "--set",
              "leader.gap=35"), "--set leader.gap is given twice"),
    BadInput(("run", "--scenario", "case1_72kmh", "--set", "leader=5"),
             "--set leader=5: [leader] is a section, not a key: give --set leader.KEY=VALUE"),
    BadInput(("run", "--scenario", "case1_72kmh", "--set", "name=../../../../tmp/w/ESCAPED_RUN"),
             "name = '../../../../tmp/w/ESCAPED_RUN': expected one folder name"),
    BadInput(("run", "--scenario", "case1_72kmh", "--set", "name=/tmp/w/ESCAPED_RUN"),
             "name = '/tmp/w/ESCAPED_RUN': expected one folder name"),
    BadInput(("sweep", "--scenario", "escape.toml", "--seeds", "0"),
             "name = '../../../escaped': expected one folder name", setup=Setup.ESCAPING_NAME),
    BadInput(("run", "--scenario", "nul.toml"), r"name = 'a/b\x00c': expected one folder name",
             setup=Setup.NUL_NAME),
    BadInput(("run", "--scenario", "adir"), "scenario file adir: is a folder; expected a TOML "
             "file", setup=Setup.A_FOLDER),
    BadInput(("run", "--scenario", "fifo.toml"), "scenario file fifo.toml: is not a regular "
             "file (a FIFO, socket or device)", setup=Setup.A_FIFO),
    BadInput(("run", "--scenario", "loop.toml"), "scenario file loop.toml: a symbolic link that "
             "leads nowhere", setup=Setup.A_LINK_LOOP),
    # names too long for the file system
    *(BadInput((*argv, "x" * 300), "a file or folder name is too long (File name too long)")
      for argv in (("run", "--scenario", "case1_72kmh", "--no-figures", "--out"),
                   ("report",), ("animate",), ("run", "--scenario"),
                   ("plan", "--scenario", "case1_72kmh", "--plot"))),
    BadInput(("sweep", "--scenario", "case2_36kmh", "--seeds", "0", "--out", "x" * 300),
             "cannot create or write the folder: File name too long"),
    # reports
    BadInput(("report", "sweep", "--bootstrap-resamples", "1000000000"),
             "--bootstrap-resamples 1000000000: expected an integer in [1, 100,000]"),
    BadInput(("report", "sweep", "--bootstrap-seed=-1"),
             "--bootstrap-seed -1: expected an integer in [0, 2^32 - 1]"),
    BadInput(("report", "a", "--out", "b"), "--out b: is another sweep's folder (it holds "
             "sweep.json)", setup=Setup.TWO_SWEEPS),
    # animations of run folders
    BadInput(("animate", "run", "--still", "99"),
             "--still 99: expected a time in [0, 0.48] s, the run's record", setup=Setup.RUN),
    BadInput(("animate", "run", "--still", "nan"),
             "--still nan: expected a time in [0, 0.48] s", setup=Setup.RUN),
    BadInput(("animate", "run", "--still", "-1"),
             "--still -1: expected a time in [0, 0.48] s", setup=Setup.RUN),
    BadInput(("animate", "run", "--fps", "100000"),
             "--fps 100000 at --speed 1 asks for 100000 frames per simulated second; the run "
             "has 50", setup=Setup.RUN),
    BadInput(("animate", "run"), "the run folder is incomplete (INCOMPLETE marks it",
             setup=Setup.RUN_INCOMPLETE),
    BadInput(("animate", "run"), "the record is cut short", setup=Setup.RUN_CUT),
    BadInput(("animate", "run"), "fcd.xml does not trace the ego of timeseries.csv",
             setup=Setup.RUN_FOREIGN),
    # a user's controller
    BadInput(("run", "--scenario", "case2_36kmh", "--controller", "plugins:StepNone",
              "--set", "simulation.duration=0.5", "--no-figures", "--out", "r"),
             "controller 'plugins:StepNone': step() returned NoneType", setup=Setup.PLUGINS),
    # SUMO's clock and joint impossibilities
    BadInput(("run", "--scenario", "case1_72kmh", "--set", "simulation.step_length=0.0125",
              "--set", "controller.sample_time=0.0125"),
             "simulation.step_length = 0.0125 s: expected a whole number of milliseconds"),
    BadInput(("run", "--scenario", "case1_72kmh", "--set", "simulation.step_length=0.0001"),
             "simulation.step_length = 0.0001 s: expected a whole number of milliseconds, at "
             "least 0.001 s"),
    BadInput(("run", "--scenario", "traffic_dense", "--set", "traffic.action_step_s=0.03"),
             "traffic.action_step_s = 0.03 s is not a whole multiple of simulation.step_length"),
    BadInput(("run", "--scenario", "case1_72kmh", "--set", "simulation.settle_time=30", "--set",
              "simulation.duration=5"),
             "simulation.settle_time = 30.0 s is not shorter than simulation.duration = 5.0 s"),
    BadInput(("run", "--scenario", "case1_72kmh", "--set", "vehicle.cg_to_front_axle=6",
              "--set", "vehicle.cg_to_rear_axle=6", "--set", "vehicle.yaw_inertia=80000"),
             "puts an axle outside the body (ego.length = 4.6 m"),
    # traffic worlds
    BadInput(("run", "--scenario", "case1_72kmh", "--controller", "sumo-lc2013", "--set",
              "simulation.world=sublane-sl2015"),
             "simulation.world = 'sublane-sl2015' cannot host the controller sumo-lc2013"),
    BadInput(("run", "--scenario", "case1_72kmh", "--controller", "quintic@moon"),
             "controller 'quintic@moon': '@moon' is no traffic world"),
    # implausible vehicles
    BadInput(("run", "--scenario", "case1_72kmh", "--set", "vehicle.mass=1", "--set",
              "vehicle.yaw_inertia=0.01"), "vehicle.mass = 1: expected a number in [500, 40000]"),
    BadInput(("run", "--scenario", "case1_72kmh", "--set", "vehicle.yaw_inertia=0.01"),
             "vehicle.yaw_inertia = 0.01: expected a number in [50, 2e+06]"),
    BadInput(("run", "--scenario", "case1_72kmh", "--set", "vehicle.yaw_inertia=200"),
             "yaw_inertia / (mass cg_to_front_axle cg_to_rear_axle) in [0.5, 2.5]"),
    BadInput(("run", "--scenario", "case1_72kmh", "--set", "vehicle.cg_to_front_axle=0.4",
              "--set", "vehicle.cg_to_rear_axle=0.4"),
             "cg_to_front_axle + cg_to_rear_axle (wheelbase, now 0.8 m) in [1.5, 12] m"),
    BadInput(("run", "--scenario", "case1_72kmh", "--set",
              "vehicle.cornering_stiffness_front=5000"),
             "cornering_stiffness_front = 5000.0: expected per unit static axle load"),
    # controller horizons
    BadInput(("run", "--scenario", "case1_72kmh", "--set", "controller.prediction_horizon=1"),
             "controller.prediction_horizon = 1: expected an integer in [4, 50]"),
    BadInput(("run", "--scenario", "case1_72kmh", "--set", "controller.prediction_horizon=2",
              "--set", "controller.control_horizon=1"),
             "controller.prediction_horizon = 2: expected an integer in [4, 50]"),
    BadInput(("run", "--scenario", "case1_72kmh", "--set", "controller.prediction_horizon=200",
              "--set", "controller.control_horizon=50"),
             "controller.prediction_horizon = 200: expected an integer in [4, 50]"),
    BadInput(("run", "--scenario", "case1_72kmh", "--set", "controller.control_horizon=20"),
             "controller.control_horizon = 20: expected an integer in [1, 10]"),
    # output folders
    BadInput(("run", "--scenario", "case1_72kmh", "--out", "afile"),
             "--out afile: is a file; expected a folder", setup=Setup.A_FILE),
    BadInput(("run", "--scenario", "case1_72kmh", "--out", "afile/run"),
             "--out afile/run: is under afile, a file", setup=Setup.A_FILE),
    BadInput(("run", "--scenario", "case1_72kmh", "--out", "/proc/x"),
             "--out /proc/x: cannot create or write the folder"),
    BadInput(("run", "--scenario", "case1_72kmh", "--out", "ro/run"),
             "--out ro/run: cannot create or write the folder: Read-only file system",
             setup=Setup.READ_ONLY),
    BadInput((*SWEEP, "--out", "./afile"), "--out afile: is a file", setup=Setup.A_FILE),
    BadInput((*SWEEP, "--out", "./afile/sweep"), "is under afile, a file",
             setup=Setup.A_FILE),
    BadInput((*SWEEP, "--out", "/proc/x"), "--out /proc/x: cannot create or write the folder"),
    BadInput((*SWEEP, "--out", "ro/sweep"), "Read-only file system", setup=Setup.READ_ONLY),
    BadInput(("report", "sweep"),
             "Read-only file system; write the report elsewhere with --out DIR",
             setup=Setup.READ_ONLY_SWEEP),
    # plots
    BadInput(("plan", "--scenario", "case1_72kmh", "--plot", "a.xyz"),
             "--plot a.xyz: cannot write a '.xyz' figure; allowed extensions: "),
    BadInput(("plan", "--scenario", "case1_72kmh", "--plot", "missing/plan.png"),
             "--plot missing/plan.png: the folder missing does not exist"),
    BadInput(("plot-family", "--scenario", "case1_72kmh", "--out", "/nonexistent/y.png"),
             "--out /nonexistent/y.png: the folder /nonexistent does not exist"),
    BadInput(("run", "--scenario", "case1_72kmh", "--gui", "--out", "run"),
             "--gui needs a display, and neither DISPLAY nor WAYLAND_DISPLAY is set",
             setup=Setup.NO_DISPLAY),
    # sweeps
    BadInput(("sweep", "--scenario", "case2_36kmh", "--seeds", "0-999999999"),
             "1,000,000,000 jobs (1,000,000,000 seed(s) x 1 scenario x grid point(s) x 1 "
             "controller(s)) is more than the 1,000,000 a sweep folder takes"),
    BadInput(("sweep", "--scenario", "case2_36kmh", "--seeds", "0", "--grid",
              "leader.gap=25,25"), "--grid leader.gap=25,25: 25 is given twice"),
    BadInput(("sweep", "--scenario", "case2_36kmh", "--seeds", "0", "--grid",
              "leader.gap=25,25.0"), "25 and 25.0 are the same value"),
    BadInput((*SWEEP, "--out", "./sweep"), "another sweep is running in this folder (pid ",
             setup=Setup.LOCKED),
    BadInput((*SWEEP, "--out", "./sweep"),
             "1 failed row(s) remain (none in this run; status=failed, see 'error' in "
             "runs.csv); rerun with --retry-failed", exit_code=JOBS_FAILED,
             setup=Setup.FAILED_ROWS),
    # perception
    BadInput(("run", "--scenario", "case1_72kmh", "--set", "perception.position_noise=-0.1"),
             "perception.position_noise = -0.1: expected a number in [0, 5] m"),
    BadInput(("run", "--scenario", "case1_72kmh", "--set", "perception.latency_steps=1.5"),
             "perception.latency_steps = 1.5: expected an integer in [0, 50]"),
    # plant mismatch
    BadInput(("run", "--scenario", "case1_72kmh", "--set", "plant.mass_scale=0"),
             "plant.mass_scale = 0: expected a number in (0, 3]"),
    BadInput(("run", "--scenario", "case1_72kmh", "--set", "plant.tyre_stiffness_scale=-1"),
             "plant.tyre_stiffness_scale = -1: expected a number in (0, 3]"),
    BadInput(("run", "--scenario", "case1_72kmh", "--set", "plant.friction=0"),
             "plant.friction = 0.0: expected -1 (nominal) or a positive number"),
    BadInput(("track", "--scenario", "case1_72kmh", "--set", "plant.tyre_stiffness_scale=0.1"),
             "plant.tyre_stiffness_scale = 0.1: expected scales that leave the plant a plausible "
             "vehicle"),
    # the closed loop: re-planning and the safety monitor
    BadInput(("sweep", "--scenario", "case2_36kmh", "--seeds", "0", "--set",
              "planner.replan_period=0.01"),
             "planner.replan_period = 0.01 s is shorter than the control period "
             "simulation.step_length = 0.02 s"),
    BadInput(("run", "--scenario", "case1_72kmh", "--set", "monitor.response_time=-0.5"),
             "monitor.response_time = -0.5: expected a number in [0, 3] s"),
    BadInput(("run", "--scenario", "case1_72kmh", "--set", "planner.replan_period=0.2",
              "--set", "monitor.max_brake=9.5"),
             "monitor.max_brake = 9.5 m/s^2 is above the friction limit vehicle.friction * g "
             "= 0.9 * 9.80665 = 8.83 m/s^2"),
    BadInput(("run", "--scenario", "case1_72kmh", "--controller", "quintic", "--set",
              "planner.replan_period=0.2"),
             "planner.replan_period = 0.2 s has no effect on the controller quintic"),
    BadInput(("run", "--scenario", "case1_72kmh", "--set", "planner.replan_period=0.03"),
             "planner.replan_period = 0.03 s is not a whole number of control periods"),
    BadInput(("run", "--scenario", "case1_72kmh", "--set", "planner.replan_period=0.2",
              "--set", "plant.friction=0.3"),
             "monitor.min_brake = 6.0 m/s^2 is above the friction limit plant.friction * g"),
    BadInput(("plan", "--scenario", "case1_72kmh", "--set", "perception.latency_steps=2"),
             "--set perception.latency_steps has no effect on 'sumo-lc plan', which reads "
             "only [planner], [road]"),
    BadInput(("plan", "--scenario", "case1_72kmh", "--set", "planner.replan_period=0.03"),
             "--set planner.replan_period has no effect on 'sumo-lc plan'"),
    BadInput(("plan", "--scenario", "case1_72kmh", "--set", "leader.length=15"),
             "--set leader.length has no effect on 'sumo-lc plan'"),
    BadInput(("plot-family", "--scenario", "case1_72kmh", "--set", "planner.replan_period=0.2",
              "--out", "family"),
             "--set planner.replan_period has no effect on 'sumo-lc plot-family'"),
    BadInput(("run", "--scenario", "case1_72kmh", "--controller", "sumo-sl2015", "--set",
              "plant.mass_scale=1.2"),
             "plant.mass_scale has no effect on the controller sumo-sl2015"),
    BadInput(("run", "--scenario", "case1_72kmh", "--controller", "sumo-lc2013", "--set",
              "controller.offset_free=false"),
             "controller.offset_free has no effect on the controller sumo-lc2013"),
    BadInput(("run", "--scenario", "traffic_dense", "--controller", "sumo-sl2015", "--set",
              "ego.desired_speed=25"),
             "ego.desired_speed has no effect on the controller sumo-sl2015"),
    BadInput(("track", "--scenario", "case1_72kmh", "--set", "perception.latency_steps=2"),
             "perception.latency_steps has no effect on 'sumo-lc track'"),
    BadInput(("track", "--scenario", "cut_in"), "cut_in.time has no effect on 'sumo-lc track'"),
    BadInput(("run", "--scenario", "case1_72kmh", "--set", "monitor.horizon=5"),
             "monitor.horizon is set but the safety monitor is off (planner.replan_period = 0 "
             "plans once)"),
    # latency compensation
    BadInput(("run", "--scenario", "case1_72kmh", "--set",
              "controller.latency_compensation=false"),
             "controller.latency_compensation = false has no effect with "
             "perception.latency_steps = 0"),
    # the road's speed limit
    BadInput(("plan", "--scenario", "case1_72kmh", "--set", "planner.v_max=40"),
             "planner.v_max = 40.0: at most the road's speed limit 36 m/s (the network's lane "
             "speed), or -1 for that limit"),
    BadInput(("plan", "--scenario", "case1_72kmh", "--set", "planner.v_max=0"),
             "planner.v_max = 0.0: expected -1 (the road's speed limit) or a number in "
             "(0, 70] m/s"),
    BadInput(("run", "--scenario", "case1_72kmh", "--set", "ego.desired_speed=0"),
             "ego.desired_speed = 0.0: expected -1 (the target lane's flow) or a number in "
             "(0, 70] m/s"),
    # the scripted cut-in
    BadInput(("run", "--scenario", "case1_72kmh", "--set", "cut_in.speed=15"),
             "cut_in.speed = 15.0: expected its default 12.0 while cut_in.time = -1 (no cut-in "
             "car)"),
    BadInput(("run", "--scenario", "cut_in", "--set", "cut_in.time=-0.5"),
             "cut_in.time = -0.5: expected -1 (no cut-in) or a number in [0, 600] s"),
    BadInput(("run", "--scenario", "cut_in", "--set", "cut_in.gap=30"),
             "cut_in.gap = 30.0 m: expected more than leader.gap + leader.length = 34.6 m"),
    BadInput(("run", "--scenario", "cut_in", "--set", "cut_in.speed=5"),
             "the leader (leader.speed = 8.333 m/s) reaches the cut-in car (cut_in.speed = 5.0 "
             "m/s, 5.4 m ahead) at t = 1.62 s, before it has left the ego's lane"),
    # lanes: origin and target
    BadInput(("run", "--scenario", "motorway3_left", "--set", "road.target_lane=3"),
             "road.target_lane = 3: expected -1 (chosen) or a neighbour of ego_lane = 1: 0 or 2"),
    BadInput(("run", "--scenario", "case1_72kmh", "--set", "road.ego_lane=2"),
             "road.ego_lane = 2: edge 'road' has lanes 0 to 1"),
    BadInput(("run", "--scenario", "case1_72kmh", "--set", "traffic.flow_lane2_vph=600"),
             "traffic.flow_lane2_vph = 600.0: network two_lane.net.xml has no lane 2"),
    # the user's network and traffic
    BadInput(("run", "--scenario", "notnet.toml"), "notnet.net.xml: not valid XML", 5,
             setup=Setup.USER_ROAD),
    BadInput(("run", "--scenario", "user.toml", "--set", "road.routes=broken.rou.xml"),
             "broken.rou.xml: not valid XML", setup=Setup.USER_ROAD),
    BadInput(("run", "--scenario", "user.toml", "--set", "road.routes=badedge.rou.xml"),
             "vehicle 'v': edge 'nowhere' is not in network my.net.xml", setup=Setup.USER_ROAD),
    BadInput(("run", "--scenario", "user.toml", "--set", "road.routes=none.rou.xml"),
             "route file not found", setup=Setup.USER_ROAD),
    BadInput(("run", "--scenario", "user.toml", "--set", "road.ego_vehicle=nobody"),
             "road.ego_vehicle = 'nobody': no vehicle or trip of that id in the route files "
             "(vehicles: truck1)", setup=Setup.USER_ROAD),
    BadInput(("run", "--scenario", "user.toml", "--set", "road.ego_vehicle=truck1", "--set",
              "road.takeover_position=3500"),
             "road.takeover_position = 3500.0 m is off the route of 'truck1' (3000.0 m along "
             "main): expected at most 3000.0 m, or -1", setup=Setup.USER_ROAD),
    BadInput(("run", "--scenario", "user.toml", "--set", "road.takeover_time=10"),
             "road.takeover_time = 10.0: expected -1 without road.ego_vehicle",
             setup=Setup.USER_ROAD),
    BadInput(("run", "--scenario", "user.toml", "--set", "road.routes=parked.rou.xml", "--set",
              "road.ego_vehicle=p1", "--set", "road.lane_width=3.2"),
             "road.ego_vehicle = 'p1' stands (0 m/s) at the takeover (t = 0 s, 100.0 m "
             "along its route): the ego keeps the speed it takes over",
             setup=Setup.USER_ROAD),
    BadInput(("run", "--scenario", "user.toml", "--set", "road.ego_vehicle=truck1", "--set",
              "road.takeover_time=500", "--set", "road.lane_width=3.2"),
             "road.ego_vehicle = 'truck1' left the network at t = ", setup=Setup.USER_ROAD),
    BadInput(("run", "--scenario", "user.toml", "--set", "road.ego_vehicle=truck1", "--set",
              "ego.speed=25"),
             "ego.speed is set but road.ego_vehicle = 'truck1' is taken over, not inserted",
             setup=Setup.USER_ROAD),
    BadInput(("run", "--scenario", "user.toml", "--set", "road.ego_vehicle=truck1", "--set",
              "cut_in.time=5"),
             "cut_in.time is set but road.ego_vehicle = 'truck1' is taken over, not inserted",
             setup=Setup.USER_ROAD),
    BadInput(("run", "--scenario", "user.toml", "--set", "road.ego_vehicle=truck1", "--set",
              "road.trigger=leader"),
             "road.trigger = 'leader': expected 'slower_vehicle' or 'lane_end' with "
             "road.ego_vehicle = 'truck1'", setup=Setup.USER_ROAD),
    BadInput(("run", "--scenario", "user.toml", "--set", "simulation.trigger_gap=-1"),
             "simulation.trigger_gap = -1.0 means the scripted leader's gap, but road.trigger "
             "= 'slower_vehicle' has none", setup=Setup.USER_ROAD),
    BadInput(("run", "--scenario", "user.toml", "--set", "road.trigger=lane_end"),
             "simulation.trigger_gap = 60.0 has no effect with road.trigger = 'lane_end'",
             setup=Setup.USER_ROAD),
    BadInput(("track", "--scenario", "case1_72kmh", "--set", "road.ego_lane=1"),
             "road.ego_lane has no effect on 'sumo-lc track'"),
    BadInput(("plan", "--scenario", "case1_72kmh", "--set", "road.target_lane=1"),
             "--set road.target_lane has no effect on 'sumo-lc plan'"),
    BadInput(("plan", "--scenario", "user_road"),
             "road.trigger = 'slower_vehicle': 'sumo-lc plan' plans behind the scripted "
             "[leader], and this scenario has none"),
    BadInput(("run", "--scenario", "case1_72kmh", "--set", "road.trigger=slower_vehicle"),
             "leader.gap is set but road.trigger = 'slower_vehicle' inserts no scripted leader"),
    BadInput(("run", "--scenario", "case1_72kmh", "--set", "road.network=on_ramp.net.xml",
              "--set", "road.ego_route=main_in main_out"),
             "edge 'main_in' does not lead to edge 'main_out' in network on_ramp.net.xml: the "
             "route does not connect"),
    BadInput(("run", "--scenario", "case1_72kmh", "--set", "road.network=on_ramp.net.xml"),
             "network on_ramp.net.xml has 4 edges"),
    BadInput(("run", "--scenario", "onramp", "--set", "road.ego_route=main_in merge_lane "
              "main_out"),
             "road.trigger = 'lane_end': lane 'main_in_0' does not end along the ego's route"),
)


# ------------------------------------------------------------------------------ worlds


class CannotPrepare(Exception):
    """The world cannot be made here (e.g. mounting needs root): the case is skipped."""


def _mount_tmpfs(folder: Path, *options: str, size: str = "1m") -> None:
    folder.mkdir(parents=True, exist_ok=True)
    opts = ",".join((f"size={size}", *options))
    done = subprocess.run(["mount", "-t", "tmpfs", "-o", opts, "tmpfs", str(folder)],
                          capture_output=True, text=True, check=False)
    if done.returncode != 0:
        raise CannotPrepare(f"cannot mount a tmpfs: {done.stderr.strip()}")


@contextlib.contextmanager
def tmpfs(folder: Path, *options: str, size: str = "1m") -> Iterator[Path]:
    """A tmpfs of ``size`` mounted at ``folder`` while the block runs (``options`` such as
    ``ro``; root only, else :class:`CannotPrepare`)."""
    _mount_tmpfs(folder, *options, size=size)
    try:
        yield folder
    finally:
        subprocess.run(["umount", "-l", str(folder)], capture_output=True, check=False)


def small_sweep_plan() -> SweepPlan:
    """The plan of :data:`SWEEP` (two jobs)."""
    return plan_sweep(SweepSpec(("case2_36kmh",), parse_seeds("0-1"),
                                overrides=("simulation.fcd=false",)))


def finished_sweep(folder: Path, failed_seeds: tuple[int, ...] = ()) -> None:
    """The folder of :data:`SWEEP` with a row for every job (``failed`` for the given seeds),
    as if it had run; no simulation."""
    plan = small_sweep_plan()
    store = SweepStore(folder)
    store.prepare(plan, ["sumo-lc", *SWEEP, "--out", str(folder)])
    for job in plan.jobs:
        if job.seed in failed_seeds:
            result = failed_result(job, "RuntimeError: boom", 0.1, "host:1")
        else:
            result = JobResult(job.job_id, RowStatus.OK,
                               {"outcome": Outcome.COMPLETED.value, "min_ttc_leader_s": 2.0,
                                "max_abs_ay_mps2": 1.5}, job_wall_time_s=0.5, worker="host:1")
        store.write_row(result.to_row(job))
    store.merge()


@contextlib.contextmanager
def prepared(setup: Setup, folder: Path) -> Iterator[None]:
    """Make ``setup``'s world in ``folder`` (the case's working folder) for the block."""
    if setup is Setup.NOT_UTF8:
        (folder / "b.toml").write_bytes(b"\xff\xfe")
    elif setup is Setup.A_FILE:
        (folder / "afile").write_text("")
    elif setup is Setup.READ_ONLY:
        with tmpfs(folder / "ro", "ro"):
            yield
        return
    elif setup is Setup.READ_ONLY_SWEEP:
        with tmpfs(folder / "sweep"):
            finished_sweep(folder / "sweep")
            done = subprocess.run(["mount", "-o", "remount,ro", str(folder / "sweep")],
                                  capture_output=True, text=True, check=False)
            if done.returncode != 0:
                raise CannotPrepare(f"cannot remount read-only: {done.stderr.strip()}")
            yield
        return
    elif setup is Setup.LOCKED:
        (folder / "sweep").mkdir()
        with SweepStore(folder / "sweep").locked(["sumo-lc", *SWEEP, "--out", "./sweep"]):
            yield
        return
    elif setup is Setup.FAILED_ROWS:
        finished_sweep(folder / "sweep", failed_seeds=(1,))
    elif setup is Setup.TWO_SWEEPS:
        finished_sweep(folder / "a")
        finished_sweep(folder / "b")
    elif setup is Setup.A_FOLDER:
        (folder / "adir").mkdir()
    elif setup is Setup.A_FIFO:
        os.mkfifo(folder / "fifo.toml")
    elif setup is Setup.A_LINK_LOOP:
        (folder / "loop.toml").symlink_to("loop.toml")
    elif setup in (Setup.RUN, Setup.RUN_INCOMPLETE, Setup.RUN_CUT, Setup.RUN_FOREIGN):
        shutil.copytree(_template_run("case2_36kmh"), folder / "run")
        if setup is Setup.RUN_INCOMPLETE:
            (folder / "run" / "INCOMPLETE").write_text("")
        elif setup is Setup.RUN_CUT:
            lines = (folder / "run" / "timeseries.csv").read_text().splitlines(keepends=True)
            (folder / "run" / "timeseries.csv").write_text("".join(lines[: len(lines) // 2]))
        elif setup is Setup.RUN_FOREIGN:
            shutil.copy(_template_run("case1_72kmh") / "fcd.xml", folder / "run" / "fcd.xml")
    elif setup is Setup.PLUGINS:
        (folder / "plugins.py").write_text(PLUGINS, encoding="utf-8")
    elif setup is Setup.ESCAPING_NAME:
        (folder / "escape.toml").write_text('name = "../../../escaped"\n', encoding="utf-8")
    elif setup is Setup.NUL_NAME:
        (folder / "nul.toml").write_text('name = "a/b\\u0000c"\n', encoding="utf-8")
    elif setup is Setup.USER_ROAD:
        user_road(folder)
    elif setup is Setup.NO_DISPLAY:
        saved = {k: os.environ.pop(k) for k in ("DISPLAY", "WAYLAND_DISPLAY")
                 if k in os.environ}
        try:
            yield
        finally:
            os.environ.update(saved)
        return
    yield


USER_ROUTES = """<routes>
    <vType id="truck" length="12.0" maxSpeed="22.0" sigma="0"/>
    <route id="r" edges="main"/>
    <vehicle id="truck1" type="truck" route="r" depart="0" departLane="0" departPos="320"/>
</routes>
"""


def user_road(folder: Path) -> None:
    """:attr:`Setup.USER_ROAD`: the user's files in ``folder / "user"`` and the scenarios
    naming them by absolute path."""
    user = folder / "user"
    user.mkdir()
    edges = '<edges><edge id="main" from="a" to="b" numLanes="3" speed="33.33"/></edges>'
    if "user_road" not in _TEMPLATES:  # netconvert once per process
        sources = Path(tempfile.mkdtemp(prefix="bad_inputs_user_"))
        (sources / "my.nod.xml").write_text('<nodes><node id="a" x="0" y="0"/>'
                                            '<node id="b" x="3000" y="0"/></nodes>')
        (sources / "my.edg.xml").write_text(edges)
        _TEMPLATES["user_road"] = build_network(sources, sources, "my")
    shutil.copy(_TEMPLATES["user_road"], user / "my.net.xml")
    (user / "good.rou.xml").write_text(USER_ROUTES)
    (user / "broken.rou.xml").write_text("<routes><vehicle id=")
    (user / "badedge.rou.xml").write_text(
        '<routes><vehicle id="v" depart="0"><route edges="main nowhere"/></vehicle></routes>')
    (user / "parked.rou.xml").write_text(
        '<routes><vehicle id="p1" depart="0" departPos="100" departSpeed="0">'
        '<route edges="main"/></vehicle></routes>')
    (user / "notnet.net.xml").write_text("<net><edge")
    (folder / "user.toml").write_text(
        f'[road]\nnetwork = "{user / "my.net.xml"}"\nroutes = "good.rou.xml"\n'
        'trigger = "slower_vehicle"\n[simulation]\ntrigger_gap = 60.0\n', encoding="utf-8")
    (folder / "notnet.toml").write_text(f'[road]\nnetwork = "{user / "notnet.net.xml"}"\n',
                                        encoding="utf-8")


_TEMPLATES: dict[str, Path] = {}


def _template_run(scenario: str) -> Path:
    """A short real run of ``scenario`` with its FCD trace, made once per process."""
    if scenario not in _TEMPLATES:
        folder = Path(tempfile.mkdtemp(prefix="bad_inputs_run_")) / scenario
        code = main(["run", "--scenario", scenario, "--out", str(folder), "--no-figures",
                     "--set", "simulation.duration=0.5"])
        if code != 0:
            raise CannotPrepare(f"the template run of {scenario} failed (exit {code})")
        _TEMPLATES[scenario] = folder
    return _TEMPLATES[scenario]


PLUGINS = """
from sumo_lc.controllers import ControllerSummary, EgoModel


class StepNone:
    ego_model = EgoModel.SUMO_SL2015

    def reset(self, setup):
        pass

    def step(self, obs):
        return None

    def summary(self):
        return ControllerSummary()

"""


# ------------------------------------------------------------------------------ the table


def _cell(text: str) -> str:
    return text.replace("|", "\\|")


def markdown() -> str:
    """The text of ``docs/bad-input.md``."""
    lines = [
        "# Bad input",
        "",
        "What `sumo-lc` refuses, and how: one line on stderr (`sumo-lc: error: ...` naming the",
        "file, key or value and what is allowed) and a non-zero exit code, before any",
        "simulation runs. Generated from the test cases (`tests/cli/bad_inputs.py`, run by",
        "`tests/cli/test_bad_inputs.py`): `python -m tests.cli.bad_inputs > docs/bad-input.md`.",
        "Exit codes: 1 failed rows remain (or rows could not be written), 2 bad input.",
        "",
        "| command | given | the line says (excerpt) | exit |",
        "|---|---|---|---|",
    ]
    for case in CASES:
        given = f"`{case.setup.value}`" if case.setup.value and case.setup in (
            Setup.NOT_UTF8, Setup.A_FILE, Setup.READ_ONLY, Setup.ESCAPING_NAME,
            Setup.NUL_NAME, Setup.A_FOLDER, Setup.A_FIFO, Setup.A_LINK_LOOP) else case.setup.value
        lines.append(f"| `{_cell(case.command)}` | {_cell(given)} | {_cell(case.message)} | "
                     f"{case.exit_code} |")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    sys.stdout.write(markdown())
