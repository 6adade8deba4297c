"""``sumo-lc list`` and ``sumo-lc keys``: the scenarios and their keys (no solver imported)."""

from __future__ import annotations

import argparse
import tomllib

from sumo_lc.config.scenario import available_scenarios, scenarios_page, scenarios_readme


def cmd_list(args: argparse.Namespace) -> int:
    """One line per available scenario."""
    known = available_scenarios()
    width = max((len(n) for n in known), default=0)
    for name, path in known.items():
        try:
            description = tomllib.loads(path.read_text(encoding="utf-8")).get("description", "")
        except (OSError, tomllib.TOMLDecodeError) as err:
            description = f"(unreadable: {err})"
        print(f"{name:<{width}}  {description}")
    return 0


def cmd_keys(args: argparse.Namespace) -> int:
    """Every scenario key with its default, unit and range (scenarios/README.md); with
    ``--page`` the documentation's page of the shipped scenarios and keys (docs/scenarios.md)."""
    print(scenarios_page() if args.page else scenarios_readme(), end="")
    return 0
