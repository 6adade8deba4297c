"""The errors sumo_lc raises on purpose.

Every error here carries a one-line message meant for the user: the CLI prints it and exits
non-zero, without a traceback. Anything else escaping is a bug.
"""

from __future__ import annotations


class SumoLcError(Exception):
    """Base of every deliberate sumo_lc error; ``str(err)`` is the one-line user message."""

    exit_code = 2


class ParameterError(SumoLcError, ValueError):
    """A configuration value outside what its field allows.

    ``key`` is the dotted name within its section (filled in by the scenario loader),
    ``value`` the offending value, ``allowed`` a human description of the allowed values.
    """

    def __init__(self, key: str, value: object, allowed: str) -> None:
        self.key = key
        self.value = value
        self.allowed = allowed
        super().__init__(f"{key} = {value!r}: {allowed}")


class ScenarioError(SumoLcError):
    """A scenario that cannot be loaded: unknown name or key, wrong type, bad value, bad TOML."""


class InfeasiblePlanError(SumoLcError):
    """No plan meets the method's conditions; ``condition`` names the violated one."""

    exit_code = 3

    def __init__(self, condition: str, detail: str) -> None:
        self.condition = condition
        self.detail = detail
        super().__init__(f"infeasible plan ({condition}): {detail}")


class SolverError(SumoLcError):
    """A numerical solver failed in a way the caller cannot recover from."""

    exit_code = 4


class SumoStartError(SumoLcError):
    """SUMO could not be started, or the network / routes it was given are unusable."""

    exit_code = 5
