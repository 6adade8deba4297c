"""A scenario file that is not UTF-8 is refused with one line naming the file (issue 13)."""

from __future__ import annotations

from pathlib import Path

import pytest

from sumo_lc.config.scenario import load_scenario
from sumo_lc.errors import ScenarioError


@pytest.mark.parametrize("data", [b"\xff\xfe", b"description = \"caf\xe9\"\n",
                                  b"[leader]\ngap = 30\n\x80"])
def test_a_scenario_that_is_not_utf8_is_one_line_naming_the_file(tmp_path: Path,
                                                                  data: bytes) -> None:
    path = tmp_path / "b.toml"
    path.write_bytes(data)
    with pytest.raises(ScenarioError) as caught:
        load_scenario(path)
    message = str(caught.value)
    assert message.startswith(f"{path}: not UTF-8 text (byte 0x")
    assert "UTF-8 encoded TOML" in message and "\n" not in message


def test_a_utf8_scenario_with_non_ascii_text_loads(tmp_path: Path) -> None:
    path = tmp_path / "ok.toml"
    path.write_text('description = "Überholen, 30 m"\n', encoding="utf-8")
    assert load_scenario(path).description == "Überholen, 30 m"
