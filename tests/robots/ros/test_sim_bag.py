"""``hnbf simulate --write-bag`` → ``hnbf replay``, and ``hnbf replay`` without matplotlib."""

from __future__ import annotations

import csv
import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from hnbf.apps.cli import EXIT_BAD_INPUT, EXIT_OK, main

pytest.importorskip("rosbags.rosbag1", reason="rosbags not installed (the ros extra)")

ROOT = Path(__file__).resolve().parents[3]
DURATION = 12.0


@pytest.fixture(scope="module")
def simulated(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    """The paper scenario for 12 s (61 scans), with its bag: (output folder, bag)."""
    folder = tmp_path_factory.mktemp("sim_bag")
    text = (ROOT / "examples" / "scenarios" / "paper.toml").read_text(encoding="utf-8")
    scenario = folder / "paper_short.toml"
    scenario.write_text(text.replace("duration = 90.0", f"duration = {DURATION}"), "utf-8")
    bag = folder / "paper_short.bag"
    status = main(
        ["simulate", str(scenario), "--out", str(folder / "sim"), "--no-plots",
         "--write-bag", str(bag)]
    )  # fmt: skip
    assert status == EXIT_OK
    return folder, bag


def _rows(path: Path) -> list[dict[str, str]]:
    with path.open(encoding="utf-8") as handle:
        return list(csv.DictReader(handle))


def test_simulate_bag_replay_gives_every_scan_and_sane_commands(
    simulated: tuple[Path, Path],
) -> None:
    from hnbf.apps.replay import replay_bag

    folder, bag = simulated
    sim = json.loads((folder / "sim" / "summary.json").read_text(encoding="utf-8"))
    trajectory = _rows(folder / "sim" / "trajectory.csv")
    result = replay_bag(bag, scan_topic="/scan", odom_topic="/odom", cmd_topic="/cmd_vel")
    summary = result.summary()
    assert summary["scans"] == math.floor(DURATION / 0.2 + 1e-9) + 1 == 61  # one per 0.2 s
    statuses = summary["statuses"]
    assert statuses["optimal"] + statuses["unconstrained"] + statuses["relaxed"] == 61
    # The replayed h at each scan is the simulator's at that step (float32 ranges in a bag).
    times = np.array([float(row["time"]) for row in trajectory])
    for step in result.steps:
        j = int(np.argmin(np.abs(times - step.time)))
        row = trajectory[j]
        assert abs(times[j] - step.time) < 1e-6
        c = step.command
        assert c.v_nominal == pytest.approx(float(row["v_nom"]), rel=1e-8, abs=1e-12)
        assert c.omega_nominal == pytest.approx(float(row["omega_nom"]), rel=1e-8, abs=1e-12)
        assert c.h == pytest.approx(float(row["h"]), rel=1e-4, abs=1e-6)
        assert math.isfinite(c.v)
        assert math.isfinite(c.omega)
        assert abs(c.v) <= 0.22 + 1e-9
        assert abs(c.omega) <= 2.84 + 1e-9
    assert summary["min_h"] == pytest.approx(sim["min_h"], rel=1e-4)
    assert summary["min_h"] > 0.0
    assert summary["modified"] > 0  # the filter acts in the paper scenario


def test_the_cli_replays_the_simulated_bag(
    simulated: tuple[Path, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    _, bag = simulated
    out = tmp_path / "replay"
    status = main(
        ["replay", str(bag), "--odom-topic", "/odom", "--cmd-topic", "/cmd_vel",
         "--out", str(out), "--no-plots"]
    )  # fmt: skip
    assert status == EXIT_OK
    assert "61 scans" in capsys.readouterr().out
    assert len(_rows(out / "replay.csv")) == 61


def test_write_bag_refuses_an_existing_file_before_the_run(
    simulated: tuple[Path, Path], capsys: pytest.CaptureFixture[str]
) -> None:
    folder, bag = simulated
    status = main(["simulate", str(folder / "paper_short.toml"), "--write-bag", str(bag)])
    assert status == EXIT_BAD_INPUT
    assert "expected a path that does not exist yet" in capsys.readouterr().err


def test_replay_without_matplotlib_writes_the_csv_and_warns(
    simulated: tuple[Path, Path], tmp_path: Path
) -> None:
    """matplotlib unimportable in a child process (``sys.modules['matplotlib'] = None``, as
    where the plot extra is not installed): summary and CSV, a warning naming the extra,
    exit status 0, no traceback."""
    _, bag = simulated
    out = tmp_path / "replay"
    code = (
        "import sys; sys.modules['matplotlib'] = None\n"
        "from hnbf.apps.cli import main\n"
        "sys.exit(main(sys.argv[1:]))\n"
    )
    env = dict(os.environ)
    env.pop("MPLBACKEND", None)
    run = subprocess.run(
        [sys.executable, "-c", code, "replay", str(bag), "--out", str(out)],
        capture_output=True, text=True, timeout=120.0, env=env,
    )  # fmt: skip
    print(f"\nexit status {run.returncode}; stderr: {run.stderr.strip()}")
    assert run.returncode == EXIT_OK, run.stdout + run.stderr
    assert "Traceback" not in run.stderr
    assert "matplotlib" in run.stderr
    assert 'pip install -e ".[plot]"' in run.stderr
    assert (out / "summary.json").is_file()
    assert len(_rows(out / "replay.csv")) == 61
    assert not (out / "h.png").exists()


def test_the_figures_mark_the_minimum_zoom_and_use_mathtext(simulated: tuple[Path, Path]) -> None:
    pytest.importorskip("matplotlib", reason="the replay plots need matplotlib")
    from hnbf.apps.replay import replay_bag

    result = replay_bag(simulated[1], odom_topic="/odom", cmd_topic="/cmd_vel")
    worst = result.min_h_step()
    assert worst is not None
    axes = result.h_figure().axes[0]
    assert axes.get_ylabel().startswith(r"$h = \min_i \|q_i\|^2 - d^2$")
    labels = axes.get_legend_handles_labels()[1]
    assert f"minimum $h$ = {worst.command.h:.3g} m² at t = {worst.time:.2f} s" in labels
    figure = result.scan_figure()
    polar = figure.axes[0]
    labels = [t.get_text() for t in figure.legends[0].get_texts()]
    assert r"almost active $I_\varepsilon$" in labels
    assert any(label.startswith("closest to $p$: ") for label in labels)
    texts = [t.get_text() for t in polar.texts]
    assert "range [m]" in texts
    assert "forward" in texts
    assert polar.get_theta_offset() == pytest.approx(math.pi / 2)  # forward up
    assert polar.get_rmax() < 1.5  # zoomed on the closest approach, not the 3.5 m range
