"""A closed-loop docking with navigation noise: the MPC flies the nonlinear truth plant on
estimates with the scenario's ``[navigation]`` sigmas (seeded), in synchronized mode (port
axes aligned and angular rates matched at contact).

    python examples/noisy_docking.py [--fast] [--out DIR]
"""

from __future__ import annotations

import _common
import numpy as np

import mpc_docking as mpc


def main() -> None:
    args = _common.arguments("noisy_docking", __doc__ or "")
    scenario = _common.scenario("tumbling_target.toml", args.fast)
    flight = mpc.fly(scenario, navigation_noise=True, mode="synchronized")
    s = flight.summary
    print(f"{s.scenario}: {s.status} ({s.reason or 'no reason given'}), {s.steps} steps, "
          f"{s.fallbacks} fallbacks")
    print(f"  docking errors {s.docking_position_error_m:.2e} m, "
          f"{s.docking_velocity_error_mps:.2e} m/s; port misalignment "
          f"{s.attitude_error_deg:.3g} deg, rate mismatch {s.rate_error_degps:.3g} deg/s")
    log = flight.to_dataframe()
    est_err = np.hypot.reduce([log[f"rho_est_{c}_lvlh_m"] - log[f"rho_{c}_lvlh_m"]
                               for c in "xyz"], axis=0)
    print(f"  navigation position error: median {np.median(est_err) * 1e3:.2f} mm, "
          f"max {np.max(est_err) * 1e3:.2f} mm")
    for path in mpc.write_outputs(flight, args.out):
        print(f"wrote {path}")


if __name__ == "__main__":
    main()
