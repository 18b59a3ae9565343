"""``mpc-docking compare-solvers FILE``: the solver study."""

from __future__ import annotations

import argparse
from pathlib import Path

from mpc_docking.cli.base import (
    EXIT_OK,
    CommandError,
    add_scenario_argument,
    command,
    output_dir,
)
from mpc_docking.opt.solvers import (
    SOLVERS,
)
from mpc_docking.scenario import load_scenario


def _compare_arguments(parser: argparse.ArgumentParser) -> None:
    add_scenario_argument(parser)
    parser.add_argument("--solvers", type=str, default=",".join(SOLVERS),
                        help=f"comma-separated: {', '.join(SOLVERS)} (default: all of them), "
                             "hpipm (Riccati-based interior point, through CasADi) and any "
                             "solver cvxpy has installed (daqp, scs, ecos, highs; absent ones "
                             "skipped)")
    parser.add_argument("--modes", type=str, default="point",
                        help="comma-separated corpora: point, synchronized, corridor")
    parser.add_argument("--stride", type=int, default=1,
                        help="re-solve every STRIDE-th recorded subproblem")
    parser.add_argument("--max-subproblems", type=int, default=100, metavar="N",
                        help="re-solve at most N recorded subproblems per corpus, spread "
                             "evenly over the run (default: 100; 0: all)")
    parser.add_argument("--no-closed-loop", action="store_true",
                        help="skip the closed-loop runs per solver")
    parser.add_argument("--out", type=Path, default=None,
                        help="output directory (default: reports/<scenario name>/solvers)")


@command("compare-solvers", help="re-solve recorded subproblems with every solver against a "
         "high-accuracy reference; closed loop per solver", arguments=_compare_arguments)
def compare_solvers_command(args: argparse.Namespace) -> int:
    """Compare solvers on the scenario's recorded closed-loop subproblems
    (:mod:`mpc_docking.studies.solver_study`); writes comparison.json, comparison.csv,
    comparison.parquet and comparison.pdf."""
    from mpc_docking.studies.solver_study import MODES, compare_solvers, write_outputs

    scn = load_scenario(args.scenario)
    if scn.dof != 6:
        raise CommandError(f"compare-solvers needs a docking scenario (dof 6); {scn.name!r} "
                           f"has dof {scn.dof}")
    modes = [m.strip() for m in args.modes.split(",") if m.strip()]
    bad = [m for m in modes if m not in MODES]
    if bad or not modes:
        raise CommandError(f"--modes must list some of {', '.join(MODES)}, not {args.modes!r}")
    if args.stride < 1:
        raise CommandError(f"--stride must be at least 1, not {args.stride}")
    if args.max_subproblems < 0:
        raise CommandError(f"--max-subproblems must be 0 (all) or positive, not "
                           f"{args.max_subproblems}")
    from mpc_docking.studies.solver_study import check_solver_names, variants

    try:
        solvers = check_solver_names(args.solvers.split(","))
    except ValueError as exc:
        raise CommandError(f"--solvers: {exc}") from None
    if not variants(solvers)[0]:
        raise CommandError(f"--solvers: none of {', '.join(solvers)} is installed")
    out = output_dir(scn, args.out, "solvers", "solver study")
    result = compare_solvers(scn, solvers, modes=modes, stride=args.stride,
                             loop=not args.no_closed_loop, max_subproblems=args.max_subproblems)
    if result.skipped:
        print(f"skipped (not installed): {', '.join(result.skipped)}")
    for mode, n in result.corpus_sizes.items():
        total = (result.recorded_sizes or {}).get(mode, n)
        print(f"  corpus {mode}: {n} of {total} recorded subproblems re-solved")
    for name, s in result.summary.items():
        t = s["total_time_s"]
        print(f"  {name:>14}: solved {s['solved']}/{s['solves']}, time median "
              f"{1e3 * t['median']:.2f} ms, p95 {1e3 * t['p95']:.2f} ms, max gap "
              f"{s['objective_gap']['max']:.1e}")
    for r in result.closed_loop:
        print(f"  closed loop {r['mode']}/{r['solver']}: {r['status']}, step p95 "
              f"{r['step_time_p95_ms']:.1f} ms, cost {r['cost']:.6g}")
    for path in write_outputs(result, scn, out):
        print(f"wrote {path}")
    return EXIT_OK


