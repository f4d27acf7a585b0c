"""What a scan sees, for the LIDAR filter: the blindness rule (the share of the travel sector
that usable beams cover) and "unseen is not free" (virtual points in every direction the scan
does not see, and the bounds on v that they give), with their policies and defaults."""

from __future__ import annotations

import math
from dataclasses import replace
from typing import TYPE_CHECKING, Any, Literal

import numpy as np

from hnbf import _jit
from hnbf._typing import FloatArray
from hnbf._warnings import warn_at_caller
from hnbf.core.filtering import policy
from hnbf.errors import InvalidParameterError, SensorWarning
from hnbf.robots.laser_scan import _beam_angles
from hnbf.robots.lidar_rows import BoolArray

if TYPE_CHECKING:
    from collections.abc import Callable

    from hnbf.core.filtering.result import FilterResult
    from hnbf.robots.laser_scan import LaserScan
    from hnbf.robots.lidar import LidarSafetyFilter

__all__ = [
    "DEFAULT_BLIND_SECTOR", "DEFAULT_MIN_OBSTACLE_WIDTH", "DEFAULT_MIN_USABLE_FRACTION",
    "DEFAULT_UNSEEN_GAIN", "FINEST_VIRTUAL_SPACING", "NoReturnsPolicy", "UnseenPolicy",
    "note_no_returns", "seen_only", "unseen_limits", "unseen_policy",
]  # fmt: skip

DEFAULT_MIN_USABLE_FRACTION = 0.25
"""Default ``min_usable_fraction`` of the travel sector a scan must cover (see
:meth:`LidarSafetyFilter.filter`). Chosen from the real recordings in
``../shared/data/real_scans`` (forward half-plane, ±90°): the CCNY ROS 1 bag covers at least
82 % in every scan (median 98 %); the two BreezySLAM URG-04LX logs, whose driver writes 0 for
43–46 % of the beams that are not masked by the robot, cover 48–51 % at the median and 25 % at
the 5th percentile. A quarter flags a window that is blocked, a driver that lost sync or an
all-NaN scan, and the worst few percent of those noisy logs, not a working sensor."""

DEFAULT_MIN_OBSTACLE_WIDTH = 0.05
"""Default ``min_obstacle_width`` [m]: the narrowest obstacle the scan must resolve (premise 5 of
docs/reliability.md: walls and posts a few centimetres thick). An obstacle hidden in a run of
unusable beams of angular width w is then at least this width / w from the sensor."""

DEFAULT_UNSEEN_GAIN = 1.0
"""Default ``unseen_gain`` κ [1/s]: the centre may approach what a scan has not seen at κ times
the room left (an exponential stop, 1 s time constant; κ T ≤ 1 keeps it under a held command)."""


UnseenPolicy = Literal["bound", "ignore"]
"""What directions a scan does not see do: bound the motion, or nothing (see
:class:`LidarSafetyFilter`)."""


def unseen_policy(value: object) -> UnseenPolicy:
    """``value`` as an :data:`UnseenPolicy` (the LIDAR and the fleet filters' ``unseen``).

    Raises:
        InvalidParameterError: for anything but "bound" or "ignore".
    """
    if value == "bound" or value == "ignore":
        return "bound" if value == "bound" else "ignore"
    raise InvalidParameterError(
        f"unseen: got {value!r}, expected 'bound' (directions the scan does not see bound the "
        "motion) or 'ignore' (the paper's rows only)"
    )


NoReturnsPolicy = Literal["free", "blind"]
"""What a scan with no return at all means: open space (REP 117), or a blind sensor."""

DEFAULT_BLIND_SECTOR = math.pi / 2
"""Default half-width [rad] of the travel sector: the half-plane the NID point moves into."""


_SIDEWAYS = math.sin(math.radians(5.0))
"""|m_x| / ‖m‖ below which a virtual point is beside the path (within 5° of ±90°): translating
along ±e1 brings the centre at most ρ (1 − cos 5°) ≈ 0.4 % of ρ inside its keep-out radius."""

_TURN_TOLERANCE = 2.0 * math.pi * 2.0**-22
"""How far short of 2π [rad] N·Δ may fall for N beams every Δ to tile a turn: a ROS message
carries Δ as a float32, rounded by up to 2⁻²⁴ of itself, so a 360-beam scan every 2π/360 spans
2π − 4.9e-8 rad (four such roundings, about 1.5e-6 rad, are allowed)."""
_TURN = 2.0 * math.pi - _TURN_TOLERANCE
"""The smallest N·Δ [rad] of beams that tile a turn."""

FINEST_VIRTUAL_SPACING = math.radians(0.05)
"""The closest angular spacing of virtual points [rad]: 0.05°, finer than the increments of
the finest 2D scanners (about 0.08°), 0.13 mm apart at a 0.15 m footprint; a scan with a
finer increment (a synthetic one, a high-resolution depth camera's) would otherwise place
2π / Δα of them in its unseen directions."""


_NO_RETURNS = (
    "blind scan: no beam returned anything (every beam is +inf), which a covered, "
    "dirty or dead sensor also reports; on_no_returns='blind'"
)


def note_no_returns(lidar: LidarSafetyFilter, coverage: _Coverage) -> None:
    """One :class:`~hnbf.SensorWarning` per filter for a scan without any return."""
    if not coverage.no_returns or lidar._warned_no_returns:
        return
    lidar._warned_no_returns = True
    meaning = (
        "treated as open space (REP 117); pass on_no_returns='blind' to stop instead"
        if lidar.on_no_returns == "free"
        else "treated as blind: the robot stops"
    )
    warn_at_caller(
        f"a scan has no return at all ({coverage.n_usable} beams, every one +inf): a "
        f"covered, dirty or dead sensor looks like this too; {meaning} (warned once)",
        SensorWarning,
    )


def unseen_limits(
    lidar: LidarSafetyFilter,
    coverage: _Coverage | None,
    frame: tuple[float, float, float, float] | None,
) -> tuple[float, float] | None:
    """The bounds (v_lo ≤ 0 ≤ v_hi) [m/s] the unseen directions put on v, or None.

    The centre translates along ±e1. A virtual point m_j (robot frame, moved by ``frame``
    = (cos Δ, sin Δ, b_x, b_y) of eq. (15) between scans) with |m_jy| < ρ = d − l lies in
    that path: the centre may travel s_j = |m_jx| − √(ρ² − m_jy²) towards it before it is
    ρ away, and v sign(m_jx) ≤ κ s_j (κ = ``unseen_gain``) keeps s_j ≥ 0. A point with
    |m_jy| ≥ ρ is beside the path and bounds nothing.
    """
    if lidar.unseen != "bound" or coverage is None or coverage.full:
        return None
    radius = lidar.safe_distance - lidar._l
    points = coverage.virtual_points(radius, lidar.min_obstacle_width)
    if not points.shape[0]:
        return None
    kernel = _kernel("compiled_path_limits")
    if kernel is not None:  # one compiled pass: the same bounds
        cos_d, sin_d, bx, by = _NO_FRAME if frame is None else frame
        v_lo, v_hi, found = kernel(
            points, radius, _SIDEWAYS, lidar.unseen_gain, cos_d, sin_d, bx, by, frame is not None
        )
        return (v_lo, v_hi) if found else None
    mx, my = points[:, 0], points[:, 1]
    if frame is not None:
        cos_d, sin_d, bx, by = frame
        x, y = mx - bx, my - by
        mx, my = cos_d * x - sin_d * y, sin_d * x + cos_d * y
    path = (np.abs(my) < radius) & (np.abs(mx) > _SIDEWAYS * np.hypot(mx, my))
    if not path.any():
        return None
    mx, my = mx[path], my[path]
    room = np.maximum(np.abs(mx) - np.sqrt(np.maximum(radius * radius - my * my, 0.0)), 0.0)
    room *= lidar.unseen_gain
    ahead = mx > 0.0
    v_hi = float(room[ahead].min()) if ahead.any() else math.inf
    v_lo = float(-room[~ahead].min()) if (~ahead).any() else -math.inf
    return v_lo, v_hi


def seen_only(
    lidar: LidarSafetyFilter,
    limits: tuple[float, float],
    v: float,
    solve: Callable[[], FilterResult],
) -> FilterResult:
    """``solve()``, and when its v leaves [v_lo, v_hi] of :func:`unseen_limits`, ``solve()``
    again with those added to the input bounds and the reason in ``detail``. (A convex
    QP whose optimum meets an added constraint keeps that optimum, so the first answer
    stands, to the bit, whenever the limits do not bind.)"""
    v_lo, v_hi = limits
    first = solve()
    refused = float(first.u[0])
    if v_lo <= refused <= v_hi:
        return first
    saved = lidar.lower, lidar.upper
    lower = np.full(2, -math.inf) if saved[0] is None else saved[0].copy()
    upper = np.full(2, math.inf) if saved[1] is None else saved[1].copy()
    # Never wider than the platform's bounds; where they leave no v in [v_lo, v_hi]
    # (a platform that cannot stop), the admissible v closest to a stop.
    lower[0], upper[0] = max(lower[0], v_lo), min(upper[0], v_hi)
    if lower[0] > upper[0]:
        lower[0] = upper[0] = policy.stop_command(saved[0], saved[1], 2)[0]
    lidar._install_bounds(lower, upper)
    try:
        result = solve()
    finally:
        lidar._install_bounds(*saved)
    side = "behind" if refused < v_lo else "ahead of"
    note = (
        f"unseen is not free: the scan does not see every direction {side} the robot, "
        f"which limits v to [{v_lo:.3g}, {v_hi:.3g}] m/s (v = {refused:.3g} m/s refused)"
    )
    return replace(result, detail=f"{result.detail}; {note}" if result.detail else note)


_NO_FRAME = (1.0, 0.0, 0.0, 0.0)
"""(cos Δ, sin Δ, b_x, b_y) of a scan's own frame (unused by the kernel: nothing is moved)."""


def _kernel(name: str) -> Any:
    """The compiled pass ``name`` of :mod:`hnbf.robots.lidar_coverage_jit`, or None without
    numba (:func:`hnbf._jit.enabled`)."""
    if not _jit.enabled():
        return None
    from hnbf.robots import lidar_coverage_jit

    return getattr(lidar_coverage_jit, name)()


def _compiled_gap_rays(
    coverage: _Coverage, footprint: float, width: float, step: float
) -> tuple[FloatArray, FloatArray] | None:
    """:meth:`_Coverage._gap_rays` in one compiled pass
    (:func:`~hnbf.robots.lidar_coverage_jit.gap_rays`), or None without numba or for beams
    whose angles NumPy must sort."""
    kernel = _kernel("compiled_gap_rays")
    angles = coverage.angles
    if kernel is None or angles is None:
        return None
    capacity = math.ceil(2.0 * math.pi / step) + angles.shape[0] + 2  # J ≤ 2π / step + M + 1
    directions, reaches = np.empty(capacity), np.empty(capacity)
    total = kernel(
        angles, coverage.first, coverage.increment, coverage.turn, footprint, width,
        coverage.range_max, step, directions, reaches,
    )  # fmt: skip
    return None if total < 0 else (directions[:total], reaches[:total])


def _coverage_of(scan: LaserScan, pose: tuple[float, float, float]) -> _Coverage:
    """The :class:`_Coverage` of ``scan`` with the sensor at ``pose`` in the robot frame."""
    return _Coverage(scan, pose[2], (pose[0], pose[1]))


class _Coverage:
    """Which directions one scan covers, for the blindness rule of
    :meth:`LidarSafetyFilter.filter`.

    A healthy scan whose beams span the whole circle covers every direction (``full``) and
    costs nothing per call; otherwise the robot-frame angles of the usable beams are kept.
    """

    __slots__ = (
        "_virtual",
        "angles",
        "first",
        "full",
        "increment",
        "n_beams",
        "n_usable",
        "no_returns",
        "origin",
        "range_max",
        "turn",
    )

    def __init__(
        self, scan: LaserScan, yaw: float, origin: tuple[float, float] = (0.0, 0.0)
    ) -> None:
        # The scan's classes and fields read directly (its properties, without their calls).
        classes = scan._classify()
        n_free = classes.n_free
        self.n_beams = n_beams = scan._ranges.shape[0]
        self.n_usable = n_usable = classes.n_obstacle + n_free
        self.increment = increment = scan._angle_increment
        # For the virtual points: the first beam's direction, whether the beams tile a turn,
        # the sensor's position in the robot frame and its range.
        self.turn = turn = n_beams * increment >= _TURN
        self.full = full = n_usable == n_beams and turn
        self.angles: FloatArray | None = None
        # The virtual points per (footprint, width), made on first use (None: none yet).
        self._virtual: dict[tuple[float, float], FloatArray] | None = None
        self.no_returns = n_free == n_beams  # every beam +inf: no return at all
        self.first = scan._angle_min + yaw
        self.origin = origin
        self.range_max = scan._range_max
        if not full:  # (the scan's own angles and classes: the compiled gap pass takes them)
            angles = _beam_angles(n_beams, scan._angle_min, increment)
            self.angles = angles[classes.usable()] + yaw

    def virtual_points(self, footprint: float, width: float) -> FloatArray:
        """(J, 2) virtual points [m] of the unseen directions (robot frame at scan time, about
        the sensor), one per increment (at most 1°, at least :data:`FINEST_VIRTUAL_SPACING`:
        a finer scanner's increment would make millions) across every gap between usable beams
        wider than 1.5 increments: at ``footprint`` (d − l) where the gap leaves the field of
        view, else at max(footprint, ``width`` / w) for a run of angular width w, capped at
        ``range_max``. Cached per scan."""
        key = (footprint, width)
        if self._virtual is None:
            self._virtual = {}
        found = self._virtual.get(key)
        if found is not None:
            return found
        assert self.angles is not None
        step = max(min(self.increment, math.radians(1.0)), FINEST_VIRTUAL_SPACING)
        rays = _compiled_gap_rays(self, footprint, width, step) if self.angles.shape[0] else None
        angles, reach = self._gap_rays(footprint, width, step) if rays is None else rays
        points = np.column_stack(
            (self.origin[0] + reach * np.cos(angles), self.origin[1] + reach * np.sin(angles))
        )
        self._virtual[key] = points
        return points

    def _gap_rays(
        self, footprint: float, width: float, step: float
    ) -> tuple[FloatArray, FloatArray]:
        """The virtual points' directions [rad] and reaches [m] of :meth:`virtual_points`,
        spaced ``step`` [rad], in NumPy."""
        assert self.angles is not None
        if not self.angles.shape[0]:
            starts, widths, inside = np.array([0.0]), np.array([2.0 * math.pi]), np.array([False])
        else:
            order = np.argsort(np.remainder(self.angles - self.first, 2.0 * math.pi))
            ordered = self.angles[order]
            following = np.append(ordered[1:], ordered[0] + 2.0 * math.pi)
            gap = np.remainder(following - ordered, 2.0 * math.pi)
            gap[gap == 0.0] = 2.0 * math.pi if ordered.shape[0] == 1 else 0.0
            wide = gap > 1.5 * self.increment
            # The last usable beam to the first wraps through the directions outside the
            # field of view when the scan is less than a turn.
            inside = np.ones(ordered.shape[0], dtype=bool)
            inside[-1] = self.turn
            starts, widths, inside = ordered[wide], gap[wide], inside[wide]
        # Gap g gets n_g = max(⌈w_g / step⌉ − 1, 1) points at start_g + w_g k / (n_g + 1),
        # k = 1 … n_g: every gap at once (a real scan's scattered invalid beams leave hundreds).
        counts = np.maximum(np.ceil(widths / step) - 1.0, 1.0).astype(np.intp)
        total = int(counts.sum())
        first = np.cumsum(counts) - counts  # where each gap's points begin
        k = np.arange(1, total + 1) - np.repeat(first, counts)  # 1 … n_g within each gap
        angles = np.repeat(starts, counts) + np.repeat(widths, counts) * k / np.repeat(
            counts + 1, counts
        )
        reach = np.where(inside, np.maximum(footprint, width / widths), footprint)
        return angles, np.repeat(np.minimum(reach, self.range_max), counts)

    def set_virtual_points(self, footprint: float, width: float, points: FloatArray) -> None:
        """Replace the cached virtual points (memory pushed them out)."""
        if self._virtual is None:
            self._virtual = {}
        self._virtual[(footprint, width)] = points

    def unseen(self, points: FloatArray) -> BoolArray:
        """Whether each robot-frame point lies in a direction (from the sensor) that no usable
        beam covers within 0.75 increments."""
        if self.full:
            return np.zeros(points.shape[0], dtype=bool)
        assert self.angles is not None
        if not self.angles.shape[0]:
            return np.ones(points.shape[0], dtype=bool)
        ordered = np.sort(np.remainder(self.angles, 2.0 * math.pi))
        query = np.remainder(
            np.arctan2(points[:, 1] - self.origin[1], points[:, 0] - self.origin[0]), 2.0 * math.pi
        )
        where = np.searchsorted(ordered, query)
        after = ordered[np.minimum(where, ordered.shape[0] - 1)]
        before = ordered[where - 1]  # index −1 wraps to the last beam
        gap_after = np.remainder(after - query, 2.0 * math.pi)
        gap_before = np.remainder(query - before, 2.0 * math.pi)
        result: BoolArray = np.minimum(gap_after, gap_before) > 0.75 * self.increment
        return result

    def fraction(self, heading: float | None, half_width: float) -> float:
        """Covered share of the sector |angle − heading| ≤ half_width (the whole circle when
        ``heading`` is None): usable beams over the beams that would tile the sector."""
        if self.full:
            return 1.0
        assert self.angles is not None
        if heading is None:
            return min(1.0, self.n_usable * self.increment / (2.0 * math.pi))
        offset = self.angles - (heading - math.pi)
        np.remainder(offset, 2.0 * math.pi, out=offset)
        offset -= math.pi
        np.abs(offset, out=offset)
        covered = int(np.count_nonzero(offset <= half_width))
        return min(1.0, covered * self.increment / (2.0 * half_width))

    def blind_overall(self, lidar: LidarSafetyFilter) -> str:
        """Why the scan is blind in its own field of view ("" when it is not): fewer than
        ``min_usable_fraction`` of its beams are usable, or no beam returned anything and
        ``on_no_returns="blind"``. Such a scan's h is unknown."""
        note_no_returns(lidar, self)
        if self.no_returns and lidar.on_no_returns == "blind":
            return _NO_RETURNS
        if self.n_usable >= lidar.min_usable_fraction * self.n_beams and self.n_usable:
            return ""
        return (
            f"blind scan: {self.n_usable} of {self.n_beams} beams usable, expected at least "
            f"{lidar.min_usable_fraction:.0%}"
        )

    def blind(self, lidar: LidarSafetyFilter, v: float, omega: float, rotation: float) -> str:
        """Why the scan is blind for the motion (v, ω), in words ("" when it is not).

        Args:
            lidar: the filter (its l, ``blind_sector`` and ``min_usable_fraction``).
            v, omega: the nominal input; the travel direction is that of ṗ = (v, l ω).
            rotation: θ_τk − θ, the rotation from the scan's frame to the current one.
        """
        if self.no_returns:
            note_no_returns(lidar, self)
            if lidar.on_no_returns == "blind":
                return _NO_RETURNS
        if self.full:
            return ""
        vy = lidar.nid_offset * omega
        heading = None if v == 0.0 and vy == 0.0 else math.atan2(vy, v) - rotation
        share = self.fraction(heading, lidar.blind_sector)
        if share >= lidar.min_usable_fraction:
            return ""
        where = (
            "around the robot"
            if heading is None
            else f"within ±{math.degrees(lidar.blind_sector):.0f}° of the direction of travel"
        )
        return (
            f"blind scan: {self.n_usable} of {self.n_beams} beams usable, covering "
            f"{share:.0%} of the directions {where}, expected at least "
            f"{lidar.min_usable_fraction:.0%}"
        )
