"""The animation of a run: written from the run folder with the expected frames and size,
the scene right (every vehicle within range, the plan and its circle at equal scale), and a
one-line error where it cannot be made."""

from __future__ import annotations

import shutil

import imageio_ffmpeg
import numpy as np
import pandas as pd
import pytest
from PIL import Image

from sumo_lc.cli.main import main
from sumo_lc.plots import animation
from sumo_lc.plots.animation import (
    EGO_ID,
    VIEW_RANGE_M,
    AnimationError,
    build_figure,
    draw_frame,
    expected_frames,
    frame_rows,
    load_run,
)


def _mp4(path) -> tuple[int, tuple[int, int], float]:
    """(frames, (width, height), fps) of an MP4, as ffmpeg reads it."""
    frames, _ = imageio_ffmpeg.count_frames_and_secs(str(path))
    reader = imageio_ffmpeg.read_frames(str(path))
    meta = next(reader)
    reader.close()
    return frames, tuple(meta["size"]), meta["fps"]


@pytest.mark.slow
def test_animate_writes_mp4_gif_and_still(short_runs, tmp_path, capsys):
    folder = tmp_path / "run"
    shutil.copytree(short_runs["case1"], folder)
    assert main(["animate", str(folder), "--gif", "--still", "1.0"]) == 0
    printed = capsys.readouterr().out.splitlines()
    assert printed[:3] == [str(folder / n) for n in ("run.mp4", "run.gif", "still-1s.png")]
    ts = pd.read_csv(folder / "timeseries.csv")
    span = float(ts["time"].iloc[-1] - ts["time"].iloc[0])
    assert span == pytest.approx(1.98)
    n = expected_frames(span)
    assert n == 50 == len(frame_rows(ts))  # 25 fps over 1.98 s, the first frame at 0
    assert _mp4(folder / "run.mp4") == (n, animation.FRAME_SIZE_PX, animation.DEFAULT_FPS)
    with Image.open(folder / "run.gif") as gif:
        assert gif.size == (640, 360)
        assert gif.n_frames == len(range(0, n, 3))  # every third frame: 8.3 fps
    with Image.open(folder / "still-1s.png") as still:
        assert still.size == animation.FRAME_SIZE_PX
    assert (folder / "still-1s.png").stat().st_size < 400_000


@pytest.mark.slow  # a whole run, then its animation (the writer is tested above)
def test_run_with_animate_writes_the_mp4(results_dir, capsys):
    out = results_dir / "animated"
    assert main(["run", "--scenario", "case1_72kmh", "--set", "simulation.duration=1",
                 "--out", str(out), "--animate"]) == 0
    assert "animation: run.mp4" in capsys.readouterr().out
    frames, size, _ = _mp4(out / "run.mp4")
    assert size == animation.FRAME_SIZE_PX and frames == expected_frames(0.98)


def test_the_scene_has_every_vehicle_in_range_and_the_plan_at_equal_scale(short_runs):
    case1 = load_run(short_runs["case1"])
    assert case1.plan is not None  # the paper's case: the plan rebuilt from the scenario
    fig = build_figure(case1)
    try:
        assert fig.circle is not None and fig.circle.axes is fig.close_up.ax
        assert fig.close_up.ax.get_aspect() == 1.0
        draw_frame(fig, case1, 10)
        assert fig.circle.get_visible() and fig.plan_line.get_visible()
        assert fig.reference.get_xydata().shape[0] > 1  # the reference ahead of the ego
    finally:
        animation.plt.close(fig.fig)

    dense = load_run(short_runs["dense"])
    assert dense.plan is None  # traffic: no plan rebuilt, the reference is drawn instead
    fig = build_figure(dense)
    try:
        row = len(dense.ts) - 1
        draw_frame(fig, dense, row)
        trace = dense.trace
        step = int(np.searchsorted(trace.time_s, dense.ts["time"].iloc[row] - 1e-6)
                   + dense.step_offset)
        ego_x = trace.x_m[step, trace.ids.index(EGO_ID)]
        near = np.isfinite(trace.x_m[step]) & (np.abs(trace.x_m[step] - ego_x) <= VIEW_RANGE_M)
        assert near.sum() > 3  # ego, leader and target-lane traffic
        assert len(fig.overview.boxes.get_paths()) == near.sum()
        assert len(fig.overview.labels.collection.get_paths()) == near.sum()  # their ids
        colours = {tuple(c) for c in fig.overview.boxes.get_facecolor()}
        assert len(colours) >= 3  # ego, leader, target-lane vehicles apart
    finally:
        animation.plt.close(fig.fig)


def test_a_folder_without_fcd_is_a_one_line_error(short_runs, tmp_path, capsys):
    folder = tmp_path / "nofcd"
    shutil.copytree(short_runs["case1"], folder)
    (folder / "fcd.xml").unlink()
    assert main(["animate", str(folder)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "fcd.xml" in err and "simulation.fcd" in err


def test_no_writer_is_a_one_line_error(short_runs, monkeypatch, capsys):
    monkeypatch.setattr(animation.Mp4Writer, "available", staticmethod(lambda: None))
    with pytest.raises(AnimationError, match=r"no MP4 writer.*imageio-ffmpeg"):
        animation.render(load_run(short_runs["case1"]), mp4=short_runs["case1"] / "x.mp4")
    assert main(["animate", str(short_runs["case1"])]) == 2
    assert capsys.readouterr().err.count("\n") == 1


@pytest.mark.parametrize("still, message", [
    ("99", "--still 99: expected a time in [0, 1.98] s"),
    ("-1", "--still -1: expected a time in [0, 1.98] s"),
    ("nan", "--still nan: expected a time in [0, 1.98] s"),
])
def test_a_still_outside_the_record_is_refused(short_runs, tmp_path, capsys, still, message):
    folder = tmp_path / "run"
    shutil.copytree(short_runs["case1"], folder)
    assert main(["animate", str(folder), "--still", still]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err
    assert not list(folder.glob("*.mp4")) and not list(folder.glob("still-*"))


def test_a_still_shows_the_step_asked_for(short_runs, tmp_path, monkeypatch):
    """--still 1.22 is drawn at t = 1.22 s (a step), not at the nearest 25 fps frame."""
    folder = tmp_path / "run"
    shutil.copytree(short_runs["case1"], folder)
    drawn: list[float] = []
    real = animation.draw_frame

    def spy(fig, data, row):
        drawn.append(float(data.ts["time"].iloc[row]))
        return real(fig, data, row)

    monkeypatch.setattr(animation, "draw_frame", spy)
    written = animation.animate_run(folder, still_at_s=1.22, mp4=False)
    assert written == [folder / "still-1.22s.png"]
    assert drawn[-1] == pytest.approx(1.22)


def test_animate_refuses_an_incomplete_cut_or_foreign_folder(short_runs, tmp_path, capsys):
    def copy(name):
        folder = tmp_path / name
        shutil.copytree(short_runs["case1"], folder)
        return folder

    incomplete = copy("incomplete")
    (incomplete / "INCOMPLETE").write_text("")
    cut = copy("cut")
    ts = pd.read_csv(cut / "timeseries.csv")
    ts.iloc[: len(ts) // 2].to_csv(cut / "timeseries.csv", index=False)
    foreign = copy("foreign")
    shutil.copy(short_runs["dense"] / "fcd.xml", foreign / "fcd.xml")
    for folder, said in ((incomplete, "the run folder is incomplete (INCOMPLETE marks it"),
                         (cut, "the record is cut short"),
                         (foreign, "the two files are from different runs")):
        before = {p.name for p in folder.iterdir()}
        assert main(["animate", str(folder)]) == 2, folder
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and said in err, err
        assert {p.name for p in folder.iterdir()} == before


def test_an_interrupted_or_failed_animation_leaves_the_good_files(short_runs, tmp_path,
                                                                  monkeypatch, capsys):
    folder = tmp_path / "run"
    shutil.copytree(short_runs["case1"], folder)
    (folder / "run.mp4").write_bytes(b"the good one")

    def interrupted(*args, **kwargs):
        kwargs["mp4"].write_bytes(b"half")
        raise KeyboardInterrupt

    monkeypatch.setattr(animation, "render", interrupted)
    with pytest.raises(KeyboardInterrupt):
        animation.animate_run(folder)
    assert (folder / "run.mp4").read_bytes() == b"the good one"
    assert sorted(p.name for p in folder.iterdir() if "partial" in p.name) == []

    def disk_full(*args, **kwargs):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(animation, "render", disk_full)
    assert main(["animate", str(folder)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "No space left on device" in err
    assert (folder / "run.mp4").read_bytes() == b"the good one"


def test_more_frames_than_steps_are_refused(short_runs, capsys):
    assert main(["animate", str(short_runs["case1"]), "--fps", "100000"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "at most --fps 50" in err


@pytest.mark.slow  # a run on the curve, then its scene
def test_on_the_curve_the_close_up_follows_the_bend_and_the_overview_straightens_it(
        run_case, tmp_path):
    folder = tmp_path / "curve"
    run_case("curve_left_case1", "simulation.duration=3", out_dir=folder)
    data = load_run(folder)
    assert data.lanes is not None and data.road_trace is not None and data.plan is None
    ego = data.trace.ids.index(EGO_ID)
    assert np.nanmax(np.abs(data.road_trace.y_m[:, ego])) < 4.0  # (s, d): across the road
    assert np.nanmax(data.trace.y_m[:, ego]) > 10.0  # network y: the bend climbs
    fig = build_figure(data)
    try:
        draw_frame(fig, data, len(data.ts) // 2)
        edges = fig.close_up.dashes.get_segments()[:2]  # right edge, left edge
        for edge in edges:
            near, far = edge[np.argmin(np.abs(edge[:, 0]))], edge[np.argmax(edge[:, 0])]
            # a left bend of radius about 400 m: the edge rises x^2 / 2R ahead of the ego
            rise = far[1] - near[1]
            assert rise == pytest.approx(far[0] ** 2 / (2 * 400.0), rel=0.15)
        boxes = fig.close_up.boxes.get_paths()
        assert len(boxes) == 2  # ego and leader, between the edges
        right_y, left_y = (edge[np.argmin(np.abs(edge[:, 0])), 1] for edge in edges)
        for box in boxes:
            assert right_y < box.vertices[:, 1].min() and box.vertices[:, 1].max() < left_y
    finally:
        animation.plt.close(fig.fig)
