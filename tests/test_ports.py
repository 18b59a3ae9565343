"""Port frames, the mating rotation and the relative-attitude error (mpc_docking.models.ports),
and the scenario's ``port`` tables.

Each against an independent statement: the mating's defining equations, scipy's rotation
composition, rotations built about known axes.  Rounding tolerances only (a few dozen
operations on unit vectors: 1e-12).
"""

from __future__ import annotations

import math
import tomllib
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from mpc_docking.errors import ScenarioError
from mpc_docking.models.ports import (
    PortFrame,
    attitude_error_matrix,
    derived_up,
    mating_rotation,
    relative_port_attitude,
)
from mpc_docking.scenario import scenario_from_dict

ROOT = Path(__file__).resolve().parents[1]
SEED = ROOT / "scenarios" / "tumbling_target.toml"

vectors = st.lists(st.floats(-1.0, 1.0), min_size=3, max_size=3).map(np.array).filter(
    lambda v: np.linalg.norm(v) > 0.1)
angles = st.floats(-math.pi, math.pi)


def frames(draw_axis: np.ndarray, draw_up: np.ndarray) -> PortFrame | None:
    if np.linalg.norm(np.cross(draw_axis, draw_up)) < 0.05 * np.linalg.norm(draw_up):
        return None
    return PortFrame.of(2.0 * draw_axis, draw_axis, draw_up)


def test_derived_up_vectors_of_radial_ports() -> None:
    np.testing.assert_array_equal(derived_up([1.0, 0.0, 0.0]), [0.0, 1.0, 0.0])
    np.testing.assert_array_equal(derived_up([0.0, 1.01, 0.0]), [1.0, 0.0, 0.0])
    np.testing.assert_array_equal(derived_up([0.0, 0.0, -3.0]), [1.0, 0.0, 0.0])
    p = PortFrame.of([0.3, -0.2, 0.9])
    np.testing.assert_allclose(p.axis_body, np.array([0.3, -0.2, 0.9]) / math.sqrt(0.94))
    assert abs(p.up_body @ p.axis_body) < 1e-15 and math.isclose(np.linalg.norm(p.up_body), 1)
    assert abs(p.up_body[1]) > 0.9  # y: the body axis least aligned with this axis


def test_an_up_vector_is_made_orthogonal_and_a_parallel_one_rejected() -> None:
    p = PortFrame.of([0.0, 1.0, 0.0], [0.0, 1.0, 0.0], [1.0, 0.5, 0.0])
    np.testing.assert_allclose(p.up_body, [1.0, 0.0, 0.0], atol=1e-15)
    with pytest.raises(ValueError, match="parallel to the port axis"):
        PortFrame.of([0.0, 1.0, 0.0], None, [0.0, -2.0, 0.0])
    with pytest.raises(ValueError, match="non-zero"):
        PortFrame.of([0.0, 0.0, 0.0])


@settings(max_examples=80)
@given(vectors, vectors, vectors, vectors, angles)
def test_the_mating_rotation_opposes_the_axes_and_aligns_the_clocking(
        a_s: np.ndarray, u_s: np.ndarray, a_t: np.ndarray, u_t: np.ndarray,
        roll: float) -> None:
    ps, pt = frames(a_s, u_s), frames(a_t, u_t)
    if ps is None or pt is None:
        return
    F = mating_rotation(ps, pt, roll)
    assert np.linalg.det(F.as_matrix()) == pytest.approx(1.0, abs=1e-12)
    np.testing.assert_allclose(F.apply(ps.axis_body), -pt.axis_body, atol=1e-12)
    rolled = Rotation.from_rotvec(roll * pt.axis_body).apply(pt.up_body)
    np.testing.assert_allclose(F.apply(ps.up_body), rolled, atol=1e-12)
    # and the mated state reads back as no misalignment and no roll, at any target attitude
    R_t = Rotation.from_rotvec(a_t + u_s).as_matrix()
    mis, r = relative_port_attitude(R_t @ F.as_matrix(), R_t, ps, pt, roll)
    assert mis == pytest.approx(0.0, abs=2e-7)  # acos near 1: sqrt of the rounding
    assert r == pytest.approx(0.0, abs=1e-12)


@settings(max_examples=80)
@given(vectors, vectors, vectors, vectors, st.floats(-3.0, 3.0), st.floats(0.0, 1.5))
def test_roll_and_misalignment_read_back(a_s: np.ndarray, u_s: np.ndarray, a_t: np.ndarray,
                                         u_t: np.ndarray, beta: float, gamma: float) -> None:
    """The servicer rolled by ``beta`` about its own port axis reads roll ``beta`` and no
    misalignment; tilted by ``gamma`` about its up-vector, misalignment ``gamma`` and no
    roll."""
    ps, pt = frames(a_s, u_s), frames(a_t, u_t)
    if ps is None or pt is None:
        return
    F = mating_rotation(ps, pt)
    R_t = Rotation.from_rotvec(u_t - a_s).as_matrix()
    rolled = R_t @ (F * Rotation.from_rotvec(beta * ps.axis_body)).as_matrix()
    mis, r = relative_port_attitude(rolled, R_t, ps, pt)
    assert mis == pytest.approx(0.0, abs=2e-7) and r == pytest.approx(beta, abs=1e-12)
    tilted = R_t @ (F * Rotation.from_rotvec(gamma * ps.up_body)).as_matrix()
    mis, r = relative_port_attitude(tilted, R_t, ps, pt)
    assert mis == pytest.approx(gamma, abs=2e-7) and r == pytest.approx(0.0, abs=1e-9)


@settings(max_examples=80)
@given(vectors, st.floats(0.0, 3.1), vectors, st.floats(0.5, 2.0))
def test_the_attitude_error_is_the_error_rotation(axis_star: np.ndarray, angle: float,
                                                  axis_err: np.ndarray, scale: float) -> None:
    """``E(q*) q`` of ``q = |q| (q* (x) exp(delta))``: ``|q| 2 sin(|delta| / 2)`` along
    ``delta`` (servicer body axes), exactly; zero for ``q = -q*``; linear in ``q``."""
    q_star = Rotation.from_rotvec(axis_star).as_quat()
    delta = angle * axis_err / np.linalg.norm(axis_err)
    q = scale * (Rotation.from_quat(q_star) * Rotation.from_rotvec(delta)).as_quat()
    E = attitude_error_matrix(q_star)
    expected = scale * 2.0 * math.sin(angle / 2.0) * axis_err / np.linalg.norm(axis_err)
    sign = 1.0 if q @ q_star >= 0.0 else -1.0  # scipy may return either sign
    np.testing.assert_allclose(sign * (E @ q), expected, atol=1e-12 * scale)
    np.testing.assert_allclose(E @ (-q_star), 0.0, atol=1e-15)


def _seed_dict() -> dict[str, object]:
    return tomllib.loads(SEED.read_text())


def test_scenario_port_tables() -> None:
    d = _seed_dict()
    old = scenario_from_dict(d)
    assert old.servicer.body is not None and old.target.body is not None
    port = old.target.body.port
    np.testing.assert_array_equal(port.axis_body, [0.0, 1.0, 0.0])
    np.testing.assert_array_equal(port.up_body, [1.0, 0.0, 0.0])
    # the same port as a table: the same scenario
    target = dict(d["target"])  # type: ignore[call-overload]
    target["port"] = {"position_body_m": target.pop("docking_point_body_m"),
                      "axis_body": [0.0, 2.0, 0.0], "up_body": [1.0, 0.0, 0.0]}
    new = scenario_from_dict({**d, "target": target})
    assert new.target.body is not None
    np.testing.assert_array_equal(new.target.body.port.axis_body, port.axis_body)
    np.testing.assert_array_equal(new.target.body.port.up_body, port.up_body)
    # a non-radial port with its own clocking
    target["port"] = {"position_body_m": [0.2, 1.01, 0.0], "axis_body": [0.0, 1.0, 0.0],
                      "up_body": [0.0, 0.0, 1.0]}
    odd = scenario_from_dict({**d, "target": target})
    assert odd.target.body is not None
    np.testing.assert_array_equal(odd.target.body.port.up_body, [0.0, 0.0, 1.0])


@pytest.mark.parametrize(("port", "key", "words"), [
    ({"position_body_m": [0.0, 1.01, 0.0], "up_body": [0.0, 1.0, 0.0]}, "up_body",
     "parallel to the port axis"),
    ({"position_body_m": [0.0, 1.01, 0.0], "axis_body": [0.0, 0.0, 0.0]}, "axis_body",
     "non-zero"),
    ({"position_body_m": [0.0, 1.01, 0.0], "spin": 1.0}, "spin", "unknown key"),
    ({"axis_body": [0.0, 1.0, 0.0]}, "position_body_m", "missing"),
])
def test_bad_port_tables_name_the_key(port: dict[str, object], key: str, words: str) -> None:
    d = _seed_dict()
    target = dict(d["target"])  # type: ignore[call-overload]
    target.pop("docking_point_body_m")
    target["port"] = port
    with pytest.raises(ScenarioError, match=words) as err:
        scenario_from_dict({**d, "target": target})
    assert f"target.port.{key}" in str(err.value)


def test_the_docking_point_is_given_once() -> None:
    d = _seed_dict()
    target = dict(d["target"])  # type: ignore[call-overload]
    target["port"] = {"position_body_m": [0.0, 1.01, 0.0]}
    with pytest.raises(ScenarioError, match="give the docking point once"):
        scenario_from_dict({**d, "target": target})


@pytest.mark.parametrize(("key", "value", "words"), [
    ("roll_tol_deg", 0.0, "must be positive"), ("roll_offset_deg", 200.0, "within"),
    ("axial_tol_m", -1.0, "must be positive"),
])
def test_bad_capture_settings(key: str, value: float, words: str) -> None:
    d = _seed_dict()
    with pytest.raises(ScenarioError, match=words):
        scenario_from_dict({**d, "capture": {key: value}})
