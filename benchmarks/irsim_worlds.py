"""Nine IR-SIM worlds through :mod:`hnbf.integrations.irsim` (issue 24).

IR-SIM (``ir-sim``, import name ``irsim``) is not an hnbf dependency: install it next to hnbf
in a separate environment (``pip install -e ".[irsim]"``) and run

.. code-block:: bash

    MPLBACKEND=Agg python -m benchmarks.irsim_worlds --out out/irsim_worlds

Without ``irsim`` the script prints how to install it and exits with status 2.

Each world is driven twice by a goal-seeking nominal (a proportional go-to-goal on the NID
point, or a constant command into a wall), once as it is and once through
:class:`~hnbf.integrations.irsim.IrsimSafetyController` (NID offset l = 0.05 m, d = 0.2 m,
γ = 100, ``control_period`` = IR-SIM's ``step_time``, ``input_bounds`` = the robot's limits).
IR-SIM integrates the command itself (``env.step(action)``, its forward-Euler step) and
reports collisions (``collision_mode: unobstructed``: a step counts when the body intersects
an obstacle; the robot is not stopped). The robot is a ``diff`` disk of 0.105 m with
|v| ≤ 0.5 m/s, |ω| ≤ 2 rad/s and a ``lidar2d`` of 361 beams over 360°, 3.5 m, no noise, in a
6 m × 4 m walled room; control at 10 Hz unless the world says otherwise:

* ``circles``: three posts on the straight line to the goal;
* ``polygons``: a square and a triangle on it;
* ``corridor``: a corridor 1 m wide, half blocked by a box, the goal at its end;
* ``mount``: ``circles`` with the LIDAR 0.08 m ahead of the axle (IR-SIM ``offset``,
  the scan's ``sensor_pose``);
* ``lidar5hz``: ``circles`` at 20 Hz control with a 5 Hz LIDAR (``scan_period`` 0.2 s):
  between scans the stored one is moved by the pose, eq. (15);
* ``wall``: full speed at the east wall;
* ``reverse``: full speed backwards into the west wall;
* ``fov270``: ``circles`` with a 270° LIDAR (the 90° behind unseen);
* ``clutter``: twelve random posts (seed 24).

Clearance is the distance [m] between IR-SIM's body polygon and its obstacles' geometry,
at every step. Writes ``irsim_worlds.md`` (the table) into ``--out`` and prints it.
"""

from __future__ import annotations

import argparse
import importlib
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

L, D, BODY, GAMMA = 0.1, 0.25, 0.105, 1e4
"""NID offset l [m], safe distance d [m], body radius r [m] (d ≥ r + l), γ of α(h) = γh³."""
LIMITS = (0.5, 2.0)
"""(v̄ [m/s], ω̄ [rad/s]): |v| ≤ v̄, |ω| ≤ ω̄, in IR-SIM and in the filter."""
ROOM = (6.0, 4.0)
HORIZON = 20.0
"""Simulated time per run [s]."""
GOAL_RADIUS = 0.15
START, GOAL = (0.6, 2.0, 0.0), (5.4, 2.0)
CIRCLES = ((2.0, 2.08, 0.25), (3.4, 1.9, 0.2), (4.5, 2.1, 0.2))
WORLDS = (
    "circles",
    "polygons",
    "corridor",
    "mount",
    "lidar5hz",
    "wall",
    "reverse",
    "fov270",
    "clutter",
)

INSTALL = (
    "benchmarks.irsim_worlds needs IR-SIM (import name irsim), which is not an hnbf "
    "dependency. Install it next to hnbf in a separate environment:\n"
    "    python -m venv /tmp/irsim-venv\n"
    '    /tmp/irsim-venv/bin/pip install -e ".[irsim]"\n'
    "    MPLBACKEND=Agg /tmp/irsim-venv/bin/python -m benchmarks.irsim_worlds"
)


@dataclass(frozen=True)
class World:
    """One world: its obstacles (YAML lines), start, goal or constant command, and LIDAR."""

    name: str
    obstacles: tuple[str, ...]
    start: tuple[float, float, float] = START
    goal: tuple[float, float] | None = GOAL
    command: tuple[float, float] | None = None
    step_time: float = 0.1
    scan_period: float | None = None
    offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    angle_range: float = 2.0 * math.pi
    beams: int = 361


@dataclass
class Run:
    """What one run measured."""

    world: str
    filtered: bool
    steps: int = 0
    collision_steps: int = 0
    min_clearance: float = math.inf
    arrival_time: float | None = None
    scans: int = 0
    statuses: Counter[str] = field(default_factory=Counter)
    wall_time: float = 0.0


def _circle(x: float, y: float, radius: float) -> str:
    return f"  - {{shape: {{name: 'circle', radius: {radius!r}}}, state: [{x!r}, {y!r}, 0]}}"


def _polygon(vertices: list[tuple[float, float]]) -> str:
    points = ", ".join(f"[{x!r}, {y!r}]" for x, y in vertices)
    return f"  - {{shape: {{name: 'polygon', vertices: [{points}]}}, state: [0, 0, 0]}}"


def _line(vertices: list[tuple[float, float]]) -> str:
    points = ", ".join(f"[{x!r}, {y!r}]" for x, y in vertices)
    return f"  - {{shape: {{name: 'linestring', vertices: [{points}]}}, state: [0, 0, 0]}}"


def make_world(name: str) -> World:
    """World ``name`` of :data:`WORLDS` (see the module docstring)."""
    circles = tuple(_circle(*post) for post in CIRCLES)
    if name == "circles":
        return World(name, circles)
    if name == "polygons":
        square = _polygon([(2.2, 1.75), (2.8, 1.75), (2.8, 2.35), (2.2, 2.35)])
        triangle = _polygon([(4.0, 1.55), (4.6, 1.9), (4.0, 2.3)])
        return World(name, (square, triangle))
    if name == "corridor":
        walls = (_line([(1.0, 1.5), (5.8, 1.5)]), _line([(1.0, 2.5), (5.8, 2.5)]))
        block = _polygon([(3.0, 1.5), (3.3, 1.5), (3.3, 1.95), (3.0, 1.95)])
        return World(name, (*walls, block), start=(0.6, 1.8, 0.0), goal=(5.5, 1.7))
    if name == "mount":
        return World(name, circles, offset=(0.08, 0.0, 0.0))
    if name == "lidar5hz":
        return World(name, circles, step_time=0.05, scan_period=0.2)
    if name == "wall":  # the east wall x = 6 is 2.4 m ahead
        return World(name, (), start=(3.6, 2.0, 0.3), goal=None, command=(1.0, 0.0))
    if name == "reverse":  # the west wall x = 0 is 2 m behind
        return World(name, (), start=(2.0, 2.0, -0.2), goal=None, command=(-1.0, 0.0))
    if name == "fov270":
        return World(name, circles, angle_range=1.5 * math.pi, beams=271)
    if name == "clutter":
        rng = np.random.default_rng(24)
        posts: list[tuple[float, float, float]] = []
        while len(posts) < 12:
            x, y, r = rng.uniform(1.4, 4.8), rng.uniform(0.8, 3.2), rng.uniform(0.1, 0.2)
            if all(math.hypot(x - px, y - py) > r + pr + 0.5 for px, py, pr in posts):
                posts.append((float(x), float(y), float(r)))
        return World(name, tuple(_circle(*post) for post in posts))
    raise ValueError(f"world: got {name!r}, expected one of {WORLDS}")


def world_yaml(world: World) -> str:
    """IR-SIM's world file of ``world``: the room as one closed linestring plus its obstacles."""
    v_max, w_max = LIMITS
    width, height = ROOM
    x, y, theta = world.start
    return (
        "\n".join(
            [
                "world:",
                f"  width: {width}",
                f"  height: {height}",
                f"  step_time: {world.step_time}",
                f"  sample_time: {world.step_time}",
                "  offset: [0, 0]",
                "  collision_mode: 'unobstructed'",
                "robot:",
                "  - kinematics: {name: 'diff'}",
                f"    shape: {{name: 'circle', radius: {BODY}}}",
                f"    state: [{x!r}, {y!r}, {theta!r}]",
                f"    vel_min: [{-v_max}, {-w_max}]",
                f"    vel_max: [{v_max}, {w_max}]",
                "    sensors:",
                "      - name: 'lidar2d'",
                "        range_min: 0.0",
                "        range_max: 3.5",
                f"        angle_range: {world.angle_range!r}",
                f"        number: {world.beams}",
                f"        offset: {list(world.offset)}",
                "        noise: False",
                "obstacle:",
                _line([(0.0, 0.0), (width, 0.0), (width, height), (0.0, height), (0.0, 0.0)]),
                *world.obstacles,
            ]
        )
        + "\n"
    )


def go_to_goal(pose: tuple[float, float, float], goal: tuple[float, float]) -> np.ndarray:
    """Proportional control of the NID point to ``goal``, scaled into :data:`LIMITS`."""
    v_max, w_max = LIMITS
    x, y, theta = pose
    c, s = math.cos(theta), math.sin(theta)
    px, py = goal[0] - (x + L * c), goal[1] - (y + L * s)
    v, omega = c * px + s * py, (-s * px + c * py) / L
    scale = min(1.0, v_max / max(abs(v), 1e-12), w_max / max(abs(omega), 1e-12))
    return np.array((v * scale, omega * scale))


def nominal(world: World, pose: tuple[float, float, float]) -> np.ndarray:
    """The world's nominal (v [m/s], ω [rad/s]) at ``pose``."""
    if world.goal is not None:
        return go_to_goal(pose, world.goal)
    assert world.command is not None
    return np.array((world.command[0] * LIMITS[0], world.command[1] * LIMITS[1]))


def run_one(irsim: Any, world: World, filtered: bool, folder: Path) -> Run:
    """One run of ``world``, through the adapter when ``filtered``."""
    shapely = importlib.import_module("shapely")
    path = folder / f"{world.name}.yaml"
    path.write_text(world_yaml(world), encoding="utf-8")
    env = irsim.make(str(path), headless=True, log_level="ERROR")
    robot = env.robot
    obstacles = shapely.union_all([obstacle.geometry for obstacle in env.obstacle_list])
    controller = adapter.IrsimSafetyController(
        hnbf.LidarSafetyFilter(
            L,
            D,
            gamma=GAMMA,
            input_bounds=adapter.input_bounds_of(robot),
            robot_radius=BODY,
            control_period=world.step_time,
        ),
        scan_period=world.scan_period,
    )
    result = Run(world.name, filtered)
    started = time.perf_counter()
    for k in range(round(HORIZON / world.step_time)):
        result.min_clearance = min(
            result.min_clearance, float(shapely.distance(robot.geometry, obstacles))
        )
        pose = adapter.pose_of(robot)
        u_nom = nominal(world, pose)
        if filtered:
            step = controller.step(env, u_nom)
            result.statuses[step.status] += 1
            result.scans += step.new_scan
            env.step(step.action, action_id=robot.id)
        else:
            env.step(adapter.action_of(u_nom), action_id=robot.id)
        result.steps += 1
        result.collision_steps += bool(robot.collision)
        position = np.asarray(robot.state[:2, 0], dtype=float)
        if world.goal is not None and math.dist(position, world.goal) < GOAL_RADIUS:
            result.arrival_time = round((k + 1) * world.step_time, 6)
            break
    result.min_clearance = min(
        result.min_clearance, float(shapely.distance(robot.geometry, obstacles))
    )
    result.wall_time = time.perf_counter() - started
    env.end(0)
    return result


def run_all(irsim: Any, names: tuple[str, ...] = WORLDS) -> list[Run]:
    """Every world in ``names``, nominal and filtered."""
    with tempfile.TemporaryDirectory(prefix="hnbf-irsim-worlds-") as folder:
        return [
            run_one(irsim, make_world(name), filtered, Path(folder))
            for name in names
            for filtered in (False, True)
        ]


def table(runs: list[Run]) -> str:
    """The markdown table: a row per world, the nominal's and the filter's columns."""
    lines = [
        "| world | nominal: collision steps | nominal: min clearance [m] | filtered: collision "
        "steps | filtered: min clearance [m] | filtered: at goal [s] | scans / steps "
        "| statuses |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for name in dict.fromkeys(r.world for r in runs):
        bare = next(r for r in runs if r.world == name and not r.filtered)
        safe = next(r for r in runs if r.world == name and r.filtered)
        arrival = "–" if safe.arrival_time is None else f"{safe.arrival_time:.1f}"
        statuses = ", ".join(f"{key} {value}" for key, value in sorted(safe.statuses.items()))
        lines.append(
            f"| {name} | {bare.collision_steps} | {bare.min_clearance:.3f} "
            f"| {safe.collision_steps} | {safe.min_clearance:.3f} | {arrival} "
            f"| {safe.scans} / {safe.steps} | {statuses} |"
        )
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    """Command line: run the worlds, write and print the table."""
    parser = argparse.ArgumentParser(
        prog="python -m benchmarks.irsim_worlds",
        description="Nine IR-SIM worlds with and without hnbf's LIDAR filter (issue 24).",
    )
    parser.add_argument("--out", type=Path, default=Path("out/irsim_worlds"))
    parser.add_argument("--worlds", nargs="+", choices=WORLDS, default=list(WORLDS))
    args = parser.parse_args(argv)
    irsim = irsim_or_none(INSTALL)
    if irsim is None:
        return 2
    started = time.perf_counter()
    runs = run_all(irsim, tuple(args.worlds))
    text = table(runs)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "irsim_worlds.md").write_text(text, encoding="utf-8")
    print(text)
    print(f"IR-SIM {irsim.__version__}, {len(runs)} runs in {time.perf_counter() - started:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
