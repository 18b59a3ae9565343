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

The control step itself (grid, shifted plan, solve, fallback, time budget) is
:class:`~mpc_docking.control.base.RecedingHorizonController`; the dof-3 rendezvous
controller is :mod:`mpc_docking.control.rendezvous`.
"""

from __future__ import annotations

import math
from dataclasses import fields, replace
from typing import Any, Literal

import numpy as np

from mpc_docking.control.base import (
    ControllerSettings,
    FloatArray,
    RecedingHorizonController,
    SolveOutcome,
    interval_means,
    regrid,
)
from mpc_docking.control.horizon import (
    MAX_HORIZON_INTERVALS as MAX_HORIZON_INTERVALS,  # re-exported
)
from mpc_docking.control.horizon import check_horizon as check_horizon
from mpc_docking.control.horizon import needed_intervals
from mpc_docking.errors import MpcDockingError
from mpc_docking.guidance.docking import (
    CorridorSettings,
    DockingLinearizer,
    DockingModel,
    docking_model,
)
from mpc_docking.guidance.planner import fly_around_guess
from mpc_docking.guidance.synchronized import (
    MultiStartResult,
    MultiStartSettings,
    Screening,
    solve_multistart,
    synchronized_guesses,
)
from mpc_docking.models.target import TargetPrediction, predict_target_fast
from mpc_docking.nav.estimate import Estimate
from mpc_docking.opt.direct import DirectSubproblem
from mpc_docking.opt.problem import Scaling, SubproblemSpec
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

DockingMode = Literal["point", "synchronized"]


INITIAL_PLAN_MAX_VIOLATION = 1e-3
"""Largest nonlinear violation (m, m/s, rad, rad/s) of an unconverged initial plan."""


MPC_THRUST_TURN = True
"""Whether the controller's subproblems linearize the body-held thrust's input matrices in
the attitude (``SubproblemSpec.thrust_turn``), as the planner does; False freezes them at
the reference (the shifted plan's attitude, re-linearized every period).  Linearized: the
synchronized multi-start (which solves the controller's subproblem) converges to a plan
consistent with its own attitude, and the measured targets dock near their synchronized
optimum (tests/test_sync_closed_loop.py: sync_triaxial 12.7, sync_fast 44.1); frozen, the
multi-start's coarse screening settled in other basins (15.8, +24 %; 46.8, +6 %).  Measured
on the default scenario (one process, the 2-core machine shared): linearized solve median
9.1 ms, step 15.7 ms, capture velocity error 1.8e-9 m/s; frozen 4.8 ms, 9.7 ms, 5.2e-9 m/s
(the LVLH-held model before: 7.4 ms, 9.1 ms, 2.6e-5 m/s)."""


def horizon_intervals(model: DockingModel, t_dock: float, mode: str,
                      multistart: MultiStartSettings | None = None) -> int:
    """The docking controller's horizon intervals (:func:`mpc_docking.control.horizon.
    needed_intervals`) for ``model``."""
    return needed_intervals(
        model.inertia_target, model.xa0_target[:3], model.xa0_servicer[:3], t_dock, mode,
        (multistart or MultiStartSettings()).screen_coarsening)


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
        self._keepout_radius_m = float(model.keepout_m)
        self.model: DockingModel = replace(
            model, keepout_m=model.keepout_m + self.settings.keepout_margin_m)
        self.keepout_margin_now_m = float(self.settings.keepout_margin_m)
        """The keep-out margin of the next plans, m (:meth:`set_keepout_margin`)."""
        self._nominal_inertia = np.array(model.inertia_target, dtype=float)
        self.t_dock = float(t_dock)
        self.solver = mpc_solver_settings(  # installed: else one line
            require_solver(solver or mpc_solver(corridor=corridor is not None)))
        self.mode = mode
        # synchronized docking spins the servicer up to the target's ~2 deg/s: rates scale 10x
        scaling = Scaling(rate_radps=0.01) if mode == "synchronized" else Scaling()
        self.subproblem = DirectSubproblem(SubproblemSpec(
            n_intervals=s.horizon_intervals, thrust_box_attitude=False,
            thrust_turn=MPC_THRUST_TURN,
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
        self._trust: tuple[float, float] | None = None
        """The real-time SCP's trust weight and growth carried to the next step (None: the
        configured start; a new plan resets it)."""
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

    def set_target_inertia(self, inertia_kgm2: FloatArray) -> None:
        """The target's principal moments (kg m^2) the next plans predict its motion with
        (navigation's estimate; torque-free motion depends on their ratios only)."""
        J = np.array(inertia_kgm2, dtype=float).reshape(3)
        if not (np.all(np.isfinite(J)) and np.all(J > 0.0)):
            raise ValueError(f"inertia must be 3 positive moments, got {inertia_kgm2!r}")
        self.model = replace(self.model, inertia_target=J)

    def set_keepout_margin(self, margin_m: float) -> None:
        """The keep-out margin (m) of the next plans: the model's keep-out radius becomes the
        scenario's plus ``margin_m`` (navigation's uncertainty widens it)."""
        if not (math.isfinite(margin_m) and margin_m >= 0.0):
            raise ValueError(f"margin_m must be non-negative and finite, got {margin_m!r}")
        self.model = replace(self.model, keepout_m=self._keepout_radius_m + float(margin_m))
        self.keepout_margin_now_m = float(margin_m)

    def _slack_parts(self, terminal_slack: FloatArray) -> list[tuple[str, float, float, str]]:
        c, e = self.capture, np.asarray(terminal_slack, dtype=float)
        parts = [("position", float(np.linalg.norm(e[0:3])), c.position_tol_m, "m"),
                 ("velocity", float(np.linalg.norm(e[3:6])), c.velocity_tol_mps, "m/s")]
        if e.size >= 12:
            # the relative-attitude error 2 sin(theta / 2) (models.ports)
            att_tol = math.radians(c.relative_attitude_tol_deg)
            parts += [("attitude", float(np.linalg.norm(e[6:9])),
                       2.0 * math.sin(att_tol / 2.0), "(2 sin(angle/2))"),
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
                                 corridor=self.corridor,
                                 thrust_turn=self.subproblem.spec.thrust_turn)

    def initialize(self, est: Estimate, max_iterations: int = 60) -> Trajectory:
        """Initial plan on the horizon grid at ``est.t`` (before the loop, or on re-schedule).

        Point mode: the SCP from the fly-around guess, run to convergence or
        ``max_iterations``.  Synchronized mode: the multi-start of
        :mod:`mpc_docking.guidance.synchronized` (guesses that follow the target's rotation
        onto the mated attitude, one per turn direction, screened, the best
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
                        ScpSettings(max_iterations=max_iterations), lin.project,
                        project_initial=lin.project_attitude)
        if not res.converged and res.max_violation > INITIAL_PLAN_MAX_VIOLATION:
            raise MpcDockingError(
                f"no usable initial plan after {max_iterations} SCP iterations "
                f"(violation {res.max_violation:.2e} > {INITIAL_PLAN_MAX_VIOLATION:g}; "
                f"{res.reason})")
        self._plan, self._plan_t, self._trust = res.trajectory, grid, None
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
                                           self.predict_target(est, coarse))
            screening = Screening(self._screening_subproblem(n_screen),
                                  self._linearizer(est, coarse), guesses,
                                  lambda traj: regrid(traj, coarse, grid))
        else:
            guesses = synchronized_guesses(m, grid, est.x, est.xa_servicer,
                                           self.predict_target(est, grid))
        result = solve_multistart(self.subproblem, lin, guesses, solver, cfg,
                                  screening_grid=screening)
        self.multistart = result
        if result.best is None:
            worst = min((o.max_violation for o in result.outcomes), default=np.inf)
            raise MpcDockingError(
                f"no usable synchronized initial plan from {len(guesses)} starts "
                f"({result.iterations} SCP iterations; smallest violation {worst:.2e} > "
                f"{INITIAL_PLAN_MAX_VIOLATION:g})")
        self._plan, self._plan_t, self._trust = result.best.trajectory, grid, None
        return result.best.trajectory

    def _no_slack(self) -> FloatArray:
        return np.zeros(12 if self.mode == "synchronized" else 6)

    def _prepare(self, grid: FloatArray, est: Estimate) -> tuple[Trajectory, Any]:
        lin = self._linearizer(est, grid)
        if self.subproblem.backend(self.solver).primal_warm_start:
            self.subproblem.set_primal_guess(self._resampled(grid, est, lin))
        # the attitude is rolled out from the estimate under the shifted torques
        return lin.project_attitude(self._shifted(grid, est, attitude=False)), lin

    def _resampled(self, grid: FloatArray, est: Estimate, lin: DockingLinearizer) -> Trajectory:
        """The previous plan carried onto the new grid as a trajectory of the model: OSQP's
        primal warm start (the reference, the trust region's centre, stays the previous
        plan shifted, :meth:`_shifted`).

        The held controls are averaged over each new interval (the impulse of the previous
        plan is kept on every interval) and both the attitude
        (:meth:`~mpc_docking.guidance.docking.DockingLinearizer.project`) and the
        translation (exact HCW matrices of the new grid, the thrust held in body axes along
        the rolled-out attitude)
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
        return lin.project(Trajectory(x=np.zeros((grid.size, 6)), v=v, m=m))

    def _solve(self, grid: FloatArray, est: Estimate, ref: Trajectory,
               context: Any) -> SolveOutcome:
        lin: DockingLinearizer = context

        def project(traj: Trajectory) -> Trajectory:
            return traj if traj is ref else lin.project(traj)  # ref: projected already

        cfg = self.settings.scp
        res = solve_scp(self.subproblem, lin, ref, self.solver, cfg, project,
                        merit_only=lin.merit, trust=self._trust)
        if res.next_trust is not None:
            # the real-time iterations go on across control steps: a rejected step's grown
            # trust weight is where the next step starts (its configured value a floor), so
            # a step too long for the model is not retried from the same weight every period
            # (measured on an envelope draw, 2.4 deg/s, torque box 0.69 N m: every step from
            # t = 0 rejected at weight 1e-3, the plan only shifted until the window was lost)
            weight, growth = res.next_trust
            self._trust = (max(weight, cfg.trust_weight), growth)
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

    def start_from(self, t: FloatArray, plan: Trajectory) -> None:
        super().start_from(t, plan)
        self._trust = None

    def reset(self, t_dock: float, initial: Estimate | None = None) -> None:
        """Forget the plan, the events, lowered actuator limits and all solver state, so this
        compiled controller can fly another run (a campaign reuses one per worker process).

        ``t_dock``: the new scheduled docking time, s.  ``initial``: the new run's first
        estimate; the model's initial state (used by the initial guess) becomes it.  The
        solver workspaces and warm starts are dropped (the first solve sets them up again),
        so a run after ``reset`` is the same as on a fresh controller, whatever ran before.
        """
        self._plan, self._plan_t, self._trust = None, None, None
        self._events = []
        self.t_dock = float(t_dock)
        thrust, torque = self._nominal_bounds  # a degraded axis of the last run is not this one's
        self.model = replace(self.model, max_thrust_N=thrust, max_torque_Nm=torque,
                             inertia_target=self._nominal_inertia.copy(),
                             keepout_m=self._keepout_radius_m + self.settings.keepout_margin_m)
        self.keepout_margin_now_m = float(self.settings.keepout_margin_m)
        if initial is not None:
            self.model = replace(self.model, x0=np.array(initial.x, dtype=float),
                                 xa0_servicer=np.array(initial.xa_servicer, dtype=float),
                                 xa0_target=np.array(initial.xa_target, dtype=float))
        self.subproblem.reset()
        self.subproblem.recorder = None
        if self._screen_sub is not None:
            self._screen_sub.reset()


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
