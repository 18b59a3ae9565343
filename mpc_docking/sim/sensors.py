"""Seeded sensors of the servicer: a relative pose sensor, a star tracker and a gyro.

Everything is read from a :class:`~mpc_docking.sim.interface.PlantTruth` (attitudes body ->
ECI with inertial body rates, ``C = lvlh_from_eci``, ``rho`` = servicer minus target CoM in
LVLH).  Frames: ``S`` the servicer body, ``P`` the pose sensor (``R_P_to_S`` its mounting
rotation, identity by default), ``T`` the target body, ``E`` ECI.

Relative pose sensor (lidar / camera), origin at the servicer's CoM (no lever arm)::

    r_P = R_PS^T R_S^T C^T (-rho_lvlh) + n_r,          n_r ~ N(0, sigma_r^2 I_3)      (m)
    q_PT = (q_S (x) q_PS)^-1 (x) q_T (x) exp(n_a),      n_a ~ N(0, sigma_a^2 I_3)      (rad)

``r_P`` is the target CoM seen from the servicer in sensor axes; ``q_PT`` maps target body
-> sensor (scalar last); ``exp(v)`` is the rotation of rotation vector ``v`` (an isotropic
Gaussian rotation vector is the same distribution in any axes, so the target-body
convention loses nothing).  During an outage (closed intervals ``outages_s``) or a seeded
dropout (probability ``dropout_probability`` per sample) there is no pose measurement
(``None``).

Star tracker: ``q_S,meas = q_S (x) exp(n_s)``, ``n_s ~ N(0, sigma_s^2 I_3)`` (servicer body
axes, rad).  Gyro: ``w_meas = w_S + b + n_g`` (servicer body axes, inertial rate, rad/s),
``n_g ~ N(0, sigma_g^2 I_3)`` per reading and ``b`` a constant bias, given or drawn once
``~ N(0, sigma_b^2 I_3)``.

Each noise source has its own random stream (spawned from one seed by
:class:`numpy.random.SeedSequence`), so changing one sensor's settings leaves the others'
draws unchanged.  Sampling: :meth:`SensorSuite.due` says whether a sample is due at ``t``
(the first at ``t_start``, then every ``measurement_period_s``); :meth:`SensorSuite.measure`
samples the given truth (at its own time) and schedules the next sample.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from mpc_docking.models.attitude import rotation_matrix
from mpc_docking.nav.quaternions import qconj, qexp, qmul, same_hemisphere
from mpc_docking.scenario import Navigation
from mpc_docking.sim.interface import PlantTruth

FloatArray = NDArray[np.float64]
Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]

TIME_TOLERANCE_S = 1e-9
"""A sample is due when ``t >= next - TIME_TOLERANCE_S`` (a grid of control periods summed in
floating point lands a few ulps short of the sample times)."""


@dataclass(frozen=True)
class SensorSettings:
    """Sensor models (module docstring); every sigma is 1-sigma per axis, SI units."""

    measurement_period_s: float = 1.0
    """Sampling period of all three sensors, s."""
    pose_position_sigma_m: float = 0.005
    """Pose sensor position noise, m (sensor axes)."""
    pose_attitude_sigma_rad: float = 0.005
    """Pose sensor attitude noise, small rotation vector, rad."""
    star_tracker_sigma_rad: float = 1e-4
    """Star tracker noise, small rotation vector (servicer body axes), rad."""
    gyro_noise_sigma_radps: float = 1e-5
    """Gyro white noise of one reading, rad/s."""
    gyro_bias_sigma_radps: float = 1e-4
    """1-sigma of the gyro bias drawn once when ``gyro_bias_radps`` is None, rad/s."""
    gyro_bias_radps: Vec3 | None = None
    """The gyro's constant bias (servicer body axes), rad/s; None: drawn from the seed."""
    mounting_quaternion: Quat = (0.0, 0.0, 0.0, 1.0)
    """``q_PS``: pose sensor axes -> servicer body axes, scalar last (identity: the sensor
    frame is the servicer body frame)."""
    outages_s: tuple[tuple[float, float], ...] = ()
    """Closed intervals ``[start, end]`` (s) without pose measurements."""
    dropout_probability: float = 0.0
    """Probability that one pose measurement is lost, in [0, 1)."""
    seed: int = 0
    """Seed of the noise, dropout and bias streams."""

    def __post_init__(self) -> None:
        if not (math.isfinite(self.measurement_period_s) and self.measurement_period_s > 0.0):
            raise ValueError(f"measurement_period_s must be positive and finite, got "
                             f"{self.measurement_period_s!r}")
        for name in ("pose_position_sigma_m", "pose_attitude_sigma_rad",
                     "star_tracker_sigma_rad", "gyro_noise_sigma_radps",
                     "gyro_bias_sigma_radps"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"{name} must be non-negative and finite, got {value!r}")
        if self.gyro_bias_radps is not None:
            bias = tuple(float(v) for v in self.gyro_bias_radps)
            if len(bias) != 3 or not all(math.isfinite(v) for v in bias):
                raise ValueError(f"gyro_bias_radps must be 3 finite numbers, got "
                                 f"{self.gyro_bias_radps!r}")
            object.__setattr__(self, "gyro_bias_radps", bias)
        q = np.asarray(self.mounting_quaternion, dtype=float)
        if q.shape != (4,) or not np.all(np.isfinite(q)) or abs(np.linalg.norm(q) - 1.0) > 1e-6:
            raise ValueError(f"mounting_quaternion must be a unit quaternion, got "
                             f"{self.mounting_quaternion!r}")
        object.__setattr__(self, "mounting_quaternion", tuple((q / np.linalg.norm(q)).tolist()))
        outages: list[tuple[float, float]] = []
        for pair in self.outages_s:
            start, end = (float(v) for v in pair)
            if not (math.isfinite(start) and math.isfinite(end) and 0.0 <= start < end):
                raise ValueError(f"outages_s intervals must have 0 <= start < end, got {pair!r}")
            outages.append((start, end))
        object.__setattr__(self, "outages_s", tuple(outages))
        if not 0.0 <= self.dropout_probability < 1.0:
            raise ValueError(f"dropout_probability must lie in [0, 1), got "
                             f"{self.dropout_probability!r}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise ValueError(f"seed must be a non-negative integer, got {self.seed!r}")

    @classmethod
    def from_navigation(cls, navigation: Navigation) -> SensorSettings:
        """The sensors of a scenario's ``[navigation]`` (mode ``filter``'s fields)."""
        return cls(
            measurement_period_s=navigation.measurement_period_s,
            pose_position_sigma_m=navigation.pose_position_sigma_m,
            pose_attitude_sigma_rad=navigation.pose_attitude_sigma_rad,
            star_tracker_sigma_rad=navigation.star_tracker_sigma_rad,
            gyro_noise_sigma_radps=navigation.gyro_noise_sigma_radps,
            gyro_bias_sigma_radps=navigation.gyro_bias_sigma_radps,
            outages_s=navigation.outages_s,
            dropout_probability=navigation.dropout_probability,
            seed=navigation.seed,
        )

    def in_outage(self, t: float) -> bool:
        """Whether ``t`` (s) lies in one of the closed ``outages_s`` intervals."""
        return any(start <= t <= end for start, end in self.outages_s)


@dataclass(frozen=True, eq=False)
class PoseMeasurement:
    """One relative pose measurement (sensor frame ``P``)."""

    position_sensor_m: FloatArray
    """Target CoM relative to the servicer in sensor axes, m (3,)."""
    quaternion_target_to_sensor: FloatArray
    """Target body -> sensor attitude, scalar last (4,)."""


@dataclass(frozen=True, eq=False)
class SensorReadings:
    """What the sensors report at one sample time."""

    t: float
    """Sample time, s."""
    pose: PoseMeasurement | None
    """The relative pose, or None during an outage or a dropout."""
    star_tracker_quaternion: FloatArray
    """Servicer body -> ECI, scalar last (4,)."""
    gyro_rate_body_radps: FloatArray
    """Servicer inertial rate in its body axes, bias and noise included, rad/s (3,)."""


def _noisy(q: FloatArray, sigma: float, rng: np.random.Generator) -> FloatArray:
    """``q (x) exp(n)``, ``n ~ N(0, sigma^2 I_3)`` (the noise in the rotated body's axes),
    in the hemisphere of ``q``."""
    return same_hemisphere(qmul(q, qexp(rng.normal(0.0, sigma, 3))), q)


@dataclass
class SensorSuite:
    """The servicer's seeded sensors (module docstring) sampled from plant truths."""

    settings: SensorSettings = field(default_factory=SensorSettings)
    t_start: float = 0.0
    """Time of the first sample, s."""

    def __post_init__(self) -> None:
        streams = np.random.SeedSequence(self.settings.seed).spawn(5)
        self._pose_rng, self._star_rng, self._gyro_rng, self._drop_rng, bias_rng = (
            np.random.default_rng(s) for s in streams)
        given = self.settings.gyro_bias_radps
        self.gyro_bias_radps: FloatArray = (
            np.array(given, dtype=float) if given is not None
            else bias_rng.normal(0.0, self.settings.gyro_bias_sigma_radps, 3))
        """The gyro's true constant bias, rad/s (given or drawn once)."""
        self._mount = np.array(self.settings.mounting_quaternion, dtype=float)
        self._next = float(self.t_start)

    @property
    def next_sample_s(self) -> float:
        """Time of the next sample, s."""
        return self._next

    def due(self, t: float) -> bool:
        """Whether a sample is due at ``t`` (s)."""
        return t >= self._next - TIME_TOLERANCE_S

    def measure(self, truth: PlantTruth) -> SensorReadings:
        """Sample every sensor at ``truth.t`` and schedule the next sample: the first
        ``t_start + k measurement_period_s`` after ``truth.t`` (samples between calls that
        are further apart than a period are skipped, not made up)."""
        s = self.settings
        t = truth.t
        period = s.measurement_period_s
        k = math.floor((t - self.t_start + TIME_TOLERANCE_S) / period) + 1
        self._next = self.t_start + max(k, 1) * period
        C = np.asarray(truth.lvlh_from_eci)
        xs, xt = np.asarray(truth.x_att_servicer), np.asarray(truth.x_att_target)
        q_ps = qmul(xs[3:], self._mount)  # sensor -> ECI
        # every stream draws the same count per sample, whatever the outcome
        dropped = bool(self._drop_rng.random() < s.dropout_probability)
        n_r = self._pose_rng.normal(0.0, s.pose_position_sigma_m, 3)
        q_pt = _noisy(qmul(qconj(q_ps), xt[3:]), s.pose_attitude_sigma_rad, self._pose_rng)
        q_star = _noisy(xs[3:], s.star_tracker_sigma_rad, self._star_rng)
        gyro = xs[:3] + self.gyro_bias_radps + self._gyro_rng.normal(
            0.0, s.gyro_noise_sigma_radps, 3)
        pose = None
        if not (dropped or s.in_outage(t)):
            r_sensor = rotation_matrix(q_ps).T @ (C.T @ -np.asarray(truth.rho_lvlh))
            pose = PoseMeasurement(position_sensor_m=np.asarray(r_sensor + n_r, dtype=float),
                                   quaternion_target_to_sensor=q_pt)
        return SensorReadings(t=t, pose=pose, star_tracker_quaternion=q_star,
                              gyro_rate_body_radps=np.asarray(gyro, dtype=float))

