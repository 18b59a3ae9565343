"""The progress display: drawn on a terminal's stderr, silent otherwise or with --quiet."""

from __future__ import annotations

import io

import pytest

from mpc_docking import cli
from mpc_docking.util.progress import ProgressEvent, progress_display


class Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


EVENTS = [ProgressEvent("tf_search", i, 5, 100.0 + i, 0, "sweep") for i in range(1, 6)] + [
    ProgressEvent("closed_loop", k, 10, 2.0 * k, k // 4) for k in range(1, 11)] + [
    ProgressEvent("report", 0, 1, message="rendering report.pdf"),
    ProgressEvent("closed_loop", 12, 10, 24.0, 3)]  # a re-scheduled docking overruns total


def test_display_draws_on_a_terminal() -> None:
    term = Terminal()
    with progress_display(stream=term) as progress:
        for ev in EVENTS:
            progress(ev)
    text = term.getvalue()
    assert "closed loop" in text and "tf search" in text and "report" in text
    assert "3 fallbacks" in text


@pytest.mark.parametrize("quiet,stream", [(True, Terminal()), (False, io.StringIO())])
def test_display_is_silent_when_quiet_or_not_a_terminal(quiet: bool, stream: io.StringIO) -> None:
    with progress_display(quiet=quiet, stream=stream) as progress:
        for ev in EVENTS:
            progress(ev)
    assert stream.getvalue() == ""


def test_a_broken_event_never_stops_the_work() -> None:
    with progress_display(stream=Terminal()) as progress:
        progress(ProgressEvent("closed_loop", -1, -5, float("nan")))
        progress("not an event")  # type: ignore[arg-type]


def test_quiet_is_accepted_before_and_after_the_command(tmp_path: object,
                                                       capsys: pytest.CaptureFixture[str]) -> None:
    from pathlib import Path

    scn = str(Path(__file__).resolve().parents[1] / "scenarios" / "tumbling_target.toml")
    assert cli.main(["--quiet", "validate", scn]) == 0
    assert cli.main(["validate", scn, "-q"]) == 0
    assert capsys.readouterr().err == ""
