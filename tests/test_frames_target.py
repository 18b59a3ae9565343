"""Frames and the tumbling-target predictor.

References: Rz(n t)^T for the LVLH frame; the first integrals of torque-free motion; the
closed-form solution of the axisymmetric Euler equations; direct Poisson + Euler integration
for a triaxial tumbler; the geometric fact (Michael et al. 2013, Sec. 4: "the docking point
of the target is moving on a circle") that a point on the symmetry axis of a torque-free
axisymmetric body cones about the fixed angular momentum; finite differences of the port
position for the port velocity.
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
    kinetic_energy,
    normalize_quaternion,
    rotation_matrix,
)
from mpc_docking.models.frames import (
    AttitudeFrame,
    body_to_lvlh,
    lvlh_from_reference,
    lvlh_rate,
    point_lvlh,
    point_velocity_lvlh,
)
from mpc_docking.models.hcw import mean_motion
from mpc_docking.models.target import TargetPrediction, predict_target

FloatArray = NDArray[np.float64]

# Michael et al. (2013), Table 1 and Sec. 4 (target).
N_MOTION = mean_motion(7_071_000.0, 398.0e12)
J_SEED = np.array([1000.0, 2000.0, 1000.0])
W0_SEED = np.array([0.0, 0.0349, 0.017453])
Q0_SEED = normalize_quaternion([-0.05, 0.0, 0.0, 0.99875])
D_SEED = np.array([0.0, 1.01, 0.0])
J_TRIAXIAL = np.array([1000.0, 1500.0, 2200.0])
W0_TRIAXIAL = np.array([0.02, 0.0349, -0.017453])
FRAMES: tuple[AttitudeFrame, ...] = ("lvlh", "inertial")
HOUR = np.linspace(0.0, 3600.0, 1801)
EPS = np.finfo(float).eps


def _predict(frame: AttitudeFrame, t: FloatArray = HOUR, J: FloatArray = J_SEED,
             w0: FloatArray = W0_SEED, q0: FloatArray = Q0_SEED,
             d: FloatArray = D_SEED) -> TargetPrediction:
    return predict_target(q0, w0, J, d, t, mean_motion=N_MOTION, attitude_frame=frame)


def _rz(angle: float) -> FloatArray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


# --------------------------------------------------------------------------------------
# frames


def test_lvlh_from_reference_identity_at_epoch_and_for_lvlh_model() -> None:
    np.testing.assert_array_equal(lvlh_from_reference(0.0, N_MOTION, "inertial"), np.eye(3))
    C = lvlh_from_reference(np.linspace(0.0, 6000.0, 7), N_MOTION, "lvlh")
    np.testing.assert_array_equal(C, np.broadcast_to(np.eye(3), (7, 3, 3)))
    np.testing.assert_array_equal(lvlh_rate(N_MOTION, "lvlh"), np.zeros(3))
    np.testing.assert_array_equal(lvlh_rate(N_MOTION, "inertial"), [0.0, 0.0, N_MOTION])


@settings(max_examples=50, deadline=None)
@given(t=st.floats(0.0, 20000.0, allow_nan=False))
def test_lvlh_from_reference_is_rz_transpose(t: float) -> None:
    """C(t) = Rz(n t)^T: a vector fixed in inertial space turns at -n about z seen in LVLH."""
    C = lvlh_from_reference(t, N_MOTION, "inertial")
    np.testing.assert_allclose(C, _rz(N_MOTION * t).T, rtol=0, atol=4 * EPS)
    np.testing.assert_allclose(C, Rotation.from_rotvec([0.0, 0.0, -N_MOTION * t]).as_matrix(),
                               rtol=0, atol=1e-15)
    # An inertially fixed point (w = 0, q = identity) seen in LVLH moves with -omega_lvlh x p.
    d = np.array([0.3, -1.2, 0.7])
    q_id = np.array([0.0, 0.0, 0.0, 1.0])
    p = point_lvlh(q_id, d, t, N_MOTION, "inertial")
    v = point_velocity_lvlh(q_id, np.zeros(3), d, t, N_MOTION, "inertial")
    np.testing.assert_allclose(v, -np.cross([0.0, 0.0, N_MOTION], p), rtol=0, atol=1e-18)


def test_lvlh_frame_kinematics_c_dot() -> None:
    # C_dot = -[omega_lvlh]_x C (central difference; C is trigonometric in t: truncation
    # n^3 h^2 / 6 ~ 2e-14 and rounding eps / h ~ 2e-14 at h = 0.01 s, entries of C_dot ~ n
    # ~ 1e-3 rad/s: tolerance 1e-12 absolute).
    t, h = 1234.5, 0.01
    C_dot = (lvlh_from_reference(t + h, N_MOTION, "inertial")
             - lvlh_from_reference(t - h, N_MOTION, "inertial")) / (2 * h)
    w_hat = np.array([[0.0, -N_MOTION, 0.0], [N_MOTION, 0.0, 0.0], [0.0, 0.0, 0.0]])
    np.testing.assert_allclose(C_dot, -w_hat @ lvlh_from_reference(t, N_MOTION, "inertial"),
                               rtol=0, atol=1e-12)


def test_body_to_lvlh_composes_c_and_r() -> None:
    q = Rotation.random(3, rng=3).as_quat()
    t = np.array([0.0, 100.0, 2500.0])
    np.testing.assert_allclose(body_to_lvlh(q, t, N_MOTION, "inertial"),
                               np.stack([_rz(N_MOTION * ti).T for ti in t]) @ rotation_matrix(q),
                               rtol=0, atol=8 * EPS)


# --------------------------------------------------------------------------------------
# target predictor: first integrals, closed form, direct integration


@pytest.mark.parametrize("frame", FRAMES)
@pytest.mark.parametrize("J, w0", [(J_SEED, W0_SEED), (J_TRIAXIAL, W0_TRIAXIAL)],
                         ids=["seed-target", "triaxial"])
def test_prediction_conserves_energy_and_angular_momentum(frame: AttitudeFrame, J: FloatArray,
                                                          w0: FloatArray) -> None:
    """0.5 w.Jw and R(q) J w (in the attitude reference frame) are constant over one hour.

    Measured with DOP853 at rtol 1e-12: energy 2e-13 / 3e-12, |h - h0| / |h0| 1e-12 / 2e-11
    (seed / triaxial); tolerance 1e-10 relative.  In the 'inertial' model the reference frame
    is inertial, so h_ref is the inertial angular momentum; in the paper's 'lvlh' model LVLH
    plays that role."""
    pred = _predict(frame, J=J, w0=w0)
    x = np.concatenate([pred.rate_body, pred.quaternion], axis=1)
    E = kinetic_energy(pred.rate_body, J)
    h = angular_momentum_reference(x, J)
    assert np.max(np.abs(E / E[0] - 1.0)) < 1e-10
    assert np.max(np.linalg.norm(h - h[0], axis=1)) / np.linalg.norm(h[0]) < 1e-10
    # the same from the body-to-LVLH rotation: C(t)^T R_body_to_lvlh J w = h_ref
    C = lvlh_from_reference(pred.t, N_MOTION, frame)
    h_from_lvlh = np.einsum("kji,kjl,kl->ki", C, pred.R_body_to_lvlh, J * pred.rate_body)
    np.testing.assert_allclose(h_from_lvlh, h, rtol=0,
                               atol=1e-12 * float(np.linalg.norm(h[0])))


def test_axisymmetric_rates_closed_form() -> None:
    """J11 = J33 (Michael et al.: symmetric about body axis 2).

    Euler: J11 w1_dot = (J22 - J33) w2 w3 and J33 w3_dot = (J11 - J22) w1 w2, with w2
    constant, give w1_dot = lam w3, w3_dot = -lam w1, lam = (J22 - J11) / J11 * w2, so
    w1(t) = w1_0 cos(lam t) + w3_0 sin(lam t), w3(t) = w3_0 cos(lam t) - w1_0 sin(lam t):
    (w1, w3) turns clockwise in the (w1, w3) plane at rate lam (= w2 = 0.0349 rad/s here).
    Tolerance 2e-13 rad/s on rates of 0.02 rad/s (integrator rtol 1e-12, one hour; measured
    4.2e-14 rad/s)."""
    w0 = np.array([0.011, 0.0349, 0.017453])  # w1_0 != 0 so both terms are tested
    for frame in FRAMES:
        pred = _predict(frame, w0=w0)
        lam = (J_SEED[1] - J_SEED[0]) / J_SEED[0] * w0[1]
        c, s = np.cos(lam * pred.t), np.sin(lam * pred.t)
        np.testing.assert_allclose(pred.rate_body[:, 1], w0[1], rtol=0, atol=1e-15)
        np.testing.assert_allclose(pred.rate_body[:, 0], w0[0] * c + w0[2] * s, rtol=0,
                                   atol=2e-13)
        np.testing.assert_allclose(pred.rate_body[:, 2], w0[2] * c - w0[0] * s, rtol=0,
                                   atol=2e-13)


def _hat(w: FloatArray) -> FloatArray:
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


@pytest.mark.parametrize("frame", FRAMES)
def test_triaxial_tumbler_against_poisson_integration(frame: AttitudeFrame) -> None:
    """Port position C R d with R from direct Poisson + Euler integration (no quaternions).
    Tolerance 1e-10 m on a 1.5 m lever over one hour (measured 3.6e-11 m; rates 4.5e-13 rad/s
    against a 2e-12 rad/s tolerance)."""
    d = np.array([0.4, 1.2, -0.6])

    def rhs(_t: float, y: FloatArray) -> FloatArray:
        w, R = y[:3], y[3:].reshape(3, 3)
        return np.concatenate([-np.cross(w, J_TRIAXIAL * w) / J_TRIAXIAL, (R @ _hat(w)).ravel()])

    y0 = np.concatenate([W0_TRIAXIAL, Rotation.from_quat(Q0_SEED).as_matrix().ravel()])
    sol = solve_ivp(rhs, (0.0, 3600.0), y0, method="DOP853", t_eval=HOUR, rtol=1e-12,
                    atol=1e-14)
    R_ref = sol.y[3:].T.reshape(-1, 3, 3)
    C = lvlh_from_reference(HOUR, N_MOTION, frame)
    pred = _predict(frame, J=J_TRIAXIAL, w0=W0_TRIAXIAL, d=d)
    assert np.ptp(pred.rate_body[:, 0]) > 0.01  # it does tumble
    np.testing.assert_allclose(pred.port_lvlh, C @ R_ref @ d, rtol=0, atol=1e-10)
    np.testing.assert_allclose(pred.rate_body, sol.y[:3].T, rtol=0, atol=2e-12)


# --------------------------------------------------------------------------------------
# the docking point moves on a circle (axisymmetric target)


def _fit_circle(points: FloatArray) -> tuple[FloatArray, FloatArray, float, float, float]:
    """Least-squares plane (SVD) and circle (linear Kasa fit in the plane).

    Returns (centre, unit normal, radius, max out-of-plane distance, max radius deviation).
    """
    mean = points.mean(axis=0)
    _, _, vt = np.linalg.svd(points - mean)
    normal, e1, e2 = vt[2], vt[0], vt[1]
    off_plane = float(np.max(np.abs((points - mean) @ normal)))
    u, v = (points - mean) @ e1, (points - mean) @ e2
    # |p - c|^2 = r^2  <=>  2 c_u u + 2 c_v v + (r^2 - c_u^2 - c_v^2) = u^2 + v^2
    M = np.column_stack([2 * u, 2 * v, np.ones_like(u)])
    (cu, cv, k), *_ = np.linalg.lstsq(M, u**2 + v**2, rcond=None)
    radius = float(np.sqrt(k + cu**2 + cv**2))
    centre = mean + cu * e1 + cv * e2
    dev = float(np.max(np.abs(np.linalg.norm(points - centre, axis=1) - radius)))
    return centre, normal, radius, off_plane, dev


def test_docking_point_moves_on_a_circle_lvlh_model() -> None:
    """Paper's 'lvlh' model: p(t) = R(q(t)) d in LVLH lies on a circle to 1e-9 m.

    d = [0, 1.01, 0] lies on the symmetry axis e2, and h_ref . R e2 = J22 w2 is constant, so
    the axis cones about the constant h at a fixed angle: p is on the sphere |p| = 1.01 m and
    in the plane p . h_hat = const.  The circle's normal is h_hat and its centre is on the h
    axis.  Measured deviations are ~1e-13 m (integration error at rtol 1e-12 on a 1 m lever)."""
    pred = _predict("lvlh")
    centre, normal, radius, off_plane, dev = _fit_circle(pred.port_lvlh)
    assert off_plane < 1e-9
    assert dev < 1e-9
    h = angular_momentum_reference(np.concatenate([W0_SEED, Q0_SEED]), J_SEED)
    h_hat = h / np.linalg.norm(h)
    assert abs(abs(normal @ h_hat) - 1.0) < 1e-12
    np.testing.assert_allclose(centre, (pred.port_lvlh[0] @ h_hat) * h_hat, rtol=0, atol=1e-9)
    # cone half-angle: cos = J22 w2 / |h|
    cos_cone = J_SEED[1] * W0_SEED[1] / np.linalg.norm(h)
    assert radius == pytest.approx(1.01 * np.sqrt(1.0 - cos_cone**2), rel=1e-9)
    assert radius > 0.2  # a real circle, not a point


def test_docking_point_circle_inertial_model() -> None:
    """Physical model: C(t)^T p_lvlh(t) traces the same circle in the inertial frame, while
    p_lvlh itself does not stay on it (LVLH turns by n * 1 h = 3.8 rad)."""
    lv, inert = _predict("lvlh"), _predict("inertial")
    C = lvlh_from_reference(inert.t, N_MOTION, "inertial")
    p_inertial = np.einsum("kji,kj->ki", C, inert.port_lvlh)
    np.testing.assert_allclose(p_inertial, lv.port_lvlh, rtol=0, atol=1e-12)
    c_ref, n_ref, r_ref, _, _ = _fit_circle(lv.port_lvlh)
    centre, normal, radius, off_plane, dev = _fit_circle(p_inertial)
    assert off_plane < 1e-9 and dev < 1e-9
    np.testing.assert_allclose(centre, c_ref, rtol=0, atol=1e-9)
    assert radius == pytest.approx(r_ref, abs=1e-9)
    assert abs(abs(normal @ n_ref) - 1.0) < 1e-12
    _, _, _, off_plane_lvlh, _ = _fit_circle(inert.port_lvlh)
    assert off_plane_lvlh > 0.1


# --------------------------------------------------------------------------------------
# the port velocity is the time derivative of the port position (in LVLH)


@pytest.mark.parametrize("frame", FRAMES)
@pytest.mark.parametrize("J, w0", [(J_SEED, W0_SEED), (J_TRIAXIAL, W0_TRIAXIAL)],
                         ids=["seed-target", "triaxial"])
def test_port_velocity_is_derivative_of_port_position(frame: AttitudeFrame, J: FloatArray,
                                                      w0: FloatArray) -> None:
    """Fourth-order central difference of port_lvlh on a 0.1 s grid.

    Truncation h^4 |p^(5)| / 30 with |p^(5)| ~ |d| (0.08 rad/s)^5 ~ 4e-6 m/s^5 gives ~1e-11;
    the integrator's smooth error (~1e-13 m) adds ~1e-12.  Tolerance 1e-10 m/s on velocities
    of ~0.02 m/s.  The transport term -omega_lvlh x p of the 'inertial' model is ~1e-3 m/s,
    seven orders above the tolerance."""
    h = 0.1
    t = np.arange(0.0, 120.0 + h / 2, h) + 500.0  # estimate at t[0] = 500 s: C(t) != I
    pred = _predict(frame, t=t, J=J, w0=w0)
    p = pred.port_lvlh
    fd = (p[:-4] - 8 * p[1:-3] + 8 * p[3:-1] - p[4:]) / (12 * h)
    np.testing.assert_allclose(pred.port_velocity_lvlh[2:-2], fd, rtol=0, atol=1e-10)
    if frame == "inertial":
        transport = np.cross(lvlh_rate(N_MOTION, frame), p)
        assert np.min(np.linalg.norm(transport, axis=1)) > 1e-4


def test_prediction_shapes_and_initial_values() -> None:
    t = np.linspace(0.0, 10.0, 6)
    pred = _predict("inertial", t=t)
    assert pred.t.shape == (6,) and pred.quaternion.shape == (6, 4)
    assert pred.R_body_to_lvlh.shape == (6, 3, 3) and pred.port_velocity_lvlh.shape == (6, 3)
    np.testing.assert_allclose(pred.quaternion[0], Q0_SEED, rtol=0, atol=2 * EPS)  # renormalized
    np.testing.assert_allclose(pred.port_lvlh[0], rotation_matrix(Q0_SEED) @ D_SEED, atol=1e-16)


@given(seed=st.integers(0, 2**32 - 1), inertial=st.booleans(), K=st.integers(1, 40))
def test_compiled_port_prediction_equals_the_frame_functions(seed: int, inertial: bool,
                                                             K: int) -> None:
    """The prediction's compiled rotation, docking point and its velocity are
    :func:`body_to_lvlh`, :func:`point_lvlh` and :func:`point_velocity_lvlh` (rounding: a
    dozen operations on O(1) factors, 1e-15 of the magnitudes)."""
    from mpc_docking.models.frames import body_to_lvlh, point_lvlh, point_velocity_lvlh
    from mpc_docking.models.target import _prediction

    rng = np.random.default_rng(seed)
    frame = "inertial" if inertial else "lvlh"
    t = np.sort(rng.uniform(0.0, 6000.0, K))
    w = 0.1 * rng.normal(size=(K, 3))
    q = rng.normal(size=(K, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    d = rng.normal(size=3)
    n = 1.1e-3
    out = _prediction(t, w, q, d, n, frame)
    scale = float(np.linalg.norm(d))
    np.testing.assert_allclose(out.R_body_to_lvlh, body_to_lvlh(q, t, n, frame), rtol=0.0,
                               atol=1e-15 * 4)
    np.testing.assert_allclose(out.port_lvlh, point_lvlh(q, d, t, n, frame), rtol=0.0,
                               atol=1e-15 * 4 * scale)
    np.testing.assert_allclose(out.port_velocity_lvlh,
                               point_velocity_lvlh(q, w, d, t, n, frame), rtol=0.0,
                               atol=1e-15 * 4 * scale * (1.0 + float(np.abs(w).max())))
