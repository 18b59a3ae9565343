"""The filter in the closed loop (issue 30): ``[navigation] mode = "filter"`` flown by the mode
manager (mpc_docking.sim.flight.navigation, .observation), the tightening by the propagated
uncertainty, ``run --navigation`` and the summary's navigation block."""

from __future__ import annotations

import contextlib
import copy
import io
import tomllib
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from scipy.stats import chi2

from mpc_docking import cli
from mpc_docking.jobs import run as run_job
from mpc_docking.scenario import Scenario, load_scenario, scenario_from_dict
from mpc_docking.sim.flight import FlightOptions, RunResult, run_closed_loop
from mpc_docking.sim.flight.navigation import NAV_LOG_KEYS, FlightNavigation
from mpc_docking.sim.flight.options import MODEL_KEEPOUT_MARGIN_M, navigation_mode
from mpc_docking.sim.plants import make_plant

ROOT = Path(__file__).resolve().parents[1]
TUMBLING = ROOT / "scenarios" / "tumbling_target.toml"
RAW = tomllib.loads(TUMBLING.read_text(encoding="utf-8"))
PRIOR_20 = [1200.0, 1600.0, 1000.0]
"""The truth is diag(1000, 2000, 1000): J1 +20 %, J2 -20 % (ratios 1.33 and 0.83 against 2
and 1: 1.4 and 0.6 prior sigmas of the log ratios at the default 20 %)."""


def _scenario(**navigation: Any) -> Scenario:
    data = copy.deepcopy(RAW)
    data["navigation"].update(navigation)
    return scenario_from_dict(data, source=str(TUMBLING))


def _main(argv: list[str]) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = cli.main(argv)
    return rc, out.getvalue(), err.getvalue()


# ---- options and the navigation interface ---------------------------------------------

def test_navigation_mode_resolution_and_bad_options() -> None:
    sc = _scenario()
    assert navigation_mode(FlightOptions(t_dock=100.0), sc) == "truth"
    assert navigation_mode(FlightOptions(t_dock=100.0, navigation_noise=True), sc) == "noise"
    assert navigation_mode(FlightOptions(t_dock=100.0), _scenario(mode="filter")) == "filter"
    assert navigation_mode(FlightOptions(t_dock=100.0, navigation="truth"),
                           _scenario(mode="filter")) == "truth"
    with pytest.raises(ValueError, match="navigation must be one of"):
        FlightOptions(t_dock=100.0, navigation="kalman")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="navigation_noise asks for navigation 'noise'"):
        FlightOptions(t_dock=100.0, navigation_noise=True, navigation="filter")
    with pytest.raises(ValueError, match="uncertainty_k_sigma"):
        FlightOptions(t_dock=100.0, uncertainty_k_sigma=-1.0)
    with pytest.raises(ValueError, match="observation_s"):
        FlightOptions(t_dock=100.0, observation_s=float("inf"))


def test_truth_navigation_block_and_no_filter_columns() -> None:
    """Modes truth and noise: the estimate is the navigator's, the block says so, and the
    controller's model keeps the scenario's inertia (no prior)."""
    sc = _scenario()
    plant = make_plant(sc)
    for mode, estimator in (("truth", "truth"), ("noise", "truth+white-noise")):
        nav = FlightNavigation(sc, mode, k_sigma=3.0)  # type: ignore[arg-type]
        est = nav.estimate(plant.reset())
        assert est.x.shape == (6,) and nav.prior_inertia_kgm2 is None
        assert nav.target_inertia_kgm2 is None
        block = nav.summary(0.0, plant.params)
        assert block == {"mode": mode, "estimator": estimator, "observation_s": 0.0,
                         "k_sigma": 3.0}


def test_filter_navigation_is_the_filter_navigators_estimate() -> None:
    """Mode filter: the controller's estimate is the filter's mean (inertial frame: the same
    numbers), the inertia its ratios times the prior's J1, the NEES recorded per compare."""
    sc = _scenario(target_inertia_prior_kgm2=PRIOR_20)
    plant = make_plant(sc)
    nav = FlightNavigation(sc, "filter")
    truth = plant.reset()
    est = nav.estimate(truth)
    assert nav.last is not None
    np.testing.assert_array_equal(est.x, nav.last.relative_lvlh)
    np.testing.assert_array_equal(est.xa_target, nav.last.target_x_att)
    np.testing.assert_array_equal(nav.prior_inertia_kgm2, PRIOR_20)
    J = nav.target_inertia_kgm2
    assert J is not None and J[0] == PRIOR_20[0]
    np.testing.assert_allclose(J[1:] / J[0], [1600 / 1200, 1000 / 1200], rtol=1e-12)
    cols = nav.compare(truth, plant.params)
    assert set(cols) == set(NAV_LOG_KEYS)
    assert len(nav.nees_translation) == 1 and np.isfinite(cols["nees_attitude"])
    u = nav.uncertainty(2.0, 20.0, plant.params.docking_point_target_body_m)
    assert u is not None and u.k_sigma == 3.0
    # at the first measurement, one 2 s period ahead: the prior velocity (0.05 m/s per axis)
    # moves the position by 0.1 m (the pose's 5 mm is negligible); the prior rates 0.1 rad/s
    # (the modelled gravity gradient's Jacobians over the 20 s add 1e-5 relative)
    assert u.position_sigma_m == pytest.approx(0.1, rel=0.01)
    assert u.rate_sigma_radps == pytest.approx(0.1, rel=1e-4)


# ---- the tightening ------------------------------------------------------------------

def _short_filter_run(sc: Scenario, **options: Any) -> RunResult:
    return run_closed_loop(sc, t_dock=float(sc.maneuver.tf_max_s), navigation="filter",
                           safe_hold_orbits=False, **options)


def test_an_uncertain_capture_is_declared_not_dockable_instead_of_flown() -> None:
    """A pose sensor of 2 cm per axis after a 10 s observation: 3 sigma of the relative
    position alone exceeds the 1 cm capture tolerance and the widened keep-out the 2 cm
    between the keep-out and the docked state: not_dockable with the figures, before any
    approach step (without the tightening, k = 0, the same run plans the approach)."""
    sc = _scenario(pose_position_sigma_m=0.02, target_inertia_prior_kgm2=PRIOR_20)
    res = _short_filter_run(sc, observation_s=10.0)
    s = res.summary
    assert s.status == "not_dockable", s.reason
    assert "navigation uncertainty at capture exceeds position" in s.reason
    assert "keep-out margin" in s.reason and "3-sigma capture figures" in s.reason
    assert s.steps == 0 and s.navigation["observation_s"] == 10.0
    start = s.navigation["at_approach_start"]
    assert isinstance(start, dict) and start["capture_position_m"] > 0.01
    assert start["keepout_margin_m"] > start["docking_clearance_m"] == pytest.approx(0.02)
    # the observation rows are logged with the filter's columns
    assert set(res.log["status"]) >= {"observation"}
    assert all(k in res.log for k in NAV_LOG_KEYS)
    # k = 0: no tightening, no verdict: the initial plan is made and the approach flown
    kinds = [e["kind"] for e in _short_filter_run(
        sc, observation_s=10.0, uncertainty_k_sigma=0.0, capture_windows=0,
        timeout_s=0.0, max_consecutive_fallbacks=1).summary.events[:3]]
    assert "not_dockable" not in kinds and "initial_plan" in kinds


def test_the_keep_out_margin_follows_the_filter_covariance() -> None:
    """Every logged step of a filter run: the controller's keep-out margin is the model
    margin plus 3 sigma of the relative position one period ahead, so at least the model
    margin plus the largest logged 3-sigma component (the largest eigenvalue bounds the
    diagonal; the prediction only grows it)."""
    sc = _scenario(target_inertia_prior_kgm2=PRIOR_20)
    res = _short_filter_run(sc, observation_s=20.0, capture_windows=0)
    margin = res.log["keepout_margin_m"]
    three_sigma = np.max(res.log["rho_3sigma"], axis=1)
    obs = res.log["status"] == "observation"
    assert obs.sum() == 10
    # the rows with an estimate (the safe hold's have none: NaN)
    has = np.isfinite(three_sigma)
    assert has.sum() >= 10
    m, s3 = margin[has], three_sigma[has]
    assert np.all(m >= MODEL_KEEPOUT_MARGIN_M + s3 * (1 - 1e-9)), (m - s3).min()
    # after the first estimate (its velocity prior, 0.05 m/s, moves the position by 0.1 m in
    # one period: 3 sigma = 0.30 m against 15 mm now)
    assert m[0] == pytest.approx(MODEL_KEEPOUT_MARGIN_M + 0.30, rel=0.01)
    # then within 3 times (the velocity's sigma still moves it while it converges), and
    # decreasing with the covariance
    assert np.all(m[1:] <= MODEL_KEEPOUT_MARGIN_M + 3.0 * s3[1:])
    assert np.all(np.diff(m) <= 0.0)


@pytest.mark.slow
def test_the_filter_docks_with_the_prior_20_percent_off_at_the_truths_cost() -> None:
    """Acceptance of issue 30 on the default scenario with the prior 20 % off: docked within
    every capture tolerance, J within 5 % of the same run with truth navigation (measured:
    21.88 against 22.77), the observation time reported (measured 128 s, the rule), the
    ratios converged within their 3 sigma, the NEES of the upper side within the bound in
    at least 90 % of the estimates (the filters are conservative in the closed loop)."""
    sc = _scenario(target_inertia_prior_kgm2=PRIOR_20)
    t_dock = float(sc.maneuver.tf_max_s)
    truth = run_closed_loop(sc, t_dock=t_dock).summary
    res = run_closed_loop(sc, t_dock=t_dock, navigation="filter")
    s = res.summary
    assert truth.status == "docked" and s.status == "docked", s.reason
    assert all(c["met"] for c in s.capture.values())
    assert abs(s.cost / truth.cost - 1.0) <= 0.05, (s.cost, truth.cost)
    nav = s.navigation
    assert nav["mode"] == "filter" and nav["estimator"] == "hcw-kalman+target-mekf"
    assert 0.0 < float(nav["observation_s"]) < t_dock  # type: ignore[arg-type]
    observed = float(nav["observation_s"])  # type: ignore[arg-type]
    # the approach keeps its duration: its docking time is the run's shifted by the hold
    assert s.t_dock_s == pytest.approx(t_dock + observed) and s.t_capture_s == s.t_dock_s
    log = res.log
    err, sig = log["log_inertia_ratios_err_est"][-1], log["log_inertia_ratios_3sigma"][-1]
    assert np.all(np.abs(err) <= sig) and np.all(sig < 0.1)
    for name, dof in (("nees_translation", 6), ("nees_attitude", 8)):
        block = nav[name]
        assert isinstance(block, dict) and block["dof"] == dof
        assert block["bounds"] == pytest.approx(list(chi2.ppf([0.025, 0.975], dof)))
        assert block["samples"] == s.steps + int(np.sum(log["status"] == "observation"))
        assert block["fraction_below_upper"] >= 0.9, (name, block)
    final = nav["final_errors"]
    assert isinstance(final, dict) and final["attitude_deg"] < 0.2 and final["rate_degps"] < 0.01


# ---- the command line ----------------------------------------------------------------

def test_run_navigation_option(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    """--navigation reaches the job; a bad value and --noise against filter are one-line
    errors with exit status 2."""
    seen: dict[str, Any] = {}

    class Reached(Exception):
        pass

    def reached(*_a: object, **k: object) -> None:
        seen.update(k)
        raise Reached

    monkeypatch.setattr(run_job, "execute_run", reached)
    for argv, expected in (([], None), (["--navigation", "filter"], "filter"),
                           (["--navigation", "truth"], "truth"), (["--noise"], "noise"),
                           (["--navigation", "noise"], "noise")):
        seen.clear()
        rc, _, err = _main(["run", str(TUMBLING), *argv, "--out", str(tmp_path / "out")])
        assert rc == 1 and seen.get("navigation") == expected, (argv, seen, err)
    for argv, needle in ((["--navigation", "kalman"], "invalid choice: 'kalman'"),
                         (["--noise", "--navigation", "filter"], "contradicts --navigation")):
        rc, out, err = _main(["run", str(TUMBLING), *argv])
        lines = [line for line in err.splitlines() if line.strip()]
        assert rc == 2 and out == "" and len(lines) == 1, err
        assert lines[0].startswith("error: ") and needle in lines[0], err


def test_filter_needs_positive_sensor_sigmas_on_the_command_line(tmp_path: Path) -> None:
    text = TUMBLING.read_text(encoding="utf-8").replace(
        "rate_sigma_radps = 0.00005", "rate_sigma_radps = 0.00005\npose_position_sigma_m = 0.0")
    path = tmp_path / "zero.toml"
    path.write_text(text, encoding="utf-8")
    assert load_scenario(path).navigation.pose_position_sigma_m == 0.0
    rc, out, err = _main(["run", str(path), "--navigation", "filter"])
    assert rc == 2 and out == ""
    assert "pose_position_sigma_m = 0" in err and len(err.strip().splitlines()) == 1


# ---- campaign dispersions ------------------------------------------------------------

def _dispersed(**fields: Any) -> Scenario:
    data = copy.deepcopy(RAW)
    data["navigation"]["mode"] = "filter"
    data["dispersions"].update(fields)
    return scenario_from_dict(data, source=str(TUMBLING))


def test_campaign_draws_the_prior_the_sensor_noise_and_an_outage() -> None:
    """The filter's dispersions: each prior moment within +-20 % of the nominal, the sensor
    sigmas scaled by one factor in [0.5, 2], an outage with its probability; drawn after the
    older quantities, so their values are those of a campaign without them."""
    from mpc_docking.campaign.dispersions import draw_run

    plain = _dispersed()
    sc = _dispersed(prior_inertia_pct=20.0, sensor_noise_scale=[0.5, 2.0],
                    outage_probability=0.5, outage_start_s=[100.0, 200.0],
                    outage_duration_s=[5.0, 10.0])
    nominal = np.array([1000.0, 2000.0, 1000.0])
    outages = 0
    for i in range(40):
        a, b = draw_run(plain, 7, i), draw_run(sc, 7, i)
        assert {k: v for k, v in b.values.items() if k in a.values and k not in (
            "prior_inertia_1_kgm2", "prior_inertia_2_kgm2", "prior_inertia_3_kgm2",
            "sensor_scale", "outage_start_s", "outage_duration_s")} == pytest.approx(
                {k: v for k, v in a.values.items() if k not in (
                    "prior_inertia_1_kgm2", "prior_inertia_2_kgm2", "prior_inertia_3_kgm2",
                    "sensor_scale", "outage_start_s", "outage_duration_s")}, nan_ok=True)
        nav = b.scenario.navigation
        prior = np.asarray(nav.target_inertia_prior_kgm2)
        assert np.all(np.abs(prior / nominal - 1.0) <= 0.2)
        scale = b.values["sensor_scale"]
        assert 0.5 <= scale <= 2.0
        assert nav.pose_position_sigma_m == pytest.approx(0.005 * scale)
        assert nav.gyro_bias_sigma_radps == pytest.approx(1e-4 * scale)
        if nav.outages_s:
            outages += 1
            (start, end), = nav.outages_s
            assert 100.0 <= start <= 200.0 and 5.0 <= end - start <= 10.0
        # without the fields: the prior is the nominal truth's, the sensors the scenario's
        assert a.scenario.navigation.target_inertia_prior_kgm2 == tuple(nominal)
        assert a.values["sensor_scale"] == 1.0 and not a.scenario.navigation.outages_s
    assert 10 <= outages <= 30


@pytest.mark.parametrize(("key", "value", "reason"), [
    ("prior_inertia_pct", 100.0, "must be below 100 %"),
    ("outage_probability", 1.5, "must be at most 1"),
    ("sensor_noise_scale", [0.0, 2.0], "must be positive"),
    ("outage_start_s", [20.0, 10.0], "0 <= lo <= hi"),
])
def test_bad_filter_dispersions(key: str, value: object, reason: str) -> None:
    from mpc_docking.errors import ScenarioError

    with pytest.raises(ScenarioError, match=reason):
        _dispersed(**{key: value})
