"""Multi-robot closed loop: the classic cases, short, run safely; the summary; the figures."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from hnbf.apps.plotting import Trace
from hnbf.apps.sim.multi import (
    MULTI_CSV_COLUMNS,
    MULTI_ROBOT_KEYS,
    MULTI_TOTAL_KEYS,
    MultiSimulationResult,
    simulate_multi,
)
from hnbf.apps.sim.multi_scenario import (
    MultiScenario,
    corridor_swap_scenario,
    random_fleet_scenario,
    swap_scenario,
)

pytest.importorskip("hnbf.robots.multi_robot")


def check_safe(result: MultiSimulationResult) -> None:
    """No collision of any kind, and every body apart from every other one at every step."""
    assert not result.any_collision
    summary = result.summary()["total"]
    assert summary["collisions_obstacle"] == 0
    assert summary["collisions_robot"] == 0
    radii = np.array([robot.robot.radius for robot in result.scenario.robots])
    if result.n_robots > 1:
        centres = result.states[:, :, :2]
        gaps = np.linalg.norm(centres[:, :, None, :] - centres[:, None, :, :], axis=-1)
        apart = gaps - radii[:, None] - radii[None, :]
        apart[:, np.arange(result.n_robots), np.arange(result.n_robots)] = np.inf
        assert apart.min() > 0.0
        assert summary["min_pairwise_distance"] == pytest.approx(gaps[apart < np.inf].min())
    if result.scenario.obstacles:
        assert result.clearance.min() > 0.0


def short(tables: dict[str, object], duration: float, name: str) -> MultiScenario:
    return MultiScenario.from_dict(tables, source=name).with_duration(duration)


@pytest.fixture(scope="module")
def swap_2() -> MultiSimulationResult:
    """The 2-robot swap, run to the end: both get through."""
    return simulate_multi(short(swap_scenario(2), 40.0, "swap_2"), record_scans=True)


def test_two_robots_swap_safely_and_both_arrive(swap_2: MultiSimulationResult) -> None:
    check_safe(swap_2)
    total = swap_2.summary()["total"]
    assert total["waypoints_reached"] == total["waypoints_total"] == 2
    assert total["deadlock"] is False
    # they had to give way: their paths meet at the centre, but they stay d_ij − 2l apart
    pair = swap_2.scenario.pair_distance - 2 * swap_2.scenario.nid_offset
    assert total["min_pairwise_distance"] >= pair - 1e-3


@pytest.mark.parametrize(("n", "duration"), [(4, 12.0), (8, 10.0), (16, 6.0)])
def test_the_swap_is_safe_while_the_robots_crowd_the_centre(n: int, duration: float) -> None:
    result = simulate_multi(short(swap_scenario(n), duration, f"swap_{n}"))
    check_safe(result)
    # they have come close to one another by then: the pairwise barriers were in play
    assert result.summary()["total"]["min_pairwise_distance"] < 1.0
    assert any(result.almost_active_pairs)


def test_the_decentralized_swap_is_safe() -> None:
    scenario = short(swap_scenario(4, mode="decentralized"), 12.0, "swap_4_decentralized")
    check_safe(simulate_multi(scenario))


def test_head_on_in_a_corridor_is_safe() -> None:
    result = simulate_multi(short(corridor_swap_scenario(), 20.0, "corridor_swap"))
    check_safe(result)


def test_many_robots_at_random_are_safe() -> None:
    tables = random_fleet_scenario(12, seed=1, size=5.0, pillars=2)
    result = simulate_multi(short(tables, 5.0, "fleet_12"))
    check_safe(result)


def test_a_deadlock_is_reported_as_a_stall_of_every_robot() -> None:
    """Head-on in a corridor too narrow to pass: both stop, both are stalled, deadlock."""
    tables = corridor_swap_scenario(width=0.7)
    result = simulate_multi(short(tables, 25.0, "narrow"))
    check_safe(result)
    total = result.summary()["total"]
    assert total["waypoints_reached"] == 0
    assert total["stalled"] == total["stalled_at_end"] == 2
    assert total["deadlock"] is True
    for robot in result.summary()["per_robot"]:
        assert robot["stalled"] is True
        assert robot["stall_time"] is not None
        assert len(robot["stall_position"]) == 2


def test_the_summary_has_every_key_per_robot_and_in_total(
    swap_2: MultiSimulationResult, tmp_path: Path
) -> None:
    summary = json.loads(swap_2.write_summary(tmp_path / "summary.json").read_text())
    assert tuple(summary) == ("total", "per_robot", "moving")
    assert summary["total"]["moving_obstacles"] is None
    assert summary["moving"] == []
    assert tuple(summary["total"]) == MULTI_TOTAL_KEYS
    assert [tuple(robot) for robot in summary["per_robot"]] == [MULTI_ROBOT_KEYS] * 2
    first, second = summary["per_robot"]
    assert (first["nearest_robot"], second["nearest_robot"]) == (1, 0)
    assert first["min_pairwise_distance"] == pytest.approx(second["min_pairwise_distance"])
    assert summary["total"]["min_pairwise_distance"] == pytest.approx(
        first["min_pairwise_distance"]
    )
    lines = swap_2.write_csv(tmp_path / "trajectory.csv", every=10).read_text().splitlines()
    assert lines[0].split(",") == list(MULTI_CSV_COLUMNS)
    assert len(lines) == 1 + 2 * len(range(0, swap_2.steps, 10)) + 2 * (
        (swap_2.steps - 1) % 10 != 0
    )


def test_each_robot_scans_the_obstacles_with_its_own_lidar(
    swap_2: MultiSimulationResult,
) -> None:
    """No obstacles in the swap: the scans are empty, the other robot is not in them."""
    assert swap_2.scan_points is not None
    assert all(points.shape == (0, 2) for scans in swap_2.scan_points for points in scans)
    period = swap_2.scenario.lidar.period
    for times in swap_2.switch_times:
        assert np.allclose(np.diff(times), period)


def test_traces_draw_the_figures_and_an_animation(
    swap_2: MultiSimulationResult, tmp_path: Path
) -> None:
    from PIL import Image

    from hnbf.apps.plotting import animate, plot_barrier, plot_trajectory, save_plots

    traces = Trace.from_multi(swap_2)
    assert len(traces) == 2
    assert traces[0].steps == swap_2.steps
    # the clearance drawn is the least of the obstacle clearance and the gap to the other robot
    gap = swap_2.nearest[:, 0] - 2 * 0.105
    assert np.allclose(traces[0].clearance, gap)
    figure = plot_trajectory(traces)
    (ax,) = figure.axes
    assert "2 robots, 0 collided, 2/2 waypoints" in ax.get_title()
    barrier = plot_barrier(traces)
    top, _ = barrier.axes
    assert "min over robots and t of h" in top.get_title()
    labels = [t.get_text() for t in barrier.legends[0].get_texts()]
    assert "min over robots" in labels
    paths = save_plots(traces, tmp_path, format="png", dpi=60)
    assert all(path.stat().st_size > 5000 for path in paths)
    gif = animate(traces, tmp_path / "swap.gif", pairs=swap_2.almost_active_pairs, max_frames=6)
    with Image.open(gif) as image:
        assert image.n_frames == 6


def test_a_corridor_animation_highlights_the_walls(tmp_path: Path) -> None:
    from hnbf.apps.plotting import animate

    result = simulate_multi(short(corridor_swap_scenario(), 1.0, "c"), record_scans=True)
    (first, second) = Trace.from_multi(result)
    assert first.scan_points is not None
    assert all(points.shape[0] > 0 for points in first.scan_points)  # the walls
    # the wall points lie on the walls y = ±0.5
    assert np.allclose(np.abs(first.scan_points[0][:, 1]), 0.5, atol=1e-5)
    assert math.isclose(first.safe_distance or 0.0, 0.2)
    path = animate([first, second], tmp_path / "c.gif", max_frames=3, rays=10)
    assert path.stat().st_size > 1000


def test_the_fleet_filter_gets_the_control_period_and_counts_recovering_steps() -> None:
    from dataclasses import replace

    from hnbf.apps.sim.multi import build_fleet_filter
    from hnbf.apps.sim.multi_scenario import load_multi_scenario

    root = Path(__file__).resolve().parents[3]
    scenario = load_multi_scenario(
        root / "examples" / "scenarios" / "multi" / "moving_crossing.toml"
    )
    fleet = build_fleet_filter(scenario)
    assert fleet.control_period == scenario.sim.dt  # the default: T = dt
    first = scenario.robots[0]
    assert first.control_period == scenario.sim.dt
    continuous = replace(first.filter, control_period=0.0)
    off = replace(scenario, robots=tuple(r.replace(filter=continuous) for r in scenario.robots))
    assert build_fleet_filter(off).control_period is None
    # With the default estimated velocities the crossing obstacle never gets inside d; with
    # the quasi-static treatment it comes closer than d between scans: h < 0 at some steps,
    # each one "recovering" in the statuses and the summary.
    assert simulate_multi(scenario).h.min() >= 0.0
    still = replace(first.filter, use_velocities=False)
    static = replace(scenario, robots=tuple(r.replace(filter=still) for r in scenario.robots))
    result = simulate_multi(static)
    summary = result.summary()
    negative = result.h < 0.0
    assert negative.any()
    assert summary["total"]["recovering_steps"] == int(np.count_nonzero(negative))
    assert np.all(result.statuses[negative] == "recovering")
    per_robot = [robot["recovering_steps"] for robot in summary["per_robot"]]
    assert per_robot == np.count_nonzero(negative, axis=0).tolist()
    assert tuple(summary["total"]) == MULTI_TOTAL_KEYS
