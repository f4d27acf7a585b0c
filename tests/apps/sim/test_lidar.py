"""Tests of hnbf.apps.sim.lidar: analytic ray hits, surface/free-space laws, noise statistics."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from hnbf.apps.sim.lidar import LidarModel, cast_rays
from hnbf.apps.sim.world import Circle, Polygon, Segment, World, box_walls
from hnbf.errors import InvalidParameterError
from hnbf.robots.laser_scan import LaserScan

from .strategies import coordinate, segments, worlds


def world_hits(scan: LaserScan, pose: tuple[float, float, float]) -> np.ndarray:
    """World-frame points of the valid beams: s + R(θ) p for each robot-frame point p."""
    x, y, theta = pose
    c, s = math.cos(theta), math.sin(theta)
    p = scan.points()
    return np.column_stack([x + c * p[:, 0] - s * p[:, 1], y + s * p[:, 0] + c * p[:, 1]])


# ----------------------------------------------------------- beam layout
def test_default_is_lds01_layout() -> None:
    lidar = LidarModel()
    assert (lidar.beams, lidar.range_min, lidar.range_max, lidar.period) == (360, 0.12, 3.5, 0.2)
    assert lidar.angle_min == 0.0
    assert lidar.angle_increment == pytest.approx(math.radians(1.0))
    scan = lidar.scan(World(), (0.0, 0.0, 0.0), time=1.5)
    assert scan.n_beams == 360
    assert scan.time == 1.5
    assert scan.range_min == 0.12
    assert scan.range_max == 3.5
    np.testing.assert_allclose(scan.angles(), lidar.angles())
    assert np.all(scan.ranges == np.inf)  # open space: no return on any beam


def test_partial_fov_is_centred() -> None:
    lidar = LidarModel(beams=5, fov=math.pi)
    np.testing.assert_allclose(
        lidar.angles(), [-math.pi / 2, -math.pi / 4, 0.0, math.pi / 4, math.pi / 2]
    )


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"beams": 1}, "beams"),
        ({"beams": 10.0}, "beams"),
        ({"beams": True}, "beams"),
        ({"fov": 0.0}, "fov"),
        ({"fov": 7.0}, "fov"),
        ({"range_min": -0.1}, "range_min"),
        ({"range_max": 0.1}, "range_max"),
        ({"range_max": math.inf}, "range_max"),
        ({"noise_std": -0.01}, "noise_std"),
        ({"dropout": 1.5}, "dropout"),
        ({"dropout": -0.1}, "dropout"),
        ({"period": 0.0}, "period"),
        ({"seed": 1.5}, "seed"),
    ],
)
def test_bad_parameters_raise(kwargs: dict[str, object], match: str) -> None:
    with pytest.raises(InvalidParameterError, match=match):
        LidarModel(**kwargs)  # type: ignore[arg-type]


def test_bad_pose_raises() -> None:
    with pytest.raises(ValueError, match="pose"):
        LidarModel().scan(World(), (0.0, 0.0))
    with pytest.raises(InvalidParameterError, match="pose"):
        LidarModel().scan(World(), (0.0, math.nan, 0.0))


# ---------------------------------------------------------- analytic hits
@pytest.mark.parametrize("theta", [0.0, 0.7, -2.5, math.pi])
def test_beam_at_circle_centre_hits_at_distance_minus_radius(theta: float) -> None:
    # Put the circle 2 m away on the world-frame direction θ + α_37 of robot-frame beam 37.
    lidar = LidarModel()
    phi = theta + lidar.angles()[37]
    world = World([Circle((1.0 + 2.0 * math.cos(phi), -1.0 + 2.0 * math.sin(phi)), 0.5)])
    scan = lidar.scan(world, (1.0, -1.0, theta))
    assert scan.ranges[37] == pytest.approx(1.5, abs=1e-12)
    assert np.argmin(scan.ranges) == 37


def test_circle_chords_and_tangent() -> None:
    d, radius = 2.0, 0.5
    world = World([Circle((d, 0.0), radius)])
    tangent = math.asin(radius / d)
    beta = np.array([0.0, 0.1, -0.2, 0.9 * tangent, tangent * (1 - 1e-9), 1.01 * tangent, 2.0])
    got = cast_rays(world, (0.0, 0.0), beta)
    offset = d * np.sin(beta)
    with np.errstate(invalid="ignore"):
        expected = np.where(
            np.abs(offset) <= radius,
            d * np.cos(beta) - np.sqrt(radius**2 - offset**2),
            np.inf,
        )
    expected[-1] = np.inf  # pointing away
    np.testing.assert_allclose(got, expected, rtol=1e-9)
    # Exactly tangent: the beam touches the circle at the tangent point.
    exact = cast_rays(World([Circle((0.0, 1.0), 1.0)]), (-3.0, 0.0), [0.0])
    assert exact[0] == pytest.approx(3.0)


def test_inside_circle_reads_exit_distance() -> None:
    world = World([Circle((0.0, 0.0), 1.0)])
    got = cast_rays(world, (0.25, 0.0), [0.0, math.pi, math.pi / 2])
    np.testing.assert_allclose(got, [0.75, 1.25, math.sqrt(1 - 0.25**2)])


def test_axis_aligned_box() -> None:
    box = World([Polygon([(1.0, -0.5), (2.0, -0.5), (2.0, 0.5), (1.0, 0.5)])])
    # From the origin: the near face x = 1, up to the corner beam at atan(0.5).
    alpha = np.array([0.0, 0.3, -0.4, math.atan(0.5), -math.atan(0.5)])
    np.testing.assert_allclose(cast_rays(box, (0.0, 0.0), alpha), 1.0 / np.cos(alpha), rtol=1e-12)
    assert np.all(cast_rays(box, (0.0, 0.0), [0.5, -0.5, math.pi]) == np.inf)
    # From above: the top face y = 0.5, hit at (1.5, 0.5).
    got = cast_rays(box, (0.0, 1.0), [math.atan2(-0.5, 1.5)])
    assert got[0] == pytest.approx(math.hypot(1.5, 0.5), rel=1e-12)
    # From the far side, looking back along −x: the face x = 2.
    assert cast_rays(box, (3.0, 0.2), [math.pi])[0] == pytest.approx(1.0)


def test_arena_walls_and_corner_beam() -> None:
    world = World(box_walls(-2.0, -1.0, 2.0, 1.0))
    alpha = [0.0, math.pi / 2, math.pi, -math.pi / 2, math.atan2(1.0, 2.0)]
    got = cast_rays(world, (0.0, 0.0), alpha)
    np.testing.assert_allclose(got, [2.0, 1.0, 2.0, 1.0, math.sqrt(5.0)], rtol=1e-12)


def test_non_convex_polygon_notch() -> None:
    # "U" opening upwards; the robot sits in the notch, which is free space.
    u_shape = Polygon([(0, 0), (3, 0), (3, 3), (2, 3), (2, 1), (1, 1), (1, 3), (0, 3)])
    got = cast_rays(World([u_shape]), (1.5, 2.0), [0.0, math.pi, -math.pi / 2, math.pi / 2])
    np.testing.assert_allclose(got, [0.5, 0.5, 1.0, math.inf])
    # From outside, a beam along y = 2 meets the left arm first, then nothing else matters.
    assert cast_rays(World([u_shape]), (-1.0, 2.0), [0.0])[0] == pytest.approx(1.0)
    # Seen from above the notch, the beam straight down falls into it to its floor.
    assert cast_rays(World([u_shape]), (1.5, 5.0), [-math.pi / 2])[0] == pytest.approx(4.0)


def test_segments_including_collinear_and_behind() -> None:
    wall = Segment((1.0, -1.0), (1.0, 1.0))
    got = cast_rays(World([wall]), (0.0, 0.0), [0.0, math.pi / 4, math.pi, math.pi / 3])
    np.testing.assert_allclose(got, [1.0, math.sqrt(2.0), math.inf, math.inf])
    along = Segment((2.0, 0.0), (5.0, 0.0))
    got = cast_rays(World([along]), (0.0, 0.0), [0.0, math.pi])
    np.testing.assert_allclose(got, [2.0, math.inf])
    assert cast_rays(World([along]), (3.0, 0.0), [0.0])[0] == 0.0  # starts on the wall


def test_range_limits() -> None:
    world = World([Circle((5.0, 0.0), 1.0), Circle((0.0, 0.1), 0.05)])
    lidar = LidarModel(beams=4, fov=2 * math.pi)  # beams at 0, 90, 180, 270 degrees
    scan = lidar.scan(world, (0.0, 0.0, 0.0))
    assert scan.ranges[0] == np.inf  # 4 m away > range_max 3.5 m
    # Closer than range_min: −inf as REP 117 says (it used to be the true 0.05 m, which the
    # filter now counts as an invalid beam), an obstacle point at range_min for the filter.
    assert scan.ranges[1] == -np.inf
    assert scan.invalid_counts.negative_inf == 1
    assert scan.invalid_counts.positive_inf == 3
    np.testing.assert_allclose(scan.points(), [[0.0, lidar.range_min]], atol=1e-12)


def test_scan_is_in_robot_frame() -> None:
    world = World([Circle((0.0, 2.0), 0.5)])
    lidar = LidarModel(beams=360)
    # Heading +y: the obstacle is straight ahead, at robot-frame angle 0.
    scan = lidar.scan(world, (0.0, 0.0, math.pi / 2))
    assert scan.ranges[0] == pytest.approx(1.5)
    nearest = scan.points()[np.argmin(scan.valid_ranges())]
    np.testing.assert_allclose(nearest, [1.5, 0.0], atol=1e-12)


# -------------------------------------------------------------- properties
@settings(deadline=None, max_examples=60)
@given(
    worlds(),
    st.tuples(coordinate, coordinate, st.floats(-math.pi, math.pi)),
    st.integers(8, 90),
)
def test_hits_lie_on_surfaces_and_rays_before_them_are_free(
    world: World, pose: tuple[float, float, float], beams: int
) -> None:
    assume(world.distance(pose[:2]) > 1e-3)
    lidar = LidarModel(beams=beams, range_min=0.0, range_max=6.0)
    scan = lidar.scan(world, pose)
    assert scan.invalid_counts.nan == 0
    assert scan.invalid_counts.inf == scan.invalid_counts.positive_inf
    hits = world_hits(scan, pose)
    np.testing.assert_allclose(world.distances(hits), 0.0, atol=1e-9)
    # Sample each ray up to just before its hit (or to range_max when it reads +inf).
    reach = np.where(np.isfinite(scan.ranges), scan.ranges, lidar.range_max)
    fractions = np.linspace(0.0, 1.0 - 1e-6, 200)
    directions = pose[2] + scan.angles()
    t = reach[:, None] * fractions[None, :]
    samples = np.stack(
        [pose[0] + t * np.cos(directions)[:, None], pose[1] + t * np.sin(directions)[:, None]],
        axis=-1,
    ).reshape(-1, 2)
    assert np.all(world.distances(samples) >= -1e-9)


def brute_force_segment_hit(origin: np.ndarray, angle: float, segment: Segment) -> float:
    """Solve o + t d = a + σ (b − a) as a 2 × 2 linear system, one ray at a time.

    σ gets the caster's documented slack of 1e-12 at both ends (beams through vertices).
    """
    d = np.array([math.cos(angle), math.sin(angle)])
    a, b = np.asarray(segment.a), np.asarray(segment.b)
    t, sigma = np.linalg.solve(np.column_stack([d, a - b]), a - origin)
    return float(t) if t >= 0.0 and -1e-12 <= sigma <= 1.0 + 1e-12 else math.inf


@settings(deadline=None, max_examples=50)
@given(
    st.lists(segments(), min_size=1, max_size=5),
    st.tuples(coordinate, coordinate),
    st.lists(st.floats(-math.pi, math.pi), min_size=1, max_size=20),
)
def test_segments_match_per_ray_linear_solve(
    walls: list[Segment], origin: tuple[float, float], angles: list[float]
) -> None:
    # Rays (nearly) parallel to a wall are covered by test_segments_including_collinear_and_behind.
    for wall in walls:
        e = np.subtract(wall.b, wall.a) / wall.length
        assume(all(abs(math.cos(a) * e[1] - math.sin(a) * e[0]) > 1e-6 for a in angles))
    assume(World(walls).distance(origin) > 1e-9)  # a ray from on a wall reads 0 by design
    o = np.asarray(origin)
    got = cast_rays(World(walls), o, angles)
    expected = [min(brute_force_segment_hit(o, a, wall) for wall in walls) for a in angles]
    np.testing.assert_allclose(got, expected, rtol=1e-9, atol=1e-9)


# ---------------------------------------------------------- noise, dropout
ARENA = World(box_walls(-1.0, -1.0, 1.0, 1.0))  # every beam hits within √2 m
TRUE_RANGES = cast_rays(ARENA, (0.0, 0.0), LidarModel().angles())


def test_noise_statistics() -> None:
    sigma = 0.02
    lidar = LidarModel(noise_std=sigma, seed=7)
    errors = np.concatenate(
        [lidar.scan(ARENA, (0.0, 0.0, 0.0)).ranges - TRUE_RANGES for _ in range(20)]
    )
    n = errors.shape[0]
    assert abs(errors.mean()) < 4 * sigma / math.sqrt(n)
    assert errors.std() == pytest.approx(sigma, rel=0.05)
    # Roughly Gaussian: about 68 % within one standard deviation.
    assert np.mean(np.abs(errors) < sigma) == pytest.approx(0.6827, abs=0.03)


def test_dropout_statistics() -> None:
    lidar = LidarModel(dropout=0.25, seed=3)
    scans = [lidar.scan(ARENA, (0.0, 0.0, 0.0)) for _ in range(20)]
    dropped = np.concatenate([s.ranges == np.inf for s in scans])
    std = math.sqrt(0.25 * 0.75 / dropped.shape[0])
    assert dropped.mean() == pytest.approx(0.25, abs=4 * std)
    kept = np.concatenate(
        [s.ranges[np.isfinite(s.ranges)] - TRUE_RANGES[np.isfinite(s.ranges)] for s in scans]
    )
    np.testing.assert_allclose(kept, 0.0, atol=1e-15)  # no noise was asked for


def test_noise_is_reproducible_and_successive_scans_differ() -> None:
    a = LidarModel(noise_std=0.01, dropout=0.1, seed=11)
    b = LidarModel(noise_std=0.01, dropout=0.1, seed=11)
    first = a.scan(ARENA, (0.1, 0.2, 0.3)).ranges
    np.testing.assert_array_equal(first, b.scan(ARENA, (0.1, 0.2, 0.3)).ranges)
    second = a.scan(ARENA, (0.1, 0.2, 0.3)).ranges
    assert not np.array_equal(first, second)
    a.reset()
    np.testing.assert_array_equal(first, a.scan(ARENA, (0.1, 0.2, 0.3)).ranges)
    other = LidarModel(noise_std=0.01, dropout=0.1, seed=12).scan(ARENA, (0.1, 0.2, 0.3))
    assert not np.array_equal(first, other.ranges)
    # reset(seed) restarts from that seed: the same stream as a new model with it
    a.reset(12)
    assert a.seed == 12
    np.testing.assert_array_equal(other.ranges, a.scan(ARENA, (0.1, 0.2, 0.3)).ranges)
    with pytest.raises(InvalidParameterError, match="seed"):
        a.reset(True)


def test_noise_never_negative() -> None:
    world = World([Circle((0.0, 0.0), 1.0)])
    lidar = LidarModel(noise_std=1.0, range_min=0.0, seed=0)
    scan = lidar.scan(world, (0.0, 1.01, 0.0))
    assert np.all(scan.ranges[np.isfinite(scan.ranges)] >= 0.0)
