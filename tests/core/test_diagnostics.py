"""hnbf.check_barrier and validate_rows: derivatives of user barriers against finite differences."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import hnbf
from hnbf import (
    BarrierDerivativeError,
    DimensionError,
    DiskBarrier,
    HalfSpaceBarrier,
    HybridBarrier,
    InvalidParameterError,
    PointSetBarrier,
    SmoothBarrier,
    SwitchingError,
    check_barrier,
)
from hnbf.core.barriers import MappedBarrier, OffsetPointMap
from hnbf.core.diagnostics import BarrierCheck, validate_rows
from hnbf.core.systems import SingleIntegrator

OBSTACLE = np.array([2.0, 0.0])
RADIUS = 0.5
SPEED = np.array([-0.5, 0.0])  # the moving obstacle's velocity [m/s]


def keep_out(x: np.ndarray) -> float:
    """h = ‖x − c‖² − r²: outside the obstacle."""
    return float((x - OBSTACLE) @ (x - OBSTACLE)) - RADIUS**2


def wrong_sign_gradient(x: np.ndarray) -> np.ndarray:
    return -2.0 * (x - OBSTACLE)  # the mistake: −∇h


WRONG_SIGN = SmoothBarrier(keep_out, wrong_sign_gradient, dim=2, name="wrong_sign")
RIGHT_SIGN = SmoothBarrier(keep_out, lambda x: 2.0 * (x - OBSTACLE), dim=2, name="right_sign")


def moving_value(x: np.ndarray, t: float) -> float:
    delta = x - (OBSTACLE + SPEED * t)
    return float(delta @ delta) - RADIUS**2


def moving_gradient(x: np.ndarray, t: float) -> np.ndarray:
    return 2.0 * (x - (OBSTACLE + SPEED * t))


def moving_rate(x: np.ndarray, t: float) -> float:
    return float(-2.0 * (x - (OBSTACLE + SPEED * t)) @ SPEED)


def test_wrong_sign_gradient_is_caught() -> None:
    states = np.array([[0.0, 0.0], [1.0, 1.0], [3.0, -1.0]])
    check = check_barrier(WRONG_SIGN, states)
    assert isinstance(check, BarrierCheck)
    assert check.ok is False
    assert check.failed == 3  # every sample's gradient; the ∂h/∂t = 0 checks pass
    assert check.checked == 6
    assert check.skipped == 0
    worst = check.worst
    assert worst is not None
    assert worst.quantity == "gradient"
    assert "wrong_sign" in worst.leaf
    np.testing.assert_allclose(worst.numerical, -np.asarray(worst.analytic), rtol=1e-6)
    with pytest.raises(BarrierDerivativeError) as raised:
        check.raise_if_failed()
    message = str(raised.value)
    for part in ("wrong_sign", "sample", "x = [", "analytic ∇h", "numerical", "wrong sign?"):
        assert part in message, part
    assert "failed" in str(check)
    assert check_barrier(RIGHT_SIGN, states).ok


def test_missing_time_derivative_is_caught() -> None:
    forgot = SmoothBarrier(moving_value, moving_gradient, dim=2, name="moving")
    assert forgot.time_varying
    states = np.array([[0.0, 0.0], [1.0, 0.5]])
    check = check_barrier(forgot, states, times=[0.0, 1.0])
    assert not check.ok
    assert check.worst is not None
    assert check.worst.quantity == "time_derivative"
    assert check.worst.analytic == 0.0
    assert check.worst.numerical == pytest.approx(moving_rate(states[0], 0.0), rel=1e-6)
    with pytest.raises(BarrierDerivativeError, match=r"missing ∂h/∂t\?"):
        check.raise_if_failed()
    fixed = SmoothBarrier(
        moving_value, moving_gradient, dim=2, time_derivative=moving_rate, name="moving"
    )
    assert check_barrier(fixed, states, times=[0.0, 1.0]).ok


def test_other_mistakes_get_their_own_hint() -> None:
    half = SmoothBarrier(lambda x: float(x @ x), lambda x: x, dim=2, name="half")
    with pytest.raises(BarrierDerivativeError, match=r"off by a factor 0\.5"):
        check_barrier(half, [[1.0, 2.0]]).raise_if_failed()
    backwards = SmoothBarrier(
        moving_value, moving_gradient, dim=2, time_derivative=lambda x, t: -moving_rate(x, t)
    )
    with pytest.raises(BarrierDerivativeError, match="wrong sign"):
        check_barrier(backwards, [[0.0, 0.0]]).raise_if_failed()
    constant = SmoothBarrier(
        keep_out, lambda x: 2.0 * (x - OBSTACLE), dim=2, time_derivative=lambda x: 0.7
    )
    with pytest.raises(BarrierDerivativeError, match="does not change with t"):
        check_barrier(constant, [[0.0, 0.0]]).raise_if_failed()


def test_a_wrong_map_jacobian_is_caught_in_the_composed_row() -> None:
    class BadJacobian(OffsetPointMap):
        def jacobian(self, x: np.ndarray) -> np.ndarray:
            return np.asarray(-super().jacobian(x))

    inner = PointSetBarrier([[2.0, 0.0], [0.0, 2.0]], 0.3)
    states = [[0.0, 0.0, 0.3], [1.0, -1.0, 2.0]]
    assert check_barrier(MappedBarrier(inner, OffsetPointMap(0.2)), states).ok
    check = check_barrier(MappedBarrier(inner, BadJacobian(0.2)), states)
    assert not check.ok
    assert check.worst is not None
    assert "point" in check.worst.leaf
    assert "mapped by" in check.worst.leaf


coordinate = st.floats(-10.0, 10.0, allow_nan=False, allow_infinity=False)
point2 = st.tuples(coordinate, coordinate)
radius = st.floats(0.0, 3.0)


@st.composite
def correct_barriers(draw: st.DrawFn) -> hnbf.Barrier:
    disk = DiskBarrier(draw(point2), draw(radius))
    normal = draw(point2.filter(lambda n: abs(n[0]) + abs(n[1]) > 1e-3))
    half = HalfSpaceBarrier(normal, draw(coordinate))
    points = PointSetBarrier(draw(st.lists(point2, min_size=1, max_size=5)), draw(radius))
    moving = SmoothBarrier(moving_value, moving_gradient, dim=2, time_derivative=moving_rate)
    trees: list[hnbf.Barrier] = [
        disk,
        half,
        points,
        moving,
        disk & half,
        (disk | ~half) & points,
        ~(points | moving),
        MappedBarrier(disk & ~points, OffsetPointMap(draw(st.floats(-1.0, 1.0)))),
    ]
    return trees[draw(st.integers(0, len(trees) - 1))]


@settings(max_examples=60, deadline=None)
@given(correct_barriers(), st.data())
def test_correct_barriers_pass_on_random_samples(
    barrier: hnbf.Barrier, data: st.DataObject
) -> None:
    count = data.draw(st.integers(1, 6))
    values = st.lists(coordinate, min_size=barrier.dim, max_size=barrier.dim)
    states = np.array([data.draw(values) for _ in range(count)])
    times = np.array([data.draw(st.floats(0.0, 20.0)) for _ in range(count)])
    check = check_barrier(barrier, states, times)
    assert check.ok, str(check)
    assert check.worst is not None
    assert check.checked > 0


@settings(max_examples=30, deadline=None)
@given(st.floats(-1e-5, 1e-5), point2)
def test_hybrid_switches_are_not_straddled(offset: float, state: tuple[float, float]) -> None:
    # At and near τ = 1 s the central time stencil would mix two modes; a one-sided one is used.
    hybrid = HybridBarrier(0.0)
    hybrid.switch(0.0, DiskBarrier([0.0, 0.0], 1.0))
    hybrid.switch(1.0, SmoothBarrier(moving_value, moving_gradient, 2, moving_rate))
    tree = hybrid & HalfSpaceBarrier([1.0, 1.0], -50.0)
    check = check_barrier(tree, [state, state, state], [0.0, 1.0, 1.0 + offset])
    assert check.ok, str(check)
    assert check.skipped == 0
    # Two switches within the stencil leave no one-sided stencil: the time check is skipped.
    tight = HybridBarrier(0.0)
    tight.switch(0.0, DiskBarrier([0.0, 0.0], 1.0))
    tight.switch(1.0, DiskBarrier([1.0, 0.0], 1.0))
    tight.switch(1.0 + 1e-6, DiskBarrier([2.0, 0.0], 1.0))
    assert check_barrier(tight, [state], [1.0]).skipped == 1
    with pytest.raises(SwitchingError, match="t0"):
        check_barrier(tight, [state], [-1.0])


def test_ties_do_not_matter() -> None:
    # x is equidistant from both disks: the min has a kink there, each row is smooth.
    twins = DiskBarrier([1.0, 0.0], 0.5) & DiskBarrier([-1.0, 0.0], 0.5)
    assert check_barrier(twins, [[0.0, 0.0], [0.0, 3.0]]).ok


def test_large_states_use_scaled_steps() -> None:
    far = np.array([[1e6, -3e5], [1e-9, 1e8]])
    assert check_barrier(DiskBarrier([1.0, 2.0], 0.5), far).ok
    assert not check_barrier(WRONG_SIGN, far).ok


def test_closed_loop_wrong_sign_drives_through_the_obstacle_and_the_status_says_so() -> None:
    def run(barrier: hnbf.Barrier) -> tuple[np.ndarray, list[str]]:
        # Near the obstacle's centre the wrong row divides by a vanishing gradient, so where
        # the robot ends up depends on the last bits of each solve: the dense method pins them.
        safety = hnbf.SafetyFilter(SingleIntegrator(2), barrier, alpha=1.0, backend="dense")
        x, dt, trajectory, statuses = np.array([0.0, 0.0]), 0.01, [], []
        for _ in range(400):
            result = safety.filter(x, [1.0, 0.0])
            statuses.append(result.status)
            trajectory.append(x.copy())
            x = x + dt * result.u
        return np.array(trajectory), statuses

    wrong_path, wrong_statuses = run(WRONG_SIGN)
    h = np.array([keep_out(x) for x in wrong_path])
    assert h.min() < -0.2  # straight through the middle of the obstacle ...
    # ... which the wrong rows cannot see, but the status is
    # honest: "recovering" at exactly the steps inside the obstacle (h < 0), "optimal" elsewhere.
    assert set(wrong_statuses) == {"optimal", "recovering"}
    assert [s == "recovering" for s in wrong_statuses] == (h < 0.0).tolist()
    assert wrong_path[-1][0] > OBSTACLE[0] + RADIUS
    # The check, on the states the robot visited (or on any samples before running), says so.
    with pytest.raises(BarrierDerivativeError, match="wrong sign"):
        check_barrier(WRONG_SIGN, wrong_path[::40]).raise_if_failed()
    with pytest.raises(BarrierDerivativeError, match=r"validate=True.*wrong sign"):
        validate_rows(WRONG_SIGN, wrong_path[0])
    right_path, right_statuses = run(RIGHT_SIGN)
    right_h = np.array([keep_out(x) for x in right_path])
    assert right_h.min() >= -1e-3
    assert [s == "recovering" for s in right_statuses] == (right_h < 0.0).tolist()
    check_barrier(RIGHT_SIGN, right_path[::40]).raise_if_failed()


def test_validate_rows_checks_the_filters_rows() -> None:
    safety = hnbf.SafetyFilter(SingleIntegrator(2), WRONG_SIGN & RIGHT_SIGN, alpha=1.0, eps=0.0)
    active, _, _ = safety.rows([0.0, 0.0])
    with pytest.raises(BarrierDerivativeError, match="wrong_sign"):
        validate_rows(safety.barrier, [0.0, 0.0], active=active)
    # Only the rows passed in are checked: the correct one alone passes.
    good = RIGHT_SIGN.almost_active([0.0, 0.0])
    validate_rows(RIGHT_SIGN, [0.0, 0.0], 0.0, active=good)
    forgot = SmoothBarrier(moving_value, moving_gradient, dim=2)
    with pytest.raises(BarrierDerivativeError, match="missing"):
        validate_rows(forgot, [0.0, 0.0], 2.0, eps=0.1)
    with pytest.raises(InvalidParameterError, match="active"):
        validate_rows(RIGHT_SIGN, [0.0, 0.0], active="rows")  # type: ignore[arg-type]
    with pytest.raises(DimensionError, match="active"):
        validate_rows(
            RIGHT_SIGN, [0.0, 0.0], active=DiskBarrier([0, 0, 0], 1).almost_active([1, 0, 0])
        )
    with pytest.raises(DimensionError, match="x"):
        validate_rows(RIGHT_SIGN, [0.0, 0.0, 0.0])


@pytest.mark.parametrize(
    ("states", "times", "keywords", "error", "match"),
    [
        ([0.0, 0.0], None, {}, DimensionError, r"got shape \(2,\), expected shape \(Nx2\)"),
        ([[0.0, 0.0, 0.0]], None, {}, DimensionError, r"expected shape \(Nx2\)"),
        (np.zeros((0, 2)), None, {}, DimensionError, "at least one sample"),
        ([[0.0, math.nan]], None, {}, InvalidParameterError, "non-finite"),
        ([[0.0, math.inf]], None, {}, InvalidParameterError, "non-finite"),
        ([["a", "b"]], None, {}, InvalidParameterError, "expected a real matrix"),
        ([[0.0, 0.0]], [0.0, 1.0], {}, DimensionError, "got length 2, expected length 1"),
        ([[0.0, 0.0]], [math.nan], {}, InvalidParameterError, "times"),
        ([[0.0, 0.0]], None, {"rtol": -1.0}, InvalidParameterError, "rtol"),
        ([[0.0, 0.0]], None, {"atol": math.inf}, InvalidParameterError, "atol"),
    ],
)
def test_bad_input_raises_typed_errors(
    states: object, times: object, keywords: dict[str, float], error: type[Exception], match: str
) -> None:
    with pytest.raises(error, match=match):
        check_barrier(RIGHT_SIGN, states, times, **keywords)  # type: ignore[arg-type]


def test_barrier_must_be_a_barrier() -> None:
    with pytest.raises(InvalidParameterError, match=r"expected a hnbf\.Barrier"):
        check_barrier(keep_out, [[0.0, 0.0]])  # type: ignore[arg-type]
    with pytest.raises(InvalidParameterError, match=r"expected a hnbf\.Barrier"):
        validate_rows(keep_out, [0.0, 0.0])  # type: ignore[arg-type]


def test_an_empty_point_set_has_nothing_to_check() -> None:
    check = check_barrier(PointSetBarrier(np.zeros((0, 2)), 0.5), [[0.0, 0.0]])
    assert check.ok
    assert check.worst is None
    assert check.checked == 0
    assert "ok" in str(check)
    check.raise_if_failed()  # nothing to raise


def test_lazy_exports() -> None:
    assert hnbf.check_barrier is check_barrier
    assert hnbf.BarrierCheck is BarrierCheck
    assert hnbf.core.diagnostics.validate_rows is validate_rows


def test_a_wrong_pair_row_names_the_pair() -> None:
    """A broken map under a PairwiseSeparationBarrier: the failing row is named by its pair."""
    from hnbf.core.barriers import PairwiseSeparationBarrier
    from hnbf.core.barriers.mapped import IdentityMap

    class Flipped(IdentityMap):
        def jacobian(self, x: np.ndarray) -> np.ndarray:
            return np.asarray(-super().jacobian(x))

    pairs = PairwiseSeparationBarrier(3, 0.2)
    states = np.random.default_rng(2).uniform(-1.0, 1.0, (4, 6))
    assert check_barrier(pairs, states).ok
    check = check_barrier(MappedBarrier(pairs, Flipped(6)), states)
    assert not check.ok
    assert check.worst is not None
    assert "pair" in check.worst.leaf
    assert "points" in check.worst.leaf
