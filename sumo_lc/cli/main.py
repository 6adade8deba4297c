"""The ``sumo-lc`` command line: the parser, and dispatch to each command's handler.

The parser is built from light modules only; a command's handler module (which may import
the planner, CasADi or SUMO) is imported when that command runs, so that ``sumo-lc --help``,
``list`` and ``keys`` start quickly. Errors the user can fix
(:class:`~sumo_lc.errors.SumoLcError`) print one line and exit non-zero, without a traceback.
"""

from __future__ import annotations

import argparse
import contextlib
import errno
import importlib
import os
import signal
import sys
import threading
import warnings
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import Any, NoReturn

from sumo_lc.errors import SumoLcError

Handler = Callable[[argparse.Namespace], int]


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"{value} is not >= 1")
    return value


MAX_RESAMPLES = 100_000
"""Most bootstrap resamples a report draws: the interval's digits settle long before, and a
resample per pair and KPI held in memory at once grows with it (10^9: tens of GiB)."""


def _command(sub: argparse._SubParsersAction, name: str, handler: str,
             **kwargs: Any) -> argparse.ArgumentParser:
    """A subcommand whose handler is ``module:function``, imported when the command runs."""
    p = sub.add_parser(name, **kwargs)
    p.set_defaults(handler=handler)
    return p


def build_parser() -> argparse.ArgumentParser:
    """The ``sumo-lc`` parser.

    Its helpers (the scenario options, the controller registry: numpy, the scenario loader)
    are imported here, not at the top of the module: the console script imports this module
    before :func:`main` runs, and a Ctrl-C during that import could only end in a traceback.
    Imported here, inside :func:`main`'s ``try``, it ends in one line and exit code 130.
    """
    from sumo_lc.cli.scenario_args import add_scenario_args
    from sumo_lc.controllers.registry import BUILTIN_NAMES, DEFAULT_CONTROLLER

    controller_help = (f"who drives the ego: {', '.join(BUILTIN_NAMES)}, or your own as "
                        "package.module:ClassName (see docs/controllers.md)")
    parser = argparse.ArgumentParser(
        prog="sumo-lc",
        description="Lane-change collision avoidance (cubic 3-D Bezier, Chen et al. 2019): "
                    "plan, track with MPC, co-simulate in SUMO.")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    _command(sub, "list", "sumo_lc.cli.scenarios:cmd_list", help="list the available scenarios",
             description="The shipped scenarios (scenarios/*.toml), one a line: the name that "
                         "--scenario takes and what it describes. --scenario also takes the "
                         "path of your own TOML file.")
    p = _command(sub, "keys", "sumo_lc.cli.scenarios:cmd_keys",
                 help="document every scenario key (default, unit, range)",
                 description="Every key a scenario file or --set KEY=VALUE takes, with its "
                             "default, SI unit, allowed range and meaning.")
    p.add_argument("--page", action="store_true",
                   help="the documentation's page: shipped scenarios and keys (docs/scenarios.md)")

    p = _command(sub, "plan", "sumo_lc.cli.plan:cmd_plan",
                 help="plan a scenario's manoeuvre (no simulation)",
                 description="Plan the scenario's lane change as the paper does (GA for the "
                             "end point, SQP for the speeds) from its situation alone (no "
                             "SUMO, no MPC) and print the plan; --plot draws Fig. 1-3.")
    add_scenario_args(p)
    p.add_argument("--json", action="store_true", help="print the plan as one JSON object")
    p.add_argument("--plot", type=Path, metavar="FILE.png",
                   help="draw Fig. 1-3 (3-D curve, XY path, speed over X)")

    p = _command(sub, "run", "sumo_lc.cli.run:cmd_run",
                 help="co-simulate a scenario in SUMO (the main job)",
                 description="Run the scenario in SUMO with one controller driving the ego "
                             "and write the run folder: timeseries.csv, kpis.csv, the resolved "
                             "scenario.toml (which repeats the run), SUMO's outputs, a replay "
                             "config and run.png; the KPIs are printed.")
    add_scenario_args(p)
    p.add_argument("--seed", type=int, help="SUMO and traffic seed (simulation.seed)")
    p.add_argument("--controller", metavar="NAME",
                   help=controller_help + " (default: the scenario's simulation.controller, "
                                          f"{DEFAULT_CONTROLLER} unless it says otherwise)")
    p.add_argument("--out", type=Path, metavar="DIR",
                   help="run folder (default: results/<scenario>/<timestamp>-...)")
    p.add_argument("--gui", action="store_true",
                   help="run in sumo-gui (needs a display), with the plan drawn")
    p.add_argument("--no-figures", action="store_true",
                   help="write the numbers only (no run.png / plan.png, no matplotlib)")
    p.add_argument("--animate", action="store_true",
                   help="also write run.mp4 (as 'sumo-lc animate' does)")

    p = _command(sub, "animate", "sumo_lc.cli.animate:cmd_animate",
                 help="an MP4 (and GIF) of a run, from its folder's files",
                 description="Bird's-eye view following the ego (every vehicle within 200 m, "
                             "the reference, the plan and its safety circle where there is "
                             "one), a time/speed/phase overlay and a strip of a_y, speed and "
                             "gaps with a cursor; written into the run folder as run.mp4.")
    p.add_argument("run_dir", type=Path, metavar="RUN_DIR",
                   help="a folder made by 'sumo-lc run' (needs its fcd.xml)")
    p.add_argument("--gif", action="store_true",
                   help="also write run.gif (at most 10 fps, 640x360)")
    p.add_argument("--fps", type=float, default=25.0, metavar="N",
                   help="frames per second of the MP4 (default 25)")
    p.add_argument("--speed", type=float, default=1.0, metavar="X",
                   help="playback speed, 1 = real time (default), 0.5 = half speed")
    p.add_argument("--still", type=float, metavar="SECONDS",
                   help="also write the frame at this simulation time as still-<T>s.png")

    p = _command(sub, "plot-family", "sumo_lc.cli.plan:cmd_plot_family",
                 help="draw Fig. 5, 8, 9 (families of plans)",
                 description="Plan the scenario's manoeuvre over families of situations "
                             "(the paper's Fig. 5, 8 and 9) and draw them in one figure.")
    add_scenario_args(p)
    p.add_argument("--out", type=Path, default=Path("plan_family.png"), metavar="FILE.png",
                   help="the figure file, its format from the extension (default "
                        "plan_family.png in the current folder; a folder given gets "
                        "plan_family.png inside it; the folder must exist)")

    p = _command(sub, "track", "sumo_lc.cli.track:cmd_track",
                 help="plan, then track both speed modes with MPC on the plant (no SUMO)",
                 description="Plan the scenario's manoeuvre with variable and with constant "
                             "speed (planner.velocity_mode is overridden), track each with the "
                             "MPC on the vehicle plant on a clear road, and write "
                             "timeseries.csv, kpis.csv, scenario.toml and tracking.png (the "
                             "paper's Fig. 10/11).")
    add_scenario_args(p)
    p.add_argument("--out", type=Path, metavar="DIR",
                   help="output folder (default results/<scenario>/track-<YYYYmmdd-HHMMSS>)")

    p = _command(sub, "sweep", "sumo_lc.cli.sweep:cmd_sweep",
                 help="run many co-simulations over seeds, grid points and controllers",
                 description="One job = scenario x grid point x controller x seed. Rows are "
                             "written durably as jobs finish; rerunning with the same --out "
                             "resumes.")
    p.add_argument("--scenario", dest="scenarios", action="append", required=True,
                   metavar="NAME|PATH", help="scenario (repeatable)")
    p.add_argument("--seeds", required=True, metavar="SEEDS",
                   help="traffic seeds: 0-999, 1,5,9 or 0-9,20-29 (simulation.seed)")
    p.add_argument("--controller", dest="controllers", action="append", metavar="NAME",
                   help=controller_help + f" (repeatable; default {DEFAULT_CONTROLLER})")
    p.add_argument("--grid", action="append", default=[], metavar="KEY=V1,V2,...",
                   help="sweep a scenario key, e.g. traffic.flow_lane1_vph=0,600,1200 "
                        "(repeatable: cartesian product)")
    p.add_argument("--set", dest="overrides", action="append", default=[],
                   metavar="KEY=VALUE", help="fixed override for every job (repeatable)")
    p.add_argument("--jobs", type=_positive_int, default=os.cpu_count() or 1, metavar="N",
                   help="worker processes (default: the number of cores)")
    p.add_argument("--executor", choices=("local", "dask"), default="local",
                   help="local process pool, or a Dask cluster (pip install 'sumo-lc[dask]')")
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help="Dask scheduler, e.g. tcp://10.0.0.1:8786 (default: a LocalCluster)")
    p.add_argument("--out", metavar="DIR",
                   help="sweep folder (a bare name goes under results/sweeps/); "
                        "default results/sweeps/<scenarios>_<digest of the sweep's content>, so "
                        "that the same command resumes")
    p.add_argument("--retry-failed", action="store_true",
                   help="rerun jobs whose row says status=failed")
    p.add_argument("--progress", choices=("auto", "on", "off"), default="auto",
                   help="progress bar on stderr (auto: only on a terminal)")

    p = _command(sub, "report", "sumo_lc.cli.report:cmd_report",
                 help="aggregate a sweep folder: summary tables, paired differences, plots",
                 description="Read a sweep folder's rows and write summary.csv / summary.md "
                             "(rates with Wilson intervals, KPI statistics per scenario, grid "
                             "point and controller), paired.csv (differences on the same seeds "
                             "in the same traffic world, with bootstrap intervals), the plots "
                             "and report.html.")
    p.add_argument("sweep_dir", metavar="SWEEP_DIR", help="a folder made by 'sumo-lc sweep'")
    p.add_argument("--out", type=Path, metavar="DIR", help="where to write (default SWEEP_DIR)")
    p.add_argument("--no-plots", action="store_true", help="tables only")
    p.add_argument("--bootstrap-seed", type=int, default=20190101, metavar="N",
                   help="seed of the paired bootstrap, 0 to 2^32 - 1 (default 20190101)")
    p.add_argument("--bootstrap-resamples", type=int, default=2000, metavar="N",
                   help=f"bootstrap resamples, 1 to {MAX_RESAMPLES:,} (default 2000)")
    p = sub.add_parser(
        "cache", help="inspect or empty the MPC solver cache",
        description="The MPC's QP function is built (and its QP data compiled to C, in the "
                    "background the first time) once per machine and settings, then loaded "
                    "from this cache. Its folder is $SUMO_LC_CACHE_DIR/mpc, else "
                    "$XDG_CACHE_HOME/sumo-lc/mpc, else ~/.cache/sumo-lc/mpc; "
                    "SUMO_LC_MPC_CODEGEN=0 turns the C compilation off, "
                    "SUMO_LC_MPC_COMPILE=now makes the first run wait for it.")
    actions = p.add_subparsers(dest="cache_command", required=True, metavar="ACTION")
    _command(actions, "info", "sumo_lc.cli.cache:cmd_cache_info",
             help="print the cache folder, its entries and size")
    _command(actions, "clear", "sumo_lc.cli.cache:cmd_cache_clear",
             help="remove every file of the cache")
    return parser


def _handler(path: str) -> Handler:
    module, _, name = path.partition(":")
    return getattr(importlib.import_module(module), name)


@contextlib.contextmanager
def _interrupt_after_imports() -> Iterator[None]:
    """Hold a Ctrl-C back while modules import, then raise it.

    A KeyboardInterrupt raised inside the import machinery can land in one of its weakref
    callbacks, where Python prints "Exception ignored ... Traceback" itself; deferred to the
    end of the imports (a second at most), it ends in :func:`main`'s one line and 130.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    pressed: list[int] = []
    previous = signal.signal(signal.SIGINT, lambda signum, frame: pressed.append(signum))
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
    if pressed:
        raise KeyboardInterrupt


def _one_line_warning(message: Warning | str, category: type[Warning], filename: str,
                      lineno: int, file: object = None, line: str | None = None) -> None:
    """Print a warning as one ``sumo-lc: warning: ...`` line (``note`` for the cache's
    notices), not Python's two lines of file, line number and source."""
    text = " ".join(str(message).split()).removeprefix("sumo-lc: ")
    kind = "note" if category.__name__ == "CacheNotice" else "warning"
    print(f"sumo-lc: {kind}: {text}", file=sys.stderr)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``sumo-lc``; returns the process exit code."""
    shown, warnings.showwarning = warnings.showwarning, _one_line_warning
    try:
        return _main(argv)
    finally:
        warnings.showwarning = shown


class _Terminated(BaseException):
    """SIGTERM (``kill``, a batch scheduler) while a command runs."""


@contextlib.contextmanager
def _sigterm_ends_in_one_line() -> Iterator[None]:
    """SIGTERM raises :class:`_Terminated` (its clean-ups run, one line, exit 143); a command
    that treats it as an interrupt (the sweep) sets its own handler inside."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def terminate(signum: int, frame: object) -> None:
        raise _Terminated

    previous = signal.signal(signal.SIGTERM, terminate)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def _main(argv: Sequence[str] | None) -> int:
    try:
        with _sigterm_ends_in_one_line():
            with _interrupt_after_imports():
                args = build_parser().parse_args(argv)
                handler = _handler(args.handler)
            return handler(args)
    except SumoLcError as err:
        print(f"sumo-lc: error: {err}", file=sys.stderr)
        return err.exit_code
    except KeyboardInterrupt:
        print("sumo-lc: interrupted", file=sys.stderr)
        return 130
    except _Terminated:
        print("sumo-lc: terminated (SIGTERM)", file=sys.stderr)
        return 143
    except BrokenPipeError:  # the reader went away (sumo-lc list | head): not an error
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except OSError as err:
        if err.errno != errno.ENAMETOOLONG:
            raise
        name = str(err.filename or "")
        print(f"sumo-lc: error: {name[:60]}{'...' if len(name) > 60 else ''}: a file or "
              f"folder name is too long ({err.strerror}): at most 255 bytes a name",
              file=sys.stderr)
        return 2


def console() -> NoReturn:
    """The ``sumo-lc`` console script: :func:`main`, then the process ends at once with its
    exit code, without Python's teardown. Everything a command writes is closed when it
    returns (the run folder, SUMO's outputs, the sweep's store; its workers are joined, a
    solver compiling in the background is a detached process); what is left is freeing the
    interpreter's objects one by one: libsumo's, CasADi's, pandas' and matplotlib's, a few
    tenths of a second after a run with figures, all of it after the figures are written."""
    try:
        code = main()
    except SystemExit as stop:  # argparse's --help and usage errors
        code = stop.code if isinstance(stop.code, int) else (0 if stop.code is None else 2)
        if stop.code is not None and not isinstance(stop.code, int):
            print(stop.code, file=sys.stderr)
    with contextlib.suppress(BrokenPipeError):  # the reader went away after the last line
        sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)


if __name__ == "__main__":
    raise SystemExit(main())
