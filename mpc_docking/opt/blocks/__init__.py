"""The convex subproblem, described once, block by block.

:data:`BLOCKS` lists every block in assembly order; a spec has the blocks whose ``applies``
holds.  :class:`Description` declares their variables once and assembles, for the data of
one solve and the cone kinds a backend accepts, a :class:`ConicProblem`:
``min 0.5 z' diag(p) z + q' z + const`` subject to the rows ``lo <= A z <= hi`` and the
second-order cones ``G z + h in K``, with the tags of the blocks every row, cone and cost
term came from.  The backends (:mod:`mpc_docking.opt.backends`) solve that and nothing else:
none of them re-states a constraint.  :func:`nonlinear_violation` sums the blocks' violations
of the nonlinear problem (the SCP's merit) at the model's functions of a trajectory.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from mpc_docking.opt.blocks.base import (
    EQ,
    Block,
    Context,
    Emitter,
    IntArray,
    NonlinearPoint,
    Pattern,
    VarSpace,
    Violation,
)
from mpc_docking.opt.blocks.boxes import ThrustBox, TorqueBox
from mpc_docking.opt.blocks.corridor import Corridor
from mpc_docking.opt.blocks.costs import ThrustCost, TorqueCost, TrustRegion
from mpc_docking.opt.blocks.dynamics import AttitudeDynamics, Dynamics
from mpc_docking.opt.blocks.keepout import Keepout
from mpc_docking.opt.blocks.penalties import Penalties
from mpc_docking.opt.blocks.terminal import Terminal
from mpc_docking.opt.problem import (
    ConeKind,
    FloatArray,
    Scaling,
    SubproblemData,
    SubproblemSolution,
    SubproblemSpec,
)

BLOCKS: tuple[Block, ...] = (
    Dynamics(), AttitudeDynamics(), Terminal(), ThrustBox(), TorqueBox(), Keepout(),
    Corridor(), TrustRegion(), ThrustCost(), TorqueCost(), Penalties(),
)
"""Every block, in assembly order (the penalties last: they bound every declared slack)."""


@dataclass
class ConicProblem:
    """One assembled subproblem (module docstring); internal units of the scaling."""

    n: int
    p: FloatArray
    q: FloatArray
    const: float
    A_vals: FloatArray
    """Values of the row entries, in the order of ``pattern.rows`` / ``pattern.cols``."""
    lo: FloatArray
    hi: FloatArray
    G_vals: FloatArray
    """Values of the cone entries (``pattern.cone_rows`` / ``pattern.cone_cols``)."""
    h: FloatArray
    pattern: Pattern
    """Structure (fixed by the spec and the cone kinds: the same object every assembly)."""
    slack_cols: IntArray
    """Columns of the penalized slacks."""
    bound_rows: IntArray
    """Rows ``s >= 0`` of the slacks (the penalties block)."""
    ref: dict[str, FloatArray]
    """The reference in internal units (``x``, ``v``, ``xa``, ``m``)."""
    kinds: frozenset[ConeKind]
    """The cone kinds present."""
    blocks: tuple[str, ...]
    """The names of the description's blocks (every one must be in a backend's problem)."""
    state_nodes: IntArray
    """The node 0..N of every column that is a state of the dynamics, -1 for the others (the
    stage structure of the optimal-control problem, for a Riccati-based backend)."""

    @property
    def n_rows(self) -> int:
        return int(self.lo.size)

    def tags(self) -> set[str]:
        """The blocks that wrote rows, cones, variables or costs into this problem."""
        pat = self.pattern
        return ({t for t, _, n in pat.row_tags if n} | {t for t, _, n in pat.cone_tags if n}
                | set(pat.cost_tags))


class Description:
    """The blocks of one spec, their variables, and their assembly (module docstring)."""

    def __init__(self, spec: SubproblemSpec, scaling: Scaling) -> None:
        self.spec, self.S = spec, scaling
        self.blocks = tuple(b for b in BLOCKS if b.applies(spec))
        V = VarSpace()
        for b in self.blocks:
            V.owner = b.name
            b.declare(spec, V)
        V.finish()
        self.V = V
        self._patterns: dict[frozenset[ConeKind], Pattern] = {}

    def cone_kinds(self, accepted: frozenset[ConeKind]) -> dict[str, set[ConeKind]]:
        """The cone kinds each block emits for a backend accepting ``accepted``."""
        return {b.name: b.cone_kinds(self.spec, accepted) for b in self.blocks}

    def references(self, d: SubproblemData) -> dict[str, FloatArray]:
        """The reference in internal units."""
        S = self.S
        ref = {"x": d.ref_x / S.translation, "v": d.ref_v / S.force_N}
        if self.spec.attitude:
            assert d.ref_xa is not None and d.ref_m is not None
            ref["xa"] = d.ref_xa / S.attitude
            ref["m"] = d.ref_m / S.torque_Nm
        return ref

    def assemble(self, d: SubproblemData, accepted: frozenset[ConeKind]) -> ConicProblem:
        """The problem of the data ``d`` for a backend accepting the cone kinds ``accepted``
        (a block with a choice of forms takes the one the backend can solve)."""
        kinds = frozenset().union(*self.cone_kinds(accepted).values())
        key = frozenset(accepted)
        ref = self.references(d)
        ctx = Context(self.spec, self.S, self.V, ref, key)
        E = Emitter(self.V.n, self._patterns.get(key))
        for b in self.blocks:
            E.tag = b.name
            b.emit(E, d, ctx)
        pat = E.freeze()
        self._patterns.setdefault(key, pat)
        bound = [np.arange(s, s + n) for t, s, n in pat.row_tags if t == "penalties"]
        cat = np.concatenate
        return ConicProblem(
            n=self.V.n, p=E.p, q=E.q, const=E.const,
            A_vals=cat(E.v) if E.v else np.zeros(0), lo=cat(E.lo) if E.lo else np.zeros(0),
            hi=cat(E.hi) if E.hi else np.zeros(0), G_vals=cat(E.cv) if E.cv else np.zeros(0),
            h=cat(E.h) if E.h else np.zeros(0), pattern=self._patterns[key],
            slack_cols=self.V.columns("slack"),
            bound_rows=cat(bound) if bound else np.zeros(0, dtype=np.int64), ref=ref,
            kinds=kinds, blocks=tuple(b.name for b in self.blocks),
            state_nodes=self.V.state_nodes())

    # ------------------------------------------------------------------------------
    def solution(self, z: FloatArray, prob: ConicProblem, d: SubproblemData, status: str,
                 elapsed: float, iterations: int) -> SubproblemSolution:
        """The solution in physical units from ``z`` (internal units)."""
        V, S, spec = self.V, self.S, self.spec
        ref = prob.ref

        def val(name: str) -> FloatArray:
            out: FloatArray = z[V[name]]
            return out

        x = (ref["x"] + val("dx")) * S.translation
        v = (ref["v"] + val("dv")) * S.force_N
        xa = m = nu = None
        if spec.attitude:
            xa = (ref["xa"] + val("dxa")) * S.attitude
            m = (ref["m"] + val("dm")) * S.torque_Nm
            if spec.virtual_control:
                nu = (val("nu_pos") - val("nu_neg")) * S.attitude
        penalty_l1 = float(np.abs(z[prob.slack_cols]).sum())
        e = val("e_pos") - val("e_neg")
        terminal = e * (S.translation if spec.terminal == "state" else np.array(
            [S.position_m] * 3 + [S.velocity_mps] * 3))
        if spec.terminal == "synchronized":
            e2 = val("e2_pos") - val("e2_neg")
            terminal = np.concatenate([terminal, e2[:3], e2[3:] * S.rate_radps])
        keepout = (np.concatenate([val("s_nodes"), val("s_mid")]) * S.position_m
                   if spec.keepout else None)
        corridor = val("s_cor") * S.position_m if spec.corridor else None
        wt = np.asarray(d.w_thrust, dtype=float)
        if spec.thrust_cost == "quadratic":
            thrust = float(wt @ (v**2).sum(axis=1))
        elif spec.thrust_cost == "l2":
            thrust = float(wt @ np.linalg.norm(v, axis=1))
        else:
            thrust = float(wt @ np.abs(v).sum(axis=1))
        torque = 0.0
        if m is not None:
            assert d.w_torque is not None
            torque = float(np.asarray(d.w_torque, dtype=float) @ (m**2).sum(axis=1))
        cost_total = float(0.5 * z @ (prob.p * z) + prob.q @ z + prob.const)
        return SubproblemSolution(
            status=status, x=x, v=v, xa=xa, m=m, virtual_control=nu, keepout_slack_m=keepout,
            terminal_slack=terminal, cost_total=cost_total, cost=thrust + torque,
            penalty_l1=penalty_l1, solve_time_s=elapsed, iterations=iterations,
            corridor_slack_m=corridor)

    def deviation(self, x: FloatArray, v: FloatArray, xa: FloatArray | None,
                  m: FloatArray | None, prob: ConicProblem) -> FloatArray:
        """``z - z_ref`` (internal units) of a trajectory's states and controls, zero for
        every other variable (a primal warm start)."""
        V, S, ref = self.V, self.S, prob.ref
        z = np.zeros(self.V.n)
        z[V["dx"]] = x / S.translation - ref["x"]
        z[V["dv"]] = v / S.force_N - ref["v"]
        if self.spec.attitude and xa is not None and m is not None:
            z[V["dxa"]] = xa / S.attitude - ref["xa"]
            z[V["dm"]] = m / S.torque_Nm - ref["m"]
        return z


MERIT_ORDER = ("attitude_dynamics", "keepout", "thrust_box", "terminal.position",
               "terminal.velocity", "corridor", "terminal.synchronization")
"""The order of the terms in the sum of the merit's ``V`` (then any other term, in block
order).  Floating-point addition is not associative: this is the order in which ``V`` was
summed before the blocks held their violations, so that it is bitwise what it was and the
SCP's accept/reject decisions and trust-weight updates -- and with them the plans and the
closed-loop runs -- are unchanged (summed in block order, V differed by one unit in the last
place on some trajectories, and a corridor closed loop's cost by 7e-7 relative)."""


def nonlinear_violation(spec: SubproblemSpec, p: NonlinearPoint, S: Scaling) -> Violation:
    """The nonlinear problem's violation at ``p``: every scaled L1 term of the blocks of
    ``spec``, their sum (``l1``, the merit's ``V``, in :data:`MERIT_ORDER`) and the largest
    single violation of any of them (physical units; NaN if any is NaN)."""
    terms: dict[str, float] = {}
    worst = 0.0
    for b in _applying(spec):
        v = b.violation(spec, p, S)
        if v is not None:
            terms.update(v.terms)
            w = float(v.worst)
            worst = w if w > worst or w != w else worst  # a NaN stays (max() would drop it)
    order = [*MERIT_ORDER, *(k for k in terms if k not in MERIT_ORDER)]
    return Violation({k: terms[k] for k in order if k in terms}, worst)


@functools.lru_cache(maxsize=64)
def _applying(spec: SubproblemSpec) -> tuple[Block, ...]:
    """The blocks of ``spec``, in block order (a spec is frozen: found once per spec, not
    twice per SCP iteration)."""
    return tuple(b for b in BLOCKS if b.applies(spec))


def equality_rows(prob: ConicProblem) -> IntArray:
    """Rows of ``prob`` that are equalities."""
    return np.flatnonzero(prob.pattern.kinds == EQ)


__all__ = ["BLOCKS", "MERIT_ORDER", "ConicProblem", "Description", "NonlinearPoint",
           "Violation", "equality_rows", "nonlinear_violation"]
