"""Figures of the rendezvous (dof 3) reports: trajectory, accelerations per LVLH axis,
velocity, errors to the final state, timing, and J(tf) of a final-time search.

matplotlib only: they compute nothing but what they draw.  :func:`zero_axis`,
:func:`zero_axes_text` and :func:`peak_wording` are the captions' words from the data (an
identically-zero axis is not drawn; bang-off-bang only when the peaks reach the bound).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from numpy.typing import NDArray

from mpc_docking.report.figures import bound_line, legend_above, tol_line
from mpc_docking.report.plan_figures import COMPONENT_STYLES

__all__ = [
    "figure_rendezvous_accelerations",
    "figure_rendezvous_errors",
    "figure_rendezvous_timing",
    "figure_rendezvous_trajectory",
    "figure_rendezvous_velocity",
    "figure_tf_search",
    "peak_wording",
    "zero_axes_text",
    "zero_axis",
]

FloatArray = NDArray[np.float64]
_LVLH = ("x", "y", "z")
_AXIS_NAMES = ("x (radial)", "y (along-track)", "z (orbit normal)")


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
        bound_line(ax, bound_mps2, f"bound ±{bound_mps2:g} m/s²" + (" (off scale)" if inside
                                                                 else ""))
        bound_line(ax, -bound_mps2)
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
        at = int(np.count_nonzero(np.any(np.abs(u) >= 0.99 * bound, axis=-1)))
        return (f"The controls reach the bound on {at} of {len(u)} intervals"
                + (" (bang-off-bang arcs)." if at > 1 else "."))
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
        tol_line(ax, tol, f"capture tolerance {tol:g} {unit}")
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
    bound_line(ax1, 1e3 * control_period_s, f"Ts = {control_period_s:g} s")
    tol_line(ax1, 1e3 * time_budget_s, f"time budget {time_budget_s:g} s (CPU time, not wall)")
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
