"""Faults in the closed loop: each one is handled, logged (events), counted (faults), and
no exception ever escapes :func:`run_closed_loop`.

The runs fly ``tests/data/short_docking.toml`` (6 m in 200 s, Ts = 4 s) in point mode
(the fastest closed loop, ~3 s); the faults are injected with small test doubles: a
navigator that returns NaN or raises (dropout), a plant whose thruster axis delivers less
from a given time, a solver that fails, a controller that raises.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from mpc_docking import load_scenario
from mpc_docking.control.base import RecedingHorizonController
from mpc_docking.control.docking import MpcController
from mpc_docking.errors import MpcDockingError
from mpc_docking.nav.estimate import Estimate
from mpc_docking.opt.direct import DirectSubproblem
from mpc_docking.opt.problem import SubproblemError
from mpc_docking.scenario import Scenario
from mpc_docking.sim.actuators import ActuatorErrors
from mpc_docking.sim.flight import manager, phases
from mpc_docking.sim.flight.manager import run_closed_loop
from mpc_docking.sim.flight.records import RUN_STATUSES, RunSummary
from mpc_docking.sim.navigation import Navigator
from mpc_docking.sim.plant import (
    PlantIntegrationError,
    StepResult,
    TruthPlant,
    initial_truth_state,
    plant_parameters_from_scenario,
)

SHORT = Path(__file__).resolve().parent / "data" / "short_docking.toml"
T_DOCK = 200.0
TS = 4.0


def _fly(**kwargs: Any) -> RunSummary:
    return run_closed_loop(load_scenario(SHORT), t_dock=T_DOCK, mode="point", **kwargs).summary


def _kinds(s: RunSummary) -> list[str]:
    return [str(e["kind"]) for e in s.events]


def _held_safely(s: RunSummary) -> None:
    """The safe hold was flown and its truth drift stayed outside the keep-out."""
    hold = s.safe_hold
    assert hold, s.reason
    n = load_scenario(SHORT).orbit.mean_motion_radps
    assert hold["coast_s"] == pytest.approx(2 * np.pi / n)
    assert isinstance(hold["truth_min_separation_m"], float)
    assert hold["truth_min_separation_m"] >= s.keepout_m
    assert s.min_separation_m >= s.keepout_m
    assert "safe_hold" in _kinds(s)


def _nav_with(bad_steps: range, *, raise_: bool) -> type[Navigator]:
    class Faulty(Navigator):
        def estimate(self, state: Any) -> Estimate:
            est = super().estimate(state)
            if round(float(state.t) / TS) in bad_steps:
                if raise_:
                    raise TimeoutError("no navigation solution")
                return Estimate(t=est.t, x=np.full(6, np.nan), xa_servicer=est.xa_servicer,
                                xa_target=est.xa_target)
            return est
    return Faulty


def test_nan_estimates_are_rejected_and_the_last_good_one_propagated(
        monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(manager, "Navigator", _nav_with(range(10, 12), raise_=False))
    s = _fly()
    assert s.status == "point_reached", s.reason
    assert s.faults == 2
    faults = [e for e in s.events if e["kind"] == "fault"]
    assert len(faults) == 2 and all("non-finite estimate" in str(e["detail"]) for e in faults)
    assert [e["t_s"] for e in faults] == [40.0, 44.0]


def test_a_short_navigation_dropout_is_flown_on_the_propagated_estimate(
        monkeypatch: pytest.MonkeyPatch) -> None:
    # 5 steps = 20 s, the default longest outage
    monkeypatch.setattr(manager, "Navigator", _nav_with(range(10, 15), raise_=True))
    s = _fly()
    assert s.status == "point_reached", s.reason
    assert s.faults == 5
    assert all("TimeoutError" in str(e["detail"]) for e in s.events if e["kind"] == "fault")


def test_a_long_navigation_dropout_ends_in_the_safe_hold(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(manager, "Navigator", _nav_with(range(10, 40), raise_=True))
    s = _fly()
    assert s.status == "safe_hold", s.reason
    assert "navigation outage" in s.reason
    assert s.faults == 6  # 4, 8, ..., 24 s of outage: the sixth exceeds 20 s
    _held_safely(s)


def test_steps_over_their_time_budget_fall_back_and_are_counted(
        monkeypatch: pytest.MonkeyPatch) -> None:
    original = RecedingHorizonController.step

    def slow(self: RecedingHorizonController, est: Estimate) -> Any:
        budget = self.settings.time_budget_s
        if 10 <= round(est.t / TS) < 13:
            self.settings.time_budget_s = 0.0  # every solve takes longer than that
        try:
            return original(self, est)
        finally:
            self.settings.time_budget_s = budget

    monkeypatch.setattr(RecedingHorizonController, "step", slow)
    s = _fly()
    assert s.status == "point_reached", s.reason
    assert s.fallbacks == 3 and s.faults == 3
    assert all("time budget" in str(e["detail"]) for e in s.events if e["kind"] == "fault")


def test_a_failing_solver_ends_in_the_safe_hold(monkeypatch: pytest.MonkeyPatch) -> None:
    """Every solve after the initial plan fails (an infeasible or broken solver): the
    controller flies the previous plan for ``min_horizon_intervals`` steps, then holds."""
    original = DirectSubproblem.solve
    calls = {"n": 0, "init": 0}

    def failing(self: DirectSubproblem, settings: Any) -> Any:
        calls["n"] += 1
        if calls["init"]:
            raise SubproblemError("injected: primal infeasible")
        return original(self, settings)

    init = MpcController.initialize

    def initialize(self: MpcController, est: Estimate, *a: Any, **k: Any) -> Any:
        out = init(self, est, *a, **k)
        calls["init"] = 1
        return out

    monkeypatch.setattr(DirectSubproblem, "solve", failing)
    monkeypatch.setattr(MpcController, "initialize", initialize)
    s = _fly()
    limit = load_scenario(SHORT).mpc.min_horizon_intervals
    assert s.status == "safe_hold", s.reason
    assert s.reason.startswith(f"{limit + 1} consecutive fallback steps")
    # the step that exceeds the limit is not flown: the hold replaces it
    assert s.fallbacks == limit and s.faults == limit + 1
    _held_safely(s)


def test_no_usable_initial_plan_is_a_status_not_an_exception(
        monkeypatch: pytest.MonkeyPatch) -> None:
    def no_plan(self: MpcController, est: Estimate, *a: Any, **k: Any) -> Any:
        raise MpcDockingError("no usable initial plan after 60 SCP iterations (violation 0.38)")

    monkeypatch.setattr(MpcController, "initialize", no_plan)
    s = _fly()
    assert s.status == "safe_hold"
    assert s.reason.startswith("no usable initial plan after 60 SCP iterations")
    # with the figures a user can hold against the case (informational, not a verdict)
    d = s.dockability
    assert f"the target port accelerates at {d['port_acceleration_mps2']:.3g} m/s^2" in s.reason
    assert f"against the servicer's {d['max_acceleration_mps2']:.3g} m/s^2" in s.reason
    assert s.steps == 0 and s.faults == 1
    # the next capture window is tried, as after a lost window, then the hold
    assert [e["kind"] for e in s.events] == ["initial_plan", "reschedule", "safe_hold"]
    assert "; no plan for the window at " in s.reason
    _held_safely(s)


@pytest.mark.slow
def test_a_failed_initial_plan_tries_the_next_capture_window(
        monkeypatch: pytest.MonkeyPatch) -> None:
    """The initial plan fails for the scheduled window (here: its first attempt, made to
    fail): the run re-plans for the next window, one target rotation later, and reaches it
    there (point mode; it held at t = 0 before, though a later window was dockable)."""
    original = MpcController.initialize
    calls: list[float] = []

    def first_fails(self: MpcController, est: Estimate) -> Any:
        calls.append(self.t_dock)
        if len(calls) == 1:
            raise MpcDockingError("no usable initial plan (made to fail)")
        return original(self, est)

    monkeypatch.setattr(MpcController, "initialize", first_fails)
    s = _fly()
    assert len(calls) == 2 and calls[1] > calls[0]
    assert s.status == "point_reached", s.reason
    assert s.t_capture_s is not None and s.t_capture_s == pytest.approx(calls[1])
    assert [e["kind"] for e in s.events][:3] == ["initial_plan", "reschedule", "initial_plan"]
    assert s.initial_plan  # the re-planned window's plan, as the first plan's figures


def test_a_controller_exception_is_an_error_and_the_servicer_still_holds(
        monkeypatch: pytest.MonkeyPatch) -> None:
    original = MpcController.step

    def broken(self: MpcController, est: Estimate) -> Any:
        if est.t >= 20.0:
            raise ZeroDivisionError("injected")
        return original(self, est)

    monkeypatch.setattr(MpcController, "step", broken)
    s = _fly()
    assert s.status == "error"
    assert "ZeroDivisionError: injected" in s.reason
    assert s.faults == 1 and s.steps == 5
    _held_safely(s)


def test_a_plant_failure_is_an_error_with_the_summary_complete(
        monkeypatch: pytest.MonkeyPatch) -> None:
    original = TruthPlant.step

    def broken(self: TruthPlant, f: Any, m: Any, dt: float) -> StepResult:
        if self.state.t >= 40.0:
            raise PlantIntegrationError("truth-plant integration failed: injected")
        return original(self, f, m, dt)

    monkeypatch.setattr(TruthPlant, "step", broken)
    s = _fly()
    assert s.status == "error" and "injected" in s.reason
    assert s.steps == 10 and s.status in RUN_STATUSES
    assert s.capture["position_m"]["value"] == pytest.approx(s.docking_position_error_m)


def _degraded_plant(scn: Scenario, axis: int, remaining: float, t_fail: float) -> TruthPlant:
    """The truth plant whose body axis ``axis`` delivers only ``remaining`` of its commands
    from ``t_fail`` on (the campaign's axis failure, :class:`ActuatorErrors`)."""
    errors = ActuatorErrors(failed_axis=axis, failure_time_s=t_fail,
                            failure_remaining_fraction=remaining)
    params = dataclasses.replace(plant_parameters_from_scenario(scn), actuator_errors=errors)
    return TruthPlant(params, initial_truth_state(scn))


def _spy_thrust_bounds(monkeypatch: pytest.MonkeyPatch) -> list[Any]:
    """The thrust bounds the controller is told (every set_actuator_limits call)."""
    seen: list[Any] = []
    original = MpcController.set_actuator_limits

    def spy(self: MpcController, thrust: Any, torque: float) -> None:
        seen.append(np.array(thrust, dtype=float))
        original(self, thrust, torque)

    monkeypatch.setattr(MpcController, "set_actuator_limits", spy)
    return seen


@pytest.mark.slow
def test_a_degraded_thruster_axis_is_detected_and_the_controller_re_plans(
        monkeypatch: pytest.MonkeyPatch) -> None:
    """Axis 2 (the approach axis) drops to 20 % of its thrust at t = 40 s: the shortfall is
    detected from the applied force, counted, its gain estimated (exactly: no other actuator
    error) and compensated, the controller's bound on that axis lowered to 20 % of the
    nominal and the healthy axes' kept (one bound for all derated them all: a lost axis
    left no thrust at all); the run ends classified, outside the keep-out, with no
    exception, and the fault is reported once (the compensated axis delivers what is
    asked)."""
    seen = _spy_thrust_bounds(monkeypatch)
    scn = load_scenario(SHORT)
    s = _fly(plant=_degraded_plant(scn, 1, 0.2, 40.0))
    assert s.status in RUN_STATUSES and s.status not in ("error", "collision"), s.reason
    assert s.min_separation_m >= s.keepout_m
    thruster = [e for e in s.events if e["kind"] == "fault" and "thruster axis 2" in str(
        e["detail"])]
    assert len(thruster) == 1 and thruster[0]["t_s"] >= 40.0, thruster
    nominal = scn.servicer.max_thrust_N
    assert seen
    np.testing.assert_allclose(seen[-1], [nominal, 0.2 * nominal, nominal], rtol=1e-9)
    assert "replan" in _kinds(s)
    assert s.faults >= len(thruster)
    assert s.max_body_thrust_N <= nominal


@pytest.mark.slow
def test_a_lost_thruster_axis_keeps_the_healthy_axes(monkeypatch: pytest.MonkeyPatch) -> None:
    """Axis 2 lost at 40 s: the controller's bounds become (nominal, 0, nominal) -- not 0 on
    every axis -- without a division by zero anywhere (RuntimeWarnings are errors here), and
    the run ends classified outside the keep-out."""
    import warnings

    seen = _spy_thrust_bounds(monkeypatch)
    scn = load_scenario(SHORT)
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        s = _fly(plant=_degraded_plant(scn, 1, 0.0, 40.0))
    assert s.status in RUN_STATUSES and s.status not in ("error", "collision"), s.reason
    assert s.min_separation_m >= s.keepout_m
    nominal = scn.servicer.max_thrust_N
    assert seen and np.array_equal(seen[-1], [nominal, 0.0, nominal])
    assert any("0.1, 0, 0.1 N on body axes 1, 2, 3" in str(e["detail"]) for e in s.events
               if e["kind"] == "replan")


def test_healthy_thruster_errors_are_not_faults() -> None:
    """The default dispersions' worst healthy thrusters (3 sigma: 6 % weak on every axis,
    1.5 deg misalignment) fly the short docking without a thruster fault and dock as the
    ideal ones do: their deviation is under the detection threshold (closed_loop's
    THRUST_FAULT_FRACTION), and the feedback absorbs it."""
    scn = load_scenario(SHORT)
    errors = ActuatorErrors(thrust_scale=(0.94, 0.94, 0.94),
                            misalignment_rotvec_rad=tuple(np.deg2rad(1.5) * np.array(
                                [0.6, 0.0, 0.8])))
    params = dataclasses.replace(plant_parameters_from_scenario(scn), actuator_errors=errors)
    s = _fly(plant=TruthPlant(params, initial_truth_state(scn)))
    assert not [e for e in s.events if "thruster axis" in str(e["detail"])], s.events
    assert s.status == "point_reached", s.reason


def _stalled_plans(monkeypatch: pytest.MonkeyPatch, until_s: float) -> None:
    """Plans whose terminal slack says they miss the docking, growing, until ``until_s``,
    by a miss no actuator could remove in the time left (``miss_removal_time`` infinite:
    the lost-window rule's second condition)."""
    verdict, excess = MpcController.terminal_verdict, MpcController.terminal_excess
    removal = phases.miss_removal_time
    clock = {"t": 0.0}
    step = MpcController.step

    def tracked(self: MpcController, est: Estimate) -> Any:
        clock["t"] = est.t
        return step(self, est)

    def bad_verdict(self: MpcController, slack: Any) -> str:
        return ("plan misses the docking conditions at t_dock: injected"
                if 8.0 <= clock["t"] < until_s else verdict(self, slack))

    def bad_excess(self: MpcController, slack: Any) -> float:
        return 10.0 + clock["t"] if 8.0 <= clock["t"] < until_s else excess(self, slack)

    def bad_removal(slack: Any, ctrl: MpcController) -> float:
        return float("inf") if 8.0 <= clock["t"] < until_s else removal(slack, ctrl)

    monkeypatch.setattr(MpcController, "step", tracked)
    monkeypatch.setattr(phases, "miss_removal_time", bad_removal)
    monkeypatch.setattr(MpcController, "terminal_verdict", bad_verdict)
    monkeypatch.setattr(MpcController, "terminal_excess", bad_excess)


def test_a_lost_window_without_a_later_one_ends_in_the_safe_hold(
        monkeypatch: pytest.MonkeyPatch) -> None:
    _stalled_plans(monkeypatch, 1e9)
    s = _fly(capture_windows=0)
    limit = load_scenario(SHORT).mpc.min_horizon_intervals
    assert s.status == "safe_hold", s.reason
    assert s.reason.startswith(f"{limit} consecutive steps whose plans miss the docking")
    assert "no capture window left" in s.reason
    # the step that loses the window is not flown: the hold replaces it
    assert s.infeasible_steps == limit - 1
    _held_safely(s)


@pytest.mark.slow
def test_a_lost_synchronized_window_re_runs_the_multi_start(
        monkeypatch: pytest.MonkeyPatch) -> None:
    """Synchronized capture: the plan for the next window is searched again over every start
    of the multi-start (rolls at capture, turn directions: the attitude at the new capture
    time is another one), logged as an initial_plan event at the reschedule."""
    from mpc_docking.control import docking as controller_module

    calls: list[float] = []
    original = controller_module.solve_multistart

    def spy(*args: Any, **kwargs: Any) -> Any:
        calls.append(0.0)
        return original(*args, **kwargs)

    monkeypatch.setattr(controller_module, "solve_multistart", spy)
    _stalled_plans(monkeypatch, 48.0)
    s = run_closed_loop(load_scenario(SHORT), t_dock=T_DOCK, mode="synchronized").summary
    assert s.status in RUN_STATUSES and s.status != "error", s.reason
    re = [e for e in s.events if e["kind"] == "reschedule"]
    assert re, s.events
    plans = [e for e in s.events if e["kind"] == "initial_plan"]
    assert len(calls) == 2 and len(plans) == 2, (calls, plans)
    assert plans[1]["t_s"] == re[0]["t_s"]
    assert "re-planned for the window" in str(plans[1]["detail"])
    assert "multi-start: best of" in str(plans[1]["detail"])


@pytest.mark.slow
def test_a_lost_window_is_re_planned_to_the_next_one(monkeypatch: pytest.MonkeyPatch) -> None:
    """The plans stall (injected) for 10 steps: the run re-plans explicitly to the next
    capture window, one target rotation later (a logged ``reschedule`` event with the new
    time), and the docking points meet there."""
    _stalled_plans(monkeypatch, 48.0)
    s = _fly()
    sc = load_scenario(SHORT)
    assert sc.target.body is not None  # axisymmetric tumbler: |w| is constant
    period = 2 * np.pi / float(np.linalg.norm(sc.target.body.rate_body_radps))
    re = [e for e in s.events if e["kind"] == "reschedule"]
    # the next window, on the control grid (steps at multiples of Ts)
    t_new = TS * np.ceil((T_DOCK + period) / TS)
    assert re and f"to {t_new:.6g} s" in str(re[0]["detail"]), re
    assert s.status == "point_reached", s.reason
    assert s.t_capture_s == pytest.approx(t_new)


def _never_captured(monkeypatch: pytest.MonkeyPatch) -> None:
    """The capture criteria never hold (the docking mechanism refuses every contact)."""
    criteria = phases.truth_criteria

    def refused(*args: Any, **kwargs: Any) -> tuple[dict[str, dict[str, Any]], Any]:
        out, alignment = criteria(*args, **kwargs)
        out["position_m"] = {**out["position_m"], "met": False}
        return out, alignment

    monkeypatch.setattr(phases, "truth_criteria", refused)


def test_a_missed_capture_instant_without_a_window_left_ends_in_the_safe_hold(
        monkeypatch: pytest.MonkeyPatch) -> None:
    """The scheduled instant passes without capture: the port has moved on, so the run
    does not chase it past t_dock (the thrusters saturate and it backs away, as measured on
    an 8.5 deg/s tumbler before); with no window left it holds safely, saying why."""
    _never_captured(monkeypatch)
    s = _fly(capture_windows=0)
    assert s.status == "safe_hold", s.reason
    assert s.reason.startswith(f"no capture at t_dock = {T_DOCK:g} s (unmet: position ")
    assert "no capture window left" in s.reason
    assert s.t_final_s >= T_DOCK and not [e for e in s.events if e["kind"] == "reschedule"]
    _held_safely(s)


@pytest.mark.slow
def test_a_missed_capture_instant_is_re_planned_to_the_next_window(
        monkeypatch: pytest.MonkeyPatch) -> None:
    """With a window left, the missed instant is re-planned explicitly to the next window,
    one target rotation later (a reschedule event with the new time, the initial plan
    again); missed there too, the run holds safely: never a silent chase to a timeout."""
    _never_captured(monkeypatch)
    s = _fly(capture_windows=1)
    sc = load_scenario(SHORT)
    assert sc.target.body is not None
    period = 2 * np.pi / float(np.linalg.norm(sc.target.body.rate_body_radps))
    re = [e for e in s.events if e["kind"] == "reschedule"]
    assert len(re) == 1, s.events
    assert re[0]["t_s"] == pytest.approx(T_DOCK)
    t_new = T_DOCK + TS * np.ceil(max(period, sc.mpc.min_horizon_intervals * TS) / TS - 1e-9)
    assert f"to {t_new:.6g} s" in str(re[0]["detail"])
    assert [e for e in s.events if e["kind"] == "initial_plan"][-1]["t_s"] == pytest.approx(
        T_DOCK)
    assert s.status == "safe_hold", s.reason
    assert s.reason.startswith(f"no capture at t_dock = {t_new:g} s")
    _held_safely(s)


def test_a_timeout_ends_in_the_safe_hold(monkeypatch: pytest.MonkeyPatch) -> None:
    """No capture by t_dock + timeout: the status is timeout, and the servicer is left in
    the passively safe hold (checked in the truth plant), not wherever the chase ended."""
    _never_captured(monkeypatch)
    s = _fly(timeout_s=0.0)
    assert s.status == "timeout", s.reason
    assert s.reason.startswith(f"no capture by t = {T_DOCK:g} s (t_dock + timeout)")
    _held_safely(s)


def test_a_next_window_out_of_reach_after_a_lost_one_is_a_safe_hold_not_not_dockable(
        monkeypatch: pytest.MonkeyPatch) -> None:
    """After the run lost a window, a next window out of reach is the run's failure on a
    case that may have been dockable (IPOPT found captures at the lost window for two such
    runs): safe_hold with the certificate's reason, never not_dockable."""
    _never_captured(monkeypatch)
    reason = phases.not_dockable_reason

    def unreachable_later(est: Any, ctrl: Any, t_dock: float, *args: Any,
                          **kwargs: Any) -> str:
        return (f"docking at t = {t_dock:g} s: injected" if t_dock > T_DOCK
                else reason(est, ctrl, t_dock, *args, **kwargs))

    monkeypatch.setattr(phases, "not_dockable_reason", unreachable_later)
    s = _fly(capture_windows=1)
    assert s.status == "safe_hold", s.reason
    assert "the next window is out of reach: docking at t = " in s.reason
    assert "not_dockable" not in [e["kind"] for e in s.events]
    _held_safely(s)
