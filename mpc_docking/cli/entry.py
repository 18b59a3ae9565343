"""The entry point: the parser of every registered verb, :func:`main` and its exit
statuses (the package's docstring).
"""

from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path
from typing import Any

from mpc_docking._version import __version__
from mpc_docking.cli import base
from mpc_docking.cli.base import (
    EXIT_FAILURE,
    EXIT_USAGE,
    USAGE_ERRORS,
    Parser,
    Runner,
    check_solver_installed,
    print_error,
)
from mpc_docking.errors import MpcDockingError
from mpc_docking.scenario import max_n_intervals


def _common_options() -> Parser:
    """``--quiet`` and ``--debug``, accepted before or after the command name."""
    common = Parser(add_help=False)
    common.add_argument("--quiet", "-q", action="store_true", default=argparse.SUPPRESS,
                        help="no progress display (it is shown on a terminal's stderr only)")
    common.add_argument("--debug", action="store_true", default=argparse.SUPPRESS,
                        help="show the traceback of an unexpected error")
    return common


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every registered subcommand."""
    common = _common_options()
    parser = Parser(
        prog="mpc-docking", parents=[common],
        description="Guidance and receding-horizon control for docking with a tumbling target.",
    )
    parser.add_argument("--version", action="version", version=f"mpc-docking {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for cmd in base.COMMANDS.values():
        p = sub.add_parser(cmd.name, help=cmd.help, description=cmd.run.__doc__,
                           parents=[common])
        cmd.add_arguments(p)
        p.set_defaults(run=cmd.run)
    return parser


def _jsonable(value: object) -> object:
    if isinstance(value, Path):
        return str(value)
    if isinstance(value, tuple | list):
        return [_jsonable(v) for v in value]
    return value


def explicit_options(argv: list[str]) -> dict[str, Any]:
    """The options the user gave on the command line (dest -> value), without the positional
    arguments and ``--quiet``/``--debug``: what ``summary.json`` records as
    ``cli_overrides``."""
    parser = build_parser()
    for action in _walk_actions(parser):
        action.default = argparse.SUPPRESS
    try:
        given = vars(parser.parse_args(argv))
    except SystemExit:  # pragma: no cover - argv has parsed once already
        return {}
    skip = {"command", "run", "scenario", "directory", "quiet", "debug", "what"}
    return {k: _jsonable(v) for k, v in given.items() if k not in skip}


def _walk_actions(parser: argparse.ArgumentParser) -> list[argparse.Action]:
    out: list[argparse.Action] = []
    for action in parser._actions:
        out.append(action)
        if isinstance(action, argparse._SubParsersAction):
            for sub in action.choices.values():
                out += _walk_actions(sub)
    return out


def main(argv: list[str] | None = None) -> int:
    """Run the ``mpc-docking`` command line; returns the exit status (see the module doc).

    Nothing escapes: an unexpected exception prints one line with the hint to re-run with
    ``--debug`` (which lets the traceback through) and gives exit status 1.
    """
    argv = list(sys.argv[1:] if argv is None else argv)
    debug = "--debug" in argv
    if not debug:
        # matplotlib's "findfont: Font family ... not found. Falling back to DejaVu Sans"
        # (mathtext's STIX/cm fallbacks under a font cache built by another matplotlib,
        # e.g. a distribution's): harmless, the figures use DejaVu Sans; not a user's concern
        logging.getLogger("matplotlib.font_manager").setLevel(logging.ERROR)
    try:
        return _main(argv)
    except KeyboardInterrupt:
        print_error("interrupted")
        return 130
    except Exception as exc:
        if debug:
            raise
        print_error(f"unexpected {type(exc).__name__}: {exc} -- this is a bug; re-run with "
                    "--debug for the traceback")
        return EXIT_FAILURE


def _main(argv: list[str]) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # --help/--version (0) or a one-line usage error (2)
        return exc.code if isinstance(exc.code, int) else EXIT_USAGE
    args.quiet = getattr(args, "quiet", False)
    args.debug = getattr(args, "debug", False)
    args.cli_overrides = explicit_options(argv)
    run: Runner = args.run
    try:
        check_solver_installed(args)
        return run(args)
    except USAGE_ERRORS as exc:
        print_error(str(exc))
        return EXIT_USAGE
    except MpcDockingError as exc:
        print_error(str(exc))
        return EXIT_FAILURE
    except MemoryError:
        print_error(f"out of memory (at most N = {max_n_intervals()} intervals fit this "
                    "machine's memory for a plan)")
        return EXIT_FAILURE
    except OSError as exc:
        where = f"{exc.filename}: " if exc.filename else ""
        print_error(f"{where}{exc.strerror or exc}")
        return EXIT_FAILURE

