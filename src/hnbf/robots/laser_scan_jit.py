"""Compiled passes over a scan's beams (numba, the ``fast`` extra).

:func:`classify` gives what :meth:`LaserScan._compute_classes
<hnbf.robots.laser_scan.LaserScan>` starts with in NumPy: the in-range mask range_min ≤ r_k <
range_max(1 − 2⁻²²), the +inf mask and their counts, in one pass over the ranges and without
a temporary array. :func:`points` gives :meth:`LaserScan.points
<hnbf.robots.laser_scan.LaserScan.points>` without the three gathers. Booleans and counts
are exact and every float operation is NumPy's, in the same order, so both paths give the
same results bit for bit (``tests/robots/test_laser_scan_jit.py``). Import this module only
when :func:`hnbf._jit.enabled`.
"""

from __future__ import annotations

import math
from typing import Any

from hnbf._jit import compile_kernel

__all__ = [
    "CLASSIFY_SIGNATURE",
    "POINTS_SIGNATURE",
    "classify",
    "compiled_classify",
    "compiled_points",
    "compiled_scan_classify",
    "points",
]

CLASSIFY_SIGNATURE = tuple(
    f"UniTuple(int64, 2)({ranges}, float64, float64, boolean[:, ::1])"
    # A scan's read-only ranges, or a caller's array.
    for ranges in ("Array(float64, 1, 'C', readonly=True)", "float64[::1]")
)


_READ_ONLY = "Array(float64, 1, 'C', readonly=True)"
POINTS_SIGNATURE = (
    # The scan's obstacle ranges and mask, the cached direction tables (all read-only).
    f"void({_READ_ONLY}, Array(boolean, 1, 'C', readonly=True), {_READ_ONLY}, {_READ_ONLY}, "
    "float64, float64, float64[:, ::1])"
)


def classify(ranges: Any, range_min: float, max_low: float, masks: Any) -> tuple[int, int]:
    """Write the (2, N) ``masks``: row 0 in range, range_min ≤ r_k < ``max_low`` [m]; row 1
    +inf, r_k = +∞.

    NaN compares False, so row 0 holds neither NaN nor ±inf, as in NumPy.

    Returns:
        (the number of in-range beams, the number of +inf beams).
    """
    n_in = 0
    n_positive_inf = 0
    for k in range(ranges.shape[0]):
        r = ranges[k]
        inside = r >= range_min and r < max_low
        infinite = r == math.inf
        masks[0, k] = inside
        masks[1, k] = infinite
        n_in += inside
        n_positive_inf += infinite
    return n_in, n_positive_inf


def points(ranges: Any, obstacle: Any, cos: Any, sin: Any, x: float, y: float, out: Any) -> None:
    """Write z_j = (x + r_k cos, y + r_k sin) [m] of the j-th obstacle beam k into ``out``.

    As :meth:`LaserScan.points <hnbf.robots.laser_scan.LaserScan.points>` in NumPy: the
    product, then the offset only when it is not 0 (−0.0 + 0.0 would turn a sign bit).
    """
    j = 0
    for k in range(ranges.shape[0]):
        if obstacle[k]:
            r = ranges[k]
            px = r * cos[k]
            py = r * sin[k]
            if x != 0.0:
                px += x
            if y != 0.0:
                py += y
            out[j, 0] = px
            out[j, 1] = py
            j += 1


def compiled_points() -> Any:
    """:func:`points` compiled (None without numba)."""
    return compile_kernel(points, POINTS_SIGNATURE)


def compiled_classify() -> Any:
    """:func:`classify` compiled (None without numba)."""
    return compile_kernel(classify, CLASSIFY_SIGNATURE)


def compiled_scan_classify() -> Any:
    """:func:`classify` compiled for a scan's own read-only ranges only (one signature, so
    that :func:`hnbf._jit.entry_point` serves it; None without numba)."""
    return compile_kernel(classify, CLASSIFY_SIGNATURE[0])
