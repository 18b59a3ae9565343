"""Issue 32: one keep-out rule, stated once (:mod:`mpc_docking.models.keepout`), used by the
plan's verification, the run's collision check and the reports."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from mpc_docking.guidance.plan_summary import TOLERANCES
from mpc_docking.guidance.planner import constraint_model
from mpc_docking.models.keepout import (
    KEEPOUT_TOLERANCE_M,
    PLAN_KEEPOUT_MARGIN_M,
    keepout_met,
)
from mpc_docking.report.plan import plan_tolerances
from mpc_docking.scenario import Capture
from mpc_docking.sim.flight.options import COLLISION_TOLERANCE_M


def test_plans_and_runs_share_the_tolerance() -> None:
    assert TOLERANCES["min_separation_margin_m"] == -KEEPOUT_TOLERANCE_M
    assert COLLISION_TOLERANCE_M == KEEPOUT_TOLERANCE_M


@pytest.mark.parametrize(("margin", "met"), [(0.0, True), (-1e-6, True), (-2.0e-6, False),
                                             (-4.35e-6, False), (-1e-3, False)])
def test_a_penetration_beyond_the_tolerance_is_not_met(margin: float, met: bool) -> None:
    """The committed plans penetrated by 2.0e-6 m and 4.35e-6 m and read "met" at -1e-3 m."""
    assert keepout_met(margin) is met


def test_the_plan_constrains_a_grown_sphere() -> None:
    from mpc_docking.guidance.docking import docking_model
    from mpc_docking.scenario import load_scenario

    model = docking_model(load_scenario("scenarios/tumbling_target.toml"))
    fine, coarse = constraint_model(model, 2.0), constraint_model(model, 8.4)
    assert fine.keepout_m - model.keepout_m >= max(PLAN_KEEPOUT_MARGIN_M, 2 * 4.35e-6)
    # N = 50 over 420 s dipped by 1.1e-4 m below the grown sphere: the margin grows as dt^2
    assert coarse.keepout_m - model.keepout_m == pytest.approx(4e-6 * 8.4**2)
    assert coarse.keepout_m - model.keepout_m > 2 * 1.1e-4


def test_plan_page_one_uses_the_verification_tolerances() -> None:
    """Page 1 of a plan paired the position error with the 1 cm capture tolerance while its
    appendix used 1e-6 m."""
    cap = Capture()
    point = plan_tolerances(cap, "point")
    assert point.position_tol_m == TOLERANCES["docking_position_error_m"]
    assert point.velocity_tol_mps == TOLERANCES["docking_velocity_error_mps"]
    assert point.attitude_tol_deg == cap.attitude_tol_deg  # not constrained: a run's need
    sync = plan_tolerances(cap, "synchronized")
    assert sync.attitude_tol_deg == pytest.approx(np.degrees(1e-5))



def test_intersample_penetration_of_a_straight_pass() -> None:
    """A coasting pass (no force) tangent to the sphere at a node: the HCW flow between
    the nodes stays out of it (0); moved in by 1 cm it is 1 cm in, to the HCW flow's own
    bend over the interval: the Coriolis acceleration 2 n v over dt, n v dt^2 (8e-4 m)."""
    import numpy as np

    from mpc_docking.guidance.docking import docking_model
    from mpc_docking.guidance.planner import intersample_penetration
    from mpc_docking.opt.scp import Trajectory
    from mpc_docking.scenario import load_scenario

    root = Path(__file__).resolve().parents[1]
    m = docking_model(load_scenario(root / "scenarios" / "tumbling_target.toml"))
    R, v, dt = m.keepout_m, 0.05, 4.0
    t = np.arange(6) * dt
    x = np.column_stack([np.full(6, R + 0.5), v * (t - t[-1] / 2), np.zeros(6),
                         np.zeros(6), np.full(6, v), np.zeros(6)])
    assert intersample_penetration(Trajectory(x=x, v=np.zeros((5, 3))), m, dt) == 0.0
    inside = x.copy()
    inside[:, 0] = R - 0.01
    dip = intersample_penetration(Trajectory(x=inside, v=np.zeros((5, 3))), m, dt)
    assert abs(dip - 0.01) <= m.mean_motion * v * dt**2
