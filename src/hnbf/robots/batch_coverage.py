"""The travel-sector coverage rule of :meth:`hnbf.LidarSafetyFilter.filter` over B scans at
once: which scans are blind for their nominal motion (:func:`blind_scans`), from their
usable-beam counts (a healthy full-circle scan is never blind), and which may have a
direction they do not see (the ``unseen="bound"`` rule).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import numpy as np

from hnbf._typing import FloatArray
from hnbf.robots.batch_rows import ScanGeometry, _angles

if TYPE_CHECKING:
    from hnbf.robots.lidar import LidarSafetyFilter

IntArray = np.ndarray[Any, np.dtype[np.intp]]
BoolArray = np.ndarray[Any, np.dtype[np.bool_]]


def blind_scans(
    lidar: LidarSafetyFilter, geometry: ScanGeometry, usable: BoolArray, nominal: FloatArray
) -> BoolArray:
    """Which robots' scans are blind for their nominal motion, from their (B, K) usable-beam
    masks (the rule of :meth:`LidarSafetyFilter.filter`, with the same operations)."""
    n_usable = np.count_nonzero(usable, axis=1)
    return _blindness(lidar, geometry, usable.shape[1], n_usable, usable.__getitem__, nominal)


def _maybe_unseen(
    lidar: LidarSafetyFilter, geometry: ScanGeometry, K: int, n_usable: IntArray
) -> BoolArray:
    """The (B,) scans that may have an unseen direction (``unseen="bound"``): a field of view
    short of a turn, or an unusable beam (a gap of two increments between usable beams).
    :func:`filter_batch` checks their commands against the single filter's unseen bounds and
    hands those that break them to the single filter."""
    if lidar.unseen != "bound":
        return np.zeros(n_usable.shape[0], dtype=bool)
    if K * geometry.angle_increment < 2.0 * math.pi - 1e-9:
        return np.ones(n_usable.shape[0], dtype=bool)
    result: BoolArray = n_usable < K
    return result


def _blindness(
    lidar: LidarSafetyFilter,
    geometry: ScanGeometry,
    K: int,
    n_usable: IntArray,
    usable_of: Callable[[IntArray], BoolArray],
    nominal: FloatArray,
) -> BoolArray:
    """:func:`blind_scans` from the (B,) usable-beam counts of K-beam scans; ``usable_of(robots)``
    gives the (n, K) masks of the robots that the counts do not settle."""
    B = n_usable.shape[0]
    increment = geometry.angle_increment
    full = (n_usable == K) & (K * increment >= 2.0 * math.pi - 1e-9)
    blind = np.zeros(B, dtype=bool)
    half_width = lidar.blind_sector
    if K * increment >= 2.0 * math.pi - 1e-9:
        # Beams tile the circle with gaps of at most one increment (+1e-9), so any sector of
        # width 2·half_width holds at least ⌊2·half_width / (increment + 1e-9)⌋ − 2 of them,
        # of which at most K − n_usable are unusable: a lower bound of the covered share
        # that settles healthy scans without the per-beam test (and "around" shares below).
        least = math.floor(2.0 * half_width / (increment + 1e-9)) - 2 - (K - n_usable)
        lower_share = np.minimum(1.0, np.maximum(least, 0) * increment / (2.0 * half_width))
        settled = lower_share > lidar.min_usable_fraction * (1.0 + 1e-9) + 1e-12
        settled &= n_usable * increment / (2.0 * math.pi) > lidar.min_usable_fraction + 1e-12
        full |= settled
    partial = np.flatnonzero(~full)
    if partial.size == 0:
        return blind
    l = lidar.nid_offset
    headings = np.empty(partial.size)
    around = np.zeros(partial.size, dtype=bool)
    for index, b in enumerate(partial.tolist()):
        v, omega = float(nominal[b, 0]), float(nominal[b, 1])
        vy = l * omega
        if v == 0.0 and vy == 0.0:
            around[index] = True
            headings[index] = 0.0
        else:
            headings[index] = math.atan2(vy, v) - 0.0
    angles = _angles(geometry, K)
    offset = angles[None, :] - (headings[:, None] - math.pi)
    np.remainder(offset, 2.0 * math.pi, out=offset)
    offset -= math.pi
    np.abs(offset, out=offset)
    covered = np.count_nonzero((offset <= half_width) & usable_of(partial), axis=1)
    share = np.minimum(1.0, covered * increment / (2.0 * half_width))
    share_around = np.minimum(1.0, n_usable[partial] * increment / (2.0 * math.pi))
    share = np.where(around, share_around, share)
    blind[partial] = share < lidar.min_usable_fraction
    return blind


def unseen_room(lidar: LidarSafetyFilter, geometry: ScanGeometry, usable: BoolArray) -> FloatArray:
    """(n,) a lower bound [m/s] on −v_lo and v_hi of the unseen rule of
    :meth:`LidarSafetyFilter._unseen_limits` for scans of ``geometry`` with the (n, K) usable
    masks ``usable`` (sensor on the axle), so that a command with |v| below it meets that rule
    without building the scan's coverage.

    Where the beams tile a turn, every virtual point lies at a reach R ≥ R_min =
    min(max(ρ, w / G), range_max) from the centre, with ρ = d − l, w the minimum obstacle
    width and G the widest gap between usable beams; a point in the path (|m_y| < ρ) leaves the
    centre a room |m_x| − √(ρ² − m_y²) ≥ R − ρ, so v_hi, −v_lo ≥ κ (R_min − ρ). Elsewhere (a
    field of view short of a turn: the wrap gap's points lie at ρ), and for a scan without a
    usable beam, the bound is 0.
    """
    n, K = usable.shape
    room = np.zeros(n)
    increment = geometry.angle_increment
    radius = lidar.safe_distance - lidar.nid_offset
    if K * increment < 2.0 * math.pi - 1e-9 or radius <= 0.0:
        return room
    wrap = max(0.0, 2.0 * math.pi - K * increment) + 1e-9
    seen = usable.any(axis=1)
    rows = np.flatnonzero(seen)
    if rows.size:
        steps = widest_gaps(usable[rows])
        span = steps * increment
        span *= 1.0 + 1e-9
        span += wrap
        reach = np.minimum(np.maximum(radius, lidar.min_obstacle_width / span), geometry.range_max)
        # max(0, R − ρ − 10⁻⁹ (R + ρ)) κ, elementwise as in floats (the same roundings).
        slack = reach - radius
        slack -= 1e-9 * (reach + radius)
        room[rows] = np.maximum(slack, 0.0) * lidar.unseen_gain
    room *= 1.0 - 1e-9
    return room


def widest_gaps(usable: BoolArray) -> FloatArray:
    """(n,) the widest step, in beams, from a usable beam to the next one (wrapping past
    the last beam: K for a row with one usable beam) of each row of the (n, K) masks
    ``usable``, every row with a usable beam, as floats.

    Over the row laid out twice, the last usable beam at or before each position
    (a running maximum of the usable beams' indices); the step into usable beam j of the
    second copy is j minus the last one before it, so every step of the cycle is counted once.
    """
    K = usable.shape[1]
    twice = np.concatenate((usable, usable), axis=1)
    positions = np.arange(2 * K)
    last = np.where(twice, positions, -1)
    np.maximum.accumulate(last, axis=1, out=last)
    steps = positions[K:] - last[:, K - 1 : 2 * K - 1]
    widest: FloatArray = np.where(usable, steps, 0).max(axis=1).astype(np.float64)
    return widest
