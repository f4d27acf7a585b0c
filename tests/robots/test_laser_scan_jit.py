"""The compiled classification of a scan (hnbf.robots.laser_scan_jit) against the NumPy path.

Masks and counts are exact, so every array and count a scan exposes must be identical, bit
for bit, whichever path classified it, on every kind of reading, with and without a mask.
"""

from __future__ import annotations

import math
from typing import Any

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from tests.readings import readings

from hnbf import LaserScan, _jit
from hnbf.robots import laser_scan

if not _jit.enabled():
    pytest.skip(
        "the compiled kernels need numba (the fast extra) and HNBF_JIT not set to 0",
        allow_module_level=True,
    )

RANGE_MIN, RANGE_MAX = 0.12, 3.5
_READINGS = readings(RANGE_MIN, RANGE_MAX)


def _exposed(scan: LaserScan) -> tuple[Any, ...]:
    return (
        scan.obstacle_ranges.tobytes(),
        scan.valid_mask.tobytes(),
        scan.free_mask.tobytes(),
        scan.usable_mask.tobytes(),
        scan.invalid_counts,
        scan.n_valid,
        scan.n_free,
        scan.points().tobytes(),
    )


@settings(deadline=None, max_examples=200)
@given(
    st.lists(_READINGS, min_size=1, max_size=400),
    st.booleans(),
    st.sampled_from(["invalid", "obstacle"]),
    st.sampled_from(["obstacle", "free", "invalid"]),
    st.sampled_from(["invalid", "free"]),
    st.sampled_from([(0.0, 0.0, 0.0), (0.1, -0.05, 0.3), (0.0, 0.2, -1.0), (-0.3, 0.0, 0.0)]),
    st.randoms(use_true_random=False),
)
def test_compiled_classes_equal_numpy_classes(
    ranges: list[float],
    with_mask: bool,
    below_min: Any,
    at_max: Any,
    above_max: Any,
    sensor_pose: tuple[float, float, float],
    random: Any,
) -> None:
    valid = [random.random() < 0.8 for _ in ranges] if with_mask else None

    def build() -> LaserScan:
        return LaserScan(
            ranges, -math.pi, 2 * math.pi / 400, RANGE_MIN, RANGE_MAX,
            valid=valid, sensor_pose=sensor_pose, below_min=below_min, at_max=at_max,
            above_max=above_max,
        )  # fmt: skip

    compiled = build()
    compiled_view = _exposed(compiled)
    assert laser_scan._KERNELS[0] is not None  # classified by the compiled kernel
    saved = list(laser_scan._KERNELS)
    laser_scan._KERNELS[:] = [None, None]
    try:
        numpy_view = _exposed(build())
    finally:
        laser_scan._KERNELS[:] = saved
    assert compiled_view == numpy_view
    for array in (compiled.valid_mask, compiled.free_mask, compiled.obstacle_ranges):
        assert not array.flags.writeable
        assert array.shape == (len(ranges),)


def test_compiled_masks_cannot_be_made_writeable() -> None:
    scan = LaserScan([1.0, math.inf, 2.0], 0.0, 0.1, RANGE_MIN, RANGE_MAX)
    assert scan.n_valid == 2
    assert laser_scan._KERNELS[0] is not None
    for array in (scan.valid_mask, scan.free_mask):
        with pytest.raises(ValueError, match="WRITEABLE"):
            array.flags.writeable = True
        with pytest.raises(ValueError, match="read-only"):
            array[0] = not array[0]
