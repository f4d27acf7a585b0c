"""Piecewise-constant hybrid barriers (paper eq. (10), Thm. 2) and jump admissibility (Def. 2)."""

from __future__ import annotations

import copy
import math
import warnings
from typing import Any

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

import hnbf
from hnbf import (
    DimensionError,
    DiskBarrier,
    HalfSpaceBarrier,
    HybridBarrier,
    InvalidParameterError,
    Jump,
    JumpWarning,
    PointSetBarrier,
    SmoothBarrier,
    SwitchingError,
)
from hnbf.core.class_k import cubic, linear

coordinate = st.floats(-3.0, 3.0, allow_nan=False, allow_infinity=False)
point2 = st.tuples(coordinate, coordinate)
point_sets = st.lists(point2, min_size=1, max_size=6)
gaps = st.lists(st.floats(0.05, 2.0), min_size=1, max_size=5)


def modes_at(
    t0: float, increments: list[float], sets: list[list[tuple[float, float]]]
) -> tuple[HybridBarrier, list[float], list[PointSetBarrier]]:
    hybrid = HybridBarrier(t0)
    times = [t0]
    for gap in increments[: len(sets) - 1]:
        times.append(times[-1] + gap)
    barriers = [PointSetBarrier(points, 0.3) for points in sets[: len(times)]]
    for k, (tau, barrier) in enumerate(zip(times, barriers, strict=True)):
        hybrid.switch(tau, barrier, alpha=linear(1.0 + k))
    return hybrid, times, barriers


def test_public_names() -> None:
    assert hnbf.HybridBarrier is HybridBarrier
    assert hnbf.Jump is Jump
    assert issubclass(HybridBarrier, hnbf.Barrier)


@given(
    st.floats(-5.0, 5.0),
    gaps,
    st.lists(point_sets, min_size=1, max_size=6),
    point2,
    st.floats(0.0, 1.0),
    st.floats(0.0, 0.5),
)
def test_value_and_rows_are_those_of_the_mode_in_force(
    t0: float,
    increments: list[float],
    sets: list[list[tuple[float, float]]],
    x: tuple[float, float],
    fraction: float,
    eps: float,
) -> None:
    hybrid, times, barriers = modes_at(t0, increments, sets)
    assert hybrid.switching_times == tuple(times)
    ends = [*times[1:], times[-1] + 1.0]
    for k, (start, end) in enumerate(zip(times, ends, strict=True)):
        t = start + fraction * (end - start)
        if t >= end:
            t = start
        mode = hybrid.mode(t)
        assert mode.k == k
        assert mode.barrier is barriers[k]
        assert mode.alpha == linear(1.0 + k)
        assert hybrid.class_k_at(t) == linear(1.0 + k)
        assert hybrid.value(x, t) == barriers[k].value(x, t)
        mine, theirs = hybrid.almost_active(x, t, eps), barriers[k].almost_active(x, t, eps)
        assert mine.value == theirs.value
        assert mine.leaves == theirs.leaves  # the hybrid node is transparent in leaf paths
        np.testing.assert_array_equal(mine.gradients, theirs.gradients)
        np.testing.assert_array_equal(mine.values, theirs.values)


def test_first_switch_must_be_at_t0_and_later_ones_increase() -> None:
    hybrid = HybridBarrier(1.0)
    disk = DiskBarrier([0.0, 0.0], 1.0)
    with pytest.raises(SwitchingError, match="t0"):
        hybrid.switch(1.5, disk)
    hybrid.switch(1.0, disk)
    for bad in (1.0, 0.5, math.nan, math.inf):
        with pytest.raises(SwitchingError):
            hybrid.switch(bad, disk)
    assert hybrid.switching_times == (1.0,)
    assert len(hybrid) == 1


def test_querying_without_a_mode_or_before_t0_raises() -> None:
    hybrid = HybridBarrier(0.0)
    assert hybrid.switching_times == ()
    assert hybrid.jumps == []
    for query in (
        lambda: hybrid.value([0.0, 0.0], 0.0),
        lambda: hybrid.dim,
        lambda: hybrid.mode(0.0),
        lambda: hybrid.class_k_at(0.0),
        lambda: list(hybrid.leaves()),
    ):
        with pytest.raises(SwitchingError, match="no mode yet"):
            query()
    assert "no modes" in repr(hybrid)
    hybrid.switch(0.0, DiskBarrier([0.0, 0.0], 1.0))
    with pytest.raises(SwitchingError, match="t0"):
        hybrid.value([0.0, 0.0], -0.1)


def test_dimension_known_before_the_first_switch() -> None:
    """dim=n (or adopt_dim) fixes n before the first switch, so a filter can be built first."""
    from hnbf import SafetyFilter
    from hnbf.core.systems import SingleIntegrator

    hybrid = HybridBarrier(0.0, dim=2)
    assert hybrid.dim == 2
    with pytest.raises(SwitchingError, match="no mode yet"):
        hybrid.value([0.0, 0.0])
    with pytest.raises(DimensionError, match="expected 2"):
        hybrid.switch(0.0, DiskBarrier([0.0, 0.0, 0.0], 1.0))
    safety = SafetyFilter(SingleIntegrator(2), hybrid, alpha=1.0, eps=0.1)  # before any switch
    with pytest.raises(SwitchingError, match="no mode yet"):
        safety.filter([0.0, 0.0], [1.0, 0.0])
    mode = DiskBarrier([1.0, 0.0], 0.5)
    hybrid.switch(0.0, mode, alpha=linear(3.0))
    reference = HybridBarrier(0.0)
    reference.switch(0.0, mode, alpha=linear(3.0))
    expected = SafetyFilter(SingleIntegrator(2), reference, alpha=1.0, eps=0.1).filter(
        [0.0, 0.0], [1.0, 0.0]
    )
    result = safety.filter([0.0, 0.0], [1.0, 0.0])
    np.testing.assert_array_equal(result.u, expected.u)
    # Without dim, the first mode or adopt_dim gives n; a known n is kept.
    bare = HybridBarrier(0.0)
    with pytest.raises(SwitchingError, match="dim=n"):
        _ = bare.dim
    bare.adopt_dim(3)
    bare.adopt_dim(2)
    assert bare.dim == 3
    with pytest.raises(DimensionError, match="expected 3"):
        bare.switch(0.0, mode)
    for bad in (0, 2.0, True):
        with pytest.raises(InvalidParameterError, match="dim"):
            HybridBarrier(0.0, dim=bad)  # type: ignore[arg-type]
        with pytest.raises(InvalidParameterError, match="dim"):
            bare.adopt_dim(bad)  # type: ignore[arg-type]


def test_rejected_switches_leave_the_barrier_unchanged() -> None:
    hybrid = HybridBarrier(0.0)
    hybrid.switch(0.0, DiskBarrier([0.0, 0.0], 1.0), alpha=2.0, state=[3.0, 0.0])
    before = (hybrid.switching_times, hybrid.jumps, hybrid.modes)
    with pytest.raises(DimensionError, match="share the state"):
        hybrid.switch(1.0, DiskBarrier([0.0, 0.0, 0.0], 1.0))
    with pytest.raises(InvalidParameterError, match="Barrier"):
        hybrid.switch(1.0, "disk")  # type: ignore[arg-type]
    with pytest.raises(InvalidParameterError, match="alpha"):
        hybrid.switch(1.0, DiskBarrier([0.0, 0.0], 1.0), alpha=lambda h: 1.0 + h)
    with pytest.raises(InvalidParameterError, match="alpha"):
        hybrid.switch(1.0, DiskBarrier([0.0, 0.0], 1.0), alpha=lambda h: -h)
    with pytest.raises(DimensionError, match="state"):
        hybrid.switch(1.0, DiskBarrier([0.0, 0.0], 1.0), state=[1.0, 2.0, 3.0])
    with pytest.raises(InvalidParameterError):
        hybrid.switch(1.0, hybrid)
    assert (hybrid.switching_times, hybrid.jumps, hybrid.modes) == before


def test_jumps_record_value_and_admissibility() -> None:
    hybrid = HybridBarrier(0.0)
    first = hybrid.switch(0.0, DiskBarrier([2.0, 0.0], 1.0), state=[0.0, 0.0])
    second = hybrid.switch(0.5, DiskBarrier([0.0, 3.0], 1.0))
    assert first == Jump(index=0, time=0.0, value=3.0, admissible=True)
    # Without a state the jump is recorded with unknown value and admissibility.
    assert second == Jump(index=1, time=0.5, value=None, admissible=None)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # an admissible jump, even on the boundary, is silent
        boundary = hybrid.switch(1.0, DiskBarrier([1.0, 0.0], 1.0), state=[0.0, 0.0])
    assert boundary.value == 0.0
    assert boundary.admissible is True
    assert hybrid.jumps == [first, second, boundary]
    hybrid.jumps.clear()  # a copy: the record cannot be changed from outside
    assert len(hybrid.jumps) == 3


def test_inadmissible_jump_warns_at_the_caller_and_is_recorded() -> None:
    hybrid = HybridBarrier(0.0)
    hybrid.switch(0.0, DiskBarrier([5.0, 0.0], 1.0), state=[0.0, 0.0])
    # An obstacle appears 0.5 m away with a 1 m safe distance: h = 0.25 − 1 < 0.
    with pytest.warns(JumpWarning, match="inadmissible jump at tau = 0.2") as record:
        jump = hybrid.switch(0.2, DiskBarrier([0.5, 0.0], 1.0), state=[0.0, 0.0])
    assert record[0].filename == __file__
    assert jump.admissible is False
    assert jump.value == pytest.approx(-0.75)
    assert hybrid.jumps[-1] == jump
    assert issubclass(JumpWarning, hnbf.HNBFWarning)
    # warn=False records the same jump and emits nothing (HNBFWarning is an error here).
    quiet = hybrid.switch(0.4, DiskBarrier([0.5, 0.0], 1.0), state=[0.0, 0.0], warn=False)
    assert quiet.admissible is False
    assert quiet.value == pytest.approx(-0.75)


def test_time_varying_and_composed_modes_and_alpha_fallback() -> None:
    hybrid = HybridBarrier(0.0)
    moving = SmoothBarrier(
        lambda x, t: float(x[0] - t),
        lambda x, t: np.array([1.0, 0.0]),
        dim=2,
        time_derivative=lambda x, t: -1.0,
        name="moving wall",
    )
    lane = HalfSpaceBarrier([0.0, 1.0], -1.0) & HalfSpaceBarrier([0.0, -1.0], -1.0)
    hybrid.switch(0.0, moving)
    hybrid.switch(1.0, lane & PointSetBarrier([[3.0, 0.0]], 0.5), alpha=cubic(2.0))
    assert hybrid.class_k_at(0.5) is None  # no α^k given: the filter's own α is used
    assert hybrid.class_k_at(1.0) == cubic(2.0)
    active = hybrid.almost_active([2.0, 0.0], 0.5)
    assert active.value == 1.5
    np.testing.assert_array_equal(active.time_derivatives, [-1.0])
    # Near the lower lane edge and the obstacle both are almost active in mode 1.
    rows = hybrid.almost_active([2.5, -0.6], 1.0, eps=0.5)
    assert len(rows) == 2
    assert [leaf for leaf, _ in hybrid.leaves()] == [(0,), (1,), (2,)]
    assert "2 modes" in repr(hybrid)


@pytest.fixture
def single_integrator() -> object:
    return hnbf.core.systems.SingleIntegrator(2)


@settings(max_examples=20, deadline=None)
@given(
    st.lists(point_sets, min_size=2, max_size=4),
    gaps,
    point2,
    point2,
    st.floats(0.0, 0.99),
    st.floats(0.0, 0.5),
)
def test_theorem_2_hybrid_filter_equals_the_per_interval_filter(
    sets: list[list[tuple[float, float]]],
    increments: list[float],
    x: tuple[float, float],
    u_nom: tuple[float, float],
    fraction: float,
    eps: float,
) -> None:
    """u(x, t) = u^k(x): the filter over h at t ∈ [τ_k, τ_{k+1}) is the filter of (h^k, α^k)."""
    from hnbf import SafetyFilter

    system = hnbf.core.systems.SingleIntegrator(2)
    hybrid, times, barriers = modes_at(0.0, increments, sets)
    hybrid_filter = SafetyFilter(
        system, hybrid, alpha=linear(100.0), eps=eps, on_infeasible="relax"
    )
    ends = [*times[1:], times[-1] + 1.0]
    for k, (start, end) in enumerate(zip(times, ends, strict=True)):
        t = start + fraction * (end - start)
        plain = SafetyFilter(
            system, barriers[k], alpha=linear(1.0 + k), eps=eps, on_infeasible="relax"
        )
        mine, theirs = hybrid_filter.filter(x, u_nom, t), plain.filter(x, u_nom, t)
        assert mine.status == theirs.status
        assert mine.h == theirs.h
        np.testing.assert_allclose(mine.u, theirs.u, rtol=0.0, atol=1e-9)
        # Same QP (11) row for row: the hybrid filter used α^k, not its own α.
        np.testing.assert_allclose(
            hybrid_filter.build(x, u_nom, t).h, plain.build(x, u_nom, t).h, atol=1e-12
        )


@pytest.mark.parametrize("alpha_argument", ["composite", "component"])
def test_alpha_k_survives_composition_and_mapping(alpha_argument: str) -> None:
    """``geofence & hybrid``: the hybrid rows keep α^k, the geofence rows the filter's α.

    Before the α^k travelled with the rows, only a hybrid barrier at the root of the tree
    could prescribe it; inside ``&`` every row silently got the filter's α.
    """
    from hnbf import SafetyFilter
    from hnbf.core.barriers import IdentityMap, MappedBarrier

    system = hnbf.core.systems.SingleIntegrator(2)
    hybrid = HybridBarrier(0.0)
    hybrid.switch(0.0, PointSetBarrier([[1.0, 0.0], [1.0, 0.2]], 0.5), alpha=linear(10.0))
    hybrid.switch(1.0, PointSetBarrier([[1.0, 0.0]], 0.5))  # no α^k: the filter's α
    geofence = HalfSpaceBarrier([-1.0, 0.0], -0.5)  # h = 0.5 − x_0
    x = np.array([0.2, 0.1])

    def decay(barrier: object, t: float) -> np.ndarray:
        safety = SafetyFilter(
            system, barrier, alpha=linear(1.0), eps=1.0, alpha_argument=alpha_argument
        )
        active, _, b = safety.rows(x, t)
        # b_i = −α_i(·) − ∇h_iᵀ f − ∂h_i/∂t with f = 0 and static leaves: b_i = −α_i(·).
        assert active.prescribed or t >= 1.0
        return -b

    composed = decay(geofence & MappedBarrier(hybrid, IdentityMap(2)), 0.5)
    active = (geofence & hybrid).almost_active(x, 0.5, eps=1.0)
    assert len(active) == 3  # the geofence row first, then the two points
    assert active.prescribed == ((1, 3, linear(10.0)),)
    h = [active.value] * 3 if alpha_argument == "composite" else list(active.values)
    np.testing.assert_allclose(composed, [h[0], 10.0 * h[1], 10.0 * h[2]], rtol=1e-12)
    # The hybrid alone prescribes the same α^k to its own rows.
    alone = decay(hybrid, 0.5)
    if alpha_argument == "component":
        np.testing.assert_allclose(alone, composed[1:], rtol=1e-12)
    # After the second switch no α^k is prescribed: every row uses the filter's α.
    later = (geofence & hybrid).almost_active(x, 1.5, eps=1.0)
    assert later.prescribed == ()
    assert later.class_k(linear(1.0)) == [linear(1.0)] * len(later)


# A tree spec for α^k propagation: leaves ("disk", c, r) and ("points", M, r); nodes ("min", cs),
# ("max", cs), ("not", c), ("mapped", c) (IdentityMap) and ("hybrid", γ or None, c), a hybrid
# barrier whose one mode c was switched with α^k = linear(γ) (None: no α^k given).
alpha_leaf = st.one_of(
    st.builds(lambda c, r: ("disk", np.array(c), r), point2, st.floats(0.0, 1.0)),
    st.builds(lambda m, r: ("points", np.array(m), r), point_sets, st.floats(0.0, 1.0)),
)


@st.composite
def alpha_trees(draw: st.DrawFn, depth: int = 3) -> tuple[Any, ...]:
    """A random tree of at most ``depth`` node levels, every node kind equally likely."""
    kinds = ["min", "max", "not", "mapped", "hybrid"] if depth > 0 else []
    kind = draw(st.sampled_from([*kinds, "leaf"]))
    if kind == "leaf":
        return draw(alpha_leaf)
    if kind in ("min", "max"):
        return (kind, draw(st.lists(alpha_trees(depth - 1), min_size=1, max_size=3)))
    if kind == "hybrid":
        gamma = draw(st.one_of(st.none(), st.integers(2, 9)))
        return (kind, gamma, draw(alpha_trees(depth - 1)))
    return (kind, draw(alpha_trees(depth - 1)))


def build_alpha_tree(spec: tuple[Any, ...]) -> hnbf.core.barriers.Barrier:
    from hnbf.core.barriers import IdentityMap, MappedBarrier

    kind = spec[0]
    if kind == "disk":
        return DiskBarrier(spec[1], spec[2])
    if kind == "points":
        return PointSetBarrier(spec[1], spec[2])
    if kind in ("min", "max"):
        children = [build_alpha_tree(child) for child in spec[1]]
        return hnbf.all_of(children) if kind == "min" else hnbf.any_of(children)
    if kind == "not":
        return ~build_alpha_tree(spec[1])
    if kind == "mapped":
        return MappedBarrier(build_alpha_tree(spec[1]), IdentityMap(2))
    hybrid = HybridBarrier(0.0)
    hybrid.switch(
        0.0, build_alpha_tree(spec[2]), alpha=None if spec[1] is None else linear(spec[1])
    )
    return hybrid


def reference_value(spec: tuple[Any, ...], x: np.ndarray) -> float:
    """h of an α-tree spec, evaluated by hand."""
    kind = spec[0]
    if kind == "disk":
        return float(np.sum((x - spec[1]) ** 2) - spec[2] ** 2)
    if kind == "points":
        return min(float(np.sum((x - m) ** 2) - spec[2] ** 2) for m in spec[1])
    if kind in ("not", "mapped"):
        value = reference_value(spec[1], x)
        return -value if kind == "not" else value
    if kind == "hybrid":
        return reference_value(spec[2], x)
    return (min if kind == "min" else max)(reference_value(child, x) for child in spec[1])


def reference_rows(
    spec: tuple[Any, ...], x: np.ndarray, eps: float, gamma: int | None, root: float, sign: float
) -> list[int | None]:
    """The γ of each almost-active row of a kept node: the I_ε walk written out by hand (every
    node and point on a row's path has |s·v − h_root| ≤ ε, s the parity of the negations above
    it), where a row's α^k is that of its outermost hybrid ancestor that gave one
    (HybridBarrier.class_k_at)."""
    kind = spec[0]
    if kind == "disk":
        return [gamma]
    if kind == "points":
        values = [float(np.sum((x - m) ** 2) - spec[2] ** 2) for m in spec[1]]
        return [gamma for v in values if abs(sign * v - root) <= eps]
    if kind in ("not", "mapped"):
        return reference_rows(spec[1], x, eps, gamma, root, -sign if kind == "not" else sign)
    if kind == "hybrid":
        inner_gamma = gamma if gamma is not None else spec[1]
        return reference_rows(spec[2], x, eps, inner_gamma, root, sign)
    return [
        g
        for child in spec[1]
        if abs(sign * reference_value(child, x) - root) <= eps
        for g in reference_rows(child, x, eps, gamma, root, sign)
    ]


@settings(max_examples=150, deadline=None)
@given(alpha_trees(), point2, st.floats(0.0, 2.0))
# Two shapes the random trees reach rarely: α^k through a map, and an outer α^k over an inner.
@example(
    (
        "min",
        [
            ("disk", np.array([2.0, 0.0]), 1.0),
            ("mapped", ("hybrid", 3, ("points", np.array([[0.0, 1.5], [0.5, 1.5]]), 0.5))),
        ],
    ),
    (0.0, 0.0),
    1.0,
)
@example(
    (
        "hybrid",
        5,
        (
            "max",
            [
                ("hybrid", 7, ("disk", np.array([1.0, 0.0]), 0.5)),
                ("hybrid", None, ("not", ("hybrid", 2, ("disk", np.array([0.0, 1.0]), 0.5)))),
            ],
        ),
    ),
    (0.0, 0.0),
    2.0,
)
def test_each_row_gets_the_alpha_k_of_its_outermost_hybrid_ancestor(
    spec: tuple[Any, ...], x: tuple[float, float], eps: float
) -> None:
    barrier = build_alpha_tree(spec)
    state = np.array(x)
    value = reference_value(spec, state)
    gammas = reference_rows(spec, state, eps, None, value, 1.0)
    active = barrier.almost_active(state, 0.0, eps)
    assert active.value == pytest.approx(value, abs=1e-12)
    default = linear(1.0)
    expected = [default if g is None else linear(g) for g in gammas]
    assert active.class_k(default) == expected


def test_composed_modes_inside_safety_filter_closed_loop() -> None:
    """Obstacles AND a lane (∧ of a point set and two half-spaces) per mode, in closed loop.

    Single integrator ẋ = u, zero-order hold with period T = 1 ms, |u_nom| ≤ 1 m/s. Every
    component is convex (quadratic or linear) along the held motion x + s u, so
    h_i(x + s u) ≥ h_i(x) + s ∇h_iᵀu: the hold cannot take an almost-active component below
    its linear prediction. With γT = 0.02 < 1 the recursion h⁺ ≥ (1 − γT)h − δT keeps
    h ≥ −δ/γ, where δ ≈ 1e-12 is the exact active-set backend's row tolerance. A component
    left out of I_ε (h_i > h + ε) loses at most |∇h_i| v T + v²T² ≤ 2 · 3 · 1e-3 + 1e-6 < ε =
    0.05 in one step (|x − m_i| ≤ 3 m), so it cannot become the minimum unseen. tol = 1e-9
    leaves room for rounding in h itself.
    """
    from hnbf import SafetyFilter

    system = hnbf.core.systems.SingleIntegrator(2)
    lane = HalfSpaceBarrier([0.0, 1.0], -0.5) & HalfSpaceBarrier([0.0, -1.0], -0.5)
    hybrid = HybridBarrier(0.0)
    x = np.array([0.0, 0.0])
    obstacles = [np.array([[0.8, -0.15], [1.0, -0.5]]), np.array([[1.4, 0.45], [1.6, 0.1]])]
    period, tol, gamma = 1e-3, 1e-9, 20.0
    # A filter needs the state dimension, which the first mode fixes: switch at t_0 first.
    hybrid.switch(0.0, lane & PointSetBarrier(obstacles[0], 0.3), linear(gamma), state=x)
    safety = SafetyFilter(system, hybrid, alpha=linear(1.0), eps=0.05)
    goal = np.array([2.5, 0.0])
    minimum = math.inf
    both_active = False
    for step in range(1200):
        t = step * period
        if step == 700:
            jump = hybrid.switch(
                t, lane & PointSetBarrier(obstacles[1], 0.3), linear(gamma), state=x
            )
            assert jump.admissible is True
        u_nom = goal - x
        u_nom *= min(1.0, 1.0 / max(float(np.linalg.norm(u_nom)), 1e-12))
        result = safety.filter(x, u_nom, t)
        leaves = {leaf[0] for leaf in result.active.leaves}
        both_active = both_active or (2 in leaves and bool(leaves & {0, 1}))
        minimum = min(minimum, result.h)
        x = x + period * result.u
    assert minimum >= -tol
    assert both_active  # the lane and an obstacle constrained the same QP at some step
    assert hybrid.value(x, 1.2) >= -tol


def test_t0_can_be_set_by_the_first_switch() -> None:
    hybrid = HybridBarrier(dim=2)
    assert "t0=unset" in repr(hybrid)
    with pytest.raises(SwitchingError, match="first switch sets it"):
        _ = hybrid.t0
    hybrid.switch(3.0, DiskBarrier([0.0, 0.0], 1.0))
    hybrid.switch(4.0, DiskBarrier([1.0, 0.0], 1.0))
    assert hybrid.t0 == 3.0
    assert hybrid.switching_times == (3.0, 4.0)
    with pytest.raises(SwitchingError):
        hybrid.switch(3.5, DiskBarrier([0.0, 0.0], 1.0))


def _state(hybrid: HybridBarrier, probes: list[float]) -> tuple[Any, ...]:
    """What a reader sees of a hybrid barrier: jumps, times, modes' values, α at times."""
    x = np.array([0.3, -0.2])
    seen: list[Any] = [
        [(j.index, j.time, j.value, j.admissible) for j in hybrid.jumps],
        hybrid.switching_times,
        len(hybrid),
        hybrid.t0,
        repr(hybrid),
    ]
    for t in probes:
        try:
            mode = hybrid.mode(t)
            seen.append((mode.k, mode.alpha, hybrid._value(x, t), hybrid.class_k_at(t)))
        except SwitchingError as error:
            seen.append(str(error))
    return tuple(seen)


_READERS: dict[str, Any] = {
    "jumps": lambda h, probes: [(j.index, j.time, j.value, j.admissible) for j in h.jumps],
    "switching_times": lambda h, probes: h.switching_times,
    "len": lambda h, probes: len(h),
    "t0": lambda h, probes: h.t0,
    "sequence": lambda h, probes: h.sequence.times,
    "modes": lambda h, probes: len(h.modes),
    "repr": lambda h, probes: repr(h),
    "mode": lambda h, probes: [h.mode(t).k for t in probes if t >= h.t0],
    "value": lambda h, probes: [h._value(np.array([0.3, -0.2]), t) for t in probes if t >= h.t0],
    "class_k_at": lambda h, probes: [h.class_k_at(t) for t in probes if t >= h.t0],
    "leaves": lambda h, probes: [(path, repr(leaf)) for path, leaf in h.leaves()],
    "everything": _state,
}


def _replayed(
    history: int | None, steps: list[tuple[float, float, str]], check: bool
) -> tuple[HybridBarrier, HybridBarrier, list[float], list[Any]]:
    """The lazy barrier (switches left pending) and the eager one of ``steps``, the times to
    probe, and the two barriers' sequences as held since their first switch; with ``check``,
    both read alike at every "read" step."""
    lazy = HybridBarrier(0.0, history=history)
    eager = HybridBarrier(0.0, history=history)
    held: list[Any] = []
    alpha = linear(2.0)
    tau = 0.0
    probes = [-1.0, 0.0]
    for k, (gap, value, how) in enumerate(steps):
        barrier = DiskBarrier([0.1 * k, 0.0], 0.1)
        jump_value = None if how == "pending-None" else value
        if k == 0 or how == "deferred":
            for hybrid in (lazy, eager):
                hybrid._switch_deferred(tau, lambda b=barrier: b, 2, alpha, jump_value, warn=False)
            if k == 0:
                held = [lazy.sequence, eager.sequence]
        else:
            eager._switch_deferred(tau, lambda b=barrier: b, 2, alpha, jump_value, warn=False)
            waits = lazy._switch_deferred(
                tau, lambda b=barrier: b, 2, alpha, jump_value, warn=False, wait=True
            )
            assert waits is None
            waiting = lazy._pending
            assert waiting is not None
            assert history is None or len(waiting) <= history
        probes.append(tau + 0.5 * gap)
        if check and how == "read":
            assert _state(lazy, probes) == _state(eager, probes)
        tau += gap
    return lazy, eager, probes, held


@settings(max_examples=60, deadline=None)
@given(
    history=st.one_of(st.none(), st.integers(1, 5)),
    steps=st.lists(
        st.tuples(
            st.floats(0.01, 1.0),  # time to the next switch [s]
            st.floats(-1.0, 1.0),  # the jump's value [m²]
            st.sampled_from(["pending", "deferred", "read", "pending-None"]),
        ),
        min_size=1,
        max_size=30,
    ),
)
def test_a_pending_switch_reads_as_if_recorded_at_once(
    history: int | None, steps: list[tuple[float, float, str]]
) -> None:
    """``_switch_deferred(..., wait=True)`` (the LIDAR node's record, made when the barrier is
    read) against
    ``_switch_deferred`` at every switch: the same jumps (indices counting the forgotten and
    the never-recorded ones), times, t0, modes and α wherever a reader looks (each reader
    the first to look), with a history of 1–5 modes or none, reads at any point, and
    switches made the eager way in between. At most ``history`` switches wait."""
    lazy, eager, probes, _ = _replayed(history, steps, True)
    assert _state(lazy, probes) == _state(eager, probes)
    for name, look in _READERS.items():
        lazy, eager, probes, _ = _replayed(history, steps, False)
        assert look(lazy, probes) == look(eager, probes), name
    # A sequence held since the first switch, read before anything else; a shallow copy.
    lazy, eager, probes, (lazy_held, eager_held) = _replayed(history, steps, False)
    assert lazy_held.times == eager_held.times
    start = eager_held.t0
    assert [lazy_held.interval(t) for t in probes if t >= start] == [
        eager_held.interval(t) for t in probes if t >= start
    ]
    twin = copy.copy(lazy)
    assert twin.switching_times == eager.switching_times
    assert lazy.switching_times == eager.switching_times


def test_a_pending_switch_is_refused_where_it_cannot_be_checked_at_once() -> None:
    """No mode yet, a time that does not follow the last (waiting or recorded), +inf, NaN,
    an int or another dimension: False and nothing waits; the eager call then raises."""
    hybrid = HybridBarrier(0.0, history=3)
    disk = DiskBarrier([1.0, 0.0], 0.2)
    assert not hybrid._wait(2, (0.0, lambda: disk, None, 1.0))  # no mode yet
    hybrid.switch(0.0, disk)
    assert hybrid._wait(2, (1.0, lambda: disk, None, 1.0))
    for tau in (1.0, 0.5, math.inf, math.nan):
        assert not hybrid._wait(2, (tau, lambda: disk, None, 1.0))
        for wait in (False, True):  # refused to wait: the eager call, which raises
            with pytest.raises(SwitchingError):
                hybrid._switch_deferred(tau, lambda: disk, 2, None, 1.0, warn=False, wait=wait)
    assert not hybrid._wait(2, (2, lambda: disk, None, 1.0))  # type: ignore[arg-type]
    assert not hybrid._wait(3, (2.0, lambda: disk, None, 1.0))
    assert hybrid._pending is None  # the eager calls recorded the one that waited
    assert hybrid.switching_times == (0.0, 1.0)
    assert [jump.index for jump in hybrid.jumps] == [0, 1]
    # With warn the switch never waits: the jump is recorded and returned.
    jump = hybrid._switch_deferred(2.0, lambda: disk, 2, None, 1.0, warn=True, wait=True)
    assert jump is not None
    assert jump.index == 2
    assert hybrid._pending is None
