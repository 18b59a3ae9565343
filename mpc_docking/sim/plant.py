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
  quaternions body -> ECI.  With ``gravity_gradient`` (the scenario's ``[orbit]
  gravity_gradient``, on by default) each body feels the gravity-gradient torque of its own
  position, ``T = 3 mu / |r|^5 r_b x (J r_b)`` with ``r_b`` the body's ECI position in its
  axes (:func:`~mpc_docking.models.attitude.gravity_gradient_torque`; for the servicer
  ``r_T + dr``); the servicer adds its commanded torque.  Without it the target is
  torque-free.
* Actuators: zero-order hold like real thrusters.  At the start of a step the commanded
  LVLH force is rotated into the servicer body with the true attitude,
  ``f_body = (C R(q_S))^T f_lvlh`` (``C`` = ECI -> LVLH), each body axis is clipped to
  ``+-max_thrust_N`` and ``f_body`` is held over the step (its ECI direction turns with the
  servicer).  The body torque is clipped per axis to ``+-max_torque_Nm`` and held.
  A thruster minimum impulse bit (``[servicer] min_impulse_bit_Ns``, default 0 = none)
  rounds each axis's impulse below the bit to 0 or the bit
  (:func:`~mpc_docking.sim.actuators.min_impulse`).
  Thruster errors (:class:`ActuatorErrors`: per-axis magnitude scale, misalignment, an axis
  degraded or lost from a time on) act on the clipped force; the default is ideal.
* Attitude-held mode (``dof = 3`` scenarios, Bevilacqua et al. 2008): the servicer's attitude
  is ideally held aligned with LVLH.  Its attitude states are then not integrated; at the end
  of each step they are set to the LVLH attitude (``q``: LVLH -> ECI, ``w``: the LVLH rate).
  The thrust box acts on LVLH axes and the LVLH force is held in LVLH over the step; torque
  commands must be zero.

Effects modelled, and left out
------------------------------
Modelled: the nonlinear two-body gravity of both spacecraft (no HCW linearization), Earth's
J2 (option), the gravity-gradient torque on both bodies (option, on by default), rigid
bodies with constant principal inertias, zero-order-hold thrust held in body axes and
clipped per axis, the clipped body torque, thruster scale, misalignment and axis-failure
errors, a thruster minimum impulse bit (option).  Left out (each would be a disturbance
the MPC corrects, not modelled anywhere): atmospheric drag (and differential drag), solar
radiation pressure, third bodies (Sun, Moon), zonal and tesseral harmonics beyond J2,
magnetic and aerodynamic torques, the orbit-attitude coupling of finite bodies (the
gravity-gradient *force*), flexible modes, fuel slosh, mass and inertia depletion (constant
mass), thruster offsets from the CoM (the force makes no torque), actuator dynamics (rise
time, pulse shape within a step, wheel momentum), plume impingement and contact dynamics
at capture.  docs/theory.md has the same list beside the controller's model.

Integration: ``scipy.integrate.solve_ivp`` (``DOP853``) over each step with dense output;
quaternions are re-normalized at the end of every step; the minimum CoM separation over the
step is found on the dense output.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from typing import Any, Final

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.integrate import solve_ivp
from scipy.optimize import minimize_scalar
from scipy.spatial.transform import Rotation

from mpc_docking.errors import MpcDockingError
from mpc_docking.models.attitude import normalize_quaternion, rotation_matrix
from mpc_docking.scenario import Scenario
from mpc_docking.sim.actuators import actuate, check_command
from mpc_docking.sim.interface import PlantParameters, PlantTruth, docking_errors_lvlh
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
from mpc_docking.sim.truth_kernel import attitude_py, gravity_gradient_py, gravity_py, truth_rhs
from mpc_docking.util.arrays import frozen_array

FloatArray = NDArray[np.float64]

TRUTH_STATE_SIZE: Final = 26
"""Length of :meth:`TruthState.to_vector`: r_T, v_T, x_att_T (7), r_S, v_S, x_att_S (7)."""
_IDENTITY_QUATERNION: Final = (0.0, 0.0, 0.0, 1.0)
_SEPARATION_SAMPLES: Final = 16
"""Samples of |rho(t)| per integrator step before the local refinement of the minimum."""


class PlantIntegrationError(MpcDockingError, RuntimeError):
    """The truth plant's ODE integration failed."""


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
            object.__setattr__(self, name, frozen_array(getattr(self, name), (size,), name))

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
        gravity_gradient=scenario.orbit.gravity_gradient,
        min_impulse_bit_Ns=s.min_impulse_bit_Ns,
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
        port_axis_servicer_body=s.body.port_axis_body, port_up_servicer_body=s.body.port_up_body,
        port_axis_target_body=t.body.port_axis_body, port_up_target_body=t.body.port_up_body,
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
        f_lvlh, m_cmd = check_command(force_lvlh_cmd, torque_body_cmd, dt)
        held = p.attitude_held_in_lvlh
        if held and np.any(m_cmd != 0.0):
            raise ValueError("torque commands must be zero when the attitude is held in LVLH")

        R_body_to_lvlh = None if held else (lvlh_basis(s.r_target_eci, s.v_target_eci)
                                            @ rotation_matrix(s.x_att_servicer[3:]))
        f_body, m_body, clipped = actuate(p, R_body_to_lvlh, f_lvlh, m_cmd, s.t, dt)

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
        self.gg = p.gravity_gradient
        self.J_t, self.J_s = p.inertia_target_kgm2, p.inertia_servicer_kgm2
        self.a_body = f_body / p.mass_kg
        self.m_body = m_body
        self.k_j2 = 1.5 * J2_EARTH * self.mu * R_EARTH_M**2 if self.j2 else 0.0
        self._constants = np.ascontiguousarray(np.r_[
            self.mu, self.k_j2, self.J_t, self.J_s, self.a_body, m_body, float(self.gg)],
            dtype=np.float64)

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
        qi, qj, qk, ql = (float(c) for c in y[9:13])
        m1, m2, m3 = (gravity_gradient_py(x, y_, z, qi, qj, qk, ql, J1, J2, J3, self.mu)
                      if self.gg else (0.0, 0.0, 0.0))
        attitude_py(y, 6, J1, J2, J3, m1, m2, m3, out)
        return out
