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

Where it lives. :mod:`~hnbf.core.barriers.plan_tree` flattens the tree (compile time),
:mod:`~hnbf.core.barriers.plan_stacks` holds the stacked expressions,
:mod:`~hnbf.core.barriers.plan_flat` the flat kernel (and its numba glue,
:mod:`~hnbf.core.barriers.plan_jit` the compiled loops), :mod:`~hnbf.core.barriers.plan_rows`
the :class:`RowPlan` and :func:`compile_plan`, :mod:`~hnbf.core.barriers.plan_composite` the
:class:`CompositePlan` and :mod:`~hnbf.core.barriers.plan_cache` the :class:`PlanCache`. This
module names them all, as before the split.
"""

from __future__ import annotations

from hnbf.core.barriers.plan_cache import PlanCache as PlanCache
from hnbf.core.barriers.plan_cache import _root as _root
from hnbf.core.barriers.plan_cache import _run as _run
from hnbf.core.barriers.plan_composite import CompositePlan as CompositePlan
from hnbf.core.barriers.plan_composite import CompositeRows as CompositeRows
from hnbf.core.barriers.plan_composite import Segment as Segment
from hnbf.core.barriers.plan_composite import _Part as _Part
from hnbf.core.barriers.plan_flat import _FLOAT_EXTREMES as _FLOAT_EXTREMES
from hnbf.core.barriers.plan_flat import KernelRows as KernelRows
from hnbf.core.barriers.plan_flat import PlanRows as PlanRows
from hnbf.core.barriers.plan_flat import _FlatKernel as _FlatKernel
from hnbf.core.barriers.plan_rows import Prepared as Prepared
from hnbf.core.barriers.plan_rows import RowPlan as RowPlan
from hnbf.core.barriers.plan_rows import compile_plan as compile_plan
from hnbf.core.barriers.plan_rows import walk as walk
from hnbf.core.barriers.plan_stacks import DENSE_PAIR_ENTRIES as DENSE_PAIR_ENTRIES
from hnbf.core.barriers.plan_stacks import RunState as RunState
from hnbf.core.barriers.plan_stacks import _Pairs as _Pairs
from hnbf.core.barriers.plan_stacks import _Run as _Run
from hnbf.core.barriers.plan_tree import SMALL_TREE as SMALL_TREE
from hnbf.core.barriers.plan_tree import IntArray as IntArray
from hnbf.core.barriers.plan_tree import _Builder as _Builder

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
