"""Replays of a docking run a viewer would rather watch than read (``mpc-docking replay``).

A finished run directory (``mpc-docking run``: summary.json, log.parquet, scenario.toml) is
loaded and checked as the report loads it (:func:`~mpc_docking.report.load_result`), turned
into a :class:`~mpc_docking.replay.scene.ReplayScene` (the bodies, their port frames, the
keep-out sphere, the states and the readout figures, in the target's LVLH frame centred on
the target CoM; conventions in :mod:`mpc_docking.replay.scene`) and drawn twice:

* ``replay.html`` (:mod:`mpc_docking.replay.html`): one self-contained interactive page
  (plotly, plotly.js embedded: opens offline) with a time slider, play / pause, the capture
  marked and a readout per frame;
* ``replay.mp4`` (:mod:`mpc_docking.replay.animation`): the same scene from a fixed
  viewpoint with the range and closing speed against time, H.264 by imageio-ffmpeg's
  ffmpeg; or ``replay.gif`` (``video="gif"``, matplotlib's Pillow writer).

Both are rendered in memory (the video in a temporary directory) before either is written,
each written atomically (:func:`~mpc_docking.util.io.atomic_write_bytes`): a failure mid-render
leaves no half-written file.  A campaign directory's worst runs are re-flown with the
campaign's own machinery and replayed by :mod:`mpc_docking.replay.campaign`.

Needs the ``replay`` extra (``pip install 'mpc-docking[replay]'``: plotly for the page,
imageio-ffmpeg for the MP4); :func:`require_replay` says which is missing.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Literal

from mpc_docking.errors import MpcDockingError, ResultDirError
from mpc_docking.util.lazy import installed

if TYPE_CHECKING:
    from mpc_docking.replay.scene import ReplayScene
    from mpc_docking.report.records import RunRecord

__all__ = [
    "REPLAY_EXTRA",
    "ReplayUnavailableError",
    "load_scene",
    "missing_packages",
    "render_replay",
    "replay_outputs",
    "require_replay",
    "write_replay",
]

VideoChoice = Literal["mp4", "gif"] | None
REPLAY_EXTRA = "pip install 'mpc-docking[replay]'"
"""How to install what the replay needs."""
_MODULES = {"plotly": "plotly", "imageio-ffmpeg": "imageio_ffmpeg"}


class ReplayUnavailableError(MpcDockingError):
    """A package of the ``replay`` extra is not installed."""


def missing_packages(html: bool = True, video: VideoChoice = "mp4") -> list[str]:
    """The packages of the ``replay`` extra that these outputs need and that are not
    installed (looked up, not imported)."""
    need = (["plotly"] if html else []) + (["imageio-ffmpeg"] if video == "mp4" else [])
    return [name for name in need if not installed(_MODULES[name])]


def require_replay(html: bool = True, video: VideoChoice = "mp4") -> None:
    """Raise :class:`ReplayUnavailableError` naming the ``replay`` extra when a package
    these outputs need is missing."""
    missing = missing_packages(html, video)
    if missing:
        raise ReplayUnavailableError(
            f"replay needs the 'replay' extra ({' and '.join(missing)} not installed): "
            f"{REPLAY_EXTRA}")


def replay_outputs(html: bool = True, video: VideoChoice = "mp4") -> list[str]:
    """The file names a replay writes."""
    return (["replay.html"] if html else []) + ([f"replay.{video}"] if video else [])


def load_scene(result_dir: str | Path) -> ReplayScene:
    """The scene of a docking run directory, every file checked first.

    Raises
    ------
    ResultDirError
        One line naming the directory or file and the problem (as ``report``'s: missing,
        empty, a truncated or ``{}`` summary, a corrupt log), or a directory that holds a
        plan or a dof-3 rendezvous instead of a docking run.
    """
    from mpc_docking.report import RunRecord, load_result

    d = Path(result_dir)
    record = load_result(d)
    if not isinstance(record, RunRecord) or record.scenario.dof != 6:
        raise ResultDirError(f"{d}: not a docking run (a plan's or a dof-3 rendezvous' "
                             "results); replay shows `mpc-docking run` directories of dof-6 "
                             "scenarios")
    return scene_of(record)


def scene_of(record: RunRecord) -> ReplayScene:
    """The scene of a run record (:func:`~mpc_docking.replay.scene.replay_scene`), with a
    scenario that is no docking as :class:`ResultDirError`."""
    from mpc_docking.replay.scene import replay_scene

    try:
        return replay_scene(record)
    except ValueError as exc:
        raise ResultDirError(str(exc)) from None


def render_replay(scene: ReplayScene, *, html: bool = True, video: VideoChoice = "mp4",
                  fps: int = 25, seconds: float = 8.0, max_frames: int | None = None,
                  progress: Callable[[str, int, int], None] | None = None
                  ) -> dict[str, bytes]:
    """The replay's files in memory, ``{file name: bytes}`` (:func:`replay_outputs`).

    ``max_frames``: the HTML's frames (default :data:`~mpc_docking.replay.html.MAX_FRAMES`);
    ``fps``, ``seconds``: the video's.  ``progress(what, done, total)`` is called as the
    work advances (``what``: the file name).
    """
    require_replay(html, video)
    out: dict[str, bytes] = {}
    if html:
        from mpc_docking.replay.html import MAX_FRAMES, replay_html

        if progress is not None:
            progress("replay.html", 0, 1)
        out["replay.html"] = replay_html(scene, max_frames=max_frames or MAX_FRAMES).encode()
        if progress is not None:
            progress("replay.html", 1, 1)
    if video is not None:
        from mpc_docking.replay.animation import render_animation

        name = f"replay.{video}"

        def frame(done: int, total: int) -> None:
            if progress is not None:
                progress(name, done, total)

        out[name] = render_animation(scene, fmt=video, fps=fps, seconds=seconds,
                                     progress=frame)
    return out


def write_replay(source: str | Path | ReplayScene, out: str | Path | None = None, *,
                 html: bool = True, video: VideoChoice = "mp4", fps: int = 25,
                 seconds: float = 8.0, max_frames: int | None = None,
                 progress: Callable[[str, int, int], None] | None = None) -> list[Path]:
    """Replay a run directory (or a scene) into ``out`` (default: the run directory).

    Everything is rendered before anything is written, each file atomically; returns the
    paths written.

    Raises
    ------
    ResultDirError
        A damaged or wrong directory (:func:`load_scene`).
    ReplayUnavailableError
        A package of the ``replay`` extra is missing (:func:`require_replay`).
    """
    from mpc_docking.util.io import atomic_write_bytes

    require_replay(html, video)
    if isinstance(source, str | Path):
        scene = load_scene(source)
        target = Path(out) if out is not None else Path(source)
    else:
        scene = source
        if out is None:
            raise ValueError("write_replay of a scene needs out=")
        target = Path(out)
    files = render_replay(scene, html=html, video=video, fps=fps, seconds=seconds,
                          max_frames=max_frames, progress=progress)
    return [atomic_write_bytes(target / name, data) for name, data in files.items()]
