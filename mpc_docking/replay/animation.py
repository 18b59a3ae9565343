"""The replay as a video: MP4 (H.264 by the ffmpeg binary that imageio-ffmpeg ships) or GIF
(matplotlib's Pillow writer).

The same scene as the interactive replay (:mod:`mpc_docking.replay.html`) from a fixed 3-D
viewpoint -- the whole approach on the left, a close-up of the target at the bottom left --
and, on the right, range and docking-point distance (log) and the closing speed against
time with a moving cursor, the capture marked; a readout of the instant at the top left.

Timing: ``frames = round(fps * seconds)``; the flight plays at a uniform clock over all
frames but the last :func:`hold_frames` (about 1 s, at most a fifth of the video), which hold
the final state -- the capture -- so that it can be seen.  The states between two control
instants are interpolated (:meth:`~mpc_docking.replay.scene.ReplayScene.sample`).
"""

from __future__ import annotations

import math
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from mpc_docking.replay.scene import (
    BOX_FACES,
    MINUS,
    NDASH,
    PORT_ARROW_M,
    RHO,
    UP_ARROW_M,
    ReplayScene,
    Snapshot,
    scene_bounds,
)

VideoFormat = Literal["mp4", "gif"]
FPS = 25
"""Default frames per second."""
SECONDS = 8.0
"""Default length of the video, s."""
SIZE_PX = {"mp4": (1280, 720), "gif": (960, 540)}
"""Frame size per format, pixels (a GIF is stored uncompressed-ish: smaller)."""
SERVICER_COLOUR = "#1f5fbf"
TARGET_COLOUR = "#c0392b"
UP_COLOUR = "#1e9e3a"
FLOWN_COLOUR = "#7fa7d9"
CAPTURE_COLOUR = "#e6a100"
VIEW = {"elev": 24.0, "azim": -58.0}
"""The fixed viewpoint of both 3-D views (matplotlib's elevation and azimuth, deg)."""


def hold_frames(frames: int, fps: float) -> int:
    """Frames at the end that hold the final state: about 1 s, at most a fifth."""
    return max(1, min(round(fps), frames // 5)) if frames >= 2 else 0


def frame_times(scene: ReplayScene, frames: int, fps: float) -> NDArray[np.float64]:
    """The simulated time of each video frame, s (module docstring)."""
    hold = hold_frames(frames, fps)
    moving = frames - hold
    t0, t1 = float(scene.t_s[0]), scene.t_end_s
    out = np.full(frames, t1)
    if moving == 1:
        out[0] = t0
    elif moving > 1:
        out[:moving] = np.linspace(t0, t1, moving)
    return out


def _faces(corners: NDArray[Any]) -> list[NDArray[Any]]:
    return [corners[list(f)] for f in BOX_FACES]


def _cube(ax: Any, lo: NDArray[Any], hi: NDArray[Any], zoom: float) -> None:
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_zlim(lo[2], hi[2])
    ax.set_box_aspect(tuple(float(v) for v in (hi - lo)), zoom=zoom)


class _View:
    """One 3-D view: static sphere and paths, the animated bodies and port frames."""

    def __init__(self, ax: Any, scene: ReplayScene, full: Snapshot, lo: NDArray[Any],
                 hi: NDArray[Any], *, labels: bool, title: str, zoom: float,
                 fontsize: float) -> None:
        from mpl_toolkits.mplot3d.art3d import Poly3DCollection

        self.ax, self.scene = ax, scene
        u, v = np.meshgrid(np.linspace(0, 2 * np.pi, 25), np.linspace(0, np.pi, 13))
        r = scene.keepout_m
        ax.plot_wireframe(r * np.cos(u) * np.sin(v), r * np.sin(u) * np.sin(v), r * np.cos(v),
                          color="#8a9199", lw=0.35, alpha=0.55)
        ax.plot(*full.rho_m.T, ":", color="#5d6d7e", lw=1.1,
                label="servicer CoM path" if labels else None)
        tport = full.body_point(scene.target.port_body_m, "target")
        ax.plot(*tport.T, "-", color="#e8a19a", lw=0.8,
                label="target port path" if labels else None)
        self.flown, = ax.plot([], [], [], "-", color=FLOWN_COLOUR, lw=1.6)
        self.bodies = Poly3DCollection([], linewidths=0.6, edgecolors="#222222", alpha=0.9)
        ax.add_collection3d(self.bodies)
        self.lines: dict[str, Any] = {}
        for who, colour in (("target", TARGET_COLOUR), ("servicer", SERVICER_COLOUR)):
            self.lines[f"{who}_axis"], = ax.plot([], [], [], "-", color=colour, lw=2.2,
                                                 marker="o", markevery=[-1], ms=3.5)
            self.lines[f"{who}_up"], = ax.plot([], [], [], "-", color=UP_COLOUR, lw=1.8,
                                               marker="o", markevery=[-1], ms=3.0)
        cap = scene.capture_index()
        self.capture = None
        if cap is not None:
            p = tport[cap]
            self.capture, = ax.plot([p[0]], [p[1]], [p[2]], "*", color=CAPTURE_COLOUR,
                                    ms=14, mec="#000000", mew=0.6, visible=False)
        _cube(ax, lo, hi, zoom)
        ax.view_init(**VIEW)
        ax.set_title(title, fontsize=fontsize, pad=-2)
        if labels:
            ax.set_xlabel("x radial [m]", fontsize=fontsize * 0.9, labelpad=0)
            ax.set_ylabel("y along-track [m]", fontsize=fontsize * 0.9, labelpad=2)
            ax.set_zlabel("z orbit normal [m]", fontsize=fontsize * 0.9, labelpad=0)
        ax.tick_params(labelsize=fontsize * 0.75, pad=0)

    def update(self, snap: Snapshot, i: int) -> None:
        sc = self.scene
        faces: list[NDArray[Any]] = []
        colours: list[str] = []
        for who, shape, colour in (("target", sc.target, TARGET_COLOUR),
                                   ("servicer", sc.servicer, SERVICER_COLOUR)):
            faces += _faces(snap.corners(shape, who)[i])
            colours += [colour] * 6
            centre = snap.rho_m[i] if who == "servicer" else np.zeros(3)
            port = snap.body_point(shape.port_body_m, who)[i]
            axis = snap.direction(shape.port_axis_body, who)[i]
            up = snap.direction(shape.up_body, who)[i]
            line = np.array([centre, port, port + PORT_ARROW_M * axis])
            self.lines[f"{who}_axis"].set_data_3d(*line.T)
            self.lines[f"{who}_up"].set_data_3d(*np.array([port, port + UP_ARROW_M * up]).T)
        self.bodies.set_verts(faces)
        self.bodies.set_facecolor(colours)
        k = int(np.searchsorted(sc.t_s, snap.t_s[i], side="right"))
        path = np.vstack([sc.x_lvlh[:k, :3], snap.rho_m[i]])
        self.flown.set_data_3d(*path.T)
        if self.capture is not None:
            assert sc.t_capture_s is not None
            self.capture.set_visible(bool(snap.t_s[i] >= sc.t_capture_s - 1e-9))


def _add_views(fig: Any, scene: ReplayScene, full: Snapshot, fs: float) -> list[_View]:
    """The two 3-D views: the whole approach and the close-up at the target."""
    lo, hi = scene_bounds(scene, full)
    reach = max(scene.keepout_m, float(np.linalg.norm(scene.target.port_body_m))) \
        + 1.6 * PORT_ARROW_M
    ax_main = fig.add_axes((0.0, 0.03, 0.47, 0.82), projection="3d")
    ax_zoom = fig.add_axes((0.455, 0.36, 0.30, 0.52), projection="3d")
    return [
        _View(ax_main, scene, full, lo, hi, labels=True, zoom=1.0, fontsize=fs,
              title="whole approach, target LVLH frame (equal scales)"),
        _View(ax_zoom, scene, full, np.full(3, -reach), np.full(3, reach), labels=False,
              zoom=1.1, fontsize=fs, title=f"close-up {NDASH} target CoM at the centre"),
    ]


def _add_legend(fig: Any, scene: ReplayScene, fs: float) -> None:
    """The legend of the 3-D views, at the top left."""
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    handles = [Patch(facecolor=TARGET_COLOUR, edgecolor="#222222", label="target"),
               Patch(facecolor=SERVICER_COLOUR, edgecolor="#222222", label="servicer"),
               Line2D([], [], color="#444444", lw=2.0, marker="o", markevery=[-1], ms=3.5,
                      label="mast, port axis"),
               Line2D([], [], color=UP_COLOUR, lw=1.8, label="port up axis"),
               Line2D([], [], color=FLOWN_COLOUR, lw=1.6, label="servicer CoM, flown"),
               Line2D([], [], color="#5d6d7e", ls=":", label="servicer CoM path"),
               Line2D([], [], color="#e8a19a", label="target port path"),
               Line2D([], [], color="#8a9199", lw=0.6, label=f"keep-out {scene.keepout_m:g} m")]
    if scene.t_capture_s is not None:
        handles.append(Line2D([], [], ls="", marker="*", color=CAPTURE_COLOUR, ms=11,
                              mec="#000000", mew=0.6,
                              label=f"capture, t = {scene.t_capture_s:g} s"))
    fig.legend(handles=handles, loc="upper left", bbox_to_anchor=(0.005, 0.86),
               fontsize=fs * 0.85, framealpha=0.85, ncols=1)


def _add_series(fig: Any, scene: ReplayScene, full: Snapshot, fs: float) -> tuple[Any, Any]:
    """The time series on the right, distances (log) above the closing speed, with the
    keep-out and tolerance lines, the events and the capture; their two axes."""
    from mpc_docking.replay.html import fmt_length

    ax_d = fig.add_axes((0.818, 0.55, 0.172, 0.36))
    ax_v = fig.add_axes((0.818, 0.10, 0.172, 0.36), sharex=ax_d)
    t_all = full.t_s
    ax_d.semilogy(t_all, full.range_m, "-", color=SERVICER_COLOUR, lw=1.4,
                  label=f"range |{RHO}| (CoM{NDASH}CoM)")
    ax_d.semilogy(t_all, np.maximum(full.docking_error_m, 1e-12), "--", color="#111111",
                  lw=1.3, label="docking-point error |e_p|")
    ax_d.axhline(scene.keepout_m, color="#8a9199", ls=":", lw=1.0)
    ax_d.axhline(scene.position_tol_m, color="#111111", ls=":", lw=0.9)
    ax_d.text(t_all[0], scene.keepout_m, f" keep-out {scene.keepout_m:g} m", va="bottom",
              fontsize=fs * 0.8, color="#6b7178")
    ax_d.text(t_all[0], scene.position_tol_m, f" tolerance {fmt_length(scene.position_tol_m)}",
              va="bottom", fontsize=fs * 0.8, color="#333333")
    ax_d.set_ylabel("distance [m]", fontsize=fs, labelpad=1)
    ax_d.legend(loc="lower left", fontsize=fs * 0.8, framealpha=0.85)
    speed = 1e3 * full.closing_speed_mps
    ax_v.plot(t_all, speed, "-", color="#6a3d9a", lw=1.4)
    ax_v.axhline(0.0, color="#999999", lw=0.6)
    ax_v.set_ylabel(f"closing speed {MINUS}d|{RHO}|/dt [mm/s]", fontsize=fs, labelpad=1)
    ax_v.set_xlabel("time t [s]", fontsize=fs)
    for ax in (ax_d, ax_v):
        ax.grid(alpha=0.3)
        ax.tick_params(labelsize=fs * 0.85)
        for e in scene.events:
            if e.kind not in ("capture", "initial_plan") and math.isfinite(e.t_s):
                ax.axvline(e.t_s, color="#ff7f0e" if e.kind == "fault" else "#7f7f7f",
                           ls=":", lw=0.9)
        if scene.t_capture_s is not None:
            ax.axvline(scene.t_capture_s, color=CAPTURE_COLOUR, lw=1.6)
    if scene.t_capture_s is not None:
        ax_v.text(scene.t_capture_s, 1.01, f"capture {scene.t_capture_s:g} s",
                  transform=ax_v.get_xaxis_transform(), ha="right", va="bottom",
                  fontsize=fs * 0.85, color="#7a5600")
    ax_d.tick_params(labelbottom=False)
    return ax_d, ax_v


def _add_texts(fig: Any, scene: ReplayScene, fs: float) -> Any:
    """The title, the outcome's reason and the footnote; the (empty) readout text."""
    fig.text(0.01, 0.975, f"{scene.name}: closed-loop MPC docking ({scene.mode}), status "
             f"{scene.status}", fontsize=fs * 1.45, weight="bold", va="top")
    if scene.reason:
        fig.text(0.01, 0.928, scene.reason, fontsize=fs * 0.95, va="top", color="#333333")
    readout = fig.text(0.465, 0.33, "", fontsize=fs * 0.95, va="top", family="monospace",
                       bbox={"facecolor": "white", "edgecolor": "#888888", "alpha": 0.9,
                             "boxstyle": "round,pad=0.35"})
    fig.text(0.01, 0.012, "Bodies: boxes shaped like the uniform box of each inertia, inside "
             "the safety sphere; port axis in the body's colour, clocking 'up' axis in green",
             fontsize=fs * 0.75, color="#555555")
    return readout


def replay_animation_figure(scene: ReplayScene, times: NDArray[np.float64],
                            size_px: tuple[int, int] = SIZE_PX["mp4"]
                            ) -> tuple[Any, Callable[[int], None]]:
    """The figure of the video and the function that draws frame ``i`` of ``times``."""
    from matplotlib.figure import Figure

    from mpc_docking.replay.html import readout_text

    dpi = 100
    fig = Figure(figsize=(size_px[0] / dpi, size_px[1] / dpi), dpi=dpi)
    full = scene.logged()
    snap = scene.sample(times)
    scale = size_px[0] / 1280
    fs = max(6.0, 9.0 * scale)
    views = _add_views(fig, scene, full, fs)
    _add_legend(fig, scene, fs)
    ax_d, ax_v = _add_series(fig, scene, full, fs)
    cursors = [ax.axvline(full.t_s[0], color="#222222", lw=1.0) for ax in (ax_d, ax_v)]
    dot_r, = ax_d.plot([], [], "o", color=SERVICER_COLOUR, ms=4)
    dot_e, = ax_d.plot([], [], "o", color="#111111", ms=4)
    dot_v, = ax_v.plot([], [], "o", color="#6a3d9a", ms=4)
    readout = _add_texts(fig, scene, fs)

    def draw(i: int) -> None:
        for view in views:
            view.update(snap, i)
        t = float(snap.t_s[i])
        for c in cursors:
            c.set_xdata([t, t])
        dot_r.set_data([t], [max(float(snap.range_m[i]), 1e-12)])
        dot_e.set_data([t], [max(float(snap.docking_error_m[i]), 1e-12)])
        dot_v.set_data([t], [1e3 * float(snap.closing_speed_mps[i])])
        text = readout_text(scene, snap, i, html=False)
        readout.set_text(text)
        captured = "CAPTURED" in text
        readout.set_color("#7a5600" if captured else "#111111")

    draw(0)
    return fig, draw


def render_animation(scene: ReplayScene, *, fmt: VideoFormat = "mp4", fps: int = FPS,
                     seconds: float = SECONDS,
                     progress: Callable[[int, int], None] | None = None) -> bytes:
    """The video's bytes (``fmt`` mp4 or gif; ``round(fps * seconds)`` frames, at least 1).

    Rendered into a temporary directory and read back: nothing is left behind when it
    fails.  ``progress(done, total)`` is called after each frame.

    Raises
    ------
    RuntimeError
        If imageio-ffmpeg is not installed (``fmt="mp4"``).
    """
    from matplotlib import animation, rc_context

    frames = max(1, round(fps * seconds))
    times = frame_times(scene, frames, fps)
    fig, draw = replay_animation_figure(scene, times, SIZE_PX[fmt])
    rc: dict[str, Any] = {}
    writer: animation.AbstractMovieWriter
    if fmt == "mp4":
        try:
            import imageio_ffmpeg
        except ImportError as exc:  # the CLI checks first; the library says the same
            raise RuntimeError("the MP4 replay needs imageio-ffmpeg: pip install "
                               "'mpc-docking[replay]'") from exc
        rc["animation.ffmpeg_path"] = imageio_ffmpeg.get_ffmpeg_exe()
        writer = animation.FFMpegWriter(
            fps=fps, codec="libx264", bitrate=-1,
            extra_args=["-pix_fmt", "yuv420p", "-preset", "medium", "-crf", "23",
                        "-movflags", "+faststart"],
            metadata={"title": f"{scene.name}: docking replay", "comment": "mpc-docking"})
    else:
        writer = animation.PillowWriter(fps=fps)
    with tempfile.TemporaryDirectory(prefix="mpc-docking-replay-") as tmp, rc_context(rc):
        path = Path(tmp) / f"replay.{fmt}"
        with writer.saving(fig, str(path), dpi=100):
            for i in range(frames):
                draw(i)
                writer.grab_frame()
                if progress is not None:
                    progress(i + 1, frames)
        return path.read_bytes()
