"""Benchmark of ε, the almost-active margin: LIDAR step time and |I_ε| on realistic scans.

I_ε = {i : |h_i − h| ≤ ε} decides how many rows QP (14) gets (Sec. IV-B: "increases in ε
result in a larger almost-active set, generating more constraints and increasing the runtime
of the QP"). This benchmark measures that trade-off on the scans a robot actually sees: the
paper experiment (Sec. V, :func:`hnbf.apps.sim.scenario.paper_scenario`) is run once with the
filter, and at every LIDAR switch along the way a scan is taken from the recorded pose with
the LDS-01 model (360 beams, 5 mm range noise, 1 % dropped beams). Each scan is filtered with
the nominal input the waypoint controller asked for at that moment, for each ε, with

* ``auto``: the default pipeline (certification from h, then the exact planar solver);
* ``cvxopt``: the same QP through ``qpsolvers`` and CVXOPT, the paper's solver; the baseline.

Both pipelines time the same scans: one on which cvxopt fails (hnbf raises a SolverError
when an approximate backend calls a feasible QP infeasible) is left out of both, and counted.
Reported per ε: the median and 99th percentile step time [µs] of each pipeline, "× cvxopt"
(cvxopt's median over auto's, same run, same ε), the median and largest |I_ε|, and the share
of scans on which the exact ``auto`` pipeline changed u_nom (the QP had a binding row; an
interior-point solver returns u_nom only to its tolerance, so cvxopt's share is not shown).

Run ``python -m benchmarks.bench_eps [--out DIR] [--quick]``; :func:`run` is the entry
point for the aggregate runner (``python -m benchmarks``).
"""

from __future__ import annotations

import gc
import logging
import platform
import time
from pathlib import Path
from typing import Any

import numpy as np

from benchmarks.common import command_line, cpu_model, fresh_scan, median_p99_us, write_results
from hnbf import LaserScan, LidarSafetyFilter
from hnbf.apps.sim.lidar import LidarModel
from hnbf.apps.sim.scenario import paper_scenario
from hnbf.apps.sim.simulate import simulate
from hnbf.errors import SolverError
from hnbf.robots.lidar import TURTLEBOT3_INPUT_BOUNDS

logger = logging.getLogger(__name__)

EPS = (0.01, 0.02, 0.05, 0.1, 0.2, 0.5, 1.0)
PIPELINES = ("auto", "cvxopt")
NID_OFFSET = 0.05  # l [m]
SAFE_DISTANCE = 0.2  # d [m]
GAMMA = 100.0  # γ of α(h) = γh³


def paper_scans(limit: int | None = None, seed: int = 0) -> list[tuple[LaserScan, np.ndarray]]:
    """(scan, u_nom) at every LIDAR switch of the filtered paper experiment.

    Args:
        limit: keep this many, evenly spread over the run (all when None).
        seed: seed of the LIDAR noise and dropout.
    """
    scenario = paper_scenario()
    result = simulate(scenario)
    model = LidarModel(beams=360, noise_std=0.005, dropout=0.01, seed=seed)
    world = scenario.world()
    indices = np.searchsorted(result.times, result.switch_times - 1e-12)
    if limit is not None and limit < indices.size:
        indices = indices[np.linspace(0, indices.size - 1, limit).round().astype(int)]
    return [(model.scan(world, result.states[j]), result.nominal_inputs[j].copy()) for j in indices]


def _filter(pipeline: str, eps: float) -> LidarSafetyFilter:
    return LidarSafetyFilter(
        NID_OFFSET,
        SAFE_DISTANCE,
        gamma=GAMMA,
        eps=eps,
        input_bounds=TURTLEBOT3_INPUT_BOUNDS,
        backend=pipeline,
    )


def _time_pipeline(
    lidar: LidarSafetyFilter, cases: list[tuple[LaserScan, np.ndarray]], repeats: int
) -> dict[str, Any]:
    samples: list[int] = []
    active: list[int] = []
    changed = 0
    for scan, u_nom in cases:
        result = lidar.filter(scan, u_nom)  # warm-up, and the row count of this scan
        active.append(len(result.active))
        changed += bool(np.abs(result.u - u_nom).max() > 1e-6)
        fresh = [fresh_scan(scan) for _ in range(repeats)]
        gc.disable()
        try:
            for item in fresh:
                start = time.perf_counter_ns()
                lidar.filter(item, u_nom)
                samples.append(time.perf_counter_ns() - start)
        finally:
            gc.enable()
    median, p99 = median_p99_us(samples)
    counts = np.asarray(active)
    return {
        "median_us": median,
        "p99_us": p99,
        "active_median": float(np.median(counts)),
        "active_max": int(counts.max()),
        "changed_share": changed / len(cases),
        "samples": len(samples),
    }


def _solvable(
    filters: dict[str, LidarSafetyFilter], cases: list[tuple[LaserScan, np.ndarray]]
) -> list[tuple[LaserScan, np.ndarray]]:
    """The scans every pipeline solves: a SolverError (an approximate backend failing on a
    degenerate QP, as hnbf reports it) drops the scan from all, so all time the same steps."""
    kept = []
    for scan, u_nom in cases:
        try:
            for lidar in filters.values():
                lidar.filter(scan, u_nom)
        except SolverError:
            continue
        kept.append((scan, u_nom))
    return kept


def run(
    out_dir: Path | None = None,
    *,
    eps: tuple[float, ...] = EPS,
    scans: int | None = None,
    repeats: int = 20,
    cvxopt_repeats: int = 2,
    seed: int = 0,
) -> list[dict[str, Any]]:
    """Time the LIDAR step for each ε on the paper run's scans; optionally write the results.

    Args:
        out_dir: if given, ``eps.json`` and ``eps.md`` (the table) go there.
        eps: the ε values [m²].
        scans: number of scans (all switches of the run when None, about 320).
        repeats: timed steps per scan for ``auto``.
        cvxopt_repeats: timed steps per scan for ``cvxopt``.
        seed: seed of the LIDAR noise.

    Returns:
        One dict per (ε, pipeline): ``median_us``, ``p99_us``, ``active_median``,
        ``active_max``, ``changed_share`` and ``ratio_to_cvxopt`` (cvxopt's median at the
        same ε over this pipeline's).
    """
    cases = paper_scans(scans, seed)
    results: list[dict[str, Any]] = []
    for value in eps:
        logger.info("timing eps = %g", value)
        filters = {name: _filter(name, value) for name in PIPELINES}
        solvable = _solvable(filters, cases)
        measured = []
        for name, lidar in filters.items():
            entry = _time_pipeline(lidar, solvable, cvxopt_repeats if name == "cvxopt" else repeats)
            entry.update(pipeline=name, eps=value, failed_scans=len(cases) - len(solvable))
            measured.append(entry)
        reference = next(e["median_us"] for e in measured if e["pipeline"] == "cvxopt")
        for entry in measured:
            entry["ratio_to_cvxopt"] = reference / entry["median_us"]
            entry["scans"] = len(solvable)
        results.extend(measured)
    write_results(out_dir, "eps", results, markdown_table(results))
    return results


def markdown_table(results: list[dict[str, Any]]) -> str:
    """The results as a markdown table, with the CPU in the header."""
    scans = results[0]["scans"] if results else 0
    lines = [
        f"LIDAR step against ε on {scans} scans of the paper run (360 beams, 5 mm noise, 1 % "
        f"dropout; γ = {GAMMA:g}, d = {SAFE_DISTANCE} m, l = {NID_OFFSET} m); CPU: "
        f"{cpu_model()}; Python {platform.python_version()}; µs per step.",
        "",
        "| ε [m²] | pipeline | median µs | p99 µs | × cvxopt | median \\|I_ε\\| | max \\|I_ε\\| "
        "| changed u_nom |",
        "|---:|---|---:|---:|---:|---:|---:|---:|",
    ]
    for entry in results:
        changed = "–" if entry["pipeline"] == "cvxopt" else f"{100 * entry['changed_share']:.0f} %"
        lines.append(
            f"| {entry['eps']:g} | {entry['pipeline']} | {entry['median_us']:.1f} | "
            f"{entry['p99_us']:.1f} | {entry['ratio_to_cvxopt']:.1f} | "
            f"{entry['active_median']:.0f} | {entry['active_max']} | {changed} |"
        )
    failed = {entry["eps"]: entry["failed_scans"] for entry in results if entry["failed_scans"]}
    if failed:
        listing = ", ".join(f"{count} at ε = {eps:g}" for eps, count in failed.items())
        lines += [
            "",
            f"Scans left out of both pipelines because cvxopt failed on them: {listing}.",
        ]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> None:
    """Command line: run the benchmark and print the markdown table."""
    from benchmarks import QUICK

    command_line(__doc__.splitlines()[0], QUICK["eps"], run, markdown_table, argv)


if __name__ == "__main__":
    main()
