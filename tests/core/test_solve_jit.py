"""The solve stage's compiled planar step (solve_jit) against PlanarQP and SafetyQP.accept.

``solve(qp, backend, direct, planar)`` runs the planar method and the acceptance residual in
one compiled call; it must give the command and the residual of ``solve(qp, backend,
direct)`` bit for bit, and hand every QP that the planar method gives up to the dense method.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hnbf import DiskBarrier, SafetyFilter, all_of
from hnbf import _jit as jit
from hnbf.backends.planar_qp import PlanarQP
from hnbf.core.class_k import linear
from hnbf.core.filtering.qp import SafetyQP
from hnbf.core.filtering.solve import planar_solver, solve
from hnbf.core.systems import SingleIntegrator

needs_numba = pytest.mark.skipif(not jit.enabled(), reason="the compiled step needs numba")


def bits(value: object) -> bytes:
    return np.asarray(value).tobytes()


@needs_numba
@settings(max_examples=300, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    rows=st.integers(1, 12),
    bounded=st.booleans(),
    infeasible=st.booleans(),
)
def test_the_compiled_step_gives_the_planar_qps_command_and_residual(
    seed: int, rows: int, bounded: bool, infeasible: bool
) -> None:
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(2, 2))
    P = A @ A.T + 0.05 * np.eye(2)
    q = rng.normal(size=2) * 3.0
    G = rng.normal(size=(rows, 2))
    h = rng.normal(size=rows) + (-3.0 if infeasible else 0.5)
    if infeasible and rows > 1:  # G u ≤ h and −G u ≤ −h − 1: no u
        G[1], h[1] = -G[0], -h[0] - 1.0
    lb, ub = (-np.abs(rng.normal(size=2)) - 0.1, np.abs(rng.normal(size=2)) + 0.1)
    direct = PlanarQP(P)
    planar = planar_solver(direct)
    assert planar is direct

    def qp() -> SafetyQP:
        return SafetyQP(P, q, G, h, lb if bounded else None, ub if bounded else None)

    reference, fused = qp(), qp()
    want, _ = solve(reference, "planar", direct)
    got, _ = solve(fused, "planar", direct, planar)
    assert (got is None) == (want is None)
    if want is None or got is None:
        return
    assert bits(got) == bits(want)
    assert bits(fused.residual(got)) == bits(reference.residual(want))
    assert bits(fused.residual(got)) == bits(qp().residual(got))  # not only the kept one


def test_no_planar_step_without_numba_or_for_other_solvers(monkeypatch: pytest.MonkeyPatch) -> None:
    from hnbf.backends.dense_ import DenseQP

    assert planar_solver(DenseQP(2.0 * np.eye(2))) is None
    assert planar_solver(None) is None
    monkeypatch.setenv(jit.DISABLE_VARIABLE, "0")
    assert planar_solver(PlanarQP(2.0 * np.eye(2))) is None


@needs_numba
def test_read_only_bounds_keep_the_planar_qps_path_and_its_command() -> None:
    """Bounds the kernel cannot take as they are (read-only) go through PlanarQP.solve's
    copies; writable ones through the compiled step: the same commands, bit for bit."""
    barrier = all_of([DiskBarrier([1.0, 0.0], 0.3), DiskBarrier([0.0, 1.0], 0.4)])

    def bounded(writable: bool) -> SafetyFilter:
        lower, upper = np.array([-0.5, -0.5]), np.array([0.5, 0.5])
        lower.setflags(write=writable)
        upper.setflags(write=writable)
        return SafetyFilter(
            SingleIntegrator(2), barrier, alpha=linear(1.0), eps=1e6, input_bounds=(lower, upper)
        )

    fused, copied = bounded(True), bounded(False)
    assert fused._planar is not None
    assert copied._planar is None
    rng = np.random.default_rng(3)
    for _ in range(100):
        x, u_nom = rng.uniform(-2.0, 2.0, 2), rng.uniform(-2.0, 2.0, 2)
        got, want = fused.filter(x, u_nom), copied.filter(x, u_nom)
        assert bits(got.u) == bits(want.u)
        assert bits(got.residual) == bits(want.residual)
        assert (got.status, got.detail) == (want.status, want.detail)
