"""Benchmark of the QP backends on the local LIDAR safety QP (14).

For m = 2 inputs ``u = [v, ω]`` and k ∈ {1, 4, 16, 64, 360} rows built from random LIDAR
points around the robot (collision constraints ``2 (R(−θ)(s − m_i) + l e1)ᵀ L⁻¹ u ≥
−γ h_i³``, γ = 100, d = 0.2 m, l = 0.05 m, wheel limits as bounds; the nominal input
drives into the points so some rows are active), it times separately

* build: constructing the ``qpsolvers.Problem`` from the arrays, and
* solve: ``hnbf.backends.solve(problem, name)`` (conversion, solver, solution check),

for every installed backend, plus ``dense (DenseQP)``: the hot-path entry
:meth:`hnbf.backends.DenseQP.solve` on the raw arrays, without a Problem. Medians and
99th percentiles are in µs; "× cvxopt" is the cvxopt median (the paper's solver) divided
by the backend's, measured in the same run.

Run ``python -m benchmarks.bench_backends [--out DIR] [--quick]``; :func:`run` is the
entry point for an aggregate runner.
"""

from __future__ import annotations

import gc
import logging
import platform
import time
from pathlib import Path
from typing import Any

import numpy as np

from benchmarks.common import command_line, cpu_model, median_p99_us, write_results
from hnbf import backends

logger = logging.getLogger(__name__)

ROWS = (1, 4, 16, 64, 360)
GAMMA = 100.0  # γ of the class-K function γh³ [1/s]
SAFETY_DISTANCE = 0.2  # d [m]
NID_OFFSET = 0.05  # l [m]
WHEEL_LIMITS = (0.22, 2.84)  # |v| [m/s], |ω| [rad/s] of a TurtleBot3
RAW_DENSE = "dense (DenseQP)"


def lidar_arrays(rng: np.random.Generator, k: int) -> dict[str, Any]:
    """The arrays of QP (14) for k random points, with ``G = L⁻¹`` weighting (Sec. V)."""
    inverse_nid = np.diag([1.0, NID_OFFSET])  # L⁻¹, L = diag(1, 1/l)
    P = 2.0 * inverse_nid.T @ inverse_nid
    u_nom = np.array([WHEEL_LIMITS[0], rng.uniform(-1.0, 1.0)])
    # Half the points in a cone ahead of the nominal motion, so rows bind.
    angle = np.where(
        rng.random(k) < 0.5,
        rng.normal(0.0, 0.4, k),
        rng.uniform(-np.pi, np.pi, k),
    )
    distance = rng.uniform(SAFETY_DISTANCE + NID_OFFSET + 0.02, 0.8, k)
    points = np.column_stack([distance * np.cos(angle), distance * np.sin(angle)])
    offset = -points + np.array([NID_OFFSET, 0.0])  # R(−θ)(s − m_i) + l e1
    barrier = np.sum(offset**2, axis=1) - SAFETY_DISTANCE**2
    return {
        "P": P,
        "q": -P @ u_nom,
        "G": -2.0 * offset @ inverse_nid,
        "h": GAMMA * barrier**3,
        "lb": -np.array(WHEEL_LIMITS),
        "ub": np.array(WHEEL_LIMITS),
    }


def _time_backend(name: str, instances: list[dict[str, Any]], repeats: int) -> dict[str, Any]:
    from qpsolvers import Problem

    build: list[int] = []
    solve: list[int] = []
    active = 0
    for arrays in instances:
        problem = Problem(**arrays)
        if name == RAW_DENSE:
            qp = backends.DenseQP(arrays["P"])
            result = qp.solve(
                arrays["q"], arrays["G"], arrays["h"], lb=arrays["lb"], ub=arrays["ub"]
            )
            active += len(result.active)
        else:
            solution = backends.solve(problem, name)  # warm-up: imports, caches
            if not solution.found:
                raise RuntimeError(f"{name} found no solution on a feasible benchmark QP")
        gc.disable()
        try:
            for _ in range(repeats):
                start = time.perf_counter_ns()
                problem = Problem(**arrays)
                middle = time.perf_counter_ns()
                if name == RAW_DENSE:
                    qp.solve(
                        arrays["q"], arrays["G"], arrays["h"], lb=arrays["lb"], ub=arrays["ub"]
                    )
                else:
                    backends.solve(problem, name)
                end = time.perf_counter_ns()
                build.append(middle - start)
                solve.append(end - middle)
        finally:
            gc.enable()
    build_median, build_p99 = median_p99_us(build)
    solve_median, solve_p99 = median_p99_us(solve)
    return {
        "backend": name,
        "build_median_us": 0.0 if name == RAW_DENSE else build_median,
        "build_p99_us": 0.0 if name == RAW_DENSE else build_p99,
        "solve_median_us": solve_median,
        "solve_p99_us": solve_p99,
        "mean_active_rows": active / len(instances) if name == RAW_DENSE else None,
        "samples": len(solve),
    }


def run(
    out_dir: Path | None = None,
    *,
    rows: tuple[int, ...] = ROWS,
    instances: int = 10,
    repeats: int = 20,
    seed: int = 0,
) -> list[dict[str, Any]]:
    """Time every installed backend on the LIDAR QPs; optionally write the results.

    Args:
        out_dir: if given, ``backends.json`` and ``backends.md`` (the table) go there.
        rows: numbers of constraint rows k.
        instances: random QPs per k.
        repeats: timed solves per QP.
        seed: seed of the QP generator.

    Returns:
        One dict per (rows, backend): medians and 99th percentiles in µs, and
        ``ratio_to_cvxopt`` (cvxopt's median solve time over this backend's; None
        without cvxopt).
    """
    names = [*backends.available(), RAW_DENSE]
    names.insert(1, names.pop())  # the raw entry next to "dense"
    rng = np.random.default_rng(seed)
    results: list[dict[str, Any]] = []
    for k in rows:
        problems = [lidar_arrays(rng, k) for _ in range(instances)]
        measured = []
        for name in names:
            logger.info("timing %s on %d rows", name, k)
            entry = _time_backend(name, problems, repeats)
            entry["rows"] = k
            measured.append(entry)
        reference = next((e["solve_median_us"] for e in measured if e["backend"] == "cvxopt"), None)
        for entry in measured:
            entry["ratio_to_cvxopt"] = (
                None if reference is None else reference / entry["solve_median_us"]
            )
        results.extend(measured)
    write_results(out_dir, "backends", results, markdown_table(results))
    return results


def markdown_table(results: list[dict[str, Any]]) -> str:
    """The results as a markdown table, with the CPU in the header."""
    lines = [
        f"QP backends on the LIDAR QP (14), m = 2; CPU: {cpu_model()}; "
        f"Python {platform.python_version()}; µs per call, median (p99).",
        "",
        "| rows | backend | build µs | solve µs | × cvxopt |",
        "|---:|---|---:|---:|---:|",
    ]
    for entry in results:
        build = (
            "–"
            if entry["backend"] == RAW_DENSE
            else f"{entry['build_median_us']:.1f} ({entry['build_p99_us']:.1f})"
        )
        ratio = entry["ratio_to_cvxopt"]
        lines.append(
            f"| {entry['rows']} | {entry['backend']} | {build} | "
            f"{entry['solve_median_us']:.1f} ({entry['solve_p99_us']:.1f}) | "
            f"{'–' if ratio is None else f'{ratio:.1f}'} |"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> None:
    """Command line: run the benchmark and print the markdown table."""
    from benchmarks import QUICK

    command_line(__doc__.splitlines()[0], QUICK["backends"], run, markdown_table, argv)


if __name__ == "__main__":
    main()
