"""Smooth leaves of the barrier algebra: disks, half-spaces, user functions, point sets and
pairwise separations."""

from __future__ import annotations

import inspect
import math
from collections.abc import Callable
from typing import Any, cast

import numpy as np
import numpy.typing as npt

from hnbf._typing import ArrayLike, FloatArray
from hnbf._validation import as_integer, as_matrix, as_scalar, as_vector
from hnbf.core.barriers.active_set import LeafPath, RowCollector
from hnbf.core.barriers.base import Barrier
from hnbf.errors import DimensionError, InvalidParameterError

IntArray = npt.NDArray[np.intp]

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


def _frozen_indices(array: IntArray) -> IntArray:
    array = np.array(array, dtype=np.intp)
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


def resolve_time_varying(
    leaf: str,
    word: str,
    value: Callable[..., Any],
    time_varying: bool | None,
    derivative_name: str,
    derivative: Callable[..., Any] | None,
) -> bool:
    """Whether a user leaf is time-varying: ``time_varying`` checked against the signature of
    its ``value`` function (``word``: "value" or "values"), None for what the signature says.

    Raises:
        InvalidParameterError: for a flag the signature contradicts, or a time derivative
            (``derivative_name``) of a time-invariant leaf (``leaf`` names it).
    """
    if time_varying is not None and not isinstance(time_varying, (bool, np.bool_)):
        raise InvalidParameterError(
            f"time_varying: got {time_varying!r}, expected True, False or None"
        )
    takes = _time_parameter(value)
    if time_varying is None:
        return takes == "required"
    plural = word.endswith("s")  # "values take", "value takes"
    if time_varying and takes == "none":
        raise InvalidParameterError(
            f"time_varying: got True for {leaf}, whose {word} take{'' if plural else 's'} x "
            f"only; expected a {word}(x, t), or time_varying=False"
        )
    if not time_varying and takes == "required":
        raise InvalidParameterError(
            f"time_varying: got False for {leaf}, whose {word} need{'' if plural else 's'} a "
            f"second argument; expected a {word}(x), or time_varying=True"
        )
    if not time_varying and derivative is not None:
        raise InvalidParameterError(
            f"{derivative_name}: got {derivative!r} with time_varying=False, expected "
            "None (a time-invariant barrier has ∂h/∂t = 0)"
        )
    return bool(time_varying)


def with_time(
    function: Callable[..., Any], time_varying: bool
) -> Callable[[FloatArray, float], Any]:
    """``function`` as f(x, t): itself where it takes t, else one that drops t."""
    takes = _time_parameter(function)
    if takes == "required" or (takes == "optional" and time_varying):
        return function
    return lambda x, t: function(x)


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
        hessian_bound: H ≥ ‖∇²_x h(x)‖ (spectral norm) for every x [units of h per unit of x²],
            or None. A filter with ``control_period`` needs it to bound how far h can bend
            during a held command (:mod:`hnbf.core.sampled`); it is not checked here.

    Raises:
        InvalidParameterError: if a callable is not callable, ``dim`` < 1, ``time_varying``
            is not a bool or None, or it contradicts ``value``'s signature (``True`` for a
            value(x), ``False`` for a value that needs t, or ``False`` with a
            ``time_derivative``).
    """

    __slots__ = (
        "_dim",
        "_gradient_fn",
        "_hessian_bound",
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
        hessian_bound: float | None = None,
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
        self._time_varying = resolve_time_varying(
            f"SmoothBarrier {self._name!r}", "value", value, time_varying, "time_derivative",
            time_derivative,
        )  # fmt: skip
        self._value_fn = self._with_time(value)
        self._gradient_fn = self._with_time(gradient)
        self._time_derivative_fn = (
            None if time_derivative is None else self._with_time(time_derivative)
        )
        if hessian is not None and not callable(hessian):
            raise InvalidParameterError(f"hessian: got {hessian!r}, expected a callable or None")
        self._hessian_fn = None if hessian is None else self._with_time(hessian)
        self._hessian_bound = (
            None
            if hessian_bound is None
            else as_scalar(hessian_bound, "hessian_bound", nonnegative=True)
        )
        if self._hessian_bound is not None and not math.isfinite(self._hessian_bound):
            raise InvalidParameterError(
                f"hessian_bound: got {hessian_bound!r}, expected a finite H ≥ 0 or None"
            )

    @property
    def hessian_bound(self) -> float | None:
        """H ≥ ‖∇²h(x)‖ for every x, as given, or None."""
        return self._hessian_bound

    def _with_time(self, function: Callable[..., Any]) -> Callable[[FloatArray, float], Any]:
        return with_time(function, self._time_varying)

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


def _indices(value: ArrayLike, name: str, width: int) -> IntArray:
    """``value`` as an (M, ``width``) array of non-negative integers (an empty one: (0, width))."""
    array = np.asarray(value)
    if array.size == 0:
        return np.zeros((0, width), dtype=np.intp)
    if array.dtype.kind not in "iu":
        raise InvalidParameterError(
            f"{name}: got an array of dtype {array.dtype}, expected integer indices"
        )
    if array.ndim != 2 or array.shape[1] != width:
        rows = "P" if name == "pairs" else "N"
        raise DimensionError(f"{name}: got shape {array.shape}, expected shape ({rows}, {width})")
    if int(array.min()) < 0:
        raise InvalidParameterError(
            f"{name}: got the negative index {int(array.min())}, expected indices ≥ 0"
        )
    return array.astype(np.intp)


def pair_gradients(scaled: FloatArray, first: IntArray, second: IntArray, dim: int) -> FloatArray:
    """Rows (k, n) that hold ``scaled`` (k, p) in the columns ``first`` (k, p) and −``scaled``
    in the columns ``second``, zeros elsewhere: ∇h_ij = 2(p_i − p_j) in p_i's columns and
    −2(p_i − p_j) in p_j's (the columns of a row are distinct)."""
    gradients = np.zeros((scaled.shape[0], dim))
    rows = np.arange(scaled.shape[0])[:, None]
    gradients[rows, first] = scaled
    gradients[rows, second] = -scaled
    return gradients


def _point_columns(points: int | ArrayLike, point_dim: int | None) -> IntArray:
    """The (N, p) state indices of the points of a :class:`PairwiseSeparationBarrier`."""
    if isinstance(points, (bool, np.bool_)):
        raise InvalidParameterError(
            f"points: got {points!r}, expected a count N ≥ 1 or an (N, p) integer array"
        )
    if isinstance(points, (int, np.integer)):
        count = as_integer(int(points), "points", minimum=1)
        width = 2 if point_dim is None else as_integer(point_dim, "point_dim", minimum=1)
        return np.arange(count * width, dtype=np.intp).reshape(count, width)
    array = np.asarray(points)
    if array.ndim != 2 or array.shape[0] < 1 or array.shape[1] < 1:
        raise DimensionError(
            f"points: got shape {array.shape}, expected a count N ≥ 1 or an (N, p) integer "
            "array of state indices with N, p ≥ 1"
        )
    columns = _indices(array, "points", array.shape[1])
    if point_dim is not None and point_dim != columns.shape[1]:
        raise InvalidParameterError(
            f"point_dim: got {point_dim!r} with an index array of width {columns.shape[1]}, "
            "expected it omitted or equal to the width"
        )
    if np.unique(columns).shape[0] != columns.size:
        raise InvalidParameterError(
            f"points: got the state indices {columns.tolist()}, which repeat an index; "
            "expected each state index in at most one point coordinate"
        )
    return columns


def _pair_indices(pairs: ArrayLike | None, count: int) -> IntArray:
    """The (P, 2) pairs of point indices: all i < j, or ``pairs`` checked."""
    if pairs is None:
        return np.column_stack(np.triu_indices(count, 1)).astype(np.intp)
    chosen = _indices(pairs, "pairs", 2)
    if chosen.shape[0] and int(chosen.max()) >= count:
        raise InvalidParameterError(
            f"pairs: got the point index {int(chosen.max())}, expected indices below the "
            f"number of points N = {count}"
        )
    same = np.flatnonzero(chosen[:, 0] == chosen[:, 1])
    if same.shape[0]:
        raise InvalidParameterError(
            f"pairs: got the pair {chosen[same[0]].tolist()} (row {int(same[0])}), expected "
            "two different points i ≠ j"
        )
    return chosen


def _pair_distances(distance: float | ArrayLike, size: int) -> FloatArray:
    """The (P,) safe distances d_ij ≥ 0: one for every pair, or one per pair."""
    if np.ndim(distance) == 0:
        scalar = cast(float, distance)
        return np.full(size, as_scalar(scalar, "distance", nonnegative=True))
    distances = as_vector(distance, "distance")
    if distances.shape[0] != size:
        raise DimensionError(
            f"distance: got {distances.shape[0]} distances for {size} pairs, expected one "
            "number for every pair or one per pair, in the order of pairs"
        )
    if (distances < 0.0).any():
        raise InvalidParameterError(
            f"distance: got {distances.tolist()}, expected distances d_ij ≥ 0"
        )
    return distances


class PairwiseSeparationBarrier(Barrier):
    """Keep points apart pairwise: h(x) = min_{(i, j)} ‖p_i − p_j‖² − d_ij² [m²].

    The state stacks N points p_i ∈ R^p (x = (p_1, …, p_N), or any columns of x); every pair
    (i, j) is one smooth component h_ij with ∇h_ij = 2(p_i − p_j) in p_i's columns and
    −2(p_i − p_j) in p_j's, ∂h_ij/∂t = 0. Equal in value and almost-active set to
    ``all_of(SmoothBarrier(h_ij) for (i, j) in pairs)``, and vectorised as
    :class:`PointSetBarrier` is: one gather-subtract-square-sum gives every h_ij, and a
    compiled plan stacks the pairs (:mod:`hnbf.core.barriers.plan`). Each almost-active pair gives
    the row (h_ij, ∇h_ij, 0), and its leaf path ends with the pair's index q in ``pairs``.
    Inside a tree each pair is a component tested against the root's value,
    |s h_ij − h_root| ≤ ε (:meth:`Barrier.almost_active`). No pairs (N = 1, or ``pairs=[]``)
    give h = +∞ and no rows.

    Args:
        points: the number N of points stacked in x, p_i = x[p i : p (i + 1)]; or an (N, p)
            integer array whose row i is the state indices of p_i (each index at most once).
        distance: safe distance d ≥ 0 [m] of every pair, or one d_ij ≥ 0 per pair, shape (P,),
            in the order of ``pairs``.
        point_dim: p, with ``points`` a count (default 2); with an index array it is the
            array's width (giving another raises).
        pairs: (P, 2) integer array of pairs (i, j), i ≠ j, in the order of the components;
            default all i < j in ``np.triu_indices(N, 1)`` order.
        dim: state dimension n (default N·p, or the largest index + 1); more than the
            points use is allowed (the other states are not constrained).

    Raises:
        InvalidParameterError: if N < 1, p < 1, an index is not an integer or is negative, a
            state index is used twice, a pair has i = j or a point ≥ N, or a distance is
            negative or not finite.
        DimensionError: if ``points``, ``pairs`` or the distances have the wrong shape, or
            ``dim`` is too small for the indices.
    """

    __slots__ = ("_columns", "_dim", "_distances", "_first", "_offsets", "_pairs", "_second")

    def __init__(
        self,
        points: int | ArrayLike,
        distance: float | ArrayLike,
        *,
        point_dim: int | None = None,
        pairs: ArrayLike | None = None,
        dim: int | None = None,
    ) -> None:
        columns = _point_columns(points, point_dim)
        count, width = columns.shape
        needed = int(columns.max()) + 1
        self._dim = needed if dim is None else as_integer(dim, "dim", minimum=1)
        if self._dim < needed:
            raise DimensionError(
                f"dim: got {self._dim}, expected at least {needed} (the largest state index "
                "of the points + 1)"
            )
        chosen = _pair_indices(pairs, count)
        size = chosen.shape[0]
        distances = _pair_distances(distance, size)
        self._columns = _frozen_indices(columns)
        self._pairs = _frozen_indices(chosen)
        self._distances = _frozen(distances)
        self._offsets = _frozen(distances * distances)  # d·d: +∞, never OverflowError
        self._first = _frozen_indices(columns[chosen[:, 0]].reshape(size, width))
        self._second = _frozen_indices(columns[chosen[:, 1]].reshape(size, width))

    @property
    def dim(self) -> int:
        return self._dim

    def __len__(self) -> int:
        """Number of pairs P (components)."""
        return int(self._pairs.shape[0])

    @property
    def pairs(self) -> IntArray:
        """The (P, 2) pairs (i, j) of point indices, in component order (read-only)."""
        return self._pairs

    @property
    def distances(self) -> FloatArray:
        """The (P,) safe distances d_ij [m] (read-only)."""
        return self._distances

    @property
    def columns(self) -> IntArray:
        """The (N, p) state indices of the points: p_i = x[columns[i]] (read-only)."""
        return self._columns

    @property
    def point_dim(self) -> int:
        """Dimension p of each point."""
        return int(self._columns.shape[1])

    @property
    def pair_columns(self) -> tuple[IntArray, IntArray]:
        """The (P, p) state indices of the first and of the second point of every pair."""
        return self._first, self._second

    @property
    def squared_distances(self) -> FloatArray:
        """The (P,) offsets d_ij² [m²] (read-only)."""
        return self._offsets

    def component_values(self, x: ArrayLike) -> FloatArray:
        """All h_ij(x) = ‖p_i − p_j‖² − d_ij², shape (P,) [m²]."""
        return self._components(as_vector(x, "x", self._dim))[0]

    def component_hessians(self) -> FloatArray:
        """∇²h_ij, shape (P, n, n): 2I in p_i's and p_j's diagonal blocks, −2I off them, the
        same at every state (for second-order methods such as :class:`~hnbf.HigherOrderBarrier`)."""
        size, n = len(self), self._dim
        hessians = np.zeros((size, n, n))
        rows = np.arange(size)[:, None]
        first, second = self._first, self._second
        hessians[rows, first, first] = 2.0
        hessians[rows, second, second] = 2.0
        hessians[rows, first, second] = -2.0
        hessians[rows, second, first] = -2.0
        return hessians

    def _components(self, x: FloatArray) -> tuple[FloatArray, FloatArray]:
        # The compiled plan evaluates the same expression (the same floats).
        delta = x[self._first] - x[self._second]
        squared: FloatArray = np.add.reduce(delta * delta, axis=1)
        return squared - self._offsets, delta

    def _value(self, x: FloatArray, t: float) -> float:
        if not self._pairs.shape[0]:
            return math.inf
        return float(self._components(x)[0].min())

    def _collect(
        self, x: FloatArray, t: float, eps: float, sign: float, path: LeafPath, rows: RowCollector
    ) -> float:
        if not self._pairs.shape[0]:
            return math.inf
        values, delta = self._components(x)
        value = float(values.min())
        # The rule of PointSetBarrier._collect: pair q is kept when |s·h_q − h_root| ≤ ε,
        # computed as |h_q − c| with c = s·h_root, one-sided when this node was kept.
        root = rows.root
        center = value if root is None else sign * root
        if value - center >= -eps:
            index = np.flatnonzero(values - center <= eps)
        else:  # not reached from a kept parent (a direct call): the two-sided test
            index = np.flatnonzero(np.abs(values - center) <= eps)
        gradients = pair_gradients(
            (sign * 2.0) * delta[index], self._first[index], self._second[index], self._dim
        )
        rows.add(
            sign * values[index],
            gradients,
            np.zeros(index.shape[0]),
            [(*path, int(q)) for q in index],
        )
        return value

    def __repr__(self) -> str:
        size = len(self)
        low = float(self._distances.min()) if size else 0.0
        high = float(self._distances.max()) if size else 0.0
        distance = f"distance={low:g}" if low == high else f"distances={low:g}…{high:g}"
        return (
            f"PairwiseSeparationBarrier({self._columns.shape[0]} points in "
            f"R^{self.point_dim}, {size} pairs, {distance})"
        )
