"""Page 1, the sequence of events, the delta-v budget and the constraint margins of the run
report (6-DOF), and the reference plan it is held against.

The reference plan is the open-loop plan of the same scenario and docking time (an
``mpc-docking plan`` directory, :func:`load_reference_plan`), or summary.json's
``reference_plan`` (``{"cost", "cost_thrust", "cost_torque", "delta_v_mps", "tf_s"}``) when a
run job records it.  Everything is read from the files; nothing is re-run.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray

from mpc_docking.report.outcome import (
    Event,
    capture_criteria,
    cpu_budget_row,
    criterion_rows,
    derived_events,
    pct,
    run_status,
    saved_events,
    slack_parts,
)
from mpc_docking.report.records import RunRecord
from mpc_docking.report.tables import KeyResult, RowLike, State
from mpc_docking.sim.flight.options import COLLISION_TOLERANCE_M, MODEL_KEEPOUT_MARGIN_M

__all__ = [
    "budget_rows",
    "contact_threshold_m",
    "cost_explanation",
    "event_rows",
    "run_events",
    "run_key_results",
    "sphere_ride",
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
                             capture=cap,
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


@dataclass(frozen=True)
class ApproachMargin:
    """The keep-out margin split at the start of the final approach (m, s)."""

    approach_m: float | None
    """Smallest margin of the periods that end before the final approach (None: none)."""
    approach_t_s: float | None
    final_m: float
    """Smallest margin of the final approach and contact."""
    final_t_s: float
    contact_m: float | None
    """Margin at the last logged period: the contact geometry (|rho| when the docking
    points meet) when the run captured."""
    t_final_approach_s: float
    """Start of the final approach: t_dock - min_horizon_intervals Ts (the flight's phase,
    :func:`mpc_docking.sim.flight.phases.flight_phase`)."""


def approach_margin(rec: RunRecord) -> ApproachMargin | None:
    """The approach's minimum keep-out margin apart from the final approach's, whose end is
    the contact geometry (the docking points meet with the centres |rho| apart, a margin
    fixed by the bodies, not a near miss).  None without a log."""
    if not rec.steps:
        return None
    s, mpc = rec.summary, rec.scenario.mpc
    t_end = rec.column("t") + s.control_period_s
    col = rec.column("separation_margin_m")
    t_fa = s.t_dock_s - mpc.min_horizon_intervals * s.control_period_s
    early = t_end <= t_fa + 1e-9
    late = ~early
    a = (int(np.flatnonzero(early)[np.argmin(col[early])]) if early.any() else None)
    f = int(np.flatnonzero(late)[np.argmin(col[late])]) if late.any() else int(np.argmin(col))
    final_m = float(col[f])
    overall = s.min_separation_m - s.keepout_m  # the dense output's minimum of the flight
    if a is not None and overall < min(final_m, float(col[a])):
        final_m = overall  # below every logged period's: it is not the approach's
    return ApproachMargin(
        approach_m=None if a is None else float(col[a]),
        approach_t_s=None if a is None else float(t_end[a]),
        final_m=final_m, final_t_s=float(t_end[f]),
        contact_m=float(col[-1]) if s.t_capture_s is not None else None,
        t_final_approach_s=float(t_fa))


@dataclass(frozen=True)
class SphereRide:
    """The final arc over which the run rides the keep-out sphere: every period's keep-out
    margin within ``within_m`` of it, up to the end of the run (m, s)."""

    within_m: float
    t_start_s: float
    t_end_s: float

    @property
    def duration_s(self) -> float:
        return self.t_end_s - self.t_start_s


def sphere_ride(rec: RunRecord, within_m: float | None = None) -> SphereRide | None:
    """How long the run ends riding the keep-out sphere: the last periods whose margin
    ``|rho| - (r_S + r_T)`` (truth, end of each period) is at most ``within_m`` (default:
    the capture position tolerance), from the start of the first of them to the end of
    the run; None when the last period's margin is larger (or no log)."""
    if not rec.steps:
        return None
    within = rec.scenario.capture.position_tol_m if within_m is None else within_m
    period = rec.summary.control_period_s
    t_end = rec.column("t") + period
    near = rec.column("separation_margin_m") <= within
    if not near[-1]:
        return None
    outside = np.flatnonzero(~near)
    first = int(outside[-1]) + 1 if outside.size else 0
    return SphereRide(within, float(t_end[first] - period), float(t_end[-1]))


def with_sphere_ride(rows: list[KeyResult], rec: RunRecord) -> list[KeyResult]:
    """Page 1's keep-out rows, the last one telling how long the run ends riding the
    keep-out sphere (from the log; why in point mode), when it does."""
    ride = sphere_ride(rec)
    if ride is None or not rows:
        return rows
    why = ("by design in point mode: only the docking points must meet"
           if rec.summary.mode == "point" else "the contact geometry keeps it this close")
    last = rows[-1]
    text = (f"rides the sphere the last {ride.duration_s:g} s (t ≥ {ride.t_start_s:g} s, "
            f"margin ≤ {ride.within_m:g} m, from the log): {why}")
    return [*rows[:-1], replace(last, reason=f"{last.reason}; {text}" if last.reason else text)]


def margin_rows(rec: RunRecord) -> list[KeyResult]:
    """Page 1's keep-out rows: the approach's minimum (before the final approach) and the
    final approach's, whose end is the contact geometry; the keep-out rule
    (:mod:`mpc_docking.models.keepout`) is checked over the whole flight."""
    margin, t_min = _min_margin(rec)
    limit = -COLLISION_TOLERANCE_M
    state: State = "ok" if margin >= limit else "fail"
    bad = "" if margin >= limit else "keep-out violated in the truth plant"
    split = approach_margin(rec)
    if split is None or split.approach_m is None:
        return [KeyResult(
            "Minimum keep-out margin |rho| - (r_S + r_T)",
            f"{margin:+.3g} m" + (f" at t = {t_min:g} s" if t_min is not None else ""),
            f"≥ {limit:g} m (the keep-out rule)", state, bad)]
    worst = min(split.approach_m, split.final_m)
    final = (f"final approach and contact: {split.final_m:+.3g} m at t = "
             f"{split.final_t_s:g} s" + (" (the contact geometry)"
                                        if split.contact_m is not None
                                        and split.final_m == split.contact_m else ""))
    return [KeyResult(
        f"Minimum keep-out margin, approach (t ≤ {split.t_final_approach_s:g} s)",
        f"{split.approach_m:+.3g} m at t = {split.approach_t_s:g} s",
        f"≥ {limit:g} m (the keep-out rule)", "ok" if worst >= limit else "fail",
        final if worst >= limit else f"{bad}; {final}")]


def compute_rows(rec: RunRecord) -> list[KeyResult]:
    """Page 1's compute rows: the controller's CPU time per step against the time budget
    (the budget is CPU time of the controller's thread, :class:`ControllerSettings`), the
    wall time apart, and the totals with the initial plan (computed before the first step,
    often longer than Ts).  A job that did not record CPU times shows the wall times,
    labelled so."""
    s, sc = rec.summary, rec.scenario
    Ts_ms = 1e3 * s.control_period_s
    budget_ms = 1e3 * sc.mpc.time_budget_s
    has_cpu = rec.steps > 0 and "compute_time_s" in rec.log
    rows: list[KeyResult] = []
    if has_cpu:
        cpu = 1e3 * rec.column("compute_time_s")
        med, p95, top = (float(np.median(cpu)), float(np.percentile(cpu, 95)),
                         float(np.max(cpu)))
        rows.append(cpu_budget_row(med, p95, top, sc.mpc.time_budget_s))
    plan = rec.summary.initial_plan or {}
    plan_wall = _float_or_none(plan.get("wall_time_s"))
    if plan_wall is None:  # older jobs: the initial_plan event's "in 0.98 s"
        for e in saved_events({"events": getattr(rec.summary, "events", None)
                               or rec.extra.get("events")}):
            found = re.search(r" in ([0-9.]+) s$", e.detail) if e.kind == "initial_plan" \
                else None
            if found:
                plan_wall = float(found.group(1))
                break
    plan_cpu = _float_or_none(plan.get("compute_time_s"))
    plan_text = ("" if plan_wall is None else
                 f"; initial plan {plan_wall:.3g} s = {plan_wall / s.control_period_s:.3g} Ts"
                 " (before the first step)")
    rows.append(KeyResult(
        "Wall time per step, median / p95 / max",
        f"{s.step_time_median_ms:.3g} / {s.step_time_p95_ms:.3g} / {s.step_time_max_ms:.3g} ms",
        f"Ts = {Ts_ms:g} ms" + ("" if has_cpu else
                                f"; the budget {budget_ms:g} ms is CPU time, not recorded "
                                "by this job's version"),
        "info", f"p95 = {pct(s.step_time_p95_ms, Ts_ms)} of Ts" + plan_text))
    total_wall = float(np.sum(rec.column("step_time_s"))) if rec.steps else 0.0
    total_wall += plan_wall or 0.0
    total_cpu = (float(np.sum(rec.column("compute_time_s"))) + (plan_cpu or 0.0)
                 if has_cpu else None)
    rows.append(KeyResult(
        "Compute in total (initial plan + steps), " + ("CPU / wall" if has_cpu else "wall")
        + " / run wall",
        (f"{total_cpu:.3g} s / " if total_cpu is not None else "")
        + f"{total_wall:.3g} s / {s.wall_time_s:.3g} s",
        f"{s.steps} steps, flown {s.steps * s.control_period_s:g} s", "info",
        "" if plan_cpu is None else f"initial plan CPU {plan_cpu:.3g} s"))
    return rows


def _float_or_none(value: object) -> float | None:
    return float(value) if isinstance(value, int | float) else None


def infeasible_row(rec: RunRecord) -> KeyResult | None:
    """Page 1's row for steps whose plan missed the docking conditions (``infeasible``):
    how many, the first, and its recorded reason; None when there were none."""
    if not rec.steps:
        return None
    status = np.asarray(rec.log["status"]).astype(str)
    bad = np.flatnonzero(status == "infeasible")
    if bad.size == 0:
        return None
    k = int(bad[0])
    reason = str(np.asarray(rec.log["reason"]).astype(str)[k]) if "reason" in rec.log else ""
    return KeyResult(
        "Infeasible steps (the plan misses the docking conditions)", str(bad.size),
        f"of {rec.steps} steps", "warn",
        f"first at t = {rec.column('t')[k]:g} s: {reason or 'no reason recorded'}"
        + ("" if bad.size == 1 else f"; last at t = {rec.column('t')[int(bad[-1])]:g} s"))


def run_key_results(rec: RunRecord) -> tuple[str, str, list[KeyResult]]:
    """Status, reason and the key-results rows of page 1."""
    s, sc = rec.summary, rec.scenario
    summary = {**rec.extra, **{k: getattr(s, k) for k in s.__dataclass_fields__}}
    criteria = capture_criteria(summary, sc.capture, s.mode)
    status, reason = run_status(summary, criteria)
    where = f"at contact (t = {s.t_capture_s:g} s)" if s.t_capture_s is not None \
        else "at the end"
    rows = criterion_rows(criteria, where)
    rows += with_sphere_ride(margin_rows(rec), rec)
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
    infeasible = infeasible_row(rec)
    if infeasible is not None:
        rows.append(infeasible)
    rows += compute_rows(rec)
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
        if ref.kind == "plan" and rec.scenario.attitude_frame == "lvlh":
            text += (" That plan's model is the paper's (the attitude referred to LVLH as if "
                     "inertial), not the physics the truth plant flies, so its J is no lower "
                     "bound of the flight's: a ratio below 1 is the model difference, not a "
                     "better-than-optimal flight.")
    return text


def budget_rows(rec: RunRecord, events: Sequence[Event]) -> list[RowLike]:
    """The delta-v budget and the constraint margins, as table rows
    ``[quantity, value, when / share, of the limit]``."""
    from mpc_docking.report.tables import Group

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
    if "compute_time_s" in rec.log:  # the budget is the controller thread's CPU time
        cpu = rec.column("compute_time_s")
        k = int(np.argmax(cpu))
        rows.append(["controller CPU time per step (its thread), max", f"{1e3 * cpu[k]:.3g} ms",
                     f"t = {t[k]:g} s", f"{pct(cpu[k], sc.mpc.time_budget_s)} of the CPU "
                     f"budget {sc.mpc.time_budget_s:g} s"])
    step = rec.column("step_time_s")
    k = int(np.argmax(step))
    Ts = rec.summary.control_period_s
    rows.append(["controller wall time per step, max", f"{1e3 * step[k]:.3g} ms",
                 f"t = {t[k]:g} s", f"{pct(step[k], Ts)} of Ts = {Ts:g} s"])
    for part in slack_parts(rec.column("terminal_slack"), sc.capture):
        k = int(np.argmax(part.values))
        rows.append([f"terminal {part.name} slack of a plan, max",
                     f"{part.values[k]:.3g} {part.unit}", f"t = {t[k]:g} s",
                     f"{part.values[k] / part.tolerance:.3g} \u00d7 its capture tolerance "
                     f"{part.tolerance:g} {part.unit}"])
    return rows
