"""The ``hnbf`` command line end to end: exit codes, messages and output files."""

from __future__ import annotations

import io
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from hnbf.apps.cli import EXIT_BAD_INPUT, SUBCOMMANDS, build_parser, main
from hnbf.apps.sim.simulate import CSV_COLUMNS, SUMMARY_KEYS

ROOT = Path(__file__).resolve().parents[2]
PAPER = ROOT / "examples" / "scenarios" / "paper.toml"
U_TRAP = ROOT / "examples" / "scenarios" / "u_trap.toml"

SHORT = """\
[robot]
start = [0.0, 0.0, 0.0]
max_speed = 0.22
max_turn_rate = 2.84

[controller]
waypoints = [[2.0, 0.05]]

[sim]
duration = {duration}

[[obstacles]]
kind = "circle"
center = [0.8, 0.0]
radius = 0.15
"""


def hnbf(*args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "MPLBACKEND": "Agg"}
    return subprocess.run(
        [sys.executable, "-m", "hnbf", *args],
        capture_output=True,
        text=True,
        cwd=cwd,
        env=env,
        timeout=300,
    )


def check_outputs(out: Path, *, plots: bool) -> dict[str, object]:
    summary = json.loads((out / "summary.json").read_text())
    assert tuple(summary) == SUMMARY_KEYS
    lines = (out / "trajectory.csv").read_text().splitlines()
    assert lines[0].split(",") == list(CSV_COLUMNS)
    assert len(lines) == summary["steps"] + 1
    for name in ("trajectory.png", "barrier.png"):
        assert (out / name).exists() is plots
        if plots:
            import matplotlib.image

            image = matplotlib.image.imread(out / name)
            assert image.shape[0] > 300
            assert image.shape[1] > 300
    return summary


def test_demo_runs_the_paper_experiment(tmp_path: Path) -> None:
    out = tmp_path / "demo"
    result = hnbf("demo", "--out", str(out), cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    summary = check_outputs(out, plots=True)
    assert summary["collided"] is False
    assert summary["waypoints_reached"] == 4
    assert summary["min_h"] >= 0.0
    nominal = json.loads((out / "nominal_summary.json").read_text())
    assert nominal["collided"] is True
    assert "paper (filtered)" in result.stdout
    assert "COLLISION" in result.stdout  # the nominal-only run
    assert "Traceback" not in result.stderr
    # all four waypoints reached: no stall, said in the summary line and in summary.json
    assert (summary["stalled"], summary["stall_time"], summary["stall_position"]) == (
        False,
        None,
        None,
    )
    assert "stalled: no" in result.stdout
    assert "STALLED" not in result.stdout


def test_simulate_a_scenario_file(tmp_path: Path) -> None:
    out = tmp_path / "sim"
    result = hnbf("simulate", str(PAPER), "--out", str(out), cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    summary = check_outputs(out, plots=True)
    assert summary["waypoints_reached"] == 4


def test_a_stall_is_reported_and_keeps_exit_status_0(tmp_path: Path) -> None:
    out = tmp_path / "u_trap"
    result = hnbf("simulate", str(U_TRAP), "--out", str(out), "--no-plots", cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    summary = check_outputs(out, plots=False)
    assert summary["collided"] is False
    assert summary["stalled"] is True
    # Measured with the defaults, T = dt and estimated velocities, which are 0 in this static
    # world, so the run is the static one (13.29 s at x = 1.690 m without T).
    assert summary["stall_time"] == pytest.approx(13.10)
    x, y = summary["stall_position"]
    assert (x, y) == (pytest.approx(1.683, abs=1e-3), pytest.approx(0.0, abs=1e-6))
    line = next(line for line in result.stdout.splitlines() if "STALLED" in line)
    assert line.strip() == (
        "STALLED at t = 13.10 s at (x, y) = (1.683, 0.000) m: less than 0.05 m closer to "
        "waypoint 1 in 5 s; still stalled at the end"
    )
    assert "stalled: yes" in result.stdout


def test_nominal_only_collision_exits_1_and_no_plots_skips_pngs(tmp_path: Path) -> None:
    scenario = tmp_path / "short.toml"
    scenario.write_text(SHORT.format(duration=20.0))
    out = tmp_path / "nominal"
    result = hnbf(
        "simulate", str(scenario), "--out", str(out), "--nominal-only", "--no-plots", cwd=tmp_path
    )
    assert result.returncode == 1, result.stderr
    summary = check_outputs(out, plots=False)
    assert summary["collided"] is True
    assert "COLLISION" in result.stdout


def test_default_output_directory_is_out_slash_name(tmp_path: Path) -> None:
    scenario = tmp_path / "tiny.toml"
    scenario.write_text(SHORT.format(duration=0.3))
    result = hnbf("simulate", str(scenario), "--no-plots", cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    check_outputs(tmp_path / "out" / "tiny", plots=False)


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        (SHORT.format(duration=1.0).replace("radius = 0.15", "radius = -1"), "obstacles[0].radius"),
        (SHORT.format(duration=1.0) + "\n[extra]\nx = 1\n", "extra"),
        (SHORT.format(duration="nan"), "sim.duration"),
        ("[robot\n", "not valid TOML"),
    ],
)
def test_bad_scenario_exits_2_with_a_message_and_no_traceback(
    tmp_path: Path, text: str, needle: str
) -> None:
    scenario = tmp_path / "broken.toml"
    scenario.write_text(text)
    result = hnbf("simulate", str(scenario), "--out", str(tmp_path / "o"), cwd=tmp_path)
    assert result.returncode == 2
    assert "Traceback" not in result.stderr
    assert "broken.toml" in result.stderr
    assert needle in result.stderr
    assert not (tmp_path / "o").exists()


def test_missing_file_and_usage_errors_exit_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["simulate", str(tmp_path / "absent.toml")]) == EXIT_BAD_INPUT
    assert "absent.toml" in capsys.readouterr().err
    assert main([]) == EXIT_BAD_INPUT
    with pytest.raises(SystemExit) as info:
        main(["simulate"])  # argparse: the scenario argument is required
    assert info.value.code == 2
    with pytest.raises(SystemExit) as info:
        main(["no-such-command"])
    assert info.value.code == 2


def test_help_lists_every_subcommand(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as info:
        main(["--help"])
    assert info.value.code == 0
    text = capsys.readouterr().out
    assert "demo" in text
    assert "simulate" in text


def test_a_subcommand_is_one_function(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    def add_echo_command(subparsers: object) -> None:
        parser = subparsers.add_parser("echo", help="print a word")  # type: ignore[attr-defined]
        parser.add_argument("word")
        parser.set_defaults(func=lambda args: print(args.word) or 0)

    monkeypatch.setattr("hnbf.apps.cli.SUBCOMMANDS", [*SUBCOMMANDS, add_echo_command])
    assert main(["echo", "hello"]) == 0
    assert capsys.readouterr().out.strip() == "hello"
    assert "echo" in build_parser().format_help()


class _Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_progress_bar_only_on_a_terminal_and_only_for_slow_runs(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    from hnbf.apps.cli import _Progress

    monkeypatch.setattr(sys, "stderr", io.StringIO())  # not a TTY: never a bar
    quiet = _Progress("run", delay=0.0)
    quiet(1.0, 10.0)
    assert quiet.bar is None

    terminal = _Terminal()
    monkeypatch.setattr(sys, "stderr", terminal)
    fast = _Progress("run", delay=3600.0)  # a run shorter than the delay: no bar
    fast(1.0, 10.0)
    assert fast.bar is None
    slow = _Progress("run", delay=0.0)
    slow(2.5, 10.0)
    assert slow.bar is not None
    assert slow.bar.n == pytest.approx(2.5)
    slow.close()
    assert slow.bar is None
    assert "run" in terminal.getvalue()


def test_simulate_writes_the_figures_in_the_format_and_dpi_asked(tmp_path: Path) -> None:
    scenario = tmp_path / "short.toml"
    scenario.write_text(SHORT.format(duration=2.0))
    out = tmp_path / "svg"
    result = hnbf("simulate", str(scenario), "--out", str(out), "--format", "svg", cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    for name in ("trajectory.svg", "barrier.svg"):
        assert b"<svg" in (out / name).read_bytes()[:400]
        assert f"wrote {out / name}" in result.stdout
    assert not (out / "trajectory.png").exists()

    import matplotlib.image

    sizes = []
    for dpi in ("60", "180"):
        target = tmp_path / f"dpi{dpi}"
        run = hnbf("simulate", str(scenario), "--out", str(target), "--dpi", dpi, cwd=tmp_path)
        assert run.returncode == 0, run.stderr
        sizes.append(matplotlib.image.imread(target / "trajectory.png").shape[0])
    assert sizes[1] == pytest.approx(3 * sizes[0], rel=0.02)


def test_simulate_animate_writes_a_gif_with_the_frames_asked(tmp_path: Path) -> None:
    from PIL import Image

    scenario = tmp_path / "short.toml"
    scenario.write_text(SHORT.format(duration=3.0))
    out = tmp_path / "anim"
    result = hnbf(
        "simulate",
        str(scenario),
        "--out",
        str(out),
        "--no-plots",
        "--animate",
        "--frames",
        "8",
        cwd=tmp_path,
    )
    assert result.returncode == 0, result.stderr
    with Image.open(out / "animation.gif") as gif:
        assert gif.n_frames == 8
    # a relative FILE lands in the output directory
    named = hnbf(
        "simulate",
        str(scenario),
        "--out",
        str(out),
        "--no-plots",
        "--animate",
        "run.gif",
        "--frames",
        "2",
        cwd=tmp_path,
    )
    assert named.returncode == 0, named.stderr
    assert (out / "run.gif").stat().st_size > 1000


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["--format", "jpg"], "invalid choice: 'jpg'"),
        (["--dpi", "0"], "got 0, expected a positive finite number"),
        (["--dpi", "inf"], "expected a positive finite number"),
        (["--frames", "0"], "got 0, expected a positive integer"),
    ],
)
def test_bad_figure_options_exit_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], args: list[str], needle: str
) -> None:
    with pytest.raises(SystemExit) as info:
        main(["simulate", str(PAPER), *args])
    assert info.value.code == 2
    assert needle in capsys.readouterr().err


def test_an_mp4_without_ffmpeg_is_bad_input(tmp_path: Path) -> None:
    from matplotlib import animation

    if animation.writers.is_available("ffmpeg"):
        pytest.skip("ffmpeg is installed: the MP4 is written")
    scenario = tmp_path / "short.toml"
    scenario.write_text(SHORT.format(duration=0.5))
    result = hnbf(
        "simulate",
        str(scenario),
        "--out",
        str(tmp_path / "o"),
        "--no-plots",
        "--animate",
        "run.mp4",
        cwd=tmp_path,
    )
    assert result.returncode == 2
    assert "an MP4 needs ffmpeg, which is not installed" in result.stderr
    assert "Traceback" not in result.stderr


def _short_fleet(tmp_path: Path, name: str, tables: dict[str, object], duration: float) -> Path:
    from hnbf.apps.sim.multi_scenario import MultiScenario, to_toml

    scenario = MultiScenario.from_dict(tables, source=name).with_duration(duration)
    path = tmp_path / f"{name}.toml"
    path.write_text(to_toml(scenario.to_dict()), encoding="utf-8")
    return path


def test_simulate_a_multi_robot_file(tmp_path: Path) -> None:
    pytest.importorskip("hnbf.robots.multi_robot")
    from hnbf.apps.sim.multi import MULTI_CSV_COLUMNS, MULTI_ROBOT_KEYS, MULTI_TOTAL_KEYS
    from hnbf.apps.sim.multi_scenario import swap_scenario

    scenario = _short_fleet(tmp_path, "swap4", swap_scenario(4), 4.0)
    out = tmp_path / "swap"
    result = hnbf(
        "simulate", str(scenario), "--out", str(out), "--animate", "--frames", "4", cwd=tmp_path
    )
    assert result.returncode == 0, result.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert tuple(summary["total"]) == MULTI_TOTAL_KEYS
    assert [tuple(r) for r in summary["per_robot"]] == [MULTI_ROBOT_KEYS] * 4
    assert summary["total"]["collisions_obstacle"] == summary["total"]["collisions_robot"] == 0
    lines = (out / "trajectory.csv").read_text().splitlines()
    assert lines[0].split(",") == list(MULTI_CSV_COLUMNS)
    assert len(lines) == 1 + 4 * summary["total"]["steps"]
    for name in ("trajectory.png", "barrier.png", "animation.gif"):
        assert (out / name).stat().st_size > 5000, name
    assert "swap4 (4 robots, centralized)" in result.stdout
    assert "collisions: 0 with obstacles, 0 between robots" in result.stdout


def test_a_multi_robot_deadlock_is_printed_and_keeps_exit_status_0(tmp_path: Path) -> None:
    pytest.importorskip("hnbf.robots.multi_robot")
    from hnbf.apps.sim.multi_scenario import corridor_swap_scenario

    scenario = _short_fleet(tmp_path, "narrow", corridor_swap_scenario(width=0.7), 25.0)
    out = tmp_path / "narrow"
    result = hnbf("simulate", str(scenario), "--out", str(out), "--no-plots", cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    assert "DEADLOCK" in result.stdout
    assert result.stdout.count("STALLED robot") == 2
    total = json.loads((out / "summary.json").read_text())["total"]
    assert (total["deadlock"], total["stalled_at_end"]) == (True, 2)


def test_multi_robot_errors_exit_2(tmp_path: Path) -> None:
    pytest.importorskip("hnbf.robots.multi_robot")
    from hnbf.apps.sim.multi_scenario import swap_scenario

    scenario = _short_fleet(tmp_path, "swap2", swap_scenario(2), 1.0)
    result = hnbf("simulate", str(scenario), "--nominal-only", cwd=tmp_path)
    assert result.returncode == 2
    assert "got --nominal-only for a multi-robot file" in result.stderr
    broken = tmp_path / "broken.toml"
    broken.write_text(scenario.read_text().replace("start = [1.5", 'start = ["x"', 1))
    result = hnbf("simulate", str(broken), cwd=tmp_path)
    assert result.returncode == 2
    assert "broken.toml: robots[0].start: got 'x' (str), expected a number" in result.stderr
    assert "Traceback" not in result.stderr


def test_a_fleet_prints_one_line_for_the_robots_that_got_going_again() -> None:
    """16 stalls that ended: one summary line; -v lists each; a stall at the end always."""
    from types import SimpleNamespace
    from typing import Any

    from hnbf.apps.cli import _describe_fleet

    total = {
        "robots": 3, "mode": "centralized", "final_time": 10.0, "steps": 1000,
        "filter_time_us": {"median": None}, "min_pairwise_distance": 0.3, "min_h": 0.01,
        "collisions_obstacle": 0, "collisions_robot": 0, "waypoints_reached": 2,
        "waypoints_total": 3, "stalled": 3, "stalled_at_end": 1, "deadlock": False,
        "relaxed_steps": 0, "recovering_steps": 0,
    }  # fmt: skip
    per_robot = [
        {"robot": k, "collision_time": None, "collided_with": [], "stalled": True,
         "stall_position": [0.1 * k, 0.0], "stall_time": 2.0 + k, "stalled_at_end": k == 2}
        for k in range(3)
    ]  # fmt: skip
    fake: Any = SimpleNamespace(
        summary=lambda: {"total": total, "per_robot": per_robot},
        scenario=SimpleNamespace(name="fake"),
        wall_time=1.0,
    )
    quiet = _describe_fleet(fake).splitlines()
    assert [line for line in quiet if "STALLED" in line] == [
        "  STALLED robot 2 at t = 4.00 s at (x, y) = (0.200, 0.000) m; still stalled at the end",
        "  STALLED and got going again: 2 robots (0–1) (stalls from t = 2.00 to 3.00 s; -v lists "
        "each)",
    ]
    loud = _describe_fleet(fake, verbose=True)
    assert loud.count("STALLED robot") == 3
    assert "got going again: " not in loud
