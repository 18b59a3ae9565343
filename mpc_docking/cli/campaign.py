"""``mpc-docking campaign FILE --runs N --out DIR``: Monte Carlo campaigns on Dask."""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

from mpc_docking.cli.base import (
    EXIT_FAILURE,
    EXIT_OK,
    CommandError,
    add_scenario_argument,
    add_solver_argument,
    command,
    positive_seconds,
)
from mpc_docking.errors import MpcDockingError
from mpc_docking.opt.solvers import (
    MPC_SOLVER,
)
from mpc_docking.scenario import load_scenario
from mpc_docking.util.io import check_output_dir


def _budget(text: str) -> float:
    """``--time-budget``: positive seconds or ``inf``."""
    if text.strip().lower() == "inf":
        return math.inf
    return positive_seconds(text)


def _campaign_arguments(parser: argparse.ArgumentParser) -> None:
    add_scenario_argument(parser)
    parser.add_argument("--runs", type=int, required=True,
                        help="runs (per grid cell with --grid)")
    parser.add_argument("--seed", type=int, default=0,
                        help="campaign seed; run i draws from (seed, i) (default 0)")
    parser.add_argument("--out", type=Path, required=True, metavar="DIR",
                        help="campaign directory (resumed when it holds the same campaign)")
    parser.add_argument("--workers", type=int, default=2,
                        help="LocalCluster worker processes, one thread each (default 2)")
    parser.add_argument("--scheduler", type=str, default=None, metavar="ADDRESS",
                        help="an existing Dask scheduler instead of a LocalCluster")
    parser.add_argument("--mode", choices=("point", "synchronized"), default="synchronized",
                        help="docking conditions (default: synchronized)")
    add_solver_argument(parser, MPC_SOLVER, MPC_SOLVER)
    parser.add_argument("--grid", action="append", default=[], metavar="NAME=LO:HI:COUNT",
                        help="envelope axis (rate deg/s, thrust N, range m), repeated for "
                        "up to all three (rate x thrust x range)")
    parser.add_argument("--time-budget", type=_budget, default=None, metavar="SECONDS",
                        help="controller compute budget per step (CPU time of its thread), "
                             "s, or 'inf' for none (rows then cannot depend on the machine "
                             "at all; default: the scenario's [mpc] time_budget_s)")
    parser.add_argument("--chunk", type=int, default=None,
                        help="runs per Dask task (default: about four tasks per worker, 1-8)")
    parser.add_argument("--only", type=int, default=None, metavar="INDEX",
                        help="re-fly run INDEX alone, in this process; writes its run "
                             "outputs to DIR/replay/run-INDEX and compares with its row")
    parser.add_argument("--no-report", action="store_true", help="skip report.pdf")
    parser.add_argument("--check-not-dockable", type=int, default=0, metavar="K",
                        help="try harder on a seeded sample of K not_dockable runs: IPOPT "
                             "(nlp extra) from every start at the scheduled time, the next "
                             "windows and a longer horizon; each verdict (confirmed, "
                             "refuted: in the run's own window, later_window) in "
                             "DIR/not_dockable_check.json, the summary and the report "
                             "(default 0: none)")
    parser.add_argument("--summary-only", action="store_true",
                        help="fly nothing: write summary.json and report.pdf of the runs "
                             "finished so far (a stopped campaign; exit 1 while runs are "
                             "missing, as the summary says)")


@command("campaign", help="Monte Carlo campaign of closed-loop runs on Dask (dispersions, "
         "envelope grid)", arguments=_campaign_arguments)
def campaign(args: argparse.Namespace) -> int:
    """Fly the closed loop --runs times over the scenario's [dispersions] (or a --grid
    envelope) on Dask; write DIR/runs/*.parquet (one row per run, appended as chunks
    finish), DIR/summary.json and DIR/report.pdf.  Killed and started again with the same
    arguments, it resumes.  Exit 0 when every run finished (whatever its status)."""
    from mpc_docking.campaign.envelope import check_grid, parse_grid_axis
    from mpc_docking.campaign.spec import CampaignSpec

    scn = load_scenario(args.scenario)
    if scn.dof != 6:
        raise CommandError(f"campaign flies dof-6 dockings; {scn.name!r} has dof {scn.dof}")
    for option, value in (("--runs", args.runs), ("--workers", args.workers),
                          ("--chunk", args.chunk)):
        if value is not None and value < 1:
            raise CommandError(f"{option} must be at least 1, not {value}")
    if args.check_not_dockable < 0:
        raise CommandError(f"--check-not-dockable must be non-negative, not "
                           f"{args.check_not_dockable}")
    if args.check_not_dockable > 0:
        from mpc_docking.campaign.recheck import require_nlp
        from mpc_docking.guidance.nlp import CasadiUnavailableError

        try:
            require_nlp("--check-not-dockable")
        except CasadiUnavailableError as exc:
            raise CommandError(str(exc)) from None
    if args.seed < 0:
        raise CommandError(f"--seed must be non-negative, not {args.seed}")
    check_output_dir(args.out, "campaign")  # before any work, as run's and plan's --out
    from mpc_docking.control.horizon import check_horizon
    from mpc_docking.sim.limits import scheduled_docking_time

    try:
        grid = tuple(parse_grid_axis(g) for g in args.grid)
        check_grid(grid, scn)
        check_horizon(scn, scheduled_docking_time(scn), args.mode)
    except MpcDockingError as exc:
        raise CommandError(str(exc)) from None
    spec = CampaignSpec(scenario=scn, scenario_text=Path(args.scenario).read_text("utf-8"),
                        scenario_path=str(args.scenario), runs=args.runs, seed=args.seed,
                        mode=args.mode, solver=args.solver, grid=grid,
                        time_budget_s=args.time_budget)
    if args.only is not None:
        return _campaign_only(spec, args)
    from mpc_docking.campaign.results import CampaignMismatch, ResultStore  # checks done
    from mpc_docking.campaign.runner import run_campaign
    from mpc_docking.jobs.campaign import finish

    try:
        if args.summary_only:
            if not (Path(args.out) / "campaign.json").exists():
                raise CommandError(f"{args.out}: no campaign here (no campaign.json)")
            store = ResultStore(Path(args.out))
            store.prepare(spec.identity(), spec.scenario_text)
            if store.table() is None:
                raise CommandError(f"{args.out}: no finished runs yet")
        else:
            store = run_campaign(spec, args.out, workers=args.workers,
                                 scheduler=args.scheduler, chunk=args.chunk,
                                 progress=not args.quiet)
    except CampaignMismatch as exc:
        raise CommandError(str(exc)) from None
    s = finish(spec, store, str(args.out), report=not args.no_report,
                        check_not_dockable=args.check_not_dockable)
    lo, hi = s["success_rate_ci95"]
    print(f"{scn.name}: {s['successes']}/{s['runs_finished']} {s['success_status']} "
          f"({100.0 * s['success_rate']:.1f} %, 95 % CI {100.0 * lo:.1f}-{100.0 * hi:.1f} %); "
          + ", ".join(f"{k} {v}" for k, v in s["status_counts"].items()))
    print(f"  solve-time p99 over all steps {s['solve_time_p99_all_steps_ms'] or math.nan:.1f} ms; "
          f"wrote "
          f"{args.out}/summary.json" + ("" if args.no_report else f", {args.out}/report.pdf"))
    nav = s.get("navigation")
    if nav:
        parts = [f"{name} {nav[f'nees_{name}']['consistent']}/{nav[f'nees_{name}']['tested']}"
                 f" ({nav[f'nees_{name}']['optimistic']} optimistic)"
                 for name in ("translation", "attitude")]
        print(f"  navigation: {nav['runs']} runs with the filter, NEES consistent "
              f"(time-average test) in {nav['nees_both_consistent']} "
              f"({100.0 * nav['nees_both_consistent_fraction']:.1f} %); " + ", ".join(parts)
              + f"; observation median {nav['observation_s'].get('median', math.nan):.0f} s")
    check = s.get("not_dockable_check")
    if check is not None:
        print(f"  not_dockable checked by trying harder: {check['sampled']} of "
              f"{check['not_dockable']}: {check['confirmed']} confirmed, {check['refuted']} "
              f"refuted, {check['later_window']} dockable only later, "
              f"{check['not_checked']} not checked "
              f"({args.out}/not_dockable_check.json)")
    if s["runs_finished"] < s["runs_total"]:
        print(f"  {s['runs_finished']} of {s['runs_total']} runs finished; the same command "
              "without --summary-only flies the rest")
    return EXIT_OK if s["runs_finished"] == s["runs_total"] else EXIT_FAILURE


def _campaign_only(spec: object, args: argparse.Namespace) -> int:
    """``campaign ... --only INDEX``: re-fly one run and compare it with its stored row."""
    from mpc_docking.campaign.results import ResultStore
    from mpc_docking.campaign.runner import fly_draw, result_row, rows_equal
    from mpc_docking.campaign.spec import CampaignSpec
    from mpc_docking.jobs.run import write_run_outputs
    from mpc_docking.sim.flight.records import success_status

    assert isinstance(spec, CampaignSpec)
    if not 0 <= args.only < spec.total:
        raise CommandError(f"--only must lie in [0, {spec.total - 1}], not {args.only}")
    draw, cell, result, error = fly_draw(spec, args.only)
    row = result_row(spec, draw, cell, result, error, float("nan"))
    print(f"run {args.only}: {row['status']}" + (f" ({row['reason']})" if row["reason"] else "")
          + f"; docking errors {row['docking_position_error_m']:.3e} m, "
          f"{row['docking_velocity_error_mps']:.3e} m/s, {row['attitude_error_deg']:.3g} deg, "
          f"{row['rate_error_degps']:.3g} deg/s; dv {row['delta_v_mps']:.4g} m/s")
    if result is not None:
        out = Path(args.out) / "replay" / f"run-{args.only}"
        for path in write_run_outputs(result, draw.scenario, out):
            print(f"wrote {path}")

    store = ResultStore(Path(args.out))
    saved = Path(args.out) / "campaign.json"
    table = None
    if saved.exists():
        if json.loads(saved.read_text(encoding="utf-8")) == spec.identity():
            table = store.table()
        else:
            print(f"{saved} is another campaign's (other arguments): not compared")
    if table is not None:
        stored = [r for r in table.to_pylist() if r["index"] == args.only]
        if stored:
            diff = rows_equal(stored[0], row)
            print("matches the campaign's row" if not diff
                  else "differs from the campaign's row: " + ", ".join(diff))
            return EXIT_OK if not diff else EXIT_FAILURE
    if not saved.exists() or table is not None:
        print(f"no stored row of run {args.only} in {args.out} (not flown by a campaign "
              "there): nothing compared")
    return EXIT_OK if row["status"] == success_status(spec.mode) else EXIT_FAILURE


