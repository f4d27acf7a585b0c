"""Scan memory's push of the virtual points in one compiled pass (numba, the ``fast`` extra).

:func:`push_steps` finds, for every ray of :func:`hnbf.robots.lidar_memory._push`, its first
step that no remembered scan saw free, as the NumPy path does (the same points, bit for bit:
``tests/robots/test_lidar_memory.py``), one ray and one step at a time with three shortcuts
that never change an answer:

- the scans are tried from the one that last saw a step free (a ray crosses one old view
  for many steps, and the next ray, its neighbour, the same views), then in the order they
  were last useful, where the NumPy path tries them from the newest: the step is free if any
  scan saw it free, whichever is asked first;
- a point that lies, by more than 10⁻⁶ rad, in the part of a scan's turn its beams do not
  cover (the back 120° of a 240° scanner) is not free there, from two cross products, without
  its angle (when that part is narrower than π, a convex wedge);
- ρ < r is decided from ρ² against r² outside a relative band of 10⁻¹² around it, and from
  ``hypot`` inside the band (what NumPy computes).

The beam index is NumPy's: rint(((atan2(b_y, b_x) − ψ − α₀) mod 2π) / Δα), with ``mod`` as
``numpy.remainder`` (an angle in (−2π, 2π) needs at most one rounded addition of 2π, which
is what ``numpy.remainder`` does; another goes to ``numpy.remainder``). ``atan2`` is libm's;
NumPy's ``arctan2`` may use a vector routine that differs from it in the last bits (on this
project's AVX-512 test machine, for 7 % of random points), which moves a beam index only for
a point that close to a boundary between two beams, or to the wrap at 0 and 2π. Such points
are not rare: a robot that turned by k + ½ increments puts its virtual points on the old
scan's boundaries. A step whose angle lies within the row's ``margin`` (10⁻¹² rad and a few
ulps of ψ + α₀) of one is decided by both candidate indices when they agree, and otherwise
leaves its ray undecided, for NumPy to push. Import this module only when
:func:`hnbf._jit.enabled`.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from hnbf._jit import compile_kernel

__all__ = ["PUSH_SIGNATURE", "ROW", "SECTOR_MARGIN", "compiled_push", "push_steps"]

ROW = (
    "x", "y", "cos_theta", "sin_theta", "sensor_x", "sensor_y", "sensor_yaw", "angle_min",
    "angle_increment", "has_sector", "from_cos", "from_sin", "to_cos", "to_sin", "margin",
    "wrap_unsure",
)  # fmt: skip
"""A remembered scan's row of :func:`push_steps`' ``scans`` table: its odometry pose (x [m],
y [m], cos θ, sin θ), its sensor's mount (x [m], y [m], ψ [rad]), its first beam and increment
[rad], and the wedge its beams do not cover, shrunk by :data:`SECTOR_MARGIN` at both ends (from
the direction (from_cos, from_sin) counterclockwise to (to_cos, to_sin), in the robot frame;
has_sector 0 when that wedge is not convex or is empty, or when the angles' rounding outgrows
its margin), how close [rad] to a boundary between beams a step's index has a neighbour to
ask, and whether the wrap's index 2π / Δα is itself that close to one (no second opinion)."""

SECTOR_MARGIN = 1e-6
"""How far [rad] inside the uncovered wedge a direction must lie to be refused without its angle:
far beyond the 10⁻¹⁴ rad by which the beam index's angle can be off."""

_TWO_PI = 2.0 * math.pi
_CROSS_MARGIN = 1e-9  # the cross products' test: 1e-9 (|b_x| + |b_y|), beyond their rounding
_BAND = 1e-12  # ρ² against r²: a relative band that holds their rounding many times over
_EPSILON = 2.0**-52
_ANGLE_MARGIN = 1e-12
"""How close [rad] to a boundary between beams (or to the wrap at 0 and 2π) a beam angle
leaves the step undecided, at least: libm's ``atan2`` and NumPy's (a vector routine on some
machines) may differ by an ulp or a few, 10⁻¹⁵ rad."""
_SQUARES = (1e-100, 1e100)  # r where r² and ρ² neither underflow nor overflow for ρ ≈ r

PUSH_SIGNATURE = (
    "int64(float64[::1], float64[::1], float64[::1], float64, float64, float64[::1], float64, "
    "float64, float64, float64, float64, float64[:, ::1], float64[::1], int64[::1], int64[::1])"
)


def _sees_free(
    m: int, world_x: float, world_y: float, scans: Any, free_below: Any, offsets: Any
) -> int:
    """Whether remembered scan ``m`` saw the world point free (``_Seen.sees_free``): 1 or 0;
    near a boundary between two beams (or the turn's wrap), where libm's ``atan2`` may not
    give NumPy's index, the answer of both candidate beams when they agree, else −1."""
    dx = world_x - scans[m, 0]
    dy = world_y - scans[m, 1]
    cos = scans[m, 2]
    sin = scans[m, 3]
    bx = cos * dx + sin * dy - scans[m, 4]  # the robot frame of scan m, from its sensor
    by = -sin * dx + cos * dy - scans[m, 5]
    if scans[m, 9] != 0.0:
        size = _CROSS_MARGIN * (abs(bx) + abs(by))
        if (
            scans[m, 10] * by - scans[m, 11] * bx > size
            and bx * scans[m, 13] - by * scans[m, 12] > size
        ):
            return 0  # inside the wedge that no beam covers
    angle = math.atan2(by, bx) - scans[m, 6] - scans[m, 7]
    if 0.0 <= angle < _TWO_PI:
        turned = angle
    elif -_TWO_PI < angle < 0.0:
        turned = angle + _TWO_PI
    else:
        turned = np.remainder(angle, _TWO_PI)
    if turned != turned:  # NaN: no beam, never free
        return 0
    increment = scans[m, 8]
    margin = scans[m, 14]
    position = turned / increment  # in increments from the first beam
    beam = np.rint(position)
    last = offsets[m + 1] - offsets[m] - 1  # the beams; entry N is −inf (past the view)
    # Half an increment from the nearest beam is a boundary (0.5 − |position − beam| from it),
    # and so are 0 and 2π: there NumPy's atan2 may give the neighbour's index. The answer
    # stands if both indices give it; else the step is left to NumPy.
    near_half = (0.5 - abs(position - beam)) * increment < margin
    near_wrap = not margin < turned < _TWO_PI - margin
    if near_half and near_wrap:
        return -1
    if near_half:
        other = beam + 1.0 if position > beam else beam - 1.0
    elif near_wrap:
        if scans[m, 15] != 0.0:  # 2π / Δα itself near a boundary: the neighbour is unsure
            return -1
        other = np.rint((turned + _TWO_PI if turned < np.pi else turned - _TWO_PI) / increment)
    else:
        return _free_at(beam, last, m, bx, by, free_below, offsets, True)
    seen = _free_at(beam, last, m, bx, by, free_below, offsets, False)
    return seen if _free_at(other, last, m, bx, by, free_below, offsets, False) == seen else -1


def _free_at(
    beam: float, last: int, m: int, bx: float, by: float, free_below: Any, offsets: Any,
    squares: bool,
) -> int:  # fmt: skip
    """Whether scan ``m``'s beam ``beam`` (a float index, N and beyond past the view, −0.0 as
    0) saw the point (b_x, b_y) [m] from its sensor free: ρ < r, from the squares outside their
    band when ``squares``."""
    if not -0.5 < beam < last:  # past the last beam (or before the first): never free
        return 0
    limit = free_below[offsets[m] + int(beam)]
    if not limit > 0.0:  # ρ ≥ 0 is never below it
        return 0
    if (
        squares
        and _SQUARES[0] < limit < _SQUARES[1]
        and abs(bx) < _SQUARES[1]
        and abs(by) < _SQUARES[1]
    ):
        rho2 = bx * bx + by * by
        limit2 = limit * limit
        if rho2 < limit2 * (1.0 - _BAND):
            return 1
        if rho2 > limit2 * (1.0 + _BAND):
            return 0
    return 1 if math.hypot(bx, by) < limit else 0


def push_steps(
    start: Any,
    ux: Any,
    uy: Any,
    ox: float,
    oy: float,
    steps: Any,
    range_max: float,
    x: float,
    y: float,
    cos: float,
    sin: float,
    scans: Any,
    free_below: Any,
    offsets: Any,
    first_blocked: Any,
) -> int:
    """Each ray's first step that no remembered scan saw free, into ``first_blocked``, and the
    count of rays left undecided (−1 there): a step whose beam index was too close to a
    boundary to decide, for NumPy to push those rays.

    Ray j from the sensor at (o_x, o_y) [m] (robot frame) along (u_xj, u_yj), step s at
    r = min(start_j + steps_s, range_max) [m], moved into the odometry frame by the pose
    (x, y, cos θ, sin θ); scan m's rows of ``scans`` (:data:`ROW`) and its free ranges
    ``free_below[offsets[m]:offsets[m + 1]]`` [m] (N + 1 entries). ``first_blocked[j]`` is
    len(steps) when every step was seen free.
    """
    count = steps.shape[0]
    scan_count = scans.shape[0]
    order = np.empty(scan_count, np.int64)  # the scans, the last to see a step free first
    for k in range(scan_count):
        order[k] = k
    undecided = 0
    for j in range(start.shape[0]):
        step = 0
        while step < count:
            reach = min(start[j] + steps[step], range_max)
            local_x = ox + reach * ux[j]
            local_y = oy + reach * uy[j]
            world_x = x + cos * local_x - sin * local_y
            world_y = y + sin * local_x + cos * local_y
            found = -1
            for k in range(scan_count):
                seen = _sees_free(order[k], world_x, world_y, scans, free_below, offsets)
                if seen < 0:
                    found = -2
                    break
                if seen:
                    found = k
                    break
            if found < 0:
                break
            seen = order[found]
            for k in range(found, 0, -1):
                order[k] = order[k - 1]
            order[0] = seen
            step += 1
        if found == -2:
            first_blocked[j] = -1
            undecided += 1
        else:
            first_blocked[j] = step
    return undecided


def scan_row(
    pose: tuple[float, float, float],
    sensor: tuple[float, float, float],
    angle_min: float,
    angle_increment: float,
    beams: int,
) -> tuple[float, ...]:
    """A remembered scan's row of ``scans`` (:data:`ROW`) for ``beams`` beams."""
    x, y, theta = pose
    uncovered = _TWO_PI - (beams - 0.5) * angle_increment  # the wedge past the last beam
    row = (
        x, y, math.cos(theta), math.sin(theta), sensor[0], sensor[1], sensor[2], angle_min,
        angle_increment,
    )  # fmt: skip
    # How far [rad] the beam angle's rounding (atan2 to an ulp, then − ψ − α₀ and mod 2π) may
    # move it: a few ulps of the largest magnitude in those sums.
    margin = _ANGLE_MARGIN + 16.0 * _EPSILON * (abs(sensor[2]) + abs(angle_min) + 4.0 * math.pi)
    turn = _TWO_PI / angle_increment  # the wrap's index: near a boundary, no second opinion
    unsure = float(abs(turn - round(turn)) > 0.5 - 4.0 * margin / angle_increment)
    if not 0.0 < uncovered - 2.0 * SECTOR_MARGIN < math.pi or not 8.0 * margin < SECTOR_MARGIN:
        return (*row, 0.0, 0.0, 0.0, 0.0, 0.0, margin, unsure)
    base = sensor[2] + angle_min
    begin = base + (beams - 0.5) * angle_increment + SECTOR_MARGIN
    end = base - SECTOR_MARGIN
    return (
        *row, 1.0, math.cos(begin), math.sin(begin), math.cos(end), math.sin(end), margin, unsure,
    )  # fmt: skip


def compiled_push() -> Any:
    """:func:`push_steps` compiled (None without numba)."""
    return compile_kernel(push_steps, PUSH_SIGNATURE)


_compiled_free_at = compile_kernel(_free_at, inline=True)
if _compiled_free_at is not None:
    _free_at = _compiled_free_at
_compiled_sees_free = compile_kernel(_sees_free, inline=True)
if _compiled_sees_free is not None:  # push_steps compiled calls it compiled (and stays Python)
    _sees_free = _compiled_sees_free
