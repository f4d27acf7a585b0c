"""A barrier tree compiled once into a flat plan of array operations (issue 10).

:meth:`Barrier.almost_active` walks the tree at every call: a Python call per node and leaf.
A :class:`RowPlan` is built once from the tree and computes the same almost-active rows with a
handful of numpy operations per call, whatever the number of leaves.

What it stacks. With negations pushed to the components (De Morgan), every component i of
the tree (a smooth leaf, or one point of a point set) has a sign s_i = ±1 and a signed value
w_i = s_i h_i. The closed-form leaves share one vectorised expression

    w_i = a_i ‖y − c_i‖² + n_iᵀy − k_i,        ∇_y w_i = 2 a_i (y − c_i) + n_i,   ∂w_i/∂t = 0,

with a disk or a point (centre c, radius r) a_i = s_i, n_i = 0, k_i = s_i r², and a half-space
(normal n, offset b) a_i = 0, n_i = s_i n, k_i = s_i b; a term absent from every component is
not computed. The input y is the state x, or, below a ``MappedBarrier(h, φ)``, the output
p = φ(x), evaluated once per call, with the gradient rows times J_φ(x) (the chain rule of
:class:`~hnbf.core.barriers.MappedBarrier`); identity maps are transparent. The pairs of a
:class:`~hnbf.PairwiseSeparationBarrier` are components too, w_q = s_q (‖y_F − y_S‖² − d_q²)
with F, S the (Q, p) index arrays of each pair's two points: all pairs of one point dimension
in one gather-subtract-square-sum, and the gradient rows of the kept pairs only, 2 s_q (y_F −
y_S) scattered into the columns F and its negative into S. A flat ∧ or ∨ of disks and points
of one sign (an obstacle field, on x or on p) has its own kernel, and so has one of pairs
(robots kept apart). Any other smooth
leaf (a :class:`SmoothBarrier` with user callables) is called as the walk calls it: its value
at every call, its gradient and ∂h/∂t only when its row is kept (the gradients of all kept
user leaves are checked as one block). A :class:`~hnbf.VectorizedBarrier` is a block of K
components as a point set is: its values callable fills them at every call, its gradients
callable the kept rows only (one call each, whatever K), and a tree that is one such leaf
has its own kernel.

What it resolves. A min node under an odd number of negations is a max of the signed values
(−min(−w) = max w), so every node N has a signed value w_N = s_N v_N that is a plain min or
max of its children's. The root's value is h = w_root, and the walk's rule of
:meth:`Barrier.almost_active` becomes one test: a node or component is near when
|w − h| ≤ ε, and component i gives its row (w_i, ∇w_i, ∂w_i/∂t) when it and every node on
its path are near (the root always is). A small tree (at most :data:`SMALL_TREE` components
and nodes) runs this structure in Python floats, the walk's own floats; a larger one groups
the nodes by height (one gather and one ``reduceat`` per height and kind) and tests a
(components, depth) index table with one gather and an ``all``. Rows come in the walk's
depth-first order with the walk's leaf paths. A state where a stacked value is NaN
(‖y − c‖² = ∞, so 0·∞ in a row with a_i = 0) is left to the walk.

What it does not compile: a map below another map, a user callable below a map,
:class:`~hnbf.HybridBarrier` nodes (their tree changes at every switch; a filter compiles
one plan per mode instead, :class:`PlanCache`) and any other barrier class;
:func:`compile_plan` returns ``None`` for such a tree and the caller walks it
(:meth:`Barrier.almost_active`), which is always correct.

What a switch compiles. A hybrid mode whose root is an ∧ or ∨ of children met in earlier
modes is a :class:`CompositePlan` of plans of runs of its children, cached by their
identities (:class:`PlanCache`): a scan's ``static_map & PointSetBarrier(points)`` compiles
the points only. Each run's plan gives its root value (:meth:`RowPlan.prepare`), then its rows
against the whole tree's root value h (:meth:`RowPlan.finish`, ``root=h``), the walk's rule.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from hnbf import _jit
from hnbf._typing import ArrayLike, FloatArray
from hnbf.core.barriers.active_set import ActiveSet, LeafPath, Prescription, RowCollector, RowData
from hnbf.core.barriers.base import Barrier
from hnbf.core.barriers.composition import AllOf, AnyOf, Not
from hnbf.core.barriers.leaves import (
    DiskBarrier,
    HalfSpaceBarrier,
    PairwiseSeparationBarrier,
    PointSetBarrier,
    SmoothBarrier,
    SmoothLeaf,
    pair_gradients,
)
from hnbf.core.barriers.mapped import IdentityMap, MappedBarrier
from hnbf.core.barriers.vectorized import VectorizedBarrier

IntArray = npt.NDArray[np.intp]

SMALL_TREE = 48
"""Components and nodes up to which a plan runs its structure in Python floats."""

DENSE_PAIR_ENTRIES = 4096
"""Pairs × state dimension up to which the flat pair kernel builds every pair's gradient row
(two flat scatters) and gathers the kept ones; above, it scatters the kept rows only."""

_empty = np.empty
_minimum = np.minimum.reduce  # ufunc reductions: less per-call overhead than ndarray.min/max
_maximum = np.maximum.reduce

_FLOAT_EXTREMES = 32
"""Values of a flat kernel up to which its min and max are taken in Python floats."""

PlanRows = tuple[float, FloatArray, FloatArray, FloatArray, IntArray]
"""(h, signed values (k,), gradients (k, n), ∂h/∂t (k,), kept component indices (k,))."""

KernelRows = tuple[int, float, FloatArray, FloatArray, IntArray]
"""A compiled flat kernel's (k, h, values, gradients, kept); k < 0: undecided."""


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


def _gradient_function(leaf: SmoothLeaf) -> Callable[[FloatArray, float], ArrayLike]:
    """The raw gradient callable of a user barrier (checked in blocks), else the checked one."""
    return leaf.gradient_function if type(leaf) is SmoothBarrier else leaf._gradient


def _time_function(leaf: SmoothLeaf) -> Callable[[FloatArray, float], float] | None:
    """∂h/∂t of a leaf, or None when it is identically 0 (a user barrier without one)."""
    if type(leaf) is SmoothBarrier and leaf.time_derivative_function is None:
        return None
    return leaf._time_derivative


def _indices(values: IntArray) -> IntArray | slice:
    """Ascending positions as a slice when they are a contiguous run, else as an array."""
    values = values.astype(np.intp)
    if values.shape[0] and values[-1] - values[0] == values.shape[0] - 1:
        return slice(int(values[0]), int(values[-1]) + 1)
    return values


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


RunState = tuple[FloatArray | None, tuple[FloatArray, ...]]
"""What a run's values leave for its gradients: D = y − C (None: no disk), and each pair
group's differences y_F − y_S."""


class Prepared:
    """The first half of :meth:`RowPlan.evaluate` (:meth:`RowPlan.prepare`) for the second.

    Attributes:
        h: the tree's own root value w_root.
        values: every signed value (the components, then the nodes of a large tree), or
            None where one is NaN: the rows are then the walk's.
        deltas: each run's state for its gradients (:data:`RunState`); for a flat kernel,
            one entry (y − C or y_F − y_S, and y for the pairs).
        listed: a small tree's values in Python floats (components, nodes); empty
            otherwise.
    """

    __slots__ = ("deltas", "h", "listed", "values")

    def __init__(
        self,
        h: float,
        values: FloatArray | None,
        deltas: list[RunState],
        listed: tuple[float, ...],
    ) -> None:
        self.h, self.values, self.deltas, self.listed = h, values, deltas, listed


def walk(
    barrier: Barrier,
    x: FloatArray,
    t: float,
    eps: float,
    root: float | None = None,
    value: float | None = None,
) -> ActiveSet:
    """:meth:`Barrier.almost_active` at a validated (x, t), against ``root`` when given.

    With an outer root value h (``barrier`` a subtree of a larger tree, under the signs
    above it), the subtree's own signed value w (``value`` when the caller has it) is tested
    first, |w − h| ≤ ε, then every node and component below it, as the walk of the larger
    tree tests them (``RowCollector.root`` = h).
    """
    rows = RowCollector(barrier.dim)
    if root is not None:
        if value is None:
            value = barrier._value(x, t)
        if not abs(value - root) <= eps:
            return rows.finish(value)
        rows.root = root
    return rows.finish(barrier._collect(x, t, eps, 1.0, (), rows))


class _Pairs:
    """The pairs of one point dimension p in a run: w_q = s_q (‖y_{F_q} − y_{S_q}‖² − d_q²).

    F, S are (Q, p) index arrays into y (the first and second point of every pair), gathered
    and subtracted in one expression, the expression of :class:`PairwiseSeparationBarrier`;
    ∇_y w_q is 2 s_q (y_F − y_S) in the columns F_q and its negative in S_q.
    """

    __slots__ = (
        "dense", "entries", "first", "flat_first", "flat_second", "local", "offsets", "position",
        "second", "signs", "uniform", "width",
    )  # fmt: skip

    def __init__(
        self, blocks: list[tuple[int, float, PairwiseSeparationBarrier]], size: int, width: int
    ) -> None:
        self.local = np.concatenate(
            [np.arange(start, start + len(leaf), dtype=np.intp) for start, _, leaf in blocks]
        )
        self.first = np.concatenate([leaf.pair_columns[0] for _, _, leaf in blocks])
        self.second = np.concatenate([leaf.pair_columns[1] for _, _, leaf in blocks])
        signs = np.concatenate([np.full(len(leaf), sign) for _, sign, leaf in blocks])
        self.signs = signs  # s_q = ±1, and the signed offsets s_q d_q² (d·d, never **)
        self.offsets = signs * np.concatenate([leaf.squared_distances for _, _, leaf in blocks])
        self.uniform = bool(np.all(signs == 1.0))
        self.position = np.full(size, -1, dtype=np.intp)  # run row -> pair q (−1: none)
        count = self.local.shape[0]
        self.position[self.local] = np.arange(count)
        # Every pair's gradient row in one flat (Q·width,) array: the entries of F and S.
        self.width = width  # the dimension of y
        rows = np.arange(count, dtype=np.intp)[:, None] * width
        self.flat_first = (rows + self.first).ravel()
        self.flat_second = (rows + self.second).ravel()
        self.entries = count * width
        self.dense = self.entries <= DENSE_PAIR_ENTRIES

    def every_gradient(self, delta: FloatArray, scale: float) -> FloatArray:
        """All Q gradient rows (Q, width): ``scale``·(y_F − y_S) in F, its negative in S."""
        gradients = np.zeros(self.entries)
        scaled = delta.ravel() * scale
        gradients[self.flat_first] = scaled
        gradients[self.flat_second] = -scaled
        return gradients.reshape(-1, self.width)

    def values(self, y: FloatArray) -> tuple[FloatArray, FloatArray]:
        """The signed values w (Q,) and the differences y_F − y_S (Q, p) at y."""
        delta = y[self.first] - y[self.second]
        squared: FloatArray = np.add.reduce(delta * delta, axis=1)
        if not self.uniform:
            squared *= self.signs
        return squared - self.offsets, delta

    def scatter(self, gradients: FloatArray, delta: FloatArray, local: IntArray) -> None:
        """Write ∇_y w of the pairs among the rows ``local`` of ``gradients`` (zero there)."""
        which = self.position[local]
        rows = np.flatnonzero(which >= 0)
        if not rows.shape[0]:
            return
        q = which[rows]
        scaled = 2.0 * delta[q]
        if not self.uniform:
            scaled *= self.signs[q][:, None]
        gradients[rows[:, None], self.first[q]] = scaled
        gradients[rows[:, None], self.second[q]] = -scaled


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
            if k == count:
                return h, rows, gradients, self.still, self.every
            if k >= 0:
                return h, rows[:k], gradients[:k], np.zeros(k), kept[:k]
        values, delta, extra = self.values(x)
        return self.rows(x, values, delta, extra, eps, None)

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
            squared = np.dot(delta * delta, ones)
        values: FloatArray = squared - offsets if sign > 0.0 else offsets - squared
        return values, delta, extra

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
        it; without it, both extremes are found here, in Python floats for a few w none of
        which is NaN (Python's min and max are then numpy's).
        """
        sign, is_min = self.sign, self.is_min
        extremes = None
        if h is None and root is None and values.shape[0] <= _FLOAT_EXTREMES:
            listed = values.tolist()
            if not math.isnan(sum(listed)):  # no NaN: Python's min and max are numpy's
                extremes = min(listed), max(listed)
        if extremes is not None:
            low, high = extremes
            h = low if is_min else high
            every = high - low <= eps
            kept = self.every if every else np.flatnonzero(
                values - h <= eps if is_min else h - values <= eps
            )  # fmt: skip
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


class _Run:
    """The stacked components [start, stop) that share one input y: x, or p = φ(x).

    Their rows of w = a‖y − c‖² + nᵀy − k (zeros where a kind is absent, and for the user
    leaves and the pairs, whose values are set apart), with ∇_y w = 2a(y − c) + n, times
    J_φ(x) under a map; the pairs grouped by point dimension (:class:`_Pairs`).
    """

    __slots__ = (
        "centers", "coefficients", "linear", "mapped", "normals", "offsets", "pairs",
        "quadratic", "start", "stop", "unit",
    )  # fmt: skip

    def __init__(self, built: _Builder, start: int, stop: int, mapped: MappedBarrier | None):
        self.start, self.stop, self.mapped = start, stop, mapped
        p = built.dim if mapped is None else mapped.inner.dim
        size = stop - start
        self.coefficients, self.centers = np.zeros(size), np.zeros((size, p))
        self.normals, self.offsets = np.zeros((size, p)), np.zeros(size)
        quadratic = 0
        for first, a, block, block_offsets in built.quadratic:
            if start <= first < stop:
                rows = slice(first - start, first - start + block.shape[0])
                self.coefficients[rows], self.centers[rows] = a, block
                self.offsets[rows] = block_offsets
                quadratic += block.shape[0]
        linear = 0
        for i, normal, offset in built.linear:
            if start <= i < stop:
                self.normals[i - start], self.offsets[i - start] = normal, offset
                linear += 1
        self.quadratic, self.linear = quadratic > 0, linear > 0
        self.unit = quadratic == size and bool(np.all(self.coefficients == 1.0))
        groups: dict[int, list[tuple[int, float, PairwiseSeparationBarrier]]] = {}
        for first, sign, leaf in built.pairs:
            if start <= first < stop:
                groups.setdefault(leaf.point_dim, []).append((first - start, sign, leaf))
        self.pairs = tuple(_Pairs(blocks, size, p) for blocks in groups.values())

    def values(self, y: FloatArray) -> tuple[FloatArray, RunState]:
        """The signed values w (stop − start,) at y, and what the gradients need."""
        if self.quadratic:
            delta: FloatArray | None = y - self.centers
            assert delta is not None
            values: FloatArray = np.add.reduce(delta * delta, axis=1)
            if not self.unit:
                values *= self.coefficients
            if self.linear:
                values += self.normals @ y
            values -= self.offsets
        elif self.linear:
            values, delta = self.normals @ y - self.offsets, None
        else:
            values, delta = np.zeros(self.stop - self.start), None
        differences = []
        for group in self.pairs:
            part, difference = group.values(y)
            values[group.local] = part
            differences.append(difference)
        return values, (delta, tuple(differences))

    def gradients(self, state: RunState, local: IntArray) -> FloatArray:
        """∇_y w of the rows ``local`` (indices from ``start``), shape (k, p)."""
        delta, differences = state
        if delta is not None:
            if self.unit:
                gradients: FloatArray = 2.0 * delta[local]
            else:
                gradients = (2.0 * self.coefficients[local])[:, None] * delta[local]
            if self.linear:
                gradients += self.normals[local]
        elif self.linear:
            gradients = self.normals[local]
        else:
            gradients = np.zeros((local.shape[0], self.centers.shape[1]))
        for group, difference in zip(self.pairs, differences, strict=True):
            group.scatter(gradients, difference, local)
        return gradients


class RowPlan:
    """The almost-active rows of one barrier tree, compiled (see the module docstring).

    Build it with :func:`compile_plan`. :meth:`evaluate` gives what
    ``barrier.almost_active(x, t, eps)`` gives, for a validated state: the same rows in the
    same order, with the same leaf paths (:meth:`leaves`), under the same rule.
    """

    __slots__ = (
        "_ancestors",
        "_barrier",
        "_chains",
        "_count",
        "_dim",
        "_disks",
        "_every",
        "_families",
        "_family",
        "_flat",
        "_index",
        "_kernel",
        "_levels",
        "_main",
        "_path_block",
        "_path_point",
        "_paths",
        "_program",
        "_root",
        "_root_op",
        "_run_starts",
        "_runs",
        "_slots",
        "_smooth",
        "_smooth_at",
        "_smooth_gradients",
        "_smooth_index",
        "_smooth_signs",
        "_smooth_time",
        "_still",
        "_template",
    )

    def __init__(self, barrier: Barrier, built: _Builder, root: int, small: int) -> None:
        self._barrier = barrier
        self._index: dict[LeafPath, int] | None = None
        count = built.count
        self._dim = built.dim
        self._count = count

        def place(position: int) -> int:  # nodes and constants follow the components
            return count - position - 1 if position < 0 else position

        self._root = place(root)
        # Leaf paths, built only for the rows read: each component's block and point index.
        self._paths = tuple(path for path, _ in built.paths)
        sizes = [stop - start for start, stop, _ in built.ancestors]
        self._path_block = np.repeat(np.arange(len(sizes), dtype=np.intp), sizes)
        self._path_point = np.concatenate(
            [
                np.arange(size, dtype=np.intp) if points else np.full(size, -1, dtype=np.intp)
                for size, (_, points) in zip(sizes, built.paths, strict=True)
            ]
            or [np.zeros(0, dtype=np.intp)]
        )
        template = np.zeros(count + len(built.nodes))
        for number, (op, _, value) in enumerate(built.nodes):
            if op == "const":
                template[count + number] = value
        self._template = template
        # Runs of components on one input (x, or p = φ(x) under a map), in order.
        runs = built.runs or [(0, None)]  # no component at all: one empty run
        run_starts = [start for start, _ in runs]
        self._runs = tuple(
            _Run(built, start, stop, mapped)
            for (start, mapped), stop in zip(runs, [*run_starts[1:], count], strict=True)
        )
        self._run_starts = np.array([*run_starts, count], dtype=np.intp)
        self._main = self._runs[0] if len(runs) == 1 and runs[0][1] is None else None
        # User smooth leaves: their value, gradient and ∂h/∂t callables, called one by one.
        smooth = built.smooth
        self._smooth = tuple(leaf for _, _, leaf in smooth)
        self._smooth_at = _indices(np.array([i for i, _, _ in smooth])) if smooth else None
        signs = [sign for _, sign, _ in smooth]
        self._smooth_signs = None if all(sign > 0.0 for sign in signs) else np.array(signs)
        self._smooth_index = {i: j for j, (i, _, _) in enumerate(smooth)}
        self._smooth_gradients = tuple(_gradient_function(leaf) for leaf in self._smooth)
        self._smooth_time = tuple(_time_function(leaf) for leaf in self._smooth)
        # Vectorised user families: (start, stop, sign, leaf), two calls for K components.
        self._families = tuple(
            (start, start + len(leaf), sign, leaf) for start, sign, leaf in built.families
        )
        self._every = np.arange(count, dtype=np.intp)
        self._still = np.zeros(count)  # ∂h/∂t of every row of a flat kernel, shared: read-only
        self._still.setflags(write=False)
        # One min or max over components only (the common flat tree): no tables needed.
        root_node = built.nodes[-root - 1] if root < 0 else None
        # (Its children are then the components 0, …, K − 1 in depth-first order.)
        self._flat = (
            root_node is not None
            and root_node[0] != "const"
            and len(root_node[1]) == count
            and (type(root_node[1]) is range or all(c >= 0 for c in root_node[1]))
        )
        self._root_op = root_node[0] if root_node is not None else "leaf"
        # A flat kernel also takes a root whose children are point sets (or pairwise leaves)
        # of its own kind, min under a min: a component with |w_i − h| ≤ ε has its node's
        # min w ≤ w_i within ε too (and ≥ h), so the node's test is implied; an empty one is
        # the root's neutral ±∞.
        kernel = self._flat
        if root_node is not None and not kernel and root_node[0] in ("min", "max"):
            neutral = math.inf if root_node[0] == "min" else -math.inf
            kernel = all(
                c >= 0
                or (
                    built.nodes[-c - 1][0] == root_node[0] and type(built.nodes[-c - 1][1]) is range
                )
                or (built.nodes[-c - 1][0] == "const" and built.nodes[-c - 1][2] == neutral)
                for c in root_node[1]
            )
        # A flat min or max of disks and points of one sign (the common obstacle field), or
        # of the pairs of one pairwise leaf, or of several of one point dimension and sign
        # (robots kept apart): one kernel (:class:`_FlatKernel`).
        self._kernel: _FlatKernel | None = None
        self._disks: tuple[float, bool] | None = None  # (σ, under a min) of a disk kernel
        only = self._runs[0]  # on x, or on p = φ(x) for a mapped obstacle field
        if (
            kernel
            and len(self._runs) == 1
            and not only.linear
            and not smooth
            and not built.families
        ):
            is_min = self._root_op == "min"
            if (
                only.quadratic
                and not only.pairs
                and bool((only.coefficients == only.coefficients[0]).all())  # one sign
            ):
                sign = float(only.coefficients[0])  # w_i = σ(‖y − c_i‖² − r_i²)
                self._kernel = _FlatKernel(
                    sign, is_min, sign * only.offsets, only.mapped, self._every, self._still,
                    centers=only.centers,
                )  # fmt: skip
                self._disks = (sign, is_min)
            elif (
                not only.quadratic
                and len(only.pairs) == 1
                and bool((only.pairs[0].signs == only.pairs[0].signs[0]).all())  # one sign
            ):
                group = only.pairs[0]
                sign = float(group.signs[0])  # w_q = σ(‖y_F − y_S‖² − d_q²)
                self._kernel = _FlatKernel(
                    sign, is_min, sign * group.offsets, only.mapped, self._every, self._still,
                    pairs=group,
                )  # fmt: skip
        # The whole tree one vectorised family under a sign σ: w = σ h_k, a min (σ = 1) or a
        # max (σ = −1) of its K components, with its own kernel in :meth:`evaluate`.
        self._family: tuple[float, VectorizedBarrier] | None = None
        if (
            self._flat
            and len(built.families) == 1
            and built.families[0][0] == 0
            and len(built.families[0][2]) == count
        ):
            self._family = (built.families[0][1], built.families[0][2])
        # A flat kernel needs no structure: a point set's plan, compiled at every scan, is
        # built without the program, the chains and the tables it would not read.
        self._levels: tuple[tuple[np.ufunc, IntArray, IntArray, IntArray], ...] = ()
        self._program: tuple[tuple[int, Callable[..., float], tuple[int, ...]], ...] | None = None
        self._slots: list[float] = []
        self._chains: tuple[tuple[int, ...], ...] = ()
        self._ancestors = np.zeros((count, 1), dtype=np.intp)
        if self._kernel is None:
            # Heights: a node's children are all lower, so one pass per height, bottom-up.
            order, height = _heights(built)
            self._levels = _levels(built, height, place)
            # A small tree runs its structure in Python floats (a numpy call costs more than a
            # handful of float operations): the nodes deepest first, then each component's chain
            # of positions (itself and its nodes below the root).
            size = count + len(built.nodes)
            if size <= small:
                self._program = tuple(
                    (count + j, min if built.nodes[j][0] == "min" else max,
                     tuple(map(place, built.nodes[j][1])))
                    for j in order
                    if built.nodes[j][0] != "const"
                )  # fmt: skip
            self._slots = template[count:].tolist()
            self._chains = tuple(
                (i, *(place(position) for position in above[1:]))
                for start, stop, above in built.ancestors
                for i in range(start, stop)
            ) if size <= small else ()  # fmt: skip
            # The root is near by definition; a component is kept when every entry of its row
            # of the (components, depth) table is near (padded with the root).
            depth = max([1, *(len(above) for *_, above in built.ancestors)])
            table = np.full((count, depth), self._root, dtype=np.intp)
            for start, stop, above in built.ancestors:
                table[start:stop, 0] = np.arange(start, stop)
                table[start:stop, 1 : len(above)] = [place(position) for position in above[1:]]
            self._ancestors = table

    @property
    def dim(self) -> int:
        """State dimension n."""
        return self._dim

    @property
    def components(self) -> int:
        """Number of components (smooth leaves and points): the most rows a call can keep."""
        return self._count

    @property
    def stacked(self) -> int:
        """Number of components evaluated in the vectorised expression (not user callables)."""
        return self._count - len(self._smooth) - sum(len(leaf) for *_, leaf in self._families)

    def _components(self, x: FloatArray, t: float) -> tuple[FloatArray, list[RunState]]:
        """The signed values w (K,) of the components and each run's state for its gradients."""
        main = self._main
        if main is not None:
            values, delta = main.values(x)
            deltas = [delta]
        else:
            parts, deltas = [], []
            for run in self._runs:
                y = x if run.mapped is None else run.mapped._position(x)
                part, delta = run.values(y)
                parts.append(part)
                deltas.append(delta)
            values = np.concatenate(parts)
        for start, stop, sign, family in self._families:
            found_values = family._values(x, t)
            values[start:stop] = found_values if sign > 0.0 else -found_values
        where = self._smooth_at
        if where is not None:
            found = [leaf._value(x, t) for leaf in self._smooth]
            signs = self._smooth_signs
            values[where] = found if signs is None else signs * found
        return values, deltas

    def _values(self, x: FloatArray, t: float) -> tuple[FloatArray, list[RunState]]:
        """Every signed value (components, then nodes and constants) and each run's state."""
        components, delta = self._components(x, t)
        values = self._template.copy()
        values[: self._count] = components
        for reduce, gather, starts, targets in self._levels:
            values[targets] = reduce.reduceat(values[gather], starts)
        return values, delta

    def evaluate(self, x: FloatArray, t: float, eps: float, root: float | None = None) -> PlanRows:
        """The almost-active rows at a validated (x, t) and margin ε ≥ 0.

        Args:
            x: the state.
            t: the time.
            eps: the margin ε.
            root: the value h that every node and component on a kept path is tested
                against, |w − h| ≤ ε; ``None`` (the default) is this tree's own root value.
                A :class:`CompositePlan` passes the root value of the tree this one is a
                subtree of (the walk's ``RowCollector.root``).

        Returns:
            (h, values, gradients, time derivatives, kept): this tree's own root value, the
            signed rows of the kept components and their indices (for :meth:`leaves`).
        """
        if root is None and self._family is not None:  # one vectorised family: two calls
            return self._family_rows(x, t, eps, *self._family)
        if root is None and self._kernel is not None:  # one flat kernel: no Prepared
            flat = self._kernel.evaluate(x, eps)
            if flat[0] != flat[0]:  # a NaN w (‖y − c‖² overflowed against r² = ∞): walked
                return self._walked(x, t, eps, None)
            return flat
        return self.finish(self.prepare(x, t), x, t, eps, root)

    def _family_rows(
        self, x: FloatArray, t: float, eps: float, sign: float, family: VectorizedBarrier
    ) -> PlanRows:
        """:meth:`evaluate` of a tree that is one vectorised family under a sign σ: w_k = σ h_k,
        h = min w under σ = 1 (max under σ = −1), k kept when |w_k − h| ≤ ε, one-sided (every
        w_k is on one side of h), the gradient rows and ∂h/∂t of the kept ones only. The
        values are checked finite by the family, so no NaN reaches the comparisons."""
        values = family._values(x, t)
        if sign > 0.0:
            h = float(_minimum(values))
            spread = float(_maximum(values)) - h
        else:
            values = -values
            h = float(_maximum(values))
            spread = h - float(_minimum(values))
        every = spread <= eps
        if every:
            kept = self._every
        else:
            kept = np.flatnonzero(values - h <= eps if sign > 0.0 else h - values <= eps)
            values = values[kept]
        gradients = family._gradients(x, t)
        if not every:
            gradients = gradients[kept]
        if sign < 0.0:
            gradients = -gradients
        if family.has_time_derivatives:
            rates = family._time_derivatives(x, t)
            rates = rates if every else rates[kept]
            return h, values, gradients, rates if sign > 0.0 else -rates, kept
        return h, values, gradients, self._still if every else np.zeros(kept.shape[0]), kept

    @property
    def time_invariant(self) -> bool:
        """Whether every row's ∂h_i/∂t is 0 at every (x, t): no user leaf has a ∂h/∂t."""
        return all(derivative is None for derivative in self._smooth_time) and not any(
            family.has_time_derivatives for *_, family in self._families
        )

    def prepare(self, x: FloatArray, t: float) -> Prepared:
        """The first half of :meth:`evaluate`: every signed value, and the root's w_root."""
        kernel = self._kernel
        if kernel is not None:
            values, delta, extra = kernel.values(x)
            h = float(_minimum(values)) if kernel.is_min else float(_maximum(values))
            if h != h:  # a NaN w: the walk decides (finish walks when values is None)
                return Prepared(self._barrier._value(x, t), None, [(delta, extra)], ())
            return Prepared(h, values, [(delta, extra)], ())
        if self._program is not None:
            components, deltas = self._components(x, t)
            listed = components.tolist()
            if math.isnan(sum(listed)):  # a NaN (or +∞ and −∞) among them: walked
                return Prepared(self._barrier._value(x, t), None, deltas, ())
            listed += self._slots
            for target, reduce, children in self._program:
                listed[target] = reduce([listed[c] for c in children])
            return Prepared(listed[self._root], components, deltas, tuple(listed))
        values, deltas = self._values(x, t)
        if np.isnan(values[: self._count]).any():
            return Prepared(self._barrier._value(x, t), None, deltas, ())
        return Prepared(float(values[self._root]), values, deltas, ())

    def finish(
        self, prepared: Prepared, x: FloatArray, t: float, eps: float, root: float | None
    ) -> PlanRows:
        """The second half of :meth:`evaluate`: the rows kept against ``root`` (or w_root)."""
        values = prepared.values
        if values is None:
            return self._walked(x, t, eps, root, prepared.h)
        own = root is None
        h = prepared.h if root is None else root
        if not own and not abs(prepared.h - h) <= eps:  # the root is on every path: none
            return prepared.h, np.zeros(0), np.zeros((0, self._dim)), np.zeros(0), self._every[:0]
        kernel = self._kernel
        if kernel is not None:
            delta, extra = prepared.deltas[0]
            assert delta is not None
            return kernel.rows(x, values, delta, extra, eps, root, prepared.h)
        if self._program is not None:
            kept = self._kept_small(prepared.listed, h, eps, own)
            return (prepared.h, values[kept], *self._gradients(x, t, kept, prepared.deltas), kept)
        if own and self._root_op == "leaf":
            kept = self._every
        elif not math.isfinite(h):  # no finite w has |w − h| ≤ ε, and ∞ − ∞ is NaN
            kept = self._every[:0]
        elif self._flat:
            kept = np.flatnonzero(np.abs(values[: self._count] - h) <= eps)
        else:
            near = np.abs(values - h) <= eps
            if own:
                near[self._root] = True
            kept = np.flatnonzero(near[self._ancestors].all(axis=1))
        return (prepared.h, values[kept], *self._gradients(x, t, kept, prepared.deltas), kept)

    def _walked(
        self, x: FloatArray, t: float, eps: float, root: float | None, value: float | None = None
    ) -> PlanRows:
        """The walk's rows in :meth:`evaluate`'s form, for a state where a component's value
        is NaN (‖y − c‖² overflows, and a·‖y − c‖² is 0·∞ in a row with a = 0): the walk then
        decides, as without a plan (``value``: the tree's own, when :meth:`prepare` found
        it). Infinite values need no help: the plan compares them as the walk does."""
        active = walk(self._barrier, x, t, eps, root, value)
        if self._index is None:
            self._index = {path: i for i, path in enumerate(self.leaves(self._every))}
        index = self._index
        kept = np.array([index[path] for path in active.leaves], dtype=np.intp)
        return (
            active.value, active.values.copy(), active.gradients.copy(),
            active.time_derivatives.copy(), kept,
        )  # fmt: skip

    def _kept_small(self, values: tuple[float, ...], h: float, eps: float, own: bool) -> IntArray:
        """The kept components of a small tree, in Python floats (the walk's floats)."""
        if own and self._root_op == "leaf":
            return self._every
        if not math.isfinite(h):
            return self._every[:0]
        near = [abs(v - h) <= eps for v in values]
        check = near.__getitem__
        kept = [chain[0] for chain in self._chains if all(map(check, chain))]
        return np.array(kept, dtype=np.intp)

    def _gradients(
        self, x: FloatArray, t: float, kept: IntArray, deltas: list[RunState]
    ) -> tuple[FloatArray, FloatArray]:
        """Signed gradients (k, n) and ∂h/∂t (k,) of the kept rows: 2a_i(y − c_i) + n_i,
        times J_φ(x) in a run under a map φ (the chain rule of :class:`MappedBarrier`)."""
        k = kept.shape[0]
        main = self._main
        if main is not None:
            gradients = main.gradients(deltas[0], kept)
        else:
            gradients = np.empty((k, self._dim))
            bounds = np.searchsorted(kept, self._run_starts).tolist()
            for number, run in enumerate(self._runs):
                low, high = bounds[number], bounds[number + 1]
                if low == high:
                    continue
                block = run.gradients(deltas[number], kept[low:high] - run.start)
                if run.mapped is not None:
                    block = block @ run.mapped._jacobian(x)
                gradients[low:high] = block
        time_derivatives = np.zeros(k)
        if self._families:
            self._family_gradients(x, t, kept, gradients, time_derivatives)
        if self._smooth_at is not None:
            index = self._smooth_index
            rows, chosen = [], []
            for row, i in enumerate(kept.tolist()):
                j = index.get(i)
                if j is not None:
                    rows.append(row)
                    chosen.append(j)
            if not chosen:
                return gradients, time_derivatives
            gradients[rows] = self._smooth_rows(x, t, chosen)
            timed = self._smooth_time
            signs = self._smooth_signs
            for row, j in zip(rows, chosen, strict=True):
                derivative = timed[j]
                if derivative is not None:
                    sign = 1.0 if signs is None else float(signs[j])
                    time_derivatives[row] = sign * derivative(x, t)
        return gradients, time_derivatives

    def _family_gradients(
        self,
        x: FloatArray,
        t: float,
        kept: IntArray,
        gradients: FloatArray,
        time_derivatives: FloatArray,
    ) -> None:
        """Write the signed gradient rows and ∂h/∂t of the kept components of every
        vectorised family into ``gradients`` and ``time_derivatives`` (``kept`` ascending):
        one call of each callable per family with a kept component."""
        for start, stop, sign, family in self._families:
            low, high = np.searchsorted(kept, (start, stop)).tolist()
            if low == high:
                continue
            local = kept[low:high] - start
            block = family._gradients(x, t)[local]
            gradients[low:high] = block if sign > 0.0 else -block
            if family.has_time_derivatives:
                rates = family._time_derivatives(x, t)[local]
                time_derivatives[low:high] = rates if sign > 0.0 else -rates

    def _smooth_rows(self, x: FloatArray, t: float, chosen: list[int]) -> FloatArray:
        """The signed gradients of the user leaves ``chosen``, checked once as one block.

        A block that is not a finite (k, n) array (a ragged, reshaped or non-finite
        gradient) is redone leaf by leaf through each leaf's own checked ``_gradient``,
        which raises its :class:`~hnbf.InvalidParameterError` as the walk would.
        """
        functions = self._smooth_gradients
        try:
            block = np.array([functions[j](x, t) for j in chosen], dtype=np.float64)
        except (TypeError, ValueError):
            block = np.zeros(0)
        if block.shape != (len(chosen), self._dim) or not np.isfinite(block).all():
            smooth = self._smooth
            block = np.array([smooth[j]._gradient(x, t) for j in chosen]).reshape(-1, self._dim)
        if self._smooth_signs is not None:
            block *= self._smooth_signs[chosen][:, None]
        return block

    def leaves(self, kept: IntArray) -> tuple[LeafPath, ...]:
        """The leaf paths of the components ``kept`` (as :attr:`ActiveSet.leaves`)."""
        paths = self._paths
        blocks, points = self._path_block[kept].tolist(), self._path_point[kept].tolist()
        return tuple(
            paths[block] if point < 0 else (*paths[block], point)
            for block, point in zip(blocks, points, strict=True)
        )

    def lazy(
        self,
        h: float,
        rows: FloatArray,
        gradients: FloatArray,
        time_derivatives: FloatArray,
        kept: IntArray,
        prescribed: Callable[[float], float] | None = None,
    ) -> ActiveSet:
        """An :class:`ActiveSet` of rows from :meth:`evaluate` (leaf paths built on read)."""
        count = int(kept.shape[0])
        # Read-only at once, not on first read: the filter hands ``gradients`` on as its A.
        rows.setflags(write=False)  # setflags: a third of the cost of flags.writeable
        gradients.setflags(write=False)
        if time_derivatives is not self._still:  # (the shared zeros are read-only)
            time_derivatives.setflags(write=False)

        def load() -> RowData:
            return rows, gradients, time_derivatives, self.leaves(kept)

        if prescribed is None or not count:
            return ActiveSet.lazy(h, count, load)
        return ActiveSet.lazy(h, count, load, ((0, count, prescribed),))

    def __repr__(self) -> str:
        return (
            f"RowPlan({self._count} components in R^{self._dim}, "
            f"{len(self._smooth)} callables, {len(self._families)} vectorised families, "
            f"{len(self._levels)} reductions)"
        )


def compile_plan(barrier: Barrier, *, small: int = SMALL_TREE) -> RowPlan | None:
    """Compile ``barrier``'s tree into a :class:`RowPlan`, or ``None`` when it cannot be.

    Disks, half-spaces, point sets, pairwise separations, user smooth leaves and vectorised
    families (:class:`~hnbf.VectorizedBarrier`), ∧, ∨, ¬ and
    identity maps compile (the stacked leaves also under one map);
    a tree holding anything else (another map, a hybrid barrier, a barrier class of its own)
    gives ``None``, and its rows come from the walk, :meth:`Barrier.almost_active`.

    Args:
        barrier: the tree.
        small: a tree of at most this many components and nodes runs its min/max structure
            and the almost-active test in Python floats, a larger one in numpy index
            operations (the same rule and floats either way).
    """
    built = _Builder(barrier.dim)
    root = built.visit(barrier, 1.0, (), [])
    if root is None:
        return None
    return RowPlan(barrier, built, root, small)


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


def _root(barrier: Barrier) -> tuple[AllOf | AnyOf, bool] | None:
    """The ∧ or ∨ at the root of ``barrier`` below its negations, and whether they are odd."""
    negated = False
    while type(barrier) is Not:
        assert isinstance(barrier, Not)
        barrier, negated = barrier.child, not negated
    if type(barrier) is AllOf or type(barrier) is AnyOf:
        assert isinstance(barrier, AllOf | AnyOf)
        return barrier, negated
    return None


def _run(root: AllOf | AnyOf, negated: bool, start: int, stop: int) -> Barrier:
    """The children [start, stop) of ``root`` as one barrier, under the root's negations."""
    children = root.children[start:stop]
    part: Barrier = children[0] if len(children) == 1 else type(root)(children)
    return Not.of(part) if negated else part


class PlanCache:
    """The plans of the barriers met lately, by identity: a hybrid barrier's modes.

    A :class:`~hnbf.HybridBarrier` changes its tree at every switch. The filter asks this
    cache for the plan of the mode in force; a mode met before (the same object: barriers
    are immutable) reuses its plan. A mode is compiled on its second use: its first is
    walked (:meth:`get` returns None), so a mode used once, as when every measurement starts
    a new one, costs no compilation.

    A switch compiles only what changed. A mode whose root is an ∧ or ∨ (possibly under ¬)
    of children met in earlier modes, as ``static_map & PointSetBarrier(new_points)`` at
    every scan, becomes a :class:`CompositePlan`: its children are grouped in runs of
    consecutive children first met in the same mode, and each run is compiled once and
    cached by the identities of its children (the cache keeps them alive, so an identity is
    never reused while it is cached). At a scan only the run of the new points is compiled;
    the static children, first met together with the first scan's points, are compiled as a
    run of their own at the second. A mode of children all met together is compiled whole
    (one :class:`RowPlan`, no composite), and so is any other mode. Grouping by the mode a
    child came with, rather than one plan per child, keeps one plan call per run at every
    evaluation (a flattened ∧ of 8 disks and a point set is 2 runs, not 9 children).

    Args:
        size: the most modes kept (runs: four times as many; children: 64 times).
    """

    __slots__ = ("_born", "_plans", "_runs", "_serial", "compiled", "size")

    def __init__(self, size: int = 16) -> None:
        self._plans: dict[int, tuple[Barrier, RowPlan | CompositePlan | None, bool]] = {}
        self._runs: dict[tuple[bool, type, tuple[int, ...]], tuple[Barrier, RowPlan | None]] = {}
        self._born: dict[int, tuple[Barrier, int]] = {}
        self._serial = 0
        self.size = size
        self.compiled = 0
        """How many trees (whole modes, or runs of a mode's children) this cache has
        compiled (for tests and diagnostics)."""

    def get(self, barrier: Barrier) -> RowPlan | CompositePlan | None:
        """The plan of ``barrier``, or None on its first use or when it does not compile."""
        key = id(barrier)
        entry = self._plans.get(key)
        if entry is not None and entry[0] is barrier:
            if entry[2]:
                return entry[1]
            plan = self._compile(barrier)
            self._plans[key] = (barrier, plan, True)
            return plan
        self._plans[key] = (barrier, None, False)
        if len(self._plans) > self.size:
            del self._plans[next(iter(self._plans))]  # the oldest first
        self._serial += 1
        root = _root(barrier)
        if root is not None:
            for child in root[0].children:
                self._birth(child)
        return None

    def _birth(self, child: Barrier) -> int:
        """The number of the mode ``child`` was first met with (now, when it is new)."""
        entry = self._born.get(id(child))
        if entry is not None and entry[0] is child:
            return entry[1]
        self._born[id(child)] = (child, self._serial)
        if len(self._born) > 64 * self.size:
            del self._born[next(iter(self._born))]
        return self._serial

    def _compile(self, barrier: Barrier) -> RowPlan | CompositePlan | None:
        """The plan of a mode: its runs of children from the cache, the new ones compiled."""
        root = _root(barrier)
        if root is None or len(root[0].children) == 1:
            self.compiled += 1
            return compile_plan(barrier)
        node, negated = root
        children = node.children
        births = [self._birth(child) for child in children]
        cuts = [i for i in range(1, len(children)) if births[i] != births[i - 1]]
        bounds = [0, *cuts, len(children)]
        segments: list[Segment] = []
        for start, stop in itertools.pairwise(bounds):
            key = (negated, type(node), tuple(map(id, children[start:stop])))
            entry = self._runs.pop(key, None)  # put back last: the most recent
            if entry is None:
                whole = stop - start == len(children)
                part = barrier if whole else _run(node, negated, start, stop)
                entry = (part, compile_plan(part))
                self.compiled += 1
                if len(self._runs) >= 4 * self.size:
                    del self._runs[next(iter(self._runs))]
            self._runs[key] = entry
            segments.append(Segment(entry[0], start, stop - start, entry[1]))
        if len(segments) == 1:
            return segments[0].plan
        if all(segment.plan is None for segment in segments):
            return None
        return CompositePlan(barrier, tuple(segments), (type(node) is AllOf) != negated)


__all__ = [
    "SMALL_TREE",
    "CompositePlan",
    "CompositeRows",
    "PlanCache",
    "PlanRows",
    "Prepared",
    "RowPlan",
    "Segment",
    "compile_plan",
    "walk",
]
