"""The port prediction (mpc_docking.nav.prediction) against Monte Carlo samples of the
estimate's distribution, each propagated by the closed-form torque-free motion
(models.torque_free, independent of the MEKF's RK4 and Jacobian)."""

from __future__ import annotations

import numpy as np
import pytest
from nav_cases import cases, log_ratios

from mpc_docking.models.attitude import rotation_matrix
from mpc_docking.models.frames import lvlh_from_reference
from mpc_docking.models.target import integrate_target_motion
from mpc_docking.models.torque_free import torque_free_motion
from mpc_docking.nav.estimate import NavigationEstimate
from mpc_docking.nav.prediction import predict_port, predict_relative
from mpc_docking.nav.quaternions import qexp, qmul

CASES = cases()


def _estimate(name: str, t0: float, sigmas: np.ndarray) -> NavigationEstimate:
    """An estimate at ``t0`` at a case's initial motion with a correlated covariance of the
    given per-component sigmas."""
    c = CASES[name]
    rng = np.random.default_rng(1)
    A = rng.standard_normal((8, 8))
    M = A @ A.T + 8.0 * np.eye(8)
    corr = M / np.sqrt(np.outer(np.diag(M), np.diag(M)))
    P = corr * np.outer(sigmas, sigmas)
    n = c.mean_motion_radps
    return NavigationEstimate(
        t=t0, relative_lvlh=np.concatenate([c.rho0_lvlh_m, c.rho_dot0_lvlh_mps]),
        relative_cov_lvlh=np.diag([1e-4] * 3 + [1e-8] * 3),
        target_x_att=np.concatenate([c.rate_body_radps, c.quaternion]),
        target_log_inertia_ratios=log_ratios(c.inertia_kgm2), target_error_cov=P,
        inertia_scale_kgm2=c.inertia_kgm2[0], servicer_x_att=np.array([0, 0, 0, 0, 0, 0, 1.0]),
        lvlh_from_eci=lvlh_from_reference(t0, n, "inertial"), omega_lvlh=np.array([0, 0, n]))


@pytest.mark.parametrize("name", ["default", "triaxial", "fast"])
def test_port_covariance_against_monte_carlo(name: str) -> None:
    """4000 draws of the estimate's error state, each a target motion propagated in closed
    form (DOP853 where it declines), its port in LVLH: at 10, 20 and 30 s the sample mean
    and covariance against the prediction.  Further out the first order fails at these
    sigmas (measured at 90 and 150 s: the sample variance 1.3 and 1.9 times the predicted
    on the default target, 1.0 and 1.2 on the triaxial one, 5.4 and 2.7 on the fast
    tumble, with mean shifts up to 1.2 sigma): long horizons need the sampled
    distribution, not the linearized one.  Whitened by the predicted covariance, the
    sample covariance is within 5 standard errors of I in the plane the first-order
    covariance spans (sqrt(2/n) diagonal, sqrt(1/n) off) and the mean within 5/sqrt(n):
    the sampling error (5 sigma: no false failure among the
    27 entries at 1e-5 each) plus the linearization's, small at these sigmas (a converged
    estimate: 2 mrad, 0.1 mrad/s, 1 % ratios)."""
    c = CASES[name]
    t0 = 40.0
    est = _estimate(name, t0, np.array([2e-3] * 3 + [1e-4] * 3 + [0.01, 0.01]))
    times = t0 + np.array([10.0, 20.0, 30.0])
    pred = predict_port(est, c.docking_point_body_m, times)
    n = 4000
    rng = np.random.default_rng(2)
    L = np.linalg.cholesky(est.target_error_cov)
    d = np.asarray(c.docking_point_body_m)
    C = lvlh_from_reference(times, c.mean_motion_radps, "inertial")
    ports = np.empty((n, times.size, 3))
    grid = np.concatenate([[t0], times])
    for i in range(n):
        dx = L @ rng.standard_normal(8)
        w = est.target_x_att[:3] + dx[3:6]
        q = qmul(est.target_x_att[3:], qexp(dx[:3]))
        J = c.inertia_kgm2[0] * np.array([1.0, *np.exp(est.target_log_inertia_ratios + dx[6:])])
        motion = torque_free_motion(J, w, q, grid)
        _, qs = motion if motion is not None else integrate_target_motion(
            q, w, J, grid, rtol=1e-11, atol=1e-13)
        ports[i] = np.einsum("kij,kj->ki", C @ rotation_matrix(qs[1:]), np.broadcast_to(d, (3, 3)))
    for k in range(times.size):
        # first order the port moves on the sphere |p| = |d|: rank 2, whitened in its plane
        lam, V = np.linalg.eigh(pred.port_cov_lvlh_m2[k])
        assert lam[0] < 1e-12 * lam[2]
        dev = ports[:, k] - pred.port_lvlh_m[k]
        e = (dev @ V[:, 1:] / np.sqrt(lam[1:])).T
        W = e @ e.T / n
        assert np.all(np.abs(e.mean(axis=1)) < 5.0 / np.sqrt(n)), (k, e.mean(axis=1))
        np.testing.assert_allclose(np.diag(W), 1.0, atol=5.0 * np.sqrt(2.0 / n))
        assert abs(W[0, 1]) < 5.0 / np.sqrt(n), W
        # along the null direction only the second order: |d| theta^2 / 2
        assert np.std(dev @ V[:, 0]) < 0.05 * np.sqrt(lam[2])
    # the margin a controller would add grows with the horizon
    bound = pred.port_sigma_bound_m(3.0)
    assert bound[0] < bound[-1]


def test_relative_prediction_is_the_hcw_model() -> None:
    """Coasting: the mean is the CW transition of the estimate and the covariance
    Phi P Phi^T (no process noise)."""
    from mpc_docking.models.hcw import cw_state_transition

    c = CASES["default"]
    est = _estimate("default", 10.0, np.full(8, 1e-3))
    t = 10.0 + np.array([20.0, 200.0])
    X, P = predict_relative(est, t, mean_motion_radps=c.mean_motion_radps, mass_kg=c.mass_kg)
    for k, tk in enumerate(t):
        Phi = cw_state_transition(c.mean_motion_radps, tk - 10.0)
        np.testing.assert_allclose(X[k], Phi @ est.relative_lvlh, atol=1e-10)
        np.testing.assert_allclose(P[k], Phi @ est.relative_cov_lvlh @ Phi.T, rtol=1e-9,
                                   atol=1e-15)
    with pytest.raises(ValueError, match="increasing"):
        predict_port(est, c.docking_point_body_m, [5.0])
