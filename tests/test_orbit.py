"""Tests of mpc_docking.sim.orbit: gravity, the LVLH frame, LVLH <-> ECI conversions."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.typing import ArrayLike, NDArray

from mpc_docking.models.frames import lvlh_from_reference
from mpc_docking.sim.orbit import (
    J2_EARTH,
    R_EARTH_M,
    circular_orbit_state,
    gravity_acceleration_eci,
    gravity_potential_eci,
    inertial_from_relative,
    lvlh_angular_velocity,
    lvlh_basis,
    relative_from_difference,
    relative_state_lvlh,
)

FloatArray = NDArray[np.float64]


def _norm(x: ArrayLike) -> float:
    """Euclidean norm as a Python float."""
    return float(np.linalg.norm(x))

MU = 3.986004418e14  # Earth GM, m^3/s^2 (WGS-84 / EGM-96)
EPS = float(np.finfo(float).eps)

unit_component = st.floats(-1.0, 1.0, allow_nan=False, allow_infinity=False)


@st.composite
def orbit_states(draw: st.DrawFn) -> tuple[FloatArray, FloatArray, FloatArray]:
    """A random bound-ish ECI state (r, v) of LEO..GEO size and an arbitrary acceleration."""
    u = np.array([draw(unit_component) for _ in range(3)])
    w = np.array([draw(unit_component) for _ in range(3)])
    nu, nw = _norm(u), _norm(w)
    if min(nu, nw) < 0.1 or _norm(np.cross(u, w)) < 0.1 * nu * nw:  # degenerate
        u, w = np.array([0.3, -0.8, 0.5]), np.array([0.9, 0.1, -0.2])
    radius = draw(st.floats(6.6e6, 4.3e7, allow_nan=False, allow_infinity=False))
    r = radius * u / _norm(u)
    speed = draw(st.floats(0.5, 1.4, allow_nan=False, allow_infinity=False)) * np.sqrt(MU / radius)
    v = speed * w / _norm(w)
    a = gravity_acceleration_eci(r, MU, j2=True) + np.array(
        [draw(st.floats(-1e-2, 1e-2, allow_nan=False, allow_infinity=False)) for _ in range(3)]
    )
    return r, v, a




def _vectors(bound: float) -> st.SearchStrategy[FloatArray]:
    component = st.floats(-bound, bound, allow_nan=False, allow_infinity=False)
    return st.lists(component, min_size=3, max_size=3).map(np.array)


relative_vectors = _vectors(1e4)  # m
relative_velocities = _vectors(10.0)  # m/s


# --- gravity ---------------------------------------------------------------------------


def test_two_body_gravity_magnitude_and_direction() -> None:
    r = np.array([3.0e6, -4.0e6, 5.0e6])
    a = gravity_acceleration_eci(r, MU)
    # rtol: closed form, only rounding differs.
    np.testing.assert_allclose(a, -MU * r / _norm(r) ** 3, rtol=1e-15)


def test_j2_equator_and_pole_values() -> None:
    """J2 strengthens gravity by 3/2 J2 (R/r)^2 at the equator and weakens it by 3 J2 (R/r)^2
    at the poles (Vallado, Fundamentals of Astrodynamics, 4th ed., Eq. 8-26 evaluated at
    latitude 0 and 90 deg)."""
    r = 7.0e6
    g0 = MU / r**2
    c = J2_EARTH * (R_EARTH_M / r) ** 2
    eq = gravity_acceleration_eci([r, 0.0, 0.0], MU, j2=True)
    pole = gravity_acceleration_eci([0.0, 0.0, r], MU, j2=True)
    # rtol: closed form, only rounding differs.
    np.testing.assert_allclose(eq, [-g0 * (1.0 + 1.5 * c), 0.0, 0.0], rtol=1e-14)
    np.testing.assert_allclose(pole, [0.0, 0.0, -g0 * (1.0 - 3.0 * c)], rtol=1e-14)


@pytest.mark.parametrize("j2", [False, True])
def test_gravity_is_minus_gradient_of_potential(j2: bool) -> None:
    r = np.array([4.1e6, -3.3e6, 4.4e6])
    h = 10.0  # m; central-difference truncation ~ h^2 |U'''| ~ 1e-12 of |g|
    grad = np.array([
        (gravity_potential_eci(r + h * e, MU, j2=j2) - gravity_potential_eci(r - h * e, MU, j2=j2))
        / (2 * h)
        for e in np.eye(3)
    ])
    a = gravity_acceleration_eci(r, MU, j2=j2)
    # atol: truncation O(h^2) plus rounding of U (~1e-16 * 6e7 J/kg / 20 m ~ 3e-10 m/s^2).
    np.testing.assert_allclose(a, -grad, rtol=0.0, atol=2e-9)
    if j2:  # the J2 part itself (~1e-2 m/s^2) is resolved, not only the central term
        a_j2 = a - gravity_acceleration_eci(r, MU)
        assert _norm(a_j2) > 1e-3


def test_gravity_is_vectorized() -> None:
    rng = np.random.default_rng(1)
    r = rng.normal(size=(4, 5, 3)) * 7e6
    stacked = gravity_acceleration_eci(r, MU, j2=True)
    loop = np.array([[gravity_acceleration_eci(x, MU, j2=True) for x in row] for row in r])
    # rtol: identical arithmetic element by element.
    np.testing.assert_allclose(stacked, loop, rtol=1e-15)
    u = gravity_potential_eci(r, MU, j2=True)
    assert u.shape == (4, 5)


# --- LVLH frame ------------------------------------------------------------------------


def test_circular_orbit_lvlh_is_eci_at_epoch_and_turns_like_frames_module() -> None:
    a = 7071000.0
    r0, v0 = circular_orbit_state(a, MU)
    n = np.sqrt(MU / a**3)
    # atol: exact construction up to rounding.
    np.testing.assert_allclose(lvlh_basis(r0, v0), np.eye(3), atol=1e-15)
    np.testing.assert_allclose(
        lvlh_angular_velocity(r0, v0, gravity_acceleration_eci(r0, MU)), [0, 0, n], rtol=1e-15
    )
    # Along the analytic circular orbit, C(t) equals models.frames' Rz(n t)^T.
    t = np.linspace(0.0, 6000.0, 7)
    c, s = np.cos(n * t), np.sin(n * t)
    r = a * np.stack([c, s, 0 * t], axis=-1)
    v = np.sqrt(MU / a) * np.stack([-s, c, 0 * t], axis=-1)
    # atol: rounding of cos/sin and of the normalizations.
    np.testing.assert_allclose(
        lvlh_basis(r, v), lvlh_from_reference(t, n, "inertial"), atol=1e-14
    )


@settings(max_examples=100, deadline=None)
@given(orbit_states())
def test_lvlh_basis_is_a_right_handed_hill_frame(state: tuple[FloatArray, ...]) -> None:
    r, v, _ = state
    C = lvlh_basis(r, v)
    # atol: orthonormality to rounding.
    np.testing.assert_allclose(C @ C.T, np.eye(3), atol=1e-14)
    assert np.linalg.det(C) == pytest.approx(1.0, abs=1e-14)
    np.testing.assert_allclose(C @ r, [_norm(r), 0, 0], atol=1e-14 * _norm(r))
    h = np.cross(r, v)
    np.testing.assert_allclose(C @ h, [0, 0, _norm(h)], atol=1e-14 * _norm(h))
    assert (C @ v)[1] > 0.0  # along-track axis: v . y = |h| / |r| > 0


@settings(max_examples=100, deadline=None)
@given(orbit_states())
def test_lvlh_angular_velocity_is_the_rate_of_the_basis(state: tuple[FloatArray, ...]) -> None:
    """[omega x] = -C_dot C^T, with C_dot the derivative of C(r, v) along (r_dot, v_dot) = (v, a).

    Checked by a central difference of C along that direction, for arbitrary accelerations
    (including out-of-plane ones, which make omega_x nonzero).
    """
    r, v, a = state
    eps = 1e-2  # s; the difference error O(eps^2 |omega|^3) ~ 1e-13 rad/s
    C_dot = (lvlh_basis(r + eps * v, v + eps * a) - lvlh_basis(r - eps * v, v - eps * a)) / (
        2 * eps
    )
    W = -C_dot @ lvlh_basis(r, v).T
    omega_num = np.array([W[2, 1], W[0, 2], W[1, 0]])
    omega = lvlh_angular_velocity(r, v, a)
    # atol: rounding of C (1e-16) amplified by 1/(2 eps) = 50, and the O(eps^2) error.
    np.testing.assert_allclose(omega, omega_num, rtol=0.0, atol=1e-12)
    np.testing.assert_allclose(W, -W.T, atol=1e-12)  # the derivative is a rotation rate


def test_j2_makes_the_lvlh_frame_roll_for_an_inclined_orbit() -> None:
    """With J2 the orbit-normal acceleration is nonzero off the equator: omega_x = r a_n / h."""
    a = 7.0e6
    i = np.deg2rad(51.6)
    u = np.deg2rad(30.0)  # argument of latitude, so z != 0
    r = a * np.array([np.cos(u), np.sin(u) * np.cos(i), np.sin(u) * np.sin(i)])
    v = np.sqrt(MU / a) * np.array([-np.sin(u), np.cos(u) * np.cos(i), np.cos(u) * np.sin(i)])
    omega = lvlh_angular_velocity(r, v, gravity_acceleration_eci(r, MU, j2=True))
    assert abs(omega[0]) > 1e-7  # J2: ~1e-6 rad/s here
    omega_2b = lvlh_angular_velocity(r, v, gravity_acceleration_eci(r, MU))
    assert abs(omega_2b[0]) < 1e-18  # central gravity has no normal component


# --- conversions -----------------------------------------------------------------------


@settings(max_examples=200, deadline=None)
@given(orbit_states(), relative_vectors, relative_velocities)
def test_inertial_to_relative_to_inertial_round_trip(
    state: tuple[FloatArray, ...], rho: FloatArray, rho_dot: FloatArray
) -> None:
    r_t, v_t, a_t = state
    C = lvlh_basis(r_t, v_t)
    r_s, v_s = r_t + C.T @ rho, v_t + C.T @ rho_dot  # any servicer state near the target
    rho2, rho_dot2 = relative_state_lvlh(r_t, v_t, r_s, v_s, a_t)
    r_s2, v_s2 = inertial_from_relative(r_t, v_t, rho2, rho_dot2, a_t)
    # rtol 1e-12 relative to the ECI magnitudes (the spec); rounding is ~1e-16.
    np.testing.assert_allclose(r_s2, r_s, rtol=0, atol=1e-12 * _norm(r_s))
    np.testing.assert_allclose(v_s2, v_s, rtol=0, atol=1e-12 * _norm(v_s))


@settings(max_examples=200, deadline=None)
@given(orbit_states(), relative_vectors, relative_velocities)
def test_relative_to_inertial_to_relative_round_trip(
    state: tuple[FloatArray, ...], rho: FloatArray, rho_dot: FloatArray
) -> None:
    r_t, v_t, a_t = state
    r_s, v_s = inertial_from_relative(r_t, v_t, rho, rho_dot, a_t)
    rho2, rho_dot2 = relative_state_lvlh(r_t, v_t, r_s, v_s, a_t)
    # Storing r_s, v_s in ECI rounds them to ulp(|r|), ulp(|v|): rho can only come back to a
    # few ulp(|r_t|) (~1e-8 m at GEO) and rho_dot to ulp(|v|) + |omega| ulp(|r|);
    # the rest is 1e-12 relative.
    omega = _norm(lvlh_angular_velocity(r_t, v_t, a_t))
    atol_r = 8 * EPS * _norm(r_t)
    atol_v = 8 * EPS * (_norm(v_t) + omega * _norm(r_t))
    np.testing.assert_allclose(rho2, rho, rtol=1e-12, atol=atol_r)
    np.testing.assert_allclose(rho_dot2, rho_dot, rtol=1e-12, atol=atol_v)
    # From the ECI *differences* no digits are lost at all.
    C = lvlh_basis(r_t, v_t)
    omega_vec = lvlh_angular_velocity(r_t, v_t, a_t)
    dr, dv = C.T @ rho, C.T @ (rho_dot + np.cross(omega_vec, rho))
    rho3, rho_dot3 = relative_from_difference(r_t, v_t, dr, dv, a_t)
    scale_v = _norm(rho_dot) + _norm(omega_vec) * _norm(rho)
    np.testing.assert_allclose(rho3, rho, rtol=0, atol=1e-12 * max(_norm(rho), 1.0))
    np.testing.assert_allclose(rho_dot3, rho_dot, rtol=0, atol=1e-12 * max(scale_v, 1e-3))


def test_relative_velocity_is_seen_in_the_rotating_frame() -> None:
    """A servicer at rest in ECI next to the target moves backwards at omega x rho in LVLH."""
    a = 7071000.0
    r_t, v_t = circular_orbit_state(a, MU)
    n = np.sqrt(MU / a**3)
    rho_eci = np.array([0.0, -10.0, 0.0])
    a_t = gravity_acceleration_eci(r_t, MU)
    rho, rho_dot = relative_state_lvlh(r_t, v_t, r_t + rho_eci, v_t, a_t)
    # rho_dot = -omega x rho = -[0,0,n] x [0,-10,0] = [-10 n, 0, 0] (by hand).
    np.testing.assert_allclose(rho, rho_eci, atol=1e-15)
    np.testing.assert_allclose(rho_dot, [-10.0 * n, 0.0, 0.0], rtol=1e-14, atol=1e-18)


def test_conversions_are_vectorized() -> None:
    rng = np.random.default_rng(2)
    a = 7.0e6
    ang = rng.uniform(0, 2 * np.pi, size=5)
    r_t = a * np.stack([np.cos(ang), np.sin(ang), 0.1 * np.ones(5)], axis=-1)
    v_t = np.sqrt(MU / a) * np.stack([-np.sin(ang), np.cos(ang), 0.2 * np.ones(5)], axis=-1)
    a_t = gravity_acceleration_eci(r_t, MU, j2=True)
    rho, rho_dot = rng.normal(size=(5, 3)) * 50, rng.normal(size=(5, 3)) * 0.1
    r_s, v_s = inertial_from_relative(r_t, v_t, rho, rho_dot, a_t)
    for k in range(5):
        r1, v1 = inertial_from_relative(r_t[k], v_t[k], rho[k], rho_dot[k], a_t[k])
        # rtol: identical arithmetic element by element.
        np.testing.assert_allclose(r_s[k], r1, rtol=1e-15)
        np.testing.assert_allclose(v_s[k], v1, rtol=1e-15)
    rho2, _ = relative_state_lvlh(r_t, v_t, r_s, v_s, a_t)
    assert rho2.shape == (5, 3)
