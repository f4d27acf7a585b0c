"""Moving obstacles: disks and point sets whose centres move with time (Defs. 1–2: h(x, t)).

A leaf h(x, t) = ‖x − c(t)‖² − r² of a moving centre c(t) has the exact time derivative

    ∂h/∂t = −2 (x − c(t))ᵀ ċ(t),

which the safety filter puts in every row, b_i = −α − ∇h_iᵀ f − ∂h_i/∂t. Without it, a filter
keeps the robot outside where the obstacle *was* and lets it be run over (issue 14: 18 cm
inside a disk moving at 0.2 m/s). For :class:`~hnbf.HigherOrderBarrier` the leaves also give
∇²h = 2I, ∇_x ∂h/∂t = −2 ċ and ∂²h/∂t² = 2‖ċ‖² − 2 (x − c)ᵀ c̈.

Both leaves compose with ∧ / ∨ / ¬ and maps like any other, and :func:`hnbf.check_barrier`
checks their ∂h/∂t.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np

from hnbf._typing import ArrayLike, FloatArray
from hnbf._validation import as_matrix, as_scalar, as_vector
from hnbf.core.barriers.active_set import LeafPath, RowCollector
from hnbf.core.barriers.base import Barrier
from hnbf.core.barriers.leaves import HESSIAN_STEP, SmoothLeaf
from hnbf.errors import DimensionError, InvalidParameterError

CenterFunction = Callable[[float], ArrayLike]
"""t [s] → a point of Rⁿ [m] (a centre), or its derivative [m/s] or second derivative [m/s²]."""

_SECOND_STEP = float(np.finfo(np.float64).eps ** 0.25)  # ≈ 1.2e-4: O(δ²) vs O(ε/δ²) balanced

__all__ = ["CenterFunction", "MovingDiskBarrier", "MovingPointSetBarrier"]


def _frozen(array: FloatArray) -> FloatArray:
    array = np.array(array, dtype=np.float64)
    array.setflags(write=False)
    return array


class MovingDiskBarrier(SmoothLeaf):
    """Stay outside a moving disk (ball): h(x, t) = ‖x − c(t)‖² − r².

    The centre is either a constant-velocity pair or a callable:

    * ``center=(c0, v)``: c(t) = c₀ + v (t − t0), with c₀ [m] the centre at ``t0`` and v [m/s];
      ċ = v and c̈ = 0 exactly.
    * ``center=c``, a callable t → c(t) [m]: ``velocity`` is ċ(t) [m/s]. Without it, ċ is the
      central difference (c(t + δ) − c(t − δ)) / (2δ) with δ = ε^{1/3} max(1, |t|) ≈ 6e-6 s,
      accurate to O(δ² ‖c⃛‖ + ε ‖c‖ / δ) ≈ 1e-10 m/s for a centre that is smooth on the scale
      of a second: good for the filter, but not bit-exact. ``acceleration`` is c̈(t) [m/s²],
      used only by :class:`~hnbf.HigherOrderBarrier`; without it, c̈ is the central difference
      of ċ (or, without ``velocity``, the second difference of c with δ = ε^{1/4} max(1, |t|)).

    Every callable output is checked (a finite vector of the centre's dimension). The
    dimension n is that of c(t0).

    Args:
        center: ``(c0, v)`` or a callable t → c(t), see above.
        radius: radius r ≥ 0 [m].
        velocity: ċ(t) for a callable centre; must be omitted for a pair.
        acceleration: c̈(t) for a callable centre; must be omitted for a pair.
        t0: the time [s] of c₀ for a pair, and where a callable centre is first evaluated.

    Raises:
        InvalidParameterError: if ``center`` is neither a pair of vectors nor a callable,
            ``velocity`` or ``acceleration`` is given with a pair or is not callable, or a
            callable returns a non-finite value.
        DimensionError: if c₀ and v, or the callables' outputs, differ in dimension.

    Example:
        >>> import hnbf
        >>> disk = hnbf.MovingDiskBarrier(([1.0, 0.0], [-0.2, 0.0]), 0.3)
        >>> round(disk.time_derivative([0.0, 0.0], 0.0), 6)  # −2 (x − c)ᵀ v
        -0.4
    """

    __slots__ = ("_acceleration", "_center", "_constant", "_dim", "_radius", "_velocity")

    def __init__(
        self,
        center: CenterFunction | tuple[ArrayLike, ArrayLike] | Sequence[ArrayLike],
        radius: float,
        *,
        velocity: CenterFunction | None = None,
        acceleration: CenterFunction | None = None,
        t0: float = 0.0,
    ) -> None:
        self._radius = as_scalar(radius, "radius", nonnegative=True)
        start = as_scalar(t0, "t0")
        self._constant: tuple[FloatArray, FloatArray, float] | None = None
        self._center: CenterFunction | None = None
        self._velocity: CenterFunction | None = None
        self._acceleration: CenterFunction | None = None
        if callable(center):
            for label, function in (("velocity", velocity), ("acceleration", acceleration)):
                if function is not None and not callable(function):
                    raise InvalidParameterError(
                        f"{label}: got {function!r}, expected a callable t → R^n or None"
                    )
            self._center, self._velocity, self._acceleration = center, velocity, acceleration
            self._dim = -1
            self._dim = int(self._call(center, start, "center").shape[0])
            return
        if velocity is not None or acceleration is not None:
            raise InvalidParameterError(
                "velocity, acceleration: got a callable with a constant-velocity pair (c0, v), "
                "expected them only with a callable center"
            )
        try:
            c0_raw, v_raw = center
        except (TypeError, ValueError) as error:
            raise InvalidParameterError(
                f"center: got {center!r}, expected a pair (c0 [m], v [m/s]) or a callable t → c(t)"
            ) from error
        c0 = as_vector(c0_raw, "center c0")
        v = as_vector(v_raw, "center velocity v")
        if c0.shape != v.shape:
            raise DimensionError(
                f"center: got c0 of shape {c0.shape} and v of shape {v.shape}, expected the same"
            )
        self._constant = (_frozen(c0), _frozen(v), start)
        self._dim = int(c0.shape[0])

    def _call(self, function: CenterFunction, t: float, what: str) -> FloatArray:
        value = np.asarray(function(t), dtype=np.float64).reshape(-1)
        if (self._dim >= 0 and value.shape != (self._dim,)) or not np.isfinite(value).all():
            expected = f"({self._dim},)" if self._dim >= 0 else "(n,)"
            raise InvalidParameterError(
                f"MovingDiskBarrier: {what}({t!r}) returned {value}, expected a finite array of "
                f"shape {expected}"
            )
        return value

    @property
    def dim(self) -> int:
        return self._dim

    @property
    def radius(self) -> float:
        """Radius r [m]."""
        return self._radius

    def center(self, t: float = 0.0) -> FloatArray:
        """c(t) [m], shape (n,)."""
        time = as_scalar(t, "t")
        if self._constant is not None:
            c0, v, t0 = self._constant
            return c0 + v * (time - t0)
        assert self._center is not None
        return self._call(self._center, time, "center")

    @property
    def constant_velocity(self) -> FloatArray | None:
        """v [m/s] of a constant-velocity centre ``(c0, v)``, or None for a callable centre."""
        return None if self._constant is None else self._constant[1].copy()

    def velocity(self, t: float = 0.0) -> FloatArray:
        """ċ(t) [m/s]: exact for a pair or a given ``velocity``, else a central difference."""
        time = as_scalar(t, "t")
        if self._constant is not None:
            velocity: FloatArray = self._constant[1].copy()
            return velocity
        if self._velocity is not None:
            return self._call(self._velocity, time, "velocity")
        step = HESSIAN_STEP * max(1.0, abs(time))
        return (self.center(time + step) - self.center(time - step)) / (2.0 * step)

    def acceleration(self, t: float = 0.0) -> FloatArray:
        """c̈(t) [m/s²]: 0 for a pair, the given ``acceleration``, else a central difference."""
        time = as_scalar(t, "t")
        if self._constant is not None:
            return np.zeros(self._dim)
        if self._acceleration is not None:
            return self._call(self._acceleration, time, "acceleration")
        step = HESSIAN_STEP * max(1.0, abs(time))
        if self._velocity is not None:
            return (self.velocity(time + step) - self.velocity(time - step)) / (2.0 * step)
        step = _SECOND_STEP * max(1.0, abs(time))  # a second difference of c
        second = self.center(time + step) - 2.0 * self.center(time) + self.center(time - step)
        return second / (step * step)

    def _value(self, x: FloatArray, t: float) -> float:
        delta = x - self.center(t)
        return float(delta @ delta) - self._radius * self._radius

    def _gradient(self, x: FloatArray, t: float) -> FloatArray:
        return 2.0 * (x - self.center(t))

    def _time_derivative(self, x: FloatArray, t: float) -> float:
        return -2.0 * float((x - self.center(t)) @ self.velocity(t))

    def _hessian(self, x: FloatArray, t: float) -> FloatArray:
        return 2.0 * np.eye(self._dim)

    def _time_gradient(self, x: FloatArray, t: float) -> FloatArray:
        return -2.0 * self.velocity(t)

    def _time_curvature(self, x: FloatArray, t: float) -> float:
        velocity = self.velocity(t)
        delta = x - self.center(t)
        return 2.0 * float(velocity @ velocity) - 2.0 * float(delta @ self.acceleration(t))

    def __repr__(self) -> str:
        if self._constant is not None:
            c0, v, t0 = self._constant
            motion = f"c0={c0.tolist()}, v={v.tolist()}" + (f", t0={t0:g}" if t0 else "")
        else:
            motion = f"center={getattr(self._center, '__name__', 'c')}(t)"
        return f"MovingDiskBarrier({motion}, radius={self._radius:g})"


class MovingPointSetBarrier(Barrier):
    """Avoid points that move at constant velocity: h(x, t) = min_i ‖x − m_i(t)‖² − r².

    m_i(t) = m_i + v_i (t − t0): the moving version of :class:`~hnbf.PointSetBarrier`, with the
    same almost-active rule (each point a component tested against the root's value) and the
    same leaf paths. Each almost-active point gives the row

        (h_i, 2 (x − m_i(t)), −2 (x − m_i(t))ᵀ v_i).

    An empty set (K = 0) is +∞ and has no rows.

    Args:
        points: (K, n) positions m_i at ``t0`` [m].
        velocities: (K, n) velocities v_i [m/s].
        radius: safe distance r ≥ 0 [m].
        t0: the time of ``points`` [s].

    Raises:
        DimensionError: if the arrays are not (K, n) of the same shape.
        InvalidParameterError: if an entry is not finite or r < 0.
    """

    __slots__ = ("_points", "_radius", "_t0", "_velocities")

    def __init__(
        self, points: ArrayLike, velocities: ArrayLike, radius: float, t0: float = 0.0
    ) -> None:
        array = np.asarray(points, dtype=np.float64)
        speeds = np.asarray(velocities, dtype=np.float64)
        if array.ndim == 2 and array.shape[0] == 0 and array.shape[1] >= 1:
            self._points = _frozen(array)
        else:
            self._points = _frozen(as_matrix(array, "points", (None, None)))
        if self._points.shape[1] < 1:
            raise DimensionError(
                f"points: got shape {self._points.shape}, expected (K, n) with n ≥ 1"
            )
        if speeds.shape != self._points.shape:
            raise DimensionError(
                f"velocities: got shape {speeds.shape}, expected the points' {self._points.shape}"
            )
        if self._points.shape[0]:
            speeds = as_matrix(speeds, "velocities", self._points.shape)
        self._velocities = _frozen(speeds)
        self._radius = as_scalar(radius, "radius", nonnegative=True)
        self._t0 = as_scalar(t0, "t0")

    @property
    def points(self) -> FloatArray:
        """The (K, n) positions m_i at t0 [m] (read-only)."""
        return self._points

    @property
    def velocities(self) -> FloatArray:
        """The (K, n) velocities v_i [m/s] (read-only)."""
        return self._velocities

    @property
    def radius(self) -> float:
        """Safe distance r [m]."""
        return self._radius

    @property
    def t0(self) -> float:
        """The time of :attr:`points` [s]."""
        return self._t0

    @property
    def dim(self) -> int:
        return int(self._points.shape[1])

    @property
    def component_hessian(self) -> FloatArray:
        """∇²h_i = 2 I, shape (n, n), the same for every point."""
        return 2.0 * np.eye(self.dim)

    def __len__(self) -> int:
        return int(self._points.shape[0])

    def points_at(self, t: float) -> FloatArray:
        """m_i(t) = m_i + v_i (t − t0), shape (K, n) [m]."""
        moved: FloatArray = self._points + self._velocities * (as_scalar(t, "t") - self._t0)
        return moved

    def component_values(self, x: ArrayLike, t: float = 0.0) -> FloatArray:
        """All h_i(x, t) = ‖x − m_i(t)‖² − r², shape (K,)."""
        return self._components(as_vector(x, "x", self.dim), as_scalar(t, "t"))[1]

    def _components(self, x: FloatArray, t: float) -> tuple[FloatArray, FloatArray]:
        delta = x - (self._points + self._velocities * (t - self._t0))
        squared: FloatArray = np.einsum("ij,ij->i", delta, delta)
        return delta, squared - self._radius * self._radius

    def _value(self, x: FloatArray, t: float) -> float:
        if self._points.shape[0] == 0:
            return math.inf
        return float(self._components(x, t)[1].min())

    def _collect(
        self, x: FloatArray, t: float, eps: float, sign: float, path: LeafPath, rows: RowCollector
    ) -> float:
        if self._points.shape[0] == 0:
            return math.inf
        delta, values = self._components(x, t)
        value = float(values.min())
        # The rule of PointSetBarrier._collect: |s·h_i − h_root| ≤ ε as |h_i − s·h_root| ≤ ε.
        root = rows.root
        center = value if root is None else sign * root
        if value - center >= -eps:
            index = np.flatnonzero(values - center <= eps)
        else:
            index = np.flatnonzero(np.abs(values - center) <= eps)
        kept = delta[index]
        rows.add(
            sign * values[index],
            sign * 2.0 * kept,
            sign * -2.0 * np.einsum("ij,ij->i", kept, self._velocities[index]),
            [(*path, int(i)) for i in index],
        )
        return value

    def __repr__(self) -> str:
        count = self._points.shape[0]
        return (
            f"MovingPointSetBarrier({count} points in R^{self.dim}, radius={self._radius:g}, "
            f"t0={self._t0:g})"
        )
