"""The closed-form torque-free motion (models/torque_free.py) against an independent tight
integration of the same equations (solve_ivp DOP853 at rtol 1e-12, atol 1e-14: Euler's
equations and the quaternion kinematics), the first integrals (kinetic energy, the
reference-frame angular momentum), and the steady spin's exact rotation.

Tolerances.  The reference's global error over T seconds of a tumble at |w| rad/s is about
rtol * (1 + |w| T) on the quaternion (one unit of rtol per radian turned, measured:
~1e-12 at |w| T ~ 50); the closed form's own error is ~1e-13 (the quadrature's agreement
test 1e-9, divided by the 2^16 of one halving of 8-point Gauss-Legendre, plus the elliptic
functions' rounding).  So the quaternion must agree to 1e-10 (1 + |w| T) and the rates to
1e-10 |w| (1 + |w| T) -- two orders above both errors, several below anything the controller
could feel (a 1 m port arm: 1e-10 m per radian turned).
"""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.typing import NDArray

from mpc_docking.models.attitude import (
    angular_momentum_reference,
    kinetic_energy,
    propagate_attitude,
)
from mpc_docking.models.target import integrate_target_motion, predict_target_fast
from mpc_docking.models.torque_free import MAX_AXIS_REACH, qmul, torque_free_motion

FloatArray = NDArray[np.float64]

moment = st.floats(100.0, 5000.0)
rate = st.floats(-0.15, 0.15)
unit = st.floats(-1.0, 1.0)


def _reference(J: FloatArray, w: FloatArray, q: FloatArray, t: FloatArray) -> FloatArray:
    return propagate_attitude(np.r_[w, q / np.linalg.norm(q)], J, t, rtol=1e-12, atol=1e-14)


def _check(J: FloatArray, w: FloatArray, q: FloatArray, t: FloatArray) -> bool:
    """Compare with the reference; False when the closed form declined (None)."""
    out = torque_free_motion(J, w, q, t)
    if out is None:
        return False
    rates, quats = out
    ref = _reference(J, w, q, t)
    turned = 1.0 + float(np.linalg.norm(w)) * np.abs(t - t[0])
    scale = max(float(np.linalg.norm(w)), 1e-12)
    err_w = np.max(np.abs(rates - ref[:, :3]), axis=1) / scale
    err_q = np.max(np.abs(quats - ref[:, 3:]), axis=1)  # the sign too: the continuous solution
    assert np.all(err_w <= 1e-10 * turned), (err_w / turned).max()
    assert np.all(err_q <= 1e-10 * turned), (err_q / turned).max()
    x = np.hstack([rates, quats])
    np.testing.assert_allclose(kinetic_energy(rates, J), kinetic_energy(w, J), rtol=1e-12)
    H0 = angular_momentum_reference(np.r_[w, q / np.linalg.norm(q)], J)
    np.testing.assert_allclose(angular_momentum_reference(x, J), np.tile(H0, (t.size, 1)),
                               rtol=0.0, atol=1e-11 * float(np.linalg.norm(H0)))
    return True


@settings(max_examples=60)
@given(st.tuples(moment, moment, moment), st.tuples(rate, rate, rate),
       st.tuples(unit, unit, unit, unit).filter(lambda v: np.linalg.norm(v) > 0.1),
       st.lists(st.floats(0.0, 900.0), min_size=1, max_size=6),
       st.sampled_from(["triaxial", "twin_low", "twin_high"]))
def test_closed_form_matches_the_integrated_equations(
        J: tuple[float, float, float], w: tuple[float, float, float],
        q: tuple[float, float, float, float], times: list[float], shape: str) -> None:
    Jv = np.array(J)
    s = np.sort(Jv)
    if shape == "twin_low":  # axisymmetric, the symmetry axis the largest moment
        Jv = np.where(Jv == s[1], s[0], Jv)
    elif shape == "twin_high":
        Jv = np.where(Jv == s[1], s[2], Jv)
    wv = np.array(w)
    if np.linalg.norm(wv) < 1e-4:
        wv = wv + 1e-3
    t = np.unique(np.concatenate([[3.0, 3.5], 3.0 + np.array(times)]))
    _check(Jv, wv, np.array(q), t)


def test_closed_form_on_the_seed_and_dispersed_tumblers_is_taken() -> None:
    """The seed's tumbler and typical campaign tumblers use the closed form (no fallback)."""
    rng = np.random.default_rng(7)
    q0 = np.array([-0.05, 0.0, 0.0, 0.99875])
    assert _check(np.array([1000.0, 2000.0, 1000.0]), np.array([0.0, 0.0349, 0.017453]), q0,
                  np.array([0.0, 100.0, 420.0]))
    taken = 0
    for _ in range(20):
        J = np.array([1000.0, 2000.0, 1000.0]) * (1.0 + rng.uniform(-0.03, 0.03, 3))
        w = np.array([0.0, 0.0349, 0.017453]) * 1.05 + rng.normal(0.0, 8.7e-4, 3)
        taken += _check(J, w, q0, np.linspace(0.0, 420.0, 31))
    assert taken == 20


def test_steady_spins_are_exact_rotations() -> None:
    """A principal-axis spin, a spin in an axisymmetric body's degenerate plane and any spin
    of a spherical body keep their rate: the attitude is q0 (x) exp(w t / 2)."""
    t = np.array([0.0, 10.0, 400.0])
    q0 = np.array([0.1, -0.2, 0.3, 0.9]) / np.linalg.norm([0.1, -0.2, 0.3, 0.9])
    for J, w in [((1000.0, 2000.0, 3000.0), (0.0, 0.05, 0.0)),
                 ((1000.0, 2000.0, 1000.0), (0.03, 0.0, -0.04)),
                 ((1500.0, 1500.0, 1500.0), (0.01, 0.02, 0.03))]:
        out = torque_free_motion(np.array(J), np.array(w), q0, t)
        assert out is not None
        rates, quats = out
        np.testing.assert_array_equal(rates, np.tile(w, (3, 1)))
        ref = _reference(np.array(J), np.array(w), q0, t)
        np.testing.assert_allclose(quats, ref[:, 3:], atol=1e-10)


def test_ill_conditioned_cases_decline_and_the_controller_integrates() -> None:
    """Near the separatrix (a spin about the intermediate axis) and with the momentum near
    both candidate axes the closed form declines; the controller's prediction is then the
    DOP853 integration, and elsewhere both agree."""
    J = np.array([1000.0, 2000.0, 3000.0])
    t = np.array([0.0, 200.0, 420.0])
    q0 = np.array([0.0, 0.0, 0.0, 1.0])
    near_separatrix = np.array([1e-7, 0.05, 1e-7])
    assert torque_free_motion(J, near_separatrix, q0, t) is None
    # an axisymmetric body whose momentum sweeps close by both transverse axes
    Jt = np.array([700.0, 1040.0, 1040.0])
    wt = np.array([0.002, -0.03, -0.03])
    reach = Jt[1:] * np.linalg.norm(wt[1:]) / np.linalg.norm(Jt * wt)
    assert reach.min() > MAX_AXIS_REACH
    assert torque_free_motion(Jt, wt, q0, t) is None
    d = np.array([0.0, 1.01, 0.0])
    for w in (near_separatrix, np.array([0.01, 0.03, -0.02])):
        fast = predict_target_fast(q0, w, J, d, t, mean_motion=1e-3,
                                   attitude_frame="inertial", rtol=1e-10, atol=1e-12)
        rates, quats = integrate_target_motion(q0, w, J, t, rtol=1e-12, atol=1e-14)
        np.testing.assert_allclose(fast.rate_body, rates, atol=1e-11)
        np.testing.assert_allclose(fast.quaternion, quats, atol=1e-9)


def test_qmul_composes_rotations() -> None:
    from mpc_docking.models.attitude import rotation_matrix

    rng = np.random.default_rng(3)
    p, q = rng.normal(size=(2, 5, 4))
    p /= np.linalg.norm(p, axis=1, keepdims=True)
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    np.testing.assert_allclose(rotation_matrix(qmul(p, q)),
                               rotation_matrix(p) @ rotation_matrix(q), atol=1e-14)


@settings(max_examples=200)
@given(st.floats(-200.0, 200.0), st.one_of(st.floats(0.0, 1.0), st.floats(0.0, 2e-9),
                                           st.floats(1.0 - 2e-10, 1.0)))
def test_compiled_jacobi_functions_are_scipys(u: float, m: float) -> None:
    """The compiled sn, cn, dn (Cephes' descending Landen transformation, as in
    ``scipy.special.ellipj``) are scipy's, to one unit in the last place, on the whole
    parameter range and both limiting forms."""
    from scipy.special import ellipj

    from mpc_docking.models.torque_free import ellipj_compiled

    expected = np.array(ellipj(u, m)[:3])
    np.testing.assert_allclose(np.array(ellipj_compiled(u, m)), expected, rtol=0.0,
                               atol=2.0 * np.spacing(1.0))


@settings(max_examples=200)
@given(st.floats(-np.pi, np.pi), st.one_of(st.floats(0.0, 1.0 - 1e-6), st.floats(0.0, 1e-9),
                                           st.floats(1.0 - 1e-5, 1.0 - 1e-6)))
def test_compiled_incomplete_elliptic_integral_is_scipys(phi: float, m: float) -> None:
    """Carlson's R_F gives ``F(phi | m)`` as ``scipy.special.ellipkinc`` does, over the
    amplitudes the closed form asks (an ``atan2``) and the parameters it accepts.  Against a
    40-digit mpmath reference (6000 draws, near the separatrix too) both were within 1.5e-14
    of ``max(1, F)`` (the reduction by ``k pi`` adds ``2 k K(m)``, K up to ~8 here): they must
    agree to twice that."""
    from scipy.special import ellipkinc

    from mpc_docking.models.torque_free import ellipf_compiled

    expected = float(ellipkinc(phi, m))
    assert abs(ellipf_compiled(phi, m) - expected) <= 3e-14 * max(1.0, abs(expected))
