"""Stage 1 of the relaxation by constraint generation (hnbf.core.filtering.relaxation)
against the same QP over every row."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hnbf import InfeasibleError, LidarSafetyFilter, SolverError
from hnbf.core.filtering import policy, relaxation
from hnbf.core.filtering.qp import SafetyQP


def _infeasible(rng: np.random.Generator, k: int, m: int) -> SafetyQP:
    """k rows G u ≤ h around a common direction (a robot inside d of a scanned wall: nearly
    parallel rows that cannot all hold within the bounds), and a few others."""
    direction = rng.normal(size=m)
    G = direction + 0.3 * rng.normal(size=(k, m))
    h = rng.uniform(-2.0, 0.5, k)
    P = np.diag(rng.uniform(0.5, 2.0, m))
    q = rng.normal(size=m)
    return SafetyQP(P, q, G, h, -np.ones(m), np.ones(m))


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**32 - 1), st.sampled_from([40, 120, 400]), st.sampled_from([2, 4]))
def test_generation_finds_the_full_stage_one(seed: int, k: int, m: int) -> None:
    rng = np.random.default_rng(seed)
    qp = _infeasible(rng, k, m)
    C, d = relaxation._bound_rows(qp.lb, qp.ub, m)
    weight = relaxation.RELAXATION_REGULARIZATION / 2.0
    grown, _ = relaxation._stage_one_by_generation(qp.P, qp.q, qp.G, qp.h, C, d, weight)
    full, _ = relaxation._stage_one(qp.P, qp.q, qp.G, qp.h, C, d, weight)
    assert grown is not None  # k > GENERATION_ROWS
    u, v = grown[:m], full[:m]
    # The least violation is unique: the same ‖s‖², the same command to the solver tolerance.
    violation_grown = np.maximum(qp.G @ u - qp.h, 0.0)
    violation_full = np.maximum(qp.G @ v - qp.h, 0.0)
    assert abs(violation_grown @ violation_grown - violation_full @ violation_full) <= 1e-6 * (
        1.0 + violation_full @ violation_full
    )
    np.testing.assert_allclose(u, v, atol=1e-4)
    # Within the bounds to the solver's tolerance, as the full stage 1 (solve_relaxed moves
    # the command into them before it sets the relaxation level).
    assert np.all(u >= qp.lb - 1e-6)
    assert np.all(u <= qp.ub + 1e-6)


def test_few_rows_take_the_full_problem() -> None:
    rng = np.random.default_rng(1)
    qp = _infeasible(rng, relaxation.GENERATION_ROWS, 2)
    C, d = relaxation._bound_rows(qp.lb, qp.ub, 2)
    assert relaxation._stage_one_by_generation(qp.P, qp.q, qp.G, qp.h, C, d, 1e-6)[0] is None


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 2**32 - 1))
def test_the_relaxed_command_is_that_of_the_full_stage_one(seed: int) -> None:
    rng = np.random.default_rng(seed)
    qp = _infeasible(rng, 200, 2)
    grown = relaxation.solve_relaxed(qp.problem(), "relax")
    limit = relaxation.GENERATION_ROWS
    try:
        relaxation.GENERATION_ROWS = 10**9  # every row in one QP, as before
        full = relaxation.solve_relaxed(qp.problem(), "relax")
    finally:
        relaxation.GENERATION_ROWS = limit
    np.testing.assert_allclose(grown.u, full.u, atol=1e-5)
    assert abs(grown.slack.sum() - full.slack.sum()) <= 1e-5 * (1.0 + full.slack.sum())


@settings(max_examples=60, deadline=None)
@given(
    st.integers(0, 2**32 - 1),
    st.sampled_from([3, 40, 400]),
    st.sampled_from([1, 2, 4, 8]),
    st.booleans(),
)
def test_newton_finds_the_qp_stage_one(seed: int, k: int, m: int, bounded: bool) -> None:
    # The slack-free projected Newton method against the m + k variable QP (Clarabel, then the
    # fallbacks): the same least violation and the same command.
    rng = np.random.default_rng(seed)
    qp = _infeasible(rng, k, m)
    lb, ub = (qp.lb, qp.ub) if bounded else (None, None)
    C, d = relaxation._bound_rows(lb, ub, m)
    weight = relaxation.RELAXATION_REGULARIZATION / 2.0
    newton = relaxation._stage_one_by_newton(qp.P, qp.q, qp.G, qp.h, lb, ub, weight)
    full, _ = relaxation._stage_one(qp.P, qp.q, qp.G, qp.h, C, d, weight)
    if newton is None:  # not converged (rare: test_newton_converges_on_almost_every_problem)
        # The stage that follows it in solve_relaxed answers instead: the same optimum.
        newton, _ = relaxation._stage_one_by_generation(qp.P, qp.q, qp.G, qp.h, C, d, weight)
        if newton is None:  # few rows: solve_relaxed takes the full problem, the reference
            assert k <= relaxation.GENERATION_ROWS
            return
    u, v = newton[:m], full[:m]
    found = np.maximum(qp.G @ u - qp.h, 0.0)
    expected = np.maximum(qp.G @ v - qp.h, 0.0)
    assert found @ found <= expected @ expected + 1e-7 * (1.0 + expected @ expected)
    # s* is unique (‖s‖² is strictly convex); u is pinned only by the 1e-6 regularisation,
    # which the interior-point method resolves to its tolerance, the Newton method exactly.
    np.testing.assert_allclose(found, expected, atol=1e-4 * (1.0 + float(expected.max())))
    if bounded:  # exactly within the bounds (a projection), unlike the interior-point answer
        assert np.all(u >= qp.lb)
        assert np.all(u <= qp.ub)


def test_newton_converges_on_almost_every_problem() -> None:
    """The projected Newton method solves stage 1 itself on at least 99 % of 241 drawn
    infeasible problems (3–400 rows, 1–8 inputs, with and without bounds), the rest going to
    the QP backends; among them the problem a random sweep found (seed 3966, 400 rows, 8
    bounded inputs), where the Newton path's line search stalls and the projected gradient
    step carries on."""
    weight = relaxation.RELAXATION_REGULARIZATION / 2.0
    cases = [(3966, 400, 8, True)] + [
        (seed, k, m, bounded)
        for seed in range(10)
        for k in (3, 40, 400)
        for m in (1, 2, 4, 8)
        for bounded in (True, False)
    ]
    solved = []
    for seed, k, m, bounded in cases:
        qp = _infeasible(np.random.default_rng(seed), k, m)
        lb, ub = (qp.lb, qp.ub) if bounded else (None, None)
        solved.append(
            relaxation._stage_one_by_newton(qp.P, qp.q, qp.G, qp.h, lb, ub, weight) is not None
        )
    assert solved[0]
    assert sum(solved) >= 0.99 * len(solved)  # 240 of 241 (237 before the gradient step)


def test_newton_leaves_a_non_finite_problem_to_the_backends() -> None:
    qp = _infeasible(np.random.default_rng(3), 40, 2)
    h = qp.h.copy()
    h[0] = np.inf
    assert relaxation._stage_one_by_newton(qp.P, qp.q, qp.G, h, None, None, 1e-6) is None


def _missed_infeasibility() -> tuple[LidarSafetyFilter, np.ndarray]:
    """A robot between two points that push it apart, plus a point on its NID point (∇h = 0,
    h = −d²): the dense method, under a weight that couples v and ω, steps 10⁹² m/s to meet
    the zero row and rounding then hides the contradiction (hypothesis found it)."""
    lidar = LidarSafetyFilter(
        0.05, 0.2, gamma=1.0, eps=0.05, weight=((2.0, 0.5), (0.1, 1.0)), on_infeasible="relax"
    )
    return lidar, np.array([[0.0, 0.0], [0.25, 0.0], [0.05, -5.74836526e-93]])


def test_an_infeasibility_the_dense_method_misses_is_the_policys() -> None:
    """Its refused command is not the method's failure: the relaxation proves the QP
    infeasible (a positive least violation), and on_infeasible decides."""
    lidar, points = _missed_infeasibility()
    result = lidar.filter(points, np.zeros(2))
    assert result.relaxed
    assert result.status == "recovering"  # h < 0: the relaxed command of a robot inside d
    assert np.isfinite(result.u).all()
    assert np.abs(result.u).max() < 1.0
    raising = LidarSafetyFilter(
        0.05, 0.2, gamma=1.0, eps=0.05, weight=((2.0, 0.5), (0.1, 1.0)), on_infeasible="raise"
    )
    with pytest.raises(InfeasibleError, match="infeasible"):
        raising.filter(points, np.zeros(2))


def test_a_refused_command_of_a_feasible_qp_still_raises() -> None:
    """The relaxation finds no violation: a refused command is the method's failure."""
    qp = SafetyQP(np.eye(2), np.zeros(2), np.array([[1.0, 0.0]]), np.array([1.0]), None, None)
    assert not policy.proven_infeasible(qp)

    class Wrong:
        """A solver that reports u = (5, 0), which violates u_1 ≤ 1, as found."""

        found = True
        x = np.array([5.0, 0.0])

        def solve(self, q: object, G: object, h: object, lb: object, ub: object) -> Wrong:
            return self

    with pytest.raises(SolverError, match="violates"):
        policy.solve_certified(qp, "dense", Wrong())  # type: ignore[arg-type]
    infeasible = SafetyQP(
        np.eye(2), np.zeros(2), np.array([[1.0, 0.0], [-1.0, 0.0]]), np.array([-1.0, -1.0]),
        None, None,
    )  # fmt: skip
    assert policy.proven_infeasible(infeasible)
    assert policy.solve_certified(infeasible, "dense", Wrong())[0] is None
