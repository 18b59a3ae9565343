"""Scenario loading: the shipped files match the papers, and every malformed input is rejected
with exactly one ScenarioError that names the field, the value and the reason."""

from __future__ import annotations

import copy
import dataclasses
import math
import re
import tomllib
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mpc_docking.errors import ScenarioError
from mpc_docking.scenario import (
    Capture,
    Maneuver,
    MpcSettings,
    Navigation,
    Orbit,
    RigidBody,
    Scenario,
    Servicer,
    Target,
    load_scenario,
    scenario_from_dict,
)

SCENARIO_DIR = Path(__file__).resolve().parents[1] / "scenarios"
SCENARIO_FILES = sorted(SCENARIO_DIR.glob("*.toml"))
MICHAEL = SCENARIO_DIR / "michael2013_tumbling.toml"
BEVILACQUA = [SCENARIO_DIR / f"bevilacqua2008_case{i}.toml" for i in (1, 2, 3)]

Path_ = tuple[str | int, ...]


def _raw(path: Path) -> dict[str, Any]:
    return tomllib.loads(path.read_text(encoding="utf-8"))


RAW = {p.stem: _raw(p) for p in SCENARIO_FILES}
RAW_6DOF, RAW_3DOF = RAW["michael2013_tumbling"], RAW["bevilacqua2008_case3"]


def _with(base: dict[str, Any], path: Path_, value: object) -> dict[str, Any]:
    data = copy.deepcopy(base)
    node: Any = data
    for key in path[:-1]:
        node = node[key]
    node[path[-1]] = value
    return data


def _without(base: dict[str, Any], path: Path_) -> dict[str, Any]:
    data = copy.deepcopy(base)
    node: Any = data
    for key in path[:-1]:
        node = node[key]
    del node[path[-1]]
    return data


def _dotted(path: Path_) -> str:
    return ".".join(str(k) for k in path if isinstance(k, str))


def _reject(data: dict[str, Any], field: str, reason: str, value: object = ...) -> ScenarioError:
    """Assert one ScenarioError naming ``field`` with ``reason`` (and ``value``) in the message."""
    with pytest.raises(ScenarioError) as info:
        scenario_from_dict(data, source="test.toml")
    exc = info.value
    message = str(exc)
    assert exc.field == field, message
    assert message.startswith(f"test.toml: {field} = {exc.value!r}: "), message
    assert reason in message, message
    if value is not ...:
        assert repr(value) in message, message
    assert "\n" not in message
    return exc


# --------------------------------------------------------------------------------------
# the shipped scenarios


@pytest.mark.parametrize("path", SCENARIO_FILES, ids=[p.stem for p in SCENARIO_FILES])
def test_every_scenario_file_loads(path: Path) -> None:
    scn = load_scenario(path)
    assert isinstance(scn, Scenario)
    assert scn.name == path.stem and scn.source == str(path)
    assert 0.0 < scn.orbit.mean_motion_radps < 2e-3
    with pytest.raises(dataclasses.FrozenInstanceError):
        scn.name = "changed"  # type: ignore[misc]


@pytest.mark.parametrize("path", [MICHAEL, SCENARIO_DIR / "tumbling_target.toml"],
                         ids=["paper-lvlh", "physical-inertial"])
def test_michael2013_values_match_table1(path: Path) -> None:
    """Michael, Chudej, Gerdts, Pannek (2013), Table 1 and Sec. 4 initial values."""
    scn = load_scenario(path)
    assert scn.dof == 6
    assert scn.attitude_frame == ("lvlh" if path == MICHAEL else "inertial")
    assert scn.orbit.semi_major_axis_m == 7_071_000.0
    assert scn.orbit.gravitational_parameter_m3ps2 == 398e12
    assert scn.orbit.mean_motion_radps == pytest.approx(math.sqrt(398e12 / 7071000.0**3),
                                                        rel=1e-15)
    s, t = scn.servicer, scn.target
    assert (s.mass_kg, s.max_thrust_N, s.max_torque_Nm) == (100.0, 0.1, 1.0)
    assert s.safety_radius_m == t.safety_radius_m == 1.0
    assert scn.keepout_radius_m == 2.0  # ||rho|| >= 2
    assert s.position_lvlh_m == (0.0, -10.0, 0.0) and s.velocity_lvlh_mps == (0.0, 0.0, 0.0)
    assert s.body is not None and t.body is not None
    for body in (s.body, t.body):
        assert body.inertia_kgm2 == (1000.0, 2000.0, 1000.0)
        assert body.docking_point_body_m == (0.0, 1.01, 0.0)
    assert s.body.quaternion == (0.0, 0.0, 0.0, 1.0)
    assert s.body.rate_body_radps == (0.0, 0.0, 0.0)
    q_paper = np.array([-0.05, 0.0, 0.0, 0.99875])  # printed with 3 elements in the paper
    np.testing.assert_allclose(t.body.quaternion, q_paper / np.linalg.norm(q_paper),
                               rtol=0, atol=1e-16)
    assert t.body.rate_body_radps == (0.0, 0.0349, 0.017453)
    m = scn.maneuver
    assert (m.cost, m.n_intervals, m.tf_max_s, m.tf_s) == ("bolza", 210, 420.0, None)
    assert (m.mu_tf, m.mu_v, m.mu_m) == (0.0, 1.0, 1.0)


@pytest.mark.parametrize("case", [1, 2, 3])
def test_bevilacqua2008_values(case: int) -> None:
    """Bevilacqua, Romano, Yakimenko (2008), Table 1 (sims 1-3) and Table 2 weights."""
    scn = load_scenario(BEVILACQUA[case - 1])
    assert scn.dof == 3 and scn.servicer.body is None and scn.target.body is None
    # altitude 981.46 km over Earth's equatorial radius 6378.137 km
    assert scn.orbit.semi_major_axis_m == 6_378_137.0 + 981_460.0 == 7_359_597.0
    assert scn.orbit.gravitational_parameter_m3ps2 == 3.986004418e14
    s, m = scn.servicer, scn.maneuver
    assert s.position_lvlh_m == (-60.0, -40.0, 20.0 if case == 3 else 0.0)
    assert s.velocity_lvlh_mps == (0.005, 0.0, 0.0)
    assert m.final_position_lvlh_m == (0.0, 0.0, 0.0)
    assert m.final_velocity_lvlh_mps == (0.0005, 0.0, 0.0)
    assert s.max_thrust_N / s.mass_kg == 0.0138  # per-axis acceleration bound, m/s^2
    assert m.cost == "time_fuel"
    assert m.weight_w == {1: 0.9, 2: 0.1, 3: 0.9}[case]
    assert scn.keepout_radius_m == 0.0


def test_paper_inertia_on_the_triangle_equality_is_accepted() -> None:
    # J = (1000, 2000, 1000): J11 + J33 = J22 exactly (a lamina) -- physically admissible.
    scn = scenario_from_dict(RAW_6DOF)
    assert scn.target.body is not None and scn.target.body.inertia_kgm2 == (1000.0, 2000.0,
                                                                            1000.0)


# --------------------------------------------------------------------------------------
# targeted rejections


def _case_id(value: object) -> str:
    if isinstance(value, tuple):
        return ".".join(map(str, value))
    text = repr(value)
    return text if len(text) <= 24 else text[:10] + "..." + text[-6:]


@pytest.mark.parametrize(
    "path, value, field, reason",
    [
        (("servicer", "mass_kg"), "100", "servicer.mass_kg", "must be a number, not str"),
        (("servicer", "mass_kg"), True, "servicer.mass_kg", "must be a number, not bool"),
        (("servicer", "mass_kg"), None, "servicer.mass_kg", "must be a number, not NoneType"),
        (("servicer", "mass_kg"), 0.0, "servicer.mass_kg", "must be positive"),
        (("servicer", "mass_kg"), -100.0, "servicer.mass_kg", "must be positive"),
        (("servicer", "mass_kg"), 10**400, "servicer.mass_kg", "too large"),
        (("servicer", "max_thrust_N"), 0, "servicer.max_thrust_N", "must be positive"),
        (("servicer", "max_torque_Nm"), -1.0, "servicer.max_torque_Nm", "must be positive"),
        (("servicer", "safety_radius_m"), -0.5, "servicer.safety_radius_m", "non-negative"),
        (("servicer", "position_lvlh_m"), [0.0, -10.0], "servicer.position_lvlh_m",
         "must be a list of 3 numbers"),
        (("servicer", "position_lvlh_m"), None, "servicer.position_lvlh_m",
         "must be a list of 3 numbers"),
        (("servicer", "position_lvlh_m"), [0.0, "a", 0.0], "servicer.position_lvlh_m",
         "must be a number, not str"),
        (("target", "inertia_kgm2"), [1000.0, 0.0, 1000.0], "target.inertia_kgm2",
         "principal moments must be positive"),
        (("target", "inertia_kgm2"), [1000.0, 2000.0 * (1 + 1e-9), 1000.0],
         "target.inertia_kgm2", "triangle inequality"),
        (("servicer", "inertia_kgm2"), [100.0, 300.0, 100.0], "servicer.inertia_kgm2",
         "triangle inequality"),
        (("target", "quaternion"), [0.0, 0.0, 0.0, 1.01], "target.quaternion",
         "must be a unit quaternion"),
        (("target", "quaternion"), [0.0, 0.0, 0.0, 0.0], "target.quaternion",
         "must be a unit quaternion"),
        (("target", "quaternion"), [0.0, 0.0, 1.0], "target.quaternion", "list of 4 numbers"),
        (("servicer", "position_lvlh_m"), [0.0, -1.5, 0.0], "servicer.position_lvlh_m",
         "inside the keep-out sphere"),
        (("maneuver", "tf_min_s"), 500.0, "maneuver.tf_min_s", "must not exceed tf_max_s"),
        (("maneuver", "tf_max_s"), 0.0, "maneuver.tf_max_s", "must be positive"),
        (("maneuver", "tf_s"), 1000.0, "maneuver.tf_s", "must lie in [tf_min_s, tf_max_s]"),
        (("maneuver", "n_intervals"), 1, "maneuver.n_intervals", "must be at least 2"),
        (("maneuver", "n_intervals"), 210.0, "maneuver.n_intervals", "must be an integer"),
        (("maneuver", "cost"), "fuel", "maneuver.cost", "must be one of bolza"),
        (("orbit", "semi_major_axis_m"), 0.0, "orbit.semi_major_axis_m", "must be positive"),
        (("orbit", "semi_major_axis_m"), 1e200, "orbit.semi_major_axis_m", "mean motion"),
        (("orbit", "gravitational_parameter_m3ps2"), -1.0, "orbit.gravitational_parameter_m3ps2",
         "must be positive"),
        (("orbit", "j2"), 1, "orbit.j2", "must be true or false"),
        (("orbit", "gravity_gradient"), "on", "orbit.gravity_gradient", "must be true or false"),
        (("orbit", "gravity_gradient"), 0, "orbit.gravity_gradient", "must be true or false"),
        (("dof",), 4, "dof", "must be 3 (rendezvous) or 6 (docking)"),
        (("attitude_frame",), "eci", "attitude_frame", "must be one of inertial, lvlh"),
        (("mpc", "control_period_s"), 0.0, "mpc.control_period_s", "must be positive"),
        (("mpc", "control_period_s"), 500.0, "mpc.control_period_s", "exceeds maneuver.tf_max_s"),
        (("capture", "position_tol_m"), 0.0, "capture.position_tol_m", "must be positive"),
        (("navigation", "seed"), -1, "navigation.seed", "must be at least 0"),
        (("servicer", "unknown_thing"), 1.0, "servicer.unknown_thing", "unknown key"),
        (("extra_top_level",), {"a": 1}, "extra_top_level", "unknown key"),
        (("orbit",), [1, 2], "orbit", "must be a table"),
    ],
    ids=_case_id,
)
def test_rejections_6dof(path: Path_, value: object, field: str, reason: str) -> None:
    exc = _reject(_with(RAW_6DOF, path, value), field, reason)
    # the offending value: the whole input, or the bad element of a vector
    assert exc.value == value or (isinstance(value, list) and exc.value in value)


@pytest.mark.parametrize(
    "path, value, field, reason",
    [
        (("servicer", "quaternion"), [0.0, 0.0, 0.0, 1.0], "servicer.quaternion",
         "not used when dof = 3"),
        (("maneuver", "mu_v"), 1.0, "maneuver.mu_v", "not used when dof = 3"),
        (("maneuver", "weight_w"), 1.5, "maneuver.weight_w", "must be at most 1.0"),
        (("maneuver", "cost"), "bolza", "maneuver.cost", "must be one of fuel"),
        (("maneuver", "final_velocity_lvlh_mps"), [0.0, 0.0], "maneuver.final_velocity_lvlh_mps",
         "list of 3 numbers"),
    ],
    ids=_case_id,
)
def test_rejections_3dof(path: Path_, value: object, field: str, reason: str) -> None:
    _reject(_with(RAW_3DOF, path, value), field, reason, value)


@pytest.mark.parametrize("path", [("servicer", "mass_kg"), ("target", "quaternion"),
                                  ("maneuver", "tf_max_s"), ("orbit",), ("name",)])
def test_missing_required_key(path: Path_) -> None:
    _reject(_without(RAW_6DOF, path), _dotted(path), "missing required key")


def test_optional_sections_default() -> None:
    data = copy.deepcopy(RAW_6DOF)
    for key in ("mpc", "navigation", "capture", "description", "attitude_frame"):
        del data[key]
    del data["orbit"]["j2"]
    data["orbit"].pop("gravity_gradient", None)
    scn = scenario_from_dict(data)
    assert scn.mpc == MpcSettings() and scn.navigation == Navigation()
    assert scn.capture == Capture() and scn.attitude_frame == "inertial"
    assert scn.orbit.j2 is False and scn.description == ""
    # the gravity gradient is on unless a scenario turns it off, and reaches the plant
    assert scn.orbit.gravity_gradient is True
    from mpc_docking.sim.plant import plant_parameters_from_scenario
    assert plant_parameters_from_scenario(scn).gravity_gradient is True
    off = copy.deepcopy(data)
    off["orbit"]["gravity_gradient"] = False
    assert plant_parameters_from_scenario(scenario_from_dict(off)).gravity_gradient is False


def test_quaternion_within_tolerance_is_normalized() -> None:
    scn = scenario_from_dict(_with(RAW_6DOF, ("target", "quaternion"), [0.0, 0.0, 0.0, 1 + 5e-7]))
    assert scn.target.body is not None and scn.target.body.quaternion == (0.0, 0.0, 0.0, 1.0)


def test_docking_points_that_cannot_meet_outside_keepout() -> None:
    # |d_S| + |d_T| = 0.9 + 0.9 < r_S + r_T = 2: the terminal set is empty (Michael et al. Sec. 2.4)
    data = _with(RAW_6DOF, ("servicer", "docking_point_body_m"), [0.0, 0.9, 0.0])
    data = _with(data, ("target", "docking_point_body_m"), [0.0, 0.9, 0.0])
    exc = _reject(data, "target.docking_point_body_m", "cannot meet outside the keep-out")
    assert "servicer.docking_point_body_m" in str(exc) and "1.8" in str(exc)
    # exactly touching (|d_S| + |d_T| = 2) is still feasible
    data = _with(data, ("target", "docking_point_body_m"), [0.0, 1.1, 0.0])
    scenario_from_dict(data)


# --------------------------------------------------------------------------------------
# TOML-level: nan/inf literals, unreadable and invalid files


def _edit_toml(text: str, section: str, key: str, literal: str) -> str:
    """Replace ``key = ...`` inside ``[section]`` ('' for the root table) by ``key = literal``."""
    out, current, done = [], "", False
    for line in text.splitlines():
        header = re.match(r"^\[(\w+)\]\s*$", line)
        if header:
            current = header.group(1)
        elif current == section and re.match(rf"^{re.escape(key)}\s*=", line):
            line, done = f"{key} = {literal}", True
        out.append(line)
    assert done, (section, key)
    return "\n".join(out) + "\n"


@pytest.mark.parametrize(
    "section, key, literal, field",
    [
        ("servicer", "mass_kg", "nan", "servicer.mass_kg"),
        ("servicer", "max_thrust_N", "inf", "servicer.max_thrust_N"),
        ("maneuver", "tf_max_s", "+inf", "maneuver.tf_max_s"),
        ("target", "rate_body_radps", "[0.0, -inf, 0.017453]", "target.rate_body_radps"),
        ("servicer", "position_lvlh_m", "[nan, -10.0, 0.0]", "servicer.position_lvlh_m"),
        ("orbit", "semi_major_axis_m", "-nan", "orbit.semi_major_axis_m"),
    ],
)
def test_toml_nan_and_inf_rejected(tmp_path: Path, section: str, key: str, literal: str,
                                   field: str) -> None:
    path = tmp_path / "bad.toml"
    path.write_text(_edit_toml(MICHAEL.read_text(), section, key, literal))
    with pytest.raises(ScenarioError, match="must be finite") as info:
        load_scenario(path)
    assert info.value.field == field
    assert str(info.value).startswith(f"{path}: {field} = ")


def test_toml_edit_helper_roundtrip(tmp_path: Path) -> None:
    path = tmp_path / "ok.toml"
    path.write_text(_edit_toml(MICHAEL.read_text(), "servicer", "mass_kg", "250"))
    assert load_scenario(path).servicer.mass_kg == 250.0


def test_unreadable_and_invalid_files(tmp_path: Path) -> None:
    with pytest.raises(ScenarioError, match="file = ") as info:
        load_scenario(tmp_path / "missing.toml")
    assert info.value.field == "file"
    bad = tmp_path / "bad.toml"
    bad.write_text("name = 'x'\n[orbit\n")
    with pytest.raises(ScenarioError, match="not valid TOML"):
        load_scenario(bad)
    bad.write_bytes(b"name = '\xff\xfe'\n")
    with pytest.raises(ScenarioError, match="file"):
        load_scenario(bad)


# --------------------------------------------------------------------------------------
# property-based: one numeric mutation, junk values, extra keys


def _leaves(data: Any, prefix: Path_ = ()) -> Iterator[tuple[Path_, Any]]:
    if isinstance(data, dict):
        for key, value in data.items():
            yield from _leaves(value, (*prefix, key))
    elif isinstance(data, list):
        for i, value in enumerate(data):
            yield from _leaves(value, (*prefix, i))
    else:
        yield prefix, data


def _numeric_paths(raw: dict[str, Any]) -> list[Path_]:
    return [p for p, v in _leaves(raw) if isinstance(v, int | float) and not isinstance(v, bool)]


def _field_paths(raw: dict[str, Any]) -> list[Path_]:
    """Every table, every key and every vector element."""
    paths: list[Path_] = []
    for path, _ in _leaves(raw):
        for k in range(1, len(path) + 1):
            if path[:k] not in paths:
                paths.append(path[:k])
    return paths


SECTIONS: dict[str, type[Any]] = {
    "orbit": Orbit, "servicer": Servicer, "target": Target, "maneuver": Maneuver,
    "mpc": MpcSettings, "navigation": Navigation, "capture": Capture,
}
BODY_FIELDS = {f.name for f in dataclasses.fields(RigidBody)}
INTEGER_FIELDS = {"dof", "n_intervals", "scp_iterations", "min_horizon_intervals", "seed"}


def _loaded(scn: Scenario, path: Path_) -> Any:
    """The value the loader produced for the input at ``path``."""
    keys = [k for k in path if isinstance(k, str)]
    obj: Any = scn if len(keys) == 1 else getattr(scn, keys[0])
    if len(keys) == 2 and keys[1] in BODY_FIELDS and keys[0] in ("servicer", "target"):
        obj = obj.body
    value = getattr(obj, keys[-1])
    return value[path[-1]] if isinstance(path[-1], int) else value


numbers = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.floats(-1e3, 1e3),
    st.integers(-(10**30), 10**30),
    st.integers(-5, 500),
    st.sampled_from([0, 0.0, -0.0, 1e-300, 5e-324, 1e308, -1e308, 10**400]),
)
MUTATION_CASES = [(name, path) for name in ("michael2013_tumbling", "bevilacqua2008_case3")
                  for path in _numeric_paths(RAW[name])]


# |rho| of a position near 1e308 overflows to inf inside numpy (correctly accepted as outside
# the keep-out); the warning is expected there.
@pytest.mark.filterwarnings("ignore:overflow encountered:RuntimeWarning")
@settings(max_examples=400, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(case=st.sampled_from(MUTATION_CASES), value=numbers)
def test_numeric_mutation_loads_faithfully_or_raises_scenario_error(
    case: tuple[str, Path_], value: float
) -> None:
    name, path = case
    data = _with(RAW[name], path, value)
    try:
        scn = scenario_from_dict(data)
    except ScenarioError as exc:
        assert exc.field and exc.reason
        return
    got = _loaded(scn, path)
    key = _dotted(path).rsplit(".", 1)[-1]
    if key in INTEGER_FIELDS:
        assert got == value and isinstance(got, int)
    elif key == "quaternion":
        section: dict[str, Any] = data[str(path[0])]
        q = np.array([float(c) for c in section["quaternion"]])
        assert abs(np.linalg.norm(q) - 1.0) <= 1e-6
        assert got == pytest.approx(value / np.linalg.norm(q), rel=1e-15, abs=1e-300)
    else:
        assert got == float(value) and isinstance(got, float)


junk_scalars = st.one_of(st.text(max_size=8), st.booleans(), st.none(),
                         st.binary(max_size=4), st.complex_numbers(max_magnitude=10))
junk = st.recursive(
    junk_scalars,
    lambda children: st.one_of(st.lists(children, max_size=4),
                               st.dictionaries(st.text(max_size=5), children, max_size=3)),
    max_leaves=6,
)
STRING_FIELDS = {"name", "description"}
BOOL_FIELDS = {"j2", "gravity_gradient"}
CHOICES = {"cost": {"bolza", "fuel", "fuel_l1", "energy", "time_fuel"},
           "attitude_frame": {"inertial", "lvlh"}}
JUNK_CASES = [(name, path) for name in ("michael2013_tumbling", "bevilacqua2008_case1")
              for path in _field_paths(RAW[name])]


OPTIONAL_TABLES = {"mpc", "navigation", "capture"}


def _is_valid_for(path: Path_, value: object) -> bool:
    key = path[-1]
    if path in {(t,) for t in OPTIONAL_TABLES} and value == {}:
        return True  # an empty optional section means "all defaults"
    if isinstance(key, str) and key in STRING_FIELDS:
        return isinstance(value, str)
    if isinstance(key, str) and key in BOOL_FIELDS:
        return isinstance(value, bool)
    if isinstance(key, str) and key in CHOICES:
        return isinstance(value, str) and value in CHOICES[key]
    return False


@settings(max_examples=400, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(case=st.sampled_from(JUNK_CASES), value=junk)
def test_junk_value_raises_scenario_error_naming_the_field(case: tuple[str, Path_],
                                                           value: object) -> None:
    name, path = case
    if _is_valid_for(path, value):
        return
    with pytest.raises(ScenarioError) as info:
        scenario_from_dict(_with(RAW[name], path, value))
    field = _dotted(path)
    # a junk table may fail on one of its keys: "orbit" -> "orbit.semi_major_axis_m"
    assert info.value.field == field or info.value.field.startswith(field + "."), (
        info.value.field, field)
    assert str(info.value).startswith(f"{info.value.field} = ")


def _all_keys(data: Any) -> set[str]:
    keys: set[str] = set()
    if isinstance(data, dict):
        for k, v in data.items():
            keys |= {k} | _all_keys(v)
    return keys


KNOWN_KEYS = set().union(*(_all_keys(raw) for raw in RAW.values())) | {
    f.name for cls in (*SECTIONS.values(), RigidBody, Scenario) for f in dataclasses.fields(cls)}
TABLES = [(name, path) for name in ("michael2013_tumbling", "bevilacqua2008_case1")
          for path in [(), *[(k,) for k, v in RAW[name].items() if isinstance(v, dict)]]]
values_any = st.one_of(numbers, junk, st.dictionaries(st.text(max_size=3), numbers, max_size=2))


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(case=st.sampled_from(TABLES),
       key=st.text(min_size=1, max_size=12).filter(lambda k: k not in KNOWN_KEYS),
       value=values_any)
def test_extra_key_raises_scenario_error_naming_the_key(case: tuple[str, Path_], key: str,
                                                        value: object) -> None:
    name, table = case
    with pytest.raises(ScenarioError, match="unknown key") as info:
        scenario_from_dict(_with(RAW[name], (*table, key), value))
    assert info.value.field == _dotted((*table, key))


def test_property_case_lists_cover_both_dofs() -> None:
    # guard against the strategies silently shrinking to nothing
    for cases in (MUTATION_CASES, JUNK_CASES, TABLES):
        names = {name for name, _ in cases}
        assert len(names) == 2
    assert len(MUTATION_CASES) > 40 and len(JUNK_CASES) > 60

