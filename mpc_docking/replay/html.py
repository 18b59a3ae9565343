"""The interactive replay: one self-contained HTML file (plotly, plotly.js embedded).

Left, the 3-D scene in the target's LVLH frame centred on the target CoM (equal scales):
the translucent keep-out sphere, the servicer's CoM path (dotted: all of it; solid: flown
so far), the target port's path, both bodies as boxes at their attitude with their port
frames (mast from the CoM to the docking point, port-axis arrow in the body's colour,
clocking "up" arrow in green; :mod:`mpc_docking.replay.scene`), the events and the capture
point.  Right, range and docking-point distance (log scale, with the keep-out radius and
the position tolerance) and the closing speed against time, a cursor at the frame's time
and the capture marked.  A readout per frame: t, range, closing speed, docking-point
error, port misalignment, clocking.  A slider and play / pause step through the frames;
two buttons switch between the whole approach and a close-up of the target.

Size: plotly.js is about 4.7 MB of the file; the frames add about 2-3 kB each (float32,
base64), so the states are subsampled to at most :data:`MAX_FRAMES` evenly spaced ones
(always with the first, the last and the capture state: :meth:`ReplayScene.frame_indices`)
-- about 5.5 MB for the 211 states of the default run.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from mpc_docking.replay.scene import (
    BOX_TRIANGLES,
    MINUS,
    NDASH,
    PORT_ARROW_M,
    RHO,
    UP_ARROW_M,
    ReplayEvent,
    ReplayScene,
    Snapshot,
    scene_bounds,
)

MAX_FRAMES = 300
"""Default largest number of animation frames of the HTML replay."""

SERVICER_COLOUR = "#1f5fbf"
TARGET_COLOUR = "#c0392b"
UP_COLOUR = "#1e9e3a"
CAPTURE_COLOUR = "#e6a100"
CONE_M = 0.16
"""Length of the arrow heads, m."""
EYE = {"x": 0.95, "y": -1.1, "z": 0.55}
"""The camera of the whole approach (plotly's scene units: the scene box is about 1 wide)."""
EVENT_STYLE = {"initial_plan": ("circle", "#555555"), "reschedule": ("diamond", "#7f7f7f"),
               "replan": ("diamond", "#7f7f7f"), "fault": ("diamond", "#ff7f0e"),
               "not_dockable": ("x", "#8c564b"), "safe_hold": ("square", "#9467bd"),
               "collision": ("x", "#000000")}
"""Marker symbol and colour of each event kind (capture: :data:`CAPTURE_COLOUR`)."""


def _f32(a: NDArray[Any]) -> NDArray[np.float32]:
    return np.asarray(a, dtype=np.float32)


def fmt_length(value: float) -> str:
    """A length with a unit that keeps 3 significant digits readable (m, mm, um)."""
    if not math.isfinite(value):
        return "—"
    a = abs(value)
    if a >= 0.1:
        return f"{value:.3f} m"
    if a >= 1e-4:
        return f"{1e3 * value:.3g} mm"
    return f"{1e6 * value:.3g} µm"


def readout_text(scene: ReplayScene, snap: Snapshot, i: int, html: bool = True) -> str:
    """The readout of instant ``i`` of ``snap`` (lines joined by ``<br>``, or newlines)."""
    t = float(snap.t_s[i])
    cap = scene.t_capture_s
    lines = [f"t = {t:.1f} s" + (f"   (capture at {cap:g} s)" if cap is not None else ""),
             f"range |{RHO}| (CoM{NDASH}CoM)          {snap.range_m[i]:.3f} m",
             f"closing speed {MINUS}d|{RHO}|/dt       {1e3 * snap.closing_speed_mps[i]:+.2f} mm/s",
             f"docking-point error |e_p|    {fmt_length(float(snap.docking_error_m[i]))}"
             f"   (tol {fmt_length(scene.position_tol_m)})",
             f"port misalignment            {snap.attitude_error_deg[i]:.3g}°"
             f"   (tol {scene.attitude_tol_deg:g}°)",
             f"roll (clocking) {snap.clocking_deg[i]:+.1f}°"]
    if cap is not None and t >= cap - 1e-9:
        lines.append(f"CAPTURED at t = {cap:g} s: {scene.status}")
    elif i == len(snap) - 1:
        lines.append(f"end of run: {scene.status}")
    if not html:
        return "\n".join(lines)
    lines[0] = f"<b>{lines[0]}</b>"
    if lines[-1].startswith("CAPTURED"):
        lines[-1] = f"<b><span style='color:{CAPTURE_COLOUR}'>{lines[-1]}</span></b>"
    elif lines[-1].startswith("end of run"):
        lines[-1] = f"<b>{lines[-1]}</b>"
    return "<br>".join(lines)


def _box_mesh(corners: NDArray[Any], colour: str, name: str) -> dict[str, Any]:
    i, j, k = (np.array(c, dtype=np.int32) for c in zip(*BOX_TRIANGLES, strict=True))
    return {"type": "mesh3d", "x": _f32(corners[:, 0]), "y": _f32(corners[:, 1]),
            "z": _f32(corners[:, 2]), "i": i, "j": j, "k": k, "color": colour,
            "opacity": 0.85, "flatshading": True, "name": name, "showlegend": True,
            "hoverinfo": "skip", "lighting": {"ambient": 0.55, "diffuse": 0.7,
                                              "specular": 0.1},
            "lightposition": {"x": 1000, "y": -2000, "z": 3000}}


def _segments(*pairs: tuple[NDArray[Any], NDArray[Any]]) -> tuple[NDArray[Any], ...]:
    """x, y, z of line segments joined by gaps (NaN)."""
    pts: list[NDArray[Any]] = []
    for a, b in pairs:
        pts += [a, b, np.full(3, np.nan)]
    arr = np.array(pts[:-1])
    return _f32(arr[:, 0]), _f32(arr[:, 1]), _f32(arr[:, 2])


def _body_traces(scene: ReplayScene, snap: Snapshot, i: int, which: str
                 ) -> list[dict[str, Any]]:
    """The animated traces of one body at instant ``i``: box, mast and port axis, up axis,
    and the two arrow heads."""
    shape = scene.servicer if which == "servicer" else scene.target
    colour = SERVICER_COLOUR if which == "servicer" else TARGET_COLOUR
    corners = snap.corners(shape, which)[i]
    centre = snap.rho_m[i] if which == "servicer" else np.zeros(3)
    port = snap.body_point(shape.port_body_m, which)[i]
    axis = snap.direction(shape.port_axis_body, which)[i]
    up = snap.direction(shape.up_body, which)[i]
    tip_a, tip_u = port + PORT_ARROW_M * axis, port + UP_ARROW_M * up
    x, y, z = _segments((centre, port), (port, tip_a))
    ux, uy, uz = _segments((port, tip_u))

    def cone(at: NDArray[Any], d: NDArray[Any], c: str) -> dict[str, Any]:
        return {"type": "cone", "x": _f32(at[:1]), "y": _f32(at[1:2]), "z": _f32(at[2:]),
                "u": _f32(d[:1]), "v": _f32(d[1:2]), "w": _f32(d[2:]), "anchor": "tail",
                "sizemode": "absolute", "sizeref": CONE_M, "showscale": False,
                "colorscale": [[0.0, c], [1.0, c]], "hoverinfo": "skip", "showlegend": False}

    label = "servicer" if which == "servicer" else "target"
    return [
        _box_mesh(corners, colour, f"{label}, with its port axis"),
        {"type": "scatter3d", "mode": "lines", "x": x, "y": y, "z": z,
         "line": {"color": colour, "width": 6}, "name": "port: mast and port axis",
         "hoverinfo": "skip", "showlegend": False},
        {"type": "scatter3d", "mode": "lines", "x": ux, "y": uy, "z": uz,
         "line": {"color": UP_COLOUR, "width": 5}, "name": "port up axis (clocking)",
         "hoverinfo": "skip", "showlegend": which == "target"},
        cone(tip_a, axis, colour),
        cone(tip_u, up, UP_COLOUR),
    ]


def _animated(scene: ReplayScene, snap: Snapshot, i: int, y1: tuple[float, float],
              y2: tuple[float, float]) -> list[dict[str, Any]]:
    """Every animated trace at instant ``i``, in the order of :func:`replay_figure`."""
    path = snap.rho_m[: i + 1]
    t = float(snap.t_s[i])
    return [
        *_body_traces(scene, snap, i, "target"),
        *_body_traces(scene, snap, i, "servicer"),
        {"type": "scatter3d", "mode": "lines", "x": _f32(path[:, 0]), "y": _f32(path[:, 1]),
         "z": _f32(path[:, 2]), "line": {"color": SERVICER_COLOUR, "width": 4},
         "name": "servicer CoM, flown", "hoverinfo": "skip", "showlegend": False},
        {"type": "scatter", "mode": "lines", "x": [t, t], "y": list(y1),
         "line": {"color": "#333333", "width": 1.5}, "xaxis": "x", "yaxis": "y",
         "showlegend": False, "hoverinfo": "skip"},
        {"type": "scatter", "mode": "lines", "x": [t, t], "y": list(y2),
         "line": {"color": "#333333", "width": 1.5}, "xaxis": "x2", "yaxis": "y2",
         "showlegend": False, "hoverinfo": "skip"},
    ]


def _sphere(radius: float, n: int = 24) -> tuple[NDArray[Any], ...]:
    u, v = np.meshgrid(np.linspace(0.0, 2.0 * np.pi, 2 * n + 1), np.linspace(0.0, np.pi, n + 1))
    return (_f32(radius * np.cos(u) * np.sin(v)), _f32(radius * np.sin(u) * np.sin(v)),
            _f32(radius * np.cos(v)))


def _scene_axes(lo: NDArray[Any], hi: NDArray[Any]) -> dict[str, Any]:
    span = hi - lo
    ratio = span / float(np.max(span))
    names = ("x radial", "y along-track", "z orbit normal")
    out: dict[str, Any] = {
        f"{c}axis": {"range": [float(lo[k]), float(hi[k])], "title": {"text": f"{names[k]} [m]"},
                     "backgroundcolor": "#f4f6f8", "gridcolor": "#d0d4d8",
                     "zerolinecolor": "#9aa0a6"}
        for k, c in enumerate("xyz")}
    out["aspectmode"] = "manual"
    out["aspectratio"] = {c: float(ratio[k]) for k, c in enumerate("xyz")}
    return out


def _y_ranges(full: Snapshot, keepout_m: float, position_tol_m: float
              ) -> tuple[tuple[float, float], tuple[float, float]]:
    """The y ranges of the distance plot (log, m) and of the closing-speed plot (mm/s)."""
    dist = np.concatenate([full.range_m, full.docking_error_m, [keepout_m, position_tol_m]])
    dist = dist[np.isfinite(dist) & (dist > 0)]
    y1 = (float(np.min(dist)) / 2.0, float(np.max(dist)) * 2.0) if dist.size else (1e-3, 10.0)
    speed = 1e3 * full.closing_speed_mps
    s_lo, s_hi = float(np.min(speed, initial=0.0)), float(np.max(speed, initial=0.0))
    pad = 0.08 * max(s_hi - s_lo, 1e-3)
    return y1, (s_lo - pad, s_hi + pad)


def _shown_events(scene: ReplayScene) -> list[ReplayEvent]:
    """The events marked on the replay: all but the capture, at a finite time."""
    return [e for e in scene.events if e.kind != "capture" and math.isfinite(e.t_s)]


def _scene_static_traces(scene: ReplayScene, full: Snapshot, tport: NDArray[Any],
                         events: list[ReplayEvent]) -> list[dict[str, Any]]:
    """The static traces of the 3-D scene: keep-out sphere, the servicer's CoM path, the
    target port's path, the events and the capture point."""
    t_all = full.t_s
    cap_i = scene.capture_index()
    static: list[dict[str, Any]] = []
    sx, sy, sz = _sphere(scene.keepout_m)
    static.append({"type": "surface", "x": sx, "y": sy, "z": sz, "opacity": 0.16,
                   "colorscale": [[0.0, "#8a9199"], [1.0, "#8a9199"]], "showscale": False,
                   "name": f"keep-out sphere r = {scene.keepout_m:g} m", "showlegend": True,
                   "hoverinfo": "skip", "lighting": {"ambient": 0.9}})
    static.append({"type": "scatter3d", "mode": "lines", "x": _f32(full.rho_m[:, 0]),
                   "y": _f32(full.rho_m[:, 1]), "z": _f32(full.rho_m[:, 2]),
                   "line": {"color": "#5d6d7e", "width": 3, "dash": "dot"},
                   "name": "servicer CoM path", "customdata": _f32(t_all),
                   "hovertemplate": "servicer CoM<br>t = %{customdata:.1f} s<br>"
                                    "x %{x:.3f} m, y %{y:.3f} m, z %{z:.3f} m<extra></extra>"})
    static.append({"type": "scatter3d", "mode": "lines", "x": _f32(tport[:, 0]),
                   "y": _f32(tport[:, 1]), "z": _f32(tport[:, 2]),
                   "line": {"color": "#e8a19a", "width": 2}, "name": "target port path",
                   "customdata": _f32(t_all),
                   "hovertemplate": "target docking point<br>t = %{customdata:.1f} s"
                                    "<extra></extra>"})
    ev = scene.sample(np.array([e.t_s for e in events])) if events else None
    static.append({"type": "scatter3d", "mode": "markers",
                   "x": [] if ev is None else _f32(ev.rho_m[:, 0]),
                   "y": [] if ev is None else _f32(ev.rho_m[:, 1]),
                   "z": [] if ev is None else _f32(ev.rho_m[:, 2]),
                   "marker": {"size": 5, "symbol": [EVENT_STYLE.get(e.kind, ("circle", ""))[0]
                                                    for e in events],
                              "color": [EVENT_STYLE.get(e.kind, ("", "#555555"))[1]
                                        for e in events]},
                   "text": [f"{e.kind} at t = {e.t_s:g} s<br>{e.detail}" for e in events],
                   "hovertemplate": "%{text}<extra></extra>", "name": "events (hover)",
                   "showlegend": bool(events)})
    cap_pt = tport[cap_i] if cap_i is not None else np.full(3, np.nan)
    static.append({"type": "scatter3d", "mode": "markers", "x": [float(cap_pt[0])],
                   "y": [float(cap_pt[1])], "z": [float(cap_pt[2])],
                   "marker": {"size": 7, "symbol": "diamond", "color": CAPTURE_COLOUR,
                              "line": {"color": "#000000", "width": 1}},
                   "text": [f"capture at t = {scene.t_capture_s:g} s"
                            if scene.t_capture_s is not None else ""],
                   "name": f"capture point (t = {scene.t_capture_s:g} s)"
                   if scene.t_capture_s is not None else "capture point",
                   "showlegend": cap_i is not None, "hoverinfo": "text"})
    return static


def _series_traces(full: Snapshot) -> list[dict[str, Any]]:
    """The static time series: range and docking-point error (log), closing speed."""
    t_all = full.t_s
    speed = 1e3 * full.closing_speed_mps
    return [
        {"type": "scatter", "mode": "lines", "x": _f32(t_all), "y": _f32(full.range_m),
         "line": {"color": SERVICER_COLOUR, "width": 2}, "name": f"range |{RHO}| (CoM{NDASH}CoM)",
         "xaxis": "x", "yaxis": "y", "legend": "legend2",
         "hovertemplate": "t = %{x:.1f} s<br>|" + RHO + "| = %{y:.4g} m<extra></extra>"},
        {"type": "scatter", "mode": "lines", "x": _f32(t_all),
         "y": _f32(np.maximum(full.docking_error_m, 1e-12)),
         "line": {"color": "#111111", "width": 2, "dash": "dash"},
         "name": "docking-point error |e_p|", "xaxis": "x", "yaxis": "y", "legend": "legend2",
         "hovertemplate": "t = %{x:.1f} s<br>|e_p| = %{y:.4g} m<extra></extra>"},
        {"type": "scatter", "mode": "lines", "x": _f32(t_all), "y": _f32(speed),
         "line": {"color": "#6a3d9a", "width": 2}, "name": f"closing speed {MINUS}d|{RHO}|/dt",
         "xaxis": "x2", "yaxis": "y2", "legend": "legend2",
         "hovertemplate": "t = %{x:.1f} s<br>%{y:.3g} mm/s<extra></extra>"},
    ]


def _caption(scene: ReplayScene) -> dict[str, Any]:
    """The caption under the scene (frame, bodies, how to use the view)."""
    return {"text": ("Target LVLH frame centred on the target CoM: x radial, y along-track, "
                     "z orbit normal; equal scales.  Truth at the end of each control period "
                     f"(Ts = {scene.control_period_s:g} s).<br>Bodies: boxes with the "
                     "proportions of the uniform box of each inertia, inside the body's safety "
                     "sphere.  Port frame at the docking point: port axis (body colour) and "
                     "the clocking up-vector (green), the scenario's port frames (the roll "
                     "between them a capture criterion); drag to rotate, scroll to zoom, "
                     "hover the paths and events."),
            "xref": "paper", "yref": "paper", "x": 0.0, "y": -0.12, "showarrow": False,
            "xanchor": "left", "yanchor": "top", "align": "left",
            "font": {"size": 11, "color": "#555555"}}


def _readout(scene: ReplayScene, snap: Snapshot, i: int) -> dict[str, Any]:
    """The readout annotation of frame ``i`` (:func:`readout_text`)."""
    return {"text": readout_text(scene, snap, i), "xref": "paper", "yref": "paper",
            "x": 0.0, "y": 0.99, "xanchor": "left", "yanchor": "top", "align": "left",
            "showarrow": False, "bgcolor": "rgba(255,255,255,0.88)",
            "bordercolor": "#888888", "borderwidth": 1, "borderpad": 6,
            "font": {"family": "DejaVu Sans Mono, Menlo, Consolas, monospace",
                     "size": 12, "color": "#111111"}}


def _time_marks(scene: ReplayScene, t_all: NDArray[Any], events: list[ReplayEvent]
                ) -> tuple[list[dict[str, Any]], list[dict[str, Any]]]:
    """The shapes and labels of the time series: keep-out radius and position tolerance
    lines, the capture and the events."""
    shapes: list[dict[str, Any]] = [
        {"type": "line", "xref": "x", "yref": "y", "x0": 0, "x1": 1, "y0": scene.keepout_m,
         "y1": scene.keepout_m, "xsizemode": "scaled", "line": {"color": "#8a9199",
                                                                 "dash": "dot", "width": 1}},
        {"type": "line", "xref": "x", "yref": "y", "x0": 0, "x1": 1,
         "y0": scene.position_tol_m, "y1": scene.position_tol_m,
         "line": {"color": "#111111", "dash": "dot", "width": 1}},
    ]
    for s in shapes:
        s["x0"], s["x1"] = float(t_all[0]), float(t_all[-1])
    y_labels = [
        {"text": f"keep-out {scene.keepout_m:g} m", "xref": "x", "yref": "y",
         "x": float(t_all[0]), "y": math.log10(scene.keepout_m), "xanchor": "left",
         "yanchor": "bottom", "showarrow": False, "font": {"size": 10, "color": "#6b7178"}},
        {"text": f"position tolerance {fmt_length(scene.position_tol_m)}", "xref": "x",
         "yref": "y", "x": float(t_all[0]), "y": math.log10(scene.position_tol_m),
         "xanchor": "left", "yanchor": "bottom", "showarrow": False,
         "font": {"size": 10, "color": "#333333"}},
    ]
    if scene.t_capture_s is not None:
        for ax in ("", "2"):
            shapes.append({"type": "line", "xref": f"x{ax}", "yref": f"y{ax} domain",
                           "x0": scene.t_capture_s, "x1": scene.t_capture_s, "y0": 0, "y1": 1,
                           "line": {"color": CAPTURE_COLOUR, "width": 2}})
        y_labels.append({"text": f"capture {scene.t_capture_s:g} s", "xref": "x2",
                         "yref": "y2 domain", "x": scene.t_capture_s, "y": 1.0,
                         "xanchor": "right", "yanchor": "bottom", "showarrow": False,
                         "font": {"size": 11, "color": "#7a5600"}})
    for e in events:
        shapes.append({"type": "line", "xref": "x2", "yref": "y2 domain", "x0": e.t_s,
                       "x1": e.t_s, "y0": 0, "y1": 1,
                       "line": {"color": EVENT_STYLE.get(e.kind, ("", "#999999"))[1],
                                "width": 1, "dash": "dot"}})
    return shapes, y_labels


def _slider(snap: Snapshot, names: list[str]) -> dict[str, Any]:
    """The time slider: one step per frame."""
    return {
        "active": 0, "x": 0.2, "len": 0.42, "y": 0.02, "yanchor": "top", "pad": {"t": 8},
        "currentvalue": {"prefix": "t = ", "suffix": " s", "visible": True,
                         "xanchor": "left", "font": {"size": 13, "color": "#111111"}},
        "font": {"color": "rgba(0,0,0,0)", "size": 8}, "ticklen": 3, "tickcolor": "#bbbbbb",
        "steps": [{"method": "animate", "label": f"{float(snap.t_s[i]):.1f}",
                   "args": [[names[i]], {"mode": "immediate", "transition": {"duration": 0},
                                         "frame": {"duration": 0, "redraw": True}}]}
                  for i in range(len(snap))]}


def _close_up_axes(scene: ReplayScene) -> dict[str, Any]:
    """The scene axes of the close-up at the target."""
    reach = max(scene.keepout_m, float(np.linalg.norm(scene.target.port_body_m))) \
        + 2.0 * PORT_ARROW_M
    return _scene_axes(np.full(3, -reach), np.full(3, reach))


def _buttons(whole: dict[str, Any], close: dict[str, Any], duration_ms: int, cap_name: str
             ) -> list[dict[str, Any]]:
    """The two button bars: play / pause / capture, and whole approach / close-up."""
    return [
        {"type": "buttons", "direction": "left", "x": 0.0, "y": 0.02, "xanchor": "left",
         "yanchor": "top", "pad": {"t": 30, "r": 4}, "showactive": False,
         "buttons": [
             {"label": "▶ play", "method": "animate",
              "args": [None, {"frame": {"duration": duration_ms, "redraw": True},
                              "fromcurrent": True, "transition": {"duration": 0},
                              "mode": "immediate"}]},
             {"label": "❚❚ pause", "method": "animate",
              "args": [[None], {"frame": {"duration": 0, "redraw": False},
                                "mode": "immediate", "transition": {"duration": 0}}]},
             {"label": "capture", "method": "animate",
              "args": [[cap_name], {"frame": {"duration": 0, "redraw": True},
                                    "mode": "immediate", "transition": {"duration": 0}}]},
         ]},
        {"type": "buttons", "direction": "left", "x": 0.62, "y": 1.0, "xanchor": "right",
         "yanchor": "top", "showactive": True, "active": 0,
         "buttons": [
             {"label": "whole approach", "method": "relayout",
              "args": [{**{f"scene.{k}": v for k, v in whole.items()},
                        "scene.camera.eye": EYE}]},
             {"label": "close-up at the target", "method": "relayout",
              "args": [{**{f"scene.{k}": v for k, v in close.items()},
                        "scene.camera.eye": {"x": 1.35, "y": -1.55, "z": 0.8}}]},
         ]},
    ]


def _layout(scene: ReplayScene, whole: dict[str, Any], y1: tuple[float, float],
            y2: tuple[float, float]) -> dict[str, Any]:
    """The layout's title, scene and axes, legends (without shapes, annotations, slider
    and buttons: :func:`replay_figure` adds them)."""
    title = (f"<b>{scene.name}</b>: closed-loop MPC docking replay ({scene.mode}), status "
             f"<b>{scene.status}</b>" + (f"<br><sup>{scene.reason}</sup>" if scene.reason
                                         else ""))
    return {
        "title": {"text": title, "x": 0.01, "xanchor": "left", "font": {"size": 17}},
        "template": "plotly_white",
        "margin": {"l": 10, "r": 20, "t": 70, "b": 110},
        "scene": {**whole, "domain": {"x": [0.0, 0.62], "y": [0.02, 1.0]},
                  "camera": {"eye": EYE,
                             "up": {"x": 0, "y": 0, "z": 1}}},
        "xaxis": {"domain": [0.7, 1.0], "anchor": "y", "matches": "x2",
                  "showticklabels": False, "showgrid": True},
        "yaxis": {"domain": [0.58, 0.98], "type": "log", "anchor": "x",
                  "range": [math.log10(y1[0]), math.log10(y1[1])],
                  "title": {"text": "distance [m], log"}, "exponentformat": "power"},
        "xaxis2": {"domain": [0.7, 1.0], "anchor": "y2", "title": {"text": "time t [s]"}},
        "yaxis2": {"domain": [0.1, 0.5], "anchor": "x2", "range": list(y2),
                   "title": {"text": "closing speed [mm/s]"}, "zeroline": True},
        "legend": {"x": 0.62, "y": 0.9, "xanchor": "right", "yanchor": "top",
                   "bgcolor": "rgba(255,255,255,0.85)", "font": {"size": 11},
                   "bordercolor": "#cccccc", "borderwidth": 1},
        "legend2": {"x": 0.705, "y": 0.61, "xanchor": "left", "yanchor": "bottom",
                    "bgcolor": "rgba(255,255,255,0.85)", "font": {"size": 11},
                    "bordercolor": "#cccccc", "borderwidth": 1},
    }


def replay_figure(scene: ReplayScene, *, max_frames: int = MAX_FRAMES) -> Any:
    """The replay as a :class:`plotly.graph_objects.Figure` with its frames, slider and
    play / pause (module docstring).  Traces 0-5 are static (keep-out sphere, paths, events,
    capture point, the time series), the animated ones follow, in the order each frame
    updates them."""
    import plotly.graph_objects as go

    full = scene.logged()
    idx = scene.frame_indices(max_frames)
    snap = scene.sample(scene.t_s[idx])
    lo, hi = scene_bounds(scene, full)
    tport = full.body_point(scene.target.port_body_m, "target")
    y1, y2 = _y_ranges(full, scene.keepout_m, scene.position_tol_m)
    events = _shown_events(scene)
    static = [*_scene_static_traces(scene, full, tport, events), *_series_traces(full)]
    n_static = len(static)
    frames_data = [_animated(scene, snap, i, y1, y2) for i in range(len(snap))]
    animated_ids = list(range(n_static, n_static + len(frames_data[0])))
    shapes, y_labels = _time_marks(scene, full.t_s, events)
    annotations_static = [_caption(scene), *y_labels]

    names = [f"k{int(k)}" for k in idx]
    frames = [go.Frame(name=names[i], data=frames_data[i], traces=animated_ids,
                       layout={"annotations": [_readout(scene, snap, i), *annotations_static]})
              for i in range(len(snap))]
    duration_ms = max(30, min(120, int(15000 / max(len(frames), 1))))
    cap_name = names[int(np.argmin(np.abs(snap.t_s - scene.t_capture_s)))] \
        if scene.t_capture_s is not None else names[-1]
    whole = _scene_axes(lo, hi)
    layout = {
        **_layout(scene, whole, y1, y2),
        "shapes": shapes,
        "annotations": [_readout(scene, snap, 0), *annotations_static],
        "sliders": [_slider(snap, names)],
        "updatemenus": _buttons(whole, _close_up_axes(scene), duration_ms, cap_name),
        "uirevision": "replay",
    }
    return go.Figure(data=[*static, *frames_data[0]], layout=layout, frames=frames)


def replay_html(scene: ReplayScene, *, max_frames: int = MAX_FRAMES) -> str:
    """The replay as one self-contained HTML page (plotly.js embedded: opens offline)."""
    fig = replay_figure(scene, max_frames=max_frames)
    html: str = fig.to_html(include_plotlyjs=True, full_html=True, auto_play=False,
                            default_width="100%", default_height="96vh",
                            config={"displaylogo": False, "responsive": True},
                            div_id="mpc-docking-replay")
    return html.replace("<head>", f"<head><title>{scene.name}: docking replay</title>", 1)
