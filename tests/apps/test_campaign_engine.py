"""The campaign engine: local and Dask schedulers, streaming, resume, failures, the CLI.

The Dask tests run on a real ``dask.distributed.LocalCluster`` with two worker processes;
they skip, saying so, when the ``dask`` extra is not installed.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest

from hnbf.apps.campaign.engine import (
    RESULT_COLUMNS,
    VOLATILE_COLUMNS,
    ResultsTable,
    read_results,
    run_spec_campaign,
)
from hnbf.apps.campaign.report import write_report
from hnbf.apps.campaign.spec import CampaignSpec, load_spec, spec_from_dict
from hnbf.apps.cli import main
from hnbf.errors import InvalidParameterError

ROOT = Path(__file__).resolve().parents[2]
EXAMPLES = ROOT / "examples" / "campaigns"

try:
    import dask.distributed  # noqa: F401

    HAVE_DASK = True
except ImportError:  # pragma: no cover - depends on the environment
    HAVE_DASK = False
needs_dask = pytest.mark.skipif(
    not HAVE_DASK, reason="dask.distributed is not installed (pip install 'hnbf[dask]')"
)


@pytest.fixture(scope="module")
def spec() -> CampaignSpec:
    return load_spec(EXAMPLES / "tiny_random.toml")


@pytest.fixture(scope="module")
def local_rows(
    spec: CampaignSpec, tmp_path_factory: pytest.TempPathFactory
) -> list[dict[str, Any]]:
    out = tmp_path_factory.mktemp("local")
    done = run_spec_campaign(spec, out, scheduler="local", workers=2)
    assert (done.total, done.skipped, done.executed) == (8, 0, 8)
    return read_results(out / "results.csv")


def table(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """The rows sorted by run, without the columns that differ between executions."""
    return [
        {k: v for k, v in row.items() if k not in VOLATILE_COLUMNS}
        for row in sorted(rows, key=lambda row: row["run"])
    ]


def exactly_once(spec: CampaignSpec, rows: list[dict[str, Any]]) -> None:
    ids = [row["run_id"] for row in rows]
    assert len(ids) == len(set(ids)), "a run was written twice"
    assert sorted(ids) == sorted(run.run_id for run in spec.runs()), "a run is missing"


def test_local_rows_have_every_column_and_the_parameters(
    spec: CampaignSpec, local_rows: list[dict[str, Any]]
) -> None:
    exactly_once(spec, local_rows)
    from hnbf import __version__

    for row in local_rows:
        assert set(row) == set(RESULT_COLUMNS)
        assert row["error"] == ""
        assert row["hnbf_version"] == __version__
        assert row["controller"] == "waypoints"
        assert row["gamma"] in (1.0, 100.0)
        assert row["safe_distance"] in (0.2, 0.35)
        assert row["duration"] == 30.0
        assert row["collided"] is False
        assert row["min_h"] is not None
        assert row["mean_intervention"] >= 0.0


def test_the_example_campaign_reaches_goals_and_its_sweep_changes_the_numbers(
    local_rows: list[dict[str, Any]],
) -> None:
    """tiny_random.toml shows what a campaign is for: with γ = 100 and d = 0.2 m every run
    reaches its waypoints; γ and d each change the outcome and the closest approach."""
    cell = {(row["gamma"], row["safe_distance"]): [] for row in local_rows}
    for row in local_rows:
        cell[row["gamma"], row["safe_distance"]].append(row)
    assert all(row["outcome"] == "reached" for row in cell[100.0, 0.2])
    assert any(row["outcome"] != "reached" for row in cell[1.0, 0.2])  # γ = 1: too slow
    assert any(row["outcome"] != "reached" for row in cell[100.0, 0.35])  # d: a gap closes
    for scenario in {row["scenario_seed"] for row in local_rows}:
        mine = {k: [r for r in rows if r["scenario_seed"] == scenario] for k, rows in cell.items()}
        clearance = {k: rows[0]["min_clearance"] for k, rows in mine.items()}
        assert clearance[1.0, 0.2] > clearance[100.0, 0.2]  # a small γ keeps p further away
        assert clearance[100.0, 0.35] > clearance[100.0, 0.2]  # so does a larger d


@needs_dask
def test_dask_local_cluster_gives_the_local_table(
    spec: CampaignSpec, local_rows: list[dict[str, Any]], tmp_path: Path
) -> None:
    """A LocalCluster of two worker processes, started and stopped by the engine."""
    done = run_spec_campaign(spec, tmp_path, scheduler="dask", workers=2)
    assert done.executed == 8
    rows = read_results(tmp_path / "results.csv")
    assert table(rows) == table(local_rows)
    assert len({row["host"] for row in rows}) == 2  # both worker processes ran runs


@needs_dask
def test_a_killed_dask_worker_loses_no_run(spec: CampaignSpec, tmp_path: Path) -> None:
    from dask.distributed import Client, LocalCluster

    with (
        LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
        ) as cluster,
        Client(cluster) as client,
    ):
        pids = client.run(os.getpid)
        victim = next(iter(pids.values()))
        killed: list[int] = []

        def kill_once(done: int, total: int) -> None:
            if not killed:
                os.kill(victim, signal.SIGKILL)  # mid-campaign: the worker holds a run
                killed.append(victim)

        done = run_spec_campaign(
            spec, tmp_path, scheduler="dask", address=cluster.scheduler_address, progress=kill_once
        )
    assert killed == [victim]
    rows = read_results(tmp_path / "results.csv")
    exactly_once(spec, rows)
    assert done.executed == 8
    assert all(row["error"] == "" for row in rows)


def test_an_interrupted_local_campaign_resumes_with_every_run_once(
    spec: CampaignSpec, local_rows: list[dict[str, Any]], tmp_path: Path
) -> None:
    """SIGKILL the whole `hnbf campaign` process group after two rows, then --resume."""
    command = [sys.executable, "-m", "hnbf", "campaign", str(EXAMPLES / "tiny_random.toml")]
    command += ["--out", str(tmp_path), "--workers", "1", "--no-figures"]
    process = subprocess.Popen(
        command, start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
    )
    results = tmp_path / "results.csv"
    deadline = time.monotonic() + 60.0
    try:
        while time.monotonic() < deadline:
            if results.exists() and len(read_results(results)) >= 2:
                break
            time.sleep(0.05)
    finally:
        os.killpg(process.pid, signal.SIGKILL)
        process.wait()
    before = read_results(results)
    assert 2 <= len(before) < 8
    done = run_spec_campaign(spec, tmp_path, workers=2, resume=True)
    assert done.skipped == len(before)
    assert done.skipped + done.executed == 8
    rows = read_results(results)
    exactly_once(spec, rows)
    assert table(rows) == table(local_rows)
    again = run_spec_campaign(spec, tmp_path, resume=True)  # nothing left to do
    assert (again.skipped, again.executed) == (8, 0)


def test_a_torn_last_line_is_dropped_and_a_full_table_needs_resume(
    spec: CampaignSpec, local_rows: list[dict[str, Any]], tmp_path: Path
) -> None:
    with ResultsTable(tmp_path / "results.csv", resume=False) as writer:
        for row in local_rows[:3]:
            writer.append(row)
        assert not writer.append(local_rows[0])  # once only
    text = (tmp_path / "results.csv").read_text()
    (tmp_path / "results.csv").write_text(text + "5,abc,eps=0.1")  # killed mid-write
    assert len(read_results(tmp_path / "results.csv")) == 3
    torn = text + ",".join(["5", "abc"] + [""] * (len(RESULT_COLUMNS) - 3)) + ',"Traceback\n'
    (tmp_path / "results.csv").write_text(torn)  # killed inside a multi-line traceback
    assert len(read_results(tmp_path / "results.csv")) == 3
    with pytest.raises(InvalidParameterError, match="got 3 runs already there"):
        run_spec_campaign(spec, tmp_path)
    other = spec_from_dict(
        {"scenarios": {"generator": "random", "count": 1}, "campaign": {"duration": 1.0}},
        source="other.toml",
    )
    with pytest.raises(InvalidParameterError, match="got 3 runs of another campaign"):
        run_spec_campaign(other, tmp_path, resume=True)


def test_a_run_that_raises_is_recorded_and_the_campaign_goes_on(tmp_path: Path) -> None:
    spec = spec_from_dict(
        {
            "campaign": {"duration": 1.0},
            "scenarios": {"files": [str(ROOT / "examples" / "scenarios" / "u_trap.toml")]},
            "sweep": {"safe_distance": [0.01, 0.3]},  # d = 0.01 < r + l: the run raises
        },
        source=str(tmp_path / "spec.toml"),
    )
    run_spec_campaign(spec, tmp_path, workers=1)
    failed, fine = sorted(read_results(tmp_path / "results.csv"), key=lambda row: row["run"])
    assert failed["error"].startswith("ScenarioError: ")
    assert "safe_distance" in failed["error"]
    assert "Traceback (most recent call last)" in failed["traceback"]
    assert failed["collided"] is None
    assert fine["error"] == ""
    assert fine["safe_distance"] == 0.3
    written = write_report(spec, [failed, fine], tmp_path, figures=False)
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["errors"] == 1
    assert "Failed runs (1)" in (tmp_path / "report.md").read_text()
    assert tmp_path / "report.md" in written


def test_cli_spec_campaign_writes_the_report_and_resumes(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    spec_file = str(EXAMPLES / "tiny_files.toml")
    assert main(["campaign", spec_file, "--out", str(tmp_path), "--workers", "1"]) == 0
    printed = capsys.readouterr().out
    assert "campaign tiny-files: 2 runs (0 resumed, 2 run now" in printed
    for name in ("results.csv", "summary.json", "report.md"):
        assert (tmp_path / name).exists()
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert set(summary["headline"]) == {"filtered planner", "filtered waypoints"}
    assert summary["swept"] == ["controller"]
    assert not (tmp_path / "figures").exists()  # no numeric axis: no figure
    assert main(["campaign", spec_file, "--out", str(tmp_path), "--resume"]) == 0
    assert "(2 resumed, 0 run now" in capsys.readouterr().out
    assert main(["campaign", spec_file, "--scenarios", "2"]) == 2
    assert "expected one of them" in capsys.readouterr().err
    assert main(["campaign", "--scenarios", "1", "--resume"]) == 2


def test_the_report_counts_runs_pushed_inside_d_as_recovering(tmp_path: Path) -> None:
    """A cylinder rams the robot at 1 m/s (the filter treats it as static, and the robot
    backs off at 0.22 m/s at most): h < 0 soon after the start, so the filtered runs are
    "recovering" for some steps, under either control period. (A start inside d is refused
    by the loader.)"""
    scenario = tmp_path / "inside.toml"
    scenario.write_text(
        """
        [robot]
        start = [0.0, 0.0, 0.0]
        max_speed = 0.22
        max_turn_rate = 2.84
        [controller]
        waypoints = [[0.0, 1.0]]
        [[obstacles]]
        kind = "circle"
        center = [0.6, 0.0]
        radius = 0.1
        velocity = [-1.0, 0.0]
        """,
        encoding="utf-8",
    )
    spec = spec_from_dict(
        {
            "campaign": {"duration": 2.0},
            "scenarios": {"files": [str(scenario)]},
            "sweep": {"control_period": ["none", "dt"]},
        },
        source=str(tmp_path / "spec.toml"),
    )
    out = tmp_path / "out"
    run_spec_campaign(spec, out, scheduler="local", workers=1)
    rows = read_results(out / "results.csv")
    assert [row["control_period"] for row in rows] == [0.0, 0.01]
    assert all(row["error"] == "" for row in rows)
    assert all(row["recovering_steps"] > 0 for row in rows)
    assert all(row["min_h"] < 0.0 for row in rows)
    write_report(spec, rows, out, figures=False)
    summary = json.loads((out / "summary.json").read_text(encoding="utf-8"))
    groups = summary["by_parameter"]["control_period"]
    assert [part["recovering_runs"] for part in groups.values()] == [1, 1]
    report = (out / "report.md").read_text(encoding="utf-8")
    assert "runs recovering (h < 0)" in report


@needs_dask
def test_a_dask_campaign_prints_no_dask_info_lines_without_verbose(tmp_path: Path) -> None:
    """About 33 INFO lines of the LocalCluster's life go to stderr only with -v."""
    command = [sys.executable, "-m", "hnbf", "campaign", str(EXAMPLES / "tiny_files.toml")]
    command += ["--out", str(tmp_path), "--scheduler", "dask", "--workers", "1", "--no-figures"]
    result = subprocess.run(command, capture_output=True, text=True, timeout=300, check=False)
    assert result.returncode == 0, result.stderr
    assert "INFO" not in result.stderr, result.stderr
    assert "campaign tiny-files: 2 runs" in result.stdout
