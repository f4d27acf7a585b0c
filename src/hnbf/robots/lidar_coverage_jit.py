"""The unseen directions' virtual points and their limits on v in compiled passes (numba,
the ``fast`` extra).

:func:`gap_rays` gives the direction [rad] and reach [m] of every virtual point of
:meth:`hnbf.robots.lidar_coverage._Coverage.virtual_points`: the gaps between usable beams
wider than 1.5 increments, with n_g = max(⌈w_g / step⌉ − 1, 1) points each, in one pass over
the beams where NumPy takes some twenty passes. Every float operation is NumPy's, in the same
order (``numpy.remainder`` as it computes it, ``ceil``, products and quotients), so both give
the same directions and reaches bit for bit; the cosines and sines stay NumPy's
(``tests/robots/test_lidar_coverage.py``). :func:`path_limits` gives
:func:`~hnbf.robots.lidar_coverage.unseen_limits` in one pass over the points (``hypot`` and
``sqrt`` are libm's and IEEE's in both). It serves beams whose angles from the first,
mod 2π, increase strictly (every scan of at most one turn, where NumPy's sort keeps them in
beam order) and returns −1 otherwise, for NumPy to sort. Import this module only when
:func:`hnbf._jit.enabled`.
"""

from __future__ import annotations

import functools
from typing import Any

import numpy as np

from hnbf._jit import compile_kernel, entry_point

__all__ = [
    "GAP_SIGNATURE",
    "LIMITS_SIGNATURE",
    "compiled_gap_rays",
    "compiled_path_limits",
    "gap_rays",
    "path_limits",
]

_TWO_PI = 2.0 * np.pi

GAP_SIGNATURE = (
    "int64(float64[::1], float64, float64, boolean, float64, float64, float64, float64, "
    "float64[::1], float64[::1])"
)


def gap_rays(
    angles: Any,
    first: float,
    increment: float,
    turn: bool,
    footprint: float,
    width: float,
    range_max: float,
    step: float,
    directions: Any,
    reaches: Any,
) -> int:
    """The virtual points' directions and reaches into ``directions`` and ``reaches``.

    Args:
        angles: (M,) robot-frame angles of the usable beams [rad], M ≥ 1, in beam order.
        first: the first beam's robot-frame angle [rad].
        increment: the beams' angle increment [rad].
        turn: whether the beams tile a turn (else the last gap leaves the field of view).
        footprint: d − l [m], the reach where a gap leaves the field of view.
        width: the narrowest obstacle [m]: a run of angular width w reaches width / w.
        range_max: the scanner's range [m], the farthest reach.
        step: the spacing of the virtual points [rad].
        directions: output, at least J entries [rad] (J ≤ 2π / step + M suffices).
        reaches: output, at least J entries [m].

    Returns:
        J, the number of virtual points, or −1 when the angles from ``first`` do not increase
        strictly (NumPy's sort decides their order then) or J would not fit the outputs.
    """
    count = angles.shape[0]
    previous = -1.0
    for k in range(count):
        key = np.remainder(angles[k] - first, _TWO_PI)
        if not key > previous:
            return -1
        previous = key
    total = 0
    for k in range(count):
        following = angles[k + 1] if k + 1 < count else angles[0] + _TWO_PI
        gap = np.remainder(following - angles[k], _TWO_PI)
        if gap == 0.0:
            gap = _TWO_PI if count == 1 else 0.0
        if not gap > 1.5 * increment:
            continue
        points = max(np.ceil(gap / step) - 1.0, 1.0)
        n = int(points)
        if total + n > directions.shape[0]:
            return -1
        inside = turn or k + 1 < count
        reach = max(footprint, width / gap) if inside else footprint
        reach = min(reach, range_max)
        divisor = float(n + 1)
        for j in range(1, n + 1):
            directions[total] = angles[k] + gap * float(j) / divisor
            reaches[total] = reach
            total += 1
    return total


LIMITS_SIGNATURE = (
    "UniTuple(float64, 3)(float64[:, ::1], float64, float64, float64, float64, float64, "
    "float64, float64, boolean)"
)


def path_limits(
    points: Any,
    radius: float,
    sideways: float,
    gain: float,
    cos_d: float,
    sin_d: float,
    bx: float,
    by: float,
    moved: bool,
) -> tuple[float, float, float]:
    """The bounds (v_lo, v_hi) [m/s] that virtual ``points`` put on v, as
    :func:`hnbf.robots.lidar_coverage.unseen_limits` computes them, and the count of points
    in the path (0: no bound).

    A point (moved by the frame (cos Δ, sin Δ, b_x, b_y) of eq. (15) when ``moved``) with
    |m_y| < ρ = ``radius`` and |m_x| > ``sideways`` ‖m‖ bounds v sign(m_x) by κ s, s = max(|m_x|
    − √max(ρ² − m_y², 0), 0) and κ = ``gain``.
    """
    v_hi = np.inf
    v_lo = np.inf  # the smallest room behind, negated at the end
    found = 0
    square = radius * radius
    for j in range(points.shape[0]):
        mx = points[j, 0]
        my = points[j, 1]
        if moved:
            x = mx - bx
            y = my - by
            mx = cos_d * x - sin_d * y
            my = sin_d * x + cos_d * y
        if not (abs(my) < radius and abs(mx) > sideways * np.hypot(mx, my)):
            continue
        found += 1
        room = max(abs(mx) - np.sqrt(max(square - my * my, 0.0)), 0.0) * gain
        if mx > 0.0:
            v_hi = min(v_hi, room)
        else:
            v_lo = min(v_lo, room)
    return -v_lo, v_hi, float(found)


@functools.cache
def compiled_path_limits() -> Any:
    """:func:`path_limits` compiled, its machine code called without numba's dispatch (the
    caller passes the signature's types), or None without numba."""
    kernel = compile_kernel(path_limits, LIMITS_SIGNATURE)
    return None if kernel is None else entry_point(kernel)


@functools.cache
def compiled_gap_rays() -> Any:
    """:func:`gap_rays` compiled, its machine code called without numba's dispatch (the
    caller passes the signature's types), or None without numba."""
    kernel = compile_kernel(gap_rays, GAP_SIGNATURE)
    return None if kernel is None else entry_point(kernel)
