"""IR-SIM at 5 Hz (issue 20): a reduced ``benchmarks.irsim_sampled``.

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
    reason="IR-SIM (pip install ir-sim) is not an hnbf dependency; "
    "benchmarks/irsim_sampled.py says how to install it in a separate environment",
)

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def bench() -> Any:
    if str(ROOT) not in sys.path:
        sys.path.insert(0, str(ROOT))
    return importlib.import_module("benchmarks.irsim_sampled")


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


def test_laser_scan_conversion(bench: Any) -> None:
    scan = {
        "ranges": np.array([1.0, 3.5, 0.1]),
        "valid": np.array([True, False, False]),
        "angle_min": -math.pi / 2,
        "angle_increment": math.pi / 2,
        "range_min": 0.1,
        "range_max": 3.5,
    }
    laser_scan = bench.to_laser_scan(scan, 0.0)
    assert laser_scan.n_beams == 3
    assert laser_scan.free_mask.tolist() == [False, True, False]
    points = np.asarray(laser_scan.points())
    # beam 0 at −90° (the robot's right), beam 2 inside range_min at +90°
    np.testing.assert_allclose(points, [[0.0, -1.0], [0.0, 0.1]], atol=1e-12)


def test_held_arc_is_the_unicycle_flow(bench: Any) -> None:
    state, u = np.array([0.3, -0.2, 0.4]), np.array([0.8, -1.0])
    fine = state.copy()
    dt = 1e-5
    for _ in range(round(0.2 / dt)):  # a fine midpoint integration of the same hold
        mid = fine[2] + 0.5 * dt * u[1]
        fine = fine + dt * np.array([u[0] * math.cos(mid), u[0] * math.sin(mid), u[1]])
    np.testing.assert_allclose(bench.held_arc(state, u, np.array([0.2]))[0], fine, atol=1e-9)
