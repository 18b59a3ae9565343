"""Basilisk as an independent truth plant (``pip install mpc-docking[basilisk]``).

:class:`BasiliskPlant` satisfies :class:`mpc_docking.sim.interface.Plant` with the
astrodynamics framework Basilisk (``bsk``, AVS Lab) instead of our own equations:

* two ``spacecraft.Spacecraft`` hubs, the target and the servicer, with the scenario's
  servicer mass and both principal inertias (``IHubPntBc_B``, CoM at the body origin);
* Earth as the central gravity body with the scenario's ``mu``: point mass, or with
  ``j2 = true`` a degree-2 zonal spherical-harmonics model with our ``J2_EARTH`` and
  ``R_EARTH_M`` (``C20bar = -J2 / sqrt(5)``; the planet frame is ECI, no Earth rotation
  is needed for a zonal term);
* an ``extForceTorque`` effector on the servicer whose ``extForce_B`` and
  ``extTorquePntB_B`` are set each control period to the clipped body force and torque and
  held (the force turns with the servicer, as in the native plant);
* with ``gravity_gradient`` (a scenario's ``[orbit] gravity_gradient``, on by default) a
  ``GravityGradientEffector`` on each hub, attached to Earth by its planet name
  (``addPlanetName``): the torque ``3 mu / |r|^5 r_B x ([I] r_B)`` of the native plant;
  otherwise the target is torque-free;
* Basilisk's fixed-step RK4 (``svIntegratorRK4``) at ``integration_step_s``, stepped with
  ``ConfigureStopTime`` / ``ExecuteSimulation`` to the end of every control period.

The LVLH force command is turned into the body force with the true attitude at the start of
the step and clipped per axis, exactly as :class:`~mpc_docking.sim.plant.TruthPlant` does.
States are read back from the ``scStateOutMsg`` recorders (one sample per integrator
step): ECI positions and velocities (``r_BN_N``, ``v_BN_N``), attitudes as MRPs
``sigma_BN`` and rates ``omega_BN_B`` (body axes).  ``R(q) = [NB] = [BN]^T`` is the
body -> ECI rotation, ``q = Rotation.from_mrp(sigma_BN).as_quat()`` (scalar last, kept in
the hemisphere of the previous step across Basilisk's MRP shadow-set switches).  The
relative state is expressed in the target's LVLH frame with
:func:`mpc_docking.sim.orbit.relative_from_difference` (LVLH rate from the same gravity
model).

Minimum separation: a cubic Hermite interpolant of the ECI offset ``r_S - r_T`` through the
recorded samples and their velocities (one per RK4 step ``h``), minimized on the best
interval and its neighbours.  Its interpolation error is at most
``h^4 / 384 max |d^4 (r_S - r_T) / dt^4|`` (``~ h^4/384 (|w_S|^2 |f|/M + ...)``:
below 1e-11 m for ``h = 0.1 s``, ``|f|/M = 2e-3 m/s^2``, ``|w_S| = 0.1 rad/s``).

Integrator error (RK4, fixed ``h``): for motion with fastest rate ``lambda`` the global
error grows like ``T lambda (lambda h)^4 / 120`` relative to the state's scale; for the
tumbling target (``|w| = 0.039 rad/s``, ``h = 0.1 s``, ``T = 420 s``) that is ~4e-11 rad.
Round-off dominates the relative position: both hubs are integrated in absolute ECI
(|r| ~ 7000 km, ulp 9.3e-10 m), so ``r_S - r_T`` carries ~1e-9 m per step, at most
``N (ulp(|r|) + ulp(|v|) T)`` after ``N`` steps (see
:func:`mpc_docking.sim.crossval.agreement_tolerances`).

Installing: ``pip install 'mpc-docking[basilisk]'`` (``bsk`` 2.12.1, a 73 MB manylinux
wheel, 267 MB installed).  bsk pins ``matplotlib<=3.10.9``, ``pandas<=3.0.3``,
``pillow<=12.2`` and ``tqdm==4.67.3``; this package supports those (``matplotlib>=3.10``),
and CI flies its whole suite, the reports included, in that environment (the lock
``requirements/ci.txt`` holds the dev and basilisk extras together).

Measured (``mpc-docking crossval scenarios/tumbling_target.toml``, 2026-12-17, h = 0.1 s,
210 periods of 2 s, no gravity gradient): the native run's commands replayed open loop in
both plants agree to 2.6e-8 m, 4.9e-11 m/s, 5.7e-12 rad (attitudes), 3.2e-13 rad/s (rates),
against estimated tolerances 8.3e-7 m, 4.8e-10 m/s, 5.6e-11 rad, 3.2e-12 rad/s (worst-case
bounds 2.1e-3 m, 9.8e-6 m/s, 1.3e-5 rad, 2.9e-8 rad/s); both closed loops dock with the same
capture figures.  With the gravity gradient on (2026-12-25, ``--mode synchronized``): 2.1e-8
m, 5.6e-11 m/s, 5.7e-12 rad, 3.2e-13 rad/s against 1.1e-6 m, 1.1e-9 m/s, 5.7e-11 rad,
3.2e-12 rad/s; both closed loops dock at 420 s with errors 5.357e-5 m and 2.137e-5 m/s in
either plant.  Plant cost for the 210 steps: native 1.4-1.7 s, Basilisk 0.9-1.3 s (the
closed loop's wall time is dominated by the controller: ~20-40 s either way on a shared
machine).
"""

from __future__ import annotations

import itertools
import math
from typing import Any, Final

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.interpolate import CubicHermiteSpline
from scipy.optimize import minimize_scalar
from scipy.spatial.transform import Rotation

from mpc_docking.errors import MpcDockingError
from mpc_docking.models.attitude import rotation_matrix
from mpc_docking.sim.actuators import actuate, check_command
from mpc_docking.sim.interface import PlantParameters, PlantStepResult, PlantTruth
from mpc_docking.sim.orbit import (
    J2_EARTH,
    R_EARTH_M,
    gravity_acceleration_eci,
    lvlh_angular_velocity,
    lvlh_basis,
    relative_from_difference,
)
from mpc_docking.sim.plant import TruthState

FloatArray = NDArray[np.float64]

DEFAULT_INTEGRATION_STEP_S: Final = 0.1
"""Largest RK4 step of the Basilisk plant, s (the step divides the control period, see
:class:`BasiliskPlant`; the module docstring gives its error)."""
_NS_PER_S: Final = 1_000_000_000
_SAMPLES_PER_INTERVAL: Final = 8


class BasiliskUnavailableError(MpcDockingError, ImportError):
    """Basilisk (``bsk``) is not installed."""


def _basilisk() -> dict[str, Any]:
    """Basilisk's modules (imported on first use: ~1-2 s), or a clear error."""
    try:
        from Basilisk.simulation import (
            GravityGradientEffector,
            extForceTorque,
            gravityEffector,
            spacecraft,
            svIntegrators,
        )
        from Basilisk.utilities import SimulationBaseClass, simIncludeGravBody
    except ImportError as exc:
        raise BasiliskUnavailableError(
            "the Basilisk plant needs Basilisk: pip install --no-deps 'bsk==2.12.1' && pip "
            "install pooch requests colorama tqdm (README, Basilisk as the truth plant); "
            f"import failed: {exc}") from exc
    return dict(GravityGradientEffector=GravityGradientEffector,
                extForceTorque=extForceTorque, gravityEffector=gravityEffector,
                spacecraft=spacecraft, svIntegrators=svIntegrators,
                SimulationBaseClass=SimulationBaseClass, simIncludeGravBody=simIncludeGravBody)


def basilisk_available() -> bool:
    """Whether Basilisk can be imported."""
    try:
        _basilisk()
    except BasiliskUnavailableError:
        return False
    return True


def _col(v: ArrayLike) -> list[list[float]]:
    return [[float(x)] for x in np.asarray(v, dtype=float)]


class BasiliskPlant:
    """Truth plant flown in Basilisk; see the module docstring.

    Parameters
    ----------
    params : PlantParameters
        Physical parameters (dof 6 only: the attitude-held mode is not modelled).
    state : TruthState
        Initial true state (ECI), e.g. :func:`~mpc_docking.sim.plant.initial_truth_state`.
    integration_step_s : float
        Largest RK4 step, s.  The actual step ``h = dt / n`` (``n`` the smallest whole number
        of steps of at most ``integration_step_s`` that divides ``dt`` in whole nanoseconds,
        Basilisk's clock) is fixed by the first :meth:`step`; later steps must be multiples
        of it.
    """

    kind = "basilisk"
    """Plant name recorded in the run summary."""

    def __init__(self, params: PlantParameters, state: TruthState, *,
                 integration_step_s: float = DEFAULT_INTEGRATION_STEP_S) -> None:
        if params.attitude_held_in_lvlh:
            raise MpcDockingError("the Basilisk plant flies dof-6 dockings; the attitude-held "
                                  "(dof-3) mode is native only")
        if not (math.isfinite(integration_step_s) and integration_step_s > 0.0):
            raise ValueError(f"integration_step_s must be positive, got {integration_step_s!r}")
        self._bsk = _basilisk()
        self._params = params
        self._initial = state
        self._h_max = float(integration_step_s)
        self._h_ns: int | None = None
        self._sim: Any = None
        self.reset()

    # ---------------------------------------------------------------- protocol
    @property
    def params(self) -> PlantParameters:
        """The plant's parameters."""
        return self._params

    @property
    def truth(self) -> PlantTruth:
        """The current true state."""
        return self._truth

    @property
    def integration_step_s(self) -> float | None:
        """The RK4 step in use, s (``None`` before the first step)."""
        return None if self._h_ns is None else self._h_ns / _NS_PER_S

    def reset(self) -> PlantTruth:
        """Rebuild the Basilisk simulation at the initial state."""
        s = self._initial
        self._sim = None
        self._t0 = s.t
        self._t_ns = 0
        self._eci = (np.array(s.r_target_eci), np.array(s.v_target_eci),
                     np.array(s.r_servicer_eci), np.array(s.v_servicer_eci))
        self._q = {"target": np.array(s.x_att_target[3:]),
                   "servicer": np.array(s.x_att_servicer[3:])}
        self._truth = self._make_truth(s.t, *self._eci, np.array(s.x_att_target),
                                       np.array(s.x_att_servicer))
        return self._truth

    def step(self, force_lvlh_cmd: ArrayLike, torque_body_cmd: ArrayLike,
             dt: float) -> PlantStepResult:
        """Advance ``dt`` s with the commands held (see :meth:`TruthPlant.step
        <mpc_docking.sim.plant.TruthPlant.step>` for the actuator model)."""
        p, tr = self._params, self._truth
        f_lvlh, m_cmd = check_command(force_lvlh_cmd, torque_body_cmd, dt)
        n_sub = self._substeps(dt)
        R_body_to_lvlh = tr.lvlh_from_eci @ rotation_matrix(tr.x_att_servicer[3:])
        # the native plant's actuator model, thruster errors included (a campaign's)
        f_body, m_body, clipped = actuate(p, R_body_to_lvlh, f_lvlh, m_cmd, tr.t, dt)

        sim = self._simulation()
        ext = sim["ext"]
        ext.extForce_B = _col(f_body)
        ext.extTorquePntB_B = _col(m_body)
        assert self._h_ns is not None
        self._t_ns += n_sub * self._h_ns
        sim["sim"].ConfigureStopTime(self._t_ns)
        sim["sim"].ExecuteSimulation()

        rec_t, rec_s = sim["rec_target"], sim["rec_servicer"]
        t_rel = np.asarray(rec_t.times(), dtype=np.int64)
        if t_rel.size == 0 or int(t_rel[-1]) != self._t_ns:
            raise MpcDockingError(f"Basilisk stopped at {t_rel[-1:] / _NS_PER_S} s, "
                                  f"expected {self._t_ns / _NS_PER_S} s")
        r_t, v_t = np.asarray(rec_t.r_BN_N), np.asarray(rec_t.v_BN_N)
        r_s, v_s = np.asarray(rec_s.r_BN_N), np.asarray(rec_s.v_BN_N)
        # samples of this step, preceded by the end of the previous one
        t_prev_ns = self._t_ns - n_sub * self._h_ns
        new = t_rel > t_prev_ns
        ts = np.concatenate([[0.0], (t_rel[new] - t_prev_ns) / _NS_PER_S])
        dr = np.vstack([self._eci[2] - self._eci[0], r_s[new] - r_t[new]])
        dv = np.vstack([self._eci[3] - self._eci[1], v_s[new] - v_t[new]])
        min_sep = _min_separation(ts, dr, dv)

        att = []
        for key, rec in (("target", rec_t), ("servicer", rec_s)):
            q = np.asarray(Rotation.from_mrp(np.asarray(rec.sigma_BN)[-1]).as_quat(),
                           dtype=float)
            if float(q @ self._q[key]) < 0.0:
                q = -q
            self._q[key] = q
            att.append(np.concatenate([np.asarray(rec.omega_BN_B)[-1], q]))
        self._eci = (r_t[-1].copy(), v_t[-1].copy(), r_s[-1].copy(), v_s[-1].copy())
        rec_t.clear()
        rec_s.clear()
        self._truth = self._make_truth(self._t0 + self._t_ns / _NS_PER_S, *self._eci,
                                       att[0], att[1])
        return PlantStepResult(truth=self._truth, force_body_applied=f_body,
                               torque_body_applied=m_body, clipped=clipped,
                               min_separation_m=min_sep)

    # ---------------------------------------------------------------- internals
    def _substeps(self, dt: float) -> int:
        """RK4 steps in ``dt``; fixes the step on the first call."""
        if self._h_ns is None:
            dt_ns = round(dt * _NS_PER_S)
            if abs(dt_ns - dt * _NS_PER_S) > 0.5 * max(1.0, dt * _NS_PER_S * 1e-15):
                raise ValueError(f"dt = {dt!r} s is not a whole number of nanoseconds")
            # Basilisk's clock counts whole nanoseconds: the fewest RK4 steps of at most
            # integration_step_s that divide dt exactly
            n = max(1, math.ceil(dt / self._h_max - 1e-9))
            while dt_ns % n:
                n += 1
            self._h_ns = dt_ns // n
            return n
        n = round(dt * _NS_PER_S / self._h_ns)
        if n < 1 or abs(n * self._h_ns - dt * _NS_PER_S) > 0.5:
            raise ValueError(f"dt = {dt!r} s is not a multiple of the Basilisk plant's RK4 step "
                             f"{self._h_ns / _NS_PER_S!r} s (fixed by the first step)")
        return int(n)

    def _make_truth(self, t: float, r_t: FloatArray, v_t: FloatArray, r_s: FloatArray,
                    v_s: FloatArray, x_att_t: FloatArray, x_att_s: FloatArray) -> PlantTruth:
        p = self._params
        a_t = gravity_acceleration_eci(r_t, p.mu_m3ps2, j2=p.j2)
        rho, rho_dot = relative_from_difference(r_t, v_t, r_s - r_t, v_s - v_t, a_t)
        return PlantTruth(t=t, rho_lvlh=rho, rho_dot_lvlh=rho_dot, x_att_servicer=x_att_s,
                          x_att_target=x_att_t, lvlh_from_eci=lvlh_basis(r_t, v_t),
                          omega_lvlh=lvlh_angular_velocity(r_t, v_t, a_t))

    def _simulation(self) -> dict[str, Any]:
        """The Basilisk simulation, built at the initial state on first use after reset."""
        if self._sim is not None:
            return self._sim  # type: ignore[no-any-return]
        b, p, s = self._bsk, self._params, self._initial
        assert self._h_ns is not None
        sim = b["SimulationBaseClass"].SimBaseClass()
        sim.SetProgressBar(False)
        proc = sim.CreateNewProcess("dynamics")
        proc.addTask(sim.CreateNewTask("plant", self._h_ns))
        grav = b["simIncludeGravBody"].gravBodyFactory()
        earth = grav.createEarth()
        earth.isCentralBody = True
        earth.mu = p.mu_m3ps2
        earth.radEquator = R_EARTH_M
        if p.j2:
            sh = b["gravityEffector"].SphericalHarmonicsGravityModel()
            sh.muBody = p.mu_m3ps2
            sh.radEquator = R_EARTH_M
            sh.maxDeg = 2
            sh.cBar = [[1.0], [0.0, 0.0], [-J2_EARTH / math.sqrt(5.0), 0.0, 0.0]]
            sh.sBar = [[0.0], [0.0, 0.0], [0.0, 0.0, 0.0]]
            earth.gravityModel = sh
        out: dict[str, Any] = {"sim": sim, "grav": grav}
        for key, mass, inertia, r, v, x_att in (
            ("target", p.mass_kg, p.inertia_target_kgm2, s.r_target_eci, s.v_target_eci,
             s.x_att_target),
            ("servicer", p.mass_kg, p.inertia_servicer_kgm2, s.r_servicer_eci,
             s.v_servicer_eci, s.x_att_servicer),
        ):
            sc = b["spacecraft"].Spacecraft()
            sc.ModelTag = key
            sc.hub.mHub = float(mass)
            sc.hub.IHubPntBc_B = np.diag(np.asarray(inertia, dtype=float)).tolist()
            sc.hub.r_CN_NInit = _col(r)
            sc.hub.v_CN_NInit = _col(v)
            sc.hub.sigma_BNInit = _col(Rotation.from_quat(np.asarray(x_att[3:])).as_mrp())
            sc.hub.omega_BN_BInit = _col(x_att[:3])
            integrator = b["svIntegrators"].svIntegratorRK4(sc)
            sc.setIntegrator(integrator)
            grav.addBodiesTo(sc)
            sim.AddModelToTask("plant", sc)
            out[key], out[f"integrator_{key}"] = sc, integrator
            if p.gravity_gradient:
                # Basilisk's torque 3 mu / |r|^5 r_B x ([I] r_B) on the hub, r_B from the
                # planet's centre (its state "<planetName>.r_PN_N", zero for the central
                # body) to the spacecraft's CoM, in body axes
                gg = b["GravityGradientEffector"].GravityGradientEffector()
                gg.ModelTag = f"{key}_gravity_gradient"
                gg.addPlanetName(earth.planetName)
                sc.addDynamicEffector(gg)
                sim.AddModelToTask("plant", gg)
                out[f"gg_{key}"] = gg
        ext = b["extForceTorque"].ExtForceTorque()
        ext.ModelTag = "servicer_actuators"
        out["servicer"].addDynamicEffector(ext)
        sim.AddModelToTask("plant", ext)
        out["ext"] = ext
        for key in ("target", "servicer"):
            rec = out[key].scStateOutMsg.recorder()
            sim.AddModelToTask("plant", rec)
            out[f"rec_{key}"] = rec
        sim.InitializeSimulation()
        out["rec_target"].clear()
        out["rec_servicer"].clear()
        self._sim = out
        return out


def _min_separation(ts: FloatArray, dr: FloatArray, dv: FloatArray) -> float:
    """Minimum of ``|dr(t)|`` over ``[ts[0], ts[-1]]`` from the cubic Hermite interpolant of
    the samples ``dr`` (m) with derivatives ``dv`` (m/s), shape (n, 3)."""
    spline = CubicHermiteSpline(ts, dr, dv, axis=0)
    grid = np.concatenate([
        np.linspace(a, b, _SAMPLES_PER_INTERVAL, endpoint=False)
        for a, b in itertools.pairwise(ts)] + [ts[-1:]])
    d = np.linalg.norm(spline(grid), axis=1)
    k = int(np.argmin(d))
    best = float(d[k])
    lo, hi = float(grid[max(k - 1, 0)]), float(grid[min(k + 1, grid.size - 1)])
    if hi > lo:
        res = minimize_scalar(lambda t: float(np.linalg.norm(spline(t))), bounds=(lo, hi),
                              method="bounded", options={"xatol": 1e-9 * max(hi - lo, 1.0)})
        best = min(best, float(res.fun))
    return best
