"""The thruster minimum impulse bit of the truth plants (mpc_docking.sim.actuators.min_impulse,
``[servicer] min_impulse_bit_Ns``): an axis fires nothing or at least the bit per step, the
delivered impulse is the nearer of 0 and the bit below it, and 0 (the default) is the ideal
thruster."""

from __future__ import annotations

import copy
import dataclasses
import tomllib
from pathlib import Path

import numpy as np
import pytest

from mpc_docking import load_scenario
from mpc_docking.errors import ScenarioError
from mpc_docking.models.attitude import rotation_matrix
from mpc_docking.scenario import scenario_from_dict
from mpc_docking.sim.actuators import min_impulse
from mpc_docking.sim.interface import PlantParameters
from mpc_docking.sim.plant import (
    TruthPlant,
    TruthState,
    initial_truth_state,
    plant_parameters_from_scenario,
    plant_truth,
)

ROOT = Path(__file__).resolve().parents[1]
SHORT = ROOT / "tests" / "data" / "short_docking.toml"


def test_impulses_below_the_bit_round_to_zero_or_the_bit() -> None:
    """I_min = 0.01 N s over dt = 2 s: the bit is a held 5 mN.  Per axis: 1 mN (2 mN s, below
    half the bit) -> 0; 3 mN (6 mN s, above half) -> 5 mN with its sign; 5 mN and more
    unchanged; exactly half the bit rounds up."""
    f = np.array([1e-3, -3e-3, 7e-3])
    np.testing.assert_array_equal(min_impulse(f, 2.0, 0.01), [0.0, -5e-3, 7e-3])
    np.testing.assert_array_equal(min_impulse(np.array([2.5e-3, -5e-3, 0.0]), 2.0, 0.01),
                                  [5e-3, -5e-3, 0.0])
    # off: the command itself, bit for bit
    assert min_impulse(f, 2.0, 0.0) is f
    # the delivered impulse errs by at most half the bit per axis
    rng = np.random.default_rng(0)
    g = rng.uniform(-0.02, 0.02, (1000, 3))
    out = np.array([min_impulse(x, 2.0, 0.01) for x in g])
    assert np.max(np.abs(out - g)) * 2.0 <= 0.5 * 0.01 + 1e-15
    assert set(np.unique(np.abs(out[np.abs(g) * 2.0 < 0.01]))) <= {0.0, 5e-3}


def _body_to_lvlh(state: TruthState, params: PlantParameters) -> np.ndarray:
    """Body -> LVLH rotation of the servicer at ``state``."""
    tr = plant_truth(state, params)
    return np.asarray(tr.lvlh_from_eci @ rotation_matrix(tr.x_att_servicer[3:]))


@pytest.fixture(scope="module")
def raw() -> dict[str, object]:
    return tomllib.loads(SHORT.read_text(encoding="utf-8"))


def test_the_plant_applies_the_bit_and_reports_what_it_applied(raw: dict[str, object]) -> None:
    """Impulses of 0.2, 0.6 and 2 bits along LVLH: the applied body force is the command in
    body axes rounded per axis; with the bit off it is the command."""
    data = copy.deepcopy(raw)
    data["servicer"]["min_impulse_bit_Ns"] = 0.02  # type: ignore[index]
    scn = scenario_from_dict(data)
    dt = scn.mpc.control_period_s
    params = plant_parameters_from_scenario(scn)
    assert params.min_impulse_bit_Ns == 0.02
    plant = TruthPlant(params, initial_truth_state(scn))
    cmd = np.array([0.2, 0.6, 2.0]) * 0.02 / dt
    res = plant.step(cmd, np.zeros(3), dt)
    f_body = np.asarray(res.force_body_applied)
    R_bl = _body_to_lvlh(initial_truth_state(scn), params)
    expected = min_impulse(R_bl.T @ cmd, dt, 0.02)
    np.testing.assert_allclose(f_body, expected, rtol=0, atol=1e-15)
    # the short docking starts with the servicer's body axes on LVLH's
    assert abs(f_body[0]) == 0.0 and abs(abs(f_body[1]) - 0.02 / dt) < 1e-15
    ideal = TruthPlant(dataclasses.replace(params, min_impulse_bit_Ns=0.0),
                       initial_truth_state(scn))
    np.testing.assert_allclose(ideal.step(cmd, np.zeros(3), dt).force_body_applied,
                               R_bl.T @ cmd, rtol=0, atol=1e-15)


@pytest.mark.parametrize("value, reason", [
    (-0.01, "must be non-negative"),
    ("1", "must be a number"),
    (1e3, "exceeds the largest impulse of one control period"),
])
def test_the_setting_is_validated(raw: dict[str, object], value: object, reason: str) -> None:
    data = copy.deepcopy(raw)
    data["servicer"]["min_impulse_bit_Ns"] = value  # type: ignore[index]
    with pytest.raises(ScenarioError, match=reason) as info:
        scenario_from_dict(data)
    assert info.value.field == "servicer.min_impulse_bit_Ns"


def test_default_is_off() -> None:
    scn = load_scenario(SHORT)
    assert scn.servicer.min_impulse_bit_Ns == 0.0
    assert plant_parameters_from_scenario(scn).min_impulse_bit_Ns == 0.0
