"""Declaring configuration fields with a unit, a range and a docstring.

Configuration dataclasses (scenario sections, vehicle parameters, controller settings) declare
each field with :func:`quantity` (a number with a unit and a range), :func:`choice` (one of a
few strings) or :func:`flag`. :func:`validate` checks an instance against those declarations
and is called from each dataclass's ``__post_init__``; the scenario loader reads the same
metadata to convert TOML values, to document defaults and to suggest keys.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from typing import Any

from sumo_lc.errors import ParameterError

_META = "sumo_lc"


@dataclasses.dataclass(frozen=True)
class FieldSpec:
    """What a field allows: its unit, bounds (``None`` = unbounded), choices and meaning."""

    unit: str = ""
    ge: float | None = None
    gt: float | None = None
    le: float | None = None
    lt: float | None = None
    choices: tuple[str, ...] | None = None
    integer: bool = False
    boolean: bool = False
    text: bool = False
    doc: str = ""

    @property
    def is_real(self) -> bool:
        """True for a real-valued quantity (integers given for it are stored as floats)."""
        return not (self.integer or self.boolean or self.text or self.choices is not None)

    def allowed(self) -> str:
        """Human description of the allowed values, e.g. ``'a number in (0, 2] m'``."""
        if self.boolean:
            return "true or false"
        if self.text:
            return "a string"
        if self.choices is not None:
            return "one of " + ", ".join(repr(c) for c in self.choices)
        lo = f"[{_fmt(self.ge)}" if self.ge is not None else (
            f"({_fmt(self.gt)}" if self.gt is not None else "(-inf")
        hi = f"{_fmt(self.le)}]" if self.le is not None else (
            f"{_fmt(self.lt)})" if self.lt is not None else "inf)")
        kind = "an integer" if self.integer else "a number"
        unit = f" {self.unit}" if self.unit and self.unit != "-" else ""
        return f"{kind} in {lo}, {hi}{unit}"

    def check(self, name: str, value: Any) -> None:
        """Raise :class:`ParameterError` unless ``value`` is allowed."""
        if self.boolean or self.text:
            if not isinstance(value, bool if self.boolean else str):
                raise ParameterError(name, value, self.allowed())
            return
        if self.choices is not None:
            if value not in self.choices:
                raise ParameterError(name, value, self.allowed())
            return
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ParameterError(name, value, self.allowed())
        if self.integer and not isinstance(value, int):
            raise ParameterError(name, value, self.allowed())
        if not math.isfinite(value):
            raise ParameterError(name, value, self.allowed())
        if (
            (self.ge is not None and value < self.ge)
            or (self.gt is not None and value <= self.gt)
            or (self.le is not None and value > self.le)
            or (self.lt is not None and value >= self.lt)
        ):
            raise ParameterError(name, value, self.allowed())


def _fmt(x: float) -> str:
    return f"{x:g}"


def quantity(
    default: float,
    *,
    unit: str,
    doc: str,
    ge: float | None = None,
    gt: float | None = None,
    le: float | None = None,
    lt: float | None = None,
    integer: bool = False,
) -> Any:
    """A numeric dataclass field with its SI unit, its allowed range and its meaning."""
    spec = FieldSpec(unit=unit, ge=ge, gt=gt, le=le, lt=lt, integer=integer, doc=doc)
    return dataclasses.field(default=default, metadata={_META: spec})


def choice(default: str, choices: Sequence[str], *, doc: str) -> Any:
    """A string dataclass field restricted to ``choices``."""
    spec = FieldSpec(choices=tuple(choices), doc=doc)
    return dataclasses.field(default=default, metadata={_META: spec})


def flag(default: bool, *, doc: str) -> Any:
    """A boolean dataclass field."""
    spec = FieldSpec(boolean=True, doc=doc)
    return dataclasses.field(default=default, metadata={_META: spec})


def text(default: str, *, doc: str) -> Any:
    """A free string dataclass field (a file name, an identifier)."""
    spec = FieldSpec(text=True, doc=doc)
    return dataclasses.field(default=default, metadata={_META: spec})


def spec_of(field: dataclasses.Field) -> FieldSpec | None:
    """The :class:`FieldSpec` declared for a dataclass field, if any."""
    return field.metadata.get(_META)


def validate(obj: Any) -> None:
    """Check every declared field of the dataclass instance ``obj``; raise on the first bad one.

    Integers given for float fields are accepted (TOML ``20`` for ``20.0``) and stored as floats.
    """
    for f in dataclasses.fields(obj):
        spec = spec_of(f)
        if spec is None:
            continue
        value = getattr(obj, f.name)
        spec.check(f.name, value)
        if spec.is_real and isinstance(value, int):
            object.__setattr__(obj, f.name, float(value))
