"""The SCP merit's parts on recorded trajectories equal those recorded before they moved.

``tests/data/merit_reference.npz`` (``make_merit_reference.py`` there, run on the commit in
its ``meta``, when ``docking.py`` still computed every nonlinear violation itself) holds
``cost``, ``violation`` and ``max_violation`` of :class:`~mpc_docking.guidance.docking.
DockingLinearizer` for three trajectories (the fly-around guess; a perturbed one violating
every block: attitude defects, thrust box, keep-out, corridor, terminal conditions; an SCP
iterate with small violations) under four configurations (docking, synchronized, corridor,
synchronized with corridor and an MPC-like initial state).

Tolerance.  The blocks (:mod:`mpc_docking.opt.blocks`) now evaluate their own violations
with the same floating-point operations, and :func:`~mpc_docking.opt.blocks.
nonlinear_violation` adds the terms in the order the linearizer did
(:data:`~mpc_docking.opt.blocks.MERIT_ORDER`): measured bitwise equal, all 36 values.  The
tolerance is for inputs that change by rounding (the target prediction, the rotations: a
rewrite of those for speed): a term moves by about ``eps`` times its magnitude, 1e-15 for a
6 m terminal position, less for every other term, and a sum of at most eight nonnegative
terms in another order by at most 8 units in the last place (relative 2e-15).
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
from mpc_docking.guidance import docking
from mpc_docking.guidance.docking import CorridorSettings, DockingLinearizer, docking_model
from mpc_docking.models.target import predict_target
from mpc_docking.opt.blocks import (
    BLOCKS,
    MERIT_ORDER,
    NonlinearPoint,
    Violation,
    nonlinear_violation,
)
from mpc_docking.opt.problem import Scaling, SubproblemSpec
from mpc_docking.opt.scp import ScpSettings, Trajectory

DATA = Path(__file__).resolve().parent / "data"
Z = np.load(DATA / "merit_reference.npz", allow_pickle=False)
META: dict[str, Any] = json.loads(str(Z["meta"]))
TOL = 1e-13


def _linearizer(config: dict[str, Any]) -> DockingLinearizer:
    model = docking_model(load_scenario(DATA.parent.parent / META["scenario"]))
    t = np.linspace(0.0, META["tf_s"], META["n_intervals"] + 1)
    # the recording's target prediction (solve_ivp, rtol 1e-12): the model's closed form
    # differs from it by that integration's own error (~1e-12), beyond this test's rounding
    times = t if config["corridor"] else np.array([0.0, META["tf_s"]])
    target = predict_target(model.xa0_target[3:], model.xa0_target[:3], model.inertia_target,
                            model.port_target_body, times, mean_motion=model.mean_motion,
                            attitude_frame=model.attitude_frame)
    x0 = xa0 = None
    if config["offset"]:
        x0 = model.x0 + np.asarray(META["x0_offset"])
        xa0 = model.xa0_servicer + np.asarray(META["xa0_offset"])
    return DockingLinearizer(model, t, target, Scaling(), x0=x0, xa0=xa0,
                             synchronized=config["synchronized"],
                             corridor=CorridorSettings() if config["corridor"] else None)


def _synchronization_change(lin: DockingLinearizer, traj: Trajectory) -> tuple[float, float,
                                                                            float]:
    """What the recording's synchronized attitude rows were and what they are now, at
    ``traj``'s last node: the recorded port-axis sum ``R(q) d_S / (|d_S| |q|^2) + R_T d_T /
    |d_T|`` (recomputed here by that formula) and the relative-attitude error of the mated
    port frames ``E(q*) q`` (:mod:`mpc_docking.models.ports`, the roll constrained too):
    ``(sum |new| - sum |old|, max |old|, max |new|)``, the merit's change in its unscaled
    rows."""
    from scipy.spatial.transform import Rotation

    from mpc_docking.models.attitude import rotation_matrix
    from mpc_docking.models.ports import attitude_error_matrix

    m = lin.model
    assert traj.xa is not None
    q = traj.xa[-1, 3:]
    # the target's attitude at tf of the linearizer's own prediction (the recording's
    # solve_ivp one, 1e-12 from the closed form): q_T = q* (x) F^-1
    q_T = (Rotation.from_quat(lin.q_star) * Rotation.from_quat(m.mating).inv()).as_quat()
    R_T = rotation_matrix(q_T)
    old = (rotation_matrix(q) @ m.port_servicer_body / (np.linalg.norm(m.port_servicer_body)
                                                         * float(q @ q))
           + R_T @ m.port_target_body / np.linalg.norm(m.port_target_body))
    new = attitude_error_matrix(m.mated_attitude(q_T)) @ q
    return (float(np.abs(new).sum() - np.abs(old).sum()), float(np.abs(old).max()),
            float(np.abs(new).max()))


@pytest.mark.parametrize("config", sorted(META["configs"]))
def test_the_merit_is_the_recorded_one(config: str) -> None:
    """The recorded merits; for a synchronized configuration, with the recording's port-axis
    rows replaced by the relative-attitude rows (the one change of the terminal conditions
    since the recording: the clocking constrained), the rest unchanged."""
    lin = _linearizer(META["configs"][config])
    lam = ScpSettings().penalty
    for name in META["trajectories"]:
        traj = Trajectory(**{f: Z[f"traj/{name}/{f}"] for f in ("x", "v", "xa", "m")})
        out = lin(traj)
        ref = {k: float(Z[f"{config}/{name}/{k}"]) for k in ("cost", "violation",
                                                             "max_violation")}
        if META["configs"][config]["synchronized"]:
            change, old_max, new_max = _synchronization_change(lin, traj)
            ref["violation"] += change
            if old_max < ref["max_violation"]:  # the old rows were not the largest
                ref["max_violation"] = max(ref["max_violation"], new_max)
            else:  # they were: the largest is now the new rows' or another block's
                assert out.max_violation >= new_max
                ref["max_violation"] = out.max_violation
        assert out.cost == pytest.approx(ref["cost"], rel=TOL, abs=TOL), name
        assert out.violation == pytest.approx(ref["violation"], rel=TOL, abs=TOL), name
        assert out.max_violation == pytest.approx(ref["max_violation"], rel=0.0, abs=TOL)
        merit = out.cost + lam * out.violation
        assert merit == pytest.approx(ref["cost"] + lam * ref["violation"], rel=TOL, abs=TOL)


def test_every_block_violation_is_exercised(monkeypatch: pytest.MonkeyPatch) -> None:
    """The perturbed trajectory violates every block that has a nonlinear violation (so the
    comparison above covers each block's function), and the merit's V is their sum."""
    points: list[NonlinearPoint] = []

    def spy(spec: SubproblemSpec, p: NonlinearPoint, S: Scaling) -> Violation:
        points.append(p)
        return nonlinear_violation(spec, p, S)

    monkeypatch.setattr(docking, "nonlinear_violation", spy)
    lin = _linearizer(META["configs"]["synchronized-corridor"])
    out = lin(Trajectory(**{f: Z[f"traj/perturbed/{f}"] for f in ("x", "v", "xa", "m")}))
    spec, S = lin.merit_spec, lin.scaling
    parts = {b.name: b.violation(spec, points[-1], S) for b in BLOCKS if b.applies(spec)}
    terms = {k: v for k, v in parts.items() if v is not None}
    assert set(terms) == {"attitude_dynamics", "terminal", "thrust_box", "keepout", "corridor"}
    assert all(v.l1 > 0.0 and v.worst > 0.0 for v in terms.values()), terms
    assert out.violation == pytest.approx(sum(v.l1 for v in terms.values()), rel=1e-15)
    assert out.max_violation == max(v.worst for v in terms.values())
    merit = nonlinear_violation(spec, points[-1], S)
    assert list(merit.terms) == list(MERIT_ORDER)  # every term, in the order of the sum
    assert merit.l1 == out.violation


@pytest.mark.parametrize("config", sorted(META["configs"]))
def test_the_merit_only_evaluation_equals_the_linearization(config: str) -> None:
    """``DockingLinearizer.merit`` (the SCP's last-iteration candidate: no Jacobians) gives
    the linearization's cost and violations bitwise: the same operations (the flow of
    :func:`~mpc_docking.opt.discretization.attitude_flow` is ``discretize_attitude``'s)."""
    lin = _linearizer(META["configs"][config])
    for name in META["trajectories"]:
        traj = Trajectory(**{f: Z[f"traj/{name}/{f}"] for f in ("x", "v", "xa", "m")})
        full, cheap = lin(traj), lin.merit(traj)
        assert cheap.data is None
        assert (cheap.cost, cheap.violation, cheap.max_violation) == (
            full.cost, full.violation, full.max_violation), name
