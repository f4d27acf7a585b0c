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


class CoordinateMap:
    """φ(x) = (x_{i_1}, …, x_{i_p}): some coordinates of the state, such as a position.

    A linear :class:`~hnbf.core.barriers.PositionMap` (J_φ is a constant selection matrix, ∇²φ = 0),
    so a barrier on the position composes with it through
    :class:`~hnbf.core.barriers.MappedBarrier`, and :class:`~hnbf.HigherOrderBarrier` takes its
    second derivatives exactly.

    Args:
        indices: the p state coordinates, in order.
        state_dim: n.

    Raises:
        InvalidParameterError: if an index is outside [0, n) or repeated, or none is given.
    """

    def __init__(self, indices: tuple[int, ...] | range | list[int], state_dim: int) -> None:
        self._state_dim = as_integer(state_dim, "state_dim", minimum=1)
        chosen = tuple(as_integer(i, "indices", minimum=0) for i in indices)
        if not chosen or len(set(chosen)) != len(chosen) or max(chosen) >= self._state_dim:
            raise InvalidParameterError(
                f"indices: got {chosen}, expected distinct coordinates in [0, {self._state_dim})"
            )
        self._indices = chosen
        jacobian = np.zeros((len(chosen), self._state_dim))
        jacobian[np.arange(len(chosen)), chosen] = 1.0
        jacobian.setflags(write=False)
        self._jacobian = jacobian

    @property
    def indices(self) -> tuple[int, ...]:
        """The selected coordinates."""
        return self._indices

    @property
    def state_dim(self) -> int:
        """n."""
        return self._state_dim

    @property
    def output_dim(self) -> int:
        """p."""
        return len(self._indices)

    def position(self, x: FloatArray) -> FloatArray:
        """φ(x) = x[indices]."""
        return np.asarray(x, dtype=np.float64)[list(self._indices)]

    def jacobian(self, x: FloatArray) -> FloatArray:
        """J_φ, the constant (p, n) selection matrix (read-only)."""
        return self._jacobian

    def __eq__(self, other: object) -> bool:
        return isinstance(other, CoordinateMap) and (other._indices, other._state_dim) == (
            self._indices,
            self._state_dim,
        )

    def __hash__(self) -> int:
        return hash((CoordinateMap, self._indices, self._state_dim))

    def __repr__(self) -> str:
        return f"CoordinateMap({list(self._indices)}, state_dim={self._state_dim})"


class DoubleIntegrator:
    """p̈ = u in Rⁿ: state x = (p [m], ṗ [m/s]) ∈ R²ⁿ, input u = p̈ [m/s²] ∈ Rⁿ.

    f(x) = (ṗ, 0), g = (0; I). A barrier on the position has relative degree two: use
    :class:`~hnbf.HigherOrderBarrier`, with the position given by :attr:`position_map`.

    Args:
        dim: n, the dimension of the position.
    """

    def __init__(self, dim: int) -> None:
        self._dim = as_integer(dim, "dim", minimum=1)
        n = self._dim
        gain = np.zeros((2 * n, n))
        gain[n:, :] = np.eye(n)
        gain.setflags(write=False)
        self._gain = gain
        jacobian = np.zeros((2 * n, 2 * n))
        jacobian[:n, n:] = np.eye(n)
        jacobian.setflags(write=False)
        self._jacobian = jacobian
        self.position_map = CoordinateMap(range(n), 2 * n)
        """φ(x) = p, for barriers on the position."""

    @property
    def state_dim(self) -> int:
        return 2 * self._dim

    @property
    def input_dim(self) -> int:
        return self._dim

    def f(self, x: FloatArray) -> FloatArray:
        drift = np.zeros(2 * self._dim)
        drift[: self._dim] = x[self._dim :]
        return drift

    def g(self, x: FloatArray) -> FloatArray:
        return self._gain

    def jacobian(self, x: FloatArray) -> FloatArray:
        """∂f/∂x = [[0, I], [0, 0]] (read-only)."""
        return self._jacobian

    def __repr__(self) -> str:
        return f"DoubleIntegrator({self._dim})"


class DynamicUnicycle:
    """A unicycle driven by its linear acceleration (second-order in the speed).

    ``angular="velocity"`` (default): state (x [m], y [m], θ [rad], v [m/s]), input
    (a [m/s²], ω [rad/s]):

        ẋ = v cos θ, ẏ = v sin θ, θ̇ = ω, v̇ = a.

    ``angular="acceleration"``: state (x, y, θ, v, ω [rad/s]), input (a [m/s²], ω̇ [rad/s²]),
    with ω̇ the angular acceleration. A barrier on the position (x, y) has relative degree two
    in a, and in ω for ``"velocity"``; for ``"acceleration"`` the turn enters only at the
    third derivative, so a second-order row acts through a alone (the brake), and the robot
    keeps clear by slowing down, not by steering.

    Args:
        angular: ``"velocity"`` or ``"acceleration"``, see above.

    Raises:
        InvalidParameterError: for another ``angular``.
    """

    input_dim = 2

    def __init__(self, angular: str = "velocity") -> None:
        if angular not in ("velocity", "acceleration"):
            raise InvalidParameterError(
                f"angular: got {angular!r}, expected 'velocity' or 'acceleration'"
            )
        self.angular = angular
        n = 4 if angular == "velocity" else 5
        self.state_dim = n
        gain = np.zeros((n, 2))
        gain[3, 0] = 1.0
        gain[2 if n == 4 else 4, 1] = 1.0
        gain.setflags(write=False)
        self._gain = gain
        self.position_map = CoordinateMap((0, 1), n)
        """φ(x) = (x, y), for barriers on the position."""

    def f(self, x: FloatArray) -> FloatArray:
        c, s, v = math.cos(x[2]), math.sin(x[2]), float(x[3])
        if self.state_dim == 4:
            return np.array((v * c, v * s, 0.0, 0.0))
        return np.array((v * c, v * s, float(x[4]), 0.0, 0.0))

    def g(self, x: FloatArray) -> FloatArray:
        return self._gain

    def jacobian(self, x: FloatArray) -> FloatArray:
        """∂f/∂x: ∂(v cos θ, v sin θ)/∂(θ, v), and ∂θ̇/∂ω = 1 for ``"acceleration"``."""
        n = self.state_dim
        c, s, v = math.cos(x[2]), math.sin(x[2]), float(x[3])
        jacobian = np.zeros((n, n))
        jacobian[0, 2], jacobian[0, 3] = -v * s, c
        jacobian[1, 2], jacobian[1, 3] = v * c, s
        if n == 5:
            jacobian[2, 4] = 1.0
        return jacobian

    def __repr__(self) -> str:
        return f"DynamicUnicycle(angular={self.angular!r})"


def drift_jacobian(system: ControlAffineSystem, x: FloatArray) -> FloatArray:
    """∂f/∂x (n, n): the system's own ``jacobian(x)`` when it has one, else central
    differences of f with steps ε^{1/3} max(1, |x_i|) (error about 1e-10 relative for a
    smooth f).

    Raises:
        DimensionError: if the system's Jacobian is not (n, n).
        InvalidParameterError: if it is not finite.
    """
    n = system.state_dim
    own = getattr(system, "jacobian", None)
    if callable(own):
        jacobian = np.asarray(own(x), dtype=np.float64)
        if jacobian.shape != (n, n):
            raise DimensionError(
                f"{system!r}.jacobian(x): got shape {jacobian.shape}, expected ({n}, {n})"
            )
        if not np.isfinite(jacobian).all():
            raise InvalidParameterError(f"{system!r}.jacobian(x) is not finite at x = {x}")
        return jacobian
    from hnbf.core.barriers.leaves import difference_jacobian

    return difference_jacobian(lambda y: dynamics(system, y)[0], x)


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
            "(for example hnbf.core.systems.SingleIntegrator(2))"
        )
    as_integer(system.state_dim, "system.state_dim", minimum=1)
    as_integer(system.input_dim, "system.input_dim", minimum=1)
    return system


__all__ = [
    "ControlAffine",
    "ControlAffineSystem",
    "CoordinateMap",
    "DoubleIntegrator",
    "DynamicUnicycle",
    "SingleIntegrator",
    "Unicycle",
    "check_system",
    "drift_jacobian",
    "dynamics",
]
