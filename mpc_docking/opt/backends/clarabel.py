"""Clarabel (interior point: zero, nonnegative and second-order cones) on the direct data.

Clarabel's form is ``A z + s = b, s in K``: the equality rows go to a zero cone, the lower
and upper bounds of the inequality rows (``-a.z <= -lo``, ``a.z <= hi``) to one nonnegative
cone, and the second-order cones ``G z + h in SOC`` to ``A = -G, b = h``.  The workspace is
built once per structure and settings and then updated in place (same pattern; presolve
off, so that the data keep their rows).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.sparse as sp

from mpc_docking.opt.backends.base import BackendResult, tags_of
from mpc_docking.opt.blocks import ConicProblem
from mpc_docking.opt.blocks.base import EQ, HI, LO, RANGE, IntArray, Pattern
from mpc_docking.opt.problem import ConeKind, FloatArray, SolveStatus
from mpc_docking.opt.solvers import SolverSettings

STATUS = {"Solved": SolveStatus.OPTIMAL, "AlmostSolved": SolveStatus.OPTIMAL_INACCURATE,
          "PrimalInfeasible": SolveStatus.INFEASIBLE,
          "AlmostPrimalInfeasible": SolveStatus.INFEASIBLE,
          "MaxIterations": SolveStatus.MAX_ITERATIONS, "MaxTime": SolveStatus.MAX_ITERATIONS}
"""Clarabel's status names -> :class:`SolveStatus` (anything else: failed)."""


class CscPattern:
    """A fixed CSC pattern for triplets given in a fixed order: ``data = vals[perm]``."""

    def __init__(self, rows: IntArray, cols: IntArray, shape: tuple[int, int]) -> None:
        nnz = rows.size
        M = sp.coo_matrix((np.arange(1, nnz + 1, dtype=float), (rows, cols)), shape=shape)
        csc = M.tocsc()
        if csc.nnz != nnz:
            raise ValueError("duplicate entries in a subproblem pattern")
        csc.sort_indices()
        self.perm = (csc.data - 1.0).astype(np.int64)
        self.indices = csc.indices.astype(np.int32)
        self.indptr = csc.indptr.astype(np.int32)
        self.shape = shape

    def matrix(self, vals: FloatArray) -> sp.csc_matrix:
        return sp.csc_matrix((vals[self.perm], self.indices.copy(), self.indptr.copy()),
                             shape=self.shape)


def diagonal(p: FloatArray) -> sp.csc_matrix:
    n = p.size
    return sp.csc_matrix((p, np.arange(n, dtype=np.int32), np.arange(n + 1, dtype=np.int32)),
                         shape=(n, n))


@dataclass(frozen=True)
class _Layout:
    eq: IntArray
    lo: IntArray
    hi: IntArray
    src: IntArray
    sign: FloatArray
    csc: CscPattern


def _layout(pat: Pattern, n: int, n_rows: int) -> _Layout:
    rows, cols, kinds = pat.rows, pat.cols, pat.kinds
    eq = np.flatnonzero(kinds == EQ)
    lo = np.flatnonzero((kinds == LO) | (kinds == RANGE))
    hi = np.flatnonzero((kinds == HI) | (kinds == RANGE))
    pos = np.full((3, n_rows), -1, dtype=np.int64)
    pos[0, eq] = np.arange(eq.size)
    pos[1, lo] = eq.size + np.arange(lo.size)
    pos[2, hi] = eq.size + lo.size + np.arange(hi.size)
    src, new_r, new_c, sign = [], [], [], []
    for part, s in ((0, 1.0), (1, -1.0), (2, 1.0)):
        keep = np.flatnonzero(pos[part, rows] >= 0)
        src.append(keep)
        new_r.append(pos[part, rows[keep]])
        new_c.append(cols[keep])
        sign.append(np.full(keep.size, s))
    n_lin = eq.size + lo.size + hi.size
    n_cone = int(sum(pat.cone_dims))
    all_r = np.concatenate([*new_r, n_lin + pat.cone_rows])
    all_c = np.concatenate([*new_c, pat.cone_cols])
    return _Layout(eq, lo, hi, np.concatenate(src), np.concatenate(sign),
                   CscPattern(all_r, all_c, (n_lin + n_cone, n)))


class ClarabelBackend:
    """Clarabel on the direct data (module docstring)."""

    name = "clarabel"
    cones = frozenset({ConeKind.ZERO, ConeKind.NONNEG, ConeKind.SOC})
    primal_warm_start = False

    def __init__(self) -> None:
        self._solver: Any = None
        self._lay: _Layout | None = None
        self._prob: ConicProblem | None = None
        self._pattern: Pattern | None = None

    def _data(self, prob: ConicProblem) -> tuple[FloatArray, FloatArray]:
        lay = self._lay
        assert lay is not None
        vals = np.concatenate([prob.A_vals[lay.src] * lay.sign, -prob.G_vals])
        b = np.concatenate([prob.hi[lay.eq], -prob.lo[lay.lo], prob.hi[lay.hi], prob.h])
        return vals, b

    def setup(self, prob: ConicProblem, settings: SolverSettings) -> None:
        import clarabel

        self._lay = _layout(prob.pattern, prob.n, prob.n_rows)
        self._pattern, self._prob = prob.pattern, prob
        vals, b = self._data(prob)
        lay = self._lay
        cones: list[Any] = [clarabel.ZeroConeT(lay.eq.size),
                            clarabel.NonnegativeConeT(lay.lo.size + lay.hi.size)]
        cones += [clarabel.SecondOrderConeT(dim) for dim in prob.pattern.cone_dims]
        opts = settings.cvxpy_options()
        opts.pop("ignore_dpp", None)
        cs = clarabel.DefaultSettings()
        cs.verbose = False
        cs.presolve_enable = False  # data updates need the full problem
        for name, value in opts.items():
            setattr(cs, name, value)
        self._solver = clarabel.DefaultSolver(diagonal(prob.p), prob.q, lay.csc.matrix(vals),
                                              b, cones, cs)

    def update(self, prob: ConicProblem) -> None:
        if prob.pattern is not self._pattern:
            raise ValueError("clarabel: update with another structure (setup again)")
        lay = self._lay
        assert lay is not None
        vals, b = self._data(prob)
        # as lists: the binding reads a list's floats faster than an array's elements
        # (measured on the N = 30 MPC subproblem, 5358 entries: 0.29 ms against 0.56 ms)
        self._solver.update(P=prob.p.tolist(), q=prob.q.tolist(),
                            A=vals[lay.csc.perm].tolist(), b=b.tolist())
        self._prob = prob

    def warm_start(self, z: FloatArray | None, y: FloatArray | None) -> None:
        pass  # an interior-point method starts from its own central point

    def solve(self) -> BackendResult:
        t0 = time.perf_counter()
        res = self._solver.solve()
        elapsed = time.perf_counter() - t0
        status = STATUS.get(str(res.status), SolveStatus.FAILED)
        return BackendResult(status, np.asarray(res.x, dtype=float),
                             np.asarray(res.z, dtype=float), int(res.iterations), elapsed,
                             str(res.status))

    def emitted(self) -> set[str]:
        assert self._prob is not None
        return tags_of(self._prob)
