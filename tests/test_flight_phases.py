"""The flight's phases one by one (mpc_docking.sim.flight.phases), each on a stand-in of what
it reads of the flight, and the options' validation; the whole flight is flown in
test_closed_loop.py, test_faults.py and test_sync_closed_loop.py."""

from __future__ import annotations

import math
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from mpc_docking.errors import MpcDockingError
from mpc_docking.nav.estimate import Estimate
from mpc_docking.sim.flight import FlightOptions, phases
from mpc_docking.sim.flight.state import FlightAbort


def _criteria(mode: str = "synchronized", **met: bool) -> dict[str, dict[str, float | bool]]:
    """Criteria as capture_criteria writes them: the attitude ones required only
    synchronized; each met unless ``name=False``."""
    names = ("position_m", "velocity_mps", "attitude_deg", "rate_degps", "roll_deg",
             "axial_m", "lateral_m", "closing_mps", "lateral_velocity_mps")
    attitude = ("attitude_deg", "rate_degps", "roll_deg")
    return {n: {"value": 0.3 if not met.get(n, True) else 0.0, "tolerance": 0.1,
                "required": mode == "synchronized" or n not in attitude,
                "met": met.get(n, True)} for n in names}


# --------------------------------------------------------------------------------------
# approach, final approach and the lost-window rule


@given(st.floats(0.0, 100.0), st.integers(1, 30), st.floats(0.1, 10.0))
def test_the_final_approach_is_the_last_min_horizon_periods(left: float, n: int,
                                                            Ts: float) -> None:
    phase = phases.flight_phase(left, n, Ts)
    assert phase == ("approach" if left > n * Ts else "final_approach")


def test_a_window_is_lost_only_in_the_approach_and_only_without_progress() -> None:
    """Without time for the actuators to remove the miss (``removal_s`` above the time
    left), the old rule: a run without progress loses the window."""
    kw = dict(time_left_s=100.0, removal_s=math.inf, period_s=2.0)
    stuck = [2.0, 2.1, 2.0, 2.5]
    assert phases.window_lost(stuck, 3, "approach", **kw)  # 2.5 is no better than 2.1
    assert not phases.window_lost(stuck, 3, "final_approach", **kw)
    assert not phases.window_lost([3.0, 2.0, 1.5], 3, "approach", **kw)  # 1.5 in 2 s left
    assert not phases.window_lost([5.0, 5.0], 3, "approach", **kw)  # too short a run
    assert phases.window_lost([5.0, 5.0, 5.0], 3, "approach", **kw)  # equal: no progress


def test_progress_too_slow_for_the_time_left_loses_the_window() -> None:
    """0.1 per 2 s from 5: 1 reached in 80 s; with 60 s left (and no time for the
    actuators) lost, with 100 s left kept."""
    slow = [5.2, 5.1, 5.0]
    assert phases.window_lost(slow, 3, "approach", time_left_s=60.0, removal_s=math.inf,
                              period_s=2.0)
    assert not phases.window_lost(slow, 3, "approach", time_left_s=100.0,
                                  removal_s=math.inf, period_s=2.0)


def test_a_slow_spin_up_keeps_its_window_while_the_actuators_have_time() -> None:
    """Issue 29: 10 plans without progress 54 s into a 600 s approach (a slack plateau while
    the servicer spins up) lost the window under the old rule (10 steps, no decrease); the
    miss needs at least ``removal_s`` = 175 s (say) of torque, 546 s are left:
    kept until the time left comes within the bound, then lost."""
    plateau = [3.1, 3.0, 3.2, 3.0, 3.1, 3.1, 3.2, 3.0, 3.1, 3.2]
    assert not plateau[-1] < plateau[-10]  # the old rule's verdict: no progress, lost
    assert not phases.window_lost(plateau, 10, "approach", time_left_s=546.0,
                                  removal_s=175.0, period_s=2.0)
    assert phases.window_lost(plateau, 10, "approach", time_left_s=170.0, removal_s=175.0,
                              period_s=2.0)
    assert phases.window_lost(plateau, 10, "approach", time_left_s=300.0, removal_s=175.0,
                              period_s=2.0, margin=2.0)  # a larger margin gives up earlier


# --------------------------------------------------------------------------------------
# capture check


def test_capture_verdicts() -> None:
    assert phases.capture_verdict(_criteria()) == ("docked", "all 9 capture criteria hold")
    # synchronized: contact without the alignment (or the clocking) is no capture yet
    assert phases.capture_verdict(_criteria(attitude_deg=False)) is None
    assert phases.capture_verdict(_criteria(roll_deg=False)) is None
    status, reason = phases.capture_verdict(_criteria("point", rate_degps=False,
                                                      roll_deg=False)) or ("", "")
    assert status == "point_reached" and "rate 0.3 deg/s (tolerance 0.1 deg/s)" in reason
    assert "roll 0.3 deg" in reason and "not required in point mode" in reason
    for missing in ("position_m", "velocity_mps", "axial_m", "lateral_velocity_mps"):
        assert phases.capture_verdict(_criteria("point", **{missing: False})) is None


# --------------------------------------------------------------------------------------
# reschedule (the next capture window)


class _Ctrl:
    def __init__(self, fail: bool = False) -> None:
        self.t_dock = 100.0
        self.settings = SimpleNamespace(min_horizon_intervals=10)
        self.fail = fail
        self.rescheduled: list[tuple[float, float]] = []
        self.initialized = 0
        self.mode = "point"
        self.multistart = None

    def reschedule(self, t: float, t_dock: float, reason: str) -> None:
        self.rescheduled.append((t, t_dock))
        self.t_dock = t_dock

    def initialize(self, est: Estimate) -> None:
        self.initialized += 1
        if self.fail:
            raise MpcDockingError("the multi-start found nothing")


class _State:
    Ts = 2.0

    def __init__(self) -> None:
        self.events: list[tuple[float, str, str]] = []

    def drain_controller_events(self) -> None:
        pass

    def event(self, t: float, kind: str, detail: str) -> None:
        self.events.append((t, kind, detail))


def _flight(*, windows: int = 1, verdict: str = "", fail: bool = False) -> Any:
    f = SimpleNamespace(state=_State(), ctrl=_Ctrl(fail), t_dock=100.0, deadline=160.0,
                        windows_left=windows, streak=[1.0, 2.0],
                        options=SimpleNamespace(timeout_s=60.0), Ts=2.0)
    f.not_dockable = lambda est, t: verdict
    return f


def _est(t: float = 40.0, rate: float = 0.05) -> Estimate:
    return Estimate(t=t, x=np.zeros(6), xa_servicer=np.r_[0, 0, 0, 0, 0, 0, 1.0],
                    xa_target=np.r_[0, 0, rate, 0, 0, 0, 1.0])


def test_reschedule_flies_the_next_window_on_a_control_instant() -> None:
    f = _flight()
    phases.reschedule(f, _est(), "lost")
    gap = 2.0 * math.pi / 0.05  # one target rotation (126 s), within the approach time 100 s?
    gap = max(min(gap, 100.0), 20.0)
    t_new = f.ctrl.rescheduled[0][1]
    assert t_new >= 100.0 + gap - 1e-9 and ((t_new - 40.0) / 2.0) % 1.0 == pytest.approx(0.0)
    assert f.windows_left == 0 and f.streak == [] and f.deadline == t_new + 60.0
    assert f.ctrl.initialized == 1 and f.state.events[-1][1] == "initial_plan"


def test_reschedule_holds_without_a_window_an_unreachable_one_or_a_plan() -> None:
    with pytest.raises(FlightAbort, match="no capture window left") as hold:
        phases.reschedule(_flight(windows=0), _est(), "lost")
    assert hold.value.status == "safe_hold"
    with pytest.raises(FlightAbort, match="next window is out of reach: too far") as hold:
        phases.reschedule(_flight(verdict="too far"), _est(), "lost")
    assert hold.value.status == "safe_hold"  # not not_dockable: this window was lost
    f = _flight(fail=True)
    with pytest.raises(FlightAbort, match="no plan for the window"):
        phases.reschedule(f, _est(), "lost")
    assert f.windows_left == 0  # the window was spent


# --------------------------------------------------------------------------------------
# options


def test_flight_options_are_validated() -> None:
    FlightOptions(t_dock=420.0)
    for bad in (dict(thrust_fault_fraction=0.0), dict(thrust_fault_fraction=1.0),
                dict(mode="docked"), dict(max_navigation_outage_s=-1.0),
                dict(max_navigation_outage_s=math.inf), dict(capture_windows=-1),
                dict(infeasible_steps=0), dict(max_consecutive_fallbacks=0)):
        with pytest.raises(ValueError):
            FlightOptions(t_dock=420.0, **bad)  # type: ignore[arg-type]
    with pytest.raises(TypeError):
        FlightOptions(t_dock=420.0, tdock=1.0)  # type: ignore[call-arg]


def test_miss_removal_time_is_the_bang_bang_bound() -> None:
    """Translation ``2 sqrt(d / a) + v / a`` with ``a = |F| / M``; rotation with
    ``alpha = sqrt(3) m_max / J_min`` and the port-axis angle ``2 asin(|e| / 2)``; the
    larger of the two; no thrust and a miss: never."""
    from types import SimpleNamespace
    model = SimpleNamespace(mass_kg=100.0, max_thrust_N=np.array([1.0, 2.0, 2.0]),
                            max_torque_Nm=1.0, inertia_servicer=np.array([1000.0, 2000.0,
                                                                          1000.0]))
    ctrl = SimpleNamespace(model=model)
    a = 3.0 / 100.0  # |(1, 2, 2)| N / 100 kg
    e = np.zeros(12)
    e[0], e[4] = 0.3, 0.06
    assert phases.miss_removal_time(e, ctrl) == pytest.approx(  # type: ignore[arg-type]
        2.0 * math.sqrt(0.3 / a) + 0.06 / a)
    e[6:9] = [2.0 * math.sin(0.5), 0.0, 0.0]  # the port axes 1 rad apart
    e[11] = 0.0873
    alpha = math.sqrt(3.0) / 1000.0
    assert phases.miss_removal_time(e, ctrl) == pytest.approx(  # type: ignore[arg-type]
        2.0 * math.sqrt(1.0 / alpha) + 0.0873 / alpha)
    model.max_thrust_N = 0.0
    assert phases.miss_removal_time(e[:6], ctrl) == math.inf  # type: ignore[arg-type]
    assert phases.miss_removal_time(np.zeros(6), ctrl) == 0.0  # type: ignore[arg-type]
