"""The flat kernels of :class:`~hnbf.core.barriers.plan.RowPlan`, compiled (numba).

A flat plan is one min or max, of one sign σ, over disks and points or over the pairs of
:class:`~hnbf.PairwiseSeparationBarrier` leaves, on the state itself (y = x). Its rows at
its own root are, for w_i = σ(‖x − c_i‖² − r_i²) or w_q = σ(‖x_{F_q} − x_{S_q}‖² − d_q²),

    h = min w (max w under a max),    I_ε = {i : w_i − h ≤ ε}  (h − w_i ≤ ε),

with the signed gradients 2σ(x − c_i), or 2σ(x_F − x_S) in the columns F_q and its negative
in S_q, of the kept rows only. :func:`disk_rows` and :func:`pair_rows` compute them in one
pass each, with every float operation of ``RowPlan._flat_values`` and ``RowPlan._flat_rows``
in the same order (‖δ‖² summed left to right, NumPy's order for a row of fewer than
:data:`MAX_WIDTH` squares), so both give the same rows bit for bit
(``tests/core/test_plan_jit.py``). They write into arrays the caller allocates (NumPy
allocates small arrays faster than numba returns them). A w that is not finite (NaN, or a
square that overflows) returns :data:`UNDECIDED`: the plan then runs its NumPy path, which
hands a NaN to the walk. Import this module only when :func:`hnbf._jit.enabled`.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from hnbf._jit import compile_kernel

__all__ = [
    "MAX_WIDTH", "SIGNATURE", "STATES", "UNDECIDED", "compiled_disk_rows", "compiled_pair_rows",
    "disk_rows", "pair_rows",
]  # fmt: skip

UNDECIDED = -1
"""The count a kernel returns when it leaves the call to the NumPy path."""

MAX_WIDTH = 8
"""Point dimensions p below which NumPy's ``add.reduce`` of p squares is a left-to-right sum
(from 8 on it sums pairwise): the kernels serve p < MAX_WIDTH only."""

# A caller's x: each layout (contiguous, strided), writable or not, so that one matches exactly.
STATES = tuple(
    f"Array(float64, 1, '{layout}', readonly={readonly})"
    for layout in "CA"
    for readonly in (False, True)
)
_OUTPUTS = "float64[::1], float64[:, ::1], int64[::1]"  # rows (K,), gradients (K, n), kept (K,)
SIGNATURE = tuple(
    # After x, ε and the outputs, the constants: a table, σ, and whether h is a min.
    f"Tuple((int64, float64))({x}, float64, {_OUTPUTS}, float64[:, ::1], float64, boolean)"
    for x in STATES
)
"""numba's type strings of :func:`disk_rows` and :func:`pair_rows`, one per kind of x."""


def _kept(values: Any, is_min: bool, eps: float, rows: Any, kept: Any) -> tuple[int, float]:
    """h and I_ε of the signed values w as ``RowPlan._flat_rows`` finds them: (k, h), k =
    :data:`UNDECIDED` for a w that is not finite; the kept indices and their w at the heads
    of ``kept`` and ``rows``."""
    count = values.shape[0]
    if count == 0:
        return UNDECIDED, 0.0
    low = high = values[0]
    for i in range(count):
        value = values[i]
        if not math.isfinite(value):
            return UNDECIDED, 0.0
        if value < low:  # the first of equal extremes, as Python's min and max
            low = value
        if value > high:
            high = value
    h = low if is_min else high
    every = high - low <= eps  # max w − min w ≤ ε: every row
    k = 0
    for i in range(count):
        value = values[i]
        if every or ((value - h <= eps) if is_min else (h - value <= eps)):
            kept[k] = i
            rows[k] = value
            k += 1
    return k, h


def disk_rows(
    x: Any, eps: float, rows: Any, gradients: Any, kept: Any, table: Any, sign: float,
    is_min: bool,
) -> tuple[int, float]:  # fmt: skip
    """The rows of w_i = σ(‖x − c_i‖² − r_i²), ``table`` (K, n + 1) holding (c_i, r_i²).

    Writes the kept w, their gradients 2σ(x − c_i) and their indices to the heads of
    ``rows`` (K,), ``gradients`` (K, n) and ``kept`` (K,).

    Returns:
        (k, h): k = :data:`UNDECIDED` (and the outputs unread) when a w is not finite.
    """
    count = table.shape[0]
    width = table.shape[1] - 1
    values = np.empty(count)
    for i in range(count):
        delta = x[0] - table[i, 0]
        squared = delta * delta
        for j in range(1, width):
            delta = x[j] - table[i, j]
            squared += delta * delta
        radius = table[i, width]
        values[i] = squared - radius if sign > 0.0 else radius - squared
    k, h = _kept(values, is_min, eps, rows, kept)
    scale = 2.0 * sign
    for row in range(k):
        i = kept[row]
        for j in range(width):
            gradients[row, j] = scale * (x[j] - table[i, j])
    return k, h


def pair_rows(
    x: Any, eps: float, rows: Any, gradients: Any, kept: Any, table: Any, sign: float,
    is_min: bool,
) -> tuple[int, float]:  # fmt: skip
    """The rows of w_q = σ(‖x_{F_q} − x_{S_q}‖² − d_q²), ``table`` (Q, 2p + 1) holding the
    state indices (F_q, S_q) of each pair's two points (as floats, exact) and d_q².

    Writes the kept w, their gradients (2σ(x_F − x_S) in the columns F_q, its negative in
    S_q, zeros elsewhere) and their indices to the heads of ``rows`` (Q,), ``gradients``
    (Q, n) and ``kept`` (Q,).

    Returns:
        (k, h): k = :data:`UNDECIDED` (and the outputs unread) when a w is not finite.
    """
    count = table.shape[0]
    width = table.shape[1] // 2
    values = np.empty(count)
    for q in range(count):
        delta = x[int(table[q, 0])] - x[int(table[q, width])]
        squared = delta * delta
        for j in range(1, width):
            delta = x[int(table[q, j])] - x[int(table[q, width + j])]
            squared += delta * delta
        distance = table[q, 2 * width]
        values[q] = squared - distance if sign > 0.0 else distance - squared
    k, h = _kept(values, is_min, eps, rows, kept)
    scale = 2.0 * sign
    for row in range(k):
        q = kept[row]
        gradients[row, :] = 0.0
        for j in range(width):
            first = int(table[q, j])
            second = int(table[q, width + j])
            scaled = scale * (x[first] - x[second])
            gradients[row, first] = scaled
            gradients[row, second] = -scaled
    return k, h


_kept = compile_kernel(_kept) or _kept


def compiled_disk_rows() -> Any:
    """:func:`disk_rows` compiled (None without numba)."""
    return compile_kernel(disk_rows, SIGNATURE)


def compiled_pair_rows() -> Any:
    """:func:`pair_rows` compiled (None without numba)."""
    return compile_kernel(pair_rows, SIGNATURE)
