"""Progress of long computations: an optional callback and a terminal display.

Long loops (:func:`~mpc_docking.sim.flight.manager.run_closed_loop`, the planner's
:meth:`~mpc_docking.guidance.planner.Planner.search_tf`) take ``progress: Callable[[ProgressEvent],
None] | None``; they call it once per control step / per final time tried, with a
:class:`ProgressEvent`.  The callback must be cheap and must not raise.

:func:`progress_display` is the command line's display: a :mod:`rich` progress bar on
standard error, or nothing (a no-op callback) when standard error is not a terminal or the
user asked for ``--quiet``.
"""

from __future__ import annotations

import contextlib
import sys
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import IO, Any, Literal

__all__ = ["ProgressCallback", "ProgressEvent", "Stage", "progress_display"]

Stage = Literal["closed_loop", "tf_search", "report", "campaign"]


@dataclass(frozen=True)
class ProgressEvent:
    """One step of a long computation."""

    stage: Stage
    """What advances: the closed loop, the tf search, the report, a campaign."""
    done: int
    """Units done so far (control steps, final times tried, report stages, runs)."""
    total: int | None = None
    """Expected units (None: unknown); the closed loop's is the steps to the scheduled
    docking time, which a re-scheduled docking can exceed."""
    t_s: float | None = None
    """Simulated time (closed loop) or the final time just tried (tf search), s."""
    fallbacks: int = 0
    """Closed loop: control steps so far that fell back to the previous plan."""
    message: str = ""
    """A short note (e.g. ``rendering``)."""


ProgressCallback = Callable[[ProgressEvent], None]

_LABELS: dict[str, str] = {
    "closed_loop": "closed loop", "tf_search": "tf search", "report": "report",
    "campaign": "campaign",
}


def _describe(ev: ProgressEvent) -> str:
    if ev.stage == "closed_loop":
        t = "" if ev.t_s is None else f"t = {ev.t_s:7.1f} s, "
        return f"{t}{ev.fallbacks} fallbacks"
    if ev.stage == "tf_search" and ev.t_s is not None:
        return f"tf = {ev.t_s:.1f} s" + (f" ({ev.message})" if ev.message else "")
    return ev.message


@contextlib.contextmanager
def progress_display(*, quiet: bool = False, stream: IO[str] | None = None,
                     force: bool = False) -> Iterator[ProgressCallback]:
    """A progress callback drawing :mod:`rich` bars on ``stream`` (default standard error).

    Yields a no-op callback when ``quiet``, or when the stream is not a terminal (unless
    ``force``).  One bar per stage, created at its first event; the display is removed
    when the context exits.
    """
    out = stream if stream is not None else sys.stderr
    if quiet or not (force or (hasattr(out, "isatty") and out.isatty())):
        yield lambda ev: None
        return
    from rich.console import Console
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        SpinnerColumn,
        TextColumn,
        TimeElapsedColumn,
    )

    console = Console(file=out, force_terminal=True if force else None)
    bars = Progress(SpinnerColumn(), TextColumn("{task.description:<12}"), BarColumn(),
                    MofNCompleteColumn(), TextColumn("{task.fields[note]}"),
                    TimeElapsedColumn(), console=console, transient=True)
    tasks: dict[str, Any] = {}

    def update(ev: ProgressEvent) -> None:
        try:
            task = tasks.get(ev.stage)
            total = ev.total if ev.total is None else max(ev.total, ev.done)
            if task is None:
                tasks[ev.stage] = bars.add_task(_LABELS.get(ev.stage, ev.stage), total=total,
                                                completed=ev.done, note=_describe(ev))
            else:
                bars.update(task, total=total, completed=ev.done, note=_describe(ev))
        except Exception:  # a display problem never stops the computation
            pass

    with bars:
        yield update
