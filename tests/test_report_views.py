"""Issue 32's missing views: the relative attitude (roll about the port axis included) and
the closing speed, checked against constructed geometry."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from mpc_docking.models.ports import PortFrame
from mpc_docking.report.views import closing_speed, port_roll_deg


@pytest.mark.parametrize("roll_deg", [0.0, 30.0, -75.0, 170.0])
def test_roll_about_the_port_axis(roll_deg: float) -> None:
    """Ports facing each other (the servicer's port d_S = +x in body axes, the target's
    d_T = -x, both radial with up +y: mated with the bodies aligned), then the servicer
    turned by ``roll_deg`` about the port axis: misalignment 0, roll = the turn (about -d_T,
    right-handed)."""
    d_S, d_T = np.array([1.0, 0.0, 0.0]), np.array([-1.0, 0.0, 0.0])
    q_T = Rotation.from_rotvec([0.3, -0.2, 0.5]).as_quat()[None, :]
    turn = Rotation.from_rotvec(np.radians(roll_deg) * (-d_T))  # about -d_T, target axes
    R_S = Rotation.from_quat(q_T[0]) * turn  # servicer body = target body turned
    mis, roll = port_roll_deg(R_S.as_quat()[None, :], q_T, (PortFrame.of(d_S), PortFrame.of(d_T)))
    assert mis[0] == pytest.approx(0.0, abs=1e-6)
    assert roll[0] == pytest.approx(roll_deg, abs=1e-9)


def test_misalignment_is_the_port_angle() -> None:
    d_S, d_T = np.array([0.0, 0.0, 1.0]), np.array([0.0, 0.0, -1.0])
    tilt = Rotation.from_rotvec(np.radians(12.0) * np.array([1.0, 0.0, 0.0]))
    mis, _roll = port_roll_deg(tilt.as_quat()[None, :], np.array([[0.0, 0, 0, 1]]),
                               (PortFrame.of(d_S), PortFrame.of(d_T)))
    assert mis[0] == pytest.approx(12.0, rel=1e-12)


def test_closing_speed_is_minus_the_range_rate() -> None:
    t = np.linspace(0.0, 10.0, 101)
    rho = np.stack([10.0 - 0.5 * t, 2.0 + 0.0 * t, 0.1 * t], axis=1)
    rho_dot = np.tile([-0.5, 0.0, 0.1], (t.size, 1))
    r = np.linalg.norm(rho, axis=1)
    np.testing.assert_allclose(closing_speed(rho, rho_dot)[1:-1],
                               -np.gradient(r, t)[1:-1], rtol=1e-3)


def _offsets_case(frame: str, axial: float, lateral: float) -> tuple[object, object]:
    """A trajectory whose servicer docking point sits ``axial`` ahead of the target's port
    along its axis and ``lateral`` across it, at two times, in ``frame``; with the docking
    velocity error a constant LVLH vector."""
    from types import SimpleNamespace

    from mpc_docking.models.frames import lvlh_from_reference

    n = 1.1e-3
    d_S, d_T = np.array([0.0, 1.0, 0.0]), np.array([0.0, 0.0, -1.5])
    t = np.array([0.0, 300.0])
    q_S = Rotation.from_rotvec([0.2, 0.1, -0.4]).as_quat()
    q_T = Rotation.from_rotvec([-0.5, 0.3, 0.2]).as_quat()
    C = lvlh_from_reference(t, n, frame)  # (2, 3, 3)
    R_S, R_T = Rotation.from_quat(q_S).as_matrix(), Rotation.from_quat(q_T).as_matrix()
    a = d_T / np.linalg.norm(d_T)
    perp = np.cross(a, [1.0, 0.0, 0.0])
    perp /= np.linalg.norm(perp)
    e_body = axial * a + lateral * perp  # target body axes
    rho = np.stack([C[k] @ (R_T @ (d_T + e_body) - R_S @ d_S) for k in range(2)])
    xa_S = np.tile(np.r_[0.0, 0.0, 0.0, q_S], (2, 1))
    xa_T = np.tile(np.r_[0.0, 0.0, 0.0, q_T], (2, 1))
    traj = SimpleNamespace(t=t, x=np.hstack([rho, np.zeros((2, 3))]), xa_servicer=xa_S,
                           xa_target=xa_T)
    model = SimpleNamespace(keepout_m=2.0, mean_motion=n, attitude_frame=frame,
                            port_servicer_body=d_S, port_target_body=d_T,
                            ports=(PortFrame.of(d_S), PortFrame.of(d_T)), roll_offset_rad=0.0)
    return traj, model


@pytest.mark.parametrize("frame", ["lvlh", "inertial"])
@pytest.mark.parametrize(("axial", "lateral"), [(0.3, 0.0), (-0.02, 0.05), (1e-4, 2e-3)])
def test_port_frame_offsets_split_the_docking_error(frame: str, axial: float,
                                                    lateral: float) -> None:
    """A servicer docking point placed ``axial`` along the target's port axis and
    ``lateral`` across it (constructed in target body axes, rotated to LVLH by C R_T) is
    read back as placed, in both attitude frames; the split keeps the norm of the capture
    criterion's docking-point error (``docking_point_errors``)."""
    from mpc_docking.guidance.docking import docking_point_errors
    from mpc_docking.report.views import port_frame_offsets

    traj, model = _offsets_case(frame, axial, lateral)
    off = port_frame_offsets(traj, model)  # type: ignore[arg-type]
    np.testing.assert_allclose(off.axial_m, axial, rtol=0.0, atol=1e-12)
    np.testing.assert_allclose(off.lateral_m, lateral, rtol=0.0, atol=1e-12)
    pos, vel = docking_point_errors(model, traj.t, traj.x, traj.xa_servicer,  # type: ignore
                                    traj.xa_target)  # type: ignore[attr-defined]
    np.testing.assert_allclose(np.hypot(off.axial_m, off.lateral_m),
                               np.linalg.norm(pos, axis=1), rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(np.hypot(off.axial_rate_mps, off.lateral_rate_mps),
                               np.linalg.norm(vel, axis=1), rtol=1e-12, atol=1e-14)
