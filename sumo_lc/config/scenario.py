"""Scenarios: TOML files under ``scenarios/``, loaded by name or path, validated, overridable.

A scenario file has one table per section; every key of every section is declared on a frozen
dataclass with its unit, range and meaning (see :mod:`sumo_lc.config.fields`), so that an
unknown key
(with a did-you-mean), a wrong type or a value out of range is rejected with one message that
names the file, the key, the value and what is allowed. Keys left out take their documented
defaults; ``Scenario.to_toml()`` writes the scenario back with every default filled in.
"""

from __future__ import annotations

import contextlib
import dataclasses
import difflib
import math
import os
import re
import tomllib
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from sumo_lc.config.consistency import (
    check_across_sections,
    check_given_keys,
    check_road_keys,
    unused_keys,
)
from sumo_lc.config.fields import spec_of
from sumo_lc.config.resources import networks_dir, scenarios_dir
from sumo_lc.config.sections import (
    SECTIONS,
    CutInConfig,
    EgoConfig,
    LeaderConfig,
    MonitorConfig,
    PerceptionConfig,
    RoadConfig,
    SimulationConfig,
)
from sumo_lc.config.traffic import TrafficConfig
from sumo_lc.control.config import MpcConfig
from sumo_lc.errors import ParameterError, ScenarioError
from sumo_lc.planning.config import PlannerConfig
from sumo_lc.planning.path import Situation
from sumo_lc.vehicle.mismatch import PlantConfig
from sumo_lc.vehicle.params import VehicleParams

SCENARIO_DIR_ENV = "SUMO_LC_SCENARIOS"
REPO_ROOT = Path(__file__).resolve().parents[2]
"""Root of the source checkout holding this package (kept for tests that read the repository).

Not used to find data: an installed wheel has no repository; the shipped scenarios and
networks are found by :mod:`sumo_lc.config.resources`.
"""


TOP_LEVEL_KEYS = ("name", "description")
"""Keys outside the sections: ``name`` (default: the file's stem; a written ``scenario.toml``
keeps its scenario's), ``description``."""


@dataclasses.dataclass(frozen=True)
class Scenario:
    """A validated scenario, every section complete (defaults filled in)."""

    name: str
    source: Path | None
    description: str
    road: RoadConfig
    ego: EgoConfig
    leader: LeaderConfig
    cut_in: CutInConfig
    planner: PlannerConfig
    vehicle: VehicleParams
    plant: PlantConfig
    controller: MpcConfig
    traffic: TrafficConfig
    perception: PerceptionConfig
    monitor: MonitorConfig
    simulation: SimulationConfig
    given: frozenset[str] = dataclasses.field(default=frozenset(), compare=False)
    """The dotted keys the scenario's file or an override gave (the rest are defaults): what
    a controller may not silently override (:func:`sumo_lc.controllers.registry.resolve`)."""
    overridden: frozenset[str] = dataclasses.field(default=frozenset(), compare=False)
    """The dotted keys of :attr:`given` that an override (``--set``, ``--grid``) gave: what the
    user asked for of this run, beyond what the scenario's file describes."""

    @property
    def situation(self) -> Situation:
        """The planner's view of the trigger as the scenario describes it."""
        return Situation(
            ego_speed_mps=self.ego.speed,
            leader_speed_mps=self.leader.speed,
            gap_m=self.leader.gap,
            cg_to_front_m=self.ego.cg_to_front,
            vehicle_width_m=max(self.ego.width, self.leader.width),
            lane_width_m=self.road.lane_width,
        )

    @property
    def network_path(self) -> Path:
        """The network file: ``road.network`` resolved against the shipped networks/ when
        relative (see :func:`sumo_lc.config.resources.networks_dir`)."""
        path = Path(self.road.network)
        return path if path.is_absolute() else networks_dir() / path

    def non_default(self, sections: Sequence[str]) -> list[str]:
        """The dotted keys of ``sections`` that the scenario gives (:attr:`given`) a value
        other than the default: what a command or controller that ignores those sections
        must refuse."""
        out = []
        for section in sections:
            table = getattr(self, section)
            default = type(table)()
            out += [f"{section}.{f.name}" for f in dataclasses.fields(table)
                    if f"{section}.{f.name}" in self.given
                    and getattr(table, f.name) != getattr(default, f.name)]
        return out

    def with_overrides(self, overrides: Mapping[str, Any] | Sequence[str]) -> Scenario:
        """A copy with dotted keys replaced (``{"leader.gap": 35}`` or ``["leader.gap=35"]``)."""
        data = self.to_dict()
        keys = _apply_overrides(data, overrides)
        built = _build(self.name, self.source, data, origin="--set", given=self.given | keys)
        return dataclasses.replace(built, overridden=self.overridden | keys)

    def to_dict(self) -> dict[str, Any]:
        """Every section as a plain dict, defaults included."""
        out: dict[str, Any] = {"description": self.description}
        for section in SECTIONS:
            out[section] = dataclasses.asdict(getattr(self, section))
        return out

    def to_toml(self) -> str:
        """The resolved scenario as TOML, every default written out, loadable again (the
        keys its ``road.trigger`` makes meaningless left out: :func:`~sumo_lc.config.
        consistency.unused_keys`)."""
        lines = [f"# scenario {self.name}, resolved by sumo_lc (all defaults filled in)",
                 f"name = {_toml_value(self.name)}",
                 f"description = {_toml_value(self.description)}", ""]
        unused = unused_keys(self.road)
        for section, cls in SECTIONS.items():
            fields = [f for f in dataclasses.fields(cls) if f"{section}.{f.name}" not in unused]
            if not fields:
                continue
            lines.append(f"[{section}]")
            obj = getattr(self, section)
            for f in fields:
                spec = spec_of(f)
                unit = f"  # [{spec.unit}]" if spec and spec.unit and spec.unit != "-" else ""
                lines.append(f"{f.name} = {_toml_value(getattr(obj, f.name))}{unit}")
            lines.append("")
        return "\n".join(lines)


def keys_reference() -> str:
    """Markdown tables of every scenario key: default, unit, allowed values and meaning.

    ``scenarios/README.md`` embeds this text (a test keeps the two in step).
    """
    out = []
    for section, cls in SECTIONS.items():
        out += [f"### [{section}]", "", (cls.__doc__ or "").strip().splitlines()[0], "",
                "| key | default | unit | allowed | meaning |", "|---|---|---|---|---|"]
        for f in dataclasses.fields(cls):
            spec = spec_of(f)
            default = _toml_value(f.default)
            if spec is None:
                unit, allowed, doc = "-", "see meaning", f.metadata.get("sumo_lc_doc", "")
            else:
                unit = spec.unit or "-"
                allowed = spec.allowed().removeprefix("a number in ").removeprefix(
                    "an integer in ")
                doc = spec.doc
            doc = " ".join(doc.split()).replace("|", "/")
            out.append(f"| `{f.name}` | `{default}` | {unit} | {allowed} | {doc} |")
        out.append("")
    return "\n".join(out)


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if not math.isfinite(value):
            raise ValueError(f"cannot write {value!r} to TOML")
        return repr(value)
    if isinstance(value, str):
        escaped = value.replace("\\", "\\\\").replace('"', '\\"')
        return f'"{escaped}"'
    raise TypeError(f"cannot write {type(value).__name__} to TOML")


def scenario_dirs() -> list[Path]:
    """Scenario folders, in lookup order: $SUMO_LC_SCENARIOS, the shipped scenarios, ./scenarios.

    The shipped folder is the repository's ``scenarios/`` in a checkout or editable install and
    the package's copy in a wheel install (:func:`sumo_lc.config.resources.scenarios_dir`).
    Folders that do not exist are left out.
    """
    dirs = []
    if os.environ.get(SCENARIO_DIR_ENV):
        dirs.append(Path(os.environ[SCENARIO_DIR_ENV]))
    with contextlib.suppress(FileNotFoundError):  # a broken install: user folders still work
        dirs.append(scenarios_dir())
    dirs.append(Path.cwd() / "scenarios")
    unique: list[Path] = []
    for d in dirs:
        if d.is_dir() and d.resolve() not in [u.resolve() for u in unique]:
            unique.append(d)
    return unique


def available_scenarios() -> dict[str, Path]:
    """Scenario names (file stems) and their files, first directory wins."""
    found: dict[str, Path] = {}
    for d in scenario_dirs():
        for path in sorted(d.glob("*.toml")):
            found.setdefault(path.stem, path)
    return dict(sorted(found.items()))


def resolve_scenario_path(name_or_path: str | os.PathLike[str]) -> Path:
    """The file of a scenario given by name (``case1_72kmh``) or by path."""
    path = Path(name_or_path)
    if path.suffix == ".toml" or path.exists() or path.is_symlink() or len(path.parts) > 1:
        if path.is_file():
            return path
        try:
            path.stat()
        except OSError as err:
            if path.is_symlink():
                raise ScenarioError(f"scenario file {path}: a symbolic link that leads nowhere "
                                    f"({err.strerror}): expected a TOML file") from None
            raise ScenarioError(f"scenario file not found: {path}") from None
        kind = "a folder" if path.is_dir() else "not a regular file (a FIFO, socket or device)"
        raise ScenarioError(f"scenario file {path}: is {kind}; expected a TOML file")
    known = available_scenarios()
    if str(name_or_path) in known:
        return known[str(name_or_path)]
    hint = difflib.get_close_matches(str(name_or_path), list(known), n=1)
    names = ", ".join(known) or "(none)"
    maybe = f" Did you mean '{hint[0]}'?" if hint else ""
    raise ScenarioError(
        f"unknown scenario '{name_or_path}'.{maybe} Available: {names}")


def load_scenario(
    name_or_path: str | os.PathLike[str],
    overrides: Mapping[str, Any] | Sequence[str] | None = None,
) -> Scenario:
    """Load and validate a scenario by name or path, then apply ``overrides``.

    ``overrides`` maps dotted keys to values (``{"leader.gap": 35}``) or is a list of
    ``KEY=VALUE`` strings as given to ``--set`` (values parsed as TOML, bare words as strings).
    Raises :class:`~sumo_lc.errors.ScenarioError` with a one-line message on any problem.
    """
    path = resolve_scenario_path(name_or_path)
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as err:
        raise ScenarioError(f"{path}: not valid TOML: {err}") from None
    except UnicodeDecodeError as err:
        raise ScenarioError(
            f"{path}: not UTF-8 text (byte {err.object[err.start]:#04x} at offset {err.start}):"
            " a scenario file must be UTF-8 encoded TOML") from None
    except OSError as err:
        raise ScenarioError(f"{path}: cannot read: {err.strerror}") from None
    scenario = _build(path.stem, path, data, origin=str(path))
    if overrides:
        scenario = scenario.with_overrides(overrides)
    return scenario


_NAME = re.compile(r"[A-Za-z0-9._+-]{1,100}")
"""A scenario name: one safe folder name (runs and sweeps write folders named after it)."""


def _did_you_mean(word: str, options: Sequence[str]) -> str:
    hint = difflib.get_close_matches(word, list(options), n=1, cutoff=0.5)
    return f" Did you mean '{hint[0]}'?" if hint else ""


def _build(name: str, source: Path | None, data: Mapping[str, Any], origin: str,
           given: frozenset[str] | None = None) -> Scenario:
    unknown = [k for k in data if k not in SECTIONS and k not in TOP_LEVEL_KEYS]
    if unknown:
        key = unknown[0]
        raise ScenarioError(
            f"{origin}: unknown section or key '{key}'.{_did_you_mean(key, list(SECTIONS))} "
            f"Allowed: {', '.join([*TOP_LEVEL_KEYS, *SECTIONS])}")
    name = data.get("name", name)
    if not isinstance(name, str) or not name:
        raise ScenarioError(f"{origin}: name = {name!r}: a non-empty string")
    if not _NAME.fullmatch(name) or name in (".", ".."):
        raise ScenarioError(
            f"{origin}: name = {name[:80]!r}: expected one folder name of letters, digits, "
            "'.', '_', '-' and '+' (at most 100; no '/', '\\' or control characters): run "
            "and sweep folders are named after it")
    description = data.get("description", "")
    if not isinstance(description, str):
        raise ScenarioError(f"{origin}: description = {description!r}: a string")
    sections: dict[str, Any] = {}
    for section, cls in SECTIONS.items():
        table = data.get(section, {})
        if not isinstance(table, Mapping):
            raise ScenarioError(f"{origin}: '{section}' must be a table ([{section}])")
        allowed = [f.name for f in dataclasses.fields(cls)]
        for key in table:
            if key not in allowed:
                raise ScenarioError(
                    f"{origin}: unknown key '{section}.{key}'.{_did_you_mean(key, allowed)} "
                    f"Allowed in [{section}]: {', '.join(allowed)}")
        try:
            sections[section] = cls(**table)
        except ParameterError as err:
            raise ScenarioError(
                f"{origin}: {section}.{err.key} = {err.value!r}: expected {err.allowed}"
            ) from None
    check_across_sections(origin, **sections)
    if given is None:  # a file: what it holds
        given = frozenset([*(k for k in TOP_LEVEL_KEYS if k in data),
                           *(f"{s}.{k}" for s in SECTIONS
                             if isinstance(data.get(s), Mapping) for k in data[s])])
    check_given_keys(origin, given, sections["planner"], sections["monitor"],
                     sections["simulation"])
    check_road_keys(origin, given, sections["road"], sections["simulation"])
    return Scenario(name=name, source=source, description=description, **sections,
                    given=given)


def parse_assignment(assignment: str) -> tuple[str, Any]:
    """``'leader.gap=35'`` -> ``('leader.gap', 35)``; the value is read as a TOML value."""
    key, sep, raw = assignment.partition("=")
    key = key.strip()
    if not sep or not key:
        raise ScenarioError(f"--set {assignment!r}: expected KEY=VALUE, e.g. leader.gap=35")
    raw = raw.strip()
    try:
        value = tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw  # a bare word: a string such as velocity_mode=constant
    return key, value


def _apply_overrides(
    data: dict[str, Any], overrides: Mapping[str, Any] | Sequence[str]
) -> frozenset[str]:
    """Apply the overrides to ``data``; the dotted keys they set."""
    items = (overrides.items() if isinstance(overrides, Mapping)
             else [parse_assignment(a) for a in overrides])
    keys: set[str] = set()
    for key, value in items:
        section, dot, name = key.partition(".")
        if key in keys:
            raise ScenarioError(f"--set {key} is given twice: give it once (the last would "
                                "win silently)")
        keys.add(key)
        if section in SECTIONS and not dot:
            raise ScenarioError(
                f"--set {key}={value!r}: [{section}] is a section, not a key: give "
                f"--set {section}.KEY=VALUE, KEY one of "
                f"{', '.join(f.name for f in dataclasses.fields(SECTIONS[section]))}")
        if section in TOP_LEVEL_KEYS and not dot:
            data[section] = value
            continue
        if section not in SECTIONS or not dot:
            raise ScenarioError(
                f"--set {key}: unknown key.{_did_you_mean(section, list(SECTIONS))} "
                f"Keys are SECTION.KEY with SECTION one of {', '.join(SECTIONS)}")
        allowed = [f.name for f in dataclasses.fields(SECTIONS[section])]
        if name not in allowed:
            raise ScenarioError(
                f"--set {key}: unknown key '{name}' in [{section}].{_did_you_mean(name, allowed)} "
                f"Allowed: {', '.join(allowed)}")
        data.setdefault(section, {})[name] = value
    return frozenset(keys)


_README_HEAD = """# Scenarios

A scenario is a TOML file here, loaded by name (`sumo-lc run --scenario case1_72kmh`) or by
path. SI units throughout (m, m/s, m/s^2, s, rad). Every key may be left out (it takes the
default below) and overridden on the command line: `--set leader.gap=35 --set
traffic.flow_lane1_vph=600`. A wrong key, type or value is refused with one line naming
the file, the key, the value and what is allowed. `sumo-lc list` shows the scenarios.

Every run writes its scenario resolved (all defaults filled in) as `scenario.toml`, which
repeats the run exactly. This page is generated: `sumo-lc keys > scenarios/README.md`.

## Shipped scenarios

"""


def shipped_scenarios_table() -> str:
    """A Markdown table of the shipped scenarios: name and the file's ``description``."""
    rows = ["| scenario | description |", "|---|---|"]
    for path in sorted(scenarios_dir().glob("*.toml")):
        description = tomllib.loads(path.read_text(encoding="utf-8")).get("description", "")
        rows.append(f"| `{path.stem}` | {' '.join(str(description).split())} |")
    return "\n".join(rows) + "\n"


def scenarios_readme() -> str:
    """The text of ``scenarios/README.md``."""
    return _README_HEAD + shipped_scenarios_table() + "\n## Keys\n\n" + keys_reference()


_PAGE_HEAD = """# Scenarios and every key

A scenario is a TOML file, loaded by name from the shipped folder, `$SUMO_LC_SCENARIOS` or
`./scenarios/` (`sumo-lc run --scenario case1_72kmh`), or by path (`--scenario my.toml`). SI
units throughout (m, m/s, m/s^2, s, rad). Every key may be left out (it takes the default
below) and set for one command with `--set SECTION.KEY=VALUE` (the value is read as TOML; a
bare word is a string). A wrong key, type or value is refused with one line naming the file,
the key, the value and what is allowed ([every refused input](bad-input.md)); a key that
another key or the controller overrides is refused naming both.

```bash
sumo-lc list                                             # the scenarios, one line each
sumo-lc keys                                             # this page's keys, in the terminal
sumo-lc plan --scenario case1_72kmh --set leader.gap=35  # one key changed for one command
sumo-lc plan --scenario case1_72kmh --set planner.velocity_mode=constant
```

Who drives is the key `simulation.controller` (`--controller` sets it, see
[controllers](controllers.md)); the speed mode of the paper's planner comes with the
controller (`bezier-variable`, `bezier-constant`), so `sumo-lc run` refuses
`planner.velocity_mode` beside them: `sumo-lc run --scenario case1_72kmh --controller
bezier-constant` runs the constant-speed variant. `sumo-lc plan` and `plot-family` (no
controller) take it.

Every run writes its scenario resolved (all defaults filled in) as `scenario.toml`, which
repeats the run exactly. This page is generated from the field declarations
(`sumo_lc/config/sections.py`) and the shipped scenario files:
`sumo-lc keys --page > docs/scenarios.md` (a test fails when it differs).

## Shipped scenarios

"""


def scenarios_page() -> str:
    """The text of ``docs/scenarios.md``: the shipped scenarios and every key."""
    return _PAGE_HEAD + shipped_scenarios_table() + "\n## Keys\n\n" + keys_reference()

