"""Successive convexification (SCvx) with an adaptive quadratic trust region.

Each iteration convexifies the problem about the reference (a :class:`Trajectory`), solves
the :class:`~mpc_docking.opt.subproblem.ConvexSubproblem` and judges the candidate by the
exact-penalty merit ``phi(z) = J(z) + lambda * V(z)``, where ``V`` is the scaled L1 violation
of the *nonlinear* problem (attitude-dynamics defects, keep-out, thrust box, terminal
conditions).  The subproblem's own penalized cost ``L(z)`` predicts ``phi``; with the ratio
``r = (phi(ref) - phi(new)) / (phi(ref) - L(new))`` the step is rejected (``r < 0``) or
accepted, and the trust-region weight ``w`` of the penalty ``w ||z - z_ref||^2`` is raised
(``r < 0.1``) or lowered (``r > 0.25``) -- a Levenberg-Marquardt form of the SCvx trust
region of Mao, Szmuk & Acikmese (2016).  Virtual control and slacks keep every subproblem
feasible.

Convergence test (an iteration limit alone never declares success): an accepted step whose
largest scaled change is below ``tol_step`` -- or whose predicted merit decrease is below
``tol_decrease`` relative -- with the nonlinear violation ``V`` of the new reference below
``tol_violation``.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from mpc_docking.models.attitude import normalize_quaternion
from mpc_docking.opt.solvers import SolverSettings
from mpc_docking.opt.subproblem import ConvexSubproblem, SubproblemData, SubproblemSolution

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Trajectory:
    """A discrete trajectory on N intervals (physical units, LVLH / body as named)."""

    x: FloatArray
    """Translational state (N+1, 6): rho (m), rho_dot (m/s)."""
    v: FloatArray
    """LVLH thrust force (N, 3), N."""
    xa: FloatArray | None = None
    """Servicer attitude [w, q] (N+1, 7)."""
    m: FloatArray | None = None
    """Body torque (N, 3), N m."""

    def with_unit_quaternions(self) -> Trajectory:
        """The same trajectory with the attitude quaternions projected onto the unit sphere.

        The linearized kinematics keep ``||q||`` only to first order; without this projection
        the second-order drift accumulates over the iterations (and the norm is not a degree
        of freedom of the physical problem).
        """
        if self.xa is None:
            return self
        xa = self.xa.copy()
        xa[:, 3:] = normalize_quaternion(xa[:, 3:])
        return Trajectory(x=self.x, v=self.v, xa=xa, m=self.m)


@dataclass(frozen=True)
class Linearization:
    """The subproblem data about a reference and the reference's nonlinear merit parts."""

    data: SubproblemData
    cost: float
    """The problem's cost J at the reference."""
    violation: float
    """Scaled L1 violation V of the nonlinear constraints at the reference."""
    max_violation: float
    """Largest single violation (defect, keep-out, box or terminal residual), physical units."""


Linearizer = Callable[[Trajectory], Linearization]
_GAMMA = 1e-5


@dataclass(frozen=True)
class ScpSettings:
    """Algorithm parameters of the successive convexification."""

    max_iterations: int = 50
    trust_weight: float = 1e-3
    """Initial weight of the trust-region penalty on scaled variables."""
    trust_weight_bounds: tuple[float, float] = (1e-7, 1e3)
    penalty: float = 1e3
    """Exact-penalty weight lambda on scaled virtual control and slacks."""
    tol_step: float = 1e-6
    tol_decrease: float = 1e-10
    tol_violation: float = 1e-9
    """Largest single nonlinear violation accepted at convergence (physical units)."""


@dataclass(frozen=True)
class ScpIteration:
    """Diagnostics of one SCP iteration."""

    step: float
    merit: float
    predicted_decrease: float
    actual_decrease: float
    accepted: bool
    trust_weight: float
    max_violation: float
    solve_time_s: float
    solver_iterations: int


@dataclass(frozen=True)
class ScpResult:
    """Outcome of a successive convexification."""

    converged: bool
    trajectory: Trajectory
    iterations: int
    history: list[ScpIteration] = field(default_factory=list)
    last_solution: SubproblemSolution | None = None
    wall_time_s: float = 0.0
    solve_time_s: float = 0.0
    """Sum of the convex solves' wall times (cvxpy included), s."""
    max_violation: float = np.inf


def _step_size(sub: ConvexSubproblem, new: Trajectory, ref: Trajectory, vmax: float) -> float:
    S = sub.scaling
    steps = [
        np.max(np.abs(new.x - ref.x) / S.translation),
        np.max(np.abs(new.v - ref.v)) / vmax,
    ]
    if new.xa is not None and ref.xa is not None:
        steps.append(np.max(np.abs(new.xa - ref.xa) / S.attitude))
    if new.m is not None and ref.m is not None:
        steps.append(np.max(np.abs(new.m - ref.m)) / S.torque_Nm)
    return float(max(steps))


def solve_scp(
    sub: ConvexSubproblem,
    linearize: Linearizer,
    initial: Trajectory,
    solver: SolverSettings,
    settings: ScpSettings | None = None,
) -> ScpResult:
    """Run successive convexification from ``initial`` until the convergence test holds.

    Parameters
    ----------
    sub : ConvexSubproblem
        The compiled subproblem (reused across iterations and calls).
    linearize : callable
        ``linearize(reference) -> Linearization``.
    initial : Trajectory
        Initial reference (need not be dynamically feasible).
    solver : SolverSettings
        Convex solver and tolerances.
    settings : ScpSettings, optional
        Algorithm parameters.

    Raises
    ------
    SubproblemError
        If a convex subproblem cannot be solved.
    """
    cfg = settings or ScpSettings()
    lam = cfg.penalty
    w_lo, w_hi = cfg.trust_weight_bounds
    t0 = time.perf_counter()
    ref = initial.with_unit_quaternions()
    lin = linearize(ref)
    merit = lin.cost + lam * lin.violation
    weight = cfg.trust_weight
    history: list[ScpIteration] = []
    sol: SubproblemSolution | None = None
    solve_time = 0.0
    filter_: list[tuple[float, float]] = []
    violation_ceiling = max(10.0 * lin.violation, 1.0)
    for it in range(1, cfg.max_iterations + 1):
        data = lin.data
        data.w_trust, data.penalty = weight, lam
        sub.update(data)
        sol = sub.solve(solver)
        solve_time += sol.solve_time_s
        new = Trajectory(x=sol.x, v=sol.v, xa=sol.xa, m=sol.m).with_unit_quaternions()
        new_lin = linearize(new)
        new_merit = new_lin.cost + lam * new_lin.violation
        predicted = merit - (sol.cost + lam * sol.penalty_l1)
        actual = merit - new_merit
        step = _step_size(sub, new, ref, data.max_thrust_N)
        small = step <= cfg.tol_step or predicted <= cfg.tol_decrease * max(1.0, abs(merit))
        ratio = actual / predicted if predicted > 0.0 else (1.0 if actual >= 0.0 else -1.0)
        # filter acceptance (Fletcher & Leyffer): a step that the merit rejects is still taken
        # when no earlier iterate is better in both cost and violation -- this avoids the
        # Maratos effect of the exact-penalty merit near the curved constraint manifold
        acceptable = new_lin.violation <= violation_ceiling and all(
            new_lin.cost < jf - _GAMMA * new_lin.violation or new_lin.violation < (1 - _GAMMA) * vf
            for jf, vf in filter_
        )
        accepted = ratio >= 0.0 or small or acceptable
        history.append(ScpIteration(step, new_merit, predicted, actual, accepted, weight,
                                    new_lin.max_violation, sol.solve_time_s, sol.iterations))
        if accepted:
            filter_.append((lin.cost, lin.violation))
            ref, lin, merit = new, new_lin, new_merit
            if small and lin.max_violation <= cfg.tol_violation:
                return ScpResult(True, ref, it, history, sol, time.perf_counter() - t0,
                                 solve_time, lin.max_violation)
        if ratio < 0.1:
            weight = min(weight * 10.0, w_hi)
        elif ratio > 0.25:
            weight = max(weight / 10.0, w_lo)
    return ScpResult(False, ref, cfg.max_iterations, history, sol, time.perf_counter() - t0,
                     solve_time, lin.max_violation)
