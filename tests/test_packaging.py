"""Packaging: the scenarios and the network ship inside the package, found in every install.

The fast tests check the source checkout (what an editable install uses) and pyproject's
package list; the slow one builds a wheel from a copy of the repository (``pip wheel``, which
fetches setuptools into its isolated build environment), checks its file list, installs it
with ``pip install --target`` and runs it from an unrelated folder.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import tomllib
import zipfile
from pathlib import Path

import pytest

import sumo_lc.cosim.sumo.network as network
from sumo_lc.config import resources
from sumo_lc.config.scenario import available_scenarios, load_scenario
from sumo_lc.errors import SumoStartError

REPO = Path(__file__).resolve().parents[1]
NETWORK_FILES = ("two_lane.net.xml", "two_lane.nod.xml", "two_lane.edg.xml")


def _pyproject() -> dict:
    return tomllib.loads((REPO / "pyproject.toml").read_text(encoding="utf-8"))


def test_resources_hold_the_shipped_data() -> None:
    assert (resources.scenarios_dir() / "case1_72kmh.toml").is_file()
    for name in NETWORK_FILES:
        assert (resources.networks_dir() / name).is_file()
    assert resources.networks_dir() / "two_lane.net.xml" == network.DEFAULT_NETWORK
    assert resources.networks_dir() == network.NETWORKS_DIR
    assert available_scenarios()["case1_72kmh"].parent == resources.scenarios_dir()
    assert load_scenario("case1_72kmh").network_path == network.DEFAULT_NETWORK


def test_checkout_uses_the_repository_folders_live() -> None:
    """From the source tree (editable install) the top-level folders are the data."""
    if resources.installed_data_dir("scenarios") is not None:
        pytest.skip("sumo_lc is imported from an installed wheel, not from the checkout")
    assert resources.scenarios_dir() == REPO / "scenarios"
    assert resources.networks_dir() == REPO / "networks"


def test_pyproject_lists_every_package_and_maps_the_data() -> None:
    tool = _pyproject()["tool"]["setuptools"]
    on_disk = {
        ".".join(p.parent.relative_to(REPO).parts)
        for p in (REPO / "sumo_lc").rglob("__init__.py")
    }
    listed = set(tool["packages"])
    assert on_disk - listed == set(), "add the new package(s) to [tool.setuptools] packages"
    assert tool["package-dir"] == {"sumo_lc.scenarios": "scenarios",
                                   "sumo_lc.networks": "networks"}
    assert {"sumo_lc.scenarios", "sumo_lc.networks"} <= listed
    assert listed - on_disk == {"sumo_lc.scenarios", "sumo_lc.networks"}


def test_build_refuses_to_write_into_an_installed_copy(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    installed = tmp_path / "site-packages" / "sumo_lc" / "networks"
    shutil.copytree(resources.networks_dir(), installed)
    monkeypatch.setattr(network, "installed_data_dir",
                        lambda name: installed if name == "networks" else None)
    with pytest.raises(SumoStartError, match="--output"):
        network.build_network(installed)
    assert network.main(["build", "--sources", str(installed)]) == SumoStartError.exit_code
    out = network.build_network(installed, tmp_path / "out")
    assert out == tmp_path / "out" / "two_lane.net.xml" and out.is_file()


def _copy_project(dest: Path) -> Path:
    """What a wheel is built from, copied so that the build leaves the checkout untouched."""
    dest.mkdir()
    for name in ("pyproject.toml", "README.md"):
        shutil.copy2(REPO / name, dest / name)
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc")
    for name in ("sumo_lc", "scenarios", "networks"):
        shutil.copytree(REPO / name, dest / name, ignore=ignore)
    return dest


@pytest.mark.slow
def test_wheel_ships_scenarios_and_network_and_runs_installed(tmp_path: Path) -> None:
    src = _copy_project(tmp_path / "src")
    wheels = tmp_path / "wheels"
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(wheels),
                    str(src)], check=True, capture_output=True, text=True)
    (wheel,) = wheels.glob("sumo_lc-*.whl")
    names = set(zipfile.ZipFile(wheel).namelist())

    for toml in sorted((REPO / "scenarios").glob("*.toml")):
        assert f"sumo_lc/scenarios/{toml.name}" in names
    for name in NETWORK_FILES:
        assert f"sumo_lc/networks/{name}" in names
    for module in sorted((REPO / "sumo_lc").rglob("*.py")):
        assert module.relative_to(REPO).as_posix() in names
    assert "sumo_lc/py.typed" in names
    tops = {n.split("/")[0] for n in names}
    assert {t for t in tops if not t.endswith(".dist-info")} == {"sumo_lc"}

    # Installed (not editable) and run from an unrelated folder: the package's own copies.
    site = tmp_path / "site"
    subprocess.run([sys.executable, "-m", "pip", "install", "--no-deps", "-q", "--target",
                    str(site), str(wheel)], check=True, capture_output=True, text=True)
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    env = {**os.environ, "PYTHONPATH": str(site)}
    env.pop("SUMO_LC_SCENARIOS", None)
    code = (
        "import sumo_lc\n"
        "from sumo_lc.config import resources\n"
        "s = sumo_lc.load_scenario('case1_72kmh')\n"
        "print(resources.scenarios_dir()); print(s.source); print(s.network_path)\n"
        "assert s.network_path.is_file()\n"
    )
    proc = subprocess.run([sys.executable, "-c", code], cwd=elsewhere, env=env, check=True,
                          capture_output=True, text=True)
    installed = (site / "sumo_lc").resolve()
    for line in proc.stdout.split():
        assert Path(line).resolve().is_relative_to(installed), proc.stdout
    build = subprocess.run([sys.executable, "-m", "sumo_lc.cosim.sumo.network", "build"],
                           cwd=elsewhere, env=env, capture_output=True, text=True)
    assert build.returncode == SumoStartError.exit_code
    assert "--output" in build.stderr
