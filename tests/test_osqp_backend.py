"""The OSQP backend's active-set KKT polish and row scaling, against independent solves."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import cvxpy as cp
import numpy as np
import osqp
import pytest
import scipy.sparse as sp
from hypothesis import given, settings
from hypothesis import strategies as st

from mpc_docking.opt.backends.osqp import ROW_SCALE, OsqpBackend, active_set_kkt
from mpc_docking.opt.direct import DirectSubproblem
from mpc_docking.opt.problem import Scaling, SubproblemData, SubproblemSpec, data_from_record
from mpc_docking.opt.solvers import SolverSettings, default_settings
from mpc_docking.studies.solver_study import violation

TOL = 1e-9


def _qp(seed: int, n: int, m_eq: int, m_in: int) -> tuple[sp.csc_matrix, np.ndarray,
                                                          sp.csc_matrix, np.ndarray, np.ndarray]:
    """A feasible convex QP: diagonal P with zeros (as the subproblems' slack and velocity
    columns), equality rows and two-sided inequality rows about a known feasible point, and a
    box on every variable so that the problem is bounded."""
    rng = np.random.default_rng(seed)
    p = rng.uniform(1e-3, 1.0, n) * (rng.uniform(size=n) < 0.7)
    q = rng.normal(size=n)
    x0 = rng.normal(size=n)
    E = rng.normal(size=(m_eq, n))
    G = rng.normal(size=(m_in, n))
    g0 = G @ x0
    lo_g = g0 - rng.uniform(0.0, 1.0, m_in)
    hi_g = g0 + np.where(rng.uniform(size=m_in) < 0.5, rng.uniform(0.0, 1.0, m_in), np.inf)
    A = sp.csc_matrix(np.vstack([E, G, np.eye(n)]))
    lo = np.r_[E @ x0, lo_g, x0 - 2.0]
    hi = np.r_[E @ x0, hi_g, x0 + 2.0]
    return sp.diags(p).tocsc(), q, A, lo, hi


def _reference(P: sp.csc_matrix, q: np.ndarray, A: sp.csc_matrix, lo: np.ndarray,
               hi: np.ndarray) -> float:
    x = cp.Variable(q.size)
    lo_ok, hi_ok = np.isfinite(lo), np.isfinite(hi)
    Ad = A.toarray()
    prob = cp.Problem(cp.Minimize(0.5 * cp.sum(cp.multiply(P.diagonal(), cp.square(x)))
                                  + q @ x),
                      [Ad[lo_ok] @ x >= lo[lo_ok], Ad[hi_ok] @ x <= hi[hi_ok]])
    prob.solve(solver=cp.CLARABEL, tol_gap_abs=1e-11, tol_gap_rel=1e-11, tol_feas=1e-11)
    return float(prob.value)


def _admm(P: sp.csc_matrix, q: np.ndarray, A: sp.csc_matrix, lo: np.ndarray, hi: np.ndarray,
          eps: float) -> tuple[np.ndarray, np.ndarray]:
    s = osqp.OSQP()
    s.setup(P, q, A, lo, hi, eps_abs=eps, eps_rel=eps, polishing=False, max_iter=100_000,
            verbose=False)
    r = s.solve(raise_error=False)
    return np.asarray(r.x), np.asarray(r.y)


def _check_kkt_point(P: sp.csc_matrix, q: np.ndarray, A: sp.csc_matrix, lo: np.ndarray,
                     hi: np.ndarray, x: np.ndarray) -> None:
    """The point is feasible and optimal: rows to TOL of max(1, |bound|), objective to
    1e-8 of max(1, |J|) of Clarabel's at 1e-11."""
    r = A @ x
    scale = np.maximum(1.0, np.abs(np.where(np.isfinite(lo), lo, 0.0)))
    scale = np.maximum(scale, np.abs(np.where(np.isfinite(hi), hi, 0.0)))
    assert np.all(r >= lo - 2 * TOL * scale) and np.all(r <= hi + 2 * TOL * scale)
    J = 0.5 * float(x @ (P @ x)) + float(q @ x)
    J_ref = _reference(P, q, A, lo, hi)
    assert abs(J - J_ref) <= 1e-8 * max(1.0, abs(J_ref))


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), n=st.integers(3, 25), m_eq=st.integers(0, 2),
       m_in=st.integers(1, 30))
def test_the_active_set_kkt_point_is_the_optimum_whenever_one_is_returned(
        seed: int, n: int, m_eq: int, m_in: int) -> None:
    P, q, A, lo, hi = _qp(seed, n, min(m_eq, n - 1), m_in)
    x, y = _admm(P, q, A, lo, hi, 1e-4)
    point = active_set_kkt(P, q, A, lo, hi, x, y, TOL, 3)
    if point is not None:
        _check_kkt_point(P, q, A, lo, hi, point[0])


@pytest.mark.parametrize("seed", range(6))
def test_the_active_set_kkt_solve_finishes_an_accurate_admm_point(seed: int) -> None:
    """From ADMM at 1e-7 (the active set identified) the KKT solve ends at the optimum."""
    P, q, A, lo, hi = _qp(seed, 12, 2, 16)
    x, y = _admm(P, q, A, lo, hi, 1e-7)
    point = active_set_kkt(P, q, A, lo, hi, x, y, TOL, 3)
    assert point is not None
    _check_kkt_point(P, q, A, lo, hi, point[0])


def test_a_wrong_active_set_is_not_returned_unverified() -> None:
    """From the origin with zero multipliers (every inequality row inactive) and no
    corrections: None, or (when the unconstrained step happens to be feasible) the optimum;
    an active set already tried is not solved again."""
    P, q, A, lo, hi = _qp(3, 12, 0, 16)
    n = q.size
    P = P + sp.eye(n, format="csc")
    tried: set[bytes] = set()
    args = (P, q, A, lo, hi, np.zeros(n), np.zeros(A.shape[0]), TOL, 0, tried)
    first = active_set_kkt(*args)
    if first is not None:
        _check_kkt_point(P, q, A, lo, hi, first[0])
    assert len(tried) == 1
    assert active_set_kkt(*args) is None


DATA = Path(__file__).resolve().parent / "data"


def _recorded(index: int) -> tuple[SubproblemSpec, SubproblemData]:
    z = np.load(DATA / "tumbling_mpc_subproblems.npz")
    spec = SubproblemSpec(**{k[5:]: (z[k].item() if z[k].dtype.kind != "U" else str(z[k]))
                             for k in z.files if k.startswith("spec_")})
    key = sorted({k.split("/")[0] for k in z.files if "/" in k})[index]
    return spec, data_from_record({f.split("/")[1]: z[f] for f in z.files
                                   if f.startswith(key + "/")})


@pytest.mark.parametrize("row_scale", [{}, ROW_SCALE, {"keepout": 10.0, "terminal": 10.0}])
@pytest.mark.parametrize("kkt_steps", [None, 3])
@pytest.mark.parametrize("index", [0, 3])
def test_row_scaling_and_the_kkt_polish_do_not_change_the_solution(
        row_scale: dict[str, float], kkt_steps: int | None, index: int) -> None:
    """A row scaling only rescales rows and multipliers: the same solution as Clarabel's."""
    spec, d = _recorded(index)
    scaling = Scaling()
    ref = DirectSubproblem(spec, scaling, backend="clarabel")
    ref.update(d)
    J = ref.solve(SolverSettings(name="clarabel", eps=1e-10, max_iter=500)).cost_total
    backend = OsqpBackend()
    backend.row_scale, backend.kkt_steps = row_scale, kkt_steps
    sub = DirectSubproblem(spec, scaling, backend=backend)
    sub.update(d)
    sol = sub.solve(replace(default_settings("osqp"), eps=1e-7, max_iter=50_000))
    assert sub.last_problem is not None and sub.last_result is not None
    assert abs(sol.cost_total - J) <= 1e-5 * max(1.0, abs(J))
    assert violation(sub.last_problem, sub.last_result.z) <= 1e-5
