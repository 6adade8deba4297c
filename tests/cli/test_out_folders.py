"""Output folders are checked up front (``--out`` of run and sweep, report's folder), and a
report that cannot be written is one line (issue 13)."""

from __future__ import annotations

import errno
import subprocess
from pathlib import Path

import pytest
from cli.bad_inputs import CannotPrepare, finished_sweep, tmpfs

import sumo_lc.report.output
from sumo_lc.cli.folders import OutputFolderError, prepare_out_folder
from sumo_lc.cli.main import main


def test_a_new_folder_is_created_and_kept(tmp_path: Path) -> None:
    assert prepare_out_folder(tmp_path / "a" / "b") == tmp_path / "a" / "b"
    assert (tmp_path / "a" / "b").is_dir() and not list((tmp_path / "a" / "b").iterdir())


def test_without_keep_nothing_is_left_behind(tmp_path: Path) -> None:
    prepare_out_folder(tmp_path / "a" / "b", keep=False)
    assert not (tmp_path / "a").exists()
    (tmp_path / "old").mkdir()
    prepare_out_folder(tmp_path / "old", keep=False)
    assert (tmp_path / "old").is_dir()  # an existing folder stays


@pytest.mark.parametrize(("out", "message"), [
    ("afile", "--out {tmp}/afile: is a file"),
    ("afile/x/y", "--out {tmp}/afile/x/y: is under {tmp}/afile, a file"),
])
def test_a_file_in_the_way_is_named(tmp_path: Path, out: str, message: str) -> None:
    (tmp_path / "afile").write_text("")
    with pytest.raises(OutputFolderError, match="^" + message.format(tmp=tmp_path)):
        prepare_out_folder(tmp_path / out)


def test_a_folder_that_cannot_be_created_is_one_line(tmp_path: Path) -> None:
    with pytest.raises(OutputFolderError, match="cannot create or write the folder"):
        prepare_out_folder(Path("/proc/sumo-lc-test/x"))


def test_a_read_only_sweep_reports_into_another_folder(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    try:
        with tmpfs(tmp_path / "sweep"):
            finished_sweep(tmp_path / "sweep")
            done = subprocess.run(["mount", "-o", "remount,ro", str(tmp_path / "sweep")],
                                  capture_output=True, check=False)
            if done.returncode:
                raise CannotPrepare("cannot remount read-only")
            code = main(["report", str(tmp_path / "sweep"), "--out", str(tmp_path / "rep"),
                         "--no-plots", "--bootstrap-resamples", "20"])
    except CannotPrepare as why:
        pytest.skip(str(why))
    assert code == 0, capsys.readouterr().err
    assert (tmp_path / "rep" / "summary.csv").is_file()


def test_a_report_that_cannot_be_written_is_one_line(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    finished_sweep(tmp_path / "sweep")

    def full(*args: object, **kwargs: object) -> list[Path]:
        raise OSError(errno.ENOSPC, "No space left on device", str(tmp_path / "sweep" / "x"))

    monkeypatch.setattr(sumo_lc.report.output, "write_report", full)
    code = main(["report", str(tmp_path / "sweep"), "--no-plots"])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "Traceback" not in err
    assert f"{tmp_path / 'sweep' / 'x'}: cannot write the report: No space left on device" in err
