"""``sumo-lc report``: a sweep folder's tables, paired comparisons, plots and report.html.

Reads the folder through :class:`~sumo_lc.sweep.store.SweepStore` and hands DataFrames and
texts to :mod:`sumo_lc.report`; imports no solver and no SUMO, so that it starts quickly.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from sumo_lc.cli.folders import OutputFolderError, prepare_out_folder
from sumo_lc.cli.main import MAX_RESAMPLES
from sumo_lc.errors import SumoLcError
from sumo_lc.sweep.spec import (
    SweepError,
)
from sumo_lc.sweep.store import (
    COMMAND_TXT,
    SCENARIOS_DIR,
    SWEEP_JSON,
    SweepStore,
)

SWEEPS_DIR = Path("results") / "sweeps"
EXIT_INTERRUPTED = 130
EXIT_JOBS_FAILED = 1


class ReportWriteError(SumoLcError):
    """The report cannot be written into its folder (read-only, disk full)."""


def _read_text(path: Path) -> str | None:
    """The text of a sweep folder's file; ``None`` (with one warning line) if it cannot be
    read: a damaged description must not keep the report from the rows."""
    try:
        return path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as err:
        _warn(f"{path}: cannot read ({err}); the report goes without it")
        return None


def _warn(message: str) -> None:
    print(f"sumo-lc: warning: {message}", file=sys.stderr, flush=True)


def sweep_description(store: SweepStore) -> list[str]:
    """What the sweep covered, from its ``sweep.json`` (nothing if there is none, or if it is
    damaged: then one warning line)."""
    path = store.root / SWEEP_JSON
    text = _read_text(path) if path.is_file() else None
    if text is None:
        return []
    try:
        spec = json.loads(text)
        return [f"Scenarios {', '.join(spec['scenarios'])}; seeds {spec['seeds']} "
                f"({spec['n_seeds']}); controllers {', '.join(spec['controllers'])}; "
                f"{spec['n_jobs']} jobs."]
    except (ValueError, TypeError, KeyError) as err:
        _warn(f"{path}: not a sweep description ({type(err).__name__}: {err}); "
              "the report goes without it")
        return []


def completeness(store: SweepStore, n_rows: int) -> str:
    """What a report of ``n_rows`` rows leaves out: the sweep is still running, or holds
    fewer rows than its ``sweep.json`` has jobs (empty when neither)."""
    words = []
    if store.running():
        words.append("the sweep is still running in this folder")
    path = store.root / SWEEP_JSON
    text = _read_text(path) if path.is_file() else None
    try:
        n_jobs = int(json.loads(text)["n_jobs"]) if text else None
    except (ValueError, TypeError, KeyError):
        n_jobs = None
    if n_jobs is not None and n_rows < n_jobs:
        words.append(f"{n_rows} of its {n_jobs} jobs have a row ({n_jobs - n_rows} missing: "
                     "rerun the sweep command to finish it)")
    return "; ".join(words)


def sweep_command_lines(store: SweepStore) -> list[str]:
    """Every timestamped command line of ``command.txt`` (none if there is no such file)."""
    path = store.root / COMMAND_TXT
    text = _read_text(path) if path.is_file() else None
    return [] if text is None else [line for line in text.splitlines() if line.strip()]


def sweep_scenarios(store: SweepStore) -> dict[str, str]:
    """Resolved scenario of every scenario x grid point: file stem -> TOML text."""
    folder = store.root / SCENARIOS_DIR
    texts = {p.stem: _read_text(p) for p in sorted(folder.glob("*.toml"))}
    return {stem: text for stem, text in texts.items() if text is not None}


def cmd_report(args: argparse.Namespace) -> int:
    """Aggregate a sweep folder into summary.csv, summary.md, paired.csv and plots.

    The folder is read here (rows merged into ``runs.csv`` by the store, or in memory in a
    read-only folder); ``sumo_lc.report`` only receives the table and texts. A report that
    cannot be written (read-only folder, disk full) ends with one line naming the file.
    """
    # Imported here, not at the top: matplotlib (report.plots) is only needed by this command.
    from sumo_lc.report.output import write_report
    from sumo_lc.report.tables import build_report

    if not 0 <= args.bootstrap_seed < 2**32:
        raise SweepError(f"--bootstrap-seed {args.bootstrap_seed}: expected an integer in "
                         "[0, 2^32 - 1]")
    if not 1 <= args.bootstrap_resamples <= MAX_RESAMPLES:
        raise SweepError(f"--bootstrap-resamples {args.bootstrap_resamples}: expected an "
                         f"integer in [1, {MAX_RESAMPLES:,}] (the interval settles long before; "
                         "each resample is held in memory)")
    sweep_dir = Path(args.sweep_dir)
    if not sweep_dir.is_dir():
        raise SweepError(f"{sweep_dir}: no such sweep folder")
    out = args.out if args.out is not None else sweep_dir
    option = "--out" if args.out is not None else "SWEEP_DIR"
    if (args.out is not None and (Path(out) / SWEEP_JSON).is_file()
            and Path(out).resolve() != sweep_dir.resolve()):
        raise SweepError(f"--out {out}: is another sweep's folder (it holds {SWEEP_JSON}): the "
                         f"report of {sweep_dir} would overwrite that sweep's report; choose "
                         "another folder")
    try:  # a read-only folder: one line before the report is computed
        prepare_out_folder(out, option)
    except OutputFolderError as err:
        if args.out is not None:
            raise
        raise OutputFolderError(f"{err}; write the report elsewhere with --out DIR") from None
    store = SweepStore(sweep_dir)
    runs = store.load_runs()
    report = build_report(runs, seed=args.bootstrap_seed,
                          n_resamples=args.bootstrap_resamples)
    partial = completeness(store, len(runs))
    if partial:  # with the report's files, on stdout: stderr is for what went wrong
        print(f"partial: {partial}")
    try:
        written = write_report(report, out, title=f"Sweep report: {sweep_dir.name}",
                               description=[*([f"Partial: {partial}."] if partial else []),
                                            *sweep_description(store)],
                               command_lines=sweep_command_lines(store),
                               scenarios=sweep_scenarios(store), plots=not args.no_plots)
    except OSError as err:
        where = err.filename if isinstance(err.filename, str) and err.filename else out
        raise ReportWriteError(f"{where}: cannot write the report: "
                               f"{err.strerror or err}") from None
    for path in written:
        print(path)
    for line in report.unpaired:
        print(f"missing pairs: {line}")
    return 0
