"""The files of one run folder: tables, the resolved scenario, a replay config and plots.

Layout (``sumo-lc run``): ``timeseries.csv`` (one row per step), ``kpis.csv`` (one row),
``scenario.toml`` (resolved, every default written: ``sumo-lc run --scenario
DIR/scenario.toml`` repeats the run), ``routes.rou.xml``, SUMO's ``fcd.xml``, ``ssm.xml`` and
``collisions.xml``, ``replay.sumocfg`` (+ ``vtypes.add.xml``) to watch the run again in
sumo-gui through SUMO's fcd-replay device; the figures ``run.png`` (and ``plan.png``) are
written after the numbers by :func:`sumo_lc.plots.run.write_run_figures`.
"""

from __future__ import annotations

import os
import re
import xml.etree.ElementTree as ET
from pathlib import Path
from xml.sax.saxutils import escape

import pandas as pd

from sumo_lc.config.scenario import Scenario
from sumo_lc.cosim.sumo.facade import SumoOptions
from sumo_lc.kpi.run import RunKpis

INCOMPLETE_MARKER = "INCOMPLETE"
"""A file in a run folder that is being written, or whose writing failed: removed last."""
REPLAY_CONFIG = "replay.sumocfg"
REPLAY_OPTIONS = (
    ("insertion-checks", "none"),
    ("default.departspeed", "0"),
    ("collision.mingap-factor", "0"),
    ("collision.action", "warn"),
)
"""Options of every replay beyond the run's own.

SUMO's fcd-replay device inserts each traced vehicle itself, where the trace first has it,
then places it (``moveToXY``) every step; SUMO still checks that insertion and moves the
vehicle in the step it is inserted. Without insertion checks a vehicle starts where the trace
has it (with them a fast ego behind a slow leader, or dense traffic, is held back and later
put back on the road where others are: the phantom collisions); the device gives no depart
speed procedure, so SUMO would insert at the lane's limit and then brake to the traced speed
in one step ("emergency braking decel=800"): from rest it accelerates instead, which SUMO
does not warn about (the first 20 ms show speed 0). Collisions count contact only, as in the
run (:func:`sumo_lc.cosim.sumo.facade.sumo_arguments`)."""


_TIMESTEP = re.compile(r'<timestep time="([0-9.eE+-]+)"')


def _trace_end_s(fcd: Path) -> float:
    """Time of the last ``<timestep>`` of an FCD trace [s] (read from the file's tail)."""
    with fcd.open("rb") as f:
        f.seek(0, os.SEEK_END)
        size = f.tell()
        f.seek(max(0, size - 65536))
        tail = f.read().decode("utf-8", errors="replace")
    times = _TIMESTEP.findall(tail)
    if not times:  # a huge last step: read the whole file
        times = _TIMESTEP.findall(fcd.read_text(encoding="utf-8"))
    return float(times[-1]) if times else 0.0



def _option_pairs(args: tuple[str, ...]) -> list[tuple[str, str]]:
    """``("--key", "value", ...)`` as (key, value) pairs."""
    pairs = []
    for key, value in zip(args[::2], args[1::2], strict=True):
        pairs.append((key.removeprefix("--"), value))
    return pairs


def write_replay_config(folder: Path, options: SumoOptions) -> Path | None:
    """A ``.sumocfg`` replaying ``fcd.xml`` with the run's vehicle types (None without FCD).

    ``sumo -c replay.sumocfg`` (or ``sumo-gui``) plays the trace back through SUMO's
    fcd-replay device with the run's own options (step length and method, sublane
    resolution, seed, the controller's extra options), the :data:`REPLAY_OPTIONS`, and an
    end time one step after the trace's last step, so that it stops where the trace stops.
    """
    if options.fcd_output is None:
        return None
    routes = ET.parse(options.routes).getroot()
    vtypes = ET.Element("additional")
    for vtype in routes.iter("vType"):
        vtypes.append(vtype)
    ET.indent(vtypes)
    ET.ElementTree(vtypes).write(folder / "vtypes.add.xml", encoding="UTF-8",
                                 xml_declaration=True)
    fcd = Path(options.fcd_output)
    net = os.path.relpath(Path(options.network).resolve(), folder.resolve())
    end_s = round(_trace_end_s(fcd) + options.step_length_s, 9)
    processing = list(REPLAY_OPTIONS)
    if options.lateral_resolution_m is not None:
        processing.append(("lateral-resolution", repr(options.lateral_resolution_m)))
    processing += _option_pairs(options.extra_args)
    lines = "".join(f'        <{key} value="{escape(value, {chr(34): "&quot;"})}"/>\n'
                    for key, value in processing)
    text = (
        '<?xml version="1.0" encoding="UTF-8"?>\n'
        "<!-- replay of a sumo_lc run: sumo-gui -c replay.sumocfg -->\n"
        "<configuration>\n"
        "    <input>\n"
        f'        <net-file value="{net}"/>\n'
        '        <additional-files value="vtypes.add.xml"/>\n'
        "    </input>\n"
        "    <time>\n"
        '        <begin value="0"/>\n'
        f'        <end value="{end_s!r}"/>\n'
        f'        <step-length value="{options.step_length_s!r}"/>\n'
        "    </time>\n"
        "    <processing>\n"
        f"{lines}"
        "    </processing>\n"
        "    <random_number>\n"
        f'        <seed value="{int(options.seed)}"/>\n'
        "    </random_number>\n"
        "    <device>\n"
        f'        <device.fcd-replay.file value="{fcd.name}"/>\n'
        "    </device>\n"
        "</configuration>\n"
    )
    path = folder / REPLAY_CONFIG
    path.write_text(text, encoding="utf-8")
    return path


def write_run(folder: Path, scenario: Scenario, options: SumoOptions, timeseries: pd.DataFrame,
              kpis: RunKpis) -> None:
    """Write the numbers of a run folder (the SUMO outputs are already there); the figures
    are :func:`sumo_lc.plots.run.write_run_figures`'s, written after these."""
    folder.mkdir(parents=True, exist_ok=True)
    timeseries.to_csv(folder / "timeseries.csv", index=False)
    kpis.to_frame().to_csv(folder / "kpis.csv", index=False)
    (folder / "scenario.toml").write_text(scenario.to_toml(), encoding="utf-8")
    write_replay_config(folder, options)
