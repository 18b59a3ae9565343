"""Compiled (Numba) RK4 kernels of the servicer's attitude dynamics.

The controller evaluates the attitude flow and its sensitivities on every SCP iteration
(the linearization, the second-order correction, the merit and the rollouts of every
candidate): 30 intervals of 7 states and a 7x10 sensitivity each, a few hundred thousand
floating-point operations in all, which numpy spent in per-call overhead (0.3-0.8 ms per
call).  Written here as scalar loops and compiled once per machine (``cache=True``: the
machine code is kept beside this file, or in Numba's user cache when that is read-only).

One RK4 step, :func:`_rk4_step_py`, integrates for all three uses (the flows with or
without their sensitivities, the rollout), so the flow is the same to the last bit with or
without sensitivities, and a rollout has zero defect with respect to the discretization.
The dynamics are those of :func:`~mpc_docking.models.attitude.attitude_rhs` (Euler's
equations, ``q_dot = 0.5 Omega(w) q``, scalar-last), their Jacobian that of
:func:`~mpc_docking.models.attitude.attitude_jacobians` (tests/test_kernels.py holds all
three against the generic formulas).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import cast

import numba
import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

_jit = numba.njit(cache=True, nogil=True)


def _stage_py(y: FloatArray, c: FloatArray, b: FloatArray, out: FloatArray) -> None:
    """``out = f(y)``: Euler's equations with ``c = ((J2-J3)/J1, ...)``, ``b = m / J`` and
    the quaternion kinematics."""
    w1, w2, w3, qi, qj, qk, ql = y[0], y[1], y[2], y[3], y[4], y[5], y[6]
    out[0] = c[0] * w2 * w3 + b[0]
    out[1] = c[1] * w1 * w3 + b[1]
    out[2] = c[2] * w1 * w2 + b[2]
    out[3] = 0.5 * (w3 * qj - w2 * qk + w1 * ql)
    out[4] = 0.5 * (-w3 * qi + w1 * qk + w2 * ql)
    out[5] = 0.5 * (w2 * qi - w1 * qj + w3 * ql)
    out[6] = 0.5 * (-w1 * qi - w2 * qj - w3 * qk)


_stage = cast(Callable[..., None], _jit(_stage_py))


def _sensitivity_py(y: FloatArray, c: FloatArray, jinv: FloatArray, P: FloatArray,
                    out: FloatArray) -> None:
    """``out = A(y) P + [0 | B]`` for ``P = [Phi | Psi]`` (7x10), ``B = [diag(1/J); 0]``."""
    w1, w2, w3, qi, qj, qk, ql = y[0], y[1], y[2], y[3], y[4], y[5], y[6]
    for j in range(10):
        p1, p2, p3, p4, p5, p6, p7 = P[0, j], P[1, j], P[2, j], P[3, j], P[4, j], P[5, j], P[6, j]
        out[0, j] = c[0] * (w3 * p2 + w2 * p3)
        out[1, j] = c[1] * (w3 * p1 + w1 * p3)
        out[2, j] = c[2] * (w2 * p1 + w1 * p2)
        out[3, j] = 0.5 * (ql * p1 - qk * p2 + qj * p3 + w3 * p5 - w2 * p6 + w1 * p7)
        out[4, j] = 0.5 * (qk * p1 + ql * p2 - qi * p3 - w3 * p4 + w1 * p6 + w2 * p7)
        out[5, j] = 0.5 * (-qj * p1 + qi * p2 + ql * p3 + w2 * p4 - w1 * p5 + w3 * p7)
        out[6, j] = 0.5 * (-qi * p1 - qj * p2 - qk * p3 - w1 * p4 - w2 * p5 - w3 * p6)
    for i in range(3):
        out[i, 7 + i] += jinv[i]


_sensitivity = cast(Callable[..., None], _jit(_sensitivity_py))


def _constants_py(inertia: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Euler's coefficients ``c = ((J2-J3)/J1, (J3-J1)/J2, (J1-J2)/J3)`` and ``1 / J``."""
    J1, J2, J3 = inertia[0], inertia[1], inertia[2]
    c = np.empty(3)
    c[0], c[1], c[2] = (J2 - J3) / J1, (J3 - J1) / J2, (J1 - J2) / J3
    jinv = np.empty(3)
    jinv[0], jinv[1], jinv[2] = 1.0 / J1, 1.0 / J2, 1.0 / J3
    return c, jinv


_constants = cast(Callable[..., tuple[FloatArray, FloatArray]], _jit(_constants_py))


def _rk4_step_py(x: FloatArray, P: FloatArray, c: FloatArray, b: FloatArray,
                 jinv: FloatArray, h: float, sensitivities: bool, k: FloatArray,
                 K: FloatArray, y: FloatArray, Q: FloatArray) -> None:
    """One classical RK4 step of length ``h`` of the state ``x`` (7,) and, if
    ``sensitivities``, of ``P = [Phi | Psi]`` (7x10), in place; ``k`` (4, 7), ``K``
    (4, 7, 10), ``y`` and ``Q`` are work arrays."""
    for stage in range(4):
        a = 0.0 if stage == 0 else (0.5 * h if stage < 3 else h)
        for i in range(7):
            y[i] = x[i] if stage == 0 else x[i] + a * k[stage - 1, i]
        _stage(y, c, b, k[stage])
        if sensitivities:
            for i in range(7):
                for j in range(10):
                    Q[i, j] = P[i, j] if stage == 0 else P[i, j] + a * K[stage - 1, i, j]
            _sensitivity(y, c, jinv, Q, K[stage])
    h6 = h / 6.0
    for i in range(7):
        x[i] = x[i] + h6 * (k[0, i] + 2.0 * k[1, i] + 2.0 * k[2, i] + k[3, i])
    if sensitivities:
        for i in range(7):
            for j in range(10):
                P[i, j] = P[i, j] + h6 * (K[0, i, j] + 2.0 * K[1, i, j] + 2.0 * K[2, i, j]
                                          + K[3, i, j])


_rk4_step = cast(Callable[..., None], _jit(_rk4_step_py))


def _integrate_py(x_ref: FloatArray, m: FloatArray, dts: FloatArray, inertia: FloatArray,
                  substeps: int, sensitivities: bool,
                  chained: bool) -> tuple[FloatArray, FloatArray]:
    """RK4 (``substeps`` per interval) of every interval ``k`` under ``m[k]``: from its
    reference node ``x_ref[k]`` (the flows, and ``[Phi | Psi]`` (n, 7, 10) if
    ``sensitivities``), or, ``chained``, from the previous interval's end (a rollout from
    ``x_ref[0]``).  Returns the interval ends (n, 7) and the sensitivities."""
    n = m.shape[0]
    c, jinv = _constants(inertia)
    ends = np.empty((n, 7))
    P_all = np.zeros((n if sensitivities else 0, 7, 10))
    b, x, y = np.empty(3), np.empty(7), np.empty(7)
    k, K = np.empty((4, 7)), np.empty((4, 7, 10))
    P, Q = np.zeros((7, 10)), np.empty((7, 10))
    if chained:
        for i in range(7):
            x[i] = x_ref[0, i]
    for kk in range(n):
        h = dts[kk] / substeps
        for i in range(3):
            b[i] = m[kk, i] / inertia[i]
        if not chained:
            for i in range(7):
                x[i] = x_ref[kk, i]
        if sensitivities:
            P[:, :] = 0.0
            for i in range(7):
                P[i, i] = 1.0
        for _ in range(substeps):
            _rk4_step(x, P, c, b, jinv, h, sensitivities, k, K, y, Q)
        for i in range(7):
            ends[kk, i] = x[i]
        if sensitivities:
            P_all[kk] = P
    return ends, P_all


_integrate = cast(Callable[..., tuple[FloatArray, FloatArray]], _jit(_integrate_py))


def discretize_kernel(x_ref: FloatArray, m: FloatArray, dts: FloatArray, inertia: FloatArray,
                      substeps: int, sensitivities: bool) -> tuple[FloatArray, FloatArray]:
    """Flows ``(n, 7)`` of every interval from its reference node and, if
    ``sensitivities``, ``[Phi | Psi]`` ``(n, 7, 10)`` (else an empty array)."""
    return _integrate(x_ref, m, dts, inertia, substeps, sensitivities, False)


def rollout_kernel(x0: FloatArray, m: FloatArray, dts: FloatArray, inertia: FloatArray,
                   substeps: int) -> FloatArray:
    """Nodes ``(n + 1, 7)`` of the single-shooting RK4 rollout from ``x0`` (7,)."""
    ends, _ = _integrate(x0.reshape(1, 7), m, dts, inertia, substeps, False, True)
    out = np.empty((m.shape[0] + 1, 7))
    out[0], out[1:] = x0, ends
    return out
