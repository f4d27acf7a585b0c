"""A planar laser scan in the layout of ROS ``sensor_msgs/LaserScan``.

The LIDAR of Sec. IV returns, for every beam, the vector R(−θ)(m − s) from the
robot centre s to a point m of an obstacle, expressed in the robot frame (Fig. 1).
:class:`LaserScan` holds one such sweep in polar form, exactly as a ROS driver
publishes it, and turns the valid beams into those robot-frame points.

Conventions (REP 103, ``sensor_msgs/LaserScan``):

* beam k is at angle α_k = ``angle_min`` + k·``angle_increment`` [rad], measured
  counter-clockwise about +z, with α = 0 along the sensor's +x axis (forward);
* the range r_k [m] puts the return at the robot-frame point r_k (cos α_k, sin α_k);
* the sensor frame is the robot frame (the LIDAR sits at s, as in Fig. 1).

A beam is *invalid* when its range is NaN, ±inf, below ``range_min`` or above
``range_max`` (the message's own comment says such values "should be discarded").
Following REP 117, +inf means "no return within ``range_max``" (free space), −inf
"too close to measure" and NaN "erroneous reading". Invalid beams are dropped from
:meth:`LaserScan.points` and counted in :attr:`LaserScan.invalid_counts`.

A scan in which most beams that saw *something* are invalid is a sensor fault
(a dirty or blocked window, a driver that lost sync), not an empty world: a safety
filter fed with it would see no obstacles where there may be some. Call
:meth:`LaserScan.check` to emit a :class:`~hnbf.errors.SensorWarning` for such scans.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np

from hnbf._typing import ArrayLike, FloatArray
from hnbf._validation import as_scalar
from hnbf.errors import InvalidParameterError, SensorWarning

__all__ = ["InvalidBeamCounts", "LaserScan"]

_NUMERIC_KINDS = frozenset("fiu")
"""NumPy dtype kinds accepted for ranges: floating point and integers."""


@dataclass(frozen=True)
class InvalidBeamCounts:
    """How many beams of a scan are invalid, and why.

    Each invalid beam is counted once, in the first matching class of the priority
    order NaN > ±inf > below ``range_min`` > above ``range_max``.

    Attributes:
        n_beams: number of beams in the scan.
        nan: beams whose range is NaN (REP 117: erroneous reading).
        inf: beams whose range is +inf or −inf.
        positive_inf: the +inf beams among ``inf`` (REP 117: no return within
            ``range_max``, i.e. free space rather than a fault).
        below_min: finite beams with range < ``range_min``.
        above_max: finite beams with range > ``range_max``.
    """

    n_beams: int
    nan: int
    inf: int
    positive_inf: int
    below_min: int
    above_max: int

    @property
    def n_invalid(self) -> int:
        """Total number of invalid beams."""
        return self.nan + self.inf + self.below_min + self.above_max

    @property
    def n_valid(self) -> int:
        """Number of valid beams."""
        return self.n_beams - self.n_invalid

    @property
    def valid_fraction(self) -> float:
        """Share of valid beams, n_valid / n_beams, in [0, 1]."""
        return self.n_valid / self.n_beams


def _as_ranges(ranges: ArrayLike) -> FloatArray:
    """Return the ranges as a read-only 1-D float64 copy; NaN and ±inf are kept."""
    try:
        raw = np.asarray(ranges)
    except (TypeError, ValueError) as error:
        raise InvalidParameterError(
            f"ranges: got {ranges!r}, expected a 1-D sequence of real numbers [m]"
        ) from error
    if raw.dtype.kind not in _NUMERIC_KINDS:
        raise InvalidParameterError(
            f"ranges: got an array of dtype {raw.dtype}, expected real numbers [m] "
            "(float32 or float64, as in sensor_msgs/LaserScan)"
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
    array = np.array(raw, dtype=np.float64)  # always a copy, so the caller cannot mutate it
    array.flags.writeable = False
    return array


class LaserScan:
    """One immutable sweep of a planar LIDAR, laid out as ROS ``sensor_msgs/LaserScan``.

    Beam k (k = 0 … N−1) points at α_k = ``angle_min`` + k·``angle_increment``
    [rad], counter-clockwise about +z with 0 along the robot's +x axis (REP 103),
    and reads the range r_k [m]. Valid beams (finite, ``range_min`` ≤ r_k ≤
    ``range_max``) give the robot-frame obstacle points r_k (cos α_k, sin α_k), the
    vectors R(−θ)(m − s) of Fig. 1.

    Args:
        ranges: the N ranges [m], 1-D, float32 or float64 (integers are accepted);
            NaN and ±inf are allowed and count as invalid beams.
        angle_min: angle of beam 0 [rad], finite.
        angle_increment: angle between consecutive beams [rad], finite and > 0.
        range_min: smallest valid range [m], finite and ≥ 0.
        range_max: largest valid range [m], finite and > ``range_min``.
        time: acquisition time of the scan [s] (the message's ``header.stamp``),
            finite, or None when unknown.

    Raises:
        InvalidParameterError: if ``ranges`` is not a non-empty 1-D real array, or a
            scalar parameter is non-finite or out of its range.

    Example:
        >>> import math
        >>> scan = LaserScan([1.0, float("nan"), 2.0], angle_min=0.0,
        ...                  angle_increment=math.pi / 2, range_min=0.1, range_max=5.0)
        >>> scan.n_valid, scan.invalid_counts.nan
        (2, 1)
    """

    __slots__ = (
        "_angle_increment",
        "_angle_min",
        "_counts",
        "_points",
        "_range_max",
        "_range_min",
        "_ranges",
        "_time",
        "_valid_mask",
    )

    _ranges: FloatArray
    _angle_min: float
    _angle_increment: float
    _range_min: float
    _range_max: float
    _time: float | None
    _valid_mask: np.ndarray[Any, np.dtype[np.bool_]]
    _counts: InvalidBeamCounts
    _points: FloatArray | None

    def __init__(
        self,
        ranges: ArrayLike,
        angle_min: float,
        angle_increment: float,
        range_min: float,
        range_max: float,
        time: float | None = None,
    ) -> None:
        array = _as_ranges(ranges)
        angle_min_ = as_scalar(angle_min, "angle_min")
        increment = as_scalar(angle_increment, "angle_increment")
        if increment <= 0.0:
            raise InvalidParameterError(
                f"angle_increment: got {increment} rad, expected a positive number; beams "
                "must be ordered counter-clockwise (reverse the ranges of a clockwise sensor)"
            )
        range_min_ = as_scalar(range_min, "range_min")
        if range_min_ < 0.0:
            raise InvalidParameterError(
                f"range_min: got {range_min_} m, expected a non-negative number"
            )
        range_max_ = as_scalar(range_max, "range_max")
        if range_max_ <= range_min_:
            raise InvalidParameterError(
                f"range_max: got {range_max_} m, expected a value > range_min = {range_min_} m"
            )
        time_ = None if time is None else as_scalar(time, "time")

        # Classify every beam once, in the documented priority order.
        is_nan = np.isnan(array)
        is_inf = np.isinf(array)
        finite = ~(is_nan | is_inf)
        with np.errstate(invalid="ignore"):
            below = finite & (array < range_min_)
            above = finite & (array > range_max_)
        valid = finite & ~below & ~above
        valid.flags.writeable = False
        counts = InvalidBeamCounts(
            n_beams=int(array.shape[0]),
            nan=int(np.count_nonzero(is_nan)),
            inf=int(np.count_nonzero(is_inf)),
            positive_inf=int(np.count_nonzero(array == np.inf)),
            below_min=int(np.count_nonzero(below)),
            above_max=int(np.count_nonzero(above)),
        )

        set_ = object.__setattr__
        set_(self, "_ranges", array)
        set_(self, "_angle_min", angle_min_)
        set_(self, "_angle_increment", increment)
        set_(self, "_range_min", range_min_)
        set_(self, "_range_max", range_max_)
        set_(self, "_time", time_)
        set_(self, "_valid_mask", valid)
        set_(self, "_counts", counts)
        set_(self, "_points", None)

    def __setattr__(self, name: str, value: object) -> None:
        raise AttributeError(f"LaserScan is immutable: cannot set {name!r}; build a new scan")

    def __delattr__(self, name: str) -> None:
        raise AttributeError(f"LaserScan is immutable: cannot delete {name!r}")

    def __reduce__(self) -> tuple[type[LaserScan], tuple[Any, ...]]:
        # Rebuild through __init__, because __setattr__ refuses the default slot restore.
        return (
            type(self),
            (
                self._ranges,
                self._angle_min,
                self._angle_increment,
                self._range_min,
                self._range_max,
                self._time,
            ),
        )

    def __repr__(self) -> str:
        time = "None" if self._time is None else f"{self._time:.6f}"
        return (
            f"LaserScan(n_beams={self.n_beams}, n_valid={self.n_valid}, "
            f"angle_min={self._angle_min:.6g}, angle_increment={self._angle_increment:.6g}, "
            f"range_min={self._range_min:.6g}, range_max={self._range_max:.6g}, time={time})"
        )

    # ------------------------------------------------------------------ fields
    @property
    def ranges(self) -> FloatArray:
        """The N measured ranges [m] as a read-only float64 array, invalid beams included."""
        return self._ranges

    @property
    def angle_min(self) -> float:
        """Angle of beam 0 [rad]."""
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
        """Smallest valid range [m]."""
        return self._range_min

    @property
    def range_max(self) -> float:
        """Largest valid range [m]."""
        return self._range_max

    @property
    def time(self) -> float | None:
        """Acquisition time [s], or None when unknown."""
        return self._time

    # ------------------------------------------------------------------ counts
    @property
    def n_beams(self) -> int:
        """Number of beams N."""
        return int(self._ranges.shape[0])

    @property
    def n_valid(self) -> int:
        """Number of valid beams."""
        return self._counts.n_valid

    @property
    def valid_mask(self) -> np.ndarray[Any, np.dtype[np.bool_]]:
        """Read-only boolean array, True for each valid beam (finite, within range limits)."""
        return self._valid_mask

    @property
    def invalid_counts(self) -> InvalidBeamCounts:
        """Invalid beams counted by cause (NaN, ±inf, below ``range_min``, above ``range_max``)."""
        return self._counts

    @property
    def valid_fraction(self) -> float:
        """Share of valid beams, in [0, 1]."""
        return self._counts.valid_fraction

    # ---------------------------------------------------------------- geometry
    def angles(self) -> FloatArray:
        """Return the angles α_k = ``angle_min`` + k·``angle_increment`` [rad] of all N beams."""
        return self._angle_min + self._angle_increment * np.arange(self.n_beams, dtype=np.float64)

    def valid_ranges(self) -> FloatArray:
        """Return the ranges [m] of the valid beams, in beam order."""
        valid: FloatArray = self._ranges[self._valid_mask]
        return valid

    def valid_angles(self) -> FloatArray:
        """Return the angles [rad] of the valid beams, in beam order."""
        valid: FloatArray = self.angles()[self._valid_mask]
        return valid

    def points(self) -> FloatArray:
        """Return the robot-frame points r_k (cos α_k, sin α_k) [m] of the valid beams.

        These are the measurements R(−θ)(m − s) of Fig. 1. The (n_valid, 2) float64
        array is computed on the first call, cached and read-only.
        """
        if self._points is None:
            ranges = self.valid_ranges()
            angles = self.valid_angles()
            points = np.empty((ranges.shape[0], 2), dtype=np.float64)
            np.multiply(ranges, np.cos(angles), out=points[:, 0])
            np.multiply(ranges, np.sin(angles), out=points[:, 1])
            points.flags.writeable = False
            object.__setattr__(self, "_points", points)
            return points
        return self._points

    # ------------------------------------------------------------------ health
    def check(
        self,
        min_valid_fraction: float = 0.1,
        *,
        no_return_is_fault: bool = False,
    ) -> bool:
        """Warn when too few beams are valid, which signals a sensor fault.

        The healthy share is n_valid / n_considered. By default +inf beams (REP 117
        "no return within ``range_max``") are left out of n_considered, because a
        robot in open space legitimately sees nothing on most beams; a scan made
        only of +inf beams is therefore healthy. NaN, −inf, below-``range_min``
        and above-``range_max`` beams always count against the scan.

        Args:
            min_valid_fraction: smallest acceptable healthy share, in [0, 1].
            no_return_is_fault: count +inf beams as faulty too (for sensors that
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
        counts = self._counts
        considered = counts.n_beams if no_return_is_fault else counts.n_beams - counts.positive_inf
        if considered == 0:
            return True
        share = counts.n_valid / considered
        if share >= threshold:
            return True
        time = "unknown time" if self._time is None else f"t = {self._time:.6f} s"
        warnings.warn(
            f"LaserScan at {time}: got {counts.n_valid} valid beams out of {considered} "
            f"({share:.1%}), expected at least {threshold:.1%}; invalid beams: "
            f"{counts.nan} NaN, {counts.inf} ±inf, {counts.below_min} below range_min "
            f"{self._range_min} m, {counts.above_max} above range_max {self._range_max} m. "
            "Check the sensor (blocked window, driver fault) before trusting this scan.",
            SensorWarning,
            stacklevel=2,
        )
        return False

    # ------------------------------------------------------------- conversion
    @classmethod
    def from_message(cls, msg: Any) -> LaserScan:
        """Build a scan from any object with the fields of ``sensor_msgs/LaserScan``.

        Works with ROS 1 (``rospy``) and ROS 2 (``rclpy``) messages and with the
        messages that ``rosbags`` deserialises. The stamp ``header.stamp`` may have
        ``sec``/``nanosec`` (ROS 2), ``secs``/``nsecs`` (ROS 1) or a ``to_sec()``
        method; it becomes :attr:`time` [s].

        Args:
            msg: the message; needs ``ranges``, ``angle_min``, ``angle_increment``,
                ``range_min``, ``range_max`` and ``header.stamp``.

        Raises:
            InvalidParameterError: if a field is missing (the message names it) or
                holds an invalid value.
        """
        values: dict[str, Any] = {}
        for name in ("ranges", "angle_min", "angle_increment", "range_min", "range_max"):
            if not hasattr(msg, name):
                raise InvalidParameterError(
                    f"from_message: got a {type(msg).__name__} without the field {name!r}, "
                    "expected a sensor_msgs/LaserScan-like message"
                )
            values[name] = getattr(msg, name)
        return cls(time=_stamp_seconds(msg), **values)


def _stamp_seconds(msg: Any) -> float:
    """Return ``msg.header.stamp`` in seconds, for ROS 1 and ROS 2 stamp layouts."""
    header = getattr(msg, "header", None)
    stamp = getattr(header, "stamp", None)
    if header is None or stamp is None:
        missing = "header" if header is None else "header.stamp"
        raise InvalidParameterError(
            f"from_message: got a {type(msg).__name__} without the field {missing!r}, "
            "expected a sensor_msgs/LaserScan-like message with a stamped header"
        )
    for sec_name, nsec_name in (("sec", "nanosec"), ("secs", "nsecs")):
        if hasattr(stamp, sec_name) and hasattr(stamp, nsec_name):
            sec = as_scalar(getattr(stamp, sec_name), f"header.stamp.{sec_name}")
            nsec = as_scalar(getattr(stamp, nsec_name), f"header.stamp.{nsec_name}")
            return sec + nsec * 1e-9
    to_sec = getattr(stamp, "to_sec", None)
    if callable(to_sec):
        return as_scalar(to_sec(), "header.stamp.to_sec()")
    raise InvalidParameterError(
        f"from_message: got a header.stamp of type {type(stamp).__name__}, expected one with "
        "sec/nanosec (ROS 2), secs/nsecs (ROS 1) or a to_sec() method"
    )
