"""The phases of a docking flight and the rules that move it from one to the next.

A flight (:func:`~mpc_docking.sim.flight.manager.fly`) is a sequence of phases (with
``[navigation] mode = "filter"`` first an observation hold while the filter converges,
:mod:`~mpc_docking.sim.flight.observation`, which may end ``not_dockable``)::

    initial plan --> approach --> final approach --> capture check --> docked / point_reached
         |              |              |                  |
         |              +-- window lost (no progress) --> reschedule --> approach ...
         |                                                |
         +---------- not dockable / no plan / faults ---> safe hold --> safe_hold, collision
                                                                       not_dockable, timeout

* **initial plan** (:func:`initial_plan`): the first estimate, the necessary conditions of
  the scheduled capture (:func:`~mpc_docking.sim.dockability.not_dockable_reason`: else
  ``not_dockable``), the controller's initial plan (the synchronized multi-start, or a given
  plan); a failed plan goes to the next capture window;
* **approach** and **final approach** (:func:`control_step`, :func:`flight_phase`): one
  control step per period.  In the approach (more than ``min_horizon_intervals`` periods to
  go) a run of plans that miss the docking conditions loses the window when neither their
  observed progress nor what the actuators can still deliver removes the miss in the time
  left (:func:`window_lost`); in the final approach the controller flies on whatever it has;
* **capture check** (:func:`capture_check`): after every step, in the truth plant: contact
  (position and velocity) and, in synchronized mode, every other criterion;
* **reschedule** (:func:`reschedule`): the next capture window (one target rotation later,
  within the approach time) with a new initial plan, while windows last;
* **safe hold** (:func:`~mpc_docking.sim.flight.safe_hold.fly_safe_hold`): where every
  abort ends (:class:`~mpc_docking.sim.flight.state.FlightAbort`: its status and reason).

The loop that strings them together is :mod:`mpc_docking.sim.flight.manager`.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from mpc_docking.control.base import ControlStep
from mpc_docking.control.docking import MpcController
from mpc_docking.errors import MpcDockingError
from mpc_docking.guidance.docking import corridor_margin_deg
from mpc_docking.nav.estimate import Estimate
from mpc_docking.scenario import Capture
from mpc_docking.sim.capture import truth_criteria, truth_port_axis
from mpc_docking.sim.dockability import (
    dockability_figures,
    dockability_note,
    not_dockable_reason,
    window_gap,
)
from mpc_docking.sim.flight.options import COLLISION_TOLERANCE_M, FlightOptions
from mpc_docking.sim.flight.records import FloatArray, RunStatus, initial_plan_figures
from mpc_docking.sim.flight.state import FlightAbort, FlightState
from mpc_docking.sim.interface import Plant, PlantStep
from mpc_docking.util.progress import ProgressEvent

FlightPhase = Literal["approach", "final_approach"]
"""The phase of a control step (:func:`flight_phase`)."""
Outcome = tuple[RunStatus, str]
"""How a flight ends: its status and the reason."""


@dataclass
class Flight:
    """One docking in flight: its state, options, controller and plant, and the capture
    window it is flying (the deadline, the windows left, the run of plans without
    progress, the fallbacks in a row)."""

    state: FlightState
    options: FlightOptions
    ctrl: MpcController
    plant: Plant
    mode: str
    nav_sigma: tuple[float, float]
    """1-sigma navigation position (m) and velocity (m/s) errors of the necessary
    conditions (0 without navigation noise)."""
    t_dock: float
    """The docking time scheduled at the start of the approach (a control instant; shifted
    by an observation hold), s."""
    deadline: float
    """End of the current window's attempt: its docking time plus the timeout, s."""
    windows_left: int
    max_fallbacks: int
    max_infeasible: int
    progress: Callable[[ProgressEvent], None] | None = None
    records: list[dict[str, FloatArray]] = field(default_factory=list)
    """The recorded subproblems (``record_subproblems``)."""
    record_step: list[int] = field(default_factory=list)
    """The control step each recorded subproblem belongs to."""
    streak: list[float] = field(default_factory=list)
    """slack/tolerance of the consecutive steps whose plans miss the docking conditions."""
    fallbacks_in_row: int = 0
    t_capture: float | None = None

    @property
    def capture(self) -> Capture:
        return self.state.scenario.capture

    @property
    def Ts(self) -> float:
        return self.state.Ts

    def not_dockable(self, est: Estimate, t_dock: float) -> str:
        """Why a docking at ``t_dock`` cannot be flown from ``est`` (empty: it may be)."""
        return not_dockable_reason(est, self.ctrl, t_dock, self.mode, self.capture,
                                   self.nav_sigma, thrust_axes_N=self.state.thrust_axes)


def plan_detail(ctrl: MpcController) -> str:
    """How the controller's last initial plan was found (synchronized: the multi-start)."""
    ms = ctrl.multistart
    if ctrl.mode != "synchronized" or ms is None or ms.best_start is None:
        return ""
    return (f" (multi-start: best of {len(ms.outcomes)} starts, {ms.best_start.label}, "
            f"{ms.iterations} SCP iterations)")


# --------------------------------------------------------------------------------------
# initial plan and reschedule


def initial_plan(f: Flight, est: Estimate | None = None) -> Estimate:
    """The first phase: estimate (``est``, else navigation's), necessary conditions, the
    initial plan (or the next window when it fails); returns the estimate the first control
    step flies from.  Raises :class:`FlightAbort` (not_dockable, safe_hold)."""
    fl, ctrl = f.state, f.ctrl
    if est is None:
        est = fl.estimate(f.options.max_navigation_outage_s)
    fl.dockability = dockability_figures(est, ctrl, ctrl.t_dock)
    verdict = f.not_dockable(est, ctrl.t_dock)
    if verdict:
        fl.event(est.t, "not_dockable", verdict)
        raise FlightAbort("not_dockable", verdict)
    plan_wall: float | None = None
    plan_cpu = 0.0
    if ctrl.has_plan and ctrl.plan_times is not None:  # start_from: a given plan
        fl.event(est.t, "initial_plan", f"given plan to {ctrl.plan_times[-1]:g} s "
                                        f"({ctrl.plan_times.size - 1} intervals), "
                                        f"flown to t_dock = {ctrl.t_dock:g} s")
    else:
        w0, c0 = time.perf_counter(), time.thread_time()
        try:
            ctrl.initialize(est)
            plan_wall, plan_cpu = time.perf_counter() - w0, time.thread_time() - c0
            fl.event(est.t, "initial_plan", f"plan to t_dock = {ctrl.t_dock:g} s"
                                            f"{plan_detail(ctrl)} in "
                                            f"{plan_wall:.2f} s")
        except MpcDockingError as exc:
            fl.faults += 1
            fl.event(est.t, "initial_plan", f"failed: {exc}")
            text = str(exc)
            text = (text if text.startswith("no usable initial plan")
                    else f"no usable initial plan: {text}")
            note = dockability_note(fl.dockability, f.mode)
            if f.windows_left <= 0:
                raise FlightAbort("safe_hold", text + note) from None
            # as after a lost window: the next capture window, planned afresh
            try:
                reschedule(f, est, f"{text} (for t_dock = {ctrl.t_dock:g} s)")
            except FlightAbort as hold:
                raise FlightAbort(hold.status, hold.reason + note) from None
    # the plan flown from (given, computed, or the next window's): its figures
    plan0 = ctrl.current_plan
    assert plan0 is not None and ctrl.plan_times is not None
    fl.initial_plan = initial_plan_figures(ctrl, plan0, ctrl.plan_times)
    if plan_wall is not None:
        fl.initial_plan |= {"wall_time_s": plan_wall, "compute_time_s": plan_cpu}
    return est


def reschedule(f: Flight, est: Estimate, lost: str) -> None:
    """Re-plan to the next capture window (:func:`~mpc_docking.sim.dockability.window_gap`
    after the scheduled time, the multi-start again), or raise :class:`FlightAbort` for the
    safe hold: no window left, the next one out of reach, or no plan for it."""
    fl, ctrl, Ts = f.state, f.ctrl, f.Ts
    if f.windows_left <= 0:
        raise FlightAbort("safe_hold", lost + "; no capture window left")
    w_t = float(np.linalg.norm(est.xa_target[:3]))
    period = 2.0 * math.pi / w_t if w_t > 0.0 else math.inf
    min_gap = ctrl.settings.min_horizon_intervals * Ts
    gap = window_gap(w_t, f.t_dock, min_gap)
    t_new = max(ctrl.t_dock, est.t) + gap
    t_new = est.t + Ts * math.ceil((t_new - est.t) / Ts - 1e-9)  # a control instant
    verdict = f.not_dockable(est, t_new)
    if verdict:  # the run lost a window of a case that may have been dockable:
        # not "not_dockable" (campaign --check-not-dockable refuted such runs)
        raise FlightAbort("safe_hold", f"{lost}; the next window is out of reach: {verdict}")
    f.windows_left -= 1
    ctrl.reschedule(est.t, t_new, lost + f"; next capture window {gap:.4g} s later (one "
                    f"target rotation 2 pi / |w_T| = {period:.4g} s, within [{min_gap:g}, "
                    f"{f.t_dock:g}] s)")
    w0 = time.perf_counter()
    try:
        ctrl.initialize(est)
    except MpcDockingError as exc:
        fl.drain_controller_events()  # the reschedule, before the hold's event
        raise FlightAbort("safe_hold", f"{lost}; no plan for the window at {t_new:g} s: "
                                       f"{exc}") from None
    fl.drain_controller_events()
    fl.event(est.t, "initial_plan", f"re-planned for the window at {t_new:g} s"
                                    f"{plan_detail(ctrl)} in {time.perf_counter() - w0:.2f} s")
    f.deadline = max(f.deadline, t_new + f.options.timeout_s)
    f.streak = []


def window_passed(f: Flight, est: Estimate) -> bool:
    """Whether the scheduled instant passed without capture (less than a period left)."""
    return f.ctrl.t_dock - est.t < f.Ts * (1.0 - 1e-9)


def missed_window(f: Flight, est: Estimate) -> None:
    """The scheduled instant passed without capture: the port has moved on (chasing it past
    t_dock with a few-interval horizon saturates the thrusters and backs away), so the next
    window (:func:`reschedule`) or the hold."""
    crit, _ = truth_criteria(f.plant.truth, f.state.params, f.capture, f.mode)
    unmet = {k: c for k, c in crit.items() if c["required"] and not c["met"]}
    reschedule(f, est, f"no capture at t_dock = {f.ctrl.t_dock:g} s (unmet: "
                       f"{criteria_words(unmet) or 'none'})")


# --------------------------------------------------------------------------------------
# approach and final approach


def flight_phase(time_left_s: float, min_horizon_intervals: int, Ts: float) -> FlightPhase:
    """``approach`` while more than ``min_horizon_intervals`` control periods are left to
    the scheduled docking, then ``final_approach``."""
    return "approach" if time_left_s > min_horizon_intervals * Ts else "final_approach"


def miss_removal_time(slack: FloatArray, ctrl: MpcController) -> float:
    """The shortest time the actuators could remove a plan's terminal miss ``slack``
    (position m, velocity m/s; synchronized also the port-axis sum and the rate difference,
    rad/s), s: what the approach and the spin-up can still deliver.

    Bang-bang bounds with every axis at its bound together (so a lower bound on any
    maneuver's time, a necessary condition): translation ``2 sqrt(|e_p| / a) + |e_v| / a``
    with ``a = |F_max| / M`` (``|F_max|`` the norm of the per-axis thrust box); rotation
    ``2 sqrt(theta / alpha) + |e_w| / alpha`` with ``theta = 2 asin(|e_axis| / 2)`` the
    port-axis misalignment and ``alpha = sqrt(3) m_max / J_min``; the larger of the two
    (thrusters and torquers work at once).  Infinite for a zero bound and a miss."""
    m = ctrl.model
    e = np.asarray(slack, dtype=float)
    thrust = float(np.linalg.norm(np.broadcast_to(np.asarray(m.max_thrust_N, dtype=float), 3)))
    a = thrust / m.mass_kg
    alpha = math.sqrt(3.0) * m.max_torque_Nm / float(np.min(m.inertia_servicer))

    def bang(distance: float, speed: float, accel: float) -> float:
        if distance <= 0.0 and speed <= 0.0:
            return 0.0
        return math.inf if accel <= 0.0 else 2.0 * math.sqrt(distance / accel) + speed / accel

    t = bang(float(np.linalg.norm(e[0:3])), float(np.linalg.norm(e[3:6])), a)
    if e.size >= 12:
        theta = 2.0 * math.asin(min(float(np.linalg.norm(e[6:9])) / 2.0, 1.0))
        t = max(t, bang(theta, float(np.linalg.norm(e[9:12])), alpha))
    return t


def window_lost(streak: list[float], max_infeasible: int, phase: FlightPhase, *,
                time_left_s: float, removal_s: float, period_s: float,
                margin: float = 1.0) -> bool:
    """The approach's rule for a lost window: progress measured against what can still be
    delivered, not a count of steps.

    ``streak``: slack/tolerance of the consecutive plans that missed the docking conditions
    (each above 1).  After at least ``max_infeasible`` of them, the window is lost when both

    * the observed progress does not suffice: at the rate the last ``max_infeasible`` plans
      reduced it (per ``period_s``), the excess would not reach 1 within ``time_left_s``
      (no decrease: never); and
    * the actuators cannot remove the last plan's miss either: ``time_left_s <= margin *
      removal_s`` (:func:`miss_removal_time`, a lower bound on the time that needs).

    So a plateau while the servicer spins up (the real-time SCP's plans improve only once
    the rates come near the target's) keeps the window as long as the bound says the time
    left suffices.  Never in the final approach.
    """
    if phase != "approach" or len(streak) < max_infeasible:
        return False
    recent = streak[-max_infeasible:]
    decrease = recent[0] - recent[-1]
    if decrease > 0.0:
        rate = decrease / (max(max_infeasible - 1, 1) * period_s)
        if (recent[-1] - 1.0) / rate <= time_left_s:
            return False  # observed progress suffices
    return time_left_s <= margin * removal_s


@dataclass(frozen=True)
class StepOutcome:
    """What one control step led to."""

    result: PlantStep
    end: Outcome | None = None
    """The flight ended in this step (collision, docked, point_reached)."""
    next_estimate: Estimate | None = None
    """An estimate the next step flies from (taken after a thruster degradation)."""


def control_step(f: Flight, est: Estimate) -> StepOutcome:
    """One control period of the approach or the final approach: the controller's step, its
    faults (non-finite command, fallbacks in a row), the lost-window rule, the plant step,
    a degraded thruster's re-check, the collision and the capture check.  Raises
    :class:`FlightAbort` for the safe hold."""
    fl, ctrl, Ts = f.state, f.ctrl, f.Ts
    n_records = len(f.records)
    step = ctrl.step(est)
    f.record_step += [len(fl.steps)] * (len(f.records) - n_records)
    fl.drain_controller_events()
    if not (np.all(np.isfinite(step.force_lvlh)) and np.all(np.isfinite(step.torque_body))):
        fl.fault(est.t, "controller: non-finite command")
        raise FlightAbort("safe_hold", f"non-finite command at t = {est.t:g} s")
    _count_fallbacks(f, step, est)
    excess = ctrl.terminal_excess(step.terminal_slack)
    if step.status == "infeasible":
        f.streak.append(excess)
    elif step.status == "ok":
        f.streak = []
    time_left = ctrl.t_dock - est.t
    phase = flight_phase(time_left, ctrl.settings.min_horizon_intervals, Ts)
    removal = (miss_removal_time(step.terminal_slack, ctrl) if step.status == "infeasible"
               else 0.0)
    if window_lost(f.streak, f.max_infeasible, phase, time_left_s=time_left,
                   removal_s=removal, period_s=Ts, margin=f.options.lost_window_margin):
        lost = (f"{len(f.streak)} consecutive steps whose plans miss the docking at "
                f"t_dock = {ctrl.t_dock:g} s without progress enough (slack/tolerance "
                f"{f.streak[-f.max_infeasible]:.3g} -> {f.streak[-1]:.3g}), and the "
                f"{time_left:.4g} s left are within {f.options.lost_window_margin:g} x the "
                f"{removal:.4g} s the actuators need at least to remove the miss "
                f"({step.reason})")
        reschedule(f, est, lost)
    res = fl.apply(step.force_lvlh, step.torque_body, est, row=_log_row(f, step))
    fl.steps.append(step)
    fl.last_step = step
    if f.progress is not None:
        f.progress(ProgressEvent(
            "closed_loop", len(fl.steps), math.ceil(ctrl.t_dock / Ts - 1e-9),
            float(res.truth.t), sum(s.status == "fallback" for s in fl.steps)))
    _corridor_margin(f, res, step)
    after = _degraded_thrusters(f, res)
    end = capture_check(f, res)
    return StepOutcome(res, end, after)


def _count_fallbacks(f: Flight, step: ControlStep, est: Estimate) -> None:
    """A fallback step is a fault; more than ``max_fallbacks`` in a row, the safe hold."""
    if step.status == "fallback":
        f.fallbacks_in_row += 1
        f.state.fault(est.t, f"fallback: {step.reason}")
        if f.fallbacks_in_row > f.max_fallbacks:
            raise FlightAbort("safe_hold", f"{f.fallbacks_in_row} consecutive fallback steps "
                                           f"(last: {step.reason})")
    else:
        f.fallbacks_in_row = 0


def _log_row(f: Flight, step: ControlStep) -> dict[str, object]:
    row: dict[str, object] = dict(
        status=step.status, reason=step.reason, scp_iterations=step.scp_iterations,
        solve_time_s=step.solve_time_s, step_time_s=step.step_time_s,
        compute_time_s=step.compute_time_s,
        t_dock=step.t_dock, terminal_slack=step.terminal_slack,
        keepout_slack_m=step.keepout_slack_m)
    if f.ctrl.corridor is not None:  # the margin at the end of the step: filled after it
        row |= dict(corridor_margin_deg=float("nan"), corridor_slack_m=step.corridor_slack_m)
    return row


def _corridor_margin(f: Flight, res: PlantStep, step: ControlStep) -> None:
    """The truth's corridor margin at the end of the step, when the corridor is active."""
    cor = f.ctrl.corridor
    if cor is None:
        return
    st = res.truth
    if bool(cor.active(np.array([st.t]), step.t_dock)[0]):
        f.state.log.rows[-1]["corridor_margin_deg"] = float(corridor_margin_deg(
            res.relative[:3], truth_port_axis(st, f.state.params), cor.half_angle_deg))


def _degraded_thrusters(f: Flight, res: PlantStep) -> Estimate | None:
    """After a thruster axis degraded (outside the keep-out): the docking re-checked with the
    new bounds (:class:`FlightAbort` ``not_dockable`` when out of reach); returns the estimate
    taken for it, which the next step flies from."""
    fl = f.state
    if not (fl.actuators_changed and res.min_separation_m >= fl.params.keepout_radius_m):
        return None
    fl.actuators_changed = False
    after = fl.estimate(f.options.max_navigation_outage_s)
    verdict = f.not_dockable(after, f.ctrl.t_dock)
    if verdict:
        fl.event(after.t, "not_dockable", verdict)
        raise FlightAbort("not_dockable", "with the degraded thrusters: " + verdict)
    return after


# --------------------------------------------------------------------------------------
# capture check and timeout


def capture_check(f: Flight, res: PlantStep) -> Outcome | None:
    """After a step, in the truth plant: a collision (the keep-out violated beyond
    :data:`~mpc_docking.sim.flight.options.COLLISION_TOLERANCE_M`), or the capture
    (:func:`capture_verdict`); None while the flight goes on."""
    fl, p = f.state, f.state.params
    if res.min_separation_m < p.keepout_radius_m - COLLISION_TOLERANCE_M:
        reason = f"separation {res.min_separation_m:.6f} m"
        fl.event(float(res.truth.t), "collision", reason)
        fl.end_state = res.truth
        return "collision", reason
    crit, _ = truth_criteria(res.truth, p, f.capture, f.mode)
    verdict = capture_verdict(crit)
    if verdict is not None:
        f.t_capture = float(res.truth.t)
        fl.end_state = res.truth
        fl.event(f.t_capture, "capture", f"{verdict[0]}: {verdict[1]}")
    return verdict


def capture_verdict(crit: dict[str, dict[str, float | bool]]) -> Outcome | None:
    """``docked`` when every criterion holds; ``point_reached`` (point mode) when the ones
    the mode requires -- the docking points' position and velocity, whole and split -- hold
    and others do not (the reason names them); None otherwise (no contact yet, or
    synchronized without every criterion)."""
    if not all(c["met"] for c in crit.values() if c["required"]):
        return None
    unmet = {k: c for k, c in crit.items() if not c["met"]}
    if not unmet:
        return "docked", f"all {len(crit)} capture criteria hold"
    return "point_reached", ("docking points matched in position and velocity; not required "
                             f"in point mode and not met: {criteria_words(unmet)}")


def criteria_words(crit: dict[str, dict[str, float | bool]]) -> str:
    """``name value unit (tolerance t unit)`` of each criterion, comma-separated."""
    units = {"deg": "deg", "degps": "deg/s", "m": "m", "mps": "m/s"}

    def say(key: str, c: dict[str, float | bool]) -> str:
        name, unit = key.rsplit("_", 1)
        u = units.get(unit, unit)
        return f"{name} {float(c['value']):.3g} {u} (tolerance {float(c['tolerance']):g} {u})"

    return ", ".join(say(k, c) for k, c in crit.items())


def timeout(f: Flight) -> Outcome:
    """No capture by the deadline: the criteria the mode requires that were not met."""
    truth, p = f.plant.truth, f.state.params
    unmet = [k for k, c in truth_criteria(truth, p, f.capture, f.mode)[0].items()
             if c["required"] and not c["met"]]
    f.state.end_state = truth
    return "timeout", (f"no capture by t = {f.deadline:g} s (t_dock + timeout); unmet: "
                       f"{', '.join(unmet) or 'none'}")
