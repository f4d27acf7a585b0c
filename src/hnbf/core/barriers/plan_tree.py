"""A barrier tree flattened for :class:`~hnbf.core.barriers.plan.RowPlan` (compile time only).

:class:`_Builder` visits the tree once, with the negations pushed to the components: it numbers
the components (a leaf, or a point of a point set or a pair of a pairwise leaf) in depth-first
order, records each one's coefficients, sign, leaf path and the nodes above it, and lists the
min/max nodes; :func:`_heights` and :func:`_levels` group the nodes by height for the
``reduceat`` of a large tree. The whole story is in :mod:`hnbf.core.barriers.plan`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from hnbf._typing import FloatArray
from hnbf.core.barriers.active_set import LeafPath
from hnbf.core.barriers.base import Barrier
from hnbf.core.barriers.composition import AllOf, AnyOf, Not
from hnbf.core.barriers.leaves import (
    DiskBarrier,
    HalfSpaceBarrier,
    PairwiseSeparationBarrier,
    PointSetBarrier,
    SmoothLeaf,
)
from hnbf.core.barriers.mapped import IdentityMap, MappedBarrier
from hnbf.core.barriers.vectorized import VectorizedBarrier

IntArray = npt.NDArray[np.intp]

SMALL_TREE = 48
"""Components and nodes up to which a plan runs its structure in Python floats."""


@dataclass
class _Builder:
    """The tree flattened while it is visited (compile time only).

    Components get positions 0, 1, … in depth-first order; nodes and constants get
    provisional negative positions −1, −2, … (placed after the components at the end).
    Point sets are added as blocks, one array operation each, not point by point.
    """

    dim: int
    count: int = 0
    # (leaf path, whether it is a point set's: then each point appends its index) per block.
    paths: list[tuple[LeafPath, bool]] = field(default_factory=list)
    # (start, stop, the positions of the nodes above, root first) per block of components.
    ancestors: list[tuple[int, int, list[int]]] = field(default_factory=list)
    # (start, signed coefficient a_i, centres (k, p), signed offsets k_i (k,)) per block.
    quadratic: list[tuple[int, float, FloatArray, FloatArray]] = field(default_factory=list)
    linear: list[tuple[int, FloatArray, float]] = field(default_factory=list)
    # (start, sign, the leaf) per pairwise-separation block.
    pairs: list[tuple[int, float, PairwiseSeparationBarrier]] = field(default_factory=list)
    # Runs of components on one input: (start, the map φ or None for x itself) per run.
    runs: list[tuple[int, MappedBarrier | None]] = field(default_factory=list)
    frame: MappedBarrier | None = None
    smooth: list[tuple[int, float, SmoothLeaf]] = field(default_factory=list)
    # (start, sign, the leaf) per vectorised user family (K components, two calls).
    families: list[tuple[int, float, VectorizedBarrier]] = field(default_factory=list)
    # (signed op "min"/"max", or "const" with its value; children positions) per node.
    nodes: list[tuple[str, list[int] | range, float]] = field(default_factory=list)
    depths: list[int] = field(default_factory=list)

    def components(self, size: int, path: LeafPath, above: list[int], points: bool) -> int:
        """Number a block of ``size`` components (one leaf, or a point set's points)."""
        start = self.count
        if not self.runs or self.runs[-1][1] is not self.frame:
            self.runs.append((start, self.frame))
        self.count += size
        self.paths.append((path, points))
        self.ancestors.append((start, self.count, above))
        return start

    def block(self, size: int, sign: float, path: LeafPath, above: list[int]) -> tuple[int, int]:
        """A min (sign +1) or max (−1) node over a block of ``size`` > 0 components (a point
        set's points, a pairwise leaf's pairs): its position and the block's first component."""
        op = "min" if sign > 0.0 else "max"
        position = self.node(op, above)
        start = self.components(size, path, [*above, position], points=True)
        self.nodes[-position - 1] = (op, range(start, self.count), 0.0)
        return position, start

    def node(self, op: str, above: list[int], value: float = 0.0) -> int:
        self.nodes.append((op, [], value))
        self.depths.append(len(above))
        return -len(self.nodes)

    def children(self, position: int) -> list[int]:
        """The children list of the node at provisional ``position``."""
        children = self.nodes[-position - 1][1]
        assert isinstance(children, list)
        return children

    def visit(self, barrier: Barrier, sign: float, path: LeafPath, above: list[int]) -> int | None:
        """Flatten ``barrier`` under ``sign``; its (provisional) position, or None."""
        kind = type(barrier)
        if kind is Not:
            assert isinstance(barrier, Not)
            return self.visit(barrier.child, -sign, path, above)
        if kind is MappedBarrier:
            assert isinstance(barrier, MappedBarrier)
            if type(barrier.position_map) is IdentityMap:
                return self.visit(barrier.inner, sign, path, above)
            if self.frame is not None:  # a map of a map: walked
                return None
            self.frame = barrier  # the inner leaves are evaluated at p = φ(x)
            position = self.visit(barrier.inner, sign, path, above)
            self.frame = None
            return position
        if kind is AllOf or kind is AnyOf:
            assert isinstance(barrier, AllOf | AnyOf)
            op = "min" if (kind is AllOf) == (sign > 0.0) else "max"
            position = self.node(op, above)
            children = self.children(position)
            for index, child in enumerate(barrier.children):
                child_position = self.visit(child, sign, (*path, index), [*above, position])
                if child_position is None:
                    return None
                children.append(child_position)
            return position
        if kind is PointSetBarrier or kind is PairwiseSeparationBarrier:
            assert isinstance(barrier, PointSetBarrier | PairwiseSeparationBarrier)
            count = len(barrier)
            if count == 0:  # the min over no points or pairs: +∞, no rows
                return self.node("const", above, sign * np.inf)
            position, start = self.block(count, sign, path, above)
            if isinstance(barrier, PairwiseSeparationBarrier):
                self.pairs.append((start, sign, barrier))
            else:
                offsets = np.full(count, sign * _squared(barrier.radius))
                self.quadratic.append((start, sign, barrier.points, offsets))
            return position
        if kind is VectorizedBarrier:
            assert isinstance(barrier, VectorizedBarrier)
            if self.frame is not None:  # user callables under a map: walked
                return None
            position, start = self.block(len(barrier), sign, path, above)
            self.families.append((start, sign, barrier))
            return position
        if kind is DiskBarrier:
            assert isinstance(barrier, DiskBarrier)
            i = self.components(1, path, above, points=False)
            offset = np.array([sign * _squared(barrier.radius)])
            self.quadratic.append((i, sign, barrier.center.reshape(1, -1), offset))
            return i
        if kind is HalfSpaceBarrier:
            assert isinstance(barrier, HalfSpaceBarrier)
            i = self.components(1, path, above, points=False)
            self.linear.append((i, sign * barrier.normal, sign * barrier.offset))
            return i
        if (
            isinstance(barrier, SmoothLeaf)
            and kind._collect is SmoothLeaf._collect
            and self.frame is None  # user callables under a map: walked
        ):
            i = self.components(1, path, above, points=False)
            self.smooth.append((i, sign, barrier))
            return i
        return None


def _squared(radius: float) -> float:
    """r² as r·r: the correctly rounded square, as ``r**2``, but +∞ where ``**`` raises."""
    return radius * radius


def _heights(built: _Builder) -> tuple[list[int], list[int]]:
    """The nodes deepest first, and every position's height (components: 0)."""
    count = built.count
    height = [0] * (count + len(built.nodes))
    order = sorted(range(len(built.nodes)), key=lambda j: -built.depths[j])
    for j in order:  # deepest first: children are done before their parent
        op, children, _ = built.nodes[j]
        if op != "const":  # components (c ≥ 0) are of height 0
            below = [height[count - c - 1] for c in children if c < 0]
            height[count + j] = 1 + max(below, default=0)
    return order, height


def _levels(
    built: _Builder, height: list[int], place: Callable[[int], int]
) -> tuple[tuple[np.ufunc, IntArray, IntArray, IntArray], ...]:
    """One (ufunc, gathered children, segment starts, targets) per height and kind, bottom-up:
    ``values[targets] = ufunc.reduceat(values[gathered], starts)``."""
    count = built.count
    levels: list[tuple[np.ufunc, IntArray, IntArray, IntArray]] = []
    for level in range(1, max(height, default=0) + 1):
        for op, reduce in (("min", np.minimum), ("max", np.maximum)):
            group = [
                j
                for j, (kind, _, _) in enumerate(built.nodes)
                if kind == op and height[count + j] == level
            ]
            if not group:
                continue
            gather: list[int] = []
            starts: list[int] = []
            for j in group:
                starts.append(len(gather))
                children = built.nodes[j][1]
                gather.extend(children if type(children) is range else map(place, children))
            targets = np.array([count + j for j in group], dtype=np.intp)
            levels.append(
                (reduce, np.array(gather, dtype=np.intp), np.array(starts, dtype=np.intp),
                 targets)
            )  # fmt: skip
    return tuple(levels)
