"""The SCP merit's parts on recorded trajectories equal those recorded before they moved.

``tests/data/merit_reference.npz`` (``make_merit_reference.py`` there, run on the commit in
its ``meta``, when ``docking.py`` still computed every nonlinear violation itself) holds
``cost``, ``violation`` and ``max_violation`` of :class:`~mpc_docking.docking.
DockingLinearizer` for three trajectories (the fly-around guess; a perturbed one violating
every block: attitude defects, thrust box, keep-out, corridor, terminal conditions; an SCP
iterate with small violations) under four configurations (docking, synchronized, corridor,
synchronized with corridor and an MPC-like initial state).

Tolerance.  A rewrite that computes the same terms with the same floating-point operations
may still sum them in another order: for at most eight nonnegative terms that changes the sum
by at most 8 units in the last place (relative 2e-15).  An input that changes by rounding
(the target prediction, the rotations) moves a term by about ``eps`` times its magnitude:
1e-15 for a 6 m terminal position, less for every other term.
So: 1e-13 relative or absolute (scaled units for ``violation``, SI for ``max_violation``),
and the maximum exact up to the same absolute rounding.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from mpc_docking import load_scenario
from mpc_docking.docking import CorridorSettings, DockingLinearizer, docking_model
from mpc_docking.opt.problem import Scaling
from mpc_docking.opt.scp import ScpSettings, Trajectory

DATA = Path(__file__).resolve().parent / "data"
Z = np.load(DATA / "merit_reference.npz", allow_pickle=False)
META: dict[str, Any] = json.loads(str(Z["meta"]))
TOL = 1e-13


def _linearizer(config: dict[str, Any]) -> DockingLinearizer:
    model = docking_model(load_scenario(DATA.parent.parent / META["scenario"]))
    t = np.linspace(0.0, META["tf_s"], META["n_intervals"] + 1)
    target = model.predict_target(t if config["corridor"] else np.array([0.0, META["tf_s"]]))
    x0 = xa0 = None
    if config["offset"]:
        x0 = model.x0 + np.asarray(META["x0_offset"])
        xa0 = model.xa0_servicer + np.asarray(META["xa0_offset"])
    return DockingLinearizer(model, t, target, Scaling(), x0=x0, xa0=xa0,
                             synchronized=config["synchronized"],
                             corridor=CorridorSettings() if config["corridor"] else None)


@pytest.mark.parametrize("config", sorted(META["configs"]))
def test_the_merit_is_the_recorded_one(config: str) -> None:
    lin = _linearizer(META["configs"][config])
    lam = ScpSettings().penalty
    for name in META["trajectories"]:
        traj = Trajectory(**{f: Z[f"traj/{name}/{f}"] for f in ("x", "v", "xa", "m")})
        out = lin(traj)
        ref = {k: float(Z[f"{config}/{name}/{k}"]) for k in ("cost", "violation",
                                                             "max_violation")}
        assert out.cost == pytest.approx(ref["cost"], rel=TOL, abs=TOL), name
        assert out.violation == pytest.approx(ref["violation"], rel=TOL, abs=TOL), name
        assert out.max_violation == pytest.approx(ref["max_violation"], rel=0.0, abs=TOL)
        merit = out.cost + lam * out.violation
        assert merit == pytest.approx(ref["cost"] + lam * ref["violation"], rel=TOL, abs=TOL)
