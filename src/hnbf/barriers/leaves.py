"""Smooth leaves of the barrier algebra: disks, half-spaces, user functions, point sets."""

from __future__ import annotations

import inspect
import math
from collections.abc import Callable
from typing import Any

import numpy as np

from hnbf._typing import ArrayLike, FloatArray
from hnbf._validation import as_integer, as_matrix, as_scalar, as_vector
from hnbf.barriers.active_set import LeafPath, RowCollector
from hnbf.barriers.base import Barrier
from hnbf.errors import InvalidParameterError

HESSIAN_STEP = float(np.finfo(np.float64).eps ** (1.0 / 3.0))
"""Relative step ε^{1/3} ≈ 6.1e-6 of the finite-difference Hessians (scaled by max(1, |x_i|))."""


def difference_jacobian(function: Callable[[FloatArray], ArrayLike], x: FloatArray) -> FloatArray:
    """∂F/∂x (k, n) of a vector function F by central differences: column i is
    (F(x + δ_i e_i) − F(x − δ_i e_i)) / (2 δ_i) with δ_i = ε^{1/3} max(1, |x_i|).

    The error is O(δ²) (truncation) + O(ε ‖F‖ / δ) (rounding), about 1e-10 relative for
    functions whose third derivatives are of the order of their first.
    """
    n = x.shape[0]
    columns: list[FloatArray] = []
    for i in range(n):
        step = HESSIAN_STEP * max(1.0, abs(float(x[i])))
        forward, backward = x.copy(), x.copy()
        forward[i] += step
        backward[i] -= step
        difference = np.asarray(function(forward), dtype=np.float64).reshape(-1)
        difference = difference - np.asarray(function(backward), dtype=np.float64).reshape(-1)
        columns.append(difference / (2.0 * step))
    jacobian: FloatArray = np.column_stack(columns)
    return jacobian


def difference_hessian(
    gradient: Callable[[FloatArray, float], ArrayLike], x: FloatArray, t: float
) -> FloatArray:
    """∇²h(x, t) by central differences of ∇h (:func:`difference_jacobian`), symmetrised;
    exact up to rounding for quadratic leaves."""
    columns = difference_jacobian(lambda y: gradient(y, t), x)
    hessian: FloatArray = 0.5 * (columns + columns.T)
    return hessian


def _frozen(array: FloatArray) -> FloatArray:
    array = np.array(array, dtype=np.float64)
    array.setflags(write=False)
    return array


class SmoothLeaf(Barrier):
    """A continuously differentiable leaf h(x, t): a single row in the almost-active set."""

    __slots__ = ()

    def _gradient(self, x: FloatArray, t: float) -> FloatArray:
        raise NotImplementedError

    def _time_derivative(self, x: FloatArray, t: float) -> float:
        return 0.0

    def _hessian(self, x: FloatArray, t: float) -> FloatArray:
        # Central differences of the gradient; leaves with a closed form override this.
        return difference_hessian(self._gradient, x, t)

    def _time_gradient(self, x: FloatArray, t: float) -> FloatArray:
        # ∇_x ∂h/∂t: zero for a time-invariant leaf.
        return np.zeros(x.shape[0])

    def _time_curvature(self, x: FloatArray, t: float) -> float:
        # ∂²h/∂t²: zero for a time-invariant leaf.
        return 0.0

    def hessian(self, x: ArrayLike, t: float = 0.0) -> FloatArray:
        """∇²_x h(x, t), shape (n, n) [units of h per unit of x²].

        Analytic for disks, half-spaces and moving disks; by default (a leaf of its own)
        central differences of the gradient, see :func:`difference_hessian`. Used by
        :class:`~hnbf.HigherOrderBarrier`.
        """
        return self._hessian(as_vector(x, "x", self.dim), as_scalar(t, "t"))

    def gradient(self, x: ArrayLike, t: float = 0.0) -> FloatArray:
        """∇_x h(x, t), shape (n,)."""
        return self._gradient(as_vector(x, "x", self.dim), as_scalar(t, "t"))

    def time_derivative(self, x: ArrayLike, t: float = 0.0) -> float:
        """∂h/∂t(x, t) [1/s in the units of h]; 0 for time-invariant leaves."""
        return self._time_derivative(as_vector(x, "x", self.dim), as_scalar(t, "t"))

    def _collect(
        self, x: FloatArray, t: float, eps: float, sign: float, path: LeafPath, rows: RowCollector
    ) -> float:
        # Called only when kept (the parent tested |s·h − h_root| ≤ ε): one row.
        value = self._value(x, t)
        rows.add_row(
            sign * value, sign * self._gradient(x, t), sign * self._time_derivative(x, t), path
        )
        return value


class DiskBarrier(SmoothLeaf):
    """Stay outside a disk (ball): h(x) = ‖x − c‖² − r², eq. (9).

    Args:
        center: centre c, shape (n,).
        radius: radius r ≥ 0 [m].
    """

    __slots__ = ("_center", "_radius")

    def __init__(self, center: ArrayLike, radius: float) -> None:
        self._center = _frozen(as_vector(center, "center"))
        self._radius = as_scalar(radius, "radius", nonnegative=True)

    @property
    def center(self) -> FloatArray:
        """Centre c."""
        return self._center

    @property
    def radius(self) -> float:
        """Radius r [m]."""
        return self._radius

    @property
    def dim(self) -> int:
        return int(self._center.shape[0])

    def _value(self, x: FloatArray, t: float) -> float:
        delta = x - self._center
        return float(delta @ delta) - self._radius * self._radius  # inf, never OverflowError

    def _gradient(self, x: FloatArray, t: float) -> FloatArray:
        return 2.0 * (x - self._center)

    def _hessian(self, x: FloatArray, t: float) -> FloatArray:
        return 2.0 * np.eye(x.shape[0])

    def __repr__(self) -> str:
        return f"DiskBarrier(center={self._center.tolist()}, radius={self._radius:g})"


class HalfSpaceBarrier(SmoothLeaf):
    """Stay in a half-space: h(x) = nᵀx − offset.

    Args:
        normal: non-zero normal n, shape (n,), pointing into the safe side.
        offset: offset b, so the boundary is nᵀx = b.
    """

    __slots__ = ("_normal", "_offset")

    def __init__(self, normal: ArrayLike, offset: float) -> None:
        self._normal = _frozen(as_vector(normal, "normal"))
        if not np.any(self._normal):
            raise InvalidParameterError(
                f"normal: got the zero vector {self._normal.tolist()}, expected a non-zero normal"
            )
        self._offset = as_scalar(offset, "offset")

    @property
    def normal(self) -> FloatArray:
        """Normal n."""
        return self._normal

    @property
    def offset(self) -> float:
        """Offset b."""
        return self._offset

    @property
    def dim(self) -> int:
        return int(self._normal.shape[0])

    def _value(self, x: FloatArray, t: float) -> float:
        return float(self._normal @ x) - self._offset

    def _gradient(self, x: FloatArray, t: float) -> FloatArray:
        gradient: FloatArray = self._normal.copy()
        return gradient

    def _hessian(self, x: FloatArray, t: float) -> FloatArray:
        return np.zeros((x.shape[0], x.shape[0]))

    def __repr__(self) -> str:
        return f"HalfSpaceBarrier(normal={self._normal.tolist()}, offset={self._offset:g})"


def _time_parameter(function: Callable[..., Any]) -> str:
    """How a user callable can take t: ``"required"``, ``"optional"`` or ``"none"``.

    ``"required"``: a second positional parameter without a default, ``*args``, or no
    signature to read (builtins: assumed (x, t)). ``"optional"``: a second positional
    parameter with a default, such as ``def h(x, r=0.5)``, which is not taken for t unless
    the barrier is declared time-varying. ``"none"``: the callable takes x only.
    """
    try:
        parameters = inspect.signature(function).parameters.values()
    except (TypeError, ValueError):  # builtins without a signature: assume (x, t)
        return "required"
    if any(p.kind is inspect.Parameter.VAR_POSITIONAL for p in parameters):
        return "required"
    positional = [
        p
        for p in parameters
        if p.kind in (inspect.Parameter.POSITIONAL_ONLY, inspect.Parameter.POSITIONAL_OR_KEYWORD)
    ]
    if len(positional) < 2:
        return "none"
    return "required" if positional[1].default is inspect.Parameter.empty else "optional"


class SmoothBarrier(SmoothLeaf):
    """A user-supplied continuously differentiable barrier h(x, t).

    The callables may take ``(x, t)`` or just ``(x)`` (read once from their signature).
    The barrier is time-varying when ``time_varying=True``, or, when ``time_varying`` is
    ``None``, when ``value`` has a second positional parameter without a default (or
    ``*args``). A second parameter with a default is not time: ``def h(x, r=0.5)`` is
    evaluated with r = 0.5 (hnbf 0.1.0 passed t in as r). Of a time-varying barrier, every
    callable that takes a second positional argument is passed t [s]; of a time-invariant
    one, only those whose second parameter has no default.

    Their outputs are checked on every call: a non-finite value or a gradient of the wrong
    shape raises instead of reaching the QP. Whether the gradient and ∂h/∂t agree with the
    value is not checked here; :func:`hnbf.check_barrier` compares them with finite
    differences (a time-varying barrier without ``time_derivative`` fails it).

    Args:
        value: h(x, t) → float.
        gradient: ∇_x h(x, t) → array of shape (n,).
        dim: state dimension n.
        time_derivative: ∂h/∂t(x, t) → float [units of h per s]; omitted means ∂h/∂t = 0.
        name: label used in ``repr`` and error messages.
        time_varying: ``True``: h depends on t and ``value`` is called as value(x, t);
            ``False``: it does not, and ``value`` is called as value(x); ``None``: read
            from ``value``'s signature as above.
        hessian: ∇²_x h(x, t) → array of shape (n, n), used only by
            :class:`~hnbf.HigherOrderBarrier`; omitted means central differences of
            ``gradient`` (:func:`difference_hessian`). The mixed derivative ∇_x ∂h/∂t and
            ∂²h/∂t² of a time-varying barrier are central differences in t of ``gradient``
            and ``time_derivative`` (step ε^{1/3} max(1, |t|)).

    Raises:
        InvalidParameterError: if a callable is not callable, ``dim`` < 1, ``time_varying``
            is not a bool or None, or it contradicts ``value``'s signature (``True`` for a
            value(x), ``False`` for a value that needs t, or ``False`` with a
            ``time_derivative``).
    """

    __slots__ = (
        "_dim",
        "_gradient_fn",
        "_hessian_fn",
        "_name",
        "_time_derivative_fn",
        "_time_varying",
        "_value_fn",
    )

    def __init__(
        self,
        value: Callable[..., float],
        gradient: Callable[..., ArrayLike],
        dim: int,
        time_derivative: Callable[..., float] | None = None,
        name: str | None = None,
        time_varying: bool | None = None,
        hessian: Callable[..., ArrayLike] | None = None,
    ) -> None:
        for label, function in (("value", value), ("gradient", gradient)):
            if not callable(function):
                raise InvalidParameterError(f"{label}: got {function!r}, expected a callable")
        if time_derivative is not None and not callable(time_derivative):
            raise InvalidParameterError(
                f"time_derivative: got {time_derivative!r}, expected a callable or None"
            )
        self._dim = as_integer(dim, "dim", minimum=1)
        self._name = name if name is not None else getattr(value, "__name__", "h")
        self._time_varying = self._resolve_time_varying(value, time_varying, time_derivative)
        self._value_fn = self._with_time(value)
        self._gradient_fn = self._with_time(gradient)
        self._time_derivative_fn = (
            None if time_derivative is None else self._with_time(time_derivative)
        )
        if hessian is not None and not callable(hessian):
            raise InvalidParameterError(f"hessian: got {hessian!r}, expected a callable or None")
        self._hessian_fn = None if hessian is None else self._with_time(hessian)

    def _resolve_time_varying(
        self,
        value: Callable[..., Any],
        time_varying: bool | None,
        time_derivative: Callable[..., Any] | None,
    ) -> bool:
        if time_varying is not None and not isinstance(time_varying, (bool, np.bool_)):
            raise InvalidParameterError(
                f"time_varying: got {time_varying!r}, expected True, False or None"
            )
        takes = _time_parameter(value)
        if time_varying is None:
            return takes == "required"
        if time_varying and takes == "none":
            raise InvalidParameterError(
                f"time_varying: got True for SmoothBarrier {self._name!r}, whose value takes x "
                "only; expected a value(x, t), or time_varying=False"
            )
        if not time_varying and takes == "required":
            raise InvalidParameterError(
                f"time_varying: got False for SmoothBarrier {self._name!r}, whose value needs "
                "a second argument; expected a value(x), or time_varying=True"
            )
        if not time_varying and time_derivative is not None:
            raise InvalidParameterError(
                f"time_derivative: got {time_derivative!r} with time_varying=False, expected "
                "None (a time-invariant barrier has ∂h/∂t = 0)"
            )
        return bool(time_varying)

    def _with_time(self, function: Callable[..., Any]) -> Callable[[FloatArray, float], Any]:
        takes = _time_parameter(function)
        if takes == "required" or (takes == "optional" and self._time_varying):
            return function
        return lambda x, t: function(x)

    @property
    def gradient_function(self) -> Callable[[FloatArray, float], Any]:
        """The gradient callable as this barrier calls it, (x, t) → ∇h (unchecked; the
        compiled plan of a filter checks the stacked gradients of all such leaves at once)."""
        return self._gradient_fn

    @property
    def time_derivative_function(self) -> Callable[[FloatArray, float], Any] | None:
        """The ∂h/∂t callable as this barrier calls it, or None when ∂h/∂t = 0."""
        return self._time_derivative_fn

    @property
    def time_varying(self) -> bool:
        """Whether h depends on t (``value`` is called with t), see the class docstring."""
        return self._time_varying

    @property
    def dim(self) -> int:
        return self._dim

    @property
    def name(self) -> str:
        """Label of this barrier."""
        return self._name

    def _scalar(self, what: str, number: Any) -> float:
        try:
            result = float(number)
        except (TypeError, ValueError) as error:
            raise InvalidParameterError(
                f"SmoothBarrier {self._name!r}: {what} returned {number!r}, expected a real number"
            ) from error
        if not math.isfinite(result):
            raise InvalidParameterError(
                f"SmoothBarrier {self._name!r}: {what} returned {result}, expected a finite number"
            )
        return result

    def _value(self, x: FloatArray, t: float) -> float:
        return self._scalar("value", self._value_fn(x, t))

    def _gradient(self, x: FloatArray, t: float) -> FloatArray:
        gradient = np.asarray(self._gradient_fn(x, t), dtype=np.float64).reshape(-1)
        if gradient.shape != (self._dim,) or not np.isfinite(gradient).all():
            raise InvalidParameterError(
                f"SmoothBarrier {self._name!r}: gradient returned {gradient}, "
                f"expected a finite array of shape ({self._dim},)"
            )
        return gradient

    def _time_derivative(self, x: FloatArray, t: float) -> float:
        if self._time_derivative_fn is None:
            return 0.0
        return self._scalar("time_derivative", self._time_derivative_fn(x, t))

    def _hessian(self, x: FloatArray, t: float) -> FloatArray:
        if self._hessian_fn is None:
            return difference_hessian(self._gradient, x, t)
        hessian = np.asarray(self._hessian_fn(x, t), dtype=np.float64)
        if hessian.shape != (self._dim, self._dim) or not np.isfinite(hessian).all():
            raise InvalidParameterError(
                f"SmoothBarrier {self._name!r}: hessian returned {hessian}, "
                f"expected a finite array of shape ({self._dim}, {self._dim})"
            )
        return hessian

    def _time_step(self, t: float) -> float:
        return HESSIAN_STEP * max(1.0, abs(t))

    def _time_gradient(self, x: FloatArray, t: float) -> FloatArray:
        if self._time_derivative_fn is None:
            return np.zeros(self._dim)
        step = self._time_step(t)
        difference = self._gradient(x, t + step) - self._gradient(x, t - step)
        return difference / (2.0 * step)

    def _time_curvature(self, x: FloatArray, t: float) -> float:
        if self._time_derivative_fn is None:
            return 0.0
        step = self._time_step(t)
        difference = self._time_derivative(x, t + step) - self._time_derivative(x, t - step)
        return difference / (2.0 * step)

    def __repr__(self) -> str:
        timed = ", time-varying" if self._time_varying or self._time_derivative_fn else ""
        return f"SmoothBarrier({self._name!r}, dim={self._dim}{timed})"


class PointSetBarrier(Barrier):
    """Avoid every point of a set: h(x) = min_i ‖x − m_i‖² − r², the h^k of Sec. III-B.

    Equal in value and almost-active set to ``all_of(DiskBarrier(m_i, r) for m_i in points)``,
    but fully vectorised: one pass over the (N, n) array computes all h_i, the minimum and
    I_ε = {i : h_i − h ≤ ε} (inside a tree, each point is a component tested against the
    root's value: |s h_i − h_root| ≤ ε, see :meth:`Barrier.almost_active`). Each almost-active
    point gives the row (h_i, 2(x − m_i), 0), and its leaf path ends with the point index i.

    An empty set (N = 0) is allowed: the minimum over no points is +∞ (no constraint), and the
    almost-active set is empty.

    Args:
        points: (N, n) points m_i to avoid.
        radius: safe distance r ≥ 0 [m] (the d of eq. (9)).
    """

    __slots__ = ("_points", "_radius")

    def __init__(self, points: ArrayLike, radius: float) -> None:
        array = np.asarray(points, dtype=np.float64)
        if array.ndim == 2 and array.shape[0] == 0:
            self._points = _frozen(array)
        else:
            self._points = _frozen(as_matrix(array, "points", (None, None)))
        if self._points.shape[1] < 1:
            raise InvalidParameterError(
                f"points: got shape {self._points.shape}, expected (N, n) with n ≥ 1"
            )
        self._radius = as_scalar(radius, "radius", nonnegative=True)

    @property
    def points(self) -> FloatArray:
        """The (N, n) points m_i (read-only)."""
        return self._points

    @property
    def radius(self) -> float:
        """Safe distance r [m]."""
        return self._radius

    @property
    def dim(self) -> int:
        return int(self._points.shape[1])

    def __len__(self) -> int:
        return int(self._points.shape[0])

    @property
    def component_hessian(self) -> FloatArray:
        """∇²h_i = 2 I, shape (n, n), the same for every point (used by
        :class:`~hnbf.HigherOrderBarrier`)."""
        return 2.0 * np.eye(self.dim)

    def component_values(self, x: ArrayLike) -> FloatArray:
        """All h_i(x) = ‖x − m_i‖² − r², shape (N,)."""
        return self._components(as_vector(x, "x", self.dim))

    def _components(self, x: FloatArray) -> FloatArray:
        delta = x - self._points
        squared: FloatArray = np.einsum("ij,ij->i", delta, delta)
        return squared - self._radius * self._radius  # inf, never OverflowError

    def _value(self, x: FloatArray, t: float) -> float:
        if self._points.shape[0] == 0:
            return math.inf
        return float(self._components(x).min())

    def _collect(
        self, x: FloatArray, t: float, eps: float, sign: float, path: LeafPath, rows: RowCollector
    ) -> float:
        if self._points.shape[0] == 0:
            return math.inf
        values = self._components(x)
        value = float(values.min())
        # Point i is kept when |s·h_i − h_root| ≤ ε, computed as |h_i − c| with c = s·h_root
        # (the same float, s = ±1). This node was kept, |h − c| ≤ ε with h = min_i h_i, so
        # every h_i − c ≥ h − c ≥ −ε (rounding is monotone) and one comparison suffices.
        root = rows.root
        center = value if root is None else sign * root
        if value - center >= -eps:
            index = np.flatnonzero(values - center <= eps)
        else:  # not reached from a kept parent (a direct call): the two-sided test
            index = np.flatnonzero(np.abs(values - center) <= eps)
        rows.add(
            sign * values[index],
            sign * 2.0 * (x - self._points[index]),
            np.zeros(index.shape[0]),
            [(*path, int(i)) for i in index],
        )
        return value

    def __repr__(self) -> str:
        count = self._points.shape[0]
        return f"PointSetBarrier({count} points in R^{self.dim}, radius={self._radius:g})"
