"""The minima of B scans in one compiled pass (numba, the ``fast`` extra).

:func:`scan_minima` gives what :meth:`hnbf.robots.batch_rows.ScanMinima.of` computes in
NumPy, robot by robot and beam by beam, without a temporary (B, K) array: each beam classified
by :class:`~hnbf.LaserScan`'s reading rules (its obstacle range and whether it is usable), then
g_i = (r_i − 2 l cos α_i) r_i, the row minimum, I_ε,b and the counts. Every float operation is
NumPy's, in the same order, so both give the same arrays bit for bit
(``tests/robots/test_batch_rows_jit.py``). One value is left to NumPy: a row minimum of zero,
whose sign NumPy's reduction picks by an order it does not promise. Import this module only
when :func:`hnbf._jit.enabled`.
"""

from __future__ import annotations

import math
from typing import Any

from hnbf._jit import compile_kernel

__all__ = ["AT_MAX_RULES", "MINIMA_SIGNATURE", "compiled_scan_minima", "scan_minima"]

AT_MAX_RULES = ("obstacle", "free", "invalid")
"""The ``at_max`` rules of :class:`~hnbf.LaserScan` in the order of :func:`scan_minima`'s code."""

MINIMA_SIGNATURE = (
    "void(float64[:, ::1], float64, float64, float64, boolean, int64, boolean, "
    "Array(float64, 1, 'C', readonly=True), float64, float64[:, ::1], float64[:, ::1], "
    "boolean[:, ::1], boolean[:, ::1], float64[::1], int64[::1], int64[::1])"
)


def scan_minima(
    ranges: Any,
    range_min: float,
    max_low: float,
    max_high: float,
    below_obstacle: bool,
    at_max: int,
    above_free: bool,
    two_l_cos: Any,
    eps: float,
    g: Any,
    obstacle: Any,
    mask: Any,
    usable: Any,
    g_min: Any,
    count: Any,
    n_usable: Any,
) -> None:
    """Write the minima of the (B, K) ``ranges`` [m] into the outputs.

    Beam k of robot b reads r: in range (range_min ≤ r < ``max_low``) it is an obstacle at r;
    +inf is free; below range_min (−inf included) an obstacle at range_min when
    ``below_obstacle`` or r = −inf, else invalid; finite in [``max_low``, ``max_high``] it is
    at range_max, an obstacle at r, free or invalid by ``at_max`` (the index of its rule in
    :data:`AT_MAX_RULES`); finite above ``max_high`` free when ``above_free``, else invalid;
    NaN invalid. A beam that is not an obstacle has the obstacle range +inf.

    Outputs (B, K): ``obstacle`` ranges [m], ``usable`` (obstacle or free), g = (ρ −
    ``two_l_cos``[k]) ρ of the obstacle range ρ [m²], ``mask`` g ≤ g_min + ε (all False when
    g_min = +inf); (B,): ``g_min`` the row minimum, ``count`` |I_ε,b|, ``n_usable``.
    """
    rows, beams = ranges.shape
    infinity = math.inf
    for b in range(rows):
        smallest = infinity
        seen = 0
        for k in range(beams):
            r = ranges[b, k]
            reach = infinity
            good = True
            if r >= range_min and r < max_low:  # in range: neither NaN nor ±inf
                reach = r
            elif r == infinity:  # free
                pass
            elif r < range_min:  # below range_min, −inf included
                if below_obstacle or r == -infinity:
                    reach = range_min
                else:
                    good = False
            elif r <= max_high:  # finite at range_max (r ≥ max_low here)
                if at_max == 0:
                    reach = r
                elif at_max == 2:
                    good = False
            elif r > max_high:  # finite above range_max
                good = above_free
            else:  # NaN
                good = False
            value = (reach - two_l_cos[k]) * reach
            g[b, k] = value
            obstacle[b, k] = reach
            usable[b, k] = good
            if good:
                seen += 1
            if value < smallest:
                smallest = value
        inside = 0
        if smallest < infinity:
            limit = smallest + eps
            for k in range(beams):
                kept = g[b, k] <= limit
                mask[b, k] = kept
                if kept:
                    inside += 1
        else:
            for k in range(beams):
                mask[b, k] = False
        g_min[b] = smallest
        count[b] = inside
        n_usable[b] = seen


def compiled_scan_minima() -> Any:
    """:func:`scan_minima` compiled (None without numba)."""
    return compile_kernel(scan_minima, MINIMA_SIGNATURE)
