"""The convex subproblem's description shared by every block and backend: its structure
(:class:`SubproblemSpec`), units (:class:`Scaling`), data (:class:`SubproblemData`, physical SI
units), the typed result (:class:`SubproblemSolution`, :class:`SolveStatus`) and the cone
kinds a backend may accept (:class:`ConeKind`).

The problem itself -- variables, constraints and costs, block by block -- is written once in
:mod:`mpc_docking.opt.blocks`; the solvers behind it are :mod:`mpc_docking.opt.backends`.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, fields
from typing import Any, Literal, Protocol

import numpy as np
from numpy.typing import NDArray

from mpc_docking.errors import MpcDockingError

FloatArray = NDArray[np.float64]
ThrustCost = Literal["quadratic", "l2", "l1"]


class ConeKind(enum.Enum):
    """Kinds of constraint a backend may accept (:meth:`Backend.accepts`)."""

    ZERO = "zero"
    """Equality rows ``a.z = b``."""
    NONNEG = "nonneg"
    """One- or two-sided inequality rows ``l <= a.z <= u``."""
    SOC = "soc"
    """Second-order cones ``e_0 >= ||e_1:||`` of affine expressions ``e = G z + h``."""


class SolveStatus(enum.Enum):
    """Outcome of one backend solve."""

    OPTIMAL = "optimal"
    """Solved to the requested tolerances (an accurate solve: counts toward convergence)."""
    OPTIMAL_INACCURATE = "optimal_inaccurate"
    """A usable but inaccurate point (iteration cap with small residuals, "almost solved")."""
    INFEASIBLE = "infeasible"
    MAX_ITERATIONS = "max_iterations"
    FAILED = "failed"

    @property
    def usable(self) -> bool:
        """Whether the primal point is used."""
        return self in (SolveStatus.OPTIMAL, SolveStatus.OPTIMAL_INACCURATE)


CORRIDOR_PLANES = 8
"""Planes K of the polyhedral inner approximation of the approach corridor (OSQP)."""


def record_data(d: SubproblemData) -> dict[str, FloatArray]:
    """The fields of ``d`` that are set, as arrays (copies), keyed by field name."""
    return {f.name: np.array(getattr(d, f.name), dtype=float) for f in fields(d)
            if getattr(d, f.name) is not None}


def data_from_record(record: dict[str, FloatArray]) -> SubproblemData:
    """Inverse of :func:`record_data` (0-d arrays become floats)."""
    values: dict[str, Any] = {k: float(v) if np.ndim(v) == 0 else np.asarray(v, dtype=float)
                              for k, v in record.items()}
    return SubproblemData(**values)


class SubproblemError(MpcDockingError):
    """The convex solver failed or returned no usable solution."""


@dataclass(frozen=True)
class SubproblemSpec:
    """Structure of the convex subproblem (fixed when it is built)."""

    n_intervals: int
    attitude: bool = True
    """Include the servicer's attitude states and torque (6-DOF)."""
    thrust_box: Literal["rotated", "lvlh"] = "rotated"
    thrust_box_attitude: bool = True
    """With ``thrust_box="rotated"`` and ``attitude``: linearize the body-frame thrust in the
    attitude too (data ``Jq_start``, ``Jq_end``); False holds the reference rotation (the
    rows then have no quaternion columns and the data's Jacobians are not used).  The planner
    needs it (where the box is active, the SCP otherwise zig-zags between thrust and
    attitude: 50 iterations unconverged against 28 at tf = 249 s on the seed); the
    controller holds the rotation: its two real-time iterations per step gain little from
    it, the coupling made OSQP's iteration-capped solutions miss the keep-out margin
    (measured: a 0.75 mm keep-out violation on the default scenario), and without the
    quaternion columns the Clarabel step median fell from 20.9 ms to 15.7 ms."""
    thrust_turn: bool = True
    """With ``attitude``: the translation's input matrices depend on the attitude (the
    thrust held in the servicer's body axes over each interval while it turns,
    :func:`~mpc_docking.models.hcw.body_held_input`); the dynamics rows then hold the
    linearization of ``Bd_k(xa_k, m_k) v_k`` in the interval's initial attitude and torque
    (data ``Bd_attitude``; zeros where it is None: a thrust held in LVLH).  Without it the
    reference's ``Bd`` is frozen (its attitude sensitivity, O(w T) of an O(w T) correction,
    left out: the planner's SCP then converged to a plan whose translation missed its own
    attitude by 2.7e-4 m at docking on the paper case, N = 50)."""
    keepout: bool = True
    terminal: Literal["docking", "synchronized", "state"] = "docking"
    """``docking``: docking points meet in position and velocity (the paper); ``synchronized``:
    also the port frames mated and angular velocities equal; ``state``: a fixed final
    translational state (3-DOF rendezvous)."""
    thrust_cost: ThrustCost = "quadratic"
    virtual_control: bool = False
    """Add virtual control on the linearized attitude dynamics.  Not needed when every
    reference is a rollout of the nonlinear dynamics (zero defects) and the torque bound
    leaves the linear model controllable; needed when references may be infeasible."""
    corridor: bool = False
    """Approach corridor: a cone around the target's port axis at the nodes 1..N (data
    ``corridor_axis``, ``corridor_active``, ``corridor_tan``), a second-order cone for
    Clarabel and its polyhedral inner approximation for OSQP."""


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

    Translation: ``x0`` (6), ``Ad`` (N,6,6), ``Bd`` (N,6,3) for a force input (with
    ``Bd_attitude`` (N,6,10) its sensitivity to the interval's attitude and torque); midpoint
    matrices ``Ad_half``, ``Bd_half`` (N,6,6)/(N,6,3) for the keep-out check at mid-interval.
    Thrust: ``max_thrust_N`` (one bound for every body axis, or one per axis (3,));
    ``R_start``, ``R_end`` (N,3,3) body->LVLH at each interval's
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
    max_thrust_N: float | FloatArray
    w_thrust: FloatArray
    penalty: float
    w_trust: float
    ref_x: FloatArray
    ref_v: FloatArray
    R_start: FloatArray | None = None
    R_end: FloatArray | None = None
    Jq_start: FloatArray | None = None
    """``d(R^T v_ref)/dq`` (N,3,4) at each interval's start (``Jq_end``: end) node, N: the
    body-frame thrust linearized in the attitude too (None: the rotation held)."""
    Jq_end: FloatArray | None = None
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
    Bd_attitude: FloatArray | None = None
    """``d(Bd_k v_ref_k) / d[xa_k, m_k]`` (N,6,10) at the reference, (m, m/s) per (rad/s, -,
    N m): the body-held thrust's sensitivity to the attitude it turns with
    (``spec.thrust_turn``; None: the input matrices do not depend on it)."""
    Fa: FloatArray | None = None
    """Synchronized docking: ``Fa q_N + c_axis = 0`` (the port frames' relative-attitude
    error, 3x4, :mod:`mpc_docking.models.ports`) and
    ``Hq q_N + Hw w_N + c_rate = 0`` (angular velocities, rad/s)."""
    c_axis: FloatArray | None = None
    Hq: FloatArray | None = None
    Hw: FloatArray | None = None
    c_rate: FloatArray | None = None
    corridor_axis: FloatArray | None = None
    """Approach corridor: the target's port axis at the nodes (N+1,3), unit, LVLH; the
    activation weights ``corridor_active`` (N+1,) in {0, 1} and ``tan(alpha)``."""
    corridor_active: FloatArray | None = None
    corridor_tan: float = 0.0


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
    corridor_slack_m: FloatArray | None = None
    """Corridor slacks at the nodes 1..N (N,), m, or None."""


def corridor_planes(u: FloatArray, active: FloatArray, tan: float) -> FloatArray:
    """Normals ``h_j = a_k (b_j - tan(alpha) cos(pi/K) u_k)`` of the K =
    :data:`CORRIDOR_PLANES` planes ``h_j . rho <= 0`` of the corridor's polyhedral inner
    approximation (the inscribed regular K-gon of the cone's cross-section), for the unit
    port axes ``u`` (N, 3) and activation weights ``active`` (N,); shape (K, N, 3)."""
    # an orthonormal basis (e1, e2) of the plane orthogonal to u_k
    helper = np.where(np.abs(u[:, :1]) < 0.9, np.array([[1.0, 0.0, 0.0]]),
                      np.array([[0.0, 1.0, 0.0]]))
    e1 = np.cross(u, helper)
    e1 /= np.linalg.norm(e1, axis=1, keepdims=True)
    e2 = np.cross(u, e1)
    c = tan * np.cos(np.pi / CORRIDOR_PLANES)
    ang = 2.0 * np.pi * np.arange(CORRIDOR_PLANES) / CORRIDOR_PLANES
    out: FloatArray = active[None, :, None] * (
        np.cos(ang)[:, None, None] * e1 + np.sin(ang)[:, None, None] * e2 - c * u)
    return out


class Subproblem(Protocol):
    """What the SCP and the controllers use of a convex subproblem: the data of the next
    solve (:meth:`update`, physical units), :meth:`solve` and the variable scaling."""

    spec: SubproblemSpec
    scaling: Scaling
    recorder: list[dict[str, FloatArray]] | None

    def update(self, d: SubproblemData) -> None: ...

    def solve(self, settings: Any) -> SubproblemSolution: ...
