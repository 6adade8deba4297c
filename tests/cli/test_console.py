"""The ``sumo-lc`` console script ends the process with main's exit code, without Python's
teardown: what a command prints (also to a reader that went away) and its exit code are
those of :func:`sumo_lc.cli.main.main`."""

from __future__ import annotations

import subprocess
import sys

import pytest

CONSOLE = "from sumo_lc.cli.main import console; console()"


def _console(*args: str, **kwargs: object) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", CONSOLE, *args], capture_output=True,
                          text=True, timeout=60, check=False, **kwargs)


@pytest.mark.slow  # four fresh processes
def test_the_console_keeps_the_output_and_the_exit_codes() -> None:
    listed = _console("list")
    assert listed.returncode == 0 and "case1_72kmh" in listed.stdout
    helped = _console("--help")
    assert helped.returncode == 0 and "usage: " in helped.stdout
    wrong = _console("no-such-command")
    assert wrong.returncode == 2 and "invalid choice" in wrong.stderr
    refused = _console("plan", "--scenario", "no_such_scenario")
    assert refused.returncode != 0 and refused.stderr.startswith("sumo-lc: error: ")
    assert "Traceback" not in wrong.stderr + refused.stderr


def test_a_reader_that_goes_away_is_not_an_error() -> None:
    proc = subprocess.Popen([sys.executable, "-c", CONSOLE, "keys"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    assert proc.stdout is not None and proc.stderr is not None
    proc.stdout.close()  # `sumo-lc keys | head -0`: gone before the first line
    err = proc.stderr.read()
    assert proc.wait(timeout=60) == 0
    assert "Traceback" not in err and "Broken pipe" not in err
