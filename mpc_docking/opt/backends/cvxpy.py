"""cvxpy on the direct data: the reference oracle, and any solver cvxpy has.

The problem is the same :class:`~mpc_docking.opt.blocks.ConicProblem` the direct backends
solve, stated in cvxpy as constants (``0.5 sum p z^2 + q.z``, ``A_eq z == b``,
``lo <= A z <= hi`` for the finite bounds, a second-order cone per cone), rebuilt at every
solve: this path is for checking and for solvers without a direct backend, not for speed.
Which cone kinds it accepts depends on the solver (:data:`QP_ONLY`).
"""

from __future__ import annotations

import time
import warnings
from typing import Any

import cvxpy as cp
import numpy as np
import scipy.sparse as sp

from mpc_docking.opt.backends.base import BackendResult, tags_of
from mpc_docking.opt.blocks import ConicProblem
from mpc_docking.opt.blocks.base import EQ
from mpc_docking.opt.problem import ConeKind, FloatArray, SolveStatus
from mpc_docking.opt.solvers import SolverSettings

QP_ONLY = frozenset({"OSQP", "PIQP", "DAQP", "PROXQP", "HIGHS", "QPALM", "CPLEX_QP"})
"""cvxpy solvers that take no second-order cones."""
STATUS = {cp.OPTIMAL: SolveStatus.OPTIMAL, cp.OPTIMAL_INACCURATE: SolveStatus.OPTIMAL_INACCURATE,
          cp.INFEASIBLE: SolveStatus.INFEASIBLE,
          cp.INFEASIBLE_INACCURATE: SolveStatus.INFEASIBLE,
          cp.USER_LIMIT: SolveStatus.MAX_ITERATIONS}


class CvxpyBackend:
    """The problem in cvxpy, solved by ``solver`` with ``options`` (module docstring)."""

    def __init__(self, solver: str = "CLARABEL", options: dict[str, Any] | None = None, *,
                 cones: frozenset[ConeKind] | None = None) -> None:
        """``cones``: the cone kinds to accept (default: what the solver takes); fewer make
        the description choose its cone-free forms, e.g. to check a QP backend's problem
        with an interior-point solver."""
        self.solver = solver.upper()
        self.name = f"cvxpy:{self.solver.lower()}"
        self.primal_warm_start = False
        self.options = dict(options or {})
        own = (frozenset({ConeKind.ZERO, ConeKind.NONNEG}) if self.solver in QP_ONLY
               else frozenset({ConeKind.ZERO, ConeKind.NONNEG, ConeKind.SOC}))
        self.cones = own if cones is None else frozenset(cones) & own
        self._prob: ConicProblem | None = None
        self._settings_options: dict[str, Any] = {}
        self.problem: cp.Problem | None = None

    def setup(self, prob: ConicProblem, settings: SolverSettings) -> None:
        """Keep ``prob``; without explicit ``options`` the settings' own cvxpy options are
        used when they are for this solver."""
        self._prob = prob
        if not self.options and settings.cvxpy_name == self.solver:
            self._settings_options = {k: v for k, v in settings.cvxpy_options().items()
                                      if k != "ignore_dpp"}

    def update(self, prob: ConicProblem) -> None:
        self._prob = prob

    def warm_start(self, z: FloatArray | None, y: FloatArray | None) -> None:
        pass

    def build(self, prob: ConicProblem) -> tuple[cp.Problem, cp.Variable]:
        """The cvxpy problem of ``prob`` (constants) and its variable."""
        pat = prob.pattern
        z = cp.Variable(prob.n, name="z")
        A = sp.csr_matrix((prob.A_vals, (pat.rows, pat.cols)), shape=(prob.n_rows, prob.n))
        eq = pat.kinds == EQ
        cons: list[cp.Constraint] = []
        if np.any(eq):
            cons.append(A[eq] @ z == prob.hi[eq])
        lo_rows = ~eq & np.isfinite(prob.lo)
        hi_rows = ~eq & np.isfinite(prob.hi)
        if np.any(lo_rows):
            cons.append(A[lo_rows] @ z >= prob.lo[lo_rows])
        if np.any(hi_rows):
            cons.append(A[hi_rows] @ z <= prob.hi[hi_rows])
        if pat.cone_dims:
            G = sp.csr_matrix((prob.G_vals, (pat.cone_rows, pat.cone_cols)),
                              shape=(prob.h.size, prob.n))
            e = G @ z + prob.h
            start = 0
            for dim in pat.cone_dims:
                cons.append(cp.SOC(e[start], e[start + 1:start + dim]))
                start += dim
        sq = np.sqrt(0.5 * prob.p)
        objective = cp.sum_squares(cp.multiply(sq, z)) + prob.q @ z + prob.const
        return cp.Problem(cp.Minimize(objective), cons), z

    def solve(self) -> BackendResult:
        prob = self._prob
        assert prob is not None
        problem, z = self.build(prob)
        self.problem = problem
        t0 = time.perf_counter()
        try:
            with warnings.catch_warnings():
                warnings.filterwarnings("ignore", message="Solution may be inaccurate")
                problem.solve(solver=self.solver, **(self.options or self._settings_options))
        except cp.error.SolverError as exc:
            return BackendResult(SolveStatus.FAILED, np.full(prob.n, np.nan), np.zeros(0), 0,
                                 time.perf_counter() - t0, str(exc))
        elapsed = time.perf_counter() - t0
        status = STATUS.get(str(problem.status), SolveStatus.FAILED)
        x = (np.asarray(z.value, dtype=float) if z.value is not None
             else np.full(prob.n, np.nan))
        iters = int(problem.solver_stats.num_iters or 0) if problem.solver_stats else 0
        return BackendResult(status, x, np.zeros(0), iters, elapsed, str(problem.status))

    def emitted(self) -> set[str]:
        assert self._prob is not None
        return tags_of(self._prob)
