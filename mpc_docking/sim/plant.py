"""Nonlinear truth plant: two orbits and two rigid bodies, flown by the closed-loop simulation.

Physics (all SI; frames as in :mod:`mpc_docking.sim.orbit`)
------------------------------------------------------------
* Translation of both spacecraft in ECI under two-body gravity, optionally plus Earth's J2,
  each evaluated at its own position (no linearization)::

      r_T'' = g(r_T),        r_S'' = g(r_S) + R(q_S) f_body / M

  The servicer is integrated as the ECI difference ``dr = r_S - r_T`` with
  ``dr'' = g(r_T + dr) - g(r_T) + R(q_S) f_body / M`` (Encke's formulation: the same
  equations, but the integrator's error control then acts on the ~10 m separation rather
  than on the 7000 km radius).
* Attitude of both bodies: Euler's equations and quaternion kinematics
  (the equations of :func:`mpc_docking.models.attitude.attitude_rhs`, written out in scalar
  form for speed and cross-checked against it in the tests) with *inertial* body rates and
  quaternions body -> ECI; the target is torque-free.
* Actuators: zero-order hold like real thrusters.  At the start of a step the commanded
  LVLH force is rotated into the servicer body with the true attitude,
  ``f_body = (C R(q_S))^T f_lvlh`` (``C`` = ECI -> LVLH), each body axis is clipped to
  ``+-max_thrust_N`` and ``f_body`` is held over the step (its ECI direction turns with the
  servicer).  The body torque is clipped per axis to ``+-max_torque_Nm`` and held.
  Thruster errors (:class:`ActuatorErrors`: per-axis magnitude scale, misalignment, an axis
  degraded or lost from a time on) act on the clipped force; the default is ideal.
* Attitude-held mode (``dof = 3`` scenarios, Bevilacqua et al. 2008): the servicer's attitude
  is ideally held aligned with LVLH.  Its attitude states are then not integrated; at the end
  of each step they are set to the LVLH attitude (``q``: LVLH -> ECI, ``w``: the LVLH rate).
  The thrust box acts on LVLH axes and the LVLH force is held in LVLH over the step; torque
  commands must be zero.

Integration: ``scipy.integrate.solve_ivp`` (``DOP853``) over each step with dense output;
quaternions are re-normalized at the end of every step; the minimum CoM separation over the
step is found on the dense output.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field
from typing import Any, Final

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.integrate import solve_ivp
from scipy.optimize import minimize_scalar
from scipy.spatial.transform import Rotation

from mpc_docking.errors import MpcDockingError
from mpc_docking.models.attitude import normalize_quaternion, rotation_matrix
from mpc_docking.scenario import Scenario
from mpc_docking.sim.interface import PlantTruth, docking_errors_lvlh
from mpc_docking.sim.orbit import (
    J2_EARTH,
    R_EARTH_M,
    circular_orbit_state,
    gravity_acceleration_eci,
    inertial_from_relative,
    lvlh_angular_velocity,
    lvlh_basis,
    relative_from_difference,
)
from mpc_docking.sim.truth_kernel import attitude_py, gravity_py, truth_rhs

FloatArray = NDArray[np.float64]
Vec3 = tuple[float, float, float]

TRUTH_STATE_SIZE: Final = 26
"""Length of :meth:`TruthState.to_vector`: r_T, v_T, x_att_T (7), r_S, v_S, x_att_S (7)."""
_IDENTITY_QUATERNION: Final = (0.0, 0.0, 0.0, 1.0)
_SEPARATION_SAMPLES: Final = 16
"""Samples of |rho(t)| per integrator step before the local refinement of the minimum."""


class PlantIntegrationError(MpcDockingError, RuntimeError):
    """The truth plant's ODE integration failed."""


def _frozen_vector(value: ArrayLike, size: int, name: str) -> FloatArray:
    arr = np.array(value, dtype=float)
    if arr.shape != (size,):
        raise ValueError(f"{name} must have shape ({size},), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got {arr}")
    arr.flags.writeable = False
    return arr


@dataclass(frozen=True, eq=False)
class TruthState:
    """True state of both spacecraft at time ``t`` (arrays are copied and made read-only;
    compare states with :meth:`to_vector`, ``==`` is identity).

    Attributes
    ----------
    t : float
        Time since the scenario epoch, s (at ``t = 0`` ECI = target LVLH).
    r_target_eci, v_target_eci : ndarray, shape (3,)
        Target CoM position (m) and velocity (m/s) in ECI.
    x_att_target : ndarray, shape (7,)
        ``[w (rad/s, body rates w.r.t. ECI, body axes), q (body -> ECI, scalar last)]``.
    r_servicer_eci, v_servicer_eci : ndarray, shape (3,)
        Servicer CoM position (m) and velocity (m/s) in ECI.
    x_att_servicer : ndarray, shape (7,)
        Servicer attitude state, same convention as the target's.
    """

    t: float
    r_target_eci: FloatArray
    v_target_eci: FloatArray
    x_att_target: FloatArray
    r_servicer_eci: FloatArray
    v_servicer_eci: FloatArray
    x_att_servicer: FloatArray

    def __post_init__(self) -> None:
        object.__setattr__(self, "t", float(self.t))
        for name, size in (
            ("r_target_eci", 3), ("v_target_eci", 3), ("x_att_target", 7),
            ("r_servicer_eci", 3), ("v_servicer_eci", 3), ("x_att_servicer", 7),
        ):
            object.__setattr__(self, name, _frozen_vector(getattr(self, name), size, name))

    def to_vector(self) -> FloatArray:
        """Flatten to ``[r_T, v_T, x_att_T, r_S, v_S, x_att_S]``, shape (26,) (``t`` excluded)."""
        return np.concatenate([
            self.r_target_eci, self.v_target_eci, self.x_att_target,
            self.r_servicer_eci, self.v_servicer_eci, self.x_att_servicer,
        ])

    @classmethod
    def from_vector(cls, t: float, y: ArrayLike) -> TruthState:
        """Inverse of :meth:`to_vector`; ``t`` in s, ``y`` of shape (26,)."""
        y = np.asarray(y, dtype=float)
        if y.shape != (TRUTH_STATE_SIZE,):
            raise ValueError(f"y must have shape ({TRUTH_STATE_SIZE},), got {y.shape}")
        return cls(t, y[0:3], y[3:6], y[6:13], y[13:16], y[16:19], y[19:26])


def _positive_vec3(value: Vec3, name: str, *, positive: bool) -> Vec3:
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
                           _positive_vec3(self.thrust_scale, "thrust_scale", positive=False))
        if min(self.thrust_scale) < 0.0:
            raise ValueError(f"thrust_scale must be non-negative, got {self.thrust_scale!r}")
        object.__setattr__(self, "misalignment_rotvec_rad", _positive_vec3(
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
    attitude_held_in_lvlh: bool = False
    """Servicer attitude ideally held in LVLH (dof-3 mode, see the module docstring)."""
    actuator_errors: ActuatorErrors = field(default_factory=ActuatorErrors)
    """Thruster magnitude, misalignment and failure errors (default: ideal)."""

    def __post_init__(self) -> None:
        for name in ("mu_m3ps2", "mass_kg"):
            if not float(getattr(self, name)) > 0.0:
                raise ValueError(f"{name} must be positive, got {getattr(self, name)!r}")
        for name in ("max_thrust_N", "max_torque_Nm", "keepout_radius_m"):
            if not float(getattr(self, name)) >= 0.0:
                raise ValueError(f"{name} must be non-negative, got {getattr(self, name)!r}")
        for name, positive in (
            ("inertia_servicer_kgm2", True), ("inertia_target_kgm2", True),
            ("docking_point_servicer_body_m", False), ("docking_point_target_body_m", False),
        ):
            object.__setattr__(
                self, name, _positive_vec3(getattr(self, name), name, positive=positive)
            )


@dataclass(frozen=True, eq=False)
class StepResult:
    """Outcome of one :meth:`TruthPlant.step`.

    Attributes
    ----------
    state : TruthState
        State at the end of the step.
    force_body_applied : ndarray, shape (3,)
        Clipped force held over the step, servicer body axes, N (LVLH axes in
        attitude-held mode); with :class:`ActuatorErrors` the force actually produced.
    torque_body_applied : ndarray, shape (3,)
        Clipped torque held over the step, servicer body axes, N m.
    clipped : bool
        Whether any force or torque axis was clipped.
    min_separation_m : float
        Minimum CoM distance ``|rho(t)|`` over the step (from the dense output), m.
    relative : ndarray, shape (6,)
        ``[rho, rho_dot]`` in LVLH at the end of the step (m, m/s), the HCW state ordering;
        computed before ``r_S`` is rounded to ECI storage, so it may differ from
        :func:`relative_state` of ``state`` by ~ulp(|r|) ~ 1e-9 m.
    truth : PlantTruth
        ``state`` as the plant seam reports it (:mod:`mpc_docking.sim.interface`), with
        ``relative`` as its relative state.
    """

    state: TruthState
    force_body_applied: FloatArray
    torque_body_applied: FloatArray
    clipped: bool
    min_separation_m: float
    relative: FloatArray
    truth: PlantTruth


def target_acceleration(state: TruthState, params: PlantParameters) -> FloatArray:
    """Gravitational acceleration of the target in ECI, m/s^2 (shape (3,))."""
    return gravity_acceleration_eci(state.r_target_eci, params.mu_m3ps2, j2=params.j2)


def relative_state(state: TruthState, params: PlantParameters) -> tuple[FloatArray, FloatArray]:
    """Servicer CoM relative to the target CoM in target LVLH: ``(rho (m), rho_dot (m/s))``.

    ``rho_dot`` is the velocity seen in the rotating LVLH frame (the HCW velocity), see
    :func:`mpc_docking.sim.orbit.relative_state_lvlh`.
    """
    return relative_from_difference(
        state.r_target_eci, state.v_target_eci,
        state.r_servicer_eci - state.r_target_eci, state.v_servicer_eci - state.v_target_eci,
        target_acceleration(state, params),
    )


def plant_truth(state: TruthState, params: PlantParameters,
                relative: ArrayLike | None = None) -> PlantTruth:
    """``state`` as a :class:`~mpc_docking.sim.interface.PlantTruth` (LVLH relative state,
    the attitudes unchanged, the target's LVLH frame and rate); ``relative`` (shape (6,))
    replaces the relative state computed from ``state``."""
    a_t = target_acceleration(state, params)
    if relative is None:
        rel = np.concatenate(relative_state(state, params))
    else:
        rel = np.asarray(relative, dtype=float)
    return PlantTruth(
        t=state.t, rho_lvlh=rel[:3], rho_dot_lvlh=rel[3:],
        x_att_servicer=state.x_att_servicer, x_att_target=state.x_att_target,
        lvlh_from_eci=lvlh_basis(state.r_target_eci, state.v_target_eci),
        omega_lvlh=lvlh_angular_velocity(state.r_target_eci, state.v_target_eci, a_t),
    )


def docking_errors(state: TruthState, params: PlantParameters) -> tuple[FloatArray, FloatArray]:
    """Docking-point position and velocity error in target LVLH, ``(m, m/s)``, of a
    :class:`TruthState`: :func:`~mpc_docking.sim.interface.docking_errors_lvlh` of its
    :func:`plant_truth` (the formulas are there; the same as
    :func:`mpc_docking.models.frames.point_lvlh` /
    :func:`~mpc_docking.models.frames.point_velocity_lvlh` for ``attitude_frame="inertial"``).
    """
    return docking_errors_lvlh(plant_truth(state, params), params)


def lvlh_attitude_state(
    r_t: ArrayLike, v_t: ArrayLike, a_t: ArrayLike, q_hint: ArrayLike | None = None
) -> FloatArray:
    """Attitude state ``[w, q]`` of a body aligned with the target's LVLH frame.

    ``q`` maps body (= LVLH) -> ECI (``R(q) = C^T``), in the hemisphere of ``q_hint`` if
    given; ``w`` is the LVLH angular velocity w.r.t. ECI in LVLH (= body) axes, rad/s.
    """
    C = lvlh_basis(r_t, v_t)
    q = np.asarray(Rotation.from_matrix(C.T).as_quat(), dtype=float)
    if q_hint is not None and float(np.dot(q, np.asarray(q_hint, dtype=float))) < 0.0:
        q = -q
    return np.concatenate([lvlh_angular_velocity(r_t, v_t, a_t), q])


def plant_parameters_from_scenario(scenario: Scenario) -> PlantParameters:
    """Truth-plant parameters of a scenario.

    ``dof = 3`` scenarios (no attitude data) give the attitude-held mode with unit
    placeholder inertias, zero docking points and zero torque bound.
    """
    s, t = scenario.servicer, scenario.target
    common: dict[str, Any] = dict(
        mu_m3ps2=scenario.orbit.gravitational_parameter_m3ps2,
        mass_kg=s.mass_kg,
        max_thrust_N=s.max_thrust_N,
        keepout_radius_m=scenario.keepout_radius_m,
        j2=scenario.orbit.j2,
    )
    if scenario.dof == 3 or s.body is None or t.body is None:
        return PlantParameters(
            inertia_servicer_kgm2=(1.0, 1.0, 1.0), inertia_target_kgm2=(1.0, 1.0, 1.0),
            max_torque_Nm=0.0, docking_point_servicer_body_m=(0.0, 0.0, 0.0),
            docking_point_target_body_m=(0.0, 0.0, 0.0), attitude_held_in_lvlh=True, **common,
        )
    return PlantParameters(
        inertia_servicer_kgm2=s.body.inertia_kgm2, inertia_target_kgm2=t.body.inertia_kgm2,
        max_torque_Nm=float(s.max_torque_Nm if s.max_torque_Nm is not None else 0.0),
        docking_point_servicer_body_m=s.body.docking_point_body_m,
        docking_point_target_body_m=t.body.docking_point_body_m,
        attitude_held_in_lvlh=False, **common,
    )


def initial_truth_state(scenario: Scenario) -> TruthState:
    """True state at ``t = 0`` of a scenario.

    The target is on the circular equatorial orbit of radius ``a`` (:func:`circular_orbit_state`,
    so ECI = LVLH at ``t = 0``); the servicer's LVLH position and rotating-frame velocity are
    converted to ECI exactly (:func:`~mpc_docking.sim.orbit.inertial_from_relative`).
    Quaternions are unchanged (ECI = LVLH at ``t = 0``).  Body rates given w.r.t. LVLH
    (``attitude_frame = "lvlh"``) become inertial rates ``w + R(q)^T [0, 0, n]``,
    ``n = |h| / |r|^2``.  ``dof = 3``: identity quaternions, servicer rates ``[0, 0, n]``
    (held in LVLH), target at rest.
    """
    mu = scenario.orbit.gravitational_parameter_m3ps2
    r_t, v_t = circular_orbit_state(scenario.orbit.semi_major_axis_m, mu)
    a_t = gravity_acceleration_eci(r_t, mu, j2=scenario.orbit.j2)
    omega = lvlh_angular_velocity(r_t, v_t, a_t)
    r_s, v_s = inertial_from_relative(
        r_t, v_t, scenario.servicer.position_lvlh_m, scenario.servicer.velocity_lvlh_mps, a_t
    )

    def attitude(body: Any) -> FloatArray:
        q = normalize_quaternion(body.quaternion)
        w = np.asarray(body.rate_body_radps, dtype=float)
        if scenario.attitude_frame == "lvlh":
            w = w + rotation_matrix(q).T @ omega
        return np.concatenate([w, q])

    s_body, t_body = scenario.servicer.body, scenario.target.body
    if scenario.dof == 3 or s_body is None or t_body is None:
        x_att_s = lvlh_attitude_state(r_t, v_t, a_t, _IDENTITY_QUATERNION)
        x_att_t = np.array([0.0, 0.0, 0.0, *_IDENTITY_QUATERNION])
    else:
        x_att_s, x_att_t = attitude(s_body), attitude(t_body)
    return TruthState(0.0, r_t, v_t, x_att_t, r_s, v_s, x_att_s)


def _clip(value: FloatArray, bound: float) -> tuple[FloatArray, bool]:
    clipped = np.clip(value, -bound, bound)
    return clipped, bool(np.any(clipped != value))


def actuate(p: PlantParameters, R_body_to_lvlh: FloatArray | None, force_lvlh: FloatArray,
            torque_body: FloatArray, t: float) -> tuple[FloatArray, FloatArray, bool]:
    """The actuator model of every plant: the commanded LVLH force in body axes (with
    ``R_body_to_lvlh`` None, attitude held: the body axes are LVLH's), clipped per axis to
    ``max_thrust_N``, then produced by the thrusters with their errors at time ``t``
    (:class:`ActuatorErrors`); the torque clipped per axis to ``max_torque_Nm``.  Returns
    the applied body force (N) and torque (N m) and whether a command was clipped."""
    f = force_lvlh if R_body_to_lvlh is None else R_body_to_lvlh.T @ force_lvlh
    f_body, f_clip = _clip(f, p.max_thrust_N)
    f_body = p.actuator_errors.produced(f_body, t)
    m_body, m_clip = _clip(torque_body, p.max_torque_Nm)
    return f_body, m_body, f_clip or m_clip


class TruthPlant:
    """Stateful nonlinear truth plant; see the module docstring for the physics.

    Satisfies :class:`mpc_docking.sim.interface.Plant` (``reset``, ``truth``, ``step``).

    Parameters
    ----------
    params : PlantParameters
    state : TruthState
        Initial true state.
    rtol, atol : float
        ``solve_ivp`` tolerances.  The servicer is integrated as the ECI offset from the
        target, so ``atol`` (m, m/s, rad/s, -) acts on ~m-scale relative quantities.
    """

    kind = "native"
    """Plant name recorded in the run summary."""

    def __init__(
        self, params: PlantParameters, state: TruthState, *, rtol: float = 1e-10,
        atol: float = 1e-12,
    ) -> None:
        if not (rtol > 0.0 and atol > 0.0):
            raise ValueError(f"rtol and atol must be positive, got {rtol!r}, {atol!r}")
        self._params = params
        self._state = self._initial = state
        self._truth = plant_truth(state, params)
        self._rtol, self._atol = rtol, atol

    @property
    def params(self) -> PlantParameters:
        """The plant's parameters."""
        return self._params

    @property
    def state(self) -> TruthState:
        """The current true state."""
        return self._state

    @property
    def truth(self) -> PlantTruth:
        """The current true state as the plant seam reports it."""
        return self._truth

    def reset(self) -> PlantTruth:
        """Return to the initial state given to the constructor."""
        self._state = self._initial
        self._truth = plant_truth(self._initial, self._params)
        return self._truth

    def step(self, force_lvlh_cmd: ArrayLike, torque_body_cmd: ArrayLike, dt: float) -> StepResult:
        """Advance the plant by ``dt`` seconds with zero-order-hold actuators.

        Parameters
        ----------
        force_lvlh_cmd : array_like, shape (3,)
            Commanded thrust force in target LVLH axes at the start of the step, N.
        torque_body_cmd : array_like, shape (3,)
            Commanded torque in servicer body axes, N m (must be zero in attitude-held mode).
        dt : float
            Step length, s (> 0).
        """
        p, s = self._params, self._state
        f_lvlh = np.asarray(force_lvlh_cmd, dtype=float)
        m_cmd = np.asarray(torque_body_cmd, dtype=float)
        if f_lvlh.shape != (3,) or m_cmd.shape != (3,):
            raise ValueError("force_lvlh_cmd and torque_body_cmd must have shape (3,)")
        if not (np.all(np.isfinite(f_lvlh)) and np.all(np.isfinite(m_cmd))):
            raise ValueError(f"non-finite command: force {f_lvlh}, torque {m_cmd}")
        if not (np.isfinite(dt) and dt > 0.0):
            raise ValueError(f"dt must be positive, got {dt!r}")
        held = p.attitude_held_in_lvlh
        if held and np.any(m_cmd != 0.0):
            raise ValueError("torque commands must be zero when the attitude is held in LVLH")

        R_body_to_lvlh = None if held else (lvlh_basis(s.r_target_eci, s.v_target_eci)
                                            @ rotation_matrix(s.x_att_servicer[3:]))
        f_body, m_body, clipped = actuate(p, R_body_to_lvlh, f_lvlh, m_cmd, s.t)

        rhs = _TruthRhs(p, f_body, m_body)
        y0 = s.to_vector()
        y0[13:19] -= y0[0:6]  # servicer as ECI offset from the target
        sol = solve_ivp(
            rhs, (0.0, dt), y0, method="DOP853", rtol=self._rtol, atol=self._atol,
            dense_output=True,
        )
        if not sol.success:
            raise PlantIntegrationError(f"truth-plant integration failed: {sol.message}")
        y1 = np.array(sol.y[:, -1], dtype=float)
        min_sep = _min_separation(sol.sol, np.asarray(sol.t, dtype=float))

        y1[9:13] = normalize_quaternion(y1[9:13])
        r_t1, v_t1 = y1[0:3], y1[3:6]
        a_t1 = gravity_acceleration_eci(r_t1, p.mu_m3ps2, j2=p.j2)
        rho, rho_dot = relative_from_difference(r_t1, v_t1, y1[13:16], y1[16:19], a_t1)
        if held:
            y1[19:26] = lvlh_attitude_state(r_t1, v_t1, a_t1, s.x_att_servicer[3:])
        else:
            y1[22:26] = normalize_quaternion(y1[22:26])
        y1[13:19] += y1[0:6]
        new_state = TruthState.from_vector(s.t + dt, y1)
        relative = np.concatenate([rho, rho_dot])
        self._state = new_state
        self._truth = plant_truth(new_state, p, relative)
        return StepResult(
            state=new_state,
            force_body_applied=f_body,
            torque_body_applied=m_body,
            clipped=clipped,
            min_separation_m=min_sep,
            relative=relative,
            truth=self._truth,
        )


def _min_separation(dense: Any, ts: FloatArray) -> float:
    """Minimum of ``|dr(t)|`` over ``[ts[0], ts[-1]]`` from the dense output, m.

    Samples every integrator step at :data:`_SEPARATION_SAMPLES` points, then refines the
    best sample with a bounded scalar minimization between its neighbours.
    """
    grid = np.unique(np.concatenate([
        np.linspace(a, b, _SEPARATION_SAMPLES + 1) for a, b in itertools.pairwise(ts)
    ]))

    def sep(t: float) -> float:
        return float(np.linalg.norm(dense(t)[13:16]))

    y = np.asarray(dense(grid))
    d = np.linalg.norm(y[13:16, :], axis=0)
    k = int(np.argmin(d))
    best = float(d[k])
    # |dr| has zero slope where dr . dv = 0; an end sample moving away needs no refinement.
    range_rate = float(y[13:16, k] @ y[16:19, k])
    if (k == 0 and range_rate >= 0.0) or (k == grid.size - 1 and range_rate <= 0.0):
        return best
    lo, hi = grid[max(k - 1, 0)], grid[min(k + 1, grid.size - 1)]
    res = minimize_scalar(sep, bounds=(lo, hi), method="bounded",
                          options={"xatol": 1e-9 * max(hi - lo, 1.0)})
    return min(best, float(res.fun))


class _TruthRhs:
    """Right-hand side of the truth ODE, ``y = [r_T, v_T, x_att_T, dr, dv, x_att_S]``.

    ``dr = r_S - r_T`` and ``dv = v_S - v_T`` in ECI; the actuator values are held.
    """

    def __init__(self, p: PlantParameters, f_body: FloatArray, m_body: FloatArray) -> None:
        self.mu, self.j2, self.held = p.mu_m3ps2, p.j2, p.attitude_held_in_lvlh
        self.J_t, self.J_s = p.inertia_target_kgm2, p.inertia_servicer_kgm2
        self.a_body = f_body / p.mass_kg
        self.m_body = m_body
        self.k_j2 = 1.5 * J2_EARTH * self.mu * R_EARTH_M**2 if self.j2 else 0.0
        self._constants = np.ascontiguousarray(np.r_[
            self.mu, self.k_j2, self.J_t, self.J_s, self.a_body, m_body], dtype=np.float64)

    def __call__(self, _t: float, y: FloatArray) -> FloatArray:
        """``y_dot``: the compiled :func:`~mpc_docking.sim.truth_kernel.truth_rhs` (the
        attitude held in LVLH: :meth:`_call_held`)."""
        if self.held:
            return self._call_held(y)
        return truth_rhs(np.ascontiguousarray(y, dtype=np.float64), self._constants)

    def _call_held(self, y: FloatArray) -> FloatArray:
        """``y_dot`` with the servicer's attitude held in LVLH (its attitude states not
        integrated): the kernel's gravity and attitude equations, in Python floats, and
        the thrust through the LVLH basis."""
        r_t, v_t, dr, dv = y[0:3], y[3:6], y[13:16], y[16:19]
        x, y_, z = (float(c) for c in r_t)
        dx, dy, dz = (float(c) for c in dr)
        g_t = np.array(gravity_py(x, y_, z, self.mu, self.k_j2))
        g_s = np.array(gravity_py(x + dx, y_ + dy, z + dz, self.mu, self.k_j2))
        a_thrust = lvlh_basis(r_t, v_t).T @ self.a_body
        out = np.zeros(26)
        out[0:3], out[3:6], out[13:16], out[16:19] = v_t, g_t, dv, g_s - g_t + a_thrust
        J1, J2, J3 = self.J_t
        attitude_py(y, 6, J1, J2, J3, 0.0, 0.0, 0.0, out)
        return out
