"""Estimation of the relative state and of the tumbling target's motion from seeded sensors.

* :mod:`~mpc_docking.nav.translation`: Kalman filter of ``[rho, rho_dot]`` (LVLH) on the
  exact HCW discretization;
* :mod:`~mpc_docking.nav.attitude`: MEKF of the target's attitude, body rates and log
  inertia ratios, torque-free;
* :mod:`~mpc_docking.nav.estimate`: :class:`Estimate` (what the controller is told) and
  :class:`NavigationEstimate` (the filters' means and covariances);
* :mod:`~mpc_docking.nav.prediction`: the docking port and relative state with their
  covariances over a horizon;
The navigators that read the plant seam are one layer up, in :mod:`mpc_docking.sim`:
:mod:`mpc_docking.sim.navigation` (the truth, perfect or with white noise) and
:mod:`mpc_docking.sim.filter_navigation` (:class:`FilterNavigator`: the sensors of
:mod:`mpc_docking.sim.sensors` and both filters behind ``estimate(truth)``).

The names below load on first use (PEP 562), so importing the package costs nothing.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from mpc_docking.util.lazy import lazy_names

if TYPE_CHECKING:
    from mpc_docking.nav.attitude import (
        TargetAttitudeFilter,
        inertia_from_log_ratios,
        log_ratio_prior,
        propagate_error_state,
        target_attitude_measurement,
    )
    from mpc_docking.nav.estimate import Estimate, NavigationEstimate
    from mpc_docking.nav.prediction import PortPrediction, predict_port, predict_relative
    from mpc_docking.nav.translation import (
        RelativeTranslationFilter,
        hcw_process_noise,
        relative_position_measurement,
    )

_LAZY = {
    **{name: "mpc_docking.nav.attitude" for name in (
        "TargetAttitudeFilter", "inertia_from_log_ratios", "log_ratio_prior",
        "propagate_error_state", "target_attitude_measurement")},
    "Estimate": "mpc_docking.nav.estimate",
    "NavigationEstimate": "mpc_docking.nav.estimate",
    **{name: "mpc_docking.nav.prediction" for name in (
        "PortPrediction", "predict_port", "predict_relative")},
    **{name: "mpc_docking.nav.translation" for name in (
        "RelativeTranslationFilter", "hcw_process_noise", "relative_position_measurement")},
}


__getattr__, __dir__ = lazy_names("mpc_docking.nav", _LAZY, globals())


__all__ = [
    "Estimate",
    "NavigationEstimate",
    "PortPrediction",
    "RelativeTranslationFilter",
    "TargetAttitudeFilter",
    "hcw_process_noise",
    "inertia_from_log_ratios",
    "log_ratio_prior",
    "predict_port",
    "predict_relative",
    "propagate_error_state",
    "relative_position_measurement",
    "target_attitude_measurement",
]
