"""The compiled plan of one barrier tree: :class:`RowPlan` and :func:`compile_plan`.

A :class:`RowPlan` evaluates a tree's almost-active rows from its stacked components
(:mod:`hnbf.core.barriers.plan_stacks`), its user callables and its min/max structure, or
through its flat kernel (:mod:`hnbf.core.barriers.plan_flat`); :func:`walk` is the walk it
hands what it does not decide. The whole story is in :mod:`hnbf.core.barriers.plan`.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from hnbf._typing import ArrayLike, FloatArray
from hnbf.core.barriers.active_set import ActiveSet, LeafPath, RowCollector, RowData
from hnbf.core.barriers.base import Barrier
from hnbf.core.barriers.leaves import (
    SmoothBarrier,
    SmoothLeaf,
)
from hnbf.core.barriers.plan_flat import PlanRows, _FlatKernel, _maximum, _minimum
from hnbf.core.barriers.plan_stacks import RunState, _Run
from hnbf.core.barriers.plan_tree import SMALL_TREE, IntArray, _Builder, _heights, _levels
from hnbf.core.barriers.vectorized import VectorizedBarrier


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
    def flat_kernel(self) -> _FlatKernel | None:
        """The flat kernel that :meth:`evaluate` runs at the tree's own root, or None (a tree
        with structure, user callables or a vectorised family)."""
        return self._kernel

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
        count = kept.shape[0]
        # The arrays become read-only when the set loads them (:class:`ActiveSet`); until
        # then no caller writes to them (the filter's G and h are new arrays).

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
