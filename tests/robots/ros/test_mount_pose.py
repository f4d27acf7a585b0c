"""Where the LIDAR sits (issue 21): ~sensor_pose, the base frame, TF, or one warning."""

from __future__ import annotations

from hnbf.robots.ros.core import MountPose


def test_the_given_pose_wins_then_the_base_frame_then_tf() -> None:
    warned: list[str] = []
    lookups: list[tuple[str, str]] = []

    def lookup(base: str, frame: str) -> tuple[float, float, float] | None:
        lookups.append((base, frame))
        return (-0.032, 0.0, 0.0) if frame == "base_scan" else None

    given = MountPose("base_footprint", (0.1, 0.0, 0.0), lookup, warned.append)
    assert given.pose("base_scan") == (0.1, 0.0, 0.0)
    assert not lookups
    mount = MountPose("base_footprint", None, lookup, warned.append)
    assert mount.pose("base_footprint") == (0.0, 0.0, 0.0)
    assert mount.pose("/base_footprint") == (0.0, 0.0, 0.0)
    assert mount.pose("") == (0.0, 0.0, 0.0)
    assert mount.pose("base_scan") == (-0.032, 0.0, 0.0)
    assert mount.pose("base_scan") == (-0.032, 0.0, 0.0)
    assert lookups == [("base_footprint", "base_scan")]  # a mount is static: looked up once
    assert not warned


def test_an_unknown_mount_is_taken_at_the_base_with_one_warning() -> None:
    warned: list[str] = []
    mount = MountPose("base_footprint", None, None, warned.append)
    for _ in range(3):
        assert mount.pose("laser") == (0.0, 0.0, 0.0)
    assert len(warned) == 1
    assert "'laser'" in warned[0]
    assert "'base_footprint'" in warned[0]
    assert "~sensor_pose" in warned[0]
