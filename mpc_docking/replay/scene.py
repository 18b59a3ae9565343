"""The replay's scene: what is drawn where, computed once from a run (numpy and scipy only).

Frame: the target's LVLH frame centred on the target's centre of mass (x radial, y
along-track, z orbit normal), metres.  The servicer's CoM is at ``rho``; a body-fixed vector
``v`` of either body is at ``C(t) R(q) v`` from its CoM
(:func:`~mpc_docking.models.frames.body_to_lvlh`, ``q`` the logged body -> inertial
quaternion, scalar last).

Times: the run log's rows hold the truth at the *end* of their control period, ``t_k + Ts``;
the scene's states are ``[0, t_0 + Ts, ..., t_{K-1} + Ts]`` with the scenario's initial state
first (:func:`~mpc_docking.report.run.logged_trajectory`, as the run report's trajectory page).

Bodies (:func:`body_shape`): each body is drawn as a box inside its safety sphere (the
collision model: radius ``safety_radius_m``), shaped like the *equivalent uniform box* of its
principal inertias -- a uniform box with sides ``a_i`` has ``J_i = m (a_j^2 + a_k^2) / 12``,
so ``a_i ~ sqrt(J_j + J_k - J_i)`` -- each side at least :data:`MIN_ASPECT` of the longest (a
plate-like inertia such as diag(1000, 2000, 1000) kg m^2 stays a visible slab), scaled so
that the box's half-diagonal is the safety radius.  The scenarios' masses and inertias are
not those of one physical box (the seed's 100 kg servicer would be an 11 m plate), so the
box shows the inertia's *shape* at the collision model's *size*.  The docking port is at the
docking point ``d`` (``docking_point_body_m``), on a mast from the CoM.

Port frame: the scenario's (:mod:`mpc_docking.models.ports`: the port axis, out of the body,
and the clocking ("up") axis; a port given by its docking point alone is radial, its up
axis derived -- a port on body +y gets up = body +x, a port on +z gets up = +x).  The
capture conditions constrain the clocking (synchronized mode): the readout shows the roll
of the servicer's clocking from the mated one about the port axis.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from mpc_docking.models.attitude import rotation_matrix
from mpc_docking.models.frames import body_to_lvlh
from mpc_docking.models.ports import PortFrame, relative_port_attitudes

if TYPE_CHECKING:
    from mpc_docking.guidance.docking import DockingModel
    from mpc_docking.report.records import RunRecord

FloatArray = NDArray[np.float64]

RHO, MINUS, NDASH, DEG, MICRO = "\u03c1", "\u2212", "\u2013", "\u00b0", "\u00b5"
"""Characters of the labels (``rho``, minus, en dash, degree, micro), spelt as escapes."""

MIN_ASPECT = 0.2
"""Shortest side of a drawn body box as a fraction of its longest."""
PORT_ARROW_M = 0.6
"""Length of the drawn port-axis arrows beyond the docking point, m."""
UP_ARROW_M = 0.45
"""Length of the drawn clocking ("up") arrows from the docking point, m."""
ARROW_HEAD_M = 0.16
"""Room left for an arrow head, m."""

BOX_FACES = ((0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4),
             (1, 5, 7, 3))
"""The six faces of :meth:`BodyShape.corners_body` as corner indices (outward order)."""
BOX_TRIANGLES = tuple(tri for f in BOX_FACES for tri in ((f[0], f[1], f[2]),
                                                         (f[0], f[2], f[3])))
"""The twelve triangles of the six faces (for a triangle mesh)."""


@dataclass(frozen=True)
class BodyShape:
    """A body as drawn: its box and its port frame, in body axes (m)."""

    half_extents_m: FloatArray
    """Half sides of the box along body x, y, z, m."""
    port_body_m: FloatArray
    """The docking point ``d`` from the CoM, m."""
    port_axis_body: FloatArray
    """Unit port axis (out of the body)."""
    up_body: FloatArray
    """Unit clocking axis, perpendicular to the port axis (module docstring)."""

    def corners_body(self) -> FloatArray:
        """The box's eight corners (8, 3), m: corner ``i`` has the signs of the bits of ``i``
        (bit 2: x, bit 1: y, bit 0: z; set = +)."""
        signs = np.array([[1.0 if i & 4 else -1.0, 1.0 if i & 2 else -1.0,
                           1.0 if i & 1 else -1.0] for i in range(8)])
        out: FloatArray = signs * self.half_extents_m
        return out


def equivalent_box_proportions(inertia_kgm2: tuple[float, float, float] | FloatArray
                               ) -> FloatArray:
    """Side proportions of the uniform box with these principal inertias (largest side 1),
    each at least :data:`MIN_ASPECT`; a cube for a degenerate (all-zero) inertia."""
    J = np.asarray(inertia_kgm2, dtype=float)
    sides = np.sqrt(np.maximum([J[1] + J[2] - J[0], J[0] + J[2] - J[1], J[0] + J[1] - J[2]],
                               0.0))
    top = float(np.max(sides))
    if not np.isfinite(top) or top <= 0.0:
        return np.ones(3)
    out: FloatArray = np.maximum(sides / top, MIN_ASPECT)
    return out


def body_shape(inertia_kgm2: tuple[float, float, float], safety_radius_m: float,
               port: PortFrame) -> BodyShape:
    """The drawn body (module docstring): the equivalent-box proportions scaled to a
    half-diagonal of ``safety_radius_m`` (0.5 m when the radius is 0), and its port frame."""
    p = equivalent_box_proportions(inertia_kgm2)
    radius = safety_radius_m if safety_radius_m > 0.0 else 0.5
    return BodyShape(half_extents_m=radius * p / float(np.linalg.norm(p)),
                     port_body_m=np.asarray(port.position_body_m, dtype=float),
                     port_axis_body=np.asarray(port.axis_body, dtype=float),
                     up_body=np.asarray(port.up_body, dtype=float))


@dataclass(frozen=True)
class ReplayEvent:
    """One entry of summary.json ``events``."""

    t_s: float
    kind: str
    detail: str


@dataclass(frozen=True)
class Snapshot:
    """The scene at ``M`` instants (:meth:`ReplayScene.sample`); LVLH, SI units."""

    t_s: FloatArray
    """(M,) s."""
    rho_m: FloatArray
    """(M, 3) servicer CoM, m."""
    R_servicer: FloatArray
    """(M, 3, 3) servicer body -> LVLH."""
    R_target: FloatArray
    """(M, 3, 3) target body -> LVLH."""
    range_m: FloatArray
    """(M,) ``|rho|``, CoM to CoM, m."""
    closing_speed_mps: FloatArray
    """(M,) ``-d|rho|/dt``, m/s (positive: closing)."""
    docking_error_m: FloatArray
    """(M,) docking-point distance ``|rho + C R_S d_S - C R_T d_T|``, m."""
    attitude_error_deg: FloatArray
    """(M,) angle between the servicer's port axis and the reversed target port axis, deg."""
    clocking_deg: FloatArray
    """(M,) roll of the servicer's up axis from the target's about the target port axis,
    deg in (-180, 180] (informational: no capture condition)."""

    def __len__(self) -> int:
        return int(self.t_s.shape[0])

    def corners(self, shape: BodyShape, which: str) -> FloatArray:
        """(M, 8, 3) box corners of the servicer (``which="servicer"``, around ``rho``) or
        the target (around the origin), m."""
        R = self.R_servicer if which == "servicer" else self.R_target
        centre = self.rho_m if which == "servicer" else np.zeros_like(self.rho_m)
        out: FloatArray = centre[:, None, :] + np.einsum("mij,cj->mci", R,
                                                         shape.corners_body())
        return out

    def body_point(self, vector_body: FloatArray, which: str) -> FloatArray:
        """(M, 3) a body-fixed point of the servicer or the target in LVLH, m."""
        R = self.R_servicer if which == "servicer" else self.R_target
        centre = self.rho_m if which == "servicer" else np.zeros_like(self.rho_m)
        out: FloatArray = centre + np.einsum("mij,j->mi", R, vector_body)
        return out

    def direction(self, vector_body: FloatArray, which: str) -> FloatArray:
        """(M, 3) a body-fixed direction of the servicer or the target in LVLH."""
        R = self.R_servicer if which == "servicer" else self.R_target
        out: FloatArray = np.einsum("mij,j->mi", R, vector_body)
        return out


@dataclass(frozen=True)
class ReplayScene:
    """A docking run as the replay draws it (module docstring): the states, the bodies, the
    keep-out sphere, the outcome and the events.  Build with :func:`replay_scene`."""

    name: str
    status: str
    reason: str
    mode: str
    t_s: FloatArray
    """(K,) state times, s: 0, then the end of every control period."""
    x_lvlh: FloatArray
    """(K, 6) servicer-minus-target position and velocity, LVLH, m and m/s."""
    xa_servicer: FloatArray
    """(K, 7) ``[w, q]``: body rates (rad/s) and body -> inertial quaternion."""
    xa_target: FloatArray
    mean_motion_radps: float
    servicer: BodyShape
    target: BodyShape
    keepout_m: float
    t_capture_s: float | None
    events: tuple[ReplayEvent, ...]
    position_tol_m: float
    attitude_tol_deg: float
    control_period_s: float
    model: DockingModel
    """The run's docking model (constants; ``attitude_frame`` "inertial": the log's)."""

    @property
    def t_end_s(self) -> float:
        return float(self.t_s[-1])

    def logged(self) -> Snapshot:
        """The scene at every state (no interpolation)."""
        return self.sample(self.t_s)

    def sample(self, times: FloatArray) -> Snapshot:
        """The scene at ``times`` (clipped to the run): positions and the figures linear in
        time between states, attitudes by spherical interpolation of the quaternions
        (exact at the state times)."""
        from scipy.spatial.transform import Rotation, Slerp

        t = np.clip(np.asarray(times, dtype=float), self.t_s[0], self.t_s[-1])
        exact = self._figures()

        def interp(values: FloatArray) -> FloatArray:
            if self.t_s.size == 1:
                return np.repeat(values[:1], t.size, axis=0)
            cols = values.reshape(values.shape[0], -1)
            out = np.column_stack([np.interp(t, self.t_s, c) for c in cols.T])
            return out.reshape((t.size, *values.shape[1:]))

        def attitude(q: FloatArray) -> FloatArray:
            if self.t_s.size == 1:
                qs = np.repeat(q[:1], t.size, axis=0)
            else:
                qs = Slerp(self.t_s, Rotation.from_quat(q))(t).as_quat()
                # exact where a state is asked for (slerp rounds at the ulp level)
                hit = np.searchsorted(self.t_s, t)
                hit = np.minimum(hit, self.t_s.size - 1)
                same = self.t_s[hit] == t
                qs[same] = q[hit[same]]
            out: FloatArray = body_to_lvlh(qs, t, self.mean_motion_radps, "inertial")
            return out

        return Snapshot(
            t_s=t, rho_m=interp(self.x_lvlh[:, :3]),
            R_servicer=attitude(self.xa_servicer[:, 3:]),
            R_target=attitude(self.xa_target[:, 3:]),
            range_m=interp(exact["range_m"]),
            closing_speed_mps=interp(exact["closing_speed_mps"]),
            docking_error_m=interp(exact["docking_error_m"]),
            attitude_error_deg=interp(exact["attitude_error_deg"]),
            clocking_deg=interp(exact["clocking_deg"]))

    def _figures(self) -> dict[str, FloatArray]:
        """The readout figures at every state (from the states, with the package's own
        docking-point formula, :func:`~mpc_docking.guidance.docking.docking_point_errors`)."""
        from mpc_docking.guidance.docking import docking_point_errors
        from mpc_docking.models.frames import point_lvlh

        t, x = self.t_s, self.x_lvlh
        n = self.mean_motion_radps
        rho, rho_dot = x[:, :3], x[:, 3:]
        rng = np.linalg.norm(rho, axis=1)
        closing = -np.einsum("ki,ki->k", rho, rho_dot) / np.maximum(rng, 1e-12)
        ep, _ = docking_point_errors(self.model, t, x, self.xa_servicer, self.xa_target)
        a_s = point_lvlh(self.xa_servicer[:, 3:], self.servicer.port_axis_body, t, n, "inertial")
        a_t = point_lvlh(self.xa_target[:, 3:], self.target.port_axis_body, t, n, "inertial")
        cos = np.clip(np.einsum("ki,ki->k", a_s, -a_t), -1.0, 1.0)
        # roll of the servicer's clocking from the mated one about the port axis
        R_s = rotation_matrix(self.xa_servicer[:, 3:])
        R_t = rotation_matrix(self.xa_target[:, 3:])
        roll = np.degrees(relative_port_attitudes(R_s, R_t, *self.model.ports,
                                                  self.model.roll_offset_rad)[1])
        return {"range_m": rng, "closing_speed_mps": closing,
                "docking_error_m": np.linalg.norm(ep, axis=1),
                "attitude_error_deg": np.degrees(np.arccos(cos)), "clocking_deg": roll}

    def frame_indices(self, max_frames: int) -> NDArray[np.int64]:
        """Indices of at most ``max_frames`` states, evenly spaced, always with the first,
        the last and the capture instant (the states an interactive replay steps through)."""
        k = self.t_s.size
        if k <= max_frames:
            return np.arange(k, dtype=np.int64)
        idx = np.unique(np.round(np.linspace(0, k - 1, max_frames)).astype(np.int64))
        if self.t_capture_s is not None:
            c = int(np.argmin(np.abs(self.t_s - self.t_capture_s)))
            if c not in idx:
                idx[np.argmin(np.abs(idx - c))] = c
                idx = np.unique(idx)
        return idx

    def capture_index(self) -> int | None:
        """The state at the capture instant (``t_capture_s``), if the run captured."""
        if self.t_capture_s is None:
            return None
        return int(np.argmin(np.abs(self.t_s - self.t_capture_s)))


def _number(value: object) -> float:
    return float(value) if isinstance(value, int | float) else float("nan")


def replay_scene(record: RunRecord) -> ReplayScene:
    """The scene of a docking run (a :class:`~mpc_docking.report.run.RunRecord`, loaded
    from a run directory by :func:`~mpc_docking.report.load_result` or built in memory by
    :func:`~mpc_docking.report.run.run_record`).

    Raises
    ------
    ValueError
        If the run is not a 6-DOF docking (no bodies).
    """
    from mpc_docking.report.run import logged_trajectory
    from mpc_docking.sim.plant import initial_truth_state

    sc, s = record.scenario, record.summary
    sb, tb = sc.servicer.body, sc.target.body
    if sc.dof != 6 or sb is None or tb is None:
        raise ValueError(f"scenario {sc.name!r} is no 6-DOF docking: nothing to replay")
    if record.steps:
        traj = logged_trajectory(record)
        t, x, xs, xt = traj.t, traj.x, traj.xa_servicer, traj.xa_target
    else:  # a run that ended before its first control step: its start only
        x0 = initial_truth_state(sc)
        t = np.zeros(1)
        x = np.concatenate([sc.servicer.position_lvlh_m, sc.servicer.velocity_lvlh_mps])[None]
        xs, xt = np.asarray(x0.x_att_servicer)[None], np.asarray(x0.x_att_target)[None]
    events = tuple(ReplayEvent(_number(e.get("t_s")), str(e.get("kind", "")),
                               str(e.get("detail", "")))
                   for e in s.events if isinstance(e, dict))
    return ReplayScene(
        name=s.scenario or sc.name, status=str(s.status), reason=str(s.reason),
        mode=str(s.mode), t_s=np.asarray(t, dtype=float), x_lvlh=np.asarray(x, dtype=float),
        xa_servicer=np.asarray(xs, dtype=float), xa_target=np.asarray(xt, dtype=float),
        mean_motion_radps=record.model.mean_motion,
        servicer=body_shape(sb.inertia_kgm2, sc.servicer.safety_radius_m, sb.port),
        target=body_shape(tb.inertia_kgm2, sc.target.safety_radius_m, tb.port),
        keepout_m=float(s.keepout_m), t_capture_s=None if s.t_capture_s is None
        else float(s.t_capture_s), events=events, position_tol_m=sc.capture.position_tol_m,
        attitude_tol_deg=sc.capture.attitude_tol_deg, control_period_s=s.control_period_s,
        model=record.model)


def scene_bounds(scene: ReplayScene, snap: Snapshot) -> tuple[NDArray[Any], NDArray[Any]]:
    """Lower and upper corner of the whole approach's box (path, sphere, bodies), m."""
    reach = max(scene.keepout_m, float(np.linalg.norm(scene.target.port_body_m)) + PORT_ARROW_M
                + ARROW_HEAD_M)
    servicer = float(np.linalg.norm(scene.servicer.port_body_m)) + PORT_ARROW_M + ARROW_HEAD_M
    lo = np.minimum(np.min(snap.rho_m, axis=0) - servicer, -reach)
    hi = np.maximum(np.max(snap.rho_m, axis=0) + servicer, reach)
    pad = 0.05 * float(np.max(hi - lo))
    return lo - pad, hi + pad
