"""Slacks and exact penalties: every slack variable (keep-out, corridor, terminal, virtual
control, declared by the block it relaxes) is nonnegative and costs ``penalty`` per scaled
unit, ``lambda (||nu||_1 + ||s||_1 + ||e||_1)``."""

from __future__ import annotations

import numpy as np

from mpc_docking.opt.blocks.base import Context, Emitter, NoViolation, VarSpace
from mpc_docking.opt.problem import ConeKind, SubproblemData, SubproblemSpec


class Penalties(NoViolation):
    """Bounds ``s >= 0`` of every slack and its exact-penalty cost (the last block)."""

    name = "penalties"

    def applies(self, spec: SubproblemSpec) -> bool:
        return True

    def declare(self, spec: SubproblemSpec, V: VarSpace) -> None:
        pass

    def cone_kinds(self, spec: SubproblemSpec, cones: frozenset[ConeKind]) -> set[ConeKind]:
        return {ConeKind.NONNEG}

    def emit(self, E: Emitter, d: SubproblemData, ctx: Context) -> None:
        cols = ctx.V.columns("slack")
        r0 = E.block(cols.size, 0.0, np.inf)
        E.add(r0 + np.arange(cols.size), cols, 1.0)
        E.lin(cols, float(d.penalty))
