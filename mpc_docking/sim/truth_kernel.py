"""Compiled (Numba) right-hand side of the truth plant's ODE, servicer attitude free.

The truth plant integrates its 26 states by DOP853 at tight tolerances: about 60 calls of
the right-hand side per control period, 12 000 per 420 s docking, in which the Python
arithmetic on 3-vectors cost about 25 us a call (a third of the plant's time).  The same
operations are written here as scalar code and compiled once per machine (``cache=True``).

The equations (:class:`~mpc_docking.sim.plant._TruthRhs`): point-mass gravity with the
optional J2 term for both spacecraft (the servicer's as an ECI offset from the target),
the servicer's body-frame thrust acceleration rotated by its unit quaternion, and both
attitudes' Euler equations with ``q_dot = 0.5 Omega(w) q`` (scalar-last), each body under
the gravity-gradient torque of its own position when the flag is set
(``T = 3 mu / |r|^5 r_b x (J r_b)``, ``r_b = R(q)^T r`` the body's ECI position in its
axes: :func:`mpc_docking.models.attitude.gravity_gradient_torque`).
tests/test_kernels.py holds them against the vector formulas of :mod:`mpc_docking.sim.orbit`
and :mod:`mpc_docking.models.attitude`.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import cast

import numba
import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

_jit = numba.njit(cache=True, nogil=True)

CONSTANTS = 15
"""Length of the constants vector: ``mu``, the J2 coefficient ``1.5 J2 mu R_E^2`` (0 without
J2), the target's and the servicer's principal inertias, the servicer's body-frame thrust
acceleration and torque (held over the step), the gravity-gradient flag (1 on, 0 off)."""


def _gravity_py(x: float, y: float, z: float, mu: float,
                k_j2: float) -> tuple[float, float, float]:
    """Gravity at the ECI position ``(x, y, z)``, m/s^2 (point mass, and J2 when
    ``k_j2 = 1.5 J2 mu R_E^2`` is not 0)."""
    r2 = x * x + y * y + z * z
    rn = np.sqrt(r2)
    c = -mu / (r2 * rn)
    ax, ay, az = c * x, c * y, c * z
    if k_j2 != 0.0:
        s = z * z / r2
        k = k_j2 / (r2 * r2 * rn)
        f = 1.0 - 5.0 * s
        ax, ay, az = ax - k * x * f, ay - k * y * f, az - k * z * (3.0 - 5.0 * s)
    return ax, ay, az


_gravity = _jit(_gravity_py)
gravity_py = _gravity_py
"""The uncompiled gravity, for the plant's held-attitude right-hand side."""


def _attitude_py(y: FloatArray, i: int, J1: float, J2: float, J3: float, m1: float,
                 m2: float, m3: float, out: FloatArray) -> None:
    """``out[i:i+7]``: Euler's equations and the quaternion kinematics of ``y[i:i+7]``."""
    w1, w2, w3 = y[i], y[i + 1], y[i + 2]
    qi, qj, qk, ql = y[i + 3], y[i + 4], y[i + 5], y[i + 6]
    out[i] = ((J2 - J3) * w2 * w3 + m1) / J1
    out[i + 1] = ((J3 - J1) * w1 * w3 + m2) / J2
    out[i + 2] = ((J1 - J2) * w1 * w2 + m3) / J3
    out[i + 3] = 0.5 * (w3 * qj - w2 * qk + w1 * ql)
    out[i + 4] = 0.5 * (-w3 * qi + w1 * qk + w2 * ql)
    out[i + 5] = 0.5 * (w2 * qi - w1 * qj + w3 * ql)
    out[i + 6] = -0.5 * (w1 * qi + w2 * qj + w3 * qk)


_attitude = _jit(_attitude_py)
attitude_py = _attitude_py
"""The uncompiled attitude equations, for the plant's held-attitude right-hand side."""


def _gravity_gradient_py(x: float, y: float, z: float, qi: float, qj: float, qk: float,
                         ql: float, J1: float, J2: float, J3: float,
                         mu: float) -> tuple[float, float, float]:
    """Gravity-gradient torque in body axes, N m, on a rigid body of principal inertias
    ``(J1, J2, J3)`` (kg m^2) at the ECI position ``(x, y, z)`` (m) with attitude ``q``
    (body -> ECI, scalar last; normalized here)::

        T = 3 mu / |r|^5  r_b x (J r_b),   r_b = R(q)^T r
    """
    n = np.sqrt(qi * qi + qj * qj + qk * qk + ql * ql)
    # the conjugate rotation (ECI -> body): u = -[qi, qj, qk]
    ui, uj, uk, s = -qi / n, -qj / n, -qk / n, ql / n
    c1, c2, c3 = uj * z - uk * y, uk * x - ui * z, ui * y - uj * x
    b1 = x + 2.0 * (s * c1 + uj * c3 - uk * c2)
    b2 = y + 2.0 * (s * c2 + uk * c1 - ui * c3)
    b3 = z + 2.0 * (s * c3 + ui * c2 - uj * c1)
    r2 = x * x + y * y + z * z
    k = 3.0 * mu / (r2 * r2 * np.sqrt(r2))
    return (k * (J3 - J2) * b2 * b3, k * (J1 - J3) * b3 * b1, k * (J2 - J1) * b1 * b2)


_gravity_gradient = _jit(_gravity_gradient_py)
gravity_gradient_py = _gravity_gradient_py
"""The uncompiled gravity-gradient torque, for the plant's held-attitude right-hand side."""


def _truth_rhs_py(y: FloatArray, c: FloatArray) -> FloatArray:
    """``y_dot`` of ``y = [r_T, v_T, x_att_T, dr, dv, x_att_S]`` with the constants ``c``
    (:data:`CONSTANTS`)."""
    out = np.empty(26)
    mu, k_j2 = c[0], c[1]
    gx, gy, gz = _gravity(y[0], y[1], y[2], mu, k_j2)
    sx, sy, sz = _gravity(y[0] + y[13], y[1] + y[14], y[2] + y[15], mu, k_j2)
    # the thrust acceleration rotated to ECI by the unit quaternion of the servicer:
    # v' = v + 2 ql (u x v) + 2 u x (u x v), u = [qi, qj, qk]
    qi, qj, qk, ql = y[22], y[23], y[24], y[25]
    n = np.sqrt(qi * qi + qj * qj + qk * qk + ql * ql)
    qi, qj, qk, ql = qi / n, qj / n, qk / n, ql / n
    v1, v2, v3 = c[8], c[9], c[10]
    c1, c2, c3 = qj * v3 - qk * v2, qk * v1 - qi * v3, qi * v2 - qj * v1
    a1 = v1 + 2.0 * (ql * c1 + qj * c3 - qk * c2)
    a2 = v2 + 2.0 * (ql * c2 + qk * c1 - qi * c3)
    a3 = v3 + 2.0 * (ql * c3 + qi * c2 - qj * c1)
    out[0], out[1], out[2] = y[3], y[4], y[5]
    out[3], out[4], out[5] = gx, gy, gz
    tt1, tt2, tt3, ts1, ts2, ts3 = 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    if c[14] != 0.0:
        tt1, tt2, tt3 = _gravity_gradient(y[0], y[1], y[2], y[9], y[10], y[11], y[12],
                                          c[2], c[3], c[4], mu)
        ts1, ts2, ts3 = _gravity_gradient(y[0] + y[13], y[1] + y[14], y[2] + y[15],
                                          qi, qj, qk, ql, c[5], c[6], c[7], mu)
    _attitude(y, 6, c[2], c[3], c[4], tt1, tt2, tt3, out)
    out[13], out[14], out[15] = y[16], y[17], y[18]
    out[16], out[17], out[18] = sx - gx + a1, sy - gy + a2, sz - gz + a3
    _attitude(y, 19, c[5], c[6], c[7], c[11] + ts1, c[12] + ts2, c[13] + ts3, out)
    return out


truth_rhs = cast(Callable[[FloatArray, FloatArray], FloatArray], _jit(_truth_rhs_py))
"""The compiled :func:`_truth_rhs_py`: ``truth_rhs(y, constants)`` (both float64,
C-contiguous: one machine-code version)."""


def compile_truth_kernel() -> None:
    """Compile (or load from the cache) :func:`truth_rhs` now (a process that starts workers
    calls it first, as :func:`~mpc_docking.guidance.docking_kernels.compile_kernels`)."""
    y = np.zeros(26)
    y[0], y[9], y[25] = 7e6, 1.0, 1.0
    truth_rhs(y, np.ones(CONSTANTS))
