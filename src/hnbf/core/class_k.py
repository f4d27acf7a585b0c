"""Extended class-K functions α: R → R (paper Sec. II-A).

α is extended class-K when it is continuous, strictly increasing and α(0) = 0. The QP row
∇h_iᵀ(f + g u) + ∂h_i/∂t ≥ −α(h) then keeps h ≥ 0 forward invariant (eq. (5)).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable
from typing import Any

import numpy as np

from hnbf._typing import FloatArray
from hnbf._validation import as_scalar
from hnbf.errors import InvalidParameterError

ClassKFunction = Callable[[float], float]

#: Points at which :func:`as_class_k` checks a user function.
CHECK_GRID = tuple(
    float(v) for v in np.concatenate([-np.logspace(1, -3, 9), [0.0], np.logspace(-3, 1, 9)])
)


class Power:
    """α(h) = γ h^p for an odd integer p ≥ 1 (p = 1 linear, p = 3 the paper's γh³), with an
    optional linear recovery branch below 0.

    With a recovery rate κ > 0, α(h) = min(γ h^p, κ h) for h < 0 (γ h^p for h ≥ 0): still
    extended class-K (continuous, strictly increasing, α(0) = 0), the same as γ h^p wherever
    h ≥ 0, and outside the safe set it asks ḣ ≥ κ|h| at least. γh³ alone asks γ|h|³ there,
    about 10⁻⁴ m²/s at γ = 100 and h = −0.01 m²: too weak to step away from an obstacle that
    walks into the robot, slower than the robot can reverse (issue 21).

    Args:
        gamma: gain γ > 0 [1/s in the units of h^(1−p)].
        p: odd positive integer exponent.
        recovery: κ ≥ 0 [1/s], the rate of the branch for h < 0; 0 (default) for none.
    """

    __slots__ = ("gamma", "p", "recovery")

    def __init__(self, gamma: float, p: int, recovery: float = 0.0) -> None:
        self.gamma = as_scalar(gamma, "gamma", positive=True)
        if isinstance(p, bool) or not isinstance(p, (int, np.integer)) or p < 1 or p % 2 == 0:
            raise InvalidParameterError(
                f"p: got {p!r}, expected an odd positive integer (1, 3, 5, ...) so α is increasing"
            )
        self.p = int(p)
        self.recovery = as_scalar(recovery, "recovery", nonnegative=True)

    def __call__(self, h: float) -> float:
        """γ h^p (min with κ h below 0); ±inf where the power leaves the float range (odd p
        keeps the sign of h). Takes an array too, entry by entry."""
        try:
            value = self.gamma * h**self.p
        except OverflowError:
            return math.copysign(math.inf, h)
        if self.recovery:
            recovered: float = _recovered(h, value, self.recovery)  # an array for an array h
            return recovered
        return value

    def recover(self, h: FloatArray, values: FloatArray) -> None:
        """Apply the recovery branch in place to ``values`` = γ h^p of the array ``h``."""
        if self.recovery:
            below = h < 0.0
            if below.any():
                values[below] = np.minimum(values[below], self.recovery * h[below])

    def __repr__(self) -> str:
        tail = f", recovery={self.recovery:g}" if self.recovery else ""
        return f"power(gamma={self.gamma:g}, p={self.p}{tail})"

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Power) and (self.gamma, self.p, self.recovery) == (
            other.gamma,
            other.p,
            other.recovery,
        )

    def __hash__(self) -> int:
        return hash((Power, self.gamma, self.p, self.recovery))


def _recovered(h: Any, value: Any, rate: float) -> Any:
    """min(value, κ h) where h < 0, for a float or an array h."""
    if isinstance(h, np.ndarray):
        return np.where(h < 0.0, np.minimum(value, rate * h), value)
    return min(value, rate * h) if h < 0.0 else value


DEFAULT_RECOVERY = 10.0
"""κ [1/s] of the LIDAR and multi-robot filters' default α (:func:`cubic` with
``recovery=DEFAULT_RECOVERY``): below h = 0 they ask ḣ ≥ 10|h|, the linear α = 10h that
stepped away in 6 of 6 head-on runs where γh³ (γ = 100) collided in 6 of 6 (issue 21)."""


def linear(gamma: float, recovery: float = 0.0) -> Power:
    """α(h) = γ h (with κ > γ, κ h below 0)."""
    return Power(gamma, 1, recovery)


def cubic(gamma: float, recovery: float = 0.0) -> Power:
    """α(h) = γ h³, the choice of Sec. IV-A and eq. (13); with ``recovery`` κ > 0,
    min(γ h³, κ h) below 0 (:class:`Power`)."""
    return Power(gamma, 3, recovery)


def power(gamma: float, p: int, recovery: float = 0.0) -> Power:
    """α(h) = γ h^p for odd p (with ``recovery`` κ > 0, min(γ h^p, κ h) below 0)."""
    return Power(gamma, p, recovery)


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
    "DEFAULT_RECOVERY",
    "ClassKFunction",
    "Power",
    "as_class_k",
    "cubic",
    "linear",
    "power",
    "vectorises",
]
