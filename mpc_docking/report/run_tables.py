"""Page 1, the sequence of events, the delta-v budget and the constraint margins of the run
report (6-DOF), and the reference plan it is held against.

The reference plan is the open-loop plan of the same scenario and docking time (an
``mpc-docking plan`` directory, :func:`load_reference_plan`), or summary.json's
``reference_plan`` (``{"cost", "cost_thrust", "cost_torque", "delta_v_mps", "tf_s"}``) when a
run job records it.  Everything is read from the files; nothing is re-run.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from mpc_docking.report.builder import KeyResult, RowLike
from mpc_docking.report.outcome import (
    Event,
    capture_criteria,
    criterion_rows,
    derived_events,
    pct,
    run_status,
    saved_events,
)
from mpc_docking.report.records import RunRecord
from mpc_docking.sim.flight.options import COLLISION_TOLERANCE_M, MODEL_KEEPOUT_MARGIN_M

__all__ = [
    "budget_rows",
    "contact_threshold_m",
    "cost_explanation",
    "event_rows",
    "run_events",
    "run_key_results",
]

FloatArray = NDArray[np.float64]


def contact_threshold_m(rec: RunRecord) -> float:
    """Keep-out margin below which the run rides the sphere: the controller's model margin
    (plus three navigation sigmas with noise) and the collision tolerance, m."""
    noise = 3.0 * rec.scenario.navigation.position_sigma_m if rec.summary.navigation_noise else 0
    return MODEL_KEEPOUT_MARGIN_M + noise + COLLISION_TOLERANCE_M


DERIVED_ONLY = ("keep-out contact", "corridor active", "terminal slack")
"""Event kinds the run job does not log itself: always derived from the per-step log."""


def run_events(rec: RunRecord) -> list[Event]:
    """summary.json's events when a newer job saved them (RunSummary.events), with the
    keep-out contact arcs, corridor activation and terminal-slack arcs derived from the log;
    for older summaries every event is derived from the log."""
    cap = rec.scenario.capture
    derived = derived_events(rec.log, control_period_s=rec.summary.control_period_s,
                             contact_m=contact_threshold_m(rec),
                             terminal_tol=(cap.position_tol_m, cap.velocity_tol_mps),
                             t_capture_s=rec.summary.t_capture_s, status=rec.summary.status)
    saved = saved_events({"events": getattr(rec.summary, "events", None)
                          or rec.extra.get("events")})
    if not saved:
        return derived
    extra = [e for e in derived if e.kind in DERIVED_ONLY]
    return sorted(saved + extra, key=lambda e: e.t_s)


def event_rows(events: Sequence[Event]) -> list[RowLike]:
    """Rows ``[from, to, event, detail]`` of the events table."""
    return [[f"{e.t_s:g}", "" if e.t_end_s is None else f"{e.t_end_s:g}", e.kind, e.detail]
            for e in events]


def _min_margin(rec: RunRecord) -> tuple[float, float | None]:
    """Smallest keep-out margin (m) and the end time of its period (s)."""
    s = rec.summary
    margin = s.min_separation_m - s.keepout_m
    if not rec.steps:
        return margin, None
    col = rec.column("separation_margin_m")
    k = int(np.argmin(col))
    return margin, float(rec.column("t")[k] + s.control_period_s)


def run_key_results(rec: RunRecord) -> tuple[str, str, list[KeyResult]]:
    """Status, reason and the key-results rows of page 1."""
    s, sc = rec.summary, rec.scenario
    summary = {**rec.extra, **{k: getattr(s, k) for k in s.__dataclass_fields__}}
    criteria = capture_criteria(summary, sc.capture, s.mode)
    status, reason = run_status(summary, criteria)
    where = f"at contact (t = {s.t_capture_s:g} s)" if s.t_capture_s is not None \
        else "at the end"
    rows = criterion_rows(criteria, where)
    margin, t_min = _min_margin(rec)
    limit = -COLLISION_TOLERANCE_M
    rows.append(KeyResult(
        "Minimum keep-out margin |rho| - (r_S + r_T)",
        f"{margin:+.3g} m" + (f" at t = {t_min:g} s" if t_min is not None else ""),
        f"≥ {limit:g} m (collision tolerance)", "ok" if margin >= limit else "fail",
        "" if margin >= limit else "keep-out violated in the truth plant"))
    ref = rec.reference
    dv_ref = (f"{ref.name} {ref.delta_v_mps:.4g} m/s ({s.delta_v_mps / ref.delta_v_mps:.4g} \u00d7)"
              if ref is not None and ref.delta_v_mps else "")
    rows.append(KeyResult("Delta-v, sum ||f_body|| Ts / M", f"{s.delta_v_mps:.4g} m/s", dv_ref))
    if ref is not None:
        ratio = s.cost / ref.cost
        j_ref = f"{ref.name} J = {ref.cost:.6g}; {ref.ratio_name} = {ratio:.4g}" + (
            f" ({100.0 * (ratio - 1.0):+.2g} %)" if abs(ratio - 1.0) < 1.0 else "")
    else:
        j_ref = "no reference plan given (see Reference plan below)"
    why = cost_explanation(rec, short=True)
    if ref is not None and ref.kind == "initial":
        why += "; reference: the controller's own initial plan (no open-loop plan given)"
    rows.append(KeyResult("Cost J (closed loop)", f"{s.cost:.6g}", j_ref, "info", why))
    t_end = s.t_capture_s
    rows.append(KeyResult(
        "Docking time t_capture", "—" if t_end is None else f"{t_end:g} s",
        f"scheduled t_dock = {s.t_dock_s:g} s",
        "ok" if t_end is not None else "fail",
        "" if t_end is not None else "no capture"))
    Ts_ms = 1e3 * s.control_period_s
    budget_ms = 1e3 * sc.mpc.time_budget_s
    p95_ok = s.step_time_p95_ms <= budget_ms
    rows.append(KeyResult(
        "Compute per step (controller), median / p95 / max",
        f"{s.step_time_median_ms:.3g} / {s.step_time_p95_ms:.3g} / {s.step_time_max_ms:.3g} ms",
        f"budget {budget_ms:g} ms, Ts = {Ts_ms:g} ms", "ok" if p95_ok else "warn",
        f"p95 = {pct(s.step_time_p95_ms, Ts_ms)} of Ts"))
    total_compute = float(np.sum(rec.column("step_time_s"))) if rec.steps else 0.0
    rows.append(KeyResult(
        "Compute in total (controller) / run wall time",
        f"{total_compute:.3g} s / {s.wall_time_s:.3g} s",
        f"{s.steps} steps, flown {s.steps * s.control_period_s:g} s", "info",
        f"the controller {pct(total_compute, s.wall_time_s)} of the wall time (the rest: "
        "truth plant, logging)" if s.wall_time_s >= total_compute else ""))
    fb_times = np.asarray(rec.log["status"]).astype(str) == "fallback" if rec.steps else []
    first = f"; first at t = {rec.column('t')[np.argmax(fb_times)]:g} s" if s.fallbacks else ""
    rows.append(KeyResult("Fallbacks (previous plan applied)", str(s.fallbacks),
                          f"of {s.steps} steps", "ok" if s.fallbacks == 0 else "warn",
                          first.lstrip("; ")))
    return status, reason, rows


def cost_explanation(rec: RunRecord, *, short: bool = False) -> str:
    """What J is made of, computed from the summary: thrust, torque and time parts; and
    why it is large when the torque part dominates (the spin-up to the target's rate)."""
    s, m = rec.summary, rec.scenario.maneuver
    t_end = s.t_capture_s if s.t_capture_s is not None else s.steps * s.control_period_s
    parts = (("thrust", m.mu_v * s.cost_thrust), ("torque", m.mu_m * s.cost_torque),
             ("time", m.mu_tf * t_end))
    split = ", ".join(f"{name} {value:.4g} ({pct(value, s.cost)})" for name, value in parts
                      if value)
    if short:
        return split
    text = (f"J = mu_v int||f||² dt + mu_m int||m||² dt + mu_tf t = {s.cost:.6g}: {split}.")
    torque = parts[1][1]
    if rec.steps and torque > 0.5 * s.cost and s.mode == "synchronized":
        w_t = float(np.degrees(np.linalg.norm(rec.column("xa_target")[0, :3])))
        body = rec.scenario.servicer.body
        w_s0 = float(np.degrees(np.linalg.norm(body.rate_body_radps))) if body else 0.0
        text += (f" The torque part dominates: in {s.mode} mode the servicer must turn its "
                 f"port with the target's, spinning up from {w_s0:.3g} deg/s to the target's "
                 f"angular velocity of {w_t:.3g} deg/s")
        ref = rec.reference
        if ref is not None and ref.cost_torque is not None:
            ref_torque = m.mu_m * float(ref.cost_torque)
            if ref.mode == "point":
                text += (f"; the point-mode plan spends {ref_torque:.4g} on torque, which is "
                         f"why J is {s.cost / ref.cost:.3g} times the plan's")
            else:
                text += (f"; the synchronized {ref.name} spends {ref_torque:.4g} on torque "
                         f"as well ({ref.ratio_name} = {s.cost / ref.cost:.4g})")
        text += "."
    elif rec.reference is not None:
        ref = rec.reference
        what = ("The plan of the same docking" if ref.kind == "plan" else
                "The controller's initial plan at t = 0")
        text += f" {what} costs {ref.cost:.6g} ({ref.ratio_name} = {s.cost / ref.cost:.4g})."
    return text


def budget_rows(rec: RunRecord, events: Sequence[Event]) -> list[RowLike]:
    """The delta-v budget and the constraint margins, as table rows
    ``[quantity, value, when / share, of the limit]``."""
    from mpc_docking.report.builder import Group

    s, sc = rec.summary, rec.scenario
    t = rec.column("t")
    Ts, mass = s.control_period_s, sc.servicer.mass_kg
    f = rec.column("force_body")
    dv_step = np.linalg.norm(f, axis=1) * Ts / mass
    total = float(dv_step.sum())
    rows: list[RowLike] = [Group("Delta-v budget (applied thrust, truth plant)")]
    rows.append(["total sum ||f_body|| Ts / M", f"{total:.4g} m/s", "100 %",
                 f"summary: {s.delta_v_mps:.4g} m/s"])
    for i in range(3):
        dv_i = float(np.sum(np.abs(f[:, i])) * Ts / mass)
        rows.append([f"body axis {i + 1}, sum |f_{i + 1}| Ts / M", f"{dv_i:.4g} m/s",
                     pct(dv_i, total), "shares add to more than 100 %: "
                     "|f_1| + |f_2| + |f_3| ≥ ||f||"
                     if i == 0 else ""])
    phases: dict[str, NDArray[np.bool_]] = {}
    for e in events:
        if e.t_end_s is not None and e.kind in ("keep-out contact", "terminal slack",
                                                "corridor active"):
            mask = (t >= e.t_s - 1e-9) & (t + Ts <= e.t_end_s + 1e-9)
            phases[e.kind] = phases.get(e.kind, np.zeros(t.shape, bool)) | mask
    covered = np.zeros(t.shape, bool)
    for kind, mask in phases.items():
        dv = float(dv_step[mask].sum())
        rows.append([f"during {kind} arcs", f"{dv:.4g} m/s", pct(dv, total),
                     f"{int(mask.sum()) * Ts:g} s of {len(t) * Ts:g} s"])
        covered |= mask
    if phases:
        rest = float(dv_step[~covered].sum())
        rows.append(["elsewhere", f"{rest:.4g} m/s", pct(rest, total),
                     f"{int((~covered).sum()) * Ts:g} s"])
    if rec.reference is not None and rec.reference.delta_v_mps:
        ref = float(rec.reference.delta_v_mps)
        rows.append(["reference: " + rec.reference.source, f"{ref:.4g} m/s",
                     f"run/plan = {total / ref:.4g}", ""])
    rows.append(Group("Constraint margins (minimum, when, against the limit)"))
    margin = rec.column("separation_margin_m")
    k = int(np.argmin(margin))
    rows.append(["keep-out margin |rho| - (r_S + r_T)", f"{margin[k]:+.3g} m",
                 f"t = {t[k] + Ts:g} s", f"{pct(margin[k], s.keepout_m)} of r_S + r_T = "
                 f"{s.keepout_m:g} m"])
    for what, col, bound, unit in (
            ("thrust, max |f_body,i|", f, sc.servicer.max_thrust_N, "N"),
            ("torque, max |m_i|", rec.column("torque_body"), sc.servicer.max_torque_Nm, "N m")):
        if bound is None or not bound:
            continue
        a = np.abs(col).max(axis=1)
        k = int(np.argmax(a))
        rows.append([what, f"{a[k]:.4g} {unit}", f"t = {t[k]:g} s (axis "
                     f"{int(np.argmax(np.abs(col[k]))) + 1})",
                     f"{pct(a[k], bound)} of {bound:g} {unit}; headroom {bound - a[k]:.3g} "
                     f"{unit}"])
    clipped = int(np.count_nonzero(rec.log["clipped"]))
    rows.append(["steps with a clipped axis", str(clipped), f"of {rec.steps}", ""])
    step = rec.column("step_time_s")
    k = int(np.argmax(step))
    rows.append(["controller step time, max", f"{1e3 * step[k]:.3g} ms", f"t = {t[k]:g} s",
                 f"{pct(step[k], sc.mpc.time_budget_s)} of the budget "
                 f"{sc.mpc.time_budget_s:g} s"])
    slack = rec.column("terminal_slack")
    sv = np.linalg.norm(slack[:, 3:], axis=1)
    k = int(np.argmax(sv))
    rows.append(["terminal velocity slack of a plan, max", f"{sv[k]:.3g} m/s", f"t = {t[k]:g} s",
                 f"{sv[k] / sc.capture.velocity_tol_mps:.3g} \u00d7 velocity_tol_mps"])
    return rows
