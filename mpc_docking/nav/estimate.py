"""What navigation tells the controller (:class:`Estimate`): the state of both bodies in the
controller's model frame, at one time.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Estimate:
    """What navigation tells the controller at time ``t`` (model frame, SI units)."""

    t: float
    """Time since the scenario epoch, s."""
    x: FloatArray
    """Relative position and velocity of the servicer in target LVLH (6,), m, m/s."""
    xa_servicer: FloatArray
    """Servicer ``[w, q]`` (7,) w.r.t. the model's attitude frame."""
    xa_target: FloatArray
    """Target ``[w, q]`` (7,) w.r.t. the model's attitude frame."""
