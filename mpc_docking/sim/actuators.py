"""The actuator model of every truth plant (native and Basilisk): one place for what the
thrusters and the torquers do with a command.

Zero-order hold, like real thrusters: at the start of a step the commanded LVLH force is
rotated into the servicer body with the true attitude (``f_body = (C R(q_S))^T f_lvlh``,
``C`` = ECI -> LVLH; attitude held in LVLH: the body axes are LVLH's), each body axis is
clipped to ``+-max_thrust_N`` and ``f_body`` is held over the step (its inertial direction
turns with the servicer).  With a minimum impulse bit ``I_min`` (:func:`min_impulse`) an
axis whose impulse ``|f| dt`` is below ``I_min`` delivers the nearer of ``0`` and
``I_min``.  The thrusters then produce it with their errors
(:class:`ActuatorErrors`: per-axis magnitude scale, misalignment, an axis degraded or lost
from a time on).  The body torque is clipped per axis to ``+-max_torque_Nm`` and held.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial.transform import Rotation

FloatArray = NDArray[np.float64]
Vec3 = tuple[float, float, float]


def positive_vec3(value: Vec3, name: str, *, positive: bool) -> Vec3:
    arr = np.asarray(value, dtype=float)
    if arr.shape != (3,) or not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be 3 finite numbers, got {value!r}")
    if positive and not np.all(arr > 0.0):
        raise ValueError(f"{name} must be positive, got {value!r}")
    return (float(arr[0]), float(arr[1]), float(arr[2]))


@dataclass(frozen=True)
class ActuatorErrors:
    """Thruster errors of the truth plant (the controller's model knows none of them).

    The commanded body force is clipped per axis to ``+-max_thrust_N`` (the command bound),
    then the thrusters produce ``f = R_mis diag(s * a(t)) f_clipped``: ``s`` the per-axis
    magnitude scale, ``a(t)`` 1 except on ``failed_axis`` from ``failure_time_s`` on, where it
    is ``failure_remaining_fraction`` (0: lost, in (0, 1): degraded), and ``R_mis`` the small
    rotation of rotation vector ``misalignment_rotvec_rad`` (body axes).  The failure acts on
    the steps that start at or after ``failure_time_s`` (zero-order hold).  The default is
    the ideal actuator.
    """

    thrust_scale: Vec3 = (1.0, 1.0, 1.0)
    """Produced over commanded thrust per servicer body axis (1: exact), dimensionless."""
    misalignment_rotvec_rad: Vec3 = (0.0, 0.0, 0.0)
    """Rotation vector of the thrust misalignment, servicer body axes, rad."""
    failed_axis: int | None = None
    """Body axis (0, 1, 2) that degrades or fails, or None."""
    failure_time_s: float = math.inf
    """Time from which ``failed_axis`` produces only ``failure_remaining_fraction``, s."""
    failure_remaining_fraction: float = 1.0
    """Fraction of the thrust the failed axis still produces, in [0, 1]."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "thrust_scale",
                           positive_vec3(self.thrust_scale, "thrust_scale", positive=False))
        if min(self.thrust_scale) < 0.0:
            raise ValueError(f"thrust_scale must be non-negative, got {self.thrust_scale!r}")
        object.__setattr__(self, "misalignment_rotvec_rad", positive_vec3(
            self.misalignment_rotvec_rad, "misalignment_rotvec_rad", positive=False))
        if self.failed_axis is not None and self.failed_axis not in (0, 1, 2):
            raise ValueError(f"failed_axis must be 0, 1, 2 or None, got {self.failed_axis!r}")
        if math.isnan(self.failure_time_s):
            raise ValueError("failure_time_s must not be NaN")
        if not 0.0 <= self.failure_remaining_fraction <= 1.0:
            raise ValueError("failure_remaining_fraction must lie in [0, 1], got "
                             f"{self.failure_remaining_fraction!r}")

    @property
    def ideal(self) -> bool:
        """Whether the actuator has no error at all."""
        return (self.thrust_scale == (1.0, 1.0, 1.0)
                and self.misalignment_rotvec_rad == (0.0, 0.0, 0.0)
                and (self.failed_axis is None or self.failure_remaining_fraction == 1.0))

    def produced(self, f_body: FloatArray, t: float) -> FloatArray:
        """The force the thrusters produce for the clipped command ``f_body`` (body, N)
        on a step starting at ``t`` (s)."""
        if self.ideal:
            return f_body
        gain = np.array(self.thrust_scale, dtype=float)
        if self.failed_axis is not None and t >= self.failure_time_s:
            gain[self.failed_axis] *= self.failure_remaining_fraction
        out = gain * f_body
        if self.misalignment_rotvec_rad != (0.0, 0.0, 0.0):
            out = Rotation.from_rotvec(self.misalignment_rotvec_rad).apply(out)
        return np.asarray(out, dtype=float)


def _clip(value: FloatArray, bound: float) -> tuple[FloatArray, bool]:
    clipped = np.clip(value, -bound, bound)
    return clipped, bool(np.any(clipped != value))


def min_impulse(f_body: FloatArray, dt: float, impulse_bit_Ns: float) -> FloatArray:
    """The body force (N) a thruster with minimum impulse bit ``impulse_bit_Ns`` (N s)
    delivers on a step of ``dt`` s for the (clipped) command ``f_body``, per axis.

    An axis can fire nothing or at least ``I_min`` per step: an impulse ``|f| dt < I_min``
    becomes the nearer achievable one, ``0`` below ``I_min / 2`` and ``sign(f) I_min`` from
    ``I_min / 2`` on (rounding: the delivered impulse errs by at most ``I_min / 2`` per axis
    and step, and a command just under the bit is not lost).  The pulse is spread over the
    step as the held force ``I_min / dt`` (the zero-order hold of the plant; its shape inside
    the step, a short pulse in reality, changes the state at second order in ``dt``).
    Impulses of ``I_min`` or more are unchanged; ``impulse_bit_Ns = 0`` is the ideal
    thruster.
    """
    if impulse_bit_Ns <= 0.0:
        return f_body
    impulse = np.abs(f_body) * dt
    out = np.where(impulse >= impulse_bit_Ns, f_body,
                   np.where(impulse >= 0.5 * impulse_bit_Ns,
                            np.sign(f_body) * impulse_bit_Ns / dt, 0.0))
    return np.asarray(out, dtype=float)


class Actuated(Protocol):
    """What :func:`actuate` reads of a plant's parameters
    (:class:`~mpc_docking.sim.interface.PlantParameters` has them)."""

    @property
    def max_thrust_N(self) -> float: ...

    @property
    def max_torque_Nm(self) -> float: ...

    @property
    def actuator_errors(self) -> ActuatorErrors: ...

    @property
    def min_impulse_bit_Ns(self) -> float: ...


def actuate(p: Actuated, R_body_to_lvlh: FloatArray | None, force_lvlh: FloatArray,
            torque_body: FloatArray, t: float, dt: float,
            ) -> tuple[FloatArray, FloatArray, bool]:
    """The actuator model of every plant: the commanded LVLH force in body axes (with
    ``R_body_to_lvlh`` None, attitude held: the body axes are LVLH's), clipped per axis to
    ``max_thrust_N``, rounded to the minimum impulse bit over the step of ``dt`` s
    (:func:`min_impulse`), then produced by the thrusters with their errors at time ``t``
    (:class:`ActuatorErrors`); the torque clipped per axis to ``max_torque_Nm``.  Returns
    the applied body force (N) and torque (N m) and whether a command was clipped."""
    f = force_lvlh if R_body_to_lvlh is None else R_body_to_lvlh.T @ force_lvlh
    f_body, f_clip = _clip(f, p.max_thrust_N)
    # a step shorter than bit / max_thrust cannot deliver the whole bit: the box holds
    f_body = _clip(min_impulse(f_body, dt, p.min_impulse_bit_Ns), p.max_thrust_N)[0]
    f_body = p.actuator_errors.produced(f_body, t)
    m_body, m_clip = _clip(torque_body, p.max_torque_Nm)
    return f_body, m_body, f_clip or m_clip


def check_command(force_lvlh_cmd: ArrayLike, torque_body_cmd: ArrayLike,
                  dt: float) -> tuple[FloatArray, FloatArray]:
    """The commands of one plant step as float arrays, checked: shape (3,) each, finite,
    and a positive finite step length ``dt`` (s); raises :class:`ValueError` otherwise."""
    f_lvlh = np.asarray(force_lvlh_cmd, dtype=float)
    m_cmd = np.asarray(torque_body_cmd, dtype=float)
    if f_lvlh.shape != (3,) or m_cmd.shape != (3,):
        raise ValueError("force_lvlh_cmd and torque_body_cmd must have shape (3,)")
    if not (np.all(np.isfinite(f_lvlh)) and np.all(np.isfinite(m_cmd))):
        raise ValueError(f"non-finite command: force {f_lvlh}, torque {m_cmd}")
    if not (math.isfinite(dt) and dt > 0.0):
        raise ValueError(f"dt must be positive, got {dt!r}")
    return f_lvlh, m_cmd
