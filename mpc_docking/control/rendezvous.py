"""The receding-horizon controller of the dof-3 rendezvous (Bevilacqua et al. 2008).

The attitude is held in LVLH and the problem is convex, so one solve of the *same* convex
subproblem the open-loop :class:`~mpc_docking.guidance.rendezvous.RendezvousPlanner` solves
(``attitude=False``, ``thrust_box="lvlh"``, ``keepout=False``, ``terminal="state"``, the
cost's thrust cost), built and solved by that planner
(:meth:`~mpc_docking.guidance.rendezvous.RendezvousPlanner.solve_on_grid`) on the shrinking
horizon from the current estimate.  The final time is fixed (no re-scheduling) and the
horizon nodes are control instants (see :meth:`RendezvousController.grid`).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from mpc_docking.control.base import (
    ControllerSettings,
    FloatArray,
    RecedingHorizonController,
    SolveOutcome,
)
from mpc_docking.errors import MpcDockingError
from mpc_docking.guidance.rendezvous import RendezvousCost, RendezvousPlanner
from mpc_docking.nav.estimate import Estimate
from mpc_docking.opt.scp import ScpSettings, Trajectory
from mpc_docking.opt.solvers import (
    SolverName,
    SolverSettings,
    require_solver,
    with_changes,
)
from mpc_docking.scenario import Scenario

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
