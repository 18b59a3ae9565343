"""Issue 32: report text that says only what the data shows, and command lines that run."""

from __future__ import annotations

import shlex

import numpy as np

from mpc_docking.report.builder import command_line
from mpc_docking.report.plan_figures import tf_search_text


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
