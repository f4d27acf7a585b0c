"""The abstract nonsmooth barrier h: Rⁿ × R → R (paper Sec. II-C)."""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable, Iterator
from typing import TYPE_CHECKING

from hnbf._typing import ArrayLike, FloatArray
from hnbf._validation import as_scalar, as_vector
from hnbf.core.barriers.active_set import ActiveSet, LeafPath, RowCollector

if TYPE_CHECKING:
    from hnbf.core.barriers.composition import AllOf, AnyOf


class Barrier(ABC):
    """A locally Lipschitz barrier function h(x, t) with safe set C = {(x, t) : h(x, t) ≥ 0}.

    Barriers compose as a Boolean algebra (paper eq. (8)):

    * ``a & b`` is h_a ∧ h_b = min{h_a, h_b} (both constraints hold),
    * ``a | b`` is h_a ∨ h_b = max{h_a, h_b} (at least one holds),
    * ``~a`` is ¬h_a = −h_a (the complement, closed).

    Subclasses implement :meth:`_value` and :meth:`_collect`; the public methods validate
    input once at the root, so a NaN never propagates into a result.
    """

    __slots__ = ()

    @property
    @abstractmethod
    def dim(self) -> int:
        """State dimension n."""

    @abstractmethod
    def _value(self, x: FloatArray, t: float) -> float:
        """h(x, t) for a validated x (internal)."""

    @abstractmethod
    def _collect(
        self, x: FloatArray, t: float, eps: float, sign: float, path: LeafPath, rows: RowCollector
    ) -> float:
        """Append the almost-active rows, multiplied by ``sign``; return h(x, t) (internal).

        ``sign`` is s = ±1, the parity of the negations between the root and this node. A
        node is walked only once it is kept: its parent checked |s·v − h_root| ≤ ε for it
        against the root's value ``rows.root`` (or it is the root, or below a transparent
        node that was). A min or max node tests each child c the same way,
        |s·v_c − h_root| ≤ ε, and walks into the kept ones (the first one walked sets
        ``rows.root`` = s·v when it is still ``None``); a point set tests its points; a
        negation flips ``sign``; maps and hybrid barriers pass everything through.

        Returning the value lets one walk of the tree give both the rows and h, so
        :meth:`almost_active` never evaluates the tree a second time.
        """

    def value(self, x: ArrayLike, t: float = 0.0) -> float:
        """Evaluate h(x, t).

        Args:
            x: state, shape (n,).
            t: time [s].

        Returns:
            The barrier value; ≥ 0 means (x, t) is in the safe set.

        Raises:
            DimensionError: if ``x`` does not have shape (n,).
            InvalidParameterError: if ``x`` or ``t`` is not finite.
        """
        state = as_vector(x, "x", self.dim)
        return self._value(state, as_scalar(t, "t"))

    def __call__(self, x: ArrayLike, t: float = 0.0) -> float:
        """Same as :meth:`value`."""
        return self.value(x, t)

    def almost_active(self, x: ArrayLike, t: float = 0.0, eps: float = 0.0) -> ActiveSet:
        """Almost-active smooth components at (x, t).

        The rule I_ε = {i : |h_i − h| ≤ ε} of the paper, measured against the ROOT's value h
        at every depth: with s_N = ±1 the parity of the negations above a node N of value
        v_N, N is kept when |s_N v_N − h| ≤ ε, and a component (a smooth leaf, or one point
        of a point set) gives its signed row (s h_i, s ∇h_i, s ∂h_i/∂t) when every node on
        its path from the root is kept. For a single min or max this is exactly I_ε; for
        nested trees every component active at a nearby point is kept (the condition of
        [12, Thm. 3]), and equal trees written differently (flattened, De Morgan, identity
        maps) keep the same rows; see docs/theory.md. With ε = 0 at a point where no values
        tie, the set is exactly the active leaf; the set grows monotonically with ε.

        Args:
            x: state, shape (n,).
            t: time [s].
            eps: almost-active margin ε ≥ 0, in the units of h.

        Returns:
            The :class:`ActiveSet` with one signed row per almost-active component.
        """
        state = as_vector(x, "x", self.dim)
        time = as_scalar(t, "t")
        margin = as_scalar(eps, "eps", nonnegative=True)
        rows = RowCollector(self.dim)
        return rows.finish(self._collect(state, time, margin, 1.0, (), rows))

    def class_k_at(self, t: float) -> Callable[[float], float] | None:
        """The class-K function α^k that this barrier prescribes at time t, if any.

        Plain barriers prescribe none (the filter's own α is used); a hybrid barrier
        returns the α^k of the mode active at t (Thm. 1–2). Inside a composition the
        prescription travels with the rows instead (:attr:`ActiveSet.prescribed`), so a
        hybrid barrier keeps its α^k in ``hybrid & geofence``.
        """
        return None

    def leaves(self) -> Iterator[tuple[LeafPath, Barrier]]:
        """Iterate over (path, leaf) pairs of the tree; a leaf yields itself with path ()."""
        yield (), self

    def leaf(self, path: LeafPath) -> Barrier:
        """The leaf barrier that a row's path points to (the point index is ignored)."""
        for leaf_path, leaf in self.leaves():
            if path[: len(leaf_path)] == leaf_path:
                return leaf
        raise KeyError(f"no leaf at path {path}")

    def __and__(self, other: Barrier) -> AllOf:
        from hnbf.core.barriers.composition import AllOf

        return AllOf((self, other))

    def __or__(self, other: Barrier) -> AnyOf:
        from hnbf.core.barriers.composition import AnyOf

        return AnyOf((self, other))

    def __invert__(self) -> Barrier:
        from hnbf.core.barriers.composition import Not

        return Not.of(self)
