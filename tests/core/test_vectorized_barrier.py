"""VectorizedBarrier: K user components from one values and one gradients callable (issue 23)."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import hnbf
from hnbf import (
    DimensionError,
    DiskBarrier,
    InvalidParameterError,
    SafetyFilter,
    SmoothBarrier,
    VectorizedBarrier,
    check_barrier,
)
from hnbf.core import class_k
from hnbf.core.barriers import Barrier
from hnbf.core.barriers.plan import compile_plan
from hnbf.core.systems import SingleIntegrator

ROBOTS = 6
N = 2 * ROBOTS
DISTANCE = 0.3
FIRST, SECOND = np.triu_indices(ROBOTS, 1)
K = FIRST.shape[0]  # 15 pairs


def pair_values(x: np.ndarray) -> np.ndarray:
    """h_q = ‖p_i − p_j‖² − d² of every pair q = (i, j), i < j [m²]."""
    positions = x.reshape(ROBOTS, 2)
    delta = positions[FIRST] - positions[SECOND]
    values: np.ndarray = (delta * delta).sum(axis=1) - DISTANCE * DISTANCE
    return values


def pair_gradients(x: np.ndarray) -> np.ndarray:
    """∇h_q as rows (K, n): 2(p_i − p_j) in p_i's columns, its negative in p_j's."""
    positions = x.reshape(ROBOTS, 2)
    delta = 2.0 * (positions[FIRST] - positions[SECOND])
    rows = np.zeros((K, N))
    for q, (i, j) in enumerate(zip(FIRST, SECOND, strict=True)):
        rows[q, 2 * i : 2 * i + 2] = delta[q]
        rows[q, 2 * j : 2 * j + 2] = -delta[q]
    return rows


def family() -> VectorizedBarrier:
    return VectorizedBarrier(pair_values, pair_gradients, dim=N, size=K, name="pairs")


def components(barrier: VectorizedBarrier) -> Barrier:
    """The same K components as K SmoothBarriers (component k of the same callables)."""

    def leaf(k: int) -> SmoothBarrier:
        return SmoothBarrier(
            lambda x: float(pair_values(x)[k]), lambda x: pair_gradients(x)[k], dim=N
        )

    return hnbf.all_of(leaf(k) for k in range(len(barrier)))


def by_hand() -> Barrier:
    """The pairs written one by one as a user writes 15 SmoothBarriers (own arithmetic)."""

    def leaf(i: int, j: int) -> SmoothBarrier:
        def value(x: np.ndarray) -> float:
            dx, dy = x[2 * i] - x[2 * j], x[2 * i + 1] - x[2 * j + 1]
            return float(dx * dx + dy * dy) - DISTANCE**2

        def gradient(x: np.ndarray) -> np.ndarray:
            row = np.zeros(N)
            row[2 * i : 2 * i + 2] = 2.0 * (x[2 * i : 2 * i + 2] - x[2 * j : 2 * j + 2])
            row[2 * j : 2 * j + 2] = -row[2 * i : 2 * i + 2]
            return row

        return SmoothBarrier(value, gradient, dim=N)

    return hnbf.all_of(leaf(int(i), int(j)) for i, j in zip(FIRST, SECOND, strict=True))


def assert_same_rows(a: Any, b: Any) -> None:
    assert a.value == b.value
    assert a.leaves == b.leaves
    np.testing.assert_array_equal(a.values, b.values)
    np.testing.assert_array_equal(a.gradients, b.gradients)
    np.testing.assert_array_equal(a.time_derivatives, b.time_derivatives)


def filter_of(barrier: Barrier, eps: float) -> SafetyFilter:
    return SafetyFilter(
        SingleIntegrator(N),
        barrier,
        alpha=class_k.linear(1.0),
        eps=eps,
        alpha_argument="component",
    )


GRID = np.array([[c, r] for r in (-0.45, 0.45) for c in (-0.9, 0.0, 0.9)]).ravel()
# Safe states: robot r within ±0.25 m of its cell of a 3 × 2 grid of 0.9 m (pairs ≥ 0.4 m
# apart), so every QP is feasible and h ≥ 0.
states = st.lists(
    st.floats(-0.25, 0.25, allow_nan=False, allow_infinity=False), min_size=N, max_size=N
).map(lambda jitter: GRID + np.array(jitter))
margins = st.sampled_from([0.0, 0.01, 0.3, 1e6])


@given(states, margins)
def test_the_rows_are_those_of_the_15_smooth_barriers_bit_for_bit(
    x: np.ndarray, eps: float
) -> None:
    vectorized, smooth = family(), components(family())
    walked = vectorized.almost_active(x, 0.0, eps)
    assert_same_rows(walked, smooth.almost_active(x, 0.0, eps))
    plan = compile_plan(vectorized)
    assert plan is not None
    h, values, gradients, rates, kept = plan.evaluate(x, 0.0, eps)
    assert h == walked.value
    assert plan.leaves(kept) == walked.leaves
    np.testing.assert_array_equal(values, walked.values)
    np.testing.assert_array_equal(gradients, walked.gradients)
    np.testing.assert_array_equal(rates, walked.time_derivatives)


@given(states, st.lists(st.floats(-1.0, 1.0), min_size=N, max_size=N).map(np.array), margins)
def test_the_command_is_that_of_the_15_smooth_barriers(
    x: np.ndarray, u_nom: np.ndarray, eps: float
) -> None:
    # Bit for bit against SmoothBarriers of the same callables (the same floats reach the QP);
    # to 1e-12 against pairs written by hand (dx·dx + dy·dy and d**2: other roundings).
    vectorized = filter_of(family(), eps).filter(x, u_nom)
    same = filter_of(components(family()), eps).filter(x, u_nom)
    hand = filter_of(by_hand(), eps).filter(x, u_nom)
    assert vectorized.status == same.status
    np.testing.assert_array_equal(vectorized.u, same.u)
    np.testing.assert_allclose(vectorized.u, hand.u, rtol=0.0, atol=1e-12 * (1 + abs(hand.u).max()))


@given(states, st.lists(st.floats(-1.0, 1.0), min_size=N, max_size=N).map(np.array))
def test_the_command_solves_the_qp_as_quadprog_does(x: np.ndarray, u_nom: np.ndarray) -> None:
    quadprog = pytest.importorskip("quadprog")
    result = filter_of(family(), 1e6).filter(x, u_nom)
    if result.status != "optimal":  # an infeasible or recovering state: nothing to compare
        return
    # min ‖u − u_nom‖² s.t. ∇h_qᵀu ≥ −h_q for every pair (α(h) = h, every pair a row).
    A, b = pair_gradients(x), -pair_values(x)
    reference = quadprog.solve_qp(2.0 * np.eye(N), 2.0 * u_nom, A.T.copy(), b, 0)[0]
    scale = 1.0 + float(np.abs(reference).max())
    np.testing.assert_allclose(result.u, reference, rtol=0.0, atol=1e-9 * scale)


@given(states, margins)
def test_composed_with_a_disk_the_plan_is_the_walk_and_the_smooth_tree(
    x: np.ndarray, eps: float
) -> None:
    disk = DiskBarrier(np.full(N, 0.2), 0.5)
    for tree, smooth in (
        (family() & disk, components(family()) & disk),
        (family() | disk, components(family()) | disk),
        (~(family() & ~disk), ~(components(family()) & ~disk)),
    ):
        walked = tree.almost_active(x, 0.0, eps)
        # all_of flattens the 15 smooth leaves into the root: its paths are one shorter.
        other = smooth.almost_active(x, 0.0, eps)
        assert walked.value == other.value
        np.testing.assert_array_equal(walked.values, other.values)
        np.testing.assert_array_equal(walked.gradients, other.gradients)
        # The plan's disk in R¹² sums δ∘δ where the walk's takes δ·δ (other roundings): the
        # family's rows are the walk's bit for bit, the disk's to 1e-12.
        for small in (48, 0):  # Python floats and numpy index tables
            plan = compile_plan(tree, small=small)
            assert plan is not None
            h, values, gradients, rates, kept = plan.evaluate(x, 0.0, eps)
            assert h == pytest.approx(walked.value, rel=1e-12)
            assert plan.leaves(kept) == walked.leaves
            np.testing.assert_allclose(values, walked.values, rtol=1e-12)
            family_rows = [i for i, path in enumerate(walked.leaves) if len(path) == 2]
            np.testing.assert_array_equal(values[family_rows], walked.values[family_rows])
            np.testing.assert_array_equal(gradients, walked.gradients)
            np.testing.assert_array_equal(rates, walked.time_derivatives)


def test_each_component_is_a_row_with_its_index_in_the_path() -> None:
    x = np.arange(N, dtype=np.float64) * 0.1
    active = (DiskBarrier(np.zeros(N), 0.1) & family()).almost_active(x, 0.0, 1e6)
    assert active.leaves == ((0,), *((1, k) for k in range(K)))
    assert len(family()) == K
    assert "15 components" in repr(family())


def test_check_barrier_passes_a_correct_family_and_catches_a_wrong_gradient() -> None:
    rng = np.random.default_rng(1)
    samples = rng.uniform(-1.0, 1.0, (5, N))
    assert check_barrier(family() & DiskBarrier(np.zeros(N), 0.1), samples).ok

    def wrong(x: np.ndarray) -> np.ndarray:
        rows = pair_gradients(x)
        rows[7] *= -1.0  # one component's gradient with the wrong sign
        return rows

    report = check_barrier(VectorizedBarrier(pair_values, wrong, dim=N, size=K), samples)
    assert not report.ok
    assert report.worst is not None
    assert report.worst.path == (7,)
    assert "wrong sign" in report.worst.hint


def test_a_time_varying_family_with_and_without_time_derivatives() -> None:
    centres = np.array([[1.0, 0.0], [-1.0, 0.5], [0.0, -1.0]])
    speed = np.array([0.3, -0.2])

    def values(x: np.ndarray, t: float) -> np.ndarray:
        delta = x - centres - t * speed
        result: np.ndarray = (delta * delta).sum(axis=1) - 0.04
        return result

    def gradients(x: np.ndarray, t: float) -> np.ndarray:
        return 2.0 * (x - centres - t * speed)

    def rates(x: np.ndarray, t: float) -> np.ndarray:
        result: np.ndarray = -2.0 * (x - centres - t * speed) @ speed
        return result

    moving = VectorizedBarrier(values, gradients, dim=2, size=3, time_derivatives=rates)
    samples, times = np.array([[0.2, 0.1], [0.5, -0.4]]), np.array([0.0, 1.5])
    assert moving.time_varying
    assert check_barrier(moving, samples, times).ok
    assert not check_barrier(VectorizedBarrier(values, gradients, dim=2, size=3), samples, times).ok
    plan = compile_plan(~moving & DiskBarrier([3.0, 3.0], 0.5))
    assert plan is not None
    assert not plan.time_invariant
    walked = (~moving & DiskBarrier([3.0, 3.0], 0.5)).almost_active(samples[0], 1.5, 10.0)
    np.testing.assert_array_equal(plan.evaluate(samples[0], 1.5, 10.0)[3], walked.time_derivatives)
    # ∂h_k/∂t of the family itself, checked against its own formula.
    np.testing.assert_array_equal(
        moving.component_time_derivatives(samples[1], 1.5), rates(samples[1], 1.5)
    )


@pytest.mark.parametrize(
    ("values", "gradients", "error", "words"),
    [
        (lambda x: np.zeros(K - 1), pair_gradients, DimensionError, "values returned shape"),
        (lambda x: np.zeros((K, 1)), pair_gradients, DimensionError, "(K,)"),
        (pair_values, lambda x: np.zeros((K, N - 1)), DimensionError, "(K, n)"),
        (pair_values, lambda x: np.zeros(K * N), DimensionError, "gradients returned shape"),
        (
            lambda x: np.where(np.arange(K) == 4, np.nan, 1.0),
            pair_gradients,
            InvalidParameterError,
            "component 4",
        ),
        (pair_values, lambda x: np.full((K, N), np.inf), InvalidParameterError, "component 0"),
        (lambda x: ["a"] * K, pair_gradients, InvalidParameterError, "real numbers"),
    ],
)
def test_wrong_outputs_raise_typed_errors_naming_the_fix(
    values: Any, gradients: Any, error: type[Exception], words: str
) -> None:
    barrier = VectorizedBarrier(values, gradients, dim=N, size=K, name="bad")
    x = np.linspace(-1.0, 1.0, N)
    safety = filter_of(barrier, 1e6)
    with pytest.raises(error, match="bad") as raised:
        barrier.almost_active(x, 0.0, 1e6)
    assert words in str(raised.value)
    with pytest.raises(error, match="bad"):
        safety.filter(x, np.zeros(N))


def test_wrong_time_derivatives_raise() -> None:
    barrier = VectorizedBarrier(
        lambda x, t: np.ones(2), lambda x, t: np.ones((2, 2)), 2, 2,
        time_derivatives=lambda x, t: np.ones(3),
    )  # fmt: skip
    with pytest.raises(DimensionError, match="time_derivatives"):
        barrier.almost_active([0.0, 0.0], 0.0, 1.0)


@pytest.mark.parametrize(
    ("arguments", "words"),
    [
        ({"values": 1.0}, "values: got"),
        ({"gradients": None}, "gradients: got"),
        ({"size": 0}, "size"),
        ({"dim": 0}, "dim"),
        ({"time_derivatives": 3}, "time_derivatives: got"),
        ({"time_varying": "yes"}, "time_varying"),
        ({"time_varying": True}, "take x only"),
        ({"values": lambda x, t: x, "time_varying": False}, "need a second argument"),
    ],
)
def test_bad_construction_raises(arguments: dict[str, Any], words: str) -> None:
    given_arguments: dict[str, Any] = {
        "values": pair_values, "gradients": pair_gradients, "dim": N, "size": K, **arguments,
    }  # fmt: skip
    with pytest.raises(InvalidParameterError, match=words):
        VectorizedBarrier(**given_arguments)


def test_a_sampled_data_filter_refuses_it_clearly() -> None:
    with pytest.raises(InvalidParameterError, match="control_period: no curvature bound"):
        SafetyFilter(SingleIntegrator(N), family(), alpha=1.0, control_period=0.1)


def test_the_users_arrays_are_not_frozen_or_kept() -> None:
    buffer = np.zeros((K, N))

    def gradients(x: np.ndarray) -> np.ndarray:
        buffer[:] = pair_gradients(x)
        return buffer

    safety = filter_of(VectorizedBarrier(pair_values, gradients, dim=N, size=K), 1e6)
    result = safety.filter(GRID, np.zeros(N))
    assert buffer.flags.writeable
    rows = result.active.gradients.copy()
    buffer[:] = 7.0
    np.testing.assert_array_equal(result.active.gradients, rows)
