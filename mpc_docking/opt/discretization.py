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

import functools
import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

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


@functools.lru_cache(maxsize=32)
def _jacobian_pattern(
    inertia: tuple[float, float, float],
) -> tuple[NDArray[np.intp], NDArray[np.intp], FloatArray]:
    """The 30 nonzeros of ``A(x) = d x_dot / d x`` (7x7,
    :func:`~mpc_docking.models.attitude.attitude_jacobians`), each the product of one state
    component and a constant: flat indices into A, the source component of ``x`` and the
    coefficient (so ``A.flat[idx] = x[src] * coef`` rebuilds A exactly)."""
    J1, J2, J3 = inertia
    c1, c2, c3 = (J2 - J3) / J1, (J3 - J1) / J2, (J1 - J2) / J3
    entries: list[tuple[int, int, int, float]] = [  # (row, column, source, coefficient)
        (0, 1, 2, c1), (0, 2, 1, c1), (1, 0, 2, c2), (1, 2, 0, c2), (2, 0, 1, c3), (2, 1, 0, c3)]
    # 0.5 G(q) (quaternion rows, rate columns), G(q) w = Omega(w) q
    G = (((6, 1), (5, -1), (4, 1)), ((5, 1), (6, 1), (3, -1)), ((4, -1), (3, 1), (6, 1)),
         ((3, -1), (4, -1), (5, -1)))
    # 0.5 Omega(w) (quaternion rows and columns), zero diagonal
    Om = (((2, 1), (1, -1), (0, 1)), ((2, -1), (0, 1), (1, 1)), ((1, 1), (0, -1), (2, 1)),
          ((0, -1), (1, -1), (2, -1)))
    for i in range(4):
        for j, (s, sign) in enumerate(G[i]):
            entries.append((3 + i, j, s, 0.5 * sign))
        cols = [c for c in range(4) if c != i]
        for c, (s, sign) in zip(cols, Om[i], strict=True):
            entries.append((3 + i, 3 + c, s, 0.5 * sign))
    rows, cols_, srcs, coefs = zip(*entries, strict=True)
    return (np.array(rows) * 7 + np.array(cols_), np.array(srcs), np.array(coefs, dtype=float))


# q_dot = 0.5 (u1 v1 + u2 v2 + u3 v3) row by row (the terms of 0.5 Omega(w) q in order), with
# u = sign * a rate component and v a quaternion component: their indices into x and signs
_QU = np.array([[2, 2, 1, 0], [1, 0, 0, 1], [0, 1, 2, 2]])
_QS = np.array([[1.0, -1.0, 1.0, -1.0], [-1.0, 1.0, -1.0, -1.0], [1.0, 1.0, 1.0, -1.0]])
_QV = np.array([[4, 3, 3, 3], [5, 5, 4, 4], [6, 6, 6, 5]])


_EYE7 = np.eye(7)


class _AugmentedRhs:
    """RHS of the stacked system ``x`` (N, 7), ``P = [Phi | Psi]`` (N, 7, 10).

    Explicit component formulas: the same floating-point operations as
    :func:`~mpc_docking.models.attitude.attitude_rhs` and
    :func:`~mpc_docking.models.attitude.attitude_jacobians` (bitwise-equal results), from one
    gather of the state's components, without their per-call array construction (those take
    four times longer on the 30 intervals of a horizon).
    """

    def __init__(self, m: FloatArray, inertia: FloatArray) -> None:
        J = np.asarray(inertia, dtype=float)
        self.m, self.J = m, J
        self.dJ = np.array([J[1] - J[2], J[2] - J[0], J[0] - J[1]])
        self.idx, src, coef = _jacobian_pattern((float(J[0]), float(J[1]), float(J[2])))
        # one gather: A's 30 sources, the Euler products' pairs (3 + 3), u (12), v (12)
        self.gather = np.concatenate([src, [1, 0, 0], [2, 2, 1], _QU.ravel(), _QV.ravel()])
        self.scale = np.concatenate([coef, np.ones(6), _QS.ravel(), np.ones(12)])
        n = m.shape[0]
        self.A = np.zeros((n, 7, 7))
        self.B = np.zeros((7, 3))
        self.B[:3] = np.diag(1.0 / J)

    def __call__(self, x: FloatArray, P: FloatArray) -> tuple[FloatArray, FloatArray]:
        n = x.shape[0]
        g = x[:, self.gather] * self.scale
        self.A.reshape(n, 49)[:, self.idx] = g[:, :30]
        Pd = self.A @ P
        Pd[:, :, 7:] += self.B
        return self.rate(g), Pd

    def rate(self, g: FloatArray) -> FloatArray:
        """``x_dot`` from the gathered components ``g = x[:, gather] * scale``."""
        n = g.shape[0]
        xd = np.empty((n, 7))
        # Euler's equations (w_a w_b (J_b - J_c) + m) / J and q_dot = 0.5 Omega(w) q
        xd[:, :3] = (g[:, 30:33] * g[:, 33:36] * self.dJ + self.m) / self.J
        p = (g[:, 36:48] * g[:, 48:60]).reshape(n, 3, 4)
        xd[:, 3:] = 0.5 * (p[:, 0] + p[:, 1] + p[:, 2])
        return xd

    def state_rate(self, x: FloatArray) -> FloatArray:
        """``x_dot`` alone (the same operations as :meth:`__call__`'s)."""
        return self.rate(x[:, self.gather] * self.scale)


RK4_ROTATION_LIMIT = 2.0 * math.sqrt(2.0)
"""RK4's stability limit for a rotation: ``|w h| <= 2 sqrt(2)`` on the imaginary axis."""


def intervals_for_rate(rate_radps: float, span_s: float, substeps: int = 2) -> int:
    """The fewest equal intervals over ``span_s`` on which the attitude RK4 (``substeps``
    per interval) turns at most half its stability limit per substep at ``rate_radps``
    (:data:`RK4_ROTATION_LIMIT` / 2: room for the servicer's slews at twice the rate).  A
    coarser grid diverged: the screening grid of a 2000 s docking (15 intervals) turned the
    attitude of a 2.2 deg/s target 2.6 rad per substep (NaN in the initial plan)."""
    if not (rate_radps > 0.0 and span_s > 0.0):
        return 1
    return max(1, math.ceil(rate_radps * span_s / (substeps * 0.5 * RK4_ROTATION_LIMIT)))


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
    f = _AugmentedRhs(np.asarray(m_ref, dtype=float), inertia)
    x = np.array(x_ref[:n], dtype=float)
    P = np.zeros((n, 7, 10))
    P[:, :, :7] = _EYE7
    h = np.broadcast_to(np.asarray(dt, dtype=float), (n,))[:, None] / substeps
    hh, h6 = 0.5 * h, h / 6.0
    hP, hhP, h6P = h[:, :, None], hh[:, :, None], h6[:, :, None]
    for _ in range(substeps):
        k1x, k1P = f(x, P)
        k2x, k2P = f(x + hh * k1x, P + hhP * k1P)
        k3x, k3P = f(x + hh * k2x, P + hhP * k2P)
        k4x, k4P = f(x + h * k3x, P + hP * k3P)
        x = x + h6 * (k1x + 2.0 * k2x + 2.0 * k3x + k4x)
        P = P + h6P * (k1P + 2.0 * k2P + 2.0 * k3P + k4P)
    return AttitudeDiscretization(flow=x, A=np.ascontiguousarray(P[:, :, :7]),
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
    n = m_ref.shape[0]
    f = _AugmentedRhs(np.asarray(m_ref, dtype=float), inertia)
    x = np.array(x_ref[:n], dtype=float)
    h = np.broadcast_to(np.asarray(dt, dtype=float), (n,))[:, None] / substeps
    hh, h6 = 0.5 * h, h / 6.0
    for _ in range(substeps):
        k1x = f.state_rate(x)
        k2x = f.state_rate(x + hh * k1x)
        k3x = f.state_rate(x + hh * k2x)
        k4x = f.state_rate(x + h * k3x)
        x = x + h6 * (k1x + 2.0 * k2x + 2.0 * k3x + k4x)
    return x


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
    have zero defect with respect to that discretization.  The stages are written out in
    scalar arithmetic (the operations of :func:`~mpc_docking.models.attitude.scalar_attitude_rhs`
    in the same order), which keeps the sequential loop cheap (about 1.5 us per stage).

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
    dts = np.broadcast_to(np.asarray(dt, dtype=float), (n,)).tolist()
    J1, J2, J3 = (float(v) for v in np.asarray(inertia, dtype=float))
    c1, c2, c3 = (J2 - J3) / J1, (J3 - J1) / J2, (J1 - J2) / J3
    out = np.empty((n + 1, 7))
    out[0] = x0
    w1, w2, w3, qi, qj, qk, ql = (float(v) for v in x0)
    for k, (m1, m2, m3) in enumerate(m.tolist()):
        h = dts[k] / substeps
        hh, h6 = 0.5 * h, h / 6.0
        b1, b2, b3 = m1 / J1, m2 / J2, m3 / J3
        for _ in range(substeps):
            # the RK4 stages of models.attitude.scalar_attitude_rhs, written out
            a1, a2, a3 = c1 * w2 * w3 + b1, c2 * w1 * w3 + b2, c3 * w1 * w2 + b3
            a4 = 0.5 * (w3 * qj - w2 * qk + w1 * ql)
            a5 = 0.5 * (-w3 * qi + w1 * qk + w2 * ql)
            a6 = 0.5 * (w2 * qi - w1 * qj + w3 * ql)
            a7 = 0.5 * (-w1 * qi - w2 * qj - w3 * qk)
            y1, y2, y3 = w1 + hh * a1, w2 + hh * a2, w3 + hh * a3
            y4, y5, y6, y7 = qi + hh * a4, qj + hh * a5, qk + hh * a6, ql + hh * a7
            b_1, b_2, b_3 = c1 * y2 * y3 + b1, c2 * y1 * y3 + b2, c3 * y1 * y2 + b3
            b_4 = 0.5 * (y3 * y5 - y2 * y6 + y1 * y7)
            b_5 = 0.5 * (-y3 * y4 + y1 * y6 + y2 * y7)
            b_6 = 0.5 * (y2 * y4 - y1 * y5 + y3 * y7)
            b_7 = 0.5 * (-y1 * y4 - y2 * y5 - y3 * y6)
            y1, y2, y3 = w1 + hh * b_1, w2 + hh * b_2, w3 + hh * b_3
            y4, y5, y6, y7 = qi + hh * b_4, qj + hh * b_5, qk + hh * b_6, ql + hh * b_7
            c_1, c_2, c_3 = c1 * y2 * y3 + b1, c2 * y1 * y3 + b2, c3 * y1 * y2 + b3
            c_4 = 0.5 * (y3 * y5 - y2 * y6 + y1 * y7)
            c_5 = 0.5 * (-y3 * y4 + y1 * y6 + y2 * y7)
            c_6 = 0.5 * (y2 * y4 - y1 * y5 + y3 * y7)
            c_7 = 0.5 * (-y1 * y4 - y2 * y5 - y3 * y6)
            y1, y2, y3 = w1 + h * c_1, w2 + h * c_2, w3 + h * c_3
            y4, y5, y6, y7 = qi + h * c_4, qj + h * c_5, qk + h * c_6, ql + h * c_7
            d1, d2, d3 = c1 * y2 * y3 + b1, c2 * y1 * y3 + b2, c3 * y1 * y2 + b3
            d4 = 0.5 * (y3 * y5 - y2 * y6 + y1 * y7)
            d5 = 0.5 * (-y3 * y4 + y1 * y6 + y2 * y7)
            d6 = 0.5 * (y2 * y4 - y1 * y5 + y3 * y7)
            d7 = 0.5 * (-y1 * y4 - y2 * y5 - y3 * y6)
            w1 += h6 * (a1 + 2.0 * b_1 + 2.0 * c_1 + d1)
            w2 += h6 * (a2 + 2.0 * b_2 + 2.0 * c_2 + d2)
            w3 += h6 * (a3 + 2.0 * b_3 + 2.0 * c_3 + d3)
            qi += h6 * (a4 + 2.0 * b_4 + 2.0 * c_4 + d4)
            qj += h6 * (a5 + 2.0 * b_5 + 2.0 * c_5 + d5)
            qk += h6 * (a6 + 2.0 * b_6 + 2.0 * c_6 + d6)
            ql += h6 * (a7 + 2.0 * b_7 + 2.0 * c_7 + d7)
        out[k + 1] = (w1, w2, w3, qi, qj, qk, ql)
    return out
