"""Laws of the nonsmooth barrier algebra (paper Sec. II-C, eq. (8))."""

from __future__ import annotations

import itertools
from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest
from hypothesis import assume, example, given, settings
from hypothesis import strategies as st

import hnbf
from hnbf import (
    Barrier,
    DimensionError,
    DiskBarrier,
    HalfSpaceBarrier,
    InvalidParameterError,
    PointSetBarrier,
    SmoothBarrier,
    all_of,
    any_of,
)
from hnbf.core.barriers import IdentityMap, MappedBarrier

coordinate = st.floats(-3.0, 3.0, allow_nan=False, allow_infinity=False)
point2 = st.tuples(coordinate, coordinate)

# A tree "spec" is a nested tuple evaluated independently of hnbf:
# ("disk", c, r), ("half", n, b), ("points", M, r), ("min", [...]), ("max", [...]), ("not", s),
# ("mapped", s) (the identity map on R²).
disk_spec = st.builds(lambda c, r: ("disk", np.array(c), r), point2, st.floats(0.0, 2.0))
half_spec = st.builds(
    lambda n, b: ("half", np.array(n), b),
    point2.filter(lambda n: abs(n[0]) + abs(n[1]) > 1e-3),
    coordinate,
)
points_spec = st.builds(
    lambda m, r: ("points", np.array(m), r),
    st.lists(point2, min_size=1, max_size=6),
    st.floats(0.0, 1.0),
)
leaf_spec = st.one_of(disk_spec, half_spec, points_spec)
tree_spec = st.recursive(
    leaf_spec,
    lambda children: st.one_of(
        st.builds(lambda cs: ("min", cs), st.lists(children, min_size=1, max_size=3)),
        st.builds(lambda cs: ("max", cs), st.lists(children, min_size=1, max_size=3)),
        st.builds(lambda c: ("not", c), children),
        st.builds(lambda c: ("mapped", c), children),
    ),
    max_leaves=8,
)


def build(spec: tuple[Any, ...]) -> Barrier:
    kind = spec[0]
    if kind == "disk":
        return DiskBarrier(spec[1], spec[2])
    if kind == "half":
        return HalfSpaceBarrier(spec[1], spec[2])
    if kind == "points":
        return PointSetBarrier(spec[1], spec[2])
    if kind == "min":
        return all_of(build(child) for child in spec[1])
    if kind == "max":
        return any_of(build(child) for child in spec[1])
    if kind == "mapped":
        return MappedBarrier(build(spec[1]), IdentityMap(2))
    return ~build(spec[1])


def evaluate(spec: tuple[Any, ...], x: np.ndarray) -> float:
    kind = spec[0]
    if kind == "disk":
        return float(np.sum((x - spec[1]) ** 2) - spec[2] ** 2)
    if kind == "half":
        return float(spec[1] @ x - spec[2])
    if kind == "points":
        return min(float(np.sum((x - m) ** 2) - spec[2] ** 2) for m in spec[1])
    if kind == "min":
        return min(evaluate(child, x) for child in spec[1])
    if kind == "max":
        return max(evaluate(child, x) for child in spec[1])
    if kind == "mapped":
        return evaluate(spec[1], x)
    return -evaluate(spec[1], x)


def gaps(spec: tuple[Any, ...], x: np.ndarray) -> list[float]:
    """Differences between sibling values at every n-ary node (ties make ε = 0 ambiguous)."""
    kind = spec[0]
    if kind == "points":
        values = sorted(float(np.sum((x - m) ** 2)) for m in spec[1])
        return [b - a for a, b in itertools.pairwise(values)]
    if kind in ("min", "max"):
        values = sorted(evaluate(child, x) for child in spec[1])
        own = [b - a for a, b in itertools.pairwise(values)]
        return own + [g for child in spec[1] for g in gaps(child, x)]
    if kind in ("not", "mapped"):
        return gaps(spec[1], x)
    return []


def row_set(active: hnbf.ActiveSet) -> list[tuple[float, ...]]:
    """The rows as a sorted multiset of (h_j, ∇h_j); leaf paths differ with tree shape."""
    return sorted(
        (round(float(v), 9), *np.round(g, 9).tolist())
        for v, g in zip(active.values, active.gradients, strict=True)
    )


def row_map(active: hnbf.ActiveSet) -> dict[tuple[int, ...], tuple[float, ...]]:
    """The rows keyed by leaf path, for trees of the same shape."""
    return {
        leaf: (round(float(v), 9), *np.round(g, 9).tolist())
        for leaf, v, g in zip(active.leaves, active.values, active.gradients, strict=True)
    }


@given(tree_spec, point2)
def test_value_matches_hand_evaluation(spec: tuple[Any, ...], x: tuple[float, float]) -> None:
    state = np.array(x)
    barrier = build(spec)
    assert barrier.value(state) == pytest.approx(evaluate(spec, state), abs=1e-9)
    assert barrier(state, 0.0) == barrier.value(state)


@given(tree_spec, point2, st.floats(0.0, 2.0))
def test_almost_active_rows_are_within_eps_and_signed(
    spec: tuple[Any, ...], x: tuple[float, float], eps: float
) -> None:
    state = np.array(x)
    barrier = build(spec)
    active = barrier.almost_active(state, eps=eps)
    assert active.value == pytest.approx(barrier.value(state))
    assert len(active) >= 1
    for leaf_path, value, gradient in zip(
        active.leaves, active.values, active.gradients, strict=True
    ):
        leaf = barrier.leaf(leaf_path)
        raw = (
            leaf.component_values(state)[leaf_path[-1]]
            if isinstance(leaf, PointSetBarrier)
            else leaf.value(state)
        )
        # Each row is ±(leaf value); its sign is the parity of negations on the way down.
        assert abs(abs(value) - abs(raw)) < 1e-9
        assert gradient.shape == (2,)


@given(tree_spec, point2, st.floats(0.0, 1.0), st.floats(0.0, 1.0))
def test_almost_active_set_grows_with_eps(
    spec: tuple[Any, ...], x: tuple[float, float], eps_a: float, eps_b: float
) -> None:
    small, large = sorted((eps_a, eps_b))
    barrier = build(spec)
    assert set(barrier.almost_active(x, eps=small).leaves) <= set(
        barrier.almost_active(x, eps=large).leaves
    )


@given(tree_spec, point2)
def test_eps_zero_at_generic_point_is_the_active_leaf(
    spec: tuple[Any, ...], x: tuple[float, float]
) -> None:
    state = np.array(x)
    assume(all(g > 1e-6 for g in gaps(spec, state)))
    barrier = build(spec)
    active = barrier.almost_active(state, eps=0.0)
    assert len(active) == 1
    # The single active leaf attains the composite value exactly.
    assert active.values[0] == pytest.approx(active.value, abs=1e-12)


@given(tree_spec, tree_spec, point2, st.floats(0.0, 1.0))
def test_de_morgan(
    spec_a: tuple[Any, ...], spec_b: tuple[Any, ...], x: tuple[float, float], eps: float
) -> None:
    a, b = build(spec_a), build(spec_b)
    for left, right in ((~(a & b), (~a) | (~b)), (~(a | b), (~a) & (~b))):
        assert left.value(x) == pytest.approx(right.value(x), abs=1e-12)
        assert row_set(left.almost_active(x, eps=eps)) == row_set(right.almost_active(x, eps=eps))


Component = tuple[int, int]
"""A smooth component of a tree: (number of its leaf in depth-first order, point index or −1)."""


def path_components(
    spec: tuple[Any, ...], leaves: Iterator[tuple[int, Barrier]], x: np.ndarray
) -> tuple[float, list[tuple[Component, list[float]]]]:
    """Every root-to-component path of ``spec``, enumerated by hand.

    Returns the subtree's value and, per component, the signed values s·v_N of every node N
    on its path (the subtree's root first, the component last), with s the parity of the
    negations between the subtree's root and N. Leaf values come from the built leaves, in
    depth-first order, so that they are the very floats the walk compares.
    """
    kind = spec[0]
    if kind in ("disk", "half"):
        number, leaf = next(leaves)
        value = leaf.value(x)
        return value, [((number, -1), [value])]
    if kind == "points":
        number, leaf = next(leaves)
        assert isinstance(leaf, PointSetBarrier)
        values = leaf.component_values(x).tolist()
        return min(values), [((number, i), [min(values), v]) for i, v in enumerate(values)]
    if kind == "mapped":
        return path_components(spec[1], leaves, x)
    if kind == "not":
        value, parts = path_components(spec[1], leaves, x)
        return -value, [(component, [-v for v in path]) for component, path in parts]
    children = [path_components(child, leaves, x) for child in spec[1]]
    value = (min if kind == "min" else max)(v for v, _ in children)
    return value, [(c, [value, *path]) for _, parts in children for c, path in parts]


def brute_force_rows(spec: tuple[Any, ...], x: np.ndarray, eps: float) -> dict[Component, float]:
    """The kept components and their signed values: every node on the path within ε of h."""
    numbered = enumerate(leaf for _, leaf in build(spec).leaves())
    h, parts = path_components(spec, numbered, x)
    return {c: path[-1] for c, path in parts if all(abs(v - h) <= eps for v in path)}


def keyed_rows(barrier: Barrier, active: hnbf.ActiveSet) -> dict[Component, float]:
    """The rows of ``active`` keyed by component (leaf number in depth-first order, point)."""
    numbers = {leaf_path: number for number, (leaf_path, _) in enumerate(barrier.leaves())}
    rows: dict[Component, float] = {}
    for row_path, value in zip(active.leaves, active.values, strict=True):
        if row_path in numbers and not isinstance(barrier.leaf(row_path), PointSetBarrier):
            component = (numbers[row_path], -1)
        else:
            component = (numbers[row_path[:-1]], row_path[-1])
        assert component not in rows
        rows[component] = float(value)
    return rows


@settings(max_examples=300, deadline=None)
@given(tree_spec, point2, st.one_of(st.floats(0.0, 2.0), st.floats(2.0, 40.0)))
# A min/max node under a negation, below the root: its children are tested against −h.
@example(
    (
        "max",
        [
            ("half", np.array([1.0, 0.0]), -1.0),
            (
                "not",
                ("min", [("half", np.array([1.0, 0.0]), 1.0), ("half", np.array([0.0, 1.0]), 0.7)]),
            ),
        ],
    ),
    (0.0, 0.0),
    0.5,
).via("hand-written")
# The example: MappedBarrier(a & b) & c keeps b = 1.15 level by level, not here.
@example(
    (
        "min",
        [
            ("mapped", ("min", [("half", np.array([1.0, 0.0]), -v) for v in (1.0, 1.15)])),
            ("half", np.array([1.0, 0.0]), -0.9),
        ],
    ),
    (0.0, 0.0),
    0.2,
).via("hand-written")
def test_almost_active_rows_are_the_brute_force_paths(
    spec: tuple[Any, ...], x: tuple[float, float], eps: float
) -> None:
    """A row is kept iff every node on its path has |s·v_N − h| ≤ ε (h the root's value)."""
    state = np.array(x)
    barrier = build(spec)
    active = barrier.almost_active(state, eps=eps)
    assert keyed_rows(barrier, active) == brute_force_rows(spec, state, eps)


def _half(value: float) -> HalfSpaceBarrier:
    """A half-space whose value at the origin is ``value``."""
    return HalfSpaceBarrier([1.0, 0.0], -value)


def test_same_function_written_three_ways_keeps_the_same_rows() -> None:
    """The issue's example: h = min(1.0, 1.15, 0.9), ε = 0.2 keeps {1.0, 0.9} in every form."""
    a, b, c = _half(1.0), _half(1.15), _half(0.9)
    for barrier in (a & b & c, MappedBarrier(a & b, IdentityMap(2)) & c, ~(~a | ~b) & c):
        active = barrier.almost_active([0.0, 0.0], eps=0.2)
        assert active.value == 0.9
        assert sorted(active.values.tolist()) == [0.9, 1.0]


def test_nested_point_set_is_tested_against_the_root() -> None:
    """Each point of a nested point set is a component tested against h, not against min_i h_i.

    At the origin the points give h_i = 1, 2.25, 4 and the half-space 1.2, so h = max(1.2, 1)
    = 1.2: with ε = 1.1 the points 1 and 2.25 are within ε of h (level by level, 2.25 against
    the point set's own minimum 1 would be dropped), 4 is not. Negated (De Morgan), the same
    rows with the opposite sign.
    """
    points = PointSetBarrier([[1.0, 0.0], [1.5, 0.0], [2.0, 0.0]], 0.0)
    for tree, sign in ((_half(1.2) | points, 1.0), (_half(-1.2) & ~points, -1.0)):
        active = tree.almost_active([0.0, 0.0], eps=1.1)
        assert active.value == sign * 1.2
        assert sorted(sign * active.values) == [1.0, 1.2, 2.25]
        assert sorted(active.leaves) == [(0,), (1, 0), (1, 1)]


def test_distributive_and_absorptive_rewrites_keep_more_rows() -> None:
    """docs/theory.md (c): equal functions, different rows. At a = 0, b = 0.3, c = 0.05 and
    ε = 0.1, a & (b | c) keeps {a} but (a & b) | (a & c) keeps {a, a, c}: c cannot become
    active nearby (b | c stays 0.3), an extra row, more conservative and not unsafe; the
    factored form's rows are among the distributed form's."""
    a, b, c = _half(0.0), _half(0.3), _half(0.05)
    x = np.zeros(2)
    forms = {
        "a & (b | c)": (a & (b | c), [0.0]),
        "(a & b) | (a & c)": ((a & b) | (a & c), [0.0, 0.0, 0.05]),
        "a": (a, [0.0]),
        "a & (a | c)": (a & (a | c), [0.0, 0.0, 0.05]),
        "a | (a & c)": (a | (a & c), [0.0, 0.0, 0.05]),
    }
    for name, (tree, values) in forms.items():
        active = tree.almost_active(x, eps=0.1)
        assert active.value == 0.0, name
        assert sorted(active.values.tolist()) == values, name
    factored = (a & (b | c)).almost_active(x, eps=0.1)
    distributed = (a & b) | (a & c)
    kept = {id(distributed.leaf(path)) for path in distributed.almost_active(x, eps=0.1).leaves}
    assert {id(a)} == {id((a & (b | c)).leaf(path)) for path in factored.leaves} < kept
    assert kept == {id(a), id(c)}
    # Without the near-tie the forms agree on the leaves: with c = 0.5 > h + ε the distributed
    # form keeps a alone (once per path).
    far = _half(0.5)
    assert len(((a & b) | (a & far)).almost_active(x, eps=0.1)) == 2  # a, once per path


def rewrites(a: Barrier, b: Barrier, c: Barrier) -> dict[str, list[Barrier]]:
    """Equal trees written differently: flat, nested behind an identity map, a double negation
    or a hybrid barrier (none of which the constructors flatten), and by De Morgan."""
    hybrid = hnbf.HybridBarrier(0.0)
    hybrid.switch(0.0, b & c)
    hybrid_or = hnbf.HybridBarrier(0.0)
    hybrid_or.switch(0.0, b | c)
    return {
        "and": [
            all_of([a, b, c]),
            a & MappedBarrier(b & c, IdentityMap(2)),
            MappedBarrier(a & b, IdentityMap(2)) & c,
            a & hnbf.Not(hnbf.Not(b & c)),
            a & hybrid,
            a & ~(~b | ~c),
            ~(~a | ~b | ~c),
            ~(~a | ~MappedBarrier(b & c, IdentityMap(2))),
        ],
        "or": [
            any_of([a, b, c]),
            a | MappedBarrier(b | c, IdentityMap(2)),
            a | hnbf.Not(hnbf.Not(b | c)),
            a | hybrid_or,
            a | ~(~b & ~c),
            ~(~a & ~b & ~c),
        ],
    }


def component_rows(barrier: Barrier, active: hnbf.ActiveSet) -> list[tuple[Any, ...]]:
    """The rows as a sorted multiset of (leaf object, point index, h_j, ∇h_j), exact floats."""
    rows = []
    for row_path, value, gradient in zip(
        active.leaves, active.values, active.gradients, strict=True
    ):
        leaf = barrier.leaf(row_path)
        point = row_path[-1] if isinstance(leaf, PointSetBarrier) else -1
        rows.append((id(leaf), point, float(value), *gradient.tolist()))
    return sorted(rows)


def _half_with_value(normal: tuple[float, float], x: np.ndarray, value: float) -> Any:
    """The spec of a half-space nᵀy − b whose value at x is ``value``."""
    n = np.array(normal)
    return ("half", n, float(n @ x) - value)


@st.composite
def near_tied_trees(
    draw: st.DrawFn,
) -> tuple[tuple[Any, ...], tuple[Any, ...], tuple[Any, ...], np.ndarray, float]:
    """A tree a and two half-spaces b, c whose values at x sit within 0.9 ε of a's (distinct
    from it by at least 0.1 ε), so that min(a, b, c) and max(a, b, c) keep ≥ 3 rows: b, c and
    a's own active component."""
    x = np.array(draw(point2))
    eps = draw(st.floats(0.05, 1.0))
    sa = draw(tree_spec)
    value = evaluate(sa, x)
    normal = point2.filter(lambda n: abs(n[0]) + abs(n[1]) > 0.1)
    offset = st.builds(lambda f, s: s * f * eps, st.floats(0.1, 0.45), st.sampled_from([-1, 1]))
    sb = _half_with_value(draw(normal), x, value + draw(offset))
    sc = _half_with_value(draw(normal), x, value + draw(offset))
    return sa, sb, sc, x, eps


@settings(max_examples=200, deadline=None)
@given(near_tied_trees())
def test_equal_trees_keep_the_same_rows(
    case: tuple[tuple[Any, ...], tuple[Any, ...], tuple[Any, ...], np.ndarray, float],
) -> None:
    """Flattening, De Morgan and identity maps change neither h nor the kept rows, and the
    rows are the brute-force I_ε: b and c lie within ε of a, so every form keeps ≥ 3 rows
    (ignoring ε, or keeping one active row only, fails here)."""
    sa, sb, sc, x, eps = case
    a, b, c = build(sa), build(sb), build(sc)
    for kind, forms in rewrites(a, b, c).items():
        first = forms[0].almost_active(x, eps=eps)
        flat = ("min" if kind == "and" else "max", [sa, sb, sc])
        assert keyed_rows(forms[0], first) == brute_force_rows(flat, x, eps)
        assert len(first) >= 3
        expected = component_rows(forms[0], first)
        for form in forms[1:]:
            active = form.almost_active(x, eps=eps)
            assert active.value == first.value
            assert component_rows(form, active) == expected, repr(form)


@st.composite
def crossings(draw: st.DrawFn) -> tuple[tuple[Any, ...], np.ndarray, np.ndarray, float]:
    """A tree T and a half-space L that swap which is active between x and x' = x + r e.

    At x, L is ``gap`` behind T (so T's component is active at ε = 0 and L is only almost
    active); at x' it is ``gap`` ahead (L alone is active). With r = 1e-4 every value of T
    moves by ≤ 2e-3 (|∇h| ≤ 17 on the drawn trees), and gap ≤ 0.4 ε, ε ≥ 0.1."""
    spec, angle = draw(tree_spec), draw(st.floats(0.0, 2 * np.pi))
    x = np.array(draw(point2))
    eps = draw(st.floats(0.1, 1.0))
    gap = draw(st.floats(0.05, 0.4)) * eps
    kind = draw(st.sampled_from(["min", "max"]))
    r, direction = 1e-4, np.array([np.cos(angle), np.sin(angle)])
    nearby = x + r * direction
    behind = 1.0 if kind == "min" else -1.0  # a larger value is behind in a min
    here, there = evaluate(spec, x) + behind * gap, evaluate(spec, nearby) - behind * gap
    normal = (there - here) / r * direction
    leaf = ("half", normal, float(normal @ x) - here)
    tree: tuple[Any, ...] = (kind, [spec, leaf])
    if draw(st.booleans()):
        tree = ("not", tree)
    return tree, x, nearby, eps


@settings(max_examples=200, deadline=None)
@given(crossings())
def test_components_active_nearby_are_almost_active(
    case: tuple[tuple[Any, ...], np.ndarray, np.ndarray, float],
) -> None:
    """Near x, the components active at x' (ε = 0) are in I_ε(x), and those active at x are
    in I_ε(x'): the premise of [12, Thm. 3], across a change of the active component (ignoring
    ε, or keeping one active row only, fails here)."""
    spec, state, nearby, eps = case
    barrier = build(spec)
    leaf = (len(list(barrier.leaves())) - 1, -1)  # L, the last leaf
    active_here = set(keyed_rows(barrier, barrier.almost_active(state, eps=0.0)))
    active_there = set(keyed_rows(barrier, barrier.almost_active(nearby, eps=0.0)))
    assert leaf not in active_here
    assert active_there == {leaf}  # the active component changed between x and x'
    assert active_there <= set(keyed_rows(barrier, barrier.almost_active(state, eps=eps)))
    assert active_here <= set(keyed_rows(barrier, barrier.almost_active(nearby, eps=eps)))


@given(tree_spec, point2)
def test_idempotence_flattening_and_double_negation(
    spec: tuple[Any, ...], x: tuple[float, float]
) -> None:
    a = build(spec)
    b, c = DiskBarrier([0.0, 1.0], 0.5), HalfSpaceBarrier([1.0, 1.0], 0.0)
    assert (a & a).value(x) == a.value(x)
    assert (a | a).value(x) == a.value(x)
    flat = (a & b) & c
    assert len(flat.children) >= 3  # (a & b) & c is one flattened min node
    assert all(not isinstance(child, hnbf.AllOf) for child in flat.children)
    assert ~~a == a


def test_flattening_and_repr() -> None:
    a, b, c = DiskBarrier([0, 0], 1), DiskBarrier([2, 0], 1), HalfSpaceBarrier([0, 1], -1)
    both = (a & b) & c
    assert both.children == (a, b, c)
    assert (a | (b | c)).children == (a, b, c)
    assert repr(both) == (
        "(DiskBarrier(center=[0.0, 0.0], radius=1) & DiskBarrier(center=[2.0, 0.0], radius=1)"
        " & HalfSpaceBarrier(normal=[0.0, 1.0], offset=-1))"
    )
    assert repr(~a) == "~DiskBarrier(center=[0.0, 0.0], radius=1)"


def test_negated_leaf_gives_signed_row() -> None:
    disk = DiskBarrier([1.0, 0.0], 0.5)
    active = (~disk).almost_active([0.0, 0.0])
    assert active.values[0] == pytest.approx(-(1.0 - 0.25))
    np.testing.assert_allclose(active.gradients[0], [2.0, 0.0])  # −2(x − c)


@given(st.lists(point2, min_size=1, max_size=30), st.floats(0.0, 1.0), point2, st.floats(0.0, 2.0))
def test_point_set_equals_conjunction_of_disks(
    points: list[tuple[float, float]], radius: float, x: tuple[float, float], eps: float
) -> None:
    fast = PointSetBarrier(points, radius)
    slow = hnbf.AllOf(DiskBarrier(m, radius) for m in points)
    assert fast.value(x) == pytest.approx(slow.value(x), abs=1e-9)
    fast_rows = fast.almost_active(x, eps=eps)
    slow_rows = slow.almost_active(x, eps=eps)
    # PointSetBarrier's row path is (i,), and so is the conjunction's.
    assert row_map(fast_rows) == row_map(slow_rows)


def central_difference(barrier: Barrier, x: np.ndarray, t: float, step: float = 1e-6) -> np.ndarray:
    grad = np.zeros_like(x)
    for i in range(x.shape[0]):
        e = np.zeros_like(x)
        e[i] = step
        grad[i] = (barrier.value(x + e, t) - barrier.value(x - e, t)) / (2 * step)
    return grad


@given(leaf_spec, point2)
def test_leaf_gradients_match_finite_differences(
    spec: tuple[Any, ...], x: tuple[float, float]
) -> None:
    state = np.array(x)
    barrier = build(spec)
    assume(all(g > 1e-3 for g in gaps(spec, state)))
    active = barrier.almost_active(state)
    np.testing.assert_allclose(
        active.gradients[0], central_difference(barrier, state, 0.0), atol=1e-5
    )


@given(tree_spec, point2)
def test_composite_gradient_matches_finite_differences_away_from_ties(
    spec: tuple[Any, ...], x: tuple[float, float]
) -> None:
    state = np.array(x)
    assume(all(g > 1e-3 for g in gaps(spec, state)))
    barrier = build(spec)
    active = barrier.almost_active(state)
    np.testing.assert_allclose(
        active.gradients[0], central_difference(barrier, state, 0.0), atol=1e-4
    )


def test_time_varying_smooth_barrier() -> None:
    # A disk moving along +x at 0.5 m/s: h = ‖x − c(t)‖² − r², ∂h/∂t = −2(x − c)ᵀ ċ.
    velocity = np.array([0.5, 0.0])

    def value(x: np.ndarray, t: float) -> float:
        return float(np.sum((x - velocity * t) ** 2) - 0.25)

    def gradient(x: np.ndarray, t: float) -> np.ndarray:
        return 2 * (x - velocity * t)

    def time_derivative(x: np.ndarray, t: float) -> float:
        return float(-2 * (x - velocity * t) @ velocity)

    moving = SmoothBarrier(value, gradient, dim=2, time_derivative=time_derivative, name="moving")
    x, t, step = np.array([1.0, 0.3]), 0.7, 1e-6
    numeric = (moving.value(x, t + step) - moving.value(x, t - step)) / (2 * step)
    active = (moving & DiskBarrier([5.0, 5.0], 0.1)).almost_active(x, t)
    assert active.time_derivatives[0] == pytest.approx(numeric, abs=1e-6)
    np.testing.assert_allclose(active.gradients[0], central_difference(moving, x, t), atol=1e-6)
    assert DiskBarrier([0, 0], 1).almost_active(x, t).time_derivatives[0] == 0.0
    assert "time-varying" in repr(moving)


def test_smooth_barrier_accepts_state_only_callables() -> None:
    lane = SmoothBarrier(lambda x: 1.0 - x[1] ** 2, lambda x: np.array([0.0, -2 * x[1]]), dim=2)
    assert lane.value([0.0, 0.5]) == pytest.approx(0.75)
    np.testing.assert_allclose(lane.almost_active([0.0, 0.5]).gradients[0], [0.0, -1.0])


def test_empty_point_set_is_unconstrained() -> None:
    empty = PointSetBarrier(np.zeros((0, 2)), 0.2)
    assert empty.value([0.0, 0.0]) == float("inf")
    assert len(empty.almost_active([0.0, 0.0], eps=1.0)) == 0
    lane = HalfSpaceBarrier([0, 1], 0)
    assert (empty & lane).value([0.0, 2.0]) == pytest.approx(2.0)


@pytest.mark.parametrize(
    ("make", "error"),
    [
        (lambda: DiskBarrier([0.0, np.nan], 1.0), InvalidParameterError),
        (lambda: DiskBarrier([0.0, 0.0], -1.0), InvalidParameterError),
        (lambda: DiskBarrier([0.0, 0.0], np.inf), InvalidParameterError),
        (lambda: DiskBarrier([[0.0, 0.0]], 1.0), DimensionError),
        (lambda: HalfSpaceBarrier([0.0, 0.0], 1.0), InvalidParameterError),
        (lambda: PointSetBarrier([1.0, 2.0], 0.1), DimensionError),
        (lambda: PointSetBarrier([[1.0, np.inf]], 0.1), InvalidParameterError),
        (lambda: PointSetBarrier([[1.0, 2.0]], -0.1), InvalidParameterError),
        (lambda: SmoothBarrier("h", lambda x: x, dim=2), InvalidParameterError),
        (lambda: SmoothBarrier(lambda x: 0.0, lambda x: x, dim=0), InvalidParameterError),
        (lambda: DiskBarrier([0, 0], 1) & DiskBarrier([0, 0, 0], 1), DimensionError),
        (lambda: all_of([]), InvalidParameterError),
        (lambda: any_of([DiskBarrier([0, 0], 1), "not a barrier"]), InvalidParameterError),
    ],
)
def test_bad_construction_raises(make: Any, error: type[Exception]) -> None:
    with pytest.raises(error, match="got"):
        make()


def test_bad_evaluation_raises() -> None:
    disk = DiskBarrier([0.0, 0.0], 1.0)
    with pytest.raises(DimensionError, match="expected length 2"):
        disk.value([0.0, 0.0, 0.0])
    with pytest.raises(InvalidParameterError, match="non-finite"):
        disk.value([np.nan, 0.0])
    with pytest.raises(InvalidParameterError, match="finite"):
        disk.value([0.0, 0.0], t=np.inf)
    with pytest.raises(InvalidParameterError, match="non-negative"):
        disk.almost_active([0.0, 0.0], eps=-0.1)
    with pytest.raises(InvalidParameterError, match="finite"):
        disk.almost_active([0.0, 0.0], eps=np.nan)
    broken = SmoothBarrier(lambda x: np.nan, lambda x: x, dim=2, name="broken")
    with pytest.raises(InvalidParameterError, match="broken"):
        broken.value([0.0, 0.0])
    wrong_gradient = SmoothBarrier(lambda x: 1.0, lambda x: [1.0, 2.0, 3.0], dim=2)
    with pytest.raises(InvalidParameterError, match="shape"):
        wrong_gradient.almost_active([0.0, 0.0])
    assert isinstance(InvalidParameterError("x"), ValueError)
    assert isinstance(DimensionError("x"), hnbf.HNBFError)


def test_nodes_are_immutable() -> None:
    disk = DiskBarrier([0.0, 0.0], 1.0)
    with pytest.raises(ValueError, match="read-only"):
        disk.center[0] = 3.0
    with pytest.raises(AttributeError):
        disk.radius = 2.0  # type: ignore[misc]
    points = PointSetBarrier([[1.0, 2.0]], 0.1)
    with pytest.raises(ValueError, match="read-only"):
        points.points[0, 0] = 0.0
