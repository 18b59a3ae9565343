"""Issue 32's missing views: the relative attitude (roll about the port axis included) and
the closing speed, checked against constructed geometry."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from mpc_docking.report.views import closing_speed, port_roll_deg


@pytest.mark.parametrize("roll_deg", [0.0, 30.0, -75.0, 170.0])
def test_roll_about_the_port_axis(roll_deg: float) -> None:
    """Ports facing each other (the servicer's port d_S = +x in body axes, the target's
    d_T = -x, the bodies aligned), then the servicer turned by ``roll_deg`` about the port
    axis: misalignment 0, roll = the turn (about -d_T, right-handed)."""
    d_S, d_T = np.array([1.0, 0.0, 0.0]), np.array([-1.0, 0.0, 0.0])
    q_T = Rotation.from_rotvec([0.3, -0.2, 0.5]).as_quat()[None, :]
    turn = Rotation.from_rotvec(np.radians(roll_deg) * (-d_T))  # about -d_T, target axes
    R_S = Rotation.from_quat(q_T[0]) * turn  # servicer body = target body turned
    mis, roll = port_roll_deg(R_S.as_quat()[None, :], q_T, d_S, d_T)
    assert mis[0] == pytest.approx(0.0, abs=1e-6)
    assert roll[0] == pytest.approx(roll_deg, abs=1e-9)


def test_misalignment_is_the_port_angle() -> None:
    d_S, d_T = np.array([0.0, 0.0, 1.0]), np.array([0.0, 0.0, -1.0])
    tilt = Rotation.from_rotvec(np.radians(12.0) * np.array([1.0, 0.0, 0.0]))
    mis, _roll = port_roll_deg(tilt.as_quat()[None, :], np.array([[0.0, 0, 0, 1]]), d_S, d_T)
    assert mis[0] == pytest.approx(12.0, rel=1e-12)


def test_closing_speed_is_minus_the_range_rate() -> None:
    t = np.linspace(0.0, 10.0, 101)
    rho = np.stack([10.0 - 0.5 * t, 2.0 + 0.0 * t, 0.1 * t], axis=1)
    rho_dot = np.tile([-0.5, 0.0, 0.1], (t.size, 1))
    r = np.linalg.norm(rho, axis=1)
    np.testing.assert_allclose(closing_speed(rho, rho_dot)[1:-1],
                               -np.gradient(r, t)[1:-1], rtol=1e-3)
