"""Navigation: estimates for the controller from the truth state, optionally with noise.

The navigator reads only the plant seam's :class:`~mpc_docking.sim.interface.PlantTruth`
(any :class:`~mpc_docking.sim.interface.Plant`), which keeps attitudes body -> ECI with
inertial body rates.  The controller's
model works in the scenario's ``attitude_frame``:

* ``inertial``: ECI is the model's inertial frame (it coincides with LVLH at t = 0), so the
  truth attitude states are passed as they are;
* ``lvlh`` (the paper's model): ``q`` maps body -> the true LVLH frame, ``R = C R_eci`` and the
  rates are relative to LVLH, ``w_rel = w - R^T omega_lvlh``.

Noise (seeded, per axis, 1-sigma from the scenario's ``[navigation]``): Gaussian on the
relative position and velocity, a small rotation (Gaussian rotation vector, body axes) on the
target quaternion, Gaussian on the target body rates.  The servicer's own attitude is known.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from mpc_docking.models.frames import AttitudeFrame, model_attitude
from mpc_docking.nav.estimate import Estimate
from mpc_docking.scenario import Navigation
from mpc_docking.sim.interface import PlantTruth

FloatArray = NDArray[np.float64]




@dataclass
class Navigator:
    """Turns truth states into :class:`~mpc_docking.nav.estimate.Estimate` objects."""

    attitude_frame: AttitudeFrame
    noise: Navigation | None = None
    """Noise settings; ``None`` is perfect navigation."""

    def __post_init__(self) -> None:
        seed = self.noise.seed if self.noise is not None else 0
        self._rng = np.random.default_rng(seed)
        self._hints: dict[str, FloatArray] = {}

    def _att(self, key: str, x_att: FloatArray, C: FloatArray, omega: FloatArray) -> FloatArray:
        xa = model_attitude(x_att, C, omega, self.attitude_frame, self._hints.get(key))
        self._hints[key] = xa[3:]
        return xa

    def estimate(self, state: PlantTruth) -> Estimate:
        """The estimate of ``state`` (noisy if navigation noise is set)."""
        C, omega = np.asarray(state.lvlh_from_eci), np.asarray(state.omega_lvlh)
        x = np.array(state.relative, dtype=float)
        xs = self._att("servicer", np.asarray(state.x_att_servicer), C, omega)
        xt = self._att("target", np.asarray(state.x_att_target), C, omega)
        nav = self.noise
        if nav is not None:
            rng = self._rng
            x[:3] += rng.normal(0.0, nav.position_sigma_m, 3)
            x[3:] += rng.normal(0.0, nav.velocity_sigma_mps, 3)
            dtheta = rng.normal(0.0, nav.attitude_sigma_rad, 3)
            q = Rotation.from_quat(xt[3:]) * Rotation.from_rotvec(dtheta)
            xt[3:] = q.as_quat() if float(q.as_quat() @ xt[3:]) >= 0.0 else -q.as_quat()
            xt[:3] += rng.normal(0.0, nav.rate_sigma_radps, 3)
        return Estimate(t=float(state.t), x=x, xa_servicer=xs, xa_target=xt)
