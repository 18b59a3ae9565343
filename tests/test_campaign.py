"""Campaign building blocks: the [dispersions] table, the seeded draws, the thruster errors
of the truth plant, the Wilson interval, the envelope's bound, controller reuse."""

from __future__ import annotations

import dataclasses
import math
import tomllib
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from mpc_docking.campaign.dispersions import draw_run
from mpc_docking.campaign.envelope import (
    body_point_acceleration,
    cell_scenario,
    check_grid,
    grid_cells,
    parse_grid_axis,
    physical_bound,
)
from mpc_docking.campaign.results import wilson_interval
from mpc_docking.errors import MpcDockingError, ScenarioError
from mpc_docking.scenario import Dispersions, Scenario, load_scenario, scenario_from_dict
from mpc_docking.sim.actuators import ActuatorErrors
from mpc_docking.sim.plant import TruthPlant, initial_truth_state, plant_parameters_from_scenario

DATA = Path(__file__).parent / "data"
SHORT = DATA / "campaign_short.toml"
ROOT = Path(__file__).parents[1]


def _raw(path: Path = SHORT) -> dict[str, Any]:
    return tomllib.loads(path.read_text())


@pytest.fixture(scope="module")
def short() -> Scenario:
    return load_scenario(SHORT)


# --------------------------------------------------------------------------------------
# [dispersions]


def test_shipped_scenarios_dispersions_load() -> None:
    scn = load_scenario(ROOT / "scenarios" / "tumbling_target.toml")
    assert scn.dispersions is not None and scn.dispersions.navigation_noise
    assert load_scenario(SHORT).dispersions is not None
    assert load_scenario(DATA / "short_docking.toml").dispersions is None


@pytest.mark.parametrize(("key", "value", "words"), [
    ("position_sigma_m", -0.1, "non-negative"),
    ("position_sigma_m", 2.0, "keep-out"),
    ("velocity_sigma_mps", "fast", "must be a number"),
    ("mass_error_pct", 40.0, "below"),
    ("inertia_error_pct", 34.0, "second moment"),
    ("target_attitude_sigma_deg", 40.0, "small rotation"),
    ("navigation_noise", 1, "true or false"),
    ("navigation_scale", [2.0, 1.0], "lo <= hi"),
    ("navigation_scale", [1.0], "list of 2"),
    ("axis_failure_probability", 1.5, "at most 1"),
    ("axis_failure_remaining", [0.5, 1.5], "[0, 1]"),
    ("axis_failure_window_s", [50.0, 500.0], "tf_max_s"),
    ("thrust_scale_sigma_pct", math.inf, "finite"),
    ("no_such_field", 1.0, "unknown key"),
])
def test_bad_dispersion_field_gives_one_clear_error(key: str, value: object,
                                                    words: str) -> None:
    data = _raw()
    data["dispersions"][key] = value
    with pytest.raises(ScenarioError) as err:
        scenario_from_dict(data)
    text = str(err.value)
    assert f"dispersions.{key}" in text and words in text


def test_dof3_scenario_rejects_attitude_dispersions() -> None:
    data = _raw(ROOT / "scenarios" / "bevilacqua2008_case1.toml")
    data["dispersions"] = {"position_sigma_m": 1.0}
    assert scenario_from_dict(data).dispersions == Dispersions(position_sigma_m=1.0)
    data["dispersions"] = {"target_rate_sigma_degps": 0.1}
    with pytest.raises(ScenarioError, match=r"dispersions\.target_rate_sigma_degps.*dof = 3"):
        scenario_from_dict(data)


# --------------------------------------------------------------------------------------
# draws


def test_draw_depends_only_on_seed_and_index(short: Scenario) -> None:
    a, b = draw_run(short, 5, 3), draw_run(short, 5, 3)
    assert a.values == b.values and a.scenario == b.scenario
    assert a.actuator_errors == b.actuator_errors
    assert draw_run(short, 5, 4).values != a.values
    assert draw_run(short, 6, 3).values != a.values


def test_zero_dispersions_fly_the_nominal_truth(short: Scenario) -> None:
    nominal = dataclasses.replace(short, dispersions=Dispersions())
    d = draw_run(nominal, 1, 2)
    s, t = d.scenario.servicer, d.scenario.target
    assert s.position_lvlh_m == short.servicer.position_lvlh_m
    assert s.mass_kg == short.servicer.mass_kg
    assert t.body is not None and short.target.body is not None
    np.testing.assert_allclose(t.body.quaternion, short.target.body.quaternion, atol=1e-15)
    np.testing.assert_allclose(t.body.inertia_kgm2, short.target.body.inertia_kgm2, rtol=1e-15)
    assert d.actuator_errors.ideal and not d.navigation_noise


def test_draw_values_describe_the_truth(short: Scenario) -> None:
    d = draw_run(short, 0, 11)
    v, s, t = d.values, d.scenario.servicer, d.scenario.target
    np.testing.assert_allclose(np.subtract(s.position_lvlh_m, short.servicer.position_lvlh_m),
                               [v["dpos_x_m"], v["dpos_y_m"], v["dpos_z_m"]], atol=1e-15)
    assert t.body is not None and short.target.body is not None
    angle = (Rotation.from_quat(short.target.body.quaternion).inv()
             * Rotation.from_quat(t.body.quaternion)).magnitude()
    assert math.degrees(angle) == pytest.approx(v["target_att_deg"], rel=1e-9)
    assert v["mass_kg"] == s.mass_kg
    assert d.scenario.navigation.seed == v["nav_seed"]
    assert d.plant_parameters().actuator_errors == d.actuator_errors
    assert d.plant_parameters().mass_kg == s.mass_kg


@given(st.integers(0, 2**32 - 1), st.integers(0, 10**6),
       st.floats(0.0, 33.0), st.lists(st.floats(1.0, 3000.0), min_size=3, max_size=3))
def test_inertia_draws_are_physical_bodies(seed: int, index: int, pct: float,
                                           moments: list[float]) -> None:
    """Dispersed second moments keep the triangle inequality; a body on its bound (a flat
    plate such as the tumbling target's [1000, 2000, 1000]) stays on it."""
    s = sorted(moments)
    if s[0] + s[1] < s[2]:
        moments = [s[0], s[1], s[0] + s[1]]
    data = _raw()
    data["target"]["inertia_kgm2"] = moments
    data["dispersions"]["inertia_error_pct"] = pct
    scn = scenario_from_dict(data)
    body = draw_run(scn, seed, index).scenario.target.body
    assert body is not None
    j = sorted(body.inertia_kgm2)
    assert min(j) > 0.0 and j[0] + j[1] >= j[2] * (1.0 - 1e-12)
    if moments[2] == moments[0] + moments[1]:
        jj = body.inertia_kgm2
        assert jj[2] == pytest.approx(jj[0] + jj[1], rel=1e-12)


# --------------------------------------------------------------------------------------
# thruster errors of the truth plant


def _plant(scn: Scenario, errors: ActuatorErrors) -> TruthPlant:
    params = dataclasses.replace(plant_parameters_from_scenario(scn), actuator_errors=errors)
    return TruthPlant(params, initial_truth_state(scn))


def test_actuator_errors_validation() -> None:
    with pytest.raises(ValueError, match="failed_axis"):
        ActuatorErrors(failed_axis=3)
    with pytest.raises(ValueError, match="failure_remaining_fraction"):
        ActuatorErrors(failure_remaining_fraction=1.5)
    with pytest.raises(ValueError, match="thrust_scale"):
        ActuatorErrors(thrust_scale=(1.0, -0.1, 1.0))
    assert ActuatorErrors().ideal


def test_thrust_scale_and_misalignment_equal_an_ideal_plant_given_the_produced_force(
        short: Scenario) -> None:
    """Metamorphic: a plant with thruster errors, commanded f, flies exactly as the ideal
    plant commanded the force the errors produce (servicer body = LVLH at t = 0, forces
    well inside the box, one step)."""
    f = np.array([0.03, -0.02, 0.01])
    rv = np.radians([0.5, -0.3, 0.2])
    err = ActuatorErrors(thrust_scale=(0.9, 1.05, 1.0), misalignment_rotvec_rad=tuple(rv))
    faulty = _plant(short, err).step(f, np.zeros(3), 4.0)
    produced = Rotation.from_rotvec(rv).apply(np.array([0.9, 1.05, 1.0]) * f)
    np.testing.assert_allclose(faulty.force_body_applied, produced, rtol=1e-14)
    ideal = _plant(short, ActuatorErrors()).step(produced, np.zeros(3), 4.0)
    np.testing.assert_allclose(faulty.state.to_vector(), ideal.state.to_vector(), rtol=0,
                               atol=1e-9)
    np.testing.assert_allclose(faulty.relative, ideal.relative, rtol=0, atol=1e-12)


def test_axis_failure_acts_from_its_time_on(short: Scenario) -> None:
    err = ActuatorErrors(failed_axis=0, failure_time_s=4.0, failure_remaining_fraction=0.25)
    plant = _plant(short, err)
    f = np.array([0.05, 0.0, 0.0])
    first = plant.step(f, np.zeros(3), 4.0)  # starts at t = 0: before the failure
    assert first.force_body_applied[0] == pytest.approx(0.05, rel=1e-14)
    # at t = 4 the (slightly turned) servicer body still has x along LVLH x to ~1e-3
    second = plant.step(f, np.zeros(3), 4.0)
    body_cmd = second.force_body_applied[0] / 0.25
    assert body_cmd == pytest.approx(0.05, rel=1e-2)
    assert abs(second.force_body_applied[0]) < 0.26 * 0.05


# --------------------------------------------------------------------------------------
# Wilson interval


@pytest.mark.parametrize(("k", "n", "lo", "hi"), [
    # Newcombe, R. G. (1998), Statistics in Medicine 17, 857-872, Table I, method 3 (score)
    (81, 263, 0.2553, 0.3662),
    (15, 148, 0.0624, 0.1605),
    (0, 20, 0.0, 0.1611),
    (1, 29, 0.0061, 0.1718),
])
def test_wilson_interval_matches_newcombe_1998(k: int, n: int, lo: float, hi: float) -> None:
    a, b = wilson_interval(k, n)
    assert a == pytest.approx(lo, abs=5e-5) and b == pytest.approx(hi, abs=5e-5)


def test_wilson_interval_edges() -> None:
    z2 = 1.959963984540054**2
    assert wilson_interval(0, 20)[1] == pytest.approx(z2 / (20 + z2), rel=1e-12)
    lo, hi = wilson_interval(10, 10)
    assert hi == pytest.approx(1.0, abs=1e-15) and lo == pytest.approx(10 / (10 + z2), rel=1e-12)
    assert wilson_interval(0, 0) == (0.0, 1.0)
    with pytest.raises(ValueError):
        wilson_interval(3, 2)


# --------------------------------------------------------------------------------------
# envelope


def test_grid_parsing_and_cells(short: Scenario) -> None:
    axes = (parse_grid_axis("rate=1:3:3"), parse_grid_axis("thrust=0.05:0.1:2"))
    check_grid(axes, short)
    cells = grid_cells(axes)
    assert cells == [(1.0, 0.05), (1.0, 0.1), (2.0, 0.05), (2.0, 0.1), (3.0, 0.05), (3.0, 0.1)]
    scn = cell_scenario(short, axes, 3)
    assert scn.target.body is not None
    assert math.degrees(float(np.linalg.norm(scn.target.body.rate_body_radps))) == \
        pytest.approx(2.0, rel=1e-12)
    assert scn.servicer.max_thrust_N == 0.1
    for bad in ("spin=1:2:3", "rate=2:1:3", "rate=1:2", "rate=a:2:3", "rate=1:2:1"):
        with pytest.raises(MpcDockingError, match="--grid"):
            parse_grid_axis(bad)
    with pytest.raises(MpcDockingError, match="repeat"):
        check_grid((axes[0], axes[0]), short)
    # the envelope grid: rate x thrust x range (the range folded into the map, drawn beside)
    three = (*axes, parse_grid_axis(f"range={short.keepout_radius_m + 5:g}:40:2"))
    check_grid(three, short)
    assert len(grid_cells(three)) == 12
    assert np.linalg.norm(cell_scenario(short, three, 11).servicer.position_lvlh_m) == \
        pytest.approx(40.0, rel=1e-12)


def test_body_point_acceleration_closed_forms() -> None:
    J = np.array([1000.0, 2000.0, 1000.0])
    r = np.array([0.0, 1.01, 0.0])
    # pure spin about a principal axis perpendicular to r: centripetal w^2 |r|, no w_dot
    a = body_point_acceleration(np.array([0.0, 0.0, 0.05]), J, r)
    np.testing.assert_allclose(a, [0.0, -0.05**2 * 1.01, 0.0], atol=1e-15)
    # spin about the axis through r: no acceleration
    np.testing.assert_allclose(body_point_acceleration(np.array([0.0, 0.05, 0.0]), J, r), 0.0,
                               atol=1e-15)


def test_physical_bound_of_the_tumbling_target(short: Scenario) -> None:
    """Axisymmetric target (J1 = J3), port on the symmetry axis: the spin and the size of
    the transverse rate are constant in the torque-free motion, so |a(d_T)| is too and the
    maximum over [0, tf_max] is its value at t = 0."""
    b = physical_bound(short)
    assert short.target.body is not None
    w = np.asarray(short.target.body.rate_body_radps)
    a0 = np.linalg.norm(body_point_acceleration(w, np.array([1000.0, 2000.0, 1000.0]),
                                                np.array([0.0, 1.01, 0.0])))
    assert b.port_coeff_mps2_per_radps2 * float(w @ w) == pytest.approx(a0, rel=1e-6)
    assert b.com_coeff_mps2_per_radps2 == pytest.approx(2.0 * b.port_coeff_mps2_per_radps2,
                                                        rel=1e-12)
    assert b.authority_mps2 == pytest.approx(1e-3)
    w_max = math.radians(b.max_rate_degps(b.authority_mps2))
    assert b.port_coeff_mps2_per_radps2 * w_max**2 == pytest.approx(1e-3, rel=1e-12)


def test_an_envelope_over_the_start_range_shows_the_range(short: Scenario) -> None:
    """A thrust x range grid: beside the bound's map (range averaged in: its markers were
    drawn over each other) a panel of the success over the start range itself (the range
    axis was never shown)."""
    import dataclasses as dc

    from mpc_docking.report.campaign import _envelope_figure

    axes = (parse_grid_axis("thrust=0.05:0.1:2"), parse_grid_axis("range=4:8:3"))
    n = len(grid_cells(axes))
    cols = {"status": ["docked", "safe_hold"] * (n // 2), "cell": list(range(n))}
    summary = {"physical_bound": dc.asdict(physical_bound(short)), "success_status": "docked",
               "grid_cells": {"names": [a.name for a in axes],
                              "values": [list(c) for c in grid_cells(axes)]}}
    fig = _envelope_figure(cols, summary, short)
    panels = [a for a in fig.axes if a.get_label() != "<colorbar>"]
    assert len(panels) == 2 and panels[1].get_ylabel() == "start range [m]"
    np.testing.assert_allclose(sorted(set(panels[1].collections[0].get_offsets()[:, 1])),
                               [4.0, 6.0, 8.0])
    # the bound's map: one marker per thrust, its success averaged over the three ranges
    averaged = np.asarray(panels[0].collections[0].get_array())
    np.testing.assert_allclose(sorted(averaged), [1.0 / 3.0, 2.0 / 3.0])


# --------------------------------------------------------------------------------------
# the command's input checks (nothing is flown)


@pytest.mark.parametrize(("extra", "words"), [
    (["--runs", "0"], "at least 1"),
    (["--runs", "2", "--workers", "0"], "at least 1"),
    (["--runs", "2", "--grid", "spin=1:2:2"], "--grid must be NAME=LO:HI:COUNT"),
    (["--runs", "2", "--grid", "rate=1:2:2", "--grid", "rate=1:3:2"], "repeat"),
    (["--runs", "2", "--only", "5"], "--only must lie in [0, 1]"),
    (["--runs", "2", "--time-budget", "0"], "positive number of seconds"),
])
def test_campaign_command_rejects_bad_arguments(
        extra: list[str], words: str, tmp_path: Path,
        capsys: pytest.CaptureFixture[str]) -> None:
    from mpc_docking.cli import main

    code = main(["campaign", str(SHORT), "--out", str(tmp_path / "c"), *extra])
    err = capsys.readouterr().err
    assert code == 2 and "error: " in err and words in err, err
    assert not (tmp_path / "c").exists()


def test_campaign_command_needs_a_docking_scenario(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from mpc_docking.cli import main

    code = main(["campaign", str(ROOT / "scenarios" / "bevilacqua2008_case1.toml"), "--runs",
                 "1", "--out", str(tmp_path / "c")])
    assert code == 2 and "dof-6" in capsys.readouterr().err


# --------------------------------------------------------------------------------------
# the Parquet store and the summary (rows made up, nothing flown)


def test_store_summary_with_failed_runs(short: Scenario, tmp_path: Path) -> None:
    """A chunk of failed runs (status error, NaN figures, no steps) and one of made-up
    docked runs: every index read back once, strict JSON, the Wilson interval of 2/3."""
    import json

    from mpc_docking.campaign.results import ResultStore, campaign_summary, json_safe
    from mpc_docking.campaign.runner import result_row
    from mpc_docking.campaign.spec import CampaignSpec

    spec = CampaignSpec(short, SHORT.read_text(), str(SHORT), runs=3, seed=1,
                        mode="synchronized")
    store = ResultStore(tmp_path)
    store.prepare(spec.identity(), spec.scenario_text)
    err = result_row(spec, draw_run(short, 1, 0), 0, None, "RuntimeError: boom", math.nan)
    store.write_part([err])
    good = []
    for i in (1, 2):
        row = result_row(spec, draw_run(short, 1, i), 0, None, "", 1.0)
        row |= {"status": "docked", "docking_position_error_m": 0.001 * i,
                "solve_times_ms": [1.0, 2.0, 3.0], "solve_time_p99_ms": 3.0}
        good.append(row)
    store.write_part(good)
    assert store.finished_indices() == {0, 1, 2}
    table = store.table()
    assert table is not None and table["index"].to_pylist() == [0, 1, 2]
    s = campaign_summary(table, total=3, identity=spec.identity(),
                         capture=dataclasses.asdict(short.capture), commands={0: "again"})
    json.dumps(s, allow_nan=False)  # strict JSON (NaN and inf became null)
    assert s["successes"] == 2 and s["errors"] == 1
    assert s["status_counts"] == {"docked": 2, "error": 1}
    assert s["success_rate_ci95"] == json_safe(list(wilson_interval(2, 3)))
    assert s["worst_runs"][0]["index"] == 0 and s["worst_runs"][0]["command"] == "again"
    assert s["solve_time_p99_all_steps_ms"] == pytest.approx(np.percentile([1, 2, 3] * 2, 99))
    # resuming with other arguments is refused, naming the difference
    from mpc_docking.campaign.results import CampaignMismatch

    other = dataclasses.replace(spec, seed=2)
    with pytest.raises(CampaignMismatch, match="seed: saved 1, now 2"):
        ResultStore(tmp_path).prepare(other.identity(), spec.scenario_text)


def test_the_summary_counts_the_code_versions_of_its_rows() -> None:
    """Rows flown by different code (a resumed campaign) are counted per version; rows from
    before the code column are counted as unrecorded (the store promotes the column)."""
    import pyarrow as pa

    from mpc_docking.campaign.results import campaign_summary

    n = 4
    base = {"index": list(range(n)), "seed": [0] * n, "status": ["docked"] * n,
            "reason": [""] * n, "solve_times_ms": [[1.0]] * n}
    table = pa.table({**base, "code": ["0.1 (git a)", "0.1 (git a)", "0.1 (git b)", None]})
    s = campaign_summary(table, total=n, identity={"mode": "point"},
                         capture={"position_tol_m": 0.01, "velocity_tol_mps": 0.001,
                                  "attitude_tol_deg": 2.0, "rate_tol_degps": 0.1},
                         commands={})
    assert s["code_versions"]["0.1 (git a)"] == 2 and s["code_versions"]["0.1 (git b)"] == 1
    assert sum(s["code_versions"].values()) == n
    assert any(k.startswith("unrecorded") for k in s["code_versions"])


def test_a_point_mode_campaign_succeeds_with_point_reached() -> None:
    """Point mode's terminal condition is the docking points only: its runs succeed with
    ``point_reached`` (a point campaign counted ``docked`` and could never succeed), a
    synchronized campaign's with ``docked``."""
    import pyarrow as pa

    from mpc_docking.campaign.results import campaign_summary

    statuses = ["point_reached", "point_reached", "docked", "safe_hold"]
    n = len(statuses)
    table = pa.table({"index": list(range(n)), "seed": [0] * n, "status": statuses,
                      "reason": [""] * n, "solve_times_ms": [[1.0]] * n})
    capture = {"position_tol_m": 0.01, "velocity_tol_mps": 0.001, "attitude_tol_deg": 2.0,
               "rate_tol_degps": 0.1}
    point = campaign_summary(table, total=n, identity={"mode": "point"}, capture=capture,
                             commands={})
    assert point["success_status"] == "point_reached" and point["successes"] == 2
    sync = campaign_summary(table, total=n, identity={"mode": "synchronized"},
                            capture=capture, commands={})
    assert sync["success_status"] == "docked" and sync["successes"] == 1


def test_reasons_are_counted_by_kind_not_by_their_figures() -> None:
    """Two safe holds whose reasons differ only in their figures are one kind of reason (each
    run's numbers made every reason its own entry); the worst runs keep the full text."""
    import pyarrow as pa

    from mpc_docking.campaign.results import campaign_summary

    reasons = ["no capture at t_dock = 200 s (docking errors 0.0027 m, 2.4e-3 m/s)",
               "no capture at t_dock = 364 s (docking errors 0.011 m, 1.1e-3 m/s)", ""]
    statuses = ["safe_hold", "safe_hold", "docked"]
    table = pa.table({"index": [0, 1, 2], "seed": [0] * 3, "status": statuses,
                      "reason": reasons, "solve_times_ms": [[1.0]] * 3})
    s = campaign_summary(table, total=3, identity={"mode": "synchronized"}, commands={},
                         capture={"position_tol_m": 0.01, "velocity_tol_mps": 0.001,
                                  "attitude_tol_deg": 2.0, "rate_tol_degps": 0.1})
    assert s["reason_counts"] == {
        "safe_hold: no capture at t_dock = # s (docking errors # m, # m/s)": 2, "docked": 1}
    assert {w["reason"] for w in s["worst_runs"]} >= set(reasons[:2])


def test_the_summary_counts_the_filter_runs_nees_verdicts() -> None:
    """Rows of filter runs (finite observation_s) carry each filter's time-average verdict:
    the summary's navigation block counts consistent, optimistic and conservative runs per
    filter and both; rows without the filter (NaN) are not counted; the report's key
    result states the share against the >= 95 % requirement."""
    import pyarrow as pa

    from mpc_docking.campaign.results import campaign_summary
    from mpc_docking.report.campaign import acceptance_rows

    nan = math.nan
    base = {"index": list(range(5)), "seed": [0] * 5, "status": ["docked"] * 5,
            "reason": [""] * 5, "solve_times_ms": [[1.0]] * 5,
            "observation_s": [100.0, 120.0, 140.0, 160.0, nan],
            "nees_translation_consistent": [1.0, 1.0, 0.0, 1.0, nan],
            "nees_translation_optimistic": [0.0, 0.0, 1.0, 0.0, nan],
            "nees_translation_mean": [6.0, 5.5, 12.0, 6.2, nan],
            "nees_attitude_consistent": [1.0, 0.0, 1.0, 1.0, nan],
            "nees_attitude_optimistic": [0.0, 0.0, 0.0, 0.0, nan],
            "nees_attitude_mean": [8.0, 3.0, 7.5, 8.4, nan]}
    capture = {"position_tol_m": 0.01, "velocity_tol_mps": 0.001, "attitude_tol_deg": 2.0,
               "rate_tol_degps": 0.1}
    s = campaign_summary(pa.table(base), total=5, identity={"mode": "synchronized"},
                         capture=capture, commands={})
    nav = s["navigation"]
    assert nav["runs"] == 4 and nav["nees_both_consistent"] == 2
    assert nav["nees_both_consistent_fraction"] == pytest.approx(0.5)
    assert nav["nees_translation"] | {"mean": None} == {
        "tested": 4, "consistent": 3, "optimistic": 1, "conservative": 0, "mean": None}
    assert (nav["nees_attitude"]["conservative"], nav["nees_attitude"]["optimistic"]) == (1, 0)
    s |= {"command": ""}
    rows, _, _ = acceptance_rows(s)
    row = next(r for r in rows if r.label.startswith("Filter NEES"))
    assert row.state == "fail" and "2 / 4 = 50.0 %" in row.value
    plain = dict(base)
    plain["observation_s"] = [nan] * 5
    assert campaign_summary(pa.table(plain), total=5, identity={"mode": "synchronized"},
                            capture=capture, commands={})["navigation"] is None
