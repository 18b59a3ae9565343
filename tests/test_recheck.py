"""Trying harder on not_dockable runs (mpc_docking.campaign.recheck, issue 11's acceptance:
"check a sample of those by trying harder ... to show they really are").

The IPOPT solves are replaced by a stand-in here (their own tests are test_nlp.py's); what
is tested is the procedure: which docking times and starts are tried, when a declaration
is refuted or confirmed, the seeded sample, the kept outcomes, the summary and report rows,
and the command line.
"""

from __future__ import annotations

import contextlib
import io
import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from mpc_docking import cli
from mpc_docking.campaign import recheck
from mpc_docking.campaign.recheck import (
    LONGER_HORIZON,
    NEXT_WINDOWS,
    recheck_campaign,
    recheck_run,
    sample_not_dockable,
    windows,
)
from mpc_docking.campaign.spec import CampaignSpec
from mpc_docking.guidance import nlp
from mpc_docking.guidance.synchronized import synchronized_starts
from mpc_docking.report.campaign import acceptance_rows
from mpc_docking.scenario import load_scenario

DATA = Path(__file__).parent / "data"
SHORT = DATA / "campaign_short.toml"


def _spec(mode: str = "synchronized") -> CampaignSpec:
    return CampaignSpec(load_scenario(SHORT), SHORT.read_text(), str(SHORT), 10, 3,
                        mode=mode, time_budget_s=math.inf)  # type: ignore[arg-type]


class _Nlp:
    """Stands in for solve_docking_nlp: succeeds from call ``succeed_at`` on (1-based)."""

    def __init__(self, succeed_at: int | None) -> None:
        self.calls: list[tuple[float, bool]] = []
        self.succeed_at = succeed_at

    def __call__(self, scenario: Any, n: int, tf: float, initial: Any = None, *,
                 synchronized: bool = False, **kwargs: Any) -> Any:
        self.calls.append((tf, synchronized))
        ok = self.succeed_at is not None and len(self.calls) >= self.succeed_at

        class R:
            success = ok
            max_violation = 1e-12 if ok else 0.3
            cost = 12.5

        return R()


@given(t_dock=st.floats(50.0, 2000.0), rate=st.floats(0.0, 0.2), gap=st.floats(1.0, 100.0))
def test_windows_are_the_scheduled_time_the_next_ones_and_a_longer_horizon(
        t_dock: float, rate: float, gap: float) -> None:
    w = windows(t_dock, rate, gap)
    assert w == sorted(w) and w[0] == pytest.approx(t_dock)
    assert any(abs(x - LONGER_HORIZON * t_dock) < 1e-5 for x in w)
    period = 2 * math.pi / rate if rate > 0 else 0.0
    step = max(min(period, t_dock), gap)  # one rotation, within [gap, t_dock]
    for k in range(1, NEXT_WINDOWS + 1):
        assert any(abs(x - (t_dock + k * step)) < 1e-5 for x in w)


def test_the_sample_is_seeded_and_of_not_dockable_runs_only() -> None:
    cols = {"index": list(range(20)),
            "status": ["not_dockable" if i % 3 == 0 else "docked" for i in range(20)]}
    a = sample_not_dockable(cols, 7, 3)
    assert a == sample_not_dockable(cols, 7, 3) and a == sorted(a) and len(a) == 3
    assert all(i % 3 == 0 for i in a)
    shuffled = {k: list(reversed(v)) for k, v in cols.items()}
    assert sample_not_dockable(shuffled, 7, 3) == a  # the table's order does not matter
    assert sample_not_dockable(cols, 7, 100) == [i for i in range(20) if i % 3 == 0]
    assert sample_not_dockable(cols, 7, 0) == []


def test_a_capture_ipopt_solves_refutes_the_declaration_or_shows_a_later_window(
        monkeypatch: pytest.MonkeyPatch) -> None:
    fake = _Nlp(succeed_at=len(synchronized_starts()) + 2)  # the 2nd start of window 2
    monkeypatch.setattr(nlp, "solve_docking_nlp", fake)
    out = recheck_run(_spec(), 4, "docking at t = 60 s: ...")
    # a capture only at the second docking time: the run's window was out of reach
    assert out.verdict == "later_window" and out.solves == len(fake.calls)
    assert out.dockable_tf_s == pytest.approx(out.windows_s[1]) and out.cost == 12.5
    assert all(sync for _, sync in fake.calls)
    assert "capture at tf" in out.detail and "none at the scheduled" in out.detail
    last = len(synchronized_starts())  # the last start at the scheduled time: refuted
    first = _Nlp(succeed_at=last)
    monkeypatch.setattr(nlp, "solve_docking_nlp", first)
    out = recheck_run(_spec(), 4, "docking at t = 60 s: ...")
    assert out.verdict == "refuted" and out.solves == last
    assert out.dockable_tf_s == pytest.approx(out.windows_s[0])


def test_no_capture_anywhere_confirms_it(monkeypatch: pytest.MonkeyPatch) -> None:
    fake = _Nlp(succeed_at=None)
    monkeypatch.setattr(nlp, "solve_docking_nlp", fake)
    out = recheck_run(_spec(), 4, "declared")
    n_starts = len(synchronized_starts())
    assert out.verdict == "confirmed"
    assert out.solves == len(fake.calls) == n_starts * len(out.windows_s)
    assert sorted({tf for tf, _ in fake.calls}) == out.windows_s
    point = _Nlp(succeed_at=None)  # point mode: the NLP's own guess, one start per window
    monkeypatch.setattr(nlp, "solve_docking_nlp", point)
    out = recheck_run(_spec("point"), 4, "declared")
    assert out.verdict == "confirmed" and len(point.calls) == len(out.windows_s)
    assert not any(sync for _, sync in point.calls)


def test_a_declaration_after_a_thruster_fault_is_not_checked(
        monkeypatch: pytest.MonkeyPatch) -> None:
    fake = _Nlp(succeed_at=1)
    monkeypatch.setattr(nlp, "solve_docking_nlp", fake)
    out = recheck_run(_spec(), 4, "with the degraded thrusters: docking at t = 60 s: ...")
    assert out.verdict == "not_checked" and out.solves == 0 and not fake.calls


def test_outcomes_are_kept_and_not_checked_again(tmp_path: Path,
                                                 monkeypatch: pytest.MonkeyPatch) -> None:
    fake = _Nlp(succeed_at=None)
    monkeypatch.setattr(nlp, "solve_docking_nlp", fake)
    cols = {"index": [0, 1, 2, 3], "status": ["not_dockable", "docked", "not_dockable",
                                              "safe_hold"],
            "reason": ["a", "", "b", "c"]}
    spec, lines = _spec(), []
    block = recheck_campaign(spec, tmp_path, cols, 5, log=lines.append)
    assert block["sampled"] == block["not_dockable"] == 2 and block["confirmed"] == 2
    # a line before each check (one takes minutes) and one with its verdict
    assert [r["index"] for r in block["runs"]] == [0, 2] and len(lines) == 4
    assert lines[0].startswith("  checking not_dockable run 0 (1 of 2)")
    calls = len(fake.calls)
    saved = json.loads((tmp_path / recheck.CHECK_FILE).read_text())
    assert saved["identity"] == spec.identity() and set(saved["runs"]) == {"0", "2"}
    again = recheck_campaign(spec, tmp_path, cols, 5, log=lines.append)
    assert len(fake.calls) == calls and again == block  # kept: nothing solved again
    other = CampaignSpec(spec.scenario, spec.scenario_text, spec.scenario_path, 10, 4,
                         time_budget_s=math.inf)  # another campaign: checked afresh
    recheck_campaign(other, tmp_path, cols, 5, log=lines.append)
    assert len(fake.calls) > calls


def test_a_refuted_declaration_fails_the_acceptance_row() -> None:
    base = {"runs_finished": 10, "runs_total": 10, "successes": 9, "collisions": 0,
            "errors": 0, "status_counts": {"docked": 9, "not_dockable": 1},
            "success_rate_ci95": [0.6, 0.99], "solve_time_p99_all_steps_ms": 10.0}
    check = {"sampled": 1, "not_dockable": 1, "confirmed": 0, "refuted": 1,
             "later_window": 0, "not_checked": 0, "runs": []}
    rows, status, reason = acceptance_rows({**base, "not_dockable_check": check})
    row = next(r for r in rows if "trying harder" in r.label)
    assert row.state == "fail" and status == "requirements not met" and "trying" in reason
    rows, _, _ = acceptance_rows({**base, "not_dockable_check": {**check, "confirmed": 1,
                                                                 "refuted": 0}})
    assert next(r for r in rows if "trying harder" in r.label).state == "ok"
    rows, _, _ = acceptance_rows({**base, "not_dockable_check": {**check, "later_window": 1,
                                                                 "refuted": 0}})
    row = next(r for r in rows if "trying harder" in r.label)
    assert row.state == "ok" and "later docking time" in row.reason
    assert not [r for r in acceptance_rows(base)[0] if "trying harder" in r.label]


def _main(argv: list[str]) -> tuple[int, str]:
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        rc = cli.main(argv)
    return rc, err.getvalue()


def test_the_option_is_checked_before_any_flight(tmp_path: Path,
                                                 monkeypatch: pytest.MonkeyPatch) -> None:
    base = ["campaign", str(SHORT), "--runs", "2", "--out", str(tmp_path / "c")]
    rc, err = _main([*base, "--check-not-dockable", "-1"])
    assert rc == 2 and "--check-not-dockable must be non-negative" in err
    monkeypatch.setattr(nlp, "casadi_available", lambda: False)
    rc, err = _main([*base, "--check-not-dockable", "2"])
    assert rc == 2 and "needs CasADi" in err and "Traceback" not in err
    assert not (tmp_path / "c").exists()  # nothing flown, nothing written


def test_the_sample_size_never_exceeds_the_runs() -> None:
    rng = np.random.default_rng(1)
    status = ["not_dockable" if x else "docked" for x in rng.random(50) < 0.2]
    cols = {"index": list(range(50)), "status": status}
    assert len(sample_not_dockable(cols, 0, 1000)) == status.count("not_dockable")


@given(rate=st.floats(0.0, 10.0), horizon=st.floats(10.0, 5000.0), gap=st.floats(1.0, 50.0))
def test_the_next_window_is_one_rotation_within_bounds(rate: float, horizon: float,
                                                       gap: float) -> None:
    """One target rotation later, never beyond one approach time (a slow or nearly still
    tumbler would otherwise be re-scheduled days later, the run never ending), never
    sooner than the shortest horizon; a still target's port stays: the shortest gap."""
    from mpc_docking.sim.dockability import window_gap

    g = window_gap(rate, horizon, gap)
    assert math.isfinite(g) and g >= gap
    if rate == 0.0:
        assert g == gap
    else:
        assert g <= max(horizon, gap)
        period = 2 * math.pi / rate
        if gap <= period <= horizon:
            assert g == pytest.approx(period)


def test_a_solve_that_raises_does_not_escape(
        monkeypatch: pytest.MonkeyPatch) -> None:
    """An IPOPT/CasADi exception does not escape the check (the campaign's summary must
    still be written): a solve that raised found no capture, the detail says so, and when
    every solve raised nothing was checked (not_checked, never confirmed)."""
    def boom(*args: Any, **kwargs: Any) -> Any:
        raise RuntimeError("IPOPT crashed")

    monkeypatch.setattr(nlp, "solve_docking_nlp", boom)
    out = recheck_run(_spec(), 4, "declared")  # every solve raised: nothing was checked
    assert out.verdict == "not_checked" and "raised, the first: RuntimeError: IPOPT" in out.detail
    calls = {"n": 0}

    def sometimes(*args: Any, **kwargs: Any) -> Any:
        calls["n"] += 1
        if calls["n"] == 2:
            raise RuntimeError("IPOPT crashed")
        return _Nlp(None)(*args, **kwargs)

    monkeypatch.setattr(nlp, "solve_docking_nlp", sometimes)
    out = recheck_run(_spec(), 4, "declared")
    assert out.verdict == "confirmed" and "1 raised, the first: RuntimeError" in out.detail
