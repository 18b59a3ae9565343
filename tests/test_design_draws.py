"""The envelope's design draws (mpc_docking.campaign.design, scenarios/envelope.toml): each
run's nominal inside its ranges, the start geometry it claims (range, angle from the port
axis, a co-rotating velocity that is the body point's), seeded and independent of the error
stream, and nothing changed for a scenario without design ranges."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from mpc_docking.api import scenario_dict
from mpc_docking.campaign.design import design_nominal
from mpc_docking.campaign.spec import CampaignSpec
from mpc_docking.errors import ScenarioError
from mpc_docking.models.attitude import rotation_matrix
from mpc_docking.scenario import load_scenario, scenario_from_dict
from mpc_docking.sim.plant import TruthPlant, initial_truth_state, plant_parameters_from_scenario

ROOT = Path(__file__).resolve().parents[1]
ENVELOPE = load_scenario(ROOT / "scenarios" / "envelope.toml")
DEFAULT = load_scenario(ROOT / "scenarios" / "tumbling_target.toml")


def test_a_scenario_without_design_ranges_is_its_own_nominal() -> None:
    for i in range(5):
        nominal, values = design_nominal(DEFAULT, 0, i)
        assert nominal is DEFAULT and values == {}


@given(index=st.integers(0, 10_000), seed=st.integers(0, 2**31 - 1))
def test_every_draw_is_inside_its_ranges(index: int, seed: int) -> None:
    d = ENVELOPE.dispersions
    assert d is not None
    nominal, v = design_nominal(ENVELOPE, seed, index)
    assert design_nominal(ENVELOPE, seed, index)[1] == v  # seeded
    s, t = nominal.servicer, nominal.target
    assert t.body is not None
    assert d.start_range_m[0] <= v["design_range_m"] <= d.start_range_m[1]
    assert np.linalg.norm(s.position_lvlh_m) == pytest.approx(v["design_range_m"], rel=1e-12)
    assert d.start_off_axis_deg[0] <= v["design_off_axis_deg"] <= d.start_off_axis_deg[1]
    assert d.target_rate_degps[0] <= v["design_rate_degps"] <= d.target_rate_degps[1]
    assert math.degrees(float(np.linalg.norm(t.body.rate_body_radps))) == pytest.approx(
        v["design_rate_degps"], rel=1e-12)
    assert d.max_thrust_N[0] <= s.max_thrust_N <= d.max_thrust_N[1]
    assert s.max_torque_Nm is not None
    assert d.max_torque_Nm[0] <= s.max_torque_Nm <= d.max_torque_Nm[1]
    J = np.asarray(t.body.inertia_kgm2)
    S = 0.5 * (J.sum() - 2.0 * J)  # second moments: inside the range, so J is physical
    lo, hi = d.target_second_moments_kgm2
    assert np.all(S >= lo - 1e-9 * hi) and np.all(S <= hi * (1 + 1e-12))
    assert np.all(J.sum() - 2.0 * J >= 0.0)  # triangle inequality
    assert v["design_co_rotating"] in (0.0, 1.0)
    if v["design_co_rotating"] == 0.0:
        assert s.velocity_lvlh_mps == (0.0, 0.0, 0.0)


@pytest.mark.parametrize("index", range(6))
def test_the_start_geometry_is_the_ports(index: int) -> None:
    """The start direction makes the drawn angle with the target's port axis at t = 0,
    and a co-rotating start moves as the point of the target's body it starts at: the
    truth plant's target attitude a short time later carries that point to
    ``rho + rho_dot dt`` (to O(dt^2)), in LVLH."""
    nominal, v = design_nominal(ENVELOPE, 3, index)
    params = plant_parameters_from_scenario(nominal)
    plant = TruthPlant(params, initial_truth_state(nominal))
    t0 = plant.truth
    R0 = np.asarray(t0.lvlh_from_eci) @ rotation_matrix(np.asarray(t0.x_att_target)[3:])
    assert nominal.target.body is not None
    d = np.asarray(nominal.target.body.docking_point_body_m)
    axis = R0 @ d / np.linalg.norm(d)
    rho = np.asarray(nominal.servicer.position_lvlh_m)
    angle = math.degrees(math.acos(float(np.clip(axis @ rho / np.linalg.norm(rho), -1, 1))))
    assert angle == pytest.approx(v["design_off_axis_deg"], abs=1e-9)
    if not v["design_co_rotating"]:
        return
    dt = 1e-3
    plant.step(np.zeros(3), np.zeros(3), dt)
    t1 = plant.truth
    R1 = np.asarray(t1.lvlh_from_eci) @ rotation_matrix(np.asarray(t1.x_att_target)[3:])
    carried = R1 @ R0.T @ rho
    rho_dot = np.asarray(nominal.servicer.velocity_lvlh_mps)
    w = math.radians(v["design_rate_degps"]) + 2e-3  # the fastest rotation involved
    # the difference is the point's acceleration times dt^2 / 2: |w|^2 |rho| dt^2 / 2
    tol = w**2 * np.linalg.norm(rho) * dt**2  # twice that bound
    assert np.linalg.norm((carried - rho) - rho_dot * dt) <= tol


def test_the_campaign_flies_the_drawn_nominal_and_records_it() -> None:
    spec = CampaignSpec(scenario=ENVELOPE, scenario_text="x", scenario_path="envelope.toml",
                        runs=4, seed=7)
    for i in range(4):
        cell, nominal = spec.case(i)
        drawn, values = design_nominal(ENVELOPE, 7, i)
        assert cell == 0 and nominal.servicer == drawn.servicer
        assert nominal.target == drawn.target
        assert spec.design_values(i) == values


@pytest.mark.parametrize(("field", "value", "needle"), [
    ("start_range_m", [1.0, 20.0], "keep-out"),
    ("start_off_axis_deg", [0.0, 200.0], "[0, 180]"),
    ("start_co_rotating_fraction", 1.5, "[0, 1]"),
    ("target_rate_axis", "diagonal", "diagonal"),
    ("max_thrust_N", [0.0, 5.0], "positive"),
    ("target_second_moments_kgm2", [10.0, 5.0], "lo <= hi"),
])
def test_bad_design_ranges_are_one_clear_error(field: str, value: object, needle: str) -> None:
    tables = scenario_dict(ROOT / "scenarios" / "envelope.toml")
    tables["dispersions"] = {**tables["dispersions"], field: value}
    with pytest.raises(ScenarioError, match=r".*") as info:
        scenario_from_dict(tables)
    assert field in str(info.value) and needle in str(info.value), str(info.value)


def test_design_draws_need_a_docking() -> None:
    assert replace(ENVELOPE.dispersions, start_range_m=(0.0, 0.0), target_rate_degps=(0.0, 0.0),
                   target_second_moments_kgm2=(0.0, 0.0), max_thrust_N=(0.0, 0.0),
                   max_torque_Nm=(0.0, 0.0)).has_design is False
