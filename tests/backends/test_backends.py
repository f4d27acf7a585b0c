"""Tests of the backend layer hnbf.backends: registry, checks, and every installed solver.

Each installed backend solves the same QPs as the exact ``"dense"`` solver: the local
LIDAR QP (14) with random points around the robot, and random strictly convex QPs, for
m ∈ {2, 3} inputs, k ∈ {1, 4, 16, 64, 360} rows, with and without input bounds.
"""

from __future__ import annotations

import importlib.util
import json
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest
from qpsolvers import Problem

from hnbf import backends
from hnbf.backends import _bridge, _registry
from hnbf.errors import BackendNotFound, HNBFError, SolverError

INSTALLED = backends.available()
ROWS = [1, 4, 16, 64, 360]
# Every package a backend needs, from the table itself, so a new backend is covered too
# (tests/test_import.py keeps the hand-written list for `import hnbf`).
SOLVER_PACKAGES = {"qpsolvers"} | {
    package for spec in backends.BACKENDS for package in spec.packages
}


def lidar_problem(rng: np.random.Generator, k: int, bounded: bool, l: float = 0.05) -> Problem:
    """QP (14): min ‖L⁻¹(u − u_nom)‖² s.t. 2(R(−θ)(s − m_i) + l e1)ᵀL⁻¹u ≥ −γ h_i³."""
    inverse_nid = np.diag([1.0, l])
    P = 2.0 * inverse_nid.T @ inverse_nid
    u_nom = np.array([rng.uniform(-0.3, 0.5), rng.uniform(-3.0, 3.0)])
    angle = rng.uniform(-np.pi, np.pi, k)
    distance = rng.uniform(0.27, 1.2, k)
    points = np.column_stack([distance * np.cos(angle), distance * np.sin(angle)])
    offset = -points + np.array([l, 0.0])
    barrier = np.sum(offset**2, axis=1) - 0.2**2
    G = -2.0 * offset @ inverse_nid
    h = 100.0 * barrier**3
    lb, ub = (np.array([-0.22, -2.84]), np.array([0.22, 2.84])) if bounded else (None, None)
    return Problem(P, -P @ u_nom, G, h, None, None, lb, ub)


def random_problem(rng: np.random.Generator, m: int, k: int, bounded: bool) -> Problem:
    """A strictly convex QP with a strictly feasible point ``x_f`` (so it is feasible)."""
    W = rng.normal(size=(m, m)) + 2.0 * np.eye(m)
    x_feasible = 0.3 * rng.normal(size=m)
    G = rng.normal(size=(k, m))
    h = G @ x_feasible + rng.uniform(0.0, 1.0, k)
    lb = ub = None
    if bounded:
        lb = x_feasible - rng.uniform(0.5, 2.0, m)
        ub = x_feasible + rng.uniform(0.5, 2.0, m)
    return Problem(2.0 * W.T @ W, 5.0 * rng.normal(size=m), G, h, None, None, lb, ub)


def problems(k: int, seed: int = 0) -> list[Problem]:
    rng = np.random.default_rng([k, seed])
    out = []
    for bounded in (False, True):
        for _ in range(2):
            out.append(lidar_problem(rng, k, bounded))
            out.extend(random_problem(rng, m, k, bounded) for m in (2, 3))
    return out


def infeasible_problem() -> Problem:
    G = np.array([[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0]])
    h = np.array([-1.0, -1.0, 5.0])  # x ≤ −1 and x ≥ 1
    return Problem(np.eye(2), np.array([1.0, 0.0]), G, h)


def assert_kkt(problem: Problem, solution: object, tol: float = 1e-8) -> None:
    """Stationarity P x + q + Gᵀz + z_box = 0, z ≥ 0, feasibility, complementarity."""
    x = solution.x  # type: ignore[attr-defined]
    z = solution.z  # type: ignore[attr-defined]
    z_box = solution.z_box  # type: ignore[attr-defined]
    if z_box is None or np.size(z_box) == 0:
        z_box = np.zeros_like(x)
    P, q, G, h, lb, ub = problem.P, problem.q, problem.G, problem.h, problem.lb, problem.ub
    scale = 1.0 + np.abs(q).max() + np.abs(P @ x).max()
    np.testing.assert_allclose(P @ x + q + G.T @ z + z_box, 0.0, atol=tol * scale)
    assert z.min() >= -tol
    slack = G @ x - h
    assert slack.max() <= tol * (1 + np.abs(h).max())
    assert np.abs(z * slack).max() <= tol * (1 + np.abs(z).max()) * (1 + np.abs(h).max())
    if lb is not None:
        assert np.all(x >= lb - tol)
        assert np.abs(np.minimum(z_box, 0.0) * (x - lb)).max() <= tol * scale
        assert np.abs(np.maximum(z_box, 0.0) * (ub - x)).max() <= tol * scale


# --- registry ----------------------------------------------------------------------------


def test_available_lists_dense_first_and_only_known_installed_backends() -> None:
    names = backends.available()
    assert names[0] == "dense"
    known = [spec.name for spec in backends.BACKENDS]
    assert names == [name for name in known if name in names]
    for spec in backends.BACKENDS[1:]:
        installed = all(importlib.util.find_spec(package) for package in spec.packages)
        assert (spec.name in names) == installed


def test_importing_backends_imports_no_solver() -> None:
    code = (
        "import json, sys, hnbf.backends as b; b.available(); "
        "print(json.dumps(sorted({m.split('.')[0] for m in sys.modules})))"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True
    ).stdout
    loaded = set(json.loads(out))
    assert not loaded & SOLVER_PACKAGES


def test_unknown_backend_raises_with_install_hint() -> None:
    problem = problems(4)[0]
    with pytest.raises(BackendNotFound) as caught:
        backends.solve(problem, "gurobi-ultra")
    message = str(caught.value)
    assert "'gurobi-ultra'" in message
    assert "dense" in message
    assert "pip install" in message
    assert isinstance(caught.value, LookupError)


def test_missing_backend_names_its_pip_command(monkeypatch: pytest.MonkeyPatch) -> None:
    # Pretend daqp is not installed: find_spec is the only thing the registry asks.
    real = _registry._findable
    monkeypatch.setattr(_registry, "_findable", lambda package: package != "daqp" and real(package))
    monkeypatch.setattr(_registry, "_loaded", {})
    assert "daqp" not in backends.available()
    with pytest.raises(BackendNotFound) as caught:
        backends.solve(problems(1)[0], "daqp")
    message = str(caught.value)
    assert "`pip install daqp`" in message
    assert 'pip install "hnbf[fast]"' in message
    assert "dense" in message


def test_auto_is_the_first_installed_exact_preference(monkeypatch: pytest.MonkeyPatch) -> None:
    expected = "daqp" if "daqp" in INSTALLED else "dense"
    assert backends.auto_backend() == expected
    problem = problems(16)[0]
    automatic = backends.solve(problem, "auto")
    np.testing.assert_allclose(automatic.x, backends.solve(problem, "dense").x, atol=1e-12)
    # Without daqp, "auto" is the always-installed dense solver.
    real = _registry._findable
    monkeypatch.setattr(_registry, "_findable", lambda package: package != "daqp" and real(package))
    monkeypatch.setattr(_registry, "_loaded", {})
    assert backends.auto_backend() == "dense"
    assert "iterations" in backends.solve(problem, "auto").extras  # the dense backend's


# --- every installed backend ---------------------------------------------------------------


@pytest.mark.parametrize("k", ROWS)
@pytest.mark.parametrize("backend", INSTALLED)
def test_backend_agrees_with_dense_and_satisfies_kkt(backend: str, k: int) -> None:
    for problem in problems(k):
        exact = backends.solve(problem, "dense")
        solution = backends.solve(problem, backend)
        assert solution.found
        assert exact.found
        scale = max(1.0, np.abs(exact.x).max())
        np.testing.assert_allclose(solution.x, exact.x, rtol=0, atol=1e-6 * scale)
        assert backends.residual(problem, solution.x) <= backends.CONSTRAINT_TOLERANCE
        assert_kkt(problem, solution)


@pytest.mark.parametrize("backend", INSTALLED)
def test_backend_reports_infeasible_problem_as_not_found(backend: str) -> None:
    solution = backends.solve(infeasible_problem(), backend)
    assert solution.found is False
    assert solution.x is None


@pytest.mark.parametrize("backend", INSTALLED)
def test_backend_handles_bounds_only_and_equalities(backend: str) -> None:
    P = np.diag([2.0, 1.0, 4.0])
    q = np.array([-4.0, 2.0, 1.0])
    bounds_only = Problem(P, q, lb=np.full(3, -0.5), ub=np.full(3, 0.5))
    solution = backends.solve(bounds_only, backend)
    np.testing.assert_allclose(solution.x, [0.5, -0.5, -0.25], atol=1e-7)
    with_equality = Problem(
        P,
        q,
        np.array([[1.0, 1.0, 1.0]]),
        np.array([0.3]),
        np.array([[1.0, -1.0, 0.0]]),
        np.zeros(1),
    )
    exact = backends.solve(with_equality, "dense")
    solution = backends.solve(with_equality, backend)
    np.testing.assert_allclose(solution.x, exact.x, atol=1e-7)
    np.testing.assert_allclose(solution.y, exact.y, atol=1e-6)


# --- the solution check ---------------------------------------------------------------------


def test_check_solution_accepts_exact_and_rejects_a_pushed_point() -> None:
    problem = lidar_problem(np.random.default_rng(3), 64, bounded=False)
    exact = backends.solve(problem, "dense")
    active = list(exact.extras["active"])
    assert active, "the test needs an active row"
    assert backends.check_solution(problem, exact.x) <= 1e-12
    assert backends.residual(problem, exact.x) <= 1e-12
    row = problem.G[active[0]]
    pushed = exact.x + 1e-3 * row / np.linalg.norm(row)  # out through the active row
    assert backends.residual(problem, pushed) > backends.CONSTRAINT_TOLERANCE
    with pytest.raises(SolverError) as caught:
        backends.check_solution(problem, pushed, backend="corrupted")
    assert caught.value.backend == "corrupted"
    assert caught.value.problem is problem
    assert any(f"G x <= h row {i} " in str(caught.value) for i in active)
    # A looser tolerance accepts the same point and reports its violation.
    violation = backends.check_solution(problem, pushed, tol=1.0)
    assert violation == pytest.approx(backends.residual(problem, pushed))


@pytest.mark.parametrize(
    ("x", "fragment"),
    [(None, "no solution"), ([0.0, np.nan], "non-finite"), ([0.0, 0.0, 0.0], "shape")],
)
def test_check_solution_rejects_unusable_points(x: object, fragment: str) -> None:
    with pytest.raises(SolverError, match=fragment):
        backends.check_solution(problems(1)[0], x)  # type: ignore[arg-type]


def test_check_covers_bounds_and_equalities() -> None:
    problem = Problem(
        np.eye(2),
        np.zeros(2),
        A=np.array([[1.0, 1.0]]),
        b=np.array([1.0]),
        lb=np.array([0.0, -np.inf]),
        ub=np.array([np.inf, 0.8]),
    )
    assert backends.residual(problem, [0.5, 0.5]) == 0.0
    assert backends.residual(problem, [0.6, 0.5]) == pytest.approx(0.1 / 1.1)
    assert backends.residual(problem, [-0.2, 1.2]) == pytest.approx(0.4)  # ub: 0.4 / 1
    assert backends.residual(problem, [0.1, 0.9]) == pytest.approx(0.1)
    assert backends.residual(problem, [np.inf, 0.0]) == np.inf


@pytest.mark.skipif("daqp" not in INSTALLED, reason="needs daqp")
def test_solve_refuses_a_violating_answer(monkeypatch: pytest.MonkeyPatch) -> None:
    # DAQP with a loose primal tolerance accepts a row violated by 0.05: a real solver
    # returning a real unsafe point, which solve() must refuse.
    from hnbf.backends import daqp_

    monkeypatch.setattr(daqp_, "SETTINGS", {"primal_tol": 0.1})
    problem = Problem(np.eye(2), np.array([-1.0, 0.0]), np.array([[1.0, 0.0]]), np.array([0.95]))
    with pytest.raises(SolverError) as caught:
        backends.solve(problem, "daqp")
    assert caught.value.backend == "daqp"
    assert caught.value.problem is problem


@pytest.mark.skipif("quadprog" not in INSTALLED, reason="needs quadprog")
def test_solver_exception_is_chained() -> None:
    indefinite = Problem(np.diag([1.0, -1.0]), np.zeros(2), np.eye(2), np.ones(2))
    with pytest.raises(SolverError) as caught:
        backends.solve(indefinite, "quadprog")
    assert caught.value.__cause__ is not None
    assert caught.value.backend == "quadprog"


def test_dense_rejects_an_indefinite_problem_with_its_own_error() -> None:
    indefinite = Problem(np.diag([1.0, -1.0]), np.zeros(2), np.eye(2), np.ones(2))
    with pytest.raises(HNBFError, match="positive definite"):
        backends.solve(indefinite, "dense")


def test_precondition_is_an_equivalent_problem() -> None:
    problem = lidar_problem(np.random.default_rng(7), 16, bounded=True)
    scaled, d, s, t = _bridge.precondition(problem)
    assert t.size == 0
    exact = backends.solve(problem, "dense")
    exact_scaled = backends.solve(scaled, "dense")
    np.testing.assert_allclose(exact_scaled.x * d, exact.x, atol=1e-12)
    np.testing.assert_allclose(exact_scaled.z * s, exact.z, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(exact_scaled.z_box / d, exact.z_box, rtol=1e-9, atol=1e-12)
    assert np.abs(scaled.G).max(axis=1).max() <= 1.0 + 1e-15


def test_csc_matrices_are_read_as_dense_by_dense_and_precondition() -> None:
    # problem.unpack_as_dense() densifies the CSC matrices qpsolvers.Problem takes (in
    # Fortran order, hence rounding-level differences in the products).
    from scipy import sparse

    rng = np.random.default_rng(3)
    dense_problem = random_problem(rng, 3, 12, bounded=True)
    # An equality through the inequality-only optimum keeps the QP feasible.
    through = backends.solve(dense_problem, "dense").x
    dense_problem.A = rng.normal(size=(1, 3))
    dense_problem.b = dense_problem.A @ through
    P, q, G, h, A, b, lb, ub = dense_problem.unpack()
    csc = Problem(sparse.csc_matrix(P), q, sparse.csc_matrix(G), h, sparse.csc_matrix(A), b, lb, ub)
    exact = backends.solve(dense_problem, "dense")
    from_csc = backends.solve(csc, "dense")
    assert exact.found
    np.testing.assert_allclose(from_csc.x, exact.x, rtol=0.0, atol=1e-12)
    np.testing.assert_allclose(from_csc.z, exact.z, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(from_csc.y, exact.y, rtol=1e-9, atol=1e-12)
    for left, right in zip(
        _bridge.precondition(csc), _bridge.precondition(dense_problem), strict=True
    ):
        if isinstance(left, Problem):
            for a, b_ in zip(left.unpack(), right.unpack(), strict=True):
                assert isinstance(a, np.ndarray)
                np.testing.assert_array_equal(a, b_)
        else:
            np.testing.assert_array_equal(left, right)


def test_precondition_refuses_rows_without_right_hand_sides() -> None:
    from qpsolvers import ProblemError

    problem = Problem(np.eye(2), np.zeros(2), np.eye(2), None)
    with pytest.raises(ProblemError):
        _bridge.precondition(problem)


def test_backend_spec_rows_take_keyword_arguments_only() -> None:
    with pytest.raises(TypeError):
        backends.BackendSpec("x", "m", (), "x", None, True, None)  # type: ignore[misc]
    spec = backends.BackendSpec(
        name="x", module="m", packages=(), pip="x", extra=None, exact=True, solver=None
    )
    assert spec.name == "x"
    assert spec.solver is None


@pytest.mark.skipif("osqp" not in backends.available(), reason="osqp is not installed")
def test_osqp_writes_nothing_to_standard_output(capfd: pytest.CaptureFixture[str]) -> None:
    # OSQP's C library prints "Polishing not needed" even with verbose=False.
    rng = np.random.default_rng(0)
    for _ in range(10):
        rows = rng.normal(size=(10, 2))
        problem = Problem(2.0 * np.eye(2), rng.normal(size=2), rows, rng.normal(size=10) + 3.0)
        assert backends.solve(problem, "osqp").found
    assert capfd.readouterr().out == ""


@pytest.mark.skipif("osqp" not in backends.available(), reason="osqp is not installed")
def test_osqp_from_several_threads_leaves_standard_output_as_it_was() -> None:
    # Unlocked, two threads swapping sys.stdout restore each other's null file, which
    # leaves sys.stdout pointing at a closed file once both are done.
    rng = np.random.default_rng(1)
    problems = [
        Problem(2.0 * np.eye(2), rng.normal(size=2), rng.normal(size=(10, 2)), np.full(10, 3.0))
        for _ in range(50)
    ]
    before = sys.stdout
    with ThreadPoolExecutor(max_workers=4) as pool:
        found = list(pool.map(lambda problem: backends.solve(problem, "osqp").found, problems))
    assert all(found)
    assert sys.stdout is before
    assert not sys.stdout.closed
