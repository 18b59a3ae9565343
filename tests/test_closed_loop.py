"""Closed-loop MPC against the nonlinear truth plant, on a short docking case.

``tests/data/short_docking.toml`` is the tumbling-target case from 6 m in 200 s with a 4 s
control period (50 steps, a few seconds per run).  Point mode matches the docking points
only: it ends ``point_reached`` (the ports are ~14 deg apart), never ``docked``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from mpc_docking import load_scenario
from mpc_docking.opt.direct import DirectSubproblem
from mpc_docking.opt.problem import SubproblemError
from mpc_docking.sim.dockability import control_instant
from mpc_docking.sim.flight.manager import run_closed_loop
from mpc_docking.sim.flight.records import RunResult

SHORT = Path(__file__).resolve().parent / "data" / "short_docking.toml"
T_DOCK = 200.0


@pytest.fixture(scope="module")
def nominal() -> RunResult:
    return run_closed_loop(load_scenario(SHORT), t_dock=T_DOCK, mode="point")


def test_point_mode_meets_the_docking_points_but_is_not_docked(nominal: RunResult) -> None:
    """Aligned docking points, misaligned ports: ``point_reached``, not ``docked``; the
    capture dict and the reason say which criteria held and that attitude and rate were
    not required."""
    s, sc = nominal.summary, load_scenario(SHORT)
    assert s.status == "point_reached", s.reason
    assert s.t_capture_s == pytest.approx(T_DOCK)
    assert s.docking_position_error_m <= sc.capture.position_tol_m
    assert s.docking_velocity_error_mps <= sc.capture.velocity_tol_mps
    assert s.fallbacks == 0 and s.faults == 0
    c = s.capture
    assert c["position_m"]["met"] and c["velocity_mps"]["met"]
    assert c["position_m"]["required"] and c["velocity_mps"]["required"]
    assert not c["attitude_deg"]["required"] and not c["rate_degps"]["required"]
    # the ports are far outside the 2 deg tolerance: a mechanism would be hit
    assert c["attitude_deg"]["value"] == pytest.approx(s.attitude_error_deg)
    assert not c["attitude_deg"]["met"] and c["attitude_deg"]["value"] > sc.capture.attitude_tol_deg
    assert "not required" in s.reason and f"{s.attitude_error_deg:.3g} deg" in s.reason
    assert [e["kind"] for e in s.events] == ["initial_plan", "capture"]


def test_truth_never_enters_the_keep_out_and_commands_respect_bounds(nominal: RunResult) -> None:
    s, log = nominal.summary, nominal.log
    # the plant checks |rho(t)| on the dense output of every step (not only at step ends)
    assert s.min_separation_m >= s.keepout_m
    assert np.all(log["separation_margin_m"] >= 0.0)
    # the plant clips per body axis like the hardware: no step needed clipping, i.e. every
    # commanded body-frame thrust and torque was within its bound
    assert not np.any(log["clipped"])
    assert np.max(log["thrust_utilisation"]) <= 1.0
    assert s.max_torque_Nm <= 1.0


def test_closed_loop_cost_is_close_to_the_open_loop_plan(nominal: RunResult) -> None:
    from mpc_docking.guidance.planner import Planner

    sc = load_scenario(SHORT)
    plan = Planner(sc, 50).plan_fixed_tf(T_DOCK)
    assert plan.scp.converged
    # receding horizon on a coarser, shrinking grid against the truth plant: within 10 %
    assert nominal.summary.cost <= 1.10 * plan.cost


@pytest.mark.slow
def test_noisy_navigation_reaches_the_points_and_is_deterministic_under_the_seed() -> None:
    sc = load_scenario(SHORT)
    a = run_closed_loop(sc, t_dock=T_DOCK, navigation_noise=True, mode="point")
    b = run_closed_loop(sc, t_dock=T_DOCK, navigation_noise=True, mode="point")
    assert a.summary.status == "point_reached", a.summary.reason
    # the acceptance with noise: 5 cm and 5 mm/s (here inside the 1 cm / 1 mm/s capture)
    assert a.summary.docking_position_error_m <= 0.05
    assert a.summary.docking_velocity_error_mps <= 0.005
    assert a.summary.min_separation_m >= a.summary.keepout_m
    for key in ("rho", "rho_est", "force_lvlh_cmd", "torque_body_cmd"):
        np.testing.assert_array_equal(a.log[key], b.log[key])
    # and the noise is really there: estimates differ from the truth
    assert np.max(np.abs(a.log["rho_est"] - a.log["rho"])) > 1e-4


def test_solver_failures_fall_back_to_the_shifted_plan(monkeypatch: pytest.MonkeyPatch) -> None:
    original = DirectSubproblem.solve
    calls = {"n": 0}

    def flaky(self: DirectSubproblem, settings: object) -> object:
        calls["n"] += 1
        # after the initial plan, fail every solve between 40 and 60: whole control steps fail
        if 40 <= calls["n"] < 60:
            raise SubproblemError("injected failure")
        return original(self, settings)  # type: ignore[arg-type]

    monkeypatch.setattr(DirectSubproblem, "solve", flaky)
    r = run_closed_loop(load_scenario(SHORT), t_dock=T_DOCK, mode="point")
    assert r.summary.fallbacks >= 1
    reasons = [str(x) for x in r.log["reason"] if str(x)]
    assert reasons and all(x.startswith("solver") for x in reasons)
    assert r.summary.status == "point_reached", r.summary.reason
    # every fallback is a counted, logged fault
    assert r.summary.faults == r.summary.fallbacks
    assert sum(e["kind"] == "fault" for e in r.summary.events) == r.summary.fallbacks


@pytest.mark.slow
def test_synchronized_docking_aligns_ports_and_rates() -> None:
    sc = load_scenario(SHORT)
    r = run_closed_loop(sc, t_dock=T_DOCK, mode="synchronized")
    s = r.summary
    assert s.status == "docked", s.reason
    assert all(c["met"] and c["required"] for c in s.capture.values())
    assert s.attitude_error_deg <= sc.capture.attitude_tol_deg
    assert s.rate_error_degps <= sc.capture.rate_tol_degps
    assert s.min_separation_m >= s.keepout_m


@pytest.mark.slow
def test_recorded_subproblems_re_solve_to_the_same_plan() -> None:
    """--record-subproblems keeps every subproblem's data; re-solving one reproduces it.

    A recorded corpus is what a solver study re-solves with other solvers: the record must be
    complete (a fresh subproblem built from the spec and fed the record gives the same
    solution as the other solver on the same record, to solver tolerance).
    """
    from mpc_docking.opt.problem import SubproblemSpec, data_from_record
    from mpc_docking.opt.solvers import SolverSettings, default_settings

    sc = load_scenario(SHORT)
    r = run_closed_loop(sc, t_dock=T_DOCK, record_subproblems=True, mode="point")
    assert r.summary.status == "point_reached"
    rec = r.subproblems
    assert rec is not None
    steps = rec["step"]
    assert steps.size >= r.summary.steps and set(steps.tolist()) == set(range(r.summary.steps))
    k = int(np.flatnonzero(steps == r.summary.steps // 2)[0])
    record = {key.split("/", 1)[1]: v for key, v in rec.items() if key.startswith(f"k{k:05d}/")}
    spec = SubproblemSpec(n_intervals=int(rec["spec_n_intervals"]))
    solutions = []
    # OSQP run to a tight tolerance (its real-time default stops at 5000 iterations)
    for settings in (default_settings("clarabel"),
                     SolverSettings(name="osqp", eps=1e-7, max_iter=100_000)):
        sub = DirectSubproblem(spec)
        sub.update(data_from_record(record))
        solutions.append(sub.solve(settings))
    # the same optimum from both solvers on the recorded data: thrust to 1e-6 N
    np.testing.assert_allclose(solutions[0].v, solutions[1].v, atol=1e-6)


@pytest.mark.slow
def test_osqp_gives_the_clarabel_outcome_on_the_default_scenario() -> None:
    """``--solver osqp --mode point`` on the default scenario: the docking points met within
    the capture tolerances (point_reached), no
    keep-out violation, no fallback, the cost of the Clarabel run to 0.2 % (measured 0.12 %:
    OSQP's solves are capped at 1000 ADMM iterations in the controller)."""
    sc = load_scenario(Path(__file__).resolve().parents[1] / "scenarios" / "tumbling_target.toml")
    t_dock = float(sc.maneuver.tf_max_s)
    runs = {solver: run_closed_loop(sc, t_dock=t_dock, solver=solver, mode="point").summary
            for solver in ("clarabel", "osqp")}
    for s in runs.values():
        assert s.status == "point_reached", s.reason
        assert s.docking_position_error_m <= sc.capture.position_tol_m
        assert s.docking_velocity_error_mps <= sc.capture.velocity_tol_mps
        assert s.min_separation_m >= s.keepout_m
        assert s.fallbacks == 0
    assert runs["osqp"].cost == pytest.approx(runs["clarabel"].cost, rel=2e-3)


@pytest.mark.slow
def test_osqp_gives_the_clarabel_outcome_in_synchronized_mode() -> None:
    """``--solver osqp --mode synchronized`` on the default scenario: docked with the ports
    aligned and the rates matched, as with Clarabel, at the Clarabel run's cost to 3 %
    (measured: 24.15 against 24.41, one fallback in 210 steps)."""
    sc = load_scenario(Path(__file__).resolve().parents[1] / "scenarios" / "tumbling_target.toml")
    t_dock = float(sc.maneuver.tf_max_s)
    runs = {solver: run_closed_loop(sc, t_dock=t_dock, solver=solver,
                                    mode="synchronized").summary
            for solver in ("clarabel", "osqp")}
    for s in runs.values():
        assert s.status == "docked", s.reason
        assert s.docking_position_error_m <= sc.capture.position_tol_m
        assert s.attitude_error_deg <= sc.capture.attitude_tol_deg
        assert s.rate_error_degps <= sc.capture.rate_tol_degps
        assert s.min_separation_m >= s.keepout_m
    assert runs["osqp"].fallbacks <= 5
    assert runs["osqp"].cost == pytest.approx(runs["clarabel"].cost, rel=3e-2)


@given(t_start=st.floats(0.0, 1e4), periods=st.integers(1, 500),
       fraction=st.floats(0.0, 0.999), Ts=st.floats(0.1, 20.0))
def test_control_instant_is_the_last_control_instant_not_after_the_scheduled_time(
        t_start: float, periods: int, fraction: float, Ts: float) -> None:
    """A time on the control grid is kept; one between two instants goes to the earlier
    one (never before the first period's end)."""
    t_dock = t_start + Ts * (periods + fraction)
    got = control_instant(t_dock, t_start, Ts)
    k = (got - t_start) / Ts
    assert abs(k - round(k)) <= 1e-6 and round(k) >= 1
    assert t_dock - Ts * (1.0 + 1e-6) < got <= t_dock + 1e-6 * Ts  # within one period before
    if fraction == 0.0:
        assert got == t_dock  # on the grid: kept as given
    assert control_instant(t_start + 0.5 * Ts, t_start, Ts) == t_start + Ts


def test_a_docking_time_between_control_instants_docks_at_the_last_one_before_it() -> None:
    """Contact is judged at the end of a control period: a scheduled 198 s with Ts = 4 s is
    flown to 196 s (a ``reschedule`` event says why), not lost as a capture window."""
    r = run_closed_loop(load_scenario(SHORT), t_dock=198.0, mode="point")
    s = r.summary
    assert s.status == "point_reached", s.reason
    assert s.t_capture_s == pytest.approx(196.0)
    kinds = [e["kind"] for e in s.events]
    assert kinds == ["reschedule", "initial_plan", "capture"], s.events
    assert "198 s is not a control instant" in s.events[0]["detail"]


def test_the_collector_is_steady_during_a_flight_and_restored_after() -> None:
    """While a flight runs the heap alive at its start is frozen (a full garbage collection
    scanned ~200 000 objects of the imported modules: a 0.13 s pause in one control step);
    afterwards nothing stays frozen, also when the flight raised; a heap someone else froze
    is left to them."""
    import gc

    from mpc_docking.util.steady import steady_collector

    assert gc.get_freeze_count() == 0
    with steady_collector():
        assert gc.get_freeze_count() > 0
    assert gc.get_freeze_count() == 0
    with pytest.raises(RuntimeError), steady_collector():
        raise RuntimeError("a failed flight")
    assert gc.get_freeze_count() == 0
    gc.freeze()
    try:
        before = gc.get_freeze_count()
        with steady_collector():
            pass
        assert gc.get_freeze_count() == before
    finally:
        gc.unfreeze()
