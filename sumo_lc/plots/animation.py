"""An animation of one run, drawn from its folder's own files: ``run.mp4`` (and ``run.gif``).

The run folder (``sumo-lc run``) has every vehicle's pose each step (``fcd.xml``, SUMO's FCD
output: front bumper, navigational angle), the ego's record (``timeseries.csv``: speed, phase,
reference, gaps), the resolved ``scenario.toml`` (lane width, the ego's size) and
``kpis.csv`` (controller, seed, outcome, trigger). A frame shows:

* a bird's-eye **overview** following the ego, every vehicle within :data:`VIEW_RANGE_M`
  (the sensor range) as an oriented box with its id, lanes and lane markings (the road along
  the network's x; the lateral scale is stretched, the figure says by how much);
* a **close-up** at equal scale (circles are circles): the vehicles near the ego with their
  ids, the ego's trail, the reference ahead of the ego (the ``ref_x``, ``ref_y`` it will track,
  network coordinates) and, for the paper's no-traffic cases, the Bezier plan and its safety
  circle (rebuilt from the scenario with
  :func:`~sumo_lc.planning.planner.plan_manoeuvre`, drawn only if it matches the reference the
  run tracked); a time, speed and phase overlay;
* a **strip** of a_y, speed and gaps against time with a moving cursor.

Colours: ego red, leader blue, the target-lane leader green and follower orange, other
target-lane vehicles light green, the rest grey.

Rendering blits: the static parts (axes, lanes, the strip's curves) are drawn once, then each
frame restores that background and draws only the artists that move (vehicle boxes as one
collection per view, the ids and the overlay as collections of glyph outlines made once, a
few lines, the cursors), and hands the canvas's pixels to the encoder: ffmpeg from
``imageio-ffmpeg`` (its bundled binary) for MP4, Pillow for GIF, both as matplotlib movie
writers (:class:`~matplotlib.animation.AbstractMovieWriter`)
that take the pixels as drawn (matplotlib's own ``Animation.save`` redraws the whole figure
for every frame). :func:`render` with ``blit=False`` redraws the whole figure every frame
instead (the baseline of ``benchmarks/bench_animate.py``).
"""

from __future__ import annotations

import contextlib
import dataclasses
import enum
import math
import os
import time
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
from matplotlib.animation import AbstractMovieWriter
from matplotlib.artist import Artist
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import LineCollection, PathCollection, PolyCollection
from matplotlib.font_manager import FontProperties
from matplotlib.patches import Circle, Patch, Rectangle
from matplotlib.path import Path as MplPath
from matplotlib.textpath import TextPath, text_to_path
from matplotlib.transforms import Affine2D, IdentityTransform

from sumo_lc.config.scenario import Scenario, load_scenario
from sumo_lc.cosim.outputs import INCOMPLETE_MARKER
from sumo_lc.cosim.sumo.network import ego_lane_along_route, load_road
from sumo_lc.errors import SumoLcError
from sumo_lc.geometry.lanes import Lane
from sumo_lc.kpi.labels import axis_label, label, unit
from sumo_lc.kpi.run import change_side, path_kinematics
from sumo_lc.planning.planner import Plan, plan_manoeuvre

EGO_ID = "ego"
LEADER_ID = "leader"
"""The ids a run gives its ego and leader (:mod:`sumo_lc.cosim.sumo.routes`)."""
VIEW_RANGE_M = 200.0
"""The overview shows every vehicle within this distance along the road of the ego [m]
(the run's sensor range, :data:`sumo_lc.cosim.loop.SENSOR_RANGE_M`)."""
CLOSE_UP_BEHIND_M, CLOSE_UP_AHEAD_M = 25.0, 75.0
"""The close-up's window behind and ahead of the ego [m]."""
REFERENCE_AHEAD_S = 4.0
"""How far ahead in time the reference is drawn [s]."""
TRAIL_S = 5.0
"""How much of the ego's past path the close-up keeps [s]."""
PLAN_TOLERANCE_M = 0.1
"""A rebuilt plan is drawn only if it lies within this of the reference the run tracked [m]."""
DEFAULT_FPS = 25.0
GIF_FPS = 10.0
GIF_SCALE = 2
"""The GIF keeps every n-th frame (at most :data:`GIF_FPS` a second: 8.3 at 25 fps), each side
divided by :data:`GIF_SCALE`."""
FRAME_SIZE_PX = (1280, 720)
X264_PRESET, X264_CRF = "ultrafast", 25
"""H.264 settings: encoding, not drawing, is the slow part of a blitted animation at 720p
(``veryfast`` took 1.8x as long here for a third of the file size: 0.55 vs 1.9 MB for 14 s)."""
_DPI = 100
MP4_NAME, GIF_NAME = "run.mp4", "run.gif"
MPS_TO_KMH = 3.6


TRACE_MATCH_M = 0.05
"""How far apart (mean over the steps) the ego of ``fcd.xml`` and of ``timeseries.csv`` may be
[m]: fcd.xml rounds positions to 0.01 m."""


class AnimationError(SumoLcError):
    """A run folder that cannot be animated, or no movie writer for the format asked for."""


class Role(enum.Enum):
    """Who a vehicle is to the ego, which picks its colour."""

    EGO = "ego"
    LEADER = "leader"
    TARGET_LEADER = "target-lane leader"
    TARGET_FOLLOWER = "target-lane follower"
    TARGET_LANE = "other, in the target lane"
    OTHER = "other"


ROLE_COLOURS = {
    Role.EGO: "tab:red", Role.LEADER: "tab:blue", Role.TARGET_LEADER: "tab:green",
    Role.TARGET_FOLLOWER: "tab:orange", Role.TARGET_LANE: "#a8dba8", Role.OTHER: "0.65",
}
_ROLE_INDEX = {role: k for k, role in enumerate(Role)}
_RGBA = np.array([matplotlib.colors.to_rgba(ROLE_COLOURS[r]) for r in Role])


@dataclasses.dataclass(frozen=True)
class Trace:
    """Every vehicle's footprint each FCD step, network coordinates (NaN where absent).

    Attributes:
        time_s: step times (n,) [s], as ``fcd.xml`` labels them.
        ids: vehicle ids (v,).
        x_m, y_m: footprint centres (n, v) [m].
        yaw_rad: headings (n, v), CCW from +x [rad].
        length_m, width_m: sizes (v,) [m] from the vehicle types.
    """

    time_s: np.ndarray
    ids: tuple[str, ...]
    x_m: np.ndarray
    y_m: np.ndarray
    yaw_rad: np.ndarray
    length_m: np.ndarray
    width_m: np.ndarray


def _vtype_sizes(folder: Path) -> dict[str, tuple[float, float]]:
    """vType id -> (length, width) [m] from the run's route or vtype file (SUMO's defaults
    5 m x 1.8 m where a type does not say)."""
    sizes: dict[str, tuple[float, float]] = {}
    for name in ("vtypes.add.xml", "routes.rou.xml"):
        path = folder / name
        if path.is_file():
            for vt in ET.parse(path).getroot().iter("vType"):
                sizes.setdefault(vt.get("id", ""), (float(vt.get("length", 5.0)),
                                                    float(vt.get("width", 1.8))))
    return sizes


def read_trace(fcd: Path, sizes: dict[str, tuple[float, float]]) -> Trace:
    """Read SUMO's FCD output (``<timestep time><vehicle id x y angle type/>``): front bumpers
    and navigational degrees become footprint centres and yaw."""
    times: list[float] = []
    index: dict[str, int] = {}
    types: dict[str, str] = {}
    rows: list[tuple[int, int, float, float, float]] = []
    try:
        for _, elem in ET.iterparse(fcd, events=("end",)):
            if elem.tag == "vehicle":
                vid = elem.get("id", "")
                k = index.setdefault(vid, len(index))
                types.setdefault(vid, elem.get("type", ""))
                rows.append((len(times), k, float(elem.get("x", "nan")),
                             float(elem.get("y", "nan")), float(elem.get("angle", "90"))))
            elif elem.tag == "timestep":
                times.append(float(elem.get("time", "nan")))
                elem.clear()
    except ET.ParseError as err:
        raise AnimationError(f"{fcd}: not a readable FCD file: {err}") from None
    n, v = len(times), len(index)
    if n == 0 or EGO_ID not in index:
        raise AnimationError(f"{fcd}: no '{EGO_ID}' in the FCD trace")
    data = np.array(rows, dtype=float).reshape(-1, 5)
    step, veh = data[:, 0].astype(int), data[:, 1].astype(int)
    length = np.array([sizes.get(types[i], (5.0, 1.8))[0] for i in index])
    width = np.array([sizes.get(types[i], (5.0, 1.8))[1] for i in index])
    yaw = np.radians(90.0 - data[:, 4])
    x, y, heading = (np.full((n, v), np.nan) for _ in range(3))
    half = 0.5 * length[veh]
    x[step, veh] = data[:, 2] - half * np.cos(yaw)
    y[step, veh] = data[:, 3] - half * np.sin(yaw)
    heading[step, veh] = yaw
    return Trace(np.array(times), tuple(index), x, y, heading, length, width)


@dataclasses.dataclass(frozen=True)
class PlanOverlay:
    """The Bezier plan in network coordinates: its path and safety circle [m]."""

    x_m: np.ndarray
    y_m: np.ndarray
    circle_x_m: float
    circle_y_m: float
    radius_m: float
    start_s: float


@dataclasses.dataclass(frozen=True)
class RunData:
    """What the animation reads from a run folder.

    ``lane0_y_m`` is the network y of the ego lane's centre [m] (lateral positions are drawn
    from it), ``n_lanes`` the lanes drawn; the FCD step of timeseries row ``i`` is the step
    whose time is the row's, plus ``step_offset`` (SUMO labels a step by its start, the
    timeseries by its end); ``plan`` the rebuilt Bezier plan, if any. On a bent road
    (:func:`is_bent`) ``lanes`` are the lanes along the route side by side (rightmost first)
    and ``road_trace`` the trace in the ego lane's (s, d) frame: the overview draws the road
    straightened (x = s, y = d), the close-up as it is, turned to the road's heading at the
    ego; on a straight road both are None and both views draw network coordinates.
    """

    folder: Path
    scenario: Scenario
    title: str
    ts: pd.DataFrame
    trace: Trace
    lane0_y_m: float
    n_lanes: int
    step_offset: int
    plan: PlanOverlay | None
    lanes: tuple[Lane, ...] | None = None
    road_trace: Trace | None = None
    side: int = 1
    """The road frame's side of the run's change (-1 to the right, from ``kpis.csv``'s
    lanes): the handedness of the a_y strip on a bent road, as the KPIs'."""


def is_bent(ts: pd.DataFrame) -> bool:
    """Whether the run's road bends (its record has a nonzero ``lane_curvature``)."""
    return "lane_curvature" in ts and bool(np.any(ts["lane_curvature"].to_numpy(float)))


def _road_trace(trace: Trace, lane: Lane) -> Trace:
    """``trace`` in ``lane``'s (s, d) frame: x = s, y = d, yaw relative to the lane."""
    ok = np.isfinite(trace.x_m)
    x, y, yaw = (np.full(trace.x_m.shape, np.nan) for _ in range(3))
    sd = lane.project(np.stack((trace.x_m[ok], trace.y_m[ok]), -1))
    x[ok], y[ok] = sd.s_m, sd.d_m
    yaw[ok] = trace.yaw_rad[ok] - lane.heading_at(np.clip(sd.s_m, lane.start_s_m,
                                                          lane.end_s_m))
    return dataclasses.replace(trace, x_m=x, y_m=y, yaw_rad=yaw)


def _read_kpis(folder: Path) -> dict[str, Any]:
    path = folder / "kpis.csv"
    if not path.is_file():
        return {}
    frame = pd.read_csv(path)
    return {str(k): v for k, v in frame.iloc[0].items()} if len(frame) else {}


def _need(folder: Path, name: str, why: str) -> Path:
    path = folder / name
    if not path.is_file():
        raise AnimationError(f"{folder}: no {name} ({why}); is it a 'sumo-lc run' folder?")
    return path


def _rebuild_plan(scenario: Scenario, kpis: dict[str, Any], ts: pd.DataFrame,
                  trace: Trace, lane0_y: float) -> PlanOverlay | None:
    """The paper's plan rebuilt from the scenario, for a Bezier controller on an empty road
    (only ego and leader in the trace); None when that is not the case or when the rebuilt
    plan does not lie on the reference the run tracked."""
    controller = str(kpis.get("controller", ""))
    modes = {"bezier-variable": "variable", "bezier-constant": "constant"}
    if controller not in modes or set(trace.ids) - {EGO_ID, LEADER_ID}:
        return None
    changing = np.flatnonzero(ts["phase"].astype(str).to_numpy() == "lane_change")
    if not changing.size or not ts["ref_x"].notna().any():
        return None
    trigger = float(kpis.get("trigger_time_s", math.nan))
    if not math.isfinite(trigger):
        trigger = float(ts["time"].iloc[changing[0]])
    config = dataclasses.replace(scenario.planner, velocity_mode=modes[controller])
    try:
        # the run's kpis.csv holds the v_max it planned with (the road's limit for -1)
        config = config.resolved(float(kpis.get("v_max_mps", math.nan)))
        plan: Plan = plan_manoeuvre(scenario.situation, config)
    except ValueError:
        return None
    except SumoLcError:
        return None
    dense = plan.dense
    rows = changing[ts["time"].to_numpy(float)[changing] <= trigger + dense.time_s[-1]]
    tau = ts["time"].to_numpy(float)[rows] - trigger
    keep = tau >= 0.0
    rows, tau = rows[keep], tau[keep]
    if rows.size < 5:
        return None
    ref_x = ts["ref_x"].to_numpy(float)[rows]
    ref_y = ts["ref_y"].to_numpy(float)[rows]
    origin_x = float(np.median(ref_x - np.interp(tau, dense.time_s, dense.x_m)))
    dx = ref_x - origin_x - np.interp(tau, dense.time_s, dense.x_m)
    dy = ref_y - lane0_y - np.interp(tau, dense.time_s, dense.y_m)
    if max(np.abs(dx).max(), np.abs(dy).max()) > PLAN_TOLERANCE_M:
        return None
    c = plan.circle
    return PlanOverlay(dense.x_m + origin_x, dense.y_m + lane0_y, c.centre_x_m + origin_x,
                       c.centre_y_m + lane0_y, c.radius_m, trigger)


def load_run(folder: Path | str) -> RunData:
    """Read a run folder for the animation (raises :class:`AnimationError` if it lacks what
    the animation needs)."""
    folder = Path(folder)
    if not folder.is_dir():
        raise AnimationError(f"{folder}: no such run folder")
    if (folder / INCOMPLETE_MARKER).exists():
        raise AnimationError(f"{folder}: the run folder is incomplete ({INCOMPLETE_MARKER} marks "
                             "it: its run failed or is still being written); run it again")
    ts = pd.read_csv(_need(folder, "timeseries.csv", "the ego's record"))
    scenario = load_scenario(_need(folder, "scenario.toml", "the resolved scenario"))
    fcd = _need(folder, "fcd.xml", "every vehicle's pose; runs with simulation.fcd=false "
                                   "have none")
    trace = read_trace(fcd, _vtype_sizes(folder))
    kpis = _read_kpis(folder)
    if ts.empty:
        raise AnimationError(f"{folder}/timeseries.csv: no rows")
    ego = trace.ids.index(EGO_ID)
    w = scenario.road.lane_width
    # one clock for both files; the alignment on the ego's centre also reads folders of
    # runs whose timeseries.csv was stamped a step later, and finds an fcd.xml of another run
    shift = scenario.ego.cg_to_front - 0.5 * scenario.ego.length  # CoM -> footprint centre
    ts_cx = (ts["sumo_ego_x"].to_numpy(float)
             + shift * np.cos(ts["ego_heading"].to_numpy(float)))
    best, step_offset = math.inf, 0
    ts_t = ts["time"].to_numpy(float)
    for candidate in (-1, 0, 1, 2):
        steps = np.searchsorted(trace.time_s, ts_t - 1e-6) + candidate
        ok = (steps >= 0) & (steps < trace.time_s.size)
        err = np.nanmean(np.abs(trace.x_m[steps[ok], ego] - ts_cx[ok])) if ok.any() else math.inf
        if err < best:
            best, step_offset = err, candidate
    if not best <= TRACE_MATCH_M:
        raise AnimationError(f"{folder}: fcd.xml does not trace the ego of timeseries.csv (its "
                             f"centre {best:.3g} m away on average, at most {TRACE_MATCH_M} m): "
                             "the two files are from different runs")
    dt = scenario.simulation.step_length
    trace_end = float(trace.time_s[-1]) - step_offset * dt
    if ts_t[-1] < trace_end - 1.5 * dt:
        raise AnimationError(f"{folder}: timeseries.csv ends at {ts_t[-1]:g} s, fcd.xml at "
                             f"{trace_end:g} s: the record is cut short")
    lanes = road_trace = None
    if is_bent(ts):
        road = load_road(scenario.network_path,
                         route=tuple(scenario.road.ego_route.split()) or None)
        lanes = ego_lane_along_route(road.net_path, road.route_edges,
                                     f"{road.edge_id}_{scenario.road.ego_lane}"
                                     ).beside(road.edge_id)
        road_trace = _road_trace(trace, lanes[0])
    lateral = (trace if road_trace is None else road_trace).y_m
    first = int(np.flatnonzero(np.isfinite(lateral[:, ego]))[0])
    lane_index = int(ts["lane_index"].iloc[0]) if "lane_index" in ts else 0
    lane0_y = float(lateral[first, ego]) - lane_index * w if road_trace is None else 0.0
    finite_y = lateral[np.isfinite(lateral)]
    n_lanes = max(2, int(np.floor((finite_y.max() - lane0_y) / w + 0.5)) + 1)
    if lanes is not None:
        n_lanes = min(n_lanes, len(lanes))
    plan = _rebuild_plan(scenario, kpis, ts, trace, lane0_y) if lanes is None else None
    name = kpis.get("scenario", scenario.name)
    title = (f"{name} - {kpis.get('controller', '?')}, seed {kpis.get('seed', '?')}: "
             f"{kpis.get('outcome', '?')}")
    side = (change_side(int(kpis["origin_lane"]), int(kpis["target_lane"]))
            if "origin_lane" in kpis and "target_lane" in kpis else 1)
    return RunData(folder, scenario, title, ts, trace, lane0_y, n_lanes, step_offset, plan,
                   lanes, road_trace, side)


def frame_rows(ts: pd.DataFrame, fps: float = DEFAULT_FPS, speed: float = 1.0) -> np.ndarray:
    """The timeseries row of each frame: one frame every ``speed / fps`` simulated seconds
    from the first row to the last (playback ``speed`` 1 = real time)."""
    t = ts["time"].to_numpy(float)
    period = speed / fps
    n = math.floor((t[-1] - t[0]) / period + 1e-9) + 1
    wanted = t[0] + period * np.arange(n)
    return np.clip(np.searchsorted(t, wanted - 1e-9), 0, t.size - 1)


def expected_frames(duration_s: float, fps: float = DEFAULT_FPS, speed: float = 1.0) -> int:
    """How many frames a run whose record spans ``duration_s`` gets."""
    return math.floor(duration_s * fps / speed + 1e-9) + 1


# --------------------------------------------------------------------------- the figure


def _box_vertices(cx: np.ndarray, cy: np.ndarray, yaw: np.ndarray, length: np.ndarray,
                  width: np.ndarray) -> np.ndarray:
    """Corners (k, 4, 2) of oriented rectangles."""
    c, s = np.cos(yaw), np.sin(yaw)
    hl, hw = 0.5 * length, 0.5 * width
    corners = np.array([(1, 1), (1, -1), (-1, -1), (-1, 1)], dtype=float)
    dx = corners[None, :, 0] * hl[:, None]
    dy = corners[None, :, 1] * hw[:, None]
    return np.stack([cx[:, None] + dx * c[:, None] - dy * s[:, None],
                     cy[:, None] + dx * s[:, None] + dy * c[:, None]], axis=-1)


class _Labels:
    """Vehicle ids drawn as one collection of glyph outlines, one outline per id made once:
    a frame moves and swaps outlines instead of laying out and rasterising text (which costs
    about 1 ms per label per frame)."""

    def __init__(self, ax: plt.Axes, size_pt: float) -> None:
        self.ax = ax
        self.size_pt = size_pt
        self.half_widths: dict[str, float] = {}
        self.scale = _DPI / 72.0  # outlines in points -> pixels
        self.font = FontProperties(size=size_pt)
        self.outlines: dict[str, MplPath] = {}
        self.collection = PathCollection([], offsets=np.empty((0, 2)),
                                         offset_transform=ax.transData, facecolors="k",
                                         edgecolors="none", zorder=4)
        self.collection.set_transform(IdentityTransform())
        ax.add_collection(self.collection)

    def outline(self, text: str) -> MplPath:
        """The id's outline in pixels, centred above its anchor."""
        if text not in self.outlines:
            path = TextPath((0.0, 0.0), text, size=self.size_pt, prop=self.font)
            ext = path.get_extents()
            place = Affine2D().translate(-0.5 * (ext.x0 + ext.x1), 2.0).scale(self.scale)
            self.outlines[text] = place.transform_path(path)
            self.half_widths[text] = 0.5 * (ext.x1 - ext.x0) * self.scale
        return self.outlines[text]

    def show(self, texts: Sequence[str], xy: np.ndarray) -> None:
        """The ids at their anchors, each moved along x as far as needed to stay whole inside
        the axes (an id near the edge of the view is not cut)."""
        self.collection.set_paths([self.outline(t) for t in texts])
        xy = xy.reshape(-1, 2)
        if len(texts):
            px = self.ax.transData.transform(xy)
            box = self.ax.bbox
            half = np.array([self.half_widths[t] for t in texts])
            px[:, 0] = np.clip(px[:, 0], box.x0 + half, np.maximum(box.x0 + half,
                                                                    box.x1 - half))
            xy = self.ax.transData.inverted().transform(px)
        self.collection.set_offsets(xy)


class _Readout:
    """One line of monospace text (the time, speed and phase overlay) drawn from cached glyph
    outlines placed at the font's fixed advance: a frame builds no text layout."""

    def __init__(self, fig: plt.Figure, x_frac: float, y_frac: float, size_pt: float) -> None:
        self.font = FontProperties(family="monospace", size=size_pt)
        self.size_pt = size_pt
        scale = _DPI / 72.0
        width_pt, _, _ = text_to_path.get_text_width_height_descent("0" * 20, self.font,
                                                                    ismath=False)
        self.advance_px = width_pt / 20 * scale
        w_px, h_px = FRAME_SIZE_PX
        self.origin = (x_frac * w_px, y_frac * h_px)
        self.glyphs: dict[str, MplPath] = {}
        self.place = Affine2D().scale(scale)
        self.collection = PathCollection([], offsets=np.empty((0, 2)),
                                         offset_transform=IdentityTransform(),
                                         facecolors="k", edgecolors="none", zorder=6)
        self.collection.set_transform(IdentityTransform())
        fig.add_artist(self.collection)

    def glyph(self, char: str) -> MplPath:
        if char not in self.glyphs:
            path = TextPath((0.0, 0.0), char, size=self.size_pt, prop=self.font)
            self.glyphs[char] = self.place.transform_path(path)
        return self.glyphs[char]

    def show(self, text: str) -> None:
        at = [k for k, ch in enumerate(text) if not ch.isspace()]
        self.collection.set_paths([self.glyph(text[k]) for k in at])
        x0, y0 = self.origin
        self.collection.set_offsets(np.column_stack(
            [x0 + self.advance_px * np.array(at, dtype=float), np.full(len(at), y0)]))


@dataclasses.dataclass
class _View:
    """One bird's-eye axes: its boxes, id labels and lane-marking dashes (all animated)."""

    ax: plt.Axes
    x_min: float
    x_max: float
    boxes: PolyCollection
    labels: _Labels
    dashes: LineCollection

    def artists(self) -> list[Artist]:
        return [self.dashes, self.boxes, self.labels.collection]


@dataclasses.dataclass
class AnimationFigure:
    """The figure and every artist a frame moves (see :func:`build_figure`)."""

    fig: plt.Figure
    overview: _View
    close_up: _View
    trail: plt.Line2D
    reference: plt.Line2D
    plan_line: plt.Line2D | None
    circle: Circle | None
    overlay: _Readout
    strip_axes: tuple[plt.Axes, ...]
    cursors: list[plt.Line2D]
    dots: list[tuple[plt.Line2D, np.ndarray]]

    def animated(self) -> list[Artist]:
        """Every artist that changes between frames, in drawing order."""
        out: list[Artist] = [*self.overview.artists(), *self.close_up.artists(), self.trail,
                             self.reference]
        if self.plan_line is not None and self.circle is not None:
            out += [self.plan_line, self.circle]
        out += [self.overlay.collection, *self.cursors, *(d for d, _ in self.dots)]
        return out


def _draw_road(ax: plt.Axes, n_lanes: int, w: float, x_min: float, x_max: float) -> None:
    """Road surface and edges (static); the dashed markings between lanes move (animated)."""
    ax.add_patch(Rectangle((x_min, -w / 2), x_max - x_min, n_lanes * w, color="0.93", lw=0,
                           zorder=0))
    for y in (-w / 2, (n_lanes - 0.5) * w):
        ax.axhline(y, color="0.25", lw=1.2, zorder=1)


def _view(ax: plt.Axes, data: RunData, x_min: float, x_max: float, y_pad: float,
          label_size: float, shaped: bool = False) -> _View:
    """One bird's-eye view; ``shaped``: its road is drawn each frame as it bends (the edges
    and markings with the dashes), not as a static straight strip."""
    w = data.scenario.road.lane_width
    if not shaped:
        _draw_road(ax, data.n_lanes, w, x_min, x_max)
    ax.set_xlim(x_min, x_max)
    ax.set_ylim(-w / 2 - y_pad, (data.n_lanes - 0.5) * w + y_pad)
    dashes = LineCollection([], colors="0.25", linewidths=1.0, zorder=1, animated=True)
    ax.add_collection(dashes)
    boxes = PolyCollection([], edgecolors="k", linewidths=0.5, zorder=3, animated=True)
    ax.add_collection(boxes)
    return _View(ax, x_min, x_max, boxes, _Labels(ax, label_size), dashes)


def build_figure(data: RunData, *, blit: bool = True) -> AnimationFigure:
    """The animation's figure, its static parts drawn and its moving artists made (``animated``
    when ``blit``, so that a full draw leaves them out)."""
    w = data.scenario.road.lane_width
    width_px, height_px = FRAME_SIZE_PX
    fig = plt.figure(figsize=(width_px / _DPI, height_px / _DPI), dpi=_DPI)
    fig.text(0.01, 0.975, data.title, fontsize=12, va="top", weight="bold")
    left, right = 0.055, 0.985

    ov = fig.add_axes((left, 0.705, right - left, 0.165))
    overview = _view(ov, data, -VIEW_RANGE_M, VIEW_RANGE_M, 1.0, 6.5)
    ov_h_m = (data.n_lanes * w + 2.0)
    stretch = (2 * VIEW_RANGE_M / ((right - left) * width_px)) / (ov_h_m / (0.165 * height_px))
    ov.set_title(f"every vehicle within {VIEW_RANGE_M:g} m (lateral scale x{stretch:.1f}"
                 f"{'; the road straightened: x along it, y across' if data.lanes else ''}); "
                 "the box: the close-up's window", fontsize=8, loc="left")
    ov.set_ylabel(axis_label("road_y"), fontsize=7)
    ov.set_xlabel("x relative to the ego [m]", fontsize=7, labelpad=0)
    ov.tick_params(labelsize=7)
    ov.add_patch(Rectangle((-CLOSE_UP_BEHIND_M, -w / 2 - 0.8), CLOSE_UP_BEHIND_M + CLOSE_UP_AHEAD_M,
                           data.n_lanes * w + 1.6, fill=False, ls="--", lw=0.8, color="0.3",
                           zorder=5))

    cu = fig.add_axes((left, 0.43, right - left, 0.19))
    cu_w_m = CLOSE_UP_BEHIND_M + CLOSE_UP_AHEAD_M
    cu_h_m = cu_w_m * (0.19 * height_px) / ((right - left) * width_px)
    road_h = data.n_lanes * w
    close_up = _view(cu, data, -CLOSE_UP_BEHIND_M, CLOSE_UP_AHEAD_M,
                     max(0.5, (cu_h_m - road_h) / 2), 7.5, shaped=data.lanes is not None)
    cu.set_aspect("equal", adjustable="datalim")
    cu.set_xlabel("x relative to the ego [m]", fontsize=8, labelpad=1)
    cu.set_ylabel(axis_label("road_y"), fontsize=7)
    cu.tick_params(labelsize=7)
    cu.set_title("close-up, equal scale: reference ahead (dashed), trail, plan and safety "
                 "circle where there is one", fontsize=8, loc="left")
    (trail,) = cu.plot([], [], color="tab:red", lw=1.0, alpha=0.5, zorder=2, animated=blit)
    (reference,) = cu.plot([], [], color="k", lw=1.3, ls="--", zorder=5, animated=blit)
    plan_line = circle = None
    if data.plan is not None:
        (plan_line,) = cu.plot([], [], color="tab:purple", lw=1.6, alpha=0.8, zorder=4,
                               animated=blit)
        circle = Circle((0, 0), data.plan.radius_m, fill=False, color="tab:purple", lw=1.5,
                        zorder=5, animated=blit)
        cu.add_patch(circle)
    overlay = _Readout(fig, 0.01, 0.905, 11.0)
    overlay.collection.set_animated(blit)
    handles = [Patch(facecolor=ROLE_COLOURS[r], edgecolor="k", lw=0.5, label=r.value)
               for r in Role]
    if data.plan is not None:
        handles.append(Patch(facecolor="none", edgecolor="tab:purple", label="plan, circle"))
    fig.legend(handles=handles, loc="upper right", bbox_to_anchor=(0.995, 0.995), ncols=4,
               fontsize=7.5, frameon=False)

    strip_axes, cursors, dots = _strips(fig, data, left, right, blit)
    for view in (overview, close_up):
        for a in view.artists():
            a.set_animated(blit)
    return AnimationFigure(fig, overview, close_up, trail, reference, plan_line, circle,
                           overlay, strip_axes, cursors, dots)


def _per_vehicle(ts: pd.DataFrame, prefix: str) -> np.ndarray:
    """``<prefix>_gap`` with a break (NaN) where ``<prefix>_id`` changes: no line joins the
    gaps of two vehicles."""
    gap = ts[f"{prefix}_gap"].to_numpy(float).copy()
    ids = np.where(ts[f"{prefix}_id"].isna(), "", ts[f"{prefix}_id"].astype(str))
    gap[1:][ids[1:] != ids[:-1]] = np.nan
    return gap


def _strips(fig: plt.Figure, data: RunData, left: float, right: float, blit: bool
            ) -> tuple[tuple[plt.Axes, ...], list[plt.Line2D], list[tuple[plt.Line2D,
                                                                             np.ndarray]]]:
    """a_y, speed and gaps against time (static curves), a cursor and dots (animated)."""
    ts = data.ts
    t = ts["time"].to_numpy(float)
    kin = path_kinematics(t, ts, data.side)  # as the KPIs: the Cartesian path
    panels = (
        ("lateral acceleration", axis_label("ay_from_positions") if data.side == 1
         else f"{label('ay_from_positions')}, + to the right [{unit('ay_from_positions')}]",
         [("ego (from positions)", kin.ay_mps2, "tab:red"),
          ("reference", ts["ref_ay"].to_numpy(float), "k")]),
        ("speed", f"speed [{unit('ego_speed')}]",
         [("ego", ts["ego_speed"].to_numpy(float), "tab:red"),
          ("leader", ts["leader_speed"].to_numpy(float), "tab:blue")]),
        ("gaps", f"gap [{unit('gap_to_leader')}]",
         [("to the leader", ts["gap_to_leader"].to_numpy(float), "tab:blue"),
          ("to the target-lane leader", _per_vehicle(ts, "target_leader"), "tab:green"),
          ("of the target-lane follower", _per_vehicle(ts, "target_follower"),
           "tab:orange")]),
    )
    width = (right - left - 0.1) / 3
    axes, cursors, dots = [], [], []
    for k, (title, ylabel, lines) in enumerate(panels):
        ax = fig.add_axes((left + k * (width + 0.05), 0.08, width, 0.26))
        for name, values, colour in lines:
            if np.isfinite(values).any():
                ax.plot(t, values, color=colour, lw=1.3, label=name)
                (dot,) = ax.plot([], [], "o", color=colour, ms=5, animated=blit)
                dots.append((dot, values))
        if t[-1] > t[0]:
            ax.set_xlim(t[0], t[-1])
        ax.set_title(title, fontsize=9)
        ax.set_xlabel(axis_label("time"), fontsize=8)
        ax.set_ylabel(ylabel, fontsize=8)
        ax.tick_params(labelsize=7)
        ax.grid(alpha=0.3)
        if ax.lines:
            ax.legend(fontsize=6.5, loc="best")
        cursors.append(ax.axvline(t[0], color="k", lw=1.0, animated=blit))
        axes.append(ax)
    return tuple(axes), cursors, dots


# --------------------------------------------------------------------------- one frame


def _roles(data: RunData, row: int, ids: Sequence[str], y_rel: np.ndarray) -> np.ndarray:
    ts = data.ts
    w = data.scenario.road.lane_width
    target_leader = str(ts["target_leader_id"].iloc[row]) if "target_leader_id" in ts else ""
    target_follower = (str(ts["target_follower_id"].iloc[row])
                       if "target_follower_id" in ts else "")
    out = np.empty(len(ids), dtype=int)
    for k, vid in enumerate(ids):
        if vid == EGO_ID:
            role = Role.EGO
        elif vid == LEADER_ID:
            role = Role.LEADER
        elif vid == target_leader:
            role = Role.TARGET_LEADER
        elif vid == target_follower:
            role = Role.TARGET_FOLLOWER
        elif abs(y_rel[k] - w) < w / 2:
            role = Role.TARGET_LANE
        else:
            role = Role.OTHER
        out[k] = _ROLE_INDEX[role]
    return out


def _lane_dashes(view: _View, data: RunData, ego_x: float) -> list[np.ndarray]:
    """Dashed markings between lanes (3 m dash, 9 m gap, fixed on the road)."""
    period, dash = 12.0, 3.0
    w = data.scenario.road.lane_width
    start = math.floor((ego_x + view.x_min) / period) * period - ego_x
    xs = np.arange(start, view.x_max, period)
    segs = []
    for lane in range(1, data.n_lanes):
        y = (lane - 0.5) * w
        segs += [np.array([[x, y], [x + dash, y]]) for x in xs]
    return segs


def _close_up_frame(lane: Lane, s_m: float) -> Any:
    """Network points to the close-up's frame at arc length ``s_m`` of ``lane``: origin on
    its centre line there, x along its heading (a rigid turn: shapes as they are)."""
    p = lane.position(s_m, 0.0)
    heading = float(lane.heading_at(s_m))
    c, s = math.cos(heading), math.sin(heading)

    def to_local(x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        dx, dy = np.asarray(x, dtype=float) - p[0], np.asarray(y, dtype=float) - p[1]
        return c * dx + s * dy, -s * dx + c * dy

    return to_local


def _shaped_road(view: _View, data: RunData, ego_s_m: float, to_local: Any
                 ) -> list[np.ndarray]:
    """The road's edges (solid, every 2 m) and the markings between lanes (3 m dash, 9 m gap,
    fixed on the road) around arc length ``ego_s_m``, in the close-up's frame."""
    assert data.lanes is not None
    lane0 = data.lanes[0]
    w = data.scenario.road.lane_width
    lo = max(lane0.start_s_m, ego_s_m + view.x_min - 10.0)
    hi = min(lane0.end_s_m, ego_s_m + view.x_max + 10.0)
    s_edge = np.arange(lo, hi, 2.0)
    segs = []
    for d in (-0.5 * w, (data.n_lanes - 0.5) * w):
        ex, ey = to_local(*lane0.position(s_edge, d).T)
        segs.append(np.column_stack((ex, ey)))
    period, dash = 12.0, 3.0
    starts = np.arange(math.floor(lo / period) * period, hi - dash, period)
    starts = starts[starts >= lo]
    for lane in range(1, data.n_lanes):
        d = (lane - 0.5) * w
        a = np.column_stack(to_local(*lane0.position(starts, d).T))
        b = np.column_stack(to_local(*lane0.position(starts + dash, d).T))
        segs += [np.array([p, q]) for p, q in zip(a, b, strict=True)]
    return segs


def _update_view(view: _View, verts: np.ndarray, colours: np.ndarray, ids: Sequence[str],
                 cx_rel: np.ndarray, cy_rel: np.ndarray, half_w: np.ndarray,
                 dashes: list[np.ndarray]) -> None:
    inside = (cx_rel >= view.x_min - 5.0) & (cx_rel <= view.x_max + 5.0)
    view.boxes.set_verts(list(verts[inside]))
    view.boxes.set_facecolor(colours[inside].tolist())
    view.dashes.set_segments(dashes)
    shown = np.flatnonzero(inside & (cx_rel >= view.x_min) & (cx_rel <= view.x_max))
    view.labels.show([ids[int(k)] for k in shown],
                     np.column_stack([cx_rel[shown], cy_rel[shown] + half_w[shown]]))


def overlay_text(data: RunData, row: int) -> str:
    """The time, speed and phase line of timeseries row ``row``."""
    ts = data.ts
    speed = float(ts["ego_speed"].iloc[row])
    phase = str(ts["phase"].iloc[row]).replace("_", " ")
    return (f"t = {float(ts['time'].iloc[row]):6.2f} s   v = {speed:5.2f} m/s "
            f"({speed * MPS_TO_KMH:5.1f} km/h)   phase: {phase}")


def draw_frame(fig: AnimationFigure, data: RunData, row: int) -> None:
    """Move every animated artist to the state of timeseries row ``row``."""
    ts, trace = data.ts, data.trace
    step = int(np.clip(np.searchsorted(trace.time_s, ts["time"].iloc[row] - 1e-6)
                       + data.step_offset, 0, trace.time_s.size - 1))
    drawn = trace if data.road_trace is None else data.road_trace  # the overview's
    x, y = drawn.x_m[step], drawn.y_m[step]
    ego = trace.ids.index(EGO_ID)
    ego_x = float(x[ego])
    present = np.isfinite(x) & (np.abs(x - ego_x) <= VIEW_RANGE_M)
    idx = np.flatnonzero(present)
    ids = [trace.ids[k] for k in idx]
    cx_rel = x[idx] - ego_x
    cy_rel = y[idx] - data.lane0_y_m
    verts = _box_vertices(cx_rel, cy_rel, drawn.yaw_rad[step, idx], trace.length_m[idx],
                          trace.width_m[idx])
    colours = _RGBA[_roles(data, row, ids, cy_rel)]
    half_w = 0.5 * trace.width_m[idx]
    _update_view(fig.overview, verts, colours, ids, cx_rel, cy_rel, half_w,
                 _lane_dashes(fig.overview, data, ego_x))
    t = ts["time"].to_numpy(float)
    dt = float(np.median(np.diff(t))) if t.size > 1 else 0.02
    past = slice(max(0, row - int(TRAIL_S / dt)), row + 1)
    ahead = slice(row, row + int(REFERENCE_AHEAD_S / dt) + 1)
    trail = ts["sumo_ego_x"].to_numpy(float)[past], ts["sumo_ego_y"].to_numpy(float)[past]
    ref = ts["ref_x"].to_numpy(float)[ahead], ts["ref_y"].to_numpy(float)[ahead]
    if data.lanes is None:
        _update_view(fig.close_up, verts, colours, ids, cx_rel, cy_rel, half_w,
                     _lane_dashes(fig.close_up, data, ego_x))
        fig.trail.set_data(trail[0] - ego_x, trail[1] - data.lane0_y_m)
        fig.reference.set_data(ref[0] - ego_x, ref[1] - data.lane0_y_m)
    else:  # the close-up as the road is, turned to its heading at the ego's foot point
        to_local = _close_up_frame(data.lanes[0], ego_x)
        lx, ly = to_local(trace.x_m[step, idx], trace.y_m[step, idx])
        heading = float(data.lanes[0].heading_at(ego_x))
        local_verts = _box_vertices(lx, ly, trace.yaw_rad[step, idx] - heading,
                                    trace.length_m[idx], trace.width_m[idx])
        _update_view(fig.close_up, local_verts, colours, ids, lx, ly, half_w,
                     _shaped_road(fig.close_up, data, ego_x, to_local))
        fig.trail.set_data(*to_local(*trail))
        fig.reference.set_data(*to_local(*ref))
    if data.plan is not None and fig.plan_line is not None and fig.circle is not None:
        visible = t[row] >= data.plan.start_s - 1e-9
        fig.plan_line.set_data(data.plan.x_m - ego_x, data.plan.y_m - data.lane0_y_m)
        fig.circle.set_center((data.plan.circle_x_m - ego_x,
                               data.plan.circle_y_m - data.lane0_y_m))
        fig.plan_line.set_visible(visible)
        fig.circle.set_visible(visible)
    fig.overlay.show(overlay_text(data, row))
    for cursor in fig.cursors:
        cursor.set_xdata([t[row], t[row]])
    for dot, values in fig.dots:
        dot.set_data([t[row]], [values[row]])


# --------------------------------------------------------------------------- writers


class _FrameWriter(AbstractMovieWriter):
    """A matplotlib movie writer fed with the canvas's pixels as they are (the caller has
    drawn the frame, blitted or not); :meth:`grab_frame` never redraws the figure."""

    def __init__(self, fps: float) -> None:
        super().__init__(fps=fps)  # type: ignore[arg-type]  # any positive rate works

    def setup(self, fig: plt.Figure, outfile: str | Path, dpi: float | None = None) -> None:
        super().setup(fig, outfile, dpi)
        width, height = fig.canvas.get_width_height()
        self.size = (int(width), int(height))

    def pixels(self) -> memoryview:
        canvas: FigureCanvasAgg = self.fig.canvas  # type: ignore[assignment]  # Agg backend
        return canvas.buffer_rgba()


class Mp4Writer(_FrameWriter):
    """H.264 MP4 through the ffmpeg binary that the ``imageio-ffmpeg`` package bundles."""

    @staticmethod
    def available() -> str | None:
        """The ffmpeg executable, or None when imageio-ffmpeg or its binary is missing."""
        try:
            import imageio_ffmpeg  # an optional dependency: its binary may be missing
        except ImportError:
            return None
        try:
            return imageio_ffmpeg.get_ffmpeg_exe()
        except RuntimeError:
            return None

    def setup(self, fig: plt.Figure, outfile: str | Path, dpi: float | None = None) -> None:
        super().setup(fig, outfile, dpi)
        import imageio_ffmpeg  # checked by available()

        self._gen = imageio_ffmpeg.write_frames(
            str(outfile), self.size, fps=self.fps, codec="libx264", pix_fmt_in="rgba",
            pix_fmt_out="yuv420p", quality=None, bitrate=None, macro_block_size=2,
            ffmpeg_log_level="error",
            output_params=["-preset", X264_PRESET, "-crf", str(X264_CRF),
                           "-movflags", "+faststart"])
        self._gen.send(None)

    def grab_frame(self, **savefig_kwargs: Any) -> None:
        self._gen.send(bytes(self.pixels()))

    def finish(self) -> None:
        self._gen.close()


class GifWriter(_FrameWriter):
    """An animated GIF through Pillow, each frame reduced by ``scale``."""

    def __init__(self, fps: float, scale: int = GIF_SCALE) -> None:
        super().__init__(fps)
        self.scale = scale
        self.frames: list[Any] = []

    @staticmethod
    def available() -> bool:
        try:
            import PIL.Image  # noqa: F401  (optional at run time: a clear error without it)
        except ImportError:
            return False
        return True

    def grab_frame(self, **savefig_kwargs: Any) -> None:
        from PIL import Image

        image = Image.frombuffer("RGBA", self.size, bytes(self.pixels()), "raw", "RGBA", 0, 1)
        self.frames.append(image.convert("RGB").reduce(self.scale))

    def finish(self) -> None:
        if self.frames:
            first, *rest = [f.quantize(colors=128, method=2) for f in self.frames]
            first.save(self.outfile, save_all=True, append_images=rest,
                       duration=round(1000 / self.fps), loop=0, optimize=True)


def _writers(mp4: Path | None, gif: Path | None) -> None:
    if mp4 is not None and Mp4Writer.available() is None:
        raise AnimationError("no MP4 writer: the ffmpeg of the imageio-ffmpeg package is "
                             "missing (pip install imageio-ffmpeg)")
    if gif is not None and not GifWriter.available():
        raise AnimationError("no GIF writer: Pillow is missing (pip install pillow)")


@dataclasses.dataclass(frozen=True)
class RenderStats:
    """What :func:`render` did: frames drawn and the wall time it took [s]."""

    frames: int
    seconds: float

    @property
    def fps(self) -> float:
        return self.frames / self.seconds if self.seconds > 0 else math.inf


def render(data: RunData, *, mp4: Path | None = None, gif: Path | None = None,
           still: Path | None = None, still_at_s: float | None = None,
           fps: float = DEFAULT_FPS, speed: float = 1.0, blit: bool = True,
           max_frames: int | None = None) -> RenderStats:
    """Draw every frame of the run into the MP4 and/or GIF (and one frame as a PNG still).

    ``blit=False`` redraws the whole figure each frame (the naive baseline); ``max_frames``
    stops after that many frames (a preview).
    """
    _writers(mp4, gif)
    start = time.perf_counter()
    rows = frame_rows(data.ts, fps, speed)[:max_frames]
    t = data.ts["time"].to_numpy(float)
    fig = build_figure(data, blit=blit)
    canvas: FigureCanvasAgg = fig.fig.canvas  # type: ignore[assignment]  # Agg backend
    gif_every = max(1, math.ceil(fps / GIF_FPS - 1e-9))
    still_row = (None if still is None or still_at_s is None
                 else int(np.argmin(np.abs(t - still_at_s))))
    writers: list[tuple[_FrameWriter, Path, int]] = []
    if mp4 is not None:
        writers.append((Mp4Writer(fps), mp4, 1))
    if gif is not None:
        writers.append((GifWriter(fps / gif_every), gif, gif_every))
    try:
        with contextlib.ExitStack() as stack:
            for writer, path, _ in writers:
                stack.enter_context(writer.saving(fig.fig, path, _DPI))
            canvas.draw()
            background = canvas.copy_from_bbox(fig.fig.bbox) if blit else None
            animated = fig.animated()
            def show(row: int) -> None:
                draw_frame(fig, data, row)
                if blit:
                    canvas.restore_region(background)
                    for artist in animated:
                        fig.fig.draw_artist(artist)
                else:
                    canvas.draw()

            for k, row in enumerate(rows):
                show(int(row))
                for writer, _, every in writers:
                    if k % every == 0:
                        writer.grab_frame()
            if still_row is not None and still is not None:  # the step asked, not a frame's
                show(still_row)
                _save_still(canvas, still)
    finally:
        plt.close(fig.fig)
    return RenderStats(len(rows), time.perf_counter() - start)


def _save_still(canvas: Any, path: Path) -> None:
    from PIL import Image

    w, h = canvas.get_width_height()
    Image.frombuffer("RGBA", (w, h), bytes(canvas.buffer_rgba()), "raw", "RGBA", 0, 1
                     ).convert("RGB").save(path, optimize=True)


def animate_run(folder: Path | str, *, gif: bool = False, fps: float = DEFAULT_FPS,
                speed: float = 1.0, still_at_s: float | None = None,
                mp4: bool = True) -> list[Path]:
    """Write ``run.mp4`` (and ``run.gif``, and ``still-<t>s.png`` for ``still_at_s``) into the
    run folder; returns the files written."""
    if not (math.isfinite(fps) and fps > 0 and math.isfinite(speed) and speed > 0):
        raise AnimationError(f"fps = {fps:g}, speed = {speed:g}: both must be > 0")
    folder = Path(folder)
    data = load_run(folder)
    t = data.ts["time"].to_numpy(float)
    step = data.scenario.simulation.step_length
    if fps / speed > 1.0 / step + 1e-9:
        raise AnimationError(
            f"--fps {fps:g} at --speed {speed:g} asks for {fps / speed:g} frames per simulated "
            f"second; the run has {1.0 / step:g} (one a step of {step:g} s): at most --fps "
            f"{speed / step:g}")
    if still_at_s is not None and not (t[0] - 1e-9 <= still_at_s <= t[-1] + 1e-9):
        raise AnimationError(f"--still {still_at_s:g}: expected a time in [{t[0]:g}, "
                             f"{t[-1]:g}] s, the run's record")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise AnimationError(f"{folder}: the run folder is not writable")
    mp4_path = folder / MP4_NAME if mp4 else None
    gif_path = folder / GIF_NAME if gif else None
    still = None
    if still_at_s is not None:
        drawn = float(t[int(np.argmin(np.abs(t - still_at_s)))])
        still = folder / f"still-{drawn:g}s.png"
    finals = [p for p in (mp4_path, gif_path, still) if p is not None]
    partial = {p: p.with_name(f".{p.stem}-partial{p.suffix}") for p in finals}
    try:
        render(data, mp4=partial.get(mp4_path) if mp4_path else None,
               gif=partial.get(gif_path) if gif_path else None,
               still=partial.get(still) if still else None, still_at_s=still_at_s, fps=fps,
               speed=speed)
        for final in finals:  # the good files of an earlier call stay until these are whole
            os.replace(partial[final], final)
    except OSError as err:
        raise AnimationError(f"{folder}: cannot write the animation "
                             f"({err.strerror or err}); the files there are unchanged") from None
    finally:
        for path in partial.values():
            path.unlink(missing_ok=True)
    return finals
