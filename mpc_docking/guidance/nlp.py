"""Independent NLP transcription of the docking problem, solved by IPOPT through CasADi.

This module cross-checks the successive-convexification planner
(:class:`mpc_docking.guidance.planner.Planner`): it solves the *same* discretization of the 6-DOF
tumbling-target docking problem of Michael et al. (2013) as one nonlinear program, with an
interior-point method and the exact Hessian of the Lagrangian (CasADi algorithmic
differentiation), instead of a sequence of convex subproblems.  Agreement of the two local
optima (cost, controls) on the same grid is evidence that the planner converges to a true
KKT point of the discretized problem, not to an artefact of its convexification.

Discretization (identical to the planner's)
-------------------------------------------
* ``N`` equal intervals on ``[0, tf]``: nodes ``t_k = k dt``, ``dt = tf / N`` (s).
* Controls held constant on each interval (ZOH): LVLH thrust force ``v_k`` (N) and servicer
  body torque ``m_k`` (N m), ``k = 0..N-1``.
* Translation ``x = [rho (m), rho_dot (m/s)]`` in the target's LVLH frame:
  ``x_{k+1} = Ad x_k + Bd v_k`` with the exact ZOH HCW matrices
  (:func:`mpc_docking.models.hcw.hcw_discrete`); with ``model.thrust_held_in_body`` (the
  default) plus ``sum_j w_j Phi(dt - tau_j) B (C(t_k + tau_j) R(q(tau_j)) R(q_k)^T C_k^T - I)
  v_k``, the force held in the turning body axes at the Gauss-Legendre nodes of the interval
  with ``q(tau_j)`` the same RK4 over ``tau_j`` (as
  :meth:`mpc_docking.guidance.docking.DockingLinearizer.input_matrices`).
* Servicer attitude ``xa = [w (rad/s, body), q (scalar last)]``:
  ``xa_{k+1} = Phi_dt(xa_k, m_k)``, the classical RK4 flow of
  :func:`mpc_docking.models.attitude.attitude_rhs` with 2 substeps per interval (exactly
  :func:`mpc_docking.opt.discretization.rollout_attitude`).
* Terminal docking at ``tf`` against the predicted target port ``p_T``, ``v_T`` (LVLH):
  ``rho_N + C_N R(q_N) d_S = p_T`` and
  ``rho_dot_N + C_N R(q_N) (w_N x d_S) - omega_L x (C_N R(q_N) d_S) = v_T``,
  with ``C(t)`` the attitude-reference -> LVLH rotation and ``omega_L`` the LVLH rate
  (:mod:`mpc_docking.models.frames`).
* Synchronized docking (``synchronized=True``), in addition: the port frames mated and the
  angular velocities equal at ``tf``, in attitude-reference-frame components,
  ``E(q*) q_N = 0`` (the relative-attitude error of :mod:`mpc_docking.models.ports`, roll
  included, ``q*`` the mated attitude) and ``R(q_N) w_N / |q_N|^2 = R_T w_T`` (the attitude
  of ``q`` is that of ``q / |q|``, as in
  :meth:`mpc_docking.guidance.docking.DockingLinearizer._terminal`).
* Path constraints: body-axis thrust box at both ends of each interval,
  ``|(C_k R(q_k))^T v_k|_inf <= v_max`` and ``|(C_{k+1} R(q_{k+1}))^T v_k|_inf <= v_max``;
  torque box ``|m_k|_inf <= m_max``; keep-out ``||rho||^2 >= r^2`` at the nodes ``1..N`` and at
  the interval midpoints (exact half-step HCW flow from ``x_k`` under ``v_k``).
* Cost ``mu_tf tf + mu_v dt sum ||v_k||^2 + mu_m dt sum ||m_k||^2`` (as
  :meth:`mpc_docking.guidance.planner.Planner.plan_fixed_tf`).

Transcription: multiple shooting.  All node states and all controls are decision variables
(the initial node fixed by equal bounds, which IPOPT removes), and the dynamics are equality
constraints.  The constraints of one interval form a small CasADi SX function, mapped over
the N intervals in an MX graph, so building the NLP and its exact derivatives costs well
under a second even for N = 210.  Variables and constraints are scaled to order one by the
typical magnitudes of :class:`mpc_docking.opt.problem.Scaling`.  The quaternion norm is
*not* constrained: the RK4 flow conserves it only to truncation error, so a unit-norm
constraint would over-determine the discrete dynamics; the docking and box constraints use
``R(q)`` exactly as the planner does (the polynomial formula, applied to the RK4 quaternions
as they are).

CasADi is an optional dependency (``pip install mpc-docking[nlp]``); it is imported only
inside the functions, and :class:`CasadiUnavailableError` is raised when it is missing.
"""

from __future__ import annotations

import importlib
import time
from collections.abc import Mapping
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from mpc_docking.errors import MpcDockingError
from mpc_docking.guidance.docking import DockingModel, docking_model
from mpc_docking.models.attitude import attitude_rhs, rotation_matrix
from mpc_docking.models.frames import lvlh_from_reference, lvlh_rate
from mpc_docking.models.hcw import hcw_discrete, held_quadrature
from mpc_docking.models.ports import attitude_error_matrix
from mpc_docking.opt.problem import Scaling
from mpc_docking.opt.scp import Trajectory
from mpc_docking.scenario import Scenario
from mpc_docking.util.lazy import installed

FloatArray = NDArray[np.float64]

RK4_SUBSTEPS = 2
"""RK4 steps per interval of the attitude flow (as the planner's rollout)."""

DEFAULT_IPOPT_OPTIONS: Mapping[str, object] = {
    "print_level": 0,
    "sb": "yes",
    "tol": 1e-10,
    "constr_viol_tol": 1e-10,
    "max_iter": 3000,
    "mu_strategy": "adaptive",
}
"""IPOPT options used unless overridden (exact Hessian is IPOPT's default with CasADi)."""

WARM_START_IPOPT_OPTIONS: Mapping[str, object] = {
    "mu_strategy": "monotone",
    "mu_init": 1e-9,
    "bound_push": 1e-9,
    "bound_frac": 1e-9,
}
"""Options added by ``warm_start=True``: start the barrier parameter near its final value and
keep the initial point where it is, so that a start at (or very near) a local optimum is
refined by a few Newton steps instead of being pushed back into the interior (IPOPT's
default ``mu_init = 0.1`` makes a start at the optimum cost as many iterations as a cold
start).  Use them only for a start that is already feasible and nearly optimal."""

SYNC_RATE_SCALE_RADPS = 0.01
"""Scale of the synchronized rate-matching rows, rad/s (the controller's synchronized
``Scaling(rate_radps=0.01)``: the servicer spins up to the target's ~2-4 deg/s)."""

SUCCESS_STATUSES = ("Solve_Succeeded", "Solved_To_Acceptable_Level")
"""IPOPT return statuses counted as success (the acceptable level is IPOPT's own)."""


class CasadiUnavailableError(MpcDockingError, ImportError):
    """CasADi (the optional ``nlp`` dependency) is not installed."""


@dataclass(frozen=True)
class NlpResult:
    """Outcome of :func:`solve_docking_nlp`.

    Attributes
    ----------
    status : str
        IPOPT's return status, e.g. ``"Solve_Succeeded"``.
    success : bool
        ``status`` is one of :data:`SUCCESS_STATUSES`.
    cost : float
        ``mu_tf tf + mu_v cost_thrust + mu_m cost_torque`` at the solution.
    cost_thrust : float
        ``dt sum ||v_k||^2``, N^2 s.
    cost_torque : float
        ``dt sum ||m_k||^2``, N^2 m^2 s.
    trajectory : Trajectory
        Node states and controls of the solution (physical units; LVLH translation and
        thrust, body rates and torques, scalar-last quaternions).
    iterations : int
        IPOPT iterations.
    wall_time_s : float
        Total wall time of the call (model, CasADi graph and derivative construction,
        solve, post-processing), s.
    solve_time_s : float
        Wall time of the IPOPT solve alone, s.
    max_violation : float
        Largest constraint violation at the solution, recomputed with numpy from the model
        functions (see :func:`docking_violation`); physical units (m, m/s, N, N m, rad/s).
    tf_s : float
        Final time, s.
    """

    status: str
    success: bool
    cost: float
    cost_thrust: float
    cost_torque: float
    trajectory: Trajectory
    iterations: int
    wall_time_s: float
    solve_time_s: float
    max_violation: float
    tf_s: float


def casadi_available() -> bool:
    """Whether CasADi can be imported (the optional ``nlp`` dependency)."""
    return installed("casadi")


def _casadi() -> Any:
    try:
        return importlib.import_module("casadi")
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise CasadiUnavailableError(
            "the NLP cross-check needs CasADi: pip install 'mpc-docking[nlp]' (casadi>=3.6)"
        ) from exc


# ------------------------------------------------------------------------------------------
# numpy evaluation of the discretization (independent of the CasADi graph)


def _held_nodes(model: DockingModel, dt: float
                ) -> list[tuple[float, float, FloatArray, FloatArray]]:
    """The body-held thrust's quadrature on an interval of ``dt`` s: per Gauss-Legendre node
    ``(tau_j, w_j, Phi(dt - tau_j) B (6, 3), C(tau_j) (3, 3))`` (``C(t_k + tau) =
    C(tau) C(t_k)``: the reference frame turns about one axis); none when the model holds
    the thrust in LVLH."""
    if not model.thrust_held_in_body:
        return []
    tau, w, G = held_quadrature(model.mean_motion, model.mass_kg, np.array([dt]))
    C = lvlh_from_reference(tau[0], model.mean_motion, model.attitude_frame)
    return [(float(tau[0, j]), float(w[0, j]), G[0, j], C[j]) for j in range(tau.shape[1])]


def _held_impulse(model: DockingModel, dt: float, C: FloatArray, xa: FloatArray,
                  v: FloatArray, m: FloatArray) -> FloatArray:
    """``sum_j w_j Phi(dt - tau_j) B (turn_j - I) v_k`` of every interval (N, 6): what the
    body-held thrust adds to ``Bd v_k`` (``C`` (N, 3, 3) at the interval starts, ``xa`` the
    start nodes (N, 7))."""
    out = np.zeros((v.shape[0], 6))
    R0 = C @ rotation_matrix(xa[:, 3:])
    body = np.einsum("kji,kj->ki", R0, v)
    for tau, w, G, Ct in _held_nodes(model, dt):
        qj = _rk4_flow(xa, m, tau, model.inertia_servicer)[:, 3:]
        F = np.einsum("ij,kjl,kl->ki", Ct, C @ rotation_matrix(qj), body)
        out += w * (F - v) @ G.T
    return out


def _rk4_flow(xa: FloatArray, m: FloatArray, dt: float, inertia: FloatArray) -> FloatArray:
    """RK4 flow of every interval from its own start node, shape (N, 7)."""
    x = np.array(xa, dtype=float)
    h = dt / RK4_SUBSTEPS
    for _ in range(RK4_SUBSTEPS):
        k1 = attitude_rhs(x, inertia, m)
        k2 = attitude_rhs(x + 0.5 * h * k1, inertia, m)
        k3 = attitude_rhs(x + 0.5 * h * k2, inertia, m)
        k4 = attitude_rhs(x + h * k3, inertia, m)
        x = x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    return x


@dataclass(frozen=True)
class Violations:
    """Largest violation of each constraint group (physical units, non-negative).

    Attributes
    ----------
    initial : float
        ``max |x_0 - x0|, |xa_0 - xa0|`` (m, m/s, rad/s, -).
    translation : float
        HCW defects ``max |x_{k+1} - Ad x_k - Bd v_k|`` (m, m/s).
    attitude : float
        RK4 defects ``max |xa_{k+1} - Phi(xa_k, m_k)|`` (rad/s, -).
    terminal_position : float
        ``max |rho_N + C_N R(q_N) d_S - p_T|``, m.
    terminal_velocity : float
        ``max |rho_dot_N + C_N R(q_N)(w_N x d_S) - omega_L x C_N R(q_N) d_S - v_T|``, m/s.
    thrust_box : float
        Excess of the body-axis thrust over ``v_max`` at either end of an interval, N.
    torque_box : float
        Excess of ``|m_k|_inf`` over ``m_max``, N m.
    keepout : float
        Deficit ``r - ||rho||`` at the nodes 1..N and the interval midpoints, m.
    terminal_axis : float
        Synchronized only (else 0): ``max |E(q*) q_N|``, the relative-attitude error of the
        mated port frames (rad, :mod:`mpc_docking.models.ports`; roll included).
    terminal_rate : float
        Synchronized only (else 0): ``max |R(q_N) w_N / |q_N|^2 - R_T w_T|``, rad/s.
    """

    initial: float
    translation: float
    attitude: float
    terminal_position: float
    terminal_velocity: float
    thrust_box: float
    torque_box: float
    keepout: float
    terminal_axis: float = 0.0
    terminal_rate: float = 0.0

    @property
    def max(self) -> float:
        """The largest of all groups."""
        return max(self.initial, self.translation, self.attitude, self.terminal_position,
                   self.terminal_velocity, self.thrust_box, self.torque_box, self.keepout,
                   self.terminal_axis, self.terminal_rate)


def synchronization_targets(model: DockingModel, tf: float) -> tuple[FloatArray, FloatArray]:
    """The relative-attitude error matrix ``E(q*)`` (3, 4) of the servicer's mated attitude
    ``q*`` (:mod:`mpc_docking.models.ports`; the condition ``E q_N = 0``) and the target's
    angular velocity ``R_T w_T`` (rad/s) at ``tf``, attitude-reference-frame components."""
    target = model.predict_target(np.array([0.0, tf]))
    R_T = rotation_matrix(target.quaternion[-1])
    E = attitude_error_matrix(model.mated_attitude(target.quaternion[-1]))
    return E, R_T @ target.rate_body[-1]


def docking_violation(
    model: DockingModel, n_intervals: int, tf: float, trajectory: Trajectory,
    *, synchronized: bool = False,
) -> Violations:
    """Constraint violations of a trajectory on the planner's discretization (numpy only).

    Parameters
    ----------
    model : DockingModel
        The docking problem.
    n_intervals : int
        Number of equal intervals N.
    tf : float
        Final time, s.
    trajectory : Trajectory
        Node states ``x`` (N+1, 6) and ``xa`` (N+1, 7), controls ``v`` (N, 3) LVLH, N and
        ``m`` (N, 3) body, N m.
    synchronized : bool
        Also the synchronization conditions (port frames mated, rates equal).

    Returns
    -------
    Violations
        Per-group maxima; ``.max`` is the overall largest violation.
    """
    N, tr = n_intervals, trajectory
    if tr.xa is None or tr.m is None:
        raise ValueError("the docking trajectory needs attitude states xa and torques m")
    dt = tf / N
    t = np.linspace(0.0, tf, N + 1)
    Ad, Bd = hcw_discrete(model.mean_motion, model.mass_kg, dt)
    Ah, Bh = hcw_discrete(model.mean_motion, model.mass_kg, 0.5 * dt)
    x, v, xa, m = tr.x, tr.v, tr.xa, tr.m
    target = model.predict_target(np.array([0.0, tf]))
    C = lvlh_from_reference(t, model.mean_motion, model.attitude_frame)
    R = C @ rotation_matrix(xa[:, 3:])
    dS = model.port_servicer_body
    wl = lvlh_rate(model.mean_motion, model.attitude_frame)
    pS = R[-1] @ dS
    term_p = x[-1, :3] + pS - target.port_lvlh[-1]
    term_v = x[-1, 3:] + R[-1] @ np.cross(xa[-1, :3], dS) - np.cross(wl, pS) \
        - target.port_velocity_lvlh[-1]
    body = np.concatenate([np.einsum("kji,kj->ki", R[:-1], v),
                           np.einsum("kji,kj->ki", R[1:], v)])
    held = _held_impulse(model, dt, C[:-1], xa[:-1], v, m)
    mid = x[:-1] @ Ah[:3].T + v @ Bh[:3].T + _held_impulse(model, 0.5 * dt, C[:-1], xa[:-1],
                                                           v, m)[:, :3]
    radii = np.linalg.norm(np.vstack([x[1:, :3], mid]), axis=1)
    axis_err = rate_err = 0.0
    if synchronized:
        E, rate_T = synchronization_targets(model, tf)
        qN = xa[-1, 3:]
        RqN = rotation_matrix(qN) / float(qN @ qN)
        axis_err = float(np.max(np.abs(E @ qN)))
        rate_err = float(np.max(np.abs(RqN @ xa[-1, :3] - rate_T)))
    return Violations(
        initial=float(max(np.max(np.abs(x[0] - model.x0)),
                          np.max(np.abs(xa[0] - model.xa0_servicer)))),
        translation=float(np.max(np.abs(x[1:] - x[:-1] @ Ad.T - v @ Bd.T - held))),
        attitude=float(np.max(np.abs(xa[1:] - _rk4_flow(xa[:-1], m, dt,
                                                         model.inertia_servicer)))),
        terminal_position=float(np.max(np.abs(term_p))),
        terminal_velocity=float(np.max(np.abs(term_v))),
        thrust_box=float(max(0.0, np.max(np.abs(body)) - model.max_thrust_N)),
        torque_box=float(max(0.0, np.max(np.abs(m)) - model.max_torque_Nm)),
        keepout=float(max(0.0, np.max(model.keepout_m - radii))) if model.keepout_m > 0.0
        else 0.0,
        terminal_axis=axis_err,
        terminal_rate=rate_err,
    )


# ------------------------------------------------------------------------------------------
# CasADi transcription


def _rotation_sym(ca: Any, q: Any) -> Any:
    """R(q) of :func:`mpc_docking.models.attitude.rotation_matrix` for a symbolic 4-vector."""
    qi, qj, qk, ql = q[0], q[1], q[2], q[3]
    return ca.vertcat(
        ca.horzcat(qi**2 - qj**2 - qk**2 + ql**2, 2 * (qi * qj - qk * ql),
                   2 * (qi * qk + qj * ql)),
        ca.horzcat(2 * (qi * qj + qk * ql), -(qi**2) + qj**2 - qk**2 + ql**2,
                   2 * (qj * qk - qi * ql)),
        ca.horzcat(2 * (qi * qk - qj * ql), 2 * (qj * qk + qi * ql),
                   -(qi**2) - qj**2 + qk**2 + ql**2),
    )


def _attitude_step(ca: Any, inertia: FloatArray, dt: float) -> Any:
    """CasADi function ``(xa (7), m (3)) -> xa_next``: RK4 with 2 substeps over ``dt``."""
    J1, J2, J3 = (float(j) for j in inertia)
    xs = ca.SX.sym("xa", 7)
    ms = ca.SX.sym("m", 3)

    def f(x: Any) -> Any:
        w1, w2, w3, qi, qj, qk, ql = (x[i] for i in range(7))
        return ca.vertcat(
            (w2 * w3 * (J2 - J3) + ms[0]) / J1,
            (w1 * w3 * (J3 - J1) + ms[1]) / J2,
            (w1 * w2 * (J1 - J2) + ms[2]) / J3,
            0.5 * (w3 * qj - w2 * qk + w1 * ql),
            0.5 * (-w3 * qi + w1 * qk + w2 * ql),
            0.5 * (w2 * qi - w1 * qj + w3 * ql),
            0.5 * (-w1 * qi - w2 * qj - w3 * qk),
        )

    h = dt / RK4_SUBSTEPS
    x = xs
    for _ in range(RK4_SUBSTEPS):
        k1 = f(x)
        k2 = f(x + 0.5 * h * k1)
        k3 = f(x + 0.5 * h * k2)
        k4 = f(x + h * k3)
        x = x + (h / 6.0) * (k1 + 2 * k2 + 2 * k3 + k4)
    return ca.Function("attitude_step", [xs, ms], [x])


@dataclass(frozen=True)
class _Transcription:
    solver: Any
    lbx: FloatArray
    ubx: FloatArray
    lbg: FloatArray
    ubg: FloatArray
    scale: FloatArray
    """Physical value = scale * decision variable."""
    n_intervals: int

    def pack(self, traj: Trajectory) -> FloatArray:
        assert traj.xa is not None and traj.m is not None
        z = np.concatenate([traj.x.ravel(), traj.xa.ravel(), traj.v.ravel(), traj.m.ravel()])
        out: FloatArray = z / self.scale
        return out

    def unpack(self, z: FloatArray) -> Trajectory:
        N = self.n_intervals
        p = z * self.scale
        i1, i2, i3 = 6 * (N + 1), 13 * (N + 1), 13 * (N + 1) + 3 * N
        return Trajectory(
            x=p[:i1].reshape(N + 1, 6), xa=p[i1:i2].reshape(N + 1, 7),
            v=p[i2:i3].reshape(N, 3), m=p[i3:].reshape(N, 3),
        )


def _interval_function(
    ca: Any, model: DockingModel, dt: float, S: Scaling, Ah: FloatArray, Bh: FloatArray,
    Ad: FloatArray, Bd: FloatArray,
) -> Any:
    """Scaled constraints of one interval, ``(x, xa, v, m, x1, xa1, C0, C1) -> g`` (21).

    Rows: HCW defect (6), RK4 attitude defect (7), body thrust at both ends / v_max (3 + 3),
    ``||rho_{k+1}||^2 / r^2`` and ``||rho_mid||^2 / r^2`` (2).  ``C0``, ``C1`` are the
    attitude-reference -> LVLH rotations at both ends, column-major (9 each).
    """
    step = _attitude_step(ca, model.inertia_servicer, dt)
    x, x1 = ca.SX.sym("x", 6), ca.SX.sym("x1", 6)
    xa, xa1 = ca.SX.sym("xa", 7), ca.SX.sym("xa1", 7)
    v, m = ca.SX.sym("v", 3), ca.SX.sym("m", 3)
    c0, c1 = ca.SX.sym("C0", 9), ca.SX.sym("C1", 9)
    R0 = ca.reshape(c0, 3, 3) @ _rotation_sym(ca, xa[3:])
    R1 = ca.reshape(c1, 3, 3) @ _rotation_sym(ca, xa1[3:])
    r2 = max(model.keepout_m, 1e-3) ** 2  # unused rows (r = 0) get a -inf lower bound
    body = R0.T @ v  # the body-held force (model.thrust_held_in_body)
    C0 = ca.reshape(c0, 3, 3)

    def held(span: float) -> Any:
        extra = ca.SX.zeros(6)
        for tau, w, G, Ct in _held_nodes(model, span):
            qj = _attitude_step(ca, model.inertia_servicer, tau)(xa, m)[3:]
            extra += w * ca.DM(G) @ (ca.DM(Ct) @ C0 @ _rotation_sym(ca, qj) @ body - v)
        return extra

    mid = ca.DM(Ah[:3]) @ x + ca.DM(Bh[:3]) @ v + held(0.5 * dt)[:3]
    g = ca.vertcat(
        (x1 - ca.DM(Ad) @ x - ca.DM(Bd) @ v - held(dt)) / ca.DM(S.translation),
        (xa1 - step(xa, m)) / ca.DM(S.attitude),
        R0.T @ v / model.max_thrust_N,
        R1.T @ v / model.max_thrust_N,
        ca.sumsqr(x1[:3]) / r2,
        ca.sumsqr(mid) / r2,
    )
    return ca.Function("interval", [x, xa, v, m, x1, xa1, c0, c1], [g])


def _transcribe(
    model: DockingModel, N: int, tf: float, options: Mapping[str, object],
    synchronized: bool = False,
) -> _Transcription:
    """Multiple-shooting NLP: per-interval constraints mapped over the grid (MX + map)."""
    ca = _casadi()
    S = Scaling()
    dt = tf / N
    t = np.linspace(0.0, tf, N + 1)
    Ad, Bd = hcw_discrete(model.mean_motion, model.mass_kg, dt)
    Ah, Bh = hcw_discrete(model.mean_motion, model.mass_kg, 0.5 * dt)
    C = lvlh_from_reference(t, model.mean_motion, model.attitude_frame)
    target = model.predict_target(np.array([0.0, tf]))
    p_T, v_T = target.port_lvlh[-1], target.port_velocity_lvlh[-1]
    dS = model.port_servicer_body
    wl = lvlh_rate(model.mean_motion, model.attitude_frame)
    mmax = model.max_torque_Nm

    sx, sa = S.translation, S.attitude
    scale = np.concatenate([np.tile(sx, N + 1), np.tile(sa, N + 1),
                            np.full(3 * N, S.force_N), np.full(3 * N, S.torque_Nm)])
    z = ca.MX.sym("z", scale.size)
    p = z * ca.DM(scale)
    i1, i2, i3 = 6 * (N + 1), 13 * (N + 1), 13 * (N + 1) + 3 * N
    X = ca.reshape(p[:i1], 6, N + 1)
    XA = ca.reshape(p[i1:i2], 7, N + 1)
    V = ca.reshape(p[i2:i3], 3, N)
    Mt = ca.reshape(p[i3:], 3, N)

    G = _interval_function(ca, model, dt, S, Ah, Bh, Ad, Bd).map(N)
    Cc = ca.DM(C.transpose(0, 2, 1).reshape(N + 1, 9).T)  # column-major C_k per column
    g_int = G(X[:, :-1], XA[:, :-1], V, Mt, X[:, 1:], XA[:, 1:], Cc[:, :-1], Cc[:, 1:])
    RN = ca.DM(C[-1]) @ _rotation_sym(ca, XA[3:, N])
    pS = RN @ ca.DM(dS)
    term_p = X[:3, N] + pS - ca.DM(p_T)
    term_v = (X[3:, N] + RN @ ca.cross(XA[:3, N], ca.DM(dS)) - ca.cross(ca.DM(wl), pS)
              - ca.DM(v_T))
    g = ca.vertcat(ca.vec(g_int), term_p / S.position_m, term_v / S.velocity_mps)
    n_term = 6
    if synchronized:
        E, rate_T = synchronization_targets(model, tf)
        qN = XA[3:, N]
        Rq = _rotation_sym(ca, qN) / ca.sumsqr(qN)
        term_a = ca.DM(E) @ qN
        term_w = Rq @ XA[:3, N] - ca.DM(rate_T)
        g = ca.vertcat(g, term_a, term_w / SYNC_RATE_SCALE_RADPS)
        n_term = 12
    keep_lb = 1.0 if model.keepout_m > 0.0 else -np.inf
    lb_k = np.r_[np.zeros(13), -np.ones(6), keep_lb, keep_lb]
    ub_k = np.r_[np.zeros(13), np.ones(6), np.inf, np.inf]
    lbg = np.r_[np.tile(lb_k, N), np.zeros(n_term)]
    ubg = np.r_[np.tile(ub_k, N), np.zeros(n_term)]
    cost = (model.mu_tf * tf + model.mu_v * dt * ca.sumsqr(V)
            + model.mu_m * dt * ca.sumsqr(Mt))

    lbx = np.full(scale.size, -np.inf)
    ubx = np.full(scale.size, np.inf)
    lbx[:6] = ubx[:6] = model.x0 / sx
    lbx[i1:i1 + 7] = ubx[i1:i1 + 7] = model.xa0_servicer / sa
    lbx[i3:], ubx[i3:] = -mmax / S.torque_Nm, mmax / S.torque_Nm

    ipopt = {**DEFAULT_IPOPT_OPTIONS, **options}
    solver = ca.nlpsol("docking_nlp", "ipopt", {"x": z, "f": cost, "g": g},
                       {"ipopt": ipopt, "print_time": False})
    return _Transcription(solver, lbx, ubx, lbg, ubg, scale, N)


def solve_docking_nlp(
    scenario: Scenario,
    n_intervals: int,
    tf: float,
    initial: Trajectory | None = None,
    *,
    warm_start: bool = False,
    ipopt_options: Mapping[str, object] | None = None,
    synchronized: bool = False,
    keepout_m: float | None = None,
) -> NlpResult:
    """Solve the planner's discretization of the docking problem with IPOPT.

    Parameters
    ----------
    scenario : Scenario
        A ``dof = 6`` docking scenario.
    n_intervals : int
        Number of equal intervals N.
    tf : float
        Fixed final time, s.
    initial : Trajectory, optional
        Initial point for IPOPT (node states and controls, physical units).  Default:
        :func:`mpc_docking.guidance.planner.fly_around_guess`, the planner's own initial guess.
        Its initial node is replaced by the scenario's initial state.
    warm_start : bool
        Add :data:`WARM_START_IPOPT_OPTIONS` (for ``initial`` at or near a local optimum,
        e.g. the planner's solution).
    ipopt_options : mapping, optional
        IPOPT options overriding :data:`DEFAULT_IPOPT_OPTIONS` (and the warm-start ones).
    synchronized : bool
        Synchronized docking: also the port frames mated (roll included) and angular
        velocities equal at tf.  The default initial point is then
        :func:`mpc_docking.guidance.synchronized.synchronized_guess` (the short way).
    keepout_m : float, optional
        The keep-out radius to constrain, m (default: the model's grown by the grid's
        margin, :func:`~mpc_docking.guidance.planner.constraint_model`); pass a plan's
        ``constraint_keepout_m`` to solve the problem that plan solved.

    Returns
    -------
    NlpResult

    Raises
    ------
    CasadiUnavailableError
        If CasADi is not installed.
    ValueError
        If the scenario is not a 6-DOF docking scenario, or the initial trajectory lacks
        attitude or has the wrong shape.
    """
    t0 = time.perf_counter()
    _casadi()  # fail early and clearly when CasADi is missing
    if n_intervals < 1 or not tf > 0.0:
        raise ValueError(f"need n_intervals >= 1 and tf > 0, got {n_intervals}, {tf}")
    model = _nlp_model(scenario, n_intervals, tf, keepout_m)
    N = n_intervals
    initial = _initial_point(model, N, tf, initial, synchronized)
    options = {**(WARM_START_IPOPT_OPTIONS if warm_start else {}), **(ipopt_options or {})}
    tr = _transcribe(model, N, tf, options, synchronized)
    z0 = np.clip(tr.pack(initial), tr.lbx, tr.ubx)
    t1 = time.perf_counter()
    sol = tr.solver(x0=z0, lbx=tr.lbx, ubx=tr.ubx, lbg=tr.lbg, ubg=tr.ubg)
    solve_time = time.perf_counter() - t1
    stats = tr.solver.stats()
    traj = tr.unpack(np.asarray(sol["x"], dtype=float).ravel())
    return _nlp_result(model, N, tf, traj, stats, synchronized=synchronized, t0=t0,
                       solve_time_s=solve_time)


def _nlp_model(scenario: Scenario, n_intervals: int, tf: float, keepout_m: float | None
               ) -> DockingModel:
    """The planner's problem: its keep-out sphere grown for the grid (the same
    discretization and constraints, so J/J_IPOPT compares like with like), or of radius
    ``keepout_m`` when given (the sphere a plan held, ``Plan.constraint_keepout_m``)."""
    from mpc_docking.guidance.planner import constraint_model

    model = constraint_model(docking_model(scenario), tf / n_intervals)
    if keepout_m is not None:  # the sphere a given plan held (Plan.constraint_keepout_m)
        model = replace(model, keepout_m=float(keepout_m))
    return model


def _initial_point(model: DockingModel, N: int, tf: float, initial: Trajectory | None,
                   synchronized: bool) -> Trajectory:
    """IPOPT's initial point: ``initial`` checked (attitude, torques, shapes), else the
    planner's guess (:func:`solve_docking_nlp`)."""
    if initial is None:
        if synchronized:
            from mpc_docking.guidance.synchronized import SyncStart, synchronized_guess

            t = np.linspace(0.0, tf, N + 1)
            initial = synchronized_guess(model, t, model.x0, model.xa0_servicer,
                                         model.predict_target(t), SyncStart(False))
        else:
            from mpc_docking.guidance.planner import fly_around_guess  # imports much more

            initial = fly_around_guess(model, N, tf)
    if initial.xa is None or initial.m is None:
        raise ValueError("the initial trajectory needs attitude states xa and torques m")
    shapes = (initial.x.shape, initial.xa.shape, initial.v.shape, initial.m.shape)
    if shapes != ((N + 1, 6), (N + 1, 7), (N, 3), (N, 3)):
        raise ValueError(f"initial trajectory shapes {shapes} do not match N = {N}")
    return initial


def _nlp_result(model: DockingModel, N: int, tf: float, traj: Trajectory,
                stats: Mapping[str, Any], *, synchronized: bool, t0: float,
                solve_time_s: float) -> NlpResult:
    """The result of IPOPT's solution ``traj`` (``stats``: IPOPT's statistics): its cost
    terms and its violation of the nonlinear problem; ``t0``: ``time.perf_counter()`` at
    the start of :func:`solve_docking_nlp`."""
    assert traj.m is not None
    dt = tf / N
    cost_v = float(dt * np.sum(traj.v**2))
    cost_m = float(dt * np.sum(traj.m**2))
    viol = docking_violation(model, N, tf, traj, synchronized=synchronized).max
    status = str(stats.get("return_status", "unknown"))
    return NlpResult(
        status=status,
        success=status in SUCCESS_STATUSES,
        cost=model.mu_tf * tf + model.mu_v * cost_v + model.mu_m * cost_m,
        cost_thrust=cost_v,
        cost_torque=cost_m,
        trajectory=traj,
        iterations=int(stats.get("iter_count", -1)),
        wall_time_s=time.perf_counter() - t0,
        solve_time_s=solve_time_s,
        max_violation=viol,
        tf_s=tf,
    )
