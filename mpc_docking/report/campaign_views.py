"""The campaign views an engineer looks for first (issue 32): each run's capture errors as
a fraction of their tolerances (log axes, no symmetric-log seam), their CDFs and
percentiles, outcome and margin against each dispersed parameter, and the runs with a
degraded thruster axis apart.  Reads the campaign's rows only.

The capture ratio of a criterion is ``error / tolerance`` (1 is the tolerance); a run's
worst ratio is the largest over the criteria its mode requires.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from matplotlib.figure import Figure
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

__all__ = [
    "CRITERIA",
    "DISPERSED",
    "capture_ratios",
    "figure_capture_ratios",
    "figure_outcome_vs_parameters",
    "percentile_rows",
    "subset_rows",
]

CRITERIA = (("docking_position_error_m", "position_tol_m", "position"),
            ("docking_velocity_error_mps", "velocity_tol_mps", "velocity"),
            ("attitude_error_deg", "attitude_tol_deg", "port misalignment"),
            ("rate_error_degps", "rate_tol_degps", "rate mismatch"))
"""``(row column, tolerance key of summary capture_tolerances, label)``."""

DISPERSED = (("dpos_x_m", "start offset x [m]"), ("dpos_y_m", "start offset y [m]"),
             ("dpos_z_m", "start offset z [m]"), ("dvel_x_mps", "start velocity x [m/s]"),
             ("servicer_att_deg", "servicer attitude offset [deg]"),
             ("target_att_deg", "target attitude offset [deg]"),
             ("target_rate_norm_degps", "target rate |w_T| [deg/s]"),
             ("target_inertia_1_kgm2", "target inertia J1 [kg m²]"),
             ("mass_kg", "servicer mass [kg]"), ("thrust_scale_x", "thrust scale x"),
             ("misalignment_deg", "thruster misalignment [deg]"),
             ("nav_scale", "navigation noise scale"))
"""Dispersed parameters drawn against the outcome (those present and varying are drawn)."""

FLOOR = 1e-6
"""Smallest capture ratio drawn on the log axes (smaller ones are drawn at it)."""


def _col(cols: dict[str, list[Any]], name: str) -> FloatArray:
    return np.array([np.nan if v is None else v for v in cols.get(name, [])], dtype=float)


def capture_ratios(cols: dict[str, list[Any]], summary: dict[str, Any],
                   required: tuple[str, ...] | None = None) -> dict[str, FloatArray]:
    """Per criterion label, each run's ``error / tolerance``; ``"worst"``: the largest over
    the ``required`` labels (default all four)."""
    tol = summary["capture_tolerances"]
    out = {label: _col(cols, c) / float(tol[t]) for c, t, label in CRITERIA}
    keys = required or tuple(out)
    out["worst"] = np.nanmax(np.vstack([out[k] for k in keys]), axis=0)
    return out


def required_criteria(summary: dict[str, Any]) -> tuple[str, ...]:
    """The criteria the campaign's mode requires (attitude and rate in synchronized only)."""
    mode = summary.get("campaign", {}).get("mode", "synchronized")
    labels = tuple(label for *_, label in CRITERIA)
    return labels if mode == "synchronized" else labels[:2]


def figure_capture_ratios(cols: dict[str, list[Any]], summary: dict[str, Any]) -> Figure:
    """Left: position against velocity ratio, right: misalignment against rate ratio (log
    axes, the capture box at 1 x 1); below: the CDF of each ratio (log x)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    ratios = capture_ratios(cols, summary)
    ok = np.array([s == summary["success_status"] for s in cols["status"]])
    fig = Figure(figsize=(8.0, 7.4), layout="constrained")
    FigureCanvasAgg(fig)
    top = fig.subplots(2, 2)
    for a, (xl, yl) in zip(top[0], (("position", "velocity"),
                                    ("port misalignment", "rate mismatch")), strict=True):
        x, y = np.maximum(ratios[xl], FLOOR), np.maximum(ratios[yl], FLOOR)
        a.scatter(x[ok], y[ok], s=8, color="tab:green", label=summary["success_status"])
        a.scatter(x[~ok], y[~ok], s=12, color="tab:red", marker="x",
                  label=f"not {summary['success_status']}")
        a.axvline(1.0, color="k", ls="--", lw=0.8)
        a.axhline(1.0, color="k", ls="--", lw=0.8, label="tolerance")
        a.set_xscale("log")
        a.set_yscale("log")
        a.set_xlabel(f"{xl} error / tolerance")
        a.set_ylabel(f"{yl} error / tolerance")
        a.grid(True, alpha=0.3)
    top[0][0].legend(loc="upper left", fontsize=7)
    styles = ("-", "--", "-.", ":")
    a = top[1][0]
    for (_c, _t, label), st in zip(CRITERIA, styles, strict=True):
        v = np.sort(ratios[label][np.isfinite(ratios[label])])
        if v.size:
            a.step(np.maximum(v, FLOOR), np.arange(1, v.size + 1) / len(ok), st, color="k",
                   where="post", label=label)
    a.axvline(1.0, color="tab:red", lw=0.8, label="tolerance")
    a.set_xscale("log")
    a.set_xlabel("error / tolerance")
    a.set_ylabel("fraction of all runs")
    a.legend(fontsize=7, loc="upper left")
    a.grid(True, alpha=0.3)
    a = top[1][1]
    worst = ratios["worst"]
    degraded = _col(cols, "failed_axis") >= 0
    for mask, label, st in ((~degraded, "nominal thrusters", "-"),
                            (degraded, "a degraded thruster axis", "--")):
        v = np.sort(worst[mask & np.isfinite(worst)])
        if v.size:
            a.step(np.maximum(v, FLOOR), np.arange(1, v.size + 1) / max(int(mask.sum()), 1),
                   st, color="k", where="post", label=f"{label} ({int(mask.sum())})")
    a.axvline(1.0, color="tab:red", lw=0.8)
    a.set_xscale("log")
    a.set_xlabel("worst error / tolerance of a run (all four criteria)")
    a.set_ylabel("fraction of the subset")
    a.legend(fontsize=7, loc="upper left")
    a.grid(True, alpha=0.3)
    return fig


def figure_outcome_vs_parameters(cols: dict[str, list[Any]],
                                 summary: dict[str, Any]) -> Figure | None:
    """Each run's worst capture ratio (log) and its keep-out margin against every dispersed
    parameter that varies, coloured by outcome; None when none varies."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    present = [(n, label) for n, label in DISPERSED
               if n in cols and np.nanstd(_col(cols, n)) > 0]
    if not present:
        return None
    worst = np.maximum(capture_ratios(cols, summary, required_criteria(summary))["worst"],
                       FLOOR)
    ok = np.array([s == summary["success_status"] for s in cols["status"]])
    n = len(present)
    ncols = 3
    nrows = int(np.ceil(n / ncols))
    fig = Figure(figsize=(8.0, 2.1 * nrows + 0.4), layout="constrained")
    FigureCanvasAgg(fig)
    axes = np.atleast_2d(fig.subplots(nrows, ncols, squeeze=False))
    for a, (name, label) in zip(axes.flat, present, strict=False):
        x = _col(cols, name)
        a.scatter(x[ok], worst[ok], s=5, color="tab:green")
        a.scatter(x[~ok], worst[~ok], s=10, color="tab:red", marker="x")
        a.axhline(1.0, color="k", ls="--", lw=0.7)
        a.set_yscale("log")
        a.set_xlabel(label, fontsize=7)
        a.tick_params(labelsize=6)
        a.grid(True, alpha=0.3)
    for a in axes.flat[n:]:
        a.set_visible(False)
    for a in axes[:, 0]:
        a.set_ylabel("worst error / tol.", fontsize=7)
    return fig


def _percentiles(v: FloatArray) -> list[str]:
    v = v[np.isfinite(v)]
    if not v.size:
        return ["-"] * 4
    return [f"{q:.3g}" for q in (*np.percentile(v, [50, 90, 99]), np.max(v))]


def percentile_rows(cols: dict[str, list[Any]], summary: dict[str, Any]) -> list[list[str]]:
    """Rows ``[quantity, p50, p90, p99, max]``: each capture ratio, the keep-out margin (m),
    delta-v (m/s)."""
    ratios = capture_ratios(cols, summary, required_criteria(summary))
    rows = [[f"{label} error / tolerance", *_percentiles(ratios[label])]
            for *_, label in CRITERIA]
    rows.append(["worst required error / tolerance", *_percentiles(ratios["worst"])])
    margin = _col(cols, "min_separation_m") - _col(cols, "keepout_m")
    rows.append(["keep-out margin |rho| - (r_S + r_T) [m] (p50, p10, p1, min)",
                 *([f"{q:.3g}" for q in (*np.percentile(margin[np.isfinite(margin)],
                                                         [50, 10, 1]),
                                         np.nanmin(margin))]
                   if np.isfinite(margin).any() else ["-"] * 4)])
    rows.append(["delta-v [m/s]", *_percentiles(_col(cols, "delta_v_mps"))])
    return rows


def subset_rows(cols: dict[str, list[Any]], summary: dict[str, Any]) -> list[list[str]]:
    """Rows ``[subset, runs, succeeded, worst ratio p50 / p99 / max]``: all runs, nominal
    thrusters, a degraded axis (``failed_axis >= 0``), and each degraded axis alone."""
    worst = capture_ratios(cols, summary, required_criteria(summary))["worst"]
    ok = np.array([s == summary["success_status"] for s in cols["status"]])
    axis = _col(cols, "failed_axis")
    subsets = [("all runs", np.ones(ok.size, dtype=bool)), ("nominal thrusters", axis < 0),
               ("a degraded thruster axis", axis >= 0)]
    subsets += [(f"  axis {int(k) + 1} degraded", axis == k)
                for k in sorted(set(axis[axis >= 0].tolist()))]
    rows = []
    for label, mask in subsets:
        v = worst[mask & np.isfinite(worst)]
        stats = (" / ".join(f"{q:.3g}" for q in (np.median(v), np.percentile(v, 99),
                                                  np.max(v))) if v.size else "-")
        rows.append([label, str(int(mask.sum())),
                     f"{int(ok[mask].sum())} ({100.0 * ok[mask].mean():.3g} %)"
                     if mask.any() else "-", stats])
    return rows
