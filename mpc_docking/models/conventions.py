"""Conventions every layer shares, importable at once (no compiled kernels, no SciPy).

* SI units everywhere; frames in names (``_lvlh``, ``_body``).
* LVLH of the target: x radial (away from Earth), y along-track, z orbit normal.
* Quaternions scalar last, ``[qi, qj, qk, ql]``, mapping body to the reference frame, as in
  Michael et al. (2013) and :class:`scipy.spatial.transform.Rotation`.
* The attitude reference frame (:data:`AttitudeFrame`): ``"inertial"`` (physical; coincident
  with LVLH at t = 0, LVLH rotating at the mean motion) or ``"lvlh"`` (the paper's
  simplification, LVLH treated as inertial); see :mod:`mpc_docking.models.frames`.

The scenario layer and the command line need these names without paying for the physics
(numba's compiled kernels, SciPy's integrators), so they live here and are re-exported by
:mod:`~mpc_docking.models.frames` and :mod:`~mpc_docking.models.hcw`.
"""

from __future__ import annotations

import math
from typing import Literal

AttitudeFrame = Literal["inertial", "lvlh"]
ATTITUDE_FRAMES: tuple[AttitudeFrame, ...] = ("inertial", "lvlh")


def mean_motion(semi_major_axis_m: float, gravitational_parameter_m3ps2: float) -> float:
    """Mean motion ``n = sqrt(mu / a^3)`` of a circular orbit, rad/s."""
    return math.sqrt(gravitational_parameter_m3ps2 / semi_major_axis_m**3)
