"""Hill-Clohessy-Wiltshire relative translation, discretized exactly.

Frame: the target's LVLH frame, x radial (away from Earth), y along-track, z orbit normal.
State ``x = [x, y, z, x_dot, y_dot, z_dot]`` (m, m/s); input ``v = [vx, vy, vz]`` is a thrust
*force* in LVLH axes (N) acting on a servicer of mass ``M`` (kg), as in Michael et al. (2013),
Eq. (1)::

    x_ddot =  2 n y_dot + 3 n^2 x + vx / M
    y_ddot = -2 n x_dot           + vy / M
    z_ddot =          -n^2 z      + vz / M
"""

from __future__ import annotations

import numba
import numpy as np
from numpy.typing import NDArray
from scipy.linalg import expm

from mpc_docking.models.conventions import mean_motion as mean_motion  # re-exported
from mpc_docking.models.layout import as_kernel_array

FloatArray = NDArray[np.float64]


def continuous_matrices(n: float, mass_kg: float) -> tuple[FloatArray, FloatArray]:
    """Continuous-time HCW matrices ``(A, B)`` with ``x_dot = A x + B v`` (v a force, N)."""
    A = np.zeros((6, 6))
    A[0:3, 3:6] = np.eye(3)
    A[3, 0] = 3.0 * n**2
    A[3, 4] = 2.0 * n
    A[4, 3] = -2.0 * n
    A[5, 2] = -(n**2)
    B = np.zeros((6, 3))
    B[3:6, :] = np.eye(3) / mass_kg
    return A, B


def discretize_zoh(A: FloatArray, B: FloatArray, dt: float) -> tuple[FloatArray, FloatArray]:
    """Exact zero-order-hold discretization by the matrix exponential of the augmented system.

    ``expm([[A, B], [0, 0]] dt) = [[Ad, Bd], [0, I]]``, so ``x[k+1] = Ad x[k] + Bd u[k]`` holds
    exactly for inputs held constant on ``[t_k, t_k + dt)``.
    """
    nx, nu = B.shape
    M = np.zeros((nx + nu, nx + nu))
    M[:nx, :nx] = A
    M[:nx, nx:] = B
    E = expm(M * dt)
    return E[:nx, :nx], E[:nx, nx:]


def hcw_discrete(n: float, mass_kg: float, dt: float) -> tuple[FloatArray, FloatArray]:
    """Exact ZOH discretization ``(Ad, Bd)`` of the HCW model for step ``dt`` (s)."""
    A, B = continuous_matrices(n, mass_kg)
    return discretize_zoh(A, B, dt)


def cw_state_transition(n: float, t: float) -> FloatArray:
    """Closed-form Clohessy-Wiltshire state-transition matrix ``Phi(t)`` (6x6).

    Standard form (e.g. Alfriend et al. 2009, Sec. 5.2) for the state ordering of this module.
    """
    s, c = np.sin(n * t), np.cos(n * t)
    Phi = np.zeros((6, 6))
    # in-plane position rows
    Phi[0, 0] = 4.0 - 3.0 * c
    Phi[0, 3] = s / n
    Phi[0, 4] = 2.0 * (1.0 - c) / n
    Phi[1, 0] = 6.0 * (s - n * t)
    Phi[1, 1] = 1.0
    Phi[1, 3] = -2.0 * (1.0 - c) / n
    Phi[1, 4] = (4.0 * s - 3.0 * n * t) / n
    # in-plane velocity rows
    Phi[3, 0] = 3.0 * n * s
    Phi[3, 3] = c
    Phi[3, 4] = 2.0 * s
    Phi[4, 0] = -6.0 * n * (1.0 - c)
    Phi[4, 3] = -2.0 * s
    Phi[4, 4] = 4.0 * c - 3.0
    # out-of-plane harmonic oscillator
    Phi[2, 2] = c
    Phi[2, 5] = s / n
    Phi[5, 2] = -n * s
    Phi[5, 5] = c
    return Phi


def hcw_discrete_closed_form(
    n: float, mass_kg: float, dts: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """Exact ZOH matrices for many step lengths at once, from the closed-form CW solution.

    ``Ad(T) = Phi(T)`` (:func:`cw_state_transition`) and ``Bd(T) = int_0^T Phi(s) ds B``
    integrated analytically, with ``S = sin nT``, ``C = cos nT``; equal to
    :func:`discretize_zoh` (tested) but vectorized and free of ``expm``.

    Parameters
    ----------
    n : float
        Mean motion, rad/s.
    mass_kg : float
        Servicer mass, kg (the input is a force).
    dts : ndarray, shape (K,)
        Step lengths, s (zero allowed).

    Returns
    -------
    Ad : ndarray, shape (K, 6, 6)
    Bd : ndarray, shape (K, 6, 3)
    """
    T = as_kernel_array(dts, (-1,))
    Ad, Bd = np.zeros((T.size, 6, 6)), np.zeros((T.size, 6, 3))
    _closed_form(float(n), float(mass_kg), T, Ad, Bd)
    return Ad, Bd


def _closed_form_py(n: float, mass_kg: float, T: FloatArray, Ad: FloatArray,
                    Bd: FloatArray) -> None:
    """The entries of :func:`hcw_discrete_closed_form` (``Ad``, ``Bd`` zero on entry), one
    step length at a time (the controller builds them every control period: as numpy
    expressions they were some forty array operations of per-call overhead)."""
    n2 = n * n
    for k in range(T.size):
        nT = n * T[k]
        s, c = np.sin(nT), np.cos(nT)
        h = np.sin(0.5 * nT)
        omc = 2.0 * (h * h)  # 1 - cos(nT) without cancellation
        x2 = nT * nT  # nT - sin(nT): series below 0.1 rad (error < 1e-19 relative)
        if abs(nT) < 0.1:
            xms = nT * x2 / 6.0 * (1.0 - x2 / 20.0 * (1.0 - x2 / 42.0 * (1.0 - x2 / 72.0)))
        else:
            xms = nT - s
        A = Ad[k]
        A[0, 0] = 1.0 + 3.0 * omc
        A[0, 3] = s / n
        A[0, 4] = 2.0 * omc / n
        A[1, 0] = -6.0 * xms
        A[1, 1] = 1.0
        A[1, 3] = -2.0 * omc / n
        A[1, 4] = (s - 3.0 * xms) / n
        A[3, 0] = 3.0 * n * s
        A[3, 3] = c
        A[3, 4] = 2.0 * s
        A[4, 0] = -6.0 * n * omc
        A[4, 3] = -2.0 * s
        A[4, 4] = 1.0 - 4.0 * omc
        A[2, 2] = c
        A[2, 5] = s / n
        A[5, 2] = -n * s
        A[5, 5] = c
        G = Bd[k]  # int_0^T of the velocity columns of Phi, over the mass
        G[0, 0] = omc / n2 / mass_kg
        G[1, 0] = -2.0 * xms / n2 / mass_kg
        G[3, 0] = s / n / mass_kg
        G[4, 0] = -2.0 * omc / n / mass_kg
        G[0, 1] = 2.0 * xms / n2 / mass_kg
        G[1, 1] = (4.0 * omc / n2 - 1.5 * (T[k] * T[k])) / mass_kg
        G[3, 1] = 2.0 * omc / n / mass_kg
        G[4, 1] = (4.0 * s - 3.0 * nT) / n / mass_kg
        G[2, 2] = omc / n2 / mass_kg
        G[5, 2] = s / n / mass_kg


_closed_form = numba.njit(cache=True, nogil=True)(_closed_form_py)
