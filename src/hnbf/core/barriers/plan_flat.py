"""The flat kernel of a plan: one min or max of one sign over disks and points, or pairs.

:class:`_FlatKernel` serves a flat :class:`~hnbf.core.barriers.plan.RowPlan` (an obstacle
field, robots kept apart) and the linked runs of a
:class:`~hnbf.core.barriers.plan.CompositePlan`, on NumPy's path or, with numba, in one
compiled call (:mod:`hnbf.core.barriers.plan_jit`), the same rows bit for bit.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from hnbf import _jit
from hnbf._typing import FloatArray
from hnbf.core.barriers.leaves import (
    pair_gradients,
)
from hnbf.core.barriers.mapped import MappedBarrier
from hnbf.core.barriers.plan_stacks import _Pairs
from hnbf.core.barriers.plan_tree import IntArray

_empty = np.empty
_minimum = np.minimum.reduce  # ufunc reductions: less per-call overhead than ndarray.min/max
_maximum = np.maximum.reduce

_FLOAT_EXTREMES = 32
"""Values of a flat kernel up to which its min and max are taken in Python floats."""

PlanRows = tuple[float, FloatArray, FloatArray, FloatArray, IntArray]
"""(h, signed values (k,), gradients (k, n), ∂h/∂t (k,), kept component indices (k,))."""

KernelRows = tuple[int, float, FloatArray, FloatArray, IntArray]
"""A compiled flat kernel's (k, h, values, gradients, kept); k < 0: undecided."""


class _FlatKernel:
    """One min or max, of one sign σ, over disks and points or over pairs, on y = x or φ(x).

    w_i = σ(‖y − c_i‖² − r_i²) (centres C (K, p), offsets r_i²), or w_q = σ(‖y_F − y_S‖² − d_q²)
    (the pairs of one point dimension, offsets d_q²), with the gradient rows 2σ(y − c_i), or
    2σ(y_F − y_S) in the columns F and its negative in S, times J_φ(x) under a map. The kernel
    of a flat :class:`RowPlan`, and of a :class:`CompositePlan` whose runs all are of one kind
    (their components linked). On x, for points of p < ``plan_jit.MAX_WIDTH`` and with numba,
    :meth:`evaluate` is one compiled call (:mod:`hnbf.core.barriers.plan_jit`), the same rows
    bit for bit.

    Args:
        sign: σ = ±1.
        is_min: whether the root is a min of the w (else a max).
        offsets: r_i² or d_q², (K,).
        mapped: the map φ the kernel is under, or None: y = x.
        every: arange(K), the kept indices when every row is kept (shared with the caller).
        still: K zeros, read-only: ∂w/∂t of every row (shared with the caller).
        centers: the disks' and points' centres (K, p), or None for pairs.
        pairs: the pairs, or None for disks and points.
    """

    __slots__ = ("centers", "compiled", "every", "is_min", "mapped", "offsets", "ones", "pairs",
                 "sign", "still")  # fmt: skip

    def __init__(
        self,
        sign: float,
        is_min: bool,
        offsets: FloatArray,
        mapped: MappedBarrier | None,
        every: IntArray,
        still: FloatArray,
        *,
        centers: FloatArray | None = None,
        pairs: _Pairs | None = None,
    ) -> None:
        self.sign, self.is_min, self.offsets, self.mapped = sign, is_min, offsets, mapped
        self.every, self.still = every, still
        self.centers = np.zeros((0, 0)) if centers is None else centers
        self.pairs = pairs
        # ‖·‖² of differences of p ≤ 2 as (δ∘δ)·1, a dot product: cheaper than the row sums
        # of numpy's reduction and exact to the same float (see values).
        width = self.centers.shape[1] if pairs is None else pairs.first.shape[1]
        self.ones: FloatArray | None = np.ones(width) if width <= 2 else None
        # The kernel compiled: (kernel, the shape (K, n) of its gradients, its arguments
        # after x, ε and the outputs), or None.
        self.compiled = self._compiled()

    def _compiled(
        self,
    ) -> tuple[Callable[..., tuple[int, float]], tuple[int, int], tuple[object, ...]] | None:
        """The kernel compiled (:mod:`hnbf.core.barriers.plan_jit`), the shape (K, n) of its
        gradients, and its constant arguments after (x, ε, the outputs); or None: without
        numba, under a map, or for points of p ≥ 8."""
        if self.mapped is not None or not _jit.enabled():
            return None
        from hnbf.core.barriers import plan_jit

        group = self.pairs
        if group is None:
            if self.centers.shape[1] >= plan_jit.MAX_WIDTH:
                return None
            table = np.column_stack((self.centers, self.offsets))  # (c_i, r_i²)
            shape = self.centers.shape
            kernel = plan_jit.compiled_disk_rows()
        else:
            if group.first.shape[1] >= plan_jit.MAX_WIDTH:
                return None
            table = np.column_stack((group.first, group.second, self.offsets))  # (F_q, S_q, d_q²)
            shape = (self.offsets.shape[0], group.width)
            kernel = plan_jit.compiled_pair_rows()
        if kernel is None:
            return None
        return kernel, (int(shape[0]), int(shape[1])), (table, self.sign, self.is_min)

    def evaluate(self, x: FloatArray, eps: float) -> PlanRows:
        """The rows against the kernel's own root: one compiled call, or NumPy's path for
        a state it leaves undecided (a w that is not finite). h is NaN where a w is: the
        caller then walks."""
        compiled = self.compiled
        if compiled is not None:  # the same rows in one compiled call, or undecided
            kernel, shape, arguments = compiled
            count = shape[0]
            rows, gradients, kept = _empty(count), _empty(shape), _empty(count, np.intp)
            k, h = kernel(x, eps, rows, gradients, kept, *arguments)
            if k >= 0:
                return self.compiled_rows(k, h, rows, gradients, kept)
        values, delta, extra = self.values(x)
        return self.rows(x, values, delta, extra, eps, None)

    def compiled_rows(
        self, k: int, h: float, rows: FloatArray, gradients: FloatArray, kept: IntArray
    ) -> PlanRows:
        """The rows of a compiled call that kept k ≥ 0 rows at the heads of its outputs (K
        rows: the shared index and ∂h/∂t arrays, as on the NumPy path)."""
        if k == rows.shape[0]:
            return h, rows, gradients, self.still, self.every
        return h, rows[:k], gradients[:k], np.zeros(k), kept[:k]

    def values(self, x: FloatArray) -> tuple[FloatArray, FloatArray, tuple[FloatArray, ...]]:
        """The signed values w, the differences (y − C or y_F − y_S) and, for the pairs, (y,):
        w_i = σ(‖y − c_i‖² − r_i²) or w_q = σ(‖y_F − y_S‖² − d_q²)."""
        mapped = self.mapped
        y = x if mapped is None else mapped._position(x)
        group = self.pairs
        extra: tuple[FloatArray, ...] = ()
        if group is None:
            delta = y - self.centers
        else:
            delta, extra = y[group.first] - y[group.second], (y,)
        sign, offsets = self.sign, self.offsets
        ones = self.ones
        if ones is None:
            squared = np.add.reduce(delta * delta, axis=1)
        else:  # p ≤ 2: one rounding of the ≤ 2 squares in any order, so the same floats
            squared = (delta * delta).dot(ones)  # np.dot itself, with less overhead
        values: FloatArray = squared - offsets if sign > 0.0 else offsets - squared
        return values, delta, extra

    def own_root(self, values: FloatArray, eps: float) -> tuple[float, bool, IntArray, float]:
        """The rows' selection against the kernel's own root: (h, whether every row is kept,
        the kept indices, max |w_i|). Under a min every w_i ≥ h, so |w_i − h| = w_i − h, and
        every row is kept when max w − min w ≤ ε (rounding is monotone); under a max, the
        mirror image. The extremes are found in Python floats for a few w none of which is
        NaN (Python's min and max are then numpy's). h and max |w_i| are NaN or infinite
        when a w is: max |w_i| finite means every w_i is."""
        low = high = math.nan
        if values.shape[0] <= _FLOAT_EXTREMES:
            listed = values.tolist()
            if not math.isnan(sum(listed)):  # no NaN: Python's min and max are numpy's
                low, high = min(listed), max(listed)
        if low != low:
            low, high = float(_minimum(values)), float(_maximum(values))  # NaN propagates
        h = low if self.is_min else high
        every = high - low <= eps
        kept = (
            self.every
            if every
            else np.flatnonzero(values - h <= eps if self.is_min else h - values <= eps)
        )
        return h, every, kept, max(-low, high)

    def rows(
        self,
        x: FloatArray,
        values: FloatArray,
        delta: FloatArray,
        extra: tuple[FloatArray, ...],
        eps: float,
        root: float | None,
        h: float | None = None,
    ) -> PlanRows:
        """:meth:`RowPlan.finish` of the kernel: its rows against its root, or an outer one.

        w_i = σ(‖y − c_i‖² − r_i²), or w_q = σ(‖y_F − y_S‖² − d_q²), at y = x or y = φ(x)
        (gradients then times J_φ(x)), the gradient rows of the kept ones only. Against its
        own root, under a min every w_i ≥ h, so |w_i − h| = w_i − h, and every row is kept
        when max w − min w ≤ ε (rounding is monotone); under a max, the mirror image.
        Against an outer root h the test is |w_i − h| ≤ ε, one-sided again when h ≤ min w
        under a min (h ≥ max w under a max), as within a composite of the same kind.

        ``h`` is w_root (min w under a min, max w under a max) when :meth:`RowPlan.prepare` found
        it; without it, both extremes are found here (:meth:`own_root`).
        """
        sign, is_min = self.sign, self.is_min
        if h is None and root is None:
            h, every, kept, _ = self.own_root(values, eps)
        else:
            if h is None:
                h = float(_minimum(values)) if is_min else float(_maximum(values))
            if root is not None:  # one-sided when every w is on one side of the outer root
                if is_min and root <= h:
                    kept = np.flatnonzero(values - root <= eps)
                elif not is_min and root >= h:
                    kept = np.flatnonzero(root - values <= eps)
                else:
                    kept = np.flatnonzero(np.abs(values - root) <= eps)
                every = kept.shape[0] == self.every.shape[0]
            elif is_min:
                every = float(_maximum(values)) - h <= eps
                kept = self.every if every else np.flatnonzero(values - h <= eps)
            else:
                every = h - float(_minimum(values)) <= eps
                kept = self.every if every else np.flatnonzero(h - values <= eps)
        rows = values if every else values[kept]
        group = self.pairs
        if group is None:
            gradients = (2.0 * sign) * (delta if every else delta[kept])
        else:
            y = extra[0]
            if every or group.dense:  # two flat scatters and a gather beat scattering k rows
                gradients = group.every_gradient(delta, 2.0 * sign)
                gradients = gradients if every else gradients[kept]
            else:
                first, second = group.first[kept], group.second[kept]
                gradients = pair_gradients((2.0 * sign) * delta[kept], first, second, y.shape[0])
        mapped = self.mapped
        if mapped is not None:  # J_φ(x) only for rows, as the walk
            gradients = (
                gradients @ mapped._jacobian(x) if kept.shape[0] else np.zeros((0, x.shape[0]))
            )
        still = self.still if every else np.zeros(kept.shape[0])  # ∂w/∂t = 0
        return h, rows, gradients, still, kept
