"""The compiled minima of B scans (hnbf.robots.batch_rows_jit) against the NumPy path.

Both classify every beam by LaserScan's reading rules and form g, I_ε, h_b and the counts with
the same floating-point operations, so every array the batch reads must be identical, bit for
bit, whichever path made it: on every kind of reading, under every rule, for nominal offsets
and safe distances where l² − d² is zero too (a zero minimum then gives h_b its sign).
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from tests.readings import readings

from hnbf import LaserScan, LidarSafetyFilter, _jit
from hnbf.robots import batch_rows
from hnbf.robots.batch import ScanGeometry

if not _jit.enabled():
    pytest.skip(
        "the compiled kernels need numba (the fast extra) and HNBF_JIT not set to 0",
        allow_module_level=True,
    )

RANGE_MIN, RANGE_MAX = 0.12, 3.5
# Also −0.0, a reading just below range_max's tolerance, one that overflows g, and 2·0.1.
_READINGS = readings(RANGE_MIN, RANGE_MAX, -0.0, RANGE_MAX * (1 - 2.0**-23), 1e308, 0.2)


@contextmanager
def _numpy_path() -> Iterator[None]:
    """ScanMinima.of on its NumPy path (the compiled pass off) within the block."""
    kernel = batch_rows._minima_kernel()
    batch_rows._minima_kernel.kernel = None
    try:
        yield
    finally:
        batch_rows._minima_kernel.kernel = kernel


def _numpy_minima(*args: Any, **kwargs: Any) -> batch_rows.ScanMinima:
    with _numpy_path():
        return batch_rows.ScanMinima.of(*args, **kwargs)


def _read(minima: batch_rows.ScanMinima, lidar: LidarSafetyFilter, geometry: ScanGeometry,
          ranges: np.ndarray) -> list[bytes]:  # fmt: skip
    robots = np.arange(ranges.shape[0])
    some = robots[::2]
    return [
        minima.g.tobytes(), minima.mask.tobytes(), minima.h_min.tobytes(),
        minima.count.tobytes(), minima.n_usable.tobytes(),
        minima.usable_of(robots).tobytes(), minima.usable_of(some).tobytes(),
        *(array.tobytes() for array in minima.rows(lidar, geometry, ranges, robots)),
        *(array.tobytes() for array in minima.rows(lidar, geometry, ranges, some)),
    ]  # fmt: skip


@settings(deadline=None, max_examples=150)
@given(
    st.integers(1, 6),
    st.integers(1, 40),
    st.data(),
    st.sampled_from(["invalid", "obstacle"]),
    st.sampled_from(["obstacle", "free", "invalid"]),
    st.sampled_from(["invalid", "free"]),
    st.sampled_from([(0.05, 0.2), (0.1, 0.1), (0.2, 0.35)]),
    st.sampled_from([0.0, 0.2, 1e6]),
    st.booleans(),
)
def test_compiled_minima_equal_numpy_minima(
    robots: int,
    beams: int,
    data: st.DataObject,
    below_min: Any,
    at_max: Any,
    above_max: Any,
    offsets: tuple[float, float],
    eps: float,
    scratch: bool,
) -> None:
    ranges = np.array(
        data.draw(
            st.lists(
                st.lists(_READINGS, min_size=beams, max_size=beams),
                min_size=robots,
                max_size=robots,
            )
        )
    )
    geometry = ScanGeometry(
        -math.pi, 2 * math.pi / beams, RANGE_MIN, RANGE_MAX,
        below_min=below_min, at_max=at_max, above_max=above_max,
    )  # fmt: skip
    lidar = LidarSafetyFilter(*offsets, eps=eps)
    compiled = batch_rows.ScanMinima.of(lidar, geometry, ranges, scratch=scratch)
    got = _read(compiled, lidar, geometry, ranges)
    numpy = _numpy_minima(lidar, geometry, ranges, scratch=scratch)
    assert got == _read(numpy, lidar, geometry, ranges)
    # Each robot's classes are its LaserScan's.
    for b in range(robots):
        scan = geometry.scan(ranges[b])
        assert compiled.obstacle[b].tobytes() == scan.obstacle_ranges.tobytes()
        assert compiled.usable[b].tobytes() == scan.usable_mask.tobytes()


def test_a_zero_minimum_keeps_numpys_sign() -> None:
    """With l = d, h_b = min g is zero for a beam at 0 m (range_min 0): −0.0 or +0.0 as NumPy's
    reduction gives it, in every row."""
    beams = 16
    geometry = ScanGeometry(-math.pi, 2 * math.pi / beams, 0.0, RANGE_MAX)
    lidar = LidarSafetyFilter(0.1, 0.1)
    two_l_cos = 0.2 * np.cos(geometry.scan(np.ones(beams)).angles())
    ranges = np.full((4, beams), 2.0)
    ranges[0, 3] = 0.0  # g = (0 − 2l cos α)·0 = −0.0 where cos α > 0
    ranges[1, 0] = 0.0  # cos α = −1: +0.0
    ranges[2, [0, 8]] = 0.0  # both signs in one row
    ranges[3, 5] = two_l_cos[5]  # r = 2l cos α: +0.0
    compiled = batch_rows.ScanMinima.of(lidar, geometry, ranges)
    numpy = _numpy_minima(lidar, geometry, ranges)
    assert compiled.h_min.tobytes() == numpy.h_min.tobytes()
    assert (compiled.h_min == 0.0).all()


def test_filter_batch_same_with_either_minima() -> None:
    """filter_batch's answers do not depend on which path made the minima."""
    rng = np.random.default_rng(7)
    beams = 360
    ranges = rng.uniform(0.15, 3.0, (50, beams))
    ranges[rng.random(ranges.shape) < 0.02] = math.nan
    ranges[rng.random(ranges.shape) < 0.05] = math.inf
    ranges[rng.random(ranges.shape) < 0.01] = RANGE_MAX
    geometry = ScanGeometry(-math.pi, 2 * math.pi / beams, RANGE_MIN, RANGE_MAX)
    lidar = LidarSafetyFilter(0.05, 0.2, input_bounds=((-0.22, -2.84), (0.22, 2.84)))
    u_nom = np.column_stack((rng.uniform(0.1, 0.22, 50), rng.uniform(-1, 1, 50)))
    compiled = lidar.filter_batch(ranges, u_nom, geometry=geometry)
    with _numpy_path():
        numpy = lidar.filter_batch(ranges, u_nom, geometry=geometry)
    assert compiled.u.tobytes() == numpy.u.tobytes()
    assert (compiled.status == numpy.status).all()
    assert compiled.h.tobytes() == numpy.h.tobytes()
    scans = [LaserScan(r, -math.pi, 2 * math.pi / beams, RANGE_MIN, RANGE_MAX) for r in ranges]
    assert lidar.filter_batch(scans, u_nom).u.tobytes() == compiled.u.tobytes()
