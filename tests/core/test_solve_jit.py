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

from hnbf import DiskBarrier, FilterResult, SafetyFilter, all_of, any_of
from hnbf import _jit as jit
from hnbf.backends.planar_qp import PlanarQP
from hnbf.core.class_k import cubic, linear
from hnbf.core.filtering.qp import SafetyQP
from hnbf.core.filtering.solve import planar_solver, solve
from hnbf.core.synthesis import AlphaArgument
from hnbf.core.systems import SingleIntegrator
from random_qps import random_planar_qp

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
    P, q, G, h, lb, ub = random_planar_qp(seed, rows, duplicated=False)
    if infeasible and rows > 1:  # G u ≤ h and −G u ≤ −h − 1: no u
        G[1], h[1] = -G[0], -h[0] - 1.0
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


def same_result(got: FilterResult, want: FilterResult) -> None:
    """Every field a user reads, bit for bit (solve_time apart)."""
    assert bits(got.u) == bits(want.u)
    assert bits(got.h) == bits(want.h)
    assert bits(got.residual) == bits(want.residual)
    assert bits(got.slack) == bits(want.slack)
    assert (got.status, got.backend, got.detail) == (want.status, want.backend, want.detail)
    assert bits(got.u_nominal) == bits(want.u_nominal)
    mine, theirs = got.active, want.active
    assert len(mine) == len(theirs)
    for name in ("values", "gradients", "time_derivatives"):
        assert getattr(mine, name).shape == getattr(theirs, name).shape
        assert bits(getattr(mine, name)) == bits(getattr(theirs, name))
    assert mine.leaves == theirs.leaves


@needs_numba
@settings(max_examples=200, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    disks=st.integers(1, 14),
    eps=st.sampled_from([0.0, 0.05, 0.5, 1e6]),
    argument=st.sampled_from(["composite", "component"]),
    bounded=st.booleans(),
    weighted=st.booleans(),
    negated=st.booleans(),
)
def test_the_one_call_step_gives_the_pipelines_result(
    seed: int,
    disks: int,
    eps: float,
    argument: AlphaArgument,
    bounded: bool,
    weighted: bool,
    negated: bool,
) -> None:
    """SafetyFilter's one compiled call (disks, ẋ = u, linear α) against its stages."""
    rng = np.random.default_rng(seed)
    leaves = [
        DiskBarrier(rng.uniform(-2.0, 2.0, 2), float(rng.uniform(0.1, 0.6))) for _ in range(disks)
    ]
    barrier = all_of(leaves) if disks > 1 else leaves[0]
    if negated:  # ¬(∨ of ¬disks) = ∧ of disks; a max of negated disks is another kernel sign
        barrier = ~any_of([~leaf for leaf in leaves]) if disks > 1 else barrier
    arguments = {
        "alpha": linear(float(rng.uniform(0.2, 5.0))),
        "eps": eps,
        "alpha_argument": argument,
        "weight": np.array([[1.0, 0.3], [0.0, 2.0]]) if weighted else None,
        "input_bounds": ([-0.8, -0.6], [0.7, 0.9]) if bounded else None,
        "on_infeasible": "relax",
    }
    fused = SafetyFilter(SingleIntegrator(2), barrier, **arguments)  # type: ignore[arg-type]
    staged = SafetyFilter(SingleIntegrator(2), barrier, **arguments)  # type: ignore[arg-type]
    if fused.plan is not None and fused.plan.flat_kernel is not None:
        assert fused._step is not None
    staged._step = None
    for _ in range(20):
        x = rng.uniform(-2.5, 2.5, 2)
        u_nom = rng.uniform(-3.0, 3.0, 2)
        same_result(fused.filter(x, u_nom), staged.filter(x, u_nom))


@needs_numba
def test_the_step_is_left_when_alpha_or_its_argument_changes() -> None:
    barrier = all_of([DiskBarrier([1.0, 0.0], 0.3), DiskBarrier([-0.6, 0.8], 0.4)])
    safety = SafetyFilter(SingleIntegrator(2), barrier, alpha=linear(1.0), eps=1e6)
    assert safety._step is not None
    x, u_nom = np.array([0.2, 0.1]), np.array([1.0, 0.2])
    before = safety.filter(x, u_nom)
    safety.alpha = linear(3.0)
    changed = safety.filter(x, u_nom)
    reference = SafetyFilter(SingleIntegrator(2), barrier, alpha=linear(3.0), eps=1e6)
    reference._step = None
    same_result(changed, reference.filter(x, u_nom))
    assert bits(changed.u) != bits(before.u)
    assert SafetyFilter(SingleIntegrator(2), barrier, alpha=cubic(1.0))._step is None
