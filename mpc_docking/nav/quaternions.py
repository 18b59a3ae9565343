"""Quaternion helpers of the filters' hot paths (scalar last, ``R(p (x) q) = R(p) R(q)``, as
:class:`scipy.spatial.transform.Rotation`; tests/test_nav_sensors.py holds them against it).

scipy's ``Rotation`` costs some 70 us per construction; a filter step makes about twenty, so
the filters and sensors use these numpy forms of the same maps: the Hamilton product
(:func:`mpc_docking.models.torque_free.qmul`), the conjugate, and the exponential and
logarithm between rotation vectors (rad) and unit quaternions::

    exp(v) = [sin(|v|/2) v/|v|, cos(|v|/2)],     log(q) = 2 atan2(|q_v|, |q_s|) sign(q_s) q_v/|q_v|

(``log`` returns the rotation vector of the shorter rotation, ``|v| <= pi``, for ``q`` and
``-q`` alike).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mpc_docking.models.attitude import rotation_matrix
from mpc_docking.models.torque_free import qmul as _qmul

FloatArray = NDArray[np.float64]


def qmul(p: ArrayLike, q: ArrayLike) -> FloatArray:
    """``p (x) q`` (broadcast over leading axes)."""
    return _qmul(np.asarray(p, dtype=float), np.asarray(q, dtype=float))


def qconj(q: ArrayLike) -> FloatArray:
    """The conjugate (inverse of a unit quaternion) ``[-q_v, q_s]``."""
    out = np.array(q, dtype=float)
    out[..., :3] *= -1.0
    return out


def qexp(v: ArrayLike) -> FloatArray:
    """The unit quaternion of the rotation vector ``v`` (3,), rad."""
    vv = np.asarray(v, dtype=float).reshape(3)
    angle = math.sqrt(float(vv @ vv))
    # sin(a/2)/a by its series below 1e-4 rad (error < 1e-18)
    k = math.sin(0.5 * angle) / angle if angle > 1e-4 else 0.5 - angle * angle / 48.0
    return np.array([k * vv[0], k * vv[1], k * vv[2], math.cos(0.5 * angle)])


def qlog(q: ArrayLike) -> FloatArray:
    """The rotation vector (3,) of the unit quaternion ``q`` (the shorter rotation), rad."""
    qq = np.asarray(q, dtype=float).reshape(4)
    if qq[3] < 0.0:
        qq = -qq
    s = math.sqrt(float(qq[:3] @ qq[:3]))
    angle = 2.0 * math.atan2(s, float(qq[3]))
    k = angle / s if s > 1e-8 else 2.0 / float(qq[3]) * (1.0 - s * s / (3.0 * qq[3] ** 2))
    out: FloatArray = k * qq[:3]
    return out


def rotate(q: ArrayLike, v: ArrayLike) -> FloatArray:
    """``R(q) v``: a body vector in the reference frame."""
    out: FloatArray = rotation_matrix(q) @ np.asarray(v, dtype=float)
    return out


def same_hemisphere(q: FloatArray, hint: FloatArray) -> FloatArray:
    """``q`` or ``-q``, whichever is closer to ``hint`` (the same rotation)."""
    return -q if float(q @ hint) < 0.0 else q
