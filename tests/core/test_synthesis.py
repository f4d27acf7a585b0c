"""QP safety filter (Alg. 1, QP (11)) on real backends."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

import hnbf
from hnbf import (
    DimensionError,
    DiskBarrier,
    HalfSpaceBarrier,
    InfeasibleError,
    InvalidParameterError,
    SafetyFilter,
    SmoothBarrier,
)
from hnbf.core.class_k import cubic, linear
from hnbf.core.systems import SingleIntegrator, Unicycle

BACKENDS = hnbf.backends.available()
APPROXIMATE_INFEASIBILITY = {"proxsuite", "osqp"}
coordinate = st.floats(-3.0, 3.0, allow_nan=False)


@given(st.tuples(coordinate, coordinate), st.tuples(coordinate, coordinate), st.floats(0.1, 5.0))
def test_single_integrator_disk_matches_closed_form_projection(
    x: tuple[float, float], u_nom: tuple[float, float], gamma: float
) -> None:
    disk = DiskBarrier([0.5, -0.25], 0.3)
    state, nominal = np.array(x), np.array(u_nom)
    result = SafetyFilter(SingleIntegrator(2), disk, alpha=linear(gamma)).filter(state, nominal)
    # One row aᵀu ≥ b with a = 2(x − c), b = −γh: the QP is a Euclidean projection.
    a = 2.0 * (state - disk.center)
    b = -gamma * disk.value(state)
    expected = nominal if a @ nominal >= b else nominal + (b - a @ nominal) * a / (a @ a)
    np.testing.assert_allclose(result.u, expected, atol=1e-9 * max(1.0, abs(b)))
    assert result.status == ("recovering" if disk.value(state) < 0.0 else "optimal")
    assert result.residual <= 1e-9 * max(1.0, abs(b))
    assert result.h == pytest.approx(disk.value(state))


@pytest.mark.parametrize("backend", BACKENDS)
@settings(max_examples=15)
@given(seed=st.integers(0, 2**32 - 1), rows=st.sampled_from([1, 4, 16]))
def test_backends_agree_with_dense_on_collision_qps(backend: str, seed: int, rows: int) -> None:
    rng = np.random.default_rng(seed)
    state = np.array([0.0, 0.0, rng.uniform(-np.pi, np.pi)])
    offset = 0.05
    points = rng.uniform(-1.0, 1.0, size=(rows, 2))
    points *= (0.35 + rng.uniform(0, 0.5, rows) / np.linalg.norm(points, axis=1))[:, None]
    barrier = hnbf.core.barriers.MappedBarrier(
        hnbf.PointSetBarrier(points, 0.2), hnbf.core.barriers.OffsetPointMap(offset)
    )
    u_nom = rng.uniform([-0.5, -3.0], [0.5, 3.0])
    common: dict[str, Any] = {
        "alpha": cubic(100.0),
        "eps": 0.5,
        "weight": np.diag([1.0, offset]),
        "input_bounds": ([-0.22, -2.84], [0.22, 2.84]),
        "on_infeasible": "relax",
    }
    exact = SafetyFilter(Unicycle(), barrier, backend="dense", **common).filter(state, u_nom)
    approximate = SafetyFilter(Unicycle(), barrier, backend=backend, **common)
    other = approximate.filter(state, u_nom)
    solved = other.status == "optimal" or (other.status == "recovering" and not other.relaxed)
    if other.backend == "dense" and backend != "dense" and solved:
        # A known limitation (docs/backends.md): ProxQP and OSQP call some feasible QPs with
        # h ≈ 1e-4 infeasible. The exact dense method then arbitrates and its answer is
        # returned, labelled: never a relaxed command for a feasible QP.
        assert backend in APPROXIMATE_INFEASIBILITY
        np.testing.assert_allclose(other.u, exact.u, atol=1e-12)
        return
    # A relaxed command (status "relaxed", or "recovering" with slack) is the dense method's.
    assert other.backend == (backend if not other.relaxed else "dense")
    assert other.status == exact.status
    assert other.relaxed == exact.relaxed
    np.testing.assert_allclose(other.u, exact.u, atol=1e-6)


@settings(max_examples=30)
@given(seed=st.integers(0, 2**32 - 1), rows=st.sampled_from([1, 3, 12]))
def test_dense_filter_on_the_arrays_equals_backends_solve_on_the_built_problem(
    seed: int, rows: int
) -> None:
    """The dense filter solves the raw arrays (no qpsolvers.Problem): same u as the Problem path."""
    rng = np.random.default_rng(seed)
    centers = rng.uniform(-2.0, 2.0, size=(rows, 3))
    barrier = hnbf.all_of(DiskBarrier(c, 0.3) for c in centers)
    x = rng.uniform(-2.0, 2.0, 3)
    assume(barrier.value(x) >= 0.0)  # h ≥ 0 with these bounds: u = 0 is feasible
    u_nom = rng.uniform(-2.0, 2.0, 3)
    bounds = (np.full(3, -1.5), np.full(3, 1.5))
    dense = SafetyFilter(
        SingleIntegrator(3),
        barrier,
        alpha=linear(2.0),
        eps=1.0,
        input_bounds=bounds,
        backend="dense",
    )
    result = dense.filter(x, u_nom)
    solution = hnbf.backends.solve(dense.build(x, u_nom), "dense")
    assert solution.found
    np.testing.assert_allclose(result.u, solution.x, rtol=0.0, atol=1e-13)
    assert result.residual <= 1e-12


def test_auto_is_planar_for_two_inputs_with_numba_else_daqp_else_dense() -> None:
    def auto(m: int) -> SafetyFilter:
        return SafetyFilter(SingleIntegrator(m), DiskBarrier([1.0] + [0.0] * (m - 1), 0.5), alpha=1)

    others = (1, 3, 4, 12)
    if hnbf._jit.enabled():
        assert auto(2).backend == "planar"
        assert auto(2).filter([0.0, 0.0], [1.0, 0.0]).backend == "planar"
    else:
        others = (1, 2, 3, 4, 12)
    if hnbf.backends.auto_backend() == "daqp":
        assert {auto(m).backend for m in others} == {"daqp"}
        assert auto(3).filter([0.0, 0.0, 0.0], [1.0, 0.0, 0.0]).backend == "daqp"
    else:
        assert {auto(m).backend for m in others if m <= 3} == {"dense"}
        assert auto(4).backend == hnbf.backends.auto_backend()


def test_planar_is_for_two_inputs_and_matches_dense() -> None:
    """``backend="planar"`` (PlanarQP) on binding disk rows gives the dense method's
    command; three inputs are refused with a typed error."""
    barrier = hnbf.all_of(DiskBarrier(c, 0.3) for c in ([1.0, 0.0], [0.2, 0.9], [-0.5, -0.6]))
    planar = SafetyFilter(SingleIntegrator(2), barrier, alpha=1.0, eps=10.0, backend="planar")
    dense = SafetyFilter(SingleIntegrator(2), barrier, alpha=1.0, eps=10.0, backend="dense")
    rng = np.random.default_rng(11)
    for _ in range(200):
        x, u_nom = rng.uniform(-0.2, 0.2, 2), rng.uniform(-3.0, 3.0, 2)
        found, expected = planar.filter(x, u_nom), dense.filter(x, u_nom)
        assert found.status == expected.status
        np.testing.assert_allclose(found.u, expected.u, atol=1e-12, rtol=1e-12)
    with pytest.raises(InvalidParameterError, match="two inputs"):
        SafetyFilter(
            SingleIntegrator(3), DiskBarrier([1.0, 0.0, 0.0], 0.5), alpha=1.0, backend="planar"
        )


def test_filters_in_threads_give_the_serial_answers() -> None:
    """Separate filters share no mutable state, and the dense factorisation cache is safe.

    Sixteen filters with different weights (so sixteen cost matrices P, more than the
    cache's eight entries) and dimensions 2 and 3 run on a thread pool. Each job filters 20
    states and also solves each built QP through ``backends.solve(..., "dense")``, which
    goes through the cache; every answer equals the serial one, bit for bit.
    """
    from concurrent.futures import ThreadPoolExecutor

    rng = np.random.default_rng(7)
    jobs = []
    for index in range(16):
        m = 2 + index % 2
        barrier = hnbf.all_of(DiskBarrier(rng.uniform(-2, 2, m), 0.3) for _ in range(6))
        weight = np.diag(rng.uniform(0.5, 2.0, m))
        safety = SafetyFilter(SingleIntegrator(m), barrier, alpha=linear(2.0), eps=1.0,
                              weight=weight, on_infeasible="relax")  # fmt: skip
        states = [rng.uniform(-2, 2, m) for _ in range(20)]
        jobs.append((safety, states, [rng.uniform(-1, 1, m) for _ in states]))

    def run(job: tuple[SafetyFilter, list[np.ndarray], list[np.ndarray]]) -> np.ndarray:
        safety, states, nominals = job
        answers = []
        for x, u in zip(states, nominals, strict=True):
            answers.append(safety.filter(x, u).u)
            solution = hnbf.backends.solve(safety.build(x, u), "dense")
            answers.append(solution.x if solution.found else np.full(x.shape[0], np.nan))
        return np.array(answers)

    serial = [run(job) for job in jobs]
    with ThreadPoolExecutor(max_workers=4) as pool:
        threaded = list(pool.map(run, jobs * 3))
    for index, commands in enumerate(threaded):
        np.testing.assert_array_equal(commands, serial[index % len(jobs)])


def test_dense_filter_checks_the_solution_it_returns() -> None:
    """A dense solve that returned an infeasible point raises SolverError, with the QP."""
    from hnbf.backends.dense_ import DenseQP, DenseResult

    class PushedDenseQP(DenseQP):
        # Fault injection: the real solver, its answer pushed 0.1 into the obstacle.
        def solve(self, *args: Any, **kwargs: Any) -> DenseResult:
            result = super().solve(*args, **kwargs)
            assert result.x is not None
            return result._replace(x=result.x + np.array([0.1, 0.0]))

    safety = SafetyFilter(
        SingleIntegrator(2), DiskBarrier([1.0, 0.0], 0.5), alpha=linear(1.0), backend="dense"
    )
    x, u_nom = np.zeros(2), np.array([1.0, 0.0])
    assert safety.filter(x, u_nom).status == "optimal"
    safety._direct = PushedDenseQP(2.0 * np.eye(2))
    with pytest.raises(hnbf.SolverError, match="dense: the returned point violates") as caught:
        safety.filter(x, u_nom)
    assert caught.value.backend == "dense"
    assert caught.value.problem is not None
    np.testing.assert_array_equal(caught.value.problem.P, 2.0 * np.eye(2))


def test_dense_filter_refuses_a_non_finite_solution() -> None:
    """A NaN from the solver never reaches u, even on a QP with bounds only (no rows)."""
    from hnbf.backends.dense_ import DenseQP, DenseResult

    class NaNDenseQP(DenseQP):
        # Fault injection: the real solver, its answer replaced by NaN.
        def solve(self, *args: Any, **kwargs: Any) -> DenseResult:
            return super().solve(*args, **kwargs)._replace(x=np.array([np.nan, 0.0]))

    far = DiskBarrier([10.0, 0.0], 0.5)  # no row near: a bound-only QP when u_nom is outside
    safety = SafetyFilter(
        SingleIntegrator(2), far, alpha=linear(1.0), input_bounds=([-1, -1], [1, 1])
    )
    safety._direct = NaNDenseQP(2.0 * np.eye(2))
    with pytest.raises(hnbf.SolverError, match="non-finite solution"):
        safety.filter([0.0, 0.0], [2.0, 0.0])


def test_build_returns_the_documented_problem() -> None:
    weight = np.array([[2.0, 0.0], [0.5, 1.0]])
    filt = SafetyFilter(
        SingleIntegrator(2), DiskBarrier([1.0, 0.0], 0.5), alpha=linear(2.0), weight=weight
    )
    problem = filt.build([0.0, 0.0], [1.0, 0.0])
    np.testing.assert_allclose(problem.P, 2 * weight.T @ weight)
    np.testing.assert_allclose(problem.q, -2 * weight.T @ weight @ [1.0, 0.0])
    # Row 2(x − c)ᵀu ≥ −α(h): G = −2(x − c)ᵀ = [2, 0], h = α(h) = 2 · 0.75.
    np.testing.assert_allclose(problem.G, [[2.0, 0.0]])
    np.testing.assert_allclose(problem.h, [1.5])


def test_kkt_conditions_hold_with_weight_and_bounds() -> None:
    rng = np.random.default_rng(3)
    barrier = hnbf.PointSetBarrier(rng.uniform(-2, 2, size=(40, 2)), 0.3)
    weight = np.array([[1.0, 0.2], [0.0, 0.5]])
    filt = SafetyFilter(
        SingleIntegrator(2),
        barrier,
        alpha=linear(1.0),
        eps=2.0,
        weight=weight,
        input_bounds=([-1.0, -1.0], [1.0, 1.0]),
    )
    for _ in range(20):
        x = rng.uniform(-2, 2, size=2)
        if barrier.value(x) < 0:
            continue
        result = filt.filter(x, rng.uniform(-3, 3, size=2))
        problem = filt.build(x, result.u_nominal)
        u = result.u
        # Stack rows and active bounds, solve for non-negative multipliers (NNLS) and check
        # stationarity P u + q + Cᵀλ = 0 with complementary slackness.
        constraints = [problem.G, np.eye(2), -np.eye(2)]
        values = [problem.G @ u - problem.h, u - problem.ub, problem.lb - u]
        C = np.vstack(constraints)
        slack = np.concatenate(values)
        assert slack.max() <= 1e-9
        active = slack > -1e-8
        from scipy.optimize import nnls

        gradient = problem.P @ u + problem.q
        if active.any():
            multipliers, residual = nnls(C[active].T, -gradient)
            assert residual <= 1e-7
            assert np.all(multipliers >= 0.0)
        else:
            assert np.linalg.norm(gradient) <= 1e-8


def test_time_varying_barrier_enters_the_row() -> None:
    # A disk moving at velocity w: h = ‖x − c0 − w t‖² − r², ∂h/∂t = −2(x − c(t))ᵀw.
    c0, w, r = np.array([1.0, 0.0]), np.array([-1.0, 0.0]), 0.5

    def value(x: np.ndarray, t: float) -> float:
        return float(np.sum((x - c0 - w * t) ** 2) - r**2)

    def gradient(x: np.ndarray, t: float) -> np.ndarray:
        return 2.0 * (x - c0 - w * t)

    def time_derivative(x: np.ndarray, t: float) -> float:
        return float(-2.0 * (x - c0 - w * t) @ w)

    moving = SmoothBarrier(value, gradient, dim=2, time_derivative=time_derivative)
    filt = SafetyFilter(SingleIntegrator(2), moving, alpha=linear(1.0))
    x, t = np.zeros(2), 0.2
    result = filt.filter(x, np.zeros(2), t)
    a, dhdt, h = gradient(x, t), time_derivative(x, t), value(x, t)
    # Standing still is unsafe because the disk approaches: aᵀu + ∂h/∂t ≥ −h.
    assert a @ np.zeros(2) + dhdt < -h
    expected = (-h - dhdt) * a / (a @ a)
    np.testing.assert_allclose(result.u, expected, atol=1e-9)
    assert a @ result.u + dhdt >= -h - 1e-9


def test_input_bounds_are_constraints_not_a_clip() -> None:
    # A slanted wall (h = 1 − x_1 − 0.2 x_2) and a tight turn limit on u_2: clipping the
    # unbounded QP's answer breaks the barrier row, the bounded QP keeps it.
    wall = HalfSpaceBarrier([-1.0, -0.2], -1.0)
    bounds = ([-1.0, -0.1], [1.0, 0.1])
    x = np.array([0.8, 0.5])  # h = 0.1
    filt = SafetyFilter(SingleIntegrator(2), wall, alpha=linear(1.0), input_bounds=bounds)
    result = filt.filter(x, [2.0, 0.0])
    unbounded = SafetyFilter(SingleIntegrator(2), wall, alpha=linear(1.0)).filter(x, [2.0, 0.0])
    clipped = np.clip(unbounded.u, *bounds)

    def row(u: np.ndarray) -> float:  # aᵀu + α(h) ≥ 0
        return float(-u[0] - 0.2 * u[1] + wall.value(x))

    assert row(clipped) < -1e-3  # the clip violates the barrier row
    assert row(result.u) >= -1e-9
    # The bounded optimum: u_2 at its limit −0.1 and u_1 on the wall row.
    np.testing.assert_allclose(result.u, [0.12, -0.1], atol=1e-9)


def test_unconstrained_returns_nominal_within_bounds_and_projects_outside() -> None:
    far = DiskBarrier([10.0, 10.0], 0.5)
    filt = SafetyFilter(
        SingleIntegrator(2), far, alpha=linear(1.0), input_bounds=([-1, -1], [1, 1])
    )
    inside = filt.filter([0.0, 0.0], [0.3, -0.2])
    assert inside.status == "optimal"  # the single leaf is always active
    empty = hnbf.PointSetBarrier(np.zeros((0, 2)), 0.2)
    free = SafetyFilter(
        SingleIntegrator(2), empty, alpha=linear(1.0), input_bounds=([-1, -1], [1, 1])
    )
    result = free.filter([0.0, 0.0], [0.3, -0.2])
    assert result.status == "unconstrained"
    np.testing.assert_array_equal(result.u, [0.3, -0.2])
    outside = free.filter([0.0, 0.0], [3.0, -0.2])
    assert outside.status == "unconstrained"
    np.testing.assert_allclose(outside.u, [1.0, -0.2], atol=1e-9)


def conflicting_filter(policy: str, bounds: Any = None) -> SafetyFilter:
    # h1 = x_1 − 1 and h2 = −x_1 − 1 are both −1 at the origin: rows u_1 ≥ 1 and −u_1 ≥ 1.
    both = HalfSpaceBarrier([1.0, 0.0], 1.0) & HalfSpaceBarrier([-1.0, 0.0], 1.0)
    return SafetyFilter(
        SingleIntegrator(2),
        both,
        alpha=linear(1.0),
        eps=0.1,
        on_infeasible=policy,  # type: ignore[arg-type]
        input_bounds=bounds,
    )


def test_infeasible_raise_carries_the_problem_and_a_result() -> None:
    with pytest.raises(InfeasibleError, match="infeasible") as caught:
        conflicting_filter("raise").filter([0.0, 0.0], [0.5, 0.7])
    assert caught.value.problem is not None
    assert caught.value.h == pytest.approx(-1.0)
    assert caught.value.result.status == "infeasible"
    assert np.all(np.isfinite(caught.value.result.u))


def test_relax_minimises_violation_then_deviation() -> None:
    result = conflicting_filter("relax").filter([0.0, 0.0], [0.5, 0.7])
    # h = −1 < 0: outside the safe set, so "recovering", and relaxed (least violation).
    assert result.status == "recovering"
    assert result.relaxed
    assert result.detail.startswith("h = -1 < 0: the robot is outside its safe set; relaxed")
    # Least violation: u_1 = 0 (each row violated by 1); then u_2 = u_nom_2.
    np.testing.assert_allclose(result.u, [0.0, 0.7], atol=1e-6)
    np.testing.assert_allclose(result.slack, [1.0, 1.0], atol=1e-6)
    assert result.residual == pytest.approx(1.0, abs=1e-6)


def test_brake_minimises_violation_then_norm() -> None:
    result = conflicting_filter("brake").filter([0.0, 0.0], [0.5, 0.7])
    assert result.status == "recovering"  # h = −1 < 0
    assert result.relaxed
    np.testing.assert_allclose(result.u, [0.0, 0.0], atol=1e-6)


def test_jump_inside_obstacle_with_tight_bounds_is_relaxed_within_bounds() -> None:
    # After a jump h < 0 and the bounds forbid escaping at the rate α demands.
    disk = DiskBarrier([0.1, 0.0], 0.5)
    filt = SafetyFilter(
        SingleIntegrator(2),
        disk,
        alpha=linear(10.0),
        input_bounds=([-0.1, -0.1], [0.1, 0.1]),
        on_infeasible="relax",
    )
    result = filt.filter([0.0, 0.0], [0.1, 0.1])
    assert result.h < 0.0
    assert result.status == "recovering"
    assert result.relaxed
    # Least violation maximises aᵀu = −0.2 u_1 over the box: u_1 = −0.1; then u_2 = u_nom_2.
    np.testing.assert_allclose(result.u, [-0.1, 0.1], atol=1e-6)
    assert result.slack[0] > 0
    with pytest.raises(InfeasibleError):
        SafetyFilter(
            SingleIntegrator(2), disk, alpha=linear(10.0), input_bounds=([-0.1] * 2, [0.1] * 2)
        ).filter([0.0, 0.0], [0.1, 0.1])


def test_component_alpha_uses_each_row_value() -> None:
    points = hnbf.PointSetBarrier([[1.0, 0.0], [0.0, 1.2]], 0.5)
    x = np.zeros(2)
    composite = SafetyFilter(SingleIntegrator(2), points, alpha=linear(1.0), eps=1.0)
    component = SafetyFilter(
        SingleIntegrator(2), points, alpha=linear(1.0), eps=1.0, alpha_argument="component"
    )
    _, _, b_composite = composite.rows(x)
    active, _, b_component = component.rows(x)
    np.testing.assert_allclose(b_composite, -active.value)
    np.testing.assert_allclose(b_component, -active.values)
    assert np.all(b_component <= b_composite)  # component rows are weaker under a min


@pytest.mark.parametrize(
    ("kwargs", "error"),
    [
        ({"weight": -np.eye(2)}, InvalidParameterError),
        ({"weight": np.zeros((2, 2))}, InvalidParameterError),
        ({"weight": np.eye(3)}, DimensionError),
        ({"alpha": lambda h: h * h}, InvalidParameterError),
        ({"eps": -1.0}, InvalidParameterError),
        ({"on_infeasible": "ignore"}, InvalidParameterError),
        ({"alpha_argument": "max"}, InvalidParameterError),
        ({"input_bounds": ([1.0, 1.0], [0.0, 0.0])}, InvalidParameterError),
        ({"input_bounds": ([1.0, 1.0, 1.0], [2.0, 2.0, 2.0])}, DimensionError),
        ({"backend": "no-such-solver"}, hnbf.BackendNotFound),
    ],
)
def test_bad_construction_raises(kwargs: dict[str, Any], error: type[Exception]) -> None:
    arguments: dict[str, Any] = {"alpha": linear(1.0), **kwargs}
    with pytest.raises(error):
        SafetyFilter(SingleIntegrator(2), DiskBarrier([0, 0], 1), **arguments)


def test_bad_call_raises() -> None:
    filt = SafetyFilter(SingleIntegrator(2), DiskBarrier([1, 0], 0.5), alpha=linear(1.0))
    with pytest.raises(InvalidParameterError, match="u_nom"):
        filt.filter([0.0, 0.0], [np.nan, 0.0])
    with pytest.raises(DimensionError, match="u_nom"):
        filt.filter([0.0, 0.0], [0.0, 0.0, 0.0])
    with pytest.raises(DimensionError, match="x"):
        filt.filter([0.0], [0.0, 0.0])
    with pytest.raises(TypeError):
        SafetyFilter(SingleIntegrator(2), DiskBarrier([1, 0], 0.5), linear(1.0))  # type: ignore[misc]
    with pytest.raises(TypeError):
        SafetyFilter(SingleIntegrator(2), DiskBarrier([1, 0], 0.5), alpha=1.0, gamma=2)  # type: ignore[call-arg]
    with pytest.raises(DimensionError, match="state dimension"):
        SafetyFilter(SingleIntegrator(3), DiskBarrier([1, 0], 0.5), alpha=1.0)
    broken = SmoothBarrier(lambda x: 1.0, lambda x: np.array([np.nan, 0.0]), dim=2, name="nan")
    with pytest.raises(InvalidParameterError, match="nan"):
        SafetyFilter(SingleIntegrator(2), broken, alpha=1.0).filter([0, 0], [0, 0])


def test_a_hybrid_barrier_can_be_filtered_before_its_first_switch() -> None:
    # The filter takes the hybrid barrier's dimension from the system (issue 10).
    hybrid = hnbf.HybridBarrier(0.0)
    safety = SafetyFilter(SingleIntegrator(2), hybrid, alpha=1.0)
    hybrid.switch(0.0, hnbf.DiskBarrier([2.0, 0.0], 0.5))
    assert safety.filter([0.0, 0.0], [1.0, 0.0]).status in ("optimal", "unconstrained")
    with pytest.raises(hnbf.DimensionError):
        hybrid.switch(1.0, hnbf.DiskBarrier([2.0, 0.0, 0.0], 0.5))


@settings(max_examples=300, deadline=None)
@given(
    rows=st.integers(1, 40),
    inputs=st.sampled_from([2, 3, 5]),
    seed=st.integers(0, 2**32 - 1),
    poison=st.sampled_from([None, "G", "h", "h=+inf", "h=-inf"]),
)
def test_the_residual_in_floats_equals_the_array_residual(
    rows: int, inputs: int, seed: int, poison: str | None
) -> None:
    """SafetyQP.residual is one compiled pass with numba; without it, it works in Python
    floats for few rows of two inputs and in numpy otherwise: each gives
    max(0, max_i (G u − h)_i, lb − u, u − ub) to rounding; a NaN row is never a zero
    residual, a row with h = +∞ holds and one with h = −∞ is violated infinitely."""
    from hnbf.core.filtering.qp import SafetyQP

    rng = np.random.default_rng(seed)
    G, h, u = rng.normal(size=(rows, inputs)), rng.normal(size=rows), rng.normal(size=inputs)
    lb, ub = -np.abs(rng.normal(size=inputs)), np.abs(rng.normal(size=inputs))
    if poison == "G":
        G[rng.integers(rows), rng.integers(inputs)] = np.nan
    elif poison == "h":
        h[rng.integers(rows)] = np.nan
    elif poison is not None:
        h[rng.integers(rows)] = np.inf if poison == "h=+inf" else -np.inf
    from hnbf.core.filtering import qp as qp_module

    residuals = [SafetyQP(np.eye(inputs), np.zeros(inputs), G, h, lb, ub).residual(u)]
    with pytest.MonkeyPatch.context() as patch:  # the NumPy path, as without numba
        patch.setattr(qp_module, "_violation_kernel", lambda: None)
        residuals.append(SafetyQP(np.eye(inputs), np.zeros(inputs), G, h, lb, ub).residual(u))
    if poison in ("G", "h"):
        assert residuals == [np.inf, np.inf]
        return
    expected = max(0.0, float(np.max(G @ u - h)), float(np.max(lb - u)), float(np.max(u - ub)))
    for residual in residuals:  # compiled (with numba) and NumPy
        assert residual == pytest.approx(expected, rel=1e-12, abs=1e-12)


@pytest.mark.parametrize(
    ("gains", "scales", "named"),
    [
        ([[0.0, 1.0]], 1.0, False),  # a first entry of zero: the rest of the row decides
        ([[1e-12, 0.0], [0.0, 1e-12]], np.array([1.0, 2.0]), True),
        ([[1e-12, 0.0], [0.0, 1.0]], np.array([1.0, 2.0]), False),  # a later row moves
        ([[1e-6, 0.0]], np.array([1e4]), True),  # small against its b_i
        ([[1e-4, 0.0]], np.float64(1e4), False),  # a numpy scalar scale is a float
        ([[np.nan, 1.0]], 1.0, False),  # a NaN first entry does not hide the second
        ([[np.nan, 0.0]], 1.0, False),  # nor does it count as a vanishing gain
        (np.zeros((0, 2)), 1.0, False),
    ],
)
def test_the_relative_degree_note_names_rows_whose_gains_all_vanish(
    gains: Any, scales: Any, named: bool
) -> None:
    from hnbf.core.filtering.policy import relative_degree_note

    note = relative_degree_note(np.asarray(gains, dtype=np.float64), scales)
    assert ("relative degree ≥ 2" in note) is named


@pytest.mark.filterwarnings("ignore::RuntimeWarning")  # numpy's overflow in ‖x − c‖²
@pytest.mark.parametrize("compiled", [True, False])
def test_a_nan_component_is_the_walks_and_a_nan_barrier_value_is_a_typed_error(
    compiled: bool,
) -> None:
    """A disk whose ‖x − c‖² and r² both overflow has w = ∞ − ∞ = NaN. Beside a disk the
    robot is inside, the plan (flat, compiled or not, and as a hybrid mode's composite)
    hands the NaN to the walk, which keeps the violated disk's row: the command moves, never
    u_nom as "unconstrained". A barrier whose value itself is NaN is a typed error."""
    inside, absurd = DiskBarrier([0.0, 0.0], 1.0), DiskBarrier([-1e160, 0.0], 1e200)
    x, u_nom = np.array([0.5, 0.0]), np.array([-1.0, 0.0])
    walk = (inside & absurd).almost_active(x, 0.0, 0.0)
    assert walk.value == pytest.approx(-0.75)
    with pytest.MonkeyPatch.context() as patch:
        if not compiled:
            patch.setenv("HNBF_JIT", "0")
        flat = SafetyFilter(SingleIntegrator(2), inside & absurd, alpha=1.0)
        hybrid = hnbf.HybridBarrier(0.0, dim=2)
        modes = SafetyFilter(SingleIntegrator(2), hybrid, alpha=1.0)
        alone = SafetyFilter(SingleIntegrator(2), absurd, alpha=1.0)
    far = DiskBarrier([5.0, 5.0], 0.1)
    hybrid.switch(0.0, inside & absurd)
    calls = [(flat, 0.0), (modes, 0.0), (modes, 0.5)]  # a mode: walked, then compiled
    calls.append((modes, 1.0))
    calls.append((modes, 1.5))  # the same children and a new one: a composite plan
    for safety, t in calls:
        if t == 1.0:
            hybrid.switch(1.0, inside & absurd & far)
        result = safety.filter(x, u_nom, t)
        assert result.status == "recovering"  # inside the disk: h = −0.75 < 0, not relaxed
        assert not result.relaxed
        assert result.h == walk.value
        assert result.active.leaves == walk.leaves
        np.testing.assert_allclose(result.u, [0.75, 0.0], atol=1e-12)  # 2x·u ≥ 0.75
    with pytest.raises(InvalidParameterError, match="barrier value is NaN"):
        alone.filter(x, u_nom)
