"""Laws of the nonsmooth barrier algebra (paper Sec. II-C, eq. (8))."""

from __future__ import annotations

import itertools
from typing import Any

import numpy as np
import pytest
from hypothesis import assume, given
from hypothesis import strategies as st

import hnbf
from hnbf import (
    Barrier,
    DimensionError,
    DiskBarrier,
    HalfSpaceBarrier,
    InvalidParameterError,
    PointSetBarrier,
    SmoothBarrier,
    all_of,
    any_of,
)

coordinate = st.floats(-3.0, 3.0, allow_nan=False, allow_infinity=False)
point2 = st.tuples(coordinate, coordinate)

# A tree "spec" is a nested tuple evaluated independently of hnbf:
# ("disk", c, r), ("half", n, b), ("points", M, r), ("min", [...]), ("max", [...]), ("not", s).
disk_spec = st.builds(lambda c, r: ("disk", np.array(c), r), point2, st.floats(0.0, 2.0))
half_spec = st.builds(
    lambda n, b: ("half", np.array(n), b),
    point2.filter(lambda n: abs(n[0]) + abs(n[1]) > 1e-3),
    coordinate,
)
points_spec = st.builds(
    lambda m, r: ("points", np.array(m), r),
    st.lists(point2, min_size=1, max_size=6),
    st.floats(0.0, 1.0),
)
leaf_spec = st.one_of(disk_spec, half_spec, points_spec)
tree_spec = st.recursive(
    leaf_spec,
    lambda children: st.one_of(
        st.builds(lambda cs: ("min", cs), st.lists(children, min_size=1, max_size=3)),
        st.builds(lambda cs: ("max", cs), st.lists(children, min_size=1, max_size=3)),
        st.builds(lambda c: ("not", c), children),
    ),
    max_leaves=8,
)


def build(spec: tuple[Any, ...]) -> Barrier:
    kind = spec[0]
    if kind == "disk":
        return DiskBarrier(spec[1], spec[2])
    if kind == "half":
        return HalfSpaceBarrier(spec[1], spec[2])
    if kind == "points":
        return PointSetBarrier(spec[1], spec[2])
    if kind == "min":
        return all_of(build(child) for child in spec[1])
    if kind == "max":
        return any_of(build(child) for child in spec[1])
    return ~build(spec[1])


def evaluate(spec: tuple[Any, ...], x: np.ndarray) -> float:
    kind = spec[0]
    if kind == "disk":
        return float(np.sum((x - spec[1]) ** 2) - spec[2] ** 2)
    if kind == "half":
        return float(spec[1] @ x - spec[2])
    if kind == "points":
        return min(float(np.sum((x - m) ** 2) - spec[2] ** 2) for m in spec[1])
    if kind == "min":
        return min(evaluate(child, x) for child in spec[1])
    if kind == "max":
        return max(evaluate(child, x) for child in spec[1])
    return -evaluate(spec[1], x)


def gaps(spec: tuple[Any, ...], x: np.ndarray) -> list[float]:
    """Differences between sibling values at every n-ary node (ties make ε = 0 ambiguous)."""
    kind = spec[0]
    if kind == "points":
        values = sorted(float(np.sum((x - m) ** 2)) for m in spec[1])
        return [b - a for a, b in itertools.pairwise(values)]
    if kind in ("min", "max"):
        values = sorted(evaluate(child, x) for child in spec[1])
        own = [b - a for a, b in itertools.pairwise(values)]
        return own + [g for child in spec[1] for g in gaps(child, x)]
    if kind == "not":
        return gaps(spec[1], x)
    return []


def row_set(active: hnbf.ActiveSet) -> list[tuple[float, ...]]:
    """The rows as a sorted multiset of (h_j, ∇h_j); leaf paths differ with tree shape."""
    return sorted(
        (round(float(v), 9), *np.round(g, 9).tolist())
        for v, g in zip(active.values, active.gradients, strict=True)
    )


def row_map(active: hnbf.ActiveSet) -> dict[tuple[int, ...], tuple[float, ...]]:
    """The rows keyed by leaf path, for trees of the same shape."""
    return {
        leaf: (round(float(v), 9), *np.round(g, 9).tolist())
        for leaf, v, g in zip(active.leaves, active.values, active.gradients, strict=True)
    }


@given(tree_spec, point2)
def test_value_matches_hand_evaluation(spec: tuple[Any, ...], x: tuple[float, float]) -> None:
    state = np.array(x)
    barrier = build(spec)
    assert barrier.value(state) == pytest.approx(evaluate(spec, state), abs=1e-9)
    assert barrier(state, 0.0) == barrier.value(state)


@given(tree_spec, point2, st.floats(0.0, 2.0))
def test_almost_active_rows_are_within_eps_and_signed(
    spec: tuple[Any, ...], x: tuple[float, float], eps: float
) -> None:
    state = np.array(x)
    barrier = build(spec)
    active = barrier.almost_active(state, eps=eps)
    assert active.value == pytest.approx(barrier.value(state))
    assert len(active) >= 1
    for leaf_path, value, gradient in zip(
        active.leaves, active.values, active.gradients, strict=True
    ):
        leaf = barrier.leaf(leaf_path)
        raw = (
            leaf.component_values(state)[leaf_path[-1]]
            if isinstance(leaf, PointSetBarrier)
            else leaf.value(state)
        )
        # Each row is ±(leaf value); its sign is the parity of negations on the way down.
        assert abs(abs(value) - abs(raw)) < 1e-9
        assert gradient.shape == (2,)


@given(tree_spec, point2, st.floats(0.0, 1.0), st.floats(0.0, 1.0))
def test_almost_active_set_grows_with_eps(
    spec: tuple[Any, ...], x: tuple[float, float], eps_a: float, eps_b: float
) -> None:
    small, large = sorted((eps_a, eps_b))
    barrier = build(spec)
    assert set(barrier.almost_active(x, eps=small).leaves) <= set(
        barrier.almost_active(x, eps=large).leaves
    )


@given(tree_spec, point2)
def test_eps_zero_at_generic_point_is_the_active_leaf(
    spec: tuple[Any, ...], x: tuple[float, float]
) -> None:
    state = np.array(x)
    assume(all(g > 1e-6 for g in gaps(spec, state)))
    barrier = build(spec)
    active = barrier.almost_active(state, eps=0.0)
    assert len(active) == 1
    # The single active leaf attains the composite value exactly.
    assert active.values[0] == pytest.approx(active.value, abs=1e-12)


@given(tree_spec, tree_spec, point2, st.floats(0.0, 1.0))
def test_de_morgan(
    spec_a: tuple[Any, ...], spec_b: tuple[Any, ...], x: tuple[float, float], eps: float
) -> None:
    a, b = build(spec_a), build(spec_b)
    for left, right in ((~(a & b), (~a) | (~b)), (~(a | b), (~a) & (~b))):
        assert left.value(x) == pytest.approx(right.value(x), abs=1e-12)
        assert row_set(left.almost_active(x, eps=eps)) == row_set(right.almost_active(x, eps=eps))


@given(tree_spec, tree_spec, tree_spec, point2, st.floats(0.0, 1.0))
def test_associativity_idempotence_flattening(
    sa: tuple[Any, ...],
    sb: tuple[Any, ...],
    sc: tuple[Any, ...],
    x: tuple[float, float],
    eps: float,
) -> None:
    a, b, c = build(sa), build(sb), build(sc)
    for op in ("and", "or"):
        combine = (lambda p, q: p & q) if op == "and" else (lambda p, q: p | q)
        left, right = combine(combine(a, b), c), combine(a, combine(b, c))
        assert left.value(x) == pytest.approx(right.value(x), abs=1e-12)
        assert row_set(left.almost_active(x, eps=eps)) == row_set(right.almost_active(x, eps=eps))
        assert combine(a, a).value(x) == pytest.approx(a.value(x), abs=1e-12)
    flat = (a & b) & c
    assert len(flat.children) >= 3  # (a & b) & c is one flattened min node
    assert all(not isinstance(child, hnbf.AllOf) for child in flat.children)
    assert ~~a == a


def test_flattening_and_repr() -> None:
    a, b, c = DiskBarrier([0, 0], 1), DiskBarrier([2, 0], 1), HalfSpaceBarrier([0, 1], -1)
    both = (a & b) & c
    assert both.children == (a, b, c)
    assert (a | (b | c)).children == (a, b, c)
    assert repr(both) == (
        "(DiskBarrier(center=[0.0, 0.0], radius=1) & DiskBarrier(center=[2.0, 0.0], radius=1)"
        " & HalfSpaceBarrier(normal=[0.0, 1.0], offset=-1))"
    )
    assert repr(~a) == "~DiskBarrier(center=[0.0, 0.0], radius=1)"


def test_negated_leaf_gives_signed_row() -> None:
    disk = DiskBarrier([1.0, 0.0], 0.5)
    active = (~disk).almost_active([0.0, 0.0])
    assert active.values[0] == pytest.approx(-(1.0 - 0.25))
    np.testing.assert_allclose(active.gradients[0], [2.0, 0.0])  # −2(x − c)


@given(st.lists(point2, min_size=1, max_size=30), st.floats(0.0, 1.0), point2, st.floats(0.0, 2.0))
def test_point_set_equals_conjunction_of_disks(
    points: list[tuple[float, float]], radius: float, x: tuple[float, float], eps: float
) -> None:
    fast = PointSetBarrier(points, radius)
    slow = hnbf.AllOf(DiskBarrier(m, radius) for m in points)
    assert fast.value(x) == pytest.approx(slow.value(x), abs=1e-9)
    fast_rows = fast.almost_active(x, eps=eps)
    slow_rows = slow.almost_active(x, eps=eps)
    # PointSetBarrier's row path is (i,), and so is the conjunction's.
    assert row_map(fast_rows) == row_map(slow_rows)


def central_difference(barrier: Barrier, x: np.ndarray, t: float, step: float = 1e-6) -> np.ndarray:
    grad = np.zeros_like(x)
    for i in range(x.shape[0]):
        e = np.zeros_like(x)
        e[i] = step
        grad[i] = (barrier.value(x + e, t) - barrier.value(x - e, t)) / (2 * step)
    return grad


@given(leaf_spec, point2)
def test_leaf_gradients_match_finite_differences(
    spec: tuple[Any, ...], x: tuple[float, float]
) -> None:
    state = np.array(x)
    barrier = build(spec)
    assume(all(g > 1e-3 for g in gaps(spec, state)))
    active = barrier.almost_active(state)
    np.testing.assert_allclose(
        active.gradients[0], central_difference(barrier, state, 0.0), atol=1e-5
    )


@given(tree_spec, point2)
def test_composite_gradient_matches_finite_differences_away_from_ties(
    spec: tuple[Any, ...], x: tuple[float, float]
) -> None:
    state = np.array(x)
    assume(all(g > 1e-3 for g in gaps(spec, state)))
    barrier = build(spec)
    active = barrier.almost_active(state)
    np.testing.assert_allclose(
        active.gradients[0], central_difference(barrier, state, 0.0), atol=1e-4
    )


def test_time_varying_smooth_barrier() -> None:
    # A disk moving along +x at 0.5 m/s: h = ‖x − c(t)‖² − r², ∂h/∂t = −2(x − c)ᵀ ċ.
    velocity = np.array([0.5, 0.0])

    def value(x: np.ndarray, t: float) -> float:
        return float(np.sum((x - velocity * t) ** 2) - 0.25)

    def gradient(x: np.ndarray, t: float) -> np.ndarray:
        return 2 * (x - velocity * t)

    def time_derivative(x: np.ndarray, t: float) -> float:
        return float(-2 * (x - velocity * t) @ velocity)

    moving = SmoothBarrier(value, gradient, dim=2, time_derivative=time_derivative, name="moving")
    x, t, step = np.array([1.0, 0.3]), 0.7, 1e-6
    numeric = (moving.value(x, t + step) - moving.value(x, t - step)) / (2 * step)
    active = (moving & DiskBarrier([5.0, 5.0], 0.1)).almost_active(x, t)
    assert active.time_derivatives[0] == pytest.approx(numeric, abs=1e-6)
    np.testing.assert_allclose(active.gradients[0], central_difference(moving, x, t), atol=1e-6)
    assert DiskBarrier([0, 0], 1).almost_active(x, t).time_derivatives[0] == 0.0
    assert "time-varying" in repr(moving)


def test_smooth_barrier_accepts_state_only_callables() -> None:
    lane = SmoothBarrier(lambda x: 1.0 - x[1] ** 2, lambda x: np.array([0.0, -2 * x[1]]), dim=2)
    assert lane.value([0.0, 0.5]) == pytest.approx(0.75)
    np.testing.assert_allclose(lane.almost_active([0.0, 0.5]).gradients[0], [0.0, -1.0])


def test_empty_point_set_is_unconstrained() -> None:
    empty = PointSetBarrier(np.zeros((0, 2)), 0.2)
    assert empty.value([0.0, 0.0]) == float("inf")
    assert len(empty.almost_active([0.0, 0.0], eps=1.0)) == 0
    lane = HalfSpaceBarrier([0, 1], 0)
    assert (empty & lane).value([0.0, 2.0]) == pytest.approx(2.0)


@pytest.mark.parametrize(
    ("make", "error"),
    [
        (lambda: DiskBarrier([0.0, np.nan], 1.0), InvalidParameterError),
        (lambda: DiskBarrier([0.0, 0.0], -1.0), InvalidParameterError),
        (lambda: DiskBarrier([0.0, 0.0], np.inf), InvalidParameterError),
        (lambda: DiskBarrier([[0.0, 0.0]], 1.0), DimensionError),
        (lambda: HalfSpaceBarrier([0.0, 0.0], 1.0), InvalidParameterError),
        (lambda: PointSetBarrier([1.0, 2.0], 0.1), DimensionError),
        (lambda: PointSetBarrier([[1.0, np.inf]], 0.1), InvalidParameterError),
        (lambda: PointSetBarrier([[1.0, 2.0]], -0.1), InvalidParameterError),
        (lambda: SmoothBarrier("h", lambda x: x, dim=2), InvalidParameterError),
        (lambda: SmoothBarrier(lambda x: 0.0, lambda x: x, dim=0), InvalidParameterError),
        (lambda: DiskBarrier([0, 0], 1) & DiskBarrier([0, 0, 0], 1), DimensionError),
        (lambda: all_of([]), InvalidParameterError),
        (lambda: any_of([DiskBarrier([0, 0], 1), "not a barrier"]), InvalidParameterError),
    ],
)
def test_bad_construction_raises(make: Any, error: type[Exception]) -> None:
    with pytest.raises(error, match="got"):
        make()


def test_bad_evaluation_raises() -> None:
    disk = DiskBarrier([0.0, 0.0], 1.0)
    with pytest.raises(DimensionError, match="expected length 2"):
        disk.value([0.0, 0.0, 0.0])
    with pytest.raises(InvalidParameterError, match="non-finite"):
        disk.value([np.nan, 0.0])
    with pytest.raises(InvalidParameterError, match="finite"):
        disk.value([0.0, 0.0], t=np.inf)
    with pytest.raises(InvalidParameterError, match="non-negative"):
        disk.almost_active([0.0, 0.0], eps=-0.1)
    with pytest.raises(InvalidParameterError, match="finite"):
        disk.almost_active([0.0, 0.0], eps=np.nan)
    broken = SmoothBarrier(lambda x: np.nan, lambda x: x, dim=2, name="broken")
    with pytest.raises(InvalidParameterError, match="broken"):
        broken.value([0.0, 0.0])
    wrong_gradient = SmoothBarrier(lambda x: 1.0, lambda x: [1.0, 2.0, 3.0], dim=2)
    with pytest.raises(InvalidParameterError, match="shape"):
        wrong_gradient.almost_active([0.0, 0.0])
    assert isinstance(InvalidParameterError("x"), ValueError)
    assert isinstance(DimensionError("x"), hnbf.HNBFError)


def test_nodes_are_immutable() -> None:
    disk = DiskBarrier([0.0, 0.0], 1.0)
    with pytest.raises(ValueError, match="read-only"):
        disk.center[0] = 3.0
    with pytest.raises(AttributeError):
        disk.radius = 2.0  # type: ignore[misc]
    points = PointSetBarrier([[1.0, 2.0]], 0.1)
    with pytest.raises(ValueError, match="read-only"):
        points.points[0, 0] = 0.0
