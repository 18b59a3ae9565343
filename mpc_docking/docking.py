"""The 6-DOF docking model of Michael et al. (2013) and its convexification about a reference.

:class:`DockingModel` collects what the optimizers need from a scenario; :class:`DockingLinearizer`
turns a reference :class:`~mpc_docking.opt.scp.Trajectory` on a time grid into the data of
one :class:`~mpc_docking.opt.subproblem.ConvexSubproblem`:

* translation: exact ZOH HCW matrices per interval (closed-form CW solution);
* attitude: the exact-discretization linearization of :mod:`mpc_docking.opt.discretization`;
* thrust box: the reference body->LVLH rotation ``C(t) R(q_ref)`` at both ends of each interval;
* keep-out: normals of the sphere at the reference nodes and interval midpoints;
* docking (paper's Sec. 2.4, plus the rotating-LVLH transport term in the inertial model):
  ``rho_N + C R(q_N) d_S - p_T(t_f) = 0`` and
  ``rho_dot_N + C R(q_N) (w_N x d_S) - omega_lvlh x C R(q_N) d_S - v_T(t_f) = 0``,
  linearized in ``(q_N, w_N)`` with :func:`~mpc_docking.models.attitude.rotate_jacobian`;
* approach corridor (optional, :class:`CorridorSettings`): the target's port axis at every
  node (from a target prediction on the whole grid) and the activation weights.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mpc_docking.models.attitude import rotate_jacobian, rotation_matrix, skew
from mpc_docking.models.frames import (
    AttitudeFrame,
    lvlh_from_reference,
    lvlh_rate,
    point_lvlh,
    point_velocity_lvlh,
)
from mpc_docking.models.hcw import hcw_discrete_closed_form
from mpc_docking.models.target import TargetPrediction, predict_target
from mpc_docking.opt.discretization import discretize_attitude, rollout_attitude
from mpc_docking.opt.scp import Linearization, Trajectory
from mpc_docking.opt.subproblem import Scaling, SubproblemData
from mpc_docking.scenario import Scenario

FloatArray = NDArray[np.float64]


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


def corridor_violation(rho: FloatArray, axis: FloatArray, tan: float) -> FloatArray:
    """Cone violation ``max(0, ||(I - u u^T) rho|| - tan(alpha) u . rho)`` per row, m."""
    u = axis / np.linalg.norm(axis, axis=-1, keepdims=True)
    along = np.sum(u * rho, axis=-1)
    lateral = np.linalg.norm(rho - along[..., None] * u, axis=-1)
    out: FloatArray = np.maximum(0.0, lateral - tan * along)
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
    max_thrust_N: float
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

    def predict_target(self, t: FloatArray) -> TargetPrediction:
        """Target attitude and docking port on the absolute times ``t`` (from t = 0)."""
        return predict_target(
            self.xa0_target[3:], self.xa0_target[:3], self.inertia_target,
            self.port_target_body, t, mean_motion=self.mean_motion,
            attitude_frame=self.attitude_frame,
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
    Ad, Bd = hcw_discrete_closed_form(n, mass_kg, dts)
    Ah, Bh = hcw_discrete_closed_form(n, mass_kg, 0.5 * np.asarray(dts))
    return Ad, Bd, Ah, Bh


def _unit_rows(x: FloatArray) -> FloatArray:
    out: FloatArray = x / np.maximum(np.linalg.norm(x, axis=-1, keepdims=True), 1e-12)
    return out


class DockingLinearizer:
    """Convexifies the docking problem on a fixed time grid about a reference trajectory."""

    def __init__(
        self, model: DockingModel, t: FloatArray, target_final: TargetPrediction,
        scaling: Scaling, *, x0: FloatArray | None = None, xa0: FloatArray | None = None,
        synchronized: bool = False, corridor: CorridorSettings | None = None,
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
            Also linearize the synchronized-docking conditions (port axes antiparallel,
            angular velocities equal, both in the attitude-reference frame).
        corridor : CorridorSettings, optional
            Approach corridor; then ``target_final`` must be sampled on the whole grid ``t``
            (its port axis at every node).
        """
        self.model = model
        self.scaling = scaling
        self.t = np.asarray(t, dtype=float)
        self.dts = np.diff(self.t)
        self.Ad, self.Bd, self.Ad_half, self.Bd_half = hcw_interval_matrices(
            model.mean_motion, model.mass_kg, self.dts
        )
        self.C = lvlh_from_reference(self.t, model.mean_motion, model.attitude_frame)
        self.port_T = target_final.port_lvlh[-1]
        self.port_velocity_T = target_final.port_velocity_lvlh[-1]
        self.synchronized = synchronized
        R_T = rotation_matrix(target_final.quaternion[-1])
        self.axis_T = R_T @ model.port_target_body / np.linalg.norm(model.port_target_body)
        self.rate_T = R_T @ target_final.rate_body[-1]
        self.x0 = model.x0 if x0 is None else np.asarray(x0, dtype=float)
        self.xa0 = model.xa0_servicer if xa0 is None else np.asarray(xa0, dtype=float)
        self.corridor = corridor
        self.corridor_axis: FloatArray | None = None
        self.corridor_active: FloatArray | None = None
        if corridor is not None:
            if target_final.port_lvlh.shape[0] != self.t.size or not np.allclose(
                    target_final.t, self.t):
                raise ValueError("the corridor needs the target prediction on the whole grid")
            self.corridor_axis = _unit_rows(target_final.port_lvlh)
            self.corridor_active = corridor.active(self.t, float(self.t[-1]))

    def project(self, traj: Trajectory) -> Trajectory:
        """Single-shooting projection: the attitude rolled out from ``xa0`` under ``traj.m``."""
        assert traj.m is not None
        xa = rollout_attitude(self.xa0, traj.m, self.dts, self.model.inertia_servicer)
        return replace(traj, xa=xa)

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
        R = self.C @ rotation_matrix(ref.xa[:, 3:])
        # keep-out normals at nodes and at interval midpoints of the reference
        mid = np.einsum("kij,kj->ki", self.Ad_half[:, :3], ref.x[:-1]) + np.einsum(
            "kij,kj->ki", self.Bd_half[:, :3], ref.v
        )
        # terminal docking linearization in (q_N, w_N)
        qN, wN = ref.xa[-1, 3:], ref.xa[-1, :3]
        CN = self.C[-1]
        dS = m.port_servicer_body
        wl = lvlh_rate(m.mean_motion, m.attitude_frame)
        wlx = skew(wl)
        Jd = CN @ rotate_jacobian(qN, dS)
        pS = CN @ rotation_matrix(qN) @ dS
        Fp = Jd
        cp_ = pS - Fp @ qN - self.port_T
        wxd = np.cross(wN, dS)
        g = CN @ rotation_matrix(qN) @ wxd - np.cross(wl, pS)
        Gq = CN @ rotate_jacobian(qN, wxd) - wlx @ Jd
        Gw = -CN @ rotation_matrix(qN) @ skew(dS)
        cv = g - Gq @ qN - Gw @ wN - self.port_velocity_T
        # nonlinear violations at the reference (physical units) and their scaled L1 sum
        S = self.scaling
        r = m.keepout_m
        keepout = np.maximum(0.0, r - np.linalg.norm(np.vstack([ref.x[:, :3], mid]), axis=1))
        body = np.concatenate([np.einsum("kji,kj->ki", R[:-1], ref.v),
                               np.einsum("kji,kj->ki", R[1:], ref.v)])
        box = np.maximum(0.0, np.abs(body) - m.max_thrust_N)
        term_p = ref.x[-1, :3] + pS - self.port_T
        term_v = ref.x[-1, 3:] + g - self.port_velocity_T
        violation = float(
            np.sum(np.abs(defect) / S.attitude) + np.sum(keepout) / S.position_m
            + np.sum(box) / m.max_thrust_N + np.sum(np.abs(term_p)) / S.position_m
            + np.sum(np.abs(term_v)) / S.velocity_mps
        )
        max_violation = float(max(np.max(np.abs(defect)), np.max(keepout), np.max(box),
                                  np.max(np.abs(term_p)), np.max(np.abs(term_v))))
        if self.corridor is not None:
            assert self.corridor_axis is not None and self.corridor_active is not None
            cone = self.corridor_active[1:] * corridor_violation(
                ref.x[1:, :3], self.corridor_axis[1:], self.corridor.tan)
            violation += float(np.sum(cone)) / S.position_m
            max_violation = max(max_violation, float(np.max(cone)))
        sync: dict[str, FloatArray] = {}
        if self.synchronized:
            # port axes antiparallel and equal angular velocities, reference-frame components
            RqN = rotation_matrix(qN)
            dS_hat = dS / np.linalg.norm(dS)
            Fa = rotate_jacobian(qN, dS_hat)
            res_a = RqN @ dS_hat + self.axis_T
            Hq = rotate_jacobian(qN, wN)
            res_w = RqN @ wN - self.rate_T
            sync = dict(Fa=Fa, c_axis=res_a - Fa @ qN, Hq=Hq, Hw=RqN,
                        c_rate=res_w - Hq @ qN - RqN @ wN)
            violation += float(np.sum(np.abs(res_a)) + np.sum(np.abs(res_w)) / S.rate_radps)
            max_violation = max(max_violation, float(np.max(np.abs(res_a))),
                                float(np.max(np.abs(res_w))))
        cost = float(m.mu_v * dts @ np.sum(ref.v**2, axis=1)
                     + m.mu_m * dts @ np.sum(ref.m**2, axis=1))
        data = SubproblemData(
            x0=self.x0, Ad=self.Ad, Bd=self.Bd, Ad_half=self.Ad_half, Bd_half=self.Bd_half,
            max_thrust_N=m.max_thrust_N, w_thrust=m.mu_v * dts, penalty=0.0, w_trust=0.0,
            ref_x=ref.x, ref_v=ref.v, R_start=R[:-1], R_end=R[1:], keepout_m=m.keepout_m,
            normal_nodes=_unit_rows(ref.x[:, :3]), normal_mid=_unit_rows(mid),
            xa0=self.xa0, Aa=disc.A, Ba=disc.B, ca=ca, max_torque_Nm=m.max_torque_Nm,
            w_torque=m.mu_m * dts, ref_xa=ref.xa, ref_m=ref.m,
            Fp=Fp, cp=cp_, Gq=Gq, Gw=Gw, cv=cv,
            corridor_axis=self.corridor_axis, corridor_active=self.corridor_active,
            corridor_tan=0.0 if self.corridor is None else self.corridor.tan, **sync,
        )
        return Linearization(data, cost, violation, max_violation)

