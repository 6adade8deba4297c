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
import xml.etree.ElementTree as ET
from pathlib import Path

import pandas as pd

from sumo_lc.config.scenario import Scenario
from sumo_lc.cosim.sumo.facade import SumoOptions
from sumo_lc.kpi.run import RunKpis

REPLAY_CONFIG = "replay.sumocfg"


def write_replay_config(folder: Path, options: SumoOptions) -> Path | None:
    """A ``.sumocfg`` replaying ``fcd.xml`` with the run's vehicle types (None without FCD)."""
    if options.fcd_output is None:
        return None
    routes = ET.parse(options.routes).getroot()
    vtypes = ET.Element("additional")
    for vtype in routes.iter("vType"):
        vtypes.append(vtype)
    ET.indent(vtypes)
    ET.ElementTree(vtypes).write(folder / "vtypes.add.xml", encoding="UTF-8",
                                 xml_declaration=True)
    net = os.path.relpath(Path(options.network).resolve(), folder.resolve())
    lateral = ("" if options.lateral_resolution_m is None else
               f'        <lateral-resolution value="{options.lateral_resolution_m!r}"/>\n')
    text = (
        '<?xml version="1.0" encoding="UTF-8"?>\n'
        "<!-- replay of a sumo_lc run: sumo-gui -c replay.sumocfg -->\n"
        "<configuration>\n"
        "    <input>\n"
        f'        <net-file value="{net}"/>\n'
        '        <additional-files value="vtypes.add.xml"/>\n'
        "    </input>\n"
        "    <time>\n"
        f'        <step-length value="{options.step_length_s!r}"/>\n'
        "    </time>\n"
        "    <processing>\n"
        f"{lateral}"
        '        <collision.action value="warn"/>\n'
        "    </processing>\n"
        "    <device>\n"
        f'        <device.fcd-replay.file value="{Path(options.fcd_output).name}"/>\n'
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
