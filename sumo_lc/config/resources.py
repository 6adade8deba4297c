"""Where the shipped data lives: the scenario files and the SUMO network.

The repository keeps them in its top-level ``scenarios/`` and ``networks/`` folders, the single
source of truth. ``pyproject.toml`` maps those folders into the package (``sumo_lc.scenarios``
and ``sumo_lc.networks``), so a wheel, and so a non-editable ``pip install .``, carries them
inside ``sumo_lc/``. An editable install (``pip install -e .``) or a plain checkout on
``sys.path`` has no such folders inside ``sumo_lc/``: there the repository's folders beside the
package are used, live.

The lookup is made on every call (a few ``stat`` calls, no cache), so nothing here is state.
"""

from __future__ import annotations

from pathlib import Path

PACKAGE = "sumo_lc"
SCENARIOS = "scenarios"
NETWORKS = "networks"


def installed_data_dir(name: str) -> Path | None:
    """``sumo_lc/<name>/`` inside the installed package (a wheel's copy), or None if absent."""
    import importlib.resources  # local: ~10 ms of imports that `sumo-lc --help` need not pay

    root = importlib.resources.files(PACKAGE)
    candidate = root / name
    # Only a package on the file system gives a real folder; a zipped one would need extracting.
    if isinstance(candidate, Path) and candidate.is_dir():
        return candidate
    return None


def source_data_dir(name: str) -> Path | None:
    """``<name>/`` of the source checkout that holds this ``sumo_lc`` package, or None.

    Present for an editable install and for a checkout on ``sys.path``; absent for a wheel's
    copy in site-packages.
    """
    candidate = Path(__file__).resolve().parents[2] / name
    has_package = (candidate.parent / PACKAGE / "__init__.py").is_file()
    return candidate if candidate.is_dir() and has_package else None


def data_dir(name: str) -> Path:
    """The folder of the shipped data ``name`` (``"scenarios"`` or ``"networks"``).

    The installed package's copy wins over a source checkout's folder. Raises
    :class:`FileNotFoundError` naming both places when neither exists (a broken install).
    """
    found = installed_data_dir(name) or source_data_dir(name)
    if found is None:
        package = Path(__file__).resolve().parents[1]
        raise FileNotFoundError(
            f"sumo_lc's {name}/ folder is missing: neither {package / name} (installed "
            f"package data) nor {package.parent / name} (source checkout) exists; "
            f"reinstall sumo-lc")
    return found


def scenarios_dir() -> Path:
    """The shipped scenario files (``*.toml``)."""
    return data_dir(SCENARIOS)


def networks_dir() -> Path:
    """The shipped SUMO networks: netconvert sources and the built ``two_lane.net.xml``."""
    return data_dir(NETWORKS)

