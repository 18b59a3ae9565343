"""``mpc-docking run FILE``: the closed loop (MPC against the truth plant)."""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path
from typing import TYPE_CHECKING, Literal

from mpc_docking.cli.base import (
    EXIT_FAILURE,
    EXIT_OK,
    RENDEZVOUS_COST_CHOICES,
    CommandError,
    add_scenario_argument,
    add_solver_argument,
    command,
    output_dir,
    positive_seconds,
    print_error,
    rendezvous_cost,
    with_plant,
)
from mpc_docking.errors import MpcDockingError
from mpc_docking.opt.solvers import (
    MPC_SOLVER,
    mpc_solver,
    require_solver,
)
from mpc_docking.scenario import (
    NAVIGATION_MODES,
    NavigationMode,
    Scenario,
    load_scenario,
)
from mpc_docking.scenario import NAVIGATION_SIGMAS as FILTER_SIGMAS
from mpc_docking.util.progress import ProgressEvent, progress_display
from mpc_docking.util.provenance import process_age_s

if TYPE_CHECKING:
    from mpc_docking.sim.flight.records import RunSummary


def _corridor(text: str) -> tuple[float, float]:
    """``--corridor [DEG[,SECONDS]]``: half-angle (deg) and active time before docking (s)."""
    parts = [x for x in text.split(",") if x.strip()] if text else []
    try:
        values = [float(x) for x in parts]
    except ValueError:
        raise argparse.ArgumentTypeError(f"not DEG[,SECONDS]: {text!r}") from None
    if len(values) > 2:
        raise argparse.ArgumentTypeError(f"not DEG[,SECONDS]: {text!r}")
    deg = values[0] if values else 20.0
    seconds = values[1] if len(values) > 1 else 40.0
    if not (0.0 < deg < 90.0 and math.isfinite(seconds) and seconds >= 0.0):
        raise argparse.ArgumentTypeError(f"need 0 < DEG < 90 and SECONDS >= 0, not {text!r}")
    return deg, seconds


def _run_arguments(parser: argparse.ArgumentParser) -> None:
    add_scenario_argument(parser)
    add_solver_argument(parser, None, f"{MPC_SOLVER} for a dof-6 docking (its initial plan: "
                        "clarabel), clarabel with --corridor and for a dof-3 rendezvous")
    parser.add_argument("--mode", choices=("point", "synchronized"), default=None,
                        help="dof 6: docking conditions (default: synchronized, ports "
                             "aligned and rates matched; point: docking points only, as in "
                             "the paper, ends point_reached)")
    parser.add_argument("--tf", type=positive_seconds, default=None,
                        help="scheduled docking time (dof 6) or fixed final time (dof 3), s "
                             "(default: the scenario's tf_s, else dof 6: tf_max_s, dof 3: "
                             "the paper's tf of the case, else tf_max_s)")
    parser.add_argument("--noise", action="store_true",
                        help="navigation noise from the scenario's [navigation] section (the "
                             "same as --navigation noise)")
    parser.add_argument("--navigation", choices=NAVIGATION_MODES, default=None,
                        help="dof 6: truth (the controller is handed the truth), noise (the "
                             "truth plus the [navigation] sigmas) or filter (seeded sensors, "
                             "the Kalman filter and the target MEKF; the controller starts "
                             "from [navigation] target_inertia_prior_kgm2); default: the "
                             "scenario's [navigation] mode")
    parser.add_argument("--record-subproblems", action="store_true",
                        help="dof 6: save every convex subproblem's data to subproblems.npz "
                             "(for solver studies)")
    parser.add_argument("--cost", choices=RENDEZVOUS_COST_CHOICES, default=None,
                        help="dof 3 only: rendezvous cost of every step (default: the "
                             "scenario's)")
    parser.add_argument("--corridor", type=_corridor, nargs="?", const=(20.0, 40.0),
                        default=None, metavar="DEG[,SECONDS]",
                        help="dof 6 only: approach corridor, a cone of half-angle DEG "
                             "(default 20) about the target's port axis, active over the "
                             "last SECONDS (default 40) before docking")
    parser.add_argument("--plant", choices=("native", "basilisk"), default=None,
                        help="dof 6 only: truth plant (default: the scenario's [simulation] "
                             "plant, else native; basilisk needs mpc-docking[basilisk])")
    parser.add_argument("--out", type=Path, default=None,
                        help="output directory (default: reports/<scenario name>)")
    parser.add_argument("--N", default=None, dest="n_intervals", help=argparse.SUPPRESS)


@command("run", help="closed-loop MPC (docking or rendezvous) against the nonlinear truth "
         "plant", arguments=_run_arguments)
def run(args: argparse.Namespace) -> int:
    """Fly the docking (dof 6) or the rendezvous (dof 3) in closed loop (MPC + truth plant)
    and write the results.

    Writes summary.json, log.parquet (one row per control step), scenario.toml and
    report.pdf to the output directory, whatever the run's status.  Exit status 0 when
    docked (dof 6; in point mode also point_reached) or captured at the final time (dof 3),
    1 otherwise.
    """
    scn = with_plant(load_scenario(args.scenario), args.plant)
    if args.solver is None:
        args.solver = mpc_solver(scn.dof, corridor=args.corridor is not None)
        require_solver(args.solver)
    navigation = _navigation_option(args, scn)
    if args.n_intervals is not None:
        raise CommandError(
            f"run has no --N: the closed loop takes one control step per [mpc] "
            f"control_period_s ({scn.mpc.control_period_s:g} s here) to the docking time "
            "(--tf), each on a fixed horizon grid; --N sets the grid of `mpc-docking plan`")
    if scn.dof == 3:
        _check_rendezvous_options(args, scn, navigation)
        return _run_rendezvous(args, scn)
    mode = _docking_mode(args, scn, navigation)
    out = output_dir(scn, args.out, "", "run")
    # every check above is light (no solver, no compiled kernel): a bad input is answered at
    # once; the flight's modules load from here on
    from mpc_docking.guidance.docking import CorridorSettings
    from mpc_docking.jobs.run import execute_run, write_run_outputs
    from mpc_docking.sim.flight.records import success_status

    with progress_display(quiet=args.quiet) as progress:
        startup_s = process_age_s()
        result = execute_run(scn, solver=args.solver, mode=mode, tf=args.tf,
                             navigation=navigation,
                             record_subproblems=args.record_subproblems,
                             corridor=None if args.corridor is None else CorridorSettings(
                                 *args.corridor), progress=progress)
    s = result.summary
    _print_run_summary(s)
    t_outputs = time.perf_counter()
    with progress_display(quiet=args.quiet) as progress:
        progress(ProgressEvent("report", 0, 1, message="rendering report.pdf"))
        paths = write_run_outputs(result, scn, out, cli_overrides=args.cli_overrides,
                                  startup_s=startup_s)
    t_outputs = time.perf_counter() - t_outputs
    for path in paths:
        print(f"wrote {path}")
    report_s = _report_seconds(out)
    report = f" (report {report_s:.2f} s)" if report_s is not None else ""
    print(f"  timing: start-up {startup_s:.2f} s, flight {s.wall_time_s:.2f} s, outputs "
          f"{t_outputs:.2f} s{report}")
    if not any(p.name == "report.pdf" for p in paths):
        print_error("the report could not be rendered (summary.json: report_error)")
        return EXIT_FAILURE
    return EXIT_OK if s.status == success_status(s.mode) else EXIT_FAILURE


def _navigation_option(args: argparse.Namespace, scn: Scenario) -> NavigationMode | None:
    """The navigation mode ``--noise`` / ``--navigation`` ask for (None: the scenario's),
    checked against each other and against the scenario's noise."""
    if args.noise and args.navigation not in (None, "noise"):
        raise CommandError(f"--noise is --navigation noise; it contradicts --navigation "
                           f"{args.navigation}")
    navigation: NavigationMode | None = "noise" if args.noise else args.navigation
    if args.navigation == "noise" and not args.noise and not scn.navigation.has_noise:
        raise CommandError(f"--navigation noise: {scn.name!r} has no navigation noise (its "
                           "[navigation] sigmas are all 0 or absent): add them to fly with "
                           "noise")
    if args.noise and not scn.navigation.has_noise:
        raise CommandError(f"--noise: {scn.name!r} has no navigation noise (its [navigation] "
                           "sigmas are all 0 or absent): add them to fly with noise")
    return navigation


def _check_rendezvous_options(args: argparse.Namespace, scn: Scenario,
                              navigation: NavigationMode | None) -> None:
    """Refuse the dof-6 options for a dof-3 rendezvous; ``args.noise`` set from
    ``navigation``."""
    if args.navigation not in (None, "truth", "noise"):
        raise CommandError(f"--navigation {args.navigation} estimates a target's attitude "
                           f"(dof 6); {scn.name!r} is a dof-3 rendezvous")
    args.noise = navigation == "noise"
    if args.corridor is not None:
        raise CommandError(f"--corridor needs a docking port (dof 6); {scn.name!r} is a "
                           "dof-3 rendezvous")
    if args.record_subproblems:
        raise CommandError(f"--record-subproblems records the docking MPC's subproblems "
                           f"(dof 6); {scn.name!r} is a dof-3 rendezvous")


def _docking_mode(args: argparse.Namespace, scn: Scenario, navigation: NavigationMode | None
                  ) -> Literal["point", "synchronized"]:
    """The docking mode of a dof-6 run, after its options are checked: the filter's
    sigmas, no ``--cost``, and a docking time the run and the horizon can fly."""
    from mpc_docking.control.horizon import check_horizon
    from mpc_docking.sim.limits import check_run_length, scheduled_docking_time

    if navigation == "filter":
        zero = [name for name in FILTER_SIGMAS if not getattr(scn.navigation, name) > 0.0]
        if zero:
            raise CommandError(f"--navigation filter: {scn.name!r} has [navigation] "
                               f"{', '.join(zero)} = 0; the filters need positive sensor "
                               "sigmas")
    if args.cost is not None:
        raise CommandError(f"--cost applies to dof-3 rendezvous scenarios; {scn.name!r} has "
                           f"dof {scn.dof}")
    mode: Literal["point", "synchronized"] = (
        "point" if args.mode == "point" else "synchronized")
    try:
        t_sched = scheduled_docking_time(scn, args.tf)
        check_run_length(t_sched, 60.0, scn.mpc.control_period_s)
        check_horizon(scn, t_sched, mode)
    except MpcDockingError as exc:
        source = "--tf" if args.tf is not None else f"{scn.source or scn.name}: the docking time"
        raise CommandError(f"{source}: {exc}") from None
    return mode


def _print_run_summary(s: RunSummary) -> None:
    """The run's outcome on stdout: status, set-up, capture criteria, figures, timing."""
    print(f"{s.scenario}: {s.status.upper()}{': ' + s.reason if s.reason else ''}")
    nav = s.navigation.get("mode", "noise" if s.navigation_noise else "truth")
    print(f"  {s.solver}, mode {s.mode}, navigation {nav}; "
          f"plant {s.plant}; {s.faults} faults, {len(s.events)} events")
    if nav == "filter":
        print(f"  navigation: observed {s.navigation.get('observation_s', 0.0):g} s before the "
              f"approach; {_nees_text(s.navigation)}")
    where = (f"at contact t = {s.t_capture_s:g} s" if s.t_capture_s is not None
             else f"at t = {s.t_end_s:g} s (not captured)")
    print(f"  capture criteria {where} (scheduled {s.t_dock_s:.1f} s): " + ", ".join(
        f"{k} {c['value']:.3g}/{c['tolerance']:g} {'ok' if c['met'] else 'NOT MET'}"
        + ("" if c["required"] else " (not required)") for k, c in s.capture.items()))
    print(f"  min separation {s.min_separation_m:.6f} m (keep-out {s.keepout_m:g} m); "
          f"dv {s.delta_v_mps:.4g} m/s; cost {s.cost:.6g}")
    print(f"  step time median {s.step_time_median_ms:.1f} ms, p95 {s.step_time_p95_ms:.1f} ms "
          f"(control period {s.control_period_s * 1e3:.0f} ms); {s.steps} steps, "
          f"{s.fallbacks} fallbacks, wall {s.wall_time_s:.2f} s")
    if s.solver_fallback_solves:
        from mpc_docking.control.docking import mpc_solver_settings

        fb = mpc_solver_settings(s.solver).fallback  # type: ignore[arg-type]
        print(f"  {s.solver_fallback_solves} subproblem(s) that {s.solver} ended inaccurately "
              f"were solved again by the fallback solver {fb.name if fb else '?'}")


def _nees_text(block: dict[str, object]) -> str:
    """The NEES fractions of a summary's navigation block, one line."""
    parts = []
    for name in ("translation", "attitude"):
        nees = block.get(f"nees_{name}")
        if isinstance(nees, dict) and nees.get("fraction_inside") is not None:
            verdict = nees.get("verdict")
            parts.append(f"{name} {100 * float(nees['fraction_inside']):.0f} %"
                         + (f" (run average {float(nees['mean']):.3g} of {nees['dof']} dof: "
                            f"{verdict})" if verdict else ""))
    return "NEES inside the chi-square 95 % bounds: " + (", ".join(parts) or "none")


def _report_seconds(out: Path) -> float | None:
    """summary.json's ``timing.report_s`` (the report's render time), if readable."""
    try:
        timing = json.loads((out / "summary.json").read_text(encoding="utf-8"))["timing"]
        return float(timing["report_s"])
    except (OSError, ValueError, KeyError, TypeError):
        return None


def _run_rendezvous(args: argparse.Namespace, scn: Scenario) -> int:
    """The dof-3 branch of ``run`` (:mod:`mpc_docking.jobs.rendezvous`)."""
    if args.mode is not None:  # point mode too: a rendezvous ends at its final state
        raise CommandError(f"--mode {args.mode} chooses a docking's terminal condition and "
                           f"needs docking ports (dof 6); {scn.name!r} is a dof-3 rendezvous")
    cost = rendezvous_cost(args, scn)
    out = output_dir(scn, args.out, "", "rendezvous run")
    from mpc_docking.jobs.rendezvous import (  # the solvers load after the checks
        execute_rendezvous_run,
        infeasible_text,
        write_rendezvous_run_outputs,
    )

    outcome = execute_rendezvous_run(scn, cost=cost, solver=args.solver, tf=args.tf,
                                     navigation_noise=args.noise)
    s = outcome.result.summary
    print(f"{s.scenario}: {s.status}{' (' + s.reason + ')' if s.reason else ''}, cost {s.cost}, "
          f"{s.solver}, noise {'on' if s.navigation_noise else 'off'}")
    print(f"  tf = {s.tf_s:g} s ({outcome.tf_source}); final errors "
          f"{s.final_position_error_m:.2e} m, {s.final_velocity_error_mps:.2e} m/s")
    if outcome.open_loop.feasible:
        print(f"  delta-v {s.delta_v_mps:.5f} m/s, open loop "
              f"{outcome.open_loop.delta_v_mps:.5f} m/s (ratio {outcome.delta_v_ratio:.4f})")
    else:
        print(f"  delta-v {s.delta_v_mps:.5f} m/s; no open-loop reference: "
              f"{infeasible_text(outcome.open_loop)}")
    print(f"  step time median {s.step_time_median_ms:.1f} ms, p95 {s.step_time_p95_ms:.1f} ms "
          f"(Ts {s.control_period_s:g} s); {s.steps} steps, {s.fallbacks} fallbacks, wall "
          f"{s.wall_time_s:.2f} s")
    for path in write_rendezvous_run_outputs(outcome, out,
                                             cli_overrides=getattr(args, "cli_overrides", None)):
        print(f"wrote {path}")
    return EXIT_OK if s.status == "captured" else EXIT_FAILURE


