"""Falsification campaigns: executors, rows, liveness classification, files and the CLI."""

from __future__ import annotations

import csv
import json
import math
import os
import subprocess
import sys
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor
from dataclasses import replace
from pathlib import Path
from typing import Any

import pytest

from hnbf.apps.campaign import (
    CSV_COLUMNS,
    OUTCOMES,
    CampaignConfig,
    CampaignResult,
    classify,
    reachable_waypoints,
    run_campaign,
    run_scenario,
    scenario_seeds,
)
from hnbf.apps.sim.random_scenarios import RandomScenarioConfig
from hnbf.apps.sim.scenario import Scenario, load_scenario
from hnbf.apps.sim.simulate import simulate
from hnbf.errors import InvalidParameterError

ROOT = Path(__file__).resolve().parents[2]
SHORT = CampaignConfig(scenario=RandomScenarioConfig(duration=6.0, obstacle_count=(1, 15)))


def without_times(rows: Iterable[dict[str, Any]]) -> list[dict[str, Any]]:
    """Rows without the wall-clock columns, which differ from run to run."""
    return [{k: v for k, v in row.items() if not k.endswith("wall_time")} for row in rows]


@pytest.fixture(scope="module")
def threaded() -> CampaignResult:
    with ThreadPoolExecutor(max_workers=2) as pool:
        return run_campaign(3, executor=pool, seed=5, config=SHORT)


def test_rows_come_back_in_scenario_order_with_every_column(threaded: CampaignResult) -> None:
    assert [row["index"] for row in threaded.rows] == [0, 1, 2]
    assert [row["seed"] for row in threaded.rows] == scenario_seeds(5, 3)
    for row in threaded.rows:
        assert row["error"] == ""
        assert set(row) == set(CSV_COLUMNS)
        for mode in ("filtered", "nominal"):
            assert row[f"{mode}_outcome"] in OUTCOMES
            assert row[f"{mode}_deadlock"] == (row[f"{mode}_outcome"] == "deadlock")
            # a deadlock is a stall that lasts; a stall time exactly when the run stalled
            assert row[f"{mode}_stalled"] or row[f"{mode}_outcome"] != "deadlock"
            assert (row[f"{mode}_stall_time"] is not None) == row[f"{mode}_stalled"]
            assert 0 <= row[f"{mode}_waypoints_reached"] <= row[f"{mode}_waypoints_total"]
        assert row["filtered_collided"] is False


def test_process_pool_serial_map_and_threads_agree(threaded: CampaignResult) -> None:
    """Any executor with ``map`` works, and the rows depend on the seeds alone."""
    with ProcessPoolExecutor(max_workers=2) as pool:
        processes = run_campaign(3, executor=pool, seed=5, config=SHORT)

    class Serial:
        def map(self, fn: Callable[..., Any], /, *iterables: Iterable[Any]) -> Iterator[Any]:
            return map(fn, *iterables)

    serial = run_campaign(3, executor=Serial(), seed=5, config=SHORT)
    assert without_times(processes.rows) == without_times(threaded.rows)
    assert without_times(serial.rows) == without_times(threaded.rows)
    again = run_scenario(threaded.rows[1]["seed"], SHORT)
    assert without_times([{"index": 1, **again}]) == without_times([threaded.rows[1]])


def test_the_default_executor_is_a_local_process_pool() -> None:
    calls: list[tuple[int, int]] = []
    result = run_campaign(
        2, workers=2, seed=5, config=SHORT, progress=lambda done, n: calls.append((done, n))
    )
    assert calls == [(1, 2), (2, 2)]
    assert len(result.rows) == 2


def test_scenario_seeds_depend_on_the_seed_and_the_index_only() -> None:
    assert scenario_seeds(3, 5)[:2] == scenario_seeds(3, 2)
    assert scenario_seeds(3, 4) != scenario_seeds(4, 4)
    assert len(set(scenario_seeds(0, 50))) == 50


def test_summary_and_files(threaded: CampaignResult, tmp_path: Path) -> None:
    summary = threaded.summary()
    assert summary["scenarios"] == 3
    assert summary["errors"] == 0
    for mode in ("filtered", "nominal"):
        part = summary[mode]
        assert part["runs"] == 3
        assert sum(part["outcomes"].values()) == 3
        assert part["reached_goal_rate"] == part["outcomes"]["reached"] / 3
        assert part["stalls"] == sum(row[f"{mode}_stalled"] for row in threaded.rows)
        assert part["stall_rate"] == part["stalls"] / 3
        assert part["stalls"] >= part["outcomes"]["deadlock"]
        quantiles = part["min_h"]
        assert quantiles["min"] <= quantiles["q05"] <= quantiles["median"] <= quantiles["max"]
    assert summary["filtered"]["collisions"] == 0
    assert "deadlock" in summary["definitions"]
    assert "stalled" in summary["definitions"]
    table, summary_path = threaded.write(tmp_path / "c")
    with table.open() as handle:
        rows = list(csv.reader(handle))
    assert tuple(rows[0]) == CSV_COLUMNS
    assert len(rows) == 4
    assert json.loads(summary_path.read_text())["filtered"]["runs"] == 3
    text = threaded.format_summary()
    assert "filtered: 0/3 collided" in text
    assert "min h" in text


def test_a_failed_scenario_is_an_error_row_not_a_crash() -> None:
    rows = ({"index": 0, "seed": 1, "error": "SolverError: boom"},)
    result = CampaignResult(rows=rows, seed=0, config=CampaignConfig(), wall_time=0.0)
    summary = result.summary()
    assert summary["errors"] == 1
    assert summary["filtered"]["runs"] == 0
    assert math.isnan(summary["filtered"]["collision_rate"])
    assert "1 failed" in result.format_summary()


def test_invalid_arguments_are_rejected() -> None:
    with pytest.raises(InvalidParameterError, match="n: got 0"):
        run_campaign(0)
    with pytest.raises(InvalidParameterError, match="workers"):
        run_campaign(1, workers=0)
    with pytest.raises(InvalidParameterError, match="stall_window"):
        CampaignConfig(stall_window=-1.0)
    with pytest.raises(InvalidParameterError, match="grid_cell"):
        CampaignConfig(grid_cell=math.nan)
    with pytest.raises(InvalidParameterError, match="stall_progress"):
        CampaignConfig(stall_progress="0.05")  # type: ignore[arg-type]


# --------------------------------------------------------------------------- liveness
def test_the_u_trap_is_a_deadlock_and_the_nominal_run_a_collision() -> None:
    """examples/scenarios/u_trap.toml: a path around the U exists, the robot stops inside it."""
    scenario = load_scenario(ROOT / "examples" / "scenarios" / "u_trap.toml")
    reachable = reachable_waypoints(scenario)
    assert reachable == (True,)
    filtered = simulate(scenario)
    assert filtered.stalled_at_end
    assert classify(filtered, reachable) == "deadlock"
    assert classify(simulate(scenario, nominal_only=True), reachable) == "collided"
    # Still making progress at the end is not a deadlock: with a progress threshold of
    # 1 µm per 5 s the robot creeping into the U is not stalled, and the run is a timeout.
    creeping = simulate(scenario.replace(sim=replace(scenario.sim, stall_progress=1e-6)))
    assert not creeping.stalled
    assert classify(creeping, reachable) == "timeout"
    assert classify(filtered, (False,)) == "unreachable"


def test_the_campaign_counts_stalls_in_their_own_column(tmp_path: Path) -> None:
    """Scenario 1 of seed 0 (15 s, 5-20 obstacles) stalls; a 20 s window never fires in 15 s."""
    scenario = RandomScenarioConfig(duration=15.0, obstacle_count=(5, 20))
    seed = scenario_seeds(0, 2)[1]
    default = CampaignConfig(scenario=scenario)
    row = {"index": 0, **run_scenario(seed, default)}
    assert row["filtered_stalled"] is True
    assert row["filtered_stall_time"] == pytest.approx(8.84)  # T = dt (9.66 s continuous)
    assert row["filtered_outcome"] == "deadlock"
    assert row["nominal_stalled"] is False  # the nominal run collides first
    stalled = CampaignResult(rows=(row,), seed=0, config=default, wall_time=0.0)
    assert stalled.summary()["filtered"]["stalls"] == 1
    assert "stalled 1 (100 %)" in stalled.format_summary()
    table, _ = stalled.write(tmp_path)
    with table.open() as handle:
        (written,) = csv.DictReader(handle)
    assert written["filtered_stalled"] == "True"
    assert float(written["filtered_stall_time"]) == pytest.approx(8.84)
    assert written["nominal_stall_time"] == ""

    long_window = CampaignConfig(scenario=scenario, stall_window=20.0)
    free = run_scenario(seed, long_window)
    assert free["filtered_stalled"] is False
    assert free["filtered_outcome"] == "timeout"


def test_a_reached_goal_and_an_enclosed_goal() -> None:
    data: dict[str, Any] = {
        "robot": {"start": [0.0, 0.0, 0.0], "max_speed": 0.22, "max_turn_rate": 2.84},
        "controller": {"waypoints": [[1.0, 0.0], [3.0, 0.0]]},
        "sim": {"duration": 8.0},
        "obstacles": [
            {"kind": "segment", "points": [[2.5, -0.5], [3.5, -0.5]]},
            {"kind": "segment", "points": [[3.5, -0.5], [3.5, 0.5]]},
            {"kind": "segment", "points": [[3.5, 0.5], [2.5, 0.5]]},
            {"kind": "segment", "points": [[2.5, 0.5], [2.5, -0.5]]},
        ],
    }
    boxed = Scenario.from_dict(data, source="boxed")
    assert reachable_waypoints(boxed) == (True, False)
    opened = Scenario.from_dict({**data, "obstacles": data["obstacles"][:3]}, source="opened")
    assert reachable_waypoints(opened) == (True, True)
    first_only = Scenario.from_dict(
        {**data, "controller": {"waypoints": [[1.0, 0.0]]}}, source="first"
    )
    assert classify(simulate(first_only), (True,)) == "reached"


def test_a_start_too_close_to_an_obstacle_certifies_nothing() -> None:
    scenario = Scenario.from_dict(
        {
            "robot": {"start": [0.0, 0.0, 0.0]},
            "controller": {"waypoints": [[1.0, 0.0]]},
            "obstacles": [{"kind": "circle", "center": [0.0, 0.3], "radius": 0.1}],
        },
        source="tight",
    )
    assert reachable_waypoints(scenario) == (False,)


# --------------------------------------------------------------------------- the CLI
def test_hnbf_campaign_writes_the_csv_and_the_summary(tmp_path: Path) -> None:
    out = tmp_path / "campaign"
    result = subprocess.run(
        [sys.executable, "-m", "hnbf", "campaign", "--scenarios", "2", "--workers", "2",
         "--out", str(out), "--seed", "1", "--duration", "3"],
        capture_output=True, text=True, cwd=tmp_path, env=dict(os.environ), timeout=300,
    )  # fmt: skip
    assert result.returncode == 0, result.stderr
    assert "2 scenarios (seed 1)" in result.stdout
    assert "nominal:" in result.stdout
    assert (out / "campaign.csv").exists()
    assert json.loads((out / "summary.json").read_text())["scenarios"] == 2


def test_hnbf_campaign_rejects_a_non_positive_count(capsys: pytest.CaptureFixture[str]) -> None:
    from hnbf.apps.cli import main

    with pytest.raises(SystemExit) as info:
        main(["campaign", "--scenarios", "0"])
    assert info.value.code == 2
    assert "expected a positive integer" in capsys.readouterr().err
