"""Sensors (mpc_docking.sim.sensors) and the filters' quaternion helpers: noise-free readings
are the truth's geometry, the noise has the stated covariance, outages and dropouts remove
pose measurements (and nothing else), the streams are seeded and independent."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from nav_cases import cases, truth_series
from scipy.spatial.transform import Rotation
from scipy.stats import binom, chi2

from mpc_docking.nav.quaternions import qconj, qexp, qlog, qmul
from mpc_docking.sim.sensors import SensorSettings, SensorSuite

QUIET = SensorSettings(pose_position_sigma_m=0.0, pose_attitude_sigma_rad=0.0,
                       star_tracker_sigma_rad=0.0, gyro_noise_sigma_radps=0.0,
                       gyro_bias_sigma_radps=0.0)

unit = st.lists(st.floats(-1, 1), min_size=4, max_size=4).filter(
    lambda v: np.linalg.norm(v) > 0.1).map(lambda v: np.asarray(v) / np.linalg.norm(v))
rotvec = st.lists(st.floats(-3.0, 3.0), min_size=3, max_size=3).map(np.asarray)


@given(p=unit, q=unit, v=rotvec)
def test_quaternion_helpers_are_scipys_maps(p: np.ndarray, q: np.ndarray, v: np.ndarray) -> None:
    # the product composes as Rotation's, exp/log are from_rotvec/as_rotvec (shorter rotation)
    ref = (Rotation.from_quat(p) * Rotation.from_quat(q)).as_matrix()
    np.testing.assert_allclose(Rotation.from_quat(qmul(p, q)).as_matrix(), ref, atol=1e-14)
    np.testing.assert_allclose(qmul(p, qconj(p)), [0, 0, 0, 1], atol=1e-15)
    e = qexp(v)
    assert abs(np.linalg.norm(e) - 1.0) < 1e-15
    np.testing.assert_allclose(Rotation.from_quat(e).as_matrix(),
                               Rotation.from_rotvec(v).as_matrix(), atol=1e-14)
    # the log is the rotation vector of the shorter rotation: scipy's map up to the sign of
    # a half-turn (at an angle of pi, +-pi about the axis are one rotation; compared as
    # rotations and angles there, componentwise elsewhere); q and -q have one log
    ref_v = Rotation.from_quat(q).as_rotvec()
    for w in (qlog(q), qlog(-q)):
        assert abs(np.linalg.norm(w) - np.linalg.norm(ref_v)) < 1e-13
        np.testing.assert_allclose(Rotation.from_rotvec(w).as_matrix(),
                                   Rotation.from_rotvec(ref_v).as_matrix(), atol=1e-13)
        if np.linalg.norm(ref_v) < math.pi - 1e-6:
            np.testing.assert_allclose(w, ref_v, atol=1e-13)
    small = 1e-9 * v
    np.testing.assert_allclose(qlog(qexp(small)), small, rtol=1e-12, atol=1e-24)


def test_noise_free_readings_are_the_geometry() -> None:
    c = cases()["triaxial"]
    mount = Rotation.from_rotvec([0.1, -0.3, 0.2])
    s = SensorSettings(**{**QUIET.__dict__, "mounting_quaternion": tuple(mount.as_quat())})
    suite = SensorSuite(s)
    for truth in truth_series(c, np.array([0.0, 7.0, 40.0])):
        r = suite.measure(truth)
        assert r.pose is not None
        R_S = Rotation.from_quat(truth.x_att_servicer[3:])
        R_T = Rotation.from_quat(truth.x_att_target[3:])
        # the target CoM from the servicer, in sensor axes
        expected = (R_S * mount).inv().apply(truth.lvlh_from_eci.T @ -truth.rho_lvlh)
        np.testing.assert_allclose(r.pose.position_sensor_m, expected, atol=1e-13)
        rel = Rotation.from_quat(r.pose.quaternion_target_to_sensor)
        np.testing.assert_allclose(rel.as_matrix(), ((R_S * mount).inv() * R_T).as_matrix(),
                                   atol=1e-14)
        np.testing.assert_allclose(r.star_tracker_quaternion, truth.x_att_servicer[3:],
                                   atol=1e-15)
        np.testing.assert_allclose(r.gyro_rate_body_radps, truth.x_att_servicer[:3], atol=0)


def test_noise_has_the_stated_covariance() -> None:
    """Errors of 2000 readings: each sample covariance, whitened by the stated one, has a
    Bartlett statistic -n ln det(S/sigma^2) + n tr(S/sigma^2) - 3n ~ chi2(6), so each is
    accepted at 99.9 % (bound chi2.ppf(0.999, 6) = 22.5); the gyro bias is one draw of
    N(0, sigma_b^2 I), within 4 sigma per axis."""
    c = cases()["default"]
    truth = truth_series(c, np.array([3.0]))[0]
    s = SensorSettings(seed=11)
    suite = SensorSuite(s)
    n = 2000
    errors: dict[str, list[np.ndarray]] = {"pos": [], "att": [], "star": [], "gyro": []}
    R_S = Rotation.from_quat(truth.x_att_servicer[3:])
    R_T = Rotation.from_quat(truth.x_att_target[3:])
    r_true = R_S.inv().apply(truth.lvlh_from_eci.T @ -truth.rho_lvlh)
    for _ in range(n):
        r = suite.measure(truth)
        assert r.pose is not None
        errors["pos"].append(r.pose.position_sensor_m - r_true)
        errors["att"].append((R_S.inv() * R_T).inv() * Rotation.from_quat(
            r.pose.quaternion_target_to_sensor))
        errors["star"].append(R_S.inv() * Rotation.from_quat(r.star_tracker_quaternion))
        errors["gyro"].append(r.gyro_rate_body_radps - truth.x_att_servicer[:3]
                              - suite.gyro_bias_radps)
    sigmas = {"pos": s.pose_position_sigma_m, "att": s.pose_attitude_sigma_rad,
              "star": s.star_tracker_sigma_rad, "gyro": s.gyro_noise_sigma_radps}
    bound = chi2.ppf(0.999, 6)
    for key, sigma in sigmas.items():
        e = np.array([x.as_rotvec() if isinstance(x, Rotation) else x for x in errors[key]])
        S = e.T @ e / n / sigma**2
        stat = n * (np.trace(S) - math.log(np.linalg.det(S)) - 3.0)
        assert stat < bound, (key, stat, S)
    assert np.all(np.abs(suite.gyro_bias_radps) < 4.0 * s.gyro_bias_sigma_radps)
    given_bias = SensorSuite(SensorSettings(gyro_bias_radps=(1e-3, -2e-3, 0.0)))
    np.testing.assert_array_equal(given_bias.gyro_bias_radps, [1e-3, -2e-3, 0.0])


def test_outages_dropouts_and_schedule() -> None:
    c = cases()["default"]
    times = np.arange(0.0, 400.0, 0.5)
    truths = truth_series(c, times)
    s = SensorSettings(measurement_period_s=1.0, outages_s=((10.0, 20.0), (30.5, 31.0)),
                       dropout_probability=0.2, seed=4)
    suite = SensorSuite(s)
    sampled, poses = [], []
    for tr in truths:
        if suite.due(tr.t):
            r = suite.measure(tr)
            sampled.append(tr.t)
            poses.append(r.pose is not None)
    # one sample per period, on the grid t_start + k T
    np.testing.assert_array_equal(sampled, np.arange(0.0, 400.0, 1.0))
    pose = dict(zip(sampled, poses, strict=True))
    assert not any(pose[t] for t in np.arange(10.0, 21.0)) and not pose[31.0]
    # dropouts: the count outside the outages is Binomial(n, 0.8), two-sided 99.9 %
    outside = [v for t, v in pose.items() if not s.in_outage(t)]
    lo, hi = binom.ppf([0.0005, 0.9995], len(outside), 0.8)
    assert lo <= sum(outside) <= hi
    # the same seed gives the same readings; the dropout stream leaves the noise unchanged
    a = SensorSuite(SensorSettings(seed=9)).measure(truths[3])
    b = SensorSuite(SensorSettings(seed=9, dropout_probability=0.5,
                                   outages_s=((100.0, 200.0),))).measure(truths[3])
    c2 = SensorSuite(SensorSettings(seed=10)).measure(truths[3])
    assert a.pose is not None and c2.pose is not None
    np.testing.assert_array_equal(a.star_tracker_quaternion, b.star_tracker_quaternion)
    if b.pose is not None:
        np.testing.assert_array_equal(a.pose.position_sensor_m, b.pose.position_sensor_m)
    assert not np.array_equal(a.pose.position_sensor_m, c2.pose.position_sensor_m)
    # calls further apart than a period skip samples (not made up)
    late = SensorSuite(SensorSettings(measurement_period_s=1.0))
    late.measure(truths[0])
    assert late.next_sample_s == 1.0
    late.measure(truths[7])  # t = 3.5
    assert late.next_sample_s == 4.0 and not late.due(3.9) and late.due(4.0 - 1e-12)


@pytest.mark.parametrize("kwargs, message", [
    ({"measurement_period_s": 0.0}, "measurement_period_s"),
    ({"pose_position_sigma_m": -1.0}, "pose_position_sigma_m"),
    ({"gyro_noise_sigma_radps": math.nan}, "gyro_noise_sigma_radps"),
    ({"gyro_bias_radps": (0.0, 1.0)}, "gyro_bias_radps"),
    ({"mounting_quaternion": (0.0, 0.0, 0.0, 2.0)}, "mounting_quaternion"),
    ({"outages_s": ((5.0, 1.0),)}, "outages_s"),
    ({"dropout_probability": 1.0}, "dropout_probability"),
    ({"seed": -1}, "seed"),
])
def test_settings_are_validated(kwargs: dict[str, object], message: str) -> None:
    with pytest.raises(ValueError, match=message):
        SensorSettings(**kwargs)  # type: ignore[arg-type]
