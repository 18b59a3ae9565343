"""PIQP (proximal interior point: equality and two-sided inequality rows, no cones) on the
direct data.

PIQP's form is ``min 0.5 z'Pz + c'z, A z = b, h_l <= G z <= h_u``: the equality rows of the
problem go to ``A``, the others (lower, upper and ranged, infinite bounds kept) to ``G``.  The
workspace is set up once per structure and settings and updated with values only.  A
dependency of the package (``pip install piqp``); the backend says so when it is absent.

Measured (PIQP 0.7.0, eps 1e-8): the tumbling-target plan at tf = 420 s, N = 210, took the
same 4 SCP iterations as Clarabel at 0.11-0.14 s per solve against 0.47-1.0 s (cost equal to
2e-8 relative); but on the 392 subproblems of the synchronized closed loop (N = 30, rates
scaled by 0.01) 30 hit the 250-iteration limit with residuals below 1e-8 and a duality gap
stalled at 1e-8 to 1e-5 (1000 iterations still left 19 of them, iterative refinement made it
67; switching the gap test off gave wrong optima, up to 0.39 relative), so that run docks with 2
fallback steps (t = 392 and 396 s) where Clarabel has none.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from mpc_docking.opt.backends.base import BackendResult, tags_of
from mpc_docking.opt.blocks import ConicProblem
from mpc_docking.opt.blocks.base import EQ, IntArray, Pattern
from mpc_docking.opt.problem import ConeKind, FloatArray, SolveStatus, SubproblemError
from mpc_docking.opt.solvers import SolverSettings, not_installed_message, piqp_options


class PiqpBackend:
    """PIQP on the direct data (module docstring)."""

    name = "piqp"
    cones = frozenset({ConeKind.ZERO, ConeKind.NONNEG})
    primal_warm_start = False

    def __init__(self) -> None:
        self._solver: Any = None
        self._pattern: Pattern | None = None
        self._prob: ConicProblem | None = None
        self._eq = np.zeros(0, dtype=np.int64)
        self._ineq = np.zeros(0, dtype=np.int64)
        self._src_eq: IntArray = np.zeros(0, dtype=np.int64)
        self._src_in: IntArray = np.zeros(0, dtype=np.int64)
        self._csc_eq: Any = None
        self._csc_in: Any = None
        self._P: Any = None
        self._A: Any = None
        self._G: Any = None
        self._take_eq: IntArray = np.zeros(0, dtype=np.int64)
        self._take_in: IntArray = np.zeros(0, dtype=np.int64)

    def _matrices(self, prob: ConicProblem) -> tuple[Any, Any]:
        return (self._csc_eq.matrix(prob.A_vals[self._src_eq]),
                self._csc_in.matrix(prob.A_vals[self._src_in]))

    def setup(self, prob: ConicProblem, settings: SolverSettings) -> None:
        try:
            import piqp
        except ImportError as exc:  # e.g. a broken installation
            raise SubproblemError(not_installed_message("piqp")) from exc

        from mpc_docking.opt.backends.clarabel import CscPattern, diagonal

        pat = prob.pattern
        self._eq = np.flatnonzero(pat.kinds == EQ)
        self._ineq = np.flatnonzero(pat.kinds != EQ)
        pos = np.full(prob.n_rows, -1, dtype=np.int64)
        pos[self._eq] = np.arange(self._eq.size)
        pos[self._ineq] = np.arange(self._ineq.size)
        is_eq = np.isin(pat.rows, self._eq)
        self._src_eq = np.flatnonzero(is_eq)
        self._src_in = np.flatnonzero(~is_eq)
        self._csc_eq = CscPattern(pos[pat.rows[self._src_eq]], pat.cols[self._src_eq],
                                  (self._eq.size, prob.n))
        self._csc_in = CscPattern(pos[pat.rows[self._src_in]], pat.cols[self._src_in],
                                  (self._ineq.size, prob.n))
        self._pattern, self._prob = pat, prob
        s = piqp.SparseSolver()
        s.settings.verbose = False
        # the settings' eps for every criterion, the duality gap's too (as Clarabel's
        # tol_gap_abs/rel): PIQP's own gap tolerances (1e-8 absolute, 1e-9 relative) were
        # the binding test of 32 of the 392 synchronized closed-loop subproblems that hit
        # the iteration limit with residuals below 1e-10 and a gap ~1e-8 at |J| ~ 25
        for key, value in piqp_options(settings).items():
            setattr(s.settings, key, value)
        A, G = self._matrices(prob)
        P = diagonal(prob.p)
        s.setup(P, prob.q, A, prob.hi[self._eq], G, prob.lo[self._ineq],
                prob.hi[self._ineq])
        self._solver = s
        # an update refills these matrices' values in place (PIQP copies what it is given):
        # building three CSC matrices per update cost about 0.1 ms of a 7 ms control step
        self._P, self._A, self._G = P, A, G
        self._take_eq = self._src_eq[self._csc_eq.perm]
        self._take_in = self._src_in[self._csc_in.perm]

    def update(self, prob: ConicProblem) -> None:
        if prob.pattern is not self._pattern:
            raise ValueError("piqp: update with another structure (setup again)")
        self._P.data[:] = prob.p
        self._A.data[:] = prob.A_vals[self._take_eq]
        self._G.data[:] = prob.A_vals[self._take_in]
        self._solver.update(P=self._P, c=prob.q, A=self._A, b=prob.hi[self._eq], G=self._G,
                            h_l=prob.lo[self._ineq], h_u=prob.hi[self._ineq])
        self._prob = prob

    def warm_start(self, z: FloatArray | None, y: FloatArray | None) -> None:
        pass  # an interior-point method starts from its own point

    def solve(self) -> BackendResult:
        import piqp

        prob = self._prob
        assert prob is not None
        t0 = time.perf_counter()
        status = self._solver.solve()
        elapsed = time.perf_counter() - t0
        res = self._solver.result
        mapped = {piqp.PIQP_SOLVED: SolveStatus.OPTIMAL,
                  piqp.PIQP_PRIMAL_INFEASIBLE: SolveStatus.INFEASIBLE,
                  piqp.PIQP_MAX_ITER_REACHED: SolveStatus.MAX_ITERATIONS}.get(
                      status, SolveStatus.FAILED)
        y = np.zeros(prob.n_rows)
        y[self._eq] = np.asarray(res.y)
        y[self._ineq] = np.asarray(res.z_u) - np.asarray(res.z_l)
        return BackendResult(mapped, np.asarray(res.x, dtype=float).copy(), y,
                             int(res.info.iter), elapsed, str(status).split(".")[-1])

    def emitted(self) -> set[str]:
        assert self._prob is not None
        return tags_of(self._prob, cones=False)
