"""hnbf.integrations.irsim without IR-SIM: the conversion on plain arrays, and the controller
on stand-ins that carry the attributes the adapter reads (tests/test_irsim.py runs IR-SIM)."""

from __future__ import annotations

import math
import re
import subprocess
import sys
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest

import hnbf
from hnbf.integrations import irsim as adapter

BOUNDS = ((-0.5, -2.0), (0.5, 2.0))


def test_miss_is_free_and_blind_zone_is_an_obstacle_at_range_min() -> None:
    scan = adapter.laser_scan_from_arrays(
        [1.0, 3.5, 0.1, 3.5],
        np.array([True, False, False, True]),
        angle_min=-math.pi / 2,
        angle_increment=math.pi / 2,
        range_min=0.1,
        range_max=3.5,
        time=0.4,
        sensor_pose=(0.08, 0.0, 0.0),
    )
    assert scan.ranges.tolist() == [1.0, math.inf, -math.inf, 3.5]
    assert scan.free_mask.tolist() == [False, True, False, False]
    assert scan.time == 0.4
    assert scan.sensor_pose == (0.08, 0.0, 0.0)
    # beam 0 at −90°, beam 2 inside range_min at +90°, beam 3 a real return at range_max
    np.testing.assert_allclose(
        scan.points(), [[0.08, -1.0], [0.08, 0.1], [0.08 - 3.5, 0.0]], atol=1e-12
    )


def test_the_input_arrays_are_not_changed() -> None:
    ranges = np.array([3.5, 1.0])
    adapter.laser_scan_from_arrays(
        ranges,
        np.array([False, True]),
        angle_min=0.0,
        angle_increment=0.1,
        range_min=0.0,
        range_max=3.5,
    )
    assert ranges.tolist() == [3.5, 1.0]


@pytest.mark.parametrize(
    ("valid", "error", "match"),
    [
        ([1, 0], hnbf.InvalidParameterError, "expected booleans"),
        ([True], hnbf.DimensionError, "one flag per range"),
    ],
)
def test_bad_valid_mask_says_what_is_expected(valid: Any, error: type, match: str) -> None:
    with pytest.raises(error, match=match):
        adapter.laser_scan_from_arrays(
            [1.0, 2.0],
            np.array(valid),
            angle_min=0.0,
            angle_increment=0.1,
            range_min=0.0,
            range_max=3.5,
        )


def test_single_beam_lidar_says_to_add_beams() -> None:
    with pytest.raises(hnbf.InvalidParameterError, match="number to 2 or more"):
        adapter.laser_scan_from_arrays(
            [1.0], np.array([True]), angle_min=0.0, angle_increment=0.0, range_min=0, range_max=3
        )


class FakeLidar:
    """What IR-SIM's Lidar2D offers the adapter: ``get_scan()`` and ``offset``."""

    def __init__(self, ranges: list[float], valid: list[bool], offset: Any = (0, 0, 0)) -> None:
        self.ranges, self.valid = np.array(ranges, dtype=float), np.array(valid)
        self.offset = np.c_[list(offset)]
        self.angle_increment = 2.0 * math.pi / (len(ranges) - 1)

    def get_scan(self) -> dict[str, Any]:
        return {
            "angle_min": -math.pi,
            "angle_increment": self.angle_increment,
            "range_min": 0.0,
            "range_max": 3.5,
            "ranges": self.ranges,
            "valid": self.valid,
        }


def fake_robot(lidar: FakeLidar | None, kinematics: str = "diff", acce: Any = None) -> Any:
    """An IR-SIM-like robot: state (3, 1), vel limits (2, 1) columns, kinematics, lidar."""
    return SimpleNamespace(
        name="robot_0",
        id=0,
        lidar=lidar,
        kinematics=kinematics,
        state=np.c_[[1.0, 2.0, 0.0]],
        vel_min=np.c_[list(BOUNDS[0])],
        vel_max=np.c_[list(BOUNDS[1])],
        info=SimpleNamespace(acce=np.c_[[math.inf, math.inf]] if acce is None else acce),
    )


def fake_env(robot: Any, time: float = 0.0) -> Any:
    return SimpleNamespace(robot_list=[robot], robot=robot, time=time)


def wall_ahead(distance: float, n: int = 361) -> FakeLidar:
    """A scan of 361 beams over 360° (beam k at −π + k·2π/360) with returns at ``distance``
    within ±30° of straight ahead and misses elsewhere."""
    angles = -math.pi + np.arange(n) * 2.0 * math.pi / (n - 1)
    near = np.abs(angles) < math.radians(30.0)
    ranges = np.where(near, distance / np.cos(angles), 3.5)
    return FakeLidar(ranges.tolist(), near.tolist())


def make_filter(**options: Any) -> hnbf.LidarSafetyFilter:
    return hnbf.LidarSafetyFilter(0.1, 0.25, input_bounds=BOUNDS, robot_radius=0.105, **options)


def test_scan_and_pose_of_a_robot() -> None:
    robot = fake_robot(FakeLidar([1.0, 3.5, 1.0], [True, False, True], offset=(0.08, 0, 0)))
    scan = adapter.scan_of(robot, time=1.5)
    assert scan.n_beams == 3
    assert scan.n_free == 1
    assert scan.sensor_pose == (0.08, 0.0, 0.0)
    assert scan.time == 1.5
    assert adapter.pose_of(robot) == (1.0, 2.0, 0.0)
    assert adapter.input_bounds_of(robot) == BOUNDS
    assert adapter.action_of([0.3, -0.1]).tolist() == [[0.3], [-0.1]]


def test_robot_without_lidar_or_not_diff_says_how_to_fix_it() -> None:
    with pytest.raises(hnbf.InvalidParameterError, match="lidar2d"):
        adapter.scan_of(fake_robot(None))
    with pytest.raises(hnbf.InvalidParameterError, match=re.escape("kinematics: {name: 'diff'}")):
        adapter.pose_of(fake_robot(wall_ahead(1.0), kinematics="omni"))


def test_controller_refuses_bounds_irsim_would_clip() -> None:
    robot = fake_robot(wall_ahead(1.0))
    wide = hnbf.LidarSafetyFilter(0.1, 0.25, input_bounds=((-1, -2), (1, 2)))
    with pytest.raises(hnbf.InvalidParameterError, match="input_bounds_of"):
        adapter.IrsimSafetyController(wide).step(fake_env(robot), [0.3, 0.0])
    unbounded = hnbf.LidarSafetyFilter(0.1, 0.25)
    with pytest.raises(hnbf.InvalidParameterError, match="got none"):
        adapter.IrsimSafetyController(unbounded).step(fake_env(robot), [0.3, 0.0])
    limited = fake_robot(wall_ahead(1.0), acce=np.c_[[1.0, 1.0]])
    with pytest.raises(hnbf.InvalidParameterError, match="remove acce"):
        adapter.IrsimSafetyController(make_filter()).step(fake_env(limited), [0.3, 0.0])


@pytest.mark.parametrize("period", [0.0, -0.2, math.nan])
def test_bad_scan_period(period: float) -> None:
    with pytest.raises(hnbf.InvalidParameterError, match="scan_period"):
        adapter.IrsimSafetyController(make_filter(), scan_period=period)


def test_controller_stores_a_scan_per_period_and_moves_it_between_scans() -> None:
    lidar = wall_ahead(1.0)
    robot = fake_robot(lidar)
    env = fake_env(robot)
    controller = adapter.IrsimSafetyController(make_filter(), scan_period=0.2)
    new = []
    for k in range(9):
        env.time = round(0.05 * k, 2)
        step = controller.step(env, [0.5, 0.0])
        new.append(step.new_scan)
        assert step.action.shape == (2, 1)
        assert step.status in {"optimal", "unconstrained"}
        robot.state[0, 0] += 0.05 * float(step.action[0, 0])  # forward, along +x
        lidar.ranges = np.where(lidar.valid, lidar.ranges - 0.05 * float(step.action[0, 0]), 3.5)
    assert new == [True, False, False, False, True, False, False, False, True]
    assert controller.scan_time == pytest.approx(0.4)


def test_between_scans_the_stored_scan_is_what_filter_at_sees() -> None:
    robot = fake_robot(wall_ahead(0.6))
    env = fake_env(robot)
    controller = adapter.IrsimSafetyController(make_filter(), scan_period=0.2)
    controller.step(env, [0.5, 0.0])
    robot.state[0, 0] += 0.2  # the wall is now 0.4 m ahead, but no new scan is due
    env.time = 0.1
    step = controller.step(env, [0.5, 0.0])
    reference = make_filter()
    reference.update_scan(adapter.scan_of(fake_robot(wall_ahead(0.6)), 0.0), (1.0, 2.0, 0.0), 0.0)
    expected = reference.filter_at((1.2, 2.0, 0.0), [0.5, 0.0], time=0.1)
    assert not step.new_scan
    np.testing.assert_allclose(step.result.u, expected.u, atol=1e-12)
    assert float(step.action[0, 0]) < 0.5  # the wall moved closer through eq. (15)


def test_an_unreadable_scan_stops_the_robot_until_a_good_one_arrives() -> None:
    lidar = wall_ahead(1.0)
    robot = fake_robot(lidar)
    env = fake_env(robot)
    controller = adapter.IrsimSafetyController(make_filter(), scan_period=0.2)
    good = controller.step(env, [0.5, 0.0])
    assert good.status != "blind"
    assert float(good.action[0, 0]) > 0.0
    env.time = 0.2
    lidar.valid = np.array([1] * lidar.ranges.shape[0])  # not booleans: cannot be read
    bad = controller.step(env, [0.5, 0.0])
    assert bad.status == "blind"
    assert "invalid scan" in bad.result.detail
    assert bad.action.tolist() == [[0.0], [0.0]]
    env.time = 0.25  # between scans, yet the older scan is not the newest view: still a stop
    assert controller.step(env, [0.5, 0.0]).status == "blind"
    lidar.valid = lidar.ranges < 3.5
    env.time = 0.3  # a readable scan is read at once, not a period later
    assert controller.step(env, [0.5, 0.0]).status != "blind"


def test_a_scan_older_than_max_scan_age_is_a_stale_stop() -> None:
    robot = fake_robot(wall_ahead(1.0))
    env = fake_env(robot)
    controller = adapter.IrsimSafetyController(make_filter(max_scan_age=0.3), scan_period=1.0)
    controller.step(env, [0.5, 0.0])
    env.time = 0.5
    step = controller.step(env, [0.5, 0.0])
    assert step.status == "stale"
    assert step.action.tolist() == [[0.0], [0.0]]


def test_time_must_not_go_back_and_a_robot_needs_a_time() -> None:
    robot = fake_robot(wall_ahead(1.0))
    controller = adapter.IrsimSafetyController(make_filter())
    controller.step(fake_env(robot, time=1.0), [0.5, 0.0])
    with pytest.raises(hnbf.InvalidParameterError, match=re.escape("env.reset()")):
        controller.step(fake_env(robot, time=0.5), [0.5, 0.0])
    with pytest.raises(hnbf.InvalidParameterError, match=re.escape("time=env.time")):
        adapter.IrsimSafetyController(make_filter()).step(robot, [0.5, 0.0])
    assert adapter.IrsimSafetyController(make_filter()).step(robot, [0.5, 0.0], time=2.0).new_scan


def test_filter_step_is_filter_on_the_current_scan() -> None:
    robot = fake_robot(wall_ahead(0.5))
    step = adapter.filter_step(fake_env(robot, time=0.3), make_filter(), [0.5, 0.0])
    expected = make_filter().filter(adapter.scan_of(robot, time=0.3), [0.5, 0.0])
    np.testing.assert_allclose(step.result.u, expected.u, atol=1e-12)
    robot.lidar.valid = np.zeros(361)
    blind = adapter.filter_step(robot, make_filter(), [0.5, 0.0])
    assert blind.status == "blind"
    assert blind.action.tolist() == [[0.0], [0.0]]


def test_import_hnbf_loads_neither_irsim_nor_the_integrations() -> None:
    code = (
        "import sys, hnbf; hnbf.LidarSafetyFilter; hnbf.LaserScan; "
        "print(sorted(m for m in sys.modules if m.startswith(('irsim', 'hnbf.integrations'))))"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=120
    )
    assert out.stdout.strip() == "[]"
