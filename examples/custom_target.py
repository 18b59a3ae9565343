"""A custom target defined in code: a triaxial body tumbling about twice as fast as the
seed's, built from the default scenario with :func:`mpc_docking.scenario_with`; planned,
then flown in closed loop starting from that plan.

    python examples/custom_target.py [--fast] [--out DIR]
"""

from __future__ import annotations

import _common

import mpc_docking as mpc

TARGET = {
    "inertia_kgm2": [800.0, 1500.0, 2200.0],     # triaxial (the seed's is axisymmetric)
    "rate_body_radps": [0.01, 0.06, 0.03],       # |w| = 3.9 deg/s (seed: 2.2 deg/s)
}


def main() -> None:
    args = _common.arguments("custom_target", __doc__ or "")
    fast = ({k: None if v is None else dict(v) for k, v in _common.FAST_CHANGES.items()}
            if args.fast else {})
    # saved as a file, so that the results carry scenario.toml (their reports re-render)
    scenario = mpc.scenario_with(_common.SCENARIOS / "tumbling_target.toml",
                                 save_as=args.out / "fast_triaxial.toml", name="fast_triaxial",
                                 target=TARGET, **fast)
    plan = mpc.plan(scenario, tf_s=scenario.maneuver.tf_max_s)
    print(f"plan: {plan.status}, verified {plan.verified}, cost {plan.summary.cost:.6g}")
    flight = mpc.fly(scenario, plan=plan, mode="point")
    s = flight.summary
    print(f"flight from the plan: {s.status} ({s.reason or '-'}), capture at {s.t_capture_s} s, "
          f"docking errors {s.docking_position_error_m:.2e} m, "
          f"{s.docking_velocity_error_mps:.2e} m/s")
    for path in mpc.write_outputs(flight, args.out / "run"):
        print(f"wrote {path}")


if __name__ == "__main__":
    main()
