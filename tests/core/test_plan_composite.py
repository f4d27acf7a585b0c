"""Composite plans (issue 10, "HybridBarrier switches recompile only what changed").

A mode whose root is an ∧ or ∨ (possibly under ¬) is evaluated from the plans of runs of its
children, each compiled once and cached by the children's identities; its rows must be those
of the walk of the whole mode.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from test_plan import (
    AffineMap,
    assert_close_rows,
    assert_same_rows,
    margin,
    point,
    radius,
    tree,
)

from hnbf import (
    Barrier,
    DiskBarrier,
    HalfSpaceBarrier,
    HybridBarrier,
    PointSetBarrier,
    SafetyFilter,
    all_of,
)
from hnbf.core import class_k
from hnbf.core.barriers import AllOf, AnyOf, MappedBarrier, Not, OffsetPointMap
from hnbf.core.barriers.plan import CompositePlan, PlanCache, Segment, _run, compile_plan, walk
from hnbf.core.systems import SingleIntegrator, Unicycle


def composite(
    children: list[Barrier], any_: bool, negations: int, cuts: list[int], small: int = 48
) -> tuple[Barrier, CompositePlan]:
    """The tree ¬…¬(∧ or ∨ of ``children``) and its composite plan with runs cut at ``cuts``."""
    node: AllOf | AnyOf = AnyOf(children) if any_ else AllOf(children)
    barrier: Barrier = node
    for _ in range(negations):
        barrier = Not(barrier)  # not Not.of: ¬¬ stays two nodes
    count = len(node.children)  # flattened
    bounds = sorted({0, count, *(cut % count for cut in cuts)})
    negated = negations % 2 == 1
    segments = []
    for start, stop in itertools.pairwise(bounds):
        part = _run(node, negated, start, stop)
        segments.append(Segment(part, start, stop - start, compile_plan(part, small=small)))
    return barrier, CompositePlan(barrier, tuple(segments), (not any_) != negated)


def nested_hybrid(child: Barrier, alpha: float) -> HybridBarrier:
    """A hybrid barrier with one mode (it does not compile: its run is walked)."""
    hybrid = HybridBarrier(0.0)
    hybrid.switch(0.0, child, alpha=alpha)
    return hybrid


children = st.lists(tree, min_size=2, max_size=5)
cuts = st.lists(st.integers(0, 6), max_size=4)


@settings(max_examples=300, deadline=None)
@given(children, st.booleans(), st.integers(0, 3), cuts, point, margin, st.sampled_from([0, 48]))
def test_composite_keeps_the_walks_rows(
    parts: list[Barrier],
    any_: bool,
    negations: int,
    cut: list[int],
    x: np.ndarray,
    eps: float,
    small: int,
) -> None:
    """Random nested children under ∧ or ∨, under 0–3 negations, cut into random runs:
    composite ≡ walk of the whole tree (h exactly, the same leaves in the same order)."""
    barrier, plan = composite(parts, any_, negations, cut, small)
    assert_same_rows(plan, barrier, x, 0.25, eps)


@settings(max_examples=100, deadline=None)
@given(
    children,
    st.booleans(),
    st.integers(0, 1),
    cuts,
    st.lists(st.floats(-3.0, 3.0), min_size=2, max_size=2).map(np.array),
    margin,
)
def test_composite_off_the_grid(
    parts: list[Barrier], any_: bool, negations: int, cut: list[int], x: np.ndarray, eps: float
) -> None:
    """Off the dyadic grid (states where no value ties): rows to 1e-12."""
    barrier, plan = composite(parts, any_, negations, cut)
    walk_h = barrier.almost_active(x, 0.0, eps).value
    if not np.isfinite(walk_h):
        return
    assert_close_rows(plan, barrier, x, 0.0, eps)


@settings(max_examples=100, deadline=None)
@given(children, st.booleans(), st.integers(0, 1), cuts, point, margin, st.integers(0, 4))
def test_walked_runs_keep_their_rows_and_alpha(
    parts: list[Barrier],
    any_: bool,
    negations: int,
    cut: list[int],
    x: np.ndarray,
    eps: float,
    where: int,
) -> None:
    """A child that does not compile (a nested hybrid barrier with its α^k, a map of a map)
    is walked against the global root; its prescription is shifted to its rows."""
    parts = list(parts)
    parts.insert(where % (len(parts) + 1), nested_hybrid(parts[0], 3.0))
    shift = AffineMap(((1.0, 0.0), (0.0, 1.0)), (0.5, 0.0))
    parts.append(MappedBarrier(MappedBarrier(DiskBarrier([1.0, 0.0], 0.5), shift), shift))
    barrier, plan = composite(parts, any_, negations, cut)
    assert any(segment.plan is None for segment in plan.segments)
    assert_same_rows(plan, barrier, x, 0.0, eps)
    expected = barrier.almost_active(x, 0.0, eps)
    active = plan.lazy(*plan.evaluate(x, 0.0, eps), prescribed=class_k.linear(2.0))
    if not len(expected):
        assert active.prescribed == ()
        return
    assert active.prescribed[:-1] == expected.prescribed
    assert active.prescribed[-1][:2] == (0, len(expected))


@given(
    tree,
    point,
    margin,
    st.one_of(st.floats(-30.0, 30.0), st.integers(-48, 48).map(lambda k: k / 4.0)),
    st.sampled_from([0, 48]),
)
@settings(max_examples=300, deadline=None)
def test_plan_against_an_outer_root_is_the_walk_against_it(
    barrier: Barrier, x: np.ndarray, eps: float, root: float, small: int
) -> None:
    """RowPlan.evaluate(root=h) keeps what the walk keeps with RowCollector.root = h, the
    subtree's own value tested first (structure in numpy index operations or in floats)."""
    plan = compile_plan(barrier, small=small)
    assert plan is not None
    expected = walk(barrier, x, 0.0, eps, root)
    h, values, gradients, time_derivatives, kept = plan.evaluate(x, 0.0, eps, root)
    assert h == expected.value or (np.isnan(h) and np.isnan(expected.value))
    assert plan.leaves(kept) == expected.leaves
    np.testing.assert_allclose(values, expected.values, rtol=0.0, atol=1e-12)
    np.testing.assert_allclose(gradients, expected.gradients, rtol=0.0, atol=1e-12)
    np.testing.assert_allclose(time_derivatives, expected.time_derivatives, atol=1e-12)


def scan(rng: np.random.Generator) -> PointSetBarrier:
    return PointSetBarrier(rng.uniform(-3.0, 3.0, (20, 2)), 0.2)


def test_a_switch_compiles_only_the_changed_children() -> None:
    """Five children, the last one new at every switch: the first mode is compiled whole,
    the second as two runs (the four children met with the first mode, its new child),
    every later one compiles its new child only. A mode met again compiles nothing."""
    rng = np.random.default_rng(0)
    static = [DiskBarrier(rng.uniform(-3.0, 3.0, 2), 0.3) for _ in range(3)]
    static.append(HalfSpaceBarrier([0.0, 1.0], -3.0) | HalfSpaceBarrier([1.0, 0.0], -3.0))
    cache = PlanCache()
    modes = [all_of([*static, scan(rng)]) for _ in range(5)]
    counts = []
    for mode in modes:
        assert cache.get(mode) is None  # walked on its first use
        plan = cache.get(mode)
        assert plan is not None
        counts.append(cache.compiled)
    assert counts == [1, 3, 4, 5, 6]
    assert not isinstance(cache.get(modes[0]), CompositePlan)
    for mode in modes[1:]:
        plan = cache.get(mode)
        assert isinstance(plan, CompositePlan)
        assert [segment.size for segment in plan.segments] == [4, 1]
        assert plan.segments[0].plan is cache.get(modes[1]).segments[0].plan  # type: ignore[union-attr]
        x = rng.uniform(-3.0, 3.0, 2)
        assert_close_rows(plan, mode, x, 0.0, 0.5)
    assert cache.compiled == 6
    # A new mode under a negation (another tree: its own runs), then one with a changed
    # static child: only the runs of children new to the cache are compiled.
    flipped = ~all_of([*static, modes[4].children[4]])
    cache.get(flipped)
    assert isinstance(cache.get(flipped), CompositePlan)
    assert cache.compiled == 8
    changed = all_of([*static[:2], DiskBarrier([0.0, 0.0], 0.1), static[3], scan(rng)])
    cache.get(changed)
    plan = cache.get(changed)
    assert isinstance(plan, CompositePlan)
    assert [segment.size for segment in plan.segments] == [2, 1, 1, 1]
    assert cache.compiled == 8 + 4  # the first two together, and the old static[3]: new runs


def test_filter_with_shared_static_map_gives_the_walks_input() -> None:
    """A LIDAR-like loop: mode = static map & new scan at every switch, ten filter calls per
    scan. The filter over the hybrid barrier (composite plans) gives the input of a filter
    that walks every mode, to 1e-12, and compiles one run per scan once warm."""
    rng = np.random.default_rng(1)
    static = all_of(DiskBarrier(rng.uniform(-3.0, 3.0, 2), 0.3) for _ in range(8))
    fence = HalfSpaceBarrier([0.0, 1.0], -3.0)
    hybrid = HybridBarrier(0.0, dim=2)
    walked = HybridBarrier(0.0, dim=2)
    fast = SafetyFilter(SingleIntegrator(2), hybrid, alpha=2.0, eps=0.5, on_infeasible="relax")
    slow = SafetyFilter(SingleIntegrator(2), walked, alpha=2.0, eps=0.5, on_infeasible="relax")
    slow._modes = None  # the reference: the walk of the hybrid barrier at every call
    x, t, calls = np.array([0.05, -0.1]), 0.0, 0
    for k in range(12):
        mode: Barrier = static & scan(rng) & fence
        if k % 3 == 2:
            mode = ~(~mode)
        alpha = class_k.linear(1.0 + k) if k % 2 else None
        hybrid.switch(t, mode, alpha=alpha)
        walked.switch(t, mode, alpha=alpha)
        for _ in range(10):
            u_nom = rng.uniform(-1.0, 1.0, 2)
            mine, theirs = fast.filter(x, u_nom, t), slow.filter(x, u_nom, t)
            np.testing.assert_allclose(mine.u, theirs.u, rtol=0.0, atol=1e-12)
            assert mine.active.leaves == theirs.active.leaves
            np.testing.assert_allclose(mine.active.values, theirs.active.values, atol=1e-12)
            x = x + 1e-2 * mine.u
            t += 1e-3
            calls += 1
    assert fast._modes is not None
    # The first mode whole; the second as three runs (the disks, its scan, the fence: both
    # static runs first met with the first scan); then a scan per mode (a mode under ¬¬ is
    # the same ∧: its runs are shared).
    assert fast._modes.compiled == 1 + 3 + 10


def test_unicycle_hybrid_mode_with_a_map_is_compiled_whole() -> None:
    """A mode whose root is a map (the look-ahead point of a unicycle) is not split."""
    hybrid = HybridBarrier(0.0, dim=3)
    safety = SafetyFilter(Unicycle(), hybrid, alpha=1.0, eps=0.2)
    obstacles = all_of(DiskBarrier(c, 0.3) for c in ([1.0, 0.0], [-0.5, 0.8]))
    for k in range(3):
        points = PointSetBarrier([[0.5 + 0.1 * k, 0.5]], 0.2)
        hybrid.switch(float(k), MappedBarrier(obstacles & points, OffsetPointMap(0.05)))
        for _ in range(2):
            active, _, _ = safety.rows([0.0, 0.0, 0.1], float(k))
        walk_rows = hybrid.almost_active([0.0, 0.0, 0.1], float(k), 0.2)
        assert active.leaves == walk_rows.leaves
        np.testing.assert_allclose(active.gradients, walk_rows.gradients, atol=1e-12)
    assert safety._modes is not None
    assert safety._modes.compiled == 3


@pytest.mark.parametrize("negated", [False, True])
def test_composite_with_no_near_run_and_infinite_root(negated: bool) -> None:
    """Empty point sets give h = ±∞: no rows, as the walk."""
    empty = PointSetBarrier(np.zeros((0, 2)), 0.2)
    other = PointSetBarrier(np.zeros((0, 2)), 0.3)
    barrier, plan = composite([empty, other], False, int(negated), [1])
    assert_same_rows(plan, barrier, np.zeros(2), 0.0, 1.0)


disk_like = st.one_of(
    st.builds(DiskBarrier, point, radius),
    st.builds(
        PointSetBarrier,
        st.lists(point, min_size=1, max_size=5).map(lambda m: np.array(m).reshape(-1, 2)),
        radius,
    ),
)


@settings(max_examples=200, deadline=None)
@given(
    st.lists(disk_like, min_size=2, max_size=8),
    st.booleans(),
    st.booleans(),
    cuts,
    point,
    margin,
)
def test_linked_disk_runs_keep_the_walks_rows(
    parts: list[Barrier],
    any_: bool,
    negated: bool,
    cut: list[int],
    x: np.ndarray,
    eps: float,
) -> None:
    """Runs that are each a flat ∧ of disks and points (the static map, a scan) under an ∧
    (or ¬ of an ∨) are linked into one kernel: composite ≡ walk, ties included."""
    kinds = [type(part) for part in parts]
    if any_:  # ¬(∨ of ¬disks): the ∧ of the same disks
        parts = [~part for part in parts]
    barrier, plan = composite(parts, any_, int(any_) + 2 * int(negated), cut)
    # A run is a flat kernel unless it is a single disk (a leaf at its root).
    flat = [s.size > 1 or kinds[s.start] is PointSetBarrier for s in plan.segments]
    assert (plan._linked is not None) == all(flat)
    assert_same_rows(plan, barrier, x, 0.0, eps)


def test_lidar_mode_is_linked_and_keeps_the_walks_rows() -> None:
    """static map & scan: after the first scan, one linked kernel of both runs."""
    rng = np.random.default_rng(3)
    static = all_of(DiskBarrier(rng.uniform(-3.0, 3.0, 2), 0.3) for _ in range(8))
    cache = PlanCache()
    for _ in range(4):
        mode = static & scan(rng)
        cache.get(mode)
        plan = cache.get(mode)
    assert isinstance(plan, CompositePlan)
    assert plan._linked is not None
    for eps in (0.0, 0.3, 3.0, 100.0):
        for _ in range(20):
            assert_close_rows(plan, mode, rng.uniform(-3.0, 3.0, 2), 0.0, eps)


def test_a_walked_run_is_valued_once() -> None:
    """A run that does not compile is valued once per evaluation: the value of the first
    phase (h = min_S w_S) is the one its walk tests against h."""
    calls: list[float] = []

    class Counted(HybridBarrier):
        def _value(self, x: np.ndarray, t: float) -> float:
            calls.append(t)
            return super()._value(x, t)

    hybrid = Counted(0.0)
    hybrid.switch(0.0, DiskBarrier([1.0, 0.0], 0.5))
    barrier, plan = composite([DiskBarrier([-1.0, 0.0], 0.5), hybrid], False, 0, [1])
    assert plan.segments[1].plan is None
    for eps in (0.0, 1e6):
        calls.clear()
        *_, parts = plan.evaluate(np.array([0.9, 0.0]), 0.0, eps)
        assert len(calls) == 1
        assert len(parts) == (2 if eps else 1)
        assert_same_rows(plan, barrier, np.array([0.9, 0.0]), 0.0, eps)


@pytest.mark.parametrize("any_", [False, True])
def test_linked_kernel_compiled_gives_the_numpy_rows(any_: bool) -> None:
    """The linked kernel of a static map and a scan, compiled (numba) and on NumPy's path:
    the same rows bit for bit, on states with ties, overflow and NaN included."""
    from importlib.util import find_spec

    rng = np.random.default_rng(9)
    parts: list[Barrier] = [DiskBarrier(rng.uniform(-3.0, 3.0, 2), 0.3) for _ in range(8)]
    parts.append(scan(rng))
    if any_:  # ¬(∨ of ¬disks): the ∧ of the same disks
        parts = [~part for part in parts]
    plans = []
    for jit in ("1", "0"):
        with pytest.MonkeyPatch.context() as patch:
            patch.setenv("HNBF_JIT", jit)
            plans.append(composite(parts, any_, int(any_), [8]))
    (barrier, compiled), (_, reference) = plans
    assert compiled._linked is not None
    assert reference._linked is not None
    assert reference._linked[0].compiled is None
    # Compiled under HNBF_JIT=1 wherever numba is installed, whatever the outer HNBF_JIT.
    assert (compiled._linked[0].compiled is not None) == (find_spec("numba") is not None)
    states = [*rng.uniform(-3.0, 3.0, (20, 2)), np.zeros(2), np.array([1e200, 0.0])]
    for x in states:
        for eps in (0.0, 0.3, 100.0):
            with np.errstate(over="ignore", invalid="ignore"):
                mine, theirs = compiled.evaluate(x, 0.0, eps), reference.evaluate(x, 0.0, eps)
            assert np.asarray(mine[0]).tobytes() == np.asarray(theirs[0]).tobytes()
            for a, b in zip(mine[1:4], theirs[1:4], strict=True):
                assert a.shape == b.shape
                assert a.tobytes() == b.tobytes()
            assert compiled.leaves(mine[4]) == reference.leaves(theirs[4])
            if np.isfinite(x).all() and abs(x[0]) < 1e100:
                assert_same_rows(compiled, barrier, x, 0.0, eps)
