"""The command line in-process, for the CLI tests: its exit status and both streams, the
one-line error rule, a result directory copied before a test touches it."""

from __future__ import annotations

import contextlib
import io
import shutil
from pathlib import Path

from mpc_docking import cli


def run_cli(argv: list[str]) -> tuple[int, str, str]:
    """``mpc-docking ARGV``: (exit status, standard output, standard error)."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = cli.main(argv)
    return rc, out.getvalue(), err.getvalue()


def one_line(err: str, *needles: str) -> str:
    """The single ``error: ...`` line of ``err`` (no traceback), holding every needle."""
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1, err
    assert lines[0].startswith("error: ") and "Traceback" not in err, err
    for needle in needles:
        assert needle in lines[0], (needle, err)
    return lines[0]


def copy_dir(src: Path, dest: Path) -> Path:
    """The files of ``src`` copied into ``dest`` (created)."""
    dest.mkdir(parents=True, exist_ok=True)
    for f in src.iterdir():
        shutil.copy2(f, dest / f.name)
    return dest
