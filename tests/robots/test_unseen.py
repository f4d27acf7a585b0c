"""Unseen is not free (issue 21): directions a scan does not see bound the motion in the QP.

Partial fields of view (240°, 270°) with a post behind the robot, outside the fan, and
reversing nominals; runs of unusable beams; a full 360° scan, which must give the paper's
command; and the stored scan moved by odometry between scans.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import hnbf
from hnbf.apps.sim.lidar import cast_rays
from hnbf.apps.sim.plant import integrate_unicycle
from hnbf.apps.sim.world import Circle, World
from hnbf.robots.lidar import DEFAULT_MEMORY, TURTLEBOT3_INPUT_BOUNDS

OFFSET, SAFE, BODY = 0.05, 0.2, 0.105
STEP = math.radians(1.0)

# Fans that see nothing in range have no return at all: the filter warns once (tested below).
no_returns_warning = pytest.mark.filterwarnings("ignore:a scan has no return at all")


def fan_scan(world: World, pose: np.ndarray, fov_deg: float, time: float) -> hnbf.LaserScan:
    """A scan of ``fov_deg`` centred forward, 1° beams, 0.12–3.5 m, from the true pose."""
    count = round(fov_deg) + 1
    first = -math.radians(fov_deg) / 2.0
    angles = first + STEP * np.arange(count)
    ranges = cast_rays(world, pose[:2], angles + pose[2], 3.5)
    return hnbf.LaserScan(ranges, first, STEP, 0.12, 3.5, time=time)


@no_returns_warning
@pytest.mark.parametrize("fov", [240.0, 270.0])
def test_a_single_call_with_the_post_unseen_gives_no_reverse_speed(fov: float) -> None:
    world = World([Circle((-0.6, 0.0), 0.1)])  # 0.5 m behind the robot's centre, unseen
    scan = fan_scan(world, np.zeros(3), fov, 0.0)
    assert scan.n_valid == 0  # nothing in the fan: the old filter drove backwards at full speed
    lidar = hnbf.LidarSafetyFilter(OFFSET, SAFE, input_bounds=TURTLEBOT3_INPUT_BOUNDS)
    result = lidar.filter(scan, (-0.22, 0.0))
    assert result.u[0] == 0.0
    assert "unseen is not free" in result.detail
    old = hnbf.LidarSafetyFilter(
        OFFSET, SAFE, input_bounds=TURTLEBOT3_INPUT_BOUNDS, unseen="ignore"
    )
    assert old.filter(scan, (-0.22, 0.0)).u[0] == -0.22  # the control: what issue 21 measured
    # Rotation in place and forward motion are untouched.
    np.testing.assert_array_equal(lidar.filter(scan, (0.0, 1.0)).u, (0.0, 1.0))
    np.testing.assert_array_equal(lidar.filter(scan, (0.2, 0.5)).u, (0.2, 0.5))


@no_returns_warning
@pytest.mark.parametrize("fov", [240.0, 270.0])
def test_reversing_towards_an_unseen_post_never_collides(fov: float) -> None:
    """20 seeds per field of view: a post 0.4–1.5 m behind, a reversing nominal with some
    turning, scans at 5 Hz and control at 50 Hz with odometry (filter_at), exact arcs."""
    collisions, dishonest, dishonest_old = 0, 0, 0
    collisions_old = 0
    for seed in range(20):
        rng = np.random.default_rng(seed)
        distance = rng.uniform(0.4, 1.5)
        post = Circle((-distance, rng.uniform(-0.15, 0.15)), 0.1)
        world = World([post])
        nominal = (-rng.uniform(0.05, 0.22), rng.uniform(-0.3, 0.3))
        for unseen, counts in (("bound", 0), ("ignore", 1)):
            lidar = hnbf.LidarSafetyFilter(
                OFFSET, SAFE, input_bounds=TURTLEBOT3_INPUT_BOUNDS, unseen=unseen,
                on_blind="ignore",
            )  # fmt: skip
            pose = np.zeros(3)
            hit = False
            for step in range(500):  # 10 s
                t = step * 0.02
                if step % 10 == 0:
                    lidar.update_scan(fan_scan(world, pose, fov, t), pose, time=t, warn=False)
                with np.errstate(all="ignore"):
                    result = lidar.filter_at(pose, nominal, time=t)
                p = pose[:2] + OFFSET * np.array([math.cos(pose[2]), math.sin(pose[2])])
                true_h = (world.distance(p)) ** 2 - SAFE**2
                if true_h < 0.0 and result.status in ("optimal", "unconstrained"):
                    if counts:
                        dishonest_old += 1
                    else:
                        dishonest += 1
                pose = integrate_unicycle(pose, result.u, 0.02)
                if world.distance(pose[:2]) < BODY:
                    hit = True
                    break
            if counts:
                collisions_old += hit
            else:
                collisions += hit
    assert collisions == 0
    assert dishonest == 0
    assert collisions_old >= 5  # the control: without the rule the robot backs into the post
    assert dishonest_old > 0


def test_a_full_scan_with_every_beam_usable_gives_the_papers_command() -> None:
    rng = np.random.default_rng(7)
    bound = hnbf.LidarSafetyFilter(OFFSET, SAFE, input_bounds=TURTLEBOT3_INPUT_BOUNDS)
    plain = hnbf.LidarSafetyFilter(
        OFFSET, SAFE, input_bounds=TURTLEBOT3_INPUT_BOUNDS, unseen="ignore"
    )
    for _ in range(200):
        ranges = rng.uniform(0.15, 3.0, 360)
        ranges[rng.random(360) < 0.3] = math.inf  # free space: seen, and usable
        scan = hnbf.LaserScan(ranges, 0.0, 2.0 * math.pi / 360, 0.12, 3.5)
        u_nom = (rng.uniform(-0.22, 0.22), rng.uniform(-2.84, 2.84))
        assert bound.filter(scan, u_nom).u.tobytes() == plain.filter(scan, u_nom).u.tobytes()


def test_a_wide_dark_run_ahead_slows_the_robot_in_proportion_to_the_room() -> None:
    """A 40° run of NaN ahead (a dark object): forward speed ≤ κ s; a 2° run does not bind."""
    angles = np.arange(360) * STEP
    ahead = np.degrees(np.remainder(angles + math.pi, 2.0 * math.pi) - math.pi)
    lidar = hnbf.LidarSafetyFilter(OFFSET, SAFE, input_bounds=TURTLEBOT3_INPUT_BOUNDS)
    wide = np.full(360, 3.0)
    wide[np.abs(ahead) <= 20.0] = np.nan
    result = lidar.filter(hnbf.LaserScan(wide, 0.0, STEP, 0.12, 3.5), (0.22, 0.0))
    # R = max(d − l, 0.05 m / 0.7 rad) = 0.15 m: no room straight ahead.
    assert result.u[0] == pytest.approx(0.0, abs=1e-12)
    narrow = np.full(360, 3.0)
    narrow[np.abs(ahead) <= 1.0] = np.nan
    result = lidar.filter(hnbf.LaserScan(narrow, 0.0, STEP, 0.12, 3.5), (0.22, 0.0))
    assert result.u[0] == 0.22  # R = 0.05 / (4°) = 0.72 m: room for 0.57 m at κ = 1/s


@no_returns_warning
def test_the_stored_scan_s_unseen_points_move_with_odometry() -> None:
    """After driving 0.4 m forward, the robot may reverse towards where it was, at κ s."""
    lidar = hnbf.LidarSafetyFilter(OFFSET, SAFE, input_bounds=TURTLEBOT3_INPUT_BOUNDS)
    scan = fan_scan(World([Circle((3.0, 3.0), 0.1)]), np.zeros(3), 240.0, 0.0)
    lidar.update_scan(scan, (0.0, 0.0, 0.0), time=0.0, warn=False)
    assert lidar.filter_at((0.0, 0.0, 0.0), (-0.22, 0.0)).u[0] == 0.0
    moved = lidar.filter_at((0.4, 0.0, 0.0), (-0.22, 0.0)).u[0]
    # The nearest virtual point behind is at −(d − l) = −0.15 m: s = 0.4 + 0.15 − 0.15.
    assert moved == pytest.approx(-min(0.22, 0.4), abs=1e-12)
    assert lidar.filter_at((0.1, 0.0, 0.0), (-0.22, 0.0)).u[0] == pytest.approx(-0.1)


def test_bad_unseen_arguments_are_typed_errors() -> None:
    with pytest.raises(hnbf.InvalidParameterError, match="unseen"):
        hnbf.LidarSafetyFilter(OFFSET, SAFE, unseen="free")  # type: ignore[arg-type]
    with pytest.raises(hnbf.InvalidParameterError, match="min_obstacle_width"):
        hnbf.LidarSafetyFilter(OFFSET, SAFE, min_obstacle_width=0.0)
    with pytest.raises(hnbf.InvalidParameterError, match="unseen_gain"):
        hnbf.LidarSafetyFilter(OFFSET, SAFE, unseen_gain=-1.0)


@pytest.mark.parametrize("policy", ["free", "blind"])
def test_a_scan_without_any_return_warns_once_and_follows_on_no_returns(policy: str) -> None:
    """A covered or dead sensor reports +inf everywhere, as open space does."""
    dark = hnbf.LaserScan(np.full(360, math.inf), 0.0, STEP, 0.12, 3.5)
    lidar = hnbf.LidarSafetyFilter(
        OFFSET,
        SAFE,
        input_bounds=TURTLEBOT3_INPUT_BOUNDS,
        on_no_returns=policy,  # type: ignore[arg-type]
    )
    with pytest.warns(hnbf.SensorWarning, match="no return at all"):
        first = lidar.filter(dark, (0.2, 0.0))
    second = lidar.filter(dark, (0.2, 0.0))  # warned once per filter
    if policy == "free":
        assert first.status == second.status == "unconstrained"
        np.testing.assert_array_equal(first.u, (0.2, 0.0))
    else:
        assert first.status == second.status == "blind"
        np.testing.assert_array_equal(first.u, (0.0, 0.0))
        assert "no beam returned anything" in first.detail
    with pytest.raises(hnbf.InvalidParameterError, match="on_no_returns"):
        hnbf.LidarSafetyFilter(OFFSET, SAFE, on_no_returns="open")  # type: ignore[arg-type]


def turn_then_reverse(world: World, memory: float | None) -> tuple[float, float, float]:
    """A 270° scanner turns in place by 180° (scans at 5 Hz, control at 50 Hz), then reverses
    for 3 s: (the fastest reverse speed, the distance backed up, the least true h)."""
    lidar = hnbf.LidarSafetyFilter(
        OFFSET, SAFE, input_bounds=TURTLEBOT3_INPUT_BOUNDS, memory=memory
    )
    pose, t, fastest, least = np.zeros(3), 0.0, 0.0, math.inf
    start = None
    for step in range(1000):
        t = step * 0.02
        if step % 10 == 0:
            lidar.update_scan(fan_scan(world, pose, 270.0, t), pose, time=t, warn=False)
        turning = pose[2] < math.pi
        if not turning and start is None:
            start = pose.copy()
        result = lidar.filter_at(pose, (0.0, 2.84) if turning else (-0.22, 0.0), time=t)
        if not turning:
            fastest = min(fastest, float(result.u[0]))
        pose = integrate_unicycle(pose, result.u, 0.02)
        p = pose[:2] + OFFSET * np.array([math.cos(pose[2]), math.sin(pose[2])])
        least = min(least, world.distance(p) ** 2 - SAFE**2)
        if start is not None and step * 0.02 > 4.5:
            break
    assert start is not None
    return -fastest, float(np.hypot(*(pose[:2] - start[:2]))), least


@no_returns_warning
def test_memory_lets_the_robot_back_into_space_it_saw_free_and_keeps_what_it_saw() -> None:
    """Issue 21's manoeuvre. In open space (a wall 2.5 m ahead at the start) the reverse after
    the turn passes at ≥ half its speed with memory, and not at all without. With a post
    0.45 m ahead at the start, memory lets it back up to the post and keeps it clear."""
    open_room = World([Circle((2.6, 0.0), 0.1)])
    speed, backed, least = turn_then_reverse(open_room, DEFAULT_MEMORY)
    assert speed >= 0.11
    assert backed > 0.3
    assert least >= 0.0
    speed, backed, _ = turn_then_reverse(open_room, None)
    assert speed == 0.0  # without memory the rear is unseen: no reverse
    post = World([Circle((0.5, 0.0), 0.05)])
    speed, backed, least = turn_then_reverse(post, DEFAULT_MEMORY)
    assert least >= 0.0  # the remembered post constrains although it is behind, unseen
    assert backed > 0.05  # the free space in front of it was entered


def time_to_goal(world: World, fov: float, goal: np.ndarray) -> float:
    """Seconds a go-to-goal unicycle needs to bring its NID point within 0.1 m of ``goal``
    (scans at 5 Hz, control at 50 Hz, exact arcs), or inf after 40 s."""
    lidar = hnbf.LidarSafetyFilter(OFFSET, SAFE, input_bounds=TURTLEBOT3_INPUT_BOUNDS)
    pose = np.zeros(3)
    for step in range(2000):
        t = step * 0.02
        c, s = math.cos(pose[2]), math.sin(pose[2])
        p = pose[:2] + OFFSET * np.array([c, s])
        wish = goal - p
        distance = float(np.hypot(*wish))
        if distance < 0.1:
            return t
        if step % 10 == 0:
            lidar.update_scan(fan_scan(world, pose, fov, t), pose, time=t, warn=False)
        wish *= min(1.0, 0.22 / distance)
        nominal = (c * wish[0] + s * wish[1], (-s * wish[0] + c * wish[1]) / OFFSET)
        pose = integrate_unicycle(pose, lidar.filter_at(pose, nominal, time=t).u, 0.02)
    return math.inf


@no_returns_warning
def test_driving_forward_into_seen_free_space_is_not_slowed_by_more_than_a_quarter() -> None:
    """240° and 270° fans against a 360° scanner, through a field of posts: the goal is ahead,
    so the rule (which only bounds translation towards what is not seen) costs little."""
    rng = np.random.default_rng(21)
    arrived = 0
    for _ in range(5):
        posts = [Circle((rng.uniform(0.8, 2.6), rng.uniform(-0.8, 0.8)), 0.1) for _ in range(4)]
        world = World(posts)
        goal = np.array([3.2, rng.uniform(-0.5, 0.5)])
        full = time_to_goal(world, 359.0, goal)  # 360 beams: a full turn
        if not math.isfinite(full):
            continue  # a post stalls even the full scanner (a filter does not plan)
        arrived += 1
        for fov in (240.0, 270.0):
            assert time_to_goal(world, fov, goal) <= 1.25 * full
    assert arrived >= 3


@no_returns_warning
def test_the_unseen_bound_never_widens_the_platform_bounds() -> None:
    """A platform whose v cannot reach 0 (v ∈ [0.05, 0.22]) facing an unseen front: the
    command stays inside the platform's bounds, at the admissible v closest to a stop."""
    lidar = hnbf.LidarSafetyFilter(OFFSET, SAFE, input_bounds=((0.05, -2.84), (0.22, 2.84)))
    behind = World([Circle((10.0, 10.0), 0.1)])
    # A 240° fan looking backwards: everything ahead is unseen.
    count, first = 241, math.pi - math.radians(120.0)
    angles = first + STEP * np.arange(count)
    ranges = cast_rays(behind, (0.0, 0.0), angles, 3.5)
    scan = hnbf.LaserScan(ranges, first, STEP, 0.12, 3.5)
    result = lidar.filter(scan, (0.2, 0.0))
    assert result.u[0] == pytest.approx(0.05)
    assert "unseen is not free" in result.detail


def test_memory_survives_virtual_points_at_range_max() -> None:
    """A short-range scanner (range_max 0.5 m) with a two-beam gap: its virtual points sit at
    range_max, where memory has no step left to push them (update_scan raised before)."""
    lidar = hnbf.LidarSafetyFilter(OFFSET, SAFE, input_bounds=TURTLEBOT3_INPUT_BOUNDS)
    ranges = np.full(360, 0.45)
    ranges[10:12] = np.nan
    for k in range(3):
        scan = hnbf.LaserScan(ranges, 0.0, STEP, 0.12, 0.5, time=0.2 * k)
        lidar.update_scan(scan, (0.0, 0.0, 0.0), time=0.2 * k, warn=False)
    assert np.isfinite(lidar.filter_at((0.0, 0.0, 0.0), (0.1, 0.0), time=0.4).u).all()
