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
* terminal:     docking points matched in position and velocity (linearized in ``q_N, w_N``),
  optionally also the port axes antiparallel, ``R(q_N) d_S/|d_S| + R_T d_T/|d_T| = 0``, and the
  angular velocities equal, ``R(q_N) w_N = R_T w_T`` (synchronized docking, reference-frame
  components); or a fixed final translational state; each up to the slack ``e``.

Cost
----
``sum_k wv_k ||v_k||^2`` (``thrust_cost="quadratic"``), ``sum_k wv_k ||v_k||_2``
(``"l2"``, an SOCP) or ``sum_k wv_k ||v_k||_1`` (``"l1"``); ``+ sum_k wm_k ||m_k||^2``;
exact penalties ``lambda (||nu||_1 + ||s||_1 + ||e||_1)``; and a quadratic trust-region
penalty ``w_tr ||z - z_ref||^2`` on all scaled variables (penalized trust region).

The decision variables are the deviations ``dz = z - z_ref`` from the reference, and every
reference-dependent product is folded into a Parameter computed in numpy: the problem stays
DPP and the trust-region penalty is a constant-free ``w_tr ||dz||^2`` (the expanded form
``w ||z||^2 - 2 w z_ref . z`` drops a constant ``w ||z_ref||^2`` that can exceed the cost by
orders of magnitude and cost the solver its absolute accuracy).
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
    terminal: Literal["docking", "synchronized", "state"] = "docking"
    """``docking``: docking points meet in position and velocity (the paper); ``synchronized``:
    also port axes antiparallel and angular velocities equal; ``state``: a fixed final
    translational state (3-DOF rendezvous)."""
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
    Fa: FloatArray | None = None
    """Synchronized docking: ``Fa q_N + c_axis = 0`` (port axes, 3x4) and
    ``Hq q_N + Hw w_N + c_rate = 0`` (angular velocities, rad/s)."""
    c_axis: FloatArray | None = None
    Hq: FloatArray | None = None
    Hw: FloatArray | None = None
    c_rate: FloatArray | None = None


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
    """Terminal residual slack: position (m) then velocity (m/s), shape (6,); synchronized
    docking appends the port-axis (unit-vector) and angular-velocity (rad/s) slacks (12,)."""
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
        self._St = self.scaling.translation
        self._Sa = self.scaling.attitude
        p: dict[str, Any] = {}
        self._p = p

        def par(name: str, shape: tuple[int, ...] = (), **kw: Any) -> Any:
            p[name] = cp.Parameter(shape, name=name, **kw)
            return p[name]

        def cols(name: str, n: int, width: int) -> list[Any]:
            p[name] = [cp.Parameter((N, width), name=f"{name}{j}") for j in range(n)]
            return list(p[name])

        DX = cp.Variable((N + 1, 6), name="dx")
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
                cons += [body <= vb, body >= -vb]
        else:
            cons += [DV <= par("hi_v", (N, 3)), DV >= par("lo_v", (N, 3))]

        # costs of z = z_ref + dz with parameters entering affinely (DPP):
        # sum w ||z||^2 = sum w ||dz||^2 + 2 w z_ref . dz + const;  w ||z|| = ||w z_ref + w dz||
        if spec.thrust_cost == "quadratic":
            thrust = (cp.sum_squares(cp.multiply(par("sqrt_wv", (N, 1), nonneg=True), DV))
                      + cp.sum(cp.multiply(par("lin_v", (N, 3)), DV)) + par("const_v"))
        elif spec.thrust_cost == "l2":
            wv = par("wv", (N, 1), nonneg=True)
            thrust = cp.sum(cp.norm(par("wref_v", (N, 3)) + cp.multiply(wv, DV), 2, axis=1))
        else:
            wv = par("wv", (N, 1), nonneg=True)
            thrust = cp.sum(cp.abs(par("wref_v", (N, 3)) + cp.multiply(wv, DV)))
        self._thrust_cost = thrust
        w_tr = par("w_tr", nonneg=True)
        objective = thrust + w_tr * (cp.sum_squares(DX[1:, :3]) + cp.sum_squares(DV))
        penalty_terms: list[cp.Expression] = []

        if spec.keepout:
            s_nodes = cp.Variable(N + 1, nonneg=True, name="s_nodes")
            s_mid = cp.Variable(N, nonneg=True, name="s_mid")
            self._s = (s_nodes, s_mid)
            r = par("r")
            cons += [
                cp.sum(cp.multiply(par("n_nodes", (N + 1, 3)), DX[:, :3]), axis=1)
                + par("k_nodes", (N + 1,)) >= r - s_nodes,
                cp.sum(cp.multiply(par("g_mid_x", (N, 6)), DX[:-1]), axis=1)
                + cp.sum(cp.multiply(par("g_mid_v", (N, 3)), DV), axis=1)
                + par("k_mid", (N,)) >= r - s_mid,
            ]
            penalty_terms += [cp.sum(s_nodes), cp.sum(s_mid)]

        E = cp.Variable(6, name="e_terminal")
        self._E = E
        penalty_terms.append(cp.norm1(E))
        if spec.attitude:
            DXA = cp.Variable((N + 1, 7), name="dxa")
            DM = cp.Variable((N, 3), name="dm")
            self._DXA, self._DM = DXA, DM
            dyn = (_mul_rows(cols("Aa", 7, 7), DXA[:-1]) + _mul_rows(cols("Ba", 3, 7), DM)
                   + par("c_att", (N, 7)))
            if spec.virtual_control:
                self._NU = cp.Variable((N, 7), name="nu")
                dyn = dyn + self._NU
                penalty_terms.append(cp.sum(cp.abs(self._NU)))
            cons += [
                DXA[0] == par("dxa0", (7,)),
                DXA[1:] == dyn,
                DM <= par("hi_m", (N, 3)),
                DM >= par("lo_m", (N, 3)),
            ]
            self._torque_cost = (
                cp.sum_squares(cp.multiply(par("sqrt_wm", (N, 1), nonneg=True), DM))
                + cp.sum(cp.multiply(par("lin_m", (N, 3)), DM)) + par("const_m")
            )
            objective = objective + self._torque_cost + w_tr * (
                cp.sum_squares(DXA[1:]) + cp.sum_squares(DM)
            )
        if spec.terminal in ("docking", "synchronized"):
            if not spec.attitude:
                raise ValueError(f"terminal={spec.terminal!r} needs the attitude states")
            cons += [
                DX[N, :3] + par("Fp", (3, 4)) @ DXA[N, 3:] + par("cp", (3,)) == E[:3],
                DX[N, 3:] + par("Gq", (3, 4)) @ DXA[N, 3:] + par("Gw", (3, 3)) @ DXA[N, :3]
                + par("cv", (3,)) == E[3:],
            ]
            if spec.terminal == "synchronized":
                E2 = cp.Variable(6, name="e_sync")
                self._E2 = E2
                penalty_terms.append(cp.norm1(E2))
                cons += [
                    par("Fa", (3, 4)) @ DXA[N, 3:] + par("c_axis", (3,)) == E2[:3],
                    par("Hq", (3, 4)) @ DXA[N, 3:] + par("Hw", (3, 3)) @ DXA[N, :3]
                    + par("c_rate", (3,)) == E2[3:],
                ]
        else:
            cons.append(DX[N] + par("c_final", (6,)) == E)
        objective = objective + par("penalty", nonneg=True) * sum(penalty_terms)
        self.problem = cp.Problem(cp.Minimize(objective), cons)

    # ------------------------------------------------------------------------------
    def is_dpp(self) -> bool:
        """Whether the problem is DPP-compliant (parameters enter affinely: fast re-solves)."""
        return bool(self.problem.is_dcp(dpp=True))

    def update(self, d: SubproblemData) -> None:
        """Assign parameter values from physical data (scaling applied here)."""
        p, St, Sa, S, spec = self._p, self._St, self._Sa, self.scaling, self.spec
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
            for key, R in (("Rs", d.R_start), ("Re", d.R_end)):
                RT = np.swapaxes(R, 1, 2)  # body = R^T v: row-wise matrix M_k = R_k^T
                _set_rows(p[key], RT)
                p[f"b_{key}"].value = np.einsum("kij,kj->ki", RT, rv)
        else:
            p["hi_v"].value = vb - rv
            p["lo_v"].value = -vb - rv
        w2 = d.w_thrust * fs**2
        if spec.thrust_cost == "quadratic":
            p["sqrt_wv"].value = np.sqrt(w2)[:, None]
            p["lin_v"].value = 2.0 * w2[:, None] * rv
            p["const_v"].value = float(w2 @ np.sum(rv**2, axis=1))
        else:
            p["wv"].value = (d.w_thrust * fs)[:, None]
            p["wref_v"].value = (d.w_thrust * fs)[:, None] * rv
        p["w_tr"].value = d.w_trust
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
            p["sqrt_wm"].value = np.sqrt(wm2)[:, None]
            p["lin_m"].value = 2.0 * wm2[:, None] * rm
            p["const_m"].value = float(wm2 @ np.sum(rm**2, axis=1))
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
        if status not in ACCEPTED_STATUSES or self._DX.value is None:
            raise SubproblemError(f"{settings.name} returned status {status!r}")
        S = self.scaling
        xa = m = nu = None
        penalty_l1 = float(np.sum(np.abs(self._E.value)))
        if self.spec.attitude:
            xa = (self._ref[2] + self._DXA.value) * self._Sa
            m = (self._ref[3] + self._DM.value) * S.torque_Nm
            if self.spec.virtual_control:
                nu = self._NU.value * self._Sa
                penalty_l1 += float(np.sum(np.abs(self._NU.value)))
        slack = None
        if self.spec.keepout:
            slack = np.concatenate([self._s[0].value, self._s[1].value]) * S.position_m
            penalty_l1 += float(np.sum(self._s[0].value) + np.sum(self._s[1].value))
        e = self._E.value * (
            self._St if self.spec.terminal == "state"
            else np.r_[[S.position_m] * 3, [S.velocity_mps] * 3]
        )
        if self.spec.terminal == "synchronized":
            e2 = self._E2.value
            penalty_l1 += float(np.sum(np.abs(e2)))
            e = np.concatenate([e, e2[:3], e2[3:] * S.rate_radps])
        torque_cost = float(self._torque_cost.value) if self.spec.attitude else 0.0
        stats = self.problem.solver_stats
        return SubproblemSolution(
            status=status,
            x=(self._ref[0] + self._DX.value) * self._St,
            v=(self._ref[1] + self._DV.value) * S.force_N,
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
