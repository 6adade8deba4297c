"""The ``sumo-lc sweep`` and ``sumo-lc report`` handlers (the parser is in
:mod:`sumo_lc.cli.main`).

Handlers return the exit code: 0 done, 1 failed rows remain (their rows say why;
``--retry-failed`` reruns them) or rows could not be written (disk full), 130 interrupted
(finished rows kept; rerun the same command with the same ``--out`` to resume). User errors
raise :class:`~sumo_lc.errors.SumoLcError` subclasses.
"""

from __future__ import annotations

import argparse
import hashlib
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

from sumo_lc.cli.folders import prepare_out_folder
from sumo_lc.errors import SumoLcError
from sumo_lc.sweep.runner import run_sweep
from sumo_lc.sweep.spec import (
    DEFAULT_CONTROLLERS,
    SweepError,
    SweepSpec,
    parse_grid_axis,
    parse_seeds,
    plan_sweep,
)
from sumo_lc.sweep.store import (
    SweepStorageError,
    SweepStore,
)

SWEEPS_DIR = Path("results") / "sweeps"
EXIT_INTERRUPTED = 130
EXIT_JOBS_FAILED = 1


class ReportWriteError(SumoLcError):
    """The report cannot be written into its folder (read-only, disk full)."""


def sweep_folder(out: str | None, spec: SweepSpec) -> Path:
    """``--out``: a path (contains '/') as given, a bare name under results/sweeps/; without
    it, ``results/sweeps/<scenarios>_<digest of the sweep's content>`` (scenarios, seeds,
    controllers, grid, overrides), so that the same command resumes in the same folder."""
    if out:
        return Path(out) if (os.sep in out or "/" in out) else SWEEPS_DIR / out
    content = json.dumps(spec.to_json(), sort_keys=True, default=str)
    digest = hashlib.sha256(content.encode()).hexdigest()[:10]
    names = "+".join(Path(s).stem for s in spec.scenarios)
    return SWEEPS_DIR / f"{names}_{digest}"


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


def _executor(args: argparse.Namespace, jobs: int) -> Any:
    if args.scheduler and args.executor != "dask":
        raise SweepError("--scheduler is for --executor dask")
    if args.executor == "dask":
        from sumo_lc.sweep.dask_executor import DaskExecutor

        return DaskExecutor(args.scheduler, jobs)
    from sumo_lc.sweep.local_executor import LocalExecutor

    return LocalExecutor(jobs)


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
    """Validate the whole sweep, lock its folder, then run its missing jobs into it.

    Exit codes: 0 every job done and ok; 1 failed rows remain (new or kept from an earlier
    call: ``--retry-failed`` reruns them) or a row could not be written (disk full); 2 bad
    input, an unusable ``--out`` or a folder in use by another sweep; 130 interrupted.
    """
    spec = SweepSpec(
        scenarios=tuple(args.scenarios), seeds=parse_seeds(args.seeds),
        controllers=tuple(args.controllers or DEFAULT_CONTROLLERS),
        grid=tuple(parse_grid_axis(g) for g in args.grid), overrides=tuple(args.overrides))
    plan = plan_sweep(spec)
    cores = os.cpu_count() or 1
    workers = max(1, min(args.jobs, len(plan.jobs)))
    if args.executor == "local" and args.jobs > cores:
        print(f"sumo-lc: note: --jobs {args.jobs} is more than the {cores} core(s): workers "
              "beyond the cores share them, no faster and about 150 MB each (a SUMO and a "
              f"solver); this sweep starts {workers}", file=sys.stderr)
    executor = _executor(args, workers if args.executor == "local" else args.jobs)
    out = prepare_out_folder(sweep_folder(args.out, spec))
    store = SweepStore(out)
    command = _command_line(args, out)
    with store.locked(command):
        store.prepare(plan, command)
        if len(spec.seeds) > 1:
            for case in plan.cases:
                # the user's route files are SUMO's to draw from its seed
                if not (case.scenario.traffic.random_elements or case.scenario.road.routes):
                    print(f"note: scenario {case.scenario_name} ({case.grid.grid_id}) "
                          f"has no random element: its {len(spec.seeds)} seeds are one run "
                          "repeated (the report marks it seed-invariant)", file=sys.stderr)
        added = [c for c in plan.spec.controllers if c not in spec.controllers]
        if added:
            print(f"note: {', '.join(added)} run(s) the controller(s) sumo_lc drives in "
                  "sumo-lc2013's traffic world too, so that each pairs with it on every seed",
                  file=sys.stderr)
        print(f"sweep folder {out}: {len(plan.jobs)} jobs ({len(plan.cases)} scenario x grid "
              f"point(s), {len(plan.spec.controllers)} controller(s), {len(spec.seeds)} seed(s)) "
              "on "
              f"{args.executor} with {workers if args.executor == 'local' else args.jobs} "
              "worker(s)", file=sys.stderr)
        with _sigterm_as_interrupt():
            outcome = run_sweep(plan, executor, store, retry_failed=args.retry_failed,
                                progress=None if args.progress == "auto"
                                else args.progress == "on")
    kept = f" ({outcome.failed_kept} of them failed)" if outcome.failed_kept else ""
    print(f"{outcome.ran} run, {outcome.skipped} already done{kept}, {outcome.failed} failed, "
          f"{outcome.missing} missing; {outcome.wall_time_s:.1f} s; rows in {store.runs_csv}")
    if outcome.storage_error:
        print(f"sumo-lc: error: {outcome.storage_error}", file=sys.stderr)
        return SweepStorageError.exit_code
    if outcome.interrupted:
        resume = shlex.join(_command_line(args, out))
        print(f"sumo-lc: interrupted; finished rows are kept. Resume with: {resume}",
              file=sys.stderr)
        return EXIT_INTERRUPTED
    if outcome.failed_rows:
        new = f"{outcome.failed} in this run" if outcome.failed else "none in this run"
        print(f"sumo-lc: {outcome.failed_rows} failed row(s) remain ({new}; status=failed, "
              "see 'error' in runs.csv); rerun with --retry-failed to run them again",
              file=sys.stderr)
        return EXIT_JOBS_FAILED
    return 0
