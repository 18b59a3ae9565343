"""Truth for the navigation tests: targets, and plant truths generated without a plant.

A case's truth is exact to the integrator: the target's torque-free attitude by
``propagate_attitude`` (DOP853 at rtol 1e-12), the relative translation by the closed-form
Clohessy-Wiltshire transition (coasting, or a constant force by the exact ZOH matrices), the
servicer turning at a constant rate (``q_S(t) = q_S0 (x) exp(w_S t)``, exact), LVLH turning
about ECI z at the mean motion (ECI = LVLH at t = 0, as in the truth plant).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from mpc_docking.models.attitude import propagate_attitude
from mpc_docking.models.frames import lvlh_from_reference
from mpc_docking.models.hcw import hcw_discrete_closed_form
from mpc_docking.scenario import load_scenario
from mpc_docking.sim.interface import PlantTruth

FloatArray = NDArray[np.float64]
DEFAULT_SCENARIO = Path(__file__).resolve().parents[1] / "scenarios" / "tumbling_target.toml"


@dataclass(frozen=True)
class Case:
    """One target and relative start (SI units, frames as at the plant seam)."""

    name: str
    inertia_kgm2: tuple[float, float, float]
    rate_body_radps: tuple[float, float, float]
    quaternion: tuple[float, float, float, float]
    docking_point_body_m: tuple[float, float, float]
    mean_motion_radps: float
    mass_kg: float = 100.0
    rho0_lvlh_m: tuple[float, float, float] = (0.0, -10.0, 0.0)
    rho_dot0_lvlh_mps: tuple[float, float, float] = (0.0, 0.0, 0.0)
    servicer_rate_body_radps: tuple[float, float, float] = (0.001, -0.002, 0.0005)


def default_case() -> Case:
    """The default scenario's target (tumbling_target.toml: J = (1000, 2000, 1000), an
    axisymmetric lamina nutating at 2 deg/s) and start."""
    sc = load_scenario(DEFAULT_SCENARIO)
    body = sc.target.body
    assert body is not None
    return Case("default", body.inertia_kgm2, body.rate_body_radps, body.quaternion,
                body.docking_point_body_m, sc.orbit.mean_motion_radps, sc.servicer.mass_kg,
                sc.servicer.position_lvlh_m, sc.servicer.velocity_lvlh_mps)


def cases() -> dict[str, Case]:
    """The default target, a triaxial nutating one, a faster tumble and a principal spin."""
    d = default_case()
    return {
        "default": d,
        "triaxial": replace(d, name="triaxial", inertia_kgm2=(800.0, 1500.0, 2200.0),
                            rate_body_radps=(0.01, 0.05, 0.02),
                            quaternion=(0.1, -0.2, 0.3, math.sqrt(1 - 0.14)),
                            docking_point_body_m=(0.3, 1.2, -0.2),
                            rho_dot0_lvlh_mps=(0.002, 0.001, -0.001)),
        "fast": replace(d, name="fast", inertia_kgm2=(1200.0, 900.0, 1600.0),
                        rate_body_radps=(0.06, -0.03, 0.08), docking_point_body_m=(1.0, 0.0, 0.2),
                        rho0_lvlh_m=(3.0, -12.0, 1.0)),
        "principal": replace(d, name="principal", inertia_kgm2=(800.0, 1500.0, 2200.0),
                             rate_body_radps=(0.0, 0.0, 0.05)),
    }


def truth_series(case: Case, times: FloatArray, force_lvlh_N: FloatArray | None = None,
                 ) -> list[PlantTruth]:
    """Plant truths at ``times`` (increasing, from 0); ``force_lvlh_N`` (3,) a constant
    thrust force held throughout (None: coasting)."""
    n = case.mean_motion_radps
    x0 = np.concatenate([case.rate_body_radps, case.quaternion])
    xt = propagate_attitude(x0, case.inertia_kgm2, times)
    w_s = np.asarray(case.servicer_rate_body_radps)
    q_s0 = Rotation.from_rotvec([0.02, 0.01, -0.03])
    rel0 = np.concatenate([case.rho0_lvlh_m, case.rho_dot0_lvlh_mps])
    f = np.zeros(3) if force_lvlh_N is None else np.asarray(force_lvlh_N, dtype=float)
    C = lvlh_from_reference(times, n, "inertial")
    Ad, Bd = hcw_discrete_closed_form(n, case.mass_kg, np.asarray(times, dtype=float))
    out = []
    for k, t in enumerate(times):
        rel = Ad[k] @ rel0 + Bd[k] @ f
        q_s = (q_s0 * Rotation.from_rotvec(w_s * t)).as_quat()
        out.append(PlantTruth(t=float(t), rho_lvlh=rel[:3], rho_dot_lvlh=rel[3:],
                              x_att_servicer=np.concatenate([w_s, q_s]),
                              x_att_target=xt[k], lvlh_from_eci=C[k],
                              omega_lvlh=np.array([0.0, 0.0, n])))
    return out


def log_ratios(inertia_kgm2: tuple[float, float, float] | FloatArray) -> FloatArray:
    """``[ln(J2/J1), ln(J3/J1)]``."""
    J = np.asarray(inertia_kgm2, dtype=float)
    out: FloatArray = np.log(J[1:] / J[0])
    return out
