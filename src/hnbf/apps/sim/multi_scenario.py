"""Multi-robot scenario files: one ``[[robots]]`` table per robot, plus the usual tables.

A multi-robot file has the tables of a single-robot file (``docs/scenarios.md``) except
``[robot]``: each robot is a ``[[robots]]`` table, and a ``[fleet]`` table holds what the
robots share and the pairwise barriers::

    [fleet]
    mode = "centralized"        # or "decentralized" (hnbf.MultiRobotFilter)
    nid_offset = 0.05           # l [m], the same for every robot
    max_speed = 0.22            # optional |v| bound [m/s] of every robot
    max_turn_rate = 2.84        # optional |ω| bound [rad/s] of every robot
    pair_distance = 0.31        # d_ij [m] of h_ij = ‖p_i − p_j‖² − d_ij²; default
                                # max_ij (r_i + r_j) + 2 l, the least that keeps bodies apart

    [controller]                # gain, threshold, loop: shared (no waypoints here)
    gain = 1.0

    [[robots]]
    start = [-2.0, 0.0, 0.0]    # x [m], y [m], θ [rad]
    waypoints = [[2.0, 0.0]]    # this robot's z_1 … z_n [m]
    radius = 0.105              # optional r [m]

    [[robots]]
    start = [2.0, 0.0, 3.141592653589793]
    waypoints = [[-2.0, 0.0]]

``[lidar]``, ``[filter]`` (d, γ, ε, backend, on_infeasible of every robot's obstacle
barrier), ``[sim]`` and ``[[obstacles]]`` are as in a single-robot file, moving obstacles
included (a circle or polygon with ``velocity``, or ``path`` and ``speed``; the same reader,
:func:`~hnbf.apps.sim.scenario.obstacle_or_motion_from_dict`). ``filter.use_velocities`` is
``"estimated"`` by default, ``true`` for the true velocities, ``false`` for the quasi-static
treatment (:mod:`hnbf.apps.sim.multi`). Robot k's LIDAR uses
``lidar.seed + k``, so the robots' noise streams differ.

Every problem raises :class:`~hnbf.errors.ScenarioError` naming the file and the dotted key
(``swap.toml: robots[3].start: ...``), as the single-robot loader does.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from hnbf.apps.sim.scenario import (
    ControllerConfig,
    FilterConfig,
    LidarConfig,
    RobotConfig,
    Scenario,
    SimConfig,
    _read_filter,
    _read_lidar,
    _read_obstacle_entries,
    _read_sim,
    _Reader,
    _tables,
    check_start,
    motion_to_dict,
    obstacle_to_dict,
    read_toml,
)
from hnbf.apps.sim.world import Motion, Obstacle, World, box_walls, world_at
from hnbf.errors import ScenarioError
from hnbf.robots.unicycle import NearIdentityDiffeomorphism

__all__ = [
    "FLEET_MODES",
    "MultiScenario",
    "corridor_swap_scenario",
    "load_any_scenario",
    "load_multi_scenario",
    "moving_crossing_scenario",
    "random_fleet_scenario",
    "swap_scenario",
    "to_toml",
]

FLEET_MODES = ("centralized", "decentralized")
"""The ``fleet.mode`` values: one QP over all robots, or one small QP per robot."""


@dataclass(frozen=True)
class MultiScenario:
    """A multi-robot experiment: one single-robot :class:`Scenario` per robot, and the fleet.

    Each entry of ``robots`` is a complete single-robot scenario (its own start, waypoints
    and radius; the shared LIDAR, filter, controller gains, clock and obstacles), so the
    single-robot builders (:func:`hnbf.apps.sim.simulate.build_lidar`, ``build_controller``)
    and the stall check apply to every robot unchanged.

    Attributes:
        robots: the robots' scenarios, in file order (robot k is ``robots[k]``).
        mode: ``"centralized"`` or ``"decentralized"`` (:data:`FLEET_MODES`).
        pair_distance: d_ij [m] of the pairwise barriers h_ij = ‖p_i − p_j‖² − d_ij².
        source: the file path or a label, used in messages.
    """

    robots: tuple[Scenario, ...]
    mode: str = "centralized"
    pair_distance: float = 0.31
    source: str = "<multi-scenario>"

    @property
    def name(self) -> str:
        """A short label: the file stem for a file, else the source label."""
        path = Path(self.source)
        return path.stem if path.suffix == ".toml" else self.source

    @property
    def n_robots(self) -> int:
        """Number of robots N."""
        return len(self.robots)

    @property
    def obstacles(self) -> tuple[Obstacle, ...]:
        """The static obstacles (shared by every robot)."""
        return self.robots[0].obstacles

    @property
    def moving(self) -> tuple[Motion, ...]:
        """The moving obstacles (shared by every robot), in file order."""
        return self.robots[0].moving

    @property
    def sim(self) -> SimConfig:
        """The simulation clock and the stall check (shared)."""
        return self.robots[0].sim

    @property
    def lidar(self) -> LidarConfig:
        """The LIDAR of robot 0 (robot k has seed ``lidar.seed + k``)."""
        return self.robots[0].lidar

    @property
    def filter(self) -> FilterConfig:
        """The obstacle barrier's parameters (shared)."""
        return self.robots[0].filter

    @property
    def nid_offset(self) -> float:
        """l [m], the same for every robot."""
        return self.robots[0].robot.nid_offset

    def world(self) -> World:
        """The :class:`~hnbf.apps.sim.world.World` of the obstacles, moving ones at t = 0."""
        return self.world_at(0.0)

    def world_at(self, t: float) -> World:
        """The world at time t [s]: the static obstacles and every moving one then."""
        return world_at(self.obstacles, self.moving, t)

    def with_duration(self, duration: float) -> MultiScenario:
        """A copy with ``sim.duration`` replaced [s] (a short version for a test)."""
        sim = replace(self.sim, duration=duration)
        return replace(self, robots=tuple(r.replace(sim=sim) for r in self.robots))

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], *, source: str = "<dict>") -> MultiScenario:
        """Build a multi-robot scenario from the parsed TOML tables.

        Args:
            data: the tables ``fleet``, ``controller``, ``lidar``, ``filter``, ``sim``
                (optional) and the arrays ``robots`` (at least one) and ``obstacles``.
            source: file name or label used in error messages.

        Raises:
            ScenarioError: naming ``source`` and the dotted key, for an unknown or missing
                key, a wrong type, a non-finite number or an impossible value (a start in
                an obstacle, two starts closer than d_ij, d below its least value).
        """
        top = _Reader(data, "", source)
        if top.has("robot"):
            raise top.fail(
                "robot",
                "got a [robot] table next to [[robots]]; expected only [[robots]] tables "
                "(shared settings go in [fleet])",
            )
        fleet = _Reader(top.raw("fleet", {}), "fleet", source)
        mode = fleet.string("mode", "centralized", choices=FLEET_MODES)
        nid_offset = fleet.number("nid_offset", 0.05, positive=True, unit=" [m]")
        max_speed = fleet.optional_number("max_speed", unit=" [m/s]")
        max_turn_rate = fleet.optional_number("max_turn_rate", unit=" [rad/s]")
        controller = _Reader(top.raw("controller", {}), "controller", source)
        if controller.has("waypoints"):
            raise controller.fail(
                "waypoints",
                "got waypoints in the shared [controller]; expected them in each [[robots]] table",
            )
        gain = controller.number("gain", 1.0, positive=True, unit=" [1/s]")
        threshold = controller.number("threshold", 0.1, positive=True, unit=" [m]")
        loop = controller.boolean("loop", False)
        controller.finish()
        lidar = _read_lidar(_Reader(top.raw("lidar", {}), "lidar", source))
        filter_ = _read_filter(_Reader(top.raw("filter", {}), "filter", source))
        if filter_.map:
            raise _Reader(top.raw("filter", {}), "filter", source).fail(
                "map",
                "got true in a multi-robot file, expected false: the fleet simulator has no "
                "static map yet (single-robot scenarios have one)",
            )
        sim = _read_sim(_Reader(top.raw("sim", {}), "sim", source))
        obstacles, moving = _read_obstacle_entries(top)
        raw_robots = _tables(top, "robots")
        if not raw_robots:
            raise top.fail("robots", "got no [[robots]] tables, expected at least one")
        top.finish()

        world = world_at(obstacles, moving, 0.0)
        robots: list[Scenario] = []
        for k, item in enumerate(raw_robots):
            table = _Reader(item, f"robots[{k}]", source)
            x, y, theta = table.vector("start", 3, required=True, unit=" [x m, y m, theta rad]")
            waypoints = table.points("waypoints", minimum=1)
            radius = table.number("radius", 0.105, positive=True, unit=" [m]")
            table.finish()
            least = radius + nid_offset
            if filter_.safe_distance < least - 1e-12:
                raise table.fail(
                    "radius",
                    f"got {radius:g}, which needs filter.safe_distance ≥ radius + "
                    f"fleet.nid_offset = {least:g} [m] (d ≥ r + l, Sec. IV-A), expected a "
                    f"radius ≤ {filter_.safe_distance - nid_offset:g} m",
                )
            robot = RobotConfig(
                start=(x, y, theta),
                radius=radius,
                nid_offset=nid_offset,
                max_speed=max_speed,
                max_turn_rate=max_turn_rate,
            )
            if obstacles or moving:
                check_start(robot, filter_.safe_distance, world, f"{source}: robots[{k}].start")
            robots.append(
                Scenario(
                    robot=robot,
                    controller=ControllerConfig(waypoints, gain, threshold, loop),
                    lidar=replace(lidar, seed=lidar.seed + k),
                    filter=filter_,
                    sim=sim,
                    obstacles=obstacles,
                    moving=moving,
                    source=source,
                )
            )

        radii = [r.robot.radius for r in robots]
        widest = max(radii) + (sorted(radii)[-2] if len(radii) > 1 else max(radii))
        least_pair = widest + 2.0 * nid_offset
        if fleet.has("pair_distance"):
            pair_distance = fleet.number("pair_distance", positive=True, unit=" [m]")
            if pair_distance < least_pair - 1e-12:
                raise fleet.fail(
                    "pair_distance",
                    f"got {pair_distance:g}, expected ≥ r_i + r_j + 2 l = {least_pair:g} [m] "
                    "for the two widest robots (‖p_i − p_j‖ ≥ d_ij keeps the bodies apart "
                    "only then)",
                )
        else:
            fleet.raw("pair_distance")
            pair_distance = least_pair
        fleet.finish()
        _check_starts(robots, pair_distance, source)
        return cls(robots=tuple(robots), mode=mode, pair_distance=pair_distance, source=source)

    def to_dict(self) -> dict[str, Any]:
        """Return the scenario as TOML-ready tables; :meth:`from_dict` inverts it."""
        first = self.robots[0]
        tables = first.to_dict()
        fleet: dict[str, Any] = {
            "mode": self.mode,
            "nid_offset": self.nid_offset,
            "pair_distance": self.pair_distance,
        }
        for key in ("max_speed", "max_turn_rate"):
            if getattr(first.robot, key) is not None:
                fleet[key] = getattr(first.robot, key)
        controller = dict(tables["controller"])
        del controller["waypoints"]
        return {
            "fleet": fleet,
            "lidar": tables["lidar"],
            "filter": tables["filter"],
            "controller": controller,
            "sim": tables["sim"],
            "robots": [
                {
                    "start": list(r.robot.start),
                    "waypoints": [list(w) for w in r.controller.waypoints],
                    "radius": r.robot.radius,
                }
                for r in self.robots
            ],
            "obstacles": [
                *(obstacle_to_dict(o) for o in self.obstacles),
                *(motion_to_dict(m) for m in self.moving),
            ],
        }


def _check_starts(robots: Sequence[Scenario], pair_distance: float, source: str) -> None:
    """Every pairwise barrier holds at the start: ‖p_i(0) − p_j(0)‖ ≥ d_ij."""
    if len(robots) < 2:
        return
    nid = NearIdentityDiffeomorphism(robots[0].robot.nid_offset)
    points = np.array([nid.point(np.asarray(r.robot.start)) for r in robots])
    gaps = np.hypot(*(points[:, None, :] - points[None, :, :]).transpose(2, 0, 1))
    gaps[np.diag_indices(len(robots))] = np.inf
    row, column = (int(v) for v in np.unravel_index(int(np.argmin(gaps)), gaps.shape))
    i, j = max(row, column), min(row, column)
    if gaps[i, j] < pair_distance - 1e-12:
        x, y, _ = robots[i].robot.start
        raise ScenarioError(
            f"{source}: robots[{i}].start: got ({x:g}, {y:g}), whose point p is "
            f"{gaps[i, j]:.3g} m from robots[{j}]'s; expected ≥ fleet.pair_distance = "
            f"{pair_distance:g} m (every pairwise barrier h_ij ≥ 0 at the start)"
        )


def load_multi_scenario(path: str | Path) -> MultiScenario:
    """Read a multi-robot scenario file (``[[robots]]`` tables).

    Raises:
        ScenarioError: if the file cannot be read or parsed, or holds a bad scenario;
            the message names the file and the key.
    """
    file = Path(path)
    return MultiScenario.from_dict(read_toml(file), source=str(file))


def load_any_scenario(path: str | Path) -> Scenario | MultiScenario:
    """Read a scenario file: a :class:`MultiScenario` when it has ``[[robots]]`` tables.

    Raises:
        ScenarioError: as :func:`~hnbf.apps.sim.scenario.load_scenario` and
            :func:`load_multi_scenario`.
    """
    file = Path(path)
    data = read_toml(file)
    if "robots" in data:
        return MultiScenario.from_dict(data, source=str(file))
    return Scenario.from_dict(data, source=str(file))


_TURTLEBOT: Mapping[str, Any] = {
    "lidar": {"beams": 360, "range_max": 3.5, "period": 0.2},
    "filter": {"safe_distance": 0.2, "gamma": 100.0, "eps": 0.2},
}


def _fleet(mode: str) -> dict[str, Any]:
    return {"mode": mode, "nid_offset": 0.05, "max_speed": 0.22, "max_turn_rate": 2.84}


def _rounded(value: float) -> float:
    """``value`` to 6 decimals [m or rad], without a negative zero."""
    return round(value, 6) + 0.0


def swap_scenario(
    n_robots: int,
    *,
    circle_radius: float | None = None,
    duration: float = 90.0,
    mode: str = "centralized",
) -> dict[str, Any]:
    """The tables of the swap: N robots on a circle, each going to its antipode.

    Robot k starts at angle 2πk/N on a circle about the origin, facing the centre, and has
    one waypoint, the opposite point of the circle, so every straight path runs through the
    centre at the same time. TurtleBot3 parameters (r = 0.105 m, l = 0.05 m, 0.22 m/s).

    Args:
        n_robots: N ≥ 2.
        circle_radius: R [m]; by default max(1.5, the least R with neighbours 0.25 m
            further apart than d_ij).
        duration: simulated time [s].
        mode: ``"centralized"`` or ``"decentralized"``.

    Returns:
        the tables (``MultiScenario.from_dict`` reads them); the example files
        ``examples/scenarios/multi/swap_<N>.toml`` hold the same tables.
    """
    pair = 2 * 0.105 + 2 * 0.05
    if circle_radius is None:
        least = (pair + 0.25) / (2.0 * math.sin(math.pi / n_robots))
        circle_radius = round(max(1.5, least), 2)
    robots = []
    for k in range(n_robots):
        angle = 2.0 * math.pi * k / n_robots
        x, y = circle_radius * math.cos(angle), circle_radius * math.sin(angle)
        facing = math.atan2(-y, -x)
        robots.append(
            {
                "start": [_rounded(x), _rounded(y), _rounded(facing)],
                "waypoints": [[_rounded(-x), _rounded(-y)]],
            }
        )
    return {
        "fleet": _fleet(mode),
        **_TURTLEBOT,
        "sim": {"dt": 0.01, "duration": duration},
        "robots": robots,
    }


def corridor_swap_scenario(*, duration: float = 60.0, width: float = 1.0) -> dict[str, Any]:
    """The tables of two robots head-on in a corridor, each going to the other's end.

    The corridor runs along x from −3 m to 3 m between two walls ``width`` apart; the
    robots start at x = ∓2.5 m on its centre line, facing each other, and swap ends.

    Args:
        duration: simulated time [s].
        width: distance between the walls [m].
    """
    half = width / 2.0
    return {
        "fleet": _fleet("centralized"),
        **_TURTLEBOT,
        "sim": {"dt": 0.01, "duration": duration},
        "robots": [
            {"start": [-2.5, 0.0, 0.0], "waypoints": [[2.5, 0.0]]},
            {"start": [2.5, 0.0, round(math.pi, 6)], "waypoints": [[-2.5, 0.0]]},
        ],
        "obstacles": [
            {"kind": "segment", "points": [[-3.0, -half], [3.0, -half]]},
            {"kind": "segment", "points": [[-3.0, half], [3.0, half]]},
        ],
    }


def moving_crossing_scenario(*, duration: float = 40.0, speed: float = 0.1) -> dict[str, Any]:
    """The tables of two robots passing each other across the path of a moving disk.

    Robot 0 drives along y = 0.3 m from x = −2 m to x = 2 m, robot 1 along y = −0.3 m the
    other way; a 0.2 m disk shuttles along x = 0 between y = −1.5 m and y = 1.5 m and reaches
    the robots' lines about when they pass. d = 0.25 m leaves d − r − l = 0.095 m for the
    quasi-static treatment (:mod:`hnbf.apps.sim.multi`): the disk moves ``speed`` × 0.2 s between
    scans, and at 0.1 m/s it is slower than a robot's NID point can move sideways
    (l ω_max = 0.142 m/s).

    Args:
        duration: simulated time [s].
        speed: the disk's speed along its path [m/s].
    """
    return {
        "fleet": _fleet("centralized"),
        **_TURTLEBOT,
        "filter": {"safe_distance": 0.25, "gamma": 100.0, "eps": 0.2},
        "sim": {"dt": 0.01, "duration": duration},
        "robots": [
            {"start": [-2.0, 0.3, 0.0], "waypoints": [[2.0, 0.3]]},
            {"start": [2.0, -0.3, round(math.pi, 6)], "waypoints": [[-2.0, -0.3]]},
        ],
        "obstacles": [
            {
                "kind": "circle",
                "center": [0.0, -1.5],
                "radius": 0.2,
                "path": [[0.0, -1.5], [0.0, 1.5]],
                "speed": speed,
            }
        ],
    }


def random_fleet_scenario(
    n_robots: int = 50,
    *,
    seed: int = 0,
    size: float = 10.0,
    pillars: int = 6,
    duration: float = 120.0,
    mode: str = "decentralized",
) -> dict[str, Any]:
    """The tables of N robots at random in a walled square, each going to a random goal.

    Starts, goals and pillar centres are drawn with ``numpy.random.default_rng(seed)``,
    starts and goals at least d_ij + 0.3 m apart from each other and 0.5 m from the walls
    and pillars. Headings are random.

    Args:
        n_robots: N ≥ 1.
        seed: the random seed.
        size: side of the square arena [m].
        pillars: number of circular pillars (radius 0.2–0.4 m).
        duration: simulated time [s].
        mode: ``"centralized"`` or ``"decentralized"``.
    """
    rng = np.random.default_rng(seed)
    half = size / 2.0
    pair = 2 * 0.105 + 2 * 0.05
    circles: list[tuple[float, float, float]] = []
    while len(circles) < pillars:
        cx, cy = rng.uniform(-half + 1.5, half - 1.5, size=2)
        radius = float(rng.uniform(0.2, 0.4))
        if all(math.hypot(cx - x, cy - y) > r + radius + 1.0 for x, y, r in circles):
            circles.append((round(float(cx), 3), round(float(cy), 3), round(radius, 3)))

    def draw(taken: list[tuple[float, float]]) -> tuple[float, float]:
        while True:
            x, y = (round(float(v), 3) for v in rng.uniform(-half + 0.5, half - 0.5, size=2))
            if all(math.hypot(x - a, y - b) > r + 0.5 for a, b, r in circles) and all(
                math.hypot(x - a, y - b) > pair + 0.3 for a, b in taken
            ):
                taken.append((x, y))
                return x, y

    starts: list[tuple[float, float]] = []
    goals: list[tuple[float, float]] = []
    robots = []
    for _ in range(n_robots):
        x, y = draw(starts)
        gx, gy = draw(goals)
        theta = round(float(rng.uniform(-math.pi, math.pi)), 4)
        robots.append({"start": [x, y, theta], "waypoints": [[gx, gy]]})
    walls = [
        {"kind": "segment", "points": [list(w.a), list(w.b)]}
        for w in box_walls(-half, -half, half, half)
    ]
    pillar_tables = [{"kind": "circle", "center": [x, y], "radius": r} for x, y, r in circles]
    return {
        "fleet": _fleet(mode),
        **_TURTLEBOT,
        "sim": {"dt": 0.01, "duration": duration},
        "robots": robots,
        "obstacles": walls + pillar_tables,
    }


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, float)):
        return repr(value)
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, Sequence):
        return "[" + ", ".join(_toml_value(item) for item in value) + "]"
    raise ScenarioError(f"to_toml: got {value!r}, expected a number, string, bool or array")


def to_toml(tables: Mapping[str, Any], *, comment: str = "") -> str:
    """The TOML text of scenario tables (tables of scalars and arrays, arrays of tables).

    Args:
        tables: e.g. :func:`swap_scenario`'s result or :meth:`MultiScenario.to_dict`.
        comment: lines written first, each prefixed with ``# ``.
    """
    lines = [f"# {line}".rstrip() for line in comment.splitlines()]
    for name, value in tables.items():
        if isinstance(value, Mapping):
            lines += ["", f"[{name}]"]
            lines += [f"{key} = {_toml_value(item)}" for key, item in value.items()]
        else:
            for item in value:
                lines += ["", f"[[{name}]]"]
                lines += [f"{key} = {_toml_value(v)}" for key, v in item.items()]
    return "\n".join(lines).lstrip("\n") + "\n"
