"""The convex subproblem shared by the planner, the MPC and the 3-DOF rendezvous.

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
* thrust box:   ``|Rbar^T v[k]| <= v_max`` with the reference body->LVLH rotation at both ends
  of the interval (``spec.thrust_box = "rotated"``) or ``|v[k]| <= v_max`` (``"lvlh"``)
* torque box:   ``|m[k]| <= m_max``
* keep-out:     ``n_k . rho_k >= r - s_k`` at the nodes and the interval midpoints, ``n_k`` the
  unit normal of the sphere at the reference (the tangent half-space: an inner approximation)
* terminal:     docking points matched in position and velocity (linearized in ``q_N, w_N``)
  or a fixed final translational state, each up to the slack ``e``.

Cost
----
``sum_k wv_k ||v_k||^2`` (``thrust_cost="quadratic"``), ``sum_k wv_k ||v_k||_2``
(``"l2"``, an SOCP) or ``sum_k wv_k ||v_k||_1`` (``"l1"``); ``+ sum_k wm_k ||m_k||^2``;
exact penalties ``lambda (||nu||_1 + ||s||_1 + ||e||_1)``; and a quadratic trust-region
penalty ``w_tr ||z - z_ref||^2`` on all scaled variables (penalized trust region), written in
the expanded form ``w_tr ||z||^2 - 2 w_tr z_ref . z`` that keeps the QP's P matrix constant.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any, Literal

import cvxpy as cp
import numpy as np
from numpy.typing import NDArray

from mpc_docking.errors import MpcDockingError
from mpc_docking.opt.solvers import ACCEPTED_STATUSES, SolverSettings

FloatArray = NDArray[np.float64]
ThrustCost = Literal["quadratic", "l2", "l1"]


class SubproblemError(MpcDockingError):
    """The convex solver failed or returned no usable solution."""


@dataclass(frozen=True)
class SubproblemSpec:
    """Structure of the convex subproblem (fixed when it is built)."""

    n_intervals: int
    attitude: bool = True
    """Include the servicer's attitude states and torque (6-DOF)."""
    thrust_box: Literal["rotated", "lvlh"] = "rotated"
    keepout: bool = True
    terminal: Literal["docking", "state"] = "docking"
    thrust_cost: ThrustCost = "quadratic"
    virtual_control: bool = False
    """Add virtual control on the linearized attitude dynamics.  Not needed when every
    reference is a rollout of the nonlinear dynamics (zero defects) and the torque bound
    leaves the linear model controllable; needed when references may be infeasible."""


@dataclass(frozen=True)
class Scaling:
    """Typical magnitudes that scale the variables to order one (SI units)."""

    position_m: float = 1.0
    velocity_mps: float = 0.01
    force_N: float = 0.01
    rate_radps: float = 0.001
    torque_Nm: float = 0.01

    @property
    def translation(self) -> FloatArray:
        p, v = self.position_m, self.velocity_mps
        return np.array([p, p, p, v, v, v])

    @property
    def attitude(self) -> FloatArray:
        w = self.rate_radps
        return np.array([w, w, w, 1.0, 1.0, 1.0, 1.0])


@dataclass
class SubproblemData:
    """Parameter values of one subproblem, physical SI units (shapes for N intervals).

    Translation: ``x0`` (6), ``Ad`` (N,6,6), ``Bd`` (N,6,3) for a force input; midpoint
    matrices ``Ad_half``, ``Bd_half`` (N,6,6)/(N,6,3) for the keep-out check at mid-interval.
    Thrust: ``max_thrust_N``; ``R_start``, ``R_end`` (N,3,3) body->LVLH at each interval's
    ends (``thrust_box="rotated"``).  Keep-out: radius ``keepout_m``, unit normals
    ``normal_nodes`` (N+1,3) and ``normal_mid`` (N,3).  Cost weights ``w_thrust`` (N,) and
    ``w_torque`` (N,), e.g. ``mu_v dt_k``.  Attitude: ``xa0`` (7), ``Aa`` (N,7,7), ``Ba``
    (N,7,3), ``ca`` (N,7), ``max_torque_Nm``.  Terminal docking (linearized in q_N, w_N):
    ``rho_N + Fp q_N + cp = e_p`` and ``rho_dot_N + Gq q_N + Gw w_N + cv = e_v``; terminal
    state: ``x_final`` (6).  Trust region: weight ``w_trust`` and references ``ref_x`` (N+1,6),
    ``ref_v`` (N,3), ``ref_xa`` (N+1,7), ``ref_m`` (N,3).  ``penalty``: exact-penalty weight.
    """

    x0: FloatArray
    Ad: FloatArray
    Bd: FloatArray
    Ad_half: FloatArray
    Bd_half: FloatArray
    max_thrust_N: float
    w_thrust: FloatArray
    penalty: float
    w_trust: float
    ref_x: FloatArray
    ref_v: FloatArray
    R_start: FloatArray | None = None
    R_end: FloatArray | None = None
    keepout_m: float = 0.0
    normal_nodes: FloatArray | None = None
    normal_mid: FloatArray | None = None
    xa0: FloatArray | None = None
    Aa: FloatArray | None = None
    Ba: FloatArray | None = None
    ca: FloatArray | None = None
    max_torque_Nm: float = 1.0
    w_torque: FloatArray | None = None
    ref_xa: FloatArray | None = None
    ref_m: FloatArray | None = None
    Fp: FloatArray | None = None
    cp: FloatArray | None = None
    Gq: FloatArray | None = None
    Gw: FloatArray | None = None
    cv: FloatArray | None = None
    x_final: FloatArray | None = None


@dataclass(frozen=True)
class SubproblemSolution:
    """Primal solution of one subproblem in physical units, with solver diagnostics."""

    status: str
    x: FloatArray
    """Translational states (N+1, 6): rho (m), rho_dot (m/s), LVLH."""
    v: FloatArray
    """Thrust forces (N, 3), LVLH, N."""
    xa: FloatArray | None
    """Servicer attitude states (N+1, 7), or None."""
    m: FloatArray | None
    """Body torques (N, 3), N m, or None."""
    virtual_control: FloatArray | None
    """Virtual control on the attitude dynamics (N, 7), physical units."""
    keepout_slack_m: FloatArray | None
    terminal_slack: FloatArray
    """Terminal residual slack: position (m) then velocity (m/s), shape (6,)."""
    cost_total: float
    """Optimal value of the whole subproblem objective (trust-region terms included)."""
    cost: float
    """Thrust plus torque cost of the solution (the problem's own cost), physical units."""
    penalty_l1: float
    """Sum of the scaled exact-penalty slacks (virtual control, keep-out, terminal)."""
    solve_time_s: float
    """Wall time of the cvxpy solve call (parameter canonicalization included), s."""
    iterations: int


def _mul_rows(P: list[cp.Parameter], X: cp.Expression) -> cp.Expression:
    """Row-wise matrix-vector products ``out[k] = M_k @ X[k]`` with ``P[j][k, :] = M_k[:, j]``."""
    return sum(cp.multiply(P[j], X[:, j : j + 1]) for j in range(len(P)))


def _set_rows(P: list[cp.Parameter], M: FloatArray) -> None:
    for j, pj in enumerate(P):
        pj.value = M[:, :, j]


class ConvexSubproblem:
    """The convex subproblem, compiled once; :meth:`update` assigns data, :meth:`solve` solves."""

    def __init__(self, spec: SubproblemSpec, scaling: Scaling | None = None) -> None:
        self.spec = spec
        self.scaling = scaling or Scaling()
        N = spec.n_intervals
        S = self.scaling
        self._St = S.translation
        self._Sa = S.attitude

        X = cp.Variable((N + 1, 6), name="x")
        V = cp.Variable((N, 3), name="v")
        self._X, self._V = X, V
        p: dict[str, Any] = {}
        self._p = p
        p["x0"] = cp.Parameter(6, name="x0")
        p["Ad"] = [cp.Parameter((N, 6)) for _ in range(6)]
        p["Bd"] = [cp.Parameter((N, 6)) for _ in range(3)]
        p["sqrt_wv"] = cp.Parameter((N, 1), nonneg=True)
        p["wv"] = cp.Parameter((N, 1), nonneg=True)
        p["penalty"] = cp.Parameter(nonneg=True)
        p["w_tr"] = cp.Parameter(nonneg=True)
        p["vbound"] = cp.Parameter(nonneg=True)
        p["lin_x"] = cp.Parameter((N + 1, 6))
        p["lin_v"] = cp.Parameter((N, 3))
        cons: list[cp.Constraint] = [X[0] == p["x0"], X[1:] == _mul_rows(p["Ad"], X[:-1])
                                     + _mul_rows(p["Bd"], V)]
        if spec.thrust_box == "rotated":
            p["Rs"] = [cp.Parameter((N, 3)) for _ in range(3)]
            p["Re"] = [cp.Parameter((N, 3)) for _ in range(3)]
            for key in ("Rs", "Re"):
                body = _mul_rows(p[key], V)
                cons += [body <= p["vbound"], body >= -p["vbound"]]
        else:
            cons += [V <= p["vbound"], V >= -p["vbound"]]

        if spec.thrust_cost == "quadratic":
            thrust = cp.sum_squares(cp.multiply(p["sqrt_wv"], V))
        elif spec.thrust_cost == "l2":
            thrust = cp.sum(cp.multiply(p["wv"][:, 0], cp.norm(V, 2, axis=1)))
        else:
            thrust = cp.sum(cp.multiply(p["wv"], cp.abs(V)))
        self._thrust_cost = thrust
        penalty_terms: list[cp.Expression] = []
        trust = p["w_tr"] * (cp.sum_squares(X[1:, :3]) + cp.sum_squares(V)) - cp.sum(
            cp.multiply(p["lin_x"][1:, :3], X[1:, :3])
        ) - cp.sum(cp.multiply(p["lin_v"], V))
        objective = thrust + trust

        if spec.keepout:
            s_nodes = cp.Variable(N + 1, nonneg=True, name="s_nodes")
            s_mid = cp.Variable(N, nonneg=True, name="s_mid")
            self._s = (s_nodes, s_mid)
            p["r"] = cp.Parameter(name="r")
            p["n_nodes"] = cp.Parameter((N + 1, 3))
            p["g_mid_x"] = cp.Parameter((N, 6))
            p["g_mid_v"] = cp.Parameter((N, 3))
            cons += [
                cp.sum(cp.multiply(p["n_nodes"], X[:, :3]), axis=1) >= p["r"] - s_nodes,
                cp.sum(cp.multiply(p["g_mid_x"], X[:-1]), axis=1)
                + cp.sum(cp.multiply(p["g_mid_v"], V), axis=1)
                >= p["r"] - s_mid,
            ]
            penalty_terms += [cp.sum(s_nodes), cp.sum(s_mid)]

        E = cp.Variable(6, name="e_terminal")
        self._E = E
        penalty_terms.append(cp.norm1(E))
        if spec.attitude:
            XA = cp.Variable((N + 1, 7), name="xa")
            if spec.virtual_control:
                self._NU = cp.Variable((N, 7), name="nu")
            M = cp.Variable((N, 3), name="m")
            self._XA, self._M = XA, M
            p["xa0"] = cp.Parameter(7)
            p["Aa"] = [cp.Parameter((N, 7)) for _ in range(7)]
            p["Ba"] = [cp.Parameter((N, 7)) for _ in range(3)]
            p["ca"] = cp.Parameter((N, 7))
            p["sqrt_wm"] = cp.Parameter((N, 1), nonneg=True)
            p["mbound"] = cp.Parameter(nonneg=True)
            p["lin_xa"] = cp.Parameter((N + 1, 7))
            p["lin_m"] = cp.Parameter((N, 3))
            cons += [
                XA[0] == p["xa0"],
                XA[1:] == _mul_rows(p["Aa"], XA[:-1]) + _mul_rows(p["Ba"], M) + p["ca"]
                + (self._NU if spec.virtual_control else 0.0),
                M <= p["mbound"],
                M >= -p["mbound"],
            ]
            self._torque_cost = cp.sum_squares(cp.multiply(p["sqrt_wm"], M))
            objective = objective + self._torque_cost + p["w_tr"] * (
                cp.sum_squares(XA[1:]) + cp.sum_squares(M)
            ) - cp.sum(cp.multiply(p["lin_xa"][1:], XA[1:])) - cp.sum(cp.multiply(p["lin_m"], M))
            if spec.virtual_control:
                penalty_terms.append(cp.sum(cp.abs(self._NU)))
        if spec.terminal == "docking":
            if not spec.attitude:
                raise ValueError("terminal='docking' needs the attitude states (attitude=True)")
            p["Fp"] = cp.Parameter((3, 4))
            p["cp"] = cp.Parameter(3)
            p["Gq"] = cp.Parameter((3, 4))
            p["Gw"] = cp.Parameter((3, 3))
            p["cv"] = cp.Parameter(3)
            cons += [
                X[N, :3] + p["Fp"] @ self._XA[N, 3:] + p["cp"] == E[:3],
                X[N, 3:] + p["Gq"] @ self._XA[N, 3:] + p["Gw"] @ self._XA[N, :3] + p["cv"]
                == E[3:],
            ]
        else:
            p["xf"] = cp.Parameter(6)
            cons.append(X[N] - p["xf"] == E)
        objective = objective + p["penalty"] * sum(penalty_terms)
        self.problem = cp.Problem(cp.Minimize(objective), cons)

    # ------------------------------------------------------------------------------
    def is_dpp(self) -> bool:
        """Whether the problem is DPP-compliant (parameters enter affinely: fast re-solves)."""
        return bool(self.problem.is_dcp(dpp=True))

    def update(self, d: SubproblemData) -> None:
        """Assign parameter values from physical data (scaling applied here)."""
        p, St, Sa, S = self._p, self._St, self._Sa, self.scaling
        vmax = d.max_thrust_N
        fs, ts = S.force_N, S.torque_Nm
        p["vbound"].value = vmax / fs
        p["x0"].value = d.x0 / St
        _set_rows(p["Ad"], d.Ad * St[None, None, :] / St[None, :, None])
        _set_rows(p["Bd"], d.Bd * fs / St[None, :, None])
        p["sqrt_wv"].value = np.sqrt(d.w_thrust * fs**2)[:, None]
        p["wv"].value = (d.w_thrust * fs)[:, None]
        p["penalty"].value = d.penalty
        w_tr = d.w_trust
        p["w_tr"].value = w_tr
        p["lin_x"].value = 2.0 * w_tr * d.ref_x / St
        p["lin_v"].value = 2.0 * w_tr * d.ref_v / fs
        if self.spec.thrust_box == "rotated":
            assert d.R_start is not None and d.R_end is not None
            # body = R^T v  ->  row-wise matrix M_k = R_k^T
            _set_rows(p["Rs"], np.swapaxes(d.R_start, 1, 2))
            _set_rows(p["Re"], np.swapaxes(d.R_end, 1, 2))
        if self.spec.keepout:
            assert d.normal_nodes is not None and d.normal_mid is not None
            r_scale = S.position_m
            p["r"].value = d.keepout_m / r_scale
            p["n_nodes"].value = d.normal_nodes
            gx = np.einsum("ki,kij->kj", d.normal_mid, d.Ad_half[:, :3, :]) * St / r_scale
            gv = np.einsum("ki,kij->kj", d.normal_mid, d.Bd_half[:, :3, :]) * fs / r_scale
            p["g_mid_x"].value = gx
            p["g_mid_v"].value = gv
        if self.spec.attitude:
            assert d.xa0 is not None and d.Aa is not None and d.Ba is not None
            assert d.ca is not None and d.w_torque is not None
            assert d.ref_xa is not None and d.ref_m is not None
            p["mbound"].value = d.max_torque_Nm / ts
            p["xa0"].value = d.xa0 / Sa
            _set_rows(p["Aa"], d.Aa * Sa[None, None, :] / Sa[None, :, None])
            _set_rows(p["Ba"], d.Ba * ts / Sa[None, :, None])
            p["ca"].value = d.ca / Sa
            p["sqrt_wm"].value = np.sqrt(d.w_torque * ts**2)[:, None]
            p["lin_xa"].value = 2.0 * w_tr * d.ref_xa / Sa
            p["lin_m"].value = 2.0 * w_tr * d.ref_m / ts
        if self.spec.terminal == "docking":
            assert d.Fp is not None and d.cp is not None and d.Gq is not None
            assert d.Gw is not None and d.cv is not None
            sp, sv = S.position_m, S.velocity_mps
            p["Fp"].value = d.Fp / sp
            p["cp"].value = d.cp / sp
            p["Gq"].value = d.Gq / sv
            p["Gw"].value = d.Gw * S.rate_radps / sv
            p["cv"].value = d.cv / sv
        else:
            assert d.x_final is not None
            p["xf"].value = d.x_final / St

    def solve(self, settings: SolverSettings) -> SubproblemSolution:
        """Solve with the current parameter values (warm-started where the solver supports it).

        Raises
        ------
        SubproblemError
            If the solver raises or ends with a status other than optimal.
        """
        t0 = time.perf_counter()
        try:
            self.problem.solve(
                solver=settings.cvxpy_name, warm_start=True, **settings.cvxpy_options()
            )
        except cp.error.SolverError as exc:
            raise SubproblemError(f"{settings.name} failed: {exc}") from exc
        elapsed = time.perf_counter() - t0
        status = str(self.problem.status)
        if status not in ACCEPTED_STATUSES or self._X.value is None:
            raise SubproblemError(f"{settings.name} returned status {status!r}")
        S = self.scaling
        xa = m = nu = None
        if self.spec.attitude:
            xa = self._XA.value * self._Sa
            m = self._M.value * S.torque_Nm
            nu = self._NU.value * self._Sa if self.spec.virtual_control else None
        slack = None
        if self.spec.keepout:
            slack = np.concatenate([self._s[0].value, self._s[1].value]) * S.position_m
        e = self._E.value * (
            np.r_[[S.position_m] * 3, [S.velocity_mps] * 3]
            if self.spec.terminal == "docking" else self._St
        )
        stats = self.problem.solver_stats
        torque_cost = float(self._torque_cost.value) if self.spec.attitude else 0.0
        penalty_l1 = float(np.sum(np.abs(self._E.value)))
        if self.spec.attitude and self.spec.virtual_control:
            penalty_l1 += float(np.sum(np.abs(self._NU.value)))
        if self.spec.keepout:
            penalty_l1 += float(np.sum(self._s[0].value) + np.sum(self._s[1].value))
        return SubproblemSolution(
            status=status,
            x=self._X.value * self._St,
            v=self._V.value * S.force_N,
            xa=xa,
            m=m,
            virtual_control=nu,
            keepout_slack_m=slack,
            terminal_slack=e,
            cost_total=float(self.problem.value),
            cost=float(self._thrust_cost.value) + torque_cost,
            penalty_l1=penalty_l1,
            solve_time_s=elapsed,
            iterations=int(stats.num_iters or 0),
        )
