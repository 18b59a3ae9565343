"""Issue 32's campaign views: capture ratios, percentiles and the degraded-axis subset."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from mpc_docking.report.campaign_views import capture_ratios, percentile_rows, subset_rows

SUMMARY: dict[str, Any] = {
    "capture_tolerances": {"position_tol_m": 0.01, "velocity_tol_mps": 0.001,
                           "attitude_tol_deg": 2.0, "rate_tol_degps": 0.1},
    "success_status": "docked", "campaign": {"mode": "synchronized"}}


def _cols() -> dict[str, list[Any]]:
    return {"docking_position_error_m": [0.005, 0.008, 0.02],
            "docking_velocity_error_mps": [1e-4, 9e-4, 1e-4],
            "attitude_error_deg": [0.1, 0.2, 0.3], "rate_error_degps": [0.01, 0.01, 0.2],
            "status": ["docked", "docked", "timeout"], "failed_axis": [-1, 2, 2],
            "min_separation_m": [2.02, 2.03, 2.01], "keepout_m": [2.0, 2.0, 2.0],
            "delta_v_mps": [0.1, 0.11, 0.12]}


def test_ratios_are_error_over_tolerance_and_the_worst_is_the_largest() -> None:
    r = capture_ratios(_cols(), SUMMARY)
    np.testing.assert_allclose(r["position"], [0.5, 0.8, 2.0])
    np.testing.assert_allclose(r["worst"], [0.5, 0.9, 2.0])


def test_the_degraded_subset_is_counted_apart() -> None:
    rows = {r[0].strip(): r for r in subset_rows(_cols(), SUMMARY)}
    assert rows["all runs"][1:3] == ["3", "2 (66.7 %)"]
    assert rows["a degraded thruster axis"][1:3] == ["2", "1 (50 %)"]
    assert rows["axis 3 degraded"][1] == "2"
    assert rows["nominal thrusters"][1] == "1"


def test_percentiles_include_the_keepout_margin_small_side() -> None:
    rows = {r[0]: r for r in percentile_rows(_cols(), SUMMARY)}
    margin = next(v for k, v in rows.items() if k.startswith("keep-out margin"))
    assert float(margin[4]) == pytest.approx(0.01)  # the minimum
