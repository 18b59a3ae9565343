"""The pieces every ``mpc-docking`` verb shares: the parser class, the registry of verbs
(:func:`command`), the common arguments and checks, exit statuses and the one-line error.

This module and every verb module import only what parsing and checking need (the
scenario, the solver names); a verb imports its job when it runs, so ``--help``,
``--version``, ``validate`` and every bad-input error are answered at once.
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import NoReturn, cast

from mpc_docking.errors import MpcDockingError, ResultDirError, ScenarioError
from mpc_docking.opt.solvers import (
    SOLVERS,
    SolverUnavailableError,
    require_solver,
    solver_help,
)
from mpc_docking.scenario import Scenario, n_intervals_problem
from mpc_docking.util.io import OutputPathError, ResultKind, check_output_dir

Runner = Callable[[argparse.Namespace], int]
ArgumentAdder = Callable[[argparse.ArgumentParser], None]

EXIT_OK = 0
EXIT_FAILURE = 1
EXIT_USAGE = 2
RENDEZVOUS_COST_CHOICES = ("fuel", "fuel_l1", "energy", "time_fuel")
"""``--cost`` choices (:data:`mpc_docking.guidance.rendezvous.RENDEZVOUS_COSTS`, kept literal
here so the parser is built without importing the solvers)."""
MAX_PREDICTION_POINTS = 1_000_000
"""Largest time grid ``predict`` accepts (memory guard against a tiny ``--dt``)."""


class CommandError(MpcDockingError):
    """A command cannot handle its (otherwise valid) input; reported with exit status 2."""


USAGE_ERRORS: tuple[type[BaseException], ...] = (ScenarioError, CommandError, OutputPathError,
                                                 SolverUnavailableError, ResultDirError)
"""Errors of the user's input: one line, exit status 2."""


class Parser(argparse.ArgumentParser):
    """An argument parser whose usage errors are one line on stderr (exit status 2)."""

    def error(self, message: str) -> NoReturn:
        print_error(f"{self.prog}: {message} (see `{self.prog} --help`)")
        raise SystemExit(EXIT_USAGE)


@dataclass(frozen=True)
class Command:
    """One registered subcommand."""

    name: str
    help: str
    run: Runner
    add_arguments: ArgumentAdder


COMMANDS: dict[str, Command] = {}
"""Registered subcommands, in registration order (the order of ``--help``)."""


def command(name: str, *, help: str, arguments: ArgumentAdder) -> Callable[[Runner], Runner]:
    """Register the decorated function as subcommand ``name``.

    Parameters
    ----------
    name : str
        Subcommand name on the command line.
    help : str
        One-line help; the function's docstring becomes the subcommand's description.
    arguments : callable
        Adds the subcommand's arguments to its parser.
    """

    def register(run: Runner) -> Runner:
        if name in COMMANDS:
            raise ValueError(f"subcommand {name!r} is already registered")
        COMMANDS[name] = Command(name=name, help=help, run=run, add_arguments=arguments)
        return run

    return register


def add_scenario_argument(parser: argparse.ArgumentParser) -> None:
    """Add the positional scenario file argument (``args.scenario``, a Path)."""
    parser.add_argument("scenario", type=Path, metavar="FILE", help="scenario TOML file")


def add_solver_argument(parser: argparse.ArgumentParser, default: str | None = "clarabel",
                        default_help: str = "clarabel") -> None:
    """``--solver``: one of :data:`~mpc_docking.opt.solvers.SOLVERS` (the one list of the
    solvers a user can choose), default clarabel (None: the command resolves it); its
    installation is checked before any work (:func:`check_solver_installed`)."""
    parser.add_argument("--solver", choices=SOLVERS, default=default,
                        help=solver_help(default_help))


def check_solver_installed(args: argparse.Namespace) -> None:
    """Raise :class:`~mpc_docking.opt.solvers.SolverUnavailableError` (exit status 2, one
    line with the install hint) when the command's ``--solver`` is not installed."""
    solver = getattr(args, "solver", None)
    if isinstance(solver, str) and solver in SOLVERS:
        require_solver(solver)


def positive_seconds(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not (math.isfinite(value) and value > 0.0):
        raise argparse.ArgumentTypeError(f"must be a positive number of seconds, not {text!r}")
    return value


def output_dir(scn: Scenario, given: Path | None, leaf: str,
                kind: ResultKind | None = None) -> Path:
    """The output directory (``--out``, else ``reports/<scenario name>[/leaf]``), checked to
    be usable, and with ``kind`` to hold no other kind of result
    (:func:`~mpc_docking.util.io.check_output_dir`), before any work."""
    if given is not None:
        return check_output_dir(given, kind)
    if scn.name in ("", ".", "..") or Path(scn.name).name != scn.name:
        raise CommandError(f"scenario name {scn.name!r} is not a directory name; give --out DIR")
    return check_output_dir(Path("reports") / scn.name / leaf if leaf else
                            Path("reports") / scn.name, kind)


def check_grid(option: str, n: int) -> None:
    """A grid size option: at least 2, at most :func:`~mpc_docking.scenario.max_n_intervals`."""
    if n < 2:
        raise CommandError(f"{option} must be at least 2, not {n}")
    problem = n_intervals_problem(n)
    if problem is not None:
        raise CommandError(f"{option} {n}: {problem}")


def rendezvous_cost(args: argparse.Namespace, scn: Scenario) -> str:
    cost: str = args.cost or scn.maneuver.cost
    if cost == "fuel":
        from mpc_docking.opt.backends import solves_socp

        if not solves_socp(args.solver):
            raise CommandError(f"cost 'fuel' (sum ||u||_2 dt) is a second-order-cone program "
                               f"and {args.solver} solves QPs only: use --solver clarabel, or "
                               "--cost fuel_l1")
    return cost


def with_plant(scn: Scenario, plant: str | None) -> Scenario:
    """``scn`` with ``--plant`` applied; Basilisk's availability checked up front."""
    from dataclasses import replace

    from mpc_docking.scenario import PlantKind

    if plant is not None:
        scn = replace(scn, simulation=replace(scn.simulation, plant=cast(PlantKind, plant)))
    if scn.simulation.plant == "basilisk":
        from mpc_docking.sim.basilisk_plant import basilisk_available

        if scn.dof != 6:
            raise CommandError(f"--plant basilisk flies dof-6 dockings; {scn.name!r} is a "
                               "dof-3 rendezvous (native plant only)")
        if not basilisk_available():
            raise CommandError("--plant basilisk needs Basilisk: pip install "
                               "'mpc-docking[basilisk]' (README: Basilisk as the truth plant)")
    return scn


def print_error(message: str) -> None:
    print("error: " + " ".join(message.split()), file=sys.stderr)


