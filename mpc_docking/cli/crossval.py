"""``mpc-docking crossval FILE``: the native truth plant against Basilisk."""

from __future__ import annotations

import argparse

from mpc_docking.cli.base import (
    EXIT_FAILURE,
    EXIT_OK,
    CommandError,
    add_scenario_argument,
    add_solver_argument,
    command,
    positive_seconds,
    with_plant,
)
from mpc_docking.opt.solvers import (
    MPC_SOLVER,
)
from mpc_docking.scenario import load_scenario


def _crossval_arguments(parser: argparse.ArgumentParser) -> None:
    add_scenario_argument(parser)
    parser.add_argument("--mode", choices=("point", "synchronized"), default="point",
                        help="docking conditions of both closed loops (default: point)")
    add_solver_argument(parser, MPC_SOLVER, MPC_SOLVER)
    parser.add_argument("--tf", type=positive_seconds, default=None,
                        help="scheduled docking time, s (default as for run)")


@command("crossval", help="cross-validate the native truth plant against Basilisk",
         arguments=_crossval_arguments)
def crossval(args: argparse.Namespace) -> int:
    """Fly the MPC in closed loop against the native and the Basilisk plant (wall times of
    both), then replay the native run's commands open loop in both plants and print the
    largest differences against their derived tolerances.  Exit status 0 when both runs
    succeed (``docked``; ``point_reached`` with ``--mode point``) and the plants agree
    within tolerance, 1 otherwise (the last line says which)."""
    from mpc_docking.sim.crossval import crossval as run_crossval
    from mpc_docking.sim.crossval import format_crossval
    from mpc_docking.sim.flight.records import success_status
    from mpc_docking.sim.limits import scheduled_docking_time

    scn = load_scenario(args.scenario)
    if scn.dof != 6:
        raise CommandError(f"crossval flies dof-6 dockings; {scn.name!r} is a dof-3 "
                           "rendezvous")
    scn = with_plant(scn, "basilisk")
    result = run_crossval(scn, t_dock=scheduled_docking_time(scn, args.tf), mode=args.mode,
                          solver=args.solver)
    print(format_crossval(result))
    success = success_status(args.mode)
    failed = [f"the {name} run ended {run.status}" for name, run in
              (("native", result.native), ("Basilisk", result.basilisk))
              if run.status != success]
    if not result.agreement.within:
        failed.append("the plants disagree beyond the tolerances")
    if failed:
        print(f"crossval failed: {'; '.join(failed)} ({success} expected)")
    return EXIT_FAILURE if failed else EXIT_OK


