"""What page 1 says about a docking: capture criteria (saved or derived), the displayed
status, the events derived from a per-step log (synthetic logs with known arcs)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from mpc_docking.report.outcome import (
    capture_criteria,
    criterion_rows,
    derived_events,
    pct,
    run_status,
    slack_parts,
)
from mpc_docking.scenario import Capture

OLD = {"status": "docked", "reason": "", "docking_position_error_m": 2e-5,
       "docking_velocity_error_mps": 4.5e-6, "attitude_error_deg": 15.7,
       "rate_error_degps": 2.2}
"""An older point-mode summary (the seed run's figures)."""


def test_point_mode_is_not_a_pass_for_the_ports() -> None:
    crit = capture_criteria(OLD, Capture(), "point")
    assert [c.required for c in crit] == [True, True, False, False]
    assert [c.met for c in crit] == [True, True, False, False]
    status, reason = run_status(OLD, crit)
    assert status == "point_reached" and "15.7 deg" in reason and "older version" in reason
    rows = criterion_rows(crit, "at contact")
    assert [r.state for r in rows] == ["ok", "ok", "warn", "warn"]
    assert rows[2].reason.startswith("not required in point mode; 7.85")


def test_synchronized_requires_all_four() -> None:
    crit = capture_criteria(OLD, Capture(), "synchronized")
    assert all(c.required for c in crit)
    assert [r.state for r in criterion_rows(crit, "")] == ["ok", "ok", "fail", "fail"]
    assert run_status(OLD, crit) == ("docked", "")  # the job's own status is shown as is


def test_saved_capture_wins() -> None:
    s = OLD | {"status": "point_reached", "reason": "ports 15.7 deg apart",
               "capture": {"attitude_deg": {"value": 3.0, "tolerance": 5.0, "required": True,
                                            "met": True}}}
    crit = {c.key: c for c in capture_criteria(s, Capture(), "point")}
    assert crit["attitude_deg"].saved and crit["attitude_deg"].tolerance == 5.0
    assert crit["attitude_deg"].required and not crit["position_m"].saved
    assert run_status(s, list(crit.values())) == ("point_reached", "ports 15.7 deg apart")


@given(st.floats(0.0, 1e6), st.floats(1e-6, 1e6))
def test_pct_is_computed(part: float, whole: float) -> None:
    text = pct(part, whole)
    assert float(text.split()[0]) == pytest.approx(100.0 * part / whole, rel=5e-3)


def _log(n: int, Ts: float) -> dict[str, np.ndarray]:
    return {"t": np.arange(n) * Ts, "separation_margin_m": np.full(n, 1.0),
            "terminal_slack": np.zeros((n, 6)), "t_dock": np.full(n, 100.0),
            "status": np.array(["ok"] * n, dtype="<U16"),
            "reason": np.array([""] * n, dtype="<U16")}


def test_derived_events_find_the_arcs() -> None:
    Ts = 2.0
    log = _log(50, Ts)
    log["separation_margin_m"][30:35] = 1e-3  # riding the sphere
    log["terminal_slack"][:8, 4] = 0.066  # infeasible start-up plans
    log["t_dock"][40:] = 110.0  # re-scheduled
    log["status"][20] = "fallback"
    log["corridor_margin_deg"] = np.where(np.arange(50) >= 45, 3.0, np.nan)
    ev = derived_events(log, control_period_s=Ts, contact_m=2e-3, capture=Capture(),
                        t_capture_s=100.0, status="docked")
    kinds = {e.kind: e for e in ev}
    assert (kinds["keep-out contact"].t_s, kinds["keep-out contact"].t_end_s) == (60.0, 70.0)
    assert (kinds["terminal slack"].t_s, kinds["terminal slack"].t_end_s) == (0.0, 16.0)
    assert "0.066 m/s" in kinds["terminal slack"].detail
    assert kinds["reschedule"].t_s == 80.0 and "100 s -> 110 s" in kinds["reschedule"].detail
    assert kinds["fallback"].t_s == 40.0
    assert kinds["corridor active"].t_s == 90.0
    assert ev[-1].kind == "capture" and [e.t_s for e in ev] == sorted(e.t_s for e in ev)


def test_no_events_in_a_quiet_log() -> None:
    ev = derived_events(_log(10, 2.0), control_period_s=2.0, contact_m=2e-3,
                        capture=Capture(), t_capture_s=None, status="timeout")
    assert [(e.kind, e.t_s) for e in ev] == [("end", 20.0)]


def test_synchronized_slack_parts_keep_their_units() -> None:
    """A synchronized log's terminal slack has 12 columns: position, velocity, relative
    attitude, rate difference.  An attitude slack of 0.0021 (a 0.12 deg error, far inside
    the 2 deg tolerances) is not a velocity slack of 0.0021 m/s (2.1 x its tolerance): the
    main job's report once said "plans miss the docking conditions (... 0.0022 m/s)" for
    its first 84 s from exactly that mix-up."""
    log = _log(10, 2.0)
    log["terminal_slack"] = np.zeros((10, 12))
    log["terminal_slack"][:5, 6] = 0.0021
    ev = derived_events(log, control_period_s=2.0, contact_m=2e-3, capture=Capture(),
                        t_capture_s=20.0, status="docked")
    assert [e.kind for e in ev] == ["capture"]
    parts = {p.name: p for p in slack_parts(log["terminal_slack"], Capture())}
    assert set(parts) == {"position", "velocity", "attitude", "rate"}
    assert parts["velocity"].values.max() == 0.0
    assert parts["attitude"].tolerance == min(Capture().attitude_tol_deg,
                                              Capture().roll_tol_deg)
    assert parts["attitude"].values[0] == pytest.approx(
        np.degrees(2.0 * np.arcsin(0.0021 / 2.0)), rel=1e-12)
    log["terminal_slack"][3, 9] = np.radians(0.5)  # 0.5 deg/s rate slack > 0.1 deg/s
    ev = derived_events(log, control_period_s=2.0, contact_m=2e-3, capture=Capture(),
                        t_capture_s=20.0, status="docked")
    slack = [e for e in ev if e.kind == "terminal slack"]
    assert len(slack) == 1 and slack[0].t_s == 6.0 and "rate 0.5 deg/s" in slack[0].detail
