"""Dockability envelope: a grid of nominal cases and the physical bound beside it.

A grid axis (``--grid NAME=LO:HI:COUNT``, COUNT values evenly spaced) changes the *nominal*
scenario of its cells -- the controller's model and the truth alike:

* ``rate``: the target's body-rate norm, deg/s (the nominal rate vector scaled to it);
* ``thrust``: the servicer's thrust bound per axis ``max_thrust_N``, N;
* ``range``: the servicer's start distance, m (the nominal start position scaled to it).

Each cell is flown ``--runs`` times with the scenario's dispersions on top.  The bound
plotted beside the success map is the acceleration a synchronized capture needs against
the thrust authority ``max_thrust_N / mass_kg`` (the smallest magnitude the per-axis box
can give in every direction).  For a point ``r`` fixed in the target body, rotating with the
torque-free rates ``w`` (body axes) of inertia ``J``::

    a(r) = w_dot x r + w x (w x r),      w_dot = J^-1 ((J w) x w)

``r = d_T`` is the port (its centripetal part ``|w x (w x d_T)|`` is the usual
``|w|^2 |d_T|``-type bound), ``r = d_T (|d_T| + |d_S|) / |d_T|`` the servicer's CoM when it
co-rotates docked.  Scaling ``w`` by ``s`` scales ``a`` by ``s^2``, so for the nominal rate
direction the bound is the parabola ``a = c |w|^2``; ``c`` is the largest value along the
torque-free motion over ``[0, tf_max]`` (the nutation changes ``w`` in a triaxial body).
The LVLH frame's own rotation (n ~ 1e-3 rad/s) adds ``O(n |w| |r|)``, neglected.

Below the bound the servicer cannot *follow* the port (stay co-rotating); a capture at one
instant needs position and velocity matched there only, and the closed loop was measured
docking below it (tumbling_target, synchronized: 3 deg/s with 0.05 N, authority 5e-4 m/s^2
against ``c_port |w|^2`` = 2.3e-3 m/s^2), so the map tests the bound rather than assumes it.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray

from mpc_docking.errors import MpcDockingError
from mpc_docking.scenario import Scenario

FloatArray = NDArray[np.float64]
GRID_AXES = ("rate", "thrust", "range")
MAX_GRID_CELLS = 400
"""Largest grid accepted (memory and patience guard)."""


@dataclass(frozen=True)
class GridAxis:
    """One envelope axis: ``count`` values evenly spaced on ``[lo, hi]``."""

    name: str
    lo: float
    hi: float
    count: int

    @property
    def values(self) -> FloatArray:
        """The axis values (unit of the axis: deg/s, N or m)."""
        return np.linspace(self.lo, self.hi, self.count)

    def spec(self) -> str:
        """The ``NAME=LO:HI:COUNT`` text of the axis."""
        return f"{self.name}={self.lo:g}:{self.hi:g}:{self.count}"


def parse_grid_axis(text: str) -> GridAxis:
    """Parse ``NAME=LO:HI:COUNT``; raises :class:`MpcDockingError` with the reason."""
    name, _, rest = text.partition("=")
    parts = rest.split(":")
    if name not in GRID_AXES or len(parts) != 3:
        raise MpcDockingError(f"--grid must be NAME=LO:HI:COUNT with NAME one of "
                              f"{', '.join(GRID_AXES)}, not {text!r}")
    try:
        lo, hi, count = float(parts[0]), float(parts[1]), int(parts[2])
    except ValueError:
        raise MpcDockingError(f"--grid {text!r}: LO and HI must be numbers, COUNT an "
                              "integer") from None
    if not (math.isfinite(lo) and math.isfinite(hi) and 0.0 < lo <= hi and count >= 1):
        raise MpcDockingError(f"--grid {text!r}: need 0 < LO <= HI and COUNT >= 1")
    if count == 1 and lo != hi:
        raise MpcDockingError(f"--grid {text!r}: one value needs LO = HI")
    return GridAxis(name, lo, hi, count)


def check_grid(axes: tuple[GridAxis, ...], scenario: Scenario) -> None:
    """Reject repeated axes, too many cells, and axes the scenario cannot vary."""
    names = [a.name for a in axes]
    if len(set(names)) != len(names):
        raise MpcDockingError(f"--grid axes repeat: {', '.join(names)}")
    if len(axes) > len(GRID_AXES):
        raise MpcDockingError(f"--grid takes at most {len(GRID_AXES)} axes (rate x thrust x "
                              "range: the success map over rate and thrust, the range "
                              "folded in and drawn beside it)")
    cells = math.prod(a.count for a in axes)
    if cells > MAX_GRID_CELLS:
        raise MpcDockingError(f"--grid has {cells} cells (at most {MAX_GRID_CELLS})")
    if "rate" in names:
        body = scenario.target.body
        if body is None or not np.linalg.norm(body.rate_body_radps) > 0.0:
            raise MpcDockingError("--grid rate needs a tumbling target (nonzero body rates)")
    if "range" in names:
        rho0 = float(np.linalg.norm(scenario.servicer.position_lvlh_m))
        lo = min(a.lo for a in axes if a.name == "range")
        if lo <= scenario.keepout_radius_m:
            raise MpcDockingError(f"--grid range starts at {lo:g} m, inside the keep-out "
                                  f"sphere ({scenario.keepout_radius_m:g} m)")
        if not rho0 > 0.0:
            raise MpcDockingError("--grid range needs a nonzero start position")


def grid_cells(axes: tuple[GridAxis, ...]) -> list[tuple[float, ...]]:
    """The cells' values, first axis slowest (one empty cell without a grid)."""
    return [tuple(float(v) for v in c) for c in itertools.product(*(a.values for a in axes))]


def cell_scenario(scenario: Scenario, axes: tuple[GridAxis, ...], cell: int) -> Scenario:
    """The nominal scenario of grid cell ``cell``."""
    if not axes:
        return scenario
    values = grid_cells(axes)[cell]
    s, t = scenario.servicer, scenario.target
    for axis, v in zip(axes, values, strict=True):
        if axis.name == "thrust":
            s = replace(s, max_thrust_N=v)
        elif axis.name == "range":
            p = np.asarray(s.position_lvlh_m, dtype=float)
            p = p / np.linalg.norm(p) * v
            s = replace(s, position_lvlh_m=(float(p[0]), float(p[1]), float(p[2])))
        elif axis.name == "rate" and t.body is not None:
            w = np.asarray(t.body.rate_body_radps, dtype=float)
            w = w / np.linalg.norm(w) * math.radians(v)
            t = replace(t, body=replace(t.body, rate_body_radps=(float(w[0]), float(w[1]),
                                                                 float(w[2]))))
    return replace(scenario, servicer=s, target=t)


def body_point_acceleration(w: FloatArray, J: FloatArray, r: FloatArray) -> FloatArray:
    """Inertial acceleration of body point ``r`` (m) of a torque-free body with rates ``w``
    (rad/s, body axes) and principal inertia ``J``: ``w_dot x r + w x (w x r)``, m/s^2
    (body axes).  Shapes: ``w`` (..., 3), ``J`` (3,), ``r`` (3,)."""
    Jw = w * J
    w_dot = np.cross(Jw, w) / J
    out: FloatArray = np.cross(w_dot, r) + np.cross(w, np.cross(w, r))
    return out


@dataclass(frozen=True)
class PhysicalBound:
    """Acceleration a synchronized capture needs, per unit of squared rate (nominal
    rate direction), and the thrust authority.

    Attributes
    ----------
    port_coeff_mps2_per_radps2 : float
        ``c_port = max_t |a(d_T)| / |w|^2``, m.
    com_coeff_mps2_per_radps2 : float
        ``c_com`` for the servicer's CoM co-rotating docked, m.
    authority_mps2 : float
        ``max_thrust_N / mass_kg``, m/s^2.
    rate_degps : float
        The nominal target rate norm, deg/s.
    """

    port_coeff_mps2_per_radps2: float
    com_coeff_mps2_per_radps2: float
    authority_mps2: float
    rate_degps: float

    def max_rate_degps(self, authority_mps2: float, *, com: bool = False) -> float:
        """Largest rate norm whose required acceleration the authority covers, deg/s."""
        c = self.com_coeff_mps2_per_radps2 if com else self.port_coeff_mps2_per_radps2
        return math.degrees(math.sqrt(authority_mps2 / c)) if c > 0.0 else math.inf


def physical_bound(scenario: Scenario, samples: int = 400) -> PhysicalBound:
    """The :class:`PhysicalBound` of a dof-6 scenario (torque-free motion sampled over
    ``[0, tf_max]`` at ``samples`` points)."""
    from mpc_docking.models.target import predict_target

    s, t = scenario.servicer, scenario.target
    if s.body is None or t.body is None:
        raise MpcDockingError("the dockability bound needs a dof-6 scenario")
    J = np.asarray(t.body.inertia_kgm2, dtype=float)
    d_t = np.asarray(t.body.docking_point_body_m, dtype=float)
    d_s = float(np.linalg.norm(s.body.docking_point_body_m))
    w0 = np.asarray(t.body.rate_body_radps, dtype=float)
    w2 = float(w0 @ w0)
    authority = s.max_thrust_N / s.mass_kg
    if w2 == 0.0:
        return PhysicalBound(0.0, 0.0, authority, 0.0)
    times = np.linspace(0.0, scenario.maneuver.tf_max_s, samples)
    pred = predict_target(t.body.quaternion, t.body.rate_body_radps, t.body.inertia_kgm2,
                          t.body.docking_point_body_m, times,
                          mean_motion=scenario.orbit.mean_motion_radps,
                          attitude_frame=scenario.attitude_frame)
    w = np.asarray(pred.rate_body, dtype=float)
    com = d_t * (1.0 + d_s / float(np.linalg.norm(d_t)))
    a_port = float(np.max(np.linalg.norm(body_point_acceleration(w, J, d_t), axis=-1)))
    a_com = float(np.max(np.linalg.norm(body_point_acceleration(w, J, com), axis=-1)))
    return PhysicalBound(a_port / w2, a_com / w2, authority, math.degrees(math.sqrt(w2)))
