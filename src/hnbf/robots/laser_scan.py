"""A planar laser scan in the layout of ROS ``sensor_msgs/LaserScan``.

The LIDAR of Sec. IV returns, for every beam, the vector R(−θ)(m − s) from the
robot centre s to a point m of an obstacle, expressed in the robot frame (Fig. 1).
:class:`LaserScan` holds one such sweep in polar form, exactly as a ROS driver
publishes it, and turns the beams that see an obstacle into those robot-frame points.

Conventions (REP 103, ``sensor_msgs/LaserScan``):

* beam k is at angle α_k = ``angle_min`` + k·``angle_increment`` [rad] in the
  *sensor* frame, counter-clockwise about +z, with α = 0 along the sensor's +x axis;
* the sensor sits at ``sensor_pose`` = (x_s, y_s, ψ) in the robot frame [m, m, rad]
  (default (0, 0, 0): the LIDAR at s, as in Fig. 1), so the range r_k [m] puts the
  return at the robot-frame point z_k = (x_s, y_s) + R(ψ)·r_k (cos α_k, sin α_k).

Sensor semantics. Every beam falls in exactly one of three classes:

* **obstacle**: the beam gives a point (:meth:`LaserScan.points`, :attr:`LaserScan.valid_mask`);
* **free**: no return within ``range_max``, nothing to avoid along the beam
  (:attr:`LaserScan.free_mask`);
* **invalid**: the beam tells nothing (the complement of :attr:`LaserScan.usable_mask`).
  A safety filter must treat a scan with many invalid beams as blind, never as empty.

Each reading r maps to a class as follows (REP 117 for the non-finite values):

* ``valid=False`` in the optional per-beam mask: invalid, whatever r is;
* NaN: invalid ("erroneous reading"), dropped and counted;
* +inf: free ("no return within ``range_max``");
* −inf: an obstacle point at ``range_min`` along the beam ("object too close to measure");
* finite r < ``range_min`` (0 included): rule ``below_min``, ``"invalid"`` (default) or
  ``"obstacle"`` (a point at ``range_min``);
* r = ``range_max`` (to float32 rounding): rule ``at_max``, ``"obstacle"`` (default, a point
  at r), ``"free"`` or ``"invalid"``;
* finite r > ``range_max``: rule ``above_max``, ``"invalid"`` (default) or ``"free"``;
* ``range_min`` ≤ r < ``range_max``: an obstacle point at r.

No default rule makes a beam free unless the reading itself says "no return" (+inf):
invalid is the safe bucket. :class:`LaserScan` explains the defaults with counts from
real recordings. :meth:`LaserScan.check` emits a :class:`~hnbf.errors.SensorWarning` for
a scan in which too few of the beams that are not free give a point (a dirty or blocked
window, a driver that lost sync).

The constructor only copies the ranges and checks the scalars; the beams are classified
on the first access of a mask, a count or the points, and the result is cached.
"""

from __future__ import annotations

import functools
import math
import struct
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Final, Literal

import numpy as np

from hnbf import _jit
from hnbf._typing import AnyArray, ArrayLike, FloatArray
from hnbf._validation import as_scalar
from hnbf.errors import DimensionError, InvalidParameterError, ScanIntegrityError, SensorWarning

__all__ = [
    "BEAM_COUNT_TOLERANCE",
    "AboveMaxRule",
    "AtMaxRule",
    "BelowMinRule",
    "InvalidBeamCounts",
    "LaserScan",
    "check_beam_geometry",
]

BoolArray = np.ndarray[Any, np.dtype[np.bool_]]

BelowMinRule = Literal["invalid", "obstacle"]
"""What a finite reading below ``range_min`` means: no reading, or an object too close."""

AtMaxRule = Literal["obstacle", "free", "invalid"]
"""What a reading equal to ``range_max`` means: a return there, no return, or no reading."""

AboveMaxRule = Literal["invalid", "free"]
"""What a finite reading above ``range_max`` means: no reading, or no return within range."""

_BELOW_MIN_RULES: Final = frozenset(("invalid", "obstacle"))
_AT_MAX_RULES: Final = frozenset(("obstacle", "free", "invalid"))
_ABOVE_MAX_RULES: Final = frozenset(("invalid", "free"))

_INVALID: Final = "invalid"
_OBSTACLE: Final = "obstacle"

_AT_MAX_RTOL: Final = 2.0**-22
"""A reading r is "at range_max" when |r − range_max| ≤ 2⁻²²·range_max: two float32
roundings (the message's range_max and the reading), about 1.3 µm at 5.6 m."""

_ORIGIN: Final = (0.0, 0.0, 0.0)
"""Default sensor pose: the LIDAR at the robot's reference point, looking forward."""

_NUMERIC_KINDS: Final = frozenset("fiu")
"""NumPy dtype kinds accepted for ranges: floating point and integers."""

_FLOAT64: Final = np.dtype(np.float64)
_FLOAT32: Final = np.dtype(np.float32)
_FLOAT_MAX: Final = float(np.finfo(np.float64).max)
_INT_LIMIT: Final = 2**53
"""Integers of smaller magnitude are exact floats (the fast path of :func:`_scalar`)."""
_new = object.__new__

_DIRECTIONS_CACHE_SIZE: Final = 16
_directions_cache: dict[tuple[int, float, float, float], tuple[FloatArray, FloatArray]] = {}
"""cos and sin of every beam's robot-frame angle per geometry (N, angle_min, angle_increment,
yaw), shared by all scans: a driver sends one geometry, so each new scan finds its tables."""


_KERNELS: list[Callable[..., Any] | None] = []
"""The compiled :func:`~hnbf.robots.laser_scan_jit.classify` and
:func:`~hnbf.robots.laser_scan_jit.points`, or None each without numba; empty until the
first scan is classified (resolved once per process: the results are the same either way)."""


def _classify_kernel() -> Callable[..., Any] | None:
    """Resolve :data:`_KERNELS` (compiling the kernels when :func:`hnbf._jit.enabled`) and
    return the first."""
    kernels: list[Callable[..., Any] | None] = [None, None]
    if _jit.enabled():
        from hnbf.robots import laser_scan_jit

        # A scan passes only its own arrays, of the kernels' types (read-only float64 ranges
        # and boolean masks, its cached direction tables): their machine code is called
        # without numba's dispatch.
        kernels = [
            None if kernel is None else _jit.entry_point(kernel)
            for kernel in (
                laser_scan_jit.compiled_scan_classify(),
                laser_scan_jit.compiled_points(),
            )
        ]
    _KERNELS[:] = kernels
    return kernels[0]


def _beam_angles(n_beams: int, angle_min: float, angle_increment: float) -> FloatArray:
    """α_k = ``angle_min`` + k·``angle_increment`` [rad] of N beams: :meth:`LaserScan.angles`,
    which the filter's direction tables and coverage take from a scan's own fields, so that
    a subclass's ``angles()`` cannot give the compiled steps another shape or type."""
    angles: FloatArray = angle_min + angle_increment * np.arange(n_beams, dtype=np.float64)
    return angles


def _directions(
    n_beams: int, angle_min: float, angle_increment: float, yaw: float
) -> tuple[FloatArray, FloatArray]:
    """Read-only (cos, sin) of α_k + ψ for the N beams [rad], cached per geometry.

    The angles are those of :meth:`LaserScan.angles` (plus ``yaw`` when it is not 0), so a
    gather of the tables gives the bits that cos and sin of the gathered angles give
    (NumPy's cos and sin are elementwise).
    """
    key = (n_beams, angle_min, angle_increment, yaw)
    tables = _directions_cache.get(key)
    if tables is None:
        angles = _beam_angles(n_beams, angle_min, angle_increment)
        if yaw != 0.0:
            angles += yaw
        cos, sin = np.cos(angles), np.sin(angles)
        cos.flags.writeable = sin.flags.writeable = False
        tables = (cos, sin)
        if len(_directions_cache) >= _DIRECTIONS_CACHE_SIZE:
            _directions_cache.pop(next(iter(_directions_cache)), None)
        _directions_cache[key] = tables
    return tables


@dataclass(frozen=True)
class InvalidBeamCounts:
    """How many beams of a scan hold each kind of reading, and the classes they end in.

    The reading counts are taken before the rules: each beam is counted once, in the
    first matching kind of the order ``masked`` > ``nan`` > ``inf`` > ``below_min`` >
    ``at_max`` > ``above_max`` (a beam matching none reads range_min ≤ r < range_max).
    ``n_obstacle`` and ``n_free`` are the classes after the rules; every other beam
    is invalid.

    Since sensor semantics (issue 11) the fields keep their meaning (``below_min``
    and ``above_max`` now exclude masked beams, and a reading at ``range_max`` is
    counted in ``at_max``, never in ``above_max``), but the properties changed:
    +inf beams are free and −inf beams are obstacles, so :attr:`n_invalid` no longer
    includes them, and :attr:`n_valid` counts the beams that give a point
    (``n_obstacle``).

    Attributes:
        n_beams: number of beams in the scan.
        masked: beams with ``valid=False`` in the scan's mask (0 without a mask).
        nan: beams whose range is NaN (REP 117: erroneous reading).
        inf: beams whose range is +inf or −inf.
        positive_inf: the +inf beams among ``inf`` (REP 117: no return within
            ``range_max``; free space).
        below_min: finite beams with range < ``range_min`` (0 included).
        at_max: beams with range = ``range_max`` (to float32 rounding).
        above_max: finite beams with range > ``range_max``.
        n_obstacle: beams that give a point (class obstacle).
        n_free: beams that read "no return" (class free).
    """

    n_beams: int
    masked: int
    nan: int
    inf: int
    positive_inf: int
    below_min: int
    at_max: int
    above_max: int
    n_obstacle: int
    n_free: int

    @property
    def negative_inf(self) -> int:
        """The −inf beams among ``inf`` (REP 117: object closer than ``range_min``)."""
        return self.inf - self.positive_inf

    @property
    def n_invalid(self) -> int:
        """Number of invalid beams (neither obstacle nor free)."""
        return self.n_beams - self.n_obstacle - self.n_free

    @property
    def n_valid(self) -> int:
        """Number of beams that give a point, ``n_obstacle``."""
        return self.n_obstacle

    @property
    def n_usable(self) -> int:
        """Number of beams that tell something, obstacle or free."""
        return self.n_obstacle + self.n_free

    @property
    def valid_fraction(self) -> float:
        """Share of beams that give a point, n_valid / n_beams, in [0, 1]."""
        return self.n_obstacle / self.n_beams

    @property
    def usable_fraction(self) -> float:
        """Share of beams that tell something, n_usable / n_beams, in [0, 1]."""
        return self.n_usable / self.n_beams


def _common_classes(
    ranges: FloatArray, in_range: BoolArray, positive_inf: BoolArray, n_in: int,
    n_positive_inf: int,
) -> _Classes:  # fmt: skip
    """The classes of a scan of ordinary returns and +inf only: the ranges are the obstacle
    ranges as given, the (read-only) in-range beams the obstacles, the +inf beams free."""
    readings: tuple[Any, ...] = (0, 0, n_positive_inf, 0, 0, 0, 0)
    return _Classes(ranges, in_range, positive_inf, n_in, n_positive_inf, readings)


class _Classes:
    """The cached per-beam classification of one scan.

    ``readings`` holds what the reading counts of :class:`InvalidBeamCounts` are made
    of: either the counts themselves, or (masked count, then one boolean array or None
    per kind: NaN, +inf, −inf, below, at and above the limits). The counts are taken
    and the dataclass built on the first access of :attr:`LaserScan.invalid_counts`.
    """

    __slots__ = (
        "_counts",
        "_usable",
        "free",
        "n_free",
        "n_obstacle",
        "obstacle",
        "obstacle_ranges",
        "readings",
    )

    def __init__(
        self,
        obstacle_ranges: FloatArray,
        obstacle: BoolArray,
        free: BoolArray,
        n_obstacle: int,
        n_free: int,
        readings: tuple[Any, ...],
    ) -> None:
        # The caller passes read-only arrays.
        self.obstacle_ranges = obstacle_ranges
        self.obstacle = obstacle
        self.free = free
        self.n_obstacle = n_obstacle
        self.n_free = n_free
        self.readings = readings
        self._counts: InvalidBeamCounts | None = None
        self._usable: BoolArray | None = None

    def usable(self) -> BoolArray:
        """``obstacle | free``, computed on the first call and cached."""
        usable = self._usable
        if usable is None:
            usable = self.obstacle
            if self.n_free:
                usable = self.obstacle | self.free
                usable.flags.writeable = False
            self._usable = usable
        return usable

    def counts(self) -> InvalidBeamCounts:
        """The :class:`InvalidBeamCounts`, computed on the first call and cached."""
        counts = self._counts
        if counts is None:
            masked, *kinds = self.readings
            nan, positive_inf, negative_inf, below, at, above = (
                kind if type(kind) is int else 0 if kind is None else int(np.count_nonzero(kind))
                for kind in kinds
            )
            counts = self._counts = InvalidBeamCounts(
                n_beams=int(self.obstacle.shape[0]),
                masked=masked,
                nan=nan,
                inf=positive_inf + negative_inf,
                positive_inf=positive_inf,
                below_min=below,
                at_max=at,
                above_max=above,
                n_obstacle=self.n_obstacle,
                n_free=self.n_free,
            )
        return counts


def _real_array(value: ArrayLike, name: str, expected: str, expected_dtype: str) -> AnyArray:
    """``numpy.asarray(value)`` of an integer or floating dtype, or InvalidParameterError."""
    try:
        raw = np.asarray(value)
    except (TypeError, ValueError) as error:
        raise InvalidParameterError(f"{name}: got {value!r}, expected {expected}") from error
    if raw.dtype.kind not in _NUMERIC_KINDS:
        raise InvalidParameterError(
            f"{name}: got an array of dtype {raw.dtype}, expected {expected_dtype}"
        )
    return raw


@functools.lru_cache(maxsize=8)
def _doubles(count: int) -> struct.Struct:
    """The packer of ``count`` native doubles (one per beam count a robot's LIDARs give)."""
    return struct.Struct(f"={count}d")


def _as_ranges(ranges: ArrayLike) -> FloatArray:
    """Return the ranges as a read-only 1-D float64 copy; NaN and ±inf are kept."""
    if (
        type(ranges) is np.ndarray
        and ranges.dtype is _FLOAT64
        and ranges.ndim == 1
        and ranges.shape[0]
    ):
        array: FloatArray = ranges.copy()  # the fast path of a float64 array
        array.setflags(write=False)  # (half the cost of flags.writeable = False)
        return array
    if (
        type(ranges) is np.ndarray
        and ranges.dtype is _FLOAT32
        and ranges.ndim == 1
        and ranges.shape[0]
    ):
        # A float32[] as rosbags and hnbf.robots.ros.scan_wire give it: widened exactly.
        array = ranges.astype(np.float64)
        array.setflags(write=False)
        return array
    if isinstance(ranges, (tuple, list)) and ranges and type(ranges[0]) is float:
        # A message's float32[] as rospy gives it: a sequence of Python floats. One
        # struct.pack of N doubles packs it three times faster than array("d") and numpy.asarray
        # (into immutable bytes: the array is read-only), and refuses None, strings and nested
        # sequences (struct.error), which then take the general path below and its typed error.
        try:
            packed: FloatArray = np.frombuffer(
                _doubles(len(ranges)).pack(*ranges), dtype=np.float64
            )
        except (struct.error, TypeError, OverflowError):
            pass
        else:
            return packed
    raw = _real_array(
        ranges,
        "ranges",
        "a 1-D sequence of real numbers [m]",
        "real numbers [m] (float32 or float64, as in sensor_msgs/LaserScan)",
    )
    if raw.ndim != 1:
        raise InvalidParameterError(
            f"ranges: got an array of shape {raw.shape}, expected a 1-D array of one range "
            "per beam; pass one scan at a time"
        )
    if raw.shape[0] == 0:
        raise InvalidParameterError(
            "ranges: got an empty array, expected at least one beam; report a scan without "
            "returns as +inf ranges"
        )
    if raw.dtype is _FLOAT64 and isinstance(ranges, (tuple, list)):
        array = raw  # made from the sequence, shared with nobody: no copy needed
    else:
        array = np.array(raw, dtype=np.float64)  # a copy, so the caller cannot mutate it
    array.flags.writeable = False
    return array


def _scalar(value: Any, name: str) -> float:
    """:func:`as_scalar`, with a fast path for a finite plain float; too large an int raises
    :class:`InvalidParameterError` too."""
    if type(value) is float and value - value == 0.0:  # x − x is NaN for ±inf and NaN
        return value
    if type(value) is int and -_INT_LIMIT < value < _INT_LIMIT:  # a stamp's sec and nsec
        return float(value)
    try:
        return as_scalar(value, name)
    except OverflowError as error:
        raise InvalidParameterError(f"{name}: got {value!r}, expected a finite number") from error


def _as_mask(valid: ArrayLike, n_beams: int) -> BoolArray:
    """Return the ``valid=`` mask as a read-only boolean copy of length ``n_beams``."""
    try:
        raw = np.asarray(valid)
    except (TypeError, ValueError) as error:
        raise InvalidParameterError(
            f"valid: got {valid!r}, expected a boolean array of one flag per beam"
        ) from error
    if raw.dtype.kind != "b":
        raise InvalidParameterError(
            f"valid: got an array of dtype {raw.dtype}, expected dtype bool (True: the beam "
            "holds a reading); convert 0/1 flags with numpy.asarray(flags, dtype=bool)"
        )
    if raw.shape != (n_beams,):
        raise DimensionError(
            f"valid: got shape {raw.shape}, expected ({n_beams},), one flag per beam"
        )
    mask: BoolArray = np.array(raw, dtype=np.bool_)
    mask.flags.writeable = False
    return mask


def _as_pose(sensor_pose: ArrayLike, range_max: float) -> tuple[float, float, float]:
    """Return the sensor mount pose as a tuple (x [m], y [m], yaw [rad]) of finite floats,
    such that every point within ``range_max`` of the sensor has finite coordinates."""
    pose: Any = sensor_pose
    if type(pose) is tuple and len(pose) == 3:
        x, y, yaw = pose
        if type(x) is float and type(y) is float and type(yaw) is float:
            _check_pose(x, y, yaw, range_max)
            return (x, y, yaw)
    raw = _real_array(
        sensor_pose, "sensor_pose", "(x [m], y [m], yaw [rad])", "real numbers (x, y, yaw)"
    )
    if raw.shape != (3,):
        raise DimensionError(
            f"sensor_pose: got shape {raw.shape}, expected (3,): (x [m], y [m], yaw [rad])"
        )
    x, y, yaw = (float(value) for value in raw.tolist())
    _check_pose(x, y, yaw, range_max)
    return (x, y, yaw)


def _check_pose(x: float, y: float, yaw: float, range_max: float) -> None:
    """Raise InvalidParameterError unless the pose plus ``range_max`` [m] stays finite."""
    if not math.isfinite(abs(x) + abs(y) + 2.0 * range_max + abs(yaw)):
        raise InvalidParameterError(
            f"sensor_pose: got ({x}, {y}, {yaw}), expected finite numbers whose offset "
            f"plus range_max = {range_max} m stays finite"
        )


def _check_rule(value: object, name: str, allowed: frozenset[str]) -> None:
    if not isinstance(value, str) or value not in allowed:
        choices = ", ".join(repr(rule) for rule in sorted(allowed))
        raise InvalidParameterError(f"{name}: got {value!r}, expected one of {choices}")


class LaserScan:
    """One immutable sweep of a planar LIDAR, laid out as ROS ``sensor_msgs/LaserScan``.

    Beam k (k = 0 … N−1) points at α_k = ``angle_min`` + k·``angle_increment``
    [rad] in the sensor frame, counter-clockwise about +z (REP 103), and reads the
    range r_k [m]. Each beam is an obstacle, free or invalid (see the module
    docstring for the full table); obstacle beams give the robot-frame points
    z_k = (x_s, y_s) + R(ψ)·r_k (cos α_k, sin α_k), the vectors R(−θ)(m − s) of Fig. 1,
    with ``sensor_pose`` = (x_s, y_s, ψ).

    Why the defaults are what they are. hnbf's three real recordings
    (``../shared/data/real_scans``: a ROS 1 bag of 360 scans × 681 beams and two
    BreezySLAM logs of 756 and 641 scans × 682 beams, all Hokuyo URG-04LX, 1,197,914
    readings) were counted:

    * ``below_min="invalid"``. 524,847 readings are exactly 0 (bag 12,699 = 5.2 %,
      exp1 270,531 = 52.5 %, exp2 241,617 = 55.3 %) and 25,829 are URG error codes
      of 1–19 mm (643, 14,391, 10,795). No file holds a real return below 0.225 m
      (shortest: 0.286, 0.250, 0.225 m). Zeros crowd the ends of the fan, which
      the robot's body or a mask blocks (88–89 % of the readings of the first and
      last 70 beams of the BreezySLAM logs, 10.5 % in the bag), but 58–67 % of all
      zeros lie elsewhere: 3.8 % (bag) and 43–46 % (BreezySLAM) of the other beams
      read 0, next to valid returns at a median of
      1.6 m (bag) and 2.0–2.05 m (BreezySLAM), 0.34–4.34 m from the 5th to the 95th
      percentile. A zero is thus "no usable return", not "too close": ``"obstacle"``
      would put a point 2 cm from the sensor in 312 of the 360 bag scans and in all
      1,397 BreezySLAM scans, and reading 0 as free would claim free space next to
      a return closer than 0.5 m (2,678 such zeros). Use ``"obstacle"`` for a driver
      that writes 0 or a small value for "object too close".
    * ``at_max="obstacle"``. No reading of any file equals ``range_max``, so the
      data give no sign that these drivers use it as a code. A reading at
      ``range_max`` is what a real object there returns, so an obstacle point never
      hides one, and it lies ``range_max`` away from the sensor, far outside the
      safety distance. It is also what hnbf did before (the limits were inclusive).
      Use ``"free"`` for a simulator or driver that writes ``range_max`` for "no
      return", ``"invalid"`` when it means a failed reading.
    * ``above_max="invalid"``. No reading of any file exceeds ``range_max``; the
      message definition says such values "should be discarded", and drivers that
      code failures as large numbers exist, which ``"free"`` would turn into free
      space. Use ``"free"`` for a driver that reports far returns beyond the rated
      range.

    With these defaults the three recordings are classified exactly as before.

    Args:
        ranges: the N ranges [m], 1-D, float32 or float64 (integers are accepted);
            NaN and ±inf are allowed (see the table).
        angle_min: angle of beam 0 in the sensor frame [rad], finite.
        angle_increment: angle between consecutive beams [rad], finite and > 0.
        range_min: smallest range the sensor measures [m], finite and ≥ 0.
        range_max: largest range the sensor measures [m], finite and > ``range_min``.
        time: acquisition time of the scan [s] (the message's ``header.stamp``),
            finite, or None when unknown.
        valid: optional boolean mask of length N, as some simulators report; a
            False beam is invalid whatever it reads, a True beam is classified by
            its reading.
        sensor_pose: the LIDAR's mount pose (x [m], y [m], yaw [rad]) in the robot
            frame; (0, 0, 0) puts it at the robot's reference point, looking forward.
        below_min: what a finite reading below ``range_min`` (0 included) means,
            ``"invalid"`` or ``"obstacle"`` (a point at ``range_min``).
        at_max: what a reading equal to ``range_max`` means, ``"obstacle"``
            (a point at that range), ``"free"`` or ``"invalid"``.
        above_max: what a finite reading above ``range_max`` means, ``"invalid"``
            or ``"free"``.
        angle_max: angle of the last beam [rad] (the message's ``angle_max``), or None. When
            given, the beam count must match it: (angle_max − angle_min) / angle_increment + 1
            beams, within one beam (drivers differ by one on whether angle_max is the last
            beam or one past it). See :func:`check_beam_geometry`.

    Raises:
        InvalidParameterError: if ``ranges`` is not a non-empty 1-D real array, a
            scalar parameter is non-finite or out of its range, ``valid`` is not
            boolean, or a rule is not one of its choices.
        ScanIntegrityError: if the beams span more than 2π, or the beam count contradicts
            ``angle_max`` (a subclass of :class:`~hnbf.InvalidParameterError`).
        DimensionError: if ``valid`` does not have one flag per beam, or
            ``sensor_pose`` does not have 3 entries.

    Example:
        >>> import math
        >>> scan = LaserScan([1.0, float("nan"), -math.inf, math.inf, 0.0],
        ...                  angle_min=0.0, angle_increment=math.pi / 4,
        ...                  range_min=0.1, range_max=5.0)
        >>> scan.n_valid, scan.n_free, scan.invalid_counts.n_invalid
        (2, 1, 2)
        >>> scan.obstacle_ranges.tolist()
        [1.0, inf, 0.1, inf, inf]
    """

    __slots__ = (
        "_above_max",
        "_angle_increment",
        "_angle_min",
        "_at_max",
        "_below_min",
        "_classes",
        "_mask",
        "_points",
        "_range_max",
        "_range_min",
        "_ranges",
        "_sensor_pose",
        "_time",
    )

    _ranges: FloatArray
    _angle_min: float
    _angle_increment: float
    _range_min: float
    _range_max: float
    _time: float | None
    _mask: BoolArray | None
    _sensor_pose: tuple[float, float, float]
    _below_min: BelowMinRule
    _at_max: AtMaxRule
    _above_max: AboveMaxRule
    _classes: _Classes | None
    _points: FloatArray | None

    def __init__(
        self,
        ranges: ArrayLike,
        angle_min: float,
        angle_increment: float,
        range_min: float,
        range_max: float,
        time: float | None = None,
        *,
        valid: ArrayLike | None = None,
        sensor_pose: ArrayLike = _ORIGIN,
        below_min: BelowMinRule = "invalid",
        at_max: AtMaxRule = "obstacle",
        above_max: AboveMaxRule = "invalid",
        angle_max: float | None = None,
    ) -> None:
        array = _as_ranges(ranges)
        angle_min_ = _scalar(angle_min, "angle_min")
        increment = _scalar(angle_increment, "angle_increment")
        if increment <= 0.0:
            raise InvalidParameterError(
                f"angle_increment: got {increment} rad, expected a positive number; beams "
                "must be ordered counter-clockwise (reverse the ranges of a clockwise sensor)"
            )
        range_min_ = _scalar(range_min, "range_min")
        if range_min_ < 0.0:
            raise InvalidParameterError(
                f"range_min: got {range_min_} m, expected a non-negative number"
            )
        range_max_ = _scalar(range_max, "range_max")
        if range_max_ <= range_min_:
            raise InvalidParameterError(
                f"range_max: got {range_max_} m, expected a value > range_min = {range_min_} m"
            )
        if not math.isfinite(increment * (array.shape[0] - 1) + angle_min_):
            raise InvalidParameterError(
                f"angle_increment: got {increment} rad for {array.shape[0]} beams from "
                f"angle_min = {angle_min_} rad, expected beam angles that are finite numbers"
            )
        check_beam_geometry(array.shape[0], angle_min_, increment, angle_max)
        time_ = None if time is None else _scalar(time, "time")
        # Identity with the interned defaults is the fast path; any other object, an
        # equal string included, goes through the full check.
        if below_min is not _INVALID:
            _check_rule(below_min, "below_min", _BELOW_MIN_RULES)
        if at_max is not _OBSTACLE:
            _check_rule(at_max, "at_max", _AT_MAX_RULES)
        if above_max is not _INVALID:
            _check_rule(above_max, "above_max", _ABOVE_MAX_RULES)
        pose = _ORIGIN if sensor_pose is _ORIGIN else _as_pose(sensor_pose, range_max_)
        mask = None if valid is None else _as_mask(valid, array.shape[0])

        # The slots' own setters: a third cheaper than object.__setattr__, which __setattr__'s
        # refusal leaves as the other way in.
        _SET_RANGES(self, array)
        _SET_ANGLE_MIN(self, angle_min_)
        _SET_ANGLE_INCREMENT(self, increment)
        _SET_RANGE_MIN(self, range_min_)
        _SET_RANGE_MAX(self, range_max_)
        _SET_TIME(self, time_)
        _SET_MASK(self, mask)
        _SET_SENSOR_POSE(self, pose)
        _SET_BELOW_MIN(self, below_min)
        _SET_AT_MAX(self, at_max)
        _SET_ABOVE_MAX(self, above_max)
        _SET_CLASSES(self, None)
        _SET_POINTS(self, None)

    def __setattr__(self, name: str, value: object) -> None:
        raise AttributeError(f"LaserScan is immutable: cannot set {name!r}; build a new scan")

    def __delattr__(self, name: str) -> None:
        raise AttributeError(f"LaserScan is immutable: cannot delete {name!r}")

    def __reduce__(self) -> tuple[Any, tuple[Any, ...]]:
        # Rebuild through __init__, because __setattr__ refuses the default slot restore.
        return (
            _restore,
            (
                self._ranges,
                self._angle_min,
                self._angle_increment,
                self._range_min,
                self._range_max,
                self._time,
                self._mask,
                self._sensor_pose,
                self._below_min,
                self._at_max,
                self._above_max,
            ),
        )

    def __repr__(self) -> str:
        time = "None" if self._time is None else f"{self._time:.6f}"
        return (
            f"LaserScan(n_beams={self.n_beams}, n_valid={self.n_valid}, n_free={self.n_free}, "
            f"angle_min={self._angle_min:.6g}, angle_increment={self._angle_increment:.6g}, "
            f"range_min={self._range_min:.6g}, range_max={self._range_max:.6g}, time={time}, "
            f"sensor_pose=({', '.join(f'{v:.6g}' for v in self._sensor_pose)}), "
            f"below_min={self._below_min!r}, at_max={self._at_max!r}, "
            f"above_max={self._above_max!r})"
        )

    # ------------------------------------------------------------------ fields
    @property
    def ranges(self) -> FloatArray:
        """The N measured ranges [m] as given, a read-only float64 array (every beam)."""
        return self._ranges

    @property
    def angle_min(self) -> float:
        """Angle of beam 0 in the sensor frame [rad]."""
        return self._angle_min

    @property
    def angle_increment(self) -> float:
        """Angle between consecutive beams [rad], > 0."""
        return self._angle_increment

    @property
    def angle_max(self) -> float:
        """Angle of the last beam, ``angle_min`` + (N−1)·``angle_increment`` [rad]."""
        return self._angle_min + (self.n_beams - 1) * self._angle_increment

    @property
    def range_min(self) -> float:
        """Smallest range the sensor measures [m]."""
        return self._range_min

    @property
    def range_max(self) -> float:
        """Largest range the sensor measures [m]."""
        return self._range_max

    @property
    def time(self) -> float | None:
        """Acquisition time [s], or None when unknown."""
        return self._time

    @property
    def sensor_pose(self) -> tuple[float, float, float]:
        """The LIDAR's mount pose (x [m], y [m], yaw [rad]) in the robot frame."""
        return self._sensor_pose

    @property
    def valid(self) -> BoolArray | None:
        """The ``valid=`` mask as given (read-only), or None when the scan has none."""
        return self._mask

    @property
    def below_min(self) -> BelowMinRule:
        """The rule for finite readings below ``range_min``: "invalid" or "obstacle"."""
        return self._below_min

    @property
    def at_max(self) -> AtMaxRule:
        """The rule for readings equal to ``range_max``: "obstacle", "free" or "invalid"."""
        return self._at_max

    @property
    def above_max(self) -> AboveMaxRule:
        """The rule for finite readings above ``range_max``: "invalid" or "free"."""
        return self._above_max

    # ---------------------------------------------------------- classification
    def _classify(self) -> _Classes:
        """Classify every beam (once; the result is cached)."""
        classes = self._classes
        if classes is not None:
            return classes
        classes = self._compute_classes()
        _SET_CLASSES(self, classes)
        return classes

    def _in_range_limit(self) -> float:
        """The in-range beams' bound, range_min ≤ r_k < range_max (1 − 2⁻²²) [m]."""
        range_max = self._range_max
        return range_max - range_max * _AT_MAX_RTOL

    def _whole_classes(self, both: BoolArray, n_in: int, n_positive_inf: int) -> _Classes | None:
        """The classes of the compiled masks ``both`` (in range, +inf) and their counts when
        they are the whole classification (no ``valid=`` mask, every beam in range or +inf),
        else None."""
        ranges = self._ranges
        if self._mask is not None or n_in + n_positive_inf != ranges.shape[0]:
            return None
        both.setflags(write=False)  # before the rows are taken, which inherit it
        return _common_classes(ranges, both[0], both[1], n_in, n_positive_inf)

    def _adopt_masks(self, both: BoolArray, n_in: int, n_positive_inf: int) -> bool:
        """Keep the classification of the compiled masks ``both`` and counts
        (:func:`~hnbf.robots.laser_scan_jit.classify`'s (2, N) masks, in range and +inf),
        whole or not (:meth:`_classes_of`). Returns whether it is the whole one: no ``valid=``
        mask, and every beam in range or +inf."""
        _SET_CLASSES(self, self._classes_of(both, n_in, n_positive_inf))
        return self._mask is None and n_in + n_positive_inf == self._ranges.shape[0]

    def _compute_classes(self) -> _Classes:
        ranges = self._ranges
        n = int(ranges.shape[0])
        range_min, max_low = self._range_min, self._in_range_limit()
        kernel = _KERNELS[0] if _KERNELS else _classify_kernel()
        if kernel is not None:
            # One compiled pass: the same booleans and counts as the NumPy lines below. Both
            # masks are rows of one array, made read-only at once (0.3 µs a flag write).
            both = np.empty((2, n), np.bool_)
            n_in, n_positive_inf = kernel(ranges, range_min, max_low, both)
            return self._classes_of(both, n_in, n_positive_inf)
        # NaN compares False, so in_range holds neither NaN nor ±inf.
        in_range = ranges >= range_min
        in_range &= ranges < max_low
        positive_inf = ranges == math.inf
        if self._mask is None:
            count = np.count_nonzero
            n_in = int(count(in_range))
            n_positive_inf = int(count(positive_inf)) if n_in < n else 0
            if n_in + n_positive_inf == n:
                in_range.flags.writeable = positive_inf.flags.writeable = False
                return _common_classes(ranges, in_range, positive_inf, n_in, n_positive_inf)
        return self._partial_classes(in_range, positive_inf)

    def _classes_of(self, both: BoolArray, n_in: int, n_positive_inf: int) -> _Classes:
        """The classes of the compiled (2, N) masks ``both`` (in range, +inf:
        :func:`~hnbf.robots.laser_scan_jit.classify`) and their counts."""
        whole = self._whole_classes(both, n_in, n_positive_inf)
        return self._partial_classes(both[0], both[1]) if whole is None else whole

    def _partial_classes(self, in_range: BoolArray, positive_inf: BoolArray) -> _Classes:
        """The classes of a scan with other readings than in range and +inf, or with a
        ``valid=`` mask, from its in-range and +inf masks (which it changes in place)."""
        ranges = self._ranges
        n = int(ranges.shape[0])
        range_min, range_max = self._range_min, self._range_max
        tolerance = range_max * _AT_MAX_RTOL
        max_low = range_max - tolerance
        mask = self._mask
        count = np.count_nonzero
        max_high = min(range_max + tolerance, _FLOAT_MAX)  # +inf is never "at range_max"
        low = ranges < range_min  # −inf and finite readings below range_min
        high = ranges >= max_low  # +inf and finite readings at or above range_max
        nan = in_range | low
        nan |= high
        np.logical_not(nan, out=nan)
        if mask is not None:
            for kind in (in_range, positive_inf, low, high, nan):
                kind &= mask
        obstacle = in_range
        at_min: BoolArray | None = None  # obstacle beams whose point lies at range_min
        negative_inf: BoolArray | None = None
        below: BoolArray | None = None
        if count(low):
            negative_inf = ranges == -math.inf
            if mask is not None:
                negative_inf &= mask
            below = low ^ negative_inf
            at_min = low if self._below_min == "obstacle" else negative_inf
            obstacle |= at_min
        free = positive_inf
        at: BoolArray | None = None
        above: BoolArray | None = None
        if count(high) > count(positive_inf):
            at = high & (ranges <= max_high)
            above = high ^ at
            above ^= positive_inf  # finite readings above range_max only
            if self._at_max == "obstacle":
                obstacle |= at
            elif self._at_max == "free":
                free = free | at
            if self._above_max == "free":
                free = free | above

        obstacle_ranges = np.where(obstacle, ranges, math.inf)
        if at_min is not None:
            np.putmask(obstacle_ranges, at_min, range_min)
        readings = (
            0 if mask is None else n - int(count(mask)),
            nan,
            positive_inf,
            negative_inf,
            below,
            at,
            above,
        )
        for array in (obstacle_ranges, obstacle, free):
            array.flags.writeable = False
        return _Classes(
            obstacle_ranges, obstacle, free, int(count(obstacle)), int(count(free)), readings
        )

    @property
    def obstacle_ranges(self) -> FloatArray:
        """Read-only float64 array of N ranges [m]: r_k for obstacle beams, +inf otherwise.

        −inf readings (and below-``range_min`` readings under ``below_min="obstacle"``)
        are replaced by ``range_min``. Free and invalid beams read +inf, so a filter
        can form r_k(r_k − 2 l cos α_k) over all beams without a gather.
        """
        return self._classify().obstacle_ranges

    @property
    def valid_mask(self) -> BoolArray:
        """Read-only boolean array, True for each obstacle beam (the beams of :meth:`points`)."""
        return self._classify().obstacle

    @property
    def free_mask(self) -> BoolArray:
        """Read-only boolean array, True for each free beam (no return within range)."""
        return self._classify().free

    @property
    def usable_mask(self) -> BoolArray:
        """Read-only boolean array, ``valid_mask | free_mask``; False marks invalid beams."""
        return self._classify().usable()

    @property
    def invalid_counts(self) -> InvalidBeamCounts:
        """Beams counted by reading (masked, NaN, ±inf, below, at and above the limits)
        and by class (obstacle, free)."""
        return self._classify().counts()

    @property
    def n_beams(self) -> int:
        """Number of beams N."""
        return int(self._ranges.shape[0])

    @property
    def n_valid(self) -> int:
        """Number of obstacle beams, the points of :meth:`points`."""
        return self._classify().n_obstacle

    @property
    def n_free(self) -> int:
        """Number of free beams."""
        return self._classify().n_free

    @property
    def n_usable(self) -> int:
        """Number of usable beams (obstacle or free); N − n_usable are invalid."""
        classes = self._classify()
        return classes.n_obstacle + classes.n_free

    @property
    def valid_fraction(self) -> float:
        """Share of obstacle beams, n_valid / N, in [0, 1]."""
        return self._classify().n_obstacle / self.n_beams

    # ---------------------------------------------------------------- geometry
    def angles(self) -> FloatArray:
        """Return the sensor-frame angles α_k = ``angle_min`` + k·``angle_increment`` [rad]."""
        return _beam_angles(self._ranges.shape[0], self._angle_min, self._angle_increment)

    def valid_ranges(self) -> FloatArray:
        """Return the ranges [m] of the obstacle beams, in beam order (−inf as ``range_min``)."""
        classes = self._classify()
        valid: FloatArray = classes.obstacle_ranges[classes.obstacle]
        return valid

    def valid_angles(self) -> FloatArray:
        """Return the sensor-frame angles [rad] of the obstacle beams, in beam order."""
        valid: FloatArray = self.angles()[self._classify().obstacle]
        return valid

    def points(self) -> FloatArray:
        """Return the robot-frame points of the obstacle beams [m].

        Beam k gives z_k = (x_s, y_s) + R(ψ)·r_k (cos α_k, sin α_k) with
        ``sensor_pose`` = (x_s, y_s, ψ): the measurements R(−θ)(m − s) of Fig. 1.
        The (n_valid, 2) float64 array is computed on the first call, cached and
        read-only.
        """
        points = self._points
        if points is None:
            x, y, yaw = self._sensor_pose
            classes = self._classify()
            obstacle = classes.obstacle
            cos, sin = _directions(self.n_beams, self._angle_min, self._angle_increment, yaw)
            kernel = _KERNELS[1]
            if kernel is not None:
                points = np.empty((classes.n_obstacle, 2), dtype=np.float64)
                kernel(classes.obstacle_ranges, obstacle, cos, sin, x, y, points)
            else:
                ranges = classes.obstacle_ranges[obstacle]
                points = np.empty((ranges.shape[0], 2), dtype=np.float64)
                np.multiply(ranges, cos[obstacle], out=points[:, 0])
                np.multiply(ranges, sin[obstacle], out=points[:, 1])
                if x != 0.0:
                    points[:, 0] += x
                if y != 0.0:
                    points[:, 1] += y
            points.flags.writeable = False
            object.__setattr__(self, "_points", points)
        return points

    # ------------------------------------------------------------------ health
    def check(
        self,
        min_valid_fraction: float = 0.1,
        *,
        no_return_is_fault: bool = False,
    ) -> bool:
        """Warn when too few beams give a point, which signals a sensor fault.

        The healthy share is n_valid / n_considered. By default free beams (+inf,
        and those the ``at_max``/``above_max`` rules make free) are left out of
        n_considered, because a robot in open space legitimately sees nothing on
        most beams; a scan made only of free beams is therefore healthy. Invalid
        beams always count against the scan. −inf beams are obstacles at
        ``range_min`` and count as healthy (before sensor semantics they were
        invalid).

        Args:
            min_valid_fraction: smallest acceptable healthy share, in [0, 1].
            no_return_is_fault: count free beams as faulty too (for sensors that
                always see a wall, or drivers that report failures as +inf).

        Returns:
            True when the scan is healthy, False after warning.

        Warns:
            SensorWarning: when the healthy share is below ``min_valid_fraction``.

        Raises:
            InvalidParameterError: if ``min_valid_fraction`` is not in [0, 1].
        """
        threshold = as_scalar(min_valid_fraction, "min_valid_fraction")
        if not 0.0 <= threshold <= 1.0:
            raise InvalidParameterError(
                f"min_valid_fraction: got {threshold}, expected a number in [0, 1]"
            )
        counts = self.invalid_counts
        considered = counts.n_beams if no_return_is_fault else counts.n_beams - counts.n_free
        if considered == 0:
            return True
        share = counts.n_valid / considered
        if share >= threshold:
            return True
        time = "unknown time" if self._time is None else f"t = {self._time:.6f} s"
        warnings.warn(
            f"LaserScan at {time}: got {counts.n_valid} valid beams out of {considered} "
            f"({share:.1%}), expected at least {threshold:.1%}; {counts.n_invalid} invalid "
            f"beams, {counts.n_free} free; readings: {counts.masked} masked by valid=, "
            f"{counts.nan} NaN, {counts.inf} ±inf, {counts.below_min} below range_min "
            f"{self._range_min} m (below_min={self._below_min!r}), {counts.at_max} at "
            f"range_max (at_max={self._at_max!r}), {counts.above_max} above range_max "
            f"{self._range_max} m (above_max={self._above_max!r}). "
            "Check the sensor (blocked window, driver fault) before trusting this scan.",
            SensorWarning,
            stacklevel=2,
        )
        return False

    # ------------------------------------------------------------- conversion
    def with_ranges(self, ranges: ArrayLike, time: float | None = None) -> LaserScan:
        """This scan's sweep read again: new ``ranges`` [m] taken at ``time`` [s], the rest
        (angles, range limits, ``valid=`` mask, sensor pose, reading rules) this scan's.

        It is ``LaserScan(ranges, s.angle_min, s.angle_increment, s.range_min, s.range_max,
        time, valid=s.valid, sensor_pose=s.sensor_pose, below_min=s.below_min,
        at_max=s.at_max, above_max=s.above_max)`` for this scan ``s``, bit for bit, with
        only the ranges and the time checked: a driver's scans share everything else, which
        this scan's construction checked once (a LaserScan, not a subclass, is returned).

        Raises:
            InvalidParameterError: for ranges that :class:`LaserScan` refuses (not a 1-D
                array of real numbers) or a time that is not finite.
            DimensionError: if ``ranges`` does not have one reading per beam of this scan.
        """
        array = _as_ranges(ranges)
        count = self._ranges.shape[0]
        if array.shape[0] != count:
            raise DimensionError(
                f"ranges: got {array.shape[0]} readings, expected {count}, one per beam of the "
                "scan whose sweep they read again; build a LaserScan for another beam count"
            )
        time_ = None if time is None else _scalar(time, "time")
        scan = _new(LaserScan)
        _SET_RANGES(scan, array)
        _SET_ANGLE_MIN(scan, self._angle_min)
        _SET_ANGLE_INCREMENT(scan, self._angle_increment)
        _SET_RANGE_MIN(scan, self._range_min)
        _SET_RANGE_MAX(scan, self._range_max)
        _SET_TIME(scan, time_)
        _SET_MASK(scan, self._mask)
        _SET_SENSOR_POSE(scan, self._sensor_pose)
        _SET_BELOW_MIN(scan, self._below_min)
        _SET_AT_MAX(scan, self._at_max)
        _SET_ABOVE_MAX(scan, self._above_max)
        _SET_CLASSES(scan, None)
        _SET_POINTS(scan, None)
        return scan

    @classmethod
    def from_message(
        cls,
        msg: Any,
        *,
        valid: ArrayLike | None = None,
        sensor_pose: ArrayLike = _ORIGIN,
        below_min: BelowMinRule = "invalid",
        at_max: AtMaxRule = "obstacle",
        above_max: AboveMaxRule = "invalid",
    ) -> LaserScan:
        """Build a scan from any object with the fields of ``sensor_msgs/LaserScan``.

        Works with ROS 1 (``rospy``) and ROS 2 (``rclpy``) messages and with the
        messages that ``rosbags`` deserialises. The stamp ``header.stamp`` may be a
        plain number [s] (as some simulators publish), have ``sec``/``nanosec``
        (ROS 2, rosbags), ``secs``/``nsecs`` (ROS 1) or a ``to_sec()`` method; it
        becomes :attr:`time` [s].

        Args:
            msg: the message; needs ``ranges``, ``angle_min``, ``angle_increment``,
                ``range_min``, ``range_max`` and ``header.stamp``; its ``angle_max``, when
                present, is checked against the beam count (:func:`check_beam_geometry`).
            valid: the per-beam mask, as in :class:`LaserScan`.
            sensor_pose: the LIDAR's mount pose (x [m], y [m], yaw [rad]) in the robot
                frame, as in :class:`LaserScan` (a message does not carry it; it is the
                tf from the base frame to ``header.frame_id``).
            below_min: the rule for readings below ``range_min``, as in :class:`LaserScan`.
            at_max: the rule for readings equal to ``range_max``, as in :class:`LaserScan`.
            above_max: the rule for readings above ``range_max``, as in :class:`LaserScan`.

        Raises:
            InvalidParameterError: if a field is missing (the message names it) or
                holds an invalid value.
            ScanIntegrityError: if the beam count contradicts ``angle_min``, ``angle_max``
                and ``angle_increment``, or the beams span more than 2π.
            DimensionError: if ``valid`` or ``sensor_pose`` has the wrong length.
        """
        try:
            fields = (
                msg.ranges,
                msg.angle_min,
                msg.angle_increment,
                msg.range_min,
                msg.range_max,
            )
        except AttributeError:
            for name in ("ranges", "angle_min", "angle_increment", "range_min", "range_max"):
                if not hasattr(msg, name):
                    raise InvalidParameterError(
                        f"from_message: got a {type(msg).__name__} without the field {name!r}, "
                        "expected a sensor_msgs/LaserScan-like message"
                    ) from None
            raise  # a field whose getter raised AttributeError itself
        return cls(
            *fields,
            _stamp_seconds(msg),
            valid=valid,
            sensor_pose=sensor_pose,
            below_min=below_min,
            at_max=at_max,
            above_max=above_max,
            angle_max=getattr(msg, "angle_max", None),
        )


# LaserScan's slot setters, which its constructor calls, in the order of the names below.
(
    _SET_RANGES,
    _SET_ANGLE_MIN,
    _SET_ANGLE_INCREMENT,
    _SET_RANGE_MIN,
    _SET_RANGE_MAX,
    _SET_TIME,
    _SET_MASK,
    _SET_SENSOR_POSE,
    _SET_BELOW_MIN,
    _SET_AT_MAX,
    _SET_ABOVE_MAX,
    _SET_CLASSES,
    _SET_POINTS,
) = (
    LaserScan.__dict__[slot].__set__
    for slot in (
        "_ranges",
        "_angle_min",
        "_angle_increment",
        "_range_min",
        "_range_max",
        "_time",
        "_mask",
        "_sensor_pose",
        "_below_min",
        "_at_max",
        "_above_max",
        "_classes",
        "_points",
    )
)


def _restore(
    ranges: FloatArray,
    angle_min: float,
    angle_increment: float,
    range_min: float,
    range_max: float,
    time: float | None,
    valid: BoolArray | None,
    sensor_pose: tuple[float, float, float],
    below_min: BelowMinRule,
    at_max: AtMaxRule,
    above_max: AboveMaxRule,
) -> LaserScan:
    """Unpickle a :class:`LaserScan` (module level, so that pickle can find it)."""
    return LaserScan(
        ranges,
        angle_min,
        angle_increment,
        range_min,
        range_max,
        time,
        valid=valid,
        sensor_pose=sensor_pose,
        below_min=below_min,
        at_max=at_max,
        above_max=above_max,
    )


BEAM_COUNT_TOLERANCE = 1.0
"""How many beams the count may differ from (angle_max − angle_min) / angle_increment + 1."""


def check_beam_geometry(
    count: int, angle_min: float, angle_increment: float, angle_max: float | None
) -> None:
    """Check that ``count`` beams from ``angle_min`` every ``angle_increment`` [rad] are a scan.

    The beams may not span more than a turn, (N − 1) Δ ≤ 2π + Δ/2 (a 361-beam scan over
    [−π, π] is one turn with both ends). With ``angle_max`` (the ROS convention: the last
    beam's angle), N must be (angle_max − angle_min) / Δ + 1 within
    :data:`BEAM_COUNT_TOLERANCE` beams: a driver whose increment is wrong by a factor puts
    every obstacle at the wrong angle.

    Raises:
        ScanIntegrityError: naming the numbers when the geometry contradicts itself.
        InvalidParameterError: for a non-finite ``angle_max``.
    """
    if angle_max is not None:
        last = _scalar(angle_max, "angle_max")
        described = (last - angle_min) / angle_increment + 1.0
        if abs(count - described) > BEAM_COUNT_TOLERANCE:
            raise ScanIntegrityError(
                f"ranges: got {count} beams, but angle_min = {angle_min:.6g} rad, angle_max = "
                f"{last:.6g} rad and angle_increment = {angle_increment:.6g} rad "
                f"({math.degrees(angle_increment):.4g}°) describe {described:.1f}; the increment "
                f"the beams imply is {(last - angle_min) / max(count - 1, 1):.6g} rad: check the "
                "driver's angle_increment and angle_max"
            )
    span = (count - 1) * angle_increment
    if span > 2.0 * math.pi + 0.5 * angle_increment:
        raise ScanIntegrityError(
            f"angle_increment: got {count} beams every {angle_increment:.6g} rad "
            f"({math.degrees(angle_increment):.4g}°), which span {span:.6g} rad, more than a "
            f"turn (2π); expected at most {math.floor(2.0 * math.pi / angle_increment) + 1} "
            "beams at this increment: check the driver's angle_increment"
        )


_STAMP_FIELDS: Final = (("sec", "nanosec"), ("secs", "nsecs"))
"""A stamp's (seconds, nanoseconds) fields: ROS 2 and rosbags first, then ROS 1."""


def _stamp_seconds(msg: Any) -> float:
    """Return ``msg.header.stamp`` in seconds: a number, or a ROS 1 / ROS 2 stamp."""
    header = getattr(msg, "header", None)
    stamp = getattr(header, "stamp", None)
    if header is None or stamp is None:
        missing = "header" if header is None else "header.stamp"
        raise InvalidParameterError(
            f"from_message: got a {type(msg).__name__} without the field {missing!r}, "
            "expected a sensor_msgs/LaserScan-like message with a stamped header"
        )
    for sec_name, nsec_name in _STAMP_FIELDS:
        sec = getattr(stamp, sec_name, None)
        nsec = getattr(stamp, nsec_name, None)
        if sec is not None and nsec is not None:
            return (
                _scalar(sec, f"header.stamp.{sec_name}")
                + _scalar(nsec, f"header.stamp.{nsec_name}") * 1e-9
            )
    if isinstance(stamp, (int, float, np.integer, np.floating)) and not isinstance(
        stamp, (bool, np.bool_)
    ):
        return _scalar(stamp, "header.stamp")
    to_sec = getattr(stamp, "to_sec", None)
    if callable(to_sec):
        return _scalar(to_sec(), "header.stamp.to_sec()")
    raise InvalidParameterError(
        f"from_message: got a header.stamp of type {type(stamp).__name__}, expected a number "
        "[s] or a stamp with sec/nanosec (ROS 2), secs/nsecs (ROS 1) or a to_sec() method"
    )
