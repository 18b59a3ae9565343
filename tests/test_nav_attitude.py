"""The target MEKF (mpc_docking.nav.attitude): its propagation against the closed-form
torque-free motion and finite differences, the filter against filterpy's UKF on the same
measurements, Monte Carlo consistency, inertia-ratio observability, outages.

Measured, not asserted (the inertia prior's width matters): with a 1 % prior on each moment
the filter is consistent on every target (50 runs of 200 s: run-averaged NEES 6.7-8.1 for 8
dof, NIS 2.8-3.3 for 3 dof, inside their 99.9 % bands [6.27, 9.99] and [1.99, 4.27]); with a
20 % prior the NIS stays consistent (2.9-3.4) but the NEES is not while the ratios are
learned -- 25-65 for the default lamina at 40-200 s, 34 falling to 11 for the triaxial
target, 22 falling to 11 for the fast tumble: the EKF, and filterpy's UKF likewise (NEES
14-15 where the MEKF had 25-29 on four runs), is overconfident about the ratios it learns
from a far prior.  The test of that regime is the 3-sigma convergence of the ratios below.
"""

from __future__ import annotations

import numpy as np
import pytest
from nav_cases import Case, cases, log_ratios, truth_series
from nav_ukf import ReferenceUkf
from scipy.spatial.transform import Rotation
from scipy.stats import chi2

from mpc_docking.models.torque_free import torque_free_motion
from mpc_docking.nav.attitude import (
    GravityGradient,
    TargetAttitudeFilter,
    attitude_error,
    log_ratio_prior,
    propagate_error_state,
    target_attitude_measurement,
)
from mpc_docking.nav.quaternions import qconj, qexp, qlog, qmul
from mpc_docking.sim.sensors import SensorSettings, SensorSuite

CASES = cases()
SIGMA_ATT = float(np.hypot(SensorSettings().pose_attitude_sigma_rad,
                           SensorSettings().star_tracker_sigma_rad))
RATE_PRIOR = 0.1


@pytest.mark.parametrize("name", ["default", "triaxial", "fast"])
def test_propagation_is_the_torque_free_motion_and_its_jacobian(name: str) -> None:
    """The RK4 nominal against the closed form (models.torque_free) over 200 s, and the
    covariance against finite differences of the flow for a random P0: RK4 at 0.1 s on
    rates below 0.11 rad/s errs by (w h)^4 ~ 1e-8 relative per unit time at most."""
    c = CASES[name]
    x0 = np.concatenate([c.rate_body_radps, c.quaternion])
    p = log_ratios(c.inertia_kgm2)
    T = 200.0
    closed = torque_free_motion(c.inertia_kgm2, c.rate_body_radps, c.quaternion, [0.0, T])
    assert closed is not None
    x, _ = propagate_error_state(x0, p, np.eye(8), T)
    np.testing.assert_allclose(x[:3], closed[0][1], atol=1e-8)
    assert np.linalg.norm(qlog(qmul(qconj(closed[1][1]), x[3:]))) < 1e-7

    _assert_covariance_follows_the_flow(x0, p)


def _assert_covariance_follows_the_flow(x0: np.ndarray, p: np.ndarray,
                                        gg: GravityGradient | None = None) -> None:
    """The propagated covariance of a random P0 over 30 s against ``Phi P0 Phi^T``, ``Phi``
    the central finite differences (h = 1e-6) of the flow in the error state (attitude,
    rates, ratios), with the gravity gradient ``gg`` or torque-free."""

    def flow(dx: np.ndarray, t: float) -> np.ndarray:
        y0 = np.concatenate([x0[:3] + dx[3:6], qmul(x0[3:], qexp(dx[:3]))])
        y, _ = propagate_error_state(y0, p + dx[6:], np.eye(8), t, max_step_s=0.01,
                                     gravity_gradient=gg)
        return y

    t = 30.0
    ref = flow(np.zeros(8), t)

    def error(y: np.ndarray) -> np.ndarray:
        return np.concatenate([qlog(qmul(qconj(ref[3:]), y[3:])), y[:3] - ref[:3]])

    h = 1e-6
    Phi = np.eye(8)
    for j in range(8):
        e = np.zeros(8)
        e[j] = h
        Phi[:6, j] = (error(flow(e, t)) - error(flow(-e, t))) / (2 * h)
    rng = np.random.default_rng(0)
    A = rng.standard_normal((8, 8)) * np.array([1e-3] * 3 + [1e-3] * 3 + [0.1] * 2)
    P0 = A @ A.T
    _, P = propagate_error_state(x0, p, P0, t, max_step_s=0.01, gravity_gradient=gg)
    expected = Phi @ P0 @ Phi.T
    assert np.abs(P - expected).max() < 1e-6 * np.abs(expected).max()


@pytest.mark.parametrize("name", ["default", "triaxial"])
def test_propagation_with_the_gravity_gradient(name: str) -> None:
    """With the gravity gradient (at 50x the mean motion of a 700 km orbit, so that its
    effect is large): the RK4 nominal against solve_ivp of Euler's equations with
    models.attitude.gravity_gradient_torque (rtol 1e-12) over 200 s, and the covariance
    against finite differences of the flow (attitude, rates and ratios): both the
    independent torque and the Jacobians of the compiled propagation."""
    from scipy.integrate import solve_ivp

    from mpc_docking.models.attitude import (
        gravity_gradient_torque,
        quaternion_derivative,
        rotation_matrix,
    )

    c = CASES[name]
    x0 = np.concatenate([c.rate_body_radps, c.quaternion])
    p = log_ratios(c.inertia_kgm2)
    n = 50 * 1.0621e-3
    C = Rotation.from_rotvec([0.3, -0.4, 0.2]).as_matrix()  # LVLH <- ECI at t = 0
    gg = GravityGradient.from_lvlh(n, C)
    J = np.asarray(c.inertia_kgm2, dtype=float)
    mu = 1.0

    def rhs(t: float, y: np.ndarray) -> np.ndarray:
        w, q = y[:3], y[3:]
        r = np.cos(n * t) * gg.radial + np.sin(n * t) * gg.along_track
        r_b = rotation_matrix(q).T @ r * (mu / n**2) ** (1 / 3)
        torque = gravity_gradient_torque(r_b, J, mu)
        wdot = (torque - np.cross(w, J * w)) / J
        return np.concatenate([wdot, quaternion_derivative(q, w)])

    T = 200.0
    ref = solve_ivp(rhs, (0.0, T), x0, rtol=1e-12, atol=1e-14, method="DOP853").y[:, -1]
    x, _ = propagate_error_state(x0, p, np.eye(8), T, gravity_gradient=gg, max_step_s=0.02)
    free, _ = propagate_error_state(x0, p, np.eye(8), T, max_step_s=0.02)
    np.testing.assert_allclose(x[:3], ref[:3], atol=1e-8)
    assert np.linalg.norm(qlog(qmul(qconj(ref[3:] / np.linalg.norm(ref[3:])), x[3:]))) < 1e-7
    assert np.abs(free[:3] - ref[:3]).max() > 1e3 * np.abs(x[:3] - ref[:3]).max()
    _assert_covariance_follows_the_flow(x0, p, gg)


def _run(case: Case, times: np.ndarray, prior_kgm2: np.ndarray, prior_sigma: float,
         seed: int, sensors: SensorSettings | None = None,
         filt: TargetAttitudeFilter | None = None) -> dict[str, np.ndarray]:
    """The MEKF on a case's measurements (the sensors of ``seed``): per time the NEES of
    the 8-dof error state, the NIS (nan without an update), the estimate and covariance."""
    truths = truth_series(case, times)
    suite = SensorSuite(sensors or SensorSettings(seed=seed))
    f = filt or TargetAttitudeFilter()
    p_true = log_ratios(case.inertia_kgm2)
    out: dict[str, list[object]] = {k: [] for k in ("nees", "nis", "x", "p", "P", "err")}
    for k, tr in enumerate(truths):
        r = suite.measure(tr)
        nis = np.nan
        if r.pose is not None:
            qm = target_attitude_measurement(r.pose.quaternion_target_to_sensor,
                                             r.star_tracker_quaternion)
        if k == 0:
            assert r.pose is not None
            p0, Pp = log_ratio_prior(prior_kgm2, prior_sigma)
            P0 = np.zeros((8, 8))
            P0[:3, :3], P0[3:6, 3:6], P0[6:, 6:] = (SIGMA_ATT**2 * np.eye(3),
                                                    RATE_PRIOR**2 * np.eye(3), Pp)
            f.initialize(tr.t, np.concatenate([np.zeros(3), qm]), p0, P0)
        else:
            f.predict(tr.t)
            if r.pose is not None:
                nis = f.update(qm, SIGMA_ATT)
        err = np.concatenate([attitude_error(f.x_att, tr.x_att_target), p_true - f.p])
        out["nees"].append(err @ np.linalg.solve(f.P, err))
        out["nis"].append(nis)
        out["x"].append(f.x_att.copy())
        out["p"].append(f.p.copy())
        out["P"].append(f.P.copy())
        out["err"].append(err)
    return {k: np.array(v) for k, v in out.items()}


def test_mekf_is_filterpys_ukf_on_the_same_measurements() -> None:
    """The MEKF against the independent UKF (tests/nav_ukf.py: filterpy, scipy's DOP853 and
    Rotation) on one run of 120 s, the default target with a 2 % inertia prior, no process
    noise: after the first 20 s the estimates differ by less than 0.15 of the MEKF's
    1-sigma per component, and the 1-sigmas by less than 10 % (the two filters linearize
    differently: first order against sigma points at 2.8 sigma)."""
    c = CASES["default"]
    times = np.arange(0.0, 121.0, 1.0)
    truths = truth_series(c, times)
    suite = SensorSuite(SensorSettings(seed=21))
    prior = np.asarray(c.inertia_kgm2) * np.array([1.02, 0.98, 1.01])
    p0, Pp = log_ratio_prior(prior, 0.02)
    P0 = np.zeros((8, 8))
    P0[:3, :3], P0[3:6, 3:6], P0[6:, 6:] = (SIGMA_ATT**2 * np.eye(3),
                                            RATE_PRIOR**2 * np.eye(3), Pp)
    mekf = TargetAttitudeFilter(rate_psd_rad2ps3=0.0, nutation_gate_sigma=0.0)
    ukf: ReferenceUkf | None = None
    worst, worst_sigma = 0.0, 0.0
    for k, tr in enumerate(truths):
        r = suite.measure(tr)
        assert r.pose is not None
        qm = target_attitude_measurement(r.pose.quaternion_target_to_sensor,
                                         r.star_tracker_quaternion)
        if k == 0:
            mekf.initialize(0.0, np.concatenate([np.zeros(3), qm]), p0, P0)
            ukf = ReferenceUkf(np.zeros(3), qm, p0, P0, SIGMA_ATT)
            continue
        assert ukf is not None
        mekf.predict(tr.t)
        ukf.predict(1.0)
        mekf.update(qm, SIGMA_ATT)
        ukf.update(qm)
        if tr.t < 20.0:
            continue
        sigma = np.sqrt(np.diag(mekf.P))
        d = np.concatenate([attitude_error(mekf.x_att, ukf.x_att), ukf.ukf.x[6:] - mekf.p])
        worst = max(worst, float(np.max(np.abs(d) / sigma)))
        worst_sigma = max(worst_sigma,
                          float(np.max(np.abs(np.sqrt(np.diag(ukf.ukf.P)) / sigma - 1.0))))
    assert worst < 0.15, worst
    assert worst_sigma < 0.1, worst_sigma


@pytest.mark.parametrize("name", ["default", "triaxial", "fast"])
def test_monte_carlo_consistency(name: str) -> None:
    """50 runs of 200 s per target, the inertia prior drawn per run from the filter's own
    1 % prior (so the truth is a draw of the filter's initial distribution in the ratios);
    at five epochs (40, 80, 120, 160, 200 s) the run-averaged NEES (8 dof) and NIS (3 dof)
    lie inside their two-sided chi-square intervals at confidence 1 - 0.01/10 (Bonferroni:
    99 % for the ten checks together).  The first 40 s are left out: the rate prior (zero
    mean, 0.1 rad/s) is not the truth's distribution.  The truth is torque-free, so the
    filter runs without rate process noise (the matched model; with the default 1e-12
    rad^2/s^3 it is slightly conservative: ANEES 6.2 at 160 s on the default target)."""
    c = CASES[name]
    runs = 50
    times = np.arange(0.0, 201.0, 1.0)
    rng = np.random.default_rng(5)
    nees = np.zeros((runs, times.size))
    nis = np.zeros((runs, times.size))
    for r in range(runs):
        prior = np.asarray(c.inertia_kgm2) * np.exp(0.01 * rng.standard_normal(3))
        res = _run(c, times, prior, 0.01, seed=500 + r,
                   filt=TargetAttitudeFilter(rate_psd_rad2ps3=0.0))
        nees[r], nis[r] = res["nees"], res["nis"]
    alpha = 0.01 / 10
    for k in (40, 80, 120, 160, 200):
        for dof, values in ((8, nees), (3, nis)):
            lo, hi = chi2.ppf([alpha / 2, 1 - alpha / 2], dof * runs) / runs
            assert lo <= values[:, k].mean() <= hi, (dof, k, values[:, k].mean(), lo, hi)


def test_nutation_reveals_the_inertia_ratios() -> None:
    """A triaxial body tumbling about a non-principal axis (J = 800, 1500, 2200; w = 0.01,
    0.05, 0.02 rad/s), a prior 10-15 % off on each moment with 20 % sigma: after 300 s the
    log ratios are within 3 sigma of the truth and that sigma is below 2 % of the prior's;
    attitude and rates within 3 sigma per axis."""
    c = CASES["triaxial"]
    prior = np.asarray(c.inertia_kgm2) * np.array([1.15, 0.85, 1.1])
    res = _run(c, np.arange(0.0, 301.0, 1.0), prior, 0.2, seed=3)
    err, P = res["err"][-1], res["P"][-1]
    sigma = np.sqrt(np.diag(P))
    assert np.all(np.abs(err) <= 3.0 * sigma), (err, sigma)
    prior_sigma = 0.2 * np.sqrt(2.0)
    assert np.all(sigma[6:] < 0.02 * prior_sigma), sigma[6:]


def test_a_principal_axis_spin_leaves_the_ratios_unobservable() -> None:
    """A spin about the major axis (w = [0, 0, 0.05] rad/s): Euler's equations hold for
    any ratios, so nothing is learned -- the ratios stay at the prior's mean with the
    prior's covariance (the nutation gate keeps them considered, not estimated) -- while
    attitude and rates converge within 3 sigma, their sigmas far below the prior's.  The
    plain EKF (no gate) would have "learned" them from the noise of its transverse rates."""
    c = CASES["principal"]
    prior = np.asarray(c.inertia_kgm2) * np.array([1.15, 0.85, 1.1])
    p0, Pp = log_ratio_prior(prior, 0.2)
    times = np.arange(0.0, 301.0, 1.0)
    res = _run(c, times, prior, 0.2, seed=3)
    np.testing.assert_array_equal(res["p"][-1], p0)
    np.testing.assert_allclose(res["P"][-1][6:, 6:], Pp, rtol=1e-12)
    err, sigma = res["err"][-1], np.sqrt(np.diag(res["P"][-1]))
    assert np.all(np.abs(err[:6]) <= 3.0 * sigma[:6]), (err, sigma)
    assert sigma[3:6].max() < 1e-3 * RATE_PRIOR
    plain = _run(c, times, prior, 0.2, seed=3, filt=TargetAttitudeFilter(nutation_gate_sigma=0.0))
    assert np.sqrt(np.diag(plain["P"][-1]))[6:].min() < 0.8 * np.sqrt(Pp[0, 0])


def test_an_outage_grows_the_covariance_and_the_estimate_recovers() -> None:
    """No pose for 60 s (100-160 s), the fast tumble with a 1 % inertia prior: no update;
    the attitude covariance (its trace) stays above its pre-outage value and more than
    doubles by the outage's end (not monotonically: the rate errors' dynamics are not skew);
    20 s after it the covariance is back within twice its pre-outage value; the NEES (8 dof)
    at 100, 130, 160, 170, 180 and 200 s below chi2.ppf(1 - 0.01/6, 8) (99 % together)."""
    c = CASES["fast"]
    sensors = SensorSettings(seed=8, outages_s=((100.0, 160.0),))
    prior = np.asarray(c.inertia_kgm2) * np.array([1.01, 0.99, 1.0])
    times = np.arange(0.0, 201.0, 1.0)
    res = _run(c, times, prior, 0.01, seed=8, sensors=sensors,
               filt=TargetAttitudeFilter(rate_psd_rad2ps3=0.0))
    inside = (times >= 100.0) & (times <= 160.0)
    assert np.all(np.isnan(res["nis"][inside])) and not np.any(np.isnan(res["nis"][1:100]))
    trace = np.trace(res["P"][:, :3, :3], axis1=1, axis2=2)
    assert np.all(trace[100:161] > trace[99]) and trace[160] > 2.0 * trace[99]
    assert trace[180] < 2.0 * trace[99]
    bound = chi2.ppf(1.0 - 0.01 / 6, 8)
    for t in (100, 130, 160, 170, 180, 200):
        assert res["nees"][t] < bound, (t, res["nees"][t])
