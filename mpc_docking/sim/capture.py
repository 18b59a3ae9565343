"""Capture in the truth plant: the port alignment of two bodies and the capture criteria
a run is judged by (summary.json ``capture``)."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from mpc_docking.models.attitude import rotation_matrix
from mpc_docking.scenario import Capture
from mpc_docking.sim.interface import PlantTruth

FloatArray = NDArray[np.float64]


def port_alignment(state: PlantTruth, params: object) -> tuple[float, float]:
    xs = np.asarray(state.x_att_servicer)
    xt = np.asarray(state.x_att_target)
    Rs, Rt = rotation_matrix(xs[3:]), rotation_matrix(xt[3:])
    ds = Rs @ np.asarray(params.docking_point_servicer_body_m)  # type: ignore[attr-defined]
    dt = Rt @ np.asarray(params.docking_point_target_body_m)  # type: ignore[attr-defined]
    c = float(-ds @ dt / (np.linalg.norm(ds) * np.linalg.norm(dt)))
    att = float(np.degrees(np.arccos(np.clip(c, -1.0, 1.0))))
    rate = float(np.degrees(np.linalg.norm(Rs @ xs[:3] - Rt @ xt[:3])))
    return att, rate


def truth_port_axis(state: PlantTruth, params: object) -> FloatArray:
    """The truth target's port axis ``C R_T d_T`` in target LVLH (3,), m."""
    C = np.asarray(state.lvlh_from_eci)
    xt = np.asarray(state.x_att_target)
    d = np.asarray(params.docking_point_target_body_m)  # type: ignore[attr-defined]
    out: FloatArray = C @ rotation_matrix(xt[3:]) @ d
    return out


def capture_criteria(ep: FloatArray, ev: FloatArray, attitude_deg: float, rate_degps: float,
                     capture: Capture, mode: str) -> dict[str, dict[str, float | bool]]:
    """The four capture criteria (summary.json ``capture``): value, tolerance, whether the
    mode requires it and whether it is met (truth values; SI units, deg, deg/s)."""
    sync = mode == "synchronized"
    rows = (("position_m", float(np.linalg.norm(ep)), capture.position_tol_m, True),
            ("velocity_mps", float(np.linalg.norm(ev)), capture.velocity_tol_mps, True),
            ("attitude_deg", float(attitude_deg), capture.attitude_tol_deg, sync),
            ("rate_degps", float(rate_degps), capture.rate_tol_degps, sync))
    return {k: {"value": v, "tolerance": float(tol), "required": req, "met": bool(v <= tol)}
            for k, v, tol, req in rows}
