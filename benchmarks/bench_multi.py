"""Benchmark of many robots per step (issue 13): filter_batch, MultiRobotFilter and rps.

Three problems, timed in one run:

* ``filter_batch``: B independent robots, each with its own 360-beam scan
  (:func:`benchmarks.bench_lidar.scenes`: a random cluttered world, the LDS-01 ray caster with
  noise and 1 % dropped beams), ``LidarSafetyFilter.filter_batch(ranges (B, 360), u_nom)``
  against the loop ``[lidar.filter(scan_b, u_b)]`` over freshly received LaserScans (their
  classification counted, their construction not), B = 10, 100, 1000; and the same robots as
  point sets (each scan's robot-frame points), ``filter_batch(points, u_nom)`` against the
  loop over them; and, at the largest B, the hard case: every scan with a cluster ahead and
  u_nom into it, so that every QP binds;
* ``centralized``/``decentralized``: N unicycles (N = 10, 30, 100) in one cluttered arena of
  N m², each with its own 360-beam scan of the static world, nominal inputs towards random
  goals, filtered by :class:`hnbf.MultiRobotFilter` with each backend of the one centralized
  QP (``auto`` = the exact block decomposition, then every sparse backend on the whole QP)
  and in the decentralized mode;
* ``rps``: the Robotarium's ``create_uni_barrier_certificate_with_boundary`` on the same N
  robots (no obstacle points, then 16 and 64 world obstacle points), next to hnbf's
  centralized filter on the same robots and points. rps is imported from a source tree given
  by ``--rps PATH`` or the environment variable ``HNBF_RPS_PATH`` (a checkout of
  robotarium/robotarium_python_simulator); without it those rows are skipped. Its code is
  never copied. Where rps returns its input unfiltered (N < 2) or commands zero after a
  failed QP, the row says so.

Times are medians and 99th percentiles in ms per step. The goals of issue 13 are checked on
the run's own numbers: filter_batch 1,000 × 360 ≤ 10 ms and ≤ 1/3 of the loop; centralized
N = 100 ≤ 5 ms; ≥ 50× faster than rps where rps works.

Run ``python -m benchmarks.bench_multi [--out DIR] [--quick] [--rps PATH] [--only PROBLEM]``.
"""

from __future__ import annotations

import argparse
import gc
import importlib
import logging
import math
import os
import platform
import sys
import time
import warnings
from collections.abc import Callable
from functools import partial
from pathlib import Path
from typing import Any, Literal

import numpy as np

from benchmarks.bench_lidar import scenes
from benchmarks.common import cpu_model, fresh_scan, median_p99_us, write_results
from hnbf import LidarSafetyFilter, MultiRobotFilter
from hnbf.apps.sim.lidar import LidarModel
from hnbf.apps.sim.world import Circle, World, box_walls
from hnbf.robots.batch import ScanGeometry
from hnbf.robots.lidar import TURTLEBOT3_INPUT_BOUNDS

logger = logging.getLogger(__name__)

BATCHES = (10, 100, 1000)
ROBOTS = (10, 30, 100)
BEAMS = 360
BACKENDS = ("auto", "clarabel", "piqp", "osqp", "proxsuite")
RPS_OBSTACLES = (0, 16, 64, 128)
NID_OFFSET = 0.05  # l [m]
SAFE_DISTANCE = 0.2  # d [m]
RPS_ENV = "HNBF_RPS_PATH"
RPS_BLOCK = 5
"""Consecutive calls of rps, then of hnbf, per turn of the interleaved rps rows (the first
of each turn runs on caches that the other filled)."""
RPS_BUDGET = 0.5
"""Seconds of rps calls per rps case (at least ``repeats``, at most RPS_MAX_REPEATS calls)."""
RPS_MAX_REPEATS = 60
PROBLEMS = ("filter_batch", "robots", "rps")
"""The three problems (``robots``: the centralized and decentralized rows)."""


def _time(call: Callable[[], object], repeats: int) -> list[int]:
    """``repeats`` timings [ns] of ``call`` after one untimed warm-up call."""
    return _interleaved([call], repeats)[0]


def _interleaved(
    calls: list[Callable[[], object]], repeats: int, block: int = 1
) -> list[list[int]]:
    """``repeats`` timings [ns] of each call, after one untimed warm-up call each, taken in
    turns of ``block`` consecutive calls (so that the machine's load falls on all of them
    alike; the first call of a turn finds the caches filled by the other calls)."""
    for call in calls:
        call()
    samples: list[list[int]] = [[] for _ in calls]
    gc.disable()
    try:
        while len(samples[0]) < repeats:
            for call, taken in zip(calls, samples, strict=True):
                for _ in range(min(block, repeats - len(taken))):
                    start = time.perf_counter_ns()
                    call()
                    taken.append(time.perf_counter_ns() - start)
    finally:
        gc.enable()
    return samples


def _row(problem: str, size: int, method: str, samples: list[int], **extra: Any) -> dict[str, Any]:
    median, p99 = median_p99_us(samples)
    return {
        "problem": problem,
        "size": size,
        "method": method,
        "median_ms": median / 1e3,
        "p99_ms": p99 / 1e3,
        "samples": len(samples),
        **extra,
    }


# ---------------------------------------------------------------------- filter_batch
def _batch_rows(
    rng: np.random.Generator, sizes: tuple[int, ...], repeats: int
) -> list[dict[str, Any]]:
    lidar = LidarSafetyFilter(NID_OFFSET, SAFE_DISTANCE, input_bounds=TURTLEBOT3_INPUT_BOUNDS)
    largest = max(sizes)
    scenes_ = scenes(rng, BEAMS, largest)
    geometry = ScanGeometry.of(scenes_[0][0])
    ranges_all = np.stack([scan.ranges for scan, _, _ in scenes_])
    u_all = np.stack([u for _, _, u in scenes_])
    rows: list[dict[str, Any]] = []
    for size in sizes:
        ranges, u = ranges_all[:size], u_all[:size]
        batch = _time(partial(lidar.filter_batch, ranges, u, geometry=geometry), repeats)
        result = lidar.filter_batch(ranges, u, geometry=geometry)
        fresh = [[fresh_scan(scan) for scan, _, _ in scenes_[:size]] for _ in range(4)]
        loop_samples = []
        for scans in fresh:  # each round on fresh scans, as a driver delivers them
            start = time.perf_counter_ns()
            for b, scan in enumerate(scans):
                lidar.filter(scan, u[b])
            loop_samples.append(time.perf_counter_ns() - start)
        loop = [lidar.filter(geometry.scan(ranges[b]), u[b]) for b in range(size)]
        difference = max(float(np.abs(result.u[b] - loop[b].u).max()) for b in range(size))
        same = all(result.status[b] == loop[b].status for b in range(size))
        modified = float(np.mean(np.abs(result.u - u).max(axis=1) > 1e-9))
        loop_median = median_p99_us(loop_samples)[0] / 1e3
        batch_row = _row(
            "filter_batch",
            size,
            "filter_batch",
            batch,
            loop_ms=loop_median,
            max_difference=difference,
            same_status=same,
            constrained_share=modified,
            fallback_share=float(result.fallback.mean()),
        )
        batch_row["ratio_to_loop"] = batch_row["median_ms"] / loop_median
        rows += [batch_row, _row("filter_batch", size, "loop of filter", loop_samples)]
        rows += _point_rows(lidar, [scan.points() for scan, _, _ in scenes_[:size]], u, repeats)
    rows += _binding_rows(lidar, geometry, ranges_all, rng, repeats)
    return rows


def _binding_rows(
    lidar: LidarSafetyFilter,
    geometry: ScanGeometry,
    ranges: np.ndarray,
    rng: np.random.Generator,
    repeats: int,
) -> list[dict[str, Any]]:
    """The hard case at the largest B: every robot's scan with a cluster 0.25–0.42 m ahead
    (within ±0.6 rad) and u_nom forward at 0.11–0.22 m/s, so that every QP binds. The loop
    runs on scans it classified in its earlier rounds: a faster loop than a driver's fresh
    scans give, so the ratio errs against the batch."""
    binding = ranges.copy()
    angles = geometry.angle_min + geometry.angle_increment * np.arange(ranges.shape[1])
    ahead = np.abs(np.remainder(angles + math.pi, 2.0 * math.pi) - math.pi) <= 0.6
    binding[:, ahead] = rng.uniform(0.25, 0.42, (ranges.shape[0], int(ahead.sum())))
    u = np.column_stack(
        (rng.uniform(0.11, 0.22, ranges.shape[0]), rng.uniform(-1.0, 1.0, ranges.shape[0]))
    )
    batch = _time(partial(lidar.filter_batch, binding, u, geometry=geometry), repeats)
    result = lidar.filter_batch(binding, u, geometry=geometry)
    scans = [fresh_scan(geometry.scan(row)) for row in binding]
    loop_samples = _time(lambda: [lidar.filter(s, u[b]) for b, s in enumerate(scans)], 4)
    loop = [lidar.filter(geometry.scan(row), u[b]) for b, row in enumerate(binding)]
    size = ranges.shape[0]
    difference = max(float(np.abs(result.u[b] - loop[b].u).max()) for b in range(size))
    loop_median = median_p99_us(loop_samples)[0] / 1e3
    row = _row(
        "filter_batch", size, "filter_batch (every QP binds)", batch, loop_ms=loop_median,
        max_difference=difference,
        same_status=all(result.status[b] == loop[b].status for b in range(size)),
        constrained_share=float(np.mean(np.abs(result.u - u).max(axis=1) > 1e-9)),
        fallback_share=float(result.fallback.mean()),
    )  # fmt: skip
    row["ratio_to_loop"] = row["median_ms"] / loop_median
    return [row, _row("filter_batch", size, "loop of filter (every QP binds)", loop_samples)]


def _point_rows(
    lidar: LidarSafetyFilter, points: list[np.ndarray], u: np.ndarray, repeats: int
) -> list[dict[str, Any]]:
    """The same robots as point sets (each scan's robot-frame points): filter_batch on the B
    arrays against the loop of filter on them."""
    size = len(points)
    batch = _time(partial(lidar.filter_batch, points, u), repeats)
    result = lidar.filter_batch(points, u)
    loop_samples = _time(lambda: [lidar.filter(p, u[b]) for b, p in enumerate(points)], 4)
    loop = [lidar.filter(p, u[b]) for b, p in enumerate(points)]
    difference = max(float(np.abs(result.u[b] - loop[b].u).max()) for b in range(size))
    same = all(result.status[b] == loop[b].status for b in range(size))
    modified = float(np.mean(np.abs(result.u - u).max(axis=1) > 1e-9))
    loop_median = median_p99_us(loop_samples)[0] / 1e3
    row = _row(
        "filter_batch", size, "filter_batch (points)", batch, loop_ms=loop_median,
        max_difference=difference, same_status=same, constrained_share=modified,
        fallback_share=float(result.fallback.mean()),
    )  # fmt: skip
    row["ratio_to_loop"] = row["median_ms"] / loop_median
    return [row, _row("filter_batch", size, "loop of filter (points)", loop_samples)]


# ---------------------------------------------------------------------- many robots
def arena(rng: np.random.Generator, n: int) -> tuple[World, np.ndarray, np.ndarray]:
    """A square arena of n m² with n/2 circles, n robots (poses) and their goals."""
    half = 0.5 * math.sqrt(n) + 0.5
    circles = [
        Circle(rng.uniform(-half + 0.3, half - 0.3, 2), rng.uniform(0.05, 0.25))
        for _ in range(max(1, n // 2))
    ]
    world = World([*circles, *box_walls(-half, -half, half, half)])
    poses: list[np.ndarray] = []
    while len(poses) < n:
        pose = np.array([*rng.uniform(-half + 0.3, half - 0.3, 2), rng.uniform(-math.pi, math.pi)])
        if world.distance(pose[:2]) < 0.3:
            continue
        if any(np.linalg.norm(pose[:2] - other[:2]) < 0.45 for other in poses):
            continue
        poses.append(pose)
    goals = rng.uniform(-half + 0.3, half - 0.3, (n, 2))
    return world, np.array(poses), goals


def go_to_goal(states: np.ndarray, goals: np.ndarray) -> np.ndarray:
    """Nominal (v, ω) driving the NID point towards the goal, within the TurtleBot3 limits."""
    c, s = np.cos(states[:, 2]), np.sin(states[:, 2])
    p = states[:, :2] + NID_OFFSET * np.column_stack((c, s))
    error = goals - p
    v = np.clip(c * error[:, 0] + s * error[:, 1], -0.22, 0.22)
    omega = np.clip((-s * error[:, 0] + c * error[:, 1]) / NID_OFFSET, -2.84, 2.84)
    return np.column_stack((v, omega))


def _robot_rows(
    rng: np.random.Generator, sizes: tuple[int, ...], scenes_per_size: int, repeats: int
) -> list[dict[str, Any]]:
    rows: list[dict[str, Any]] = []
    model = LidarModel(beams=BEAMS, noise_std=0.005, dropout=0.01, seed=int(rng.integers(2**31)))
    for n in sizes:
        cases = []
        geometry: ScanGeometry | None = None
        for _ in range(scenes_per_size):
            world, states, goals = arena(rng, n)
            scans = [model.scan(world, pose) for pose in states]
            geometry = ScanGeometry.of(scans[0])
            cases.append((states, go_to_goal(states, goals), np.stack([s.ranges for s in scans])))
        methods: list[tuple[Literal["centralized", "decentralized"], str]] = [
            *(("centralized", backend) for backend in BACKENDS),
            ("decentralized", "auto"),
        ]
        reference: list[np.ndarray] = []
        for mode, backend in methods:
            flt = MultiRobotFilter(
                n,
                nid_offset=NID_OFFSET,
                safe_distance=SAFE_DISTANCE / 2,
                input_bounds=TURTLEBOT3_INPUT_BOUNDS,
                mode=mode,
                backend=backend,
            )
            samples: list[int] = []
            differences: list[float] = []
            pairs = []
            try:
                for index, (states, u_nom, ranges) in enumerate(cases):
                    step = partial(flt.filter, states, u_nom, scans=ranges, geometry=geometry)
                    samples += _time(step, repeats)
                    result = step()
                    pairs.append(result.pairs.shape[0])
                    if mode == "centralized" and backend == "auto":
                        reference.append(result.u)
                    elif mode == "centralized":
                        differences.append(float(np.abs(result.u - reference[index]).max()))
            except Exception as error:  # a backend that fails is reported, not fatal
                logger.warning("%s %s failed at N = %d: %s", mode, backend, n, error)
                rows.append(
                    {
                        "problem": mode,
                        "size": n,
                        "method": backend,
                        "median_ms": None,
                        "p99_ms": None,
                        "samples": 0,
                        "error": type(error).__name__,
                    }
                )
                continue
            rows.append(
                _row(
                    mode,
                    n,
                    backend,
                    samples,
                    pairs=float(np.mean(pairs)),
                    max_difference=max(differences) if differences else 0.0,
                )
            )
    return rows


def robot_frame(states: np.ndarray, points: np.ndarray) -> list[np.ndarray]:
    """Each robot's view R(−θ_i)(m − s_i) of the world points m, (M, 2) per robot."""
    views = []
    for x, y, theta in states:
        c, s = math.cos(theta), math.sin(theta)
        dx, dy = points[:, 0] - x, points[:, 1] - y
        views.append(np.column_stack((c * dx + s * dy, -s * dx + c * dy)))
    return views


# ---------------------------------------------------------------------- rps
def load_rps(path: str | None) -> Any:
    """rps's barrier_certificates module from the source tree at ``path``, or None."""
    if not path:
        return None
    root = Path(path)
    if not (root / "rps" / "utilities" / "barrier_certificates.py").is_file():
        logger.warning("no rps source tree at %s: the rps rows are skipped", path)
        return None
    sys.path.insert(0, str(root))
    try:
        return importlib.import_module("rps.utilities.barrier_certificates")
    except Exception as error:  # rps needs cvxopt; anything else means no rps
        logger.warning("rps at %s does not import (%s): the rps rows are skipped", path, error)
        return None
    finally:
        sys.path.remove(str(root))


def _rps_rows(
    rng: np.random.Generator, rps: Any, sizes: tuple[int, ...], repeats: int
) -> list[dict[str, Any]]:
    rows: list[dict[str, Any]] = []
    for n in (1, *sizes):
        _, states, goals = arena(rng, max(n, 2))
        states, goals = states[:n], goals[:n]
        half = 0.5 * math.sqrt(max(n, 2)) + 0.5
        u_nom = go_to_goal(states, goals)
        for count in RPS_OBSTACLES:
            obstacles = rng.uniform(-half, half, (count, 2))
            far = np.array(
                [np.min(np.linalg.norm(states[:, :2] - o, axis=1)) > 0.3 for o in obstacles]
            )
            obstacles = obstacles[far] if count else obstacles
            certificate = rps.create_uni_barrier_certificate_with_boundary(
                boundary_points=np.array([-half, half, -half, half])
            )
            obstacle_arg = obstacles.T if obstacles.shape[0] else None
            flt = MultiRobotFilter(
                n,
                nid_offset=0.03,
                safe_distance=0.09,
                pair_distance=0.18,
                gamma=150.0,
                input_bounds=TURTLEBOT3_INPUT_BOUNDS,
            )
            local = robot_frame(states, obstacles)
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always")
                rps_call = partial(certificate, u_nom.T.copy(), states.T.copy(), obstacle_arg)
                hnbf_call = partial(flt.filter, states, u_nom, points=local)
                start = time.perf_counter()
                rps_call()
                # More samples where rps is fast: about RPS_BUDGET s of rps calls per case.
                samples = max(
                    repeats, min(RPS_MAX_REPEATS, int(RPS_BUDGET / (time.perf_counter() - start)))
                )
                rps_samples, hnbf_samples = _interleaved([rps_call, hnbf_call], samples, RPS_BLOCK)
                commanded = certificate(u_nom.T.copy(), states.T.copy(), obstacle_arg)
            failed = any("failed" in str(item.message).lower() for item in caught)
            zero = bool(np.all(commanded == 0.0)) and bool(np.any(u_nom != 0.0))
            unfiltered = n < 2
            status = (
                "unfiltered (N < 2)"
                if unfiltered
                else ("QP failed, zero command" if failed or zero else "ok")
            )
            rps_row = _row(
                "rps", n, "rps", rps_samples, obstacles=int(obstacles.shape[0]), rps_status=status
            )
            hnbf_row = _row(
                "rps", n, "hnbf centralized", hnbf_samples, obstacles=int(obstacles.shape[0])
            )
            rps_row["speedup"] = (
                None if unfiltered else rps_row["median_ms"] / hnbf_row["median_ms"]
            )
            hnbf_row["hnbf_status"] = ",".join(
                sorted(set(flt.filter(states, u_nom, points=local).status.tolist()))
            )
            rows += [rps_row, hnbf_row]
    return rows


# ---------------------------------------------------------------------- entry points
def run(
    out_dir: Path | None = None,
    *,
    batches: tuple[int, ...] = BATCHES,
    robots: tuple[int, ...] = ROBOTS,
    scenes_per_size: int = 3,
    repeats: int = 15,
    rps_path: str | None = None,
    seed: int = 13,
    problems: tuple[str, ...] = PROBLEMS,
) -> list[dict[str, Any]]:
    """Run the benchmark; returns one dict per (problem, size, method).

    Args:
        out_dir: folder for ``multi.json`` and ``multi.md`` (None: write nothing).
        batches: the B of ``filter_batch``.
        robots: the N of the multi-robot filters and of rps.
        scenes_per_size: arenas per N.
        repeats: timed calls per case.
        rps_path: the rps source tree (default: ``$HNBF_RPS_PATH``; rows skipped without it).
        seed: the scenes' random seed.
        problems: which of :data:`PROBLEMS` to run.
    """
    rng = np.random.default_rng(seed)
    results = _batch_rows(rng, batches, repeats) if "filter_batch" in problems else []
    if "robots" in problems:
        results += _robot_rows(rng, robots, scenes_per_size, repeats)
    rps = load_rps(rps_path if rps_path is not None else os.environ.get(RPS_ENV))
    if rps is not None and "rps" in problems:
        results += _rps_rows(rng, rps, robots, max(9, repeats // 3))
    write_results(out_dir, "multi", results, markdown_table(results))
    return results


def goals(results: list[dict[str, Any]]) -> list[str]:
    """The goals of issue 13, met or not, from one run's rows."""
    lines = []
    batch = [r for r in results if r["problem"] == "filter_batch" and r["method"] == "filter_batch"]
    batch = [r for r in batch if r["size"] == max(BATCHES)]  # the goals are for B = 1,000
    if batch:
        top = batch[0]
        lines.append(
            f"filter_batch {top['size']} × {BEAMS}: {top['median_ms']:.2f} ms (goal ≤ 10 ms: "
            f"{'met' if top['median_ms'] <= 10 else 'not met'}), {top['ratio_to_loop']:.2f} of "
            f"the loop (goal ≤ 1/3: {'met' if top['ratio_to_loop'] <= 1 / 3 else 'not met'})"
        )
    central = [r for r in results if r["problem"] == "centralized" and r["median_ms"] is not None]
    central = [r for r in central if r["size"] == max(ROBOTS)]  # and for N = 100
    if central:
        n = max(ROBOTS)
        best = min((r for r in central if r["size"] == n), key=lambda r: r["median_ms"])
        lines.append(
            f"centralized N = {n}: best {best['method']} {best['median_ms']:.2f} ms (goal ≤ 5 ms: "
            f"{'met' if best['median_ms'] <= 5 else 'not met'})"
        )
    speedups = [
        r["speedup"] for r in results if r["problem"] == "rps" and r.get("rps_status") == "ok"
    ]
    if speedups:
        lines.append(
            f"against rps where it works: {min(speedups):.0f}× to {max(speedups):.0f}× faster "
            f"(goal ≥ 50×: {'met' if min(speedups) >= 50 else 'not met'})"
        )
    return lines


def markdown_table(results: list[dict[str, Any]]) -> str:
    """The results as a markdown table, with the CPU and the goals."""
    lines = [
        f"Many robots per step (issue 13); CPU: {cpu_model()}; Python "
        f"{platform.python_version()}, NumPy {np.__version__}; ms per step; load average "
        f"{_load()} (other processes on the machine).",
        "",
        "| problem | N or B | method | median ms | p99 ms | notes |",
        "|---|---:|---|---:|---:|---|",
    ]
    for r in results:
        notes = []
        if "ratio_to_loop" in r:
            notes.append(
                f"{r['ratio_to_loop']:.2f} × loop; max |Δu| {r['max_difference']:.1e}; same "
                f"statuses: {r['same_status']}; constrained {100 * r['constrained_share']:.0f} %"
            )
        if "pairs" in r:
            notes.append(f"{r['pairs']:.0f} almost-active pairs")
        if r.get("max_difference") and r["problem"] == "centralized":
            notes.append(f"max |Δu| to auto {r['max_difference']:.1e}")
        if "obstacles" in r:
            notes.append(f"{r['obstacles']} obstacle points")
        if "rps_status" in r:
            faster = "" if r["speedup"] is None else f"; hnbf {r['speedup']:.0f}× faster"
            notes.append(f"rps: {r['rps_status']}{faster}")
        if "hnbf_status" in r:
            notes.append(f"hnbf statuses: {r['hnbf_status']}")
        if "error" in r:
            notes.append(f"failed: {r['error']}")
        median = "–" if r["median_ms"] is None else f"{r['median_ms']:.3f}"
        p99 = "–" if r["p99_ms"] is None else f"{r['p99_ms']:.3f}"
        lines.append(
            f"| {r['problem']} | {r['size']} | {r['method']} | {median} | {p99} | "
            f"{'; '.join(notes)} |"
        )
    lines += ["", *[f"- {line}" for line in goals(results)]]
    if not any(r["problem"] == "rps" for r in results):
        lines.append(f"- rps: skipped (give its source tree with --rps PATH or ${RPS_ENV})")
    return "\n".join(lines)


def _load() -> str:
    try:
        return ", ".join(f"{value:.1f}" for value in os.getloadavg())
    except OSError:
        return "unknown"


def main(argv: list[str] | None = None) -> None:
    """Command line: ``--out DIR``, ``--quick`` and ``--rps PATH``."""
    from benchmarks import QUICK

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=None, help="folder for json and md")
    parser.add_argument("--quick", action="store_true", help="fewer samples (smoke test)")
    parser.add_argument("--rps", default=None, help=f"rps source tree (default ${RPS_ENV})")
    parser.add_argument(
        "--only", choices=PROBLEMS, action="append", help="run only this problem (repeatable)"
    )
    args = parser.parse_args(argv)
    sizes = QUICK["multi"] if args.quick else {}
    problems = tuple(args.only) if args.only else PROBLEMS
    print(markdown_table(run(args.out, rps_path=args.rps, problems=problems, **sizes)))


if __name__ == "__main__":
    main()
