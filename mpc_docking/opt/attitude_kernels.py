"""Compiled (Numba) RK4 kernels of the servicer's attitude dynamics.

The controller evaluates the attitude flow and its sensitivities on every SCP iteration
(the linearization, the second-order correction, the merit and the rollouts of every
candidate): 30 intervals of 7 states and a 7x10 sensitivity each, a few hundred thousand
floating-point operations in all, which numpy spent in per-call overhead (0.3-0.8 ms per
call).  Written here as scalar loops and compiled once per machine (``cache=True``: the
machine code is kept beside this file, or in Numba's user cache when that is read-only).

One stage function, :func:`_stage`, gives the state rate for all three kernels, so
:func:`flow_kernel` is :func:`discretize_kernel`'s flow to the last bit, and a rollout has
zero defect with respect to the discretization.  The dynamics are those of
:func:`~mpc_docking.models.attitude.attitude_rhs` (Euler's equations, ``q_dot = 0.5 Omega(w)
q``, scalar-last), their Jacobian that of
:func:`~mpc_docking.models.attitude.attitude_jacobians` (tests/test_kernels.py holds all
three against the generic formulas).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, cast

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


def _constants(inertia: FloatArray) -> tuple[FloatArray, FloatArray]:
    J1, J2, J3 = inertia[0], inertia[1], inertia[2]
    c = np.empty(3)
    c[0], c[1], c[2] = (J2 - J3) / J1, (J3 - J1) / J2, (J1 - J2) / J3
    jinv = np.empty(3)
    jinv[0], jinv[1], jinv[2] = 1.0 / J1, 1.0 / J2, 1.0 / J3
    return c, jinv


_constants_jit = cast(Callable[..., tuple[FloatArray, FloatArray]], _jit(_constants))


def _discretize_py(x_ref: FloatArray, m: FloatArray, dts: FloatArray, inertia: FloatArray,
                   substeps: int, sensitivities: bool) -> tuple[FloatArray, FloatArray]:
    """Flows ``(n, 7)`` and, if ``sensitivities``, ``[Phi | Psi]`` ``(n, 7, 10)`` of every
    interval from its reference node (RK4, ``substeps`` per interval)."""
    n = m.shape[0]
    c, jinv = _constants_jit(inertia)
    flow = np.empty((n, 7))
    P_all = np.zeros((n if sensitivities else 0, 7, 10))
    b = np.empty(3)
    x, y = np.empty(7), np.empty(7)
    k1, k2, k3, k4 = np.empty(7), np.empty(7), np.empty(7), np.empty(7)
    P, Q = np.zeros((7, 10)), np.empty((7, 10))
    K1, K2, K3, K4 = np.empty((7, 10)), np.empty((7, 10)), np.empty((7, 10)), np.empty((7, 10))
    for k in range(n):
        h = dts[k] / substeps
        hh, h6 = 0.5 * h, h / 6.0
        for i in range(3):
            b[i] = m[k, i] / inertia[i]
        for i in range(7):
            x[i] = x_ref[k, i]
        if sensitivities:
            P[:, :] = 0.0
            for i in range(7):
                P[i, i] = 1.0
        for _ in range(substeps):
            _stage(x, c, b, k1)
            for i in range(7):
                y[i] = x[i] + hh * k1[i]
            if sensitivities:
                _sensitivity(x, c, jinv, P, K1)
                for i in range(7):
                    for j in range(10):
                        Q[i, j] = P[i, j] + hh * K1[i, j]
                _sensitivity(y, c, jinv, Q, K2)
            _stage(y, c, b, k2)
            for i in range(7):
                y[i] = x[i] + hh * k2[i]
            if sensitivities:
                for i in range(7):
                    for j in range(10):
                        Q[i, j] = P[i, j] + hh * K2[i, j]
                _sensitivity(y, c, jinv, Q, K3)
            _stage(y, c, b, k3)
            for i in range(7):
                y[i] = x[i] + h * k3[i]
            if sensitivities:
                for i in range(7):
                    for j in range(10):
                        Q[i, j] = P[i, j] + h * K3[i, j]
                _sensitivity(y, c, jinv, Q, K4)
            _stage(y, c, b, k4)
            for i in range(7):
                x[i] = x[i] + h6 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
            if sensitivities:
                for i in range(7):
                    for j in range(10):
                        P[i, j] = P[i, j] + h6 * (K1[i, j] + 2.0 * K2[i, j] + 2.0 * K3[i, j]
                                                  + K4[i, j])
        for i in range(7):
            flow[k, i] = x[i]
        if sensitivities:
            P_all[k] = P
    return flow, P_all


discretize_kernel = cast(Callable[..., tuple[FloatArray, FloatArray]], _jit(_discretize_py))
"""Compiled :func:`_discretize_py`."""


def _rollout_py(x0: FloatArray, m: FloatArray, dts: FloatArray, inertia: FloatArray,
                substeps: int) -> FloatArray:
    """Nodes ``(n + 1, 7)`` of the single-shooting RK4 rollout from ``x0``."""
    n = m.shape[0]
    c, _ = _constants_jit(inertia)
    out = np.empty((n + 1, 7))
    b = np.empty(3)
    x, y = np.empty(7), np.empty(7)
    k1, k2, k3, k4 = np.empty(7), np.empty(7), np.empty(7), np.empty(7)
    for i in range(7):
        x[i] = x0[i]
        out[0, i] = x0[i]
    for k in range(n):
        h = dts[k] / substeps
        hh, h6 = 0.5 * h, h / 6.0
        for i in range(3):
            b[i] = m[k, i] / inertia[i]
        for _ in range(substeps):
            _stage(x, c, b, k1)
            for i in range(7):
                y[i] = x[i] + hh * k1[i]
            _stage(y, c, b, k2)
            for i in range(7):
                y[i] = x[i] + hh * k2[i]
            _stage(y, c, b, k3)
            for i in range(7):
                y[i] = x[i] + h * k3[i]
            _stage(y, c, b, k4)
            for i in range(7):
                x[i] = x[i] + h6 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
        for i in range(7):
            out[k + 1, i] = x[i]
    return out


rollout_kernel = cast(Callable[..., FloatArray], _jit(_rollout_py))
"""Compiled :func:`_rollout_py`."""


def as_kernel_array(a: Any, shape: tuple[int, ...]) -> FloatArray:
    """``a`` as a writable C-contiguous float64 array of ``shape`` (-1 allowed): the one
    layout the kernels are compiled for.  Any other (a read-only array, a strided view)
    would compile a second machine-code version in the middle of a run (measured: 10 s in
    the first campaign run of each worker)."""
    out: FloatArray = np.require(np.asarray(a, dtype=np.float64).reshape(shape), np.float64,
                                 ("C", "W", "A"))
    return out


def compile_kernels() -> None:
    """Compile (or load from the cache) every kernel now, on tiny inputs: a process that
    starts workers calls it first, so that they find the machine code in the cache instead
    of each compiling its own (about 10 s of CPU on a fresh machine)."""
    x = np.zeros((2, 7))
    x[:, 6] = 1.0
    m, dts, J = np.zeros((1, 3)), np.ones(1), np.ones(3)
    discretize_kernel(x, m, dts, J, 1, True)
    discretize_kernel(x, m, dts, J, 1, False)
    rollout_kernel(np.ascontiguousarray(x[0]), m, dts, J, 1)
