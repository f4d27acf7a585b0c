"""Collision avoidance (paper Sec. III-B, eq. (9)–(11), Alg. 1) and barriers on a mapped point.

Closed-loop tolerance used below (single integrator ẋ = u, zero-order hold of period T):

* A component h_i(x) = ‖x − m_i‖² − d² is convex and quadratic, so along the held motion
  h_i(x + s u) = h_i(x) + s ∇h_iᵀu + s²‖u‖² ≥ h_i(x) + s ∇h_iᵀu. The hold can only help an
  almost-active row: the generic per-step loss |∇h|·v_max·T of a Lipschitz barrier
  (here ≈ 2 · 3 m · 1 m/s · 1 ms = 6e-3) does not occur.
* With α(h) = γh and the row ∇h_iᵀu ≥ −γh met up to the QP tolerance δ, every almost-active
  component obeys h_i⁺ ≥ h − γT h − δT, so h⁺ ≥ (1 − γT)h − δT, whose fixed point is −δ/γ.
  γT = 0.02 < 1 and the exact active-set backend ("auto" = dense) has δ ≈ 1e-12.
* A component outside I_ε (h_i > h + ε) can lose at most |∇h_i|v_max T + v_max²T² in one
  step, 2 · 3 · 1e-3 + 1e-6 ≈ 6e-3 < ε = 0.05, so it cannot become the minimum unseen.

Hence h ≥ −δ/γ ≈ −1e-13 in exact arithmetic; TOL = 1e-9 leaves room for rounding in h itself
(|h| ≤ 10, so a few ulps of 1e-15 relative each step).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

import hnbf
from hnbf import (
    CollisionAvoidance,
    DimensionError,
    DiskBarrier,
    HalfSpaceBarrier,
    InvalidParameterError,
    JumpWarning,
    PointSetBarrier,
    SmoothBarrier,
    SwitchingError,
    all_of,
    any_of,
)
from hnbf.core import verify
from hnbf.core.barriers import IdentityMap, MappedBarrier, OffsetPointMap, PositionMap
from hnbf.core.class_k import cubic, linear
from hnbf.core.systems import SingleIntegrator, Unicycle

PERIOD = 1e-3  # control period T [s]
GAMMA = 20.0  # α(h) = γh [1/s]
VMAX = 1.0  # nominal speed bound [m/s]
EPS = 0.05  # almost-active margin ε [m²]
SAFE = 0.3  # safe distance d [m]
TOL = 1e-9  # see the module docstring

coordinate = st.floats(-3.0, 3.0, allow_nan=False, allow_infinity=False)
point2 = st.tuples(coordinate, coordinate)


# -- MappedBarrier and position maps ----------------------------------------------------------

leaf2 = st.one_of(
    st.builds(lambda c, r: DiskBarrier(c, r), point2, st.floats(0.0, 1.0)),
    st.builds(
        lambda n, b: HalfSpaceBarrier(n, b),
        point2.filter(lambda n: abs(n[0]) + abs(n[1]) > 1e-2),
        coordinate,
    ),
    st.builds(
        lambda m, r: PointSetBarrier(m, r),
        st.lists(point2, min_size=1, max_size=4),
        st.floats(0, 1),
    ),
)
tree2 = st.recursive(
    leaf2,
    lambda children: st.one_of(
        st.builds(all_of, st.lists(children, min_size=1, max_size=3)),
        st.builds(any_of, st.lists(children, min_size=1, max_size=3)),
        st.builds(lambda c: ~c, children),
    ),
    max_leaves=6,
)
pose = st.tuples(coordinate, coordinate, st.floats(-math.pi, math.pi))


def central_difference(function: object, x: np.ndarray, step: float = 1e-6) -> np.ndarray:
    gradient = np.zeros_like(x)
    for i in range(x.shape[0]):
        e = np.zeros_like(x)
        e[i] = step
        gradient[i] = (function(x + e) - function(x - e)) / (2.0 * step)  # type: ignore[operator]
    return gradient


@given(pose, st.floats(-0.5, 0.5))
def test_offset_point_map_position_and_jacobian(x: tuple[float, float, float], l: float) -> None:
    mapping = OffsetPointMap(l)
    state = np.array(x)
    s, theta = state[:2], state[2]
    rotation = np.array([[math.cos(theta), -math.sin(theta)], [math.sin(theta), math.cos(theta)]])
    np.testing.assert_allclose(mapping.position(state), s + l * rotation @ [1.0, 0.0], atol=1e-12)
    numeric = np.column_stack(
        [central_difference(lambda z, i=i: mapping.position(z)[i], state) for i in range(2)]
    ).T
    np.testing.assert_allclose(mapping.jacobian(state), numeric, atol=1e-7)
    assert isinstance(mapping, PositionMap)
    assert (mapping.state_dim, mapping.output_dim) == (3, 2)


@given(tree2, pose, st.floats(0.05, 0.5))
def test_mapped_gradients_follow_the_chain_rule(
    inner: hnbf.Barrier, x: tuple[float, float, float], l: float
) -> None:
    """At a point with a single almost-active row (ε = 1e-3 gap), that row is ∇_x h."""
    mapped = MappedBarrier(inner, OffsetPointMap(l))
    state = np.array(x)
    wide = mapped.almost_active(state, eps=1e-3)
    if len(wide) != 1:  # near a kink: finite differences would straddle it
        return
    numeric = central_difference(lambda z: mapped.value(z), state)
    np.testing.assert_allclose(wide.gradients[0], numeric, rtol=1e-5, atol=1e-5)
    position = OffsetPointMap(l).position(state)
    on_output = inner.almost_active(position, eps=1e-3)
    assert wide.leaves == on_output.leaves  # leaf paths unchanged
    np.testing.assert_array_equal(wide.values, on_output.values)
    np.testing.assert_allclose(
        wide.gradients, on_output.gradients @ OffsetPointMap(l).jacobian(state), atol=1e-12
    )
    assert mapped.value(state) == inner.value(position)


@given(tree2, point2, st.floats(0.0, 1.0))
def test_identity_map_changes_nothing(
    inner: hnbf.Barrier, x: tuple[float, float], eps: float
) -> None:
    mapped = MappedBarrier(inner, IdentityMap(2))
    mine, theirs = mapped.almost_active(x, 0.0, eps), inner.almost_active(x, 0.0, eps)
    assert mine.leaves == theirs.leaves
    np.testing.assert_array_equal(mine.gradients, theirs.gradients)
    assert mapped.value(x) == inner.value(x)
    assert [path for path, _ in mapped.leaves()] == [path for path, _ in inner.leaves()]


def test_time_derivative_is_unchanged_and_alpha_passes_through() -> None:
    moving = SmoothBarrier(
        lambda p, t: float(p[0] - 0.5 * t),
        lambda p, t: np.array([1.0, 0.0]),
        dim=2,
        time_derivative=lambda p, t: -0.5,
    )
    mapped = MappedBarrier(moving, OffsetPointMap(0.1))
    active = mapped.almost_active([1.0, 0.0, math.pi / 2], 2.0)
    np.testing.assert_allclose(active.values, [0.0], atol=1e-15)
    np.testing.assert_allclose(active.gradients, [[1.0, 0.0, -0.1]], atol=1e-15)
    np.testing.assert_array_equal(active.time_derivatives, [-0.5])
    hybrid = hnbf.HybridBarrier(0.0)
    hybrid.switch(0.0, DiskBarrier([0.0, 0.0], 1.0), alpha=cubic(3.0))
    assert MappedBarrier(hybrid, IdentityMap(2)).class_k_at(0.5) == cubic(3.0)
    assert mapped.class_k_at(0.0) is None


def test_mapped_barrier_validation() -> None:
    disk = DiskBarrier([0.0, 0.0], 1.0)
    with pytest.raises(DimensionError, match="output dimension"):
        MappedBarrier(DiskBarrier([0.0, 0.0, 0.0], 1.0), OffsetPointMap(0.1))
    with pytest.raises(InvalidParameterError, match="position_map"):
        MappedBarrier(disk, "identity")  # type: ignore[arg-type]
    with pytest.raises(InvalidParameterError, match="Barrier"):
        MappedBarrier("disk", IdentityMap(2))  # type: ignore[arg-type]
    with pytest.raises(InvalidParameterError):
        IdentityMap(0)
    with pytest.raises(InvalidParameterError):
        OffsetPointMap(math.nan)

    @dataclass(frozen=True)
    class Broken:
        state_dim: int = 2

        def position(self, x: np.ndarray) -> np.ndarray:
            return np.array([x[0], x[1], 0.0])

        def jacobian(self, x: np.ndarray) -> np.ndarray:
            return np.eye(2)

    broken = MappedBarrier(disk, Broken())  # no output_dim: checked at every call
    with pytest.raises(DimensionError, match="position"):
        broken.value([0.0, 0.0])
    assert MappedBarrier(disk, OffsetPointMap(0.1)) == MappedBarrier(disk, OffsetPointMap(0.1))
    assert hash(MappedBarrier(disk, IdentityMap(2))) == hash(MappedBarrier(disk, IdentityMap(2)))
    assert "OffsetPointMap(offset=0.1)" in repr(MappedBarrier(disk, OffsetPointMap(0.1)))


# -- CollisionAvoidance -----------------------------------------------------------------------


def avoider(**overrides: object) -> CollisionAvoidance:
    options: dict[str, object] = {"alpha": linear(GAMMA), "eps": EPS}
    options.update(overrides)
    return CollisionAvoidance(SingleIntegrator(2), None, SAFE, **options)  # type: ignore[arg-type]


def test_parameters_are_checked_before_the_first_measurement() -> None:
    with pytest.raises(InvalidParameterError, match="alpha"):
        avoider(alpha=lambda h: h * h)
    with pytest.raises(InvalidParameterError, match="eps"):
        avoider(eps=-1.0)
    with pytest.raises(InvalidParameterError, match="on_infeasible"):
        avoider(on_infeasible="ignore")
    with pytest.raises(InvalidParameterError, match="safe_distance"):
        CollisionAvoidance(SingleIntegrator(2), None, -0.1, alpha=1.0, eps=0.0)
    with pytest.raises(DimensionError, match="state dimension"):
        CollisionAvoidance(SingleIntegrator(2), OffsetPointMap(0.1), alpha=1.0, eps=0.0)
    with pytest.raises(TypeError):
        CollisionAvoidance(SingleIntegrator(2), None, 0.2, 1.0, 0.0)  # type: ignore[misc]
    avoidance = avoider()
    assert avoidance.jumps == []
    assert avoidance.switching_times == ()
    assert avoidance.safe_distance == SAFE
    assert avoidance.eps == EPS
    with pytest.raises(SwitchingError, match="update"):
        avoidance.filter([0.0, 0.0], [1.0, 0.0], 0.0)
    with pytest.raises(SwitchingError, match="update"):
        _ = avoidance.barrier


def test_update_switches_to_the_point_set_of_eq_9() -> None:
    avoidance = avoider()
    avoidance.update(0.0, [[1.0, 0.0], [0.0, 2.0]], state=[0.0, 0.0])
    avoidance.update(0.5, [], state=[0.0, 0.0], alpha=cubic(5.0))
    with pytest.raises(SwitchingError):
        avoidance.update(0.5, [[1.0, 0.0]])
    with pytest.raises(DimensionError):
        avoidance.update(1.0, [[1.0, 0.0, 0.0]])
    assert avoidance.switching_times == (0.0, 0.5)
    first = avoidance.barrier.mode(0.1).barrier
    assert isinstance(first, PointSetBarrier)
    assert first.radius == SAFE
    assert avoidance.barrier.value([0.0, 0.0], 0.1) == pytest.approx(1.0 - SAFE**2)
    assert avoidance.barrier.value([0.0, 0.0], 0.7) == math.inf  # no points: no constraint
    assert avoidance.barrier.class_k_at(0.7) == cubic(5.0)
    assert [jump.admissible for jump in avoidance.jumps] == [True, True]
    result = avoidance.filter([0.0, 0.0], [1.0, 0.0], 0.7)
    assert result.status == "unconstrained"
    np.testing.assert_array_equal(result.u, [1.0, 0.0])
    assert "2 measurements" in repr(avoidance)


def test_alg_1_rows_are_those_of_qp_11() -> None:
    """Row i of QP (11): 2(x − m_i)ᵀ(f + g u) ≥ −α^k(h^k(x)), for i ∈ I_ε^k(x) only."""
    avoidance = avoider(eps=0.5)
    points = np.array([[1.0, 0.0], [0.0, 1.2], [-3.0, 0.0]])
    avoidance.update(0.0, points)
    x = np.array([0.1, 0.1])
    problem = avoidance.build(x, [1.0, 1.0], 0.0)
    h = np.sum((x - points) ** 2, axis=1) - SAFE**2
    near = np.flatnonzero(h - h.min() <= 0.5)
    assert near.tolist() == [0, 1]  # the far point is pruned
    # qpsolvers form G u ≤ h: G = −2(x − m_i)ᵀ, h = α(h^k).
    np.testing.assert_allclose(problem.G, -2.0 * (x - points[near]), atol=1e-14)
    np.testing.assert_allclose(problem.h, np.full(2, GAMMA * h.min()), atol=1e-12)


def _local_rows(
    x: tuple[float, float, float], points: list[tuple[float, float]], l: float, eps: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """QP (14) by hand: q_i = R(−θ)(s − m_i) + l e_1, h_i = ‖q_i‖² − d² (d = 0.2 m), the
    rows 2 q_iᵀ L⁻¹ (L⁻¹ = diag(1, l)) as G = −2 q_iᵀ L⁻¹, and the kept h_i (|h_i − h| ≤ ε)."""
    s, theta = np.array(x[:2]), x[2]
    rotate_back = np.array(
        [[math.cos(theta), math.sin(theta)], [-math.sin(theta), math.cos(theta)]]
    )
    local = (rotate_back @ (s - np.array(points)).T).T + np.array([l, 0.0])
    h = np.sum(local**2, axis=1) - 0.2**2
    near = np.flatnonzero(h - h.min() <= eps)
    return -2.0 * local[near] @ np.diag([1.0, l]), h[near], h


TWO_ROWS = ((0.0, 0.0, 0.0), [(1.0, 0.0), (0.0, 0.95)], 0.1)
"""h_1 = 0.77 and h_2 = 0.8725 m², both kept with ε = 0.2: γh_i³ and γh³ differ in row 2."""


@example(*TWO_ROWS)
@given(pose, st.lists(point2, min_size=1, max_size=5), st.floats(0.05, 0.3))
def test_unicycle_rows_are_eq_14_in_local_coordinates(
    x: tuple[float, float, float], points: list[tuple[float, float]], l: float
) -> None:
    """QP (14): J_φ g = R(θ)L⁻¹, so the mapped row of point i is 2(R(−θ)(s − m_i) + l e_1)ᵀ
    L⁻¹ u ≥ −γ h_i³, with each row's own h_i: the generic filter with
    ``alpha_argument="component"`` on the mapped point set."""
    barrier = MappedBarrier(PointSetBarrier(points, 0.2), OffsetPointMap(l))
    safety = hnbf.SafetyFilter(
        Unicycle(), barrier, alpha=cubic(100.0), eps=0.2, alpha_argument="component"
    )
    problem = safety.build(np.array(x), [0.1, 0.0], 0.0)
    rows, h_near, _ = _local_rows(x, points, l, 0.2)
    np.testing.assert_allclose(problem.G, rows, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(problem.h, 100.0 * h_near**3, rtol=1e-9, atol=1e-9)


@example(*TWO_ROWS)
@given(pose, st.lists(point2, min_size=1, max_size=5), st.floats(0.05, 0.3))
def test_unicycle_rows_of_alg_1_are_eq_14s_with_the_composite_alpha(
    x: tuple[float, float, float], points: list[tuple[float, float]], l: float
) -> None:
    """Alg. 1 (:class:`CollisionAvoidance`) keeps QP (14)'s left-hand sides but bounds every
    row by α^k(h^k) = γ (min_i h_i)³, the composite h, not each row's h_i."""
    avoidance = CollisionAvoidance(
        Unicycle(), OffsetPointMap(l), 0.2, alpha=cubic(100.0), eps=0.2, on_infeasible="relax"
    )
    avoidance.update(0.0, points)
    problem = avoidance.build(np.array(x), [0.1, 0.0], 0.0)
    rows, h_near, h = _local_rows(x, points, l, 0.2)
    np.testing.assert_allclose(problem.G, rows, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(problem.h, np.full(h_near.shape[0], 100.0 * h.min() ** 3), atol=1e-9)


@dataclass
class Log:
    times: np.ndarray
    states: np.ndarray
    values: np.ndarray
    statuses: list[str]


def simulate(
    avoidance: CollisionAvoidance,
    x0: np.ndarray,
    goal: np.ndarray,
    measurements: dict[int, np.ndarray],
    steps: int,
    *,
    admissible_margin: float | None = None,
) -> Log:
    """Zero-order hold at PERIOD: the filter runs at every step and at every switch.

    ``measurements`` maps a step index to the point set M(τ_k) that arrives at that step.
    With ``admissible_margin``, points closer than d + margin to x(τ_k) are dropped, which
    makes every jump admissible by construction.
    """
    x = np.array(x0, dtype=float)
    times, states, values, statuses = [], [], [], []
    for step in range(steps):
        t = step * PERIOD
        if step in measurements:
            points = measurements[step]
            if admissible_margin is not None and points.shape[0]:
                keep = np.linalg.norm(points - x, axis=1) >= SAFE + admissible_margin
                points = points[keep]
            avoidance.update(t, points, state=x)
        u_nom = goal - x
        u_nom *= min(1.0, VMAX / max(float(np.linalg.norm(u_nom)), 1e-12))
        result = avoidance.filter(x, u_nom, t)
        times.append(t)
        states.append(x.copy())
        values.append(result.h)
        statuses.append(result.status)
        x = x + PERIOD * result.u  # exact ZOH step of ẋ = u
    return Log(np.array(times), np.array(states), np.array(values), statuses)


obstacle = st.tuples(st.floats(-0.5, 2.5), st.floats(-1.0, 1.0))


@settings(max_examples=12, deadline=None)
@given(
    st.lists(st.lists(obstacle, min_size=1, max_size=8), min_size=1, max_size=4),
    st.lists(st.integers(1, 499), min_size=3, max_size=3, unique=True),
    st.tuples(st.floats(1.5, 2.5), st.floats(-0.5, 0.5)),
)
def test_closed_loop_with_admissible_jumps_stays_safe_on_every_interval(
    sets: list[list[tuple[float, float]]],
    switch_steps: list[int],
    goal: tuple[float, float],
) -> None:
    steps = [0, *sorted(switch_steps)[: len(sets) - 1]]
    measurements = {step: np.array(points) for step, points in zip(steps, sets, strict=False)}
    avoidance = avoider()
    log = simulate(
        avoidance, np.zeros(2), np.array(goal), measurements, 500, admissible_margin=0.02
    )
    assert all(jump.admissible for jump in avoidance.jumps)
    assert avoidance.switching_times == tuple(step * PERIOD for step in steps)
    report = verify.hybrid_forward_invariance(log.times, log.states, avoidance.barrier, TOL)
    assert report.all_jumps_admissible
    assert report.implication_held, report
    assert len(report.interval_min) == len(steps)
    assert all(value >= -TOL for value in report.interval_min.values())
    assert report.min_h == pytest.approx(float(log.values.min()))


def test_closed_loop_is_actually_constrained() -> None:
    """A head-on obstacle: the filter must bend the path, and h comes close to 0 yet stays ≥ 0."""
    avoidance = avoider()
    measurements = {0: np.array([[0.6, 0.02]]), 300: np.array([[1.2, -0.05], [1.0, 0.6]])}
    log = simulate(avoidance, np.zeros(2), np.array([2.0, 0.0]), measurements, 900)
    assert "optimal" in log.statuses
    assert log.values.min() >= -TOL
    assert log.values.min() < 0.05  # from 0.27: the constraint was active, not vacuous


def test_inadmissible_jump_warns_and_h_recovers_towards_zero() -> None:
    """An obstacle appears closer than d: JumpWarning, the jump is recorded, then h → 0.

    On the interval after the jump h < 0 and the active row reads ḣ ≥ −γh = γ|h| (the
    attractivity remark after Def. 4). With the hold and the convexity argument of the
    module docstring, h_{j+1} ≥ (1 − γT) h_j − δT, so h_j ≥ h(τ)(1 − γT)^j − TOL.
    """
    avoidance = avoider(on_infeasible="relax")
    x = np.zeros(2)
    avoidance.update(0.0, [[3.0, 0.0]], state=x)
    with pytest.warns(JumpWarning, match="inadmissible") as record:
        jump = avoidance.update(0.1, [[0.15, 0.0]], state=x)
    assert record[0].filename == __file__  # the warning points at the caller
    assert jump.admissible is False
    assert jump.value == pytest.approx(0.15**2 - SAFE**2)
    assert avoidance.jumps[-1] == jump
    # The nominal input pushes straight into the obstacle the whole time.
    values = []
    for step in range(200):
        t = 0.1 + step * PERIOD
        result = avoidance.filter(x, [1.0, 0.0], t)
        values.append(result.h)
        x = x + PERIOD * result.u
    values_array = np.array(values)
    bound = jump.value * (1.0 - GAMMA * PERIOD) ** np.arange(200)
    assert np.all(values_array >= bound - TOL)
    assert np.all(np.diff(values_array) >= -TOL)  # never worse
    assert values_array[-1] > 0.05 * jump.value  # 200 steps: (1 − 0.02)^200 ≈ 0.018
    report = verify.hybrid_forward_invariance(
        0.1 + PERIOD * np.arange(200), np.array([x] * 200), avoidance.barrier
    )
    assert report.premise_until == 0.1
    assert report.implication_held  # vacuous after an inadmissible jump


def test_infeasible_surrounded_jump_is_relaxed_not_raised() -> None:
    """Two points closer than d on both sides: QP (11) is infeasible after the jump."""
    avoidance = avoider(on_infeasible="relax")
    x = np.zeros(2)
    avoidance.update(0.0, [[3.0, 0.0]], state=x)
    with pytest.warns(JumpWarning):
        avoidance.update(0.1, [[-0.2, 0.0], [0.25, 0.0]], state=x)
    result = avoidance.filter(x, [0.0, 1.0], 0.1)
    assert result.h < 0.0  # the jump put both points inside d
    assert result.status == "recovering"
    assert result.relaxed
    assert np.all(np.isfinite(result.u))
    strict = avoider()
    strict.update(0.0, [[3.0, 0.0]], state=x)
    quiet = strict.update(0.1, [[-0.2, 0.0], [0.25, 0.0]], state=x, warn=False)
    assert quiet.admissible is False  # recorded; no JumpWarning (an error under pytest here)
    with pytest.raises(hnbf.InfeasibleError):
        strict.filter(x, [0.0, 1.0], 0.1)


def test_unicycle_point_keeps_its_distance() -> None:
    """Alg. 1 on the unicycle (12) through the offset point p, with G = L⁻¹ as in Sec. V.

    Euler steps x⁺ = x + T g(x)u of T = 1 ms. Along a step, h∘φ is exact to first order and
    the second-order term is at most ½‖∇²(h∘φ)‖ ‖ẋ‖² T², with
    ‖∇²(h∘φ)‖ ≤ 2 + 2l + 2l‖s − m‖ ≈ 2.6 (∂²/∂s² = 2I, ∂²/∂s∂θ = 2l e′(θ),
    ∂²/∂θ² = −2l (s − m)ᵀe(θ)) and ‖ẋ‖² = v² + ω² ≤ 2.7 measured here. So
    h⁺ ≥ (1 − γT)h − cT² with c ≈ 3.5, whose fixed point is −cT/γ ≈ −3.5e-4; tol = 1e-3.
    """
    l = 0.1
    point = OffsetPointMap(l)
    avoidance = CollisionAvoidance(
        Unicycle(), point, 0.25, alpha=linear(10.0), eps=0.05, weight=np.diag([1.0, l])
    )
    x = np.array([0.0, 0.0, 0.0])
    avoidance.update(0.0, [[0.8, -0.12], [1.5, 0.3]], state=x)
    goal = np.array([2.0, 0.0])
    minimum = math.inf
    for step in range(2000):
        t = step * PERIOD
        theta = x[2]
        rotate_back = np.array(
            [[math.cos(theta), math.sin(theta)], [-math.sin(theta), math.cos(theta)]]
        )
        p_dot = goal - point.position(x)
        p_dot *= min(1.0, 0.5 / max(float(np.linalg.norm(p_dot)), 1e-12))
        u_nom = np.diag([1.0, 1.0 / l]) @ rotate_back @ p_dot  # NID: u = L R(−θ) ṗ
        result = avoidance.filter(x, u_nom, t)
        minimum = min(minimum, result.h)
        v, omega = result.u
        x = x + PERIOD * np.array([v * math.cos(theta), v * math.sin(theta), omega])
    assert minimum >= -1e-3
    assert minimum < 0.01  # it came close to the obstacle
    assert point.position(x)[0] > 0.9  # and went around it (the obstacle is at x = 0.8)


def test_collision_avoidance_builds_one_filter() -> None:
    avoid = CollisionAvoidance(SingleIntegrator(2), alpha=1.0, eps=0.1)
    first = avoid._filter
    avoid.update(0.0, [[2.0, 0.0]], state=[0.0, 0.0])
    avoid.update(0.5, [[2.0, 0.5]], state=[0.0, 0.0])
    assert avoid.safety_filter is first
    assert avoid.safety_filter.barrier is avoid.barrier
