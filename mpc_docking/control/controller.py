"""Receding-horizon docking controller: real-time successive convexification.

Every control period ``Ts`` :meth:`MpcController.step` receives an :class:`Estimate` (relative
state, servicer and target attitude in the model's frame), predicts the target's docking port
at the scheduled docking time from the target estimate (torque-free Euler/quaternion
propagation), re-convexifies the docking problem about the previous plan shifted to the new
time grid, runs a small number of SCP iterations (real-time iteration) and returns the first
control of the new plan.

Horizon: one compiled subproblem of ``N_h`` intervals; the first interval is always ``Ts``
(the control actually applied, held by the plant), the other ``N_h - 1`` share the time left
until the scheduled docking time ``t_dock``.  The horizon thus shrinks with the remaining
time down to the last period (the grid gets finer as docking approaches, which is where
accuracy matters).  A tumbling port cannot be tracked for long (at 2 m from the spin axis
its acceleration exceeds the thrust bound), so capture must happen at the scheduled time; if
it did not, docking is re-scheduled ``min_horizon_intervals * Ts`` later.  The terminal
docking conditions are soft (slack with an exact penalty, see
:mod:`mpc_docking.opt.blocks.terminal`): every subproblem stays feasible under
disturbances and navigation errors.

Solves: the subproblem is a :class:`~mpc_docking.opt.direct.DirectSubproblem` (the
subproblem's blocks assembled straight into the solvers' sparse data, their workspaces kept
and updated in place: no cvxpy canonicalization per step).  Clarabel runs with the
planner's settings; OSQP with at most :data:`MPC_OSQP_MAX_ITER` ADMM iterations per solve,
warm-started from its previous multipliers and from the previous plan rolled out on the new
grid (:meth:`MpcController._resampled`).  The target is predicted in closed form (Jacobi's
elliptic functions, :func:`predict_target_fast`; DOP853 where that is ill-conditioned).

Initial plan (:meth:`MpcController.initialize`, before the loop): point mode runs the SCP
from the fly-around guess; synchronized mode runs the multi-start of
:mod:`mpc_docking.guidance.synchronized` (guesses that follow the target's rotation, one per roll
about the docking axis at capture and turn direction, screened by a short SCP on a grid of
half the horizon's intervals, the best finished on the horizon grid to a convergence
test).  It is the only multi-start: the control steps only
re-convexify about the shifted plan.

Fallback: if the convex solver fails (after the SCP's own retries) or the step exceeds its
time budget, the controller applies the previous plan's control for the current time (the
shifted tail of the last good plan), records why, and goes on.  A step whose new plan's
terminal slack exceeds the capture tolerances is not ``ok`` but ``infeasible`` (the plan is
applied, the reason says which condition it misses and by how much,
:meth:`MpcController.terminal_verdict`); the closed loop decides from a run of them whether
the capture window is lost.  Docking re-schedules are logged as events
(:meth:`RecedingHorizonController.drain_events`); :meth:`MpcController.set_actuator_limits`
lowers the thrust and torque bounds of the next plans (a degraded thruster axis).

The receding-horizon machinery (the control step: horizon grid, previous plan shifted onto
it, solve, fallback, time budget, the :class:`ControlStep` record) is
:class:`RecedingHorizonController`; its two configurations differ only in what one solve is:

* :class:`MpcController` (dof 6, Michael et al.): a few real-time SCP iterations on the
  docking subproblem, linearized about the shifted plan;
* :class:`RendezvousController` (dof 3, Bevilacqua et al.): the attitude is held in LVLH and
  the problem is convex, so one solve of the *same* convex subproblem the open-loop
  :class:`~mpc_docking.guidance.rendezvous.RendezvousPlanner` solves (``attitude=False``,
  ``thrust_box="lvlh"``, ``keepout=False``, ``terminal="state"``, the cost's thrust cost),
  built and solved by that planner (:meth:`~mpc_docking.guidance.rendezvous.RendezvousPlanner.
  solve_on_grid`) on the shrinking horizon from the current estimate.  The final time is
  fixed (no re-scheduling) and the horizon nodes are control instants (see
  :meth:`RendezvousController.grid`).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, fields, replace
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from mpc_docking.errors import MpcDockingError
from mpc_docking.guidance.docking import (
    CorridorSettings,
    DockingLinearizer,
    DockingModel,
    docking_model,
)
from mpc_docking.guidance.planner import fly_around_guess, interpolate_nodes
from mpc_docking.guidance.rendezvous import RendezvousCost, RendezvousPlanner
from mpc_docking.guidance.synchronized import (
    MultiStartResult,
    MultiStartSettings,
    Screening,
    solve_multistart,
    synchronized_guesses,
)
from mpc_docking.models.target import TargetPrediction, predict_target_fast
from mpc_docking.opt.direct import DirectSubproblem
from mpc_docking.opt.discretization import intervals_for_rate
from mpc_docking.opt.problem import Scaling, SubproblemError, SubproblemSpec
from mpc_docking.opt.scp import ScpSettings, Trajectory, solve_scp
from mpc_docking.opt.solvers import (
    SolverName,
    SolverSettings,
    default_settings,
    mpc_solver,
    require_solver,
    with_changes,
)
from mpc_docking.scenario import Scenario

FloatArray = NDArray[np.float64]
DockingMode = Literal["point", "synchronized"]
INITIAL_PLAN_MAX_VIOLATION = 1e-3
"""Largest nonlinear violation (m, m/s, rad, rad/s) of an unconverged initial plan."""


@dataclass(frozen=True)
class Estimate:
    """What navigation tells the controller at time ``t`` (model frame, SI units)."""

    t: float
    """Time since the scenario epoch, s."""
    x: FloatArray
    """Relative position and velocity of the servicer in target LVLH (6,), m, m/s."""
    xa_servicer: FloatArray
    """Servicer ``[w, q]`` (7,) w.r.t. the model's attitude frame."""
    xa_target: FloatArray
    """Target ``[w, q]`` (7,) w.r.t. the model's attitude frame."""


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

    horizon_intervals: int = 30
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
        )


MAX_HORIZON_INTERVALS = 400
"""Most horizon intervals :func:`horizon_intervals` gives (a step on 400 intervals takes
about 10x one on 30: ~0.2 s of a 2 s control period); a docking that needs more is refused
(:class:`~mpc_docking.errors.MpcDockingError` naming an earlier window)."""


def horizon_intervals(model: DockingModel, t_dock: float, mode: str,
                      multistart: MultiStartSettings | None = None) -> int:
    """The docking controller's horizon intervals: :attr:`ControllerSettings.
    horizon_intervals` (30), or more when a horizon to ``t_dock`` that coarse would turn the
    attitude RK4 beyond :func:`~mpc_docking.opt.discretization.intervals_for_rate` at the
    fastest rate of the target's torque-free tumble (``|w_0| sqrt(J_max / J_min)``) or the
    servicer's initial rate -- on the multi-start's screening grid
    (``ceil(N / screen_coarsening)`` intervals) in synchronized mode.  ``tumbling_target.toml``
    needs 18 and keeps 30 (tests/data/sync_fast.toml, 3.4 deg/s: 26); a docking at 2000 s on
    its 2.2 deg/s target gets 80 (with 30 the initial plan's attitude RK4 diverged)."""
    J = np.asarray(model.inertia_target, dtype=float)
    rate = max(float(np.linalg.norm(model.xa0_target[:3])) * math.sqrt(J.max() / J.min()),
               float(np.linalg.norm(model.xa0_servicer[:3])))
    need = intervals_for_rate(rate, float(t_dock))
    if mode == "synchronized":
        need *= (multistart or MultiStartSettings()).screen_coarsening
    if need > MAX_HORIZON_INTERVALS:
        longest = t_dock * MAX_HORIZON_INTERVALS / need
        raise MpcDockingError(
            f"a docking at t = {t_dock:g} s on a target tumbling at up to "
            f"{math.degrees(rate):.3g} deg/s needs {need} horizon intervals for the attitude "
            f"discretization, more than {MAX_HORIZON_INTERVALS}: schedule it before about "
            f"{longest:.0f} s")
    return max(ControllerSettings.horizon_intervals, need)


def check_horizon(scenario: Scenario, t_dock: float, mode: str) -> None:
    """Before any work: :class:`~mpc_docking.errors.MpcDockingError` when a docking of
    ``scenario`` at ``t_dock`` would need more than :data:`MAX_HORIZON_INTERVALS`
    (:func:`horizon_intervals`)."""
    horizon_intervals(docking_model(scenario), t_dock, mode)


class MpcController(RecedingHorizonController):
    """Receding-horizon controller for the dof-6 docking problem (see module docstring)."""

    def __init__(
        self,
        scenario: Scenario,
        *,
        t_dock: float,
        solver: SolverName | None = None,
        mode: DockingMode = "point",
        settings: ControllerSettings | None = None,
        keepout_margin_m: float = 0.0,
        corridor: CorridorSettings | None = None,
        multistart: MultiStartSettings | None = None,
    ) -> None:
        """``solver``: the control steps' solver (default
        :func:`~mpc_docking.opt.solvers.mpc_solver`: PIQP, Clarabel with a corridor);
        ``corridor``: optional approach corridor (a cone about the target's rotating port
        axis on the last ``corridor.active_time_s`` before docking, see
        :class:`~mpc_docking.guidance.docking.CorridorSettings`); ``multistart``: the synchronized
        initial plan's multi-start (default :class:`~mpc_docking.guidance.synchronized.
        MultiStartSettings`)."""
        mpc = scenario.mpc
        model = docking_model(scenario)
        self.multistart_settings = multistart or MultiStartSettings()
        self.settings = settings or ControllerSettings(
            horizon_intervals=horizon_intervals(model, t_dock, mode, self.multistart_settings),
            scp_iterations=mpc.scp_iterations, time_budget_s=mpc.time_budget_s,
            control_period_s=mpc.control_period_s,
            min_horizon_intervals=mpc.min_horizon_intervals,
            keepout_margin_m=keepout_margin_m,
            scp=ScpSettings(max_iterations=mpc.scp_iterations),
        )
        s = self.settings
        if s.horizon_intervals < 2:
            raise ValueError("horizon_intervals must be at least 2")
        self.model: DockingModel = replace(
            model, keepout_m=model.keepout_m + self.settings.keepout_margin_m)
        self.t_dock = float(t_dock)
        self.solver = mpc_solver_settings(  # installed: else one line
            require_solver(solver or mpc_solver(corridor=corridor is not None)))
        self.mode = mode
        # synchronized docking spins the servicer up to the target's ~2 deg/s: rates scale 10x
        scaling = Scaling(rate_radps=0.01) if mode == "synchronized" else Scaling()
        self.subproblem = DirectSubproblem(SubproblemSpec(
            n_intervals=s.horizon_intervals, thrust_box_attitude=False,
            terminal="synchronized" if mode == "synchronized" else "docking",
            corridor=corridor is not None,
        ), scaling)
        self.corridor = corridor
        self.capture = scenario.capture
        self._screen_sub: DirectSubproblem | None = None
        self.multistart: MultiStartResult | None = None
        """The last synchronized initial plan's multi-start (starts, costs), or None."""
        self._plan: Trajectory | None = None
        self._plan_t: FloatArray | None = None
        self._nominal_bounds = (self.model.max_thrust_N, self.model.max_torque_Nm)
        """The model's thrust and torque bounds as built (``reset`` undoes
        :meth:`set_actuator_limits`)."""

    # ------------------------------------------------------------------------------
    def set_actuator_limits(self, max_thrust_N: float | FloatArray,
                            max_torque_Nm: float) -> None:
        """New thrust (N: one bound for every body axis, or one per axis, e.g. a degraded
        or lost axis beside healthy ones) and torque (N m) bounds for the next plans."""
        thrust = np.asarray(max_thrust_N, dtype=float)
        if thrust.shape not in ((), (3,)) or not (np.all(thrust >= 0.0)
                                                  and max_torque_Nm >= 0.0):
            raise ValueError(f"bounds must be non-negative (thrust: one or three), not "
                             f"{max_thrust_N!r}, {max_torque_Nm!r}")
        bound: float | FloatArray = float(thrust) if thrust.ndim == 0 else thrust.copy()
        self.model = replace(self.model, max_thrust_N=bound,
                             max_torque_Nm=float(max_torque_Nm))

    def _slack_parts(self, terminal_slack: FloatArray) -> list[tuple[str, float, float, str]]:
        c, e = self.capture, np.asarray(terminal_slack, dtype=float)
        parts = [("position", float(np.linalg.norm(e[0:3])), c.position_tol_m, "m"),
                 ("velocity", float(np.linalg.norm(e[3:6])), c.velocity_tol_mps, "m/s")]
        if e.size >= 12:
            parts += [("port axis", float(np.linalg.norm(e[6:9])),
                       2.0 * math.sin(math.radians(c.attitude_tol_deg) / 2.0), "(unit)"),
                      ("rate", float(np.linalg.norm(e[9:12])),
                       math.radians(c.rate_tol_degps), "rad/s")]
        return parts

    def terminal_excess(self, terminal_slack: FloatArray) -> float:
        """Largest terminal-slack part over its capture tolerance (see
        :meth:`terminal_verdict`); above 1 the plan misses the docking conditions."""
        worst = 0.0
        for _, v, tol, _ in self._slack_parts(terminal_slack):
            if not v <= tol:  # NaN included
                worst = max(worst, v / tol if tol > 0.0 and math.isfinite(v) else math.inf)
            elif tol > 0.0:
                worst = max(worst, v / tol)
        return worst

    def terminal_verdict(self, terminal_slack: FloatArray) -> str:
        """Why the plan misses the docking conditions at ``t_dock``: a terminal-slack part
        above its capture tolerance (position m, velocity m/s; synchronized: port axes
        ``|u_S + u_T| = 2 sin(angle / 2)``, angular velocity rad/s); empty if none."""
        bad = [f"{name} slack {v:.3g} > {tol:.3g} {unit}"
               for name, v, tol, unit in self._slack_parts(terminal_slack) if not v <= tol]
        return ("plan misses the docking conditions at t_dock: " + ", ".join(bad)) if bad else ""

    def _linearizer(self, est: Estimate, grid: FloatArray) -> DockingLinearizer:
        m = self.model
        # the corridor needs the target's port axis at every node: predict on the whole grid
        # (grid[0] = est.t; on unique times, the last period's grid repeats t_dock);
        # otherwise only the docking time is needed
        times, back = (np.unique(grid, return_inverse=True) if self.corridor is not None
                       else (np.array([est.t, grid[-1]]), None))
        target = self.predict_target(est, times)
        if back is not None:
            target = TargetPrediction(*(np.asarray(getattr(target, f.name))[back]
                                        for f in fields(target)))
        return DockingLinearizer(m, grid, target, self.subproblem.scaling, x0=est.x,
                                 xa0=est.xa_servicer, synchronized=self.mode == "synchronized",
                                 corridor=self.corridor)

    def initialize(self, est: Estimate, max_iterations: int = 60) -> Trajectory:
        """Initial plan on the horizon grid at ``est.t`` (before the loop, or on re-schedule).

        Point mode: the SCP from the fly-around guess, run to convergence or
        ``max_iterations``.  Synchronized mode: the multi-start of
        :mod:`mpc_docking.guidance.synchronized` (guesses that follow the target's rotation, one per
        roll about the docking axis at capture and turn direction, screened, the best
        finished to its convergence test, :attr:`multistart`); ``max_iterations`` is not
        used.  An unconverged plan is accepted when its nonlinear violation is below
        ``INITIAL_PLAN_MAX_VIOLATION`` (the real-time iterations go on improving it
        online); otherwise :class:`MpcDockingError` says why.
        """
        grid = self.grid(est.t)
        lin = self._linearizer(est, grid)
        # the initial plan is computed once, before the loop, by the interior-point solver
        # (a cold start from a guess is far from any ADMM warm start), with the controller's
        # Clarabel settings (no iterative refinement: measured on four dispersed draws of
        # tumbling_target, the same SCP iterations and plans to 1e-6, 12 % less time)
        solver = mpc_solver_settings("clarabel")
        if self.mode == "synchronized":
            return self._initialize_synchronized(est, grid, lin, solver)
        guess = fly_around_guess(self.model, self.settings.horizon_intervals,
                                 grid[-1] - grid[0])
        res = solve_scp(self.subproblem, lin, guess, solver,
                        ScpSettings(max_iterations=max_iterations), lin.project)
        if not res.converged and res.max_violation > INITIAL_PLAN_MAX_VIOLATION:
            raise MpcDockingError(
                f"no usable initial plan after {max_iterations} SCP iterations "
                f"(violation {res.max_violation:.2e} > {INITIAL_PLAN_MAX_VIOLATION:g}; "
                f"{res.reason})")
        self._plan, self._plan_t = res.trajectory, grid
        return res.trajectory

    def predict_target(self, est: Estimate, times: FloatArray) -> TargetPrediction:
        """The target's prediction from the estimate ``est`` at ``times`` (s) with the
        controller's model (:func:`predict_target_fast`; its DOP853 fallback at rtol 1e-10,
        atol 1e-12)."""
        m = self.model
        return predict_target_fast(
            est.xa_target[3:], est.xa_target[:3], m.inertia_target, m.port_target_body,
            times, mean_motion=m.mean_motion, attitude_frame=m.attitude_frame,
            rtol=1e-10, atol=1e-12)

    def _screening_subproblem(self, n_intervals: int) -> DirectSubproblem:
        """The multi-start's screening subproblem on ``n_intervals`` (built once)."""
        sub = self._screen_sub
        if sub is None or sub.spec.n_intervals != n_intervals:
            sub = DirectSubproblem(replace(self.subproblem.spec, n_intervals=n_intervals),
                                   self.subproblem.scaling)
            self._screen_sub = sub
        return sub

    def _initialize_synchronized(self, est: Estimate, grid: FloatArray,
                                 lin: DockingLinearizer, solver: SolverSettings) -> Trajectory:
        m = self.model
        cfg = replace(self.multistart_settings, max_violation=INITIAL_PLAN_MAX_VIOLATION)
        n_screen = math.ceil(self.settings.horizon_intervals / cfg.screen_coarsening)
        screening: Screening | None = None
        if n_screen < self.settings.horizon_intervals:
            coarse = np.linspace(grid[0], grid[-1], n_screen + 1)
            guesses = synchronized_guesses(m, coarse, est.x, est.xa_servicer,
                                           self.predict_target(est, coarse), cfg.rolls)
            screening = Screening(self._screening_subproblem(n_screen),
                                  self._linearizer(est, coarse), guesses,
                                  lambda traj: regrid(traj, coarse, grid))
        else:
            guesses = synchronized_guesses(m, grid, est.x, est.xa_servicer,
                                           self.predict_target(est, grid), cfg.rolls)
        result = solve_multistart(self.subproblem, lin, guesses, solver, cfg,
                                  screening_grid=screening)
        self.multistart = result
        if result.best is None:
            worst = min((o.max_violation for o in result.outcomes), default=np.inf)
            raise MpcDockingError(
                f"no usable synchronized initial plan from {len(guesses)} starts "
                f"({result.iterations} SCP iterations; smallest violation {worst:.2e} > "
                f"{INITIAL_PLAN_MAX_VIOLATION:g})")
        self._plan, self._plan_t = result.best.trajectory, grid
        return result.best.trajectory

    def _no_slack(self) -> FloatArray:
        return np.zeros(12 if self.mode == "synchronized" else 6)

    def _prepare(self, grid: FloatArray, est: Estimate) -> tuple[Trajectory, Any]:
        lin = self._linearizer(est, grid)
        if self.subproblem.backend(self.solver).primal_warm_start:
            self.subproblem.set_primal_guess(self._resampled(grid, est, lin))
        # the attitude is rolled out from the estimate under the shifted torques
        return lin.project(self._shifted(grid, est, attitude=False)), lin

    def _resampled(self, grid: FloatArray, est: Estimate, lin: DockingLinearizer) -> Trajectory:
        """The previous plan carried onto the new grid as a trajectory of the model: OSQP's
        primal warm start (the reference, the trust region's centre, stays the previous
        plan shifted, :meth:`_shifted`).

        The held controls are averaged over each new interval (the impulse of the previous
        plan is kept on every interval) and both the translation (exact HCW matrices of the
        new grid) and the attitude (:meth:`~mpc_docking.guidance.docking.DockingLinearizer.project`)
        are rolled out from the estimate: a point that satisfies the subproblem's dynamics.
        The shifted reference (interpolated states, sampled controls) has defects on every
        interval, which ADMM had to remove first when started there (measured on the
        tumbling-target closed loop: median 3 800 ADMM iterations per solve instead of 140).
        Used as the reference itself, the rollout drifts from the previous plan and the
        corridor runs got worse (short case: cost +45 %, 0.5 deg outside the cone): it is
        only a warm start.
        """
        assert self._plan is not None and self._plan_t is not None
        old_t, old = self._plan_t, self._plan
        assert old.m is not None
        v = interval_means(old_t, old.v, grid)
        m = interval_means(old_t, old.m, grid)
        x = np.empty((grid.size, 6))
        x[0] = est.x
        for k in range(grid.size - 1):
            x[k + 1] = lin.Ad[k] @ x[k] + lin.Bd[k] @ v[k]
        return lin.project(Trajectory(x=x, v=v, m=m))

    def _solve(self, grid: FloatArray, est: Estimate, ref: Trajectory,
               context: Any) -> SolveOutcome:
        lin: DockingLinearizer = context

        def project(traj: Trajectory) -> Trajectory:
            return traj if traj is ref else lin.project(traj)  # ref: projected already

        res = solve_scp(self.subproblem, lin, ref, self.solver, self.settings.scp, project,
                        merit_only=lin.merit)
        slack, keepout_slack, corridor_slack = self._no_slack(), 0.0, 0.0
        if res.last_solution is not None:
            slack = res.last_solution.terminal_slack
            ks = res.last_solution.keepout_slack_m
            keepout_slack = float(np.max(ks)) if ks is not None else 0.0
            cs = res.last_solution.corridor_slack_m
            corridor_slack = float(np.max(cs)) if cs is not None else 0.0
        if not res.history:  # every solve of this step failed (retried inside the SCP)
            return SolveOutcome(None, "solver: no subproblem solved", 0, res.solve_time_s,
                                slack, keepout_slack, corridor_slack)
        return SolveOutcome(res.trajectory, "", len(res.history), res.solve_time_s, slack,
                            keepout_slack, corridor_slack, res.status.value)

    def _command(self, plan: Trajectory) -> tuple[FloatArray, FloatArray]:
        assert plan.m is not None
        return plan.v[0].copy(), plan.m[0].copy()

    @property
    def fallback_solves(self) -> int:
        """Subproblems the solver ended without an accurate solution that its settings'
        ``fallback`` solved again (the horizon's and the screening grid's subproblems)."""
        screen = 0 if self._screen_sub is None else self._screen_sub.fallback_solves
        return self.subproblem.fallback_solves + screen

    def reset(self, t_dock: float, initial: Estimate | None = None) -> None:
        """Forget the plan, the events, lowered actuator limits and all solver state, so this
        compiled controller can fly another run (a campaign reuses one per worker process).

        ``t_dock``: the new scheduled docking time, s.  ``initial``: the new run's first
        estimate; the model's initial state (used by the initial guess) becomes it.  The
        solver workspaces and warm starts are dropped (the first solve sets them up again),
        so a run after ``reset`` is the same as on a fresh controller, whatever ran before.
        """
        self._plan, self._plan_t = None, None
        self._events = []
        self.t_dock = float(t_dock)
        thrust, torque = self._nominal_bounds  # a degraded axis of the last run is not this one's
        self.model = replace(self.model, max_thrust_N=thrust, max_torque_Nm=torque)
        if initial is not None:
            self.model = replace(self.model, x0=np.array(initial.x, dtype=float),
                                 xa0_servicer=np.array(initial.xa_servicer, dtype=float),
                                 xa0_target=np.array(initial.xa_target, dtype=float))
        self.subproblem.reset()
        self.subproblem.recorder = None
        if self._screen_sub is not None:
            self._screen_sub.reset()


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


MPC_OSQP_RESCUE_ITER = 5000
"""ADMM iterations in all that a capped OSQP solve in the controller may go on to when its
residuals are still too large (``SolverSettings.max_iter_rescue``).  Measured with OSQP
(with the staged solve reporting a loose stage cut by the cap as inaccurate, and the SCP
rejecting an inaccurate solve's predicted increase): both acceptance scenarios dock in
every mode (point, synchronized, noise, corridor); the short test case (Ts = 4 s) times out
-- its subproblems need 10 000-20 000 ADMM iterations cold (the keep-out arc); with 12 000
it still times out (6 cm short, 430 ms per step median)."""
MPC_OSQP_MAX_ITER = 1000
"""ADMM iteration limit of OSQP in the receding-horizon controller (the planner's default is
5000): a solve that reaches it is used when its residuals are below the settings'
``accept_residual`` (the SCP's merit test and the next control period correct the rest).
Measured on the tumbling-target closed loop (N = 30): the median solve needs 25-75
iterations, the subproblems of the keep-out arc (the servicer sliding along the sphere,
many active half-spaces coupled through the dynamics) 1 000-5 000; cold, without the
keep-out rows, the same subproblems need ~200 (row scaling, rho, alpha, sigma and a
condensed formulation did not remove it: ADMM's weakness, not a setting)."""


MPC_PIQP_MAX_ITER = 40
"""PIQP's iteration limit in the receding-horizon controller (its own default is 250): a
subproblem that needs more is solved again by the fallback, Clarabel.  Derived from the
costs, measured on the synchronized closed loops of the seed (michael2013_tumbling) and a
drift start (sync_drift): PIQP's solves need 17 iterations (median; 90 % within 20), one
iteration costs about 0.2 ms, Clarabel's whole solve of the same subproblem about 30 PIQP
iterations; the few stalled solves (a duality gap stuck at 1e-8 to 1e-5, 28 of 420 on the
seed) ran all 250 iterations (50 ms) before the fallback.  Twice the 90th percentile leaves
the usual solve untouched and bounds a stall's waste to about 8 ms.  Measured against the
limit 250 (each run's CPU, the multi-start included): the seed 5.56 s against 6.92, the
drift start 4.00 against 4.37, the main job 4.08 against 4.25, the same capture errors and
costs (to the printed digits), 0 fallback steps."""


def mpc_solver_settings(name: SolverName) -> SolverSettings:
    """The convex solver settings of the receding-horizon controller.

    Clarabel: without iterative refinement -- the KKT solves of the small horizon problem
    are accurate enough without it: the same iterations and solutions (to 1e-6 N), 40 % less
    time (measured on the closed-loop subproblems, N = 30; on the planner's N = 210 it
    saved interior-point iterations, so the planner keeps it).  OSQP: at most
    :data:`MPC_OSQP_MAX_ITER` ADMM iterations per solve.  Other solvers (PIQP): their
    :func:`~mpc_docking.opt.solvers.default_settings` (:data:`MPC_SETTINGS` by name), PIQP
    with Clarabel as its ``fallback`` (a subproblem PIQP ends inaccurately, e.g. on a stalled
    duality gap, is solved again by Clarabel instead of becoming a fallback step)."""
    return with_changes(default_settings(name), MPC_SETTINGS.get(name, {}),
                        mpc_solver_settings)


MPC_SETTINGS: dict[str, dict[str, Any]] = {
    "clarabel": {"refine": False},
    "osqp": {"max_iter": MPC_OSQP_MAX_ITER, "max_iter_rescue": MPC_OSQP_RESCUE_ITER},
    "piqp": {"fallback": "clarabel", "max_iter": MPC_PIQP_MAX_ITER, "reuse_scaling": True},
}
"""The controller's changes to :func:`~mpc_docking.opt.solvers.default_settings`, by solver
(none for a solver without a row; ``fallback``: the name of the solver whose controller
settings solve a subproblem again that this one ends inaccurately).  PIQP: measured on a
2 deg/s three-axis tumbler, 5 fallback steps (its duality gap stalled at 388-408 s) without,
none with, the same cost (10.658) and docking error (1.6e-4 m); its iteration limit is
:data:`MPC_PIQP_MAX_ITER`; its scaling is the first step's (``reuse_scaling``; measured on the
main job, three flights each, alternating in one process: step median 6.24-6.38 ms against
6.55-6.88, the same cost, docking error and Clarabel re-solves)."""


RENDEZVOUS_HORIZON_INTERVALS = 60
"""Default horizon N_h of :class:`RendezvousController` (intervals)."""

RENDEZVOUS_MPC_OSQP_MAX_ITER = 4000
"""ADMM iteration limit of OSQP in :class:`RendezvousController` (the open-loop
rendezvous planner's is 100 000, :func:`~mpc_docking.guidance.rendezvous.rendezvous_settings`); a
capped solve is used when its residuals are below the settings' ``accept_residual``
(1e-5: the next control period re-solves from the truth).  Measured on
bevilacqua2008_case1 with the ``fuel_l1`` LP (N_h = 60): with the planner's limit many
steps took the whole 100 000 iterations (2.4-3.7 s each, several ending inaccurate), so a
303-step run took over 14 min; with 4 000 it captured (final errors 6.6e-10 m, 6.5e-13 m/s)
with every step ok and delta-v 1.0015 times the open-loop optimum, in 43 s (20 000: 140 s,
1.0020; cases 2 and 3 also captured).  ADMM stays the weak solver of this LP: from a start
elsewhere ([30, -80, 10] m, 6000 s) it captured with final errors 1.5e-3 m and
2.7e-4 m/s and delta-v 1.106 times the open loop (Clarabel and PIQP: 1e-6 m, 1.005), the
same with 1e-7 residuals and a 20 000-iteration rescue."""


def rendezvous_mpc_settings(name: SolverName) -> SolverSettings:
    """The convex solver settings of :class:`RendezvousController`: the rendezvous
    planner's (:func:`~mpc_docking.guidance.rendezvous.rendezvous_settings`), with OSQP's iterations
    capped at :data:`RENDEZVOUS_MPC_OSQP_MAX_ITER` per control step."""
    from mpc_docking.guidance.rendezvous import rendezvous_settings

    return with_changes(rendezvous_settings(name), RENDEZVOUS_MPC_SETTINGS.get(name, {}),
                        rendezvous_mpc_settings)


RENDEZVOUS_MPC_SETTINGS: dict[str, dict[str, Any]] = {
    "osqp": {"max_iter": RENDEZVOUS_MPC_OSQP_MAX_ITER, "accept_residual": 1e-5},
}
""":class:`RendezvousController`'s changes to the rendezvous planner's settings, by solver
(none for a solver without a row)."""


class RendezvousController(RecedingHorizonController):
    """Receding-horizon controller for the dof-3 rendezvous (see the module docstring).

    Every step solves the rendezvous subproblem once, from the current estimate to the
    required final state at the fixed final time ``tf``, on the horizon :meth:`grid`, about
    the previous plan shifted onto it, and returns the first interval's force.  The
    objective is divided by one normalization, computed once from the initial state on
    the initial horizon (:meth:`~mpc_docking.guidance.rendezvous.RendezvousPlanner.
    cost_normalization`): the terminal conditions' exact penalty then stays exact as the
    distance to go shrinks (a per-step normalization would scale the fuel cost up with
    1 / distance and let the penalty give the last centimetres away).

    Parameters
    ----------
    scenario : Scenario
        A ``dof = 3`` scenario (its ``[mpc]`` gives Ts, the time budget).
    tf : float
        Fixed final time, s (absolute, from the scenario epoch).
    cost : str, optional
        Rendezvous cost (default: the scenario's); ``time_fuel`` at a fixed tf minimizes
        ``w int ||u||^2 dt``.
    solver : {"clarabel", "osqp", "piqp"}
        OSQP cannot solve the ``fuel`` SOCP.
    horizon_intervals : int
        Horizon length N_h in intervals.
    settings : ControllerSettings, optional
        Overrides the scenario's ``[mpc]`` and ``horizon_intervals``.
    """

    def __init__(
        self,
        scenario: Scenario,
        *,
        tf: float,
        cost: RendezvousCost | None = None,
        solver: SolverName = "clarabel",
        horizon_intervals: int = RENDEZVOUS_HORIZON_INTERVALS,
        settings: ControllerSettings | None = None,
    ) -> None:
        mpc = scenario.mpc
        self.settings = settings or ControllerSettings(
            horizon_intervals=horizon_intervals, scp_iterations=1,
            time_budget_s=mpc.time_budget_s, control_period_s=mpc.control_period_s,
            min_horizon_intervals=mpc.min_horizon_intervals,
            scp=ScpSettings(max_iterations=1),
        )
        if self.settings.horizon_intervals < 2:
            raise ValueError("horizon_intervals must be at least 2")
        self.planner: RendezvousPlanner = RendezvousPlanner(
            scenario, self.settings.horizon_intervals, solver,
            settings=rendezvous_mpc_settings(require_solver(solver)))
        self.cost: RendezvousCost = cost or self.planner.problem.cost
        self.planner.subproblem(self.cost)  # build now (raises for OSQP with the SOCP)
        self.solver = self.planner.settings
        self.t_dock = float(tf)
        if not self.t_dock > 0.0:
            raise ValueError(f"tf must be positive, not {tf!r}")
        self.normalization: float | None = None
        self._plan: Trajectory | None = None
        self._plan_t: FloatArray | None = None

    @property
    def tf(self) -> float:
        """The fixed final time, s."""
        return self.t_dock

    def grid(self, t: float) -> FloatArray:
        """Horizon nodes from ``t`` to ``tf`` on the control instants ``t + j Ts``.

        With ``M = ceil((tf - t) / Ts)`` control periods left (the last one shortened to end
        at tf): if ``M <= N_h`` the nodes are those instants, padded with zero-length
        intervals at tf (the horizon shrinks to the periods that remain, and every plan is
        exactly realizable by the loop); otherwise the first interval is Ts and the other
        ``N_h - 1`` intervals span whole numbers of control periods (move blocking), as
        equal as possible.  There is no re-scheduling: the final time is fixed.
        """
        s = self.settings
        Ts, N = s.control_period_s, s.horizon_intervals
        left = self.t_dock - t
        if not left > 1e-9 * Ts:
            raise MpcDockingError(f"no time left: t = {t!r} s, tf = {self.t_dock!r} s")
        M = max(1, math.ceil(left / Ts - 1e-9))
        if M <= N:
            k = np.concatenate([np.arange(M + 1), np.full(N - M, M)]).astype(float)
        else:
            k = np.concatenate([[0.0], np.floor(np.linspace(1.0, M, N) + 0.5)])
        nodes_s: FloatArray = np.minimum(t + Ts * k, self.t_dock)
        return nodes_s

    def initialize(self, est: Estimate) -> Trajectory:
        """The initial plan at ``est.t`` (also fixes the objective normalization)."""
        grid = self.grid(est.t)
        real = np.concatenate([[True], np.diff(grid) > 0.0])
        self.normalization = self.planner.cost_normalization(grid[real], est.x, self.cost)
        plan = self.planner.solve_on_grid(grid, est.x, self.cost,
                                          normalization=self.normalization, verify=False)
        traj = Trajectory(x=plan.x, v=plan.u * self.planner.problem.mass_kg)
        self._plan, self._plan_t = traj, grid
        return traj

    def _prepare(self, grid: FloatArray, est: Estimate) -> tuple[Trajectory, Any]:
        return self._shifted(grid, est), None

    def _solve(self, grid: FloatArray, est: Estimate, ref: Trajectory,
               context: Any) -> SolveOutcome:
        plan = self.planner.solve_on_grid(
            grid, est.x, self.cost, normalization=self.normalization,
            reference=(ref.x, ref.v), verify=False)
        traj = Trajectory(x=plan.x, v=plan.u * self.planner.problem.mass_kg)
        return SolveOutcome(traj, "", 1, plan.solve_time_s, plan.terminal_slack)

    def _command(self, plan: Trajectory) -> tuple[FloatArray, FloatArray]:
        # the solver meets the box to its tolerance (~1e-8 relative): clip the round-off
        vmax = self.planner.problem.max_thrust_N
        return np.clip(plan.v[0], -vmax, vmax), np.zeros(3)
