"""Random scenarios for property tests and falsification campaigns.

One generator, :func:`generate_scenario`, builds a random :class:`~hnbf.apps.sim.scenario.Scenario`
from a :class:`Sampler`, the source of every random number it uses. Two samplers exist:

* :class:`NumpySampler` wraps a ``numpy.random.Generator``; :func:`random_scenario` turns one
  integer seed into a scenario, so a campaign row is regenerated from its seed alone;
* :func:`scenarios` is a hypothesis strategy that draws the same numbers with
  ``hypothesis.strategies``, so hypothesis can shrink a failing scenario (fewer obstacles,
  rounder parameters). hypothesis is imported only when the strategy is built.

A scenario is a square arena (four :class:`~hnbf.apps.sim.world.Segment` walls) with 1–40
obstacles: solid circles, star-shaped polygons and thick walls (thin rectangles). The
filter parameters are drawn in the ranges of :class:`RandomScenarioConfig` (ε, γ of
α(h) = γh³, l, r and d = r + l + margin, so d ≥ r + l always). The start pose and the
waypoints are drawn first; an obstacle that comes closer than d + l + ``start_margin`` to
the start, or closer than d + ``waypoint_margin`` to a waypoint, is dropped. So the start
is in free space with ‖s − m‖ ≥ d + l for every obstacle point m, hence ‖p − m‖ ≥ d at any
heading: the first switch h^1(p(τ_1)) ≥ 0 is admissible (Def. 2).

Interior walls have a thickness of at least 2 cm. A zero-thickness wall seen end-on can
fall between two LIDAR beams and be invisible; the scenarios avoid that on purpose (it
violates the measurement assumption of Sec. III-B, not the filter), see docs/reliability.md.

The nominal controller of a scenario is one of

* ``"waypoint"``: the proportional waypoint controller of Sec. V (the scenario's own);
* ``"charge"``: :class:`ChargeNearestObstacle`, full speed at the nearest obstacle point;
* ``"random"``: :class:`PiecewiseConstantInputs`, random inputs held for random times;
* ``"spin"``: :class:`Spin`, a constant input with the largest turn rate.

:class:`ObstacleInjection` makes an obstacle appear next to the robot at a given time (an
inadmissible jump), for :func:`hnbf.apps.sim.simulate.simulate`'s ``obstacle_events``.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Any, Protocol, TypeVar

import numpy as np

from hnbf._typing import FloatArray
from hnbf.apps.sim.scenario import (
    ControllerConfig,
    FilterConfig,
    LidarConfig,
    RobotConfig,
    Scenario,
    SimConfig,
)
from hnbf.apps.sim.world import Circle, Obstacle, Polygon, World, box_walls
from hnbf.errors import InvalidParameterError
from hnbf.robots.unicycle import NearIdentityDiffeomorphism

if TYPE_CHECKING:
    from hypothesis.strategies import SearchStrategy

__all__ = [
    "CONTROLLER_KINDS",
    "OBSTACLE_KINDS",
    "ChargeNearestObstacle",
    "NumpySampler",
    "ObstacleInjection",
    "PiecewiseConstantInputs",
    "RandomScenario",
    "RandomScenarioConfig",
    "Sampler",
    "Spin",
    "generate_scenario",
    "random_scenario",
    "scenarios",
]

CONTROLLER_KINDS = ("waypoint", "charge", "random", "spin")
"""Nominal controllers a random scenario can use (see the module docstring)."""

OBSTACLE_KINDS = ("circle", "polygon", "wall")
"""Obstacle shapes a random scenario can hold."""

NominalControl = Callable[[FloatArray, float], FloatArray]

_T = TypeVar("_T")


class Sampler(Protocol):
    """The source of the random numbers of :func:`generate_scenario`."""

    def uniform(self, low: float, high: float) -> float:
        """A number in [low, high] (``low`` itself when low == high)."""
        ...

    def integer(self, low: int, high: int) -> int:
        """An integer in [low, high], both included."""
        ...


class NumpySampler:
    """A :class:`Sampler` over a ``numpy.random.Generator``.

    Args:
        rng: the generator, or an integer seed for ``numpy.random.default_rng``.
    """

    def __init__(self, rng: np.random.Generator | int) -> None:
        self.rng = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)

    def uniform(self, low: float, high: float) -> float:
        """A number in [low, high]."""
        return low if low == high else float(self.rng.uniform(low, high))

    def integer(self, low: int, high: int) -> int:
        """An integer in [low, high]."""
        return int(self.rng.integers(low, high + 1))


class _DrawSampler:
    """A :class:`Sampler` that draws through hypothesis (so the draws shrink)."""

    def __init__(self, draw: Callable[[Any], Any]) -> None:
        from hypothesis import strategies

        self._draw = draw
        self._st = strategies

    def uniform(self, low: float, high: float) -> float:
        if low == high:
            return low
        value = self._draw(self._st.floats(low, high, allow_nan=False, allow_infinity=False))
        return float(value)

    def integer(self, low: int, high: int) -> int:
        return int(self._draw(self._st.integers(low, high)))


def _choice(sampler: Sampler, options: Sequence[_T]) -> _T:
    return options[sampler.integer(0, len(options) - 1)]


def _log_uniform(sampler: Sampler, low: float, high: float) -> float:
    if low == high:
        return low
    return math.exp(sampler.uniform(math.log(low), math.log(high)))


Range = tuple[float, float]


@dataclass(frozen=True)
class RandomScenarioConfig:
    """Ranges of every random choice of :func:`generate_scenario`; (a, b) means uniform in [a, b].

    Attributes:
        arena: side of the square arena centred at the origin [m].
        obstacle_count: (min, max) obstacles drawn (some may be dropped, see the module).
        obstacle_kinds: shapes to draw from :data:`OBSTACLE_KINDS`.
        circle_radius: circle radii [m].
        polygon_radius: outer radius of the star-shaped polygons [m].
        wall_length: length of the interior walls [m].
        wall_thickness: thickness of the interior walls [m], ≥ 0.02 by default.
        waypoint_count: (min, max) waypoints.
        robot_radius: r [m].
        nid_offset: l [m].
        margin: d − (r + l) [m]; d = r + l + margin ≥ r + l (Sec. IV-A).
        eps: ε of the almost-active set [m²].
        gamma: γ of α(h) = γh³, drawn log-uniformly.
        dt: control period T [s].
        lidar_period: time between scans [s].
        beams: choices of the number of LIDAR beams.
        noise_std: LIDAR range noise [m].
        dropout: probability of a dropped beam.
        max_speed: |v| bound [m/s] of the QP (and of the nominal controllers).
        max_turn_rate: |ω| bound [rad/s].
        duration: simulated time [s].
        controllers: nominal controllers to draw from :data:`CONTROLLER_KINDS`.
        start_margin: extra clearance of the start beyond d + l [m].
        waypoint_margin: clearance of a waypoint beyond d [m].
        hold: (min, max) hold time of the piecewise-constant inputs [s].
    """

    arena: float = 4.0
    obstacle_count: tuple[int, int] = (1, 40)
    obstacle_kinds: tuple[str, ...] = OBSTACLE_KINDS
    circle_radius: Range = (0.05, 0.35)
    polygon_radius: Range = (0.1, 0.4)
    wall_length: Range = (0.3, 1.5)
    wall_thickness: Range = (0.02, 0.06)
    waypoint_count: tuple[int, int] = (1, 3)
    robot_radius: Range = (0.05, 0.15)
    nid_offset: Range = (0.02, 0.1)
    margin: Range = (0.02, 0.1)
    eps: Range = (0.01, 0.5)
    gamma: Range = (1.0, 500.0)
    dt: Range = (0.01, 0.01)
    lidar_period: Range = (0.2, 0.2)
    beams: tuple[int, ...] = (360,)
    noise_std: float = 0.0
    dropout: float = 0.0
    max_speed: float = 0.22
    max_turn_rate: float = 2.84
    duration: float = 60.0
    controllers: tuple[str, ...] = ("waypoint",)
    start_margin: float = 0.05
    waypoint_margin: float = 0.05
    hold: Range = (0.1, 1.0)

    def __post_init__(self) -> None:
        for name in ("obstacle_kinds", "controllers"):
            allowed = OBSTACLE_KINDS if name == "obstacle_kinds" else CONTROLLER_KINDS
            values = getattr(self, name)
            if not values or any(value not in allowed for value in values):
                raise InvalidParameterError(
                    f"RandomScenarioConfig.{name}: got {values!r}, expected a non-empty tuple "
                    f"of {allowed}"
                )
        for name in (
            "circle_radius",
            "polygon_radius",
            "wall_length",
            "wall_thickness",
            "robot_radius",
            "nid_offset",
            "margin",
            "eps",
            "gamma",
            "dt",
            "lidar_period",
            "hold",
        ):
            low, high = getattr(self, name)
            if not (0.0 < low <= high and math.isfinite(high)):
                raise InvalidParameterError(
                    f"RandomScenarioConfig.{name}: got ({low}, {high}), expected 0 < min ≤ max"
                )
        low_count, high_count = self.obstacle_count
        if not 0 <= low_count <= high_count:
            raise InvalidParameterError(
                f"RandomScenarioConfig.obstacle_count: got {self.obstacle_count}, expected "
                "0 ≤ min ≤ max"
            )
        if not 1 <= self.waypoint_count[0] <= self.waypoint_count[1]:
            raise InvalidParameterError(
                f"RandomScenarioConfig.waypoint_count: got {self.waypoint_count}, expected "
                "1 ≤ min ≤ max"
            )
        if self.dt[1] > self.duration:
            raise InvalidParameterError(
                f"RandomScenarioConfig.dt: got up to {self.dt[1]} s, expected ≤ duration = "
                f"{self.duration} s"
            )

    def replace(self, **changes: Any) -> RandomScenarioConfig:
        """Return a copy with some fields changed (validated again)."""
        return replace(self, **changes)


@dataclass(frozen=True)
class RandomScenario:
    """One random scenario and its nominal controller.

    Attributes:
        scenario: the :class:`~hnbf.apps.sim.scenario.Scenario` (robot, filter, LIDAR, world).
        controller: the kind of nominal controller, one of :data:`CONTROLLER_KINDS`.
        controller_seed: seed of the ``"random"`` controller's inputs.
        spin_speed: forward speed v [m/s] of the ``"spin"`` controller.
        spin_direction: +1 or −1, the sign of ω of the ``"spin"`` controller.
        requested_obstacles: obstacles drawn before those near the start or a waypoint were
            dropped.
        hold: (min, max) hold time of the ``"random"`` controller [s].
    """

    scenario: Scenario
    controller: str = "waypoint"
    controller_seed: int = 0
    spin_speed: float = 0.0
    spin_direction: int = 1
    requested_obstacles: int = 0
    hold: Range = field(default=(0.1, 1.0))

    def nominal(self) -> NominalControl | None:
        """A fresh nominal controller, or None for the scenario's own waypoint controller.

        Pass it as ``simulate(scenario, controller=...)``; a fresh one per run, since the
        controllers keep no state that a run could leak into the next, but the waypoint one
        does.
        """
        robot = self.scenario.robot
        v_max = robot.max_speed if robot.max_speed is not None else 0.22
        w_max = robot.max_turn_rate if robot.max_turn_rate is not None else 2.84
        if self.controller == "waypoint":
            return None
        if self.controller == "charge":
            return ChargeNearestObstacle(self.scenario.world(), robot.nid_offset, v_max, w_max)
        if self.controller == "random":
            duration = self.scenario.sim.duration
            return PiecewiseConstantInputs(
                self.controller_seed, v_max, w_max, hold=self.hold, duration=duration
            )
        return Spin(self.spin_speed, self.spin_direction * w_max)

    def parameters(self) -> dict[str, float | int | str]:
        """The drawn parameters as a flat dict (one CSV row's parameter columns)."""
        scenario = self.scenario
        robot, lidar, filter_, sim = scenario.robot, scenario.lidar, scenario.filter, scenario.sim
        return {
            "controller": self.controller,
            "obstacles": len(scenario.obstacles) - 4,  # without the four arena walls
            "requested_obstacles": self.requested_obstacles,
            "waypoints": len(scenario.controller.waypoints),
            "robot_radius": robot.radius,
            "nid_offset": robot.nid_offset,
            "safe_distance": filter_.safe_distance,
            "eps": filter_.eps,
            "gamma": filter_.gamma,
            "dt": sim.dt,
            "lidar_period": lidar.period,
            "beams": lidar.beams,
            "duration": sim.duration,
        }


def _star_polygon(sampler: Sampler, center: tuple[float, float], outer: float) -> Polygon:
    """A star-shaped polygon about ``center``: simple, often non-convex, no needle spikes."""
    n = sampler.integer(3, 7)
    phase = sampler.uniform(0.0, 2.0 * math.pi)
    # Gaps of the vertex angles within ±30 % of 2π/n keep every gap below π and the
    # corners blunt enough for 1° beams to resolve (docs/reliability.md).
    gaps = [sampler.uniform(0.7, 1.3) for _ in range(n)]
    total = sum(gaps)
    angle = phase
    vertices = []
    for gap in gaps:
        radius = outer * sampler.uniform(0.7, 1.0)
        x, y = center[0] + radius * math.cos(angle), center[1] + radius * math.sin(angle)
        vertices.append((x, y))
        angle += 2.0 * math.pi * gap / total
    return Polygon(vertices)


def _obstacle(sampler: Sampler, config: RandomScenarioConfig, kind: str) -> Obstacle:
    half = 0.5 * config.arena
    center = (sampler.uniform(-half, half), sampler.uniform(-half, half))
    if kind == "circle":
        return Circle(center, sampler.uniform(*config.circle_radius))
    if kind == "polygon":
        return _star_polygon(sampler, center, sampler.uniform(*config.polygon_radius))
    return Polygon.rectangle(
        center,
        sampler.uniform(*config.wall_length),
        sampler.uniform(*config.wall_thickness),
        sampler.uniform(0.0, math.pi),
    )


def generate_scenario(
    sampler: Sampler, config: RandomScenarioConfig | None = None, *, source: str = "random"
) -> RandomScenario:
    """Draw one random scenario (see the module docstring for what is drawn and how).

    Args:
        sampler: the source of randomness (:class:`NumpySampler`, or hypothesis through
            :func:`scenarios`).
        config: the ranges; :class:`RandomScenarioConfig` defaults when None.
        source: the scenario's label in messages.

    Returns:
        The :class:`RandomScenario`. Its start satisfies World.distance(s) ≥ d + l +
        ``start_margin`` and every waypoint World.distance(z) ≥ d + ``waypoint_margin``.
    """
    config = RandomScenarioConfig() if config is None else config
    radius = sampler.uniform(*config.robot_radius)
    offset = sampler.uniform(*config.nid_offset)
    safe_distance = radius + offset + sampler.uniform(*config.margin)
    eps = sampler.uniform(*config.eps)
    gamma = _log_uniform(sampler, *config.gamma)
    dt = sampler.uniform(*config.dt)
    period = sampler.uniform(*config.lidar_period)
    beams = _choice(sampler, config.beams)

    half = 0.5 * config.arena
    start_clearance = safe_distance + offset + config.start_margin
    inner = half - start_clearance
    if inner <= 0.0:
        raise InvalidParameterError(
            f"RandomScenarioConfig.arena: got {config.arena} m, too small for a start "
            f"{start_clearance:.3g} m from the walls"
        )
    start = (
        sampler.uniform(-inner, inner),
        sampler.uniform(-inner, inner),
        sampler.uniform(-math.pi, math.pi),
    )
    waypoint_clearance = safe_distance + config.waypoint_margin
    waypoints = tuple(
        (
            sampler.uniform(-half + waypoint_clearance, half - waypoint_clearance),
            sampler.uniform(-half + waypoint_clearance, half - waypoint_clearance),
        )
        for _ in range(sampler.integer(*config.waypoint_count))
    )

    requested = sampler.integer(*config.obstacle_count)
    kept: list[Obstacle] = []
    for _ in range(requested):
        obstacle = _obstacle(sampler, config, _choice(sampler, config.obstacle_kinds))
        alone = World([obstacle])
        if alone.distance(start[:2]) < start_clearance:
            continue
        if any(alone.distance(z) < waypoint_clearance for z in waypoints):
            continue
        kept.append(obstacle)

    controller = _choice(sampler, config.controllers)
    controller_seed = sampler.integer(0, 2**31 - 1) if controller == "random" else 0
    spin_speed = (
        sampler.uniform(-config.max_speed, config.max_speed) * 0.5 if controller == "spin" else 0.0
    )
    spin_direction = _choice(sampler, (1, -1)) if controller == "spin" else 1

    scenario = Scenario(
        robot=RobotConfig(
            start=start,
            radius=radius,
            nid_offset=offset,
            max_speed=config.max_speed,
            max_turn_rate=config.max_turn_rate,
        ),
        controller=ControllerConfig(waypoints=waypoints, gain=1.0, threshold=0.1),
        # Below range_min a beam is invalid: keep it under the smallest possible ‖s − m‖ = d − l.
        lidar=LidarConfig(
            beams=beams,
            range_min=min(0.12, 0.5 * (safe_distance - offset)),
            range_max=3.5,
            period=period,
            noise_std=config.noise_std,
            dropout=config.dropout,
            seed=0,
        ),
        filter=FilterConfig(safe_distance=safe_distance, gamma=gamma, eps=eps),
        sim=SimConfig(dt=dt, duration=config.duration),
        obstacles=(*kept, *box_walls(-half, -half, half, half)),
        source=source,
    )
    return RandomScenario(
        scenario=scenario,
        controller=controller,
        controller_seed=controller_seed,
        spin_speed=spin_speed,
        spin_direction=spin_direction,
        requested_obstacles=requested,
        hold=config.hold,
    )


def random_scenario(seed: int, config: RandomScenarioConfig | None = None) -> RandomScenario:
    """The random scenario of one integer ``seed`` (reproducible: same seed, same scenario)."""
    return generate_scenario(NumpySampler(int(seed)), config, source=f"random-{seed}")


def scenarios(config: RandomScenarioConfig | None = None) -> SearchStrategy[RandomScenario]:
    """A hypothesis strategy of :class:`RandomScenario` (needs the ``hypothesis`` package).

    Example:
        >>> from hypothesis import given
        >>> @given(scenarios(RandomScenarioConfig(duration=2.0)))
        ... def test_my_controller(case): ...
    """
    from hypothesis import strategies

    @strategies.composite
    def build(draw: strategies.DrawFn) -> RandomScenario:
        return generate_scenario(_DrawSampler(draw), config, source="hypothesis")

    strategy: SearchStrategy[RandomScenario] = build()
    return strategy


# ---------------------------------------------------------------------- nominal controllers
def _full_speed(u: FloatArray, max_speed: float, max_turn_rate: float) -> FloatArray:
    """Scale u by one factor so that the larger of |v|/v̄ and |ω|/ω̄ is 1 (direction of ṗ kept)."""
    load = max(abs(float(u[0])) / max_speed, abs(float(u[1])) / max_turn_rate)
    if load == 0.0:
        return np.zeros(2)
    scaled: FloatArray = u / load
    return scaled


class ChargeNearestObstacle:
    """Adversarial nominal controller: p at full speed towards the nearest obstacle point.

    ṗ points along −∇ dist(p), the direction of the nearest point of the true world (this
    controller cheats: it sees the ground truth, the filter only the scans), mapped through
    the NID u = L R(−θ) ṗ and scaled so that |v| = v̄ or |ω| = ω̄.

    Args:
        world: the true obstacles.
        nid_offset: l [m].
        max_speed: v̄ [m/s].
        max_turn_rate: ω̄ [rad/s].
    """

    _STEP = 1e-5  # central-difference step of ∇ dist [m]

    def __init__(
        self, world: World, nid_offset: float, max_speed: float, max_turn_rate: float
    ) -> None:
        self.world = world
        self.nid = NearIdentityDiffeomorphism(nid_offset)
        self.max_speed = float(max_speed)
        self.max_turn_rate = float(max_turn_rate)

    def __call__(self, state: FloatArray, t: float) -> FloatArray:
        p = self.nid.point(state)
        step = self._STEP
        probes = p + np.array([[step, 0.0], [-step, 0.0], [0.0, step], [0.0, -step]])
        distance = self.world.distances(probes)
        if not np.isfinite(distance).all():  # no obstacle at all
            return np.zeros(2)
        gradient = np.array([distance[0] - distance[1], distance[2] - distance[3]])
        norm = float(np.hypot(*gradient))
        if not math.isfinite(norm) or norm == 0.0:
            return np.zeros(2)
        u = np.array(self.nid.to_unicycle(-gradient / norm, float(state[2])))
        return _full_speed(u, self.max_speed, self.max_turn_rate)


class PiecewiseConstantInputs:
    """Random inputs u uniform in [−v̄, v̄] × [−ω̄, ω̄], each held for a random time.

    Args:
        seed: seed of the inputs and hold times.
        max_speed: v̄ [m/s].
        max_turn_rate: ω̄ [rad/s].
        hold: (min, max) hold time [s].
        duration: inputs are drawn up to this time [s]; the last one is held after it.
    """

    def __init__(
        self,
        seed: int,
        max_speed: float,
        max_turn_rate: float,
        *,
        hold: Range = (0.1, 1.0),
        duration: float = 60.0,
    ) -> None:
        rng = np.random.default_rng(seed)
        times = [0.0]
        while times[-1] < duration:
            times.append(times[-1] + float(rng.uniform(*hold)))
        self.switch_times = tuple(times)
        self.inputs = np.column_stack(
            (
                rng.uniform(-max_speed, max_speed, len(times)),
                rng.uniform(-max_turn_rate, max_turn_rate, len(times)),
            )
        )

    def __call__(self, state: FloatArray, t: float) -> FloatArray:
        index = max(bisect.bisect_right(self.switch_times, t) - 1, 0)
        value: FloatArray = self.inputs[index].copy()
        return value


class Spin:
    """A constant input u = (v, ω): with |ω| = ω̄ the robot spins (on the spot when v = 0).

    Args:
        speed: v [m/s].
        turn_rate: ω [rad/s].
    """

    def __init__(self, speed: float, turn_rate: float) -> None:
        self.u = np.array([float(speed), float(turn_rate)])

    def __call__(self, state: FloatArray, t: float) -> FloatArray:
        value: FloatArray = self.u.copy()
        return value


# ---------------------------------------------------------------------- injected obstacles
class ObstacleInjection:
    """An ``obstacle_events`` hook: a circle appears inside d of p at ``time`` (Def. 2 broken).

    At the first call with t ≥ ``time`` it places a circle of radius ``radius`` whose nearest
    point is ``gap`` from the NID point p, in the direction θ + ``bearing``. The gap is raised
    where needed so that the robot body does not already overlap the circle and the LIDAR at s
    can still see it (‖s − m‖ ≥ ``min_range``): the robot is then inside the safe distance d
    but not in collision, which is an inadmissible jump at the next scan, h^k(p(τ_k)) < 0.

    Args:
        time: when the obstacle appears [s]; give a scan time to make that scan the jump.
        gap: distance from p to the circle [m], < d for an inadmissible jump.
        bearing: direction of the circle from p, relative to the heading [rad].
        radius: circle radius [m].
        nid_offset: l [m].
        robot_radius: r [m].
        min_range: the LIDAR's range_min [m].

    Attributes:
        placed: the circle, once it has appeared (None before).
        placed_gap: the gap actually used [m].
    """

    def __init__(
        self,
        time: float,
        gap: float,
        bearing: float,
        radius: float,
        *,
        nid_offset: float,
        robot_radius: float,
        min_range: float = 0.0,
    ) -> None:
        self.time = float(time)
        self.gap = float(gap)
        self.bearing = float(bearing)
        self.radius = float(radius)
        self.nid = NearIdentityDiffeomorphism(nid_offset)
        self.robot_radius = float(robot_radius)
        self.min_range = float(min_range)
        self.placed: Circle | None = None
        self.placed_gap: float | None = None

    def __call__(self, t: float, state: FloatArray) -> tuple[Obstacle, ...]:
        if self.placed is not None or t + 1e-9 < self.time:
            return ()
        p = self.nid.point(state)
        s = np.asarray(state[:2], dtype=np.float64)
        direction = np.array([math.cos(state[2] + self.bearing), math.sin(state[2] + self.bearing)])
        gap = self.gap
        # Smallest body clearance and LIDAR range at which the circle is visible and not hit.
        needed = max(self.robot_radius + 0.01, self.min_range + 1e-3)
        center = p + (gap + self.radius) * direction
        # Grows by at most l + needed (the case of an obstacle right behind the robot).
        while float(np.hypot(*(center - s))) - self.radius < needed:
            gap += 0.001
            center = p + (gap + self.radius) * direction
        self.placed = Circle(center, self.radius)
        self.placed_gap = gap
        return (self.placed,)
