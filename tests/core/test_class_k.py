"""Extended class-K functions and their validation."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from hnbf import InvalidParameterError
from hnbf.core.class_k import DEFAULT_RECOVERY, as_class_k, cubic, linear, power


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


def test_the_recovery_branch_is_gamma_h3_above_zero_and_at_least_kappa_h_below() -> None:
    alpha, paper = cubic(100.0, recovery=10.0), cubic(100.0)
    grid = np.concatenate((-np.logspace(1, -6, 40), [0.0], np.logspace(-6, 1, 40)))
    for h in grid.tolist():
        if h >= 0.0:
            assert alpha(h) == paper(h)  # bit for bit where h ≥ 0
        else:
            assert alpha(h) == min(100.0 * h**3, 10.0 * h)
    assert alpha(-0.01) == pytest.approx(-0.1)  # κ h, not γ h³ = −1e-4
    assert alpha(-1.0) == pytest.approx(-100.0)  # γ h³ below −√(κ/γ)
    expected = [alpha(h) for h in grid.tolist()]
    np.testing.assert_allclose(alpha(grid), expected, rtol=1e-15, atol=0)  # type: ignore[arg-type]
    values = 100.0 * grid**3
    alpha.recover(grid, values)
    np.testing.assert_allclose(values, expected, rtol=1e-15, atol=0)
    assert as_class_k(alpha) is alpha
    assert alpha != paper
    assert hash(alpha) != hash(paper)
    assert repr(alpha) == "power(gamma=100, p=3, recovery=10)"
    assert all(b > a for a, b in itertools.pairwise(alpha(h) for h in grid.tolist()))
    with pytest.raises(InvalidParameterError, match="recovery"):
        cubic(100.0, recovery=-1.0)


def test_the_lidar_and_fleet_filters_default_to_the_recovery_branch() -> None:
    import hnbf

    assert hnbf.LidarSafetyFilter(0.05, 0.2).alpha == cubic(100.0, DEFAULT_RECOVERY)
    assert hnbf.MultiRobotFilter(2).alpha == cubic(100.0, DEFAULT_RECOVERY)
    assert hnbf.LidarSafetyFilter(0.05, 0.2, alpha=cubic(100.0)).alpha == cubic(100.0)
