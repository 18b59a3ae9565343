"""Paper-style figures of a docking plan (Michael et al. 2013, Figs. 1-4), matplotlib only.

Line styles follow the paper so the figures can be held beside it: components x / 1 dashed,
y / 2 dash-dotted, z / 3 solid; Fig. 4 compares N = 50 (dashed), 210 (dash-dotted) and
420 (solid).  Functions return :class:`~matplotlib.figure.Figure` objects and compute
nothing but what they draw.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from numpy.typing import NDArray

from mpc_docking.docking import DockingModel, docking_point_errors
from mpc_docking.models.frames import body_to_lvlh, point_lvlh
from mpc_docking.verify import Resimulation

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
    ax1.legend(ncols=3, loc="upper right")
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
    for ax, values, bound, unit in ((ax1, v_body, model.max_thrust_N, "N"),
                                    (ax2, m, model.max_torque_Nm, "N m")):
        _draw_bound(ax, values, bound, unit)
    ax1.set_ylabel("thrust, body axes [N]")
    ax2.set_ylabel("torque, body axes [N m]")
    ax2.set_xlabel("time t [s]")
    ax1.legend(ncols=3, loc="upper right")
    fig.suptitle(title or "Position and attitude control in body-fixed coordinates")
    return fig


def _draw_bound(ax: Axes, values: FloatArray, bound: float, unit: str) -> None:
    """Draw +/- bound (dotted); zoom on the data when it stays far inside the bound."""
    for sign in (-1.0, 1.0):
        ax.axhline(sign * bound, color="0.5", lw=0.8, ls=":")
    peak = float(np.max(np.abs(values)))
    inside = peak < 0.5 * bound
    lim = 1.3 * max(peak, 1e-3 * bound) if inside else 1.1 * bound
    ax.set_ylim(-lim, lim)
    ax.grid(alpha=0.3)
    note = f"bound +/-{bound:g} {unit}" + (" (off scale: controls interior)" if inside else "")
    ax.text(0.01, 0.02, note, transform=ax.transAxes, fontsize=7, color="0.4")


def figure_trajectory_3d(
    model: DockingModel, sim: Resimulation, *, snapshots: int = 6, title: str = ""
) -> Figure:
    """Fig. 3: servicer path, keep-out sphere, final bodies and docking vectors at tf."""
    fig = Figure(figsize=(7.0, 6.5), layout="constrained")
    ax = fig.add_subplot(projection="3d")
    rho = sim.x[:, :3]
    ax.plot(rho[:, 0], rho[:, 1], rho[:, 2], color="k", lw=1.2, label="servicer CoM")
    u, w = np.mgrid[0 : 2 * np.pi : 30j, 0 : np.pi : 15j]
    sphere = np.stack([np.cos(u) * np.sin(w), np.sin(u) * np.sin(w), np.cos(w)])
    r_keep = model.keepout_m
    ax.plot_wireframe(*(r_keep * sphere), color="0.75", lw=0.4)
    args = (sim.t[-1], model.mean_motion, model.attitude_frame)
    r_body = 0.5 * r_keep
    ax.plot_surface(*(r_body * sphere), color="tab:red", alpha=0.25, lw=0)
    ax.plot_surface(*(r_body * sphere + rho[-1][:, None, None]), color="tab:blue", alpha=0.25,
                    lw=0)
    dT = point_lvlh(sim.xa_target[-1, 3:], model.port_target_body, *args)
    dS = point_lvlh(sim.xa_servicer[-1, 3:], model.port_servicer_body, *args)
    ax.plot(*np.stack([np.zeros(3), dT], axis=1), "-", color="tab:red", lw=2.0, label="d_T at tf")
    ax.plot(*np.stack([rho[-1], rho[-1] + dS], axis=1), "-.", color="tab:blue", lw=2.0,
            label="d_S at tf")
    for k in np.linspace(0, len(sim.t) - 1, snapshots).astype(int)[1:-1]:
        ax.plot_surface(*(0.25 * r_keep * sphere + rho[k][:, None, None]), color="tab:blue",
                        alpha=0.15, lw=0)
        a = sim.t[k], model.mean_motion, model.attitude_frame
        d = point_lvlh(sim.xa_servicer[k, 3:], model.port_servicer_body, *a)
        ax.plot(*np.stack([rho[k], rho[k] + d], axis=1), color="tab:blue", lw=1.0)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    span = np.max(np.ptp(np.vstack([rho, np.zeros((1, 3))]), axis=0))
    centre = 0.5 * (rho.max(axis=0) + np.minimum(rho.min(axis=0), 0.0))
    for setter, c in zip((ax.set_xlim, ax.set_ylim, ax.set_zlim), centre, strict=True):
        setter(c - 0.55 * span, c + 0.55 * span)
    ax.legend(loc="upper left")
    ax.set_title(title or "Servicer trajectory, keep-out sphere and docking vectors at tf")
    return fig


def figure_control_comparison(
    plans: Mapping[int, tuple[FloatArray, FloatArray, FloatArray, FloatArray]],
    model: DockingModel, title: str = "",
) -> Figure:
    """Fig. 4: body-1 thrust for several grids; ``plans[N] = (t_nodes, v, xa_nodes, m)``."""
    fig = Figure(figsize=(7.0, 3.6), layout="constrained")
    ax = fig.subplots()
    for n, (t_nodes, v, xa, _m) in sorted(plans.items()):
        R = body_to_lvlh(xa[:-1, 3:], t_nodes[:-1], model.mean_motion, model.attitude_frame)
        v1 = np.einsum("kji,kj->ki", R, v)[:, 0]
        ax.step(t_nodes[:-1], v1, N_STYLES.get(n, ":"), where="post", color="k", label=f"N = {n}")
    ax.set_xlabel("time t [s]")
    ax.set_ylabel("thrust, body axis 1 [N]")
    ax.grid(alpha=0.3)
    ax.legend()
    ax.set_title(title or "1-position control for different control grids")
    return fig


def figure_cost_vs_tf(
    tf_s: FloatArray, cost: FloatArray, best_tf: float, title: str = "",
    converged: NDArray[np.bool_] | None = None,
) -> Figure:
    """J*(tf) over the free-final-time search, with the selected tf marked; samples that did
    not converge (``converged`` False) as open circles, off the line."""
    fig = Figure(figsize=(7.0, 3.6), layout="constrained")
    ax = fig.subplots()
    ok = np.ones(tf_s.shape, dtype=bool) if converged is None else np.asarray(converged, bool)
    order = np.argsort(tf_s[ok])
    ax.plot(tf_s[ok][order], cost[ok][order], "o-", color="k", ms=3, label="converged")
    if not np.all(ok):
        ax.plot(tf_s[~ok], cost[~ok], "o", mfc="none", color="0.4", ms=5,
                label="not converged (capped or abandoned)")
    ax.axvline(best_tf, color="tab:red", ls="--", lw=1.0, label=f"selected tf = {best_tf:.1f} s")
    ax.set_xlabel("final time tf [s]")
    ax.set_ylabel("optimal cost J*(tf)")
    ax.grid(alpha=0.3)
    ax.legend()
    ax.set_title(title or "Optimal cost against the final time")
    return fig
