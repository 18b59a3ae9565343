"""Tables and text of the rendezvous (dof 3) reports: page 1's key results, the comparison
with the paper's Table 2 and the fuel optimum, the outcome checks (A.3), the job's options,
and the wording of cost, final time, grid and problem.

* :func:`plan_key_results` / :func:`run_key_results`: page 1's status and key results;
* :func:`comparison_rows` with :data:`COMPARISON_NOTE` and :func:`fuel_note`;
* :func:`plan_outcome_rows` / :func:`run_outcome_rows`: the checks, then informational
  rows; a run's delta-v is held against the open-loop optimum (:data:`NEAR_OPTIMAL_RATIO`);
* :func:`cli_options`, :func:`cli_options_text`, :func:`grid_note`, :func:`problem_fact`,
  :func:`cost_text`, :func:`tf_text`.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from mpc_docking.report.outcome import cpu_budget_row, pct
from mpc_docking.report.parameters import format_value
from mpc_docking.report.rendezvous_records import RendezvousRecord
from mpc_docking.report.scaffold import command_line
from mpc_docking.report.style import STYLE
from mpc_docking.report.tables import Cell, Column, Group, KeyResult, RowLike, State, check_cell

__all__ = [
    "COMPARISON_NOTE",
    "DASH",
    "NEAR_OPTIMAL_RATIO",
    "cli_options",
    "cli_options_text",
    "comparison_rows",
    "cost_text",
    "fuel_note",
    "grid_note",
    "plan_key_results",
    "plan_outcome_rows",
    "problem_fact",
    "run_key_results",
    "run_outcome_rows",
    "tf_text",
]

NEAR_OPTIMAL_RATIO = 1.05
"""Closed-loop delta-v at most 5 % above the open-loop optimum (issue 6)."""

_INFO = Cell("info", STYLE.muted)
DASH = "—"


def steps_text(s: Mapping[str, Any]) -> str:
    """``304 steps: 303 of Ts = 10 s and a last one of 3 s`` -- the last step ends at tf."""
    steps, Ts, tf = s.get("steps"), float(s["control_period_s"]), float(s["tf_s"])
    if not isinstance(steps, int) or steps < 1:
        return f"? steps of Ts = {Ts:g} s"
    last = tf - (steps - 1) * Ts
    if abs(last - Ts) <= 1e-9 * Ts or last <= 0.0:
        return f"{steps} steps of Ts = {Ts:g} s"
    return f"{steps} steps: {steps - 1} of Ts = {Ts:g} s and a last one of {last:.4g} s"


def cpu_row(s: Mapping[str, Any], budget_s: float) -> KeyResult:
    """Page 1's compute row: the controller thread's CPU time per step (median / p95 /
    max) against the time budget, which is defined in CPU time (a step over it falls back
    to the previous plan); a summary from before CPU times were saved says so."""
    if not s.get("step_cpu_time_max_ms"):
        return KeyResult("Compute per step, CPU (controller thread)", DASH,
                         f"time budget {1e3 * budget_s:g} ms (CPU)", "info",
                         "not in this summary (saved from a version without CPU times)")
    return cpu_budget_row(float(s["step_cpu_time_median_ms"]),
                          float(s["step_cpu_time_p95_ms"]), float(s["step_cpu_time_max_ms"]),
                          budget_s)


def _g(value: Any, fmt: str = "{:g}", unit: str = "") -> str:
    if value is None:
        return DASH
    try:
        v = float(value)
    except (TypeError, ValueError):
        return str(value)
    if not np.isfinite(v):
        return DASH
    return fmt.format(v) + (f" {unit}" if unit else "")


def _paper(s: Mapping[str, Any]) -> dict[str, Any]:
    p = s.get("paper")
    return dict(p) if isinstance(p, Mapping) else {}


def _fuel(s: Mapping[str, Any], key: str) -> dict[str, Any]:
    f = s.get(key)
    return dict(f) if isinstance(f, Mapping) else {}


COMPARISON_NOTE = (
    "Paper: Bevilacqua, Romano & Yakimenko (2008), Acta Astronautica, Table 2 and Sec. 7"
    "; Table 2 prints the rows of simulations 1 and 2 swapped "
    "with respect to the text, the case labels here follow the text (simulation 1, w = "
    "0.9: tf 3025 s; simulation 2, w = 0.1: tf 1982 s). Its CPU times are MATLAB on an AMD "
    "Athlon 2.6 GHz; ours are times of the machine that ran the job (Python, cvxpy "
    "parameter handling included).")


def fuel_note(s: Mapping[str, Any]) -> str:
    """The delta-v definitions side by side, and the fuel optimum reconciled with the
    optimal method's 0.22 m/s: the same Eq. (38), a different problem."""
    fuel = _fuel(s, "fuel_at_paper_tf").get("delta_v_mps") or _fuel(s, "fuel_at_tf").get(
        "delta_v_mps")
    opt = _paper(s).get("optimal_delta_v_mps")
    optimal = (
        " The optimal method's " + f"{float(opt):g}" + " m/s (Guelman & Aleshin 2001, Sec. 7: "
        "this case's boundary conditions, bound and tf) adds a fixed terminal-approach "
        "direction that ours does not have"
        + (f"; ours is {100.0 * (1.0 - float(fuel) / float(opt)):.0f} % below it, the "
           "minimum of a less constrained problem." if fuel is not None else ".")
        if opt else "")
    return (
        "Delta-v on both sides is Eq. (38), sum_k ||u_k||_2 dt_k (m/s); the paper's Table 2 "
        "values are of its restricted (on-off master) trajectory family." + optimal
        + " Our fuel optimum minimizes Eq. (38) under the same per-axis bound and boundary "
        "conditions on the same ZOH grid (SOCP, Clarabel): no ZOH control on that grid uses "
        "less; a finer grid can.")


def comparison_rows(s: Mapping[str, Any], ours: Sequence[tuple[str, Mapping[str, Any]]]
                     ) -> tuple[list[Column], list[RowLike]]:
    """Columns ``quantity | paper | ours... | fuel optimum (paper tf) | fuel optimum (tf)``."""
    p, fp, ft = _paper(s), _fuel(s, "fuel_at_paper_tf"), _fuel(s, "fuel_at_tf")
    cols = [Column("quantity", 0.27), Column("paper (Table 2)", 0.15, "right")]
    cols += [Column(name, 0.16, "right") for name, _ in ours]
    cols += [Column("fuel optimum at the paper's tf", 0.15, "right"),
             Column("fuel optimum at our tf", 0.15, "right")]
    opt = p.get("optimal_delta_v_mps")

    def row(name: str, paper: str, key: str, fmt: str, unit: str,
            fuel_key: str | None = None) -> list[str]:
        cells = [name, paper] + [_g(o.get(key), fmt, unit) for _, o in ours]
        fk = fuel_key or key
        return [*cells, _g(fp.get(fk), fmt, unit) if fp else DASH, _g(ft.get(fk), fmt, unit)]

    rows: list[RowLike] = [
        row("final time tf", _g(p.get("tf_s"), unit="s"), "tf_s", "{:.6g}", "s"),
        row("delta-v, Eq. (38) sum ||u|| dt", _g(p.get("delta_v_mps"), unit="m/s"),
            "delta_v_mps", "{:.4f}", "m/s"),
        row("max control-bound violation (commanded)", _g(p.get("max_violation_pct"), unit="%"),
            "max_violation_pct", "{:.2g}", "%"),
        [ "weight w of Eq. (35)", _g(p.get("weight_w")),
          *[_g(o.get("weight_w")) for _, o in ours], DASH, DASH],
        ["computing time, % of tf", _g(p.get("cpu_pct_of_tf"), unit="%"),
         *[_g(o.get("compute_pct_of_tf"), "{:.3g}", "%") for _, o in ours], DASH, DASH],
        ["optimal method's delta-v (Guelman & Aleshin)", _g(opt, unit="m/s"),
         *[DASH for _ in ours], DASH, DASH],
        row("final position error |r(tf) - r_f|", DASH, "final_position_error_m", "{:.2e}",
            "m"),
        row("final velocity error |v(tf) - v_f|", DASH, "final_velocity_error_mps", "{:.2e}",
            "m/s"),
        row("ZOH intervals N", DASH, "n_intervals", "{:.0f}", ""),
    ]
    return cols, rows


def cli_options(rec: RendezvousRecord) -> dict[str, str]:
    """Command-line options: summary.json's ``cli_overrides``, else inferred from the files
    (a cost other than the scenario's was given with ``--cost``, ``tf_source`` "option" is
    ``--tf``)."""
    s, sc = rec.summary, rec.scenario
    saved = s.get("cli_overrides")
    if isinstance(saved, Mapping):
        return {str(k): format_value(v) for k, v in saved.items()}
    out = {}
    if str(s.get("cost")) != sc.maneuver.cost:
        out["cost"] = f"{s['cost']} (inferred: the scenario's cost is {sc.maneuver.cost})"
    if s.get("tf_source") == "option":
        out["tf"] = f"{float(s['tf_s']):g} s"
    return out


def cli_options_text(rec: RendezvousRecord) -> str:
    """Page 1's "Command line": the runnable command when summary.json recorded the
    options, else :func:`cli_options` as ``--key value`` (or "no options"), inferred."""
    saved = rec.summary.get("cli_overrides")
    if isinstance(saved, Mapping):
        verb = "run" if rec.kind == "rendezvous_run" else "plan"
        source = str(rec.summary.get("scenario_file") or rec.scenario.source or "SCENARIO")
        return command_line(verb, source, saved)
    opts = cli_options(rec)
    text = ", ".join(f"--{k} {v}" for k, v in opts.items()) or "no options"
    return text if isinstance(rec.summary.get("cli_overrides"), Mapping) else \
        text + " (not recorded by this job's version; inferred)"


def grid_note(rec: RendezvousRecord) -> str:
    """Why a run's N differs from the scenario's n_intervals (from the numbers)."""
    s, sc = rec.summary, rec.scenario
    if rec.kind != "rendezvous_run" or s.get("steps") is None:
        return ""
    steps, Ts = int(s["steps"]), float(s["control_period_s"])
    return (f"The run's control grid is its {steps} control steps of Ts = {Ts:g} s over tf = "
            f"{float(s['tf_s']):g} s (ceil(tf / Ts) = {int(np.ceil(float(s['tf_s']) / Ts - 1e-9))}"
            f"), not the scenario's n_intervals = {sc.maneuver.n_intervals} (the open-loop "
            "planner's grid); the cost is the run's (" + str(s["cost"]) + ")"
            + (f", not the scenario's {sc.maneuver.cost} (--cost)" if str(s["cost"])
               != sc.maneuver.cost else "") + ".")


PLAN_TOLERANCES: dict[str, float] = {"final_position_error_m": 1e-6,
                                     "final_velocity_error_mps": 1e-7,
                                     "max_violation_pct": 1e-4}
"""A rendezvous plan's verification tolerances (page 1 and A.3): the re-simulated final
errors, m and m/s, and the largest excess over the thrust bound, %."""


def _ok(flag: bool) -> State:
    return "ok" if flag else "fail"


def plan_key_results(rec: RendezvousRecord) -> tuple[str, str, list[KeyResult]]:
    """A plan's page 1: its status (solver status, verified or not), no reason, key results."""
    s, sc = rec.summary, rec.scenario
    umax = sc.servicer.max_thrust_N / sc.servicer.mass_kg
    # the plan's verification tolerances (A.3: one rule), the capture's as a note
    tol_p = PLAN_TOLERANCES["final_position_error_m"]
    tol_v = PLAN_TOLERANCES["final_velocity_error_mps"]
    ep, ev = float(s["final_position_error_m"]), float(s["final_velocity_error_mps"])
    fuel = _fuel(s, "fuel_at_tf").get("delta_v_mps")
    dv = float(s["delta_v_mps"])
    rows = [
        KeyResult("Final position error |r(tf) - r_f| (re-simulated)", f"{ep:.3g} m",
                  f"≤ {tol_p:g} m (the plan's verification)", _ok(ep <= tol_p),
                  f"a run's capture tolerance is {sc.capture.position_tol_m:g} m"),
        KeyResult("Final velocity error |v(tf) - v_f|", f"{ev:.3g} m/s",
                  f"≤ {tol_v:g} m/s (the plan's verification)", _ok(ev <= tol_v),
                  f"a run's capture tolerance is {sc.capture.velocity_tol_mps:g} m/s"),
        KeyResult("Largest |u_i|", _g(s.get("max_accel_mps2"), "{:.4g}", "m/s²"),
                  f"≤ u_max = {umax:g} m/s²",
                  _ok(float(s.get("max_accel_mps2", 0.0)) <= umax * (1 + 1e-6)),
                  f"{pct(float(s.get('max_accel_mps2', 0.0)), umax)} of the bound"),
        KeyResult("Delta-v, sum ||u_k||_2 dt", f"{dv:.5g} m/s",
                  f"fuel optimum at this tf {_g(fuel, '{:.5g}', 'm/s')}"
                  + (f" (ratio {dv / float(fuel):.4g})" if fuel else "")),
        KeyResult("Cost of the plan's own objective", _g(s.get("cost_value"), "{:.6g}"),
                  cost_text(s, float(s.get("weight_w", 0.0)))),
        KeyResult("Final time tf", tf_text(s)),
        KeyResult("Compute: re-solve / whole plan",
                  f"{float(s['resolve_time_s']):.3g} s / {_g(s.get('solve_time_s'), '{:.3g}')}"
                  " s", f"re-solve {float(s['compute_pct_of_tf']):.3g} % of tf; paper "
                  + _g(_paper(s).get("cpu_pct_of_tf"), unit="% (MATLAB, 2008)")),
    ]
    status = (str(s["status"]) if s.get("feasible", True)
              else f"infeasible (solver: {s['status']})")
    status += ", verified" if s.get("verified") else ", NOT verified"
    return status, "", rows


def run_key_results(rec: RendezvousRecord) -> tuple[str, str, list[KeyResult]]:
    """A run's page 1: its status, its reason and the key results."""
    s, sc = rec.summary, rec.scenario
    umax = sc.servicer.max_thrust_N / sc.servicer.mass_kg
    ol = dict(s["open_loop"])
    ep, ev = float(s["final_position_error_m"]), float(s["final_velocity_error_mps"])
    tp, tv = float(s["position_tol_m"]), float(s["velocity_tol_mps"])
    ratio = float(s["delta_v_ratio"])
    ol_feasible = bool(ol.get("feasible", True))  # runs saved before the flag: feasible
    no_reference = (f"the open-loop plan misses the final state by "
                    f"{_g(ol.get('final_position_error_m'), '{:.3g}', 'm')} at tf: no feasible "
                    "plan to compare with")
    Ts_ms = 1e3 * float(s["control_period_s"])
    fb = int(s.get("fallbacks", 0) or 0)
    rows = [
        KeyResult(f"Final position error at t = {float(s.get('t_end_s', s['tf_s'])):g} s "
                  "(truth)", f"{ep:.3g} m", f"≤ {tp:g} m", _ok(ep <= tp)),
        KeyResult("Final velocity error (truth)", f"{ev:.3g} m/s", f"≤ {tv:g} m/s",
                  _ok(ev <= tv)),
        KeyResult("Largest applied |u_i|", _g(s.get("max_accel_mps2"), "{:.4g}", "m/s²"),
                  f"≤ u_max = {umax:g} m/s²",
                  _ok(float(s.get("max_accel_mps2", 0.0)) <= umax * (1 + 1e-9))),
        KeyResult("Delta-v, closed loop", f"{float(s['delta_v_mps']):.5g} m/s",
                  f"open loop {float(ol['delta_v_mps']):.5g} m/s; ratio {ratio:.4f} "
                  f"(≤ {NEAR_OPTIMAL_RATIO:g})", "ok" if ratio <= NEAR_OPTIMAL_RATIO else "warn")
        if ol_feasible else
        KeyResult("Delta-v, closed loop", f"{float(s['delta_v_mps']):.5g} m/s",
                  "no open-loop reference", "info", no_reference),
        KeyResult("Cost J, closed loop", _g(s.get("cost_value"), "{:.6g}"),
                  f"open loop {_g(ol.get('cost_value'), '{:.6g}')}; J/J_plan = "
                  f"{_g(s.get('cost_ratio'), '{:.4f}')}" if ol_feasible
                  else "no open-loop reference", "info",
                  cost_text(s, sc.maneuver.weight_w)),
        KeyResult("Final time tf", tf_text(s), steps_text(s)),
        cpu_row(s, sc.mpc.time_budget_s),
        KeyResult("Wall time per step, median / p95 / max",
                  f"{float(s['step_time_median_ms']):.3g} / {float(s['step_time_p95_ms']):.3g}"
                  f" / {_g(s.get('step_time_max_ms'), '{:.3g}')} ms", f"Ts = {Ts_ms:g} ms",
                  "info", f"p95 = {pct(float(s['step_time_p95_ms']), Ts_ms)} of Ts"),
        KeyResult("Compute in total (sum of steps)", _g(s.get("compute_pct_of_tf"), "{:.3g}",
                                                          "% of tf"),
                  "paper " + _g(_paper(s).get("cpu_pct_of_tf"), unit="% (MATLAB, 2008)"),
                  "info", f"run wall time {_g(s.get('wall_time_s'), '{:.3g}', 's')}"),
        KeyResult("Fallbacks", str(fb), f"of {s.get('steps', '?')} steps",
                  "ok" if fb == 0 else "warn"),
    ]
    return str(s["status"]), str(s.get("reason") or ""), rows


def problem_fact(rec: RendezvousRecord) -> tuple[str, str]:
    """Page 1's "Problem" fact: the bound and the boundary conditions."""
    sc = rec.scenario
    umax = sc.servicer.max_thrust_N / sc.servicer.mass_kg
    return ("Problem", f"3-DOF HCW rendezvous, chaser attitude held in LVLH, |u_i| <= {umax:g} "
                       f"m/s² per LVLH axis, from r0 = {format_value(sc.servicer.position_lvlh_m)}"
                       f" m, v0 = {format_value(sc.servicer.velocity_lvlh_mps)} m/s to r_f = "
                       f"{format_value(sc.maneuver.final_position_lvlh_m)} m, v_f = "
                       f"{format_value(sc.maneuver.final_velocity_lvlh_mps)} m/s")


def cost_text(s: Mapping[str, Any], w: float) -> str:
    """The job's cost in words (``w``: the time_fuel weight)."""
    cost = str(s["cost"])
    text = {"fuel": "fuel, sum ||u_k||_2 dt (SOCP)", "fuel_l1": "fuel_l1, sum ||u_k||_1 dt (LP)",
            "energy": "energy, sum ||u_k||² dt (QP)",
            "time_fuel": f"time_fuel, (1 - w) tf + w sum ||u_k||² dt, w = {w:g} (QP)"}
    return text.get(cost, cost)


def tf_text(s: Mapping[str, Any]) -> str:
    """The final time with where it came from (``--tf``, the scenario, a search, the paper)."""
    source = {"option": "--tf", "scenario": "the scenario's tf_s",
              "search": "searched over [tf_min_s, tf_max_s]",
              "paper": "the paper's tf of the case (Table 2)", "tf_max": "the scenario's tf_max_s"}
    return f"{float(s['tf_s']):.6g} s ({source.get(str(s.get('tf_source')), '?')})"


def plan_outcome_rows(rec: RendezvousRecord) -> tuple[list[RowLike], bool]:
    """A.3 of a plan: the checks, then informational rows; and whether every check passed."""
    s = rec.summary
    tol = PLAN_TOLERANCES
    slack = np.asarray(s.get("terminal_slack", [np.nan] * 6), dtype=float)
    checks = [
        ("Solver status", str(s["status"]), "optimal", str(s["status"]) == "optimal"),
        ("Terminal slack of the exact penalty, position / velocity",
         f"{np.max(np.abs(slack[:3])):.1e} m / {np.max(np.abs(slack[3:])):.1e} m/s",
         "≤ 1e-7 m / 1e-9 m/s", bool(s["feasible"])),
        ("Final position error |r(tf) - r_f| (HCW re-simulation, DOP853)",
         f"{float(s['final_position_error_m']):.2e} m",
         f"≤ {tol['final_position_error_m']:g} m",
         float(s["final_position_error_m"]) <= tol["final_position_error_m"]),
        ("Final velocity error |v(tf) - v_f|", f"{float(s['final_velocity_error_mps']):.2e} m/s",
         f"≤ {tol['final_velocity_error_mps']:g} m/s",
         float(s["final_velocity_error_mps"]) <= tol["final_velocity_error_mps"]),
        ("Largest excess over the acceleration bound", f"{float(s['max_violation_pct']):.2g} %",
         f"≤ {tol['max_violation_pct']:g} %",
         float(s["max_violation_pct"]) <= tol["max_violation_pct"]),
    ]
    rows: list[RowLike] = [Group("Checks")]
    rows += [[q, v, r, check_cell(ok)] for q, v, r, ok in checks]
    info = [
        ("Cost value of the plan's own cost", _g(s.get("cost_value"), "{:.6g}"),
         cost_text(s, float(s.get("weight_w", 0.0)))),
        ("Delta-v, Eq. (38) sum ||u_k||_2 dt", _g(s["delta_v_mps"], "{:.5g}", "m/s"),
         "fuel optimum at this tf: " + _g(_fuel(s, "fuel_at_tf").get("delta_v_mps"),
                                         "{:.5g}", "m/s")),
        ("sum ||u_k||_1 dt", _g(s.get("delta_v_l1_mps"), "{:.5g}", "m/s"), ""),
        ("Energy sum ||u_k||² dt", _g(s.get("energy_m2ps3"), "{:.4e}", "m²/s³"), ""),
        ("Largest |u_i|", _g(s.get("max_accel_mps2"), "{:.4g}", "m/s²"),
         "bound " + _g(s.get("accel_bound_mps2"), unit="m/s²")),
        ("Re-solve time (built problem) and its share of tf",
         f"{float(s['resolve_time_s']):.3g} s = {float(s['compute_pct_of_tf']):.3g} % of tf",
         "paper: " + _g(_paper(s).get("cpu_pct_of_tf"), unit="% of tf (MATLAB, 2008)")),
        ("Whole plan: build, compile, solve" + (" and tf search" if s.get("search_n_solves")
                                                else ""),
         _g(s.get("solve_time_s"), "{:.3g}", "s"),
         f"{int(s.get('search_n_solves', 0))} solves in the tf search"
         if s.get("search_n_solves") else "one fixed-tf solve"),
        ("Solver iterations", str(s.get("iterations", DASH)), ""),
    ]
    rows.append(Group("Figures of the plan (informational)"))
    rows += [[q, v, r, _INFO] for q, v, r in info]
    return rows, all(ok for *_, ok in checks)


def run_outcome_rows(rec: RendezvousRecord) -> tuple[list[RowLike], bool]:
    """A.3 of a run: the checks, then informational rows; and whether every check passed."""
    s, sc = rec.summary, rec.scenario
    umax = sc.servicer.max_thrust_N / sc.servicer.mass_kg
    ol = dict(s["open_loop"])
    ratio = float(s["delta_v_ratio"])
    checks = [
        ("Outcome of the run", str(s["status"]) + (f" ({s['reason']})" if s.get("reason")
                                                   else ""), "captured",
         str(s["status"]) == "captured"),
        (f"Final position error |r - r_f| at t = {float(s.get('t_end_s', s['tf_s'])):g} s "
         "(truth)", f"{float(s['final_position_error_m']):.3g} m",
         f"≤ position_tol_m = {float(s['position_tol_m']):g} m",
         float(s["final_position_error_m"]) <= float(s["position_tol_m"])),
        ("Final velocity error |v - v_f| (truth, seen in LVLH)",
         f"{float(s['final_velocity_error_mps']):.3g} m/s",
         f"≤ velocity_tol_mps = {float(s['velocity_tol_mps']):g} m/s",
         float(s["final_velocity_error_mps"]) <= float(s["velocity_tol_mps"])),
        ("Largest applied per-axis acceleration", _g(s.get("max_accel_mps2"), "{:.4g}", "m/s²"),
         f"≤ u_max = {umax:g} m/s²", float(s.get("max_accel_mps2", 0.0)) <= umax * (1 + 1e-9)),
        ("Delta-v over the open-loop optimum (same cost and tf)",
         f"{float(s['delta_v_mps']):.5g} / {float(ol['delta_v_mps']):.5g} m/s = {ratio:.4f}",
         f"≤ {NEAR_OPTIMAL_RATIO:g}", ratio <= NEAR_OPTIMAL_RATIO),
    ]
    rows: list[RowLike] = [Group("Checks")]
    rows += [[q, v, r, check_cell(ok)] for q, v, r, ok in checks]
    Ts_ms = 1e3 * float(s["control_period_s"])
    info = [
        ("Cost value, closed loop / open loop",
         f"{_g(s.get('cost_value'), '{:.6g}')} / {_g(ol.get('cost_value'), '{:.6g}')}",
         cost_text(s, sc.maneuver.weight_w) + f"; ratio {_g(s.get('cost_ratio'), '{:.4f}')}"
         + (f"; energy ratio {float(s['energy_m2ps3']) / float(ol['energy_m2ps3']):.4f}"
            if s["cost"] == "time_fuel" and s.get("energy_m2ps3") and ol.get("energy_m2ps3")
            else "")),
        ("Fuel optimum at the run's tf (Eq. 38 minimized on the run's ZOH grid)",
         _g(_fuel(s, "fuel_at_tf").get("delta_v_mps"), "{:.5g}", "m/s"),
         f"N = {_fuel(s, 'fuel_at_tf').get('n_intervals', '?')}"),
        ("Controller step time, median / p95 / max",
         f"{float(s['step_time_median_ms']):.3g} / {float(s['step_time_p95_ms']):.3g} / "
         f"{_g(s.get('step_time_max_ms'), '{:.3g}')} ms",
         f"control period {Ts_ms:g} ms: p95 = {_g(s.get('step_time_p95_pct_of_period'), '{:.3g}')}"
         " % of Ts"),
        ("Controller CPU time per step (its thread), median / p95 / max",
         f"{_g(s.get('step_cpu_time_median_ms'), '{:.3g}')} / "
         f"{_g(s.get('step_cpu_time_p95_ms'), '{:.3g}')} / "
         f"{_g(s.get('step_cpu_time_max_ms'), '{:.3g}')} ms",
         f"time budget {1e3 * sc.mpc.time_budget_s:g} ms (CPU: what a fallback is "
         "decided on)"),
        ("Convex-solve time, median / p95",
         f"{_g(s.get('solve_time_median_ms'), '{:.3g}')} / "
         f"{_g(s.get('solve_time_p95_ms'), '{:.3g}')} ms", "cvxpy parameter handling included"),
        ("Sum of step times, % of tf", _g(s.get("compute_pct_of_tf"), "{:.3g}", "%"),
         "paper: " + _g(_paper(s).get("cpu_pct_of_tf"), unit="% (MATLAB, 2008)")),
        ("Control steps / fallbacks / clipped steps",
         f"{s.get('steps', DASH)} / {s.get('fallbacks', DASH)} / "
         f"{s.get('clipped_steps', DASH)}", f"horizon N_h = {s.get('horizon_intervals', '?')}"),
        ("Largest commanded excess over the bound (before clipping)",
         _g(s.get("max_command_violation_pct"), "{:.2g}", "%"), ""),
        ("Wall time of the whole run (simulation included)",
         _g(s.get("wall_time_s"), "{:.3g}", "s"), f"simulated {float(s['tf_s']):g} s"),
    ]
    rows.append(Group("Figures of the run (informational)"))
    rows += [[q, v, r, _INFO] for q, v, r in info]
    return rows, all(ok for *_, ok in checks)
