"""An animation of a run log (``weaving_cosim.runlog``): one frame every ``every`` seconds of the log.

Each frame (matplotlib, off-screen) shows the lane lines of the run's road (``road.WeavingRoad``; solid
edges, dashed lane boundaries over the weaving section), the robot's and the designated humans' X1-sized
boxes at their true poses, the plan (``ref_x``/``ref_y``: the whole path dotted, the reference point at
the frame's time), a gauge of min V over the humans (``runlog.min_value``; the bar is red below 0), and
a "SAFETY ACTIVE" marker with a red robot outline on the steps where the safety layer intervened
(``runlog.summary.intervention``), and the background traffic's boxes (grey) from the run's traffic file
(``runlog.traffic``: recorded once per SUMO step, within ``RECORD_RANGE`` of the robot; each frame draws
the latest snapshot at most one ``TRAFFIC_MAX_AGE`` old).  The title prints the time, the robot's speed,
the count of vehicles in the context range and the nearest one's id and distance.

``render_frames(log, road)`` -> RGB arrays; ``animation_gif_bytes(log, road)`` -> a GIF (pillow), e.g. to
embed in HTML as ``data:image/gif;base64,...``; ``write_animation(log, road, path)`` writes a GIF, or an
MP4 when ffmpeg is on PATH (``weaving_cosim.atomic``).
"""

from __future__ import annotations

import io
import math
import shutil
from pathlib import Path

import numpy as np
import pandas as pd

from .runlog.schema import human_column, human_ids, require
from .runlog.summary import intervention, min_value
from .runlog.traffic import snapshot
from .vehicles.params import X1

REQUIRED = ("t", "x", "y", "psi", "ux", "uy", "ref_x", "ref_y")
V_GAUGE_MAX = 10.0
"""Top of the V gauge [m]; larger values (and +inf, outside the grid) fill it."""
TRAFFIC_COLOR = "0.45"
TRAFFIC_MAX_AGE = 0.1
"""A traffic snapshot is drawn up to this long [s] after it was recorded (one SUMO step)."""


def frame_rows(log: pd.DataFrame, every: float) -> np.ndarray:
    """Row indices of the frames: the first row, then each first row at least ``every`` [s] later."""
    if not (math.isfinite(every) and every > 0):
        raise ValueError(f"every must be a positive number of seconds, got {every!r}")
    t = log["t"].to_numpy(dtype=float)
    rows, next_t = [], -math.inf
    for i, ti in enumerate(t):
        if ti >= next_t - 1e-9:
            rows.append(i)
            next_t = ti + every
    return np.asarray(rows, dtype=int)


def _box_xy(x: float, y: float, psi: float, length: float = X1.length, width: float = X1.width) -> np.ndarray:
    """Corners (5, 2), closed, of a box centred at (x, y) with heading psi [rad]."""
    c, s = math.cos(psi), math.sin(psi)
    local = np.array([[1, 1], [-1, 1], [-1, -1], [1, -1], [1, 1]]) * [0.5 * length, 0.5 * width]
    return local @ np.array([[c, s], [-s, c]]) + [x, y]


def _draw_road(ax, road, x_lo: float, x_hi: float) -> None:
    edges = [y - 0.5 * road.lane_width for y in road.lane_y] + [road.lane_y[-1] + 0.5 * road.lane_width]
    for i, y in enumerate(edges):
        outer = i in (0, len(edges) - 1)
        ax.plot([road.weave_start_x, road.weave_end_x], [y, y], color="0.35" if outer else "0.6",
                ls="-" if outer else "--", lw=1.2 if outer else 0.8)
    for x in (road.weave_start_x, road.weave_end_x):
        ax.axvline(x, color="0.8", lw=0.6, ls=":")
    ax.set_xlim(x_lo, x_hi)


class _Scene:
    """The figure and its artists, updated in place per frame."""

    def __init__(self, log: pd.DataFrame, road, window: float, dpi: int, traffic: pd.DataFrame | None):
        import matplotlib

        matplotlib.use("Agg", force=False)
        from matplotlib.collections import LineCollection
        from matplotlib.figure import Figure
        from matplotlib.backends.backend_agg import FigureCanvasAgg

        self.log, self.road, self.window, self.traffic = log, road, window, traffic
        self.ids = human_ids(log)
        self.fig = Figure(figsize=(9.6, 3.2), dpi=dpi)
        self.canvas = FigureCanvasAgg(self.fig)
        self.ax = self.fig.add_axes((0.06, 0.16, 0.78, 0.72))
        self.gauge = self.fig.add_axes((0.9, 0.16, 0.03, 0.72))
        ys = [log["y"].to_numpy()] + [log[human_column(h, "y")].to_numpy() for h in self.ids]
        y_lo, y_hi = float(np.nanmin(np.concatenate(ys))), float(np.nanmax(np.concatenate(ys)))
        if road is not None:
            _draw_road(self.ax, road, 0.0, 1.0)
            y_lo, y_hi = min(y_lo, road.y_min), max(y_hi, road.y_max)
        self.ax.set_ylim(y_lo - 2.0, y_hi + 2.0)
        self.ax.set_xlabel("x [m]")
        self.ax.set_ylabel("y [m]")
        self.ax.plot(log["ref_x"], log["ref_y"], color="tab:blue", lw=0.8, ls=":", label="plan")
        self.ref_dot, = self.ax.plot([], [], "o", color="tab:blue", ms=4)
        self.robot, = self.ax.plot([], [], color="tab:blue", lw=1.8, label="robot")
        self.humans = [self.ax.plot([], [], color="tab:green", lw=1.5, label="human" if i == 0 else None)[0]
                       for i, _ in enumerate(self.ids)]
        self.cars = self.ax.add_collection(LineCollection([], colors=TRAFFIC_COLOR, linewidths=1.2, label="traffic"))
        self.ax.legend(fontsize=7, loc="upper left", ncol=3)
        self.title = self.ax.set_title("", fontsize=9, loc="left")
        self.marker = self.ax.text(0.99, 0.95, "", transform=self.ax.transAxes, ha="right", va="top",
                                   color="white", fontsize=9, fontweight="bold",
                                   bbox=dict(boxstyle="round", fc="tab:red", ec="none"))
        self.gauge.set_xlim(0, 1)
        self.gauge.set_ylim(-2.0, V_GAUGE_MAX)
        self.gauge.set_xticks([])
        self.gauge.axhline(0.0, color="k", lw=0.8)
        self.gauge.set_title("min V [m]", fontsize=8)
        self.gauge.tick_params(labelsize=7)
        self.bar = self.gauge.bar([0.5], [0.0], width=1.0, color="tab:green")[0]
        self.v_text = self.gauge.text(0.5, -1.8, "", ha="center", va="bottom", fontsize=7)
        self.v = min_value(log, self.ids).to_numpy(dtype=float)
        self.active = intervention(log).to_numpy()
        self.n_traffic = (log["n_vehicles"].to_numpy(dtype=int) - len(self.ids)
                          if "n_vehicles" in log.columns else None)

    def draw(self, i: int) -> np.ndarray:
        row = self.log.iloc[i]
        x = float(row["x"])
        self.ax.set_xlim(x - 0.35 * self.window, x + 0.65 * self.window)
        corners = _box_xy(x, float(row["y"]), float(row["psi"]))
        self.robot.set_data(corners[:, 0], corners[:, 1])
        self.robot.set_color("tab:red" if self.active[i] else "tab:blue")
        self.ref_dot.set_data([row["ref_x"]], [row["ref_y"]])
        for h, line in zip(self.ids, self.humans):
            c = _box_xy(float(row[human_column(h, "x")]), float(row[human_column(h, "y")]),
                        float(row[human_column(h, "psi")]))
            line.set_data(c[:, 0], c[:, 1])
        if self.traffic is not None:
            cars = snapshot(self.traffic, float(row["t"]), TRAFFIC_MAX_AGE)
            self.cars.set_segments([_box_xy(*c) for c in cars[["x", "y", "psi", "length", "width"]].to_numpy(float)])
        self.marker.set_text("SAFETY ACTIVE" if self.active[i] else "")
        self.marker.set_visible(bool(self.active[i]))
        v = self.v[i]
        self.bar.set_height(0.0 if math.isnan(v) else float(np.clip(v, -2.0, V_GAUGE_MAX)))
        self.bar.set_color("tab:red" if v < 0 else "tab:green")
        self.v_text.set_text("n/a" if math.isnan(v) else ("off grid" if math.isinf(v) else f"{v:.2f}"))
        text = f"t = {row['t']:5.2f} s   speed {math.hypot(row['ux'], row['uy']):4.1f} m/s"
        if self.n_traffic is not None:
            text += f"   traffic in range: {max(int(self.n_traffic[i]), 0)}"
        if "nearest" in self.log.columns and row["nearest"]:
            text += f"   nearest: {row['nearest']} at {row['min_dist']:.2f} m"
        self.title.set_text(text)
        self.canvas.draw()
        return np.asarray(self.canvas.buffer_rgba())[..., :3].copy()


def render_frames(log: pd.DataFrame, road=None, every: float = 0.1, window: float = 60.0,
                  dpi: int = 80, traffic: pd.DataFrame | None = None) -> list[np.ndarray]:
    """RGB frames (H, W, 3) of ``log`` at ``frame_rows(log, every)``; the view follows the robot over
    ``window`` [m] of road.  ``road``: the run's ``WeavingRoad`` (None: no lane lines); ``traffic``: the run's
    traffic table (``runlog.read_traffic``; None: no traffic boxes)."""
    require(log, REQUIRED, "the animation")
    if len(log) == 0:
        raise ValueError("the log has no rows: nothing to animate")
    scene = _Scene(log.reset_index(drop=True), road, window, dpi, traffic)
    return [scene.draw(int(i)) for i in frame_rows(log, every)]


def _gif(frames: list[np.ndarray], fps: float) -> bytes:
    from PIL import Image

    images = [Image.fromarray(f).convert("P", palette=Image.Palette.ADAPTIVE, colors=64) for f in frames]
    buf = io.BytesIO()
    images[0].save(buf, format="GIF", save_all=True, append_images=images[1:], loop=0,
                   duration=int(round(1000.0 / fps)), optimize=False)
    return buf.getvalue()


def check_fps(fps: float) -> float:
    if not (isinstance(fps, (int, float)) and math.isfinite(fps) and 0 < fps <= 100):
        raise ValueError(f"fps must be a number in (0, 100], got {fps!r}")
    return float(fps)


def animation_gif_bytes(log: pd.DataFrame, road=None, fps: float = 10.0, every: float = 0.1, **kwargs) -> bytes:
    """The animation of ``log`` as GIF bytes (``render_frames``; ``kwargs``: ``window``, ``dpi``, ``traffic``)."""
    fps = check_fps(fps)
    return _gif(render_frames(log, road, every, **kwargs), fps)


def _mp4(frames: list[np.ndarray], fps: float, path: Path) -> None:
    import subprocess

    h, w = frames[0].shape[:2]
    cmd = ["ffmpeg", "-loglevel", "error", "-y", "-f", "rawvideo", "-pix_fmt", "rgb24", "-s", f"{w}x{h}",
           "-r", f"{fps:g}", "-i", "-", "-vf", "pad=ceil(iw/2)*2:ceil(ih/2)*2", "-pix_fmt", "yuv420p",
           "-f", "mp4", str(path)]
    subprocess.run(cmd, input=b"".join(f.tobytes() for f in frames), check=True)


def write_frames(frames: list[np.ndarray], path: str | Path, fps: float = 10.0) -> tuple[Path, int]:
    """Write RGB ``frames`` to ``path`` (.gif, or .mp4 with ffmpeg on PATH), atomically; returns (path,
    number of frames)."""
    from .atomic import atomic_write, atomic_write_bytes

    path, fps = check_output(path), check_fps(fps)
    if not frames:
        raise ValueError(f"no frames to write to {path}")
    if path.suffix.lower() == ".gif":
        atomic_write_bytes(path, _gif(frames, fps))
    else:
        atomic_write(path, lambda tmp: _mp4(frames, fps, tmp))
    return path, len(frames)


def check_output(path: str | Path) -> Path:
    """``path`` if it can take an animation (.gif, or .mp4 with ffmpeg on PATH), else ValueError."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in (".gif", ".mp4"):
        raise ValueError(f"animation file {path} must end in .gif or .mp4")
    if suffix == ".mp4" and shutil.which("ffmpeg") is None:
        raise ValueError(f"cannot write {path}: MP4 needs ffmpeg on PATH (not found); write a .gif instead")
    return path


def write_animation(log: pd.DataFrame, road, path: str | Path, fps: float = 10.0, every: float = 0.1,
                    **kwargs) -> tuple[Path, int]:
    """Write the animation (``render_frames``; ``kwargs``: ``window``, ``dpi``, ``traffic``) to ``path``
    (``write_frames``); returns (path, number of frames)."""
    check_output(path)
    check_fps(fps)
    return write_frames(render_frames(log, road, every, **kwargs), path, fps)
