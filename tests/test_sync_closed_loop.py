"""Synchronized closed loop on targets the controller was not tuned on (issue 11).

The three measured failures (tests/data/sync_*.toml, derived from
scenarios/tumbling_target.toml: a triaxial tumbler, a 3.4 deg/s tumble, an offset start
with a drift velocity) and targets drawn by a seeded generator (test_sync_plan.dispersed):
each must dock in synchronized mode (every capture tolerance in the truth plant) with a
cost within :data:`COST_LIMIT` of the synchronized open-loop optimum of the same case
(:func:`mpc_docking.guidance.synchronized.plan_synchronized` on the loop's own control grid,
``t_dock / Ts`` equal intervals).
"""

from __future__ import annotations

from pathlib import Path

import pytest
from test_sync_plan import dispersed

from mpc_docking import load_scenario
from mpc_docking.guidance.docking import docking_model
from mpc_docking.guidance.synchronized import plan_synchronized
from mpc_docking.scenario import Scenario
from mpc_docking.sim.flight.manager import run_closed_loop
from mpc_docking.sim.limits import scheduled_docking_time

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "tests" / "data"
COST_LIMIT = 0.10
"""Issue 11: the synchronized closed loop within 10 % of the synchronized open-loop
optimum of the same case."""
BASIN_LIMIT = 0.02
"""... and in the optimum's basin: within 2 %, below the smallest measured gap between
basins (9 %: 44.1 against 48.2 on the 3.4 deg/s tumble, where a mis-ranked multi-start
once flew the loop to 48.19, inside the 10 % limit) and above the closed loop's measured
excess (0.05-0.1 %) plus the horizon grid's discretization difference (0.3 %)."""


def check(sc: Scenario) -> None:
    t_dock = scheduled_docking_time(sc)
    r = run_closed_loop(sc, t_dock=t_dock, mode="synchronized")
    s = r.summary
    assert s.status == "docked", (s.status, s.reason)
    cap = sc.capture
    assert s.attitude_error_deg <= cap.attitude_tol_deg
    assert s.rate_error_degps <= cap.rate_tol_degps
    assert s.min_separation_m >= s.keepout_m - 1e-6
    N = round(t_dock / sc.mpc.control_period_s)
    plan = plan_synchronized(docking_model(sc), N, t_dock)
    assert plan.converged
    print(f"{sc.name}: {s.status}, closed-loop cost {s.cost:.5f}, open-loop optimum "
          f"{plan.cost:.5f} ({100.0 * (s.cost / plan.cost - 1.0):+.2f} %)")
    assert s.cost <= (1.0 + COST_LIMIT) * plan.cost, (s.cost, plan.cost)
    assert s.cost <= (1.0 + BASIN_LIMIT) * plan.cost, (s.cost, plan.cost)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["sync_triaxial", "sync_fast", "sync_drift"])
def test_measured_cases_dock_near_the_synchronized_optimum(name: str) -> None:
    check(load_scenario(DATA / f"{name}.toml"))


@pytest.mark.slow
@pytest.mark.parametrize("draw", [21, 22])
def test_dispersed_targets_dock_near_the_synchronized_optimum(draw: int) -> None:
    check(dispersed(load_scenario(ROOT / "scenarios" / "tumbling_target.toml"), draw))
