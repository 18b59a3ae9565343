"""The ``mpc-docking`` command line.

Subcommands::

    mpc-docking validate FILE                          check a scenario, print a summary
    mpc-docking predict FILE [--out DIR] [--dt SECONDS] predict the target's docking port
    mpc-docking plan FILE [--N N] [--solver S] [--tf T] [--cost C] [--out DIR]  optimal plan
    mpc-docking run FILE [--solver S] [--mode M] [--noise] [--cost C] [--out DIR]  closed loop
    mpc-docking campaign FILE --runs N --out DIR [--seed S] [--workers K] [--grid ...]
    mpc-docking report DIR                             re-render a result's PDF report
    mpc-docking replay DIR [--worst K] [--format mp4|gif]  interactive HTML and video replay
    mpc-docking bench plan|run|rendezvous              benchmarks (medians, ratios)
    mpc-docking crossval FILE [--mode M] [--solver S] [--tf T]  native vs Basilisk plant

    mpc-docking --version                              the package version

Every command takes ``--quiet`` (no progress display; it is off anyway when standard error
is not a terminal) and ``--debug`` (let an unexpected error's traceback through).

Exit status: 0 on success; 2 on invalid input (a malformed scenario, a bad option, a case
the command does not support, an unusable ``--out``, a damaged result directory), with one
line ``error: <message>`` on stderr and no traceback; 1 when the work itself fails (for
example a plan that does not converge) or on an unexpected internal error (one line, with
the hint to re-run with ``--debug`` for the traceback).  Options are checked, and ``--out``
is checked to be a writable directory, before any work is done.

Adding a subcommand takes one function: decorate ``def name(args: argparse.Namespace) ->
int`` with :func:`command`, giving its help text and a function that adds its arguments
(:func:`add_scenario_argument` for the usual positional ``FILE``).  Raise
:class:`CommandError` for unsupported input; scenario errors are reported by :func:`main`.
Commands write their output with the atomic writers of :mod:`mpc_docking.util.io`, and only after
all of it has been computed, so a failure leaves no partial output.
"""

import importlib

from mpc_docking.cli.base import (
    COMMANDS,
    EXIT_FAILURE,
    EXIT_OK,
    EXIT_USAGE,
    CommandError,
    add_scenario_argument,
    add_solver_argument,
    command,
)
from mpc_docking.cli.entry import build_parser, explicit_options, main

VERBS = ("validate", "predict", "plan", "run", "campaign", "compare_solvers", "report", "replay",
         "bench", "crossval")
"""The verb modules, in the order of ``--help``: importing one registers its verb (each
imports its job only when it runs)."""
for _verb in VERBS:
    importlib.import_module(f"mpc_docking.cli.{_verb}")


__all__ = [
    "COMMANDS",
    "EXIT_FAILURE",
    "EXIT_OK",
    "EXIT_USAGE",
    "VERBS",
    "CommandError",
    "add_scenario_argument",
    "add_solver_argument",
    "build_parser",
    "command",
    "explicit_options",
    "main",
]
