"""SUMO's SSM device output (TTC, DRAC, PET per conflict), read into frozen records.

A pure parser of the XML that ``--device.ssm.file`` writes; it needs no running SUMO.
"""

from __future__ import annotations

import dataclasses
import math
import xml.etree.ElementTree as ET
from pathlib import Path

from sumo_lc.errors import SumoStartError


@dataclasses.dataclass(frozen=True)
class SsmConflict:
    """One conflict from SUMO's SSM device output; ``inf`` / ``nan`` where SUMO wrote NA.

    Attributes:
        ego, foe: vehicle ids.  begin_s, end_s: conflict interval [s].
        min_ttc_s, min_ttc_time_s: minimum TTC [s] and when [s].
        max_drac_mps2, max_drac_time_s: maximum DRAC [m/s^2] and when [s].
        pet_s, pet_time_s: post-encroachment time [s] and when [s].
    """

    ego: str
    foe: str
    begin_s: float
    end_s: float
    min_ttc_s: float
    min_ttc_time_s: float
    max_drac_mps2: float
    max_drac_time_s: float
    pet_s: float
    pet_time_s: float


@dataclasses.dataclass(frozen=True)
class SsmResult:
    """All conflicts of an SSM file and their extremes (inf TTC/PET, 0 DRAC if none)."""

    conflicts: tuple[SsmConflict, ...]

    @property
    def min_ttc_s(self) -> float:
        """Smallest TTC over all conflicts [s]."""
        return min((c.min_ttc_s for c in self.conflicts), default=math.inf)

    @property
    def max_drac_mps2(self) -> float:
        """Largest DRAC over all conflicts [m/s^2]."""
        return max((c.max_drac_mps2 for c in self.conflicts if not math.isnan(c.max_drac_mps2)),
                   default=0.0)

    @property
    def min_pet_s(self) -> float:
        """Smallest PET over all conflicts [s]."""
        return min((c.pet_s for c in self.conflicts), default=math.inf)


def parse_ssm(path: Path | str) -> SsmResult:
    """Parse the XML written by SUMO's SSM device (``SumoOptions.ssm_output``)."""
    p = Path(path)
    try:
        root = ET.parse(p).getroot()
    except (OSError, ET.ParseError) as err:
        reason = str(err).splitlines()[0] if str(err) else type(err).__name__
        raise SumoStartError(f"cannot read SSM output {p}: {reason}") from None
    conflicts = []
    for c in root.iter("conflict"):
        ttc, drac, pet = c.find("minTTC"), c.find("maxDRAC"), c.find("PET")
        conflicts.append(SsmConflict(
            ego=c.get("ego", ""), foe=c.get("foe", ""),
            begin_s=_na(c.get("begin"), math.nan), end_s=_na(c.get("end"), math.nan),
            min_ttc_s=_na(_attr(ttc, "value"), math.inf),
            min_ttc_time_s=_na(_attr(ttc, "time"), math.nan),
            max_drac_mps2=_na(_attr(drac, "value"), math.nan),
            max_drac_time_s=_na(_attr(drac, "time"), math.nan),
            pet_s=_na(_attr(pet, "value"), math.inf),
            pet_time_s=_na(_attr(pet, "time"), math.nan)))
    return SsmResult(tuple(conflicts))


def _attr(el: ET.Element | None, name: str) -> str | None:
    return None if el is None else el.get(name)


def _na(text: str | None, missing: float) -> float:
    if text is None or text.strip().upper() in ("NA", ""):
        return missing
    return float(text)
