"""Closed-loop docking and rendezvous: the MPC flying the nonlinear truth plant.

Each control period: navigation estimates the state from the truth (optionally noisy), the
controller computes a command, the truth plant integrates the held (and hardware-clipped)
command over ``Ts``.  A docking run ends with one of these statuses (``RunSummary.status``),
always with a ``reason``:

* ``docked``: at contact, in the *truth* plant, all four capture tolerances of the scenario
  hold: docking-point position and velocity, port misalignment and angular-rate mismatch;
* ``point_reached`` (point mode only): the docking points met in position and velocity, but
  the ports were not aligned or the rates not matched -- not required in point mode (the
  reason gives both values); a docking mechanism would not have captured;
* ``not_dockable``: before the final approach, a necessary condition of the capture failed
  (:func:`not_dockable_reason`: the capture state out of reach with the thrust box, or the
  target's angular momentum out of reach with the torque box), or after a thruster axis
  degraded; then the safe hold.  A next window out of reach after a lost one is a
  ``safe_hold`` (the run missed a case that may have been dockable);
* ``safe_hold``: aborted to the passively safe hold (:func:`~mpc_docking.sim.safety.
  design_safe_hold`, its coast checked over one orbit in the truth plant): no usable
  initial plan, no capture window left, repeated fallbacks, a navigation outage, ...;
* ``collision``: the truth CoM separation dropped below the keep-out radius (checked on the
  dense output of every step, and of the safe-hold coast) by more than
  ``COLLISION_TOLERANCE_M``;
* ``timeout``: no capture by ``t_dock + timeout_s`` (the last capture window's); then the
  safe hold.  A scheduled instant that passes without capture is a lost window (the next
  one, one target rotation later, is planned with the multi-start while ``capture_windows``
  last; then the safe hold), so a run normally ends before its timeout;
* ``error``: the controller or the plant raised (the exception in the reason); after a
  controller error the safe hold is still flown.

``RunSummary.capture`` holds the four criteria (value, tolerance, required, met) at contact
or at the end of the docking attempt (the abort instant before a safe hold);
``RunSummary.events`` the run's events (``initial_plan``, ``reschedule``, ``replan``,
``fault``, ``not_dockable``, ``safe_hold``, ``capture``, ``collision``) and
``RunSummary.faults`` the number of faults (fallbacks, rejected or missing estimates,
thruster shortfalls, exceptions).  Faults handled: a solver failure or a step over its time
budget (the previous plan's control, then the safe hold after
``max_consecutive_fallbacks``), a non-finite or missing navigation estimate (the last good
one propagated, up to ``max_navigation_outage_s``), a thruster axis that delivers less than
commanded (detected from the applied force; the controller's bound is lowered and it
re-plans).

:func:`run_rendezvous_closed_loop` flies a dof-3 rendezvous (Bevilacqua et al. 2008) with
:class:`~mpc_docking.control.rendezvous.RendezvousController` against the same plant in its
attitude-held mode, to the fixed final time; it ends as

* ``captured``: at tf the truth position and velocity errors to the required final state
  are inside the scenario's capture tolerances (there are no docking ports in dof 3);
* ``missed``: they are not;
* ``aborted``: the plant or the controller raised.
"""

from __future__ import annotations

import contextlib
import gc
import math
import time
from collections.abc import Callable, Iterator
from dataclasses import asdict, dataclass, field
from typing import Literal, get_args

import numpy as np
from numpy.typing import NDArray

from mpc_docking.control.base import ControlStep
from mpc_docking.control.docking import MpcController
from mpc_docking.control.rendezvous import RENDEZVOUS_HORIZON_INTERVALS, RendezvousController
from mpc_docking.errors import MpcDockingError
from mpc_docking.guidance.docking import CorridorSettings, corridor_margin_deg
from mpc_docking.guidance.rendezvous import RENDEZVOUS_COSTS, RendezvousCost
from mpc_docking.models.attitude import rotation_matrix
from mpc_docking.models.hcw import hcw_discrete
from mpc_docking.nav.estimate import Estimate
from mpc_docking.nav.navigator import Navigator
from mpc_docking.opt.scp import Trajectory
from mpc_docking.opt.solvers import SolverName, mpc_solver, require_solver
from mpc_docking.opt.threads import single_blas_thread
from mpc_docking.scenario import Capture, Scenario
from mpc_docking.sim.interface import Plant, PlantStep, PlantTruth, docking_errors_lvlh
from mpc_docking.sim.plant import (
    PlantIntegrationError,
    TruthPlant,
    initial_truth_state,
    plant_parameters_from_scenario,
)
from mpc_docking.sim.plants import make_plant
from mpc_docking.sim.safety import (
    HOLD_ORBITS,
    design_safe_hold,
    momentum_reason,
    translation_reason,
)
from mpc_docking.util.progress import ProgressEvent

FloatArray = NDArray[np.float64]
RunStatus = Literal["docked", "point_reached", "not_dockable", "safe_hold", "collision",
                    "timeout", "error"]
RUN_STATUSES: tuple[str, ...] = get_args(RunStatus)
"""Every docking-run status (see the module docstring)."""


@contextlib.contextmanager
def steady_collector() -> Iterator[None]:
    """Keep the garbage collector's full collections off the objects alive when a flight
    starts (:func:`gc.freeze`; unfrozen when it ends, so nothing is kept beyond it).

    The modules a run imports (numba, scipy, cvxpy, matplotlib) hold about 200 000 objects,
    and a full collection scans them all: measured, a 0.13 s pause inside one control step
    whose median is 11 ms.  Frozen, a collection scans only what the flight made.  Left as
    it is when someone else froze the heap already (their freeze is theirs to undo).
    """
    if gc.get_freeze_count():
        yield
        return
    gc.freeze()
    try:
        yield
    finally:
        gc.unfreeze()


def success_status(mode: str | None) -> RunStatus:
    """The status a run of ``mode`` succeeds with: ``point_reached`` in point mode (its
    terminal condition: the docking points only), ``docked`` otherwise (every capture
    tolerance held)."""
    return "point_reached" if mode == "point" else "docked"
THRUST_FAULT_FRACTION = 0.2
"""Default ``thrust_fault_fraction`` of :func:`run_closed_loop`: a thruster axis that delivers
less than ``1 - thrust_fault_fraction`` of the force asked of it is degraded (a fault).  It
must exceed what a healthy thruster deviates: its magnitude accuracy plus the misalignment's
coupling from the other axes, judged only on steps where the axis is asked for at least
:data:`EXCITED_FRACTION` of its bound (so the coupling of a misalignment theta is at most
``theta sqrt(2) / EXCITED_FRACTION`` of the ask).  The default dispersions of
``tumbling_target.toml`` (3-sigma bounds: 6 % magnitude, 1.5 deg misalignment, i.e. 7.4 %
coupling) deviate at most 13.4 %; losses smaller than the threshold stay undetected and are
absorbed by the feedback as model error."""
MIN_AXIS_GAIN = 1e-3
"""An axis estimated to deliver less than this fraction of its ask is lost (gain 0)."""
EXCITED_FRACTION = 0.5
"""An axis's delivered force is compared with the ask only when the ask is at least this
fraction of the axis's bound (a small ask says little about the axis: the misalignment's
coupling from the other axes dominates it)."""
MAX_RUN_STEPS = 100_000
"""Most control steps one run may fly (memory and time guard, :func:`check_run_length`)."""
RendezvousStatus = Literal["captured", "missed", "aborted"]
COLLISION_TOLERANCE_M = 1e-6
"""Keep-out violation of the truth that counts as a collision, m (numerical slack only)."""
MODEL_KEEPOUT_MARGIN_M = 1e-3
"""Keep-out margin of the controller's model for its model error, m (violations of up to
~0.1 mm were seen without it)."""


@dataclass(frozen=True)
class RunSummary:
    """Outcome figures of a closed-loop run (``summary.json``), SI units."""

    scenario: str
    status: RunStatus
    reason: str
    solver: str
    mode: str
    navigation_noise: bool
    t_dock_s: float
    """The docking time scheduled at the start of the run, s (each later one is in a
    ``reschedule`` event; ``t_capture_s`` is the instant of contact)."""
    t_capture_s: float | None
    docking_position_error_m: float
    docking_velocity_error_mps: float
    attitude_error_deg: float
    """Angle between the servicer port axis and the reversed target port axis at the end."""
    rate_error_degps: float
    """Norm of the inertial angular-velocity difference at the end, deg/s."""
    min_separation_m: float
    keepout_m: float
    delta_v_mps: float
    cost: float
    cost_thrust: float
    cost_torque: float
    solve_time_median_ms: float
    solve_time_p95_ms: float
    solve_time_max_ms: float
    step_time_median_ms: float
    step_time_p95_ms: float
    step_time_max_ms: float
    control_period_s: float
    fallbacks: int
    steps: int
    wall_time_s: float
    max_body_thrust_N: float
    max_torque_Nm: float
    capture: dict[str, dict[str, float | bool]] = field(default_factory=dict)
    """The capture criteria ``position_m``, ``velocity_mps``, ``attitude_deg``,
    ``rate_degps``: ``value``, ``tolerance``, ``required`` (by the mode), ``met``; truth values
    at contact, or at the end of the docking attempt (the abort instant before a hold)."""
    events: list[dict[str, object]] = field(default_factory=list)
    """``{"t_s", "kind", "detail"}`` in time order (kinds: module docstring)."""
    faults: int = 0
    """Faults handled during the run (fallbacks, rejected/missing estimates, thruster
    shortfalls, exceptions)."""
    infeasible_steps: int = 0
    """Steps whose plan missed the docking conditions (terminal slack above tolerance)."""
    t_end_s: float = float("nan")
    """Time the capture criteria were evaluated at (contact, abort or end), s."""
    t_final_s: float = float("nan")
    """Time the simulation ended (after a safe-hold coast), s."""
    safe_hold: dict[str, object] = field(default_factory=dict)
    """The safe hold, if flown: ``t_start_s``, ``burn_force_lvlh_N``, ``burn_s``,
    ``burn_delta_v_mps``, ``predicted_min_separation_m``, ``coast_s``,
    ``truth_min_separation_m``."""
    dockability: dict[str, float] = field(default_factory=dict)
    """Informational figures of the scheduled capture at the start
    (:func:`dockability_figures`)."""
    plant: str = "native"
    """Truth plant flown (``native`` or ``basilisk``, :mod:`mpc_docking.sim.interface`)."""
    solver_fallback_solves: int = 0
    """Subproblems the run's solver ended without an accurate solution that its settings'
    fallback solved again (PIQP's: Clarabel, :data:`~mpc_docking.control.docking.MPC_SETTINGS`);
    not fallback steps (those are :attr:`fallbacks`)."""
    initial_plan: dict[str, object] = field(default_factory=dict)
    """The controller's initial plan at t = 0 (:meth:`MpcController.initialize`: the
    synchronized multi-start's best plan, or point mode's SCP plan) on its horizon grid, as
    :func:`initial_plan_figures` gives it (``cost`` with ``mu_tf t_dock``, ``cost_thrust``,
    ``cost_torque``, ``delta_v_mps``, ``tf_s``, ``n_intervals``, ``mode``); empty when the run
    made none.  The run report holds J against it when no open-loop plan is given."""


@dataclass
class RunLog:
    """One row per control step (arrays built by :meth:`arrays`)."""

    rows: list[dict[str, object]] = field(default_factory=list)

    def append(self, **row: object) -> None:
        self.rows.append(row)

    def arrays(self) -> dict[str, FloatArray]:
        """Column arrays (strings become fixed-width unicode arrays)."""
        if not self.rows:
            return {}
        return {k: np.array([r[k] for r in self.rows]) for k in self.rows[0]}


@dataclass(frozen=True)
class RunResult:
    """Everything a closed-loop run produced."""

    summary: RunSummary
    log: dict[str, FloatArray]
    """Per-step columns; ``t`` is the start of the step (controls are held on [t, t + Ts),
    states and errors are at its end, t + Ts)."""
    steps: list[ControlStep]
    solver_settings: dict[str, object]
    controller_settings: dict[str, object]
    subproblems: dict[str, FloatArray] | None = None
    """With ``record_subproblems``: ``step`` (record -> control step; the initial plan's
    records belong to step 0), per record ``k`` the SubproblemData fields as
    ``k00012/<field>`` (see :func:`mpc_docking.opt.problem.data_from_record`), and
    ``spec_*`` the subproblem spec."""


def _flatten_records(records: list[dict[str, FloatArray]], step: list[int],
                     ctrl: MpcController) -> dict[str, FloatArray]:
    """The recorded subproblems as flat npz arrays (see :attr:`RunResult.subproblems`)."""
    out: dict[str, FloatArray] = {"step": np.array(step, dtype=int)}
    spec = ctrl.subproblem.spec
    out |= {f"spec_{k}": np.array(v) for k, v in asdict(spec).items()}
    for i, rec in enumerate(records):
        out |= {f"k{i:05d}/{name}": value for name, value in rec.items()}
    return out


def timing_stats_ms(steps: list[ControlStep]) -> dict[str, float]:
    """Median, p95 and max of the solve and whole-step wall times of ``steps``, ms."""
    solve_ms = np.array([s.solve_time_s for s in steps]) * 1e3 if steps else np.zeros(1)
    step_ms = np.array([s.step_time_s for s in steps]) * 1e3 if steps else np.zeros(1)
    out: dict[str, float] = {}
    for name, ms in (("solve", solve_ms), ("step", step_ms)):
        out[f"{name}_time_median_ms"] = float(np.median(ms))
        out[f"{name}_time_p95_ms"] = float(np.percentile(ms, 95))
        out[f"{name}_time_max_ms"] = float(np.max(ms))
    return out


def _port_axes(state: PlantTruth, params: object) -> tuple[float, float]:
    xs = np.asarray(state.x_att_servicer)
    xt = np.asarray(state.x_att_target)
    Rs, Rt = rotation_matrix(xs[3:]), rotation_matrix(xt[3:])
    ds = Rs @ np.asarray(params.docking_point_servicer_body_m)  # type: ignore[attr-defined]
    dt = Rt @ np.asarray(params.docking_point_target_body_m)  # type: ignore[attr-defined]
    c = float(-ds @ dt / (np.linalg.norm(ds) * np.linalg.norm(dt)))
    att = float(np.degrees(np.arccos(np.clip(c, -1.0, 1.0))))
    rate = float(np.degrees(np.linalg.norm(Rs @ xs[:3] - Rt @ xt[:3])))
    return att, rate


def _truth_port_axis(state: PlantTruth, params: object) -> FloatArray:
    """The truth target's port axis ``C R_T d_T`` in target LVLH (3,), m."""
    C = np.asarray(state.lvlh_from_eci)
    xt = np.asarray(state.x_att_target)
    d = np.asarray(params.docking_point_target_body_m)  # type: ignore[attr-defined]
    out: FloatArray = C @ rotation_matrix(xt[3:]) @ d
    return out


def capture_criteria(ep: FloatArray, ev: FloatArray, attitude_deg: float, rate_degps: float,
                     capture: Capture, mode: str) -> dict[str, dict[str, float | bool]]:
    """The four capture criteria (summary.json ``capture``): value, tolerance, whether the
    mode requires it and whether it is met (truth values; SI units, deg, deg/s)."""
    sync = mode == "synchronized"
    rows = (("position_m", float(np.linalg.norm(ep)), capture.position_tol_m, True),
            ("velocity_mps", float(np.linalg.norm(ev)), capture.velocity_tol_mps, True),
            ("attitude_deg", float(attitude_deg), capture.attitude_tol_deg, sync),
            ("rate_degps", float(rate_degps), capture.rate_tol_degps, sync))
    return {k: {"value": v, "tolerance": float(tol), "required": req, "met": bool(v <= tol)}
            for k, v, tol, req in rows}


def check_run_length(t_dock: float, timeout_s: float, control_period_s: float,
                     capture_windows: int = 1) -> None:
    """Raise :class:`MpcDockingError` for a run that cannot be flown: a non-finite or
    non-positive docking time, or more than :data:`MAX_RUN_STEPS` control steps."""
    if not (math.isfinite(t_dock) and t_dock > 0.0):
        raise MpcDockingError(f"the docking time must be positive and finite, not {t_dock!r}")
    if not (math.isfinite(timeout_s) and timeout_s >= 0.0):
        raise MpcDockingError(f"timeout_s must be non-negative and finite, not {timeout_s!r}")
    steps = (t_dock + timeout_s) * (1 + max(capture_windows, 0)) / control_period_s
    if steps > MAX_RUN_STEPS:
        raise MpcDockingError(
            f"a docking at t = {t_dock:g} s would fly up to {steps:.3g} control steps of "
            f"{control_period_s:g} s; at most {MAX_RUN_STEPS} (memory and time guard)")


def _finite_estimate(est: Estimate) -> bool:
    return bool(np.all(np.isfinite(est.x)) and np.all(np.isfinite(est.xa_servicer))
                and np.all(np.isfinite(est.xa_target)) and math.isfinite(est.t))


class _Abort(Exception):
    """Leave the control loop for a safe hold (status, reason)."""

    def __init__(self, status: RunStatus, reason: str) -> None:
        super().__init__(reason)
        self.status, self.reason = status, reason


class _Flight:
    """The bookkeeping of one closed-loop run (see :func:`run_closed_loop`)."""

    def __init__(self, scenario: Scenario, plant: Plant, nav: Navigator,
                 ctrl: MpcController, mode: str, navigation_noise: bool,
                 thrust_fault_fraction: float = THRUST_FAULT_FRACTION) -> None:
        self.scenario, self.plant, self.nav, self.ctrl = scenario, plant, nav, ctrl
        self.params = plant.params
        self.mode = mode
        self.noise = navigation_noise
        self.Ts = ctrl.settings.control_period_s
        self.log = RunLog()
        self.steps: list[ControlStep] = []
        self.events: list[dict[str, object]] = []
        self.faults = 0
        self.min_sep = float(np.linalg.norm(plant.truth.rho_lvlh))
        self.dv = self.cost_v = self.cost_m = 0.0
        self.max_body = self.max_torque = 0.0
        self.last_est: Estimate | None = None
        self.last_step: ControlStep | None = None
        self.outage_s = 0.0
        self.thrust_axes = np.full(3, self.params.max_thrust_N)
        """Per body axis, the force the thrusters are known to deliver at most, N."""
        self.axis_gain = np.ones(3)
        """Per body axis, the estimated effectiveness (delivered / commanded) the commands
        are allocated with: an ask ``f`` is commanded as ``f / gain`` (within the hardware's
        ``max_thrust_N``), so a detected degradation is compensated, not just bounded."""
        self.fault_fraction = float(thrust_fault_fraction)
        self.safe_hold: dict[str, object] = {}
        self.initial_plan: dict[str, object] = {}
        self.dockability: dict[str, float] = {}
        self.fallback_solves0 = ctrl.fallback_solves
        """The controller's fallback solves before this run (a reused controller counts on)."""
        self.actuators_changed = False
        self.end_state: PlantTruth | None = None
        """Truth state the capture criteria are evaluated at (contact or abort)."""
        self.Ad, self.Bd = hcw_discrete(ctrl.model.mean_motion, ctrl.model.mass_kg, self.Ts)

    # ------------------------------------------------------------------------------
    def event(self, t: float, kind: str, detail: str) -> None:
        self.events.append({"t_s": float(t), "kind": kind, "detail": detail})

    def fault(self, t: float, detail: str) -> None:
        self.faults += 1
        self.event(t, "fault", detail)

    def drain_controller_events(self) -> None:
        for t, kind, detail in self.ctrl.drain_events():
            self.event(t, kind, detail)

    # ------------------------------------------------------------------------------
    def _propagated(self, t: float) -> Estimate:
        """The last good estimate carried to ``t``: HCW with the applied command, the
        servicer attitude from the plan, the target torque-free."""
        last, step = self.last_est, self.last_step
        assert last is not None
        dt = t - last.t
        x = last.x
        xs = last.xa_servicer
        if step is not None and abs(dt - self.Ts) < 1e-9 * self.Ts:
            x = self.Ad @ x + self.Bd @ step.force_lvlh
            if step.plan.xa is not None:
                xs = np.asarray(step.plan.xa[1], dtype=float)
        pred = self.ctrl.predict_target(last, np.array([last.t, t]))
        xt = np.concatenate([pred.rate_body[-1], pred.quaternion[-1]])
        return Estimate(t=t, x=np.asarray(x, dtype=float), xa_servicer=xs, xa_target=xt)

    def estimate(self, max_outage_s: float) -> Estimate:
        """Navigation's estimate, or (dropout, non-finite values) the last good one
        propagated, counted as a fault; an outage longer than ``max_outage_s`` aborts."""
        t = float(self.plant.truth.t)
        try:
            est: Estimate | None = self.nav.estimate(self.plant.truth)
            problem = ("" if est is not None and _finite_estimate(est)
                       else "navigation: non-finite estimate rejected")
        except Exception as exc:  # a dropout: whatever the navigator raised
            est, problem = None, f"navigation: {type(exc).__name__}: {exc}"
        if not problem and est is not None:
            self.outage_s = 0.0
            self.last_est = est
            return est
        if self.last_est is None:
            self.fault(t, problem + "; no earlier estimate")
            raise _Abort("safe_hold", f"{problem} at t = {t:g} s and no earlier estimate")
        self.outage_s += t - self.last_est.t
        self.fault(t, f"{problem}; the estimate of t = {self.last_est.t:g} s propagated "
                      f"(outage {self.outage_s:g} s)")
        if self.outage_s > max_outage_s:
            raise _Abort("safe_hold", f"navigation outage of {self.outage_s:g} s > "
                                      f"{max_outage_s:g} s")
        est = self._propagated(t)
        self.last_est = est
        return est

    # ------------------------------------------------------------------------------
    def apply(self, force_lvlh: FloatArray, torque_body: FloatArray, est: Estimate | None,
              *, row: dict[str, object]) -> PlantStep:
        """One plant step with the command held over Ts; the log row, the accounting and
        the actuator-shortfall check (a thruster axis that delivers less than commanded)."""
        p, state0 = self.params, self.plant.truth
        C0 = np.asarray(state0.lvlh_from_eci)
        R0 = C0 @ rotation_matrix(np.asarray(state0.x_att_servicer)[3:])
        # the ask in body axes, within the known bounds, allocated with the axis gains
        ask = np.clip(R0.T @ np.asarray(force_lvlh, dtype=float), -self.thrust_axes,
                      self.thrust_axes)
        command = force_lvlh
        if np.any(self.axis_gain != 1.0):
            gain = np.where(self.axis_gain > 0.0, self.axis_gain, 1.0)
            command = R0 @ np.where(self.axis_gain > 0.0, ask / gain, 0.0)
        res = self.plant.step(command, torque_body, self.Ts)
        Ts = self.Ts
        f, m = res.force_body_applied, res.torque_body_applied
        self.dv += float(np.linalg.norm(f)) / p.mass_kg * Ts
        self.cost_v += float(f @ f) * Ts
        self.cost_m += float(m @ m) * Ts
        self.max_body = max(self.max_body, float(np.max(np.abs(f))))
        self.max_torque = max(self.max_torque, float(np.max(np.abs(m))))
        self.min_sep = min(self.min_sep, res.min_separation_m)
        ep, ev = docking_errors_lvlh(res.truth, p)
        att, rate = _port_axes(res.truth, p)
        nan3 = np.full(3, np.nan)
        self.log.append(
            t=float(state0.t), rho=res.relative[:3], rho_dot=res.relative[3:],
            rho_est=est.x[:3] if est is not None else nan3,
            rho_dot_est=est.x[3:] if est is not None else nan3,
            force_lvlh_cmd=np.asarray(force_lvlh, dtype=float), force_body=f,
            torque_body_cmd=np.asarray(torque_body, dtype=float), torque_body=m,
            clipped=res.clipped, **row,
            separation_margin_m=res.min_separation_m - p.keepout_radius_m,
            thrust_utilisation=np.abs(f) / p.max_thrust_N if p.max_thrust_N > 0 else nan3,
            docking_position_error=ep, docking_velocity_error=ev,
            attitude_error_deg=att, rate_error_degps=rate,
            xa_servicer=np.asarray(res.truth.x_att_servicer),
            xa_target=np.asarray(res.truth.x_att_target),
        )
        # actuator shortfall: an axis asked for a good part of its bound delivers much less
        excited = (np.abs(ask) >= EXCITED_FRACTION * self.thrust_axes) & (self.thrust_axes > 0)
        ratio = np.divide(f * np.sign(ask), np.abs(ask), out=np.ones(3), where=excited)
        short = excited & (ratio < 1.0 - self.fault_fraction)
        if np.any(short):
            for i in np.flatnonzero(short):
                r = max(float(ratio[i]), 0.0)
                self.axis_gain[i] *= r if r >= MIN_AXIS_GAIN else 0.0
                self.thrust_axes[i] = float(self.axis_gain[i] * p.max_thrust_N)
                self.fault(float(res.truth.t), (
                    f"thruster axis {i + 1} delivered {abs(f[i]):.4g} N of {abs(ask[i]):.4g} N "
                    f"asked ({100 * r:.3g} %): its gain is now {self.axis_gain[i]:.4g}, its "
                    f"bound {self.thrust_axes[i]:.4g} N"))
            # per axis: a degraded or lost axis does not derate the healthy ones
            bounds = self.thrust_axes.copy()
            self.actuators_changed = True
            self.ctrl.set_actuator_limits(bounds, self.ctrl.model.max_torque_Nm)
            self.event(float(res.truth.t), "replan",
                       "controller thrust bounds set to "
                       + ", ".join(f"{b:.4g}" for b in bounds) + " N on body axes 1, 2, 3")
        return res

    # ------------------------------------------------------------------------------
    def hold(self, status: RunStatus, reason: str, *, check_orbits: bool) -> tuple[RunStatus, str]:
        """Abort to the passively safe hold: the burn of :func:`design_safe_hold`, then the
        coast of one orbit in the truth plant (its minimum separation checked)."""
        p, ctrl = self.params, self.ctrl
        t0 = float(self.plant.truth.t)
        if self.end_state is None:
            self.end_state = self.plant.truth
        x0 = self.last_est.x if self.last_est is not None else None
        fmax = float(min(np.min(self.thrust_axes), np.min(ctrl.model.max_thrust_N)))
        if x0 is None:
            x0 = self.plant.truth.relative
            fmax = 0.0  # no estimate: no burn, coast
        burn = design_safe_hold(np.asarray(x0, dtype=float), mean_motion=ctrl.model.mean_motion,
                                mass_kg=ctrl.model.mass_kg, max_force_N=fmax,
                                control_period_s=self.Ts)
        f = burn.force_lvlh_N
        self.event(t0, "safe_hold", (
            f"{status}: {reason}; hold burn {np.linalg.norm(f):.3g} N along "
            f"{np.array2string(f / max(float(np.linalg.norm(f)), 1e-300), precision=3)} (LVLH) for "
            f"{burn.periods} x {self.Ts:g} s, predicted min separation "
            f"{burn.predicted_min_separation_m:.3g} m over the burn and "
            f"{HOLD_ORBITS:g} orbit"))
        nan = float("nan")
        slack_nan = np.full(12 if self.mode == "synchronized" else 6, nan)
        row: dict[str, object] = dict(
            status="safe_hold", reason=reason, scp_iterations=0, solve_time_s=0.0,
            step_time_s=0.0, t_dock=float(ctrl.t_dock), terminal_slack=slack_nan,
            keepout_slack_m=nan)
        if ctrl.corridor is not None:
            row |= dict(corridor_margin_deg=nan, corridor_slack_m=nan)
        min_burn = math.inf
        for _ in range(burn.periods):
            res = self.apply(f, np.zeros(3), self.last_est, row=row)
            min_burn = min(min_burn, res.min_separation_m)
        coast_min = math.inf
        if check_orbits:
            left, chunk = burn.coast_s, 10.0 * self.Ts * max(ctrl.settings.horizon_intervals, 1)
            while left > 1e-9:
                dt = min(chunk, left)
                res = self.plant.step(np.zeros(3), np.zeros(3), dt)
                coast_min = min(coast_min, res.min_separation_m)
                left -= dt
            self.min_sep = min(self.min_sep, coast_min)
        hold_min = min(min_burn, coast_min)
        self.safe_hold = {
            "t_start_s": t0, "burn_force_lvlh_N": [float(v) for v in f],
            "burn_s": burn.periods * self.Ts,
            "burn_delta_v_mps": float(np.linalg.norm(f)) / p.mass_kg * burn.periods * self.Ts,
            "predicted_min_separation_m": burn.predicted_min_separation_m,
            "coast_s": burn.coast_s if check_orbits else 0.0,
            "truth_min_separation_m": hold_min if math.isfinite(hold_min) else None,
        }
        if hold_min < p.keepout_radius_m - COLLISION_TOLERANCE_M:
            self.event(float(self.plant.truth.t), "collision",
                       f"the safe-hold drift entered the keep-out: separation {hold_min:.6f} m")
            return "collision", (f"{reason}; the safe-hold drift entered the keep-out "
                                 f"(separation {hold_min:.6f} m)")
        if check_orbits:
            reason += (f"; safe hold verified in the truth plant: min separation "
                       f"{hold_min:.3g} m over the burn and {burn.coast_s:.0f} s of coast")
        return status, reason


def _capture_state(est: Estimate, ctrl: MpcController, t_dock: float, mode: str,
                   capture: Capture, nav_sigma: tuple[float, float]) -> tuple[
                       FloatArray, float, float, float]:
    """The servicer CoM state at capture that meets the docking conditions (6,), its
    position and velocity uncertainty (m, m/s) and the target's rate there (rad/s)."""
    m = ctrl.model
    pred = ctrl.predict_target(est, np.array([est.t, max(t_dock, est.t)]))
    p, vp = np.asarray(pred.port_lvlh[-1]), np.asarray(pred.port_velocity_lvlh[-1])
    w_t = float(np.linalg.norm(pred.rate_body[-1]))
    ds = float(np.linalg.norm(m.port_servicer_body))
    att, rate_tol = math.radians(capture.attitude_tol_deg), math.radians(capture.rate_tol_degps)
    n = m.mean_motion
    if mode == "synchronized":
        pn = float(np.linalg.norm(p))
        u = p / pn
        xc = np.concatenate([p + ds * u, vp * (1.0 + ds / pn)])
        dr = capture.position_tol_m + ds * att
        dv = capture.velocity_tol_mps + ds * (rate_tol + (w_t + n) * att)
    else:
        J = np.asarray(m.inertia_servicer, dtype=float)
        w_max = (float(np.linalg.norm(est.xa_servicer[:3])) + math.sqrt(3.0) * m.max_torque_Nm
                 * max(t_dock - est.t, 0.0) / float(np.min(J)))
        xc = np.concatenate([p, vp])
        dr = capture.position_tol_m + ds
        dv = capture.velocity_tol_mps + ds * (w_max + n)
    return xc, dr + 3.0 * nav_sigma[0], dv + 3.0 * nav_sigma[1], w_t


def dockability_figures(est: Estimate, ctrl: MpcController, t_dock: float) -> dict[str, float]:
    """Informational figures of the capture at ``t_dock`` (summary.json ``dockability``):
    the target port's acceleration relative to the target CoM, ``|dw/dt x d + w x (w x d)|``
    (torque-free Euler equations, nutation included), against the servicer's largest
    acceleration ``sqrt(3) f_max / M``; the angular momentum to match, ``|J_S w_T|``
    (synchronized), against ``sqrt(3) m_max (t_dock - t)``.  Not verdicts: contact needs
    matched position and velocity at one instant, not a matched acceleration."""
    m = ctrl.model
    pred = ctrl.predict_target(est, np.array([est.t, max(t_dock, est.t)]))
    w = np.asarray(pred.rate_body[-1], dtype=float)
    J = np.asarray(m.inertia_target, dtype=float)
    w_dot = -np.cross(w, J * w) / J
    d = np.asarray(m.port_target_body, dtype=float)
    a_port = np.cross(w_dot, d) + np.cross(w, np.cross(w, d))
    return {
        "t_dock_s": float(t_dock),
        "port_acceleration_mps2": float(np.linalg.norm(a_port)),
        "max_acceleration_mps2": float(
            math.sqrt(3.0) * m.max_thrust_N if np.ndim(m.max_thrust_N) == 0
            else np.linalg.norm(m.max_thrust_N)) / m.mass_kg,
        "target_rate_degps": math.degrees(float(np.linalg.norm(w))),
        "momentum_to_match_Nms": float(np.linalg.norm(np.asarray(m.inertia_servicer) * w)),
        "torque_x_time_Nms": math.sqrt(3.0) * m.max_torque_Nm * max(t_dock - est.t, 0.0),
    }


def control_instant(t_dock: float, t_start: float, control_period_s: float) -> float:
    """The control instant ``t_start + k Ts`` a run can dock at for a scheduled time
    ``t_dock``: ``t_dock`` itself when it is one (to 1e-9 of a period), else the last one
    before it, or the first after ``t_start`` when none is in between (s)."""
    Ts = control_period_s
    k = (t_dock - t_start) / Ts
    if abs(k - round(k)) <= 1e-9:
        return float(t_dock)
    return float(t_start + Ts * max(math.floor(k), 1))


def dockability_note(figures: dict[str, float], mode: str) -> str:
    """The :func:`dockability_figures` as a clause of a failed plan's reason (figures a
    user can hold against the case, not a verdict: see there)."""
    if not figures:
        return ""
    f = figures
    text = (f" (at t_dock = {f['t_dock_s']:g} s the target port accelerates at "
            f"{f['port_acceleration_mps2']:.3g} m/s^2 against the servicer's "
            f"{f['max_acceleration_mps2']:.3g} m/s^2")
    if mode == "synchronized":
        text += (f"; angular momentum to match {f['momentum_to_match_Nms']:.3g} N m s "
                 f"against torque x time {f['torque_x_time_Nms']:.3g} N m s")
    return text + ")"


def window_gap(rate_radps: float, horizon_s: float, min_gap_s: float) -> float:
    """Time from a lost capture window to the next, s: one target rotation ``2 pi / |w_T|``
    (the port is back where the plan aimed), but at most the run's approach time
    ``horizon_s`` (a slow tumbler: a new approach, never weeks later) and at least
    ``min_gap_s`` (the controller's shortest horizon); ``min_gap_s`` for a target that does
    not rotate (its port stays where it is)."""
    if not rate_radps > 0.0:
        return min_gap_s
    return max(min(2.0 * math.pi / rate_radps, horizon_s), min_gap_s)


def not_dockable_reason(est: Estimate, ctrl: MpcController, t_dock: float, mode: str,
                        capture: Capture, nav_sigma: tuple[float, float] = (0.0, 0.0), *,
                        thrust_axes_N: FloatArray | None = None) -> str:
    """Why no control within the boxes can dock at ``t_dock`` from ``est`` (empty when
    the necessary conditions of :mod:`mpc_docking.sim.safety` hold).  ``thrust_axes_N``:
    the per-body-axis thrust bounds the hardware can deliver (default: the controller's
    bound on every axis); the acceleration bound is their 2-norm over the mass."""
    m = ctrl.model
    axes = (np.broadcast_to(np.asarray(m.max_thrust_N, dtype=float), (3,))
            if thrust_axes_N is None
            else np.asarray(thrust_axes_N, dtype=float))
    T = t_dock - est.t
    xc, dr, dv, w_t = _capture_state(est, ctrl, t_dock, mode, capture, nav_sigma)
    reason = translation_reason(est.x, xc, dr_m=dr, dv_mps=dv, time_left_s=T,
                                mean_motion=m.mean_motion,
                                max_accel_mps2=float(np.linalg.norm(axes)) / m.mass_kg)
    if not reason and mode == "synchronized":
        reason = momentum_reason(inertia_servicer=m.inertia_servicer,
                                 rate_servicer_radps=est.xa_servicer[:3],
                                 rate_target_at_dock_radps=w_t,
                                 rate_tol_radps=math.radians(capture.rate_tol_degps),
                                 max_torque_Nm=m.max_torque_Nm, time_left_s=T)
    return (f"docking at t = {t_dock:g} s: {reason}") if reason else ""


def _plan_detail(ctrl: MpcController) -> str:
    """How the controller's last initial plan was found (synchronized: the multi-start)."""
    ms = ctrl.multistart
    if ctrl.mode != "synchronized" or ms is None or ms.best_start is None:
        return ""
    return (f" (multi-start: best of {len(ms.outcomes)} starts, {ms.best_start.label}, "
            f"{ms.iterations} SCP iterations)")


def _finite_settings(settings: dict[str, object]) -> dict[str, object]:
    """Settings as JSON can hold them: an infinite limit (``time_budget_s = inf``: no time
    budget) becomes None (``null``: no limit); nested tables likewise."""
    out: dict[str, object] = {}
    for key, value in settings.items():
        if isinstance(value, dict):
            value = _finite_settings(value)
        elif isinstance(value, float) and not math.isfinite(value):
            value = None
        out[key] = value
    return out


def keepout_margin(scenario: Scenario, navigation_noise: bool = False) -> float:
    """The keep-out margin of the controller's model, m: :data:`MODEL_KEEPOUT_MARGIN_M` for
    its model error (HCW and a thrust held in LVLH, against two-body gravity and a thrust
    held in the turning body) and, with navigation noise, three position sigmas more (what
    :func:`run_closed_loop` gives the controller it builds)."""
    return MODEL_KEEPOUT_MARGIN_M + (
        3.0 * scenario.navigation.position_sigma_m if navigation_noise else 0.0)


@steady_collector()
@single_blas_thread()
def run_closed_loop(
    scenario: Scenario,
    *,
    t_dock: float,
    solver: SolverName | None = None,
    mode: Literal["point", "synchronized"] = "synchronized",
    navigation_noise: bool = False,
    timeout_s: float = 60.0,
    controller: MpcController | None = None,
    record_subproblems: bool = False,
    corridor: CorridorSettings | None = None,
    capture_windows: int = 1,
    infeasible_steps: int | None = None,
    max_consecutive_fallbacks: int | None = None,
    max_navigation_outage_s: float = 20.0,
    safe_hold_orbits: bool = True,
    plant: Plant | None = None,
    progress: Callable[[ProgressEvent], None] | None = None,
    thrust_fault_fraction: float = THRUST_FAULT_FRACTION,
) -> RunResult:
    """Fly a docking in closed loop against the truth plant (statuses: module docstring).

    No exception escapes once the flight has started: a failure of the controller or the
    plant ends the run as ``error`` (reason: the exception), faults and a lost capture
    window abort to the safe hold; the summary is always complete.

    Parameters
    ----------
    scenario : Scenario
        A dof-6 scenario.
    t_dock : float
        Scheduled docking time, s.  Contact is judged at the control instants (the plant
        is flown period by period), so a time between two of them is scheduled at the last
        instant before it (:func:`control_instant`; a ``reschedule`` event says so).
    solver : {"clarabel", "osqp", "piqp"}, optional
        The control steps' solver (default: the given controller's, else
        :func:`~mpc_docking.opt.solvers.mpc_solver`: PIQP, Clarabel with a corridor).
    mode : {"synchronized", "point"}
        Docking conditions: ``synchronized`` (default: docking points meet in position and
        velocity, port axes antiparallel and angular velocities equal: a capture a docking
        mechanism accepts) or ``point`` (docking points only, the paper; ends
        ``point_reached`` unless the ports happen to be aligned too).
    navigation_noise : bool
        Use the scenario's ``[navigation]`` noise (seeded) instead of perfect navigation.
    timeout_s : float
        Time after ``t_dock`` to give up, s.
    controller : MpcController, optional
        A prepared controller (default: built from the scenario).
    record_subproblems : bool
        Keep the data of every convex subproblem solved during the run (its SubproblemData
        fields), with the control step it belongs to, in ``RunResult.subproblems``.
    corridor : CorridorSettings, optional
        Approach corridor of the controller (ignored with a prepared ``controller``: its
        own is used).  The log then records per step ``corridor_margin_deg``: the truth
        angle of rho from the target's port axis minus the half-angle, at the end of the
        step, when the corridor is active there (NaN otherwise), and ``corridor_slack_m``.
    capture_windows : int
        Later capture windows the run may re-plan to when the plan misses the docking
        conditions at the scheduled time (each one target rotation 2 pi / |w_T| later;
        the deadline moves to the new time + ``timeout_s``); then the safe hold.
    infeasible_steps : int, optional
        The scheduled window counts as lost when this many consecutive steps before the
        final approach (more than ``min_horizon_intervals`` periods to go) planned with a
        terminal slack above the capture tolerances and the last of them no smaller (in
        slack/tolerance) than the first: the real-time SCP made no progress towards the
        docking conditions.  Default: the controller's ``min_horizon_intervals`` (with two
        SCP iterations per step, 20 iterations without progress).
    max_consecutive_fallbacks : int, optional
        Consecutive fallback steps (solver failure, time budget: the previous plan's
        open-loop control) before the safe hold; default the controller's
        ``min_horizon_intervals``, the shortest horizon it is designed to fly.
    max_navigation_outage_s : float
        Longest navigation outage flown on the propagated estimate before the safe hold, s.
    safe_hold_orbits : bool
        Check the safe hold's coast over one orbit in the truth plant (else only the burn).
    plant : Plant, optional
        The truth plant to fly, reset to its initial state first (default: the scenario's
        ``[simulation] plant`` built by :func:`~mpc_docking.sim.plants.make_plant`).  The
        loop uses only the :class:`~mpc_docking.sim.interface.Plant` protocol.
    progress : callable, optional
        Called after every control step with a
        :class:`~mpc_docking.util.progress.ProgressEvent` (stage ``closed_loop``: steps done,
        the steps to ``t_dock``, simulated time, fallbacks so far).
    thrust_fault_fraction : float
        A thruster axis delivering less than ``1 - thrust_fault_fraction`` of its ask (on a
        step that asks at least half its bound) is degraded: a fault, its estimated gain
        compensates the later commands and lowers the controller's bound, and the docking
        is re-checked (default :data:`THRUST_FAULT_FRACTION`, where it comes from).
    """
    if not 0.0 < thrust_fault_fraction < 1.0:
        raise ValueError(f"thrust_fault_fraction must lie in (0, 1), got {thrust_fault_fraction!r}")
    wall0 = time.perf_counter()
    if scenario.dof != 6:
        raise MpcDockingError(f"run_closed_loop flies dof-6 dockings; {scenario.name!r} has dof "
                              f"{scenario.dof} (see run_rendezvous_closed_loop)")
    check_run_length(t_dock, timeout_s, scenario.mpc.control_period_s, capture_windows)
    if solver is None:
        solver = (controller.solver.name if controller is not None
                  else mpc_solver(corridor=corridor is not None))
    if controller is None:
        require_solver(solver)  # an absent solver is the caller's error, not a run's
    if plant is None:
        plant = make_plant(scenario, scenario.simulation.plant)
    else:
        plant.reset()
    params = plant.params
    nav = Navigator(scenario.attitude_frame, scenario.navigation if navigation_noise else None)
    margin = keepout_margin(scenario, navigation_noise)
    cap = scenario.capture
    nav_sigma = ((scenario.navigation.position_sigma_m, scenario.navigation.velocity_sigma_mps)
                 if navigation_noise else (0.0, 0.0))
    status: RunStatus = "timeout"
    reason = ""
    t_capture: float | None = None
    records: list[dict[str, FloatArray]] = []
    record_step: list[int] = []
    fl: _Flight | None = None
    ctrl: MpcController | None = controller
    hold_after: tuple[RunStatus, str] | None = None
    try:
        ctrl = controller or MpcController(scenario, t_dock=t_dock, solver=solver, mode=mode,
                                           keepout_margin_m=margin, corridor=corridor)
        mode = "synchronized" if ctrl.mode == "synchronized" else "point"
        ctrl.drain_events()  # a reused controller: not this run's
        fl = _Flight(scenario, plant, nav, ctrl, mode, navigation_noise,
                     thrust_fault_fraction)
        cor = ctrl.corridor
        Ts = fl.Ts
        t_start = float(plant.truth.t)
        t_grid = control_instant(ctrl.t_dock, t_start, Ts)
        if t_grid != ctrl.t_dock:  # a time between control instants: no step ends there
            ctrl.reschedule(t_start, t_grid, f"{ctrl.t_dock:g} s is not a control instant "
                            f"(Ts = {Ts:g} s from t = {t_start:g} s) and contact is judged "
                            "at the end of a control period")
            fl.drain_controller_events()
            t_dock = t_grid
        if record_subproblems:
            ctrl.subproblem.recorder = records
        deadline = t_dock + timeout_s
        windows_left = capture_windows
        fallbacks_in_row = 0
        streak: list[float] = []  # slack/tolerance of the consecutive infeasible steps
        max_fallbacks = (ctrl.settings.min_horizon_intervals if max_consecutive_fallbacks is None
                         else max_consecutive_fallbacks)
        max_infeasible = (ctrl.settings.min_horizon_intervals if infeasible_steps is None
                          else infeasible_steps)
        try:
            est = fl.estimate(max_navigation_outage_s)
            fl.dockability = dockability_figures(est, ctrl, ctrl.t_dock)
            verdict = not_dockable_reason(est, ctrl, ctrl.t_dock, mode, cap, nav_sigma,
                                          thrust_axes_N=fl.thrust_axes)
            if verdict:
                fl.event(est.t, "not_dockable", verdict)
                raise _Abort("not_dockable", verdict)
            def next_window(est: Estimate, lost: str) -> None:
                """Re-plan to the next capture window (:func:`window_gap` after t_dock, the
                multi-start again), or the safe hold: no window left, the next one out of
                reach, or no plan for it."""
                nonlocal windows_left, deadline, streak
                assert ctrl is not None and fl is not None
                if windows_left <= 0:
                    raise _Abort("safe_hold", lost + "; no capture window left")
                w_t = float(np.linalg.norm(est.xa_target[:3]))
                period = 2.0 * math.pi / w_t if w_t > 0.0 else math.inf
                min_gap = ctrl.settings.min_horizon_intervals * Ts
                gap = window_gap(w_t, t_dock, min_gap)
                t_new = max(ctrl.t_dock, est.t) + gap
                t_new = est.t + Ts * math.ceil((t_new - est.t) / Ts - 1e-9)  # a control instant
                verdict = not_dockable_reason(est, ctrl, t_new, mode, cap, nav_sigma,
                                              thrust_axes_N=fl.thrust_axes)
                if verdict:  # the run lost a window of a case that may have been dockable:
                    # not "not_dockable" (campaign --check-not-dockable refuted such runs)
                    raise _Abort("safe_hold", f"{lost}; the next window is out of reach: "
                                              f"{verdict}")
                windows_left -= 1
                ctrl.reschedule(est.t, t_new, lost + f"; next capture window {gap:.4g} s "
                                f"later (one target rotation 2 pi / |w_T| = {period:.4g} s, "
                                f"within [{min_gap:g}, {t_dock:g}] s)")
                w0 = time.perf_counter()
                try:
                    ctrl.initialize(est)
                except MpcDockingError as exc:
                    fl.drain_controller_events()  # the reschedule, before the hold's event
                    raise _Abort("safe_hold", f"{lost}; no plan for the window at "
                                              f"{t_new:g} s: {exc}") from None
                fl.drain_controller_events()
                fl.event(est.t, "initial_plan", f"re-planned for the window at "
                                                f"{t_new:g} s{_plan_detail(ctrl)} in "
                                                f"{time.perf_counter() - w0:.2f} s")
                deadline = max(deadline, t_new + timeout_s)
                streak = []

            if ctrl.has_plan and ctrl.plan_times is not None:  # start_from: a given plan
                fl.event(est.t, "initial_plan", f"given plan to {ctrl.plan_times[-1]:g} s "
                                                f"({ctrl.plan_times.size - 1} intervals), "
                                                f"flown to t_dock = {ctrl.t_dock:g} s")
            else:
                w0 = time.perf_counter()
                try:
                    ctrl.initialize(est)
                    fl.event(est.t, "initial_plan", f"plan to t_dock = {ctrl.t_dock:g} s"
                                                    f"{_plan_detail(ctrl)} in "
                                                    f"{time.perf_counter() - w0:.2f} s")
                except MpcDockingError as exc:
                    fl.faults += 1
                    fl.event(est.t, "initial_plan", f"failed: {exc}")
                    text = str(exc)
                    text = (text if text.startswith("no usable initial plan")
                            else f"no usable initial plan: {text}")
                    note = dockability_note(fl.dockability, mode)
                    if windows_left <= 0:
                        raise _Abort("safe_hold", text + note) from None
                    # as after a lost window: the next capture window, planned afresh
                    try:
                        next_window(est, f"{text} (for t_dock = {ctrl.t_dock:g} s)")
                    except _Abort as hold:
                        raise _Abort(hold.status, hold.reason + note) from None
            # the plan flown from (given, computed, or the next window's): its figures
            plan0 = ctrl.current_plan
            assert plan0 is not None and ctrl.plan_times is not None
            fl.initial_plan = initial_plan_figures(ctrl, plan0, ctrl.plan_times)
            first = True
            while plant.truth.t < deadline:
                if not first:
                    est = fl.estimate(max_navigation_outage_s)
                first = False
                if ctrl.t_dock - est.t < Ts * (1.0 - 1e-9):
                    # the scheduled instant passed without capture: the port has moved on
                    # (chasing it past t_dock with a few-interval horizon saturates the
                    # thrusters and backs away), so the next window or the hold
                    ep, ev = docking_errors_lvlh(plant.truth, params)
                    next_window(est, f"no capture at t_dock = {ctrl.t_dock:g} s (docking "
                                     f"errors {float(np.linalg.norm(ep)):.4g} m, "
                                     f"{float(np.linalg.norm(ev)):.4g} m/s)")
                n_records = len(records)
                step = ctrl.step(est)
                record_step += [len(fl.steps)] * (len(records) - n_records)
                fl.drain_controller_events()
                if not (np.all(np.isfinite(step.force_lvlh))
                        and np.all(np.isfinite(step.torque_body))):
                    fl.fault(est.t, "controller: non-finite command")
                    raise _Abort("safe_hold", f"non-finite command at t = {est.t:g} s")
                if step.status == "fallback":
                    fallbacks_in_row += 1
                    fl.fault(est.t, f"fallback: {step.reason}")
                    if fallbacks_in_row > max_fallbacks:
                        raise _Abort("safe_hold", f"{fallbacks_in_row} consecutive fallback "
                                                  f"steps (last: {step.reason})")
                else:
                    fallbacks_in_row = 0
                excess = ctrl.terminal_excess(step.terminal_slack)
                if step.status == "infeasible":
                    streak.append(excess)
                elif step.status == "ok":
                    streak = []
                approach = ctrl.t_dock - est.t > ctrl.settings.min_horizon_intervals * Ts
                if (len(streak) >= max_infeasible and approach
                        and not streak[-1] < streak[-max_infeasible]):
                    lost = (f"{len(streak)} consecutive steps whose plans miss the docking at "
                            f"t_dock = {ctrl.t_dock:g} s without progress (slack/tolerance "
                            f"{streak[-max_infeasible]:.3g} -> {streak[-1]:.3g}; "
                            f"{step.reason})")
                    next_window(est, lost)
                row: dict[str, object] = dict(
                    status=step.status, reason=step.reason, scp_iterations=step.scp_iterations,
                    solve_time_s=step.solve_time_s, step_time_s=step.step_time_s,
                    t_dock=step.t_dock, terminal_slack=step.terminal_slack,
                    keepout_slack_m=step.keepout_slack_m)
                if cor is not None:  # the margin at the end of the step: filled after it
                    row |= dict(corridor_margin_deg=float("nan"),
                                corridor_slack_m=step.corridor_slack_m)
                res = fl.apply(step.force_lvlh, step.torque_body, est, row=row)
                fl.steps.append(step)
                fl.last_step = step
                if progress is not None:
                    progress(ProgressEvent(
                        "closed_loop", len(fl.steps), math.ceil(ctrl.t_dock / Ts - 1e-9),
                        float(res.truth.t), sum(s.status == "fallback" for s in fl.steps)))
                if cor is not None:
                    st = res.truth
                    if bool(cor.active(np.array([st.t]), step.t_dock)[0]):
                        fl.log.rows[-1]["corridor_margin_deg"] = float(corridor_margin_deg(
                            res.relative[:3], _truth_port_axis(st, params),
                            cor.half_angle_deg))
                if fl.actuators_changed and res.min_separation_m >= params.keepout_radius_m:
                    # the new bounds may make the scheduled capture impossible: check now
                    fl.actuators_changed = False
                    after = fl.estimate(max_navigation_outage_s)
                    verdict = not_dockable_reason(after, ctrl, ctrl.t_dock, mode, cap,
                                                  nav_sigma, thrust_axes_N=fl.thrust_axes)
                    if verdict:
                        fl.event(after.t, "not_dockable", verdict)
                        raise _Abort("not_dockable", "with the degraded thrusters: " + verdict)
                    est, first = after, True  # the next step uses this estimate
                if res.min_separation_m < params.keepout_radius_m - COLLISION_TOLERANCE_M:
                    status, reason = "collision", f"separation {res.min_separation_m:.6f} m"
                    fl.event(float(res.truth.t), "collision", reason)
                    fl.end_state = res.truth
                    break
                ep, ev = docking_errors_lvlh(res.truth, params)
                att, rate = _port_axes(res.truth, params)
                crit = capture_criteria(ep, ev, att, rate, cap, mode)
                contact = crit["position_m"]["met"] and crit["velocity_mps"]["met"]
                if contact and (mode == "point" or all(c["met"] for c in crit.values())):
                    t_capture = float(res.truth.t)
                    fl.end_state = res.truth
                    if all(c["met"] for c in crit.values()):
                        status, reason = "docked", "all four capture tolerances hold"
                    else:
                        status = "point_reached"
                        reason = (f"docking points matched in position and velocity; attitude "
                                  f"and rate were not required (point mode): misalignment "
                                  f"{att:.3g} deg (tolerance {cap.attitude_tol_deg:g}), rate "
                                  f"mismatch {rate:.3g} deg/s (tolerance "
                                  f"{cap.rate_tol_degps:g})")
                    fl.event(t_capture, "capture", f"{status}: {reason}")
                    break
            else:
                unmet = [k for k, c in capture_criteria(
                    *docking_errors_lvlh(plant.truth, params), *_port_axes(plant.truth, params),
                    cap, mode).items() if c["required"] and not c["met"]]
                fl.end_state = plant.truth
                hold_after = ("timeout", f"no capture by t = {deadline:g} s (t_dock + "
                                         f"timeout); unmet: {', '.join(unmet) or 'none'}")
        except _Abort as ab:
            hold_after = (ab.status, ab.reason)
        except PlantIntegrationError as exc:
            status, reason = "error", f"plant: {exc}"
            fl.event(float(plant.truth.t), "fault", reason)
        except Exception as exc:  # the controller raised: an error, then hold if possible
            message = f"{type(exc).__name__}: {exc}"
            hold_after = ("error", message)
            fl.fault(float(plant.truth.t), f"controller: {message}")
        if hold_after is not None:
            status, reason = hold_after
            try:
                status, reason = fl.hold(status, reason, check_orbits=safe_hold_orbits)
            except Exception as exc:
                reason += f"; the safe hold failed: {type(exc).__name__}: {exc}"
                if status != "error":
                    status = "error"
    except Exception as exc:  # before the flight (controller construction) or bookkeeping
        status, reason = "error", f"{type(exc).__name__}: {exc}"
    return _result(scenario, fl, ctrl, plant, status, reason, t_capture, mode, solver,
                   navigation_noise, t_dock, records, record_step, record_subproblems, wall0)


def initial_plan_figures(ctrl: MpcController, plan: Trajectory,
                         grid: FloatArray) -> dict[str, object]:
    """Cost (``mu_tf tf + mu_v sum dt ||v||^2 + mu_m sum dt ||m||^2``, the closed loop's J),
    its thrust (N^2 s) and torque (N^2 m^2 s) parts and delta-v (m/s) of a plan of the
    controller on its horizon ``grid`` (s; zero-order hold per interval)."""
    m = ctrl.model
    dt = np.diff(grid)
    cost_v = float(dt @ np.sum(plan.v**2, axis=1))
    cost_m = float(dt @ np.sum(plan.m**2, axis=1)) if plan.m is not None else 0.0
    return {"cost": m.mu_tf * float(grid[-1]) + m.mu_v * cost_v + m.mu_m * cost_m,
            "cost_thrust": cost_v, "cost_torque": cost_m,
            "delta_v_mps": float(dt @ np.linalg.norm(plan.v, axis=1)) / m.mass_kg,
            "tf_s": float(grid[-1]), "n_intervals": int(dt.size), "mode": ctrl.mode}


def _result(scenario: Scenario, fl: _Flight | None, ctrl: MpcController | None,
            plant: Plant, status: RunStatus, reason: str, t_capture: float | None,
            mode: str, solver: str, navigation_noise: bool, t_dock: float,
            records: list[dict[str, FloatArray]], record_step: list[int],
            record_subproblems: bool, wall0: float) -> RunResult:
    params, cap = plant.params, scenario.capture
    end = fl.end_state if fl is not None and fl.end_state is not None else plant.truth
    ep, ev = docking_errors_lvlh(end, params)
    att, rate = _port_axes(end, params)
    mu_v, mu_m = scenario.maneuver.mu_v, scenario.maneuver.mu_m
    steps = fl.steps if fl is not None else []
    cost_v = fl.cost_v if fl is not None else 0.0
    cost_m = fl.cost_m if fl is not None else 0.0
    summary = RunSummary(
        scenario=scenario.name, status=status, reason=reason, solver=solver, mode=mode,
        navigation_noise=navigation_noise, t_dock_s=t_dock, t_capture_s=t_capture,
        docking_position_error_m=float(np.linalg.norm(ep)),
        docking_velocity_error_mps=float(np.linalg.norm(ev)),
        attitude_error_deg=att, rate_error_degps=rate,
        min_separation_m=fl.min_sep if fl is not None else float(
            np.linalg.norm(scenario.servicer.position_lvlh_m)),
        keepout_m=params.keepout_radius_m, delta_v_mps=fl.dv if fl is not None else 0.0,
        cost=mu_v * cost_v + mu_m * cost_m + scenario.maneuver.mu_tf * float(end.t),
        cost_thrust=cost_v, cost_torque=cost_m, **timing_stats_ms(steps),
        control_period_s=scenario.mpc.control_period_s,
        fallbacks=sum(s.status == "fallback" for s in steps),
        solver_fallback_solves=(ctrl.fallback_solves - fl.fallback_solves0
                                if fl is not None and ctrl is not None else 0),
        steps=len(steps), wall_time_s=time.perf_counter() - wall0,
        max_body_thrust_N=fl.max_body if fl is not None else 0.0,
        max_torque_Nm=fl.max_torque if fl is not None else 0.0,
        capture=capture_criteria(ep, ev, att, rate, cap, mode),
        events=list(fl.events) if fl is not None else [
            {"t_s": 0.0, "kind": "fault", "detail": reason}],
        faults=fl.faults if fl is not None else 1,
        infeasible_steps=sum(s.status == "infeasible" for s in steps),
        t_end_s=float(end.t), t_final_s=float(plant.truth.t),
        safe_hold=dict(fl.safe_hold) if fl is not None else {},
        dockability=dict(fl.dockability) if fl is not None else {},
        plant=str(getattr(plant, "kind", type(plant).__name__)),
        initial_plan=dict(fl.initial_plan) if fl is not None else {},
    )
    cset: dict[str, object] = {}
    sset: dict[str, object] = {}
    if ctrl is not None:
        sset = _finite_settings(asdict(ctrl.solver))
        cset = _finite_settings(asdict(ctrl.settings) | (
            {"corridor": asdict(ctrl.corridor)} if ctrl.corridor is not None else {}))
    log = fl.log.arrays() if fl is not None else {}
    return RunResult(summary=summary, log=log, steps=steps, solver_settings=sset,
                     controller_settings=cset,
                     subproblems=_flatten_records(records, record_step, ctrl)
                     if record_subproblems and ctrl is not None else None)


# --------------------------------------------------------------------------------------
# dof 3: rendezvous to a fixed final time


@dataclass(frozen=True)
class RendezvousRunSummary:
    """Outcome figures of a closed-loop dof-3 rendezvous (``summary.json``), SI units.

    The dof-3 counterpart of :class:`RunSummary`: no docking ports, attitudes, keep-out or
    torques; the errors are those of the truth to the required final state at tf.
    """

    scenario: str
    status: RendezvousStatus
    reason: str
    solver: str
    cost: str
    """Rendezvous cost minimized by every step (``time_fuel`` at fixed tf: w int ||u||^2)."""
    navigation_noise: bool
    tf_s: float
    """Fixed final time of the run, s."""
    t_end_s: float
    """Time the run ended (tf unless aborted), s."""
    horizon_intervals: int
    control_period_s: float
    final_position_error_m: float
    """||r(t_end) - r_f|| of the truth, m."""
    final_velocity_error_mps: float
    """||v(t_end) - v_f|| of the truth (velocity seen in LVLH), m/s."""
    position_tol_m: float
    velocity_tol_mps: float
    delta_v_mps: float
    """Paper's Eq. (38) of the applied accelerations: sum_k ||u_k||_2 dt_k, m/s."""
    delta_v_l1_mps: float
    """sum_k ||u_k||_1 dt_k, m/s."""
    energy_m2ps3: float
    """sum_k ||u_k||^2 dt_k, m^2/s^3."""
    cost_value: float
    """The run's value of its cost (as :attr:`~mpc_docking.guidance.rendezvous.RendezvousPlan.
    cost_value`)."""
    max_accel_mps2: float
    """Largest applied per-axis acceleration, m/s^2."""
    max_command_violation_pct: float
    """Largest commanded per-axis excess over the bound before the plant's clipping, %."""
    clipped_steps: int
    solve_time_median_ms: float
    solve_time_p95_ms: float
    solve_time_max_ms: float
    step_time_median_ms: float
    step_time_p95_ms: float
    step_time_max_ms: float
    step_time_p95_pct_of_period: float
    """p95 controller step time in % of the control period Ts."""
    compute_pct_of_tf: float
    """Sum of the controller step times in % of tf (the paper's "CPU time in % of the
    maneuver time")."""
    fallbacks: int
    steps: int
    wall_time_s: float


@dataclass(frozen=True)
class RendezvousRunResult:
    """Everything a closed-loop rendezvous produced."""

    summary: RendezvousRunSummary
    log: dict[str, FloatArray]
    """Per-step columns; ``t`` is the start of the step (the command is held on
    [t, t + dt)), truth states and errors are at its end."""
    steps: list[ControlStep]
    solver_settings: dict[str, object]
    controller_settings: dict[str, object]


@steady_collector()
@single_blas_thread()
def run_rendezvous_closed_loop(
    scenario: Scenario,
    *,
    tf: float,
    cost: RendezvousCost | None = None,
    solver: SolverName = "clarabel",
    navigation_noise: bool = False,
    horizon_intervals: int = RENDEZVOUS_HORIZON_INTERVALS,
    controller: RendezvousController | None = None,
) -> RendezvousRunResult:
    """Fly a dof-3 rendezvous in closed loop against the truth plant to the fixed final time.

    Each control period: navigation estimates the relative state (optionally noisy),
    :class:`~mpc_docking.control.rendezvous.RendezvousController` solves the convex rendezvous
    subproblem from it to the final state at ``tf`` and commands the first interval's LVLH
    force, and the plant (two-body gravity, attitude held in LVLH, per-axis LVLH thrust
    box) integrates it held over the interval (Ts, the last one shortened to end at tf).

    Parameters
    ----------
    scenario : Scenario
        A dof-3 scenario.
    tf : float
        Fixed final time, s.
    cost : str, optional
        Rendezvous cost (default: the scenario's).
    solver : {"clarabel", "osqp", "piqp"}
    navigation_noise : bool
        Use the scenario's ``[navigation]`` position and velocity noise (seeded).
    horizon_intervals : int
        Horizon N_h of the controller.
    controller : RendezvousController, optional
        A prepared controller (default: built from the arguments).
    """
    wall0 = time.perf_counter()
    if scenario.dof != 3:
        raise MpcDockingError(f"run_rendezvous_closed_loop needs a dof-3 scenario; "
                              f"{scenario.name!r} has dof {scenario.dof}")
    if cost is not None and cost not in RENDEZVOUS_COSTS:
        raise MpcDockingError(f"cost must be one of {RENDEZVOUS_COSTS}, not {cost!r}")
    params = plant_parameters_from_scenario(scenario)
    plant = TruthPlant(params, initial_truth_state(scenario))
    nav = Navigator(scenario.attitude_frame, scenario.navigation if navigation_noise else None)
    ctrl = controller or RendezvousController(
        scenario, tf=tf, cost=cost, solver=solver,
        horizon_intervals=horizon_intervals)
    tf = ctrl.tf
    Ts = ctrl.settings.control_period_s
    pb = ctrl.planner.problem
    umax = pb.max_accel_mps2
    rf, vf = pb.x_final[:3], pb.x_final[3:]
    log = RunLog()
    steps: list[ControlStep] = []
    status: RendezvousStatus = "missed"
    reason = ""
    dv = dv1 = energy = 0.0
    max_acc = max_viol = 0.0
    clipped = 0
    last_relative: FloatArray | None = None
    try:
        while tf - plant.truth.t > 1e-9 * Ts:
            est = nav.estimate(plant.truth)
            step = ctrl.step(est)
            dt = step.interval_s
            res = plant.step(step.force_lvlh, np.zeros(3), dt)
            steps.append(step)
            a = res.force_body_applied / params.mass_kg  # LVLH axes in attitude-held mode
            dv += float(np.linalg.norm(a)) * dt
            dv1 += float(np.sum(np.abs(a))) * dt
            energy += float(a @ a) * dt
            max_acc = max(max_acc, float(np.max(np.abs(a))))
            a_cmd = step.force_lvlh / params.mass_kg
            max_viol = max(max_viol, float(np.max(np.abs(a_cmd)) - umax) / umax * 100.0)
            clipped += int(res.clipped)
            last_relative = res.relative
            r, v = res.relative[:3], res.relative[3:]
            log.append(
                t=step.t, dt=dt, rho=r, rho_dot=v, rho_est=est.x[:3], rho_dot_est=est.x[3:],
                force_lvlh_cmd=step.force_lvlh, accel_lvlh=a, clipped=res.clipped,
                status=step.status, reason=step.reason, scp_iterations=step.scp_iterations,
                solve_time_s=step.solve_time_s, step_time_s=step.step_time_s,
                t_final=step.t_dock, terminal_slack=step.terminal_slack,
                position_error_m=float(np.linalg.norm(r - rf)),
                velocity_error_mps=float(np.linalg.norm(v - vf)),
                horizon_real_intervals=int(np.count_nonzero(np.diff(step.plan_t) > 0.0)),
            )
    except Exception as exc:  # nothing escapes: the run ends with the reason
        status, reason = "aborted", (str(exc) if isinstance(exc, MpcDockingError)
                                     else f"{type(exc).__name__}: {exc}")
    final = plant.truth
    # the plant's relative state of the last step is computed before the ECI rounding
    # (ulp(|r|) ~ 1e-9 m at 7000 km), so it resolves the final error better
    if last_relative is not None:
        rho, rho_dot = last_relative[:3], last_relative[3:]
    else:
        rho, rho_dot = final.rho_lvlh, final.rho_dot_lvlh
    ep, ev = float(np.linalg.norm(rho - rf)), float(np.linalg.norm(rho_dot - vf))
    cap = scenario.capture
    if status != "aborted":
        ok = ep <= cap.position_tol_m and ev <= cap.velocity_tol_mps
        status = "captured" if ok else "missed"
        reason = (f"final errors {ep:.3g} m, {ev:.3g} m/s "
                  f"{'within' if ok else 'outside'} the tolerances "
                  f"{cap.position_tol_m:g} m, {cap.velocity_tol_mps:g} m/s")
    kind = ctrl.cost
    w = pb.weight_w
    value = {"fuel": dv, "fuel_l1": dv1, "energy": energy,
             "time_fuel": (1.0 - w) * tf + w * energy}[kind]
    timing = timing_stats_ms(steps)
    total_step = float(sum(s.step_time_s for s in steps))
    summary = RendezvousRunSummary(
        scenario=scenario.name, status=status, reason=reason, solver=ctrl.planner.solver,
        cost=kind, navigation_noise=navigation_noise, tf_s=tf, t_end_s=float(final.t),
        horizon_intervals=ctrl.settings.horizon_intervals, control_period_s=Ts,
        final_position_error_m=ep, final_velocity_error_mps=ev,
        position_tol_m=cap.position_tol_m, velocity_tol_mps=cap.velocity_tol_mps,
        delta_v_mps=dv, delta_v_l1_mps=dv1, energy_m2ps3=energy, cost_value=value,
        max_accel_mps2=max_acc, max_command_violation_pct=max(max_viol, 0.0),
        clipped_steps=clipped, **timing,
        step_time_p95_pct_of_period=100.0 * timing["step_time_p95_ms"] / (1e3 * Ts),
        compute_pct_of_tf=100.0 * total_step / tf,
        fallbacks=sum(s.status == "fallback" for s in steps), steps=len(steps),
        wall_time_s=time.perf_counter() - wall0,
    )
    return RendezvousRunResult(summary=summary, log=log.arrays(), steps=steps,
                               solver_settings=asdict(ctrl.solver),
                               controller_settings=_finite_settings(asdict(ctrl.settings)))
