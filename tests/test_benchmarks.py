"""Smoke test of the aggregate benchmark runner (quick mode): files, tables, plot, CLI.

Quick mode takes a handful of samples per case, enough to run every code path; the tests
check the structure of the report, never a time.
"""

from __future__ import annotations

import importlib
import json
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

import real_scans
from hnbf.apps import cli
from hnbf.apps.cli import EXIT_BAD_INPUT, main

ROOT = Path(__file__).resolve().parents[1]


def needs_benchmark_solvers() -> None:
    """Skip unless the solvers the benchmarks time are installed: DAQP and quadprog (the
    ``fast`` extra: the floor and the reference) and CVXOPT (the ``cvxopt`` extra: the paper's
    solver, the baseline). ``make test`` installs both through ``dev``."""
    for name, extra in (("daqp", "fast"), ("quadprog", "fast"), ("cvxopt", "cvxopt")):
        pytest.importorskip(name, reason=f"the benchmarks time {name} (the {extra} extra)")


@pytest.fixture(scope="module")
def report(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, list[Path]]:
    needs_benchmark_solvers()
    benchmarks: Any = cli._benchmarks_module()
    out = tmp_path_factory.mktemp("bench")
    return out, benchmarks.run_all(out, quick=True)


def test_run_all_writes_the_report_the_plot_and_every_benchmark(
    report: tuple[Path, list[Path]],
) -> None:
    out, written = report
    names = [path.name for path in written]
    assert names[:2] == ["report.md", "bench.png"]
    for name in ("backends", "lidar", "eps", "filter", "peers"):
        assert f"{name}.json" in names
        assert f"{name}.md" in names
    assert all(path.parent == out and path.stat().st_size > 0 for path in written)
    import matplotlib.image

    image = matplotlib.image.imread(out / "bench.png")
    height, width = image.shape[:2]
    assert 1.8 * height < width < 2.4 * height  # five panels in a 2 × 3 grid, each landscape


def test_the_report_has_four_tables_with_ratios_to_the_same_run_baseline(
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
        "Safety filter end to end",
        "hnbf against a hand-written floor and cbfpy",
    ):
        assert f"\n## {title}\n" in text
    assert text.count("× cvxopt") >= 4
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
    filtered = json.loads((out / "filter.json").read_text())
    assert len({entry["case"] for entry in filtered}) == 4


@pytest.fixture(scope="module")
def bench_peers() -> Any:
    needs_benchmark_solvers()
    cli._benchmarks_module()  # puts the checkout on sys.path
    return importlib.import_module("benchmarks.bench_peers")


def test_the_peers_benchmark_checks_every_answer_and_skips_a_missing_peer(
    report: tuple[Path, list[Path]], bench_peers: Any
) -> None:
    from benchmarks import QUICK

    out, _ = report
    results = json.loads((out / "peers.json").read_text())
    points = QUICK["peers"]["points"]
    expected = [
        *(("LIDAR binding", k) for k in points),
        *(("LIDAR not binding", k) for k in points),
        ("LaserScan 360", 360),
        ("disks", 3),
        ("disks", 12),
        ("6 robots", 15),
    ]
    assert [(e["problem"], e["size"]) for e in results] == expected
    reason = bench_peers.cbfpy_reason()
    for entry in results:
        # hnbf and the floor gave the exact answer everywhere, so both were timed.
        assert entry["hnbf_status"] == "ok"
        assert entry["hnbf_error"] <= bench_peers.EXACT_TOLERANCE
        assert 0.0 < entry["hnbf_median_us"] <= entry["hnbf_p99_us"]
        assert entry["met"].split(" ")[0] in ("met", "not")
        if entry["problem"] == "LaserScan 360":
            assert entry["floor_status"] == entry["cbfpy_status"] == "not applicable"
            assert entry["over_binding_step"] == pytest.approx(
                entry["hnbf_median_us"] / results[points.index(360)]["hnbf_median_us"]
            )
            assert entry["with_ranges_median_us"] > 0.0  # the next scan of a sweep, beside it
            continue
        assert entry["floor_status"] == "ok"
        assert entry["floor_error"] <= bench_peers.EXACT_TOLERANCE
        assert entry["hnbf_over_floor"] == pytest.approx(
            entry["hnbf_median_us"] / entry["floor_median_us"]
        )
        if reason is None:  # cbfpy + elastiqp installed (the peers extra)
            assert entry["cbfpy_status"] == "ok"
            assert entry["cbfpy_error"] <= bench_peers.CBFPY_TOLERANCE
        else:  # skipped cleanly, with the reason in the table
            assert entry["cbfpy_status"] == reason
            assert entry["cbfpy_median_us"] is None
            assert entry["hnbf_over_cbfpy"] is None
    binding = {e["binding_share"] for e in results if e["problem"] == "LIDAR binding"}
    assert min(binding) > 0.5
    assert {e["binding_share"] for e in results if e["problem"] == "LIDAR not binding"} == {0.0}
    table = (out / "peers.md").read_text()
    assert table.count("\n| ") == 1 + len(results)
    if reason is not None:
        assert "not installed" in table


def test_the_peers_benchmark_reports_a_wrong_answer_and_does_not_time_it(
    bench_peers: Any,
) -> None:
    import numpy as np

    case = bench_peers.disk_case(np.random.default_rng(0), 3, 3)
    wrong = {**case.solvers, "cbfpy": lambda x, u_nom: case.solvers["floor"](x, u_nom) + 1e-9}
    entry = bench_peers.time_case(bench_peers.Case(**{**vars(case), "solvers": wrong}), 1)
    assert entry["cbfpy_status"] == "ok"  # within cbfpy's tolerance, 1e-6
    wrong["floor"] = wrong.pop("cbfpy")  # the same answer is wrong for an exact solver
    wrong["cbfpy"] = "not installed (test)"
    entry = bench_peers.time_case(bench_peers.Case(**{**vars(case), "solvers": wrong}), 1)
    assert entry["floor_status"] == "wrong on 3/3 states"
    assert entry["floor_median_us"] is None
    assert entry["hnbf_over_floor"] is None
    assert entry["met"].startswith("–")
    assert "**wrong on 3/3 states**" in bench_peers.markdown_table([entry])


def test_the_peers_benchmark_says_why_cbfpy_is_skipped(
    bench_peers: Any, monkeypatch: pytest.MonkeyPatch
) -> None:
    import importlib.util

    monkeypatch.setattr(importlib.util, "find_spec", lambda name: None)
    reason = bench_peers.cbfpy_reason()
    assert reason.startswith("not installed (cbfpy missing")
    assert bench_peers._peer(lambda: pytest.fail("cbfpy set up although missing")) == reason


FILTER_KEYS = {
    "case",
    "backend",
    "median_us",
    "p99_us",
    "ratio_to_cvxopt",
    "rows_median",
    "changed_share",
    "samples",
    "dropped",
}


@pytest.fixture(scope="module")
def bench_filter() -> Any:
    cli._benchmarks_module()  # puts the checkout on sys.path
    return importlib.import_module("benchmarks.bench_filter")


@pytest.fixture(scope="module")
def filter_results(bench_filter: Any) -> list[dict[str, Any]]:
    from benchmarks import QUICK

    results: list[dict[str, Any]] = bench_filter.run(**QUICK["filter"])
    return results


def test_the_filter_benchmark_times_every_case_on_every_backend(
    bench_filter: Any, filter_results: list[dict[str, Any]]
) -> None:
    from benchmarks import QUICK

    from hnbf import backends

    installed = backends.available()
    expected = ["auto", *(name for name in ("dense", "daqp", "quadprog") if name in installed)]
    if "cvxopt" in installed:
        expected.append("cvxopt")
    assert bench_filter.backend_names() == expected
    assert [(e["case"], e["backend"]) for e in filter_results] == [
        (case, name) for case in bench_filter.CASES for name in expected
    ]
    sizes = QUICK["filter"]
    for entry in filter_results:
        assert set(entry) >= FILTER_KEYS
        assert 0.0 < entry["median_us"] <= entry["p99_us"]
        assert 0.0 <= entry["changed_share"] <= 1.0
        assert entry["states"] + entry["dropped"] == sizes["states"]
        assert entry["states"] >= 1
        repeats = sizes["cvxopt_repeats" if entry["backend"] == "cvxopt" else "repeats"]
        assert entry["samples"] == entry["states"] * repeats
    for case in bench_filter.CASES:
        rows = [e for e in filter_results if e["case"] == case]
        # Every backend sees the same states and so the same almost-active sets.
        assert len({(e["rows_median"], e["states"], e["dropped"]) for e in rows}) == 1
        if "cvxopt" in installed:
            reference = next(e for e in rows if e["backend"] == "cvxopt")
            assert reference["ratio_to_cvxopt"] == pytest.approx(1.0)
            for entry in rows:
                assert entry["ratio_to_cvxopt"] == pytest.approx(
                    reference["median_us"] / entry["median_us"]
                )
        else:
            assert all(entry["ratio_to_cvxopt"] is None for entry in rows)
    for index in (0, 1, 3):  # pure conjunctions: the minimising piece is always a row
        case = bench_filter.CASES[index]
        assert all(e["rows_median"] >= 1 for e in filter_results if e["case"] == case)
    # "auto" for two inputs (the first three cases) is the compiled planar method with numba;
    # else DAQP on the raw arrays when installed, else dense for two and three inputs.
    from hnbf import _jit

    solvers = [e["solver"] for e in filter_results if e["backend"] == "auto"]
    other = "daqp" if "daqp" in installed else "dense"
    assert solvers == ["planar" if _jit.enabled() else other] * 3 + [other]


def test_the_filter_benchmark_states_are_safe_and_often_have_many_rows(bench_filter: Any) -> None:
    cases = bench_filter.make_cases(12, seed=3)
    assert [case.name for case in cases] == list(bench_filter.CASES)
    for case in cases:
        assert len(case.samples) == 12
        assert all(case.barrier.value(x) >= 0.0 for x, _ in case.samples)
    import hnbf

    # The general m = 3 path: more than two rows are almost active on most states.
    balls = cases[3]
    safety = hnbf.SafetyFilter(balls.system, balls.barrier, backend="dense", **balls.options)
    rows = [len(safety.filter(x, u_nom).active) for x, u_nom in balls.samples]
    assert sorted(rows)[len(rows) // 2] >= 3


def test_the_filter_benchmark_writes_its_table(bench_filter: Any, tmp_path: Path) -> None:
    results = bench_filter.run(tmp_path, states=2, repeats=1, cvxopt_repeats=1)
    assert json.loads((tmp_path / "filter.json").read_text()) == results
    table = (tmp_path / "filter.md").read_text()
    assert table.count("\n| ") == 1 + len(results)  # the header row, then one per result
    assert "lane & (speed \\| zone)" in table  # the pipe is escaped inside the cell


def test_hnbf_bench_runs_from_the_source_checkout(tmp_path: Path) -> None:
    needs_benchmark_solvers()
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


def test_the_ros_benchmark_checks_its_answers_and_reports_free_and_binding_rows(
    report: tuple[Path, list[Path]],
) -> None:
    pytest.importorskip("rosbags", reason="the replay row writes a bag with rosbags")
    out, _ = report
    assert "\n## ROS message to command\n" in (out / "report.md").read_text()
    results = json.loads((out / "ros.json").read_text())
    rows = [(e["row"], e["case"]) for e in results]
    for case in ("free", "binding"):
        for row in ("message", "fresh scan", "node core", "replay"):
            assert (row, case) in rows
    bench_ros = importlib.import_module("benchmarks.bench_ros")
    real = [row for row, case in rows if case == bench_ros.REAL_CASE]
    if real_scans.shared_data_dir() is None:
        assert real == []  # the recorded scans are absent: the real-scan rows are skipped
    else:
        assert real == [
            "node core",
            "node core + odometry, velocities=none",
            "node core + odometry, velocities=estimated",
        ]
        for entry in results:
            if entry["case"] == bench_ros.REAL_CASE:  # the share of scans the filter changed
                assert 0.0 <= entry["changed_share"] <= 1.0
    for entry in results:
        if entry["row"] == "replay":  # hnbf replay's records keep a small part of the steps
            assert 0.0 < entry["records_kb_per_step"] < entry["retained_kb_per_step"] / 5
            # Reading and decoding alone, beside the row: a part of every replay step.
            assert entry["read_ratio"] == pytest.approx(
                entry["read_median_us"] / entry["floor_median_us"]
            )
            assert entry["read_median_us"] > 0.0
            # A replay that keeps every step, beside the row (hnbf replay keeps records).
            assert entry["kept_ratio"] == pytest.approx(
                entry["kept_median_us"] / entry["floor_median_us"]
            )
            # The same scans from ROS 2 bags (their commands checked against the ROS 1 bag's).
            for storage in bench_ros.ROS2_STORAGES:
                assert entry[f"ros2_{storage}_ratio"] == pytest.approx(
                    entry[f"ros2_{storage}_median_us"] / entry["floor_median_us"]
                )
        assert entry["status"] == "ok", entry
        assert entry["ratio"] == pytest.approx(entry["hnbf_median_us"] / entry["floor_median_us"])
        assert entry["met"] in ("met", "not met", "–")
