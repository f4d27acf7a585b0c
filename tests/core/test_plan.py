"""The compiled row plan (issue 10, "compile once, call many") against the tree walk."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hnbf import (
    Barrier,
    DimensionError,
    DiskBarrier,
    HalfSpaceBarrier,
    HybridBarrier,
    InvalidParameterError,
    PairwiseSeparationBarrier,
    PointSetBarrier,
    SafetyFilter,
    SmoothBarrier,
    all_of,
    any_of,
)
from hnbf.core import class_k
from hnbf.core.barriers import IdentityMap, MappedBarrier, OffsetPointMap
from hnbf.core.barriers.plan import CompositePlan, PlanCache, RowPlan, compile_plan
from hnbf.core.systems import ControlAffine, SingleIntegrator, Unicycle

# Dyadic grid values: every value, gradient and difference is exact in floating point, so the
# plan and the walk must agree on every comparison with ε, ties included.
grid = st.integers(-12, 12).map(lambda k: k / 4.0)
point = st.tuples(grid, grid).map(np.array)
radius = st.integers(0, 8).map(lambda k: k / 4.0)
normal = point.filter(lambda n: bool(np.any(n)))


def moving_plane(n: np.ndarray, b: float) -> SmoothBarrier:
    """A user callable: h(x, t) = nᵀx − b + t/2, ∂h/∂t = 1/2 (not stackable)."""
    return SmoothBarrier(
        lambda x, t: float(n @ x) - b + 0.5 * t,
        lambda x, t: n.copy(),
        dim=2,
        time_derivative=lambda x, t: 0.5,
        name="moving plane",
    )


@dataclass(frozen=True)
class AffineMap:
    """p = A x + b on R² (a test map with a constant Jacobian; dyadic entries stay exact)."""

    A: tuple[tuple[float, float], tuple[float, float]]
    b: tuple[float, float]
    state_dim: int = 2
    output_dim: int = 2

    def position(self, x: np.ndarray) -> np.ndarray:
        result: np.ndarray = np.array(self.A) @ x + np.array(self.b)
        return result

    def jacobian(self, x: np.ndarray) -> np.ndarray:
        return np.array(self.A)


stackable = st.one_of(
    st.builds(DiskBarrier, point, radius),
    st.builds(HalfSpaceBarrier, normal, grid),
    st.builds(
        PointSetBarrier,
        st.lists(point, min_size=0, max_size=5).map(lambda m: np.array(m).reshape(-1, 2)),
        radius,
    ),
    # The two coordinates of x as points of R¹: h = min over the pairs of (x_i − x_j)² − d².
    st.builds(
        PairwiseSeparationBarrier,
        st.sampled_from([2, [[1], [0]]]),
        radius,
        point_dim=st.just(1),
        pairs=st.sampled_from([None, [[1, 0]], [[0, 1], [1, 0]], []]),
    ),
)


def nested(children: st.SearchStrategy[Barrier]) -> st.SearchStrategy[Barrier]:
    """∧, ∨, ¬ and identity maps over ``children``."""
    return st.one_of(
        st.lists(children, min_size=1, max_size=4).map(all_of),
        st.lists(children, min_size=1, max_size=4).map(any_of),
        children.map(lambda child: ~child),
        children.map(lambda child: MappedBarrier(child, IdentityMap(2))),
    )


affine = st.builds(
    AffineMap, st.tuples(st.tuples(grid, grid), st.tuples(grid, grid)), st.tuples(grid, grid)
)
# A subtree of stacked leaves under a (non-identity) map: its leaves are evaluated at p = φ(x).
mapped = st.builds(MappedBarrier, st.recursive(stackable, nested, max_leaves=4), affine)
leaf = st.one_of(stackable, st.builds(moving_plane, normal, grid), mapped)
tree = st.recursive(leaf, nested, max_leaves=10)
margin = st.one_of(st.just(0.0), radius, st.floats(0.0, 30.0))


def assert_same_rows(
    plan: RowPlan | CompositePlan, barrier: Barrier, x: np.ndarray, t: float, eps: float
) -> None:
    """The plan (or a composite plan) keeps the walk's rows: same leaves in the same order,
    same values."""
    walk = barrier.almost_active(x, t, eps)
    h, values, gradients, time_derivatives, kept = plan.evaluate(x, t, eps)
    assert h == walk.value or (np.isnan(h) and np.isnan(walk.value))
    assert plan.leaves(kept) == walk.leaves
    np.testing.assert_allclose(values, walk.values, rtol=0.0, atol=1e-12)
    np.testing.assert_allclose(gradients, walk.gradients, rtol=0.0, atol=1e-12)
    np.testing.assert_allclose(time_derivatives, walk.time_derivatives, rtol=0.0, atol=1e-12)


def assert_close_rows(
    plan: RowPlan | CompositePlan, barrier: Barrier, x: np.ndarray, t: float, eps: float
) -> None:
    """Off the dyadic grid: the walk's leaves in its order, h and the rows to 1e-12."""
    walk = barrier.almost_active(x, t, eps)
    h, values, gradients, time_derivatives, kept = plan.evaluate(x, t, eps)
    assert h == pytest.approx(walk.value, abs=1e-12)
    assert plan.leaves(kept) == walk.leaves
    np.testing.assert_allclose(values, walk.values, rtol=0.0, atol=1e-12)
    np.testing.assert_allclose(gradients, walk.gradients, rtol=0.0, atol=1e-12)
    np.testing.assert_allclose(time_derivatives, walk.time_derivatives, rtol=0.0, atol=1e-12)


@settings(max_examples=400, deadline=None)
@given(tree, point, st.integers(0, 8).map(lambda k: k / 4.0), margin, st.sampled_from([0, 48]))
def test_plan_keeps_the_walks_rows(
    barrier: Barrier, x: np.ndarray, t: float, eps: float, small: int
) -> None:
    """Random nested trees (∧, ∨, ¬, identity and affine maps, point sets, user callables):
    plan ≡ walk, with the structure in numpy index operations (small = 0) or Python floats."""
    plan = compile_plan(barrier, small=small)
    assert plan is not None
    assert_same_rows(plan, barrier, x, t, eps)


points = st.lists(point, min_size=0, max_size=5).map(lambda m: np.array(m).reshape(-1, 2))


@settings(max_examples=200, deadline=None)
@given(
    st.lists(
        st.one_of(
            st.builds(DiskBarrier, point, radius), st.builds(PointSetBarrier, points, radius)
        ),
        min_size=1,
        max_size=12,
    ),
    st.booleans(),
    point,
    margin,
)
def test_flat_disk_kernel_keeps_the_walks_rows(
    leaves: list[Barrier], negated: bool, x: np.ndarray, eps: float
) -> None:
    """The flat obstacle field (one ∧ of disks and point sets, empty ones included, or its
    negation, a ∨): the flat kernel, plan ≡ walk."""
    barrier: Barrier = all_of(leaves)
    if negated:
        barrier = ~barrier
    plan = compile_plan(barrier)
    assert plan is not None
    if plan.components and (len(leaves) > 1 or isinstance(leaves[0], PointSetBarrier)):
        assert plan._disks is not None  # (a single disk is a leaf)
    assert_same_rows(plan, barrier, x, 0.0, eps)


@settings(max_examples=100, deadline=None)
@given(st.lists(st.floats(-3.0, 3.0), min_size=2, max_size=2).map(np.array), tree, margin)
def test_plan_values_on_arbitrary_states(x: np.ndarray, barrier: Barrier, eps: float) -> None:
    """Off the grid the floats may round differently; h and the kept values agree to 1e-12."""
    plan = compile_plan(barrier)
    assert plan is not None
    walk = barrier.almost_active(x, 0.0, eps)
    h, values, _, _, kept = plan.evaluate(x, 0.0, eps)
    assert h == pytest.approx(walk.value, abs=1e-12) or np.isinf(h)
    mine = dict(zip(plan.leaves(kept), values.tolist(), strict=True))
    theirs = dict(zip(walk.leaves, walk.values.tolist(), strict=True))
    for path in mine.keys() & theirs.keys():
        assert mine[path] == pytest.approx(theirs[path], abs=1e-12)


@pytest.mark.parametrize("small", [0, 48])
@pytest.mark.filterwarnings("ignore:overflow encountered", "ignore:invalid value encountered")
def test_overflowing_values_are_left_to_the_walk(small: int) -> None:
    """‖x − c‖² = ∞ beside a half-space (0·∞ in the one expression): the walk decides."""
    barrier = (DiskBarrier([0.0, 0.0], 1.0) | HalfSpaceBarrier([1.0, 0.0], 0.0)) & ~DiskBarrier(
        [1.0, 1.0], 0.5
    )
    plan = compile_plan(barrier, small=small)
    assert plan is not None
    for x in (np.array([1e200, 0.0]), np.array([-1e200, 3.0])):
        assert_same_rows(plan, barrier, x, 0.0, 1.0)


def test_uncompilable_trees_give_none() -> None:
    """A map of a map, a user callable under a map and hybrid nodes are walked."""
    disk = DiskBarrier([1.0, 0.0], 0.5)
    shift = AffineMap(((1.0, 0.0), (0.0, 1.0)), (0.5, 0.0))
    assert compile_plan(MappedBarrier(MappedBarrier(disk, shift), OffsetPointMap(0.1))) is None
    callable_leaf = moving_plane(np.array([1.0, 0.0]), 0.0)
    assert compile_plan(MappedBarrier(callable_leaf, OffsetPointMap(0.1))) is None
    hybrid = HybridBarrier(0.0)
    hybrid.switch(0.0, disk)
    assert compile_plan(hybrid & disk) is None
    assert compile_plan(disk & disk) is not None
    assert compile_plan(MappedBarrier(disk, OffsetPointMap(0.1))) is not None


@settings(max_examples=100, deadline=None)
@given(
    st.lists(st.floats(-2.0, 2.0), min_size=3, max_size=3).map(np.array),
    st.floats(0.0, 1.0),
    st.booleans(),
    st.booleans(),
)
def test_unicycle_look_ahead_point_keeps_the_walks_rows(
    x: np.ndarray, eps: float, small: bool, fenced: bool
) -> None:
    """The NID setup of Sec. IV-A: disks and points on p = s + l R(θ) e1 (alone: the flat
    obstacle kernel on p), or with a geofence on the state itself; h, rows and J_φᵀ∇h as the
    walk gives them (to 1e-12)."""
    obstacles = all_of(DiskBarrier(c, 0.3) for c in ([1.0, 0.0], [-0.5, 0.8], [0.2, -1.0]))
    points = PointSetBarrier([[0.5, 0.5], [1.5, -0.5], [-1.0, -1.0]], 0.2)
    barrier: Barrier = MappedBarrier(obstacles & points, OffsetPointMap(0.05))
    if fenced:
        barrier = barrier & HalfSpaceBarrier([0.0, 1.0, 0.0], -3.0)
    plan = compile_plan(barrier, small=48 if small else 0)
    assert plan is not None
    assert_close_rows(plan, barrier, x, 0.0, eps)


def test_plan_counts_its_components() -> None:
    """Every point is a component; only the callables are not stacked."""
    barrier = (
        DiskBarrier([0, 0], 1)
        & PointSetBarrier([[1, 1], [2, 2]], 0.1)
        & moving_plane(np.array([1.0, 0.0]), 0.0)
    )
    plan = compile_plan(barrier)
    assert plan is not None
    assert (plan.components, plan.stacked, plan.dim) == (4, 3, 2)
    assert "4 components" in repr(plan)


def test_filter_rows_come_from_the_plan() -> None:
    """SafetyFilter compiles at construction and its rows are the walk's."""
    barrier = all_of(DiskBarrier(c, 0.3) for c in ([1.0, 0.0], [-0.6, 0.8], [0.0, -0.9]))
    barrier = barrier & HalfSpaceBarrier([0.0, -1.0], -2.0)
    for argument in ("composite", "component"):
        for alpha in (class_k.linear(2.0), class_k.cubic(3.0), lambda h: h / (1 + abs(h))):
            safety = SafetyFilter(
                SingleIntegrator(2), barrier, alpha=alpha, eps=1.0, alpha_argument=argument
            )
            assert safety.plan is not None
            x = np.array([0.5, 0.2])
            active, A, b = safety.rows(x)
            walk = barrier.almost_active(x, eps=1.0)
            assert active.leaves == walk.leaves
            np.testing.assert_array_equal(A, walk.gradients)
            h_arg = np.full(len(walk), walk.value) if argument == "composite" else walk.values
            expected = -np.array([safety.alpha(float(v)) for v in h_arg])
            np.testing.assert_allclose(b, expected, rtol=1e-15, atol=0.0)


def test_filter_with_general_dynamics_matches_the_integrator() -> None:
    """The ẋ = u shortcut (no f, g calls) gives the rows of the general path."""
    barrier = DiskBarrier([1.0, 0.0], 0.3) | ~HalfSpaceBarrier([1.0, 1.0], 3.0)
    general = ControlAffine(lambda x: np.zeros(2), lambda x: np.eye(2), 2, 2)
    x, u = np.array([0.2, 0.1]), np.array([1.0, 0.0])
    fast = SafetyFilter(SingleIntegrator(2), barrier, alpha=1.0, eps=0.5)
    slow = SafetyFilter(general, barrier, alpha=1.0, eps=0.5)
    (fast_active, fast_A, fast_b), (slow_active, slow_A, slow_b) = fast.rows(x), slow.rows(x)
    np.testing.assert_array_equal(fast_active.values, slow_active.values)
    np.testing.assert_array_equal(fast_A, slow_A)
    np.testing.assert_array_equal(fast_b, slow_b)
    np.testing.assert_array_equal(fast.filter(x, u).u, slow.filter(x, u).u)


@pytest.mark.parametrize(
    ("x", "error"),
    [
        ([0.0, np.nan], InvalidParameterError),
        (np.array([np.inf, 0.0]), InvalidParameterError),
        (np.zeros(3), DimensionError),
        (np.zeros((2, 1)), DimensionError),
    ],
)
def test_fast_state_check_still_refuses(x: Any, error: type[Exception]) -> None:
    """The fast path takes only finite float64 vectors of the right shape."""
    safety = SafetyFilter(SingleIntegrator(2), DiskBarrier([1.0, 0.0], 0.3), alpha=1.0)
    with pytest.raises(error):
        safety.filter(x, [0.0, 0.0])
    with pytest.raises(error):
        safety.filter([0.0, 0.0], x)


def test_fast_state_check_accepts_what_the_full_check_accepts() -> None:
    """Lists, ints, float32 and huge finite entries (‖x‖² overflows) still filter."""
    safety = SafetyFilter(SingleIntegrator(2), HalfSpaceBarrier([1.0, 0.0], -1.0), alpha=1.0)
    reference = safety.filter(np.array([0.5, 0.0]), np.array([-1.0, 0.0])).u
    for x in ([0.5, 0], np.array([0.5, 0.0], dtype=np.float32), (0.5, 0.0)):
        np.testing.assert_array_equal(safety.filter(x, [-1, 0]).u, reference)
    huge = safety.filter(np.array([1e200, 0.0]), np.zeros(2))
    assert huge.h == 1e200
    assert not huge.modified


def test_hybrid_switch_compiles_only_the_new_mode() -> None:
    """One plan per mode, cached by identity: a switch compiles the new mode, once."""
    geofence = HalfSpaceBarrier([0.0, 1.0], -2.0)
    first = PointSetBarrier([[1.0, 0.0], [0.0, 1.0]], 0.2) & geofence
    second = PointSetBarrier([[2.0, 0.0]], 0.2) & geofence
    hybrid = HybridBarrier(0.0, dim=2)
    safety = SafetyFilter(SingleIntegrator(2), hybrid, alpha=1.0, eps=0.5)
    assert safety.plan is None
    cache = safety._modes
    assert isinstance(cache, PlanCache)
    hybrid.switch(0.0, first, alpha=class_k.linear(4.0))
    x, u = np.array([0.5, 0.5]), np.array([1.0, 1.0])
    for _ in range(3):
        safety.filter(x, u, 0.5)
    assert cache.compiled == 1
    hybrid.switch(1.0, second)
    # The new mode is walked on its first use and compiled on its second, as two runs: its
    # new points, and the geofence (first met with the first mode's points); back in the
    # first interval, the first mode's plan is kept.
    for t, compiled in ((1.5, 1), (0.5, 1), (1.5, 3), (2.0, 3)):
        active, _, _ = safety.rows(x, t)
        assert cache.compiled == compiled
        walk = hybrid.almost_active(x, t, 0.5)
        assert active.leaves == walk.leaves
        assert active.prescribed == walk.prescribed
        np.testing.assert_array_equal(active.values, walk.values)
    assert cache.compiled == 3
    # A third mode with the same geofence compiles its points only.
    hybrid.switch(3.0, PointSetBarrier([[0.0, 2.0]], 0.2) & geofence)
    for _ in range(3):
        safety.rows(x, 3.5)
    assert cache.compiled == 4


def test_plan_cache_is_bounded_and_by_identity() -> None:
    """Walked on first use, compiled on the second, then kept; the oldest is dropped."""
    cache = PlanCache(size=2)
    disks = [DiskBarrier([float(k), 0.0], 0.1) for k in range(3)]
    for disk in disks:
        assert cache.get(disk) is None
        plan = cache.get(disk)
        assert plan is not None
        assert cache.get(disk) is plan
    assert cache.compiled == 3
    assert cache.get(DiskBarrier([2.0, 0.0], 0.1)) is None  # equal, not the same object
    assert cache.get(disks[0]) is None  # dropped when the later ones came in
    assert cache.compiled == 3


def test_hybrid_modes_that_do_not_compile_are_walked() -> None:
    """A mode with a map of a map falls back to the walk, with its α^k."""
    hybrid = HybridBarrier(0.0)
    shift = AffineMap(((1.0, 0.0), (0.0, 1.0)), (0.5, 0.0))
    inner = MappedBarrier(PointSetBarrier([[1.0, 0.0]], 0.2), shift)
    mode = MappedBarrier(inner, OffsetPointMap(0.1))
    hybrid.switch(0.0, mode, alpha=2.0)
    system = Unicycle()
    safety = SafetyFilter(system, hybrid, alpha=1.0, eps=0.1)
    for _ in range(2):  # walked on the mode's first use, and on its second: no plan
        active, _, b = safety.rows([0.0, 0.0, 0.0], 0.0)
    assert safety._modes is not None
    assert safety._modes.compiled == 1
    walk = hybrid.almost_active([0.0, 0.0, 0.0], 0.0, 0.1)
    assert active.leaves == walk.leaves
    assert len(active.prescribed) == 1
    assert b == pytest.approx([-2.0 * walk.value])  # α^k = 2h, f = 0


@pytest.mark.parametrize("negated", [False, True])
@pytest.mark.parametrize("size", [1, 3, 32, 33, 60])
@pytest.mark.parametrize("eps", [0.0, 0.5, 1e6])
def test_flat_kernel_extremes_in_floats_equal_the_reductions(
    monkeypatch: pytest.MonkeyPatch, negated: bool, size: int, eps: float
) -> None:
    """A flat kernel's min and max in Python floats (few values on x) and in numpy
    reductions give the same rows, bit for bit, and the walk's."""
    from hnbf.core.barriers import plan_flat

    rng = np.random.default_rng(size)
    centers = rng.integers(-12, 13, (size, 2)) / 4.0
    barrier: Barrier = all_of(
        DiskBarrier(c, r) for c, r in zip(centers, rng.integers(1, 5, size) / 4.0, strict=True)
    )
    barrier = ~barrier if negated else barrier
    with monkeypatch.context() as numpy_plan:  # the NumPy flat kernel, not the compiled one
        numpy_plan.setenv("HNBF_JIT", "0")
        plan = compile_plan(barrier)
    assert plan is not None
    assert plan._kernel is None or plan._kernel.compiled is None
    states = [*(rng.integers(-12, 13, (8, 2)) / 4.0), np.array([np.nan, 0.0])]
    for x in states:  # a NaN state (never one the filter passes): no w is compared in floats
        floats = plan.evaluate(x, 0.0, eps)
        with monkeypatch.context() as patched:
            patched.setattr(plan_flat, "_FLOAT_EXTREMES", 0)
            reduced = plan.evaluate(x, 0.0, eps)
        np.testing.assert_array_equal(floats[0], reduced[0])
        for mine, theirs in zip(floats[1:], reduced[1:], strict=True):
            np.testing.assert_array_equal(mine, theirs)
        if not np.isnan(x).any():
            assert_same_rows(plan, barrier, x, 0.0, eps)


def test_a_plan_knows_whether_a_row_can_depend_on_time() -> None:
    """Only a user leaf with its own ∂h/∂t makes a plan time-varying."""
    disks = compile_plan(DiskBarrier([0.0, 0.0], 1.0) & DiskBarrier([2.0, 0.0], 0.5))
    still = SmoothBarrier(lambda x, t: float(x[0]), lambda x, t: np.array([1.0, 0.0]), dim=2)
    moving = moving_plane(np.array([1.0, 0.0]), 0.5)
    assert disks is not None
    assert disks.time_invariant
    assert (plan := compile_plan(still & DiskBarrier([2.0, 0.0], 0.5))) is not None
    assert plan.time_invariant
    assert (plan := compile_plan(moving & DiskBarrier([2.0, 0.0], 0.5))) is not None
    assert not plan.time_invariant


def test_flat_pair_kernel_with_a_nan_value_takes_numpy_extremes(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """A NaN among a few w (never on a state the filter passes) goes to the reductions, which
    keep it: Python's min would pass over a NaN after the first entry."""
    from hnbf.core.barriers import plan_flat

    with monkeypatch.context() as numpy_plan:  # the NumPy flat kernel, not the compiled one
        numpy_plan.setenv("HNBF_JIT", "0")
        plan = compile_plan(PairwiseSeparationBarrier(3, 0.5))
    assert plan is not None
    x = np.array([0.0, 0.0, 1.0, 1.0, np.nan, 0.0])  # pairs (0, 2) and (1, 2) are NaN
    floats = plan.evaluate(x, 0.0, 1e6)
    with monkeypatch.context() as patched:
        patched.setattr(plan_flat, "_FLOAT_EXTREMES", 0)
        reduced = plan.evaluate(x, 0.0, 1e6)
    assert np.isnan(floats[0])
    for mine, theirs in zip(floats, reduced, strict=True):
        np.testing.assert_array_equal(mine, theirs)


magnitude = st.floats(-1e160, 1e160, allow_nan=False).filter(lambda v: v == 0.0 or abs(v) > 1e-160)


@settings(max_examples=200, deadline=None)
@given(
    st.lists(st.tuples(magnitude, magnitude), min_size=2, max_size=40),
    st.tuples(magnitude, magnitude),
    st.booleans(),
)
def test_flat_kernel_squares_are_the_reductions_floats(
    centers: list[tuple[float, float]], x: tuple[float, float], pairs: bool
) -> None:
    """‖δ‖² of planar differences as a dot product with ones is the row sum of numpy's
    reduction, bit for bit, over every magnitude (overflow to ∞ included)."""
    if pairs:
        barrier: Barrier = PairwiseSeparationBarrier(len(centers), 0.5)
        state = np.array(centers, dtype=np.float64).ravel()
        plan = compile_plan(barrier)
        assert plan is not None
        first, second = np.triu_indices(len(centers), 1)
        points = state.reshape(-1, 2)
        delta = points[first] - points[second]
        offsets = np.full(first.shape[0], 0.25)
    else:
        barrier = all_of(DiskBarrier(c, 0.5) for c in centers)
        state = np.array(x)
        plan = compile_plan(barrier)
        assert plan is not None
        delta = state - np.array(centers)
        offsets = np.full(len(centers), 0.25)
    with np.errstate(over="ignore", invalid="ignore"):
        assert plan._kernel is not None
        values, _, _ = plan._kernel.values(state)
        expected = np.add.reduce(delta * delta, axis=1) - offsets
    np.testing.assert_array_equal(values, expected)
    assert np.array_equal(np.signbit(values), np.signbit(expected))
