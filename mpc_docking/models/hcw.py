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

import functools
from collections.abc import Iterator
from dataclasses import dataclass

import numba
import numpy as np
from numpy.typing import ArrayLike, NDArray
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


BODY_HELD_NODES = 3
"""Gauss-Legendre nodes per interval of :func:`body_held_input`.  The ``p``-point rule's
remainder is ``T^(2p+1) (p!)^4 / ((2p+1) ((2p)!)^3) f^(2p)``; for a body turning at ``w`` the
integrand's velocity rows ``(R - I) / M`` give ``f^(2p) ~ w^(2p) / M``, the position rows
``(T - tau) (R - I) / M`` ``~ 2p w^(2p-1) / M``: with 3 nodes the matrices are exact to
``5e-7 T (w T)^6 / M`` (velocity) and ``3e-6 T^2 (w T)^5 / M`` (position) per newton --
at 5 deg/s over 2 s and 5 N, 1e-13 m/s and 1e-10 m (tests/test_body_held_thrust.py)."""


@functools.lru_cache(maxsize=8)
def _legendre(nodes: int) -> tuple[FloatArray, FloatArray]:
    xi, wi = np.polynomial.legendre.leggauss(int(nodes))
    return xi, wi


def gauss_nodes(dts: ArrayLike, nodes: int = BODY_HELD_NODES) -> tuple[FloatArray, FloatArray]:
    """Gauss-Legendre nodes ``tau`` (K, p) in ``[0, T_k]`` and their weights (K, p), s, for
    the step lengths ``dts`` (K,): ``int_0^T f(tau) dtau ~= sum_j w_j f(tau_j)``."""
    xi, wi = _legendre(int(nodes))
    T = np.asarray(dts, dtype=float).reshape(-1, 1)
    tau: FloatArray = 0.5 * T * (1.0 + xi[None, :])
    weights: FloatArray = 0.5 * T * wi[None, :]
    return tau, weights


@dataclass(frozen=True)
class HeldQuadrature:
    """The quadrature of :func:`body_held_input` on K steps: nodes ``tau`` (K, p), s, their
    ``weights`` (K, p), s, and ``G = Phi(T - tau) B`` (K, p, 6, 3) (per newton); unpacks as
    ``tau, weights, G``."""

    tau: FloatArray
    weights: FloatArray
    G: FloatArray

    def __iter__(self) -> Iterator[FloatArray]:
        return iter((self.tau, self.weights, self.G))


def held_quadrature(n: float, mass_kg: float, dts: ArrayLike,
                    nodes: int = BODY_HELD_NODES) -> HeldQuadrature:
    """:class:`HeldQuadrature` of the steps ``dts`` (K,), s: what :func:`body_held_input`
    needs besides the turns (it depends on the grid only: computed once per grid)."""
    T = np.asarray(dts, dtype=float).reshape(-1)
    tau, w = gauss_nodes(T, nodes)
    K, p = tau.shape
    Phi = hcw_discrete_closed_form(n, mass_kg, (T[:, None] - tau).ravel())[0]
    G: FloatArray = np.ascontiguousarray(Phi[:, :, 3:].reshape(K, p, 6, 3) / mass_kg)
    return HeldQuadrature(tau, w, G)


def body_held_input(Bd: FloatArray, turn: FloatArray, quad: HeldQuadrature) -> FloatArray:
    """Input matrices of a force held in the servicer's *body* axes over each step.

    The input ``u_k`` is the LVLH force at the step's start; the thrusters then hold it
    in body axes (:class:`~mpc_docking.sim.plant.TruthPlant`), so at ``t_k + tau`` the LVLH
    force is ``R_k(tau) u_k`` with ``R_k(tau) = R_lvlh<-body(t_k + tau) R_lvlh<-body(t_k)^T``
    the body's turn seen in LVLH since the step began.  The exact input matrix is::

        Bb_k = int_0^T Phi(T - tau) B R_k(tau) dtau
             = Bd_k + int_0^T Phi(T - tau) B (R_k(tau) - I) dtau

    (``Bd_k``: the LVLH-held ZOH matrix, :func:`hcw_discrete_closed_form`).  The second term
    is integrated by the Gauss-Legendre rule of ``quad`` (:func:`held_quadrature`): it is
    O(w T) of ``Bd`` itself, and the rule leaves ``O((w T)^(2p))`` of the velocity impulse
    and ``O((w T)^(2p-1))`` of the position's (:data:`BODY_HELD_NODES`); a body that does
    not turn (``R_k = I``) gives ``Bd`` exactly (bit for bit).

    Parameters
    ----------
    Bd : ndarray, shape (K, 6, 3)
        LVLH-held input matrices of the steps.
    turn : ndarray, shape (K, p, 3, 3)
        ``R_k(tau_j)`` at the quadrature's nodes.
    quad : HeldQuadrature
        The steps' quadrature.

    Returns
    -------
    ndarray, shape (K, 6, 3)
    """
    if turn.shape != (*quad.tau.shape, 3, 3):
        raise ValueError(f"turn must have shape {(*quad.tau.shape, 3, 3)}, got {turn.shape}")
    D = turn - np.eye(3)
    out: FloatArray = Bd + np.einsum("kj,kjab,kjbc->kac", quad.weights, quad.G, D)
    return out
