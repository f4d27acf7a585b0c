"""Barriers on an output of the state: h(x, t) = h_p(φ(x), t) (paper Sec. IV-A).

Collision avoidance is stated for a point p = φ(x) of the robot (eq. (9) with x replaced
by p), while the QP needs gradients with respect to the full state x. The chain rule gives
∇_x h = J_φ(x)ᵀ ∇_p h_p, which is what :class:`MappedBarrier` puts in every row.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import numpy as np

from hnbf._typing import FloatArray
from hnbf._validation import as_scalar
from hnbf.core.barriers.active_set import LeafPath, RowCollector
from hnbf.core.barriers.base import Barrier
from hnbf.errors import DimensionError, InvalidParameterError


@runtime_checkable
class PositionMap(Protocol):
    """A differentiable output map φ: Rⁿ → Rᵖ, such as the position of a point on a robot.

    Implementations provide ``state_dim`` (n), ``position(x)`` of shape (p,) and
    ``jacobian(x)`` = J_φ(x) = ∂φ/∂x of shape (p, n). An ``output_dim`` attribute (p) is
    optional; when present, :class:`MappedBarrier` checks it once at construction.
    """

    @property
    def state_dim(self) -> int:
        """State dimension n."""
        ...

    def position(self, x: FloatArray) -> FloatArray:
        """φ(x), shape (p,)."""
        ...

    def jacobian(self, x: FloatArray) -> FloatArray:
        """J_φ(x) = ∂φ/∂x, shape (p, n)."""
        ...


def _positive_int(value: int, name: str) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
        raise InvalidParameterError(f"{name}: got {value!r}, expected a positive integer")
    return int(value)


@dataclass(frozen=True)
class IdentityMap:
    """φ(x) = x, J_φ = I: the barrier acts on the state itself (Sec. III-B).

    Args:
        dim: state dimension n = p.
    """

    dim: int
    _eye: FloatArray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        dim = _positive_int(self.dim, "dim")
        object.__setattr__(self, "dim", dim)
        eye = np.eye(dim)
        eye.setflags(write=False)
        object.__setattr__(self, "_eye", eye)

    @property
    def state_dim(self) -> int:
        """State dimension n."""
        return self.dim

    @property
    def output_dim(self) -> int:
        """Output dimension p = n."""
        return self.dim

    def position(self, x: FloatArray) -> FloatArray:
        """φ(x) = x."""
        return x

    def jacobian(self, x: FloatArray) -> FloatArray:
        """J_φ(x) = I (read-only)."""
        return self._eye


class MappedBarrier(Barrier):
    """h(x, t) = h_p(φ(x), t): a barrier on an output p = φ(x) of the state.

    Every almost-active row of ``inner`` at (φ(x), t) becomes the row
    (h_j(φ(x), t), J_φ(x)ᵀ ∇_p h_j(φ(x), t), ∂h_j/∂t(φ(x), t)): the chain rule on the
    gradient, the value and time derivative unchanged. The almost-active set, its leaf
    paths and the class-K function prescribed by ``inner`` are those of ``inner`` at φ(x).

    Args:
        inner: barrier on the output space, ``inner.dim`` = p.
        position_map: the map φ, see :class:`PositionMap`.

    Raises:
        InvalidParameterError: if ``inner`` is not a barrier or the map lacks the protocol.
        DimensionError: if the map's declared output dimension is not ``inner.dim``.
    """

    __slots__ = ("_inner", "_map")

    def __init__(self, inner: Barrier, position_map: PositionMap) -> None:
        if not isinstance(inner, Barrier):
            raise InvalidParameterError(f"inner: got {inner!r}, expected a hnbf.Barrier")
        # A runtime Protocol check costs tens of µs (it inspects the class each time); the
        # three members it looks for are checked directly.
        if not all(
            hasattr(position_map, member) for member in ("state_dim", "position", "jacobian")
        ) or not (callable(position_map.position) and callable(position_map.jacobian)):
            raise InvalidParameterError(
                f"position_map: got {position_map!r}, expected an object with state_dim, "
                "position(x) and jacobian(x) (see hnbf.core.barriers.PositionMap)"
            )
        _positive_int(position_map.state_dim, "position_map.state_dim")
        output_dim = getattr(position_map, "output_dim", None)
        if output_dim is not None and output_dim != inner.dim:
            raise DimensionError(
                f"position_map: got output dimension {output_dim}, expected the inner "
                f"barrier's dimension {inner.dim}"
            )
        self._inner = inner
        self._map = position_map

    @property
    def inner(self) -> Barrier:
        """The barrier h_p on the output space."""
        return self._inner

    @property
    def position_map(self) -> PositionMap:
        """The output map φ."""
        return self._map

    @property
    def dim(self) -> int:
        return int(self._map.state_dim)

    def _position(self, x: FloatArray) -> FloatArray:
        # Map outputs come from user code: check them before they reach the QP.
        position = np.asarray(self._map.position(x), dtype=np.float64)
        if position.shape != (self._inner.dim,) or not np.isfinite(position).all():
            raise DimensionError(
                f"position_map.position(x): got {position!r}, expected a finite array of "
                f"shape ({self._inner.dim},)"
            )
        return position

    def _jacobian(self, x: FloatArray) -> FloatArray:
        jacobian = np.asarray(self._map.jacobian(x), dtype=np.float64)
        shape = (self._inner.dim, self.dim)
        if jacobian.shape != shape or not np.isfinite(jacobian).all():
            raise DimensionError(
                f"position_map.jacobian(x): got an array of shape {jacobian.shape}, "
                f"expected a finite array of shape {shape}"
            )
        return jacobian

    def _value(self, x: FloatArray, t: float) -> float:
        return self._inner._value(self._position(x), t)

    def _collect(
        self, x: FloatArray, t: float, eps: float, sign: float, path: LeafPath, rows: RowCollector
    ) -> float:
        # h(x) = h_p(φ(x)): the same value, so the node is transparent to the test against
        # the root's value, which passes through unchanged.
        inner_rows = RowCollector(self._inner.dim)
        inner_rows.root = rows.root
        value = self._inner._collect(self._position(x), t, eps, sign, path, inner_rows)
        if not len(inner_rows):
            return value
        start = len(rows)
        values, gradients, time_derivatives = inner_rows.stacked()
        # (k, p) @ (p, n): each row r becomes J_φᵀ r, written as a row vector.
        rows.add(values, gradients @ self._jacobian(x), time_derivatives, inner_rows.leaves)
        for first, stop, alpha in inner_rows.prescribed:
            rows.prescribed.append((start + first, start + stop, alpha))
        return value

    def class_k_at(self, t: float) -> Callable[[float], float] | None:
        return self._inner.class_k_at(t)

    def leaves(self) -> Iterator[tuple[LeafPath, Barrier]]:
        return self._inner.leaves()

    def __repr__(self) -> str:
        return f"MappedBarrier({self._inner!r}, {self._map!r})"

    def __eq__(self, other: object) -> bool:
        return (
            isinstance(other, MappedBarrier)
            and other._inner == self._inner
            and other._map == self._map
        )

    def __hash__(self) -> int:
        return hash((MappedBarrier, self._inner, self._map))


@dataclass(frozen=True)
class OffsetPointMap:
    """The unicycle's look-ahead point p = s + l R(θ) e_1 (Sec. IV-A, Fig. 1), the position map
    of the near-identity diffeomorphism (:class:`hnbf.robots.unicycle.NearIdentityDiffeomorphism`).

    With state x = [x, y, θ] and s = [x, y]:

        p = [x + l cos θ, y + l sin θ],   J_φ(x) = [[1, 0, −l sin θ], [0, 1, l cos θ]].

    Keeping p at least d ≥ r + l from every obstacle keeps the robot's centre at least r away.

    Args:
        offset: look-ahead distance l [m]; any finite value (the near-identity
            diffeomorphism of Sec. IV-A additionally needs l > 0).
    """

    offset: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "offset", as_scalar(self.offset, "offset"))

    @property
    def state_dim(self) -> int:
        """State dimension n = 3 (x [m], y [m], θ [rad])."""
        return 3

    @property
    def output_dim(self) -> int:
        """Output dimension p = 2."""
        return 2

    def position(self, x: FloatArray) -> FloatArray:
        """p = s + l R(θ) e_1 [m]."""
        return np.array([x[0] + self.offset * math.cos(x[2]), x[1] + self.offset * math.sin(x[2])])

    def jacobian(self, x: FloatArray) -> FloatArray:
        """J_φ(x) = [[1, 0, −l sin θ], [0, 1, l cos θ]]."""
        return np.array(
            [
                [1.0, 0.0, -self.offset * math.sin(x[2])],
                [0.0, 1.0, self.offset * math.cos(x[2])],
            ]
        )


__all__ = ["IdentityMap", "MappedBarrier", "OffsetPointMap", "PositionMap"]
