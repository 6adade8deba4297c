"""The ``sumo-lc sweep`` and ``sumo-lc report`` subcommands.

``cli.build_parser`` calls :func:`add_commands` with its subparsers. Handlers return the
exit code: 0 done, 1 some jobs failed (their rows say why), 130 interrupted (finished rows
kept; rerun the same command with the same ``--out`` to resume). User errors raise
:class:`~sumo_lc.errors.SumoLcError` subclasses.
"""

from __future__ import annotations

import argparse
import datetime as dt
import json
import os
import shlex
import signal
import sys
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from sumo_lc.sweep.runner import run_sweep
from sumo_lc.sweep.spec import (
    DEFAULT_CONTROLLERS,
    SweepError,
    SweepSpec,
    parse_grid_axis,
    parse_seeds,
    plan_sweep,
)
from sumo_lc.sweep.store import COMMAND_TXT, SCENARIOS_DIR, SWEEP_JSON, SweepStore

SWEEPS_DIR = Path("results") / "sweeps"
EXIT_INTERRUPTED = 130
EXIT_JOBS_FAILED = 1


def sweep_folder(out: str | None, scenarios: list[str], now: dt.datetime | None = None) -> Path:
    """``--out``: a path (contains '/') as given, a bare name under results/sweeps/; without
    it, ``results/sweeps/<scenarios>_<UTC timestamp>``."""
    if out:
        return Path(out) if (os.sep in out or "/" in out) else SWEEPS_DIR / out
    stamp = (now or dt.datetime.now(dt.UTC)).strftime("%Y%m%d-%H%M%S")
    names = "+".join(Path(s).stem for s in scenarios)
    return SWEEPS_DIR / f"{names}_{stamp}"


def _command_line(args: argparse.Namespace, out: Path) -> list[str]:
    cmd = ["sumo-lc", "sweep"]
    for s in args.scenarios:
        cmd += ["--scenario", s]
    cmd += ["--seeds", args.seeds]
    for c in args.controllers or []:
        cmd += ["--controller", c]
    for g in args.grid:
        cmd += ["--grid", g]
    for o in args.overrides:
        cmd += ["--set", o]
    cmd += ["--jobs", str(args.jobs), "--executor", args.executor]
    if args.scheduler:
        cmd += ["--scheduler", args.scheduler]
    cmd += ["--out", str(out)]
    if args.retry_failed:
        cmd.append("--retry-failed")
    return cmd


def _executor(args: argparse.Namespace) -> Any:
    if args.scheduler and args.executor != "dask":
        raise SweepError("--scheduler is for --executor dask")
    if args.executor == "dask":
        from sumo_lc.sweep.dask_executor import DaskExecutor

        return DaskExecutor(args.scheduler, args.jobs)
    from sumo_lc.sweep.local_executor import LocalExecutor

    return LocalExecutor(args.jobs)


@contextmanager
def _sigterm_as_interrupt() -> Iterator[None]:
    """Treat SIGTERM (batch schedulers, ``kill``) like Ctrl-C while the sweep runs."""

    def interrupt(signum: int, frame: object) -> None:
        raise KeyboardInterrupt

    if threading.current_thread() is not threading.main_thread():
        yield  # signal handlers can only be set from the main thread
        return
    previous = signal.signal(signal.SIGTERM, interrupt)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def cmd_sweep(args: argparse.Namespace) -> int:
    """Validate the whole sweep, then run its missing jobs into the sweep folder."""
    spec = SweepSpec(
        scenarios=tuple(args.scenarios), seeds=parse_seeds(args.seeds),
        controllers=tuple(args.controllers or DEFAULT_CONTROLLERS),
        grid=tuple(parse_grid_axis(g) for g in args.grid), overrides=tuple(args.overrides))
    plan = plan_sweep(spec)
    executor = _executor(args)
    out = sweep_folder(args.out, args.scenarios)
    store = SweepStore(out)
    store.prepare(plan, _command_line(args, out))
    print(f"sweep folder {out}: {len(plan.jobs)} jobs ({len(plan.cases)} scenario x grid "
          f"point(s), {len(spec.controllers)} controller(s), {len(spec.seeds)} seed(s)) on "
          f"{args.executor} with {args.jobs} worker(s)", file=sys.stderr)
    with _sigterm_as_interrupt():
        outcome = run_sweep(plan, executor, store, retry_failed=args.retry_failed,
                            progress=None if args.progress == "auto" else args.progress == "on")
    print(f"{outcome.ran} run, {outcome.skipped} already done, {outcome.failed} failed, "
          f"{outcome.missing} missing; {outcome.wall_time_s:.1f} s; rows in {store.runs_csv}")
    if outcome.interrupted:
        resume = shlex.join(_command_line(args, out))
        print(f"sumo-lc: interrupted; finished rows are kept. Resume with: {resume}",
              file=sys.stderr)
        return EXIT_INTERRUPTED
    if outcome.failed:
        print(f"sumo-lc: {outcome.failed} job(s) failed (status=failed, see 'error' in "
              f"runs.csv); rerun with --retry-failed to try them again", file=sys.stderr)
        return EXIT_JOBS_FAILED
    return 0


def sweep_description(store: SweepStore) -> list[str]:
    """What the sweep covered, from its ``sweep.json`` (nothing if there is none)."""
    path = store.root / SWEEP_JSON
    if not path.is_file():
        return []
    spec = json.loads(path.read_text(encoding="utf-8"))
    return [f"Scenarios {', '.join(spec['scenarios'])}; seeds {spec['seeds']} "
            f"({spec['n_seeds']}); controllers {', '.join(spec['controllers'])}; "
            f"{spec['n_jobs']} jobs."]


def sweep_command_lines(store: SweepStore) -> list[str]:
    """Every timestamped command line of ``command.txt`` (none if there is no such file)."""
    path = store.root / COMMAND_TXT
    if not path.is_file():
        return []
    return [line for line in path.read_text(encoding="utf-8").splitlines() if line.strip()]


def sweep_scenarios(store: SweepStore) -> dict[str, str]:
    """Resolved scenario of every scenario x grid point: file stem -> TOML text."""
    folder = store.root / SCENARIOS_DIR
    return {p.stem: p.read_text(encoding="utf-8") for p in sorted(folder.glob("*.toml"))}


def cmd_report(args: argparse.Namespace) -> int:
    """Aggregate a sweep folder into summary.csv, summary.md, paired.csv and plots.

    The folder is read here (rows merged into ``runs.csv`` by the store); ``sumo_lc.report``
    only receives the table and texts.
    """
    # Imported here, not at the top: matplotlib (report.plots) is only needed by this command.
    from sumo_lc.report.output import write_report
    from sumo_lc.report.tables import build_report

    sweep_dir = Path(args.sweep_dir)
    if not sweep_dir.is_dir():
        raise SweepError(f"{sweep_dir}: no such sweep folder")
    store = SweepStore(sweep_dir)
    report = build_report(store.load_runs(), seed=args.bootstrap_seed,
                          n_resamples=args.bootstrap_resamples)
    written = write_report(report, args.out if args.out is not None else sweep_dir,
                           title=f"Sweep report: {sweep_dir.name}",
                           description=sweep_description(store),
                           command_lines=sweep_command_lines(store),
                           scenarios=sweep_scenarios(store), plots=not args.no_plots)
    for path in written:
        print(path)
    return 0


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"{value} is not >= 1")
    return value


def add_commands(subparsers: Any) -> None:
    """Register ``sweep`` and ``report`` on the ``sumo-lc`` subparsers."""
    p = subparsers.add_parser(
        "sweep", help="run many co-simulations over seeds, grid points and controllers",
        description="One job = scenario x grid point x controller x seed. Rows are written "
                    "durably as jobs finish; rerunning with the same --out resumes.")
    p.add_argument("--scenario", dest="scenarios", action="append", required=True,
                   metavar="NAME|PATH", help="scenario (repeatable)")
    p.add_argument("--seeds", required=True, metavar="SEEDS",
                   help="traffic seeds: 0-999, 1,5,9 or 0-9,20-29 (simulation.seed)")
    p.add_argument("--controller", dest="controllers", action="append", metavar="NAME",
                   help=f"controller (repeatable; default {DEFAULT_CONTROLLERS[0]})")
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
                        "default results/sweeps/<scenario>_<timestamp>")
    p.add_argument("--retry-failed", action="store_true",
                   help="rerun jobs whose row says status=failed")
    p.add_argument("--progress", choices=("auto", "on", "off"), default="auto",
                   help="progress bar on stderr (auto: only on a terminal)")
    p.set_defaults(handler=cmd_sweep)

    p = subparsers.add_parser(
        "report", help="aggregate a sweep folder: summary tables, paired differences, plots")
    p.add_argument("sweep_dir", metavar="SWEEP_DIR", help="a folder made by 'sumo-lc sweep'")
    p.add_argument("--out", type=Path, metavar="DIR", help="where to write (default SWEEP_DIR)")
    p.add_argument("--no-plots", action="store_true", help="tables only")
    p.add_argument("--bootstrap-seed", type=int, default=20190101, metavar="N",
                   help="seed of the paired bootstrap (default 20190101)")
    p.add_argument("--bootstrap-resamples", type=_positive_int, default=2000, metavar="N",
                   help="bootstrap resamples (default 2000)")
    p.set_defaults(handler=cmd_report)
