"""Tests of the native Goldfarb–Idnani solver, hnbf.backends.dense (the "dense" backend).

The reference is an independent brute force: for a strictly convex QP the minimiser is the
minimiser over the affine set of some subset of at most ``m`` constraints held at
equality, so solving the KKT system of every such subset and keeping the feasible
candidate with the least cost finds the optimum (and no feasible candidate proves
infeasibility). Data are drawn on a grid of quarters so that exact degeneracies
(duplicate, parallel and opposite rows, several rows through one vertex) occur often.
"""

from __future__ import annotations

from itertools import combinations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from hnbf.backends import DenseQP, DenseResult, solve_dense
from hnbf.errors import DimensionError, InvalidParameterError

QUARTERS = st.integers(-8, 8).map(lambda value: value / 4)


def brute_force(
    P: np.ndarray,
    q: np.ndarray,
    G: np.ndarray,
    h: np.ndarray,
    A: np.ndarray | None = None,
    b: np.ndarray | None = None,
    lb: np.ndarray | None = None,
    ub: np.ndarray | None = None,
) -> np.ndarray | None:
    """Minimiser by enumeration of active sets, or None if the QP is infeasible."""
    m = q.shape[0]
    rows = [G]
    rhs = [h]
    if ub is not None:
        rows.append(np.eye(m))
        rhs.append(ub)
    if lb is not None:
        rows.append(-np.eye(m))
        rhs.append(-lb)
    N_all = np.vstack(rows)
    c_all = np.concatenate(rhs)
    finite = np.isfinite(c_all)
    N_all, c_all = N_all[finite], c_all[finite]
    A = np.zeros((0, m)) if A is None else A
    b = np.zeros(0) if b is None else b
    best_x, best_cost = None, np.inf
    for size in range(0, m - A.shape[0] + 1):
        for subset in combinations(range(N_all.shape[0]), size):
            N = np.vstack([A, N_all[list(subset)]])
            c = np.concatenate([b, c_all[list(subset)]])
            K = np.block([[P, N.T], [N, np.zeros((N.shape[0], N.shape[0]))]])
            if np.linalg.cond(K) > 1e10:
                continue
            x = np.linalg.solve(K, np.concatenate([-q, c]))[:m]
            scale = 1.0 + np.abs(c_all) + np.abs(N_all) @ np.abs(x)
            if np.any(N_all @ x - c_all > 1e-11 * scale):
                continue
            if A.shape[0] and np.any(np.abs(A @ x - b) > 1e-11 * (1 + np.abs(b))):
                continue
            cost = 0.5 * x @ P @ x + q @ x
            if cost < best_cost:
                best_x, best_cost = x, cost
    return best_x


def assert_kkt(
    result: DenseResult,
    P: np.ndarray,
    q: np.ndarray,
    G: np.ndarray,
    h: np.ndarray,
    lb: np.ndarray | None = None,
    ub: np.ndarray | None = None,
    A: np.ndarray | None = None,
    b: np.ndarray | None = None,
    tol: float = 1e-9,
) -> None:
    """Stationarity, dual and primal feasibility, complementary slackness."""
    assert result.x is not None
    x, lam, z_box = result.x, result.multipliers, result.bound_multipliers
    scale = 1.0 + np.abs(q).max() + np.abs(lam).max(initial=0.0) * np.abs(G).max(initial=0.0)
    gradient = P @ x + q + G.T @ lam + z_box
    if A is not None:
        gradient = gradient + A.T @ result.equality_multipliers
        assert np.abs(A @ x - b).max() <= tol * (1 + np.abs(b).max())
    assert np.abs(gradient).max() <= tol * scale
    assert np.all(lam >= 0.0)
    slack = G @ x - h
    assert np.all(slack <= tol * (1 + np.abs(h)))
    assert np.all(np.abs(lam * slack) <= tol * scale * (1 + np.abs(h)))
    assert set(np.flatnonzero(lam)) <= set(result.active)
    for j in range(x.shape[0]):
        if lb is not None:
            assert x[j] >= lb[j] - tol * (1 + abs(lb[j]))
            if z_box[j] < 0:
                assert abs(x[j] - lb[j]) <= tol * (1 + abs(lb[j]))
        if ub is not None:
            assert x[j] <= ub[j] + tol * (1 + abs(ub[j]))
            if z_box[j] > 0:
                assert abs(x[j] - ub[j]) <= tol * (1 + abs(ub[j]))


@st.composite
def grid_qps(draw: st.DrawFn, m: int, max_rows: int = 7) -> dict[str, np.ndarray | None]:
    """A strictly convex QP on the grid of quarters, with optional bounds."""
    W = draw(arrays(np.float64, (m, m), elements=QUARTERS))
    P = W.T @ W + draw(st.sampled_from([0.25, 1.0, 2.0])) * np.eye(m)
    k = draw(st.integers(0, max_rows))
    data: dict[str, np.ndarray | None] = {
        "P": P,
        "q": draw(arrays(np.float64, (m,), elements=QUARTERS)) * 4,
        "G": draw(arrays(np.float64, (k, m), elements=QUARTERS)),
        "h": draw(arrays(np.float64, (k,), elements=QUARTERS)),
        "lb": None,
        "ub": None,
    }
    if draw(st.booleans()):
        data["lb"] = -draw(
            arrays(np.float64, (m,), elements=st.integers(0, 8).map(lambda v: v / 4))
        )
        data["ub"] = draw(
            arrays(np.float64, (m,), elements=st.integers(-2, 8).map(lambda v: v / 4))
        )
    return data


def _agrees_with_brute_force(data: dict[str, np.ndarray | None], *, general: bool) -> None:
    P, q, G, h = data["P"], data["q"], data["G"], data["h"]
    lb, ub = data["lb"], data["ub"]
    assert P is not None
    assert q is not None
    assert G is not None
    assert h is not None
    m = q.shape[0]
    # An empty equality block routes m = 2 through the general kernel instead of the
    # unrolled one, so both are checked against the same reference.
    A, b = (np.zeros((0, m)), np.zeros(0)) if general else (None, None)
    result = solve_dense(P, q, G, h, A, b, lb, ub)
    expected = brute_force(P, q, G, h, lb=lb, ub=ub)
    if expected is None:
        assert not result.found
        assert result.x is None
        return
    assert result.found
    assert result.x is not None
    np.testing.assert_allclose(
        result.x, expected, rtol=0, atol=1e-10 * (1 + np.abs(expected).max())
    )
    assert_kkt(result, P, q, G, h, lb, ub)


@settings(max_examples=100, deadline=None)
@given(grid_qps(2))
def test_dense_2d_agrees_with_brute_force(data: dict[str, np.ndarray | None]) -> None:
    _agrees_with_brute_force(data, general=False)


@settings(max_examples=60, deadline=None)
@given(grid_qps(2))
def test_dense_general_kernel_agrees_with_brute_force_at_m2(
    data: dict[str, np.ndarray | None],
) -> None:
    _agrees_with_brute_force(data, general=True)


@settings(max_examples=100, deadline=None)
@given(grid_qps(1, max_rows=8))
def test_dense_1d_agrees_with_brute_force(data: dict[str, np.ndarray | None]) -> None:
    """The closed-form m = 1 interval: zero rows, empty intervals, ties, bounds."""
    _agrees_with_brute_force(data, general=False)


@settings(max_examples=60, deadline=None)
@given(grid_qps(1, max_rows=8))
def test_dense_1d_equals_the_general_kernel(data: dict[str, np.ndarray | None]) -> None:
    P, q, G, h, lb, ub = (data[key] for key in ("P", "q", "G", "h", "lb", "ub"))
    assert P is not None
    assert q is not None
    closed = solve_dense(P, q, G, h, lb=lb, ub=ub)
    general = solve_dense(P, q, G, h, np.zeros((0, 1)), np.zeros(0), lb, ub)
    assert closed.found == general.found
    if closed.found:
        assert closed.x is not None
        assert general.x is not None
        np.testing.assert_allclose(closed.x, general.x, rtol=0.0, atol=1e-12)
        # Stationarity fixes Gᵀλ + z_box; with ties the split between rows may differ.
        assert G is not None
        np.testing.assert_allclose(
            G.T @ closed.multipliers + closed.bound_multipliers,
            G.T @ general.multipliers + general.bound_multipliers,
            rtol=0.0,
            atol=1e-9,
        )


@settings(max_examples=150, deadline=None)
@given(grid_qps(3, max_rows=8))
def test_dense_3d_agrees_with_brute_force(data: dict[str, np.ndarray | None]) -> None:
    """The unrolled m = 3 kernel: duplicate, parallel and opposite rows, vertices, bounds."""
    _agrees_with_brute_force(data, general=False)


@settings(max_examples=60, deadline=None)
@given(grid_qps(3, max_rows=8))
def test_dense_general_kernel_agrees_with_brute_force_at_m3(
    data: dict[str, np.ndarray | None],
) -> None:
    _agrees_with_brute_force(data, general=True)


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(1, 80), st.booleans())
def test_dense_3d_kernel_equals_the_general_kernel_on_many_rows(
    seed: int, k: int, bounded: bool
) -> None:
    """Same optimum, working set and multipliers as the general method, on k ≤ 80 rows."""
    rng = np.random.default_rng(seed)
    W = rng.normal(size=(3, 3))
    P = W.T @ W + 0.1 * np.eye(3)
    q = rng.normal(size=3) * 5.0
    G = rng.normal(size=(k, 3))
    h = rng.uniform(0.0, 1.0, k)  # u = 0 is feasible
    lb, ub = (-np.full(3, 0.5), np.full(3, 0.5)) if bounded else (None, None)
    unrolled = solve_dense(P, q, G, h, lb=lb, ub=ub)
    general = solve_dense(P, q, G, h, np.zeros((0, 3)), np.zeros(0), lb, ub)
    assert unrolled.found
    assert general.found
    assert unrolled.x is not None
    assert general.x is not None
    scale = 1.0 + np.abs(general.x).max()
    np.testing.assert_allclose(unrolled.x, general.x, rtol=0.0, atol=1e-11 * scale)
    assert unrolled.active == general.active
    lam_scale = 1.0 + np.abs(general.multipliers).max(initial=0.0)
    np.testing.assert_allclose(
        unrolled.multipliers, general.multipliers, rtol=0.0, atol=1e-9 * lam_scale
    )
    np.testing.assert_allclose(
        unrolled.bound_multipliers, general.bound_multipliers, rtol=0.0, atol=1e-9 * lam_scale
    )
    assert_kkt(unrolled, P, q, G, h, lb, ub)


@settings(max_examples=50, deadline=None)
@given(st.sampled_from([1, 3, 4]).flatmap(lambda m: grid_qps(m, max_rows=6)))
def test_dense_other_dimensions_agree_with_brute_force(
    data: dict[str, np.ndarray | None],
) -> None:
    _agrees_with_brute_force(data, general=False)


@settings(max_examples=50, deadline=None)
@given(grid_qps(3, max_rows=5), st.data())
def test_dense_with_equality_agrees_with_brute_force(
    data: dict[str, np.ndarray | None], extra: st.DataObject
) -> None:
    P, q, G, h, lb, ub = (data[key] for key in ("P", "q", "G", "h", "lb", "ub"))
    assert P is not None
    assert q is not None
    assert G is not None
    assert h is not None
    A = extra.draw(arrays(np.float64, (1, 3), elements=QUARTERS))
    b = extra.draw(arrays(np.float64, (1,), elements=QUARTERS))
    result = solve_dense(P, q, G, h, A, b, lb, ub)
    expected = None if not np.any(A) else brute_force(P, q, G, h, A, b, lb, ub)
    if not np.any(A):
        # 0·x = b: redundant when b = 0, infeasible otherwise.
        assert result.found == (b[0] == 0.0 and brute_force(P, q, G, h, lb=lb, ub=ub) is not None)
        return
    if expected is None:
        assert not result.found
        return
    assert result.found
    assert result.x is not None
    np.testing.assert_allclose(
        result.x, expected, rtol=0, atol=1e-10 * (1 + np.abs(expected).max())
    )
    assert_kkt(result, P, q, G, h, lb, ub, A, b)


def lidar_rows(rng: np.random.Generator, k: int, l: float = 0.05) -> tuple[np.ndarray, ...]:
    """Rows of the local QP (14) for k random LIDAR points around the robot."""
    inverse_nid = np.diag([1.0, l])  # L⁻¹ with L = diag(1, 1/l)
    angle = rng.uniform(-np.pi, np.pi, k)
    distance = rng.uniform(0.27, 1.2, k)
    points = np.column_stack([distance * np.cos(angle), distance * np.sin(angle)])
    offset = -points + np.array([l, 0.0])  # R(−θ)(s − m_i) + l e1
    barrier = np.sum(offset**2, axis=1) - 0.2**2
    G = -2.0 * offset @ inverse_nid
    h = 100.0 * barrier**3
    P = 2.0 * inverse_nid.T @ inverse_nid
    return P, G, h


@pytest.mark.parametrize("k", [1, 4, 16, 64, 360, 1500])
@pytest.mark.parametrize("bounded", [False, True])
def test_dense_lidar_qp_satisfies_kkt(k: int, bounded: bool) -> None:
    rng = np.random.default_rng(k)
    P, G, h = lidar_rows(rng, k)
    qp = DenseQP(P)
    for _ in range(5):
        u_nom = np.array([rng.uniform(-0.3, 0.5), rng.uniform(-3, 3)])
        q = -P @ u_nom
        lb, ub = (np.array([-0.22, -2.84]), np.array([0.22, 2.84])) if bounded else (None, None)
        result = qp.solve(q, G, h, lb=lb, ub=ub)
        assert result.found
        assert_kkt(result, P, q, G, h, lb, ub)
        again = solve_dense(P, q, G, h, lb=lb, ub=ub)
        assert again.x is not None
        np.testing.assert_array_equal(again.x, result.x)
        assert (again.active, again.iterations) == (result.active, result.iterations)


@pytest.mark.parametrize(
    ("G", "h", "lb", "ub"),
    [
        ([[1.0, 0.0], [-1.0, 0.0]], [-1.0, -1.0], None, None),  # x ≤ −1 and x ≥ 1
        ([[1.0, 1.0]], [-3.0], [-1.0, -1.0], [1.0, 1.0]),  # row outside the box
        (None, None, [0.5, 0.0], [0.2, 1.0]),  # lb > ub
        ([[1.0, 0.0], [0.0, 1.0], [-1.0, -1.0]], [0.0, 0.0, -0.5], None, None),  # triangle gone
    ],
)
def test_dense_detects_infeasibility(
    G: list[list[float]] | None,
    h: list[float] | None,
    lb: list[float] | None,
    ub: list[float] | None,
) -> None:
    for general in (False, True):
        A, b = (np.zeros((0, 2)), np.zeros(0)) if general else (None, None)
        result = solve_dense(np.eye(2), [1.0, -2.0], G, h, A, b, lb, ub)
        assert not result.found
        assert result.x is None
        assert result.active == ()


def test_dense_detects_infeasible_equalities() -> None:
    A = np.array([[1.0, 1.0, 0.0], [2.0, 2.0, 0.0]])
    assert not solve_dense(np.eye(3), np.zeros(3), A=A, b=[1.0, 3.0]).found
    consistent = solve_dense(np.eye(3), np.zeros(3), A=A, b=[1.0, 2.0])
    assert consistent.found
    assert consistent.x is not None
    np.testing.assert_allclose(consistent.x, [0.5, 0.5, 0.0], atol=1e-14)
    # An equality that contradicts an inequality.
    assert not solve_dense(np.eye(3), np.zeros(3), [[1.0, 1.0, 0.0]], [0.0], A[:1], [1.0]).found


def test_dense_unconstrained_and_exact_vertex() -> None:
    P = np.array([[2.0, 0.5], [0.5, 1.0]])
    q = np.array([-1.0, 3.0])
    free = solve_dense(P, q)
    assert free.found
    assert free.iterations == 0
    assert free.x is not None
    np.testing.assert_allclose(free.x, np.linalg.solve(P, -q), rtol=1e-14)
    # Both rows active at the vertex (1, -1): the answer is exact.
    vertex = solve_dense(P, [-10.0, 10.0], [[1.0, 0.0], [0.0, -1.0]], [1.0, 1.0])
    assert vertex.x is not None
    np.testing.assert_array_equal(vertex.active, [0, 1])
    np.testing.assert_allclose(vertex.x, [1.0, -1.0], atol=1e-15)


def test_dense_infinite_row_never_binds() -> None:
    result = solve_dense(np.eye(2), [-1.0, -1.0], [[1.0, 0.0], [0.0, 1.0]], [np.inf, 0.5])
    assert result.x is not None
    np.testing.assert_allclose(result.x, [1.0, 0.5], atol=1e-15)
    assert result.active == (1,)


@pytest.mark.parametrize(
    ("kwargs", "error"),
    [
        ({"P": np.ones((2, 3))}, DimensionError),
        ({"P": [[1.0, 2.0], [2.0, 1.0]]}, InvalidParameterError),  # indefinite
        ({"P": [[1.0, 0.5], [0.0, 1.0]]}, InvalidParameterError),  # not symmetric
        ({"P": [[np.nan, 0.0], [0.0, 1.0]]}, InvalidParameterError),
        ({"q": [1.0, 2.0, 3.0]}, DimensionError),
        ({"q": [np.inf, 0.0]}, InvalidParameterError),
        ({"G": [[1.0, 0.0, 0.0]], "h": [1.0]}, DimensionError),
        ({"G": [[1.0, 0.0]], "h": [1.0, 2.0]}, DimensionError),
        ({"G": [[1.0, 0.0]]}, InvalidParameterError),  # G without h
        ({"G": [[np.nan, 0.0]], "h": [1.0]}, InvalidParameterError),
        ({"G": [[1.0, 0.0]], "h": [np.nan]}, InvalidParameterError),
        ({"G": [[1.0, 0.0]], "h": [-np.inf]}, InvalidParameterError),
        ({"lb": [np.inf, 0.0]}, InvalidParameterError),
        ({"ub": [0.0, np.nan]}, InvalidParameterError),
        ({"lb": [0.0, 0.0, 0.0]}, DimensionError),
        ({"A": [[1.0, 0.0]], "b": [np.nan]}, InvalidParameterError),
    ],
)
def test_dense_rejects_bad_input(kwargs: dict[str, object], error: type[Exception]) -> None:
    arguments: dict[str, object] = {"P": np.eye(2), "q": np.zeros(2), **kwargs}
    with pytest.raises(error):
        solve_dense(**arguments)  # type: ignore[arg-type]


def test_dense_qp_keeps_its_own_copy_of_p() -> None:
    P = np.eye(2)
    qp = DenseQP(P)
    P[0, 0] = 100.0
    np.testing.assert_array_equal(qp.P, np.eye(2))
    result = qp.solve([-1.0, 0.0])
    assert result.x is not None
    np.testing.assert_allclose(result.x, [1.0, 0.0])
    assert qp.objective(result.x, [-1.0, 0.0]) == pytest.approx(-0.5)


def test_dense_scalar_bounds_broadcast() -> None:
    result = solve_dense(np.eye(2), [-5.0, 5.0], lb=-1.0, ub=1.0)
    assert result.x is not None
    np.testing.assert_allclose(result.x, [1.0, -1.0])
    np.testing.assert_allclose(result.bound_multipliers, [4.0, -4.0])


@pytest.mark.parametrize("k", [100, 500])
@pytest.mark.parametrize("m", [2, 3])
def test_dense_many_rows_with_duplicates_satisfy_kkt(k: int, m: int) -> None:
    # KKT conditions certify optimality of a convex QP, so they check large instances
    # that the brute force cannot enumerate; half of the rows repeat the other half.
    rng = np.random.default_rng([k, m])
    for _ in range(5):
        W = rng.normal(size=(m, m)) + 2.0 * np.eye(m)
        P = W.T @ W
        G = rng.normal(size=(k, m))
        G[k // 2 :] = G[: k - k // 2]
        h = G @ (0.3 * rng.normal(size=m)) + rng.uniform(0.0, 1.0, k)
        q = 10.0 * rng.normal(size=m)
        bounds = (-np.ones(m), np.ones(m))
        for lb, ub in ((None, None), bounds):
            result = solve_dense(P, q, G, h, lb=lb, ub=ub)
            assert result.found
            assert_kkt(result, P, q, G, h, lb, ub)


def test_dense_backend_module_reexports_the_package_api() -> None:
    from hnbf.backends import dense, dense_

    assert dense_.__all__ == dense.__all__
    for name in dense.__all__:
        assert getattr(dense_, name) is getattr(dense, name)
    assert DenseQP is dense.api.DenseQP


@pytest.mark.parametrize(
    ("m", "rows", "equalities", "kernel"),
    [
        (1, 4, False, "interval_1d"),
        (1, 65, False, "goldfarb_idnani"),
        (2, 4, False, "goldfarb_idnani_2d"),
        (3, 4, False, "goldfarb_idnani_3d"),
        (2, 4, True, "goldfarb_idnani"),
        (4, 4, False, "goldfarb_idnani"),
    ],
)
def test_dense_dispatches_each_case_to_its_kernel(
    m: int, rows: int, equalities: bool, kernel: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    from hnbf.backends.dense import api

    names = ("interval_1d", "goldfarb_idnani_2d", "goldfarb_idnani_3d", "goldfarb_idnani")
    called: list[str] = []
    for name in names:
        real = getattr(api, name)

        def spy(*args: object, _name: str = name, _real: object = real) -> object:
            called.append(_name)
            return _real(*args)  # type: ignore[operator]

        monkeypatch.setattr(api, name, spy)
    rng = np.random.default_rng([m, rows])
    G = rng.normal(size=(rows, m))
    A, b = (np.zeros((0, m)), np.zeros(0)) if equalities else (None, None)
    result = solve_dense(np.eye(m), rng.normal(size=m), G, np.ones(rows), A, b)
    assert result.found
    assert called == [kernel]
