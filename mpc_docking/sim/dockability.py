"""Can the scheduled capture still be flown?  The necessary conditions of a docking at a
time (:func:`not_dockable_reason`, from :mod:`mpc_docking.sim.safety`), the informational
figures of the capture (:func:`dockability_figures`), and when the next capture window
comes (:func:`window_gap`, :func:`control_instant`)."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from mpc_docking.control.docking import MpcController
from mpc_docking.models.attitude import rotation_matrix
from mpc_docking.models.frames import lvlh_from_reference, lvlh_rate
from mpc_docking.nav.estimate import Estimate
from mpc_docking.scenario import Capture
from mpc_docking.sim.safety import momentum_reason, translation_reason

FloatArray = NDArray[np.float64]


def _capture_state(est: Estimate, ctrl: MpcController, t_dock: float, mode: str,
                   capture: Capture, nav_sigma: tuple[float, float]) -> tuple[
                       FloatArray, float, float, float]:
    """The servicer CoM state at capture that meets the docking conditions (6,), its
    position and velocity uncertainty (m, m/s) and the target's rate there (rad/s)."""
    m = ctrl.model
    pred = ctrl.predict_target(est, np.array([est.t, max(t_dock, est.t)]))
    p, vp = np.asarray(pred.port_lvlh[-1]), np.asarray(pred.port_velocity_lvlh[-1])
    w_t = float(np.linalg.norm(pred.rate_body[-1]))
    ds = float(np.linalg.norm(m.port_servicer_body))
    att, rate_tol = math.radians(capture.attitude_tol_deg), math.radians(capture.rate_tol_degps)
    n = m.mean_motion
    if mode == "synchronized":
        # the servicer mated to the target's port (models.ports), moving with the target as
        # one rigid body: rho = p_T - C R_T F d_S, rho_dot = v_T + w_rel x (rho - p_T) with
        # w_rel the target's angular velocity relative to LVLH (LVLH axes)
        t_c = float(pred.t[-1])
        C = lvlh_from_reference(np.array(t_c), n, m.attitude_frame)
        q_t = np.asarray(pred.quaternion[-1], dtype=float)
        arm = C @ rotation_matrix(m.mated_attitude(q_t)) @ np.asarray(m.port_servicer_body)
        w_rel = (C @ rotation_matrix(q_t) @ np.asarray(pred.rate_body[-1])
                 - lvlh_rate(n, m.attitude_frame))
        xc = np.concatenate([p - arm, vp + np.cross(w_rel, -arm)])
        # the attitude error within the tolerances (axes' misalignment and roll) moves the
        # servicer's CoM by at most |d_S| times the error's angle
        err = math.hypot(att, math.radians(capture.roll_tol_deg))
        dr = capture.position_tol_m + ds * err
        dv = capture.velocity_tol_mps + ds * (rate_tol + (w_t + n) * err)
    else:
        J = np.asarray(m.inertia_servicer, dtype=float)
        w_max = (float(np.linalg.norm(est.xa_servicer[:3])) + math.sqrt(3.0) * m.max_torque_Nm
                 * max(t_dock - est.t, 0.0) / float(np.min(J)))
        xc = np.concatenate([p, vp])
        dr = capture.position_tol_m + ds
        dv = capture.velocity_tol_mps + ds * (w_max + n)
    return xc, dr + 3.0 * nav_sigma[0], dv + 3.0 * nav_sigma[1], w_t


def dockability_figures(est: Estimate, ctrl: MpcController, t_dock: float) -> dict[str, float]:
    """Informational figures of the capture at ``t_dock`` (summary.json ``dockability``):
    the target port's acceleration relative to the target CoM, ``|dw/dt x d + w x (w x d)|``
    (torque-free Euler equations, nutation included), against the servicer's largest
    acceleration ``sqrt(3) f_max / M``; the angular momentum to match, ``|J_S w_T|``
    (synchronized), against ``sqrt(3) m_max (t_dock - t)``.  Not verdicts: contact needs
    matched position and velocity at one instant, not a matched acceleration."""
    m = ctrl.model
    pred = ctrl.predict_target(est, np.array([est.t, max(t_dock, est.t)]))
    w = np.asarray(pred.rate_body[-1], dtype=float)
    J = np.asarray(m.inertia_target, dtype=float)
    w_dot = -np.cross(w, J * w) / J
    d = np.asarray(m.port_target_body, dtype=float)
    a_port = np.cross(w_dot, d) + np.cross(w, np.cross(w, d))
    return {
        "t_dock_s": float(t_dock),
        "port_acceleration_mps2": float(np.linalg.norm(a_port)),
        "max_acceleration_mps2": float(
            math.sqrt(3.0) * m.max_thrust_N if np.ndim(m.max_thrust_N) == 0
            else np.linalg.norm(m.max_thrust_N)) / m.mass_kg,
        "target_rate_degps": math.degrees(float(np.linalg.norm(w))),
        "momentum_to_match_Nms": float(np.linalg.norm(np.asarray(m.inertia_servicer) * w)),
        "torque_x_time_Nms": math.sqrt(3.0) * m.max_torque_Nm * max(t_dock - est.t, 0.0),
    }


def control_instant(t_dock: float, t_start: float, control_period_s: float) -> float:
    """The control instant ``t_start + k Ts`` a run can dock at for a scheduled time
    ``t_dock``: ``t_dock`` itself when it is one (to 1e-9 of a period), else the last one
    before it, or the first after ``t_start`` when none is in between (s)."""
    Ts = control_period_s
    k = (t_dock - t_start) / Ts
    if abs(k - round(k)) <= 1e-9:
        return float(t_dock)
    return float(t_start + Ts * max(math.floor(k), 1))


def dockability_note(figures: dict[str, float], mode: str) -> str:
    """The :func:`dockability_figures` as a clause of a failed plan's reason (figures a
    user can hold against the case, not a verdict: see there)."""
    if not figures:
        return ""
    f = figures
    text = (f" (at t_dock = {f['t_dock_s']:g} s the target port accelerates at "
            f"{f['port_acceleration_mps2']:.3g} m/s^2 against the servicer's "
            f"{f['max_acceleration_mps2']:.3g} m/s^2")
    if mode == "synchronized":
        text += (f"; angular momentum to match {f['momentum_to_match_Nms']:.3g} N m s "
                 f"against torque x time {f['torque_x_time_Nms']:.3g} N m s")
    return text + ")"


def window_gap(rate_radps: float, horizon_s: float, min_gap_s: float) -> float:
    """Time from a lost capture window to the next, s: one target rotation ``2 pi / |w_T|``
    (the port is back where the plan aimed), but at most the run's approach time
    ``horizon_s`` (a slow tumbler: a new approach, never weeks later) and at least
    ``min_gap_s`` (the controller's shortest horizon); ``min_gap_s`` for a target that does
    not rotate (its port stays where it is)."""
    if not rate_radps > 0.0:
        return min_gap_s
    return max(min(2.0 * math.pi / rate_radps, horizon_s), min_gap_s)


def not_dockable_reason(est: Estimate, ctrl: MpcController, t_dock: float, mode: str,
                        capture: Capture, nav_sigma: tuple[float, float] = (0.0, 0.0), *,
                        thrust_axes_N: FloatArray | None = None) -> str:
    """Why no control within the boxes can dock at ``t_dock`` from ``est`` (empty when
    the necessary conditions of :mod:`mpc_docking.sim.safety` hold).  ``thrust_axes_N``:
    the per-body-axis thrust bounds the hardware can deliver (default: the controller's
    bound on every axis); the acceleration bound is their 2-norm over the mass."""
    m = ctrl.model
    axes = (np.broadcast_to(np.asarray(m.max_thrust_N, dtype=float), (3,))
            if thrust_axes_N is None
            else np.asarray(thrust_axes_N, dtype=float))
    T = t_dock - est.t
    xc, dr, dv, w_t = _capture_state(est, ctrl, t_dock, mode, capture, nav_sigma)
    reason = translation_reason(est.x, xc, dr_m=dr, dv_mps=dv, time_left_s=T,
                                mean_motion=m.mean_motion,
                                max_accel_mps2=float(np.linalg.norm(axes)) / m.mass_kg)
    if not reason and mode == "synchronized":
        reason = momentum_reason(inertia_servicer=m.inertia_servicer,
                                 rate_servicer_radps=est.xa_servicer[:3],
                                 rate_target_at_dock_radps=w_t,
                                 rate_tol_radps=math.radians(capture.rate_tol_degps),
                                 max_torque_Nm=m.max_torque_Nm, time_left_s=T)
    return (f"docking at t = {t_dock:g} s: {reason}") if reason else ""
