"""hnbf's benchmarks, run together by ``python -m benchmarks`` or ``hnbf bench``.

Four benchmarks, each a module with ``run(out_dir=None, ...) -> list[dict]``:

* :mod:`benchmarks.bench_backends`: every QP backend on QP (14) against the row count;
* :mod:`benchmarks.bench_lidar`: a full LIDAR filter step against 90–1440 beams;
* :mod:`benchmarks.bench_eps`: the LIDAR step time and |I_ε| against ε on realistic scans;
* :mod:`benchmarks.bench_filter`: the generic ``SafetyFilter.filter`` end to end on four
  control-affine setups (single integrators, the NID unicycle, a Boolean composition).

Each measures cvxopt (the paper's solver) in the same run and reports every time as a
median and a 99th percentile together with its ratio to that baseline. :func:`run_all`
runs all four in one process and writes ``report.md`` (the tables, the CPU model, the
versions), ``bench.png`` (one panel each, in a 2 × 2 grid) and each benchmark's own JSON
and markdown.
"""

from __future__ import annotations

import logging
import platform
import time
from pathlib import Path
from typing import Any

__all__ = ["QUICK", "run_all"]

logger = logging.getLogger(__name__)

QUICK: dict[str, dict[str, Any]] = {
    "backends": {"rows": (1, 16, 360), "instances": 2, "repeats": 2},
    "lidar": {"scene_count": 3, "repeats": 2, "cvxopt_repeats": 1},
    "eps": {"eps": (0.05, 0.2, 1.0), "scans": 6, "repeats": 2, "cvxopt_repeats": 1},
    "filter": {"states": 4, "repeats": 2, "cvxopt_repeats": 1},
}
"""Sample sizes of ``--quick``: enough to exercise every code path, too few for numbers."""


def _versions() -> str:
    import numpy
    import qpsolvers

    return (
        f"Python {platform.python_version()}, NumPy {numpy.__version__}, "
        f"qpsolvers {qpsolvers.__version__}"
    )


def run_all(out_dir: Path, *, quick: bool = False) -> list[Path]:
    """Run every benchmark and write the report into ``out_dir``.

    Args:
        out_dir: output folder (created).
        quick: use the sample sizes of :data:`QUICK` (a smoke test).

    Returns:
        The written paths, ``report.md`` first, then ``bench.png`` and the per-benchmark
        JSON and markdown files.
    """
    from benchmarks import bench_backends, bench_eps, bench_filter, bench_lidar

    out_dir.mkdir(parents=True, exist_ok=True)
    modules = {
        "backends": bench_backends,
        "lidar": bench_lidar,
        "eps": bench_eps,
        "filter": bench_filter,
    }
    sizes = QUICK if quick else {name: {} for name in modules}
    timings: dict[str, float] = {}
    results: dict[str, list[dict[str, Any]]] = {}
    for name, module in modules.items():
        logger.info("running the %s benchmark", name)
        started = time.perf_counter()
        results[name] = module.run(out_dir, **sizes[name])
        timings[name] = time.perf_counter() - started
    report = out_dir / "report.md"
    report.write_text(_report(results, timings, quick, modules), encoding="utf-8")
    plot = out_dir / "bench.png"
    _plot(results, plot)
    written = [report, plot]
    written += [out_dir / f"{name}.{ext}" for name in modules for ext in ("json", "md")]
    return written


def _report(
    results: dict[str, list[dict[str, Any]]],
    timings: dict[str, float],
    quick: bool,
    modules: dict[str, Any],
) -> str:
    from benchmarks import common

    lines = [
        "# hnbf benchmarks",
        "",
        f"CPU: {common.cpu_model()}; {_versions()}.",
        "Every time is a median (and a 99th percentile) over the stated samples; every ratio "
        "(× cvxopt) divides cvxopt's median, measured in this same run, by the row's median.",
    ]
    if quick:
        lines += ["", "**Quick mode: too few samples for the numbers to mean anything.**"]
    sections = (
        ("QP backends against rows", "backends"),
        ("LIDAR step against beams", "lidar"),
        ("LIDAR step and almost-active set against ε", "eps"),
        ("Safety filter end to end", "filter"),
    )
    for title, key in sections:
        lines += [
            "",
            f"## {title}",
            "",
            f"({timings[key]:.0f} s)",
            "",
            modules[key].markdown_table(results[key]),
        ]
    return "\n".join(lines) + "\n"


def _plot(results: dict[str, list[dict[str, Any]]], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, grid = plt.subplots(2, 2, figsize=(14, 9.6), constrained_layout=True)
    axes = grid.ravel()
    # (results key, series key, x key, y key, x label, y label, title) of each panel.
    panels = (
        ("backends", "backend", "rows", "solve_median_us", "rows of QP (14)",
         "median solve [µs]", "QP backends"),
        ("lidar", "pipeline", "beams", "median_us", "beams per scan", "median step [µs]",
         "LIDAR step (Alg. 2)"),
        ("eps", "pipeline", "eps", "median_us", "ε [m²]", "median step [µs]",
         "LIDAR step against ε"),
    )  # fmt: skip
    for axis, (key, series, x, y, xlabel, ylabel, title) in zip(axes[:3], panels, strict=True):
        entries = results[key]
        for name in dict.fromkeys(entry[series] for entry in entries):
            rows = [e for e in entries if e[series] == name]
            axis.plot([e[x] for e in rows], [e[y] for e in rows], marker="o", label=name)
        axis.set(xscale="log", yscale="log", xlabel=xlabel, ylabel=ylabel, title=title)
        axis.legend(fontsize="small", ncol=2 if key == "backends" else 1, loc="upper left")
    eps = results["eps"]
    active = [e for e in eps if e["pipeline"] == "auto"]
    twin = axes[2].twinx()
    twin.plot(
        [e["eps"] for e in active],
        [e["active_median"] for e in active],
        color="grey",
        linestyle="--",
        marker="s",
        label="median |I_ε|",
    )
    twin.set_ylabel("median |I_ε| (dashed)")
    _plot_filter(axes[3], results["filter"])
    figure.savefig(path, dpi=110)
    plt.close(figure)


def _plot_filter(axis: Any, entries: list[dict[str, Any]]) -> None:
    """Grouped bars: one group per case, one bar per backend, log y."""
    from benchmarks.bench_filter import CASES, SHORT_LABELS

    names = list(dict.fromkeys(entry["backend"] for entry in entries))
    cases = [case for case in CASES if any(entry["case"] == case for entry in entries)]
    width = 0.8 / len(names)
    for index, name in enumerate(names):
        by_case = {e["case"]: e["median_us"] for e in entries if e["backend"] == name}
        positions = [
            number + (index - (len(names) - 1) / 2) * width
            for number, case in enumerate(cases)
            if case in by_case
        ]
        axis.bar(positions, [by_case[c] for c in cases if c in by_case], width, label=name)
    axis.set_xticks(range(len(cases)), [SHORT_LABELS[CASES.index(case)] for case in cases])
    medians = [entry["median_us"] for entry in entries]
    axis.set(
        yscale="log",
        ylim=(min(medians) / 2, max(medians) * 6),  # room above the bars for the legend
        ylabel="median filter call [µs]",
        title="SafetyFilter.filter (Alg. 1)",
    )
    axis.legend(fontsize="small", ncol=len(names), loc="upper left")
