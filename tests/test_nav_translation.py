"""The relative-translation Kalman filter (mpc_docking.nav.translation): its process noise
against quadrature, the filter against filterpy's KalmanFilter on the same measurements (to
round-off), its consistency over a seeded Monte Carlo, the measurement covariance against
sampling."""

from __future__ import annotations

from typing import Any

import numpy as np
from filterpy.kalman import KalmanFilter
from nav_cases import default_case
from scipy.integrate import quad_vec
from scipy.spatial.transform import Rotation
from scipy.stats import chi2

from mpc_docking.models.hcw import cw_state_transition, hcw_discrete
from mpc_docking.nav.translation import (
    H_POSITION,
    RelativeTranslationFilter,
    hcw_process_noise,
    relative_position_measurement,
)

CASE = default_case()
N_MEAN = CASE.mean_motion_radps


def test_process_noise_is_the_integral() -> None:
    """Van Loan's Qd against the defining integral of the closed-form CW transition
    (quad_vec at 1e-13): the same to 1e-11 relative."""
    q = 3e-9
    G = np.zeros((6, 3))
    G[3:] = np.eye(3)
    for dt in (0.5, 2.0, 60.0, 900.0):
        ref, _ = quad_vec(lambda s: cw_state_transition(N_MEAN, s) @ G @ G.T
                          @ cw_state_transition(N_MEAN, s).T * q, 0.0, dt, epsabs=0,
                          epsrel=1e-13)
        Q = hcw_process_noise(N_MEAN, dt, q)
        np.testing.assert_allclose(Q, ref, rtol=1e-11, atol=1e-11 * np.abs(ref).max())
        assert np.all(np.linalg.eigvalsh(Q) > -1e-18 * np.abs(Q).max())


def _simulate(rng: np.random.Generator, steps: int, dt: float, q: float, sigma: float,
              force: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A truth that is the filter's model (HCW, white acceleration of PSD q, a known
    force) and its position measurements (isotropic sigma)."""
    Ad, Bd = hcw_discrete(N_MEAN, CASE.mass_kg, dt)
    L = np.linalg.cholesky(hcw_process_noise(N_MEAN, dt, q) + 1e-30 * np.eye(6))
    x = np.concatenate([CASE.rho0_lvlh_m, [0.01, -0.02, 0.005]])
    xs, zs = [], []
    for k in range(steps):
        if k:
            x = Ad @ x + Bd @ force[k - 1] + L @ rng.standard_normal(6)
        xs.append(x)
        zs.append(x[:3] + sigma * rng.standard_normal(3))
    return np.array(xs), np.array(zs)


def test_filter_is_filterpys_kalman_filter_to_round_off() -> None:
    rng = np.random.default_rng(2)
    dt, q, sigma, steps = 2.0, 1e-9, 0.005, 200
    force = 0.05 * rng.standard_normal((steps, 3))
    _, zs = _simulate(rng, steps, dt, q, sigma, force)
    P0 = np.diag([sigma**2] * 3 + [0.05**2] * 3)
    x0 = np.concatenate([zs[0], np.zeros(3)])
    ours = RelativeTranslationFilter(N_MEAN, CASE.mass_kg, q)
    ours.initialize(0.0, x0, P0)
    ref = KalmanFilter(dim_x=6, dim_z=3, dim_u=3)
    Ad, Bd = hcw_discrete(N_MEAN, CASE.mass_kg, dt)
    ref.F, ref.B, ref.H = Ad, Bd, H_POSITION
    ref.Q, ref.R = hcw_process_noise(N_MEAN, dt, q), sigma**2 * np.eye(3)
    ref.x, ref.P = x0.copy(), P0.copy()
    worst_x, worst_P = 0.0, 0.0
    for k in range(1, steps):
        # a rotated, non-diagonal R on odd steps
        R = sigma**2 * np.eye(3) if k % 2 else np.diag([1.0, 4.0, 0.25]) * sigma**2
        ours.predict(k * dt, force[k - 1])
        ref.predict(u=force[k - 1])
        nis = ours.update(zs[k], R)
        ref.update(zs[k], R=R)
        worst_x = max(worst_x, float(np.abs(ours.x - ref.x).max()))
        worst_P = max(worst_P, float(np.abs(ours.P - ref.P).max() / np.abs(ref.P).max()))
        S = ref.S
        assert abs(nis - ref.y @ np.linalg.solve(S, ref.y)) <= 1e-9 * max(nis, 1.0)
    # round-off of 200 steps of 6x6 products on metre-scale states
    assert worst_x < 1e-12 and worst_P < 1e-10, (worst_x, worst_P)


def test_monte_carlo_consistency() -> None:
    """60 runs of 300 s (150 steps of 2 s) on a truth that is the model: at each of five
    epochs (after 20, 50, 80, 110, 140 steps, further apart than the filter's memory) the
    run-averaged NEES (6 dof) and NIS (3 dof) lie inside the two-sided chi-square interval
    of confidence 1 - 0.01/10 (Bonferroni over the ten checks: 99 % overall); over all
    steps, the run-averaged NIS falls inside its 95 % interval at least 90 % of the time."""
    runs, steps, dt, q, sigma = 60, 150, 2.0, 1e-9, 0.005
    epochs = [20, 50, 80, 110, 140]
    rng = np.random.default_rng(7)
    nees = np.zeros((runs, steps))
    nis = np.zeros((runs, steps))
    for r in range(runs):
        force = 0.02 * rng.standard_normal((steps, 3))
        xs, zs = _simulate(rng, steps, dt, q, sigma, force)
        kf = RelativeTranslationFilter(N_MEAN, CASE.mass_kg, q)
        # the prior: the first measurement, and the velocity's true spread of 0.05 m/s
        x0 = xs[0] + np.concatenate([sigma * rng.standard_normal(3),
                                     0.05 * rng.standard_normal(3)])
        kf.initialize(0.0, x0, np.diag([sigma**2] * 3 + [0.05**2] * 3))
        for k in range(1, steps):
            kf.predict(k * dt, force[k - 1])
            nis[r, k] = kf.update(zs[k], sigma**2 * np.eye(3))
            e = xs[k] - kf.x
            nees[r, k] = e @ np.linalg.solve(kf.P, e)
    alpha = 0.01 / (2 * len(epochs))
    for dof, values in ((6, nees), (3, nis)):
        lo, hi = chi2.ppf([alpha / 2, 1 - alpha / 2], dof * runs) / runs
        for k in epochs:
            assert lo <= values[:, k].mean() <= hi, (dof, k, values[:, k].mean(), lo, hi)
    lo, hi = chi2.ppf([0.025, 0.975], 3 * runs) / runs
    inside = np.mean((nis[:, 1:].mean(0) >= lo) & (nis[:, 1:].mean(0) <= hi))
    assert inside >= 0.9, inside


def test_measurement_covariance_against_sampling() -> None:
    """z = -C R_S r_P with the star tracker's and the pose sensor's errors: the first-order
    R against 20000 draws (whitened sample covariance within 4.5 standard errors of I,
    sqrt(2/n) on the diagonal, sqrt(1/n) off it)."""
    rng = np.random.default_rng(3)
    q_s = Rotation.from_rotvec([0.3, -0.2, 0.5])
    C = Rotation.from_rotvec([0.0, 0.0, 0.4]).as_matrix()
    rho = np.array([1.0, -10.0, 2.0])
    r_p = q_s.inv().apply(C.T @ -rho)
    sp, ss, n = 0.005, 2e-3, 20000
    zs = np.array([relative_position_measurement(
        r_p + sp * rng.standard_normal(3),
        (q_s * Rotation.from_rotvec(ss * rng.standard_normal(3))).as_quat(), C,
        position_sigma_m=sp, attitude_sigma_rad=ss)[0] for _ in range(n)])
    _, R = relative_position_measurement(r_p, q_s.as_quat(), C, position_sigma_m=sp,
                                         attitude_sigma_rad=ss)
    L = np.linalg.cholesky(R)
    e = np.linalg.solve(L, (zs - rho).T)
    W = e @ e.T / n
    np.testing.assert_allclose(np.diag(W), 1.0, atol=4.5 * np.sqrt(2.0 / n))
    off = W[~np.eye(3, dtype=bool)]
    assert np.all(np.abs(off) < 4.5 / np.sqrt(n)), W
    assert np.all(np.abs(e.mean(axis=1)) < 4.5 / np.sqrt(n))


def _spinning_servicer() -> tuple[Any, Any, np.ndarray, np.ndarray]:
    """The default scenario's truth plant, its servicer spinning at 5 deg/s about body z
    with a 10 N thrust box and no gravity gradient: ``(scenario, plant, w_body, R)``,
    ``R`` the servicer's body -> LVLH rotation at the start."""
    from mpc_docking.api import scenario_with
    from mpc_docking.models.attitude import rotation_matrix
    from mpc_docking.sim.plant import (
        TruthPlant,
        initial_truth_state,
        plant_parameters_from_scenario,
    )

    w = np.array([0.0, 0.0, np.radians(5.0)])
    sc = scenario_with("scenarios/tumbling_target.toml", dispersions=None,
                       orbit={"gravity_gradient": False},
                       servicer={"max_thrust_N": 10.0, "rate_body_radps": list(w)})
    plant = TruthPlant(plant_parameters_from_scenario(sc), initial_truth_state(sc))
    truth = plant.truth
    R = np.asarray(truth.lvlh_from_eci) @ rotation_matrix(np.asarray(truth.x_att_servicer)[3:])
    return sc, plant, w, R


def test_body_held_force_predicted_as_the_plant_flies_it() -> None:
    """A 5 N body force held over 2 s while the servicer spins at 5 deg/s about a principal
    axis (no torque, so its body rate is constant): the filter's prediction with the turn
    rate relative to LVLH (``C R w - omega_lvlh``) meets the truth plant, the LVLH-held
    prediction misses by ``|W x f| T^2 / (2 M)`` of velocity (8.7e-3 m/s here; measured 8.6e-3).

    Bound: the rule's and the constant-rate turn's errors -- the turn rate seen in LVLH
    rotates at the orbit's n (1.1e-3 rad/s), a turn-angle error of n |W| T^2 / 2 on the
    impulse |f| T / M (4e-7 m/s) -- plus the plant's integration and HCW terms (1e-9);
    measured 4.6e-11 m/s, 9.6e-11 m."""
    sc, plant, w, R = _spinning_servicer()
    truth = plant.truth
    f_body = np.array([5.0, 0.0, 0.0])
    step = plant.step(R @ f_body, np.zeros(3), 2.0)
    assert not step.clipped
    M, T = sc.servicer.mass_kg, 2.0
    n = sc.orbit.mean_motion_radps
    errors = {}
    for label, turn in (("body", R @ w - np.asarray(truth.omega_lvlh)), ("lvlh", None)):
        kf = RelativeTranslationFilter(n, M, 0.0)
        kf.initialize(0.0, truth.relative, np.eye(6))
        kf.predict(T, R @ f_body, turn_rate_lvlh_radps=turn)
        errors[label] = np.abs(kf.x - step.truth.relative)
    W = float(np.linalg.norm(w))
    bound = n * W * T**2 / 2.0 * 5.0 * T / M + 1e-9
    assert np.max(errors["body"][3:]) <= bound
    assert np.max(errors["body"][:3]) <= bound * T
    assert np.max(errors["lvlh"][3:]) >= 0.5 * W * 5.0 * T**2 / (2.0 * M)


def test_a_torque_that_speeds_up_the_turn_is_predicted() -> None:
    """The body-held force while a torque spins the servicer up (1 N m on 1000 kg m^2 about
    z from 5 deg/s): the filter's step with the turn's angular acceleration
    ``J^-1 (tau - w x J w)`` meets the truth plant; at the constant starting rate it misses
    by about ``|Wdot| |f| T^3 / (6 M)`` of velocity (the turn's angle error ``Wdot tau^2 / 2``
    on the force), 1.7e-4 m/s here.  Bound: the rotation vector's commutator terms
    ``|W| |Wdot| T^3 / 12`` on the impulse plus the constant-rate test's bound."""
    sc, plant, w, R = _spinning_servicer()
    truth = plant.truth
    f_body, m_body = np.array([5.0, 0.0, 0.0]), np.array([0.0, 0.0, 1.0])
    J = np.asarray(sc.servicer.body.inertia_kgm2, dtype=float)  # type: ignore[union-attr]
    step = plant.step(R @ f_body, m_body, 2.0)
    M, T, n = sc.servicer.mass_kg, 2.0, sc.orbit.mean_motion_radps
    W = R @ w - np.asarray(truth.omega_lvlh)
    Wd = R @ ((m_body - np.cross(w, J * w)) / J)
    errors = {}
    for label, accel in (("accelerating", Wd), ("constant", None)):
        kf = RelativeTranslationFilter(n, M, 0.0)
        kf.initialize(0.0, truth.relative, np.eye(6))
        kf.predict(T, R @ f_body, turn_rate_lvlh_radps=W, turn_accel_lvlh_radps2=accel)
        errors[label] = np.abs(kf.x - step.truth.relative)
    wdot, f = float(np.linalg.norm(Wd)), 5.0
    bound = (float(np.linalg.norm(W)) * wdot * T**3 / 12 + n * float(np.linalg.norm(W)) * T**2
             / 2) * f * T / M + 1e-9
    assert np.max(errors["accelerating"][3:]) <= bound, (errors, bound)
    assert np.max(errors["constant"][3:]) >= 0.5 * wdot * f * T**3 / (6 * M)
    assert np.max(errors["constant"][3:]) >= 20 * np.max(errors["accelerating"][3:])
