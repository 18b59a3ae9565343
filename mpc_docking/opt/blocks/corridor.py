"""Approach-corridor block (``spec.corridor``): a cone around the target's port axis.

At the nodes k = 1..N, with ``u_k`` the port axis (unit, LVLH) and the activation weight
``a_k`` in {0, 1}: ``a_k ||(I - u_k u_k^T) rho_k|| <= a_k tan(alpha) u_k . rho_k + (1 - a_k)
+ s_k`` -- a second-order cone with apex at the target CoM, half-angle alpha, multiplied by
``a_k`` so that an inactive node is unconstrained (and, by ``1 - a_k``, strictly feasible:
an interior-point solver reported "inaccurate" at the apex), up to a slack ``s_k >= 0``.

A backend without second-order cones gets the polyhedral inner approximation by
K = :data:`~mpc_docking.opt.problem.CORRIDOR_PLANES` planes,
``a_k b_j . rho_k <= a_k tan(alpha) cos(pi/K) u_k . rho_k + s_k`` for K unit vectors ``b_j``
orthogonal to ``u_k`` (the inscribed regular K-gon of the cone's cross-section,
:func:`~mpc_docking.opt.problem.corridor_planes`).  The cone is homogeneous in ``rho``: it is
posed on the internal position units as it is (the slack in position units).

Nonlinear violation (the SCP's merit): ``sum a_k max(0, ||(I - u_k u_k^T) rho_k|| -
tan(alpha) u_k . rho_k) / S.position_m`` on the true positions (:func:`corridor_violation`).
"""

from __future__ import annotations

import numpy as np

from mpc_docking.opt.blocks.base import Context, Emitter, NonlinearPoint, VarSpace, Violation
from mpc_docking.opt.problem import (
    ConeKind,
    FloatArray,
    Scaling,
    SubproblemData,
    SubproblemSpec,
    corridor_planes,
)


def corridor_violation(rho: FloatArray, axis: FloatArray, tan: float) -> FloatArray:
    """Cone violation ``max(0, ||(I - u u^T) rho|| - tan(alpha) u . rho)`` per row, m."""
    u = axis / np.linalg.norm(axis, axis=-1, keepdims=True)
    along = np.sum(u * rho, axis=-1)
    lateral = np.linalg.norm(rho - along[..., None] * u, axis=-1)
    out: FloatArray = np.maximum(0.0, lateral - tan * along)
    return out


class Corridor:
    """Approach corridor: second-order cones, or their polyhedral inner approximation."""

    name = "corridor"

    def applies(self, spec: SubproblemSpec) -> bool:
        return spec.corridor

    def declare(self, spec: SubproblemSpec, V: VarSpace) -> None:
        V.add("s_cor", (spec.n_intervals,), "slack")

    def cone_kinds(self, spec: SubproblemSpec, cones: frozenset[ConeKind]) -> set[ConeKind]:
        return {ConeKind.SOC} if ConeKind.SOC in cones else {ConeKind.NONNEG}

    def emit(self, E: Emitter, d: SubproblemData, ctx: Context) -> None:
        N = ctx.spec.n_intervals
        assert d.corridor_axis is not None and d.corridor_active is not None
        u = d.corridor_axis[1:] / np.linalg.norm(d.corridor_axis[1:], axis=1, keepdims=True)
        act = np.asarray(d.corridor_active[1:], dtype=float)
        ref = ctx.ref["x"][1:, :3]
        tan = float(d.corridor_tan)
        D = ctx.V["dx"][1:, :3]
        isc = ctx.V["s_cor"]
        k = np.arange(N)
        if ConeKind.SOC not in ctx.cones:
            for h in corridor_planes(u, act, tan):
                r0 = E.block(N, -np.inf, -np.sum(h * ref, axis=1))
                rows = r0 + k
                E.add_grid(rows[:, None], D, h.ravel())
                E.add(rows, isc, -1.0)
            return
        P = act[:, None, None] * (np.eye(3)[None] - u[:, :, None] * u[:, None, :])
        c_cor = np.einsum("kij,kj->ki", P, ref)
        g = (act * tan)[:, None] * u
        k_cor = np.sum(g * ref, axis=1) + (1.0 - act)
        # e_k = [g.D + s + k_cor ; P D + c_cor] in the cone, k = 1..N
        r0 = E.cones(N, 4, np.concatenate([k_cor[:, None], c_cor], axis=1))
        first = r0 + 4 * k
        E.cone_add(np.repeat(first[:, None], 3, axis=1), D, g.ravel())
        E.cone_add(first, isc, 1.0)
        lat = first[:, None] + 1 + np.arange(3)  # (N, 3) rows of the lateral part
        E.cone_add(np.repeat(lat[:, :, None], 3, axis=2),
                   np.repeat(D[:, None, :], 3, axis=1), P.ravel())

    def violation(self, spec: SubproblemSpec, p: NonlinearPoint, S: Scaling) -> Violation:
        """The active nodes' distance outside the cone (module docstring)."""
        assert p.corridor_rho is not None and p.corridor_axis is not None
        assert p.corridor_active is not None
        cone = p.corridor_active * corridor_violation(p.corridor_rho, p.corridor_axis,
                                                      p.corridor_tan)
        return Violation({self.name: float(np.sum(cone)) / S.position_m}, float(np.max(cone)))
