"""The campaign report's analysis views: capture margins (error over tolerance, per
criterion, as percentiles and CDFs), the dispersions flown, the outcome against each drawn
parameter, and the runs with a degraded thruster axis apart.

Every error is shown as a ratio to its tolerance on logarithmic axes (a ratio below
:data:`FLOOR` is drawn at it, and said so): no symmetric-log axis, whose linear band made a
false density seam at a tenth of each tolerance.
"""

from __future__ import annotations

import re
from dataclasses import fields
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from mpc_docking.scenario import Scenario

FloatArray = NDArray[np.float64]

CRITERIA = (("docking_position_error_m", "position_tol_m", "position"),
            ("docking_velocity_error_mps", "velocity_tol_mps", "velocity"),
            ("attitude_error_deg", "attitude_tol_deg", "port misalignment"),
            ("rate_error_degps", "rate_tol_degps", "rate mismatch"),
            ("roll_error_deg", "roll_tol_deg", "roll"))
"""(column, tolerance key, label) of each capture criterion."""
FLOOR = 1e-6
"""Smallest error/tolerance drawn on the logarithmic axes (a smaller ratio, e.g. an exact
zero, is drawn at the floor)."""
PERCENTILES = (50.0, 90.0, 99.0, 100.0)


def figure(rows: int = 1, cols: int = 2, height: float = 3.6) -> tuple[Figure, Any]:
    """A figure of ``rows`` x ``cols`` axes, 8 in wide (the report's pages)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(8.0, height * rows), layout="constrained")
    FigureCanvasAgg(fig)
    return fig, fig.subplots(rows, cols, squeeze=False)


def column(cols: dict[str, list[Any]], name: str) -> FloatArray:
    """A table column as floats (empty when the campaign has none)."""
    return np.asarray(cols.get(name, []), dtype=float)


def criteria(summary: dict[str, Any]) -> list[tuple[str, str, str]]:
    """The criteria the campaign's mode requires (attitude, rate and roll: synchronized;
    a campaign flown before a criterion existed has no tolerance for it: left out)."""
    sync = summary["campaign"]["mode"] == "synchronized"
    tol = summary["capture_tolerances"]
    return [c for c in CRITERIA
            if (sync or c[2] in ("position", "velocity")) and tol.get(c[1]) is not None]


def ratios(cols: dict[str, list[Any]], summary: dict[str, Any]) -> dict[str, FloatArray]:
    """Each required criterion's error over its tolerance, per run (NaN: no value)."""
    tol = summary["capture_tolerances"]
    return {label: np.abs(column(cols, name)) / float(tol[key])
            for name, key, label in criteria(summary)}


def margin_rows(cols: dict[str, list[Any]], summary: dict[str, Any]) -> list[list[str]]:
    """Per criterion over the successful runs: error/tolerance at the percentiles, and the
    run with the largest."""
    ok = np.array([s == summary["success_status"] for s in cols["status"]])
    idx = np.asarray(cols["index"], dtype=int)
    out = []
    for label, r in ratios(cols, summary).items():
        v = r[ok & np.isfinite(r)]
        if not v.size:
            out.append([label, *["-"] * len(PERCENTILES), "-"])
            continue
        worst = int(idx[ok & np.isfinite(r)][int(np.argmax(v))])
        out.append([label, *[f"{np.percentile(v, p):.3g}" for p in PERCENTILES], str(worst)])
    return out


def worst_margin(cols: dict[str, list[Any]], summary: dict[str, Any]) -> tuple[str, float]:
    """The criterion closest to its tolerance over the successful runs, and its ratio."""
    ok = np.array([s == summary["success_status"] for s in cols["status"]])
    best = ("-", float("nan"))
    for label, r in ratios(cols, summary).items():
        v = r[ok & np.isfinite(r)]
        if v.size and not float(np.max(v)) <= best[1]:
            best = (label, float(np.max(v)))
    return best


def cdf_figure(cols: dict[str, list[Any]], summary: dict[str, Any]) -> Figure:
    """ECDF of error/tolerance per criterion over every run with a value (1: the
    tolerance), the degraded-axis runs dashed."""
    fig, ax = figure(1, 1, 4.2)
    a = ax[0][0]
    failed = column(cols, "failed_axis") >= 0
    for (label, r), color in zip(ratios(cols, summary).items(),
                                 ("tab:blue", "tab:orange", "tab:green", "tab:purple",
                                  "tab:brown"), strict=False):
        for subset, style, name in ((~failed, "-", label),
                                    (failed, "--", f"{label} (degraded axis)")):
            v = np.sort(np.maximum(r[subset & np.isfinite(r)], FLOOR))
            if v.size:
                a.step(v, np.arange(1, v.size + 1) / v.size, where="post", color=color,
                       linestyle=style, label=f"{name} ({v.size})")
    a.axvline(1.0, color="tab:red", linestyle=":", label="tolerance")
    a.set_xscale("log")
    a.set_ylim(0.0, 1.02)
    a.set_xlabel("error / tolerance (truth, at contact or at the end)")
    a.set_ylabel("share of runs")
    a.legend(fontsize=6, loc="upper left")
    a.grid(True, alpha=0.3)
    return fig


def errors_figure(cols: dict[str, list[Any]], summary: dict[str, Any]) -> Figure:
    """Position against velocity, misalignment against rate mismatch and roll against
    misalignment (the criteria the campaign has), each as error/tolerance on log axes with
    the unit box; degraded-axis runs as triangles."""
    r = ratios(cols, summary)
    ok = np.array([s == summary["success_status"] for s in cols["status"]])
    failed = column(cols, "failed_axis") >= 0
    pairs = [p for p in (("position", "velocity"), ("port misalignment", "rate mismatch"),
                         ("roll", "port misalignment")) if p[0] in r and p[1] in r]
    fig, ax = figure(1, len(pairs), 4.2)
    for a, (xl, yl) in zip(ax[0], pairs, strict=True):
        x, y = np.maximum(r[xl], FLOOR), np.maximum(r[yl], FLOOR)
        for mask, color, marker, name in (
                (ok & ~failed, "tab:green", "o", summary["success_status"]),
                (ok & failed, "tab:olive", "^", f"{summary['success_status']}, degraded axis"),
                (~ok, "tab:red", "x", f"not {summary['success_status']}")):
            if np.any(mask):  # the few degraded and failed runs larger, on top
                edge = {"o": {"edgecolors": "none"}, "^": {"edgecolors": "k"}}.get(marker, {})
                a.scatter(x[mask], y[mask], s=6 if marker == "o" else 18, color=color,
                          marker=marker, label=name, alpha=0.6 if marker == "o" else 0.9,
                          linewidths=0.3 if marker == "^" else 0.8 if marker == "x" else 0.0,
                          **edge)
        a.plot([FLOOR, 1.0, 1.0], [1.0, 1.0, FLOOR], "k--", linewidth=1.0,
               label="capture tolerances")
        a.set_xscale("log")
        a.set_yscale("log")
        a.set_xlim(*zoom_limits(x))
        a.set_ylim(*zoom_limits(y))
        a.set_xlabel(f"{xl} error / tolerance")
        a.set_ylabel(f"{yl} error / tolerance")
        a.grid(True, alpha=0.3)
    ax[0][0].legend(loc="lower left", bbox_to_anchor=(0.0, 1.0), fontsize=6, ncols=2,
                    frameon=False, markerscale=1.5)
    return fig


def zoom_limits(values: FloatArray) -> tuple[float, float]:
    """Log-axis limits of an error/tolerance scatter: the runs' range and the tolerance
    (1), a fifth of a decade beyond each, so the points spread over the axes instead of
    packing into a corner of the [FLOOR, 1] box."""
    v = values[np.isfinite(values) & (values > 0)]
    lo = float(np.min(v)) if v.size else FLOOR
    hi = max(float(np.max(v)) if v.size else 1.0, 1.0)
    pad = 10.0 ** 0.2
    return lo / pad, hi * pad


def drawn_parameters(cols: dict[str, list[Any]]) -> dict[str, FloatArray]:
    """The dispersed parameters a run drew that vary across the campaign, one value per
    run: start offset and drift norms, attitude offsets, tumble rate, inertia and mass,
    navigation scale, thrust scale and misalignment, the design draws of the envelope."""
    out: dict[str, FloatArray] = {}
    vec = {"start offset |dpos| [m]": ("dpos_x_m", "dpos_y_m", "dpos_z_m"),
           "start drift |dvel| [m/s]": ("dvel_x_mps", "dvel_y_mps", "dvel_z_mps")}
    for label, names in vec.items():
        if all(n in cols for n in names):
            out[label] = np.linalg.norm(np.column_stack([column(cols, n) for n in names]),
                                        axis=1)
    single = {"servicer_att_deg": "servicer attitude offset [deg]",
              "target_att_deg": "target attitude offset [deg]",
              "target_rate_norm_degps": "target rate [deg/s]",
              "target_inertia_2_kgm2": "target inertia J22 [kg m^2]",
              "mass_kg": "servicer mass [kg]",
              "nav_scale": "navigation noise scale", "misalignment_deg":
              "thrust misalignment [deg]"}
    for name, label in single.items():
        if name in cols:
            out[label] = column(cols, name)
    if all(f"thrust_scale_{a}" in cols for a in "xyz"):
        s = np.column_stack([column(cols, f"thrust_scale_{a}") for a in "xyz"])
        out["thrust scale, worst axis"] = s[np.arange(len(s)), np.argmax(np.abs(s - 1), 1)]
    filtered = "observation_s" in cols and bool(np.any(np.isfinite(column(cols,
                                                                         "observation_s"))))
    prior = prior_ratio_error(cols) if filtered else None  # the prior is the filter's
    if prior is not None:
        out["filter prior: ratio error, worst [-]"] = prior
    for name, label in (("sensor_scale", "sensor noise scale"),
                        ("outage_duration_s", "pose outage [s]")):
        if filtered and name in cols:
            out[label] = column(cols, name)
    for name in cols:
        if name.startswith("design_"):
            out[design_label(name)] = column(cols, name)
    return {k: v for k, v in out.items()
            if v.size and np.nanmax(v) > np.nanmin(v)}


def design_label(name: str) -> str:
    """The axis label of a design draw's column (``design_target_inertia_2_kgm2`` ->
    ``target inertia J22 [kg m^2] (design)``): the quantity, its unit from the suffix."""
    from mpc_docking.report.parameters import unit_of

    base = name.removeprefix("design_")
    unit = unit_of(base)
    stem = base.rsplit("_", 1)[0] if unit else base
    stem = re.sub(r"inertia_([123])$", lambda m: f"inertia J{m.group(1) * 2}", stem)
    unit = unit.replace("²", "^2").replace("³", "^3")
    return stem.replace("_", " ") + (f" [{unit}]" if unit else "") + " (design)"


def parameters_figure(cols: dict[str, list[Any]], summary: dict[str, Any]) -> Figure | None:
    """Per drawn parameter: the run's largest error/tolerance against it (log), by
    outcome (the successful runs' margin, the failures' miss)."""
    r = np.vstack(list(ratios(cols, summary).values()))
    worst = np.maximum(np.nanmax(np.where(np.isfinite(r), r, np.nan), axis=0), FLOOR)
    return _against_parameters(cols, summary, worst, "worst error / tol", 1.0, log=True)


def keepout_figure(cols: dict[str, list[Any]], summary: dict[str, Any]) -> Figure | None:
    """Per drawn parameter: the run's keep-out margin ``min |rho| - (r_S + r_T)`` (m,
    linear: a collision is below zero, the keep-out rule's -1e-6 m) against it."""
    if "min_separation_m" not in cols or "keepout_m" not in cols:
        return None
    margin = column(cols, "min_separation_m") - column(cols, "keepout_m")
    return _against_parameters(cols, summary, margin, "keep-out margin [m]", 0.0, log=False)


def _against_parameters(cols: dict[str, list[Any]], summary: dict[str, Any],
                        values: FloatArray, ylabel: str, line: float, *,
                        log: bool) -> Figure | None:
    """``values`` (one per run) against each drawn parameter that varies, green for the
    successes and red crosses for the others, with a dotted reference ``line``."""
    params = drawn_parameters(cols)
    if not params:
        return None
    ok = np.array([s == summary["success_status"] for s in cols["status"]])
    n = len(params)
    ncols = 3
    nrows = (n + ncols - 1) // ncols
    fig, ax = figure(nrows, ncols, 2.3)
    for a, (label, v) in zip(ax.ravel(), params.items(), strict=False):
        a.scatter(v[ok], values[ok], s=4, color="tab:green")
        a.scatter(v[~ok], values[~ok], s=8, color="tab:red", marker="x")
        a.axhline(line, color="k", linestyle=":", linewidth=0.8)
        if log:
            a.set_yscale("log")
        a.set_xlabel(label, fontsize=7)
        a.tick_params(labelsize=6)
        a.grid(True, alpha=0.3)
    for a in ax.ravel()[n:]:
        a.set_visible(False)
    for row in ax:
        row[0].set_ylabel(ylabel, fontsize=7)
    return fig


def dispersion_rows(scenario: Scenario) -> list[list[str]]:
    """The scenario's ``[dispersions]`` that are on (field, value, meaning)."""
    from mpc_docking.scenario import Dispersions

    d = scenario.dispersions
    if d is None:
        return []
    default = Dispersions()
    out = []
    for f in fields(Dispersions):
        value = getattr(d, f.name)
        if value == getattr(default, f.name):
            continue
        text = (f"[{value[0]:g}, {value[1]:g}]" if isinstance(value, tuple)
                else f"{value:g}" if isinstance(value, float) else str(value))
        out.append([f.name, text, _first_sentence(f.name)])
    return out


def _first_sentence(name: str) -> str:
    """The field's documentation (its attribute docstring in scenario.py), first sentence."""
    from mpc_docking.report.parameters import field_docs
    from mpc_docking.scenario import Dispersions

    doc = field_docs(Dispersions).get(name, "")
    return doc.split(". ")[0].rstrip(".") if doc else ""


def degraded_rows(cols: dict[str, list[Any]], summary: dict[str, Any]) -> list[list[str]]:
    """The runs with a degraded thruster axis against the others: runs, successes, worst
    error/tolerance of the successful ones."""
    ok = np.array([s == summary["success_status"] for s in cols["status"]])
    failed = column(cols, "failed_axis") >= 0
    r = np.vstack(list(ratios(cols, summary).values()))
    worst = np.nanmax(np.where(np.isfinite(r), r, np.nan), axis=0) if r.size else r
    out = []
    for name, mask in (("a thruster axis degraded", failed), ("no fault", ~failed)):
        m = int(mask.sum())
        k = int((ok & mask).sum())
        w = worst[ok & mask]
        out.append([name, str(m), f"{k}" + (f" ({100.0 * k / m:.1f} %)" if m else ""),
                    f"{np.max(w):.3g}" if w.size else "-"])
    return out


def prior_ratio_error(cols: dict[str, list[Any]]) -> FloatArray | None:
    """Per run, the filter prior's worst log inertia-ratio error against the truth,
    ``max |ln(P_i / P_1) - ln(J_i / J_1)|`` over i = 2, 3 (None without prior columns)."""
    names = [f"prior_inertia_{i}_kgm2" for i in (1, 2, 3)]
    truth = [f"target_inertia_{i}_kgm2" for i in (1, 2, 3)]
    if not all(n in cols for n in names + truth):
        return None
    P = np.column_stack([column(cols, n) for n in names])
    J = np.column_stack([column(cols, n) for n in truth])
    err = np.abs(np.log(P[:, 1:] / P[:, :1]) - np.log(J[:, 1:] / J[:, :1]))
    out: FloatArray = np.max(err, axis=1)
    return out


VERDICT_STYLES = (("consistent", 1.0, 0.0, "tab:green", "o"),
                  ("optimistic", 0.0, 1.0, "tab:red", "x"),
                  ("conservative", 0.0, 0.0, "tab:blue", "+"))
"""(label, consistent, optimistic, colour, marker) of the time-average test's verdicts."""


def navigation_figure(cols: dict[str, list[Any]]) -> Figure | None:
    """The filter runs' consistency: each run's average NEES (translation, 6 dof;
    attitude, 8 dof; log) against the sensor noise scale and the prior's ratio error,
    marked by the time-average test's verdict, with the degrees of freedom (dotted); and
    the observation times.  None without filter runs."""
    if "observation_s" not in cols:
        return None
    obs = column(cols, "observation_s")
    filt = np.isfinite(obs)
    if not filt.any():
        return None
    xs = {"sensor noise scale": column(cols, "sensor_scale") if "sensor_scale" in cols
          else np.ones(len(obs))}
    prior = prior_ratio_error(cols)
    if prior is not None:
        xs["prior ratio error, worst [-]"] = prior
    fig, ax = figure(2, 3, 3.0)
    for r, (name, dof) in enumerate((("translation", 6), ("attitude", 8))):
        mean = column(cols, f"nees_{name}_mean")
        ok = column(cols, f"nees_{name}_consistent")
        opt = column(cols, f"nees_{name}_optimistic")
        for c, (label, x) in enumerate(xs.items()):
            a = ax[r, c]
            for vlabel, k, o, colour, marker in VERDICT_STYLES:
                m = filt & (ok == k) & (opt == o) & np.isfinite(mean)
                a.scatter(x[m], mean[m], s=6, color=colour, marker=marker,
                          label=f"{vlabel} ({int(m.sum())})")
            a.axhline(dof, color="k", linestyle=":", linewidth=0.8)
            a.set_yscale("log")
            a.set_xlabel(label, fontsize=7)
            a.set_ylabel(f"{name} NEES, run average", fontsize=7)
            a.tick_params(labelsize=6)
            a.grid(True, alpha=0.3)
            if c == 0:
                a.legend(fontsize=6, loc="upper left")
    for c in range(len(xs), 2):
        for r in range(2):
            ax[r, c].set_visible(False)
    a = ax[0, 2]
    a.hist(obs[filt], bins=30, color="0.5")
    a.set_xlabel("observation before the approach [s]", fontsize=7)
    a.set_ylabel("runs", fontsize=7)
    a.tick_params(labelsize=6)
    a.grid(True, alpha=0.3)
    ax[1, 2].set_visible(False)
    return fig
