"""The compiled flat kernels of a row plan (hnbf.core.barriers.plan_jit) against NumPy's.

A flat plan (one ∧ or ∨ of disks and points, or of pairs, of one sign, on x itself) claims the
same (h, rows, gradients, ∂h/∂t, kept) from its compiled kernel as from its NumPy path, bit
for bit, with the same dtypes, shapes and flags, and to leave every state with a value that
is not finite to the NumPy path. Each test builds the same plan twice: compiled, and with
``HNBF_JIT=0``.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hnbf import (
    Barrier,
    DiskBarrier,
    PairwiseSeparationBarrier,
    PointSetBarrier,
    all_of,
    any_of,
)
from hnbf.core.barriers import MappedBarrier, OffsetPointMap
from hnbf.core.barriers.plan import RowPlan, compile_plan

pytest.importorskip("numba", reason="the compiled kernels need numba (the fast extra)")

from hnbf import _jit

if not _jit.enabled():
    pytest.skip(
        "the compiled kernels need numba (the fast extra) and HNBF_JIT not set to 0",
        allow_module_level=True,
    )

from hnbf.core.barriers import plan_jit

seeds = st.integers(0, 2**32 - 1)
# Margins: none, rounding-sized, ordinary, and one that keeps every row.
margins = st.sampled_from([0.0, 1e-12, 1e-3, 0.5, 2.0, 1e300])
# State scales: near every centre, ordinary, far away (every row still finite).
scales = st.sampled_from([1e-6, 0.3, 1.0, 5.0, 1e6])


def compiled_kernel(plan: RowPlan) -> Any:
    """The plan's flat kernel compiled, (kernel, shape, arguments), or None."""
    return None if plan._kernel is None else plan._kernel.compiled


def plans(barrier: Barrier) -> tuple[RowPlan, RowPlan]:
    """(the plan with its compiled kernel, the same plan on the NumPy path)."""
    with pytest.MonkeyPatch.context() as patch:
        patch.setenv("HNBF_JIT", "1")
        compiled = compile_plan(barrier)
        patch.setenv("HNBF_JIT", "0")
        reference = compile_plan(barrier)
    assert compiled is not None
    assert reference is not None
    assert compiled_kernel(reference) is None
    return compiled, reference


def bits(value: Any) -> bytes:
    """The bytes of a float or an array: equal bytes are equal floats, signed zeros apart."""
    return np.asarray(value).tobytes()


def assert_same(compiled: RowPlan, reference: RowPlan, x: np.ndarray, eps: float) -> None:
    """Both plans give the same rows at x, bit for bit, with the same types and flags."""
    got = compiled.evaluate(x, 0.0, eps)
    want = reference.evaluate(x, 0.0, eps)
    assert type(got[0]) is float
    assert bits(got[0]) == bits(want[0])
    for mine, theirs in zip(got[1:], want[1:], strict=True):
        assert mine.dtype == theirs.dtype
        assert mine.shape == theirs.shape
        assert np.array_equal(mine, theirs, equal_nan=True)
        assert bits(mine) == bits(theirs)
        assert mine.flags.c_contiguous == theirs.flags.c_contiguous
        assert mine.flags.writeable == theirs.flags.writeable
    # Every row kept: the shared index and ∂h/∂t arrays, as on the NumPy path.
    assert (got[4] is compiled._every) == (want[4] is reference._every)
    assert (got[3] is compiled._still) == (want[3] is reference._still)


def disk_tree(rng: np.random.Generator, dim: int, kind: str) -> Barrier:
    """A flat tree of disks (and, under ∧ or ¬∧, point sets) in R^dim."""
    count = int(rng.integers(2, 40))  # (∧ or ∨ of one leaf is the leaf)
    leaves: list[Barrier] = [
        DiskBarrier(rng.normal(size=dim), float(rng.uniform(0.0, 1.0))) for _ in range(count)
    ]
    if kind in ("all", "not all"):
        for _ in range(int(rng.integers(0, 3))):
            size = int(rng.integers(1, 6))
            leaves.append(PointSetBarrier(rng.normal(size=(size, dim)), float(rng.uniform(0, 1))))
    tree = all_of(leaves) if kind in ("all", "not all") else any_of(leaves)
    return ~tree if kind.startswith("not") else tree


def pair_tree(rng: np.random.Generator, point_dim: int, negated: bool) -> Barrier:
    """One or two pairwise separations of point dimension p, on shuffled state columns."""
    robots = int(rng.integers(2, 7))
    dim = robots * point_dim + int(rng.integers(0, 3))  # columns no pair reads
    leaves: list[Barrier] = []
    for _ in range(int(rng.integers(1, 3))):
        columns = rng.permutation(dim)[: robots * point_dim].reshape(robots, point_dim)
        size = robots * (robots - 1) // 2
        distances = rng.uniform(0.0, 1.0, size)
        leaves.append(PairwiseSeparationBarrier(columns, distances, dim=dim))
    tree = leaves[0] if len(leaves) == 1 else all_of(leaves)
    return ~tree if negated else tree


def state(rng: np.random.Generator, plan: RowPlan, scale: float) -> np.ndarray:
    """A random state of the plan's dimension, entries of about ``scale``."""
    return rng.normal(size=plan.dim) * scale


# A flat tree: disks (and points) in R^1 … R^7 under ∧, ∨, ¬∧, ¬∨, or pairs of p = 1 … 4.
trees = st.one_of(
    st.tuples(st.just("disks"), st.integers(1, 7),
              st.sampled_from(["all", "any", "not all", "not any"])),
    st.tuples(st.just("pairs"), st.integers(1, 4), st.sampled_from(["pairs", "not pairs"])),
)  # fmt: skip


@settings(max_examples=300, deadline=None)
@given(seeds, trees, scales, margins)
def test_flat_kernels_give_the_numpy_rows(
    seed: int, tree: tuple[str, int, str], scale: float, eps: float
) -> None:
    rng = np.random.default_rng(seed)
    leaves, width, kind = tree
    barrier = (
        disk_tree(rng, width, kind)
        if leaves == "disks"
        else pair_tree(rng, width, kind.startswith("not"))
    )
    compiled, reference = plans(barrier)
    assert compiled_kernel(compiled) is not None
    for _ in range(3):
        assert_same(compiled, reference, state(rng, compiled, scale), eps)


@pytest.mark.parametrize("tree", ["disks", "pairs"])
def test_ties_and_every_row_kept(tree: str) -> None:
    """Equal values (a symmetric layout) and a margin that keeps all or just the ties."""
    if tree == "disks":
        barrier: Barrier = all_of(DiskBarrier(c, 0.5) for c in ([1.0, 0.0], [-1.0, 0.0], [0, 3.0]))
        x = np.zeros(2)
    else:
        barrier = PairwiseSeparationBarrier(3, 0.25)
        x = np.array([0.0, 0.0, 1.0, 0.0, 0.5, math.sqrt(3.0) / 2.0])
    compiled, reference = plans(barrier)
    for eps in (0.0, 1e-15, 1.0, 100.0):
        assert_same(compiled, reference, x, eps)


@pytest.mark.parametrize("tree", ["disks", "pairs"])
def test_read_only_and_strided_states(tree: str) -> None:
    rng = np.random.default_rng(4)
    barrier = disk_tree(rng, 3, "all") if tree == "disks" else pair_tree(rng, 2, False)
    compiled, reference = plans(barrier)
    x = rng.normal(size=2 * compiled.dim)
    strided = x[::2]
    frozen = x[: compiled.dim].copy()
    frozen.setflags(write=False)
    for y in (strided, frozen, np.ascontiguousarray(strided)):
        assert_same(compiled, reference, y, 0.3)


@pytest.mark.filterwarnings("ignore::RuntimeWarning")  # the NumPy path's overflow
@pytest.mark.parametrize("tree", ["disks", "pairs"])
@pytest.mark.parametrize("bad", [math.nan, 1e200])
def test_a_value_that_is_not_finite_goes_to_the_numpy_path(tree: str, bad: float) -> None:
    """NaN in x (walked by the NumPy path), or a square that overflows (w = +∞)."""
    rng = np.random.default_rng(5)
    barrier = disk_tree(rng, 2, "all") if tree == "disks" else pair_tree(rng, 2, True)
    compiled, reference = plans(barrier)
    x = rng.normal(size=compiled.dim)
    pairs = None if compiled._kernel is None else compiled._kernel.pairs
    x[0 if pairs is None else pairs.first[0, 0]] = bad  # a column read
    kernel, shape, arguments = compiled_kernel(compiled)
    outputs = np.empty(shape[0]), np.empty(shape), np.empty(shape[0], dtype=np.intp)
    assert kernel(x, 0.5, *outputs, *arguments)[0] == plan_jit.UNDECIDED
    for eps in (0.0, 0.5):
        assert_same(compiled, reference, x, eps)


@pytest.mark.filterwarnings("ignore::RuntimeWarning")
def test_a_radius_whose_square_overflows_goes_to_the_numpy_path() -> None:
    """r² = +∞: every w is −∞ or NaN; the kernel leaves it to NumPy (and the walk)."""
    compiled, reference = plans(all_of([DiskBarrier([0.0, 0.0], 1e200), DiskBarrier([3, 0], 1)]))
    assert_same(compiled, reference, np.array([0.5, 0.0]), 0.1)
    assert_same(compiled, reference, np.array([1e200, 0.0]), 0.1)


@settings(max_examples=40, deadline=None)
@given(seeds, st.booleans(), margins)
def test_the_python_kernels_are_the_compiled_ones(seed: int, pairs: bool, eps: float) -> None:
    rng = np.random.default_rng(seed)
    barrier = pair_tree(rng, 3, False) if pairs else disk_tree(rng, 4, "not all")
    compiled, _ = plans(barrier)
    kernel: Any
    kernel, shape, arguments = compiled_kernel(compiled)
    x = state(rng, compiled, 1.0)
    results = []
    from hnbf.core.barriers import plan_jit

    for function in (kernel, kernel.py_func):
        outputs = np.empty(shape[0]), np.empty(shape), np.empty(shape[0], dtype=np.intp)
        with pytest.MonkeyPatch.context() as python:  # its helper uncompiled too
            if function is kernel.py_func:
                python.setattr(plan_jit, "_kept", plan_jit._kept.py_func)
            k, h = function(x, eps, *outputs, *arguments)
        assert k >= 0
        results.append((k, h, *(output[:k] for output in outputs)))
    compiled_k, compiled_h, *compiled_rows = results[0]
    python_k, python_h, *python_rows = results[1]
    assert compiled_k == python_k
    assert bits(compiled_h) == bits(python_h)
    for mine, theirs in zip(compiled_rows, python_rows, strict=True):
        assert bits(mine) == bits(theirs)


def test_what_is_not_compiled() -> None:
    """Points of p ≥ 8 (NumPy sums them pairwise), a map, or HNBF_JIT=0: the NumPy path."""
    rng = np.random.default_rng(6)
    wide = all_of(DiskBarrier(rng.normal(size=8), 1.0) for _ in range(3))
    mapped = MappedBarrier(all_of([DiskBarrier([0.0, 0.0], 0.5)]), OffsetPointMap(0.2))
    for barrier in (wide, mapped):
        compiled, reference = plans(barrier)
        assert compiled_kernel(compiled) is None
        x = rng.normal(size=compiled.dim)
        assert_same(compiled, reference, x, 0.5)
    narrow, _ = plans(all_of(DiskBarrier(rng.normal(size=7), 1.0) for _ in range(3)))
    assert compiled_kernel(narrow) is not None
