"""The campaign report's analysis views (mpc_docking.report.campaign_views) on a synthetic
campaign: margins as error/tolerance percentiles with the worst run named, the degraded-
axis runs apart, the dispersions that are on, and log axes (no symmetric-log seam)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from mpc_docking.report import campaign_views as views
from mpc_docking.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[1]
TOL = {"position_tol_m": 0.01, "velocity_tol_mps": 0.001, "attitude_tol_deg": 2.0,
       "rate_tol_degps": 0.1}


def _campaign(n: int = 50) -> tuple[dict[str, list[object]], dict[str, object]]:
    rng = np.random.default_rng(1)
    pos = rng.uniform(0.0, 0.009, n)
    pos[7] = 0.0095  # the worst successful run
    status = ["docked"] * n
    status[3] = "timeout"
    pos[3] = 0.05  # a failure's miss is not a margin
    failed = np.full(n, -1)
    failed[[5, 9]] = 1
    cols: dict[str, list[object]] = {
        "index": list(range(n)), "status": status,
        "docking_position_error_m": list(pos),
        "docking_velocity_error_mps": list(rng.uniform(0, 5e-4, n)),
        "attitude_error_deg": list(rng.uniform(0, 0.1, n)),
        "rate_error_degps": list(rng.uniform(0, 0.01, n)),
        "failed_axis": list(failed), "mass_kg": list(rng.normal(100, 2, n)),
        "nav_scale": [1.0] * n,  # does not vary: not drawn as a parameter
    }
    summary: dict[str, object] = {"capture_tolerances": TOL, "success_status": "docked",
                                  "campaign": {"mode": "synchronized"}}
    return cols, summary


def test_margins_are_percentiles_of_error_over_tolerance() -> None:
    cols, summary = _campaign()
    rows = {r[0]: r for r in views.margin_rows(cols, summary)}
    assert set(rows) == {"position", "velocity", "port misalignment", "rate mismatch"}
    ok = [i for i, s in enumerate(cols["status"]) if s == "docked"]
    r = np.asarray(cols["docking_position_error_m"], dtype=float)[ok] / 0.01
    assert rows["position"][1] == f"{np.percentile(r, 50):.3g}"
    assert rows["position"][4] == f"{0.95:.3g}" and rows["position"][5] == "7"
    assert views.worst_margin(cols, summary) == ("position", pytest.approx(0.95))


def test_point_mode_requires_only_the_docking_points() -> None:
    cols, summary = _campaign()
    summary["campaign"] = {"mode": "point"}
    assert [r[0] for r in views.margin_rows(cols, summary)] == ["position", "velocity"]


def test_degraded_axis_runs_apart() -> None:
    cols, summary = _campaign()
    deg, rest = views.degraded_rows(cols, summary)
    assert deg[:3] == ["a thruster axis degraded", "2", "2 (100.0 %)"]
    assert rest[1] == "48" and rest[2].startswith("47 ")


def test_parameters_that_vary_only_and_log_axes() -> None:
    cols, summary = _campaign()
    params = views.drawn_parameters(cols)
    assert list(params) == ["servicer mass [kg]"]
    fig = views.parameters_figure(cols, summary)
    assert fig is not None and fig.axes[0].get_yscale() == "log"
    for a in views.errors_figure(cols, summary).axes:
        assert a.get_xscale() == "log" and a.get_yscale() == "log"


def test_the_dispersions_on_are_listed() -> None:
    sc = load_scenario(ROOT / "scenarios" / "tumbling_target.toml")
    rows = {r[0]: r for r in views.dispersion_rows(sc)}
    assert rows["position_sigma_m"][1] == "0.3"
    assert rows["navigation_scale"][1] == "[0.5, 1.5]"
    assert "max_thrust_N" not in rows  # off (a design range [0, 0])
    assert rows["position_sigma_m"][2]  # its meaning, from the field's documentation


def test_the_navigation_view_of_filter_runs() -> None:
    """The filter's draws are drawn parameters (the prior's worst log ratio error, the
    sensor scale, the outage); the navigation page marks each run by its verdict and is
    absent without filter runs."""
    n = 6
    nan = float("nan")
    cols: dict[str, list[object]] = {
        "status": ["docked"] * n, "observation_s": [100.0, 150.0, 200.0, 120.0, 90.0, 300.0],
        "sensor_scale": [0.5, 0.8, 1.0, 1.2, 1.6, 2.0],
        "outage_duration_s": [nan, 10.0, nan, 20.0, nan, nan],
        "prior_inertia_1_kgm2": [1000.0] * n, "prior_inertia_2_kgm2": [2000.0] * n,
        "prior_inertia_3_kgm2": [1100.0] * n,
        "target_inertia_1_kgm2": [1000.0] * n, "target_inertia_2_kgm2": [2200.0] * n,
        "target_inertia_3_kgm2": [1000.0] * n}
    for name in ("translation", "attitude"):
        cols[f"nees_{name}_mean"] = [6.0, 5.0, 20.0, 2.0, 7.0, 6.5]
        cols[f"nees_{name}_consistent"] = [1.0, 1.0, 0.0, 0.0, 1.0, 1.0]
        cols[f"nees_{name}_optimistic"] = [0.0, 0.0, 1.0, 0.0, 0.0, 0.0]
    err = views.prior_ratio_error(cols)  # type: ignore[arg-type]
    assert err is not None
    np.testing.assert_allclose(err, max(abs(np.log(2.0) - np.log(2.2)), abs(np.log(1.1))))
    params = views.drawn_parameters(cols)  # type: ignore[arg-type]
    assert {"sensor noise scale", "pose outage [s]"} <= set(params)
    fig = views.navigation_figure(cols)  # type: ignore[arg-type]
    assert fig is not None
    labels = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    assert labels == ["consistent (4)", "optimistic (1)", "conservative (1)"]
    cols["observation_s"] = [nan] * n
    assert views.navigation_figure(cols) is None  # type: ignore[arg-type]
    # without the filter its prior and sensors are no drawn parameters (truth navigation)
    assert not {"sensor noise scale", "pose outage [s]", "filter prior: ratio error, worst [-]"
                } & set(views.drawn_parameters(cols))  # type: ignore[arg-type]
