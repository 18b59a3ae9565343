"""HPIPM (a Riccati-based interior point for optimal-control QPs) through CasADi's ``conic``.

HPIPM solves the stage-wise QP ``x_{k+1} = A_k x_k + B_k u_k + b_k`` with constraints
``lg_k <= C_k x_k + D_k u_k <= ug_k`` and bounds on ``x_k, u_k``; the KKT system is factored
by a Riccati recursion, linear in the horizon.  This backend recovers that structure from
the assembled problem instead of re-stating any block:

- the states are the columns the description marks as states of the dynamics
  (:attr:`~mpc_docking.opt.blocks.ConicProblem.state_nodes`);
- a *gap row* is an equality row with exactly one entry at node ``k + 1``, entries at node
  ``k`` and no other node; every state of node ``k + 1`` must have exactly one (scaled to
  the coefficient ``-1`` HPIPM's form has);
- a row with one entry is a bound of its column; the states of node 0 fixed by such rows
  are eliminated (their values move into the rows' bounds);
- every other column is a control of the stage of the rows it appears in (a column of a
  gap row of interval ``k``: stage ``k``), and every other row a constraint of the one stage
  its entries belong to.  Stage ``N`` has no controls in CasADi's interface, so a column of
  stage ``N`` (the terminal slacks) becomes a state of node ``N`` driven by a new control
  of stage ``N - 1`` (``x+_N = u+_{N-1}``, zero cost).

A problem without that form (a row coupling two nodes outside the dynamics, as the
planner's body-frame thrust box linearized in the attitude of both ends of an interval) is
a :class:`~mpc_docking.opt.problem.SubproblemError` naming the row's block, before any solve.
CasADi ships HPIPM in its wheels (``pip install casadi``, the ``--ipopt`` dependency).

Measured (CasADi 3.8.2's HPIPM, ``mode="robust"``, 1e-8 residuals, :data:`INF`) on the 219
subproblems of the synchronized closed loop of ``tumbling_target.toml`` (N = 30; 13 states,
8 controls and 8 rows per stage, 38 states at node N with the lifted terminal slacks),
against Clarabel (1e-8) in the same process: 219 of 219 solved, objectives within 1.8e-6 of
Clarabel-1e-10's (Clarabel: 8.9e-7), 7-11 iterations (median 8; Clarabel 16) of about 0.65
ms (Clarabel about 0.55 ms: this build's BLASFEO is no faster per iteration), so the solve
median is 0.54 of Clarabel's and 0.62 with the data update.  In the closed loop (the main
job flown with each): the same run to the printed digits (cost 22.766704, |e_p| 7.04e-5 m),
step median 0.86 of Clarabel's.  The ``speed``, ``speed_abs`` and ``balance`` presets and the
Cholesky factorization (``lq_fact`` 0) stopped at the minimum step length on some of them.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from mpc_docking.opt.backends.base import BackendResult, tags_of
from mpc_docking.opt.blocks import ConicProblem
from mpc_docking.opt.blocks.base import EQ, IntArray, Pattern
from mpc_docking.opt.problem import ConeKind, FloatArray, SolveStatus, SubproblemError
from mpc_docking.opt.solvers import SolverSettings

STATUS = {0: SolveStatus.OPTIMAL, 1: SolveStatus.MAX_ITERATIONS}
"""HPIPM's return codes -> :class:`SolveStatus`; anything else (2: minimum step length,
3: NaN, 4: inconsistent equalities) failed."""
CODES = {0: "success", 1: "maximum iterations", 2: "minimum step length", 3: "NaN in the "
         "solution", 4: "inconsistent equality constraints"}
MODE = "robust"
"""HPIPM's preset (module docstring: the faster presets stall on these subproblems)."""
IN = {name: i for i, name in enumerate(("h", "g", "a", "lba", "uba", "lbx", "ubx", "x0",
                                       "lam_x0", "lam_a0", "q", "p"))}
OUT = {name: i for i, name in enumerate(("x", "cost", "lam_a", "lam_x"))}
"""The positions of CasADi's conic inputs and outputs (checked at setup)."""
MAX_ITER = 100
"""Iteration limit when the settings leave it at 0."""
INF = 1e6
"""What CasADi's interface puts for an infinite bound (it bounds every variable and row).
Its default, 1e8, kept HPIPM's complementarity residual above 1e-8 (the iteration cap) on 4
of the 10 stage-wise subproblems of ``tests/data/reference_solutions.npz`` -- one of them
ended 8 % off the optimum after 200 iterations -- and on 1 of 219 of the synchronized closed
loop; 1e6, 1e5 and 1e4 solved all of them to 1e-8 (objectives within 1.3e-8 of the
reference, relative to max(1, |J|)).  The variables are
deviations in units that make them order one (:class:`~mpc_docking.opt.problem.Scaling`);
a solution with a variable or row beyond :data:`INF_GUARD` is refused (such a pseudo-bound
might have been active)."""
INF_GUARD = 0.1 * INF
"""The largest variable or row value a solution may have (:data:`INF`)."""


def available() -> bool:
    """Whether CasADi with its HPIPM plugin imports here."""
    try:
        import casadi
    except ImportError:
        return False
    return bool(casadi.has_conic("hpipm"))


@dataclass(frozen=True)
class Structure:
    """The stage-wise form of one pattern (module docstring), as index maps."""

    N: int
    nx: list[int]
    nu: list[int]
    ng: list[int]
    n_hp: int
    """HPIPM's variables: the kept columns and the lifting controls."""
    col_of: IntArray
    """HPIPM column of every original column (-1: eliminated)."""
    hp_cols: IntArray
    """The original columns in HPIPM's order of them (``col_of[hp_cols] = where``)."""
    hp_where: IntArray
    rows: IntArray
    """The original row of every HPIPM row (-1: a lifting row)."""
    lift_rows: IntArray
    """HPIPM rows ``u+ - x+ = 0``, and their two HPIPM columns."""
    lift_u: IntArray
    lift_x: IntArray
    single: IntArray
    """Rows with one entry (bounds), their entries and columns."""
    single_entry: IntArray
    single_col: IntArray
    elim: IntArray
    """Eliminated columns (the fixed states of node 0)."""
    gap_rows: IntArray
    """Original gap rows and their entry at the next node (its value scales the row)."""
    gap_entry: IntArray
    kept_entry: IntArray
    """Entries of the HPIPM rows, and their HPIPM row and column."""
    kept_hp_row: IntArray
    kept_hp_col: IntArray
    elim_entry: IntArray
    """Entries in the eliminated columns (into the rows' bounds)."""


def _fail(prob: ConicProblem, row: int, why: str) -> SubproblemError:
    tag = next((t for t, s, n in prob.pattern.row_tags if s <= row < s + n), "?")
    return SubproblemError(f"hpipm: a row of the {tag!r} block {why}; HPIPM solves only the "
                           "stage-wise form of an optimal-control QP (use clarabel or piqp)")


@dataclass(frozen=True)
class _RowIndex:
    """``prob``'s pattern indexed by row, and its columns' nodes (the stage-wise analysis's
    common inputs)."""

    N: int
    node: IntArray
    """Node of every state column, -1 for the others."""
    is_state: NDArray[np.bool_]
    eq: NDArray[np.bool_]
    """Equality rows."""
    order: IntArray
    """Entries by row (stable): row ``r``'s are ``order[starts[r]:starts[r + 1]]``."""
    starts: IntArray
    count: IntArray
    """Entries per row."""

    def entries(self, r: int) -> IntArray:
        """The entries of row ``r``."""
        return self.order[self.starts[r]:self.starts[r + 1]]


def _row_index(prob: ConicProblem) -> _RowIndex:
    """The row index of ``prob`` (:class:`SubproblemError` when it declares no states)."""
    n, m = prob.n, prob.n_rows
    node = np.asarray(prob.state_nodes)
    if node.size != n or node.max(initial=-1) < 1:
        raise SubproblemError("hpipm: the subproblem declares no states of its dynamics")
    rows = prob.pattern.rows
    order = np.argsort(rows, kind="stable")
    starts = np.searchsorted(rows[order], np.arange(m + 1))
    return _RowIndex(N=int(node.max()), node=node, is_state=node >= 0,
                     eq=prob.pattern.kinds == EQ, order=order, starts=starts,
                     count=np.diff(starts))


def _find_gap_rows(prob: ConicProblem, ix: _RowIndex
                   ) -> tuple[IntArray, list[int], list[int], list[int]]:
    """The gap rows (module docstring) and their entry at the next node, the other rows of
    more than one entry (general), and the stage of each control column of a gap row (-1:
    not yet known); :class:`SubproblemError` when a state has no or two dynamics rows, or
    a control belongs to two intervals."""
    cols, node, is_state = prob.pattern.cols, ix.node, ix.is_state
    stage = np.full(prob.n, -1, dtype=np.int64)
    gap_next = np.full(prob.n, -1, dtype=np.int64)  # state column -> its gap row
    gap_rows, gap_entry = [], []
    general: list[int] = []
    for r in np.flatnonzero(ix.count > 1).tolist():
        ent = ix.entries(r)
        c = cols[ent]
        sn = node[c][is_state[c]]
        top = int(sn.max(initial=-1))
        if (ix.eq[r] and top >= 1 and np.sum(sn == top) == 1 and np.any(sn == top - 1)
                and np.all(sn >= top - 1)):
            nxt = ent[node[c] == top][0]
            if gap_next[cols[nxt]] >= 0:
                raise _fail(prob, r, "is a second dynamics row of the same state")
            gap_next[cols[nxt]] = r
            gap_rows.append(r)
            gap_entry.append(int(nxt))
            for cc in c[~is_state[c]]:
                if stage[cc] not in (-1, top - 1):
                    raise _fail(prob, r, "has a control of two intervals")
                stage[cc] = top - 1
        else:
            general.append(r)
    missing = np.flatnonzero(is_state & (node >= 1) & (gap_next < 0))
    if missing.size:
        raise SubproblemError(f"hpipm: the state in column {missing[0]} has no dynamics row")
    return stage, gap_rows, gap_entry, general


def _stage_general_rows(prob: ConicProblem, ix: _RowIndex, stage: IntArray,
                        general: list[int]) -> dict[int, int]:
    """The stage of every general row, and (in ``stage``, in place) of every column not
    yet staged: propagated through the general rows, a column in bounds only a control of
    stage 0; :class:`SubproblemError` when a row couples two stages."""
    cols, node, is_state = prob.pattern.cols, ix.node, ix.is_state
    row_stage = {r: -1 for r in general}
    changed = True
    while changed:
        changed = False
        for r in general:
            c = cols[ix.entries(r)]
            s = np.where(is_state[c], node[c], stage[c])
            top = int(s.max())
            if top < 0:
                continue
            if row_stage[r] != top:
                row_stage[r], changed = top, True
            free = c[(s < 0)]
            if free.size:
                stage[free] = top
                changed = True
    stage[(stage < 0) & ~is_state] = 0  # in bounds only: a control of stage 0
    for r in general:
        c = cols[ix.entries(r)]
        s = np.where(is_state[c], node[c], stage[c])
        if row_stage[r] < 0:
            row_stage[r] = int(s.max())
        if np.any(s != row_stage[r]):
            raise _fail(prob, r, f"couples stages {sorted(set(s.tolist()))}")
    return row_stage


def _stage_order(ix: _RowIndex, stage: IntArray, row_stage: dict[int, int],
                 gap_of_next: dict[int, int], x0: list[int], lifted: IntArray
                 ) -> tuple[list[int], list[int], list[int], list[int], list[int]]:
    """HPIPM's columns (original column, or ``-1 - j`` for lifting control ``j``) and rows
    (original row, or ``-1 - j`` for lifting row ``j``) in stage order, and the states,
    controls and constraints of every stage. ``x0``: the states of node 0 kept."""
    N, node, is_state = ix.N, ix.node, ix.is_state
    by_stage_rows: list[list[int]] = [[] for _ in range(N + 1)]
    for r, k in row_stage.items():
        by_stage_rows[k].append(r)
    hp_cols: list[int] = []
    hp_rows: list[int] = []
    nx, nu, ng = [], [], []
    prev_next: list[int] = []
    for k in range(N + 1):
        if k == 0:
            xs = list(x0)
        else:
            xs = list(prev_next)
        if k == N:
            xs += lifted.tolist()
        us = np.flatnonzero(~is_state & (stage == k)).tolist() if k < N else []
        if k == N - 1:
            us += [-1 - j for j in range(lifted.size)]
        hp_cols += xs + us
        nx.append(len(xs))
        nu.append(len(us))
        if k < N:
            nxt = np.flatnonzero(is_state & (node == k + 1))
            prev_next = nxt.tolist()
            hp_rows += [gap_of_next[c] for c in prev_next]
            if k == N - 1:
                hp_rows += [-1 - j for j in range(lifted.size)]
        hp_rows += by_stage_rows[k]
        ng.append(len(by_stage_rows[k]))
    return hp_cols, hp_rows, nx, nu, ng


def structure(prob: ConicProblem) -> Structure:
    """The stage-wise form of ``prob``'s pattern (module docstring), or
    :class:`SubproblemError` when it has none."""
    pat, n, m = prob.pattern, prob.n, prob.n_rows
    ix = _row_index(prob)
    N, node, is_state, order, starts = ix.N, ix.node, ix.is_state, ix.order, ix.starts
    rows, cols, count = pat.rows, pat.cols, ix.count
    single = np.flatnonzero(count == 1)
    stage, gap_rows, gap_entry, general = _find_gap_rows(prob, ix)

    # node-0 states fixed by one-entry equality rows are eliminated
    single_col = cols[order[starts[single]]]
    fixed = np.zeros(n, dtype=bool)
    fixed[single_col[ix.eq[single]]] = True
    x0 = np.flatnonzero(is_state & (node == 0))
    eliminate = bool(np.all(fixed[x0]))
    elim = x0 if eliminate else np.zeros(0, dtype=np.int64)

    row_stage = _stage_general_rows(prob, ix, stage, general)
    lifted = np.flatnonzero(~is_state & (stage == N))
    gap_of_next = {int(cols[e]): r for r, e in zip(gap_rows, gap_entry, strict=True)}
    hp_cols, hp_rows, nx, nu, ng = _stage_order(
        ix, stage, row_stage, gap_of_next, [] if eliminate else x0.tolist(), lifted)
    hp_cols_a = np.asarray(hp_cols, dtype=np.int64)
    hp_rows_a = np.asarray(hp_rows, dtype=np.int64)
    col_of = np.full(n, -1, dtype=np.int64)
    where = np.flatnonzero(hp_cols_a >= 0)
    col_of[hp_cols_a[where]] = where
    lift_u = np.flatnonzero(hp_cols_a < 0)
    lift_x = col_of[lifted]
    lift_rows = np.flatnonzero(hp_rows_a < 0)
    row_of = np.full(m, -1, dtype=np.int64)
    wr = np.flatnonzero(hp_rows_a >= 0)
    row_of[hp_rows_a[wr]] = wr
    multi = count[rows] > 1
    kept = np.flatnonzero(multi & (col_of[cols] >= 0))
    gone = np.flatnonzero(multi & (col_of[cols] < 0))
    return Structure(
        N=N, nx=nx, nu=nu, ng=ng, n_hp=hp_cols_a.size, col_of=col_of,
        hp_cols=hp_cols_a[where], hp_where=where, rows=hp_rows_a, lift_rows=lift_rows,
        lift_u=lift_u, lift_x=lift_x, single=single, single_entry=order[starts[single]],
        single_col=single_col, elim=elim, gap_rows=np.asarray(gap_rows, dtype=np.int64),
        gap_entry=np.asarray(gap_entry, dtype=np.int64), kept_entry=kept,
        kept_hp_row=row_of[rows[kept]], kept_hp_col=col_of[cols[kept]], elim_entry=gone)


class HpipmBackend:
    """HPIPM through CasADi on the direct data (module docstring)."""

    name = "hpipm"
    cones = frozenset({ConeKind.ZERO, ConeKind.NONNEG})
    primal_warm_start = False
    available = staticmethod(available)

    def __init__(self) -> None:
        self._solver: Any = None
        self._st: Structure | None = None
        self._pattern: Pattern | None = None
        self._prob: ConicProblem | None = None
        self._aux: dict[str, Any] = {}
        self._buf: Any = None
        self._eval: Any = None
        self._in: list[FloatArray] = []
        self._out: list[FloatArray] = []

    def setup(self, prob: ConicProblem, settings: SolverSettings) -> None:
        try:
            import casadi as ca
        except ImportError as exc:
            raise SubproblemError("HPIPM needs CasADi: pip install casadi") from exc
        if not ca.has_conic("hpipm"):
            raise SubproblemError("this CasADi has no HPIPM plugin: pip install casadi")
        from mpc_docking.opt.backends.clarabel import CscPattern

        st = structure(prob)
        na = st.rows.size
        a_rows = np.concatenate([st.kept_hp_row, st.lift_rows, st.lift_rows])
        a_cols = np.concatenate([st.kept_hp_col, st.lift_u, st.lift_x])
        csc = CscPattern(a_rows, a_cols, (na, st.n_hp))
        sp_a = ca.Sparsity(na, st.n_hp, csc.indptr.tolist(), csc.indices.tolist())
        sp_h = ca.Sparsity.diag(st.n_hp)
        tol = settings.eps
        hp = {"mode": MODE, "iter_max": settings.max_iter or MAX_ITER, "res_g_max": tol,
              "res_b_max": tol, "res_d_max": tol, "res_m_max": tol}
        opts: dict[str, Any] = {"N": st.N, "nx": st.nx, "nu": st.nu, "ng": st.ng,
                                "error_on_fail": False, "inf": INF, "hpipm": hp}
        try:
            self._solver = ca.conic("hpipm", "hpipm", {"h": sp_h, "a": sp_a}, opts)
        except RuntimeError as exc:  # the structure check of CasADi's interface
            raise SubproblemError(f"hpipm: CasADi refused the stage structure: "
                                  f"{str(exc).splitlines()[-1]}") from exc
        names_in, names_out = self._solver.name_in(), self._solver.name_out()
        if names_in[:len(IN)] != list(IN) or names_out[:len(OUT)] != list(OUT):
            raise SubproblemError(f"hpipm: this CasADi's conic has inputs {names_in} and "
                                  f"outputs {names_out}, not those this backend binds")
        # CasADi's zero-copy call: every input and output bound once to an array that the
        # updates overwrite in place (measured: building the two sparse DM inputs per call
        # took ~0.5 ms, as long as five HPIPM iterations' worth of the update)
        self._in = [np.zeros(self._solver.nnz_in(i)) for i in range(self._solver.n_in())]
        self._out = [np.zeros(self._solver.nnz_out(i)) for i in range(self._solver.n_out())]
        self._st, self._pattern = st, prob.pattern
        inv = np.empty_like(csc.perm)
        inv[csc.perm] = np.arange(csc.perm.size)
        self._aux = {"csc": csc, "csc_inv": inv, "lift": np.r_[np.ones(st.lift_rows.size),
                                               -np.ones(st.lift_rows.size)]}
        self.update(prob)

    def update(self, prob: ConicProblem) -> None:
        if prob.pattern is not self._pattern:
            raise ValueError("hpipm: update with another structure (setup again)")
        st, aux = self._st, self._aux
        assert st is not None
        n, vals = prob.n, prob.A_vals
        # bounds from the one-entry rows
        a = vals[st.single_entry]
        with np.errstate(divide="ignore", invalid="ignore"):
            lo1, hi1 = prob.lo[st.single] / a, prob.hi[st.single] / a
        neg = a < 0
        lo1[neg], hi1[neg] = hi1[neg], lo1[neg].copy()
        zero = a == 0  # a zero coefficient bounds nothing (0 in [lo, hi] is not checked)
        lo1[zero], hi1[zero] = -np.inf, np.inf
        lbx, ubx = np.full(n, -np.inf), np.full(n, np.inf)
        np.maximum.at(lbx, st.single_col, lo1)
        np.minimum.at(ubx, st.single_col, hi1)
        z0 = np.zeros(n)
        z0[st.elim] = lbx[st.elim]
        shift = np.bincount(prob.pattern.rows[st.elim_entry],
                            weights=vals[st.elim_entry] * z0[prob.pattern.cols[st.elim_entry]],
                            minlength=prob.n_rows)
        scale = np.ones(prob.n_rows)
        scale[st.gap_rows] = -1.0 / vals[st.gap_entry]
        orig = st.rows >= 0
        src = st.rows[orig]
        lg, ug = np.zeros(st.rows.size), np.zeros(st.rows.size)
        with np.errstate(invalid="ignore"):
            lo_r, hi_r = (prob.lo[src] - shift[src]) * scale[src], \
                (prob.hi[src] - shift[src]) * scale[src]
        flip = scale[src] < 0
        lo_r[flip], hi_r[flip] = hi_r[flip], lo_r[flip].copy()
        lg[orig], ug[orig] = lo_r, hi_r
        a_vals = np.concatenate([vals[st.kept_entry] * scale[prob.pattern.rows[st.kept_entry]],
                                 aux["lift"]])
        p, g = np.zeros(st.n_hp), np.zeros(st.n_hp)
        lb, ub = np.full(st.n_hp, -np.inf), np.full(st.n_hp, np.inf)
        p[st.hp_where], g[st.hp_where] = prob.p[st.hp_cols], prob.q[st.hp_cols]
        lb[st.hp_where], ub[st.hp_where] = lbx[st.hp_cols], ubx[st.hp_cols]
        for name, value in (("h", p), ("g", g), ("a", a_vals[aux["csc"].perm]), ("lba", lg),
                            ("uba", ug), ("lbx", lb), ("ubx", ub)):
            self._in[IN[name]][:] = value
        self._aux["z0"], self._aux["scale"], self._aux["a1"] = z0, scale, a
        self._prob = prob

    def warm_start(self, z: FloatArray | None, y: FloatArray | None) -> None:
        pass  # an interior-point method starts from its own point

    def _bind(self) -> None:
        """A new buffer per solve, bound to the arrays: a buffer evaluated again kept state
        of its previous solve (measured: a different optimum, 6e-5 relative, on the same
        data)."""
        self._buf, self._eval = self._solver.buffer()
        for i, arr in enumerate(self._in):
            self._buf.set_arg(i, arr.data)  # every input: an unbound one is NULL
        for i, arr in enumerate(self._out):
            self._buf.set_res(i, arr.data)

    def solve(self) -> BackendResult:
        st, prob, aux = self._st, self._prob, self._aux
        assert st is not None and prob is not None
        t0 = time.perf_counter()
        self._bind()
        self._eval()
        elapsed = time.perf_counter() - t0
        stats = self._buf.stats()
        code = int(stats.get("return_status", -1))
        x = self._out[OUT["x"]]
        z = aux["z0"].copy()
        z[st.hp_cols] = x[st.hp_where]
        lam_a, lam_x = self._out[OUT["lam_a"]], self._out[OUT["lam_x"]]
        y = np.zeros(prob.n_rows)
        orig = st.rows >= 0
        y[st.rows[orig]] = lam_a[orig] * aux["scale"][st.rows[orig]]
        with np.errstate(divide="ignore", invalid="ignore"):
            ys = np.where(aux["a1"] != 0, lam_x[np.maximum(st.col_of[st.single_col], 0)]
                          / aux["a1"], 0.0)
        y[st.single] = np.where(st.col_of[st.single_col] >= 0, ys, 0.0)
        status = STATUS.get(code, SolveStatus.FAILED)
        detail = CODES.get(code, f"return status {code}")
        rows = np.bincount(st.kept_hp_row, weights=self._in[IN["a"]][aux["csc_inv"]][
            :st.kept_entry.size] * x[st.kept_hp_col], minlength=st.rows.size)
        big = max(float(np.max(np.abs(x), initial=0.0)), float(np.max(np.abs(rows),
                                                                        initial=0.0)))
        if status.usable and not big < INF_GUARD:  # NaN too
            status = SolveStatus.FAILED
            detail = (f"a variable or row reached {big:.3g}, beyond {INF_GUARD:g}: the "
                      f"{INF:g} that stands for an infinite bound may have been active")
        return BackendResult(status, z, y, int(stats.get("iter_count", 0)), elapsed, detail)

    def emitted(self) -> set[str]:
        assert self._prob is not None
        return tags_of(self._prob, cones=False)
