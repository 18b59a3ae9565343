"""Box blocks: the thrust box and the torque box.

* ``thrust_box``: ``|R^T v[k]| <= v_max`` componentwise at both ends of each interval
  (``spec.thrust_box = "rotated"``), the bilinear body-frame thrust linearized about the
  reference, ``R_ref^T v + d(R^T v_ref)/dq dq`` (data ``Jq_start``, ``Jq_end``; with
  ``spec.attitude`` and ``spec.thrust_box_attitude``), or ``|v[k]| <= v_max`` (``"lvlh"``).
* ``torque_box`` (``spec.attitude``): ``|m[k]| <= m_max`` componentwise.

Nonlinear violation (the SCP's merit): the body-frame thrust in the true rotation,
``sum max(0, |b| - v_max) / v_max`` over both ends of every interval (the rotated box; the
LVLH box and the torque box bound the controls themselves: no term).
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


class ThrustBox:
    """Thrust bound, body frame (rotated) or LVLH (two-sided rows)."""

    name = "thrust_box"

    def applies(self, spec: SubproblemSpec) -> bool:
        return True

    def declare(self, spec: SubproblemSpec, V: VarSpace) -> None:
        pass

    def cone_kinds(self, spec: SubproblemSpec, cones: frozenset[ConeKind]) -> set[ConeKind]:
        return {ConeKind.NONNEG}

    def emit(self, E: Emitter, d: SubproblemData, ctx: Context) -> None:
        spec, fs = ctx.spec, ctx.S.force_N
        N = spec.n_intervals
        rv, iv = ctx.ref["v"], ctx.V["dv"]
        vb = d.max_thrust_N / fs
        k = np.arange(N)
        if spec.thrust_box == "lvlh":
            r0 = E.block(3 * N, (-vb - rv).ravel(), (vb - rv).ravel())
            E.add(r0 + np.arange(3 * N), iv.ravel(), 1.0)
            return
        assert d.R_start is not None and d.R_end is not None
        coupled = spec.attitude and spec.thrust_box_attitude
        ia = ctx.V["dxa"] if coupled else None
        ends = ((d.R_start, d.Jq_start, 0), (d.R_end, d.Jq_end, 1))
        lim = np.tile(vb, N) if np.ndim(vb) else vb  # one bound per body axis, or one
        for R, Jq, shift in ends:
            RT = np.swapaxes(R, 1, 2)
            b = np.einsum("kij,kj->ki", RT, rv).ravel()
            r0 = E.block(3 * N, -lim - b, lim - b)
            rows = r0 + 3 * k[:, None] + np.arange(3)
            E.add_grid(rows, iv, RT.ravel())
            if ia is not None:
                iq = ia[shift:N + shift, 3:]
                E.add_grid(rows, iq, (np.zeros((N, 3, 4)) if Jq is None else Jq / fs).ravel())

    def violation(self, spec: SubproblemSpec, p: NonlinearPoint,
                  S: Scaling) -> Violation | None:
        """The body-frame thrust's excess over the bound (module docstring)."""
        if spec.thrust_box == "lvlh":
            return None
        box = np.maximum(0.0, np.abs(p.body_thrust) - p.max_thrust_N)
        # scaled by the largest axis bound (the force scale when every axis is lost)
        norm = float(np.max(p.max_thrust_N)) if np.ndim(p.max_thrust_N) else p.max_thrust_N
        if not norm > 0.0:
            norm = S.force_N
        return Violation({self.name: float(box.sum() / norm)}, float(box.max()))


class TorqueBox(NoViolation):
    """Torque bound (two-sided rows on the torque deviations)."""

    name = "torque_box"

    def applies(self, spec: SubproblemSpec) -> bool:
        return spec.attitude

    def declare(self, spec: SubproblemSpec, V: VarSpace) -> None:
        pass

    def cone_kinds(self, spec: SubproblemSpec, cones: frozenset[ConeKind]) -> set[ConeKind]:
        return {ConeKind.NONNEG}

    def emit(self, E: Emitter, d: SubproblemData, ctx: Context) -> None:
        N, rm = ctx.spec.n_intervals, ctx.ref["m"]
        mb = d.max_torque_Nm / ctx.S.torque_Nm
        r0 = E.block(3 * N, (-mb - rm).ravel(), (mb - rm).ravel())
        E.add(r0 + np.arange(3 * N), ctx.V["dm"].ravel(), 1.0)
