"""What page 1 of a report says about a docking: capture criteria, status, events.

The closed-loop job writes (in newer versions) ``summary.json`` keys ``status``/``reason``
(``docked | point_reached | not_dockable | safe_hold | collision | timeout | error``),
``capture`` (per criterion ``{value, tolerance, required, met}``) and ``events``
(``[{t_s, kind, detail}]``).  :func:`capture_criteria` and :func:`run_status` use them when
present and otherwise derive the same from the older summary fields
(``docking_position_error_m``, ``attitude_error_deg``, ...) and the scenario's
``[capture]`` tolerances, so reports of old and new result directories read alike.
:func:`derived_events` builds the sequence of events from the per-step log when the summary
has none.  Nothing here re-runs anything.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from mpc_docking.report.tables import KeyResult, State
from mpc_docking.scenario import Capture

__all__ = [
    "CRITERIA",
    "Criterion",
    "Event",
    "capture_criteria",
    "cpu_budget_row",
    "criterion_rows",
    "derived_events",
    "pct",
    "run_status",
    "saved_events",
    "slack_parts",
]

FloatArray = NDArray[np.float64]

CRITERIA: tuple[tuple[str, str, str, str, str], ...] = (
    ("position_m", "Docking-point position error", "m", "position_tol_m",
     "docking_position_error_m"),
    ("velocity_mps", "Docking-point relative velocity", "m/s", "velocity_tol_mps",
     "docking_velocity_error_mps"),
    ("attitude_deg", "Port misalignment", "deg", "attitude_tol_deg", "attitude_error_deg"),
    ("rate_degps", "Angular-rate mismatch", "deg/s", "rate_tol_degps", "rate_error_degps"),
    ("roll_deg", "Port roll (clocking)", "deg", "roll_tol_deg", "roll_error_deg"),
    ("axial_m", "Docking-point offset along the port axis", "m", "axial_tol_m", ""),
    ("lateral_m", "Docking-point offset across the port axis", "m", "lateral_tol_m", ""),
    ("closing_mps", "Closing velocity along the port axis", "m/s", "closing_tol_mps", ""),
    ("lateral_velocity_mps", "Velocity across the port axis", "m/s",
     "lateral_velocity_tol_mps", ""),
)
"""``(key of summary "capture", label, unit, Capture field, older summary field)``: the
split criteria (axial/lateral) only where the summary saved them (no older field: "");
an older summary's roll only where it recorded ``roll_error_deg``."""


@dataclass(frozen=True)
class SlackPart:
    """One part of a plan's terminal slack per step: its norm in ``unit`` and the capture
    tolerance it is held against (in the same unit)."""

    name: str
    unit: str
    values: FloatArray
    tolerance: float


def cpu_budget_row(median_ms: float, p95_ms: float, max_ms: float,
                   budget_s: float) -> KeyResult:
    """Page 1's compute row of a run (docking or rendezvous): the controller thread's CPU
    time per step, median / p95 / max (ms), against the time budget, which is CPU time (a
    step over it falls back to the previous plan)."""
    budget_ms = 1e3 * budget_s
    return KeyResult("Compute per step, CPU (controller thread), median / p95 / max",
                     f"{median_ms:.3g} / {p95_ms:.3g} / {max_ms:.3g} ms",
                     f"time budget {budget_ms:g} ms (CPU)",
                     "ok" if max_ms <= budget_ms else "warn",
                     f"max = {pct(max_ms, budget_ms)} of the budget")


def slack_parts(slack: FloatArray, capture: Capture) -> list[SlackPart]:
    """The parts of the logged terminal slack (K, 6) or, synchronized, (K, 12): docking
    position (m), docking velocity (m/s), and the relative-attitude error
    (:mod:`mpc_docking.models.ports`: ``2 sin(theta / 2)`` along the error's axis, shown as
    the angle ``theta`` in deg, against the tighter of the misalignment and roll
    tolerances) and the rate difference (deg/s) -- each against its capture tolerance."""
    slack = np.asarray(slack, dtype=float).reshape(len(slack), -1)
    parts = [SlackPart("position", "m", np.linalg.norm(slack[:, :3], axis=1),
                       capture.position_tol_m),
             SlackPart("velocity", "m/s", np.linalg.norm(slack[:, 3:6], axis=1),
                       capture.velocity_tol_mps)]
    if slack.shape[1] >= 12:
        axis = np.linalg.norm(slack[:, 6:9], axis=1)
        parts += [SlackPart("attitude", "deg", np.degrees(
                      2.0 * np.arcsin(np.clip(axis / 2.0, 0.0, 1.0))),
                      capture.relative_attitude_tol_deg),
                  SlackPart("rate", "deg/s", np.degrees(np.linalg.norm(slack[:, 9:12], axis=1)),
                            capture.rate_tol_degps)]
    return parts


@dataclass(frozen=True)
class Criterion:
    """One capture criterion at contact (or at the end of the run), in the truth plant."""

    key: str
    label: str
    unit: str
    value: float
    tolerance: float
    required: bool
    met: bool
    saved: bool
    """From summary.json's ``capture`` (else derived from the older fields)."""


def capture_criteria(summary: Mapping[str, Any], capture: Capture,
                     mode: str) -> list[Criterion]:
    """The capture criteria: saved ones, else derived from an older summary's fields
    (attitude, rate and roll required only in synchronized mode)."""
    saved = summary.get("capture")
    saved = saved if isinstance(saved, Mapping) else {}
    out = []
    for key, label, unit, tol_field, old_field in CRITERIA:
        entry = saved.get(key)
        if isinstance(entry, Mapping) and "value" in entry:
            value = float(entry["value"])
            tol = float(entry.get("tolerance", getattr(capture, tol_field) or math.nan))
            required = bool(entry.get("required", True))
            met = bool(entry.get("met", value <= tol))
            out.append(Criterion(key, label, unit, value, tol, required, met, True))
            continue
        if not old_field or old_field not in summary:
            continue
        value = abs(float(summary[old_field]))
        tol = float(getattr(capture, tol_field))
        required = key in ("position_m", "velocity_mps") or mode == "synchronized"
        out.append(Criterion(key, label, unit, value, tol, required, value <= tol, False))
    return out


def run_status(summary: Mapping[str, Any], criteria: Sequence[Criterion]) -> tuple[str, str]:
    """Status and reason to display.

    An older job wrote ``docked`` whenever the criteria of its mode held; in point mode that
    is the shared vocabulary's ``point_reached`` (attitude and rate not required), and is
    shown so, with the misalignment and rate values.
    """
    status = str(summary.get("status", "unknown"))
    reason = str(summary.get("reason", "") or "")
    unrequired = [c for c in criteria if not c.required]
    if status == "docked" and unrequired and not any(c.saved for c in criteria):
        values = ", ".join(f"{c.label.lower()} {c.value:.3g} {c.unit} (tolerance "
                           f"{c.tolerance:g} {c.unit})" for c in unrequired)
        return "point_reached", (
            "Point mode: the docking points met in position and velocity; attitude and rate "
            f"were not required: {values}. (The job, an older version, recorded 'docked'.)")
    if status == "point_reached" and not reason:
        values = ", ".join(f"{c.label.lower()} {c.value:.3g} {c.unit}" for c in unrequired)
        reason = f"Point mode: attitude and rate not required ({values})."
    return status, reason


def _fmt(value: float, unit: str) -> str:
    return f"{value:.3g} {unit}"


SPLIT_KEYS = ("axial_m", "lateral_m", "closing_mps", "lateral_velocity_mps")
"""The criteria of the docking-point errors split along and across the target's port axis."""


def criterion_rows(criteria: Sequence[Criterion], where: str) -> list[KeyResult]:
    """Key-result rows of the criteria: met (green), NOT MET (red, required), or 'not
    required' -- in amber when outside the tolerance, so a point-mode result never reads as
    a pass for the ports.  The split criteria (:data:`SPLIT_KEYS`) that hold are told in the
    position and velocity rows (axial / lateral, closing / lateral, with their tolerances);
    one that does not has its own row."""
    held = {c.key: c for c in criteria if c.key in SPLIT_KEYS and c.met}
    parts = {"position_m": ("axial_m", "lateral_m"),
             "velocity_mps": ("closing_mps", "lateral_velocity_mps")}
    rows = []
    for c in criteria:
        if c.key in held:
            continue
        ref = f"≤ {c.tolerance:.3g} {c.unit}"
        state: State
        if c.required:
            state, reason = ("ok", "") if c.met else (
                "fail", f"{c.value / c.tolerance:.3g} \u00d7 the tolerance")
        elif c.met:
            state, reason = "not_required", "(within the tolerance)"
        else:
            state, reason = "warn", (f"not required in point mode; {c.value / c.tolerance:.3g}"
                                     " \u00d7 the tolerance")
        told = [held[k] for k in parts.get(c.key, ()) if k in held]
        if told:
            split = ", ".join(f"{k.key.split('_')[0]} {_fmt(k.value, k.unit)} (≤ "
                              f"{k.tolerance:.3g})" for k in told)
            reason = f"{reason}; {split}" if reason else split
        rows.append(KeyResult(f"{c.label} {where}", _fmt(c.value, c.unit), ref, state, reason))
    return rows


def pct(part: float, whole: float) -> str:
    """``part / whole`` as a percentage with 3 significant digits (computed, never typed)."""
    return f"{100.0 * part / whole:.3g} %" if whole else "—"


# --------------------------------------------------------------------------------------
# events


@dataclass(frozen=True)
class Event:
    """One entry of the sequence of events: a time or an arc ``[t_s, t_end_s]``, s."""

    t_s: float
    kind: str
    detail: str
    t_end_s: float | None = None


def saved_events(summary: Mapping[str, Any]) -> list[Event]:
    """summary.json's ``events`` (newer jobs), else an empty list."""
    raw = summary.get("events")
    if not isinstance(raw, list):
        return []
    out = []
    for e in raw:
        if isinstance(e, Mapping) and "t_s" in e:
            end = e.get("t_end_s")
            out.append(Event(float(e["t_s"]), str(e.get("kind", "")), str(e.get("detail", "")),
                             None if end is None else float(end)))
    return out


def _arcs(t0: FloatArray, t1: FloatArray, mask: NDArray[np.bool_]) -> list[tuple[int, int]]:
    """Index ranges ``[i, j]`` of consecutive True entries of ``mask``."""
    arcs, start = [], None
    for k, on in enumerate(mask):
        if on and start is None:
            start = k
        if not on and start is not None:
            arcs.append((start, k - 1))
            start = None
    if start is not None:
        arcs.append((start, len(mask) - 1))
    return arcs


def derived_events(log: Mapping[str, NDArray[Any]], *, control_period_s: float,
                   contact_m: float, capture: Capture,
                   t_capture_s: float | None, status: str) -> list[Event]:
    """The sequence of events from the per-step log.

    * keep-out contact arcs: periods whose truth separation margin is at most ``contact_m``
      (the controller rides the sphere there);
    * start-up / infeasible plans: steps whose plan keeps a part of its terminal slack
      (:func:`slack_parts`) above its capture tolerance in ``capture``: the plan could not
      meet the docking conditions to the tolerances a capture needs;
    * corridor activation (the log's ``corridor_margin_deg`` is finite while active);
    * re-schedules (the plan's ``t_dock`` changes) and fallbacks (step status);
    * capture or the final status.
    """
    t = np.asarray(log["t"], dtype=float)
    if not t.size:
        return []
    t_end = t + control_period_s
    events: list[Event] = []
    margin = np.asarray(log["separation_margin_m"], dtype=float)
    for i, j in _arcs(t, t_end, margin <= contact_m):
        low = int(i + np.argmin(margin[i:j + 1]))
        events.append(Event(float(t[i]), "keep-out contact",
                            f"margin ≤ {contact_m:g} m, minimum {margin[low]:+.3g} m at "
                            f"{t_end[low]:g} s", float(t_end[j])))
    parts = slack_parts(np.asarray(log["terminal_slack"], dtype=float), capture)
    over = np.zeros(t.size, dtype=bool)
    for part in parts:
        over |= part.values > part.tolerance
    for i, j in _arcs(t, t_end, over):
        worst = ", ".join(f"{p.name} {p.values[i:j + 1].max():.2g} {p.unit} (tolerance "
                          f"{p.tolerance:g})" for p in parts
                          if p.values[i:j + 1].max() > p.tolerance)
        events.append(Event(float(t[i]), "terminal slack",
                            f"plans miss the docking conditions by more than a capture "
                            f"tolerance (slack up to {worst}): not feasible from the state "
                            "of those steps", float(t_end[j])))
    if "corridor_margin_deg" in log:
        cm = np.asarray(log["corridor_margin_deg"], dtype=float)
        for i, j in _arcs(t, t_end, np.isfinite(cm)):
            events.append(Event(float(t[i]), "corridor active",
                                f"minimum corridor margin {np.nanmin(cm[i:j + 1]):+.3g} deg",
                                float(t_end[j])))
    t_dock = np.asarray(log["t_dock"], dtype=float)
    for k in np.flatnonzero(np.abs(np.diff(t_dock)) > 1e-9) + 1:
        events.append(Event(float(t[k]), "reschedule",
                            f"t_dock {t_dock[k - 1]:g} s -> {t_dock[k]:g} s"))
    step_status = np.asarray(log["status"]).astype(str)
    reasons = np.asarray(log["reason"]).astype(str) if "reason" in log else None
    for i, j in _arcs(t, t_end, step_status == "fallback"):
        why = f": {reasons[i]}" if reasons is not None and reasons[i] else ""
        events.append(Event(float(t[i]), "fallback",
                            f"{j - i + 1} step(s) on the previous plan{why}",
                            float(t_end[j]) if j > i else None))
    if t_capture_s is not None:
        events.append(Event(float(t_capture_s), "capture", f"status {status}"))
    else:
        events.append(Event(float(t_end[-1]), "end", f"status {status}"))
    return sorted(events, key=lambda e: (e.t_s, e.kind))
