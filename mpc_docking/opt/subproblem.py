"""The convex subproblem as a compiled cvxpy problem: the formulation the block description
replaced, kept as an independent statement of the same problem for the equivalence tests.

The planner, the MPC and the 3-DOF rendezvous solve :class:`~mpc_docking.opt.direct.
DirectSubproblem` (:mod:`mpc_docking.opt.blocks` on :mod:`mpc_docking.opt.backends`); this
module's :class:`ConvexSubproblem` is no production path (tests compare the two on recorded
subproblems; deleting it removes that independent check).  The data types are
:mod:`mpc_docking.opt.problem`'s, re-exported here.

One convexification of the docking problem around a reference trajectory, built **once** in
cvxpy with Parameters (DPP) and re-solved with new parameter values.  All data enter in
physical SI units through :class:`SubproblemData`; internally every variable is scaled to
order one (:class:`Scaling`) because first-order solvers (OSQP) need it.

Decision variables (physical meaning)
--------------------------------------
``rho, rho_dot`` (N+1 nodes, LVLH), thrust force ``v`` (N intervals, LVLH, N), and with
``spec.attitude``: servicer attitude ``[w, q]`` (N+1 nodes) and body torque ``m`` (N, N m),
plus the exact-penalty slacks that keep every subproblem feasible: virtual control ``nu`` on
the linearized attitude dynamics, keep-out slacks ``s >= 0`` and terminal slacks ``e``.

Constraints, per node / interval k
----------------------------------
* translation:  ``x[k+1] = Ad_k x[k] + Bd_k v[k]`` (exact ZOH HCW, per-interval matrices)
* attitude:     ``xa[k+1] = A_k xa[k] + B_k m[k] + c_k + nu[k]`` (exact-discretized linearization)
* thrust box:   ``|R^T v[k]| <= v_max`` at both ends of the interval, the bilinear body-frame
  thrust linearized about the reference, ``R_ref^T v + d(R^T v_ref)/dq dq`` (data ``Jq_start``,
  ``Jq_end``; ``spec.thrust_box = "rotated"``), or ``|v[k]| <= v_max`` (``"lvlh"``)
* torque box:   ``|m[k]| <= m_max``
* keep-out:     ``n_k . rho_k >= r - s_k`` at the nodes and the interval midpoints, ``n_k`` the
  unit normal of the sphere at the reference (the tangent half-space: an inner approximation)
* corridor:     (``spec.corridor``) at the nodes k = 1..N, with ``u_k`` the target's port
  axis (unit, LVLH) and the activation weight ``a_k`` in {0, 1}:
  ``a_k ||(I - u_k u_k^T) rho_k|| <= a_k tan(alpha) u_k . rho_k + s_k`` (a second-order cone
  with apex at the target CoM, half-angle alpha, multiplied by ``a_k`` so that an inactive
  node is unconstrained, plus ``1 - a_k`` on the right so that it is also strictly
  feasible), up to a slack ``s_k >= 0``; in the OSQP formulation the polyhedral
  inner approximation by K = :data:`CORRIDOR_PLANES` planes,
  ``a_k b_j . rho_k <= a_k tan(alpha) cos(pi/K) u_k . rho_k + s_k`` for K unit vectors
  ``b_j`` orthogonal to ``u_k`` (the inscribed regular K-gon of the cone's cross-section)
* terminal:     docking points matched in position and velocity (linearized in ``q_N, w_N``),
  optionally also the port axes antiparallel, ``R(q_N) d_S/|d_S| + R_T d_T/|d_T| = 0``, and the
  angular velocities equal, ``R(q_N) w_N = R_T w_T`` (synchronized docking, reference-frame
  components); or a fixed final translational state; each up to the slack ``e``.

Cost
----
``sum_k wv_k ||v_k||^2`` (``thrust_cost="quadratic"``), ``sum_k wv_k ||v_k||_2``
(``"l2"``, an SOCP) or ``sum_k wv_k ||v_k||_1`` (``"l1"``); ``+ sum_k wm_k ||m_k||^2``;
exact penalties ``lambda (||nu||_1 + ||s||_1 + ||e||_1)`` (``s``: keep-out and corridor
slacks); and a quadratic trust-region penalty ``w_tr ||z - z_ref||^2`` on all scaled
variables (penalized trust region).

The decision variables are the deviations ``dz = z - z_ref`` from the reference, and every
reference-dependent product is folded into a Parameter computed in numpy: the problem stays
DPP and the trust-region penalty is a constant-free ``w_tr ||dz||^2`` (the expanded form
``w ||z||^2 - 2 w z_ref . z`` drops a constant ``w ||z_ref||^2`` that can exceed the cost by
orders of magnitude and cost the solver its absolute accuracy).

OSQP
----
OSQP gets its own formulation of the same problem (compiled on its first solve) and is
called directly on cvxpy's problem data (:func:`_solve_osqp`):

* the exact-penalty slacks are variables in units of ``1 / penalty``, so their cost
  coefficients are one: with ``penalty = 1e3`` in the cost vector, OSQP's cost scaling
  shrank the thrust, torque and trust-region terms (curvature ~1e-3) by 1e-3 and the
  problem became LP-like (a mid-SCP subproblem at N = 50: > 20 000 ADMM iterations; with
  the slack units 3 250, and independent of the penalty from 1e2 to 1e5);
* staged tolerances with polishing: ADMM stops at 1e-3, polishes, and goes on to 1e-4,
  1e-5, ... only while the polished point is not a KKT point (the keep-out arc, where the
  trajectory slides along the sphere with mm margins, makes the ADMM tail slow, while the
  active set is usually right long before);
* warm start from the previous primal-dual point after a small step only, and acceptance
  of an iteration-limited solution with small residuals (``SolverSettings``).

Rescaling the variables (position, velocity, force, rate or torque units 10x up or down,
with the trust region and the penalties compensated so the problem stays the same) did not
reduce the ADMM iterations (measured 3 100 - 10 000 against 3 250); :class:`_Formulation`
keeps that option.
"""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass
from typing import Any

import cvxpy as cp
import numpy as np
import scipy.sparse as sp
from cvxpy import settings as cps

from mpc_docking.opt.backends.osqp import OSQP_STAGES, staged_osqp_solve
from mpc_docking.opt.problem import (
    CORRIDOR_PLANES,
    FloatArray,
    Scaling,
    SubproblemData,
    SubproblemError,
    SubproblemSolution,
    SubproblemSpec,
    ThrustCost,
    corridor_planes,
    data_from_record,
    record_data,
)
from mpc_docking.opt.solvers import ACCEPTED_STATUSES, SolverName, SolverSettings

__all__ = [
    "CORRIDOR_PLANES",
    "OSQP_STAGES",
    "ConvexSubproblem",
    "Scaling",
    "SubproblemData",
    "SubproblemError",
    "SubproblemSolution",
    "SubproblemSpec",
    "ThrustCost",
    "corridor_planes",
    "data_from_record",
    "record_data",
    "staged_osqp_solve",
]
def _mul_rows(P: cp.Parameter, X: cp.Expression) -> cp.Expression:
    """Row-wise matrix-vector products ``out[k] = M_k @ X[k]`` for ``M_k`` of shape (m, n).

    ``P`` (N, n m) holds the columns side by side, ``P[k, j m : (j+1) m] = M_k[:, j]``
    (:func:`_set_rows`): one Parameter per batch of matrices (cvxpy validates every assigned
    Parameter, so fewer and larger ones are cheaper to update).
    """
    n = X.shape[1]
    m = P.shape[1] // n
    return sum(cp.multiply(P[:, j * m : (j + 1) * m], X[:, j : j + 1]) for j in range(n))


def _set_rows(P: cp.Parameter, M: FloatArray) -> None:
    """Assign the batch ``M`` (N, m, n) to the Parameter of :func:`_mul_rows`."""
    P.value = np.swapaxes(M, 1, 2).reshape(M.shape[0], -1)


@dataclass(frozen=True)
class _Formulation:
    """How one compiled problem represents the subproblem (the optimum is the same).

    ``scaling``: the units of the decision variables (the trust-region metric, the penalty
    weights and the reported violations stay in the public :class:`Scaling`).  ``slack_units``:
    the exact-penalty slacks are variables in units of ``1 / penalty``, so that their cost
    coefficients are one instead of ``penalty`` (an ADMM solver's cost scaling otherwise
    squeezes the whole thrust/torque/trust-region part of the objective by ``1 / penalty``).
    """

    scaling: Scaling
    slack_units: bool = False
    polyhedral_corridor: bool = False
    """The corridor cone by its polyhedral inner approximation (a QP solver)."""


class _Compiled:
    """One cvxpy problem of the subproblem in one :class:`_Formulation` (built once, DPP)."""

    def __init__(self, spec: SubproblemSpec, public: Scaling, form: _Formulation) -> None:
        self.spec, self.public, self.form = spec, public, form
        S = form.scaling
        self._St, self._Sa = S.translation, S.attitude
        N = spec.n_intervals
        p: dict[str, Any] = {}
        self._p = p
        self.osqp: dict[str, Any] = {}
        """OSQP state between solves (previous primal/dual iterate for the warm start)."""

        def par(name: str, shape: tuple[int, ...] = (), **kw: Any) -> Any:
            p[name] = cp.Parameter(shape, name=name, **kw)
            return p[name]

        def cols(name: str, n: int, width: int) -> Any:
            """A batch of N matrices (width, n) for :func:`_mul_rows`."""
            return par(name, (N, n * width))

        # ratios internal / public unit per block: the trust region and the penalties are
        # posed on public-scaled variables, z_pub = ratio * z_internal
        pub = public
        r_p = S.position_m / pub.position_m
        r_f = S.force_N / pub.force_N
        r_v = S.velocity_mps / pub.velocity_mps
        r_w = S.rate_radps / pub.rate_radps
        r_m = S.torque_Nm / pub.torque_Nm
        self._ratio = {"p": r_p, "f": r_f, "w": r_w, "m": r_m}
        slack_units = form.slack_units
        inv_pen = par("inv_penalty", nonneg=True) if slack_units else None

        def weighted(c: float, expr: cp.Expression) -> cp.Expression:
            return expr if c == 1.0 else c * expr

        def slack(var: cp.Variable, ratio: float | FloatArray) -> cp.Expression:
            """The slack in internal units from its variable (public units or 1/penalty)."""
            if slack_units:
                assert inv_pen is not None
                scale = 1.0 / np.asarray(ratio)
                return cp.multiply(scale, var) * inv_pen if scale.ndim else (
                    weighted(float(scale), var) * inv_pen)
            scale = 1.0 / np.asarray(ratio)
            if scale.ndim:
                return var if np.all(scale == 1.0) else cp.multiply(scale, var)
            return weighted(float(scale), var)

        # positions and velocities are separate variables so that the trust region on the
        # positions is a scalar quadratic form of a whole variable (no auxiliary variables)
        if spec.attitude:
            self._DXA = cp.Variable((N + 1, 7), name="dxa")
            self._DM = cp.Variable((N, 3), name="dm")
        DP = cp.Variable((N + 1, 3), name="dp")
        DX = cp.hstack([DP, cp.Variable((N + 1, 3), name="dpdot")])
        DV = cp.Variable((N, 3), name="dv")
        self._DX, self._DV = DX, DV
        cons: list[cp.Constraint] = [
            DX[0] == par("dx0", (6,)),
            DX[1:] == _mul_rows(cols("Ad", 6, 6), DX[:-1]) + _mul_rows(cols("Bd", 3, 6), DV)
            + par("c_dyn", (N, 6)),
        ]
        if spec.thrust_box == "rotated":
            vb = par("vbound", nonneg=True)
            for key in ("Rs", "Re"):
                body = _mul_rows(cols(key, 3, 3), DV) + par(f"b_{key}", (N, 3))
                if spec.attitude and spec.thrust_box_attitude:  # R(q)^T v is bilinear
                    body = body + _mul_rows(cols(f"Jq_{key}", 4, 3), self._dq(key))
                cons += [body <= vb, body >= -vb]
        else:
            cons += [DV <= par("hi_v", (N, 3)), DV >= par("lo_v", (N, 3))]

        # costs of z = z_ref + dz with parameters entering affinely (DPP):
        # sum w ||z||^2 = sum w ||dz||^2 + 2 w z_ref . dz + const;  w ||z|| = ||w z_ref + w dz||.
        # Every quadratic is a diagonal form sum(q * dz^2) with the weights q (cost plus trust
        # region) a Parameter: cvxpy then puts q straight into the QP's P matrix, where
        # sum_squares(multiply(p, dz)) adds an auxiliary variable and an equality row per entry
        # (measured at N = 210: 7 796 variables and 10 743 rows instead of 4 430 and 7 400).
        w_tr = par("w_tr", nonneg=True)
        quad_x = weighted(r_p**2, w_tr * cp.sum_squares(DP))
        quad_v = cp.sum_squares(cp.multiply(par("q_v", (N, 1), nonneg=True), DV))
        if spec.thrust_cost == "quadratic":
            thrust = cp.sum(cp.multiply(par("lin_v", (N, 3)), DV))
        elif spec.thrust_cost == "l2":
            wv = par("wv", (N, 1), nonneg=True)
            thrust = cp.sum(cp.norm(par("wref_v", (N, 3)) + cp.multiply(wv, DV), 2, axis=1))
        else:
            wv = par("wv", (N, 1), nonneg=True)
            thrust = cp.sum(cp.abs(par("wref_v", (N, 3)) + cp.multiply(wv, DV)))
        objective = thrust + quad_x + quad_v
        penalty_terms: list[cp.Expression] = []

        if spec.keepout:
            s_nodes = cp.Variable(N + 1, nonneg=True, name="s_nodes")
            s_mid = cp.Variable(N, nonneg=True, name="s_mid")
            self._s = (s_nodes, s_mid)
            r = par("r")
            cons += [
                cp.sum(cp.multiply(par("n_nodes", (N + 1, 3)), DX[:, :3]), axis=1)
                + par("k_nodes", (N + 1,)) >= r - slack(s_nodes, r_p),
                cp.sum(cp.multiply(par("g_mid_x", (N, 6)), DX[:-1]), axis=1)
                + cp.sum(cp.multiply(par("g_mid_v", (N, 3)), DV), axis=1)
                + par("k_mid", (N,)) >= r - slack(s_mid, r_p),
            ]
            penalty_terms += [cp.sum(s_nodes), cp.sum(s_mid)]

        if spec.corridor:
            # rho_k = ref_k + d_k (k = 1..N); a_k and the reference products are parameters
            s_cor = cp.Variable(N, nonneg=True, name="s_corridor")
            self._s_cor = s_cor
            D = DX[1:, :3]
            s_int = slack(s_cor, r_p)
            if form.polyhedral_corridor:
                for j in range(CORRIDOR_PLANES):
                    cons.append(cp.sum(cp.multiply(par(f"h_cor{j}", (N, 3)), D), axis=1)
                                + par(f"k_cor{j}", (N,)) <= s_int)
            else:
                lateral = _mul_rows(cols("P_cor", 3, 3), D) + par("c_cor", (N, 3))
                cons.append(cp.norm(lateral, 2, axis=1)
                            <= cp.sum(cp.multiply(par("g_cor", (N, 3)), D), axis=1)
                            + par("k_cor", (N,)) + s_int)
            penalty_terms.append(cp.sum(s_cor))

        E = cp.Variable(6, name="e_terminal")
        self._E = E
        ratio_e = np.r_[[r_p] * 3, [r_v] * 3]
        E_int = slack(E, ratio_e)
        penalty_terms.append(cp.norm1(E))
        self._ratio_att = np.r_[[r_w] * 3, [1.0] * 4]
        if spec.attitude:
            DXA, DM = self._DXA, self._DM
            dyn = (_mul_rows(cols("Aa", 7, 7), DXA[:-1]) + _mul_rows(cols("Ba", 3, 7), DM)
                   + par("c_att", (N, 7)))
            if spec.virtual_control:
                self._NU = cp.Variable((N, 7), name="nu")
                nu_scale = np.broadcast_to(1.0 / self._ratio_att, (N, 7))
                if slack_units:
                    assert inv_pen is not None
                    dyn = dyn + cp.multiply(nu_scale, self._NU) * inv_pen
                else:
                    dyn = dyn + (self._NU if r_w == 1.0 else cp.multiply(nu_scale, self._NU))
                penalty_terms.append(cp.sum(cp.abs(self._NU)))
            cons += [
                DXA[0] == par("dxa0", (7,)),
                DXA[1:] == dyn,
                DM <= par("hi_m", (N, 3)),
                DM >= par("lo_m", (N, 3)),
            ]
            objective = (objective + cp.sum(cp.multiply(par("lin_m", (N, 3)), DM))
                         + cp.sum_squares(cp.multiply(par("q_m", (N, 1), nonneg=True), DM))
                         + w_tr * (cp.sum_squares(DXA) if r_w == 1.0 else
                                   r_w**2 * cp.sum_squares(DXA[:, :3])
                                   + cp.sum_squares(DXA[:, 3:])))
        if spec.terminal in ("docking", "synchronized"):
            if not spec.attitude:
                raise ValueError(f"terminal={spec.terminal!r} needs the attitude states")
            cons += [
                DX[N, :3] + par("Fp", (3, 4)) @ DXA[N, 3:] + par("cp", (3,)) == E_int[:3],
                DX[N, 3:] + par("Gq", (3, 4)) @ DXA[N, 3:] + par("Gw", (3, 3)) @ DXA[N, :3]
                + par("cv", (3,)) == E_int[3:],
            ]
            if spec.terminal == "synchronized":
                E2 = cp.Variable(6, name="e_sync")
                self._E2 = E2
                ratio_e2 = np.r_[[1.0] * 3, [r_w] * 3]
                E2_int = slack(E2, ratio_e2)
                penalty_terms.append(cp.norm1(E2))
                cons += [
                    par("Fa", (3, 4)) @ DXA[N, 3:] + par("c_axis", (3,)) == E2_int[:3],
                    par("Hq", (3, 4)) @ DXA[N, 3:] + par("Hw", (3, 3)) @ DXA[N, :3]
                    + par("c_rate", (3,)) == E2_int[3:],
                ]
        else:
            cons.append(DX[N] + par("c_final", (6,)) == E_int)
        if slack_units:
            objective = objective + sum(penalty_terms)
        else:
            objective = objective + par("penalty", nonneg=True) * sum(penalty_terms)
        self.problem = cp.Problem(cp.Minimize(objective), cons)

    def _dq(self, key: str) -> cp.Expression:
        """Quaternion deviations at the start (``Rs``) or end (``Re``) node of each interval."""
        return self._DXA[:-1, 3:] if key == "Rs" else self._DXA[1:, 3:]

    # ------------------------------------------------------------------------------
    def assign(self, d: SubproblemData) -> None:
        """Assign parameter values from physical data (the formulation's units)."""
        p, St, Sa, spec = self._p, self._St, self._Sa, self.spec
        S = self.form.scaling
        fs, ts = S.force_N, S.torque_Nm
        rx, rv = d.ref_x / St, d.ref_v / fs
        self._ref = [rx, rv]
        Ad = d.Ad * St[None, None, :] / St[None, :, None]
        Bd = d.Bd * fs / St[None, :, None]
        _set_rows(p["Ad"], Ad)
        _set_rows(p["Bd"], Bd)
        p["dx0"].value = d.x0 / St - rx[0]
        p["c_dyn"].value = (np.einsum("kij,kj->ki", Ad, rx[:-1]) + np.einsum("kij,kj->ki", Bd, rv)
                            - rx[1:])
        vb = d.max_thrust_N / fs
        if spec.thrust_box == "rotated":
            assert d.R_start is not None and d.R_end is not None
            p["vbound"].value = vb
            for key, R, Jq in (("Rs", d.R_start, d.Jq_start), ("Re", d.R_end, d.Jq_end)):
                RT = np.swapaxes(R, 1, 2)  # body = R^T v: row-wise matrix M_k = R_k^T
                _set_rows(p[key], RT)
                p[f"b_{key}"].value = np.einsum("kij,kj->ki", RT, rv)
                if spec.attitude and spec.thrust_box_attitude:
                    _set_rows(p[f"Jq_{key}"], np.zeros((spec.n_intervals, 3, 4)) if Jq is None
                              else Jq / fs)
        else:
            p["hi_v"].value = vb - rv
            p["lo_v"].value = -vb - rv
        # diagonal quadratic weights: the trust region (public-scaled variables: r = internal
        # / public unit; on whole variables, so also on the fixed first node, a constant)
        # plus the quadratic costs.  The objective's constants -- w2 |v_ref|^2, wm2 |m_ref|^2
        # and that first-node trust term -- are added back to ``cost_total`` (offset).
        w, r = d.w_trust, self._ratio
        w2 = d.w_thrust * fs**2
        self._w_thrust = np.asarray(d.w_thrust, dtype=float)
        p["w_tr"].value = w
        dx0 = p["dx0"].value
        self._offset = -w * r["p"] ** 2 * float(dx0[:3] @ dx0[:3])
        if spec.thrust_cost == "quadratic":
            self._offset += float(w2 @ np.sum(rv**2, axis=1))
        q_v = np.full((spec.n_intervals, 1), w * r["f"] ** 2)
        if spec.thrust_cost == "quadratic":
            q_v += w2[:, None]
            p["lin_v"].value = 2.0 * w2[:, None] * rv
        else:
            p["wv"].value = (d.w_thrust * fs)[:, None]
            p["wref_v"].value = (d.w_thrust * fs)[:, None] * rv
        p["q_v"].value = np.sqrt(q_v)
        if self.form.slack_units:
            p["inv_penalty"].value = 1.0 / max(d.penalty, 1e-12)
        else:
            p["penalty"].value = d.penalty
        if spec.keepout:
            assert d.normal_nodes is not None and d.normal_mid is not None
            sp = S.position_m
            p["r"].value = d.keepout_m / sp
            n_nodes = d.normal_nodes * St[:3] / sp
            gx = np.einsum("ki,kij->kj", d.normal_mid, d.Ad_half[:, :3, :]) * St / sp
            gv = np.einsum("ki,kij->kj", d.normal_mid, d.Bd_half[:, :3, :]) * fs / sp
            p["n_nodes"].value = n_nodes
            p["k_nodes"].value = np.sum(n_nodes * rx[:, :3], axis=1)
            p["g_mid_x"].value = gx
            p["g_mid_v"].value = gv
            p["k_mid"].value = np.sum(gx * rx[:-1], axis=1) + np.sum(gv * rv, axis=1)
        if spec.corridor:
            assert d.corridor_axis is not None and d.corridor_active is not None
            self._assign_corridor(d, rx)
        if spec.attitude:
            assert d.xa0 is not None and d.Aa is not None and d.Ba is not None
            assert d.ca is not None and d.w_torque is not None
            assert d.ref_xa is not None and d.ref_m is not None
            rxa, rm = d.ref_xa / Sa, d.ref_m / ts
            self._ref += [rxa, rm]
            Aa = d.Aa * Sa[None, None, :] / Sa[None, :, None]
            Ba = d.Ba * ts / Sa[None, :, None]
            _set_rows(p["Aa"], Aa)
            _set_rows(p["Ba"], Ba)
            p["dxa0"].value = d.xa0 / Sa - rxa[0]
            p["c_att"].value = (np.einsum("kij,kj->ki", Aa, rxa[:-1])
                                + np.einsum("kij,kj->ki", Ba, rm) + d.ca / Sa - rxa[1:])
            mb = d.max_torque_Nm / ts
            p["hi_m"].value = mb - rm
            p["lo_m"].value = -mb - rm
            wm2 = d.w_torque * ts**2
            self._w_torque = np.asarray(d.w_torque, dtype=float)
            p["lin_m"].value = 2.0 * wm2[:, None] * rm
            p["q_m"].value = np.sqrt(wm2[:, None] + w * r["m"] ** 2)
            dxa0 = p["dxa0"].value
            self._offset += float(wm2 @ np.sum(rm**2, axis=1)) - w * (
                r["w"] ** 2 * float(dxa0[:3] @ dxa0[:3]) + float(dxa0[3:] @ dxa0[3:]))
        if spec.terminal in ("docking", "synchronized"):
            assert d.Fp is not None and d.cp is not None and d.Gq is not None
            assert d.Gw is not None and d.cv is not None
            sp, sv, sw = S.position_m, S.velocity_mps, S.rate_radps
            rxa = self._ref[2]
            Fp, Gq, Gw = d.Fp / sp, d.Gq / sv, d.Gw * sw / sv
            p["Fp"].value, p["Gq"].value, p["Gw"].value = Fp, Gq, Gw
            p["cp"].value = rx[-1, :3] + Fp @ rxa[-1, 3:] + d.cp / sp
            p["cv"].value = rx[-1, 3:] + Gq @ rxa[-1, 3:] + Gw @ rxa[-1, :3] + d.cv / sv
        if spec.terminal == "synchronized":
            assert d.Fa is not None and d.c_axis is not None and d.Hq is not None
            assert d.Hw is not None and d.c_rate is not None
            rxa, sw = self._ref[2], S.rate_radps
            Hq, Hw = d.Hq / sw, d.Hw  # rate rows in units of rate_radps
            p["Fa"].value, p["Hq"].value, p["Hw"].value = d.Fa, Hq, Hw
            p["c_axis"].value = d.Fa @ rxa[-1, 3:] + d.c_axis
            p["c_rate"].value = Hq @ rxa[-1, 3:] + Hw @ rxa[-1, :3] + d.c_rate / sw
        if spec.terminal == "state":
            assert d.x_final is not None
            p["c_final"].value = rx[-1] - d.x_final / St

    def _assign_corridor(self, d: SubproblemData, rx: FloatArray) -> None:
        """Corridor parameters: the cone is homogeneous in rho, so it is posed on the
        internal position units as it is (the slack is in position units)."""
        assert d.corridor_axis is not None and d.corridor_active is not None
        p = self._p
        u = d.corridor_axis[1:] / np.linalg.norm(d.corridor_axis[1:], axis=1, keepdims=True)
        a = np.asarray(d.corridor_active[1:], dtype=float)
        ref = rx[1:, :3]
        tan = float(d.corridor_tan)
        if self.form.polyhedral_corridor:
            for j, h in enumerate(corridor_planes(u, a, tan)):
                p[f"h_cor{j}"].value = h
                p[f"k_cor{j}"].value = np.sum(h * ref, axis=1)
        else:
            P = a[:, None, None] * (np.eye(3)[None] - u[:, :, None] * u[:, None, :])
            _set_rows(p["P_cor"], P)
            p["c_cor"].value = np.einsum("kij,kj->ki", P, ref)
            g = (a * tan)[:, None] * u
            p["g_cor"].value = g
            # + (1 - a_k): an inactive node's cone (0, 1 + s) is strictly feasible, not
            # at the apex (measured: an interior-point solver reported inaccurate there)
            p["k_cor"].value = np.sum(g * ref, axis=1) + (1.0 - a)

    def largest_deviation(self) -> float:
        """Largest scaled deviation from the reference of the current variable values."""
        vs = [self._DX, self._DV] + ([self._DXA, self._DM] if self.spec.attitude else [])
        if any(v.value is None for v in vs):
            return float("inf")
        return float(max(np.max(np.abs(v.value)) for v in vs))

    def solution(self, status: str, elapsed: float, iterations: int) -> SubproblemSolution:
        """The solution in physical units from the variables' values."""
        S, pub, spec = self.form.scaling, self.public, self.spec
        # slack variables are in public-scaled units, or in units of 1/penalty
        unit = 1.0 / self._p["inv_penalty"].value if self.form.slack_units else 1.0

        def val(v: cp.Variable) -> FloatArray:
            out: FloatArray = np.asarray(v.value, dtype=float) / unit
            return out

        xa = m = nu = None
        e_pub = val(self._E)
        penalty_l1 = float(np.sum(np.abs(e_pub)))
        if spec.attitude:
            xa = (self._ref[2] + self._DXA.value) * self._Sa
            m = (self._ref[3] + self._DM.value) * S.torque_Nm
            if spec.virtual_control:
                nu_pub = val(self._NU)
                nu = nu_pub * pub.attitude
                penalty_l1 += float(np.sum(np.abs(nu_pub)))
        slack = None
        if spec.keepout:
            s_pub = np.concatenate([val(self._s[0]), val(self._s[1])])
            slack = s_pub * pub.position_m
            penalty_l1 += float(np.sum(s_pub))
        corridor = None
        if spec.corridor:
            c_pub = val(self._s_cor)
            corridor = c_pub * pub.position_m
            penalty_l1 += float(np.sum(c_pub))
        e = e_pub * (
            pub.translation if spec.terminal == "state"
            else np.r_[[pub.position_m] * 3, [pub.velocity_mps] * 3]
        )
        if spec.terminal == "synchronized":
            e2 = val(self._E2)
            penalty_l1 += float(np.sum(np.abs(e2)))
            e = np.concatenate([e, e2[:3], e2[3:] * pub.rate_radps])
        v = (self._ref[1] + self._DV.value) * S.force_N
        torque_cost = float(self._w_torque @ np.sum(m**2, axis=1)) if m is not None else 0.0
        if spec.thrust_cost == "quadratic":
            thrust_cost = float(self._w_thrust @ np.sum(v**2, axis=1))
        elif spec.thrust_cost == "l2":
            thrust_cost = float(self._w_thrust @ np.linalg.norm(v, axis=1))
        else:
            thrust_cost = float(self._w_thrust @ np.sum(np.abs(v), axis=1))
        return SubproblemSolution(
            status=status,
            x=(self._ref[0] + self._DX.value) * self._St,
            v=v,
            xa=xa,
            m=m,
            virtual_control=nu,
            keepout_slack_m=slack,
            terminal_slack=e,
            cost_total=float(self.problem.value) + self._offset,
            cost=thrust_cost + torque_cost,
            penalty_l1=penalty_l1,
            solve_time_s=elapsed,
            iterations=iterations,
            corridor_slack_m=corridor,
        )


class ConvexSubproblem:
    """The convex subproblem, compiled once; :meth:`update` assigns data, :meth:`solve` solves.

    Two formulations of the same problem are kept: the one solved by Clarabel (built here;
    :attr:`problem`), with the penalties weighted by the ``penalty`` parameter, and the one
    solved by OSQP (compiled on its first solve), with the slacks in units of
    ``1 / penalty`` (see :class:`_Formulation`).  Both have the same optimum in the same
    physical units, the same trust-region metric and the same reported penalties;
    :meth:`update` assigns the data to every compiled formulation.
    """

    def __init__(self, spec: SubproblemSpec, scaling: Scaling | None = None) -> None:
        self.spec = spec
        self.recorder: list[dict[str, FloatArray]] | None = None
        self.scaling = scaling or Scaling()
        self._forms: dict[str, _Formulation] = {
            "clarabel": _Formulation(self.scaling),
            "osqp": _Formulation(self.scaling, slack_units=True, polyhedral_corridor=True),
        }
        self._compiled: dict[str, _Compiled] = {}
        self._data: SubproblemData | None = None
        self._stale: set[str] = set()
        """Compiled formulations whose parameters predate the last :meth:`update`."""
        self.problem = self._get("clarabel").problem
        """The cvxpy problem of the Clarabel formulation."""

    def _get(self, solver: str) -> _Compiled:
        if solver not in self._compiled:
            c = _Compiled(self.spec, self.scaling, self._forms[solver])
            if self._data is not None:
                c.assign(self._data)
            self._compiled[solver] = c
        return self._compiled[solver]

    # ------------------------------------------------------------------------------
    def is_dpp(self, solver: SolverName | None = None) -> bool:
        """Whether the problem is DPP-compliant (parameters enter affinely: fast re-solves).

        ``solver``: the formulation to check (default: every formulation)."""
        names = [solver] if solver is not None else list(self._forms)
        return all(bool(self._get(n).problem.is_dcp(dpp=True)) for n in names)

    def update(self, d: SubproblemData) -> None:
        """Set the physical data of the next solve (scaled and assigned to the parameters of
        the formulation that solves it, at :meth:`solve`).

        With ``self.recorder`` set to a list, a copy of every data set is appended to it, so
        that a solver study can re-solve the exact corpus (``SubproblemData(**record)``).
        """
        if self.recorder is not None:
            self.recorder.append(record_data(d))
        self._data = d
        self._stale = set(self._compiled)  # assigned at the next solve by that formulation

    def _solve_direct(self, settings: SolverSettings) -> SubproblemSolution | None:
        """A subclass's solve without cvxpy (:mod:`mpc_docking.opt.direct`); None: solve the
        compiled cvxpy problem."""
        return None

    def solve(self, settings: SolverSettings) -> SubproblemSolution:
        """Solve with the current parameter values (warm-started where the solver supports it).

        Raises
        ------
        SubproblemError
            If the solver raises or ends with a status other than optimal (OSQP: or with
            the iteration limit and residuals above ``settings.accept_residual``).
        """
        if settings.name == "osqp" and self.spec.thrust_cost == "l2":
            raise SubproblemError("osqp solves QPs only: thrust_cost='l2' is an SOCP")
        direct = self._solve_direct(settings)
        if direct is not None:
            return direct
        c = self._get(settings.name)
        if settings.name in self._stale and self._data is not None:
            c.assign(self._data)
            self._stale.discard(settings.name)
        t0 = time.perf_counter()
        iterations = None
        try:
            if settings.name == "osqp":
                iterations = _solve_osqp(c, settings)
            else:
                # cvxpy warns on "optimal_inaccurate"; the status is handled just below (and
                # the SCP's merit test judges the step), so the warning is only noise here
                with warnings.catch_warnings():
                    warnings.filterwarnings("ignore", message="Solution may be inaccurate")
                    c.problem.solve(
                        solver=settings.cvxpy_name, warm_start=True, **settings.cvxpy_options()
                    )
        except cp.error.SolverError as exc:
            raise SubproblemError(f"{settings.name} failed: {exc}") from exc
        elapsed = time.perf_counter() - t0
        status = str(c.problem.status)
        if status not in ACCEPTED_STATUSES or c._DX.value is None:
            raise SubproblemError(f"{settings.name} returned status {status!r}")
        if iterations is None:
            iterations = int(c.problem.solver_stats.num_iters or 0)
        return c.solution(status, elapsed, iterations)


def _csc(M: Any) -> Any:
    """A scipy CSC matrix with 32-bit indices (what OSQP's C interface takes)."""
    out = sp.csc_matrix(M)
    out.indices = out.indices.astype(np.int32)
    out.indptr = out.indptr.astype(np.int32)
    return out


WARM_MAX_STEP = 0.01
"""OSQP is warm-started from the previous primal-dual point only when the previous solution
deviated from its reference by at most this (scaled units): the next subproblem is then
nearly the same (late SCP iterations: 25 ADMM iterations instead of thousands).  After a
larger step -- every MPC step, whose grid and reference also shift -- a cold start was
faster: measured on 80 closed-loop MPC subproblems (N = 30), median 1450 ADMM iterations
cold against 4060 warm; on the planner's 28 SCP iterations (N = 50), 27 900 in all with
this rule, 12 300 always warm, 67 700 always cold."""
def _solve_osqp(c: _Compiled, settings: SolverSettings) -> int:
    """Solve ``c.problem`` by OSQP directly on cvxpy's problem data; returns the iterations.

    Staged tolerances: ADMM runs to the loosest tolerance of :data:`OSQP_STAGES`, then
    polishes; if the polished point is a KKT point (:func:`_polished_kkt`, to
    :data:`POLISH_TOL`) it is the solution, otherwise ADMM goes on from its iterate to the
    next tolerance, down to ``settings.eps``.  Polishing identifies the active set long
    before ADMM converges on these problems (the exact-penalty slacks and the keep-out arc
    make them LP-like), so most solves stop at 1e-3 or 1e-4.

    Unlike ``Problem.solve``, this warm-starts from the previous primal-dual iterate after
    a small step (:data:`WARM_MAX_STEP`; cvxpy does after any ``optimal`` solve), and a
    fresh OSQP workspace is set up for every solve (the matrices change anyway with every
    linearization).  It accepts a solution that hit the iteration limit when its primal
    and dual residuals are below ``settings.accept_residual``, or after a looser stage was
    solved (both reported as ``optimal_inaccurate``, :func:`staged_osqp_solve`).  The
    variable values and the status are set on ``c.problem``
    as by ``Problem.solve``.
    """
    import osqp

    opts = settings.cvxpy_options()
    ignore_dpp = bool(opts.pop("ignore_dpp", False))
    if "polish" in opts:  # OSQP >= 1 renamed the setting
        opts["polishing"] = opts.pop("polish")
    eps = float(settings.eps)
    max_iter = int(opts.pop("max_iter"))
    stages = [e for e in OSQP_STAGES if e > eps] if opts.get("polishing") else []
    stages.append(eps)
    data, chain, inverse = c.problem.get_problem_data(cp.OSQP, ignore_dpp=ignore_dpp)
    P = _csc(sp.triu(data[cps.P], format="csc"))
    A = _csc(sp.vstack([data[cps.A], data[cps.F]]))
    b, g = data[cps.B], data[cps.G]
    upper = np.concatenate([b, g])
    lower = np.concatenate([b, np.full(g.shape, -np.inf)])
    q = data[cps.Q]
    opts.update(eps_abs=stages[0], eps_rel=stages[0], max_iter=max_iter)
    solver = osqp.OSQP()
    solver.setup(P, q, A, lower, upper, verbose=False, **opts)
    prev = c.osqp.get("warm")
    if prev is not None and prev[0].shape == q.shape and prev[1].shape == upper.shape:
        solver.warm_start(x=prev[0], y=prev[1])
    solved, inaccurate = 1, 2
    results, used, outcome = staged_osqp_solve(solver, stages, settings, lower, upper,
                                               max_iter)
    info = results.info
    if outcome == "optimal":
        info.status_val = solved
    elif outcome == "optimal_inaccurate":
        x = np.asarray(results.x)
        info.status_val = inaccurate  # the cap: small residuals, or a looser stage solved
        info.obj_val = float(0.5 * x @ (data[cps.P] @ x) + q @ x)
    elif int(info.status_val) in (solved, inaccurate):
        # OSQP's own "solved inaccurate" (10x a stage's tolerance) above accept_residual
        info.status_val = int(osqp.SolverStatus.OSQP_MAX_ITER_REACHED)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        c.problem.unpack_results(results, chain, inverse)
    c.osqp.pop("warm", None)
    if int(info.status_val) in (solved, inaccurate) and c.largest_deviation() <= WARM_MAX_STEP:
        c.osqp["warm"] = (np.array(results.x), np.array(results.y))
    return used
