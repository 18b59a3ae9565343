"""The solver comparison: the same closed-loop docking flown with OSQP and with Clarabel
as the MPC's convex solver; the outcome, docking errors, fuel and step times side by side.

    python examples/compare_solvers.py [--fast] [--out DIR]

(The solver-study API of the project, ``compare_solvers``, will replace the loop below.)
"""

from __future__ import annotations

import _common

import mpc_docking as mpc

FIGURES = ("status", "docking_position_error_m", "docking_velocity_error_mps", "delta_v_mps",
           "min_separation_m", "solve_time_median_ms", "step_time_p95_ms", "fallbacks")


def main() -> None:
    args = _common.arguments("compare_solvers", __doc__ or "")
    scenario = _common.scenario("tumbling_target.toml", args.fast)
    rows = {}
    for solver in ("clarabel", "osqp"):
        flight = mpc.fly(scenario, solver=solver, mode="point")
        rows[solver] = flight.to_dict()
        mpc.write_outputs(flight, args.out / solver)
    print(f"{'':28s}" + "".join(f"{s:>14s}" for s in rows))
    for name in FIGURES:
        cells = [rows[s][name] for s in rows]
        text = [f"{c:14.4g}" if isinstance(c, float) else f"{c!s:>14s}" for c in cells]
        print(f"{name:28s}" + "".join(text))


if __name__ == "__main__":
    main()
