"""The plans of a hybrid barrier's modes, by identity: :class:`PlanCache`.

A switch compiles only what changed: a mode whose root is an ∧ or ∨ of children met in
earlier modes is a :class:`~hnbf.core.barriers.plan.CompositePlan` of runs of its children
(:func:`_run`), each compiled once (see :mod:`hnbf.core.barriers.plan`).
"""

from __future__ import annotations

import itertools

from hnbf.core.barriers.base import Barrier
from hnbf.core.barriers.composition import AllOf, AnyOf, Not
from hnbf.core.barriers.plan_composite import CompositePlan, Segment
from hnbf.core.barriers.plan_rows import RowPlan, compile_plan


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
