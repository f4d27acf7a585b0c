"""The almost-active set I_ε and its rows (paper Sec. II-C and III-B)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from hnbf._typing import FloatArray

LeafPath = tuple[int, ...]
"""Where a row comes from: child indices from the root (negations are transparent), and,
for a block of components, the index within it as the last entry: the point of a
:class:`~hnbf.PointSetBarrier`, the pair of a :class:`~hnbf.PairwiseSeparationBarrier`."""

ClassKFunction = Callable[[float], float]
"""An extended class-K function α (see :mod:`hnbf.core.class_k`)."""

Prescription = tuple[int, int, ClassKFunction]
"""Rows [start, stop) of an :class:`ActiveSet` and the α^k their hybrid mode prescribes."""


RowData = tuple[FloatArray, FloatArray, FloatArray, tuple[LeafPath, ...]]
"""(values (k,), gradients (k, n), time derivatives (k,), leaf paths) of an active set."""


class _Pending(tuple[int, Callable[..., RowData], tuple[Any, ...]]):
    """Rows of an :class:`ActiveSet` not computed yet: (k, the loader, its arguments), the
    loader called at most once. A tuple, so that :meth:`ActiveSet.lazy` makes one in C
    (``tuple.__new__``) on a filter's hot path, and its arguments too: no closure or bound
    method to make per call."""

    __slots__ = ()


_new_pending = tuple.__new__
_new = object.__new__


class _RowField:
    """A row field of :class:`ActiveSet` that may be computed on first read.

    A data descriptor used as a dataclass field (descriptor-typed field): the generated
    ``__init__`` stores through :meth:`__set__`, and :meth:`__get__` runs the loader of a
    lazy set once, filling every row field at the same time.
    """

    __slots__ = ("index", "name", "slot")

    def __init__(self, index: int) -> None:
        self.index = index
        self.name = ""
        self.slot = ""

    def __set_name__(self, owner: type, name: str) -> None:
        self.name, self.slot = name, f"_{name}"

    def __get__(self, instance: object | None, owner: type | None = None) -> Any:
        if instance is None:
            raise AttributeError(self.name)  # no default: the field is required
        stored = instance.__dict__[self.slot]
        if type(stored) is _Pending:
            loaded = stored[1](*stored[2])
            for field_name, value in zip(_ROW_FIELDS, loaded, strict=True):
                if isinstance(value, np.ndarray):
                    value.flags.writeable = False
                instance.__dict__[f"_{field_name}"] = value
            stored = loaded[self.index]
        return stored

    def __set__(self, instance: object, value: Any) -> None:
        instance.__dict__[self.slot] = value


_ROW_FIELDS = ("values", "gradients", "time_derivatives", "leaves")


@dataclass(frozen=True)
class ActiveSet:
    """Almost-active smooth components of a composed barrier at (x, t).

    Row ``j`` is one smooth component h_j with negations pushed to the leaves (De Morgan),
    so a negated leaf contributes the signed row (−h_i, −∇h_i, −∂h_i/∂t). The almost-active
    generalized gradient of the paper is ∂_ε h(x, t) = co{∇h_j : j ∈ I_ε}; the QP of [12, Thm. 3]
    uses the rows themselves, never the convex hull.

    The row fields may be computed on first read (:meth:`lazy`): a fast filter that never
    needs them, because its nominal input is certified safe, does not pay for them. A lazy
    set behaves like any other: ``dataclasses.replace``, equality and pickling read the rows.

    Attributes:
        value: composite value h(x, t).
        values: (k,) signed component values h_j(x, t).
        gradients: (k, n) signed gradients ∇_x h_j(x, t).
        time_derivatives: (k,) signed partial derivatives ∂h_j/∂t(x, t).
        leaves: (k,) leaf path of each row, see :data:`LeafPath`.
        prescribed: the row ranges [start, stop) that come from a
            :class:`~hnbf.HybridBarrier` mode switched with its own α^k, and that α^k
            (Thm. 1); later entries win, so an outer hybrid overrides an inner one. Empty
            when no row has a prescribed α: the filter's own α applies to every row.
    """

    value: float
    values: FloatArray = _RowField(0)  # type: ignore[assignment]
    gradients: FloatArray = _RowField(1)  # type: ignore[assignment]
    time_derivatives: FloatArray = _RowField(2)  # type: ignore[assignment]
    leaves: tuple[LeafPath, ...] = _RowField(3)  # type: ignore[assignment]
    prescribed: tuple[Prescription, ...] = ()

    @classmethod
    def lazy(
        cls,
        value: float,
        count: int,
        load: Callable[..., RowData],
        prescribed: tuple[Prescription, ...] = (),
        args: tuple[Any, ...] = (),
    ) -> ActiveSet:
        """An active set of ``count`` rows that ``load(*args)`` computes on first read.

        Args:
            value: composite value h(x, t).
            count: number of rows k (``len`` of the set, known without loading).
            load: returns (values, gradients, time derivatives, leaves), see :data:`RowData`;
                called at most once.
            prescribed: as the field of the same name.
            args: the arguments of ``load`` (none by default).
        """
        pending = _new_pending(_Pending, (count, load, args))
        lazy = _new(cls)  # what __init__ would store, without its per-field calls
        fields = lazy.__dict__  # item stores: cheaper than a dict built and assigned
        fields["value"] = value
        fields["_values"] = fields["_gradients"] = pending
        fields["_time_derivatives"] = fields["_leaves"] = pending
        fields["prescribed"] = prescribed
        return lazy

    def __len__(self) -> int:
        stored = self.__dict__["_values"]
        if type(stored) is _Pending:
            return stored[0]
        return int(stored.shape[0])

    def __getstate__(self) -> dict[str, Any]:
        return {name: getattr(self, name) for name in ("value", *_ROW_FIELDS, "prescribed")}

    def __setstate__(self, state: dict[str, Any]) -> None:
        for name, value in state.items():
            object.__setattr__(self, name, value)

    def class_k(self, default: ClassKFunction) -> list[ClassKFunction]:
        """The α of each row: its prescribed α^k (see ``prescribed``), else ``default``."""
        alphas = [default] * len(self)
        for start, stop, alpha in self.prescribed:
            alphas[start:stop] = [alpha] * (stop - start)
        return alphas

    @property
    def dim(self) -> int:
        """State dimension n of the gradients."""
        return int(self.gradients.shape[1])

    def __repr__(self) -> str:
        leaves = list(self.leaves)
        return (
            f"ActiveSet(value={self.value:.6g}, rows={len(self)}, "
            f"leaves={leaves[:8]}{'...' if len(self) > 8 else ''})"
        )


class RowCollector:
    """Accumulates signed rows while a barrier tree is walked (internal).

    Single rows (smooth leaves) are kept as Python floats and gradient vectors and stacked
    once, in order with the blocks (point sets), so a tree of many leaves costs a few numpy
    calls in total instead of several per leaf.

    Attributes:
        root: the root's value h(x, t), against which every node and component of the walk
            is tested (|s·v − h| ≤ ε, see :meth:`~hnbf.Barrier.almost_active`); ``None``
            until the first min or max node walked, the root or below it through transparent
            nodes only, sets it.
    """

    __slots__ = (
        "_blocks",
        "_row_gradients",
        "_row_time_derivatives",
        "_row_values",
        "dim",
        "leaves",
        "prescribed",
        "root",
    )

    def __init__(self, dim: int) -> None:
        self.dim = dim
        self._blocks: list[tuple[FloatArray, FloatArray, FloatArray]] = []
        self._row_values: list[float] = []
        self._row_gradients: list[FloatArray] = []
        self._row_time_derivatives: list[float] = []
        self.leaves: list[LeafPath] = []
        self.prescribed: list[Prescription] = []
        self.root: float | None = None

    def __len__(self) -> int:
        """Rows collected so far."""
        return len(self.leaves)

    def prescribe(self, start: int, alpha: ClassKFunction | None) -> None:
        """Give the rows collected since row ``start`` the class-K function ``alpha``."""
        if alpha is not None and len(self) > start:
            self.prescribed.append((start, len(self), alpha))

    def add_row(
        self, value: float, gradient: FloatArray, time_derivative: float, leaf: LeafPath
    ) -> None:
        """Append one row (already signed): h_j, ∇h_j of shape (n,), ∂h_j/∂t."""
        self._row_values.append(value)
        self._row_gradients.append(gradient)
        self._row_time_derivatives.append(time_derivative)
        self.leaves.append(leaf)

    def add(
        self,
        values: FloatArray,
        gradients: FloatArray,
        time_derivatives: FloatArray,
        leaves: list[LeafPath],
    ) -> None:
        """Append a block of rows (already signed): (k,), (k, n) and (k,) arrays."""
        self._flush()
        self._blocks.append((values, gradients, time_derivatives))
        self.leaves.extend(leaves)

    def _flush(self) -> None:
        if self._row_values:
            self._blocks.append(
                (
                    np.array(self._row_values),
                    np.array(self._row_gradients).reshape(-1, self.dim),
                    np.array(self._row_time_derivatives),
                )
            )
            self._row_values, self._row_gradients, self._row_time_derivatives = [], [], []

    def stacked(self) -> tuple[FloatArray, FloatArray, FloatArray]:
        """The rows so far as (values (k,), gradients (k, n), time derivatives (k,))."""
        self._flush()
        if len(self._blocks) == 1:  # one block: no copies
            return self._blocks[0]
        if not self._blocks:
            return np.zeros(0), np.zeros((0, self.dim)), np.zeros(0)
        values, gradients, time_derivatives = zip(*self._blocks, strict=True)
        return (
            np.concatenate(values),
            np.concatenate(gradients, axis=0),
            np.concatenate(time_derivatives),
        )

    def finish(self, value: float) -> ActiveSet:
        """Stack the rows into an :class:`ActiveSet` whose composite value is ``value``."""
        values, gradients, time_derivatives = self.stacked()
        for array in (values, gradients, time_derivatives):
            array.setflags(write=False)
        return ActiveSet(
            value=value,
            values=values,
            gradients=gradients,
            time_derivatives=time_derivatives,
            leaves=tuple(self.leaves),
            prescribed=tuple(self.prescribed),
        )
