"""The plan job: verification by re-simulation, summary fields, CLI outputs."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from mpc_docking import load_scenario
from mpc_docking.cli import main
from mpc_docking.guidance.verify import resimulate
from mpc_docking.jobs.plan import PlanOutcome, execute_plan, verification_failures

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "scenarios" / "michael2013_tumbling.toml"
SUMMARY_KEYS = (
    "status", "N", "solver", "iterations", "solve_time_s", "resolve_time_s", "cost",
    "cost_thrust", "cost_torque", "tf_s", "delta_v_mps", "docking_position_error_m",
    "docking_velocity_error_mps", "min_separation_m", "max_body_thrust_N", "max_torque_Nm",
)


@pytest.fixture(scope="module")
def outcome() -> PlanOutcome:
    return execute_plan(load_scenario(PAPER), n_intervals=50, tf=420.0)


def test_plan_is_verified_on_the_continuous_nonlinear_model(outcome: PlanOutcome) -> None:
    s = outcome.summary
    assert s.status == "converged" and s.verified
    # the tolerances: docking point 1e-6 m and 1e-7 m/s on a DOP853 (rtol 1e-11)
    # re-simulation; the continuous trajectory (dense output, not nodes) outside 2 m - 1e-3 m
    assert s.docking_position_error_m < 1e-6
    assert s.docking_velocity_error_mps < 1e-7
    assert s.min_separation_m >= 2.0 - 1e-3
    assert s.max_body_thrust_N <= 0.1 * (1 + 1e-6)
    assert s.max_torque_Nm <= 1.0


def test_verification_detects_a_wrong_plan(outcome: PlanOutcome) -> None:
    # the re-simulation is independent of the optimizer: 1 % more thrust misses the port
    traj = outcome.plan.trajectory
    assert traj.m is not None
    wrong = resimulate(outcome.planner.model, outcome.plan.t, 1.01 * traj.v, traj.m)
    assert wrong.docking_position_error_m > 1e-3
    # and the verdict names each failed check with its figures (a status has its reason)
    failures = verification_failures(outcome.planner, outcome.plan, wrong, sync=False)
    assert failures and failures[0].startswith("re-simulated docking position error")
    # the discrete plan met the conditions: the reason says so (not the case of `wrong`'s
    # 1e-3 m, which is not the grid's error, but the text cannot tell a wrong plan from a
    # coarse grid: it states what was measured)
    assert "the discrete plan meets it" in failures[0]


def test_verified_plan_has_no_verification_reason(outcome: PlanOutcome) -> None:
    assert outcome.summary.verification == ""
    assert verification_failures(outcome.planner, outcome.plan, outcome.resim, sync=False) == []


@pytest.mark.slow
def test_plan_command_writes_summary_trajectory_figures_and_report(tmp_path: Path) -> None:
    out = tmp_path / "plan"
    code = main(["plan", str(PAPER), "--N", "20", "--tf", "420", "--compare", "", "--out",
                 str(out)])
    assert code == 0
    summary = json.loads((out / "summary.json").read_text())
    for key in SUMMARY_KEYS:
        assert key in summary, key
    assert summary["N"] == 20 and summary["tf_s"] == 420.0 and summary["verified"]
    with np.load(out / "trajectory.npz") as npz:
        assert npz["v"].shape == (20, 3) and npz["x"].shape == (21, 6)
    for name in ("fig1_docking_points.png", "fig2_controls.png", "fig3_trajectory.png",
                 "report.pdf", "scenario.toml"):
        assert (out / name).stat().st_size > 0, name


def test_plan_command_rejects_a_bad_grid_cleanly(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    code = main(["plan", str(PAPER), "--N", "1", "--out", str(tmp_path / "x")])
    err = capsys.readouterr().err
    assert code == 2 and err.startswith("error:") and "Traceback" not in err
    assert not (tmp_path / "x").exists()
