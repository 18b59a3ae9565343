"""``mpc-docking bench plan|run|rendezvous|startup``: benchmarks (medians and ratios)."""

from __future__ import annotations

import argparse
from pathlib import Path

from mpc_docking.cli.base import (
    EXIT_OK,
    CommandError,
    check_grid,
    command,
)
from mpc_docking.opt.solvers import (
    POINT_PLAN_SOLVER,
    SOLVERS,
    SolverName,
    installed_solvers,
    require_solver,
)


def _bench_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("what", choices=("plan", "run", "rendezvous", "startup"),
                        help="plan: planner vs the paper and IPOPT; run: closed loop per "
                             "solver; rendezvous: the 3-DOF cases; startup: the command "
                             "line's answers against python -c 'import numpy, scipy'")
    parser.add_argument("--runs", type=int, default=None,
                        help="repetitions for medians (plan: default 3; startup: rounds, "
                             "default 5)")
    parser.add_argument("--N", type=str, default="50,210,420", dest="grids",
                        help="grid sizes for 'plan' (default 50,210,420)")
    parser.add_argument("--solver", type=str, default=None,
                        help=f"solver(s), comma-separated, of {', '.join(SOLVERS)} (plan: "
                             f"default {POINT_PLAN_SOLVER}; run: default all installed)")
    parser.add_argument("--no-ipopt", action="store_true", help="skip the IPOPT comparison")
    parser.add_argument("--against", type=Path, default=None, metavar="DIR",
                        help="startup: also time another checkout DIR (installed in its own "
                             "DIR/.venv) in the same rounds (before/after ratios)")
    parser.add_argument("--main-job", action="store_true",
                        help="startup: also fly the main job once and print its startup_s")


@command("bench", help="benchmarks: medians and ratios (plan, run, rendezvous)",
         arguments=_bench_arguments)
def bench(args: argparse.Namespace) -> int:
    """Print benchmark tables (see :mod:`mpc_docking.studies.bench` and, for ``startup``,
    :mod:`mpc_docking.studies.startup`)."""
    if args.runs is not None and args.runs < 1:
        raise CommandError(f"--runs must be at least 1, not {args.runs}")
    if args.what == "startup":
        return _startup(args)
    from mpc_docking.studies import bench as b

    solvers: list[SolverName] = []
    for sv in (x.strip() for x in (args.solver or "").split(",") if x.strip()):
        try:
            solvers.append(require_solver(sv))
        except ValueError:
            raise CommandError(f"--solver must list some of {', '.join(SOLVERS)}, not "
                               f"{sv!r}") from None
    if args.what == "plan":
        try:
            grids = tuple(int(g) for g in args.grids.split(",") if g.strip())
        except ValueError:
            raise CommandError(f"--N must list integers, not {args.grids!r}") from None
        if not grids:
            raise CommandError("--N lists no grid size")
        for n in grids:
            check_grid("--N", n)  # at least 2, within the machine's memory (as plan's)
        print(b.bench_plan(grids=grids, runs=3 if args.runs is None else args.runs,
                           solvers=solvers or [POINT_PLAN_SOLVER], ipopt=not args.no_ipopt))
    elif args.what == "run":
        print(b.bench_run(solvers=solvers or installed_solvers()))
    else:
        if solvers:
            raise CommandError("bench rendezvous has no --solver: it times the 3-DOF cases "
                               "with Clarabel (the paper's table) and their sweeps")
        print(b.bench_rendezvous())
    return EXIT_OK


def _startup(args: argparse.Namespace) -> int:
    from mpc_docking.studies.startup import bench_startup

    if args.solver or args.no_ipopt:
        raise CommandError("bench startup has no --solver or --no-ipopt: it times the command "
                           "line itself")
    if args.against is not None:
        from mpc_docking.studies.startup import checkout_python

        try:
            checkout_python(args.against)
        except FileNotFoundError as exc:
            raise CommandError(f"--against: {exc}") from None
    print(bench_startup(rounds=5 if args.runs is None else args.runs, against=args.against,
                        main_job=args.main_job))
    return EXIT_OK


