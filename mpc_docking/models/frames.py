"""Reference frames and body-fixed points seen from the rotating target LVLH frame.

Two attitude models are offered (scenario field ``attitude_frame``):

``"inertial"`` (physical, default)
    Quaternions map body to an inertial frame ``I`` that coincides with the target's LVLH
    frame at ``t = 0``; body rates are inertial.  LVLH turns about its z axis at the mean
    motion ``n``, so ``C_lvlh_from_inertial(t) = Rz(n t)^T`` and a body-fixed point ``p``
    moves in LVLH with ``p_dot|_lvlh = C (R (w x d)) - omega_lvlh x p``, ``omega_lvlh = [0, 0, n]``.
``"lvlh"`` (Michael et al. 2013)
    Quaternions map body to LVLH, which is treated as inertial: ``C = I`` and no transport
    term.  This is the paper's simplification, kept to reproduce its figures.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial.transform import Rotation

from mpc_docking.models.attitude import cross, rotation_matrix
from mpc_docking.models.conventions import ATTITUDE_FRAMES as ATTITUDE_FRAMES  # re-exported
from mpc_docking.models.conventions import AttitudeFrame as AttitudeFrame

FloatArray = NDArray[np.float64]


def lvlh_rate(n: float, attitude_frame: AttitudeFrame) -> FloatArray:
    """Angular velocity of LVLH w.r.t. the attitude reference frame, in LVLH axes, rad/s."""
    return np.array([0.0, 0.0, n if attitude_frame == "inertial" else 0.0])


def lvlh_from_reference(t: ArrayLike, n: float, attitude_frame: AttitudeFrame) -> FloatArray:
    """Rotation ``C(t)`` taking attitude-reference-frame vectors to LVLH (shape (..., 3, 3))."""
    t = np.asarray(t, dtype=float)
    C = np.zeros((*t.shape, 3, 3))
    if attitude_frame == "lvlh":
        C[...] = np.eye(3)
        return C
    c, s = np.cos(n * t), np.sin(n * t)
    C[..., 0, 0], C[..., 0, 1] = c, s
    C[..., 1, 0], C[..., 1, 1] = -s, c
    C[..., 2, 2] = 1.0
    return C


def body_to_lvlh(
    q: ArrayLike, t: ArrayLike, n: float, attitude_frame: AttitudeFrame
) -> FloatArray:
    """Rotation matrix body -> LVLH, ``C(t) R(q)`` (shape (..., 3, 3))."""
    return lvlh_from_reference(t, n, attitude_frame) @ rotation_matrix(q)


def point_lvlh(
    q: ArrayLike, d_body: ArrayLike, t: ArrayLike, n: float, attitude_frame: AttitudeFrame
) -> FloatArray:
    """Position of body-fixed point ``d_body`` (m) relative to the body's CoM, in LVLH (m)."""
    R = body_to_lvlh(q, t, n, attitude_frame)
    result: FloatArray = np.einsum("...ij,j->...i", R, np.asarray(d_body))
    return result


def point_velocity_lvlh(
    q: ArrayLike,
    w: ArrayLike,
    d_body: ArrayLike,
    t: ArrayLike,
    n: float,
    attitude_frame: AttitudeFrame,
) -> FloatArray:
    """Velocity of body-fixed point ``d_body`` relative to the CoM, seen in LVLH (m/s).

    ``C R (w x d) - omega_lvlh x (C R d)`` -- the paper's ``R (w x d)`` plus the transport
    term of the rotating LVLH frame (zero for ``attitude_frame="lvlh"``).
    """
    R = body_to_lvlh(q, t, n, attitude_frame)
    d = np.asarray(d_body, dtype=float)
    w = np.asarray(w, dtype=float)
    p = np.einsum("...ij,j->...i", R, d)
    v = np.einsum("...ij,...j->...i", R, cross(w, d))
    result: FloatArray = v - cross(lvlh_rate(n, attitude_frame), p)
    return result

def model_attitude(
    x_att: FloatArray, C: FloatArray, omega_lvlh: FloatArray, attitude_frame: AttitudeFrame,
    q_hint: FloatArray | None = None,
) -> FloatArray:
    """Truth attitude state ``[w, q]`` (body -> ECI) expressed in the model's attitude frame."""
    if attitude_frame == "inertial":
        return x_att.copy()
    R = C @ rotation_matrix(x_att[3:])
    q = np.asarray(Rotation.from_matrix(R).as_quat(), dtype=float)
    if q_hint is not None and float(q @ q_hint) < 0.0:
        q = -q
    w = x_att[:3] - R.T @ omega_lvlh
    return np.concatenate([w, q])
