"""The views an engineer looks for first, shared by the plan and run reports (issue 32):
range and closing speed against time, 2-D projections with the keep-out circle, and the
full relative attitude before contact (roll about the port axis included) with both bodies'
rates.  Each takes a :class:`~mpc_docking.guidance.verify.Resimulation`-shaped trajectory
(a plan's re-simulation, a run's logged truth) and the docking model; nothing re-runs.

Quaternions are scalar-last (scipy's ``Rotation``), body to the attitude reference frame;
rates ``w`` in body axes (rad/s), both bodies in the same reference frame, so the relative
attitude ``R_rel = R_T^T R_S`` (servicer body axes seen in the target's body axes) does not
depend on it.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, NamedTuple, Protocol, cast

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from mpc_docking.guidance.docking import docking_point_errors
from mpc_docking.models.frames import AttitudeFrame, lvlh_from_reference
from mpc_docking.models.ports import PortFrame, relative_port_attitudes
from mpc_docking.report.builder import ReportBuilder
from mpc_docking.report.figures import fixed_layout, legend_above

if TYPE_CHECKING:
    from mpc_docking.guidance.docking import DockingModel

FloatArray = NDArray[np.float64]

__all__ = [
    "add_geometry_views",
    "closing_speed",
    "figure_port_frame_approach",
    "figure_projections",
    "figure_range_closing",
    "figure_relative_attitude",
    "label_marks",
    "port_frame_offsets",
    "port_roll_deg",
]


class DockingModelLike(Protocol):
    """The docking model's geometry the views need (m, body axes; the LVLH's mean motion,
    rad/s, and the attitude reference frame)."""

    @property
    def keepout_m(self) -> float: ...
    @property
    def mean_motion(self) -> float: ...
    @property
    def attitude_frame(self) -> AttitudeFrame: ...
    @property
    def port_servicer_body(self) -> FloatArray: ...
    @property
    def port_target_body(self) -> FloatArray: ...
    @property
    def ports(self) -> tuple[PortFrame, PortFrame]: ...
    @property
    def roll_offset_rad(self) -> float: ...


class Trajectory(Protocol):
    """What the views read: times (s), LVLH state [rho, rho_dot] (K, 6), both bodies'
    attitude states [w (rad/s, body), q (scalar-last)] (K, 7)."""

    @property
    def t(self) -> FloatArray: ...
    @property
    def x(self) -> FloatArray: ...
    @property
    def xa_servicer(self) -> FloatArray: ...
    @property
    def xa_target(self) -> FloatArray: ...


def closing_speed(rho: FloatArray, rho_dot: FloatArray) -> FloatArray:
    """Closing speed ``-d|rho|/dt = -(rho . rho_dot) / |rho|`` (m/s; positive when closing)."""
    r = np.linalg.norm(rho, axis=1)
    out: FloatArray = -np.einsum("ki,ki->k", rho, rho_dot) / np.maximum(r, 1e-12)
    return out


def _time_marks(t: FloatArray, count: int = 6) -> NDArray[np.intp]:
    """Indices of about ``count`` evenly spaced instants (ends included)."""
    return np.unique(np.searchsorted(t, np.linspace(t[0], t[-1], count)).clip(0, t.size - 1))


def _label_is_bad(p: FloatArray, n: FloatArray, span: float, radius: float,
                  box: tuple[FloatArray, FloatArray] | None) -> bool:
    """Whether a label's extent from ``p`` along ``n`` (about a tenth of ``span``, data
    units: a 6 pt label on a panel a few inches wide) crosses the circle of ``radius`` about
    the origin, runs into the target's centre mark, or leaves the box ``(lo, hi)`` of what
    the panel shows (it would run over the axes' edge)."""
    pts = p[:, None] + n[:, None] * (np.linspace(0.02, 0.1, 5) * span)
    pad = 0.02 * span
    outside = box is not None and bool(np.any(pts < box[0][:, None] - pad)
                                       or np.any(pts > box[1][:, None] + pad))
    dist = np.hypot(*pts)
    crosses = radius > 0.0 and float(np.min(np.abs(dist - radius))) < 0.02 * span
    return outside or crosses or float(np.min(dist)) < 0.04 * span


def label_marks(ax: Axes, path: FloatArray, marks: NDArray[np.intp], texts: list[str], *,
                span: float, offset_pt: float = 5.0, min_gap: float = 0.05,
                circle_m: float = 0.0,
                view: tuple[FloatArray, FloatArray] | None = None) -> list[int]:
    """Time labels at the points ``path[marks]`` of a 2-D path (K, 2), each offset across
    the path (along its normal, to the side away from the origin, the target's centre, or
    the other side when that one keeps the label off the keep-out circle of radius
    ``circle_m`` and inside the panel), so no label sits on the line it names; a mark
    closer than ``min_gap`` x ``span`` (data units, equal axes) to one already labelled
    keeps its dot but no label; ``view``: the panel's ``(lo, hi)`` corners when its limits
    are set (a zoom), for labels that would run over its edge.  Returns the labelled
    marks."""
    done: list[int] = []
    last = path.shape[0] - 1
    box = view
    for k, text in zip(marks, texts, strict=True):
        k = int(k)
        if any(np.hypot(*(path[k] - path[j])) < min_gap * span for j in done):
            continue
        d = path[min(k + 1, last)] - path[max(k - 1, 0)]
        n = np.array([-d[1], d[0]])
        size = float(np.hypot(*n))
        n = n / size if size > 0 else np.array([0.0, 1.0])
        if float(n @ path[k]) < 0.0:  # away from the target's centre
            n = -n
        if (_label_is_bad(path[k], n, span, circle_m, box)
                and not _label_is_bad(path[k], -n, span, circle_m, box)):
            n = -n  # off the circle and inside the panel on the other side
        ax.annotate(text, (float(path[k, 0]), float(path[k, 1])), fontsize=6, color="0.3",
                    xytext=(offset_pt * n[0], offset_pt * n[1]), textcoords="offset points",
                    ha="left" if n[0] > 0.35 else "right" if n[0] < -0.35 else "center",
                    va="bottom" if n[1] > 0.35 else "top" if n[1] < -0.35 else "center")
        done.append(k)
    return done


def figure_range_closing(traj: Trajectory, keepout_m: float, *, t_dock_s: float) -> Figure:
    """Range |rho| (m, log axis, the keep-out radius drawn) and closing speed (m/s)."""
    fig = Figure(figsize=(7.0, 6.0))
    ax1, ax2 = fig.subplots(2, 1, sharex=True)
    r = np.linalg.norm(traj.x[:, :3], axis=1)
    v = closing_speed(traj.x[:, :3], traj.x[:, 3:6])
    ax1.plot(traj.t, r, "-", color="k", lw=1.2, label=f"range |rho| (end {r[-1]:.4g} m)")
    if keepout_m > 0:
        ax1.axhline(keepout_m, color="tab:red", lw=0.8,
                    label=f"keep-out r_S + r_T = {keepout_m:g} m")
    ax1.set_yscale("log")
    ax1.set_ylabel("range |rho| [m]")
    ax2.plot(traj.t, v, "-", color="k", lw=1.2,
             label=f"closing speed (end {v[-1]:.3g} m/s, max {np.max(v):.3g} m/s)")
    ax2.axhline(0.0, color="0.5", lw=0.6)
    ax2.set_ylabel("closing speed -d|rho|/dt [m/s]")
    ax2.set_xlabel("time t [s]")
    for ax in (ax1, ax2):
        ax.axvline(t_dock_s, color="tab:blue", ls="--", lw=0.8)
        ax.grid(alpha=0.3)
        legend_above(ax, ncols=2)
    fixed_layout(fig)
    return fig


def figure_projections(traj: Trajectory, keepout_m: float) -> Figure:
    """The path in the three LVLH coordinate planes (m, equal axes) with the keep-out
    circle (the sphere's section through the target's centre, which is its largest),
    the start, the end and time marks: the clearance the 3-D view cannot show."""
    fig = Figure(figsize=(7.0, 8.6))
    axes = fig.subplots(2, 2)
    rho = traj.x[:, :3]
    marks = _time_marks(traj.t)
    names = ("x", "y", "z")
    for ax, (i, j) in zip(axes.flat, ((0, 1), (0, 2), (1, 2)), strict=False):
        ax.plot(rho[:, i], rho[:, j], "-", color="k", lw=1.0, label="path")
        ax.plot(rho[0, i], rho[0, j], "o", color="tab:green", ms=6, label="start")
        ax.plot(rho[-1, i], rho[-1, j], "s", color="tab:blue", ms=5, label="end")
        inner = marks[1:-1]
        ax.plot(rho[inner, i], rho[inner, j], ".", color="0.3", ms=5)
        plane = rho[:, [i, j]]
        span = max(float(np.max(np.ptp(plane, axis=0))), 2.0 * keepout_m)
        label_marks(ax, plane, inner, [f"{traj.t[k]:.0f} s" for k in inner], span=span,
                    circle_m=keepout_m)
        if keepout_m > 0:
            a = np.linspace(0.0, 2.0 * np.pi, 200)
            ax.plot(keepout_m * np.cos(a), keepout_m * np.sin(a), "-", color="tab:red", lw=0.9,
                    label="keep-out")
        ax.plot(0.0, 0.0, "+", color="tab:red", ms=8)
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_xlabel(f"{names[i]} LVLH [m]")
        ax.set_ylabel(f"{names[j]} LVLH [m]")
        ax.grid(alpha=0.3)
    legend_above(axes.flat[0], ncols=2)
    # the last panel: the end of the approach, zoomed on the end point (half a keep-out
    # radius either side), in the plane where the path spreads most, the last 60 s marked
    ax = axes.flat[3]
    spread = np.ptp(rho, axis=0)
    i, j = sorted(int(k) for k in np.argsort(spread)[-2:])
    half = 0.5 * max(keepout_m, 1e-3)
    end = rho[-1]
    if keepout_m > 0:
        a = np.linspace(0.0, 2.0 * np.pi, 720)
        ax.plot(keepout_m * np.cos(a), keepout_m * np.sin(a), "-", color="tab:red", lw=0.9,
                label="keep-out")
    ax.plot(rho[:, i], rho[:, j], ".-", color="k", lw=0.8, ms=2, label="path")
    last = traj.t >= traj.t[-1] - 60.0
    zoom_marks = np.flatnonzero(last)[:: max(1, int(last.sum()) // 6)]
    label_marks(ax, rho[:, [i, j]], zoom_marks, [f"{traj.t[k]:.0f} s" for k in zoom_marks],
                span=2.0 * half, offset_pt=6.0, circle_m=keepout_m,
                view=(end[[i, j]] - half, end[[i, j]] + half))
    ax.plot(end[i], end[j], "s", color="tab:blue", ms=5, label="end")
    ax.set_xlim(end[i] - half, end[i] + half)
    ax.set_ylim(end[j] - half, end[j] + half)
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel(f"{names[i]} LVLH [m] (zoom on the end)")
    ax.set_ylabel(f"{names[j]} LVLH [m]")
    ax.grid(alpha=0.3)
    # a grid: the gaps hold the upper row's tick labels and x label, the right column's y
    # tick labels and label (inches on the page, see fixed_layout)
    fixed_layout(fig, hspace_in=0.75, wspace_in=0.9, top_in=0.55)
    return fig


def port_roll_deg(q_servicer: FloatArray, q_target: FloatArray,
                  ports: tuple[PortFrame, PortFrame],
                  roll_offset_rad: float = 0.0) -> tuple[FloatArray, FloatArray]:
    """Port misalignment and roll about the port axis, deg, shape (K,) each, of the
    scenario's port frames (:func:`~mpc_docking.models.ports.relative_port_attitude`, the
    capture criterion's own): the angle between the servicer's port axis and the reversed
    target port axis (0 when the ports face each other), and the signed roll of the
    servicer's clocking from the mated one about that axis."""
    R_S = Rotation.from_quat(q_servicer).as_matrix()
    R_T = Rotation.from_quat(q_target).as_matrix()
    mis, roll = relative_port_attitudes(R_S, R_T, *ports, roll_offset_rad)
    return np.degrees(mis), np.degrees(roll)


def figure_relative_attitude(traj: Trajectory, model: DockingModelLike, *, t_contact_s: float,
                             window_s: float = 60.0) -> Figure:
    """The full relative attitude over the last ``window_s`` seconds before contact (s):
    port misalignment and roll about the port axis (deg), the relative angular velocity
    ``R_rel w_S - w_T`` in target body axes (deg/s), and both bodies' rates |w| (deg/s)."""
    t = traj.t
    keep = t >= t_contact_s - window_s
    if int(keep.sum()) < 2:
        keep = np.ones_like(t, dtype=bool)
    qS, qT = traj.xa_servicer[keep, 3:], traj.xa_target[keep, 3:]
    wS, wT = traj.xa_servicer[keep, :3], traj.xa_target[keep, :3]
    mis, roll = port_roll_deg(qS, qT, model.ports, model.roll_offset_rad)
    R_S = Rotation.from_quat(qS).as_matrix()
    R_T = Rotation.from_quat(qT).as_matrix()
    R_rel = np.einsum("kji,kjl->kil", R_T, R_S)
    w_rel = np.degrees(np.einsum("kij,kj->ki", R_rel, wS) - wT)
    tk = t[keep]
    fig = Figure(figsize=(7.0, 8.4))
    ax1, ax2, ax3, ax4 = fig.subplots(4, 1, sharex=True)
    ax1.plot(tk, mis, "-", color="k", lw=1.2,
             label=f"port misalignment (end {mis[-1]:.3g} deg)")
    ax1.set_ylabel("misalignment [deg]")
    ax2.plot(tk, roll, "-", color="k", lw=1.2,
             label=f"roll about the port axis (end {roll[-1]:.3g} deg)")
    ax2.set_ylabel("roll [deg]")
    styles = ("--", "-.", "-")
    for i in range(3):
        ax3.plot(tk, w_rel[:, i], styles[i], color="k", lw=1.0, label=f"axis {i + 1}")
    ax3.set_ylabel("relative rate, target axes [deg/s]")
    ax4.plot(tk, np.degrees(np.linalg.norm(wS, axis=1)), "-", color="tab:blue", lw=1.2,
             label="servicer |w_S|")
    ax4.plot(tk, np.degrees(np.linalg.norm(wT, axis=1)), "--", color="tab:red", lw=1.2,
             label="target |w_T|")
    ax4.set_ylabel("body rate |w| [deg/s]")
    ax4.set_xlabel("time t [s]")
    for ax in (ax1, ax2, ax3, ax4):
        ax.axvline(t_contact_s, color="tab:blue", ls="--", lw=0.8)
        ax.grid(alpha=0.3)
        legend_above(ax, ncols=3)
    fixed_layout(fig)
    return fig


class PortFrameOffsets(NamedTuple):
    """The approach seen in the target's port frame (axis ``a = d_T / |d_T|``, outward from
    the target; target body axes): times (s); the docking-point error (servicer's minus
    target's, the capture criterion's) along ``a`` (axial, positive outside the port) and
    its norm across it (lateral), m; the docking velocity error (seen in LVLH, the capture
    criterion's) resolved the same way, m/s; the servicer's centre, axial and lateral, m
    (the corridor's cone has its apex at the target's centre)."""

    t: FloatArray
    axial_m: FloatArray
    lateral_m: FloatArray
    axial_rate_mps: FloatArray
    lateral_rate_mps: FloatArray
    centre_axial_m: FloatArray
    centre_lateral_m: FloatArray


def port_frame_offsets(traj: Trajectory, model: DockingModelLike) -> PortFrameOffsets:
    """:class:`PortFrameOffsets` of ``traj``: the docking-point errors ``e_p = rho + C R_S
    d_S - C R_T d_T`` and ``e_v`` (its rate seen in LVLH) of the capture criteria, resolved
    in the target's body axes by ``(C R_T)^T`` and split along and across the port axis."""
    t = np.asarray(traj.t, dtype=float)
    # the capture criteria's own function (it reads only the four fields of the protocol)
    e_p, e_v = docking_point_errors(cast("DockingModel", model), t, traj.x,
                                    traj.xa_servicer, traj.xa_target)
    qT = traj.xa_target[:, 3:]
    CR = lvlh_from_reference(t, model.mean_motion, model.attitude_frame) @ \
        Rotation.from_quat(qT).as_matrix()  # target body -> LVLH
    a = model.ports[1].axis_body

    def split(v_lvlh: FloatArray) -> tuple[FloatArray, FloatArray]:
        v = np.einsum("kji,kj->ki", CR, v_lvlh)
        along = v @ a
        return along, np.linalg.norm(v - np.outer(along, a), axis=1)

    axial, lateral = split(e_p)
    axial_rate, lateral_rate = split(e_v)
    c_axial, c_lateral = split(traj.x[:, :3])
    return PortFrameOffsets(t, axial, lateral, axial_rate, lateral_rate, c_axial, c_lateral)


def figure_port_frame_approach(
    traj: Trajectory, model: DockingModelLike, *, t_contact_s: float,
    position_tol_m: float, velocity_tol_mps: float,
    corridor_half_angle_deg: float | None = None, window_s: float = 60.0,
) -> Figure:
    """The last ``window_s`` seconds before contact in the target's port frame
    (:func:`port_frame_offsets`): the docking points' axial and lateral offsets (m,
    logarithmic, with the capture position tolerance), their rates (m/s, with the velocity
    tolerance), and the side view lateral against axial of the servicer's centre and
    docking point, with the keep-out circle and, when the run flew one, the corridor's
    cone."""
    off = port_frame_offsets(traj, model)
    keep = off.t >= t_contact_s - window_s
    if int(keep.sum()) < 2:
        keep = np.ones_like(off.t, dtype=bool)
    tk = off.t[keep]
    fig = Figure(figsize=(7.0, 9.0))
    ax1, ax2, ax3 = fig.subplots(3, 1)
    tiny = 1e-12
    ax1.semilogy(tk, np.maximum(np.abs(off.axial_m[keep]), tiny), "-", color="k", lw=1.2,
                 label=f"|axial| (signed at the end: {off.axial_m[keep][-1]:+.3g} m)")
    ax1.semilogy(tk, np.maximum(off.lateral_m[keep], tiny), "-.", color="tab:orange", lw=1.2,
                 label=f"lateral (end {off.lateral_m[keep][-1]:.3g} m)")
    ax1.axhline(position_tol_m, color="k", ls=":", lw=1.0,
                label=f"position tolerance {position_tol_m:g} m")
    ax1.set_ylabel("docking-point offset [m]")
    ax2.semilogy(tk, np.maximum(np.abs(off.axial_rate_mps[keep]), tiny), "-", color="k",
                 lw=1.2,
                 label=f"|axial| (signed at the end: {off.axial_rate_mps[keep][-1]:+.3g} m/s)")
    ax2.semilogy(tk, np.maximum(off.lateral_rate_mps[keep], tiny), "-.", color="tab:orange",
                 lw=1.2, label=f"lateral (end {off.lateral_rate_mps[keep][-1]:.3g} m/s)")
    ax2.axhline(velocity_tol_mps, color="k", ls=":", lw=1.0,
                label=f"velocity tolerance {velocity_tol_mps:g} m/s")
    ax2.set_ylabel("docking velocity error [m/s]")
    ax2.set_xlabel("time t [s]")
    for ax in (ax1, ax2):
        ax.axvline(t_contact_s, color="tab:blue", ls="--", lw=0.8)
        ax.grid(alpha=0.3, which="both")
        legend_above(ax, ncols=3)
    ca, cl = off.centre_axial_m[keep], off.centre_lateral_m[keep]
    # the target port's point along its axis (|d_T| for a radial port)
    port_axial = float(np.asarray(model.port_target_body) @ model.ports[1].axis_body)
    ax3.plot(ca, cl, "-", color="k", lw=1.4, label="servicer centre", zorder=4)
    ax3.plot(port_axial + off.axial_m[keep], off.lateral_m[keep], "-.", color="tab:orange",
             lw=1.2, label="servicer docking point", zorder=4)
    ax3.plot([port_axial], [0.0], "o", color="tab:red", ms=5, label="target port")
    r = model.keepout_m
    phi = np.linspace(0.0, np.pi, 181)
    ax3.plot(r * np.cos(phi), r * np.sin(phi), "-", color="tab:red", lw=1.0,
             label=f"keep-out r = {r:g} m")
    top = float(max(np.max(cl), np.max(off.lateral_m[keep]), 0.1 * r)) * 1.3
    right = float(max(np.max(ca), port_axial + np.max(off.axial_m[keep]), r)) * 1.1
    if corridor_half_angle_deg is not None:
        tan = float(np.tan(np.radians(corridor_half_angle_deg)))
        ax3.plot([0.0, right], [0.0, right * tan], ":", color="tab:green", lw=1.2,
                 label=f"corridor cone {corridor_half_angle_deg:g} deg")
    ax3.set_xlim(min(0.0, float(np.min(ca))), right)
    ax3.set_ylim(0.0, top)
    ax3.set_aspect("equal", adjustable="box")  # the keep-out circle stays a circle
    ax3.set_xlabel("axial, along the target's port axis [m]")
    ax3.set_ylabel("lateral [m]")
    ax3.grid(alpha=0.3)
    # beside the equal-aspect axes (their free room): inside it sat on the path and the
    # circle, above on the middle panel's time label
    ax3.legend(loc="center left", bbox_to_anchor=(1.04, 0.5), fontsize=7, frameon=False)
    fixed_layout(fig, hspace_in=0.6)
    return fig


def add_geometry_views(b: ReportBuilder, traj: Trajectory, model: DockingModelLike, *,
                       t_dock_s: float, t_contact_s: float, first: int, prefix: str,
                       source: str, position_tol_m: float, velocity_tol_mps: float,
                       corridor_half_angle_deg: float | None = None) -> None:
    """The four pages of these views, numbered ``{prefix}.{first}`` on (one helper for
    the plan and run reports)."""
    r = model.keepout_m
    b.figure_page(f"{prefix}.{first} Range and closing speed",
                  figure_range_closing(traj, r, t_dock_s=t_dock_s),
                  f"Range |rho| of the servicer's centre from the target's (logarithmic, m) with "
                  f"the keep-out radius r_S + r_T = {r:g} m (red), and the closing speed "
                  "-d|rho|/dt = -(rho . rho_dot) / |rho| (m/s, positive when closing), from "
                  f"{source}; the blue dashed line is the scheduled docking time.")
    b.figure_page(f"{prefix}.{first + 1} Projections in LVLH",
                  figure_projections(traj, r),
                  "The path in the LVLH x-y, x-z and y-z planes (equal axes, m) with the "
                  "keep-out circle (red: the sphere's section through the target's centre, its "
                  "largest, so a path outside the circle in one plane may still be inside the "
                  "sphere; the margin pages give |rho|), the start (green), the end (blue) "
                  "and time marks; the last panel zooms on the end of the approach (half a "
                  "keep-out radius either side of the end point, the last 60 s marked). "
                  f"From {source}.")
    b.figure_page(f"{prefix}.{first + 2} Relative attitude before contact",
                  figure_relative_attitude(traj, model, t_contact_s=t_contact_s),
                  "The last 60 s before contact (blue dashed). From the top: the port "
                  "misalignment (deg, the servicer's port axis against the reversed target "
                  "port axis); the roll about the port axis (deg: the signed angle of the "
                  "servicer's clocking (its port frame's up-vector) from the mated one about "
                  "the port axis -- a capture criterion of synchronized docking, with the "
                  "misalignment; what a port mechanism must accept); the relative angular "
                  "velocity R_T^T R_S w_S - w_T in target body axes (deg/s; axis 1 dashed, "
                  "2 dash-dotted, 3 solid); both "
                  f"bodies' rates |w| (deg/s). From {source}.")
    cone = ("the corridor's cone (green dotted, apex at the target's centre, the run's "
            f"{corridor_half_angle_deg:g} deg half-angle)" if corridor_half_angle_deg
            is not None else "no corridor (this job has none)")
    b.figure_page(f"{prefix}.{first + 3} Approach in the target's port frame",
                  figure_port_frame_approach(
                      traj, model, t_contact_s=t_contact_s, position_tol_m=position_tol_m,
                      velocity_tol_mps=velocity_tol_mps,
                      corridor_half_angle_deg=corridor_half_angle_deg),
                  "The last 60 s before contact (blue dashed) in the target's port frame (axis "
                  "d_T / |d_T|, outward; target body axes). Top (logarithmic): the servicer's "
                  "docking point minus the target's, e = (C R_T)^T (rho + C R_S d_S - C R_T d_T), "
                  "along the port axis (axial, signed at the end: + outside the port) and "
                  "across it (lateral, orange dash-dotted), with the capture position "
                  "tolerance (dotted, on "
                  "|e|). Middle: the docking velocity error of the capture criterion (seen in "
                  "LVLH) resolved the same way, with the velocity tolerance. Bottom: side "
                  "view at equal scale, lateral against axial, of the servicer's centre "
                  "(black) and docking "
                  "point (orange dash-dotted) with the target's port "
                  f"(red dot), the keep-out circle (red) and {cone}. From {source}.")
