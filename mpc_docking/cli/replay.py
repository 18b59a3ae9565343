"""``mpc-docking replay DIR``: an interactive HTML page and a video of a finished run (or
of a campaign's worst runs, flown again)."""

from __future__ import annotations

import argparse
import json
import math
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

from mpc_docking.cli.base import EXIT_FAILURE, EXIT_OK, CommandError, command
from mpc_docking.errors import ResultDirError
from mpc_docking.util.io import check_output_dir, result_kind

if TYPE_CHECKING:
    from mpc_docking.replay import VideoChoice

FPS_RANGE = (1, 60)
MAX_SECONDS = 120.0
FRAMES_RANGE = (2, 2000)


def _int_in(lo: int, hi: int) -> Callable[[str], int]:
    """An option's type: a whole number in ``[lo, hi]``."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"not a whole number: {text!r}") from None
        if not lo <= value <= hi:
            raise argparse.ArgumentTypeError(f"must lie in [{lo}, {hi}], not {value}")
        return value

    return parse


def _seconds(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not (math.isfinite(value) and 0.0 < value <= MAX_SECONDS):
        raise argparse.ArgumentTypeError(f"must lie in (0, {MAX_SECONDS:g}] s, not {text!r}")
    return value


def _positive(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a whole number: {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be at least 1, not {value}")
    return value


def _replay_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("directory", type=Path, metavar="DIR",
                        help="a run directory (mpc-docking run) or, with --worst, a campaign "
                             "directory")
    parser.add_argument("--out", type=Path, default=None, metavar="DIR",
                        help="write into DIR instead (default: the run directory; for a "
                             "campaign, CAMPAIGN_DIR/replay, one run-INDEX directory per run)")
    parser.add_argument("--format", choices=("mp4", "gif"), default="mp4",
                        help="the video: mp4 (H.264 by imageio-ffmpeg's ffmpeg) or gif "
                             "(default: mp4)")
    parser.add_argument("--fps", type=_int_in(*FPS_RANGE), default=25,
                        help=f"video frames per second, {FPS_RANGE[0]}-{FPS_RANGE[1]} "
                             "(default 25)")
    parser.add_argument("--seconds", type=_seconds, default=8.0,
                        help="video length, s: the flight, then about 1 s holding the end "
                             f"(at most {MAX_SECONDS:g}; default 8)")
    parser.add_argument("--frames", type=_int_in(*FRAMES_RANGE), default=300,
                        help="at most this many frames in the HTML (evenly spaced states, "
                             "with the capture's; default 300)")
    parser.add_argument("--no-video", action="store_true", help="only replay.html")
    parser.add_argument("--no-html", action="store_true", help="only the video")
    parser.add_argument("--worst", type=_positive, default=None, metavar="K",
                        help="campaign directory: fly the K worst runs again (collisions, "
                             "safe holds, errors, timeouts first, then by docking-point "
                             "error over its tolerance) and replay each")


def _check_run_dir(d: Path) -> None:
    """The checks a run directory passes before anything heavy is imported (the full ones
    follow in :func:`~mpc_docking.replay.load_scene`)."""
    kind = result_kind(d)
    if kind in ("plan", "rendezvous plan", "rendezvous run", "solver study", "plan and run"):
        raise ResultDirError(f"{d}: holds a {kind}'s results; replay shows the directories of "
                             "`mpc-docking run` (dof-6 docking) and, with --worst, campaigns")
    summary = d / "summary.json"
    if not summary.is_file():
        raise ResultDirError(f"{d}: neither a run directory (no summary.json) nor a campaign "
                             "directory (no campaign.json)")
    try:
        data = json.loads(summary.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, RecursionError) as exc:
        raise ResultDirError(f"{summary}: unreadable ({type(exc).__name__})") from None
    except json.JSONDecodeError as exc:
        raise ResultDirError(f"{summary}: not valid JSON ({exc.msg} at line {exc.lineno} "
                             f"column {exc.colno}); the file is truncated or corrupt") from None
    if not isinstance(data, dict) or not data:
        raise ResultDirError(f"{summary}: not a run summary (empty, or not a JSON object)")
    if "status" not in data:
        raise ResultDirError(f"{summary}: not a run summary (no status)")
    if kind != "run":
        raise ResultDirError(f"{d}: no run log (log.parquet); is it the output directory of "
                             "`mpc-docking run`?")


@command("replay", help="interactive HTML and MP4 replay of a run (or of a campaign's worst "
         "runs)", arguments=_replay_arguments)
def replay(args: argparse.Namespace) -> int:
    """Write DIR/replay.html (one self-contained interactive page: the bodies at their
    attitude with their port frames, the keep-out sphere, the paths, a time slider, play /
    pause, the capture marked, a readout per frame) and DIR/replay.mp4 (the same scene from
    a fixed viewpoint with range and closing speed against time) of a finished run
    directory.  With --worst K, DIR is a campaign directory: its K worst runs are flown
    again (as campaign --only does) into DIR/replay/run-INDEX and replayed there.  Needs
    the replay extra: pip install 'mpc-docking[replay]'."""
    d = Path(args.directory)
    if args.no_video and args.no_html:
        raise CommandError("--no-video and --no-html together leave nothing to write")
    html = not args.no_html
    video: VideoChoice = None if args.no_video else args.format
    if round(args.fps * args.seconds) < 2 and video is not None:
        raise CommandError(f"--fps {args.fps} x --seconds {args.seconds:g} is less than two "
                           "frames")
    if not d.exists():
        raise ResultDirError(f"{d}: no such directory")
    if not d.is_dir():
        raise ResultDirError(f"{d}: not a directory")
    campaign = (d / "campaign.json").is_file()
    if campaign:
        from mpc_docking.replay.campaign import check_campaign_dir

        if args.worst is None:
            raise CommandError(f"{d} is a campaign directory (its rows hold no trajectories): "
                               "give --worst K to fly its K worst runs again and replay them")
        check_campaign_dir(d)
        out = check_output_dir(args.out if args.out is not None else d / "replay")
    else:
        if args.worst is not None:
            raise CommandError(f"--worst needs a campaign directory; {d} has no campaign.json")
        _check_run_dir(d)
        out = check_output_dir(args.out if args.out is not None else d)
    from mpc_docking.replay import ReplayUnavailableError, require_replay

    try:
        require_replay(html, video)
    except ReplayUnavailableError as exc:
        raise CommandError(str(exc)) from None
    if campaign:
        return _replay_campaign(args, d, out, html, video)
    from mpc_docking.replay import write_replay
    from mpc_docking.util.progress import ProgressEvent, progress_display

    with progress_display(quiet=args.quiet) as show:
        def progress(what: str, done: int, total: int) -> None:
            show(ProgressEvent("report", done, total, message=what))

        paths = write_replay(d, out, html=html, video=video, fps=args.fps,
                             seconds=args.seconds, max_frames=args.frames, progress=progress)
    for p in paths:
        print(f"wrote {p}")
    return EXIT_OK


def _replay_campaign(args: argparse.Namespace, d: Path, out: Path, html: bool,
                     video: VideoChoice) -> int:
    from mpc_docking.replay.campaign import campaign_rows, campaign_spec, replay_worst
    from mpc_docking.util.progress import ProgressEvent, progress_display

    campaign_spec(d)  # damaged or mismatched files: one line, before any flight
    rows = campaign_rows(d)
    if args.worst > len(rows):
        raise CommandError(f"--worst {args.worst}: the campaign has {len(rows)} finished "
                           f"run{'s' if len(rows) != 1 else ''}")
    with progress_display(quiet=args.quiet) as show:
        def progress(what: str, done: int, total: int) -> None:
            show(ProgressEvent("report", done, total, message=what))

        done = replay_worst(d, args.worst, out, html=html, video=video, fps=args.fps,
                            seconds=args.seconds, max_frames=args.frames, progress=progress)
    failed = [r for r in done if r.error]
    return EXIT_FAILURE if failed else EXIT_OK
