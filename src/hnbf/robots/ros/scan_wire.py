"""A ``sensor_msgs/LaserScan`` straight from its bytes: the ROS 1 serialisation and CDR (ROS 2).

``hnbf replay`` reads bags with ``rosbags``, whose deserialisers are generic: a message is
built field by field through nested calls. A scan has one fixed layout, so this module
decodes it with a few :func:`struct.unpack_from` calls and two :func:`numpy.frombuffer`
views, into a :class:`WireLaserScan` with the same field values and types as the message
``rosbags`` gives (Python ints and floats, float32 arrays, a ``str`` frame id), bit for bit.
:func:`ros1_laser_scan` and :func:`cdr_laser_scan` go one step further, straight to the
:class:`~hnbf.LaserScan` that :meth:`~hnbf.LaserScan.from_message` makes of that message (the
float32 ranges widened once, every field read and checked once; a geometry seen before, the
same bytes of angles, limits and beam count, is not checked again: its first scan is read
again with the new ranges and stamp, :meth:`~hnbf.LaserScan.with_ranges`), as ``hnbf replay``
does.
It knows only the standard definition of the message; the caller checks that a connection
has it (:data:`ROS1_LASER_SCAN_MD5`, :data:`ROS2_LASER_SCAN_MD5`). Nothing here imports ROS.

The layouts (every number little endian in ROS 1; CDR by its encapsulation header):

- ROS 1: header (``uint32 seq``, ``time stamp``: two 32-bit words, ``string frame_id``:
  ``uint32`` length and the bytes), seven ``float32`` (``angle_min``, ``angle_max``,
  ``angle_increment``, ``time_increment``, ``scan_time``, ``range_min``, ``range_max``), then
  ``float32[] ranges`` and ``float32[] intensities`` (each a ``uint32`` count and the values).
- CDR: four bytes of encapsulation (``00 01`` little endian, ``00 00`` big endian, two
  option bytes), then from offset 0 of the body: ``int32 sec``, ``uint32 nanosec``,
  ``frame_id`` (``uint32`` length counting its NUL, the bytes, the NUL), padding to a multiple
  of 4, the seven ``float32`` and the two sequences; no ``seq`` in ROS 2's header.
"""

from __future__ import annotations

import struct
import sys
import threading
from typing import Any

import numpy as np

from hnbf.errors import InvalidParameterError
from hnbf.robots.laser_scan import _ORIGIN, LaserScan

__all__ = [
    "ROS1_LASER_SCAN_MD5",
    "ROS2_LASER_SCAN_MD5",
    "WireHeader",
    "WireLaserScan",
    "WireStamp",
    "cdr_laser_scan",
    "decode_cdr_laser_scan",
    "decode_ros1_laser_scan",
    "ros1_laser_scan",
]

ROS1_LASER_SCAN_MD5 = "90c7ef2dc6895d81024acba2ac42f369"
"""The md5sum of ROS 1's standard ``sensor_msgs/LaserScan`` (a bag connection's ``md5sum``)."""

ROS2_LASER_SCAN_MD5 = "27099baaa2e12d02bb113dcaacd7f1db"
"""The ROS 1 style md5sum of ROS 2's standard ``sensor_msgs/msg/LaserScan`` (its header
without ``seq``), as ``rosbags``' ``Typestore.generate_msgdef`` computes it."""

_U32_LE = struct.Struct("<I")
_ROS1_HEAD = struct.Struct("<IiII")  # seq, sec, nanosec, len(frame_id)
_FLOATS_LE = struct.Struct("<7fI")  # the seven float32 and the ranges' count
_FLOATS_BE = struct.Struct(">7fI")
_CDR_HEAD_LE = struct.Struct("<iII")  # sec, nanosec, len(frame_id) with its NUL
_CDR_HEAD_BE = struct.Struct(">iII")
_U32_BE = struct.Struct(">I")
_FLOAT32 = np.dtype(np.float32)
_NATIVE_LITTLE = sys.byteorder == "little"


class WireStamp:
    """``header.stamp``: ``sec`` [s] and ``nanosec`` [ns], as ``builtin_interfaces/Time``."""

    __slots__ = ("nanosec", "sec")

    def __init__(self, sec: int, nanosec: int) -> None:
        self.sec = sec
        self.nanosec = nanosec


class WireHeader:
    """``std_msgs/Header``: ``seq`` (ROS 1 only, None in CDR), ``stamp`` and ``frame_id``."""

    __slots__ = ("frame_id", "seq", "stamp")

    def __init__(self, seq: int | None, stamp: WireStamp, frame_id: str) -> None:
        self.seq = seq
        self.stamp = stamp
        self.frame_id = frame_id


class WireLaserScan:
    """A decoded ``sensor_msgs/LaserScan``: the message's fields, with its names and units
    (angles [rad], times [s], ranges [m]); ``ranges`` and ``intensities`` are float32 arrays,
    read-only views of the bytes (native byte order) or byte-swapped copies (the other one).
    ``intensities``, which the filter does not read, is made on first access."""

    __slots__ = (
        "_at",
        "_buffer",
        "_count",
        "_intensities",
        "_swap",
        "angle_increment",
        "angle_max",
        "angle_min",
        "header",
        "range_max",
        "range_min",
        "ranges",
        "scan_time",
        "time_increment",
    )

    def __init__(
        self,
        header: WireHeader,
        floats: tuple[Any, ...],
        ranges: np.ndarray[Any, np.dtype[np.float32]],
        buffer: bytes | memoryview,
        intensities_at: int,
        intensities_count: int,
        swap: bool,
    ) -> None:
        self.header = header
        (
            self.angle_min,
            self.angle_max,
            self.angle_increment,
            self.time_increment,
            self.scan_time,
            self.range_min,
            self.range_max,
        ) = floats[:7]
        self.ranges = ranges
        self._buffer, self._at, self._count, self._swap = (
            buffer,
            intensities_at,
            intensities_count,
            swap,
        )
        self._intensities: np.ndarray[Any, np.dtype[np.float32]] | None = None

    @property
    def intensities(self) -> np.ndarray[Any, np.dtype[np.float32]]:
        """``float32[] intensities`` (device-specific units)."""
        if self._intensities is None:
            values = np.frombuffer(self._buffer, _FLOAT32, self._count, self._at)
            self._intensities = values.byteswap() if self._swap else values
        return self._intensities


def _refused(kind: str, size: int, why: object) -> InvalidParameterError:
    return InvalidParameterError(
        f"LaserScan message: got {size} bytes of {kind} that do not decode ({why}), expected a "
        "serialised sensor_msgs/LaserScan"
    )


def _arrays(
    data: bytes | memoryview, count: int, pos: int, little: bool, padding: int
) -> tuple[np.ndarray[Any, np.dtype[np.float32]], int, int]:
    """(ranges in native byte order, where the intensities start, how many) of the ``count``
    ranges whose values start at ``pos`` of ``data``; at most ``padding`` bytes may follow the
    intensities. ValueError or struct.error when the counts do not fit the bytes."""
    ranges = np.frombuffer(data, _FLOAT32, count, pos)
    pos += 4 * count
    intensities = (_U32_LE if little else _U32_BE).unpack_from(data, pos)[0]
    pos += 4
    end = pos + 4 * intensities
    if end > len(data):
        raise ValueError(f"{intensities} intensities past the end")
    if len(data) - end > padding:
        raise ValueError(f"{len(data) - end} bytes past its end")
    return (ranges if little == _NATIVE_LITTLE else ranges.byteswap()), pos, intensities


_Ros1Head = tuple[int, int, int, str, int]
"""seq, sec, nanosec, frame_id and where the seven float32 start."""


def _ros1_head(data: bytes | memoryview) -> _Ros1Head:
    """The header of a ROS 1 scan (struct.error, ValueError: it does not fit)."""
    seq, sec, nanosec, length = _ROS1_HEAD.unpack_from(data, 0)
    pos = 16 + length
    if pos > len(data):
        raise ValueError(f"frame_id of {length} bytes past the end")
    frame_id = bytes(data[16:pos]).decode()
    return seq, sec, nanosec, frame_id, pos


_CdrHead = tuple[int, int, str, int]
"""sec, nanosec, frame_id and where the seven float32 start in the body."""


def _cdr_body(data: bytes | memoryview) -> tuple[memoryview, bool]:
    """The body after a plain CDR encapsulation and whether it is little endian.

    Raises:
        InvalidParameterError: for an encapsulation that is not plain CDR.
    """
    if len(data) < 4 or data[0] != 0 or data[1] not in (0, 1):
        raise _refused("CDR", len(data), "not a plain CDR encapsulation header")
    return memoryview(data)[4:], data[1] == 1


def _cdr_head(body: memoryview, little: bool) -> _CdrHead:
    """The header of a CDR scan's body (struct.error, ValueError: it does not fit)."""
    sec, nanosec, length = (_CDR_HEAD_LE if little else _CDR_HEAD_BE).unpack_from(body, 0)
    pos = 12 + length
    if length < 1 or pos > len(body) or body[pos - 1] != 0:
        raise ValueError(f"frame_id of {length} bytes without its NUL")
    frame_id = bytes(body[12 : pos - 1]).decode()
    return sec, nanosec, frame_id, (pos + 3) & -4


def decode_ros1_laser_scan(data: bytes | memoryview) -> WireLaserScan:
    """Decode a ROS 1 serialised ``sensor_msgs/LaserScan`` (the standard definition).

    Args:
        data: the message's bytes (a bag record's data), little endian throughout.

    Returns:
        The message; ``header.stamp`` has ``sec``/``nanosec`` and ``header.seq`` the sequence.

    Raises:
        InvalidParameterError: if the bytes end early, hold more than the message, or the
            frame id is not UTF-8 (the message says which and how many bytes).
    """
    try:
        seq, sec, nanosec, frame_id, pos = _ros1_head(data)
        floats = _FLOATS_LE.unpack_from(data, pos)
        ranges, at, count = _arrays(data, floats[7], pos + 32, True, 0)
    except (struct.error, ValueError) as error:  # UnicodeDecodeError is a ValueError
        raise _refused("ROS 1 serialisation", len(data), error) from None
    header = WireHeader(seq, WireStamp(sec, nanosec), frame_id)
    return WireLaserScan(header, floats, ranges, data, at, count, not _NATIVE_LITTLE)


def decode_cdr_laser_scan(data: bytes | memoryview) -> WireLaserScan:
    """Decode a CDR serialised (ROS 2) ``sensor_msgs/msg/LaserScan`` (the standard definition).

    Args:
        data: the message's bytes with their four-byte encapsulation header (little or big
            endian CDR).

    Returns:
        The message; ``header.seq`` is None (ROS 2's header has none).

    Raises:
        InvalidParameterError: if the encapsulation is not plain CDR, the bytes end early or
            hold more than the message (beyond the padding to a multiple of 4), or the frame
            id is not a NUL-terminated UTF-8 string.
    """
    body, little = _cdr_body(data)
    try:
        sec, nanosec, frame_id, pos = _cdr_head(body, little)
        floats = (_FLOATS_LE if little else _FLOATS_BE).unpack_from(body, pos)
        ranges, at, count = _arrays(body, floats[7], pos + 32, little, 3)
    except (struct.error, ValueError) as error:
        raise _refused("CDR", len(data), error) from None
    header = WireHeader(None, WireStamp(sec, nanosec), frame_id)
    return WireLaserScan(header, floats, ranges, body, at, count, little != _NATIVE_LITTLE)


def ros1_laser_scan(
    data: bytes | memoryview, sensor_pose: tuple[float, float, float] = _ORIGIN
) -> LaserScan:
    """The :class:`~hnbf.LaserScan` of a ROS 1 serialised ``sensor_msgs/LaserScan`` at
    ``sensor_pose`` (x [m], y [m], yaw [rad]): the scan of
    ``LaserScan.from_message(decode_ros1_laser_scan(data), sensor_pose=sensor_pose)``, bit
    for bit, with its errors, in one pass (no :class:`WireLaserScan` in between).

    Raises:
        InvalidParameterError: for bytes that :func:`decode_ros1_laser_scan` refuses, and
            for values that :class:`~hnbf.LaserScan` refuses (a
            :class:`~hnbf.errors.ScanIntegrityError` for a beam count that contradicts the
            angles).
    """
    try:
        _, sec, nanosec, _, pos = _ros1_head(data)
    except (struct.error, ValueError) as error:
        raise _refused("ROS 1 serialisation", len(data), error) from None
    return _scan(data, pos, True, 0, sec, nanosec, sensor_pose, "ROS 1 serialisation")


def cdr_laser_scan(
    data: bytes | memoryview, sensor_pose: tuple[float, float, float] = _ORIGIN
) -> LaserScan:
    """The :class:`~hnbf.LaserScan` of a CDR serialised ``sensor_msgs/msg/LaserScan`` at
    ``sensor_pose`` (x [m], y [m], yaw [rad]): the scan of
    ``LaserScan.from_message(decode_cdr_laser_scan(data), sensor_pose=sensor_pose)``, bit
    for bit, with its errors, in one pass.

    Raises:
        InvalidParameterError: for bytes that :func:`decode_cdr_laser_scan` refuses, and for
            values that :class:`~hnbf.LaserScan` refuses.
    """
    body, little = _cdr_body(data)
    try:
        sec, nanosec, _, pos = _cdr_head(body, little)
    except (struct.error, ValueError) as error:
        raise _refused("CDR", len(data), error) from None
    return _scan(body, pos, little, 3, sec, nanosec, sensor_pose, "CDR", len(data))


_GEOMETRY_SIZE = _FLOATS_LE.size
"""Bytes of the seven float32 and the ranges' count: a scan's geometry on the wire."""

_SWEEPS_CACHE_SIZE = 16
_sweeps: dict[tuple[bytes, bool, object], LaserScan] = {}
"""A scan per geometry on the wire (its bytes, their byte order, the sensor pose): a driver
sends one, whose checks its first scan made (:meth:`~hnbf.LaserScan.with_ranges`)."""

_SWEEPS_LOCK = threading.Lock()
"""Held while :data:`_sweeps` grows or drops its oldest scan (a lookup needs no lock)."""

_POSE = struct.Struct("<3d")


def _pose_key(sensor_pose: Any) -> object:
    """The sensor pose as a key of :data:`_sweeps`: the origin itself, the bytes of three
    floats (−0.0 is not 0.0 there), or None for another pose (not kept)."""
    if sensor_pose is _ORIGIN:
        return _ORIGIN
    if (
        type(sensor_pose) is tuple
        and len(sensor_pose) == 3
        and all(type(value) is float for value in sensor_pose)
    ):
        return _POSE.pack(*sensor_pose)
    return None


def _scan(
    data: bytes | memoryview, pos: int, little: bool, padding: int, sec: int, nanosec: int,
    sensor_pose: Any, kind: str, size: int | None = None,
) -> LaserScan:  # fmt: skip
    """The LaserScan of a scan whose geometry (the seven float32 and the ranges' count)
    starts at ``pos`` of ``data``, as :meth:`~hnbf.LaserScan.from_message` builds it (the
    stamp sec + nanosec·10⁻⁹ [s] summed as it sums it): its geometry's scan of
    :data:`_sweeps` read again (:meth:`~hnbf.LaserScan.with_ranges`, bit for bit the
    constructor's scan), else a new one, kept. Bytes that do not decode raise first, as
    ``kind`` of ``size`` bytes (``len(data)`` when None)."""
    key = None
    sweep = None
    pose_key = _pose_key(sensor_pose)
    if pose_key is not None:
        key = (bytes(data[pos : pos + _GEOMETRY_SIZE]), little, pose_key)
        sweep = _sweeps.get(key)
    try:
        if sweep is None:
            floats = (_FLOATS_LE if little else _FLOATS_BE).unpack_from(data, pos)
            count = floats[7]
        else:
            count = sweep._ranges.shape[0]
        ranges = _arrays(data, count, pos + _GEOMETRY_SIZE, little, padding)[0]
    except (struct.error, ValueError) as error:
        raise _refused(kind, len(data) if size is None else size, error) from None
    time = float(sec) + float(nanosec) * 1e-9
    if sweep is not None:
        return sweep.with_ranges(ranges, time)
    scan = LaserScan(
        ranges, floats[0], floats[2], floats[5], floats[6], time, sensor_pose=sensor_pose,
        angle_max=floats[1],
    )  # fmt: skip
    if key is not None:
        with _SWEEPS_LOCK:  # a node's callbacks may decode in several threads
            if len(_sweeps) >= _SWEEPS_CACHE_SIZE:
                _sweeps.pop(next(iter(_sweeps)))
            _sweeps[key] = scan
    return scan
