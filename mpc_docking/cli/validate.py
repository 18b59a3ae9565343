"""``mpc-docking validate FILE``: check a scenario and print a short summary."""

from __future__ import annotations

import argparse
import math

import numpy as np

from mpc_docking.cli.base import (
    EXIT_OK,
    add_scenario_argument,
    command,
)
from mpc_docking.scenario import Scenario, load_scenario


def _fmt_vec(v: tuple[float, ...] | None) -> str:
    return "-" if v is None else "[" + ", ".join(f"{c:.6g}" for c in v) + "]"


def scenario_summary(scn: Scenario) -> str:
    """A short human-readable summary of a validated scenario (several lines)."""
    n = scn.orbit.mean_motion_radps
    s, m = scn.servicer, scn.maneuver
    axes = "body" if scn.dof == 6 else "LVLH"
    tf = "free" if m.tf_s is None else f"fixed at {m.tf_s:.6g} s"
    torque = "" if s.max_torque_Nm is None else f", torque <= {s.max_torque_Nm:.6g} N m per axis"
    lines = [
        f"scenario      {scn.name}" + (f"  ({scn.source})" if scn.source else ""),
        f"model         dof {scn.dof}, attitude_frame {scn.attitude_frame}",
        f"orbit         a = {scn.orbit.semi_major_axis_m:.9g} m, n = {n:.6e} rad/s "
        f"(period {2.0 * math.pi / n / 60.0:.2f} min)" + (", J2 in truth" if scn.orbit.j2 else "")
        + (", gravity gradient in truth" if scn.orbit.gravity_gradient else ""),
        f"servicer      M = {s.mass_kg:.6g} kg, thrust <= {s.max_thrust_N:.6g} N per {axes} axis"
        f"{torque}",
        f"start         rho0 = {_fmt_vec(s.position_lvlh_m)} m "
        f"(|rho0| = {float(np.linalg.norm(s.position_lvlh_m)):.6g} m), "
        f"rho_dot0 = {_fmt_vec(s.velocity_lvlh_mps)} m/s",
        f"keep-out      |rho| >= {scn.keepout_radius_m:.6g} m",
    ]
    if scn.dof == 6 and scn.target.body is not None:
        b = scn.target.body
        lines.append(
            f"target        J = {_fmt_vec(b.inertia_kgm2)} kg m^2, "
            f"w0 = {_fmt_vec(b.rate_body_radps)} rad/s, d = {_fmt_vec(b.docking_point_body_m)} m"
        )
    else:
        lines.append(
            f"final state   r_f = {_fmt_vec(m.final_position_lvlh_m)} m, "
            f"v_f = {_fmt_vec(m.final_velocity_lvlh_mps)} m/s"
        )
    cost = m.cost + (f" (w = {m.weight_w:.6g})" if m.cost == "time_fuel" else "")
    lines.append(
        f"maneuver      cost {cost}, tf in [{m.tf_min_s:.6g}, {m.tf_max_s:.6g}] s ({tf}), "
        f"N = {m.n_intervals} (dt = "
        + (f"{m.tf_s / m.n_intervals:.6g} s at tf" if m.tf_s is not None
           else f"{m.tf_max_s / m.n_intervals:.6g} s at tf_max") + ")"
    )
    return "\n".join(lines)


@command("validate", help="check a scenario file and print a summary",
         arguments=add_scenario_argument)
def validate(args: argparse.Namespace) -> int:
    """Load and validate a scenario; print a short summary. Exit 2 if it is malformed."""
    print(scenario_summary(load_scenario(args.scenario)))
    return EXIT_OK


