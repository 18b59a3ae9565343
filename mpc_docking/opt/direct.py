"""The docking subproblem assembled straight into sparse solver data (no cvxpy per solve).

:class:`DirectSubproblem` is a :class:`~mpc_docking.opt.subproblem.ConvexSubproblem` whose
solves of the 6-DOF docking subproblem (the receding-horizon controller's and the planner's
spec: attitude, rotated thrust box, keep-out, quadratic thrust cost, docking or
synchronized terminal conditions, optionally the approach corridor, no virtual control) do
not go through cvxpy: :class:`DirectQp` writes the *same* problem as
:class:`~mpc_docking.opt.subproblem.ConvexSubproblem` (same variables in the same scaled
units, same constraints, same objective, so the same optimum; the tests compare the two)
directly into CSC matrices with a sparsity pattern fixed by the spec, and the solver's
workspace is kept between solves and only updated with the new numbers.  Any other spec,
and any solver setting the direct path does not handle, is solved by the compiled cvxpy
problem as before.

Why (measured on the tumbling-target closed loop, N = 30, per solve): through cvxpy the
parameter assignment (value validation of ~50 Parameters) took ~4 ms, canonicalization
and the inverse of the reduction chain ~5 ms, and the auxiliary variables of the
``sum_squares(multiply(w, dz))`` terms doubled the KKT system (1136 variables, 1563 rows),
so that the whole solve took ~17 ms against ~6 ms for Clarabel on the direct data.

Formulation (internal units of the subproblem's :class:`~mpc_docking.opt.subproblem.Scaling`,
deviations ``dz = z - z_ref`` from the reference as in the cvxpy problem):

* variables ``dx`` (N+1, 6), ``dv`` (N, 3), ``dxa`` (N+1, 7), ``dm`` (N, 3), keep-out slacks
  ``s_nodes`` (N+1), ``s_mid`` (N), the terminal slack split into its positive and
  negative parts ``e = e+ - e-`` (6, and 6 more synchronized; ``||e||_1 = sum(e+ + e-)`` at
  the optimum, where at most one part is nonzero), corridor slacks ``s_cor`` (N);
* the objective is a diagonal quadratic plus a linear term (trust region, thrust and
  torque costs, exact penalties), its constant reported in ``cost_total``;
* constraints ``l <= A z <= u`` (OSQP's form); for Clarabel the equality rows are a zero
  cone, the one- and two-sided inequalities nonnegative-cone rows, and the corridor the
  second-order cones of the cvxpy problem (OSQP: its polyhedral inner approximation, as
  in :mod:`mpc_docking.opt.subproblem`).

OSQP (ADMM) gets the slacks in units of ``1 / penalty`` as in the cvxpy OSQP formulation,
the staged tolerances with the polished-KKT test of
:func:`~mpc_docking.opt.subproblem._solve_osqp`, and a warm start (see :meth:`DirectQp.
solve_osqp`).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray

from mpc_docking.opt.scp import Trajectory
from mpc_docking.opt.solvers import SolverSettings
from mpc_docking.opt.subproblem import (
    OSQP_STAGES,
    ConvexSubproblem,
    Scaling,
    SubproblemData,
    SubproblemError,
    SubproblemSolution,
    SubproblemSpec,
    corridor_planes,
    staged_osqp_solve,
)

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
EQ, LO, HI, RANGE = 0, 1, 2, 3
"""Row kinds: equality, lower bound only, upper bound only, both bounds."""


def direct_supported(spec: SubproblemSpec) -> bool:
    """Whether :class:`DirectQp` handles ``spec`` (else the cvxpy problem is solved)."""
    return (spec.attitude and spec.thrust_box == "rotated" and spec.keepout
            and spec.thrust_cost == "quadratic" and not spec.virtual_control
            and spec.terminal in ("docking", "synchronized"))


@dataclass(frozen=True)
class _Layout:
    """Offsets of the variable blocks in ``z``."""

    N: int
    sync: bool
    corridor: bool

    @property
    def x(self) -> int:
        return 0

    @property
    def v(self) -> int:
        return 6 * (self.N + 1)

    @property
    def a(self) -> int:
        return self.v + 3 * self.N

    @property
    def m(self) -> int:
        return self.a + 7 * (self.N + 1)

    @property
    def sn(self) -> int:
        """First slack variable (keep-out at the nodes); every variable from here is >= 0."""
        return self.m + 3 * self.N

    @property
    def sm(self) -> int:
        return self.sn + self.N + 1

    @property
    def ep(self) -> int:
        return self.sm + self.N

    @property
    def en(self) -> int:
        return self.ep + 6

    @property
    def e2p(self) -> int:
        return self.en + 6

    @property
    def e2n(self) -> int:
        return self.e2p + 6

    @property
    def sc(self) -> int:
        return self.e2p + (12 if self.sync else 0)

    @property
    def n(self) -> int:
        return self.sc + (self.N if self.corridor else 0)


def _grid(rows: IntArray, cols: IntArray) -> tuple[IntArray, IntArray]:
    """All pairs (rows[..., i], cols[..., j]) of matching leading index, flattened."""
    r, c = np.broadcast_arrays(rows[..., :, None], cols[..., None, :])
    return r.ravel(), c.ravel()


Pattern = tuple[list[int], tuple[IntArray, IntArray, IntArray]]
"""A frozen :class:`_Triplets` pattern: entries per ``add``, (rows, cols, row kinds)."""


class _Triplets:
    """Sparse rows collected block by block: (row, col, value) plus row bounds / kinds.

    With ``cached`` (the :meth:`freeze` of an assembly of the same spec) only the values
    are collected: the entries come in the same order every time."""

    def __init__(self, cached: Pattern | None = None) -> None:
        self.r: list[IntArray] = []
        self.c: list[IntArray] = []
        self.v: list[FloatArray] = []
        self.lo: list[FloatArray] = []
        self.hi: list[FloatArray] = []
        self.kinds: list[IntArray] = []
        self.rows = 0
        self.cached = cached
        self.bound_rows = -1
        """First row of the final block of simple bounds ``z_i >= 0`` (-1: none)."""

    def block(self, n_rows: int, lo: FloatArray | float, hi: FloatArray | float) -> int:
        """Start a block of ``n_rows`` rows with bounds; returns its first row.

        The row kind (:data:`EQ`, :data:`LO`, :data:`HI` or :data:`RANGE`) follows from
        which bounds are finite (``lo is hi``: an equality), fixed by the spec."""
        start = self.rows
        self.rows += n_rows
        lo_a = np.broadcast_to(np.asarray(lo, dtype=float), (n_rows,))
        hi_a = lo_a if hi is lo else np.broadcast_to(np.asarray(hi, dtype=float), (n_rows,))
        if hi is lo:
            kind = EQ
        elif np.isscalar(hi) and not np.isfinite(hi):
            kind = LO
        elif np.isscalar(lo) and not np.isfinite(lo):
            kind = HI
        else:
            kind = RANGE
        self.lo.append(lo_a)
        self.hi.append(hi_a)
        self.kinds.append(np.full(n_rows, kind))
        return start

    def add(self, rows: IntArray, cols: IntArray, vals: FloatArray | float) -> None:
        """Entries at ``(rows[i], cols[i])`` (a scalar value: the same for all)."""
        if self.cached is not None:  # the pattern is known: values only
            size = self.cached[0][len(self.v)]
            self.v.append(np.broadcast_to(np.asarray(vals, dtype=float), (size,)).ravel())
            return
        rows, cols = np.asarray(rows).ravel(), np.asarray(cols).ravel()
        self.r.append(rows)
        self.c.append(cols)
        self.v.append(np.broadcast_to(np.asarray(vals, dtype=float), rows.shape).ravel())

    def add_grid(self, rows: IntArray, cols: IntArray, vals: FloatArray) -> None:
        """Entries at all pairs ``(rows[..., i], cols[..., j])`` (:func:`_grid`), values in
        row-major order."""
        if self.cached is not None:
            self.v.append(np.asarray(vals, dtype=float).ravel())
            return
        self.add(*_grid(rows, cols), vals)

    def structure(self) -> tuple[IntArray, IntArray, IntArray]:
        """Rows and columns of the entries, kind of every row."""
        if self.cached is not None:
            return self.cached[1]
        return np.concatenate(self.r), np.concatenate(self.c), np.concatenate(self.kinds)

    def freeze(self) -> tuple[list[int], tuple[IntArray, IntArray, IntArray]]:
        """The pattern, for later values-only assemblies of the same spec."""
        return [v.size for v in self.v], self.structure()

    def values(self) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Entry values, lower and upper row bounds."""
        return np.concatenate(self.v), np.concatenate(self.lo), np.concatenate(self.hi)


class _Pattern:
    """A fixed CSC pattern for triplets given in a fixed order: ``data = vals[perm]``."""

    def __init__(self, rows: IntArray, cols: IntArray, shape: tuple[int, int]) -> None:
        nnz = rows.size
        M = sp.coo_matrix((np.arange(1, nnz + 1, dtype=float), (rows, cols)), shape=shape)
        csc = M.tocsc()
        if csc.nnz != nnz:
            raise ValueError("duplicate entries in a direct QP pattern")
        csc.sort_indices()
        self.perm = (csc.data - 1.0).astype(np.int64)
        self.indices = csc.indices.astype(np.int32)
        self.indptr = csc.indptr.astype(np.int32)
        self.shape = shape

    def matrix(self, vals: FloatArray) -> sp.csc_matrix:
        return sp.csc_matrix((vals[self.perm], self.indices.copy(), self.indptr.copy()),
                             shape=self.shape)


@dataclass
class QpData:
    """One subproblem as ``min 0.5 z' diag(p) z + q' z + const  s.t.  l <= A z <= u``."""

    p: FloatArray
    q: FloatArray
    const: float
    A_vals: FloatArray
    lo: FloatArray
    hi: FloatArray
    soc: tuple[FloatArray, FloatArray] | None
    """Clarabel's corridor cones: values of ``-A`` rows and ``b`` (N cones of 4 rows)."""
    ref: tuple[FloatArray, FloatArray, FloatArray, FloatArray]
    """The reference in internal units: ``x, v, xa, m``."""
    w_thrust: FloatArray
    w_torque: FloatArray


class DirectQp:
    """The docking subproblem of one spec as sparse data with a fixed pattern (module doc)."""

    def __init__(self, spec: SubproblemSpec, scaling: Scaling) -> None:
        if not direct_supported(spec):
            raise ValueError(f"the direct QP does not handle {spec}")
        self.spec, self.S = spec, scaling
        self.L = _Layout(spec.n_intervals, spec.terminal == "synchronized", spec.corridor)
        self._frozen: dict[bool, Pattern] = {}
        self._clarabel_layout_cache: _ClarabelLayout | None = None
        self._osqp_pattern: _Pattern | None = None
        self._osqp_cols: IntArray = np.zeros(0, dtype=np.int64)
        self._osqp_bounds: NDArray[np.bool_] = np.zeros(0, dtype=bool)
        self._clarabel: Any = None
        self._clarabel_key: SolverSettings | None = None
        self._osqp: Any = None
        self._osqp_key: SolverSettings | None = None
        self.osqp_stages: tuple[float, ...] = (1e-2, *OSQP_STAGES)
        """OSQP's staged tolerances (:func:`~mpc_docking.opt.subproblem._solve_osqp`), here
        from 1e-2: with the warm start the polished point is often a KKT point after a few
        dozen iterations."""
        self.primal_guess: Trajectory | None = None
        """A primal warm start for the next OSQP solve (physical units), used once."""
        self.warm: tuple[FloatArray, FloatArray] | None = None
        """OSQP's last primal-dual solution (its own variable units), for the warm start."""

    # ------------------------------------------------------------------------------
    def assemble(self, d: SubproblemData, polyhedral: bool) -> tuple[QpData, _Triplets]:
        """The problem data of ``d`` (corridor polyhedral for OSQP, as SOC for Clarabel)."""
        spec, S, L = self.spec, self.S, self.L
        N = spec.n_intervals
        St, Sa = S.translation, S.attitude
        fs, ts = S.force_N, S.torque_Nm
        sp_, sv, sw = S.position_m, S.velocity_mps, S.rate_radps
        assert d.R_start is not None and d.R_end is not None
        assert d.normal_nodes is not None and d.normal_mid is not None
        assert d.xa0 is not None and d.Aa is not None and d.Ba is not None
        assert d.ca is not None and d.w_torque is not None
        assert d.ref_xa is not None and d.ref_m is not None
        assert d.Fp is not None and d.cp is not None and d.Gq is not None
        assert d.Gw is not None and d.cv is not None
        rx, rv = d.ref_x / St, d.ref_v / fs
        rxa, rm = d.ref_xa / Sa, d.ref_m / ts
        k6 = np.arange(N)
        ix = L.x + 6 * np.arange(N + 1)[:, None] + np.arange(6)  # (N+1, 6)
        iv = L.v + 3 * k6[:, None] + np.arange(3)  # (N, 3)
        ia = L.a + 7 * np.arange(N + 1)[:, None] + np.arange(7)  # (N+1, 7)
        im = L.m + 3 * k6[:, None] + np.arange(3)  # (N, 3)
        T = _Triplets(self._frozen.get(polyhedral))

        # translation: x0 and x[k+1] = Ad x[k] + Bd v[k] + c  ->  Ad x + Bd v - x+ = -c
        Ad = d.Ad * St[None, None, :] / St[None, :, None]
        Bd = d.Bd * fs / St[None, :, None]
        x0 = d.x0 / St - rx[0]
        r0 = T.block(6, x0, x0)
        T.add(r0 + np.arange(6), ix[0], 1.0)
        c_dyn = (np.einsum("kij,kj->ki", Ad, rx[:-1]) + np.einsum("kij,kj->ki", Bd, rv)
                 - rx[1:])
        rhs = -c_dyn.ravel()
        r0 = T.block(6 * N, rhs, rhs)
        rows = r0 + 6 * k6[:, None] + np.arange(6)  # (N, 6)
        T.add_grid(rows, ix[:-1], Ad.ravel())
        T.add_grid(rows, iv, Bd.ravel())
        T.add(rows, ix[1:], -1.0)

        # attitude: xa0 and xa[k+1] = Aa xa[k] + Ba m[k] + c_att
        Aa = d.Aa * Sa[None, None, :] / Sa[None, :, None]
        Ba = d.Ba * ts / Sa[None, :, None]
        a0 = d.xa0 / Sa - rxa[0]
        r0 = T.block(7, a0, a0)
        T.add(r0 + np.arange(7), ia[0], 1.0)
        c_att = (np.einsum("kij,kj->ki", Aa, rxa[:-1]) + np.einsum("kij,kj->ki", Ba, rm)
                 + d.ca / Sa - rxa[1:])
        rhs = -c_att.ravel()
        r0 = T.block(7 * N, rhs, rhs)
        rows = r0 + 7 * k6[:, None] + np.arange(7)
        T.add_grid(rows, ia[:-1], Aa.ravel())
        T.add_grid(rows, im, Ba.ravel())
        T.add(rows, ia[1:], -1.0)

        # terminal docking conditions up to the slack e = e+ - e-
        Fp, Gq, Gw = d.Fp / sp_, d.Gq / sv, d.Gw * sw / sv
        cp_ = rx[-1, :3] + Fp @ rxa[-1, 3:] + d.cp / sp_
        cv_ = rx[-1, 3:] + Gq @ rxa[-1, 3:] + Gw @ rxa[-1, :3] + d.cv / sv
        e6 = np.arange(6)
        rhs = -np.r_[cp_, cv_]
        r0 = T.block(6, rhs, rhs)
        rows = r0 + e6
        T.add(rows, ix[N], 1.0)
        T.add_grid(rows[:3, None], ia[N, None, 3:], Fp.ravel())
        T.add_grid(rows[3:, None], ia[N, None, 3:], Gq.ravel())
        T.add_grid(rows[3:, None], ia[N, None, :3], Gw.ravel())
        T.add(rows, L.ep + e6, -1.0)
        T.add(rows, L.en + e6, 1.0)
        if L.sync:
            assert d.Fa is not None and d.c_axis is not None and d.Hq is not None
            assert d.Hw is not None and d.c_rate is not None
            Hq, Hw = d.Hq / sw, d.Hw
            c_axis = d.Fa @ rxa[-1, 3:] + d.c_axis
            c_rate = Hq @ rxa[-1, 3:] + Hw @ rxa[-1, :3] + d.c_rate / sw
            rhs = -np.r_[c_axis, c_rate]
            r0 = T.block(6, rhs, rhs)
            rows = r0 + e6
            T.add_grid(rows[:3, None], ia[N, None, 3:], d.Fa.ravel())
            T.add_grid(rows[3:, None], ia[N, None, 3:], Hq.ravel())
            T.add_grid(rows[3:, None], ia[N, None, :3], Hw.ravel())
            T.add(rows, L.e2p + e6, -1.0)
            T.add(rows, L.e2n + e6, 1.0)

        # thrust box at both ends of each interval: R^T v linearized in v and q
        vb = d.max_thrust_N / fs
        for R, Jq, iq in ((d.R_start, d.Jq_start, ia[:-1, 3:]), (d.R_end, d.Jq_end, ia[1:, 3:])):
            RT = np.swapaxes(R, 1, 2)
            b = np.einsum("kij,kj->ki", RT, rv).ravel()
            r0 = T.block(3 * N, -vb - b, vb - b)
            rows = r0 + 3 * k6[:, None] + np.arange(3)
            T.add_grid(rows, iv, RT.ravel())
            if spec.thrust_box_attitude:
                T.add_grid(rows, iq, (np.zeros((N, 3, 4)) if Jq is None else Jq / fs).ravel())
        # torque box
        mb = d.max_torque_Nm / ts
        r0 = T.block(3 * N, (-mb - rm).ravel(), (mb - rm).ravel())
        T.add(r0 + np.arange(3 * N), im.ravel(), 1.0)

        # keep-out half-spaces at the nodes and the interval midpoints
        r_k = d.keepout_m / sp_
        n_nodes = d.normal_nodes * St[:3] / sp_
        k_nodes = np.sum(n_nodes * rx[:, :3], axis=1)
        r0 = T.block(N + 1, r_k - k_nodes, np.inf)
        rows = r0 + np.arange(N + 1)
        T.add_grid(rows[:, None], ix[:, :3], n_nodes.ravel())
        T.add(rows, L.sn + np.arange(N + 1), 1.0)
        gx = np.einsum("ki,kij->kj", d.normal_mid, d.Ad_half[:, :3, :]) * St / sp_
        gv = np.einsum("ki,kij->kj", d.normal_mid, d.Bd_half[:, :3, :]) * fs / sp_
        k_mid = np.sum(gx * rx[:-1], axis=1) + np.sum(gv * rv, axis=1)
        r0 = T.block(N, r_k - k_mid, np.inf)
        rows = r0 + k6
        T.add_grid(rows[:, None], ix[:-1], gx.ravel())
        T.add_grid(rows[:, None], iv, gv.ravel())
        T.add(rows, L.sm + k6, 1.0)

        soc = None
        if L.corridor:
            assert d.corridor_axis is not None and d.corridor_active is not None
            u = d.corridor_axis[1:] / np.linalg.norm(d.corridor_axis[1:], axis=1, keepdims=True)
            act = np.asarray(d.corridor_active[1:], dtype=float)
            ref = rx[1:, :3]
            tan = float(d.corridor_tan)
            D = ix[1:, :3]
            isc = L.sc + k6
            if polyhedral:
                for h in corridor_planes(u, act, tan):
                    r0 = T.block(N, -np.inf, -np.sum(h * ref, axis=1))
                    rows = r0 + k6
                    T.add_grid(rows[:, None], D, h.ravel())
                    T.add(rows, isc, -1.0)
            else:
                P = act[:, None, None] * (np.eye(3)[None] - u[:, :, None] * u[:, None, :])
                c_cor = np.einsum("kij,kj->ki", P, ref)
                g = (act * tan)[:, None] * u
                k_cor = np.sum(g * ref, axis=1) + (1.0 - act)
                # s = b - A z in the cone: [k + g.D + s_cor; P D + c]
                negA = np.concatenate([g, np.ones((N, 1)), P.reshape(N, 9)], axis=1)
                soc = (negA.ravel(), np.concatenate([k_cor[:, None], c_cor], axis=1).ravel())

        # every slack >= 0
        n_slack = L.n - L.sn
        r0 = T.block(n_slack, 0.0, np.inf)
        T.add(r0 + np.arange(n_slack), L.sn + np.arange(n_slack), 1.0)
        T.bound_rows = r0

        # objective: diagonal quadratic (0.5 z' diag(p) z) and linear term
        w = float(d.w_trust)
        w2 = np.asarray(d.w_thrust, dtype=float) * fs**2
        wm2 = np.asarray(d.w_torque, dtype=float) * ts**2
        p = np.zeros(L.n)
        q = np.zeros(L.n)
        p[ix[1:, :3].ravel()] = 2.0 * w
        p[iv.ravel()] = np.repeat(2.0 * (w2 + w), 3)
        q[iv.ravel()] = (2.0 * w2[:, None] * rv).ravel()
        p[ia[1:].ravel()] = 2.0 * w
        p[im.ravel()] = np.repeat(2.0 * (wm2 + w), 3)
        q[im.ravel()] = (2.0 * wm2[:, None] * rm).ravel()
        q[L.sn:] = d.penalty
        const = float(w2 @ np.sum(rv**2, axis=1) + wm2 @ np.sum(rm**2, axis=1))
        if polyhedral not in self._frozen:
            self._frozen[polyhedral] = T.freeze()
        vals, lo, hi = T.values()
        data = QpData(p=p, q=q, const=const, A_vals=vals, lo=lo, hi=hi, soc=soc,
                      ref=(rx, rv, rxa, rm), w_thrust=np.asarray(d.w_thrust, dtype=float),
                      w_torque=np.asarray(d.w_torque, dtype=float))
        return data, T

    # ------------------------------------------------------------------------------
    def solution(self, z: FloatArray, qp: QpData, status: str, elapsed: float,
                 iterations: int) -> SubproblemSolution:
        """The solution in physical units from ``z`` (internal units), as the cvxpy path."""
        L, S, N = self.L, self.S, self.spec.n_intervals
        rx, rv, rxa, rm = qp.ref
        dx = z[L.x:L.v].reshape(N + 1, 6)
        dv = z[L.v:L.a].reshape(N, 3)
        dxa = z[L.a:L.m].reshape(N + 1, 7)
        dm = z[L.m:L.sn].reshape(N, 3)
        x = (rx + dx) * S.translation
        v = (rv + dv) * S.force_N
        xa = (rxa + dxa) * S.attitude
        m = (rm + dm) * S.torque_Nm
        s_nodes, s_mid = z[L.sn:L.sm], z[L.sm:L.ep]
        e = z[L.ep:L.en] - z[L.en:L.en + 6]
        penalty_l1 = float(np.sum(np.abs(e)) + np.sum(s_nodes) + np.sum(s_mid))
        terminal = e * np.r_[[S.position_m] * 3, [S.velocity_mps] * 3]
        if L.sync:
            e2 = z[L.e2p:L.e2n] - z[L.e2n:L.e2n + 6]
            penalty_l1 += float(np.sum(np.abs(e2)))
            terminal = np.concatenate([terminal, e2[:3], e2[3:] * S.rate_radps])
        corridor = None
        if L.corridor:
            s_cor = z[L.sc:L.n]
            penalty_l1 += float(np.sum(s_cor))
            corridor = s_cor * S.position_m
        cost = float(qp.w_thrust @ np.sum(v**2, axis=1) + qp.w_torque @ np.sum(m**2, axis=1))
        cost_total = float(0.5 * z @ (qp.p * z) + qp.q @ z + qp.const)
        return SubproblemSolution(
            status=status, x=x, v=v, xa=xa, m=m, virtual_control=None,
            keepout_slack_m=np.concatenate([s_nodes, s_mid]) * S.position_m,
            terminal_slack=terminal, cost_total=cost_total, cost=cost,
            penalty_l1=penalty_l1, solve_time_s=elapsed, iterations=iterations,
            corridor_slack_m=corridor,
        )

    def _deviation(self, traj: Trajectory, qp: QpData) -> FloatArray:
        """``z - z_ref`` of a trajectory in internal units (states and controls only)."""
        S = self.S
        rx, rv, rxa, rm = qp.ref
        assert traj.xa is not None and traj.m is not None
        return np.concatenate([
            (traj.x / S.translation - rx).ravel(), (traj.v / S.force_N - rv).ravel(),
            (traj.xa / S.attitude - rxa).ravel(), (traj.m / S.torque_Nm - rm).ravel()])

    # ------------------------------------------------------------------------------
    def _clarabel_layout(self, T: _Triplets) -> _ClarabelLayout:
        """Clarabel's ``A z + s = b`` rows from the ``l <= A z <= u`` rows (cached)."""
        if self._clarabel_layout_cache is None:
            rows, cols, kinds = T.structure()
            eq = np.flatnonzero(kinds == EQ)
            lo = np.flatnonzero((kinds == LO) | (kinds == RANGE))
            hi = np.flatnonzero((kinds == HI) | (kinds == RANGE))
            # new row of each original row in each part (-1: not in that part)
            pos = np.full((3, T.rows), -1, dtype=np.int64)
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
            N, L = self.spec.n_intervals, self.L
            soc_r = soc_c = np.zeros(0, dtype=np.int64)
            if self.spec.corridor:
                k = np.arange(N)
                ix = L.x + 6 * (k + 1)[:, None] + np.arange(3)
                soc_c = np.concatenate([ix, (L.sc + k)[:, None], np.tile(ix, (1, 3))],
                                       axis=1).ravel()
                soc_r = n_lin + np.concatenate(
                    [np.repeat(4 * k[:, None], 4, axis=1),
                     4 * k[:, None] + 1 + np.repeat(np.arange(3), 3)], axis=1).ravel()
            n_rows = n_lin + (4 * N if self.spec.corridor else 0)
            all_r = np.concatenate([*new_r, soc_r])
            all_c = np.concatenate([*new_c, soc_c])
            self._clarabel_layout_cache = _ClarabelLayout(
                eq=eq, lo=lo, hi=hi, src=np.concatenate(src), sign=np.concatenate(sign),
                pattern=_Pattern(all_r, all_c, (n_rows, L.n)))
        return self._clarabel_layout_cache

    def solve_clarabel(self, d: SubproblemData, settings: SolverSettings) -> SubproblemSolution:
        """Solve with Clarabel (workspace kept, data updated in place: same pattern)."""
        import clarabel

        t0 = time.perf_counter()
        qp, T = self.assemble(d, polyhedral=False)
        lay = self._clarabel_layout(T)
        vals = qp.A_vals[lay.src] * lay.sign
        b_parts = [qp.hi[lay.eq], -qp.lo[lay.lo], qp.hi[lay.hi]]
        if qp.soc is not None:
            vals = np.concatenate([vals, -qp.soc[0]])
            b_parts.append(qp.soc[1])
        b = np.concatenate(b_parts)
        n = self.L.n
        solver = self._clarabel if self._clarabel_key == settings else None
        if solver is not None:
            # the nonzero values in the kept pattern's order (P: its diagonal)
            solver.update(P=qp.p, q=qp.q, A=vals[lay.pattern.perm], b=b)
        else:
            A = lay.pattern.matrix(vals)
            P = sp.csc_matrix((qp.p, np.arange(n, dtype=np.int32),
                               np.arange(n + 1, dtype=np.int32)), shape=(n, n))
            cones: list[Any] = [clarabel.ZeroConeT(lay.eq.size),
                                clarabel.NonnegativeConeT(lay.lo.size + lay.hi.size)]
            if self.spec.corridor:
                cones += [clarabel.SecondOrderConeT(4)] * self.spec.n_intervals
            opts = settings.cvxpy_options()
            opts.pop("ignore_dpp", None)
            cs = clarabel.DefaultSettings()
            cs.verbose = False
            cs.presolve_enable = False  # data updates need the full problem
            for name, value in opts.items():
                setattr(cs, name, value)
            solver = clarabel.DefaultSolver(P, qp.q, A, b, cones, cs)
            self._clarabel, self._clarabel_key = solver, settings
        res = solver.solve()
        status = str(res.status)
        elapsed = time.perf_counter() - t0
        if status == "Solved":
            out = "optimal"
        elif status == "AlmostSolved":
            out = "optimal_inaccurate"
        else:
            raise SubproblemError(f"clarabel returned status {status!r}")
        return self.solution(np.asarray(res.x, dtype=float), qp, out, elapsed,
                             int(res.iterations))

    # ------------------------------------------------------------------------------
    def solve_osqp(self, d: SubproblemData, settings: SolverSettings) -> SubproblemSolution:
        """Solve with OSQP: staged tolerances and the polished-KKT test of the cvxpy path.

        The slack variables are in units of ``1 / penalty`` (a column scaling, as in the
        cvxpy OSQP formulation).  The workspace is set up once and then updated with the
        new numbers (same pattern).  Warm start: the primal ``dz = 0`` (the reference; in
        the MPC the previous plan shifted onto the new grid and projected), the dual the
        previous solve's multipliers (:attr:`warm`).
        """
        import osqp

        t0 = time.perf_counter()
        qp, T = self.assemble(d, polyhedral=True)
        if self._osqp_pattern is None:
            rows, cols, _ = T.structure()
            self._osqp_pattern = _Pattern(rows, cols, (T.rows, self.L.n))
            self._osqp_cols = cols
            self._osqp_bounds = rows >= T.bound_rows
        pat = self._osqp_pattern
        L = self.L
        col = np.ones(L.n)
        col[L.sn:] = 1.0 / max(float(d.penalty), 1e-12)
        vals = qp.A_vals * col[self._osqp_cols]
        # the rows z_i >= 0 keep a unit coefficient: scaled with their column (1 / penalty)
        # they cost ADMM 10-50x the iterations (measured; OSQP's equilibration does not
        # recover it)
        vals[self._osqp_bounds] = 1.0
        Ax = vals[pat.perm]
        Pd = qp.p * col**2
        q = qp.q * col
        lo, hi = qp.lo, qp.hi
        opts = settings.cvxpy_options()
        opts.pop("ignore_dpp", None)
        if "polish" in opts:
            opts["polishing"] = opts.pop("polish")
        eps = float(settings.eps)
        max_iter = int(opts.pop("max_iter"))
        stages = [e for e in self.osqp_stages if e > eps] if opts.get("polishing") else []
        stages.append(eps)
        solver = self._osqp if self._osqp_key == settings else None
        if solver is None:
            P = sp.csc_matrix((Pd, np.arange(L.n, dtype=np.int32),
                               np.arange(L.n + 1, dtype=np.int32)), shape=(L.n, L.n))
            A = sp.csc_matrix((Ax, pat.indices, pat.indptr), shape=pat.shape)
            solver = osqp.OSQP()
            solver.setup(P, q, A, lo, hi, verbose=False, **{
                **opts, "eps_abs": stages[0], "eps_rel": stages[0], "max_iter": max_iter})
            self._osqp, self._osqp_key = solver, settings
            self.warm = None
        else:
            solver.update(q=q, l=lo, u=hi, Px=Pd, Ax=Ax)
            solver.update_settings(eps_abs=stages[0], eps_rel=stages[0], max_iter=max_iter)
        y0 = self.warm[1] if self.warm is not None else np.zeros(lo.size)
        x0 = np.zeros(L.n)
        if self.primal_guess is not None:
            x0[:L.sn] = self._deviation(self.primal_guess, qp)
            self.primal_guess = None
        solver.warm_start(x=x0, y=y0)
        results, used, out = staged_osqp_solve(solver, stages, settings, lo, hi, max_iter)
        x, y = np.asarray(results.x, dtype=float), np.asarray(results.y, dtype=float)
        if out not in ("optimal", "optimal_inaccurate"):
            self.warm = None
            raise SubproblemError(f"osqp returned status {out!r}")
        self.warm = (x.copy(), y.copy())
        elapsed = time.perf_counter() - t0
        return self.solution(x * col, qp, out, elapsed, used)


@dataclass(frozen=True)
class _ClarabelLayout:
    eq: IntArray
    lo: IntArray
    hi: IntArray
    src: IntArray
    """Entry of the ``l <= A z <= u`` triplets each Clarabel entry comes from."""
    sign: FloatArray
    pattern: _Pattern


class DirectSubproblem(ConvexSubproblem):
    """:class:`ConvexSubproblem` with the direct (cvxpy-free) solve where supported.

    :meth:`update` only stores (and records) the data (as in the base class); the cvxpy
    parameters are assigned when a solve actually needs the cvxpy problem (an unsupported
    spec or setting).
    """

    def __init__(self, spec: SubproblemSpec, scaling: Scaling | None = None) -> None:
        super().__init__(spec, scaling)
        self.direct: DirectQp | None = (DirectQp(spec, self.scaling)
                                        if direct_supported(spec) else None)

    def set_primal_guess(self, traj: Trajectory | None) -> None:
        """A primal warm start (physical units) for the next OSQP solve only."""
        if self.direct is not None:
            self.direct.primal_guess = traj

    def _solve_direct(self, settings: SolverSettings) -> SubproblemSolution | None:
        if self.direct is None or self._data is None:
            return None
        if not settings.ignore_dpp:
            if settings.name == "clarabel":
                return self.direct.solve_clarabel(self._data, settings)
            if settings.name == "osqp":
                return self.direct.solve_osqp(self._data, settings)
        return None  # the cvxpy path (parameters assigned lazily by ConvexSubproblem.solve)
