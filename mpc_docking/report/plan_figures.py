"""Paper-style figures of a docking plan (Michael et al. 2013, Figs. 1-4), matplotlib only.

Line styles follow the paper so the figures can be held beside it: components x / 1 dashed,
y / 2 dash-dotted, z / 3 solid; Fig. 4 compares N = 50 (dashed), 210 (dash-dotted) and
420 (solid).  Functions return :class:`~matplotlib.figure.Figure` objects and compute
nothing but what they draw.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from numpy.typing import NDArray

from mpc_docking.guidance.docking import DockingModel, docking_point_errors
from mpc_docking.guidance.verify import Resimulation
from mpc_docking.models.frames import body_to_lvlh, point_lvlh

FloatArray = NDArray[np.float64]
COMPONENT_STYLES = ("--", "-.", "-")
"""Paper's line styles for components x/1, y/2, z/3."""
N_STYLES = {50: "--", 210: "-.", 420: "-"}
"""Paper's line styles of Fig. 4 (N = 50, 210, 420)."""
_LVLH = ("x", "y", "z")
_BODY = ("1", "2", "3")


def figure_docking_points(model: DockingModel, sim: Resimulation, title: str = "") -> Figure:
    """Fig. 1: relative position and velocity of the docking points (LVLH)."""
    pos, vel = docking_point_errors(model, sim.t, sim.x, sim.xa_servicer, sim.xa_target)
    fig = Figure(figsize=(7.0, 6.0), layout="constrained")
    ax1, ax2 = fig.subplots(2, 1, sharex=True)
    for i in range(3):
        ax1.plot(sim.t, pos[:, i], COMPONENT_STYLES[i], color="k", label=_LVLH[i])
        ax2.plot(sim.t, vel[:, i], COMPONENT_STYLES[i], color="k", label=_LVLH[i])
    ax1.set_ylabel("docking-point distance [m]")
    ax2.set_ylabel("docking-point rel. velocity [m/s]")
    ax2.set_xlabel("time t [s]")
    _legend_outside(ax1)
    for ax in (ax1, ax2):
        ax.grid(alpha=0.3)
    fig.suptitle(title or "Relative position and velocity of the docking points (LVLH)")
    return fig


def figure_controls(
    model: DockingModel, t_nodes: FloatArray, v: FloatArray, m: FloatArray,
    xa_nodes: FloatArray, title: str = "",
) -> Figure:
    """Fig. 2: thrust and torque in servicer body axes, with the bounds drawn."""
    R = body_to_lvlh(xa_nodes[:-1, 3:], t_nodes[:-1], model.mean_motion, model.attitude_frame)
    v_body = np.einsum("kji,kj->ki", R, v)
    fig = Figure(figsize=(7.0, 6.0), layout="constrained")
    ax1, ax2 = fig.subplots(2, 1, sharex=True)
    for i in range(3):
        ax1.step(t_nodes[:-1], v_body[:, i], COMPONENT_STYLES[i], where="post", color="k",
                 label=_BODY[i])
        ax2.step(t_nodes[:-1], m[:, i], COMPONENT_STYLES[i], where="post", color="k",
                 label=_BODY[i])
    for ax, values, bound, unit in ((ax1, v_body, float(np.max(model.max_thrust_N)), "N"),
                                    (ax2, m, model.max_torque_Nm, "N m")):
        _draw_bound(ax, values, bound, unit)
    ax1.set_ylabel("thrust, body axes [N]")
    ax2.set_ylabel("torque, body axes [N m]")
    ax2.set_xlabel("time t [s]")
    _legend_outside(ax1)
    fig.suptitle(title or "Position and attitude control in body-fixed coordinates")
    return fig


def _legend_outside(ax: Axes, ncols: int = 3) -> None:
    """A frameless legend above the top right of ``ax``, outside the data."""
    ax.legend(ncols=ncols, loc="lower right", bbox_to_anchor=(1.0, 1.0), fontsize=8,
              frameon=False, borderaxespad=0.1)


def _draw_bound(ax: Axes, values: FloatArray, bound: float, unit: str) -> None:
    """Draw +/- bound (dotted); zoom on the data when it stays far inside the bound.

    The bound is named above the axes (left), where no line can strike it through.
    """
    for sign in (-1.0, 1.0):
        ax.axhline(sign * bound, color="0.5", lw=0.8, ls=":")
    peak = float(np.max(np.abs(values)))
    inside = peak < 0.5 * bound
    lim = 1.3 * max(peak, 1e-3 * bound) if inside else 1.1 * bound
    ax.set_ylim(-lim, lim)
    ax.grid(alpha=0.3)
    note = (f"bound ±{bound:g} {unit} (dotted)" if not inside else
            f"bound ±{bound:g} {unit}: off scale, peak {peak:.3g} {unit} = "
            f"{100.0 * peak / bound:.3g} % of it")
    ax.set_title(note, loc="left", fontsize=7, color="0.35")


def _sphere(n_u: int = 24, n_w: int = 12) -> FloatArray:
    u, w = np.mgrid[0 : 2 * np.pi : complex(0, n_u), 0 : np.pi : complex(0, n_w)]
    return np.stack([np.cos(u) * np.sin(w), np.sin(u) * np.sin(w), np.cos(w)])


def _cube(ax: Any, centre: FloatArray, half: float) -> None:
    """Equal scales on the three axes: a cube of half-width ``half`` around ``centre``."""
    for setter, c in zip((ax.set_xlim, ax.set_ylim, ax.set_zlim), centre, strict=True):
        setter(c - half, c + half)
    ax.set_box_aspect((1.0, 1.0, 1.0))
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")


def clip_to_box(points: FloatArray, lo: FloatArray, hi: FloatArray) -> FloatArray:
    """A polyline (K, 3) clipped to the box ``lo <= p <= hi``: the points outside become
    NaN (a break in the line), and where the line crosses a face the crossing point is
    inserted, so the drawn path ends on the box's faces (3-D axes do not clip their lines;
    a close-up's path would run outside its axes)."""
    inside = np.all((points >= lo) & (points <= hi), axis=1)
    out: list[FloatArray] = []
    nan = np.full(3, np.nan)
    for k in range(points.shape[0]):
        if k and inside[k] != inside[k - 1]:
            a, b = (points[k - 1], points[k]) if inside[k - 1] else (points[k], points[k - 1])
            d = b - a  # from the inside point a to the outside point b
            with np.errstate(divide="ignore", invalid="ignore"):
                steps = np.where(d > 0, (hi - a) / d, np.where(d < 0, (lo - a) / d, np.inf))
            cross = a + float(np.clip(np.min(steps), 0.0, 1.0)) * d
            out += [cross, nan] if inside[k - 1] else [nan, cross]
        out.append(points[k] if inside[k] else nan)
    return np.vstack(out) if out else points.copy()


def figure_trajectory_3d(
    model: DockingModel, sim: Resimulation, *, snapshots: int = 6, title: str = ""
) -> Figure:
    """Fig. 3: servicer path and keep-out sphere on equal axes (left), and a close-up at
    tf of the final bodies with their docking vectors d_T, d_S (right)."""
    fig = Figure(figsize=(7.0, 4.6), layout="constrained")
    ax = fig.add_subplot(1, 2, 1, projection="3d")
    zoom = fig.add_subplot(1, 2, 2, projection="3d")
    rho = sim.x[:, :3]
    sphere = _sphere()
    r_keep = model.keepout_m
    args = (sim.t[-1], model.mean_motion, model.attitude_frame)
    dT = point_lvlh(sim.xa_target[-1, 3:], model.port_target_body, *args)
    dS = point_lvlh(sim.xa_servicer[-1, 3:], model.port_servicer_body, *args)
    reach = max(r_keep, float(np.linalg.norm(rho[-1] + dS)), float(np.linalg.norm(dT)))
    half_zoom = 1.25 * reach
    for a, full in ((ax, True), (zoom, False)):
        path = rho if full else clip_to_box(rho, np.full(3, -half_zoom), np.full(3, half_zoom))
        a.plot(path[:, 0], path[:, 1], path[:, 2], color="k", lw=1.0,
               label="servicer CoM" if full else None)
        a.plot_wireframe(*(r_keep * sphere), color="0.7", lw=0.3)
        a.plot(*np.stack([np.zeros(3), dT], axis=1), "-", color="tab:red",
               lw=2.5 if not full else 1.5, label=None if full else "d_T at tf")
        a.plot(*np.stack([rho[-1], rho[-1] + dS], axis=1), "-.", color="tab:blue",
               lw=2.5 if not full else 1.5, label=None if full else "d_S at tf")
        a.scatter(*rho[-1], color="tab:blue", s=12)
        a.scatter(0.0, 0.0, 0.0, color="tab:red", s=12)
    for k in np.linspace(0, len(sim.t) - 1, snapshots).astype(int)[1:-1]:
        a = sim.t[k], model.mean_motion, model.attitude_frame
        d = point_lvlh(sim.xa_servicer[k, 3:], model.port_servicer_body, *a)
        ax.plot(*np.stack([rho[k], rho[k] + d], axis=1), color="tab:blue", lw=1.0)
    span = float(np.max(np.ptp(np.vstack([rho, np.zeros((1, 3))]), axis=0)))
    centre = 0.5 * (np.maximum(rho.max(axis=0), 0.0) + np.minimum(rho.min(axis=0), 0.0))
    _cube(ax, centre, 0.55 * max(span, 2.0 * r_keep))
    _cube(zoom, np.zeros(3), half_zoom)
    ax.set_title("trajectory (equal axes)", fontsize=9)
    zoom.set_title("close-up at tf: docking vectors", fontsize=9)
    ax.legend(loc="upper left", fontsize=7)
    zoom.legend(loc="upper left", fontsize=7)
    fig.suptitle(title or "Servicer trajectory, keep-out sphere and docking vectors at tf")
    return fig


def figure_control_comparison(
    plans: Mapping[int, tuple[FloatArray, FloatArray, FloatArray, FloatArray]],
    model: DockingModel, title: str = "",
) -> Figure:
    """Fig. 4: body-1 thrust for several grids; ``plans[N] = (t_nodes, v, xa_nodes, m)``."""
    fig = Figure(figsize=(7.0, 3.6), layout="constrained")
    ax = fig.subplots()
    markers = ("s", "o", "^", "v", "D")
    for k, (n, (t_nodes, v, xa, _m)) in enumerate(sorted(plans.items())):
        R = body_to_lvlh(xa[:-1, 3:], t_nodes[:-1], model.mean_motion, model.attitude_frame)
        v1 = np.einsum("kji,kj->ki", R, v)[:, 0]
        # line style as in the paper, plus a grey level, width and sparse markers so the
        # grids stay apart in monochrome where the curves overlap
        grey = str(round(0.55 * k / max(len(plans) - 1, 1), 2))
        ax.step(t_nodes[:-1], v1, N_STYLES.get(n, ":"), where="post", color=grey,
                lw=2.2 - 0.6 * k, label=f"N = {n}")
        ax.plot(t_nodes[:-1][k::max(len(v1) // 9, 1)], v1[k::max(len(v1) // 9, 1)],
                markers[k % len(markers)], color=grey, ms=4, mfc="white" if k % 2 else grey)
        ax.plot([], [], N_STYLES.get(n, ":"), marker=markers[k % len(markers)], color=grey,
                mfc="white" if k % 2 else grey, ms=4, label=f"N = {n} (markers)")
    ax.set_xlabel("time t [s]")
    ax.set_ylabel("thrust, body axis 1 [N]")
    ax.grid(alpha=0.3)
    handles, labels = ax.get_legend_handles_labels()
    keep = [i for i, lab in enumerate(labels) if lab.endswith("(markers)")]
    ax.legend([handles[i] for i in keep], [labels[i].replace(" (markers)", "") for i in keep],
              ncols=len(keep), loc="lower right", bbox_to_anchor=(1.0, 1.0), frameon=False,
              fontsize=8)
    fig.suptitle(title or "1-position control for different control grids")
    return fig


def figure_cost_vs_tf(
    tf_s: FloatArray, cost: FloatArray, best_tf: float, title: str = "",
    converged: NDArray[np.bool_] | None = None,
) -> Figure:
    """J*(tf) over the free-final-time search, every sample shown: the converged optima
    (dots joined in tf order, top) and the capped or abandoned samples, whose cost is no
    optimum, on their own axis below (open circles), so neither hides the other."""
    ok = np.ones(tf_s.shape, dtype=bool) if converged is None else np.asarray(converged, bool)
    two = bool(np.any(~ok))
    fig = Figure(figsize=(7.0, 5.8 if two else 3.6), layout="constrained")
    axes: list[Axes] = list(fig.subplots(2, 1, sharex=True)) if two else [fig.subplots()]
    ax = axes[0]
    order = np.argsort(tf_s[ok])
    ax.plot(tf_s[ok][order], cost[ok][order], "o-", color="k", ms=3.5, lw=1.0,
            label=f"converged ({int(ok.sum())})")
    for a in axes:
        a.axvline(best_tf, color="tab:red", ls="--", lw=1.0,
                  label=f"selected tf = {best_tf:.1f} s" if a is ax else None)
        a.grid(alpha=0.3)
    ax.set_ylabel("optimal cost J*(tf)")
    _legend_outside(ax, ncols=2)
    if two:
        bad = ~ok & np.isfinite(cost)
        axes[1].plot(tf_s[bad], cost[bad], "o", mfc="none", color="0.3", ms=5,
                     label=f"not converged: capped or abandoned ({int((~ok).sum())})")
        axes[1].plot(tf_s[ok], cost[ok], ".", color="0.65", ms=3, label="converged (again)")
        finite = cost[np.isfinite(cost)]
        if finite.size and finite.min() > 0 and finite.max() > 20 * finite.min():
            axes[1].set_yscale("log")
        axes[1].set_ylabel("cost of the sample")
        _legend_outside(axes[1], ncols=2)
    axes[-1].set_xlabel("final time tf [s]")
    fig.suptitle(title or "Optimal cost against the final time")
    return fig


def tf_search_text(tf_s: FloatArray, cost: FloatArray, converged: NDArray[np.bool_],
                   tf_min: float, tf_max: float) -> str:
    """What the converged samples of a free-final-time search show, in words, said only as
    far as the data shows it: the number of local minima of J*(tf) over the converged
    samples in tf order (several: it oscillates with the tumble; one: a single valley), and
    whether they cover ``[tf_min, tf_max]`` (s) -- no gap between converged samples, or to
    an end, wider than twice the median spacing of all samples.  Only then is the selected
    tf called the best over the range; otherwise the uncovered stretch is named."""
    tf = np.asarray(tf_s, dtype=float)
    ok = np.asarray(converged, dtype=bool) & np.isfinite(cost)
    order = np.argsort(tf[ok])
    t, j = tf[ok][order], np.asarray(cost, dtype=float)[ok][order]
    if t.size == 0:
        return "No sample converged: J*(tf) is not known anywhere on the range. "
    interior = int(np.sum((j[1:-1] < j[:-2]) & (j[1:-1] < j[2:]))) if t.size > 2 else 0
    ends = int(t.size > 1 and j[0] < j[1]) + int(t.size > 1 and j[-1] < j[-2])
    if interior >= 2:
        shape = (f"J*(tf) has {interior} interior local minima over the converged samples: "
                 "it oscillates with the target's tumble, hence the sweep. ")
    elif interior == 1:
        k = 1 + int(np.flatnonzero((j[1:-1] < j[:-2]) & (j[1:-1] < j[2:]))[0])
        shape = (f"The converged samples show one valley (a single interior minimum near "
                 f"tf = {t[k]:.4g} s" + (", and a lower value at an end" if ends else "")
                 + "); no oscillation is resolved at this sampling. ")
    else:
        shape = ("J*(tf) is monotonic over the converged samples: the minimum is at an end "
                 "of the converged stretch. ")
    spacing = float(np.median(np.diff(np.sort(tf)))) if tf.size > 1 else tf_max - tf_min
    edges = np.r_[tf_min, t, tf_max]
    gaps = np.diff(edges)
    widest = int(np.argmax(gaps))
    if gaps[widest] <= 2.0 * spacing + 1e-9:
        cover = (f"The converged samples cover [{tf_min:g}, {tf_max:g}] s, so the selected tf "
                 "is the best over the range to the sweep's resolution. ")
    else:
        n_out = int(np.sum(~ok & (tf >= edges[widest]) & (tf <= edges[widest + 1])))
        cover = (f"No converged sample in [{edges[widest]:.4g}, {edges[widest + 1]:.4g}] s "
                 f"({n_out} unconverged there): the selected tf is the best of the converged "
                 "samples, not shown to be the best over the whole range. ")
    return shape + cover
