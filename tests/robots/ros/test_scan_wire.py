"""``scan_wire``'s decoders against ``rosbags``' deserialisation, field by field, bit for bit."""

from __future__ import annotations

import math
import struct
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hnbf.errors import InvalidParameterError, ScanIntegrityError
from hnbf.robots.laser_scan import LaserScan
from hnbf.robots.ros.scan_wire import (
    ROS1_LASER_SCAN_MD5,
    ROS2_LASER_SCAN_MD5,
    cdr_laser_scan,
    decode_cdr_laser_scan,
    decode_ros1_laser_scan,
    ros1_laser_scan,
)
from real_scans import BAG_NAME, require_shared_data_dir

typesys = pytest.importorskip("rosbags.typesys", reason="rosbags not installed")
SerdeError = pytest.importorskip("rosbags.serde").SerdeError
ROS1 = typesys.get_typestore(typesys.Stores.ROS1_NOETIC)
ROS2 = typesys.get_typestore(typesys.Stores.ROS2_HUMBLE)
SCAN = "sensor_msgs/msg/LaserScan"
FLOATS = (
    "angle_min",
    "angle_max",
    "angle_increment",
    "time_increment",
    "scan_time",
    "range_min",
    "range_max",
)
FRAMES = ("", "a", "ab", "abc", "base", "laser", "base_scan", "é", "ünïcødé_frame")
"""Frame ids of 0 to 16 bytes: every padding of the CDR floats after the string."""


def _message(
    store: Any, frame: str, intensities: int, *, ros1: bool, sec: int = 1_700_000_000
) -> Any:
    types = store.types
    header = {
        "stamp": types["builtin_interfaces/msg/Time"](sec=sec, nanosec=999_999_999),
        "frame_id": frame,
    }
    if ros1:
        header["seq"] = 2**32 - 1
    ranges = np.array([0.5, math.inf, math.nan, 3.4e38, 1e-45, -0.0, 2.25], dtype=np.float32)
    return types[SCAN](
        header=types["std_msgs/msg/Header"](**header),
        angle_min=-math.pi,
        angle_max=math.pi * 0.999,
        angle_increment=2 * math.pi / 360,
        time_increment=1e-40,  # a float32 subnormal
        scan_time=math.nan,
        range_min=0.12,
        range_max=math.inf,
        ranges=ranges,
        intensities=np.linspace(0.0, 100.0, intensities, dtype=np.float32),
    )


def _bits(value: float) -> bytes:
    return struct.pack("<d", value)


def assert_same_scan(got: Any, expected: Any, *, ros1: bool) -> None:
    """Every field of ``got`` has the type and the bits of ``expected`` (rosbags' message)."""
    for name in FLOATS:
        value, reference = getattr(got, name), getattr(expected, name)
        assert type(value) is type(reference) is float, name
        assert _bits(value) == _bits(reference), name
    for name in ("ranges", "intensities"):
        value, reference = getattr(got, name), getattr(expected, name)
        assert value.dtype == reference.dtype == np.float32, name
        assert value.dtype.byteorder == reference.dtype.byteorder, name
        assert value.tobytes() == reference.tobytes(), name
    stamp, reference_stamp = got.header.stamp, expected.header.stamp
    assert (type(stamp.sec), type(stamp.nanosec)) == (int, int)
    assert (stamp.sec, stamp.nanosec) == (reference_stamp.sec, reference_stamp.nanosec)
    assert got.header.frame_id == expected.header.frame_id
    assert got.header.seq == (expected.header.seq if ros1 else None)


@pytest.mark.parametrize("frame", FRAMES)
@pytest.mark.parametrize("intensities", [0, 1, 7])
def test_ros1_bytes_decode_as_rosbags_does(frame: str, intensities: int) -> None:
    msg = _message(ROS1, frame, intensities, ros1=True)
    raw = bytes(ROS1.serialize_ros1(msg, SCAN))
    assert_same_scan(decode_ros1_laser_scan(raw), ROS1.deserialize_ros1(raw, SCAN), ros1=True)
    assert_same_scan(
        decode_ros1_laser_scan(memoryview(raw)), ROS1.deserialize_ros1(raw, SCAN), ros1=True
    )


@pytest.mark.parametrize("frame", FRAMES)
@pytest.mark.parametrize("intensities", [0, 1, 7])
@pytest.mark.parametrize("little_endian", [True, False])
def test_cdr_bytes_decode_as_rosbags_does(
    frame: str, intensities: int, little_endian: bool
) -> None:
    msg = _message(ROS2, frame, intensities, ros1=False, sec=-3)
    raw = bytes(ROS2.serialize_cdr(msg, SCAN, little_endian=little_endian))
    assert raw[1] == int(little_endian)
    assert_same_scan(decode_cdr_laser_scan(raw), ROS2.deserialize_cdr(raw, SCAN), ros1=False)


def test_the_stamp_words_are_read_as_rosbags_reads_them() -> None:
    """ROS 1's ``secs`` word is read signed (int32), as rosbags' ``builtin_interfaces/Time``."""
    raw = bytearray(ROS1.serialize_ros1(_message(ROS1, "x", 0, ros1=True), SCAN))
    raw[4:12] = b"\xff\xff\xff\xff\xff\xff\xff\xff"
    got, expected = decode_ros1_laser_scan(bytes(raw)), ROS1.deserialize_ros1(bytes(raw), SCAN)
    assert (got.header.stamp.sec, got.header.stamp.nanosec) == (-1, 2**32 - 1)
    assert_same_scan(got, expected, ros1=True)


def test_the_md5_constants_are_those_of_the_standard_definitions() -> None:
    assert ROS1.generate_msgdef(SCAN)[1] == ROS1_LASER_SCAN_MD5
    assert ROS2.generate_msgdef(SCAN)[1] == ROS2_LASER_SCAN_MD5


def _cdr(raw: bytes) -> Any:
    return ROS2.deserialize_cdr(raw, SCAN)


def _ros1(raw: bytes) -> Any:
    return ROS1.deserialize_ros1(raw, SCAN)


@pytest.mark.parametrize(
    ("decode", "reference", "raw"),
    [
        (
            decode_ros1_laser_scan,
            _ros1,
            bytes(ROS1.serialize_ros1(_message(ROS1, "abc", 2, ros1=True), SCAN)),
        ),
        (
            decode_cdr_laser_scan,
            _cdr,
            bytes(ROS2.serialize_cdr(_message(ROS2, "ab", 2, ros1=False), SCAN)),
        ),
        (
            decode_cdr_laser_scan,
            _cdr,
            bytes(
                ROS2.serialize_cdr(_message(ROS2, "a", 0, ros1=False), SCAN, little_endian=False)
            ),
        ),
    ],
    ids=["ros1", "cdr_le", "cdr_be"],
)
def test_malformed_bytes_are_refused_as_rosbags_refuses_them(
    decode: Any, reference: Any, raw: bytes
) -> None:
    """Every truncation, trailing bytes and a corrupt frame id: an InvalidParameterError that
    says why, exactly where rosbags refuses the bytes too (padding that CDR allows passes)."""
    cases = [raw[:cut] for cut in range(len(raw))] + [raw + b"\x00" * 4, raw + b"\x01" * 9]
    corrupt = bytearray(raw)
    corrupt[16] = 0xFF  # the frame id's first byte (both layouts), not UTF-8
    cases.append(bytes(corrupt))
    refused = 0
    for case in cases:
        try:
            expected = reference(case)
        except SerdeError:
            with pytest.raises(InvalidParameterError, match=r"LaserScan message: got \d+ bytes"):
                decode(case)
            refused += 1
        else:
            assert_same_scan(decode(case), expected, ros1=decode is decode_ros1_laser_scan)
    assert refused >= len(raw)


@pytest.mark.parametrize("head", [b"", b"\x00", b"\x00\x02\x00\x00", b"\x01\x00\x00\x00"])
def test_a_cdr_encapsulation_that_is_not_plain_cdr_is_refused(head: bytes) -> None:
    raw = bytes(ROS2.serialize_cdr(_message(ROS2, "a", 0, ros1=False), SCAN))
    with pytest.raises(InvalidParameterError, match="encapsulation"):
        decode_cdr_laser_scan(head + raw[len(head) :] if len(head) == 4 else head)


def test_a_cdr_frame_id_without_its_nul_is_refused() -> None:
    raw = bytearray(ROS2.serialize_cdr(_message(ROS2, "abc", 0, ros1=False), SCAN))
    raw[4 + 12 + 3] = ord("d")  # the NUL after "abc"
    with pytest.raises(InvalidParameterError, match="NUL"):
        decode_cdr_laser_scan(bytes(raw))
    with pytest.raises(SerdeError, match="terminator"):
        _cdr(bytes(raw))


def test_every_scan_of_the_ccny_bag_decodes_as_rosbags_does() -> None:
    highlevel = pytest.importorskip("rosbags.highlevel", reason="rosbags not installed")
    bag: Path = require_shared_data_dir(BAG_NAME)
    count = 0
    with highlevel.AnyReader([bag], default_typestore=ROS2) as reader:
        (connection,) = [c for c in reader.connections if c.topic == "/scan"]
        assert connection.digest == ROS1_LASER_SCAN_MD5
        for _, _, raw in reader.messages(connections=[connection]):
            expected = reader.deserialize(raw, connection.msgtype)
            assert_same_scan(decode_ros1_laser_scan(raw), expected, ros1=True)
            count += 1
    assert count == 360


def _scan_message(
    store: Any, *, ros1: bool, beams: int = 360, angle_max: float | None = None
) -> Any:
    """A usable scan (finite range_max): 360 beams over a turn, NaN, ±inf and 0 among them."""
    types = store.types
    header = {"stamp": types["builtin_interfaces/msg/Time"](sec=1_700_000_123, nanosec=987_654_321)}
    if ros1:
        header["seq"] = 7
    increment = float(np.float32(2 * math.pi / 360))
    ranges = np.linspace(0.05, 4.0, beams, dtype=np.float32)
    ranges[::37], ranges[5::41], ranges[9::53], ranges[3:4] = math.nan, math.inf, -math.inf, 0.0
    return types[SCAN](
        header=types["std_msgs/msg/Header"](frame_id="base_scan", **header),
        angle_min=float(np.float32(-math.pi)),
        angle_max=float(np.float32(-math.pi + (beams - 1) * increment))
        if angle_max is None
        else angle_max,
        angle_increment=increment,
        time_increment=0.0,
        scan_time=0.2,
        range_min=float(np.float32(0.12)),
        range_max=float(np.float32(3.5)),
        ranges=ranges,
        intensities=np.ones(beams // 2, dtype=np.float32),
    )


def _outcome(build: Any) -> Any:
    """The scan's fields and bits, or the type and text of what it raised."""
    try:
        scan = build()
    except InvalidParameterError as error:
        return type(error), str(error)
    floats = (scan.angle_min, scan.angle_increment, scan.range_min, scan.range_max, scan.time)
    return (
        scan.ranges.dtype,
        scan.ranges.flags.writeable,
        scan.ranges.tobytes(),
        tuple(_bits(value) for value in floats),
        tuple(_bits(value) for value in scan.sensor_pose),
        scan.valid,
        (scan.below_min, scan.at_max, scan.above_max),
    )


def _wire_cases() -> list[tuple[str, bytes]]:
    cases = []
    for name, ros1, store in (("ros1", True, ROS1), ("cdr", False, ROS2)):
        for variant, msg in (
            ("usable", _scan_message(store, ros1=ros1)),
            ("one beam", _scan_message(store, ros1=ros1, beams=1)),
            ("angle_max off", _scan_message(store, ros1=ros1, angle_max=0.0)),
            ("range_max inf", _message(store, "laser", 3, ros1=ros1)),
        ):
            if ros1:
                cases.append((f"{name} {variant}", bytes(ROS1.serialize_ros1(msg, SCAN))))
            else:
                for little in (True, False):
                    raw = bytes(ROS2.serialize_cdr(msg, SCAN, little_endian=little))
                    cases.append((f"{name} {variant} {'le' if little else 'be'}", raw))
    return cases


@pytest.mark.parametrize(("name", "raw"), _wire_cases(), ids=[c[0] for c in _wire_cases()])
@pytest.mark.parametrize("pose", [None, (0.0, 0.0, 0.0), (0.1, -0.2, 0.3)])
def test_bytes_to_a_scan_as_from_message_of_the_decoded_message(
    name: str, raw: bytes, pose: tuple[float, float, float] | None
) -> None:
    """ros1_laser_scan / cdr_laser_scan: the scan of from_message(decode(bytes)), bit for bit,
    or the same error (a ScanIntegrityError for angle_max off, range_max = inf refused), and
    the decoder's refusal for every truncation and trailing bytes."""
    ros1 = name.startswith("ros1")
    decode, fused = (
        (decode_ros1_laser_scan, ros1_laser_scan)
        if ros1
        else (decode_cdr_laser_scan, cdr_laser_scan)
    )
    kwargs = {} if pose is None else {"sensor_pose": pose}

    def reference(data: bytes) -> Any:
        return LaserScan.from_message(decode(data), **kwargs)

    expected = _outcome(lambda: reference(raw))
    assert _outcome(lambda: fused(raw, **kwargs)) == expected
    if "usable" in name:
        assert expected[0] == np.float64
        assert not expected[1]
    elif "angle_max" in name:
        assert expected[0] is ScanIntegrityError
    elif "range_max" in name:
        assert expected[0] is InvalidParameterError
        assert "range_max" in expected[1]
    if "usable" not in name:
        return
    for case in [raw[:cut] for cut in range(0, len(raw), 7)] + [raw + b"\x01" * 5]:
        wanted = _outcome(lambda case=case: reference(case))
        assert _outcome(lambda case=case: fused(case, **kwargs)) == wanted
        assert wanted[0] is InvalidParameterError
        assert wanted[1].startswith("LaserScan message: got ")


def _sweep_message(
    store: Any, ros1: bool, ranges: Any, angle_min: float, time_increment: float, sec: int
) -> Any:
    types = store.types
    header = {"stamp": types["builtin_interfaces/msg/Time"](sec=sec, nanosec=123)}
    if ros1:
        header["seq"] = sec
    increment = float(np.float32(2 * math.pi / 360))
    return types[SCAN](
        header=types["std_msgs/msg/Header"](frame_id="laser", **header),
        angle_min=angle_min,
        angle_max=float(np.float32(angle_min + (len(ranges) - 1) * increment)),
        angle_increment=increment,
        time_increment=time_increment,
        scan_time=0.1,
        range_min=float(np.float32(0.12)),
        range_max=float(np.float32(3.5)),
        ranges=np.asarray(ranges, dtype=np.float32),
        intensities=np.zeros(0, dtype=np.float32),
    )


@settings(max_examples=60, deadline=None)
@given(
    st.lists(
        st.tuples(
            st.sampled_from([1, 2, 360]).flatmap(
                lambda n: st.lists(st.floats(width=32), min_size=n, max_size=n)
            ),
            st.sampled_from([-0.0, 0.0, float(np.float32(-math.pi))]),
            st.sampled_from([0.0, 1e-4]),
        ),
        min_size=1,
        max_size=6,
    ),
    st.sampled_from(["ros1", "cdr le", "cdr be"]),
    st.sampled_from([None, (0.0, 0.0, 0.0), (-0.0, 0.0, 0.0), (0.1, -0.2, 0.3), [0.1, 0.0, 0.0]]),
)
def test_scans_of_one_geometry_are_each_the_scan_of_their_message(
    sweeps: list[tuple[list[float], float, float]], wire: str, pose: Any
) -> None:
    """Scans that repeat a geometry (its bytes kept with the scan built from them, and read
    again) are each from_message(decode(bytes)) of their own message, bit for bit: signed
    zeros in the angle or the pose, another time_increment and another beam count included."""
    ros1, little = wire == "ros1", wire != "cdr be"
    decode, fused = (
        (decode_ros1_laser_scan, ros1_laser_scan)
        if ros1
        else (decode_cdr_laser_scan, cdr_laser_scan)
    )
    kwargs = {} if pose is None else {"sensor_pose": pose}
    for index, (ranges, angle_min, time_increment) in enumerate(sweeps * 2):
        store = ROS1 if ros1 else ROS2
        msg = _sweep_message(store, ros1, ranges, angle_min, time_increment, 100 + index)
        raw = bytes(
            ROS1.serialize_ros1(msg, SCAN)
            if ros1
            else ROS2.serialize_cdr(msg, SCAN, little_endian=little)
        )
        expected = _outcome(lambda raw=raw: LaserScan.from_message(decode(raw), **kwargs))
        assert _outcome(lambda raw=raw: fused(raw, **kwargs)) == expected


def test_the_kept_geometries_are_bounded() -> None:
    from hnbf.robots.ros import scan_wire

    for index in range(3 * scan_wire._SWEEPS_CACHE_SIZE):
        msg = _sweep_message(ROS1, True, [1.0] * 4, -1.0 + index * 1e-3, 0.0, 100)
        ros1_laser_scan(bytes(ROS1.serialize_ros1(msg, SCAN)))
    assert len(scan_wire._sweeps) <= scan_wire._SWEEPS_CACHE_SIZE


def test_threads_decoding_many_geometries_at_once_each_get_their_scan() -> None:
    """Decode callbacks in several threads (a multi-threaded executor) share the kept
    geometries: more geometries than are kept, each thread's scans their messages' own."""
    from concurrent.futures import ThreadPoolExecutor

    from hnbf.robots.ros import scan_wire

    raws = [
        bytes(
            ROS1.serialize_ros1(
                _sweep_message(ROS1, True, [1.0 + 0.01 * k] * 8, -1.0 + k * 1e-3, 0.0, 100), SCAN
            )
        )
        for k in range(4 * scan_wire._SWEEPS_CACHE_SIZE)
    ]
    expected = [LaserScan.from_message(decode_ros1_laser_scan(raw)) for raw in raws]

    def decode_all(shift: int) -> list[bool]:
        order = raws[shift:] + raws[:shift]
        wanted = expected[shift:] + expected[:shift]
        return [
            ros1_laser_scan(raw).ranges.tobytes() == scan.ranges.tobytes()
            and ros1_laser_scan(raw).angle_min == scan.angle_min
            for raw, scan in zip(order * 20, wanted * 20, strict=True)
        ]

    with ThreadPoolExecutor(max_workers=4) as pool:
        results = list(pool.map(decode_all, range(8)))
    assert all(all(result) for result in results)
    assert len(scan_wire._sweeps) <= scan_wire._SWEEPS_CACHE_SIZE
