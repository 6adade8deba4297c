"""``sumo-lc plan --plot``: the target is checked before planning, a folder gets plan.png and
the message names the file actually written (issue 13)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from sumo_lc.cli.main import main
from sumo_lc.cli.plan import PLAN_FIGURE_NAME, PlotPathError, figure_formats, plot_target

PNG = b"\x89PNG\r\n\x1a\n"


def test_an_unsupported_extension_is_refused_before_planning(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["plan", "--scenario", "case1_72kmh", "--plot", str(tmp_path / "a.xyz")]) == 2
    out, err = capsys.readouterr()
    assert out == ""  # nothing was planned or printed
    assert err.count("\n") == 1 and "cannot write a '.xyz' figure; allowed extensions:" in err
    for extension in ("pdf", "png", "svg"):
        assert extension in err.split("allowed extensions:")[1]
    assert not list(tmp_path.iterdir())


def test_a_folder_gets_plan_png_and_the_message_says_so(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    folder = tmp_path / "SOMEDIR"
    folder.mkdir()
    assert main(["plan", "--scenario", "case1_72kmh", "--plot", str(folder)]) == 0
    written = folder / PLAN_FIGURE_NAME
    assert written.read_bytes()[:8] == PNG
    assert f"plot written to {written}" in capsys.readouterr().out
    assert not (tmp_path / "SOMEDIR.png").exists()


def test_a_name_without_extension_gets_png_and_the_message_says_so(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["plan", "--scenario", "case1_72kmh", "--json", "--plot",
                 str(tmp_path / "noext")]) == 0
    assert (tmp_path / "noext.png").read_bytes()[:8] == PNG
    assert f"plot written to {tmp_path / 'noext.png'}" in capsys.readouterr().err


def test_plot_target_rules(tmp_path: Path) -> None:
    formats = {"png": "Portable Network Graphics", "pdf": "Portable Document Format"}
    assert plot_target(tmp_path, formats) == tmp_path / "plan.png"
    assert plot_target(tmp_path / "f.PDF", formats) == tmp_path / "f.PDF"
    with pytest.raises(PlotPathError, match="allowed extensions: pdf, png"):
        plot_target(tmp_path / "f.svg", formats)
    with pytest.raises(PlotPathError, match="does not exist"):
        plot_target(tmp_path / "no" / "f.png", formats)
    (tmp_path / "file").write_text("")
    with pytest.raises(PlotPathError, match="is not a folder"):
        plot_target(tmp_path / "file" / "f.png", formats)
    assert {"png", "pdf", "svg"} <= set(figure_formats())


def test_json_without_plot_does_not_import_matplotlib() -> None:
    code = ("import sys, io, contextlib\n"
            "from sumo_lc.cli.main import main\n"
            "with contextlib.redirect_stdout(io.StringIO()):\n"
            "    assert main(['plan', '--scenario', 'case1_72kmh', '--json']) == 0\n"
            "print('matplotlib' in sys.modules)\n")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          check=True, timeout=120)
    assert done.stdout.strip() == "False"
