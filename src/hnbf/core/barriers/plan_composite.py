"""The plan of an ∧ or ∨ from the plans of runs of its children: :class:`CompositePlan`.

Each run (:class:`Segment`) is a :class:`~hnbf.core.barriers.plan.RowPlan` or walked; the
evaluation has two phases, the runs' root values and then their rows against the whole
tree's root value (see :mod:`hnbf.core.barriers.plan`).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from hnbf._typing import FloatArray
from hnbf.core.barriers.active_set import ActiveSet, LeafPath, Prescription, RowData
from hnbf.core.barriers.base import Barrier
from hnbf.core.barriers.plan_flat import _FlatKernel
from hnbf.core.barriers.plan_rows import Prepared, RowPlan, walk
from hnbf.core.barriers.plan_tree import IntArray

CompositeRows = tuple[float, FloatArray, FloatArray, FloatArray, tuple["_Part", ...]]
"""(h, signed values (k,), gradients (k, n), ∂h/∂t (k,), what each subtree gave)."""

_Part = tuple[int, IntArray | None, ActiveSet | None]
"""A subtree's rows in :meth:`CompositePlan.evaluate`: its number, and the kept components
of its plan (for :meth:`RowPlan.leaves`) or the rows of its walk."""


@dataclass(frozen=True)
class Segment:
    """A run of consecutive children [start, start + size) of a composite's root.

    Attributes:
        barrier: the run as one barrier, under the signs above the root: a single child
            (¬child under an odd number of negations), else the root's ∧ or ∨ of the run
            (¬ of it); its leaf paths are those of the root's from child ``start`` on.
        start: the index of its first child in the root.
        size: its number of children.
        plan: its compiled plan, or None: it is walked.
    """

    barrier: Barrier
    start: int
    size: int
    plan: RowPlan | None


class CompositePlan:
    """The rows of a tree h = ⋀_j h_j or ⋁_j h_j (possibly under ¬) from plans of its parts.

    The root's children are grouped in runs (:class:`Segment`), each a compiled
    :class:`RowPlan` cached by the identities of its children (:class:`PlanCache`), or
    walked when it does not compile. With w_S the signed value of run S, an evaluation has
    two phases: every run gives w_S, the root value is h = min_S w_S (max under an odd number
    of negations), and then every run with |w_S − h| ≤ ε gives its rows against h, the walk's
    rule (every node on a component's path, the run's own root included, within ε of the
    global h; a run's own root is a node of the tree only when it is a single child, and
    otherwise the test is implied). The rows come in the walk's depth-first order with its
    leaf paths (a run's, shifted by its first child's index), so the result is that of
    ``barrier.almost_active``. Runs that are all flat kernels of disks and points of one sign
    and of the root's kind are linked into one kernel over their components, evaluated in one
    pass.

    Args:
        barrier: the tree (its root an ∧ or ∨ under zero or more ¬).
        segments: the runs of its root's children, in order, covering them all.
        is_min: whether the root is a min of the signed values (an ∧ under an even number
            of negations, or an ∨ under an odd one).
    """

    __slots__ = ("_dim", "_is_min", "_linked", "_segments")

    def __init__(self, barrier: Barrier, segments: tuple[Segment, ...], is_min: bool) -> None:
        self._dim = barrier.dim
        self._segments = segments
        self._is_min = is_min
        # Every run a flat min (max) of disks and points of one sign σ on x, under a min
        # (max) root: the tree is one such kernel over all their components, linked here from
        # the runs' arrays (a point set's node lies between the root and its points, and
        # min w ≥ h makes its test implied by theirs), and evaluated at once.
        # (the kernel, each run's first component in it), or None.
        self._linked: tuple[_FlatKernel, IntArray] | None = None
        plans = [segment.plan for segment in segments]
        first = plans[0]
        if first is not None and first._disks is not None and all(
            plan is not None and plan._disks == (first._disks[0], is_min)
            and plan._runs[0].mapped is None
            for plan in plans
        ):  # fmt: skip
            kernels = [plan._kernel for plan in plans if plan is not None]
            sizes = [kernel.every.shape[0] for kernel in kernels if kernel is not None]
            count = sum(sizes)
            still = np.zeros(count)
            still.setflags(write=False)
            linked = _FlatKernel(
                first._disks[0],
                is_min,
                np.concatenate([kernel.offsets for kernel in kernels if kernel is not None]),
                None,
                np.arange(count, dtype=np.intp),
                still,
                centers=np.concatenate(
                    [kernel.centers for kernel in kernels if kernel is not None]
                ),
            )
            self._linked = (linked, np.cumsum([0, *sizes]).astype(np.intp))

    @property
    def segments(self) -> tuple[Segment, ...]:
        """The runs of the root's children."""
        return self._segments

    @property
    def dim(self) -> int:
        """State dimension n."""
        return self._dim

    def evaluate(self, x: FloatArray, t: float, eps: float) -> CompositeRows:
        """The almost-active rows at a validated (x, t) and margin ε ≥ 0 (as the walk's)."""
        if self._linked is not None:
            h, rows, gradients, time_derivatives, kept = self._linked[0].evaluate(x, eps)
            if h == h:
                return h, rows, gradients, time_derivatives, ((-1, kept, None),)
            # A NaN w: run by run below, where a run's plan hands it to the walk.
        segments = self._segments
        prepared: list[Prepared | None] = []
        values: list[float] = []
        for segment in segments:
            plan = segment.plan
            if plan is None:
                prepared.append(None)
                values.append(segment.barrier._value(x, t))
            else:
                ready = plan.prepare(x, t)
                prepared.append(ready)
                values.append(ready.h)
        h = min(values) if self._is_min else max(values)
        parts: list[_Part] = []
        blocks: list[tuple[FloatArray, FloatArray, FloatArray]] = []
        if math.isfinite(h):  # no finite w has |w − h| ≤ ε, and ∞ − ∞ is NaN
            for number, (segment, state, value) in enumerate(
                zip(segments, prepared, values, strict=True)
            ):
                if not abs(value - h) <= eps:
                    continue
                plan = segment.plan
                if plan is None or state is None:
                    active = walk(segment.barrier, x, t, eps, h, value)
                    if len(active):
                        parts.append((number, None, active))
                        blocks.append((active.values, active.gradients, active.time_derivatives))
                    continue
                _, rows, gradients, time_derivatives, kept = plan.finish(state, x, t, eps, h)
                if kept.shape[0]:
                    parts.append((number, kept, None))
                    blocks.append((rows, gradients, time_derivatives))
        if len(blocks) == 1:
            return (h, *blocks[0], tuple(parts))
        if not blocks:
            return h, np.zeros(0), np.zeros((0, self._dim)), np.zeros(0), ()
        stacked = zip(*blocks, strict=True)
        rows, gradients, time_derivatives = (np.concatenate(block) for block in stacked)
        return h, rows, gradients, time_derivatives, tuple(parts)

    def leaves(self, parts: tuple[_Part, ...]) -> tuple[LeafPath, ...]:
        """The leaf paths of the rows of ``parts`` (as :attr:`ActiveSet.leaves`)."""
        paths: list[LeafPath] = []
        for number, kept, active in parts:
            if number < 0:  # linked runs: the kept components of each, in order
                assert kept is not None
                assert self._linked is not None
                starts = self._linked[1]
                bounds = np.searchsorted(kept, starts).tolist()
                for index, segment in enumerate(self._segments):
                    low, high = bounds[index], bounds[index + 1]
                    if low < high:
                        local = kept[low:high] - starts[index]
                        self._shifted(paths, segment, self._plan_leaves(segment, local))
                continue
            segment = self._segments[number]
            if active is not None:
                self._shifted(paths, segment, active.leaves)
            else:
                assert kept is not None
                self._shifted(paths, segment, self._plan_leaves(segment, kept))
        return tuple(paths)

    @staticmethod
    def _plan_leaves(segment: Segment, kept: IntArray) -> tuple[LeafPath, ...]:
        assert segment.plan is not None
        return segment.plan.leaves(kept)

    @staticmethod
    def _shifted(paths: list[LeafPath], segment: Segment, found: tuple[LeafPath, ...]) -> None:
        """Append a run's leaf paths as the root's: shifted by the run's first child."""
        start = segment.start
        if segment.size == 1:
            paths.extend((start, *path) for path in found)
        else:
            paths.extend((start + path[0], *path[1:]) for path in found)

    def lazy(
        self,
        h: float,
        rows: FloatArray,
        gradients: FloatArray,
        time_derivatives: FloatArray,
        parts: tuple[_Part, ...],
        prescribed: Callable[[float], float] | None = None,
    ) -> ActiveSet:
        """An :class:`ActiveSet` of rows from :meth:`evaluate` (leaf paths built on read).

        Its prescriptions are those of the walked runs (nested hybrid modes, shifted to
        their rows), then ``prescribed`` over every row, as the walk records them.
        """
        count = int(rows.shape[0])
        rows.setflags(write=False)
        gradients.setflags(write=False)
        time_derivatives.setflags(write=False)

        def load() -> RowData:
            return rows, gradients, time_derivatives, self.leaves(parts)

        ranges: list[Prescription] = []
        offset = 0
        for _, kept, active in parts:
            if active is not None:
                ranges.extend((offset + a, offset + b, alpha) for a, b, alpha in active.prescribed)
                offset += len(active)
            else:
                assert kept is not None
                offset += int(kept.shape[0])
        if prescribed is not None and count:
            ranges.append((0, count, prescribed))
        return ActiveSet.lazy(h, count, load, tuple(ranges))

    def __repr__(self) -> str:
        sizes = [segment.size for segment in self._segments]
        return f"CompositePlan(runs of {sizes} children in R^{self._dim})"
