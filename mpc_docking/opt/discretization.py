"""Exact-discretization linearization of the servicer's attitude dynamics (numpy only).

For the reference attitude states ``x_ref[k]`` (nodes) and torques ``m_ref[k]`` (held on
``[t_k, t_k + dt)``), integrate on every interval at once the nonlinear dynamics and their
sensitivities (multiple-shooting, as exact-discretization SCP methods do)::

    x_dot   = f(x, m)                       x(t_k)   = x_ref[k]
    Phi_dot = A(x) Phi                      Phi(t_k) = I
    Psi_dot = A(x) Psi + B                  Psi(t_k) = 0

so that ``x[k+1] ~= phi_k + Phi_k (x[k] - x_ref[k]) + Psi_k (m[k] - m_ref[k])`` to first order,
with ``phi_k`` the exact flow from the reference node.  The integration is a classical RK4
with ``substeps`` steps per interval, vectorized over the N intervals.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from mpc_docking.models.attitude import attitude_jacobians, attitude_rhs, scalar_attitude_rhs

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class AttitudeDiscretization:
    """Affine model of the attitude flow on each interval.

    Attributes
    ----------
    flow : ndarray, shape (N, 7)
        ``phi_k``: the nonlinear flow from ``x_ref[k]`` under ``m_ref[k]`` after ``dt``.
    A : ndarray, shape (N, 7, 7)
        ``d phi_k / d x_k``.
    B : ndarray, shape (N, 7, 3)
        ``d phi_k / d m_k``.
    """

    flow: FloatArray
    A: FloatArray
    B: FloatArray

    def defects(self, x_ref: FloatArray) -> FloatArray:
        """Dynamic infeasibility of the reference, ``phi_k - x_ref[k+1]`` (shape (N, 7))."""
        return self.flow - x_ref[1:]


def _augmented_rhs(z: FloatArray, m: FloatArray, inertia: FloatArray) -> FloatArray:
    """RHS of the stacked [x (7), Phi (49), Psi (21)] system, shape (N, 77)."""
    n = z.shape[0]
    x = z[:, :7]
    Phi = z[:, 7:56].reshape(n, 7, 7)
    Psi = z[:, 56:].reshape(n, 7, 3)
    A, B = attitude_jacobians(x, inertia)
    out = np.empty_like(z)
    out[:, :7] = attitude_rhs(x, inertia, m)
    out[:, 7:56] = (A @ Phi).reshape(n, 49)
    out[:, 56:] = (A @ Psi + B).reshape(n, 21)
    return out


def discretize_attitude(
    x_ref: FloatArray,
    m_ref: FloatArray,
    dt: float | FloatArray,
    inertia: FloatArray,
    *,
    substeps: int = 2,
) -> AttitudeDiscretization:
    """Linearize and discretize the servicer attitude dynamics about a reference.

    Parameters
    ----------
    x_ref : ndarray, shape (N+1, 7)
        Reference attitude states ``[w (rad/s, body), q]`` at the nodes (only the first N used).
    m_ref : ndarray, shape (N, 3)
        Reference body torques, N m.
    dt : float or ndarray, shape (N,)
        Interval length(s), s.
    inertia : ndarray, shape (3,)
        Principal moments of inertia, kg m^2.
    substeps : int
        RK4 steps per interval.
    """
    n = m_ref.shape[0]
    z = np.zeros((n, 77))
    z[:, :7] = x_ref[:n]
    z[:, 7:56] = np.tile(np.eye(7).ravel(), (n, 1))
    h = np.broadcast_to(np.asarray(dt, dtype=float), (n,))[:, None] / substeps
    for _ in range(substeps):
        k1 = _augmented_rhs(z, m_ref, inertia)
        k2 = _augmented_rhs(z + 0.5 * h * k1, m_ref, inertia)
        k3 = _augmented_rhs(z + 0.5 * h * k2, m_ref, inertia)
        k4 = _augmented_rhs(z + h * k3, m_ref, inertia)
        z = z + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    return AttitudeDiscretization(
        flow=z[:, :7], A=z[:, 7:56].reshape(n, 7, 7), B=z[:, 56:].reshape(n, 7, 3)
    )


def rollout_attitude(
    x0: FloatArray,
    m: FloatArray,
    dt: float | FloatArray,
    inertia: FloatArray,
    *,
    substeps: int = 2,
) -> FloatArray:
    """Simulate the nonlinear attitude dynamics under ZOH torques (single shooting).

    The same RK4 scheme and substeps as :func:`discretize_attitude`, so the rolled-out nodes
    have zero defect with respect to that discretization.  Scalar arithmetic keeps the
    sequential loop cheap (about 4 us per RK4 stage).

    Parameters
    ----------
    x0 : ndarray, shape (7,)
        Initial ``[w, q]``.
    m : ndarray, shape (N, 3)
        Body torques, N m.
    dt : float or ndarray, shape (N,)
        Interval lengths, s.
    inertia : ndarray, shape (3,)
        Principal moments of inertia, kg m^2.

    Returns
    -------
    ndarray, shape (N+1, 7)
    """
    n = m.shape[0]
    dts = np.broadcast_to(np.asarray(dt, dtype=float), (n,))
    f = scalar_attitude_rhs(inertia)

    out = np.empty((n + 1, 7))
    x = [float(v) for v in x0]
    out[0] = x
    mm = m.tolist()
    for k in range(n):
        h = float(dts[k]) / substeps
        m1, m2, m3 = mm[k]
        for _ in range(substeps):
            k1 = f(x, m1, m2, m3)
            k2 = f([a + 0.5 * h * b for a, b in zip(x, k1, strict=True)], m1, m2, m3)
            k3 = f([a + 0.5 * h * b for a, b in zip(x, k2, strict=True)], m1, m2, m3)
            k4 = f([a + h * b for a, b in zip(x, k3, strict=True)], m1, m2, m3)
            x = [
                a + h / 6.0 * (b + 2.0 * c + 2.0 * d + e)
                for a, b, c, d, e in zip(x, k1, k2, k3, k4, strict=True)
            ]
        out[k + 1] = x
    return out
