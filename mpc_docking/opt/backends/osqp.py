"""OSQP (ADMM: equality and inequality rows, no cones) on the direct data.

The slack variables are in units of ``1 / penalty`` (a column scaling): with ``penalty =
1e3`` in the cost vector, OSQP's cost scaling shrank the thrust, torque and trust-region
terms (curvature ~1e-3) by 1e-3 and the problem became LP-like (a mid-SCP subproblem at
N = 50: > 20 000 ADMM iterations; with the slack units 3 250, and independent of the penalty
from 1e2 to 1e5).  The rows ``s >= 0`` keep a unit coefficient: scaled with their column
they cost ADMM 10-50x the iterations (measured; OSQP's equilibration does not recover it).

Staged tolerances with polishing (:func:`staged_osqp_solve`): ADMM stops at the loosest
stage, polishes, and goes on to the next only while the polished point is no KKT point (the
keep-out arc makes the ADMM tail slow while the active set is right long before).  The
workspace is set up once per structure and settings and updated with values only; the warm
start is the primal guess (default: the reference, ``dz = 0``) and the previous solve's
multipliers.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from mpc_docking.opt.backends.base import BackendResult, tags_of
from mpc_docking.opt.blocks import ConicProblem
from mpc_docking.opt.blocks.base import Pattern
from mpc_docking.opt.problem import ConeKind, FloatArray, SolveStatus
from mpc_docking.opt.solvers import SolverSettings

OSQP_STAGES = (1e-3, 1e-4, 1e-5, 1e-6)
"""Tolerances of the staged OSQP solve, loosest first (each above the settings' ``eps``)."""
POLISH_TOL = 1e-9
"""Residuals a polished OSQP point must reach to be taken as the solution (measured: 1e-15
when the active set is right; OSQP also reports success for a polished point that is only
better than the ADMM iterate, e.g. 6e-5, which would stall the SCP's 1e-8 test)."""


def staged_osqp_solve(
    solver: Any, stages: list[float], settings: SolverSettings, lower: FloatArray,
    upper: FloatArray, max_iter: int,
) -> tuple[Any, int, str]:
    """Run a set-up OSQP workspace through the staged tolerances; ``(results, iterations,
    outcome)``.

    ADMM runs to ``stages[0]`` and polishes; while the polished point is no KKT point
    (:func:`_polished_kkt`) it goes on from its iterate to the next tolerance.  The
    iterations are capped at ``max_iter`` in all; if the cap ends a solve that has not
    solved any stage, with residuals above ``settings.accept_residual``, the cap rises
    once to ``settings.max_iter_rescue`` (when larger) and ADMM goes on.

    ``outcome``: ``"optimal"`` when the last stage was solved or a polished point is a KKT
    point; ``"optimal_inaccurate"`` when the cap ended the solve with primal and dual
    residuals at most ``settings.accept_residual``, or after a looser stage was solved (a
    solution to that stage's tolerance only: the SCP does not take it as a converged
    step, see :func:`~mpc_docking.opt.scp.solve_scp`); otherwise OSQP's status text (a
    failure).
    """
    solved = 1
    budget, used, k = max_iter, 0, 0
    loose = False
    while True:
        solver.update_settings(eps_abs=stages[k], eps_rel=stages[k], max_iter=budget - used)
        results = solver.solve(raise_error=False)
        used += int(results.info.iter)
        status = int(results.info.status_val)
        if status == solved:
            if k + 1 == len(stages) or _polished_kkt(
                    results, lower, upper, min(float(settings.eps), POLISH_TOL)):
                return results, used, "optimal"
            k, loose = k + 1, True
            if used < budget:
                continue
        finite = bool(np.all(np.isfinite(results.x)) and np.all(np.isfinite(results.y)))
        if finite and used >= budget and (loose or (settings.accept_residual > 0.0 and (
                _small_residuals(results, settings.accept_residual)))):
            return results, used, "optimal_inaccurate"
        if used >= budget and budget < settings.max_iter_rescue:
            budget = settings.max_iter_rescue  # the cap ended a hard solve: go on
            continue
        return results, used, str(results.info.status)


def _small_residuals(results: Any, tol: float) -> bool:
    """Whether an OSQP result has finite iterates and primal and dual residuals <= ``tol``."""
    x, y = np.asarray(results.x), np.asarray(results.y)
    return bool(np.all(np.isfinite(x)) and np.all(np.isfinite(y))
                and results.info.prim_res <= tol and results.info.dual_res <= tol)


def _polished_kkt(results: Any, lower: FloatArray, upper: FloatArray, tol: float) -> bool:
    """Whether OSQP's polished point is a KKT point to ``tol``: polishing succeeded, the
    primal and dual residuals are below ``tol``, and every multiplier has the sign of its
    bound (OSQP: ``y_i > 0`` only at an upper bound, ``y_i < 0`` only at a lower one; the
    relative tolerance is ``tol`` of the largest multiplier)."""
    info = results.info
    if int(info.status_polish) != 1 or info.prim_res > tol or info.dual_res > tol:
        return False
    y = np.asarray(results.y)
    ymax = max(1.0, float(np.max(np.abs(y)))) if y.size else 1.0
    bad_up = (y > tol * ymax) & ~np.isfinite(upper)
    bad_lo = (y < -tol * ymax) & ~np.isfinite(lower)
    return not bool(np.any(bad_up) or np.any(bad_lo))


DIRECT_STAGES = (1e-2, *OSQP_STAGES)
"""The direct backend's stages, from 1e-2: with the warm start the polished point is often a
KKT point after a few dozen iterations."""


class OsqpBackend:
    """OSQP on the direct data (module docstring)."""

    name = "osqp"
    cones = frozenset({ConeKind.ZERO, ConeKind.NONNEG})

    def __init__(self) -> None:
        self._solver: Any = None
        self._pattern: Pattern | None = None
        self._prob: ConicProblem | None = None
        self._csc: Any = None
        self._settings: SolverSettings | None = None
        self._stages: list[float] = []
        self._max_iter = 0
        self._col = np.zeros(0)
        self._bound_mask = np.zeros(0, dtype=bool)
        self._x0: FloatArray | None = None
        self._y0: FloatArray | None = None
        self.stages: tuple[float, ...] = DIRECT_STAGES
        self.warm = True
        """Warm-start from the previous solve's multipliers (False: from zero)."""

    def _data(self, prob: ConicProblem) -> tuple[FloatArray, FloatArray, FloatArray]:
        col = np.ones(prob.n)
        col[prob.slack_cols] = 1.0 / max(float(self._penalty(prob)), 1e-12)
        self._col = col
        vals = prob.A_vals * col[prob.pattern.cols]
        vals[self._bound_mask] = 1.0
        return vals, prob.p * col**2, prob.q * col

    @staticmethod
    def _penalty(prob: ConicProblem) -> float:
        """The exact-penalty weight: the slacks' cost coefficient."""
        return float(prob.q[prob.slack_cols[0]]) if prob.slack_cols.size else 1.0

    def setup(self, prob: ConicProblem, settings: SolverSettings) -> None:
        import osqp

        from mpc_docking.opt.backends.clarabel import CscPattern, diagonal

        pat = prob.pattern
        self._csc = CscPattern(pat.rows, pat.cols, (prob.n_rows, prob.n))
        self._bound_mask = np.isin(pat.rows, prob.bound_rows)
        self._pattern, self._prob, self._settings = pat, prob, settings
        opts = settings.cvxpy_options()
        opts.pop("ignore_dpp", None)
        eps = float(settings.eps)
        self._max_iter = int(opts.pop("max_iter"))
        stages = [e for e in self.stages if e > eps] if opts.get("polishing") else []
        self._stages = [*stages, eps]
        vals, Pd, q = self._data(prob)
        A = self._csc.matrix(vals)
        self._solver = osqp.OSQP()
        self._solver.setup(diagonal(Pd), q, A, prob.lo, prob.hi, verbose=False, **{
            **opts, "eps_abs": self._stages[0], "eps_rel": self._stages[0],
            "max_iter": self._max_iter})
        self._y0 = None

    def update(self, prob: ConicProblem) -> None:
        if prob.pattern is not self._pattern:
            raise ValueError("osqp: update with another structure (setup again)")
        vals, Pd, q = self._data(prob)
        self._solver.update(q=q, l=prob.lo, u=prob.hi, Px=Pd, Ax=vals[self._csc.perm])
        self._solver.update_settings(eps_abs=self._stages[0], eps_rel=self._stages[0],
                                     max_iter=self._max_iter)
        self._prob = prob

    def warm_start(self, z: FloatArray | None, y: FloatArray | None) -> None:
        """Primal ``z`` in the problem's units (None: the reference) and dual ``y`` in
        OSQP's (None: the previous solve's multipliers)."""
        self._x0 = None if z is None else z / self._col
        if y is not None:
            self._y0 = y

    def solve(self) -> BackendResult:
        prob, settings = self._prob, self._settings
        assert prob is not None and settings is not None
        t0 = time.perf_counter()
        y0 = self._y0 if self._y0 is not None and self.warm else np.zeros(prob.n_rows)
        x0 = self._x0 if self._x0 is not None else np.zeros(prob.n)
        self._x0 = None
        self._solver.warm_start(x=x0, y=y0)
        results, used, out = staged_osqp_solve(self._solver, self._stages, settings,
                                               prob.lo, prob.hi, self._max_iter)
        elapsed = time.perf_counter() - t0
        x, y = np.asarray(results.x, dtype=float), np.asarray(results.y, dtype=float)
        status = {"optimal": SolveStatus.OPTIMAL,
                  "optimal_inaccurate": SolveStatus.OPTIMAL_INACCURATE}.get(out)
        if status is None:
            self._y0 = None
            status = (SolveStatus.INFEASIBLE if "infeasible" in out else
                      SolveStatus.MAX_ITERATIONS if "maximum" in out else SolveStatus.FAILED)
            return BackendResult(status, x * self._col, y, used, elapsed, out)
        self._y0 = y.copy()
        return BackendResult(status, x * self._col, y, used, elapsed, out)

    def emitted(self) -> set[str]:
        assert self._prob is not None
        return tags_of(self._prob, cones=False)
