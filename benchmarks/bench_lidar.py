"""Benchmark of one full LIDAR filter step, Alg. 2 (QP (14)), on cluttered scenes.

A step is what a controller does with each new scan: ``LidarSafetyFilter.filter(scan,
u_nom)`` on a freshly received :class:`~hnbf.LaserScan` (ranges → robot-frame points →
q_i, h_i → almost-active set I_ε → rows of QP (14) → exact solve → checked
:class:`~hnbf.FilterResult`). The scan itself is built outside the timed region: decoding
the driver's message is not part of the filter.

Scenes: random worlds of 5–25 circles (radius 0.05–0.4 m), 0–4 wall segments and a
5 m × 5 m box, the robot at a random pose with at least 0.3 m clearance, scanned by the
simulator's ray caster (:class:`hnbf.apps.sim.lidar.LidarModel`: LDS-01 layout over 360°,
0.12–3.5 m, 5 mm range noise, 1 % dropped beams) with 90, 360, 720 and 1440 beams. The
nominal input is v ∈ [0.1, 0.22] m/s, ω ∈ [−1, 1] rad/s, with the TurtleBot3 limits as
QP bounds, d = 0.2 m, l = 0.05 m, γ = 100, ε = 0.2, G = L⁻¹ (Sec. V).

Pipelines, timed on the same scans in the same run:

* ``auto``: the default, the closed-form exact solver for two inputs;
* ``dense``: hnbf's Goldfarb–Idnani solver (:class:`hnbf.backends.DenseQP`), called directly;
* ``cvxopt``: the same step with the QP built as a ``qpsolvers.Problem`` and solved by CVXOPT
  through :func:`hnbf.backends.solve` (the paper's solver, Sec. V);
* ``auto, eq. (15)``: :meth:`LidarSafetyFilter.filter_at`, the 100 Hz step between scans
  (the stored scan moved into the current frame by odometry, then filtered).

Medians and 99th percentiles are in µs. "constrained" is the median over the steps where
the filter changed u_nom (the QP had binding rows). "× cvxopt" is cvxopt's median over the
pipeline's; "÷ 360" is the pipeline's median over its own 360-beam median.

``--sampled`` adds ``auto, T = 20 ms`` and ``auto, eq. (15), T = 20 ms``: the same steps with
``control_period=0.02`` (:data:`SAMPLED_PIPELINES`), beside the continuous ones in one run.

Run ``python -m benchmarks.bench_lidar [--out DIR] [--quick] [--sampled]``; :func:`run` is the
entry point for an aggregate runner.
"""

from __future__ import annotations

import gc
import logging
import math
import platform
import sys
import time
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np

from benchmarks.common import command_line, cpu_model, fresh_scan, median_p99_us, write_results
from hnbf import LaserScan, LidarSafetyFilter
from hnbf.apps.sim.lidar import LidarModel
from hnbf.apps.sim.world import Circle, Segment, World, box_walls
from hnbf.errors import SolverError
from hnbf.robots.lidar import TURTLEBOT3_INPUT_BOUNDS

logger = logging.getLogger(__name__)

BEAMS = (90, 360, 720, 1440)
NID_OFFSET = 0.05  # l [m]
SAFE_DISTANCE = 0.2  # d [m]
CLEARANCE = 0.3  # smallest distance of the robot centre to an obstacle in a scene [m]
PIPELINES = ("auto", "dense", "cvxopt", "auto, eq. (15)")
SAMPLED_PIPELINES = ("auto, T = 20 ms", "auto, eq. (15), T = 20 ms")
"""The same two auto steps with ``control_period=0.02`` (the sampled rows of
:mod:`hnbf.core.sampled`, formed by the compiled step of :mod:`hnbf.robots.lidar_jit` since
issue 23): ``--sampled`` times them beside the default four."""


def cluttered_world(rng: np.random.Generator) -> World:
    """5–25 circles and 0–4 walls inside a 5 m × 5 m box."""
    obstacles: list[Any] = [
        Circle(rng.uniform(-2.4, 2.4, 2), rng.uniform(0.05, 0.4))
        for _ in range(int(rng.integers(5, 26)))
    ]
    for _ in range(int(rng.integers(0, 5))):
        start = rng.uniform(-2.4, 2.4, 2)
        angle = rng.uniform(-math.pi, math.pi)
        end = start + rng.uniform(0.3, 1.5) * np.array([math.cos(angle), math.sin(angle)])
        obstacles.append(Segment(start, np.clip(end, -2.45, 2.45)))
    return World([*obstacles, *box_walls(-2.5, -2.5, 2.5, 2.5)])


def scenes(
    rng: np.random.Generator, beams: int, count: int
) -> list[tuple[LaserScan, np.ndarray, np.ndarray]]:
    """``count`` (scan, pose, u_nom) triples, each in its own random world."""
    model = LidarModel(beams=beams, noise_std=0.005, dropout=0.01, seed=int(rng.integers(2**31)))
    result: list[tuple[LaserScan, np.ndarray, np.ndarray]] = []
    while len(result) < count:
        world = cluttered_world(rng)
        pose = np.array([*rng.uniform(-2.2, 2.2, 2), rng.uniform(-math.pi, math.pi)])
        if world.distance(pose[:2]) < CLEARANCE:
            continue
        u_nom = np.array([rng.uniform(0.1, 0.22), rng.uniform(-1.0, 1.0)])
        result.append((model.scan(world, pose), pose, u_nom))
    return result


class _Pipeline:
    """One pipeline's filter and its samples [ns]."""

    def __init__(self, name: str) -> None:
        self.name = name
        self.between_scans = name.startswith("auto, eq. (15)")
        backend = "auto" if name.startswith("auto") else name
        self.lidar = LidarSafetyFilter(
            NID_OFFSET, SAFE_DISTANCE, input_bounds=TURTLEBOT3_INPUT_BOUNDS, backend=backend,
            control_period=0.02 if name.endswith("T = 20 ms") else None,
            memory=None,  # the scenes are unrelated worlds: nothing to remember across them
        )  # fmt: skip
        self.samples: list[int] = []
        self.constrained: list[int] = []
        self.failures = 0

    def time(
        self,
        index: int,
        scan: LaserScan,
        pose: np.ndarray,
        moved: np.ndarray,
        u_nom: np.ndarray,
        repeats: int,
    ) -> None:
        """Time ``repeats`` steps on one scene (after one untimed warm-up step)."""
        lidar = self.lidar
        if self.between_scans:
            lidar.update_scan(scan, pose, time=float(index))
        try:
            lidar.filter(scan, u_nom)  # warm-up: imports, geometry tables
        except SolverError:
            self.failures += 1  # the backend failed on this scene: leave it out
            return
        fresh = (
            [scan] * repeats if self.between_scans else [fresh_scan(scan) for _ in range(repeats)]
        )
        gc.disable()
        try:
            for item in fresh:
                if self.between_scans:
                    start = time.perf_counter_ns()
                    result = lidar.filter_at(moved, u_nom)
                    end = time.perf_counter_ns()
                else:
                    start = time.perf_counter_ns()
                    result = lidar.filter(item, u_nom)
                    end = time.perf_counter_ns()
                self.samples.append(end - start)
                # Changed by more than the solvers' tolerances: the QP had binding rows.
                if float(np.abs(result.u - u_nom).max()) > 1e-6:
                    self.constrained.append(end - start)
        finally:
            gc.enable()

    def summary(self) -> dict[str, Any]:
        median, p99 = median_p99_us(self.samples)
        return {
            "pipeline": self.name,
            "median_us": median,
            "p99_us": p99,
            "constrained_median_us": (
                median_p99_us(self.constrained)[0] if self.constrained else None
            ),
            "constrained_share": len(self.constrained) / len(self.samples),
            "samples": len(self.samples),
            "failed_scenes": self.failures,
        }


def _warm_up(rng: np.random.Generator, steps: int = 2000) -> None:
    """Run untimed steps first: imports, NumPy's first-call paths and the CPU clock settle."""
    cases = scenes(rng, 360, 20)
    lidar = LidarSafetyFilter(NID_OFFSET, SAFE_DISTANCE, input_bounds=TURTLEBOT3_INPUT_BOUNDS)
    lidar.update_scan(cases[0][0], cases[0][1], time=0.0)
    for step in range(steps):
        scan, pose, u_nom = cases[step % len(cases)]
        lidar.filter(scan, u_nom)
        lidar.filter_at(pose, u_nom)


def run(
    out_dir: Path | None = None,
    *,
    beams: tuple[int, ...] = BEAMS,
    pipelines: tuple[str, ...] = PIPELINES,
    scene_count: int = 100,
    repeats: int = 40,
    cvxopt_repeats: int = 3,
    seed: int = 0,
) -> list[dict[str, Any]]:
    """Time a full LIDAR filter step for each beam count and pipeline.

    Args:
        out_dir: if given, ``lidar.json`` and ``lidar.md`` (the table) go there.
        beams: beam counts per scan.
        pipelines: subset of :data:`PIPELINES`.
        scene_count: random scenes per beam count.
        repeats: timed steps per scene (fresh LaserScan objects).
        cvxopt_repeats: timed steps per scene for the (slow) cvxopt pipeline.
        seed: seed of the scene generator.

    Returns:
        One dict per (beams, pipeline) with ``median_us``, ``p99_us``,
        ``constrained_median_us``, ``constrained_share``, ``ratio_to_cvxopt`` and
        ``ratio_to_360`` (None where the reference was not measured).
    """
    rng = np.random.default_rng(seed)
    motion = np.random.default_rng(seed + 1)
    _warm_up(np.random.default_rng(seed + 2))
    results: list[dict[str, Any]] = []
    for count in beams:
        logger.info("timing %d beams", count)
        cases = scenes(rng, count, scene_count)
        timers = [_Pipeline(name) for name in pipelines]
        # Scene by scene, every pipeline in turn: load from other processes on a shared
        # machine then falls on all pipelines alike.
        for index, (scan, pose, u_nom) in enumerate(cases):
            # Odometry has moved on since the scan (about 2 cm and 3° within 200 ms).
            moved = pose + np.array([*motion.normal(0.0, 0.02, 2), motion.normal(0.0, 0.05)])
            # Rotate the order, so no pipeline always meets a scene first (cold caches).
            shift = index % len(timers)
            for timer in timers[shift:] + timers[:shift]:
                timer.time(
                    index,
                    scan,
                    pose,
                    moved,
                    u_nom,
                    cvxopt_repeats if timer.name == "cvxopt" else repeats,
                )
        measured = []
        for timer in timers:
            entry = timer.summary()
            entry["beams"] = count
            measured.append(entry)
        reference = next((e["median_us"] for e in measured if e["pipeline"] == "cvxopt"), None)
        for entry in measured:
            entry["ratio_to_cvxopt"] = None if reference is None else reference / entry["median_us"]
        results.extend(measured)
    for entry in results:
        base = next(
            (
                e["median_us"]
                for e in results
                if e["beams"] == 360 and e["pipeline"] == entry["pipeline"]
            ),
            None,
        )
        entry["ratio_to_360"] = None if base is None else entry["median_us"] / base
    write_results(out_dir, "lidar", results, markdown_table(results))
    return results


def markdown_table(results: list[dict[str, Any]]) -> str:
    """The results as a markdown table, with the CPU in the header."""
    lines = [
        f"Full LIDAR filter step (Alg. 2); CPU: {cpu_model()}; Python "
        f"{platform.python_version()}, NumPy {np.__version__}; µs per step.",
        "",
        "| beams | pipeline | median µs | p99 µs | constrained µs | constrained share "
        "| × cvxopt | ÷ 360 |",
        "|---:|---|---:|---:|---:|---:|---:|---:|",
    ]

    def number(value: float | None, digits: int = 1) -> str:
        return "–" if value is None else f"{value:.{digits}f}"

    for entry in results:
        lines.append(
            f"| {entry['beams']} | {entry['pipeline']} | {entry['median_us']:.1f} | "
            f"{entry['p99_us']:.1f} | {number(entry['constrained_median_us'])} | "
            f"{100 * entry['constrained_share']:.0f} % | {number(entry['ratio_to_cvxopt'])} | "
            f"{number(entry['ratio_to_360'], 2)} |"
        )
    failed = sum(entry["failed_scenes"] for entry in results)
    if failed:
        lines += ["", f"{failed} scene(s) left out because the backend failed on them."]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> None:
    """Command line: run the benchmark and print the markdown table (``--sampled`` adds
    :data:`SAMPLED_PIPELINES`)."""
    from benchmarks import QUICK

    args = list(sys.argv[1:] if argv is None else argv)
    runner = run
    if "--sampled" in args:
        args.remove("--sampled")
        runner = partial(run, pipelines=PIPELINES + SAMPLED_PIPELINES)
    command_line(__doc__.splitlines()[0], QUICK["lidar"], runner, markdown_table, args)


if __name__ == "__main__":
    main()
