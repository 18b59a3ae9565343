"""The run report: a PDF of one closed-loop MPC docking (``mpc-docking run``).

:func:`run_report` renders the report of a run still in memory (``summary.json`` content,
the per-step log, the scenario) and only renders: the run job calls it before writing
anything.  :func:`write_run_report` re-renders it from a run directory (``summary.json``,
``log.npz``, ``scenario.toml``) without re-running anything.

Pages: page 1 key results (status and reason, each capture criterion against its
tolerance, keep-out margin, delta-v, J against the plan's, t_capture, compute, fallbacks;
facts; contents); 1 outcome and sequence of events (what J is made of, start-up transients,
keep-out contact arcs, corridor, re-schedules, fallbacks, capture); 2 delta-v budget and
constraint margins; 3 planned and flown (when a reference plan is given); 4.1 docking-point
errors; 4.2 applied thrust and torque; 4.3 trajectory; 4.4 attitude; 5.1 constraint margins;
5.2 slacks; 5.3 timing; 6 navigation (with the filter: estimate minus truth and the
3-sigma envelope); appendix A.1 scenario parameters, A.2 run options, command-line
options and solver settings, A.3 all checks.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from mpc_docking.guidance.verify import Resimulation
from mpc_docking.opt.solvers import SolverSettings, default_settings
from mpc_docking.report.builder import ReportBuilder
from mpc_docking.report.figures import STYLE_NOTE, margin_linthresh
from mpc_docking.report.outcome import slack_parts
from mpc_docking.report.parameters import (
    PARAMETER_COLUMNS,
    dataclass_rows,
    format_value,
    settings_rows,
)
from mpc_docking.report.plan import max_misalignment_deg
from mpc_docking.report.plan_figures import figure_trajectory_3d
from mpc_docking.report.records import RunRecord, load_run_record, run_record
from mpc_docking.report.run_figures import (
    bound_off_scale,
    figure_planned_vs_flown,
    figure_run_attitude,
    figure_run_controls,
    figure_run_docking_errors,
    figure_run_margins,
    figure_run_slacks,
    figure_run_timing,
    step_edges,
)
from mpc_docking.report.run_tables import (
    budget_rows,
    cost_explanation,
    event_rows,
    run_events,
    run_key_results,
)
from mpc_docking.report.scaffold import (
    Provenance,
    checks_page,
    cli_override_rows,
    cli_override_text,
    display_path,
    provenance_or_default,
    report_scaffold,
    scenario_page,
)
from mpc_docking.report.style import STYLE
from mpc_docking.report.tables import Cell, Column, Group, RowLike, check_cell
from mpc_docking.report.views import add_geometry_views
from mpc_docking.scenario import Scenario
from mpc_docking.sim.flight.options import COLLISION_TOLERANCE_M
from mpc_docking.sim.flight.records import success_status
from mpc_docking.sim.plant import initial_truth_state
from mpc_docking.util.io import atomic_write_bytes

__all__ = [
    "build_run_report",
    "logged_trajectory",
    "outcome_rows",
    "run_report",
    "write_run_report",
]


# --------------------------------------------------------------------------------------
# tables


_INFO = Cell("info", STYLE.muted)


def outcome_rows(rec: RunRecord) -> tuple[list[RowLike], bool]:
    """Rows of the outcome table (checks, then informational rows) and whether all pass."""
    s, cap, sc = rec.summary, rec.scenario.capture, rec.scenario
    v_max, m_max = sc.servicer.max_thrust_N, sc.servicer.max_torque_Nm or 0.0
    sep_limit = s.keepout_m - COLLISION_TOLERANCE_M
    end = f" at t = {s.t_capture_s:g} s" if s.t_capture_s is not None else " at the end"
    checks: list[tuple[str, str, str, bool]] = [
        ("Outcome of the run", s.status + (f" ({s.reason})" if s.reason else ""),
         " or ".join(dict.fromkeys([success_status(s.mode), "docked"])),
         s.status in (success_status(s.mode), "docked")),
        ("Docking-point position error" + end, f"{s.docking_position_error_m:.3g} m",
         f"≤ position_tol_m = {cap.position_tol_m:g} m",
         s.docking_position_error_m <= cap.position_tol_m),
        ("Docking-point relative velocity" + end, f"{s.docking_velocity_error_mps:.3g} m/s",
         f"≤ velocity_tol_mps = {cap.velocity_tol_mps:g} m/s",
         s.docking_velocity_error_mps <= cap.velocity_tol_mps),
        ("Minimum separation |rho| (truth, dense output of every step)",
         f"{s.min_separation_m:.6f} m (margin {s.min_separation_m - s.keepout_m:+.2e} m)",
         f"≥ r_S + r_T - {COLLISION_TOLERANCE_M:g} m = {sep_limit:.8g} m",
         s.min_separation_m >= sep_limit),
        ("Maximum applied body-axis thrust, max ||f_body||_inf", f"{s.max_body_thrust_N:.4g} N",
         f"≤ v_max = {v_max:g} N", s.max_body_thrust_N <= v_max),
        ("Maximum applied torque, max ||m||_inf", f"{s.max_torque_Nm:.4g} N m",
         f"≤ m_max = {m_max:g} N m", s.max_torque_Nm <= m_max),
    ]
    synchronized = s.mode == "synchronized"
    attitude = [
        ("Port misalignment" + end, f"{s.attitude_error_deg:.3g} deg",
         f"≤ attitude_tol_deg = {cap.attitude_tol_deg:g} deg",
         s.attitude_error_deg <= cap.attitude_tol_deg),
        ("Angular-velocity mismatch" + end, f"{s.rate_error_degps:.3g} deg/s",
         f"≤ rate_tol_degps = {cap.rate_tol_degps:g} deg/s",
         s.rate_error_degps <= cap.rate_tol_degps),
    ]
    saved = s.capture if isinstance(s.capture, dict) else {}
    if "roll_deg" in saved:  # a run recorded before the roll criterion has none
        roll = saved["roll_deg"]
        attitude.append(("Port roll (clocking) from the mated one" + end,
                         f"{float(roll['value']):.3g} deg",
                         f"≤ roll_tol_deg = {float(roll['tolerance']):g} deg", bool(roll["met"])))
    if synchronized:
        checks += attitude
    for key, label, unit in (("axial_m", "Docking-point offset along the port axis", "m"),
                             ("lateral_m", "Docking-point offset across the port axis", "m"),
                             ("closing_mps", "Closing velocity along the port axis", "m/s"),
                             ("lateral_velocity_mps", "Velocity across the port axis", "m/s")):
        if key in saved:
            c = saved[key]
            checks.append((label + end, f"{float(c['value']):.3g} {unit}",
                           f"≤ {float(c['tolerance']):g} {unit}", bool(c["met"])))
    rows: list[RowLike] = [Group("Checks")]
    rows += [[q, v, r, check_cell(ok)] for q, v, r, ok in checks]
    Ts_ms = 1e3 * s.control_period_s
    step_max_ms = 1e3 * float(np.max(rec.column("step_time_s"))) if rec.steps else 0.0
    clipped = int(np.count_nonzero(rec.log["clipped"]))
    late = (f"{s.t_capture_s - s.t_dock_s:+.3g} s from the schedule"
            if s.t_capture_s is not None else "not captured")
    informational: list[tuple[str, str, str]] = [
        ("Capture time t_capture", "—" if s.t_capture_s is None else f"{s.t_capture_s:g} s",
         f"scheduled t_dock = {s.t_dock_s:g} s; {late}"),
        ("Control steps", str(s.steps), f"Ts = {s.control_period_s:g} s"),
        ("Fallbacks (previous plan's control applied)", str(s.fallbacks),
         f"of {s.steps} steps"),
        ("Steps with a clipped force or torque axis", str(clipped),
         f"of the {rec.steps} logged steps"),
        ("Convex-solve time per step, median / p95 / max",
         f"{s.solve_time_median_ms:.3g} / {s.solve_time_p95_ms:.3g} / "
         f"{s.solve_time_max_ms:.3g} ms", f"control period {Ts_ms:g} ms"),
        ("Controller step time, median / p95 / max",
         f"{s.step_time_median_ms:.3g} / {s.step_time_p95_ms:.3g} / {step_max_ms:.3g} ms",
         f"control period {Ts_ms:g} ms; budget {1e3 * sc.mpc.time_budget_s:g} ms; max from "
         "log.npz"),
        ("Wall time of the whole run (simulation included)", f"{s.wall_time_s:.3g} s",
         f"simulated {s.steps * s.control_period_s:g} s"),
        ("Delta-v, sum ||f_body|| / M Ts", f"{s.delta_v_mps:.5g} m/s", ""),
        ("Cost J = mu_tf t + mu_v int||f||² dt + mu_m int||m||² dt", f"{s.cost:.6g}",
         f"mu_tf = {sc.maneuver.mu_tf:g}, mu_v = {sc.maneuver.mu_v:g}, "
         f"mu_m = {sc.maneuver.mu_m:g}"),
        ("Cost, thrust part int ||f||² dt", f"{s.cost_thrust:.6g} N² s", ""),
        ("Cost, torque part int ||m||² dt", f"{s.cost_torque:.6g} N² m² s", ""),
    ]
    if not synchronized:
        note = f"not required in '{s.mode}' mode"
        informational += [(q, v, f"{r}; {note}") for q, v, r, _ in attitude]
    informational.append(("Keep-out limit of the misalignment at docking",
                          f"{max_misalignment_deg(rec.model):.3g} deg",
                          "largest angle at which the points can meet outside the keep-out"))
    rows.append(Group("Figures of the run (informational)"))
    rows += [[q, v, r, _INFO] for q, v, r in informational]
    return rows, all(ok for *_, ok in checks)


def flown_navigation(rec: RunRecord) -> str:
    """The navigation mode the run flew (truth, noise, filter): summary.json's
    ``navigation.mode``, else (an older job) ``noise`` with ``navigation_noise``, else the
    scenario's ``[navigation] mode``."""
    saved = (rec.summary.navigation or {}).get("mode")
    if isinstance(saved, str) and saved:
        return saved
    return "noise" if rec.summary.navigation_noise else rec.scenario.navigation.mode


def flown_fields(rec: RunRecord) -> dict[str, tuple[str, str]]:
    """A.1's fields the run flew with another value than the scenario file's: the
    navigation mode of ``--noise`` / ``--navigation``."""
    mode = flown_navigation(rec)
    if mode == rec.scenario.navigation.mode:
        return {}
    return {"navigation.mode": (mode, "the run's navigation, set on the command line (A.2)")}


def _settings_rows(rec: RunRecord) -> tuple[list[RowLike], str]:
    s, name = rec.summary, rec.solver_name
    rows: list[RowLike] = [*cli_override_rows(rec.extra, rec.scenario, t_dock_s=s.t_dock_s),
        Group("run options"),
        ["solver", s.solver, "—", "Convex solver of the MPC subproblems."],
        ["mode", s.mode, "—", "Docking conditions: 'point' (docking points meet) or "
                              "'synchronized' (ports aligned, rates matched)."],
        ["navigation_noise", format_value(s.navigation_noise), "—",
         "Navigation with the scenario's [navigation] noise (else perfect)."],
        ["navigation", flown_navigation(rec), "—",
         "The navigation the run flew: truth, noise (truth plus the scenario's "
         "[navigation] noise) or filter."],
        ["t_dock_s", format_value(s.t_dock_s), "s", "Scheduled docking time."],
        ["control_period_s", format_value(s.control_period_s), "s", "Control period Ts."],
        Group("receding horizon (the scenario's [mpc])"),
        *dataclass_rows(rec.scenario.mpc, "mpc")]
    controller = rec.extra.get("controller_settings")
    if isinstance(controller, Mapping) and controller:
        rows += [Group("controller (as saved)"), *settings_rows(controller, None, "controller")]
    rows.append(Group(f"convex solver ({name})"))
    saved = rec.extra.get("solver_settings")
    if isinstance(saved, Mapping) and saved:
        rows += settings_rows(saved, SolverSettings, "solver")
        intro = ("The options of the run, the receding-horizon settings of the scenario and "
                 "the convex-solver settings the run used, as saved in summary.json.")
    else:
        rows += dataclass_rows(default_settings(name), "solver")
        intro = ("The options of the run. summary.json has no solver_settings: shown are "
                 "this package version's defaults for the solver, which the run may not "
                 "have used.")
    return rows, intro


def _reference_fact(rec: RunRecord) -> str:
    """Page 1's "Reference plan": which plan J is held against, and how to give one."""
    how = ("an open-loop plan of the same scenario and tf gives J/J_plan and the "
           "planned-vs-flown overlay (python -m mpc_docking.jobs.regenerate --run DIR "
           "--plan PLAN_DIR)")
    ref = rec.reference
    if ref is None:
        return f"none given: {how}"
    if ref.kind == "initial":
        return f"no open-loop plan given: J is held against {ref.source}; {how}"
    return ref.source


def _facts(rec: RunRecord, provenance: Provenance | None) -> list[tuple[str, str]]:
    """The short fact table of page 1 (no result directory: it may be a temporary one)."""
    s, sc = rec.summary, rec.scenario
    mode = flown_navigation(rec)
    nav = {"truth": "perfect", "noise": f"noisy (seed {sc.navigation.seed})"}.get(
        mode, f"{mode} (seed {sc.navigation.seed})")
    facts = [
        ("Scenario", f"{s.scenario}: {sc.description or '—'} ("
                     f"{display_path(rec.extra.get('scenario_file') or sc.source or '—')})"),
        ("Run", f"mode '{s.mode}', solver {s.solver}, navigation {nav}, Ts = "
                f"{s.control_period_s:g} s, {sc.mpc.scp_iterations} SCP iterations per step, "
                f"scheduled docking at {s.t_dock_s:g} s"),
        ("Command line", cli_override_text(rec.extra, rec.scenario, t_dock_s=s.t_dock_s,
                                            verb="run")),
        ("Reference plan", _reference_fact(rec)),
        ("Run computed", f"{rec.date} by mpc_docking {rec.extra.get('package_version', '?')} "
                         f"(git {rec.extra.get('git_commit', '?')})"),
    ]
    p = provenance_or_default(provenance)
    facts.append(("Report rendered by", f"mpc_docking {p.package_version} (git {p.git_commit})"
                                        f", Python {p.python}"))
    return facts


# --------------------------------------------------------------------------------------
# figure pages


def logged_trajectory(rec: RunRecord) -> Resimulation:
    """The logged truth as a :class:`Resimulation`, the initial state prepended: times
    ``[0, t_k + Ts]`` (each row's truth is at the end of its control period), the state at
    t = 0 from the scenario (:func:`~mpc_docking.sim.plant.initial_truth_state`).  Drawn by
    the report's trajectory page and by the replay (:mod:`mpc_docking.replay`)."""
    s, sc = rec.summary, rec.scenario
    x0 = initial_truth_state(sc)
    rho0 = np.concatenate([sc.servicer.position_lvlh_m, sc.servicer.velocity_lvlh_mps])
    return Resimulation(
        t=np.concatenate([[0.0], rec.column("t") + s.control_period_s]),
        x=np.vstack([rho0, np.hstack([rec.column("rho"), rec.column("rho_dot")])]),
        xa_servicer=np.vstack([x0.x_att_servicer, rec.column("xa_servicer")]),
        xa_target=np.vstack([x0.x_att_target, rec.column("xa_target")]),
        docking_position_error_m=s.docking_position_error_m,
        docking_velocity_error_mps=s.docking_velocity_error_mps,
        min_separation_m=s.min_separation_m, max_body_thrust_N=s.max_body_thrust_N,
        max_torque_Nm=s.max_torque_Nm)


def _docking_pages(b: ReportBuilder, rec: RunRecord) -> None:
    s, sc, cap = rec.summary, rec.scenario, rec.scenario.capture
    t = rec.column("t")
    t_state = t + s.control_period_s
    edges = step_edges(t, s.control_period_s)
    times = (f"Truth values at the end of each control period t + Ts (Ts = "
             f"{s.control_period_s:g} s); the blue dashed line is the scheduled docking time "
             f"{s.t_dock_s:g} s.")
    b.figure_page("4.1 Docking-point errors", figure_run_docking_errors(
        t_state, rec.column("docking_position_error"), rec.column("docking_velocity_error"),
        position_tol_m=cap.position_tol_m, velocity_tol_mps=cap.velocity_tol_mps,
        t_dock_s=s.t_dock_s),
        "Servicer-minus-target docking-point position e_p = rho + C R_S d_S - C R_T d_T (m) "
        "and its velocity seen in LVLH e_v (m/s), of the truth plant, in target LVLH axes; "
        "then their norms on logarithmic axes with the capture tolerances (dotted): the run "
        "docks when both are inside. " + times + " "
        + STYLE_NOTE.format(a="x", b="y", c="z"))
    b.figure_page("4.2 Applied thrust and torque in body axes", figure_run_controls(
        edges, rec.column("force_body"), rec.column("torque_body"),
        np.asarray(rec.log["clipped"], dtype=bool), max_thrust_N=sc.servicer.max_thrust_N,
        max_torque_Nm=sc.servicer.max_torque_Nm or 0.0, t_dock_s=s.t_dock_s),
        "Thrust force (top, N) and torque (bottom, N m) applied by the truth plant in "
        "servicer body axes after the per-axis hardware clipping, held over each control "
        "period. " + _bounds_text(rec) + " Red ticks on the zero line mark clipped steps. "
        + STYLE_NOTE.format(a="axis 1", b="2", c="3"))
    b.figure_page("4.3 Trajectory in LVLH", figure_trajectory_3d(
        rec.model, logged_trajectory(rec),
        title="Servicer trajectory, keep-out sphere and docking vectors at the end"),
        "The servicer's centre-of-mass path rho in target LVLH (black, truth at the end of "
        "every logged period, from the initial position), the keep-out sphere of radius r_S "
        f"+ r_T = {s.keepout_m:g} m (grey wireframe), the docking vectors at the end from "
        "the target's centre, d_T (red, solid), and from the servicer's, d_S (blue, "
        "dash-dotted; the close-up on the right), and short blue ticks along the path: the "
        "servicer's port direction at intermediate positions. The docking vectors use the "
        "mean-motion LVLH rotation (exact for a circular, J2-free orbit).")
    w_servicer = np.degrees(rec.column("xa_servicer")[:, :3])
    b.figure_page("4.4 Attitude: port alignment and rates", figure_run_attitude(
        t_state, rec.column("attitude_error_deg"), rec.column("rate_error_degps"), w_servicer,
        attitude_tol_deg=cap.attitude_tol_deg, rate_tol_degps=cap.rate_tol_degps,
        keepout_limit_deg=max_misalignment_deg(rec.model), t_dock_s=s.t_dock_s),
        "Top (logarithmic): misalignment of the docking ports, the angle between the "
        "servicer's port axis R_S d_S and the reversed target port axis -R_T d_T (0 deg when "
        "the ports face each other), with the capture tolerance (dotted) and the largest "
        "misalignment at which the docking points can meet outside the keep-out (red "
        "dashed). Middle (logarithmic): norm of the inertial angular-velocity difference "
        "R_S w_S - R_T w_T with its capture tolerance. "
        f"Both are required only in synchronized mode (this run: '{s.mode}'). Bottom: the "
        "servicer's body rates w.r.t. inertial space. " + times + " "
        + STYLE_NOTE.format(a="w1", b="w2", c="w3"))
    add_geometry_views(b, logged_trajectory(rec), rec.model, t_dock_s=s.t_dock_s,
                       t_contact_s=s.t_capture_s if s.t_capture_s is not None
                       else float(t_state[-1]), first=5, prefix="4",
                       source="the logged truth at the end of every control period",
                       position_tol_m=cap.position_tol_m, velocity_tol_mps=cap.velocity_tol_mps,
                       corridor_half_angle_deg=_corridor_half_angle(rec))


def _corridor_half_angle(rec: RunRecord) -> float | None:
    """The half-angle (deg) of the corridor the run's controller flew with, or None."""
    corridor = (rec.extra.get("controller_settings") or {}).get("corridor")
    return None if not corridor else float(corridor["half_angle_deg"])


def _bounds_text(rec: RunRecord) -> str:
    """Which control bounds the controls figure draws (red) and which are off scale (the
    axis zoomed on the data): a caption never promises a line that is not there."""
    sc = rec.scenario
    parts = []
    for name, values, bound, unit in (
            ("v_max", rec.column("force_body"), float(np.max(sc.servicer.max_thrust_N)), "N"),
            ("m_max", rec.column("torque_body"), sc.servicer.max_torque_Nm or 0.0, "N m")):
        if bound_off_scale(values, bound):
            peak = float(np.max(np.abs(values))) if values.size else 0.0
            parts.append(f"the bound ±{name} = ±{bound:g} {unit} is off scale (the axis is "
                         f"zoomed: peak {100.0 * peak / bound:.3g} % of it)")
        else:
            parts.append(f"the bound ±{name} = ±{bound:g} {unit} is drawn in red")
    text = "; ".join(parts)
    return text[:1].upper() + text[1:] + "."


def _controller_pages(b: ReportBuilder, rec: RunRecord) -> None:
    s, sc = rec.summary, rec.scenario
    t = rec.column("t")
    edges = step_edges(t, s.control_period_s)
    m_max = sc.servicer.max_torque_Nm or 1.0
    b.figure_page("5.1 Constraint margins", figure_run_margins(
        edges, rec.column("separation_margin_m"), rec.column("thrust_utilisation"),
        np.abs(rec.column("torque_body")) / m_max, collision_tol_m=COLLISION_TOLERANCE_M,
        t_dock_s=s.t_dock_s),
        "Top: keep-out margin |rho| - (r_S + r_T), the minimum over each control period "
        "from the truth plant's dense output (symmetric-log axis, linear within ±"
        f"{margin_linthresh(rec.column('separation_margin_m'), COLLISION_TOLERANCE_M):.2g} m;"
        " negative ticks are inside the sphere); the red line is the keep-out, the dotted "
        "line the keep-out rule (collision beyond it, the same for plans and runs). Middle: "
        "thrust utilisation |f_body,i| / v_max of the applied "
        "force per servicer body axis. Bottom: torque utilisation |m_i| / m_max. The red "
        "line at 1 is the bound. " + STYLE_NOTE.format(a="axis 1", b="2", c="3"))
    slack_fig, zero = figure_run_slacks(t, slack_parts(rec.column("terminal_slack"), sc.capture),
                                        rec.column("keepout_slack_m"), t_dock_s=s.t_dock_s)
    zero_text = (" Zero (to 1e-20, the solvers' round-off), so not drawn: " + ", ".join(zero) + "."
                 if zero else "")
    b.figure_page("5.2 Terminal and keep-out slacks", slack_fig,
        "Slacks of the last convex subproblem of each control step (at the step's start "
        "time; logarithmic axes, zeros not drawn). The terminal docking conditions are "
        "soft, with an exact penalty: the norms of the position (m) and velocity (m/s) "
        "parts of the terminal slack (synchronized: also the port axes, as the misalignment "
        "they leave, deg, and the rate difference, deg/s) show how far the step's plan "
        "misses the docking conditions, against the capture tolerances (dotted); the "
        "keep-out slack (m) is the largest relaxation of the linearized "
        "keep-out constraint over the horizon. Values near 1e-12 and below are solver "
        "round-off." + zero_text)
    fallback = np.asarray(rec.log["status"]).astype(str) == "fallback"
    b.figure_page("5.3 Timing, SCP iterations and fallbacks", figure_run_timing(
        t, rec.column("solve_time_s"), rec.column("step_time_s"), rec.column("scp_iterations"),
        fallback, rec.column("t_dock"), control_period_s=s.control_period_s,
        time_budget_s=sc.mpc.time_budget_s,
        cpu_time_s=rec.column("compute_time_s") if "compute_time_s" in rec.log else None),
        "Top: wall time of the convex solves of each control step (black) and of the whole "
        "controller call (grey), and the controller thread's CPU time of the step (blue), "
        "logarithmic axis, against the control period Ts (red; wall time) and the time "
        f"budget time_budget_s = {sc.mpc.time_budget_s:g} s (dotted; CPU time, past which "
        "the controller falls back). Second panel: SCP iterations per step; red crosses are "
        "fallbacks (the previous plan's control applied). "
        + ("Third panel: the docking time each step's plan aims at (it moves when docking is "
           "re-scheduled). " if np.ptp(rec.column("t_dock")) > 0 else
           f"The docking time of every step's plan was {s.t_dock_s:g} s (no re-schedule). ")
        + "Wall times are of the machine that ran the job.")


def run_variant(rec: RunRecord) -> str:
    """``point, clarabel, noise`` -- what tells the runs of one scenario apart."""
    s = rec.summary
    return ", ".join([s.mode, s.solver] + (["noise"] if s.navigation_noise else [])
                     + (["corridor"] if "corridor" in (rec.extra.get("controller_settings")
                                                       or {}) else []))


def _outcome_text(rec: RunRecord, events: list[Any]) -> str:
    """The paragraph above the events table: what J is made of, start-up transients."""
    text = cost_explanation(rec)
    startup = [e for e in events if e.kind == "terminal slack" and e.t_s <= rec.summary.
               control_period_s]
    if startup and startup[0].t_end_s is not None:
        e = startup[0]
        text += (f" Start-up transient: from {e.t_s:g} s to {e.t_end_s:g} s the "
                 f"{e.detail}; the terminal conditions are soft (exact penalty), so the "
                 "controller flew the least-violating plan until the docking conditions "
                 "became reachable (section 5.2).")
    elif not any(e.kind == "terminal slack" for e in events):
        text += (" Every plan met the docking conditions within the capture tolerances "
                 "(terminal slack below them throughout).")
    contact = [e for e in events if e.kind == "keep-out contact"]
    if contact:
        total = sum((e.t_end_s or e.t_s) - e.t_s for e in contact)
        text += (f" The servicer rode the keep-out sphere in {len(contact)} arc(s), "
                 f"{total:g} s in all.")
    return text


def _navigation_page(b: ReportBuilder, rec: RunRecord) -> None:
    """6: the filters' estimate minus truth inside their 3-sigma (mode ``filter``)."""
    from mpc_docking.report.nav_figures import figure_navigation_errors

    nav = rec.summary.navigation or {}
    t = rec.column("t")
    deg = 180.0 / np.pi
    panels = [
        ("rel. position [m]", rec.column("rho_err_est"), rec.column("rho_3sigma"),
         ("x", "y", "z")),
        ("target attitude [deg]", deg * rec.column("target_attitude_err_est"),
         deg * rec.column("target_attitude_3sigma"), ("1", "2", "3")),
        ("target rate [deg/s]", deg * rec.column("target_rate_err_est"),
         deg * rec.column("target_rate_3sigma"), ("w1", "w2", "w3")),
        ("log inertia ratio", rec.column("log_inertia_ratios_err_est"),
         rec.column("log_inertia_ratios_3sigma"), ("ln J2/J1", "ln J3/J1")),
    ]
    obs_value = nav.get("observation_s", 0.0)
    obs = float(obs_value) if isinstance(obs_value, (int, float)) else 0.0
    t0 = float(t[0]) if t.size else 0.0
    fractions = []
    for name in ("translation", "attitude"):
        block = nav.get(f"nees_{name}")
        if isinstance(block, dict) and block.get("fraction_inside") is not None:
            fractions.append(f"{name} {100 * float(block['fraction_inside']):.0f} % inside "
                             f"[{block['bounds'][0]:.3g}, {block['bounds'][1]:.3g}] "
                             f"({block['dof']} dof, mean {float(block['mean']):.3g}"
                             + (f", time-average test: {block['verdict']} at "
                                f"{100 * float(block['run_probability']):g} %"
                                if block.get("verdict") else "") + ")")
    b.figure_page("6 Navigation: estimate minus truth", figure_navigation_errors(
        t, panels, t_approach_s=t0 + obs if obs > 0 else None),
        "The filters' estimate minus the truth plant at each control step's start (black; "
        "components as the paper's line styles) and the filter's own +-3-sigma (grey): "
        "relative position (HCW Kalman filter, LVLH), the target's attitude (a small "
        "rotation in target body axes), body rates and log inertia ratios (the target "
        f"MEKF). The dotted line ends the observation hold ({obs:g} s). The axes show the "
        "steady state (the first samples' prior sigmas may leave the view). NEES per "
        "estimate against the chi-square 95 % bounds: " + ("; ".join(fractions) or "none")
        + ".")


def build_run_report(rec: RunRecord, provenance: Provenance | None = None) -> ReportBuilder:
    """All pages of the run report (figures built in the report style)."""
    s, sc = rec.summary, rec.scenario
    variant = run_variant(rec)
    with report_scaffold("run", s.scenario, variant, provenance, subject=sc.description,
                         keywords="docking, tumbling target, model predictive control") as b:
        status, reason, key_rows = run_key_results(rec)
        events = run_events(rec) if rec.steps else []
        notes = []
        if rec.steps and events and any(e.kind == "terminal slack" for e in events):
            first = next(e for e in events if e.kind == "terminal slack")
            notes.append(f"Start-up / infeasible plans: {first.t_s:g}-{first.t_end_s or 0:g}"
                         f" s, {first.detail} (section 1).")
        b.key_results_page(
            f"Closed-loop docking: {s.scenario}", key_rows, status=status, reason=reason,
            subtitle=("Receding-horizon (MPC) docking to a tumbling target by real-time "
                      "successive convexification (Michael et al. 2013), flown against the "
                      "nonlinear truth plant."),
            notes=notes, facts=_facts(rec, provenance))
        if rec.steps:
            b.table_page("1 Outcome and sequence of events", [
                Column("from [s]", 0.11, "right"), Column("to [s]", 0.11, "right"),
                Column("event", 0.18), Column("detail", 0.60)], event_rows(events),
                intro=_outcome_text(rec, events),
                note="Events from summary.json when the run job saved them, else derived "
                     "from the per-step log: keep-out contact = margin within the "
                     "controller's model margin and the collision tolerance; terminal slack "
                     "= a plan missing the docking conditions by more than the capture "
                     "tolerances.")
            b.table_page("2 Delta-v budget and constraint margins", [
                Column("quantity", 0.36), Column("value", 0.17), Column("when / share", 0.19),
                Column("against the limit", 0.28)], budget_rows(rec, events),
                intro="From the per-step log of the truth plant (applied, clipped controls).")
            if rec.reference is not None and rec.reference.x_lvlh is not None:
                _planned_page(b, rec)
            _docking_pages(b, rec)
            _controller_pages(b, rec)
            if "nees_translation" in rec.log:
                _navigation_page(b, rec)
        else:
            b.text_page("1 Figures", ["The log has no control steps: the run ended before "
                                      f"its first step ({s.status}: {s.reason or '—'})."])
        scenario_page(b, sc, "Command-line options override some of them (A.2); a field "
                             "the run flew with another value says so.",
                      flown=flown_fields(rec))
        settings, intro = _settings_rows(rec)
        b.table_page("A.2 Run options and solver settings", PARAMETER_COLUMNS, settings,
                     intro=intro)
        rows, _passed = outcome_rows(rec)
        checks_page(b, "A.3 All checks", rows,
            intro="The run's figures from summary.json (truth plant, end of the run) against "
                  "the capture tolerances of its mode and the hardware bounds.",
            note=f"Collision tolerance {COLLISION_TOLERANCE_M:g} m (numerical slack of the "
                 "truth integration). Applied controls are clipped by the plant, so the "
                 "bounds hold by construction; the checks confirm it.")
    return b


def _planned_page(b: ReportBuilder, rec: RunRecord) -> None:
    ref = rec.reference
    assert ref is not None and ref.x_lvlh is not None and ref.t_s is not None
    s = rec.summary
    t_state = rec.column("t") + s.control_period_s
    b.figure_page("3 Planned and flown", figure_planned_vs_flown(
        t_state, rec.column("rho"), step_edges(rec.column("t"), s.control_period_s),
        rec.column("force_lvlh_cmd") if "force_lvlh_cmd" in rec.log else None,
        ref.t_s, ref.x_lvlh, ref.t_nodes_s, ref.force_lvlh_N),
        f"The open-loop plan ({ref.source}; grey) and the closed loop (black): relative "
        "position rho in LVLH (top), the distance between them (middle, logarithmic) and the "
        "force norm (bottom; the closed loop's commanded LVLH force, the plan's per "
        f"interval). Cost: closed loop J = {s.cost:.6g}, plan {ref.cost:.6g}, J/J_plan = "
        f"{s.cost / ref.cost:.4g}. " + STYLE_NOTE.format(a="x", b="y", c="z"))


def run_report(summary: Mapping[str, Any], log: Mapping[str, NDArray[Any]],
               scenario: Scenario, *, provenance: Provenance | None = None) -> bytes:
    """The PDF report of a run, as bytes (same inputs -> same bytes); writes nothing.

    Parameters
    ----------
    summary : mapping
        ``summary.json`` content: the :class:`~mpc_docking.sim.flight.records.RunSummary`
        fields, plus optionally ``created_utc`` (the report date) and ``solver_settings``.
    log : mapping of str to ndarray
        The per-step log of :func:`~mpc_docking.sim.flight.manager.run_closed_loop`, one row per
        control step (:data:`~mpc_docking.report.records.LOG_KEYS` at least).
    scenario : Scenario
        The scenario that was flown (dof 6).
    provenance : Provenance, optional
        Defaults to :func:`~mpc_docking.report.scaffold.collect_provenance`.
    """
    return build_run_report(run_record(summary, log, scenario), provenance).render()


def write_run_report(result_dir: Path, out: Path | None = None, *,
                     provenance: Provenance | None = None,
                     reference_plan: Path | None = None) -> Path:
    """Re-render the report of a run directory to ``out`` (default ``result_dir/report.pdf``).

    Nothing is re-run (:func:`load_run_record`); the file is written atomically, after the
    whole report is rendered, so on any error nothing is written.  ``reference_plan``: a
    plan directory of the same scenario and tf (J/J_plan, the planned-vs-flown page).
    """
    result_dir = Path(result_dir)
    pdf = build_run_report(load_run_record(result_dir, reference_plan), provenance).render()
    return atomic_write_bytes(out or result_dir / "report.pdf", pdf)
