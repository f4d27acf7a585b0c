"""What the sampled-data margin costs, and what it buys (issue 20): the conservatism table.

Each run is a unicycle (NID offset l = 0.05 m, d = 0.2 m, |ω| ≤ 2.84 rad/s, |v| ≤ v̄) driving
across a 6 m × 4 m walled room to a goal among four static posts (radius 0.15–0.3 m). Every
control step, every T seconds, it scans (720 beams, 3.5 m, no noise) at its true pose, filters
the go-to-goal nominal with ``LidarSafetyFilter(gamma=γ)`` (the paper's α = γh³) and holds the
command for T, integrated exactly (the unicycle's arc). The true h = ρ² − d², ρ the distance
from the NID point to the nearest surface, is checked at 8 points inside every held interval.

Per row (T, γ, v̄), the continuous filter (``control_period=None``) against the sampled one
(``control_period=T``), on the same layouts: runs whose true h went below 0 (and the least h),
runs that reached the goal (within 0.15 m) and their median time, stalls (neither goal nor
collision in 40 s), and the median closest approach ρ − d over the runs. h can also dip below
0 by the beam spacing alone (a surface between two beams); with 720 beams that is at most
about 2ρ(1 − cos 0.25°) ≈ 1e-5 m² at the distances here.

Run ``python -m benchmarks.sampled_cost [--runs 8] [--out FILE]``: prints the markdown table
(and writes it to ``--out``).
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
from hnbf.apps.sim.plant import integrate_unicycle
from hnbf.apps.sim.world import Circle, World, box_walls

L, D = 0.05, 0.2
ANGLES = np.linspace(-math.pi, math.pi, 720, endpoint=False)
WALLS = box_walls(-1.0, -2.0, 5.0, 2.0)
SUBSAMPLES = np.linspace(0.0, 1.0, 9)[1:]
PERIODS = (0.05, 0.1, 0.2)
GAMMAS = (1e2, 1e4)
SPEEDS = (0.22, 0.5, 1.0)
HORIZON = 40.0


@dataclass(frozen=True)
class Outcome:
    """One run: the least true h [m²], the time to goal [s] (None: not reached), whether it
    stalled, and the closest approach ρ − d [m]."""

    min_h: float
    goal_time: float | None
    stalled: bool
    closest: float


def layout(seed: int) -> tuple[np.ndarray, np.ndarray, World]:
    """Start pose, goal and the world of one seed."""
    rng = np.random.default_rng(seed)
    start = np.array([0.0, rng.uniform(-1.5, 1.5), 0.0])
    goal = np.array([4.0, rng.uniform(-1.5, 1.5)])
    while True:
        centers = np.column_stack((rng.uniform(1.0, 3.2, 4), rng.uniform(-1.6, 1.6, 4)))
        radii = rng.uniform(0.15, 0.3, 4)
        clear_start = np.hypot(*(centers - start[:2]).T) > radii + 0.6
        clear_goal = np.hypot(*(centers - goal).T) > radii + 0.6
        if clear_start.all() and clear_goal.all():
            break
    return (
        start,
        goal,
        World([*WALLS, *(Circle(c, r) for c, r in zip(centers, radii, strict=True))]),
    )


def run(seed: int, period: float, gamma: float, speed: float, sampled: bool) -> Outcome:
    """One run (see the module docstring)."""
    state, goal, world = layout(seed)
    lidar = hnbf.LidarSafetyFilter(
        L, D, gamma=gamma, input_bounds=((-speed, -2.84), (speed, 2.84)),
        control_period=period if sampled else None,
    )  # fmt: skip
    min_h, closest = math.inf, math.inf
    for step in range(round(HORIZON / period)):
        c, s = math.cos(state[2]), math.sin(state[2])
        p = state[:2] + L * np.array([c, s])
        wish = goal - p
        norm = float(np.hypot(*wish))
        if norm < 0.15:
            return Outcome(min_h, step * period, False, closest)
        ranges = cast_rays(world, state[:2], ANGLES + state[2], 3.5)
        hit = np.isfinite(ranges)
        local = np.column_stack(
            (ranges[hit] * np.cos(ANGLES[hit]), ranges[hit] * np.sin(ANGLES[hit]))
        )
        wish *= min(1.0, speed / norm)
        u_nom = (c * wish[0] + s * wish[1], (-s * wish[0] + c * wish[1]) / L)
        v, omega = lidar.filter(local, u_nom).u
        for fraction in SUBSAMPLES:
            pose = integrate_unicycle(state, (v, omega), fraction * period)
            rho = world.distance(pose[:2] + L * np.array([math.cos(pose[2]), math.sin(pose[2])]))
            min_h, closest = min(min_h, rho * rho - D * D), min(closest, rho - D)
        state = integrate_unicycle(state, (v, omega), period)
    return Outcome(min_h, None, True, closest)


def table(runs: int) -> str:
    """The markdown table: one row per (T, γ, v̄), continuous and sampled side by side."""
    lines = [
        "| T [s] | γ | v̄ [m/s] | h < 0 runs (continuous / sampled) | least h [m²] "
        "| goal reached | median time to goal [s] | stalls | median closest ρ − d [m] |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for period in PERIODS:
        for gamma in GAMMAS:
            for speed in SPEEDS:
                cells = []
                for sampled in (False, True):
                    outcomes = [run(seed, period, gamma, speed, sampled) for seed in range(runs)]
                    times = [o.goal_time for o in outcomes if o.goal_time is not None]
                    cells.append(
                        (
                            sum(o.min_h < 0.0 for o in outcomes),
                            min(o.min_h for o in outcomes),
                            len(times),
                            float(np.median(times)) if times else math.nan,
                            sum(o.stalled for o in outcomes),
                            float(np.median([o.closest for o in outcomes])),
                        )
                    )
                (a, b) = cells
                lines.append(
                    f"| {period:g} | {gamma:g} | {speed:g} | {a[0]} / {b[0]} "
                    f"| {a[1]:.4f} / {b[1]:.4f} | {a[2]} / {b[2]} | {a[3]:.1f} / {b[3]:.1f} "
                    f"| {a[4]} / {b[4]} | {a[5]:.3f} / {b[5]:.3f} |"
                )
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=8)
    parser.add_argument("--out", type=Path, default=None)
    options = parser.parse_args()
    start = time.perf_counter()
    text = table(options.runs)
    footer = (
        f"\n\n{options.runs} layouts per row (the same for both filters), each cell "
        f"continuous / sampled ({time.perf_counter() - start:.0f} s to compute)."
    )
    print(text + footer)
    if options.out is not None:
        options.out.write_text(text + footer + "\n", encoding="utf-8")


if __name__ == "__main__":
    main()
