"""How fine a time grid the attitude RK4 needs (pure arithmetic: the command line checks a
scenario's horizon with it before any solver or compiled kernel loads)."""

from __future__ import annotations

import math

RK4_ROTATION_LIMIT = 2.0 * math.sqrt(2.0)
"""RK4's stability limit for a rotation: ``|w h| <= 2 sqrt(2)`` on the imaginary axis."""

SCREEN_COARSENING = 2
"""Default of the synchronized multi-start's screening coarsening
(:attr:`mpc_docking.guidance.synchronized.MultiStartSettings.screen_coarsening`)."""


def intervals_for_rate(rate_radps: float, span_s: float, substeps: int = 2) -> int:
    """The fewest equal intervals over ``span_s`` on which the attitude RK4 (``substeps``
    per interval) turns at most half its stability limit per substep at ``rate_radps``
    (:data:`RK4_ROTATION_LIMIT` / 2: room for the servicer's slews at twice the rate).  A
    coarser grid diverged: the screening grid of a 2000 s docking (15 intervals) turned the
    attitude of a 2.2 deg/s target 2.6 rad per substep (NaN in the initial plan)."""
    if not (rate_radps > 0.0 and span_s > 0.0):
        return 1
    return max(1, math.ceil(rate_radps * span_s / (substeps * 0.5 * RK4_ROTATION_LIMIT)))
