"""IR-SIM at 5 Hz: the continuous-time LIDAR filter against the sampled-data one (issue 20).

`IR-SIM <https://github.com/hanruihua/ir-sim>`_ (``ir-sim`` on the package index, import name
``irsim``; measured with 2.12.0) is a peer 2D robot simulator. It is **not** a dependency of
hnbf: install it next to hnbf in a separate environment and run this script from the checkout:

.. code-block:: bash

    python -m venv /tmp/irsim-venv
    /tmp/irsim-venv/bin/pip install ir-sim==2.12.0 -e .
    MPLBACKEND=Agg /tmp/irsim-venv/bin/python -m benchmarks.irsim_sampled --out out/irsim

Without ``irsim`` the script prints how to install it and exits with status 2.

**The runs.** A differential-drive robot (IR-SIM ``kinematics: diff``, a circle of radius
0.105 m) carries IR-SIM's ``lidar2d`` (361 beams over 360°, 1° apart, range 3.5 m, no noise)
in a walled room. Two sets of speed limits: ``irsim``, IR-SIM's default ``diff`` robot
(|v| ≤ 1 m/s, |ω| ≤ 1 rad/s), and ``turtlebot3`` (|v| ≤ 0.22 m/s, |ω| ≤ 2.84 rad/s), the same
limits in IR-SIM's ``vel_min``/``vel_max`` and in the filter's ``input_bounds``. Control runs
at 5 Hz: IR-SIM's ``step_time`` is 0.2 s, each step reads IR-SIM's scan as a
:class:`hnbf.LaserScan` (:func:`hnbf.integrations.irsim.scan_of`), filters the nominal command
with :class:`hnbf.LidarSafetyFilter`
(NID offset l = 0.05 m, d = 0.2 m, α(h) = γh³) and applies the filtered (v, ω) in IR-SIM for
the whole step. Three scenes, a few seeds (start poses) each:

* ``posts``: go to a goal 6.6 m away through six random posts (radius 0.1–0.2 m) in an
  8 m × 4 m room; nominal a proportional go-to-goal on the NID point, scaled into the limits;
* ``wall``: drive at the wall 1.2 m ahead (heading within ±0.7 rad of it) at full speed along
  a path of constant curvature |κ| ≤ 0.1 /m (ω = κv);
* ``reverse``: the same, reversing into the wall 1.2 m behind, |κ| ≤ 0.3 /m.

Every run is made twice per γ ∈ {1e2, 1e4}: ``control_period=None`` (the paper's
continuous-time rows) and ``control_period=0.2`` (the held-interval rows of
:mod:`hnbf.core.sampled`); latency 0, since IR-SIM scans at the state the command is computed
from.

**The integration.** ``--integrator exact`` moves the robot along the exact arc of
the held unicycle command (the zero-order hold the sampled rows assume) and hands the pose to
IR-SIM in its ``external`` step mode, which then updates the geometry, the scan and the
collision flags; ``--integrator euler`` lets IR-SIM integrate the command itself
(``env.step([v, ω])``, whose ``differential_kinematics`` is one forward-Euler step of 0.2 s:
the position moves along the heading of the step's start), a plant the sampled rows do not
model. ``--integrator both`` (the default) runs both.

**The truth.** The true h is computed from IR-SIM's own obstacle geometry (the shapely
polygons and lines IR-SIM ray-casts and collides with), not from the scan: with
p = s + l (cos θ, sin θ), h = ρ² − d², ρ the distance from p to the nearest obstacle
(0 inside one), as hnbf's h = min_i ‖p − m_i‖² − d². It is evaluated at every step and at
``--interior`` (default 19) evenly spaced instants inside each held interval, on the exact
arc of the held command from the step's state (with ``euler`` this is the arc a robot that
holds the command would follow from IR-SIM's pose, not IR-SIM's jump). The scan's frame and
beam order are checked against that geometry at the first step of every run: every valid
beam's point, put in the world with IR-SIM's pose, must lie on an obstacle boundary.

**Collisions** are IR-SIM's: ``collision_mode: unobstructed``, so a step counts when the
robot's body intersects an obstacle and the robot is not stopped by it. **Conservatism**:
the time to reach the goal (``posts``, centre within 0.15 m) and the distance the robot
centre travelled, Σ|v|T. **Statuses** are those of hnbf's results (``"recovering"``: h < 0
at the call, from the scan).

Writes into ``--out``: ``irsim_runs.csv`` (one row per run, with ``scan_gap``, the largest
|h from the scan − true h| at the calls with true h ≤ 0.1 m², and ``frame_error`` [m]),
``irsim_table.md`` (per robot, integrator, γ, filter and scene, over the seeds) and
``irsim_summary.md`` (the same over the scenes), and prints the summary.
"""

from __future__ import annotations

import argparse
import csv
import importlib
import itertools
import math
import sys
import tempfile
import time
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

import hnbf
from benchmarks.common import irsim_or_none
from hnbf.integrations import irsim as adapter

L, D, BODY = 0.05, 0.2, 0.105
"""NID offset l, safe distance d and body radius r [m] (d ≥ r + l)."""
ROBOTS = {"irsim": (1.0, 1.0), "turtlebot3": (0.22, 2.84)}
"""Limits (v̄ [m/s], ω̄ [rad/s]), |v| ≤ v̄ and |ω| ≤ ω̄: IR-SIM's default ``diff`` robot and
the TurtleBot3 Burger."""
PERIOD = 0.2
"""Control period T [s]: IR-SIM's step_time, 5 Hz."""
BEAMS, RANGE_MAX = 361, 3.5
GAMMAS = (1e2, 1e4)
PERIODS: tuple[float | None, ...] = (None, PERIOD)
SCENES = ("posts", "wall", "reverse")
HORIZON = {"posts": 60.0, "wall": 8.0, "reverse": 8.0}
"""Simulated time per scene [s]."""
GOAL_RADIUS = 0.15
"""A posts run arrives when the robot centre is this close to the goal [m]."""
ROOM = {"posts": (8.0, 4.0), "wall": (4.0, 4.0), "reverse": (4.0, 4.0)}
NEAR = 0.1
"""Calls with a true h at most this [m²] (ρ ≤ 0.37 m) count for ``scan_gap``."""
FRAME_TOLERANCE = 1e-6
"""Largest distance [m] of a valid beam's world point from an obstacle boundary."""

INSTALL = (
    "benchmarks.irsim_sampled needs IR-SIM (import name irsim), which is not an hnbf "
    "dependency. Install it into a separate environment together with hnbf:\n"
    "    python -m venv /tmp/irsim-venv\n"
    "    /tmp/irsim-venv/bin/pip install ir-sim==2.12.0 -e .\n"
    "    MPLBACKEND=Agg /tmp/irsim-venv/bin/python -m benchmarks.irsim_sampled --out out/irsim"
)


@dataclass(frozen=True)
class Scene:
    """One start: the room, the posts (x, y, radius), the start pose, the goal or command."""

    name: str
    seed: int
    posts: tuple[tuple[float, float, float], ...]
    start: tuple[float, float, float]
    goal: tuple[float, float] | None = None
    command: tuple[float, float] | None = None
    """A constant nominal (v/v̄, κ): a fraction of the speed limit and the curvature κ = ω/v
    [1/m] of the path, so that both robots drive the same path."""


@dataclass
class Run:
    """What one run measured."""

    scene: str
    seed: int
    robot: str
    integrator: str
    gamma: float
    period: float | None
    steps: int = 0
    min_h_steps: float = math.inf
    min_h_interval: float = math.inf
    min_h_scan: float = math.inf
    scan_gap: float = 0.0
    negative_steps: int = 0
    negative_intervals: int = 0
    collision_steps: int = 0
    distance: float = 0.0
    arrival_time: float | None = None
    frame_error: float = 0.0
    statuses: Counter[str] = field(default_factory=Counter)
    wall_time: float = 0.0

    @property
    def mode(self) -> str:
        return "continuous" if self.period is None else f"T = {self.period:g} s"


def _shapely() -> Any:
    """shapely, which IR-SIM installs (it is no hnbf dependency either)."""
    return importlib.import_module("shapely")


def make_scene(name: str, seed: int) -> Scene:
    """The start of scene ``name`` for ``seed`` (the same for every configuration)."""
    rng = np.random.default_rng([20, SCENES.index(name), seed])
    if name == "posts":
        posts: list[tuple[float, float, float]] = []
        while len(posts) < 6:
            x, y, r = rng.uniform(2.0, 6.0), rng.uniform(0.8, 3.2), rng.uniform(0.1, 0.2)
            if all(math.hypot(x - px, y - py) > r + pr + 0.55 for px, py, pr in posts):
                posts.append((x, y, r))
        start = (0.7, rng.uniform(1.2, 2.8), rng.uniform(-0.5, 0.5))
        goal = (7.3, rng.uniform(1.2, 2.8))
        return Scene(name, seed, tuple(posts), start, goal=goal)
    if name == "wall":  # the east wall x = 4 is 1.2 m ahead
        start = (2.8, rng.uniform(1.5, 2.5), rng.uniform(-0.7, 0.7))
        return Scene(name, seed, (), start, command=(1.0, rng.uniform(-0.1, 0.1)))
    if name == "reverse":  # the west wall x = 0 is 1.2 m behind
        start = (1.2, rng.uniform(1.5, 2.5), rng.uniform(-0.7, 0.7))
        return Scene(name, seed, (), start, command=(-1.0, rng.uniform(-0.3, 0.3)))
    raise ValueError(f"scene: got {name!r}, expected one of {SCENES}")


def world_yaml(scene: Scene, limits: tuple[float, float]) -> str:
    """IR-SIM's world file of ``scene``: the room as one closed linestring, posts as circles."""
    v_max, w_max = limits
    width, height = ROOM[scene.name]
    x, y, theta = (float(value) for value in scene.start)
    lines = [
        "world:",
        f"  width: {width}",
        f"  height: {height}",
        f"  step_time: {PERIOD}",
        f"  sample_time: {PERIOD}",
        "  offset: [0, 0]",
        "  collision_mode: 'unobstructed'",  # count collisions, do not freeze the robot
        "  control_mode: 'auto'",
        "robot:",
        "  - kinematics: {name: 'diff'}",
        f"    shape: {{name: 'circle', radius: {BODY}}}",
        f"    state: [{x!r}, {y!r}, {theta!r}]",
        f"    vel_min: [{-v_max}, {-w_max}]",
        f"    vel_max: [{v_max}, {w_max}]",
        "    sensors:",
        "      - name: 'lidar2d'",
        "        range_min: 0.0",
        f"        range_max: {RANGE_MAX}",
        f"        angle_range: {2.0 * math.pi!r}",
        f"        number: {BEAMS}",
        "        noise: False",
        "obstacle:",
        "  - shape: {name: 'linestring', vertices: "
        f"[[0, 0], [{width}, 0], [{width}, {height}], [0, {height}], [0, 0]]}}",
        "    state: [0, 0, 0]",
    ]
    for px, py, radius in ((float(value) for value in post) for post in scene.posts):
        lines += [
            f"  - shape: {{name: 'circle', radius: {radius!r}}}",
            f"    state: [{px!r}, {py!r}, 0]",
        ]
    return "\n".join(lines) + "\n"


def held_arc(state: np.ndarray, u: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Poses (len(s), 3) after holding u = (v, ω) for times ``s`` from ``state``, exactly."""
    x, y, theta = state
    v, omega = u
    heading = theta + omega * s
    if abs(omega) * float(np.max(s, initial=0.0)) > 1e-9:
        dx = v / omega * (np.sin(heading) - math.sin(theta))
        dy = -v / omega * (np.cos(heading) - math.cos(theta))
    else:  # straight (to second order in ω s)
        mid = theta + 0.5 * omega * s
        dx, dy = v * s * np.cos(mid), v * s * np.sin(mid)
    return np.column_stack((x + dx, y + dy, heading))


def true_h(poses: np.ndarray, obstacles: Any) -> np.ndarray:
    """h = ρ² − d² of the NID points of ``poses``, ρ their distance to IR-SIM's obstacles."""
    shapely = _shapely()

    p = poses[:, :2] + L * np.column_stack((np.cos(poses[:, 2]), np.sin(poses[:, 2])))
    rho = shapely.distance(shapely.points(p), obstacles)
    return np.asarray(rho * rho - D * D, dtype=float)


def frame_error(laser_scan: Any, state: np.ndarray, boundaries: Any) -> float:
    """Largest distance [m] of the scan's points, put in the world, from an obstacle boundary."""
    shapely = _shapely()

    z = np.asarray(laser_scan.points(), dtype=float)
    if z.size == 0:
        return 0.0
    c, s = math.cos(state[2]), math.sin(state[2])
    world = np.column_stack(
        (state[0] + c * z[:, 0] - s * z[:, 1], state[1] + s * z[:, 0] + c * z[:, 1])
    )
    return float(np.max(shapely.distance(shapely.points(world), boundaries)))


def go_to_goal(
    state: np.ndarray, goal: tuple[float, float], limits: tuple[float, float], gain: float = 1.0
) -> np.ndarray:
    """Proportional control of the NID point to ``goal``, scaled into the speed limits."""
    v_max, w_max = limits
    theta = float(state[2])
    c, s = math.cos(theta), math.sin(theta)
    p = state[:2] + L * np.array((c, s))
    p_dot = gain * (np.asarray(goal) - p)
    v = c * p_dot[0] + s * p_dot[1]
    omega = (-s * p_dot[0] + c * p_dot[1]) / L
    scale = min(1.0, v_max / max(abs(v), 1e-12), w_max / max(abs(omega), 1e-12))
    return np.array((v * scale, omega * scale))


def run_one(
    irsim: Any,
    scene: Scene,
    robot_name: str,
    gamma: float,
    period: float | None,
    integrator: str,
    interior: int,
    folder: Path,
    horizon: float | None = None,
) -> Run:
    """One run of ``scene`` under one configuration; see the module docstring."""
    shapely = _shapely()

    limits = ROBOTS[robot_name]
    world = folder / f"{scene.name}_{scene.seed}_{robot_name}.yaml"
    world.write_text(world_yaml(scene, limits), encoding="utf-8")
    external = integrator == "exact"
    env = irsim.make(
        str(world),
        headless=True,
        log_level="ERROR",
        step_mode="external" if external else "internal",
    )
    robot = env.robot
    geometries = [obstacle.geometry for obstacle in env.obstacle_list]
    obstacles = shapely.union_all(geometries)
    boundaries = shapely.union_all(
        [g if g.geom_type == "LineString" else g.boundary for g in geometries]
    )
    lidar = hnbf.LidarSafetyFilter(
        L,
        D,
        gamma=gamma,
        input_bounds=((-limits[0], -limits[1]), limits),
        robot_radius=BODY,
        control_period=period,
    )
    result = Run(scene.name, scene.seed, robot_name, integrator, gamma, period)
    s_inner = PERIOD * np.arange(1, interior + 1) / (interior + 1)
    n_steps = round((HORIZON[scene.name] if horizon is None else horizon) / PERIOD)
    started = time.perf_counter()
    for k in range(n_steps):
        state = np.array(robot.state[:3, 0], dtype=float)
        laser_scan = adapter.scan_of(robot, time=k * PERIOD)
        if k == 0:
            result.frame_error = frame_error(laser_scan, state, boundaries)
            if result.frame_error > FRAME_TOLERANCE:
                raise RuntimeError(
                    f"IR-SIM's scan does not match its geometry: a beam's point lies "
                    f"{result.frame_error:.3g} m off every obstacle (frame or beam order)"
                )
        if scene.command is None:
            assert scene.goal is not None
            u_nom = go_to_goal(state, scene.goal, limits)
        else:
            fraction, curvature = scene.command
            v_nom = fraction * limits[0]
            u_nom = np.array((v_nom, curvature * v_nom))
        filtered = lidar.filter(laser_scan, u_nom, time=k * PERIOD)
        u = np.asarray(filtered.u, dtype=float)
        result.statuses[filtered.status] += 1
        result.min_h_scan = min(result.min_h_scan, float(filtered.h))

        h_step = float(true_h(state[None, :], obstacles)[0])
        h_inner = float(np.min(true_h(held_arc(state, u, s_inner), obstacles)))
        result.min_h_steps = min(result.min_h_steps, h_step)
        if h_step <= NEAR:
            result.scan_gap = max(result.scan_gap, abs(float(filtered.h) - h_step))
        result.min_h_interval = min(result.min_h_interval, h_inner)
        result.negative_steps += h_step < 0.0
        result.negative_intervals += h_inner < 0.0
        result.distance += abs(float(u[0])) * PERIOD

        if external:  # the exact zero-order hold, handed to IR-SIM
            end = held_arc(state, u, np.array([PERIOD]))[0]
            end[2] = math.atan2(math.sin(end[2]), math.cos(end[2]))
            robot.set_state(end.tolist())
            env.step()
        else:  # IR-SIM's own forward-Euler step of the command
            env.step(u.tolist())
        result.steps += 1
        result.collision_steps += bool(robot.collision)
        position = np.asarray(robot.state[:2, 0], dtype=float)
        if scene.goal is not None and np.hypot(*(position - scene.goal)) < GOAL_RADIUS:
            result.arrival_time = (k + 1) * PERIOD
            break
    final = np.array(robot.state[:3, 0], dtype=float)
    h_final = float(true_h(final[None, :], obstacles)[0])
    result.min_h_steps = min(result.min_h_steps, h_final)
    result.negative_steps += h_final < 0.0
    result.wall_time = time.perf_counter() - started
    return result


def run_all(
    irsim: Any,
    scenes: list[Scene],
    robots: tuple[str, ...] = tuple(ROBOTS),
    gammas: tuple[float, ...] = GAMMAS,
    periods: tuple[float | None, ...] = PERIODS,
    integrators: tuple[str, ...] = ("exact",),
    interior: int = 19,
    horizon: float | None = None,
) -> list[Run]:
    """Every scene under every (robot, integrator, γ, control_period)."""
    runs = []
    with tempfile.TemporaryDirectory(prefix="hnbf-irsim-") as folder:
        for robot, integrator, gamma, period, scene in itertools.product(
            robots, integrators, gammas, periods, scenes
        ):
            runs.append(
                run_one(
                    irsim,
                    scene,
                    robot,
                    gamma,
                    period,
                    integrator,
                    interior,
                    Path(folder),
                    horizon,
                )
            )
    return runs


def _statuses(counter: Counter[str]) -> str:
    return ", ".join(f"{name} {count}" for name, count in sorted(counter.items()))


def _row(group: list[Run], cells: list[str]) -> str:
    statuses: Counter[str] = Counter()
    for r in group:
        statuses.update(r.statuses)
    posts = [r for r in group if r.scene == "posts"]
    times = [r.arrival_time for r in posts if r.arrival_time is not None]
    arrived = f"{len(times)}/{len(posts)}" if posts else "–"
    mean_time = f"{np.mean(times):.1f}" if times else "–"
    return (
        "| " + " | ".join(cells) + f" | {len(group)} "
        f"| {min(r.min_h_steps for r in group):+.4f} "
        f"| {min(r.min_h_interval for r in group):+.4f} "
        f"| {sum(r.negative_steps for r in group)} "
        f"| {sum(r.negative_intervals for r in group)} "
        f"| {sum(r.collision_steps for r in group)} ({sum(r.collision_steps > 0 for r in group)}) "
        f"| {arrived} | {mean_time} "
        f"| {np.mean([r.distance for r in group]):.2f} | {_statuses(statuses)} |"
    )


COLUMNS = (
    "runs | min h steps [m²] | min h inside [m²] | steps h < 0 | intervals h < 0 "
    "| collision steps (runs) | posts arrived | time to goal [s] | distance [m] | statuses"
)


def table(runs: list[Run], by_scene: bool = True) -> str:
    """The markdown table over seeds: a row per (robot, integrator, γ, filter), and per scene
    when ``by_scene``."""

    def key(r: Run) -> tuple[Any, ...]:
        head = (list(ROBOTS).index(r.robot), r.integrator, r.gamma, r.period is not None)
        return (*head, SCENES.index(r.scene)) if by_scene else head

    names = "robot | integrator | γ | filter" + (" | scene" if by_scene else "")
    header = f"| {names} | {COLUMNS} |\n|" + "---|" * (names.count("|") + COLUMNS.count("|") + 2)
    rows = []
    for value in sorted({key(r) for r in runs}):
        group = [r for r in runs if key(r) == value]
        first = group[0]
        cells = [first.robot, first.integrator, f"{first.gamma:g}", first.mode]
        rows.append(_row(group, cells + ([first.scene] if by_scene else [])))
    return header + "\n" + "\n".join(rows) + "\n"


def write(runs: list[Run], out: Path) -> list[Path]:
    """``irsim_runs.csv``, ``irsim_table.md`` (per scene) and ``irsim_summary.md`` in ``out``."""
    out.mkdir(parents=True, exist_ok=True)
    csv_path = out / "irsim_runs.csv"
    names = sorted({name for r in runs for name in r.statuses})
    with csv_path.open("w", newline="", encoding="utf-8") as handle:
        writer = csv.writer(handle)
        writer.writerow(
            [
                "scene",
                "seed",
                "robot",
                "integrator",
                "gamma",
                "control_period",
                "steps",
                "min_h_steps",
                "min_h_interval",
                "min_h_scan",
                "scan_gap",
                "negative_steps",
                "negative_intervals",
                "collision_steps",
                "distance",
                "arrival_time",
                "frame_error",
                *[f"status_{name}" for name in names],
                "wall_time",
            ]
        )
        for r in runs:
            writer.writerow(
                [
                    r.scene,
                    r.seed,
                    r.robot,
                    r.integrator,
                    r.gamma,
                    "" if r.period is None else r.period,
                    r.steps,
                    f"{r.min_h_steps:.6g}",
                    f"{r.min_h_interval:.6g}",
                    f"{r.min_h_scan:.6g}",
                    f"{r.scan_gap:.3g}",
                    r.negative_steps,
                    r.negative_intervals,
                    r.collision_steps,
                    f"{r.distance:.4f}",
                    "" if r.arrival_time is None else r.arrival_time,
                    f"{r.frame_error:.3g}",
                    *[r.statuses.get(name, 0) for name in names],
                    f"{r.wall_time:.3f}",
                ]
            )
    paths = [csv_path, out / "irsim_table.md", out / "irsim_summary.md"]
    paths[1].write_text(table(runs), encoding="utf-8")
    paths[2].write_text(table(runs, by_scene=False), encoding="utf-8")
    return paths


def main(argv: list[str] | None = None) -> int:
    """Command line: run, write the CSV and the table, print the table."""
    parser = argparse.ArgumentParser(
        prog="python -m benchmarks.irsim_sampled",
        description="IR-SIM at 5 Hz: continuous-time vs sampled-data LIDAR filter.",
    )
    parser.add_argument("--out", type=Path, default=Path("out/irsim"), help="output folder")
    parser.add_argument("--seeds", type=int, default=3, help="start poses per scene")
    parser.add_argument(
        "--integrator",
        choices=("exact", "euler", "both"),
        default="both",
        help="exact zero-order hold handed to IR-SIM, IR-SIM's own Euler step, or both",
    )
    parser.add_argument(
        "--interior", type=int, default=19, help="instants checked inside each held interval"
    )
    parser.add_argument("--scenes", nargs="+", choices=SCENES, default=list(SCENES))
    parser.add_argument("--robots", nargs="+", choices=tuple(ROBOTS), default=list(ROBOTS))
    args = parser.parse_args(argv)
    irsim = irsim_or_none(INSTALL)
    if irsim is None:
        return 2
    integrators = ("exact", "euler") if args.integrator == "both" else (args.integrator,)
    scenes = [make_scene(name, seed) for name in args.scenes for seed in range(args.seeds)]
    started = time.perf_counter()
    runs = run_all(
        irsim, scenes, tuple(args.robots), integrators=integrators, interior=args.interior
    )
    elapsed = time.perf_counter() - started
    written = write(runs, args.out)
    print(table(runs, by_scene=False))
    print(f"IR-SIM {irsim.__version__}, {len(runs)} runs in {elapsed:.1f} s")
    for path in written:
        print(f"  wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
