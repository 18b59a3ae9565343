"""What a block writes into: the variable space and the emitter of rows, cones and costs.

A block (:class:`Block`) declares its variables (:meth:`Block.declare`) and emits, from the
subproblem data, its rows ``lo <= a.z <= hi`` (an equality when ``lo is hi``), its
second-order cones ``e_0 >= ||e_1:||`` of affine expressions ``e = G z + h``, and its cost
terms ``0.5 p_i z_i^2 + q_i z_i + c`` (diagonal quadratic, linear, constant)
(:meth:`Block.emit`).  Every variable is a deviation ``dz = z - z_ref`` from the reference
in the units of the subproblem's :class:`~mpc_docking.opt.problem.Scaling`; slack variables
are nonnegative and penalized (:mod:`mpc_docking.opt.blocks.penalties`).

A block also states its part of the *nonlinear* problem's violation for the SCP's merit
(:meth:`Block.violation`): from the model's functions at a trajectory (:class:`NonlinearPoint`,
evaluated by the model, e.g. :class:`~mpc_docking.guidance.docking.DockingLinearizer`), the scaled
L1 violation of its constraints and the largest single one (:class:`Violation`); a block whose
constraints the subproblem states exactly (linear dynamics, bounds on the controls) or that has
none (costs) has no violation term.

Everything a block writes is tagged with the block's name, so that a backend's problem can be
checked to hold every block of the description (no silent omission).  The sparsity pattern is
fixed by the spec and the accepted cone kinds: the first assembly records the entries' rows
and columns, later ones only their values, in the same order.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal, NamedTuple, Protocol

import numpy as np
from numpy.typing import NDArray

from mpc_docking.opt.problem import ConeKind, FloatArray, Scaling, SubproblemData, SubproblemSpec

IntArray = NDArray[np.int64]
VarKind = Literal["free", "slack"]
EQ, LO, HI, RANGE = 0, 1, 2, 3
"""Row kinds: equality, lower bound only, upper bound only, both bounds."""


@dataclass(frozen=True)
class Var:
    """One variable block of ``z``: its owner, shape, kind and first column."""

    name: str
    owner: str
    shape: tuple[int, ...]
    kind: VarKind
    offset: int
    state: bool = False
    """A state of the dynamics at the nodes 0..N (axis 0 of ``shape`` is the node)."""

    @property
    def size(self) -> int:
        return int(np.prod(self.shape))

    @property
    def index(self) -> IntArray:
        """Column of every entry, in the variable's shape."""
        return (self.offset + np.arange(self.size)).reshape(self.shape)


class VarSpace:
    """The variables of one subproblem, in the order the blocks declare them."""

    def __init__(self) -> None:
        self.vars: dict[str, Var] = {}
        self._index: dict[str, IntArray] = {}
        self._pending: list[tuple[str, str, tuple[int, ...], VarKind, bool]] = []
        self._columns: dict[str, IntArray] = {}
        self._state_nodes: IntArray | None = None
        self.n = 0
        self.owner = ""

    def add(self, name: str, shape: tuple[int, ...], kind: VarKind = "free", *,
            state: bool = False) -> None:
        """Declare a variable (its columns are laid out by :meth:`finish`); ``state``: a
        state of the dynamics, one row of ``shape`` per node 0..N (the stage structure a
        Riccati-based backend recovers, :meth:`state_nodes`)."""
        if name in self.vars or any(p[0] == name for p in self._pending):
            raise ValueError(f"variable {name!r} declared twice")
        self._pending.append((name, self.owner, shape, kind, state))

    def finish(self) -> None:
        """Lay out the declared variables: the free ones first, then the slacks, each in the
        order of declaration (the rows ``s >= 0`` that bound the slacks come in the same
        order).  The layout changes no optimum, only the solvers' rounding; the closed loop
        with OSQP is sensitive even to that (measured on the default scenario: cost 0.50297
        with this layout, 0.50461 with the slacks ordered keep-out, terminal, corridor; both
        docked) through its iteration-capped solves -- a known weakness, not a tuning."""
        free = [p for p in self._pending if p[3] == "free"]
        slack = [p for p in self._pending if p[3] == "slack"]
        for name, owner, shape, kind, state in free + slack:
            v = Var(name, owner, shape, kind, self.n, state)
            self.vars[name] = v
            index = v.index
            index.flags.writeable = False
            self._index[name] = index
            self.n += v.size
        self._pending = []

    def __getitem__(self, name: str) -> IntArray:
        """Columns of the variable ``name``, in its shape (read-only, computed once)."""
        return self._index[name]

    def __contains__(self, name: str) -> bool:
        return name in self.vars

    def state_nodes(self) -> IntArray:
        """The node of every column that is a state of the dynamics, -1 for the others
        (computed once, read-only)."""
        if self._state_nodes is None:
            nodes = np.full(self.n, -1, dtype=np.int64)
            for v in self.vars.values():
                if v.state:
                    nodes[v.index] = np.arange(v.shape[0]).reshape(
                        (-1,) + (1,) * (len(v.shape) - 1))
            nodes.flags.writeable = False
            self._state_nodes = nodes
        return self._state_nodes

    def columns(self, kind: VarKind) -> IntArray:
        """Columns of every variable of ``kind``, in order (computed once, read-only)."""
        if kind not in self._columns:
            parts = [v.index.ravel() for v in self.vars.values() if v.kind == kind]
            cols = np.concatenate(parts) if parts else np.zeros(0, dtype=np.int64)
            cols.flags.writeable = False
            self._columns[kind] = cols
        return self._columns[kind]


@dataclass
class Pattern:
    """The entries' structure of one assembly, for values-only re-assemblies."""

    sizes: list[int]
    rows: IntArray
    cols: IntArray
    kinds: IntArray
    cone_sizes: list[int]
    cone_rows: IntArray
    cone_cols: IntArray
    row_tags: list[tuple[str, int, int]]
    cone_tags: list[tuple[str, int, int]]
    cone_dims: list[int]
    cost_tags: set[str]


@dataclass
class Emitter:
    """Collects the rows, cones and costs of one assembly (module docstring)."""

    n: int
    cached: Pattern | None = None
    tag: str = ""
    r: list[IntArray] = field(default_factory=list)
    c: list[IntArray] = field(default_factory=list)
    v: list[FloatArray] = field(default_factory=list)
    lo: list[FloatArray] = field(default_factory=list)
    hi: list[FloatArray] = field(default_factory=list)
    kinds: list[IntArray] = field(default_factory=list)
    rows: int = 0
    cr: list[IntArray] = field(default_factory=list)
    cc: list[IntArray] = field(default_factory=list)
    cv: list[FloatArray] = field(default_factory=list)
    h: list[FloatArray] = field(default_factory=list)
    cone_rows_n: int = 0
    row_tags: list[tuple[str, int, int]] = field(default_factory=list)
    cone_tags: list[tuple[str, int, int]] = field(default_factory=list)
    cone_dims: list[int] = field(default_factory=list)
    cost_tags: set[str] = field(default_factory=set)

    def __post_init__(self) -> None:
        self.p = np.zeros(self.n)
        self.q = np.zeros(self.n)
        self.const = 0.0

    # -- linear rows ------------------------------------------------------------------
    def block(self, n_rows: int, lo: FloatArray | float, hi: FloatArray | float) -> int:
        """Start ``n_rows`` rows ``lo <= a.z <= hi`` (``lo is hi``: equalities); their
        first row.  The row kind follows from which bounds are finite, fixed by the spec."""
        start = self.rows
        self.rows += n_rows
        lo_a = _row_values(lo, n_rows)
        hi_a = lo_a if hi is lo else _row_values(hi, n_rows)
        self.lo.append(lo_a)
        self.hi.append(hi_a)
        if self.cached is not None:  # kinds and tags are the pattern's
            return start
        if hi is lo:
            kind = EQ
        elif np.isscalar(hi) and not np.isfinite(hi):
            kind = LO
        elif np.isscalar(lo) and not np.isfinite(lo):
            kind = HI
        else:
            kind = RANGE
        self.kinds.append(np.full(n_rows, kind))
        self.row_tags.append((self.tag, start, n_rows))
        return start

    def add(self, rows: IntArray, cols: IntArray, vals: FloatArray | float) -> None:
        """Entries ``a[rows[i], cols[i]] = vals[i]`` (a scalar value: the same for all)."""
        self._add(self.r, self.c, self.v, 0, rows, cols, vals)

    def add_grid(self, rows: IntArray, cols: IntArray, vals: FloatArray) -> None:
        """Entries at all pairs ``(rows[..., i], cols[..., j])``, values row-major."""
        if self.cached is not None:  # values only, in the pattern's order
            self.v.append(np.asarray(vals, dtype=float).ravel())
            return
        self._add(self.r, self.c, self.v, 0, *_grid(rows, cols), vals)

    # -- second-order cones -----------------------------------------------------------
    def cones(self, n_cones: int, dim: int, h: FloatArray) -> int:
        """Start ``n_cones`` cones of dimension ``dim``, ``e = G z + h`` (``h`` flat,
        cone after cone); their first row."""
        start = self.cone_rows_n
        self.cone_rows_n += n_cones * dim
        self.h.append(np.asarray(h, dtype=float).ravel())
        if self.cached is not None:
            return start
        self.cone_dims += [dim] * n_cones
        self.cone_tags.append((self.tag, start, n_cones * dim))
        return start

    def cone_add(self, rows: IntArray, cols: IntArray, vals: FloatArray | float) -> None:
        """Entries ``G[rows[i], cols[i]] = vals[i]``."""
        self._add(self.cr, self.cc, self.cv, 1, rows, cols, vals)

    # -- costs ------------------------------------------------------------------------
    def quad(self, cols: IntArray, p: FloatArray | float) -> None:
        """Add ``0.5 p z_i^2`` at ``cols`` (distinct columns)."""
        self.p[cols] += p
        self.cost_tags.add(self.tag)

    def lin(self, cols: IntArray, q: FloatArray | float) -> None:
        """Add ``q z_i`` at ``cols`` (distinct columns)."""
        self.q[cols] += q
        self.cost_tags.add(self.tag)

    def constant(self, c: float) -> None:
        self.const += float(c)
        self.cost_tags.add(self.tag)

    # ----------------------------------------------------------------------------------
    def _add(self, R: list[IntArray], C: list[IntArray], V: list[FloatArray], which: int,
             rows: IntArray, cols: IntArray, vals: FloatArray | float) -> None:
        if self.cached is not None:  # the pattern is known: values only
            sizes = self.cached.sizes if which == 0 else self.cached.cone_sizes
            size = sizes[len(V)]
            a = np.asarray(vals, dtype=float)
            V.append(a.ravel() if a.size == size else np.full(size, float(a)))
            return
        rows, cols = np.asarray(rows).ravel(), np.asarray(cols).ravel()
        R.append(rows)
        C.append(cols)
        V.append(np.broadcast_to(np.asarray(vals, dtype=float), rows.shape).ravel())

    def freeze(self) -> Pattern:
        """The pattern of this assembly (the cached one if it had one)."""
        if self.cached is not None:
            return self.cached

        def cat(parts: list[IntArray]) -> IntArray:
            return np.concatenate(parts) if parts else np.zeros(0, dtype=np.int64)

        return Pattern(
            sizes=[a.size for a in self.v], rows=cat(self.r), cols=cat(self.c),
            kinds=cat(self.kinds), cone_sizes=[a.size for a in self.cv], cone_rows=cat(self.cr),
            cone_cols=cat(self.cc), row_tags=list(self.row_tags), cone_tags=list(self.cone_tags),
            cone_dims=list(self.cone_dims), cost_tags=set(self.cost_tags))


def _row_values(bound: FloatArray | float, n_rows: int) -> FloatArray:
    """A block's bound as ``n_rows`` values: a scalar repeated, an array as it is (else
    broadcast); ``np.broadcast_to`` alone cost 10 us per call, a tenth of an assembly."""
    if isinstance(bound, float | int):
        return np.full(n_rows, float(bound))
    a = np.asarray(bound, dtype=float)
    return a if a.shape == (n_rows,) else np.broadcast_to(a, (n_rows,))


def _grid(rows: IntArray, cols: IntArray) -> tuple[IntArray, IntArray]:
    """All pairs (rows[..., i], cols[..., j]) of matching leading index, flattened."""
    r, c = np.broadcast_arrays(rows[..., :, None], cols[..., None, :])
    return r.ravel(), c.ravel()


@dataclass(frozen=True)
class NonlinearPoint:
    """The nonlinear problem's functions at one trajectory on N intervals, SI units: what the
    blocks' violations (:meth:`Block.violation`) are measured on."""

    defects: FloatArray | None
    """Attitude-dynamics defects ``flow(xa_k, m_k) - xa_{k+1}`` (N, 7), ``[w, q]`` units."""
    positions: FloatArray
    """The keep-out points: positions at the nodes 0..N, then at the interval midpoints
    (2N+1, 3), m, LVLH."""
    keepout_m: float
    body_thrust: FloatArray
    """Body-frame thrust in the true rotation at the interval starts (N rows), then at the
    interval ends (N rows), N."""
    max_thrust_N: float | FloatArray
    """Per body axis: one bound, or one per axis (3,)."""
    terminal: FloatArray
    """Terminal residuals: the docking points' position (m) and velocity (m/s) differences,
    and when synchronized the port-axis sum and the rate difference (rad/s) (6 or 12)."""
    corridor_rho: FloatArray | None = None
    """Corridor: positions at the nodes 1..N (N, 3), m; with the port axes ``corridor_axis``
    (N, 3), the activation weights ``corridor_active`` (N,) and ``tan(alpha)``."""
    corridor_axis: FloatArray | None = None
    corridor_active: FloatArray | None = None
    corridor_tan: float = 0.0


class Violation(NamedTuple):
    """One block's nonlinear violation: its scaled L1 sums (its parts of the merit's ``V``, by
    term name: the block's name, or ``block.part`` for a block of several) and its largest
    single violation, physical units."""

    terms: dict[str, float]
    worst: float

    @property
    def l1(self) -> float:
        """The whole scaled L1 violation: the terms added one by one, in their order (not
        ``sum()``, which compensates the rounding from Python 3.12 on)."""
        total = 0.0
        for value in self.terms.values():
            total += value
        return total


@dataclass(frozen=True)
class Context:
    """What every block's :meth:`Block.emit` sees besides the data: the spec, the scaling
    (internal units), the variables, the references in internal units and the cone kinds
    the backend accepts (a block with a choice of forms picks the one it can)."""

    spec: SubproblemSpec
    S: Scaling
    V: VarSpace
    ref: dict[str, FloatArray]
    cones: frozenset[ConeKind]


class NoViolation:
    """Mixin of a block without a nonlinear violation term: a cost, or constraints the
    subproblem states exactly (linear dynamics, bounds on the controls themselves)."""

    def violation(self, spec: SubproblemSpec, p: NonlinearPoint,
                  S: Scaling) -> Violation | None:
        return None


class Block(Protocol):
    """One part of the subproblem, written once (module docstring)."""

    name: str

    def applies(self, spec: SubproblemSpec) -> bool:
        """Whether the spec has this block."""
        ...

    def declare(self, spec: SubproblemSpec, V: VarSpace) -> None:
        """Declare this block's variables (``V.owner`` is set to the block's name)."""
        ...

    def cone_kinds(self, spec: SubproblemSpec, cones: frozenset[ConeKind]) -> set[ConeKind]:
        """The cone kinds this block emits given those a backend accepts."""
        ...

    def emit(self, E: Emitter, d: SubproblemData, ctx: Context) -> None:
        """Emit the block's rows, cones and cost terms for the data ``d``."""
        ...

    def violation(self, spec: SubproblemSpec, p: NonlinearPoint,
                  S: Scaling) -> Violation | None:
        """The nonlinear violation of this block's constraints at ``p`` (None: no term)."""
        ...
