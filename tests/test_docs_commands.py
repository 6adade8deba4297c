"""Every shell command in the documentation runs (README.md and docs/*.md, ```bash blocks).

A command is run through the real entry point (``sumo_lc.cli.main.main``) in a fresh working
directory, block by block in the order written (a block's later commands may read what its
earlier ones wrote); it must exit 0. A command whose trailing comment starts with ``long``
(``... # long: 1600 runs``) is not run: it takes minutes, installs something or needs a
cluster or a display. The README's two set-up lines are run by CI and by every new user; here
they are only checked to be there, unchanged. Blocks that only list, document or plan run in
the default suite; blocks that simulate or draw are ``slow``.
"""

from __future__ import annotations

import dataclasses
import re
import shlex
from pathlib import Path

import pytest

from sumo_lc.cli.main import main

REPO = Path(__file__).resolve().parents[1]
PAGES = (REPO / "README.md", *sorted((REPO / "docs").glob("*.md")))
SETUP_LINES = (
    'python3 -m venv .venv && . .venv/bin/activate && pip install -e . && '
    'sumo-lc run --scenario case1_72kmh',
    'python3 -m venv .venv && . .venv/bin/activate && pip install -e ".[test,dask]" && '
    'python -m pytest',
)
"""The README's first two lines, exactly (CI runs them in a fresh clone)."""
FAST_SUBCOMMANDS = frozenset({"list", "keys", "plan", "cache", "--help"})
"""Subcommands that simulate nothing: their blocks run in the default suite (unless they draw
a figure: ``--plot``)."""
_LONG = re.compile(r"\s#\s*long\b")
_FENCE = re.compile(r"^```(\w*)\s*$")


@dataclasses.dataclass(frozen=True)
class Command:
    """One shell command of a page: its text (continuation lines joined) and where it is."""

    text: str
    page: str
    line: int

    @property
    def long(self) -> bool:
        return bool(_LONG.search(self.text))

    def argvs(self) -> list[list[str]]:
        """The command split into its ``&&``-joined programs."""
        out: list[list[str]] = [[]]
        for word in shlex.split(self.text, comments=True):
            if word == "&&":
                out.append([])
            else:
                out[-1].append(word)
        return [argv for argv in out if argv]


@dataclasses.dataclass(frozen=True)
class Block:
    """One ```bash block: its commands in order."""

    page: str
    line: int
    commands: tuple[Command, ...]

    @property
    def runnable(self) -> tuple[Command, ...]:
        return tuple(c for c in self.commands if not c.long and c.text not in SETUP_LINES)

    @property
    def slow(self) -> bool:
        return any(argv[0] != "sumo-lc" or len(argv) < 2 or argv[1] not in FAST_SUBCOMMANDS
                   or "--plot" in argv for c in self.runnable for argv in c.argvs())


def bash_blocks(path: Path) -> list[Block]:
    """The ```bash blocks of a Markdown page, split into commands."""
    page = path.relative_to(REPO).as_posix()
    blocks: list[Block] = []
    inside: str | None = None
    start, current, commands = 0, "", []
    for number, line in enumerate(path.read_text(encoding="utf-8").splitlines(), start=1):
        fence = _FENCE.match(line.strip())
        if fence and inside is None:
            inside, start, commands, current = fence.group(1), number, [], ""
            continue
        if fence and inside is not None:
            if inside == "bash":
                blocks.append(Block(page, start, tuple(commands)))
            inside = None
            continue
        if inside != "bash":
            continue
        text = line.strip()
        if not current and (not text or text.startswith("#")):
            continue
        joined = current + " " + text if current else text
        if text.endswith("\\"):  # continued on the next line
            current = joined[:-1].rstrip()
            continue
        commands.append(Command(joined, page, number))
        current = ""
    return blocks


BLOCKS = [b for page in PAGES for b in bash_blocks(page)]


def _param(block: Block) -> object:
    marks = [pytest.mark.slow] if block.slow else []
    return pytest.param(block, marks=marks, id=f"{block.page}:{block.line}")


def test_the_documentation_has_commands() -> None:
    assert len(BLOCKS) > 10
    assert sum(len(b.runnable) for b in BLOCKS) > 20


def test_readme_starts_with_the_two_setup_lines() -> None:
    first = bash_blocks(REPO / "README.md")[0]
    assert tuple(c.text for c in first.commands[:2]) == SETUP_LINES


def test_every_command_runs_or_is_marked_long() -> None:
    """Only sumo-lc commands can be run here; anything else must say it is long."""
    unrunnable = [f"{c.page}:{c.line}: {c.text}" for b in BLOCKS for c in b.runnable
                  for argv in c.argvs() if argv[0] != "sumo-lc"]
    assert not unrunnable, "mark these '# long' or make them sumo-lc commands:\n" + "\n".join(
        unrunnable)


@pytest.mark.parametrize("block", [_param(b) for b in BLOCKS if b.runnable])
def test_documented_commands_run(block: Block, tmp_path: Path,
                                 monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    monkeypatch.syspath_prepend(str(REPO))  # tests.controllers.example_planner, as from the root
    monkeypatch.setenv("MPLBACKEND", "Agg")
    for command in block.runnable:
        for argv in command.argvs():
            assert argv[0] == "sumo-lc", f"{command.page}:{command.line}: {command.text}"
            try:
                code = main(argv[1:])
            except SystemExit as stop:  # argparse's --help
                code = stop.code or 0
            assert code == 0, f"{command.page}:{command.line}: {command.text} exited {code}"


def test_every_written_table_is_included_by_a_page() -> None:
    """Each table a script wrote (docs/results/) or the code generated (docs/generated/) is on
    a page, through a ``--8<--`` include (``mkdocs build --strict`` fails on a missing one)."""
    pages = "\n".join(p.read_text(encoding="utf-8") for p in PAGES)
    tables = [table for folder in ("results", "generated")
              for table in (REPO / "docs" / folder).glob("*.md")]
    orphans = [t.relative_to(REPO).as_posix() for t in tables
               if f'--8<-- "{t.relative_to(REPO).as_posix()}"' not in pages]
    assert not orphans, f"include these in a page: {orphans}"
