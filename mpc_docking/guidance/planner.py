"""Open-loop optimal docking planner (the problem of Michael et al. 2013) by SCP.

``plan_fixed_tf`` solves for one final time; ``search_tf`` searches the final time globally
over ``[tf_min, tf_max]`` when it is free, because for a tumbling target the optimal cost
``J*(tf)`` oscillates with the tumble: a coarse sweep of fixed-tf solves (each warm-started
from its neighbour), then a bounded scalar refinement (Brent) around the best sample.

The subproblem is the shared :class:`~mpc_docking.opt.direct.DirectSubproblem`: its blocks
(:mod:`mpc_docking.opt.blocks`) assembled straight into the solver's sparse data and solved by
a backend (:mod:`mpc_docking.opt.backends`), tested equal to the cvxpy reference.

Coarse-to-fine continuation: on a grid finer than :data:`COARSE_INTERVALS` a plan without an
initial trajectory is first solved on that coarse grid (from the fly-around guess), and the
resampled coarse plan starts the fine solve.  The optimum changes little with N (the paper's
Fig. 4), so the fine grid needs only a few SCP iterations to polish it (measured on the seed,
tf = 420 s: 18 coarse iterations at N = 50, then 4 at N = 210, against 18 at N = 210 alone;
0.85 s against 2.1 s), and the converged fine plan satisfies the same convergence test.

Initial guess (why it works): the servicer starts behind the target while the target's port
faces away from it, so the straight line is blocked by the keep-out sphere.  The guess flies
along a great circle from the initial direction to the docking direction, passing over the
side toward which the target port leans at tf (its component orthogonal to the start
direction; radial +x if there is none), at a radius shrinking from the start to the docking
radius and never below 1.2 times the keep-out radius until the end; the attitude is a slerp
to the orientation that points the servicer's port at the target's.  The guess need not be
dynamically feasible: the first SCP iterations pull it onto the dynamics.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import minimize_scalar
from scipy.spatial.transform import Rotation

from mpc_docking.errors import MpcDockingError
from mpc_docking.guidance.docking import DockingLinearizer, DockingModel, docking_model
from mpc_docking.models.attitude import euler_derivative, rotation_matrix
from mpc_docking.models.frames import lvlh_from_reference
from mpc_docking.models.keepout import KEEPOUT_TOLERANCE_M, plan_keepout_margin
from mpc_docking.opt.direct import DirectSubproblem
from mpc_docking.opt.problem import SubproblemError, SubproblemSpec
from mpc_docking.opt.scp import (
    AbandonHook,
    ScpIteration,
    ScpResult,
    ScpSettings,
    Trajectory,
    solve_scp,
)
from mpc_docking.opt.solvers import (
    POINT_PLAN_SOLVER,
    SolverName,
    planner_solver_settings,
    require_solver,
)
from mpc_docking.scenario import Scenario
from mpc_docking.util.progress import ProgressEvent

FloatArray = NDArray[np.float64]


class PlanningError(MpcDockingError):
    """The planner could not produce a converged plan."""


UNCONVERGED_COST = 1e12
"""Cost the tf refinement sees for a final time whose plan did not converge."""
SWEEP_ITERATIONS = 30
"""SCP iteration cap of a tf-sweep point before it is judged (see :meth:`Planner.search_tf`)."""
SWEEP_TOL_DECREASE = 1e-3
SWEEP_TOL_VIOLATION = 1e-5
"""Convergence tolerances of a sweep point (relative predicted decrease, largest violation):
the sweep only ranks the basins of J*(tf), whose minima differ by percent; the refinement
and the final solve use the full tolerances."""
SWEEP_ABANDON_AFTER = 10
SWEEP_ABANDON_FACTOR = 2.0
"""A sweep point whose merit after ``SWEEP_ABANDON_AFTER`` iterations exceeds this times the
best converged cost so far is abandoned (unconverged)."""
WARM_START_DTF = 2.0
"""A plan for a final time this close (s) warm-starts the refinement's solve."""
SWEEP_RESUME_RTOL = 0.25
"""A capped sweep point is solved on if its cost is within this of the best converged one."""
SWEEP_RESUME_VIOLATION = 1e-3
"""... and if its largest nonlinear violation is at most this (m, m/s, ...)."""
COARSE_INTERVALS = 50
"""Grid of the coarse-to-fine continuation (module docstring); finer grids start from it."""


@dataclass(frozen=True)
class Plan:
    """A converged open-loop docking plan on a uniform grid."""

    tf_s: float
    t: FloatArray
    """Node times (N+1,), s."""
    trajectory: Trajectory
    scp: ScpResult
    cost: float
    """Bolza cost mu_tf tf + mu_v int||v||^2 + mu_m int||m||^2."""
    cost_thrust: float
    """int ||v||^2 dt, N^2 s."""
    cost_torque: float
    """int ||m||^2 dt, N^2 m^2 s."""
    delta_v_mps: float
    """int ||v|| / M dt, m/s."""
    coarse: Plan | None = None
    """The coarse-grid plan that started this one (coarse-to-fine continuation), or None."""
    constraint_keepout_m: float | None = None
    """The keep-out radius the plan's constraints held, m (the model's grown by the grid's
    margin, and by a measured dip between nodes when it had one); an independent solve of
    the same problem (IPOPT) takes it."""


@dataclass(frozen=True)
class TfSearch:
    """Samples of J*(tf) visited by the free-final-time search."""

    tf_s: FloatArray
    cost: FloatArray
    converged: NDArray[np.bool_]
    wall_time_s: float
    n_intervals: int
    """Grid on which J*(tf) was sampled."""


def intersample_penetration(traj: Trajectory, model: DockingModel, dt_s: float,
                            substeps: int = 16) -> float:
    """How deep a plan's path dips into the keep-out sphere between its nodes, m (0 when
    it stays out): the HCW flow of each interval's force (held in LVLH: the body's turn
    changes the path by O(w dt) of the force's share, far below the sag) sampled at
    ``substeps`` points, the constraint being imposed at the nodes and midpoints only."""
    if model.keepout_m <= 0.0:
        return 0.0
    from mpc_docking.models.hcw import hcw_discrete_closed_form

    taus = dt_s * np.arange(1, substeps) / substeps
    Ad, Bd = hcw_discrete_closed_form(model.mean_motion, model.mass_kg, taus)
    x = np.einsum("sij,kj->ksi", Ad, traj.x[:-1]) + np.einsum("sij,kj->ksi", Bd, traj.v)
    r = np.linalg.norm(x[:, :, :3], axis=2)
    return float(max(0.0, model.keepout_m - np.min(r)))


def constraint_model(model: DockingModel, dt_s: float) -> DockingModel:
    """``model`` with its keep-out radius grown by the plan's margin for intervals of
    ``dt_s`` (s, :func:`~mpc_docking.models.keepout.plan_keepout_margin`): what a plan
    constrains, so that its continuous trajectory meets the keep-out rule between the
    constraint points."""
    if model.keepout_m <= 0.0:
        return model
    return replace(model, keepout_m=model.keepout_m + plan_keepout_margin(dt_s))


@dataclass
class Planner:
    """Builds the convex subproblem once for a scenario and grid size, then plans on demand."""

    scenario: Scenario
    n_intervals: int
    solver: SolverName = POINT_PLAN_SOLVER
    scp: ScpSettings = field(default_factory=ScpSettings)
    coarse_intervals: int | None = COARSE_INTERVALS
    """Grid of the coarse-to-fine continuation (None: off); used when N is finer."""

    def __post_init__(self) -> None:
        self.model: DockingModel = docking_model(self.scenario)
        self.subproblem = DirectSubproblem(
            SubproblemSpec(n_intervals=self.n_intervals))
        self.solver_settings = planner_solver_settings(require_solver(self.solver))
        c = self.coarse_intervals
        self.coarse: Planner | None = (
            Planner(self.scenario, c, self.solver, self.scp, coarse_intervals=None)
            if c is not None and self.n_intervals > c else None
        )
        """Planner on the coarse grid, or None."""

    def initial_guess(self, tf: float) -> Trajectory:
        """Fly-around initial guess for final time ``tf`` (see the module docstring)."""
        return fly_around_guess(self.model, self.n_intervals, tf)

    def plan_fixed_tf(
        self, tf: float, initial: Trajectory | None = None,
        settings: ScpSettings | None = None, abandon: AbandonHook | None = None,
    ) -> Plan:
        """Solve the docking problem for the final time ``tf`` (s).

        ``initial``: the initial reference; default the fly-around guess, through the coarse
        grid when there is one (coarse-to-fine continuation, see the module docstring).
        ``settings``: SCP settings on this grid (default :attr:`scp`);
        ``abandon``: see :func:`~mpc_docking.opt.scp.solve_scp`.
        """
        m, N = self.model, self.n_intervals
        t = np.linspace(0.0, tf, N + 1)
        target = m.predict_target(np.array([0.0, tf]))
        # the constraints' keep-out sphere is grown for the grid (margins and verification
        # are measured against the model's own)
        lin = DockingLinearizer(constraint_model(m, tf / N), t, target, self.subproblem.scaling)
        coarse = None
        if initial is None and self.coarse is not None:
            coarse = self.coarse.plan_fixed_tf(tf)
            initial = resample(coarse.trajectory, N)
        guess = initial if initial is not None else self.initial_guess(tf)
        settings = settings or self.scp
        res = solve_scp(self.subproblem, lin, guess, self.solver_settings, settings,
                        lin.project_corrected, abandon, project_initial=lin.project_attitude)
        dt = tf / N
        dip = intersample_penetration(res.trajectory, m, dt)
        constrained = constraint_model(m, dt).keepout_m
        if res.converged and dip > KEEPOUT_TOLERANCE_M / 2:
            # the path dips into the sphere between its constraint points by more than the
            # grid's margin leaves: the same problem once more, on the sphere grown by that
            # margin plus twice the dip, warm-started from the plan
            constrained = m.keepout_m + plan_keepout_margin(dt) + 2.0 * dip
            lin = DockingLinearizer(replace(m, keepout_m=constrained), t, target,
                                    self.subproblem.scaling)
            res = solve_scp(self.subproblem, lin, res.trajectory, self.solver_settings,
                            settings, lin.project_corrected, abandon,
                            project_initial=lin.project_attitude)
        traj = res.trajectory
        assert traj.m is not None
        cost_v = float(dt * np.sum(traj.v**2))
        cost_m = float(dt * np.sum(traj.m**2))
        return Plan(
            tf_s=tf, t=t, trajectory=traj, scp=res,
            cost=m.mu_tf * tf + m.mu_v * cost_v + m.mu_m * cost_m,
            cost_thrust=cost_v, cost_torque=cost_m,
            delta_v_mps=float(dt * np.sum(np.linalg.norm(traj.v, axis=1)) / m.mass_kg),
            coarse=coarse, constraint_keepout_m=constrained,
        )

    def _try_plan(
        self, tf: float, initial: Trajectory | None, settings: ScpSettings | None = None,
        abandon: AbandonHook | None = None,
    ) -> Plan | None:
        """A fixed-tf plan, or None when the convex solver fails on it (search sweeps on)."""
        try:
            return self.plan_fixed_tf(tf, initial, settings, abandon)
        except SubproblemError:
            return None

    def search_tf(
        self,
        tf_min: float,
        tf_max: float,
        *,
        samples: int | None = None,
        xatol: float = 1.0,
        coarse: Planner | None = None,
        progress: Callable[[ProgressEvent], None] | None = None,
    ) -> tuple[Plan, TfSearch]:
        """Global search of the final time: coarse sweep, then bounded Brent refinement.

        Every sweep point starts from its own fly-around guess (the port's position at tf
        differs by a quarter turn from one point to the next, and a neighbour's plan was a
        worse start: measured 29-50 SCP iterations against 18-46), is solved to the looser
        screening tolerances :data:`SWEEP_TOL_DECREASE`, :data:`SWEEP_TOL_VIOLATION`, and is
        capped at :data:`SWEEP_ITERATIONS`, or abandoned after :data:`SWEEP_ABANDON_AFTER`
        iterations if its merit is still above :data:`SWEEP_ABANDON_FACTOR` times the best
        converged cost so far (a screening rule: on the seed the merit after 10 iterations
        was within 10 % of the final cost); a capped point that is nearly feasible and
        within :data:`SWEEP_RESUME_RTOL` of the best converged cost is then solved to
        convergence, the others (e.g. final times too short for the thrust bound, where the
        SCP stalls at an infeasible point) stay marked unconverged.  The plan returned is
        the best of those solved to the full tolerances: the refinement's points and an end
        of its bracket that is a bound of ``[tf_min, tf_max]`` (the bounded refinement never
        evaluates its ends, and the optimum can be a bound), re-solved from its screening
        plan; a screening cost is never compared with a fully solved one.  The refinement
        warm-starts from the nearest converged plan when it is within
        :data:`WARM_START_DTF`, else from the fly-around guess.  On the coarse grid
        (``coarse``, default :attr:`coarse`) the sweep and refinement run there, and only
        the selected tf is solved on this planner's grid, warm-started from the resampled
        coarse plan: J*(tf) changes little with N (the paper's Fig. 4), and a coarse solve
        is several times cheaper.

        Parameters
        ----------
        tf_min, tf_max : float
            Search interval, s.
        samples : int, optional
            Points of the coarse sweep (including both ends); default
            :func:`tf_sweep_samples`, four per period of the target port's motion.
        xatol : float
            Absolute tolerance of the refinement, s.
        coarse : Planner, optional
            Planner used for the sweep and refinement (default :attr:`coarse`, else this one).
        progress : callable, optional
            Called after every final time tried with a
            :class:`~mpc_docking.util.progress.ProgressEvent` (stage ``tf_search``: final times
            tried, the sweep's size, the tf just tried, ``sweep`` or ``refine``).
        """
        t0 = time.perf_counter()
        searcher = coarse or self.coarse or self
        samples = samples or tf_sweep_samples(self.model, tf_min, tf_max)
        state = _TfSearchState(searcher, np.linspace(tf_max, tf_min, samples), progress)
        state.sweep()
        state.refine(xatol)
        best = state.best_converged(state.accurate)
        if searcher is not self:
            best = self.plan_fixed_tf(
                best.tf_s, resample(best.trajectory, self.n_intervals)
            )
        return best, state.samples_found(time.perf_counter() - t0)


def _abandon_above(bound: float) -> AbandonHook:
    """The sweep's screening rule: abandon a point whose merit after
    :data:`SWEEP_ABANDON_AFTER` iterations exceeds :data:`SWEEP_ABANDON_FACTOR` ``* bound``."""
    def hopeless(iteration: int, accepted: ScpIteration) -> bool:
        return (iteration >= SWEEP_ABANDON_AFTER
                and accepted.merit > SWEEP_ABANDON_FACTOR * bound)
    return hopeless


@dataclass
class _TfSearchState:
    """One run of :meth:`Planner.search_tf` on ``searcher``'s grid: every plan found, by
    final time, and which of them were solved to the full tolerances."""

    searcher: Planner
    grid: FloatArray
    """The sweep's final times, from tf_max down to tf_min, s."""
    progress: Callable[[ProgressEvent], None] | None
    plans: dict[float, Plan] = field(default_factory=dict)
    accurate: set[float] = field(default_factory=set)
    """Final times solved to the full tolerances (refinement, re-solved bounds)."""

    def best_cost(self) -> float:
        """The lowest converged cost so far (inf when none)."""
        return min((p.cost for p in self.plans.values() if p.scp.converged), default=np.inf)

    def best_converged(self, pool: set[float] | None = None) -> Plan:
        """The converged plan of least cost (among the final times of ``pool``, if given)."""
        ok = [p for tf, p in self.plans.items()
              if p.scp.converged and (pool is None or tf in pool)]
        if not ok:
            raise PlanningError("no final time in the sweep gave a converged plan")
        return min(ok, key=lambda p: p.cost)

    def sweep(self) -> None:
        """The coarse sweep at the screening tolerances, each point from its own guess;
        then the capped points worth it solved on to convergence."""
        searcher, grid, samples = self.searcher, self.grid, len(self.grid)
        screening = replace(searcher.scp, max_iterations=SWEEP_ITERATIONS,
                            tol_decrease=SWEEP_TOL_DECREASE, tol_violation=SWEEP_TOL_VIOLATION)
        for tf in grid:
            p = searcher._try_plan(float(tf), None, screening, _abandon_above(self.best_cost()))
            if p is not None:
                self.plans[float(tf)] = p
            if self.progress is not None:
                self.progress(ProgressEvent("tf_search", int(np.flatnonzero(grid == tf)[0]) + 1,
                                            samples, float(tf), 0, "sweep"))
        bound = (1.0 + SWEEP_RESUME_RTOL) * self.best_cost()
        for tf, p in list(self.plans.items()):
            if (not p.scp.converged and p.scp.max_violation <= SWEEP_RESUME_VIOLATION
                    and p.cost <= bound):
                resumed = searcher._try_plan(tf, p.trajectory, replace(
                    screening, max_iterations=searcher.scp.max_iterations))
                if resumed is not None:
                    self.plans[tf] = resumed

    def solve_accurately(self, tf: float) -> None:
        """Solve ``tf`` to the full tolerances (from its screening plan, if any)."""
        near = self.plans.get(tf)
        p = self.searcher._try_plan(tf, near.trajectory if near is not None else None)
        if p is not None and p.scp.converged:
            self.plans[tf] = p
            self.accurate.add(tf)

    def objective(self, tf: float) -> float:
        """The refinement's objective: the cost of ``tf`` solved to the full tolerances,
        warm-started from the nearest plan when close and converged
        (:data:`UNCONVERGED_COST` when it does not converge)."""
        samples = len(self.grid)
        near = min(self.plans.values(), key=lambda p: abs(p.tf_s - tf))
        warm = abs(near.tf_s - tf) <= WARM_START_DTF and near.scp.converged
        p = self.searcher._try_plan(tf, near.trajectory if warm else None)
        if self.progress is not None:
            self.progress(ProgressEvent("tf_search", samples, samples, tf, 0, "refine"))
        if p is None or not p.scp.converged:
            return UNCONVERGED_COST
        self.plans[tf] = p
        self.accurate.add(tf)
        return p.cost

    def refine(self, xatol: float) -> None:
        """Bounded Brent refinement between the best sweep point's neighbours, then the
        bracket's ends that are bounds of the search interval solved fully."""
        grid, samples = self.grid, len(self.grid)
        best = self.best_converged()
        i = int(np.argmin(np.abs(grid - best.tf_s)))
        lo, hi = float(grid[min(i + 1, samples - 1)]), float(grid[max(i - 1, 0)])
        if hi > lo:
            minimize_scalar(self.objective, bounds=(lo, hi), method="bounded",
                            options={"xatol": xatol})
        # the bounded refinement never evaluates its bracket's ends: an end that is a bound
        # of the search interval (where the optimum may lie) is known only at the screening
        # tolerances (a less converged plan, whose cost is higher) and is solved to the full
        # ones before it is compared with the refinement's points
        for edge in sorted({lo, hi} & {float(grid[0]), float(grid[-1])}):
            if edge not in self.accurate and edge in self.plans and self.plans[edge].scp.converged:
                self.solve_accurately(edge)
        if not self.accurate:  # the refinement failed: the best screening plan, solved fully
            self.solve_accurately(self.best_converged().tf_s)

    def samples_found(self, wall_time_s: float) -> TfSearch:
        """The J*(tf) samples of every plan found, by increasing tf."""
        tfs = np.array(sorted(self.plans))
        return TfSearch(
            tf_s=tfs,
            cost=np.array([self.plans[tf].cost for tf in tfs]),
            converged=np.array([self.plans[tf].scp.converged for tf in tfs]),
            wall_time_s=wall_time_s,
            n_intervals=self.searcher.n_intervals,
        )


def tf_sweep_samples(model: DockingModel, tf_min: float, tf_max: float) -> int:
    """Sweep points for the tf search: four per period of the target port's motion.

    The port of a torque-free body turns at most at ``max(|w|, |h| / J_min)`` (for the
    axisymmetric seed target, the precession rate ``|h| / J11`` = 0.072 rad/s, an 87 s period);
    J*(tf) oscillates with it, so the sweep samples it at a quarter period or finer.
    """
    w = model.xa0_target[:3]
    J = model.inertia_target
    rate = max(float(np.linalg.norm(w)), float(np.linalg.norm(J * w) / np.min(J)), 1e-9)
    spacing = 0.25 * 2.0 * np.pi / rate
    return int(max(8, np.ceil((tf_max - tf_min) / spacing) + 1))


def interpolate_nodes(t_old: FloatArray, x_old: FloatArray, t_new: FloatArray) -> FloatArray:
    """Node values ``x_old`` (K+1, n) on ``t_old`` interpolated linearly onto ``t_new``."""
    return np.stack([np.interp(t_new, t_old, x_old[:, i]) for i in range(x_old.shape[1])],
                    axis=1)


def resample(traj: Trajectory, n_intervals: int) -> Trajectory:
    """Resample a trajectory onto ``n_intervals`` equal intervals of the same horizon.

    ZOH controls are sampled (piecewise constant), node states interpolated linearly; the
    planner's rollout makes the attitude consistent with the resampled torques.
    """
    n_old = traj.v.shape[0]
    idx = (np.arange(n_intervals) * n_old) // n_intervals
    s_old, s_new = np.linspace(0.0, 1.0, n_old + 1), np.linspace(0.0, 1.0, n_intervals + 1)
    return Trajectory(
        x=interpolate_nodes(s_old, traj.x, s_new), v=traj.v[idx],
        xa=None if traj.xa is None else interpolate_nodes(s_old, traj.xa, s_new),
        m=None if traj.m is None else traj.m[idx],
    )


def fly_around_guess(
    model: DockingModel, n_intervals: int, tf: float, final_rate_ref: FloatArray | None = None
) -> Trajectory:
    """Initial guess flying around the keep-out sphere to the docking pose (module docstring).

    ``final_rate_ref``: angular velocity (rad/s, attitude-reference frame) the servicer should
    end with, e.g. the target's for synchronized docking; the attitude guess then blends the
    rotation vector with a Hermite cubic so that it ends turning at that rate.
    """
    N = n_intervals
    t = np.linspace(0.0, tf, N + 1)
    tau = t / tf
    s = 3.0 * tau**2 - 2.0 * tau**3  # smoothstep: zero rates at both ends
    target = model.predict_target(np.array([0.0, tf]))
    port_T = target.port_lvlh[-1]
    CN = lvlh_from_reference(np.array(tf), model.mean_motion, model.attitude_frame)
    dS = model.port_servicer_body
    q0 = model.xa0_servicer[3:]
    # final attitude: servicer port antiparallel to the target's (minimal rotation from q0)
    a = rotation_matrix(q0) @ dS
    b = -CN.T @ port_T * (np.linalg.norm(dS) / np.linalg.norm(port_T))
    axis = np.cross(a, b)
    angle = float(np.arctan2(np.linalg.norm(axis), a @ b))
    if np.linalg.norm(axis) < 1e-3 * np.linalg.norm(a) * np.linalg.norm(b):
        axis = np.cross(a, [1.0, 0.0, 0.0]) if abs(a[0]) < 0.9 * np.linalg.norm(a) else np.cross(
            a, [0.0, 0.0, 1.0])
    rotvec_f = axis / np.linalg.norm(axis) * angle
    if final_rate_ref is None:
        rotvec = s[:, None] * rotvec_f
    else:  # Hermite blend of the rotation vector: ends turning at final_rate_ref (rad/s)
        rotvec = s[:, None] * rotvec_f + (tau**3 - tau**2)[:, None] * (tf * final_rate_ref)
    rots = Rotation.from_rotvec(rotvec) * Rotation.from_quat(q0)
    q = rots.as_quat()
    q[np.einsum("ij,j->i", q, q0) < 0] *= -1.0
    # body rates from the quaternion derivative: w = 2 * vec(q^* (x) q_dot)
    dq = np.gradient(q, t, axis=0)
    w = 2.0 * np.einsum("kij,kj->ki", _xi_transpose(q), dq)
    wdot = np.gradient(w, t, axis=0)
    J = model.inertia_servicer
    torque = J * wdot[:-1] - (euler_derivative(w[:-1], J) * J)
    torque = np.clip(torque, -model.max_torque_Nm, model.max_torque_Nm)
    # translation: great circle through a via direction, radius shrinking to the docking radius
    rho0 = model.x0[:3]
    rho_f = port_T - CN @ rotation_matrix(rots[-1].as_quat()) @ dS
    u0, uf = rho0 / np.linalg.norm(rho0), rho_f / np.linalg.norm(rho_f)
    lateral = uf - (uf @ u0) * u0
    if np.linalg.norm(lateral) < 1e-2:
        lateral = np.array([1.0, 0.0, 0.0]) - u0[0] * u0
    e = lateral / np.linalg.norm(lateral)
    # angle from u0 to uf measured in the (u0, e) plane, the long way round if needed
    theta_f = float(np.arctan2(uf @ e, uf @ u0)) % (2.0 * np.pi)
    theta = s * theta_f
    r0, rf = np.linalg.norm(rho0), np.linalg.norm(rho_f)
    radius = np.maximum(r0 + (rf - r0) * s, 1.2 * model.keepout_m)
    radius[-1] = rf
    pos = radius[:, None] * (np.cos(theta)[:, None] * u0 + np.sin(theta)[:, None] * e)
    vel = np.gradient(pos, t, axis=0)
    return Trajectory(
        x=np.hstack([pos, vel]), v=np.zeros((N, 3)), xa=np.hstack([w, q]), m=torque
    )


def _xi_transpose(q: FloatArray) -> FloatArray:
    """Matrices E(q) with ``vec(q^* (x) p) = E(q) p`` for scalar-last Hamilton products."""
    qi, qj, qk, ql = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    return np.stack(
        [
            np.stack([ql, qk, -qj, -qi], axis=-1),
            np.stack([-qk, ql, qi, -qj], axis=-1),
            np.stack([qj, -qi, ql, -qk], axis=-1),
        ],
        axis=-2,
    )
