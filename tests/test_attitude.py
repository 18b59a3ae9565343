"""Rigid-body attitude: the paper's matrix, kinematics, Euler's equations, propagation.

Independent references: R(q) typed out from Michael et al. (2013), Sec. 2.3, and
scipy's ``Rotation`` (scalar-last); the rotation-matrix kinematics R_dot = R [w]_x (Poisson's
equation); the vector form of Euler's equations J w_dot = m - w x (J w); central finite
differences for the Jacobians; and direct integration of Poisson + Euler with ``solve_ivp``.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.typing import NDArray
from scipy.integrate import solve_ivp
from scipy.spatial.transform import Rotation

from mpc_docking.models.attitude import (
    angular_momentum_reference,
    attitude_jacobians,
    attitude_rhs,
    euler_derivative,
    kinetic_energy,
    normalize_quaternion,
    omega_matrix,
    propagate_attitude,
    quaternion_derivative,
    rotation_matrix,
)

FloatArray = NDArray[np.float64]

# Michael et al. (2013), Table 1 and Sec. 4: the target.
J_SEED = np.array([1000.0, 2000.0, 1000.0])
W0_SEED = np.array([0.0, 0.0349, 0.017453])
Q0_SEED = normalize_quaternion([-0.05, 0.0, 0.0, 0.99875])
J_TRIAXIAL = np.array([1000.0, 1500.0, 2200.0])
W0_TRIAXIAL = np.array([0.02, 0.0349, -0.017453])  # near the intermediate axis: a real tumble

EPS = np.finfo(float).eps

finite = st.floats(-1.0, 1.0, allow_nan=False, allow_infinity=False)
quaternions = st.tuples(finite, finite, finite, finite).map(np.array).filter(
    lambda q: np.linalg.norm(q) > 0.1).map(normalize_quaternion)
rates = st.tuples(*(st.floats(-0.5, 0.5, allow_nan=False),) * 3).map(np.array)
inertias = st.tuples(*(st.floats(10.0, 5000.0, allow_nan=False),) * 3).map(np.array)


def hat(w: FloatArray) -> FloatArray:
    """Cross-product matrix: hat(w) @ v == w x v."""
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


def paper_matrix(q: FloatArray) -> FloatArray:
    """R(q) of Michael et al. (2013), Sec. 2.3, typed out literally (scalar last)."""
    qi, qj, qk, ql = q
    return np.array([
        [qi**2 - qj**2 - qk**2 + ql**2, 2 * (qi * qj - qk * ql), 2 * (qi * qk + qj * ql)],
        [2 * (qi * qj + qk * ql), -qi**2 + qj**2 - qk**2 + ql**2, 2 * (qj * qk - qi * ql)],
        [2 * (qi * qk - qj * ql), 2 * (qj * qk + qi * ql), -qi**2 - qj**2 + qk**2 + ql**2],
    ])


# --------------------------------------------------------------------------------------
# the rotation matrix


@settings(max_examples=100, deadline=None)
@given(q=quaternions)
def test_rotation_matrix_equals_paper_and_scipy(q: FloatArray) -> None:
    R = rotation_matrix(q)
    # Same polynomial, different evaluation order: a few ulps of entries <= 1.
    np.testing.assert_allclose(R, paper_matrix(q), rtol=0, atol=8 * EPS)
    np.testing.assert_allclose(R, Rotation.from_quat(q).as_matrix(), rtol=0, atol=8 * EPS)
    np.testing.assert_allclose(R @ R.T, np.eye(3), rtol=0, atol=16 * EPS)
    assert np.linalg.det(R) == pytest.approx(1.0, abs=16 * EPS)


def test_rotation_matrix_broadcasts_and_maps_body_to_reference() -> None:
    qs = Rotation.random(5, rng=1).as_quat()
    np.testing.assert_array_equal(rotation_matrix(qs.reshape(5, 1, 4))[:, 0],
                                  rotation_matrix(qs))
    # 90 deg about z: the body x axis points along reference y (R v_body = v_ref).
    qz = np.array([0.0, 0.0, np.sin(np.pi / 4), np.cos(np.pi / 4)])
    np.testing.assert_allclose(rotation_matrix(qz) @ [1.0, 0.0, 0.0], [0.0, 1.0, 0.0],
                               atol=4 * EPS)


# --------------------------------------------------------------------------------------
# kinematics and Euler's equations


@settings(max_examples=100, deadline=None)
@given(q=quaternions, w=rates)
def test_quaternion_kinematics_consistent_with_rotation_matrix(q: FloatArray,
                                                                w: FloatArray) -> None:
    """d/dt R(q(t)) = R [w]_x, i.e. w is the body-axis rate of the body -> reference map.

    R is quadratic in q, so the central difference along q_dot is exact up to rounding
    (the third derivative vanishes): error ~ eps * |q_dot| / h, tolerance 1e-12 at h = 1e-3.
    """
    q_dot = quaternion_derivative(q, w)
    h = 1e-3
    dR = (rotation_matrix(q + h * q_dot) - rotation_matrix(q - h * q_dot)) / (2.0 * h)
    np.testing.assert_allclose(dR, rotation_matrix(q) @ hat(w), rtol=0, atol=1e-12)
    # The kinematics is tangent to the unit sphere: d/dt |q|^2 = 2 q . q_dot = 0.
    assert abs(q @ q_dot) < 4 * EPS
    np.testing.assert_allclose(omega_matrix(w), -omega_matrix(w).T, atol=0)


@settings(max_examples=100, deadline=None)
@given(w=rates, J=inertias, m=rates)
def test_euler_equations_vector_form_and_invariants(w: FloatArray, J: FloatArray,
                                                    m: FloatArray) -> None:
    """J w_dot = m - w x (J w); torque-free: w . J w_dot = 0 (energy) and Jw . J w_dot = 0 (|h|)."""
    h = J * w
    np.testing.assert_allclose(euler_derivative(w, J, m) * J, m - np.cross(w, h),
                               rtol=1e-13, atol=1e-13 * (1.0 + np.abs(h).max()))
    gyro = euler_derivative(w, J) * J  # J w_dot
    scale = np.linalg.norm(w) * np.linalg.norm(h) * np.linalg.norm(w) * np.abs(J).max() + 1e-300
    # Each dot product is a sum of three O(scale) terms that cancel exactly: rounding only.
    assert abs(w @ gyro) <= 16 * EPS * scale / np.abs(J).max()
    assert abs(h @ gyro) <= 16 * EPS * scale


@settings(max_examples=100, deadline=None)
@given(q=quaternions, w=rates, J=inertias)
def test_attitude_jacobians_match_central_differences(q: FloatArray, w: FloatArray,
                                                      J: FloatArray) -> None:
    """attitude_rhs is a quadratic polynomial in [w, q] and linear in m, so central differences
    are exact up to rounding: error ~ eps |f| / h ~ 1e-13 at h = 1e-3; tolerance 1e-10."""
    x = np.concatenate([w, q])
    m0 = np.array([0.3, -0.2, 0.1])
    A, B = attitude_jacobians(x, J)
    h = 1e-3
    fd_A = np.column_stack([
        (attitude_rhs(x + h * e, J, m0) - attitude_rhs(x - h * e, J, m0)) / (2 * h)
        for e in np.eye(7)
    ])
    fd_B = np.column_stack([
        (attitude_rhs(x, J, m0 + h * e) - attitude_rhs(x, J, m0 - h * e)) / (2 * h)
        for e in np.eye(3)
    ])
    np.testing.assert_allclose(A, fd_A, rtol=0, atol=1e-10)
    np.testing.assert_allclose(B, fd_B, rtol=0, atol=1e-10)


def test_attitude_jacobians_broadcast() -> None:
    xs = np.concatenate([np.full((4, 3), 0.01), Rotation.random(4, rng=2).as_quat()], axis=1)
    A, _ = attitude_jacobians(xs, J_TRIAXIAL)
    assert A.shape == (4, 7, 7)
    np.testing.assert_array_equal(A[2], attitude_jacobians(xs[2], J_TRIAXIAL)[0])


# --------------------------------------------------------------------------------------
# propagation


def _poisson_euler(J: FloatArray, w0: FloatArray, R0: FloatArray, t_span: tuple[float, float],
                   torque: FloatArray | None = None,
                   t_eval: FloatArray | None = None) -> tuple[FloatArray, FloatArray]:
    """Independent model: Euler (vector form) + Poisson R_dot = R [w]_x, 12 states, no q."""

    def rhs(_t: float, y: FloatArray) -> FloatArray:
        w, R = y[:3], y[3:].reshape(3, 3)
        m = np.zeros(3) if torque is None else torque
        return np.concatenate([(m - np.cross(w, J * w)) / J, (R @ hat(w)).ravel()])

    y0 = np.concatenate([w0, R0.ravel()])
    sol = solve_ivp(rhs, t_span, y0, method="DOP853", t_eval=t_eval, rtol=1e-12, atol=1e-14)
    return sol.y[:3].T, sol.y[3:].T.reshape(-1, 3, 3)


@pytest.mark.parametrize("J, w0", [(J_SEED, W0_SEED), (J_TRIAXIAL, W0_TRIAXIAL)],
                         ids=["seed-target", "triaxial"])
def test_propagate_attitude_one_hour_against_poisson_integration(J: FloatArray,
                                                                 w0: FloatArray) -> None:
    """One hour torque-free: unit norm, and R(q(t)) equals the directly integrated R(t).

    Norm: projected at every output, so | ||q|| - 1 | < 1e-12 (rounding, ~1e-16 expected).
    Accuracy: both integrators run DOP853 at rtol 1e-12 over ~140 rad of rotation; their
    global errors grow ~linearly to ~1e-11 (the Poisson solution also drifts off SO(3) by as
    much).  Measured: R 8e-12 (seed) / 2.6e-11 (triaxial), w 3e-14 / 4.5e-13 rad/s.
    Tolerance 1e-10 on R entries and 2e-12 rad/s on w; a wrong sign in Omega or a
    transposed R gives O(1) errors within seconds.
    """
    t = np.linspace(0.0, 3600.0, 1801)
    x = propagate_attitude(np.concatenate([w0, Q0_SEED]), J, t)
    assert np.max(np.abs(np.linalg.norm(x[:, 3:], axis=1) - 1.0)) < 1e-12
    R0 = Rotation.from_quat(Q0_SEED).as_matrix()
    w_ref, R_ref = _poisson_euler(J, w0, R0, (0.0, 3600.0), t_eval=t)
    assert np.max(np.abs(rotation_matrix(x[:, 3:]) - R_ref)) < 1e-10
    assert np.max(np.abs(x[:, :3] - w_ref)) < 2e-12
    # first-integral checks on the propagated state (relative, same 1e-12-per-hour budget)
    E = kinetic_energy(x[:, :3], J)
    H = angular_momentum_reference(x, J)
    assert np.max(np.abs(E / E[0] - 1.0)) < 1e-10
    assert np.max(np.linalg.norm(H - H[0], axis=1)) / np.linalg.norm(H[0]) < 1e-10


def test_propagate_attitude_piecewise_constant_torque() -> None:
    """210 ZOH torque intervals of 2 s (|m|_inf <= 1 N m, Table 1) vs. Poisson + Euler per
    interval.  Over 420 s the errors of both integrators stay ~1e-14; tolerance 1e-11."""
    t = np.linspace(0.0, 420.0, 211)
    rng = np.random.default_rng(7)
    torque = rng.uniform(-1.0, 1.0, size=(210, 3))
    x = propagate_attitude(np.concatenate([W0_TRIAXIAL, Q0_SEED]), J_TRIAXIAL, t, torque)
    w, R = W0_TRIAXIAL.copy(), Rotation.from_quat(Q0_SEED).as_matrix()
    err_R = err_w = 0.0
    for k in range(210):
        # Continue from the integrated R (never re-orthonormalized): a pure Poisson solution.
        w_path, R_path = _poisson_euler(J_TRIAXIAL, w, R, (t[k], t[k + 1]), torque[k])
        w, R = w_path[-1], R_path[-1]
        err_R = max(err_R, float(np.max(np.abs(rotation_matrix(x[k + 1, 3:]) - R))))
        err_w = max(err_w, float(np.max(np.abs(x[k + 1, :3] - w))))
    assert np.max(np.abs(x[-1, :3] - W0_TRIAXIAL)) > 0.01  # the torque did act
    assert err_R < 1e-11
    assert err_w < 1e-13
    assert np.max(np.abs(np.linalg.norm(x[:, 3:], axis=1) - 1.0)) < 1e-12


def test_propagate_attitude_single_point_and_normalizes_input() -> None:
    x = propagate_attitude(np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 2.0]), J_SEED, [5.0])
    np.testing.assert_array_equal(x, [[0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]])
