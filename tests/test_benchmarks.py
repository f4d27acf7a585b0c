"""Smoke test of the aggregate benchmark runner (quick mode): files, tables, plot, CLI.

Quick mode takes a handful of samples per case, enough to run every code path; the tests
check the structure of the report, never a time.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

from hnbf import cli
from hnbf.cli import EXIT_BAD_INPUT, main

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def report(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, list[Path]]:
    benchmarks: Any = cli._benchmarks_module()
    out = tmp_path_factory.mktemp("bench")
    return out, benchmarks.run_all(out, quick=True)


def test_run_all_writes_the_report_the_plot_and_every_benchmark(
    report: tuple[Path, list[Path]],
) -> None:
    out, written = report
    names = [path.name for path in written]
    assert names[:2] == ["report.md", "bench.png"]
    for name in ("backends", "lidar", "eps"):
        assert f"{name}.json" in names
        assert f"{name}.md" in names
    assert all(path.parent == out and path.stat().st_size > 0 for path in written)
    import matplotlib.image

    image = matplotlib.image.imread(out / "bench.png")
    assert image.shape[1] > 2 * image.shape[0]  # three panels side by side


def test_the_report_has_three_tables_with_ratios_to_the_same_run_baseline(
    report: tuple[Path, list[Path]],
) -> None:
    out, _ = report
    text = (out / "report.md").read_text()
    assert "CPU: " in text
    assert "Quick mode" in text
    for title in (
        "QP backends against rows",
        "LIDAR step against beams",
        "LIDAR step and almost-active set against ε",
    ):
        assert f"\n## {title}\n" in text
    assert text.count("× cvxopt") >= 3
    eps = json.loads((out / "eps.json").read_text())
    assert {entry["eps"] for entry in eps} == {0.05, 0.2, 1.0}
    for value in (0.05, 0.2, 1.0):
        rows = {e["pipeline"]: e for e in eps if e["eps"] == value}
        assert set(rows) == {"auto", "cvxopt"}
        assert rows["cvxopt"]["ratio_to_cvxopt"] == pytest.approx(1.0)
        assert rows["auto"]["ratio_to_cvxopt"] == pytest.approx(
            rows["cvxopt"]["median_us"] / rows["auto"]["median_us"]
        )
        assert rows["auto"]["p99_us"] >= rows["auto"]["median_us"]
        # Both pipelines see the same scans and the same I_ε.
        assert rows["auto"]["active_median"] == rows["cvxopt"]["active_median"]
    active = [e["active_median"] for e in eps if e["pipeline"] == "auto"]
    assert active == sorted(active)  # a larger ε never shrinks I_ε
    lidar = json.loads((out / "lidar.json").read_text())
    assert {entry["beams"] for entry in lidar} == {90, 360, 720, 1440}
    backends = json.loads((out / "backends.json").read_text())
    assert any(entry["backend"] == "cvxopt" for entry in backends)


def test_hnbf_bench_runs_from_the_source_checkout(tmp_path: Path) -> None:
    out = tmp_path / "bench"
    result = subprocess.run(
        [sys.executable, "-m", "hnbf", "bench", "--quick", "--out", str(out)],
        capture_output=True,
        text=True,
        cwd=tmp_path,  # not the checkout: the package must be found next to src/
        env={**os.environ, "MPLBACKEND": "Agg"},
        timeout=600,
    )
    assert result.returncode == 0, result.stderr
    assert "# hnbf benchmarks" in result.stdout
    assert (out / "report.md").exists()
    assert (out / "bench.png").exists()


def test_hnbf_bench_outside_a_source_checkout_fails_with_a_clear_message(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    installed = tmp_path / "site-packages" / "hnbf" / "cli.py"
    monkeypatch.setattr(cli, "__file__", str(installed))
    assert main(["bench", "--quick", "--out", str(tmp_path / "o")]) == EXIT_BAD_INPUT
    message = capsys.readouterr().err
    assert "source checkout" in message
    assert "benchmarks/" in message
    assert not (tmp_path / "o").exists()


def test_python_dash_m_benchmarks_is_the_same_runner() -> None:
    package = cli._benchmarks_module()  # puts the checkout on sys.path
    from benchmarks import __main__ as entry

    assert entry.run_all is package.run_all
