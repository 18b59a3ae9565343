"""Figures of the closed-loop run report, drawn from the per-step log (matplotlib only).

Times: the log's ``t`` is the *start* of each control period (when the controller computed
its command); the truth quantities logged with it (docking errors, ``rho``, attitudes) are at
its *end*, ``t + Ts``.  Controls are held over ``[t, t + Ts)`` and drawn as steps over those
edges (:func:`step_edges`).  Line styles follow the paper: components x / 1 dashed,
y / 2 dash-dotted, z / 3 solid.  The functions compute nothing but what they draw.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from numpy.typing import NDArray

from mpc_docking.report.figures import (
    bound_line,
    fixed_layout,
    legend_above,
    symlog_margin_axis,
    tol_line,
)
from mpc_docking.report.outcome import SlackPart
from mpc_docking.report.plan_figures import COMPONENT_STYLES

__all__ = [
    "bound_off_scale",
    "figure_planned_vs_flown",
    "figure_run_attitude",
    "figure_run_controls",
    "figure_run_docking_errors",
    "figure_run_margins",
    "figure_run_slacks",
    "figure_run_timing",
    "held_xy",
    "step_edges",
]

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]
_LVLH = ("x", "y", "z")
_BODY = ("1", "2", "3")


def step_edges(t: FloatArray, period_s: float) -> FloatArray:
    """Edges ``[t_0, ..., t_{K-1}, t_{K-1} + Ts]`` of the periods starting at ``t``, s."""
    return np.append(t, t[-1] + period_s) if t.size else np.zeros(1)


def _finish(axes: Sequence[Axes], xlabel: str = "time t [s]") -> None:
    for ax in axes:
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel(xlabel)


def _mark_dock(axes: Sequence[Axes], t_dock_s: float) -> None:
    for ax in axes:
        ax.axvline(t_dock_s, color="tab:blue", ls="--", lw=0.7, alpha=0.6)


def held_xy(edges: FloatArray, values: FloatArray) -> tuple[FloatArray, FloatArray]:
    """The polyline of ``values`` held over the periods between ``edges``: what
    ``Axes.stairs(values, edges, baseline=None)`` draws, as a plain line (measured: stairs'
    patch limits cost 35 ms a curve, a sixth of building the run report's figures)."""
    return np.repeat(edges, 2)[1:-1], np.repeat(values, 2)


def _held(ax: Axes, edges: FloatArray, values: FloatArray, style: str, label: str,
          lw: float = 1.0, color: str = "k") -> None:
    """Values held over the periods between ``edges`` (no drop to a baseline at the ends)."""
    ax.plot(*held_xy(edges, values), linestyle=style, color=color, lw=lw, label=label)


def _log_axis(ax: Axes, values: FloatArray) -> bool:
    """Use a log y axis if any value is positive (non-positive ones are not drawn)."""
    finite = values[np.isfinite(values)]
    if finite.size and np.any(finite > 0):
        ax.set_yscale("log", nonpositive="mask")
        return True
    ax.text(0.5, 0.5, "all values zero", transform=ax.transAxes, ha="center", color="0.4")
    return False


def _in_view(ax: Axes, *levels: float) -> None:
    """Widen a log y axis so the tolerance / limit lines ``levels`` are inside it."""
    lo, hi = ax.get_ylim()
    ax.set_ylim(min(lo, 0.5 * min(levels)), max(hi, 2.0 * max(levels)))


def figure_run_docking_errors(
    t_state: FloatArray, e_p: FloatArray, e_v: FloatArray, *, position_tol_m: float,
    velocity_tol_mps: float, t_dock_s: float,
) -> Figure:
    """Docking-point position (m) and velocity (m/s) errors, LVLH components and norms.

    ``e_p, e_v`` : shape (K, 3), at the end times ``t_state`` (K,), s.
    """
    fig = Figure(figsize=(7.0, 9.0))
    ax1, ax2, ax3, ax4 = fig.subplots(4, 1, sharex=True)
    for i in range(3):
        ax1.plot(t_state, e_p[:, i], COMPONENT_STYLES[i], color="k", lw=1.0, label=_LVLH[i])
        ax2.plot(t_state, e_v[:, i], COMPONENT_STYLES[i], color="k", lw=1.0, label=_LVLH[i])
    ax1.set_ylabel("position error [m]")
    ax2.set_ylabel("velocity error [m/s]")
    for ax, err, tol, unit, what in ((ax3, e_p, position_tol_m, "m", "|e_p|"),
                                     (ax4, e_v, velocity_tol_mps, "m/s", "|e_v|")):
        norm = np.linalg.norm(err, axis=1)
        ax.plot(t_state, norm, "-", color="k", lw=1.2,
                label=f"{what} (final {norm[-1]:.3g} {unit})" if norm.size else what)
        tol_line(ax, tol, f"capture tol. {tol:g} {unit}")
        if _log_axis(ax, norm):
            _in_view(ax, tol)
        ax.set_ylabel(f"{what} [{unit}]")
    _mark_dock((ax1, ax2, ax3, ax4), t_dock_s)
    ax1.plot([], [], color="tab:blue", ls="--", lw=0.7, label="scheduled t_dock")
    for ax in (ax1, ax2, ax3, ax4):
        legend_above(ax, ncols=4)
    _finish([ax1, ax2, ax3, ax4])
    fixed_layout(fig)
    return fig


def bound_off_scale(values: FloatArray, bound: float) -> bool:
    """Whether a bounded axis is zoomed on its data, the bound off scale: the peak ``|value|``
    below half the bound (what :func:`figure_run_controls` draws, and its caption says)."""
    peak = float(np.max(np.abs(values))) if values.size else 0.0
    return peak < 0.5 * bound


def _bounded_axis(ax: Axes, values: FloatArray, bound: float, unit: str) -> None:
    """Draw +/- bound; zoom on the data when it stays far inside (the bound noted off scale)."""
    peak = float(np.max(np.abs(values))) if values.size else 0.0
    inside = bound_off_scale(values, bound)
    for sign in (-1.0, 1.0):
        bound_line(ax, sign * bound)
    lim = 1.3 * max(peak, 1e-3 * bound) if inside else 1.1 * bound
    ax.set_ylim(-lim, lim)
    note = (f"bound ±{bound:g} {unit} (red)" if not inside else
            f"bound ±{bound:g} {unit}: off scale, peak {peak:.3g} {unit} = "
            f"{100.0 * peak / bound:.3g} % of it")
    ax.set_title(note, loc="left", fontsize=7, color="0.35")  # above the axes: never struck


def figure_run_controls(
    edges: FloatArray, force_body: FloatArray, torque_body: FloatArray, clipped: BoolArray, *,
    max_thrust_N: float, max_torque_Nm: float, t_dock_s: float,
) -> Figure:
    """Applied (clipped) thrust (N) and torque (N m) in servicer body axes, held per period.

    ``edges`` : shape (K + 1,), :func:`step_edges`; ``force_body, torque_body`` : (K, 3).
    """
    fig = Figure(figsize=(7.0, 6.6))
    ax1, ax2 = fig.subplots(2, 1, sharex=True)
    for ax, values, bound, unit, what in (
            (ax1, force_body, max_thrust_N, "N", "thrust"),
            (ax2, torque_body, max_torque_Nm, "N m", "torque")):
        for i in range(3):
            _held(ax, edges, values[:, i], COMPONENT_STYLES[i], f"axis {_BODY[i]}")
        _bounded_axis(ax, values, bound, unit)
        ax.set_ylabel(f"applied {what}, body axes [{unit}]")
        if clipped.any():
            ax.plot(edges[:-1][clipped], np.zeros(int(clipped.sum())), "|", color="tab:red",
                    ms=8, label="clipped")
        legend_above(ax, ncols=4)
    _mark_dock((ax1, ax2), t_dock_s)
    _finish([ax1, ax2])
    fixed_layout(fig)
    return fig


def figure_run_attitude(
    t_state: FloatArray, attitude_error_deg: FloatArray, rate_error_degps: FloatArray,
    w_servicer_degps: FloatArray, *, attitude_tol_deg: float, rate_tol_degps: float,
    keepout_limit_deg: float, t_dock_s: float,
) -> Figure:
    """Port misalignment (deg) and angular-velocity mismatch (deg/s) on logarithmic axes
    with their tolerances, and the servicer body rates (deg/s)."""
    fig = Figure(figsize=(7.0, 8.0))
    ax1, ax2, ax3 = fig.subplots(3, 1, sharex=True)
    final = f" ({attitude_error_deg[-1]:.3g} deg at the end)" if attitude_error_deg.size else ""
    ax1.plot(t_state, attitude_error_deg, "-", color="k", lw=1.2, label="misalignment" + final)
    tol_line(ax1, attitude_tol_deg, f"capture tol. {attitude_tol_deg:g} deg")
    ax1.axhline(keepout_limit_deg, color="tab:red", ls="--", lw=0.8,
                label="keep-out limit at docking")
    if _log_axis(ax1, attitude_error_deg):
        _in_view(ax1, attitude_tol_deg, keepout_limit_deg)
    ax1.set_ylabel("port misalignment [deg]")
    final = f" ({rate_error_degps[-1]:.3g} deg/s at the end)" if rate_error_degps.size else ""
    ax2.plot(t_state, rate_error_degps, "-", color="k", lw=1.2,
             label="|w_S - w_T| (inertial)" + final)
    tol_line(ax2, rate_tol_degps, f"capture tol. {rate_tol_degps:g} deg/s")
    if _log_axis(ax2, rate_error_degps):
        _in_view(ax2, rate_tol_degps)
    ax2.set_ylabel("rate mismatch [deg/s]")
    for i in range(3):
        ax3.plot(t_state, w_servicer_degps[:, i], COMPONENT_STYLES[i], color="k", lw=1.0,
                 label=f"w{i + 1}")
    ax3.set_ylabel("servicer body rate [deg/s]")
    _mark_dock((ax1, ax2, ax3), t_dock_s)
    for ax in (ax1, ax2, ax3):
        legend_above(ax, ncols=3)
    _finish([ax1, ax2, ax3])
    fixed_layout(fig)
    return fig


def figure_planned_vs_flown(
    t_state: FloatArray, rho_flown: FloatArray, edges: FloatArray,
    force_flown_lvlh: FloatArray | None, t_plan: FloatArray, x_plan: FloatArray,
    t_nodes_plan: FloatArray | None, force_plan_lvlh: FloatArray | None,
) -> Figure:
    """The open-loop plan (grey) and the closed loop (black): rho in LVLH (m), their
    distance (m, log) and the force norm (N)."""
    fig = Figure(figsize=(7.0, 8.0))
    ax1, ax2, ax3 = fig.subplots(3, 1, sharex=True)
    for i in range(3):
        ax1.plot(t_plan, x_plan[:, i], COMPONENT_STYLES[i], color="0.6", lw=2.2,
                 label=f"plan {_LVLH[i]}")
        ax1.plot(t_state, rho_flown[:, i], COMPONENT_STYLES[i], color="k", lw=0.9,
                 label=f"flown {_LVLH[i]}")
    ax1.set_ylabel("rho, LVLH [m]")
    legend_above(ax1, ncols=3)
    planned = np.stack([np.interp(t_state, t_plan, x_plan[:, i]) for i in range(3)], axis=1)
    gap = np.linalg.norm(rho_flown - planned, axis=1)
    ax2.plot(t_state, gap, "-", color="k", lw=1.0,
             label=f"|rho_flown - rho_plan| (max {gap.max():.3g} m)" if gap.size else "")
    _log_axis(ax2, gap)
    ax2.set_ylabel("distance to the plan [m]")
    legend_above(ax2, ncols=1)
    if t_nodes_plan is not None and force_plan_lvlh is not None:
        _held(ax3, t_nodes_plan, np.linalg.norm(force_plan_lvlh, axis=1), "-", "plan ||f||",
              lw=2.2, color="0.6")
    if force_flown_lvlh is not None:
        _held(ax3, edges, np.linalg.norm(force_flown_lvlh, axis=1), "-",
              "flown ||f|| (commanded)", lw=0.9)
    ax3.set_ylabel("force norm [N]")
    legend_above(ax3, ncols=2)
    _finish([ax1, ax2, ax3])
    fixed_layout(fig)
    return fig


def figure_run_margins(
    edges: FloatArray, separation_margin_m: FloatArray, thrust_utilisation: FloatArray,
    torque_utilisation: FloatArray, *, collision_tol_m: float, t_dock_s: float,
) -> Figure:
    """Keep-out margin per period (m, symmetric log) and thrust / torque utilisation."""
    fig = Figure(figsize=(7.0, 8.0))
    ax1, ax2, ax3 = fig.subplots(3, 1, sharex=True)
    low = float(np.min(separation_margin_m)) if separation_margin_m.size else 0.0
    _held(ax1, edges, separation_margin_m, "-",
          f"min. margin per period (overall {low:+.3g} m)", lw=1.2)
    bound_line(ax1, 0.0, "keep-out")
    tol_line(ax1, -collision_tol_m, f"collision tol. -{collision_tol_m:g} m")
    symlog_margin_axis(ax1, separation_margin_m, collision_tol_m)
    ax1.set_ylabel("|rho| - (r_S + r_T) [m]")
    for i in range(3):
        _held(ax2, edges, thrust_utilisation[:, i], COMPONENT_STYLES[i], f"axis {_BODY[i]}")
        _held(ax3, edges, torque_utilisation[:, i], COMPONENT_STYLES[i], f"axis {_BODY[i]}")
    for ax, what in ((ax2, "thrust |f_body,i| / v_max"), (ax3, "torque |m_i| / m_max")):
        bound_line(ax, 1.0)
        ax.set_ylim(0.0, 1.1 * max(1.0, float(ax.get_ylim()[1])))
        ax.set_ylabel(what)
    _mark_dock((ax1, ax2, ax3), t_dock_s)
    for ax in (ax1, ax2, ax3):
        legend_above(ax, ncols=3)
    _finish([ax1, ax2, ax3])
    fixed_layout(fig)
    return fig


SLACK_ROUND_OFF = 1e-20
"""A slack series whose every value is at most this (m, m/s, deg, deg/s) is zero to the
solvers' round-off (measured: OSQP's polished keep-out slack 1e-117 m) and gets no panel."""


def figure_run_slacks(
    t: FloatArray, terminal_slack: Sequence[SlackPart], keepout_slack_m: FloatArray, *,
    t_dock_s: float,
) -> tuple[Figure, list[str]]:
    """The parts of each step's terminal slack (:func:`~mpc_docking.report.outcome.
    slack_parts`: position m, velocity m/s, and synchronized the port axis deg and the rate
    deg/s, each with its capture tolerance dotted) and the keep-out slack (m) of each step's
    plan, at the step times ``t``; identically zero series get no panel (their names are
    returned for the caption)."""
    series: list[tuple[FloatArray, str, str, float | None]] = [
        (p.values, f"terminal {p.name} slack", p.unit, p.tolerance) for p in terminal_slack]
    series.append((np.maximum(keepout_slack_m, 0.0), "keep-out slack", "m", None))
    nonzero = [bool(v.size and np.any(v > SLACK_ROUND_OFF)) for v, *_ in series]
    shown = [sl for sl, on in zip(series, nonzero, strict=True) if on]
    zero = [name for (_, name, *_), on in zip(series, nonzero, strict=True) if not on]
    fig = Figure(figsize=(7.0, 2.2 + 2.2 * max(len(shown), 1)))
    axes = list(np.atleast_1d(fig.subplots(max(len(shown), 1), 1, sharex=True)))
    for ax, (values, name, unit, tol) in zip(axes, shown, strict=False):
        peak = f" (max {np.max(values):.3g} {unit})" if values.size else ""
        ax.plot(t, values, ".-", color="k", lw=0.8, ms=2.5, label=name + peak)
        if _log_axis(ax, values) and tol is not None:
            tol_line(ax, tol, f"capture tolerance {tol:g} {unit}")
            _in_view(ax, tol)
        ax.set_ylabel(f"[{unit}]")
        legend_above(ax, ncols=2)
    if not shown:
        axes[0].text(0.5, 0.5, "all slacks identically zero", transform=axes[0].transAxes,
                     ha="center", color="0.4")
    _mark_dock(axes, t_dock_s)
    _finish(axes)
    fixed_layout(fig)
    return fig, zero


def figure_run_timing(
    t: FloatArray, solve_time_s: FloatArray, step_time_s: FloatArray,
    scp_iterations: FloatArray, fallback: BoolArray, t_dock: FloatArray, *,
    control_period_s: float, time_budget_s: float, cpu_time_s: FloatArray | None = None,
) -> Figure:
    """Per-step solve and step wall times and the controller thread's CPU time (ms, log:
    the time budget is CPU time), SCP iterations with fallbacks, t_dock (s)."""
    moved = bool(t_dock.size and np.ptp(t_dock) > 0.0)
    fig = Figure(figsize=(7.0, 8.0 if moved else 5.6))
    axes = list(fig.subplots(3 if moved else 2, 1, sharex=True))
    ax1, ax2 = axes[:2]
    ax1.plot(t, 1e3 * step_time_s, "-", color="0.55", lw=0.9, label="step (controller call)")
    ax1.plot(t, 1e3 * solve_time_s, "-", color="k", lw=0.9, label="convex solves")
    if cpu_time_s is not None:
        ax1.plot(t, 1e3 * cpu_time_s, "-", color="tab:blue", lw=0.9,
                 label="step, CPU of the controller thread")
    bound_line(ax1, 1e3 * control_period_s, f"Ts = {control_period_s:g} s (wall)")
    tol_line(ax1, 1e3 * time_budget_s, f"time budget {time_budget_s:g} s (CPU)")
    _log_axis(ax1, np.concatenate([solve_time_s, step_time_s, [control_period_s]]))
    ax1.set_ylabel("time per step [ms]")
    legend_above(ax1, ncols=2)
    ax2.plot(t, scp_iterations, ".-", color="k", lw=0.8, ms=3, label="SCP iterations")
    n_fb = int(fallback.sum())
    ax2.plot(t[fallback], scp_iterations[fallback], "x", color="tab:red", ms=7, mew=1.5,
             label=f"fallback ({n_fb})" if n_fb else "fallback (none)")
    top = float(np.max(scp_iterations)) if scp_iterations.size else 1.0
    ax2.set_ylim(-0.3, top + 0.8)
    ax2.yaxis.get_major_locator().set_params(integer=True)
    ax2.set_ylabel("SCP iterations per step")
    legend_above(ax2, ncols=2)
    if moved:
        ax3 = axes[2]
        ax3.plot(t, t_dock, "-", color="k", lw=1.2, label="docking time of the plan")
        ax3.set_ylabel("scheduled t_dock [s]")
        ax3.ticklabel_format(axis="y", useOffset=False)
        legend_above(ax3, ncols=1)
    _finish(axes)
    fixed_layout(fig)
    return fig
