"""Scenario files: one TOML file describes a complete simulated experiment.

A scenario fixes the robot (start pose, radius r, NID offset l, optional input
bounds), the LIDAR, the safety filter of Sec. IV (d, γ, ε), the nominal waypoint
controller of Sec. V, the simulation clock and the obstacles. The layout is fixed;
every key is documented in ``docs/scenarios.md``::

    [robot]
    start = [0.0, 0.0, 0.0]      # x [m], y [m], θ [rad]
    radius = 0.105               # r [m]
    nid_offset = 0.05            # l [m]
    max_speed = 0.22             # optional, |v| bound [m/s]
    max_turn_rate = 2.84         # optional, |ω| bound [rad/s]

    [lidar]
    beams = 360
    range_min = 0.12
    range_max = 3.5
    period = 0.2
    noise_std = 0.0
    dropout = 0.0
    seed = 0

    [filter]
    safe_distance = 0.2          # d [m], d ≥ r + l
    gamma = 100.0                # γ of α(h) = γ h³ (h ≥ 0)
    recovery = 10.0              # κ [1/s]: α(h) = min(γ h³, κ h) below 0; 0: the paper's γ h³
    eps = 0.2                    # ε of the almost-active set
    backend = "auto"
    on_infeasible = "relax"
    control_period = "dt"        # T [s] a command is held: "dt" (default), seconds, or
                                 # 0 / "none" for the continuous-time filter of the paper
    latency = 0.0                # τ [s] from the measurement to the command (needs T)
    map = false                  # a static map of the world beside the scan (issue 24)
    map_resolution = 0.05        # its cell side ρ [m]; h ≥ 0 keeps ≥ d − 0.78 ρ clearance

    [controller]
    type = "waypoints"           # or "planner": grid path on the known map, then tracked
    waypoints = [[1.0, 0.0], [1.0, 1.0]]
    gain = 1.0
    threshold = 0.1
    loop = false

    [sim]
    dt = 0.01
    duration = 60.0
    stall_window = 5.0           # W [s] of the stall check
    stall_progress = 0.05        # δ [m]: least progress towards the waypoint over W

    [[obstacles]]
    kind = "circle"
    center = [0.5, 0.0]
    radius = 0.1
    velocity = [0.0, 0.1]        # optional, a moving circle or polygon [m/s]; or
    # path = [[0.5, 0.0], [0.5, 1.0]] with speed = 0.1: a looping path at that speed [m/s]

A circle or polygon with ``velocity`` or ``path`` (and ``speed``) is a moving obstacle, a
:class:`~hnbf.apps.sim.world.Motion` in :attr:`Scenario.moving`; ``[filter] use_velocities``
says whether the simulated filter is given the true point velocities (by default it is
when the scenario has moving obstacles).

Every problem in a file (unknown key, missing key, wrong type, NaN or inf, an
unknown obstacle kind, an impossible value) raises :class:`~hnbf.errors.ScenarioError`
whose message names the file and the dotted key, for example
``corridor.toml: robot.start: got 'abc' (str), expected an array of 3 numbers``.
"""

from __future__ import annotations

import math
import sys
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, fields
from dataclasses import replace as _replace
from pathlib import Path
from typing import Any, Literal

from hnbf._validation import closest_name
from hnbf.apps.sim.world import Circle, Motion, Obstacle, Polygon, Segment, World, world_at
from hnbf.core.class_k import DEFAULT_RECOVERY
from hnbf.errors import HNBFError, ScenarioError

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - exercised on Python 3.10 only
    import tomli as tomllib

__all__ = [
    "CONTROLLER_TYPES",
    "DEFAULT_STALL_PROGRESS",
    "DEFAULT_STALL_WINDOW",
    "PAPER_SCENARIO",
    "ControllerConfig",
    "FilterConfig",
    "LidarConfig",
    "RobotConfig",
    "Scenario",
    "SimConfig",
    "load_scenario",
    "motion_to_dict",
    "obstacle_from_dict",
    "obstacle_or_motion_from_dict",
    "obstacle_to_dict",
    "paper_scenario",
    "read_toml",
]

_BACKEND_NAMES_HINT = '"auto" or a backend name such as "clarabel", "piqp", "daqp"'
_ON_INFEASIBLE = ("relax", "raise", "brake")

DEFAULT_STALL_WINDOW = 5.0
"""Default stall window W [s] (:attr:`SimConfig.stall_window`)."""

DEFAULT_STALL_PROGRESS = 0.05
"""Default least progress δ [m] over the stall window (:attr:`SimConfig.stall_progress`)."""


class _Reader:
    """Typed access to one TOML table that reports errors as ``file: dotted.key: ...``."""

    def __init__(self, data: Any, path: str, source: str) -> None:
        if not isinstance(data, Mapping):
            raise ScenarioError(
                f"{source}: {path}: got {_describe(data)}, expected a table (a [{path}] section)"
            )
        self.data: Mapping[str, Any] = data
        self.path = path
        self.source = source
        self.used: set[str] = set()

    def key(self, name: str) -> str:
        return f"{self.path}.{name}" if self.path else name

    def fail(self, name: str, message: str) -> ScenarioError:
        return ScenarioError(f"{self.source}: {self.key(name)}: {message}")

    def has(self, name: str) -> bool:
        return name in self.data

    def raw(self, name: str, default: Any = None, *, required: bool = False) -> Any:
        self.used.add(name)
        if name not in self.data:
            if required and not self.path:
                raise self.fail(name, f"missing required table; add a [{name}] section")
            if required:
                raise self.fail(name, "missing required key; add it to the file")
            return default
        return self.data[name]

    def number(
        self,
        name: str,
        default: float | None = None,
        *,
        required: bool = False,
        positive: bool = False,
        nonnegative: bool = False,
        unit: str = "",
    ) -> float:
        value = self.raw(name, default, required=required)
        number = _as_number(value, lambda m: self.fail(name, m), unit)
        if positive and number <= 0.0:
            raise self.fail(name, f"got {number}, expected a positive number{unit}")
        if nonnegative and number < 0.0:
            raise self.fail(name, f"got {number}, expected a non-negative number{unit}")
        return number

    def optional_number(self, name: str, *, unit: str = "") -> float | None:
        if name not in self.data:
            self.used.add(name)
            return None
        return self.number(name, positive=True, unit=unit)

    def integer(self, name: str, default: int, *, minimum: int | None = None) -> int:
        value = self.raw(name, default)
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.fail(name, f"got {_describe(value)}, expected an integer")
        if minimum is not None and value < minimum:
            raise self.fail(name, f"got {value}, expected an integer ≥ {minimum}")
        return value

    def boolean(self, name: str, default: bool) -> bool:
        value = self.raw(name, default)
        if not isinstance(value, bool):
            raise self.fail(name, f"got {_describe(value)}, expected true or false")
        return value

    def string(self, name: str, default: str, *, choices: Sequence[str] | None = None) -> str:
        value = self.raw(name, default)
        if not isinstance(value, str):
            raise self.fail(name, f"got {_describe(value)}, expected a string")
        if choices is not None and value not in choices:
            options = ", ".join(repr(c) for c in choices)
            raise self.fail(name, f"got {value!r}, expected one of {options}")
        return value

    def vector(
        self, name: str, length: int, *, required: bool = False, unit: str = ""
    ) -> tuple[float, ...]:
        value = self.raw(name, required=required)
        return _as_vector(value, length, lambda m: self.fail(name, m), unit)

    def points(
        self, name: str, *, minimum: int, exact: bool = False, required: bool = True
    ) -> tuple[tuple[float, float], ...]:
        value = self.raw(name, required=required)
        count = f"exactly {minimum}" if exact else f"at least {minimum}"
        expected = f"an array of {count} points [[x, y], ...] [m]"
        if isinstance(value, (str, bytes)) or not isinstance(value, Sequence):
            raise self.fail(name, f"got {_describe(value)}, expected {expected}")
        if len(value) < minimum or (exact and len(value) != minimum):
            raise self.fail(name, f"got {len(value)} points, expected {count}")
        result: list[tuple[float, float]] = []
        for k, item in enumerate(value):

            def fail_item(message: str, k: int = k) -> ScenarioError:
                return ScenarioError(f"{self.source}: {self.key(name)}[{k}]: {message}")

            x, y = _as_vector(item, 2, fail_item, " [m]")
            result.append((x, y))
        return tuple(result)

    def finish(self) -> None:
        unknown = [k for k in self.data if k not in self.used]
        if unknown:
            known = ", ".join(sorted(self.used))
            close = closest_name(unknown[0], self.used)
            hint = f" (did you mean {close!r}?)" if close is not None else ""
            raise self.fail(
                unknown[0], f"unknown key{hint}; expected one of: {known} (check the spelling)"
            )


def _describe(value: Any) -> str:
    text = repr(value)
    if len(text) > 60:
        text = text[:57] + "..."
    return f"{text} ({type(value).__name__})"


def _as_number(value: Any, fail: Callable[[str], ScenarioError], unit: str = "") -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise fail(f"got {_describe(value)}, expected a number{unit}")
    try:
        number = float(value)
    except OverflowError:  # a TOML integer beyond the float range, e.g. 1000…0 (400 digits)
        raise fail(
            f"got an integer of {int(value).bit_length()} bits, expected a finite number{unit}"
        ) from None
    if not math.isfinite(number):
        raise fail(f"got {number}, expected a finite number{unit}")
    return number


def _as_vector(
    value: Any, length: int, fail: Callable[[str], ScenarioError], unit: str = ""
) -> tuple[float, ...]:
    if isinstance(value, (str, bytes)) or not isinstance(value, Sequence):
        raise fail(f"got {_describe(value)}, expected an array of {length} numbers{unit}")
    if len(value) != length:
        raise fail(f"got {len(value)} numbers, expected an array of {length} numbers{unit}")
    return tuple(_as_number(item, fail, unit) for item in value)


@dataclass(frozen=True)
class RobotConfig:
    """The differential-drive robot of Sec. IV (a TurtleBot3 Burger by default).

    Attributes:
        start: initial pose (x [m], y [m], θ [rad]).
        radius: robot radius r [m].
        nid_offset: NID offset l [m] of the output point p = s + l R(θ) e1.
        max_speed: bound on |v| [m/s], or None for no bound.
        max_turn_rate: bound on |ω| [rad/s], or None for no bound.
    """

    start: tuple[float, float, float]
    radius: float = 0.105
    nid_offset: float = 0.05
    max_speed: float | None = None
    max_turn_rate: float | None = None

    @property
    def input_bounds(self) -> tuple[tuple[float, float], tuple[float, float]] | None:
        """Box bounds ((v_min, ω_min), (v_max, ω_max)) for the safety QP, or None.

        A missing bound is ±inf, so giving only one of max_speed and max_turn_rate
        still bounds that input.
        """
        if self.max_speed is None and self.max_turn_rate is None:
            return None
        v = math.inf if self.max_speed is None else self.max_speed
        w = math.inf if self.max_turn_rate is None else self.max_turn_rate
        return ((-v, -w), (v, w))

    @property
    def bounded(self) -> bool:
        """Whether both |v| and |ω| are bounded (what a control period needs)."""
        return self.max_speed is not None and self.max_turn_rate is not None


@dataclass(frozen=True)
class LidarConfig:
    """The simulated LIDAR (:class:`hnbf.apps.sim.lidar.LidarModel`), 360° field of view.

    Attributes:
        beams: number of beams.
        range_min: smallest valid range [m].
        range_max: largest valid range [m].
        period: time between scans [s]; each scan is a switch τ_k of the HNBF.
        noise_std: standard deviation of additive Gaussian range noise [m].
        dropout: probability that a beam returns no reading.
        seed: seed of the noise and dropout generator.
    """

    beams: int = 360
    range_min: float = 0.12
    range_max: float = 3.5
    period: float = 0.2
    noise_std: float = 0.0
    dropout: float = 0.0
    seed: int = 0


DEFAULT_MAP_RESOLUTION = 0.05
"""Default ``[filter] map_resolution`` [m]: map_server's usual 5 cm cells, a 3.9 cm bound."""


@dataclass(frozen=True)
class FilterConfig:
    """The LIDAR safety filter of Alg. 2 / QP (14).

    Attributes:
        safe_distance: d [m] of h_i(p) = ‖p − m_i‖² − d²; must satisfy d ≥ r + l.
        gamma: γ of the extended class-K function α(h) = γ h³ in (13).
        recovery: κ ≥ 0 [1/s] of α's branch min(γ h³, κ h) below h = 0
            (:class:`hnbf.core.class_k.Power`, default
            :data:`~hnbf.core.class_k.DEFAULT_RECOVERY`); 0 is the paper's γ h³.
        eps: ε of the almost-active set I_ε.
        backend: QP backend name, or "auto".
        on_infeasible: policy when the QP has no solution ("relax", "raise", ...).
        use_velocities: give the filter the true velocity of each obstacle point
            (``update_scan(..., velocities=...)``, ``filter_at(..., time=t)``); ``"estimated"``
            the velocities :func:`hnbf.robots.scan_velocity.estimate_point_velocities`
            estimates from the previous scan and odometry, as a real robot would have them;
            False is the paper's static treatment; None (the default) means
            ``"estimated"``, what the node does on a robot (issue 21).
        control_period: T [s] for which each filtered command is held (the sampled-data
            rows of :mod:`hnbf.core.sampled`, h ≥ 0 between the control steps too); None
            (the default, ``"dt"`` in a file) is the simulator's control step ``sim.dt``,
            and 0 (``"none"`` in a file) the continuous-time filter of the paper. See
            :attr:`Scenario.control_period` for the value a run uses.
        latency: τ ≥ 0 [s] from the measurement to the start of the held command; needs a
            control period.
        map: give the filter a static map of the world's static obstacles, an
            :class:`~hnbf.OccupancyGridBarrier` rasterised by
            :func:`hnbf.apps.sim.grid_map.rasterise` (``static_map=``), with the true pose as
            ``map_pose`` at every step (:func:`hnbf.apps.sim.simulate.build_map`). With a
            control period (the default) the map row is a sampled row too
            (:mod:`hnbf.robots.lidar_map`).
        map_resolution: the map's cell side ρ > 0 [m]; h ≥ 0 then keeps the NID point at
            least d − 0.78 ρ from the obstacles (the grid's stated bound).
    """

    safe_distance: float = 0.2
    gamma: float = 100.0
    recovery: float = DEFAULT_RECOVERY
    eps: float = 0.2
    backend: str = "auto"
    on_infeasible: str = "relax"
    use_velocities: bool | Literal["estimated"] | None = None
    control_period: float | None = None
    latency: float = 0.0
    map: bool = False
    map_resolution: float = DEFAULT_MAP_RESOLUTION


@dataclass(frozen=True)
class ControllerConfig:
    """The nominal controller: the proportional waypoint controller of Sec. V, or a planner.

    Attributes:
        waypoints: the points z_1, z_2, … [m] visited in order.
        gain: proportional gain k [1/s] of ṗ = −k (p − z).
        threshold: switch to the next waypoint when ‖p − z‖ ≤ threshold [m].
        loop: start again at z_1 after the last waypoint instead of stopping.
        type: ``"waypoints"`` (drive p straight at each waypoint) or ``"planner"`` (a grid
            path on the known map between the waypoints, then the same tracker along it,
            :class:`~hnbf.apps.sim.controllers.PlannerController`; no ``loop``).
    """

    waypoints: tuple[tuple[float, float], ...]
    gain: float = 1.0
    threshold: float = 0.1
    loop: bool = False
    type: str = "waypoints"


@dataclass(frozen=True)
class SimConfig:
    """The simulation clock and the stall check.

    The run is *stalled* at t when, while waypoints remain, the NID point p got less than
    ``stall_progress`` closer to the waypoint it is heading for during [t − W, t], with
    W = ``stall_window`` (:func:`hnbf.apps.sim.simulate.stall_steps` gives the exact rule).
    The defaults suit a TurtleBot3 at 0.22 m/s: in 5 s it covers 1.1 m, so 5 cm is less
    than 5 % of its free progress (an average under 1 cm/s); the filter's slowest slides
    around an obstacle in ``paper.toml`` still make 7 cm per 5 s, and 5 s spans 25 scans
    at 5 Hz and several turns on the spot (π at 2.84 rad/s takes 1.1 s). Near a waypoint
    the proportional controller slows to k‖p − z‖; with gain k the last 5 s before the
    switch still gain threshold·(e^{kW} − 1) (15 m for k = 1, 6.5 cm for k = 0.1), so only
    a gain below about 0.08 1/s needs a longer window.

    Attributes:
        dt: control period [s]; the plant is integrated exactly (ZOH) over it.
        duration: longest simulated time [s].
        stall_window: W [s] over which progress is measured.
        stall_progress: δ [m]: less progress than this over W is a stall.
    """

    dt: float = 0.01
    duration: float = 60.0
    stall_window: float = DEFAULT_STALL_WINDOW
    stall_progress: float = DEFAULT_STALL_PROGRESS


@dataclass(frozen=True)
class Scenario:
    """A complete simulated experiment; see the module docstring for the file layout.

    Attributes:
        robot: robot geometry, start pose and input bounds.
        controller: the nominal waypoint controller.
        lidar: the LIDAR model.
        filter: the safety-filter parameters.
        sim: the simulation clock.
        obstacles: the static obstacles of the world.
        moving: the moving obstacles (circles and polygons with a motion).
        source: where the scenario came from (a file path or a label), used in messages.
    """

    robot: RobotConfig
    controller: ControllerConfig
    lidar: LidarConfig = field(default_factory=LidarConfig)
    filter: FilterConfig = field(default_factory=FilterConfig)
    sim: SimConfig = field(default_factory=SimConfig)
    obstacles: tuple[Obstacle, ...] = ()
    moving: tuple[Motion, ...] = ()
    source: str = field(default="<scenario>", compare=False)

    def __post_init__(self) -> None:
        _check_consistency(self)

    @property
    def name(self) -> str:
        """A short label: the file stem for a file, else the source label."""
        path = Path(self.source)
        return path.stem if path.suffix == ".toml" else self.source

    def world(self) -> World:
        """Return the :class:`~hnbf.apps.sim.world.World` of the obstacles, moving ones at t = 0."""
        return self.world_at(0.0)

    def world_at(self, t: float) -> World:
        """Return the world at time t [s]: the static obstacles and every moving one then."""
        return world_at(self.obstacles, self.moving, t)

    @property
    def uses_velocities(self) -> bool | Literal["estimated"]:
        """Whether a simulation gives the filter point velocities: the true ones (True),
        estimated ones (``"estimated"``) or none (False).

        ``filter.use_velocities`` when set, else ``"estimated"``: the velocities a robot has,
        from consecutive scans and odometry, as the ROS node's default ``~velocities``.
        """
        if self.filter.use_velocities is None:
            return "estimated"
        return self.filter.use_velocities

    @property
    def control_period(self) -> float | None:
        """The control period T [s] the simulated filter is built with, None for the
        continuous-time filter.

        ``filter.control_period`` when set (0: None), else ``sim.dt``, the period for which
        the simulator holds each command, but None when the robot has no finite bounds on
        both v and ω (``robot.max_speed`` and ``robot.max_turn_rate``): the sampled-data
        margin grows with the speed and turn rate and is unbounded without them. An explicit
        period without them is refused (:class:`~hnbf.errors.ScenarioError`).
        """
        period = self.filter.control_period
        if period is None:
            return self.sim.dt if self.robot.bounded else None
        return period if period > 0.0 else None

    def replace(self, **changes: Any) -> Scenario:
        """Return a copy with top-level fields replaced (validated again)."""
        return _replace(self, **changes)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], *, source: str = "<dict>") -> Scenario:
        """Build a scenario from the parsed TOML tables.

        Args:
            data: mapping with the tables ``robot``, ``controller`` (required),
                ``lidar``, ``filter``, ``sim`` and the array ``obstacles`` (optional).
            source: file name or label used in error messages.

        Raises:
            ScenarioError: naming ``source`` and the dotted key, for an unknown or
                missing key, a wrong type, a non-finite number or an impossible value.
        """
        top = _Reader(data, "", source)
        if isinstance(data, Mapping) and "robots" in data:
            raise top.fail(
                "robots",
                "got [[robots]] tables, a multi-robot file; expected a single-robot scenario "
                "here: load it with hnbf.apps.sim.multi.load_multi_scenario (or load_any_scenario)",
            )
        robot = _read_robot(_Reader(top.raw("robot", required=True), "robot", source))
        controller = _read_controller(
            _Reader(top.raw("controller", required=True), "controller", source)
        )
        lidar = _read_lidar(_Reader(top.raw("lidar", {}), "lidar", source))
        filter_ = _read_filter(_Reader(top.raw("filter", {}), "filter", source))
        sim = _read_sim(_Reader(top.raw("sim", {}), "sim", source))
        obstacles, moving = _read_obstacle_entries(top)
        top.finish()
        return cls(
            robot=robot,
            controller=controller,
            lidar=lidar,
            filter=filter_,
            sim=sim,
            obstacles=obstacles,
            moving=moving,
            source=source,
        )

    def to_dict(self) -> dict[str, Any]:
        """Return the scenario as TOML-ready tables; ``from_dict`` inverts it."""
        robot: dict[str, Any] = {
            "start": list(self.robot.start),
            "radius": self.robot.radius,
            "nid_offset": self.robot.nid_offset,
        }
        if self.robot.max_speed is not None:
            robot["max_speed"] = self.robot.max_speed
        if self.robot.max_turn_rate is not None:
            robot["max_turn_rate"] = self.robot.max_turn_rate
        controller: dict[str, Any] = {
            "waypoints": [list(w) for w in self.controller.waypoints],
            "gain": self.controller.gain,
            "threshold": self.controller.threshold,
            "loop": self.controller.loop,
        }
        if self.controller.type != "waypoints":
            controller["type"] = self.controller.type
        filter_ = {
            f.name: getattr(self.filter, f.name)
            for f in fields(self.filter)
            if getattr(self.filter, f.name) is not None
        }
        return {
            "robot": robot,
            "lidar": {f.name: getattr(self.lidar, f.name) for f in fields(self.lidar)},
            "filter": filter_,
            "controller": controller,
            "sim": {f.name: getattr(self.sim, f.name) for f in fields(self.sim)},
            "obstacles": [
                *(obstacle_to_dict(o) for o in self.obstacles),
                *(motion_to_dict(m) for m in self.moving),
            ],
        }


def _tables(top: _Reader, name: str) -> Sequence[Any]:
    """The array of tables ``[[name]]`` of the file (empty when absent)."""
    raw = top.raw(name, [])
    if isinstance(raw, (str, bytes, Mapping)) or not isinstance(raw, Sequence):
        raise top.fail(
            name, f"got {_describe(raw)}, expected an array of tables ([[{name}]] sections)"
        )
    return raw


def _read_obstacle_entries(top: _Reader) -> tuple[tuple[Obstacle, ...], tuple[Motion, ...]]:
    """The static and the moving ``[[obstacles]]``, each in file order.

    The one reader of the obstacle tables, for single-robot and multi-robot files
    (:mod:`hnbf.apps.sim.multi_scenario`) alike.
    """
    static: list[Obstacle] = []
    moving: list[Motion] = []
    for k, item in enumerate(_tables(top, "obstacles")):
        entry = obstacle_or_motion_from_dict(item, f"obstacles[{k}]", top.source)
        (moving if isinstance(entry, Motion) else static).append(entry)  # type: ignore[arg-type]
    return tuple(static), tuple(moving)


def _read_robot(table: _Reader) -> RobotConfig:
    x, y, theta = table.vector("start", 3, required=True, unit=" [x m, y m, theta rad]")
    config = RobotConfig(
        start=(x, y, theta),
        radius=table.number("radius", 0.105, positive=True, unit=" [m]"),
        nid_offset=table.number("nid_offset", 0.05, positive=True, unit=" [m]"),
        max_speed=table.optional_number("max_speed", unit=" [m/s]"),
        max_turn_rate=table.optional_number("max_turn_rate", unit=" [rad/s]"),
    )
    table.finish()
    return config


def _read_lidar(table: _Reader) -> LidarConfig:
    range_min = table.number("range_min", 0.12, nonnegative=True, unit=" [m]")
    range_max = table.number("range_max", 3.5, positive=True, unit=" [m]")
    if range_max <= range_min:
        raise table.fail("range_max", f"got {range_max}, expected > range_min = {range_min} [m]")
    dropout = table.number("dropout", 0.0, nonnegative=True)
    if dropout > 1.0:
        raise table.fail("dropout", f"got {dropout}, expected a probability in [0, 1]")
    config = LidarConfig(
        beams=table.integer("beams", 360, minimum=2),
        range_min=range_min,
        range_max=range_max,
        period=table.number("period", 0.2, positive=True, unit=" [s]"),
        noise_std=table.number("noise_std", 0.0, nonnegative=True, unit=" [m]"),
        dropout=dropout,
        seed=table.integer("seed", 0, minimum=0),
    )
    table.finish()
    return config


def _read_use_velocities(table: _Reader) -> bool | Literal["estimated"] | None:
    """``[filter] use_velocities``: true, false or "estimated" (absent: None)."""
    if not table.has("use_velocities"):
        return None
    value = table.raw("use_velocities")
    if value == "estimated":
        return "estimated"
    if not isinstance(value, bool):
        raise table.fail(
            "use_velocities",
            f"got {_describe(value)}, expected true (the true velocities), false (a static "
            'world) or "estimated" (from consecutive scans)',
        )
    return value


def _read_filter(table: _Reader) -> FilterConfig:
    backend = table.string("backend", "auto")
    if not backend:
        raise table.fail("backend", f"got an empty string, expected {_BACKEND_NAMES_HINT}")
    table.used.add("use_velocities")
    config = FilterConfig(
        safe_distance=table.number("safe_distance", 0.2, positive=True, unit=" [m]"),
        gamma=table.number("gamma", 100.0, positive=True),
        recovery=table.number("recovery", DEFAULT_RECOVERY, nonnegative=True, unit=" [1/s]"),
        eps=table.number("eps", 0.2, nonnegative=True),
        backend=backend,
        on_infeasible=table.string("on_infeasible", "relax", choices=_ON_INFEASIBLE),
        use_velocities=_read_use_velocities(table),
        control_period=_read_control_period(table),
        latency=table.number("latency", 0.0, nonnegative=True, unit=" [s]"),
        map=table.boolean("map", False),
        map_resolution=table.number(
            "map_resolution", DEFAULT_MAP_RESOLUTION, positive=True, unit=" [m]"
        ),
    )
    table.finish()
    return config


def _read_control_period(table: _Reader) -> float | None:
    """``[filter] control_period``: a number ≥ 0 [s], ``"none"`` (0) or ``"dt"`` (None)."""
    value = table.raw("control_period", "dt")
    if value == "dt":
        return None
    if value == "none":
        return 0.0
    if isinstance(value, str):
        raise table.fail(
            "control_period",
            f'got {value!r}, expected a number of seconds ≥ 0, "dt" (the default: sim.dt) '
            'or "none" (0, the continuous-time filter)',
        )
    return table.number("control_period", nonnegative=True, unit=" [s]")


CONTROLLER_TYPES = ("waypoints", "planner")
"""The values of ``[controller] type``."""


def _read_controller(table: _Reader) -> ControllerConfig:
    config = ControllerConfig(
        waypoints=table.points("waypoints", minimum=1),
        gain=table.number("gain", 1.0, positive=True, unit=" [1/s]"),
        threshold=table.number("threshold", 0.1, positive=True, unit=" [m]"),
        loop=table.boolean("loop", False),
        type=table.string("type", "waypoints", choices=CONTROLLER_TYPES),
    )
    if config.type == "planner" and config.loop:
        raise table.fail("loop", 'got true with type = "planner", expected false')
    table.finish()
    return config


def _read_sim(table: _Reader) -> SimConfig:
    config = SimConfig(
        dt=table.number("dt", 0.01, positive=True, unit=" [s]"),
        duration=table.number("duration", 60.0, positive=True, unit=" [s]"),
        stall_window=table.number("stall_window", DEFAULT_STALL_WINDOW, positive=True, unit=" [s]"),
        stall_progress=table.number(
            "stall_progress", DEFAULT_STALL_PROGRESS, positive=True, unit=" [m]"
        ),
    )
    table.finish()
    return config


_OBSTACLE_KINDS = ("circle", "polygon", "segment")


def obstacle_from_dict(data: Any, path: str = "obstacle", source: str = "<dict>") -> Obstacle:
    """Build one obstacle from its ``[[obstacles]]`` table.

    Args:
        data: ``{kind = "circle", center, radius}``, ``{kind = "polygon", vertices}``
            or ``{kind = "segment", points = [a, b]}`` [m].
        path: dotted key used in error messages, e.g. ``obstacles[3]``.
        source: file name used in error messages.

    Raises:
        ScenarioError: for an unknown kind, unknown or missing key (``velocity``, ``path``
            and ``speed`` included: a moving obstacle needs
            :func:`obstacle_or_motion_from_dict`), or bad geometry.
    """
    entry = _obstacle_entry(data, path, source, motion=False)
    assert not isinstance(entry, Motion)
    return entry


def obstacle_or_motion_from_dict(
    data: Any, path: str = "obstacle", source: str = "<dict>"
) -> Obstacle | Motion:
    """Build one static or moving obstacle from its ``[[obstacles]]`` table.

    Args:
        data: a table of :func:`obstacle_from_dict`; a circle or polygon may add
            ``velocity = [v_x, v_y]`` [m/s] (constant velocity from where it is drawn), or
            ``path = [[x, y], ...]`` [m] with ``speed`` [m/s] (its centre, or vertex mean,
            starts at ``path[0]`` at t = 0 and loops round the closed path at that speed).
        path: dotted key used in error messages, e.g. ``obstacles[3]``.
        source: file name used in error messages.

    Returns:
        the obstacle, or a :class:`~hnbf.apps.sim.world.Motion` for a moving one.

    Raises:
        ScenarioError: naming ``source`` and the key, for everything
            :func:`obstacle_from_dict` rejects, a moving segment, both ``velocity`` and
            ``path``, ``speed`` without ``path`` or ``path`` without ``speed``, a speed
            ≤ 0, or a path of fewer than two distinct points.
    """
    return _obstacle_entry(data, path, source, motion=True)


def _obstacle_entry(data: Any, path: str, source: str, *, motion: bool) -> Obstacle | Motion:
    table = _Reader(data, path, source)
    kind = table.string("kind", "")
    if kind not in _OBSTACLE_KINDS:
        options = ", ".join(repr(k) for k in _OBSTACLE_KINDS)
        got = "no kind" if not table.has("kind") else repr(kind)
        raise table.fail("kind", f"got {got}, expected one of {options}")
    try:
        obstacle: Obstacle
        if kind == "circle":
            center = table.vector("center", 2, required=True, unit=" [m]")
            radius = table.number("radius", required=True, positive=True, unit=" [m]")
            obstacle = Circle(center, radius)
        elif kind == "polygon":
            obstacle = Polygon(table.points("vertices", minimum=3))
        else:
            a, b = table.points("points", minimum=2, exact=True)
            obstacle = Segment(a, b)
        if motion:
            moving = _read_motion(table, obstacle)
            table.finish()
            return obstacle if moving is None else moving
    except ScenarioError:
        raise
    except HNBFError as error:
        raise ScenarioError(f"{source}: {path}: {error}") from error
    table.finish()
    return obstacle


_MOTION_KEYS = ("velocity", "path", "speed")


def _read_motion(table: _Reader, obstacle: Obstacle) -> Motion | None:
    """The motion of a ``velocity`` or ``path`` + ``speed`` table, or None for a static one."""
    present = [k for k in _MOTION_KEYS if table.has(k)]
    if not present:
        return None
    if not isinstance(obstacle, Circle | Polygon):
        raise table.fail(present[0], "got a moving segment, expected a circle or a polygon")
    if table.has("velocity") and table.has("path"):
        raise table.fail("path", "got both velocity and path, expected exactly one")
    if table.has("velocity"):
        if table.has("speed"):
            raise table.fail("speed", "got speed with velocity, expected speed only with path")
        velocity = table.vector("velocity", 2, required=True, unit=" [m/s]")
        return Motion(obstacle, velocity=velocity)
    if not table.has("path"):
        raise table.fail("speed", "got speed without path, expected path = [[x, y], ...] too")
    points = table.points("path", minimum=2)
    speed = table.number("speed", required=True, positive=True, unit=" [m/s]")
    for k in range(len(points)):
        if points[k] == points[(k + 1) % len(points)]:
            raise table.fail(
                "path",
                f"got the point {list(points[k])} twice in a row (the path loops back to the "
                "first), expected distinct consecutive points",
            )
    return Motion(obstacle, waypoints=points, speed=speed)


def motion_to_dict(motion: Motion) -> dict[str, Any]:
    """Return the ``[[obstacles]]`` table of a moving obstacle (inverse of the reader)."""
    table = obstacle_to_dict(motion.shape)
    if motion.constant_velocity is not None:
        table["velocity"] = list(motion.constant_velocity)
    else:
        table["path"] = [list(w) for w in motion.waypoints or ()]
        table["speed"] = motion.speed
    return table


def obstacle_to_dict(obstacle: Obstacle) -> dict[str, Any]:
    """Return the ``[[obstacles]]`` table of one obstacle (inverse of ``obstacle_from_dict``)."""
    if isinstance(obstacle, Circle):
        return {"kind": "circle", "center": list(obstacle.center), "radius": obstacle.radius}
    if isinstance(obstacle, Polygon):
        return {"kind": "polygon", "vertices": [list(v) for v in obstacle.vertices]}
    return {"kind": "segment", "points": [list(obstacle.a), list(obstacle.b)]}


def _check_consistency(scenario: Scenario) -> None:
    """Cross-key checks that no single table can make."""
    source = scenario.source
    robot, filter_, sim = scenario.robot, scenario.filter, scenario.sim
    # Sec. IV-A: ‖p − m‖ ≥ d implies ‖s − m‖ ≥ r only when d ≥ r + l.
    minimum = robot.radius + robot.nid_offset
    if filter_.safe_distance < minimum - 1e-12:
        raise ScenarioError(
            f"{source}: filter.safe_distance: got {filter_.safe_distance}, expected "
            f"≥ robot.radius + robot.nid_offset = {minimum:g} [m] (d ≥ r + l, Sec. IV-A); "
            "raise safe_distance or shrink nid_offset"
        )
    if sim.dt > sim.duration:
        raise ScenarioError(
            f"{source}: sim.dt: got {sim.dt}, expected ≤ sim.duration = {sim.duration} [s]"
        )
    _check_timing(scenario)
    if scenario.obstacles or scenario.moving:
        check_start(robot, filter_.safe_distance, scenario.world(), f"{source}: robot.start")


def describe_obstacle(obstacle: Obstacle) -> str:
    """A short description of ``obstacle`` with its geometry [m], for messages."""
    if isinstance(obstacle, Circle):
        (cx, cy), r = obstacle.center, obstacle.radius
        return f"the circle of radius {r:g} m at ({cx:g}, {cy:g})"
    if isinstance(obstacle, Polygon):
        corners = ", ".join(f"({x:g}, {y:g})" for x, y in obstacle.vertices)
        return f"the polygon {corners}"
    (ax, ay), (bx, by) = obstacle.a, obstacle.b
    return f"the segment ({ax:g}, {ay:g})–({bx:g}, {by:g})"


def check_start(robot: RobotConfig, safe_distance: float, world: World, key: str) -> None:
    """Refuse a start whose body overlaps an obstacle or whose barrier h is negative.

    With p = s + l(cos θ, sin θ) the NID point and m the nearest obstacle point at t = 0,
    the start needs ‖s − m‖ ≥ r (no collision) and h = ‖p − m‖² − d² ≥ 0 (Thms. 1–2 hold
    only from inside the safe set; the first scan would be an inadmissible jump).

    Args:
        robot: the robot's start pose (x [m], y [m], θ [rad]), radius r and offset l [m].
        safe_distance: d [m].
        world: the obstacles at t = 0.
        key: the message's prefix (file and dotted key of the start).

    Raises:
        ScenarioError: naming the start, the nearest obstacle, its distance and d.
    """
    x, y, theta = robot.start
    clearance = world.distance((x, y)) - robot.radius
    p = (x + robot.nid_offset * math.cos(theta), y + robot.nid_offset * math.sin(theta))
    distance = world.distance(p)
    if clearance >= 0.0 and distance >= safe_distance:
        return
    probe = (x, y) if clearance < 0.0 else p
    nearest = min(world.obstacles, key=lambda obstacle: World((obstacle,)).distance(probe))
    if clearance < 0.0:
        raise ScenarioError(
            f"{key}: got ({x:g}, {y:g}), which overlaps an obstacle, "
            f"{describe_obstacle(nearest)}, by {-clearance:.3g} m (robot radius "
            f"{robot.radius:g} m); expected a collision-free start pose"
        )
    raise ScenarioError(
        f"{key}: got ({x:g}, {y:g}, θ = {theta:g}), whose point p (l = {robot.nid_offset:g} m "
        f"ahead) is {distance:.3g} m from {describe_obstacle(nearest)}, inside the safe "
        f"distance d = {safe_distance:g} m (h = {distance**2 - safe_distance**2:.3g} m² < 0); "
        "expected a start with h ≥ 0: move it away from the obstacle or lower "
        "filter.safe_distance"
    )


def _check_timing(scenario: Scenario) -> None:
    """``[filter] control_period`` and ``latency`` against the robot's bounds."""
    source, filter_ = scenario.source, scenario.filter
    period = filter_.control_period
    if period is not None and period > 0.0 and not scenario.robot.bounded:
        raise ScenarioError(
            f"{source}: filter.control_period: got {period:g} s with robot.max_speed = "
            f"{scenario.robot.max_speed} and robot.max_turn_rate = {scenario.robot.max_turn_rate}, "
            "expected both bounds (the margin over a held command grows with the speed and "
            'the turn rate); add them, or set control_period = "none"'
        )
    if filter_.latency > 0.0 and scenario.control_period is None:
        raise ScenarioError(
            f"{source}: filter.latency: got {filter_.latency:g} s without a control period, "
            "expected a control period too (the margin covers the held interval after the "
            "latency): give robot.max_speed and robot.max_turn_rate, or latency = 0"
        )


def load_scenario(path: str | Path) -> Scenario:
    """Read a scenario TOML file.

    Args:
        path: path of the ``.toml`` file.

    Raises:
        ScenarioError: if the file cannot be read or parsed, or holds a bad scenario;
            the message names the file (and the key).
    """
    file = Path(path)
    return Scenario.from_dict(read_toml(file), source=str(file))


def read_toml(path: str | Path) -> dict[str, Any]:
    """The parsed tables of a scenario file.

    Raises:
        ScenarioError: if the file cannot be read, is not UTF-8 or not valid TOML; the
            message names the file.
    """
    file = Path(path)
    try:
        text = file.read_bytes().decode("utf-8")
    except OSError as error:
        raise ScenarioError(f"{file}: cannot read the scenario file ({error.strerror})") from error
    except UnicodeDecodeError as error:
        raise ScenarioError(
            f"{file}: got bytes that are not UTF-8, expected a TOML file"
        ) from error
    try:
        data: dict[str, Any] = tomllib.loads(text)
    except tomllib.TOMLDecodeError as error:
        raise ScenarioError(f"{file}: not valid TOML: {error}") from error
    except ValueError as error:  # int()'s digit limit (4300 by default) escapes tomllib
        raise ScenarioError(f"{file}: not valid TOML for a scenario: {error}") from error
    except RecursionError:  # tomllib parses nested arrays and inline tables recursively
        raise ScenarioError(
            f"{file}: not valid TOML for a scenario: arrays or inline tables nested too deeply"
        ) from None
    return data


PAPER_SCENARIO: Mapping[str, Any] = {
    "robot": {
        "start": [0.3, 0.3, 0.0],
        "radius": 0.105,
        "nid_offset": 0.05,
        "max_speed": 0.22,
        "max_turn_rate": 2.84,
    },
    "lidar": {
        "beams": 360,
        "range_min": 0.12,
        "range_max": 3.5,
        "period": 0.2,
        "noise_std": 0.0,
        "dropout": 0.0,
        "seed": 0,
    },
    "filter": {
        "safe_distance": 0.2,
        "gamma": 100.0,
        "eps": 0.2,
        "backend": "auto",
        "on_infeasible": "relax",
    },
    "controller": {
        "waypoints": [[2.7, 0.5], [2.6, 2.6], [0.4, 2.5], [1.6, 1.6]],
        "gain": 1.0,
        "threshold": 0.1,
        "loop": False,
    },
    "sim": {"dt": 0.01, "duration": 90.0},
    "obstacles": [
        {"kind": "circle", "center": [1.4, 0.47], "radius": 0.15},
        {
            "kind": "polygon",
            "vertices": [[2.495, 1.295], [2.755, 1.445], [2.605, 1.705], [2.345, 1.555]],
        },
        {"kind": "polygon", "vertices": [[1.5, 2.438], [1.712, 2.65], [1.5, 2.862], [1.288, 2.65]]},
        {"kind": "circle", "center": [0.95, 2.0], "radius": 0.13},
        {"kind": "circle", "center": [0.7, 1.2], "radius": 0.15},
        {"kind": "polygon", "vertices": [[1.9, 1.0], [2.2, 1.0], [2.2, 1.3], [1.9, 1.3]]},
    ],
}
"""The tables of ``examples/scenarios/paper.toml`` (a test keeps the two identical)."""


def paper_scenario() -> Scenario:
    """The experiment of Sec. V (Fig. 2, Fig. 3), as in ``examples/scenarios/paper.toml``.

    A TurtleBot3 Burger (r = 0.105 m, l = 0.05 m, |v| ≤ 0.22 m/s, |ω| ≤ 2.84 rad/s)
    starts at (0.3, 0.3, 0) and visits four waypoints z_1 … z_4 in a 3 m × 3 m field.
    Each leg of the nominal straight-line path of p runs into an obstacle (two
    cylinders and two rotated boxes, each a few centimetres off the line), and two
    more obstacles clutter the middle. The filter uses the parameters of Sec. V:
    ε = 0.2, γ = 100, G = L⁻¹, d = 0.2 m (≥ r + l = 0.155 m), with a 360-beam LIDAR
    at 5 Hz and 100 Hz control.

    With the filter the robot reaches all four waypoints without collision and
    min_t h(p(t), t) ≥ 0; the nominal controller alone hits the first cylinder.
    """
    return Scenario.from_dict(PAPER_SCENARIO, source="paper")
