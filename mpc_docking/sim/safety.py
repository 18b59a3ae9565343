"""Passive safety and dockability: the safe-hold manoeuvre and the not-dockable tests.

Safe hold (:func:`design_safe_hold`): when docking is no longer possible (not dockable, no
feasible plan, a fault), the servicer makes one short burn and then coasts.  The burn is
chosen among candidates -- no burn, and a constant LVLH force along each of the 26
directions of the cube (faces, edges, corners) held for ``k`` control periods, ``k`` in
:data:`HOLD_BURN_PERIODS` -- as the one whose free HCW drift keeps the largest minimum
CoM separation over the burn plus one orbit, predicted with the exact CW closed form
(:func:`~mpc_docking.models.hcw.cw_state_transition`, the burn with the exact ZOH
:func:`~mpc_docking.models.hcw.hcw_discrete`).  The force magnitude respects the thrust
box whatever the attitude does during the burn: ``|f|_2 <= min_i f_max,i`` bounds every
body-axis component.  Sampling is every control period; the closed loop then checks the
coast in the truth plant (dense output of every integrator step).

Dockability (:func:`not_dockable_reason`): necessary conditions for a capture at
``t_dock``.  Each one is a certificate: if it fails, no control within the boxes can meet
the capture conditions, whatever the planner does; so none of them is a tuned threshold.

* Angular momentum (synchronized mode): the servicer must end with the target's inertial
  rate ``w_T(t_dock)``, so its angular momentum must reach ``|H| >= lambda_min(J_S)
  (|w_T| - rate_tol)``; the body torque box gives ``|dH/dt| <= sqrt(3) m_max``.
* Translation (both modes): the servicer's CoM must reach the capture state ``x_c``
  (position and velocity that put its docking point on the target's port with the port's
  velocity, to the tolerances) from ``x_0`` under HCW with ``|a| <= sqrt(3) f_max / M``.
  For any ``lambda`` in R^6, ``lambda . (x_c - Phi(T) x_0) <= |lambda_r| dr + |lambda_v| dv
  + A int_0^T |B^T Phi(T - s)^T lambda| ds`` is necessary (support function of the
  reachable set, ``dr``/``dv`` the capture and attitude-freedom uncertainties); a few
  ``lambda`` (position, velocity, the double-integrator "mean velocity" combination), each
  refined by a local search, are tried: any one that violates it proves the case is not
  dockable at ``t_dock``.

The port's acceleration at capture, ``|w|^2 |d_T|`` and the nutation term, is *not* a
necessary condition (contact needs matched position and velocity at one instant; the seed
case docks with a port acceleration above the per-axis thrust authority): it is reported
in :func:`dockability_figures` for information only.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import minimize

from mpc_docking.models.hcw import cw_state_transition, hcw_discrete, hcw_discrete_closed_form

FloatArray = NDArray[np.float64]

HOLD_BURN_PERIODS = (1, 3, 10)
"""Burn lengths of the safe-hold candidates, in control periods."""
HOLD_ORBITS = 1.0
"""Coast after the hold burn that must stay outside the keep-out, in orbits."""


def _cube_directions() -> FloatArray:
    d = np.array([v for v in itertools.product((-1.0, 0.0, 1.0), repeat=3) if any(v)])
    out: FloatArray = d / np.linalg.norm(d, axis=1, keepdims=True)
    return out


@dataclass(frozen=True)
class HoldBurn:
    """The chosen safe-hold manoeuvre (LVLH, SI units)."""

    force_lvlh_N: FloatArray
    """Constant force of the burn in target LVLH (3,), N (zero: no burn)."""
    periods: int
    """Burn length in control periods (0: no burn)."""
    control_period_s: float
    predicted_min_separation_m: float
    """HCW-predicted minimum CoM separation over the burn and ``HOLD_ORBITS`` orbits, m."""
    coast_s: float
    """Coast after the burn to check, s (``HOLD_ORBITS`` orbital periods)."""

    @property
    def impulse_Ns(self) -> float:
        """|f| t_burn, N s."""
        return float(np.linalg.norm(self.force_lvlh_N)) * self.periods * self.control_period_s


def design_safe_hold(x0_lvlh: FloatArray, *, mean_motion: float, mass_kg: float,
                     max_force_N: float, control_period_s: float) -> HoldBurn:
    """The safe-hold burn from the relative state ``x0_lvlh`` (6,) (see the module docstring).

    ``max_force_N``: the smallest per-body-axis thrust bound the servicer can still deliver,
    N (a force of this 2-norm is inside the box in any attitude).
    """
    n, Ts = float(mean_motion), float(control_period_s)
    period = 2.0 * np.pi / n
    coast = HOLD_ORBITS * period
    n_samples = max(int(np.ceil(coast / Ts)), 1)
    tau = np.linspace(0.0, coast, n_samples + 1)
    Phi_r = hcw_discrete_closed_form(n, mass_kg, tau)[0][:, :3]  # (S, 3, 6): position rows
    x0 = np.asarray(x0_lvlh, dtype=float)
    now = float(np.linalg.norm(x0[:3]))
    # candidates are ranked by the minimum after the current instant (the current
    # separation bounds every candidate alike); the prediction reported includes it
    coast_only = float(np.min(np.linalg.norm(Phi_r[1:] @ x0, axis=1)))
    best = HoldBurn(np.zeros(3), 0, Ts, coast_only, coast)
    if max_force_N > 0.0:
        best = _best_burn(best, x0, Phi_r, n, mass_kg, max_force_N, Ts)
    return replace(best, predicted_min_separation_m=min(best.predicted_min_separation_m, now))


def _best_burn(best: HoldBurn, x0: FloatArray, Phi_r: FloatArray, n: float, mass_kg: float,
               max_force_N: float, Ts: float) -> HoldBurn:
    dirs = _cube_directions() * max_force_N * (1.0 - 1e-9)
    Ad1, Bd1 = hcw_discrete(n, mass_kg, Ts)
    for k in HOLD_BURN_PERIODS:
        # states at the ends of the k burn periods, for every direction: (D, k, 6)
        xs = np.empty((dirs.shape[0], k, 6))
        x = np.tile(x0, (dirs.shape[0], 1))
        for j in range(k):
            x = x @ Ad1.T + dirs @ Bd1.T
            xs[:, j] = x
        burn_min = np.min(np.linalg.norm(xs[:, :, :3], axis=2), axis=1)
        coast_min = np.min(np.linalg.norm(Phi_r @ x.T, axis=1), axis=0)  # (S, 3, D) -> (D,)
        score = np.minimum(burn_min, coast_min)
        i = int(np.argmax(score))
        if score[i] > best.predicted_min_separation_m:
            best = HoldBurn(dirs[i].copy(), k, Ts, float(score[i]), best.coast_s)
    return best


# --------------------------------------------------------------------------------------
# dockability


def momentum_reason(*, inertia_servicer: FloatArray, rate_servicer_radps: FloatArray,
                    rate_target_at_dock_radps: float, rate_tol_radps: float,
                    max_torque_Nm: float, time_left_s: float) -> str:
    """Why the servicer's angular momentum cannot become the target's rate by ``t_dock``
    (empty if it may).

    Without torque the servicer's inertial angular momentum ``H = R J w`` is conserved;
    the torque box changes it by at most ``sqrt(3) m_max T`` (its 2-norm over the time
    left ``T``).  At capture the servicer turns at the target's rate ``w_T`` (within the
    rate tolerance), so ``|H_c|`` lies in ``[lambda_min(J), lambda_max(J)] (|w_T| -+ tol)``
    whatever its attitude then, and ``|H_c - H_now| >= ||H_c| - |H_now||``: the servicer
    must gain ``lambda_min (|w_T| - tol) - |H_now|`` (a slow servicer, a fast target) or
    shed ``|H_now| - lambda_max (|w_T| + tol)`` (a servicer that starts spinning faster than
    the target turns).  Either beyond ``sqrt(3) m_max T`` is a certificate."""
    J = np.asarray(inertia_servicer, dtype=float)
    w_t, tol = float(rate_target_at_dock_radps), float(rate_tol_radps)
    h_now = float(np.linalg.norm(J * np.asarray(rate_servicer_radps, dtype=float)))
    h_avail = np.sqrt(3.0) * max_torque_Nm * max(time_left_s, 0.0)
    gain = float(np.min(J)) * max(w_t - tol, 0.0) - h_now
    shed = h_now - float(np.max(J)) * (w_t + tol)
    budget = (f"torque x time sqrt(3) x {max_torque_Nm:g} N m x {time_left_s:.4g} s = "
              f"{h_avail:.4g} N m s")
    if gain > h_avail:
        return (f"angular momentum to gain >= {gain:.4g} N m s (servicer lambda_min(J) = "
                f"{np.min(J):g} kg m^2 at the target's {np.degrees(w_t):.3g} deg/s, "
                f"{h_now:.4g} N m s now) exceeds {budget}")
    if shed > h_avail:
        return (f"angular momentum to shed >= {shed:.4g} N m s (the servicer's {h_now:.4g} "
                f"N m s now against at most lambda_max(J) = {np.max(J):g} kg m^2 at the "
                f"target's {np.degrees(w_t):.3g} deg/s) exceeds {budget}")
    return ""


def translation_reason(x0: FloatArray, xc: FloatArray, *, dr_m: float, dv_mps: float,
                       time_left_s: float, mean_motion: float, max_accel_mps2: float,
                       quadrature_nodes: int = 201) -> str:
    """Why the CoM cannot reach the capture state ``xc`` (6,) from ``x0`` (6,) in
    ``time_left_s`` under HCW with ``|a|_2 <= max_accel_mps2`` (empty if it may)."""
    T, n, A = float(time_left_s), float(mean_motion), float(max_accel_mps2)
    if not T > 0.0:
        err = np.asarray(xc, dtype=float) - np.asarray(x0, dtype=float)
        if np.linalg.norm(err[:3]) > dr_m or np.linalg.norm(err[3:]) > dv_mps:
            return "no time left before the scheduled docking"
        return ""
    e = np.asarray(xc, dtype=float) - cw_state_transition(n, T) @ np.asarray(x0, dtype=float)
    s = np.linspace(0.0, T, quadrature_nodes)
    G = hcw_discrete_closed_form(n, 1.0, T - s)[0][:, :, 3:]  # (S, 6, 3): Phi(T - s) B
    w = np.full(s.size, T / (s.size - 1))
    w[[0, -1]] *= 0.5

    def margin(lam: FloatArray) -> tuple[float, float]:
        lam = lam / max(float(np.linalg.norm(lam)), 1e-300)
        reach = A * float(w @ np.linalg.norm(np.einsum("sij,i->sj", G, lam), axis=1))
        return float(lam @ e - np.linalg.norm(lam[:3]) * dr_m - np.linalg.norm(lam[3:]) * dv_mps
                     - reach), reach

    def neg(lam: FloatArray) -> float:
        return -margin(lam)[0]

    er, ev = e[:3], e[3:]
    starts = [np.concatenate([er, np.zeros(3)]), np.concatenate([np.zeros(3), ev]),
              np.concatenate([er, -0.5 * T * er])]
    # the starts (position, velocity, the double integrator's bang-bang certificate
    # (e_r, -T/2 e_r)); the best one is refined by a local search unless it is far from
    # proving anything (any lambda is a valid certificate: the search only finds one)
    tried = [(margin(lam0), lam0) for lam0 in starts if np.any(lam0)]
    if not tried:
        return ""
    (g, reach), lam = max(tried, key=lambda item: item[0][0])
    if g <= 0.0 and g > -0.5 * reach:
        res = minimize(neg, lam, method="Nelder-Mead",
                       options={"maxiter": 600, "xatol": 1e-9, "fatol": 1e-12})
        if -res.fun > g:
            lam = res.x
            g, reach = margin(lam)
    if g > 0.0:
        lam = lam / np.linalg.norm(lam)
        return (f"the capture state cannot be reached in {T:.4g} s with "
                f"|a| <= {A:.3g} m/s^2: position error {np.linalg.norm(er):.3g} m, "
                f"velocity error {np.linalg.norm(ev):.3g} m/s after the free drift; "
                f"the certificate lambda = {np.array2string(lam, precision=3)} needs "
                f"{lam @ e:.3g} against {reach:.3g} reachable plus the tolerances")
    return ""
