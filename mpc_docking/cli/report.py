"""``mpc-docking report DIR``: re-render the PDF report of a result directory."""

from __future__ import annotations

import argparse
from pathlib import Path

from mpc_docking.cli.base import (
    EXIT_OK,
    command,
)
from mpc_docking.util.progress import ProgressEvent, progress_display


def _report_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("directory", type=Path, metavar="DIR",
                        help="a result directory written by plan or run")


@command("report", help="re-render the PDF report of a plan or run directory",
         arguments=_report_arguments)
def report(args: argparse.Namespace) -> int:
    """Rebuild DIR/report.pdf from the saved results, without re-running anything."""
    from mpc_docking.report import write_report

    with progress_display(quiet=args.quiet) as progress:
        def stage(name: str) -> None:
            progress(ProgressEvent("report", 1 if name == "loaded" else 2, 2,
                                   message="rendering" if name == "loaded" else name))

        progress(ProgressEvent("report", 0, 2, message="loading"))
        path = write_report(Path(args.directory), progress=stage)
    print(f"wrote {path}")
    return EXIT_OK


