"""Terminal-condition block, up to the slack ``e = e+ - e-`` (penalized: ``||e||_1``).

* ``docking``: the docking points meet in position and velocity, linearized in ``q_N, w_N``:
  ``rho_N + Fp q_N + cp = e_p`` and ``rho_dot_N + Gq q_N + Gw w_N + cv = e_v``;
* ``synchronized``: also the port frames mated (the relative-attitude error, roll included),
  ``Fa q_N + c_axis = e_a``, and the
  angular velocities equal, ``Hq q_N + Hw w_N + c_rate = e_w``;
* ``state``: a fixed final translational state ``x_N = x_final + e`` (3-DOF rendezvous).

Nonlinear violation (the SCP's merit): the model's terminal residuals
(:attr:`~mpc_docking.opt.blocks.base.NonlinearPoint.terminal`) in groups of three,
``sum |r_p| / S.position_m + sum |r_v| / S.velocity_mps`` (+ ``sum |r_a| +
sum |r_w| / S.rate_radps`` synchronized), three terms of the merit.
"""

from __future__ import annotations

import numpy as np

from mpc_docking.opt.blocks.base import Context, Emitter, NonlinearPoint, VarSpace, Violation
from mpc_docking.opt.problem import ConeKind, Scaling, SubproblemData, SubproblemSpec


class Terminal:
    """Terminal conditions (equality rows with the split slack)."""

    name = "terminal"

    def applies(self, spec: SubproblemSpec) -> bool:
        return True

    def declare(self, spec: SubproblemSpec, V: VarSpace) -> None:
        if spec.terminal != "state" and not spec.attitude:
            raise ValueError(f"terminal={spec.terminal!r} needs the attitude states")
        V.add("e_pos", (6,), "slack")
        V.add("e_neg", (6,), "slack")
        if spec.terminal == "synchronized":
            V.add("e2_pos", (6,), "slack")
            V.add("e2_neg", (6,), "slack")

    def cone_kinds(self, spec: SubproblemSpec, cones: frozenset[ConeKind]) -> set[ConeKind]:
        return {ConeKind.ZERO}

    def emit(self, E: Emitter, d: SubproblemData, ctx: Context) -> None:
        spec, S, V = ctx.spec, ctx.S, ctx.V
        N = spec.n_intervals
        rx, ix = ctx.ref["x"], V["dx"]
        e6 = np.arange(6)
        if spec.terminal == "state":
            assert d.x_final is not None
            rhs = -(rx[-1] - d.x_final / S.translation)
            r0 = E.block(6, rhs, rhs)
            rows = r0 + e6
            E.add(rows, ix[N], 1.0)
            E.add(rows, V["e_pos"], -1.0)
            E.add(rows, V["e_neg"], 1.0)
            return
        assert d.Fp is not None and d.cp is not None and d.Gq is not None
        assert d.Gw is not None and d.cv is not None
        sp_, sv, sw = S.position_m, S.velocity_mps, S.rate_radps
        rxa, ia = ctx.ref["xa"], V["dxa"]
        Fp, Gq, Gw = d.Fp / sp_, d.Gq / sv, d.Gw * sw / sv
        cp_ = rx[-1, :3] + Fp @ rxa[-1, 3:] + d.cp / sp_
        cv_ = rx[-1, 3:] + Gq @ rxa[-1, 3:] + Gw @ rxa[-1, :3] + d.cv / sv
        rhs = -np.concatenate([cp_, cv_])
        r0 = E.block(6, rhs, rhs)
        rows = r0 + e6
        E.add(rows, ix[N], 1.0)
        E.add_grid(rows[:3, None], ia[N, None, 3:], Fp.ravel())
        E.add_grid(rows[3:, None], ia[N, None, 3:], Gq.ravel())
        E.add_grid(rows[3:, None], ia[N, None, :3], Gw.ravel())
        E.add(rows, V["e_pos"], -1.0)
        E.add(rows, V["e_neg"], 1.0)
        if spec.terminal == "synchronized":
            assert d.Fa is not None and d.c_axis is not None and d.Hq is not None
            assert d.Hw is not None and d.c_rate is not None
            Hq, Hw = d.Hq / sw, d.Hw  # rate rows in units of rate_radps
            c_axis = d.Fa @ rxa[-1, 3:] + d.c_axis
            c_rate = Hq @ rxa[-1, 3:] + Hw @ rxa[-1, :3] + d.c_rate / sw
            rhs = -np.concatenate([c_axis, c_rate])
            r0 = E.block(6, rhs, rhs)
            rows = r0 + e6
            E.add_grid(rows[:3, None], ia[N, None, 3:], d.Fa.ravel())
            E.add_grid(rows[3:, None], ia[N, None, 3:], Hq.ravel())
            E.add_grid(rows[3:, None], ia[N, None, :3], Hw.ravel())
            E.add(rows, V["e2_pos"], -1.0)
            E.add(rows, V["e2_neg"], 1.0)

    def violation(self, spec: SubproblemSpec, p: NonlinearPoint, S: Scaling) -> Violation:
        """The terminal residuals, scaled per group of three (module docstring)."""
        r = np.abs(p.terminal)
        terms = {"terminal.position": float(r[:3].sum() / S.position_m),
                 "terminal.velocity": float(r[3:6].sum() / S.velocity_mps)}
        if spec.terminal == "synchronized":
            terms["terminal.synchronization"] = float(r[6:9].sum() + r[9:12].sum() / S.rate_radps)
        assert r.size == (12 if spec.terminal == "synchronized" else 6)
        return Violation(terms, float(r.max()))
