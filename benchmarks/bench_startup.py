"""Benchmark: start-up wall time of the ``sumo-lc`` commands, each a fresh process.

Run: ``python benchmarks/bench_startup.py`` (about a minute; ``--repeats`` sets the repeats
of the quick commands, ``--run-repeats`` those of the whole ``sumo-lc run``). Every command is
started once untimed (warm caches: the OS page cache, ``__pycache__``), then timed
``--repeats`` times, the commands taking turns repeat by repeat so that load elsewhere on the
machine hits all of them alike. Writes one markdown table to ``docs/results/startup.md``
(:func:`doc_table.write_table`): median, p90 and min [s] per command, against the goals
(``--help``/``list`` < 0.4 s, a whole run < 1.5 s, its figures within 1 s of its numbers: the
time from the printed KPIs to the end of ``sumo-lc run``, measured in the same processes).

Timed, each in a new process started with :func:`subprocess.run`:

* ``sumo-lc --help``, ``sumo-lc list``, ``sumo-lc keys``,
  ``sumo-lc plan --scenario case1_72kmh --json`` and ``python -c "import sumo_lc"``;
* a whole ``sumo-lc run --scenario case1_72kmh --out <new tmp folder>`` (plan, MPC, SUMO,
  KPIs, figures);
* baselines: ``python -c pass`` (the interpreter alone) and
  ``python -c "import casadi, libsumo, matplotlib.pyplot"`` (what a heavy start costs).

``--importtime`` also runs ``python -X importtime sumo-lc --help`` (the script that pip made)
and prints the modules that cost the most: by self time, sumo_lc's own modules by cumulative
time (what each pulls in), and the top-level packages by the sum of their self times.

``--python`` and ``--sumo-lc`` pick another install (default: this interpreter and the
``sumo-lc`` beside it), e.g. a non-editable one in a fresh venv.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import os
import platform
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path

from doc_table import options_note, write_table

SCENARIO = "case1_72kmh"
AFTER_NUMBERS = "sumo-lc run: the figures after the numbers"
"""The row of the wait for the figures: from the line ``run written to`` (the KPIs are
printed above it) to the end of ``sumo-lc run``, in the same processes as its row."""
NUMBERS_LINE = "run written to"
GOALS_S = {"sumo-lc --help": 0.4, "sumo-lc list": 0.4, "sumo-lc run": 1.5,
           "sumo-lc run --no-figures": 1.5, AFTER_NUMBERS: 1.0}
"""Wall-time goals [s] of the commands that have one (the README quotes them)."""


@dataclasses.dataclass(frozen=True)
class Command:
    """One timed command: a label and its argv (``{out}`` is replaced by a new folder)."""

    label: str
    argv: tuple[str, ...]
    baseline: bool = False
    heavy: bool = False  # repeated --run-repeats times instead of --repeats
    after_numbers: bool = False  # also times the figures after the numbers (AFTER_NUMBERS)
    cold_cache: bool = False  # an empty solver cache each time (built, not compiled, in it)


@dataclasses.dataclass(frozen=True)
class Timing:
    """Wall times [s] of the repeats of one command, and the first failure if any."""

    command: Command
    seconds: tuple[float, ...]
    error: str = ""

    @property
    def median(self) -> float:
        return statistics.median(self.seconds)

    @property
    def p90(self) -> float:
        if len(self.seconds) < 2:
            return self.seconds[0]
        return statistics.quantiles(self.seconds, n=10, method="inclusive")[-1]


def default_sumo_lc(python: Path) -> Path:
    """The ``sumo-lc`` script beside ``python`` (a venv's bin/), else the one on PATH."""
    beside = python.parent / ("sumo-lc.exe" if os.name == "nt" else "sumo-lc")
    if beside.is_file():
        return beside
    found = shutil.which("sumo-lc")
    if found is None:
        raise SystemExit("sumo-lc not found: install sumo-lc or pass --sumo-lc")
    return Path(found)


def commands(python: Path, sumo_lc: Path) -> list[Command]:
    """The timed commands, baselines first."""
    py, cli = str(python), str(sumo_lc)
    return [
        Command("python -c pass", (py, "-c", "pass"), baseline=True),
        Command("python -c 'import casadi, libsumo, matplotlib.pyplot'",
                (py, "-c", "import casadi, libsumo, matplotlib.pyplot"), baseline=True),
        Command("python -c 'import sumo_lc'", (py, "-c", "import sumo_lc")),
        Command("sumo-lc --help", (cli, "--help")),
        Command("sumo-lc list", (cli, "list")),
        Command("sumo-lc keys", (cli, "keys")),
        Command(f"sumo-lc plan --scenario {SCENARIO} --json",
                (cli, "plan", "--scenario", SCENARIO, "--json")),
        Command("sumo-lc run", (cli, "run", "--scenario", SCENARIO, "--out", "{out}"),
                heavy=True, after_numbers=True),
        Command("sumo-lc run --no-figures", (cli, "run", "--scenario", SCENARIO, "--out",
                                             "{out}", "--no-figures"), heavy=True),
        Command("sumo-lc run --no-figures, cold solver cache",
                (cli, "run", "--scenario", SCENARIO, "--out", "{out}", "--no-figures"),
                heavy=True, cold_cache=True),
    ]


def _env(cold_cache: Path | None = None) -> dict[str, str]:
    env = {**os.environ, "MPLBACKEND": "Agg"}
    env.pop("PYTHONDONTWRITEBYTECODE", None)
    if cold_cache is not None:  # the first run on a machine: build in the foreground only
        env.update(SUMO_LC_CACHE_DIR=str(cold_cache), SUMO_LC_MPC_CODEGEN="0")
    return env


def time_once(command: Command, workdir: Path, index: int) -> tuple[float, float, str]:
    """Wall time [s] of one fresh process of ``command``, the time from its line
    :data:`NUMBERS_LINE` to its end [s] (NaN when it prints none), and its error ('' when
    it passed)."""
    out = workdir / f"run_{index:03d}"
    argv = [a.replace("{out}", str(out)) for a in command.argv]
    cold = workdir / f"cache_{index:03d}" if command.cold_cache else None
    numbers = math.nan
    with tempfile.TemporaryFile("w+") as stderr:
        start = time.perf_counter()
        with subprocess.Popen(argv, cwd=workdir, env=_env(cold), stdout=subprocess.PIPE,
                              stderr=stderr, text=True) as proc:
            assert proc.stdout is not None
            for line in proc.stdout:  # read as printed: the time of the numbers' last line
                if line.startswith(NUMBERS_LINE):
                    numbers = time.perf_counter()
        end = time.perf_counter()
        stderr.seek(0)
        lines = stderr.read().strip().splitlines()
    if proc.returncode != 0:
        return end - start, math.nan, f"exit {proc.returncode}: {lines[-1] if lines else ''}"
    return end - start, end - numbers, ""


def measure(cmds: Sequence[Command], repeats: int, run_repeats: int,
            workdir: Path) -> list[Timing]:
    """Warm up each command once, then time them in turns (see the module docstring)."""
    seconds: dict[str, list[float]] = {c.label: [] for c in cmds}
    after: dict[str, list[float]] = {c.label: [] for c in cmds}
    errors: dict[str, str] = {}
    counter = 0
    for rep in range(max(repeats, run_repeats) + 1):  # repeat 0 is the untimed warm-up
        for c in cmds:
            if rep > (run_repeats if c.heavy else repeats) or c.label in errors:
                continue
            counter += 1
            elapsed, after_numbers, error = time_once(c, workdir, counter)
            if error:
                errors[c.label] = error
            elif rep > 0:
                seconds[c.label].append(elapsed)
                after[c.label].append(after_numbers)
    timings = []
    for c in cmds:
        timings.append(Timing(c, tuple(seconds[c.label]) or (math.nan,),
                              errors.get(c.label, "")))
        if c.after_numbers:
            timings.append(Timing(Command(AFTER_NUMBERS, c.argv, heavy=True),
                                  tuple(after[c.label]) or (math.nan,),
                                  errors.get(c.label, "")))
    return timings


TABLE_HEADER = ("command", "median [s]", "p90 [s]", "min [s]", "n", "goal [s]", "status")


def table_rows(timings: Sequence[Timing]) -> list[list[str]]:
    """The rows of the table of the timings (:data:`TABLE_HEADER`)."""
    rows = []
    for t in timings:
        goal = GOALS_S.get(t.command.label)
        if t.error:
            status = f"FAILED ({t.error})"
        elif t.command.baseline:
            status = "baseline"
        elif goal is None:
            status = ""
        else:
            status = "ok" if t.median < goal else "over goal"
        n = 0 if t.error else len(t.seconds)
        name = ("`sumo-lc run`: the figures after the numbers"
                if t.command.label == AFTER_NUMBERS else f"`{t.command.label}`")
        rows.append([name, f"{t.median:.3f}", f"{t.p90:.3f}",
                     f"{min(t.seconds):.3f}", str(n), "" if goal is None else str(goal),
                     status])
    return rows


@dataclasses.dataclass(frozen=True)
class ImportCost:
    """One line of ``-X importtime``: self and cumulative time [ms], nesting depth, module."""

    self_ms: float
    cumulative_ms: float
    depth: int
    module: str


def import_costs(python: Path, sumo_lc: Path, args: Sequence[str]) -> list[ImportCost]:
    """``python -X importtime <sumo-lc script> ARGS``, parsed (the script is a Python file)."""
    proc = subprocess.run([str(python), "-X", "importtime", str(sumo_lc), *args],
                          env=_env(), capture_output=True, text=True, check=False)
    costs = []
    for line in proc.stderr.splitlines():
        if not line.startswith("import time:") or "self [us]" in line:
            continue
        self_us, cum_us, name = line.removeprefix("import time:").split("|")
        depth = (len(name) - len(name.lstrip())) // 2
        costs.append(ImportCost(int(self_us) / 1e3, int(cum_us) / 1e3, depth, name.strip()))
    return costs


def import_report(costs: Sequence[ImportCost], top: int) -> str:
    """The costliest modules by self time and the top-level packages by cumulative time."""
    total = sum(c.self_ms for c in costs)
    out = [f"`-X importtime` of `sumo-lc --help`: {len(costs)} modules, "
           f"{total:.0f} ms of import in all", "",
           "| module (by self time) | self [ms] | cumulative [ms] |", "|---|---:|---:|"]
    for c in sorted(costs, key=lambda c: -c.self_ms)[:top]:
        out.append(f"| `{c.module}` | {c.self_ms:.1f} | {c.cumulative_ms:.1f} |")
    ours = [c for c in costs if c.module.split(".")[0] == "sumo_lc"]
    out += ["", "| sumo_lc module (by cumulative time: what it pulls in) | self [ms] | "
            "cumulative [ms] |", "|---|---:|---:|"]
    for c in sorted(ours, key=lambda c: -c.cumulative_ms)[:top]:
        out.append(f"| `{c.module}` | {c.self_ms:.1f} | {c.cumulative_ms:.1f} |")
    packages: dict[str, float] = {}
    for c in costs:
        top_name = c.module.split(".")[0]
        packages[top_name] = packages.get(top_name, 0.0) + c.self_ms
    out += ["", "| top-level package (sum of self times) | [ms] |", "|---|---:|"]
    for name, ms in sorted(packages.items(), key=lambda kv: -kv[1])[:top]:
        out.append(f"| `{name}` | {ms:.1f} |")
    return "\n".join(out)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=10,
                        help="timed repeats of each quick command (default 10)")
    parser.add_argument("--run-repeats", type=int, default=5,
                        help="timed repeats of the whole sumo-lc run (default 5; 0: skip it)")
    parser.add_argument("--python", type=Path, default=Path(sys.executable),
                        help="interpreter of the install to time (default: this one)")
    parser.add_argument("--sumo-lc", type=Path, default=None,
                        help="sumo-lc script to time (default: the one beside --python)")
    parser.add_argument("--importtime", action="store_true",
                        help="also print the costliest imports of sumo-lc --help")
    parser.add_argument("--top", type=int, default=15, help="rows of the import tables")
    args = parser.parse_args(argv)
    if args.repeats < 1 or args.run_repeats < 0:
        parser.error("--repeats must be >= 1 and --run-repeats >= 0")
    sumo_lc = args.sumo_lc or default_sumo_lc(args.python)
    cmds = [c for c in commands(args.python, sumo_lc) if not (c.heavy and args.run_repeats == 0)]

    print(f"python {platform.python_version()} ({args.python}), sumo-lc {sumo_lc}, "
          f"{os.cpu_count()} cpus, {platform.platform()}; fresh process per repeat, "
          f"1 untimed warm-up each\n")
    with tempfile.TemporaryDirectory(prefix="bench_startup_") as tmp:
        timings = measure(cmds, args.repeats, args.run_repeats, Path(tmp))
    write_table("startup", TABLE_HEADER, table_rows(timings),
                notes=options_note(parser, args))
    if args.importtime:
        print()
        print(import_report(import_costs(args.python, sumo_lc, ["--help"]), args.top))
    return 1 if any(t.error for t in timings) else 0


if __name__ == "__main__":
    sys.exit(main())
