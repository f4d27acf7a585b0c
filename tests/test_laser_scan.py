"""Tests of hnbf.laser_scan.LaserScan: validation, beam classification, geometry, ROS import."""

from __future__ import annotations

import math
import pickle
import warnings
from types import SimpleNamespace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from hnbf.errors import InvalidParameterError, SensorWarning
from hnbf.laser_scan import InvalidBeamCounts, LaserScan
from real_scans import (
    BREEZYSLAM_BEAMS,
    iter_bag_scans,
    iter_breezyslam_scans,
)

RANGE_MIN = 0.12
RANGE_MAX = 3.5


def make_scan(ranges: object, **overrides: float | None) -> LaserScan:
    params: dict[str, float | None] = {
        "angle_min": -math.pi / 2,
        "angle_increment": math.pi / 180,
        "range_min": RANGE_MIN,
        "range_max": RANGE_MAX,
    }
    params.update(overrides)
    return LaserScan(ranges, **params)  # type: ignore[arg-type]


# --------------------------------------------------------------- validation
@pytest.mark.parametrize(
    "ranges",
    [
        [[1.0, 2.0], [3.0, 4.0]],  # 2-D
        1.0,  # 0-D
        [],  # no beams
        [1.0 + 0.0j, 2.0],  # complex
        np.array([True, False]),  # bool
        ["1.0", "2.0"],  # strings
        np.array([1.0, None], dtype=object),  # object
        [[1.0], [2.0, 3.0]],  # ragged
    ],
)
def test_bad_ranges_raise(ranges: object) -> None:
    with pytest.raises(InvalidParameterError, match="ranges"):
        make_scan(ranges)


@pytest.mark.parametrize(
    ("name", "value"),
    [
        ("angle_increment", 0.0),
        ("angle_increment", -0.01),
        ("angle_increment", math.nan),
        ("angle_increment", math.inf),
        ("angle_min", math.nan),
        ("angle_min", -math.inf),
        ("range_min", -0.1),
        ("range_min", math.inf),
        ("range_max", RANGE_MIN),  # range_max == range_min
        ("range_max", 0.05),  # range_max < range_min
        ("range_max", math.inf),
        ("time", math.nan),
        ("time", math.inf),
    ],
)
def test_bad_scalars_raise(name: str, value: float) -> None:
    with pytest.raises(InvalidParameterError, match=name):
        make_scan([1.0, 2.0], **{name: value})


def test_bool_and_string_scalars_raise() -> None:
    with pytest.raises(InvalidParameterError, match="angle_min"):
        make_scan([1.0], angle_min=True)  # type: ignore[arg-type]
    with pytest.raises(InvalidParameterError, match="range_max"):
        make_scan([1.0], range_max="3.5")  # type: ignore[arg-type]


def test_errors_are_value_errors() -> None:
    with pytest.raises(ValueError, match="angle_increment"):
        make_scan([1.0], angle_increment=-1.0)


def test_accepts_float32_float64_and_int_and_copies() -> None:
    source32 = np.array([1.0, 2.5, np.nan], dtype=np.float32)
    scan = make_scan(source32)
    assert scan.ranges.dtype == np.float64
    np.testing.assert_array_equal(scan.ranges, source32.astype(np.float64))
    source32[0] = 3.0  # the scan holds a copy
    assert scan.ranges[0] == 1.0
    assert make_scan([1, 2, 3]).ranges.dtype == np.float64
    assert make_scan((1.0, 2.0)).n_valid == 2


def test_immutable() -> None:
    scan = make_scan([1.0, 2.0])
    with pytest.raises(AttributeError, match="immutable"):
        scan.range_max = 10.0  # type: ignore[misc]
    with pytest.raises(AttributeError):
        scan.foo = 1  # type: ignore[attr-defined]
    with pytest.raises(ValueError, match="read-only"):
        scan.ranges[0] = 5.0
    with pytest.raises(ValueError, match="read-only"):
        scan.valid_mask[0] = False
    with pytest.raises(ValueError, match="read-only"):
        scan.points()[0, 0] = 5.0


# ------------------------------------------------------ beam classification
def test_each_invalid_class_counted_once() -> None:
    ranges = [1.0, math.nan, math.inf, -math.inf, 0.05, 0.0, 4.0, RANGE_MIN, RANGE_MAX, -1.0]
    scan = make_scan(ranges)
    counts = scan.invalid_counts
    assert counts == InvalidBeamCounts(
        n_beams=10, nan=1, inf=2, positive_inf=1, below_min=3, above_max=1
    )
    # The range limits themselves are valid readings.
    np.testing.assert_array_equal(
        scan.valid_mask, [True, False, False, False, False, False, False, True, True, False]
    )
    assert scan.n_valid == 3
    assert counts.n_invalid == 7
    assert scan.valid_fraction == pytest.approx(0.3)
    np.testing.assert_array_equal(scan.valid_ranges(), [1.0, RANGE_MIN, RANGE_MAX])


# Each beam is drawn from one class; the expected counts follow from the class labels,
# independently of the implementation's comparisons.
_CLASSES = ("valid", "nan", "pinf", "ninf", "below", "above")


@st.composite
def labelled_ranges(draw: st.DrawFn) -> tuple[list[str], list[float]]:
    labels = draw(st.lists(st.sampled_from(_CLASSES), min_size=1, max_size=200))
    values: list[float] = []
    for label in labels:
        if label == "valid":
            values.append(draw(st.floats(RANGE_MIN, RANGE_MAX)))
        elif label == "nan":
            values.append(math.nan)
        elif label == "pinf":
            values.append(math.inf)
        elif label == "ninf":
            values.append(-math.inf)
        elif label == "below":
            values.append(draw(st.floats(-1e6, RANGE_MIN, exclude_max=True, allow_subnormal=False)))
        else:
            values.append(draw(st.floats(RANGE_MAX, 1e6, exclude_min=True)))
    return labels, values


@settings(deadline=None, max_examples=80)
@given(labelled_ranges(), st.sampled_from([np.float32, np.float64]))
def test_invalid_beams_dropped_and_counted(
    data: tuple[list[str], list[float]], dtype: type[np.floating[object]]
) -> None:
    labels, values = data
    ranges = np.array(values, dtype=np.float64)
    if dtype is np.float32:
        # float32 rounding may push a value across a limit; relabel from the rounded value.
        ranges = ranges.astype(np.float32).astype(np.float64)
        for k, (label, value) in enumerate(zip(labels, ranges, strict=True)):
            if label == "valid" and not RANGE_MIN <= value <= RANGE_MAX:
                labels[k] = "below" if value < RANGE_MIN else "above"
            elif label in ("below", "above") and RANGE_MIN <= value <= RANGE_MAX:
                labels[k] = "valid"
    scan = make_scan(ranges.astype(dtype))
    counts = scan.invalid_counts
    assert counts.nan == labels.count("nan")
    assert counts.inf == labels.count("pinf") + labels.count("ninf")
    assert counts.positive_inf == labels.count("pinf")
    assert counts.below_min == labels.count("below")
    assert counts.above_max == labels.count("above")
    assert scan.n_valid == labels.count("valid")
    assert counts.n_beams == scan.n_beams == len(labels)
    assert counts.valid_fraction == pytest.approx(labels.count("valid") / len(labels))

    expected_mask = np.array([label == "valid" for label in labels])
    np.testing.assert_array_equal(scan.valid_mask, expected_mask)
    points = scan.points()
    assert points.shape == (labels.count("valid"), 2)
    assert points.dtype == np.float64
    assert np.all(np.isfinite(points))
    norms = np.hypot(points[:, 0], points[:, 1])
    np.testing.assert_allclose(norms, ranges[expected_mask], rtol=1e-12)


# ---------------------------------------------------------------- geometry
def test_angles_follow_ros_convention() -> None:
    scan = make_scan(np.ones(5), angle_min=-0.4, angle_increment=0.2)
    np.testing.assert_allclose(scan.angles(), [-0.4, -0.2, 0.0, 0.2, 0.4], atol=1e-15)
    assert scan.angle_max == pytest.approx(0.4)


def test_points_rep103_directions() -> None:
    # Beams at 0, 90, 180 and 270 degrees: forward (+x), left (+y), back, right.
    scan = make_scan([1.0, 2.0, 3.0, 0.5], angle_min=0.0, angle_increment=math.pi / 2)
    expected = [[1.0, 0.0], [0.0, 2.0], [-3.0, 0.0], [0.0, -0.5]]
    np.testing.assert_allclose(scan.points(), expected, atol=1e-15)


@settings(deadline=None, max_examples=60)
@given(
    hnp.arrays(np.float64, st.integers(1, 100), elements=st.floats(0.0, 10.0)),
    st.floats(-math.pi, math.pi),
    st.floats(1e-4, 0.1),
)
def test_points_agree_with_polar_formula(
    ranges: np.ndarray[object, np.dtype[np.float64]], angle_min: float, increment: float
) -> None:
    scan = make_scan(ranges, angle_min=angle_min, angle_increment=increment, range_max=5.0)
    k = np.flatnonzero((ranges >= RANGE_MIN) & (ranges <= 5.0))
    alpha = angle_min + k * increment
    expected = np.column_stack([ranges[k] * np.cos(alpha), ranges[k] * np.sin(alpha)])
    np.testing.assert_allclose(scan.points(), expected, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(scan.valid_angles(), alpha, rtol=1e-12, atol=1e-12)
    assert scan.points() is scan.points()  # cached


def test_repr_is_readable() -> None:
    text = repr(make_scan([1.0, math.nan], time=2.5))
    assert text.startswith("LaserScan(n_beams=2, n_valid=1")
    assert "time=2.500000" in text


# ------------------------------------------------------------------- check
def test_check_warns_on_mostly_invalid_scan() -> None:
    scan = make_scan([1.0] + [math.nan] * 19, time=3.0)
    with pytest.warns(SensorWarning, match=r"1 valid beams out of 20 \(5.0%\)"):
        assert scan.check(0.1) is False


def test_check_quiet_for_healthy_and_open_space_scans() -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert make_scan([1.0, 1.0, math.nan]).check(0.5) is True
        # Open space: +inf beams are "no return" and do not count against the scan.
        assert make_scan([math.inf] * 50).check() is True
        assert make_scan([1.0] + [math.inf] * 50).check() is True
    with pytest.warns(SensorWarning):
        make_scan([1.0] + [math.inf] * 50).check(no_return_is_fault=True)
    with pytest.warns(SensorWarning):
        make_scan([1.0] + [-math.inf] * 50).check()


def test_check_rejects_bad_threshold() -> None:
    with pytest.raises(InvalidParameterError, match="min_valid_fraction"):
        make_scan([1.0]).check(1.5)


# ------------------------------------------------------------- from_message
def _message(stamp: object, **overrides: object) -> SimpleNamespace:
    fields: dict[str, object] = {
        "header": SimpleNamespace(stamp=stamp, frame_id="laser"),
        "angle_min": -1.0,
        "angle_max": 1.0,
        "angle_increment": 0.5,
        "time_increment": 0.0,
        "scan_time": 0.1,
        "range_min": 0.1,
        "range_max": 4.0,
        "ranges": np.array([1.0, math.nan, 2.0, 0.05, 5.0], dtype=np.float32),
        "intensities": [],
    }
    fields.update(overrides)
    return SimpleNamespace(**fields)


class _RospyTime:
    def __init__(self, seconds: float) -> None:
        self._seconds = seconds

    def to_sec(self) -> float:
        return self._seconds


@pytest.mark.parametrize(
    "stamp",
    [
        SimpleNamespace(sec=12, nanosec=500_000_000),  # ROS 2 builtin_interfaces/Time
        SimpleNamespace(secs=12, nsecs=500_000_000),  # ROS 1 genpy.Time
        _RospyTime(12.5),  # rospy.Time-like
    ],
)
def test_from_message_stamp_styles(stamp: object) -> None:
    scan = LaserScan.from_message(_message(stamp))
    assert scan.time == pytest.approx(12.5, abs=1e-9)
    assert scan.n_beams == 5
    assert scan.n_valid == 2
    assert scan.angle_min == -1.0
    assert scan.angle_increment == 0.5
    assert scan.range_min == pytest.approx(0.1)
    np.testing.assert_allclose(scan.angles(), [-1.0, -0.5, 0.0, 0.5, 1.0])


@pytest.mark.parametrize(
    "missing", ["ranges", "angle_min", "angle_increment", "range_min", "range_max", "header"]
)
def test_from_message_missing_field(missing: str) -> None:
    msg = _message(SimpleNamespace(sec=1, nanosec=0))
    delattr(msg, missing)
    with pytest.raises(InvalidParameterError, match=repr(missing)):
        LaserScan.from_message(msg)


def test_from_message_bad_stamp() -> None:
    msg = _message(SimpleNamespace(sec=1, nanosec=0))
    msg.header = SimpleNamespace(frame_id="laser")
    with pytest.raises(InvalidParameterError, match=r"header\.stamp"):
        LaserScan.from_message(msg)
    with pytest.raises(InvalidParameterError, match=r"header\.stamp"):
        LaserScan.from_message(_message(SimpleNamespace(seconds=1.0)))


# ---------------------------------------------------------- real recordings
def test_from_message_reads_real_ros1_bag() -> None:
    scans = list(iter_bag_scans())
    # Facts stated in ../shared/data/real_scans/README.md.
    assert len(scans) == 360
    first, last = scans[0], scans[-1]
    assert first.time == pytest.approx(1282836370.971, abs=1e-3)
    assert last.time == pytest.approx(1282836406.787, abs=1e-3)
    times = np.array([scan.time for scan in scans])
    assert np.all(np.diff(times) > 0.09)
    assert np.all(np.diff(times) < 0.11)
    for scan in scans:
        assert scan.n_beams == 681
        assert scan.angle_min == pytest.approx(-2.0862138271331787)
        assert scan.angle_increment == pytest.approx(2 * math.pi / 1024, rel=1e-6)
        assert scan.angle_max == pytest.approx(2.0862138271331787, abs=1e-5)
        assert scan.range_min == pytest.approx(0.02)
        assert scan.range_max == pytest.approx(5.6)
        counts = scan.invalid_counts
        assert counts.nan == counts.inf == counts.above_max == 0
        assert counts.below_min == int(np.count_nonzero(scan.ranges < scan.range_min))
        if scan.n_valid:
            assert np.max(np.hypot(*scan.points().T)) <= 5.468 + 1e-3
    all_ranges = np.concatenate([scan.ranges for scan in scans])
    assert np.mean(all_ranges < 0.02) == pytest.approx(0.054, abs=0.002)
    assert np.median([scan.valid_fraction for scan in scans]) == pytest.approx(0.93, abs=0.01)


def test_breezyslam_loader() -> None:
    records = list(iter_breezyslam_scans("breezyslam_exp1.dat"))
    assert len(records) == 756
    times = np.array([time for time, _, _ in records])
    assert times[0] == pytest.approx(212.387282)
    assert times[-1] == pytest.approx(287.007421)
    assert np.median(np.diff(times)) == pytest.approx(0.098, abs=0.005)
    all_ranges = np.concatenate([scan.ranges for _, scan, _ in records])
    assert np.mean(all_ranges == 0.0) == pytest.approx(0.525, abs=0.005)
    for time, scan, ticks in records:
        assert scan.time == time
        assert scan.n_beams == BREEZYSLAM_BEAMS
        assert scan.angle_min == pytest.approx(math.radians(-120.0))
        assert scan.angle_max == pytest.approx(math.radians(120.0))
        assert scan.invalid_counts.nan == scan.invalid_counts.inf == 0
        assert all(isinstance(tick, int) for tick in ticks)
    valid = np.concatenate([scan.valid_ranges() for _, scan, _ in records])
    assert valid.min() == pytest.approx(0.250)
    assert valid.max() == pytest.approx(5.562)


def test_pickle_round_trip() -> None:
    scan = make_scan([1.0, math.nan, 2.0], time=4.0)
    copy = pickle.loads(pickle.dumps(scan))
    np.testing.assert_array_equal(copy.ranges, scan.ranges)
    np.testing.assert_array_equal(copy.points(), scan.points())
    assert (copy.time, copy.angle_min, copy.invalid_counts) == (
        4.0,
        scan.angle_min,
        scan.invalid_counts,
    )
