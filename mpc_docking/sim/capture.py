"""Capture in the truth plant: the relative attitude of the two port frames and the capture
criteria a run is judged by (summary.json ``capture``)."""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from mpc_docking.models.attitude import rotation_matrix
from mpc_docking.models.ports import relative_port_attitude
from mpc_docking.scenario import Capture
from mpc_docking.sim.interface import PlantParameters, PlantTruth, docking_errors_lvlh

FloatArray = NDArray[np.float64]


class Alignment(NamedTuple):
    """The relative attitude of the ports in the truth plant (deg, deg/s)."""

    attitude_deg: float
    """Misalignment of the port axes (0 when opposed)."""
    rate_degps: float
    """Norm of the angular-velocity difference of the bodies."""
    roll_deg: float
    """Signed roll of the servicer's clocking from the mated one about the port axis
    (:func:`~mpc_docking.models.ports.relative_port_attitude`)."""


def port_alignment(state: PlantTruth, params: PlantParameters,
                   roll_offset_deg: float = 0.0) -> Alignment:
    """The ports' misalignment, rate difference and roll of a truth state."""
    xs = np.asarray(state.x_att_servicer)
    xt = np.asarray(state.x_att_target)
    Rs, Rt = rotation_matrix(xs[3:]), rotation_matrix(xt[3:])
    port_s, port_t = params.ports
    mis, roll = relative_port_attitude(Rs, Rt, port_s, port_t, math.radians(roll_offset_deg))
    rate = float(np.degrees(np.linalg.norm(Rs @ xs[:3] - Rt @ xt[:3])))
    return Alignment(math.degrees(mis), rate, math.degrees(roll))


def truth_port_axis(state: PlantTruth, params: PlantParameters) -> FloatArray:
    """The truth target's port direction ``C R_T d_T`` in target LVLH (3,), m: the
    corridor's axis (the docking point's line from the target's centre of mass)."""
    C = np.asarray(state.lvlh_from_eci)
    xt = np.asarray(state.x_att_target)
    d = np.asarray(params.docking_point_target_body_m)
    out: FloatArray = C @ rotation_matrix(xt[3:]) @ d
    return out


def port_axis_lvlh(state: PlantTruth, params: PlantParameters) -> FloatArray:
    """The truth target's unit port axis ``C R_T a_T`` in target LVLH (3,)."""
    C = np.asarray(state.lvlh_from_eci)
    xt = np.asarray(state.x_att_target)
    out: FloatArray = C @ rotation_matrix(xt[3:]) @ params.ports[1].axis_body
    return out


def capture_criteria(ep: FloatArray, ev: FloatArray, alignment: Alignment, axis: FloatArray,
                     capture: Capture, mode: str) -> dict[str, dict[str, float | bool]]:
    """The capture criteria (summary.json ``capture``): value, tolerance, whether the mode
    requires it and whether it is met (truth values; SI units, deg, deg/s).

    ``ep``, ``ev``: the docking points' position and velocity error (servicer minus target,
    LVLH); ``axis``: the target's unit port axis (LVLH), along which they split into the
    axial part (signed: + outside the port along its axis; the criterion its magnitude) and
    the lateral one.  Position, velocity and their split are required in every mode;
    misalignment, rate and roll in synchronized mode."""
    sync = mode == "synchronized"
    a = np.asarray(axis, dtype=float) / float(np.linalg.norm(axis))
    ep, ev = np.asarray(ep, dtype=float), np.asarray(ev, dtype=float)
    split = capture.split_tolerances()
    rows = (("position_m", float(np.linalg.norm(ep)), capture.position_tol_m, True),
            ("velocity_mps", float(np.linalg.norm(ev)), capture.velocity_tol_mps, True),
            ("attitude_deg", alignment.attitude_deg, capture.attitude_tol_deg, sync),
            ("rate_degps", alignment.rate_degps, capture.rate_tol_degps, sync),
            ("roll_deg", abs(alignment.roll_deg), capture.roll_tol_deg, sync),
            ("axial_m", abs(float(ep @ a)), split["axial_m"], True),
            ("lateral_m", float(np.linalg.norm(ep - (ep @ a) * a)), split["lateral_m"], True),
            ("closing_mps", abs(float(ev @ a)), split["closing_mps"], True),
            ("lateral_velocity_mps", float(np.linalg.norm(ev - (ev @ a) * a)),
             split["lateral_velocity_mps"], True))
    return {k: {"value": v, "tolerance": float(tol), "required": req, "met": bool(v <= tol)}
            for k, v, tol, req in rows}


def truth_criteria(state: PlantTruth, params: PlantParameters, capture: Capture, mode: str,
                   ) -> tuple[dict[str, dict[str, float | bool]], Alignment]:
    """:func:`capture_criteria` of a truth state, and its port :class:`Alignment`."""
    ep, ev = docking_errors_lvlh(state, params)
    al = port_alignment(state, params, capture.roll_offset_deg)
    return capture_criteria(ep, ev, al, port_axis_lvlh(state, params), capture, mode), al
