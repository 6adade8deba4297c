"""Ctrl-C at any moment after the console script's module is imported ends ``sumo-lc`` with
one line and exit code 130, never a KeyboardInterrupt traceback. Before that (Python's own
start-up and the few light imports of ``sumo_lc.cli.main``, tens of milliseconds on a quiet
machine) no program can catch it; the test waits at least 1.5 times that long, measured on
this machine now, so that load does not move the signal into that window."""

from __future__ import annotations

import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

HEAVY = ("numpy", "pandas", "scipy", "casadi", "matplotlib", "libsumo")


def _console_script() -> list[str]:
    """The installed ``sumo-lc`` script, else the same two lines it runs."""
    script = Path(sys.executable).parent / "sumo-lc"
    if script.is_file():
        return [str(script)]
    return [sys.executable, "-c", "import sys; from sumo_lc.cli.main import main; "
            "sys.exit(main())"]


def _console_import_s() -> float:
    """Wall time of an interpreter start that imports the console script's module, on this
    machine now: a signal before it lands where no program can catch it."""
    times = []
    for _ in range(3):
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-c", "import sumo_lc.cli.main"], check=True,
                       timeout=60)
        times.append(time.perf_counter() - t0)
    return min(times)


def test_the_console_script_module_imports_nothing_heavy() -> None:
    """What the console script imports before ``main()`` runs (and can catch Ctrl-C)."""
    code = textwrap.dedent(f"""
        import sys
        import sumo_lc.cli.main
        print(",".join(m for m in {HEAVY!r} if m in sys.modules))
    """)
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          check=True, timeout=120)
    assert done.stdout.strip() == ""


@pytest.mark.parametrize("delay_s", [0.05, pytest.param(0.1, marks=pytest.mark.slow),
                                     pytest.param(0.2, marks=pytest.mark.slow), 0.3])
def test_ctrl_c_during_start_up_is_one_line_and_130(tmp_path: Path, delay_s: float) -> None:
    delay_s = max(delay_s, 1.5 * _console_import_s())
    proc = subprocess.Popen([*_console_script(), "run", "--scenario", "case1_72kmh",
                             "--out", str(tmp_path / "run")],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    time.sleep(delay_s)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert "Traceback" not in err and "KeyboardInterrupt" not in err, err
    assert proc.returncode == 130, err
    assert err.strip() == "sumo-lc: interrupted"
