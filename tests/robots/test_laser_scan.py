"""Tests of hnbf.robots.laser_scan.LaserScan: validation, sensor semantics, geometry, ROS import."""

from __future__ import annotations

import array
import math
import pickle
import warnings
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from hnbf.errors import DimensionError, HNBFError, InvalidParameterError, SensorWarning
from hnbf.robots.laser_scan import InvalidBeamCounts, LaserScan
from real_scans import (
    BAG_NAME,
    BREEZYSLAM_BEAMS,
    BREEZYSLAM_SENSOR_POSE,
    iter_bag_scans,
    iter_breezyslam_scans,
    require_shared_data_dir,
)

RANGE_MIN = 0.12
RANGE_MAX = 3.5


def make_scan(ranges: Any, **overrides: Any) -> LaserScan:
    params: dict[str, Any] = {
        "angle_min": -math.pi / 2,
        "angle_increment": math.pi / 180,
        "range_min": RANGE_MIN,
        "range_max": RANGE_MAX,
    }
    params.update(overrides)
    return LaserScan(ranges, **params)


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
        # Sequences that start with a float take the packed path, which must refuse the same.
        (1.0, None),
        [1.0, "2.0"],
        (1.0, [2.0]),
        (1.0, 2.0j),
        (1.0, b"2"),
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
        make_scan([1.0], angle_min=True)
    with pytest.raises(InvalidParameterError, match="range_max"):
        make_scan([1.0], range_max="3.5")


def test_errors_are_value_errors() -> None:
    with pytest.raises(ValueError, match="angle_increment"):
        make_scan([1.0], angle_increment=-1.0)


def test_accepts_float32_float64_and_int_and_copies() -> None:
    source32 = np.array([1.0, 2.5, np.nan], dtype=np.float32)
    scan = make_scan(source32)
    assert scan.ranges.dtype == np.float64
    assert scan.ranges.tobytes() == source32.astype(np.float64).tobytes()
    assert not scan.ranges.flags.writeable
    source32[0] = 3.0  # the scan holds a copy
    assert scan.ranges[0] == 1.0
    assert make_scan([1, 2, 3]).ranges.dtype == np.float64
    assert make_scan((1.0, 2.0)).n_valid == 2


def test_float_sequences_pack_as_numpy_does() -> None:
    values = [1.5, math.nan, math.inf, -math.inf, 0.0, 2, True, np.float32(0.1), 1e308]
    expected = np.asarray(values, dtype=np.float64)
    for ranges in (values, tuple(values)):
        scan = make_scan(ranges)
        assert scan.ranges.tobytes() == expected.tobytes()
        assert not scan.ranges.flags.writeable
    assert make_scan(values).ranges is not make_scan(values).ranges


@settings(max_examples=60, deadline=None)
@given(st.lists(st.floats(width=32), min_size=1, max_size=400))
def test_any_float_sequence_packs_bit_for_bit(values: list[float]) -> None:
    # A rospy float32[] (a tuple of Python floats), NaN payloads and signed zeros included.
    expected = np.asarray(values, dtype=np.float64)
    assert make_scan(tuple(values)).ranges.tobytes() == expected.tobytes()


def test_immutable() -> None:
    scan = make_scan([1.0, 2.0])
    with pytest.raises(AttributeError, match="immutable"):
        scan.range_max = 10.0  # type: ignore[misc]
    with pytest.raises(AttributeError):
        scan.foo = 1
    with pytest.raises(ValueError, match="read-only"):
        scan.ranges[0] = 5.0
    with pytest.raises(ValueError, match="read-only"):
        scan.valid_mask[0] = False
    with pytest.raises(ValueError, match="read-only"):
        scan.points()[0, 0] = 5.0


# ------------------------------------------------------ beam classification
def test_each_reading_counted_once_and_classified() -> None:
    ranges = [1.0, math.nan, math.inf, -math.inf, 0.05, 0.0, 4.0, RANGE_MIN, RANGE_MAX, -1.0]
    scan = make_scan(ranges)
    counts = scan.invalid_counts
    assert counts == InvalidBeamCounts(
        n_beams=10,
        masked=0,
        nan=1,
        inf=2,
        positive_inf=1,
        below_min=3,
        at_max=1,
        above_max=1,
        n_obstacle=4,
        n_free=1,
    )
    # Obstacles: an ordinary return, −inf (at range_min), both range limits (at_max="obstacle").
    np.testing.assert_array_equal(
        scan.valid_mask, [True, False, False, True, False, False, False, True, True, False]
    )
    np.testing.assert_array_equal(scan.free_mask, [i == 2 for i in range(10)])
    np.testing.assert_array_equal(scan.usable_mask, scan.valid_mask | scan.free_mask)
    assert (scan.n_valid, scan.n_free, scan.n_usable) == (4, 1, 5)
    assert (counts.n_invalid, counts.negative_inf, counts.n_usable) == (5, 1, 5)
    assert scan.valid_fraction == counts.valid_fraction == pytest.approx(0.4)
    assert counts.usable_fraction == pytest.approx(0.5)
    np.testing.assert_array_equal(scan.valid_ranges(), [1.0, RANGE_MIN, RANGE_MIN, RANGE_MAX])
    inf = math.inf
    np.testing.assert_array_equal(
        scan.obstacle_ranges, [1.0, inf, inf, RANGE_MIN, inf, inf, inf, RANGE_MIN, RANGE_MAX, inf]
    )
    np.testing.assert_array_equal(scan.ranges[3], -math.inf)  # the raw reading is kept


def test_obstacle_ranges_are_native_float64_c_contiguous_aligned_and_read_only() -> None:
    """Whatever the ranges were given as (lists, tuples, float32, big-endian, strided, ints,
    float16, a pickled scan): the layout the compiled scan step's machine code takes them in
    without a check (``lidar_compiled.compiled_scan``, numba's entry point)."""
    base = np.array([1.0, 2.0, math.inf, 3.0, 0.5, math.nan, 0.0, 2.5])
    given: list[object] = [
        base.tolist(), tuple(base.tolist()), base, base.astype(np.float32),
        base.astype(">f8"), base.astype(">f4"), np.repeat(base, 2)[::2], base.astype(np.float16),
        np.arange(1, 9), np.asfortranarray(base),
    ]  # fmt: skip
    for ranges in given:
        scan = make_scan(ranges)
        for found in (scan.obstacle_ranges, pickle.loads(pickle.dumps(scan)).obstacle_ranges):
            assert found.dtype == np.float64, ranges
            assert found.dtype.isnative, ranges
            assert found.ndim == 1
            assert found.flags.c_contiguous, ranges
            assert found.flags.aligned, ranges
            assert not found.flags.writeable, ranges


def test_interface_arrays_are_typed_read_only_and_cached() -> None:
    for ranges in ([1.0, 2.0, 3.0], [1.0, math.inf, 2.0], [1.0, math.nan, -math.inf, 0.0]):
        scan = make_scan(ranges)
        n = len(ranges)
        for name, dtype in (
            ("obstacle_ranges", np.float64),
            ("valid_mask", np.bool_),
            ("free_mask", np.bool_),
            ("usable_mask", np.bool_),
        ):
            value = getattr(scan, name)
            assert value.dtype == dtype, name
            assert value.shape == (n,), name
            assert not value.flags.writeable, name
            assert getattr(scan, name) is value, name  # cached
        assert scan.invalid_counts is scan.invalid_counts
        np.testing.assert_array_equal(scan.usable_mask, scan.valid_mask | scan.free_mask)
        assert scan.n_usable == scan.n_valid + scan.n_free == int(scan.usable_mask.sum())
        with pytest.raises(ValueError, match="read-only"):
            scan.obstacle_ranges[0] = 0.5


def test_negative_inf_is_an_obstacle_at_range_min() -> None:
    # REP 117: −inf is an object closer than range_min, straight ahead here.
    scan = make_scan([math.inf, -math.inf, math.inf], angle_min=-0.1, angle_increment=0.1)
    np.testing.assert_allclose(scan.points(), [[RANGE_MIN, 0.0]], atol=1e-15)
    np.testing.assert_array_equal(scan.obstacle_ranges, [math.inf, RANGE_MIN, math.inf])
    assert scan.invalid_counts.negative_inf == 1
    assert scan.n_valid == 1
    assert scan.n_free == 2
    # With range_min = 0 the point is the sensor itself.
    np.testing.assert_array_equal(make_scan([-math.inf], range_min=0.0).points(), [[0.0, 0.0]])


def test_zeros_with_each_below_min_rule() -> None:
    ranges = [0.0, 1.0, 0.05, -0.2]
    invalid = make_scan(ranges, angle_min=0.0, angle_increment=math.pi / 2)
    assert invalid.below_min == "invalid"  # the default
    np.testing.assert_array_equal(invalid.valid_mask, [False, True, False, False])
    np.testing.assert_array_equal(invalid.usable_mask, [False, True, False, False])
    assert invalid.invalid_counts.below_min == 3
    assert invalid.invalid_counts.n_invalid == 3
    np.testing.assert_allclose(invalid.points(), [[0.0, 1.0]], atol=1e-15)

    obstacle = make_scan(ranges, angle_min=0.0, angle_increment=math.pi / 2, below_min="obstacle")
    assert obstacle.n_valid == 4
    assert obstacle.invalid_counts.below_min == 3
    np.testing.assert_array_equal(obstacle.obstacle_ranges, [RANGE_MIN, 1.0, RANGE_MIN, RANGE_MIN])
    expected = [[RANGE_MIN, 0.0], [0.0, 1.0], [-RANGE_MIN, 0.0], [0.0, -RANGE_MIN]]
    np.testing.assert_allclose(obstacle.points(), expected, atol=1e-15)
    # A below-min reading never becomes free.
    assert obstacle.n_free == invalid.n_free == 0


@pytest.mark.parametrize(
    ("rule", "obstacle", "free"),
    [("obstacle", True, False), ("free", False, True), ("invalid", False, False)],
)
def test_at_max_rule(rule: str, obstacle: bool, free: bool) -> None:
    scan = make_scan([1.0, RANGE_MAX], at_max=rule)
    assert scan.at_max == rule
    assert scan.invalid_counts.at_max == 1
    assert scan.invalid_counts.above_max == 0
    assert (bool(scan.valid_mask[1]), bool(scan.free_mask[1])) == (obstacle, free)
    assert scan.obstacle_ranges[1] == (RANGE_MAX if obstacle else math.inf)
    # float32 ranges against a float64 range_max still match (one float32 rounding).
    rounded = make_scan(np.array([RANGE_MAX], dtype=np.float32), at_max=rule)
    assert rounded.invalid_counts.at_max == 1
    assert bool(rounded.free_mask[0]) == free


def test_above_max_rule() -> None:
    ranges = [1.0, RANGE_MAX + 0.5, 1e300]
    scan = make_scan(ranges)
    assert scan.above_max == "invalid"
    np.testing.assert_array_equal(scan.usable_mask, [True, False, False])
    free = make_scan(ranges, above_max="free")
    np.testing.assert_array_equal(free.free_mask, [False, True, True])
    assert free.invalid_counts.above_max == 2
    assert free.invalid_counts.n_invalid == 0


@pytest.mark.parametrize(
    ("name", "value"),
    [
        ("below_min", "free"),
        ("below_min", "zero"),
        ("at_max", "inf"),
        ("above_max", "obstacle"),
        ("above_max", None),
        ("at_max", 1),
    ],
)
def test_bad_rules_raise(name: str, value: object) -> None:
    with pytest.raises(InvalidParameterError, match=rf"{name}: got {value!r}, expected one of"):
        make_scan([1.0], **{name: value})


# --------------------------------------------------------------- valid mask
def test_valid_mask_marks_beams_invalid() -> None:
    flags = np.array([True, False, True, False, True])
    ranges = [1.0, 1.0, math.nan, math.inf, -math.inf]
    scan = make_scan(ranges, valid=flags)
    np.testing.assert_array_equal(scan.valid_mask, [True, False, False, False, True])
    np.testing.assert_array_equal(scan.free_mask, [False] * 5)  # the masked +inf is not free
    counts = scan.invalid_counts
    # Masked beams are counted as masked only; a True flag does not rescue a NaN.
    assert (counts.masked, counts.nan, counts.inf, counts.positive_inf) == (2, 1, 1, 0)
    assert counts.n_invalid == 3
    np.testing.assert_array_equal(scan.obstacle_ranges[[1, 3]], [math.inf, math.inf])
    flags[0] = False  # the scan holds a copy
    assert scan.valid_mask[0]
    assert scan.valid is not None
    assert not scan.valid.flags.writeable
    assert make_scan([1.0], valid=[True]).n_valid == 1  # a list of bools is fine
    assert make_scan([1.0]).valid is None


@pytest.mark.parametrize(
    ("valid", "error", "message"),
    [
        ([True, False], DimensionError, r"valid: got shape \(2,\), expected \(3,\)"),
        ([[True, False, True]], DimensionError, r"got shape \(1, 3\), expected \(3,\)"),
        (True, DimensionError, r"got shape \(\), expected \(3,\)"),
        ([1, 0, 1], InvalidParameterError, r"valid: got an array of dtype int64, expected dtype"),
        (np.ones(3), InvalidParameterError, "got an array of dtype float64, expected dtype bool"),
        (["yes", "no", "yes"], InvalidParameterError, "expected dtype bool"),
    ],
)
def test_bad_valid_mask_raises(valid: object, error: type[HNBFError], message: str) -> None:
    with pytest.raises(error, match=message):
        make_scan([1.0, 2.0, 3.0], valid=valid)


# Each beam is drawn from one kind of reading; the expected counts and classes follow
# from the labels and the rules, independently of the implementation's comparisons.
_KINDS = ("in", "nan", "pinf", "ninf", "below", "at", "above")
_NEAR_MAX = RANGE_MAX * (1.0 - 1e-6)  # clear of the float32 tolerance band around range_max


@st.composite
def labelled_ranges(draw: st.DrawFn) -> tuple[list[str], list[float]]:
    labels = draw(st.lists(st.sampled_from(_KINDS), min_size=1, max_size=200))
    values: list[float] = []
    for label in labels:
        if label == "in":
            values.append(draw(st.floats(RANGE_MIN, _NEAR_MAX)))
        elif label == "nan":
            values.append(math.nan)
        elif label == "pinf":
            values.append(math.inf)
        elif label == "ninf":
            values.append(-math.inf)
        elif label == "below":
            values.append(draw(st.floats(-1e6, RANGE_MIN, exclude_max=True, allow_subnormal=False)))
        elif label == "at":
            values.append(RANGE_MAX)
        else:
            values.append(draw(st.floats(RANGE_MAX * (1.0 + 1e-6), 1e6)))
    return labels, values


def expected_class(label: str, below_min: str, at_max: str, above_max: str) -> str:
    """The class a reading of this kind ends in, read from the documented table."""
    return {
        "in": "obstacle",
        "nan": "invalid",
        "pinf": "free",
        "ninf": "obstacle",
        "below": below_min,
        "at": at_max,
        "above": above_max,
        "masked": "invalid",
    }[label]


@settings(deadline=None, max_examples=100)
@given(
    labelled_ranges(),
    st.sampled_from([np.float32, np.float64]),
    st.sampled_from(["invalid", "obstacle"]),
    st.sampled_from(["obstacle", "free", "invalid"]),
    st.sampled_from(["invalid", "free"]),
    st.booleans(),
    st.randoms(use_true_random=False),
)
def test_every_beam_classified_and_counted(
    data: tuple[list[str], list[float]],
    dtype: type[np.floating[Any]],
    below_min: str,
    at_max: str,
    above_max: str,
    with_mask: bool,
    random: Any,
) -> None:
    labels, values = data
    ranges = np.array(values, dtype=np.float64)
    if dtype is np.float32:
        # float32 rounding may push a value across range_min; relabel from the rounded value.
        ranges = ranges.astype(np.float32).astype(np.float64)
        for k, (label, value) in enumerate(zip(labels, ranges, strict=True)):
            if label == "in" and value < RANGE_MIN:
                labels[k] = "below"
            elif label == "below" and value >= RANGE_MIN:
                labels[k] = "in"
    flags = [random.random() < 0.8 for _ in labels] if with_mask else None
    if flags is not None:
        labels = [label if flag else "masked" for label, flag in zip(labels, flags, strict=True)]
    rules = {"below_min": below_min, "at_max": at_max, "above_max": above_max}
    scan = make_scan(ranges.astype(dtype), valid=flags, **rules)
    classes = [expected_class(label, **rules) for label in labels]

    counts = scan.invalid_counts
    assert counts.masked == labels.count("masked")
    assert counts.nan == labels.count("nan")
    assert counts.inf == labels.count("pinf") + labels.count("ninf")
    assert counts.positive_inf == labels.count("pinf")
    assert counts.negative_inf == labels.count("ninf")
    assert counts.below_min == labels.count("below")
    assert counts.at_max == labels.count("at")
    assert counts.above_max == labels.count("above")
    assert counts.n_beams == scan.n_beams == len(labels)
    assert scan.n_valid == counts.n_obstacle == classes.count("obstacle")
    assert scan.n_free == counts.n_free == classes.count("free")
    assert counts.n_invalid == classes.count("invalid")
    assert counts.valid_fraction == pytest.approx(classes.count("obstacle") / len(labels))

    obstacle = np.array([c == "obstacle" for c in classes])
    np.testing.assert_array_equal(scan.valid_mask, obstacle)
    np.testing.assert_array_equal(scan.free_mask, [c == "free" for c in classes])
    np.testing.assert_array_equal(scan.usable_mask, [c != "invalid" for c in classes])
    at_min = np.array([label in ("ninf", "below") for label in labels])
    expected_ranges = np.where(obstacle, np.where(at_min, RANGE_MIN, ranges), math.inf)
    np.testing.assert_array_equal(scan.obstacle_ranges, expected_ranges)
    # A beam is free only if its reading says "no return", or a non-default rule says so.
    free_kinds = {labels[k] for k in np.flatnonzero(scan.free_mask)}
    assert free_kinds <= {"pinf"} | ({"at"} if at_max == "free" else set()) | (
        {"above"} if above_max == "free" else set()
    )

    points = scan.points()
    assert points.shape == (classes.count("obstacle"), 2)
    assert points.dtype == np.float64
    assert np.all(np.isfinite(points))
    norms = np.hypot(points[:, 0], points[:, 1])
    np.testing.assert_allclose(norms, expected_ranges[obstacle], rtol=1e-12)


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
    st.floats(1e-4, 0.06),  # 100 beams span at most 6 rad: one turn
)
def test_points_agree_with_polar_formula(
    ranges: np.ndarray[Any, np.dtype[np.float64]], angle_min: float, increment: float
) -> None:
    scan = make_scan(ranges, angle_min=angle_min, angle_increment=increment, range_max=5.0)
    k = np.flatnonzero((ranges >= RANGE_MIN) & (ranges <= 5.0))
    alpha = angle_min + k * increment
    expected = np.column_stack([ranges[k] * np.cos(alpha), ranges[k] * np.sin(alpha)])
    np.testing.assert_allclose(scan.points(), expected, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(scan.valid_angles(), alpha, rtol=1e-12, atol=1e-12)
    assert scan.points() is scan.points()  # cached


finite = st.floats(-2.0, 2.0)


@settings(deadline=None, max_examples=80)
@given(
    hnp.arrays(
        np.float64,
        st.integers(1, 60),
        elements=st.one_of(st.floats(0.0, 6.0), st.sampled_from([-math.inf, math.inf])),
    ),
    st.floats(-math.pi, math.pi),
    st.floats(1e-3, 0.1),  # 60 beams span at most 5.9 rad: one turn
    st.tuples(finite, finite, st.floats(-2 * math.pi, 2 * math.pi)),
)
def test_sensor_pose_points_match_a_hand_computation(
    ranges: np.ndarray[Any, np.dtype[np.float64]],
    angle_min: float,
    increment: float,
    pose: tuple[float, float, float],
) -> None:
    scan = make_scan(
        ranges, angle_min=angle_min, angle_increment=increment, range_max=5.0, sensor_pose=pose
    )
    assert scan.sensor_pose == pose
    x, y, yaw = pose
    expected = []
    for k, reading in enumerate(ranges.tolist()):
        if reading == -math.inf:
            r = RANGE_MIN
        elif RANGE_MIN <= reading <= 5.0:
            r = reading
        else:
            continue
        alpha = angle_min + k * increment
        # z = (x, y) + R(yaw) r (cos α, sin α), one beam at a time.
        sx, sy = r * math.cos(alpha), r * math.sin(alpha)
        expected.append(
            [
                x + math.cos(yaw) * sx - math.sin(yaw) * sy,
                y + math.sin(yaw) * sx + math.cos(yaw) * sy,
            ]
        )
    points = scan.points()
    assert points.shape == (len(expected), 2)
    if expected:
        np.testing.assert_allclose(points, expected, rtol=1e-12, atol=1e-12)
    # The beam angles stay in the sensor frame.
    np.testing.assert_allclose(scan.angles(), angle_min + increment * np.arange(len(ranges)))


def test_sensor_pose_offset_ahead_of_the_axle() -> None:
    # A LIDAR 8 cm ahead of the axle, turned backwards: a return 1 m "ahead" of the
    # sensor is 0.92 m behind the robot's reference point.
    scan = make_scan([1.0], angle_min=0.0, sensor_pose=(0.08, 0.0, math.pi))
    np.testing.assert_allclose(scan.points(), [[-0.92, 0.0]], atol=1e-15)
    assert make_scan([1.0]).sensor_pose == (0.0, 0.0, 0.0)
    assert make_scan([1.0], sensor_pose=np.array([0.1, 0, 0])).sensor_pose == (0.1, 0.0, 0.0)


@pytest.mark.parametrize(
    ("pose", "error", "message"),
    [
        ((0.1, 0.0), DimensionError, r"sensor_pose: got shape \(2,\), expected \(3,\)"),
        ([[0.0, 0.0, 0.0]], DimensionError, r"sensor_pose: got shape \(1, 3\), expected"),
        ((0.1, math.nan, 0.0), InvalidParameterError, "sensor_pose: got .* expected finite"),
        ("front", InvalidParameterError, "sensor_pose: got an array of dtype <U5, expected real"),
        ((1j, 0, 0), InvalidParameterError, "got an array of dtype complex128, expected real"),
        ((10**400, 0, 0), InvalidParameterError, "got an array of dtype object, expected real"),
        ((1e308, 1e308, 0.0), InvalidParameterError, "plus range_max = 3.5 m stays finite"),
    ],
)
def test_bad_sensor_pose_raises(pose: object, error: type[HNBFError], message: str) -> None:
    with pytest.raises(error, match=message):
        make_scan([1.0], sensor_pose=pose)


def test_repr_is_readable() -> None:
    text = repr(make_scan([1.0, math.nan, math.inf], time=2.5))
    assert text.startswith("LaserScan(n_beams=3, n_valid=1, n_free=1")
    assert "time=2.500000" in text
    assert "sensor_pose=(0, 0, 0)" in text
    assert "below_min='invalid', at_max='obstacle', above_max='invalid'" in text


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
    with pytest.warns(SensorWarning, match=r"50 below range_min 0\.12 m \(below_min='invalid'\)"):
        make_scan([1.0] + [0.0] * 50).check()
    with pytest.warns(SensorWarning, match="50 masked by valid="):
        make_scan([1.0] * 51, valid=[True] + [False] * 50).check()


def test_check_counts_negative_inf_as_obstacles() -> None:
    # Since sensor semantics −inf is an object closer than range_min, not a fault: the
    # scan is healthy (and a filter stops in front of it).
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert make_scan([1.0] + [-math.inf] * 50).check() is True
        assert make_scan([0.0] * 50, below_min="obstacle").check() is True
        assert make_scan([RANGE_MAX] * 50, at_max="free").check() is True
    with pytest.warns(SensorWarning):
        make_scan([1.0] + [RANGE_MAX] * 50, at_max="invalid").check()


def test_check_rejects_bad_threshold() -> None:
    with pytest.raises(InvalidParameterError, match="min_valid_fraction"):
        make_scan([1.0]).check(1.5)


# ------------------------------------------------------------- with_ranges
_SLOTS = tuple(LaserScan.__slots__)


def _slot_bits(scan: LaserScan) -> dict[str, Any]:
    """Every slot of a scan, arrays and floats by their bits (signed zeros and NaN kept)."""
    state: dict[str, Any] = {}
    for name in _SLOTS:
        value = object.__getattribute__(scan, name)
        if isinstance(value, np.ndarray):
            value = (value.dtype, value.shape, value.flags.writeable, value.tobytes())
        elif isinstance(value, float):
            value = np.float64(value).tobytes()
        elif isinstance(value, tuple):
            value = tuple(np.float64(v).tobytes() for v in value)
        state[name] = value
    return state


@given(
    st.integers(1, 120).flatmap(
        lambda n: st.tuples(
            hnp.arrays(st.sampled_from([np.float32, np.float64]), n, elements=st.floats(width=32)),
            hnp.arrays(np.float64, n, elements=st.floats(width=32)),
            st.one_of(st.none(), hnp.arrays(np.bool_, n)),
        )
    ),
    st.sampled_from([-0.0, 0.0, -math.pi, 0.25]),
    st.one_of(st.none(), st.floats(-1e9, 1e9)),
    st.sampled_from([(0.0, 0.0, 0.0), (-0.0, 0.0, 0.0), (0.1, -0.2, 3.0)]),
    st.sampled_from(["invalid", "obstacle"]),
    st.sampled_from(["obstacle", "free", "invalid"]),
    st.sampled_from(["invalid", "free"]),
)
def test_with_ranges_is_the_constructor_bit_for_bit(
    arrays: tuple[Any, Any, Any], angle_min: float, time: float | None,
    pose: tuple[float, float, float], below_min: Any, at_max: Any, above_max: Any,
) -> None:  # fmt: skip
    """A scan's sweep read again is the scan built anew from its fields, every slot the same
    bits, and it classifies as that scan does."""
    first, ranges, valid = arrays
    increment = 2 * math.pi / max(len(first), 360)
    fields: dict[str, Any] = {
        "valid": valid, "sensor_pose": pose, "below_min": below_min, "at_max": at_max,
        "above_max": above_max,
    }  # fmt: skip
    sweep = LaserScan(first, angle_min, increment, RANGE_MIN, RANGE_MAX, 5.0, **fields)
    again = sweep.with_ranges(ranges, time)
    anew = LaserScan(ranges, angle_min, increment, RANGE_MIN, RANGE_MAX, time, **fields)
    assert type(again) is LaserScan
    assert _slot_bits(again) == _slot_bits(anew)
    assert again.invalid_counts == anew.invalid_counts
    assert again.points().tobytes() == anew.points().tobytes()
    assert sweep.ranges.tobytes() == np.asarray(first, dtype=np.float64).tobytes()  # unchanged


def test_with_ranges_checks_what_it_does_not_share() -> None:
    sweep = make_scan([1.0, 2.0, 3.0], time=1.0)
    with pytest.raises(DimensionError, match="got 2 readings, expected 3"):
        sweep.with_ranges([1.0, 2.0])
    with pytest.raises(InvalidParameterError, match="ranges"):
        sweep.with_ranges([[1.0, 2.0, 3.0]])
    with pytest.raises(InvalidParameterError, match="ranges"):
        sweep.with_ranges(["1", "2", "3"])
    for time in (math.nan, math.inf, "soon"):
        with pytest.raises(InvalidParameterError, match="time"):
            sweep.with_ranges([1.0, 2.0, 3.0], time)  # type: ignore[arg-type]
    source = np.array([1.0, 2.0, 3.0])
    again = sweep.with_ranges(source, 2.0)
    source[0] = 9.0  # a copy, read-only, as the constructor's
    assert again.ranges.tolist() == [1.0, 2.0, 3.0]
    assert not again.ranges.flags.writeable
    assert again.time == 2.0
    assert sweep.time == 1.0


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


@pytest.mark.parametrize("stamp", [12.5, 12, np.float64(12.5), np.float32(12.5), np.int64(12)])
def test_from_message_plain_number_stamp(stamp: object) -> None:
    # Some simulators publish the stamp as a plain number of seconds.
    scan = LaserScan.from_message(_message(stamp))
    assert scan.time == float(stamp)  # type: ignore[arg-type]
    assert isinstance(scan.time, float)


@pytest.mark.parametrize(
    ("stamp", "message"),
    [
        (True, r"got a header\.stamp of type bool, expected a number \[s\]"),
        (math.nan, r"header\.stamp: got nan, expected a finite number"),
        (10**400, r"header\.stamp: got 1000.*, expected a finite number"),
        (SimpleNamespace(sec=10**400, nanosec=0), r"header\.stamp\.sec: got 1000"),
        ("12.5", r"got a header\.stamp of type str, expected a number \[s\]"),
    ],
)
def test_from_message_bad_number_stamp(stamp: object, message: str) -> None:
    with pytest.raises(InvalidParameterError, match=message):
        LaserScan.from_message(_message(stamp))


class _GenpyTime:
    """The layout of ROS 1 ``genpy.Time``/``rospy.Time``: secs, nsecs and to_sec()."""

    def __init__(self, secs: int, nsecs: int) -> None:
        self.secs = secs
        self.nsecs = nsecs

    def to_sec(self) -> float:
        return self.secs + self.nsecs * 1e-9


def test_from_message_ros1_like_message_and_keywords() -> None:
    # rospy deserialises float32[] as a tuple of Python floats.
    msg = _message(
        _GenpyTime(7, 250_000_000),
        header=SimpleNamespace(seq=3, stamp=_GenpyTime(7, 250_000_000), frame_id="laser"),
        ranges=(1.0, -math.inf, 0.0, 4.0, math.inf),
    )
    scan = LaserScan.from_message(msg, below_min="obstacle", at_max="free")
    assert scan.time == pytest.approx(7.25)
    assert (scan.below_min, scan.at_max, scan.above_max) == ("obstacle", "free", "invalid")
    np.testing.assert_array_equal(scan.obstacle_ranges, [1.0, 0.1, 0.1, math.inf, math.inf])
    np.testing.assert_array_equal(scan.free_mask, [False, False, False, True, True])


def test_from_message_ros2_like_message_and_keywords() -> None:
    # rclpy holds float32[] as array.array('f') and the stamp as builtin_interfaces/Time.
    msg = _message(
        SimpleNamespace(sec=3, nanosec=5),
        ranges=array.array("f", [1.0, 2.0, math.nan, 0.5]),
    )
    scan = LaserScan.from_message(
        msg, valid=[True, False, True, True], sensor_pose=(0.1, -0.05, math.pi / 2)
    )
    assert scan.time == pytest.approx(3.000000005, abs=1e-12)
    assert scan.n_valid == 2
    assert scan.invalid_counts.masked == 1
    assert scan.sensor_pose == (0.1, -0.05, math.pi / 2)
    # Beam 0 at −1 rad reads 1 m; the sensor looks left (yaw = π/2) from (0.1, −0.05).
    x, y = math.cos(-1.0 + math.pi / 2), math.sin(-1.0 + math.pi / 2)
    np.testing.assert_allclose(scan.points()[0], [0.1 + x, -0.05 + y], atol=1e-7)
    with pytest.raises(DimensionError, match=r"valid: got shape \(2,\), expected \(4,\)"):
        LaserScan.from_message(msg, valid=[True, False])


def _first_bag_message() -> Any:
    path = require_shared_data_dir(BAG_NAME)
    highlevel = pytest.importorskip("rosbags.highlevel", reason="rosbags not installed")
    with highlevel.AnyReader([path]) as reader:
        connection = next(c for c in reader.connections if c.topic == "/scan")
        for _, _, raw in reader.messages(connections=[connection]):
            return reader.deserialize(raw, connection.msgtype)
    raise AssertionError(f"{path}: no /scan message")


def test_from_message_real_rosbags_message() -> None:
    msg = _first_bag_message()  # a real sensor_msgs/LaserScan of the CCNY bag, via rosbags
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (1282836370, 970876375)
    scan = LaserScan.from_message(msg, sensor_pose=(0.08, 0.0, 0.0))
    assert scan.time == pytest.approx(1282836370.970876375, abs=1e-6)
    assert scan.n_beams == len(msg.ranges) == 681
    np.testing.assert_array_equal(scan.ranges, np.asarray(msg.ranges, dtype=np.float64))
    plain = LaserScan.from_message(msg)
    np.testing.assert_allclose(scan.points(), plain.points() + np.array([0.08, 0.0]), atol=1e-15)
    zeros = int(np.count_nonzero(np.asarray(msg.ranges) < msg.range_min))
    assert zeros > 0
    assert LaserScan.from_message(msg, below_min="obstacle").n_valid == plain.n_valid + zeros


def test_from_message_rosbags_ros2_cdr_round_trip() -> None:
    # A ROS 2 message built with rosbags' typestore, serialised to CDR and read back.
    typesys = pytest.importorskip("rosbags.typesys", reason="rosbags not installed")
    store = typesys.get_typestore(typesys.Stores.ROS2_HUMBLE)
    types = store.types
    msg = types["sensor_msgs/msg/LaserScan"](
        header=types["std_msgs/msg/Header"](
            stamp=types["builtin_interfaces/msg/Time"](sec=42, nanosec=125_000_000),
            frame_id="base_scan",
        ),
        angle_min=0.0,
        angle_max=0.75,
        angle_increment=0.25,
        time_increment=0.0,
        scan_time=0.2,
        range_min=0.12,
        range_max=3.5,
        ranges=np.array([1.0, -np.inf, np.inf, np.nan], dtype=np.float32),
        intensities=np.zeros(4, dtype=np.float32),
    )
    raw = store.serialize_cdr(msg, "sensor_msgs/msg/LaserScan")
    scan = LaserScan.from_message(store.deserialize_cdr(raw, "sensor_msgs/msg/LaserScan"))
    assert scan.time == pytest.approx(42.125)
    np.testing.assert_allclose(scan.obstacle_ranges, [1.0, 0.12, math.inf, math.inf])
    assert (scan.n_valid, scan.n_free, scan.invalid_counts.nan) == (2, 1, 1)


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
        assert counts.nan == counts.inf == counts.above_max == counts.at_max == 0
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


# The counts quoted in LaserScan's docstring, which justify the default rules.
_RECORDINGS = [
    # (name, scans, zeros, error codes 0 < r < range_min, shortest real return [m])
    ("bag", 360, 12_699, 643, 0.286),
    ("breezyslam_exp1.dat", 756, 270_531, 14_391, 0.250),
    ("breezyslam_exp2.dat", 641, 241_617, 10_795, 0.225),
]


@pytest.mark.parametrize(("name", "n_scans", "n_zeros", "n_codes", "shortest"), _RECORDINGS)
def test_default_rules_on_the_real_recordings(
    name: str, n_scans: int, n_zeros: int, n_codes: int, shortest: float
) -> None:
    if name == "bag":
        scans = list(iter_bag_scans())
    else:
        scans = [scan for _, scan, _ in iter_breezyslam_scans(name)]
    assert len(scans) == n_scans
    ranges = np.stack([scan.ranges for scan in scans])
    assert int(np.count_nonzero(ranges == 0.0)) == n_zeros
    assert int(np.count_nonzero((ranges > 0.0) & (ranges < scans[0].range_min))) == n_codes
    assert sum(scan.invalid_counts.at_max + scan.invalid_counts.above_max for scan in scans) == 0
    for scan in scans:
        # The defaults classify every beam as before sensor semantics: a point exactly
        # when range_min <= r <= range_max, never free, and everything else invalid.
        old_valid = (scan.ranges >= scan.range_min) & (scan.ranges <= scan.range_max)
        np.testing.assert_array_equal(scan.valid_mask, old_valid)
        assert scan.n_free == 0
        assert scan.invalid_counts.n_invalid == scan.invalid_counts.below_min
    assert np.min(np.concatenate([scan.valid_ranges() for scan in scans])) == pytest.approx(
        shortest, abs=5e-4
    )
    # below_min="obstacle" would put a point at range_min (2 cm) in most scans.
    near = sum(bool(np.any(scan.ranges < scan.range_min)) for scan in scans)
    assert near == (312 if name == "bag" else n_scans)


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


def test_pickle_round_trip_keeps_mask_pose_and_rules() -> None:
    scan = make_scan(
        [1.0, 0.0, RANGE_MAX, 9.0, -math.inf],
        valid=[True, True, True, True, False],
        sensor_pose=(0.08, -0.02, 0.3),
        below_min="obstacle",
        at_max="free",
        above_max="free",
    )
    scan.points()  # fill the caches first: they are rebuilt, not pickled
    copy = pickle.loads(pickle.dumps(scan))
    assert copy.sensor_pose == scan.sensor_pose
    assert (copy.below_min, copy.at_max, copy.above_max) == ("obstacle", "free", "free")
    np.testing.assert_array_equal(copy.valid, scan.valid)
    np.testing.assert_array_equal(copy.obstacle_ranges, scan.obstacle_ranges)
    np.testing.assert_array_equal(copy.free_mask, scan.free_mask)
    np.testing.assert_array_equal(copy.points(), scan.points())
    assert copy.invalid_counts == scan.invalid_counts
    with pytest.raises(AttributeError, match="immutable"):
        copy.sensor_pose = (0.0, 0.0, 0.0)


def test_breezyslam_sensor_pose_gives_robot_frame_points() -> None:
    laser = next(iter_breezyslam_scans("breezyslam_exp1.dat"))[1]
    robot = next(iter_breezyslam_scans("breezyslam_exp1.dat", sensor_pose=BREEZYSLAM_SENSOR_POSE))[
        1
    ]
    assert robot.sensor_pose == (0.145, 0.0, 0.0)
    np.testing.assert_allclose(robot.points(), laser.points() + np.array([0.145, 0.0]), atol=1e-15)


def test_extreme_scalars_raise_or_classify() -> None:
    with pytest.raises(InvalidParameterError, match="expected beam angles that are finite"):
        make_scan([1.0, 2.0, 3.0], angle_increment=1e308)
    with pytest.raises(InvalidParameterError, match="range_max: got 1000"):
        make_scan([1.0], range_max=10**400)
    # range_max at the top of the float range: +inf stays free, not "at range_max".
    top = float(np.finfo(np.float64).max)
    scan = make_scan([math.inf, top, 1.0], range_max=top, at_max="invalid")
    np.testing.assert_array_equal(scan.free_mask, [True, False, False])
    np.testing.assert_array_equal(scan.valid_mask, [False, False, True])
    assert scan.invalid_counts.at_max == 1


_ANY_VALUE = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(-(10**400), 10**400),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=3),
    st.lists(st.floats(allow_nan=True, allow_infinity=True), max_size=5),
    st.lists(st.booleans(), max_size=5),
    hnp.arrays(
        st.sampled_from([np.float16, np.float32, np.float64, np.int8, np.bool_, np.complex64]),
        hnp.array_shapes(min_dims=0, max_dims=2, max_side=4),
    ),
)


@settings(deadline=None, max_examples=300)
@given(
    st.dictionaries(
        st.sampled_from(
            ["ranges", "angle_min", "angle_increment", "range_min", "range_max", "stamp"]
        ),
        _ANY_VALUE,
    ),
    st.dictionaries(
        st.sampled_from(["valid", "sensor_pose", "below_min", "at_max", "above_max"]), _ANY_VALUE
    ),
)
def test_from_message_raises_only_hnbf_errors(
    fields: dict[str, Any], options: dict[str, Any]
) -> None:
    # Any field may be garbage: the result is a scan whose points are finite, or an HNBFError.
    base: dict[str, Any] = {
        "ranges": [1.0, -math.inf, 0.0, math.nan, math.inf],
        "angle_min": -1.0,
        "angle_increment": 0.5,
        "range_min": 0.1,
        "range_max": 4.0,
    }
    base.update(fields)
    stamp = base.pop("stamp", 1.0)
    msg = SimpleNamespace(header=SimpleNamespace(stamp=stamp), **base)
    try:
        scan = LaserScan.from_message(msg, **options)
    except HNBFError:
        return
    counts = scan.invalid_counts
    assert counts.n_invalid + scan.n_free + scan.n_valid == scan.n_beams
    assert np.all(np.isfinite(scan.points()))
    pickle.loads(pickle.dumps(scan))
