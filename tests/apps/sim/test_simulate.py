"""The closed loop: the paper experiment (Sec. V) and the simulator's bookkeeping."""

from __future__ import annotations

import csv
import json
import math
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from hnbf.apps.sim.plant import integrate_unicycle
from hnbf.apps.sim.scenario import Scenario, SimConfig, load_scenario, paper_scenario
from hnbf.apps.sim.simulate import (
    CSV_COLUMNS,
    SUMMARY_KEYS,
    SimulationResult,
    simulate,
    stall_steps,
)
from hnbf.apps.sim.world import Circle, Obstacle
from hnbf.errors import DimensionError, InvalidParameterError, ScenarioError


@pytest.fixture(scope="module")
def paper() -> Scenario:
    return paper_scenario()


@pytest.fixture(scope="module")
def filtered(paper: Scenario) -> SimulationResult:
    return simulate(paper)


@pytest.fixture(scope="module")
def nominal(paper: Scenario) -> SimulationResult:
    return simulate(paper, nominal_only=True)


def small(**changes: Any) -> Scenario:
    """A wall 1 m ahead of the robot, one waypoint behind it."""
    data: dict[str, Any] = {
        "robot": {"start": [0.0, 0.0, 0.0], "max_speed": 0.22, "max_turn_rate": 2.84},
        "controller": {"waypoints": [[2.0, 0.0]]},
        "sim": {"dt": 0.01, "duration": 8.0},
        "obstacles": [{"kind": "segment", "points": [[1.0, -1.0], [1.0, 1.0]]}],
    }
    for table, values in changes.items():
        data.setdefault(table, {}).update(values)
    return Scenario.from_dict(data, source="small")


# --- the paper experiment ------------------------------------------------------------------


def test_paper_filtered_run_is_safe_and_reaches_all_four_waypoints(
    filtered: SimulationResult,
) -> None:
    summary = filtered.summary()
    assert summary["collided"] is False
    assert summary["min_h"] >= 0.0  # Fig. 3: min_t h(p(t), t) ≥ 0
    assert summary["min_clearance"] > 0.0
    assert summary["waypoints_reached"] == summary["waypoints_total"] == 4
    assert summary["jump_violations"] == 0
    assert summary["relaxed_steps"] == 0
    assert np.all(filtered.clearance >= 0.0)
    # it ends at the step where the last waypoint is reached, before the time limit
    assert filtered.final_time == pytest.approx(filtered.waypoint_times[-1])
    assert filtered.final_time < filtered.scenario.sim.duration


def test_paper_nominal_only_run_collides(nominal: SimulationResult) -> None:
    summary = nominal.summary()
    assert summary["collided"] is True
    assert summary["min_clearance"] < 0.0
    assert summary["min_h"] < 0.0
    assert summary["waypoints_reached"] < 4
    # recorded and stopped: only the last step is in collision
    assert nominal.clearance[-1] < 0.0
    assert np.all(nominal.clearance[:-1] >= 0.0)
    assert nominal.collision_time == pytest.approx(nominal.final_time)
    np.testing.assert_array_equal(nominal.inputs, nominal.nominal_inputs)
    assert set(nominal.statuses) == {"nominal"}
    assert all(v is None for v in summary["filter_time_us"].values())


def test_filter_modifies_the_nominal_command_only_near_obstacles(
    filtered: SimulationResult,
) -> None:
    changed = np.any(np.abs(filtered.inputs - filtered.nominal_inputs) > 1e-9, axis=1)
    assert 0 < np.count_nonzero(changed) < filtered.steps
    # Far from everything (h large) the command is the nominal one.
    far = filtered.h > 0.2 + 0.1
    assert not np.any(changed & far)


def test_filtered_commands_respect_the_input_bounds(filtered: SimulationResult) -> None:
    assert np.all(np.abs(filtered.inputs[:, 0]) <= 0.22 + 1e-9)
    assert np.all(np.abs(filtered.inputs[:, 1]) <= 2.84 + 1e-9)


def test_states_follow_the_exact_zoh_plant(filtered: SimulationResult) -> None:
    dt = filtered.scenario.sim.dt
    predicted = integrate_unicycle(filtered.states[:-1], filtered.inputs[:-1], dt)
    np.testing.assert_allclose(filtered.states[1:], predicted, rtol=0, atol=1e-12)
    np.testing.assert_allclose(np.diff(filtered.times), dt, atol=1e-12)


def test_scans_switch_every_lidar_period(filtered: SimulationResult) -> None:
    assert filtered.switch_times[0] == 0.0
    np.testing.assert_allclose(np.diff(filtered.switch_times), 0.2, atol=1e-9)
    assert filtered.jump_admissible.all()
    assert np.all(filtered.jump_values >= 0.0)


def test_local_estimate_matches_the_world_frame_hybrid_barrier(
    filtered: SimulationResult,
) -> None:
    """h from eq. (15) (robot frame, odometry) equals h^k evaluated in the world frame."""
    report = filtered.invariance
    assert report is not None
    assert report.implication_held
    assert report.all_jumps_admissible
    assert report.min_h == pytest.approx(filtered.min_h, abs=1e-9)


def test_measured_safety_implies_true_clearance(filtered: SimulationResult) -> None:
    """h ≥ 0 keeps p at d from every *measured* point, so s stays ≈ r away (Sec. IV-A).

    The 1° beams sample the surfaces, so the true closest point can fall between two
    beams; at the ranges seen here that costs well under a centimetre.
    """
    robot, d = filtered.scenario.robot, filtered.scenario.filter.safe_distance
    margin = d - robot.radius - robot.nid_offset
    assert filtered.min_clearance >= margin - 0.01


def test_summary_has_exactly_the_documented_keys(
    filtered: SimulationResult, tmp_path: Path
) -> None:
    summary = filtered.summary()
    assert tuple(summary) == SUMMARY_KEYS
    assert set(summary["filter_time_us"]) == {"median", "p99", "max"}
    timing = summary["filter_time_us"]
    assert 0.0 < timing["median"] <= timing["p99"] <= timing["max"]
    assert summary["steps"] == filtered.steps == len(filtered.statuses)
    path = filtered.write_summary(tmp_path / "summary.json")
    assert json.loads(path.read_text()) == json.loads(json.dumps(summary))


def test_csv_has_one_row_per_step(filtered: SimulationResult, tmp_path: Path) -> None:
    path = filtered.write_csv(tmp_path / "trajectory.csv")
    with path.open() as handle:
        rows = list(csv.reader(handle))
    assert tuple(rows[0]) == CSV_COLUMNS
    assert len(rows) == filtered.steps + 1
    last = dict(zip(rows[0], rows[-1], strict=True))
    assert float(last["time"]) == pytest.approx(filtered.final_time)
    assert float(last["x"]) == pytest.approx(filtered.states[-1, 0])
    assert float(last["h"]) == pytest.approx(filtered.h[-1])
    assert float(last["clearance"]) == pytest.approx(filtered.clearance[-1])


# --- bookkeeping on small runs -------------------------------------------------------------


def test_custom_controller_drive_straight_is_stopped_before_the_wall() -> None:
    result = simulate(small(), controller=lambda state, t: (0.22, 0.0))
    assert not result.collided
    assert result.waypoints_total == 0
    assert result.final_time == pytest.approx(8.0)
    assert result.min_h >= 0.0
    assert result.states[-1, 0] < 1.0 - 0.105
    # it would have hit the wall: the filter cut the speed
    assert result.inputs[-1, 0] < 0.05


def test_custom_controller_without_the_filter_hits_the_wall() -> None:
    result = simulate(small(), controller=lambda state, t: (0.22, 0.0), nominal_only=True)
    assert result.collided
    assert result.states[-1, 0] == pytest.approx(1.0 - 0.105, abs=0.22 * 0.01 + 1e-9)


def test_scan_times_when_the_period_is_not_a_multiple_of_dt() -> None:
    result = simulate(
        small(lidar={"period": 0.15}, sim={"dt": 0.1, "duration": 1.0}),
        controller=lambda state, t: (0.0, 0.0),
    )
    # due at 0, 0.15, 0.30, 0.45, …: taken at the first control step at or after each
    np.testing.assert_allclose(result.switch_times, [0.0, 0.2, 0.3, 0.5, 0.6, 0.8, 0.9])
    assert result.steps == 11


def test_progress_is_called_once_per_step() -> None:
    calls: list[tuple[float, float]] = []
    result = simulate(
        small(sim={"duration": 0.5}),
        controller=lambda state, t: (0.1, 0.0),
        progress=lambda t, total: calls.append((t, total)),
    )
    assert len(calls) == result.steps == 51
    assert all(total == 0.5 for _, total in calls)
    assert [t for t, _ in calls] == sorted(t for t, _ in calls)


def test_controller_with_a_wrong_output_raises() -> None:
    with pytest.raises(DimensionError, match="nominal controller"):
        simulate(small(), controller=lambda state, t: (0.1, 0.0, 0.0))


def test_unknown_backend_is_a_scenario_error() -> None:
    with pytest.raises(ScenarioError, match="small"):
        simulate(small(filter={"backend": "no-such-solver"}))


def test_noise_and_dropout_runs_are_reproducible() -> None:
    noisy = small(lidar={"noise_std": 0.01, "dropout": 0.1, "seed": 3}, sim={"duration": 3.0})
    first = simulate(noisy)
    second = simulate(noisy)
    np.testing.assert_array_equal(first.states, second.states)
    np.testing.assert_array_equal(first.h, second.h)
    assert not math.isnan(first.min_h)


def test_an_inadmissible_scan_is_recorded_without_touching_the_warning_filters() -> None:
    """A circle appears inside d at the 0.6 s scan: the jump is counted, and no JumpWarning.

    The simulator stores scans with ``warn=False`` instead of silencing the warning with
    :func:`warnings.catch_warnings`, which swaps the filters of the whole process and so
    breaks runs in other threads (a campaign on a thread pool). The filters seen inside the
    loop must be the caller's, and pytest turns any HNBFWarning into an error here.
    """
    outside = list(warnings.filters)
    seen: list[bool] = []

    def appear(t: float, state: np.ndarray) -> list[Obstacle]:
        seen.append(warnings.filters == outside)
        if math.isclose(t, 0.6):
            # surface 0.20 m ahead of the centre (past range_min), 0.15 m < d from p
            return [Circle((float(state[0]) + 0.25, float(state[1])), 0.05)]
        return []

    result = simulate(
        small(sim={"duration": 1.0}),
        controller=lambda state, t: (0.0, 0.0),
        obstacle_events=appear,
    )
    assert len(seen) == result.steps
    assert all(seen)
    assert result.jump_violations >= 1
    at = int(np.flatnonzero(np.isclose(result.switch_times, 0.6))[0])
    assert not result.jump_admissible[at]


# --- stalls --------------------------------------------------------------------------------

U_TRAP = Path(__file__).resolve().parents[3] / "examples" / "scenarios" / "u_trap.toml"


@pytest.fixture(scope="module")
def u_trap() -> SimulationResult:
    return simulate(load_scenario(U_TRAP))


def nid_point(result: SimulationResult) -> np.ndarray:
    s, l = result.states, result.scenario.robot.nid_offset
    return s[:, :2] + l * np.column_stack((np.cos(s[:, 2]), np.sin(s[:, 2])))


def test_the_u_trap_run_stalls_inside_the_u_and_says_where_and_when(
    u_trap: SimulationResult, tmp_path: Path
) -> None:
    assert not u_trap.collided
    assert u_trap.waypoints_reached == 0
    assert u_trap.stalled
    assert u_trap.stalled_at_end
    when, where = u_trap.stall_time, u_trap.stall_position
    assert when is not None
    assert where is not None
    # The robot drives 0.22 m/s for ~7.5 s, brakes in front of the back wall (x = 2 m)
    # and creeps: detected well after the braking started, long before the 30 s end.
    assert 10.0 < when < 20.0
    assert 1.5 < where[0] < 2.0 - 0.105
    assert abs(where[1]) < 0.01
    # The rule, checked on the recorded run: under 5 cm closer to (3, 0) over [t − 5, t],
    # and still 5 cm or more over the window ending one step earlier.
    e = np.hypot(*(nid_point(u_trap) - (3.0, 0.0)).T)
    j = int(np.flatnonzero(np.isclose(u_trap.times, when))[0])
    lag = round(5.0 / u_trap.scenario.sim.dt)
    assert e[j - lag] - e[j] < 0.05 <= e[j - 1 - lag] - e[j - 1]
    assert np.all(u_trap.stall[j:])
    assert not np.any(u_trap.stall[:j])
    summary = json.loads(u_trap.write_summary(tmp_path / "summary.json").read_text())
    assert summary["stalled"] is True
    assert summary["stall_time"] == pytest.approx(when)
    assert summary["stall_position"] == pytest.approx(list(where))


def test_the_paper_run_reaches_its_waypoints_without_a_stall(
    filtered: SimulationResult, tmp_path: Path
) -> None:
    assert not filtered.stalled
    assert filtered.stall.shape == (filtered.steps,)
    summary = json.loads(filtered.write_summary(tmp_path / "summary.json").read_text())
    assert (summary["stalled"], summary["stall_time"], summary["stall_position"]) == (
        False,
        None,
        None,
    )


def test_a_robot_facing_a_wall_with_the_waypoint_behind_it_stalls() -> None:
    result = simulate(small(sim={"duration": 15.0}))
    assert not result.collided
    assert result.stalled
    assert result.stalled_at_end
    assert result.stall_time is not None
    assert result.stall_position is not None
    assert 5.0 <= result.stall_time < 15.0
    assert 0.5 < result.stall_position[0] < 1.0 - 0.105


def test_the_stall_keys_of_the_scenario_set_the_rule(u_trap: SimulationResult) -> None:
    """A window longer than the run never fires; a smaller δ fires later."""
    scenario = u_trap.scenario
    never = simulate(scenario.replace(sim=SimConfig(duration=30.0, stall_window=40.0)))
    assert not never.stalled
    assert never.summary()["stall_time"] is None
    strict = simulate(scenario.replace(sim=SimConfig(duration=30.0, stall_progress=0.01)))
    assert strict.stall_time is not None
    assert u_trap.stall_time is not None
    assert strict.stall_time > u_trap.stall_time + 1.0


def test_a_custom_controller_has_no_waypoints_and_so_never_stalls() -> None:
    result = simulate(small(sim={"duration": 8.0}), controller=lambda state, t: (0.0, 0.0))
    assert not result.stalled
    assert not result.stall.any()


def circle(duration: float, radius: float, dt: float = 0.01) -> tuple[np.ndarray, np.ndarray]:
    """A robot that drives a circle of ``radius`` around (0, 0), one turn per 4 s."""
    t = np.arange(0.0, duration + 1e-9, dt)
    phase = 2.0 * math.pi * t / 4.0
    states = np.column_stack((radius * np.cos(phase), radius * np.sin(phase), phase + math.pi / 2))
    return t, states


def test_a_robot_that_circles_in_place_is_stalled_although_it_travels() -> None:
    t, states = circle(12.0, 0.3)  # 0.47 m/s of travel, 5.6 m in all
    flags = stall_steps(t, states, [(3.0, 0.0)], [], nid_offset=0.05, window=5.0, progress=0.05)
    assert not flags[t < 5.0 - 1e-9].any()  # no verdict before a full window
    assert flags[t >= 5.0].all()


def test_progress_towards_the_waypoint_is_not_a_stall_and_each_waypoint_restarts_the_window() -> (
    None
):
    t = np.arange(0.0, 12.0 + 1e-9, 0.01)
    # 2 cm/s towards (10, 0) (10 cm per 5 s), then at t = 6 s the target moves on.
    states = np.column_stack((0.02 * t, np.zeros_like(t), np.zeros_like(t)))
    args: dict[str, Any] = {"nid_offset": 0.05, "window": 5.0}
    assert not stall_steps(t, states, [(10.0, 0.0)], [], progress=0.05, **args).any()
    slow = stall_steps(t, states, [(10.0, 0.0)], [], progress=0.15, **args)
    np.testing.assert_array_equal(slow, t >= 5.0 - 1e-9)
    # Two waypoints, the switch at 6 s: the window starts again there.
    both = stall_steps(t, states, [(10.0, 0.0), (-5.0, 0.0)], [6.0], progress=0.15, **args)
    np.testing.assert_array_equal(both, (t >= 5.0 - 1e-9) & (t < 6.0) | (t >= 11.0 - 1e-9))
    # After the last waypoint nothing remains: no stall.
    done = stall_steps(t, states, [(10.0, 0.0)], [6.0], progress=0.15, **args)
    np.testing.assert_array_equal(done, (t >= 5.0 - 1e-9) & (t < 6.0))


def test_stall_steps_rejects_bad_parameters() -> None:
    t, states = circle(1.0, 0.3)
    with pytest.raises(InvalidParameterError, match="window: got 0"):
        stall_steps(t, states, [(1.0, 0.0)], [], nid_offset=0.05, window=0.0, progress=0.05)
    with pytest.raises(DimensionError, match="states"):
        stall_steps(t, states[:, :2], [(1.0, 0.0)], [], nid_offset=0.05, window=1.0, progress=0.05)
