"""Scan memory (hnbf.robots.lidar_memory): the virtual points' push against every step tested."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import real_scans
from hnbf import LaserScan, LidarSafetyFilter
from hnbf._typing import FloatArray
from hnbf.robots import lidar_memory
from hnbf.robots.lidar_coverage import _Coverage
from hnbf.robots.lidar_memory import MEMORY_HORIZON, MEMORY_STEP, _push, _Seen, push_kernel


def exhaustive_push(
    virtual: FloatArray, coverage: _Coverage, kept: list[_Seen], pose: tuple[float, float, float]
) -> FloatArray:
    """The rule of ``_push`` by its definition: every step of every ray against every scan, as
    far as ``range_max`` or :data:`MEMORY_HORIZON` beyond the nearest start."""
    ox, oy = coverage.origin
    dx, dy = virtual[:, 0] - ox, virtual[:, 1] - oy
    start = np.hypot(dx, dy)
    ux, uy = dx / start, dy / start
    travel = min(coverage.range_max - float(start.min()), MEMORY_HORIZON)
    steps = np.arange(0.0, max(travel, 0.0), MEMORY_STEP)
    if not steps.shape[0]:
        return virtual
    reach = np.minimum(start[:, None] + steps[None, :], coverage.range_max)
    local = np.stack((ox + reach * ux[:, None], oy + reach * uy[:, None]), axis=-1)
    x, y, theta = pose
    cos, sin = math.cos(theta), math.sin(theta)
    world_x = x + cos * local[..., 0] - sin * local[..., 1]
    world_y = y + sin * local[..., 0] + cos * local[..., 1]
    free = np.zeros(reach.shape, dtype=bool)
    for entry in kept:
        free |= entry.sees_free(world_x, world_y)
    moved = start.copy()
    for j in range(reach.shape[0]):
        run = 0
        while run < steps.shape[0] and free[j, run]:
            run += 1
        if run > 0:
            moved[j] = reach[j, run - 1]
    return np.column_stack((ox + moved * ux, oy + moved * uy))


def _scan(
    rng: np.random.Generator, beams: int, fov: float, invalid: float, sensor: tuple[float, ...]
) -> LaserScan:
    """A scanner of ``fov`` [rad]: walls 0.4–4 m away in runs, ``invalid`` of the beams 0."""
    runs = rng.uniform(0.4, 4.0, max(beams // 12, 1))
    ranges = np.repeat(runs, -(-beams // runs.shape[0]))[:beams] + rng.normal(0.0, 0.01, beams)
    ranges[rng.uniform(size=beams) < invalid] = 0.0
    ranges[rng.uniform(size=beams) < 0.05] = math.inf
    return LaserScan(
        ranges,
        -fov / 2,
        fov / (beams - 1),
        0.02,
        5.0,
        sensor_pose=(sensor[0], sensor[1], sensor[2]),
    )


def _pose(rng: np.random.Generator, k: int) -> tuple[float, float, float]:
    return (0.1 * k + rng.normal(0, 0.02), rng.normal(0, 0.05), 0.15 * k + rng.normal(0, 0.05))


def _scenario(
    rng: np.random.Generator, kept_count: int, fov_degrees: float, invalid: float, yaw: float
) -> tuple[FloatArray, _Coverage, list[_Seen], tuple[float, float, float]]:
    """Virtual points of a new scan, its coverage, ``kept_count`` older scans of a robot that
    drives and turns, and the current pose: one scanner of ``fov_degrees`` turned by ``yaw``
    [rad] on its mount. A scan without virtual points (one that sees every direction, or whose
    gaps are all narrow): 50 points around the sensor instead."""
    sensor = (0.05, -0.01 if yaw else 0.0, yaw)
    fov = math.radians(fov_degrees)
    beams = int(rng.integers(60, 400))
    kept = []
    for k in range(kept_count):
        scan = _scan(rng, beams, fov, invalid, sensor)
        kept.append(_Seen(float(k), _pose(rng, k), sensor, scan.points(), scan))
    coverage = _Coverage(_scan(rng, beams, fov, invalid, sensor), yaw, (sensor[0], sensor[1]))
    virtual = np.zeros((0, 2)) if coverage.full else coverage.virtual_points(0.15, 0.1)
    if not virtual.shape[0]:  # (a 359° scan's one-beam gap has none either; memory skips it)
        virtual = np.column_stack((rng.uniform(-0.3, 0.3, 50), rng.uniform(-0.3, 0.3, 50)))
    return virtual, coverage, kept, _pose(rng, kept_count)


@settings(max_examples=40, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    kept_count=st.integers(1, 12),
    fov_degrees=st.sampled_from([90.0, 180.0, 240.0, 270.0]),
    invalid=st.sampled_from([0.0, 0.1, 0.55]),
    block=st.sampled_from([1, 3, lidar_memory.PUSH_BLOCK, 200]),
)
def test_the_push_stops_each_ray_where_testing_every_step_stops_it(
    seed: int, kept_count: int, fov_degrees: float, invalid: float, block: int
) -> None:
    """Bit for bit against the exhaustive rule, for any block of steps (1: one step at a time;
    200: every step at once), scanners of 90–270° with up to 55 % invalid beams."""
    rng = np.random.default_rng(seed)
    virtual, coverage, kept, pose = _scenario(rng, kept_count, fov_degrees, invalid, 0.0)
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(lidar_memory, "PUSH_BLOCK", block)
        got = _push(virtual, coverage, kept, pose)
    expected = exhaustive_push(virtual, coverage, kept, pose)
    assert got.tobytes() == expected.tobytes()


@pytest.fixture(scope="module")
def compiled_push() -> Any:
    """The compiled push (numba), or a skip without it."""
    kernel = push_kernel()
    if kernel is None:
        pytest.skip("numba is not installed or HNBF_JIT=0: no compiled push to compare")
    return kernel


@settings(max_examples=60, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    kept_count=st.integers(1, 20),
    fov_degrees=st.sampled_from([45.0, 90.0, 179.0, 181.0, 240.0, 270.0, 359.0, 360.0]),
    invalid=st.sampled_from([0.0, 0.1, 0.55]),
    yaw=st.sampled_from([0.0, 3.0, -math.pi]),
)
def test_the_compiled_push_stops_each_ray_where_testing_every_step_stops_it(
    compiled_push: Any, seed: int, kept_count: int, fov_degrees: float, invalid: float, yaw: float
) -> None:
    """The compiled pass (its scans tried from the last that saw the ray free, the wedge no
    beam covers refused without an angle, ρ < r from squares outside a band) bit for bit
    against the exhaustive rule: scanners of 45–360° (wedges wider and narrower than π, and
    none), turned on their mount, with up to 55 % invalid beams and up to 20 kept scans."""
    rng = np.random.default_rng(seed)
    virtual, coverage, kept, pose = _scenario(rng, kept_count, fov_degrees, invalid, yaw)
    got = _push(virtual, coverage, kept, pose, compiled_push)
    expected = exhaustive_push(virtual, coverage, kept, pose)
    assert got.tobytes() == expected.tobytes()
    assert got.tobytes() == _push(virtual, coverage, kept, pose).tobytes()  # NumPy's


def test_the_compiled_test_refuses_the_uncovered_wedge_only_where_no_beam_reaches(
    compiled_push: Any,
) -> None:
    """Points on the two edges of a 240° scanner's view and just past them, and all around:
    the compiled test of one remembered scan (the wedge that no beam covers refused without an
    angle) gives NumPy's answer wherever it decides, and decides everywhere but on a boundary
    between beams (a wedge shrunk by the wrong side, or not at all, changes the half-beam at
    its edges)."""
    from hnbf.robots.lidar_memory_jit import _sees_free, scan_row

    beams, fov = 241, math.radians(240.0)
    increment = fov / (beams - 1)
    scan = LaserScan(np.full(beams, math.inf), -fov / 2, increment, 0.02, 5.0)
    seen = _Seen(0.0, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), scan.points(), scan)
    assert seen.row[9] == 1.0  # the 120° wedge behind: convex, refused without its angle
    # Directions across both edges of the view, half a beam and a micro-radian around them.
    edges = (-fov / 2 - increment / 2, fov / 2 + increment / 2)
    offsets = np.linspace(-2e-6, 2e-6, 41)
    angles = np.concatenate(
        [edge + offsets for edge in edges]
        + [np.linspace(-math.pi, math.pi, 721) + increment / 4]  # off the boundaries
    )
    x, y = 0.5 * np.cos(angles), 0.5 * np.sin(angles)
    table, bounds = np.array([seen.row]), np.array([0, beams + 1], dtype=np.int64)
    found = np.array(
        [
            _sees_free(0, float(p), float(q), table, seen.free_below, bounds)
            for p, q in zip(x, y, strict=True)
        ]
    )
    expected = seen.sees_free(x, y)
    decided = found >= 0
    assert np.array_equal(found[decided] == 1, expected[decided])
    assert np.count_nonzero(~decided) <= 2  # the two edges' exact boundaries, at most
    assert 0 < np.count_nonzero(expected) < expected.shape[0]
    assert scan_row((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), -math.pi / 4, 0.01, 10)[9] == 0.0
    # A mount turned 1e11 rad: ψ + α₀ rounds by 1.5e-5 rad, more than the wedge's margin.
    assert scan_row((0.0, 0.0, 0.0), (0.0, 0.0, 1e11), -fov / 2, increment, beams)[9] == 0.0


@pytest.mark.parametrize("yaw", [0.0, 0.3, 1e9])
def test_the_compiled_push_leaves_a_boundary_between_beams_to_numpy(
    compiled_push: Any, yaw: float
) -> None:
    """A robot that turned in place by k + ½ increments puts the new scan's virtual points on
    the old scan's boundaries between beams, where libm's atan2 and NumPy's (a vector routine
    on AVX-512 machines) may give different beam indices: the compiled pass leaves such a push
    to NumPy, and the points are NumPy's and the rule's, bit for bit (sensors turned on their
    mount too)."""
    beams = 360
    increment = 2.0 * math.pi / beams
    old = LaserScan(np.where(np.arange(beams) % 2 == 0, 4.0, 0.3), -math.pi, increment, 0.02, 5.0)
    sensor = (0.0, 0.0, yaw)
    undecided = 0
    for trial in range(20):
        rng = np.random.default_rng(trial)
        ranges = rng.uniform(1.0, 4.0, beams)
        ranges[rng.uniform(size=beams) < 0.3] = 0.0
        new = LaserScan(ranges, -math.pi, increment, 0.02, 5.0)
        pose = (0.0, 0.0, (int(rng.integers(-50, 50)) + 0.5) * increment)
        kept = [_Seen(0.0, (0.0, 0.0, 0.0), sensor, old.points(), old)]
        coverage = _Coverage(new, yaw, (0.0, 0.0))
        virtual = coverage.virtual_points(0.2, 0.05)
        got = _push(virtual, coverage, kept, pose, compiled_push)
        assert got.tobytes() == _push(virtual, coverage, kept, pose).tobytes()
        assert got.tobytes() == exhaustive_push(virtual, coverage, kept, pose).tobytes()
        first = np.empty(virtual.shape[0], dtype=np.int64)
        dx, dy = virtual[:, 0], virtual[:, 1]
        start = np.hypot(dx, dy)
        steps = np.arange(0.0, 5.0 - float(start.min()), MEMORY_STEP)
        undecided += compiled_push(
            start, dx / start, dy / start, 0.0, 0.0, steps, 5.0, *pose[:2],
            math.cos(pose[2]), math.sin(pose[2]), np.array([kept[0].row]), kept[0].free_below,
            np.array([0, beams + 1], dtype=np.int64), first,
        )  # fmt: skip
    assert undecided > 0  # the case arises, and NumPy decided it


@pytest.mark.parametrize("jit", ["1", "0"])
def test_a_footprint_of_zero_leaves_the_virtual_points_on_the_sensor(
    jit: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    """d = l (a footprint d − l of 0): the virtual points outside the field of view sit on the
    sensor and have no ray to push along; they stay, on both paths (NumPy raised an
    IndexError from a NaN beam index, the compiled pass pushed NaN points), and the filter
    gives the same finite commands compiled and in NumPy."""
    fov = math.radians(240.0)
    commands = {}
    for flag in ("1", "0"):
        monkeypatch.setenv("HNBF_JIT", flag)
        lidar = LidarSafetyFilter(0.3, 0.3)
        found = []
        for k in range(3):
            ranges = np.full(241, 2.0)
            ranges[100:110] = 0.0
            scan = LaserScan(ranges, -fov / 2, fov / 240, 0.1, 4.0)
            _, result = lidar.update_and_filter(
                scan, (0.05 * k, 0.0, 0.3 * k), (0.2, 0.3), float(k), warn=False
            )
            assert np.all(np.isfinite(result.u))
            found.append((result.status, result.u.tobytes(), result.detail))
        commands[flag] = found
        coverage = lidar._stored_coverage
        assert coverage is not None
        assert coverage._virtual
        assert all(np.all(np.isfinite(points)) for points in coverage._virtual.values())
    assert commands["1"] == commands["0"]
    # The push itself: points on the sensor come back where they were.
    monkeypatch.setenv("HNBF_JIT", jit)
    scan = LaserScan(np.full(241, 2.0), -fov / 2, fov / 240, 0.1, 4.0)
    coverage = _Coverage(scan, 0.0)
    virtual = coverage.virtual_points(0.0, 0.05)
    assert virtual.shape[0] > 0
    assert np.all(virtual == 0.0)
    kept = [_Seen(0.0, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), scan.points(), scan)]
    pushed = _push(virtual, coverage, kept, (0.0, 0.0, 1.0), push_kernel())
    assert pushed.tobytes() == virtual.tobytes()


def record_pushes(
    monkeypatch: pytest.MonkeyPatch,
) -> tuple[list[tuple[FloatArray, FloatArray, FloatArray]], list[bool]]:
    """Every push the filters make from now on, as (virtual points, pushed, the exhaustive
    rule's), and whether each was compiled."""
    pushes: list[tuple[FloatArray, FloatArray, FloatArray]] = []
    kernels: list[bool] = []

    def checked(
        virtual: FloatArray,
        coverage: _Coverage,
        kept: list[_Seen],
        pose: tuple[float, float, float],
        kernel: Any = None,
    ) -> FloatArray:
        result = _push(virtual, coverage, kept, pose, kernel)
        pushes.append((virtual, result, exhaustive_push(virtual, coverage, kept, pose)))
        kernels.append(kernel is not None)
        return result

    monkeypatch.setattr(lidar_memory, "_push", checked)
    return pushes, kernels


@pytest.mark.parametrize("jit", ["1", "0"])
def test_the_push_on_a_real_240_degree_log_matches_the_exhaustive_rule(
    jit: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The BreezySLAM log (Hokuyo URG-04LX, 240°, 682 beams, about 55 % invalid readings) with
    its wheel odometry, through a filter with memory, compiled and in NumPy: every push the
    filter makes equals the exhaustive rule, bit for bit, and memory pushes points out (the
    rule does something)."""
    monkeypatch.setenv("HNBF_JIT", jit)
    pushes, kernels = record_pushes(monkeypatch)
    lidar = LidarSafetyFilter(0.05, 0.2, sensor_pose=real_scans.BREEZYSLAM_SENSOR_POSE)
    for count, (time, scan, pose) in enumerate(
        real_scans.iter_breezyslam_log(sensor_pose=real_scans.BREEZYSLAM_SENSOR_POSE)
    ):
        lidar.update_scan(scan, pose, time=time, warn=False)
        if count == 40:
            break
    assert len(pushes) >= 39
    assert set(kernels) == {jit == "1" and push_kernel() is not None}
    assert all(got.tobytes() == expected.tobytes() for _, got, expected in pushes)
    assert any(np.any(got != virtual) for virtual, got, _ in pushes)  # memory moved points


@pytest.mark.parametrize("jit", ["1", "0"])
def test_a_scanner_that_claims_an_absurd_range_pushes_to_the_horizon_only(
    jit: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A valid scan whose range_max is 1e200 m, its beams free (no return), with memory on a
    robot that turns: the push stops MEMORY_HORIZON beyond the rays' nearest start (it asked
    for 2e201 steps, a NumPy ValueError, before), compiled and in NumPy, equal to the rule;
    update_scan and filter_at give their commands."""
    monkeypatch.setenv("HNBF_JIT", jit)
    lidar = LidarSafetyFilter(0.05, 0.2)
    fov = math.radians(240.0)
    pushes, _ = record_pushes(monkeypatch)
    for k in range(3):
        ranges = np.full(120, math.inf)
        ranges[::7] = 50.0
        scan = LaserScan(ranges, -fov / 2, fov / 119, 0.1, 1e200)
        pose = (0.0, 0.0, 1.2 * k)
        lidar.update_scan(scan, pose, time=float(k), warn=False)
        result = lidar.filter_at(pose, (0.1, 0.0), time=float(k))
        assert np.all(np.isfinite(result.u))
    assert len(pushes) == 2
    for virtual, got, expected in pushes:
        assert got.tobytes() == expected.tobytes()
        start = float(np.hypot(virtual[:, 0], virtual[:, 1]).min())
        reach = np.hypot(got[:, 0], got[:, 1])
        assert reach.max() <= start + MEMORY_HORIZON + 1.0  # the cap, not range_max
        assert reach.max() > 100.0  # and the push did move points out through free space


def seen_free_by_definition(
    scan: LaserScan,
    pose: tuple[float, float, float],
    sensor: tuple[float, float, float],
    world_x: FloatArray,
    world_y: FloatArray,
) -> FloatArray:
    """Whether a world point lay in a beam of ``scan`` short of its hit by MEMORY_STEP: the
    point in the sensor's frame, its beam k = rint((atan2 − ψ − α_0) mod 2π / Δα), and k < N
    with ρ < extent_k − MEMORY_STEP (extent: the hit, range_max when free, 0 when unusable)."""
    x, y, theta = pose
    cos, sin = math.cos(theta), math.sin(theta)
    dx, dy = world_x - x, world_y - y
    bx, by = cos * dx + sin * dy - sensor[0], -sin * dx + cos * dy - sensor[1]
    angle = np.arctan2(by, bx) - sensor[2] - scan.angle_min
    beam = np.rint(np.remainder(angle, 2.0 * math.pi) / scan.angle_increment)
    extent = np.where(
        scan.valid_mask, scan.obstacle_ranges, np.where(scan.free_mask, scan.range_max, 0.0)
    )
    inside = beam < scan.n_beams  # compared as floats: a large index stays large
    index = np.where(inside, beam, 0.0).astype(np.intp)
    seen: FloatArray = inside & (np.hypot(bx, by) < extent[index] - MEMORY_STEP)
    return seen


@settings(max_examples=40, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    fov_degrees=st.sampled_from([45.0, 240.0, 359.0, 360.0, 1e-4, 1e-250]),
    yaw=st.sampled_from([0.0, 3.0, -math.pi]),
)
def test_a_remembered_scan_sees_free_what_its_beams_saw_free(
    seed: int, fov_degrees: float, yaw: float
) -> None:
    """``_Seen.sees_free`` bit for bit against its definition, for points all around the old
    sensor (outside its field of view too: never free), scanners turned on their mount, and
    scanners of a ten-thousandth of a degree and of 1e-250° (valid scans: a direction past
    their view has a beam index beyond any integer), whose free ranges take N + 1 entries."""
    rng = np.random.default_rng(seed)
    sensor = (0.05, -0.02, yaw)
    scan = _scan(rng, int(rng.integers(30, 700)), math.radians(fov_degrees), 0.3, sensor)
    pose = (float(rng.uniform(-2, 2)), float(rng.uniform(-2, 2)), float(rng.uniform(-4, 4)))
    seen = _Seen(0.0, pose, sensor, scan.points(), scan)
    world_x = pose[0] + rng.uniform(-6.0, 6.0, 5000)
    world_y = pose[1] + rng.uniform(-6.0, 6.0, 5000)
    got = seen.sees_free(world_x, world_y)
    expected = seen_free_by_definition(scan, pose, sensor, world_x, world_y)
    assert got.tobytes() == expected.tobytes()
    assert seen.free_below.shape == (scan.n_beams + 1,)
    if fov_degrees > 1.0:  # a field of view that points fall in
        assert 0 < np.count_nonzero(got) < got.shape[0]


@pytest.mark.parametrize("jit", ["1", "0"])
def test_a_scan_the_switch_refuses_is_not_remembered(
    jit: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A scan whose time does not increase raises SwitchingError from update_scan and
    update_and_filter, compiled and on the NumPy path, and leaves the memory as it was: a
    later scan's remembered points are those of the scans that were stored."""
    import hnbf

    monkeypatch.setenv("HNBF_JIT", jit)
    lidar = LidarSafetyFilter(0.05, 0.2)
    assert (lidar._kernels is not None) == (jit == "1")
    fov = math.radians(240.0)

    def scan(range_: float) -> LaserScan:
        return LaserScan(np.full(241, range_), -fov / 2, fov / 240, 0.12, 3.5)

    lidar.update_scan(scan(1.0), (0.0, 0.0, 0.0), time=1.0)
    remembered = list(lidar._remembered)
    with pytest.raises(hnbf.SwitchingError, match="strictly greater"):
        lidar.update_scan(scan(0.8), (0.0, 0.0, 1.0), time=0.5)
    with pytest.raises(hnbf.SwitchingError, match="strictly greater"):
        lidar.update_and_filter(scan(0.8), (0.0, 0.0, 1.0), (0.1, 0.0), 1.0)
    assert lidar._remembered == remembered
    assert len(lidar.jumps) == 1


def test_remembered_scans_form_their_world_points_only_when_a_later_scan_asks() -> None:
    """Scans that see every direction never read the memory, so the remembered scans never
    form their world points or free ranges; the first scan that does not see every
    direction forms them, as the formulas form them: s + R(θ) z_i, and extent_k −
    MEMORY_STEP per beam (−inf past the last), bit for bit."""
    lidar = LidarSafetyFilter(0.05, 0.2)
    ranges = np.linspace(1.0, 2.0, 360)
    ranges[::9] = math.inf  # free beams: extent range_max
    full = LaserScan(ranges, -math.pi, 2 * math.pi / 360, 0.12, 3.5)
    for k in range(5):
        lidar.update_scan(full, (0.05 * k, 0.0, 0.1 * k), time=0.2 * k)
    assert len(lidar._remembered) == 5
    assert all(seen._world is None and seen._free_below is None for seen in lidar._remembered)
    partial = LaserScan(np.full(241, 1.5), -2.0, 4.0 / 240, 0.12, 3.5)  # 229°: a rear unseen
    lidar.update_scan(partial, (0.3, 0.0, 0.6), time=1.0)
    older = lidar._remembered[:-1]
    assert all(seen._world is not None and seen._free_below is not None for seen in older)
    points = full.points()
    extent = np.where(full.valid_mask, full.obstacle_ranges, np.where(full.free_mask, 3.5, 0.0))
    for seen in older:
        x, y, theta = seen.pose
        cos, sin = math.cos(theta), math.sin(theta)
        world = np.column_stack(
            (
                x + cos * points[:, 0] - sin * points[:, 1],
                y + sin * points[:, 0] + cos * points[:, 1],
            )
        )
        assert seen.world.tobytes() == world.tobytes()
        free_below = seen.free_below
        assert free_below[:360].tobytes() == (extent - MEMORY_STEP).tobytes()
        assert np.all(free_below[360:] == -math.inf)
