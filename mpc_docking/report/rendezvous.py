"""Rendezvous reports (dof 3, Bevilacqua et al. 2008): the plan and the closed-loop run.

Both are rebuilt from a job's files and only draw (the quantities derived here are the
displayed ones: velocity-error norms, navigation errors):

* plan (``mpc-docking plan`` on a dof-3 scenario; ``summary.json`` with ``kind =
  "rendezvous_plan"``, ``trajectory.npz``, ``scenario.toml``): cover; 1 scenario
  parameters; 2 options and solver settings; 3 outcome and verification; 4 comparison with
  the paper's Table 2 and the fuel optimum; 5.1 trajectory in the x-y plane and z; 5.2
  accelerations per LVLH axis with the bound; 5.3 velocity; 5.4 J(tf) of a tf search;
* run (``mpc-docking run``; ``kind = "rendezvous_run"``, ``log.npz``): cover; 1 scenario
  parameters; 2 run options, controller and solver settings; 3 outcome (final errors
  against the capture tolerances, bound, near-optimality, timing); 4 comparison: closed
  loop, open loop (same cost and tf), the paper's Table 2 and the fuel optimum; 5.1
  trajectory; 5.2 applied accelerations; 5.3 velocity; 5.4 errors to the final state (and
  navigation errors); 5.5 timing.

:func:`rendezvous_plan_report` / :func:`rendezvous_run_report` render in-memory results
(the jobs call them before writing anything); :func:`write_rendezvous_plan_report` /
:func:`write_rendezvous_run_report` re-render a directory.  The pages are here; the record
of a job and :func:`~mpc_docking.report.rendezvous_records.rendezvous_kind` (a rendezvous
directory told from a docking one) in :mod:`~mpc_docking.report.rendezvous_records`, the
figures in :mod:`~mpc_docking.report.rendezvous_figures`, the tables and their wording in
:mod:`~mpc_docking.report.rendezvous_tables`.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from mpc_docking.opt.solvers import SolverSettings
from mpc_docking.report.builder import ReportBuilder
from mpc_docking.report.figures import STYLE_NOTE
from mpc_docking.report.parameters import (
    CLI_UNITS,
    PARAMETER_COLUMNS,
    dataclass_rows,
    format_value,
    settings_rows,
)
from mpc_docking.report.rendezvous_figures import (
    figure_rendezvous_accelerations,
    figure_rendezvous_errors,
    figure_rendezvous_timing,
    figure_rendezvous_trajectory,
    figure_rendezvous_velocity,
    figure_tf_search,
    peak_wording,
    zero_axes_text,
)
from mpc_docking.report.rendezvous_records import (
    RendezvousRecord,
    load_rendezvous_record,
    rendezvous_record,
)
from mpc_docking.report.rendezvous_tables import (
    COMPARISON_NOTE,
    DASH,
    cli_options,
    cli_options_text,
    comparison_rows,
    cost_text,
    fuel_note,
    grid_note,
    plan_key_results,
    plan_outcome_rows,
    problem_fact,
    run_key_results,
    run_outcome_rows,
    tf_text,
)
from mpc_docking.report.scaffold import (
    Provenance,
    checks_page,
    display_path,
    provenance_or_default,
    report_scaffold,
    scenario_page,
)
from mpc_docking.report.tables import Group, KeyResult, RowLike
from mpc_docking.scenario import Scenario
from mpc_docking.util.io import atomic_write_bytes

__all__ = [
    "build_rendezvous_plan_report",
    "build_rendezvous_run_report",
    "rendezvous_plan_report",
    "rendezvous_run_report",
    "write_rendezvous_plan_report",
    "write_rendezvous_report",
    "write_rendezvous_run_report",
]


# --------------------------------------------------------------------------------------
# pages both reports have


def _cover(b: ReportBuilder, rec: RendezvousRecord, title: str, subtitle: str,
           key: tuple[str, str, list[KeyResult]], facts: list[tuple[str, str]],
           provenance: Provenance | None) -> None:
    s, sc = rec.summary, rec.scenario
    p = provenance_or_default(provenance)
    head = [("Scenario", f"{s['scenario']}: {sc.description or DASH} "
                         f"({display_path(s.get('scenario_file') or sc.source or DASH)})"),
            ("Command line", cli_options_text(rec))]
    tail = [("Computed", f"{rec.date} by mpc_docking {s.get('package_version', '?')} (git "
                         f"{s.get('git_commit', '?')})"),
            ("Report rendered by", f"mpc_docking {p.package_version} (git {p.git_commit}), "
                                   f"Python {p.python}")]
    status, reason, rows = key
    b.key_results_page(title, rows, status=status, reason=reason, subtitle=subtitle,
                       facts=head + facts + tail)


def _settings_page(b: ReportBuilder, rec: RendezvousRecord, options: list[RowLike]) -> None:
    s = rec.summary
    opts = cli_options(rec)
    rows: list[RowLike] = [Group("command-line options" + (
        "" if isinstance(s.get("cli_overrides"), Mapping) else " (inferred)"))]
    rows += [[f"--{k}", v, CLI_UNITS.get(k.replace("-", "_"), DASH),
              "Overrides the scenario file."] for k, v in opts.items()] or [
        ["(none)", DASH, DASH, "The scenario file's values were used."]]
    rows += [Group("options"), *options]
    controller = s.get("controller_settings")
    if isinstance(controller, Mapping) and controller:
        rows += [Group("receding-horizon controller (as saved)"),
                 *settings_rows(controller, None, "controller")]
    saved = s.get("solver_settings")
    rows.append(Group(f"convex solver ({s.get('solver', '?')})"))
    if isinstance(saved, Mapping) and saved:
        rows += settings_rows(saved, SolverSettings, "solver")
    else:
        rows.append(["solver", str(s.get("solver", "?")), DASH, "Settings not saved."])
    b.table_page("A.2 Options and solver settings", PARAMETER_COLUMNS, rows,
                 intro="The job's options and the solver settings it used, as saved in "
                       "summary.json. " + grid_note(rec))


# --------------------------------------------------------------------------------------
# the plan report


def build_rendezvous_plan_report(rec: RendezvousRecord,
                                 provenance: Provenance | None = None) -> ReportBuilder:
    """All pages of the rendezvous plan report."""
    s, sc = rec.summary, rec.scenario
    w = float(s.get("weight_w", sc.maneuver.weight_w))
    variant = f"{s['cost']}, N = {s['N']}, tf {float(s['tf_s']):g} s, {s['solver']}"
    with report_scaffold("rendezvous plan", s["scenario"], variant, provenance,
                         subject=sc.description,
                         keywords="rendezvous, HCW, convex optimization, Bevilacqua 2008") as b:
        rows, _passed = plan_outcome_rows(rec)
        facts = [problem_fact(rec), ("Cost", cost_text(s, w)), ("Final time", tf_text(s)),
                 ("Grid and solver", f"N = {s['N']} ZOH intervals of "
                                     f"{float(s['tf_s']) / int(s['N']):.4g} s, {s['solver']}")]
        _cover(b, rec, f"Rendezvous plan: {s['scenario']}", (
            "Open-loop optimal 3-DOF rendezvous (the problem of Bevilacqua, Romano & Yakimenko "
            "2008) as one convex program, verified by re-simulating the continuous HCW "
            "equations under the plan's controls."), plan_key_results(rec), facts, provenance)
        ours = {**s, "n_intervals": s["N"],
                "weight_w": s.get("weight_w") if s["cost"] == "time_fuel" else None}
        cols, crow = comparison_rows(s, [("this plan", ours)])
        b.table_page("1 Comparison with the paper's Table 2", cols, crow,
                     intro=f"This plan ({s['cost']}) beside the paper's row for "
                           f"{s['scenario']} and the fuel optimum (Eq. 38 minimized) on the "
                           "same grid at the paper's tf and at this plan's tf.",
                     note=COMPARISON_NOTE + " " + fuel_note(s))
        _plan_figures(b, rec)
        scenario_page(b, sc, "Command-line options (A.2) override some.")
        _settings_page(b, rec, [
            ["cost", str(s["cost"]), DASH, cost_text(s, w)],
            ["N", str(s["N"]), DASH, "ZOH control intervals."],
            ["tf_s", format_value(float(s["tf_s"])), "s", tf_text(s)],
            ["solver", str(s["solver"]), DASH, "Convex solver."]])
        checks_page(b, "A.3 Outcome and verification", rows,
            intro="Checks of the plan: solver status, the exact penalty's terminal slack, the "
                  "final state of the continuous HCW re-simulated under the ZOH controls, the "
                  "per-axis bound; informational rows below them.",
            note="Wall times are of the machine that ran the plan.")
    return b


def _plan_figures(b: ReportBuilder, rec: RendezvousRecord) -> None:
    s, sc = rec.summary, rec.scenario
    t, x, u = rec.col("t"), rec.col("x"), rec.col("u")
    ft, fx = rec.col("fuel_t"), rec.col("fuel_x")
    umax = sc.servicer.max_thrust_N / sc.servicer.mass_kg
    fuel_label = f"fuel optimum, tf = {ft[-1]:.6g} s"
    same = str(s["cost"]) == "fuel" and np.isclose(ft[-1], t[-1])
    others = [] if same else [(fx, ft, fuel_label)]
    b.figure_page("2.1 Trajectory", figure_rendezvous_trajectory(
        x, t, label=f"plan ({s['cost']})", others=others,
        final_position_m=sc.maneuver.final_position_lvlh_m or (0.0, 0.0, 0.0)),
        "Planned chaser position in the target's LVLH frame at the N + 1 nodes: the x-y "
        "(radial, along-track) plane with equal axes"
        + ("" if zero_axes_text(x, "position") else ", and the orbit-normal z against time")
        + ("" if same else "; dashed blue: the fuel optimum (Eq. 38 minimized) at the "
           "paper's tf on the same grid") + "." + zero_axes_text(x, "position"))
    b.figure_page("2.2 Accelerations per LVLH axis", figure_rendezvous_accelerations(
        t, u, bound_mps2=umax),
        f"Zero-order-hold accelerations u_k (m/s²) held over each interval, one panel per LVLH "
        f"axis, with the per-axis bound ±u_max = ±{umax:g} m/s² (red; when the controls stay "
        "well inside it the axis is zoomed and the bound is off scale). "
        + peak_wording(u, umax) + zero_axes_text(u, "acceleration"))
    f_v = None if same else (ft, fx[:, 3:], "fuel optimum")
    b.figure_page("2.3 Velocity", figure_rendezvous_velocity(
        t, x[:, 3:], final_velocity_mps=sc.maneuver.final_velocity_lvlh_mps or (0.0, 0.0, 0.0),
        label="plan", other=f_v),
        "Planned velocity in LVLH (seen in the rotating frame) and its norm; the star "
        "marks the required final velocity v_f at tf. " + STYLE_NOTE.format(a="x", b="y", c="z"))
    tfs = np.asarray(s.get("search_tf_s", []), dtype=float)
    if tfs.size:
        b.figure_page("2.4 Final-time search J(tf)", figure_tf_search(
            tfs, np.asarray(s["search_objective"], dtype=float),
            np.asarray(s["search_feasible"], dtype=bool), float(s["tf_s"])),
            "The time_fuel objective J(tf) = (1 - w) tf + w sum ||u||² dt of the fixed-tf "
            "optima sampled by the search (coarse sweep and bounded refinement). In SI units "
            "the time term dominates, so J grows with tf and its minimum is the shortest "
            "feasible tf; below it the terminal state is unreachable and J carries the exact "
            "penalty of the terminal slack.")


def rendezvous_plan_report(summary: Mapping[str, Any], arrays: Mapping[str, Any],
                           scenario: Scenario, *, provenance: Provenance | None = None) -> bytes:
    """The PDF report of an in-memory rendezvous plan (summary.json content, trajectory
    arrays, scenario), as bytes; writes nothing."""
    rec = rendezvous_record("rendezvous_plan", summary, arrays, scenario)
    return build_rendezvous_plan_report(rec, provenance).render()


def write_rendezvous_plan_report(result_dir: Path, out: Path | None = None, *,
                                 provenance: Provenance | None = None) -> Path:
    """Re-render a rendezvous plan directory's report (atomic; nothing re-solved)."""
    rec = load_rendezvous_record(result_dir)
    if rec.kind != "rendezvous_plan":
        raise ValueError(f"{result_dir}: not a rendezvous plan directory ({rec.kind})")
    pdf = build_rendezvous_plan_report(rec, provenance).render()
    return atomic_write_bytes(out or Path(result_dir) / "report.pdf", pdf)


# --------------------------------------------------------------------------------------
# the run report


def build_rendezvous_run_report(rec: RendezvousRecord,
                                provenance: Provenance | None = None) -> ReportBuilder:
    """All pages of the rendezvous run report."""
    s, sc = rec.summary, rec.scenario
    noise = bool(s.get("navigation_noise"))
    nav = sc.navigation
    variant = ", ".join([str(s["cost"]), str(s["solver"])] + (["noise"] if noise else []))
    with report_scaffold("rendezvous run", s["scenario"], variant, provenance,
                         subject=sc.description,
                         keywords="rendezvous, model predictive control, Bevilacqua 2008") as b:
        rows, _passed = run_outcome_rows(rec)
        nav_text = (f"noisy: 1-sigma {nav.position_sigma_m:g} m, {nav.velocity_sigma_mps:g} m/s "
                    f"per axis (seed {nav.seed})" if noise else "perfect")
        facts = [
            problem_fact(rec),
            ("Controller", f"receding horizon to the fixed tf = {tf_text(s)}; N_h = "
                           f"{s.get('horizon_intervals', '?')} intervals on the control "
                           f"instants, Ts = {float(s['control_period_s']):g} s; one convex "
                           f"solve per step; solver {s['solver']}"),
            ("Cost and grid", cost_text(s, sc.maneuver.weight_w) + ". " + grid_note(rec)),
            ("Truth plant and navigation", "two-body gravity (no linearization), attitude "
                                           f"held in LVLH, per-axis LVLH thrust box, ZOH; "
                                           f"navigation {nav_text}"),
        ]
        _cover(b, rec, f"Closed-loop rendezvous: {s['scenario']}", (
            "Receding-horizon 3-DOF rendezvous (the problem of Bevilacqua, Romano & Yakimenko "
            "2008) flown against the nonlinear truth plant, beside the open-loop optimum."),
            run_key_results(rec), facts, provenance)
        ol = dict(s["open_loop"])
        closed = {**s, "n_intervals": s.get("steps"),
                  "max_violation_pct": s.get("max_command_violation_pct"),
                  "weight_w": sc.maneuver.weight_w if s["cost"] == "time_fuel" else None}
        openl = {**ol, "weight_w": None, "compute_pct_of_tf": None}
        cols, crow = comparison_rows(s, [("closed loop (ours)", closed),
                                          ("open loop, same cost and tf", openl)])
        b.table_page("1 Comparison with the paper's Table 2", cols, crow,
                     intro="The closed loop (truth plant) beside the open-loop optimum of the "
                           "same cost at the same tf on the loop's control grid, the paper's "
                           f"row for {s['scenario']} and the fuel optimum. The closed loop's "
                           "computing time is the sum of its controller step times. "
                           + grid_note(rec),
                     note=COMPARISON_NOTE + " " + fuel_note(s))
        if rec.steps:
            _run_figures(b, rec)
        else:
            b.text_page("2 Figures", ["The log has no control steps: the run ended before its "
                                      f"first step ({s['status']}: {s.get('reason') or DASH})."])
        flown = ({"navigation.mode": ("noise", "the run's navigation noise, set on the "
                                               "command line (A.2)")}
                 if noise and sc.navigation.mode != "noise" else None)
        scenario_page(b, sc, grid_note(rec), flown=flown)
        _settings_page(b, rec, [
            ["cost", str(s["cost"]), DASH, cost_text(s, sc.maneuver.weight_w)],
            ["tf_s", format_value(float(s["tf_s"])), "s", tf_text(s)],
            ["navigation_noise", format_value(noise), DASH,
             "Navigation with the scenario's [navigation] noise (else perfect)."],
            ["horizon_intervals", str(s.get("horizon_intervals", DASH)), DASH,
             "Horizon N_h of the controller."],
            *dataclass_rows(sc.mpc, "mpc")])
        checks_page(b, "A.3 Outcome", rows,
            intro="The truth at the final time against the scenario's capture tolerances "
                  "(dof 3: no docking ports, the required final state), the bound and the "
                  "open-loop optimum; informational rows below them.",
            note="Wall times are of the machine that ran the job.")
    return b


def _run_figures(b: ReportBuilder, rec: RendezvousRecord) -> None:
    s, sc = rec.summary, rec.scenario
    t, dt = rec.col("t"), rec.col("dt")
    t_end = t + dt
    x0 = np.r_[sc.servicer.position_lvlh_m, sc.servicer.velocity_lvlh_mps]
    x = np.vstack([x0, np.hstack([rec.col("rho"), rec.col("rho_dot")])])
    tt = np.concatenate([[t[0]], t_end])
    ot, ox = rec.col("open_loop_t"), rec.col("open_loop_x")
    umax = sc.servicer.max_thrust_N / sc.servicer.mass_kg
    b.figure_page("2.1 Trajectory", figure_rendezvous_trajectory(
        x, tt, label="closed loop (truth)", others=[(ox, ot, "open-loop optimum")],
        final_position_m=sc.maneuver.final_position_lvlh_m or (0.0, 0.0, 0.0)),
        "Truth position of the chaser in the target's LVLH frame at the end of every control "
        "step (from the initial position): the x-y plane with equal axes and z against time; "
        "dashed blue: the open-loop optimum of the same cost and tf."
        + zero_axes_text(x, "position"))
    edges = np.append(t, t_end[-1])
    b.figure_page("2.2 Applied accelerations per LVLH axis", figure_rendezvous_accelerations(
        edges, rec.col("accel_lvlh"), bound_mps2=umax, what="applied",
        clipped=np.asarray(rec.arrays["clipped"], dtype=bool)),
        f"Accelerations applied by the truth plant (after its per-axis clipping) held over "
        f"each control step, per LVLH axis, with the bound ±u_max = ±{umax:g} m/s² (red; off "
        "scale when the controls stay well inside it); red ticks on the zero line mark "
        "clipped steps. " + peak_wording(rec.col("accel_lvlh"), umax)
        + zero_axes_text(rec.col("accel_lvlh"), "acceleration"))
    b.figure_page("2.3 Velocity", figure_rendezvous_velocity(
        tt, x[:, 3:], final_velocity_mps=sc.maneuver.final_velocity_lvlh_mps or (0.0, 0.0, 0.0),
        label="closed loop", other=(ot, ox[:, 3:], "open loop")),
        "Truth velocity in LVLH (seen in the rotating frame) at the end of every step, and "
        "its norm; blue: the open-loop optimum; the stars are the required v_f at tf. "
        + STYLE_NOTE.format(a="x", b="y", c="z"))
    navigation = None
    if bool(s.get("navigation_noise")):
        prev = x[:-1]  # truth at the start of each step
        est = np.hstack([rec.col("rho_est"), rec.col("rho_dot_est")])
        navigation = (np.linalg.norm(est[:, :3] - prev[:, :3], axis=1),
                      np.linalg.norm(est[:, 3:] - prev[:, 3:], axis=1))
    b.figure_page("2.4 Errors to the final state", figure_rendezvous_errors(
        t_end, rec.col("position_error_m"), rec.col("velocity_error_mps"),
        position_tol_m=float(s["position_tol_m"]), velocity_tol_mps=float(s["velocity_tol_mps"]),
        navigation=navigation),
        "Distance of the truth to the required final position and its velocity error to v_f "
        "at the end of every step (logarithmic axes), with the capture tolerances (dotted): "
        "the run is captured when both are inside at tf."
        + (" Bottom: navigation errors, estimate minus truth at the start of each step "
           "(position m, velocity m/s)." if navigation is not None else ""))
    fallback = np.asarray(rec.arrays["status"]).astype(str) == "fallback"
    b.figure_page("2.5 Timing and horizon", figure_rendezvous_timing(
        t, rec.col("solve_time_s"), rec.col("step_time_s"), rec.col("horizon_real_intervals"),
        fallback, control_period_s=float(s["control_period_s"]),
        time_budget_s=sc.mpc.time_budget_s, horizon_intervals=int(s.get("horizon_intervals", 1))),
        "Top: wall time of each step's convex solve (black) and of the whole controller call "
        "(grey), logarithmic axis, against Ts (red) and the time budget (dotted; it bounds "
        "the controller thread's CPU time, on page 1, not these wall times); red crosses "
        "are fallbacks (the previous plan's control). Bottom: horizon intervals of positive "
        "length: N_h while more than N_h control periods remain, then one fewer per step "
        "(the horizon shrinks to the periods that are left).")


def rendezvous_run_report(summary: Mapping[str, Any], log: Mapping[str, Any],
                          scenario: Scenario, *, provenance: Provenance | None = None) -> bytes:
    """The PDF report of an in-memory rendezvous run (summary.json content, log.npz arrays,
    scenario), as bytes; writes nothing."""
    rec = rendezvous_record("rendezvous_run", summary, log, scenario)
    return build_rendezvous_run_report(rec, provenance).render()


def write_rendezvous_run_report(result_dir: Path, out: Path | None = None, *,
                                provenance: Provenance | None = None) -> Path:
    """Re-render a rendezvous run directory's report (atomic; nothing re-run)."""
    rec = load_rendezvous_record(result_dir)
    if rec.kind != "rendezvous_run":
        raise ValueError(f"{result_dir}: not a rendezvous run directory ({rec.kind})")
    pdf = build_rendezvous_run_report(rec, provenance).render()
    return atomic_write_bytes(out or Path(result_dir) / "report.pdf", pdf)


def write_rendezvous_report(result_dir: Path, out: Path | None = None, *,
                            provenance: Provenance | None = None) -> Path:
    """Re-render a rendezvous plan or run directory's report (by summary.json's kind)."""
    rec = load_rendezvous_record(result_dir)
    build = (build_rendezvous_plan_report if rec.kind == "rendezvous_plan"
             else build_rendezvous_run_report)
    return atomic_write_bytes(out or Path(result_dir) / "report.pdf",
                              build(rec, provenance).render())
