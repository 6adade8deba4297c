"""Speed of ``sumo-lc animate``: frames per second and total time for a 10 s run.

Makes one run folder (``traffic_dense`` seed 3, dense target-lane traffic, recorded for
``--duration`` simulated seconds), then animates it (1280x720, 25 fps: one frame per two
20 ms steps) four ways, in the same process:

* **blitted** (what ``sumo-lc animate`` does): static parts drawn once, each frame restores
  them and draws only the moving artists, pixels straight to ffmpeg;
* the same with the **GIF** as well (Pillow, 10 fps, half size);
* **naive, full redraw**: the same figure and writer, the whole figure drawn every frame;
* **matplotlib's FuncAnimation.save** with its FFMpegWriter (same ffmpeg, same x264 settings):
  what most animation code does; it redraws the whole figure and re-renders it through
  ``savefig`` for every frame.

    python benchmarks/bench_animate.py [--duration 10] [--repeats 3] [--baseline-frames 50]

The two baselines take a quarter of a second per frame, so they draw only the first
``--baseline-frames`` frames; their total for the whole run is projected from that rate
(marked). Writes a markdown table (median over the repeats) to ``docs/results/animate.md``
(:func:`doc_table.write_table`). Total time includes reading the
run folder (FCD trace, timeseries, scenario) and building the figure.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

import imageio_ffmpeg
import matplotlib
import matplotlib.pyplot as plt
from doc_table import options_note, write_table
from matplotlib.animation import FFMpegWriter, FuncAnimation

import sumo_lc
from sumo_lc.cosim.run import run_scenario
from sumo_lc.plots import animation
from sumo_lc.plots.animation import build_figure, draw_frame, frame_rows, load_run, render


def _funcanimation_save(folder: Path, out: Path, max_frames: int) -> int:
    """The usual way: FuncAnimation + FFMpegWriter.save (full redraw per frame)."""
    data = load_run(folder)
    fig = build_figure(data, blit=False)
    rows = frame_rows(data.ts)[:max_frames]
    matplotlib.rcParams["animation.ffmpeg_path"] = imageio_ffmpeg.get_ffmpeg_exe()

    def update(row: int) -> list:
        draw_frame(fig, data, int(row))
        return fig.animated()

    anim = FuncAnimation(fig.fig, update, frames=list(rows), blit=False, repeat=False,
                         cache_frame_data=False)
    writer = FFMpegWriter(fps=animation.DEFAULT_FPS, codec="libx264",
                          extra_args=["-preset", animation.X264_PRESET,
                                      "-crf", str(animation.X264_CRF), "-pix_fmt", "yuv420p"])
    anim.save(out, writer=writer, dpi=100)
    plt.close(fig.fig)
    return len(rows)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=10.0, help="simulated s of the run")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--baseline-frames", type=int, default=50,
                        help="frames the slow baselines draw (their total is projected)")
    args = parser.parse_args()
    n_base = args.baseline_frames
    with tempfile.TemporaryDirectory(prefix="bench_animate_") as tmp:
        folder = Path(tmp) / "run"
        scenario = sumo_lc.load_scenario("traffic_dense", [
            "simulation.seed=3", f"simulation.duration={args.duration}",
            f"simulation.record_after={min(args.duration, 120.0)}"])
        run = run_scenario(scenario, out_dir=folder)
        simulated = float(run.timeseries["time"].iloc[-1] - run.timeseries["time"].iloc[0])
        methods = {
            "blitted (sumo-lc animate)": lambda: render(load_run(folder),
                                                        mp4=folder / "a.mp4").frames,
            "blitted, MP4 + GIF": lambda: render(load_run(folder), mp4=folder / "b.mp4",
                                                 gif=folder / "b.gif").frames,
            "naive: full redraw per frame": lambda: render(
                load_run(folder), mp4=folder / "c.mp4", blit=False, max_frames=n_base).frames,
            "matplotlib FuncAnimation.save": lambda: _funcanimation_save(
                folder, folder / "d.mp4", n_base),
        }
        all_frames = len(frame_rows(run.timeseries))
        results: dict[str, tuple[int, float]] = {}
        for name, method in methods.items():
            times = []
            frames = 0
            for _ in range(args.repeats):
                start = time.perf_counter()
                frames = method()
                times.append(time.perf_counter() - start)
            results[name] = (frames, statistics.median(times))
        base = results["blitted (sumo-lc animate)"][1]
        projected = {name: (frames, seconds * all_frames / frames, frames < all_frames)
                     for name, (frames, seconds) in results.items()}
        rows = []
        for name, (frames, total, partial) in projected.items():
            mark = " (projected)" if partial else ""
            rows.append([name, frames, f"{all_frames / total:.1f}", f"{total:.2f}{mark}",
                         f"{total / base:.1f}"])
        sizes = {p.name: p.stat().st_size for p in folder.glob("[abcd].*")}
        notes = (f"Run: {scenario.name} seed 3, {simulated:.2f} s simulated, "
                 f"{len(run.timeseries)} steps, {animation.FRAME_SIZE_PX[0]}x"
                 f"{animation.FRAME_SIZE_PX[1]} at {animation.DEFAULT_FPS:g} fps, x264 "
                 f"{animation.X264_PRESET} crf {animation.X264_CRF}; median of {args.repeats}. "
                 "Files: " + ", ".join(f"{k} {v / 1e6:.2f} MB" for k, v in sorted(sizes.items()))
                 + f". {options_note(parser, args)}")
        write_table("animate", ("method", "frames drawn", "frames/s",
                                f"total for {all_frames} frames [s]", "x blitted time"),
                    rows, notes=notes)


if __name__ == "__main__":
    main()
