"""Tumbling-target predictor: the target's attitude and docking port over a time grid."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mpc_docking.models.attitude import propagate_attitude
from mpc_docking.models.frames import AttitudeFrame, body_to_lvlh, point_velocity_lvlh

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class TargetPrediction:
    """Predicted torque-free motion of the target on a time grid.

    Attributes
    ----------
    t : ndarray, shape (K,)
        Absolute time since the scenario epoch (LVLH = inertial frame at t = 0), s.
    rate_body : ndarray, shape (K, 3)
        Body rates, rad/s.
    quaternion : ndarray, shape (K, 4)
        Body -> attitude-reference quaternion, scalar last.
    R_body_to_lvlh : ndarray, shape (K, 3, 3)
        Body -> target-LVLH rotation.
    port_lvlh : ndarray, shape (K, 3)
        Docking point ``C R d_T`` relative to the target's CoM, in LVLH, m.
    port_velocity_lvlh : ndarray, shape (K, 3)
        Its velocity seen in LVLH, m/s.
    """

    t: FloatArray
    rate_body: FloatArray
    quaternion: FloatArray
    R_body_to_lvlh: FloatArray
    port_lvlh: FloatArray
    port_velocity_lvlh: FloatArray


def predict_target(
    quaternion: ArrayLike,
    rate_body: ArrayLike,
    inertia: ArrayLike,
    docking_point_body: ArrayLike,
    t: ArrayLike,
    *,
    mean_motion: float,
    attitude_frame: AttitudeFrame,
    rtol: float = 1e-12,
    atol: float = 1e-14,
) -> TargetPrediction:
    """Predict the target's attitude and docking port from an estimate at ``t[0]``.

    Propagates the torque-free Euler equations and quaternion kinematics (Eqs. 2-3 of
    Michael et al. 2013) with :func:`~mpc_docking.models.attitude.propagate_attitude`, then
    maps the docking point into the target's LVLH frame (see :mod:`mpc_docking.models.frames`).

    Parameters
    ----------
    quaternion : array_like, shape (4,)
        Estimated body -> reference quaternion at ``t[0]`` (scalar last).
    rate_body : array_like, shape (3,)
        Estimated body rates at ``t[0]``, rad/s.
    inertia : array_like, shape (3,)
        Principal moments of inertia, kg m^2.
    docking_point_body : array_like, shape (3,)
        Docking point in target body axes, m.
    t : array_like, shape (K,)
        Increasing absolute times, s.
    mean_motion : float
        Orbit mean motion n, rad/s.
    attitude_frame : {"inertial", "lvlh"}
        Attitude reference model, see :mod:`mpc_docking.models.frames`.
    """
    t = np.asarray(t, dtype=float)
    x0 = np.concatenate([np.asarray(rate_body, dtype=float), np.asarray(quaternion, dtype=float)])
    x = propagate_attitude(x0, inertia, t, rtol=rtol, atol=atol)
    w, q = x[:, :3], x[:, 3:]
    d = np.asarray(docking_point_body, dtype=float)
    R = body_to_lvlh(q, t, mean_motion, attitude_frame)
    return TargetPrediction(
        t=t,
        rate_body=w,
        quaternion=q,
        R_body_to_lvlh=R,
        port_lvlh=R @ d,
        port_velocity_lvlh=point_velocity_lvlh(q, w, d, t, mean_motion, attitude_frame),
    )
