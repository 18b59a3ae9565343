"""Issue 32: report text that says only what the data shows, and command lines that run."""

from __future__ import annotations

import shlex

import numpy as np

from mpc_docking.report.plan_figures import tf_search_text
from mpc_docking.report.scaffold import command_line


def test_one_valley_is_not_an_oscillation_and_a_gap_is_not_global() -> None:
    """The committed tf search: one valley, its unconverged samples all below 313 s."""
    tf = np.linspace(100.0, 420.0, 20)
    cost = 1.0 + ((tf - 380.0) / 100.0) ** 2
    converged = tf >= 313.0
    text = tf_search_text(tf, cost, converged, 100.0, 420.0)
    assert "one valley" in text and "oscillates" not in text
    assert "not shown to be the best over the whole range" in text
    assert "global" not in text


def test_several_minima_oscillate_and_full_cover_is_the_range() -> None:
    tf = np.linspace(100.0, 420.0, 33)
    cost = 2.0 + np.sin(tf / 15.0)
    text = tf_search_text(tf, cost, np.ones(tf.size, dtype=bool), 100.0, 420.0)
    assert "oscillates with the target's tumble" in text
    assert "cover [100, 420] s" in text


def test_printed_command_lines_run() -> None:
    """The tf-search report printed ``--compare ,``: an empty value is shell-quoted, a flag
    given as true is a bare flag, and the words parse back to the arguments."""
    cmd = command_line("plan", "scenarios/michael2013_tumbling.toml",
                       {"compare": "", "ipopt": True, "noise": False, "tf": 420.0})
    assert cmd == ("mpc-docking plan scenarios/michael2013_tumbling.toml "
                   "--compare '' --ipopt --tf 420")
    assert shlex.split(cmd)[3:5] == ["--compare", ""]


def test_plan_captions_follow_the_mode() -> None:
    """The synchronized plan's attitude caption was point-mode text, and its A.3 said
    "port misalignment at tf (not constrained by the plan)" for a plan that constrains it."""
    from dataclasses import replace
    from pathlib import Path

    from mpc_docking.report.plan import _checks, attitude_mode_text, load_plan_result

    point = load_plan_result(Path(__file__).parent / "data" / "plan_n20")
    sync = replace(point, summary=replace(point.summary, mode="synchronized"))
    assert "matches the docking points only" in attitude_mode_text(point)
    assert "constrains both at tf" in attitude_mode_text(sync)
    assert "matches the docking points only" not in attitude_mode_text(sync)
    sync_checks = [q for q, *_ in _checks(sync)]
    assert "Port misalignment at tf (constrained: synchronized plan)" in sync_checks
    assert not any("Port misalignment" in q for q, *_ in _checks(point))


def test_decrease_tolerance_is_relative_to_the_reference_merit() -> None:
    """The SCP tests the predicted decrease against tol_decrease * max(1, |merit|) of the
    iteration's reference (the synchronized plan: 1e-4 x 22.7 = 2.3e-3, not 1e-4)."""
    from mpc_docking.report.plan_scp import decrease_tolerance

    merit = np.array([30.0, 25.0, 26.0, 22.7])
    accepted = np.array([True, True, False, True])
    tol = decrease_tolerance(merit, accepted, 1e-4)
    np.testing.assert_allclose(tol, [3.0e-3, 3.0e-3, 2.5e-3, 2.5e-3], rtol=1e-12)
    assert decrease_tolerance(np.array([0.5]), np.array([True]), 1e-4)[0] == 1e-4


def test_three_dof_scenario_rows_carry_no_six_dof_boilerplate() -> None:
    """Bevilacqua run pages carried "Michael et al.: 7 071 000", capture tolerances in deg
    and a thrust bound in N standing for an acceleration."""
    from mpc_docking.report.parameters import scenario_rows
    from mpc_docking.scenario import load_scenario

    rows = [r for r in scenario_rows(load_scenario("scenarios/bevilacqua2008_case3.toml"))
            if isinstance(r, list)]
    text = " ".join(str(c) for r in rows for c in r)
    assert "Michael et al" not in text
    assert not any(r[2] in ("deg", "deg/s") for r in rows)
    accel = next(r for r in rows if "acceleration bound" in str(r[0]))
    assert accel[1:3] == ["0.0138", "m/s²"]
    six = " ".join(str(c) for r in scenario_rows(load_scenario("scenarios/tumbling_target.toml"))
                   if isinstance(r, list) for c in r)
    assert "capture.attitude_tol_deg" in six


def test_fuel_note_states_both_definitions_and_the_gap() -> None:
    from mpc_docking.report.rendezvous_tables import fuel_note

    s = {"paper": {"optimal_delta_v_mps": 0.22}, "fuel_at_paper_tf": {"delta_v_mps": 0.13656}}
    note = fuel_note(s)
    assert "Eq. (38)" in note and "0.22 m/s" in note and "ours is 38 % below it" in note
    assert "no method can use less" not in note
    assert "terminal-approach direction" in note
