"""PairwiseSeparationBarrier: robots kept apart pairwise, walked and compiled (issue 10)."""

from __future__ import annotations

import itertools
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from test_plan import assert_close_rows

from hnbf import (
    AllOf,
    Barrier,
    DimensionError,
    DiskBarrier,
    HalfSpaceBarrier,
    HigherOrderBarrier,
    InvalidParameterError,
    PairwiseSeparationBarrier,
    SafetyFilter,
    SmoothBarrier,
    check_barrier,
)
from hnbf.core import class_k
from hnbf.core.barriers import MappedBarrier
from hnbf.core.barriers.leaves import difference_hessian
from hnbf.core.barriers.plan import RowPlan, compile_plan
from hnbf.core.systems import DoubleIntegrator, SingleIntegrator


def pair_leaf(i: int, j: int, columns: np.ndarray, d: float, n: int) -> SmoothBarrier:
    """h_ij = ‖p_i − p_j‖² − d² as a user callable, summed coordinate by coordinate."""

    def value(x: np.ndarray) -> float:
        total = 0.0
        for a, b in zip(columns[i], columns[j], strict=True):
            total += (x[a] - x[b]) * (x[a] - x[b])
        return total - d * d

    def gradient(x: np.ndarray) -> np.ndarray:
        result = np.zeros(n)
        result[columns[i]] = 2.0 * (x[columns[i]] - x[columns[j]])
        result[columns[j]] = -2.0 * (x[columns[i]] - x[columns[j]])
        return result

    return SmoothBarrier(value, gradient, dim=n, name=f"pair {i}-{j}", time_varying=False)


def callables(barrier: PairwiseSeparationBarrier) -> AllOf:
    """The same barrier as ``AllOf(SmoothBarrier per pair)``, in the same component order."""
    return AllOf(
        pair_leaf(int(i), int(j), barrier.columns, float(d), barrier.dim)
        for (i, j), d in zip(barrier.pairs, barrier.distances, strict=True)
    )


@st.composite
def problems(draw: Any) -> tuple[PairwiseSeparationBarrier, np.ndarray]:
    """A pairwise leaf (default or explicit pairs, one or per-pair distances, stacked or
    permuted columns, p = 1, 2, 3) and a state."""
    count = draw(st.integers(2, 6))
    width = draw(st.sampled_from([1, 2, 3]))
    if draw(st.booleans()):
        pairs = None
        size = count * (count - 1) // 2
    else:
        pairs = draw(
            st.lists(
                st.tuples(st.integers(0, count - 1), st.integers(0, count - 1)).filter(
                    lambda pair: pair[0] != pair[1]
                ),
                min_size=1,
                max_size=8,
            )
        )
        size = len(pairs)
    distance: Any = draw(st.floats(0.0, 1.0))
    if draw(st.booleans()):
        distance = draw(st.lists(st.floats(0.0, 1.0), min_size=size, max_size=size))
    extra = draw(st.integers(0, 2))
    n = count * width + extra
    if draw(st.booleans()):
        order = draw(st.permutations(range(n)))
        points: Any = np.array(order[: count * width]).reshape(count, width)
        barrier = PairwiseSeparationBarrier(points, distance, pairs=pairs, dim=n)
    else:
        barrier = PairwiseSeparationBarrier(count, distance, point_dim=width, pairs=pairs, dim=n)
    x = np.array(draw(st.lists(st.floats(-2.0, 2.0), min_size=n, max_size=n)))
    return barrier, x


margins = st.one_of(st.just(0.0), st.floats(0.0, 2.0), st.just(1e6))


def rows(barrier: Barrier, x: np.ndarray, eps: float) -> tuple[Any, ...]:
    walk = barrier.almost_active(x, 0.0, eps)
    return walk.value, walk.values, walk.gradients, walk.time_derivatives, walk.leaves


def plan_rows(plan: RowPlan, x: np.ndarray, eps: float) -> tuple[Any, ...]:
    h, values, gradients, time_derivatives, kept = plan.evaluate(x, 0.0, eps)
    return h, values, gradients, time_derivatives, plan.leaves(kept)


def assert_equal_rows(mine: tuple[Any, ...], theirs: tuple[Any, ...]) -> None:
    """Same h, same leaves in the same order, and bit-equal values and gradients."""
    assert mine[0] == theirs[0]
    assert mine[4] == theirs[4]
    for got, expected in zip(mine[1:4], theirs[1:4], strict=True):
        np.testing.assert_array_equal(got, expected)


@settings(max_examples=200, deadline=None)
@given(problems(), margins, st.booleans())
def test_rows_are_those_of_the_callables_walked_and_compiled(
    problem: tuple[PairwiseSeparationBarrier, np.ndarray], eps: float, negated: bool
) -> None:
    """Walk ≡ plan ≡ ``AllOf(SmoothBarrier per pair)`` on random states: h, rows, leaf order."""
    barrier, x = problem
    leaf: Barrier = ~barrier if negated else barrier
    reference: Barrier = ~callables(barrier) if negated else callables(barrier)
    walked = rows(leaf, x, eps)
    assert_equal_rows(walked, rows(reference, x, eps))
    for small in (0, 48):
        plan = compile_plan(leaf, small=small)
        assert plan is not None
        assert plan.stacked == plan.components == len(barrier)
        assert_equal_rows(plan_rows(plan, x, eps), walked)
    assert leaf.value(x) == reference.value(x)


@settings(max_examples=150, deadline=None)
@given(problems(), margins, st.integers(0, 3), st.sampled_from([0, 48]))
def test_pairs_inside_larger_trees_follow_the_walk(
    problem: tuple[PairwiseSeparationBarrier, np.ndarray], eps: float, shape: int, small: int
) -> None:
    """Pairs beside disks, half-spaces, user callables and a second pairwise leaf, under ∨, ¬
    and a linear map: plan ≡ walk (the disks' rounding to 1e-12)."""
    barrier, x = problem
    n = barrier.dim
    center = np.linspace(-1.0, 1.0, n)
    disk, plane = DiskBarrier(center, 0.5), HalfSpaceBarrier(np.ones(n), -1.0)
    other = PairwiseSeparationBarrier(np.arange(n).reshape(n, 1), 0.25)
    trees: list[Barrier] = [
        barrier & disk,
        ~(barrier | plane) & other,
        (barrier & callables(other)) | ~disk,
        MappedBarrier(barrier & other, _Linear(n)) & plane,
    ]
    tree = trees[shape]
    plan = compile_plan(tree, small=small)
    assert plan is not None
    assert_close_rows(plan, tree, x, 0.0, eps)


class _Linear:
    """p = A x with A = I + a shift of 1/2 (a test map with a constant Jacobian)."""

    def __init__(self, n: int) -> None:
        self.state_dim = self.output_dim = n
        self._matrix = np.eye(n) + 0.5 * np.eye(n, k=1)

    def position(self, x: np.ndarray) -> np.ndarray:
        result: np.ndarray = self._matrix @ x
        return result

    def jacobian(self, x: np.ndarray) -> np.ndarray:
        return self._matrix


def test_flat_kernels_are_used_for_pairs_only() -> None:
    """One pairwise leaf, negated or mapped, is the flat pair kernel; beside a disk it is not."""
    barrier = PairwiseSeparationBarrier(4, 0.3)
    for tree in (barrier, ~barrier, MappedBarrier(barrier, _Linear(8))):
        plan = compile_plan(tree)
        assert plan is not None
        assert plan._kernel is not None
        assert plan._kernel.pairs is not None
    mixed = compile_plan(barrier & DiskBarrier(np.zeros(8), 0.1))
    assert mixed is not None
    assert mixed._kernel is None


@settings(max_examples=40, deadline=None)
@given(problems())
def test_gradients_agree_with_finite_differences(
    problem: tuple[PairwiseSeparationBarrier, np.ndarray],
) -> None:
    barrier, x = problem
    states = np.vstack([x, x[::-1], 0.5 * x + 0.1])
    for tree in (barrier, ~barrier):
        found = check_barrier(tree, states)
        assert found.ok, str(found)
        assert found.checked == 2 * 3 * len(barrier)  # gradient and ∂h/∂t, every pair


def test_component_hessians_are_the_differences_of_the_gradients() -> None:
    barrier = PairwiseSeparationBarrier([[4, 0], [1, 5], [2, 3]], [0.1, 0.2, 0.3], dim=7)
    x = np.random.default_rng(3).normal(size=7)
    hessians = barrier.component_hessians()
    assert hessians.shape == (3, 7, 7)
    for q, leaf in enumerate(callables(barrier).children):
        assert isinstance(leaf, SmoothBarrier)
        np.testing.assert_allclose(hessians[q], difference_hessian(leaf._gradient, x, 0.0),
                                   atol=1e-8)  # fmt: skip


def test_higher_order_barrier_on_pairs_of_double_integrators() -> None:
    """Three double integrators in the plane kept apart by ψ_ij = ḣ_ij + γ₁ h_ij with
    h_ij = ‖p_i − p_j‖² − d², so ψ_ij = 2 (p_i − p_j)ᵀ(v_i − v_j) + γ₁ h_ij: the value is the
    min of the closed form, the rows pass the finite-difference check, and a filter on it
    keeps ψ̇ ≥ −α₂(ψ) for the robots driven at each other."""
    d, gamma = 0.3, 2.0
    barrier = PairwiseSeparationBarrier(3, d)
    psi = HigherOrderBarrier(barrier, DoubleIntegrator(6), alphas=(class_k.linear(gamma), 1.0))
    rng = np.random.default_rng(3)
    states = rng.uniform(-1.0, 1.0, (20, 12))
    for x in states:
        p, v = x[:6].reshape(3, 2), x[6:].reshape(3, 2)
        closed = [2.0 * (p[i] - p[j]) @ (v[i] - v[j]) + gamma * (np.sum((p[i] - p[j]) ** 2) - d * d)
                  for i, j in ((0, 1), (0, 2), (1, 2))]  # fmt: skip
        assert psi.value(x) == pytest.approx(min(closed), rel=1e-12, abs=1e-12)
    assert check_barrier(psi, states).ok
    safety = psi.safety_filter(eps=0.5)
    x = np.array([-0.4, 0.0, 0.4, 0.0, 0.0, 0.5, 0.5, 0.0, -0.5, 0.0, 0.0, -0.5])
    result = safety.filter(x, np.zeros(6))
    # Robots 0 and 1 close at 1 m/s from 0.8 m apart: ψ_01 = −1.6 + 1.1 < 0, outside the
    # safe set of ψ, so the status says "recovering"; the QP itself is feasible (no slack).
    assert result.h == pytest.approx(-0.5, abs=1e-12)
    assert result.status == "recovering"
    assert not result.relaxed
    A = result.active.gradients @ safety.system.g(x)
    b = -np.array([1.0 * value for value in result.active.values])
    b -= result.active.gradients @ safety.system.f(x)
    assert np.all(A @ result.u >= b - 1e-9)  # every almost-active row holds


def test_higher_order_barrier_refuses_a_hybrid_barrier_with_a_typed_error() -> None:
    """HigherOrderBarrier takes smooth leaves, point sets and pairwise separations only."""
    from hnbf import HybridBarrier

    hybrid = HybridBarrier(dim=4)
    with pytest.raises(InvalidParameterError, match="expected"):
        HigherOrderBarrier(hybrid, DoubleIntegrator(2), alphas=(1, 1))


@pytest.mark.parametrize("eps", [0.0, 0.3, 1e6])
@pytest.mark.parametrize("negated", [False, True])
def test_filter_gives_the_callables_command(eps: float, negated: bool) -> None:
    """SafetyFilter on the leaf and on ``AllOf(SmoothBarrier per pair)``: the same u."""
    barrier = PairwiseSeparationBarrier(6, 0.3)
    reference: Barrier = callables(barrier)
    leaf: Barrier = barrier
    if negated:  # ¬¬: the same set, written through De Morgan
        leaf, reference = ~~barrier, ~(~reference)
    options: dict[str, Any] = {"alpha": class_k.linear(1.0), "eps": eps,
                               "alpha_argument": "component"}  # fmt: skip
    fast = SafetyFilter(SingleIntegrator(12), leaf, **options)
    slow = SafetyFilter(SingleIntegrator(12), reference, **options)
    assert fast.plan is not None
    assert fast.plan._kernel is not None
    assert fast.plan._kernel.pairs is not None
    rng = np.random.default_rng(7)
    modified = 0
    for _ in range(30):
        positions = rng.uniform(-1.0, 1.0, (6, 2))
        distances = np.linalg.norm(positions[:, None] - positions[None], axis=2)
        if np.min(distances[np.triu_indices(6, 1)]) <= 0.3:
            continue
        x = positions.ravel()
        u_nom = (-positions / np.linalg.norm(positions, axis=1, keepdims=True)).ravel()
        mine, theirs = fast.filter(x, u_nom), slow.filter(x, u_nom)
        assert mine.status == theirs.status
        np.testing.assert_allclose(mine.u, theirs.u, rtol=0.0, atol=1e-12)
        modified += bool(mine.modified)
    assert modified > 0


def test_defaults_and_properties() -> None:
    barrier = PairwiseSeparationBarrier(4, 0.5, point_dim=3)
    assert barrier.dim == 12
    assert len(barrier) == 6
    np.testing.assert_array_equal(barrier.pairs, np.column_stack(np.triu_indices(4, 1)))
    np.testing.assert_array_equal(barrier.columns, np.arange(12).reshape(4, 3))
    np.testing.assert_array_equal(barrier.distances, np.full(6, 0.5))
    assert barrier.point_dim == 3
    for array in (barrier.pairs, barrier.columns, barrier.distances, barrier.squared_distances):
        assert not array.flags.writeable
    assert "4 points in R^3, 6 pairs, distance=0.5" in repr(barrier)
    x = np.arange(12.0)
    expected = [
        float(np.sum((x[3 * i : 3 * i + 3] - x[3 * j : 3 * j + 3]) ** 2)) - 0.25
        for i, j in itertools.combinations(range(4), 2)
    ]
    np.testing.assert_allclose(barrier.component_values(x), expected)
    spread = PairwiseSeparationBarrier(3, [0.1, 0.2, 0.3])
    assert "distances=0.1…0.3" in repr(spread)


def test_no_pairs_is_no_constraint() -> None:
    """N = 1 or ``pairs=[]``: h = +∞, no rows, walked and compiled."""
    for barrier in (PairwiseSeparationBarrier(1, 0.3), PairwiseSeparationBarrier(3, 0.3, pairs=[])):
        x = np.zeros(barrier.dim)
        assert barrier.value(x) == np.inf
        assert len(barrier.almost_active(x, eps=1.0)) == 0
        for tree in (barrier, barrier & DiskBarrier(np.ones(barrier.dim), 0.1)):
            plan = compile_plan(tree)
            assert plan is not None
            assert_equal_rows(plan_rows(plan, x, 1.0), rows(tree, x, 1.0))


@pytest.mark.parametrize(
    ("arguments", "error", "message"),
    [
        ({"points": 0, "distance": 0.3}, InvalidParameterError, "positive integer"),
        ({"points": True, "distance": 0.3}, InvalidParameterError, "count N"),
        ({"points": 3, "distance": 0.3, "point_dim": 0}, InvalidParameterError, "point_dim"),
        ({"points": [[0.0, 1.0]], "distance": 0.3}, InvalidParameterError, "integer indices"),
        ({"points": [[0, 1], [1, 2]], "distance": 0.3}, InvalidParameterError, "repeat"),
        ({"points": [[0, -1], [2, 3]], "distance": 0.3}, InvalidParameterError, "negative"),
        ({"points": [0, 1, 2], "distance": 0.3}, DimensionError, r"\(N, p\)"),
        ({"points": [[0, 1], [2, 3]], "distance": 0.3, "point_dim": 3}, InvalidParameterError,
         "omitted or equal"),
        ({"points": 3, "distance": 0.3, "dim": 5}, DimensionError, "at least 6"),
        ({"points": 3, "distance": -0.3}, InvalidParameterError, "non-negative"),
        ({"points": 3, "distance": np.inf}, InvalidParameterError, "finite"),
        ({"points": 3, "distance": "far"}, InvalidParameterError, "real number"),
        ({"points": 3, "distance": [0.1, 0.2]}, DimensionError, "2 distances for 3 pairs"),
        ({"points": 3, "distance": [0.1, -0.2, 0.3]}, InvalidParameterError, "d_ij ≥ 0"),
        ({"points": 3, "distance": 0.3, "pairs": [[0, 0]]}, InvalidParameterError, "i ≠ j"),
        ({"points": 3, "distance": 0.3, "pairs": [[0, 3]]}, InvalidParameterError, "N = 3"),
        ({"points": 3, "distance": 0.3, "pairs": [[0, 1, 2]]}, DimensionError, r"\(P, 2\)"),
        ({"points": 3, "distance": 0.3, "pairs": [[0.0, 1.0]]}, InvalidParameterError,
         "integer"),
    ],
)  # fmt: skip
def test_bad_arguments_raise_typed_errors(
    arguments: dict[str, Any], error: type[Exception], message: str
) -> None:
    with pytest.raises(error, match=message):
        PairwiseSeparationBarrier(**arguments)


def test_states_are_checked() -> None:
    barrier = PairwiseSeparationBarrier(3, 0.3)
    with pytest.raises(DimensionError):
        barrier.value(np.zeros(5))
    with pytest.raises(InvalidParameterError):
        barrier.component_values([0.0, np.nan, 0.0, 0.0, 0.0, 0.0])


@pytest.mark.parametrize("eps", [0.0, 0.05, 1e6])
def test_many_robots_scatter_only_the_kept_rows(eps: float) -> None:
    """40 robots (780 pairs, n = 80: above DENSE_PAIR_ENTRIES): plan ≡ walk, bit for bit."""
    barrier = PairwiseSeparationBarrier(40, 0.2)
    for leaf in (barrier, ~barrier):
        with pytest.MonkeyPatch.context() as numpy_plan:  # the NumPy scatter, not plan_jit
            numpy_plan.setenv("HNBF_JIT", "0")
            plan = compile_plan(leaf)
        assert plan is not None
        assert plan._kernel is not None
        assert plan._kernel.compiled is None
        assert plan._kernel.pairs is not None
        assert not plan._kernel.pairs.dense
        rng = np.random.default_rng(11)
        for _ in range(5):
            x = rng.uniform(-3.0, 3.0, 80)
            assert_equal_rows(plan_rows(plan, x, eps), rows(leaf, x, eps))
