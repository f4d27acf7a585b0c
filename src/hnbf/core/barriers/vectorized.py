"""A user-written family of K smooth barriers given by one vectorised function (issue 23).

A :class:`~hnbf.SmoothBarrier` is one component: a Python call for h and another for ∇h.
K components written that way cost 2K Python calls per filter step. A
:class:`VectorizedBarrier` takes one callable returning all K values h_k(x, t) and one
returning all K gradient rows, so the filter pays two calls whatever K is, and the compiled
plan (:mod:`hnbf.core.barriers.plan`) treats the K components as a block, as it does the
points of a :class:`~hnbf.PointSetBarrier`.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from hnbf._typing import ArrayLike, FloatArray
from hnbf._validation import as_integer, as_scalar, as_vector
from hnbf.core.barriers.active_set import LeafPath, RowCollector
from hnbf.core.barriers.base import Barrier
from hnbf.core.barriers.leaves import resolve_time_varying, with_time
from hnbf.errors import DimensionError, InvalidParameterError

UserFunction = Callable[[FloatArray, float], Any]
"""A user callable as the barrier calls it, (x, t) → array."""


class VectorizedBarrier(Barrier):
    """K user components at once: h(x, t) = min_k h_k(x, t), k = 0, …, K − 1.

    Equal in value and almost-active set to ``all_of(SmoothBarrier(h_k, ∇h_k) for k in
    range(K))``, but each evaluation is one call of ``values`` (all K values) and, for the rows
    that are kept, one call of ``gradients`` (all K rows). Each component k is a smooth
    component of the tree: inside a composition it is tested against the root's value,
    |s h_k − h_root| ≤ ε (:meth:`Barrier.almost_active`), gives the row (h_k, ∇h_k, ∂h_k/∂t)
    and its leaf path ends with k, as a point of a :class:`~hnbf.PointSetBarrier`.

    The callables may take ``(x, t)`` or just ``(x)``, read from their signatures as
    :class:`~hnbf.SmoothBarrier` reads them (``time_varying`` decides the same way). Their
    outputs are checked on every call: a wrong shape raises :class:`~hnbf.DimensionError`, a
    non-finite entry :class:`~hnbf.InvalidParameterError`, both naming the component. Whether
    the gradients and ∂h/∂t agree with the values is not checked here;
    :func:`hnbf.check_barrier` compares every component with finite differences.

    Sampled-data filters (``control_period=``) need a curvature bound of every component; this
    leaf has none, and such a filter refuses it at construction.

    Args:
        values: (x, t) → all h_k(x, t), shape (K,) [units of h].
        gradients: (x, t) → all ∇_x h_k(x, t) as rows, shape (K, n).
        dim: state dimension n ≥ 1.
        size: number of components K ≥ 1.
        time_derivatives: (x, t) → all ∂h_k/∂t, shape (K,) [units of h per s]; omitted means
            ∂h_k/∂t = 0.
        name: label used in ``repr`` and error messages.
        time_varying: ``True``: h depends on t (the callables are passed t [s]); ``False``:
            it does not; ``None``: read from ``values``' signature, as
            :class:`~hnbf.SmoothBarrier` does.

    Raises:
        InvalidParameterError: if a callable is not callable, ``dim`` or ``size`` < 1,
            ``time_varying`` is not a bool or None or contradicts ``values``' signature, or
            ``time_derivatives`` is given with ``time_varying=False``.

    Example:
        >>> import numpy as np, hnbf
        >>> centres = np.array([[1.0, 0.0], [-1.0, 0.0]])
        >>> family = hnbf.VectorizedBarrier(
        ...     lambda x: ((x - centres) ** 2).sum(axis=1) - 0.25,
        ...     lambda x: 2.0 * (x - centres),
        ...     dim=2,
        ...     size=2,
        ... )
        >>> family.value([0.0, 0.0])
        0.75
    """

    __slots__ = (
        "_dim",
        "_gradients_fn",
        "_name",
        "_size",
        "_time_derivatives_fn",
        "_time_varying",
        "_values_fn",
    )

    def __init__(
        self,
        values: Callable[..., ArrayLike],
        gradients: Callable[..., ArrayLike],
        dim: int,
        size: int,
        time_derivatives: Callable[..., ArrayLike] | None = None,
        name: str | None = None,
        time_varying: bool | None = None,
    ) -> None:
        for label, function in (("values", values), ("gradients", gradients)):
            if not callable(function):
                raise InvalidParameterError(f"{label}: got {function!r}, expected a callable")
        if time_derivatives is not None and not callable(time_derivatives):
            raise InvalidParameterError(
                f"time_derivatives: got {time_derivatives!r}, expected a callable or None"
            )
        self._dim = as_integer(dim, "dim", minimum=1)
        self._size = as_integer(size, "size", minimum=1)
        self._name = name if name is not None else getattr(values, "__name__", "h")
        self._time_varying = resolve_time_varying(
            f"VectorizedBarrier {self._name!r}", "values", values, time_varying,
            "time_derivatives", time_derivatives,
        )  # fmt: skip
        self._values_fn = self._with_time(values)
        self._gradients_fn = self._with_time(gradients)
        self._time_derivatives_fn = (
            None if time_derivatives is None else self._with_time(time_derivatives)
        )

    def _with_time(self, function: Callable[..., Any]) -> UserFunction:
        return with_time(function, self._time_varying)

    @property
    def dim(self) -> int:
        return self._dim

    def __len__(self) -> int:
        """Number of components K."""
        return self._size

    @property
    def name(self) -> str:
        """Label of this barrier."""
        return self._name

    @property
    def time_varying(self) -> bool:
        """Whether h depends on t (the callables are passed t)."""
        return self._time_varying

    @property
    def has_time_derivatives(self) -> bool:
        """Whether ∂h_k/∂t was given (otherwise it is 0 for every k)."""
        return self._time_derivatives_fn is not None

    def component_values(self, x: ArrayLike, t: float = 0.0) -> FloatArray:
        """All h_k(x, t), shape (K,), checked."""
        return self._values(as_vector(x, "x", self._dim), as_scalar(t, "t"))

    def component_gradients(self, x: ArrayLike, t: float = 0.0) -> FloatArray:
        """All ∇_x h_k(x, t) as rows, shape (K, n), checked."""
        return self._gradients(as_vector(x, "x", self._dim), as_scalar(t, "t"))

    def component_time_derivatives(self, x: ArrayLike, t: float = 0.0) -> FloatArray:
        """All ∂h_k/∂t(x, t), shape (K,) [units of h per s]; zeros when not given."""
        return self._time_derivatives(as_vector(x, "x", self._dim), as_scalar(t, "t"))

    def _checked(self, what: str, output: Any, shape: tuple[int, ...], text: str) -> FloatArray:
        """``output`` as a float64 array of ``shape``, finite, or a typed error."""
        try:
            array = np.array(output, dtype=np.float64)  # a copy: rows outlive the call
        except (TypeError, ValueError) as error:
            raise InvalidParameterError(
                f"VectorizedBarrier {self._name!r}: {what} returned {output!r}, expected real "
                f"numbers of shape {text}"
            ) from error
        if array.shape != shape:
            raise DimensionError(
                f"VectorizedBarrier {self._name!r}: {what} returned shape {array.shape}, "
                f"expected {text} = {shape} (one entry per component k = 0…{self._size - 1}"
                f"{', one row per component, one column per state' if len(shape) == 2 else ''})"
            )
        finite = np.isfinite(array)
        if not finite.all():
            bad = np.argwhere(~finite)[0]
            k = int(bad[0])
            raise InvalidParameterError(
                f"VectorizedBarrier {self._name!r}: {what} returned {array[tuple(bad)]} for "
                f"component {k}, expected finite numbers (check the formula of h_{k} there)"
            )
        return array

    def _values(self, x: FloatArray, t: float) -> FloatArray:
        return self._checked("values", self._values_fn(x, t), (self._size,), "(K,)")

    def _gradients(self, x: FloatArray, t: float) -> FloatArray:
        shape = (self._size, self._dim)
        return self._checked("gradients", self._gradients_fn(x, t), shape, "(K, n)")

    def _time_derivatives(self, x: FloatArray, t: float) -> FloatArray:
        if self._time_derivatives_fn is None:
            return np.zeros(self._size)
        output = self._time_derivatives_fn(x, t)
        return self._checked("time_derivatives", output, (self._size,), "(K,)")

    def _value(self, x: FloatArray, t: float) -> float:
        return float(self._values(x, t).min())

    def _collect(
        self, x: FloatArray, t: float, eps: float, sign: float, path: LeafPath, rows: RowCollector
    ) -> float:
        values = self._values(x, t)
        value = float(values.min())
        # The rule of PointSetBarrier._collect: component k is kept when |s·h_k − h_root| ≤ ε,
        # computed as |h_k − c| with c = s·h_root, one-sided when this node was kept.
        root = rows.root
        center = value if root is None else sign * root
        if value - center >= -eps:
            index = np.flatnonzero(values - center <= eps)
        else:  # not reached from a kept parent (a direct call): the two-sided test
            index = np.flatnonzero(np.abs(values - center) <= eps)
        if index.shape[0]:
            gradients = self._gradients(x, t)[index]
            rates = self._time_derivatives(x, t)[index]
        else:
            gradients, rates = np.zeros((0, self._dim)), np.zeros(0)
        rows.add(
            sign * values[index],
            sign * gradients,
            sign * rates,
            [(*path, int(k)) for k in index],
        )
        return value

    def __repr__(self) -> str:
        timed = ", time-varying" if self._time_varying or self._time_derivatives_fn else ""
        return f"VectorizedBarrier({self._name!r}, {self._size} components in R^{self._dim}{timed})"


__all__ = ["VectorizedBarrier"]
