"""The 6-DOF docking model of Michael et al. (2013) and its convexification about a reference.

:class:`DockingModel` collects what the optimizers need from a scenario; :class:`DockingLinearizer`
turns a reference :class:`~mpc_docking.opt.scp.Trajectory` on a time grid into the data of
one convex subproblem (:class:`~mpc_docking.opt.problem.SubproblemData`):

* translation: exact HCW matrices per interval (closed-form CW solution), the input matrices
  those of a force held in the servicer's body axes as it turns along the reference attitude
  (:func:`~mpc_docking.models.hcw.body_held_input`, :meth:`DockingLinearizer.input_matrices`);
* attitude: the exact-discretization linearization of :mod:`mpc_docking.opt.discretization`;
* thrust box: the reference body->LVLH rotation ``C(t) R(q_ref)`` at both ends of each interval;
* keep-out: normals of the sphere at the reference nodes and interval midpoints;
* docking (paper's Sec. 2.4, plus the rotating-LVLH transport term in the inertial model):
  ``rho_N + C R(q_N) d_S - p_T(t_f) = 0`` and
  ``rho_dot_N + C R(q_N) (w_N x d_S) - omega_lvlh x C R(q_N) d_S - v_T(t_f) = 0``,
  linearized in ``(q_N, w_N)`` with :func:`~mpc_docking.models.attitude.rotate_jacobian`;
  synchronized also the full relative attitude (the port frames mated, roll included: the
  error ``E(q*) q_N``, linear, :mod:`mpc_docking.models.ports`) and the rates;
* approach corridor (optional, :class:`CorridorSettings`): the target's port axis at every
  node (from a target prediction on the whole grid) and the activation weights.

The SCP's merit needs the violation of the *nonlinear* problem at the reference: the model's
functions there (attitude defects, true positions and body-frame thrust, terminal residuals,
:class:`~mpc_docking.opt.blocks.NonlinearPoint`) are evaluated here, and each block of the
subproblem measures its own violation on them (:func:`~mpc_docking.opt.blocks.
nonlinear_violation`).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from functools import cached_property

import numpy as np
import scipy.linalg
from numpy.typing import ArrayLike, NDArray
from scipy.spatial.transform import Rotation

from mpc_docking.guidance.docking_kernels import terminal_functions, thrust_frames
from mpc_docking.models.attitude import (
    rotate_jacobian,
    rotate_transpose_jacobian,
    rotation_matrix,
)
from mpc_docking.models.frames import (
    AttitudeFrame,
    lvlh_from_reference,
    lvlh_rate,
    point_lvlh,
    point_velocity_lvlh,
)
from mpc_docking.models.hcw import body_held_input, hcw_discrete_closed_form, held_quadrature
from mpc_docking.models.ports import PortFrame, mating_rotation
from mpc_docking.models.target import TargetPrediction, predict_target_fast
from mpc_docking.opt.blocks import NonlinearPoint, nonlinear_violation
from mpc_docking.opt.discretization import (
    AttitudeDiscretization,
    attitude_flow,
    discretize_attitude,
    rollout_attitude,
)
from mpc_docking.opt.problem import Scaling, SubproblemData, SubproblemSpec
from mpc_docking.opt.scp import Linearization, Trajectory
from mpc_docking.scenario import Scenario

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
INEQUALITY_ACTIVE = 1e-3
"""Scaled inequality constraints this close to their bound (1 mm of keep-out, 1e-5 N of body
thrust with the default scaling) are held in the second-order correction."""
CORRECTION_PASSES = 3
"""Passes of the correction that add the keep-out points it pushed inside to its rows."""
INPUT_CACHE_SIZE = 4
"""Trajectories whose body-held input matrices a linearizer keeps (the reference, the
correction's base and moved candidates, the accepted one: measured on the 5 deg/s
default-scenario flight, one entry recomputed them 2654 times for 594 linearizations)."""
CORRECTION_MAX_RESIDUAL = 0.1
"""Largest scaled residual (0.1 m, 1 mm/s, ...) the second-order correction is applied to: it
is a local Gauss-Newton step (an initial guess metres off the port is not corrected)."""


@dataclass(frozen=True)
class CorridorSettings:
    """Approach corridor: a cone with apex at the target's CoM around its (rotating) port
    axis, half-angle ``half_angle_deg``, that the servicer's CoM must stay inside on the
    nodes whose time is within ``active_time_s`` of the docking time.

    The activation is by time to go, not by distance: with a keep-out sphere the servicer
    may sit at a constant distance for a long time before docking (the short tumbling case
    slides along the 2 m sphere for its last ~100 s), so a distance rule (last 3 m) would
    ask a tumbling port to be tracked far longer than the thrust allows.  At docking with
    the point conditions the CoM is at ``p_T - R_S d_S``; with ``|rho| >= r_keep-out`` it is
    within ``arccos(r / (|d_T| + |d_S|))`` of the axis (8.1 deg for the tumbling case),
    inside the default cone.
    """

    half_angle_deg: float = 20.0
    active_time_s: float = 40.0

    def __post_init__(self) -> None:
        if not 0.0 < self.half_angle_deg < 90.0:
            raise ValueError(f"half_angle_deg must be in (0, 90), not {self.half_angle_deg!r}")
        if not self.active_time_s >= 0.0:
            raise ValueError(f"active_time_s must be >= 0, not {self.active_time_s!r}")

    @property
    def tan(self) -> float:
        return float(np.tan(np.radians(self.half_angle_deg)))

    def active(self, t: FloatArray, t_dock: float) -> FloatArray:
        """Activation weights (1.0 or 0.0) of the times ``t`` for docking at ``t_dock``."""
        out: FloatArray = (t_dock - np.asarray(t, dtype=float)
                           <= self.active_time_s + 1e-9).astype(float)
        return out


def corridor_margin_deg(rho: FloatArray, axis: FloatArray, half_angle_deg: float) -> FloatArray:
    """Angle of ``rho`` from the axis minus the half-angle, deg (<= 0: inside the cone)."""
    c = np.sum(rho * axis, axis=-1) / np.maximum(
        np.linalg.norm(rho, axis=-1) * np.linalg.norm(axis, axis=-1), 1e-300)
    out: FloatArray = np.degrees(np.arccos(np.clip(c, -1.0, 1.0))) - half_angle_deg
    return out


@dataclass(frozen=True)
class DockingModel:
    """Constants and initial state of the 6-DOF docking problem (SI units)."""

    mean_motion: float
    mass_kg: float
    max_thrust_N: float | FloatArray
    """Thrust bound per body axis, N: one for all, or one per axis (3,) after a thruster
    axis degraded (:meth:`~mpc_docking.control.docking.MpcController.set_actuator_limits`)."""
    max_torque_Nm: float
    inertia_servicer: FloatArray
    inertia_target: FloatArray
    port_servicer_body: FloatArray
    port_target_body: FloatArray
    keepout_m: float
    attitude_frame: AttitudeFrame
    x0: FloatArray
    """Initial translational state (6,), LVLH."""
    xa0_servicer: FloatArray
    """Initial servicer attitude [w, q] (7,)."""
    xa0_target: FloatArray
    """Initial target attitude [w, q] (7,)."""
    mu_tf: float
    mu_v: float
    mu_m: float
    thrust_held_in_body: bool = True
    """The thrust command ``v_k`` is the LVLH force at the interval's start, then held in the
    servicer's body axes while it turns (what the thrusters and the truth plant do; the input
    matrices along the reference attitude, :meth:`DockingLinearizer.input_matrices`).  False:
    held in LVLH (Michael et al. 2013's model; off the plant by ``a w T^2 / 2`` of velocity
    per period at body rate ``w``: 2.7e-3 m/s at 5 deg/s, the issue-29 measurement)."""
    servicer_port: PortFrame | None = None
    target_port: PortFrame | None = None
    """The port frames (:mod:`mpc_docking.models.ports`); None: radial ports at the docking
    points with derived up-vectors."""
    roll_offset_rad: float = 0.0
    """The mated clocking's roll offset (``[capture] roll_offset_deg``), rad."""

    @property
    def ports(self) -> tuple[PortFrame, PortFrame]:
        """The servicer's and the target's port frames, resolved."""
        return (self.servicer_port or PortFrame.of(self.port_servicer_body),
                self.target_port or PortFrame.of(self.port_target_body))

    @cached_property
    def mating(self) -> FloatArray:
        """The mating rotation ``F`` (servicer body -> target body, scalar last, (4,)): the
        servicer's synchronized attitude at capture is ``R_T F``
        (:func:`~mpc_docking.models.ports.mating_rotation`)."""
        out: FloatArray = mating_rotation(*self.ports, self.roll_offset_rad).as_quat()
        return out

    def mated_attitude(self, q_target: ArrayLike) -> FloatArray:
        """The servicer's synchronized attitude ``q_T (x) F`` (4,) for a target attitude
        ``q_target`` (reference frame, scalar last)."""
        out: FloatArray = (Rotation.from_quat(q_target)
                           * Rotation.from_quat(self.mating)).as_quat()
        return out

    def predict_target(self, t: FloatArray) -> TargetPrediction:
        """Target attitude and docking port on the absolute times ``t`` (from t = 0): the
        torque-free motion in closed form, else integrated at rtol 1e-12, atol 1e-14
        (:func:`~mpc_docking.models.target.predict_target_fast`)."""
        return predict_target_fast(
            self.xa0_target[3:], self.xa0_target[:3], self.inertia_target,
            self.port_target_body, np.asarray(t, dtype=float), mean_motion=self.mean_motion,
            attitude_frame=self.attitude_frame, rtol=1e-12, atol=1e-14,
        )


def docking_model(scenario: Scenario) -> DockingModel:
    """The docking model of a ``dof = 6`` scenario."""
    s, t, mv = scenario.servicer, scenario.target, scenario.maneuver
    if scenario.dof != 6 or s.body is None or t.body is None or s.max_torque_Nm is None:
        raise ValueError(f"scenario {scenario.name!r} is not a 6-DOF docking scenario")
    return DockingModel(
        mean_motion=scenario.orbit.mean_motion_radps,
        mass_kg=s.mass_kg,
        max_thrust_N=s.max_thrust_N,
        max_torque_Nm=s.max_torque_Nm,
        inertia_servicer=np.array(s.body.inertia_kgm2),
        inertia_target=np.array(t.body.inertia_kgm2),
        port_servicer_body=np.array(s.body.docking_point_body_m),
        port_target_body=np.array(t.body.docking_point_body_m),
        keepout_m=scenario.keepout_radius_m,
        attitude_frame=scenario.attitude_frame,
        x0=np.r_[s.position_lvlh_m, s.velocity_lvlh_mps],
        xa0_servicer=np.r_[s.body.rate_body_radps, s.body.quaternion],
        xa0_target=np.r_[t.body.rate_body_radps, t.body.quaternion],
        mu_tf=mv.mu_tf,
        mu_v=mv.mu_v,
        mu_m=mv.mu_m,
        servicer_port=s.body.port, target_port=t.body.port,
        roll_offset_rad=float(np.radians(scenario.capture.roll_offset_deg)),
    )


def docking_point_errors(
    model: DockingModel, t: ArrayLike, x: ArrayLike, xa_servicer: ArrayLike,
    xa_target: ArrayLike,
) -> tuple[FloatArray, FloatArray]:
    """Servicer-minus-target docking-point position (m) and velocity (m/s) in LVLH.

    ``rho + C R_S d_S - C R_T d_T`` and its rate seen in LVLH (Michael et al. 2013, Sec. 2.4,
    plus the transport term of the rotating LVLH frame for ``attitude_frame="inertial"``).
    Shapes: ``t`` (...,), ``x`` (..., 6), attitude states (..., 7).
    """
    xr, xs, xt = (np.asarray(a, dtype=float) for a in (x, xa_servicer, xa_target))
    args = (t, model.mean_motion, model.attitude_frame)
    pos = (xr[..., :3] + point_lvlh(xs[..., 3:], model.port_servicer_body, *args)
           - point_lvlh(xt[..., 3:], model.port_target_body, *args))
    vel = (xr[..., 3:]
           + point_velocity_lvlh(xs[..., 3:], xs[..., :3], model.port_servicer_body, *args)
           - point_velocity_lvlh(xt[..., 3:], xt[..., :3], model.port_target_body, *args))
    return pos, vel


def hcw_interval_matrices(
    n: float, mass_kg: float, dts: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Exact ZOH HCW matrices for each interval length and for half of it.

    Returns ``Ad, Bd, Ad_half, Bd_half`` with shapes (N,6,6), (N,6,3), (N,6,6), (N,6,3), from
    the closed-form solution (:func:`~mpc_docking.models.hcw.hcw_discrete_closed_form`).
    """
    dts = np.asarray(dts, dtype=float)
    Ad, Bd = hcw_discrete_closed_form(n, mass_kg, np.concatenate([dts, 0.5 * dts]))
    N = dts.size  # one call for both lengths (the same elementwise operations)
    return Ad[:N], Bd[:N], Ad[N:], Bd[N:]


def _solve_gram(M: FloatArray, r: FloatArray) -> FloatArray:
    """``M^-1 r`` for a Gram matrix ``M = J J^T`` (Cholesky with a 1e-12 relative ridge, so
    that dependent rows do not make it fail; least squares if it does all the same).  NaN
    for NaN or inf in ``M`` or ``r`` (a diverged candidate: its merit is then NaN, and the SCP
    rejects it instead of raising)."""
    if not (np.all(np.isfinite(M)) and np.all(np.isfinite(r))):
        return np.full(np.shape(r), np.nan)
    ridge = 1e-12 * max(float(np.max(np.diag(M))), 1e-300)
    try:
        out: FloatArray = scipy.linalg.cho_solve(
            scipy.linalg.cho_factor(M + ridge * np.eye(M.shape[0])), r)
    except np.linalg.LinAlgError:
        out = np.asarray(np.linalg.lstsq(M, r, rcond=None)[0], dtype=float)
    return out


def _unit_rows(x: FloatArray) -> FloatArray:
    out: FloatArray = x / np.maximum(np.linalg.norm(x, axis=-1, keepdims=True), 1e-12)
    return out


class DockingLinearizer:
    """Convexifies the docking problem on a fixed time grid about a reference trajectory."""

    def __init__(
        self, model: DockingModel, t: FloatArray, target_final: TargetPrediction,
        scaling: Scaling, *, x0: FloatArray | None = None, xa0: FloatArray | None = None,
        synchronized: bool = False, corridor: CorridorSettings | None = None,
        thrust_turn: bool = True,
    ) -> None:
        """
        Parameters
        ----------
        model : DockingModel
        t : ndarray, shape (N+1,)
            Absolute node times, s (``t[0]`` is the current time).
        target_final : TargetPrediction
            Target prediction whose last sample is at ``t[-1]`` (the docking time).
        scaling : Scaling
            The subproblem's scaling (weighs the violations of the merit function).
        x0, xa0 : ndarray, optional
            Initial translational (6,) and servicer attitude (7,) state at ``t[0]``
            (default: the model's initial state; the MPC passes its estimates).
        synchronized : bool
            Also linearize the synchronized-docking conditions (the port frames mated --
            axes opposed, clocking matched -- and the angular velocities equal, in the
            attitude-reference frame).
        corridor : CorridorSettings, optional
            Approach corridor; then ``target_final`` must be sampled on the whole grid ``t``
            (its port axis at every node).
        thrust_turn : bool
            Linearize the body-held thrust's input matrices in the attitude (data
            ``Bd_attitude``, for a subproblem with ``SubproblemSpec.thrust_turn``); False
            freezes them at the reference (cheaper; the receding-horizon controller).
        """
        self.model = model
        self.scaling = scaling
        self.t = np.asarray(t, dtype=float)
        self.dts = np.diff(self.t)
        self.Ad, self.Bd_lvlh, self.Ad_half, self.Bd_half_lvlh = hcw_interval_matrices(
            model.mean_motion, model.mass_kg, self.dts
        )
        """``Bd_lvlh``, ``Bd_half_lvlh``: the input matrices of a force held in LVLH (whole and
        half intervals); :meth:`input_matrices` turns them into those of the body-held
        thrust along a trajectory's attitude."""
        self.C = lvlh_from_reference(self.t, model.mean_motion, model.attitude_frame)
        self._quadrature = tuple(held_quadrature(model.mean_motion, model.mass_kg, d)
                                 for d in (self.dts, 0.5 * self.dts))
        """The body-held thrust's quadrature on the intervals and on their first halves."""
        self._inputs: dict[bytes, tuple[FloatArray, FloatArray, FloatArray | None]] = {}
        """The last few trajectories' input matrices (:meth:`_thrust_inputs`), by their
        attitude, torques and thrust: the SCP and its correction ask again for the same
        reference and candidates."""
        self.port_T = target_final.port_lvlh[-1]
        self.port_velocity_T = target_final.port_velocity_lvlh[-1]
        self.synchronized = synchronized
        R_T = rotation_matrix(target_final.quaternion[-1])
        self.q_star = model.mated_attitude(target_final.quaternion[-1])
        """The servicer's mated attitude at t_f (reference frame): synchronized, the
        relative-attitude error rows ``E(q*) q_N`` go to zero."""
        self.rate_T = R_T @ target_final.rate_body[-1]
        self.x0 = model.x0 if x0 is None else np.asarray(x0, dtype=float)
        self.xa0 = model.xa0_servicer if xa0 is None else np.asarray(xa0, dtype=float)
        self.corridor = corridor
        self.thrust_turn = thrust_turn
        self.corridor_axis: FloatArray | None = None
        self.corridor_active: FloatArray | None = None
        if corridor is not None:
            if target_final.port_lvlh.shape[0] != self.t.size or not np.allclose(
                    target_final.t, self.t):
                raise ValueError("the corridor needs the target prediction on the whole grid")
            self.corridor_axis = _unit_rows(target_final.port_lvlh)
            self.corridor_active = corridor.active(self.t, float(self.t[-1]))
        self.merit_spec = SubproblemSpec(
            n_intervals=self.dts.size, terminal="synchronized" if synchronized else "docking",
            corridor=corridor is not None)
        """The nonlinear problem's blocks: those whose violations the SCP's merit sums."""

    def input_matrices(self, traj: Trajectory) -> tuple[FloatArray, FloatArray]:
        """Input matrices ``(Bd, Bd_half)`` (N, 6, 3) of the intervals and their first halves
        along the attitude of ``traj`` (the one place the thrust's discretization lives).

        With :attr:`DockingModel.thrust_held_in_body`, the force ``v_k`` is held in the body
        axes from the interval's start: on each interval the attitude flows from
        ``traj.xa[k]`` under ``traj.m[k]`` (:func:`~mpc_docking.opt.discretization.
        attitude_flow`, the model's RK4) to the Gauss-Legendre nodes, and the body's turn in
        LVLH ``C(t_k + tau) R(q(tau)) R(q_k)^T C(t_k)^T`` enters
        :func:`~mpc_docking.models.hcw.body_held_input`.  Without it (or without attitude),
        the LVLH-held ZOH matrices.  The last result is kept (keyed on the attitude and
        torques: the SCP asks again for the same reference).
        """
        return self._thrust_inputs(traj, jacobian=False)[:2]

    def input_jacobian(self, traj: Trajectory) -> FloatArray | None:
        """``d(Bd_k v_k) / d[xa_k, m_k]`` (N, 6, 10) at ``traj`` (None: a thrust held in
        LVLH), from the attitude sensitivities at the Gauss-Legendre nodes
        (:func:`~mpc_docking.opt.discretization.discretize_attitude` on the partial
        intervals): with ``u = C_k^T v_k``, ``b = R(q_k)^T u`` (the held body force),
        ``Bd_k v_k = Bd v_k + sum_j w_j Phi(T - tau_j) B (C_j R(q_j) b - v_k)``, so its
        derivative is ``sum_j w_j Phi(T - tau_j) B C_j [dR(q_j) b/dq_j dq_j/d(xa_k, m_k)
        + R(q_j) dR(q_k)^T u/dq_k]``."""
        return self._thrust_inputs(traj, jacobian=True)[2]

    def _thrust_inputs(self, traj: Trajectory, jacobian: bool
                       ) -> tuple[FloatArray, FloatArray, FloatArray | None]:
        m = self.model
        if not m.thrust_held_in_body or traj.xa is None or traj.m is None:
            return self.Bd_lvlh, self.Bd_half_lvlh, None
        key = traj.xa.tobytes() + traj.m.tobytes() + traj.v.tobytes()
        hit = self._inputs.get(key)
        if hit is not None and (hit[2] is not None or not jacobian):
            return hit
        # contiguous copies: the same rounding whatever the layout the trajectory came in
        traj = Trajectory(x=traj.x, v=np.ascontiguousarray(traj.v),
                          xa=np.ascontiguousarray(traj.xa), m=np.ascontiguousarray(traj.m))
        assert traj.xa is not None and traj.m is not None
        n = traj.m.shape[0]
        q0 = traj.xa[:-1, 3:]
        R0 = self.C[:-1] @ rotation_matrix(q0)
        R0T = np.swapaxes(R0, 1, 2)
        u = np.einsum("kji,kj->ki", self.C[:-1], traj.v)  # C_k^T v_k: reference frame
        b = np.einsum("kji,kj->ki", rotation_matrix(q0), u)  # the held body force
        Jq0 = rotate_transpose_jacobian(q0, u)  # (N, 3, 4)
        full, half = self._quadrature
        p = full.tau.shape[1]
        # every node of both rules in one flow: interval k's nodes at rows 2p k .. 2p k + 2p - 1
        tau = np.concatenate([full.tau, half.tau], axis=1)  # (N, 2p)
        starts = np.repeat(traj.xa[:-1], 2 * p, axis=0)
        torques = np.repeat(traj.m, 2 * p, axis=0)
        if jacobian:
            disc = discretize_attitude(starts, torques, tau.ravel(), m.inertia_servicer)
            flow = disc.flow
        else:
            flow = attitude_flow(starts, torques, tau.ravel(), m.inertia_servicer)
        q = flow[:, 3:].reshape(n, 2 * p, 4)
        C = lvlh_from_reference(self.t[:-1, None] + tau, m.mean_motion, m.attitude_frame)
        R = C @ rotation_matrix(q)  # as the docking conditions: q as it is
        turn = R @ R0T[:, None]
        Bd = body_held_input(self.Bd_lvlh, np.ascontiguousarray(turn[:, :p]), full)
        Bd_half = body_held_input(self.Bd_half_lvlh, np.ascontiguousarray(turn[:, p:]), half)
        J: FloatArray | None = None
        if jacobian:
            P = np.concatenate([disc.A, disc.B], axis=2).reshape(n, 2 * p, 7, 10)
            dF = C[:, :p] @ rotate_jacobian(q[:, :p], b[:, None, :]) @ P[:, :p, 3:, :]
            dF[..., 3:7] += R[:, :p] @ Jq0[:, None]
            J = np.einsum("kj,kjab,kjbc->kac", full.weights, full.G, dF)
        out = [Bd, Bd_half]
        if len(self._inputs) >= INPUT_CACHE_SIZE:
            del self._inputs[next(iter(self._inputs))]  # the oldest
        result = self._inputs[key] = (out[0], out[1], J)
        return result

    def project(self, traj: Trajectory) -> Trajectory:
        """Single-shooting projection: the attitude rolled out from ``xa0`` under ``traj.m``,
        then the translation from ``x0`` under ``traj.v`` through the input matrices along
        that attitude (:meth:`input_matrices`).

        The subproblem's translation is linear in the attitude's step (``Bd_attitude``), so a
        solution's ``x`` misses the rolled-out attitude's body-held thrust by the step's
        second order (measured on the synchronized seed plan: 3.2e-5 m at the docking,
        where the SCP's merit, which reads ``x``, saw none of it).  Rolled out, ``x`` is
        the discrete model's own response to the controls: the merit and the docking
        conditions are judged on the trajectory the controls fly.
        """
        rolled = self.project_attitude(traj)
        return replace(rolled, x=self.rollout_translation(rolled))

    def project_attitude(self, traj: Trajectory) -> Trajectory:
        """The attitude rolled out from ``xa0`` under ``traj.m``, the translation kept: the
        projection of an SCP's initial reference (``solve_scp``'s ``project_initial``),
        whose translation may be a path (the fly-around guess) that the subproblem's
        dynamics, exact in the thrust, make consistent in its first step."""
        assert traj.m is not None
        xa = rollout_attitude(self.xa0, traj.m, self.dts, self.model.inertia_servicer)
        return replace(traj, xa=xa)

    def rollout_translation(self, traj: Trajectory) -> FloatArray:
        """The translation (N+1, 6) from ``x0`` under ``traj.v`` held as the model holds it
        (body axes along ``traj.xa``, or LVLH): ``x[k+1] = Ad_k x[k] + Bd_k v_k``."""
        Bd = self.input_matrices(traj)[0]
        impulse = np.einsum("kij,kj->ki", Bd, traj.v)
        x = np.empty((self.dts.size + 1, 6))
        x[0] = self.x0
        for k in range(self.dts.size):
            x[k + 1] = self.Ad[k] @ x[k] + impulse[k]
        return x

    def terminal_residual(self, traj: Trajectory) -> FloatArray:
        """Nonlinear terminal residuals of ``traj``: docking position (m), velocity (m/s), and
        when synchronized the relative-attitude error (rad, :mod:`mpc_docking.models.ports`)
        and the rate difference (rad/s)."""
        assert traj.xa is not None
        values = self._terminal(traj.xa[-1], jacobian=False)[0]
        out = values.copy()
        out[:3] += traj.x[-1, :3] - self.port_T
        out[3:6] += traj.x[-1, 3:] - self.port_velocity_T
        if self.synchronized:
            out[9:] -= self.rate_T
        return out

    def project_corrected(self, traj: Trajectory) -> Trajectory:
        """:meth:`project`, then a second-order correction of the docking conditions.

        A subproblem step satisfies the *linearized* docking conditions; the docking point
        depends on ``q_N`` quadratically, so the projected candidate misses it by O(step^2)
        (measured on the seed: 1e-3 m early, 1e-6 m late in the SCP; that residual, not the
        cost, made the step ratios poor, the trust region stiff and the tail long).  One
        minimum-norm Gauss-Newton step on the controls, ``min ||dv / F||^2 + ||dm / T||^2``
        (force and torque scales) subject to ``r + J [dv; dm] = 0``, removes it to O(step^4)
        (Fletcher's second-order correction).  The rows: the terminal residuals, with ``J``
        the chain of the interval sensitivities; and the inequality constraints that are
        nearly active (:data:`INEQUALITY_ACTIVE`) -- keep-out points (nodes and interval
        midpoints) near the sphere, body-frame thrust components near the bound at either
        end of an interval -- which must
        not move toward the bound (or must come back to it where violated).  Without them the
        correction traded the terminal residual for keep-out or thrust-box violation and the
        SCP stalled (measured: 50 iterations unconverged where the box is active, against 31
        without correction).  Constraints the correction makes violated join the rows
        (:data:`CORRECTION_PASSES`).  It is applied only to residuals up to
        :data:`CORRECTION_MAX_RESIDUAL`, and kept only if it reduces the scaled residual of
        the terminal conditions plus the keep-out and box violations (the SCP's merit test
        judges the candidate then).
        """
        base = self.project(traj)
        assert base.xa is not None and base.m is not None
        S, n = self.scaling, base.m.shape[0]
        units = np.r_[[S.position_m] * 3, [S.velocity_mps] * 3, [1.0] * 3, [S.rate_radps] * 3]
        units = units[: 12 if self.synchronized else 6]
        r_term = self.terminal_residual(base) / units
        g_base, pts, body = self._inequality_values(base)
        violation_base = np.maximum(g_base, 0.0)
        if np.max(np.abs(r_term)) > CORRECTION_MAX_RESIDUAL or np.max(
                violation_base) > CORRECTION_MAX_RESIDUAL:
            return base  # too far for a local Gauss-Newton step
        disc = discretize_attitude(base.xa, base.m, self.dts, self.model.inertia_servicer)
        # terminal rows: the residuals at node N, in the first pass's backward sweep
        seed_x = np.zeros((units.size, 6))
        seed_x[:6, :6] = np.diag(1.0 / units[:6])
        jac_N = self._terminal(base.xa[-1])[1]
        assert jac_N is not None
        terminal = (seed_x, jac_N / units[:, None])
        # inequality rows (scaled): the nearly active ones, and those the correction violates
        held = g_base > -INEQUALITY_ACTIVE
        J_term, J_ineq = self._inequality_rows(base, pts, body, disc, held, terminal)
        corrected = base
        for i in range(CORRECTION_PASSES):
            if i > 0:  # the rows the last correction made violated have joined
                J_ineq = self._inequality_rows(base, pts, body, disc, held)[1]
            J = np.vstack([J_term, J_ineq])
            r = np.concatenate([r_term, np.maximum(g_base[held], 0.0)])
            step = -J.T @ _solve_gram(J @ J.T, r)
            dv = step[: 3 * n].reshape(n, 3) * S.force_N
            # rolled out (attitude, then translation under the thrust and its turn)
            corrected = self.project(Trajectory(
                x=base.x, v=base.v + dv, m=base.m + step[3 * n:].reshape(n, 3) * S.torque_Nm))
            violation = self._inequality_residual(corrected)
            entered = (violation > 0.0) & ~held
            if not np.any(entered):
                break
            held |= entered
        # kept if the scaled terminal residual plus inequality violation went down
        before = np.sum(np.abs(r_term)) + np.sum(violation_base)
        after = np.sum(np.abs(self.terminal_residual(corrected) / units)) + np.sum(violation)
        return corrected if after < before else base

    def _inequality_values(self, traj: Trajectory) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Scaled inequality functions ``g <= 0`` of ``traj``: keep-out ``(r - |rho|) / P`` at the
        nodes 1..N and the midpoints (2N), then the body-frame thrust ``(|b| - v_max) / F`` at
        the interval starts and ends (6N); also the points (2N, 3) and body thrusts (2N, 3)."""
        S, m = self.scaling, self.model
        pts = np.vstack([traj.x[1:, :3], self._midpoints(traj)])
        assert traj.xa is not None
        body = thrust_frames(self.C, traj.xa[:, 3:], traj.v)[1]
        g = np.concatenate([(m.keepout_m - np.linalg.norm(pts, axis=1)) / S.position_m,
                            ((np.abs(body) - m.max_thrust_N) / S.force_N).ravel()])
        return g, pts, body

    def _inequality_residual(self, traj: Trajectory) -> FloatArray:
        """Scaled violations ``max(g, 0)`` of :meth:`_inequality_values`."""
        out: FloatArray = np.maximum(self._inequality_values(traj)[0], 0.0)
        return out

    def _inequality_rows(
        self, traj: Trajectory, pts: FloatArray, body: FloatArray,
        disc: AttitudeDiscretization, rows: NDArray[np.bool_],
        terminal: tuple[FloatArray, FloatArray] | None = None,
    ) -> tuple[FloatArray, FloatArray]:
        """Gradients of the ``rows`` of :meth:`_inequality_values` in the scaled controls
        ``[dv / F, dm / T]`` (shape (rows, 6N)); ``pts``, ``body``: that method's points and
        body thrusts of ``traj``; ``disc``: its attitude discretization.  ``terminal``: the
        seeds ``(seed_x, seed_a)`` of scalar functions of node N's state (the docking
        conditions), whose gradients in ``[dv / F, dm / T]`` come out of the same backward
        sweep; returns ``(terminal gradients, inequality gradients)`` (the first with no
        rows when ``terminal`` is None).

        Keep-out: the radial component of the position sensitivity to the thrusts (and to
        the torques: the body-held thrust turns with the attitude).  Box:
        ``d(R(q)^T C^T v) = R^T dv + d(R^T v)/dq dq``, with ``dq`` from the torques through
        the chain of attitude sensitivities (both by :meth:`_row_gradients`)."""
        S, n = self.scaling, traj.v.shape[0]
        assert traj.xa is not None
        ko = np.flatnonzero(rows[: 2 * n])  # keep-out points: nodes 1..N, then midpoints
        radial = pts[ko] / np.linalg.norm(pts[ko], axis=1, keepdims=True)
        # body thrust components: j = 3 (interval + N * end) + axis
        j = np.flatnonzero(rows[2 * n :])
        k, axis = divmod(j % (3 * n), 3)
        node = k + (j >= 3 * n)
        q = traj.xa[node, 3:]
        R = self.C[node] @ rotation_matrix(q)
        Jq = rotate_transpose_jacobian(q, np.einsum("kji,kj->ki", self.C[node], traj.v[k]))
        sign = np.sign(body[j // 3, axis])
        n_ko, n_rows = ko.size, ko.size + j.size
        node_x, mid, node_a = (np.full(n_rows, -1) for _ in range(3))
        seed_x, seed_a = np.zeros((n_rows, 6)), np.zeros((n_rows, 7))
        mid_w = np.zeros((n_rows, 3))
        on_node = np.flatnonzero(ko < n)
        on_mid = np.flatnonzero(ko >= n)
        node_x[on_node], seed_x[on_node, :3] = ko[on_node] + 1, -radial[on_node]
        mid[on_mid], mid_w[on_mid] = ko[on_mid] - n, -radial[on_mid]
        node_a[n_ko:] = node
        seed_a[n_ko:, 3:] = sign[:, None] * Jq[np.arange(j.size), axis]
        n_t = 0
        if terminal is not None:
            t_x, t_a = terminal
            n_t, at_end, none = t_x.shape[0], np.full(t_x.shape[0], n), np.full(t_x.shape[0], -1)
            node_x, seed_x = np.r_[at_end, node_x], np.vstack([t_x, seed_x])
            node_a, seed_a = np.r_[at_end, node_a], np.vstack([t_a, seed_a])
            mid, mid_w = np.r_[none, mid], np.vstack([np.zeros((n_t, 3)), mid_w])
        gv, gm = self._row_gradients(disc, node_x, seed_x, node_a, seed_a, mid, mid_w,
                                     self._thrust_inputs(traj, jacobian=self.thrust_turn))
        J_term = np.concatenate([gv[:n_t] * S.force_N, gm[:n_t] * S.torque_Nm], 1)
        gv, gm = gv[n_t:], gm[n_t:]
        out = np.zeros((n_rows, 6 * n))
        out[:n_ko, : 3 * n] = gv[:n_ko] * (S.force_N / S.position_m)
        # the body-held thrust turns with the attitude: positions depend on the torques too
        out[:n_ko, 3 * n :] = gm[:n_ko] * (S.torque_Nm / S.position_m)
        lines = np.arange(n_ko, n_rows)
        for c in range(3):
            out[lines, 3 * k + c] = sign * R[np.arange(j.size), c, axis]
        out[n_ko:, 3 * n :] = gm[n_ko:] * S.torque_Nm / S.force_N
        return J_term, out

    def _row_gradients(
        self, disc: AttitudeDiscretization, node_x: IntArray, seed_x: FloatArray,
        node_a: IntArray, seed_a: FloatArray, mid: IntArray, mid_w: FloatArray,
        inputs: tuple[FloatArray, FloatArray, FloatArray | None],
    ) -> tuple[FloatArray, FloatArray]:
        """Gradients in the thrusts and torques of ``R`` scalar functions of the trajectory,
        each linear in one node's state: row ``r`` is ``seed_x[r] . x_j`` at node
        ``j = node_x[r]`` plus ``seed_a[r] . xa_i`` at node ``i = node_a[r]`` (-1: none), or
        the midpoint position ``mid_w[r] . rho_mid(k)`` of interval ``k = mid[r]`` (-1: none).
        ``inputs``: the trajectory's ``(Bd, Bd_half, d(Bd v)/d(xa, m))``
        (:meth:`input_matrices`, :meth:`input_jacobian`).
        Returns ``(d/dv, d/dm)``, each ``(R, 3N)`` (physical units).

        One backward (adjoint) sweep over the intervals for all rows together:
        ``d x_j / d v_k = Ad_{j-1} ... Ad_{k+1} Bd_k``, so the row's multiplier, seeded at its
        node and multiplied by ``Ad_k`` on the way back, gives the column block ``k`` as
        ``lambda Bd_k`` (the same for the attitude with the interval sensitivities); a
        midpoint ``Ad_half_k x_k + Bd_half_k v_k`` seeds node ``k`` and adds ``Bd_half_k``
        at ``k``.  (A forward recursion of every node's sensitivity to every earlier control
        costs O(N^2) blocks; this costs O(N R).)"""
        n = self.dts.size
        R = node_x.size
        # translation and attitude stacked: [x, xa] (13), block-diagonal interval matrices;
        # seeds[j]: the multipliers that start at node j; after[k]: those a midpoint of
        # interval k starts at node k; direct: the midpoints' own thrust terms
        A, B = np.zeros((n, 13, 13)), np.zeros((n, 13, 6))
        Bd, Bd_half, J = inputs
        A[:, :6, :6], A[:, 6:, 6:] = self.Ad, disc.A
        B[:, :6, :3], B[:, 6:, 3:] = Bd, disc.B
        if J is not None:  # the body-held thrust turns with the attitude
            A[:, :6, 6:], B[:, :6, 3:] = J[:, :, :7], J[:, :, 7:]
        rows = np.arange(R)
        seeds, after = np.zeros((n + 1, R, 13)), np.zeros((n, R, 13))
        direct = np.zeros((n, R, 3))
        hx, ha, hm = node_x >= 0, node_a >= 0, mid >= 0
        seeds[node_x[hx], rows[hx], :6] = seed_x[hx]
        seeds[node_a[ha], rows[ha], 6:] = seed_a[ha]
        k0, w = mid[hm], mid_w[hm]
        after[k0, rows[hm], :6] = np.einsum("ri,rij->rj", w, self.Ad_half[k0, :3])
        direct[k0, rows[hm]] = np.einsum("ri,rij->rj", w, Bd_half[k0, :3])
        g = np.empty((n, R, 6))
        lam = np.zeros((R, 13))
        for k in range(n - 1, -1, -1):
            lam += seeds[k + 1]
            g[k] = lam @ B[k]
            lam = lam @ A[k] + after[k]
        g[:, :, :3] += direct
        gv, gm = g[:, :, :3], g[:, :, 3:]
        return gv.transpose(1, 0, 2).reshape(R, 3 * n), gm.transpose(1, 0, 2).reshape(R, 3 * n)

    def _midpoints(self, traj: Trajectory) -> FloatArray:
        """Positions at the interval midpoints (N, 3), m (exact HCW, the thrust of
        :meth:`input_matrices`)."""
        Bd_half = self.input_matrices(traj)[1]
        out: FloatArray = np.einsum("kij,kj->ki", self.Ad_half[:, :3], traj.x[:-1]) + np.einsum(
            "kij,kj->ki", Bd_half[:, :3], traj.v)
        return out

    def _terminal(self, xa_N: FloatArray,
                  jacobian: bool = True) -> tuple[FloatArray, FloatArray | None]:
        """The nonlinear terminal functions of ``xa_N = [w_N, q_N]`` and their Jacobian.

        Values (6,), or (12,) synchronized: the servicer's docking point ``C R(q) d_S`` (LVLH,
        m), its velocity ``C R(q) (w x d_S) - omega_lvlh x C R(q) d_S`` (m/s), then the
        relative-attitude error ``E(q*) q`` (rad) and the rate ``R(q) w`` (reference
        frame).  Jacobian (6 or 12, 7) with respect to ``[w_N, q_N]`` (None unless
        ``jacobian``: the merit and the residuals need the values only).
        """
        m = self.model
        return terminal_functions(self.C[-1], xa_N, m.port_servicer_body,
                                  lvlh_rate(m.mean_motion, m.attitude_frame), self.q_star,
                                  self.synchronized, jacobian)

    def __call__(self, ref: Trajectory) -> Linearization:
        """Subproblem data about ``ref``, with the reference's cost and nonlinear violation."""
        m = self.model
        assert ref.xa is not None and ref.m is not None
        dts = self.dts
        disc = discretize_attitude(ref.xa, ref.m, dts, m.inertia_servicer)
        defect = disc.defects(ref.xa)
        ca = disc.flow - np.einsum("kij,kj->ki", disc.A, ref.xa[:-1]) - np.einsum(
            "kij,kj->ki", disc.B, ref.m
        )
        q = ref.xa[:, 3:]
        # body-frame thrust R(q)^T C^T v: its Jacobian in q at both ends of each interval
        R, body, v_ref = thrust_frames(self.C, q, ref.v)
        n = ref.v.shape[0]
        # keep-out normals at nodes and at interval midpoints of the reference
        mid = self._midpoints(ref)
        # terminal docking linearization in (q_N, w_N)
        qN, wN = ref.xa[-1, 3:], ref.xa[-1, :3]
        values, jac = self._terminal(ref.xa[-1])
        assert jac is not None
        pS, g = values[:3], values[3:6]
        Fp, Gw, Gq = jac[:3, 3:], jac[3:6, :3], jac[3:6, 3:]
        cp_ = pS - Fp @ qN - self.port_T
        cv = g - Gq @ qN - Gw @ wN - self.port_velocity_T
        residuals = self._residuals(ref, values)
        sync: dict[str, FloatArray] = {}
        if self.synchronized:
            res_a, res_w = residuals[6:9], residuals[9:]
            Fa, Hw, Hq = jac[6:9, 3:], jac[9:, :3], jac[9:, 3:]
            sync = dict(Fa=Fa, c_axis=res_a - Fa @ qN, Hq=Hq, Hw=Hw,
                        c_rate=res_w - Hq @ qN - Hw @ wN)
        cost = self.cost(ref)
        Bd, Bd_half, Bd_attitude = self._thrust_inputs(ref, jacobian=self.thrust_turn)
        data = SubproblemData(
            x0=self.x0, Ad=self.Ad, Bd=Bd, Ad_half=self.Ad_half, Bd_half=Bd_half,
            max_thrust_N=m.max_thrust_N, w_thrust=m.mu_v * dts, penalty=0.0, w_trust=0.0,
            ref_x=ref.x, ref_v=ref.v, R_start=R[:-1], R_end=R[1:],
            Jq_start=rotate_transpose_jacobian(q[:-1], v_ref[:n]),
            Jq_end=rotate_transpose_jacobian(q[1:], v_ref[n:]), keepout_m=m.keepout_m,
            normal_nodes=_unit_rows(ref.x[:, :3]), normal_mid=_unit_rows(mid),
            xa0=self.xa0, Aa=disc.A, Ba=disc.B, ca=ca, max_torque_Nm=m.max_torque_Nm,
            w_torque=m.mu_m * dts, ref_xa=ref.xa, ref_m=ref.m,
            Fp=Fp, cp=cp_, Gq=Gq, Gw=Gw, cv=cv,
            corridor_axis=self.corridor_axis, corridor_active=self.corridor_active,
            corridor_tan=0.0 if self.corridor is None else self.corridor.tan,
            Bd_attitude=Bd_attitude, **sync,
        )
        point = self._nonlinear_point(ref, defect, body, mid, residuals)
        violation = nonlinear_violation(self.merit_spec, point, self.scaling)
        return Linearization(data, cost, violation.l1, violation.worst)

    def _residuals(self, ref: Trajectory, values: FloatArray) -> FloatArray:
        """The nonlinear terminal residuals from :meth:`_terminal`'s ``values``: docking
        points (m, m/s); synchronized: port frames mated and equal angular velocities
        (reference-frame components)."""
        parts = [ref.x[-1, :3] + values[:3] - self.port_T,
                 ref.x[-1, 3:] + values[3:6] - self.port_velocity_T]
        if self.synchronized:
            parts += [values[6:9], values[9:] - self.rate_T]
        return np.concatenate(parts)

    def merit(self, ref: Trajectory) -> Linearization:
        """The cost and nonlinear violation of ``ref`` without the subproblem data
        (``data`` None): what the SCP judges a candidate by when it will not linearize about
        it (its last iteration).  The same values as :meth:`__call__`'s, bitwise."""
        m = self.model
        assert ref.xa is not None and ref.m is not None
        defect = attitude_flow(ref.xa, ref.m, self.dts, m.inertia_servicer) - ref.xa[1:]
        body = thrust_frames(self.C, ref.xa[:, 3:], ref.v)[1]
        point = self._nonlinear_point(ref, defect, body, self._midpoints(ref),
                                      self._residuals(ref, self._terminal(ref.xa[-1], False)[0]))
        violation = nonlinear_violation(self.merit_spec, point, self.scaling)
        return Linearization(None, self.cost(ref), violation.l1, violation.worst)

    def cost(self, ref: Trajectory) -> float:
        """The SCP's cost of ``ref``: ``mu_v sum dt ||v||^2 + mu_m sum dt ||m||^2``."""
        m, dts = self.model, self.dts
        assert ref.m is not None
        return float(m.mu_v * dts @ np.sum(ref.v**2, axis=1)
                     + m.mu_m * dts @ np.sum(ref.m**2, axis=1))

    def _nonlinear_point(self, ref: Trajectory, defects: FloatArray, body: FloatArray,
                         mid: FloatArray, terminal: FloatArray) -> NonlinearPoint:
        """The model's functions at ``ref`` that the blocks' violations are measured on:
        ``defects`` of the attitude dynamics, ``body`` the body-frame thrust at the interval
        starts and ends (:func:`~mpc_docking.guidance.docking_kernels.thrust_frames`), ``mid`` the
        interval midpoints' positions, ``terminal`` the terminal residuals."""
        m = self.model
        point = NonlinearPoint(
            defects=defects, positions=np.vstack([ref.x[:, :3], mid]), keepout_m=m.keepout_m,
            body_thrust=body, max_thrust_N=m.max_thrust_N, terminal=terminal)
        if self.corridor is None:
            return point
        assert self.corridor_axis is not None and self.corridor_active is not None
        return replace(point, corridor_rho=ref.x[1:, :3], corridor_axis=self.corridor_axis[1:],
                       corridor_active=self.corridor_active[1:], corridor_tan=self.corridor.tan)

