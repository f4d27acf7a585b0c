"""How far practice is from the guarantee with moving obstacles (issue 14): the gap table.

Each run is a TurtleBot3-like unicycle (NID offset l = 0.05 m, d = 0.2 m, body radius 0.105 m,
|v| ≤ 0.22 m/s, |ω| ≤ 2.84 rad/s) driving across a 6 m × 4 m walled room to a goal, among three
circles (radius 0.15–0.3 m) that move at one constant speed in random directions (through the
walls, which only the robot sees). A 360-beam LIDAR (range 3.5 m, no noise) scans every 0.2 s
at the true positions at scan time; the filter (``update_scan`` + ``filter_at``, control every
``--dt`` s) gets, per row of the table,

* ``static``: no velocities, the paper's treatment (the world frozen between scans);
* ``true``: the true velocity of every hit point (the circle's; 0 for walls), robot frame;
* ``estimated``: :func:`hnbf.robots.scan_velocity.estimate_point_velocities` from the previous scan.

Columns: collision rate (the body overlaps a circle at its true position at that time, or a
wall), runs with at least one inadmissible jump (a scan that puts p closer than d to a point,
h^k(x(τ_k)) < 0), and stalls (no goal and no collision within the horizon). The guarantee
holds only for exact velocities, admissible jumps and an obstacle the robot can outrun.

Run ``python -m benchmarks.moving_gap [--runs 200] [--dt 0.02] [--horizon 30] [--speeds ...]
[--out FILE]``:
prints the markdown table (and writes it to ``--out``).
"""

from __future__ import annotations

import argparse
import math
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

import hnbf
from hnbf.apps.sim.lidar import cast_rays
from hnbf.apps.sim.world import Circle, World, box_walls
from hnbf.robots.lidar import TURTLEBOT3_INPUT_BOUNDS
from hnbf.robots.scan_velocity import estimate_point_velocities

SPEEDS = (0.0, 0.1, 0.2, 0.4)
TREATMENTS = ("static", "true", "estimated")
L, D, BODY, PERIOD = 0.05, 0.2, 0.105, 0.2
ANGLES = np.linspace(0.0, 2.0 * math.pi, 360, endpoint=False)
WALLS = box_walls(-1.0, -2.0, 5.0, 2.0)
WALL_WORLD = World(WALLS)


@dataclass(frozen=True)
class Outcome:
    """One run: collided, had an inadmissible jump, stalled."""

    collided: bool
    inadmissible: bool
    stalled: bool


def _scene(rng: np.random.Generator, speed: float) -> tuple[np.ndarray, ...]:
    start = np.array([0.0, rng.uniform(-1.5, 1.5), 0.0])
    goal = np.array([4.0, rng.uniform(-1.5, 1.5)])
    while True:
        centers = np.column_stack((rng.uniform(1.0, 3.5, 3), rng.uniform(-1.8, 1.8, 3)))
        radii = rng.uniform(0.15, 0.3, 3)
        if (np.hypot(*(centers - start[:2]).T) > radii + 0.5).all():
            break
    heading = rng.uniform(0.0, 2.0 * math.pi, 3)
    velocities = speed * np.column_stack((np.cos(heading), np.sin(heading)))
    return start, goal, centers, radii, velocities


def _scan(
    state: np.ndarray, centers: np.ndarray, radii: np.ndarray, velocities: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Robot-frame points and their true robot-frame velocities."""
    world = World([*WALLS, *(Circle(c, r) for c, r in zip(centers, radii, strict=True))])
    ranges = cast_rays(world, state[:2], ANGLES + state[2], 3.5)
    hit = np.isfinite(ranges)
    local = np.column_stack((ranges[hit] * np.cos(ANGLES[hit]), ranges[hit] * np.sin(ANGLES[hit])))
    c, s = math.cos(state[2]), math.sin(state[2])
    points = state[:2] + local @ np.array([[c, -s], [s, c]]).T
    speeds = np.zeros_like(points)
    for center, radius, velocity in zip(centers, radii, velocities, strict=True):
        on = np.abs(np.hypot(*(points - center).T) - radius) < 1e-6
        speeds[on] = velocity
    return local, speeds @ np.array([[c, -s], [s, c]])  # rows R(−θ) v


def run(seed: int, speed: float, treatment: str, dt: float, horizon: float) -> Outcome:
    """One scenario (see the module docstring)."""
    rng = np.random.default_rng(seed)
    state, goal, centers0, radii, velocities = _scene(rng, speed)
    lidar = hnbf.LidarSafetyFilter(L, D, input_bounds=TURTLEBOT3_INPUT_BOUNDS, robot_radius=BODY)
    previous: tuple[np.ndarray, np.ndarray] | None = None
    scan_every = round(PERIOD / dt)
    for step in range(round(horizon / dt)):
        t = step * dt
        centers = centers0 + velocities * t
        if step % scan_every == 0:
            points, speeds = _scan(state, centers, radii, velocities)
            given: np.ndarray | None = None
            if treatment == "true":
                given = speeds
            elif treatment == "estimated":
                given = np.zeros_like(points)
                if previous is not None:
                    given = estimate_point_velocities(
                        previous[0], points, PERIOD, previous_pose=previous[1], current_pose=state
                    ).velocities
            lidar.update_scan(points, state, time=t, velocities=given, warn=False)
            previous = (points, state.copy())
        c, s = math.cos(state[2]), math.sin(state[2])
        p = state[:2] + L * np.array([c, s])
        wish = goal - p
        norm = float(np.hypot(*wish))
        if norm < 0.15:
            return Outcome(False, _inadmissible(lidar), False)
        wish *= min(1.0, 0.22 / norm)
        u_nom = [c * wish[0] + s * wish[1], (-s * wish[0] + c * wish[1]) / L]
        u = lidar.filter_at(state, u_nom, time=t).u
        state = state + dt * np.array([u[0] * c, u[0] * s, u[1]])
        gaps = np.hypot(*(state[:2] - (centers0 + velocities * (t + dt))).T) - radii
        if gaps.min() < BODY or WALL_WORLD.distance(state[:2]) < BODY:
            return Outcome(True, _inadmissible(lidar), False)
    return Outcome(False, _inadmissible(lidar), True)


def _inadmissible(lidar: hnbf.LidarSafetyFilter) -> bool:
    return any(jump.admissible is False for jump in lidar.jumps)


def table(runs: int, dt: float, horizon: float, speeds: tuple[float, ...] = SPEEDS) -> str:
    """The markdown gap table: one row per (speed, treatment)."""
    lines = [
        "| obstacle speed [m/s] | velocities | collisions | runs with an inadmissible jump "
        "| stalls |",
        "| --- | --- | --- | --- | --- |",
    ]
    for speed in speeds:
        for treatment in TREATMENTS:
            outcomes = [run(seed, speed, treatment, dt, horizon) for seed in range(runs)]
            rate = [
                sum(getattr(o, key) for o in outcomes) / runs for key in Outcome.__annotations__
            ]
            lines.append(
                f"| {speed:g} | {treatment} | {100 * rate[0]:.1f} % | {100 * rate[1]:.1f} % "
                f"| {100 * rate[2]:.1f} % |"
            )
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=200)
    parser.add_argument("--dt", type=float, default=0.02)
    parser.add_argument("--horizon", type=float, default=30.0)
    parser.add_argument("--out", type=Path, default=None)
    parser.add_argument("--speeds", type=float, nargs="+", default=list(SPEEDS))
    options = parser.parse_args()
    start = time.perf_counter()
    text = table(options.runs, options.dt, options.horizon, tuple(options.speeds))
    footer = (
        f"\n\n{options.runs} runs per row, control every {options.dt:g} s, horizon "
        f"{options.horizon:g} s ({time.perf_counter() - start:.0f} s to compute)."
    )
    print(text + footer)
    if options.out is not None:
        options.out.write_text(text + footer + "\n", encoding="utf-8")


if __name__ == "__main__":
    main()
