"""The ``mpc-docking`` command line.

Subcommands::

    mpc-docking validate FILE                          check a scenario, print a summary
    mpc-docking predict FILE [--out DIR] [--dt SECONDS] predict the target's docking port
    mpc-docking plan FILE [--N N] [--solver S] [--tf T] [--cost C] [--out DIR]  optimal plan
    mpc-docking run FILE [--solver S] [--mode M] [--noise] [--cost C] [--out DIR]  closed loop
    mpc-docking report DIR                             re-render a result's PDF report
    mpc-docking bench plan|run|rendezvous              benchmarks (medians, ratios)

Exit status: 0 on success; 2 on invalid input (a malformed scenario, a bad option, a case
the command does not support), with one line ``error: <message>`` on stderr and no
traceback; 1 when the work itself fails (for example an output file cannot be written).

Adding a subcommand takes one function: decorate ``def name(args: argparse.Namespace) ->
int`` with :func:`command`, giving its help text and a function that adds its arguments
(:func:`add_scenario_argument` for the usual positional ``FILE``).  Raise
:class:`CommandError` for unsupported input; scenario errors are reported by :func:`main`.
Commands write their output with the atomic writers of :mod:`mpc_docking.io`, and only after
all of it has been computed, so a failure leaves no partial output.
"""

from __future__ import annotations

import argparse
import io
import math
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, cast

import numpy as np

from mpc_docking.errors import MpcDockingError, ScenarioError
from mpc_docking.opt.solvers import SOLVERS, SolverName
from mpc_docking.scenario import Scenario, load_scenario

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from mpc_docking.models.target import TargetPrediction

Runner = Callable[[argparse.Namespace], int]
ArgumentAdder = Callable[[argparse.ArgumentParser], None]

EXIT_OK = 0
EXIT_FAILURE = 1
EXIT_USAGE = 2
RENDEZVOUS_COST_CHOICES = ("fuel", "fuel_l1", "energy", "time_fuel")
"""``--cost`` choices (:data:`mpc_docking.rendezvous.RENDEZVOUS_COSTS`, kept literal here so
the parser is built without importing the solvers)."""
MAX_PREDICTION_POINTS = 1_000_000
"""Largest time grid ``predict`` accepts (memory guard against a tiny ``--dt``)."""


class CommandError(MpcDockingError):
    """A command cannot handle its (otherwise valid) input; reported with exit status 2."""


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


def _positive_seconds(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not (math.isfinite(value) and value > 0.0):
        raise argparse.ArgumentTypeError(f"must be a positive number of seconds, not {text!r}")
    return value


# --------------------------------------------------------------------------------------
# validate


def _fmt_vec(v: tuple[float, ...] | None) -> str:
    return "-" if v is None else "[" + ", ".join(f"{c:.6g}" for c in v) + "]"


def scenario_summary(scn: Scenario) -> str:
    """A short human-readable summary of a validated scenario (several lines)."""
    n = scn.orbit.mean_motion_radps
    s, m = scn.servicer, scn.maneuver
    axes = "body" if scn.dof == 6 else "LVLH"
    tf = "free" if m.tf_s is None else f"fixed at {m.tf_s:.6g} s"
    torque = "" if s.max_torque_Nm is None else f", torque <= {s.max_torque_Nm:.6g} N m per axis"
    lines = [
        f"scenario      {scn.name}" + (f"  ({scn.source})" if scn.source else ""),
        f"model         dof {scn.dof}, attitude_frame {scn.attitude_frame}",
        f"orbit         a = {scn.orbit.semi_major_axis_m:.9g} m, n = {n:.6e} rad/s "
        f"(period {2.0 * math.pi / n / 60.0:.2f} min)" + (", J2 in truth" if scn.orbit.j2 else ""),
        f"servicer      M = {s.mass_kg:.6g} kg, thrust <= {s.max_thrust_N:.6g} N per {axes} axis"
        f"{torque}",
        f"start         rho0 = {_fmt_vec(s.position_lvlh_m)} m "
        f"(|rho0| = {float(np.linalg.norm(s.position_lvlh_m)):.6g} m), "
        f"rho_dot0 = {_fmt_vec(s.velocity_lvlh_mps)} m/s",
        f"keep-out      |rho| >= {scn.keepout_radius_m:.6g} m",
    ]
    if scn.dof == 6 and scn.target.body is not None:
        b = scn.target.body
        lines.append(
            f"target        J = {_fmt_vec(b.inertia_kgm2)} kg m^2, "
            f"w0 = {_fmt_vec(b.rate_body_radps)} rad/s, d = {_fmt_vec(b.docking_point_body_m)} m"
        )
    else:
        lines.append(
            f"final state   r_f = {_fmt_vec(m.final_position_lvlh_m)} m, "
            f"v_f = {_fmt_vec(m.final_velocity_lvlh_mps)} m/s"
        )
    cost = m.cost + (f" (w = {m.weight_w:.6g})" if m.cost == "time_fuel" else "")
    lines.append(
        f"maneuver      cost {cost}, tf in [{m.tf_min_s:.6g}, {m.tf_max_s:.6g}] s ({tf}), "
        f"N = {m.n_intervals} (dt = {m.tf_max_s / m.n_intervals:.6g} s at tf_max)"
    )
    return "\n".join(lines)


@command("validate", help="check a scenario file and print a summary",
         arguments=add_scenario_argument)
def validate(args: argparse.Namespace) -> int:
    """Load and validate a scenario; print a short summary. Exit 2 if it is malformed."""
    print(scenario_summary(load_scenario(args.scenario)))
    return EXIT_OK


# --------------------------------------------------------------------------------------
# predict


def _predict_arguments(parser: argparse.ArgumentParser) -> None:
    add_scenario_argument(parser)
    parser.add_argument(
        "--out", type=Path, metavar="DIR", default=None,
        help="output directory (default: reports/<scenario name>/prediction)",
    )
    parser.add_argument(
        "--dt", type=_positive_seconds, metavar="SECONDS", default=None,
        help="largest grid step, s (default: tf_max / N of the scenario)",
    )


def prediction_grid(tf_max_s: float, dt_s: float) -> np.ndarray:
    """Uniform grid on ``[0, tf_max]`` with step at most ``dt`` that ends exactly at tf_max, s."""
    intervals = max(1, math.ceil(tf_max_s / dt_s * (1.0 - 1e-12)))
    if intervals + 1 > MAX_PREDICTION_POINTS:
        raise CommandError(
            f"--dt {dt_s:g} s gives {intervals + 1} grid points over {tf_max_s:g} s "
            f"(at most {MAX_PREDICTION_POINTS})"
        )
    return np.linspace(0.0, tf_max_s, intervals + 1)


def predict_scenario_target(scn: Scenario, t: np.ndarray) -> TargetPrediction:
    """Run :func:`~mpc_docking.models.target.predict_target` from a scenario's target."""
    from mpc_docking.models.target import predict_target

    body = scn.target.body
    if scn.dof != 6 or body is None:
        raise CommandError(
            f"predict needs a dof = 6 scenario (with target attitude); {scn.name!r} has "
            f"dof = {scn.dof}"
        )
    return predict_target(
        body.quaternion, body.rate_body_radps, body.inertia_kgm2, body.docking_point_body_m, t,
        mean_motion=scn.orbit.mean_motion_radps, attitude_frame=scn.attitude_frame,
    )


PREDICTION_CSV_COLUMNS = (
    "t_s", "q_i", "q_j", "q_k", "q_l", "w1_radps", "w2_radps", "w3_radps",
    "port_x_m", "port_y_m", "port_z_m", "port_vx_mps", "port_vy_mps", "port_vz_mps",
)
"""Columns of ``target_prediction.csv`` (quaternion scalar last; port in target LVLH)."""


def prediction_csv(pred: TargetPrediction) -> str:
    """The prediction as CSV text with a header row; values round-trip (17 digits)."""
    table = np.column_stack(
        [pred.t, pred.quaternion, pred.rate_body, pred.port_lvlh, pred.port_velocity_lvlh]
    )
    buf = io.StringIO()
    np.savetxt(buf, table, delimiter=",", fmt="%.17g", header=",".join(PREDICTION_CSV_COLUMNS),
               comments="")
    return buf.getvalue()


def prediction_figure(pred: TargetPrediction, title: str) -> Figure:
    """Docking-port position and velocity components in LVLH versus time (Agg canvas)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(8.0, 6.0), layout="constrained")
    FigureCanvasAgg(fig)
    ax_p, ax_v = fig.subplots(2, 1, sharex=True)
    for i, axis in enumerate(("x (radial)", "y (along-track)", "z (orbit normal)")):
        ax_p.plot(pred.t, pred.port_lvlh[:, i], label=axis)
        ax_v.plot(pred.t, pred.port_velocity_lvlh[:, i], label=axis)
    ax_p.set_ylabel("port position, LVLH [m]")
    ax_v.set_ylabel("port velocity, LVLH [m/s]")
    ax_v.set_xlabel("time t [s]")
    for ax in (ax_p, ax_v):
        ax.grid(True, alpha=0.3)
    ax_p.legend(loc="lower right", bbox_to_anchor=(1.0, 1.0), ncols=3, frameon=False)
    fig.suptitle(title)
    return fig


@command("predict", help="predict the target's docking port over [0, tf_max]",
         arguments=_predict_arguments)
def predict(args: argparse.Namespace) -> int:
    """Predict the tumbling target's docking port over [0, tf_max] (dof 6 scenarios).

    Writes target_prediction.npz (t, quaternion, rate_body, port_lvlh, port_velocity_lvlh),
    target_prediction.csv and target_prediction.png to the output directory.
    """
    from mpc_docking.io import atomic_savez, atomic_write_bytes, atomic_write_text

    scn = load_scenario(args.scenario)
    if args.out is not None:
        out = Path(args.out)
    elif scn.name in ("", ".", "..") or Path(scn.name).name != scn.name:
        raise CommandError(f"scenario name {scn.name!r} is not a directory name; give --out DIR")
    else:
        out = Path("reports") / scn.name / "prediction"
    dt = args.dt if args.dt is not None else scn.maneuver.tf_max_s / scn.maneuver.n_intervals
    pred = predict_scenario_target(scn, prediction_grid(scn.maneuver.tf_max_s, dt))

    # Render everything in memory first: a failure here writes nothing.
    csv_text = prediction_csv(pred)
    fig = prediction_figure(
        pred, f"{scn.name}: target docking port ({scn.attitude_frame} attitude model)"
    )
    png = io.BytesIO()
    fig.savefig(png, format="png", dpi=120)

    paths = [
        atomic_savez(
            out / "target_prediction.npz", t=pred.t, quaternion=pred.quaternion,
            rate_body=pred.rate_body, port_lvlh=pred.port_lvlh,
            port_velocity_lvlh=pred.port_velocity_lvlh,
        ),
        atomic_write_text(out / "target_prediction.csv", csv_text),
        atomic_write_bytes(out / "target_prediction.png", png.getvalue()),
    ]
    for path in paths:
        print(f"wrote {path}")
    return EXIT_OK


# --------------------------------------------------------------------------------------
# plan


def _plan_arguments(parser: argparse.ArgumentParser) -> None:
    add_scenario_argument(parser)
    parser.add_argument("--N", type=int, default=None, dest="n_intervals",
                        help="control intervals (default: the scenario's n_intervals)")
    parser.add_argument("--solver", choices=("clarabel", "osqp"), default="clarabel",
                        help="convex solver (default: clarabel)")
    parser.add_argument("--tf", type=_positive_seconds, default=None,
                        help="fixed final time, s (default: the scenario's tf_s, else a "
                             "global search over [tf_min_s, tf_max_s])")
    parser.add_argument("--compare", type=str, default="50,210,420",
                        help="dof 6: comma-separated grid sizes for the Fig. 4 comparison at "
                             "the found tf ('' to skip; default 50,210,420); ignored for dof 3")
    parser.add_argument("--cost", choices=RENDEZVOUS_COST_CHOICES, default=None,
                        help="dof 3 only: rendezvous cost (default: the scenario's); without "
                             "--tf or the scenario's tf_s, time_fuel searches tf and the "
                             "others use the paper's tf of the case")
    parser.add_argument("--out", type=Path, default=None,
                        help="output directory (default: reports/<scenario name>/plan)")


def _output_dir(scn: Scenario, given: Path | None, leaf: str) -> Path:
    if given is not None:
        return given
    if scn.name in ("", ".", "..") or Path(scn.name).name != scn.name:
        raise CommandError(f"scenario name {scn.name!r} is not a directory name; give --out DIR")
    return Path("reports") / scn.name / leaf if leaf else Path("reports") / scn.name


@command("plan", help="optimal open-loop plan: docking (dof 6) or rendezvous (dof 3)",
         arguments=_plan_arguments)
def plan(args: argparse.Namespace) -> int:
    """Plan the docking (dof 6, successive convexification) or the rendezvous (dof 3, one
    convex program), verify it by re-simulation and write the results.

    dof 6 writes summary.json, trajectory.npz, scenario.toml, the paper-style figures
    (fig1..fig4, cost_vs_tf; PNG) and report.pdf; dof 3 writes summary.json, trajectory.npz,
    scenario.toml and report.pdf (with the second seed's Table 2 and the fuel optimum).
    """
    from mpc_docking.plan_job import execute_plan, write_plan_outputs

    scn = load_scenario(args.scenario)
    if args.n_intervals is not None and args.n_intervals < 2:
        raise CommandError(f"--N must be at least 2, not {args.n_intervals}")
    if scn.dof == 3:
        return _plan_rendezvous(args, scn)
    if args.cost is not None:
        raise CommandError(f"--cost applies to dof-3 rendezvous scenarios; {scn.name!r} has "
                           f"dof {scn.dof}")
    try:
        compare = tuple(int(c) for c in args.compare.split(",") if c.strip())
    except ValueError:
        raise CommandError(f"--compare must list integers, not {args.compare!r}") from None
    out = _output_dir(scn, args.out, "plan")
    outcome = execute_plan(scn, n_intervals=args.n_intervals, solver=args.solver, tf=args.tf,
                           compare=compare)
    s = outcome.summary
    print(f"{s.scenario}: {s.status}, verified={s.verified}, N={s.N}, {s.solver}, "
          f"{s.iterations} SCP iterations")
    print(f"  tf = {s.tf_s:.2f} s{' (searched)' if s.tf_free else ''}, cost = {s.cost:.6g} "
          f"(thrust {s.cost_thrust:.6g}, torque {s.cost_torque:.6g}), dv = {s.delta_v_mps:.4g} m/s")
    print(f"  docking errors {s.docking_position_error_m:.2e} m, "
          f"{s.docking_velocity_error_mps:.2e} m/s; min separation {s.min_separation_m:.6f} m")
    print(f"  solve {s.solve_time_s:.3f} s (build included), re-solve {s.resolve_time_s:.3f} s")
    from mpc_docking.report import write_plan_report

    for path in write_plan_outputs(outcome, out):
        print(f"wrote {path}")
    print(f"wrote {write_plan_report(out)}")
    return EXIT_OK if s.status == "converged" and s.verified else EXIT_FAILURE


def _rendezvous_cost(args: argparse.Namespace, scn: Scenario) -> str:
    cost: str = args.cost or scn.maneuver.cost
    if args.solver == "osqp" and cost == "fuel":
        raise CommandError("cost 'fuel' (sum ||u||_2 dt) is a second-order-cone program and "
                           "OSQP solves QPs only: use --solver clarabel, or --cost fuel_l1")
    return cost


def _plan_rendezvous(args: argparse.Namespace, scn: Scenario) -> int:
    """The dof-3 branch of ``plan`` (:mod:`mpc_docking.rendezvous_job`)."""
    from mpc_docking.rendezvous_job import execute_rendezvous_plan, write_rendezvous_plan_outputs

    cost = _rendezvous_cost(args, scn)
    out = _output_dir(scn, args.out, "plan")
    outcome = execute_rendezvous_plan(scn, cost=cost, solver=args.solver, tf=args.tf,
                                      n_intervals=args.n_intervals)
    s = outcome.summary
    print(f"{s.scenario}: {s.status}, verified={s.verified}, cost {s.cost}, N={s.N}, "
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
    for path in write_rendezvous_plan_outputs(outcome, out):
        print(f"wrote {path}")
    return EXIT_OK if s.verified else EXIT_FAILURE


# --------------------------------------------------------------------------------------
# run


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
    parser.add_argument("--solver", choices=("clarabel", "osqp"), default="clarabel",
                        help="convex solver (default: clarabel)")
    parser.add_argument("--mode", choices=("point", "synchronized"), default="point",
                        help="docking conditions (default: point, as in the paper)")
    parser.add_argument("--tf", type=_positive_seconds, default=None,
                        help="scheduled docking time (dof 6) or fixed final time (dof 3), s "
                             "(default: the scenario's tf_s, else dof 6: tf_max_s, dof 3: "
                             "the paper's tf of the case, else tf_max_s)")
    parser.add_argument("--noise", action="store_true",
                        help="navigation noise from the scenario's [navigation] section")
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
    parser.add_argument("--out", type=Path, default=None,
                        help="output directory (default: reports/<scenario name>)")


@command("run", help="closed-loop MPC (docking or rendezvous) against the nonlinear truth "
         "plant", arguments=_run_arguments)
def run(args: argparse.Namespace) -> int:
    """Fly the docking (dof 6) or the rendezvous (dof 3) in closed loop (MPC + truth plant)
    and write the results.

    Writes summary.json, log.npz (one row per control step), scenario.toml and report.pdf
    to the output directory.  Exit status 0 when docked (dof 6) or captured at the final
    time (dof 3), 1 otherwise.
    """
    from mpc_docking.docking import CorridorSettings
    from mpc_docking.run_job import execute_run, write_run_outputs

    scn = load_scenario(args.scenario)
    if scn.dof == 3:
        if args.corridor is not None:
            raise CommandError(f"--corridor needs a docking port (dof 6); {scn.name!r} is a "
                               "dof-3 rendezvous")
        return _run_rendezvous(args, scn)
    if args.cost is not None:
        raise CommandError(f"--cost applies to dof-3 rendezvous scenarios; {scn.name!r} has "
                           f"dof {scn.dof}")
    out = _output_dir(scn, args.out, "")
    result = execute_run(scn, solver=args.solver, mode=args.mode, tf=args.tf,
                         navigation_noise=args.noise,
                         record_subproblems=args.record_subproblems,
                         corridor=None if args.corridor is None else CorridorSettings(
                             *args.corridor))
    s = result.summary
    print(f"{s.scenario}: {s.status}{' (' + s.reason + ')' if s.reason else ''}, {s.solver}, "
          f"mode {s.mode}, noise {'on' if s.navigation_noise else 'off'}")
    print(f"  capture at {s.t_capture_s} s (scheduled {s.t_dock_s:.1f} s); docking errors "
          f"{s.docking_position_error_m:.2e} m, {s.docking_velocity_error_mps:.2e} m/s")
    print(f"  min separation {s.min_separation_m:.6f} m (keep-out {s.keepout_m:g} m); "
          f"dv {s.delta_v_mps:.4g} m/s; cost {s.cost:.6g}")
    print(f"  step time median {s.step_time_median_ms:.1f} ms, p95 {s.step_time_p95_ms:.1f} ms "
          f"(control period {s.control_period_s * 1e3:.0f} ms); {s.steps} steps, "
          f"{s.fallbacks} fallbacks, wall {s.wall_time_s:.2f} s")
    for path in write_run_outputs(result, scn, out):
        print(f"wrote {path}")
    return EXIT_OK if s.status == "docked" else EXIT_FAILURE


def _run_rendezvous(args: argparse.Namespace, scn: Scenario) -> int:
    """The dof-3 branch of ``run`` (:mod:`mpc_docking.rendezvous_job`)."""
    from mpc_docking.rendezvous_job import execute_rendezvous_run, write_rendezvous_run_outputs

    if args.mode != "point":
        raise CommandError(f"--mode {args.mode} needs docking ports (dof 6); {scn.name!r} is a "
                           "dof-3 rendezvous")
    cost = _rendezvous_cost(args, scn)
    out = _output_dir(scn, args.out, "")
    outcome = execute_rendezvous_run(scn, cost=cost, solver=args.solver, tf=args.tf,
                                     navigation_noise=args.noise)
    s = outcome.result.summary
    print(f"{s.scenario}: {s.status}{' (' + s.reason + ')' if s.reason else ''}, cost {s.cost}, "
          f"{s.solver}, noise {'on' if s.navigation_noise else 'off'}")
    print(f"  tf = {s.tf_s:g} s ({outcome.tf_source}); final errors "
          f"{s.final_position_error_m:.2e} m, {s.final_velocity_error_mps:.2e} m/s")
    print(f"  delta-v {s.delta_v_mps:.5f} m/s, open loop {outcome.open_loop.delta_v_mps:.5f} m/s "
          f"(ratio {outcome.delta_v_ratio:.4f})")
    print(f"  step time median {s.step_time_median_ms:.1f} ms, p95 {s.step_time_p95_ms:.1f} ms "
          f"(Ts {s.control_period_s:g} s); {s.steps} steps, {s.fallbacks} fallbacks, wall "
          f"{s.wall_time_s:.2f} s")
    for path in write_rendezvous_run_outputs(outcome, out):
        print(f"wrote {path}")
    return EXIT_OK if s.status == "captured" else EXIT_FAILURE


# --------------------------------------------------------------------------------------
# solver study


def _compare_arguments(parser: argparse.ArgumentParser) -> None:
    add_scenario_argument(parser)
    parser.add_argument("--solvers", type=str, default="osqp,clarabel",
                        help="comma-separated: osqp, clarabel and any solver cvxpy has "
                             "installed (piqp, daqp, scs, ecos, highs; absent ones skipped)")
    parser.add_argument("--modes", type=str, default="point",
                        help="comma-separated corpora: point, synchronized, corridor")
    parser.add_argument("--stride", type=int, default=1,
                        help="re-solve every STRIDE-th recorded subproblem")
    parser.add_argument("--no-closed-loop", action="store_true",
                        help="skip the closed-loop runs per solver")
    parser.add_argument("--out", type=Path, default=None,
                        help="output directory (default: reports/<scenario name>/solvers)")


@command("compare-solvers", help="re-solve recorded subproblems with every solver against a "
         "high-accuracy reference; closed loop per solver", arguments=_compare_arguments)
def compare_solvers_command(args: argparse.Namespace) -> int:
    """Compare solvers on the scenario's recorded closed-loop subproblems
    (:mod:`mpc_docking.solver_study`); writes comparison.json, comparison.csv and
    comparison.pdf."""
    from mpc_docking.solver_study import MODES, compare_solvers, write_outputs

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
    solvers = [s.strip() for s in args.solvers.split(",") if s.strip()]
    if not solvers:
        raise CommandError("--solvers is empty")
    out = _output_dir(scn, args.out, "solvers")
    result = compare_solvers(scn, solvers, modes=modes,
                             stride=args.stride, loop=not args.no_closed_loop)
    if result.skipped:
        print(f"skipped (not installed): {', '.join(result.skipped)}")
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


# --------------------------------------------------------------------------------------
# report and bench


def _report_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("directory", type=Path, metavar="DIR",
                        help="a result directory written by plan or run")


@command("report", help="re-render the PDF report of a plan or run directory",
         arguments=_report_arguments)
def report(args: argparse.Namespace) -> int:
    """Rebuild DIR/report.pdf from the saved results, without re-running anything."""
    from mpc_docking.report import write_report

    if not Path(args.directory).is_dir():
        raise CommandError(f"{args.directory}: not a directory")
    print(f"wrote {write_report(Path(args.directory))}")
    return EXIT_OK


def _bench_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("what", choices=("plan", "run", "rendezvous"),
                        help="plan: planner vs the paper and IPOPT; run: closed loop per "
                             "solver; rendezvous: the 3-DOF cases")
    parser.add_argument("--runs", type=int, default=3, help="repetitions for medians (plan)")
    parser.add_argument("--N", type=str, default="50,210,420", dest="grids",
                        help="grid sizes for 'plan' (default 50,210,420)")
    parser.add_argument("--solver", type=str, default=None,
                        help="solver(s): clarabel, osqp or both comma-separated")
    parser.add_argument("--no-ipopt", action="store_true", help="skip the IPOPT comparison")


@command("bench", help="benchmarks: medians and ratios (plan, run, rendezvous)",
         arguments=_bench_arguments)
def bench(args: argparse.Namespace) -> int:
    """Print benchmark tables (see :mod:`mpc_docking.bench`)."""
    from mpc_docking import bench as b

    solvers: list[SolverName] = []
    for sv in (x.strip() for x in (args.solver or "").split(",") if x.strip()):
        if sv not in SOLVERS:
            raise CommandError(f"--solver must be clarabel or osqp, not {sv!r}")
        solvers.append(cast(SolverName, sv))
    if args.runs < 1:
        raise CommandError(f"--runs must be at least 1, not {args.runs}")
    if args.what == "plan":
        try:
            grids = tuple(int(g) for g in args.grids.split(",") if g.strip())
        except ValueError:
            raise CommandError(f"--N must list integers, not {args.grids!r}") from None
        print(b.bench_plan(grids=grids, runs=args.runs, solver=solvers[0] if solvers
                           else "clarabel", ipopt=not args.no_ipopt))
    elif args.what == "run":
        print(b.bench_run(solvers=solvers or SOLVERS))
    else:
        print(b.bench_rendezvous())
    return EXIT_OK


# --------------------------------------------------------------------------------------
# entry point


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every registered subcommand."""
    parser = argparse.ArgumentParser(
        prog="mpc-docking",
        description="Guidance and receding-horizon control for docking with a tumbling target.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for cmd in COMMANDS.values():
        p = sub.add_parser(cmd.name, help=cmd.help, description=cmd.run.__doc__)
        cmd.add_arguments(p)
        p.set_defaults(run=cmd.run)
    return parser


def _error(message: str) -> None:
    print("error: " + " ".join(message.splitlines()), file=sys.stderr)


def main(argv: list[str] | None = None) -> int:
    """Run the ``mpc-docking`` command line; returns the exit status (see the module doc)."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # --help (0) or a usage error argparse has already printed (2)
        return exc.code if isinstance(exc.code, int) else EXIT_USAGE
    run: Runner = args.run
    try:
        return run(args)
    except (ScenarioError, CommandError) as exc:
        _error(str(exc))
        return EXIT_USAGE
    except MpcDockingError as exc:
        _error(str(exc))
        return EXIT_FAILURE
    except OSError as exc:
        where = f"{exc.filename}: " if exc.filename else ""
        _error(f"{where}{exc.strerror or exc}")
        return EXIT_FAILURE
    except KeyboardInterrupt:
        _error("interrupted")
        return 130
