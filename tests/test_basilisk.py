"""The Basilisk truth plant (mpc_docking.sim.basilisk_plant) against the native plant.

Skipped when Basilisk (``pip install 'mpc-docking[basilisk]'``) is not installed.  The
plants are independent implementations of the same physics, so the same commands must give
the same truth to the worst-case bounds of mpc_docking.sim.crossval.agreement_tolerances
(integration and round-off errors only); a model difference (J2 left out) must not fit.
"""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

pytest.importorskip("Basilisk")

from mpc_docking import load_scenario
from mpc_docking.cli import main
from mpc_docking.errors import MpcDockingError
from mpc_docking.scenario import Scenario
from mpc_docking.sim.actuators import ActuatorErrors
from mpc_docking.sim.basilisk_plant import BasiliskPlant
from mpc_docking.sim.crossval import compare_open_loop
from mpc_docking.sim.flight.manager import run_closed_loop
from mpc_docking.sim.interface import Plant
from mpc_docking.sim.plant import TruthPlant, initial_truth_state, plant_parameters_from_scenario
from mpc_docking.sim.plants import make_plant

ROOT = Path(__file__).resolve().parents[1]
SHORT = ROOT / "tests" / "data" / "short_docking.toml"
ZERO3 = np.zeros(3)


@pytest.fixture(scope="module")
def short() -> Scenario:
    return load_scenario(SHORT)


def _commands(sc: Scenario, n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Random commands up to 1.5x the bounds (so the per-axis clipping acts too)."""
    rng = np.random.default_rng(seed)
    f = rng.uniform(-1.5, 1.5, (n, 3)) * sc.servicer.max_thrust_N
    m = rng.uniform(-1.5, 1.5, (n, 3)) * float(sc.servicer.max_torque_Nm or 0.0)
    return f, m


def _assert_within(a: object) -> None:
    assert a.within, a  # type: ignore[attr-defined]


def test_initial_truth_is_the_native_one(short: Scenario) -> None:
    nat, bsk = make_plant(short, "native"), make_plant(short, "basilisk")
    a, b = nat.truth, bsk.truth
    np.testing.assert_allclose(b.relative, a.relative, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(b.x_att_target, a.x_att_target)
    np.testing.assert_array_equal(b.lvlh_from_eci, a.lvlh_from_eci)


@pytest.mark.parametrize("j2, gravity_gradient", [(False, False), (False, True), (True, True)])
def test_same_commands_agree_over_the_whole_maneuver(short: Scenario, j2: bool,
                                                      gravity_gradient: bool) -> None:
    """With the gravity gradient on, Basilisk's GravityGradientEffector on both hubs against
    the native kernel's torque: the same derived tolerances (the torque adds no time scale
    faster than the tumble: its libration frequency is ~n)."""
    sc = replace(short, orbit=replace(short.orbit, j2=j2, gravity_gradient=gravity_gradient))
    n = int(sc.maneuver.tf_max_s / sc.mpc.control_period_s)
    f, m = _commands(sc, n, seed=1)
    _assert_within(compare_open_loop(sc, f, m, sc.mpc.control_period_s))


@settings(max_examples=5, deadline=None)
@given(rate=st.tuples(*[st.floats(-0.1, 0.1)] * 3),
       rho0=st.tuples(st.floats(-8.0, 8.0), st.floats(-8.0, -3.0), st.floats(-3.0, 3.0)),
       seed=st.integers(0, 2**16), step=st.sampled_from([0.05, 0.1, 0.4]))
def test_agreement_across_initial_states_and_steps(
        rate: tuple[float, float, float], rho0: tuple[float, float, float], seed: int,
        step: float) -> None:
    """Dispersed target rates (up to 0.17 rad/s), servicer positions, commands and RK4 steps
    (12 periods of 4 s each)."""
    base = load_scenario(SHORT)
    assert base.target.body is not None
    sc = replace(base, servicer=replace(base.servicer, position_lvlh_m=rho0),
                 target=replace(base.target, body=replace(base.target.body,
                                                          rate_body_radps=rate)))
    f, m = _commands(sc, 12, seed)
    a = compare_open_loop(sc, f, m, sc.mpc.control_period_s,
                          basilisk_options={"integration_step_s": step})
    _assert_within(a)


def test_a_model_difference_does_not_fit_the_tolerance(short: Scenario) -> None:
    """J2 in the native plant only (0.2 mm after 200 s at 6 m): outside the worst-case
    bound (6e-5 m), far outside the estimated tolerance (~6e-7 m) and 1e4 times the
    observed agreement (~1e-8 m)."""
    n = int(short.maneuver.tf_max_s / short.mpc.control_period_s)
    f, m = _commands(short, n, seed=2)
    with_j2 = replace(short, orbit=replace(short.orbit, j2=True))
    nat, bsk = make_plant(with_j2, "native"), make_plant(short, "basilisk")
    for fk, mk in zip(f, m, strict=True):
        a = nat.step(fk, mk, 4.0).truth
        b = bsk.step(fk, mk, 4.0).truth
    same = compare_open_loop(short, f, m, 4.0)
    assert same.within and same.estimated is not None
    diff = float(np.linalg.norm(a.rho_lvlh - b.rho_lvlh))
    assert diff > same.tolerances.position_m
    assert diff > 100.0 * same.estimated.position_m
    assert diff > 1e3 * same.position_m


def test_a_missing_gravity_gradient_does_not_fit_the_tolerance(short: Scenario) -> None:
    """The gravity gradient in the native plant only: the target's rates differ by
    7.5e-5 rad/s after 200 s (torque ~1e-3 N m on ~1000 kg m^2), 9000 times the worst-case rate
    bound (8e-9) and 5e7 times the estimated tolerance: the cross-validation sees the torque."""
    n = int(short.maneuver.tf_max_s / short.mpc.control_period_s)
    f, m = _commands(short, n, seed=3)
    on = replace(short, orbit=replace(short.orbit, gravity_gradient=True))
    off = replace(short, orbit=replace(short.orbit, gravity_gradient=False))
    nat, bsk = make_plant(on, "native"), make_plant(off, "basilisk")
    for fk, mk in zip(f, m, strict=True):
        a = nat.step(fk, mk, 4.0).truth
        b = bsk.step(fk, mk, 4.0).truth
    same = compare_open_loop(on, f, m, 4.0)
    assert same.within and same.estimated is not None
    diff = float(np.linalg.norm(a.x_att_target[:3] - b.x_att_target[:3]))
    assert diff > same.tolerances.rate_radps
    assert diff > 1e6 * same.estimated.rate_radps


def test_actuator_clipping_and_applied_values(short: Scenario) -> None:
    plant: Plant = make_plant(short, "basilisk")
    res = plant.step(np.array([1.0, -0.05, 0.0]), np.array([0.0, 0.0, -5.0]), 4.0)
    assert res.clipped
    np.testing.assert_allclose(res.torque_body_applied, [0.0, 0.0, -1.0])
    # initial servicer attitude is the identity and ECI = LVLH at t = 0
    np.testing.assert_allclose(res.force_body_applied, [0.1, -0.05, 0.0], atol=1e-15)
    small = plant.step(np.array([0.01, 0.0, 0.0]), ZERO3, 4.0)
    assert not small.clipped
    assert small.truth.t == 8.0


def test_minimum_separation_is_dense_over_the_step(short: Scenario) -> None:
    """A fly-by whose closest approach (~3 m, near t = 10 s) lies inside the step [8, 12] s: the
    minimum is below both ends and equals the native plant's dense minimum."""
    sc = replace(short, servicer=replace(short.servicer, position_lvlh_m=(3.0, -6.0, 0.0),
                                         velocity_lvlh_mps=(0.0, 0.6, 0.0)))
    nat, bsk = make_plant(sc, "native"), make_plant(sc, "basilisk")
    ends = [float(np.linalg.norm(bsk.truth.rho_lvlh))]
    seps = []
    for _ in range(4):
        rn, rb = nat.step(ZERO3, ZERO3, 4.0), bsk.step(ZERO3, ZERO3, 4.0)
        assert rb.min_separation_m == pytest.approx(rn.min_separation_m, abs=1e-7)
        ends.append(float(np.linalg.norm(rb.truth.rho_lvlh)))
        seps.append(rb.min_separation_m)
    assert seps[2] < min(ends[2], ends[3]) - 0.1
    assert 3.0 <= seps[2] <= 3.1  # HCW drift over 10 s from x = 3 m moves it ~6 cm


def test_step_length_must_be_a_multiple_of_the_rk4_step(short: Scenario) -> None:
    plant = BasiliskPlant(plant_parameters_from_scenario(short), initial_truth_state(short),
                          integration_step_s=0.3)
    plant.step(ZERO3, ZERO3, 4.0)
    assert plant.integration_step_s == 0.25  # 4 s / 16: 14 and 15 steps are not whole ns
    with pytest.raises(ValueError, match="multiple"):
        plant.step(ZERO3, ZERO3, 0.1)
    plant.reset()
    plant.step(ZERO3, ZERO3, 8.0)  # 32 RK4 steps
    assert plant.truth.t == 8.0


def test_attitude_held_mode_is_refused() -> None:
    sc = load_scenario(ROOT / "scenarios" / "bevilacqua2008_case1.toml")
    with pytest.raises(MpcDockingError, match="dof-6"):
        BasiliskPlant(plant_parameters_from_scenario(sc), initial_truth_state(sc))


@pytest.mark.slow
def test_closed_loop_docks_in_basilisk_as_in_the_native_plant(short: Scenario) -> None:
    runs = {kind: run_closed_loop(replace(short, simulation=replace(short.simulation,
                                                                    plant=kind)),
                                  t_dock=200.0, mode="synchronized")
            for kind in ("native", "basilisk")}
    n, b = runs["native"].summary, runs["basilisk"].summary
    assert b.plant == "basilisk" and n.plant == "native"
    assert b.status == n.status == "docked", b.reason
    cap = short.capture
    assert b.docking_position_error_m <= cap.position_tol_m
    assert b.docking_velocity_error_mps <= cap.velocity_tol_mps
    assert b.attitude_error_deg <= cap.attitude_tol_deg
    assert b.rate_error_degps <= cap.rate_tol_degps
    assert b.t_capture_s == n.t_capture_s and b.steps == n.steps


@pytest.mark.slow
def test_cli_run_with_the_basilisk_plant_writes_the_same_outputs(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out_n, out_b = tmp_path / "native", tmp_path / "basilisk"
    assert main(["run", str(SHORT), "--out", str(out_n)]) == 0
    assert main(["run", str(SHORT), "--plant", "basilisk", "--out", str(out_b)]) == 0
    assert "plant basilisk" in capsys.readouterr().out
    assert sorted(p.name for p in out_b.iterdir()) == sorted(p.name for p in out_n.iterdir())
    sb = json.loads((out_b / "summary.json").read_text())
    sn = json.loads((out_n / "summary.json").read_text())
    assert sb["plant"] == "basilisk" and sn["plant"] == "native"
    assert sb["status"] == sn["status"] == "docked"
    assert set(sb) == set(sn)
    assert (out_b / "report.pdf").stat().st_size > 10_000


def test_thruster_errors_act_in_basilisk_as_in_the_native_plant(short: Scenario) -> None:
    """A campaign's actuator errors (scale, misalignment, an axis failing part-way) are the
    plants' one actuator model: Basilisk applies the native plant's body force, before and
    after the failure."""
    errors = ActuatorErrors(thrust_scale=(0.97, 1.02, 1.0),
                            misalignment_rotvec_rad=(0.01, -0.02, 0.005), failed_axis=0,
                            failure_time_s=4.0, failure_remaining_fraction=0.2)
    params = replace(plant_parameters_from_scenario(short), actuator_errors=errors)
    nat = TruthPlant(params, initial_truth_state(short))
    bsk = BasiliskPlant(params, initial_truth_state(short))
    for _ in range(3):  # t = 0 (healthy), 4 and 8 s (axis 0 at 20 %)
        cmd = np.array([0.08, -0.03, 0.02])
        a, b = nat.step(cmd, ZERO3, 4.0), bsk.step(cmd, ZERO3, 4.0)
        np.testing.assert_allclose(b.force_body_applied, a.force_body_applied, rtol=1e-9,
                                   atol=1e-12)
    assert abs(a.force_body_applied[0]) < 0.3 * 0.08


@pytest.mark.slow
def test_crossval_command_flies_the_gravity_gradient_in_both_plants(
        capsys: pytest.CaptureFixture[str]) -> None:
    """``mpc-docking crossval`` on the short docking (gravity gradient on by default): both
    closed loops reach the docking points, the plants agree within the derived tolerances,
    and the output says which torques both flew."""
    assert load_scenario(SHORT).orbit.gravity_gradient
    assert main(["crossval", "--mode", "point", str(SHORT)]) == 0
    out = capsys.readouterr().out
    assert "gravity-gradient torque on" in out
    assert "agreement within tolerance" in out
