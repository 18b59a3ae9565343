"""Cost blocks: the trust region, the thrust cost and the torque cost.

* ``trust_region``: ``w_tr ||dz||^2`` on the scaled positions (nodes 1..N; node 0 is fixed),
  thrust, attitude states (nodes 1..N) and torques: the penalized trust region, posed on the
  deviations so that no constant ``w ||z_ref||^2`` costs the solver its absolute accuracy.
* ``thrust_cost``: ``sum_k wv_k ||v_k||^2`` (``"quadratic"``), ``sum_k wv_k ||v_k||_2``
  (``"l2"``: epigraph variables ``t_k`` and second-order cones ``t_k >= ||wv_k v_k||``) or
  ``sum_k wv_k ||v_k||_1`` (``"l1"``: ``t >= +-wv_k v_k`` componentwise, an LP).
* ``torque_cost`` (``spec.attitude``): ``sum_k wm_k ||m_k||^2``.

With ``z = z_ref + dz``: ``w ||z||^2 = w ||dz||^2 + 2 w z_ref . dz + w ||z_ref||^2`` (the
constant is kept: ``cost_total`` is the whole objective).
"""

from __future__ import annotations

import numpy as np

from mpc_docking.opt.blocks.base import Context, Emitter, NoViolation, VarSpace
from mpc_docking.opt.problem import ConeKind, SubproblemData, SubproblemSpec


class TrustRegion(NoViolation):
    """Quadratic trust-region penalty (diagonal cost terms)."""

    name = "trust_region"

    def applies(self, spec: SubproblemSpec) -> bool:
        return True

    def declare(self, spec: SubproblemSpec, V: VarSpace) -> None:
        pass

    def cone_kinds(self, spec: SubproblemSpec, cones: frozenset[ConeKind]) -> set[ConeKind]:
        return set()

    def emit(self, E: Emitter, d: SubproblemData, ctx: Context) -> None:
        w2 = 2.0 * float(d.w_trust)
        V = ctx.V
        E.quad(V["dx"][1:, :3], w2)
        E.quad(V["dv"], w2)
        if ctx.spec.attitude:
            E.quad(V["dxa"][1:], w2)
            E.quad(V["dm"], w2)


class ThrustCost(NoViolation):
    """Thrust cost: quadratic (diagonal), l2 (second-order cones) or l1 (rows)."""

    name = "thrust_cost"

    def applies(self, spec: SubproblemSpec) -> bool:
        return True

    def declare(self, spec: SubproblemSpec, V: VarSpace) -> None:
        N = spec.n_intervals
        if spec.thrust_cost == "l2":
            V.add("t_thrust", (N,))
        elif spec.thrust_cost == "l1":
            V.add("t_thrust", (N, 3))

    def cone_kinds(self, spec: SubproblemSpec, cones: frozenset[ConeKind]) -> set[ConeKind]:
        return {"quadratic": set(), "l2": {ConeKind.SOC},
                "l1": {ConeKind.NONNEG}}[spec.thrust_cost]

    def emit(self, E: Emitter, d: SubproblemData, ctx: Context) -> None:
        N, fs = ctx.spec.n_intervals, ctx.S.force_N
        rv, iv = ctx.ref["v"], ctx.V["dv"]
        wt = np.asarray(d.w_thrust, dtype=float)
        if ctx.spec.thrust_cost == "quadratic":
            w2 = wt * fs**2
            E.quad(iv, np.repeat(2.0 * w2, 3).reshape(N, 3))
            E.lin(iv, 2.0 * w2[:, None] * rv)
            E.constant(float(w2 @ np.sum(rv**2, axis=1)))
            return
        wv = wt * fs
        it = ctx.V["t_thrust"]
        E.lin(it, 1.0)
        k = np.arange(N)
        if ctx.spec.thrust_cost == "l2":
            # e_k = [t_k ; wv_k (v_ref,k + dv_k)]
            r0 = E.cones(N, 4, np.concatenate([np.zeros((N, 1)), wv[:, None] * rv], axis=1))
            first = r0 + 4 * k
            E.cone_add(first, it, 1.0)
            E.cone_add(first[:, None] + 1 + np.arange(3), iv, np.repeat(wv, 3))
            return
        # t >= wv (v_ref + dv) and t >= -wv (v_ref + dv), componentwise
        b = (wv[:, None] * rv).ravel()
        for sign in (1.0, -1.0):
            r0 = E.block(3 * N, sign * b, np.inf)
            rows = r0 + np.arange(3 * N)
            E.add(rows, it.ravel(), 1.0)
            E.add(rows, iv.ravel(), -sign * np.repeat(wv, 3))


class TorqueCost(NoViolation):
    """Quadratic torque cost (diagonal)."""

    name = "torque_cost"

    def applies(self, spec: SubproblemSpec) -> bool:
        return spec.attitude

    def declare(self, spec: SubproblemSpec, V: VarSpace) -> None:
        pass

    def cone_kinds(self, spec: SubproblemSpec, cones: frozenset[ConeKind]) -> set[ConeKind]:
        return set()

    def emit(self, E: Emitter, d: SubproblemData, ctx: Context) -> None:
        assert d.w_torque is not None
        N, ts = ctx.spec.n_intervals, ctx.S.torque_Nm
        rm, im = ctx.ref["m"], ctx.V["dm"]
        wm2 = np.asarray(d.w_torque, dtype=float) * ts**2
        E.quad(im, np.repeat(2.0 * wm2, 3).reshape(N, 3))
        E.lin(im, 2.0 * wm2[:, None] * rm)
        E.constant(float(wm2 @ np.sum(rm**2, axis=1)))
