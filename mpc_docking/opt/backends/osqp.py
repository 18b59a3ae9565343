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

Why the keep-out arc is hard for ADMM (measured on the 134 subproblems of a
``tests/data/short_docking.toml`` closed loop, N = 30, cold ADMM to 1e-4 without polishing):
without the keep-out rows ADMM needs 100-275 iterations, without the terminal rows 75-200,
with both 10 000-20 000; the slack form is not the cause (the same iterations with the slacks
fixed at zero), nor are OSQP's settings (rho 1e-4..1, fixed or adaptive, every interval,
0-100 scaling iterations, alpha, sigma, a cost scale: none below 10 000 on the arc).  On the
arc the trajectory slides along the tangent planes: keep-out rows within 1e-7-1e-6 of their
bound with multipliers 1e-11-1e-9 (weakly active), next to the last node's and midpoint's
rows, nearly dependent on the terminal rows, whose multipliers (10-18) are four orders above
the cost curvature (2e-3): the smallest singular value of the active rows falls from
2e-3-7e-3 without the keep-out rows to 6e-5-4e-4 with them.  ADMM identifies that active set
only at 1e-5 (at 1e-4 two last-midpoint rows still carry multipliers of 3-4 that are zero at
the optimum; the exact KKT solve of that set has multipliers of 345 and violates 28 rows by
up to 1.7e-3).  What helps (same corpus, warm-started as in the loop, against Clarabel at
1e-10, a solve counted when within 1e-5 in objective and violation):

* :data:`ROW_SCALE`: the dynamics rows times 10 (for ADMM: their step size ``rho`` times
  100, on top of OSQP's 1e3 for equality rows).  Solved 32 -> 47 of 67, median iterations
  5000 -> 2250.  The keep-out and terminal rows times 10 instead: also 47 of 67.
* :data:`KKT_STEPS`: :func:`active_set_kkt`, the exact equality-constrained KKT solve of the
  active set the ADMM iterate identifies, verified, at every stage whose OSQP-polished point
  is no KKT point and when the cap ends the solve (OSQP's polish regularizes, and it reports
  success for points that are no KKT points).  Alone: 44 of 67; with the row scaling 54 of
  67 at a median 950 iterations (the tumbling_target corpus, N = 30, every 15th of 453
  records: 28 -> 31 of 31, median 2625 -> 25 iterations).

In the tumbling_target solver study (``reports/solver_study``: 200 records of the point and
synchronized runs) the two together took OSQP from 177 to 195 of 200 solved, the median solve
with the update from 47 to 36 ms and the p95 from 553 to 376 ms (Clarabel: 200 of 200, 53 and
85 ms).  Not fixed: the rest of the keep-out-arc records, where no stage's active set is right
before 1e-5; there the failed KKT attempts add time (up to ~4 sparse LU factorizations per
stage), and ``tests/data/short_docking.toml`` in point mode still ends in a collision with
OSQP (as before; point_reached with Clarabel).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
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
    polisher: Callable[[Any], tuple[FloatArray, FloatArray] | None] | None = None,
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

    ``polisher``: called with the results of every solved stage whose polished point is no
    KKT point, and of a solve the cap ends; a ``(x, y)`` it returns is a verified KKT point
    and ends the solve (``"optimal"``, results with that ``x`` and ``y``).
    """
    solved = 1
    budget, used, k = max_iter, 0, 0
    loose = False
    while True:
        solver.update_settings(eps_abs=stages[k], eps_rel=stages[k], max_iter=budget - used)
        results = solver.solve(raise_error=False)
        used += int(results.info.iter)
        status = int(results.info.status_val)
        finite = bool(np.all(np.isfinite(results.x)) and np.all(np.isfinite(results.y)))
        if status == solved and _polished_kkt(
                results, lower, upper, min(float(settings.eps), POLISH_TOL)):
            return results, used, "optimal"
        if finite and polisher is not None and (status == solved or used >= budget):
            point = polisher(results)
            if point is not None:
                return _Point(point[0], point[1], results.info), used, "optimal"
        if status == solved:
            if k + 1 == len(stages):
                return results, used, "optimal"
            k, loose = k + 1, True
            if used < budget:
                continue
        if finite and used >= budget and (loose or (settings.accept_residual > 0.0 and (
                _small_residuals(results, settings.accept_residual)))):
            return results, used, "optimal_inaccurate"
        if used >= budget and budget < settings.max_iter_rescue:
            budget = settings.max_iter_rescue  # the cap ended a hard solve: go on
            continue
        return results, used, str(results.info.status)


@dataclass(frozen=True)
class _Point:
    """A results-like record of a point the polisher verified."""

    x: FloatArray
    y: FloatArray
    info: Any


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


def active_set_kkt(
    P: Any, q: FloatArray, A: Any, lower: FloatArray, upper: FloatArray, x: FloatArray,
    y: FloatArray, tol: float, steps: int, tried: set[bytes] | None = None,
) -> tuple[FloatArray, FloatArray] | None:
    """An exact KKT point of ``min 0.5 x'Px + q'x, lower <= Ax <= upper`` from the active
    set an ADMM iterate ``(x, y)`` identifies, or None.

    The active set is OSQP's polishing guess (row ``i`` at its lower bound when
    ``a_i x - l_i < -y_i``, at its upper bound when ``u_i - a_i x < y_i``; the equality rows
    always); the equality-constrained KKT system of that set is solved by a sparse LU
    (scipy's SuperLU; a ``1e-12`` dual regularization for a dependent set, removed by
    iterative refinement).  When the point is not optimal, up to ``steps`` primal-dual
    active-set corrections follow (rows that the point violates join the set, rows whose
    multiplier has the wrong sign leave it).  Returned only when verified to ``tol``: the
    rows hold to ``tol`` (relative to max(1, |bound|)), the stationarity residual is at most
    ``tol`` of the largest term, and every multiplier has its bound's sign.  ``tried``: the
    active sets already solved for this problem (a set in it is not solved again; the sets
    solved here are added).
    """
    import scipy.sparse as sp
    import scipy.sparse.linalg as spla

    m, n = A.shape
    A = A.tocsr()  # row slices
    eq = lower == upper
    r = A @ x
    lo_act = np.isfinite(lower) & (eq | (r - lower < -y))
    up_act = np.isfinite(upper) & ~lo_act & (upper - r < y)
    At = A.T.tocsc()
    bscale = np.maximum(1.0, np.where(np.isfinite(lower), np.abs(lower), 0.0))
    bscale = np.maximum(bscale, np.where(np.isfinite(upper), np.abs(upper), 0.0))
    for _ in range(steps + 1):
        key = np.packbits(np.r_[lo_act, up_act]).tobytes()
        if tried is not None:
            if key in tried:
                return None
            tried.add(key)
        idx = np.flatnonzero(lo_act | up_act)
        Aa = A[idx]
        b = np.where(lo_act[idx], lower[idx], upper[idx])
        K = sp.bmat([[P, Aa.T], [Aa, None]], format="csc")
        reg = sp.diags(np.r_[np.zeros(n), np.full(idx.size, -1e-12)], format="csc")
        rhs = np.r_[-q, b]
        try:
            lu = spla.splu((K + reg).tocsc())
        except RuntimeError:  # exactly singular
            return None
        sol = lu.solve(rhs)
        for _ in range(3):
            sol = sol + lu.solve(rhs - K @ sol)
        if not np.all(np.isfinite(sol)):
            return None
        xn = sol[:n]
        yn = np.zeros(m)
        yn[idx] = sol[n:]
        rn = A @ xn
        act = lo_act | up_act
        viol_lo = ~act & (rn < lower - tol * bscale)
        viol_up = ~act & (rn > upper + tol * bscale)
        ymax = max(1.0, float(np.max(np.abs(yn))))
        bad_lo = lo_act & ~eq & (yn > tol * ymax)
        bad_up = up_act & (yn < -tol * ymax)
        if not (viol_lo.any() or viol_up.any() or bad_lo.any() or bad_up.any()):
            Px = P @ xn
            Aty = At @ yn
            dual = float(np.max(np.abs(Px + q + Aty), initial=0.0))
            scale = max(1.0, float(np.max(np.abs(q), initial=0.0)),
                        float(np.max(np.abs(Aty), initial=0.0)),
                        float(np.max(np.abs(Px), initial=0.0)))
            return (xn, yn) if dual <= tol * scale else None
        lo_act = (lo_act & ~bad_lo) | viol_lo
        up_act = (up_act & ~bad_up) | viol_up
    return None


ROW_SCALE: Mapping[str, float] = {"dynamics": 10.0, "attitude_dynamics": 10.0}
"""Default row scaling of :class:`OsqpBackend` (module docstring)."""
KKT_STEPS = 3
"""Default active-set corrections of the exact KKT polish (:func:`active_set_kkt`)."""

DIRECT_STAGES = (1e-2, *OSQP_STAGES)
"""The direct backend's stages, from 1e-2: with the warm start the polished point is often a
KKT point after a few dozen iterations."""


class OsqpBackend:
    """OSQP on the direct data (module docstring)."""

    name = "osqp"
    cones = frozenset({ConeKind.ZERO, ConeKind.NONNEG})
    primal_warm_start = True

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
        self.row_scale: Mapping[str, float] = ROW_SCALE
        """Row scaling by block tag (rows and bounds times the factor; the multipliers
        divided by it): for ADMM the same as a block's step size ``rho`` times its square."""
        self.kkt_steps: int | None = KKT_STEPS
        """None: OSQP's own polishing only.  An integer: also the exact active-set KKT
        solve of :func:`active_set_kkt` with that many corrections at every solved stage
        whose polished point is no KKT point."""
        self._rows = np.ones(0)
        self._P: Any = None
        self._q = np.zeros(0)
        self._A: Any = None

    def _data(self, prob: ConicProblem) -> tuple[FloatArray, FloatArray, FloatArray]:
        col = np.ones(prob.n)
        col[prob.slack_cols] = 1.0 / max(float(self._penalty(prob)), 1e-12)
        self._col = col
        vals = prob.A_vals * col[prob.pattern.cols]
        vals[self._bound_mask] = 1.0
        d = np.ones(prob.n_rows)
        for tag, start, count in prob.pattern.row_tags:
            if tag in self.row_scale:
                d[start:start + count] = float(self.row_scale[tag])
        self._rows = d
        vals = vals * d[prob.pattern.rows]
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
        self._keep(Pd, q, A)
        self._solver = osqp.OSQP()
        self._solver.setup(diagonal(Pd), q, A, *self._bounds(prob), verbose=False, **{
            **opts, "eps_abs": self._stages[0], "eps_rel": self._stages[0],
            "max_iter": self._max_iter})
        self._y0 = None

    def _bounds(self, prob: ConicProblem) -> tuple[FloatArray, FloatArray]:
        """The row bounds in the solver's row scaling."""
        return prob.lo * self._rows, prob.hi * self._rows

    def _keep(self, Pd: FloatArray, q: FloatArray, A: Any) -> None:
        """Keep the solver's data for the active-set KKT solve."""
        from mpc_docking.opt.backends.clarabel import diagonal

        if self.kkt_steps is not None:
            self._P, self._q, self._A = diagonal(Pd), q, A.tocsr()

    def _polisher(self, lo: FloatArray, hi: FloatArray, tol: float,
                  ) -> Callable[[Any], tuple[FloatArray, FloatArray] | None] | None:
        steps = self.kkt_steps
        if steps is None:
            return None
        tried: set[bytes] = set()
        return lambda res: active_set_kkt(self._P, self._q, self._A, lo, hi,
                                          np.asarray(res.x), np.asarray(res.y), tol, steps,
                                          tried)

    def update(self, prob: ConicProblem) -> None:
        if prob.pattern is not self._pattern:
            raise ValueError("osqp: update with another structure (setup again)")
        vals, Pd, q = self._data(prob)
        lo, hi = self._bounds(prob)
        self._solver.update(q=q, l=lo, u=hi, Px=Pd, Ax=vals[self._csc.perm])
        if self.kkt_steps is not None:
            self._keep(Pd, q, self._csc.matrix(vals))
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
        lo, hi = self._bounds(prob)
        results, used, out = staged_osqp_solve(
            self._solver, self._stages, settings, lo, hi, self._max_iter,
            self._polisher(lo, hi, min(float(settings.eps), POLISH_TOL)))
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
