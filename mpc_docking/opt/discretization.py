"""Exact-discretization linearization of the servicer's attitude dynamics.

For the reference attitude states ``x_ref[k]`` (nodes) and torques ``m_ref[k]`` (held on
``[t_k, t_k + dt)``), integrate on every interval at once the nonlinear dynamics and their
sensitivities (multiple-shooting, as exact-discretization SCP methods do)::

    x_dot   = f(x, m)                       x(t_k)   = x_ref[k]
    Phi_dot = A(x) Phi                      Phi(t_k) = I
    Psi_dot = A(x) Psi + B                  Psi(t_k) = 0

so that ``x[k+1] ~= phi_k + Phi_k (x[k] - x_ref[k]) + Psi_k (m[k] - m_ref[k])`` to first order,
with ``phi_k`` the exact flow from the reference node.  The integration is a classical RK4
with ``substeps`` steps per interval (compiled: :mod:`mpc_docking.opt.attitude_kernels`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from mpc_docking.models.layout import as_kernel_array
from mpc_docking.opt.attitude_kernels import discretize_kernel, rollout_kernel
from mpc_docking.opt.grid_limits import RK4_ROTATION_LIMIT as RK4_ROTATION_LIMIT  # re-exported
from mpc_docking.opt.grid_limits import intervals_for_rate as intervals_for_rate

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


def _interval_lengths(dt: float | FloatArray, n: int) -> FloatArray:
    if isinstance(dt, float | int):
        return np.full(n, float(dt))
    a = np.asarray(dt, dtype=np.float64)
    return as_kernel_array(a if a.shape == (n,) else np.broadcast_to(a, (n,)), (n,))


def _inertia(inertia: FloatArray) -> FloatArray:
    return as_kernel_array(inertia, (3,))


def _discretize(x_ref: FloatArray, m_ref: FloatArray, dt: float | FloatArray,
                inertia: FloatArray, substeps: int,
                sensitivities: bool) -> tuple[FloatArray, FloatArray]:
    m = as_kernel_array(m_ref, (-1, 3))
    n = m.shape[0]
    x = as_kernel_array(np.asarray(x_ref)[:n], (n, 7))
    return discretize_kernel(x, m, _interval_lengths(dt, n), _inertia(inertia), int(substeps),
                             sensitivities)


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
    flow, P = _discretize(x_ref, m_ref, dt, inertia, substeps, sensitivities=True)
    return AttitudeDiscretization(flow=flow, A=np.ascontiguousarray(P[:, :, :7]),
                                  B=np.ascontiguousarray(P[:, :, 7:]))


def attitude_flow(
    x_ref: FloatArray,
    m_ref: FloatArray,
    dt: float | FloatArray,
    inertia: FloatArray,
    *,
    substeps: int = 2,
) -> FloatArray:
    """The flows ``phi_k`` of :func:`discretize_attitude` without the sensitivities
    (bitwise equal to its ``flow``: the same operations on the states), shape (N, 7)."""
    return _discretize(x_ref, m_ref, dt, inertia, substeps, sensitivities=False)[0]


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
    have zero defect with respect to that discretization (the same compiled RK4 step,
    :func:`~mpc_docking.opt.attitude_kernels.rollout_kernel`).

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
    mm = as_kernel_array(m, (-1, 3))
    return rollout_kernel(as_kernel_array(x0, (7,)), mm,
                          _interval_lengths(dt, mm.shape[0]), _inertia(inertia), int(substeps))
