"""The docking model's functions that the SCP evaluates every iteration, compiled.

:class:`~mpc_docking.guidance.docking.DockingLinearizer` evaluates them at every SCP iteration, the
reference's and the candidate's, twice per control step.  Written with numpy they were tens
of small-array operations each, tens of microseconds of per-call overhead for a few hundred
floating-point operations; here they are scalar loops compiled once per machine (Numba,
``cache=True``).

The docking conditions at t_f, with ``x_N = [w, q]`` (rates, quaternion, scalar last), ``C``
the LVLH-from-reference rotation at t_f, ``R = R(q)``, ``d`` the servicer's docking point
(body, m) and ``omega`` the LVLH rate (LVLH axes):

* docking point ``p = C R d`` (LVLH, m) and its velocity ``C R (w x d) - omega x p`` (m/s);
* synchronized: the relative-attitude error ``E q`` with ``E`` =
  :func:`~mpc_docking.models.ports.attitude_error_matrix` of the mated attitude ``q*``
  (linear in ``q``, zero exactly on ``q || q*``: the port axes opposed *and* the clocking
  matched, so an RK4 rollout whose ``|q|`` is 1 only to truncation error still meets it)
  and the rate ``R w / |q|^2`` (reference frame);

and their Jacobians in ``[w, q]`` (with :func:`~mpc_docking.models.attitude.rotate_jacobian`'s
entries, ``d(R(q) a)/dq``).  The thrust's frames along the trajectory: ``C_k R(q_k)`` at the
nodes, the body-frame thrust ``(C R)^T v_k`` at both ends of each interval and the
reference-frame thrust ``C^T v_k`` there.  tests/test_kernels.py holds each against the numpy
formulas.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import cast

import numba
import numpy as np
from numpy.typing import NDArray

from mpc_docking.models.attitude import (
    rotate_jacobian_entries_compiled,
    rotation_entries_compiled,
)
from mpc_docking.models.layout import as_kernel_array

FloatArray = NDArray[np.float64]

_jit = numba.njit(cache=True, nogil=True)


def _rotate_jac_py(q: FloatArray, a: FloatArray, out: FloatArray) -> None:
    """``out`` (3, 4) = ``d(R(q) a)/dq``."""
    e = rotate_jacobian_entries_compiled(q[0], q[1], q[2], q[3], a[0], a[1], a[2])
    for i in range(12):
        out[i // 4, i % 4] = e[i]


def _terminal_py(C: FloatArray, x_N: FloatArray, d: FloatArray, omega: FloatArray,
                 q_star: FloatArray, synchronized: bool, jacobian: bool, values: FloatArray,
                 jac: FloatArray) -> None:
    """``values`` (6 or 12) and, if ``jacobian``, ``jac`` (6 or 12, 7; zeroed first) of the
    module's functions at ``x_N`` (7,)."""
    w, q = x_N[:3], x_N[3:]
    e = rotation_entries_compiled(q[0], q[1], q[2], q[3])
    R = np.empty((3, 3))  # rotation_matrix(q), entry by entry as there
    for i in range(9):
        R[i // 3, i % 3] = e[i]
    M = C @ R
    wxd = np.array([w[1] * d[2] - w[2] * d[1], w[2] * d[0] - w[0] * d[2],
                    w[0] * d[1] - w[1] * d[0]])
    p = M @ d
    values[:3] = p
    u = M @ wxd
    values[3] = u[0] - (omega[1] * p[2] - omega[2] * p[1])
    values[4] = u[1] - (omega[2] * p[0] - omega[0] * p[2])
    values[5] = u[2] - (omega[0] * p[1] - omega[1] * p[0])
    qq = q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]
    # E = 2 [s* I - [v*]x, -v*] (models.ports.attitude_error_matrix), q* = [v*, s*]
    E = np.empty((3, 4))
    vs, ss = q_star[:3], q_star[3]
    E[0, 0], E[0, 1], E[0, 2] = 2.0 * ss, 2.0 * vs[2], -2.0 * vs[1]
    E[1, 0], E[1, 1], E[1, 2] = -2.0 * vs[2], 2.0 * ss, 2.0 * vs[0]
    E[2, 0], E[2, 1], E[2, 2] = 2.0 * vs[1], -2.0 * vs[0], 2.0 * ss
    E[0, 3], E[1, 3], E[2, 3] = -2.0 * vs[0], -2.0 * vs[1], -2.0 * vs[2]
    if synchronized:
        values[6:9] = E @ q
        values[9:12] = (R @ w) / qq
    if not jacobian:
        return
    jac[:, :] = 0.0
    Jd, Jw = np.empty((3, 4)), np.empty((3, 4))
    _rotate_jac(q, d, Jd)
    Jd = C @ Jd
    jac[:3, 3:] = Jd
    # d(M (w x d))/dw = -M [d]_x
    for r in range(3):
        jac[3 + r, 0] = -(M[r, 1] * d[2] - M[r, 2] * d[1])
        jac[3 + r, 1] = -(M[r, 2] * d[0] - M[r, 0] * d[2])
        jac[3 + r, 2] = -(M[r, 0] * d[1] - M[r, 1] * d[0])
    _rotate_jac(q, wxd, Jw)
    Jw = C @ Jw
    for c in range(4):  # - omega x (d p / dq)
        jac[3, 3 + c] = Jw[0, c] - (omega[1] * Jd[2, c] - omega[2] * Jd[1, c])
        jac[4, 3 + c] = Jw[1, c] - (omega[2] * Jd[0, c] - omega[0] * Jd[2, c])
        jac[5, 3 + c] = Jw[2, c] - (omega[0] * Jd[1, c] - omega[1] * Jd[0, c])
    if not synchronized:
        return
    _rotate_jac(q, w, Jw)
    for r in range(3):
        for c in range(4):  # the quotient rule of (R w) / |q|^2
            jac[6 + r, 3 + c] = E[r, c]
            jac[9 + r, 3 + c] = Jw[r, c] / qq - values[9 + r] * (2.0 * q[c] / qq)
        for c in range(3):
            jac[9 + r, c] = R[r, c] / qq


_rotate_jac = _jit(_rotate_jac_py)
_terminal_kernel = cast(Callable[..., None], _jit(_terminal_py))


def _thrust_frames_py(C: FloatArray, q: FloatArray, v: FloatArray, R: FloatArray,
                      body: FloatArray, ref: FloatArray) -> None:
    """``R[k] = C_k R(q_k)`` (N+1 nodes); ``body[k] = R_k^T v_k``, ``body[N+k] = R_{k+1}^T v_k``
    and ``ref[k] = C_k^T v_k``, ``ref[N+k] = C_{k+1}^T v_k`` (N intervals)."""
    N = v.shape[0]
    for k in range(N + 1):
        r00, r01, r02, r10, r11, r12, r20, r21, r22 = rotation_entries_compiled(
            q[k, 0], q[k, 1], q[k, 2], q[k, 3])
        for i in range(3):
            c0, c1, c2 = C[k, i, 0], C[k, i, 1], C[k, i, 2]
            R[k, i, 0] = c0 * r00 + c1 * r10 + c2 * r20
            R[k, i, 1] = c0 * r01 + c1 * r11 + c2 * r21
            R[k, i, 2] = c0 * r02 + c1 * r12 + c2 * r22
    for k in range(N):
        for end in range(2):
            node, row = k + end, k + end * N
            for j in range(3):
                body[row, j] = R[node, 0, j] * v[k, 0] + R[node, 1, j] * v[k, 1] + (
                    R[node, 2, j] * v[k, 2])
                ref[row, j] = C[node, 0, j] * v[k, 0] + C[node, 1, j] * v[k, 1] + (
                    C[node, 2, j] * v[k, 2])


_thrust_frames = cast(Callable[..., None], _jit(_thrust_frames_py))


def thrust_frames(C: FloatArray, q: FloatArray,
                  v: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    """The thrust's frames (module docstring) for ``C`` (N+1, 3, 3), quaternions ``q``
    (N+1, 4) and LVLH thrusts ``v`` (N, 3): ``R`` (N+1, 3, 3) body -> LVLH, the body-frame
    thrust (2N, 3: interval starts, then ends) and the reference-frame thrust (2N, 3)."""
    N = v.shape[0]
    R, body, ref = np.empty((N + 1, 3, 3)), np.empty((2 * N, 3)), np.empty((2 * N, 3))
    _thrust_frames(*(as_kernel_array(x, np.shape(x)) for x in (C, q, v)), R, body, ref)
    return R, body, ref


def terminal_functions(C: FloatArray, x_N: FloatArray, d: FloatArray, omega: FloatArray,
                       q_star: FloatArray, synchronized: bool, jacobian: bool,
                       ) -> tuple[FloatArray, FloatArray | None]:
    """The docking conditions' values at ``x_N = [w_N, q_N]`` (module docstring): (6,), or
    (12,) ``synchronized``; and their Jacobian (6 or 12, 7) in ``[w_N, q_N]`` if
    ``jacobian`` (else None).  ``C`` (3, 3): LVLH from reference at t_f; ``d``: the servicer's
    docking point (body, m); ``omega``: the LVLH rate (LVLH axes, rad/s); ``q_star``: the
    servicer's mated attitude at t_f (reference frame, scalar last; read when
    synchronized)."""
    rows = 12 if synchronized else 6
    values, jac = np.empty(rows), np.empty((rows, 7))
    _terminal_kernel(*(as_kernel_array(x, np.shape(x)) for x in (C, x_N, d, omega, q_star)),
                     synchronized, jacobian, values, jac)
    return values, (jac if jacobian else None)


def compile_kernels() -> None:
    """Compile (or load from the cache) every kernel of the models, the discretization and
    the docking conditions now, on tiny inputs: a process that
    starts workers calls it first, so that they find the machine code in the cache instead
    of each compiling its own (about 10 s of CPU on a fresh machine)."""
    from mpc_docking.models.attitude import rotate_jacobian, rotate_transpose_jacobian
    from mpc_docking.models.hcw import hcw_discrete_closed_form
    from mpc_docking.models.target import predict_target_fast
    from mpc_docking.opt.attitude_kernels import discretize_kernel

    x = np.zeros((2, 7))
    x[:, 6] = 1.0
    discretize_kernel(x, np.zeros((1, 3)), np.ones(1), np.ones(3), 1, True)
    rotate_jacobian(x[:, 3:], np.ones((2, 3)))
    rotate_transpose_jacobian(x[:, 3:], np.ones((2, 3)))
    # a triaxial tumble: the closed form's kernels (Jacobi's functions, the quadrature) and
    # the docking point's (both attitude frames)
    for frame in ("inertial", "lvlh"):
        predict_target_fast(x[0, 3:], np.array([0.1, 0.01, 0.1]), np.array([1.0, 2.0, 3.0]),
                            np.ones(3), np.array([0.0, 1.0]), mean_motion=1e-3,
                            attitude_frame=frame, rtol=1e-10, atol=1e-12)
    hcw_discrete_closed_form(1e-3, 1.0, np.ones(1))
    terminal_functions(np.eye(3), x[0], np.ones(3), np.zeros(3), x[0, 3:], True, True)
    thrust_frames(np.tile(np.eye(3), (2, 1, 1)), x[:, 3:], np.ones((1, 3)))
