"""Rigid-body attitude: quaternion kinematics, Euler's equations, propagation, linearization.

Convention (stated once for the whole package)
----------------------------------------------
Quaternions are **scalar last**, ``q = [qi, qj, qk, ql]``, as in Michael et al. (2013) and
``scipy.spatial.transform.Rotation``.  ``q`` maps the *body* frame to a *reference* frame:
``R(q) @ v_body = v_ref`` (the paper's "rotated to unrotated" matrix, Sec. 2.3).  Body rates
``w`` are the angular velocity of the body w.r.t. the reference frame, in body axes (rad/s).

The attitude state of one body is the 7-vector ``x_att = [w1, w2, w3, qi, qj, qk, ql]``,
ordered as in the paper's state vector (rates first, then the quaternion).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Final

import numba
import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.integrate import solve_ivp

from mpc_docking.models.layout import as_kernel_array

FloatArray = NDArray[np.float64]

ATTITUDE_STATE_SIZE: Final = 7


def rotation_matrix(q: ArrayLike) -> FloatArray:
    """Body-to-reference rotation matrix R(q), the matrix of Michael et al. (2013), Sec. 2.3.

    Parameters
    ----------
    q : array_like, shape (..., 4)
        Unit quaternion(s), scalar last.

    Returns
    -------
    ndarray, shape (..., 3, 3)
        ``R`` such that ``v_ref = R @ v_body``.
    """
    q = np.asarray(q, dtype=float)
    if q.shape == (4,):  # one quaternion: the same operations in Python floats
        return _rotation_matrix_one(*q.tolist())
    qi, qj, qk, ql = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    ii, jj, kk, ll = qi**2, qj**2, qk**2, ql**2  # each square and product computed once
    ij, kl, ik, jl, jk, il = qi * qj, qk * ql, qi * qk, qj * ql, qj * qk, qi * ql
    R = np.empty((*q.shape[:-1], 3, 3))
    R[..., 0, 0] = ii - jj - kk + ll
    R[..., 0, 1] = 2.0 * (ij - kl)
    R[..., 0, 2] = 2.0 * (ik + jl)
    R[..., 1, 0] = 2.0 * (ij + kl)
    R[..., 1, 1] = -ii + jj - kk + ll
    R[..., 1, 2] = 2.0 * (jk - il)
    R[..., 2, 0] = 2.0 * (ik - jl)
    R[..., 2, 1] = 2.0 * (jk + il)
    R[..., 2, 2] = -ii - jj + kk + ll
    return R


def _rotation_matrix_one(qi: float, qj: float, qk: float, ql: float) -> FloatArray:
    """:func:`rotation_matrix` of one quaternion, entry by entry as there (``x**2`` of a
    float64 array is ``x * x``, so the result is the same to the bit; a fifth of the time
    of the array version, called thousands of times per closed-loop run)."""
    e = _rotation_entries(qi, qj, qk, ql)
    return np.array([e[0:3], e[3:6], e[6:9]])


def _rotation_entries(qi: float, qj: float, qk: float, ql: float) -> tuple[float, ...]:
    """The nine entries of ``R(q)``, row-major, by :func:`rotation_matrix`'s operations (for
    the single-quaternion path and, compiled, for the kernels)."""
    ii, jj, kk, ll = qi * qi, qj * qj, qk * qk, ql * ql
    ij, kl, ik, jl, jk, il = qi * qj, qk * ql, qi * qk, qj * ql, qj * qk, qi * ql
    return (ii - jj - kk + ll, 2.0 * (ij - kl), 2.0 * (ik + jl),
            2.0 * (ij + kl), -ii + jj - kk + ll, 2.0 * (jk - il),
            2.0 * (ik - jl), 2.0 * (jk + il), -ii - jj + kk + ll)


rotation_entries_compiled = numba.njit(cache=True, nogil=True)(_rotation_entries)
"""The compiled :func:`_rotation_entries`, for kernels."""


def omega_matrix(w: ArrayLike) -> FloatArray:
    """The 4x4 matrix Omega(w) of the paper's Eq. (2), so that ``q_dot = 0.5 * Omega(w) @ q``.

    Parameters
    ----------
    w : array_like, shape (..., 3)
        Body rates, rad/s.
    """
    w = np.asarray(w, dtype=float)
    w1, w2, w3 = w[..., 0], w[..., 1], w[..., 2]
    z = np.zeros_like(w1)
    rows = [
        [z, w3, -w2, w1],
        [-w3, z, w1, w2],
        [w2, -w1, z, w3],
        [-w1, -w2, -w3, z],
    ]
    return np.moveaxis(np.array(rows), (0, 1), (-2, -1))


def quaternion_derivative(q: ArrayLike, w: ArrayLike) -> FloatArray:
    """Quaternion kinematics, Eq. (2): ``q_dot = 0.5 * Omega(w) q`` (shape (..., 4))."""
    q = np.asarray(q, dtype=float)
    result: FloatArray = 0.5 * np.einsum("...ij,...j->...i", omega_matrix(w), q)
    return result


def euler_derivative(
    w: ArrayLike, inertia: ArrayLike, torque: ArrayLike | None = None
) -> FloatArray:
    """Euler's equations for principal axes, Eq. (3) (with the target's J33 typo corrected).

    ``J11 w1_dot = w2 w3 (J22 - J33) + m1`` and cyclic.

    Parameters
    ----------
    w : array_like, shape (..., 3)
        Body rates, rad/s.
    inertia : array_like, shape (3,)
        Principal moments of inertia ``[J11, J22, J33]``, kg m^2.
    torque : array_like, shape (..., 3), optional
        Body-axis torque, N m.  ``None`` means torque-free (the target).
    """
    w = np.asarray(w, dtype=float)
    J = np.asarray(inertia, dtype=float)
    gyro = np.stack(
        [
            w[..., 1] * w[..., 2] * (J[1] - J[2]),
            w[..., 0] * w[..., 2] * (J[2] - J[0]),
            w[..., 0] * w[..., 1] * (J[0] - J[1]),
        ],
        axis=-1,
    )
    if torque is not None:
        gyro = gyro + np.asarray(torque, dtype=float)
    result: FloatArray = gyro / J
    return result


def attitude_rhs(
    x_att: ArrayLike, inertia: ArrayLike, torque: ArrayLike | None = None
) -> FloatArray:
    """Time derivative of the attitude state ``[w, q]`` (shape (..., 7))."""
    x_att = np.asarray(x_att, dtype=float)
    w, q = x_att[..., :3], x_att[..., 3:]
    return np.concatenate(
        [euler_derivative(w, inertia, torque), quaternion_derivative(q, w)], axis=-1
    )


def attitude_jacobians(
    x_att: ArrayLike, inertia: ArrayLike
) -> tuple[FloatArray, FloatArray]:
    """Jacobians of :func:`attitude_rhs` w.r.t. the state and the body torque.

    Returns
    -------
    A : ndarray, shape (..., 7, 7)
        d(x_dot)/dx at ``x_att``.
    B : ndarray, shape (7, 3)
        d(x_dot)/dm (constant: ``diag(1/J)`` in the rate rows).
    """
    x_att = np.asarray(x_att, dtype=float)
    J = np.asarray(inertia, dtype=float)
    w, q = x_att[..., :3], x_att[..., 3:]
    w1, w2, w3 = w[..., 0], w[..., 1], w[..., 2]
    A = np.zeros((*x_att.shape[:-1], 7, 7))
    c1, c2, c3 = (J[1] - J[2]) / J[0], (J[2] - J[0]) / J[1], (J[0] - J[1]) / J[2]
    A[..., 0, 1], A[..., 0, 2] = c1 * w3, c1 * w2
    A[..., 1, 0], A[..., 1, 2] = c2 * w3, c2 * w1
    A[..., 2, 0], A[..., 2, 1] = c3 * w2, c3 * w1
    # d(0.5 Omega(w) q)/dw: Omega is linear in w, Omega(w) q = G(q) w.
    qi, qj, qk, ql = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    G = np.stack(
        [
            np.stack([ql, -qk, qj], axis=-1),
            np.stack([qk, ql, -qi], axis=-1),
            np.stack([-qj, qi, ql], axis=-1),
            np.stack([-qi, -qj, -qk], axis=-1),
        ],
        axis=-2,
    )
    A[..., 3:, :3] = 0.5 * G
    A[..., 3:, 3:] = 0.5 * omega_matrix(w)
    B = np.zeros((7, 3))
    B[:3, :] = np.diag(1.0 / J)
    return A, B


def normalize_quaternion(q: ArrayLike) -> FloatArray:
    """Project quaternion(s) onto the unit sphere (shape (..., 4))."""
    q = np.asarray(q, dtype=float)
    result: FloatArray = q / np.linalg.norm(q, axis=-1, keepdims=True)
    return result


ScalarRhs = Callable[[list[float], float, float, float], list[float]]


def scalar_attitude_rhs(inertia: ArrayLike) -> ScalarRhs:
    """:func:`attitude_rhs` of one body in scalar arithmetic, for sequential hot loops.

    Returns ``f(x, m1, m2, m3) -> x_dot`` on plain lists (``x = [w1, w2, w3, qi, qj, qk,
    ql]``, torque in N m), about ten times faster than the vectorized form on one state.
    """
    J1, J2, J3 = (float(v) for v in np.asarray(inertia, dtype=float))
    c1, c2, c3 = (J2 - J3) / J1, (J3 - J1) / J2, (J1 - J2) / J3

    def f(x: list[float], m1: float, m2: float, m3: float) -> list[float]:
        w1, w2, w3, qi, qj, qk, ql = x
        return [
            c1 * w2 * w3 + m1 / J1,
            c2 * w1 * w3 + m2 / J2,
            c3 * w1 * w2 + m3 / J3,
            0.5 * (w3 * qj - w2 * qk + w1 * ql),
            0.5 * (-w3 * qi + w1 * qk + w2 * ql),
            0.5 * (w2 * qi - w1 * qj + w3 * ql),
            0.5 * (-w1 * qi - w2 * qj - w3 * qk),
        ]

    return f


def _ivp_rhs(inertia: ArrayLike, torque: ArrayLike) -> Callable[[float, FloatArray], FloatArray]:
    f = scalar_attitude_rhs(inertia)
    m1, m2, m3 = (float(v) for v in np.asarray(torque, dtype=float))
    return lambda _t, x: np.array(f(x.tolist(), m1, m2, m3))


def propagate_attitude(
    x0_att: ArrayLike,
    inertia: ArrayLike,
    t: ArrayLike,
    torque_body: ArrayLike | None = None,
    *,
    rtol: float = 1e-12,
    atol: float = 1e-14,
) -> FloatArray:
    """Propagate a rigid body's attitude state ``[w, q]`` over a time grid.

    Integrates Euler's equations and the quaternion kinematics with an 8th-order
    Dormand-Prince method (``DOP853``) and projects ``q`` onto the unit sphere at every grid
    point (integration with projection), so ``||q|| = 1`` to rounding at every output.

    Parameters
    ----------
    x0_att : array_like, shape (7,)
        Initial ``[w (rad/s, body), q (scalar last)]`` at ``t[0]``.
    inertia : array_like, shape (3,)
        Principal moments of inertia, kg m^2.
    t : array_like, shape (K,)
        Strictly increasing time grid, s.
    torque_body : array_like, shape (K-1, 3), optional
        Body torque held constant on each interval ``[t[k], t[k+1])`` (zero-order hold), N m.
        ``None`` propagates torque-free motion in one integration.
    rtol, atol : float
        Integrator tolerances.

    Returns
    -------
    ndarray, shape (K, 7)
        Attitude states on the grid.
    """
    t = np.asarray(t, dtype=float)
    x0 = np.asarray(x0_att, dtype=float).copy()
    x0[3:] = normalize_quaternion(x0[3:])
    out = np.empty((t.size, ATTITUDE_STATE_SIZE))
    out[0] = x0
    if t.size == 1:
        return out
    if torque_body is None:
        sol = solve_ivp(
            _ivp_rhs(inertia, np.zeros(3)),
            (t[0], t[-1]),
            x0,
            method="DOP853",
            t_eval=t,
            rtol=rtol,
            atol=atol,
        )
        out[:] = sol.y.T
    else:
        m = np.asarray(torque_body, dtype=float)
        for k in range(t.size - 1):
            sol = solve_ivp(
                _ivp_rhs(inertia, m[k]),
                (t[k], t[k + 1]),
                out[k],
                method="DOP853",
                rtol=rtol,
                atol=atol,
            )
            out[k + 1] = sol.y[:, -1]
            out[k + 1, 3:] = normalize_quaternion(out[k + 1, 3:])
    out[:, 3:] = normalize_quaternion(out[:, 3:])
    return out


def kinetic_energy(w: ArrayLike, inertia: ArrayLike) -> FloatArray:
    """Rotational kinetic energy ``0.5 w^T J w``, J (shape (...,))."""
    w = np.asarray(w, dtype=float)
    result: FloatArray = 0.5 * np.sum(np.asarray(inertia) * w**2, axis=-1)
    return result


def gravity_gradient_torque(r_body: ArrayLike, inertia: ArrayLike, mu: float) -> FloatArray:
    """Gravity-gradient torque on a rigid body about its centre of mass, body axes, N m.

    ``T = 3 mu / |r|^5 r_b x (J r_b)`` (Hughes, *Spacecraft Attitude Dynamics*, 1986,
    Sec. 8.2; Wie, *Space Vehicle Dynamics and Control*, Eq. 6.39), the first term of the
    expansion of a point-mass field about the CoM in the body's size over ``|r|``.

    Parameters
    ----------
    r_body : array_like, shape (..., 3)
        Position of the body's CoM from the attracting centre, in body axes, m.
    inertia : array_like, shape (3,)
        Principal moments of inertia ``[J1, J2, J3]``, kg m^2.
    mu : float
        Gravitational parameter, m^3/s^2.
    """
    r = np.asarray(r_body, dtype=float)
    rn = np.linalg.norm(r, axis=-1, keepdims=True)
    result: FloatArray = 3.0 * mu / rn**5 * cross(r, np.asarray(inertia, dtype=float) * r)
    return result


def angular_momentum_reference(x_att: ArrayLike, inertia: ArrayLike) -> FloatArray:
    """Angular momentum ``R(q) J w`` in the reference frame, kg m^2/s (shape (..., 3))."""
    x_att = np.asarray(x_att, dtype=float)
    h_body = np.asarray(inertia) * x_att[..., :3]
    result: FloatArray = np.einsum("...ij,...j->...i", rotation_matrix(x_att[..., 3:]), h_body)
    return result


def rotate_transpose_jacobian(q: ArrayLike, b: ArrayLike) -> FloatArray:
    """Jacobian ``d(R(q)^T b)/dq`` (a reference-frame vector in body axes), shape (..., 3, 4).

    ``R(q)^T = R(q*)`` with the conjugate ``q* = [-qv, s]``, so this is
    :func:`rotate_jacobian` at ``q*`` with the vector-part columns negated.
    """
    q = np.asarray(q, dtype=float)
    b = np.asarray(b, dtype=float)
    if q.ndim == 1 and b.ndim == 1:
        conj = np.concatenate([-q[:3], q[3:]])
        out: FloatArray = rotate_jacobian(conj, b) * np.array([-1.0, -1.0, -1.0, 1.0])
        return out
    return _rotate_jacobian_array(q, b, True)


def skew(a: ArrayLike) -> FloatArray:
    """Cross-product matrix ``[a]_x`` with ``[a]_x b = a x b``, shape (..., 3, 3)."""
    a = np.asarray(a, dtype=float)
    out = np.zeros((*a.shape, 3))
    out[..., 0, 1], out[..., 0, 2] = -a[..., 2], a[..., 1]
    out[..., 1, 0], out[..., 1, 2] = a[..., 2], -a[..., 0]
    out[..., 2, 0], out[..., 2, 1] = -a[..., 1], a[..., 0]
    return out


def cross(a: ArrayLike, b: ArrayLike) -> FloatArray:
    """``np.cross`` of 3-vectors over the last axis (float); for two single vectors
    :func:`cross3`, the same operations in the same order (bitwise the same result) without
    ``np.cross``'s per-call cost (the truth plant's frames and docking errors take a few
    thousand single cross products per run)."""
    a_, b_ = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if a_.shape == (3,) and b_.shape == (3,):
        return cross3(a_, b_)
    if a_.shape[-1:] != (3,) or b_.shape[-1:] != (3,):
        raise ValueError(f"cross needs 3-vectors, got shapes {a_.shape} and {b_.shape}")
    # np.cross's products and differences, without its axis moves
    a1, a2, a3 = a_[..., 0], a_[..., 1], a_[..., 2]
    b1, b2, b3 = b_[..., 0], b_[..., 1], b_[..., 2]
    out = np.empty(np.broadcast_shapes(a_.shape, b_.shape))
    out[..., 0] = a2 * b3 - a3 * b2
    out[..., 1] = a3 * b1 - a1 * b3
    out[..., 2] = a1 * b2 - a2 * b1
    return out


def cross3(a: ArrayLike, b: ArrayLike) -> FloatArray:
    """``np.cross`` of two single 3-vectors (shape (3,)) in Python floats: the same operations,
    a tenth of the time (``np.cross`` moves axes and allocates even for one pair)."""
    a1, a2, a3 = np.asarray(a, dtype=float).tolist()
    b1, b2, b3 = np.asarray(b, dtype=float).tolist()
    return np.array([a2 * b3 - a3 * b2, a3 * b1 - a1 * b3, a1 * b2 - a2 * b1])


def rotate_jacobian(q: ArrayLike, a: ArrayLike) -> FloatArray:
    """Jacobian ``d(R(q) a)/dq`` of a rotated constant vector, shape (..., 3, 4).

    With ``q = [qv, s]`` (scalar last), ``R(q) a = (s^2 - qv.qv) a + 2 (qv.a) qv + 2 s qv x a``,
    so ``d/dqv = -2 a qv^T + 2 (qv.a) I + 2 qv a^T - 2 s [a]_x`` and ``d/ds = 2 s a + 2 qv x a``.
    Valid for any (not only unit) q, as needed for linearization; ``q`` (..., 4) and ``a``
    (..., 3) broadcast.
    """
    q = np.asarray(q, dtype=float)
    a = np.asarray(a, dtype=float)
    if q.ndim == 1 and a.ndim == 1:  # one vector: Python floats, the same operations
        return np.array(_rotate_jacobian_entries(*q.tolist(), *a.tolist())).reshape(3, 4)
    return _rotate_jacobian_array(q, a, False)


def _rotate_jacobian_array(q: FloatArray, a: FloatArray, transpose: bool) -> FloatArray:
    """:func:`rotate_jacobian` (``transpose``: :func:`rotate_transpose_jacobian`) of arrays,
    by the compiled :func:`_rotate_jacobian_rows` on the broadcast rows."""
    shape = q.shape[:-1]
    if a.shape[:-1] != shape:
        shape = np.broadcast_shapes(shape, a.shape[:-1])
        q, a = np.broadcast_to(q, (*shape, 4)), np.broadcast_to(a, (*shape, 3))
    qb, ab = as_kernel_array(q, (-1, 4)), as_kernel_array(a, (-1, 3))
    out = np.empty((qb.shape[0], 3, 4))
    _rotate_jacobian_rows(qb, ab, transpose, out)
    return out.reshape(*shape, 3, 4)


def _rotate_jacobian_entries(qi: Any, qj: Any, qk: Any, s: Any, a1: Any, a2: Any,
                             a3: Any) -> tuple[Any, ...]:
    """The 12 entries of :func:`rotate_jacobian`, row-major, from the components (floats):
    the four terms of ``d/dqv`` per entry, zero terms dropped, in the order above."""
    dot2 = 2.0 * (qi * a1 + qj * a2 + qk * a3)
    n1, n2, n3 = -2.0 * a1, -2.0 * a2, -2.0 * a3
    p1, p2, p3 = 2.0 * qi, 2.0 * qj, 2.0 * qk
    s2 = 2.0 * s
    return (
        n1 * qi + dot2 + p1 * a1, n1 * qj + p1 * a2 + s2 * a3, n1 * qk + p1 * a3 - s2 * a2,
        s2 * a1 + 2.0 * (qj * a3 - qk * a2),
        n2 * qi + p2 * a1 - s2 * a3, n2 * qj + dot2 + p2 * a2, n2 * qk + p2 * a3 + s2 * a1,
        s2 * a2 + 2.0 * (qk * a1 - qi * a3),
        n3 * qi + p3 * a1 + s2 * a2, n3 * qj + p3 * a2 - s2 * a1, n3 * qk + dot2 + p3 * a3,
        s2 * a3 + 2.0 * (qi * a2 - qj * a1),
    )


rotate_jacobian_entries_compiled = numba.njit(cache=True, nogil=True)(_rotate_jacobian_entries)
"""The compiled :func:`_rotate_jacobian_entries` (floats in, a tuple of 12 out), for kernels."""


def _rotate_jacobian_rows_py(q: FloatArray, a: FloatArray, transpose: bool,
                             out: FloatArray) -> None:
    """``out[r]``: the entries of row ``r`` (``q`` (R, 4), ``a`` (R, 3)) -- for ``transpose``
    at the conjugate quaternion with the vector-part columns negated (exact sign changes:
    the same numbers as the single-vector path)."""
    sign = -1.0 if transpose else 1.0
    for r in range(q.shape[0]):
        e = rotate_jacobian_entries_compiled(sign * q[r, 0], sign * q[r, 1], sign * q[r, 2],
                                             q[r, 3], a[r, 0], a[r, 1], a[r, 2])
        for i in range(12):
            out[r, i // 4, i % 4] = e[i] if i % 4 == 3 else sign * e[i]


_rotate_jacobian_rows = numba.njit(cache=True, nogil=True)(_rotate_jacobian_rows_py)
