"""hnbf's benchmarks, run together by ``python -m benchmarks`` or ``hnbf bench``.

Six benchmarks, each a module with ``run(out_dir=None, ...) -> list[dict]``:

* :mod:`benchmarks.bench_backends`: every QP backend on QP (14) against the row count;
* :mod:`benchmarks.bench_lidar`: a full LIDAR filter step against 90–1440 beams;
* :mod:`benchmarks.bench_eps`: the LIDAR step time and |I_ε| against ε on realistic scans;
* :mod:`benchmarks.bench_filter`: the generic ``SafetyFilter.filter`` end to end on four
  control-affine setups (single integrators, the NID unicycle, a Boolean composition);
* :mod:`benchmarks.bench_peers`: hnbf against a hand-written NumPy + DAQP floor and cbfpy
  (when installed) on identical QPs, against the performance goals of issue 10;
* :mod:`benchmarks.bench_multi`: many robots per step (issue 13): ``filter_batch`` against
  the loop, :class:`hnbf.MultiRobotFilter` per backend and mode, and the Robotarium's
  ``rps`` when its source tree is given (``$HNBF_RPS_PATH``);
* :mod:`benchmarks.bench_ros`: a ROS LaserScan message to a command (issue 23):
  ``from_message`` + filter against a NumPy floor, a fresh scan, the node's core and
  ``hnbf replay`` per step (table only, no panel).

The first four measure cvxopt (the paper's solver) in the same run, the last the floor, and
each reports every time as a median and a 99th percentile together with its ratio to that
baseline. :func:`run_all` runs all five in one process and writes ``report.md`` (the tables,
the CPU model, the versions), ``bench.png`` (one panel each, in a 2 × 3 grid) and each
benchmark's own JSON and markdown.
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
    "peers": {"points": (1, 360), "states": 3, "rounds": 2},
    "multi": {"batches": (10, 100), "robots": (5, 10), "scenes_per_size": 1, "repeats": 2},
    "ros": {
        "states": 3,
        "rounds": 2,
        "replay_scans": 30,
        "replay_rounds": 2,
        "real_scans": 20,
        "real_rounds": 1,
    },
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
    from benchmarks import (
        bench_backends,
        bench_eps,
        bench_filter,
        bench_lidar,
        bench_multi,
        bench_peers,
        bench_ros,
    )

    out_dir.mkdir(parents=True, exist_ok=True)
    modules = {
        "backends": bench_backends,
        "lidar": bench_lidar,
        "eps": bench_eps,
        "filter": bench_filter,
        "peers": bench_peers,
        "multi": bench_multi,
        "ros": bench_ros,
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
        "(× cvxopt) divides cvxopt's median, measured in this same run, by the row's median; "
        "the peers table divides hnbf's median by the floor's and cbfpy's of the same run.",
    ]
    if quick:
        lines += ["", "**Quick mode: too few samples for the numbers to mean anything.**"]
    sections = (
        ("QP backends against rows", "backends"),
        ("LIDAR step against beams", "lidar"),
        ("LIDAR step and almost-active set against ε", "eps"),
        ("Safety filter end to end", "filter"),
        ("hnbf against a hand-written floor and cbfpy", "peers"),
        ("Many robots per step", "multi"),
        ("ROS message to command", "ros"),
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

    figure, grid = plt.subplots(2, 3, figsize=(20, 9.6), constrained_layout=True)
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
    _plot_peers(axes[4], results["peers"])
    _plot_multi(axes[5], results["multi"])
    figure.savefig(path, dpi=110)
    plt.close(figure)


def _plot_filter(axis: Any, entries: list[dict[str, Any]]) -> None:
    """Grouped bars: one group per case, one bar per backend, log y."""
    from benchmarks.bench_filter import CASES, SHORT_LABELS

    names = list(dict.fromkeys(entry["backend"] for entry in entries))
    cases = [case for case in CASES if any(entry["case"] == case for entry in entries)]
    series = {
        name: {cases.index(e["case"]): e["median_us"] for e in entries if e["backend"] == name}
        for name in names
    }
    labels = [SHORT_LABELS[CASES.index(case)] for case in cases]
    _grouped_bars(axis, labels, series, "median filter call [µs]", "SafetyFilter.filter (Alg. 1)")


def _plot_peers(axis: Any, entries: list[dict[str, Any]]) -> None:
    """Grouped bars: one group per (problem, size), one bar per implementation that ran."""
    from benchmarks.bench_peers import IMPLEMENTATIONS

    short = {
        "LIDAR binding": "bind",
        "LIDAR not binding": "free",
        "LaserScan 360": "scan",
        "6 robots": "pairs",
    }
    labels = [f"{short.get(e['problem'], e['problem'])} {e['size']}" for e in entries]
    series = {
        name: {
            number: entry[f"{key}_median_us"]
            for number, entry in enumerate(entries)
            if entry[f"{key}_median_us"] is not None
        }
        for name, key in ((n, n.replace(" ", "_")) for n in IMPLEMENTATIONS)
    }
    _grouped_bars(
        axis,
        labels,
        {name: values for name, values in series.items() if values},
        "median call [µs]",
        "hnbf, floor (NumPy + DAQP), strict floor (no ε selection), cbfpy",
        rotation=60,
        ha="right",
        fontsize="small",
    )


def _plot_multi(axis: Any, entries: list[dict[str, Any]]) -> None:
    """Time per step against N (robots) and B (batch), log-log, one line per method."""
    series: dict[str, list[tuple[int, float]]] = {}
    for entry in entries:
        if entry["median_ms"] is None or (entry["problem"] == "rps" and entry.get("obstacles")):
            continue
        name = f"{entry['problem']}: {entry['method']}"
        series.setdefault(name, []).append((entry["size"], entry["median_ms"]))
    for name, points in series.items():
        points.sort()
        axis.plot([p[0] for p in points], [p[1] for p in points], marker="o", label=name)
    axis.set(xscale="log", yscale="log", xlabel="robots N or batch B",
             ylabel="median step [ms]", title="Many robots per step")  # fmt: skip
    axis.legend(fontsize="x-small", ncol=2, loc="upper left")


def _grouped_bars(
    axis: Any,
    labels: list[str],
    series: dict[str, dict[int, float]],
    ylabel: str,
    title: str,
    **ticks: Any,
) -> None:
    """One group of bars per label, one bar per series (name → {group index: value}), log y."""
    width = 0.8 / len(series)
    for index, (name, values) in enumerate(series.items()):
        offset = (index - (len(series) - 1) / 2) * width
        axis.bar([group + offset for group in values], list(values.values()), width, label=name)
    axis.set_xticks(range(len(labels)), labels, **ticks)
    heights = [value for values in series.values() for value in values.values()]
    axis.set(
        yscale="log",
        ylim=(min(heights) / 2, max(heights) * 6),  # room above the bars for the legend
        ylabel=ylabel,
        title=title,
    )
    axis.legend(fontsize="small", ncol=len(series), loc="upper left")
