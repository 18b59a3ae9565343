"""Dynamics blocks: the exact ZOH HCW translation and the linearized attitude.

* ``dynamics``: ``x[0] = x0`` and ``x[k+1] = Ad_k x[k] + Bd_k v[k]`` (exact HCW,
  per-interval matrices; force input ``v``, N, LVLH); with ``spec.attitude`` and
  ``spec.thrust_turn`` plus ``Bd_attitude_k [dxa_k, dm_k]``, the linearized dependence of a
  body-held thrust's input matrices on the attitude it turns with.
* ``attitude_dynamics`` (``spec.attitude``): ``xa[0] = xa0`` and
  ``xa[k+1] = Aa_k xa[k] + Ba_k m[k] + ca_k (+ nu[k])``, the exact-discretized linearization
  about the reference; with ``spec.virtual_control`` the virtual control
  ``nu = nu+ - nu-`` (slacks, penalized: ``||nu||_1``).

In deviations from the reference (internal units) the rows read
``Ad dx + Bd dv - dx+ = -(Ad x_ref + Bd v_ref - x_ref+)``.

Nonlinear violation (the SCP's merit): the attitude dynamics' defects,
``sum |flow(xa_k, m_k) - xa_{k+1}| / S.attitude``; the translation is linear in ``x`` and ``v``
(exact HCW) and its input matrices' attitude dependence is linearized exactly to first order
(a remainder O(|dxa|^2) of an O(w T) correction), so it has no term.
"""

from __future__ import annotations

import numpy as np

from mpc_docking.opt.blocks.base import (
    Context,
    Emitter,
    NonlinearPoint,
    NoViolation,
    VarSpace,
    Violation,
)
from mpc_docking.opt.problem import ConeKind, Scaling, SubproblemData, SubproblemSpec


class Dynamics(NoViolation):
    """Translation: initial state and HCW dynamics (equality rows)."""

    name = "dynamics"

    def applies(self, spec: SubproblemSpec) -> bool:
        return True

    def declare(self, spec: SubproblemSpec, V: VarSpace) -> None:
        N = spec.n_intervals
        V.add("dx", (N + 1, 6), state=True)
        V.add("dv", (N, 3))

    def cone_kinds(self, spec: SubproblemSpec, cones: frozenset[ConeKind]) -> set[ConeKind]:
        return {ConeKind.ZERO}

    def emit(self, E: Emitter, d: SubproblemData, ctx: Context) -> None:
        N, St, fs = ctx.spec.n_intervals, ctx.S.translation, ctx.S.force_N
        rx, rv = ctx.ref["x"], ctx.ref["v"]
        ix, iv = ctx.V["dx"], ctx.V["dv"]
        k = np.arange(N)
        Ad = d.Ad * St[None, None, :] / St[None, :, None]
        Bd = d.Bd * fs / St[None, :, None]
        x0 = d.x0 / St - rx[0]
        r0 = E.block(6, x0, x0)
        E.add(r0 + np.arange(6), ix[0], 1.0)
        c = np.einsum("kij,kj->ki", Ad, rx[:-1]) + np.einsum("kij,kj->ki", Bd, rv) - rx[1:]
        rhs = -c.ravel()
        r0 = E.block(6 * N, rhs, rhs)
        rows = r0 + 6 * k[:, None] + np.arange(6)
        E.add_grid(rows, ix[:-1], Ad.ravel())
        E.add_grid(rows, iv, Bd.ravel())
        E.add(rows, ix[1:], -1.0)
        if ctx.spec.attitude and ctx.spec.thrust_turn:
            J = np.zeros((N, 6, 10)) if d.Bd_attitude is None else d.Bd_attitude
            Sa, ts = ctx.S.attitude, ctx.S.torque_Nm
            E.add_grid(rows, ctx.V["dxa"][:-1],
                       (J[:, :, :7] * Sa[None, None, :] / St[None, :, None]).ravel())
            E.add_grid(rows, ctx.V["dm"], (J[:, :, 7:] * ts / St[None, :, None]).ravel())


class AttitudeDynamics:
    """Servicer attitude ``[w, q]`` and torque: initial state and linearized dynamics."""

    name = "attitude_dynamics"

    def applies(self, spec: SubproblemSpec) -> bool:
        return spec.attitude

    def declare(self, spec: SubproblemSpec, V: VarSpace) -> None:
        N = spec.n_intervals
        V.add("dxa", (N + 1, 7), state=True)
        V.add("dm", (N, 3))
        if spec.virtual_control:
            V.add("nu_pos", (N, 7), "slack")
            V.add("nu_neg", (N, 7), "slack")

    def cone_kinds(self, spec: SubproblemSpec, cones: frozenset[ConeKind]) -> set[ConeKind]:
        return {ConeKind.ZERO}

    def emit(self, E: Emitter, d: SubproblemData, ctx: Context) -> None:
        N, Sa, ts = ctx.spec.n_intervals, ctx.S.attitude, ctx.S.torque_Nm
        assert d.xa0 is not None and d.Aa is not None and d.Ba is not None
        assert d.ca is not None
        rxa, rm = ctx.ref["xa"], ctx.ref["m"]
        ia, im = ctx.V["dxa"], ctx.V["dm"]
        k = np.arange(N)
        Aa = d.Aa * Sa[None, None, :] / Sa[None, :, None]
        Ba = d.Ba * ts / Sa[None, :, None]
        a0 = d.xa0 / Sa - rxa[0]
        r0 = E.block(7, a0, a0)
        E.add(r0 + np.arange(7), ia[0], 1.0)
        c = (np.einsum("kij,kj->ki", Aa, rxa[:-1]) + np.einsum("kij,kj->ki", Ba, rm)
             + d.ca / Sa - rxa[1:])
        rhs = -c.ravel()
        r0 = E.block(7 * N, rhs, rhs)
        rows = r0 + 7 * k[:, None] + np.arange(7)
        E.add_grid(rows, ia[:-1], Aa.ravel())
        E.add_grid(rows, im, Ba.ravel())
        E.add(rows, ia[1:], -1.0)
        if ctx.spec.virtual_control:
            E.add(rows, ctx.V["nu_pos"], 1.0)
            E.add(rows, ctx.V["nu_neg"], -1.0)

    def violation(self, spec: SubproblemSpec, p: NonlinearPoint, S: Scaling) -> Violation:
        """The defects of the nonlinear attitude dynamics (module docstring)."""
        assert p.defects is not None
        defects = np.abs(p.defects)
        return Violation({self.name: float((defects / S.attitude).sum())}, float(defects.max()))
