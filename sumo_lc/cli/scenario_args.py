"""The ``--scenario`` / ``--set`` arguments every scenario command shares."""

from __future__ import annotations

import argparse

from sumo_lc.config.scenario import Scenario, load_scenario


def add_scenario_args(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--scenario", required=True, metavar="NAME|PATH",
                        help="scenario name (see 'sumo-lc list') or path to a TOML file")
    parser.add_argument("--set", dest="overrides", action="append", default=[],
                        metavar="KEY=VALUE",
                        help="override a scenario key, e.g. --set leader.gap=35 (repeatable)")


def scenario_of(args: argparse.Namespace) -> Scenario:
    """The scenario named by ``--scenario`` with the ``--set`` overrides applied."""
    return load_scenario(args.scenario, args.overrides)
