"""Successive convexification (SCvx) with an adaptive quadratic trust region.

Each iteration convexifies the problem about the reference (a :class:`Trajectory`), solves
the convex subproblem (:class:`~mpc_docking.opt.problem.Subproblem`) and judges the candidate by the
exact-penalty merit ``phi(z) = J(z) + lambda * V(z)``, where ``V`` is the scaled L1 violation
of the *nonlinear* problem (attitude-dynamics defects, keep-out, thrust box, terminal
conditions).  The subproblem's own penalized cost ``L(z)`` predicts ``phi``; with the ratio
``r = (phi(ref) - phi(new)) / (phi(ref) - L(new))`` the step is rejected (``r < 0``) or
accepted, and the trust-region weight ``w`` of the penalty ``w ||z - z_ref||^2`` follows
Nielsen's Levenberg-Marquardt rule (``w *= max(1/3, 1 - (2r - 1)^3)`` on acceptance, doubling
growth on rejection) -- a smooth form of the SCvx trust region of Mao, Szmuk & Acikmese
(2016).  Virtual control and slacks keep every subproblem
feasible.

Convergence test (an iteration limit alone never declares success): an accepted step from
an *accurate* solve (status ``optimal``) whose largest scaled change is below ``tol_step`` --
or whose predicted merit decrease is below ``tol_decrease`` relative -- with the nonlinear
violation ``V`` of the new reference below ``tol_violation``.  An inaccurate solve
(``optimal_inaccurate``: an iteration-capped ADMM solve, Clarabel's "almost solved") never
counts toward convergence: its candidate is taken only when the merit does not increase,
and its prediction is no evidence of stationarity.

A stall is its own status (:class:`ScpStatus`): the trust weight at its upper bound and a
step that is rejected, or that is small but from an inaccurate solve.  Then the trust
region, not optimality, makes the steps small (the penalized subproblem's step and its
predicted decrease both scale as ``1 / w``), so the SCP stops with ``stalled`` and says why
-- it does not report the stall as convergence.
"""

from __future__ import annotations

import enum
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from mpc_docking.opt.problem import (
    Subproblem,
    SubproblemData,
    SubproblemError,
    SubproblemSolution,
)
from mpc_docking.opt.solvers import SolverSettings
from mpc_docking.opt.threads import single_blas_thread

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


@dataclass(frozen=True)
class Linearization:
    """The subproblem data about a reference and the reference's nonlinear merit parts."""

    data: SubproblemData | None
    """None for a merit-only evaluation (a candidate the SCP will not linearize about)."""
    cost: float
    """The problem's cost J at the reference."""
    violation: float
    """Scaled L1 violation V of the nonlinear constraints at the reference."""
    max_violation: float
    """Largest single violation (defect, keep-out, box or terminal residual), physical units."""


Linearizer = Callable[[Trajectory], Linearization]
AbandonHook = Callable[[int, "ScpIteration"], bool]
"""``abandon(iteration, accepted) -> bool``, called after every accepted iteration with its
diagnostics (:class:`ScpIteration`: the new merit, the predicted and actual decreases, the
trust weight): True stops the SCP unconverged."""
MAX_SOLVER_FAILURES = 3
"""Consecutive convex-solver failures (each retried with a 10x trust weight) before giving up."""


@dataclass(frozen=True)
class ScpSettings:
    """Algorithm parameters of the successive convexification."""

    max_iterations: int = 100
    trust_weight: float = 1e-3
    """Initial weight of the trust-region penalty on scaled variables."""
    trust_weight_bounds: tuple[float, float] = (1e-7, 1e3)
    penalty: float = 1e3
    """Exact-penalty weight lambda on scaled virtual control and slacks."""
    tol_step: float = 1e-6
    tol_decrease: float = 1e-5
    tol_violation: float = 1e-8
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


class ScpStatus(enum.Enum):
    """How a successive convexification ended."""

    CONVERGED = "converged"
    """The convergence test held on an accurate solve (module docstring)."""
    STALLED = "stalled"
    """The trust weight reached its upper bound without an accurate small step."""
    MAX_ITERATIONS = "max_iterations"
    """The iteration limit ended it (unconverged)."""
    ABANDONED = "abandoned"
    """The caller's ``abandon`` hook stopped it (unconverged)."""


ACCURATE_STATUS = "optimal"
"""The subproblem status of an accurate solve (the only one that counts toward convergence)."""


@dataclass(frozen=True)
class ScpResult:
    """Outcome of a successive convexification."""

    status: ScpStatus
    trajectory: Trajectory
    iterations: int
    history: list[ScpIteration] = field(default_factory=list)
    last_solution: SubproblemSolution | None = None
    wall_time_s: float = 0.0
    solve_time_s: float = 0.0
    """Sum of the convex solves' wall times (cvxpy included), s."""
    max_violation: float = np.inf
    reason: str = ""
    """Why the SCP ended (empty when converged)."""
    next_trust: tuple[float, float] | None = None
    """The trust weight and its growth factor the SCP would have gone on with after its last
    judged step (None: none judged; a solver failure's tighter retry is not carried): a
    caller that continues the iteration in a later call (the receding horizon's real-time
    iterations) starts there (:func:`solve_scp`'s ``trust``)."""

    @property
    def converged(self) -> bool:
        """Whether the convergence test held on an accurate solve."""
        return self.status is ScpStatus.CONVERGED


def _step_size(sub: Subproblem, new: Trajectory, ref: Trajectory) -> float:
    S = sub.scaling
    steps = [
        np.max(np.abs(new.x - ref.x) / S.translation),
        np.max(np.abs(new.v - ref.v)) / S.force_N,
    ]
    if new.xa is not None and ref.xa is not None:
        steps.append(np.max(np.abs(new.xa - ref.xa) / S.attitude))
    if new.m is not None and ref.m is not None:
        steps.append(np.max(np.abs(new.m - ref.m)) / S.torque_Nm)
    return float(max(steps))


@dataclass(frozen=True)
class _Verdict:
    """The merit test of one candidate (module docstring)."""

    predicted: float
    """Predicted merit decrease ``phi(ref) - L(new)``."""
    actual: float
    """Actual merit decrease ``phi(ref) - phi(new)``."""
    ratio: float
    accurate: bool
    """The solve was accurate (status ``optimal``)."""
    small: bool
    """A small step from an accurate solve (a convergence candidate)."""
    accepted: bool


def _judge(cfg: ScpSettings, sol: SubproblemSolution, merit: float, new_merit: float,
           step: float) -> _Verdict:
    """Judge a candidate of merit ``new_merit`` and scaled step ``step`` from a reference of
    merit ``merit``."""
    predicted = merit - (sol.cost + cfg.penalty * sol.penalty_l1)
    actual = merit - new_merit
    # a small step counts only from an accurate solve: then a prediction below -tol
    # says the reference violates the subproblem's hard constraints (the solution is
    # the model's best and is taken, as a small step).  An inaccurate solve (an ADMM
    # solve stopped at its cap) is never a small step: its candidate is accepted only
    # if the merit does not increase, and it never counts toward convergence
    accurate = sol.status == ACCURATE_STATUS
    tol = cfg.tol_decrease * max(1.0, abs(merit))
    small = accurate and (step <= cfg.tol_step or predicted <= tol)
    ratio = actual / predicted if predicted > 0.0 else (1.0 if actual >= 0.0 else -1.0)
    return _Verdict(predicted, actual, ratio, accurate, small, ratio >= 0.0 or small)


def _next_trust_weight(weight: float, growth: float, verdict: _Verdict,
                       bounds: tuple[float, float]) -> tuple[float, float]:
    """The trust-region weight and its growth factor for the next iteration."""
    w_lo, w_hi = bounds
    if verdict.accepted:  # Nielsen's Levenberg-Marquardt update of the trust-region weight
        # (clamped to both bounds: an accepted step with ratio < 0 grows the weight)
        return min(max(weight * max(1.0 / 3.0, 1.0 - (2.0 * verdict.ratio - 1.0) ** 3), w_lo),
                   w_hi), 2.0
    return min(weight * growth, w_hi), 2.0 * growth


def _stall_reason(w_hi: float, status: str, step: float, violation: float,
                  verdict: _Verdict) -> str:
    """Why the SCP stalled (trust weight at its bound ``w_hi``)."""
    what = ("rejected a step" if not verdict.accepted else
            f"took a small step ({step:.1e}) from a {status} solve")
    return (f"stalled: the trust weight is at its bound {w_hi:g} and the SCP {what} "
            f"(violation {violation:.1e}, predicted decrease {verdict.predicted:.1e}, "
            f"actual {verdict.actual:.1e})")


def _solve_about(sub: Subproblem, lin: Linearization, solver: SolverSettings, weight: float,
                 penalty: float, failures: int) -> SubproblemSolution | None:
    """The subproblem linearized in ``lin`` solved with trust weight ``weight`` and penalty
    ``penalty``; None when the solver fails, its :class:`SubproblemError` raised when that
    failure is the :data:`MAX_SOLVER_FAILURES`-th in a row (``failures`` before it)."""
    data = lin.data
    assert data is not None  # a merit-only evaluation is never linearized about
    data.w_trust, data.penalty = weight, penalty
    sub.update(data)
    try:
        return sub.solve(solver)
    except SubproblemError:
        if failures + 1 >= MAX_SOLVER_FAILURES:
            raise
        return None


@dataclass
class _Record:
    """What a run of :func:`solve_scp` has gathered: its history, last solution and solve
    time since ``t0`` (``time.perf_counter()``)."""

    t0: float
    history: list[ScpIteration] = field(default_factory=list)
    sol: SubproblemSolution | None = None
    solve_time: float = 0.0
    trust: tuple[float, float] | None = None
    """The trust weight and growth after the last iteration's update."""

    def result(self, status: ScpStatus, ref: Trajectory, iterations: int, violation: float,
               reason: str = "") -> ScpResult:
        """The result of the run ending now with ``status`` at the reference ``ref``."""
        return ScpResult(status, ref, iterations, self.history, self.sol,
                         time.perf_counter() - self.t0, self.solve_time, violation, reason,
                         self.trust)


@single_blas_thread()
def solve_scp(
    sub: Subproblem,
    linearize: Linearizer,
    initial: Trajectory,
    solver: SolverSettings,
    settings: ScpSettings | None = None,
    project: Callable[[Trajectory], Trajectory] = lambda traj: traj,
    abandon: AbandonHook | None = None,
    merit_only: Linearizer | None = None,
    project_initial: Callable[[Trajectory], Trajectory] | None = None,
    trust: tuple[float, float] | None = None,
) -> ScpResult:
    """Run successive convexification from ``initial`` until the convergence test holds.

    The loop stays here in one piece (its steps -- the guarded solve, the merit test, the
    trust-weight update, the stall reason, the record -- are the helpers above): it threads
    the reference, the merit, the trust weight and the failure count through every
    iteration, and split further it would only pass them around.

    Parameters
    ----------
    sub : Subproblem
        The subproblem (reused across iterations and calls).
    linearize : callable
        ``linearize(reference) -> Linearization``.
    initial : Trajectory
        Initial reference (need not be dynamically feasible).
    solver : SolverSettings
        Convex solver and tolerances.
    settings : ScpSettings, optional
        Algorithm parameters.
    project : callable, optional
        Maps every candidate onto the nonlinear dynamics before it is judged, e.g. a
        single-shooting rollout of the attitude under the candidate torques (a second-order
        correction: the linearization error then shows only in the terminal and path
        constraints, not in hundreds of node defects).
    abandon : callable, optional
        ``abandon(iteration, accepted) -> bool`` (:data:`AbandonHook`) after every accepted
        step, with its :class:`ScpIteration`: True stops the SCP unconverged (a caller
        screening many problems, e.g. a final-time sweep, drops one that cannot compete).
    merit_only : callable, optional
        ``merit_only(candidate) -> Linearization`` with the cost and violations only (``data``
        None), the same values as ``linearize``'s: used for the last iteration's candidate,
        about which the SCP will not linearize (a real-time iteration's one step).
    project_initial : callable, optional
        Maps ``initial`` before the first linearization (default ``project``): a guess
        whose states are a path rather than its controls' response (a fly-around guess has
        no thrust) is kept as a path where the subproblem's own dynamics are exact in the
        controls, which make it consistent in the first step.
    trust : (float, float), optional
        Start with this trust weight and growth factor (a previous result's
        :attr:`ScpResult.next_trust`) instead of ``settings.trust_weight`` and 2.

    Raises
    ------
    SubproblemError
        If the convex solver fails ``MAX_SOLVER_FAILURES`` times in a row.

    Runs with one BLAS thread (:mod:`mpc_docking.opt.threads`: its matrices are small).
    """
    cfg = settings or ScpSettings()
    lam = cfg.penalty
    w_hi = cfg.trust_weight_bounds[1]
    rec = _Record(time.perf_counter())
    ref = (project_initial or project)(initial)
    lin = linearize(ref)
    merit = lin.cost + lam * lin.violation
    weight, growth = trust if trust is not None else (cfg.trust_weight, 2.0)
    failures = 0
    it = 0
    for it in range(1, cfg.max_iterations + 1):
        sol = _solve_about(sub, lin, solver, weight, lam, failures)
        if sol is None:
            # a numerically difficult subproblem: retry from the same reference with a
            # tighter trust region (_solve_about gives up after MAX_SOLVER_FAILURES in a row)
            failures += 1
            weight = min(weight * 10.0, w_hi)  # (not carried: next_trust is the merit's)
            continue
        failures = 0
        rec.sol = sol
        rec.solve_time += sol.solve_time_s
        new = project(Trajectory(x=sol.x, v=sol.v, xa=sol.xa, m=sol.m))
        new_lin = (merit_only if merit_only is not None and it == cfg.max_iterations
                   else linearize)(new)
        new_merit = new_lin.cost + lam * new_lin.violation
        step = _step_size(sub, new, ref)
        v = _judge(cfg, sol, merit, new_merit, step)
        rec.history.append(ScpIteration(step, new_merit, v.predicted, v.actual, v.accepted,
                                        weight, new_lin.max_violation, sol.solve_time_s,
                                        sol.iterations))
        at_cap = weight >= w_hi
        rec.trust = _next_trust_weight(weight, growth, v, cfg.trust_weight_bounds)
        if v.accepted:
            ref, lin, merit = new, new_lin, new_merit
            if v.small and lin.max_violation <= cfg.tol_violation:
                return rec.result(ScpStatus.CONVERGED, ref, it, lin.max_violation)
            if abandon is not None and abandon(it, rec.history[-1]):
                return rec.result(ScpStatus.ABANDONED, ref, it, lin.max_violation,
                                  f"abandoned by the caller after iteration {it}")
        if at_cap and (not v.accepted or (not v.accurate and step <= cfg.tol_step)):
            return rec.result(ScpStatus.STALLED, ref, it, lin.max_violation,
                              _stall_reason(w_hi, sol.status, step, lin.max_violation, v))
        weight, growth = rec.trust
    return rec.result(ScpStatus.MAX_ITERATIONS, ref, it, lin.max_violation,
                      f"not converged after {it} iterations (violation "
                      f"{lin.max_violation:.1e})")
