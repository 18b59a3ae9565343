"""``mpc-docking plan FILE``: the open-loop plan (docking, dof 6; rendezvous, dof 3)."""

from __future__ import annotations

import argparse
from pathlib import Path

from mpc_docking.cli.base import (
    EXIT_FAILURE,
    EXIT_OK,
    RENDEZVOUS_COST_CHOICES,
    CommandError,
    add_scenario_argument,
    add_solver_argument,
    check_grid,
    command,
    output_dir,
    positive_seconds,
    rendezvous_cost,
)
from mpc_docking.opt.solvers import (
    POINT_PLAN_SOLVER,
    plan_solver,
    require_solver,
)
from mpc_docking.scenario import Scenario, load_scenario
from mpc_docking.util.progress import ProgressEvent, progress_display


def _plan_arguments(parser: argparse.ArgumentParser) -> None:
    add_scenario_argument(parser)
    parser.add_argument("--N", type=int, default=None, dest="n_intervals",
                        help="control intervals, at least 2 and at most the memory limit "
                             "(default: the scenario's n_intervals, 210 for the seed "
                             "scenarios)")
    add_solver_argument(parser, None, f"{POINT_PLAN_SOLVER} for a dof-6 point plan, else "
                                      "clarabel")
    parser.add_argument("--tf", type=positive_seconds, default=None,
                        help="fixed final time, s (default: the scenario's tf_s, else a "
                             "global search over [tf_min_s, tf_max_s])")
    parser.add_argument("--compare", type=str, default="50,210,420",
                        help="dof 6: comma-separated grid sizes for the Fig. 4 comparison at "
                             "the found tf ('' to skip; default 50,210,420); ignored for dof 3")
    parser.add_argument("--mode", choices=("point", "synchronized"), default="point",
                        help="dof 6: docking conditions (default: point, the paper's; "
                             "synchronized: also ports aligned and rates matched at tf, the "
                             "run's default, at tf = --tf, else the scenario's tf_s, else "
                             "tf_max_s; no --compare)")
    parser.add_argument("--ipopt", action="store_true",
                        help="dof 6: cross-check the plan with CasADi/IPOPT on the same "
                             "discretization, started at the plan (J/J_IPOPT on page 1)")
    parser.add_argument("--cost", choices=RENDEZVOUS_COST_CHOICES, default=None,
                        help="dof 3 only: rendezvous cost (default: the scenario's); without "
                             "--tf or the scenario's tf_s, time_fuel searches tf and the "
                             "others use the paper's tf of the case")
    parser.add_argument("--out", type=Path, default=None,
                        help="output directory (default: reports/<scenario name>/plan)")


@command("plan", help="optimal open-loop plan: docking (dof 6) or rendezvous (dof 3)",
         arguments=_plan_arguments)
def plan(args: argparse.Namespace) -> int:
    """Plan the docking (dof 6, successive convexification) or the rendezvous (dof 3, one
    convex program), verify it by re-simulation and write the results.

    dof 6 writes summary.json, trajectory.npz, scenario.toml, the paper-style figures
    (fig1..fig4, cost_vs_tf; PNG) and report.pdf; dof 3 writes summary.json, trajectory.npz,
    scenario.toml and report.pdf (with the second seed's Table 2 and the fuel optimum).
    """
    scn = load_scenario(args.scenario)
    if args.solver is None:
        args.solver = plan_solver(args.mode, scn.dof)
        require_solver(args.solver)
    if args.n_intervals is not None:
        check_grid("--N", args.n_intervals)
    if scn.dof == 3:
        return _plan_rendezvous(args, scn)
    if args.cost is not None:
        raise CommandError(f"--cost applies to dof-3 rendezvous scenarios; {scn.name!r} has "
                           f"dof {scn.dof}")
    try:
        compare = tuple(int(c) for c in args.compare.split(",") if c.strip())
    except ValueError:
        raise CommandError(f"--compare must list integers, not {args.compare!r}") from None
    for n in compare:
        check_grid("--compare", n)
    out = output_dir(scn, args.out, "plan", "plan")
    from mpc_docking.jobs.plan import execute_plan, write_plan_outputs  # after the checks

    with progress_display(quiet=args.quiet) as progress:
        outcome = execute_plan(scn, n_intervals=args.n_intervals, solver=args.solver,
                               tf=args.tf, compare=compare, progress=progress,
                               mode=args.mode, ipopt=args.ipopt)
    s = outcome.summary
    print(f"{s.scenario}: {s.status}, verified={s.verified}, N={s.N}, {s.solver}, "
          f"{s.iterations} SCP iterations")
    print(f"  tf = {s.tf_s:.2f} s{' (searched)' if s.tf_free else ''}, cost = {s.cost:.6g} "
          f"(thrust {s.cost_thrust:.6g}, torque {s.cost_torque:.6g}), dv = {s.delta_v_mps:.4g} m/s")
    print(f"  docking errors {s.docking_position_error_m:.2e} m, "
          f"{s.docking_velocity_error_mps:.2e} m/s; min separation {s.min_separation_m:.6f} m")
    print(f"  solve {s.solve_time_s:.3f} s (build included), re-solve {s.resolve_time_s:.3f} s"
          + (f"; {s.fallback_solves} subproblem(s) re-solved by the fallback solver "
             f"{s.solver_settings['fallback']['name']}" if s.fallback_solves else ""))
    if s.mode == "synchronized":
        print("  synchronized terminal conditions (ports aligned, rates matched); no --compare")
    if not s.verified:
        print(f"  NOT verified: {s.verification}")
    if outcome.cross_check is not None:
        c = outcome.cross_check
        ratio = f", J/J_IPOPT = {s.cost / c['cost']:.6g}" if "cost" in c else ""
        print(f"  IPOPT cross-check: {c['status']}{ratio}")
    from mpc_docking.report import write_plan_report

    with progress_display(quiet=args.quiet) as progress:
        progress(ProgressEvent("report", 0, 2, message="figures and data"))
        paths = write_plan_outputs(outcome, out,
                                   cli_overrides=getattr(args, "cli_overrides", None))
        progress(ProgressEvent("report", 1, 2, message="rendering report.pdf"))
        paths.append(write_plan_report(out))
    for path in paths:
        print(f"wrote {path}")
    return EXIT_OK if s.status == "converged" and s.verified else EXIT_FAILURE


def _plan_rendezvous(args: argparse.Namespace, scn: Scenario) -> int:
    """The dof-3 branch of ``plan`` (:mod:`mpc_docking.jobs.rendezvous`)."""
    if args.mode == "synchronized":
        raise CommandError(f"--mode {args.mode} needs docking ports (dof 6); {scn.name!r} is a "
                           "dof-3 rendezvous")
    if args.ipopt:
        raise CommandError(f"--ipopt cross-checks a docking plan (dof 6) with the NLP; "
                           f"{scn.name!r} is a dof-3 rendezvous (its plan is a convex program, "
                           "solved to optimality)")
    cost = rendezvous_cost(args, scn)
    out = output_dir(scn, args.out, "plan", "rendezvous plan")
    from mpc_docking.jobs.rendezvous import (  # the solvers load after the checks
        execute_rendezvous_plan,
        infeasible_text,
        write_rendezvous_plan_outputs,
    )

    outcome = execute_rendezvous_plan(scn, cost=cost, solver=args.solver, tf=args.tf,
                                      n_intervals=args.n_intervals)
    s = outcome.summary
    status = s.status if s.feasible else f"INFEASIBLE (solver: {s.status})"
    print(f"{s.scenario}: {status}, verified={s.verified}, cost {s.cost}, N={s.N}, "
          f"{s.solver}")
    print(f"  tf = {s.tf_s:.2f} s ({s.tf_source}), delta-v {s.delta_v_mps:.5f} m/s, "
          f"max violation {s.max_violation_pct:.2g} %")
    print(f"  final errors {s.final_position_error_m:.2e} m, {s.final_velocity_error_mps:.2e} "
          f"m/s; re-solve {s.resolve_time_s:.3f} s = {s.compute_pct_of_tf:.3g} % of tf")
    if s.paper is not None:
        p = s.paper
        fp = s.fuel_at_paper_tf or {}
        print(f"  paper (Table 2): tf {p['tf_s']:g} s, delta-v {p['delta_v_mps']:g} m/s; fuel "
              f"optimum at that tf {fp.get('delta_v_mps', float('nan')):.5f} m/s")
    if not s.feasible:
        print(f"  NOT feasible: {infeasible_text(outcome.plan)}")
    for path in write_rendezvous_plan_outputs(outcome, out,
                                              cli_overrides=getattr(args, "cli_overrides", None)):
        print(f"wrote {path}")
    return EXIT_OK if s.verified else EXIT_FAILURE


