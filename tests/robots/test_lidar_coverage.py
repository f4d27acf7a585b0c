"""The coverage rule's virtual unseen points (hnbf.robots.lidar_coverage), gap by gap."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import real_scans
from hnbf import LaserScan, LidarSafetyFilter, _jit
from hnbf._typing import FloatArray
from hnbf.robots.lidar_coverage import (
    FINEST_VIRTUAL_SPACING,
    _compiled_gap_rays,
    _Coverage,
    unseen_limits,
)


def virtual_points_gap_by_gap(coverage: _Coverage, footprint: float, width: float) -> FloatArray:
    """The rule of ``_Coverage.virtual_points`` written one gap at a time: a gap of width w from
    start a gets n = max(⌈w / step⌉ − 1, 1) points at a + w k / (n + 1), k = 1 … n, at
    max(footprint, width / w) (``footprint`` where it leaves the field of view) ≤ range_max,
    with step = the increment, within [0.05°, 1°]."""
    assert coverage.angles is not None
    angles = coverage.angles
    if not angles.shape[0]:
        gaps = [(0.0, 2.0 * math.pi, False)]
    else:
        order = np.argsort(np.remainder(angles - coverage.first, 2.0 * math.pi))
        ordered = angles[order]
        following = np.append(ordered[1:], ordered[0] + 2.0 * math.pi)
        gap = np.remainder(following - ordered, 2.0 * math.pi)
        gap[gap == 0.0] = 2.0 * math.pi if ordered.shape[0] == 1 else 0.0
        inside = [True] * ordered.shape[0]
        inside[-1] = coverage.turn
        gaps = [
            (float(ordered[i]), float(gap[i]), inside[i])
            for i in range(ordered.shape[0])
            if gap[i] > 1.5 * coverage.increment
        ]
    step = min(max(coverage.increment, math.radians(0.05)), math.radians(1.0))
    blocks = [np.zeros((0, 2))]
    for start, span, within in gaps:
        count = max(math.ceil(span / step) - 1, 1)
        directions = start + span * np.arange(1, count + 1) / (count + 1)
        reach = min(max(footprint, width / span) if within else footprint, coverage.range_max)
        x, y = coverage.origin
        blocks.append(
            np.column_stack((x + reach * np.cos(directions), y + reach * np.sin(directions)))
        )
    return np.concatenate(blocks)


@settings(max_examples=80, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    fov_degrees=st.sampled_from([1e-6, 30.0, 120.0, 240.0, 359.0, 359.9, 360.0]),
    invalid=st.sampled_from([0.0, 0.02, 0.3, 0.55, 0.99, 1.0]),
    beams=st.integers(1, 800),
    yaw=st.sampled_from([0.0, math.pi, -2.0]),
)
def test_virtual_points_are_those_of_the_rule_gap_by_gap(
    seed: int, fov_degrees: float, invalid: float, beams: int, yaw: float
) -> None:
    """Bit for bit against the rule written per gap: every field of view from 30° to a full
    turn, and one of 1e-6° (its increment far below the finest spacing), one beam to 800,
    none to all beams invalid (scattered), sensors turned on their mount. With numba, the
    compiled pass's directions and reaches are also those of the NumPy lines, bit for bit."""
    rng = np.random.default_rng(seed)
    fov = math.radians(fov_degrees)
    ranges = rng.uniform(0.3, 4.0, beams)
    ranges[rng.uniform(size=beams) < invalid] = 0.0
    scan = LaserScan(ranges, -fov / 2, fov / beams, 0.02, 5.0, sensor_pose=(0.03, -0.01, yaw))
    coverage = _Coverage(scan, yaw, (0.03, -0.01))
    if coverage.full:
        return  # every direction seen: no virtual point is ever asked for
    assert coverage.angles is not None
    step = max(min(coverage.increment, math.radians(1.0)), FINEST_VIRTUAL_SPACING)
    for footprint, width in ((0.15, 0.1), (0.15, 3.0), (6.0, 0.1)):
        compiled = _compiled_gap_rays(coverage, footprint, width, step)
        if _jit.enabled() and coverage.angles.shape[0]:  # (none usable: one gap, in NumPy)
            assert compiled is not None
            angles, reach = coverage._gap_rays(footprint, width, step)
            assert compiled[0].tobytes() == angles.tobytes()
            assert compiled[1].tobytes() == reach.tobytes()
        got = coverage.virtual_points(footprint, width)
        expected = virtual_points_gap_by_gap(coverage, footprint, width)
        assert got.shape == expected.shape
        assert got.tobytes() == expected.tobytes()


def test_the_compiled_gap_pass_leaves_unsorted_angles_and_a_full_output_to_numpy() -> None:
    """Angles that do not increase from the first (a wrap NumPy's sort must order), and more
    points than the outputs hold: −1, nothing decided; sorted ones: NumPy's rays."""
    if not _jit.enabled():
        pytest.skip("numba is not installed or HNBF_JIT=0: no compiled pass to compare")
    from hnbf.robots.lidar_coverage_jit import compiled_gap_rays

    kernel = compiled_gap_rays()
    out = np.empty(4000), np.empty(4000)
    step = math.radians(1.0)
    wrapped = np.array([0.0, 1.0, 7.0])  # 7 rad is 0.72 rad past a turn: before 1.0
    assert kernel(wrapped, 0.0, 0.1, False, 0.15, 0.1, 5.0, step, *out) == -1
    tied = np.array([0.0, 0.5, 0.5])
    assert kernel(tied, 0.0, 0.1, False, 0.15, 0.1, 5.0, step, *out) == -1
    small = np.empty(3), np.empty(3)
    assert kernel(np.array([0.0, 1.0]), 0.0, 0.1, False, 0.15, 0.1, 5.0, step, *small) == -1
    total = kernel(np.array([0.0, 1.0]), 0.0, 0.1, False, 0.15, 0.1, 5.0, step, *out)
    assert total == math.ceil(1.0 / step) - 1 + math.ceil((2.0 * math.pi - 1.0) / step) - 1


@settings(max_examples=60, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    fov_degrees=st.sampled_from([30.0, 120.0, 240.0, 360.0]),
    invalid=st.sampled_from([0.0, 0.1, 0.55]),
    moved=st.booleans(),
)
def test_the_compiled_unseen_limits_are_numpys(
    seed: int, fov_degrees: float, invalid: float, moved: bool
) -> None:
    """``unseen_limits`` compiled (one pass over the virtual points) against its NumPy lines,
    bit for bit: scans of 30–360° with dropped beams, at the scan's pose and moved by eq. (15)'s
    frame, footprints from 0.05 to 0.6 m and gains of 0.5–20 1/s (limits ahead, behind, both
    and none)."""
    if not _jit.enabled():
        pytest.skip("numba is not installed or HNBF_JIT=0: no compiled pass to compare")
    rng = np.random.default_rng(seed)
    beams = int(rng.integers(20, 700))
    fov = math.radians(fov_degrees)
    ranges = rng.uniform(0.2, 4.0, beams)
    ranges[rng.uniform(size=beams) < invalid] = math.nan
    scan = LaserScan(ranges, -fov / 2, fov / beams, 0.02, 5.0)
    lidar = LidarSafetyFilter(
        0.05, float(rng.uniform(0.1, 0.65)), unseen_gain=float(rng.uniform(0.5, 20.0))
    )
    coverage = _Coverage(scan, 0.0)
    frame = (
        (math.cos(0.3), math.sin(0.3), float(rng.normal(0, 0.1)), float(rng.normal(0, 0.1)))
        if moved
        else None
    )
    found = unseen_limits(lidar, coverage, frame)
    with pytest.MonkeyPatch.context() as patch:
        patch.setenv("HNBF_JIT", "0")
        expected = unseen_limits(lidar, coverage, frame)
    assert found == expected
    if found is not None:
        assert all(type(bound) is float for bound in found)


def test_virtual_points_of_a_real_240_degree_log_are_those_of_the_rule_gap_by_gap() -> None:
    """The BreezySLAM log (about 55 % invalid readings, scattered: hundreds of gaps a scan)."""
    for count, (_, scan, _) in enumerate(
        real_scans.iter_breezyslam_scans(sensor_pose=real_scans.BREEZYSLAM_SENSOR_POSE)
    ):
        pose = scan.sensor_pose
        coverage = _Coverage(scan, pose[2], (pose[0], pose[1]))
        got = coverage.virtual_points(0.15, 0.1)
        assert got.shape[0] > 100
        assert got.tobytes() == virtual_points_gap_by_gap(coverage, 0.15, 0.1).tobytes()
        if count == 50:
            break


def test_a_fine_scanner_gets_virtual_points_at_the_finest_spacing_not_one_per_increment() -> None:
    """A valid scan of 100 beams every 1e-6 rad sees 0.0057°: its unseen directions get one
    virtual point every 0.05° (7,200 for the turn), not 2π / Δα = 6.3 million, all at the
    footprint and about the sensor, spanning the unseen turn to within one spacing."""
    scan = LaserScan(np.full(100, 1.0), -50e-6, 1e-6, 0.02, 5.0)
    coverage = _Coverage(scan, 0.0)
    points = coverage.virtual_points(0.15, 0.1)
    assert points.shape[0] == math.ceil((2.0 * math.pi - 99e-6) / FINEST_VIRTUAL_SPACING) - 1
    np.testing.assert_allclose(np.hypot(points[:, 0], points[:, 1]), 0.15, rtol=1e-12)
    angles = np.sort(np.remainder(np.arctan2(points[:, 1], points[:, 0]), 2.0 * math.pi))
    assert np.diff(angles).max() <= FINEST_VIRTUAL_SPACING * (1.0 + 1e-9)
    assert angles[0] <= 50e-6 + FINEST_VIRTUAL_SPACING  # from the view's edge, all the way round
    assert angles[-1] >= 2.0 * math.pi - 50e-6 - FINEST_VIRTUAL_SPACING
