"""Tests of the nonlinear truth plant mpc_docking.sim.plant.

Each test would fail if a piece of the physics were wrong: the reference is either an
independent closed form, a conserved quantity, or a separately written model
(HCW state-transition matrix, models.attitude.propagate_attitude, models.frames).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
from numpy.typing import ArrayLike, NDArray
from scipy.integrate import quad
from scipy.optimize import minimize_scalar
from scipy.spatial.transform import Rotation

from mpc_docking import load_scenario
from mpc_docking.models.attitude import (
    angular_momentum_reference,
    kinetic_energy,
    propagate_attitude,
    rotation_matrix,
)
from mpc_docking.models.frames import point_lvlh, point_velocity_lvlh
from mpc_docking.models.hcw import cw_state_transition, hcw_discrete
from mpc_docking.scenario import Scenario
from mpc_docking.sim.interface import PlantParameters
from mpc_docking.sim.orbit import (
    circular_orbit_state,
    gravity_acceleration_eci,
    gravity_potential_eci,
    inertial_from_relative,
    lvlh_basis,
)
from mpc_docking.sim.plant import (
    TRUTH_STATE_SIZE,
    StepResult,
    TruthPlant,
    TruthState,
    docking_errors,
    initial_truth_state,
    plant_parameters_from_scenario,
    relative_state,
)

FloatArray = NDArray[np.float64]


def _norm(x: ArrayLike) -> float:
    """Euclidean norm as a Python float."""
    return float(np.linalg.norm(x))

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"
ZERO3 = np.zeros(3)


@pytest.fixture(scope="module")
def tumbling() -> Scenario:
    """The default scenario with the gravity gradient off: the references of this file are
    torque-free (rigid-body invariants, Euler's equations, HCW); the torque has its own tests
    (tests/test_gravity_gradient.py)."""
    scn = load_scenario(SCENARIOS / "tumbling_target.toml")
    return dataclasses.replace(scn, orbit=dataclasses.replace(scn.orbit, gravity_gradient=False))


@pytest.fixture(scope="module")
def params(tumbling: Scenario) -> PlantParameters:
    return plant_parameters_from_scenario(tumbling)


def _with_relative(
    state: TruthState, params: PlantParameters, rho: FloatArray, rho_dot: FloatArray,
    *, x_att_servicer: FloatArray | None = None,
) -> TruthState:
    """The same target, the servicer moved to (rho, rho_dot) in LVLH."""
    a_t = gravity_acceleration_eci(state.r_target_eci, params.mu_m3ps2, j2=params.j2)
    r_s, v_s = inertial_from_relative(state.r_target_eci, state.v_target_eci, rho, rho_dot, a_t)
    x_att = state.x_att_servicer if x_att_servicer is None else x_att_servicer
    return dataclasses.replace(state, r_servicer_eci=r_s, v_servicer_eci=v_s, x_att_servicer=x_att)


def _x_att(q: FloatArray, w: FloatArray | None = None) -> FloatArray:
    return np.concatenate([np.zeros(3) if w is None else w, q])


# --- data types --------------------------------------------------------------------------


def test_truth_state_vector_round_trip_and_immutability(tumbling: Scenario) -> None:
    s = initial_truth_state(tumbling)
    y = s.to_vector()
    assert y.shape == (TRUTH_STATE_SIZE,)
    s2 = TruthState.from_vector(s.t, y)
    np.testing.assert_array_equal(s2.to_vector(), y)
    with pytest.raises(ValueError):
        s.r_target_eci[0] = 0.0  # read-only
    with pytest.raises(ValueError, match="shape"):
        TruthState.from_vector(0.0, y[:-1])


def test_plant_parameters_are_validated(params: PlantParameters) -> None:
    with pytest.raises(ValueError, match="mass_kg"):
        dataclasses.replace(params, mass_kg=0.0)
    with pytest.raises(ValueError, match="inertia_target_kgm2"):
        dataclasses.replace(params, inertia_target_kgm2=(1.0, -1.0, 1.0))
    with pytest.raises(ValueError, match="max_thrust_N"):
        dataclasses.replace(params, max_thrust_N=-0.1)


def test_step_rejects_bad_arguments(tumbling: Scenario, params: PlantParameters) -> None:
    plant = TruthPlant(params, initial_truth_state(tumbling))
    with pytest.raises(ValueError, match="dt"):
        plant.step(ZERO3, ZERO3, 0.0)
    with pytest.raises(ValueError, match="shape"):
        plant.step(np.zeros(2), ZERO3, 1.0)
    with pytest.raises(ValueError, match="non-finite"):
        plant.step(np.array([np.nan, 0, 0]), ZERO3, 1.0)


# --- scenario helpers --------------------------------------------------------------------


def test_initial_state_reproduces_scenario_relative_state(tumbling: Scenario) -> None:
    p = plant_parameters_from_scenario(tumbling)
    s = initial_truth_state(tumbling)
    rho, rho_dot = relative_state(s, p)
    # 1e-12 (spec): the conversion is exact up to rounding.
    np.testing.assert_allclose(rho, tumbling.servicer.position_lvlh_m, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(rho_dot, tumbling.servicer.velocity_lvlh_mps, rtol=0, atol=1e-12)
    assert s.t == 0.0
    np.testing.assert_allclose(lvlh_basis(s.r_target_eci, s.v_target_eci), np.eye(3), atol=1e-16)
    assert _norm(s.r_target_eci) == tumbling.orbit.semi_major_axis_m
    # quaternions unchanged (ECI = LVLH at t = 0), rates inertial = scenario's (inertial frame)
    assert tumbling.target.body is not None
    np.testing.assert_allclose(s.x_att_target[3:], tumbling.target.body.quaternion, rtol=1e-15)
    np.testing.assert_allclose(s.x_att_target[:3], tumbling.target.body.rate_body_radps, rtol=0)


def test_initial_state_with_moving_servicer_round_trips(tumbling: Scenario) -> None:
    moved = dataclasses.replace(
        tumbling, servicer=dataclasses.replace(
            tumbling.servicer, position_lvlh_m=(3.0, -7.0, 2.0),
            velocity_lvlh_mps=(0.01, -0.02, 0.005),
        )
    )
    rho, rho_dot = relative_state(initial_truth_state(moved), plant_parameters_from_scenario(moved))
    # atol: r_S is stored in ECI, rounded to ulp(7e6 m) = 9.3e-10 m; rho_dot to ulp(7.5 km/s).
    np.testing.assert_allclose(rho, [3.0, -7.0, 2.0], rtol=0, atol=2e-9)
    np.testing.assert_allclose(rho_dot, [0.01, -0.02, 0.005], rtol=0, atol=1e-11)


def test_lvlh_attitude_frame_rates_become_inertial() -> None:
    """Michael et al.'s scenario gives rates w.r.t. LVLH.  The truth's docking-point velocity
    at t = 0 must then equal the paper model's R (w_rel x d) (frames, attitude_frame="lvlh")."""
    sc = load_scenario(SCENARIOS / "michael2013_tumbling.toml")
    p = plant_parameters_from_scenario(sc)
    s = initial_truth_state(sc)
    n = sc.orbit.mean_motion_radps
    assert sc.servicer.body is not None and sc.target.body is not None
    q_t = np.asarray(sc.target.body.quaternion)
    w_rel = np.asarray(sc.target.body.rate_body_radps)
    # inertial rate = w_rel + R^T [0, 0, n] (spec)
    np.testing.assert_allclose(
        s.x_att_target[:3], w_rel + rotation_matrix(q_t).T @ [0, 0, n], rtol=1e-14
    )
    _, e_v = docking_errors(s, p)
    d_s, d_t = sc.servicer.body.docking_point_body_m, sc.target.body.docking_point_body_m
    expected = (
        np.asarray(sc.servicer.velocity_lvlh_mps)
        + point_velocity_lvlh(sc.servicer.body.quaternion, sc.servicer.body.rate_body_radps,
                              d_s, 0.0, n, "lvlh")
        - point_velocity_lvlh(q_t, w_rel, d_t, 0.0, n, "lvlh")
    )
    # atol: rounding (rates ~0.03 rad/s times 1 m lever arms).
    np.testing.assert_allclose(e_v, expected, rtol=0, atol=1e-14)


def test_docking_errors_agree_with_frames_module(
    tumbling: Scenario, params: PlantParameters
) -> None:
    """After a maneuvering step the truth's docking-point errors equal models.frames' formulas
    for attitude_frame="inertial" evaluated with the true attitudes at the true time."""
    plant = TruthPlant(params, initial_truth_state(tumbling))
    for _ in range(3):
        plant.step(np.array([0.03, 0.05, -0.02]), np.array([0.2, -0.5, 0.1]), 20.0)
    s = plant.state
    n = tumbling.orbit.mean_motion_radps
    rho, rho_dot = relative_state(s, params)
    e_p, e_v = docking_errors(s, params)
    w_s, q_s = s.x_att_servicer[:3], s.x_att_servicer[3:]
    w_t, q_t = s.x_att_target[:3], s.x_att_target[3:]
    d_s, d_t = params.docking_point_servicer_body_m, params.docking_point_target_body_m
    exp_p = (rho + point_lvlh(q_s, d_s, s.t, n, "inertial")
             - point_lvlh(q_t, d_t, s.t, n, "inertial"))
    exp_v = (rho_dot + point_velocity_lvlh(q_s, w_s, d_s, s.t, n, "inertial")
             - point_velocity_lvlh(q_t, w_t, d_t, s.t, n, "inertial"))
    # atol: the truth's LVLH comes from the integrated orbit, frames' from Rz(n t): they differ
    # by the integration's phase error (~1e-13 rad after 60 s) times ~1 m lever arms.
    np.testing.assert_allclose(e_p, exp_p, rtol=0, atol=1e-10)
    np.testing.assert_allclose(e_v, exp_v, rtol=0, atol=1e-12)
    assert _norm(w_s) > 1e-3  # the servicer really rotated (the test is not trivial)


# --- translation: comparison with HCW ----------------------------------------------------


def test_free_motion_matches_hcw_to_second_order(
    tumbling: Scenario, params: PlantParameters
) -> None:
    """Truth vs. the Clohessy-Wiltshire solution from rho0 = [0, -10, 0] m at rest, 420 s.

    Expanding the exact relative gravity to second order in rho/a gives the neglected
    acceleration ``delta = (3 n^2 / a) [-x^2 + (y^2 + z^2)/2, x y, x z]``, whose norm is
    ``(3 n^2/a) sqrt(x^4 + (y^2+z^2)^2/4) <= 3 n^2 |rho|^2 / a =: eps``.  The error
    e = truth - HCW obeys the HCW equations forced by delta, so
    ``|e_pos(T)| <= eps * int_0^T ||Phi_rv(tau)||_2 d tau``.  Here x = z = 0, so delta is the
    constant radial ``1.5 n^2 y0^2 / a`` (to O(|rho|/a) ~ 1e-6), and e(T) is its ZOH
    response ``Bd(T) [delta_x, 0, 0]``.
    """
    n, a = tumbling.orbit.mean_motion_radps, tumbling.orbit.semi_major_axis_m
    rho0 = np.array([0.0, -10.0, 0.0])
    plant = TruthPlant(params, initial_truth_state(tumbling))
    T, steps = 420.0, 21
    for _ in range(steps):
        result = plant.step(ZERO3, ZERO3, T / steps)
    x_hcw = cw_state_transition(n, T) @ np.concatenate([rho0, ZERO3])
    err = result.relative - x_hcw
    eps = 3.0 * n**2 * float(rho0 @ rho0) / a
    gain = quad(lambda tau: np.linalg.norm(cw_state_transition(n, tau)[:3, 3:], 2), 0.0, T)[0]
    bound = eps * gain  # = 4.35e-6 m
    err_pos = float(_norm(err[:3]))
    # Upper: the derived bound (the O(|rho|^3/a^2) terms are 1e-6 of it; integration noise
    # ~1e-9 m is 2e-4 of it).  Lower: a linearized plant would give ~1e-9 m, not ~bound/2.
    assert err_pos <= bound
    assert err_pos >= 0.25 * bound
    # Sharper: the predicted second-order error itself.  Tolerance 1e-2 relative covers the
    # ~1e-6 higher-order terms and the ~1e-9 m (of 2.2e-6 m) rounding of the ECI positions
    # (measured agreement: ~1e-4).
    _, Bd = hcw_discrete(n, 1.0, T)
    predicted = Bd @ np.array([1.5 * n**2 * rho0[1] ** 2 / a, 0.0, 0.0])
    np.testing.assert_allclose(err[:3], predicted[:3], rtol=0, atol=1e-2 * _norm(predicted[:3]))
    np.testing.assert_allclose(err[3:], predicted[3:], rtol=0, atol=1e-2 * _norm(predicted[3:]))


# --- conservation laws -------------------------------------------------------------------


def _energy(r: FloatArray, v: FloatArray, mu: float, j2: bool) -> float:
    return float(0.5 * v @ v + gravity_potential_eci(r, mu, j2=j2))


@pytest.fixture(scope="module")
def one_orbit(tumbling: Scenario, params: PlantParameters) -> tuple[TruthState, TruthState]:
    s0 = initial_truth_state(tumbling)
    rho0, rho_dot0 = np.array([5.0, -10.0, 3.0]), np.array([0.01, 0.0, -0.02])
    s0 = _with_relative(s0, params, rho0, rho_dot0)
    plant = TruthPlant(params, s0)
    period = 2.0 * np.pi / tumbling.orbit.mean_motion_radps
    for _ in range(4):
        plant.step(ZERO3, ZERO3, period / 4)
    return s0, plant.state


def test_orbital_energy_and_momentum_conserved_over_one_orbit(
    one_orbit: tuple[TruthState, TruthState], params: PlantParameters
) -> None:
    s0, s1 = one_orbit
    mu = params.mu_m3ps2
    for r0, v0, r1, v1 in (
        (s0.r_target_eci, s0.v_target_eci, s1.r_target_eci, s1.v_target_eci),
        (s0.r_servicer_eci, s0.v_servicer_eci, s1.r_servicer_eci, s1.v_servicer_eci),
    ):
        e0, e1 = _energy(r0, v0, mu, False), _energy(r1, v1, mu, False)
        h0, h1 = np.cross(r0, v0), np.cross(r1, v1)
        # rtol 1e-12: DOP853 at rtol 1e-10 over one orbit; measured 1.3e-15 to 1.9e-15.
        assert abs(e1 - e0) <= 1e-12 * abs(e0)
        np.testing.assert_allclose(h1, h0, rtol=0, atol=1e-12 * _norm(h0))
    assert s1.t == pytest.approx(2.0 * np.pi / np.sqrt(mu / 7071000.0**3), rel=1e-15)


def test_target_rotational_invariants_conserved(
    one_orbit: tuple[TruthState, TruthState], params: PlantParameters
) -> None:
    s0, s1 = one_orbit
    J = params.inertia_target_kgm2
    T0, T1 = kinetic_energy(s0.x_att_target[:3], J), kinetic_energy(s1.x_att_target[:3], J)
    H0 = angular_momentum_reference(s0.x_att_target, J)
    H1 = angular_momentum_reference(s1.x_att_target, J)
    # ~200 rad of tumbling integrated at rtol 1e-10: measured 2e-11 (energy) and 2.3e-10
    # (momentum direction drift); 1e-9 / 2e-9 leave a margin of 10x / 8x.
    assert float(T1) == pytest.approx(float(T0), rel=1e-9)
    np.testing.assert_allclose(H1, H0, rtol=0, atol=2e-9 * _norm(H0))
    assert _norm(s1.x_att_target[:3] - s0.x_att_target[:3]) > 1e-3  # it tumbles
    assert _norm(s1.x_att_target[3:]) == pytest.approx(1.0, abs=1e-15)  # renormalized


def test_j2_conserves_energy_with_j2_potential_and_polar_momentum(params: PlantParameters) -> None:
    """Inclined (51.6 deg) orbit with J2: the energy |v|^2/2 + U_J2 and h_z are integrals;
    the node regresses, so h_x, h_y change (and the two-body energy is not conserved)."""
    p = dataclasses.replace(params, j2=True)
    a, mu, inc = 6778137.0, p.mu_m3ps2, np.deg2rad(51.6)
    r_t, v_c = circular_orbit_state(a, mu)
    v_t = _norm(v_c) * np.array([0.0, np.cos(inc), np.sin(inc)])
    s0 = TruthState(0.0, r_t, v_t, _x_att(np.array([0, 0, 0, 1.0]), np.array([0.01, 0.02, 0.0])),
                    r_t, v_t, _x_att(np.array([0, 0, 0, 1.0])))
    s0 = _with_relative(s0, p, np.array([20.0, -50.0, 10.0]), np.array([0.0, 0.05, 0.01]))
    plant = TruthPlant(p, s0)
    period = 2.0 * np.pi * np.sqrt(a**3 / mu)
    for _ in range(4):
        plant.step(ZERO3, ZERO3, period / 4)
    s1 = plant.state
    for r0, v0, r1, v1 in (
        (s0.r_target_eci, s0.v_target_eci, s1.r_target_eci, s1.v_target_eci),
        (s0.r_servicer_eci, s0.v_servicer_eci, s1.r_servicer_eci, s1.v_servicer_eci),
    ):
        e0, e1 = _energy(r0, v0, mu, True), _energy(r1, v1, mu, True)
        h0, h1 = np.cross(r0, v0), np.cross(r1, v1)
        # rtol 1e-12: as in the two-body case (measured 6e-16 energy, 5e-16 h_z).
        assert abs(e1 - e0) <= 1e-12 * abs(e0)
        assert abs(h1[2] - h0[2]) <= 1e-12 * _norm(h0)
        # Nodal regression -1.5 n J2 (R/a)^2 cos i ~ -5e-3 rad/orbit turns h by ~4e-3 |h|.
        assert _norm(h1[:2] - h0[:2]) > 1e-3 * _norm(h0)
        # J2 really acts on the energy bookkeeping: its potential is ~1e-3 of |E| here.
        assert abs(_energy(r0, v0, mu, True) - _energy(r0, v0, mu, False)) > 1e-4 * abs(e0)


# --- actuators ---------------------------------------------------------------------------


def test_thrust_box_clips_body_components(tumbling: Scenario, params: PlantParameters) -> None:
    rot = Rotation.from_rotvec(np.deg2rad(30.0) * np.array([1.0, 1.0, 1.0]) / np.sqrt(3.0))
    s = dataclasses.replace(initial_truth_state(tumbling), x_att_servicer=_x_att(rot.as_quat()))
    f_lvlh = np.array([0.3, -0.2, 0.05])
    R_b2l = rot.as_matrix()  # t = 0: LVLH = ECI
    f_body = R_b2l.T @ f_lvlh
    assert np.max(np.abs(f_body)) > params.max_thrust_N  # the command does exceed the box
    res = TruthPlant(params, s).step(f_lvlh, ZERO3, 1.0)
    # rtol: the same product and clip up to rounding.
    np.testing.assert_allclose(res.force_body_applied, np.clip(f_body, -0.1, 0.1), rtol=1e-14)
    assert res.clipped
    small = np.array([0.01, -0.02, 0.03])
    res = TruthPlant(params, s).step(small, ZERO3, 1.0)
    np.testing.assert_allclose(R_b2l @ res.force_body_applied, small, rtol=1e-14)
    assert not res.clipped


def test_body_x_thrust_of_yawed_servicer_acts_along_lvlh_y(
    tumbling: Scenario, params: PlantParameters
) -> None:
    """Servicer yawed +90 deg about z: R = [[0,-1,0],[1,0,0],[0,0,1]] maps body x to LVLH +y
    (by hand).  An LVLH +y command becomes body +x, and dv = F dt / M along LVLH +y."""
    q = np.array([0.0, 0.0, np.sin(np.pi / 4), np.cos(np.pi / 4)])
    np.testing.assert_allclose(rotation_matrix(q), [[0, -1, 0], [1, 0, 0], [0, 0, 1]], atol=1e-15)
    s = dataclasses.replace(initial_truth_state(tumbling), x_att_servicer=_x_att(q))
    F, dt, M = 0.05, 1.0, params.mass_kg
    res = TruthPlant(params, s).step(np.array([0.0, F, 0.0]), ZERO3, dt)
    np.testing.assert_allclose(res.force_body_applied, [F, 0.0, 0.0], atol=1e-16)
    dv = res.relative[3:] - relative_state(s, params)[1]
    # y: F dt / M = 5e-4 m/s; its relative error is second order (n dt)^2 ~ 1e-6.
    assert dv[1] == pytest.approx(F * dt / M, rel=1e-5)
    # x, z: Coriolis (2 n dv dt/2) and the LVLH turning under the inertially fixed body
    # (n dv dt/2) stay below 3 n |dv| dt = 1.6e-6 m/s.
    n = tumbling.orbit.mean_motion_radps
    assert abs(dv[0]) <= 3 * n * F * dt / M * dt and abs(dv[2]) <= 1e-15


def test_body_force_is_held_in_the_turning_body(
    params: PlantParameters, tumbling: Scenario
) -> None:
    """A servicer spinning at w about z (spherical inertia: w constant) with a body-x force F:
    its ECI direction is [cos wt, sin wt, 0], so dv_eci = F/(M w) [sin wT, 1 - cos wT, 0]."""
    p = dataclasses.replace(params, inertia_servicer_kgm2=(500.0, 500.0, 500.0))
    w, T, F, M = 0.1, 10.0, 0.1, p.mass_kg
    s0 = initial_truth_state(tumbling)
    s0 = dataclasses.replace(s0, r_servicer_eci=s0.r_target_eci, v_servicer_eci=s0.v_target_eci,
                             x_att_servicer=_x_att(np.array([0, 0, 0, 1.0]), np.array([0, 0, w])))
    thrust = TruthPlant(p, s0).step(np.array([F, 0.0, 0.0]), ZERO3, T).state
    coast = TruthPlant(p, s0).step(ZERO3, ZERO3, T).state
    dv = (thrust.v_servicer_eci - thrust.v_target_eci) - (coast.v_servicer_eci - coast.v_target_eci)
    expected = F / (M * w) * np.array([np.sin(w * T), 1.0 - np.cos(w * T), 0.0])
    n = tumbling.orbit.mean_motion_radps
    # atol: gravity gradient 3 n^2 on the thrust displacement (<= F T^2 / 2M) over T.
    np.testing.assert_allclose(dv, expected, rtol=0, atol=3 * n**2 * (F * T**2 / (2 * M)) * T)
    # A force held in LVLH or ECI would give ~F T / M along x: off by >100x the tolerance.
    assert _norm(expected - [F * T / M, 0, 0]) > 100 * 3 * n**2 * F * T**3 / (2 * M)


def test_torque_response_matches_euler_equations(
    tumbling: Scenario, params: PlantParameters
) -> None:
    q0 = Rotation.from_rotvec([0.2, -0.4, 0.3]).as_quat()
    x0 = _x_att(q0, np.array([0.01, -0.02, 0.005]))
    s = dataclasses.replace(initial_truth_state(tumbling), x_att_servicer=x0)
    cmd = np.array([0.5, -2.0, 0.3])
    res = TruthPlant(params, s).step(ZERO3, cmd, 20.0)
    applied = np.array([0.5, -1.0, 0.3])  # clipped to +-max_torque_Nm = 1 N m
    np.testing.assert_array_equal(res.torque_body_applied, applied)
    assert res.clipped
    ref = propagate_attitude(x0, params.inertia_servicer_kgm2, [0.0, 20.0], applied[None, :])
    # atol: plant rtol 1e-10 on rates ~0.02 rad/s and unit quaternions; measured 1.9e-12.
    np.testing.assert_allclose(res.state.x_att_servicer, ref[-1], rtol=0, atol=1e-9)
    assert _norm(res.state.x_att_servicer[:3] - x0[:3]) > 1e-3  # torque did act
    # the target is untouched by the servicer's torque
    ref_t = propagate_attitude(s.x_att_target, params.inertia_target_kgm2, [0.0, 20.0])
    np.testing.assert_allclose(res.state.x_att_target, ref_t[-1], rtol=0, atol=1e-9)


def test_quaternion_kinematics_convention(tumbling: Scenario, params: PlantParameters) -> None:
    """Independent of models.attitude: a spherical body at constant rate w (body axes) has
    R(t) = R0 Rot(w t), since R_dot = R [w x] for body rates and q body -> ECI (scipy)."""
    p = dataclasses.replace(params, inertia_target_kgm2=(800.0, 800.0, 800.0))
    w = np.array([0.02, -0.03, 0.05])
    rot0 = Rotation.from_rotvec([0.1, 0.7, -0.2])
    s = dataclasses.replace(initial_truth_state(tumbling), x_att_target=_x_att(rot0.as_quat(), w))
    T = 30.0
    res = TruthPlant(p, s).step(ZERO3, ZERO3, T)
    expected = (rot0 * Rotation.from_rotvec(w * T)).as_matrix()
    # atol: integration at rtol 1e-10 of a 1.8 rad rotation.
    np.testing.assert_allclose(rotation_matrix(res.state.x_att_target[3:]), expected, atol=1e-9)
    np.testing.assert_allclose(res.state.x_att_target[:3], w, rtol=1e-12)


# --- keep-out monitoring -----------------------------------------------------------------


def test_min_separation_catches_a_pass_inside_the_keep_out(
    tumbling: Scenario, params: PlantParameters
) -> None:
    """Fly-by at 1 m/s with a ~1 m miss distance: both end points are ~5 m away (outside the
    2 m keep-out) but the path crosses the sphere at t ~ 5 s."""
    n = tumbling.orbit.mean_motion_radps
    x0 = np.array([1.0, -5.0, 0.0, 0.0, 1.0, 0.0])
    s = _with_relative(initial_truth_state(tumbling), params, x0[:3], x0[3:])
    res = TruthPlant(params, s).step(ZERO3, ZERO3, 10.0)
    start, end = _norm(x0[:3]), _norm(res.relative[:3])
    assert min(start, end) > params.keepout_radius_m + 2.5
    assert res.min_separation_m < params.keepout_radius_m
    hcw = minimize_scalar(lambda t: _norm((cw_state_transition(n, t) @ x0)[:3]),
                          bounds=(0.0, 10.0), method="bounded", options={"xatol": 1e-10})
    # atol: HCW vs truth over 10 s differ by ~3 n^2 |rho|^2 / a * t^2 / 2 ~ 1e-9 m
    # (measured 3e-11 m); a minimum taken only at the end points would be off by 3 m.
    assert res.min_separation_m == pytest.approx(float(hcw.fun), abs=1e-7)


# --- dof-3: attitude held in LVLH --------------------------------------------------------


def test_dof3_attitude_held_in_lvlh_and_thrust_box_on_lvlh_axes() -> None:
    sc = load_scenario(SCENARIOS / "bevilacqua2008_case1.toml")
    p = plant_parameters_from_scenario(sc)
    assert p.attitude_held_in_lvlh
    s0 = initial_truth_state(sc)
    rho0, rho_dot0 = relative_state(s0, p)
    # atol: ECI rounding of r_S (ulp(7.4e6 m) = 9.3e-10 m) and of v_S.
    np.testing.assert_allclose(rho0, sc.servicer.position_lvlh_m, rtol=0, atol=2e-9)
    np.testing.assert_allclose(rho_dot0, sc.servicer.velocity_lvlh_mps, rtol=0, atol=1e-11)
    plant = TruthPlant(p, s0)
    cmd = np.array([0.02, -0.001, 0.0])  # x exceeds the 0.0138 N bound
    dt = 10.0
    res = plant.step(cmd, ZERO3, dt)
    np.testing.assert_array_equal(res.force_body_applied, [0.0138, -0.001, 0.0])
    assert res.clipped
    s1 = res.state
    C1 = lvlh_basis(s1.r_target_eci, s1.v_target_eci)
    # attitude held ideally: body -> LVLH is the identity after the step (to rounding)
    np.testing.assert_allclose(C1 @ rotation_matrix(s1.x_att_servicer[3:]), np.eye(3), atol=1e-14)
    # Force held in LVLH: HCW's exact ZOH is right up to the second-order terms,
    # |e| <= 3 n^2 |rho|^2 / a * dt^2 / 2 (derivation in the HCW test) = 1.1e-7 m here.
    n, a = sc.orbit.mean_motion_radps, sc.orbit.semi_major_axis_m
    Ad, Bd = hcw_discrete(n, p.mass_kg, dt)
    pred = Ad @ np.concatenate([rho0, rho_dot0]) + Bd @ res.force_body_applied
    bound = 3 * n**2 * float(rho0 @ rho0) / a * dt**2 / 2
    assert _norm(res.relative[:3] - pred[:3]) <= 1.1 * bound
    assert _norm(res.relative[3:] - pred[3:]) <= 1.1 * 2 * bound / dt
    with pytest.raises(ValueError, match="torque"):
        plant.step(ZERO3, np.array([0.0, 0.0, 1e-3]), dt)


def test_step_result_is_consistent_with_state(tumbling: Scenario, params: PlantParameters) -> None:
    plant = TruthPlant(params, initial_truth_state(tumbling))
    res: StepResult = plant.step(np.array([0.01, 0.0, 0.0]), ZERO3, 2.0)
    assert plant.state is res.state and res.state.t == 2.0
    rho, rho_dot = relative_state(res.state, params)
    # atol: relative stored before the ECI rounding of r_S (ulp(7e6 m) ~ 1e-9 m).
    np.testing.assert_allclose(res.relative, np.concatenate([rho, rho_dot]), rtol=0, atol=2e-9)
    assert 9.0 < res.min_separation_m <= 10.0 + 1e-12
