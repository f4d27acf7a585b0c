"""Control-affine systems ẋ = f(x) + g(x) u (paper eq. (1))."""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Protocol, runtime_checkable

import numpy as np

from hnbf._typing import ArrayLike, FloatArray
from hnbf._validation import as_integer
from hnbf.errors import DimensionError, InvalidParameterError


@runtime_checkable
class ControlAffineSystem(Protocol):
    """Anything with drift f(x) (n,), input matrix g(x) (n, m), ``state_dim`` and ``input_dim``."""

    @property
    def state_dim(self) -> int: ...

    @property
    def input_dim(self) -> int: ...

    def f(self, x: FloatArray) -> ArrayLike: ...

    def g(self, x: FloatArray) -> ArrayLike: ...


class ControlAffine:
    """A control-affine system from user functions f and g.

    Args:
        f: drift f(x) → (n,).
        g: input matrix g(x) → (n, m).
        state_dim: n.
        input_dim: m.
    """

    def __init__(
        self,
        f: Callable[[FloatArray], ArrayLike],
        g: Callable[[FloatArray], ArrayLike],
        state_dim: int,
        input_dim: int,
    ) -> None:
        if not callable(f) or not callable(g):
            raise InvalidParameterError(f"f, g: got {f!r}, {g!r}, expected callables")
        self._f = f
        self._g = g
        self._state_dim = as_integer(state_dim, "state_dim", minimum=1)
        self._input_dim = as_integer(input_dim, "input_dim", minimum=1)

    @property
    def state_dim(self) -> int:
        return self._state_dim

    @property
    def input_dim(self) -> int:
        return self._input_dim

    def f(self, x: FloatArray) -> FloatArray:
        return np.asarray(self._f(x), dtype=np.float64)

    def g(self, x: FloatArray) -> FloatArray:
        return np.asarray(self._g(x), dtype=np.float64)

    def __repr__(self) -> str:
        return f"ControlAffine(state_dim={self._state_dim}, input_dim={self._input_dim})"


class SingleIntegrator:
    """ẋ = u in Rⁿ: f = 0, g = I.

    Args:
        dim: n = m.
    """

    def __init__(self, dim: int) -> None:
        self._dim = as_integer(dim, "dim", minimum=1)
        self._drift = np.zeros(self._dim)
        self._drift.setflags(write=False)
        self._input = np.eye(self._dim)
        self._input.setflags(write=False)

    @property
    def state_dim(self) -> int:
        return self._dim

    @property
    def input_dim(self) -> int:
        return self._dim

    def f(self, x: FloatArray) -> FloatArray:
        return self._drift

    def g(self, x: FloatArray) -> FloatArray:
        return self._input

    def __repr__(self) -> str:
        return f"SingleIntegrator({self._dim})"


class Unicycle:
    """Unicycle (differential drive), eq. (12): ẋ = v cos θ, ẏ = v sin θ, θ̇ = ω.

    State (x [m], y [m], θ [rad]); input (v [m/s], ω [rad/s]).
    """

    state_dim = 3
    input_dim = 2

    def f(self, x: FloatArray) -> FloatArray:
        return np.zeros(3)

    def g(self, x: FloatArray) -> FloatArray:
        c, s = math.cos(x[2]), math.sin(x[2])
        return np.array([[c, 0.0], [s, 0.0], [0.0, 1.0]])

    def __repr__(self) -> str:
        return "Unicycle()"


def dynamics(system: ControlAffineSystem, x: FloatArray) -> tuple[FloatArray, FloatArray]:
    """f(x) and g(x), checked for shape and finiteness.

    Raises:
        DimensionError: if f(x) is not (n,) or g(x) is not (n, m).
        InvalidParameterError: if either holds NaN or inf.
    """
    n, m = system.state_dim, system.input_dim
    drift = np.asarray(system.f(x), dtype=np.float64)
    gain = np.asarray(system.g(x), dtype=np.float64)
    if gain.ndim == 1 and m == 1:
        gain = gain.reshape(n, 1)
    if drift.shape != (n,):
        raise DimensionError(f"{system!r}.f(x): got shape {drift.shape}, expected ({n},)")
    if gain.shape != (n, m):
        raise DimensionError(f"{system!r}.g(x): got shape {gain.shape}, expected ({n}, {m})")
    if not (np.isfinite(drift).all() and np.isfinite(gain).all()):
        raise InvalidParameterError(f"{system!r}: f(x) or g(x) is not finite at x = {x}")
    return drift, gain


def check_system(system: object) -> ControlAffineSystem:
    """Return ``system`` if it satisfies :class:`ControlAffineSystem`, else raise."""
    if not isinstance(system, ControlAffineSystem):
        raise InvalidParameterError(
            f"system: got {system!r}, expected an object with f, g, state_dim and input_dim "
            "(for example hnbf.systems.SingleIntegrator(2))"
        )
    as_integer(system.state_dim, "system.state_dim", minimum=1)
    as_integer(system.input_dim, "system.input_dim", minimum=1)
    return system


__all__ = [
    "ControlAffine",
    "ControlAffineSystem",
    "SingleIntegrator",
    "Unicycle",
    "check_system",
    "dynamics",
]
