"""Run folders for the figure and animation tests: short real runs (2 simulated s), written
with their FCD trace as ``sumo-lc run`` writes them."""

from __future__ import annotations

from pathlib import Path

import pytest

SHORT = ("simulation.duration=2",)
"""2 s of simulated time: 100 steps, 50 frames at 25 fps."""


@pytest.fixture(scope="session")
def short_runs(run_case, tmp_path_factory) -> dict[str, Path]:
    """Run folders: ``case1`` (the paper's case 1, a plan and its circle) and ``dense``
    (``traffic_dense`` seed 3: target-lane traffic)."""
    out = {}
    for key, name, extra in (("case1", "case1_72kmh", ()),
                             ("dense", "traffic_dense", ("simulation.seed=3",))):
        folder = tmp_path_factory.mktemp(key)
        run_case(name, *SHORT, *extra, out_dir=folder)
        out[key] = folder
    return out
