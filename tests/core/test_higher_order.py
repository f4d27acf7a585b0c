"""Higher-order barriers (issue 14): ψ = ḣ + α₁(h), its rows, and closed-loop safety.

The closed-loop tolerance. With α₁(h) = γ₁h, α₂(ψ) = γ₂ψ, γΔt ≤ 1 and every component a row,
write, for each component i and Euler step k (x_{k+1} = x_k + Δt (f + g u_k)):

    ψ_i(k+1) = ψ_i(k) + Δt ψ̇_i(k) + R_i(k),     h_i(k+1) = h_i(k) + Δt ḣ_i(k) + S_i(k),

with ψ̇_i, ḣ_i the exact derivatives along the step's input, and R_i, S_i the one-step
remainders, all computed here in closed form, independently of the library. The QP gives
ψ̇_i(k) ≥ −γ₂ Ψ(k) − r_k (Ψ = min_i ψ_i, r_k the reported residual), and ḣ_i = ψ_i − γ₁ h_i.
So Ψ(k) ≥ −T_k and h(k) ≥ −U_k with T_0 = U_0 = 0 (the initial state has h ≥ 0, every ψ_i ≥ 0),

    T_{k+1} = T_k + Δt r_k + max(0, −min_i R_i(k)),  U_{k+1} = U_k + Δt T_k + max(0, −min_i S_i(k)),

plus 1e-12 for the rounding of the evaluated h. R and S are O(Δt²) (S ≥ 0 here: the position
moves by exactly Δt ṗ). Without the L_f h term, ψ = α₁(h) + ∂h/∂t has L_g ψ = 0 and the filter
cannot act: the same loop runs into the obstacle.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, given
from hypothesis import strategies as st

import hnbf
from hnbf.core.barriers import MappedBarrier, OffsetPointMap
from hnbf.core.class_k import cubic
from hnbf.core.systems import (
    ControlAffine,
    CoordinateMap,
    DoubleIntegrator,
    DynamicUnicycle,
    SingleIntegrator,
    drift_jacobian,
)

G1, G2, DT, STEPS, ROUNDING = 3.0, 3.0, 0.01, 300, 1e-12
EVERY_ROW = 1e12
coordinate = st.floats(-2.0, 2.0, allow_nan=False)
speed = st.floats(-0.8, 0.8, allow_nan=False)


class WithoutDrift(hnbf.HigherOrderBarrier):
    """ψ without its L_f h term (the mistake the closed-loop tests must catch)."""

    def _lie_derivative(
        self, gradients: np.ndarray, hessian_drift: np.ndarray, drift: np.ndarray, jac: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        return np.zeros(gradients.shape[0]), np.zeros_like(gradients)


# ---------------------------------------------------------------------------- derivatives
def _leaves() -> dict[str, hnbf.Barrier]:
    def cubic_value(p: np.ndarray) -> float:
        return float(p[0] ** 3 + p[1] ** 2 * p[0] - 1.0)

    def cubic_gradient(p: np.ndarray) -> np.ndarray:
        return np.array([3 * p[0] ** 2 + p[1] ** 2, 2 * p[1] * p[0]])

    disk = hnbf.DiskBarrier([1.0, 0.5], 0.3)
    half = hnbf.HalfSpaceBarrier([0.3, 1.0], -1.0)
    moving = hnbf.MovingPointSetBarrier([[1, 0], [0, 1]], [[0.1, 0.2], [-0.3, 0]], 0.2)
    circling = hnbf.MovingDiskBarrier(
        lambda t: [math.cos(t), math.sin(t)], 0.3, velocity=lambda t: [-math.sin(t), math.cos(t)]
    )
    return {
        "disk": disk,
        "half-space": half,
        "points": hnbf.PointSetBarrier([[1, 0], [0, 1], [2, 2]], 0.2),
        "moving disk": hnbf.MovingDiskBarrier(([1.0, 0.0], [-0.3, 0.2]), 0.3),
        "circling": circling,
        "moving points": moving,
        "smooth": hnbf.SmoothBarrier(cubic_value, cubic_gradient, dim=2),
        "composed": (disk & ~moving) | (half & circling),
    }


@pytest.mark.parametrize(
    "system", [DoubleIntegrator(2), DynamicUnicycle(), DynamicUnicycle("acceleration")]
)
def test_psi_rows_agree_with_finite_differences(
    system: hnbf.core.systems.ControlAffineSystem,
) -> None:
    rng = np.random.default_rng(1)
    states = rng.normal(size=(10, system.state_dim))
    times = rng.uniform(0.0, 3.0, 10)
    for name, leaf in _leaves().items():
        psi = hnbf.HigherOrderBarrier(leaf, system, alphas=(2.0, cubic(1.0)))
        check = hnbf.check_barrier(psi, states, times)
        assert check.ok, (name, check)


def test_leaf_hessians_agree_with_differences_of_their_gradients() -> None:
    from hnbf.core.barriers.leaves import difference_hessian

    x, t = np.array([0.3, -0.7]), 1.2
    for name, leaf in _leaves().items():
        if isinstance(leaf, hnbf.core.barriers.SmoothLeaf):
            numerical = difference_hessian(leaf._gradient, x, t)
            np.testing.assert_allclose(leaf.hessian(x, t), numerical, atol=1e-7, err_msg=name)
            step = 1e-5
            time_gradient = (leaf.gradient(x, t + step) - leaf.gradient(x, t - step)) / (2 * step)
            np.testing.assert_allclose(leaf._time_gradient(x, t), time_gradient, atol=1e-7)
            curvature = (leaf.time_derivative(x, t + step) - leaf.time_derivative(x, t - step)) / (
                2 * step
            )
            assert leaf._time_curvature(x, t) == pytest.approx(curvature, abs=1e-6), name


@pytest.mark.parametrize(
    "system", [DoubleIntegrator(3), DynamicUnicycle(), DynamicUnicycle("acceleration")]
)
def test_drift_jacobians_agree_with_finite_differences(
    system: hnbf.core.systems.ControlAffineSystem,
) -> None:
    plain = ControlAffine(system.f, system.g, system.state_dim, system.input_dim)  # no jacobian
    for x in np.random.default_rng(2).normal(size=(5, system.state_dim)):
        np.testing.assert_allclose(drift_jacobian(system, x), drift_jacobian(plain, x), atol=1e-8)


def test_composed_barrier_gives_one_psi_row_per_component() -> None:
    system = DoubleIntegrator(2)
    tree = (hnbf.DiskBarrier([2.0, 0.0], 0.3) & hnbf.PointSetBarrier([[0, 2], [0, -2]], 0.3)) | ~(
        hnbf.HalfSpaceBarrier([1.0, 0.0], 5.0)
    )
    psi = hnbf.HigherOrderBarrier(tree, system, alphas=(1.0, 1.0))
    x = np.array([0.1, 0.2, 0.5, -0.1])
    everything = psi.almost_active(x, 0.0, EVERY_ROW)
    assert list(everything.leaves) == [(0, 0), (0, 1, 0), (0, 1, 1), (1,)]
    assert everything.prescribed == ((0, 4, psi.alphas[1]),)
    # The rule runs on ψ: the nearest rows at ε = 0 are the ones attaining Ψ.
    active = psi.almost_active(x, 0.0, 0.0)
    assert len(active) == 1
    assert active.value == pytest.approx(psi.value(x)) == pytest.approx(float(active.values[0]))


def test_relative_degree_one_and_unsupported_trees_are_refused() -> None:
    with pytest.raises(hnbf.InvalidParameterError, match="relative degree two"):
        hnbf.HigherOrderBarrier(
            hnbf.DiskBarrier([1.0, 0.0], 0.2), SingleIntegrator(2), alphas=(1.0, 1.0)
        ).value([0.0, 0.0])
    with pytest.raises(hnbf.InvalidParameterError, match="expected a linear one"):
        hnbf.HigherOrderBarrier(
            MappedBarrier(hnbf.DiskBarrier([1.0, 0.0], 0.2), OffsetPointMap(0.1)),
            hnbf.core.systems.Unicycle(),
            alphas=(1.0, 1.0),
        )
    with pytest.raises(hnbf.DimensionError, match="position_map"):
        hnbf.HigherOrderBarrier(hnbf.DiskBarrier([1.0, 0.0, 0.0], 0.2), DoubleIntegrator(2), (1, 1))
    hybrid = hnbf.HybridBarrier(0.0)
    hybrid.switch(0.0, hnbf.DiskBarrier([1.0, 0.0], 0.2))
    with pytest.raises(hnbf.InvalidParameterError, match="one HigherOrderBarrier per mode"):
        hnbf.HigherOrderBarrier(hybrid, DoubleIntegrator(2), alphas=(1.0, 1.0))
    with pytest.raises(hnbf.InvalidParameterError, match="distinct coordinates"):
        CoordinateMap((0, 0), 4)


def test_the_relative_degree_note_points_to_higher_order_barriers() -> None:
    system = DoubleIntegrator(2)
    barrier = MappedBarrier(hnbf.DiskBarrier([1.0, 0.0], 0.3), system.position_map)
    safety = hnbf.SafetyFilter(system, barrier, alpha=1.0, eps=1.0, on_infeasible="relax")
    result = safety.filter([0.0, 0.0, 0.5, 0.0], [0.0, 0.0])
    assert "hnbf.HigherOrderBarrier" in result.detail


# ---------------------------------------------------------------------------- closed loops
def _double_integrator_truth(
    state: np.ndarray, t: float, a: np.ndarray, points: np.ndarray, velocities: np.ndarray, r: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(h_i, ḣ_i, ψ_i, ψ̇_i) of points m_i + v_i t in closed form."""
    e = state[:2] - (points + velocities * t)
    rel = state[2:] - velocities
    h = (e * e).sum(axis=1) - r * r
    h_dot = 2.0 * (e * rel).sum(axis=1)
    psi = h_dot + G1 * h
    psi_dot = 2.0 * (rel * rel).sum(axis=1) + 2.0 * (e @ a) + G1 * h_dot
    return h, h_dot, psi, psi_dot


def _run_double_integrator(
    points: np.ndarray, velocities: np.ndarray, start: np.ndarray, goal: np.ndarray, drift: bool
) -> tuple[float, float, float, float]:
    """(min h, its tolerance U, min Ψ, its tolerance T) of a closed loop."""
    system, radius = DoubleIntegrator(2), 0.3
    barrier = hnbf.MovingPointSetBarrier(points, velocities, radius)
    kind = hnbf.HigherOrderBarrier if drift else WithoutDrift
    policy = "raise" if drift else "relax"  # without L_f h the rows cannot be met
    safety = kind(barrier, system, alphas=(G1, G2)).safety_filter(
        eps=EVERY_ROW, on_infeasible=policy
    )
    state, lowest_h, lowest_psi = start.copy(), math.inf, math.inf
    T = U = ROUNDING
    for step in range(STEPS):
        t = step * DT
        u_nom = 2.0 * (goal - state[:2]) - 2.0 * state[2:]
        result = safety.filter(state, u_nom, t)
        a = result.u
        h, h_dot, psi, psi_dot = _double_integrator_truth(state, t, a, points, velocities, radius)
        lowest_h, lowest_psi = min(lowest_h, float(h.min())), min(lowest_psi, float(psi.min()))
        following = np.concatenate((state[:2] + DT * state[2:], state[2:] + DT * a))
        h1, _, psi1, _ = _double_integrator_truth(following, t + DT, a, points, velocities, radius)
        R, S = psi1 - psi - DT * psi_dot, h1 - h - DT * h_dot
        U += DT * T + max(0.0, -float(S.min()))
        T += DT * result.residual + max(0.0, -float(R.min()))
        state = following
    return lowest_h, U, lowest_psi, T


@given(
    points=st.lists(st.tuples(coordinate, coordinate), min_size=1, max_size=3),
    velocities=st.lists(st.tuples(speed, speed), min_size=3, max_size=3),
    start=st.tuples(coordinate, coordinate, speed, speed),
    goal=st.tuples(coordinate, coordinate),
)
def test_double_integrator_keeps_h_above_the_derived_tolerance(
    points: list[tuple[float, float]],
    velocities: list[tuple[float, float]],
    start: tuple[float, float, float, float],
    goal: tuple[float, float],
) -> None:
    m, v, x0 = np.array(points), np.array(velocities[: len(points)]), np.array(start)
    h, _, psi, _ = _double_integrator_truth(x0, 0.0, np.zeros(2), m, v, 0.3)
    assume(h.min() >= 0.0 and psi.min() >= 0.0)
    lowest_h, U, lowest_psi, T = _run_double_integrator(m, v, x0, np.array(goal), drift=True)
    assert lowest_psi >= -T
    assert lowest_h >= -U


def test_the_double_integrator_test_fails_without_the_drift_term() -> None:
    points, velocities = np.array([[1.0, 0.02]]), np.array([[0.0, 0.0]])
    start, goal = np.array([0.0, 0.0, 1.0, 0.0]), np.array([2.0, 0.0])
    lowest_h, U, _, _ = _run_double_integrator(points, velocities, start, goal, drift=True)
    assert lowest_h >= -U
    # Its rows 0·u ≥ b are relaxed, so its own residuals say nothing: the bar is the
    # tolerance of the correct filter on the same run.
    lowest_h, _, _, _ = _run_double_integrator(points, velocities, start, goal, drift=False)
    assert lowest_h < -max(U, 1e-3)


def _unicycle_truth(
    state: np.ndarray, u: np.ndarray, centers: np.ndarray, r: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(h_i, ḣ_i, ψ_i, ψ̇_i) of static disks for the unicycle (a, ω), in closed form."""
    c, s, v = math.cos(state[2]), math.sin(state[2]), state[3]
    e = state[:2] - centers
    velocity = np.array([v * c, v * s])
    acceleration = np.array([u[0] * c - v * u[1] * s, u[0] * s + v * u[1] * c])
    h = (e * e).sum(axis=1) - r * r
    h_dot = 2.0 * (e @ velocity)
    psi = h_dot + G1 * h
    psi_dot = 2.0 * float(velocity @ velocity) + 2.0 * (e @ acceleration) + G1 * h_dot
    return h, h_dot, psi, psi_dot


def _run_unicycle(
    centers: np.ndarray, start: np.ndarray, goal: np.ndarray, drift: bool
) -> tuple[float, float, float, float, bool]:
    """(min h, U, min Ψ, T, whether every QP was solved without relaxation)."""
    system, radius = DynamicUnicycle(), 0.3
    barrier = hnbf.all_of(hnbf.DiskBarrier(c, radius) for c in centers)
    kind = hnbf.HigherOrderBarrier if drift else WithoutDrift
    safety = kind(barrier, system, alphas=(G1, G2)).safety_filter(
        eps=EVERY_ROW, on_infeasible="relax"
    )
    state, lowest_h, lowest_psi, solved = start.copy(), math.inf, math.inf, True
    T = U = ROUNDING
    for step in range(STEPS):
        heading = math.atan2(goal[1] - state[1], goal[0] - state[0])
        turn = math.atan2(math.sin(heading - state[2]), math.cos(heading - state[2]))
        u_nom = np.array([2.0 * (0.5 - state[3]), 3.0 * turn])
        result = safety.filter(state, u_nom, step * DT)
        solved = solved and result.status in ("optimal", "unconstrained")
        u = result.u
        h, h_dot, psi, psi_dot = _unicycle_truth(state, u, centers, radius)
        lowest_h, lowest_psi = min(lowest_h, float(h.min())), min(lowest_psi, float(psi.min()))
        c, s = math.cos(state[2]), math.sin(state[2])
        following = state + DT * np.array([state[3] * c, state[3] * s, u[1], u[0]])
        h1, _, psi1, _ = _unicycle_truth(following, u, centers, radius)
        R, S = psi1 - psi - DT * psi_dot, h1 - h - DT * h_dot
        U += DT * T + max(0.0, -float(S.min()))
        T += DT * result.residual + max(0.0, -float(R.min()))
        state = following
    return lowest_h, U, lowest_psi, T, solved


@given(
    centers=st.lists(st.tuples(coordinate, coordinate), min_size=1, max_size=3),
    start=st.tuples(coordinate, coordinate, st.floats(-math.pi, math.pi), st.floats(0.0, 0.5)),
    goal=st.tuples(coordinate, coordinate),
)
def test_dynamic_unicycle_keeps_h_above_the_derived_tolerance(
    centers: list[tuple[float, float]],
    start: tuple[float, float, float, float],
    goal: tuple[float, float],
) -> None:
    c, x0 = np.array(centers), np.array(start)
    h, _, psi, _ = _unicycle_truth(x0, np.zeros(2), c, 0.3)
    assume(h.min() >= 0.0 and psi.min() >= 0.0)
    lowest_h, U, lowest_psi, T, solved = _run_unicycle(c, x0, np.array(goal), drift=True)
    assert solved  # relaxed rows would void the bound (and excuse a wrong ψ)
    assert lowest_psi >= -T
    assert lowest_h >= -U


def test_the_unicycle_test_fails_without_the_drift_term() -> None:
    centers = np.array([[1.0, 0.05]])
    start, goal = np.array([0.0, 0.0, 0.0, 0.5]), np.array([2.0, 0.0])
    lowest_h, U, _, _, solved = _run_unicycle(centers, start, goal, drift=True)
    assert solved
    assert lowest_h >= -U
    lowest_h, _, _, _, _ = _run_unicycle(centers, start, goal, drift=False)
    assert lowest_h < -max(U, 1e-3)
