"""Keep-out block: ``n_k . rho_k >= r - s_k`` at the nodes and the interval midpoints.

``n_k`` is the unit normal of the keep-out sphere at the reference (the tangent half-space:
an inner approximation of the sphere's outside); the midpoint position is
``rho(t_k + dt/2) = [Ad_half x_k + Bd_half v_k]_{1:3}``.  Slacks ``s >= 0`` (penalized) keep
every subproblem feasible.

Nonlinear violation (the SCP's merit): ``sum max(0, r - |rho|) / S.position_m`` over the
true positions at the nodes 0..N and the interval midpoints.
"""

from __future__ import annotations

import numpy as np

from mpc_docking.opt.blocks.base import Context, Emitter, NonlinearPoint, VarSpace, Violation
from mpc_docking.opt.problem import ConeKind, Scaling, SubproblemData, SubproblemSpec


class Keepout:
    """Keep-out half-spaces at the nodes and midpoints (lower-bounded rows)."""

    name = "keepout"

    def applies(self, spec: SubproblemSpec) -> bool:
        return spec.keepout

    def declare(self, spec: SubproblemSpec, V: VarSpace) -> None:
        N = spec.n_intervals
        V.add("s_nodes", (N + 1,), "slack")
        V.add("s_mid", (N,), "slack")

    def cone_kinds(self, spec: SubproblemSpec, cones: frozenset[ConeKind]) -> set[ConeKind]:
        return {ConeKind.NONNEG}

    def emit(self, E: Emitter, d: SubproblemData, ctx: Context) -> None:
        N, St, fs, sp_ = ctx.spec.n_intervals, ctx.S.translation, ctx.S.force_N, ctx.S.position_m
        assert d.normal_nodes is not None and d.normal_mid is not None
        rx, rv = ctx.ref["x"], ctx.ref["v"]
        ix, iv = ctx.V["dx"], ctx.V["dv"]
        k = np.arange(N)
        r_k = d.keepout_m / sp_
        n_nodes = d.normal_nodes * St[:3] / sp_
        k_nodes = np.sum(n_nodes * rx[:, :3], axis=1)
        r0 = E.block(N + 1, r_k - k_nodes, np.inf)
        rows = r0 + np.arange(N + 1)
        E.add_grid(rows[:, None], ix[:, :3], n_nodes.ravel())
        E.add(rows, ctx.V["s_nodes"], 1.0)
        gx = np.einsum("ki,kij->kj", d.normal_mid, d.Ad_half[:, :3, :]) * St / sp_
        gv = np.einsum("ki,kij->kj", d.normal_mid, d.Bd_half[:, :3, :]) * fs / sp_
        k_mid = np.sum(gx * rx[:-1], axis=1) + np.sum(gv * rv, axis=1)
        r0 = E.block(N, r_k - k_mid, np.inf)
        rows = r0 + k
        E.add_grid(rows[:, None], ix[:-1], gx.ravel())
        E.add_grid(rows[:, None], iv, gv.ravel())
        E.add(rows, ctx.V["s_mid"], 1.0)

    def violation(self, spec: SubproblemSpec, p: NonlinearPoint, S: Scaling) -> Violation:
        """The depth of the keep-out points inside the sphere (module docstring)."""
        pos = p.positions  # |rho| as np.linalg.norm computes it, without its dispatch
        inside = np.maximum(0.0, p.keepout_m - np.sqrt((pos * pos).sum(axis=1)))
        return Violation({self.name: float(inside.sum() / S.position_m)}, float(inside.max()))
