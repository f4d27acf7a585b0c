"""Boolean composition of barriers: ∧ = min, ∨ = max, ¬ = negation (paper eq. (8))."""

from __future__ import annotations

from collections.abc import Iterable, Iterator

from hnbf._typing import FloatArray
from hnbf.core.barriers.active_set import LeafPath, RowCollector
from hnbf.core.barriers.base import Barrier
from hnbf.errors import DimensionError, InvalidParameterError


class _NAry(Barrier):
    """Shared machinery of the min and max nodes (immutable, flattened)."""

    __slots__ = ("_children", "_dim")
    _symbol = "?"

    def __init__(self, children: Iterable[Barrier]) -> None:
        flat: list[Barrier] = []
        for child in children:
            if not isinstance(child, Barrier):
                raise InvalidParameterError(
                    f"{type(self).__name__}: got {child!r}, expected a hnbf.Barrier"
                )
            # Same-kind nesting is flattened: min(min(a, b), c) = min(a, b, c).
            flat.extend(child.children if type(child) is type(self) else (child,))
        if not flat:
            raise InvalidParameterError(
                f"{type(self).__name__}: got no barriers, expected at least one"
            )
        dims = {child.dim for child in flat}
        if len(dims) != 1:
            raise DimensionError(
                f"{type(self).__name__}: got barriers of state dimensions "
                f"{[child.dim for child in flat]}, expected one common dimension"
            )
        self._children: tuple[Barrier, ...] = tuple(flat)
        self._dim = dims.pop()

    @property
    def children(self) -> tuple[Barrier, ...]:
        """The flattened operands."""
        return self._children

    @property
    def dim(self) -> int:
        return self._dim

    def _reduce(self, values: list[float]) -> float:
        raise NotImplementedError

    def _value(self, x: FloatArray, t: float) -> float:
        return self._reduce([child._value(x, t) for child in self._children])

    def _collect(
        self, x: FloatArray, t: float, eps: float, sign: float, path: LeafPath, rows: RowCollector
    ) -> float:
        # Python floats: a node has a handful of children, where numpy's per-call cost dominates.
        values = [child._value(x, t) for child in self._children]
        value = self._reduce(values)
        # A child is kept when |s·v_c − h| ≤ ε against the ROOT's value h, not this node's
        # (docs/theory.md). It is computed as |v_c − s·h|: the same float, since s = ±1.
        root = rows.root
        if root is None:  # the root (or reached from it through transparent nodes)
            rows.root, center = sign * value, value
        else:
            center = sign * root
        children = self._children
        for index, child_value in enumerate(values):
            if abs(child_value - center) <= eps:
                children[index]._collect(x, t, eps, sign, (*path, index), rows)
        return value

    def leaves(self) -> Iterator[tuple[LeafPath, Barrier]]:
        for index, child in enumerate(self._children):
            for path, leaf in child.leaves():
                yield (index, *path), leaf

    def __repr__(self) -> str:
        return "(" + f" {self._symbol} ".join(repr(child) for child in self._children) + ")"

    def __eq__(self, other: object) -> bool:
        return type(other) is type(self) and other._children == self._children

    def __hash__(self) -> int:
        return hash((type(self), self._children))


class AllOf(_NAry):
    """Conjunction h = h_1 ∧ … ∧ h_N = min_j h_j: every constraint must hold."""

    __slots__ = ()
    _symbol = "&"

    def _reduce(self, values: list[float]) -> float:
        return min(values)


class AnyOf(_NAry):
    """Disjunction h = h_1 ∨ … ∨ h_N = max_j h_j: at least one constraint must hold."""

    __slots__ = ()
    _symbol = "|"

    def _reduce(self, values: list[float]) -> float:
        return max(values)


class Not(Barrier):
    """Negation ¬h = −h: the closure of the complement of the safe set.

    Build it with ``~barrier`` or :meth:`Not.of`, which cancels double negations
    (¬¬h = h). In leaf paths a negation is transparent, so ``~(a & b)`` and
    ``(~a) | (~b)`` report the same leaves (De Morgan).
    """

    __slots__ = ("_child",)

    def __init__(self, child: Barrier) -> None:
        if not isinstance(child, Barrier):
            raise InvalidParameterError(f"Not: got {child!r}, expected a hnbf.Barrier")
        self._child = child

    @staticmethod
    def of(child: Barrier) -> Barrier:
        """¬child, simplifying ¬¬h to h."""
        return child.child if isinstance(child, Not) else Not(child)

    @property
    def child(self) -> Barrier:
        """The negated barrier."""
        return self._child

    @property
    def dim(self) -> int:
        return self._child.dim

    def _value(self, x: FloatArray, t: float) -> float:
        return -self._child._value(x, t)

    def _collect(
        self, x: FloatArray, t: float, eps: float, sign: float, path: LeafPath, rows: RowCollector
    ) -> float:
        # s·v is the same for ¬h under s as for h under −s: the node is transparent.
        return -self._child._collect(x, t, eps, -sign, path, rows)

    def leaves(self) -> Iterator[tuple[LeafPath, Barrier]]:
        return self._child.leaves()

    def __repr__(self) -> str:
        return f"~{self._child!r}"

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Not) and other._child == self._child

    def __hash__(self) -> int:
        return hash((Not, self._child))


def all_of(barriers: Iterable[Barrier]) -> Barrier:
    """N-ary conjunction ⋀_j h_j = min_j h_j, flattened; a single operand is returned as is."""
    node = AllOf(barriers)
    return node.children[0] if len(node.children) == 1 else node


def any_of(barriers: Iterable[Barrier]) -> Barrier:
    """N-ary disjunction ⋁_j h_j = max_j h_j, flattened; a single operand is returned as is."""
    node = AnyOf(barriers)
    return node.children[0] if len(node.children) == 1 else node
