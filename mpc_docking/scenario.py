"""Scenarios: frozen, validated descriptions of a docking or rendezvous problem.

A scenario is a TOML file (see ``scenarios/``) with the sections below; every quantity is
SI and its unit is part of its name.  :func:`load_scenario` returns a :class:`Scenario` or
raises one :class:`~mpc_docking.errors.ScenarioError` naming the field, the value and the
reason.  Sections ``[mpc]``, ``[navigation]``, ``[capture]``, ``[simulation]`` and
``[dispersions]`` (the Monte Carlo variations of ``mpc-docking campaign``) are optional
(defaults documented per field); everything else is required, and unknown keys are rejected.

``dof = 6`` is the docking problem of Michael et al. (2013): translation plus attitude of
servicer and target.  ``dof = 3`` is the rendezvous problem of Bevilacqua et al. (2008): the
chaser's attitude is held in LVLH, so no attitude fields are given and the thrust box acts on
LVLH axes.

The module is the file format: a frozen dataclass per section with each field's unit and
meaning in its docstring (the report's parameter tables and the README read them), and the
validation beside it -- long because the format is, in one place so that a field, its
default and its check are read together.
"""

from __future__ import annotations

import math
import os
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any, Final, Literal, cast, get_args

import numpy as np

from mpc_docking.errors import ScenarioError
from mpc_docking.models.conventions import ATTITUDE_FRAMES, AttitudeFrame, mean_motion
from mpc_docking.models.ports import PortFrame

Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]
PlantKind = Literal["native", "basilisk"]
PLANT_KINDS: Final[tuple[str, ...]] = get_args(PlantKind)
"""Names accepted by ``--plant`` and the scenario's ``[simulation] plant``."""
CostKind = Literal["bolza", "fuel", "fuel_l1", "energy", "time_fuel"]
COSTS_6DOF: tuple[CostKind, ...] = ("bolza",)
COSTS_3DOF: tuple[CostKind, ...] = ("fuel", "fuel_l1", "energy", "time_fuel")
QUATERNION_NORM_TOL = 1e-6
"""Largest accepted | ||q|| - 1 | of an input quaternion (the paper's printed q0 is 7.8e-7 off)."""
SUBPROBLEM_NONZEROS_PER_INTERVAL = 243
"""Constraint-matrix nonzeros of the dof-6 docking subproblem per interval (24 300 081 at
N = 100 000: the subproblem is banded, its size linear in N)."""
PLAN_BYTES_PER_INTERVAL = 1_200_000
"""Peak memory of a plan per grid interval, bytes: the measured growth of the peak resident
set over a dof-6 SCP solve on the default scenario is 75 kB per interval after 2 iterations
and 1.14 MB after 40 (N = 2000 and 8000, Clarabel; it grows with the iterations), rounded
up.  Conservative for dof 3 (one smaller convex program)."""
PLAN_MEMORY_FRACTION = 0.8
"""Share of the machine's memory a plan may take (:func:`max_n_intervals`)."""
_FALLBACK_MEMORY_BYTES = 8 * 2**30


def memory_bytes() -> int:
    """Memory available to this process, bytes: physical memory, or the cgroup limit if lower
    (8 GiB when neither can be read)."""
    sizes: list[int] = []
    try:
        sizes.append(int(os.sysconf("SC_PHYS_PAGES")) * int(os.sysconf("SC_PAGE_SIZE")))
    except (AttributeError, OSError, ValueError):
        pass
    try:
        raw = Path("/sys/fs/cgroup/memory.max").read_text().strip()
        if raw.isdigit():
            sizes.append(int(raw))
    except OSError:
        pass
    sizes = [v for v in sizes if v > 0]
    return min(sizes) if sizes else _FALLBACK_MEMORY_BYTES


def max_n_intervals(memory: int | None = None) -> int:
    """Largest grid size N a plan can be solved at in ``memory`` bytes (default
    :func:`memory_bytes`): ``PLAN_MEMORY_FRACTION * memory / PLAN_BYTES_PER_INTERVAL``."""
    mem = memory_bytes() if memory is None else memory
    return max(2, int(PLAN_MEMORY_FRACTION * mem // PLAN_BYTES_PER_INTERVAL))


def n_intervals_problem(n: int, memory: int | None = None) -> str | None:
    """Why grid size ``n`` cannot be solved in memory (one phrase), or None if it can."""
    limit = max_n_intervals(memory)
    if n <= limit:
        return None
    mem = memory_bytes() if memory is None else memory
    if n > 10**15:  # beyond float formatting; no machine comes near
        return (f"too large to solve in memory: {PLAN_MEMORY_FRACTION:.0%} of this machine's "
                f"{mem / 2**30:.1f} GiB allows at most N = {limit}")
    need = n * PLAN_BYTES_PER_INTERVAL / 1e9
    return (f"too large to solve in memory: a plan needs about "
            f"{PLAN_BYTES_PER_INTERVAL / 1e6:.1f} MB per interval ({need:.3g} GB "
            f"at N = {n}, about {n * SUBPROBLEM_NONZEROS_PER_INTERVAL:,} nonzeros per "
            "subproblem) and "
            f"{PLAN_MEMORY_FRACTION:.0%} of this machine's {mem / 2**30:.1f} GiB allows at most "
            f"N = {limit}")


@dataclass(frozen=True)
class Orbit:
    """The target's circular reference orbit."""

    semi_major_axis_m: float
    """Orbit radius a, m (Michael et al.: 7 071 000)."""
    gravitational_parameter_m3ps2: float
    """GM of the central body, m^3/s^2 (Michael et al.: 398e12)."""
    j2: bool = False
    """Add Earth's J2 to the truth plant's gravity (prediction models stay HCW)."""
    gravity_gradient: bool = True
    """Apply the gravity-gradient torque ``3 mu / |r|^5 r_b x (J r_b)`` to both bodies in the
    truth plants (native and Basilisk).  The controller's models stay torque-free (the
    target's predicted tumble is Euler's torque-free motion): the torque is a disturbance
    the receding horizon corrects (docs/theory.md gives its size and its measured cost)."""

    @property
    def mean_motion_radps(self) -> float:
        """Mean motion n = sqrt(GM / a^3), rad/s."""
        return mean_motion(self.semi_major_axis_m, self.gravitational_parameter_m3ps2)


@dataclass(frozen=True)
class RigidBody:
    """Attitude properties and initial attitude state of one spacecraft (dof = 6)."""

    inertia_kgm2: Vec3
    """Principal moments of inertia [J11, J22, J33], kg m^2."""
    docking_point_body_m: Vec3
    """Docking point (the port's position) in body axes, m."""
    quaternion: Quat
    """Initial body -> reference quaternion, scalar last (normalized on load)."""
    rate_body_radps: Vec3
    """Initial body rates w.r.t. the reference frame of ``attitude_frame``, rad/s."""
    port_axis_body: Vec3 | None = None
    """The port's outward axis in body axes (unit on load); None: radial, the docking
    point's direction (:mod:`mpc_docking.models.ports`)."""
    port_up_body: Vec3 | None = None
    """The port's clocking reference in body axes (unit, orthogonal to the axis on load);
    None: derived from the axis (:func:`~mpc_docking.models.ports.derived_up`)."""

    @property
    def port(self) -> PortFrame:
        """The docking port as a frame (position, axis, up-vector)."""
        return PortFrame.of(self.docking_point_body_m, self.port_axis_body, self.port_up_body)


@dataclass(frozen=True)
class Servicer:
    """The controlled spacecraft."""

    mass_kg: float
    """Mass M, kg."""
    max_thrust_N: float
    """Thrust bound per body axis, ||R^T v||_inf <= v_max, N."""
    safety_radius_m: float
    """Radius of the servicer's keep-out sphere, m (0 allowed: no keep-out)."""
    position_lvlh_m: Vec3
    """Initial position of the servicer's CoM in target LVLH, m."""
    velocity_lvlh_mps: Vec3
    """Initial velocity in target LVLH (seen in the rotating frame), m/s."""
    max_torque_Nm: float | None = None
    """Torque bound per body axis, N m (dof = 6 only)."""
    body: RigidBody | None = None
    """Attitude properties (dof = 6 only)."""
    min_impulse_bit_Ns: float = 0.0
    """Thruster minimum impulse bit per body axis, N s (0: none): in the truth plants an
    axis's impulse below it over a control period becomes 0 or the bit, whichever is nearer
    (:func:`mpc_docking.sim.actuators.min_impulse`); the controller's model does not know
    it.  At most ``max_thrust_N * control_period_s``."""


@dataclass(frozen=True)
class Target:
    """The uncontrolled target; its CoM is the origin of LVLH."""

    safety_radius_m: float
    """Radius of the target's keep-out sphere, m (0 allowed)."""
    body: RigidBody | None = None
    """Attitude properties (dof = 6 only)."""


@dataclass(frozen=True)
class Maneuver:
    """The optimal-control problem: horizon, grid and cost."""

    cost: CostKind
    """``bolza`` (dof 6: mu_tf tf + mu_v int||v||^2 + mu_m int||m||^2); dof 3: ``fuel``
    (int ||u||_2), ``fuel_l1`` (sum |u_k|), ``energy`` (int ||u||^2), ``time_fuel``
    ((1 - w) tf + w int ||u||^2, Bevilacqua et al. Eq. 35)."""
    n_intervals: int
    """Number N of zero-order-hold control intervals."""
    tf_min_s: float
    """Lower end of the free-final-time search, s."""
    tf_max_s: float
    """Latest allowed final time, s (Michael et al.: 420)."""
    tf_s: float | None = None
    """Fixed final time, s; ``None`` leaves tf free in [tf_min_s, tf_max_s]."""
    mu_tf: float = 0.0
    """Bolza weight on tf, 1/s."""
    mu_v: float = 1.0
    """Bolza weight on int ||v||^2 dt, 1/(N^2 s)."""
    mu_m: float = 1.0
    """Bolza weight on int ||m||^2 dt, 1/(N^2 m^2 s)."""
    weight_w: float = 0.5
    """Weight w of the time_fuel cost, in [0, 1]."""
    final_position_lvlh_m: Vec3 | None = None
    """Required final position (dof 3), m."""
    final_velocity_lvlh_mps: Vec3 | None = None
    """Required final velocity (dof 3), m/s."""


@dataclass(frozen=True)
class MpcSettings:
    """Receding-horizon controller settings (section ``[mpc]``, optional)."""

    control_period_s: float = 2.0
    """Control period Ts, s."""
    scp_iterations: int = 2
    """SCP iterations per control step (real-time iteration)."""
    min_horizon_intervals: int = 10
    """Periods ahead to re-schedule a missed docking, intervals."""
    time_budget_s: float = 1.0
    """Compute budget of one control step (CPU time of the controller's thread, as on a
    dedicated flight computer), s; past it the controller falls back."""


NavigationMode = Literal["truth", "noise", "filter"]
NAVIGATION_MODES: Final[tuple[str, ...]] = get_args(NavigationMode)
"""Values of ``[navigation] mode``."""


@dataclass(frozen=True)
class Navigation:
    """Navigation (section ``[navigation]``, optional: perfect by default).

    Three modes: ``truth`` (the default: the controller is handed the truth), ``noise`` (the
    truth plus the white errors of the four ``*_sigma`` fields below; what ``--noise``
    flies, :mod:`mpc_docking.sim.navigation`) and ``filter`` (seeded sensors,
    :mod:`mpc_docking.sim.sensors`, and the estimators of :mod:`mpc_docking.nav`, with the
    ``pose_*``, ``star_tracker_*``, ``gyro_*``, outage and prior fields).  The fields of one
    mode are ignored by the others.
    """

    seed: int = 0
    """Seed of the noise generator (and of the sensors in mode ``filter``)."""
    position_sigma_m: float = 0.0
    """1-sigma relative-position error per axis, m."""
    velocity_sigma_mps: float = 0.0
    """1-sigma relative-velocity error per axis, m/s."""
    attitude_sigma_rad: float = 0.0
    """1-sigma target attitude error per axis (small rotation vector), rad."""
    rate_sigma_radps: float = 0.0
    """1-sigma target body-rate error per axis, rad/s."""
    mode: NavigationMode = "truth"
    """``truth``, ``noise`` or ``filter`` (class docstring)."""
    measurement_period_s: float = 1.0
    """Sampling period of the sensors (mode ``filter``), s."""
    pose_position_sigma_m: float = 0.005
    """1-sigma error per sensor axis of the pose sensor's target position, m."""
    pose_attitude_sigma_rad: float = 0.005
    """1-sigma per-axis small rotation of the pose sensor's target attitude, rad."""
    star_tracker_sigma_rad: float = 1e-4
    """1-sigma per-axis small rotation of the servicer's star tracker, rad."""
    gyro_noise_sigma_radps: float = 1e-5
    """1-sigma white noise per axis of one servicer gyro reading, rad/s."""
    gyro_bias_sigma_radps: float = 1e-4
    """1-sigma per axis of the gyro's constant bias (drawn once from the seed), rad/s."""
    outages_s: tuple[tuple[float, float], ...] = ()
    """Intervals ``[start, end]`` (s, closed) without pose measurements."""
    dropout_probability: float = 0.0
    """Probability that a pose measurement is lost (seeded), in [0, 1)."""
    target_inertia_prior_kgm2: Vec3 | None = None
    """Prior principal moments of the target ``[J11, J22, J33]``, kg m^2 (only the ratios
    are estimated; ``None``: the scenario's target inertia, the truth)."""
    target_inertia_prior_sigma: float = 0.2
    """Relative 1-sigma of each prior moment (0.2: 20 %)."""
    input_scale_sigma: float = 0.02
    """Prior relative 1-sigma of the scale error of the translation filter's known input,
    which it estimates (a constant).  The flight passes the applied force (as an
    accelerometer measures it), so this is the servicer's mass knowledge, 2 %
    (:mod:`mpc_docking.nav.translation`)."""
    model_gravity_gradient: bool = True
    """Whether the target MEKF models the gravity-gradient torque of ``[orbit]
    gravity_gradient`` (false: torque-free, the torque bounded as rate process noise)."""
    acceleration_psd_m2ps3: float | None = None
    """The translation filter's white process acceleration per LVLH axis, m^2/s^3; None: what
    the truth plants add to HCW (:func:`~mpc_docking.sim.filter_navigation.
    unmodelled_acceleration_psd`)."""
    observation_s: float = 0.0
    """Hold before the approach while the filter converges (mode ``filter``), s; 0: until
    the k-sigma capture figures are below a fraction of the capture tolerances
    (:mod:`mpc_docking.sim.flight.observation`)."""

    @property
    def has_noise(self) -> bool:
        """Whether any sigma is positive (``--noise`` flies with these)."""
        return any(v > 0.0 for v in (self.position_sigma_m, self.velocity_sigma_mps,
                                     self.attitude_sigma_rad, self.rate_sigma_radps))


@dataclass(frozen=True)
class Capture:
    """Capture tolerances (section ``[capture]``, optional)."""

    position_tol_m: float = 0.01
    """Docking-point position error, m."""
    velocity_tol_mps: float = 0.001
    """Docking-point relative velocity, m/s."""
    attitude_tol_deg: float = 2.0
    """Port-axis misalignment in synchronized mode, deg."""
    rate_tol_degps: float = 0.1
    """Angular-velocity mismatch in synchronized mode (norm, so each axis too), deg/s."""
    roll_tol_deg: float = 2.0
    """Roll (clocking) of the servicer's port frame about the port axis from the mated
    clocking in synchronized mode, deg (:mod:`mpc_docking.models.ports`)."""
    roll_offset_deg: float = 0.0
    """The mated clocking: the servicer's up-vector is the target's rolled by this angle
    about the target's port axis (right hand), deg, in [-180, 180]."""
    axial_tol_m: float | None = None
    """Docking-point offset along the target's port axis, m (None: ``position_tol_m``)."""
    lateral_tol_m: float | None = None
    """Docking-point offset across the target's port axis, m (None: ``position_tol_m``)."""
    closing_tol_mps: float | None = None
    """Docking-point velocity along the target's port axis, m/s (None:
    ``velocity_tol_mps``)."""
    lateral_velocity_tol_mps: float | None = None
    """Docking-point velocity across the target's port axis, m/s (None:
    ``velocity_tol_mps``)."""

    @property
    def relative_attitude_tol_deg(self) -> float:
        """The tolerance of the synchronized plans' relative-attitude slack (axes and roll
        in one error rotation, :mod:`mpc_docking.models.ports`): the tighter of the
        misalignment and roll tolerances, deg."""
        return min(self.attitude_tol_deg, self.roll_tol_deg)

    def split_tolerances(self) -> dict[str, float]:
        """The axial/lateral tolerances, each resolved (a norm tolerance where unset)."""
        def pick(v: float | None, default: float) -> float:
            return default if v is None else v
        return {"axial_m": pick(self.axial_tol_m, self.position_tol_m),
                "lateral_m": pick(self.lateral_tol_m, self.position_tol_m),
                "closing_mps": pick(self.closing_tol_mps, self.velocity_tol_mps),
                "lateral_velocity_mps": pick(self.lateral_velocity_tol_mps,
                                             self.velocity_tol_mps)}


@dataclass(frozen=True)
class Simulation:
    """Closed-loop simulation settings (section ``[simulation]``, optional)."""

    plant: PlantKind = "native"
    """Truth plant flown by ``run``: ``native`` (:mod:`mpc_docking.sim.plant`) or
    ``basilisk`` (:mod:`mpc_docking.sim.basilisk_plant`, needs ``mpc-docking[basilisk]`` and
    dof 6); ``run --plant`` overrides it."""


@dataclass(frozen=True)
class Dispersions:
    """Seeded variations of a scenario for Monte Carlo campaigns (section ``[dispersions]``,
    optional; every field defaults to no dispersion).

    Relative errors (``*_pct``) and Gaussian offsets are drawn from normal distributions
    truncated at 3 sigma (so the validated bounds hold for every draw); ranges ``[lo, hi]``
    are uniform.  What the truth differs in, the controller's model does not know: it keeps
    the nominal masses, inertias and thrust.  See :mod:`mpc_docking.campaign.dispersions`.
    """

    position_sigma_m: float = 0.0
    """1-sigma offset of the servicer's start position per LVLH axis, m."""
    velocity_sigma_mps: float = 0.0
    """1-sigma drift velocity of the servicer's start per LVLH axis, m/s."""
    servicer_attitude_sigma_deg: float = 0.0
    """1-sigma per-axis rotation vector applied to the servicer's start attitude, deg."""
    target_attitude_sigma_deg: float = 0.0
    """1-sigma per-axis rotation vector applied to the target's start attitude, deg."""
    target_rate_sigma_degps: float = 0.0
    """1-sigma per-axis body-rate offset of the target, deg/s (transverse components make
    an axisymmetric tumbler nutate)."""
    target_rate_scale_pct: float = 0.0
    """1-sigma relative error of the target's body-rate vector (faster/slower tumble), %."""
    inertia_error_pct: float = 0.0
    """1-sigma relative error of each body's second moments of mass S_i (J1 = S2 + S3, ...):
    every draw is a physical rigid body (triangle inequality kept), %."""
    mass_error_pct: float = 0.0
    """1-sigma relative error of the servicer's true mass, %."""
    navigation_noise: bool = False
    """Fly with the scenario's ``[navigation]`` noise (its seed drawn per run)."""
    navigation_scale: tuple[float, float] = (1.0, 1.0)
    """Uniform range of the factor on the ``[navigation]`` sigmas (with navigation_noise)."""
    thrust_scale_sigma_pct: float = 0.0
    """1-sigma relative error of the produced thrust per body axis, %."""
    thrust_misalignment_sigma_deg: float = 0.0
    """1-sigma per-axis rotation vector of the thrust misalignment, deg."""
    axis_failure_probability: float = 0.0
    """Probability that one thruster axis (drawn uniformly) degrades part-way."""
    axis_failure_window_s: tuple[float, float] = (0.0, 0.0)
    """Uniform range of the failure time, s."""
    axis_failure_remaining: tuple[float, float] = (0.0, 0.0)
    """Uniform range of the fraction of thrust the failed axis keeps (0: lost)."""
    prior_inertia_pct: float = 0.0
    """Navigation mode ``filter``: each moment of the controller's prior inertia
    (``[navigation] target_inertia_prior_kgm2``, else the nominal target's) times
    ``1 + U(-p, p) / 100``, %."""
    sensor_noise_scale: tuple[float, float] = (1.0, 1.0)
    """Navigation mode ``filter``: uniform range of the factor on the sensor sigmas (pose,
    star tracker, gyro noise and bias)."""
    outage_probability: float = 0.0
    """Navigation mode ``filter``: probability of one pose-measurement outage in a run."""
    outage_start_s: tuple[float, float] = (0.0, 0.0)
    """Uniform range of the outage's start, s."""
    outage_duration_s: tuple[float, float] = (0.0, 0.0)
    """Uniform range of the outage's length, s."""
    # the envelope: design draws that change the run's *nominal* (what the controller knows
    # and the truth starts from), drawn before the errors above
    # (:mod:`mpc_docking.campaign.design`); a range [0, 0] is off (the scenario's value)
    start_range_m: tuple[float, float] = (0.0, 0.0)
    """Uniform range of the servicer's start distance from the target's CoM, m; its
    direction is the target's port axis at t = 0 turned by ``start_off_axis_deg``."""
    start_off_axis_deg: tuple[float, float] = (0.0, 0.0)
    """Uniform range of the start direction's angle from the port axis (about a random
    perpendicular), deg (with ``start_range_m``)."""
    start_co_rotating_fraction: float = 0.0
    """Share of the runs that start moving with the tumbling target (velocity
    ``w_T x rho`` in LVLH, as if fixed to its body); the others start at rest in LVLH
    (with ``start_range_m``)."""
    target_rate_degps: tuple[float, float] = (0.0, 0.0)
    """Uniform range of the target's tumble rate (body-rate norm), deg/s."""
    target_rate_axis: str = "nominal"
    """Direction of the drawn tumble: ``nominal`` (the scenario's rate direction),
    ``principal`` (one principal axis, either sense: a flat spin) or ``any`` (uniform on the
    sphere: nutating unless the body is axisymmetric about it)."""
    target_second_moments_kgm2: tuple[float, float] = (0.0, 0.0)
    """Uniform range of each of the target's second moments of mass ``S_i`` (kg m^2;
    ``J_i = S_j + S_k``: every draw a physical, generally triaxial body)."""
    max_thrust_N: tuple[float, float] = (0.0, 0.0)
    """Uniform range of the servicer's thrust box per axis, N (the controller's too)."""
    max_torque_Nm: tuple[float, float] = (0.0, 0.0)
    """Uniform range of the servicer's torque box per axis, N m (the controller's too)."""

    @property
    def has_design(self) -> bool:
        """Whether any envelope (design) draw is on."""
        return any(r[1] > 0.0 for r in (self.start_range_m, self.target_rate_degps,
                                        self.target_second_moments_kgm2, self.max_thrust_N,
                                        self.max_torque_Nm))


@dataclass(frozen=True)
class Scenario:
    """A validated scenario; build it with :func:`load_scenario` or :func:`scenario_from_dict`."""

    name: str
    description: str
    dof: Literal[3, 6]
    attitude_frame: AttitudeFrame
    """Attitude model of the prediction/optimization models: ``inertial`` (physical) or
    ``lvlh`` (the paper's).  The truth plant is always physical."""
    orbit: Orbit
    servicer: Servicer
    target: Target
    maneuver: Maneuver
    mpc: MpcSettings = field(default_factory=MpcSettings)
    navigation: Navigation = field(default_factory=Navigation)
    capture: Capture = field(default_factory=Capture)
    simulation: Simulation = field(default_factory=Simulation)
    dispersions: Dispersions | None = None
    """Campaign dispersions (section ``[dispersions]``), None when absent."""
    source: str = ""
    """Path of the file it was loaded from, if any."""

    @property
    def keepout_radius_m(self) -> float:
        """Keep-out distance ||rho|| >= r_S + r_T, m."""
        return self.servicer.safety_radius_m + self.target.safety_radius_m


# --------------------------------------------------------------------------------------
# reading


class _Section:
    """Reads typed values out of one TOML table and remembers which keys were used."""

    def __init__(self, data: object, path: str, source: str) -> None:
        self.path, self.source = path, source
        if not isinstance(data, Mapping):
            raise ScenarioError(path or "<root>", data, "must be a table", source=source)
        self.data: dict[str, Any] = dict(data)
        self.used: set[str] = set()

    def _name(self, key: str) -> str:
        return f"{self.path}.{key}" if self.path else key

    def error(self, key: str, value: object, reason: str) -> ScenarioError:
        return ScenarioError(self._name(key), value, reason, source=self.source)

    def has(self, key: str) -> bool:
        return key in self.data

    def raw(self, key: str, default: object = ...) -> Any:
        self.used.add(key)
        if key not in self.data:
            if default is ...:
                raise ScenarioError(
                    self._name(key), None, "missing required key", source=self.source
                )
            return default
        return self.data[key]

    def number(
        self, key: str, default: float | object | None = ..., *, positive: bool = False,
        nonnegative: bool = False, at_most: float | None = None,
    ) -> Any:
        value = self.raw(key, default)
        if key not in self.data:
            return value
        value = self._check_number(key, value)
        if positive and not value > 0.0:
            raise self.error(key, value, "must be positive")
        if nonnegative and not value >= 0.0:
            raise self.error(key, value, "must be non-negative")
        if at_most is not None and value > at_most:
            raise self.error(key, value, f"must be at most {at_most}")
        return value

    def _check_number(self, key: str, value: object) -> float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise self.error(key, value, f"must be a number, not {type(value).__name__}")
        try:
            number = float(value)
        except OverflowError:
            raise self.error(key, value, "is too large for a float") from None
        if not math.isfinite(number):
            raise self.error(key, value, "must be finite")
        return number

    def integer(self, key: str, default: int | object = ..., *, minimum: int = 0) -> int:
        value = self.raw(key, default)
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.error(key, value, f"must be an integer, not {type(value).__name__}")
        if value < minimum:
            raise self.error(key, value, f"must be at least {minimum}")
        return value

    def boolean(self, key: str, default: bool | object = ...) -> bool:
        value = self.raw(key, default)
        if not isinstance(value, bool):
            raise self.error(key, value, f"must be true or false, not {type(value).__name__}")
        return value

    def string(
        self, key: str, default: str | object = ..., *, choices: tuple[Any, ...] = ()
    ) -> Any:
        value = self.raw(key, default)
        if not isinstance(value, str):
            raise self.error(key, value, f"must be a string, not {type(value).__name__}")
        if choices and value not in choices:
            raise self.error(key, value, f"must be one of {', '.join(map(str, choices))}")
        return value

    def vector(self, key: str, size: int, default: object = ...) -> Any:
        value = self.raw(key, default)
        if key not in self.data:
            return value
        if not isinstance(value, list) or len(value) != size:
            raise self.error(key, value, f"must be a list of {size} numbers")
        return tuple(self._check_number(key, v) for v in value)

    def table(self, key: str, *, optional: bool = False) -> _Section:
        value = self.raw(key, {} if optional else ...)
        return _Section(value, self._name(key), self.source)

    def finish(self) -> None:
        unknown = sorted(set(self.data) - self.used)
        if unknown:
            key = unknown[0]
            raise self.error(key, self.data[key], "unknown key")

    def forbid(self, keys: tuple[str, ...], reason: str) -> None:
        for key in keys:
            if key in self.data:
                raise self.error(key, self.data[key], reason)


_ATTITUDE_KEYS = ("inertia_kgm2", "docking_point_body_m", "quaternion", "rate_body_radps",
                  "port")


def _port(sec: _Section) -> tuple[Vec3, Vec3 | None, Vec3 | None]:
    """The docking port: the old ``docking_point_body_m`` (a radial port), or a ``port``
    table with ``position_body_m`` and the optional ``axis_body`` and ``up_body``."""
    if not sec.has("port"):
        return sec.vector("docking_point_body_m", 3), None, None
    if sec.has("docking_point_body_m"):
        raise sec.error("docking_point_body_m", sec.raw("docking_point_body_m"),
                        "give the docking point once: here or as port.position_body_m")
    psec = sec.table("port")
    position = psec.vector("position_body_m", 3)
    axis = psec.vector("axis_body", 3, None)
    up = psec.vector("up_body", 3, None)
    psec.finish()
    try:
        frame = PortFrame.of(position, axis, up)
    except ValueError as exc:
        key = ("up_body" if "up-vector" in str(exc) else
               "axis_body" if axis is not None else "position_body_m")
        raise psec.error(key, psec.raw(key), str(exc)) from None
    return (position, cast(Vec3, tuple(map(float, frame.axis_body))),
            cast(Vec3, tuple(map(float, frame.up_body))))


def _rigid_body(sec: _Section) -> RigidBody:
    inertia = sec.vector("inertia_kgm2", 3)
    if min(inertia) <= 0.0:
        raise sec.error("inertia_kgm2", list(inertia), "principal moments must be positive")
    j = sorted(inertia)
    if j[0] + j[1] < j[2] * (1.0 - 1e-12):
        raise sec.error(
            "inertia_kgm2", list(inertia),
            "violates the triangle inequality J_i + J_j >= J_k (no rigid body has it)",
        )
    q = sec.vector("quaternion", 4)
    norm = math.sqrt(sum(c * c for c in q))
    if abs(norm - 1.0) > QUATERNION_NORM_TOL:
        raise sec.error(
            "quaternion", list(q), f"must be a unit quaternion (norm {norm:.9g}, tolerance "
            f"{QUATERNION_NORM_TOL:g})",
        )
    position, axis, up = _port(sec)
    return RigidBody(
        inertia_kgm2=inertia,
        docking_point_body_m=position,
        quaternion=cast(Quat, tuple(c / norm for c in q)),
        rate_body_radps=sec.vector("rate_body_radps", 3),
        port_axis_body=axis,
        port_up_body=up,
    )


def _capture(sec: _Section) -> Capture:
    """Section ``[capture]``: positive tolerances (optional split ones), a roll offset."""
    values: dict[str, Any] = {}
    for f in fields(Capture):
        if f.name == "roll_offset_deg":
            values[f.name] = sec.number(f.name, f.default)
            if not -180.0 <= values[f.name] <= 180.0:
                raise sec.error(f.name, values[f.name], "must be within [-180, 180] deg")
            continue
        values[f.name] = sec.number(f.name, f.default)
        if values[f.name] is not None and not values[f.name] > 0.0:
            raise sec.error(f.name, values[f.name], "must be positive")
    sec.finish()
    return Capture(**values)


def _dataclass_section(sec: _Section, cls: type[Any], integer_fields: tuple[str, ...] = ()) -> Any:
    """Read an optional all-defaults section whose fields are non-negative numbers."""
    values: dict[str, Any] = {}
    for f in fields(cls):
        if f.name in integer_fields:
            values[f.name] = sec.integer(f.name, f.default, minimum=1 if f.name != "seed" else 0)
        else:
            values[f.name] = sec.number(f.name, f.default, nonnegative=True)
    sec.finish()
    return cls(**values)


def scenario_from_dict(data: Mapping[str, Any], *, source: str = "") -> Scenario:
    """Validate a parsed scenario table and build a :class:`Scenario`.

    One reading of the file from the top, section by section, in the order of the checks
    that depend on each other (dof, bodies, orbit, maneuver, then the optional sections):
    long as a table is long; each section's own checks live in its helper.

    Raises
    ------
    ScenarioError
        On the first problem found, naming the field, its value and the reason.
    """
    root = _Section(data, "", source)
    name = root.string("name")
    description = root.string("description", "")
    dof = root.integer("dof")
    if dof not in (3, 6):
        raise root.error("dof", dof, "must be 3 (rendezvous) or 6 (docking)")
    attitude_frame = root.string("attitude_frame", "inertial", choices=ATTITUDE_FRAMES)

    osec = root.table("orbit")
    orbit = Orbit(
        semi_major_axis_m=osec.number("semi_major_axis_m", positive=True),
        gravitational_parameter_m3ps2=osec.number("gravitational_parameter_m3ps2", positive=True),
        j2=osec.boolean("j2", False),
        gravity_gradient=osec.boolean("gravity_gradient", True),
    )
    osec.finish()
    with np.errstate(all="ignore"):
        n = float(np.sqrt(np.float64(orbit.gravitational_parameter_m3ps2)
                          / np.float64(orbit.semi_major_axis_m) ** 3))
    if not (math.isfinite(n) and n > 0.0):
        raise osec.error(
            "semi_major_axis_m", orbit.semi_major_axis_m,
            f"gives a mean motion sqrt(GM / a^3) = {n!r} rad/s (must be finite and positive)",
        )

    ssec, tsec = root.table("servicer"), root.table("target")
    if dof == 6:
        max_torque = ssec.number("max_torque_Nm", positive=True)
        s_body, t_body = _rigid_body(ssec), _rigid_body(tsec)
    else:
        why = "not used when dof = 3 (attitude held in LVLH)"
        ssec.forbid((*_ATTITUDE_KEYS, "max_torque_Nm"), why)
        tsec.forbid(_ATTITUDE_KEYS, why)
        max_torque, s_body, t_body = None, None, None
    servicer = Servicer(
        mass_kg=ssec.number("mass_kg", positive=True),
        max_thrust_N=ssec.number("max_thrust_N", positive=True),
        safety_radius_m=ssec.number("safety_radius_m", nonnegative=True),
        position_lvlh_m=ssec.vector("position_lvlh_m", 3),
        velocity_lvlh_mps=ssec.vector("velocity_lvlh_mps", 3),
        max_torque_Nm=max_torque,
        body=s_body,
        min_impulse_bit_Ns=ssec.number("min_impulse_bit_Ns", 0.0, nonnegative=True),
    )
    target = Target(safety_radius_m=tsec.number("safety_radius_m", nonnegative=True), body=t_body)
    ssec.finish()
    tsec.finish()
    keepout = servicer.safety_radius_m + target.safety_radius_m
    rho0 = float(np.linalg.norm(servicer.position_lvlh_m))
    if rho0 < keepout:
        raise ssec.error(
            "position_lvlh_m", list(servicer.position_lvlh_m),
            f"starts inside the keep-out sphere (|rho| = {rho0:.6g} m < {keepout:.6g} m)",
        )

    maneuver = _maneuver(root.table("maneuver"), dof, keepout, s_body, t_body)
    mpc_sec = root.table("mpc", optional=True)
    mpc = _dataclass_section(
        mpc_sec, MpcSettings, integer_fields=("scp_iterations", "min_horizon_intervals")
    )
    if not mpc.control_period_s > 0.0 or not mpc.time_budget_s > 0.0:
        key = "control_period_s" if not mpc.control_period_s > 0.0 else "time_budget_s"
        raise mpc_sec.error(key, getattr(mpc, key), "must be positive")
    if mpc.control_period_s > maneuver.tf_max_s:
        raise mpc_sec.error("control_period_s", mpc.control_period_s, "exceeds maneuver.tf_max_s")
    if servicer.min_impulse_bit_Ns > servicer.max_thrust_N * mpc.control_period_s:
        raise ssec.error(
            "min_impulse_bit_Ns", servicer.min_impulse_bit_Ns,
            f"exceeds the largest impulse of one control period, max_thrust_N * "
            f"control_period_s = {servicer.max_thrust_N * mpc.control_period_s:.6g} N s")
    navigation = _navigation(root.table("navigation", optional=True), maneuver)
    capture = _capture(root.table("capture", optional=True))
    sim_sec = root.table("simulation", optional=True)
    simulation = Simulation(plant=sim_sec.string("plant", "native", choices=PLANT_KINDS))
    if simulation.plant == "basilisk" and dof != 6:
        raise sim_sec.error("plant", simulation.plant, "needs dof = 6 (the Basilisk plant "
                            "has no attitude-held dof-3 mode)")
    sim_sec.finish()
    dispersions = (_dispersions(root.table("dispersions"), dof, servicer, keepout, maneuver)
                   if root.has("dispersions") else None)
    root.finish()
    return Scenario(
        name=name, description=description, dof=cast(Literal[3, 6], dof),
        attitude_frame=cast(AttitudeFrame, attitude_frame), orbit=orbit, servicer=servicer,
        target=target, maneuver=maneuver, mpc=mpc, navigation=navigation, capture=capture,
        simulation=simulation, dispersions=dispersions, source=source,
    )


NAVIGATION_SIGMAS = ("pose_position_sigma_m", "pose_attitude_sigma_rad",
                      "star_tracker_sigma_rad", "gyro_noise_sigma_radps")
"""The sensor sigmas that must be positive in mode ``filter`` (a Kalman filter needs a
positive measurement covariance; the gyro bias may be zero)."""


def _navigation(sec: _Section, maneuver: Maneuver) -> Navigation:
    """Read and check ``[navigation]`` (one error per bad field; every field optional)."""
    d = Navigation()
    values: dict[str, Any] = {"seed": sec.integer("seed", d.seed, minimum=0)}
    values["mode"] = sec.string("mode", d.mode, choices=NAVIGATION_MODES)
    for name in ("position_sigma_m", "velocity_sigma_mps", "attitude_sigma_rad",
                 "rate_sigma_radps", *NAVIGATION_SIGMAS, "gyro_bias_sigma_radps",
                 "observation_s", "input_scale_sigma"):
        values[name] = sec.number(name, getattr(d, name), nonnegative=True)
    values["acceleration_psd_m2ps3"] = sec.number("acceleration_psd_m2ps3", None,
                                                  nonnegative=True)
    values["model_gravity_gradient"] = sec.boolean("model_gravity_gradient",
                                                   d.model_gravity_gradient)
    values["measurement_period_s"] = sec.number("measurement_period_s",
                                                d.measurement_period_s, positive=True)
    if values["measurement_period_s"] > maneuver.tf_max_s:
        raise sec.error("measurement_period_s", values["measurement_period_s"],
                        "exceeds maneuver.tf_max_s")
    if values["mode"] == "filter":
        for name in NAVIGATION_SIGMAS:
            if not values[name] > 0.0:
                raise sec.error(name, values[name], "must be positive when mode = 'filter'")
    for name in ("pose_attitude_sigma_rad", "star_tracker_sigma_rad"):
        if 3.0 * math.sqrt(3.0) * values[name] >= math.pi:
            raise sec.error(name, values[name], "is not a small rotation (3-sigma draws "
                            "would exceed 180 deg)")
    values["dropout_probability"] = sec.number("dropout_probability", d.dropout_probability,
                                               nonnegative=True)
    if not values["dropout_probability"] < 1.0:
        raise sec.error("dropout_probability", values["dropout_probability"],
                        "must be below 1 (1 would lose every measurement)")
    values["outages_s"] = _outages(sec, "outages_s")
    prior = sec.vector("target_inertia_prior_kgm2", 3, None)
    if prior is not None and min(prior) <= 0.0:
        raise sec.error("target_inertia_prior_kgm2", list(prior),
                        "principal moments must be positive")
    values["target_inertia_prior_kgm2"] = prior
    sigma = sec.number("target_inertia_prior_sigma", d.target_inertia_prior_sigma,
                       positive=True)
    if sigma > 1.0:
        raise sec.error("target_inertia_prior_sigma", sigma,
                        "must be at most 1 (a relative 1-sigma of the moments)")
    values["target_inertia_prior_sigma"] = sigma
    sec.finish()
    return Navigation(**values)


def _outages(sec: _Section, key: str) -> tuple[tuple[float, float], ...]:
    """``[[start, end], ...]`` (s): each a pair of finite numbers ``0 <= start < end``."""
    value = sec.raw(key, [])
    why = "must be a list of [start, end] pairs of times, s"
    if not isinstance(value, list):
        raise sec.error(key, value, why)
    out: list[tuple[float, float]] = []
    for pair in value:
        if not isinstance(pair, list) or len(pair) != 2:
            raise sec.error(key, value, why)
        start, end = (sec._check_number(key, v) for v in pair)
        if not 0.0 <= start < end:
            raise sec.error(key, value, f"interval {pair} must have 0 <= start < end")
        out.append((start, end))
    return tuple(out)


DISPERSION_TRUNCATION = 3.0
"""Normal draws of ``[dispersions]`` are truncated at this many sigmas."""
_DISPERSION_RANGES = ("navigation_scale", "axis_failure_window_s", "axis_failure_remaining",
                      "sensor_noise_scale", "outage_start_s", "outage_duration_s",
                      "start_range_m", "start_off_axis_deg", "target_rate_degps",
                      "target_second_moments_kgm2", "max_thrust_N", "max_torque_Nm")
TARGET_RATE_AXES = ("nominal", "principal", "any")
"""Choices of ``[dispersions] target_rate_axis``."""
_DISPERSION_ATTITUDE = ("servicer_attitude_sigma_deg", "target_attitude_sigma_deg",
                        "target_rate_sigma_degps", "target_rate_scale_pct", "inertia_error_pct")


def _dispersions(sec: _Section, dof: int, servicer: Servicer, keepout: float,
                 maneuver: Maneuver) -> Dispersions:
    """Read and check ``[dispersions]`` (one error per bad field)."""
    k = DISPERSION_TRUNCATION
    values: dict[str, Any] = {}
    for f in fields(Dispersions):
        if f.name == "navigation_noise":
            values[f.name] = sec.boolean(f.name, f.default)
        elif f.name == "target_rate_axis":
            values[f.name] = sec.string(f.name, f.default, choices=TARGET_RATE_AXES)
        elif f.name in _DISPERSION_RANGES:
            pair = sec.vector(f.name, 2, f.default)
            if not 0.0 <= pair[0] <= pair[1]:
                raise sec.error(f.name, list(pair), "must be [lo, hi] with 0 <= lo <= hi")
            values[f.name] = pair
        else:
            values[f.name] = sec.number(f.name, f.default, nonnegative=True)
    sec.finish()
    d = Dispersions(**values)
    if dof == 3:
        for name in _DISPERSION_ATTITUDE:
            if getattr(d, name) != 0.0:
                raise sec.error(name, getattr(d, name), "not used when dof = 3 (no attitudes)")
    for name in ("mass_error_pct", "thrust_scale_sigma_pct", "target_rate_scale_pct"):
        if k * getattr(d, name) >= 100.0:
            raise sec.error(name, getattr(d, name), f"must be below {100.0 / k:.4g} % (a "
                            f"{k:g}-sigma draw would make the quantity zero or negative)")
    if k * d.inertia_error_pct >= 100.0:
        raise sec.error("inertia_error_pct", d.inertia_error_pct,
                        f"must be below {100.0 / k:.4g} % (a {k:g}-sigma draw would make a "
                        "second moment of mass negative)")
    for name in ("servicer_attitude_sigma_deg", "target_attitude_sigma_deg",
                 "thrust_misalignment_sigma_deg"):
        if k * math.sqrt(3.0) * getattr(d, name) >= 180.0:
            raise sec.error(name, getattr(d, name), "is not a small rotation (3-sigma draws "
                            "would exceed 180 deg)")
    rho0 = float(np.linalg.norm(servicer.position_lvlh_m))
    worst = k * math.sqrt(3.0) * d.position_sigma_m
    if worst >= rho0 - keepout:
        raise sec.error("position_sigma_m", d.position_sigma_m,
                        f"a {k:g}-sigma offset ({worst:.4g} m) could start the servicer inside "
                        f"the keep-out sphere (|rho0| - keep-out = {rho0 - keepout:.4g} m); "
                        f"the campaign's [dispersions] must fit the start: below "
                        f"{(rho0 - keepout) / (k * math.sqrt(3.0)):.3g} m, or no "
                        "[dispersions] table")
    if not d.prior_inertia_pct < 100.0:
        raise sec.error("prior_inertia_pct", d.prior_inertia_pct,
                        "must be below 100 % (a draw would make a prior moment zero)")
    if d.outage_probability > 1.0:
        raise sec.error("outage_probability", d.outage_probability, "must be at most 1")
    if d.sensor_noise_scale[1] > 0.0 and not d.sensor_noise_scale[0] > 0.0:
        raise sec.error("sensor_noise_scale", list(d.sensor_noise_scale),
                        "must be positive (the filters need positive sensor sigmas)")
    if d.axis_failure_probability > 1.0:
        raise sec.error("axis_failure_probability", d.axis_failure_probability,
                        "must be at most 1")
    if d.axis_failure_remaining[1] > 1.0:
        raise sec.error("axis_failure_remaining", list(d.axis_failure_remaining),
                        "fractions must lie in [0, 1]")
    if d.axis_failure_probability > 0.0 and d.axis_failure_window_s[1] > maneuver.tf_max_s:
        raise sec.error("axis_failure_window_s", list(d.axis_failure_window_s),
                        f"ends after maneuver.tf_max_s = {maneuver.tf_max_s:g} s")
    _check_design(sec, d, dof, keepout, worst)
    return d


def _check_design(sec: _Section, d: Dispersions, dof: int, keepout: float,
                  worst_offset_m: float) -> None:
    """The envelope's design ranges: physical, and a start outside the keep-out."""
    if d.has_design and dof != 6:
        raise sec.error("start_range_m", list(d.start_range_m),
                        "the envelope's design draws need dof = 6 (a docking)")
    lo = d.start_range_m[0]
    if d.start_range_m[1] > 0.0 and not lo - worst_offset_m > keepout:
        raise sec.error("start_range_m", list(d.start_range_m),
                        f"must start outside the keep-out sphere ({keepout:g} m) by more "
                        f"than the 3-sigma start offset ({worst_offset_m:.4g} m)")
    if d.start_off_axis_deg[1] > 180.0:
        raise sec.error("start_off_axis_deg", list(d.start_off_axis_deg),
                        "angles must lie in [0, 180] deg")
    if not 0.0 <= d.start_co_rotating_fraction <= 1.0:
        raise sec.error("start_co_rotating_fraction", d.start_co_rotating_fraction,
                        "must lie in [0, 1]")
    for name in ("target_second_moments_kgm2", "max_thrust_N", "max_torque_Nm"):
        pair = getattr(d, name)
        if pair[1] > 0.0 and not pair[0] > 0.0:
            raise sec.error(name, list(pair), "must be positive (lo > 0) when drawn")


def _maneuver(
    sec: _Section, dof: int, keepout: float, s_body: RigidBody | None, t_body: RigidBody | None
) -> Maneuver:
    cost = sec.string("cost", choices=COSTS_6DOF if dof == 6 else COSTS_3DOF)
    tf_min = sec.number("tf_min_s", positive=True)
    tf_max = sec.number("tf_max_s", positive=True)
    if tf_min > tf_max:
        raise sec.error("tf_min_s", tf_min, f"must not exceed tf_max_s = {tf_max}")
    tf = sec.number("tf_s", None, positive=True)
    if tf is not None and not tf_min <= tf <= tf_max:
        raise sec.error("tf_s", tf, f"must lie in [tf_min_s, tf_max_s] = [{tf_min}, {tf_max}]")
    n_intervals = sec.integer("n_intervals", minimum=2)
    too_large = n_intervals_problem(n_intervals)
    if too_large is not None:
        raise sec.error("n_intervals", n_intervals, too_large)
    values: dict[str, Any] = dict(
        cost=cost, n_intervals=n_intervals, tf_min_s=tf_min,
        tf_max_s=tf_max, tf_s=tf,
    )
    if dof == 6:
        sec.forbid(("weight_w", "final_position_lvlh_m", "final_velocity_lvlh_mps"),
                   "not used when dof = 6 (docking points define the final state)")
        for key in ("mu_tf", "mu_v", "mu_m"):
            values[key] = sec.number(key, nonnegative=True)
        assert s_body is not None and t_body is not None
        reach = float(np.linalg.norm(s_body.docking_point_body_m)
                      + np.linalg.norm(t_body.docking_point_body_m))
        if reach < keepout:
            raise ScenarioError(
                "target.docking_point_body_m", list(t_body.docking_point_body_m),
                f"|d_S| + |d_T| = {reach:.6g} m (with servicer.docking_point_body_m = "
                f"{list(s_body.docking_point_body_m)}) is less than the keep-out distance "
                f"r_S + r_T = {keepout:.6g} m: the docking points cannot meet outside the "
                "keep-out set (terminal set empty)",
                source=sec.source,
            )
    else:
        sec.forbid(("mu_tf", "mu_v", "mu_m"), "not used when dof = 3")
        values["weight_w"] = sec.number("weight_w", 0.5, nonnegative=True, at_most=1.0)
        values["final_position_lvlh_m"] = sec.vector("final_position_lvlh_m", 3)
        values["final_velocity_lvlh_mps"] = sec.vector("final_velocity_lvlh_mps", 3)
        rf = float(np.linalg.norm(values["final_position_lvlh_m"]))
        if keepout > 0.0 and rf < keepout:
            raise sec.error(
                "final_position_lvlh_m", list(values["final_position_lvlh_m"]),
                f"lies inside the keep-out sphere ({rf:.6g} m < {keepout:.6g} m)",
            )
    sec.finish()
    return Maneuver(**values)


def load_scenario(path: str | Path) -> Scenario:
    """Load and validate a scenario TOML file.

    Raises
    ------
    ScenarioError
        If the file cannot be read or parsed, or any field is invalid.
    """
    p = Path(path)
    try:
        data = tomllib.loads(p.read_text(encoding="utf-8"))
    except OSError as exc:
        raise ScenarioError("file", str(p), exc.strerror or str(exc), source=str(p)) from exc
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ScenarioError("file", str(p), f"not valid TOML ({exc})", source=str(p)) from exc
    return scenario_from_dict(data, source=str(p))
