"""The hand-written numerical kernels against their plain reference implementations.

The kernels (attitude discretization and rollout, rotation Jacobians, the truth plant's
right-hand side) are written out per component for speed (the attitude ones compiled,
:mod:`mpc_docking.opt.attitude_kernels`); each reference below is the straightforward
vectorized formula built from the generic functions of the models.  The kernels perform the
same floating-point operations, up to the order of their sums, so they agree to a few units
of rounding of the magnitudes compared (checked with a tolerance of ``64 eps`` times the
largest magnitude).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from numpy.typing import NDArray

from mpc_docking.models.attitude import (
    attitude_jacobians,
    attitude_rhs,
    cross,
    cross3,
    gravity_gradient_torque,
    rotate_jacobian,
    rotate_transpose_jacobian,
    rotation_matrix,
    scalar_attitude_rhs,
    skew,
)
from mpc_docking.opt.discretization import attitude_flow, discretize_attitude, rollout_attitude
from mpc_docking.sim.interface import PlantParameters
from mpc_docking.sim.orbit import gravity_acceleration_eci
from mpc_docking.sim.plant import _TruthRhs

FloatArray = NDArray[np.float64]
EPS = float(np.finfo(float).eps)


def _close(actual: FloatArray, expected: FloatArray) -> None:
    scale = max(float(np.max(np.abs(expected), initial=0.0)), 1e-300)
    np.testing.assert_allclose(actual, expected, rtol=0.0, atol=64 * EPS * scale)


def _reference_discretization(
    x_ref: FloatArray, m: FloatArray, dt: FloatArray, J: FloatArray, substeps: int = 2
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """RK4 of ``[x, Phi, Psi]`` with ``attitude_rhs`` and ``attitude_jacobians``."""
    n = m.shape[0]

    def rhs(z: FloatArray) -> FloatArray:
        x = z[:, :7]
        A, B = attitude_jacobians(x, J)
        out = np.empty_like(z)
        out[:, :7] = attitude_rhs(x, J, m)
        out[:, 7:56] = (A @ z[:, 7:56].reshape(n, 7, 7)).reshape(n, 49)
        out[:, 56:] = (A @ z[:, 56:].reshape(n, 7, 3) + B).reshape(n, 21)
        return out

    z = np.zeros((n, 77))
    z[:, :7] = x_ref[:n]
    z[:, 7:56] = np.eye(7).ravel()
    h = dt[:, None] / substeps
    for _ in range(substeps):
        k1 = rhs(z)
        k2 = rhs(z + 0.5 * h * k1)
        k3 = rhs(z + 0.5 * h * k2)
        k4 = rhs(z + h * k3)
        z = z + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    return z[:, :7], z[:, 7:56].reshape(n, 7, 7), z[:, 56:].reshape(n, 7, 3)


def _attitude_case(seed: int, n: int) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    rng = np.random.default_rng(seed)
    q = rng.normal(size=(n + 1, 4))
    xa = np.hstack([0.05 * rng.normal(size=(n + 1, 3)), q / np.linalg.norm(q, axis=1)[:, None]])
    m = 0.05 * rng.normal(size=(n, 3))
    dt = rng.uniform(0.5, 5.0, size=n)  # |w| dt <~ 1: well inside RK4's stability region
    J = rng.uniform(500.0, 3000.0, size=3)
    return xa, m, dt, J


@given(seed=st.integers(0, 2**32 - 1), n=st.integers(1, 40), substeps=st.integers(1, 3))
def test_discretize_attitude_equals_the_generic_rk4(seed: int, n: int, substeps: int) -> None:
    xa, m, dt, J = _attitude_case(seed, n)
    flow, A, B = _reference_discretization(xa, m, dt, J, substeps)
    d = discretize_attitude(xa, m, dt, J, substeps=substeps)
    _close(d.flow, flow)
    _close(d.A, A)
    _close(d.B, B)
    # a scalar dt is the same as that dt on every interval
    d1 = discretize_attitude(xa, m, float(dt[0]), J, substeps=substeps)
    _close(d1.A, discretize_attitude(xa, m, np.full(n, dt[0]), J, substeps=substeps).A)


@given(seed=st.integers(0, 2**32 - 1), n=st.integers(1, 40), substeps=st.integers(1, 3))
def test_rollout_attitude_equals_the_scalar_rk4(seed: int, n: int, substeps: int) -> None:
    xa, m, dt, J = _attitude_case(seed, n)
    f = scalar_attitude_rhs(J)
    expected = np.empty((n + 1, 7))
    x = xa[0].tolist()
    expected[0] = x
    for k in range(n):
        h = float(dt[k]) / substeps
        mk = m[k].tolist()
        for _ in range(substeps):
            k1 = f(x, *mk)
            k2 = f([a + 0.5 * h * b for a, b in zip(x, k1, strict=True)], *mk)
            k3 = f([a + 0.5 * h * b for a, b in zip(x, k2, strict=True)], *mk)
            k4 = f([a + h * b for a, b in zip(x, k3, strict=True)], *mk)
            x = [a + h / 6.0 * (b + 2 * c + 2 * d + e)
                 for a, b, c, d, e in zip(x, k1, k2, k3, k4, strict=True)]
        expected[k + 1] = x
    out = rollout_attitude(xa[0], m, dt, J, substeps=substeps)
    _close(out, expected)
    # the rollout is the flow of the discretization: zero defect up to rounding
    _close(discretize_attitude(out, m, dt, J, substeps=substeps).flow, out[1:])


def _reference_rotate_jacobian(q: FloatArray, a: FloatArray) -> FloatArray:
    qv, s = q[..., :3], q[..., 3]
    shape = np.broadcast_shapes(q.shape[:-1], a.shape[:-1])
    out = np.empty((*shape, 3, 4))
    out[..., :3] = (
        -2.0 * a[..., :, None] * qv[..., None, :]
        + 2.0 * np.sum(qv * a, axis=-1)[..., None, None] * np.eye(3)
        + 2.0 * qv[..., :, None] * a[..., None, :]
        - 2.0 * s[..., None, None] * skew(a)
    )
    out[..., 3] = 2.0 * s[..., None] * a + 2.0 * np.cross(qv, a)
    return out


SHAPES = [((), ()), ((5,), (5,)), ((5,), ()), ((), (7,)), ((2, 5), (5,)), ((1,), ())]


@given(seed=st.integers(0, 2**32 - 1), shapes=st.sampled_from(SHAPES),
       scale=st.sampled_from([1e-3, 1.0, 1e3]))
def test_rotate_jacobians_equal_the_matrix_formula(
    seed: int, shapes: tuple[tuple[int, ...], tuple[int, ...]], scale: float
) -> None:
    rng = np.random.default_rng(seed)
    q = rng.normal(size=(*shapes[0], 4))
    a = scale * rng.normal(size=(*shapes[1], 3))
    expected = _reference_rotate_jacobian(q, a)
    out = rotate_jacobian(q, a)
    assert out.shape == expected.shape
    _close(out, expected)
    conj = np.concatenate([-q[..., :3], q[..., 3:]], axis=-1)
    _close(rotate_transpose_jacobian(q, a),
           _reference_rotate_jacobian(conj, a) * np.array([-1.0, -1.0, -1.0, 1.0]))


@given(seed=st.integers(0, 2**32 - 1), scale=st.sampled_from([1e-6, 1.0, 1e6]))
def test_cross3_equals_numpy_cross(seed: int, scale: float) -> None:
    rng = np.random.default_rng(seed)
    a, b = scale * rng.normal(size=3), rng.normal(size=3)
    _close(cross3(a, b), np.cross(a, b))


@given(seed=st.integers(0, 2**32 - 1), scale=st.sampled_from([1e-6, 1.0, 1e6]),
       shape=st.sampled_from([(), (1,), (5,), (2, 4)]))
def test_cross_is_numpy_cross_to_the_bit(seed: int, scale: float,
                                         shape: tuple[int, ...]) -> None:
    """The same products and differences as ``np.cross``: equal to the last bit, for single
    vectors (the fast path) and stacks (broadcast against a single vector too)."""
    rng = np.random.default_rng(seed)
    a, b = scale * rng.normal(size=(*shape, 3)), rng.normal(size=(*shape, 3))
    single = rng.normal(size=3)
    assert np.array_equal(cross(a, b), np.cross(a, b))
    assert np.array_equal(cross(a, single), np.cross(a, single))
    assert np.array_equal(cross(single, a), np.cross(single, a))


@given(seed=st.integers(0, 2**32 - 1), j2=st.booleans(), gg=st.booleans())
def test_truth_plant_rhs_equals_the_vector_formulas(seed: int, j2: bool, gg: bool) -> None:
    rng = np.random.default_rng(seed)
    mu = 3.986004418e14
    Jt, Js = rng.uniform(500.0, 3000.0, 3), rng.uniform(500.0, 3000.0, 3)
    p = PlantParameters(
        mu_m3ps2=mu, mass_kg=500.0, inertia_servicer_kgm2=tuple(Js.tolist()),
        inertia_target_kgm2=tuple(Jt.tolist()), max_thrust_N=1.0, max_torque_Nm=1.0,
        docking_point_servicer_body_m=(1.0, 0.0, 0.0),
        docking_point_target_body_m=(-1.0, 0.0, 0.0), keepout_radius_m=2.0, j2=j2,
        gravity_gradient=gg)
    f_body, m_body = rng.normal(size=3), 0.1 * rng.normal(size=3)
    y = rng.normal(size=26)
    y[0:3] = 7e6 * y[0:3] / np.linalg.norm(y[0:3])
    y[3:6] *= 7.5e3
    y[13:16] *= 10.0
    y[16:19] *= 0.1
    g_t = gravity_acceleration_eci(y[0:3], mu, j2=j2)
    g_s = gravity_acceleration_eci(y[0:3] + y[13:16], mu, j2=j2)
    q_s = y[22:26] / np.linalg.norm(y[22:26])
    q_t = y[9:13] / np.linalg.norm(y[9:13])
    gg_t, gg_s = np.zeros(3), np.zeros(3)
    if gg:  # each body at its own ECI position, in its own axes
        gg_t = gravity_gradient_torque(rotation_matrix(q_t).T @ y[0:3], Jt, mu)
        gg_s = gravity_gradient_torque(rotation_matrix(q_s).T @ (y[0:3] + y[13:16]), Js, mu)
    expected = np.concatenate([
        y[3:6], g_t, attitude_rhs(y[6:13], Jt, gg_t), y[16:19],
        g_s - g_t + rotation_matrix(q_s) @ f_body / p.mass_kg,
        attitude_rhs(y[19:26], Js, m_body + gg_s)])
    out = _TruthRhs(p, f_body, m_body)(0.0, y)
    for block in (slice(0, 6), slice(6, 13), slice(13, 16), slice(19, 26)):
        _close(out[block], expected[block])
    # the relative acceleration is a difference of ~8 m/s^2 terms: rounding of those
    assert np.max(np.abs(out[16:19] - expected[16:19])) <= 64 * EPS * np.linalg.norm(g_t)


@given(seed=st.integers(0, 2**32 - 1), scale=st.sampled_from([1e-3, 1.0, 1e3]))
def test_rotation_matrix_of_one_quaternion_is_the_array_version_to_the_bit(
        seed: int, scale: float) -> None:
    q = scale * np.random.default_rng(seed).normal(size=4)
    assert np.array_equal(rotation_matrix(q), rotation_matrix(q[None, :])[0])
    assert np.array_equal(rotation_matrix(q.tolist()), rotation_matrix(q[None, :])[0])


@given(seed=st.integers(0, 2**32 - 1), shape=st.sampled_from([(), (1,), (31,), (2, 5)]),
       scale=st.sampled_from([1e-3, 1.0, 1e3]))
def test_rotation_matrix_equals_scipy_times_the_squared_norm(
    seed: int, shape: tuple[int, ...], scale: float
) -> None:
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng(seed)
    q = scale * rng.normal(size=(*shape, 4))
    n2 = np.sum(q**2, axis=-1)[..., None, None]
    # R(q) = |q|^2 R(q / |q|) for any q (the entries are quadratic forms)
    expected = n2 * Rotation.from_quat(q.reshape(-1, 4)).as_matrix().reshape(*shape, 3, 3)
    np.testing.assert_allclose(rotation_matrix(q), expected, rtol=0.0,
                               atol=64 * EPS * float(np.max(n2)))


def test_single_blas_thread_limits_blas_inside_and_restores_it() -> None:
    threadpoolctl = pytest.importorskip("threadpoolctl")
    from mpc_docking.opt.threads import single_blas_thread

    def blas_threads() -> list[int]:
        return [i["num_threads"] for i in threadpoolctl.threadpool_info()
                if i["user_api"] == "blas"]

    before = blas_threads()
    with single_blas_thread():
        assert set(blas_threads()) <= {1}
    assert blas_threads() == before

    @single_blas_thread()
    def inside() -> list[int]:
        return blas_threads()

    assert set(inside()) <= {1}
    assert blas_threads() == before
    # nested: the inner block leaves the outer's limit in place; an exception still restores
    with pytest.raises(RuntimeError), single_blas_thread():
        with single_blas_thread():
            assert set(blas_threads()) <= {1}
        assert set(blas_threads()) <= {1}
        raise RuntimeError
    assert blas_threads() == before
    assert set(inside()) <= {1} and blas_threads() == before


def _dense_row_gradients(lin: Any, disc: Any, node_x: NDArray[np.int64], seed_x: FloatArray,
                         node_a: NDArray[np.int64], seed_a: FloatArray,
                         mid_k: NDArray[np.int64], mid_w: FloatArray
                         ) -> tuple[FloatArray, FloatArray]:
    """The rows' gradients from the dense forward recursion of every node's sensitivity to
    every control (every column, the zero ones too)."""
    n, rows = lin.Ad.shape[0], node_x.size
    G, mid, Ga = np.zeros((n + 1, 6, 3 * n)), np.zeros((n, 3, 3 * n)), np.zeros((n + 1, 7, 3 * n))
    for k in range(n):
        cols = slice(3 * k, 3 * k + 3)
        G[k + 1] = lin.Ad[k] @ G[k]
        G[k + 1, :, cols] += lin.Bd[k]
        mid[k] = lin.Ad_half[k, :3] @ G[k]
        mid[k, :, cols] += lin.Bd_half[k, :3]
        Ga[k + 1] = disc.A[k] @ Ga[k]
        Ga[k + 1, :, cols] += disc.B[k]
    want_v, want_m = np.zeros((rows, 3 * n)), np.zeros((rows, 3 * n))
    for r in range(rows):
        if node_x[r] >= 0:
            want_v[r] += seed_x[r] @ G[node_x[r]]
        if mid_k[r] >= 0:
            want_v[r] += mid_w[r] @ mid[mid_k[r]]
        if node_a[r] >= 0:
            want_m[r] += seed_a[r] @ Ga[node_a[r]]
    return want_v, want_m


@given(seed=st.integers(0, 2**32 - 1), n=st.integers(1, 30), rows=st.integers(1, 12))
def test_row_gradients_equal_the_dense_recursion(seed: int, n: int, rows: int) -> None:
    """The backward sweep of the second-order correction's rows (node states, interval
    midpoints, attitudes, mixed) gives the gradients of the dense forward recursion of every
    node's sensitivity to every control (random matrices: no structure assumed).

    Tolerance: both are sums of products of at most n + 2 factors over inner dimensions of
    at most 13, associated differently; each one's rounding error in an entry is bounded by
    ``gamma_m = m eps`` times the same sum over absolute values, with ``m = (n + 2) 13``
    (Higham, *Accuracy and Stability*, Sec. 3.5), so their difference by twice that: the
    dense recursion on ``|A|, |B|`` and
    ``|seeds|`` gives that sum, entry by entry (the entries of random chains span many
    decades, so a bound on the largest entry only is no bound on the small ones, and an
    entry near the largest may carry more than 64 eps of it)."""
    from types import SimpleNamespace

    from mpc_docking.guidance.docking import DockingLinearizer

    rng = np.random.default_rng(seed)
    lin = SimpleNamespace(dts=np.ones(n), Ad=rng.normal(size=(n, 6, 6)),
                          Bd=rng.normal(size=(n, 6, 3)), Ad_half=rng.normal(size=(n, 6, 6)),
                          Bd_half=rng.normal(size=(n, 6, 3)))
    disc = SimpleNamespace(A=rng.normal(size=(n, 7, 7)), B=rng.normal(size=(n, 7, 3)))
    kind = rng.integers(0, 4, rows)  # 0 node state, 1 midpoint, 2 attitude, 3 state + attitude
    node_x = np.where((kind == 0) | (kind == 3), rng.integers(0, n + 1, rows), -1)
    node_a = np.where(kind >= 2, rng.integers(0, n + 1, rows), -1)
    mid_k = np.where(kind == 1, rng.integers(0, n, rows), -1)
    seed_x, seed_a, mid_w = (rng.normal(size=(rows, d)) for d in (6, 7, 3))
    gv, gm = DockingLinearizer._row_gradients(  # type: ignore[arg-type]
        lin, disc, node_x, seed_x, node_a, seed_a, mid_k, mid_w, (lin.Bd, lin.Bd_half, None))
    want_v, want_m = _dense_row_gradients(lin, disc, node_x, seed_x, node_a, seed_a, mid_k,
                                          mid_w)
    abs_lin = SimpleNamespace(**{k: np.abs(v) for k, v in vars(lin).items()})
    abs_disc = SimpleNamespace(A=np.abs(disc.A), B=np.abs(disc.B))
    bound_v, bound_m = _dense_row_gradients(abs_lin, abs_disc, node_x, np.abs(seed_x), node_a,
                                            np.abs(seed_a), mid_k, np.abs(mid_w))
    gamma = 2 * (n + 2) * 13 * EPS
    assert np.all(np.abs(gv - want_v) <= gamma * bound_v)
    assert np.all(np.abs(gm - want_m) <= gamma * bound_m)


def test_attitude_flow_is_the_discretization_flow_bitwise() -> None:
    """The sensitivity-free flow (the SCP's merit-only evaluation) is ``discretize_attitude``'s
    ``flow`` to the last bit, on random states, torques and interval lengths."""
    rng = np.random.default_rng(7)
    for n in (1, 5, 30):
        x = np.hstack([rng.normal(0.0, 0.05, (n + 1, 3)), rng.normal(size=(n + 1, 4))])
        x[:, 3:] /= np.linalg.norm(x[:, 3:], axis=1, keepdims=True)
        m = rng.normal(0.0, 0.5, (n, 3))
        dts = rng.uniform(0.5, 20.0, n)
        J = np.array([1200.0, 1500.0, 2000.0])
        assert np.array_equal(attitude_flow(x, m, dts, J),
                              discretize_attitude(x, m, dts, J).flow)


def test_as_kernel_array_passes_the_kernel_layout_through_and_copies_any_other() -> None:
    """The kernels' one layout (writable, aligned, C-contiguous float64) is passed through
    without a copy; a read-only, strided, Fortran-ordered, broadcast, integer or list input
    comes back as a copy in that layout, equal in value, and the input is untouched."""
    from mpc_docking.models.layout import as_kernel_array

    a = np.arange(12.0).reshape(3, 4)
    for shape in ((3, 4), (-1,), (2, -1)):
        view = as_kernel_array(a, shape)
        assert np.shares_memory(view, a) and view.size == 12  # a (reshaped) view, no copy
    ro = a.copy()
    ro.flags.writeable = False
    wide = np.zeros((3, 8))
    wide[:, ::2] = a
    for given_ in (ro, wide[:, ::2], np.asfortranarray(a), a.astype(np.int64), a.tolist(),
                   np.broadcast_to(a[0], (3, 4))):
        got = as_kernel_array(given_, (3, 4))
        flags = got.flags
        assert flags.c_contiguous and flags.writeable and flags.aligned
        assert got.dtype == np.float64 and got.shape == (3, 4)
        assert np.array_equal(got, np.asarray(given_, dtype=float))
        assert not np.shares_memory(got, ro) and not np.shares_memory(got, wide)
    bc = np.broadcast_to(a[0], (3, 4))
    assert not np.shares_memory(as_kernel_array(bc, (3, 4)), bc)


def test_the_compiled_kernels_have_one_machine_code_version() -> None:
    """Read-only, strided, Fortran-ordered, integer and list inputs reach the compiled
    kernels in their one layout: a second signature would be compiled in the middle of a
    run (10 s of CPU, measured in the first campaign run of each worker)."""
    from mpc_docking.guidance.docking_kernels import compile_kernels
    from mpc_docking.opt import attitude_kernels

    compile_kernels()
    xa, m, dt, J = _attitude_case(3, 6)
    ro_x, ro_m = xa.copy(), m.copy()
    ro_x.flags.writeable = ro_m.flags.writeable = False
    wide = np.zeros((7, 14))
    wide[:, ::2] = xa
    for x_in, m_in, dt_in, J_in in [
        (ro_x, ro_m, dt, J), (wide[:, ::2], np.asfortranarray(m), dt, J),
        (np.asfortranarray(xa), m, list(dt), J.tolist()), (xa, m, dt, J.astype(np.float32)),
    ]:
        got = discretize_attitude(x_in, m_in, dt_in, J_in)
        _close(got.A, discretize_attitude(xa, m, dt, np.asarray(J_in, dtype=float)).A)
        attitude_flow(x_in, m_in, dt_in, J_in)
        rollout_attitude(x_in[0], m_in, dt_in, J_in)
    rollout_attitude(np.array([0, 0, 0, 0, 0, 0, 1]), np.zeros((2, 3), dtype=int), 1, [1, 2, 3])
    # no interval: empty flows and sensitivities, a rollout of the start alone
    empty = discretize_attitude(xa[:1], m[:0], dt[:0], J)
    assert empty.flow.shape == (0, 7) and empty.A.shape == (0, 7, 7) and empty.B.shape == (0, 7, 3)
    assert np.array_equal(rollout_attitude(xa[0], m[:0], dt[:0], J), xa[:1])
    assert len(attitude_kernels._integrate.signatures) == 1  # type: ignore[attr-defined]


@given(seed=st.integers(0, 2**32 - 1), shapes=st.sampled_from(SHAPES[1:]),
       scale=st.sampled_from([1e-3, 1.0, 1e3]), transpose=st.booleans())
def test_rotate_jacobians_of_arrays_equal_the_single_vector_path_to_the_bit(
    seed: int, shapes: tuple[tuple[int, ...], tuple[int, ...]], scale: float, transpose: bool
) -> None:
    """The compiled array path computes each row with the single-vector path's operations
    (a read-only or strided input too: it is copied to the kernel's layout)."""
    rng = np.random.default_rng(seed)
    q = rng.normal(size=(*shapes[0], 4))
    a = scale * rng.normal(size=(*shapes[1], 3))
    f = rotate_transpose_jacobian if transpose else rotate_jacobian
    q_view = np.hstack([q.reshape(-1, 4), np.zeros((q.size // 4, 1))])[:, :4].reshape(q.shape)
    q_view.setflags(write=False)
    out = f(q_view, a)
    shape = np.broadcast_shapes(q.shape[:-1], a.shape[:-1])
    qb, ab = np.broadcast_to(q, (*shape, 4)), np.broadcast_to(a, (*shape, 3))
    for idx in np.ndindex(*shape):
        assert np.array_equal(out[idx], f(qb[idx], ab[idx]))


def _terminal_numpy(C: FloatArray, x_N: FloatArray, d: FloatArray, omega: FloatArray,
                    q_star: FloatArray, synchronized: bool) -> tuple[FloatArray, FloatArray]:
    """The docking conditions and their Jacobian by the matrix formulas (the numpy version
    the compiled kernel replaced)."""
    w, q = x_N[:3], x_N[3:]
    R = rotation_matrix(q)
    Jd = C @ rotate_jacobian(q, d)
    pS = C @ R @ d
    wxd = np.cross(w, d)
    rows = 12 if synchronized else 6
    values, jac = np.empty(rows), np.zeros((rows, 7))
    values[:3], jac[:3, 3:] = pS, Jd
    values[3:6] = C @ R @ wxd - np.cross(omega, pS)
    jac[3:6, :3] = -C @ R @ skew(d)
    jac[3:6, 3:] = C @ rotate_jacobian(q, wxd) - skew(omega) @ Jd
    if synchronized:
        from mpc_docking.models.ports import attitude_error_matrix

        qq = float(q @ q)
        wr = R @ w / qq
        E = attitude_error_matrix(q_star)
        values[6:9], jac[6:9, 3:] = E @ q, E
        values[9:], jac[9:, :3] = wr, R / qq
        jac[9:, 3:] = rotate_jacobian(q, w) / qq - np.outer(wr, 2.0 * q / qq)
    return values, jac


@given(seed=st.integers(0, 2**32 - 1), synchronized=st.booleans(), inertial=st.booleans())
def test_compiled_docking_conditions_equal_the_matrix_formulas(
        seed: int, synchronized: bool, inertial: bool) -> None:
    """Values and Jacobian of the compiled docking conditions against the matrix formulas,
    at non-unit quaternions too (a rollout's |q| is 1 only to truncation error): rounding
    only (1e-14 of the magnitudes compared: a few hundred operations on O(1) factors)."""
    from mpc_docking.guidance.docking_kernels import terminal_functions

    rng = np.random.default_rng(seed)
    n = 1.1e-3 if inertial else 0.0
    t = rng.uniform(0.0, 6000.0)
    C = np.array([[np.cos(n * t), np.sin(n * t), 0.0], [-np.sin(n * t), np.cos(n * t), 0.0],
                  [0.0, 0.0, 1.0]])
    q = rng.normal(size=4)
    q *= rng.uniform(0.98, 1.02) / np.linalg.norm(q)
    x_N = np.r_[0.05 * rng.normal(size=3), q]
    d, omega = rng.normal(size=3), np.array([0.0, 0.0, n])
    q_star = rng.normal(size=4)
    q_star /= np.linalg.norm(q_star)
    values, jac = terminal_functions(C, x_N, d, omega, q_star, synchronized, True)
    only, none = terminal_functions(C, x_N, d, omega, q_star, synchronized, False)
    ref_values, ref_jac = _terminal_numpy(C, x_N, d, omega, q_star, synchronized)
    assert none is None and jac is not None
    assert np.array_equal(only, values)
    scale = 1.0 + float(np.linalg.norm(d))
    np.testing.assert_allclose(values, ref_values, rtol=0.0, atol=1e-14 * scale)
    np.testing.assert_allclose(jac, ref_jac, rtol=0.0, atol=1e-14 * scale)


@given(seed=st.integers(0, 2**32 - 1), n=st.integers(1, 40), inertial=st.booleans())
def test_compiled_thrust_frames_equal_the_matrix_formulas(seed: int, n: int,
                                                          inertial: bool) -> None:
    """``C R(q)`` at the nodes, the body-frame and the reference-frame thrust at both ends of
    every interval, against numpy's matrix products (rounding: 1e-15 of the magnitudes)."""
    from mpc_docking.guidance.docking_kernels import thrust_frames
    from mpc_docking.models.frames import lvlh_from_reference

    rng = np.random.default_rng(seed)
    C = lvlh_from_reference(np.sort(rng.uniform(0.0, 6000.0, n + 1)), 1.1e-3,
                            "inertial" if inertial else "lvlh")
    xa = rng.normal(size=(n + 1, 7))  # the quaternion a strided view, as in the linearizer
    q = xa[:, 3:]
    v = 0.1 * rng.normal(size=(n, 3))
    R, body, ref = thrust_frames(C, q, v)
    R_np = C @ rotation_matrix(q)
    scale = float(np.max(np.abs(q))) ** 2
    np.testing.assert_allclose(R, R_np, rtol=0.0, atol=1e-15 * 8 * scale)
    vmax = float(np.abs(v).max())
    np.testing.assert_allclose(body, np.vstack([np.einsum("kji,kj->ki", R_np[:-1], v),
                                                np.einsum("kji,kj->ki", R_np[1:], v)]),
                               rtol=0.0, atol=1e-15 * 24 * scale * vmax)
    np.testing.assert_allclose(ref, np.vstack([np.einsum("kji,kj->ki", C[:-1], v),
                                               np.einsum("kji,kj->ki", C[1:], v)]),
                               rtol=0.0, atol=1e-15 * 4 * vmax)
