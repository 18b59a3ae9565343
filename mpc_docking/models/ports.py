"""Docking ports as frames, the mated attitude, and the relative-attitude error at capture.

A port is a frame fixed in its body: a point ``position_body_m`` (m), a unit ``axis_body``
pointing out of the body along the direction of approach, and a clocking reference
``up_body`` (unit, orthogonal to the axis) that fixes the roll about it.  Two ports are
*mated* when the points meet, the axes are opposed and the clocking references are aligned
(or rolled by a set offset about the target's axis):

    R_S a_S = -R_T a_T,        R_S u_S = R_T Rot(a_T, phi) u_T,

with ``R`` body -> reference and ``phi`` the roll offset.  Together the two fix the whole
relative attitude: the servicer's attitude at capture is ``R_T F`` with the body-fixed
*mating rotation* ``F`` (servicer body -> target body, :func:`mating_rotation`).

A port given only by its point (the scenario's ``docking_point_body_m``) is *radial*: its
axis is the point's direction from the centre of mass and its up-vector is derived
(:func:`derived_up`): the body axis least aligned with the port axis (the first such, in
x, y, z order), made orthogonal to it.  A port along +x has up +y; along +z, up +x.

The synchronized docking's attitude condition is linear in the servicer's quaternion:
with ``q*`` the mated attitude, ``e = 2 vec(conj(q*) (x) q)`` (:func:`attitude_error_matrix`)
is zero exactly for ``q = +-|q| q*``; for a unit ``q`` it is ``2 sin(theta / 2)`` along the
axis of the rotation ``R*^T R(q)`` (servicer body axes), so its component along the port
axis is the roll error and the rest the port axes' misalignment.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial.transform import Rotation

FloatArray = NDArray[np.float64]

_PARALLEL = 1e-6
"""``|u x a|`` below which an up-vector is taken as parallel to its axis (rejected)."""


def _unit(v: ArrayLike, name: str) -> FloatArray:
    a = np.asarray(v, dtype=float).reshape(3)
    n = float(np.linalg.norm(a))
    if not (math.isfinite(n) and n > 0.0):
        raise ValueError(f"{name} must be a finite non-zero vector, got {a.tolist()}")
    out: FloatArray = a / n
    return out


def derived_up(axis: ArrayLike) -> FloatArray:
    """The clocking reference of a port with only an axis (module docstring): the body axis
    least aligned with ``axis`` (first in x, y, z order on ties), orthogonalized, unit."""
    a = _unit(axis, "port axis")
    k = int(np.argmin(np.abs(a)))
    e = np.zeros(3)
    e[k] = 1.0
    return _unit(e - (e @ a) * a, "derived up-vector")


@dataclass(frozen=True)
class PortFrame:
    """A docking port: point, unit outward axis and unit clocking reference (body axes)."""

    position_body_m: FloatArray
    axis_body: FloatArray
    up_body: FloatArray

    @classmethod
    def of(cls, position_body_m: ArrayLike, axis_body: ArrayLike | None = None,
           up_body: ArrayLike | None = None) -> PortFrame:
        """The port at ``position_body_m``: its axis defaults to the point's direction (a
        radial port), its up-vector to :func:`derived_up`; a given up-vector is made
        orthogonal to the axis (its component along the axis dropped)."""
        p = np.asarray(position_body_m, dtype=float).reshape(3)
        a = _unit(p if axis_body is None else axis_body, "port axis")
        if up_body is None:
            u = derived_up(a)
        else:
            u0 = _unit(up_body, "port up-vector")
            if float(np.linalg.norm(np.cross(u0, a))) < _PARALLEL:
                raise ValueError(f"port up-vector {u0.tolist()} is parallel to the port axis "
                                 f"{a.tolist()}: it cannot fix the roll")
            u = _unit(u0 - (u0 @ a) * a, "port up-vector")
        return cls(p, a, u)

    def clocking(self, roll_offset_rad: float = 0.0) -> FloatArray:
        """The up-vector rolled by ``roll_offset_rad`` about the axis (right hand): the
        mated clocking a servicer's up-vector meets (:func:`mating_rotation`)."""
        out: FloatArray = Rotation.from_rotvec(roll_offset_rad * self.axis_body).apply(
            self.up_body)
        return out

    @property
    def basis(self) -> FloatArray:
        """Columns ``[axis, up, axis x up]`` (3, 3): the port frame in body axes."""
        return np.column_stack([self.axis_body, self.up_body,
                                np.cross(self.axis_body, self.up_body)])


def mating_rotation(servicer: PortFrame, target: PortFrame, roll_offset_rad: float = 0.0,
                    ) -> Rotation:
    """The body-fixed rotation ``F`` (servicer body -> target body) of the mated ports:
    ``F a_S = -a_T`` and ``F u_S = Rot(a_T, roll_offset_rad) u_T``; ``R_T F`` is the
    servicer's attitude at capture."""
    u_t = target.clocking(roll_offset_rad)
    mated = np.column_stack([-target.axis_body, u_t, np.cross(-target.axis_body, u_t)])
    return Rotation.from_matrix(mated @ servicer.basis.T)


def attitude_error_matrix(q_star: ArrayLike) -> FloatArray:
    """``E`` (3, 4) with ``E q = 2 vec(conj(q*) (x) q)`` (module docstring; Hamilton product,
    scalar last): zero exactly on ``q`` parallel to ``q*``, the rotation vector of
    ``R*^T R(q)`` to second order in its angle."""
    qs = np.asarray(q_star, dtype=float).reshape(4)
    v, s = qs[:3], float(qs[3])
    E = np.empty((3, 4))
    E[:, :3] = s * np.eye(3) - np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]],
                                         [-v[1], v[0], 0.0]])
    E[:, 3] = -v
    out: FloatArray = 2.0 * E
    return out


def relative_port_attitude(R_servicer: ArrayLike, R_target: ArrayLike, servicer: PortFrame,
                           target: PortFrame, roll_offset_rad: float = 0.0,
                           ) -> tuple[float, float]:
    """Misalignment of the port axes and roll about the target's axis, rad, of two bodies
    at attitudes ``R`` (body -> a common frame).

    Misalignment: the angle between ``R_S a_S`` and ``-R_T a_T`` (0 when opposed).  Roll:
    the signed angle about ``-R_T a_T`` (the servicer's port axis when mated) from the
    mated clocking reference ``R_T Rot(a_T, phi) u_T`` to the servicer's ``R_S u_S``, both
    projected onto the plane normal to that axis, in (-pi, pi] (nan if the servicer's up is
    along the axis: a misalignment of 90 deg)."""
    Rs, Rt = np.asarray(R_servicer, dtype=float), np.asarray(R_target, dtype=float)
    a = -(Rt @ target.axis_body)
    a_s = Rs @ servicer.axis_body
    # atan2 of the sine and cosine: acos of a near-1 cosine loses half the digits (a
    # 5e-7 deg misalignment read 0)
    misalignment = math.atan2(float(np.linalg.norm(np.cross(a_s, a))), float(a_s @ a))
    u_ref = Rt @ target.clocking(roll_offset_rad)
    u_s = Rs @ servicer.up_body
    p_s, p_r = u_s - (u_s @ a) * a, u_ref - (u_ref @ a) * a
    if float(np.linalg.norm(p_s)) < _PARALLEL or float(np.linalg.norm(p_r)) < _PARALLEL:
        return misalignment, math.nan
    roll = math.atan2(float(np.cross(p_r, p_s) @ a), float(p_r @ p_s))
    return misalignment, roll


def relative_port_attitudes(R_servicer: ArrayLike, R_target: ArrayLike, servicer: PortFrame,
                            target: PortFrame, roll_offset_rad: float = 0.0,
                            ) -> tuple[FloatArray, FloatArray]:
    """:func:`relative_port_attitude` of each pair of attitudes ``(K, 3, 3)``: misalignment
    and roll (K,) each, rad (a trajectory's, for the reports and the replay)."""
    Rs, Rt = np.asarray(R_servicer, dtype=float), np.asarray(R_target, dtype=float)
    out = np.array([relative_port_attitude(Rs[k], Rt[k], servicer, target, roll_offset_rad)
                    for k in range(Rs.shape[0])], dtype=float).reshape(-1, 2)
    return out[:, 0], out[:, 1]
