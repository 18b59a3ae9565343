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
:mod:`mpc_docking.opt.subproblem`): every subproblem stays feasible under
disturbances and navigation errors.

Fallback: if the convex solver fails (after the SCP's own retries) or the step exceeds its
time budget, the controller applies the previous plan's control for the current time (the
shifted tail of the last good plan), records why, and goes on.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from mpc_docking.docking import DockingLinearizer, DockingModel, docking_model
from mpc_docking.errors import MpcDockingError
from mpc_docking.models.target import predict_target
from mpc_docking.opt.scp import ScpSettings, Trajectory, solve_scp
from mpc_docking.opt.solvers import SolverName, default_settings
from mpc_docking.opt.subproblem import (
    ConvexSubproblem,
    Scaling,
    SubproblemError,
    SubproblemSpec,
)
from mpc_docking.planner import fly_around_guess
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
    """``ok`` or ``fallback``."""
    reason: str
    """Why the fallback was taken (empty when ``ok``)."""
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


@dataclass
class ControllerSettings:
    """Settings of :class:`MpcController` (defaults from the scenario's ``[mpc]``)."""

    horizon_intervals: int = 30
    scp_iterations: int = 2
    time_budget_s: float = 1.0
    control_period_s: float = 2.0
    min_horizon_intervals: int = 10
    keepout_margin_m: float = 0.0
    """Added to the keep-out radius in the controller's model (navigation uncertainty), m."""
    scp: ScpSettings = field(default_factory=lambda: ScpSettings(max_iterations=2))


class MpcController:
    """Receding-horizon controller for the dof-6 docking problem (see module docstring)."""

    def __init__(
        self,
        scenario: Scenario,
        *,
        t_dock: float,
        solver: SolverName = "clarabel",
        mode: DockingMode = "point",
        settings: ControllerSettings | None = None,
        keepout_margin_m: float = 0.0,
    ) -> None:
        mpc = scenario.mpc
        self.settings = settings or ControllerSettings(
            scp_iterations=mpc.scp_iterations, time_budget_s=mpc.time_budget_s,
            control_period_s=mpc.control_period_s,
            min_horizon_intervals=mpc.min_horizon_intervals,
            keepout_margin_m=keepout_margin_m,
            scp=ScpSettings(max_iterations=mpc.scp_iterations),
        )
        s = self.settings
        if s.horizon_intervals < 2:
            raise ValueError("horizon_intervals must be at least 2")
        model = docking_model(scenario)
        self.model: DockingModel = replace(
            model, keepout_m=model.keepout_m + self.settings.keepout_margin_m)
        self.t_dock = float(t_dock)
        self.solver = default_settings(solver)
        self.mode = mode
        # synchronized docking spins the servicer up to the target's ~2 deg/s: rates scale 10x
        scaling = Scaling(rate_radps=0.01) if mode == "synchronized" else Scaling()
        self.subproblem = ConvexSubproblem(SubproblemSpec(
            n_intervals=s.horizon_intervals,
            terminal="synchronized" if mode == "synchronized" else "docking",
        ), scaling)
        self._plan: Trajectory | None = None
        self._plan_t: FloatArray | None = None

    # ------------------------------------------------------------------------------
    def grid(self, t: float) -> FloatArray:
        """Absolute node times of the horizon starting at ``t`` (first interval ``Ts``).

        The horizon ends at the scheduled docking time; once that has passed without
        capture, docking is re-scheduled ``min_horizon_intervals * Ts`` ahead.
        """
        s = self.settings
        Ts, N = s.control_period_s, s.horizon_intervals
        if self.t_dock - t < Ts * (1.0 - 1e-9):
            self.t_dock = t + s.min_horizon_intervals * Ts
        rest = np.linspace(t + Ts, max(self.t_dock, t + Ts), N)
        return np.concatenate([[t], rest])

    def _linearizer(self, est: Estimate, grid: FloatArray) -> DockingLinearizer:
        m = self.model
        target = predict_target(
            est.xa_target[3:], est.xa_target[:3], m.inertia_target, m.port_target_body,
            np.array([est.t, grid[-1]]), mean_motion=m.mean_motion,
            attitude_frame=m.attitude_frame, rtol=1e-10, atol=1e-12,
        )
        return DockingLinearizer(m, grid, target, self.subproblem.scaling, x0=est.x,
                                 xa0=est.xa_servicer, synchronized=self.mode == "synchronized")

    def _shifted(self, grid: FloatArray, est: Estimate) -> Trajectory:
        """The previous plan on the new grid: states interpolated, ZOH controls sampled."""
        assert self._plan is not None and self._plan_t is not None
        old_t, old = self._plan_t, self._plan
        assert old.xa is not None and old.m is not None
        idx = np.clip(np.searchsorted(old_t, grid[:-1], side="right") - 1, 0, len(old.v) - 1)

        def interp(x: FloatArray) -> FloatArray:
            return np.stack([np.interp(grid, old_t, x[:, i]) for i in range(x.shape[1])], axis=1)

        x = interp(old.x)
        x[0] = est.x
        return Trajectory(x=x, v=old.v[idx], xa=interp(old.xa), m=old.m[idx])

    def initialize(self, est: Estimate, max_iterations: int = 60) -> Trajectory:
        """Initial plan from the fly-around guess on the horizon grid at ``est.t``.

        Runs the SCP to convergence or ``max_iterations``; an unconverged plan is accepted
        when its nonlinear violation is below ``INITIAL_PLAN_MAX_VIOLATION`` (the real-time
        iterations go on improving it online).
        """
        grid = self.grid(est.t)
        lin = self._linearizer(est, grid)
        final_rate = lin.rate_T if self.mode == "synchronized" else None
        guess = fly_around_guess(self.model, self.settings.horizon_intervals,
                                 grid[-1] - grid[0], final_rate)
        guess = Trajectory(x=guess.x, v=guess.v, xa=guess.xa, m=guess.m)
        # the initial plan is computed once, before the loop, by the interior-point solver
        # (a cold start from the fly-around guess is far from any ADMM warm start)
        res = solve_scp(self.subproblem, lin, guess, default_settings("clarabel"),
                        ScpSettings(max_iterations=max_iterations), lin.project)
        if not res.converged and res.max_violation > INITIAL_PLAN_MAX_VIOLATION:
            raise MpcDockingError(
                f"no usable initial plan after {max_iterations} SCP iterations "
                f"(violation {res.max_violation:.2e} > {INITIAL_PLAN_MAX_VIOLATION:g})")
        self._plan, self._plan_t = res.trajectory, grid
        return res.trajectory

    def step(self, est: Estimate) -> ControlStep:
        """One control period: re-plan from the estimate and return the first control."""
        if self._plan is None:
            self.initialize(est)
        t0 = time.perf_counter()
        grid = self.grid(est.t)
        lin = self._linearizer(est, grid)
        ref = lin.project(self._shifted(grid, est))
        status, reason, iters, solve_time = "ok", "", 0, 0.0
        slack = np.zeros(12 if self.mode == "synchronized" else 6)
        keepout_slack = 0.0
        try:
            res = solve_scp(self.subproblem, lin, ref, self.solver, self.settings.scp, lin.project)
            plan, iters, solve_time = res.trajectory, len(res.history), res.solve_time_s
            if not res.history:  # every solve of this step failed (retried inside the SCP)
                plan, status, reason = ref, "fallback", "solver: no subproblem solved"
            if res.last_solution is not None:
                slack = res.last_solution.terminal_slack
                ks = res.last_solution.keepout_slack_m
                keepout_slack = float(np.max(ks)) if ks is not None else 0.0
        except SubproblemError as exc:
            plan, status, reason = ref, "fallback", f"solver: {exc}"
        elapsed = time.perf_counter() - t0
        if status == "ok" and elapsed > self.settings.time_budget_s:
            plan, status = ref, "fallback"
            reason = f"time budget: {elapsed:.3f} s > {self.settings.time_budget_s:.3f} s"
        assert plan.m is not None
        self._plan, self._plan_t = plan, grid
        return ControlStep(
            t=est.t, force_lvlh=plan.v[0].copy(), torque_body=plan.m[0].copy(), status=status,
            reason=reason, scp_iterations=iters, solve_time_s=solve_time,
            step_time_s=time.perf_counter() - t0, t_dock=float(grid[-1]), terminal_slack=slack,
            keepout_slack_m=keepout_slack, plan_t=grid, plan=plan,
        )
