"""SafetyFilter's NumPy path of the common case (``_plain_step``) against its stages.

Disks and points on x, ẋ = u, α(h) = γh and a raw-array solver other than the compiled planar
method (DAQP, the dense kernels): the flat kernel's rows and one solve must give the result of
the stages (rows → QP → solve → policy → result) bit for bit, with and without numba.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from test_solve_jit import same_result

from hnbf import DiskBarrier, PointSetBarrier, SafetyFilter, all_of, any_of
from hnbf.core.class_k import cubic, linear
from hnbf.core.filtering.solve import installed
from hnbf.core.synthesis import AlphaArgument
from hnbf.core.systems import SingleIntegrator
from hnbf.errors import InfeasibleError, InvalidParameterError

BACKENDS = ["dense", *(["daqp"] if installed("daqp") else [])]


@settings(max_examples=150, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    disks=st.integers(1, 40),
    dim=st.sampled_from([2, 3]),
    eps=st.sampled_from([0.0, 0.05, 0.5, 1e6]),
    argument=st.sampled_from(["composite", "component"]),
    bounded=st.booleans(),
    negated=st.booleans(),
    points=st.booleans(),
    backend=st.sampled_from(BACKENDS),
)
def test_the_plain_step_gives_the_stages_result(
    seed: int,
    disks: int,
    dim: int,
    eps: float,
    argument: AlphaArgument,
    bounded: bool,
    negated: bool,
    points: bool,
    backend: str,
) -> None:
    rng = np.random.default_rng(seed)
    centers = rng.uniform(-2.0, 2.0, (disks, dim))
    radii = rng.uniform(0.1, 0.6, disks)
    leaves = [DiskBarrier(c, float(r)) for c, r in zip(centers, radii, strict=True)]
    if points:  # one point set and a disk: the same flat kernel
        barrier = PointSetBarrier(centers, 0.3) & DiskBarrier(np.full(dim, 3.0), 0.5)
    elif negated and disks > 1:  # ¬(∨ of ¬disks): a max of negated disks, under a sign
        barrier = ~any_of([~leaf for leaf in leaves])
    else:
        barrier = all_of(leaves) if disks > 1 else leaves[0]
    arguments = {
        "alpha": linear(1.0 if rng.uniform() < 0.5 else float(rng.uniform(0.2, 5.0))),
        "eps": eps,
        "alpha_argument": argument,
        "input_bounds": ([-0.8] * dim, [0.7] * dim) if bounded else None,
        "on_infeasible": "relax",
        "backend": backend,
    }
    plain = SafetyFilter(SingleIntegrator(dim), barrier, **arguments)  # type: ignore[arg-type]
    staged = SafetyFilter(SingleIntegrator(dim), barrier, **arguments)  # type: ignore[arg-type]
    if plain.plan is not None and plain.plan.flat_kernel is not None:
        assert plain._plain is not None
    staged._plain = None
    for _ in range(20):
        x = rng.uniform(-2.5, 2.5, dim)
        u_nom = rng.uniform(-3.0, 3.0, dim)
        want = staged.filter(x, u_nom)
        same_result(plain.filter(x, u_nom), want)
        if plain._plain is not None:  # the step itself, where it decides (None: the stages)
            got = plain._plain_rows(plain._plain, x, u_nom, x, 0.0)
            assert got is not None
            if got is not None:
                same_result(got, want)


@pytest.mark.parametrize("backend", BACKENDS)
def test_the_plain_step_is_left_for_other_alphas_and_states_it_cannot_take(backend: str) -> None:
    barrier = all_of([DiskBarrier([1.0, 0.0], 0.3), DiskBarrier([-0.6, 0.8], 1e10)])
    safety = SafetyFilter(SingleIntegrator(2), barrier, alpha=linear(1e300), backend=backend)
    assert safety._plain is not None
    staged = SafetyFilter(SingleIntegrator(2), barrier, alpha=linear(1e300), backend=backend)
    staged._plain = None
    x, u_nom = np.array([0.2, 0.1]), np.array([1.0, 0.2])
    assert (
        safety._plain_rows(safety._plain, x, u_nom, x, 0.0) is None
    )  # γ h_i overflows: the stages
    with pytest.raises(InvalidParameterError, match="not finite"):
        safety.filter(x, u_nom)
    with pytest.raises(InvalidParameterError, match="not finite"):
        staged.filter(x, u_nom)
    safety.alpha = linear(3.0)
    reference = SafetyFilter(SingleIntegrator(2), barrier, alpha=linear(3.0), backend=backend)
    reference._plain = None
    same_result(safety.filter(x, u_nom), reference.filter(x, u_nom))
    assert SafetyFilter(SingleIntegrator(2), barrier, alpha=cubic(1.0))._plain is None


@pytest.mark.parametrize("backend", BACKENDS)
def test_an_infeasible_qp_raises_the_stages_error(backend: str) -> None:
    barrier = all_of([DiskBarrier([1.0, 0.0], 0.5), DiskBarrier([-1.0, 0.0], 0.5)])
    arguments = {
        "alpha": linear(1.0),
        "input_bounds": ([-0.1, -0.1], [0.1, 0.1]),
        "backend": backend,
    }
    plain = SafetyFilter(SingleIntegrator(2), barrier, **arguments)  # type: ignore[arg-type]
    staged = SafetyFilter(SingleIntegrator(2), barrier, **arguments)  # type: ignore[arg-type]
    assert plain._plain is not None
    staged._plain = None
    x, u_nom = [0.6, 0.0], np.zeros(2)  # inside a disk: h < 0 asks for more than the bounds give
    with pytest.raises(InfeasibleError) as got:
        plain.filter(x, u_nom, 2.0)
    with pytest.raises(InfeasibleError) as want:
        staged.filter(x, u_nom, 2.0)
    assert str(got.value) == str(want.value)
    assert "x = [0.6 0. ]" in str(got.value)
