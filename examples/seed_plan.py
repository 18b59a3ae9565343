"""Reproduce the seed plan: Michael et al. (2013), Sec. 4 -- the optimal docking to the
tumbling target at tf = 420 s on N = 210 intervals (the paper's Figs. 1-3), verified by
re-simulation on the continuous nonlinear model.

    python examples/seed_plan.py [--fast] [--out DIR]

``--fast``: N = 50 (the paper's coarsest grid of Table 2), same tf.
"""

from __future__ import annotations

import _common

import mpc_docking as mpc


def main() -> None:
    args = _common.arguments("seed_plan", __doc__ or "")
    scenario = mpc.load_scenario(_common.SCENARIOS / "michael2013_tumbling.toml")
    plan = mpc.plan(scenario, tf_s=420.0, n_intervals=50 if args.fast else 210)
    s = plan.summary
    print(f"{s.scenario}: {s.status}, verified {s.verified}, N = {s.N}, tf = {s.tf_s:g} s")
    print(f"  cost {s.cost:.6g} (thrust {s.cost_thrust:.6g}, torque {s.cost_torque:.6g}), "
          f"delta-v {s.delta_v_mps:.4g} m/s, {s.iterations} SCP iterations")
    print(f"  re-simulated docking errors {s.docking_position_error_m:.2e} m, "
          f"{s.docking_velocity_error_mps:.2e} m/s; min separation {s.min_separation_m:.4f} m")
    nodes = plan.to_dataframe()
    print(nodes[["t_s", "rho_x_lvlh_m", "rho_y_lvlh_m", "force_x_lvlh_N"]].head(3))
    for path in mpc.write_outputs(plan, args.out):
        print(f"wrote {path}")


if __name__ == "__main__":
    main()
