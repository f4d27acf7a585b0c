"""A barrier tree compiled once into a flat plan of array operations (issue 10).

:meth:`Barrier.almost_active` walks the tree at every call: a Python call per node and leaf.
A :class:`RowPlan` is built once from the tree and computes the same almost-active rows with a
handful of numpy operations per call, whatever the number of leaves.

What it stacks. With negations pushed to the components (De Morgan), every component i of
the tree (a smooth leaf, or one point of a point set) has a sign s_i = ±1 and a signed value
w_i = s_i h_i. The closed-form leaves share one vectorised expression

    w_i = a_i ‖x − c_i‖² + n_iᵀx − k_i,        ∇w_i = 2 a_i (x − c_i) + n_i,   ∂w_i/∂t = 0,

with a disk or a point (centre c, radius r) a_i = s_i, n_i = 0, k_i = s_i r², and a half-space
(normal n, offset b) a_i = 0, n_i = s_i n, k_i = s_i b; a term absent from every component is
not computed. Any other smooth leaf (a :class:`SmoothBarrier` with user callables) is called
as the walk calls it: its value at every call, its gradient and ∂h/∂t only when its row is
kept. Identity maps (``MappedBarrier(h, IdentityMap(n))``) are transparent.

What it resolves. A min node under an odd number of negations is a max of the signed values
(−min(−w) = max w), so every node N has a signed value w_N = s_N v_N that is a plain min or
max of its children's. The nodes are grouped by height; one gather and one ``reduceat`` per
height and kind give every w_N. The root's value is h = w_root, and the walk's rule of
:meth:`Barrier.almost_active` becomes one vectorised test: a node or component is near when
|w − h| ≤ ε, and component i gives its row (w_i, ∇w_i, ∂w_i/∂t) when it and every node on
its path are near (the root always is), a gather of a (components, depth) index table and an
``all``. Rows come in the walk's depth-first order with the walk's leaf paths.

What it does not compile: maps other than the identity, :class:`~hnbf.HybridBarrier` nodes
(their tree changes at every switch; a filter compiles one plan per mode instead) and any
other barrier class; :func:`compile_plan` returns ``None`` for such a tree and the caller
walks it (:meth:`Barrier.almost_active`), which is always correct.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from hnbf._typing import FloatArray
from hnbf.barriers.active_set import ActiveSet, LeafPath, RowData
from hnbf.barriers.base import Barrier
from hnbf.barriers.composition import AllOf, AnyOf, Not
from hnbf.barriers.leaves import (
    DiskBarrier,
    HalfSpaceBarrier,
    PointSetBarrier,
    SmoothLeaf,
)
from hnbf.barriers.mapped import IdentityMap, MappedBarrier

IntArray = npt.NDArray[np.intp]

PlanRows = tuple[float, FloatArray, FloatArray, FloatArray, IntArray]
"""(h, signed values (k,), gradients (k, n), ∂h/∂t (k,), kept component indices (k,))."""


@dataclass
class _Builder:
    """The tree flattened while it is visited (compile time only).

    Components get positions 0, 1, … in depth-first order; nodes and constants get
    provisional negative positions −1, −2, … (placed after the components at the end).
    Point sets are added as blocks, one array operation each, not point by point.
    """

    dim: int
    count: int = 0
    paths: list[LeafPath] = field(default_factory=list)
    # (start, stop, the positions of the nodes above, root first) per block of components.
    ancestors: list[tuple[int, int, list[int]]] = field(default_factory=list)
    # (start, signed coefficient a_i, centres (k, n), signed offsets k_i (k,)) per block.
    quadratic: list[tuple[int, float, FloatArray, FloatArray]] = field(default_factory=list)
    linear: list[tuple[int, FloatArray, float]] = field(default_factory=list)
    smooth: list[tuple[int, float, SmoothLeaf]] = field(default_factory=list)
    # (signed op "min"/"max", or "const" with its value; children positions) per node.
    nodes: list[tuple[str, list[int], float]] = field(default_factory=list)
    depths: list[int] = field(default_factory=list)

    def components(self, paths: list[LeafPath], above: list[int]) -> int:
        """Number a block of components with these leaf paths; its first position."""
        start = self.count
        self.count += len(paths)
        self.paths.extend(paths)
        self.ancestors.append((start, self.count, above))
        return start

    def node(self, op: str, above: list[int], value: float = 0.0) -> int:
        self.nodes.append((op, [], value))
        self.depths.append(len(above))
        return -len(self.nodes)

    def visit(self, barrier: Barrier, sign: float, path: LeafPath, above: list[int]) -> int | None:
        """Flatten ``barrier`` under ``sign``; its (provisional) position, or None."""
        kind = type(barrier)
        if kind is Not:
            assert isinstance(barrier, Not)
            return self.visit(barrier.child, -sign, path, above)
        if kind is MappedBarrier:
            assert isinstance(barrier, MappedBarrier)
            if type(barrier.position_map) is not IdentityMap:
                return None
            return self.visit(barrier.inner, sign, path, above)
        if kind is AllOf or kind is AnyOf:
            assert isinstance(barrier, AllOf | AnyOf)
            op = "min" if (kind is AllOf) == (sign > 0.0) else "max"
            position = self.node(op, above)
            children = self.nodes[-position - 1][1]
            for index, child in enumerate(barrier.children):
                child_position = self.visit(child, sign, (*path, index), [*above, position])
                if child_position is None:
                    return None
                children.append(child_position)
            return position
        if kind is PointSetBarrier:
            assert isinstance(barrier, PointSetBarrier)
            count = len(barrier)
            if count == 0:  # the min over no points: +∞, no rows
                return self.node("const", above, sign * np.inf)
            position = self.node("min" if sign > 0.0 else "max", above)
            start = self.components([(*path, i) for i in range(count)], [*above, position])
            self.nodes[-position - 1][1].extend(range(start, start + count))
            offsets = np.full(count, sign * barrier.radius**2)
            self.quadratic.append((start, sign, barrier.points, offsets))
            return position
        if kind is DiskBarrier:
            assert isinstance(barrier, DiskBarrier)
            i = self.components([path], above)
            offset = np.array([sign * barrier.radius**2])
            self.quadratic.append((i, sign, barrier.center.reshape(1, -1), offset))
            return i
        if kind is HalfSpaceBarrier:
            assert isinstance(barrier, HalfSpaceBarrier)
            i = self.components([path], above)
            self.linear.append((i, sign * barrier.normal, sign * barrier.offset))
            return i
        if isinstance(barrier, SmoothLeaf) and kind._collect is SmoothLeaf._collect:
            i = self.components([path], above)
            self.smooth.append((i, sign, barrier))
            return i
        return None


def _indices(values: list[int]) -> IntArray | slice:
    """``values`` as a slice when they are a contiguous ascending run, else an index array."""
    if values and values == list(range(values[0], values[0] + len(values))):
        return slice(values[0], values[0] + len(values))
    return np.array(values, dtype=np.intp)


class RowPlan:
    """The almost-active rows of one barrier tree, compiled (see the module docstring).

    Build it with :func:`compile_plan`. :meth:`evaluate` gives what
    ``barrier.almost_active(x, t, eps)`` gives, for a validated state: the same rows in the
    same order, with the same leaf paths (:meth:`leaves`), under the same rule.
    """

    __slots__ = (
        "_ancestors",
        "_centers",
        "_coefficients",
        "_count",
        "_dim",
        "_disks",
        "_every",
        "_flat",
        "_levels",
        "_linear_at",
        "_linear_local",
        "_linear_offsets",
        "_offsets",
        "_paths",
        "_quadratic_at",
        "_quadratic_local",
        "_root",
        "_root_op",
        "_signed_normals",
        "_smooth",
        "_smooth_at",
        "_template",
        "_unit",
    )

    def __init__(self, built: _Builder, root: int) -> None:
        count = len(built.paths)
        self._dim = built.dim
        self._count = count

        def place(position: int) -> int:  # nodes and constants follow the components
            return count - position - 1 if position < 0 else position

        self._root = place(root)
        self._paths: tuple[LeafPath, ...] = tuple(built.paths)
        template = np.zeros(count + len(built.nodes))
        for number, (op, _, value) in enumerate(built.nodes):
            if op == "const":
                template[count + number] = value
        self._template = template
        n = built.dim
        quadratic = built.quadratic
        positions = [i for start, _, c, _ in quadratic for i in range(start, start + len(c))]
        self._quadratic_at = _indices(positions) if quadratic else None
        self._coefficients = np.concatenate(
            [np.full(len(c), a) for _, a, c, _ in quadratic] or [np.zeros(0)]
        )
        self._unit = bool(quadratic) and all(a == 1.0 for _, a, _, _ in quadratic)
        self._centers = np.concatenate([c for *_, c, _ in quadratic] or [np.zeros((0, n))])
        self._offsets = np.concatenate([k for *_, k in quadratic] or [np.zeros(0)])
        linear = built.linear
        self._linear_at = _indices([i for i, _, _ in linear]) if linear else None
        self._signed_normals = np.array([v for _, v, _ in linear]).reshape(-1, n)
        self._linear_offsets = np.array([k for *_, k in linear])
        self._smooth = tuple(built.smooth)
        self._smooth_at = {i: (sign, leaf) for i, sign, leaf in built.smooth}
        # Each component's index in its kind's arrays (−1: another kind).
        self._quadratic_local = np.full(count, -1, dtype=np.intp)
        self._quadratic_local[positions] = np.arange(len(positions))
        self._linear_local = np.full(count, -1, dtype=np.intp)
        self._linear_local[[i for i, _, _ in linear]] = np.arange(len(linear))
        self._every = np.arange(count, dtype=np.intp)
        # Heights: a node's children are all lower, so one pass per height, bottom-up.
        height = [0] * (count + len(built.nodes))
        order = sorted(range(len(built.nodes)), key=lambda j: -built.depths[j])
        for j in order:  # deepest first: children are done before their parent
            op, children, _ = built.nodes[j]
            if op != "const":
                height[count + j] = 1 + max(height[place(c)] for c in children)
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
                    gather.extend(place(c) for c in built.nodes[j][1])
                targets = np.array([count + j for j in group], dtype=np.intp)
                levels.append(
                    (reduce, np.array(gather, dtype=np.intp), np.array(starts, dtype=np.intp),
                     targets)
                )  # fmt: skip
        self._levels = tuple(levels)
        # The root is near by definition; a component is kept when every entry of its row
        # of the (components, depth) table is near (padded with the root).
        depth = max([1, *(len(above) for *_, above in built.ancestors)])
        table = np.full((count, depth), self._root, dtype=np.intp)
        for start, stop, above in built.ancestors:
            table[start:stop, 0] = np.arange(start, stop)
            table[start:stop, 1 : len(above)] = [place(position) for position in above[1:]]
        self._ancestors = table
        # One min or max over components only (the common flat tree): no tables needed.
        root_node = built.nodes[-root - 1] if root < 0 else None
        self._flat = (
            root_node is not None
            and root_node[0] != "const"
            and len(levels) == 1
            and count == len(root_node[1])
            and root_node[1] == list(range(count))
        )
        self._root_op = root_node[0] if root_node is not None else "leaf"
        # A flat min or max of disks and points of one sign (the common obstacle field).
        self._disks: tuple[float, bool] | None = None
        if self._flat and len(positions) == count and len(set(self._coefficients)) == 1:
            sign = float(self._coefficients[0])
            self._offsets = sign * self._offsets  # back to r_i²: w_i = σ(‖x − c_i‖² − r_i²)
            self._disks = (sign, self._root_op == "min")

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
        return self._count - len(self._smooth)

    def _values(self, x: FloatArray, t: float) -> tuple[FloatArray, FloatArray | None]:
        """Every signed value (components, then nodes) and the (K_q, n) differences x − c_i."""
        values = self._template.copy()
        delta = None
        where = self._quadratic_at
        if where is not None:
            delta = x - self._centers
            squared: FloatArray = np.einsum("ij,ij->i", delta, delta)
            if not self._unit:
                squared *= self._coefficients
            values[where] = squared - self._offsets
        where = self._linear_at
        if where is not None:
            values[where] = self._signed_normals @ x - self._linear_offsets
        for i, sign, leaf in self._smooth:
            values[i] = sign * leaf._value(x, t)
        for reduce, gather, starts, targets in self._levels:
            values[targets] = reduce.reduceat(values[gather], starts)
        return values, delta

    def evaluate(self, x: FloatArray, t: float, eps: float) -> PlanRows:
        """The almost-active rows at a validated (x, t) and margin ε ≥ 0.

        Returns:
            (h, values, gradients, time derivatives, kept): the composite value, the signed
            rows of the kept components and their indices (for :meth:`leaves`).
        """
        disks = self._disks
        if disks is not None:
            return self._evaluate_disks(x, eps, *disks)
        values, delta = self._values(x, t)
        root = self._root
        h = float(values[root])
        if self._root_op == "leaf":
            kept = self._every
        elif not math.isfinite(h):  # no finite w has |w − h| ≤ ε, and ∞ − ∞ is NaN
            kept = self._every[:0]
        elif self._flat:
            kept = np.flatnonzero(np.abs(values[: self._count] - h) <= eps)
        else:
            near = np.abs(values - h) <= eps
            near[root] = True
            kept = np.flatnonzero(near[self._ancestors].all(axis=1))
        return (h, values[kept], *self._gradients(x, t, kept, delta), kept)

    def _evaluate_disks(self, x: FloatArray, eps: float, sign: float, is_min: bool) -> PlanRows:
        """:meth:`evaluate` for one min or max of disks and points of one sign σ.

        w_i = σ(‖x − c_i‖² − r_i²). Under a min every w_i ≥ h, so |w_i − h| = w_i − h, and
        every row is kept when max w − min w ≤ ε (rounding is monotone); under a max, the
        mirror image.
        """
        delta = x - self._centers
        squared = np.add.reduce(delta * delta, axis=1)
        values: FloatArray = squared - self._offsets if sign > 0.0 else self._offsets - squared
        low, high = float(values.min()), float(values.max())
        if high - low <= eps:  # every row: no gather
            return (
                low if is_min else high, values, (2.0 * sign) * delta,
                np.zeros(self._count), self._every,
            )  # fmt: skip
        if is_min:
            kept = np.flatnonzero(values - low <= eps)
        else:
            kept = np.flatnonzero(high - values <= eps)
        return (
            low if is_min else high, values[kept], (2.0 * sign) * delta[kept],
            np.zeros(kept.shape[0]), kept,
        )  # fmt: skip

    def _gradients(
        self, x: FloatArray, t: float, kept: IntArray, delta: FloatArray | None
    ) -> tuple[FloatArray, FloatArray]:
        """Signed gradients (k, n) and ∂h/∂t (k,) of the kept components."""
        k = kept.shape[0]
        gradients = np.empty((k, self._dim))
        time_derivatives = np.zeros(k)
        if delta is not None:
            local = self._quadratic_local[kept]
            mask = local >= 0
            chosen = local[mask]
            gradients[mask] = (2.0 * self._coefficients[chosen])[:, None] * delta[chosen]
        if self._linear_at is not None:
            local = self._linear_local[kept]
            mask = local >= 0
            gradients[mask] = self._signed_normals[local[mask]]
        if self._smooth:
            smooth = self._smooth_at
            for row, i in enumerate(kept.tolist()):
                if i in smooth:
                    sign, leaf = smooth[i]
                    gradients[row] = sign * leaf._gradient(x, t)
                    time_derivatives[row] = sign * leaf._time_derivative(x, t)
        return gradients, time_derivatives

    def leaves(self, kept: IntArray) -> tuple[LeafPath, ...]:
        """The leaf paths of the components ``kept`` (as :attr:`ActiveSet.leaves`)."""
        paths = self._paths
        return tuple(paths[i] for i in kept.tolist())

    def active_set(
        self, x: FloatArray, t: float, eps: float, prescribed: Callable[[float], float] | None
    ) -> ActiveSet:
        """The :class:`ActiveSet` of :meth:`evaluate`, its leaf paths built on first read.

        Args:
            x: validated state (n,).
            t: time [s].
            eps: margin ε ≥ 0.
            prescribed: the α^k that every row carries (a hybrid mode's), or None.
        """
        h, rows, gradients, time_derivatives, kept = self.evaluate(x, t, eps)
        return self.lazy(h, rows, gradients, time_derivatives, kept, prescribed)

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

        def load() -> RowData:
            return rows, gradients, time_derivatives, self.leaves(kept)

        ranges = ((0, count, prescribed),) if prescribed is not None and count else ()
        return ActiveSet.lazy(h, count, load, ranges)

    def __repr__(self) -> str:
        return (
            f"RowPlan({self._count} components in R^{self._dim}, "
            f"{len(self._smooth)} callables, {len(self._levels)} reductions)"
        )


def compile_plan(barrier: Barrier) -> RowPlan | None:
    """Compile ``barrier``'s tree into a :class:`RowPlan`, or ``None`` when it cannot be.

    Disks, half-spaces, point sets, user smooth leaves, ∧, ∨, ¬ and identity maps compile;
    a tree holding anything else (another map, a hybrid barrier, a barrier class of its own)
    gives ``None``, and its rows come from the walk, :meth:`Barrier.almost_active`.
    """
    built = _Builder(barrier.dim)
    root = built.visit(barrier, 1.0, (), [])
    if root is None:
        return None
    return RowPlan(built, root)


class PlanCache:
    """The plans of the barriers met lately, by identity: a hybrid barrier's modes.

    A :class:`~hnbf.HybridBarrier` changes its tree at every switch. The filter asks this
    cache for the plan of the mode in force; a mode met before (the same object: barriers
    are immutable) reuses its plan, so a switch compiles only the new mode and never the
    modes that did not change. The cache holds the ``size`` modes used last (and keeps them
    alive, so that an identity is never reused while it is cached).

    Args:
        size: the most plans kept.
    """

    __slots__ = ("_plans", "compiled", "size")

    def __init__(self, size: int = 16) -> None:
        self._plans: dict[int, tuple[Barrier, RowPlan | None]] = {}
        self.size = size
        self.compiled = 0
        """How many trees this cache has compiled (for tests and diagnostics)."""

    def get(self, barrier: Barrier) -> RowPlan | None:
        """The plan of ``barrier`` (None when it does not compile), compiled on first use."""
        entry = self._plans.get(id(barrier))
        if entry is not None and entry[0] is barrier:
            return entry[1]
        plan = compile_plan(barrier)
        self.compiled += 1
        self._plans[id(barrier)] = (barrier, plan)
        if len(self._plans) > self.size:
            del self._plans[next(iter(self._plans))]  # the oldest first
        return plan


__all__ = ["PlanCache", "PlanRows", "RowPlan", "compile_plan"]
