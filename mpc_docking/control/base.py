"""The receding-horizon control step shared by the docking and the rendezvous controllers.

:class:`RecedingHorizonController` is the machinery: the horizon grid, the previous plan
shifted onto it, the solve, the fallback to the shifted plan when the solve fails or the
step exceeds its time budget (the CPU time of the controller's thread), and the
:class:`ControlStep` record.  Its configurations differ only in what one solve is:
:class:`~mpc_docking.control.docking.MpcController` (dof 6, Michael et al.: a few
real-time SCP iterations on the docking subproblem) and
:class:`~mpc_docking.control.rendezvous.RendezvousController` (dof 3, Bevilacqua et al.:
one convex solve).  Their input is navigation's :class:`~mpc_docking.nav.estimate.Estimate`.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from mpc_docking.control.horizon import HORIZON_INTERVALS
from mpc_docking.guidance.planner import interpolate_nodes
from mpc_docking.nav.estimate import Estimate
from mpc_docking.opt.problem import SubproblemError
from mpc_docking.opt.scp import ScpSettings, Trajectory
from mpc_docking.opt.solvers import (
    SolverSettings,
)

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class ControlStep:
    """The controller's output and diagnostics for one control period."""

    t: float
    force_lvlh: FloatArray
    """Commanded thrust force in LVLH (3,), N."""
    torque_body: FloatArray
    """Commanded body torque (3,), N m."""
    status: str
    """``ok``; ``infeasible``: the new plan was applied but its terminal slack says it misses
    the docking conditions at ``t_dock`` by more than the capture tolerances (the reason
    says which, by how much); ``fallback``: no usable plan (solver failure, time budget),
    the previous plan's control was applied."""
    reason: str
    """Why the step is not ``ok`` (empty when ``ok``)."""
    scp_iterations: int
    solve_time_s: float
    """Wall time of the convex solves of this step, s."""
    step_time_s: float
    """Wall time of the whole controller call, s."""
    t_dock: float
    """Docking time the plan aims at, s."""
    terminal_slack: FloatArray
    """Terminal slack of the last subproblem: position (m), velocity (m/s) (6,); in
    synchronized mode also port axis (unit vector) and angular velocity (rad/s) (12,)."""
    keepout_slack_m: float
    plan_t: FloatArray
    plan: Trajectory
    corridor_slack_m: float = 0.0
    """Largest corridor slack of the last subproblem, m (0 without a corridor)."""
    compute_time_s: float = 0.0
    """CPU time of the controller's thread for the step (:func:`time.thread_time`), s: what
    :attr:`ControllerSettings.time_budget_s` is tested against (the wall time is
    :attr:`step_time_s`)."""

    @property
    def interval_s(self) -> float:
        """Length of the first horizon interval, the one the command is held over, s."""
        return float(self.plan_t[1] - self.plan_t[0])


@dataclass(frozen=True)
class SolveOutcome:
    """What one control step's solve produced (internal to the controllers)."""

    plan: Trajectory | None
    """The new plan, or None when no usable solution was found (fallback)."""
    reason: str
    """Why there is no plan (empty otherwise)."""
    iterations: int
    solve_time_s: float
    terminal_slack: FloatArray
    keepout_slack_m: float = 0.0
    corridor_slack_m: float = 0.0
    scp_status: str = ""
    """How the step's SCP ended (:class:`~mpc_docking.opt.scp.ScpStatus` value; empty: no
    SCP), e.g. ``stalled``."""


@dataclass
class ControllerSettings:
    """Settings of :class:`MpcController` (defaults from the scenario's ``[mpc]``)."""

    horizon_intervals: int = HORIZON_INTERVALS
    scp_iterations: int = 2
    time_budget_s: float = 1.0
    """Largest compute time of one step, s: measured as the CPU time of the controller's
    thread (:func:`time.thread_time`), the time a dedicated flight computer would spend.
    The wall time of a simulation host also counts the other processes it runs, which
    made closed loops depend on the host's load (a step descheduled for a second fell
    back); the wall time is still reported (``step_time_s``)."""
    control_period_s: float = 2.0
    min_horizon_intervals: int = 10
    keepout_margin_m: float = 0.0
    """Added to the keep-out radius in the controller's model (navigation uncertainty), m."""
    scp: ScpSettings = field(default_factory=lambda: ScpSettings(max_iterations=2))


class RecedingHorizonController:
    """The receding-horizon control step shared by the dof-6 and dof-3 controllers.

    Subclasses set ``settings``, ``solver``, ``t_dock`` (the final time the horizon ends at)
    and implement :meth:`initialize` (the initial plan, before the loop), :meth:`_prepare`
    (the reference on the step's grid and whatever the solve needs), :meth:`_solve` and
    :meth:`_command`; :meth:`grid` may be overridden.  :meth:`step` is the control step:
    grid, previous plan shifted onto it, solve, fallback to the shifted plan when the solve
    fails or the step exceeds its time budget, and the :class:`ControlStep` record.
    """

    settings: ControllerSettings
    solver: SolverSettings
    t_dock: float
    _plan: Trajectory | None = None
    _plan_t: FloatArray | None = None
    _events: list[tuple[float, str, str]] | None = None

    # ------------------------------------------------------------------------------
    @property
    def has_plan(self) -> bool:
        """Whether a plan exists (the initial plan has been computed)."""
        return self._plan is not None

    @property
    def current_plan(self) -> Trajectory | None:
        """The current plan (after :meth:`initialize`: the initial plan), or None."""
        return self._plan

    @property
    def plan_times(self) -> FloatArray | None:
        """Absolute node times of the current plan, s (after :meth:`initialize`: the initial
        plan's horizon grid); None before the first plan."""
        return self._plan_t

    def _event(self, t: float, kind: str, detail: str) -> None:
        if self._events is None:
            self._events = []
        self._events.append((float(t), kind, detail))

    def drain_events(self) -> list[tuple[float, str, str]]:
        """Events since the last call, ``(t_s, kind, detail)`` (e.g. ``reschedule``)."""
        out, self._events = self._events or [], []
        return out

    def reschedule(self, t: float, t_dock: float, reason: str) -> None:
        """Aim at a new docking time ``t_dock`` (s) from time ``t`` (logged as an event)."""
        self._event(t, "reschedule", f"docking re-scheduled from {self.t_dock:.6g} s to "
                                     f"{t_dock:.6g} s: {reason}")
        self.t_dock = float(t_dock)

    def terminal_verdict(self, terminal_slack: FloatArray) -> str:
        """Why a plan with this terminal slack misses the docking conditions (empty if it
        meets them); the dof-3 controller does not judge (empty)."""
        return ""

    def terminal_excess(self, terminal_slack: FloatArray) -> float:
        """Largest terminal-slack part over its capture tolerance (<= 1: the plan meets the
        docking conditions); 0 for the dof-3 controller."""
        return 0.0

    # ------------------------------------------------------------------------------
    def grid(self, t: float) -> FloatArray:
        """Absolute node times of the horizon starting at ``t`` (first interval ``Ts``).

        The horizon ends at the scheduled docking time; once that has passed without
        capture, docking is re-scheduled ``min_horizon_intervals * Ts`` ahead.
        """
        s = self.settings
        Ts, N = s.control_period_s, s.horizon_intervals
        if self.t_dock - t < Ts * (1.0 - 1e-9):
            self.reschedule(t, t + s.min_horizon_intervals * Ts,
                            "the scheduled time passed without capture")
        rest = np.linspace(t + Ts, max(self.t_dock, t + Ts), N)
        return np.concatenate([[t], rest])

    def _shifted(self, grid: FloatArray, est: Estimate, attitude: bool = True) -> Trajectory:
        """The previous plan on the new grid: states interpolated, ZOH controls sampled;
        without the attitude states unless ``attitude`` (a caller that rolls them out from
        the torques anyway)."""
        assert self._plan is not None and self._plan_t is not None
        old_t, old = self._plan_t, self._plan
        idx = np.clip(np.searchsorted(old_t, grid[:-1], side="right") - 1, 0, len(old.v) - 1)
        x = interpolate_nodes(old_t, old.x, grid)
        x[0] = est.x
        xa = None if old.xa is None or not attitude else interpolate_nodes(old_t, old.xa, grid)
        return Trajectory(x=x, v=old.v[idx], xa=xa, m=None if old.m is None else old.m[idx])

    def initialize(self, est: Estimate) -> Trajectory:
        """Compute the initial plan at ``est.t`` (before the loop) and keep it."""
        raise NotImplementedError

    def start_from(self, t: FloatArray, plan: Trajectory) -> None:
        """Start from a given plan instead of :meth:`initialize`: node times ``t`` (absolute,
        s) and the plan on them (e.g. a :class:`~mpc_docking.guidance.planner.Plan`'s ``t`` and
        ``trajectory``); the first :meth:`step` shifts it onto its horizon grid."""
        self._plan, self._plan_t = plan, np.asarray(t, dtype=float)

    def _prepare(self, grid: FloatArray, est: Estimate) -> tuple[Trajectory, Any]:
        """The step's reference (its fallback plan) and the solve's context."""
        raise NotImplementedError

    def _solve(self, grid: FloatArray, est: Estimate, ref: Trajectory,
               context: Any) -> SolveOutcome:
        """One step's solve; may raise :class:`SubproblemError` (then: fallback)."""
        raise NotImplementedError

    def _command(self, plan: Trajectory) -> tuple[FloatArray, FloatArray]:
        """The commanded LVLH force (N) and body torque (N m) of a plan's first interval."""
        raise NotImplementedError

    def _no_slack(self) -> FloatArray:
        return np.zeros(6)

    def step(self, est: Estimate) -> ControlStep:
        """One control period: re-plan from the estimate and return the first control."""
        if self._plan is None:
            self.initialize(est)
        t0, c0 = time.perf_counter(), time.thread_time()
        grid = self.grid(est.t)
        ref, context = self._prepare(grid, est)
        status, reason = "ok", ""
        try:
            out = self._solve(grid, est, ref, context)
        except SubproblemError as exc:
            out = SolveOutcome(None, f"solver: {exc}", 0, 0.0, self._no_slack())
        plan = out.plan
        if plan is None:
            plan, status, reason = ref, "fallback", out.reason
        compute = time.thread_time() - c0
        if status == "ok" and compute > self.settings.time_budget_s:
            plan, status = ref, "fallback"
            reason = (f"time budget: {compute:.3f} s of compute > "
                      f"{self.settings.time_budget_s:.3f} s")
        if status == "ok":
            verdict = self.terminal_verdict(out.terminal_slack)
            if verdict:
                status, reason = "infeasible", verdict
        self._plan, self._plan_t = plan, grid
        force, torque = self._command(plan)
        return ControlStep(
            t=est.t, force_lvlh=force, torque_body=torque, status=status, reason=reason,
            scp_iterations=out.iterations, solve_time_s=out.solve_time_s,
            step_time_s=time.perf_counter() - t0, t_dock=float(grid[-1]),
            terminal_slack=out.terminal_slack, keepout_slack_m=out.keepout_slack_m,
            plan_t=grid, plan=plan, corridor_slack_m=out.corridor_slack_m,
            compute_time_s=compute,
        )


def regrid(traj: Trajectory, t_old: FloatArray, t_new: FloatArray) -> Trajectory:
    """A trajectory carried from the grid ``t_old`` onto ``t_new`` (the same span): node
    states interpolated, the ZOH controls averaged over each new interval (the impulse kept).
    The SCP's rollout makes the attitude consistent with the new torques."""
    return Trajectory(
        x=interpolate_nodes(t_old, traj.x, t_new), v=interval_means(t_old, traj.v, t_new),
        xa=None if traj.xa is None else interpolate_nodes(t_old, traj.xa, t_new),
        m=None if traj.m is None else interval_means(t_old, traj.m, t_new))


def interval_means(t_old: FloatArray, u_old: FloatArray, t_new: FloatArray) -> FloatArray:
    """Means over the intervals of ``t_new`` of the zero-order-hold signal ``u_old`` on
    ``t_old`` (held past its end at its last value); a zero-length interval takes the value
    held at its time.  Shapes: ``t_old`` (K+1,), ``u_old`` (K, n), ``t_new`` (M+1,) -> (M, n).
    """
    dt = np.diff(t_old)
    F = np.vstack([np.zeros((1, u_old.shape[1])), np.cumsum(u_old * dt[:, None], axis=0)])
    end = float(t_old[-1])
    tc = np.minimum(t_new, end)
    Fn = np.stack([np.interp(tc, t_old, F[:, i]) for i in range(u_old.shape[1])], axis=1)
    Fn += np.maximum(t_new - end, 0.0)[:, None] * u_old[-1]
    h = np.diff(t_new)
    idx = np.clip(np.searchsorted(t_old, t_new[:-1], side="right") - 1, 0, len(u_old) - 1)
    out: FloatArray = u_old[idx].copy()
    pos = h > 0.0
    out[pos] = (Fn[1:] - Fn[:-1])[pos] / h[pos, None]
    return out
