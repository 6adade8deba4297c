"""The bad-input table (``tests/cli/bad_inputs.py``): every case ends with one line and its
exit code, through the real entry point; ``docs/bad-input.md`` is that table."""

from __future__ import annotations

from pathlib import Path

import pytest
from cli.bad_inputs import CASES, BadInput, CannotPrepare, markdown, prepared

from sumo_lc.cli.main import main

DOC = Path(__file__).resolve().parents[2] / "docs" / "bad-input.md"


@pytest.mark.parametrize("case", CASES, ids=[" ".join(c.argv)[:70] for c in CASES])
def test_bad_input_is_one_line_and_its_exit_code(
    case: BadInput, tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    monkeypatch.chdir(tmp_path)
    try:
        with prepared(case.setup, tmp_path):
            capsys.readouterr()
            code = main(list(case.argv))
    except CannotPrepare as why:
        pytest.skip(str(why))
    err = capsys.readouterr().err
    said = [line for line in err.splitlines() if line.startswith("sumo-lc:")]
    assert "Traceback" not in err, err
    assert len(said) == 1, err
    assert case.message in said[0], said[0]
    assert code == case.exit_code, err


def test_docs_bad_input_md_is_the_generated_table() -> None:
    """Regenerate with ``python -m tests.cli.bad_inputs > docs/bad-input.md``."""
    assert DOC.read_text(encoding="utf-8") == markdown()
