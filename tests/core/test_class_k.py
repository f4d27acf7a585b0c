"""Extended class-K functions and their validation."""

from __future__ import annotations

import math

import pytest

from hnbf import InvalidParameterError
from hnbf.core.class_k import as_class_k, cubic, linear, power


def test_values() -> None:
    assert linear(2.0)(1.5) == 3.0
    assert cubic(100.0)(-0.1) == pytest.approx(-0.1)
    assert power(2.0, 5)(2.0) == 64.0
    assert repr(cubic(100.0)) == "power(gamma=100, p=3)"
    assert as_class_k(3.0) == linear(3.0)


@pytest.mark.parametrize(
    "bad",
    [
        lambda h: 1.0 + h,  # α(0) ≠ 0
        lambda h: -h,  # decreasing
        lambda h: h**2,  # even power: not increasing on R
        lambda h: 0.0 * h,  # constant
        lambda h: math.nan,
        lambda h: 1.0 / h,  # raises at 0
        "cubic",
    ],
)
def test_bad_alpha_raises(bad: object) -> None:
    with pytest.raises(InvalidParameterError, match="alpha"):
        as_class_k(bad)  # type: ignore[arg-type]


@pytest.mark.parametrize(("gamma", "p"), [(0.0, 1), (-1.0, 3), (math.inf, 3), (1.0, 2), (1.0, 0)])
def test_bad_parameters_raise(gamma: float, p: int) -> None:
    with pytest.raises(InvalidParameterError, match="got"):
        power(gamma, p)


def test_user_callable_is_accepted() -> None:
    alpha = as_class_k(lambda h: math.atan(h))
    assert alpha(1.0) == pytest.approx(math.pi / 4)
