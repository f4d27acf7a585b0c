"""SmoothBarrier: how a user callable's signature decides whether h depends on t (issue 11)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from hnbf import InvalidParameterError, SmoothBarrier


def keep_out(x: np.ndarray, r: float = 0.5) -> float:
    """Outside a disk of radius r at the origin; r has a default, so it is not time."""
    return float(x @ x) - r**2


def keep_out_gradient(x: np.ndarray, r: float = 0.5) -> np.ndarray:
    return 2.0 * x


def test_a_second_parameter_with_a_default_is_not_time() -> None:
    # Behaviour change: hnbf 0.1.0 passed t in as r, so h(x, t = 2) used r = 2.
    barrier = SmoothBarrier(keep_out, keep_out_gradient, dim=2)
    assert not barrier.time_varying
    x = np.array([1.0, 0.0])
    for t in (0.0, 2.0, 7.5):
        assert barrier.value(x, t) == pytest.approx(1.0 - 0.25)
        assert barrier.almost_active(x, t).time_derivatives[0] == 0.0
    assert "time-varying" not in repr(barrier)


def test_a_second_parameter_without_a_default_is_time() -> None:
    def moving(x: np.ndarray, t: float) -> float:
        return float(x[0] - t)

    barrier = SmoothBarrier(moving, lambda x: np.array([1.0, 0.0]), dim=2)
    assert barrier.time_varying
    assert barrier.value([3.0, 0.0], 1.0) == 2.0
    assert "time-varying" in repr(barrier)


def test_time_varying_true_passes_t_to_a_defaulted_parameter() -> None:
    def moving(x: np.ndarray, t: float = 0.0) -> float:
        return float(x[0] - t)

    def gradient(x: np.ndarray, t: float = 0.0) -> np.ndarray:
        return np.array([1.0 + 0.0 * t, 0.0])

    def rate(x: np.ndarray, t: float = 0.0) -> float:
        return -1.0

    default = SmoothBarrier(moving, gradient, dim=2)
    assert not default.time_varying
    assert default.value([3.0, 0.0], 1.0) == 3.0
    timed = SmoothBarrier(moving, gradient, dim=2, time_derivative=rate, time_varying=True)
    assert timed.time_varying
    assert timed.value([3.0, 0.0], 1.0) == 2.0
    assert timed.time_derivative([3.0, 0.0], 1.0) == -1.0
    # A state-only gradient of a time-varying barrier is still called with x only.
    mixed = SmoothBarrier(moving, lambda x: np.array([1.0, 0.0]), dim=2, time_varying=True)
    np.testing.assert_array_equal(mixed.gradient([3.0, 0.0], 1.0), [1.0, 0.0])


def test_a_variadic_value_and_a_gradient_that_needs_t_get_t() -> None:
    def value(*args: Any) -> float:
        x, t = args
        return float(x[0] * t)

    def gradient(x: np.ndarray, t: float) -> np.ndarray:
        return np.array([t, 0.0])

    barrier = SmoothBarrier(value, gradient, dim=2)
    assert barrier.time_varying
    assert barrier.value([2.0, 0.0], 3.0) == 6.0
    # A time-invariant value with a gradient that cannot be called without t still gets t.
    lane = SmoothBarrier(lambda x: float(x[0]), gradient, dim=2)
    assert not lane.time_varying
    np.testing.assert_array_equal(lane.gradient([2.0, 0.0], 3.0), [3.0, 0.0])


def test_time_varying_false_calls_the_value_with_x_only() -> None:
    barrier = SmoothBarrier(keep_out, keep_out_gradient, dim=2, time_varying=False)
    assert barrier.value([0.0, 1.0], 9.0) == pytest.approx(0.75)


@pytest.mark.parametrize("flag", [1, 0, "yes", math.nan, [True]])
def test_time_varying_must_be_a_bool_or_none(flag: object) -> None:
    with pytest.raises(InvalidParameterError, match=r"time_varying: got .*expected True, False"):
        SmoothBarrier(keep_out, keep_out_gradient, dim=2, time_varying=flag)  # type: ignore[arg-type]


def test_time_varying_must_agree_with_the_signature() -> None:
    with pytest.raises(InvalidParameterError, match="takes x only"):
        SmoothBarrier(lambda x: 1.0, lambda x: x, dim=2, time_varying=True)
    with pytest.raises(InvalidParameterError, match="needs a second argument"):
        SmoothBarrier(lambda x, t: 1.0, lambda x: x, dim=2, time_varying=False)
    with pytest.raises(InvalidParameterError, match=r"time_derivative: got .* time_varying=False"):
        SmoothBarrier(
            keep_out, keep_out_gradient, dim=2, time_derivative=lambda x: 1.0, time_varying=False
        )
