"""The almost-active set I_ε and its rows (paper Sec. II-C and III-B)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from hnbf._typing import FloatArray

LeafPath = tuple[int, ...]
"""Where a row comes from: child indices from the root (negations are transparent), and,
for a :class:`~hnbf.PointSetBarrier`, the index of the point as the last entry."""

ClassKFunction = Callable[[float], float]
"""An extended class-K function α (see :mod:`hnbf.class_k`)."""

Prescription = tuple[int, int, ClassKFunction]
"""Rows [start, stop) of an :class:`ActiveSet` and the α^k their hybrid mode prescribes."""


@dataclass(frozen=True)
class ActiveSet:
    """Almost-active smooth components of a composed barrier at (x, t).

    Row ``j`` is one smooth component h_j with negations pushed to the leaves (De Morgan),
    so a negated leaf contributes the signed row (−h_i, −∇h_i, −∂h_i/∂t). The almost-active
    generalized gradient of the paper is ∂_ε h(x, t) = co{∇h_j : j ∈ I_ε}; the QP of [12, Thm. 3]
    uses the rows themselves, never the convex hull.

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
    values: FloatArray
    gradients: FloatArray
    time_derivatives: FloatArray
    leaves: tuple[LeafPath, ...]
    prescribed: tuple[Prescription, ...] = ()

    def __len__(self) -> int:
        return int(self.values.shape[0])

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
        return (
            f"ActiveSet(value={self.value:.6g}, rows={len(self)}, "
            f"leaves={list(self.leaves)[:8]}{'...' if len(self) > 8 else ''})"
        )


class RowCollector:
    """Accumulates signed rows while a barrier tree is walked (internal)."""

    __slots__ = ("dim", "gradients", "leaves", "prescribed", "time_derivatives", "values")

    def __init__(self, dim: int) -> None:
        self.dim = dim
        self.values: list[FloatArray] = []
        self.gradients: list[FloatArray] = []
        self.time_derivatives: list[FloatArray] = []
        self.leaves: list[LeafPath] = []
        self.prescribed: list[Prescription] = []

    def __len__(self) -> int:
        """Rows collected so far."""
        return len(self.leaves)

    def prescribe(self, start: int, alpha: ClassKFunction | None) -> None:
        """Give the rows collected since row ``start`` the class-K function ``alpha``."""
        if alpha is not None and len(self) > start:
            self.prescribed.append((start, len(self), alpha))

    def add(
        self,
        values: FloatArray,
        gradients: FloatArray,
        time_derivatives: FloatArray,
        leaves: list[LeafPath],
    ) -> None:
        """Append a block of rows (already signed)."""
        self.values.append(values)
        self.gradients.append(gradients)
        self.time_derivatives.append(time_derivatives)
        self.leaves.extend(leaves)

    def finish(self, value: float) -> ActiveSet:
        """Stack the rows into an :class:`ActiveSet` whose composite value is ``value``."""
        if self.values:
            values = np.concatenate(self.values)
            gradients = np.concatenate(self.gradients, axis=0)
            time_derivatives = np.concatenate(self.time_derivatives)
        else:
            values = np.zeros(0)
            gradients = np.zeros((0, self.dim))
            time_derivatives = np.zeros(0)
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
