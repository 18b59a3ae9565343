"""The filter navigator (mpc_docking.sim.filter_navigation) end to end: on the native truth plant of
the default scenario, on generated truths of other targets, its warm-up, its settings from a
scenario, and the [navigation] fields it reads (mpc_docking.scenario)."""

from __future__ import annotations

import copy
import tomllib
from typing import Any

import numpy as np
import pytest
from nav_cases import DEFAULT_SCENARIO, cases, log_ratios, truth_series

from mpc_docking.errors import ScenarioError
from mpc_docking.nav.attitude import attitude_error
from mpc_docking.scenario import Navigation, load_scenario, scenario_from_dict
from mpc_docking.sim.filter_navigation import (
    FilterNavigator,
    NavigationUnavailable,
    NavigatorSettings,
)
from mpc_docking.sim.plants import make_plant
from mpc_docking.sim.sensors import SensorSettings

RAW = tomllib.loads(DEFAULT_SCENARIO.read_text(encoding="utf-8"))


def test_navigator_on_the_truth_plant_of_the_default_scenario() -> None:
    """The native truth plant (two-body orbits, both attitudes) coasting 120 s with a small
    thrust: the navigator's errors within 3.5 sigma per component at the end (12 components:
    99.4 % together), the thrust its known input; controller_estimate in both frames."""
    sc = load_scenario(DEFAULT_SCENARIO)
    prior = (1100.0, 1800.0, 1050.0)
    settings = NavigatorSettings.from_scenario(
        sc, target_inertia_prior_kgm2=prior, sensors=SensorSettings(seed=4))
    nav = FilterNavigator(settings)
    plant = make_plant(sc)
    truth = plant.reset()
    force = np.array([0.0, 0.01, 0.0])
    for _ in range(60):
        est = nav.estimate(truth)
        step = plant.step(force, np.zeros(3), 2.0)
        nav.command(step.force_body_applied)  # held in body axes over the step
        truth = step.truth
    est = nav.estimate(truth)
    body = sc.target.body
    assert body is not None
    err_x = truth.relative - est.relative_lvlh
    assert np.all(np.abs(err_x) <= 3.5 * np.sqrt(np.diag(est.relative_cov_lvlh))), err_x
    err_a = np.concatenate([attitude_error(est.target_x_att, truth.x_att_target),
                            log_ratios(body.inertia_kgm2) - est.target_log_inertia_ratios])
    sigma_a = np.sqrt(np.diag(est.target_error_cov))
    assert np.all(np.abs(err_a[:6]) <= 3.5 * sigma_a[:6]), (err_a, sigma_a)
    assert est.pose_updates == 61 and est.nis_attitude is not None
    assert est.target_inertia_kgm2[0] == prior[0]
    J = est.target_inertia_kgm2
    np.testing.assert_allclose(J[1:] / J[0], est.inertia_ratios, rtol=1e-15)
    ctrl = est.controller_estimate("inertial")
    np.testing.assert_array_equal(ctrl.x, est.relative_lvlh)
    np.testing.assert_array_equal(ctrl.xa_target, est.target_x_att)
    lvlh = est.controller_estimate("lvlh")
    assert lvlh.xa_target.shape == (7,)


@pytest.mark.parametrize("name", ["triaxial", "fast"])
def test_navigator_converges_on_other_targets(name: str) -> None:
    """Generated truths, the prior 10-15 % off: after 400 s every error within 3.5 sigma
    and the ratios' sigma below a tenth of the prior's."""
    c = cases()[name]
    prior = tuple(np.asarray(c.inertia_kgm2) * np.array([1.15, 0.9, 1.1]))
    nav = FilterNavigator(NavigatorSettings(c.mean_motion_radps, c.mass_kg, prior,
                                            sensors=SensorSettings(seed=12)))
    times = np.arange(0.0, 401.0, 1.0)
    for truth in truth_series(c, times):
        est = nav.estimate(truth)
    err = np.concatenate([attitude_error(est.target_x_att, truth.x_att_target),
                          log_ratios(c.inertia_kgm2) - est.target_log_inertia_ratios])
    sigma = np.sqrt(np.diag(est.target_error_cov))
    assert np.all(np.abs(err) <= 3.5 * sigma), (err, sigma)
    assert np.all(sigma[6:] < 0.1 * 0.2 * np.sqrt(2.0))


@pytest.mark.parametrize("reacquire", [True, False])
def test_an_outage_right_after_the_first_pose_reacquires_the_attitude(reacquire: bool,
                                                                       monkeypatch: Any) -> None:
    """One pose at t = 0, then none until 40 s: the tumble's rates unknown (prior 0.1
    rad/s), the attitude's 3-sigma passes a quarter turn after 5 s.  With the first pose
    after the outage the attitude restarts from it (its cross-covariances cleared; rates and
    ratios kept), and at 200 s every attitude and rate error is within 3.5 sigma; an update
    instead (the reacquisition switched off) diverges: the same errors beyond 10 sigma."""
    from mpc_docking.nav.attitude import TargetAttitudeFilter

    if not reacquire:
        monkeypatch.setattr(TargetAttitudeFilter, "attitude_lost", property(lambda s: False))
    c = cases()["default"]
    nav = FilterNavigator(NavigatorSettings(
        c.mean_motion_radps, c.mass_kg, tuple(c.inertia_kgm2),
        sensors=SensorSettings(seed=3, outages_s=((1.0, 40.0),))))
    for truth in truth_series(c, np.arange(0.0, 201.0, 2.0)):
        est = nav.estimate(truth)
    err = attitude_error(est.target_x_att, truth.x_att_target)
    z = np.abs(err) / np.sqrt(np.diag(est.target_error_cov)[:6])
    if reacquire:
        assert nav.attitude.reacquisitions == 1 and np.all(z <= 3.5), z
    else:
        assert nav.attitude.reacquisitions == 0 and np.max(z) > 10.0, z


def test_warm_up_and_unavailable() -> None:
    """No estimate before the first pose (an outage over the start); then the rates'
    sigma falls from the prior's 0.1 rad/s to within 3 times the differencing figure
    sigma_att sqrt(12 / k^3) / T of the navigator's docstring after k = 10 samples (5.5e-4
    rad/s; measured 1.1e-3: the ratios' 20 % uncertainty adds to it)."""
    c = cases()["default"]
    nav = FilterNavigator(NavigatorSettings(
        c.mean_motion_radps, c.mass_kg, c.inertia_kgm2,
        sensors=SensorSettings(seed=1, outages_s=((0.0, 2.5),))))
    truths = truth_series(c, np.arange(0.0, 20.0, 1.0))
    for tr in truths[:3]:
        with pytest.raises(NavigationUnavailable, match="no pose measurement"):
            nav.estimate(tr)
    first = nav.estimate(truths[3])
    assert first.pose_updates == 1 and first.nis_attitude is None
    assert np.sqrt(np.diag(first.target_error_cov))[3:6].min() == pytest.approx(0.1)
    for tr in truths[4:13]:
        est = nav.estimate(tr)
    k, sigma_att = 10, nav.settings.target_attitude_sigma_rad
    assert np.sqrt(np.diag(est.target_error_cov))[3:6].max() < 3.0 * sigma_att * np.sqrt(
        12.0 / k**3)


# ---- [navigation]: the new fields -----------------------------------------------------

def _nav(**fields: Any) -> dict[str, Any]:
    data = copy.deepcopy(RAW)
    data["navigation"].update(fields)
    return data


def test_navigation_defaults_keep_the_old_behaviour() -> None:
    sc = load_scenario(DEFAULT_SCENARIO)
    nav = sc.navigation
    assert nav.mode == "truth" and nav.has_noise and nav.target_inertia_prior_kgm2 is None
    assert (nav.position_sigma_m, nav.seed) == (0.002, 0)
    data = copy.deepcopy(RAW)
    del data["navigation"]
    assert scenario_from_dict(data).navigation == Navigation()
    # the prior defaults to the truth's inertia
    s = NavigatorSettings.from_scenario(sc)
    body = sc.target.body
    assert body is not None and s.target_inertia_prior_kgm2 == body.inertia_kgm2


def test_navigation_filter_fields_load() -> None:
    sc = scenario_from_dict(_nav(
        mode="filter", measurement_period_s=0.5, pose_position_sigma_m=0.01,
        pose_attitude_sigma_rad=0.002, star_tracker_sigma_rad=5e-5,
        gyro_noise_sigma_radps=2e-5, gyro_bias_sigma_radps=0.0,
        outages_s=[[10.0, 20.0], [30, 31.5]], dropout_probability=0.1,
        target_inertia_prior_kgm2=[900.0, 2100, 1200.0], target_inertia_prior_sigma=0.3,
        observation_s=120.0))
    nav = sc.navigation
    assert nav.mode == "filter" and nav.outages_s == ((10.0, 20.0), (30.0, 31.5))
    assert nav.target_inertia_prior_kgm2 == (900.0, 2100.0, 1200.0)
    assert nav.observation_s == 120.0 and nav.measurement_period_s == 0.5
    s = SensorSettings.from_navigation(nav)
    assert s.outages_s == nav.outages_s and s.dropout_probability == 0.1 and s.seed == 0
    assert NavigatorSettings.from_scenario(sc).target_inertia_prior_sigma == 0.3
    # the translation filter's and the MEKF's model settings: given, or derived
    s = NavigatorSettings.from_scenario(scenario_from_dict(_nav(
        mode="filter", input_scale_sigma=0.05, acceleration_psd_m2ps3=1e-12,
        model_gravity_gradient=False)))
    assert s.input_scale_sigma == 0.05 and s.acceleration_psd_m2ps3 == 1e-12
    assert s.gravity_gradient_mean_motion_radps == 0.0
    d = NavigatorSettings.from_scenario(scenario_from_dict(_nav(mode="filter")))
    n, a = sc.orbit.mean_motion_radps, sc.orbit.semi_major_axis_m
    rho = float(np.linalg.norm(sc.servicer.position_lvlh_m))
    assert d.acceleration_psd_m2ps3 == pytest.approx(
        (3 * n**2 * rho**2 / a) ** 2 * sc.maneuver.tf_max_s, rel=1e-12)
    assert d.gravity_gradient_mean_motion_radps == (n if sc.orbit.gravity_gradient else 0.0)


@pytest.mark.parametrize("key, value, reason", [
    ("mode", "kalman", "must be one of truth, noise, filter"),
    ("mode", 1, "must be a string"),
    ("measurement_period_s", 0.0, "must be positive"),
    ("measurement_period_s", 1000.0, "exceeds maneuver.tf_max_s"),
    ("pose_position_sigma_m", -0.1, "must be non-negative"),
    ("pose_attitude_sigma_rad", 1.0, "is not a small rotation"),
    ("star_tracker_sigma_rad", "0.1", "must be a number"),
    ("gyro_noise_sigma_radps", -1e-5, "must be non-negative"),
    ("gyro_bias_sigma_radps", float("inf"), "must be finite"),
    ("input_scale_sigma", -0.01, "must be non-negative"),
    ("acceleration_psd_m2ps3", -1e-12, "must be non-negative"),
    ("model_gravity_gradient", "yes", "must be"),
    ("outages_s", [10.0, 20.0], "list of [start, end] pairs"),
    ("outages_s", [[20.0, 10.0]], "must have 0 <= start < end"),
    ("outages_s", [[-1.0, 10.0]], "must have 0 <= start < end"),
    ("outages_s", [[1.0, "a"]], "must be a number"),
    ("outages_s", "none", "list of [start, end] pairs"),
    ("dropout_probability", 1.0, "must be below 1"),
    ("dropout_probability", -0.1, "must be non-negative"),
    ("target_inertia_prior_kgm2", [1000.0, 0.0, 1000.0], "must be positive"),
    ("target_inertia_prior_kgm2", [1000.0, 1000.0], "list of 3 numbers"),
    ("target_inertia_prior_sigma", 0.0, "must be positive"),
    ("target_inertia_prior_sigma", 1.5, "must be at most 1"),
    ("observation_s", -5.0, "must be non-negative"),
])
def test_navigation_bad_fields(key: str, value: object, reason: str) -> None:
    with pytest.raises(ScenarioError) as info:
        scenario_from_dict(_nav(**{key: value}), source="test.toml")
    assert info.value.field == f"navigation.{key}", str(info.value)
    assert reason in str(info.value) and "\n" not in str(info.value)


@pytest.mark.parametrize("key", ["pose_position_sigma_m", "pose_attitude_sigma_rad",
                                 "star_tracker_sigma_rad", "gyro_noise_sigma_radps"])
def test_filter_mode_needs_positive_sensor_sigmas(key: str) -> None:
    scenario_from_dict(_nav(**{key: 0.0}))  # fine in the other modes
    with pytest.raises(ScenarioError, match="must be positive when mode = 'filter'") as info:
        scenario_from_dict(_nav(mode="filter", **{key: 0.0}))
    assert info.value.field == f"navigation.{key}"
