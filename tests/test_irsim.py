"""IR-SIM through hnbf.integrations.irsim: the nine worlds of ``benchmarks.irsim_worlds``
(issue 24) and a reduced ``benchmarks.irsim_sampled`` at 5 Hz (issue 20).

IR-SIM (``pip install ir-sim``, import name ``irsim``) is not an hnbf dependency, so these
tests skip where it is not installed (hnbf's CI). Run them from an environment that has both,
e.g. ``/tmp/irsim-venv/bin/python -m pytest tests/test_irsim.py`` (see the script's docstring).
"""

from __future__ import annotations

import importlib
import math
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

irsim = pytest.importorskip(
    "irsim",
    reason="IR-SIM (pip install 'hnbf[irsim]') is not an hnbf dependency; "
    "docs/irsim.md says how to install it in a separate environment",
)

from hnbf.integrations import irsim as adapter  # noqa: E402 - after the skip

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def bench() -> Any:
    if str(ROOT) not in sys.path:
        sys.path.insert(0, str(ROOT))
    return importlib.import_module("benchmarks.irsim_sampled")


@pytest.fixture(scope="module")
def worlds() -> Any:
    if str(ROOT) not in sys.path:
        sys.path.insert(0, str(ROOT))
    return importlib.import_module("benchmarks.irsim_worlds")


@pytest.fixture(scope="module")
def runs(bench: Any) -> list[Any]:
    # The two starts where the continuous filter goes deepest below h = 0 (IR-SIM's default
    # diff robot, 1 m/s, γ = 1e4), each with and without control_period, the exact hold.
    scenes = [bench.make_scene("wall", 1), bench.make_scene("reverse", 0)]
    result: list[Any] = bench.run_all(
        irsim, scenes, robots=("irsim",), gammas=(1e4,), integrators=("exact",), interior=9
    )
    return result


def test_sampled_filter_keeps_the_true_h_nonnegative(runs: list[Any]) -> None:
    sampled = [r for r in runs if r.period is not None]
    assert len(sampled) == 2
    for r in sampled:
        assert r.min_h_steps >= 0.0, (r.scene, r.min_h_steps)
        assert r.min_h_interval >= 0.0, (r.scene, r.min_h_interval)
        assert r.negative_steps == r.negative_intervals == r.collision_steps == 0
        assert "recovering" not in r.statuses


def test_continuous_filter_at_5_hz_goes_below_zero(runs: list[Any]) -> None:
    continuous = [r for r in runs if r.period is None]
    assert len(continuous) == 2
    assert min(r.min_h_steps for r in continuous) < -0.01
    assert all(r.negative_steps > 0 and r.statuses["recovering"] > 0 for r in continuous)


def test_scan_frame_matches_irsim_geometry(runs: list[Any], bench: Any) -> None:
    assert all(r.frame_error <= bench.FRAME_TOLERANCE for r in runs)


def test_scan_of_an_irsim_robot_puts_its_points_on_the_obstacles(
    worlds: Any, tmp_path: Path
) -> None:
    shapely = importlib.import_module("shapely")
    world = worlds.make_world("mount")
    path = tmp_path / "mount.yaml"
    path.write_text(worlds.world_yaml(world), encoding="utf-8")
    env = irsim.make(str(path), headless=True, log_level="ERROR")
    scan = adapter.scan_of(env.robot, time=env.time)
    assert scan.sensor_pose == (0.08, 0.0, 0.0)
    assert scan.n_valid > 0
    assert not np.any(np.isnan(scan.ranges))  # misses are +inf, blind-zone returns −inf
    x, y, theta = adapter.pose_of(env.robot)
    z = np.asarray(scan.points())  # robot frame, the mount offset applied
    c, s = math.cos(theta), math.sin(theta)
    world_points = np.column_stack((x + c * z[:, 0] - s * z[:, 1], y + s * z[:, 0] + c * z[:, 1]))
    boundaries = shapely.union_all(
        [
            o.geometry if o.geometry.geom_type == "LineString" else o.geometry.boundary
            for o in env.obstacle_list
        ]
    )
    assert float(np.max(shapely.distance(shapely.points(world_points), boundaries))) < 1e-6
    env.end(0)


def test_nine_worlds_no_collision_through_the_adapter_and_the_nominal_collides(
    worlds: Any,
) -> None:
    runs = worlds.run_all(irsim)
    assert {r.world for r in runs} == set(worlds.WORLDS)
    assert len(worlds.WORLDS) == 9
    for r in runs:
        if r.filtered:
            assert r.collision_steps == 0, (r.world, r.collision_steps, r.min_clearance)
            assert r.min_clearance > 0.0, r.world
            assert not {"blind", "stale"} & set(r.statuses), r.world
        else:
            assert r.collision_steps > 0, r.world
    lidar5hz = next(r for r in runs if r.world == "lidar5hz" and r.filtered)
    assert lidar5hz.scans * 4 <= lidar5hz.steps + 3  # a 5 Hz LIDAR under a 20 Hz loop


def test_held_arc_is_the_unicycle_flow(bench: Any) -> None:
    state, u = np.array([0.3, -0.2, 0.4]), np.array([0.8, -1.0])
    fine = state.copy()
    dt = 1e-5
    for _ in range(round(0.2 / dt)):  # a fine midpoint integration of the same hold
        mid = fine[2] + 0.5 * dt * u[1]
        fine = fine + dt * np.array([u[0] * math.cos(mid), u[0] * math.sin(mid), u[1]])
    np.testing.assert_allclose(bench.held_arc(state, u, np.array([0.2]))[0], fine, atol=1e-9)
