"""Rendezvous reports (dof 3, Bevilacqua et al. 2008): the plan and the closed-loop run.

Both are rebuilt from a job's files and only draw (the quantities derived here are the
displayed ones: velocity-error norms, navigation errors):

* plan (``mpc-docking plan`` on a dof-3 scenario; ``summary.json`` with ``kind =
  "rendezvous_plan"``, ``trajectory.npz``, ``scenario.toml``): cover; 1 scenario
  parameters; 2 options and solver settings; 3 outcome and verification; 4 comparison with
  the paper's Table 2 and the fuel optimum; 5.1 trajectory in the x-y plane and z; 5.2
  accelerations per LVLH axis with the bound; 5.3 velocity; 5.4 J(tf) of a tf search;
* run (``mpc-docking run``; ``kind = "rendezvous_run"``, ``log.npz``): cover; 1 scenario
  parameters; 2 run options, controller and solver settings; 3 outcome (final errors
  against the capture tolerances, bound, near-optimality, timing); 4 comparison: closed
  loop, open loop (same cost and tf), the paper's Table 2 and the fuel optimum; 5.1
  trajectory; 5.2 applied accelerations; 5.3 velocity; 5.4 errors to the final state (and
  navigation errors); 5.5 timing.

:func:`rendezvous_plan_report` / :func:`rendezvous_run_report` render in-memory results
(the jobs call them before writing anything); :func:`write_rendezvous_plan_report` /
:func:`write_rendezvous_run_report` re-render a directory; :func:`rendezvous_kind` tells a
rendezvous directory from a docking one.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from numpy.typing import NDArray

from mpc_docking.opt.solvers import SolverSettings
from mpc_docking.report.builder import ReportBuilder
from mpc_docking.report.figures import STYLE_NOTE, legend_above
from mpc_docking.report.outcome import pct
from mpc_docking.report.parameters import (
    PARAMETER_COLUMNS,
    dataclass_rows,
    format_value,
    settings_rows,
)
from mpc_docking.report.plan_figures import COMPONENT_STYLES
from mpc_docking.report.scaffold import (
    Provenance,
    checks_page,
    display_path,
    provenance_or_default,
    report_date,
    report_scaffold,
    require_file,
    scenario_page,
)
from mpc_docking.report.style import STYLE
from mpc_docking.report.tables import Cell, Column, Group, KeyResult, RowLike, State, check_cell
from mpc_docking.scenario import Scenario, load_scenario
from mpc_docking.util.io import atomic_write_bytes

__all__ = [
    "PLAN_KEYS",
    "RUN_KEYS",
    "RUN_LOG_KEYS",
    "RendezvousRecord",
    "build_rendezvous_plan_report",
    "build_rendezvous_run_report",
    "figure_rendezvous_accelerations",
    "figure_rendezvous_errors",
    "figure_rendezvous_timing",
    "figure_rendezvous_trajectory",
    "figure_rendezvous_velocity",
    "load_rendezvous_record",
    "rendezvous_kind",
    "rendezvous_plan_report",
    "rendezvous_record",
    "rendezvous_run_report",
    "write_rendezvous_plan_report",
    "write_rendezvous_report",
    "write_rendezvous_run_report",
]

FloatArray = NDArray[np.float64]
Kind = Literal["rendezvous_plan", "rendezvous_run"]
_LVLH = ("x", "y", "z")
_AXIS_NAMES = ("x (radial)", "y (along-track)", "z (orbit normal)")
PLAN_KEYS = ("scenario", "cost", "solver", "N", "tf_s", "tf_source", "status", "feasible",
             "verified", "delta_v_mps", "max_violation_pct", "final_position_error_m",
             "final_velocity_error_mps", "resolve_time_s", "compute_pct_of_tf", "fuel_at_tf")
"""summary.json keys a rendezvous plan report needs."""
RUN_KEYS = ("scenario", "status", "cost", "solver", "tf_s", "control_period_s",
            "final_position_error_m", "final_velocity_error_mps", "position_tol_m",
            "velocity_tol_mps", "delta_v_mps", "step_time_median_ms", "step_time_p95_ms",
            "open_loop", "delta_v_ratio", "fuel_at_tf")
"""summary.json keys a rendezvous run report needs."""
PLAN_ARRAYS = ("t", "x", "u", "fuel_t", "fuel_x", "fuel_u")
RUN_LOG_KEYS = ("t", "dt", "rho", "rho_dot", "rho_est", "rho_dot_est", "accel_lvlh", "clipped",
                "status", "solve_time_s", "step_time_s", "position_error_m",
                "velocity_error_mps", "horizon_real_intervals")
"""Per-step log columns the run report draws (the run writes more)."""
RUN_ARRAYS = ("open_loop_t", "open_loop_x", "open_loop_u")
NEAR_OPTIMAL_RATIO = 1.05
"""Closed-loop delta-v at most 5 % above the open-loop optimum (issue 6)."""


@dataclass(frozen=True)
class RendezvousRecord:
    """A rendezvous plan or run, in memory or reloaded (nothing re-solved)."""

    kind: Kind
    summary: dict[str, Any]
    arrays: dict[str, NDArray[Any]]
    """trajectory.npz (plan) or log.npz (run: per-step columns and ``open_loop_*``)."""
    scenario: Scenario
    date: str
    result_dir: Path | None = None

    def col(self, key: str) -> FloatArray:
        return np.asarray(self.arrays[key], dtype=float)

    @property
    def steps(self) -> int:
        return int(self.arrays["t"].shape[0]) if self.kind == "rendezvous_run" else 0


def rendezvous_record(kind: Kind, summary: Mapping[str, Any], arrays: Mapping[str, Any],
                      scenario: Scenario, *, result_dir: Path | None = None,
                      summary_path: Path | None = None) -> RendezvousRecord:
    """Check and bundle a rendezvous job's summary, arrays and scenario.

    Raises
    ------
    ValueError
        If a needed summary key or array is missing, or the run log's columns differ in
        length.
    """
    where = f"{summary_path}: " if summary_path is not None else ""
    keys, names = (PLAN_KEYS, PLAN_ARRAYS) if kind == "rendezvous_plan" else (
        RUN_KEYS, RUN_LOG_KEYS + RUN_ARRAYS)
    missing = [k for k in keys if k not in summary]
    if missing:
        raise ValueError(f"{where}not a {kind.replace('_', ' ')} summary (missing "
                         f"{', '.join(missing)})")
    absent = [k for k in names if k not in arrays]
    if absent:
        raise ValueError(f"{where}the arrays lack {', '.join(absent)}")
    data = {k: np.asarray(v) for k, v in arrays.items()}
    if kind == "rendezvous_run":
        lengths = {k: data[k].shape[0] if data[k].ndim else -1 for k in RUN_LOG_KEYS}
        if len(set(lengths.values())) > 1:
            raise ValueError(f"run log columns differ in length: {lengths}")
    return RendezvousRecord(kind, dict(summary), data, scenario,
                            report_date(summary, summary_path), result_dir)


def rendezvous_kind(result_dir: Path) -> Kind | None:
    """``rendezvous_plan`` / ``rendezvous_run`` from ``result_dir/summary.json``'s ``kind``;
    None for any other directory (a docking plan or run, or no readable summary)."""
    path = Path(result_dir) / "summary.json"
    try:
        kind = json.loads(path.read_text(encoding="utf-8")).get("kind")
    except (OSError, ValueError, AttributeError):
        return None
    if kind == "rendezvous_plan":
        return "rendezvous_plan"
    if kind == "rendezvous_run":
        return "rendezvous_run"
    return None


def load_rendezvous_record(result_dir: Path) -> RendezvousRecord:
    """Reload a rendezvous plan or run directory.

    Raises
    ------
    FileNotFoundError
        A file is missing (the scenario falls back to the original scenario file).
    ValueError
        Not a rendezvous directory, or see :func:`rendezvous_record`.
    """
    result_dir = Path(result_dir)
    summary_path = require_file(result_dir / "summary.json", "plan` or `mpc-docking run")
    kind = rendezvous_kind(result_dir)
    if kind is None:
        raise ValueError(f"{summary_path}: not a rendezvous summary (no kind "
                         "'rendezvous_plan' or 'rendezvous_run')")
    summary: dict[str, Any] = json.loads(summary_path.read_text(encoding="utf-8"))
    job = "plan" if kind == "rendezvous_plan" else "run"
    if job == "run" and (result_dir / "log.parquet").is_file():  # newer runs
        from mpc_docking.util.io import read_log_parquet

        arrays = dict(read_log_parquet(result_dir / "log.parquet"))
        npz_path = require_file(result_dir / "open_loop.npz", job)
    else:  # plans, and runs written before the Parquet log (log.npz holds both)
        arrays = {}
        npz_path = require_file(result_dir / ("trajectory.npz" if job == "plan" else "log.npz"),
                                job)
    with np.load(npz_path, allow_pickle=False) as npz:
        arrays |= {k: np.asarray(npz[k]) for k in npz.files}
    scenario_path = result_dir / "scenario.toml"
    if not scenario_path.is_file() and summary.get("scenario_file"):
        scenario_path = Path(str(summary["scenario_file"]))
    scenario = load_scenario(require_file(scenario_path, job))
    return rendezvous_record(kind, summary, arrays, scenario, result_dir=result_dir,
                             summary_path=summary_path)


# --------------------------------------------------------------------------------------
# figures (matplotlib only; they compute nothing but what they draw)


def _bound(ax: Axes, y: float, label: str | None = None) -> None:
    ax.axhline(y, color="tab:red", ls="-", lw=0.8, label=label)


def _tol(ax: Axes, y: float, label: str | None = None) -> None:
    ax.axhline(y, color="0.45", ls=":", lw=1.0, label=label)


def _finish(axes: Sequence[Axes], xlabel: str = "time t [s]") -> None:
    for ax in axes:
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel(xlabel)


def figure_rendezvous_trajectory(
    x: FloatArray, t: FloatArray, *, label: str, others: Sequence[tuple[FloatArray,
                                                                        FloatArray, str]] = (),
    final_position_m: Sequence[float] = (0.0, 0.0, 0.0),
) -> Figure:
    """Trajectory in the LVLH x-y plane (equal axes) and z(t), m.

    ``x`` : states (K, 6) at times ``t`` (K,); ``others``: ``(x, t, label)`` drawn dashed
    (at most two) for comparison.
    """
    planar = zero_axis(x, 2) and all(zero_axis(xo, 2) for xo, _, _ in others)
    fig = Figure(figsize=(7.0, 6.4 if planar else 8.6), layout="constrained")
    if planar:  # z identically zero: no z panel (the caller's caption says so)
        ax1 = fig.subplots()
        ax2 = None
    else:
        ax1, ax2 = fig.subplots(2, 1, height_ratios=(2.2, 1.0))
    styles = ("--", ":")
    ax1.plot(x[:, 0], x[:, 1], "-", color="k", lw=1.4, label=label)
    if ax2 is not None:
        ax2.plot(t, x[:, 2], "-", color="k", lw=1.4, label=label)
    for (xo, to, lo), st in zip(others, styles, strict=False):
        ax1.plot(xo[:, 0], xo[:, 1], st, color="tab:blue", lw=1.1, label=lo)
        if ax2 is not None:
            ax2.plot(to, xo[:, 2], st, color="tab:blue", lw=1.1, label=lo)
    ax1.plot([x[0, 0]], [x[0, 1]], "o", color="k", ms=6, label="start")
    ax1.plot([final_position_m[0]], [final_position_m[1]], "*", color="tab:red", ms=11,
             label="required final position")
    ax1.set_aspect("equal", adjustable="datalim")
    ax1.set_xlabel("x (radial) [m]")
    ax1.set_ylabel("y (along-track) [m]")
    ax1.grid(alpha=0.3)
    legend_above(ax1, ncols=2)
    if ax2 is not None:
        ax2.set_ylabel("z (orbit normal) [m]")
        legend_above(ax2, ncols=3)
        _finish([ax2])
    return fig


def figure_rendezvous_accelerations(
    edges: FloatArray, u: FloatArray, *, bound_mps2: float, what: str = "planned",
    clipped: NDArray[np.bool_] | None = None,
) -> Figure:
    """ZOH accelerations per LVLH axis (m/s^2) held over the intervals between ``edges``,
    one panel per axis, with the bound ``+-u_max``."""
    live = [i for i in range(3) if not zero_axis(u, i)] or [0]
    fig = Figure(figsize=(7.0, 1.4 + 2.3 * len(live)), layout="constrained")
    sub = fig.subplots(len(live), 1, sharex=True)
    axes = list(sub) if len(live) > 1 else [sub]
    for i, ax in zip(live, axes, strict=True):
        peak = float(np.max(np.abs(u[:, i]))) if u.size else 0.0
        ax.stairs(u[:, i], edges, baseline=None, color="k", lw=1.0,
                  label=f"{what} u_{_LVLH[i]} (peak |u| {peak:.3g} m/s²)")
        inside = peak < 0.5 * bound_mps2
        _bound(ax, bound_mps2, f"bound ±{bound_mps2:g} m/s²" + (" (off scale)" if inside
                                                                 else ""))
        _bound(ax, -bound_mps2)
        if clipped is not None and clipped.any():
            ax.plot(edges[:-1][clipped], np.zeros(int(clipped.sum())), "|", color="tab:red",
                    ms=8, label="clipped by the plant")
        lim = 1.3 * max(peak, 1e-3 * bound_mps2) if inside else 1.15 * bound_mps2
        ax.set_ylim(-lim, lim)
        ax.set_ylabel(f"u_{_LVLH[i]}, {_AXIS_NAMES[i]} [m/s²]")
        legend_above(ax, ncols=2)
    _finish(axes)
    return fig


def zero_axis(values: FloatArray, i: int) -> bool:
    """Whether column ``i`` of ``values`` is identically zero (its panel is then dropped)."""
    return bool(values.size) and not bool(np.any(values[:, i]))


def zero_axes_text(values: FloatArray, what: str) -> str:
    """Caption sentence naming the identically-zero axes of ``values``."""
    zero = [_LVLH[i] for i in range(3) if zero_axis(values, i)]
    return (f" The {', '.join(zero)} {what} {'is' if len(zero) == 1 else 'are'} identically "
            "zero (in-plane manoeuvre), so not drawn." if zero else "")


def peak_wording(u: FloatArray, bound: float) -> str:
    """How the fuel optimum's accelerations look, from the data: bang-off-bang only when
    the peaks reach the bound."""
    if not u.size:
        return ""
    peak = float(np.max(np.abs(u)))
    if peak >= 0.99 * bound:
        return "The controls reach the bound (bang-off-bang arcs)."
    return (f"The peaks stay at {100.0 * peak / bound:.3g} % of the bound: short pulses "
            "below it, not bang-off-bang.")


def figure_rendezvous_velocity(
    t: FloatArray, v: FloatArray, *, final_velocity_mps: Sequence[float], label: str,
    other: tuple[FloatArray, FloatArray, str] | None = None,
) -> Figure:
    """Velocity components in LVLH (m/s) with the required final velocity marked at tf."""
    fig = Figure(figsize=(7.0, 6.2), layout="constrained")
    ax1, ax2 = fig.subplots(2, 1, sharex=True)
    for i in range(3):
        ax1.plot(t, v[:, i], COMPONENT_STYLES[i], color="k", lw=1.1, label=f"{_LVLH[i]} ({label})")
    if other is not None:
        to, vo, lo = other
        for i in range(3):
            ax1.plot(to, vo[:, i], COMPONENT_STYLES[i], color="tab:blue", lw=0.8, alpha=0.8,
                     label=f"{_LVLH[i]} ({lo})")
    ax1.plot([t[-1]] * 3, list(final_velocity_mps), "*", color="tab:red", ms=9,
             label="required v_f")
    ax1.set_ylabel("velocity, LVLH [m/s]")
    speed = np.linalg.norm(v, axis=1)
    ax2.plot(t, speed, "-", color="k", lw=1.2, label=f"|v| ({label})")
    if other is not None:
        ax2.plot(other[0], np.linalg.norm(other[1], axis=1), "--", color="tab:blue", lw=1.0,
                 label=f"|v| ({other[2]})")
    ax2.set_ylabel("speed |v| [m/s]")
    legend_above(ax1, ncols=3)
    legend_above(ax2, ncols=2)
    _finish([ax1, ax2])
    return fig


def figure_rendezvous_errors(
    t_end: FloatArray, position_error_m: FloatArray, velocity_error_mps: FloatArray, *,
    position_tol_m: float, velocity_tol_mps: float,
    navigation: tuple[FloatArray, FloatArray] | None = None,
) -> Figure:
    """Distance to the final position (m) and velocity error to v_f (m/s), log axes, with the
    capture tolerances; optionally the navigation errors (position m, velocity m/s)."""
    rows = 3 if navigation is not None else 2
    fig = Figure(figsize=(7.0, 2.8 * rows + 0.6), layout="constrained")
    axes = list(fig.subplots(rows, 1, sharex=True))
    for ax, err, tol, unit, what in (
            (axes[0], position_error_m, position_tol_m, "m", "|r - r_f|"),
            (axes[1], velocity_error_mps, velocity_tol_mps, "m/s", "|v - v_f|")):
        final = f" (final {err[-1]:.3g} {unit})" if err.size else ""
        ax.plot(t_end, err, "-", color="k", lw=1.2, label=what + final)
        _tol(ax, tol, f"capture tolerance {tol:g} {unit}")
        ax.set_yscale("log", nonpositive="mask")
        ax.set_ylabel(f"{what} [{unit}]")
        legend_above(ax, ncols=2)
    if navigation is not None:
        ax = axes[2]
        ep, ev = navigation
        ax.plot(t_end, ep, "-", color="k", lw=0.8, label="|position error| [m]")
        ax.plot(t_end, ev, "-", color="tab:blue", lw=0.8, label="|velocity error| [m/s]")
        ax.set_yscale("log", nonpositive="mask")
        ax.set_ylabel("navigation error")
        legend_above(ax, ncols=2)
    _finish(axes)
    return fig


def figure_rendezvous_timing(
    t: FloatArray, solve_time_s: FloatArray, step_time_s: FloatArray,
    real_intervals: FloatArray, fallback: NDArray[np.bool_], *, control_period_s: float,
    time_budget_s: float, horizon_intervals: int,
) -> Figure:
    """Per-step wall times (ms, log) against Ts and the budget; horizon intervals left."""
    fig = Figure(figsize=(7.0, 6.6), layout="constrained")
    ax1, ax2 = fig.subplots(2, 1, sharex=True)
    ax1.plot(t, 1e3 * step_time_s, "-", color="0.55", lw=0.9, label="step (controller call)")
    ax1.plot(t, 1e3 * solve_time_s, "-", color="k", lw=0.9, label="convex solve")
    _bound(ax1, 1e3 * control_period_s, f"Ts = {control_period_s:g} s")
    _tol(ax1, 1e3 * time_budget_s, f"budget {time_budget_s:g} s")
    n_fb = int(fallback.sum())
    ax1.plot(t[fallback], 1e3 * step_time_s[fallback], "x", color="tab:red", ms=7,
             label=f"fallback ({n_fb})" if n_fb else "fallback (none)")
    ax1.set_yscale("log", nonpositive="mask")
    ax1.set_ylabel("wall time per step [ms]")
    legend_above(ax1, ncols=3)
    ax2.plot(t, real_intervals, "-", color="k", lw=1.2, label="intervals of positive length")
    ax2.axhline(horizon_intervals, color="0.45", ls=":", lw=1.0,
                label=f"N_h = {horizon_intervals}")
    ax2.set_ylim(0.0, 1.12 * horizon_intervals)
    ax2.set_ylabel("horizon intervals")
    legend_above(ax2, ncols=2)
    _finish([ax1, ax2])
    return fig


def figure_tf_search(tf_s: FloatArray, objective: FloatArray, feasible: NDArray[np.bool_],
                     best_tf_s: float) -> Figure:
    """J(tf) of the time_fuel search: feasible samples (dots), infeasible (crosses)."""
    fig = Figure(figsize=(7.0, 4.6), layout="constrained")
    ax = fig.subplots()
    ax.plot(tf_s[feasible], objective[feasible], ".-", color="k", ms=5, lw=0.9,
            label="J(tf), feasible")
    if (~feasible).any():
        ax.plot(tf_s[~feasible], objective[~feasible], "x", color="tab:red", ms=6,
                label="infeasible (J + exact penalty)")
    ax.axvline(best_tf_s, color="tab:blue", ls="--", lw=0.8, label=f"tf* = {best_tf_s:.1f} s")
    ax.set_xlabel("final time tf [s]")
    ax.set_ylabel("J = (1 - w) tf + w sum ||u||² dt")
    legend_above(ax, ncols=3)
    ax.grid(alpha=0.3)
    return fig


# --------------------------------------------------------------------------------------
# tables

_INFO = Cell("info", STYLE.muted)
_DASH = "—"


def _g(value: Any, fmt: str = "{:g}", unit: str = "") -> str:
    if value is None:
        return _DASH
    try:
        v = float(value)
    except (TypeError, ValueError):
        return str(value)
    if not np.isfinite(v):
        return _DASH
    return fmt.format(v) + (f" {unit}" if unit else "")


def _paper(s: Mapping[str, Any]) -> dict[str, Any]:
    p = s.get("paper")
    return dict(p) if isinstance(p, Mapping) else {}


def _fuel(s: Mapping[str, Any], key: str) -> dict[str, Any]:
    f = s.get(key)
    return dict(f) if isinstance(f, Mapping) else {}


_COMPARISON_NOTE = (
    "Paper: Bevilacqua, Romano & Yakimenko (2008), Acta Astronautica, Table 2 and Sec. 7"
    "; Table 2 prints the rows of simulations 1 and 2 swapped "
    "with respect to the text, the case labels here follow the text (w = 0.9: 3025 s; "
    "w = 0.1: 1982 s). Its CPU times are MATLAB on an AMD Athlon 2.6 GHz; ours are wall "
    "times of the machine that ran the job, Python with cvxpy parameter handling included.")


def fuel_note(s: Mapping[str, Any]) -> str:
    """The delta-v definitions side by side, and the fuel optimum reconciled with the
    optimal method's 0.22 m/s: the same Eq. (38), a different problem."""
    fuel = _fuel(s, "fuel_at_paper_tf").get("delta_v_mps") or _fuel(s, "fuel_at_tf").get(
        "delta_v_mps")
    opt = _paper(s).get("optimal_delta_v_mps")
    below = (f" Ours is {100.0 * (1.0 - float(fuel) / float(opt)):.0f} % below its "
             f"{float(opt):g} m/s" if fuel is not None and opt else "")
    return (
        "Delta-v on both sides is Eq. (38), sum_k ||u_k||_2 dt_k (m/s); the paper's Table 2 "
        "values are of its restricted (on-off master) trajectory family. The optimal "
        "method's 0.22 m/s (Guelman & Aleshin 2001, Sec. 7: case-3 boundary conditions, "
        "bound and tf) adds a fixed terminal-approach direction that ours does not have."
        + below + ": the minimum of a less constrained problem. Our fuel optimum minimizes "
        "Eq. (38) under the same per-axis bound and boundary conditions on the same ZOH grid "
        "(SOCP, Clarabel): no ZOH control on that grid uses less; a finer grid can.")


def _comparison_rows(s: Mapping[str, Any], ours: Sequence[tuple[str, Mapping[str, Any]]]
                     ) -> tuple[list[Column], list[RowLike]]:
    """Columns ``quantity | paper | ours... | fuel optimum (paper tf) | fuel optimum (tf)``."""
    p, fp, ft = _paper(s), _fuel(s, "fuel_at_paper_tf"), _fuel(s, "fuel_at_tf")
    cols = [Column("quantity", 0.27), Column("paper (Table 2)", 0.15, "right")]
    cols += [Column(name, 0.16, "right") for name, _ in ours]
    cols += [Column("fuel optimum at the paper's tf", 0.15, "right"),
             Column("fuel optimum at our tf", 0.15, "right")]
    opt = p.get("optimal_delta_v_mps")

    def row(name: str, paper: str, key: str, fmt: str, unit: str,
            fuel_key: str | None = None) -> list[str]:
        cells = [name, paper] + [_g(o.get(key), fmt, unit) for _, o in ours]
        fk = fuel_key or key
        return [*cells, _g(fp.get(fk), fmt, unit) if fp else _DASH, _g(ft.get(fk), fmt, unit)]

    rows: list[RowLike] = [
        row("final time tf", _g(p.get("tf_s"), unit="s"), "tf_s", "{:.6g}", "s"),
        row("delta-v, Eq. (38) sum ||u|| dt", _g(p.get("delta_v_mps"), unit="m/s"),
            "delta_v_mps", "{:.4f}", "m/s"),
        row("max control-bound violation (commanded)", _g(p.get("max_violation_pct"), unit="%"),
            "max_violation_pct", "{:.2g}", "%"),
        [ "weight w of Eq. (35)", _g(p.get("weight_w")),
          *[_g(o.get("weight_w")) for _, o in ours], _DASH, _DASH],
        ["computing time, % of tf", _g(p.get("cpu_pct_of_tf"), unit="%"),
         *[_g(o.get("compute_pct_of_tf"), "{:.3g}", "%") for _, o in ours], _DASH, _DASH],
        ["optimal method's delta-v (Guelman & Aleshin)", _g(opt, unit="m/s"),
         *[_DASH for _ in ours], _DASH, _DASH],
        row("final position error |r(tf) - r_f|", _DASH, "final_position_error_m", "{:.2e}",
            "m"),
        row("final velocity error |v(tf) - v_f|", _DASH, "final_velocity_error_mps", "{:.2e}",
            "m/s"),
        row("ZOH intervals N", _DASH, "n_intervals", "{:.0f}", ""),
    ]
    return cols, rows


def _options(rec: RendezvousRecord) -> dict[str, str]:
    """Command-line options: summary.json's ``cli_overrides``, else inferred from the files
    (a cost other than the scenario's was given with ``--cost``, ``tf_source`` "option" is
    ``--tf``)."""
    s, sc = rec.summary, rec.scenario
    saved = s.get("cli_overrides")
    if isinstance(saved, Mapping):
        return {str(k): format_value(v) for k, v in saved.items()}
    out = {}
    if str(s.get("cost")) != sc.maneuver.cost:
        out["cost"] = f"{s['cost']} (inferred: the scenario's cost is {sc.maneuver.cost})"
    if s.get("tf_source") == "option":
        out["tf"] = f"{float(s['tf_s']):g} s"
    return out


def _options_text(rec: RendezvousRecord) -> str:
    opts = _options(rec)
    text = ", ".join(f"--{k} {v}" for k, v in opts.items()) or "no options"
    return text if isinstance(rec.summary.get("cli_overrides"), Mapping) else \
        text + " (not recorded by this job's version; inferred)"


def _grid_note(rec: RendezvousRecord) -> str:
    """Why a run's N differs from the scenario's n_intervals (from the numbers)."""
    s, sc = rec.summary, rec.scenario
    if rec.kind != "rendezvous_run" or s.get("steps") is None:
        return ""
    steps, Ts = int(s["steps"]), float(s["control_period_s"])
    return (f"The run's control grid is its {steps} control steps of Ts = {Ts:g} s over tf = "
            f"{float(s['tf_s']):g} s (ceil(tf / Ts) = {int(np.ceil(float(s['tf_s']) / Ts - 1e-9))}"
            f"), not the scenario's n_intervals = {sc.maneuver.n_intervals} (the open-loop "
            "planner's grid); the cost is the run's (" + str(s["cost"]) + ")"
            + (f", not the scenario's {sc.maneuver.cost} (--cost)" if str(s["cost"])
               != sc.maneuver.cost else "") + ".")


def _cover(b: ReportBuilder, rec: RendezvousRecord, title: str, subtitle: str,
           key: tuple[str, str, list[KeyResult]], facts: list[tuple[str, str]],
           provenance: Provenance | None) -> None:
    s, sc = rec.summary, rec.scenario
    p = provenance_or_default(provenance)
    head = [("Scenario", f"{s['scenario']}: {sc.description or _DASH} "
                         f"({display_path(s.get('scenario_file') or sc.source or _DASH)})"),
            ("Command line", _options_text(rec))]
    tail = [("Computed", f"{rec.date} by mpc_docking {s.get('package_version', '?')} (git "
                         f"{s.get('git_commit', '?')})"),
            ("Report rendered by", f"mpc_docking {p.package_version} (git {p.git_commit}), "
                                   f"Python {p.python}")]
    status, reason, rows = key
    b.key_results_page(title, rows, status=status, reason=reason, subtitle=subtitle,
                       facts=head + facts + tail)


def _ok(flag: bool) -> State:
    return "ok" if flag else "fail"


def _plan_key(rec: RendezvousRecord) -> tuple[str, str, list[KeyResult]]:
    s, sc = rec.summary, rec.scenario
    umax = sc.servicer.max_thrust_N / sc.servicer.mass_kg
    tol_p, tol_v = sc.capture.position_tol_m, sc.capture.velocity_tol_mps
    ep, ev = float(s["final_position_error_m"]), float(s["final_velocity_error_mps"])
    fuel = _fuel(s, "fuel_at_tf").get("delta_v_mps")
    dv = float(s["delta_v_mps"])
    rows = [
        KeyResult("Final position error |r(tf) - r_f| (re-simulated)", f"{ep:.3g} m",
                  f"≤ {tol_p:g} m (capture)", _ok(ep <= tol_p)),
        KeyResult("Final velocity error |v(tf) - v_f|", f"{ev:.3g} m/s",
                  f"≤ {tol_v:g} m/s (capture)", _ok(ev <= tol_v)),
        KeyResult("Largest |u_i|", _g(s.get("max_accel_mps2"), "{:.4g}", "m/s²"),
                  f"≤ u_max = {umax:g} m/s²",
                  _ok(float(s.get("max_accel_mps2", 0.0)) <= umax * (1 + 1e-6)),
                  f"{pct(float(s.get('max_accel_mps2', 0.0)), umax)} of the bound"),
        KeyResult("Delta-v, sum ||u_k||_2 dt", f"{dv:.5g} m/s",
                  f"fuel optimum at this tf {_g(fuel, '{:.5g}', 'm/s')}"
                  + (f" (ratio {dv / float(fuel):.4g})" if fuel else "")),
        KeyResult("Cost of the plan's own objective", _g(s.get("cost_value"), "{:.6g}"),
                  _cost_text(s, float(s.get("weight_w", 0.0)))),
        KeyResult("Final time tf", _tf_text(s)),
        KeyResult("Compute: re-solve / whole plan",
                  f"{float(s['resolve_time_s']):.3g} s / {_g(s.get('solve_time_s'), '{:.3g}')}"
                  " s", f"re-solve {float(s['compute_pct_of_tf']):.3g} % of tf; paper "
                  + _g(_paper(s).get("cpu_pct_of_tf"), unit="% (MATLAB, 2008)")),
    ]
    status = (str(s["status"]) if s.get("feasible", True)
              else f"infeasible (solver: {s['status']})")
    status += ", verified" if s.get("verified") else ", NOT verified"
    return status, "", rows


def _run_key(rec: RendezvousRecord) -> tuple[str, str, list[KeyResult]]:
    s, sc = rec.summary, rec.scenario
    umax = sc.servicer.max_thrust_N / sc.servicer.mass_kg
    ol = dict(s["open_loop"])
    ep, ev = float(s["final_position_error_m"]), float(s["final_velocity_error_mps"])
    tp, tv = float(s["position_tol_m"]), float(s["velocity_tol_mps"])
    ratio = float(s["delta_v_ratio"])
    ol_feasible = bool(ol.get("feasible", True))  # runs saved before the flag: feasible
    no_reference = (f"the open-loop plan misses the final state by "
                    f"{_g(ol.get('final_position_error_m'), '{:.3g}', 'm')} at tf: no feasible "
                    "plan to compare with")
    Ts_ms = 1e3 * float(s["control_period_s"])
    fb = int(s.get("fallbacks", 0) or 0)
    rows = [
        KeyResult(f"Final position error at t = {float(s.get('t_end_s', s['tf_s'])):g} s "
                  "(truth)", f"{ep:.3g} m", f"≤ {tp:g} m", _ok(ep <= tp)),
        KeyResult("Final velocity error (truth)", f"{ev:.3g} m/s", f"≤ {tv:g} m/s",
                  _ok(ev <= tv)),
        KeyResult("Largest applied |u_i|", _g(s.get("max_accel_mps2"), "{:.4g}", "m/s²"),
                  f"≤ u_max = {umax:g} m/s²",
                  _ok(float(s.get("max_accel_mps2", 0.0)) <= umax * (1 + 1e-9))),
        KeyResult("Delta-v, closed loop", f"{float(s['delta_v_mps']):.5g} m/s",
                  f"open loop {float(ol['delta_v_mps']):.5g} m/s; ratio {ratio:.4f} "
                  f"(≤ {NEAR_OPTIMAL_RATIO:g})", "ok" if ratio <= NEAR_OPTIMAL_RATIO else "warn")
        if ol_feasible else
        KeyResult("Delta-v, closed loop", f"{float(s['delta_v_mps']):.5g} m/s",
                  "no open-loop reference", "info", no_reference),
        KeyResult("Cost J, closed loop", _g(s.get("cost_value"), "{:.6g}"),
                  f"open loop {_g(ol.get('cost_value'), '{:.6g}')}; J/J_plan = "
                  f"{_g(s.get('cost_ratio'), '{:.4f}')}" if ol_feasible
                  else "no open-loop reference", "info",
                  _cost_text(s, sc.maneuver.weight_w)),
        KeyResult("Final time tf", _tf_text(s), f"{s.get('steps', '?')} steps of Ts = "
                  f"{float(s['control_period_s']):g} s"),
        KeyResult("Compute per step, median / p95",
                  f"{float(s['step_time_median_ms']):.3g} / {float(s['step_time_p95_ms']):.3g}"
                  " ms", f"Ts = {Ts_ms:g} ms", "ok" if float(s["step_time_p95_ms"]) <= Ts_ms
                  else "warn", f"p95 = {pct(float(s['step_time_p95_ms']), Ts_ms)} of Ts"),
        KeyResult("Compute in total (sum of steps)", _g(s.get("compute_pct_of_tf"), "{:.3g}",
                                                          "% of tf"),
                  "paper " + _g(_paper(s).get("cpu_pct_of_tf"), unit="% (MATLAB, 2008)"),
                  "info", f"run wall time {_g(s.get('wall_time_s'), '{:.3g}', 's')}"),
        KeyResult("Fallbacks", str(fb), f"of {s.get('steps', '?')} steps",
                  "ok" if fb == 0 else "warn"),
    ]
    return str(s["status"]), str(s.get("reason") or ""), rows


def _problem_fact(rec: RendezvousRecord) -> tuple[str, str]:
    sc = rec.scenario
    umax = sc.servicer.max_thrust_N / sc.servicer.mass_kg
    return ("Problem", f"3-DOF HCW rendezvous, chaser attitude held in LVLH, |u_i| <= {umax:g} "
                       f"m/s² per LVLH axis, from r0 = {format_value(sc.servicer.position_lvlh_m)}"
                       f" m, v0 = {format_value(sc.servicer.velocity_lvlh_mps)} m/s to r_f = "
                       f"{format_value(sc.maneuver.final_position_lvlh_m)} m, v_f = "
                       f"{format_value(sc.maneuver.final_velocity_lvlh_mps)} m/s")


def _cost_text(s: Mapping[str, Any], w: float) -> str:
    cost = str(s["cost"])
    text = {"fuel": "fuel, sum ||u_k||_2 dt (SOCP)", "fuel_l1": "fuel_l1, sum ||u_k||_1 dt (LP)",
            "energy": "energy, sum ||u_k||² dt (QP)",
            "time_fuel": f"time_fuel, (1 - w) tf + w sum ||u_k||² dt, w = {w:g} (QP)"}
    return text.get(cost, cost)


def _tf_text(s: Mapping[str, Any]) -> str:
    source = {"option": "--tf", "scenario": "the scenario's tf_s",
              "search": "searched over [tf_min_s, tf_max_s]",
              "paper": "the paper's tf of the case (Table 2)", "tf_max": "the scenario's tf_max_s"}
    return f"{float(s['tf_s']):.6g} s ({source.get(str(s.get('tf_source')), '?')})"


def _settings_page(b: ReportBuilder, rec: RendezvousRecord, options: list[RowLike]) -> None:
    s = rec.summary
    opts = _options(rec)
    rows: list[RowLike] = [Group("command-line options" + (
        "" if isinstance(s.get("cli_overrides"), Mapping) else " (inferred)"))]
    rows += [[f"--{k}", v, _DASH, "Overrides the scenario file."] for k, v in opts.items()] or [
        ["(none)", _DASH, _DASH, "The scenario file's values were used."]]
    rows += [Group("options"), *options]
    controller = s.get("controller_settings")
    if isinstance(controller, Mapping) and controller:
        rows += [Group("receding-horizon controller (as saved)"),
                 *settings_rows(controller, None, "controller")]
    saved = s.get("solver_settings")
    rows.append(Group(f"convex solver ({s.get('solver', '?')})"))
    if isinstance(saved, Mapping) and saved:
        rows += settings_rows(saved, SolverSettings, "solver")
    else:
        rows.append(["solver", str(s.get("solver", "?")), _DASH, "Settings not saved."])
    b.table_page("A.2 Options and solver settings", PARAMETER_COLUMNS, rows,
                 intro="The job's options and the solver settings it used, as saved in "
                       "summary.json. " + _grid_note(rec))


# --------------------------------------------------------------------------------------
# the plan report


def _plan_outcome(rec: RendezvousRecord) -> tuple[list[RowLike], bool]:
    s = rec.summary
    tol = {"final_position_error_m": 1e-6, "final_velocity_error_mps": 1e-7,
           "max_violation_pct": 1e-4}
    slack = np.asarray(s.get("terminal_slack", [np.nan] * 6), dtype=float)
    checks = [
        ("Solver status", str(s["status"]), "optimal", str(s["status"]) == "optimal"),
        ("Terminal slack of the exact penalty, position / velocity",
         f"{np.max(np.abs(slack[:3])):.1e} m / {np.max(np.abs(slack[3:])):.1e} m/s",
         "≤ 1e-7 m / 1e-9 m/s", bool(s["feasible"])),
        ("Final position error |r(tf) - r_f| (HCW re-simulation, DOP853)",
         f"{float(s['final_position_error_m']):.2e} m",
         f"≤ {tol['final_position_error_m']:g} m",
         float(s["final_position_error_m"]) <= tol["final_position_error_m"]),
        ("Final velocity error |v(tf) - v_f|", f"{float(s['final_velocity_error_mps']):.2e} m/s",
         f"≤ {tol['final_velocity_error_mps']:g} m/s",
         float(s["final_velocity_error_mps"]) <= tol["final_velocity_error_mps"]),
        ("Largest excess over the acceleration bound", f"{float(s['max_violation_pct']):.2g} %",
         f"≤ {tol['max_violation_pct']:g} %",
         float(s["max_violation_pct"]) <= tol["max_violation_pct"]),
    ]
    rows: list[RowLike] = [Group("Checks")]
    rows += [[q, v, r, check_cell(ok)] for q, v, r, ok in checks]
    info = [
        ("Cost value of the plan's own cost", _g(s.get("cost_value"), "{:.6g}"),
         _cost_text(s, float(s.get("weight_w", 0.0)))),
        ("Delta-v, Eq. (38) sum ||u_k||_2 dt", _g(s["delta_v_mps"], "{:.5g}", "m/s"),
         "fuel optimum at this tf: " + _g(_fuel(s, "fuel_at_tf").get("delta_v_mps"),
                                         "{:.5g}", "m/s")),
        ("sum ||u_k||_1 dt", _g(s.get("delta_v_l1_mps"), "{:.5g}", "m/s"), ""),
        ("Energy sum ||u_k||² dt", _g(s.get("energy_m2ps3"), "{:.4e}", "m²/s³"), ""),
        ("Largest |u_i|", _g(s.get("max_accel_mps2"), "{:.4g}", "m/s²"),
         "bound " + _g(s.get("accel_bound_mps2"), unit="m/s²")),
        ("Re-solve time (built problem) and its share of tf",
         f"{float(s['resolve_time_s']):.3g} s = {float(s['compute_pct_of_tf']):.3g} % of tf",
         "paper: " + _g(_paper(s).get("cpu_pct_of_tf"), unit="% of tf (MATLAB, 2008)")),
        ("Whole plan: build, compile, solve" + (" and tf search" if s.get("search_n_solves")
                                                else ""),
         _g(s.get("solve_time_s"), "{:.3g}", "s"),
         f"{int(s.get('search_n_solves', 0))} solves in the tf search"
         if s.get("search_n_solves") else "one fixed-tf solve"),
        ("Solver iterations", str(s.get("iterations", _DASH)), ""),
    ]
    rows.append(Group("Figures of the plan (informational)"))
    rows += [[q, v, r, _INFO] for q, v, r in info]
    return rows, all(ok for *_, ok in checks)


def build_rendezvous_plan_report(rec: RendezvousRecord,
                                 provenance: Provenance | None = None) -> ReportBuilder:
    """All pages of the rendezvous plan report."""
    s, sc = rec.summary, rec.scenario
    w = float(s.get("weight_w", sc.maneuver.weight_w))
    variant = f"{s['cost']}, N = {s['N']}, tf {float(s['tf_s']):g} s, {s['solver']}"
    with report_scaffold("rendezvous plan", s["scenario"], variant, provenance,
                         subject=sc.description,
                         keywords="rendezvous, HCW, convex optimization, Bevilacqua 2008") as b:
        rows, _passed = _plan_outcome(rec)
        facts = [_problem_fact(rec), ("Cost", _cost_text(s, w)), ("Final time", _tf_text(s)),
                 ("Grid and solver", f"N = {s['N']} ZOH intervals of "
                                     f"{float(s['tf_s']) / int(s['N']):.4g} s, {s['solver']}")]
        _cover(b, rec, f"Rendezvous plan: {s['scenario']}", (
            "Open-loop optimal 3-DOF rendezvous (the problem of Bevilacqua, Romano & Yakimenko "
            "2008) as one convex program, verified by re-simulating the continuous HCW "
            "equations under the plan's controls."), _plan_key(rec), facts, provenance)
        ours = {**s, "n_intervals": s["N"],
                "weight_w": s.get("weight_w") if s["cost"] == "time_fuel" else None}
        cols, crow = _comparison_rows(s, [("this plan", ours)])
        b.table_page("1 Comparison with the paper's Table 2", cols, crow,
                     intro=f"This plan ({s['cost']}) beside the paper's row for "
                           f"{s['scenario']} and the fuel optimum (Eq. 38 minimized) on the "
                           "same grid at the paper's tf and at this plan's tf.",
                     note=_COMPARISON_NOTE + " " + fuel_note(s))
        _plan_figures(b, rec)
        scenario_page(b, sc, "Command-line options (A.2) override some.")
        _settings_page(b, rec, [
            ["cost", str(s["cost"]), _DASH, _cost_text(s, w)],
            ["N", str(s["N"]), _DASH, "ZOH control intervals."],
            ["tf_s", format_value(float(s["tf_s"])), "s", _tf_text(s)],
            ["solver", str(s["solver"]), _DASH, "Convex solver."]])
        checks_page(b, "A.3 Outcome and verification", rows,
            intro="Checks of the plan: solver status, the exact penalty's terminal slack, the "
                  "final state of the continuous HCW re-simulated under the ZOH controls, the "
                  "per-axis bound; informational rows below them.",
            note="Wall times are of the machine that ran the plan.")
    return b


def _plan_figures(b: ReportBuilder, rec: RendezvousRecord) -> None:
    s, sc = rec.summary, rec.scenario
    t, x, u = rec.col("t"), rec.col("x"), rec.col("u")
    ft, fx = rec.col("fuel_t"), rec.col("fuel_x")
    umax = sc.servicer.max_thrust_N / sc.servicer.mass_kg
    fuel_label = f"fuel optimum, tf = {ft[-1]:.6g} s"
    same = str(s["cost"]) == "fuel" and np.isclose(ft[-1], t[-1])
    others = [] if same else [(fx, ft, fuel_label)]
    b.figure_page("2.1 Trajectory", figure_rendezvous_trajectory(
        x, t, label=f"plan ({s['cost']})", others=others,
        final_position_m=sc.maneuver.final_position_lvlh_m or (0.0, 0.0, 0.0)),
        "Planned chaser position in the target's LVLH frame at the N + 1 nodes: the x-y "
        "(radial, along-track) plane with equal axes, and the orbit-normal z against time"
        + ("" if same else "; dashed blue: the fuel optimum (Eq. 38 minimized) at the "
           "paper's tf on the same grid") + "." + zero_axes_text(x, "position"))
    b.figure_page("2.2 Accelerations per LVLH axis", figure_rendezvous_accelerations(
        t, u, bound_mps2=umax),
        f"Zero-order-hold accelerations u_k (m/s²) held over each interval, one panel per LVLH "
        f"axis, with the per-axis bound ±u_max = ±{umax:g} m/s² (red; when the controls stay "
        "well inside it the axis is zoomed and the bound is off scale). "
        + peak_wording(u, umax) + zero_axes_text(u, "acceleration"))
    f_v = None if same else (ft, fx[:, 3:], "fuel optimum")
    b.figure_page("2.3 Velocity", figure_rendezvous_velocity(
        t, x[:, 3:], final_velocity_mps=sc.maneuver.final_velocity_lvlh_mps or (0.0, 0.0, 0.0),
        label="plan", other=f_v),
        "Planned velocity in LVLH (seen in the rotating frame) and its norm; the stars are "
        "the required final velocity v_f at tf. " + STYLE_NOTE.format(a="x", b="y", c="z"))
    tfs = np.asarray(s.get("search_tf_s", []), dtype=float)
    if tfs.size:
        b.figure_page("2.4 Final-time search J(tf)", figure_tf_search(
            tfs, np.asarray(s["search_objective"], dtype=float),
            np.asarray(s["search_feasible"], dtype=bool), float(s["tf_s"])),
            "The time_fuel objective J(tf) = (1 - w) tf + w sum ||u||² dt of the fixed-tf "
            "optima sampled by the search (coarse sweep and bounded refinement). In SI units "
            "the time term dominates, so J grows with tf and its minimum is the shortest "
            "feasible tf; below it the terminal state is unreachable and J carries the exact "
            "penalty of the terminal slack.")


def rendezvous_plan_report(summary: Mapping[str, Any], arrays: Mapping[str, Any],
                           scenario: Scenario, *, provenance: Provenance | None = None) -> bytes:
    """The PDF report of an in-memory rendezvous plan (summary.json content, trajectory
    arrays, scenario), as bytes; writes nothing."""
    rec = rendezvous_record("rendezvous_plan", summary, arrays, scenario)
    return build_rendezvous_plan_report(rec, provenance).render()


def write_rendezvous_plan_report(result_dir: Path, out: Path | None = None, *,
                                 provenance: Provenance | None = None) -> Path:
    """Re-render a rendezvous plan directory's report (atomic; nothing re-solved)."""
    rec = load_rendezvous_record(result_dir)
    if rec.kind != "rendezvous_plan":
        raise ValueError(f"{result_dir}: not a rendezvous plan directory ({rec.kind})")
    pdf = build_rendezvous_plan_report(rec, provenance).render()
    return atomic_write_bytes(out or Path(result_dir) / "report.pdf", pdf)


# --------------------------------------------------------------------------------------
# the run report


def _run_outcome(rec: RendezvousRecord) -> tuple[list[RowLike], bool]:
    s, sc = rec.summary, rec.scenario
    umax = sc.servicer.max_thrust_N / sc.servicer.mass_kg
    ol = dict(s["open_loop"])
    ratio = float(s["delta_v_ratio"])
    checks = [
        ("Outcome of the run", str(s["status"]) + (f" ({s['reason']})" if s.get("reason")
                                                   else ""), "captured",
         str(s["status"]) == "captured"),
        (f"Final position error |r - r_f| at t = {float(s.get('t_end_s', s['tf_s'])):g} s "
         "(truth)", f"{float(s['final_position_error_m']):.3g} m",
         f"≤ position_tol_m = {float(s['position_tol_m']):g} m",
         float(s["final_position_error_m"]) <= float(s["position_tol_m"])),
        ("Final velocity error |v - v_f| (truth, seen in LVLH)",
         f"{float(s['final_velocity_error_mps']):.3g} m/s",
         f"≤ velocity_tol_mps = {float(s['velocity_tol_mps']):g} m/s",
         float(s["final_velocity_error_mps"]) <= float(s["velocity_tol_mps"])),
        ("Largest applied per-axis acceleration", _g(s.get("max_accel_mps2"), "{:.4g}", "m/s²"),
         f"≤ u_max = {umax:g} m/s²", float(s.get("max_accel_mps2", 0.0)) <= umax * (1 + 1e-9)),
        ("Delta-v over the open-loop optimum (same cost and tf)",
         f"{float(s['delta_v_mps']):.5g} / {float(ol['delta_v_mps']):.5g} m/s = {ratio:.4f}",
         f"≤ {NEAR_OPTIMAL_RATIO:g}", ratio <= NEAR_OPTIMAL_RATIO),
    ]
    rows: list[RowLike] = [Group("Checks")]
    rows += [[q, v, r, check_cell(ok)] for q, v, r, ok in checks]
    Ts_ms = 1e3 * float(s["control_period_s"])
    info = [
        ("Cost value, closed loop / open loop",
         f"{_g(s.get('cost_value'), '{:.6g}')} / {_g(ol.get('cost_value'), '{:.6g}')}",
         _cost_text(s, sc.maneuver.weight_w) + f"; ratio {_g(s.get('cost_ratio'), '{:.4f}')}"
         + (f"; energy ratio {float(s['energy_m2ps3']) / float(ol['energy_m2ps3']):.4f}"
            if s["cost"] == "time_fuel" and s.get("energy_m2ps3") and ol.get("energy_m2ps3")
            else "")),
        ("Fuel optimum at the run's tf (Eq. 38 minimized on the run's ZOH grid)",
         _g(_fuel(s, "fuel_at_tf").get("delta_v_mps"), "{:.5g}", "m/s"),
         f"N = {_fuel(s, 'fuel_at_tf').get('n_intervals', '?')}"),
        ("Controller step time, median / p95 / max",
         f"{float(s['step_time_median_ms']):.3g} / {float(s['step_time_p95_ms']):.3g} / "
         f"{_g(s.get('step_time_max_ms'), '{:.3g}')} ms",
         f"control period {Ts_ms:g} ms: p95 = {_g(s.get('step_time_p95_pct_of_period'), '{:.3g}')}"
         " % of Ts"),
        ("Convex-solve time, median / p95",
         f"{_g(s.get('solve_time_median_ms'), '{:.3g}')} / "
         f"{_g(s.get('solve_time_p95_ms'), '{:.3g}')} ms", "cvxpy parameter handling included"),
        ("Sum of step times, % of tf", _g(s.get("compute_pct_of_tf"), "{:.3g}", "%"),
         "paper: " + _g(_paper(s).get("cpu_pct_of_tf"), unit="% (MATLAB, 2008)")),
        ("Control steps / fallbacks / clipped steps",
         f"{s.get('steps', _DASH)} / {s.get('fallbacks', _DASH)} / "
         f"{s.get('clipped_steps', _DASH)}", f"horizon N_h = {s.get('horizon_intervals', '?')}"),
        ("Largest commanded excess over the bound (before clipping)",
         _g(s.get("max_command_violation_pct"), "{:.2g}", "%"), ""),
        ("Wall time of the whole run (simulation included)",
         _g(s.get("wall_time_s"), "{:.3g}", "s"), f"simulated {float(s['tf_s']):g} s"),
    ]
    rows.append(Group("Figures of the run (informational)"))
    rows += [[q, v, r, _INFO] for q, v, r in info]
    return rows, all(ok for *_, ok in checks)


def build_rendezvous_run_report(rec: RendezvousRecord,
                                provenance: Provenance | None = None) -> ReportBuilder:
    """All pages of the rendezvous run report."""
    s, sc = rec.summary, rec.scenario
    noise = bool(s.get("navigation_noise"))
    nav = sc.navigation
    variant = ", ".join([str(s["cost"]), str(s["solver"])] + (["noise"] if noise else []))
    with report_scaffold("rendezvous run", s["scenario"], variant, provenance,
                         subject=sc.description,
                         keywords="rendezvous, model predictive control, Bevilacqua 2008") as b:
        rows, _passed = _run_outcome(rec)
        nav_text = (f"noisy: 1-sigma {nav.position_sigma_m:g} m, {nav.velocity_sigma_mps:g} m/s "
                    f"per axis (seed {nav.seed})" if noise else "perfect")
        facts = [
            _problem_fact(rec),
            ("Controller", f"receding horizon to the fixed tf = {_tf_text(s)}; N_h = "
                           f"{s.get('horizon_intervals', '?')} intervals on the control "
                           f"instants, Ts = {float(s['control_period_s']):g} s; one convex "
                           f"solve per step; solver {s['solver']}"),
            ("Cost and grid", _cost_text(s, sc.maneuver.weight_w) + ". " + _grid_note(rec)),
            ("Truth plant and navigation", "two-body gravity (no linearization), attitude "
                                           f"held in LVLH, per-axis LVLH thrust box, ZOH; "
                                           f"navigation {nav_text}"),
        ]
        _cover(b, rec, f"Closed-loop rendezvous: {s['scenario']}", (
            "Receding-horizon 3-DOF rendezvous (the problem of Bevilacqua, Romano & Yakimenko "
            "2008) flown against the nonlinear truth plant, beside the open-loop optimum."),
            _run_key(rec), facts, provenance)
        ol = dict(s["open_loop"])
        closed = {**s, "n_intervals": s.get("steps"),
                  "max_violation_pct": s.get("max_command_violation_pct"),
                  "weight_w": sc.maneuver.weight_w if s["cost"] == "time_fuel" else None}
        openl = {**ol, "weight_w": None, "compute_pct_of_tf": None}
        cols, crow = _comparison_rows(s, [("closed loop (ours)", closed),
                                          ("open loop, same cost and tf", openl)])
        b.table_page("1 Comparison with the paper's Table 2", cols, crow,
                     intro="The closed loop (truth plant) beside the open-loop optimum of the "
                           "same cost at the same tf on the loop's control grid, the paper's "
                           f"row for {s['scenario']} and the fuel optimum. The closed loop's "
                           "computing time is the sum of its controller step times. "
                           + _grid_note(rec),
                     note=_COMPARISON_NOTE + " " + fuel_note(s))
        if rec.steps:
            _run_figures(b, rec)
        else:
            b.text_page("2 Figures", ["The log has no control steps: the run ended before its "
                                      f"first step ({s['status']}: {s.get('reason') or _DASH})."])
        scenario_page(b, sc, _grid_note(rec))
        _settings_page(b, rec, [
            ["cost", str(s["cost"]), _DASH, _cost_text(s, sc.maneuver.weight_w)],
            ["tf_s", format_value(float(s["tf_s"])), "s", _tf_text(s)],
            ["navigation_noise", format_value(noise), _DASH,
             "Navigation with the scenario's [navigation] noise (else perfect)."],
            ["horizon_intervals", str(s.get("horizon_intervals", _DASH)), _DASH,
             "Horizon N_h of the controller."],
            *dataclass_rows(sc.mpc, "mpc")])
        checks_page(b, "A.3 Outcome", rows,
            intro="The truth at the final time against the scenario's capture tolerances "
                  "(dof 3: no docking ports, the required final state), the bound and the "
                  "open-loop optimum; informational rows below them.",
            note="Wall times are of the machine that ran the job.")
    return b


def _run_figures(b: ReportBuilder, rec: RendezvousRecord) -> None:
    s, sc = rec.summary, rec.scenario
    t, dt = rec.col("t"), rec.col("dt")
    t_end = t + dt
    x0 = np.r_[sc.servicer.position_lvlh_m, sc.servicer.velocity_lvlh_mps]
    x = np.vstack([x0, np.hstack([rec.col("rho"), rec.col("rho_dot")])])
    tt = np.concatenate([[t[0]], t_end])
    ot, ox = rec.col("open_loop_t"), rec.col("open_loop_x")
    umax = sc.servicer.max_thrust_N / sc.servicer.mass_kg
    b.figure_page("2.1 Trajectory", figure_rendezvous_trajectory(
        x, tt, label="closed loop (truth)", others=[(ox, ot, "open-loop optimum")],
        final_position_m=sc.maneuver.final_position_lvlh_m or (0.0, 0.0, 0.0)),
        "Truth position of the chaser in the target's LVLH frame at the end of every control "
        "step (from the initial position): the x-y plane with equal axes and z against time; "
        "dashed blue: the open-loop optimum of the same cost and tf."
        + zero_axes_text(x, "position"))
    edges = np.append(t, t_end[-1])
    b.figure_page("2.2 Applied accelerations per LVLH axis", figure_rendezvous_accelerations(
        edges, rec.col("accel_lvlh"), bound_mps2=umax, what="applied",
        clipped=np.asarray(rec.arrays["clipped"], dtype=bool)),
        f"Accelerations applied by the truth plant (after its per-axis clipping) held over "
        f"each control step, per LVLH axis, with the bound ±u_max = ±{umax:g} m/s² (red; off "
        "scale when the controls stay well inside it); red ticks on the zero line mark "
        "clipped steps. " + peak_wording(rec.col("accel_lvlh"), umax)
        + zero_axes_text(rec.col("accel_lvlh"), "acceleration"))
    b.figure_page("2.3 Velocity", figure_rendezvous_velocity(
        tt, x[:, 3:], final_velocity_mps=sc.maneuver.final_velocity_lvlh_mps or (0.0, 0.0, 0.0),
        label="closed loop", other=(ot, ox[:, 3:], "open loop")),
        "Truth velocity in LVLH (seen in the rotating frame) at the end of every step, and "
        "its norm; blue: the open-loop optimum; the stars are the required v_f at tf. "
        + STYLE_NOTE.format(a="x", b="y", c="z"))
    navigation = None
    if bool(s.get("navigation_noise")):
        prev = x[:-1]  # truth at the start of each step
        est = np.hstack([rec.col("rho_est"), rec.col("rho_dot_est")])
        navigation = (np.linalg.norm(est[:, :3] - prev[:, :3], axis=1),
                      np.linalg.norm(est[:, 3:] - prev[:, 3:], axis=1))
    b.figure_page("2.4 Errors to the final state", figure_rendezvous_errors(
        t_end, rec.col("position_error_m"), rec.col("velocity_error_mps"),
        position_tol_m=float(s["position_tol_m"]), velocity_tol_mps=float(s["velocity_tol_mps"]),
        navigation=navigation),
        "Distance of the truth to the required final position and its velocity error to v_f "
        "at the end of every step (logarithmic axes), with the capture tolerances (dotted): "
        "the run is captured when both are inside at tf."
        + (" Bottom: navigation errors, estimate minus truth at the start of each step "
           "(position m, velocity m/s)." if navigation is not None else ""))
    fallback = np.asarray(rec.arrays["status"]).astype(str) == "fallback"
    b.figure_page("2.5 Timing and horizon", figure_rendezvous_timing(
        t, rec.col("solve_time_s"), rec.col("step_time_s"), rec.col("horizon_real_intervals"),
        fallback, control_period_s=float(s["control_period_s"]),
        time_budget_s=sc.mpc.time_budget_s, horizon_intervals=int(s.get("horizon_intervals", 1))),
        "Top: wall time of each step's convex solve (black) and of the whole controller call "
        "(grey), logarithmic axis, against Ts (red) and the time budget (dotted); red crosses "
        "are fallbacks (the previous plan's control). Bottom: horizon intervals of positive "
        "length: N_h while more than N_h control periods remain, then one fewer per step "
        "(the horizon shrinks to the periods that are left).")


def rendezvous_run_report(summary: Mapping[str, Any], log: Mapping[str, Any],
                          scenario: Scenario, *, provenance: Provenance | None = None) -> bytes:
    """The PDF report of an in-memory rendezvous run (summary.json content, log.npz arrays,
    scenario), as bytes; writes nothing."""
    rec = rendezvous_record("rendezvous_run", summary, log, scenario)
    return build_rendezvous_run_report(rec, provenance).render()


def write_rendezvous_run_report(result_dir: Path, out: Path | None = None, *,
                                provenance: Provenance | None = None) -> Path:
    """Re-render a rendezvous run directory's report (atomic; nothing re-run)."""
    rec = load_rendezvous_record(result_dir)
    if rec.kind != "rendezvous_run":
        raise ValueError(f"{result_dir}: not a rendezvous run directory ({rec.kind})")
    pdf = build_rendezvous_run_report(rec, provenance).render()
    return atomic_write_bytes(out or Path(result_dir) / "report.pdf", pdf)


def write_rendezvous_report(result_dir: Path, out: Path | None = None, *,
                            provenance: Provenance | None = None) -> Path:
    """Re-render a rendezvous plan or run directory's report (by summary.json's kind)."""
    rec = load_rendezvous_record(result_dir)
    build = (build_rendezvous_plan_report if rec.kind == "rendezvous_plan"
             else build_rendezvous_run_report)
    return atomic_write_bytes(out or Path(result_dir) / "report.pdf",
                              build(rec, provenance).render())
