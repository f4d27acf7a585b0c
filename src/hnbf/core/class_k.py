"""Extended class-K functions α: R → R (paper Sec. II-A).

α is extended class-K when it is continuous, strictly increasing and α(0) = 0. The QP row
∇h_iᵀ(f + g u) + ∂h_i/∂t ≥ −α(h) then keeps h ≥ 0 forward invariant (eq. (5)).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable

import numpy as np

from hnbf._validation import as_scalar
from hnbf.errors import InvalidParameterError

ClassKFunction = Callable[[float], float]

#: Points at which :func:`as_class_k` checks a user function.
CHECK_GRID = tuple(
    float(v) for v in np.concatenate([-np.logspace(1, -3, 9), [0.0], np.logspace(-3, 1, 9)])
)


class Power:
    """α(h) = γ h^p for an odd integer p ≥ 1 (p = 1 linear, p = 3 the paper's γh³).

    Args:
        gamma: gain γ > 0 [1/s in the units of h^(1−p)].
        p: odd positive integer exponent.
    """

    __slots__ = ("gamma", "p")

    def __init__(self, gamma: float, p: int) -> None:
        self.gamma = as_scalar(gamma, "gamma", positive=True)
        if isinstance(p, bool) or not isinstance(p, (int, np.integer)) or p < 1 or p % 2 == 0:
            raise InvalidParameterError(
                f"p: got {p!r}, expected an odd positive integer (1, 3, 5, ...) so α is increasing"
            )
        self.p = int(p)

    def __call__(self, h: float) -> float:
        """γ h^p; ±inf where the power leaves the float range (odd p keeps the sign of h)."""
        try:
            return self.gamma * h**self.p
        except OverflowError:
            return math.copysign(math.inf, h)

    def __repr__(self) -> str:
        return f"power(gamma={self.gamma:g}, p={self.p})"

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Power) and (self.gamma, self.p) == (other.gamma, other.p)

    def __hash__(self) -> int:
        return hash((Power, self.gamma, self.p))


def linear(gamma: float) -> Power:
    """α(h) = γ h."""
    return Power(gamma, 1)


def cubic(gamma: float) -> Power:
    """α(h) = γ h³, the choice of Sec. IV-A and eq. (13)."""
    return Power(gamma, 3)


def power(gamma: float, p: int) -> Power:
    """α(h) = γ h^p for odd p."""
    return Power(gamma, p)


def as_class_k(alpha: ClassKFunction | float) -> ClassKFunction:
    """Validate a class-K function and return it.

    A positive number γ is shorthand for :func:`linear` (γ). A callable is checked on
    :data:`CHECK_GRID`: α(0) = 0, finite values, strictly increasing. A grid cannot prove the
    property, but it catches the usual mistakes (a constant, a decreasing function, even powers).

    Raises:
        InvalidParameterError: if the check fails.
    """
    if isinstance(alpha, Power):
        return alpha
    if isinstance(alpha, (int, float)) and not isinstance(alpha, bool):
        return linear(alpha)
    if not callable(alpha):
        raise InvalidParameterError(
            f"alpha: got {alpha!r}, expected a class-K callable such as "
            "hnbf.core.class_k.linear(1.0)"
        )
    try:
        values = [float(alpha(h)) for h in CHECK_GRID]
    except Exception as error:
        raise InvalidParameterError(
            f"alpha: evaluating {alpha!r} on test points raised {error!r}; "
            "expected a function R → R"
        ) from error
    if not all(math.isfinite(v) for v in values):
        raise InvalidParameterError(f"alpha: got non-finite values {values}, expected finite ones")
    zero = values[len(CHECK_GRID) // 2]
    if zero != 0.0:
        raise InvalidParameterError(f"alpha: got α(0) = {zero}, expected α(0) = 0")
    if any(b <= a for a, b in itertools.pairwise(values)):
        raise InvalidParameterError(
            f"alpha: got values {values} on {list(CHECK_GRID)}, expected strictly increasing ones"
        )
    return alpha


def vectorises(alpha: ClassKFunction) -> bool:
    """Whether α, applied to an array, returns the element-wise values (checked once)."""
    if isinstance(alpha, Power):
        return True
    grid = np.array(CHECK_GRID)
    try:
        values = np.asarray(alpha(grid), dtype=np.float64)  # type: ignore[arg-type]
    except Exception:  # any failure means "scalar only"
        return False
    expected = np.array([alpha(value) for value in CHECK_GRID])
    return bool(values.shape == grid.shape and np.allclose(values, expected, rtol=1e-12, atol=0))


__all__ = [
    "CHECK_GRID",
    "ClassKFunction",
    "Power",
    "as_class_k",
    "cubic",
    "linear",
    "power",
    "vectorises",
]
