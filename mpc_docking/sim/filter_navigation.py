"""The filter-based navigator: seeded sensors, the translation Kalman filter and the target
MEKF behind one call, ``estimate(truth) -> NavigationEstimate``.

Per call with a :class:`~mpc_docking.sim.interface.PlantTruth` at time ``t``:

1. if a sensor sample is due (:class:`~mpc_docking.sim.sensors.SensorSuite`, every
   ``measurement_period_s``), the sensors are read from ``truth`` -- the navigator reads
   nothing else of it but ``lvlh_from_eci`` and ``omega_lvlh`` (the target's orbit, known
   from ephemerides);
2. both filters are predicted to ``t`` (the translation with the body force of the last
   :meth:`FilterNavigator.command`, held in the servicer's body axes since the previous
   call as the thrusters hold it: turned into LVLH by the star tracker's attitude and
   turning at the rate measured between the step's two star-tracker attitudes -- the
   gyro's when no new reading came -- sped up by the applied torque, the navigator's own
   knowledge of the servicer; the target MEKF with the gravity-gradient torque when
   ``gravity_gradient_mean_motion_radps`` is set);
3. with a pose measurement (none during outages and dropouts), the relative position in
   LVLH (:func:`~mpc_docking.nav.translation.relative_position_measurement`, through the
   star tracker's servicer attitude) updates the translation filter and the target's
   inertial attitude (:func:`~mpc_docking.nav.attitude.target_attitude_measurement`) the
   MEKF.

Initialization (the first pose measurement): the relative position and target attitude
from that measurement with their measurement covariances; the relative velocity zero with
``velocity_prior_sigma_mps`` per axis; the target rates zero with ``rate_prior_sigma_radps``
per axis (a tumble faster than about two of those sigmas needs a larger one); the log
inertia ratios from ``target_inertia_prior_kgm2`` with relative sigma
``target_inertia_prior_sigma`` (:func:`~mpc_docking.nav.attitude.log_ratio_prior`).  Before
it, :meth:`FilterNavigator.estimate` raises :class:`NavigationUnavailable`.

Warm-up (what the observation hold ``[navigation] observation_s`` is for).  The attitude is
known to the measurement sigma at once; the rates after a few samples (a rate is the
difference of attitudes: after ``k`` samples of period ``T`` its sigma falls roughly as
``sigma_att sqrt(12 / k^3) / T``); the inertia ratios only through the nutation of the
rates (``df/dp`` is made of products of two rate components): a triaxial body tumbling
about a non-principal axis reveals them within a nutation period or two, a spin about a
principal axis never (their covariance stays at the prior), while attitude and rates still
converge.  The figures measured for the shipped targets are in tests/test_nav_filter.py.

Left out (documented limits): the servicer's own attitude is the star tracker's reading,
not filtered, and its rate the gyro's with the bias not estimated (the filters need only
the servicer's attitude); the pose sensor's lever arm from the servicer's CoM; the
cross-correlation between the two filters through the star tracker's error (1e-4 rad
against pose sigmas of 5e-3: negligible at the default sigmas).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.linalg import block_diag
from scipy.spatial.transform import Rotation

from mpc_docking.errors import MpcDockingError
from mpc_docking.models.attitude import rotation_matrix
from mpc_docking.nav.attitude import (
    GravityGradient,
    TargetAttitudeFilter,
    log_ratio_prior,
    target_attitude_measurement,
)
from mpc_docking.nav.estimate import NavigationEstimate
from mpc_docking.nav.translation import RelativeTranslationFilter, relative_position_measurement
from mpc_docking.scenario import Scenario
from mpc_docking.sim.interface import PlantTruth
from mpc_docking.sim.orbit import J2_EARTH, R_EARTH_M
from mpc_docking.sim.sensors import SensorReadings, SensorSettings, SensorSuite

FloatArray = NDArray[np.float64]
Vec3 = tuple[float, float, float]


class NavigationUnavailable(MpcDockingError):
    """No estimate yet: the navigator has not taken its first pose measurement."""


@dataclass(frozen=True)
class NavigatorSettings:
    """Settings of :class:`FilterNavigator` (SI units)."""

    mean_motion_radps: float
    """Mean motion n of the target's circular orbit, rad/s."""
    servicer_mass_kg: float
    """Servicer mass M (the translation filter's input is a force), kg."""
    target_inertia_prior_kgm2: Vec3
    """Prior principal moments of the target, kg m^2 (their ratios start the filter; their
    first sets the scale of the reported inertia)."""
    target_inertia_prior_sigma: float = 0.2
    """Relative 1-sigma of each prior moment."""
    sensors: SensorSettings = field(default_factory=SensorSettings)
    """The sensor models; the filters assume the same sigmas."""
    acceleration_psd_m2ps3: float = 0.0
    """Translation process noise, white acceleration PSD per LVLH axis, m^2/s^3
    (:mod:`mpc_docking.nav.translation`; :meth:`from_scenario` derives it,
    :func:`unmodelled_acceleration_psd`)."""
    servicer_inertia_kgm2: Vec3 | None = None
    """The servicer's principal moments (its own, known), kg m^2: with the torque given to
    :meth:`FilterNavigator.command`, the turn's angular acceleration (None: constant rate)."""
    input_scale_sigma: float = 0.02
    """Prior 1-sigma of the known input's relative scale error, estimated by the translation
    filter (``[navigation] input_scale_sigma``, :mod:`mpc_docking.nav.translation`)."""
    velocity_prior_sigma_mps: float = 0.05
    """1-sigma per axis of the initial relative velocity (mean zero), m/s."""
    rate_prior_sigma_radps: float = 0.1
    """1-sigma per axis of the target's initial body rates (mean zero), rad/s."""
    rate_psd_rad2ps3: float = 1e-12
    """Target rate process noise (unmodelled torque over inertia), rad^2/s^3."""
    gravity_gradient_mean_motion_radps: float = 0.0
    """Mean motion of the orbit whose gravity-gradient torque the MEKF models on the target
    (``[navigation] model_gravity_gradient`` with ``[orbit] gravity_gradient``), rad/s; 0:
    torque-free (the torque then bounded as rate process noise,
    :func:`gravity_gradient_rate_psd`)."""
    ratio_psd_1ps: float = 0.0
    """Random-walk PSD of the log inertia ratios, 1/s (0: constants)."""
    max_step_s: float = 0.1
    """Longest RK4 step of the MEKF's prediction, s."""
    nutation_gate_sigma: float = 3.0
    """The MEKF learns the inertia ratios only while the target's nutation exceeds this
    many sigmas (:meth:`~mpc_docking.nav.attitude.TargetAttitudeFilter.nutation_significance`)."""

    def __post_init__(self) -> None:
        for name in ("mean_motion_radps", "servicer_mass_kg", "target_inertia_prior_sigma",
                     "velocity_prior_sigma_mps", "rate_prior_sigma_radps", "max_step_s"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"{name} must be positive and finite, got {value!r}")
        for name in ("acceleration_psd_m2ps3", "input_scale_sigma", "rate_psd_rad2ps3",
                     "gravity_gradient_mean_motion_radps",
                     "ratio_psd_1ps", "nutation_gate_sigma"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"{name} must be non-negative and finite, got {value!r}")
        J = tuple(float(v) for v in self.target_inertia_prior_kgm2)
        if len(J) != 3 or not all(math.isfinite(v) and v > 0.0 for v in J):
            raise ValueError(f"target_inertia_prior_kgm2 must be 3 positive moments, got "
                             f"{self.target_inertia_prior_kgm2!r}")
        object.__setattr__(self, "target_inertia_prior_kgm2", J)
        s = self.sensors
        for name in ("pose_position_sigma_m", "pose_attitude_sigma_rad",
                     "star_tracker_sigma_rad"):
            if not getattr(s, name) > 0.0:
                raise ValueError(f"sensors.{name} must be positive for the filters")

    @classmethod
    def from_scenario(cls, scenario: Scenario, **overrides: object) -> NavigatorSettings:
        """The settings of a dof-6 scenario's ``[navigation]``: its sensors, the servicer's
        mass, the mean motion, the inertia prior (``target_inertia_prior_kgm2``, else the
        scenario's target inertia: the truth) and ``overrides`` of the other fields."""
        nav, body = scenario.navigation, scenario.target.body
        if body is None:
            raise ValueError("the filter navigator needs a dof-6 scenario (target attitude)")
        prior = nav.target_inertia_prior_kgm2 or body.inertia_kgm2
        values: dict[str, object] = dict(
            mean_motion_radps=scenario.orbit.mean_motion_radps,
            servicer_mass_kg=scenario.servicer.mass_kg, target_inertia_prior_kgm2=prior,
            target_inertia_prior_sigma=nav.target_inertia_prior_sigma,
            input_scale_sigma=nav.input_scale_sigma,
            servicer_inertia_kgm2=(scenario.servicer.body.inertia_kgm2
                                   if scenario.servicer.body is not None else None),
            sensors=SensorSettings.from_navigation(nav))
        values["acceleration_psd_m2ps3"] = (
            nav.acceleration_psd_m2ps3 if nav.acceleration_psd_m2ps3 is not None
            else unmodelled_acceleration_psd(
                scenario.orbit.mean_motion_radps, scenario.orbit.semi_major_axis_m,
                float(np.linalg.norm(scenario.servicer.position_lvlh_m)),
                scenario.maneuver.tf_max_s, j2=scenario.orbit.j2))
        if scenario.orbit.gravity_gradient and nav.model_gravity_gradient:
            values["gravity_gradient_mean_motion_radps"] = scenario.orbit.mean_motion_radps
        elif scenario.orbit.gravity_gradient:
            values["rate_psd_rad2ps3"] = max(
                cls.rate_psd_rad2ps3, gravity_gradient_rate_psd(
                    scenario.orbit.mean_motion_radps, prior,
                    float(np.linalg.norm(body.rate_body_radps))))
        values.update(overrides)
        return cls(**values)  # type: ignore[arg-type]

    @property
    def target_attitude_sigma_rad(self) -> float:
        """Isotropic 1-sigma of the target's inertial attitude measurement (pose attitude
        and star tracker), rad."""
        return math.hypot(self.sensors.pose_attitude_sigma_rad,
                          self.sensors.star_tracker_sigma_rad)


def unmodelled_acceleration_psd(mean_motion_radps: float, semi_major_axis_m: float,
                                range_m: float, duration_s: float, *, j2: bool) -> float:
    """The translation filter's process noise for what the truth plants add to HCW, m^2/s^3
    (:mod:`mpc_docking.nav.translation`): the nonlinear relative gravity's second order
    ``3 n^2 rho^2 / a`` and, with J2, its differential acceleration ``6 J2 n^2 (R_E / a)^2
    rho``, at the start range ``rho`` (the largest of an approach), as a bias ``b`` held over
    the maneuver's ``duration_s``: ``q = b^2 T``."""
    n2 = mean_motion_radps**2
    b = 3.0 * n2 * range_m**2 / semi_major_axis_m
    if j2:
        b += 6.0 * J2_EARTH * n2 * (R_EARTH_M / semi_major_axis_m) ** 2 * range_m
    return b * b * duration_s


def gravity_gradient_rate_psd(mean_motion_radps: float, inertia_kgm2: Vec3,
                              rate_radps: float) -> float:
    """The MEKF's rate process noise for the gravity-gradient torque its torque-free model
    leaves out, rad^2/s^3.

    The torque is at most ``1.5 n^2 (J_max - J_min)`` (:func:`~mpc_docking.models.attitude.
    gravity_gradient_torque`), so the unmodelled angular acceleration is at most
    ``alpha = 1.5 n^2 (J_max - J_min) / J_min`` (the prior's moments).  It turns with the
    tumble relative to the local vertical, by a radian in ``tau = 1 / |w|`` (``1 / n`` for
    a target at rest).  A random walk of PSD ``q`` grows the rate's variance by ``q tau``
    over ``tau``, the torque its error by ``alpha tau``: ``q = alpha^2 tau`` matches the
    two there."""
    J = np.asarray(inertia_kgm2, dtype=float)
    alpha = 1.5 * mean_motion_radps**2 * float(np.max(J) - np.min(J)) / float(np.min(J))
    tau = 1.0 / max(rate_radps, mean_motion_radps)
    return alpha**2 * tau


class FilterNavigator:
    """Sensors and filters behind ``estimate(truth)`` (module docstring)."""

    def __init__(self, settings: NavigatorSettings, *, t_start: float = 0.0) -> None:
        self.settings = settings
        self.sensors = SensorSuite(settings.sensors, t_start)
        self.translation = RelativeTranslationFilter(
            settings.mean_motion_radps, settings.servicer_mass_kg,
            settings.acceleration_psd_m2ps3, settings.input_scale_sigma,
            # the force's attitude (white) and the turn from two attitudes: the end's error
            # grows as tau / dt over the step, sqrt(2) sigma at its end: variance
            # sigma^2 (1 + 2/3) on average
            settings.sensors.star_tracker_sigma_rad * math.sqrt(5.0 / 3.0), 0.0)
        self.attitude = TargetAttitudeFilter(settings.rate_psd_rad2ps3,
                                             settings.ratio_psd_1ps, settings.max_step_s,
                                             settings.nutation_gate_sigma)
        self._force = np.zeros(3)
        self._turn: FloatArray | None = None
        self._turn_accel: FloatArray | None = None
        self._force_attitude: FloatArray | None = None
        self._frame: tuple[FloatArray, FloatArray] | None = None
        """``(lvlh_from_eci, omega_lvlh)`` at the last estimate (the orbit's ephemeris)."""
        self._servicer: FloatArray | None = None
        self._last_pose = math.nan
        self._updates = 0
        self.last_readings: SensorReadings | None = None
        """The readings of the last sample taken (None before the first)."""

    @property
    def initialized(self) -> bool:
        """Whether the first pose measurement has been taken."""
        return self.translation.initialized

    def command(self, force_body_N: ArrayLike, torque_body_Nm: ArrayLike | None = None) -> None:
        """The thrust force in the servicer's body axes (N) held from the last
        :meth:`estimate` call's time on, the translation filter's known input (pass the
        applied force where it is known, as an accelerometer measures it).  It enters the
        filter in LVLH through the last star-tracker attitude, and turning with the body
        at the last gyro rate relative to LVLH (``C R(q) w - omega_lvlh``; replaced at the
        next estimate by the turn measured between two star-tracker attitudes,
        :meth:`_measured_turn`) -- and, given the
        torque held with it (N m, body axes) and ``servicer_inertia_kgm2``, with the body's
        angular acceleration ``J^-1 (tau - w x J w)`` (a turn that speeds up over the step:
        at 1 N m on 1000 kg m^2 it is 1e-3 rad/s^2, 2 mrad of the force's direction after a
        2 s step, far above the star tracker's 0.1 mrad)."""
        f = np.asarray(force_body_N, dtype=float).reshape(3)
        if not np.all(np.isfinite(f)):
            raise ValueError(f"force must be finite, got {f}")
        self._turn_accel = None
        if self._servicer is None or self._frame is None:
            # no servicer attitude yet, so no filter to predict either: the translation
            # filter starts from the first pose measurement, after this force
            self._force, self._turn, self._force_attitude = np.zeros(3), None, None
            return
        C, omega_lvlh = self._frame
        R = C @ rotation_matrix(self._servicer[3:])  # body -> LVLH
        self._force, self._force_attitude = R @ f, R
        w = self._servicer[:3]
        self._turn = R @ w - omega_lvlh
        J = self.settings.servicer_inertia_kgm2
        if torque_body_Nm is not None and J is not None:
            m = np.asarray(torque_body_Nm, dtype=float).reshape(3)
            if not np.all(np.isfinite(m)):
                raise ValueError(f"torque must be finite, got {m}")
            Jv = np.asarray(J, dtype=float)
            self._turn_accel = R @ ((m - np.cross(w, Jv * w)) / Jv)

    def _measured_turn(self, truth: PlantTruth, readings: SensorReadings | None) -> None:
        """With a new star-tracker reading, the turn rate of the last force's step from the
        two attitudes at its ends (``W = (phi - Wdot dt^2 / 2) / dt``, ``phi`` the rotation
        vector of ``R(t) R(t0)^T`` in LVLH) instead of the gyro's: the gyro's bias turns the
        force by ``b tau`` the same way step after step -- a coherent error the filter would
        integrate (2e-4 rad/s of bias on a 0.04 N approach thrust: 3e-5 m/s in 400 s) --, the
        star tracker's error is white."""
        R0 = self._force_attitude
        dt = truth.t - self.translation.t
        if readings is None or R0 is None or self._turn is None or not dt > 0.0:
            return
        R1 = np.asarray(truth.lvlh_from_eci, dtype=float) @ rotation_matrix(
            readings.star_tracker_quaternion)
        phi = Rotation.from_matrix(R1 @ R0.T).as_rotvec()
        Wd = np.zeros(3) if self._turn_accel is None else self._turn_accel
        self._turn = (phi - 0.5 * Wd * dt * dt) / dt

    def estimate(self, truth: PlantTruth) -> NavigationEstimate:
        """The estimate at ``truth.t`` (module docstring); raises
        :class:`NavigationUnavailable` before the first pose measurement."""
        t = truth.t
        readings = self.sensors.measure(truth) if self.sensors.due(t) else None
        nis_x: float | None = None
        nis_a: float | None = None
        if readings is not None:
            self.last_readings = readings
            self._servicer = np.concatenate([readings.gyro_rate_body_radps,
                                             readings.star_tracker_quaternion])
        if self.initialized:
            self._measured_turn(truth, readings)
            self.translation.predict(t, self._force, turn_rate_lvlh_radps=self._turn,
                                     turn_accel_lvlh_radps2=self._turn_accel)
            n_gg = self.settings.gravity_gradient_mean_motion_radps
            self.attitude.predict(t, GravityGradient.from_lvlh(n_gg, self._frame[0])
                                  if n_gg > 0.0 and self._frame is not None else None)
        self._frame = (np.asarray(truth.lvlh_from_eci, dtype=float),
                       np.asarray(truth.omega_lvlh, dtype=float))
        pose = readings.pose if readings is not None else None
        if pose is not None and readings is not None:
            s = self.settings
            z, R = relative_position_measurement(
                pose.position_sensor_m, readings.star_tracker_quaternion, truth.lvlh_from_eci,
                position_sigma_m=s.sensors.pose_position_sigma_m,
                attitude_sigma_rad=s.sensors.star_tracker_sigma_rad,
                mounting_quaternion=s.sensors.mounting_quaternion)
            q_t = target_attitude_measurement(pose.quaternion_target_to_sensor,
                                              readings.star_tracker_quaternion,
                                              s.sensors.mounting_quaternion)
            sigma_a = s.target_attitude_sigma_rad
            if not self.initialized:
                self._initialize(t, z, R, q_t, sigma_a)
            else:
                nis_x = self.translation.update(z, R)
                if float(q_t @ self.attitude.x_att[3:]) < 0.0:
                    q_t = -q_t
                if self.attitude.attitude_lost:  # a long outage: restart the attitude
                    self.attitude.reacquire(q_t, sigma_a)
                else:
                    nis_a = self.attitude.update(q_t, sigma_a)
            self._last_pose = t
            self._updates += 1
        if not self.initialized or self._servicer is None:
            raise NavigationUnavailable(f"no pose measurement yet at t = {t:.3f} s")
        return NavigationEstimate(
            t=t, relative_lvlh=self.translation.x, relative_cov_lvlh=self.translation.P,
            target_x_att=self.attitude.x_att, target_log_inertia_ratios=self.attitude.p,
            target_error_cov=self.attitude.P,
            inertia_scale_kgm2=self.settings.target_inertia_prior_kgm2[0],
            servicer_x_att=self._servicer, lvlh_from_eci=truth.lvlh_from_eci,
            omega_lvlh=truth.omega_lvlh, nis_translation=nis_x, nis_attitude=nis_a,
            last_measurement_s=self._last_pose, pose_updates=self._updates)

    def _initialize(self, t: float, z: FloatArray, R: FloatArray, q_t: FloatArray,
                    sigma_a: float) -> None:
        """Both filters from the first pose measurement and the priors (module docstring)."""
        s = self.settings
        self.translation.initialize(
            t, np.concatenate([z, np.zeros(3)]),
            block_diag(R, s.velocity_prior_sigma_mps**2 * np.eye(3)))
        p0, P_p = log_ratio_prior(s.target_inertia_prior_kgm2, s.target_inertia_prior_sigma)
        self.attitude.initialize(
            t, np.concatenate([np.zeros(3), q_t]), p0,
            block_diag(sigma_a**2 * np.eye(3), s.rate_prior_sigma_radps**2 * np.eye(3), P_p))
