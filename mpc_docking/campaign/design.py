"""The envelope's design draws: each run's *nominal* scenario from ``[dispersions]`` ranges.

A campaign over the physical envelope (``scenarios/envelope.toml``) varies what the
controller knows as well as the truth: the start range and direction (on or off the
target's port axis), whether the servicer starts co-rotating with the target or at rest,
the tumble rate and its axis (principal or any: nutating), the target's inertia, the thrust
and torque boxes.  :func:`design_nominal` draws them for run ``i`` from its own stream
``SeedSequence([seed, i, 1])`` (the error draws of :mod:`~mpc_docking.campaign.dispersions`
keep theirs, ``[seed, i]``: a scenario without design ranges flies exactly as before), and
the errors are then drawn about that nominal.

Geometry at t = 0, from the truth plant's own initial state (so both attitude models agree):
the port axis ``a = C R_T d_T / |d_T|`` (LVLH), the start ``rho = r u`` with ``u`` the axis
turned by the drawn angle about a random perpendicular, and a co-rotating start
``rho_dot = (C R_T w_T - omega_LVLH) x rho`` (the velocity of the point of the target's body
at ``rho``, seen in LVLH).
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
from numpy.typing import NDArray

from mpc_docking.scenario import Dispersions, Scenario

FloatArray = NDArray[np.float64]


def design_rng(seed: int, index: int) -> np.random.Generator:
    """The design stream of run ``index`` (independent of its error stream)."""
    return np.random.default_rng(np.random.SeedSequence([int(seed), int(index), 1]))


def _perpendicular(a: FloatArray, rng: np.random.Generator) -> FloatArray:
    """A unit vector perpendicular to unit ``a``, uniform in angle about it."""
    e = np.eye(3)[int(np.argmin(np.abs(a)))]
    b1 = np.cross(a, e)
    b1 /= np.linalg.norm(b1)
    b2 = np.cross(a, b1)
    phi = float(rng.uniform(0.0, 2.0 * math.pi))
    out: FloatArray = math.cos(phi) * b1 + math.sin(phi) * b2
    return out


def _rate_direction(d: Dispersions, nominal: FloatArray,
                    rng: np.random.Generator) -> tuple[FloatArray, float]:
    """The tumble's unit direction (body axes) and the principal axis drawn (-1: none)."""
    pick = int(rng.integers(0, 3))
    sign = 1.0 if rng.random() < 0.5 else -1.0
    v = rng.standard_normal(3)
    if d.target_rate_axis == "principal":
        out = np.zeros(3)
        out[pick] = sign
        return out, float(pick)
    if d.target_rate_axis == "any":
        return v / np.linalg.norm(v), -1.0
    norm = float(np.linalg.norm(nominal))
    if norm == 0.0:
        return v / np.linalg.norm(v), -1.0
    return nominal / norm, -1.0


def design_nominal(scenario: Scenario, seed: int, index: int
                   ) -> tuple[Scenario, dict[str, float]]:
    """Run ``index``'s nominal scenario and its ``design_*`` columns (none, and the
    scenario itself, when ``[dispersions]`` has no design range)."""
    d = scenario.dispersions
    if d is None or not d.has_design:
        return scenario, {}
    s, t = scenario.servicer, scenario.target
    assert s.body is not None and t.body is not None and s.max_torque_Nm is not None
    rng = design_rng(seed, index)
    # fixed draw order, every draw made whether its range is on or not
    u_range, u_angle, u_corot = rng.random(), rng.random(), rng.random()
    u_rate, u_thrust, u_torque = rng.random(), rng.random(), rng.random()
    u_moments = rng.random(3)

    def pick(pair: tuple[float, float], u: float, default: float) -> float:
        return pair[0] + u * (pair[1] - pair[0]) if pair[1] > 0.0 else default

    values: dict[str, float] = {}
    tb = t.body
    if d.target_second_moments_kgm2[1] > 0.0:
        lo, hi = d.target_second_moments_kgm2
        S = lo + u_moments * (hi - lo)
        J = (float(S[1] + S[2]), float(S[0] + S[2]), float(S[0] + S[1]))
        tb = replace(tb, inertia_kgm2=J)
        values |= {f"design_target_inertia_{i + 1}_kgm2": J[i] for i in range(3)}
    direction, axis = _rate_direction(d, np.asarray(tb.rate_body_radps, dtype=float), rng)
    if d.target_rate_degps[1] > 0.0:
        rate = math.radians(pick(d.target_rate_degps, u_rate, 0.0))
        w = direction * rate
        tb = replace(tb, rate_body_radps=(float(w[0]), float(w[1]), float(w[2])))
        values |= {"design_rate_degps": math.degrees(rate), "design_rate_axis": axis}
    thrust = pick(d.max_thrust_N, u_thrust, s.max_thrust_N)
    torque = pick(d.max_torque_Nm, u_torque, s.max_torque_Nm)
    if d.max_thrust_N[1] > 0.0:
        values["design_thrust_N"] = thrust
    if d.max_torque_Nm[1] > 0.0:
        values["design_torque_Nm"] = torque
    s = replace(s, max_thrust_N=thrust, max_torque_Nm=torque)
    out = replace(scenario, servicer=s, target=replace(t, body=tb))
    if d.start_range_m[1] > 0.0:
        r = pick(d.start_range_m, u_range, 0.0)
        angle = math.radians(pick(d.start_off_axis_deg, u_angle, 0.0))
        co_rotating = u_corot < d.start_co_rotating_fraction
        rho, rho_dot = _start_state(out, r, angle, co_rotating, rng)
        s = replace(s, position_lvlh_m=(float(rho[0]), float(rho[1]), float(rho[2])),
                    velocity_lvlh_mps=(float(rho_dot[0]), float(rho_dot[1]),
                                       float(rho_dot[2])))
        out = replace(out, servicer=s)
        values |= {"design_range_m": r, "design_off_axis_deg": math.degrees(angle),
                   "design_co_rotating": float(co_rotating)}
    return out, values


def _start_state(scenario: Scenario, r: float, angle: float, co_rotating: bool,
                 rng: np.random.Generator) -> tuple[FloatArray, FloatArray]:
    """The start position ``r`` from the target along its port axis turned by ``angle``
    (rad) and its velocity (co-rotating or at rest), LVLH (module docstring)."""
    from mpc_docking.models.attitude import rotation_matrix
    from mpc_docking.sim.plant import (
        initial_truth_state,
        plant_parameters_from_scenario,
        plant_truth,
    )

    truth = plant_truth(initial_truth_state(scenario), plant_parameters_from_scenario(scenario))
    C = np.asarray(truth.lvlh_from_eci)
    xt = np.asarray(truth.x_att_target)
    R = C @ rotation_matrix(xt[3:])
    assert scenario.target.body is not None
    d_t = np.asarray(scenario.target.body.docking_point_body_m, dtype=float)
    a = R @ d_t / np.linalg.norm(d_t)
    b = _perpendicular(a, rng)
    u = math.cos(angle) * a + math.sin(angle) * b
    rho = r * u
    if not co_rotating:
        return rho, np.zeros(3)
    w_rel = R @ xt[:3] - np.asarray(truth.omega_lvlh, dtype=float)
    return rho, np.cross(w_rel, rho)
