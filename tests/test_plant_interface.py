"""The plant seam (mpc_docking.sim.interface): the native plant behind the Plant protocol, the
navigator and the closed loop reading only PlantTruth, and the plant selection settings.

No Basilisk needed (tests/test_basilisk*.py cover that backend)."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.typing import ArrayLike

from mpc_docking import load_scenario
from mpc_docking.cli import main
from mpc_docking.errors import MpcDockingError, ScenarioError
from mpc_docking.scenario import Scenario, scenario_from_dict
from mpc_docking.sim.flight.manager import run_closed_loop
from mpc_docking.sim.interface import Plant, PlantStep, PlantTruth, docking_errors_lvlh
from mpc_docking.sim.navigation import Navigator
from mpc_docking.sim.orbit import lvlh_angular_velocity, lvlh_basis
from mpc_docking.sim.plant import (
    TruthPlant,
    docking_errors,
    initial_truth_state,
    plant_parameters_from_scenario,
    relative_state,
    target_acceleration,
)
from mpc_docking.sim.plants import make_plant

ROOT = Path(__file__).resolve().parents[1]
SHORT = ROOT / "tests" / "data" / "short_docking.toml"
TUMBLING = ROOT / "scenarios" / "tumbling_target.toml"
ZERO3 = np.zeros(3)


def _scenario_dict(path: Path) -> dict[str, object]:
    import tomllib

    with path.open("rb") as fh:
        return tomllib.load(fh)


@pytest.fixture(scope="module")
def short() -> Scenario:
    return load_scenario(SHORT)


def test_native_truth_matches_its_eci_state(short: Scenario) -> None:
    """PlantTruth of the native plant = the plant's own ECI functions on its TruthState."""
    plant = TruthPlant(plant_parameters_from_scenario(short), initial_truth_state(short))
    p = plant.params
    rng = np.random.default_rng(3)
    for _ in range(3):
        res = plant.step(rng.uniform(-0.1, 0.1, 3), rng.uniform(-1, 1, 3), 4.0)
        s, tr = res.state, res.truth
        assert tr is plant.truth and tr.t == s.t
        rho, rho_dot = relative_state(s, p)
        # rho of the truth is computed before the ECI rounding of r_S (ulp(7e6 m) ~ 1e-9 m)
        np.testing.assert_allclose(tr.rho_lvlh, rho, rtol=0, atol=2e-9)
        np.testing.assert_allclose(tr.rho_dot_lvlh, rho_dot, rtol=0, atol=2e-12)
        np.testing.assert_array_equal(tr.relative, res.relative)
        np.testing.assert_array_equal(tr.x_att_servicer, s.x_att_servicer)
        np.testing.assert_array_equal(tr.x_att_target, s.x_att_target)
        np.testing.assert_allclose(tr.lvlh_from_eci, lvlh_basis(s.r_target_eci, s.v_target_eci),
                                   rtol=0, atol=1e-15)
        np.testing.assert_allclose(
            tr.omega_lvlh, lvlh_angular_velocity(s.r_target_eci, s.v_target_eci,
                                                 target_acceleration(s, p)), rtol=1e-15)
        ep, ev = docking_errors(s, p)
        ep2, ev2 = docking_errors_lvlh(tr, p)
        np.testing.assert_allclose(ep2, ep, rtol=0, atol=2e-9)
        np.testing.assert_allclose(ev2, ev, rtol=0, atol=2e-12)


def test_reset_returns_to_the_initial_state(short: Scenario) -> None:
    plant: Plant = make_plant(short)
    t0 = plant.truth
    for _ in range(2):
        plant.step(np.array([0.1, 0.0, 0.0]), np.array([0.0, 0.5, 0.0]), 4.0)
    assert plant.truth.t == 8.0
    back = plant.reset()
    assert back is plant.truth and back.t == 0.0
    np.testing.assert_array_equal(back.relative, t0.relative)
    np.testing.assert_array_equal(back.x_att_target, t0.x_att_target)
    again: PlantStep = plant.step(np.array([0.1, 0.0, 0.0]), ZERO3, 4.0)
    fresh = make_plant(short).step(np.array([0.1, 0.0, 0.0]), ZERO3, 4.0)
    np.testing.assert_array_equal(again.truth.relative, fresh.truth.relative)


@settings(max_examples=20, deadline=None)
@given(angle=st.floats(-3.0, 3.0), axis=st.sampled_from([0, 1, 2]),
       frame=st.sampled_from(["inertial", "lvlh"]))
def test_navigator_reads_only_the_truth(angle: float, axis: int, frame: str) -> None:
    """Perfect navigation = the relative state and the attitudes of the truth, re-expressed
    in the model's frame with the truth's LVLH frame (checked against a direct rotation)."""
    from scipy.spatial.transform import Rotation

    rv = np.zeros(3)
    rv[axis] = angle
    q = Rotation.from_rotvec(rv).as_quat()
    C = Rotation.from_rotvec([0.0, 0.0, 0.3]).as_matrix()
    omega = np.array([0.0, 1e-6, 1.1e-3])
    w = np.array([0.01, -0.02, 0.03])
    tr = PlantTruth(t=5.0, rho_lvlh=[1.0, -2.0, 3.0], rho_dot_lvlh=[0.1, 0.2, -0.3],
                    x_att_servicer=[*w, *q], x_att_target=[*(-w), *q], lvlh_from_eci=C,
                    omega_lvlh=omega)
    est = Navigator(frame).estimate(tr)  # type: ignore[arg-type]
    assert est.t == 5.0
    np.testing.assert_array_equal(est.x, tr.relative)
    if frame == "inertial":
        np.testing.assert_array_equal(est.xa_servicer, tr.x_att_servicer)
    else:
        R = C @ Rotation.from_quat(q).as_matrix()
        np.testing.assert_allclose(Rotation.from_quat(est.xa_servicer[3:]).as_matrix(), R,
                                   atol=1e-12)
        np.testing.assert_allclose(est.xa_servicer[:3], w - R.T @ omega, atol=1e-15)


def test_truth_arrays_are_validated_and_read_only() -> None:
    good = dict(t=0.0, rho_lvlh=np.zeros(3), rho_dot_lvlh=np.zeros(3),
                x_att_servicer=[0, 0, 0, 0, 0, 0, 1.0], x_att_target=[0, 0, 0, 0, 0, 0, 1.0],
                lvlh_from_eci=np.eye(3), omega_lvlh=np.zeros(3))
    tr = PlantTruth(**good)  # type: ignore[arg-type]
    with pytest.raises(ValueError):
        tr.rho_lvlh[0] = 1.0
    with pytest.raises(ValueError, match="shape"):
        PlantTruth(**(good | {"lvlh_from_eci": np.eye(2)}))  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="finite"):
        PlantTruth(**(good | {"rho_lvlh": [np.nan, 0, 0]}))  # type: ignore[arg-type]


class _CountingPlant:
    """A Plant wrapping the native one that counts its steps (any protocol plant works)."""

    def __init__(self, inner: TruthPlant) -> None:
        self.inner, self.steps = inner, 0

    @property
    def params(self):  # type: ignore[no-untyped-def]
        return self.inner.params

    @property
    def truth(self) -> PlantTruth:
        return self.inner.truth

    def reset(self) -> PlantTruth:
        return self.inner.reset()

    def step(self, force_lvlh_cmd: ArrayLike, torque_body_cmd: ArrayLike,
             dt: float) -> PlantStep:
        self.steps += 1
        return self.inner.step(force_lvlh_cmd, torque_body_cmd, dt)


@pytest.mark.slow
def test_run_closed_loop_flies_the_injected_plant(short: Scenario) -> None:
    plant = _CountingPlant(TruthPlant(plant_parameters_from_scenario(short),
                                      initial_truth_state(short)))
    plant.step(np.array([0.1, 0.1, 0.1]), ZERO3, 4.0)  # the loop resets it first
    plant.steps = 0
    res = run_closed_loop(short, t_dock=200.0, plant=plant)
    assert res.summary.status == "docked", res.summary.reason
    assert plant.steps == res.summary.steps > 0
    assert res.summary.plant == "_CountingPlant"


def test_simulation_plant_setting_is_validated() -> None:
    data = _scenario_dict(SHORT)
    assert scenario_from_dict(data).simulation.plant == "native"
    assert scenario_from_dict(data | {"simulation": {"plant": "basilisk"}}
                              ).simulation.plant == "basilisk"
    with pytest.raises(ScenarioError, match=r"simulation\.plant.*one of native, basilisk"):
        scenario_from_dict(data | {"simulation": {"plant": "gmat"}})
    with pytest.raises(ScenarioError, match="unknown key"):
        scenario_from_dict(data | {"simulation": {"integrator": "rk4"}})
    dof3 = _scenario_dict(ROOT / "scenarios" / "bevilacqua2008_case1.toml")
    with pytest.raises(ScenarioError, match="dof = 6"):
        scenario_from_dict(dof3 | {"simulation": {"plant": "basilisk"}})


def test_make_plant_rejects_unknown_kinds(short: Scenario) -> None:
    with pytest.raises(MpcDockingError, match="unknown plant"):
        make_plant(short, "gmat")  # type: ignore[arg-type]


def test_plant_basilisk_without_basilisk_is_one_clear_error(
        monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str],
        tmp_path: Path) -> None:
    monkeypatch.setitem(sys.modules, "Basilisk", None)  # import Basilisk -> ImportError
    monkeypatch.setitem(sys.modules, "Basilisk.simulation", None)
    monkeypatch.setitem(sys.modules, "Basilisk.utilities", None)
    assert main(["run", str(SHORT), "--plant", "basilisk", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: --plant basilisk needs Basilisk") and "Traceback" not in err
    assert not (tmp_path / "o").exists()
    with pytest.raises(MpcDockingError, match=r"needs Basilisk: pip install --no-deps"):
        make_plant(load_scenario(SHORT), "basilisk")


_TOL_BASE = dict(duration_s=200.0, control_period_s=4.0, integration_step_s=0.1,
                 orbit_radius_m=7.071e6, orbit_speed_mps=7502.0, rho_max_m=6.0,
                 rho_dot_max_mps=0.05, rate_max_radps=0.04, accel_max_mps2=1.7e-3,
                 mean_motion_radps=1.06e-3)


def test_agreement_tolerance_terms_by_hand() -> None:
    from mpc_docking.sim.crossval import NATIVE_STEPS_PER_PERIOD, agreement_tolerances

    tol = agreement_tolerances(**_TOL_BASE)  # type: ignore[arg-type]
    t = tol.terms
    N, n_p, K = 2000, 50, NATIVE_STEPS_PER_PERIOD
    assert t["dp_basilisk_roundoff"] == pytest.approx(
        N * (np.spacing(7.071e6) + np.spacing(7502.0) * 200.0))
    assert t["dp_native_tolerance"] == pytest.approx(
        K * n_p * np.sqrt(3.0) * (2e-10 * 6.0 + 1e-12))
    assert t["rk4_relative"] == pytest.approx(200.0 * 0.04 * (0.04 * 0.1) ** 4 / 120.0)
    angle = tol.attitude_rad
    assert t["dp_turned_thrust"] == pytest.approx(angle * 1.7e-3 * 200.0**2 / 2.0)
    assert tol.position_m == pytest.approx(
        t["dp_basilisk_roundoff"] + t["dp_native_tolerance"] + 6.0 * t["rk4_relative"]
        + t["dp_turned_thrust"])


@settings(max_examples=30, deadline=None)
@given(scale=st.floats(1.5, 100.0),
       key=st.sampled_from(["duration_s", "rho_max_m", "rate_max_radps", "accel_max_mps2",
                            "rho_dot_max_mps"]))
def test_agreement_tolerances_grow_with_what_they_bound(scale: float, key: str) -> None:
    """Every tolerance is positive, finite and does not shrink when the duration or a
    magnitude grows; a longer RK4 step grows the truncation term as h^4 (and shrinks the
    round-off term: fewer steps)."""
    from mpc_docking.sim.crossval import agreement_tolerances

    base = agreement_tolerances(**_TOL_BASE)  # type: ignore[arg-type]
    grown = agreement_tolerances(**(_TOL_BASE | {key: _TOL_BASE[key] * scale}))  # type: ignore[arg-type]
    for name in ("position_m", "velocity_mps", "attitude_rad", "rate_radps"):
        a, b = getattr(base, name), getattr(grown, name)
        assert 0.0 < a < np.inf and 0.0 < b < np.inf
        assert b >= a * (1.0 - 1e-12), name
    longer = agreement_tolerances(**(_TOL_BASE | {"integration_step_s": 0.1 * scale}))  # type: ignore[arg-type]
    assert longer.terms["rk4_relative"] == pytest.approx(base.terms["rk4_relative"] * scale**4)
    assert longer.terms["dp_basilisk_roundoff"] < base.terms["dp_basilisk_roundoff"]


def test_plant_basilisk_on_a_dof3_rendezvous_is_refused(
        capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    case = ROOT / "scenarios" / "bevilacqua2008_case1.toml"
    assert main(["run", str(case), "--plant", "basilisk", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "dof-3 rendezvous" in err and "Traceback" not in err
    assert main(["crossval", str(case)]) == 2
    assert "dof-3" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()
