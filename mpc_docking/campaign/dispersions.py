"""Seeded draws of a scenario's ``[dispersions]`` and the truth they define.

Run ``i`` of a campaign with seed ``S`` draws from ``numpy.random.default_rng(SeedSequence(
[S, i]))``, every quantity in a fixed order whether its sigma is zero or not: a run's draw
depends only on ``(S, i)`` (never on the worker count, the chunking or the order runs are
flown in).  Normal draws are truncated at :data:`~mpc_docking.scenario.DISPERSION_TRUNCATION`
sigmas (``scenario.py`` validated the bounds for that).

The draw changes the *truth* only: the servicer's start state, the target's start attitude
and rates (seen by the controller through navigation, as in flight), and the true masses,
inertias and thruster errors, which the controller's model does not know (it keeps the
nominal scenario's).  Inertia errors act on the second moments of mass
``S_i = (J_j + J_k - J_i) / 2`` (``J_i = S_j + S_k``), so every drawn body is physical.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from mpc_docking.scenario import (
    DISPERSION_TRUNCATION,
    Dispersions,
    Navigation,
    RigidBody,
    Scenario,
    Servicer,
    Target,
)
from mpc_docking.sim.actuators import ActuatorErrors
from mpc_docking.sim.interface import PlantParameters
from mpc_docking.sim.plant import plant_parameters_from_scenario

FloatArray = NDArray[np.float64]
NO_DISPERSIONS = Dispersions()
"""Used for a scenario without ``[dispersions]``: every run flies the nominal truth."""


@dataclass(frozen=True)
class RunDraw:
    """One run's dispersed truth.

    Attributes
    ----------
    index : int
        Run index in the campaign.
    scenario : Scenario
        The truth scenario (dispersed start state, inertias, mass, navigation seed/sigmas).
    actuator_errors : ActuatorErrors
        The truth plant's thruster errors.
    navigation_noise : bool
        Whether navigation is noisy in this run.
    values : dict
        The drawn values as flat columns (SI units in the names, see :func:`draw_run`).
    """

    index: int
    scenario: Scenario
    actuator_errors: ActuatorErrors
    navigation_noise: bool
    values: dict[str, float | int]

    def plant_parameters(self) -> PlantParameters:
        """The truth plant's parameters (dispersed scenario plus actuator errors)."""
        return replace(plant_parameters_from_scenario(self.scenario),
                       actuator_errors=self.actuator_errors)


def run_rng(seed: int, index: int) -> np.random.Generator:
    """The generator of run ``index`` of a campaign with ``seed`` (depends on both only)."""
    return np.random.default_rng(np.random.SeedSequence([int(seed), int(index)]))


def _vec3(v: Any) -> tuple[float, float, float]:
    return (float(v[0]), float(v[1]), float(v[2]))


def _perturb_inertia(J: tuple[float, float, float], rel: FloatArray
                     ) -> tuple[float, float, float]:
    """``J`` with its second moments of mass scaled by ``1 + rel`` (a physical body)."""
    j = np.asarray(J, dtype=float)
    s = 0.5 * (j.sum() - 2.0 * j) * (1.0 + rel)
    s = np.maximum(s, 0.0)  # S_i >= 0 up to round-off for a body on the triangle bound
    return _vec3([s.sum() - s[i] for i in range(3)])


def _rotated(q: tuple[float, float, float, float], rotvec: FloatArray
             ) -> tuple[float, float, float, float]:
    """``q`` followed by a body-axis rotation ``rotvec`` (rad), scalar last, unit."""
    out = (Rotation.from_quat(q) * Rotation.from_rotvec(rotvec)).as_quat()
    out = out / np.linalg.norm(out)
    return (float(out[0]), float(out[1]), float(out[2]), float(out[3]))


@dataclass(frozen=True)
class _Draws:
    """The raw draws of one run, in :func:`_draw`'s fixed order (module docstring)."""

    dpos: FloatArray
    dvel: FloatArray
    rv_s: FloatArray
    """Servicer start-attitude rotation, rad."""
    rv_t: FloatArray
    """Target start-attitude rotation, rad."""
    dw_t: FloatArray
    """Target start-rate offset, rad/s."""
    w_scale: float
    rel_j_t: FloatArray
    rel_j_s: FloatArray
    mass_scale: float
    nav_scale: float
    nav_seed: int
    thrust_scale: FloatArray
    rv_mis: FloatArray
    fail_axis: int
    fail_t: float
    fail_left: float
    failed: bool
    prior_u: FloatArray
    sensor_scale: float
    outage_t: float
    outage_len: float
    outage: bool


def _draw(d: Dispersions, rng: np.random.Generator) -> _Draws:
    """Every draw of a run from ``rng``, in the fixed order (module docstring)."""
    k = DISPERSION_TRUNCATION

    def normal(size: int) -> FloatArray:
        return np.clip(rng.standard_normal(size), -k, k)

    # fixed draw order (never skip a draw: the stream stays aligned when a sigma is zero)
    dpos = d.position_sigma_m * normal(3)
    dvel = d.velocity_sigma_mps * normal(3)
    rv_s = math.radians(d.servicer_attitude_sigma_deg) * normal(3)
    rv_t = math.radians(d.target_attitude_sigma_deg) * normal(3)
    dw_t = math.radians(d.target_rate_sigma_degps) * normal(3)
    w_scale = 1.0 + d.target_rate_scale_pct / 100.0 * float(normal(1)[0])
    rel_j_t = d.inertia_error_pct / 100.0 * normal(3)
    rel_j_s = d.inertia_error_pct / 100.0 * normal(3)
    mass_scale = 1.0 + d.mass_error_pct / 100.0 * float(normal(1)[0])
    nav_scale = float(rng.uniform(*d.navigation_scale))
    nav_seed = int(rng.integers(0, 2**31 - 1))
    thrust_scale = 1.0 + d.thrust_scale_sigma_pct / 100.0 * normal(3)
    rv_mis = math.radians(d.thrust_misalignment_sigma_deg) * normal(3)
    fail_u = float(rng.random())
    fail_axis = int(rng.integers(0, 3))
    fail_t = float(rng.uniform(*d.axis_failure_window_s))
    fail_left = float(rng.uniform(*d.axis_failure_remaining))
    failed = fail_u < d.axis_failure_probability
    # navigation mode filter (drawn after the others: older campaigns' streams unchanged)
    prior_u = rng.uniform(-1.0, 1.0, 3)
    sensor_scale = float(rng.uniform(*d.sensor_noise_scale))
    outage_u = float(rng.random())
    outage_t = float(rng.uniform(*d.outage_start_s))
    outage_len = float(rng.uniform(*d.outage_duration_s))
    outage = outage_u < d.outage_probability and outage_len > 0.0
    return _Draws(dpos, dvel, rv_s, rv_t, dw_t, w_scale, rel_j_t, rel_j_s, mass_scale,
                  nav_scale, nav_seed, thrust_scale, rv_mis, fail_axis, fail_t, fail_left,
                  failed, prior_u, sensor_scale, outage_t, outage_len, outage)


def _dispersed_bodies(scenario: Scenario, dr: _Draws
                      ) -> tuple[Servicer, Target, dict[str, Any]]:
    """The servicer (start state, mass and, with bodies, attitude and inertia) and the
    target (attitude, rates and inertia) of the draw, and the body columns of ``values``."""
    s, t = scenario.servicer, scenario.target
    servicer = replace(
        s, position_lvlh_m=_vec3(np.add(s.position_lvlh_m, dr.dpos)),
        velocity_lvlh_mps=_vec3(np.add(s.velocity_lvlh_mps, dr.dvel)),
        mass_kg=s.mass_kg * dr.mass_scale)
    target = t
    values: dict[str, Any] = {}
    if s.body is not None and t.body is not None:
        sb: RigidBody = replace(s.body, quaternion=_rotated(s.body.quaternion, dr.rv_s),
                                inertia_kgm2=_perturb_inertia(s.body.inertia_kgm2, dr.rel_j_s))
        w_t = np.asarray(t.body.rate_body_radps, dtype=float) * dr.w_scale + dr.dw_t
        tb: RigidBody = replace(t.body, quaternion=_rotated(t.body.quaternion, dr.rv_t),
                                rate_body_radps=_vec3(w_t),
                                inertia_kgm2=_perturb_inertia(t.body.inertia_kgm2, dr.rel_j_t))
        servicer = replace(servicer, body=sb)
        target = replace(t, body=tb)
        values |= {
            "servicer_att_deg": math.degrees(float(np.linalg.norm(dr.rv_s))),
            "target_att_deg": math.degrees(float(np.linalg.norm(dr.rv_t))),
            **{f"target_rate_{i + 1}_degps": math.degrees(float(w_t[i])) for i in range(3)},
            "target_rate_norm_degps": math.degrees(float(np.linalg.norm(w_t))),
            **{f"target_inertia_{i + 1}_kgm2": tb.inertia_kgm2[i] for i in range(3)},
            **{f"servicer_inertia_{i + 1}_kgm2": sb.inertia_kgm2[i] for i in range(3)},
        }
    return servicer, target, values


def _dispersed_navigation(scenario: Scenario, d: Dispersions, dr: _Draws
                          ) -> tuple[Navigation, dict[str, float]]:
    """The navigation of the draw (seed, scaled sigmas, the filter's inertia prior and
    sensor sigmas, the outage) and the prior's columns of ``values``."""
    t, nav = scenario.target, scenario.navigation
    navigation = replace(
        nav, seed=dr.nav_seed, position_sigma_m=nav.position_sigma_m * dr.nav_scale,
        velocity_sigma_mps=nav.velocity_sigma_mps * dr.nav_scale,
        attitude_sigma_rad=nav.attitude_sigma_rad * dr.nav_scale,
        rate_sigma_radps=nav.rate_sigma_radps * dr.nav_scale)
    prior_values: dict[str, float] = {}
    if t.body is not None:
        nominal = nav.target_inertia_prior_kgm2 or t.body.inertia_kgm2
        prior = _vec3(np.asarray(nominal, dtype=float) * (1.0 + d.prior_inertia_pct / 100.0
                                                          * dr.prior_u))
        navigation = replace(navigation, target_inertia_prior_kgm2=prior)
        prior_values = {f"prior_inertia_{i + 1}_kgm2": prior[i] for i in range(3)}
    outage = ((dr.outage_t, dr.outage_t + dr.outage_len),) if dr.outage else ()
    navigation = replace(
        navigation, **{name: getattr(nav, name) * dr.sensor_scale for name in (
            "pose_position_sigma_m", "pose_attitude_sigma_rad", "star_tracker_sigma_rad",
            "gyro_noise_sigma_radps", "gyro_bias_sigma_radps")},
        outages_s=nav.outages_s + outage)
    return navigation, prior_values


def _actuator_errors(dr: _Draws) -> ActuatorErrors:
    """The truth plant's thruster errors of the draw."""
    return ActuatorErrors(
        thrust_scale=_vec3(dr.thrust_scale), misalignment_rotvec_rad=_vec3(dr.rv_mis),
        failed_axis=dr.fail_axis if dr.failed else None,
        failure_time_s=dr.fail_t if dr.failed else math.inf,
        failure_remaining_fraction=dr.fail_left if dr.failed else 1.0)


def draw_run(scenario: Scenario, seed: int, index: int) -> RunDraw:
    """Draw run ``index`` of a campaign of ``scenario`` with ``seed``.

    ``values`` columns: ``dpos_{x,y,z}_m``, ``dvel_{x,y,z}_mps`` (start offsets, LVLH),
    ``servicer_att_deg``, ``target_att_deg`` (angles of the start-attitude rotations),
    ``target_rate_{1,2,3}_degps`` and ``target_rate_norm_degps`` (true start rates, body),
    ``target_inertia_{1,2,3}_kgm2``, ``servicer_inertia_{1,2,3}_kgm2``, ``mass_kg``,
    ``nav_scale``, ``nav_seed``, ``thrust_scale_{x,y,z}``, ``misalignment_deg``,
    ``failed_axis`` (0-based body axis, -1: none; messages count axes from 1),
    ``failure_time_s``, ``failure_remaining`` (NaN: none); for navigation mode ``filter``
    ``prior_inertia_{1,2,3}_kgm2`` (the controller's prior), ``sensor_scale`` (the factor on
    the sensor sigmas), ``outage_start_s``, ``outage_duration_s`` (NaN: none).
    """
    d = scenario.dispersions or NO_DISPERSIONS
    dr = _draw(d, run_rng(seed, index))
    servicer, target, body_values = _dispersed_bodies(scenario, dr)
    navigation, prior_values = _dispersed_navigation(scenario, d, dr)
    truth = replace(scenario, servicer=servicer, target=target, navigation=navigation)
    failed = dr.failed
    values = {
        **{f"dpos_{a}_m": float(dr.dpos[i]) for i, a in enumerate("xyz")},
        **{f"dvel_{a}_mps": float(dr.dvel[i]) for i, a in enumerate("xyz")},
        **body_values,
        "mass_kg": servicer.mass_kg,
        "nav_scale": dr.nav_scale if d.navigation_noise else 0.0,
        "nav_seed": dr.nav_seed,
        **{f"thrust_scale_{a}": float(dr.thrust_scale[i]) for i, a in enumerate("xyz")},
        "misalignment_deg": math.degrees(float(np.linalg.norm(dr.rv_mis))),
        "failed_axis": dr.fail_axis if failed else -1,
        "failure_time_s": dr.fail_t if failed else math.nan,
        "failure_remaining": dr.fail_left if failed else math.nan,
        **prior_values,
        "sensor_scale": dr.sensor_scale,
        "outage_start_s": dr.outage_t if dr.outage else math.nan,
        "outage_duration_s": dr.outage_len if dr.outage else math.nan,
    }
    return RunDraw(index=index, scenario=truth, actuator_errors=_actuator_errors(dr),
                   navigation_noise=d.navigation_noise, values=values)
