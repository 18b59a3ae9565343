"""The ``mpc-docking`` command line.

Subcommands::

    mpc-docking validate FILE                          check a scenario, print a summary
    mpc-docking predict FILE [--out DIR] [--dt SECONDS] predict the target's docking port
    mpc-docking plan FILE [--N N] [--solver S] [--tf T] [--cost C] [--out DIR]  optimal plan
    mpc-docking run FILE [--solver S] [--mode M] [--noise] [--cost C] [--out DIR]  closed loop
    mpc-docking campaign FILE --runs N --out DIR [--seed S] [--workers K] [--grid ...]
    mpc-docking report DIR                             re-render a result's PDF report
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
Commands write their output with the atomic writers of :mod:`mpc_docking.io`, and only after
all of it has been computed, so a failure leaves no partial output.
"""

from __future__ import annotations

import argparse
import io
import json
import logging
import math
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal, NoReturn, cast

import numpy as np

from mpc_docking import __version__
from mpc_docking.errors import MpcDockingError, ScenarioError
from mpc_docking.io import OutputPathError, ResultKind, check_output_dir
from mpc_docking.opt.solvers import (
    MPC_SOLVER,
    POINT_PLAN_SOLVER,
    SOLVERS,
    SolverName,
    SolverUnavailableError,
    installed_solvers,
    mpc_solver,
    plan_solver,
    require_solver,
    solver_help,
)
from mpc_docking.progress import ProgressEvent, progress_display
from mpc_docking.scenario import Scenario, load_scenario, max_n_intervals, n_intervals_problem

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


USAGE_ERRORS: tuple[type[BaseException], ...] = (ScenarioError, CommandError, OutputPathError,
                                                 SolverUnavailableError)
"""Errors of the user's input: one line, exit status 2 (with :class:`ResultDirError` of the
report package, added where it is imported)."""


class Parser(argparse.ArgumentParser):
    """An argument parser whose usage errors are one line on stderr (exit status 2)."""

    def error(self, message: str) -> NoReturn:
        _error(f"{self.prog}: {message} (see `{self.prog} --help`)")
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
        f"N = {m.n_intervals} (dt = "
        + (f"{m.tf_s / m.n_intervals:.6g} s at tf" if m.tf_s is not None
           else f"{m.tf_max_s / m.n_intervals:.6g} s at tf_max") + ")"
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
    out = _output_dir(scn, args.out, "prediction")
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
                        help="control intervals, at least 2 and at most the memory limit "
                             "(default: the scenario's n_intervals, 210 for the seed "
                             "scenarios)")
    add_solver_argument(parser, None, f"{POINT_PLAN_SOLVER} for a dof-6 point plan, else "
                                      "clarabel")
    parser.add_argument("--tf", type=_positive_seconds, default=None,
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


def _output_dir(scn: Scenario, given: Path | None, leaf: str,
                kind: ResultKind | None = None) -> Path:
    """The output directory (``--out``, else ``reports/<scenario name>[/leaf]``), checked to
    be usable, and with ``kind`` to hold no other kind of result
    (:func:`~mpc_docking.io.check_output_dir`), before any work."""
    if given is not None:
        return check_output_dir(given, kind)
    if scn.name in ("", ".", "..") or Path(scn.name).name != scn.name:
        raise CommandError(f"scenario name {scn.name!r} is not a directory name; give --out DIR")
    return check_output_dir(Path("reports") / scn.name / leaf if leaf else
                            Path("reports") / scn.name, kind)


def _check_grid(option: str, n: int) -> None:
    """A grid size option: at least 2, at most :func:`~mpc_docking.scenario.max_n_intervals`."""
    if n < 2:
        raise CommandError(f"{option} must be at least 2, not {n}")
    problem = n_intervals_problem(n)
    if problem is not None:
        raise CommandError(f"{option} {n}: {problem}")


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
    if args.solver is None:
        args.solver = plan_solver(args.mode, scn.dof)
        require_solver(args.solver)
    if args.n_intervals is not None:
        _check_grid("--N", args.n_intervals)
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
        _check_grid("--compare", n)
    out = _output_dir(scn, args.out, "plan", "plan")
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


def _rendezvous_cost(args: argparse.Namespace, scn: Scenario) -> str:
    cost: str = args.cost or scn.maneuver.cost
    if cost == "fuel":
        from mpc_docking.opt.backends import solves_socp

        if not solves_socp(args.solver):
            raise CommandError(f"cost 'fuel' (sum ||u||_2 dt) is a second-order-cone program "
                               f"and {args.solver} solves QPs only: use --solver clarabel, or "
                               "--cost fuel_l1")
    return cost


def _plan_rendezvous(args: argparse.Namespace, scn: Scenario) -> int:
    """The dof-3 branch of ``plan`` (:mod:`mpc_docking.rendezvous_job`)."""
    from mpc_docking.rendezvous_job import (
        execute_rendezvous_plan,
        infeasible_text,
        write_rendezvous_plan_outputs,
    )

    if args.mode == "synchronized":
        raise CommandError(f"--mode {args.mode} needs docking ports (dof 6); {scn.name!r} is a "
                           "dof-3 rendezvous")
    if args.ipopt:
        raise CommandError(f"--ipopt cross-checks a docking plan (dof 6) with the NLP; "
                           f"{scn.name!r} is a dof-3 rendezvous (its plan is a convex program, "
                           "solved to optimality)")
    cost = _rendezvous_cost(args, scn)
    out = _output_dir(scn, args.out, "plan", "rendezvous plan")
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
    add_solver_argument(parser, None, f"{MPC_SOLVER} for a dof-6 docking (its initial plan: "
                        "clarabel), clarabel with --corridor and for a dof-3 rendezvous")
    parser.add_argument("--mode", choices=("point", "synchronized"), default=None,
                        help="dof 6: docking conditions (default: synchronized, ports "
                             "aligned and rates matched; point: docking points only, as in "
                             "the paper, ends point_reached)")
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
    parser.add_argument("--plant", choices=("native", "basilisk"), default=None,
                        help="dof 6 only: truth plant (default: the scenario's [simulation] "
                             "plant, else native; basilisk needs mpc-docking[basilisk])")
    parser.add_argument("--out", type=Path, default=None,
                        help="output directory (default: reports/<scenario name>)")
    parser.add_argument("--N", default=None, dest="n_intervals", help=argparse.SUPPRESS)


def _with_plant(scn: Scenario, plant: str | None) -> Scenario:
    """``scn`` with ``--plant`` applied; Basilisk's availability checked up front."""
    from dataclasses import replace

    from mpc_docking.sim.interface import PlantKind

    if plant is not None:
        scn = replace(scn, simulation=replace(scn.simulation, plant=cast(PlantKind, plant)))
    if scn.simulation.plant == "basilisk":
        from mpc_docking.sim.basilisk_plant import basilisk_available

        if scn.dof != 6:
            raise CommandError(f"--plant basilisk flies dof-6 dockings; {scn.name!r} is a "
                               "dof-3 rendezvous (native plant only)")
        if not basilisk_available():
            raise CommandError("--plant basilisk needs Basilisk: pip install --no-deps "
                               "'bsk==2.12.1' && pip install pooch requests colorama tqdm "
                               "(README: Basilisk as the truth plant)")
    return scn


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
    from mpc_docking.controller import check_horizon
    from mpc_docking.docking import CorridorSettings
    from mpc_docking.run_job import execute_run, scheduled_docking_time, write_run_outputs
    from mpc_docking.sim.closed_loop import check_run_length, success_status

    scn = _with_plant(load_scenario(args.scenario), args.plant)
    if args.solver is None:
        args.solver = mpc_solver(scn.dof, corridor=args.corridor is not None)
        require_solver(args.solver)
    if args.noise and not scn.navigation.has_noise:
        raise CommandError(f"--noise: {scn.name!r} has no navigation noise (its [navigation] "
                           "sigmas are all 0 or absent): add them to fly with noise")
    if args.n_intervals is not None:
        raise CommandError(
            f"run has no --N: the closed loop takes one control step per [mpc] "
            f"control_period_s ({scn.mpc.control_period_s:g} s here) to the docking time "
            "(--tf), each on a fixed horizon grid; --N sets the grid of `mpc-docking plan`")
    if scn.dof == 3:
        if args.corridor is not None:
            raise CommandError(f"--corridor needs a docking port (dof 6); {scn.name!r} is a "
                               "dof-3 rendezvous")
        if args.record_subproblems:
            raise CommandError(f"--record-subproblems records the docking MPC's subproblems "
                               f"(dof 6); {scn.name!r} is a dof-3 rendezvous")
        return _run_rendezvous(args, scn)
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
    out = _output_dir(scn, args.out, "", "run")
    with progress_display(quiet=args.quiet) as progress:
        result = execute_run(scn, solver=args.solver, mode=mode, tf=args.tf,
                             navigation_noise=args.noise,
                             record_subproblems=args.record_subproblems,
                             corridor=None if args.corridor is None else CorridorSettings(
                                 *args.corridor), progress=progress)
    s = result.summary
    print(f"{s.scenario}: {s.status.upper()}{': ' + s.reason if s.reason else ''}")
    print(f"  {s.solver}, mode {s.mode}, noise {'on' if s.navigation_noise else 'off'}; "
          f"plant {s.plant}; {s.faults} faults, {len(s.events)} events")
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
        from mpc_docking.controller import mpc_solver_settings

        fb = mpc_solver_settings(s.solver).fallback  # type: ignore[arg-type]
        print(f"  {s.solver_fallback_solves} subproblem(s) that {s.solver} ended inaccurately "
              f"were solved again by the fallback solver {fb.name if fb else '?'}")
    t_outputs = time.perf_counter()
    with progress_display(quiet=args.quiet) as progress:
        progress(ProgressEvent("report", 0, 1, message="rendering report.pdf"))
        paths = write_run_outputs(result, scn, out, cli_overrides=args.cli_overrides)
    t_outputs = time.perf_counter() - t_outputs
    for path in paths:
        print(f"wrote {path}")
    report_s = _report_seconds(out)
    print(f"  timing: flight {s.wall_time_s:.2f} s, outputs {t_outputs:.2f} s (report "
          f"{report_s:.2f} s)" if report_s is not None else
          f"  timing: flight {s.wall_time_s:.2f} s, outputs {t_outputs:.2f} s")
    if not any(p.name == "report.pdf" for p in paths):
        _error("the report could not be rendered (summary.json: report_error)")
        return EXIT_FAILURE
    return EXIT_OK if s.status == success_status(s.mode) else EXIT_FAILURE


def _report_seconds(out: Path) -> float | None:
    """summary.json's ``timing.report_s`` (the report's render time), if readable."""
    try:
        timing = json.loads((out / "summary.json").read_text(encoding="utf-8"))["timing"]
        return float(timing["report_s"])
    except (OSError, ValueError, KeyError, TypeError):
        return None


def _run_rendezvous(args: argparse.Namespace, scn: Scenario) -> int:
    """The dof-3 branch of ``run`` (:mod:`mpc_docking.rendezvous_job`)."""
    from mpc_docking.rendezvous_job import (
        execute_rendezvous_run,
        infeasible_text,
        write_rendezvous_run_outputs,
    )

    if args.mode is not None:  # point mode too: a rendezvous ends at its final state
        raise CommandError(f"--mode {args.mode} chooses a docking's terminal condition and "
                           f"needs docking ports (dof 6); {scn.name!r} is a dof-3 rendezvous")
    cost = _rendezvous_cost(args, scn)
    out = _output_dir(scn, args.out, "", "rendezvous run")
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
    for path in write_rendezvous_run_outputs(outcome, out):
        print(f"wrote {path}")
    return EXIT_OK if s.status == "captured" else EXIT_FAILURE


# --------------------------------------------------------------------------------------
# campaign


def _budget(text: str) -> float:
    """``--time-budget``: positive seconds or ``inf``."""
    if text.strip().lower() == "inf":
        return math.inf
    return _positive_seconds(text)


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
                        help="envelope axis (rate deg/s, thrust N, range m); up to two")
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
    from mpc_docking.campaign.runner import CampaignSpec, finish_campaign, run_campaign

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
        from mpc_docking.nlp import CasadiUnavailableError

        try:
            require_nlp("--check-not-dockable")
        except CasadiUnavailableError as exc:
            raise CommandError(str(exc)) from None
    if args.seed < 0:
        raise CommandError(f"--seed must be non-negative, not {args.seed}")
    check_output_dir(args.out, "campaign")  # before any work, as run's and plan's --out
    from mpc_docking.controller import check_horizon
    from mpc_docking.run_job import scheduled_docking_time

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
    from mpc_docking.campaign.results import CampaignMismatch, ResultStore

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
    s = finish_campaign(spec, store, str(args.out), report=not args.no_report,
                        check_not_dockable=args.check_not_dockable)
    lo, hi = s["success_rate_ci95"]
    print(f"{scn.name}: {s['successes']}/{s['runs_finished']} {s['success_status']} "
          f"({100.0 * s['success_rate']:.1f} %, 95 % CI {100.0 * lo:.1f}-{100.0 * hi:.1f} %); "
          + ", ".join(f"{k} {v}" for k, v in s["status_counts"].items()))
    print(f"  solve-time p99 over all steps {s['solve_time_p99_all_steps_ms'] or math.nan:.1f} ms; "
          f"wrote "
          f"{args.out}/summary.json" + ("" if args.no_report else f", {args.out}/report.pdf"))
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
    from mpc_docking.campaign.runner import CampaignSpec, fly_draw, result_row, rows_equal
    from mpc_docking.run_job import write_run_outputs
    from mpc_docking.sim.closed_loop import success_status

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
    import json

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


# --------------------------------------------------------------------------------------
# solver study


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
    (:mod:`mpc_docking.solver_study`); writes comparison.json, comparison.csv,
    comparison.parquet and comparison.pdf."""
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
    if args.max_subproblems < 0:
        raise CommandError(f"--max-subproblems must be 0 (all) or positive, not "
                           f"{args.max_subproblems}")
    from mpc_docking.solver_study import check_solver_names, variants

    try:
        solvers = check_solver_names(args.solvers.split(","))
    except ValueError as exc:
        raise CommandError(f"--solvers: {exc}") from None
    if not variants(solvers)[0]:
        raise CommandError(f"--solvers: none of {', '.join(solvers)} is installed")
    out = _output_dir(scn, args.out, "solvers", "solver study")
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

    with progress_display(quiet=args.quiet) as progress:
        def stage(name: str) -> None:
            progress(ProgressEvent("report", 1 if name == "loaded" else 2, 2,
                                   message="rendering" if name == "loaded" else name))

        progress(ProgressEvent("report", 0, 2, message="loading"))
        path = write_report(Path(args.directory), progress=stage)
    print(f"wrote {path}")
    return EXIT_OK


def _bench_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("what", choices=("plan", "run", "rendezvous"),
                        help="plan: planner vs the paper and IPOPT; run: closed loop per "
                             "solver; rendezvous: the 3-DOF cases")
    parser.add_argument("--runs", type=int, default=3, help="repetitions for medians (plan)")
    parser.add_argument("--N", type=str, default="50,210,420", dest="grids",
                        help="grid sizes for 'plan' (default 50,210,420)")
    parser.add_argument("--solver", type=str, default=None,
                        help=f"solver(s), comma-separated, of {', '.join(SOLVERS)} (plan: "
                             f"default {POINT_PLAN_SOLVER}; run: default all installed)")
    parser.add_argument("--no-ipopt", action="store_true", help="skip the IPOPT comparison")


@command("bench", help="benchmarks: medians and ratios (plan, run, rendezvous)",
         arguments=_bench_arguments)
def bench(args: argparse.Namespace) -> int:
    """Print benchmark tables (see :mod:`mpc_docking.bench`)."""
    from mpc_docking import bench as b

    solvers: list[SolverName] = []
    for sv in (x.strip() for x in (args.solver or "").split(",") if x.strip()):
        try:
            solvers.append(require_solver(sv))
        except ValueError:
            raise CommandError(f"--solver must list some of {', '.join(SOLVERS)}, not "
                               f"{sv!r}") from None
    if args.runs < 1:
        raise CommandError(f"--runs must be at least 1, not {args.runs}")
    if args.what == "plan":
        try:
            grids = tuple(int(g) for g in args.grids.split(",") if g.strip())
        except ValueError:
            raise CommandError(f"--N must list integers, not {args.grids!r}") from None
        if not grids:
            raise CommandError("--N lists no grid size")
        for n in grids:
            _check_grid("--N", n)  # at least 2, within the machine's memory (as plan's)
        print(b.bench_plan(grids=grids, runs=args.runs, solvers=solvers or [POINT_PLAN_SOLVER],
                           ipopt=not args.no_ipopt))
    elif args.what == "run":
        print(b.bench_run(solvers=solvers or installed_solvers()))
    else:
        if solvers:
            raise CommandError("bench rendezvous has no --solver: it times the 3-DOF cases "
                               "with Clarabel (the paper's table) and their sweeps")
        print(b.bench_rendezvous())
    return EXIT_OK


def _crossval_arguments(parser: argparse.ArgumentParser) -> None:
    add_scenario_argument(parser)
    parser.add_argument("--mode", choices=("point", "synchronized"), default="point",
                        help="docking conditions of both closed loops (default: point)")
    add_solver_argument(parser, MPC_SOLVER, MPC_SOLVER)
    parser.add_argument("--tf", type=_positive_seconds, default=None,
                        help="scheduled docking time, s (default as for run)")


@command("crossval", help="cross-validate the native truth plant against Basilisk",
         arguments=_crossval_arguments)
def crossval(args: argparse.Namespace) -> int:
    """Fly the MPC in closed loop against the native and the Basilisk plant (wall times of
    both), then replay the native run's commands open loop in both plants and print the
    largest differences against their derived tolerances.  Exit status 0 when both runs
    succeed (``docked``; ``point_reached`` with ``--mode point``) and the plants agree
    within tolerance, 1 otherwise (the last line says which)."""
    from mpc_docking.run_job import scheduled_docking_time
    from mpc_docking.sim.closed_loop import success_status
    from mpc_docking.sim.crossval import crossval as run_crossval
    from mpc_docking.sim.crossval import format_crossval

    scn = load_scenario(args.scenario)
    if scn.dof != 6:
        raise CommandError(f"crossval flies dof-6 dockings; {scn.name!r} is a dof-3 "
                           "rendezvous")
    scn = _with_plant(scn, "basilisk")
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


# --------------------------------------------------------------------------------------
# entry point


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
    for cmd in COMMANDS.values():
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


def _error(message: str) -> None:
    print("error: " + " ".join(message.split()), file=sys.stderr)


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
        _error("interrupted")
        return 130
    except Exception as exc:
        if debug:
            raise
        _error(f"unexpected {type(exc).__name__}: {exc} -- this is a bug; re-run with --debug "
               "for the traceback")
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
    from mpc_docking.report import ResultDirError

    usage_errors: tuple[type[BaseException], ...] = (*USAGE_ERRORS, ResultDirError)
    try:
        check_solver_installed(args)
        return run(args)
    except usage_errors as exc:
        _error(str(exc))
        return EXIT_USAGE
    except MpcDockingError as exc:
        _error(str(exc))
        return EXIT_FAILURE
    except MemoryError:
        _error(f"out of memory (at most N = {max_n_intervals()} intervals fit this machine's "
               "memory for a plan)")
        return EXIT_FAILURE
    except OSError as exc:
        where = f"{exc.filename}: " if exc.filename else ""
        _error(f"{where}{exc.strerror or exc}")
        return EXIT_FAILURE
