"""The plant seam: what the closed loop, the navigator and the metrics may ask of a truth plant.

A truth plant (the native :class:`~mpc_docking.sim.plant.TruthPlant`, the Basilisk
:class:`~mpc_docking.sim.basilisk_plant.BasiliskPlant`, ...) satisfies :class:`Plant`:

* ``reset()`` returns it to the initial state it was built with (the scenario's ``t = 0``);
* ``step(force_lvlh_cmd, torque_body_cmd, dt)`` advances one control period with
  zero-order-hold actuators: the LVLH force command is rotated into the servicer body with
  the *true* attitude at the start of the step, each body axis clipped to
  ``+-max_thrust_N`` and that body force held over the step (its inertial direction turns
  with the servicer); the body torque is clipped per axis to ``+-max_torque_Nm`` and held;
* ``truth`` reports the current :class:`PlantTruth`; each step also reports the clipped
  force and torque it applied and the dense minimum CoM separation over the step.

Frames of :class:`PlantTruth` (all SI):

* relative state: servicer CoM minus target CoM in the target's LVLH frame (``x`` radial,
  ``z`` orbit normal, ``y = z x x``), velocity as seen in the rotating LVLH frame (the HCW
  state ``[rho, rho_dot]``);
* attitudes ``[w, q]``: ``q`` body -> ECI, scalar last ``[qi, qj, qk, ql]``; ``w`` the body's
  angular velocity w.r.t. ECI in body axes, rad/s.  ECI coincides with the target's LVLH
  frame at ``t = 0``;
* the LVLH frame itself: ``lvlh_from_eci`` (``C``, ``v_lvlh = C v_eci``) and
  ``omega_lvlh`` (its angular velocity w.r.t. ECI in LVLH axes, rad/s), so that attitudes can
  be re-expressed relative to LVLH without knowing the plant's orbit model.

Nothing downstream of the seam reads a plant's internal state.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from typing import Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mpc_docking.models.attitude import cross, rotation_matrix
from mpc_docking.models.ports import PortFrame
from mpc_docking.sim.actuators import ActuatorErrors, Vec3, positive_vec3
from mpc_docking.util.arrays import frozen_array

FloatArray = NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class PlantTruth:
    """True state reported by a plant at time ``t`` (arrays copied and read-only).

    Attributes
    ----------
    t : float
        Time since the scenario epoch, s.
    rho_lvlh : ndarray, shape (3,)
        Servicer CoM minus target CoM in target LVLH axes, m.
    rho_dot_lvlh : ndarray, shape (3,)
        Its rate seen in the rotating LVLH frame, m/s.
    x_att_servicer, x_att_target : ndarray, shape (7,)
        ``[w (rad/s, w.r.t. ECI, body axes), q (body -> ECI, scalar last)]``.
    lvlh_from_eci : ndarray, shape (3, 3)
        ``C``: rows are the target's LVLH unit axes in ECI.
    omega_lvlh : ndarray, shape (3,)
        Angular velocity of LVLH w.r.t. ECI in LVLH axes, rad/s.
    """

    t: float
    rho_lvlh: FloatArray
    rho_dot_lvlh: FloatArray
    x_att_servicer: FloatArray
    x_att_target: FloatArray
    lvlh_from_eci: FloatArray
    omega_lvlh: FloatArray

    def __post_init__(self) -> None:
        object.__setattr__(self, "t", float(self.t))
        for name, shape in (
            ("rho_lvlh", (3,)), ("rho_dot_lvlh", (3,)), ("x_att_servicer", (7,)),
            ("x_att_target", (7,)), ("lvlh_from_eci", (3, 3)), ("omega_lvlh", (3,)),
        ):
            object.__setattr__(self, name, frozen_array(getattr(self, name), shape, name))

    @property
    def relative(self) -> FloatArray:
        """``[rho, rho_dot]`` in LVLH, shape (6,), m and m/s (the HCW state ordering)."""
        return np.concatenate([self.rho_lvlh, self.rho_dot_lvlh])


class PlantStep(Protocol):
    """What one :meth:`Plant.step` reports (read-only)."""

    @property
    def truth(self) -> PlantTruth:
        """State at the end of the step."""

    @property
    def force_body_applied(self) -> FloatArray:
        """Clipped force held over the step, servicer body axes, N (LVLH axes when the
        attitude is held in LVLH)."""

    @property
    def torque_body_applied(self) -> FloatArray:
        """Clipped torque held over the step, servicer body axes, N m."""

    @property
    def clipped(self) -> bool:
        """Whether any force or torque axis was clipped."""

    @property
    def min_separation_m(self) -> float:
        """Minimum CoM distance over the step (dense in time), m."""

    @property
    def relative(self) -> FloatArray:
        """``[rho, rho_dot]`` in LVLH at the end of the step, shape (6,)."""


@dataclass(frozen=True, eq=False)
class PlantStepResult:
    """A plain :class:`PlantStep` (for plants without a richer result type)."""

    truth: PlantTruth
    force_body_applied: FloatArray
    torque_body_applied: FloatArray
    clipped: bool
    min_separation_m: float

    @property
    def relative(self) -> FloatArray:
        """``[rho, rho_dot]`` in LVLH at the end of the step, shape (6,)."""
        return self.truth.relative


class Plant(Protocol):
    """A truth plant the closed loop can fly (see the module docstring)."""

    @property
    def params(self) -> PlantParameters:
        """Physical parameters (mass, inertias, actuator bounds, docking points, keep-out)."""

    @property
    def truth(self) -> PlantTruth:
        """The current true state."""

    def reset(self) -> PlantTruth:
        """Return to the initial state the plant was built with; returns that state."""

    def step(self, force_lvlh_cmd: ArrayLike, torque_body_cmd: ArrayLike,
             dt: float) -> PlantStep:
        """Advance ``dt`` s with the LVLH force (N) and body torque (N m) commands held."""


def docking_errors_lvlh(truth: PlantTruth, params: PlantParameters,
                        ) -> tuple[FloatArray, FloatArray]:
    """Docking-point position and velocity error in target LVLH, ``(m, m/s)``, of a
    :class:`PlantTruth` (:func:`mpc_docking.sim.plant.docking_errors` calls it for a plant
    state)::

        e_p = rho + C R_S d_S - C R_T d_T
        e_v = rho_dot + C R_S (w_S x d_S) - omega x (C R_S d_S) - [same for the target]
    """
    C, omega = truth.lvlh_from_eci, truth.omega_lvlh

    def point(x_att: FloatArray, d_body: tuple[float, float, float],
              ) -> tuple[FloatArray, FloatArray]:
        R = C @ rotation_matrix(x_att[3:])
        d = np.asarray(d_body, dtype=float)
        p = R @ d
        return p, R @ cross(x_att[:3], d) - cross(omega, p)

    p_s, v_s = point(truth.x_att_servicer, params.docking_point_servicer_body_m)
    p_t, v_t = point(truth.x_att_target, params.docking_point_target_body_m)
    return truth.rho_lvlh + p_s - p_t, truth.rho_dot_lvlh + v_s - v_t


@dataclass(frozen=True)
class PlantParameters:
    """Physical parameters of the truth plant (validated on construction)."""

    mu_m3ps2: float
    """Gravitational parameter of the central body, m^3/s^2."""
    mass_kg: float
    """Servicer mass M, kg."""
    inertia_servicer_kgm2: Vec3
    """Servicer principal moments of inertia, kg m^2."""
    inertia_target_kgm2: Vec3
    """Target principal moments of inertia, kg m^2."""
    max_thrust_N: float
    """Thrust bound per servicer body axis, N."""
    max_torque_Nm: float
    """Torque bound per servicer body axis, N m."""
    docking_point_servicer_body_m: Vec3
    """Servicer docking point in servicer body axes, m."""
    docking_point_target_body_m: Vec3
    """Target docking point in target body axes, m."""
    keepout_radius_m: float
    """Keep-out distance between the CoMs, ``|rho| >= r_S + r_T``, m."""
    j2: bool = False
    """Add Earth's J2 to the gravity of both spacecraft."""
    gravity_gradient: bool = False
    """Apply the gravity-gradient torque to both bodies (a scenario's ``[orbit]
    gravity_gradient``, on by default there; off here so that a plant built by hand is
    torque-free unless asked)."""
    attitude_held_in_lvlh: bool = False
    """Servicer attitude ideally held in LVLH (dof-3 mode, see the module docstring)."""
    actuator_errors: ActuatorErrors = field(default_factory=ActuatorErrors)
    """Thruster magnitude, misalignment and failure errors (default: ideal)."""
    min_impulse_bit_Ns: float = 0.0
    """Thruster minimum impulse bit per body axis, N s (0: none; see
    :func:`~mpc_docking.sim.actuators.min_impulse`)."""
    port_axis_servicer_body: Vec3 | None = None
    port_up_servicer_body: Vec3 | None = None
    port_axis_target_body: Vec3 | None = None
    port_up_target_body: Vec3 | None = None
    """The ports' axes and clocking references (body axes; None: a radial port at the
    docking point with a derived up-vector, :mod:`mpc_docking.models.ports`): they do not
    act on the dynamics, the capture criteria read them (:meth:`ports`)."""

    @cached_property
    def ports(self) -> tuple[PortFrame, PortFrame]:
        """The servicer's and the target's port frames (resolved once: the capture check
        reads them every step)."""
        return (PortFrame.of(self.docking_point_servicer_body_m, self.port_axis_servicer_body,
                             self.port_up_servicer_body),
                PortFrame.of(self.docking_point_target_body_m, self.port_axis_target_body,
                             self.port_up_target_body))

    def __post_init__(self) -> None:
        for name in ("mu_m3ps2", "mass_kg"):
            if not float(getattr(self, name)) > 0.0:
                raise ValueError(f"{name} must be positive, got {getattr(self, name)!r}")
        for name in ("max_thrust_N", "max_torque_Nm", "keepout_radius_m", "min_impulse_bit_Ns"):
            if not float(getattr(self, name)) >= 0.0:
                raise ValueError(f"{name} must be non-negative, got {getattr(self, name)!r}")
        for name, positive in (
            ("inertia_servicer_kgm2", True), ("inertia_target_kgm2", True),
            ("docking_point_servicer_body_m", False), ("docking_point_target_body_m", False),
        ):
            object.__setattr__(
                self, name, positive_vec3(getattr(self, name), name, positive=positive)
            )
