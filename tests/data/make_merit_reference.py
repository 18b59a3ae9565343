"""Record the SCP merit's parts on fixed trajectories (run once, before a refactoring).

The SCP judges a step by the merit ``J + lambda V`` on the nonlinear trajectory
(:class:`~mpc_docking.opt.scp.Linearization`: ``cost``, ``violation``, ``max_violation``,
evaluated by :class:`~mpc_docking.guidance.docking.DockingLinearizer`).  This script evaluates
them on recorded trajectories for four linearizer configurations of the paper case (N = 20,
tf = 420 s: docking; synchronized; corridor; synchronized with corridor, an MPC-like one from
a state off the initial one) and writes the trajectories, the configurations and the values
to ``tests/data/merit_reference.npz``, so that ``tests/test_merit.py`` can check that the
merit is unchanged by a rewrite of where it is computed.

Trajectories per configuration: ``guess`` (the fly-around guess), ``perturbed`` (the guess
with attitude noise -- defects --, the thrust scaled past its bound, the path pulled inside
the keep-out sphere and off the corridor, and a terminal miss) and ``scp`` (the planner's
reference after three SCP iterations: small violations, the rounding regime).

Usage (from the repository root, so that this checkout's package is the one imported):
``PYTHONPATH=. python tests/data/make_merit_reference.py``; the values are those of the
checkout's code (``commit`` in the file's ``meta``).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from make_reference_solutions import (  # this folder (run as a script)
    checkout_commit,
    write_reference,
)

from mpc_docking import load_scenario
from mpc_docking.guidance.docking import CorridorSettings, DockingLinearizer, docking_model
from mpc_docking.guidance.planner import Planner, fly_around_guess
from mpc_docking.models.target import predict_target
from mpc_docking.opt.problem import Scaling
from mpc_docking.opt.scp import ScpSettings, Trajectory

DATA = Path(__file__).resolve().parent
ROOT = DATA.parents[1]
OUT = DATA / "merit_reference.npz"
SCENARIO = "scenarios/michael2013_tumbling.toml"
N, TF = 20, 420.0
CONFIGS: dict[str, dict[str, Any]] = {
    "docking": {"synchronized": False, "corridor": False, "offset": False},
    "synchronized": {"synchronized": True, "corridor": False, "offset": False},
    "corridor": {"synchronized": False, "corridor": True, "offset": False},
    "synchronized-corridor": {"synchronized": True, "corridor": True, "offset": True},
}
"""``offset``: the linearizer's ``x0``, ``xa0`` off the model's initial state (the MPC)."""
X0_OFFSET = np.array([0.01, -0.02, 0.005, 1e-4, 0.0, -1e-4])
XA0_OFFSET = np.array([1e-4, -2e-4, 0.0, 0.01, 0.0, 0.0, 0.0])


def linearizer(config: dict[str, Any]) -> DockingLinearizer:
    """The linearizer of one configuration (``tests/test_merit.py`` builds the same)."""
    model = docking_model(load_scenario(ROOT / SCENARIO))
    t = np.linspace(0.0, TF, N + 1)
    # the target by solve_ivp at its default rtol 1e-12, as tests/test_merit.py predicts it
    # (the model's closed form differs by that integration's error, ~1e-12)
    times = t if config["corridor"] else np.array([0.0, TF])
    target = predict_target(model.xa0_target[3:], model.xa0_target[:3], model.inertia_target,
                            model.port_target_body, times, mean_motion=model.mean_motion,
                            attitude_frame=model.attitude_frame)
    x0 = xa0 = None
    if config["offset"]:
        x0, xa0 = model.x0 + X0_OFFSET, model.xa0_servicer + XA0_OFFSET
    return DockingLinearizer(model, t, target, Scaling(), x0=x0, xa0=xa0,
                             synchronized=config["synchronized"],
                             corridor=CorridorSettings() if config["corridor"] else None)


def trajectories() -> dict[str, Trajectory]:
    sc = load_scenario(ROOT / SCENARIO)
    guess = fly_around_guess(docking_model(sc), N, TF)
    assert guess.xa is not None and guess.m is not None
    rng = np.random.default_rng(2026)
    x = guess.x.copy()
    x[5:9, :3] *= 1.5 / np.linalg.norm(x[5:9, :3], axis=1, keepdims=True)  # 1.5 m: inside
    x[-1, :3] += [0.05, -0.03, 0.02]  # terminal miss
    x[-2, :3] += [1.5, -0.5, 0.2]  # off the corridor
    perturbed = Trajectory(x=x, v=guess.v * 4.0 + rng.normal(size=guess.v.shape) * 0.05,
                           xa=guess.xa + rng.normal(size=guess.xa.shape) * 1e-3,
                           m=guess.m + rng.normal(size=guess.m.shape) * 0.02)
    planner = Planner(sc, N, coarse_intervals=None)
    scp = planner.plan_fixed_tf(TF, settings=ScpSettings(max_iterations=3)).trajectory
    return {"guess": guess, "perturbed": perturbed, "scp": scp}


def main() -> None:
    commit = checkout_commit()
    arrays: dict[str, Any] = {}
    trajs = trajectories()
    for tname, traj in trajs.items():
        for field in ("x", "v", "xa", "m"):
            arrays[f"traj/{tname}/{field}"] = getattr(traj, field)
    for cname, config in CONFIGS.items():
        lin = linearizer(config)
        for tname, traj in trajs.items():
            out = lin(traj)
            key = f"{cname}/{tname}/"
            arrays[key + "cost"] = np.array(out.cost)
            arrays[key + "violation"] = np.array(out.violation)
            arrays[key + "max_violation"] = np.array(out.max_violation)
            print(f"{cname:22s} {tname:9s} cost {out.cost:.17g} violation "
                  f"{out.violation:.17g} max {out.max_violation:.17g}")
    meta = {"produced_by": "tests/data/make_merit_reference.py", "commit": commit,
            "scenario": SCENARIO, "n_intervals": N, "tf_s": TF, "configs": CONFIGS,
            "x0_offset": X0_OFFSET.tolist(), "xa0_offset": XA0_OFFSET.tolist(),
            "trajectories": sorted(trajs),
            "values": "DockingLinearizer(...)(trajectory): cost, violation, max_violation"}
    write_reference(OUT, arrays, meta)


if __name__ == "__main__":
    main()
